//! Sampling a clip into a [`LocalPose`], with per-track cached cursors.

use glam::{Quat, Vec3};

use crate::clip::{Clip, Interpolation, Track};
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
    let times = clip.track_times(track);
    let v = &clip.vec3_values()[track.value_offset as usize..];
    match (track.interpolation, locate(times, cursor, t)) {
        (Interpolation::CubicSpline, Key::At(k)) => v[3 * k + 1],
        (_, Key::At(k)) | (Interpolation::Step, Key::Between(k, _)) => v[k],
        (Interpolation::Linear, Key::Between(k, u)) => v[k].lerp(v[k + 1], u),
        (Interpolation::CubicSpline, Key::Between(k, u)) => {
            let td = times[k + 1] - times[k];
            let (h00, h10, h01, h11) = hermite(u);
            v[3 * k + 1] * h00
                + v[3 * k + 2] * (td * h10)
                + v[3 * k + 4] * h01
                + v[3 * k + 3] * (td * h11)
        }
    }
}

/// Shortest-arc spherical linear interpolation, following the glTF 2.0 specification's
/// reference implementation (nlerp when the keys are nearly equal).
#[inline(always)]
pub(crate) fn slerp(a: Quat, b: Quat, u: f32) -> Quat {
    let mut d = a.dot(b);
    let mut b = b;
    if d < 0.0 {
        b = -b;
        d = -d;
    }
    if d > 0.9995 {
        return (a * (1.0 - u) + b * u).normalize();
    }
    let theta0 = d.acos();
    let theta = u * theta0;
    let (s, c) = theta.sin_cos();
    let s0 = theta0.sin();
    a * (c - d * s / s0) + b * (s / s0)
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
    let times = clip.track_times(track);
    let v = &clip.quat_values()[track.value_offset as usize..];
    match (track.interpolation, locate(times, cursor, t)) {
        (Interpolation::CubicSpline, Key::At(k)) => v[3 * k + 1],
        (_, Key::At(k)) | (Interpolation::Step, Key::Between(k, _)) => v[k],
        (Interpolation::Linear, Key::Between(k, u)) => match mode {
            RotationMode::Slerp => slerp(v[k], v[k + 1], u),
            RotationMode::Nlerp => nlerp(v[k], v[k + 1], u),
        },
        (Interpolation::CubicSpline, Key::Between(k, u)) => {
            let td = times[k + 1] - times[k];
            let (h00, h10, h01, h11) = hermite(u);
            let q = v[3 * k + 1] * h00
                + v[3 * k + 2] * (td * h10)
                + v[3 * k + 4] * h01
                + v[3 * k + 3] * (td * h11);
            let len2 = q.length_squared();
            if len2 > 1e-20 {
                q * len2.sqrt().recip()
            } else {
                v[3 * k + 1]
            }
        }
    }
}

fn eval_morph(track: &Track, clip: &Clip, cursor: &mut u32, t: f32, out: &mut [f32]) {
    let times = clip.track_times(track);
    let w = track.width as usize;
    let v = &clip.float_values()[track.value_offset as usize..];
    match (track.interpolation, locate(times, cursor, t)) {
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
    let [te, re, se] = clip.ends();
    let tracks = clip.tracks();
    let (ct, rest) = cursors.split_at_mut(te);
    let (cr, rest) = rest.split_at_mut(re - te);
    let (cs, cm) = rest.split_at_mut(se - re);
    for (tr, c) in tracks[..te].iter().zip(ct) {
        out.translations[tr.target as usize] = eval_vec3(tr, clip, c, time);
    }
    for (tr, c) in tracks[te..re].iter().zip(cr) {
        out.rotations[tr.target as usize] = eval_quat(tr, clip, c, time, mode);
    }
    for (tr, c) in tracks[re..se].iter().zip(cs) {
        out.scales[tr.target as usize] = eval_vec3(tr, clip, c, time);
    }
    for (tr, c) in tracks[se..].iter().zip(cm) {
        let first = tr.target as usize;
        eval_morph(
            tr,
            clip,
            c,
            time,
            &mut out.morph_weights[first..first + tr.width as usize],
        );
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
    sample_into(clip, skeleton, &mut ctx.cursors, time, mode, out);
    Ok(())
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
        eval_morph(
            tr,
            clip,
            &mut fresh(tr),
            time,
            &mut out.morph_weights[first..first + tr.width as usize],
        );
    }
    Ok(())
}
