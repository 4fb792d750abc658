//! Harmonic coordinates (Joshi, Meyer, DeRose, Green & Sanocki 2007).
//!
//! For a cage with vertices `c_i`, coordinate `h_i` is the solution of Laplace's equation in the
//! cage interior whose boundary values are the cage's piecewise-linear "hat" function of
//! vertex `i`. All cage vertices share one sparse Cholesky factorisation (one solve each).
//! They reproduce linear functions (`Σ h_i c_i = x`), are non-negative and sum to 1.
//!
//! - [`HarmonicCoords2`]: 2D polygon cage; the interior is triangulated ([`Domain2`]), the
//!   cotangent Laplacian (exact cotangents — the refined triangulation has no tiny angles) is
//!   solved with the outline's piecewise-linear values; evaluation at a point is barycentric
//!   interpolation in its triangle. P1 finite elements reproduce linear functions exactly.
//! - [`HarmonicCoords3`]: 3D closed triangle cage; as in the paper, a regular grid over the
//!   cage's bounding box with the 7-point Laplacian. Grid nodes inside the cage (generalised
//!   winding number > ½) are unknowns. The nodes just outside (every node of a grid cell that
//!   has an inside node) are the Dirichlet boundary; their values are the cage's boundary
//!   function extended by 3D mean value coordinates (which equal the piecewise-linear values
//!   on the cage surface and are linear-precise), so the discrete solution reproduces linear
//!   functions exactly. Evaluation is trilinear in the grid cell; a point in a cell without
//!   values (thinner than a cell) falls back to mean value coordinates.

use glam::{DVec2, DVec3, Vec2};
use rayon::prelude::*;
use tracing::info_span;

use crate::domain2d::Domain2;
use crate::mesh::{check_triangles, to_f64_checked};
use crate::mvc::mvc3;
use crate::operators::{CotanClamp, cotan_laplacian};
use crate::sparse::{CsrMatrix, SpdFactor};
use crate::{WeightMatrix, WeightsError};

/// Harmonic coordinates of a 2D polygon cage over a triangulation of its interior.
#[derive(Clone, Debug)]
pub struct HarmonicCoords2 {
    /// The cage polygon (counter-clockwise).
    pub cage: Vec<DVec2>,
    /// The triangulated interior.
    pub domain: Domain2,
    /// Coordinates at the domain vertices (`domain vertices × cage vertices`).
    pub weights: WeightMatrix,
    grid: TriGrid,
}

/// Uniform bucket grid over triangles for point location.
#[derive(Clone, Debug)]
struct TriGrid {
    lo: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl TriGrid {
    fn new(p: &[DVec2], tris: &[[u32; 3]]) -> Self {
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for q in p {
            lo = lo.min(*q);
            hi = hi.max(*q);
        }
        let ext = (hi - lo).max(DVec2::splat(1e-12));
        let cell = (ext.x * ext.y / tris.len().max(1) as f64).sqrt().max(1e-12) * 1.5;
        let nx = ((ext.x / cell).ceil() as usize).max(1);
        let ny = ((ext.y / cell).ceil() as usize).max(1);
        let idx = |q: DVec2| -> (usize, usize) {
            (
                (((q.x - lo.x) / cell) as usize).min(nx - 1),
                (((q.y - lo.y) / cell) as usize).min(ny - 1),
            )
        };
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for (t, tri) in tris.iter().enumerate() {
            let (mut a, mut b) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for &v in tri {
                a = a.min(p[v as usize]);
                b = b.max(p[v as usize]);
            }
            let (x0, y0) = idx(a);
            let (x1, y1) = idx(b);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    pairs.push(((y * nx + x) as u32, t as u32));
                }
            }
        }
        pairs.sort_unstable();
        let mut start = vec![0u32; nx * ny + 1];
        for &(c, _) in &pairs {
            start[c as usize + 1] += 1;
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        Self {
            lo,
            cell,
            nx,
            ny,
            start,
            items: pairs.into_iter().map(|(_, t)| t).collect(),
        }
    }

    /// Triangle containing `x` and its barycentric coordinates.
    fn locate(&self, p: &[DVec2], tris: &[[u32; 3]], x: DVec2) -> Option<(usize, [f64; 3])> {
        let gx = (x.x - self.lo.x) / self.cell;
        let gy = (x.y - self.lo.y) / self.cell;
        if gx < -1e-9 || gy < -1e-9 || gx > self.nx as f64 + 1e-9 || gy > self.ny as f64 + 1e-9 {
            return None;
        }
        let c = (gy as usize).min(self.ny - 1) * self.nx + (gx as usize).min(self.nx - 1);
        let mut best: Option<(usize, [f64; 3], f64)> = None;
        for &t in &self.items[self.start[c] as usize..self.start[c + 1] as usize] {
            let [a, b, cc] = tris[t as usize].map(|v| p[v as usize]);
            let d = (b - a).perp_dot(cc - a);
            if d == 0.0 {
                continue;
            }
            let l1 = (b - x).perp_dot(cc - x) / d;
            let l2 = (cc - x).perp_dot(a - x) / d;
            let l3 = 1.0 - l1 - l2;
            let worst = l1.min(l2).min(l3);
            if best.as_ref().is_none_or(|b| worst > b.2) {
                best = Some((t as usize, [l1, l2, l3], worst));
            }
        }
        best.filter(|b| b.2 >= -1e-9).map(|b| (b.0, b.1))
    }
}

impl HarmonicCoords2 {
    /// Computes harmonic coordinates of a simple polygon cage, triangulating its interior with
    /// triangles of area at most `max_area`.
    ///
    /// # Errors
    /// [`WeightsError::EmptyCage`] for fewer than 3 vertices; polygon errors (self-intersection,
    /// degeneracy); factorisation failure.
    pub fn new(cage: &[Vec2], max_area: f64) -> Result<Self, WeightsError> {
        let _span = info_span!("harmonic_coords_2d", cage = cage.len()).entered();
        if cage.len() < 3 {
            return Err(WeightsError::EmptyCage {
                detail: "a 2D cage needs at least 3 vertices",
            });
        }
        let domain = Domain2::from_polygon(cage, &[], max_area)?;
        let poly = crate::domain2d::validate_polygon(cage)?;
        let n = domain.positions.len();
        let m = poly.len();
        // Boundary values: the hat functions of the outline, by position along its edges.
        let scale = poly.iter().fold(0.0f64, |s, p| s.max(p.length())).max(1.0);
        let mut boundary: Vec<Option<Vec<(usize, f64)>>> = vec![None; n];
        for v in 0..n {
            if !domain.on_boundary[v] {
                continue;
            }
            let x = domain.positions[v];
            let mut best = (f64::INFINITY, 0, 0.0);
            for i in 0..m {
                let (a, b) = (poly[i], poly[(i + 1) % m]);
                let ab = b - a;
                let t = ((x - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                let d = (a + ab * t - x).length();
                if d < best.0 {
                    best = (d, i, t);
                }
            }
            let _ = scale;
            let (_, i, t) = best;
            boundary[v] = Some(vec![(i, 1.0 - t), ((i + 1) % m, t)]);
        }
        let lap = cotan_laplacian(&domain.positions3(), &domain.triangles, CotanClamp::Exact);
        let mut weights = WeightMatrix::zeros(n, m);
        for v in 0..n {
            if let Some(b) = &boundary[v] {
                for &(i, w) in b {
                    weights.row_mut(v)[i] += w;
                }
            }
        }
        let mut imap = vec![usize::MAX; n];
        let mut interior = Vec::new();
        for v in 0..n {
            if boundary[v].is_none() {
                imap[v] = interior.len();
                interior.push(v);
            }
        }
        let ni = interior.len();
        if ni > 0 {
            // −L_II h_I = L_IB h_B.
            let mut t = Vec::new();
            let mut rhs = vec![0.0; ni * m];
            for (k, &v) in interior.iter().enumerate() {
                let (cols, vals) = lap.row(v);
                for (&c, &val) in cols.iter().zip(vals) {
                    if imap[c] != usize::MAX {
                        t.push((k, imap[c], -val));
                    } else {
                        for i in 0..m {
                            rhs[i * ni + k] += val * weights.get(c, i);
                        }
                    }
                }
            }
            let a = CsrMatrix::from_triplets(ni, ni, t);
            let f = SpdFactor::new(&a, "2D harmonic coordinates")?;
            f.solve_columns(&mut rhs, m);
            for (k, &v) in interior.iter().enumerate() {
                for i in 0..m {
                    weights.row_mut(v)[i] = rhs[i * ni + k];
                }
            }
        }
        let grid = TriGrid::new(&domain.positions, &domain.triangles);
        Ok(Self {
            cage: poly,
            domain,
            weights,
            grid,
        })
    }

    /// Interpolates the coordinates at `x` into `out` (`cage.len()` entries). Returns `false`
    /// (and leaves `out` zero) if `x` is outside the triangulated cage interior.
    pub fn eval(&self, x: Vec2, out: &mut [f64]) -> bool {
        out.iter_mut().for_each(|w| *w = 0.0);
        let Some((t, b)) =
            self.grid
                .locate(&self.domain.positions, &self.domain.triangles, x.as_dvec2())
        else {
            return false;
        };
        for (k, &v) in self.domain.triangles[t].iter().enumerate() {
            for (o, w) in out.iter_mut().zip(self.weights.row(v as usize)) {
                *o += b[k] * w;
            }
        }
        true
    }

    /// The cotangent Laplacian of the interior triangulation (for checking harmonicity).
    pub fn laplacian(&self) -> CsrMatrix {
        cotan_laplacian(
            &self.domain.positions3(),
            &self.domain.triangles,
            CotanClamp::Exact,
        )
    }
}

/// Harmonic coordinates of a closed 3D triangle cage on a regular grid.
#[derive(Clone, Debug)]
pub struct HarmonicCoords3 {
    cage_vertices: Vec<DVec3>,
    cage_triangles: Vec<[u32; 3]>,
    lo: DVec3,
    h: f64,
    dims: [usize; 3],
    /// Per grid node: row into `node_weights` or `u32::MAX` (no value).
    node_row: Vec<u32>,
    node_weights: WeightMatrix,
    /// Per grid node: inside the cage.
    inside: Vec<bool>,
}

fn winding_number(v: &[DVec3], t: &[[u32; 3]], x: DVec3) -> f64 {
    // Van Oosterom & Strackee solid angle per triangle.
    let mut s = 0.0;
    for tri in t {
        let [a, b, c] = tri.map(|i| v[i as usize] - x);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        s += 2.0 * num.atan2(den);
    }
    s / (4.0 * std::f64::consts::PI)
}

impl HarmonicCoords3 {
    /// Computes harmonic coordinates of a closed, consistently oriented triangle cage on a grid
    /// with `resolution` cells along the bounding box's longest side (plus one padding cell
    /// around).
    ///
    /// # Errors
    /// [`WeightsError::EmptyCage`], index/finite errors, a resolution below 4, or a cage with
    /// no grid node inside (too thin for the resolution).
    pub fn new(
        vertices: &[glam::Vec3],
        triangles: &[[u32; 3]],
        resolution: usize,
    ) -> Result<Self, WeightsError> {
        let _span = info_span!("harmonic_coords_3d", cage = vertices.len(), resolution).entered();
        if vertices.is_empty() || triangles.is_empty() {
            return Err(WeightsError::EmptyCage {
                detail: "a 3D cage needs vertices and triangles",
            });
        }
        if resolution < 4 {
            return Err(WeightsError::InvalidParameter {
                name: "resolution",
                detail: format!("{resolution} < 4"),
            });
        }
        let cv = to_f64_checked(vertices, "cage vertex")?;
        check_triangles(triangles, cv.len(), "cage")?;
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &cv {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let h = (hi - lo).max_element() / resolution as f64;
        if h.is_nan() || h <= 0.0 {
            return Err(WeightsError::EmptyCage {
                detail: "cage has zero extent",
            });
        }
        lo -= DVec3::splat(1.5 * h);
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / h).ceil() as usize) + 2);
        let node = |i: usize, j: usize, k: usize| (k * dims[1] + j) * dims[0] + i;
        let pos = |i: usize, j: usize, k: usize| lo + DVec3::new(i as f64, j as f64, k as f64) * h;
        let total = dims[0] * dims[1] * dims[2];
        let inside: Vec<bool> = (0..total)
            .into_par_iter()
            .map(|id| {
                let i = id % dims[0];
                let j = (id / dims[0]) % dims[1];
                let k = id / (dims[0] * dims[1]);
                winding_number(&cv, triangles, pos(i, j, k)).abs() > 0.5
            })
            .collect();
        // Boundary: outside nodes that are corners of a cell with an inside corner.
        let mut shell = vec![false; total];
        for k in 0..dims[2] - 1 {
            for j in 0..dims[1] - 1 {
                for i in 0..dims[0] - 1 {
                    let corners = [0, 1].iter().flat_map(|&dk| {
                        [0, 1].iter().flat_map(move |&dj| {
                            [0, 1].iter().map(move |&di| node(i + di, j + dj, k + dk))
                        })
                    });
                    let c: Vec<usize> = corners.collect();
                    if c.iter().any(|&n| inside[n]) {
                        for &n in &c {
                            if !inside[n] {
                                shell[n] = true;
                            }
                        }
                    }
                }
            }
        }
        let m = cv.len();
        let mut node_row = vec![u32::MAX; total];
        let mut unknowns = Vec::new();
        let mut fixed = Vec::new();
        for id in 0..total {
            if inside[id] {
                node_row[id] = (unknowns.len() + fixed.len()) as u32;
                unknowns.push(id);
            } else if shell[id] {
                node_row[id] = (unknowns.len() + fixed.len()) as u32;
                fixed.push(id);
            }
        }
        if unknowns.is_empty() {
            return Err(WeightsError::InvalidParameter {
                name: "resolution",
                detail: "no grid node lies inside the cage; raise the resolution".into(),
            });
        }
        let rows = unknowns.len() + fixed.len();
        let mut node_weights = WeightMatrix::zeros(rows, m);
        // Dirichlet values by MVC (parallel, each node independent).
        let fixed_vals: Vec<Vec<f64>> = fixed
            .par_iter()
            .map(|&id| {
                let i = id % dims[0];
                let j = (id / dims[0]) % dims[1];
                let k = id / (dims[0] * dims[1]);
                let mut w = vec![0.0; m];
                let mut d = vec![0.0; m];
                let mut u = vec![DVec3::ZERO; m];
                mvc3(&cv, triangles, pos(i, j, k), &mut w, &mut d, &mut u);
                w
            })
            .collect();
        for (id, w) in fixed.iter().zip(&fixed_vals) {
            node_weights
                .row_mut(node_row[*id] as usize)
                .copy_from_slice(w);
        }
        let ni = unknowns.len();
        let mut umap = vec![usize::MAX; total];
        for (r, &id) in unknowns.iter().enumerate() {
            umap[id] = r;
        }
        let mut t = Vec::with_capacity(ni * 7);
        let mut rhs = vec![0.0; ni * m];
        for (r, &id) in unknowns.iter().enumerate() {
            let i = id % dims[0];
            let j = (id / dims[0]) % dims[1];
            let k = id / (dims[0] * dims[1]);
            t.push((r, r, 6.0));
            let nbrs = [
                (i.wrapping_sub(1), j, k),
                (i + 1, j, k),
                (i, j.wrapping_sub(1), k),
                (i, j + 1, k),
                (i, j, k.wrapping_sub(1)),
                (i, j, k + 1),
            ];
            for (a, b, c) in nbrs {
                if a >= dims[0] || b >= dims[1] || c >= dims[2] {
                    continue; // cannot happen: inside nodes are padded away from the border
                }
                let nid = node(a, b, c);
                if umap[nid] != usize::MAX {
                    t.push((r, umap[nid], -1.0));
                } else {
                    let row = node_weights.row(node_row[nid] as usize);
                    for q in 0..m {
                        rhs[q * ni + r] += row[q];
                    }
                }
            }
        }
        let a = CsrMatrix::from_triplets(ni, ni, t);
        let f = SpdFactor::new(&a, "3D harmonic coordinates")?;
        f.solve_columns(&mut rhs, m);
        for (r, &id) in unknowns.iter().enumerate() {
            let row = node_weights.row_mut(node_row[id] as usize);
            for q in 0..m {
                row[q] = rhs[q * ni + r];
            }
        }
        Ok(Self {
            cage_vertices: cv,
            cage_triangles: triangles.to_vec(),
            lo,
            h,
            dims,
            node_row,
            node_weights,
            inside,
        })
    }

    /// Grid spacing.
    pub fn spacing(&self) -> f64 {
        self.h
    }

    /// Number of cage vertices (coordinates per point).
    pub fn cage_vertex_count(&self) -> usize {
        self.cage_vertices.len()
    }

    /// Evaluates the coordinates at `x` into `out` (trilinear on the grid, or MVC where the
    /// grid has no values).
    pub fn eval(&self, x: DVec3, out: &mut [f64]) {
        out.iter_mut().for_each(|w| *w = 0.0);
        let g = (x - self.lo) / self.h;
        let base = g.floor();
        let ok = base.x >= 0.0
            && base.y >= 0.0
            && base.z >= 0.0
            && (base.x as usize) + 1 < self.dims[0]
            && (base.y as usize) + 1 < self.dims[1]
            && (base.z as usize) + 1 < self.dims[2];
        if ok {
            let (i, j, k) = (base.x as usize, base.y as usize, base.z as usize);
            let f = g - base;
            let mut rows = [0u32; 8];
            let mut all = true;
            for c in 0..8 {
                let (di, dj, dk) = (c & 1, (c >> 1) & 1, (c >> 2) & 1);
                let id = ((k + dk) * self.dims[1] + (j + dj)) * self.dims[0] + (i + di);
                rows[c] = self.node_row[id];
                all &= rows[c] != u32::MAX;
            }
            if all {
                for (c, &r) in rows.iter().enumerate() {
                    let (di, dj, dk) = (c & 1, (c >> 1) & 1, (c >> 2) & 1);
                    let wx = if di == 1 { f.x } else { 1.0 - f.x };
                    let wy = if dj == 1 { f.y } else { 1.0 - f.y };
                    let wz = if dk == 1 { f.z } else { 1.0 - f.z };
                    let s = wx * wy * wz;
                    for (o, w) in out.iter_mut().zip(self.node_weights.row(r as usize)) {
                        *o += s * w;
                    }
                }
                return;
            }
        }
        let m = self.cage_vertices.len();
        let mut d = vec![0.0; m];
        let mut u = vec![DVec3::ZERO; m];
        mvc3(
            &self.cage_vertices,
            &self.cage_triangles,
            x,
            out,
            &mut d,
            &mut u,
        );
    }

    /// Residual of the 7-point Laplacian at every inside grid node, per cage vertex: the largest
    /// `|6 h_c − Σ_nbr h_nbr|` (≈ 0 for a harmonic solution).
    pub fn max_interior_laplacian(&self) -> f64 {
        let mut worst = 0.0f64;
        let d = self.dims;
        for k in 1..d[2] - 1 {
            for j in 1..d[1] - 1 {
                for i in 1..d[0] - 1 {
                    let id = (k * d[1] + j) * d[0] + i;
                    if !self.inside[id] {
                        continue;
                    }
                    let nb = [
                        id - 1,
                        id + 1,
                        id - d[0],
                        id + d[0],
                        id - d[0] * d[1],
                        id + d[0] * d[1],
                    ];
                    let c = self.node_weights.row(self.node_row[id] as usize);
                    for q in 0..c.len() {
                        let s: f64 = nb
                            .iter()
                            .map(|&n| self.node_weights.get(self.node_row[n] as usize, q))
                            .sum();
                        worst = worst.max((6.0 * c[q] - s).abs());
                    }
                }
            }
        }
        worst
    }
}
