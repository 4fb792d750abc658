//! Rigid registration: the rotation and translation that best map one point set onto another.
//!
//! - [`fit_rigid`]: the closed-form weighted least-squares fit between *corresponding* points
//!   (Horn 1987, "Closed-form solution of absolute orientation using unit quaternions"): it
//!   minimises `Σ wᵢ |R pᵢ + t − qᵢ|²` over rotations `R` and translations `t`. Sums are taken
//!   in `f64`; the optimal quaternion is the eigenvector of the largest eigenvalue of Horn's
//!   symmetric 4×4 matrix, found by cyclic Jacobi sweeps (deterministic, no allocation).
//! - Reflections: a quaternion is always a proper rotation, so the result is the best
//!   rotation with `det R = +1` — the same as Kabsch's SVD solution with its sign correction
//!   `diag(1, 1, sign det(V Uᵀ))`. [`RigidFit::reflection`] says when the unconstrained
//!   orthogonal optimum would have been a reflection (mirrored data), so callers can warn.
//! - [`icp`]: iterative closest point for sets without correspondences: match every source
//!   point to its nearest target point ([`PointTree`], a k-d tree), fit, repeat until the
//!   RMS error stops improving.
//!
//! Inputs are `f32` (`Vec3`); bad input (length mismatch, non-finite coordinate, negative or
//! all-zero weights, too few points) is an error naming the set and index, never a panic.

use glam::{DQuat, DVec3, Quat, Vec3};

/// What went wrong in a registration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistrationError {
    /// The two sets (or the weights) have different lengths.
    #[error("registration: {what} has {found} entries, expected {expected}")]
    SizeMismatch {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// A coordinate or weight is NaN or infinite.
    #[error("registration: {what} entry {index} is not finite")]
    NonFinite {
        /// Which input (`"source"`, `"target"`, `"weights"`).
        what: &'static str,
        /// Index of the bad entry.
        index: usize,
    },
    /// A weight is negative.
    #[error("registration: weight {index} is negative ({value})")]
    NegativeWeight {
        /// Index of the bad weight.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// Every weight is zero (or there are no points).
    #[error("registration: {what} has no point with a positive weight")]
    NoPoints {
        /// Which input.
        what: &'static str,
    },
}

/// A rigid transform `x ↦ rotation · x + translation` fitted to data, with its error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidFit {
    /// The rotation (unit quaternion, always proper).
    pub rotation: Quat,
    /// The translation.
    pub translation: Vec3,
    /// Weighted root-mean-square residual `sqrt(Σ wᵢ |R pᵢ + t − qᵢ|² / Σ wᵢ)`.
    pub rms: f32,
    /// Whether the best orthogonal map would have been a reflection (`det` of the
    /// cross-covariance `< 0`): the rotation returned is then the best *proper* one.
    pub reflection: bool,
    /// Whether the rotation is not unique (the largest eigenvalue is repeated: all points
    /// collinear or coincident); the one returned is one of the minimisers.
    pub degenerate: bool,
}

impl RigidFit {
    /// Applies the fitted transform to a point.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// The fitted transform as a unit dual quaternion.
    pub fn to_dual_quat(&self) -> crate::DualQuat {
        crate::DualQuat::from_rotation_translation(self.rotation, self.translation)
    }
}

fn check_points(what: &'static str, pts: &[Vec3]) -> Result<(), RegistrationError> {
    match pts.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(RegistrationError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn check_weights(w: &[f32], n: usize) -> Result<(), RegistrationError> {
    if w.len() != n {
        return Err(RegistrationError::SizeMismatch {
            what: "weights",
            expected: n,
            found: w.len(),
        });
    }
    for (index, &value) in w.iter().enumerate() {
        if !value.is_finite() {
            return Err(RegistrationError::NonFinite {
                what: "weights",
                index,
            });
        }
        if value < 0.0 {
            return Err(RegistrationError::NegativeWeight { index, value });
        }
    }
    Ok(())
}

/// Weighted sums for Horn's method, accumulated in `f64`.
#[derive(Default)]
struct Moments {
    w: f64,
    p: DVec3,
    q: DVec3,
    /// `Σ w p qᵀ` (row = p component, column = q component).
    pq: [[f64; 3]; 3],
}

#[allow(clippy::needless_range_loop)] // 3×3 / 4×4 matrix code reads best with indices
impl Moments {
    #[inline]
    fn add(&mut self, p: Vec3, q: Vec3, w: f64) {
        let (p, q) = (p.as_dvec3(), q.as_dvec3());
        self.w += w;
        self.p += p * w;
        self.q += q * w;
        let (pa, qa) = (p.to_array(), q.to_array());
        for a in 0..3 {
            for b in 0..3 {
                self.pq[a][b] += w * pa[a] * qa[b];
            }
        }
    }

    /// Solves for the rotation and translation; `None` when the total weight is zero.
    fn solve(&self) -> Option<(DQuat, DVec3, bool, bool)> {
        if self.w <= 0.0 {
            return None;
        }
        let pc = self.p / self.w;
        let qc = self.q / self.w;
        let (pa, qa) = (pc.to_array(), qc.to_array());
        // Centred cross-covariance S = Σ w (p − p̄)(q − q̄)ᵀ = Σ w p qᵀ − W p̄ q̄ᵀ.
        let mut s = [[0.0f64; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] = self.pq[a][b] - self.w * pa[a] * qa[b];
            }
        }
        let det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
            - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
            + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
        let scale = s.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let reflection = det < -1e-12 * scale * scale * scale;
        let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
        // Horn's matrix N; the optimal quaternion (w, x, y, z) is its top eigenvector.
        let mut n = [
            [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
            [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
            [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
            [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
        ];
        let mut v = [[0.0f64; 4]; 4];
        for (i, row) in v.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        jacobi4(&mut n, &mut v);
        // Pick the largest eigenvalue (ties: the first, so results are deterministic).
        let mut order = [0usize, 1, 2, 3];
        order.sort_by(|&a, &b| n[b][b].total_cmp(&n[a][a]));
        let (top, second) = (order[0], order[1]);
        let spread = (n[order[0]][order[0]] - n[order[3]][order[3]]).abs();
        let degenerate =
            spread == 0.0 || (n[top][top] - n[second][second]).abs() <= 1e-9 * spread.max(1e-300);
        let q = DQuat::from_xyzw(v[1][top], v[2][top], v[3][top], v[0][top]).normalize();
        let q = if q.w < 0.0 { -q } else { q };
        let t = qc - q * pc;
        Some((q, t, reflection, degenerate))
    }
}

#[allow(clippy::needless_range_loop)] // 4×4 matrix code reads best with indices
/// Cyclic Jacobi eigenvalue iteration on a symmetric 4×4 matrix: on return `a` is (almost)
/// diagonal with the eigenvalues and the columns of `v` are the eigenvectors.
fn jacobi4(a: &mut [[f64; 4]; 4], v: &mut [[f64; 4]; 4]) {
    for _sweep in 0..50 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for i in 0..4 {
            diag += a[i][i] * a[i][i];
            for j in i + 1..4 {
                off += a[i][j] * a[i][j];
            }
        }
        if off <= 1e-30 * diag || off == 0.0 {
            return;
        }
        for p in 0..4 {
            for q in p + 1..4 {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..4 {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..4 {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let vkp = row[p];
                    let vkq = row[q];
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
}

fn weighted_rms(
    source: &[Vec3],
    target: &[Vec3],
    weights: Option<&[f32]>,
    q: DQuat,
    t: DVec3,
) -> f32 {
    let mut e = 0.0f64;
    let mut w_sum = 0.0f64;
    for (i, (p, x)) in source.iter().zip(target).enumerate() {
        let w = weights.map_or(1.0, |w| w[i] as f64);
        let r = q * p.as_dvec3() + t - x.as_dvec3();
        e += w * r.length_squared();
        w_sum += w;
    }
    if w_sum > 0.0 {
        (e / w_sum).sqrt() as f32
    } else {
        0.0
    }
}

/// The rigid transform minimising `Σ wᵢ |R sourceᵢ + t − targetᵢ|²` (all weights 1 when
/// `weights` is `None`), in closed form (Horn's quaternion method; see the module docs for
/// how reflections are handled).
///
/// # Errors
/// Length mismatches, non-finite coordinates or weights, negative weights, and sets with no
/// positively weighted point.
pub fn fit_rigid(
    source: &[Vec3],
    target: &[Vec3],
    weights: Option<&[f32]>,
) -> Result<RigidFit, RegistrationError> {
    if source.len() != target.len() {
        return Err(RegistrationError::SizeMismatch {
            what: "target",
            expected: source.len(),
            found: target.len(),
        });
    }
    check_points("source", source)?;
    check_points("target", target)?;
    if let Some(w) = weights {
        check_weights(w, source.len())?;
    }
    let mut m = Moments::default();
    for (i, (&p, &q)) in source.iter().zip(target).enumerate() {
        m.add(p, q, weights.map_or(1.0, |w| w[i] as f64));
    }
    let (q, t, reflection, degenerate) = m
        .solve()
        .ok_or(RegistrationError::NoPoints { what: "source" })?;
    Ok(RigidFit {
        rotation: q.as_quat().normalize(),
        translation: t.as_vec3(),
        rms: weighted_rms(source, target, weights, q, t),
        reflection,
        degenerate,
    })
}

/// A k-d tree over a point set for nearest-neighbour queries (the matching step of [`icp`]).
///
/// Stored implicitly: the points are permuted so that the node of a range `[lo, hi)` is at its
/// middle, split on the axis of largest extent. Built once in `O(n log² n)`; a query is
/// `O(log n)` on well-spread data. Ties between equidistant points go to the lower original
/// index, so queries are deterministic.
#[derive(Debug, Clone)]
pub struct PointTree {
    points: Vec<Vec3>,
    index: Vec<u32>,
    axis: Vec<u8>,
}

impl PointTree {
    /// Builds the tree. Non-finite points are an error (they would poison every query).
    ///
    /// # Errors
    /// [`RegistrationError::NonFinite`] naming the point; [`RegistrationError::NoPoints`] for
    /// an empty set.
    pub fn new(points: &[Vec3]) -> Result<Self, RegistrationError> {
        check_points("target", points)?;
        if points.is_empty() {
            return Err(RegistrationError::NoPoints { what: "target" });
        }
        let mut index: Vec<u32> = (0..points.len() as u32).collect();
        let mut axis = vec![0u8; points.len()];
        build(points, &mut index, &mut axis);
        let points = index.iter().map(|&i| points[i as usize]).collect();
        Ok(Self {
            points,
            index,
            axis,
        })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point to `p`: its index in the input slice and the squared distance.
    pub fn nearest(&self, p: Vec3) -> (usize, f32) {
        let mut best = (u32::MAX, f32::INFINITY);
        self.search(p, 0, self.points.len(), &mut best);
        (best.0 as usize, best.1)
    }

    fn search(&self, p: Vec3, lo: usize, hi: usize, best: &mut (u32, f32)) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let node = self.points[mid];
        let d2 = node.distance_squared(p);
        let idx = self.index[mid];
        if d2 < best.1 || (d2 == best.1 && idx < best.0) {
            *best = (idx, d2);
        }
        let ax = self.axis[mid] as usize;
        let diff = p[ax] - node[ax];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(p, near.0, near.1, best);
        if diff * diff <= best.1 {
            self.search(p, far.0, far.1, best);
        }
    }
}

fn build(points: &[Vec3], index: &mut [u32], axis: &mut [u8]) {
    if index.len() <= 1 {
        if let Some(a) = axis.first_mut() {
            *a = 0;
        }
        return;
    }
    let (mut min, mut max) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &i in index.iter() {
        min = min.min(points[i as usize]);
        max = max.max(points[i as usize]);
    }
    let ext = max - min;
    let ax = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = index.len() / 2;
    index.select_nth_unstable_by(mid, |&a, &b| {
        points[a as usize][ax]
            .total_cmp(&points[b as usize][ax])
            .then(a.cmp(&b))
    });
    axis[mid] = ax as u8;
    let (li, ri) = index.split_at_mut(mid);
    let (la, ra) = axis.split_at_mut(mid);
    build(points, li, la);
    build(points, &mut ri[1..], &mut ra[1..]);
}

/// Settings for [`icp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpOptions {
    /// The most match-and-fit rounds.
    pub max_iterations: usize,
    /// Stop when the RMS error improves by less than this (absolute, in the points' units).
    pub tolerance: f32,
    /// Pairs farther apart than this (after the current transform) are ignored
    /// (`f32::INFINITY` keeps all); helps with partial overlap.
    pub max_distance: f32,
    /// The starting guess (rotation, translation) applied to the source.
    pub initial: (Quat, Vec3),
}

impl Default for IcpOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-7,
            max_distance: f32::INFINITY,
            initial: (Quat::IDENTITY, Vec3::ZERO),
        }
    }
}

/// The outcome of [`icp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// The transform taking the source onto the target, and the RMS distance of the matched
    /// pairs under it.
    pub fit: RigidFit,
    /// Rounds run.
    pub iterations: usize,
    /// Whether the RMS improvement fell below the tolerance before `max_iterations`.
    pub converged: bool,
    /// How many source points were matched in the last round.
    pub matched: usize,
}

/// Iterative closest point (Besl & McKay 1992, point-to-point): aligns `source` to `target`
/// without known correspondences, by alternating nearest-neighbour matching and
/// [`fit_rigid`]-style closed-form fits (the fit of each round is computed on the original
/// source points, so errors do not accumulate). A local method: it converges to the nearest
/// local minimum, which for reasonably shaped data includes starts tens of degrees away.
///
/// # Errors
/// Non-finite or empty inputs; [`RegistrationError::NoPoints`] when no pair is within
/// `max_distance`.
pub fn icp(
    source: &[Vec3],
    target: &[Vec3],
    options: &IcpOptions,
) -> Result<IcpResult, RegistrationError> {
    check_points("source", source)?;
    if source.is_empty() {
        return Err(RegistrationError::NoPoints { what: "source" });
    }
    let tree = PointTree::new(target)?;
    let _span = tracing::debug_span!("icp", source = source.len(), target = target.len()).entered();
    let mut q = options.initial.0.normalize().as_dquat();
    let mut t = options.initial.1.as_dvec3();
    let max_d2 = options.max_distance * options.max_distance;
    let mut prev = f64::INFINITY;
    let mut result = None;
    for iteration in 1..=options.max_iterations.max(1) {
        let mut m = Moments::default();
        let mut err = 0.0f64;
        let (qf, tf) = (q.as_quat(), t.as_vec3());
        for &p in source {
            let moved = qf * p + tf;
            let (j, d2) = tree.nearest(moved);
            if d2 <= max_d2 {
                m.add(p, target[j], 1.0);
                err += d2 as f64;
            }
        }
        let matched = m.w as usize;
        let Some((nq, nt, reflection, degenerate)) = m.solve() else {
            return Err(RegistrationError::NoPoints {
                what: "source (no pair within max_distance)",
            });
        };
        q = nq;
        t = nt;
        let rms = (err / m.w).sqrt();
        let converged = (prev - rms).abs() < options.tolerance as f64;
        prev = rms;
        result = Some(IcpResult {
            fit: RigidFit {
                rotation: q.as_quat().normalize(),
                translation: t.as_vec3(),
                rms: rms as f32,
                reflection,
                degenerate,
            },
            iterations: iteration,
            converged,
            matched,
        });
        if converged {
            break;
        }
    }
    let mut r = result.expect("at least one iteration runs");
    // Report the error of the final transform (the loop measured the one before the fit).
    let (qf, tf) = (r.fit.rotation, r.fit.translation);
    let mut err = 0.0f64;
    let mut n = 0usize;
    for &p in source {
        let (_, d2) = tree.nearest(qf * p + tf);
        if d2 <= max_d2 {
            err += d2 as f64;
            n += 1;
        }
    }
    if n > 0 {
        r.fit.rms = (err / n as f64).sqrt() as f32;
        r.matched = n;
    }
    Ok(r)
}
