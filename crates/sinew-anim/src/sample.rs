//! Sampling a clip into a [`LocalPose`], with per-track cached cursors.

use glam::{Quat, Vec3};

use crate::clip::{Clip, Interpolation, Run, Track};
use crate::error::AnimError;
use crate::pose::LocalPose;
use crate::skeleton::Skeleton;

/// How rotation keys are interpolated by [`Interpolation::Linear`] tracks.
///
/// `Nlerp` (normalised linear interpolation on the shortest arc) is cheaper than `Slerp`.
/// For two keys whose rotations differ by an angle `α` (radians), the rotation nlerp returns at
/// parameter `u` differs from slerp's by `2·|atan2(u sin Ω, 1 − u + u cos Ω) − uΩ|`, `Ω = α/2`,
/// whose maximum over `u` is `≈ 0.0040·α³` for small `α` (leading term, at `u = (3 ± √3)/6`) and
/// stays below `0.0043·α³` for `α ≤ 120°`: 0.033° for keys 30° apart, 3e-5° for keys 3° apart
/// (typical at 30 keys/s). Both modes are exact at the keys and at `u = ½`. The crate's tests
/// check the bound numerically.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RotationMode {
    /// Spherical linear interpolation, as glTF specifies.
    #[default]
    Slerp,
    /// Normalised linear interpolation (see the error bound above).
    Nlerp,
}

/// Per-player sampling state: one cached key index per track of the clip last sampled with it.
/// Forward (or backward) playback moves each cursor by at most one key per step in O(1); a jump
/// falls back to a binary search. Contexts are small (4 bytes per track) and never shared
/// between players.
#[derive(Clone, Debug, Default)]
pub struct SamplingContext {
    clip_id: u64,
    cursors: Vec<u32>,
}

impl SamplingContext {
    /// An empty context (sized on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// A context sized for `clip`, so that sampling it never allocates.
    pub fn for_clip(clip: &Clip) -> Self {
        let mut c = Self::new();
        c.bind(clip);
        c
    }

    /// Sizes the context for `clip` and resets its cursors (allocates only when `clip` has more
    /// tracks than any clip this context has seen).
    pub fn bind(&mut self, clip: &Clip) {
        self.clip_id = clip.id();
        self.cursors.clear();
        self.cursors.resize(clip.tracks().len(), 0);
    }

    /// Makes room for `tracks` cursors without binding a clip.
    pub fn reserve(&mut self, tracks: usize) {
        self.cursors
            .reserve(tracks.saturating_sub(self.cursors.len()));
    }

    /// The key cursor of each track (the last key interval found; for inspection, or for a
    /// host that prefetches a crowd's contexts before sampling them).
    pub fn cursors(&self) -> &[u32] {
        &self.cursors
    }

    /// Id of the clip the cursors belong to (0 when unbound).
    pub fn clip_id(&self) -> u64 {
        self.clip_id
    }

    /// Forgets the cached cursors (the next sample binary-searches every track).
    pub fn reset(&mut self) {
        self.clip_id = 0;
    }

    /// Bytes of heap memory held.
    pub fn heap_bytes(&self) -> usize {
        self.cursors.capacity() * 4
    }
}

/// Where a time falls in a track's keys.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Key {
    /// Exactly key `k`'s value (before the first key, after the last, single key).
    At(usize),
    /// Between keys `k` and `k + 1` at parameter `u ∈ [0, 1)`, `times[k] ≤ t < times[k+1]`.
    Between(usize, f32),
}

/// Locates `t` in strictly increasing `times` (non-empty), starting from `*cursor` and updating
/// it. The interval found is always the canonical one (the largest `k` with `times[k] ≤ t`), so
/// the result does not depend on the cursor's previous value.
#[inline(always)]
pub(crate) fn locate(times: &[f32], cursor: &mut u32, t: f32) -> Key {
    let n = times.len();
    // Fast path: still inside the cached interval (the common case when playing). The interval
    // must satisfy the canonical rule, so k = 0 needs t strictly after the first key.
    if n >= 2 {
        let k = *cursor as usize;
        if k + 1 < n {
            let (t0, t1) = (times[k], times[k + 1]);
            if (t0 < t || (t0 == t && k > 0)) && t < t1 {
                return Key::Between(k, (t - t0) / (t1 - t0));
            }
        }
    }
    if n == 1 || t <= times[0] {
        return Key::At(0);
    }
    if t >= times[n - 1] {
        return Key::At(n - 1);
    }
    // Here n ≥ 2 and times[0] < t < times[n-1]: the answer k lies in 0..=n-2.
    let mut k = (*cursor as usize).min(n - 2);
    if times[k] <= t {
        if t >= times[k + 1] {
            k += 1;
            // k ≤ n-2 still, because t < times[n-1].
            if t >= times[k + 1] {
                k = search(times, t);
            }
        }
    } else {
        // t < times[k] with k ≥ 1 (t > times[0]).
        k -= 1;
        if t < times[k] {
            k = search(times, t);
        }
    }
    *cursor = k as u32;
    let (t0, t1) = (times[k], times[k + 1]);
    Key::Between(k, (t - t0) / (t1 - t0))
}

/// Largest `k` with `times[k] ≤ t`, for `times[0] < t < times[n-1]`.
#[inline]
fn search(times: &[f32], t: f32) -> usize {
    times.partition_point(|&x| x <= t) - 1
}

#[inline(always)]
fn hermite(u: f32) -> (f32, f32, f32, f32) {
    let u2 = u * u;
    let u3 = u2 * u;
    (
        2.0 * u3 - 3.0 * u2 + 1.0,
        u3 - 2.0 * u2 + u,
        -2.0 * u3 + 3.0 * u2,
        u3 - u2,
    )
}

#[inline(always)]
pub(crate) fn eval_vec3(track: &Track, clip: &Clip, cursor: &mut u32, t: f32) -> Vec3 {
    let key = locate(clip.track_times(track), cursor, t);
    eval_vec3_at(track, clip, key)
}

#[inline(always)]
fn eval_vec3_at(track: &Track, clip: &Clip, key: Key) -> Vec3 {
    let vals = &clip.vec3_values()[track.value_offset as usize..];
    let stride = track.value_stride as usize;
    let v = |e: usize| vals[e * stride];
    match (track.interpolation, key) {
        (Interpolation::CubicSpline, Key::At(k)) => v(3 * k + 1),
        (_, Key::At(k)) | (Interpolation::Step, Key::Between(k, _)) => v(k),
        (Interpolation::Linear, Key::Between(k, u)) => v(k).lerp(v(k + 1), u),
        (Interpolation::CubicSpline, Key::Between(k, u)) => {
            let times = clip.track_times(track);
            let td = times[k + 1] - times[k];
            let (h00, h10, h01, h11) = hermite(u);
            v(3 * k + 1) * h00
                + v(3 * k + 2) * (td * h10)
                + v(3 * k + 4) * h01
                + v(3 * k + 3) * (td * h11)
        }
    }
}

/// Terms of the slerp coefficient series below.
const SLERP_TERMS: usize = 12;

/// Per-term constants `(uᵢ, vᵢ)` of Eberly's series for `sin(tθ)/sin θ` in powers of
/// `cos θ − 1` (`uᵢ = 1/(i(2i+1))`, `vᵢ = i/(2i+1)`, `i = 1..=n`), the last term scaled by
/// `1 + μ` to absorb the truncated tail.
const SLERP_UV: [(f32, f32); SLERP_TERMS] = {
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
fn slerp_coefficient(t: f32, xm1: f32) -> f32 {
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
const BATCH: usize = 8;

/// Up to [`BATCH`] pending slerps of different tracks, evaluated together by [`slerp`]'s
/// arithmetic written lane by lane (bit-identical to calling [`slerp`] on each).
struct SlerpBatch {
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
    fn push(&mut self, target: u32, a: Quat, b: Quat, u: f32) -> bool {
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
    fn flush(&mut self, out: &mut [Quat]) {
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
fn slerp_coefficients(t: &[f32; BATCH], xm1: &[f32; BATCH]) -> [f32; BATCH] {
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
fn slerp_coefficients_at<const N: usize>(t: f32, xm1: &[f32; N]) -> [f32; N] {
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

#[inline(always)]
pub(crate) fn eval_quat(
    track: &Track,
    clip: &Clip,
    cursor: &mut u32,
    t: f32,
    mode: RotationMode,
) -> Quat {
    let key = locate(clip.track_times(track), cursor, t);
    eval_quat_at(track, clip, key, mode)
}

#[inline(always)]
fn eval_quat_at(track: &Track, clip: &Clip, key: Key, mode: RotationMode) -> Quat {
    let vals = &clip.quat_values()[track.value_offset as usize..];
    let stride = track.value_stride as usize;
    let v = |e: usize| vals[e * stride];
    match (track.interpolation, key) {
        (Interpolation::CubicSpline, Key::At(k)) => v(3 * k + 1),
        (_, Key::At(k)) | (Interpolation::Step, Key::Between(k, _)) => v(k),
        (Interpolation::Linear, Key::Between(k, u)) => match mode {
            RotationMode::Slerp => slerp(v(k), v(k + 1), u),
            RotationMode::Nlerp => nlerp(v(k), v(k + 1), u),
        },
        (Interpolation::CubicSpline, Key::Between(k, u)) => {
            let times = clip.track_times(track);
            let td = times[k + 1] - times[k];
            let (h00, h10, h01, h11) = hermite(u);
            let q = v(3 * k + 1) * h00
                + v(3 * k + 2) * (td * h10)
                + v(3 * k + 4) * h01
                + v(3 * k + 3) * (td * h11);
            let len2 = q.length_squared();
            if len2 > 1e-20 {
                q * len2.sqrt().recip()
            } else {
                v(3 * k + 1)
            }
        }
    }
}

fn eval_morph(track: &Track, clip: &Clip, key: Key, out: &mut [f32]) {
    let times = clip.track_times(track);
    let w = track.width as usize;
    let v = &clip.float_values()[track.value_offset as usize..];
    match (track.interpolation, key) {
        (Interpolation::CubicSpline, Key::At(k)) => {
            out.copy_from_slice(&v[(3 * k + 1) * w..(3 * k + 2) * w])
        }
        (_, Key::At(k)) | (Interpolation::Step, Key::Between(k, _)) => {
            out.copy_from_slice(&v[k * w..(k + 1) * w])
        }
        (Interpolation::Linear, Key::Between(k, u)) => {
            for (i, o) in out.iter_mut().enumerate() {
                let (a, b) = (v[k * w + i], v[(k + 1) * w + i]);
                *o = a * (1.0 - u) + b * u;
            }
        }
        (Interpolation::CubicSpline, Key::Between(k, u)) => {
            let td = times[k + 1] - times[k];
            let (h00, h10, h01, h11) = hermite(u);
            for (i, o) in out.iter_mut().enumerate() {
                let e = |el: usize| v[el * w + i];
                *o = e(3 * k + 1) * h00
                    + e(3 * k + 2) * (td * h10)
                    + e(3 * k + 4) * h01
                    + e(3 * k + 3) * (td * h11);
            }
        }
    }
}

fn check(clip: &Clip, skeleton: &Skeleton, time: f32, out: &LocalPose) -> Result<(), AnimError> {
    if !time.is_finite() {
        return Err(AnimError::BadSampleTime { time });
    }
    if clip.joint_end() > skeleton.len() {
        return Err(AnimError::ClipJointOutOfRange {
            clip: clip.name().to_owned(),
            joint: clip.joint_end() - 1,
            count: skeleton.len(),
        });
    }
    if clip.morph_end() > out.morph_weights.len() {
        return Err(AnimError::ClipMorphOutOfRange {
            clip: clip.name().to_owned(),
            end: clip.morph_end(),
            count: out.morph_weights.len(),
        });
    }
    for (what, found) in [
        ("sample: output translations", out.translations.len()),
        ("sample: output rotations", out.rotations.len()),
        ("sample: output scales", out.scales.len()),
    ] {
        if found != skeleton.len() {
            return Err(AnimError::SizeMismatch {
                what,
                expected: skeleton.len(),
                found,
            });
        }
    }
    Ok(())
}

#[inline(always)]
fn sample_into(
    clip: &Clip,
    skeleton: &Skeleton,
    cursors: &mut [u32],
    time: f32,
    mode: RotationMode,
    out: &mut LocalPose,
) {
    if !clip.covers_all_joints(skeleton.len()) {
        out.copy_joints_from(skeleton.rest());
    }
    if !clip.covers_all_morphs(out.morph_weights.len()) {
        out.morph_weights.fill(0.0);
    }
    let se = clip.ends()[2];
    let tracks = clip.tracks();
    let [runs_t, runs_r, runs_s] = clip.runs();
    // Tracks sharing one key array (see `ClipBuilder::build`) reuse the previous location:
    // `locate` is canonical, so this gives the same key and parameter bit for bit.
    let mut memo = Memo::default();
    for run in runs_t {
        sample_vec3_run(clip, run, cursors, &mut memo, time, &mut out.translations);
    }
    // Linear rotation tracks sampled alone are slerped in batches across tracks, so the
    // series' dependency chains of several tracks run side by side.
    let mut batch = SlerpBatch::default();
    for run in runs_r {
        if run.len > 1 {
            sample_quat_group(
                clip,
                run,
                cursors,
                &mut memo,
                time,
                mode,
                &mut out.rotations,
            );
            continue;
        }
        let i = run.start as usize;
        let tr = &tracks[i];
        let key = memo.locate(clip, tr, &mut cursors[i], time);
        match (mode, tr.interpolation, key) {
            (RotationMode::Slerp, Interpolation::Linear, Key::Between(k, u)) => {
                let v = &clip.quat_values()[tr.value_offset as usize + k..][..2];
                if batch.push(tr.target, v[0], v[1], u) {
                    batch.flush(&mut out.rotations);
                }
            }
            _ => out.rotations[tr.target as usize] = eval_quat_at(tr, clip, key, mode),
        }
    }
    batch.flush(&mut out.rotations);
    for run in runs_s {
        sample_vec3_run(clip, run, cursors, &mut memo, time, &mut out.scales);
    }
    for (i, tr) in tracks.iter().enumerate().skip(se) {
        let key = memo.locate(clip, tr, &mut cursors[i], time);
        let first = tr.target as usize;
        eval_morph(
            tr,
            clip,
            key,
            &mut out.morph_weights[first..first + tr.width as usize],
        );
    }
}

/// Samples one translation or scale run into `out` (indexed by joint). A group (see
/// [`crate::clip::Run`]) locates the time once (its first track's cursor stands for all) and
/// evaluates two contiguous rows of keys; the arithmetic is [`eval_vec3_at`]'s, so the result
/// is the same bit for bit.
#[inline(always)]
fn sample_vec3_run(
    clip: &Clip,
    run: &Run,
    cursors: &mut [u32],
    memo: &mut Memo,
    time: f32,
    out: &mut [Vec3],
) {
    let (i, tr, key, g) = locate_run(clip, run, cursors, memo, time);
    if g == 1 {
        out[tr.target as usize] = eval_vec3_at(tr, clip, key);
        return;
    }
    let (a, next) = group_rows(&clip.vec3_values()[tr.value_offset as usize..], tr, key, g);
    if run.dense {
        let out = &mut out[tr.target as usize..tr.target as usize + g];
        match next {
            Some((b, u)) => {
                for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
                    *o = a.lerp(*b, u);
                }
            }
            None => out.copy_from_slice(a),
        }
    } else {
        let group = &clip.tracks()[i..i + g];
        match next {
            Some((b, u)) => {
                for ((t, a), b) in group.iter().zip(a).zip(b) {
                    out[t.target as usize] = a.lerp(*b, u);
                }
            }
            None => {
                for (t, a) in group.iter().zip(a) {
                    out[t.target as usize] = *a;
                }
            }
        }
    }
}

/// Locates `time` for a run through its first track's cursor: that track's index, the track,
/// the key and the run length.
#[inline(always)]
fn locate_run<'a>(
    clip: &'a Clip,
    run: &Run,
    cursors: &mut [u32],
    memo: &mut Memo,
    time: f32,
) -> (usize, &'a Track, Key, usize) {
    let i = run.start as usize;
    let tr = &clip.tracks()[i];
    let key = memo.locate(clip, tr, &mut cursors[i], time);
    (i, tr, key, run.len as usize)
}

/// The rows of an interleaved group of `g` tracks (values from the group's first element)
/// that `key` needs: the row of key `k`, and for LINEAR between keys the row of `k + 1` with
/// the parameter.
#[inline(always)]
fn group_rows<'a, T>(
    vals: &'a [T],
    tr: &Track,
    key: Key,
    g: usize,
) -> (&'a [T], Option<(&'a [T], f32)>) {
    let row = |k: usize| &vals[k * g..k * g + g];
    match (tr.interpolation, key) {
        (Interpolation::Linear, Key::Between(k, u)) => (row(k), Some((row(k + 1), u))),
        (_, Key::At(k) | Key::Between(k, _)) => (row(k), None),
    }
}

/// Samples an interleaved group of rotation tracks into `out` (indexed by joint), as
/// [`sample_vec3_run`] does; slerps run 8 to 32 tracks at a time in lanes, with
/// [`slerp`]'s arithmetic.
#[inline(always)]
fn sample_quat_group(
    clip: &Clip,
    run: &Run,
    cursors: &mut [u32],
    memo: &mut Memo,
    time: f32,
    mode: RotationMode,
    out: &mut [Quat],
) {
    let (i, tr, key, g) = locate_run(clip, run, cursors, memo, time);
    let group = &clip.tracks()[i..i + g];
    let (a, next) = group_rows(&clip.quat_values()[tr.value_offset as usize..], tr, key, g);
    let Some((b, u)) = next else {
        for (t, a) in group.iter().zip(a) {
            out[t.target as usize] = *a;
        }
        return;
    };
    if mode == RotationMode::Nlerp {
        for ((t, a), b) in group.iter().zip(a).zip(b) {
            out[t.target as usize] = nlerp(*a, *b, u);
        }
        return;
    }
    let mut c = 0;
    while c < g {
        // Wide blocks give the polynomial's dependency chains (one per 8 lanes) room to run
        // side by side; lanes past the group's end compute on identities and are dropped.
        c += match g - c {
            r if r > 2 * BATCH => slerp_block::<{ 4 * BATCH }>(group, run, a, b, u, c, out),
            r if r > BATCH => slerp_block::<{ 2 * BATCH }>(group, run, a, b, u, c, out),
            _ => slerp_block::<BATCH>(group, run, a, b, u, c, out),
        };
    }
}

/// Slerps the group's tracks `c..` (at most `N`) at `u` in `N` lanes into `out`; returns how
/// many it did.
#[inline(always)]
fn slerp_block<const N: usize>(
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
fn slerp_lanes<const N: usize>(a: &[Quat; N], b: &[Quat; N], u: f32) -> [Quat; N] {
    let (xm1, far) = hemispheres(a, b);
    let ca = slerp_coefficients_at(1.0 - u, &xm1);
    let cb = slerp_coefficients_at(u, &xm1);
    combine(a, b, &ca, &cb, &far)
}

/// Per lane, [`slerp`]'s `|a·b| − 1` (clamped) and whether `b` lies in the far hemisphere.
#[inline(always)]
fn hemispheres<const N: usize>(a: &[Quat; N], b: &[Quat; N]) -> ([f32; N], [bool; N]) {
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
fn combine<const N: usize>(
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

/// The last located key array (by offset and count) and its result, within one sample call.
struct Memo {
    offset: u32,
    count: u32,
    cursor: u32,
    key: Key,
}

impl Default for Memo {
    fn default() -> Self {
        Self {
            offset: u32::MAX,
            count: 0,
            cursor: 0,
            key: Key::At(0),
        }
    }
}

impl Memo {
    #[inline(always)]
    fn locate(&mut self, clip: &Clip, tr: &Track, cursor: &mut u32, time: f32) -> Key {
        if tr.key_offset == self.offset && tr.key_count == self.count {
            *cursor = self.cursor;
            return self.key;
        }
        let key = locate(clip.track_times(tr), cursor, time);
        *self = Self {
            offset: tr.key_offset,
            count: tr.key_count,
            cursor: *cursor,
            key,
        };
        key
    }
}

/// Samples `clip` at `time` (seconds, clamped to each track's keys as glTF specifies) into
/// `out`, using and updating the cursors in `ctx`. Joints without a track get the skeleton's
/// rest transform; morph weights without a track get 0.
///
/// `out` must have `skeleton.len()` joints and at least `clip.morph_end()` morph weights.
/// The context is rebound (cursors reset) when it last sampled another clip; binding allocates
/// only if the clip has more tracks than the context has room for.
///
/// # Errors
/// [`AnimError::BadSampleTime`], [`AnimError::ClipJointOutOfRange`],
/// [`AnimError::ClipMorphOutOfRange`], [`AnimError::SizeMismatch`].
pub fn sample(
    clip: &Clip,
    skeleton: &Skeleton,
    ctx: &mut SamplingContext,
    time: f32,
    mode: RotationMode,
    out: &mut LocalPose,
) -> Result<(), AnimError> {
    check(clip, skeleton, time, out)?;
    if ctx.clip_id != clip.id() || ctx.cursors.len() != clip.tracks().len() {
        ctx.bind(clip);
    }
    sample_dispatch(clip, skeleton, &mut ctx.cursors, time, mode, out);
    Ok(())
}

sinew_math::dispatch_avx2! {
    /// [`sample_into`], compiled for AVX2 where the CPU has it (same bits either way); the
    /// AVX2 build runs the 8-lane slerps in one register.
    fn sample_dispatch(
        clip: &Clip,
        skeleton: &Skeleton,
        cursors: &mut [u32],
        time: f32,
        mode: RotationMode,
        out: &mut LocalPose,
    ) => sample_into
}

/// Samples without a context: every track is located by binary search. Gives bit-identical
/// results to [`sample`]; useful for one-off evaluations and as the reference in tests.
///
/// # Errors
/// As [`sample`].
pub fn sample_uncached(
    clip: &Clip,
    skeleton: &Skeleton,
    time: f32,
    mode: RotationMode,
    out: &mut LocalPose,
) -> Result<(), AnimError> {
    check(clip, skeleton, time, out)?;
    let [te, re, se] = clip.ends();
    let tracks = clip.tracks();
    if !clip.covers_all_joints(skeleton.len()) {
        out.copy_joints_from(skeleton.rest());
    }
    if !clip.covers_all_morphs(out.morph_weights.len()) {
        out.morph_weights.fill(0.0);
    }
    let fresh = |tr: &Track| -> u32 {
        let times = clip.track_times(tr);
        if times.len() >= 2 && time > times[0] && time < times[times.len() - 1] {
            search(times, time) as u32
        } else {
            0
        }
    };
    for tr in &tracks[..te] {
        out.translations[tr.target as usize] = eval_vec3(tr, clip, &mut fresh(tr), time);
    }
    for tr in &tracks[te..re] {
        out.rotations[tr.target as usize] = eval_quat(tr, clip, &mut fresh(tr), time, mode);
    }
    for tr in &tracks[re..se] {
        out.scales[tr.target as usize] = eval_vec3(tr, clip, &mut fresh(tr), time);
    }
    for tr in &tracks[se..] {
        let first = tr.target as usize;
        let key = locate(clip.track_times(tr), &mut fresh(tr), time);
        eval_morph(
            tr,
            clip,
            key,
            &mut out.morph_weights[first..first + tr.width as usize],
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The polynomial slerp against an f64 trigonometric slerp over the whole angle range,
    /// including keys 180° apart and nearly equal keys.
    #[test]
    fn polynomial_slerp_matches_trigonometric() {
        let axis_a = glam::DVec3::new(0.3, -0.8, 0.5).normalize();
        let axis_b = glam::DVec3::new(-0.6, 0.2, 0.77).normalize();
        let mut worst = 0.0f64;
        for i in 0..=400 {
            // Relative angle from 0 to 360° (beyond 180° the shortest arc flips sign).
            let angle = i as f64 / 400.0 * std::f64::consts::TAU;
            let qa = glam::DQuat::from_axis_angle(axis_a, 0.7);
            let qb = glam::DQuat::from_axis_angle(axis_b, angle) * qa;
            for j in 0..=20 {
                let u = j as f64 / 20.0;
                let got = slerp(qa.as_quat(), qb.as_quat(), u as f32).as_dquat();
                let (mut b, mut d) = (qb, qa.dot(qb));
                if d < 0.0 {
                    b = -b;
                    d = -d;
                }
                let th = d.min(1.0).acos();
                let want = if th < 1e-12 {
                    qa
                } else {
                    qa * (((1.0 - u) * th).sin() / th.sin()) + b * ((u * th).sin() / th.sin())
                };
                worst = worst.max((got - want).length());
            }
        }
        assert!(worst < 2e-6, "worst |Δq| = {worst:e}");
        // Exact at the keys.
        let (a, b) = (Quat::from_rotation_y(0.4), Quat::from_rotation_x(1.9));
        assert_eq!(slerp(a, b, 0.0), a);
        assert_eq!(slerp(a, b, 1.0), b);
    }
}
