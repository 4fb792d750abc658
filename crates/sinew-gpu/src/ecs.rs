//! The GPU backend of `sinew-ecs`'s deformer stack: mesh entities handed to a [`GpuBackend`]
//! are marked [`DeformBackend::External`] (the CPU Deform set skips them) and deformed here, in
//! one [`DeformBatch`], from the palettes and morph weights the CPU sets computed this frame.
//!
//! Per frame: run the schedule, then [`GpuBackend::run`]; draw from [`GpuBackend::batch`]'s
//! output buffer with each mesh's [`GpuBackend::vertices`] range. The stack's morph, skin
//! (and its LBS/DQS/CoR choice, switchable at run time; CoR centres are computed at adoption),
//! lattice and warp stages are honoured, in that order — the CPU chain's — with one dispatch
//! per stage for every adopted mesh, and each per-frame input (all palettes, all morph
//! weights, all lattice displacements, all warp targets) uploaded in one `write_buffer` for
//! the whole batch ([`DeformBatch::frame_stats`]):
//!
//! - a [`Deformer::Rigid`] stage (an unskinned mesh placed by its joint, `ModelPose[joint]`)
//!   runs as a one-influence LBS skin over a one-entry palette holding that joint's model
//!   matrix (normals by its inverse transpose, as on the CPU), uploaded every frame;
//! - a [`Deformer::Lattice`] stage binds on the GPU with `sinew_deform::lattice`'s rule
//!   (points outside the box unchanged): [`LatticeBind::Once`] to the stage's input at the
//!   first frame (and again when the lattice is moved), [`LatticeBind::EachFrame`] every frame;
//!   its `lattice` (displacements and placement) is uploaded every frame, so editing it between
//!   frames works as on the CPU. With [`LatticeShapeKeys`](sinew_ecs::LatticeShapeKeys), the
//!   displacements uploaded are the keys applied (on the CPU, `LatticeShapeKeys::apply`) to the
//!   character's morph weights of this frame; the stage's own `lattice` is left as it is;
//! - a [`Deformer::Warp`] stage ([`WarpStage`](sinew_ecs::WarpStage), 2D MLS of the xy) binds
//!   each vertex to the stage's input xy at the first GPU frame, as the CPU stage binds to its
//!   first input, and maps it every frame for the handle targets uploaded that frame: a
//!   character mesh's from the stage's `targets`; a [`Sprite`]'s from its [`HandleTargets`]
//!   (when their count matches the stage's, otherwise the stage's, as the CPU sprite system
//!   does). Sprites (no character) may have lattice and warp stages only. The CPU sprite
//!   system skips an adopted sprite's stack (its [`DeformedMesh`] is not written on the CPU);
//! - a sprite with a [`SpriteImage`] also gets its image warped on the GPU
//!   ([`GpuImageWarp`], built at adoption from the component's CPU `ImageWarp` and source, by
//!   the same pixel rule): each [`GpuBackend::run`] where the sprite's [`HandleTargets`] moved
//!   (the CPU system's trigger) records the grid's warp dispatch and raster pass, submitted
//!   with the batch; read it with [`GpuBackend::image`]. Targets the CPU image warp would
//!   reject (count, outside the image) are skipped with a warning, as there. The CPU sprite
//!   system does not look at the backend for images, so `SpriteImage::output` is still
//!   written on the CPU as well;
//! - tangents (xyz, handedness w), when the mesh has them, go through every stage as on the
//!   CPU and come out in the batch's tangent region ([`DeformBatch::tangent_offset`],
//!   [`DeformBatch::read_back_tangents`]); morph targets' tangent deltas are added.
//!
//! Refused, naming the mesh: stages in another order (e.g. a lattice before skinning), more
//! than one lattice or warp stage, both skinning and rigid placement, custom stages, and
//! morph, skin or rigid stages on a sprite.
//!
//! [`DeformedMesh`]: sinew_ecs::DeformedMesh

use std::collections::HashMap;
use std::ops::Range;

use glam::{Vec2, Vec3, Vec4};
use sinew_deform::lattice::Lattice;
use sinew_deform::warp::MlsMethod;
use sinew_ecs::bevy_ecs::prelude::{Entity, World};
use sinew_ecs::{
    CharacterMesh, CharacterPose, DeformBackend, Deformer, DeformerStack, ExtractedFrame,
    HandleTargets, LatticeBind, MeshAsset, ModelPose, SkinPalettes, Sprite, SpriteImage,
};
use sinew_math::SkinPalette;

use crate::{
    DeformBatch, Deformers, GpuContext, GpuError, GpuImageWarp, LatticeBindMode, LatticeDesc,
    MeshDesc, MorphDesc, SkinDesc, WarpDesc,
};

/// Mesh entities deformed on the GPU (see the module docs).
#[derive(Default)]
pub struct GpuBackend {
    batch: Option<DeformBatch>,
    members: Vec<Entity>,
    index: HashMap<Entity, usize>,
    /// Per member, the joint that places it when its stack is rigid.
    rigid: Vec<Option<u16>>,
    /// Per member, whether it is a sprite (no character; run every frame).
    sprite: Vec<bool>,
    /// One-entry palette a rigid member's joint matrix is staged in (reused).
    rigid_palette: Option<SkinPalette>,
    /// Per member with lattice shape keys: the lattice they are applied to and its
    /// displacements as uploaded (made at first use, reused).
    keyed: Vec<Option<(Lattice, Vec<Vec3>)>>,
    /// Adopted sprites with a [`SpriteImage`]: their GPU image warps.
    images: HashMap<Entity, SpriteImageGpu>,
}

/// A sprite's image warped on the GPU and the targets it was last warped for.
struct SpriteImageGpu {
    warp: GpuImageWarp,
    last: Option<Vec<Vec2>>,
    /// Whether `last` is still to be warped (by the next submit).
    pending: bool,
    generation: u64,
}

/// Owned copies of one mesh's streams, in the layout [`MeshDesc`] borrows.
struct Prepared {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    tangents: Option<Vec<Vec4>>,
    sprite: bool,
    joints: Vec<u16>,
    weights: Vec<f32>,
    influences: usize,
    palette_len: usize,
    skinned: bool,
    /// CoR centres of rotation (skinned meshes with triangles; computed once per binding).
    cor_centres: Option<Vec<Vec3>>,
    rigid: Option<u16>,
    position_deltas: Vec<Vec<Vec3>>,
    normal_deltas: Option<Vec<Vec<Vec3>>>,
    tangent_deltas: Option<Vec<Vec<Vec3>>>,
    lattice: Option<(Lattice, LatticeBind)>,
    warp: Option<(MlsMethod, f32, Vec<Vec2>)>,
}

impl GpuBackend {
    /// An empty backend.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves `meshes` (mesh entities of characters, or sprite entities) to the GPU, after
    /// those already adopted: marks their stacks external and rebuilds the batch once (the
    /// meshes adopted before keep the points their warp stages and once-bound lattices bound;
    /// [`DeformBatch::keep_bindings_from`]).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the entity for one that is neither a character mesh nor a
    /// sprite, a stack with stages the GPU path does not run, or what [`DeformBatch::new`]
    /// rejects.
    pub fn adopt(
        &mut self,
        ctx: &GpuContext,
        deformers: &Deformers,
        world: &mut World,
        meshes: &[Entity],
    ) -> Result<(), GpuError> {
        let _span = tracing::info_span!("gpu_backend_adopt", meshes = meshes.len()).entered();
        let mut members = self.members.clone();
        for &e in meshes {
            if !self.index.contains_key(&e) && !members.contains(&e) {
                members.push(e);
            }
        }
        let mut prepared = Vec::with_capacity(members.len());
        for &e in &members {
            prepared.push(prepare(world, e)?);
        }
        let descs: Vec<MeshDesc<'_>> = prepared
            .iter()
            .map(|p| MeshDesc {
                positions: &p.positions,
                normals: &p.normals,
                tangents: p.tangents.as_deref(),
                morph: (!p.position_deltas.is_empty()).then_some(MorphDesc {
                    position_deltas: &p.position_deltas,
                    normal_deltas: p.normal_deltas.as_deref(),
                    tangent_deltas: p.tangent_deltas.as_deref(),
                }),
                skin: p.skinned.then_some(SkinDesc {
                    influences: p.influences,
                    joints: &p.joints,
                    weights: &p.weights,
                    palette_len: p.palette_len,
                    cor_centres: p.cor_centres.as_deref(),
                }),
                lattice: p.lattice.as_ref().map(|(lattice, bind)| LatticeDesc {
                    lattice,
                    bind: match bind {
                        LatticeBind::Once => LatticeBindMode::Once,
                        LatticeBind::EachFrame => LatticeBindMode::EachFrame,
                    },
                }),
                warp: p.warp.as_ref().map(|(method, alpha, rest)| WarpDesc {
                    method: *method,
                    alpha: *alpha,
                    rest_handles: rest,
                }),
            })
            .collect();
        let mut batch = DeformBatch::new(ctx, deformers, &descs)?;
        if let Some(old) = &self.batch {
            // The members adopted before come first, with the same meshes: their warps and
            // lattices bound once keep their first binding, as the CPU stages do.
            batch.keep_bindings_from(ctx, old, self.members.len());
        }
        for &e in &members {
            if let Some(mut stack) = world.get_mut::<DeformerStack>(e) {
                stack.backend = DeformBackend::External;
            }
        }
        self.index = members.iter().enumerate().map(|(i, &e)| (e, i)).collect();
        self.rigid = prepared.iter().map(|p| p.rigid).collect();
        self.sprite = prepared.iter().map(|p| p.sprite).collect();
        self.keyed.resize_with(members.len(), || None);
        for (&e, p) in members.iter().zip(&prepared) {
            if !p.sprite || self.images.contains_key(&e) {
                continue;
            }
            if let Some(img) = world.get::<SpriteImage>(e) {
                let warp = GpuImageWarp::new(ctx, deformers, &img.warp, img.source.as_raw())
                    .map_err(|err| {
                        GpuError::Invalid(format!("sprite entity {e:?}: its image: {err}"))
                    })?;
                self.images.insert(
                    e,
                    SpriteImageGpu {
                        warp,
                        last: None,
                        pending: false,
                        generation: 0,
                    },
                );
            }
        }
        self.members = members;
        self.batch = Some(batch);
        Ok(())
    }

    /// Uploads this frame's palettes, morph weights, skinning methods, lattices and warp
    /// targets of the adopted meshes the last schedule run evaluated
    /// (`ExtractedFrame::external_meshes`) and of every adopted sprite, and dispatches the
    /// batch. Returns how many meshes and sprites were updated. Despawned meshes, sprites and
    /// characters are skipped (their instances keep the last output).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when a palette, morph weight or warp target count does not fit
    /// its instance, a warp target is not finite, or a lattice's resolution or basis changed
    /// since adoption.
    pub fn run(&mut self, ctx: &GpuContext, world: &World) -> Result<usize, GpuError> {
        let _span = tracing::trace_span!("gpu_backend_run").entered();
        let Some(batch) = &mut self.batch else {
            return Ok(0);
        };
        let mut updated = 0;
        for (i, &e) in self.members.iter().enumerate() {
            if !self.sprite[i] {
                continue;
            }
            let (Some(sprite), Some(stack)) =
                (world.get::<Sprite>(e), world.get::<DeformerStack>(e))
            else {
                continue;
            };
            let handles = world.get::<HandleTargets>(e);
            for s in &stack.stages {
                match s {
                    Deformer::Warp(w) => {
                        // The CPU sprite system's rule: the entity's targets when they fit.
                        let targets = match handles {
                            Some(h) if h.0.len() == w.targets.len() => &h.0,
                            _ => &w.targets,
                        };
                        batch.set_warp_targets(i, targets).map_err(|err| {
                            GpuError::Invalid(format!(
                                "sprite entity {e:?} (`{}`): {err}",
                                sprite.mesh.name
                            ))
                        })?;
                    }
                    Deformer::Lattice(l) => batch.set_lattice(i, &l.lattice)?,
                    _ => {}
                }
            }
            updated += 1;
        }
        let Some(frame) = world.get_resource::<ExtractedFrame>() else {
            let images = self.images_moved(world);
            if updated > 0 || images {
                self.submit(ctx, updated > 0);
            }
            return Ok(updated);
        };
        for &e in &frame.external_meshes {
            let Some(&i) = self.index.get(&e) else {
                continue;
            };
            let (Some(cm), Some(stack)) =
                (world.get::<CharacterMesh>(e), world.get::<DeformerStack>(e))
            else {
                continue;
            };
            if let Some(j) = self.rigid[i] {
                let Some(m) = world
                    .get::<ModelPose>(cm.character)
                    .and_then(|p| p.0.get(j as usize))
                else {
                    continue;
                };
                let palette = self
                    .rigid_palette
                    .get_or_insert_with(|| SkinPalette::with_len(1));
                palette.set_from_matrices(std::slice::from_ref(m));
                batch.set_palette(i, palette)?;
            } else if let Some((s, _)) = &cm.mesh.skin {
                let Some(palette) = world
                    .get::<SkinPalettes>(cm.character)
                    .and_then(|p| p.0.get(*s))
                else {
                    continue;
                };
                batch.set_palette(i, palette)?;
                if let Some(m) = stack.skin_method() {
                    batch.set_method(i, m)?;
                }
            }
            if let Some(targets) = &cm.mesh.morph {
                let first = cm.mesh.morph_offset;
                let Some(w) = world
                    .get::<CharacterPose>(cm.character)
                    .and_then(|p| p.0.morph_weights.get(first..first + targets.len()))
                else {
                    continue;
                };
                batch.set_morph_weights(i, w)?;
            }
            if let Some(stage) = stack.stages.iter().find_map(|s| match s {
                Deformer::Lattice(l) => Some(l),
                _ => None,
            }) {
                batch.set_lattice(i, &stage.lattice)?;
                if let Some(keys) = &stage.shape_keys {
                    let weights = world
                        .get::<CharacterPose>(cm.character)
                        .map_or(&[][..], |p| &p.0.morph_weights[..]);
                    let (lattice, disp) =
                        self.keyed[i].get_or_insert_with(|| (stage.lattice.clone(), Vec::new()));
                    keys.apply(weights, lattice).map_err(|err| {
                        GpuError::Invalid(format!("mesh entity {e:?} (`{}`): {err}", cm.mesh.name))
                    })?;
                    disp.clear();
                    disp.extend(lattice.displacements().iter().map(|d| Vec3::from(*d)));
                    batch.set_lattice_displacements(i, disp)?;
                }
            }
            if let Some(w) = stack.stages.iter().find_map(|s| match s {
                Deformer::Warp(w) => Some(w),
                _ => None,
            }) {
                batch.set_warp_targets(i, &w.targets).map_err(|err| {
                    GpuError::Invalid(format!("mesh entity {e:?} (`{}`): {err}", cm.mesh.name))
                })?;
            }
            updated += 1;
        }
        self.images_moved(world);
        self.submit(ctx, true);
        Ok(updated)
    }

    /// Stores, for each adopted sprite image whose targets moved since its last GPU warp (and
    /// that the CPU rule accepts), the targets to warp for; returns whether there is any.
    fn images_moved(&mut self, world: &World) -> bool {
        let mut any = false;
        for (&e, img) in &mut self.images {
            let (Some(targets), Some(cpu)) =
                (world.get::<HandleTargets>(e), world.get::<SpriteImage>(e))
            else {
                continue;
            };
            if img.last.as_ref() == Some(&targets.0) {
                continue;
            }
            let (w, h) = img.warp.size();
            let max = Vec2::new((w - 1) as f32, (h - 1) as f32);
            let outside = targets
                .0
                .iter()
                .position(|p| !(p.cmpge(Vec2::ZERO).all() && p.cmple(max).all()));
            if targets.0.len() != cpu.warp.mls().handle_count() || outside.is_some() {
                tracing::warn!(sprite = ?e, targets = targets.0.len(), handles = cpu.warp.mls().handle_count(), outside = ?outside, "image warp targets rejected; GPU image not updated");
                continue;
            }
            img.last = Some(targets.0.clone());
            img.pending = true;
            any = true;
        }
        any
    }

    /// Records the batch (when `batch`) and every image warp marked by
    /// [`GpuBackend::images_moved`] this run into one encoder and submits it.
    fn submit(&mut self, ctx: &GpuContext, batch: bool) {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("gpu_backend"),
            });
        if batch && let Some(b) = &mut self.batch {
            b.encode(ctx, &mut encoder);
        }
        for (e, img) in &mut self.images {
            if !img.pending {
                continue;
            }
            img.pending = false;
            let Some(targets) = &img.last else {
                continue;
            };
            match img.warp.encode(ctx, &mut encoder, targets) {
                Ok(()) => img.generation += 1,
                Err(err) => {
                    tracing::warn!(sprite = ?e, error = %err, "GPU image warp failed; image not updated")
                }
            }
        }
        ctx.queue.submit([encoder.finish()]);
    }

    /// The batch (its output buffer holds every adopted mesh's deformed vertices).
    pub fn batch(&self) -> Option<&DeformBatch> {
        self.batch.as_ref()
    }

    /// Batch instance of an adopted mesh entity.
    pub fn instance_of(&self, mesh: Entity) -> Option<usize> {
        self.index.get(&mesh).copied()
    }

    /// Vertex range of an adopted mesh in the batch's output (the `base_vertex` to draw with).
    pub fn vertices(&self, mesh: Entity) -> Option<Range<u32>> {
        let i = self.instance_of(mesh)?;
        Some(self.batch.as_ref()?.instances().get(i)?.vertices.clone())
    }

    /// The GPU image warp of an adopted sprite with a [`SpriteImage`] (its output holds the
    /// image warped for the sprite's targets at the last [`GpuBackend::run`] that moved them)
    /// and how many times it has been warped.
    pub fn image(&self, sprite: Entity) -> Option<(&GpuImageWarp, u64)> {
        self.images.get(&sprite).map(|i| (&i.warp, i.generation))
    }

    /// Adopted mesh entities, in instance order.
    pub fn meshes(&self) -> &[Entity] {
        &self.members
    }
}

fn prepare(world: &World, e: Entity) -> Result<Prepared, GpuError> {
    let bad = |what: String| GpuError::Invalid(format!("mesh entity {e:?}: {what}"));
    let (mesh, sprite): (&MeshAsset, bool) = match world.get::<CharacterMesh>(e) {
        Some(cm) => (&cm.mesh, false),
        None => match world.get::<Sprite>(e) {
            Some(s) => (&s.mesh, true),
            None => return Err(bad("not a character mesh or sprite".into())),
        },
    };
    let stack = world
        .get::<DeformerStack>(e)
        .ok_or_else(|| bad("has no deformer stack".into()))?;
    // The GPU chain is morph → skin (or rigid) → lattice → warp, each at most once.
    let mut last = None;
    let mut lattice = None;
    let mut warp = None;
    for s in &stack.stages {
        let rank = match s {
            Deformer::Morph => 0,
            Deformer::Skin(_) | Deformer::Rigid => 1,
            Deformer::Lattice(l) => {
                lattice = Some((l.lattice.clone(), l.bind));
                2
            }
            Deformer::Warp(w) => {
                warp = Some((w.method(), w.alpha(), w.rest_handles.clone()));
                3
            }
            _ => {
                return Err(bad(format!(
                    "stage `{}` of mesh `{}` has no GPU path (morph, skin, rigid, lattice and warp only)",
                    s.name(),
                    mesh.name
                )));
            }
        };
        if sprite && rank < 2 {
            return Err(bad(format!(
                "stage `{}` of sprite `{}` needs a character to drive it (a sprite runs lattice and warp stages only)",
                s.name(),
                mesh.name
            )));
        }
        if last.is_some_and(|l| l >= rank) {
            return Err(bad(format!(
                "stage `{}` of mesh `{}` comes after a stage the GPU runs after it (its order is morph → skin → lattice → warp, rigid placement in place of skin, each once)",
                s.name(),
                mesh.name
            )));
        }
        last = Some(rank);
    }
    let n = mesh.vertex_count();
    let normals = mesh.normals.clone().unwrap_or_else(|| vec![Vec3::Z; n]);
    let rigid = if stack.stages.iter().any(|s| matches!(s, Deformer::Rigid)) {
        Some(mesh.joint.ok_or_else(|| {
            bad(format!(
                "mesh `{}` has a rigid stage but no joint to place it",
                mesh.name
            ))
        })?)
    } else {
        None
    };
    let (joints, weights, influences, palette_len, skinned) = match &mesh.skin {
        _ if rigid.is_some() => (vec![0; n], vec![1.0; n], 1, 1, true),
        Some((_, b)) if stack.skin_method().is_some() => (
            b.joints().to_vec(),
            b.weights().to_vec(),
            b.influences(),
            b.palette_len(),
            true,
        ),
        _ => (Vec::new(), Vec::new(), 0, 0, false),
    };
    // CoR centres for every skinned mesh, so the method can be switched to CoR at run time.
    let cor_centres = match &mesh.skin {
        Some((_, b)) if skinned && rigid.is_none() => {
            sinew_ecs::character::bind_cor(mesh, b)
                .map_err(|err| bad(format!("mesh `{}`: {err}", mesh.name)))?;
            b.cor_centres().map(<[Vec3]>::to_vec)
        }
        _ => None,
    };
    let uses_morph = stack.stages.iter().any(|s| matches!(s, Deformer::Morph));
    let (mut position_deltas, mut normal_deltas, mut tangent_deltas) =
        (Vec::new(), Vec::new(), Vec::new());
    if let (true, Some(t)) = (uses_morph, &mesh.morph) {
        for d in t.targets() {
            position_deltas.push(d.positions.clone().unwrap_or_else(|| vec![Vec3::ZERO; n]));
            normal_deltas.push(d.normals.clone().unwrap_or_else(|| vec![Vec3::ZERO; n]));
            tangent_deltas.push(d.tangents.clone().unwrap_or_else(|| vec![Vec3::ZERO; n]));
        }
    }
    let any_deltas = |f: fn(&sinew_deform::morph::MorphDeltas) -> bool| {
        mesh.morph
            .as_ref()
            .is_some_and(|t| t.targets().iter().any(f))
    };
    let any_normal_deltas = any_deltas(|d| d.normals.is_some());
    let any_tangent_deltas = any_deltas(|d| d.tangents.is_some());
    Ok(Prepared {
        positions: mesh.positions.clone(),
        normals,
        tangents: mesh.tangents.clone(),
        sprite,
        joints,
        weights,
        influences,
        palette_len,
        skinned,
        cor_centres,
        rigid,
        position_deltas,
        normal_deltas: (uses_morph && any_normal_deltas).then_some(normal_deltas),
        tangent_deltas: (uses_morph && any_tangent_deltas && mesh.tangents.is_some())
            .then_some(tangent_deltas),
        lattice,
        warp,
    })
}
