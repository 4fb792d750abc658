//! Assets Sinew makes itself, in code, so tests, benchmarks and the demo need no file:
//! the procedural rigs (twist arm, bent arm), the built-in character and closed shapes
//! (cylinder, box, sphere). The `.glb` files
//! beside this crate are written from these by `sinew gen-assets`.

#![forbid(unsafe_code)]

pub mod arms;
pub mod character;
pub mod shapes;
