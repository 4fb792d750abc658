//! Sinew GPU path on wgpu: compute deformers, renderer, offscreen capture.
