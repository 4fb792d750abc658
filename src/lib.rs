//! Sinew: a real-time deformation runtime.
//!
//! This facade re-exports the workspace crates so applications depend on one package:
//! [`math`] (quaternions, dual quaternions), [`anim`] (skeletons, clips, palettes),
//! [`deform`] (skinning, morph, lattice, warp, cage), [`weights`] (bone heat, BBW, MVC),
//! [`gltf`] (import/export), [`ecs`] (the bevy_ecs runtime) and [`assets`] (procedural rigs).

pub use sinew_anim as anim;
pub use sinew_assets as assets;
pub use sinew_deform as deform;
pub use sinew_ecs as ecs;
pub use sinew_gltf as gltf;
pub use sinew_math as math;
pub use sinew_weights as weights;
