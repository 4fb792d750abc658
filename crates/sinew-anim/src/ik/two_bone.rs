//! Two-bone IK (ozz's `IKTwoBoneJob` semantics).

use glam::{Affine3A, Quat, Vec3};

use super::{
    IkError, check_finite, check_finite_vec, check_matrix, check_unit, rotation_between, weighted,
};

const JOB: &str = "two-bone IK";

/// Inputs of a two-bone IK solve. All positions and vectors are in model space except
/// `mid_axis`, which is in the mid joint's local space.
///
/// The chain is start → mid → end (hip, knee, ankle; shoulder, elbow, wrist); joints between
/// them in the hierarchy are allowed and keep their local transforms. The solution bends the
/// mid joint about `mid_axis` so that the start-to-end distance matches the (softened) target
/// distance, then turns the start joint so the end reaches the target and the chain's plane
/// contains the pole vector: the mid joint lies on the pole's side of the start–target line
/// (for `mid_axis` chosen so that `(end − start) × (mid − start)` points along it, the usual
/// convention: the axis a positive rotation about which closes the joint the way it bends).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoBoneIkJob {
    /// Model matrix of the start joint.
    pub start_joint: Affine3A,
    /// Model matrix of the mid joint.
    pub mid_joint: Affine3A,
    /// Model matrix of the end joint (only its position is used).
    pub end_joint: Affine3A,
    /// Target position for the end joint.
    pub target: Vec3,
    /// Direction the mid joint should point to (the chain plane contains it).
    pub pole_vector: Vec3,
    /// The mid joint's bend axis, unit length, in its local space.
    pub mid_axis: Vec3,
    /// Rotation of the chain plane about the start → target axis, in radians.
    pub twist_angle: f32,
    /// Ratio of the chain length from which the reach is eased (`1` = no softening); the
    /// end then approaches full extension asymptotically, avoiding the knee "pop".
    pub soften: f32,
    /// Blend between no correction (`0`) and the full solution (`1`).
    pub weight: f32,
}

impl Default for TwoBoneIkJob {
    fn default() -> Self {
        Self {
            start_joint: Affine3A::IDENTITY,
            mid_joint: Affine3A::IDENTITY,
            end_joint: Affine3A::IDENTITY,
            target: Vec3::ZERO,
            pole_vector: Vec3::Y,
            mid_axis: Vec3::Z,
            twist_angle: 0.0,
            soften: 1.0,
            weight: 1.0,
        }
    }
}

/// Outputs of [`TwoBoneIkJob::run`]: local corrections (`local.rotation * correction`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoBoneIkOutput {
    /// Correction of the start joint's local rotation.
    pub start_correction: Quat,
    /// Correction of the mid joint's local rotation.
    pub mid_correction: Quat,
    /// Whether the end can reach the (unsoftened) target: its distance from the start lies
    /// in `(|l₁ − l₂|, soften · (l₁ + l₂)]`.
    pub reached: bool,
}

impl TwoBoneIkJob {
    /// Checks the inputs: finite values, invertible joint matrices, a unit `mid_axis`.
    ///
    /// # Errors
    /// [`IkError`] naming the bad input.
    pub fn validate(&self) -> Result<(), IkError> {
        check_matrix(JOB, "start_joint", &self.start_joint)?;
        check_matrix(JOB, "mid_joint", &self.mid_joint)?;
        if !self.end_joint.is_finite() {
            return Err(IkError::NonFinite {
                job: JOB,
                what: "end_joint",
            });
        }
        check_finite_vec(JOB, "target", self.target)?;
        check_finite_vec(JOB, "pole_vector", self.pole_vector)?;
        check_unit(JOB, "mid_axis", self.mid_axis)?;
        check_finite(JOB, "twist_angle", self.twist_angle)?;
        check_finite(JOB, "soften", self.soften)?;
        check_finite(JOB, "weight", self.weight)?;
        Ok(())
    }

    /// Validates, then solves. No allocation.
    ///
    /// # Errors
    /// As [`TwoBoneIkJob::validate`].
    pub fn run(&self) -> Result<TwoBoneIkOutput, IkError> {
        self.validate()?;
        let inv_start = self.start_joint.inverse();
        let inv_mid = self.mid_joint.inverse();
        let start_pos = Vec3::from(self.start_joint.translation);
        let mid_pos = Vec3::from(self.mid_joint.translation);
        let end_pos = Vec3::from(self.end_joint.translation);
        // Positions in mid joint space (_ms) and start joint space (_ss).
        let start_ms = inv_mid.transform_point3(start_pos);
        let end_ms = inv_mid.transform_point3(end_pos);
        let mid_ss = inv_start.transform_point3(mid_pos);
        let end_ss = inv_start.transform_point3(end_pos);
        let start_mid_ms = -start_ms;
        let mid_end_ms = end_ms;
        let start_mid_ss = mid_ss;
        let mid_end_ss = end_ss - mid_ss;
        let l1_2 = start_mid_ss.length_squared();
        let l2_2 = mid_end_ss.length_squared();
        let start_end_2 = end_ss.length_squared();

        // Soften the target.
        let target_orig_ss = inv_start.transform_point3(self.target);
        let target_orig_len2 = target_orig_ss.length_squared();
        let (l1, l2, dt) = (l1_2.sqrt(), l2_2.sqrt(), target_orig_len2.sqrt());
        let bones_diff = (l1 - l2).abs();
        let chain = l1 + l2;
        let da = chain * self.soften.clamp(0.0, 1.0);
        let ds = chain - da;
        let (target_ss, target_len2) = if dt > da && dt > 0.0 && ds > 0.0 {
            // Eased reach: 1 − 3⁴/(α + 3)⁴ has slope 1 at α = 0 and never exceeds 1.
            let alpha = (dt - da) / ds;
            let op = alpha + 3.0;
            let ratio = 81.0 / (op * op * op * op);
            let len = da + ds - ds * ratio;
            (target_orig_ss * (len / dt), len * len)
        } else {
            (target_orig_ss, target_orig_len2)
        };
        let reached = dt <= da && dt > bones_diff;

        // Mid joint: law of cosines for the corrected and the current interior angle.
        let half_rlen = 0.5 / (l1_2 * l2_2).sqrt();
        let sum = l1_2 + l2_2;
        let (mid_rot, ok) = if half_rlen.is_finite() {
            let cos_new = ((sum - target_len2) * half_rlen).clamp(-1.0, 1.0);
            let cos_old = ((sum - start_end_2) * half_rlen).clamp(-1.0, 1.0);
            let diff = cos_new.acos() - cos_old.acos();
            let bent_side_ref = start_mid_ms.cross(self.mid_axis);
            let angle = if bent_side_ref.dot(mid_end_ms) < 0.0 {
                -diff
            } else {
                diff
            };
            (Quat::from_axis_angle(self.mid_axis, angle), true)
        } else {
            // A zero-length bone: nothing to bend.
            (Quat::IDENTITY, false)
        };

        // Start joint: turn the corrected end onto the target, then the chain plane onto the
        // pole's plane, then twist.
        let pole_ss = inv_start.transform_vector3(self.pole_vector);
        let mid_end_ss_final =
            inv_start.transform_vector3(self.mid_joint.transform_vector3(mid_rot * mid_end_ms));
        let start_end_ss_final = start_mid_ss + mid_end_ss_final;
        let end_to_target = rotation_between(start_end_ss_final, target_ss);
        let mut start_rot = end_to_target;
        if target_len2 > 0.0 && ok {
            let ref_normal = target_ss.cross(pole_ss);
            let mid_axis_ss =
                inv_start.transform_vector3(self.mid_joint.transform_vector3(self.mid_axis));
            let joint_normal = end_to_target * mid_axis_ss;
            let (rl, jl) = (ref_normal.length(), joint_normal.length());
            let axis = target_ss / target_len2.sqrt();
            let rotate_plane = if rl > 1e-12 && jl > 1e-12 {
                let cos = (ref_normal.dot(joint_normal) / (rl * jl)).clamp(-1.0, 1.0);
                let flipped = if joint_normal.dot(pole_ss) < 0.0 {
                    -axis
                } else {
                    axis
                };
                Quat::from_axis_angle(flipped, cos.acos())
            } else {
                // Pole along the target line: the plane is undefined, keep the current one.
                Quat::IDENTITY
            };
            start_rot = if self.twist_angle != 0.0 {
                Quat::from_axis_angle(axis, self.twist_angle) * rotate_plane * end_to_target
            } else {
                rotate_plane * end_to_target
            };
        }
        Ok(TwoBoneIkOutput {
            start_correction: weighted(start_rot.normalize(), self.weight),
            mid_correction: weighted(mid_rot.normalize(), self.weight),
            reached,
        })
    }
}
