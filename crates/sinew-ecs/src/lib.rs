//! Sinew's ECS runtime on bevy_ecs: components, ordered system sets and a headless driver
//! ([`Runtime`]) with a fixed time step, for many characters at once.
//!
//! This crate only orchestrates. The per-character work is `sinew-character`'s one evaluation
//! path (re-exported here): the components are its types ([`AnimationPlayer`],
//! [`SampledLayers`], [`CharacterPose`], [`ModelPose`], [`SkinPalettes`], [`DeformerStack`]),
//! and the systems call its stages (`sinew_character::state`, [`DeformerStack::run`]) character
//! by character, exactly as a [`CharacterInstance`] does, so both give bit-identical results.
//! This crate decides the order (the [`SinewSet`]s, chained) and the parallelism (each
//! table's characters or meshes cut into chunks on Sinew's own [`SinewPool`], one item at a
//! time within a chunk, so results are bit-identical for any thread count, and a steady frame
//! allocates nothing at any thread count). It knows nothing of files or the GPU: importers build a
//! [`CharacterModel`] (with the `gltf` feature, [`CharacterModel::from_gltf`] converts a
//! `sinew-gltf` model); a GPU backend marks meshes [`DeformBackend::External`] and reads
//! [`ExtractedFrame`].
//!
//! # Entities
//! - A **character** per skeleton instance: [`Character`] (the shared [`CharacterModel`] behind an
//!   `Arc`), [`AnimationPlayer`], [`SampledLayers`], [`CharacterPose`], [`ModelPose`],
//!   [`SkinPalettes`], [`FrameState`], optionally [`UpdateRate`] (update-rate LOD),
//!   [`SkipAnimation`] (skip entirely), [`CharacterTransform`] and [`RootMotionDelta`] (this
//!   frame's root motion, optionally applied to the transform).
//! - A **mesh** per mesh of the model: [`CharacterMesh`] (its character and the shared
//!   [`MeshAsset`]), [`DeformerStack`], [`DeformedMesh`] (streams + deformed bounds).
//! - Optional **attachments** following a joint: [`JointAttachment`] → [`AttachmentTransform`].
//! - **Sprites** (2D images and flat meshes warped by moving least squares, no character):
//!   [`Sprite`], [`DeformerStack`] with a [`WarpStage`], [`DeformedMesh`], [`HandleTargets`],
//!   optionally [`HandleAnimation`] and [`SpriteImage`]; see [`spawn_sprite`].
//!
//! # Control
//! [`AnimationPlayer`] methods (play, cross-fade, speed, loop mode, pause, seek, root motion)
//! from systems or from outside, or [`PlayerCommand`] messages carrying a [`PlayerAction`];
//! clips' events (of the current and the fading clip) arrive as [`AnimationEvent`] messages.
//!
//! # Use in an existing bevy_ecs application
//! Call [`install`] on your `World` and `Schedule`, set [`SinewClock::dt`] each frame, spawn
//! characters with [`spawn_character`], and run your schedule.

mod components;
pub mod crowd;
mod ik;
mod parallel;
mod playback;
mod runtime;
mod sprite;
mod systems;

use bevy_ecs::prelude::*;

/// The bevy_ecs this crate is built on (so applications use the same version).
pub use bevy_ecs;
pub use bevy_ecs::entity::Entity;

pub use components::{
    AttachmentTransform, Character, CharacterMesh, CharacterTransform, DeformedMesh,
    ExtractedFrame, FrameState, FullPalettes, JointAttachment, RootMotionDelta, SinewClock,
    SkipAnimation, UpdateRate,
};
pub use parallel::{ForkJoinPool, SinewPool};
pub use playback::{AnimationEvent, PlayerCommand};
pub use runtime::{
    CharacterMeshes, MeshMode, Runtime, RuntimeConfig, STAGES, SpawnParams, StageTimes,
    insert_character, spawn_character,
};
pub use sinew_anim::{FiredEvent, LoopMode, RootMotion};
/// Errors of the ECS runtime (those of building characters, plus runtime settings).
pub use sinew_character::CharacterError as EcsError;
/// The one evaluation path this crate schedules (models, player, per-character stages,
/// deformer chain, instance), re-exported so ECS users need one dependency.
pub use sinew_character::{
    self as character, Aabb, AnimationPlayer, CharacterInstance, CharacterModel, CharacterPose,
    DeformBackend, DeformContext, Deformer, DeformerError, DeformerStack, LatticeBind,
    LatticeShapeKeys, LatticeStage, MeshAsset, MeshDeformer, MeshSource, ModelPose, PlayParams,
    PlayerAction, SampledLayers, SkinPalettes, Streams, StreamsMut, StreamsRef, Topology,
    WarpStage,
};
/// The IK stage's component and tasks (run by the Pose stage's IK system).
pub use sinew_character::{AimTask, CharacterIk, FootTask, IkTask, TwoBoneTask};
pub use sprite::{
    HandleAnimation, HandleAnimationError, HandleTargets, Sprite, SpriteImage, spawn_sprite,
};
pub use systems::SinewSettings;

/// The stages, in the order they run. Systems of each set run after every system of the
/// previous set.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SinewSet {
    /// Players' clocks, loops, fades, LOD decisions, events.
    Advance,
    /// Clip keys → local transforms, per player layer.
    Sample,
    /// Weighted layers → one local pose.
    Blend,
    /// Local → model space; attachments.
    Pose,
    /// Model × inverse bind → skinning matrices and dual quaternions.
    Palette,
    /// Per mesh: the deformer stack.
    Deform,
    /// Deformed bounds.
    Bounds,
    /// Hand results on ([`ExtractedFrame`]).
    Extract,
}

impl SinewSet {
    /// Every set, in order.
    pub const ALL: [SinewSet; 8] = [
        Self::Advance,
        Self::Sample,
        Self::Blend,
        Self::Pose,
        Self::Palette,
        Self::Deform,
        Self::Bounds,
        Self::Extract,
    ];

    /// Lower-case name (used in timings and JSON).
    pub fn name(self) -> &'static str {
        match self {
            Self::Advance => "advance",
            Self::Sample => "sample",
            Self::Blend => "blend",
            Self::Pose => "pose",
            Self::Palette => "palette",
            Self::Deform => "deform",
            Self::Bounds => "bounds",
            Self::Extract => "extract",
        }
    }
}

/// Installs Sinew into an application's `World` and `Schedule`: resources ([`SinewClock`],
/// [`SinewSettings`], [`ExtractedFrame`], the message queues of [`AnimationEvent`] and
/// [`PlayerCommand`], which Advance updates once per run), the chained [`SinewSet`]s and their
/// systems. The systems run their loops on the world's [`SinewPool`]; when it has none, one is
/// made with as many threads as bevy's `ComputeTaskPool` (created, sized to the machine, if the
/// application has not made it).
pub fn install(world: &mut World, schedule: &mut Schedule) {
    if !world.contains_resource::<SinewPool>() {
        let threads = bevy_tasks::ComputeTaskPool::get_or_init(bevy_tasks::TaskPool::default)
            .thread_num()
            .max(1);
        world.insert_resource(SinewPool::new(threads));
    }
    world.init_resource::<SinewClock>();
    world.init_resource::<SinewSettings>();
    world.init_resource::<ExtractedFrame>();
    world.init_resource::<Messages<AnimationEvent>>();
    world.init_resource::<Messages<PlayerCommand>>();
    use SinewSet::*;
    schedule.configure_sets(
        (
            Advance, Sample, Blend, Pose, Palette, Deform, Bounds, Extract,
        )
            .chain(),
    );
    schedule.add_systems(
        (
            systems::update_messages,
            systems::advance_clock,
            systems::apply_commands,
            systems::advance_players,
            systems::request_full_palettes,
            systems::mark_skipped,
            systems::emit_events,
        )
            .chain()
            .in_set(Advance),
    );
    schedule.add_systems(systems::sample_layers.in_set(Sample));
    schedule.add_systems(systems::blend_layers.in_set(Blend));
    schedule.add_systems(
        (
            systems::compute_model_pose,
            ik::apply_ik,
            systems::follow_joints,
        )
            .chain()
            .in_set(Pose),
    );
    schedule.add_systems(systems::compute_palettes.in_set(Palette));
    schedule.add_systems(systems::deform_meshes.in_set(Deform));
    schedule.add_systems(
        (sprite::animate_handles, sprite::deform_sprites)
            .chain()
            .in_set(Deform),
    );
    schedule.add_systems(systems::compute_bounds.in_set(Bounds));
    schedule.add_systems(systems::extract.in_set(Extract));
}
