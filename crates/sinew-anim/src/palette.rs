//! Skinning palettes: `model[joint] · inverse_bind` per skin joint, with dual quaternions and
//! stretch matrices, in the [`SkinPalette`] layout sinew-deform's kernels take.

use glam::{Affine3A, Mat3, Mat3A, Vec3};
use sinew_math::{DualQuat, SkinPalette, palette::STRETCH_EPS, polar::polar_decompose};

use crate::error::AnimError;
use crate::skeleton::Skin;

#[cfg(target_arch = "x86_64")]
mod avx2;

/// Joints per SIMD block of [`compute_palette`].
const BLOCK: usize = 8;

/// Which parts of a [`SkinPalette`] [`compute_palette_parts`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PaletteParts {
    /// Matrices, dual quaternions and stretches: what every skinning method reads.
    #[default]
    All,
    /// Matrices and `has_stretch` only (what linear blend skinning reads); `dual_quats` and
    /// `stretch` are left empty (their capacity kept), so a dual quaternion consumer fails
    /// with a length error instead of reading stale values. It skips the rotation
    /// extraction and a third of the writes.
    Matrices,
}

/// [`compute_palette_parts`] with [`PaletteParts::All`].
///
/// # Errors
/// As [`compute_palette_parts`].
pub fn compute_palette(
    skin: &Skin,
    model: &[Affine3A],
    out: &mut SkinPalette,
) -> Result<(), AnimError> {
    compute_palette_parts(skin, model, PaletteParts::All, out)
}

/// Fills `out` for `skin` from model-space joint matrices (from [`crate::local_to_model`]):
/// `matrices[i] = model[skin.joints[i]] · skin.inverse_bind[i] = [R_i S_i | t_i]`,
/// `dual_quats[i]` the rigid part `(R_i, t_i)`, `stretch[i] = S_i` (identity when rigid; left as it was when no joint stretches) and
/// `has_stretch` whether any joint carries scale or shear beyond `STRETCH_EPS` (so rigid skins
/// skip the two-phase work). A matrix is rigid when `MᵀM = I` within `STRETCH_EPS` and
/// `det M > 0` (the rule of `SkinPalette::set_from_matrices`); a uniformly scaled rotation is
/// split directly (`R = M/k`, `S = k·I`); other matrices are polar-decomposed.
///
/// `out` is resized to the skin's joint count if needed (allocation only then). With
/// [`PaletteParts::Matrices`], only the matrices and `has_stretch` are written (the same
/// values as with [`PaletteParts::All`]) and `dual_quats` and `stretch` are emptied.
///
/// # Errors
/// [`AnimError::SkinJointOutOfRange`] when the skin names a joint beyond `model`.
pub fn compute_palette_parts(
    skin: &Skin,
    model: &[Affine3A],
    parts: PaletteParts,
    out: &mut SkinPalette,
) -> Result<(), AnimError> {
    let n = skin.len();
    // `Skin::new` gives every joint its matrix, and the fields are private.
    debug_assert_eq!(skin.inverse_binds().len(), n);
    if let Some((index, &j)) = skin
        .joints()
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
    let whole = parts == PaletteParts::All;
    if whole {
        if out.matrices.len() != n || out.dual_quats.len() != n || out.stretch.len() != n {
            out.matrices.resize(n, Affine3A::IDENTITY);
            out.dual_quats.resize(n, DualQuat::IDENTITY);
            out.stretch.resize(n, Mat3::IDENTITY);
        }
    } else {
        out.dual_quats.clear();
        out.stretch.clear();
        out.matrices.resize(n, Affine3A::IDENTITY);
    }
    // Whether stretches will probably be read: then rigid joints write their identity in the
    // main pass. Predicted from the last frame, so a steady animation (always rigid, or always
    // scaled) never classifies a joint twice; a wrong guess costs one fix-up pass below.
    let expect_stretch = whole && out.has_stretch;
    #[cfg(target_arch = "x86_64")]
    let cpu = sinew_math::Avx2Fma::detect();
    let mut any = false;
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = cpu
            && end - start == BLOCK
        {
            // SAFETY: `cpu` is an `Avx2Fma` token, which only detection of AVX2 and FMA
            // creates; joints validated against `model` above; the arrays the block writes
            // have n ≥ end entries.
            let done = unsafe {
                if whole {
                    avx2::block(
                        cpu,
                        start,
                        skin.joints(),
                        model,
                        skin.inverse_binds(),
                        &mut out.matrices,
                        &mut out.dual_quats,
                        &mut out.stretch,
                        expect_stretch,
                    )
                } else {
                    avx2::matrix_block(
                        cpu,
                        start,
                        skin.joints(),
                        model,
                        skin.inverse_binds(),
                        &mut out.matrices,
                    )
                }
            };
            if done {
                start = end;
                continue;
            }
        }
        any |= scalar_range(skin, model, out, start..end, whole, expect_stretch);
        start = end;
    }
    if any && whole && !expect_stretch {
        // Stretches are read now but rigid joints skipped theirs: they must be the identity.
        for (m, s) in out.matrices.iter().zip(&mut out.stretch) {
            if matches!(classify(&m.matrix3), Kind::Rigid) {
                *s = Mat3::IDENTITY;
            }
        }
    }
    out.has_stretch = any;
    Ok(())
}

/// The scalar palette for skin joints `range` (the matrices alone unless `whole`); returns
/// whether any of them stretches.
fn scalar_range(
    skin: &Skin,
    model: &[Affine3A],
    out: &mut SkinPalette,
    range: std::ops::Range<usize>,
    whole: bool,
    expect_stretch: bool,
) -> bool {
    let mut any = false;
    if !whole {
        for i in range {
            let a = model[skin.joints()[i] as usize] * skin.inverse_binds()[i];
            out.matrices[i] = a;
            any |= !matches!(classify(&a.matrix3), Kind::Rigid);
        }
        return any;
    }
    let iter = skin.joints()[range.clone()]
        .iter()
        .zip(&skin.inverse_binds()[range.clone()])
        .zip(
            out.matrices[range.clone()]
                .iter_mut()
                .zip(out.dual_quats[range.clone()].iter_mut())
                .zip(&mut out.stretch[range]),
        );
    for ((&j, ib), ((m, dq), s)) in iter {
        let a = model[j as usize] * *ib;
        *m = a;
        let t = Vec3::from(a.translation);
        match classify(&a.matrix3) {
            Kind::Rigid => {
                // As DualQuat::from_rigid_affine, inlined (this is the hot path). The stretch
                // is written only when stretches are going to be read (see `expect_stretch`).
                *dq = rigid_dq(renormalize(glam::Quat::from_mat3a(&a.matrix3)), t);
                if expect_stretch {
                    *s = Mat3::IDENTITY;
                }
            }
            Kind::Uniform(k) => {
                // M = (M / k) · (k I): the polar decomposition of a uniformly scaled rotation.
                let r = renormalize(glam::Quat::from_mat3a(&(a.matrix3 * k.recip())));
                *dq = rigid_dq(r, t);
                *s = Mat3::from_diagonal(Vec3::splat(k));
                any = true;
            }
            Kind::General => {
                let (r, st) = polar_decompose(Mat3::from(a.matrix3));
                *dq = DualQuat::from_rotation_translation(r, t);
                *s = st;
                any = true;
            }
        }
    }
    any
}

/// Unit length for a quaternion already within ~1e-5 of it (from a matrix that is rigid within
/// `STRETCH_EPS`): one Newton step for `1/|q|`, `q·(3 − |q|²)/2`, which leaves a norm error of
/// `¾δ²` for `|q|² = 1 + δ` (below 1e-9 here) without a square root or a division.
#[inline(always)]
fn renormalize(q: glam::Quat) -> glam::Quat {
    q * (1.5 - 0.5 * q.length_squared())
}

/// `real = r`, `dual = ½ (0, t) · r` (the layout of `DualQuat::from_rotation_translation`).
#[inline(always)]
fn rigid_dq(r: glam::Quat, t: Vec3) -> DualQuat {
    let tq = glam::Quat::from_xyzw(t.x, t.y, t.z, 0.0);
    DualQuat {
        real: r,
        dual: (tq * r) * 0.5,
    }
}

enum Kind {
    Rigid,
    Uniform(f32),
    General,
}

/// Rigid when `MᵀM = I` within `STRETCH_EPS` and `det M > 0`; uniformly scaled when
/// `MᵀM = k² I` (relative tolerance `STRETCH_EPS`) and `det M > 0`, which skips the general
/// polar decomposition; otherwise general.
#[inline]
fn classify(m: &Mat3A) -> Kind {
    let (c0, c1, c2) = (m.x_axis, m.y_axis, m.z_axis);
    if c0.dot(c1.cross(c2)) <= 0.0 {
        return Kind::General;
    }
    // The six distinct entries of MᵀM (it is symmetric).
    let (g00, g11, g22) = (c0.dot(c0), c1.dot(c1), c2.dot(c2));
    let off = c0.dot(c1).abs().max(c0.dot(c2).abs()).max(c1.dot(c2).abs());
    let diag = (g00 - 1.0)
        .abs()
        .max((g11 - 1.0).abs())
        .max((g22 - 1.0).abs());
    if diag <= STRETCH_EPS && off <= STRETCH_EPS {
        return Kind::Rigid;
    }
    let k2 = (g00 + g11 + g22) / 3.0;
    let tol = STRETCH_EPS * k2;
    let diag = (g00 - k2).abs().max((g11 - k2).abs()).max((g22 - k2).abs());
    if k2 > 0.0 && diag <= tol && off <= tol {
        Kind::Uniform(k2.sqrt())
    } else {
        Kind::General
    }
}
