//! Sinew viewer: a winit window over sinew-gpu.
