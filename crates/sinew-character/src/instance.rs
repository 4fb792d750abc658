//! One character without an ECS: its player, layer buffers, pose, palettes and the deformer
//! chain of each of its meshes, advanced by the same per-character stages the ECS systems run
//! ([`crate::state`]) — what a C caller, Python, `sinew bake` or an embedding engine drives.

use std::sync::Arc;

use sinew_anim::{FiredEvent, LocalPose, RootMotion};
use sinew_deform::skin::SkinMethod;
use sinew_math::SkinPalette;

use crate::chain::{DeformContext, DeformerError, DeformerStack, Streams};
use crate::error::CharacterError;
use crate::ik::CharacterIk;
use crate::model::{Aabb, CharacterModel, MeshAsset};
use crate::player::AnimationPlayer;
use crate::state::{self, CharacterState, EvalSettings};

/// How a character starts (see [`CharacterInstance::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlayParams {
    /// Clip to play (index into the model's clips); `None` holds the rest pose.
    pub clip: Option<usize>,
    /// Start time in the clip (phase).
    pub time: f32,
    /// Playback speed.
    pub speed: f32,
    /// How its meshes are deformed: `None` evaluates the animation only (up to palettes).
    pub meshes: Option<SkinMethod>,
}

impl Default for PlayParams {
    fn default() -> Self {
        Self {
            clip: Some(0),
            time: 0.0,
            speed: 1.0,
            meshes: Some(SkinMethod::Lbs),
        }
    }
}

impl PlayParams {
    /// Playing `clip` (or holding the rest pose for `None`) from time 0 at speed 1, meshes
    /// skinned with LBS.
    pub fn playing(clip: Option<usize>) -> Self {
        Self {
            clip,
            ..Self::default()
        }
    }
}

/// One mesh of an instance: its chain and its deformed streams.
pub struct MeshInstance {
    /// The shared mesh.
    pub mesh: Arc<MeshAsset>,
    /// Its deformer chain (add lattice, warp or custom stages here).
    pub stack: DeformerStack,
    /// The deformed streams (model space of the character).
    pub streams: Streams,
    /// Bounds of the deformed positions (after the first [`CharacterInstance::deform`]).
    pub bounds: Option<Aabb>,
}

/// A character instance (see the module docs). Per frame: [`advance`](Self::advance) the
/// clocks, [`evaluate`](Self::evaluate) pose and palettes, [`deform`](Self::deform) the
/// meshes — or [`step`](Self::step) for all three. Buffers are sized at creation; frames
/// allocate nothing.
pub struct CharacterInstance {
    model: Arc<CharacterModel>,
    id: u64,
    state: CharacterState,
    meshes: Vec<MeshInstance>,
    settings: EvalSettings,
    full_palettes: bool,
    time: f64,
    ik: Option<CharacterIk>,
}

impl CharacterInstance {
    /// A character of `model` started as `params` says; `id` names it in messages.
    ///
    /// # Errors
    /// [`CharacterError::ClipIndex`] for a clip the model does not have.
    pub fn new(
        model: &Arc<CharacterModel>,
        id: u64,
        params: &PlayParams,
    ) -> Result<Self, CharacterError> {
        let whole = params.meshes.is_some_and(SkinMethod::needs_dual_quats);
        let state = CharacterState::new(model, params.clip, params.time, params.speed, whole)?;
        let meshes = match params.meshes {
            None => Vec::new(),
            Some(method) => model
                .meshes
                .iter()
                .map(|m| MeshInstance {
                    mesh: m.clone(),
                    stack: DeformerStack::for_mesh(m, method),
                    streams: Streams::default(),
                    bounds: None,
                })
                .collect(),
        };
        Ok(Self {
            model: model.clone(),
            id,
            state,
            meshes,
            settings: EvalSettings::default(),
            full_palettes: false,
            time: 0.0,
            ik: None,
        })
    }

    /// The shared model.
    pub fn model(&self) -> &Arc<CharacterModel> {
        &self.model
    }

    /// The player (clip, time, speed, fades).
    pub fn player(&self) -> &AnimationPlayer {
        &self.state.player
    }

    /// The player, to control it (play, cross-fade, speed, seek, root motion).
    pub fn player_mut(&mut self) -> &mut AnimationPlayer {
        &mut self.state.player
    }

    /// Sampling and blending settings.
    pub fn settings_mut(&mut self) -> &mut EvalSettings {
        &mut self.settings
    }

    /// Always computes whole palettes (dual quaternions and stretches too), for a host that
    /// reads [`palettes`](Self::palettes) itself.
    pub fn set_full_palettes(&mut self, on: bool) {
        self.full_palettes = on;
    }

    /// Time advanced so far, seconds.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Advances the clocks by `dt` seconds and returns the events crossed (clip index, event),
    /// in order.
    pub fn advance(&mut self, dt: f64) -> impl ExactSizeIterator<Item = (usize, &FiredEvent)> {
        self.advance_clocks(dt);
        self.state.player.fired()
    }

    fn advance_clocks(&mut self, dt: f64) {
        self.time += dt;
        self.state.player.advance(dt);
    }

    /// The root motion accumulated since the last call (see
    /// [`AnimationPlayer::set_root_motion`]).
    pub fn take_root_motion(&mut self) -> RootMotion {
        self.state.player.take_root_motion()
    }

    /// Whether this frame computes whole palettes.
    fn wants_full_palettes(&self) -> bool {
        self.full_palettes || self.meshes.iter().any(|m| m.stack.needs_full_palette())
    }

    /// Samples, blends, computes model matrices and palettes at the clocks' current times.
    pub fn evaluate(&mut self) {
        let full = self.wants_full_palettes();
        let s = &mut self.state;
        state::evaluate(
            &self.model,
            self.id,
            &mut s.player,
            &mut s.layers,
            &mut s.pose,
            &mut s.model_pose,
            (full, &mut s.palettes),
            self.settings,
        );
        // IK after Blend and local → model; the palettes again from the corrected matrices.
        if let Some(ik) = &mut self.ik {
            crate::ik::apply(&self.model, self.id, ik, &mut s.pose, &mut s.model_pose);
            state::palettes(&self.model, self.id, &s.model_pose, full, &mut s.palettes);
        }
    }

    /// Sets (or with `None` removes) the IK stage run by [`CharacterInstance::evaluate`].
    pub fn set_ik(&mut self, ik: Option<CharacterIk>) {
        self.ik = ik;
    }

    /// The IK stage, to move targets between frames.
    pub fn ik_mut(&mut self) -> Option<&mut CharacterIk> {
        self.ik.as_mut()
    }

    /// Runs every mesh's chain over the current pose and palettes.
    ///
    /// # Errors
    /// The first failing stage, naming the mesh ([`CharacterError::Deform`]); the other meshes
    /// are still deformed.
    pub fn deform(&mut self) -> Result<(), CharacterError> {
        let s = &self.state;
        let mut first: Option<CharacterError> = None;
        for m in &mut self.meshes {
            let palette = m.mesh.skin.as_ref().and_then(|(i, _)| s.palettes.0.get(*i));
            let ctx = DeformContext {
                mesh: &m.mesh,
                model_pose: &s.model_pose.0,
                palette,
                morph_weights: &s.pose.0.morph_weights,
                time: self.time,
            };
            match m.stack.run(&ctx, &mut m.streams) {
                Ok(()) => m.bounds = Some(Aabb::from_points(&m.streams.positions)),
                Err(e) => {
                    if first.is_none() {
                        first = Some(deform_error(&m.mesh, e));
                    }
                }
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// [`advance`](Self::advance) by `dt`, [`evaluate`](Self::evaluate) and
    /// [`deform`](Self::deform).
    ///
    /// # Errors
    /// As [`deform`](Self::deform).
    pub fn step(&mut self, dt: f64) -> Result<(), CharacterError> {
        self.advance_clocks(dt);
        self.evaluate();
        self.deform()
    }

    /// The blended local pose.
    pub fn pose(&self) -> &LocalPose {
        &self.state.pose.0
    }

    /// Model-space joint matrices.
    pub fn model_pose(&self) -> &[glam::Affine3A] {
        &self.state.model_pose.0
    }

    /// Palettes, one per skin (see [`crate::SkinPalettes`] for which parts are current).
    pub fn palettes(&self) -> &[SkinPalette] {
        &self.state.palettes.0
    }

    /// The meshes, in the model's order.
    pub fn meshes(&self) -> &[MeshInstance] {
        &self.meshes
    }

    /// The meshes, to change their chains (add stages, switch the skinning method).
    pub fn meshes_mut(&mut self) -> &mut [MeshInstance] {
        &mut self.meshes
    }

    /// Switches every mesh's skinning stages to `method`.
    pub fn set_skin_method(&mut self, method: SkinMethod) {
        for m in &mut self.meshes {
            m.stack.set_skin_method(method);
        }
    }
}

fn deform_error(mesh: &MeshAsset, e: DeformerError) -> CharacterError {
    CharacterError::Deform {
        mesh: mesh.name.clone(),
        error: e.to_string(),
    }
}
