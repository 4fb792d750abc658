//! Triangulated 2D domains for BBW and harmonic coordinates, built with spade's constrained
//! Delaunay triangulation and Delaunay refinement (minimum angle 25°, maximum triangle area).
//!
//! - [`Domain2::from_polygon`]: the interior of a simple polygon (outline edges are constraint
//!   edges; refinement may split them, the pieces stay on the outline).
//! - [`Domain2::from_alpha_mask`]: the opaque part of an image (alpha ≥ threshold), from a
//!   regular grid of points over the opaque pixels; triangles whose centroid or edge midpoints
//!   fall on transparent pixels are dropped.
//!
//! Handles are inserted as vertices before refinement: a point handle is one vertex; a bone
//! (segment) handle is sampled every `spacing` along its length, every sample a vertex.
//! [`Domain2::handle_vertices`] lists them per handle, ready for [`crate::bbw()`].

use glam::{DVec2, DVec3, Vec2};
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, DelaunayTriangulation, Point2,
    RefinementParameters, Triangulation,
};
use tracing::{info_span, warn};

use crate::WeightsError;

/// A BBW handle in a 2D domain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Handle2 {
    /// A point handle.
    Point(Vec2),
    /// A bone handle: the segment between two points.
    Bone(Vec2, Vec2),
}

/// A triangulated 2D domain with handle vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct Domain2 {
    /// Vertex positions.
    pub positions: Vec<DVec2>,
    /// Triangles (counter-clockwise).
    pub triangles: Vec<[u32; 3]>,
    /// Per handle, the vertices constrained to it.
    pub handle_vertices: Vec<Vec<u32>>,
    /// Per vertex: lies on the domain's outline (polygon domains only; all `false` for masks).
    pub on_boundary: Vec<bool>,
}

/// Proper crossing or touching test of segments `a0a1` and `b0b1`.
fn segments_intersect(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> bool {
    let o = |p: DVec2, q: DVec2, r: DVec2| (q - p).perp_dot(r - p);
    let (d1, d2, d3, d4) = (o(b0, b1, a0), o(b0, b1, a1), o(a0, a1, b0), o(a0, a1, b1));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: DVec2, q: DVec2, r: DVec2| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    (d1 == 0.0 && on(b0, b1, a0))
        || (d2 == 0.0 && on(b0, b1, a1))
        || (d3 == 0.0 && on(a0, a1, b0))
        || (d4 == 0.0 && on(a0, a1, b1))
}

/// Validates a simple polygon: at least 3 vertices, finite, non-zero area, no two non-adjacent
/// edges touching. Returns it in `f64`, counter-clockwise.
///
/// # Errors
/// [`WeightsError::NonFinite`], [`WeightsError::DegeneratePolygon`],
/// [`WeightsError::SelfIntersectingPolygon`].
pub fn validate_polygon(outline: &[Vec2]) -> Result<Vec<DVec2>, WeightsError> {
    for (i, p) in outline.iter().enumerate() {
        if !p.is_finite() {
            return Err(WeightsError::NonFinite {
                what: "polygon vertex",
                index: i,
            });
        }
    }
    let mut p: Vec<DVec2> = outline.iter().map(|v| v.as_dvec2()).collect();
    let n = p.len();
    if n < 3 {
        return Err(WeightsError::DegeneratePolygon {
            detail: format!("{n} vertices, need at least 3"),
        });
    }
    for i in 0..n {
        if p[i] == p[(i + 1) % n] {
            return Err(WeightsError::DegeneratePolygon {
                detail: format!("vertices {i} and {} coincide", (i + 1) % n),
            });
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                // Adjacent edges only share their common vertex; reject folding back onto each other.
                let (a0, a1, b1) = if j == i + 1 {
                    (p[i], p[i + 1], p[(j + 1) % n])
                } else {
                    (p[i + 1], p[i], p[j])
                };
                let (u, v) = (a0 - a1, b1 - a1);
                if u.perp_dot(v) == 0.0 && u.dot(v) > 0.0 {
                    return Err(WeightsError::SelfIntersectingPolygon {
                        edge_a: i,
                        edge_b: j,
                    });
                }
                continue;
            }
            if segments_intersect(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]) {
                return Err(WeightsError::SelfIntersectingPolygon {
                    edge_a: i,
                    edge_b: j,
                });
            }
        }
    }
    let area: f64 = (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>() * 0.5;
    if area == 0.0 {
        return Err(WeightsError::DegeneratePolygon {
            detail: "zero area".into(),
        });
    }
    if area < 0.0 {
        p.reverse();
    }
    Ok(p)
}

/// Even-odd point-in-polygon test.
pub fn point_in_polygon(poly: &[DVec2], x: DVec2) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > x.y) != (b.y > x.y) {
            let t = (x.y - a.y) / (b.y - a.y);
            if x.x < a.x + t * (b.x - a.x) {
                inside = !inside;
            }
        }
    }
    inside
}

fn dist_to_segment(a: DVec2, b: DVec2, p: DVec2) -> f64 {
    let ab = b - a;
    let l2 = ab.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).length()
}

/// Sample points of each handle (a bone gets samples every `spacing`, ends included).
fn handle_samples(handles: &[Handle2], spacing: f64) -> Vec<Vec<DVec2>> {
    handles
        .iter()
        .map(|h| match *h {
            Handle2::Point(p) => vec![p.as_dvec2()],
            Handle2::Bone(a, b) => {
                let (a, b) = (a.as_dvec2(), b.as_dvec2());
                let k = (((b - a).length() / spacing).ceil() as usize).max(1);
                (0..=k)
                    .map(|s| a + (b - a) * (s as f64 / k as f64))
                    .collect()
            }
        })
        .collect()
}

fn check_handles(handles: &[Handle2]) -> Result<(), WeightsError> {
    for (i, h) in handles.iter().enumerate() {
        let ok = match h {
            Handle2::Point(p) => p.is_finite(),
            Handle2::Bone(a, b) => a.is_finite() && b.is_finite(),
        };
        if !ok {
            return Err(WeightsError::NonFinite {
                what: "handle",
                index: i,
            });
        }
    }
    Ok(())
}

impl Domain2 {
    /// Triangulates the interior of a simple polygon with handles inserted as vertices.
    /// `max_area` bounds the triangle area (smaller: more vertices). Bone handles are sampled
    /// at `sqrt(2 · max_area)` spacing.
    ///
    /// # Errors
    /// Polygon errors from [`validate_polygon`], [`WeightsError::HandleOutsideDomain`] for a
    /// handle (or bone sample) not strictly inside, bad `max_area`.
    pub fn from_polygon(
        outline: &[Vec2],
        handles: &[Handle2],
        max_area: f64,
    ) -> Result<Self, WeightsError> {
        let _span = info_span!(
            "domain_from_polygon",
            outline = outline.len(),
            handles = handles.len()
        )
        .entered();
        if !(max_area > 0.0 && max_area.is_finite()) {
            return Err(WeightsError::InvalidParameter {
                name: "max_area",
                detail: format!("{max_area} must be a positive number"),
            });
        }
        let poly = validate_polygon(outline)?;
        check_handles(handles)?;
        let spacing = (2.0 * max_area).sqrt();
        let samples = handle_samples(handles, spacing);
        let scale =
            crate::mesh::bbox_diagonal(&poly.iter().map(|p| p.extend(0.0)).collect::<Vec<_>>());
        for (h, s) in samples.iter().enumerate() {
            for &x in s {
                let near_edge = (0..poly.len()).any(|i| {
                    dist_to_segment(poly[i], poly[(i + 1) % poly.len()], x) < 1e-9 * scale
                });
                if !point_in_polygon(&poly, x) || near_edge {
                    return Err(WeightsError::HandleOutsideDomain { handle: h });
                }
            }
        }
        let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
        let mut outline_v = Vec::with_capacity(poly.len());
        for p in &poly {
            let v =
                cdt.insert(Point2::new(p.x, p.y))
                    .map_err(|e| WeightsError::DegeneratePolygon {
                        detail: format!("{e:?}"),
                    })?;
            outline_v.push(v);
        }
        for i in 0..outline_v.len() {
            let (a, b) = (outline_v[i], outline_v[(i + 1) % outline_v.len()]);
            if !cdt.can_add_constraint(a, b) {
                return Err(WeightsError::SelfIntersectingPolygon {
                    edge_a: i,
                    edge_b: i,
                });
            }
            cdt.add_constraint(a, b);
        }
        for s in &samples {
            for &x in s {
                cdt.insert(Point2::new(x.x, x.y))
                    .map_err(|e| WeightsError::DegeneratePolygon {
                        detail: format!("{e:?}"),
                    })?;
            }
        }
        let area: f64 = (0..poly.len())
            .map(|i| poly[i].perp_dot(poly[(i + 1) % poly.len()]))
            .sum::<f64>()
            * 0.5;
        let budget = (50.0 * area / max_area) as usize + 10 * poly.len() + 1000;
        let result = cdt.refine(
            RefinementParameters::<f64>::new()
                .exclude_outer_faces(true)
                .with_max_allowed_area(max_area)
                .with_angle_limit(AngleLimit::from_deg(25.0))
                .with_max_additional_vertices(budget),
        );
        if !result.refinement_complete {
            warn!("domain refinement stopped at its vertex budget; triangle quality may be lower");
        }
        let excluded: std::collections::HashSet<_> =
            result.excluded_faces.iter().copied().collect();
        let faces: Vec<[usize; 3]> = cdt
            .inner_faces()
            .filter(|f| !excluded.contains(&f.fix()))
            .map(|f| f.vertices().map(|v| v.fix().index()))
            .collect();
        let pos: Vec<DVec2> = cdt
            .vertices()
            .map(|v| DVec2::new(v.position().x, v.position().y))
            .collect();
        let mut d = Self::compact(&pos, &faces, &samples, scale)?;
        d.on_boundary = d
            .positions
            .iter()
            .map(|&x| {
                (0..poly.len()).any(|i| {
                    dist_to_segment(poly[i], poly[(i + 1) % poly.len()], x) <= 1e-9 * scale
                })
            })
            .collect();
        Ok(d)
    }

    /// Triangulates the opaque part (alpha ≥ `threshold`) of a `width × height` alpha mask
    /// (row-major, one byte per pixel, pixel centres at `(x + 0.5, y + 0.5)`), with grid points
    /// every `spacing` pixels and handles inserted as vertices.
    ///
    /// # Errors
    /// Mask length mismatch, bad spacing, no opaque pixels, a handle on a transparent pixel.
    pub fn from_alpha_mask(
        alpha: &[u8],
        width: usize,
        height: usize,
        threshold: u8,
        spacing: f64,
        handles: &[Handle2],
    ) -> Result<Self, WeightsError> {
        let _span = info_span!(
            "domain_from_alpha_mask",
            width,
            height,
            handles = handles.len()
        )
        .entered();
        if alpha.len() != width * height || width == 0 || height == 0 {
            return Err(WeightsError::InvalidParameter {
                name: "alpha",
                detail: format!("{} bytes for a {width}×{height} mask", alpha.len()),
            });
        }
        if !(spacing >= 1.0 && spacing.is_finite()) {
            return Err(WeightsError::InvalidParameter {
                name: "spacing",
                detail: format!("{spacing} must be ≥ 1 pixel"),
            });
        }
        check_handles(handles)?;
        let opaque = |p: DVec2| -> bool {
            let (x, y) = (p.x.floor(), p.y.floor());
            x >= 0.0
                && y >= 0.0
                && (x as usize) < width
                && (y as usize) < height
                && alpha[y as usize * width + x as usize] >= threshold
        };
        let samples = handle_samples(handles, spacing);
        for (h, s) in samples.iter().enumerate() {
            if s.iter().any(|&x| !opaque(x)) {
                return Err(WeightsError::HandleOutsideDomain { handle: h });
            }
        }
        let mut dt = DelaunayTriangulation::<Point2<f64>>::new();
        let nx = (width as f64 / spacing).floor() as usize;
        let ny = (height as f64 / spacing).floor() as usize;
        for gy in 0..=ny {
            for gx in 0..=nx {
                let p = DVec2::new(
                    (gx as f64 * spacing + 0.5).min(width as f64 - 0.5),
                    (gy as f64 * spacing + 0.5).min(height as f64 - 0.5),
                );
                if opaque(p) {
                    let _ = dt.insert(Point2::new(p.x, p.y));
                }
            }
        }
        for s in &samples {
            for &x in s {
                let _ = dt.insert(Point2::new(x.x, x.y));
            }
        }
        let pos: Vec<DVec2> = dt
            .vertices()
            .map(|v| DVec2::new(v.position().x, v.position().y))
            .collect();
        let faces: Vec<[usize; 3]> = dt
            .inner_faces()
            .map(|f| f.vertices().map(|v| v.fix().index()))
            .filter(|t| {
                let [a, b, c] = t.map(|i| pos[i]);
                let max_edge = (a - b).length().max((b - c).length()).max((c - a).length());
                max_edge <= 2.0 * spacing
                    && opaque((a + b + c) / 3.0)
                    && opaque((a + b) * 0.5)
                    && opaque((b + c) * 0.5)
                    && opaque((c + a) * 0.5)
            })
            .collect();
        if faces.is_empty() {
            return Err(WeightsError::Empty {
                what: "alpha mask domain (no opaque triangles)",
            });
        }
        let scale = (width as f64).hypot(height as f64);
        let mut d = Self::compact(&pos, &faces, &samples, scale)?;
        d.on_boundary = vec![false; d.positions.len()];
        Ok(d)
    }

    /// Keeps the vertices used by `faces`, orients triangles counter-clockwise and finds the
    /// handle samples' vertices.
    fn compact(
        pos: &[DVec2],
        faces: &[[usize; 3]],
        samples: &[Vec<DVec2>],
        scale: f64,
    ) -> Result<Self, WeightsError> {
        let mut map = vec![u32::MAX; pos.len()];
        let mut positions = Vec::new();
        let mut triangles = Vec::with_capacity(faces.len());
        for f in faces {
            let mut t = [0u32; 3];
            for k in 0..3 {
                if map[f[k]] == u32::MAX {
                    map[f[k]] = positions.len() as u32;
                    positions.push(pos[f[k]]);
                }
                t[k] = map[f[k]];
            }
            let [a, b, c] = t.map(|i| positions[i as usize]);
            if (b - a).perp_dot(c - a) < 0.0 {
                t.swap(1, 2);
            }
            triangles.push(t);
        }
        // Handle vertices: exact position match (spade keeps inserted coordinates).
        let tol = 1e-12 * scale.max(1.0);
        let mut handle_vertices = Vec::with_capacity(samples.len());
        for (h, s) in samples.iter().enumerate() {
            let mut vs = Vec::with_capacity(s.len());
            for &x in s {
                let found = (0..pos.len())
                    .filter(|&i| map[i] != u32::MAX)
                    .find(|&i| (pos[i] - x).length() <= tol);
                match found {
                    Some(i) => vs.push(map[i]),
                    None => return Err(WeightsError::HandleOutsideDomain { handle: h }),
                }
            }
            vs.sort_unstable();
            vs.dedup();
            handle_vertices.push(vs);
        }
        Ok(Self {
            on_boundary: vec![false; positions.len()],
            positions,
            triangles,
            handle_vertices,
        })
    }

    /// Positions lifted to `z = 0` (for [`crate::bbw()`] and the operators).
    pub fn positions3(&self) -> Vec<DVec3> {
        self.positions.iter().map(|p| p.extend(0.0)).collect()
    }

    /// Positions as `f32` (for `sinew_deform::skin2d`).
    pub fn positions_f32(&self) -> Vec<Vec2> {
        self.positions.iter().map(|p| p.as_vec2()).collect()
    }
}
