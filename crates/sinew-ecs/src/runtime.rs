//! The headless driver: owns a `World` and a `Schedule` with Sinew installed, steps them with a
//! fixed time step, spawns characters and reads results back.

use std::sync::Arc;
use std::time::{Duration, Instant};

use bevy_ecs::message::MessageCursor;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::SingleThreadedExecutor;
use glam::Affine3A;
use sinew_anim::LocalPose;
use sinew_character::{
    AnimationPlayer, CharacterModel, CharacterPose, CharacterState, DeformerStack, ModelPose,
    SkinPalettes,
};
use sinew_deform::skin::SkinMethod;
use sinew_math::SkinPalette;

use crate::components::*;
use crate::playback::{AnimationEvent, PlayerCommand};
use crate::{EcsError, SinewSet, install};

/// Stage names in order (the [`SinewSet`]s).
pub const STAGES: [&str; 8] = [
    "advance", "sample", "blend", "pose", "palette", "deform", "bounds", "extract",
];

/// Wall time of each stage in the last frame run by a [`Runtime`].
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes(pub [Duration; 8]);

impl StageTimes {
    /// Sum over stages.
    pub fn total(&self) -> Duration {
        self.0.iter().sum()
    }
}

/// Start instant of the stage being timed.
#[derive(Resource, Clone, Copy, Debug)]
struct StageClock(Option<Instant>);

/// Records the end of stage `I - 1` and the start of stage `I` (I = 8: end of frame).
fn stamp<const I: usize>(mut clock: ResMut<StageClock>, mut times: ResMut<StageTimes>) {
    let now = Instant::now();
    if I > 0
        && let Some(start) = clock.0
    {
        times.0[I - 1] = now - start;
    }
    clock.0 = Some(now);
}

/// How a [`Runtime`] runs.
#[derive(Clone, Copy, Debug)]
pub struct RuntimeConfig {
    /// Fixed step rate, steps per second.
    pub hz: f64,
    /// Threads of the runtime's own [`SinewPool`](crate::SinewPool), the calling thread
    /// included (1 runs every system on the calling thread). Each runtime has its own.
    pub threads: usize,
    /// At most this many fixed steps per [`Runtime::step`] call (the rest of the time is
    /// dropped, so a stall does not snowball).
    pub max_steps_per_call: u32,
    /// [`SinewSettings::fuse_pose_stages`](crate::SinewSettings::fuse_pose_stages) (on by
    /// default here: the stage times then show Sample..Palette under `sample`). Turn it off
    /// to add systems between Sample and Palette.
    pub fuse_pose_stages: bool,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            hz: 60.0,
            threads: 1,
            max_steps_per_call: 8,
            fuse_pose_stages: true,
        }
    }
}

/// Whether and how a character's meshes are spawned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshMode {
    /// No mesh entities (animation only, up to the palettes).
    None,
    /// One mesh entity per model mesh, deformed on the CPU by its default chain
    /// ([`DeformerStack::for_mesh`]: morph targets when the mesh has them, then skinning with
    /// this method or rigid placement by its joint).
    Cpu(SkinMethod),
}

/// How to spawn a character.
#[derive(Clone, Copy, Debug)]
pub struct SpawnParams {
    /// Clip to play (index into the model's clips); `None` holds the rest pose.
    pub clip: Option<usize>,
    /// Start time in the clip (phase).
    pub time: f32,
    /// Playback speed.
    pub speed: f32,
    /// World placement.
    pub transform: Affine3A,
    /// Update-rate LOD.
    pub update_rate: UpdateRate,
    /// Mesh entities.
    pub meshes: MeshMode,
}

impl Default for SpawnParams {
    fn default() -> Self {
        Self {
            clip: Some(0),
            time: 0.0,
            speed: 1.0,
            transform: Affine3A::IDENTITY,
            update_rate: UpdateRate::default(),
            meshes: MeshMode::Cpu(SkinMethod::Lbs),
        }
    }
}

/// The mesh entities spawned for a character (so it can be despawned with them).
#[derive(Component, Clone, Debug, Default)]
pub struct CharacterMeshes(pub Vec<Entity>);

/// Spawns a character of `model` (and its mesh entities) into any world where Sinew is
/// installed; all its buffers are sized here, so frames allocate nothing (except once, for the
/// dual quaternions, when a mesh spawned with LBS switches to DQS). `id` orders the
/// character in hashes and results.
///
/// # Errors
/// [`EcsError::ClipIndex`] for a clip the model does not have.
pub fn spawn_character(
    world: &mut World,
    model: &Arc<CharacterModel>,
    id: u64,
    p: &SpawnParams,
) -> Result<Entity, EcsError> {
    let ch = world.spawn_empty().id();
    match insert_character(world, ch, model, id, p) {
        Ok(()) => Ok(ch),
        Err(e) => {
            world.despawn(ch);
            Err(e)
        }
    }
}

/// [`spawn_character`] onto an existing entity (a host's own entity, e.g. a Bevy entity
/// with its `Transform`): inserts the character's components there (replacing any it had) and
/// spawns its mesh entities, listed in its [`CharacterMeshes`]. Mesh entities it had before
/// are not despawned: the caller does that.
///
/// # Errors
/// [`EcsError::ClipIndex`] for a clip the model does not have (nothing is inserted then).
pub fn insert_character(
    world: &mut World,
    ch: Entity,
    model: &Arc<CharacterModel>,
    id: u64,
    p: &SpawnParams,
) -> Result<(), EcsError> {
    // Dual quaternions and stretches only where a DQS mesh will read them from the first
    // frame (a later switch to DQS allocates them once): a crowd without meshes keeps its
    // palettes to the matrices, contiguous with the rest of its state. The layer poses stay
    // empty until the unfused path first samples into them (the fused path never does).
    let whole = matches!(p.meshes, MeshMode::Cpu(m) if m.needs_dual_quats());
    let CharacterState {
        player,
        layers,
        pose,
        model_pose,
        palettes,
    } = CharacterState::new(model, p.clip, p.time, p.speed, whole)?;
    world.entity_mut(ch).insert((
        Character {
            model: model.clone(),
            id,
        },
        player,
        layers,
        pose,
        model_pose,
        palettes,
        FrameState::default(),
        p.update_rate,
        CharacterTransform(p.transform),
    ));
    let mut meshes = Vec::new();
    if let MeshMode::Cpu(method) = p.meshes {
        for mesh in &model.meshes {
            let e = world
                .spawn((
                    CharacterMesh {
                        character: ch,
                        mesh: mesh.clone(),
                    },
                    DeformerStack::for_mesh(mesh, method),
                    DeformedMesh::default(),
                ))
                .id();
            meshes.push(e);
        }
    }
    world.entity_mut(ch).insert(CharacterMeshes(meshes));
    Ok(())
}

/// A headless Sinew world: owns the `World` and the `Schedule`, runs fixed steps.
pub struct Runtime {
    world: World,
    schedule: Schedule,
    step: f64,
    accumulator: f64,
    max_steps: u32,
    next_id: u64,
    threads: usize,
    cursor: MessageCursor<AnimationEvent>,
    events: Vec<AnimationEvent>,
}

impl Runtime {
    /// A runtime with Sinew installed, its stages timed (see [`Runtime::stage_times`]).
    ///
    /// # Errors
    /// [`EcsError::Config`] for a non-positive or non-finite rate, or zero threads.
    pub fn new(config: RuntimeConfig) -> Result<Self, EcsError> {
        if !(config.hz.is_finite() && config.hz > 0.0) {
            return Err(EcsError::Config(format!(
                "step rate must be positive, got {} Hz",
                config.hz
            )));
        }
        if config.threads == 0 {
            return Err(EcsError::Config("thread count must be at least 1".into()));
        }
        let mut world = World::new();
        let threads = config.threads;
        world.insert_resource(crate::SinewPool::new(threads));
        let mut schedule = Schedule::default();
        schedule.set_executor(SingleThreadedExecutor::default());
        install(&mut world, &mut schedule);
        world
            .resource_mut::<crate::SinewSettings>()
            .fuse_pose_stages = config.fuse_pose_stages;
        world.init_resource::<StageTimes>();
        world.insert_resource(StageClock(None));
        schedule.add_systems(stamp::<0>.before(SinewSet::Advance));
        schedule.add_systems(stamp::<1>.after(SinewSet::Advance).before(SinewSet::Sample));
        schedule.add_systems(stamp::<2>.after(SinewSet::Sample).before(SinewSet::Blend));
        schedule.add_systems(stamp::<3>.after(SinewSet::Blend).before(SinewSet::Pose));
        schedule.add_systems(stamp::<4>.after(SinewSet::Pose).before(SinewSet::Palette));
        schedule.add_systems(stamp::<5>.after(SinewSet::Palette).before(SinewSet::Deform));
        schedule.add_systems(stamp::<6>.after(SinewSet::Deform).before(SinewSet::Bounds));
        schedule.add_systems(stamp::<7>.after(SinewSet::Bounds).before(SinewSet::Extract));
        schedule.add_systems(stamp::<8>.after(SinewSet::Extract));
        let step = 1.0 / config.hz;
        world.resource_mut::<SinewClock>().dt = step as f32;
        let cursor = world.resource::<Messages<AnimationEvent>>().get_cursor();
        Ok(Self {
            world,
            schedule,
            step,
            accumulator: 0.0,
            max_steps: config.max_steps_per_call.max(1),
            next_id: 0,
            threads,
            cursor,
            events: Vec::with_capacity(64),
        })
    }

    /// Threads of the runtime's pool (the calling thread included).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The fixed step, seconds.
    pub fn step_seconds(&self) -> f64 {
        self.step
    }

    /// The world (read results, spawn extra entities, add components).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, mutably.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The schedule (add your own systems to the [`SinewSet`]s).
    pub fn schedule_mut(&mut self) -> &mut Schedule {
        &mut self.schedule
    }

    /// Spawns a character (see [`spawn_character`]); ids are given in spawn order.
    ///
    /// # Errors
    /// As [`spawn_character`].
    pub fn spawn(
        &mut self,
        model: &Arc<CharacterModel>,
        params: &SpawnParams,
    ) -> Result<Entity, EcsError> {
        let e = spawn_character(&mut self.world, model, self.next_id, params)?;
        self.next_id += 1;
        Ok(e)
    }

    /// Despawns a character and the mesh entities spawned with it. Returns whether it existed.
    pub fn despawn(&mut self, character: Entity) -> bool {
        let meshes = self
            .world
            .get::<CharacterMeshes>(character)
            .map(|m| m.0.clone())
            .unwrap_or_default();
        for m in meshes {
            self.world.despawn(m);
        }
        self.world.despawn(character)
    }

    /// Adds `dt` seconds of real time and runs as many fixed steps as fit (at most
    /// `max_steps_per_call`). Returns the number of steps run.
    pub fn step(&mut self, dt: f64) -> u32 {
        if dt.is_finite() && dt > 0.0 {
            self.accumulator += dt;
        }
        self.events.clear();
        let mut n = 0;
        while self.accumulator + 1e-9 >= self.step && n < self.max_steps {
            self.accumulator -= self.step;
            self.run_one();
            n += 1;
        }
        if n == self.max_steps && self.accumulator >= self.step {
            self.accumulator %= self.step;
        }
        n
    }

    /// Runs exactly one fixed step.
    pub fn run_frame(&mut self) {
        self.events.clear();
        self.run_one();
    }

    fn run_one(&mut self) {
        let _span = tracing::debug_span!("sinew::frame").entered();
        self.schedule.run(&mut self.world);
        let messages = self.world.resource::<Messages<AnimationEvent>>();
        self.events.extend(self.cursor.read(messages).cloned());
    }

    /// Frames run so far.
    pub fn frame(&self) -> u64 {
        self.world.resource::<SinewClock>().frame
    }

    /// Global time, seconds.
    pub fn time(&self) -> f64 {
        self.world.resource::<SinewClock>().time
    }

    /// Stage wall times of the last frame.
    pub fn stage_times(&self) -> StageTimes {
        *self.world.resource::<StageTimes>()
    }

    /// What the last frame's Extract set listed.
    pub fn extracted(&self) -> &ExtractedFrame {
        self.world.resource::<ExtractedFrame>()
    }

    /// Queues a control command for the next frame's Advance set.
    pub fn command(&mut self, cmd: PlayerCommand) {
        self.world
            .resource_mut::<Messages<PlayerCommand>>()
            .write(cmd);
    }

    /// A character's player, to control it directly.
    pub fn player_mut(&mut self, character: Entity) -> Option<Mut<'_, AnimationPlayer>> {
        self.world.get_mut::<AnimationPlayer>(character)
    }

    /// The animation events fired by the frames of the last [`step`](Self::step) or
    /// [`run_frame`](Self::run_frame) call, in order (systems can read them as messages too).
    pub fn events(&self) -> &[AnimationEvent] {
        &self.events
    }

    /// A character's blended local pose.
    pub fn pose(&self, character: Entity) -> Option<&LocalPose> {
        self.world.get::<CharacterPose>(character).map(|p| &p.0)
    }

    /// A character's model-space joint matrices.
    pub fn model_pose(&self, character: Entity) -> Option<&[Affine3A]> {
        self.world.get::<ModelPose>(character).map(|p| &p.0[..])
    }

    /// A character's palettes (one per skin), as of the last frame Palette ran for it: every
    /// evaluated frame when it has a skinned mesh or [`FullPalettes`](crate::FullPalettes),
    /// never otherwise (see [`FrameState::palette`](crate::FrameState::palette)).
    pub fn palettes(&self, character: Entity) -> Option<&[SkinPalette]> {
        self.world.get::<SkinPalettes>(character).map(|p| &p.0[..])
    }

    /// The mesh entities of a character.
    pub fn meshes(&self, character: Entity) -> &[Entity] {
        self.world
            .get::<CharacterMeshes>(character)
            .map_or(&[], |m| &m.0[..])
    }

    /// A mesh entity's deformed streams and bounds.
    pub fn deformed(&self, mesh: Entity) -> Option<&DeformedMesh> {
        self.world.get::<DeformedMesh>(mesh)
    }

    /// Number of characters.
    pub fn character_count(&mut self) -> usize {
        self.world.query::<&Character>().iter(&self.world).count()
    }

    /// A 64-bit FNV-1a hash of the whole animated state, characters in id order: local poses,
    /// model matrices, palettes (matrices and dual quaternions), clocks, and the deformed
    /// streams of their meshes. Equal hashes mean bit-identical state.
    pub fn state_hash(&mut self) -> u64 {
        let mut q = self.world.query::<(
            &Character,
            &AnimationPlayer,
            &CharacterPose,
            &ModelPose,
            &SkinPalettes,
            &CharacterMeshes,
        )>();
        let mut items: Vec<_> = q.iter(&self.world).collect();
        items.sort_by_key(|i| i.0.id);
        let mut h = Fnv::new();
        for (ch, player, pose, model, palettes, meshes) in items {
            h.u64(ch.id);
            if let Some(c) = player.clip() {
                h.u64(c as u64);
                h.f32s(&[player.time()]);
            }
            h.f32s(bytemuck_f32(&pose.0.translations));
            h.f32s(bytemuck_f32(&pose.0.rotations));
            h.f32s(bytemuck_f32(&pose.0.scales));
            h.f32s(&pose.0.morph_weights);
            for m in &model.0 {
                h.f32s(&m.to_cols_array());
            }
            for p in &palettes.0 {
                for m in &p.matrices {
                    h.f32s(&m.to_cols_array());
                }
                for d in &p.dual_quats {
                    h.f32s(&d.real.to_array());
                    h.f32s(&d.dual.to_array());
                }
            }
            for &m in &meshes.0 {
                if let Some(d) = self.world.get::<DeformedMesh>(m) {
                    h.f32s(bytemuck_f32(&d.streams.positions));
                    h.f32s(bytemuck_f32(&d.streams.normals));
                    h.f32s(bytemuck_f32(&d.streams.tangents));
                }
            }
        }
        h.0
    }
}

/// Views a slice of glam vectors/quaternions as their `f32` components.
fn bytemuck_f32<T: bytemuck::Pod>(v: &[T]) -> &[f32] {
    bytemuck::cast_slice(v)
}

/// FNV-1a, 64 bit.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn u64(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            for b in x.to_bits().to_le_bytes() {
                self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
}
