//! Sinew's GPU path on wgpu: compute deformers, a forward renderer, offscreen capture to PNG.
//!
//! - [`GpuContext`] opens an adapter; having none is an ordinary [`GpuError::NoAdapter`] whose
//!   message says how to get one (a GPU driver, or Mesa's software Vulkan).
//! - [`DeformBatch`] runs morph → skin (LBS | DQS | CoR, two-phase for scaled joints) →
//!   lattice → MLS warp — the CPU deformer chain's order and rules — as WGSL compute shaders
//!   (top-level `shaders/`) over many mesh instances at once: one dispatch per stage for every
//!   instance, buffers created once, each per-frame input (all palettes, all morph weights, all
//!   lattice displacements, all warp targets) uploaded in one write ([`FrameStats`]). Its
//!   output is a vertex buffer the renderer draws from directly, with the deformed tangents
//!   (when meshes have them) in a region after the vertices. The lattice stage follows
//!   `sinew_deform::lattice`'s binding rule (outside points unchanged), uploading a CPU
//!   `LatticeBinding` or binding on the GPU with the same rule; the warp stage evaluates
//!   `sinew_deform::warp::MlsWarp` (affine, similarity, rigid) for points bound to its first
//!   input, as `sinew_character::WarpStage` does.
//! - [`Renderer`] draws lit meshes, line and point overlays (skeletons, lattice cages, warp
//!   handles) and textured 2D grids (warped images), to a window surface or offscreen
//!   ([`OffscreenTarget`], read back to an RGBA image).
//! - [`GpuImageWarp`] warps an RGBA8 image by MLS handles on the GPU by the rule of
//!   `sinew_deform::warp::ImageWarp` (its grid moved by a batch's warp stage, rasterised with
//!   the CPU's pixel centres, bilinear fixed-point sampling and transparent background).
//!
//! - [`ecs::GpuBackend`] is the GPU backend of `sinew-ecs`'s deformer stack: mesh entities it
//!   adopts are skipped by the CPU Deform set and deformed in one batch from the palettes,
//!   morph weights, lattices and warp targets; sprites it adopts are deformed there from their
//!   handle targets. Only custom stages (and stages out of the chain's order) are refused.
//!
//! Apart from that bridge, this crate knows nothing of glTF files, clips or the ECS: callers
//! hand it vertex streams, influences and palettes (`sinew_math::SkinPalette`) as plain slices.

mod context;
mod deform;
pub mod ecs;
mod error;
mod image_warp;
mod render;

pub use context::{GpuContext, REQUIRE_GPU_ENV, quiet_backends, require_gpu};
pub use deform::{
    DeformBatch, Deformers, FrameStats, GpuVertex, InstanceInfo, LatticeBindMode, LatticeDesc,
    MAX_GPU_BERNSTEIN, MeshDesc, MorphDesc, SkinDesc, WarpDesc, read_buffer, vertex_bytes,
};
pub use error::GpuError;
pub use image_warp::{GpuImageWarp, IMAGE_WARP_FORMAT};
pub use render::gltf::{GltfMaterials, vertex_attributes};
pub use render::{
    AlphaMode, BACKGROUND_GRADIENT, GpuMaterial, GpuTexture, Ground, MaterialDesc, MeshLook,
    SamplerDesc, Shading, TextureSlot, VertexAttributes, attribute_buffer,
};
pub use render::{
    Camera, DEPTH_FORMAT, DrawMesh, GridVertex, LineVertex, OFFSCREEN_FORMAT, OffscreenTarget,
    OrbitCamera, PointSprite, Renderer, Scene, TexturedGrid, depth_view, index_buffer,
    read_texture_rgba,
};
/// The wgpu version this crate is built on (so callers name the same types).
pub use wgpu;
