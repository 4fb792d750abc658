//! Skinning palettes: `model[joint] · inverse_bind` per skin joint, with dual quaternions and
//! stretch matrices, in the [`SkinPalette`] layout sinew-deform's kernels take.

use glam::{Affine3A, Mat3, Vec3};
use sinew_math::{DualQuat, SkinPalette, palette::STRETCH_EPS, polar::polar_decompose};

use crate::error::AnimError;
use crate::skeleton::Skin;

/// Fills `out` for `skin` from model-space joint matrices (from [`crate::local_to_model`]):
/// `matrices[i] = model[skin.joints[i]] · skin.inverse_bind[i] = [R_i S_i | t_i]`,
/// `dual_quats[i]` the rigid part `(R_i, t_i)`, `stretch[i] = S_i` (identity when rigid) and
/// `has_stretch` whether any joint carries scale or shear beyond `STRETCH_EPS` (so rigid skins
/// skip the two-phase work). A matrix is rigid when `MᵀM = I` within `STRETCH_EPS` and
/// `det M > 0`; others are polar-decomposed (same rule as `SkinPalette::set_from_matrices`).
///
/// `out` is resized to the skin's joint count if needed (allocation only then).
///
/// # Errors
/// [`AnimError::SkinJointOutOfRange`] when the skin names a joint beyond `model`;
/// [`AnimError::InverseBindCount`] when the (public) skin fields disagree in length.
pub fn compute_palette(
    skin: &Skin,
    model: &[Affine3A],
    out: &mut SkinPalette,
) -> Result<(), AnimError> {
    let n = skin.joints.len();
    if skin.inverse_bind.len() != n {
        return Err(AnimError::InverseBindCount {
            joints: n,
            matrices: skin.inverse_bind.len(),
        });
    }
    if let Some((index, &j)) = skin
        .joints
        .iter()
        .enumerate()
        .find(|(_, j)| **j as usize >= model.len())
    {
        return Err(AnimError::SkinJointOutOfRange {
            index,
            joint: j as usize,
            count: model.len(),
        });
    }
    if out.matrices.len() != n || out.dual_quats.len() != n || out.stretch.len() != n {
        out.matrices.resize(n, Affine3A::IDENTITY);
        out.dual_quats.resize(n, DualQuat::IDENTITY);
        out.stretch.resize(n, Mat3::IDENTITY);
    }
    let mut any = false;
    let iter = skin.joints.iter().zip(&skin.inverse_bind).zip(
        out.matrices
            .iter_mut()
            .zip(out.dual_quats.iter_mut())
            .zip(&mut out.stretch),
    );
    for ((&j, ib), ((m, dq), s)) in iter {
        let a = model[j as usize] * *ib;
        *m = a;
        let m3 = Mat3::from(a.matrix3);
        let t = Vec3::from(a.translation);
        if is_rotation(&m3) {
            *dq = DualQuat::from_rigid_affine(&a);
            *s = Mat3::IDENTITY;
        } else {
            let (r, st) = polar_decompose(m3);
            *dq = DualQuat::from_rotation_translation(r, t);
            *s = st;
            any = true;
        }
    }
    out.has_stretch = any;
    Ok(())
}

#[inline]
fn is_rotation(m: &Mat3) -> bool {
    let g = m.transpose() * *m;
    g.abs_diff_eq(Mat3::IDENTITY, STRETCH_EPS) && m.determinant() > 0.0
}
