//! The systems of each set. They only orchestrate: every computation is a `sinew-anim` or
//! `sinew-deform` job called on a component's arrays. Systems over many characters or meshes
//! iterate with `par_iter_mut` (one character or mesh per item, so results never depend on the
//! thread count).

use bevy_ecs::prelude::*;
use sinew_character::state::{self, EvalSettings};
use sinew_character::{
    Aabb, AnimationPlayer, CharacterPose, DeformBackend, DeformContext, DeformerStack, ModelPose,
    SampledLayers, SkinPalettes,
};

use crate::components::*;
use crate::playback::{AnimationEvent, PlayerCommand};

/// Settings every set reads.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct SinewSettings {
    /// Rotation interpolation and blend threshold of the per-character stages (the same
    /// settings a `CharacterInstance` takes).
    pub eval: EvalSettings,
    /// Runs Sample, Blend, Pose and Palette for one character after another inside the Sample
    /// set, instead of one set after another over all characters: each character's arrays
    /// stay in cache from sampling to palette, and the layer poses live in a per-thread scratch
    /// instead of each character's [`SampledLayers`] (left empty), so 10,000 characters, whose
    /// arrays do not fit in cache, run about 3× faster, with bit-identical results. The Blend,
    /// Pose and Palette sets still run (attachments follow their joints in Pose), but their
    /// systems find the work done, so a system of yours placed between Sample and Palette sees
    /// this frame's palette and cannot change it: leave this off (the default for
    /// [`crate::install`]) when you add such systems. The headless [`crate::Runtime`] turns it
    /// on.
    pub fuse_pose_stages: bool,
}

/// Advance: swaps the message buffers of the Sinew message types.
pub(crate) fn update_messages(
    mut events: ResMut<Messages<AnimationEvent>>,
    mut commands: ResMut<Messages<PlayerCommand>>,
) {
    let _span = tracing::trace_span!("sinew::update_messages").entered();
    events.update();
    commands.update();
}

/// Advance: moves the global clock.
pub(crate) fn advance_clock(mut clock: ResMut<SinewClock>) {
    let _span = tracing::trace_span!("sinew::advance_clock").entered();
    clock.frame += 1;
    clock.time += f64::from(clock.dt);
}

/// Advance: applies [`PlayerCommand`]s written since the last frame.
pub(crate) fn apply_commands(
    mut reader: MessageReader<PlayerCommand>,
    mut players: Query<&mut AnimationPlayer>,
) {
    let _span = tracing::trace_span!("sinew::apply_commands").entered();
    for cmd in reader.read() {
        match players.get_mut(cmd.character) {
            Ok(mut p) => p.apply(cmd.action),
            Err(_) => {
                tracing::warn!(character = ?cmd.character, action = ?cmd.action, "player command for an entity that is not a character; ignored")
            }
        }
    }
}

/// Advance: LOD / skip decision, then the clocks of every evaluated character, and their root
/// motion.
#[allow(clippy::type_complexity)]
pub(crate) fn advance_players(
    clock: Res<SinewClock>,
    mut q: Query<
        (
            &mut AnimationPlayer,
            &mut FrameState,
            Option<&UpdateRate>,
            Has<FullPalettes>,
            Option<(&mut RootMotionDelta, &mut CharacterTransform)>,
        ),
        Without<SkipAnimation>,
    >,
) {
    let _span = tracing::trace_span!("sinew::advance_players").entered();
    let (frame, dt) = (clock.frame, clock.dt);
    q.par_iter_mut()
        .for_each(|(mut player, mut fs, rate, full, root)| {
            fs.pending_dt += dt;
            fs.full_palette = full;
            let rate = rate.copied().unwrap_or_default();
            let interval = u64::from(rate.interval.max(1));
            // (The common interval 1 skips the 64-bit division.)
            fs.evaluate = interval == 1
                || !fs.evaluated_once
                || (frame + u64::from(rate.offset)) % interval == 0;
            if fs.evaluate {
                player.advance(f64::from(fs.pending_dt));
                fs.pending_dt = 0.0;
                fs.evaluated_once = true;
            } else {
                player.clear_fired();
            }
            if let Some((mut rm, mut placement)) = root {
                let delta = if fs.evaluate {
                    player.take_root_motion()
                } else {
                    sinew_anim::RootMotion::default()
                };
                rm.delta = delta;
                if rm.apply && fs.evaluate {
                    placement.0 = RootMotionDelta::moved(placement.0, delta);
                }
            }
        });
}

/// Advance: characters with a mesh that reads dual quaternions or stretches get whole
/// palettes this frame ([`FrameState::full_palette`]); the others get matrices only.
pub(crate) fn request_full_palettes(
    meshes: Query<(&CharacterMesh, &DeformerStack)>,
    mut states: Query<&mut FrameState>,
) {
    let _span = tracing::trace_span!("sinew::request_full_palettes").entered();
    for (cm, stack) in &meshes {
        if stack.needs_full_palette()
            && let Ok(mut fs) = states.get_mut(cm.character)
            && !fs.full_palette
        {
            fs.full_palette = true;
        }
    }
}

/// Frame state of skipped characters: not evaluated.
pub(crate) fn mark_skipped(mut q: Query<&mut FrameState, With<SkipAnimation>>) {
    let _span = tracing::trace_span!("sinew::mark_skipped").entered();
    for mut fs in &mut q {
        if fs.evaluate {
            fs.evaluate = false;
        }
    }
}

/// Advance: writes the buffered events as messages, in character order.
pub(crate) fn emit_events(
    q: Query<(Entity, &AnimationPlayer, &FrameState)>,
    mut writer: MessageWriter<AnimationEvent>,
) {
    let _span = tracing::trace_span!("sinew::emit_events").entered();
    for (e, p, fs) in &q {
        if !fs.evaluate {
            continue;
        }
        for (clip, f) in p.fired() {
            writer.write(AnimationEvent {
                character: e,
                clip,
                name: f.name.clone(),
                time: f.time,
                fading_out: f.fading_out,
            });
        }
    }
}

thread_local! {
    /// Layer poses of the fused path: sampled and blended within one character, so one set
    /// per thread (hot in cache) replaces each character's [`SampledLayers`].
    static FUSED_LAYERS: std::cell::RefCell<SampledLayers> = std::cell::RefCell::default();
}

/// Sample: each layer's clip at its time into the layer's pose (`sinew_anim::sample`); with
/// [`SinewSettings::fuse_pose_stages`], also blend, local → model and palettes, character by
/// character, sampling into a per-thread scratch instead of [`SampledLayers`] (which then
/// stays empty).
///
/// The fused path walks each table as slices, cut into batches run on bevy's
/// `ComputeTaskPool`, so it can prefetch the next character's arrays while the current one is
/// computed: a crowd's state does not fit in cache, and the loads would otherwise wait on
/// memory one pointer at a time. It marks a table's components changed as a whole (when any
/// of its characters is evaluated).
#[allow(clippy::type_complexity)]
pub(crate) fn sample_layers(
    settings: Res<SinewSettings>,
    mut q: Query<(
        &Character,
        &mut AnimationPlayer,
        &mut SampledLayers,
        &mut CharacterPose,
        &mut ModelPose,
        &mut SkinPalettes,
        &FrameState,
    )>,
) {
    let _span =
        tracing::trace_span!("sinew::sample_layers", fused = settings.fuse_pose_stages).entered();
    let (eval, fused) = (settings.eval, settings.fuse_pose_stages);
    if fused && let Ok(tables) = q.contiguous_iter_mut() {
        let pool = bevy_tasks::ComputeTaskPool::get();
        let threads = pool.thread_num().max(1);
        for (chs, mut players, _, mut poses, mut models, mut palettes, fss) in tables {
            if !fss.iter().any(|fs| fs.evaluate) {
                continue;
            }
            // Whole-table slices (marking the table's components changed), cut into about
            // four batches per thread. Results do not depend on the cut: each character is
            // computed on its own.
            let b = FusedBatch {
                chs,
                players: &mut players,
                poses: &mut poses,
                models: &mut models,
                palettes: &mut palettes,
                fss,
            };
            let size = b.chs.len().div_ceil(threads * 4).max(16);
            if threads == 1 || b.chs.len() <= size {
                fused_batch(b, eval);
                continue;
            }
            pool.scope(|s| {
                for part in b.chunks(size) {
                    s.spawn(async move { fused_batch(part, eval) });
                }
            });
        }
        return;
    }
    q.par_iter_mut().for_each(
        |(ch, mut player, mut layers, mut pose, mut model, mut palettes, fs)| {
            if !fs.evaluate {
                return;
            }
            if fused {
                prefetch_outputs(&pose, &model, &palettes);
                fused_character(
                    ch,
                    &mut player,
                    &mut pose,
                    &mut model,
                    (fs.full_palette, &mut palettes),
                    eval,
                );
            } else {
                state::sample(
                    &ch.model,
                    ch.id,
                    &mut player,
                    &mut layers,
                    eval.rotation_mode,
                );
            }
        },
    );
}

/// One table batch of the fused path, as parallel slices (one entry per character).
struct FusedBatch<'a> {
    chs: &'a [Character],
    players: &'a mut [AnimationPlayer],
    poses: &'a mut [CharacterPose],
    models: &'a mut [ModelPose],
    palettes: &'a mut [SkinPalettes],
    fss: &'a [FrameState],
}

impl<'a> FusedBatch<'a> {
    /// Prefetches character `j`'s arrays, and character `j + 1`'s palette headers, which sit
    /// behind one more pointer and so are asked for a step earlier (where they exist).
    fn prefetch(&self, j: usize) {
        if let Some(p) = self.palettes.get(j + 1) {
            prefetch(&p.0);
        }
        if j < self.chs.len() {
            prefetch_inputs(&self.players[j]);
            prefetch_outputs(&self.poses[j], &self.models[j], &self.palettes[j]);
        }
    }

    /// Cuts the batch into consecutive batches of `size` characters (the last may be shorter).
    fn chunks(self, size: usize) -> impl Iterator<Item = FusedBatch<'a>> {
        self.chs
            .chunks(size)
            .zip(self.players.chunks_mut(size))
            .zip(self.poses.chunks_mut(size))
            .zip(self.models.chunks_mut(size))
            .zip(self.palettes.chunks_mut(size))
            .zip(self.fss.chunks(size))
            .map(
                |(((((chs, players), poses), models), palettes), fss)| FusedBatch {
                    chs,
                    players,
                    poses,
                    models,
                    palettes,
                    fss,
                },
            )
    }
}

/// Runs the fused stages over a batch, prefetching one character ahead.
fn fused_batch(b: FusedBatch<'_>, eval: EvalSettings) {
    if let Some(p) = b.palettes.first() {
        prefetch(&p.0);
    }
    b.prefetch(0);
    for i in 0..b.chs.len() {
        b.prefetch(i + 1);
        if b.fss[i].evaluate {
            fused_character(
                &b.chs[i],
                &mut b.players[i],
                &mut b.poses[i],
                &mut b.models[i],
                (b.fss[i].full_palette, &mut b.palettes[i]),
                eval,
            );
        }
    }
}

/// Sample, blend, local → model and palettes of one character (whole palettes when the flag
/// is set), sampling into the per-thread scratch.
fn fused_character(
    ch: &Character,
    player: &mut AnimationPlayer,
    pose: &mut CharacterPose,
    model: &mut ModelPose,
    palettes: (bool, &mut SkinPalettes),
    settings: EvalSettings,
) {
    FUSED_LAYERS.with_borrow_mut(|scratch| {
        state::evaluate(
            &ch.model, ch.id, player, scratch, pose, model, palettes, settings,
        );
    });
}

/// Prefetches what sampling a character reads besides the shared clips: its cursors.
fn prefetch_inputs(player: &AnimationPlayer) {
    for c in player.contexts() {
        prefetch(c.cursors());
    }
}

/// Prefetches a character's output arrays (usually out of cache: a crowd's state exceeds it).
fn prefetch_outputs(pose: &CharacterPose, model: &ModelPose, palettes: &SkinPalettes) {
    prefetch(&pose.0.translations);
    prefetch(&pose.0.rotations);
    prefetch(&pose.0.scales);
    prefetch(&model.0);
    for p in &palettes.0 {
        prefetch(&p.matrices);
        // Empty unless the previous frame computed whole palettes (then this one likely does).
        prefetch(&p.dual_quats);
    }
}

/// Hints the CPU to bring `data`'s cache lines in (a no-op off x86-64). Never faults.
#[inline]
fn prefetch<T>(data: &[T]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let (ptr, bytes) = (data.as_ptr().cast::<i8>(), std::mem::size_of_val(data));
        for offset in (0..bytes).step_by(64) {
            // SAFETY: a prefetch is only a hint; the address lies inside `data`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(ptr.add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// Blend: weighted layers into the character's pose (`sinew_anim::blend`).
pub(crate) fn blend_layers(
    settings: Res<SinewSettings>,
    mut q: Query<(&Character, &SampledLayers, &mut CharacterPose, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew::blend_layers").entered();
    if settings.fuse_pose_stages {
        return;
    }
    let threshold = settings.eval.blend_threshold;
    q.par_iter_mut().for_each(|(ch, layers, mut pose, fs)| {
        if fs.evaluate {
            state::blend(&ch.model, ch.id, layers, threshold, &mut pose);
        }
    });
}

/// Pose: local → model matrices (`sinew_anim::local_to_model`).
pub(crate) fn compute_model_pose(
    settings: Res<SinewSettings>,
    mut q: Query<(&Character, &CharacterPose, &mut ModelPose, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew::compute_model_pose").entered();
    if settings.fuse_pose_stages {
        return;
    }
    q.par_iter_mut().for_each(|(ch, pose, mut model, fs)| {
        if fs.evaluate {
            state::model_pose(&ch.model, ch.id, pose, &mut model);
        }
    });
}

/// Pose: attachments follow their joint.
pub(crate) fn follow_joints(
    mut attachments: Query<(&JointAttachment, &mut AttachmentTransform)>,
    characters: Query<(&ModelPose, Option<&CharacterTransform>)>,
) {
    let _span = tracing::trace_span!("sinew::follow_joints").entered();
    attachments.par_iter_mut().for_each(|(a, mut out)| {
        let Ok((model, placement)) = characters.get(a.character) else {
            return;
        };
        if let Some(m) = model.0.get(a.joint as usize) {
            let root = placement.map_or(glam::Affine3A::IDENTITY, |p| p.0);
            out.0 = root * *m * a.offset;
        }
    });
}

/// Palette: model matrices × inverse bind → matrices and dual quaternions
/// (`sinew_anim::compute_palette_parts`), one palette per skin: whole where
/// [`FrameState::full_palette`] asks, else matrices only.
pub(crate) fn compute_palettes(
    settings: Res<SinewSettings>,
    mut q: Query<(&Character, &ModelPose, &mut SkinPalettes, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew::compute_palettes").entered();
    if settings.fuse_pose_stages {
        return;
    }
    q.par_iter_mut().for_each(|(ch, model, mut palettes, fs)| {
        if fs.evaluate {
            state::palettes(&ch.model, ch.id, model, fs.full_palette, &mut palettes);
        }
    });
}

/// Deform: each mesh's stack over its character's palette. A mesh whose character is gone is
/// skipped with a warning (logged once per mesh).
pub(crate) fn deform_meshes(
    clock: Res<SinewClock>,
    mut meshes: Query<(&CharacterMesh, &mut DeformerStack, &mut DeformedMesh)>,
    characters: Query<(
        &Character,
        &CharacterPose,
        &ModelPose,
        &SkinPalettes,
        &FrameState,
    )>,
) {
    let _span = tracing::trace_span!("sinew::deform_meshes").entered();
    let time = clock.time;
    meshes.par_iter_mut().for_each(|(cm, mut stack, mut out)| {
        out.updated = false;
        let Ok((ch, pose, model, palettes, fs)) = characters.get(cm.character) else {
            if !out.warned_orphan {
                tracing::warn!(mesh = cm.mesh.name, character = ?cm.character, "mesh references a character that does not exist (despawned?); mesh skipped");
                out.warned_orphan = true;
            }
            return;
        };
        if !fs.evaluate || stack.backend != DeformBackend::Cpu {
            return;
        }
        let palette = cm.mesh.skin.as_ref().and_then(|(s, _)| palettes.0.get(*s));
        let ctx = DeformContext { mesh: &cm.mesh, model_pose: &model.0, palette, morph_weights: &pose.0.morph_weights, time };
        let out = &mut *out;
        match stack.run(&ctx, &mut out.streams) {
            Ok(()) => {
                out.updated = true;
                out.generation += 1;
            }
            Err(e) => tracing::warn!(character = ch.id, mesh = cm.mesh.name, error = %e, "deformer failed; mesh output not updated"),
        }
    });
}

/// Bounds: deformed bounds of every mesh rewritten this frame.
pub(crate) fn compute_bounds(mut meshes: Query<&mut DeformedMesh>) {
    let _span = tracing::trace_span!("sinew::compute_bounds").entered();
    meshes.par_iter_mut().for_each(|mut m| {
        if m.updated {
            m.bounds = Some(Aabb::from_points(&m.streams.positions));
        }
    });
}

/// Extract: lists what changed this frame for a renderer or exporter.
pub(crate) fn extract(
    clock: Res<SinewClock>,
    mut frame: ResMut<ExtractedFrame>,
    characters: Query<(&Character, &FrameState)>,
    meshes: Query<(Entity, &CharacterMesh, &DeformerStack, &DeformedMesh)>,
    sprites: Query<(Entity, &DeformedMesh), With<crate::Sprite>>,
) {
    let _span = tracing::trace_span!("sinew::extract").entered();
    let frame = &mut *frame;
    frame.frame = clock.frame;
    frame.cpu_meshes.clear();
    frame.external_meshes.clear();
    frame.sprites.clear();
    frame
        .sprites
        .extend(sprites.iter().filter(|(_, m)| m.updated).map(|(e, _)| e));
    frame.characters = 0;
    frame.joints = 0;
    frame.vertices = 0;
    for (ch, fs) in &characters {
        if fs.evaluate {
            frame.characters += 1;
            frame.joints += ch.model.joint_count();
        }
    }
    for (e, cm, stack, m) in &meshes {
        if m.updated {
            frame.cpu_meshes.push(e);
            frame.vertices += cm.mesh.vertex_count();
        } else if stack.backend == DeformBackend::External
            && characters
                .get(cm.character)
                .is_ok_and(|(_, fs)| fs.evaluate)
        {
            frame.external_meshes.push(e);
        }
    }
}
