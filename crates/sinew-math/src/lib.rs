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
//! - [`registration`]: rigid registration (Horn/Kabsch closed form with weights, ICP).
//! - [`se3`]: keyframed rigid-transform paths (camera paths) by sclerp and a C¹ spline.
//!
//! Conventions: column vectors, right-handed, quaternions `(x, y, z, w)` as in glam, and
//! `(a * b)` applies `b` first. This crate knows nothing of skeletons, meshes, files or threads.

pub mod dual_quat;
pub mod palette;
pub mod polar;
pub mod quat;
pub mod registration;
pub mod se3;
#[cfg(target_arch = "x86_64")]
pub mod simd;

pub use dual_quat::DualQuat;
pub use palette::SkinPalette;
pub use polar::polar_decompose;
pub use registration::{
    IcpOptions, IcpResult, PointTree, RegistrationError, RigidFit, fit_rigid, icp,
};
pub use se3::{Se3Interpolation, Se3Path, Se3PathError};

/// Proof that this CPU has AVX2 and FMA, which Sinew's 8-wide kernels (skinning, palettes,
/// local → model, blending, image warps) need. Zero-sized and `Copy`; the only way to get one
/// is [`Avx2Fma::detect`], so a function that takes one may call
/// `#[target_feature(enable = "avx2,fma")]` code: holding the token is the precondition.
/// The kernels are chosen at run time from this, never at compile time, so one binary runs
/// everywhere.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Avx2Fma(());

impl Avx2Fma {
    /// The token, when this CPU has AVX2 and FMA (run-time detection, cached by the standard
    /// library after the first call); `None` elsewhere, and always off x86-64.
    #[inline]
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Some(Self(()));
            }
        }
        None
    }
}

/// Whether this CPU has AVX2 and FMA: `Avx2Fma::detect().is_some()`. Prefer
/// [`Avx2Fma::detect`], whose token is what lets code reach the AVX2 kernels.
#[inline]
pub fn simd_available() -> bool {
    Avx2Fma::detect().is_some()
}

/// Defines a function that runs an `#[inline(always)]` body compiled twice: for AVX2+FMA,
/// chosen at run time when [`Avx2Fma::detect`] gives a token, and for the baseline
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
                /// The body compiled with AVX2 and FMA enabled; the token is the proof that the
                /// CPU has them.
                #[target_feature(enable = "avx2,fma")]
                fn avx2(_cpu: $crate::Avx2Fma, $($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if let Some(cpu) = $crate::Avx2Fma::detect() {
                    // SAFETY: `cpu` is an `Avx2Fma` token, which only detection of AVX2 and
                    // FMA on this CPU creates.
                    return unsafe { avx2(cpu, $($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}
