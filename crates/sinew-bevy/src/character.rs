//! Characters from Bevy's side: the [`SinewCharacter`] component a user spawns, and the
//! systems that turn it into Sinew's components (through [`sinew_ecs::insert_character`], the
//! one place a character's state is built) once its model is loaded, and rebuild it when the
//! model is reloaded.

use std::borrow::Cow;

use bevy_asset::{AssetEvent, AssetId, Assets, Handle};
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_mesh::Mesh;
use bevy_transform::components::{GlobalTransform, Transform};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::{CharacterMeshes, MeshMode, SpawnParams, UpdateRate};

use crate::asset::SinewModel;
use crate::output::{SinewBounds, mesh_from_asset};

/// Which clip a character starts with.
#[derive(Clone, Debug, PartialEq)]
pub enum StartClip {
    /// None: the character holds its rest pose.
    Rest,
    /// By index into the model's clips.
    Index(usize),
    /// By name (the first clip of that name).
    Named(Cow<'static, str>),
}

/// Where the joints-mode pose goes.
#[derive(Clone, Debug, PartialEq)]
pub enum JointSource {
    /// The plugin spawns one entity per skeleton joint (a [`Name`], a `Transform`, a
    /// [`SinewJoint`]), parented as the skeleton is, its roots children of the character.
    Spawn,
    /// The plugin spawns one entity per skeleton joint holding only a `GlobalTransform` (a
    /// [`Name`], a [`SinewJoint`], a [`SinewGlobalJoint`] marker; no `Transform`, no parent), which Sinew
    /// writes after Bevy's transform propagation as the character's `GlobalTransform` × the
    /// joint's model-space matrix. That is all a `SkinnedMesh` reads of its joints, and Bevy's
    /// propagation never visits them: a skeleton costs one matrix product per joint instead of
    /// a hierarchy walk (Sinew already composed the hierarchy). The joints' local `Transform`s
    /// do not exist: use [`JointSource::Spawn`] to parent things under a joint.
    SpawnGlobal,
    /// Entities you already have (e.g. the node entities `bevy_gltf` spawned), one per
    /// skeleton joint in Sinew's joint order (`Skeleton::find` maps names to indices); each
    /// gets a [`SinewJoint`]. Their parents must be the skeleton's parents.
    Existing(Vec<Entity>),
}

/// What Sinew produces for a character.
#[derive(Clone, Debug, PartialEq)]
pub enum SinewOutput {
    /// Sinew's local pose into joint entities' `Transform`s (Bevy skins on its GPU path).
    Joints(JointSource),
    /// Sinew's deformer chain into one [`Mesh`] asset per model mesh (child entities with
    /// `Mesh3d` and [`SinewBounds`]), skinned with this method.
    DeformedMesh(SkinMethod),
    /// Animation only (pose, palettes; read Sinew's components yourself).
    PoseOnly,
}

/// A Sinew character on a Bevy entity: spawn it with a `Transform` and the plugin builds the
/// character as soon as the model is loaded (the entity then gets Sinew's components:
/// [`AnimationPlayer`](sinew_ecs::AnimationPlayer), poses, palettes, and the outputs).
#[derive(Component, Clone, Debug)]
#[require(Transform)]
pub struct SinewCharacter {
    /// The model.
    pub model: Handle<SinewModel>,
    /// First clip.
    pub clip: StartClip,
    /// Start time in the clip, seconds (phase).
    pub time: f32,
    /// Playback speed.
    pub speed: f32,
    /// Output mode.
    pub output: SinewOutput,
    /// Update-rate LOD.
    pub update_rate: UpdateRate,
}

impl SinewCharacter {
    /// A character of `model` playing its first clip (the rest pose if it has none) from 0 at
    /// speed 1, writing spawned joint entities.
    pub fn new(model: Handle<SinewModel>) -> Self {
        Self {
            model,
            clip: StartClip::Index(0),
            time: 0.0,
            speed: 1.0,
            output: SinewOutput::Joints(JointSource::Spawn),
            update_rate: UpdateRate::default(),
        }
    }

    /// Starts with the clip named `name`.
    pub fn with_clip_named(mut self, name: impl Into<Cow<'static, str>>) -> Self {
        self.clip = StartClip::Named(name.into());
        self
    }

    /// Starts with clip `index`.
    pub fn with_clip(mut self, index: usize) -> Self {
        self.clip = StartClip::Index(index);
        self
    }

    /// Starts at `time` seconds into the clip, at `speed`.
    pub fn with_time_speed(mut self, time: f32, speed: f32) -> Self {
        self.time = time;
        self.speed = speed;
        self
    }

    /// Sets the output mode.
    pub fn with_output(mut self, output: SinewOutput) -> Self {
        self.output = output;
        self
    }
}

/// A joint entity driven by Sinew: its character and its index in the character's skeleton.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct SinewJoint {
    /// The character entity.
    pub character: Entity,
    /// Joint index in Sinew's skeleton order.
    pub index: u16,
}

/// The joint entities of a joints-mode character, in Sinew's skeleton order.
#[derive(Component, Clone, Debug, Default)]
pub struct SinewJoints(pub Vec<Entity>);

/// Marker of a joint entity spawned by [`JointSource::SpawnGlobal`]: its `GlobalTransform` is
/// written by the plugin after transform propagation; it has no `Transform`.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct SinewGlobalJoint;

/// Why a character could not be built (the entity keeps this component and is not animated;
/// the error is also logged).
#[derive(Component, Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SinewCharacterError(pub String);

/// Marks a character built from a model (its id), with the entities the plugin spawned for it.
#[derive(Component, Debug)]
pub(crate) struct SinewBuilt {
    model: AssetId<SinewModel>,
    /// Mesh and joint entities spawned for it (despawned on rebuild).
    owned: Vec<Entity>,
    /// Existing joint entities that got a [`SinewJoint`] (it is removed on rebuild).
    bound: Vec<Entity>,
}

/// Ids for Sinew characters, in build order.
#[derive(Resource, Default)]
pub(crate) struct NextCharacterId(u64);

/// Prepare: builds every character whose model has loaded and that is not built yet (new, or
/// its model was reloaded). Exclusive: spawning outputs and inserting state is structural. The
/// query is the system's own (kept between frames), so a frame with nothing to build costs a
/// look at the archetypes that have unbuilt characters, and allocates nothing.
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn build_characters(
    world: &mut World,
    unbuilt: &mut QueryState<(Entity, &SinewCharacter), Without<SinewBuilt>>,
) {
    if unbuilt.iter(world).next().is_none() {
        return;
    }
    let pending: Vec<(Entity, SinewCharacter)> =
        unbuilt.iter(world).map(|(e, c)| (e, c.clone())).collect();
    let _span = tracing::debug_span!("sinew_bevy::build_characters", n = pending.len()).entered();
    for (e, c) in pending {
        let Some(model) = world
            .resource::<Assets<SinewModel>>()
            .get(&c.model)
            .map(|m| m.model.clone())
        else {
            continue;
        };
        let (owned, bound) = match build(world, e, &c, &model) {
            Ok(v) => {
                world.entity_mut(e).remove::<SinewCharacterError>();
                v
            }
            Err(msg) => {
                tracing::error!(entity = ?e, model = model.name, error = %msg, "Sinew character not built");
                world.entity_mut(e).insert(SinewCharacterError(msg));
                (Vec::new(), Vec::new())
            }
        };
        world.entity_mut(e).insert(SinewBuilt {
            model: c.model.id(),
            owned,
            bound,
        });
    }
}

/// Builds one character on `e`: Sinew's state and mesh entities (by
/// [`sinew_ecs::insert_character`]), then the output mode's entities and assets.
fn build(
    world: &mut World,
    e: Entity,
    c: &SinewCharacter,
    model: &std::sync::Arc<sinew_ecs::CharacterModel>,
) -> Result<(Vec<Entity>, Vec<Entity>), String> {
    let clip = match &c.clip {
        StartClip::Rest => None,
        // The default first clip of a model without clips: the rest pose.
        StartClip::Index(0) if model.clips.is_empty() => None,
        StartClip::Index(i) => Some(*i),
        StartClip::Named(n) => Some(model.clip_index(n).ok_or_else(|| {
            format!(
                "model {} has no clip named {n:?} (clips: {:?})",
                model.name,
                model.clips.iter().map(|c| c.name()).collect::<Vec<_>>()
            )
        })?),
    };
    if let SinewOutput::Joints(JointSource::Existing(joints)) = &c.output
        && joints.len() != model.joint_count()
    {
        return Err(format!(
            "model {} has {} joints but {} joint entities were given",
            model.name,
            model.joint_count(),
            joints.len()
        ));
    }
    if matches!(c.output, SinewOutput::DeformedMesh(_))
        && !world.contains_resource::<Assets<Mesh>>()
    {
        return Err(
            "deformed-mesh mode needs Assets<Mesh> (bevy_render's MeshPlugin, or \
             app.init_asset::<Mesh>() in a headless app)"
                .into(),
        );
    }
    let placement = world
        .get::<Transform>(e)
        .map_or(glam::Affine3A::IDENTITY, Transform::compute_affine);
    let meshes = match c.output {
        SinewOutput::DeformedMesh(method) => MeshMode::Cpu(method),
        _ => MeshMode::None,
    };
    let id = {
        let mut next = world.resource_mut::<NextCharacterId>();
        next.0 += 1;
        next.0 - 1
    };
    let params = SpawnParams {
        clip,
        time: c.time,
        speed: c.speed,
        transform: placement,
        update_rate: c.update_rate,
        meshes,
    };
    sinew_ecs::insert_character(world, e, model, id, &params).map_err(|err| err.to_string())?;
    let mut owned = world
        .get::<CharacterMeshes>(e)
        .map(|m| m.0.clone())
        .unwrap_or_default();
    let mut bound = Vec::new();
    match &c.output {
        SinewOutput::DeformedMesh(_) => {
            for (i, &m) in owned.iter().enumerate() {
                let asset = &model.meshes[i];
                let mesh = mesh_from_asset(asset);
                let handle = world.resource_mut::<Assets<Mesh>>().add(mesh);
                world.entity_mut(m).insert((
                    bevy_mesh::Mesh3d(handle),
                    SinewBounds(asset.rest_bounds),
                    Name::new(asset.name.clone()),
                    Transform::IDENTITY,
                    ChildOf(e),
                ));
            }
        }
        SinewOutput::Joints(source) => {
            let skeleton = &model.skeleton;
            let rest = skeleton.rest();
            let joints: Vec<Entity> = match source {
                JointSource::Spawn => {
                    let mut out: Vec<Entity> = Vec::with_capacity(skeleton.len());
                    for j in 0..skeleton.len() {
                        // Parents come first in Sinew's skeleton order.
                        let parent = skeleton.parent(j).map_or(e, |p| out[p]);
                        let t = Transform {
                            translation: rest.translations[j],
                            rotation: rest.rotations[j],
                            scale: rest.scales[j],
                        };
                        let je = world
                            .spawn((
                                Name::new(skeleton.names()[j].clone()),
                                t,
                                SinewJoint {
                                    character: e,
                                    index: j as u16,
                                },
                                ChildOf(parent),
                            ))
                            .id();
                        out.push(je);
                    }
                    owned.extend_from_slice(&out);
                    out
                }
                JointSource::SpawnGlobal => {
                    let mut out: Vec<Entity> = Vec::with_capacity(skeleton.len());
                    for j in 0..skeleton.len() {
                        // Written (placement × model pose) after this frame's propagation.
                        let je = world
                            .spawn((
                                Name::new(skeleton.names()[j].clone()),
                                GlobalTransform::IDENTITY,
                                SinewJoint {
                                    character: e,
                                    index: j as u16,
                                },
                                SinewGlobalJoint,
                            ))
                            .id();
                        out.push(je);
                    }
                    owned.extend_from_slice(&out);
                    out
                }
                JointSource::Existing(list) => {
                    for (j, &je) in list.iter().enumerate() {
                        let Ok(mut ent) = world.get_entity_mut(je) else {
                            return Err(format!("joint entity {j} ({je:?}) does not exist"));
                        };
                        ent.insert(SinewJoint {
                            character: e,
                            index: j as u16,
                        });
                    }
                    bound.extend_from_slice(list);
                    list.clone()
                }
            };
            world.entity_mut(e).insert(SinewJoints(joints));
        }
        SinewOutput::PoseOnly => {}
    }
    Ok((owned, bound))
}

/// PreUpdate: characters whose model was modified (hot reload, or replaced in `Assets`) are
/// unbuilt: their spawned entities despawned, their bound joints released, so Prepare builds
/// them again from the new model.
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn reload_characters(
    mut events: MessageReader<AssetEvent<SinewModel>>,
    built: Query<(Entity, &SinewBuilt)>,
    mut commands: Commands,
) {
    let _span = tracing::trace_span!("sinew_bevy::reload_characters").entered();
    let mut changed: Vec<AssetId<SinewModel>> = Vec::new();
    for ev in events.read() {
        if let AssetEvent::Modified { id } = ev {
            changed.push(*id);
        }
    }
    if changed.is_empty() {
        return;
    }
    for (e, b) in &built {
        if !changed.contains(&b.model) {
            continue;
        }
        tracing::info!(entity = ?e, "Sinew model reloaded; rebuilding the character");
        for &o in &b.owned {
            commands.entity(o).try_despawn();
        }
        for &j in &b.bound {
            commands.entity(j).try_remove::<SinewJoint>();
        }
        commands
            .entity(e)
            .remove::<(SinewBuilt, SinewJoints, CharacterMeshes)>();
    }
}
