//! Sinew animation: skeletons, clips, sampling, blending, local→model and skinning palettes.
//!
//! This crate turns animation data into the skinning palettes that `sinew-deform`'s kernels
//! take. It knows nothing of ECS, glTF, meshes or the GPU: importers build its types, the ECS
//! crate schedules its functions.
//!
//! # Data (immutable, shared behind `Arc` between instances)
//! - [`Skeleton`]: joint names, parents in topological order (parents before children; input in
//!   any order is reordered once by [`Skeleton::new`], which returns a [`JointRemap`]), rest pose
//!   as local T/R/S, up to 65,535 joints, cycles rejected.
//! - [`Skin`]: a subset of a skeleton's joints (the mesh's joint indices) and inverse bind
//!   matrices (missing ones are identity).
//! - [`Clip`], built and validated by [`ClipBuilder`]: translation / rotation / scale tracks per
//!   joint and morph-weight tracks (first weight + width), each [`Interpolation::Step`],
//!   [`Interpolation::Linear`] (slerp for rotations) or [`Interpolation::CubicSpline`] exactly as
//!   glTF 2.0 defines them (clamped before the first and after the last key); named [`Event`]s.
//!   All keys live in a few contiguous buffers; tracks of one channel that share their key
//!   times (as glTF exporters write them) are stored interleaved, key by key, so sampling
//!   locates the time once per group and reads two contiguous rows.
//!
//! # Per-instance state (small, owned by each player)
//! - [`LocalPose`]: structure-of-arrays local transforms + morph weights.
//! - [`SamplingContext`]: one cached key cursor per track.
//! - [`Player`] + [`PlayerBuffers`]: clocks (speed, loop/clamp/ping-pong, pause, seek,
//!   cross-fade) and the scratch poses they sample into.
//!
//! # Jobs (plain functions: validate the inputs, then run; no allocation once buffers are sized)
//! 1. [`sample`] (or [`sample_uncached`]): clip + time → [`LocalPose`].
//! 2. [`blend`]: weighted [`Layer`]s with masks and additive layers → [`LocalPose`].
//! 3. [`local_to_model`]: [`LocalPose`] (+ optional root) → model matrices `&mut [Affine3A]`.
//! 4. [`compute_palette`]: skin + model matrices → `sinew_math::SkinPalette` (matrices, dual
//!    quaternions, stretch matrices when any joint scales or shears);
//!    [`compute_palette_parts`] with [`PaletteParts::Matrices`] writes the matrices alone, for
//!    linear blend skinning.
//!
//! 5. [`ik`]: two-bone, aim and foot-placement IK jobs (local rotation corrections, applied
//!    after blending and before the palette); [`retarget`] and [`mirror`] transform clips.
//!
//! [`Player::advance`] moves the clocks and reports [`FiredEvent`]s crossed since the previous
//! call (in order, across loop wraps, each exactly once) and, when enabled with
//! [`Player::set_root_motion`], the root joint's translation and yaw change ([`RootMotion`]).
//!
//! ```
//! use glam::{Affine3A, Quat, Vec3};
//! use sinew_anim::*;
//! let (skeleton, _remap) = Skeleton::new(vec![
//!     JointDef::new("root", None, Transform::IDENTITY),
//!     JointDef::new("tip", Some(0), Transform::from_translation(Vec3::X)),
//! ]).unwrap();
//! let clip = ClipBuilder::new("bend")
//!     .rotation(0, Interpolation::Linear, &[0.0, 1.0],
//!               &[Quat::IDENTITY, Quat::from_rotation_z(std::f32::consts::FRAC_PI_2)])
//!     .build().unwrap();
//! let mut ctx = SamplingContext::for_clip(&clip);
//! let mut pose = LocalPose::rest(&skeleton, 0);
//! sample(&clip, &skeleton, &mut ctx, 1.0, RotationMode::Slerp, &mut pose).unwrap();
//! let mut model = vec![Affine3A::IDENTITY; skeleton.len()];
//! local_to_model(&skeleton, &pose, None, &mut model).unwrap();
//! assert!(model[1].translation.abs_diff_eq(Vec3::Y.into(), 1e-6));
//! ```

mod blend;
mod clip;
mod error;
pub mod ik;
pub mod mirror;
mod model;
mod palette;
mod player;
mod pose;
pub mod retarget;
mod sample;
mod skeleton;

pub use blend::{BlendMode, DEFAULT_BLEND_THRESHOLD, Layer, blend, make_additive};
pub use clip::{Clip, ClipBuilder, Event, Interpolation, Track};
pub use error::{AnimError, Channel};
pub use model::local_to_model;
pub use palette::{PaletteParts, compute_palette, compute_palette_parts};
pub use player::{FiredEvent, LoopMode, MAX_LOOPS_PER_STEP, Player, PlayerBuffers, RootMotion};
pub use pose::LocalPose;
pub use sample::{RotationMode, SamplingContext, sample, sample_uncached};
pub use sinew_math::{DualQuat, SkinPalette};
pub use skeleton::{
    JointDef, JointRemap, MAX_JOINTS, NO_PARENT, Skeleton, Skin, Transform, topological_order,
};
