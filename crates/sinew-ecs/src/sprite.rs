//! 2D image warps in the runtime: sprite entities whose handles move (from code or from a
//! [`HandleAnimation`]) and whose mesh and image follow by moving least squares
//! (`sinew_deform::warp`).
//!
//! A **sprite** entity has a [`Sprite`] (its flat mesh, e.g. the image's grid), a
//! [`DeformerStack`] (usually one [`WarpStage`](crate::WarpStage), possibly followed by other stages), a
//! [`DeformedMesh`] and [`HandleTargets`]; optionally a [`HandleAnimation`] that writes the
//! targets from the clock each frame, and a [`SpriteImage`] that also rasterises the warped
//! image on the CPU. Everything runs in the Deform set; the math is `sinew-deform`'s.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::Vec2;
use sinew_character::{DeformBackend, DeformContext, Deformer, DeformerStack, MeshAsset};
use sinew_deform::warp::{ImageWarp, MlsMethod, WarpError};

use crate::components::{DeformedMesh, SinewClock};
use crate::parallel::{SinewPool, SplitMut};

/// A sprite entity's flat mesh (shared), deformed by its [`DeformerStack`] without a character.
#[derive(Component, Clone, Debug)]
pub struct Sprite {
    /// The mesh (positions in image pixels or any 2D units, z constant).
    pub mesh: Arc<MeshAsset>,
}

/// Where a sprite's handles are this frame (one per rest handle of its warp stages and
/// image). Write it from a system or from outside, or let a [`HandleAnimation`] write it.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct HandleTargets(pub Vec<Vec2>);

/// Keyframed handle targets, linear between keys, looping or clamped: key `k` holds one
/// target per handle.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct HandleAnimation {
    times: Vec<f32>,
    keys: Vec<Vec2>,
    handles: usize,
    /// Whether time wraps around the last key (otherwise it clamps).
    pub looping: bool,
}

/// A bad [`HandleAnimation`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum HandleAnimationError {
    /// No keys, or a key with another handle count.
    #[error("handle animation: key {key} has {found} targets, expected {expected}")]
    KeySize {
        /// Key index.
        key: usize,
        /// Targets found.
        found: usize,
        /// Handles of the first key.
        expected: usize,
    },
    /// Times and keys differ in number, or there are none.
    #[error("handle animation: {times} times for {keys} keys (need the same, at least one)")]
    Count {
        /// Times given.
        times: usize,
        /// Keys given.
        keys: usize,
    },
    /// A time not finite or not after the previous one, or a non-finite target.
    #[error("handle animation: key {key}: time or target not finite, or time not increasing")]
    BadKey {
        /// Key index.
        key: usize,
    },
}

impl HandleAnimation {
    /// Keys at strictly increasing `times` (seconds), each a full set of handle targets.
    ///
    /// # Errors
    /// [`HandleAnimationError`] naming the key at fault.
    pub fn new(
        times: Vec<f32>,
        keys: &[Vec<Vec2>],
        looping: bool,
    ) -> Result<Self, HandleAnimationError> {
        if times.len() != keys.len() || times.is_empty() {
            return Err(HandleAnimationError::Count {
                times: times.len(),
                keys: keys.len(),
            });
        }
        let handles = keys[0].len();
        for (k, key) in keys.iter().enumerate() {
            if key.len() != handles {
                return Err(HandleAnimationError::KeySize {
                    key: k,
                    found: key.len(),
                    expected: handles,
                });
            }
            let bad_time = !times[k].is_finite() || (k > 0 && times[k] <= times[k - 1]);
            if bad_time || key.iter().any(|p| !p.is_finite()) {
                return Err(HandleAnimationError::BadKey { key: k });
            }
        }
        Ok(Self {
            times,
            keys: keys.concat(),
            handles,
            looping,
        })
    }

    /// Handles per key.
    pub fn handle_count(&self) -> usize {
        self.handles
    }

    /// Targets at `time` (seconds) into `out` (resized to the handle count; allocation-free
    /// once sized).
    pub fn sample(&self, time: f64, out: &mut Vec<Vec2>) {
        out.resize(self.handles, Vec2::ZERO);
        let (first, last) = (
            self.times[0] as f64,
            *self.times.last().unwrap_or(&0.0) as f64,
        );
        let span = last - first;
        let t = if self.looping && span > 0.0 {
            first + (time - first).rem_euclid(span)
        } else {
            time.clamp(first, last)
        } as f32;
        let k = self.times.partition_point(|&x| x <= t).saturating_sub(1);
        let key = |k: usize| &self.keys[k * self.handles..(k + 1) * self.handles];
        if k + 1 >= self.times.len() {
            out.copy_from_slice(key(k));
            return;
        }
        let u = ((t - self.times[k]) / (self.times[k + 1] - self.times[k])).clamp(0.0, 1.0);
        for ((o, a), b) in out.iter_mut().zip(key(k)).zip(key(k + 1)) {
            *o = a.lerp(*b, u);
        }
    }
}

/// A sprite's image, warped on the CPU each frame its targets change (rasterised through the
/// deformed grid with bilinear filtering, `sinew_deform::warp::ImageWarp`).
#[derive(Component)]
pub struct SpriteImage {
    /// Grid, MLS precompute and rasteriser.
    pub warp: ImageWarp,
    /// Source pixels.
    pub source: Arc<image::RgbaImage>,
    /// The warped image (same size).
    pub output: image::RgbaImage,
    /// Incremented each time `output` is rewritten.
    pub generation: u64,
    last: Vec<Vec2>,
}

impl SpriteImage {
    /// Binds `source` to an MLS warp on a `cells × cells` grid.
    ///
    /// # Errors
    /// What [`ImageWarp::new`] rejects (tiny image, bad handles, handles outside the image).
    pub fn new(
        source: Arc<image::RgbaImage>,
        method: MlsMethod,
        alpha: f32,
        cells: usize,
        rest_handles: &[Vec2],
    ) -> Result<Self, WarpError> {
        let (w, h) = source.dimensions();
        let warp = ImageWarp::new(w, h, method, alpha, cells, rest_handles)?;
        Ok(Self {
            warp,
            output: image::RgbaImage::new(w, h),
            source,
            generation: 0,
            last: Vec::new(),
        })
    }
}

/// Spawns a sprite entity: `mesh` deformed by `stages` (their warp stages take the entity's
/// [`HandleTargets`], which start at `targets`).
pub fn spawn_sprite(
    world: &mut World,
    mesh: Arc<MeshAsset>,
    stages: Vec<Deformer>,
    targets: Vec<Vec2>,
) -> Entity {
    world
        .spawn((
            Sprite { mesh },
            DeformerStack::new(stages),
            DeformedMesh::default(),
            HandleTargets(targets),
        ))
        .id()
}

/// Deform: animated handles write their targets.
pub(crate) fn animate_handles(
    clock: Res<SinewClock>,
    pool: Res<SinewPool>,
    mut q: Query<(&HandleAnimation, &mut HandleTargets)>,
) {
    let _span = tracing::trace_span!("sinew::animate_handles").entered();
    let time = clock.time;
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (anim, mut targets) in &mut q {
            anim.sample(time, &mut targets.0);
        }
        return;
    };
    for (anims, mut targets) in tables {
        pool.for_each_row_mut(&mut targets, 16, |i, t| anims[i].sample(time, &mut t.0));
    }
}

/// Deform: each sprite's stack (warp stages fed from its targets) and, for sprites with an
/// image, the rasterised image when the targets moved.
#[allow(clippy::type_complexity)]
pub(crate) fn deform_sprites(
    clock: Res<SinewClock>,
    pool: Res<SinewPool>,
    mut q: Query<(
        Entity,
        &Sprite,
        &HandleTargets,
        &mut DeformerStack,
        &mut DeformedMesh,
        Option<&mut SpriteImage>,
    )>,
) {
    let _span = tracing::trace_span!("sinew::deform_sprites").entered();
    let time = clock.time;
    let one = |e: Entity,
               sprite: &Sprite,
               targets: &HandleTargets,
               stack: &mut DeformerStack,
               out: &mut DeformedMesh,
               image: Option<&mut SpriteImage>| {
        out.updated = false;
        // A sprite adopted by a GPU backend (`DeformBackend::External`) is deformed there; its
        // image, if any, is still warped here.
        if stack.backend == DeformBackend::Cpu {
            for s in &mut stack.stages {
                if let Deformer::Warp(w) = s {
                    if w.targets.len() == targets.0.len() {
                        w.targets.copy_from_slice(&targets.0);
                    } else {
                        tracing::warn!(sprite = ?e, mesh = sprite.mesh.name, expected = w.targets.len(), found = targets.0.len(), "handle target count does not match the warp; targets kept");
                    }
                }
            }
            let ctx = DeformContext {
                mesh: &sprite.mesh,
                model_pose: &[],
                palette: None,
                morph_weights: &[],
                time,
            };
            match stack.run(&ctx, &mut out.streams) {
                Ok(()) => {
                    out.updated = true;
                    out.generation += 1;
                }
                Err(err) => {
                    tracing::warn!(sprite = ?e, mesh = sprite.mesh.name, error = %err, "sprite deformer failed; output not updated")
                }
            }
        }
        if let Some(img) = image
            && img.last != targets.0
        {
            let SpriteImage {
                warp,
                source,
                output,
                ..
            } = img;
            match warp.warp(&targets.0, source, output) {
                Ok(()) => {
                    img.last.clone_from(&targets.0);
                    img.generation += 1;
                }
                Err(err) => {
                    tracing::warn!(sprite = ?e, error = %err, "image warp failed; image not updated")
                }
            }
        }
    };
    let Ok(tables) = q.contiguous_iter_mut() else {
        for (e, sprite, targets, mut stack, mut out, image) in &mut q {
            one(
                e,
                sprite,
                targets,
                &mut stack,
                &mut out,
                image.map(Mut::into_inner),
            );
        }
        return;
    };
    for (es, sprites, targets, mut stacks, mut outs, mut images) in tables {
        let stacks = SplitMut::new(&mut stacks);
        let outs = SplitMut::new(&mut outs);
        let images = images.as_mut().map(|c| SplitMut::new(c));
        pool.for_each_chunk(es.len(), pool.chunk_size(es.len(), 1).min(4), |r| {
            // SAFETY: the ranges of one `for_each_chunk` are disjoint.
            let (stacks, outs, mut images) = unsafe {
                (
                    stacks.part(r.clone()),
                    outs.part(r.clone()),
                    images.as_ref().map(|s| s.part(r.clone())),
                )
            };
            for (k, (stack, out)) in stacks.iter_mut().zip(outs).enumerate() {
                let i = r.start + k;
                let image = images.as_mut().map(|s| &mut s[k]);
                one(es[i], &sprites[i], &targets[i], stack, out, image);
            }
        });
    }
}
