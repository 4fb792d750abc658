//! [`SkinPalette`]: the per-skin joint transforms in every form the skinning kernels need.

use glam::{Affine3A, Mat3, Vec3};

use crate::{DualQuat, polar_decompose};

/// Tolerance beyond which a joint matrix counts as carrying scale or shear.
pub const STRETCH_EPS: f32 = 1e-5;

/// Skinning palette of one skin, in the layout `sinew-deform`'s kernels take; `sinew-anim`
/// fills it each frame with [`SkinPalette::set_from_matrices`].
///
/// For each joint `j`, `matrices[j] = model[joint] · inverse_bind[j] = [R_j S_j | t_j]`,
/// `dual_quats[j]` is the rigid part `(R_j, t_j)` and `stretch[j]` is `S_j` (the identity for
/// rigid joints). `dual_quats` and `stretch` either have the length of `matrices` or are
/// empty: a palette computed for matrix consumers only (`sinew_anim::compute_palette_parts`
/// with `PaletteParts::Matrices`, what the ECS does for characters no mesh skins with DQS)
/// skips them, and dual quaternion skinning of it fails with a named error.
#[derive(Clone, Debug, PartialEq)]
pub struct SkinPalette {
    /// Skinning matrices `model[joint] · inverse_bind`, one per skin joint.
    pub matrices: Vec<Affine3A>,
    /// Rigid part `(R_j, t_j)` of each matrix as a unit dual quaternion.
    pub dual_quats: Vec<DualQuat>,
    /// Symmetric stretch `S_j` of each matrix (`M_j = R_j S_j`); identity for rigid joints.
    /// Read only when `has_stretch` is true: `sinew_anim::compute_palette` does not rewrite
    /// it for frames where every joint is rigid (so rigid frames do not pay for the writes).
    pub stretch: Vec<Mat3>,
    /// Whether any joint has scale or shear beyond [`STRETCH_EPS`] (then DQS uses the
    /// two-phase method).
    pub has_stretch: bool,
}

impl SkinPalette {
    /// An identity palette of `n` joints.
    pub fn with_len(n: usize) -> Self {
        Self {
            matrices: vec![Affine3A::IDENTITY; n],
            dual_quats: vec![DualQuat::IDENTITY; n],
            stretch: vec![Mat3::IDENTITY; n],
            has_stretch: false,
        }
    }

    /// An identity palette of `n` matrices with no dual quaternions or stretches (the shape a
    /// matrices-only palette has; filling it whole later allocates them).
    pub fn matrices_only(n: usize) -> Self {
        Self {
            matrices: vec![Affine3A::IDENTITY; n],
            dual_quats: Vec::new(),
            stretch: Vec::new(),
            has_stretch: false,
        }
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.matrices.len()
    }

    /// Whether the palette has no joints.
    pub fn is_empty(&self) -> bool {
        self.matrices.is_empty()
    }

    /// Sets the matrices and recomputes dual quaternions, stretches and `has_stretch`.
    ///
    /// Allocates only when the length changes. A matrix whose 3×3 part is a rotation within
    /// [`STRETCH_EPS`] is taken as rigid; others are polar-decomposed.
    pub fn set_from_matrices(&mut self, m: &[Affine3A]) {
        let n = m.len();
        self.matrices.resize(n, Affine3A::IDENTITY);
        self.dual_quats.resize(n, DualQuat::IDENTITY);
        self.stretch.resize(n, Mat3::IDENTITY);
        self.matrices.copy_from_slice(m);
        let mut any = false;
        for ((a, dq), s) in m.iter().zip(&mut self.dual_quats).zip(&mut self.stretch) {
            let m3 = Mat3::from(a.matrix3);
            let t = Vec3::from(a.translation);
            if is_rotation(&m3) {
                *dq = DualQuat::from_rigid_affine(a);
                *s = Mat3::IDENTITY;
            } else {
                let (r, st) = polar_decompose(m3);
                *dq = DualQuat::from_rotation_translation(r, t);
                *s = st;
                any = true;
            }
        }
        self.has_stretch = any;
    }
}

/// Whether `m` is orthonormal with det +1 within [`STRETCH_EPS`].
fn is_rotation(m: &Mat3) -> bool {
    let g = m.transpose() * *m;
    g.abs_diff_eq(Mat3::IDENTITY, STRETCH_EPS) && m.determinant() > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn identity_palette() {
        let p = SkinPalette::with_len(3);
        assert_eq!(p.len(), 3);
        assert!(!p.has_stretch);
        assert_eq!(p.dual_quats[2], DualQuat::IDENTITY);
    }

    #[test]
    fn rigid_and_scaled_joints() {
        let rigid = Affine3A::from_rotation_translation(
            Quat::from_rotation_x(0.4),
            Vec3::new(1.0, 2.0, 3.0),
        );
        let scaled = Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 1.0, 1.0),
            Quat::from_rotation_z(0.3),
            Vec3::X,
        );
        let mut p = SkinPalette::with_len(0);
        p.set_from_matrices(&[rigid]);
        assert!(!p.has_stretch);
        assert!(p.dual_quats[0].to_affine().abs_diff_eq(rigid, 1e-5));
        p.set_from_matrices(&[rigid, scaled]);
        assert!(p.has_stretch);
        assert_eq!(p.len(), 2);
        // R S + t reproduces the matrix.
        let v = Vec3::new(0.3, -0.5, 0.8);
        let via = p.dual_quats[1].transform_point(p.stretch[1] * v);
        assert!((via - scaled.transform_point3(v)).length() < 1e-5);
        assert!(p.stretch[0].abs_diff_eq(Mat3::IDENTITY, 0.0));
    }
}
