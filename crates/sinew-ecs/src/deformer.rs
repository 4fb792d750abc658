//! The per-mesh deformer stack: an ordered list of stages run by the Deform set, each reading
//! the previous stage's streams and writing the next (ping-pong buffers, sized once).
//!
//! Built-in stages are variants of [`Deformer`]; anything else (lattice, image warp, a user
//! deformer) plugs in through [`MeshDeformer`] as [`Deformer::Custom`] without touching the
//! skinning code. A mesh can also hand its whole stack to another backend (the GPU) with
//! [`DeformBackend::External`]: the CPU Deform set then skips it and Extract still lists it.

use glam::{Affine3A, Vec3, Vec4};
use sinew_deform::lattice::{self, Lattice, LatticeBinding, LatticeInput, LatticeOutput};
use sinew_deform::morph::{self, MorphInput, MorphOutput};
use sinew_deform::skin::{self, SkinInput, SkinMethod, SkinOutput};
use sinew_math::SkinPalette;

use crate::model::MeshAsset;

/// Read-only vertex streams handed to a stage.
#[derive(Clone, Copy, Debug)]
pub struct StreamsRef<'a> {
    /// Positions.
    pub positions: &'a [Vec3],
    /// Normals, when the mesh has them.
    pub normals: Option<&'a [Vec3]>,
    /// Tangents (xyz + handedness w), when the mesh has them.
    pub tangents: Option<&'a [Vec4]>,
}

/// Output vertex streams of a stage: same lengths and same optional streams as its input.
#[derive(Debug)]
pub struct StreamsMut<'a> {
    /// Positions.
    pub positions: &'a mut [Vec3],
    /// Normals, when the mesh has them.
    pub normals: Option<&'a mut [Vec3]>,
    /// Tangents, when the mesh has them.
    pub tangents: Option<&'a mut [Vec4]>,
}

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

/// Error reported by a stage; the Deform set logs it (naming the mesh) and keeps the previous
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

/// When a [`LatticeStage`] binds its vertices to the lattice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LatticeBind {
    /// Once, to the first input seen: right when the stage's input does not change from frame
    /// to frame (the lattice alone, or before skinning).
    Once,
    /// Every frame, to that frame's input (after skinning, in the character's model space);
    /// the rebind reuses its storage.
    EachFrame,
}

/// A free-form lattice stage (`sinew_deform::lattice`). Move its control points between
/// frames through [`LatticeStage::lattice`] (from a system or from outside), or drive them from
/// clip tracks with [`LatticeShapeKeys`].
pub struct LatticeStage {
    /// The lattice (placement, resolution, basis, displacements).
    pub lattice: Lattice,
    /// When to bind.
    pub bind: LatticeBind,
    /// Shape keys that set the displacements each frame from the character's morph weights.
    pub shape_keys: Option<LatticeShapeKeys>,
    binding: Option<LatticeBinding>,
}

/// Lattice shape keys (as Blender animates lattices): each frame the stage sets every control
/// point's displacement to `base + Σ_k w[first_weight + k] · keys[k]`, where `w` are the
/// character's morph weights. Clips drive them with ordinary morph-weight tracks
/// (`ClipBuilder::morph_weights`), so lattice animation blends and cross-fades like the rest of
/// the pose.
#[derive(Clone, Debug, PartialEq)]
pub struct LatticeShapeKeys {
    /// Displacements with every weight at zero (flat lattice order).
    pub base: Vec<Vec3>,
    /// Morph weight that drives key 0; key `k` reads weight `first_weight + k`.
    pub first_weight: usize,
    keys: Vec<Vec<Vec3>>,
}

impl LatticeShapeKeys {
    /// Shape keys for `lattice` (each key one displacement per control point, flat order),
    /// with the lattice's current displacements as the base.
    ///
    /// # Errors
    /// A [`DeformerError`] naming the key whose length differs from the control point count or
    /// that holds a non-finite value.
    pub fn new(
        lattice: &Lattice,
        first_weight: usize,
        keys: Vec<Vec<Vec3>>,
    ) -> Result<Self, DeformerError> {
        for (k, key) in keys.iter().enumerate() {
            if key.len() != lattice.len() || key.iter().any(|v| !v.is_finite()) {
                return Err(DeformerError {
                    stage: "lattice".into(),
                    message: format!(
                        "shape key {k}: {} displacements (finite ones needed), the lattice has {} control points",
                        key.len(),
                        lattice.len()
                    ),
                });
            }
        }
        Ok(Self {
            base: lattice
                .displacements()
                .iter()
                .map(|v| Vec3::from(*v))
                .collect(),
            first_weight,
            keys,
        })
    }

    /// Number of keys (weights read).
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// Whether there are no keys.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    fn apply(&self, weights: &[f32], lattice: &mut Lattice) -> Result<(), DeformerError> {
        let end = self.first_weight + self.keys.len();
        let Some(w) = weights.get(self.first_weight..end) else {
            return Err(DeformerError {
                stage: "lattice".into(),
                message: format!(
                    "shape keys read morph weights {}..{end}, the character has {}",
                    self.first_weight,
                    weights.len()
                ),
            });
        };
        let d = lattice.displacements_mut();
        if self.base.len() != d.len() {
            return Err(DeformerError {
                stage: "lattice".into(),
                message: format!(
                    "shape key base has {} displacements, the lattice has {} control points",
                    self.base.len(),
                    d.len()
                ),
            });
        }
        for (i, out) in d.iter_mut().enumerate() {
            let mut v = self.base[i];
            for (key, &wk) in self.keys.iter().zip(w) {
                if wk != 0.0 {
                    v += key[i] * wk;
                }
            }
            *out = v.into();
        }
        Ok(())
    }
}

impl LatticeStage {
    /// A lattice stage.
    pub fn new(lattice: Lattice, bind: LatticeBind) -> Self {
        Self {
            lattice,
            bind,
            shape_keys: None,
            binding: None,
        }
    }

    /// The stage with `keys` driving its displacements.
    pub fn with_shape_keys(mut self, keys: LatticeShapeKeys) -> Self {
        self.shape_keys = Some(keys);
        self
    }

    fn run(
        &mut self,
        ctx: &DeformContext<'_>,
        input: StreamsRef<'_>,
        output: StreamsMut<'_>,
    ) -> Result<(), DeformerError> {
        if let Some(keys) = &self.shape_keys {
            keys.apply(ctx.morph_weights, &mut self.lattice)?;
        }
        let err = |e: lattice::LatticeError| DeformerError {
            stage: "lattice".into(),
            message: e.to_string(),
        };
        match &mut self.binding {
            Some(b) if self.bind == LatticeBind::EachFrame || !b.matches(&self.lattice) => {
                b.rebind(&self.lattice, input.positions).map_err(err)?;
            }
            Some(_) => {}
            None => {
                self.binding =
                    Some(LatticeBinding::bind(&self.lattice, input.positions).map_err(err)?)
            }
        }
        let Some(binding) = &self.binding else {
            return Ok(());
        };
        let inp = LatticeInput {
            positions: input.positions,
            normals: input.normals,
            tangents: input.tangents,
        };
        let mut out = LatticeOutput {
            positions: output.positions,
            normals: output.normals,
            tangents: output.tangents,
        };
        lattice::deform(&self.lattice, binding, &inp, &mut out).map_err(err)
    }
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
    /// A 2D moving-least-squares warp of the mesh's xy (sprites; see [`crate::WarpStage`]).
    Warp(Box<crate::sprite::WarpStage>),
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
                let inp = MorphInput {
                    positions: input.positions,
                    normals: input.normals,
                    tangents: input.tangents,
                };
                let mut out = MorphOutput {
                    positions: output.positions,
                    normals: output.normals,
                    tangents: output.tangents,
                };
                morph::morph(targets, weights, &inp, &mut out).map_err(|e| err(e.to_string()))
            }
            Self::Lattice(l) => l.run(ctx, input, output),
            Self::Warp(w) => w.run(input, output),
            Self::Skin(method) => {
                let err = |message: String| DeformerError {
                    stage: "skin".into(),
                    message,
                };
                let (Some((_, binding)), Some(palette)) = (&ctx.mesh.skin, ctx.palette) else {
                    return Err(err(format!("mesh `{}` has no skin", ctx.mesh.name)));
                };
                let inp = SkinInput {
                    positions: input.positions,
                    normals: input.normals,
                    tangents: input.tangents,
                };
                let mut out = SkinOutput {
                    positions: output.positions,
                    normals: output.normals,
                    tangents: output.tangents,
                };
                skin::skin(*method, binding, palette, &inp, &mut out)
                    .map_err(|e| err(e.to_string()))
            }
            Self::Custom(d) => d.deform(ctx, input, output),
        }
    }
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
#[derive(bevy_ecs::component::Component)]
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

    /// Switches every skinning stage to `method` (no reallocation).
    pub fn set_skin_method(&mut self, method: SkinMethod) {
        for s in &mut self.stages {
            if let Deformer::Skin(m) = s {
                *m = method;
            }
        }
    }

    /// Whether running this stack may read the palette's dual quaternions or stretches (a DQS
    /// skin, a custom deformer, or an external backend), so the Palette set must compute them.
    pub fn needs_full_palette(&self) -> bool {
        self.backend == DeformBackend::External
            || self
                .stages
                .iter()
                .any(|s| matches!(s, Deformer::Skin(SkinMethod::Dqs) | Deformer::Custom(_)))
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
    /// the Deform set marks as not updated.
    pub(crate) fn run(
        &mut self,
        ctx: &DeformContext<'_>,
        out: &mut Streams,
    ) -> Result<(), DeformerError> {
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

    fn as_mut(&mut self) -> StreamsMut<'_> {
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
