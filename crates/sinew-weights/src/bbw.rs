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

use clarabel::algebra::*;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};
use glam::DVec3;
use rayon::prelude::*;
use tracing::{debug, info_span, warn};

use crate::mesh::{check_triangles, components};
use crate::operators::{CotanClamp, cotan_laplacian, mass_barycentric};
use crate::sparse::{CsrMatrix, SpdPattern};
use crate::{WeightMatrix, WeightsError};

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

fn to_clarabel_upper(q: &CsrMatrix, blocks: usize) -> CscMatrix<f64> {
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

fn solve_qp(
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

/// One box-constrained QP's solution from [`box_qp_columns`].
#[derive(Clone, Debug, PartialEq)]
pub struct BoxQpSolution {
    /// The minimiser, clamped to `[0, 1]`.
    pub x: Vec<f64>,
    /// The solver that produced `x`: [`BbwSolver::InteriorPoint`] when requested or when the
    /// active set method fell back to it.
    pub solver: BbwSolver,
    /// Active-set iterations of the attempt that converged (each one factorisation and solve;
    /// 0 when the unconstrained minimiser is already in the box), or clarabel's iterations.
    pub iterations: u32,
    /// Interior point iterations of the active set method's warm start (each one
    /// factorisation); 0 for clarabel.
    pub warm_start_iterations: u32,
}

/// clarabel's form of `min ½ xᵀQx + bᵀx` subject to `0 ≤ x ≤ 1` (`b` supplied per solve).
struct ClarabelBox {
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    bounds: Vec<f64>,
    cones: [SupportedConeT<f64>; 1],
}

impl ClarabelBox {
    fn new(q: &CsrMatrix) -> Result<Self, WeightsError> {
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

    fn solve(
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

const FREE: u8 = 0;
const LOWER: u8 = 1;
const UPPER: u8 = 2;

/// Duality measures (relative to the mean row scale) at which the interior point warm start
/// hands over to the active set iteration; the second is used only when the active set
/// iteration did not converge from the first.
const CROSSOVER_TARGETS: [f64; 2] = [1e-9, 1e-12];
/// Iteration limit of the interior point warm start (all crossover targets together).
const INTERIOR_POINT_ITERATIONS: u32 = 100;

/// Solves `min ½ xᵀQx + b_jᵀx` subject to `0 ≤ x ≤ 1` for each `b_j` in `linear` (`Q`
/// symmetric positive definite, `n × n`; every `b_j` of length `n`), in parallel over `j`, with
/// `options.solver`. Results are in the order of `linear` and do not depend on the thread
/// count. `options.mode` is not read.
///
/// [`BbwSolver::ActiveSet`] finishes with the primal–dual active set method of Hintermüller,
/// Ito & Kunisch (2002), a semismooth Newton method on the KKT system; every factorisation is a
/// sparse Cholesky factorisation sharing one fill-reducing ordering:
/// 1. One factorisation of `Q` solves the unconstrained problems `Q x = −b_j` for all `j` at
///    once. A `j` whose solution lies in the box is done.
/// 2. Otherwise a short primal–dual interior point run (Mehrotra predictor–corrector; each
///    iteration one numeric factorisation of `Q + diag(z/x + w/(1−x))` on the symbolic
///    analysis of step 1) starts from that solution clamped into the box and stops at a
///    duality measure of `1e-9` times the mean row scale (about 9 iterations on the benchmark
///    domain). The active sets are then guessed from Tapia's indicators (`x` shrinking clearly
///    faster than its multiplier). Started directly from the unconstrained solution instead,
///    the active set method needs more than 50 iterations on a 10,000-vertex domain: its lower
///    active set grows far too large at first and then shrinks by only a ring of vertices per
///    iteration, since a multiplier is non-zero only next to the inactive set.
/// 3. Active set iteration, with `c_i = Σ_k |Q_ik| + |b_i|` and `μ = Qx + b` on the active
///    vertices (`0` on the others): the lower active set is `{i : μ_i − c_i x_i > 0}`, the upper
///    `{i : μ_i + c_i (1 − x_i) < 0}`, the rest inactive (`I`). With `x` and `μ` complementary
///    this means a value enters an active set when it leaves `[0, 1]`, and leaves it when its
///    multiplier has the wrong sign; both by more than `options.tolerance` (times `c_i` for
///    multipliers), so rounding cannot make a vertex flip back and forth. Then `x = 0` on the
///    lower set, `1` on the upper set and `Q_II x_I = −b_I − Q_IU 1` (a fresh factorisation of
///    `Q_II`, ordered by the restriction of step 1's ordering).
/// 4. When the sets no longer change, the KKT conditions (stationarity on `I`, multiplier signs
///    on the active sets) are checked on the clamped `x` against the residual `Qx + b`.
///
/// If step 3 does not converge within `options.active_set_iterations`, the interior point run
/// continues to `1e-12` and step 3 is tried once more from there. A handle that still fails,
/// or meets a factorisation failure, is solved by clarabel instead, with a `tracing` warning
/// (so is every handle when `Q` itself cannot be factorised).
///
/// # Errors
/// [`WeightsError::InvalidParameter`] for a non-square `Q`, a `b_j` of the wrong length or a
/// negative or non-finite tolerance; [`WeightsError::Qp`] when clarabel fails on a QP it had
/// to solve.
pub fn box_qp_columns(
    q: &CsrMatrix,
    linear: &[Vec<f64>],
    options: &BbwOptions,
) -> Result<Vec<BoxQpSolution>, WeightsError> {
    let n = q.rows;
    if q.cols != n {
        return Err(WeightsError::InvalidParameter {
            name: "Q",
            detail: format!("not square ({} × {})", q.rows, q.cols),
        });
    }
    if let Some(j) = linear.iter().position(|b| b.len() != n) {
        return Err(WeightsError::InvalidParameter {
            name: "linear",
            detail: format!("term {j} has {} entries for {n} unknowns", linear[j].len()),
        });
    }
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(WeightsError::InvalidParameter {
            name: "BbwOptions::tolerance",
            detail: format!("{} (must be finite and ≥ 0)", options.tolerance),
        });
    }
    let m = linear.len();
    if n == 0 {
        return Ok((0..m)
            .map(|_| BoxQpSolution {
                x: Vec::new(),
                solver: options.solver,
                iterations: 0,
                warm_start_iterations: 0,
            })
            .collect());
    }
    let clarabel_all = || -> Result<Vec<BoxQpSolution>, WeightsError> {
        let cb = ClarabelBox::new(q)?;
        (0..m)
            .into_par_iter()
            .map(|j| {
                let _s = info_span!("bbw_handle_qp", handle = j).entered();
                cb.solve(&linear[j], options, format!("BBW handle {j}"))
            })
            .collect()
    };
    if options.solver == BbwSolver::InteriorPoint {
        return clarabel_all();
    }

    let _span = info_span!("bbw_active_set", unknowns = n, qps = m).entered();
    let start = SpdPattern::new(q, None, "BBW free-vertex energy").and_then(|pattern| {
        let values = pattern.lower_values(q);
        let mut x0 = Vec::with_capacity(n * m);
        for b in linear {
            x0.extend(b.iter().map(|v| -v));
        }
        pattern
            .factor(&values, "BBW free-vertex energy")?
            .solve_columns(&mut x0, m);
        Ok((pattern, values, x0))
    });
    let (pattern, qvals, x0) = match start {
        Ok(s) => s,
        Err(e) => {
            warn!("BBW active set: {e}; solving every handle with clarabel");
            return clarabel_all();
        }
    };
    let diag = pattern.diagonal_positions();
    let row_abs: Vec<f64> = (0..n)
        .map(|i| q.row(i).1.iter().map(|v| v.abs()).sum())
        .collect();
    let tol = options.tolerance;
    (0..m)
        .into_par_iter()
        .map(|j| {
            let _s = info_span!("bbw_handle_active_set", handle = j).entered();
            let b = &linear[j];
            let scale: Vec<f64> = (0..n)
                .map(|i| (row_abs[i] + b[i].abs()).max(f64::MIN_POSITIVE))
                .collect();
            let x = x0[j * n..(j + 1) * n].to_vec();
            let problem = BoxQp {
                q,
                b,
                scale: &scale,
                pattern: &pattern,
                qvals: &qvals,
                tolerance: tol,
                max_iterations: options.active_set_iterations,
            };
            let result = if x.iter().all(|&v| (-tol..=1.0 + tol).contains(&v)) {
                problem
                    .active_set(vec![FREE; n], x, false)
                    .map(|(x, it)| (x, it, 0))
            } else {
                let diag = diag.as_deref().ok_or_else(|| {
                    "a diagonal entry of Q is not stored (not positive definite)".to_string()
                });
                diag.and_then(|diag| {
                    let mut ip = InteriorPoint::new(&problem, diag, &x);
                    let mut last = String::new();
                    for target in CROSSOVER_TARGETS {
                        ip.run(target, INTERIOR_POINT_ITERATIONS)?;
                        match problem.active_set(ip.crossover(), ip.x.clone(), true) {
                            Ok((x, it)) => return Ok((x, it, ip.iterations)),
                            Err(e) => last = e,
                        }
                    }
                    Err(last)
                })
            };
            match result {
                Ok((x, iterations, warm_start_iterations)) => {
                    debug!(
                        handle = j,
                        iterations, warm_start_iterations, "BBW active set converged"
                    );
                    Ok(BoxQpSolution {
                        x,
                        solver: BbwSolver::ActiveSet,
                        iterations,
                        warm_start_iterations,
                    })
                }
                Err(reason) => {
                    warn!(
                        handle = j,
                        "BBW active set: {reason}; solving with clarabel"
                    );
                    ClarabelBox::new(q)?.solve(b, options, format!("BBW handle {j}"))
                }
            }
        })
        .collect()
}

/// One box-constrained QP `min ½ xᵀQx + bᵀx`, `0 ≤ x ≤ 1`, with what its solvers share.
struct BoxQp<'a> {
    q: &'a CsrMatrix,
    b: &'a [f64],
    /// `c_i = Σ_k |Q_ik| + |b_i|`: the scale of row `i`'s multiplier and residual.
    scale: &'a [f64],
    /// The pattern and symbolic analysis of `Q`, and `Q`'s values in its order.
    pattern: &'a SpdPattern,
    qvals: &'a [f64],
    tolerance: f64,
    max_iterations: u32,
}

impl BoxQp<'_> {
    /// `(Qx + b)_i`.
    fn residual(&self, x: &[f64], i: usize) -> f64 {
        let (cols, vals) = self.q.row(i);
        self.b[i] + cols.iter().zip(vals).map(|(&c, &v)| v * x[c]).sum::<f64>()
    }

    /// The primal–dual active set iteration from `state` and `x`. With `solve_first`, `x` is
    /// recomputed from `state` before the first update; otherwise `x` must be the minimiser for
    /// `state` with every vertex inactive (the unconstrained minimiser). Returns the clamped
    /// minimiser and the number of solves, or why it gave up.
    fn active_set(
        &self,
        mut state: Vec<u8>,
        mut x: Vec<f64>,
        solve_first: bool,
    ) -> Result<(Vec<f64>, u32), String> {
        let n = self.b.len();
        let tol = self.tolerance;
        let mut mu = vec![0.0; n];
        let mut iterations = 0u32;
        if solve_first {
            iterations += 1;
            self.solve_inactive(&state, &mut x, &mut mu)?;
        }
        loop {
            let mut changed = false;
            for i in 0..n {
                let new = match state[i] {
                    FREE if x[i] < -tol => LOWER,
                    FREE if x[i] > 1.0 + tol => UPPER,
                    LOWER if mu[i] < -tol * self.scale[i] => FREE,
                    UPPER if mu[i] > tol * self.scale[i] => FREE,
                    s => s,
                };
                changed |= new != state[i];
                state[i] = new;
            }
            if !changed {
                break;
            }
            if iterations >= self.max_iterations {
                return Err(format!(
                    "no convergence in {} active-set iterations",
                    self.max_iterations
                ));
            }
            iterations += 1;
            self.solve_inactive(&state, &mut x, &mut mu)?;
        }
        // KKT check on the clamped result: stationarity on the inactive set, multiplier signs
        // on the active sets (also catches non-finite values).
        x.iter_mut().for_each(|v| *v = v.clamp(0.0, 1.0));
        let slack = 2.0 * tol + 1e-9;
        for i in 0..n {
            let r = self.residual(&x, i);
            let bound = slack * self.scale[i];
            let ok = match state[i] {
                FREE => r.abs() <= bound,
                LOWER => r >= -bound,
                _ => r <= bound,
            };
            if !ok {
                return Err(format!(
                    "KKT check failed at unknown {i} (residual {r:e}, scale {:e})",
                    self.scale[i]
                ));
            }
        }
        Ok((x, iterations))
    }

    /// `x = 0` on the lower set, `1` on the upper set, `Q_II x_I = −b_I − Q_IU 1`; then the
    /// multipliers `μ = Qx + b` on the active sets (`0` on `I`).
    fn solve_inactive(&self, state: &[u8], x: &mut [f64], mu: &mut [f64]) -> Result<(), String> {
        for (xi, &s) in x.iter_mut().zip(state) {
            *xi = if s == UPPER { 1.0 } else { 0.0 };
        }
        let keep: Vec<bool> = state.iter().map(|&s| s == FREE).collect();
        if keep.contains(&true) {
            let (sub, values, kept) = self
                .pattern
                .principal(self.qvals, &keep, "BBW inactive-set energy")
                .map_err(|e| e.to_string())?;
            let mut rhs: Vec<f64> = kept
                .iter()
                .map(|&i| {
                    let (cols, vals) = self.q.row(i);
                    -self.b[i]
                        - cols
                            .iter()
                            .zip(vals)
                            .filter(|&(&c, _)| state[c] == UPPER)
                            .map(|(_, &v)| v)
                            .sum::<f64>()
                })
                .collect();
            sub.factor(&values, "BBW inactive-set energy")
                .map_err(|e| e.to_string())?
                .solve_columns(&mut rhs, 1);
            for (&i, v) in kept.iter().zip(rhs) {
                x[i] = v;
            }
        }
        for i in 0..state.len() {
            mu[i] = if state[i] == FREE {
                0.0
            } else {
                self.residual(x, i)
            };
        }
        Ok(())
    }
}

/// Primal–dual interior point state (Mehrotra predictor–corrector) for a [`BoxQp`]; `z`, `w`
/// are the multipliers of `x ≥ 0` and `x ≤ 1`. Every iteration factorises
/// `Q + diag(z/x + w/(1 − x))` numerically on the shared symbolic analysis.
struct InteriorPoint<'a> {
    problem: &'a BoxQp<'a>,
    /// Position of each `Q_ii` among `problem.qvals`.
    diag: &'a [usize],
    mean_scale: f64,
    x: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
    /// The previous iterate, for Tapia's indicators.
    prev: (Vec<f64>, Vec<f64>, Vec<f64>),
    iterations: u32,
}

impl<'a> InteriorPoint<'a> {
    /// Starts from `start` clamped into `[0.05, 0.95]`, with multipliers that make the dual
    /// residual `Qx + b − z + w` zero and are at least `0.1 c_i`.
    fn new(problem: &'a BoxQp<'a>, diag: &'a [usize], start: &[f64]) -> Self {
        let n = start.len();
        let x: Vec<f64> = start.iter().map(|v| v.clamp(0.05, 0.95)).collect();
        let (mut z, mut w) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let g = problem.residual(&x, i);
            z[i] = g.max(0.0) + 0.1 * problem.scale[i];
            w[i] = (-g).max(0.0) + 0.1 * problem.scale[i];
        }
        let mean_scale = problem.scale.iter().sum::<f64>() / n as f64;
        Self {
            problem,
            diag,
            mean_scale,
            prev: (x.clone(), z.clone(), w.clone()),
            x,
            z,
            w,
            iterations: 0,
        }
    }

    /// Iterates until the duality measure is at most `target` times the mean row scale (and
    /// the dual residual at most `target` relative to each row's scale).
    fn run(&mut self, target: f64, max_iterations: u32) -> Result<(), String> {
        let p = self.problem;
        let n = self.x.len();
        let (mut g, mut rd) = (vec![0.0; n], vec![0.0; n]);
        let (mut dx, mut dz, mut dw) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut ax, mut az, mut aw) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut rxz, mut rsw) = (vec![0.0; n], vec![0.0; n]);
        let mut vals = p.qvals.to_vec();
        loop {
            let (x, z, w) = (&mut self.x, &mut self.z, &mut self.w);
            let mut gap = 0.0;
            let mut res = 0.0f64;
            for i in 0..n {
                g[i] = p.residual(x, i);
                rd[i] = g[i] - z[i] + w[i];
                res = res.max(rd[i].abs() / p.scale[i]);
                gap += x[i] * z[i] + (1.0 - x[i]) * w[i];
            }
            let mu = gap / (2 * n) as f64;
            if !(mu.is_finite() && res.is_finite()) {
                return Err("interior point: non-finite iterate".into());
            }
            if mu <= target * self.mean_scale && res <= target {
                return Ok(());
            }
            if self.iterations >= max_iterations {
                return Err(format!(
                    "interior point: no convergence in {max_iterations} iterations"
                ));
            }
            self.iterations += 1;
            self.prev.0.copy_from_slice(x);
            self.prev.1.copy_from_slice(z);
            self.prev.2.copy_from_slice(w);
            vals.copy_from_slice(p.qvals);
            for i in 0..n {
                vals[self.diag[i]] += z[i] / x[i] + w[i] / (1.0 - x[i]);
            }
            let f = p
                .pattern
                .factor(&vals, "BBW interior point")
                .map_err(|e| e.to_string())?;
            // Predictor (affine scaling): its right-hand side reduces to −g.
            for i in 0..n {
                ax[i] = -g[i];
            }
            f.solve_columns(&mut ax, 1);
            for i in 0..n {
                az[i] = -z[i] * (1.0 + ax[i] / x[i]);
                aw[i] = -w[i] * (1.0 - ax[i] / (1.0 - x[i]));
            }
            let a_aff = max_step(x, &ax, z, &az, w, &aw).min(1.0);
            let mut gap_aff = 0.0;
            for i in 0..n {
                let xi = x[i] + a_aff * ax[i];
                gap_aff += xi * (z[i] + a_aff * az[i]) + (1.0 - xi) * (w[i] + a_aff * aw[i]);
            }
            let smu = (gap_aff / gap).powi(3).clamp(0.0, 1.0) * mu;
            // Corrector: centring plus the second-order term of the predictor.
            for i in 0..n {
                let s = 1.0 - x[i];
                rxz[i] = smu - x[i] * z[i] - ax[i] * az[i];
                rsw[i] = smu - s * w[i] + ax[i] * aw[i];
                dx[i] = -rd[i] + rxz[i] / x[i] - rsw[i] / s;
            }
            f.solve_columns(&mut dx, 1);
            for i in 0..n {
                dz[i] = (rxz[i] - z[i] * dx[i]) / x[i];
                dw[i] = (rsw[i] + w[i] * dx[i]) / (1.0 - x[i]);
            }
            let a = 0.99 * max_step(x, &dx, z, &dz, w, &dw).min(1.0);
            for i in 0..n {
                x[i] += a * dx[i];
                z[i] += a * dz[i];
                w[i] += a * dw[i];
            }
        }
    }

    /// Active sets guessed from Tapia's indicators: a value below ½ whose ratio to the previous
    /// iterate is less than half its multiplier's ratio is lower-active (likewise at 1);
    /// ambiguous ones are left inactive, since the active set iteration adds missed active
    /// vertices in one step but releases wrongly active ones only a ring at a time.
    fn crossover(&self) -> Vec<u8> {
        let (xp, zp, wp) = &self.prev;
        (0..self.x.len())
            .map(|i| {
                let (x, z, w) = (self.x[i], self.z[i], self.w[i]);
                if x < 0.5 && x / xp[i] < 0.5 * (z / zp[i]) {
                    LOWER
                } else if x >= 0.5 && (1.0 - x) / (1.0 - xp[i]) < 0.5 * (w / wp[i]) {
                    UPPER
                } else {
                    FREE
                }
            })
            .collect()
    }
}

/// Largest step keeping `x + a·dx` in `[0, 1]` and `z + a·dz`, `w + a·dw` non-negative.
fn max_step(x: &[f64], dx: &[f64], z: &[f64], dz: &[f64], w: &[f64], dw: &[f64]) -> f64 {
    let mut a = f64::INFINITY;
    for i in 0..x.len() {
        if dx[i] < 0.0 {
            a = a.min(-x[i] / dx[i]);
        } else if dx[i] > 0.0 {
            a = a.min((1.0 - x[i]) / dx[i]);
        }
        if dz[i] < 0.0 {
            a = a.min(-z[i] / dz[i]);
        }
        if dw[i] < 0.0 {
            a = a.min(-w[i] / dw[i]);
        }
    }
    a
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
