//! Bounded biharmonic weights (Jacobson, Baran, Popović & Sorkine 2011).
//!
//! For handles `j = 1..m`, each a set of constrained vertices, minimise the discrete biharmonic
//! energy `½ Σ_j w_jᵀ Q w_j`, `Q = L M⁻¹ L` (cotangent Laplacian `L`, lumped mass `M`), subject to
//! `w_j = 1` on handle `j`'s vertices, `0` on the other handles' vertices, and `0 ≤ w_j ≤ 1`.
//! Constrained vertices are eliminated.
//!
//! Two modes ([`BbwMode`]):
//! - [`BbwMode::PerHandle`]: one independent QP per handle with the box bounds, then each row is
//!   renormalised to sum to 1. The QPs run in parallel (deterministic: each is independent).
//!   By default ([`BbwSolver::ActiveSet`]) each is solved by a primal–dual active set method on
//!   sparse Cholesky factorisations (faer), warm-started by a short interior point run on the
//!   same factorisation structure ([`box_qp_columns`]); [`BbwSolver::InteriorPoint`] uses
//!   clarabel's interior point method instead.
//!   Renormalisation restores partition of unity but means the result no longer exactly
//!   minimises the energy, and a weight divided by a row sum below 1 may move slightly; values
//!   stay in `[0, 1]` because every entry is non-negative and at most the row sum.
//! - [`BbwMode::Coupled`]: one QP over all handles with `Σ_j w_j = 1` per vertex as an equality
//!   constraint (and `w ≥ 0`, which with the sum implies `w ≤ 1`). Exact optimum of the paper's
//!   full problem; `m` times more unknowns, so slower. Always solved by clarabel.
//!
//! Works for 2D domains (see [`crate::domain2d`]) and 3D surface meshes (handles given as
//! constrained vertex sets: a point handle is a vertex, a bone handle the vertices along it).
//! Every connected component must contain a handle vertex ([`WeightsError::ComponentWithoutHandle`]).

mod box_qp;
mod clarabel_qp;

pub use box_qp::{BoxQpSolution, box_qp_columns};

use clarabel::algebra::*;
use clarabel::solver::{NonnegativeConeT, ZeroConeT};
use glam::DVec3;
use tracing::info_span;

use crate::mesh::{check_triangles, components};
use crate::operators::{CotanClamp, cotan_laplacian, mass_barycentric};
use crate::sparse::CsrMatrix;
use crate::{WeightMatrix, WeightsError};
use clarabel_qp::{solve_qp, to_clarabel_upper};

/// Per-handle QPs with renormalisation, or one coupled QP with partition of unity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BbwMode {
    /// Independent QP per handle, rows renormalised afterwards (faster, parallel).
    #[default]
    PerHandle,
    /// One QP with `Σ_j w_j = 1` enforced (exact optimum, slower).
    Coupled,
}

/// Solver of the per-handle box-constrained QPs of [`BbwMode::PerHandle`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BbwSolver {
    /// Primal–dual active set method (Hintermüller, Ito & Kunisch 2002) on sparse Cholesky
    /// factorisations, warm-started by a short interior point run; see [`box_qp_columns`]. A
    /// handle on which it does not converge is solved by clarabel instead (with a warning).
    #[default]
    ActiveSet,
    /// clarabel's interior point method.
    InteriorPoint,
}

/// Options of [`bbw`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BbwOptions {
    /// Which QP formulation.
    pub mode: BbwMode,
    /// Solver of the per-handle QPs. [`BbwMode::Coupled`] ignores it and always uses clarabel.
    pub solver: BbwSolver,
    /// Convergence tolerance. clarabel (interior point, coupled mode and the active-set
    /// fallback): its feasibility and gap tolerance. Active set: a value enters a bound's active
    /// set when it leaves `[0, 1]` by more than this, and leaves it when its multiplier has the
    /// wrong sign by more than this times the row's scale `Σ_k |Q_ik| + |b_i|`.
    pub tolerance: f64,
    /// clarabel's iteration limit of each QP (interior point, coupled mode, active-set fallback).
    pub max_iterations: u32,
    /// Active-set iteration limit of each attempt (one numeric Cholesky factorisation and solve
    /// each; see [`box_qp_columns`]); a handle that has not converged by then is solved by
    /// clarabel.
    pub active_set_iterations: u32,
}

impl Default for BbwOptions {
    fn default() -> Self {
        Self {
            mode: BbwMode::PerHandle,
            solver: BbwSolver::ActiveSet,
            tolerance: 1e-10,
            max_iterations: 200,
            active_set_iterations: 50,
        }
    }
}

/// The biharmonic energy matrix `Q = L M⁻¹ L` (symmetric positive semi-definite). Masses are
/// floored at `1e-12 ×` the mean mass so isolated or degenerate vertices do not divide by 0.
pub fn biharmonic_matrix(positions: &[DVec3], triangles: &[[u32; 3]]) -> CsrMatrix {
    let n = positions.len();
    let l = cotan_laplacian(positions, triangles, CotanClamp::Exact);
    let m = mass_barycentric(positions, triangles);
    let floor = 1e-12 * (m.iter().sum::<f64>() / n.max(1) as f64).max(f64::MIN_POSITIVE);
    let mut t = Vec::new();
    // Q_ij = Σ_k L_ki L_kj / m_k; L is symmetric so row k lists column k's entries.
    for k in 0..n {
        let (cols, vals) = l.row(k);
        let inv = 1.0 / m[k].max(floor);
        for (&i, &a) in cols.iter().zip(vals) {
            for (&j, &b) in cols.iter().zip(vals) {
                t.push((i, j, a * b * inv));
            }
        }
    }
    CsrMatrix::from_triplets(n, n, t)
}

/// Bounded biharmonic weights of a triangle mesh (2D domains lifted to `z = 0`).
/// `handles[j]` lists handle `j`'s constrained vertices. Returns `vertices × handles` weights
/// with partition of unity, bounds `[0, 1]`, `1` on handle `j`'s vertices and `0` on the others'.
///
/// # Errors
/// Invalid mesh, a handle with no vertex, a vertex in two handles, an out-of-range handle
/// vertex, a component without any handle, or a QP that does not converge.
pub fn bbw(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    handles: &[Vec<u32>],
    options: &BbwOptions,
) -> Result<WeightMatrix, WeightsError> {
    let n = positions.len();
    let m = handles.len();
    let _span = info_span!("bbw", vertices = n, handles = m, mode = ?options.mode).entered();
    check_triangles(triangles, n, "BBW domain")?;
    for (i, p) in positions.iter().enumerate() {
        if !p.is_finite() {
            return Err(WeightsError::NonFinite {
                what: "vertex",
                index: i,
            });
        }
    }
    if m == 0 {
        return Err(WeightsError::Empty {
            what: "handle list",
        });
    }
    let mut owner = vec![usize::MAX; n];
    for (j, h) in handles.iter().enumerate() {
        if h.is_empty() {
            return Err(WeightsError::BadHandle {
                handle: j,
                detail: "has no constrained vertex".into(),
            });
        }
        for &v in h {
            let v = v as usize;
            if v >= n {
                return Err(WeightsError::BadHandle {
                    handle: j,
                    detail: format!("vertex {v} out of range ({n} vertices)"),
                });
            }
            if owner[v] != usize::MAX && owner[v] != j {
                return Err(WeightsError::BadHandle {
                    handle: j,
                    detail: format!("vertex {v} also belongs to handle {}", owner[v]),
                });
            }
            owner[v] = j;
        }
    }
    let (comp, ncomp) = components(n, triangles);
    let mut comp_ok = vec![false; ncomp];
    for v in 0..n {
        if owner[v] != usize::MAX {
            comp_ok[comp[v]] = true;
        }
    }
    if let Some(v) = (0..n).find(|&v| !comp_ok[comp[v]]) {
        return Err(WeightsError::ComponentWithoutHandle { vertex: v });
    }

    let q = biharmonic_matrix(positions, triangles);
    let mut free_map = vec![usize::MAX; n];
    let mut con_map = vec![usize::MAX; n];
    let mut free = Vec::new();
    let mut con = Vec::new();
    for v in 0..n {
        if owner[v] == usize::MAX {
            free_map[v] = free.len();
            free.push(v);
        } else {
            con_map[v] = con.len();
            con.push(v);
        }
    }
    let nf = free.len();
    let mut w = WeightMatrix::zeros(n, m);
    for &v in &con {
        w.row_mut(v)[owner[v]] = 1.0;
    }
    if nf == 0 {
        return Ok(w);
    }
    let qff = q.select(&free_map, nf, &free_map, nf);
    let qfc = q.select(&free_map, nf, &con_map, con.len());
    // Linear term of handle j: Q_fc c_j, c_j = indicator of handle j on constrained vertices.
    let linear = |j: usize| -> Vec<f64> {
        let c: Vec<f64> = con
            .iter()
            .map(|&v| if owner[v] == j { 1.0 } else { 0.0 })
            .collect();
        let mut out = vec![0.0; nf];
        qfc.mul_vec(&c, &mut out);
        out
    };

    match options.mode {
        BbwMode::PerHandle => {
            let lin: Vec<Vec<f64>> = (0..m).map(linear).collect();
            let cols = box_qp_columns(&qff, &lin, options)?;
            for (k, &v) in free.iter().enumerate() {
                let row = w.row_mut(v);
                for j in 0..m {
                    row[j] = cols[j].x[k].clamp(0.0, 1.0);
                }
                let s: f64 = row.iter().sum();
                if s > 1e-12 {
                    row.iter_mut().for_each(|x| *x /= s);
                } else {
                    row.iter_mut().for_each(|x| *x = 1.0 / m as f64);
                }
            }
        }
        BbwMode::Coupled => {
            let p = to_clarabel_upper(&qff, m);
            let mut qv = Vec::with_capacity(nf * m);
            for j in 0..m {
                qv.extend(linear(j));
            }
            // Rows 0..nf: Σ_j x_j = 1 (zero cone); rows nf..nf + m·nf: −x ≤ 0.
            let mut colptr = Vec::with_capacity(nf * m + 1);
            let mut rowval = Vec::with_capacity(2 * nf * m);
            let mut nzval = Vec::with_capacity(2 * nf * m);
            colptr.push(0);
            for j in 0..m {
                for k in 0..nf {
                    rowval.push(k);
                    nzval.push(1.0);
                    rowval.push(nf + j * nf + k);
                    nzval.push(-1.0);
                    colptr.push(rowval.len());
                }
            }
            let a = CscMatrix::new(nf + nf * m, nf * m, colptr, rowval, nzval);
            let mut b = vec![1.0; nf];
            b.extend(std::iter::repeat_n(0.0, nf * m));
            let cones = [ZeroConeT(nf), NonnegativeConeT(nf * m)];
            let (x, _) = solve_qp(&p, &qv, &a, &b, &cones, options, "BBW coupled".into())?;
            for (k, &v) in free.iter().enumerate() {
                let row = w.row_mut(v);
                for j in 0..m {
                    row[j] = x[j * nf + k].clamp(0.0, 1.0);
                }
                // Remove the solver's residual (≤ tolerance) so rows sum to 1 exactly.
                let s: f64 = row.iter().sum();
                if s > 1e-12 {
                    row.iter_mut().for_each(|x| *x /= s);
                }
            }
        }
    }
    Ok(w)
}
