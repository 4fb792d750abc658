//! Baking a clip at chosen times (feature `gltf`): the clip lookup, the sample times and the
//! frame loop that `sinew bake` and Python's `sinew.bake` share. Each frame is one
//! [`CharacterInstance`] seeked to the time (loop mode clamp), evaluated and deformed — the one
//! evaluation path, nothing re-implemented here.

use std::sync::Arc;

use sinew_anim::LoopMode;
use sinew_deform::skin::SkinMethod;

use crate::error::CharacterError;
use crate::instance::{CharacterInstance, PlayParams};
use crate::model::CharacterModel;

/// Resolves a clip given by name (first match) or index; `None` picks the first clip, or the
/// rest pose (`Ok(None)`) for a model without clips.
///
/// # Errors
/// [`CharacterError::UnknownClip`] naming the model and listing its clips.
pub fn find_clip(
    model: &sinew_gltf::Model,
    clip: Option<&str>,
) -> Result<Option<usize>, CharacterError> {
    let Some(c) = clip else {
        return Ok((!model.animations.is_empty()).then_some(0));
    };
    if let Some(i) = model.animations.iter().position(|a| a.name == c) {
        return Ok(Some(i));
    }
    match c.parse::<usize>() {
        Ok(i) if i < model.animations.len() => Ok(Some(i)),
        _ => Err(CharacterError::UnknownClip {
            model: model.name.clone(),
            clip: c.to_string(),
            clips: model.animations.iter().map(|a| a.name.clone()).collect(),
        }),
    }
}

/// The sample times of a bake: `times` clamped to the clip's range, a grid of `fps` frames per
/// second over the range (ending exactly at its end), or else every key time of the clip.
///
/// # Errors
/// [`CharacterError::Sample`] for a non-finite time (naming its index) or a non-positive fps.
pub fn sample_times(
    model: &sinew_gltf::Model,
    clip: Option<usize>,
    times: Option<&[f32]>,
    fps: Option<f32>,
) -> Result<Vec<f32>, CharacterError> {
    let (start, end, keys) = match clip.and_then(|c| model.animations.get(c)) {
        Some(a) => (a.start, a.end, a.key_times()),
        None => (0.0, 0.0, vec![0.0]),
    };
    if let Some(t) = times {
        if let Some((i, bad)) = t.iter().enumerate().find(|(_, t)| !t.is_finite()) {
            return Err(CharacterError::Sample(format!(
                "time {i} is {bad}, not a finite number"
            )));
        }
        return Ok(t.iter().map(|&t| t.clamp(start, end)).collect());
    }
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0) {
            return Err(CharacterError::Sample(format!(
                "fps must be positive, got {f}"
            )));
        }
        let n = ((end - start) * f).floor() as usize;
        let mut v: Vec<f32> = (0..=n).map(|i| start + i as f32 / f).collect();
        if v.last().is_some_and(|&l| l < end - 1e-6) {
            v.push(end);
        }
        return Ok(v);
    }
    Ok(if keys.is_empty() { vec![start] } else { keys })
}

/// Plays `clip` (or the rest pose) on a new instance of `model` with meshes skinned by
/// `method`, and for each time in `times` seeks to it (absolute clip time, clamped, not
/// wrapped), evaluates and deforms, then calls `frame(index, &instance)` to read the results.
///
/// # Errors
/// [`CharacterError::ClipIndex`] for a clip the model lacks, the first failing deformer
/// ([`CharacterInstance::deform`]), or what `frame` returns.
pub fn bake_frames(
    model: &Arc<CharacterModel>,
    clip: Option<usize>,
    times: &[f32],
    method: SkinMethod,
    mut frame: impl FnMut(usize, &CharacterInstance) -> Result<(), CharacterError>,
) -> Result<(), CharacterError> {
    let _span =
        tracing::info_span!("bake_frames", model = %model.name, frames = times.len()).entered();
    let mut instance = CharacterInstance::new(
        model,
        0,
        &PlayParams {
            clip,
            time: 0.0,
            speed: 1.0,
            meshes: Some(method),
        },
    )?;
    // Times are absolute clip times: clamp instead of wrapping at the clip's end.
    instance.player_mut().set_loop_mode(LoopMode::Clamp);
    for (i, &t) in times.iter().enumerate() {
        instance.player_mut().seek(t);
        instance.evaluate();
        instance.deform()?;
        frame(i, &instance)?;
    }
    Ok(())
}
