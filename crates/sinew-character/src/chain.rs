//! The deformer chain, defined once: a mesh's ordered stages (morph → skin or rigid placement
//! → lattice → warp, or any custom stage), each reading the previous stage's streams and
//! writing the next (ping-pong buffers, sized once). The ECS Deform set, the
//! [`CharacterInstance`](crate::CharacterInstance), `sinew bake` and the GPU backend all run
//! meshes through [`DeformerStack`].
//!
//! Built-in stages are variants of [`Deformer`]; anything else plugs in through
//! [`MeshDeformer`] as [`Deformer::Custom`] without touching the skinning code. A mesh can
//! also hand its whole stack to another backend (the GPU) with [`DeformBackend::External`]:
//! the CPU Deform set then skips it and Extract still lists it.

use glam::{Affine3A, Mat3, Vec3, Vec4};
use sinew_deform::morph;
use sinew_deform::skin::{self, SkinMethod};
use sinew_math::SkinPalette;

use crate::lattice_stage::LatticeStage;
use crate::model::MeshAsset;

/// Read-only vertex streams handed to a stage (the one view all deformers take).
pub type StreamsRef<'a> = sinew_deform::VertexStreams<'a>;

/// Output vertex streams of a stage: same lengths and same optional streams as its input.
pub type StreamsMut<'a> = sinew_deform::VertexStreamsMut<'a>;

/// What a stage may read about the character that drives the mesh.
#[derive(Clone, Copy, Debug)]
pub struct DeformContext<'a> {
    /// The mesh being deformed (rest streams, binding).
    pub mesh: &'a MeshAsset,
    /// The character's model-space joint matrices.
    pub model_pose: &'a [Affine3A],
    /// The palette of the mesh's skin, when the mesh is skinned.
    pub palette: Option<&'a SkinPalette>,
    /// The character's current morph weights.
    pub morph_weights: &'a [f32],
    /// Global clock, seconds.
    pub time: f64,
}

/// Error reported by a stage; the ECS Deform set logs it (naming the mesh) and keeps the previous
/// frame's output for that mesh.
#[derive(Debug, thiserror::Error)]
#[error("deformer `{stage}`: {message}")]
pub struct DeformerError {
    /// Stage name.
    pub stage: String,
    /// What went wrong.
    pub message: String,
}

/// A deformer that plugs into the stack from outside this crate (lattice, warp, user code).
///
/// `deform` must write every output element, must not allocate once warmed up, and must be
/// deterministic (it may run on any worker thread, one mesh per call).
pub trait MeshDeformer: Send + Sync + 'static {
    /// Name used in messages and spans.
    fn name(&self) -> &str;
    /// Deforms `input` into `output`.
    ///
    /// # Errors
    /// Any [`DeformerError`]; the mesh then keeps its previous output.
    fn deform(
        &mut self,
        ctx: &DeformContext<'_>,
        input: StreamsRef<'_>,
        output: StreamsMut<'_>,
    ) -> Result<(), DeformerError>;
}

/// [`Deformer::Rigid`]: the mesh's joint matrix applied to every stream.
fn rigid(
    ctx: &DeformContext<'_>,
    input: StreamsRef<'_>,
    output: StreamsMut<'_>,
) -> Result<(), DeformerError> {
    let m = ctx
        .mesh
        .joint
        .and_then(|j| ctx.model_pose.get(j as usize))
        .ok_or_else(|| DeformerError {
            stage: "rigid".into(),
            message: format!(
                "mesh `{}`: joint {:?} is not in the model pose ({} joints)",
                ctx.mesh.name,
                ctx.mesh.joint,
                ctx.model_pose.len()
            ),
        })?;
    for (o, v) in output.positions.iter_mut().zip(input.positions) {
        *o = m.transform_point3(*v);
    }
    if let (Some(on), Some(n)) = (output.normals, input.normals) {
        let normal_m = Mat3::from(m.matrix3).inverse().transpose();
        for (o, v) in on.iter_mut().zip(n) {
            *o = (normal_m * *v).normalize_or_zero();
        }
    }
    if let (Some(ot), Some(t)) = (output.tangents, input.tangents) {
        for (o, v) in ot.iter_mut().zip(t) {
            *o = m
                .transform_vector3(v.truncate())
                .normalize_or_zero()
                .extend(v.w);
        }
    }
    Ok(())
}

/// One stage of a [`DeformerStack`].
pub enum Deformer {
    /// The mesh's morph targets, weighted by the character's morph weights (the first
    /// `targets` weights of its pose).
    Morph,
    /// Skinning by the mesh's skin palette, linear blend or dual quaternion (switchable at run
    /// time with [`DeformerStack::set_skin_method`]).
    Skin(SkinMethod),
    /// A free-form lattice.
    Lattice(Box<LatticeStage>),
    /// Places an unskinned mesh by its joint's model matrix ([`MeshAsset::joint`]): the glTF
    /// rule for a mesh node without a skin. Normals by the inverse transpose, renormalised;
    /// tangents by the linear part, renormalised, handedness kept.
    Rigid,
    /// A 2D moving-least-squares warp of the mesh's xy (sprites; see [`crate::WarpStage`]).
    Warp(Box<crate::warp_stage::WarpStage>),
    /// Any other deformer.
    Custom(Box<dyn MeshDeformer>),
}

impl Deformer {
    /// Stage name.
    pub fn name(&self) -> &str {
        match self {
            Self::Morph => "morph",
            Self::Skin(SkinMethod::Lbs) => "skin (LBS)",
            Self::Skin(SkinMethod::Dqs) => "skin (DQS)",
            Self::Skin(SkinMethod::Cor) => "skin (CoR)",
            Self::Rigid => "rigid",
            Self::Lattice(_) => "lattice",
            Self::Warp(_) => "warp",
            Self::Custom(d) => d.name(),
        }
    }

    fn run(
        &mut self,
        ctx: &DeformContext<'_>,
        input: StreamsRef<'_>,
        output: StreamsMut<'_>,
    ) -> Result<(), DeformerError> {
        match self {
            Self::Morph => {
                let err = |message: String| DeformerError {
                    stage: "morph".into(),
                    message,
                };
                let Some(targets) = &ctx.mesh.morph else {
                    return Err(err(format!(
                        "mesh `{}` has no morph targets",
                        ctx.mesh.name
                    )));
                };
                let first = ctx.mesh.morph_offset;
                let Some(weights) = ctx.morph_weights.get(first..first + targets.len()) else {
                    return Err(err(format!(
                        "mesh `{}` has {} targets from weight {first} but the pose has {} morph weights",
                        ctx.mesh.name,
                        targets.len(),
                        ctx.morph_weights.len()
                    )));
                };
                let mut output = output;
                morph::morph(targets, weights, &input, &mut output).map_err(|e| err(e.to_string()))
            }
            Self::Lattice(l) => l.run(ctx, input, output),
            Self::Rigid => rigid(ctx, input, output),
            Self::Warp(w) => w.run(input, output),
            Self::Skin(method) => {
                let err = |message: String| DeformerError {
                    stage: "skin".into(),
                    message,
                };
                let (Some((_, binding)), Some(palette)) = (&ctx.mesh.skin, ctx.palette) else {
                    return Err(err(format!("mesh `{}` has no skin", ctx.mesh.name)));
                };
                if *method == SkinMethod::Cor && binding.cor_centres().is_none() {
                    bind_cor(ctx.mesh, binding).map_err(|e| err(e.to_string()))?;
                }
                let mut output = output;
                skin::skin(*method, binding, palette, &input, &mut output)
                    .map_err(|e| err(e.to_string()))
            }
            Self::Custom(d) => d.deform(ctx, input, output),
        }
    }
}

/// Computes `binding`'s CoR centres from `mesh`'s rest triangles (once: the binding caches
/// them). A non-indexed triangle list uses its vertices in threes; a mesh of another topology
/// has no triangles, so its vertices keep their rest positions as centres (CoR then equals LBS
/// there), with a warning.
pub fn bind_cor(mesh: &MeshAsset, binding: &skin::SkinBinding) -> Result<(), skin::SkinError> {
    let _span = tracing::info_span!("bind_cor", mesh = %mesh.name).entered();
    let sequential: Vec<u32>;
    let indices: &[u32] = match mesh.topology {
        crate::model::Topology::Triangles if mesh.indices.is_empty() => {
            sequential = (0..(mesh.positions.len() / 3 * 3) as u32).collect();
            &sequential
        }
        crate::model::Topology::Triangles => &mesh.indices,
        _ => {
            tracing::warn!(mesh = %mesh.name, "CoR on a mesh without triangles: centres = rest positions (LBS)");
            &[]
        }
    };
    binding.bind_cor(&mesh.positions, indices).map(|_| ())
}

/// Who runs a mesh's stack.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DeformBackend {
    /// The CPU Deform set runs the stack.
    #[default]
    Cpu,
    /// Another backend (e.g. sinew-gpu) deforms this mesh from the palettes; the CPU Deform and
    /// Bounds sets skip it.
    External,
}

/// The ordered stages of one mesh, plus the buffers they ping-pong through.
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
pub struct DeformerStack {
    /// Stages in order (e.g. skin, then lattice, then warp).
    pub stages: Vec<Deformer>,
    /// Who runs the stack.
    pub backend: DeformBackend,
    scratch: Streams,
}

impl DeformerStack {
    /// A stack of `stages`, run on the CPU.
    pub fn new(stages: Vec<Deformer>) -> Self {
        Self {
            stages,
            backend: DeformBackend::Cpu,
            scratch: Streams::default(),
        }
    }

    /// The default chain of `mesh`: its morph targets when it has them, then skinning with
    /// `method` when it is skinned, or rigid placement by its joint when it has one (a mesh
    /// with none of these is copied as is).
    pub fn for_mesh(mesh: &MeshAsset, method: SkinMethod) -> Self {
        let mut stages = Vec::with_capacity(2);
        if mesh.morph.is_some() {
            stages.push(Deformer::Morph);
        }
        if mesh.skin.is_some() {
            stages.push(Deformer::Skin(method));
        } else if mesh.joint.is_some() {
            stages.push(Deformer::Rigid);
        }
        Self::new(stages)
    }

    /// Switches every skinning stage to `method` (no reallocation).
    pub fn set_skin_method(&mut self, method: SkinMethod) {
        for s in &mut self.stages {
            if let Deformer::Skin(m) = s {
                *m = method;
            }
        }
    }

    /// Whether running this stack may read the palette's dual quaternions or stretches (a DQS
    /// or CoR skin, a custom deformer, or an external backend), so the Palette set must compute them.
    pub fn needs_full_palette(&self) -> bool {
        self.backend == DeformBackend::External
            || self.stages.iter().any(|s| {
                matches!(
                    s,
                    Deformer::Skin(SkinMethod::Dqs | SkinMethod::Cor) | Deformer::Custom(_)
                )
            })
    }

    /// The skinning method of the first skinning stage, if any.
    pub fn skin_method(&self) -> Option<SkinMethod> {
        self.stages.iter().find_map(|s| match s {
            Deformer::Skin(m) => Some(*m),
            _ => None,
        })
    }

    /// Runs the stages over `mesh`'s rest streams, leaving the result in `out`.
    ///
    /// # Errors
    /// The first stage error, with the stage's name; `out` may then hold a partial result, which
    /// the ECS Deform set marks as not updated.
    pub fn run(&mut self, ctx: &DeformContext<'_>, out: &mut Streams) -> Result<(), DeformerError> {
        let mesh = ctx.mesh;
        out.size_like(mesh);
        self.scratch.size_like(mesh);
        if self.stages.is_empty() {
            out.copy_from_rest(mesh);
            return Ok(());
        }
        // Stages alternate between `out` and `scratch`, arranged so that the last writes `out`;
        // the first reads the rest streams.
        let mut writes_out = self.stages.len() % 2 == 1;
        let mut first = true;
        for stage in &mut self.stages {
            let (src, dst) = if writes_out {
                (&self.scratch, &mut *out)
            } else {
                (&*out, &mut self.scratch)
            };
            let input = if first { mesh.streams() } else { src.as_ref() };
            stage.run(ctx, input, dst.as_mut())?;
            first = false;
            writes_out = !writes_out;
        }
        Ok(())
    }
}

/// Owned vertex streams (one deformed copy of a mesh).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Streams {
    /// Positions.
    pub positions: Vec<Vec3>,
    /// Normals (empty when the mesh has none).
    pub normals: Vec<Vec3>,
    /// Tangents (empty when the mesh has none).
    pub tangents: Vec<Vec4>,
}

impl Streams {
    fn size_like(&mut self, mesh: &MeshAsset) {
        let n = mesh.vertex_count();
        if self.positions.len() != n {
            self.positions.resize(n, Vec3::ZERO);
        }
        let nn = if mesh.normals.is_some() { n } else { 0 };
        if self.normals.len() != nn {
            self.normals.resize(nn, Vec3::ZERO);
        }
        let nt = if mesh.tangents.is_some() { n } else { 0 };
        if self.tangents.len() != nt {
            self.tangents.resize(nt, Vec4::ZERO);
        }
    }

    fn copy_from_rest(&mut self, mesh: &MeshAsset) {
        self.positions.copy_from_slice(&mesh.positions);
        if let Some(v) = &mesh.normals {
            self.normals.copy_from_slice(v);
        }
        if let Some(v) = &mesh.tangents {
            self.tangents.copy_from_slice(v);
        }
    }

    /// Borrowed view.
    pub fn as_ref(&self) -> StreamsRef<'_> {
        StreamsRef {
            positions: &self.positions,
            normals: (!self.normals.is_empty()).then_some(&self.normals[..]),
            tangents: (!self.tangents.is_empty()).then_some(&self.tangents[..]),
        }
    }

    /// Mutable view.
    pub fn as_mut(&mut self) -> StreamsMut<'_> {
        StreamsMut {
            positions: &mut self.positions,
            normals: (!self.normals.is_empty()).then_some(&mut self.normals[..]),
            tangents: (!self.tangents.is_empty()).then_some(&mut self.tangents[..]),
        }
    }
}

impl MeshAsset {
    /// The bind-pose streams as a stage input.
    pub fn streams(&self) -> StreamsRef<'_> {
        StreamsRef {
            positions: &self.positions,
            normals: self.normals.as_deref(),
            tangents: self.tangents.as_deref(),
        }
    }
}
