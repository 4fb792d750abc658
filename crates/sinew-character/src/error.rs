//! The error type of this crate (re-exported by `sinew-ecs` as `EcsError`).

/// Errors of building and running characters; each names the model, mesh and index at fault.
#[derive(Debug, thiserror::Error)]
pub enum CharacterError {
    /// A mesh stream does not have one entry per vertex.
    #[error("mesh `{mesh}`: {stream} has {found} entries, expected {expected} (one per vertex)")]
    MeshStream {
        /// Name of the mesh.
        mesh: String,
        /// Which stream.
        stream: &'static str,
        /// Entries expected (the vertex count).
        expected: usize,
        /// Entries given.
        found: usize,
    },
    /// A triangle index is past the vertex count.
    #[error("mesh `{mesh}`: index {index} is {value}, but the mesh has {vertices} vertices")]
    MeshIndex {
        /// Name of the mesh.
        mesh: String,
        /// Index of the offending element.
        index: usize,
        /// The index value.
        value: u32,
        /// Vertices of the mesh.
        vertices: usize,
    },
    /// A non-finite bind-pose position.
    #[error("mesh `{mesh}`: position {index} is not finite")]
    NonFinite {
        /// Name of the mesh.
        mesh: String,
        /// Index of the offending element.
        index: usize,
    },
    /// A mesh names a skin the model does not have.
    #[error("model `{model}`: mesh {mesh} uses skin {skin}, but the model has {skins} skins")]
    SkinIndex {
        /// Name of the model.
        model: String,
        /// Index of the mesh in the model.
        mesh: usize,
        /// Skin index.
        skin: usize,
        /// Skins in the model.
        skins: usize,
    },
    /// An unskinned mesh follows a joint outside the skeleton.
    #[error(
        "model `{model}`: mesh {mesh} follows joint {joint}, but the skeleton has {joints} joints"
    )]
    MeshJoint {
        /// Name of the model.
        model: String,
        /// Index of the mesh in the model.
        mesh: usize,
        /// The joint index given.
        joint: u16,
        /// Joints in the skeleton.
        joints: usize,
    },
    /// A mesh's binding was made for another palette size than its skin's joint count.
    #[error(
        "model `{model}`: mesh {mesh} is bound to {binding} palette joints, but its skin has {skin}"
    )]
    PaletteSize {
        /// Name of the model.
        model: String,
        /// Index of the mesh in the model.
        mesh: usize,
        /// Palette joints the binding was made for.
        binding: usize,
        /// Skin index.
        skin: usize,
    },
    /// A skin joint outside the skeleton.
    #[error(
        "model `{model}`: skin {skin} joint {index} is {joint}, but the skeleton has {joints} joints"
    )]
    SkinJoint {
        /// Name of the model.
        model: String,
        /// Skin index.
        skin: usize,
        /// Index of the offending element.
        index: usize,
        /// The joint index given.
        joint: u16,
        /// Joints in the skeleton.
        joints: usize,
    },
    /// A clip index past the model's clips.
    #[error("model `{model}`: clip {clip} requested, but the model has {clips} clips")]
    ClipIndex {
        /// Name of the model.
        model: String,
        /// The clip index asked for.
        clip: usize,
        /// Clips in the model.
        clips: usize,
    },
    /// A mesh's deformer chain failed.
    #[error("mesh `{mesh}`: {error}")]
    Deform {
        /// Name of the mesh.
        mesh: String,
        /// What went wrong.
        error: String,
    },
    /// A clip asked for by name or index that the model does not have.
    #[error("model `{model}`: no clip {clip:?} (clips: {clips:?})")]
    UnknownClip {
        /// Name of the model.
        model: String,
        /// The name or index asked for.
        clip: String,
        /// The model's clip names.
        clips: Vec<String>,
    },
    /// A bad sample time or rate for a bake.
    #[error("bake: {0}")]
    Sample(String),
    /// A bad runtime setting.
    #[error("runtime: {0}")]
    Config(String),
    /// A glTF model that cannot become a character model.
    #[cfg(feature = "gltf")]
    #[error("model `{model}`: {what}: {error}")]
    Gltf {
        /// Name of the model.
        model: String,
        /// Which part of the file.
        what: String,
        /// What went wrong.
        error: String,
    },
}
