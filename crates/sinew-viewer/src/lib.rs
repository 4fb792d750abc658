//! Sinew viewer: a winit window over the ECS Runtime and sinew-gpu. Opens a glTF (command line
//! or drag-and-drop) as one character of a `sinew_ecs::Runtime` whose meshes the GPU backend
//! deforms, plays its clips, switches LBS/DQS/CoR and CPU/GPU deformation, orbits and zooms,
//! shows the skeleton and a lattice cage whose points can be dragged, and writes screenshots
//! for scripted runs (`--frames N --screenshot F.png`, `--keys`, `--ui method=cor`).
//!
//! The controls and all text are an egui side panel ([`ui`], painted by [`gui`] over the 3D
//! view in the same frame) that edits a plain [`ui::UiState`]; keys are shortcuts into the same
//! state. The viewer knows nothing of the deformation math: the Runtime and
//! `sinew_gpu::ecs::GpuBackend` evaluate the character ([`model`], also used by `sinew render`).

#![warn(missing_docs)]

pub mod app;
pub mod cage;
pub mod gui;
pub mod model;
pub mod ui;
pub mod warp_image;
