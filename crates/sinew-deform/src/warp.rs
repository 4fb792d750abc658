//! 2D moving-least-squares (MLS) warps and image resampling through a deformed grid.
//!
//! [`MlsWarp`] implements Schaefer, McPhail & Warren, "Image Deformation Using Moving Least
//! Squares" (SIGGRAPH 2006) over point handles `p_i → q_i`, with weights
//! `w_i = 1/|p_i − v|^(2α)`: [`MlsMethod::Affine`], [`MlsMethod::Similarity`] and
//! [`MlsMethod::Rigid`]. Everything that depends only on the rest handles and the points `v`
//! (the weights, `p*`, and the paper's `A_i`) is precomputed once in f64 by [`MlsWarp::new`];
//! [`MlsWarp::apply`] then costs O(points × handles) per frame with a few multiply-adds each.
//! A point exactly on a rest handle maps exactly to that handle's target.
//!
//! Precomputed form, per point `v` and handle `i` (`ŵ_i = w_i / Σw`, `q* = Σ ŵ_i q_i`,
//! `q̂_i = q_i − q*`): `f⃗(v) = Σ_i q̂_i [[a_i, b_i], [−b_i, a_i]]` (row vector times matrix), with
//! - affine: `a_i = w_i (v − p*) M⁻¹ p̂_iᵀ`, `b_i = 0`, `M = Σ w_j p̂_jᵀ p̂_j`; `f = f⃗ + q*`;
//! - similarity: `a_i, b_i` from `A_i / μ_s`; `f = f⃗ + q*`;
//! - rigid: `a_i, b_i` from `A_i / Σw`; `f = |v − p*| f⃗/|f⃗| + q*`.
//!
//! [`ImageWarp`] lays a regular grid over an image (pixel centres at integer coordinates; the
//! grid spans the pixels' outer edges `[−½, W−½] × [−½, H−½]`; handles must lie in
//! `[0, W−1] × [0, H−1]`), moves the grid vertices with an [`MlsWarp`] and rasterises
//! the deformed grid's triangles: each output pixel centre inside a deformed triangle takes the
//! same barycentric point of the rest triangle in the source image, bilinearly filtered.
//! Coverage is [`crate::raster`]'s half-open rule (no gaps, no double writes between
//! neighbours); where the warp folds over itself the later triangle in grid order wins; pixels
//! no triangle covers are transparent black. Rows are split into fixed bands on the rayon pool,
//! so the result is identical for any thread count.

//!
//! Files: `mls` (the point warp, [`MlsWarp`]), `grid` (the grid image warp, [`ImageWarp`],
//! [`warp_image`]), `resample` (banded rasterisation through [`crate::raster`] and bilinear
//! sampling, with its AVX2 span kernel in `avx2`).

#[cfg(target_arch = "x86_64")]
mod avx2;
mod grid;
mod mls;
mod resample;

pub use grid::{ImageWarp, warp_image};
pub use mls::{MlsMethod, MlsWarp};

/// Output rows per parallel work item of the image rasteriser (fixed: results never depend on
/// the thread count).
pub const BAND_ROWS: usize = 16;

/// Points per parallel work item of [`MlsWarp::apply_par`].
pub const PAR_CHUNK: usize = 1024;

/// Errors of the warp module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WarpError {
    /// Fewer handles than the method needs (affine 3, similarity and rigid 2).
    #[error("{method:?} MLS needs at least {needed} handles, got {got}")]
    TooFewHandles {
        /// The method.
        method: MlsMethod,
        /// Handles given.
        got: usize,
        /// Handles needed.
        needed: usize,
    },
    /// Two rest handles at the same position.
    #[error("rest handles {a} and {b} coincide at ({x}, {y})")]
    CoincidentHandles {
        /// First handle index.
        a: usize,
        /// Second handle index.
        b: usize,
        /// Shared x.
        x: f32,
        /// Shared y.
        y: f32,
    },
    /// All rest handles on one line: the affine fit is undetermined.
    #[error("affine MLS needs rest handles that are not all on one line")]
    CollinearHandles,
    /// A handle outside the image domain `[0, W−1] × [0, H−1]`.
    #[error("{which} handle {index} at ({x}, {y}) is outside the {width}x{height} image")]
    HandleOutsideImage {
        /// `"rest"` or `"target"`.
        which: &'static str,
        /// Handle index.
        index: usize,
        /// Its x.
        x: f32,
        /// Its y.
        y: f32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// α must be finite and positive.
    #[error("MLS alpha must be finite and > 0, got {alpha}")]
    BadAlpha {
        /// The rejected α.
        alpha: f32,
    },
    /// Grid cells must be at least 1 per axis and at most one per pixel.
    #[error("grid of {cells} cells per axis is invalid for a {width}x{height} image (1..={max})")]
    BadGrid {
        /// Requested cells per axis.
        cells: usize,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
        /// Largest valid value.
        max: usize,
    },
    /// Image too small (at least 2x2 pixels) or of another size than the warp was built for.
    #[error(
        "image is {width}x{height}, expected {expected_width}x{expected_height} (at least 2x2)"
    )]
    ImageSize {
        /// Given width.
        width: u32,
        /// Given height.
        height: u32,
        /// Expected width.
        expected_width: u32,
        /// Expected height.
        expected_height: u32,
    },
    /// A NaN or infinite coordinate.
    #[error("{what} {index} is not finite")]
    NonFinite {
        /// `"rest handle"`, `"target"` or `"point"`.
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// A slice of the wrong length.
    #[error("{what}: expected {expected}, got {got}")]
    Length {
        /// `"targets"` or `"output points"`.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
}
