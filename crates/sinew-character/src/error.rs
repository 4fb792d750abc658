//! The error type of this crate (re-exported by `sinew-ecs` as `EcsError`).

/// Errors of building and running characters; each names the model, mesh and index at fault.
#[derive(Debug, thiserror::Error)]
pub enum CharacterError {
    /// A mesh stream does not have one entry per vertex.
    #[error("mesh `{mesh}`: {stream} has {found} entries, expected {expected} (one per vertex)")]
    MeshStream {
        mesh: String,
        stream: &'static str,
        expected: usize,
        found: usize,
    },
    /// A triangle index is past the vertex count.
    #[error("mesh `{mesh}`: index {index} is {value}, but the mesh has {vertices} vertices")]
    MeshIndex {
        mesh: String,
        index: usize,
        value: u32,
        vertices: usize,
    },
    /// A non-finite bind-pose position.
    #[error("mesh `{mesh}`: position {index} is not finite")]
    NonFinite { mesh: String, index: usize },
    /// A mesh names a skin the model does not have.
    #[error("model `{model}`: mesh {mesh} uses skin {skin}, but the model has {skins} skins")]
    SkinIndex {
        model: String,
        mesh: usize,
        skin: usize,
        skins: usize,
    },
    /// An unskinned mesh follows a joint outside the skeleton.
    #[error(
        "model `{model}`: mesh {mesh} follows joint {joint}, but the skeleton has {joints} joints"
    )]
    MeshJoint {
        model: String,
        mesh: usize,
        joint: u16,
        joints: usize,
    },
    /// A mesh's binding was made for another palette size than its skin's joint count.
    #[error(
        "model `{model}`: mesh {mesh} is bound to {binding} palette joints, but its skin has {skin}"
    )]
    PaletteSize {
        model: String,
        mesh: usize,
        binding: usize,
        skin: usize,
    },
    /// A skin joint outside the skeleton.
    #[error(
        "model `{model}`: skin {skin} joint {index} is {joint}, but the skeleton has {joints} joints"
    )]
    SkinJoint {
        model: String,
        skin: usize,
        index: usize,
        joint: u16,
        joints: usize,
    },
    /// A clip index past the model's clips.
    #[error("model `{model}`: clip {clip} requested, but the model has {clips} clips")]
    ClipIndex {
        model: String,
        clip: usize,
        clips: usize,
    },
    /// A mesh's deformer chain failed.
    #[error("mesh `{mesh}`: {error}")]
    Deform { mesh: String, error: String },
    /// A bad runtime setting.
    #[error("runtime: {0}")]
    Config(String),
    /// A glTF model that cannot become a character model.
    #[cfg(feature = "gltf")]
    #[error("model `{model}`: {what}: {error}")]
    Gltf {
        model: String,
        what: String,
        error: String,
    },
}
