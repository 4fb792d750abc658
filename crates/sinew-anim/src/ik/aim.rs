//! Aim IK (ozz's `IKAimJob` semantics).

use glam::{Affine3A, Quat, Vec3};

use super::{
    IkError, check_finite, check_finite_vec, check_matrix, check_unit, rotation_between, weighted,
};

const JOB: &str = "aim IK";

/// Inputs of an aim solve: turn one joint so that the ray from `offset` along `forward` (both
/// in the joint's local space) passes through `target` (model space), and the joint's `up`
/// axis lies in the plane of the aim direction and `pole_vector` (model space), then twist
/// about the aim direction by `twist_angle`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AimIkJob {
    /// Model matrix of the aiming joint.
    pub joint: Affine3A,
    /// Target position, model space.
    pub target: Vec3,
    /// The joint's aiming axis, unit length, local space.
    pub forward: Vec3,
    /// Origin of the aiming ray, local space (e.g. the eyes relative to the head joint).
    pub offset: Vec3,
    /// The joint's up axis, unit length, local space.
    pub up: Vec3,
    /// Direction the up axis should face, model space.
    pub pole_vector: Vec3,
    /// Rotation about the aim direction, radians.
    pub twist_angle: f32,
    /// Blend between no correction (`0`) and the full solution (`1`).
    pub weight: f32,
}

impl Default for AimIkJob {
    fn default() -> Self {
        Self {
            joint: Affine3A::IDENTITY,
            target: Vec3::Z,
            forward: Vec3::Z,
            offset: Vec3::ZERO,
            up: Vec3::Y,
            pole_vector: Vec3::Y,
            twist_angle: 0.0,
            weight: 1.0,
        }
    }
}

/// Outputs of [`AimIkJob::run`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AimIkOutput {
    /// Correction of the joint's local rotation (`local.rotation * correction`).
    pub correction: Quat,
    /// Whether the target can be aimed at: `false` (and no correction) when it lies at the
    /// joint or within the sphere of radius `|offset ⟂ forward|` around it, where no ray
    /// from the offset can pass through it.
    pub reached: bool,
}

impl AimIkJob {
    /// Checks the inputs: finite values, an invertible joint matrix, unit `forward` and `up`.
    ///
    /// # Errors
    /// [`IkError`] naming the bad input.
    pub fn validate(&self) -> Result<(), IkError> {
        check_matrix(JOB, "joint", &self.joint)?;
        check_finite_vec(JOB, "target", self.target)?;
        check_unit(JOB, "forward", self.forward)?;
        check_finite_vec(JOB, "offset", self.offset)?;
        check_unit(JOB, "up", self.up)?;
        check_finite_vec(JOB, "pole_vector", self.pole_vector)?;
        check_finite(JOB, "twist_angle", self.twist_angle)?;
        check_finite(JOB, "weight", self.weight)?;
        Ok(())
    }

    /// Validates, then solves. No allocation.
    ///
    /// # Errors
    /// As [`AimIkJob::validate`].
    pub fn run(&self) -> Result<AimIkOutput, IkError> {
        self.validate()?;
        let none = AimIkOutput {
            correction: Quat::IDENTITY,
            reached: false,
        };
        let inv = self.joint.inverse();
        let to_target = inv.transform_point3(self.target);
        let r2 = to_target.length_squared();
        if r2 <= 1e-12 * (1.0 + self.offset.length_squared()) {
            return Ok(none);
        }
        // The forward ray from the offset must meet the sphere |x| = |target| (the joint only
        // rotates, so the target's distance to the joint is fixed): solve for the point.
        let ao = self.forward.dot(self.offset);
        let ac2 = self.offset.length_squared() - ao * ao;
        if ac2 > r2 {
            return Ok(none);
        }
        let ai = (r2 - ac2).sqrt();
        let offsetted_forward = self.offset + self.forward * (ai - ao);
        let to_target_rot = rotation_between(offsetted_forward, to_target);

        // Align the up axis with the pole's plane (rotation about the aim direction).
        let corrected_up = to_target_rot * self.up;
        let pole = inv.transform_vector3(self.pole_vector);
        let ref_normal = pole.cross(to_target);
        let joint_normal = corrected_up.cross(to_target);
        let axis = to_target / r2.sqrt();
        let (rl, jl) = (ref_normal.length(), joint_normal.length());
        let rotate_plane = if rl > 1e-12 && jl > 1e-12 {
            let cos = (joint_normal.dot(ref_normal) / (rl * jl)).clamp(-1.0, 1.0);
            let flipped = if ref_normal.dot(corrected_up) < 0.0 {
                -axis
            } else {
                axis
            };
            Quat::from_axis_angle(flipped, cos.acos())
        } else {
            Quat::IDENTITY
        };
        let q = if self.twist_angle != 0.0 {
            Quat::from_axis_angle(axis, self.twist_angle) * rotate_plane * to_target_rot
        } else {
            rotate_plane * to_target_rot
        };
        Ok(AimIkOutput {
            correction: weighted(q.normalize(), self.weight),
            reached: true,
        })
    }
}
