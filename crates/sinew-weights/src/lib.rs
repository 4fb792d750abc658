//! Sinew weights: computing the weights that blending needs.
//!
//! - [`operators`]: cotangent Laplacian and lumped mass matrix of triangle meshes (2D and 3D).
//! - [`heat`]: bone heat (Baran & Popović 2007), automatic skin weights from bone segments.
//! - [`bbw`]: bounded biharmonic weights (Jacobson et al. 2011), per-handle or coupled QP.
//! - [`domain2d`]: triangulated 2D domains from a polygon outline or an alpha mask, with handles
//!   inserted as vertices.
//! - [`mvc`]: mean value coordinates, 2D polygons (Floater 2003) and 3D triangle cages (Ju,
//!   Schaefer & Warren 2005).
//! - [`harmonic`]: harmonic coordinates (Joshi et al. 2007) for 2D polygons and 3D closed cages.
//! - [`cage`]: binding points to a cage, producing a [`sinew_deform::cage::CageBinding`].
//!
//! Good weights have four properties: partition of unity, smoothness, non-negativity and
//! shape-awareness; each method's docs say which of them it guarantees.
//!
//! Numerics: sparse systems are factorised with `faer` (sparse Cholesky), quadratic programs are
//! solved with `clarabel`, 2D domains are triangulated with `spade`. All solves are in `f64`.
//! This crate knows nothing of glTF, ECS or the GPU; it takes plain position/index slices.

#![forbid(unsafe_code)]
// Index loops mirror the formulas (rows, columns, stencil neighbours) in the numerical code.
#![allow(clippy::needless_range_loop)]

pub mod bbw;
pub mod bvh;
pub mod cage;
pub mod domain2d;
pub mod harmonic;
pub mod heat;
pub mod mesh;
pub mod mvc;
pub mod operators;
pub mod sparse;

pub use bbw::{BbwMode, BbwOptions, BbwSolver, bbw};
pub use domain2d::{Domain2, Handle2};
pub use heat::{Bone, HeatOptions, OpenMeshPolicy, bone_heat, bones_from_skeleton, weld};

/// Errors of the weight computations. Messages name the object and the index at fault.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// A mesh has no vertices or no triangles.
    #[error("{what} is empty")]
    Empty {
        /// What is empty.
        what: &'static str,
    },
    /// A triangle references a vertex that does not exist.
    #[error("triangle {triangle} references vertex {vertex}, but there are only {count} vertices")]
    IndexOutOfRange {
        /// Triangle index.
        triangle: usize,
        /// The offending vertex index.
        vertex: u32,
        /// Vertex count.
        count: usize,
    },
    /// A position (vertex, handle, bone end, cage vertex) is NaN or infinite.
    #[error("{what} {index} is not finite")]
    NonFinite {
        /// Kind of object.
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// Bone heat's visibility test needs a closed mesh.
    #[error(
        "mesh is open ({boundary_edges} boundary edges, first between vertices {first_edge:?}); \
         bone heat's visibility test needs a closed mesh (use OpenMeshPolicy::Proceed to go on)"
    )]
    OpenMesh {
        /// Number of edges with a single incident triangle.
        boundary_edges: usize,
        /// One such edge.
        first_edge: (u32, u32),
    },
    /// A cage has no vertices or no faces.
    #[error("cage is empty: {detail}")]
    EmptyCage {
        /// What is missing.
        detail: &'static str,
    },
    /// A polygon (domain outline or 2D cage) crosses itself.
    #[error("polygon is self-intersecting: edge {edge_a} crosses edge {edge_b}")]
    SelfIntersectingPolygon {
        /// First edge (from vertex `edge_a` to `edge_a + 1`).
        edge_a: usize,
        /// Second edge.
        edge_b: usize,
    },
    /// A polygon has fewer than three distinct vertices or zero area.
    #[error("polygon is degenerate: {detail}")]
    DegeneratePolygon {
        /// Why.
        detail: String,
    },
    /// A handle lies outside the domain it is meant to control.
    #[error("handle {handle} lies outside the domain")]
    HandleOutsideDomain {
        /// Handle index.
        handle: usize,
    },
    /// A handle has no constrained vertex, or a vertex belongs to two handles.
    #[error("handle {handle}: {detail}")]
    BadHandle {
        /// Handle index.
        handle: usize,
        /// Why.
        detail: String,
    },
    /// A connected component of the domain has no handle, so its weights are undetermined.
    #[error(
        "mesh component containing vertex {vertex} has no handle; its weights are undetermined"
    )]
    ComponentWithoutHandle {
        /// A vertex of the component.
        vertex: usize,
    },
    /// The sparse factorisation failed.
    #[error("sparse factorisation of {what} failed: {detail}")]
    Factorization {
        /// Which system.
        what: &'static str,
        /// faer's message.
        detail: String,
    },
    /// The quadratic program solver did not converge.
    #[error("QP for {what} did not converge: {status}")]
    Qp {
        /// Which problem.
        what: String,
        /// clarabel's status.
        status: String,
    },
    /// Invalid parameter.
    #[error("invalid parameter {name}: {detail}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Why.
        detail: String,
    },
    /// Building the cage binding failed.
    #[error(transparent)]
    Cage(#[from] sinew_deform::cage::CageError),
}

/// Dense weights, one row per vertex (or point) and one column per handle, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightMatrix {
    /// Number of rows (vertices).
    pub rows: usize,
    /// Number of columns (handles, bones or cage vertices).
    pub cols: usize,
    /// `rows × cols` values, row-major.
    pub values: Vec<f64>,
}

impl WeightMatrix {
    /// All-zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            values: vec![0.0; rows * cols],
        }
    }

    /// Weights of vertex `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.cols..(i + 1) * self.cols]
    }

    /// Mutable weights of vertex `i`.
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.values[i * self.cols..(i + 1) * self.cols]
    }

    /// Weight of handle `j` at vertex `i`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.values[i * self.cols + j]
    }

    /// Largest `|Σ_j w_ij − 1|` over all rows.
    pub fn max_partition_error(&self) -> f64 {
        (0..self.rows)
            .map(|i| (self.row(i).iter().sum::<f64>() - 1.0).abs())
            .fold(0.0, f64::max)
    }

    /// Keeps the `k` largest weights of each row (ties: lower column first), drops the rest and
    /// renormalises, giving fixed-width groups as skinning wants them (zero-weight padding).
    /// A row whose kept weights sum to 0 gets weight 1 on its largest column (column 0 if all
    /// are 0) and is counted in [`Influences::repaired`].
    pub fn to_influences(&self, k: usize) -> Influences {
        let k = k.max(1);
        let mut joints = vec![0u16; self.rows * k];
        let mut weights = vec![0f32; self.rows * k];
        let mut order: Vec<usize> = Vec::with_capacity(self.cols);
        let mut repaired = 0;
        for i in 0..self.rows {
            let row = self.row(i);
            order.clear();
            order.extend(0..self.cols);
            order.sort_by(|&a, &b| row[b].total_cmp(&row[a]).then(a.cmp(&b)));
            let kept = k.min(self.cols);
            let sum: f64 = order[..kept].iter().map(|&c| row[c].max(0.0)).sum();
            let js = &mut joints[i * k..(i + 1) * k];
            let ws = &mut weights[i * k..(i + 1) * k];
            if sum > 1e-12 && sum.is_finite() {
                for s in 0..kept {
                    js[s] = order[s] as u16;
                    ws[s] = (row[order[s]].max(0.0) / sum) as f32;
                }
            } else {
                repaired += 1;
                js[0] = order.first().copied().unwrap_or(0) as u16;
                ws[0] = 1.0;
            }
        }
        Influences {
            influences: k,
            joints,
            weights,
            repaired,
        }
    }
}

/// Fixed-width influence groups (`influences` per vertex), as `sinew_deform::skin` takes them.
#[derive(Clone, Debug, PartialEq)]
pub struct Influences {
    /// Group width K.
    pub influences: usize,
    /// Joint (column) indices, K per vertex, zero-weight padding.
    pub joints: Vec<u16>,
    /// Weights, K per vertex, each group sums to 1.
    pub weights: Vec<f32>,
    /// Number of rows that had no positive weight and were bound to a single column.
    pub repaired: usize,
}
