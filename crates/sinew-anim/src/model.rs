//! Local-to-model: concatenating local joint transforms down the hierarchy.

use glam::Affine3A;

use crate::error::AnimError;
use crate::pose::LocalPose;
use crate::skeleton::{NO_PARENT, Skeleton};

#[cfg(target_arch = "x86_64")]
mod avx2;

/// Computes model-space joint matrices: `out[i] = out[parent[i]] · local[i]`, and for roots
/// `out[i] = root · local[i]` (`root` defaults to identity). One forward pass, because the
/// skeleton's parents precede their children. No allocation.
///
/// # Errors
/// [`AnimError::SizeMismatch`] when `local` or `out` does not have `skeleton.len()` joints;
/// [`AnimError::NonFiniteRoot`].
pub fn local_to_model(
    skeleton: &Skeleton,
    local: &LocalPose,
    root: Option<&Affine3A>,
    out: &mut [Affine3A],
) -> Result<(), AnimError> {
    let n = skeleton.len();
    if local.translations.len() != n || !local.is_consistent() {
        return Err(AnimError::SizeMismatch {
            what: "local_to_model: local pose joints",
            expected: n,
            found: local.len(),
        });
    }
    if out.len() != n {
        return Err(AnimError::SizeMismatch {
            what: "local_to_model: output matrices",
            expected: n,
            found: out.len(),
        });
    }
    let root = root.copied().unwrap_or(Affine3A::IDENTITY);
    if !root.is_finite() {
        return Err(AnimError::NonFiniteRoot);
    }
    concatenate(skeleton, local, &root, out);
    Ok(())
}

sinew_math::dispatch_avx2! {
    /// [`concatenate_body`], compiled for AVX2 where the CPU has it (same bits either way).
    fn concatenate(skeleton: &Skeleton, local: &LocalPose, root: &Affine3A, out: &mut [Affine3A]) => concatenate_body
}

/// The pass of [`local_to_model`] over validated inputs.
#[inline(always)]
fn concatenate_body(skeleton: &Skeleton, local: &LocalPose, root: &Affine3A, out: &mut [Affine3A]) {
    let n = skeleton.len();
    let parents = skeleton.parents();
    let (t, r, s) = (
        &local.translations[..n],
        &local.rotations[..n],
        &local.scales[..n],
    );
    let out = &mut out[..n];
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = sinew_math::Avx2Fma::detect() {
        // Two passes: the local matrices 8 joints at a time (independent of each other), then
        // the chain of products in place; the same bits as the single pass below.
        let blocks = avx2::local_blocks(cpu, t, r, s, out);
        for i in blocks..n {
            out[i] = Affine3A::from_scale_rotation_translation(s[i], r[i], t[i]);
        }
        avx2::chain(cpu, skeleton, root, out);
        return;
    }
    for i in 0..n {
        let l = Affine3A::from_scale_rotation_translation(s[i], r[i], t[i]);
        let p = parents[i];
        out[i] = if p == NO_PARENT {
            *root * l
        } else {
            // Parents precede children (Skeleton invariant), so out[p] is already computed.
            out[p as usize] * l
        };
    }
}
