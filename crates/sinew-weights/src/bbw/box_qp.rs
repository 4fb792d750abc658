//! The box-constrained QPs of [`super::BbwMode::PerHandle`]: [`box_qp_columns`], its primal–dual
//! active set method and the interior point warm start that feeds it.

use rayon::prelude::*;
use tracing::{debug, info_span, warn};

use super::clarabel_qp::ClarabelBox;
use super::{BbwOptions, BbwSolver};
use crate::WeightsError;
use crate::sparse::{CsrMatrix, SpdPattern};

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
