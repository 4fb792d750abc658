//! Paths through SE(3): keyframed rigid transforms (cameras, props) interpolated on the group
//! of rigid motions with unit dual quaternions.
//!
//! Two interpolations ([`Se3Interpolation`]):
//! - [`Se3Interpolation::Sclerp`]: screw linear interpolation ([`DualQuat::sclerp`]) between
//!   consecutive keys. Constant screw velocity within a segment; continuous (C⁰) but the
//!   velocity jumps at the keys.
//! - [`Se3Interpolation::Spline`]: a C¹ spline, a cubic Bézier per segment evaluated by **de
//!   Casteljau's algorithm with sclerp** in place of linear interpolation (Park & Ravani 1997,
//!   "Bézier curves on Riemannian manifolds and Lie groups"). The inner control points are
//!   `b₁ = kᵢ · exp(ωᵢ hᵢ / 3)` and `b₂ = kᵢ₊₁ · exp(−ωᵢ₊₁ hᵢ / 3)` with `hᵢ` the segment's
//!   duration and `ωᵢ ∈ se(3)` a body-frame twist chosen per key (Catmull–Rom style: the mean
//!   of the twists towards the previous and next keys, one-sided at the ends). A de Casteljau
//!   curve leaves `b₀` with velocity `3 · log(b₀⁻¹ b₁)` and arrives at `b₃` with
//!   `3 · log(b₂⁻¹ b₃)` (per unit of the segment parameter), so both sides of key `i` have
//!   body velocity `ωᵢ` in time units: velocity, hence speed, is continuous at the keys.
//!
//! Both pass through every key exactly (at a key's time the stored key is returned) and
//! return unit dual quaternions everywhere. Times outside the keys clamp to the first or last
//! key. [`se3_log`] and [`se3_exp`] are the group's logarithm and exponential in exponential
//! coordinates (rotation vector, translational velocity).

use glam::{Quat, Vec3};

use crate::{DualQuat, quat};

/// How an [`Se3Path`] interpolates between keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Se3Interpolation {
    /// Screw linear interpolation between neighbouring keys (C⁰).
    Sclerp,
    /// De Casteljau cubic with sclerp, tangents from neighbouring keys (C¹).
    #[default]
    Spline,
}

/// Why an [`Se3Path`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Se3PathError {
    /// No keys.
    #[error("SE(3) path has no keys")]
    Empty,
    /// Times and keys differ in number.
    #[error("SE(3) path has {times} times but {keys} keys")]
    SizeMismatch {
        /// Number of times.
        times: usize,
        /// Number of keys.
        keys: usize,
    },
    /// A key time is not finite or not after the previous one.
    #[error("SE(3) path key {index}: time {time} is not finite or not after the previous key")]
    BadTime {
        /// Key index.
        index: usize,
        /// Its time.
        time: f32,
    },
    /// A key is not finite or has a zero rotation part.
    #[error("SE(3) path key {index} is not finite or has a zero rotation")]
    BadKey {
        /// Key index.
        index: usize,
    },
}

/// The logarithm of a unit dual quaternion in exponential coordinates: `(φ, v)` with `φ` the
/// rotation vector (angle × axis, angle in `[0, π]` on the shortest arc) and `v` such that
/// [`se3_exp`]`(φ, v)` is the same transform; `exp(s·(φ, v))` is the screw motion
/// [`DualQuat::pow`]`(s)`.
pub fn se3_log(dq: DualQuat) -> (Vec3, Vec3) {
    let n = dq.normalize();
    let r = if n.real.w < 0.0 { -n.real } else { n.real };
    let t = n.translation();
    let phi = quat::log(r) * 2.0;
    let theta2 = phi.length_squared();
    let theta = theta2.sqrt();
    // V⁻¹ = I − ½[φ]× + c [φ]×², c = (1 − θ sin θ / (2 (1 − cos θ))) / θ².
    let c = if theta < 1e-2 {
        1.0 / 12.0 + theta2 / 720.0
    } else {
        (1.0 - theta * theta.sin() / (2.0 * (1.0 - theta.cos()))) / theta2
    };
    let pt = phi.cross(t);
    let v = t - 0.5 * pt + c * phi.cross(pt);
    (phi, v)
}

/// The exponential of a twist `(φ, v)` (see [`se3_log`]): rotation `exp(φ)` and translation
/// `V v` with `V = I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²`.
pub fn se3_exp(phi: Vec3, v: Vec3) -> DualQuat {
    let theta2 = phi.length_squared();
    let theta = theta2.sqrt();
    let (a, b) = if theta < 1e-2 {
        (
            0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
            1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0,
        )
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    let pv = phi.cross(v);
    let t = v + a * pv + b * phi.cross(pv);
    DualQuat::from_rotation_translation(quat::exp(phi * 0.5).normalize(), t)
}

/// A keyframed rigid-transform path (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Se3Path {
    times: Vec<f32>,
    keys: Vec<DualQuat>,
    /// Per segment `i`: the inner Bézier control points `(b₁, b₂)` (spline only).
    controls: Vec<(DualQuat, DualQuat)>,
    interpolation: Se3Interpolation,
}

impl Se3Path {
    /// Builds a path from strictly increasing `times` and rigid `keys` (normalised here;
    /// consecutive keys are sign-aligned so that each segment takes the short way round).
    ///
    /// # Errors
    /// [`Se3PathError`] naming the first bad key or time.
    pub fn new(
        times: &[f32],
        keys: &[DualQuat],
        interpolation: Se3Interpolation,
    ) -> Result<Self, Se3PathError> {
        if times.len() != keys.len() {
            return Err(Se3PathError::SizeMismatch {
                times: times.len(),
                keys: keys.len(),
            });
        }
        if keys.is_empty() {
            return Err(Se3PathError::Empty);
        }
        for (index, &time) in times.iter().enumerate() {
            if !time.is_finite() || (index > 0 && time <= times[index - 1]) {
                return Err(Se3PathError::BadTime { index, time });
            }
        }
        let mut norm = Vec::with_capacity(keys.len());
        for (index, k) in keys.iter().enumerate() {
            let finite =
                glam::Vec4::from(k.real).is_finite() && glam::Vec4::from(k.dual).is_finite();
            if !finite || k.real.length_squared() < 1e-12 {
                return Err(Se3PathError::BadKey { index });
            }
            let mut n = k.normalize();
            if let Some(prev) = norm.last().copied() {
                let prev: DualQuat = prev;
                if prev.real.dot(n.real) < 0.0 {
                    n = DualQuat {
                        real: -n.real,
                        dual: -n.dual,
                    };
                }
            }
            norm.push(n);
        }
        let mut path = Self {
            times: times.to_vec(),
            keys: norm,
            controls: Vec::new(),
            interpolation,
        };
        if interpolation == Se3Interpolation::Spline {
            path.controls = path.spline_controls();
        }
        Ok(path)
    }

    /// Body-frame twist of key `i` (time units) and the control points from them.
    fn spline_controls(&self) -> Vec<(DualQuat, DualQuat)> {
        let n = self.keys.len();
        if n < 2 {
            return Vec::new();
        }
        let k = &self.keys;
        let h = |i: usize| self.times[i + 1] - self.times[i];
        // Twist from key a towards key b, in a's frame.
        let toward = |a: usize, b: usize| se3_log(k[a].conjugate() * k[b]);
        let omega: Vec<(Vec3, Vec3)> = (0..n)
            .map(|i| {
                if i == 0 {
                    let (p, v) = toward(0, 1);
                    (p / h(0), v / h(0))
                } else if i == n - 1 {
                    let (p, v) = toward(i, i - 1);
                    (-p / h(i - 1), -v / h(i - 1))
                } else {
                    let (pn, vn) = toward(i, i + 1);
                    let (pp, vp) = toward(i, i - 1);
                    (
                        0.5 * (pn / h(i) - pp / h(i - 1)),
                        0.5 * (vn / h(i) - vp / h(i - 1)),
                    )
                }
            })
            .collect();
        (0..n - 1)
            .map(|i| {
                let s = h(i) / 3.0;
                let b1 = (k[i] * se3_exp(omega[i].0 * s, omega[i].1 * s)).normalize();
                let b2 = (k[i + 1] * se3_exp(-omega[i + 1].0 * s, -omega[i + 1].1 * s)).normalize();
                (b1, b2)
            })
            .collect()
    }

    /// The interpolation in use.
    pub fn interpolation(&self) -> Se3Interpolation {
        self.interpolation
    }

    /// Key times.
    pub fn times(&self) -> &[f32] {
        &self.times
    }

    /// The keys (normalised and sign-aligned).
    pub fn keys(&self) -> &[DualQuat] {
        &self.keys
    }

    /// Time of the first key.
    pub fn start(&self) -> f32 {
        self.times[0]
    }

    /// Time of the last key.
    pub fn end(&self) -> f32 {
        self.times[self.times.len() - 1]
    }

    /// The transform at time `t` (clamped to the keys' range; a NaN time gives the first key).
    pub fn sample(&self, t: f32) -> DualQuat {
        let n = self.keys.len();
        if n == 1 || t.is_nan() || t <= self.times[0] {
            return self.keys[0];
        }
        if t >= self.times[n - 1] {
            return self.keys[n - 1];
        }
        // First key with time > t; the segment is [i, i + 1].
        let i = self.times.partition_point(|&k| k <= t) - 1;
        if t == self.times[i] {
            return self.keys[i];
        }
        let u = ((t - self.times[i]) / (self.times[i + 1] - self.times[i])).clamp(0.0, 1.0);
        let (a, b) = (self.keys[i], self.keys[i + 1]);
        match self.interpolation {
            Se3Interpolation::Sclerp => DualQuat::sclerp(a, b, u),
            Se3Interpolation::Spline => {
                let (b1, b2) = self.controls[i];
                let l0 = DualQuat::sclerp(a, b1, u);
                let l1 = DualQuat::sclerp(b1, b2, u);
                let l2 = DualQuat::sclerp(b2, b, u);
                let m0 = DualQuat::sclerp(l0, l1, u);
                let m1 = DualQuat::sclerp(l1, l2, u);
                DualQuat::sclerp(m0, m1, u)
            }
        }
    }

    /// [`Se3Path::sample`] as a rotation and a translation.
    pub fn sample_rotation_translation(&self, t: f32) -> (Quat, Vec3) {
        let d = self.sample(t);
        (d.real, d.translation())
    }
}
