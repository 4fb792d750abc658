//! Retargeting: playing a clip authored for one skeleton on another.
//!
//! Rotations are transferred as **rest-pose deltas in model space**: for a source joint `s`
//! mapped to a target joint `d`, with `G` the model-space rotation (product of local
//! rotations from the root) and `G⁰` its rest value,
//! `G_d = (G_s · G_s⁰⁻¹) · G_d⁰`, turned back into a local rotation through the target's own
//! (retargeted) parents: `L_d = G_parent(d)⁻¹ · G_d`. Joint axis conventions may differ between
//! the rigs; what must agree is the rest *posture* (T-pose onto T-pose) and the model frame.
//!
//! Translations move by the source's change from its rest, expressed in model space, scaled
//! by the ratio of hip heights (`scale`), and brought into the target parent's frame:
//! `t_d = t_d⁰ + G_parent(d)⁻¹ · scale · G_parent(s) · (t_s − t_s⁰)`. For the hips (whose
//! parents are at rest) this is the root translation scaled by the hip-height ratio; joints
//! whose translation is not animated keep the target's bone lengths. Scales transfer as the
//! ratio to the rest scale. Unmapped target joints keep their rest pose.
//!
//! [`Retargeter::reflection`] additionally mirrors every delta across a plane through the
//! model origin (`M = I − 2nnᵀ`: rotations `M R M`, translation deltas `M t`), which is how
//! [`crate::mirror`] reuses this path.
//!
//! Clips are resampled at the union of their key times (plus the end) and written as linear
//! tracks: model-space composition is not linear in the keys, so this is exact at the keys and
//! a close approximation between them.

use glam::{Quat, Vec3};

use crate::clip::{Clip, ClipBuilder, Interpolation};
use crate::error::AnimError;
use crate::pose::LocalPose;
use crate::sample::{RotationMode, sample_uncached};
use crate::skeleton::{NO_PARENT, Skeleton};

/// What went wrong while retargeting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RetargetError {
    /// A bone-map line names a joint the skeleton lacks.
    #[error("bone map line {line}: no joint named {name:?} in the {side} skeleton")]
    UnknownJoint {
        /// 1-based line (or pair) number.
        line: usize,
        /// The name.
        name: String,
        /// `"source"` or `"target"`.
        side: &'static str,
    },
    /// A bone-map line is not `source = target`.
    #[error("bone map line {line}: expected `source_name = target_name`, got {text:?}")]
    BadLine {
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
    /// A target joint is mapped twice.
    #[error("bone map: target joint {name:?} is mapped twice")]
    DuplicateTarget {
        /// The target joint's name.
        name: String,
    },
    /// No joint is mapped.
    #[error("bone map maps no joints")]
    Empty,
    /// Sampling or building a clip failed.
    #[error(transparent)]
    Anim(#[from] AnimError),
}

/// Pairs of (source joint, target joint) indices.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoneMap {
    /// The pairs, in the order given.
    pub pairs: Vec<(usize, usize)>,
}

impl BoneMap {
    /// Every target joint whose name also names a source joint.
    pub fn by_name(source: &Skeleton, target: &Skeleton) -> Self {
        let pairs = target
            .names()
            .iter()
            .enumerate()
            .filter_map(|(d, name)| source.find(name).map(|s| (s, d)))
            .collect();
        Self { pairs }
    }

    /// From `(source name, target name)` pairs.
    ///
    /// # Errors
    /// [`RetargetError::UnknownJoint`], [`RetargetError::DuplicateTarget`].
    pub fn from_names<S: AsRef<str>>(
        source: &Skeleton,
        target: &Skeleton,
        names: &[(S, S)],
    ) -> Result<Self, RetargetError> {
        let mut pairs = Vec::with_capacity(names.len());
        for (i, (a, b)) in names.iter().enumerate() {
            let (a, b) = (a.as_ref(), b.as_ref());
            let s = source.find(a).ok_or_else(|| RetargetError::UnknownJoint {
                line: i + 1,
                name: a.to_string(),
                side: "source",
            })?;
            let d = target.find(b).ok_or_else(|| RetargetError::UnknownJoint {
                line: i + 1,
                name: b.to_string(),
                side: "target",
            })?;
            if pairs.iter().any(|&(_, x)| x == d) {
                return Err(RetargetError::DuplicateTarget {
                    name: b.to_string(),
                });
            }
            pairs.push((s, d));
        }
        Ok(Self { pairs })
    }

    /// Parses a map file: one `source_name = target_name` per line; blank lines and lines
    /// starting with `#` are ignored; names are trimmed (inner spaces are kept).
    ///
    /// # Errors
    /// [`RetargetError::BadLine`] with the line number, and those of [`BoneMap::from_names`]
    /// (numbered by line).
    pub fn parse(source: &Skeleton, target: &Skeleton, text: &str) -> Result<Self, RetargetError> {
        let mut pairs = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let Some((a, b)) = l.split_once('=') else {
                return Err(RetargetError::BadLine {
                    line: i + 1,
                    text: line.to_string(),
                });
            };
            let (a, b) = (a.trim(), b.trim());
            if a.is_empty() || b.is_empty() {
                return Err(RetargetError::BadLine {
                    line: i + 1,
                    text: line.to_string(),
                });
            }
            let one = Self::from_names(source, target, &[(a, b)]).map_err(|e| match e {
                RetargetError::UnknownJoint { name, side, .. } => RetargetError::UnknownJoint {
                    line: i + 1,
                    name,
                    side,
                },
                e => e,
            })?;
            let pair = one.pairs[0];
            if pairs.iter().any(|&(_, d)| d == pair.1) {
                return Err(RetargetError::DuplicateTarget {
                    name: b.to_string(),
                });
            }
            pairs.push(pair);
        }
        Ok(Self { pairs })
    }
}

/// Model-space rotations of a local pose's joints (scale ignored), one forward pass.
fn model_rotations(parents: &[u16], rotations: &[Quat], out: &mut [Quat]) {
    for i in 0..parents.len() {
        let p = parents[i];
        out[i] = if p == NO_PARENT {
            rotations[i]
        } else {
            (out[p as usize] * rotations[i]).normalize()
        };
    }
}

/// Mirrors a rotation across the plane with unit normal `n`: `M R M` as a quaternion,
/// `(−M v, w)` for `q = (v, w)`.
pub(crate) fn reflect_rotation(q: Quat, n: Vec3) -> Quat {
    let v = Vec3::new(q.x, q.y, q.z);
    let mv = v - 2.0 * n * n.dot(v);
    Quat::from_xyzw(-mv.x, -mv.y, -mv.z, q.w)
}

fn reflect_vector(v: Vec3, n: Vec3) -> Vec3 {
    v - 2.0 * n * n.dot(v)
}

/// A prepared retargeting from one skeleton onto another (rest data precomputed; the
/// per-pose work allocates nothing).
#[derive(Debug, Clone)]
pub struct Retargeter {
    source: Skeleton,
    target: Skeleton,
    /// For each target joint, its source joint or `usize::MAX`.
    source_of: Vec<usize>,
    src_rest_model: Vec<Quat>,
    dst_rest_model: Vec<Quat>,
    scale: f32,
    reflection: Option<Vec3>,
    src_model: Vec<Quat>,
    dst_model: Vec<Quat>,
    src_pose: LocalPose,
}

impl Retargeter {
    /// Prepares retargeting with the translation scale set to the ratio of hip heights: the
    /// hips are the first mapped target joint in skeleton order (the root-most) and its
    /// source; heights are their rest model-space distances from the origin along +Y
    /// (falling back to 1 when a height is not positive).
    ///
    /// # Errors
    /// [`RetargetError::Empty`] when the map has no pairs; [`RetargetError::UnknownJoint`] for
    /// indices outside the skeletons; [`RetargetError::DuplicateTarget`].
    pub fn new(source: &Skeleton, target: &Skeleton, map: &BoneMap) -> Result<Self, RetargetError> {
        if map.pairs.is_empty() {
            return Err(RetargetError::Empty);
        }
        let mut source_of = vec![usize::MAX; target.len()];
        for (i, &(s, d)) in map.pairs.iter().enumerate() {
            if s >= source.len() {
                return Err(RetargetError::UnknownJoint {
                    line: i + 1,
                    name: format!("#{s}"),
                    side: "source",
                });
            }
            if d >= target.len() {
                return Err(RetargetError::UnknownJoint {
                    line: i + 1,
                    name: format!("#{d}"),
                    side: "target",
                });
            }
            if source_of[d] != usize::MAX {
                return Err(RetargetError::DuplicateTarget {
                    name: target.names()[d].clone(),
                });
            }
            source_of[d] = s;
        }
        let mut src_rest_model = vec![Quat::IDENTITY; source.len()];
        model_rotations(
            source.parents(),
            &source.rest().rotations,
            &mut src_rest_model,
        );
        let mut dst_rest_model = vec![Quat::IDENTITY; target.len()];
        model_rotations(
            target.parents(),
            &target.rest().rotations,
            &mut dst_rest_model,
        );
        let hips_d = source_of.iter().position(|&s| s != usize::MAX).unwrap_or(0);
        let hips_s = source_of[hips_d];
        let h_src = source.rest_model()[hips_s].translation.y;
        let h_dst = target.rest_model()[hips_d].translation.y;
        let scale = if h_src > 0.0 && h_dst > 0.0 && (h_dst / h_src).is_finite() {
            h_dst / h_src
        } else {
            tracing::warn!(
                h_src,
                h_dst,
                "retarget: hip heights not positive; translation scale 1"
            );
            1.0
        };
        Ok(Self {
            source: source.clone(),
            target: target.clone(),
            source_of,
            src_rest_model,
            dst_rest_model,
            scale,
            reflection: None,
            src_model: vec![Quat::IDENTITY; source.len()],
            dst_model: vec![Quat::IDENTITY; target.len()],
            src_pose: LocalPose::rest(source, 0),
        })
    }

    /// The translation scale (hip-height ratio unless overridden).
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Overrides the translation scale.
    pub fn with_scale(mut self, scale: f32) -> Self {
        self.scale = scale;
        self
    }

    /// Mirrors every transferred delta across the plane through the model origin with this
    /// normal (normalised; a zero normal turns mirroring off).
    pub fn reflection(mut self, normal: Vec3) -> Self {
        self.reflection = normal.try_normalize();
        self
    }

    /// Retargets one source pose into `out` (a target pose; its morph weights are left alone).
    ///
    /// # Errors
    /// [`AnimError::SizeMismatch`] when the poses do not match their skeletons.
    #[allow(clippy::needless_range_loop)] // walks both skeletons by joint index
    pub fn retarget_pose(&mut self, src: &LocalPose, out: &mut LocalPose) -> Result<(), AnimError> {
        let (ns, nd) = (self.source.len(), self.target.len());
        if src.len() != ns || !src.is_consistent() {
            return Err(AnimError::SizeMismatch {
                what: "retarget: source pose joints",
                expected: ns,
                found: src.len(),
            });
        }
        if out.len() != nd || !out.is_consistent() {
            return Err(AnimError::SizeMismatch {
                what: "retarget: target pose joints",
                expected: nd,
                found: out.len(),
            });
        }
        model_rotations(self.source.parents(), &src.rotations, &mut self.src_model);
        let src_parents = self.source.parents();
        let dst_parents = self.target.parents();
        let src_rest = self.source.rest();
        let dst_rest = self.target.rest();
        for d in 0..nd {
            let pd = dst_parents[d];
            let parent_model = if pd == NO_PARENT {
                Quat::IDENTITY
            } else {
                self.dst_model[pd as usize]
            };
            let s = self.source_of[d];
            if s == usize::MAX {
                out.translations[d] = dst_rest.translations[d];
                out.rotations[d] = dst_rest.rotations[d];
                out.scales[d] = dst_rest.scales[d];
            } else {
                let mut delta = (self.src_model[s] * self.src_rest_model[s].inverse()).normalize();
                let ps = src_parents[s];
                let src_parent = if ps == NO_PARENT {
                    Quat::IDENTITY
                } else {
                    self.src_model[ps as usize]
                };
                let mut dt =
                    src_parent * ((src.translations[s] - src_rest.translations[s]) * self.scale);
                if let Some(n) = self.reflection {
                    delta = reflect_rotation(delta, n);
                    dt = reflect_vector(dt, n);
                }
                let model = (delta * self.dst_rest_model[d]).normalize();
                let inv_parent = parent_model.inverse();
                let mut local = (inv_parent * model).normalize();
                // Keep the hemisphere of the rest rotation (q and −q are the same rotation;
                // consistent signs keep resampled tracks smooth).
                if local.dot(dst_rest.rotations[d]) < 0.0 {
                    local = -local;
                }
                out.rotations[d] = local;
                out.translations[d] = dst_rest.translations[d] + inv_parent * dt;
                let ss = src_rest.scales[s];
                let ratio = Vec3::select(
                    ss.abs().cmplt(Vec3::splat(1e-8)),
                    Vec3::ONE,
                    src.scales[s] / ss,
                );
                out.scales[d] = dst_rest.scales[d] * ratio;
            }
            // The target's model rotation as retargeted (mapped: the formula; else the chain).
            self.dst_model[d] = (parent_model * out.rotations[d]).normalize();
        }
        Ok(())
    }

    /// Retargets a whole clip: resampled at the union of its key times (and its end), one
    /// linear T/R/S track per mapped target joint. Morph tracks and events are not carried
    /// over except events, which are copied by time.
    ///
    /// # Errors
    /// Sampling errors (the clip does not fit the source skeleton) and clip-building errors.
    pub fn retarget_clip(&mut self, clip: &Clip, name: &str) -> Result<Clip, RetargetError> {
        let _span = tracing::info_span!("retarget_clip", clip = clip.name(), name).entered();
        let mut times: Vec<f32> = clip.times().to_vec();
        times.push(0.0);
        times.push(clip.duration());
        times.retain(|t| t.is_finite() && *t >= 0.0 && *t <= clip.duration());
        times.sort_by(f32::total_cmp);
        times.dedup_by(|a, b| (*a - *b).abs() <= 1e-6);
        let mapped: Vec<usize> = (0..self.target.len())
            .filter(|&d| self.source_of[d] != usize::MAX)
            .collect();
        let k = times.len();
        let mut tr = vec![Vec3::ZERO; mapped.len() * k];
        let mut ro = vec![Quat::IDENTITY; mapped.len() * k];
        let mut sc = vec![Vec3::ONE; mapped.len() * k];
        let mut src_pose = std::mem::take(&mut self.src_pose);
        let mut out = LocalPose::rest(&self.target, 0);
        for (ki, &t) in times.iter().enumerate() {
            sample_uncached(clip, &self.source, t, RotationMode::Slerp, &mut src_pose)?;
            self.retarget_pose(&src_pose, &mut out)?;
            for (mi, &d) in mapped.iter().enumerate() {
                let mut q = out.rotations[d];
                if ki > 0 && q.dot(ro[mi * k + ki - 1]) < 0.0 {
                    q = -q;
                }
                tr[mi * k + ki] = out.translations[d];
                ro[mi * k + ki] = q;
                sc[mi * k + ki] = out.scales[d];
            }
        }
        self.src_pose = src_pose;
        let mut b = ClipBuilder::new(name).duration(clip.duration());
        for (mi, &d) in mapped.iter().enumerate() {
            let r = mi * k..(mi + 1) * k;
            b = b
                .translation(d, Interpolation::Linear, &times, &tr[r.clone()])
                .rotation(d, Interpolation::Linear, &times, &ro[r.clone()])
                .scale(d, Interpolation::Linear, &times, &sc[r]);
        }
        for e in clip.events() {
            b = b.event(e.name.to_string(), e.time);
        }
        Ok(b.build()?)
    }
}
