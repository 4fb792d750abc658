//! The IK stage of a character: after Blend and local → model, before Palette.
//!
//! A [`CharacterIk`] lists IK tasks run in order on the blended pose; each runs one
//! `sinew_anim::ik` job on the current model matrices, multiplies its corrections into the
//! local pose and refreshes the model matrices below the corrected joint
//! (`sinew_anim::ik::update_model_from`). [`apply`] is the only code that does this: the
//! [`CharacterInstance`](crate::CharacterInstance) calls it, and the ECS's IK system calls
//! it per character, so both give the same bits.
//!
//! Targets and poles are in the character's model space (for a placed character, multiply by
//! the inverse of its placement first); foot placement takes the placement as its `root`.

use std::sync::Arc;

use glam::{Affine3A, Vec3};
use sinew_anim::LocalPose;
use sinew_anim::ik::{
    AimIkJob, FootPlacementJob, Ground, LegSetup, TwoBoneIkJob, apply_correction, update_model_from,
};

use crate::model::CharacterModel;
use crate::state::{CharacterPose, ModelPose};

/// A two-bone task (see `sinew_anim::ik::TwoBoneIkJob`): joints by skeleton index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoBoneTask {
    /// Start joint (shoulder, hip).
    pub start: usize,
    /// Mid joint (elbow, knee).
    pub mid: usize,
    /// End joint (wrist, ankle).
    pub end: usize,
    /// Target, model space.
    pub target: Vec3,
    /// Pole vector, model space.
    pub pole: Vec3,
    /// The mid joint's bend axis, local space, unit.
    pub mid_axis: Vec3,
    /// Twist about start → target, radians.
    pub twist: f32,
    /// Soften ratio (1 = none).
    pub soften: f32,
    /// Weight in `[0, 1]`.
    pub weight: f32,
}

/// An aim task (see `sinew_anim::ik::AimIkJob`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AimTask {
    /// The aiming joint.
    pub joint: usize,
    /// Target, model space.
    pub target: Vec3,
    /// Forward axis, local, unit.
    pub forward: Vec3,
    /// Ray origin offset, local.
    pub offset: Vec3,
    /// Up axis, local, unit.
    pub up: Vec3,
    /// Pole vector, model space.
    pub pole: Vec3,
    /// Twist about the aim direction, radians.
    pub twist: f32,
    /// Weight in `[0, 1]`.
    pub weight: f32,
}

/// A foot placement task (see `sinew_anim::ik::FootPlacementJob`).
#[derive(Clone)]
pub struct FootTask {
    /// The legs.
    pub legs: Vec<LegSetup>,
    /// The joint lowered to let the lowest foot reach.
    pub pelvis: usize,
    /// The character's placement (model → world, where the ground lives).
    pub root: Affine3A,
    /// World up.
    pub up: Vec3,
    /// World forward (knee pole).
    pub forward: Vec3,
    /// Ray start above the ankle.
    pub ray_height: f32,
    /// Ray reach below its start.
    pub ray_length: f32,
    /// Soften ratio of the legs.
    pub soften: f32,
    /// Weight in `[0, 1]`.
    pub weight: f32,
    /// The ground (shared; `Send + Sync` so ECS systems may run it in parallel).
    pub ground: Arc<dyn Ground + Send + Sync>,
}

impl std::fmt::Debug for FootTask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FootTask")
            .field("legs", &self.legs)
            .field("pelvis", &self.pelvis)
            .field("weight", &self.weight)
            .finish_non_exhaustive()
    }
}

/// One IK task.
#[derive(Debug, Clone)]
pub enum IkTask {
    /// Two-bone chain to a target.
    TwoBone(TwoBoneTask),
    /// One joint aimed at a target.
    Aim(AimTask),
    /// Feet on the ground.
    Feet(FootTask),
}

/// A character's IK tasks, run in order after Blend (an ECS component with feature `bevy`).
///
/// It also remembers last frame's pose before and after IK: when Blend keeps the pose (no
/// layer sampled, e.g. a character without a clip), the stage starts again from last frame's
/// input instead of correcting its own output a second time (which would, for instance, lower
/// the pelvis again every frame).
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
#[derive(Debug, Clone, Default)]
pub struct CharacterIk {
    /// The tasks.
    pub tasks: Vec<IkTask>,
    /// Turns the stage off without dropping the tasks.
    pub disabled: bool,
    input: LocalPose,
    output: LocalPose,
}

impl CharacterIk {
    /// A stage running `tasks`.
    pub fn new(tasks: Vec<IkTask>) -> Self {
        Self {
            tasks,
            ..Default::default()
        }
    }
}

/// The IK stage: runs `ik`'s tasks on `pose`, keeping `model_pose` (which must be
/// `local_to_model` of `pose`) up to date. A task whose inputs are bad (an index out of range,
/// a non-finite target) is skipped with a `tracing` warning naming the character and task.
pub fn apply(
    model: &CharacterModel,
    id: u64,
    ik: &mut CharacterIk,
    pose: &mut CharacterPose,
    model_pose: &mut ModelPose,
) {
    if ik.disabled || ik.tasks.is_empty() {
        return;
    }
    let _span = tracing::trace_span!("ik", character = id, tasks = ik.tasks.len()).entered();
    let skel = &model.skeleton;
    let n = skel.len();
    if pose.0.len() != n || model_pose.0.len() != n {
        tracing::warn!(
            character = id,
            "IK: pose does not match the skeleton; skipped"
        );
        return;
    }
    if !ik.output.is_empty() && pose.0 == ik.output {
        // Blend kept last frame's (corrected) pose: start from last frame's input.
        pose.0.clone_from(&ik.input);
        if let Err(e) = sinew_anim::local_to_model(skel, &pose.0, None, &mut model_pose.0) {
            tracing::warn!(character = id, error = %e, "IK: local_to_model failed; skipped");
            return;
        }
    }
    ik.input.clone_from(&pose.0);
    for (k, task) in ik.tasks.iter().enumerate() {
        let m = &mut model_pose.0;
        let result: Result<(), String> = match task {
            IkTask::TwoBone(t) => {
                if t.start >= n || t.mid >= n || t.end >= n {
                    Err(format!(
                        "joint out of range ({}, {}, {}) of {n}",
                        t.start, t.mid, t.end
                    ))
                } else {
                    TwoBoneIkJob {
                        start_joint: m[t.start],
                        mid_joint: m[t.mid],
                        end_joint: m[t.end],
                        target: t.target,
                        pole_vector: t.pole,
                        mid_axis: t.mid_axis,
                        twist_angle: t.twist,
                        soften: t.soften,
                        weight: t.weight,
                    }
                    .run()
                    .map_err(|e| e.to_string())
                    .and_then(|out| {
                        apply_correction(&mut pose.0, t.start, out.start_correction);
                        apply_correction(&mut pose.0, t.mid, out.mid_correction);
                        update_model_from(skel, &pose.0, None, t.start.min(t.mid), m)
                            .map_err(|e| e.to_string())
                    })
                }
            }
            IkTask::Aim(t) => {
                if t.joint >= n {
                    Err(format!("joint {} out of range of {n}", t.joint))
                } else {
                    AimIkJob {
                        joint: m[t.joint],
                        target: t.target,
                        forward: t.forward,
                        offset: t.offset,
                        up: t.up,
                        pole_vector: t.pole,
                        twist_angle: t.twist,
                        weight: t.weight,
                    }
                    .run()
                    .map_err(|e| e.to_string())
                    .and_then(|out| {
                        apply_correction(&mut pose.0, t.joint, out.correction);
                        update_model_from(skel, &pose.0, None, t.joint, m)
                            .map_err(|e| e.to_string())
                    })
                }
            }
            IkTask::Feet(t) => FootPlacementJob {
                skeleton: skel,
                legs: &t.legs,
                pelvis: t.pelvis,
                root: t.root,
                up: t.up,
                forward: t.forward,
                ray_height: t.ray_height,
                ray_length: t.ray_length,
                soften: t.soften,
                weight: t.weight,
                ground: t.ground.as_ref(),
            }
            .run(&mut pose.0, m)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        };
        if let Err(e) = result {
            tracing::warn!(character = id, task = k, error = %e, "IK task skipped");
        }
    }
    ik.output.clone_from(&pose.0);
}
