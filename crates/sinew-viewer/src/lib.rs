//! Sinew viewer: a winit window over the ECS Runtime and sinew-gpu. Opens a glTF (command line
//! or drag-and-drop) as one character of a `sinew_ecs::Runtime` whose meshes the GPU backend
//! deforms, plays its clips, switches LBS/DQS and CPU/GPU deformation, orbits and zooms, shows
//! the skeleton and a lattice cage whose points can be dragged, and writes screenshots for
//! scripted runs (`--frames N --screenshot F.png`).
//!
//! The on-screen help and status lines use a built-in bitmap font ([`font`]): there is no
//! panel toolkit. The viewer knows nothing of the deformation math: the Runtime and
//! `sinew_gpu::ecs::GpuBackend` evaluate the character ([`model`], also used by `sinew render`).

#![warn(missing_docs)]

pub mod app;
pub mod cage;
pub mod font;
pub mod model;
pub mod warp_image;
