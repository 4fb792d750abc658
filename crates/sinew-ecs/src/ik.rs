//! The IK system: [`CharacterIk`] tasks in the Pose stage, after local → model and before
//! Palette (and before attachments follow their joints). The math is
//! `sinew_character::ik::apply`, the stage the `CharacterInstance` runs too.

use bevy_ecs::prelude::*;
use sinew_character::state;
use sinew_character::{CharacterIk, CharacterPose, ModelPose, SkinPalettes};

use crate::components::{Character, FrameState};
use crate::parallel::{SinewPool, SplitMut};
use crate::systems::SinewSettings;

/// Pose: runs each evaluated character's IK tasks on its blended pose and model matrices. With
/// the fused pose stages the palettes were computed in Sample already, so those of IK
/// characters are computed again here from the corrected matrices (the unfused path computes
/// them in Palette, after this system).
#[allow(clippy::type_complexity)]
pub(crate) fn apply_ik(
    settings: Res<SinewSettings>,
    pool: Res<SinewPool>,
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
    let one = |ch: &Character,
               ik: &mut CharacterIk,
               pose: &mut CharacterPose,
               model: &mut ModelPose,
               palettes: &mut SkinPalettes,
               fs: &FrameState| {
        if !fs.evaluate {
            return;
        }
        sinew_character::ik::apply(&ch.model, ch.id, ik, pose, model);
        if fused && fs.palette {
            state::palettes(&ch.model, ch.id, model, fs.full_palette, palettes);
        }
    };
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (ch, mut ik, mut pose, mut model, mut palettes, fs) in &mut q {
            one(ch, &mut ik, &mut pose, &mut model, &mut palettes, fs);
        }
        return;
    };
    for (chs, mut iks, mut poses, mut models, mut palettes, fss) in tables {
        let iks = SplitMut::new(&mut iks);
        let poses = SplitMut::new(&mut poses);
        let models = SplitMut::new(&mut models);
        let palettes = SplitMut::new(&mut palettes);
        pool.for_each_chunk(chs.len(), pool.chunk_size(chs.len(), 4), |r| {
            // SAFETY: the ranges of one `for_each_chunk` are disjoint.
            let (iks, poses, models, palettes) = unsafe {
                (
                    iks.part(r.clone()),
                    poses.part(r.clone()),
                    models.part(r.clone()),
                    palettes.part(r.clone()),
                )
            };
            for (i, (((ik, pose), model), p)) in
                (r.start..).zip(iks.iter_mut().zip(poses).zip(models).zip(palettes))
            {
                one(&chs[i], ik, pose, model, p, &fss[i]);
            }
        });
    }
}
