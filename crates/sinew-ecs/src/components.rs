//! Components and resources. One entity per character (its pose, palettes and player state are
//! contiguous arrays inside components, never one entity per bone); one entity per mesh,
//! pointing at its character; optional attachment entities that follow a joint.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::{Affine3A, Quat};
use sinew_anim::RootMotion;
use sinew_character::{Aabb, CharacterModel, MeshAsset, Streams};

/// A character instance: the shared model it animates and a stable id (spawn order), used to
/// order results independently of storage layout.
#[derive(Component, Clone, Debug)]
pub struct Character {
    /// Shared model data.
    pub model: Arc<CharacterModel>,
    /// Stable id (the runtime assigns spawn order; hosts may choose any unique value).
    pub id: u64,
}

/// Where the character stands in the world (applied to attachments; poses, palettes and
/// deformed meshes stay in the character's model space).
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct CharacterTransform(pub Affine3A);

/// Root motion of a character whose player extracts it
/// ([`AnimationPlayer::set_root_motion`](crate::AnimationPlayer::set_root_motion)): Advance
/// writes the motion of each evaluated frame here and, with `apply`, moves the
/// [`CharacterTransform`] by it (see [`RootMotionDelta::moved`]).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct RootMotionDelta {
    /// This frame's root motion as the player reports it (zero on frames the character is not
    /// evaluated).
    pub delta: RootMotion,
    /// Whether Advance applies it to the character's [`CharacterTransform`].
    pub apply: bool,
}

impl RootMotionDelta {
    /// `transform` moved by `delta`: `transform · (T(translation) · R_y(yaw))` (the player
    /// reports only what it holds out of the pose: horizontal translation and yaw).
    pub fn moved(transform: Affine3A, delta: RootMotion) -> Affine3A {
        transform
            * Affine3A::from_rotation_translation(
                Quat::from_rotation_y(delta.yaw),
                delta.translation,
            )
    }
}

/// Marker: always compute the character's whole palettes (matrices, dual quaternions and
/// stretches), for a host that reads [`SkinPalettes`](crate::SkinPalettes) itself rather than through a mesh.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct FullPalettes;

/// Update-rate LOD: the character is evaluated on frames where
/// `(frame + offset) % interval == 0` (interval 1 = every frame). Clocks still advance by the
/// full elapsed time, so a character updated every 3rd frame stays in sync.
#[derive(Component, Clone, Copy, Debug)]
pub struct UpdateRate {
    /// Evaluate every `interval`-th frame (0 is treated as 1).
    pub interval: u32,
    /// Phase offset, to spread characters over frames.
    pub offset: u32,
}

impl Default for UpdateRate {
    fn default() -> Self {
        Self {
            interval: 1,
            offset: 0,
        }
    }
}

/// Marker: the character (and its meshes and attachments) is skipped entirely, keeping its
/// last results; its clocks do not advance.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct SkipAnimation;

/// Per-character frame bookkeeping written by Advance and read by the later sets.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct FrameState {
    /// Whether the character is evaluated this frame (LOD and skip decide).
    pub evaluate: bool,
    /// Whether it has ever been evaluated (a new character is evaluated on its first frame
    /// whatever its LOD phase).
    pub evaluated_once: bool,
    /// Time accumulated since the last evaluation (seconds).
    pub pending_dt: f32,
    /// Whether Palette computes dual quaternions and stretches this frame, not only the
    /// matrices: Advance sets it when the character has [`FullPalettes`] or a mesh of it skins
    /// with DQS, runs a custom deformer or is deformed by an external backend.
    pub full_palette: bool,
    /// Whether Palette runs for the character this frame at all: Advance sets it when the
    /// character has [`FullPalettes`] or a skinned mesh (deformed on the CPU or by an external
    /// backend). A character without one (joints-only output: a Bevy app that skins with its
    /// own `SkinnedMesh`, `sinew simulate --skin none`) skips Palette, and its
    /// [`SkinPalettes`](crate::SkinPalettes) keep their last values; add [`FullPalettes`] to
    /// read them anyway.
    pub palette: bool,
}

/// A mesh entity: the character whose palette drives it and the shared mesh.
#[derive(Component, Clone, Debug)]
pub struct CharacterMesh {
    /// The driving character entity.
    pub character: Entity,
    /// Shared mesh data.
    pub mesh: Arc<MeshAsset>,
}

/// The deformed streams and bounds of a mesh (model space of its character).
#[derive(Component, Debug, Default)]
pub struct DeformedMesh {
    /// Deformed vertex streams.
    pub streams: Streams,
    /// Bounds of the deformed positions (Bounds writes; never the bind-pose bounds).
    pub bounds: Option<Aabb>,
    /// Whether the streams were rewritten this frame.
    pub updated: bool,
    /// Frames in which it was rewritten.
    pub generation: u64,
    /// Set once a missing-character warning was logged (so it is logged once per mesh).
    pub(crate) warned_orphan: bool,
}

/// An attachment entity that follows a joint of a character (a prop, a socket).
#[derive(Component, Clone, Copy, Debug)]
pub struct JointAttachment {
    /// The character followed.
    pub character: Entity,
    /// Skeleton joint index.
    pub joint: u16,
    /// Offset in the joint's space.
    pub offset: Affine3A,
}

/// World transform of an attachment: `CharacterTransform · model[joint] · offset` (Pose writes).
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct AttachmentTransform(pub Affine3A);

/// The frame clock every set reads. A host sets `dt` before running the schedule; the
/// [`Runtime`](crate::Runtime) does it with its fixed step.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct SinewClock {
    /// Step of this frame, seconds.
    pub dt: f32,
    /// Global time, seconds (f64, advanced by `dt` in Advance).
    pub time: f64,
    /// Frame number (incremented in Advance; the first frame is 1).
    pub frame: u64,
}

/// What the Extract set hands on: the meshes (and characters) updated this frame, in a stable
/// order, for a renderer or an exporter. Capacity is kept between frames.
#[derive(Resource, Debug, Default)]
pub struct ExtractedFrame {
    /// Frame number.
    pub frame: u64,
    /// Mesh entities whose CPU streams were rewritten this frame.
    pub cpu_meshes: Vec<Entity>,
    /// Mesh entities deformed by an external backend whose palettes changed this frame.
    pub external_meshes: Vec<Entity>,
    /// Sprite entities whose streams were rewritten this frame (see [`crate::Sprite`]).
    pub sprites: Vec<Entity>,
    /// Number of characters evaluated this frame.
    pub characters: usize,
    /// Joints evaluated this frame (sum over evaluated characters).
    pub joints: usize,
    /// Vertices deformed on the CPU this frame.
    pub vertices: usize,
}
