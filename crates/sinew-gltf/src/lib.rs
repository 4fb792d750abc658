//! Sinew's glTF 2.0 import and export.
//!
//! - [`load`] / [`from_slice`]: read `.gltf` (external or data-URI buffers) and `.glb` into a
//!   validated [`Model`]: every node a joint, meshes as SoA primitive streams, skins, morph targets
//!   and animations. Accessors are decoded by hand after checking bounds, strides, counts and
//!   component types; bad input is a [`GltfError`] naming the file, object and index — never a
//!   panic. URIs must stay inside the model's folder; sizes are capped by [`LoadOptions`].
//! - [`anim::to_anim`]: the model in `sinew-anim`'s terms (skeleton of every node, skins, clips
//!   on the glTF timeline, morph-weight slots and their defaults).
//! - [`export`]: writing baked meshes and rigs as `.glb`.
//!
//! This crate evaluates nothing: characters are sampled, posed and deformed on the one
//! evaluation path, `sinew-character`
//! (`CharacterModel::from_gltf`, `CharacterInstance`). It knows nothing of ECS or the GPU; the
//! math lives in `sinew-deform` and `sinew-anim`.

#![forbid(unsafe_code)]
// Checks on untrusted floats are written `!(x > limit)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod accessor;
pub mod anim;
pub mod error;
pub mod export;
pub mod fuzz;
mod import;
mod json;
pub mod material;
pub mod model;
mod source;
pub mod texture;

/// The `gltf` crate this one builds on, re-exported so tools and benchmarks can compare against
/// it without a dependency of their own.
pub use gltf;

pub use error::{ErrorKind, GltfError};
pub use import::{from_slice, from_slice_with_resources, load, load_with};
pub use material::Materials;
pub use model::*;
pub use source::{ExternalFile, LoadOptions, external_files};
