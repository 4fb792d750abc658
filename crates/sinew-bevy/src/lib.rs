//! Sinew inside a Bevy 0.20 `App`.
//!
//! [`SinewPlugin`] installs Sinew's ECS ([`sinew_ecs::install`]: the same components, the same
//! chained [`SinewSet`]s and the same systems as Sinew's headless runtime, not a copy) into a
//! schedule of the app (default `PostUpdate`), before Bevy's transform propagation and after
//! any sets you name (e.g. Bevy's animation). It feeds Sinew's clock from Bevy's [`Time`],
//! loads `.gltf` / `.glb` files as [`SinewModel`] assets, and turns entities carrying a
//! [`SinewCharacter`] into Sinew characters once their model is loaded (and again when it is
//! reloaded).
//!
//! Each character has one output mode ([`SinewOutput`]):
//! - **joints**: Sinew's pose is written into one Bevy entity per joint ([`SinewJoint`],
//!   spawned by the plugin or bound to entities you already have, e.g. those `bevy_gltf`
//!   spawned), so Bevy's transform propagation and a `SkinnedMesh` show Sinew's animation;
//! - **deformed mesh**: Sinew runs its deformer chain (LBS or DQS, morph targets, and any stage
//!   you add to the [`DeformerStack`]) and writes positions and normals into a
//!   [`bevy_mesh::Mesh`] asset (the mesh entity's `Mesh3d`), with the deformed bounds in [`SinewBounds`].
//!
//! Control: Sinew's [`AnimationPlayer`] is a component of the character entity (play,
//! cross-fade, speed, pause, seek, root motion), or write [`PlayerCommand`] messages, or use
//! [`SinewCommandsExt`] on `EntityCommands`. Animation events arrive as [`AnimationEvent`]
//! messages (each once); root motion as the [`RootMotionDelta`] component, applied to the
//! entity's `Transform` when asked.

mod asset;
mod character;
mod control;
mod output;

use bevy_app::{App, Plugin, PostUpdate};
use bevy_asset::AssetApp;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{InternedScheduleLabel, InternedSystemSet, ScheduleLabel};
use bevy_transform::TransformSystems;

pub use asset::{SinewGltfLoader, SinewLoadError, SinewModel};
pub use character::{
    JointSource, SinewCharacter, SinewCharacterError, SinewGlobalJoint, SinewJoint, SinewJoints,
    SinewOutput, StartClip,
};
pub use control::SinewCommandsExt;
pub use output::SinewBounds;
/// Skinning methods of the deformed-mesh mode.
pub use sinew_deform::skin::SkinMethod;
/// Sinew's ECS, re-exported: components, messages, sets and the one evaluation path.
pub use sinew_ecs;
pub use sinew_ecs::{
    AnimationEvent, AnimationPlayer, CharacterModel, DeformerStack, LoopMode, PlayerAction,
    PlayerCommand, RootMotionDelta, SinewSet, SinewSettings,
};

/// The plugin's own sets, around Sinew's [`SinewSet`]s in the plugin's schedule.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SinewBevySet {
    /// Before [`SinewSet::Advance`]: characters whose model is loaded (or reloaded) are built,
    /// Bevy's `Time` becomes Sinew's clock, entity `Transform`s become Sinew's placements.
    Prepare,
    /// After [`SinewSet::Extract`]: joint `Transform`s, mesh assets and bounds are written,
    /// and root motion moves `Transform`s. Before transform propagation.
    Output,
}

/// Installs Sinew into a Bevy app (see the crate docs). Needs bevy_asset's `AssetPlugin` (and
/// so a task pool) and bevy_time's `TimePlugin` added before it; for the joints mode,
/// bevy_transform's `TransformPlugin` propagates the joints.
pub struct SinewPlugin {
    /// The schedule Sinew runs in (default `PostUpdate`).
    pub schedule: InternedScheduleLabel,
    /// Sets Sinew runs after (e.g. `bevy_animation::AnimationSystems`, or your gameplay), in
    /// addition to running before `TransformSystems::Propagate`.
    pub run_after: Vec<InternedSystemSet>,
    /// Sinew's settings. [`SinewSettings::fuse_pose_stages`] is on by default here (fastest);
    /// turn it off to put your systems (IK) between [`SinewSet::Sample`] and
    /// [`SinewSet::Palette`].
    pub settings: SinewSettings,
}

impl Default for SinewPlugin {
    fn default() -> Self {
        Self {
            schedule: PostUpdate.intern(),
            run_after: Vec::new(),
            settings: SinewSettings {
                fuse_pose_stages: true,
                ..SinewSettings::default()
            },
        }
    }
}

impl SinewPlugin {
    /// Runs Sinew in `schedule` instead of `PostUpdate`.
    pub fn in_schedule(mut self, schedule: impl ScheduleLabel) -> Self {
        self.schedule = schedule.intern();
        self
    }

    /// Runs Sinew after `set` too (e.g. `bevy_animation::AnimationSystems`).
    pub fn after(mut self, set: impl SystemSet) -> Self {
        self.run_after.push(set.intern());
        self
    }
}

impl Plugin for SinewPlugin {
    fn build(&self, app: &mut App) {
        app.init_asset::<SinewModel>()
            .register_asset_loader(SinewGltfLoader);
        let label = self.schedule;
        let world = app.world_mut();
        let mut schedule = world
            .resource_mut::<Schedules>()
            .remove(label)
            .unwrap_or_else(|| Schedule::new(label));
        // Sinew's own installer: resources, messages, the chained sets and their systems.
        sinew_ecs::install(world, &mut schedule);
        world.resource_mut::<Schedules>().insert(schedule);
        world.insert_resource(self.settings);
        world.init_resource::<character::NextCharacterId>();

        app.configure_sets(
            label,
            (
                SinewBevySet::Prepare.before(SinewSet::Advance),
                SinewBevySet::Output
                    .after(SinewSet::Extract)
                    .before(TransformSystems::Propagate),
                SinewSet::Advance.before(TransformSystems::Propagate),
            ),
        );
        for &set in &self.run_after {
            app.configure_sets(label, SinewBevySet::Prepare.after(set));
        }
        app.add_systems(
            label,
            (
                character::build_characters,
                (output::feed_clock, output::placements_in),
            )
                .chain()
                .in_set(SinewBevySet::Prepare),
        );
        app.add_systems(
            label,
            (
                output::root_motion_out,
                output::write_joints,
                output::write_meshes,
            )
                .in_set(SinewBevySet::Output),
        );
        app.add_systems(
            label,
            output::write_global_joints.after(TransformSystems::Propagate),
        );
        app.add_systems(bevy_app::PreUpdate, character::reload_characters);
    }
}
