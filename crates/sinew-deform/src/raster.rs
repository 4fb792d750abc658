//! The one triangle rasteriser of the 2D image warps: [`crate::warp::ImageWarp`] (a deformed
//! MLS grid) and [`crate::skin2d::warp_image_mesh`] (a deformed triangle mesh) both cover
//! pixels with [`Triangle`] and nothing else.
//!
//! Coordinates: pixel `(x, y)` has its centre at the integer point `(x, y)`.
//!
//! **Coverage rule** (half-open, top-left style). A triangle covers the pixel centre `(x, y)`
//! when
//! - its scanline is in `ceil(y_top) ≤ y < ceil(y_bottom)` (a horizontal top edge is in, a
//!   horizontal bottom edge out), and
//! - on that scanline `x_left ≤ x < x_right`, i.e. columns `ceil(x_left) ..= ceil(x_right) − 1`
//!   (left edges in, right edges out),
//!
//! where `x_left` and `x_right` are the x of the triangle's edges on the scanline. Each edge's
//! x is computed by one formula from its upper endpoint (in `(y, x)` order) with its own slope
//! (`edge_x`, `edge_slope`), so the two triangles of a shared edge get the same float there:
//! the one that has the edge on its left covers a centre on it, the other does not. Along
//! shared edges there are no gaps and no double writes; a centre on a triangle's outer
//! right or bottom edge is not covered. Triangles whose area is (nearly) zero, or whose
//! coordinates are not finite, cover nothing.
//!
//! With the coverage each triangle carries the affine map from an output pixel to the same
//! barycentric point of its rest triangle (computed in f64, stored in f32), which the warps use
//! to sample the source image.

use glam::{DVec2, Vec2};

/// One deformed triangle, ready to rasterise: deformed vertices sorted by `(y, x)`, the edge
/// slopes, the inclusive scanline range, and the affine map from an output pixel to the
/// matching rest position. See the module docs for the coverage rule.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Triangle {
    v: [Vec2; 3],
    /// dx/dy of the edges v0→v2, v0→v1 and v1→v2 (see [`edge_x`]).
    slope: [f32; 3],
    y0: i32,
    y1: i32,
    /// rest = (m[0]·x + m[1]·y + m[2], m[3]·x + m[4]·y + m[5]).
    m: [f32; 6],
}

impl Triangle {
    /// Sets up deformed triangle `deformed` whose pixels map to rest triangle `rest` (vertex
    /// `i` to vertex `i`). A degenerate or non-finite triangle gets an empty scanline range.
    pub fn new(deformed: [Vec2; 3], rest: [Vec2; 3]) -> Self {
        let d = deformed;
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| d[a].y.total_cmp(&d[b].y).then(d[a].x.total_cmp(&d[b].x)));
        let v = [d[idx[0]], d[idx[1]], d[idx[2]]];
        let slope = [
            edge_slope(v[0], v[2]),
            edge_slope(v[0], v[1]),
            edge_slope(v[1], v[2]),
        ];
        let empty = Triangle {
            v,
            slope,
            y0: 1,
            y1: 0,
            m: [0.0; 6],
        };
        // Affine map deformed → rest, in f64: [r1 − r0, r2 − r0] · [d1 − d0, d2 − d0]⁻¹.
        let (d0, d1, d2) = (d[0].as_dvec2(), d[1].as_dvec2(), d[2].as_dvec2());
        let (r0, r1, r2) = (rest[0].as_dvec2(), rest[1].as_dvec2(), rest[2].as_dvec2());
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
        Triangle {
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

    /// The scanlines `y` the triangle may cover, clipped to `lo..=hi` (inclusive; empty when
    /// none).
    #[inline(always)]
    pub fn rows(&self, lo: i32, hi: i32) -> std::ops::RangeInclusive<i32> {
        self.y0.max(lo)..=self.y1.min(hi)
    }

    /// Pixel columns `xs..=xe` (inside `0..width`) whose centres on scanline `y` the
    /// triangle covers by the half-open rule (ceil of the left edge to ceil of the right
    /// edge − 1), or `None` when it covers none there (always for `width = 0`). `y` must be
    /// one of [`Triangle::rows`].
    #[inline(always)]
    pub fn span(&self, y: f32, width: usize) -> Option<(usize, usize)> {
        if width == 0 {
            return None;
        }
        let [v0, v1, _] = self.v;
        let xl = edge_x(v0, self.slope[0], y);
        let xr = if y < v1.y {
            edge_x(v0, self.slope[1], y)
        } else {
            edge_x(v1, self.slope[2], y)
        };
        let (xa, xb) = if xl <= xr { (xl, xr) } else { (xr, xl) };
        let xs = ceil(xa).max(0.0);
        let xe = (ceil(xb) - 1.0).min((width - 1) as f32);
        // Also rejects NaN (no ordering).
        (xs <= xe).then_some((xs as usize, xe as usize))
    }

    /// The affine map from output pixel `(x, y)` to its rest position:
    /// `(m[0]·x + m[1]·y + m[2], m[3]·x + m[4]·y + m[5])`.
    #[inline(always)]
    pub fn map(&self) -> &[f32; 6] {
        &self.m
    }

    /// Rest position of output point `p` by [`Triangle::map`].
    #[inline(always)]
    pub fn rest_of(&self, p: Vec2) -> Vec2 {
        let m = &self.m;
        Vec2::new(
            m[0] * p.x + m[1] * p.y + m[2],
            m[3] * p.x + m[4] * p.y + m[5],
        )
    }

    /// Whether `p` lies in the closed triangle (edges included, either winding; never for a
    /// degenerate triangle). A point query for tools and tests, not the coverage rule.
    pub fn contains(&self, p: Vec2) -> bool {
        if self.y0 > self.y1 {
            return false;
        }
        let [a, b, c] = self.v;
        let e = |u: Vec2, v: Vec2| (v - u).perp_dot(p - u);
        let (e0, e1, e2) = (e(a, b), e(b, c), e(c, a));
        (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0)
    }
}

/// Calls `f(y, xs, xe, triangle)` for every covered run of pixels `xs..=xe` on scanline `y`,
/// for each triangle in order (a later triangle's pixels come after an earlier one's, so a
/// writer gives "later wins" where the mesh folds over itself), over a `width × height` image.
/// Sequential; [`crate::warp::ImageWarp`] runs the same loop per band of rows on the rayon pool.
pub fn for_each_span(
    triangles: &[Triangle],
    width: usize,
    height: usize,
    mut f: impl FnMut(usize, usize, usize, &Triangle),
) {
    if width == 0 || height == 0 {
        return;
    }
    let hi = i32::try_from(height - 1).unwrap_or(i32::MAX);
    for t in triangles {
        for y in t.rows(0, hi) {
            if let Some((xs, xe)) = t.span(y as f32, width) {
                f(y as usize, xs, xe, t);
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ceil_matches_std() {
        for x in [
            -2.5f32,
            -1.0,
            -0.5,
            0.0,
            0.25,
            1.0,
            1.5,
            8_388_607.5,
            1e9,
            -1e9,
        ] {
            assert_eq!(ceil(x), x.ceil(), "{x}");
        }
        assert!(ceil(f32::NAN).is_nan());
        assert_eq!(ceil(f32::INFINITY), f32::INFINITY);
    }

    #[test]
    fn hand_computed_spans() {
        // Right triangle (0,0), (4,0), (0,4): scanline y covers x in [0, 4 − y).
        let t = Triangle::new(
            [Vec2::ZERO, Vec2::new(4.0, 0.0), Vec2::new(0.0, 4.0)],
            [Vec2::ZERO, Vec2::new(4.0, 0.0), Vec2::new(0.0, 4.0)],
        );
        assert_eq!(t.rows(-10, 10), 0..=3, "bottom vertex row 4 is out");
        assert_eq!(
            t.span(0.0, 100),
            Some((0, 3)),
            "x = 4 on the right edge is out"
        );
        assert_eq!(t.span(1.0, 100), Some((0, 2)));
        assert_eq!(t.span(3.0, 100), Some((0, 0)));
        assert_eq!(t.span(0.0, 2), Some((0, 1)), "clipped to the width");
        assert_eq!(t.rest_of(Vec2::new(1.0, 2.0)), Vec2::new(1.0, 2.0));
        // A degenerate triangle covers nothing.
        let flat = Triangle::new([Vec2::ZERO, Vec2::X, Vec2::new(2.0, 0.0)], [Vec2::ZERO; 3]);
        assert!(flat.rows(-10, 10).is_empty() && !flat.contains(Vec2::X));
    }
}
