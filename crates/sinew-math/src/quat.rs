//! Quaternion functions glam lacks: `log`, `exp`, `pow`, angle between, slerp as a power,
//! weighted n-way blending and normalised lerp.
//!
//! All functions take and return unit quaternions unless stated otherwise. `q` and `-q` are the
//! same rotation; `log`/`exp`/`pow` act on the quaternion itself (so `pow(-q, t)` is not
//! `pow(q, t)`), while [`slerp_pow`], [`blend`] and [`nlerp`] pick the shortest arc.

use glam::{Quat, Vec3, Vec4};

/// Below this vector-part length a quaternion is treated as (±) identity in `log`.
const LOG_EPS: f32 = 1e-7;

/// Logarithm of a unit quaternion: `(cos θ/2, sin θ/2 · axis) ↦ (θ/2) · axis`.
///
/// The half angle is `atan2(|v|, w)` in `[0, π]`, so `exp(log(q)) == q` for every unit `q`,
/// including those with `w < 0` (whose half angle exceeds π/2). For `q = -1` the axis is
/// arbitrary and `(π, 0, 0)` is returned.
pub fn log(q: Quat) -> Vec3 {
    let v = Vec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < LOG_EPS {
        if q.w > 0.0 {
            // atan2(s, w) / s -> 1 / w as s -> 0.
            v / q.w
        } else {
            Vec3::new(std::f32::consts::PI, 0.0, 0.0)
        }
    } else {
        v * (s.atan2(q.w) / s)
    }
}

/// Exponential of a pure quaternion `(0, v)`: `cos |v| + (v / |v|) sin |v|`. Inverse of [`log`].
pub fn exp(v: Vec3) -> Quat {
    let theta = v.length();
    let (sin, cos) = theta.sin_cos();
    // sin θ / θ with its Taylor series near 0 (the direct quotient loses digits there).
    let sinc = if theta < 1e-4 {
        1.0 - theta * theta / 6.0
    } else {
        sin / theta
    };
    Quat::from_xyzw(v.x * sinc, v.y * sinc, v.z * sinc, cos)
}

/// Power of a unit quaternion: `exp(t · log q)`. Rotates by `t` times the angle of `q` about
/// its axis (following `q` itself, not the shortest arc).
pub fn pow(q: Quat, t: f32) -> Quat {
    exp(log(q) * t)
}

/// Angle in `[0, π]` of the rotation taking `a` to `b` (sign-independent: `a` and `-a` agree).
///
/// Computed as `2 atan2(|vec(b a*)|, |w(b a*)|)`, accurate for small and large angles alike.
pub fn angle_between(a: Quat, b: Quat) -> f32 {
    let d = b * a.conjugate();
    let s = Vec3::new(d.x, d.y, d.z).length();
    2.0 * s.atan2(d.w.abs())
}

/// Spherical linear interpolation written as a power: `(q2 q1*)^t q1` on the shortest arc
/// (the relative rotation is sign-flipped to `w ≥ 0` first). Equals glam's `Quat::slerp`.
pub fn slerp_pow(q1: Quat, q2: Quat, t: f32) -> Quat {
    let mut d = q2 * q1.conjugate();
    if d.w < 0.0 {
        d = -d;
    }
    (pow(d, t) * q1).normalize()
}

/// Index of the largest weight, the first one on ties; 0 for an empty slice.
///
/// This is Sinew's pivot rule for hemisphere alignment: it depends only on the weights, not on
/// the order in which influences are listed (up to exact ties).
pub fn pivot_index(weights: &[f32]) -> usize {
    let mut best = 0;
    let mut best_w = f32::NEG_INFINITY;
    for (i, &w) in weights.iter().enumerate() {
        if w > best_w {
            best = i;
            best_w = w;
        }
    }
    best
}

/// Weighted n-way blend: every quaternion is sign-aligned to the pivot (the one with the
/// largest weight, see [`pivot_index`]) so that its dot product with the pivot is `≥ 0`, the
/// weighted sum is taken and normalised.
///
/// Uses `min(quats.len(), weights.len())` entries. Returns identity if the sum vanishes
/// (no entries, all-zero weights, or exactly cancelling rotations).
pub fn blend(quats: &[Quat], weights: &[f32]) -> Quat {
    let n = quats.len().min(weights.len());
    if n == 0 {
        return Quat::IDENTITY;
    }
    let pivot = Vec4::from(quats[pivot_index(&weights[..n])]);
    let mut sum = Vec4::ZERO;
    for (q, &w) in quats[..n].iter().zip(&weights[..n]) {
        let q = Vec4::from(*q);
        let w = if q.dot(pivot) < 0.0 { -w } else { w };
        sum += q * w;
    }
    let len = sum.length();
    if len > 1e-12 && len.is_finite() {
        Quat::from_vec4(sum / len)
    } else {
        Quat::IDENTITY
    }
}

/// Normalised linear interpolation on the shortest arc: `b` is negated if `a · b < 0`.
pub fn nlerp(a: Quat, b: Quat, t: f32) -> Quat {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    let v = Vec4::from(a) * (1.0 - t) + Vec4::from(b) * t;
    let len = v.length();
    if len > 1e-12 {
        Quat::from_vec4(v / len)
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, PI};

    fn close(a: Quat, b: Quat, eps: f32) -> bool {
        (Vec4::from(a) - Vec4::from(b)).abs().max_element() < eps
    }

    #[test]
    fn log_of_quarter_turn() {
        let q = Quat::from_rotation_z(FRAC_PI_2);
        let l = log(q);
        assert!((l - Vec3::new(0.0, 0.0, FRAC_PI_2 / 2.0)).length() < 1e-6);
    }

    #[test]
    fn log_identity_and_minus_identity() {
        assert_eq!(log(Quat::IDENTITY), Vec3::ZERO);
        let l = log(-Quat::IDENTITY);
        assert!((l.length() - PI).abs() < 1e-6);
        assert!(close(exp(l), -Quat::IDENTITY, 1e-6));
    }

    #[test]
    fn exp_small_vector() {
        let q = exp(Vec3::new(1e-6, 0.0, 0.0));
        assert!((q.x - 1e-6).abs() < 1e-12 && (q.w - 1.0).abs() < 1e-7);
    }

    #[test]
    fn pow_half_of_rotation() {
        let q = Quat::from_rotation_y(1.2);
        assert!(close(pow(q, 0.5), Quat::from_rotation_y(0.6), 1e-6));
        assert!(close(pow(q, 0.0), Quat::IDENTITY, 1e-7));
        assert!(close(pow(q, 1.0), q, 1e-6));
    }

    #[test]
    fn angle_between_is_sign_independent() {
        let a = Quat::from_rotation_x(0.3);
        let b = Quat::from_rotation_x(1.0);
        assert!((angle_between(a, b) - 0.7).abs() < 1e-6);
        assert!((angle_between(a, -b) - 0.7).abs() < 1e-6);
        assert!((angle_between(Quat::IDENTITY, Quat::from_rotation_z(PI)) - PI).abs() < 1e-6);
    }

    #[test]
    fn pivot_is_first_largest() {
        assert_eq!(pivot_index(&[0.2, 0.4, 0.4]), 1);
        assert_eq!(pivot_index(&[0.7, 0.3]), 0);
        assert_eq!(pivot_index(&[]), 0);
    }

    #[test]
    fn blend_aligns_to_pivot() {
        // Two nearby rotations, one stored with the opposite sign: the blend is their middle.
        let a = Quat::from_rotation_z(0.2);
        let b = -Quat::from_rotation_z(0.4);
        let m = blend(&[a, b], &[0.5, 0.5]);
        assert!(angle_between(m, Quat::from_rotation_z(0.3)) < 1e-5);
        // The result follows the pivot's sign.
        let m = blend(&[a, b], &[0.4, 0.6]);
        assert!(m.dot(b) > 0.0);
    }

    #[test]
    fn blend_of_nothing_is_identity() {
        assert_eq!(blend(&[], &[]), Quat::IDENTITY);
        assert_eq!(blend(&[Quat::from_rotation_x(1.0)], &[0.0]), Quat::IDENTITY);
    }

    #[test]
    fn nlerp_shortest_arc() {
        let a = Quat::from_rotation_x(0.0);
        let b = -Quat::from_rotation_x(0.5);
        let m = nlerp(a, b, 0.5);
        assert!(angle_between(m, Quat::from_rotation_x(0.25)) < 1e-5);
        assert!(m.w > 0.0);
    }
}
