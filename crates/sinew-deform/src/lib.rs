//! Sinew's CPU deformers: plain functions over structure-of-arrays vertex streams, in the style
//! of ozz-animation's jobs (validated inputs, explicit outputs, no hidden allocation, no global
//! state, deterministic regardless of thread count).
//!
//! - [`skin`]: linear blend skinning and dual quaternion skinning.
//! - [`morph`]: morph targets (weighted position/normal/tangent deltas).
//! - [`lattice`]: free-form deformation lattices (Bernstein and B-spline).
//! - [`warp`]: 2D moving-least-squares warps and image resampling.
//! - [`cage`]: cage deformation by mean value or harmonic coordinates.
//! - [`skin2d`]: 2D skinned image warps (handles with transforms blended by weights).
//! - [`raster`]: the one triangle rasteriser (half-open coverage) both image warps use.
//! - [`streams`]: the one vertex-stream view ([`VertexStreams`], [`VertexStreamsMut`]) the 3D
//!   deformers take and write.
//!
//! This crate knows nothing of ECS, glTF or the GPU.

pub mod cage;
pub mod lattice;
pub mod morph;
pub mod raster;
pub mod skin;
pub mod skin2d;
pub mod streams;
pub mod warp;

pub use streams::{VertexStreams, VertexStreamsMut};

/// Which implementation to run (for tests and comparisons; [`skin::skin`] and
/// [`lattice::deform`] use `Auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The fastest path this CPU has: AVX2+FMA when detected at run time (skinning: built
    /// with AVX-512F/VL as well where the CPU has them, for 32 vector registers — the same
    /// operations and bits as [`Backend::Avx2`]), else (skinning on x86-64) SSE2, else scalar.
    Auto,
    /// Skinning's 8-wide AVX2+FMA path in its 16-register build, forced even where AVX-512 is
    /// available, so tests and benchmarks can compare the two builds. Elsewhere (and for every
    /// other deformer) the same as [`Backend::Auto`].
    Avx2,
    /// The portable scalar path.
    Scalar,
    /// Skinning's 4-wide SSE2 path, forced even where AVX2 is available, so tests and
    /// benchmarks can exercise what CPUs without AVX2 run. Falls back to scalar on
    /// non-x86-64 targets; deformers without an SSE2 path (lattice) treat it as `Scalar`.
    Sse2,
}

pub use sinew_math::simd_available;
