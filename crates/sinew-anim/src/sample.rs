//! Sampling a clip into a [`LocalPose`], with per-track cached cursors.

use glam::{Quat, Vec3};

use crate::clip::{Clip, Interpolation, Run, Track};
use crate::error::AnimError;
use crate::pose::LocalPose;
use crate::skeleton::Skeleton;

mod keys;
mod slerp;

use keys::*;
pub(crate) use keys::{eval_quat, eval_vec3};
pub(crate) use slerp::nlerp;
use slerp::*;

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
