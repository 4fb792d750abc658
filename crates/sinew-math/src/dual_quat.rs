//! Dual quaternions `q̂ = real + ε·dual` for rigid transforms `x ↦ R x + t`, with
//! `real` the rotation and `dual = ½ (0, t) · real`.

use bytemuck::{Pod, Zeroable};
use glam::{Affine3A, Mat3, Mat4, Quat, Vec3, Vec4};

use crate::quat;

/// A dual quaternion `real + ε·dual`; unit ones represent rigid transforms.
///
/// `#[repr(C)]` and `Pod` so palettes can be uploaded as raw bytes (8 floats: real xyzw, dual xyzw).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct DualQuat {
    /// Rotation part `q0` (unit for rigid transforms).
    pub real: Quat,
    /// Translation part `qε = ½ (0, t) q0`.
    pub dual: Quat,
}

#[inline]
fn q4(q: Quat) -> Vec4 {
    Vec4::from(q)
}

impl Default for DualQuat {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl DualQuat {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        real: Quat::IDENTITY,
        dual: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
    };

    /// The transform `x ↦ r x + t` (`r` assumed unit).
    pub fn from_rotation_translation(r: Quat, t: Vec3) -> Self {
        let tq = Quat::from_xyzw(t.x, t.y, t.z, 0.0);
        Self {
            real: r,
            dual: Quat::from_vec4(q4(tq * r) * 0.5),
        }
    }

    /// From an affine transform whose 3×3 part is assumed to be a rotation; the rotation is
    /// read with glam's `Quat::from_mat3a` and renormalised. Use [`crate::polar_decompose`]
    /// first if the matrix may carry scale or shear.
    pub fn from_rigid_affine(a: &Affine3A) -> Self {
        let r = Quat::from_mat3a(&a.matrix3).normalize();
        Self::from_rotation_translation(r, Vec3::from(a.translation))
    }

    /// From a 4×4 matrix whose upper 3×3 is assumed to be a rotation (last row `0 0 0 1`).
    pub fn from_rigid_mat4(m: &Mat4) -> Self {
        let r = Quat::from_mat3(&Mat3::from_mat4(*m)).normalize();
        Self::from_rotation_translation(r, m.w_axis.truncate())
    }

    /// The equivalent affine transform (the dual quaternion is normalised first).
    pub fn to_affine(&self) -> Affine3A {
        let n = self.normalize();
        Affine3A::from_rotation_translation(n.real, n.translation())
    }

    /// The equivalent 4×4 matrix (the dual quaternion is normalised first).
    pub fn to_mat4(&self) -> Mat4 {
        let n = self.normalize();
        Mat4::from_rotation_translation(n.real, n.translation())
    }

    /// The rotation part (the real quaternion, as stored).
    pub fn rotation(&self) -> Quat {
        self.real
    }

    /// The translation `t = 2 · vec(dual · real*)` (assumes `|real| = 1`).
    pub fn translation(&self) -> Vec3 {
        let t = self.dual * self.real.conjugate();
        Vec3::new(t.x, t.y, t.z) * 2.0
    }

    /// Composition: `(a.mul(b))` applies `b` first, then `a` (same as `a * b`).
    #[allow(clippy::should_implement_trait)] // the agreed API names it `mul`; `Mul` is implemented too
    pub fn mul(self, rhs: Self) -> Self {
        Self {
            real: self.real * rhs.real,
            dual: Quat::from_vec4(q4(self.real * rhs.dual) + q4(self.dual * rhs.real)),
        }
    }

    /// Quaternion conjugate of both parts, `(real*, dual*)`: for a unit dual quaternion this is
    /// the inverse transform.
    pub fn conjugate(self) -> Self {
        Self {
            real: self.real.conjugate(),
            dual: self.dual.conjugate(),
        }
    }

    /// Dual-number conjugate `real − ε·dual`.
    pub fn dual_conjugate(self) -> Self {
        Self {
            real: self.real,
            dual: -self.dual,
        }
    }

    /// The norm as a dual number `(|real|, real·dual / |real|)`; `(1, 0)` for unit ones.
    pub fn norm(&self) -> (f32, f32) {
        let a = self.real.length();
        let b = if a > 0.0 {
            q4(self.real).dot(q4(self.dual)) / a
        } else {
            0.0
        };
        (a, b)
    }

    /// Divides by the dual-number norm, giving `|real| = 1` and `real·dual = 0`.
    ///
    /// This is `real/|real|` and `dual/|real|` with the component of the dual part along the
    /// real part removed; that component does not affect the transform, so the result maps
    /// points exactly like Kavan's `c0 = b0/‖b0‖, cε = bε/‖b0‖`. A zero real part yields identity.
    pub fn normalize(self) -> Self {
        let r = q4(self.real);
        let d = q4(self.dual);
        let len2 = r.length_squared();
        if len2.is_nan() || len2 <= 1e-24 || !len2.is_finite() {
            return Self::IDENTITY;
        }
        let inv = len2.sqrt().recip();
        let rn = r * inv;
        let dn = d * inv;
        Self {
            real: Quat::from_vec4(rn),
            dual: Quat::from_vec4(dn - rn * rn.dot(dn)),
        }
    }

    /// Whether `| |real| − 1 | ≤ eps` and `|real · dual| ≤ eps`.
    pub fn is_unit(&self, eps: f32) -> bool {
        (self.real.length() - 1.0).abs() <= eps && q4(self.real).dot(q4(self.dual)).abs() <= eps
    }

    /// Applies the rigid transform to a point (Kavan 2008):
    /// `p + 2 d0 × (d0 × p + a0 p) + 2 (a0 dε − aε d0 + d0 × dε)`. Assumes `|real| = 1`.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        let a0 = self.real.w;
        let d0 = Vec3::new(self.real.x, self.real.y, self.real.z);
        let ae = self.dual.w;
        let de = Vec3::new(self.dual.x, self.dual.y, self.dual.z);
        p + 2.0 * d0.cross(d0.cross(p) + a0 * p) + 2.0 * (a0 * de - ae * d0 + d0.cross(de))
    }

    /// Applies the rotation only (for directions and normals). Assumes `|real| = 1`.
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        let a0 = self.real.w;
        let d0 = Vec3::new(self.real.x, self.real.y, self.real.z);
        v + 2.0 * d0.cross(d0.cross(v) + a0 * v)
    }

    /// Screw linear interpolation `a (a* b)^t` on the shortest path (`b` is negated when
    /// `a.real · b.real < 0`). Returns `a` at `t = 0` and `b` (up to sign) at `t = 1`.
    pub fn sclerp(a: Self, b: Self, t: f32) -> Self {
        let b = if a.real.dot(b.real) < 0.0 {
            Self {
                real: -b.real,
                dual: -b.dual,
            }
        } else {
            b
        };
        a.mul(a.conjugate().mul(b).pow(t)).normalize()
    }

    /// Power of a unit dual quaternion: the screw motion (rotation about an axis line plus a
    /// slide along it) scaled by `t`. Follows the real part's own sign, like [`quat::pow`].
    pub fn pow(self, t: f32) -> Self {
        let n = self.normalize();
        let r = n.real;
        let trans = n.translation();
        let v = Vec3::new(r.x, r.y, r.z);
        let s = v.length();
        let rt = quat::pow(r, t);
        if s < 1e-6 || (r.w < 0.0 && s < 1e-3) {
            // No well-defined screw axis: rotation (almost) the identity, a pure slide.
            return Self::from_rotation_translation(rt, trans * t);
        }
        let axis = v / s;
        let half = s.atan2(r.w);
        // Split t into the slide along the axis and the part perpendicular to it, then find the
        // point c on the axis line (perpendicular to the axis): t_perp = (I − R) c.
        let along = trans.dot(axis);
        let perp = trans - along * axis;
        let cot = half.cos() / half.sin();
        let c = 0.5 * (perp + cot * axis.cross(perp));
        let moved = c - rt * c + axis * (along * t);
        Self::from_rotation_translation(rt, moved)
    }

    /// Dual linear blending (Kavan 2008): every dual quaternion is sign-aligned so that its
    /// real part has a non-negative dot product with the pivot's (the one with the largest
    /// weight, see [`quat::pivot_index`]), the weighted sum is taken and normalised (see
    /// [`DualQuat::normalize`]). Uses `min(dqs.len(), weights.len())` entries; identity when
    /// the sum's real part vanishes.
    pub fn blend(dqs: &[Self], weights: &[f32]) -> Self {
        let n = dqs.len().min(weights.len());
        if n == 0 {
            return Self::IDENTITY;
        }
        let pivot = q4(dqs[quat::pivot_index(&weights[..n])].real);
        let mut r = Vec4::ZERO;
        let mut d = Vec4::ZERO;
        for (dq, &w) in dqs[..n].iter().zip(&weights[..n]) {
            let w = if q4(dq.real).dot(pivot) < 0.0 { -w } else { w };
            r += q4(dq.real) * w;
            d += q4(dq.dual) * w;
        }
        Self {
            real: Quat::from_vec4(r),
            dual: Quat::from_vec4(d),
        }
        .normalize()
    }
}

impl std::ops::Mul for DualQuat {
    type Output = Self;
    /// Composition: `a * b` applies `b` first, then `a`.
    fn mul(self, rhs: Self) -> Self {
        DualQuat::mul(self, rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_2;

    #[test]
    fn point_transform_matches_affine() {
        let r = Quat::from_rotation_z(FRAC_PI_2);
        let t = Vec3::new(1.0, 2.0, 3.0);
        let dq = DualQuat::from_rotation_translation(r, t);
        let p = Vec3::new(1.0, 0.0, 0.0);
        // Rotating x by 90° about z gives y, then translate.
        assert!((dq.transform_point(p) - Vec3::new(1.0, 3.0, 3.0)).length() < 1e-6);
        assert!((dq.transform_vector(p) - Vec3::Y).length() < 1e-6);
        assert!((dq.translation() - t).length() < 1e-6);
        assert!(dq.is_unit(1e-6));
    }

    #[test]
    fn composition_order() {
        let a = DualQuat::from_rotation_translation(Quat::from_rotation_x(0.5), Vec3::X);
        let b = DualQuat::from_rotation_translation(Quat::from_rotation_y(0.3), Vec3::Z);
        let p = Vec3::new(0.3, -0.2, 0.9);
        let ab = a * b;
        let expect = a.transform_point(b.transform_point(p));
        assert!((ab.transform_point(p) - expect).length() < 1e-5);
        let m = a.to_affine() * b.to_affine();
        assert!((m.transform_point3(p) - expect).length() < 1e-5);
    }

    #[test]
    fn conjugate_is_inverse() {
        let a = DualQuat::from_rotation_translation(
            Quat::from_rotation_x(0.5),
            Vec3::new(1.0, 2.0, 0.5),
        );
        let id = a * a.conjugate();
        assert!((Vec4::from(id.real) - Vec4::from(Quat::IDENTITY)).length() < 1e-6);
        assert!(Vec4::from(id.dual).length() < 1e-6);
        assert_eq!(a.dual_conjugate().dual, -a.dual);
    }

    #[test]
    fn normalize_gives_unit() {
        let a = DualQuat {
            real: Quat::from_xyzw(0.3, 0.1, -0.2, 2.0),
            dual: Quat::from_xyzw(0.5, -1.0, 0.25, 0.7),
        };
        let (na, _) = a.norm();
        assert!((na - a.real.length()).abs() < 1e-6);
        let n = a.normalize();
        assert!(n.is_unit(1e-6));
        let (x, y) = n.norm();
        assert!((x - 1.0).abs() < 1e-6 && y.abs() < 1e-6);
    }

    #[test]
    fn matrices_round_trip() {
        let r = Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0);
        let t = Vec3::new(-1.0, 0.5, 4.0);
        let a = Affine3A::from_rotation_translation(r, t);
        let dq = DualQuat::from_rigid_affine(&a);
        assert!(dq.to_affine().abs_diff_eq(a, 1e-5));
        let m = Mat4::from_rotation_translation(r, t);
        let dq2 = DualQuat::from_rigid_mat4(&m);
        assert!(dq2.to_mat4().abs_diff_eq(m, 1e-5));
    }

    #[test]
    fn pow_half_screw() {
        // A quarter turn about the z axis through (1, 0, 0), plus a slide of 2 along z.
        let c = Vec3::new(1.0, 0.0, 0.0);
        let r = Quat::from_rotation_z(FRAC_PI_2);
        let t = c - r * c + Vec3::new(0.0, 0.0, 2.0);
        let dq = DualQuat::from_rotation_translation(r, t);
        let h = dq.pow(0.5);
        let rh = Quat::from_rotation_z(FRAC_PI_2 / 2.0);
        let th = c - rh * c + Vec3::new(0.0, 0.0, 1.0);
        assert!((h.translation() - th).length() < 1e-5);
        assert!(quat::angle_between(h.real, rh) < 1e-5);
        // Applying the half twice gives the whole.
        let p = Vec3::new(0.2, 0.7, -0.4);
        assert!(((h * h).transform_point(p) - dq.transform_point(p)).length() < 1e-5);
    }

    #[test]
    fn pow_pure_translation() {
        let dq = DualQuat::from_rotation_translation(Quat::IDENTITY, Vec3::new(2.0, 0.0, -4.0));
        let h = dq.pow(0.25);
        assert!((h.translation() - Vec3::new(0.5, 0.0, -1.0)).length() < 1e-6);
    }

    #[test]
    fn blend_of_two_translations_is_average() {
        let a = DualQuat::from_rotation_translation(Quat::IDENTITY, Vec3::X);
        let b = DualQuat::from_rotation_translation(Quat::IDENTITY, Vec3::Y);
        let m = DualQuat::blend(&[a, b], &[0.25, 0.75]);
        assert!((m.translation() - Vec3::new(0.25, 0.75, 0.0)).length() < 1e-6);
        assert_eq!(DualQuat::blend(&[], &[]), DualQuat::IDENTITY);
    }

    #[test]
    fn pod_layout() {
        let dq = DualQuat::IDENTITY;
        let bytes: &[u8] = bytemuck::bytes_of(&dq);
        assert_eq!(bytes.len(), 32);
        let f: &[f32] = bytemuck::cast_slice(bytes);
        assert_eq!(f, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    }
}
