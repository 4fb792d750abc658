//! Mesh validation and topology helpers shared by the methods (validation happens once, up
//! front, so the numerical code can index without checks failing at run time).

use glam::{DVec3, Vec3};

use crate::WeightsError;

/// Converts positions to `f64`, rejecting non-finite ones.
///
/// # Errors
/// [`WeightsError::NonFinite`] naming `what` and the index.
pub fn to_f64_checked(positions: &[Vec3], what: &'static str) -> Result<Vec<DVec3>, WeightsError> {
    positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if p.is_finite() {
                Ok(p.as_dvec3())
            } else {
                Err(WeightsError::NonFinite { what, index: i })
            }
        })
        .collect()
}

/// Checks that every triangle index is below `vertex_count`.
///
/// # Errors
/// [`WeightsError::Empty`] for no triangles, [`WeightsError::IndexOutOfRange`] otherwise.
pub fn check_triangles(
    triangles: &[[u32; 3]],
    vertex_count: usize,
    what: &'static str,
) -> Result<(), WeightsError> {
    if triangles.is_empty() || vertex_count == 0 {
        return Err(WeightsError::Empty { what });
    }
    for (t, tri) in triangles.iter().enumerate() {
        for &v in tri {
            if v as usize >= vertex_count {
                return Err(WeightsError::IndexOutOfRange {
                    triangle: t,
                    vertex: v,
                    count: vertex_count,
                });
            }
        }
    }
    Ok(())
}

/// Connected components over triangle edges: `component[v]` (isolated vertices get their own
/// component) and the component count. Labels are numbered by smallest vertex, deterministic.
pub fn components(vertex_count: usize, triangles: &[[u32; 3]]) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..vertex_count).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for t in triangles {
        for e in 0..3 {
            let a = find(&mut parent, t[e] as usize);
            let b = find(&mut parent, t[(e + 1) % 3] as usize);
            if a != b {
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                parent[hi] = lo;
            }
        }
    }
    let mut label = vec![usize::MAX; vertex_count];
    let mut comp = vec![0; vertex_count];
    let mut count = 0;
    for v in 0..vertex_count {
        let r = find(&mut parent, v);
        if label[r] == usize::MAX {
            label[r] = count;
            count += 1;
        }
        comp[v] = label[r];
    }
    (comp, count)
}

/// Undirected edges with exactly one incident triangle (the mesh boundary), sorted.
pub fn boundary_edges(triangles: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let mut edges: Vec<(u32, u32)> = triangles
        .iter()
        .flat_map(|t| (0..3).map(move |e| (t[e], t[(e + 1) % 3])))
        .filter(|(a, b)| a != b)
        .map(|(a, b)| if a < b { (a, b) } else { (b, a) })
        .collect();
    edges.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < edges.len() {
        let mut j = i;
        while j < edges.len() && edges[j] == edges[i] {
            j += 1;
        }
        if j - i == 1 {
            out.push(edges[i]);
        }
        i = j;
    }
    out
}

/// Diagonal of the axis-aligned bounding box (0 for no points).
pub fn bbox_diagonal(p: &[DVec3]) -> f64 {
    if p.is_empty() {
        return 0.0;
    }
    let (lo, hi) = p.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &q| (lo.min(q), hi.max(q)),
    );
    (hi - lo).length()
}
