//! The systems of each set. They only orchestrate: every computation is a `sinew-anim` or
//! `sinew-deform` job called on a component's arrays. Systems over many characters or meshes
//! walk each table's component slices, cut into chunks run on the [`SinewPool`] (one
//! character or mesh at a time within a chunk, so results never depend on the thread count or
//! the cut, and no heap allocation per frame at any thread count). A table's mutated
//! components are marked changed as a whole.

use bevy_ecs::prelude::*;
use sinew_character::state::{self, EvalSettings};
use sinew_character::{
    Aabb, AnimationPlayer, CharacterPose, DeformBackend, DeformContext, DeformerStack, ModelPose,
    SampledLayers, SkinPalettes,
};

use crate::components::*;
use crate::parallel::{SinewPool, SplitMut};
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
    pool: Res<SinewPool>,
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
    let step = |player: &mut AnimationPlayer,
                fs: &mut FrameState,
                rate: Option<&UpdateRate>,
                full: bool,
                root: Option<(&mut RootMotionDelta, &mut CharacterTransform)>| {
        fs.pending_dt += dt;
        fs.full_palette = full;
        fs.palette = full;
        let rate = rate.copied().unwrap_or_default();
        let interval = u64::from(rate.interval.max(1));
        // (The common interval 1 skips the 64-bit division.)
        fs.evaluate =
            interval == 1 || !fs.evaluated_once || (frame + u64::from(rate.offset)) % interval == 0;
        if fs.evaluate {
            player.advance(f64::from(fs.pending_dt));
            fs.pending_dt = 0.0;
            fs.evaluated_once = true;
        } else {
            player.clear_fired();
        }
        if let Some((rm, placement)) = root {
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
    };
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (mut player, mut fs, rate, full, root) in &mut q {
            let root = root.map(|(rm, placement)| (rm.into_inner(), placement.into_inner()));
            step(&mut player, &mut fs, rate, full, root);
        }
        return;
    };
    for (mut players, mut fss, rates, full, root) in tables {
        let n = players.len();
        let players = SplitMut::new(&mut players);
        let fss = SplitMut::new(&mut fss);
        let (mut rms, mut placements) = root.unzip();
        let rms = rms.as_mut().map(|c| SplitMut::new(c));
        let placements = placements.as_mut().map(|c| SplitMut::new(c));
        pool.for_each_chunk(n, pool.chunk_size(n, 256), |r| {
            // SAFETY: the ranges of one `for_each_chunk` are disjoint.
            let (players, fss) = unsafe { (players.part(r.clone()), fss.part(r.clone())) };
            // SAFETY: as above.
            let mut root = unsafe {
                rms.as_ref()
                    .zip(placements.as_ref())
                    .map(|(a, b)| (a.part(r.clone()), b.part(r.clone())))
            };
            for (i, (player, fs)) in players.iter_mut().zip(fss).enumerate() {
                let rate = rates.map(|rates| &rates[r.start + i]);
                let root = root.as_mut().map(|(a, b)| (&mut a[i], &mut b[i]));
                step(player, fs, rate, full, root);
            }
        });
    }
}

/// Advance: characters with a skinned mesh get palettes this frame ([`FrameState::palette`]);
/// those with a mesh that reads dual quaternions or stretches get whole palettes
/// ([`FrameState::full_palette`]), the others matrices only.
pub(crate) fn request_full_palettes(
    meshes: Query<(&CharacterMesh, &DeformerStack)>,
    mut states: Query<&mut FrameState>,
) {
    let _span = tracing::trace_span!("sinew::request_full_palettes").entered();
    for (cm, stack) in &meshes {
        let full = stack.needs_full_palette();
        let skinned = full || cm.mesh.skin.is_some();
        if skinned
            && let Ok(mut fs) = states.get_mut(cm.character)
            && (!fs.palette || (full && !fs.full_palette))
        {
            fs.palette = true;
            fs.full_palette |= full;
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
/// The fused path walks each table as slices, cut into batches run on the [`SinewPool`], so it can prefetch the next character's arrays while the current one is
/// computed: a crowd's state does not fit in cache, and the loads would otherwise wait on
/// memory one pointer at a time. It marks a table's components changed as a whole (when any
/// of its characters is evaluated).
#[allow(clippy::type_complexity)]
pub(crate) fn sample_layers(
    settings: Res<SinewSettings>,
    pool: Res<SinewPool>,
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
    let pool = &pool.0;
    if let Ok(tables) = q.contiguous_iter_mut() {
        for (chs, mut players, mut layers, mut poses, mut models, mut palettes, fss) in tables {
            if !fss.iter().any(|fs| fs.evaluate) {
                continue;
            }
            let n = chs.len();
            if fused {
                // Whole-table slices (marking the table's components changed), cut into about
                // four batches per thread. Results do not depend on the cut: each character
                // is computed on its own.
                let split = FusedSplit {
                    chs,
                    players: SplitMut::new(&mut players),
                    poses: SplitMut::new(&mut poses),
                    models: SplitMut::new(&mut models),
                    palettes: SplitMut::new(&mut palettes),
                    fss,
                };
                pool.for_each_chunk(n, pool.chunk_size(n, 16), |r| {
                    // SAFETY: the ranges of one `for_each_chunk` are disjoint.
                    fused_batch(unsafe { split.part(r) }, eval);
                });
            } else {
                let players = SplitMut::new(&mut players);
                let layers = SplitMut::new(&mut layers);
                pool.for_each_chunk(n, pool.chunk_size(n, 16), |r| {
                    // SAFETY: the ranges of one `for_each_chunk` are disjoint.
                    let (players, layers) =
                        unsafe { (players.part(r.clone()), layers.part(r.clone())) };
                    for (i, (player, layers)) in players.iter_mut().zip(layers).enumerate() {
                        let (ch, fs) = (&chs[r.start + i], &fss[r.start + i]);
                        if fs.evaluate {
                            state::sample(&ch.model, ch.id, player, layers, eval.rotation_mode);
                        }
                    }
                });
            }
        }
        return;
    }
    // Not dense (cannot happen with Sinew's table components): one character after another.
    for (ch, mut player, mut layers, mut pose, mut model, mut palettes, fs) in &mut q {
        if !fs.evaluate {
            continue;
        }
        if fused {
            fused_character(
                ch,
                &mut player,
                &mut pose,
                &mut model,
                (fs, &mut palettes),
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
    }
}

/// A table of the fused path, split between the chunks of one `for_each_chunk`.
struct FusedSplit<'a> {
    chs: &'a [Character],
    players: SplitMut<'a, AnimationPlayer>,
    poses: SplitMut<'a, CharacterPose>,
    models: SplitMut<'a, ModelPose>,
    palettes: SplitMut<'a, SkinPalettes>,
    fss: &'a [FrameState],
}

impl<'a> FusedSplit<'a> {
    /// The characters `r` as one batch.
    ///
    /// # Safety
    /// As [`SplitMut::part`]: no two live batches may overlap.
    unsafe fn part(&self, r: std::ops::Range<usize>) -> FusedBatch<'a> {
        // SAFETY: the caller's contract.
        unsafe {
            FusedBatch {
                chs: &self.chs[r.clone()],
                players: self.players.part(r.clone()),
                poses: self.poses.part(r.clone()),
                models: self.models.part(r.clone()),
                palettes: self.palettes.part(r.clone()),
                fss: &self.fss[r],
            }
        }
    }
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
        if let Some(p) = self.palettes.get(j + 1)
            && self.fss[j + 1].palette
        {
            prefetch(&p.0);
        }
        if j < self.chs.len() {
            prefetch_inputs(&self.players[j]);
            let palettes = self.fss[j].palette.then(|| &self.palettes[j]);
            prefetch_outputs(&self.poses[j], &self.models[j], palettes);
        }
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
                (&b.fss[i], &mut b.palettes[i]),
                eval,
            );
        }
    }
}

/// Sample, blend, local → model and, when the frame state asks, palettes of one character
/// (whole palettes when it asks for them), sampling into the per-thread scratch.
fn fused_character(
    ch: &Character,
    player: &mut AnimationPlayer,
    pose: &mut CharacterPose,
    model: &mut ModelPose,
    (fs, palettes): (&FrameState, &mut SkinPalettes),
    settings: EvalSettings,
) {
    FUSED_LAYERS.with_borrow_mut(|scratch| {
        if fs.palette {
            state::evaluate(
                &ch.model,
                ch.id,
                player,
                scratch,
                pose,
                model,
                (fs.full_palette, palettes),
                settings,
            );
        } else {
            state::evaluate_pose(&ch.model, ch.id, player, scratch, pose, model, settings);
        }
    });
}

/// Prefetches what sampling a character reads besides the shared clips: its cursors.
fn prefetch_inputs(player: &AnimationPlayer) {
    for c in player.contexts() {
        prefetch(c.cursors());
    }
}

/// Prefetches a character's output arrays (usually out of cache: a crowd's state exceeds it).
fn prefetch_outputs(pose: &CharacterPose, model: &ModelPose, palettes: Option<&SkinPalettes>) {
    prefetch(&pose.0.translations);
    prefetch(&pose.0.rotations);
    prefetch(&pose.0.scales);
    prefetch(&model.0);
    for p in palettes.iter().flat_map(|p| &p.0) {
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
    pool: Res<SinewPool>,
    mut q: Query<(&Character, &SampledLayers, &mut CharacterPose, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew::blend_layers").entered();
    if settings.fuse_pose_stages {
        return;
    }
    let threshold = settings.eval.blend_threshold;
    let one =
        |ch: &Character, layers: &SampledLayers, pose: &mut CharacterPose, fs: &FrameState| {
            if fs.evaluate {
                state::blend(&ch.model, ch.id, layers, threshold, pose);
            }
        };
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (ch, layers, mut pose, fs) in &mut q {
            one(ch, layers, &mut pose, fs);
        }
        return;
    };
    for (chs, layers, mut poses, fss) in tables {
        pool.for_each_row_mut(&mut poses, 16, |i, pose| {
            one(&chs[i], &layers[i], pose, &fss[i]);
        });
    }
}

/// Pose: local → model matrices (`sinew_anim::local_to_model`).
pub(crate) fn compute_model_pose(
    settings: Res<SinewSettings>,
    pool: Res<SinewPool>,
    mut q: Query<(&Character, &CharacterPose, &mut ModelPose, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew::compute_model_pose").entered();
    if settings.fuse_pose_stages {
        return;
    }
    let one = |ch: &Character, pose: &CharacterPose, model: &mut ModelPose, fs: &FrameState| {
        if fs.evaluate {
            state::model_pose(&ch.model, ch.id, pose, model);
        }
    };
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (ch, pose, mut model, fs) in &mut q {
            one(ch, pose, &mut model, fs);
        }
        return;
    };
    for (chs, poses, mut models, fss) in tables {
        pool.for_each_row_mut(&mut models, 16, |i, model| {
            one(&chs[i], &poses[i], model, &fss[i]);
        });
    }
}

/// Pose: attachments follow their joint.
pub(crate) fn follow_joints(
    pool: Res<SinewPool>,
    mut attachments: Query<(&JointAttachment, &mut AttachmentTransform)>,
    characters: Query<(&ModelPose, Option<&CharacterTransform>)>,
) {
    let _span = tracing::trace_span!("sinew::follow_joints").entered();
    let one = |a: &JointAttachment, out: &mut AttachmentTransform| {
        let Ok((model, placement)) = characters.get(a.character) else {
            return;
        };
        if let Some(m) = model.0.get(a.joint as usize) {
            let root = placement.map_or(glam::Affine3A::IDENTITY, |p| p.0);
            out.0 = root * *m * a.offset;
        }
    };
    let Ok(tables) = attachments.contiguous_iter_mut() else {
        for (a, mut out) in &mut attachments {
            one(a, &mut out);
        }
        return;
    };
    for (att, mut outs) in tables {
        pool.for_each_row_mut(&mut outs, 64, |i, out| one(&att[i], out));
    }
}

/// Palette: model matrices × inverse bind → matrices and dual quaternions
/// (`sinew_anim::compute_palette_parts`), one palette per skin: whole where
/// [`FrameState::full_palette`] asks, else matrices only.
pub(crate) fn compute_palettes(
    settings: Res<SinewSettings>,
    pool: Res<SinewPool>,
    mut q: Query<(&Character, &ModelPose, &mut SkinPalettes, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew::compute_palettes").entered();
    if settings.fuse_pose_stages {
        return;
    }
    let one = |ch: &Character, model: &ModelPose, palettes: &mut SkinPalettes, fs: &FrameState| {
        if fs.evaluate && fs.palette {
            state::palettes(&ch.model, ch.id, model, fs.full_palette, palettes);
        }
    };
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (ch, model, mut palettes, fs) in &mut q {
            one(ch, model, &mut palettes, fs);
        }
        return;
    };
    for (chs, models, mut palettes, fss) in tables {
        pool.for_each_row_mut(&mut palettes, 16, |i, p| {
            one(&chs[i], &models[i], p, &fss[i]);
        });
    }
}

/// Deform: each mesh's stack over its character's palette. A mesh whose character is gone is
/// skipped with a warning (logged once per mesh).
pub(crate) fn deform_meshes(
    clock: Res<SinewClock>,
    pool: Res<SinewPool>,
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
    let one = |cm: &CharacterMesh, stack: &mut DeformerStack, out: &mut DeformedMesh| {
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
        let ctx = DeformContext {
            mesh: &cm.mesh,
            model_pose: &model.0,
            palette,
            morph_weights: &pose.0.morph_weights,
            time,
        };
        match stack.run(&ctx, &mut out.streams) {
            Ok(()) => {
                out.updated = true;
                out.generation += 1;
            }
            Err(e) => {
                tracing::warn!(character = ch.id, mesh = cm.mesh.name, error = %e, "deformer failed; mesh output not updated")
            }
        }
    };
    let Ok(tables) = meshes.contiguous_iter_mut() else {
        for (cm, mut stack, mut out) in &mut meshes {
            one(cm, &mut stack, &mut out);
        }
        return;
    };
    for (cms, mut stacks, mut outs) in tables {
        let stacks = SplitMut::new(&mut stacks);
        let outs = SplitMut::new(&mut outs);
        // Meshes differ in size: small chunks balance the threads.
        pool.for_each_chunk(cms.len(), pool.chunk_size(cms.len(), 1).min(8), |r| {
            // SAFETY: the ranges of one `for_each_chunk` are disjoint.
            let (stacks, outs) = unsafe { (stacks.part(r.clone()), outs.part(r.clone())) };
            for ((cm, stack), out) in cms[r].iter().zip(stacks).zip(outs) {
                one(cm, stack, out);
            }
        });
    }
}

/// Bounds: deformed bounds of every mesh rewritten this frame.
pub(crate) fn compute_bounds(pool: Res<SinewPool>, mut meshes: Query<&mut DeformedMesh>) {
    let _span = tracing::trace_span!("sinew::compute_bounds").entered();
    let Ok(tables) = meshes.contiguous_iter_mut() else {
        for mut m in &mut meshes {
            if m.updated {
                m.bounds = Some(Aabb::from_points(&m.streams.positions));
            }
        }
        return;
    };
    for mut ms in tables {
        if !ms.iter().any(|m| m.updated) {
            continue;
        }
        let ms = SplitMut::new(&mut ms);
        pool.for_each_chunk(ms.len(), pool.chunk_size(ms.len(), 1).min(16), |r| {
            // SAFETY: the ranges of one `for_each_chunk` are disjoint.
            for m in unsafe { ms.part(r) } {
                if m.updated {
                    m.bounds = Some(Aabb::from_points(&m.streams.positions));
                }
            }
        });
    }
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
