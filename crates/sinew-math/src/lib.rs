//! Sinew math: the rotation and rigid-motion algebra glam lacks, on glam `f32` types.
//!
//! - [`quat`]: quaternion `log`/`exp`/`pow`, angle between, slerp written as `(q2 q1*)^t q1`,
//!   hemisphere-aligned n-way blending with a documented pivot rule.
//! - [`DualQuat`]: unit dual quaternions for rigid transforms (composition, conjugates, norm,
//!   screw interpolation, dual linear blending as used by dual quaternion skinning).
//! - [`polar`]: polar decomposition `M = R·S` of a 3×3 into a rotation and a symmetric stretch,
//!   for skinning bones that carry scale or shear.
//! - [`SkinPalette`]: the per-skin palette (matrices, dual quaternions, stretches) that the
//!   skinning kernels of `sinew-deform` consume.
//!
//! Conventions: column vectors, right-handed, quaternions `(x, y, z, w)` as in glam, and
//! `(a * b)` applies `b` first. This crate knows nothing of skeletons, meshes, files or threads.

pub mod dual_quat;
pub mod palette;
pub mod polar;
pub mod quat;
#[cfg(target_arch = "x86_64")]
pub mod simd;

pub use dual_quat::DualQuat;
pub use palette::SkinPalette;
pub use polar::polar_decompose;

/// Whether this CPU has AVX2 and FMA, which Sinew's 8-wide kernels (skinning, palettes,
/// lattices, image warps) need; they are chosen at run time from this, never at compile time,
/// so one binary runs everywhere. Cached by the standard library after the first call.
pub fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
