//! Slerp without trigonometry: Eberly's polynomial for `sin(tθ)/sin θ`, one rotation at a time
//! or in lanes of 8, 16 or 32 (the group sampler's blocks), and nlerp.

use glam::Quat;

use crate::clip::{Run, Track};

/// Terms of the slerp coefficient series below.
pub(super) const SLERP_TERMS: usize = 12;

/// Per-term constants `(uᵢ, vᵢ)` of Eberly's series for `sin(tθ)/sin θ` in powers of
/// `cos θ − 1` (`uᵢ = 1/(i(2i+1))`, `vᵢ = i/(2i+1)`, `i = 1..=n`), the last term scaled by
/// `1 + μ` to absorb the truncated tail.
pub(super) const SLERP_UV: [(f32, f32); SLERP_TERMS] = {
    const ONE_PLUS_MU: f64 = 1.901_107_453_517_300_4;
    let mut uv = [(0.0f32, 0.0f32); SLERP_TERMS];
    let mut i = 1;
    while i <= SLERP_TERMS {
        let (fi, d) = (i as f64, (2 * i + 1) as f64);
        let scale = if i == SLERP_TERMS { ONE_PLUS_MU } else { 1.0 };
        uv[i - 1] = ((scale / (fi * d)) as f32, (scale * fi / d) as f32);
        i += 1;
    }
    uv
};

/// `sin(tθ) / sin θ` for `x = cos θ ∈ [0, 1]`, `t ∈ [0, 1]`, by Horner's rule on Eberly's
/// series: no trigonometric functions, no division, no special case near `θ = 0`.
#[inline(always)]
pub(super) fn slerp_coefficient(t: f32, xm1: f32) -> f32 {
    let t2 = t * t;
    let mut acc = 1.0f32;
    for &(u, v) in SLERP_UV.iter().rev() {
        acc = (u * t2 - v) * xm1 * acc + 1.0;
    }
    t * acc
}

/// Shortest-arc spherical linear interpolation as glTF specifies it, evaluated with
/// D. Eberly's polynomial form ("A fast and accurate algorithm for computing SLERP", JGGGT
/// 2011) instead of `acos`/`sin`: `slerp = a·c(1−u) + b·c(u)` with `c(t) = sin(tθ)/sin θ`
/// summed in 12 terms. Both coefficients differ from the trigonometric ones by less than
/// 8e-7 over every angle and are exact at `u = 0` and `u = 1`, so the keys are reproduced
/// exactly (the crate's tests compare against an f64 trigonometric slerp).
#[inline(always)]
pub(crate) fn slerp(a: Quat, b: Quat, u: f32) -> Quat {
    let d = a.dot(b);
    let (b, d) = if d < 0.0 { (-b, -d) } else { (b, d) };
    let xm1 = d.min(1.0) - 1.0;
    a * slerp_coefficient(1.0 - u, xm1) + b * slerp_coefficient(u, xm1)
}

/// Lanes of [`SlerpBatch`].
pub(super) const BATCH: usize = 8;

/// Up to [`BATCH`] pending slerps of different tracks, evaluated together by [`slerp`]'s
/// arithmetic written lane by lane (bit-identical to calling [`slerp`] on each).
pub(super) struct SlerpBatch {
    len: usize,
    target: [u32; BATCH],
    a: [Quat; BATCH],
    b: [Quat; BATCH],
    u: [f32; BATCH],
}

impl Default for SlerpBatch {
    fn default() -> Self {
        Self {
            len: 0,
            target: [0; BATCH],
            a: [Quat::IDENTITY; BATCH],
            b: [Quat::IDENTITY; BATCH],
            u: [0.0; BATCH],
        }
    }
}

impl SlerpBatch {
    /// Queues one slerp; true when the batch is full.
    #[inline(always)]
    pub(super) fn push(&mut self, target: u32, a: Quat, b: Quat, u: f32) -> bool {
        let i = self.len;
        self.target[i] = target;
        self.a[i] = a;
        self.b[i] = b;
        self.u[i] = u;
        self.len += 1;
        self.len == BATCH
    }

    /// Evaluates the queued slerps into `out[target]` and empties the batch.
    #[inline(always)]
    pub(super) fn flush(&mut self, out: &mut [Quat]) {
        if self.len == 0 {
            return;
        }
        // Unused lanes repeat harmless values (identity, u = 0) and are not written.
        let (xm1, far) = hemispheres(&self.a, &self.b);
        let ta = self.u.map(|u| 1.0 - u);
        let ca = slerp_coefficients(&ta, &xm1);
        let cb = slerp_coefficients(&self.u, &xm1);
        let q = combine(&self.a, &self.b, &ca, &cb, &far);
        for (t, q) in self.target[..self.len].iter().zip(&q) {
            out[*t as usize] = *q;
        }
        self.len = 0;
    }
}

/// [`slerp_coefficient`] for [`BATCH`] lanes at once.
#[inline(always)]
pub(super) fn slerp_coefficients(t: &[f32; BATCH], xm1: &[f32; BATCH]) -> [f32; BATCH] {
    let mut t2 = [0.0f32; BATCH];
    let mut acc = [1.0f32; BATCH];
    for i in 0..BATCH {
        t2[i] = t[i] * t[i];
    }
    for &(u, v) in SLERP_UV.iter().rev() {
        for i in 0..BATCH {
            acc[i] = (u * t2[i] - v) * xm1[i] * acc[i] + 1.0;
        }
    }
    let mut c = [0.0f32; BATCH];
    for i in 0..BATCH {
        c[i] = t[i] * acc[i];
    }
    c
}

/// [`slerp_coefficient`] for `N` lanes sharing one `t`: each term's `uᵢ t² − vᵢ` is computed
/// once (the same value every lane would compute), then Horner's rule runs per lane.
#[inline(always)]
pub(super) fn slerp_coefficients_at<const N: usize>(t: f32, xm1: &[f32; N]) -> [f32; N] {
    let t2 = t * t;
    let mut acc = [1.0f32; N];
    for &(u, v) in SLERP_UV.iter().rev() {
        let c = u * t2 - v;
        for i in 0..N {
            acc[i] = c * xm1[i] * acc[i] + 1.0;
        }
    }
    acc.map(|a| t * a)
}

/// Shortest-arc normalised linear interpolation.
#[inline(always)]
pub(crate) fn nlerp(a: Quat, b: Quat, u: f32) -> Quat {
    let d = a.dot(b);
    let ub = if d < 0.0 { -u } else { u };
    (a * (1.0 - u) + b * ub).normalize()
}

/// Slerps the group's tracks `c..` (at most `N`) at `u` in `N` lanes into `out`; returns how
/// many it did.
#[inline(always)]
pub(super) fn slerp_block<const N: usize>(
    group: &[Track],
    run: &Run,
    a: &[Quat],
    b: &[Quat],
    u: f32,
    c: usize,
    out: &mut [Quat],
) -> usize {
    let m = (group.len() - c).min(N);
    let q = if m == N {
        // Full: the rows themselves, as fixed-size arrays (no copy).
        let a: &[Quat; N] = a[c..c + N].try_into().expect("N lanes");
        let b: &[Quat; N] = b[c..c + N].try_into().expect("N lanes");
        slerp_lanes(a, b, u)
    } else {
        let mut lanes = [[Quat::IDENTITY; N]; 2];
        lanes[0][..m].copy_from_slice(&a[c..c + m]);
        lanes[1][..m].copy_from_slice(&b[c..c + m]);
        slerp_lanes(&lanes[0], &lanes[1], u)
    };
    if run.dense {
        let t0 = group[0].target as usize + c;
        out[t0..t0 + m].copy_from_slice(&q[..m]);
    } else {
        for (t, q) in group[c..c + m].iter().zip(&q) {
            out[t.target as usize] = *q;
        }
    }
    m
}

/// [`slerp`] of `N` pairs at one parameter `u`, lane by lane (the same arithmetic).
#[inline(always)]
pub(super) fn slerp_lanes<const N: usize>(a: &[Quat; N], b: &[Quat; N], u: f32) -> [Quat; N] {
    let (xm1, far) = hemispheres(a, b);
    let ca = slerp_coefficients_at(1.0 - u, &xm1);
    let cb = slerp_coefficients_at(u, &xm1);
    combine(a, b, &ca, &cb, &far)
}

/// Per lane, [`slerp`]'s `|a·b| − 1` (clamped) and whether `b` lies in the far hemisphere.
#[inline(always)]
pub(super) fn hemispheres<const N: usize>(a: &[Quat; N], b: &[Quat; N]) -> ([f32; N], [bool; N]) {
    let mut xm1 = [0.0f32; N];
    let mut far = [false; N];
    for i in 0..N {
        let d = a[i].dot(b[i]);
        far[i] = d < 0.0;
        xm1[i] = d.abs().min(1.0) - 1.0;
    }
    (xm1, far)
}

/// Per lane, [`slerp`]'s `a·c_a + b'·c_b` with `b' = −b` in the far hemisphere, written
/// `b·(−c_b)` (negation is exact, so the bits are the same) as a select rather than a branch
/// and without copying `b`.
#[inline(always)]
pub(super) fn combine<const N: usize>(
    a: &[Quat; N],
    b: &[Quat; N],
    ca: &[f32; N],
    cb: &[f32; N],
    far: &[bool; N],
) -> [Quat; N] {
    let mut q = [Quat::IDENTITY; N];
    for i in 0..N {
        let cbi = f32::from_bits(cb[i].to_bits() ^ (u32::from(far[i]) << 31));
        q[i] = a[i] * ca[i] + b[i] * cbi;
    }
    q
}
