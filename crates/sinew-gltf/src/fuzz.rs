//! Entry points of the fuzz targets (`fuzz/`, cargo-fuzz), kept in the library so that a plain
//! `#[test]` replays every input the fuzzer ever found (`tests/fuzz_regressions/`) with
//! `cargo test`, on stable, without libFuzzer.
//!
//! Each function takes arbitrary bytes and must return (an error is fine) without panicking,
//! aborting, hanging or allocating without bound; the fuzz targets call them and nothing else.

use glam::{Affine3A, Vec3};
use sinew_anim::{LocalPose, RotationMode, SkinPalette};
use sinew_deform::skin::{SkinBinding, SkinMethod, skin};
use sinew_deform::{VertexStreams, VertexStreamsMut};

use crate::error::{ErrorKind, GltfError, Result};
use crate::{LoadOptions, from_slice};

/// Largest input the importer target accepts (longer inputs are refused, not truncated).
pub const MAX_INPUT: usize = 1 << 20;

/// What one frame produced, so tests can assert on it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSummary {
    /// Skeleton joints (one per node).
    pub joints: usize,
    /// Vertices skinned (LBS and DQS each) over all skinned primitives.
    pub skinned_vertices: usize,
    /// Clips sampled.
    pub clips: usize,
}

/// Limits for fuzzing: small enough that no input can make one run slow or large.
pub fn fuzz_options() -> LoadOptions {
    LoadOptions {
        max_file_bytes: MAX_INPUT as u64,
        max_buffer_bytes: 16 << 20,
        max_total_bytes: 32 << 20,
        max_decoded_bytes: 64 << 20,
        max_depth: 256,
    }
}

/// glTF or GLB bytes → import (from memory: external URIs are refused) → `sinew-anim` model →
/// one frame: every clip sampled at its middle, model-space matrices, and every skinned
/// primitive deformed by both LBS and DQS through the skinning kernels. Any output that is not
/// finite where the inputs were is an error (the caller's fuzz target panics on that kind).
///
/// # Errors
/// Whatever the importer or a stage refuses; [`ErrorKind::Invalid`] with context `"frame"` if
/// a stage produced a non-finite value from validated input (a bug the fuzzer should report).
pub fn import_one_frame(bytes: &[u8]) -> Result<FrameSummary> {
    if bytes.len() > MAX_INPUT {
        return Err(GltfError::new(
            ErrorKind::Limit,
            "file",
            "fuzz input over 1 MiB",
        ));
    }
    let model = from_slice(bytes, None, "fuzz", &fuzz_options())?;
    let anim = crate::anim::to_anim(&model)?;
    let stage = |what: &str, e: &dyn std::fmt::Display| {
        GltfError::new(ErrorKind::Invalid, what.to_owned(), e.to_string())
    };
    let mut summary = FrameSummary {
        joints: anim.skeleton.len(),
        ..FrameSummary::default()
    };
    let mut pose = LocalPose::rest(&anim.skeleton, anim.morph_count);
    for clip in &anim.clips {
        let t = 0.5 * clip.duration();
        sinew_anim::sample_uncached(clip, &anim.skeleton, t, RotationMode::Slerp, &mut pose)
            .map_err(|e| stage("sample", &e))?;
        summary.clips += 1;
    }
    let mut world = vec![Affine3A::IDENTITY; anim.skeleton.len()];
    sinew_anim::local_to_model(&anim.skeleton, &pose, None, &mut world)
        .map_err(|e| stage("local_to_model", &e))?;
    let finite = world.iter().all(|m| m.is_finite());
    for node in &model.nodes {
        let (Some(m), Some(s)) = (node.mesh, node.skin) else {
            continue;
        };
        let skin_def = &anim.skins[s];
        let mut palette = SkinPalette::with_len(skin_def.len());
        sinew_anim::compute_palette(skin_def, &world, &mut palette)
            .map_err(|e| stage("palette", &e))?;
        for p in &model.meshes[m].primitives {
            if p.influences == 0 {
                continue;
            }
            let binding = SkinBinding::new(
                p.influences,
                p.joints.clone(),
                p.weights.clone(),
                skin_def.len(),
            )
            .map_err(|e| stage("skin binding", &e))?;
            let input = VertexStreams {
                positions: &p.positions,
                normals: p.normals.as_deref(),
                tangents: p.tangents.as_deref(),
            };
            let n = p.positions.len();
            let mut pos = vec![Vec3::ZERO; n];
            let mut nrm = p.normals.as_ref().map(|_| vec![Vec3::ZERO; n]);
            let mut tan = p.tangents.as_ref().map(|_| vec![glam::Vec4::ZERO; n]);
            for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
                let mut out = VertexStreamsMut {
                    positions: &mut pos,
                    normals: nrm.as_deref_mut(),
                    tangents: tan.as_deref_mut(),
                };
                skin(method, &binding, &palette, &input, &mut out)
                    .map_err(|e| stage("skin", &e))?;
                if finite && palette.matrices.iter().all(|m| m.is_finite()) {
                    // Finite inputs, weights summing to 1: the positions must be finite.
                    if let Some(v) = pos.iter().position(|v| !v.is_finite()) {
                        return Err(stage(
                            "frame",
                            &format!("{method:?} gave a non-finite position at vertex {v}"),
                        ));
                    }
                }
            }
            summary.skinned_vertices += n;
        }
    }
    Ok(summary)
}
