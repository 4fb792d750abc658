//! Sinew animation: skeletons, clips, sampling, blending, local-to-model, skinning palettes.
