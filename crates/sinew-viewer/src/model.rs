//! A glTF model as one character of a `sinew_ecs::Runtime`, its meshes deformed by
//! `sinew_gpu::ecs::GpuBackend` (or, switched to the CPU, by the Runtime's Deform set) and drawn
//! straight from the backend's batch output (or from a buffer of the CPU streams laid out the
//! same way).
//!
//! Every mesh of the character (`CharacterModel::from_gltf`: skinned primitives bound to their
//! skin, the others placed rigidly by their node) gets its default chain plus a lattice stage
//! in model space ([`Cage`]), bound every frame: moving the cage's points between frames bends
//! whatever is inside it. Shared by the viewer and `sinew render`.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context as _;
use glam::{Mat4, Vec3};
use sinew_deform::lattice::{Lattice, LatticeBasis};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::bevy_ecs::prelude::Entity;
use sinew_ecs::{
    AnimationPlayer, CharacterModel, DeformBackend, Deformer, DeformerStack, LatticeBind,
    LatticeStage, MeshMode, Runtime, RuntimeConfig, SinewClock, SpawnParams, Streams, Topology,
};
use sinew_gpu::ecs::GpuBackend;
use sinew_gpu::{
    Deformers, DrawMesh, GltfMaterials, GpuContext, GpuVertex, Ground, LineVertex, MeshLook,
};

pub use crate::cage::Cage;

/// One drawn mesh (a triangle primitive of the glTF).
pub struct Part {
    /// The mesh entity in the Runtime.
    pub entity: Entity,
    /// Index in the character model's meshes.
    pub mesh: usize,
    /// Triangle indices (the file's, or 0..n).
    pub indices: Vec<u32>,
    index_buffer: sinew_gpu::wgpu::Buffer,
    /// glTF material index and the static vertex attributes (texture coordinates, colours,
    /// tangents) its textures read; `None` until materials are set.
    look: Option<(Option<usize>, sinew_gpu::wgpu::Buffer, Vec3)>,
}

/// A loaded model: one character in a Runtime, its meshes adopted by the GPU backend.
pub struct GpuModel {
    /// The character model (skeleton, skins, clips, meshes).
    pub model: Arc<CharacterModel>,
    /// The Runtime the character lives in.
    pub runtime: Runtime,
    /// The character entity.
    pub character: Entity,
    /// Every mesh entity of the character, in model order.
    pub meshes: Vec<Entity>,
    /// Drawn meshes (triangle lists).
    pub parts: Vec<Part>,
    /// The GPU backend that deforms the meshes while [`GpuModel::gpu`] is on.
    pub backend: GpuBackend,
    /// The lattice cage (model space) copied into every mesh's lattice stage each frame.
    pub cage: Cage,
    method: SkinMethod,
    gpu: bool,
    bounds: (Vec3, Vec3),
    cpu_vertices: Vec<GpuVertex>,
    cpu_buffer: Option<sinew_gpu::wgpu::Buffer>,
    /// The glTF file's materials on the GPU (textures uploaded once, shared by every part).
    pub materials: Option<Arc<GltfMaterials>>,
    /// Draw the materials (`false`: every part in the flat colour given to
    /// [`GpuModel::draw_meshes`]).
    pub textured: bool,
    /// Draw a ground grid at the model's feet ([`GpuModel::dress`]).
    pub grid: bool,
}

/// Bounds of the meshes' rest positions in model space (skinned meshes: their bind-space
/// positions; rigid ones placed by their joint's rest model matrix).
fn rest_bounds(model: &CharacterModel) -> (Vec3, Vec3) {
    let rest = model.skeleton.rest_model();
    let mut lo = Vec3::splat(f32::MAX);
    let mut hi = Vec3::splat(f32::MIN);
    for mesh in &model.meshes {
        let m = match (&mesh.skin, mesh.joint) {
            (None, Some(j)) => rest.get(j as usize).copied().unwrap_or_default(),
            _ => glam::Affine3A::IDENTITY,
        };
        for v in &mesh.positions {
            let w = m.transform_point3(*v);
            lo = lo.min(w);
            hi = hi.max(w);
        }
    }
    (lo, hi)
}

/// Smooth per-vertex normals from triangles (area weighted), +Y where undefined.
pub fn smooth_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
        if a.max(b).max(c) >= positions.len() {
            continue;
        }
        let f = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
        n[a] += f;
        n[b] += f;
        n[c] += f;
    }
    n.iter()
        .map(|v| v.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

impl GpuModel {
    /// Loads a `.gltf`/`.glb` and uploads it.
    ///
    /// # Errors
    /// Import errors (naming the file), a model without triangle meshes, or GPU input errors.
    pub fn load(ctx: &GpuContext, deformers: &Deformers, path: &Path) -> anyhow::Result<Self> {
        let mut g =
            sinew_gltf::load(path).with_context(|| format!("loading {}", path.display()))?;
        // Lighting needs normals: triangle primitives without any get smooth ones (rest pose),
        // which both deformation paths then carry along.
        for mesh in &mut g.meshes {
            for prim in &mut mesh.primitives {
                if prim.normals.is_none() && prim.mode == sinew_gltf::PrimitiveMode::Triangles {
                    let indices = prim
                        .indices
                        .clone()
                        .unwrap_or_else(|| (0..prim.positions.len() as u32).collect());
                    prim.normals = Some(smooth_normals(&prim.positions, &indices));
                }
            }
        }
        // Normal maps need tangents: MikkTSpace where the file has none.
        sinew_gltf::material::add_missing_tangents(&mut g);
        let name = path
            .file_name()
            .map_or_else(|| g.name.clone(), |n| n.to_string_lossy().into_owned());
        let model = CharacterModel::from_gltf(&g, &name)
            .with_context(|| format!("converting {}", path.display()))?;
        let mut me = Self::new(ctx, deformers, model)?;
        me.set_materials(ctx, &g.materials)
            .with_context(|| format!("{}: materials", path.display()))?;
        Ok(me)
    }

    /// Uploads a glTF file's materials and gives every part drawn from one of its primitives
    /// that primitive's material and vertex attributes.
    ///
    /// # Errors
    /// What the GPU refuses (a texture over the size limit, naming it).
    pub fn set_materials(
        &mut self,
        ctx: &GpuContext,
        materials: &sinew_gltf::Materials,
    ) -> anyhow::Result<()> {
        let gpu = Arc::new(GltfMaterials::new(ctx, materials)?);
        for p in &mut self.parts {
            let mesh = &self.model.meshes[p.mesh];
            let look = mesh
                .source
                .and_then(|s| materials.primitive(s.mesh, s.primitive));
            let attrs = sinew_gpu::vertex_attributes(
                &mesh.name,
                mesh.vertex_count(),
                look,
                mesh.tangents.as_deref(),
            );
            let b = &mesh.rest_bounds;
            p.look = Some((
                look.and_then(|l| l.material),
                sinew_gpu::attribute_buffer(ctx, &attrs),
                (b.min + b.max) * 0.5,
            ));
        }
        self.materials = Some(gpu);
        Ok(())
    }

    /// Spawns `model` as one character (rest pose; LBS) and adopts its meshes on the GPU.
    ///
    /// # Errors
    /// A model without triangle meshes, or what the GPU backend refuses (naming the mesh).
    pub fn new(
        ctx: &GpuContext,
        deformers: &Deformers,
        model: Arc<CharacterModel>,
    ) -> anyhow::Result<Self> {
        let _span = tracing::info_span!("gpu_model", model = %model.name).entered();
        let mut runtime = Runtime::new(RuntimeConfig::default())?;
        let character = runtime.spawn(
            &model,
            &SpawnParams {
                clip: None,
                meshes: MeshMode::Cpu(SkinMethod::Lbs),
                ..SpawnParams::default()
            },
        )?;
        let meshes = runtime.meshes(character).to_vec();
        let bounds = rest_bounds(&model);
        let cage = Cage::around(bounds.0, bounds.1, [3, 3, 3]);
        let lattice = Lattice::from_bounds(cage.lo, cage.hi, cage.res, LatticeBasis::Bernstein)?;
        let mut parts = Vec::new();
        for (i, (&e, mesh)) in meshes.iter().zip(&model.meshes).enumerate() {
            let mut stack = runtime
                .world_mut()
                .get_mut::<DeformerStack>(e)
                .context("mesh entity without a deformer stack")?;
            stack
                .stages
                .push(Deformer::Lattice(Box::new(LatticeStage::new(
                    lattice.clone(),
                    LatticeBind::EachFrame,
                ))));
            if mesh.topology != Topology::Triangles {
                tracing::warn!(model = %model.name, mesh = %mesh.name, topology = ?mesh.topology, "only triangle lists are drawn; mesh deformed but not drawn");
                continue;
            }
            let indices = if mesh.indices.is_empty() {
                (0..mesh.vertex_count() as u32).collect()
            } else {
                mesh.indices.clone()
            };
            parts.push(Part {
                entity: e,
                mesh: i,
                index_buffer: sinew_gpu::index_buffer(ctx, &indices),
                indices,
                look: None,
            });
        }
        anyhow::ensure!(
            !parts.is_empty(),
            "{}: no triangle meshes to draw",
            model.name
        );
        let mut backend = GpuBackend::new();
        backend
            .adopt(ctx, deformers, runtime.world_mut(), &meshes)
            .with_context(|| format!("{}: GPU upload", model.name))?;
        let mut me = Self {
            model,
            runtime,
            character,
            meshes,
            parts,
            backend,
            cage,
            method: SkinMethod::Lbs,
            gpu: true,
            bounds,
            cpu_vertices: Vec::new(),
            cpu_buffer: None,
            materials: None,
            textured: true,
            grid: true,
        };
        me.set_pose(ctx, None, 0.0)?;
        Ok(me)
    }

    /// Index of the clip named `name` (or given as a number); `None` → the first clip, if any.
    ///
    /// # Errors
    /// When no clip has that name; the message lists the clips.
    pub fn clip_index(&self, name: Option<&str>) -> anyhow::Result<Option<usize>> {
        let clips = &self.model.clips;
        let Some(name) = name else {
            return Ok((!clips.is_empty()).then_some(0));
        };
        if let Some(i) = self.model.clip_index(name) {
            return Ok(Some(i));
        }
        if let Ok(i) = name.parse::<usize>()
            && i < clips.len()
        {
            return Ok(Some(i));
        }
        let names: Vec<&str> = clips.iter().map(|c| c.name()).collect();
        anyhow::bail!("{}: no clip {name:?}; clips are {names:?}", self.model.name)
    }

    /// The character's player.
    pub fn player(&self) -> &AnimationPlayer {
        self.runtime
            .world()
            .get::<AnimationPlayer>(self.character)
            .expect("the character has a player")
    }

    /// The character's player, to play, pause, seek or change speed (takes effect at the
    /// next [`GpuModel::step`]).
    pub fn player_mut(&mut self) -> sinew_ecs::bevy_ecs::prelude::Mut<'_, AnimationPlayer> {
        self.runtime
            .player_mut(self.character)
            .expect("the character has a player")
    }

    /// Plays `clip` from its start (`None`: the rest pose), keeping speed and pause.
    pub fn play(&mut self, clip: Option<usize>) {
        let (speed, paused) = (self.player().speed(), self.player().is_paused());
        let clips = self.model.clips.clone();
        let mut p = self.player_mut();
        match clip {
            Some(c) => p.play(c),
            None => *p = AnimationPlayer::new(clips, None, 0.0),
        }
        let mut p = self.player_mut();
        p.set_speed(speed);
        if paused {
            p.pause();
        }
    }

    /// Holds `clip` at clip time `t` (rest pose for `None`) and evaluates the frame.
    ///
    /// # Errors
    /// A clip index outside the model, a non-finite time, or GPU input errors.
    pub fn set_pose(
        &mut self,
        ctx: &GpuContext,
        clip: Option<usize>,
        t: f32,
    ) -> anyhow::Result<()> {
        if let Some(c) = clip {
            anyhow::ensure!(
                c < self.model.clips.len(),
                "{}: clip {c} is outside its {} clips",
                self.model.name,
                self.model.clips.len()
            );
        }
        anyhow::ensure!(
            t.is_finite(),
            "{}: clip time {t} is not finite",
            self.model.name
        );
        if self.player().clip() != clip {
            self.play(clip);
        }
        let mut p = self.player_mut();
        p.seek(t);
        p.pause();
        self.step(ctx, 0.0)
    }

    /// Runs one Runtime frame of `dt` seconds (the player's speed and pause apply), with the
    /// cage copied into every lattice stage first, then the GPU backend (when on).
    ///
    /// # Errors
    /// Non-finite cage displacements, or GPU input errors.
    pub fn step(&mut self, ctx: &GpuContext, dt: f32) -> anyhow::Result<()> {
        let _span = tracing::trace_span!("model_step").entered();
        for &e in &self.meshes {
            if let Some(mut stack) = self.runtime.world_mut().get_mut::<DeformerStack>(e) {
                for s in &mut stack.stages {
                    if let Deformer::Lattice(l) = s {
                        l.lattice.set_displacements(&self.cage.disp)?;
                    }
                }
            }
        }
        self.runtime.world_mut().resource_mut::<SinewClock>().dt = dt.max(0.0);
        self.runtime.run_frame();
        if self.gpu {
            self.backend.run(ctx, self.runtime.world())?;
        } else {
            self.upload_cpu(ctx);
        }
        Ok(())
    }

    /// Copies the Runtime's deformed streams into the CPU vertex buffer (batch layout).
    fn upload_cpu(&mut self, ctx: &GpuContext) {
        let Some(batch) = self.backend.batch() else {
            return;
        };
        let total = batch.vertex_count() as usize;
        self.cpu_vertices.resize(total, GpuVertex::default());
        for &e in &self.meshes {
            let (Some(r), Some(d)) = (self.backend.vertices(e), self.runtime.deformed(e)) else {
                continue;
            };
            let s = &d.streams;
            for (k, out) in self.cpu_vertices[r.start as usize..r.end as usize]
                .iter_mut()
                .enumerate()
            {
                let n = s.normals.get(k).copied().unwrap_or(Vec3::Z);
                *out = GpuVertex::new(s.positions[k], n);
            }
        }
        let bytes = (total * std::mem::size_of::<GpuVertex>()) as u64;
        if self.cpu_buffer.as_ref().is_none_or(|b| b.size() < bytes) {
            self.cpu_buffer = Some(
                ctx.device
                    .create_buffer(&sinew_gpu::wgpu::BufferDescriptor {
                        label: Some("cpu_vertices"),
                        size: bytes.max(32),
                        usage: sinew_gpu::wgpu::BufferUsages::VERTEX
                            | sinew_gpu::wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    }),
            );
        }
        if let Some(b) = &self.cpu_buffer {
            ctx.queue
                .write_buffer(b, 0, sinew_gpu::vertex_bytes(&self.cpu_vertices));
        }
    }

    /// Deforms on the GPU (`true`, the meshes' stacks External) or leaves the meshes to the
    /// Runtime's CPU Deform set (`false`); takes effect at the next frame.
    pub fn set_gpu(&mut self, gpu: bool) {
        self.gpu = gpu;
        let backend = if gpu {
            DeformBackend::External
        } else {
            DeformBackend::Cpu
        };
        for &e in &self.meshes {
            if let Some(mut stack) = self.runtime.world_mut().get_mut::<DeformerStack>(e) {
                stack.backend = backend;
            }
        }
    }

    /// Whether the GPU deforms the meshes.
    pub fn gpu(&self) -> bool {
        self.gpu
    }

    /// Chooses the skinning method (LBS, DQS or CoR) of every skinned mesh (CPU and GPU alike).
    pub fn set_method(&mut self, method: SkinMethod) {
        self.method = method;
        for &e in &self.meshes {
            if let Some(mut stack) = self.runtime.world_mut().get_mut::<DeformerStack>(e) {
                stack.set_skin_method(method);
            }
        }
    }

    /// The current skinning method.
    pub fn method(&self) -> SkinMethod {
        self.method
    }

    /// The skinning method the Runtime's deformer stacks hold (the first skinned mesh's), as
    /// opposed to the one last asked for: what scripted runs check.
    pub fn runtime_method(&self) -> Option<SkinMethod> {
        self.meshes
            .iter()
            .find_map(|&e| self.runtime.world().get::<DeformerStack>(e)?.skin_method())
    }

    /// A checksum of every drawn part's current deformed positions (Σ x + 2y + 3z, f64; read
    /// back from the GPU while [`GpuModel::gpu`] is on): equal poses give equal sums, and a
    /// change of skinning method changes it.
    ///
    /// # Errors
    /// Readback failures.
    pub fn position_checksum(&self, ctx: &GpuContext) -> anyhow::Result<f64> {
        let mut sum = 0.0f64;
        for i in 0..self.parts.len() {
            let positions = if self.gpu {
                self.read_back(ctx, i)?.0
            } else {
                self.cpu_streams(i)
                    .map(|s| s.positions.clone())
                    .unwrap_or_default()
            };
            sum += positions
                .iter()
                .map(|p| f64::from(p.x) + 2.0 * f64::from(p.y) + 3.0 * f64::from(p.z))
                .sum::<f64>();
        }
        Ok(sum)
    }

    /// The vertex buffer to draw from: the GPU batch output, or the CPU streams' copy.
    pub fn vertex_buffer(&self) -> Option<&sinew_gpu::wgpu::Buffer> {
        if self.gpu {
            self.backend.batch().map(|b| b.output())
        } else {
            self.cpu_buffer.as_ref()
        }
    }

    /// Draw list of every part (model space: the meshes come out of the chain placed): with
    /// its material when materials are set and [`GpuModel::textured`] is on, else flat `color`.
    pub fn draw_meshes(&self, color: [f32; 4]) -> Vec<DrawMesh<'_>> {
        let Some(vertices) = self.vertex_buffer() else {
            return Vec::new();
        };
        let materials = self.materials.as_deref().filter(|_| self.textured);
        self.parts
            .iter()
            .filter_map(|p| {
                let look = materials
                    .zip(p.look.as_ref())
                    .map(|(m, (i, attributes, c))| MeshLook {
                        material: m.material(*i),
                        attributes,
                        center: *c,
                    });
                Some(DrawMesh {
                    vertices,
                    base_vertex: self.backend.vertices(p.entity)?.start as i32,
                    indices: &p.index_buffer,
                    index_count: p.indices.len() as u32,
                    model: Mat4::IDENTITY,
                    color: if look.is_some() { [1.0; 4] } else { color },
                    look,
                })
            })
            .collect()
    }

    /// Bounds of the current deformed positions of every drawn part (read back from the GPU
    /// while [`GpuModel::gpu`] is on), for framing a camera on the pose.
    ///
    /// # Errors
    /// Readback failures.
    pub fn deformed_bounds(&self, ctx: &GpuContext) -> anyhow::Result<(Vec3, Vec3)> {
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for i in 0..self.parts.len() {
            let positions = if self.gpu {
                self.read_back(ctx, i)?.0
            } else {
                self.cpu_streams(i)
                    .map(|s| s.positions.clone())
                    .unwrap_or_default()
            };
            for p in positions {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        if lo.x > hi.x {
            return Ok(self.bounds);
        }
        Ok((lo, hi))
    }

    /// Sets a scene up around the model: the background gradient and, when
    /// [`GpuModel::grid`] is on, a ground grid under the rest bounds.
    pub fn dress(&self, scene: &mut sinew_gpu::Scene<'_>) {
        scene.background = Some(sinew_gpu::BACKGROUND_GRADIENT);
        scene.ground = self
            .grid
            .then(|| Ground::under(self.bounds.0, self.bounds.1));
    }

    /// Skeleton overlay: a line from every joint to its parent (current model pose).
    pub fn skeleton_lines(&self, color: [f32; 4], out: &mut Vec<LineVertex>) {
        let Some(pose) = self.runtime.model_pose(self.character) else {
            return;
        };
        let skeleton = &self.model.skeleton;
        for j in 0..skeleton.len() {
            if let Some(parent) = skeleton.parent(j)
                && let (Some(a), Some(b)) = (pose.get(parent), pose.get(j))
            {
                for m in [a, b] {
                    out.push(LineVertex {
                        position: Vec3::from(m.translation).to_array(),
                        color,
                    });
                }
            }
        }
    }

    /// Bounds of the rest positions of every mesh, in model space.
    pub fn rest_bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// The CPU-deformed streams of a part (the Runtime's, current while [`GpuModel::gpu`] is off).
    pub fn cpu_streams(&self, part: usize) -> Option<&Streams> {
        let p = self.parts.get(part)?;
        Some(&self.runtime.deformed(p.entity)?.streams)
    }

    /// Reads a part's GPU-deformed positions and normals back (model space).
    ///
    /// # Errors
    /// A part index outside the model, or readback failures.
    pub fn read_back(
        &self,
        ctx: &GpuContext,
        part: usize,
    ) -> anyhow::Result<(Vec<Vec3>, Vec<Vec3>)> {
        let p = self.parts.get(part).with_context(|| {
            format!(
                "{}: part {part} is outside its {} parts",
                self.model.name,
                self.parts.len()
            )
        })?;
        let (batch, i) = self
            .backend
            .batch()
            .zip(self.backend.instance_of(p.entity))
            .context("part not on the GPU")?;
        Ok(batch.read_back(ctx, i)?)
    }
}
