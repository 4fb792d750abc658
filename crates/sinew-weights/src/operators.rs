//! Discrete operators on triangle meshes: the cotangent Laplacian and the lumped (barycentric)
//! mass matrix, in 2D (z = 0) and 3D.
//!
//! Convention: `L` is negative semi-definite, `(L f)_i = Σ_j ½ (cot α_ij + cot β_ij) (f_j − f_i)`,
//! so `−L` is the stiffness matrix of piecewise-linear finite elements and `M⁻¹ L` approximates
//! the Laplace–Beltrami operator.
//!
//! Robustness:
//! - Every cotangent is clamped to `[−COT_MAX, COT_MAX]`; a triangle with (near-)zero area
//!   therefore contributes finite, bounded weights instead of infinities. With
//!   [`CotanClamp::Exact`] no other change is made, so linear functions stay in `L`'s kernel on
//!   interior vertices (harmonic coordinates rely on it).
//! - [`CotanClamp::NonNegative`] additionally clamps each summed edge weight to `≥ 0`. `L` is
//!   then an M-matrix: the discrete maximum principle holds and solutions of heat/Laplace
//!   problems stay within their boundary values (bone heat uses it), at the price of exact
//!   linear precision on meshes with non-Delaunay (obtuse-opposite) edges.
//! - Mass: one third of each incident triangle's area per vertex (barycentric lumping); a
//!   vertex without area (isolated, or only degenerate triangles) gets mass 0 — callers that
//!   divide by it apply their own floor.

use glam::DVec3;

use crate::sparse::CsrMatrix;

/// Largest magnitude a cotangent may take (an angle of about 0.0057° or 179.994°).
pub const COT_MAX: f64 = 1.0e4;

/// How cotangent weights are clamped; see the module docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CotanClamp {
    /// Only the magnitude clamp `|cot| ≤ COT_MAX`.
    #[default]
    Exact,
    /// Magnitude clamp, then summed edge weights clamped to `≥ 0`.
    NonNegative,
}

fn cot(a: DVec3, b: DVec3) -> f64 {
    let c = a.cross(b).length();
    let d = a.dot(b);
    if c <= f64::MIN_POSITIVE {
        return if d >= 0.0 { COT_MAX } else { -COT_MAX };
    }
    (d / c).clamp(-COT_MAX, COT_MAX)
}

/// Cotangent Laplacian (`n × n`, symmetric, rows sum to zero). Triangles must be validated
/// (indices in range); degenerate triangles with repeated indices are skipped.
pub fn cotan_laplacian(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    clamp: CotanClamp,
) -> CsrMatrix {
    let n = positions.len();
    let mut edges: Vec<(usize, usize, f64)> = Vec::with_capacity(triangles.len() * 3);
    for t in triangles {
        let [a, b, c] = t.map(|v| v as usize);
        if a == b || b == c || a == c {
            continue;
        }
        let (pa, pb, pc) = (positions[a], positions[b], positions[c]);
        // Angle at c is opposite edge (a, b), and so on.
        for (i, j, o) in [(a, b, pc), (b, c, pa), (c, a, pb)] {
            let w = 0.5 * cot(positions[i] - o, positions[j] - o);
            let (lo, hi) = if i < j { (i, j) } else { (j, i) };
            edges.push((lo, hi, w));
        }
    }
    let w = CsrMatrix::from_triplets(n, n, edges);
    let mut diag = vec![0.0; n];
    let mut t = Vec::with_capacity(w.nnz() * 2 + n);
    for (i, j, mut v) in w.triplets() {
        if clamp == CotanClamp::NonNegative {
            v = v.max(0.0);
        }
        t.push((i, j, v));
        t.push((j, i, v));
        diag[i] -= v;
        diag[j] -= v;
    }
    for (i, d) in diag.into_iter().enumerate() {
        t.push((i, i, d));
    }
    CsrMatrix::from_triplets(n, n, t)
}

/// Lumped barycentric mass: a third of each incident triangle's area per vertex.
pub fn mass_barycentric(positions: &[DVec3], triangles: &[[u32; 3]]) -> Vec<f64> {
    let mut m = vec![0.0; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|v| v as usize);
        let area = 0.5
            * (positions[b] - positions[a])
                .cross(positions[c] - positions[a])
                .length();
        for v in [a, b, c] {
            m[v] += area / 3.0;
        }
    }
    m
}

/// Lifts 2D points to `z = 0` for the operators above.
pub fn lift2(p: &[glam::DVec2]) -> Vec<DVec3> {
    p.iter().map(|q| q.extend(0.0)).collect()
}
