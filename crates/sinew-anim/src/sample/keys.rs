//! Locating a time in a track's keys (cached cursor or binary search) and evaluating one track
//! there: STEP, LINEAR and CUBICSPLINE for vectors, rotations (slerp or nlerp) and morph weights.

use glam::{Quat, Vec3};

use super::RotationMode;
use super::slerp::{nlerp, slerp};
use crate::clip::{Clip, Interpolation, Track};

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
pub(super) fn search(times: &[f32], t: f32) -> usize {
    times.partition_point(|&x| x <= t) - 1
}

#[inline(always)]
pub(super) fn hermite(u: f32) -> (f32, f32, f32, f32) {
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
pub(super) fn eval_vec3_at(track: &Track, clip: &Clip, key: Key) -> Vec3 {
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
pub(super) fn eval_quat_at(track: &Track, clip: &Clip, key: Key, mode: RotationMode) -> Quat {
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

pub(super) fn eval_morph(track: &Track, clip: &Clip, key: Key, out: &mut [f32]) {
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
