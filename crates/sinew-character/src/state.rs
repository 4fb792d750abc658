//! A character's per-instance animation state (layer poses, blended pose, model matrices,
//! palettes) and the per-character stages that advance it: sample → blend → local→model →
//! palette. These functions are the only place a character is evaluated; the ECS systems call
//! them per character (in parallel over characters), the [`CharacterInstance`] calls them for
//! its one character, so both give bit-identical results.
//!
//! [`CharacterInstance`]: crate::CharacterInstance

use std::sync::Arc;

use glam::Affine3A;
use sinew_anim::{Layer, LocalPose, PaletteParts, RotationMode};
use sinew_math::SkinPalette;

use crate::error::CharacterError;
use crate::model::CharacterModel;
use crate::player::AnimationPlayer;

/// The clip poses sampled this frame, one per active player layer (Sample writes, Blend reads).
/// The ECS's fused path samples into a per-thread scratch instead and leaves a character's own
/// layers empty.
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
#[derive(Debug, Default)]
pub struct SampledLayers {
    /// One pose per layer; only the first `active` are meaningful this frame.
    pub poses: Vec<LocalPose>,
    /// Blend weight of each pose.
    pub weights: Vec<f32>,
    /// Number of layers sampled this frame.
    pub active: usize,
}

/// The character's blended local pose (Blend writes).
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
#[derive(Debug, Default)]
pub struct CharacterPose(pub LocalPose);

/// Model-space joint matrices (Pose writes).
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
#[derive(Debug, Default)]
pub struct ModelPose(pub Vec<Affine3A>);

/// One skinning palette per skin of the model (Palette writes). Its dual quaternions and
/// stretches are computed only on frames that ask for whole palettes (a mesh skins with DQS,
/// runs a custom deformer or an external backend, or the host asked for them); otherwise they
/// are empty and only the matrices (what LBS reads) are current.
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
#[derive(Debug, Default)]
pub struct SkinPalettes(pub Vec<SkinPalette>);

/// How characters are evaluated (the ECS keeps these in its settings resource).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalSettings {
    /// Rotation interpolation used when sampling.
    pub rotation_mode: RotationMode,
    /// `sinew_anim::blend` threshold below which the rest pose fills in.
    pub blend_threshold: f32,
}

impl Default for EvalSettings {
    fn default() -> Self {
        Self {
            rotation_mode: RotationMode::Slerp,
            blend_threshold: sinew_anim::DEFAULT_BLEND_THRESHOLD,
        }
    }
}

/// A new character's state: its player, empty layer poses, the rest pose and its model
/// matrices, and palettes (whole when `whole_palettes`, else matrices only; see
/// [`SkinPalettes`]).
#[derive(Debug)]
pub struct CharacterState {
    /// The player.
    pub player: AnimationPlayer,
    /// Layer poses (empty until first sampled into).
    pub layers: SampledLayers,
    /// Blended local pose.
    pub pose: CharacterPose,
    /// Model-space matrices.
    pub model_pose: ModelPose,
    /// Palettes, one per skin.
    pub palettes: SkinPalettes,
}

impl CharacterState {
    /// The state of a character of `model` playing `clip` from `time` at `speed` (the rest
    /// pose for `None`).
    ///
    /// # Errors
    /// [`CharacterError::ClipIndex`] for a clip the model does not have.
    pub fn new(
        model: &Arc<CharacterModel>,
        clip: Option<usize>,
        time: f32,
        speed: f32,
        whole_palettes: bool,
    ) -> Result<Self, CharacterError> {
        if let Some(c) = clip
            && c >= model.clips.len()
        {
            return Err(CharacterError::ClipIndex {
                model: model.name.clone(),
                clip: c,
                clips: model.clips.len(),
            });
        }
        let skel = &model.skeleton;
        let mut rest = LocalPose::rest(skel, model.morph_count);
        let n = model.rest_morph_weights.len();
        rest.morph_weights[..n].copy_from_slice(&model.rest_morph_weights);
        let mut player = AnimationPlayer::new(model.clips.clone(), clip, time);
        player.set_speed(speed);
        let mut model_pose = vec![Affine3A::IDENTITY; skel.len()];
        if let Err(e) = sinew_anim::local_to_model(skel, &rest, None, &mut model_pose) {
            tracing::warn!(model = model.name, error = %e, "rest pose could not be evaluated; identity used");
        }
        let palettes = model
            .skins
            .iter()
            .map(|s| {
                if whole_palettes {
                    SkinPalette::with_len(s.len())
                } else {
                    SkinPalette::matrices_only(s.len())
                }
            })
            .collect();
        Ok(Self {
            player,
            layers: SampledLayers::default(),
            pose: CharacterPose(rest),
            model_pose: ModelPose(model_pose),
            palettes: SkinPalettes(palettes),
        })
    }
}

/// Sample: each of the player's layers (current clip, then the clip fading out) at its time
/// into `layers`, root held where the player extracts root motion. A layer that fails to
/// sample is skipped with a warning naming character `id` and the clip.
pub fn sample(
    model: &CharacterModel,
    id: u64,
    player: &mut AnimationPlayer,
    layers: &mut SampledLayers,
    mode: RotationMode,
) {
    layers.active = 0;
    let (clock, clip_layers) = player.layers_mut();
    let Some(clock) = clock else { return };
    for layer in clip_layers.into_iter().flatten() {
        let i = layers.active;
        if layers.poses.len() <= i {
            layers
                .poses
                .push(LocalPose::rest(&model.skeleton, model.morph_count));
            layers.weights.push(0.0);
        }
        let pose = &mut layers.poses[i];
        fit_pose(pose, model.skeleton.len(), model.morph_count);
        match sinew_anim::sample(
            layer.clip,
            &model.skeleton,
            layer.context,
            layer.time,
            mode,
            pose,
        ) {
            Ok(()) => {
                clock.hold_root(layer.clip, pose);
                layers.weights[i] = layer.weight;
                layers.active += 1;
            }
            Err(e) => {
                tracing::warn!(character = id, clip = layer.clip.name(), error = %e, "sampling failed; layer skipped")
            }
        }
    }
}

/// Sizes a layer pose for a model (a no-op for a character's own layers; a scratch reused
/// across models grows only past the largest model seen). Sampling overwrites every value.
fn fit_pose(pose: &mut LocalPose, joints: usize, morphs: usize) {
    if pose.translations.len() != joints {
        pose.translations.resize(joints, glam::Vec3::ZERO);
        pose.rotations.resize(joints, glam::Quat::IDENTITY);
        pose.scales.resize(joints, glam::Vec3::ONE);
    }
    if pose.morph_weights.len() != morphs {
        pose.morph_weights.resize(morphs, 0.0);
    }
}

/// Blend: the sampled layers into the character's pose (kept as is when none was sampled).
pub fn blend(
    model: &CharacterModel,
    id: u64,
    layers: &SampledLayers,
    threshold: f32,
    pose: &mut CharacterPose,
) {
    if layers.active == 0 {
        return;
    }
    let p = &layers.poses;
    let w = &layers.weights;
    let result = match layers.active {
        1 => sinew_anim::blend(
            &model.skeleton,
            &[Layer::new(&p[0], w[0])],
            threshold,
            &mut pose.0,
        ),
        _ => sinew_anim::blend(
            &model.skeleton,
            &[Layer::new(&p[0], w[0]), Layer::new(&p[1], w[1])],
            threshold,
            &mut pose.0,
        ),
    };
    if let Err(e) = result {
        tracing::warn!(character = id, error = %e, "blend failed; pose kept");
    }
}

/// Pose: local → model matrices.
pub fn model_pose(model: &CharacterModel, id: u64, pose: &CharacterPose, out: &mut ModelPose) {
    if let Err(e) = sinew_anim::local_to_model(&model.skeleton, &pose.0, None, &mut out.0) {
        tracing::warn!(character = id, error = %e, "local_to_model failed; model pose kept");
    }
}

/// Palette: one palette per skin, whole when `full`, else matrices only.
pub fn palettes(
    model: &CharacterModel,
    id: u64,
    model_pose: &ModelPose,
    full: bool,
    out: &mut SkinPalettes,
) {
    let parts = if full {
        PaletteParts::All
    } else {
        PaletteParts::Matrices
    };
    for (skin, palette) in model.skins.iter().zip(out.0.iter_mut()) {
        if let Err(e) = sinew_anim::compute_palette_parts(skin, &model_pose.0, parts, palette) {
            tracing::warn!(character = id, error = %e, "palette failed; previous palette kept");
        }
    }
}

/// Sample, blend, local → model and palettes of one character in a row (its arrays stay in
/// cache), sampling into `scratch` (any layer buffer; the ECS passes a per-thread one).
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    model: &CharacterModel,
    id: u64,
    player: &mut AnimationPlayer,
    scratch: &mut SampledLayers,
    pose: &mut CharacterPose,
    model_matrices: &mut ModelPose,
    (full, out): (bool, &mut SkinPalettes),
    settings: EvalSettings,
) {
    evaluate_pose(model, id, player, scratch, pose, model_matrices, settings);
    palettes(model, id, model_matrices, full, out);
}

/// [`evaluate`] without the palettes: sample, blend and local → model, for a character whose
/// palettes nothing reads this frame (no skinned mesh: joints-only output).
pub fn evaluate_pose(
    model: &CharacterModel,
    id: u64,
    player: &mut AnimationPlayer,
    scratch: &mut SampledLayers,
    pose: &mut CharacterPose,
    model_matrices: &mut ModelPose,
    settings: EvalSettings,
) {
    sample(model, id, player, scratch, settings.rotation_mode);
    blend(model, id, scratch, settings.blend_threshold, pose);
    model_pose(model, id, pose, model_matrices);
}
