//! The IK system: [`CharacterIk`] tasks in the Pose stage, after local → model and before
//! Palette (and before attachments follow their joints). The math is
//! `sinew_character::ik::apply`, the stage the `CharacterInstance` runs too.

use bevy_ecs::prelude::*;
use sinew_character::state;
use sinew_character::{CharacterIk, CharacterPose, ModelPose, SkinPalettes};

use crate::components::{Character, FrameState};
use crate::systems::SinewSettings;

/// Pose: runs each evaluated character's IK tasks on its blended pose and model matrices. With
/// the fused pose stages the palettes were computed in Sample already, so those of IK
/// characters are computed again here from the corrected matrices (the unfused path computes
/// them in Palette, after this system).
#[allow(clippy::type_complexity)]
pub(crate) fn apply_ik(
    settings: Res<SinewSettings>,
    mut q: Query<(
        &Character,
        &mut CharacterIk,
        &mut CharacterPose,
        &mut ModelPose,
        &mut SkinPalettes,
        &FrameState,
    )>,
) {
    let _span = tracing::trace_span!("sinew::apply_ik").entered();
    let fused = settings.fuse_pose_stages;
    q.par_iter_mut()
        .for_each(|(ch, mut ik, mut pose, mut model, mut palettes, fs)| {
            if !fs.evaluate {
                return;
            }
            sinew_character::ik::apply(&ch.model, ch.id, &mut ik, &mut pose, &mut model);
            if fused {
                state::palettes(&ch.model, ch.id, &model, fs.full_palette, &mut palettes);
            }
        });
}
