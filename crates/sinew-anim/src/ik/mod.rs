//! Inverse kinematics jobs in ozz-animation's shape: a struct of inputs, `validate`, then `run`
//! returning local-space rotation corrections.
//!
//! - [`TwoBoneIkJob`]: a three-joint chain (start, mid, end; not necessarily direct parent and
//!   child) reaching a model-space target, bending in the plane of a pole vector, with twist,
//!   `soften` and `weight` (the semantics of ozz's `IKTwoBoneJob`).
//! - [`AimIkJob`]: one joint turned so that a local forward axis (from a local offset point)
//!   points at a target, its up axis towards a pole vector (ozz's `IKAimJob`).
//! - [`FootPlacementJob`]: ground contact for legs on a [`Ground`] (a ray callback, a
//!   [`HeightField`] or a [`GroundPlane`]): pelvis lowered by the largest correction, two-bone
//!   IK per leg, ankle aimed to the ground normal.
//!
//! The jobs work on model-space matrices (`local_to_model`'s output) and output quaternions
//! that multiply a joint's local rotation on the right (`local.rotation * correction`): the
//! correction is expressed in the joint's own frame. [`apply_correction`] does that and
//! [`update_model_from`] refreshes the model matrices below a joint (the partial
//! local → model update). Joints are assumed rigid or uniformly scaled.

mod aim;
mod foot;
mod two_bone;

use glam::{Affine3A, Quat, Vec3};

use crate::pose::LocalPose;
use crate::skeleton::{NO_PARENT, Skeleton};

pub use aim::{AimIkJob, AimIkOutput};
pub use foot::{
    FootPlacementJob, FootPlacementOutput, Ground, GroundHit, GroundPlane, HeightField, LegSetup,
};
pub use two_bone::{TwoBoneIkJob, TwoBoneIkOutput};

/// What is wrong with an IK job's inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// An input value is NaN or infinite.
    #[error("{job}: input `{what}` is not finite")]
    NonFinite {
        /// The job.
        job: &'static str,
        /// Which input.
        what: &'static str,
    },
    /// A joint matrix cannot be inverted (zero scale).
    #[error("{job}: matrix `{what}` is singular")]
    Singular {
        /// The job.
        job: &'static str,
        /// Which matrix.
        what: &'static str,
    },
    /// An axis that must be unit length is not (within 1e-3).
    #[error("{job}: axis `{what}` must be unit length, has length {length}")]
    NotNormalized {
        /// The job.
        job: &'static str,
        /// Which axis.
        what: &'static str,
        /// Its length.
        length: f32,
    },
    /// A joint index is outside the skeleton.
    #[error("{job}: joint {joint} ({what}) is outside the skeleton of {count} joints")]
    JointOutOfRange {
        /// The job.
        job: &'static str,
        /// Which joint of the setup.
        what: &'static str,
        /// The index given.
        joint: usize,
        /// Skeleton size.
        count: usize,
    },
    /// The chain's joints are not ancestors of each other in the required order.
    #[error("{job}: joint {child} is not a descendant of joint {ancestor} ({what})")]
    NotAChain {
        /// The job.
        job: &'static str,
        /// Which link.
        what: &'static str,
        /// The expected ancestor.
        ancestor: usize,
        /// The expected descendant.
        child: usize,
    },
    /// Buffers do not match the skeleton.
    #[error("{job}: {what} has {found} entries, the skeleton {expected}")]
    SizeMismatch {
        /// The job.
        job: &'static str,
        /// Which buffer.
        what: &'static str,
        /// Skeleton size.
        expected: usize,
        /// Buffer size.
        found: usize,
    },
}

pub(crate) fn check_finite_vec(
    job: &'static str,
    what: &'static str,
    v: Vec3,
) -> Result<(), IkError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(IkError::NonFinite { job, what })
    }
}

pub(crate) fn check_finite(job: &'static str, what: &'static str, v: f32) -> Result<(), IkError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(IkError::NonFinite { job, what })
    }
}

pub(crate) fn check_unit(job: &'static str, what: &'static str, v: Vec3) -> Result<(), IkError> {
    check_finite_vec(job, what, v)?;
    let length = v.length();
    if (length - 1.0).abs() > 1e-3 {
        return Err(IkError::NotNormalized { job, what, length });
    }
    Ok(())
}

pub(crate) fn check_matrix(
    job: &'static str,
    what: &'static str,
    m: &Affine3A,
) -> Result<(), IkError> {
    if !m.is_finite() {
        return Err(IkError::NonFinite { job, what });
    }
    let det = m.matrix3.determinant();
    if !det.is_normal() {
        return Err(IkError::Singular { job, what });
    }
    Ok(())
}

/// The shortest rotation taking direction `from` onto `to`; identity when either is (almost)
/// zero. Opposite directions rotate by π about an axis perpendicular to `from`.
pub(crate) fn rotation_between(from: Vec3, to: Vec3) -> Quat {
    let (lf, lt) = (from.length_squared(), to.length_squared());
    if lf < 1e-20 || lt < 1e-20 || !lf.is_finite() || !lt.is_finite() {
        return Quat::IDENTITY;
    }
    Quat::from_rotation_arc(from / lf.sqrt(), to / lt.sqrt())
}

/// `identity → q` by `weight` (slerp on the short arc): exactly the identity for `weight ≤ 0`,
/// exactly `q` for `weight ≥ 1`.
pub(crate) fn weighted(q: Quat, weight: f32) -> Quat {
    if weight <= 0.0 {
        Quat::IDENTITY
    } else if weight >= 1.0 {
        q
    } else {
        let q = if q.w < 0.0 { -q } else { q };
        Quat::IDENTITY.slerp(q, weight).normalize()
    }
}

/// Multiplies joint `joint`'s local rotation by `correction` on the right
/// (`local = local · correction`, the correction being in the joint's own frame), renormalised.
/// Out-of-range joints are ignored.
pub fn apply_correction(pose: &mut LocalPose, joint: usize, correction: Quat) {
    if let Some(r) = pose.rotations.get_mut(joint) {
        *r = (*r * correction).normalize();
    }
}

/// Recomputes model matrices for `from` and every joint after it in skeleton order:
/// `model[i] = model[parent] · local[i]` (`root · local[i]` for roots). Joints after `from`
/// that are not its descendants are recomputed from unchanged inputs and keep their values,
/// so this is the partial local → model update a correction at `from` needs, provided `model`
/// was computed from `local` (and the same `root`) before. No allocation.
///
/// # Errors
/// [`IkError::SizeMismatch`] when `local` or `model` does not match the skeleton;
/// [`IkError::JointOutOfRange`].
pub fn update_model_from(
    skeleton: &Skeleton,
    local: &LocalPose,
    root: Option<&Affine3A>,
    from: usize,
    model: &mut [Affine3A],
) -> Result<(), IkError> {
    const JOB: &str = "update_model_from";
    let n = skeleton.len();
    if !local.is_consistent() || local.len() != n {
        return Err(IkError::SizeMismatch {
            job: JOB,
            what: "local pose",
            expected: n,
            found: local.len(),
        });
    }
    if model.len() != n {
        return Err(IkError::SizeMismatch {
            job: JOB,
            what: "model matrices",
            expected: n,
            found: model.len(),
        });
    }
    if from >= n {
        return Err(IkError::JointOutOfRange {
            job: JOB,
            what: "from",
            joint: from,
            count: n,
        });
    }
    let root = root.copied().unwrap_or(Affine3A::IDENTITY);
    let parents = skeleton.parents();
    for i in from..n {
        let l = Affine3A::from_scale_rotation_translation(
            local.scales[i],
            local.rotations[i],
            local.translations[i],
        );
        let p = parents[i];
        model[i] = if p == NO_PARENT {
            root * l
        } else {
            model[p as usize] * l
        };
    }
    Ok(())
}

/// Whether `ancestor` is `joint` or one of its ancestors.
pub(crate) fn is_ancestor(skeleton: &Skeleton, ancestor: usize, mut joint: usize) -> bool {
    loop {
        if joint == ancestor {
            return true;
        }
        match skeleton.parent(joint) {
            Some(p) => joint = p,
            None => return false,
        }
    }
}
