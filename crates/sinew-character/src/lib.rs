//! Sinew's one evaluation path for a character, without an ECS.
//!
//! - [`CharacterModel`] (shared, immutable): skeleton, skins, clips and meshes ([`MeshAsset`]:
//!   bind-pose streams, skin binding or rigid joint, morph targets, provenance); from glTF with
//!   [`CharacterModel::from_gltf`] (feature `gltf`).
//! - [`AnimationPlayer`]: `sinew_anim::Player` (f64 clock, loop modes, cross-fades, events,
//!   root motion) over the model's clips by index.
//! - [`state`]: a character's per-instance arrays and the stages that advance them — sample,
//!   blend, local → model, palette. They are the only code that evaluates a character.
//! - [`ik`]: the IK stage ([`CharacterIk`]: two-bone, aim, foot placement), after Blend and
//!   local → model, before Palette.
//! - [`DeformerStack`]: the deformer chain (morph → skin | rigid → lattice → warp, custom
//!   stages), defined once for every mesh.
//! - [`CharacterInstance`]: one character driven by those, for hosts without an ECS (the C ABI,
//!   Python, `sinew bake`).
//!
//! `sinew-ecs` stores the same types as components (feature `bevy` derives `Component`) and
//! calls the same stages per character, so an ECS character and an instance fed the same
//! commands give bit-identical poses, palettes and deformed streams. This crate knows nothing
//! of the ECS schedule, files (beyond the optional glTF conversion) or the GPU.
//!
//! ```no_run
//! use sinew_character::{CharacterInstance, CharacterModel, PlayParams};
//! let gltf = sinew_gltf::load("Fox.glb").unwrap();
//! let model = CharacterModel::from_gltf(&gltf, "Fox").unwrap();
//! let walk = model.clip_index("Walk");
//! let mut fox = CharacterInstance::new(&model, 0, &PlayParams { clip: walk, ..Default::default() }).unwrap();
//! fox.step(1.0 / 60.0).unwrap();
//! println!("{:?}", fox.meshes()[0].streams.positions[0]);
//! ```

#![forbid(unsafe_code)]

#[cfg(feature = "gltf")]
pub mod bake;
mod chain;
mod error;
#[cfg(feature = "gltf")]
mod gltf;
pub mod ik;
mod instance;
mod lattice_stage;
mod model;
mod player;
pub mod state;
mod warp_stage;

pub use chain::{
    DeformBackend, DeformContext, Deformer, DeformerError, DeformerStack, MeshDeformer, Streams,
    StreamsMut, StreamsRef, bind_cor,
};
pub use error::CharacterError;
pub use ik::{AimTask, CharacterIk, FootTask, IkTask, TwoBoneTask};
pub use instance::{CharacterInstance, MeshInstance, PlayParams};
pub use lattice_stage::{LatticeBind, LatticeShapeKeys, LatticeStage};
pub use model::{Aabb, CharacterModel, MeshAsset, MeshSource, Topology};
pub use player::{AnimationPlayer, PlayerAction};
pub use state::{
    CharacterPose, CharacterState, EvalSettings, ModelPose, SampledLayers, SkinPalettes,
};
pub use warp_stage::WarpStage;
