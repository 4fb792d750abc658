//! The clarabel (interior point) side of BBW: `Q`'s upper triangle in clarabel's CSC form, one
//! QP solve, and the box-constrained QP of one handle.

use clarabel::algebra::*;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};

use super::{BbwOptions, BbwSolver, BoxQpSolution};
use crate::WeightsError;
use crate::sparse::CsrMatrix;

pub(super) fn to_clarabel_upper(q: &CsrMatrix, blocks: usize) -> CscMatrix<f64> {
    // Q is symmetric: its row r is its column r. Keep entries with row ≤ col (upper triangle),
    // repeated block-diagonally.
    let n = q.rows;
    let mut colptr = Vec::with_capacity(n * blocks + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for b in 0..blocks {
        for c in 0..n {
            let (rows, vals) = q.row(c);
            for (&r, &v) in rows.iter().zip(vals) {
                if r <= c {
                    rowval.push(b * n + r);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
    }
    CscMatrix::new(n * blocks, n * blocks, colptr, rowval, nzval)
}

pub(super) fn solve_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    opt: &BbwOptions,
    what: String,
) -> Result<(Vec<f64>, u32), WeightsError> {
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(opt.max_iterations)
        .tol_gap_abs(opt.tolerance)
        .tol_gap_rel(opt.tolerance)
        .tol_feas(opt.tolerance)
        .build()
        .map_err(|e| WeightsError::InvalidParameter {
            name: "BbwOptions",
            detail: format!("{e:?}"),
        })?;
    let mut solver =
        DefaultSolver::new(p, q, a, b, cones, settings).map_err(|e| WeightsError::Qp {
            what: what.clone(),
            status: format!("{e:?}"),
        })?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Ok((solver.solution.x.clone(), solver.solution.iterations))
        }
        s => Err(WeightsError::Qp {
            what,
            status: format!("{s:?}"),
        }),
    }
}

/// clarabel's form of `min ½ xᵀQx + bᵀx` subject to `0 ≤ x ≤ 1` (`b` supplied per solve).
pub(super) struct ClarabelBox {
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    bounds: Vec<f64>,
    cones: [SupportedConeT<f64>; 1],
}

impl ClarabelBox {
    pub(super) fn new(q: &CsrMatrix) -> Result<Self, WeightsError> {
        let n = q.rows;
        let p = to_clarabel_upper(q, 1);
        let eye = CscMatrix::<f64>::identity(n);
        let mut neg = CscMatrix::<f64>::identity(n);
        neg.negate();
        let a = CscMatrix::vcat(&eye, &neg).map_err(|e| WeightsError::InvalidParameter {
            name: "constraints",
            detail: format!("{e:?}"),
        })?;
        let mut bounds = vec![1.0; n];
        bounds.extend(std::iter::repeat_n(0.0, n));
        Ok(Self {
            p,
            a,
            bounds,
            cones: [NonnegativeConeT(2 * n)],
        })
    }

    pub(super) fn solve(
        &self,
        linear: &[f64],
        options: &BbwOptions,
        what: String,
    ) -> Result<BoxQpSolution, WeightsError> {
        let (x, iterations) = solve_qp(
            &self.p,
            linear,
            &self.a,
            &self.bounds,
            &self.cones,
            options,
            what,
        )?;
        Ok(BoxQpSolution {
            x: x.into_iter().map(|v| v.clamp(0.0, 1.0)).collect(),
            solver: BbwSolver::InteriorPoint,
            iterations,
            warm_start_iterations: 0,
        })
    }
}
