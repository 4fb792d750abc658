//! Bone heat (Baran & Popović 2007, "Automatic Rigging and Animation of 3D Characters").
//!
//! Each vertex `i` finds its nearest *visible* bone segment (the segment from the vertex to the
//! closest point on the bone must not cross the mesh; tested through a [`TriangleBvh`]), at
//! distance `d_i`, and gets `H_ii = c / d_i²` (`0` if no bone is visible). Then, for every joint
//! `j`, `(−L + M H) w_j = M H p_j`, where `L` is the cotangent Laplacian (non-negative edge
//! weights, so the maximum principle keeps `w` in `[0, 1]`), `M` the lumped mass and `p_j(i) = 1`
//! when joint `j` owns vertex `i`'s nearest visible bone (`1/k` for `k` equally near joints).
//! The matrix is the same for all joints: one sparse Cholesky factorisation, one solve per
//! joint. Finally each row is clamped to `[0, 1]`, and [`WeightMatrix::to_influences`] keeps the
//! K largest and renormalises.
//!
//! What meshes get:
//! - **Several connected components**: each is solved in the same system. A component in which
//!   no vertex sees any bone would make the system singular; its vertices are instead treated
//!   as if every nearest bone were visible (warning with the count).
//! - **Isolated vertices** (in no triangle) and vertices whose triangles all have zero area
//!   have no Laplacian row: they are bound rigidly to their nearest bone (warning).
//! - **Non-manifold** edges/vertices: the cotangent Laplacian simply sums all incident
//!   triangles, which keeps it symmetric and negative semi-definite; nothing fails.
//! - **Open meshes**: the visibility test assumes a closed surface. By default
//!   ([`OpenMeshPolicy::Error`]) an open mesh is rejected with [`WeightsError::OpenMesh`];
//!   [`OpenMeshPolicy::Proceed`] goes on with a warning (holes only make more bones visible).

use glam::{DVec3, Vec3};
use tracing::{info_span, warn};

use crate::bvh::TriangleBvh;
use crate::mesh::{bbox_diagonal, boundary_edges, check_triangles, components, to_f64_checked};
use crate::operators::{CotanClamp, cotan_laplacian, mass_barycentric};
use crate::sparse::{CsrMatrix, SpdFactor};
use crate::{WeightMatrix, WeightsError};

/// A bone as a segment in model space, owned by a joint (the joint whose transform moves it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bone {
    /// Segment start.
    pub start: Vec3,
    /// Segment end (may equal `start`: a point bone).
    pub end: Vec3,
    /// Joint (weight column) this bone belongs to.
    pub joint: u16,
}

/// What to do with a mesh that is not closed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OpenMeshPolicy {
    /// Reject with [`WeightsError::OpenMesh`].
    #[default]
    Error,
    /// Go on with a warning; visibility is tested against the triangles that exist.
    Proceed,
}

/// Options of [`bone_heat`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeatOptions {
    /// Heat constant `c` in `H_ii = c / d_i²` (Baran & Popović use 1).
    pub heat_constant: f64,
    /// Relative distance within which bones count as equally near (shared `p`).
    pub tie_tolerance: f64,
    /// Test visibility of bones (the paper's method); `false` uses the nearest bone.
    pub visibility: bool,
    /// What to do with open meshes.
    pub open_mesh: OpenMeshPolicy,
    /// Solve on the mesh with vertices at bit-identical positions merged (glTF splits vertices
    /// along UV and normal seams, and some models, like Fox, are triangle soups: unwelded, heat
    /// cannot diffuse across a seam). Every copy of a merged vertex gets the same weights.
    pub weld: bool,
}

impl Default for HeatOptions {
    fn default() -> Self {
        Self {
            heat_constant: 1.0,
            tie_tolerance: 1e-3,
            visibility: true,
            open_mesh: OpenMeshPolicy::Error,
            weld: true,
        }
    }
}

/// Merges vertices at bit-identical positions: the unique positions (in first-seen order),
/// the triangles over them (those that collapse to an edge or a point are dropped), and each
/// original vertex's unique index.
pub fn weld(positions: &[Vec3], triangles: &[[u32; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<u32>) {
    let mut index: std::collections::HashMap<[u32; 3], u32> = std::collections::HashMap::new();
    let mut unique = Vec::new();
    let map: Vec<u32> = positions
        .iter()
        .map(|p| {
            let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
            *index.entry(key).or_insert_with(|| {
                unique.push(*p);
                (unique.len() - 1) as u32
            })
        })
        .collect();
    let tris = triangles
        .iter()
        .map(|t| t.map(|v| map[v as usize]))
        .filter(|[a, b, c]| a != b && b != c && a != c)
        .collect();
    (unique, tris, map)
}

/// Bones from a skeleton: one segment from each joint with a parent to that joint, owned by the
/// parent (it rotates with the parent). A joint that is nobody's parent and has no parent (a
/// lone root) gets a point bone so it still receives weight. `model_positions[j]` is joint `j`'s
/// model-space position, `parents[j]` its parent.
pub fn bones_from_skeleton(model_positions: &[Vec3], parents: &[Option<u16>]) -> Vec<Bone> {
    let mut bones = Vec::new();
    let mut has_child = vec![false; model_positions.len()];
    for (j, p) in parents.iter().enumerate() {
        if let Some(p) = *p
            && (p as usize) < model_positions.len()
            && j < model_positions.len()
        {
            {
                bones.push(Bone {
                    start: model_positions[p as usize],
                    end: model_positions[j],
                    joint: p,
                });
                has_child[p as usize] = true;
            }
        }
    }
    for (j, p) in parents.iter().enumerate() {
        if p.is_none() && !has_child[j] && j < model_positions.len() {
            bones.push(Bone {
                start: model_positions[j],
                end: model_positions[j],
                joint: j as u16,
            });
        }
    }
    bones
}

fn closest_on_segment(a: DVec3, b: DVec3, p: DVec3) -> DVec3 {
    let ab = b - a;
    let l2 = ab.length_squared();
    if l2 <= 0.0 {
        return a;
    }
    a + ab * ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
}

/// Bone heat weights: `positions.len() × joint_count` dense weights (rows sum to 1, values in
/// `[0, 1]`). See the module docs for the method and what unusual meshes get.
///
/// # Errors
/// Empty mesh or no bones, out-of-range indices, non-finite positions, a bone joint
/// `≥ joint_count`, an open mesh under [`OpenMeshPolicy::Error`], or a failed factorisation.
pub fn bone_heat(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    bones: &[Bone],
    joint_count: usize,
    options: &HeatOptions,
) -> Result<WeightMatrix, WeightsError> {
    let _span = info_span!("bone_heat", vertices = positions.len(), bones = bones.len()).entered();
    let p = to_f64_checked(positions, "vertex")?;
    check_triangles(triangles, p.len(), "mesh")?;
    if options.weld {
        let (wp, wt, map) = weld(positions, triangles);
        if wp.len() < positions.len() {
            let unwelded = HeatOptions {
                weld: false,
                ..*options
            };
            let ww = bone_heat(&wp, &wt, bones, joint_count, &unwelded)?;
            let mut w = WeightMatrix::zeros(positions.len(), joint_count);
            for (i, &u) in map.iter().enumerate() {
                w.row_mut(i).copy_from_slice(ww.row(u as usize));
            }
            return Ok(w);
        }
    }
    if bones.is_empty() {
        return Err(WeightsError::Empty { what: "bone list" });
    }
    let mut segs = Vec::with_capacity(bones.len());
    for (i, b) in bones.iter().enumerate() {
        if !b.start.is_finite() || !b.end.is_finite() {
            return Err(WeightsError::NonFinite {
                what: "bone",
                index: i,
            });
        }
        if b.joint as usize >= joint_count {
            return Err(WeightsError::InvalidParameter {
                name: "bones",
                detail: format!(
                    "bone {i} has joint {} but joint_count is {joint_count}",
                    b.joint
                ),
            });
        }
        segs.push((b.start.as_dvec3(), b.end.as_dvec3(), b.joint as usize));
    }
    if options.heat_constant.is_nan() || options.heat_constant <= 0.0 {
        return Err(WeightsError::InvalidParameter {
            name: "heat_constant",
            detail: "must be > 0".into(),
        });
    }
    let open = boundary_edges(triangles);
    if !open.is_empty() && options.visibility {
        match options.open_mesh {
            OpenMeshPolicy::Error => {
                return Err(WeightsError::OpenMesh {
                    boundary_edges: open.len(),
                    first_edge: open[0],
                });
            }
            OpenMeshPolicy::Proceed => warn!(
                boundary_edges = open.len(),
                "bone heat on an open mesh: visibility may see bones through holes"
            ),
        }
    }
    let n = p.len();
    let diag = bbox_diagonal(&p).max(1e-12);
    let d_floor = 1e-6 * diag;
    let bvh = options.visibility.then(|| TriangleBvh::new(&p, triangles));

    // Nearest (visible) bone per vertex: (distance, joint set as p-vector entries).
    let nearest = |i: usize, use_visibility: bool| -> (f64, Vec<(usize, f64)>) {
        let mut cand: Vec<(f64, usize, DVec3)> = segs
            .iter()
            .enumerate()
            .map(|(s, &(a, b, _))| {
                let q = closest_on_segment(a, b, p[i]);
                ((q - p[i]).length(), s, q)
            })
            .collect();
        cand.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        let visible = |c: &(f64, usize, DVec3)| -> bool {
            match (&bvh, use_visibility) {
                (Some(bvh), true) => !bvh.segment_blocked(p[i], c.2, i as u32, 1e-4),
                _ => true,
            }
        };
        let Some(first) = cand.iter().position(visible) else {
            return (f64::INFINITY, Vec::new());
        };
        let d0 = cand[first].0;
        let limit = d0 * (1.0 + options.tie_tolerance) + d_floor;
        let mut joints: Vec<usize> = cand[first..]
            .iter()
            .take_while(|c| c.0 <= limit)
            .filter(|c| c.1 == cand[first].1 || visible(c))
            .map(|c| segs[c.1].2)
            .collect();
        joints.sort_unstable();
        joints.dedup();
        let share = 1.0 / joints.len() as f64;
        (
            d0.max(d_floor),
            joints.into_iter().map(|j| (j, share)).collect(),
        )
    };

    use rayon::prelude::*;
    let mut near: Vec<(f64, Vec<(usize, f64)>)> = (0..n)
        .into_par_iter()
        .map(|i| nearest(i, options.visibility))
        .collect();

    let mass = mass_barycentric(&p, triangles);
    let (comp, ncomp) = components(n, triangles);
    let mut comp_has_heat = vec![false; ncomp];
    for i in 0..n {
        if near[i].0.is_finite() && mass[i] > 0.0 {
            comp_has_heat[comp[i]] = true;
        }
    }
    let mut fallback = 0usize;
    for i in 0..n {
        if !comp_has_heat[comp[i]] {
            near[i] = nearest(i, false);
            fallback += 1;
        }
    }
    if fallback > 0 {
        warn!(
            vertices = fallback,
            "bone heat: mesh components where no bone is visible use the nearest bone instead"
        );
    }

    let lap = cotan_laplacian(&p, triangles, CotanClamp::NonNegative);
    let avg_mass = mass.iter().sum::<f64>() / n as f64;
    let mut rigid = vec![false; n];
    let mut t: Vec<(usize, usize, f64)> = Vec::with_capacity(lap.nnz() + n);
    let mut rhs = vec![0.0; n * joint_count];
    let mut rigid_count = 0;
    for i in 0..n {
        let (cols, vals) = lap.row(i);
        let has_edges = cols.iter().zip(vals).any(|(&c, &v)| c != i && v != 0.0);
        if mass[i] <= 1e-14 * avg_mass || !has_edges {
            rigid[i] = true;
            rigid_count += 1;
        }
    }
    if rigid_count > 0 {
        warn!(
            vertices = rigid_count,
            "bone heat: vertices without area are bound to their nearest bone"
        );
    }
    // Rigid vertices: known values (their nearest bone), moved to the right-hand side of their
    // neighbours so the free block stays symmetric positive definite.
    let mut known: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for i in 0..n {
        if rigid[i] {
            known[i] = if near[i].1.is_empty() {
                nearest(i, false).1
            } else {
                near[i].1.clone()
            };
            t.push((i, i, 1.0));
            for &(j, s) in &known[i] {
                rhs[j * n + i] = s;
            }
        }
    }
    for i in 0..n {
        if rigid[i] {
            continue;
        }
        let h = if near[i].0.is_finite() {
            options.heat_constant / (near[i].0 * near[i].0)
        } else {
            0.0
        };
        let (cols, vals) = lap.row(i);
        for (&c, &v) in cols.iter().zip(vals) {
            if rigid[c] {
                for &(j, s) in &known[c] {
                    rhs[j * n + i] += v * s;
                }
            } else {
                t.push((i, c, -v));
            }
        }
        t.push((i, i, mass[i] * h));
        for &(j, s) in &near[i].1 {
            rhs[j * n + i] += mass[i] * h * s;
        }
    }
    let a = CsrMatrix::from_triplets(n, n, t);
    let factor = {
        let _s = info_span!("bone_heat_factorize", n).entered();
        SpdFactor::new(&a, "bone heat system")?
    };
    {
        let _s = info_span!("bone_heat_solve", joints = joint_count).entered();
        factor.solve_columns(&mut rhs, joint_count);
    }
    let mut w = WeightMatrix::zeros(n, joint_count);
    for i in 0..n {
        let row = w.row_mut(i);
        for j in 0..joint_count {
            row[j] = rhs[j * n + i].clamp(0.0, 1.0);
        }
        let s: f64 = row.iter().sum();
        if s > 1e-12 {
            row.iter_mut().for_each(|x| *x /= s);
        } else {
            let near_i = nearest(i, false);
            for &(j, sh) in &near_i.1 {
                row[j] = sh;
            }
        }
    }
    Ok(w)
}
