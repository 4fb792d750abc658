//! The imported model: plain Rust data, validated, in glTF's own indexing (node `i` of the file
//! is `nodes[i]`), with vertex streams as structure-of-arrays.

use glam::{Mat4, Quat, Vec2, Vec3, Vec4};

/// A loaded glTF model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// File name the model was loaded from (used in messages).
    pub name: String,
    /// Every node of the file; each is a joint of the model's skeleton.
    pub nodes: Vec<Node>,
    /// Node indices in topological order: a parent always comes before its children. It is
    /// [`sinew_anim::topological_order`] of the nodes' parents (the order the skeleton of
    /// [`crate::anim::to_anim`] has too): the smallest ready index first, so a file already in
    /// parents-first order keeps it, and siblings and roots keep their file order.
    pub order: Vec<usize>,
    /// Root nodes of the default scene (all parentless nodes when the file has no scene).
    pub scene_roots: Vec<usize>,
    /// Meshes.
    pub meshes: Vec<Mesh>,
    /// Skins.
    pub skins: Vec<Skin>,
    /// Animations (clips).
    pub animations: Vec<Animation>,
    /// Every documented repair the loader made (`"<object>: <message>"`, also sent to
    /// `tracing` as a warning): skipped channels, normalised rotations, ignored skeletons...
    /// See `docs/bad-input.md`.
    pub warnings: Vec<String>,
    /// Materials, textures (decoded images) and each primitive's material and extra streams.
    pub materials: crate::material::Materials,
}

/// A node: a local transform, an optional mesh (+ skin) and its children.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Name, or `"node<i>"` when the file has none.
    pub name: String,
    /// Parent node, `None` for roots.
    pub parent: Option<usize>,
    /// Children in file order.
    pub children: Vec<usize>,
    /// Rest translation.
    pub translation: Vec3,
    /// Rest rotation (unit).
    pub rotation: Quat,
    /// Rest scale.
    pub scale: Vec3,
    /// The node's matrix when the file gave one instead of TRS. Used as the local transform
    /// unless an animation targets the node (then the TRS decomposition of it is animated).
    pub matrix: Option<Mat4>,
    /// Whether an animation channel targets this node's translation, rotation or scale.
    pub animated: bool,
    /// Mesh instanced by this node.
    pub mesh: Option<usize>,
    /// Skin of that mesh.
    pub skin: Option<usize>,
    /// Morph weights overriding the mesh's default weights.
    pub weights: Option<Vec<f32>>,
}

impl Node {
    /// The rest local transform (the matrix if given, else T·R·S).
    pub fn rest_local(&self) -> Mat4 {
        self.matrix.unwrap_or_else(|| {
            Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
        })
    }
}

/// A mesh: primitives and default morph weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Name, or `"mesh<i>"`.
    pub name: String,
    /// Primitives (at least one).
    pub primitives: Vec<Primitive>,
    /// Default morph weights, one per morph target (zeros when the file gives none).
    pub weights: Vec<f32>,
}

/// Topology of a primitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrimitiveMode {
    /// Points.
    Points,
    /// Line list.
    Lines,
    /// Closed line strip.
    LineLoop,
    /// Line strip.
    LineStrip,
    /// Triangle list (the common case).
    Triangles,
    /// Triangle strip.
    TriangleStrip,
    /// Triangle fan.
    TriangleFan,
}

impl PrimitiveMode {
    /// The glTF `mode` number.
    pub fn gl(self) -> u32 {
        match self {
            Self::Points => 0,
            Self::Lines => 1,
            Self::LineLoop => 2,
            Self::LineStrip => 3,
            Self::Triangles => 4,
            Self::TriangleStrip => 5,
            Self::TriangleFan => 6,
        }
    }
}

/// One primitive's vertex streams (SoA) and morph targets.
#[derive(Debug, Clone, PartialEq)]
pub struct Primitive {
    /// Topology.
    pub mode: PrimitiveMode,
    /// Bind-pose positions.
    pub positions: Vec<Vec3>,
    /// Normals.
    pub normals: Option<Vec<Vec3>>,
    /// Tangents (xyz + handedness w).
    pub tangents: Option<Vec<Vec4>>,
    /// First texture coordinate set.
    pub texcoords: Option<Vec<Vec2>>,
    /// Indices, checked to be below the vertex count.
    pub indices: Option<Vec<u32>>,
    /// Influences per vertex: 0 (not skinned), 4 (JOINTS_0) or 8 (JOINTS_0 + JOINTS_1), ...
    pub influences: usize,
    /// `influences` joint indices per vertex, into the skin's joint list.
    pub joints: Vec<u16>,
    /// `influences` weights per vertex, summing to 1 (renormalised on load).
    pub weights: Vec<f32>,
    /// Morph targets.
    pub targets: Vec<MorphTarget>,
    /// Attribute names present in the file (for `inspect`), e.g. `["POSITION", "NORMAL"]`.
    pub attributes: Vec<String>,
}

impl Primitive {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// The morph targets as `sinew-deform` takes them (`None` without targets).
    ///
    /// # Errors
    /// What [`MorphTargets::new`](sinew_deform::morph::MorphTargets::new) rejects (a delta
    /// stream of another length than the positions, a non-finite delta).
    pub fn morph_targets(
        &self,
    ) -> std::result::Result<
        Option<sinew_deform::morph::MorphTargets>,
        sinew_deform::morph::MorphError,
    > {
        if self.targets.is_empty() {
            return Ok(None);
        }
        let deltas = self
            .targets
            .iter()
            .map(|t| sinew_deform::morph::MorphDeltas {
                positions: t.positions.clone(),
                normals: t.normals.clone(),
                tangents: t.tangents.clone(),
            })
            .collect();
        sinew_deform::morph::MorphTargets::new(self.vertex_count(), deltas).map(Some)
    }

    /// Largest number of non-zero weights on any vertex.
    pub fn max_influences(&self) -> usize {
        if self.influences == 0 {
            return 0;
        }
        self.weights
            .chunks_exact(self.influences)
            .map(|w| w.iter().filter(|&&x| x != 0.0).count())
            .max()
            .unwrap_or(0)
    }
}

/// A morph target: per-vertex deltas.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    /// Position deltas.
    pub positions: Option<Vec<Vec3>>,
    /// Normal deltas.
    pub normals: Option<Vec<Vec3>>,
    /// Tangent deltas (xyz only, as glTF defines them).
    pub tangents: Option<Vec<Vec3>>,
}

/// A skin: joints (node indices) and inverse bind matrices.
#[derive(Debug, Clone, PartialEq)]
pub struct Skin {
    /// Name, or `"skin<i>"`.
    pub name: String,
    /// Node index of each joint.
    pub joints: Vec<usize>,
    /// One inverse bind matrix per joint (identity when the file gives none).
    pub inverse_bind: Vec<Mat4>,
    /// Whether the file had inverse bind matrices.
    pub has_inverse_bind: bool,
    /// The skin's `skeleton` root node, if given (informative only).
    pub skeleton: Option<usize>,
}

/// Interpolation of an animation sampler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// Hold the previous key.
    Step,
    /// Linear (slerp for rotations).
    Linear,
    /// Cubic Hermite with in/out tangents per key.
    CubicSpline,
}

impl Interpolation {
    /// The glTF name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Step => "STEP",
            Self::Linear => "LINEAR",
            Self::CubicSpline => "CUBICSPLINE",
        }
    }
}

/// Which node property a channel animates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Property {
    /// Translation (3 values per key).
    Translation,
    /// Rotation quaternion x, y, z, w (4 values per key).
    Rotation,
    /// Scale (3 values per key).
    Scale,
    /// Morph weights (one per morph target per key).
    Weights,
}

impl Property {
    /// The glTF name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Translation => "translation",
            Self::Rotation => "rotation",
            Self::Scale => "scale",
            Self::Weights => "weights",
        }
    }
}

/// One animation channel with its sampler's data.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Target node.
    pub node: usize,
    /// Target property.
    pub property: Property,
    /// Interpolation.
    pub interpolation: Interpolation,
    /// Index of the sampler in the file's animation.
    pub sampler: usize,
    /// Key times, strictly increasing, finite.
    pub times: Vec<f32>,
    /// Values: `width` per key (for CUBICSPLINE: in-tangent, value, out-tangent, each `width`).
    pub values: Vec<f32>,
    /// Values per key per part (3, 4, or the morph target count).
    pub width: usize,
}

/// An animation (clip).
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    /// Name, or `"animation<i>"`.
    pub name: String,
    /// Channels.
    pub channels: Vec<Channel>,
    /// Earliest key time over all channels.
    pub start: f32,
    /// Latest key time over all channels.
    pub end: f32,
}

impl Animation {
    /// `end - start`.
    pub fn duration(&self) -> f32 {
        self.end - self.start
    }

    /// All key times of all channels, sorted, without duplicates.
    pub fn key_times(&self) -> Vec<f32> {
        let mut t: Vec<f32> = self
            .channels
            .iter()
            .flat_map(|c| c.times.iter().copied())
            .collect();
        t.sort_by(f32::total_cmp);
        t.dedup();
        t
    }
}
