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
//! Coverage uses a half-open rule along shared edges (no gaps, no double writes between
//! neighbours); where the warp folds over itself the later triangle in grid order wins; pixels
//! no triangle covers are transparent black. Rows are split into fixed bands on the rayon pool,
//! so the result is identical for any thread count.

use glam::{DVec2, Vec2};
use image::RgbaImage;
use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod avx2;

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

/// The MLS deformation family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MlsMethod {
    /// Best affine map per point (needs 3 non-collinear handles).
    Affine,
    /// Best similarity (rotation + uniform scale) per point (needs 2 handles).
    Similarity,
    /// Best rigid map per point (needs 2 handles); the most "as-rigid-as-possible" look.
    Rigid,
}

impl MlsMethod {
    /// Minimum handle count.
    pub fn min_handles(self) -> usize {
        match self {
            MlsMethod::Affine => 3,
            MlsMethod::Similarity | MlsMethod::Rigid => 2,
        }
    }
}

impl std::str::FromStr for MlsMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "affine" => Ok(Self::Affine),
            "similarity" => Ok(Self::Similarity),
            "rigid" => Ok(Self::Rigid),
            other => Err(format!(
                "unknown MLS method `{other}` (affine, similarity, rigid)"
            )),
        }
    }
}

const NO_SNAP: u32 = u32::MAX;

/// Per point: the handle it sits on (if any) and, for rigid, `|v − p*|`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PointInfo {
    snap: u32,
    len: f32,
}

/// An MLS warp of a fixed set of points for fixed rest handles; targets change per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MlsWarp {
    method: MlsMethod,
    alpha: f32,
    rest: Vec<Vec2>,
    /// Per point × handle: `(ŵ_i, a_i, b_i)`.
    coef: Vec<[f32; 3]>,
    info: Vec<PointInfo>,
}

fn check_finite(what: &'static str, pts: &[Vec2]) -> Result<(), WarpError> {
    match pts.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(WarpError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Validates rest handles for `method` and α.
fn validate_handles(method: MlsMethod, alpha: f32, rest: &[Vec2]) -> Result<(), WarpError> {
    if !alpha.is_finite() || alpha <= 0.0 {
        return Err(WarpError::BadAlpha { alpha });
    }
    check_finite("rest handle", rest)?;
    let needed = method.min_handles();
    if rest.len() < needed {
        return Err(WarpError::TooFewHandles {
            method,
            got: rest.len(),
            needed,
        });
    }
    for a in 0..rest.len() {
        for b in a + 1..rest.len() {
            if rest[a] == rest[b] {
                return Err(WarpError::CoincidentHandles {
                    a,
                    b,
                    x: rest[a].x,
                    y: rest[a].y,
                });
            }
        }
    }
    if method == MlsMethod::Affine {
        // Unweighted covariance: singular exactly when all handles are collinear.
        let n = rest.len() as f64;
        let c = rest.iter().map(|p| p.as_dvec2()).sum::<DVec2>() / n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in rest {
            let d = p.as_dvec2() - c;
            sxx += d.x * d.x;
            sxy += d.x * d.y;
            syy += d.y * d.y;
        }
        let tr = sxx + syy;
        if sxx * syy - sxy * sxy <= 1e-10 * tr * tr {
            return Err(WarpError::CollinearHandles);
        }
    }
    Ok(())
}

impl MlsWarp {
    /// Precomputes the warp of `points` for `rest_handles`.
    pub fn new(
        method: MlsMethod,
        alpha: f32,
        rest_handles: &[Vec2],
        points: &[Vec2],
    ) -> Result<Self, WarpError> {
        validate_handles(method, alpha, rest_handles)?;
        check_finite("point", points)?;
        let _span = tracing::debug_span!(
            "mls_precompute",
            points = points.len(),
            handles = rest_handles.len()
        )
        .entered();
        let nh = rest_handles.len();
        let mut warp = Self {
            method,
            alpha,
            rest: rest_handles.to_vec(),
            coef: vec![[0.0; 3]; points.len() * nh],
            info: vec![
                PointInfo {
                    snap: NO_SNAP,
                    len: 0.0
                };
                points.len()
            ],
        };
        let rest: Vec<DVec2> = rest_handles.iter().map(|p| p.as_dvec2()).collect();
        warp.coef
            .par_chunks_mut(nh * PAR_CHUNK)
            .zip(warp.info.par_chunks_mut(PAR_CHUNK))
            .zip(points.par_chunks(PAR_CHUNK))
            .for_each(|((coef, info), pts)| {
                let mut w = vec![0.0f64; nh];
                for ((c, inf), v) in coef.chunks_exact_mut(nh).zip(info).zip(pts) {
                    *inf = precompute_point(method, alpha as f64, &rest, v.as_dvec2(), &mut w, c);
                }
            });
        Ok(warp)
    }

    /// The method.
    pub fn method(&self) -> MlsMethod {
        self.method
    }

    /// The weight exponent α.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// The rest handles.
    pub fn rest_handles(&self) -> &[Vec2] {
        &self.rest
    }

    /// Number of handles.
    pub fn handle_count(&self) -> usize {
        self.rest.len()
    }

    /// Number of precomputed points.
    pub fn point_count(&self) -> usize {
        self.info.len()
    }

    fn check(&self, targets: &[Vec2], out: &[Vec2]) -> Result<(), WarpError> {
        if targets.len() != self.rest.len() {
            return Err(WarpError::Length {
                what: "targets",
                expected: self.rest.len(),
                got: targets.len(),
            });
        }
        if out.len() != self.info.len() {
            return Err(WarpError::Length {
                what: "output points",
                expected: self.info.len(),
                got: out.len(),
            });
        }
        check_finite("target", targets)
    }

    /// Warps the precomputed points for handle `targets` into `out` (single thread, no
    /// allocation).
    pub fn apply(&self, targets: &[Vec2], out: &mut [Vec2]) -> Result<(), WarpError> {
        self.check(targets, out)?;
        let nh = self.rest.len();
        for ((o, c), inf) in out
            .iter_mut()
            .zip(self.coef.chunks_exact(nh))
            .zip(&self.info)
        {
            *o = eval_point(self.method, c, *inf, targets);
        }
        Ok(())
    }

    /// Parallel [`MlsWarp::apply`] (fixed chunks; identical result).
    pub fn apply_par(&self, targets: &[Vec2], out: &mut [Vec2]) -> Result<(), WarpError> {
        self.check(targets, out)?;
        let nh = self.rest.len();
        out.par_chunks_mut(PAR_CHUNK)
            .zip(self.coef.par_chunks(PAR_CHUNK * nh))
            .zip(self.info.par_chunks(PAR_CHUNK))
            .for_each(|((out, coef), info)| {
                for ((o, c), inf) in out.iter_mut().zip(coef.chunks_exact(nh)).zip(info) {
                    *o = eval_point(self.method, c, *inf, targets);
                }
            });
        Ok(())
    }
}

/// Precomputes one point (f64); `w` is scratch of handle length, `c` the point's coefficients.
fn precompute_point(
    method: MlsMethod,
    alpha: f64,
    rest: &[DVec2],
    v: DVec2,
    w: &mut [f64],
    c: &mut [[f32; 3]],
) -> PointInfo {
    // Squared distances; weights scaled by the nearest one so they lie in (0, 1] (MLS is
    // invariant to a common weight scale) and never overflow.
    let mut d2_min = f64::INFINITY;
    let mut nearest = 0;
    for (i, p) in rest.iter().enumerate() {
        let d2 = (*p - v).length_squared();
        w[i] = d2;
        if d2 < d2_min {
            d2_min = d2;
            nearest = i;
        }
    }
    if d2_min == 0.0 {
        for (i, ci) in c.iter_mut().enumerate() {
            *ci = [if i == nearest { 1.0 } else { 0.0 }, 0.0, 0.0];
        }
        return PointInfo {
            snap: nearest as u32,
            len: 0.0,
        };
    }
    for wi in w.iter_mut() {
        *wi = (d2_min / *wi).powf(alpha);
    }
    let sw: f64 = w.iter().sum();
    let p_star = rest
        .iter()
        .zip(w.iter())
        .map(|(p, wi)| *p * *wi)
        .sum::<DVec2>()
        / sw;
    let dv = v - p_star;
    match method {
        MlsMethod::Affine => {
            let (mut m00, mut m01, mut m11) = (0.0, 0.0, 0.0);
            for (p, wi) in rest.iter().zip(w.iter()) {
                let ph = *p - p_star;
                m00 += wi * ph.x * ph.x;
                m01 += wi * ph.x * ph.y;
                m11 += wi * ph.y * ph.y;
            }
            let det = m00 * m11 - m01 * m01;
            // (v − p*) M⁻¹ with M symmetric.
            let r = DVec2::new(dv.x * m11 - dv.y * m01, -dv.x * m01 + dv.y * m00) / det;
            for ((p, wi), ci) in rest.iter().zip(w.iter()).zip(c.iter_mut()) {
                let ph = *p - p_star;
                *ci = [(wi / sw) as f32, (wi * r.dot(ph)) as f32, 0.0];
            }
            PointInfo {
                snap: NO_SNAP,
                len: 0.0,
            }
        }
        MlsMethod::Similarity | MlsMethod::Rigid => {
            let scale = if method == MlsMethod::Similarity {
                let mu: f64 = rest
                    .iter()
                    .zip(w.iter())
                    .map(|(p, wi)| wi * (*p - p_star).length_squared())
                    .sum();
                1.0 / mu
            } else {
                1.0 / sw
            };
            for ((p, wi), ci) in rest.iter().zip(w.iter()).zip(c.iter_mut()) {
                let ph = *p - p_star;
                let a = ph.dot(dv);
                let b = ph.x * dv.y - ph.y * dv.x;
                *ci = [
                    (wi / sw) as f32,
                    (wi * a * scale) as f32,
                    (wi * b * scale) as f32,
                ];
            }
            PointInfo {
                snap: NO_SNAP,
                len: dv.length() as f32,
            }
        }
    }
}

/// Per-frame evaluation of one point.
#[inline(always)]
fn eval_point(method: MlsMethod, c: &[[f32; 3]], info: PointInfo, q: &[Vec2]) -> Vec2 {
    if info.snap != NO_SNAP {
        return q[info.snap as usize];
    }
    let mut q_star = Vec2::ZERO;
    for (ci, qi) in c.iter().zip(q) {
        q_star += *qi * ci[0];
    }
    let mut f = Vec2::ZERO;
    for (ci, qi) in c.iter().zip(q) {
        let h = *qi - q_star;
        f += Vec2::new(h.x * ci[1] - h.y * ci[2], h.x * ci[2] + h.y * ci[1]);
    }
    match method {
        MlsMethod::Affine | MlsMethod::Similarity => f + q_star,
        MlsMethod::Rigid => match f.try_normalize() {
            Some(dir) => dir * info.len + q_star,
            None => q_star,
        },
    }
}

/// One deformed triangle, ready to rasterise: deformed vertices sorted by (y, x), the inclusive
/// scanline range, and the affine map from output pixel to source position.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct TriSetup {
    v: [Vec2; 3],
    /// dx/dy of the edges v0→v2, v0→v1 and v1→v2 (see [`edge_x`]).
    slope: [f32; 3],
    y0: i32,
    y1: i32,
    /// src = (m[0]·x + m[1]·y + m[2], m[3]·x + m[4]·y + m[5]).
    m: [f32; 6],
}

/// A regular grid over an image, warped by MLS and rasterised (see the module docs).
#[derive(Debug, Clone)]
pub struct ImageWarp {
    width: u32,
    height: u32,
    cells: usize,
    rest: Vec<Vec2>,
    deformed: Vec<Vec2>,
    mls: MlsWarp,
    tris: Vec<TriSetup>,
}

/// Checks that every handle lies in the image domain.
fn check_inside(
    which: &'static str,
    pts: &[Vec2],
    width: u32,
    height: u32,
) -> Result<(), WarpError> {
    let max = Vec2::new((width - 1) as f32, (height - 1) as f32);
    for (index, p) in pts.iter().enumerate() {
        if !(p.cmpge(Vec2::ZERO).all() && p.cmple(max).all()) {
            return Err(WarpError::HandleOutsideImage {
                which,
                index,
                x: p.x,
                y: p.y,
                width,
                height,
            });
        }
    }
    Ok(())
}

impl ImageWarp {
    /// Builds the grid (`cells × cells` cells over the image) and precomputes its MLS warp.
    pub fn new(
        width: u32,
        height: u32,
        method: MlsMethod,
        alpha: f32,
        cells: usize,
        rest_handles: &[Vec2],
    ) -> Result<Self, WarpError> {
        if width < 2 || height < 2 {
            return Err(WarpError::ImageSize {
                width,
                height,
                expected_width: width.max(2),
                expected_height: height.max(2),
            });
        }
        let max = width.min(height) as usize;
        if cells == 0 || cells > max {
            return Err(WarpError::BadGrid {
                cells,
                width,
                height,
                max,
            });
        }
        validate_handles(method, alpha, rest_handles)?;
        check_inside("rest", rest_handles, width, height)?;
        let n = cells + 1;
        let mut rest = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                rest.push(Vec2::new(
                    (i as f64 / cells as f64 * width as f64 - 0.5) as f32,
                    (j as f64 / cells as f64 * height as f64 - 0.5) as f32,
                ));
            }
        }
        let mls = MlsWarp::new(method, alpha, rest_handles, &rest)?;
        Ok(Self {
            width,
            height,
            cells,
            deformed: rest.clone(),
            rest,
            mls,
            tris: vec![TriSetup::default(); 2 * cells * cells],
        })
    }

    /// Image width this warp was built for.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height this warp was built for.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Cells per axis.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// The underlying point warp of the grid vertices.
    pub fn mls(&self) -> &MlsWarp {
        &self.mls
    }

    /// Rest grid vertices (row-major, `(cells + 1)²`).
    pub fn rest_grid(&self) -> &[Vec2] {
        &self.rest
    }

    /// Grid vertices after the last [`ImageWarp::deform_grid`].
    pub fn deformed_grid(&self) -> &[Vec2] {
        &self.deformed
    }

    /// Moves the grid to handle `targets` (which must lie in the image) and prepares the
    /// triangles for rasterisation.
    pub fn deform_grid(&mut self, targets: &[Vec2]) -> Result<(), WarpError> {
        check_finite("target", targets)?;
        check_inside("target", targets, self.width, self.height)?;
        self.mls.apply_par(targets, &mut self.deformed)?;
        self.setup_triangles();
        Ok(())
    }

    /// Prepares the triangles of the current deformed grid.
    fn setup_triangles(&mut self) {
        let n = self.cells + 1;
        let (rest, def) = (&self.rest, &self.deformed);
        self.tris
            .par_chunks_mut(2 * self.cells)
            .enumerate()
            .for_each(|(j, row)| {
                for i in 0..self.cells {
                    let a = j * n + i;
                    let (b, c, d) = (a + 1, a + n, a + n + 1);
                    row[2 * i] =
                        setup_triangle([def[a], def[b], def[d]], [rest[a], rest[b], rest[d]]);
                    row[2 * i + 1] =
                        setup_triangle([def[a], def[d], def[c]], [rest[a], rest[d], rest[c]]);
                }
            });
    }

    /// Source position of output point `(x, y)` through the deformed grid (the last triangle
    /// in grid order containing it, as the rasteriser does), or `None` if no triangle covers it.
    /// A brute-force query for tools and tests.
    pub fn source_of(&self, p: Vec2) -> Option<Vec2> {
        self.tris.iter().rev().find_map(|t| {
            if t.y0 > t.y1 {
                return None;
            }
            let [a, b, c] = t.v;
            let e = |u: Vec2, v: Vec2| (v - u).perp_dot(p - u);
            let (e0, e1, e2) = (e(a, b), e(b, c), e(c, a));
            let inside =
                (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
            inside.then(|| {
                Vec2::new(
                    t.m[0] * p.x + t.m[1] * p.y + t.m[2],
                    t.m[3] * p.x + t.m[4] * p.y + t.m[5],
                )
            })
        })
    }

    /// Warps `src` for handle `targets` into `dst` (both of this warp's size).
    pub fn warp(
        &mut self,
        targets: &[Vec2],
        src: &RgbaImage,
        dst: &mut RgbaImage,
    ) -> Result<(), WarpError> {
        for img in [src.dimensions(), dst.dimensions()] {
            if img != (self.width, self.height) {
                return Err(WarpError::ImageSize {
                    width: img.0,
                    height: img.1,
                    expected_width: self.width,
                    expected_height: self.height,
                });
            }
        }
        let _span = tracing::debug_span!("image_warp", w = self.width, h = self.height).entered();
        self.deform_grid(targets)?;
        rasterise(&self.tris, src, dst);
        Ok(())
    }
}

/// Deformed triangle `d` with rest triangle `r` → scanline setup (degenerate ones get an empty
/// row range).
fn setup_triangle(d: [Vec2; 3], r: [Vec2; 3]) -> TriSetup {
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| d[a].y.total_cmp(&d[b].y).then(d[a].x.total_cmp(&d[b].x)));
    let v = [d[idx[0]], d[idx[1]], d[idx[2]]];
    let slope = [
        edge_slope(v[0], v[2]),
        edge_slope(v[0], v[1]),
        edge_slope(v[1], v[2]),
    ];
    let empty = TriSetup {
        v,
        slope,
        y0: 1,
        y1: 0,
        m: [0.0; 6],
    };
    // Affine map deformed → rest, in f64: [r1 − r0, r2 − r0] · [d1 − d0, d2 − d0]⁻¹.
    let (d0, d1, d2) = (d[0].as_dvec2(), d[1].as_dvec2(), d[2].as_dvec2());
    let (r0, r1, r2) = (r[0].as_dvec2(), r[1].as_dvec2(), r[2].as_dvec2());
    let (e1, e2) = (d1 - d0, d2 - d0);
    let det = e1.perp_dot(e2);
    let scale = e1.length_squared().max(e2.length_squared());
    if !det.is_finite() || det.abs() <= 1e-12 * scale || scale == 0.0 {
        return empty;
    }
    // Inverse of [e1 e2] (columns).
    let inv = [e2.y / det, -e2.x / det, -e1.y / det, e1.x / det];
    let (f1, f2) = (r1 - r0, r2 - r0);
    let a = [
        f1.x * inv[0] + f2.x * inv[2],
        f1.x * inv[1] + f2.x * inv[3],
        f1.y * inv[0] + f2.y * inv[2],
        f1.y * inv[1] + f2.y * inv[3],
    ];
    let t = r0 - DVec2::new(a[0] * d0.x + a[1] * d0.y, a[2] * d0.x + a[3] * d0.y);
    let y0 = v[0].y.ceil();
    let y1 = v[2].y.ceil() - 1.0;
    if !(y0.is_finite() && y1.is_finite()) {
        return empty;
    }
    TriSetup {
        v,
        slope,
        y0: y0.clamp(i32::MIN as f32, i32::MAX as f32) as i32,
        y1: y1.clamp(i32::MIN as f32, i32::MAX as f32) as i32,
        m: [
            a[0] as f32,
            a[1] as f32,
            t.x as f32,
            a[2] as f32,
            a[3] as f32,
            t.y as f32,
        ],
    }
}

impl TriSetup {
    /// Pixel columns `xs..=xe` (inside `0..w`) whose centres on scanline `y` the triangle
    /// covers, by the half-open rule (ceil of the left edge to ceil of the right edge − 1), or
    /// `None` when it covers none there.
    #[inline(always)]
    fn span(&self, y: f32, w: usize) -> Option<(usize, usize)> {
        let [v0, v1, _] = self.v;
        let xl = edge_x(v0, self.slope[0], y);
        let xr = if y < v1.y {
            edge_x(v0, self.slope[1], y)
        } else {
            edge_x(v1, self.slope[2], y)
        };
        let (xa, xb) = if xl <= xr { (xl, xr) } else { (xr, xl) };
        let xs = ceil(xa).max(0.0);
        let xe = (ceil(xb) - 1.0).min((w - 1) as f32);
        // Also rejects NaN (no ordering).
        (xs <= xe).then_some((xs as usize, xe as usize))
    }
}

/// dx/dy of edge `a → b` (a above b in (y, x) order). Both triangles of a shared edge see it
/// with the same `a` and `b`, so they get the same float.
#[inline(always)]
fn edge_slope(a: Vec2, b: Vec2) -> f32 {
    (b.x - a.x) / (b.y - a.y)
}

/// x at scanline `y` of the edge from `a` with `slope` ([`edge_slope`]); written once so that
/// a shared edge gives the same float in both of its triangles.
#[inline(always)]
fn edge_x(a: Vec2, slope: f32, y: f32) -> f32 {
    a.x + (y - a.y) * slope
}

/// `x.ceil()` without a libm call (baseline x86-64 has no rounding instruction): identical
/// for every input, NaN and infinities included, up to the sign of a zero result.
#[inline(always)]
fn ceil(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        if t < x { t + 1.0 } else { t }
    } else {
        x
    }
}

/// Rasterises prepared triangles into `dst` (same size as `src`), in fixed row bands.
fn rasterise(tris: &[TriSetup], src: &RgbaImage, dst: &mut RgbaImage) {
    let (w, h) = src.dimensions();
    let (w, h) = (w as usize, h as usize);
    let src_raw: &[u8] = src.as_raw();
    let dst_raw: &mut [u8] = dst;
    // Eight pixels per step with AVX2 where the CPU has it (same pixels as the scalar loop).
    #[cfg(target_arch = "x86_64")]
    let simd = crate::simd_available() && w >= 1 && h >= 1 && w * h <= i32::MAX as usize;
    dst_raw
        .par_chunks_mut(BAND_ROWS * w * 4)
        .enumerate()
        .for_each(|(band, rows)| {
            let by0 = (band * BAND_ROWS) as i32;
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: `simd` checked AVX2+FMA and the image size.
                unsafe { raster_band_avx2(tris, src_raw, w, h, by0, rows) };
                return;
            }
            raster_band::<false>(tris, src_raw, w, h, by0, rows);
        });
}

/// [`raster_band`] compiled for AVX2+FMA, so the span kernel inlines and its constants are
/// hoisted out of the triangle loop.
///
/// # Safety
/// The CPU has AVX2 and FMA, and `w·h ≤ i32::MAX`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn raster_band_avx2(
    tris: &[TriSetup],
    src: &[u8],
    w: usize,
    h: usize,
    by0: i32,
    rows: &mut [u8],
) {
    raster_band::<true>(tris, src, w, h, by0, rows);
}

/// Clears and fills the output rows `by0..` of one band (`rows`, whole RGBA8 rows) with every
/// triangle's spans. `SIMD` runs the AVX2 span kernel (only through [`raster_band_avx2`]).
#[inline(always)]
fn raster_band<const SIMD: bool>(
    tris: &[TriSetup],
    src: &[u8],
    w: usize,
    h: usize,
    by0: i32,
    rows: &mut [u8],
) {
    rows.fill(0);
    let by1 = by0 + (rows.len() / (w * 4)) as i32 - 1;
    for t in tris {
        let (y0, y1) = (t.y0.max(by0).max(0), t.y1.min(by1).min(h as i32 - 1));
        for y in y0..=y1 {
            let yf = y as f32;
            let Some((xs, xe)) = t.span(yf, w) else {
                continue;
            };
            let row = &mut rows[(y - by0) as usize * w * 4..][..w * 4];
            let m = &t.m;
            #[cfg(target_arch = "x86_64")]
            if SIMD {
                // SAFETY: SIMD is only set by `raster_band_avx2` (AVX2+FMA, w·h ≤ i32::MAX);
                // xe < w.
                unsafe { avx2::span(row, xs, xe, yf, m, src, w, h) };
                continue;
            }
            for x in xs..=xe {
                let xf = x as f32;
                let sx = m[0] * xf + m[1] * yf + m[2];
                let sy = m[3] * xf + m[4] * yf + m[5];
                let px = bilinear(src, w, h, sx, sy);
                row[x * 4..x * 4 + 4].copy_from_slice(&px);
            }
        }
    }
}

/// Bilinear RGBA8 sample at pixel-centre coordinates `(x, y)`, clamped to the image.
#[inline(always)]
fn bilinear(src: &[u8], w: usize, h: usize, x: f32, y: f32) -> [u8; 4] {
    let x = x.clamp(0.0, (w - 1) as f32);
    let y = y.clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let fx = ((x - x0 as f32) * 256.0) as u32;
    let fy = ((y - y0 as f32) * 256.0) as u32;
    let (p00, p10) = ((y0 * w + x0) * 4, (y0 * w + x1) * 4);
    let (p01, p11) = ((y1 * w + x0) * 4, (y1 * w + x1) * 4);
    let mut out = [0u8; 4];
    for (c, o) in out.iter_mut().enumerate() {
        let top = src[p00 + c] as u32 * (256 - fx) + src[p10 + c] as u32 * fx;
        let bot = src[p01 + c] as u32 * (256 - fx) + src[p11 + c] as u32 * fx;
        *o = ((top * (256 - fy) + bot * fy + (1 << 15)) >> 16) as u8;
    }
    out
}

/// One-shot convenience: warps `src` with an MLS warp of `method` on a `cells × cells` grid.
pub fn warp_image(
    src: &RgbaImage,
    method: MlsMethod,
    alpha: f32,
    cells: usize,
    rest_handles: &[Vec2],
    targets: &[Vec2],
) -> Result<RgbaImage, WarpError> {
    let (w, h) = src.dimensions();
    let mut warp = ImageWarp::new(w, h, method, alpha, cells, rest_handles)?;
    let mut dst = RgbaImage::new(w, h);
    warp.warp(targets, src, &mut dst)?;
    Ok(dst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_hand_values() {
        // 2x1 image: black and white.
        let src = [0u8, 0, 0, 255, 255, 255, 255, 255];
        assert_eq!(bilinear(&src, 2, 1, 0.0, 0.0), [0, 0, 0, 255]);
        assert_eq!(bilinear(&src, 2, 1, 1.0, 0.0), [255, 255, 255, 255]);
        assert_eq!(bilinear(&src, 2, 1, 0.5, 0.0), [128, 128, 128, 255]);
    }

    #[test]
    fn shared_edges_cover_each_pixel_once() {
        // Identity 4x4-cell grid on a 9x9 image: every pixel covered by exactly one triangle.
        let rest = [
            Vec2::new(1.0, 1.0),
            Vec2::new(7.0, 2.0),
            Vec2::new(3.0, 7.0),
        ];
        let mut iw = ImageWarp::new(9, 9, MlsMethod::Affine, 1.0, 4, &rest).unwrap();
        iw.deformed = iw.rest.clone();
        iw.setup_triangles();
        let mut count = vec![0u32; 81];
        for t in &iw.tris {
            for y in t.y0.max(0)..=t.y1.min(8) {
                let Some((xs, xe)) = t.span(y as f32, 9) else {
                    continue;
                };
                for x in xs..=xe {
                    count[y as usize * 9 + x] += 1;
                }
            }
        }
        for y in 0..9 {
            for x in 0..9 {
                assert_eq!(count[y * 9 + x], 1, "pixel ({x}, {y})");
            }
        }
    }

    /// The AVX2 span resampler gives the scalar loop's pixels bit for bit (and writes nothing
    /// outside the span), for maps that magnify, minify, rotate, leave the image (clamping)
    /// and produce NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_span_equals_scalar_pixels() {
        if !crate::simd_available() {
            return;
        }
        let (w, h) = (37usize, 23usize);
        let src: Vec<u8> = (0..w * h * 4)
            .map(|i| (i.wrapping_mul(2654435761) >> 7) as u8)
            .collect();
        let maps: [[f32; 6]; 6] = [
            [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            [0.37, 0.11, 3.3, -0.2, 0.9, 1.7],
            [2.7, -1.3, -5.0, 0.8, 1.9, -3.0],
            [0.999, 0.013, 0.4999, -0.013, 0.999, 0.5001],
            [-1.0, 0.0, 36.0, 0.0, -1.0, 22.0],
            [f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0],
        ];
        for m in &maps {
            for y in 0..h {
                let yf = y as f32;
                for (xs, xe) in [(0, w - 1), (3, 20), (5, 12), (9, 9)] {
                    let mut simd_row = vec![0u8; w * 4];
                    unsafe { avx2::span(&mut simd_row, xs, xe, yf, m, &src, w, h) };
                    let mut scalar_row = vec![0u8; w * 4];
                    for x in xs..=xe {
                        let xf = x as f32;
                        let sx = m[0] * xf + m[1] * yf + m[2];
                        let sy = m[3] * xf + m[4] * yf + m[5];
                        scalar_row[x * 4..x * 4 + 4].copy_from_slice(&bilinear(&src, w, h, sx, sy));
                    }
                    assert_eq!(simd_row, scalar_row, "map {m:?} row {y} pixels {xs}..={xe}");
                }
            }
        }
    }
}
