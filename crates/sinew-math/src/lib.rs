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
#[inline]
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

/// Defines a function that runs an `#[inline(always)]` body compiled twice: for AVX2+FMA,
/// chosen at run time when [`simd_available`] says the CPU has them, and for the baseline
/// otherwise. The code is the same and Rust never fuses or reorders float operations, so both
/// builds give the same bits; the AVX2 build gets 8-wide auto-vectorised loops and
/// three-operand (VEX) forms of glam's SSE code.
///
/// ```
/// #[inline(always)]
/// fn sum_body(x: &[f32]) -> f32 { x.iter().sum() }
/// sinew_math::dispatch_avx2! {
///     /// Sum of `x`.
///     pub fn sum(x: &[f32]) -> f32 => sum_body
/// }
/// assert_eq!(sum(&[1.0, 2.0]), 3.0);
/// ```
#[macro_export]
macro_rules! dispatch_avx2 {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:path) => {
        $(#[$meta])*
        #[inline]
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                /// The body compiled with AVX2 and FMA enabled.
                ///
                /// # Safety
                /// The CPU must have AVX2 and FMA.
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if $crate::simd_available() {
                    // SAFETY: the CPU has AVX2 and FMA, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}
