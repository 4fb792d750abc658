//! The MLS point warp: validation of the rest handles, the f64 precomputation per point and
//! the per-frame evaluation (formulas in the parent module's docs).

use glam::{DVec2, Vec2};
use rayon::prelude::*;

use super::{PAR_CHUNK, WarpError};

/// The MLS deformation family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MlsMethod {
    /// Best affine map per point (needs 3 non-collinear handles).
    Affine,
    /// Best similarity (rotation + uniform scale) per point (needs 2 handles).
    Similarity,
    /// Best rigid map per point (needs 2 handles); the most "as-rigid-as-possible" look.
    Rigid,
}

impl MlsMethod {
    /// Minimum handle count.
    pub fn min_handles(self) -> usize {
        match self {
            MlsMethod::Affine => 3,
            MlsMethod::Similarity | MlsMethod::Rigid => 2,
        }
    }
}

impl std::str::FromStr for MlsMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "affine" => Ok(Self::Affine),
            "similarity" => Ok(Self::Similarity),
            "rigid" => Ok(Self::Rigid),
            other => Err(format!(
                "unknown MLS method `{other}` (affine, similarity, rigid)"
            )),
        }
    }
}

const NO_SNAP: u32 = u32::MAX;

/// Per point: the handle it sits on (if any) and, for rigid, `|v − p*|`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PointInfo {
    snap: u32,
    len: f32,
}

/// An MLS warp of a fixed set of points for fixed rest handles; targets change per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MlsWarp {
    method: MlsMethod,
    alpha: f32,
    rest: Vec<Vec2>,
    /// Per point × handle: `(ŵ_i, a_i, b_i)`.
    coef: Vec<[f32; 3]>,
    info: Vec<PointInfo>,
}

pub(super) fn check_finite(what: &'static str, pts: &[Vec2]) -> Result<(), WarpError> {
    match pts.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(WarpError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Validates rest handles for `method` and α.
pub(super) fn validate_handles(
    method: MlsMethod,
    alpha: f32,
    rest: &[Vec2],
) -> Result<(), WarpError> {
    if !alpha.is_finite() || alpha <= 0.0 {
        return Err(WarpError::BadAlpha { alpha });
    }
    check_finite("rest handle", rest)?;
    let needed = method.min_handles();
    if rest.len() < needed {
        return Err(WarpError::TooFewHandles {
            method,
            got: rest.len(),
            needed,
        });
    }
    for a in 0..rest.len() {
        for b in a + 1..rest.len() {
            if rest[a] == rest[b] {
                return Err(WarpError::CoincidentHandles {
                    a,
                    b,
                    x: rest[a].x,
                    y: rest[a].y,
                });
            }
        }
    }
    if method == MlsMethod::Affine {
        // Unweighted covariance: singular exactly when all handles are collinear.
        let n = rest.len() as f64;
        let c = rest.iter().map(|p| p.as_dvec2()).sum::<DVec2>() / n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in rest {
            let d = p.as_dvec2() - c;
            sxx += d.x * d.x;
            sxy += d.x * d.y;
            syy += d.y * d.y;
        }
        let tr = sxx + syy;
        if sxx * syy - sxy * sxy <= 1e-10 * tr * tr {
            return Err(WarpError::CollinearHandles);
        }
    }
    Ok(())
}

impl MlsWarp {
    /// Precomputes the warp of `points` for `rest_handles`.
    pub fn new(
        method: MlsMethod,
        alpha: f32,
        rest_handles: &[Vec2],
        points: &[Vec2],
    ) -> Result<Self, WarpError> {
        validate_handles(method, alpha, rest_handles)?;
        check_finite("point", points)?;
        let _span = tracing::debug_span!(
            "mls_precompute",
            points = points.len(),
            handles = rest_handles.len()
        )
        .entered();
        let nh = rest_handles.len();
        let mut warp = Self {
            method,
            alpha,
            rest: rest_handles.to_vec(),
            coef: vec![[0.0; 3]; points.len() * nh],
            info: vec![
                PointInfo {
                    snap: NO_SNAP,
                    len: 0.0
                };
                points.len()
            ],
        };
        let rest: Vec<DVec2> = rest_handles.iter().map(|p| p.as_dvec2()).collect();
        warp.coef
            .par_chunks_mut(nh * PAR_CHUNK)
            .zip(warp.info.par_chunks_mut(PAR_CHUNK))
            .zip(points.par_chunks(PAR_CHUNK))
            .for_each(|((coef, info), pts)| {
                let mut w = vec![0.0f64; nh];
                for ((c, inf), v) in coef.chunks_exact_mut(nh).zip(info).zip(pts) {
                    *inf = precompute_point(method, alpha as f64, &rest, v.as_dvec2(), &mut w, c);
                }
            });
        Ok(warp)
    }

    /// The method.
    pub fn method(&self) -> MlsMethod {
        self.method
    }

    /// The weight exponent α.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// The rest handles.
    pub fn rest_handles(&self) -> &[Vec2] {
        &self.rest
    }

    /// Number of handles.
    pub fn handle_count(&self) -> usize {
        self.rest.len()
    }

    /// Number of precomputed points.
    pub fn point_count(&self) -> usize {
        self.info.len()
    }

    fn check(&self, targets: &[Vec2], out: &[Vec2]) -> Result<(), WarpError> {
        if targets.len() != self.rest.len() {
            return Err(WarpError::Length {
                what: "targets",
                expected: self.rest.len(),
                got: targets.len(),
            });
        }
        if out.len() != self.info.len() {
            return Err(WarpError::Length {
                what: "output points",
                expected: self.info.len(),
                got: out.len(),
            });
        }
        check_finite("target", targets)
    }

    /// Warps the precomputed points for handle `targets` into `out` (single thread, no
    /// allocation).
    pub fn apply(&self, targets: &[Vec2], out: &mut [Vec2]) -> Result<(), WarpError> {
        self.check(targets, out)?;
        let nh = self.rest.len();
        for ((o, c), inf) in out
            .iter_mut()
            .zip(self.coef.chunks_exact(nh))
            .zip(&self.info)
        {
            *o = eval_point(self.method, c, *inf, targets);
        }
        Ok(())
    }

    /// Parallel [`MlsWarp::apply`] (fixed chunks; identical result).
    pub fn apply_par(&self, targets: &[Vec2], out: &mut [Vec2]) -> Result<(), WarpError> {
        self.check(targets, out)?;
        let nh = self.rest.len();
        out.par_chunks_mut(PAR_CHUNK)
            .zip(self.coef.par_chunks(PAR_CHUNK * nh))
            .zip(self.info.par_chunks(PAR_CHUNK))
            .for_each(|((out, coef), info)| {
                for ((o, c), inf) in out.iter_mut().zip(coef.chunks_exact(nh)).zip(info) {
                    *o = eval_point(self.method, c, *inf, targets);
                }
            });
        Ok(())
    }
}

/// Precomputes one point (f64); `w` is scratch of handle length, `c` the point's coefficients.
fn precompute_point(
    method: MlsMethod,
    alpha: f64,
    rest: &[DVec2],
    v: DVec2,
    w: &mut [f64],
    c: &mut [[f32; 3]],
) -> PointInfo {
    // Squared distances; weights scaled by the nearest one so they lie in (0, 1] (MLS is
    // invariant to a common weight scale) and never overflow.
    let mut d2_min = f64::INFINITY;
    let mut nearest = 0;
    for (i, p) in rest.iter().enumerate() {
        let d2 = (*p - v).length_squared();
        w[i] = d2;
        if d2 < d2_min {
            d2_min = d2;
            nearest = i;
        }
    }
    if d2_min == 0.0 {
        for (i, ci) in c.iter_mut().enumerate() {
            *ci = [if i == nearest { 1.0 } else { 0.0 }, 0.0, 0.0];
        }
        return PointInfo {
            snap: nearest as u32,
            len: 0.0,
        };
    }
    for wi in w.iter_mut() {
        *wi = (d2_min / *wi).powf(alpha);
    }
    let sw: f64 = w.iter().sum();
    let p_star = rest
        .iter()
        .zip(w.iter())
        .map(|(p, wi)| *p * *wi)
        .sum::<DVec2>()
        / sw;
    let dv = v - p_star;
    match method {
        MlsMethod::Affine => {
            let (mut m00, mut m01, mut m11) = (0.0, 0.0, 0.0);
            for (p, wi) in rest.iter().zip(w.iter()) {
                let ph = *p - p_star;
                m00 += wi * ph.x * ph.x;
                m01 += wi * ph.x * ph.y;
                m11 += wi * ph.y * ph.y;
            }
            let det = m00 * m11 - m01 * m01;
            // (v − p*) M⁻¹ with M symmetric.
            let r = DVec2::new(dv.x * m11 - dv.y * m01, -dv.x * m01 + dv.y * m00) / det;
            for ((p, wi), ci) in rest.iter().zip(w.iter()).zip(c.iter_mut()) {
                let ph = *p - p_star;
                *ci = [(wi / sw) as f32, (wi * r.dot(ph)) as f32, 0.0];
            }
            PointInfo {
                snap: NO_SNAP,
                len: 0.0,
            }
        }
        MlsMethod::Similarity | MlsMethod::Rigid => {
            let scale = if method == MlsMethod::Similarity {
                let mu: f64 = rest
                    .iter()
                    .zip(w.iter())
                    .map(|(p, wi)| wi * (*p - p_star).length_squared())
                    .sum();
                1.0 / mu
            } else {
                1.0 / sw
            };
            for ((p, wi), ci) in rest.iter().zip(w.iter()).zip(c.iter_mut()) {
                let ph = *p - p_star;
                let a = ph.dot(dv);
                let b = ph.x * dv.y - ph.y * dv.x;
                *ci = [
                    (wi / sw) as f32,
                    (wi * a * scale) as f32,
                    (wi * b * scale) as f32,
                ];
            }
            PointInfo {
                snap: NO_SNAP,
                len: dv.length() as f32,
            }
        }
    }
}

/// Per-frame evaluation of one point.
#[inline(always)]
fn eval_point(method: MlsMethod, c: &[[f32; 3]], info: PointInfo, q: &[Vec2]) -> Vec2 {
    if info.snap != NO_SNAP {
        return q[info.snap as usize];
    }
    let mut q_star = Vec2::ZERO;
    for (ci, qi) in c.iter().zip(q) {
        q_star += *qi * ci[0];
    }
    let mut f = Vec2::ZERO;
    for (ci, qi) in c.iter().zip(q) {
        let h = *qi - q_star;
        f += Vec2::new(h.x * ci[1] - h.y * ci[2], h.x * ci[2] + h.y * ci[1]);
    }
    match method {
        MlsMethod::Affine | MlsMethod::Similarity => f + q_star,
        MlsMethod::Rigid => match f.try_normalize() {
            Some(dir) => dir * info.len + q_star,
            None => q_star,
        },
    }
}
