//! Sinew: a real-time deformation runtime.
//!
//! This facade re-exports the workspace crates so applications depend on one package:
//! [`math`] (quaternions, dual quaternions), [`anim`] (skeletons, clips, sampling, blending,
//! palettes), [`deform`] (skinning, morph, lattice, warp, cage), [`character`] (the one
//! evaluation path: character models, the player, the deformer chain, the character instance),
//! [`ecs`] (the bevy_ecs runtime for many characters), [`weights`] (bone heat, BBW, MVC),
//! [`gltf`] (import/export) and [`assets`] (procedural rigs). [`prelude`] has what a first
//! program needs.
//!
//! Play the Fox's Walk clip and read a skinned vertex (`examples/play_fox.rs`):
//!
//! ```
//! use sinew::prelude::*;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let shared = std::env::var("SINEW_SHARED").unwrap_or_else(|_| "../shared".into());
//! # let path = format!("{shared}/gltf/Fox/Fox.glb");
//! let model = CharacterModel::from_gltf(&sinew::gltf::load(&path)?, "Fox")?;
//! let mut fox = CharacterInstance::new(&model, 0, &PlayParams::playing(model.clip_index("Walk")))?;
//! fox.step(0.5)?;
//! let v = fox.meshes()[0].streams.positions[0];
//! println!("Fox vertex 0 after 0.5 s of Walk: {v}");
//! # assert!(v.is_finite() && fox.player().time() > 0.49);
//! # Ok(())
//! # }
//! ```
//!
//! Many characters at once run on [`ecs::Runtime`]; both go through the same per-character
//! stages, so their results are bit-identical (`docs/architecture.md`).

#![forbid(unsafe_code)]

pub use sinew_anim as anim;
pub use sinew_assets as assets;
pub use sinew_character as character;
pub use sinew_deform as deform;
pub use sinew_ecs as ecs;
pub use sinew_gltf as gltf;
pub use sinew_math as math;
pub use sinew_weights as weights;

/// What a first program needs: one character ([`CharacterInstance`]) or many
/// ([`Runtime`]), from a glTF file ([`CharacterModel::from_gltf`]).
pub mod prelude {
    pub use sinew_anim::{LoopMode, RootMotion};
    pub use sinew_character::{
        AnimationPlayer, CharacterInstance, CharacterModel, Deformer, DeformerStack, PlayParams,
        PlayerAction,
    };
    pub use sinew_deform::skin::SkinMethod;
    pub use sinew_ecs::{MeshMode, Runtime, RuntimeConfig, SpawnParams};
    pub use sinew_math::{DualQuat, SkinPalette};
}
