//! Entry points of the fuzz targets (`fuzz/`, cargo-fuzz), kept in the library so that a plain
//! `#[test]` replays every input the fuzzer ever found (`tests/fuzz_regressions/`) with
//! `cargo test`, on stable, without libFuzzer.
//!
//! Each function takes arbitrary bytes and must return (an error is fine) without panicking,
//! aborting, hanging or allocating without bound; the fuzz targets call them and nothing else.

use glam::{Affine3A, Quat, Vec2, Vec3, Vec4};
use sinew_anim::{
    ClipBuilder, Interpolation, JointDef, LocalPose, RotationMode, SamplingContext, Skeleton,
    SkinPalette, Transform,
};
use sinew_deform::lattice::{Lattice, LatticeBasis, LatticeBinding};
use sinew_deform::skin::{SkinBinding, SkinMethod, skin, skin_par};
use sinew_deform::warp::{MlsMethod, MlsWarp};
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
                // Validated, bounded input (|x| < 1e4 everywhere) gives finite output.
                let small = |v: &Vec3| v.abs().max_element() < 1e4;
                if finite
                    && p.positions.iter().all(small)
                    && world
                        .iter()
                        .all(|m| m.translation.abs().max_element() < 1e4)
                    && palette.matrices.iter().all(|m| {
                        m.matrix3.abs().to_cols_array().iter().all(|x| *x < 1e4)
                            && m.translation.abs().max_element() < 1e4
                    })
                    && let Some(v) = pos.iter().position(|v| !v.is_finite())
                {
                    return Err(stage(
                        "frame",
                        &format!("{method:?} gave a non-finite position at vertex {v}"),
                    ));
                }
            }
            summary.skinned_vertices += n;
        }
    }
    Ok(summary)
}

/// Reads fuzz bytes as small typed values; past the end it yields zeros.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    /// Any bit pattern (NaN and infinities included).
    fn raw_f32(&mut self) -> f32 {
        f32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    /// A finite value in −8..8 (most fuzz values should get past validation).
    fn f32(&mut self) -> f32 {
        let v = u16::from_le_bytes([self.u8(), self.u8()]);
        (v as f32 / 65535.0 - 0.5) * 16.0
    }
    /// One in 16 values raw, the rest finite.
    fn mixed_f32(&mut self) -> f32 {
        if self.u8().is_multiple_of(16) {
            self.raw_f32()
        } else {
            self.f32()
        }
    }
    fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.mixed_f32(), self.mixed_f32(), self.mixed_f32())
    }
    fn vec2(&mut self) -> Vec2 {
        Vec2::new(self.mixed_f32(), self.mixed_f32())
    }
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Clip sampling with arbitrary tracks, keys and times: a clip built by `ClipBuilder` (which
/// validates it) on a small chain skeleton, sampled at arbitrary times by [`sinew_anim::sample`]
/// (with one context, so cursors move forwards and backwards) and `sample_uncached`.
/// Returns the number of samples taken.
///
/// # Panics
/// When the cached and uncached samplers disagree on any bit (their documented invariant).
pub fn sample_clip(bytes: &[u8]) -> usize {
    let mut r = Reader(bytes);
    let joints = 1 + (r.u8() % 8) as usize;
    let defs: Vec<JointDef> = (0..joints)
        .map(|i| {
            JointDef::new(
                format!("j{i}"),
                i.checked_sub(1),
                Transform::new(Vec3::Y, Quat::IDENTITY, Vec3::ONE),
            )
        })
        .collect();
    let Ok((skeleton, _)) = Skeleton::new(defs) else {
        return 0;
    };
    let mut b = ClipBuilder::new("fuzz");
    let tracks = r.u8() % 6;
    for _ in 0..tracks {
        let kind = r.u8();
        let joint = (r.u8() % 10) as usize;
        let interp = match r.u8() % 3 {
            0 => Interpolation::Step,
            1 => Interpolation::Linear,
            _ => Interpolation::CubicSpline,
        };
        let keys = (r.u8() % 6) as usize;
        let mut t = 0.0f32;
        let times: Vec<f32> = (0..keys)
            .map(|_| {
                t += r.mixed_f32().abs() * 0.25;
                t
            })
            .collect();
        let per = if interp == Interpolation::CubicSpline {
            3
        } else {
            1
        };
        let n = keys * per + r.u8().is_multiple_of(4) as usize;
        match kind % 4 {
            0 => {
                let v: Vec<Vec3> = (0..n).map(|_| r.vec3()).collect();
                b = b.translation(joint, interp, &times, &v);
            }
            1 => {
                let v: Vec<Quat> = (0..n)
                    .map(|_| {
                        Quat::from_xyzw(r.mixed_f32(), r.mixed_f32(), r.mixed_f32(), r.mixed_f32())
                    })
                    .collect();
                b = b.rotation(joint, interp, &times, &v);
            }
            2 => {
                let v: Vec<Vec3> = (0..n).map(|_| r.vec3()).collect();
                b = b.scale(joint, interp, &times, &v);
            }
            _ => {
                let width = 1 + (r.u8() % 3) as usize;
                let v: Vec<f32> = (0..n * width).map(|_| r.mixed_f32()).collect();
                b = b.morph_weights(joint % 4, width, interp, &times, &v);
            }
        }
    }
    let Ok(clip) = b.build() else {
        return 0;
    };
    let morphs = clip.morph_end();
    let mut cached = LocalPose::rest(&skeleton, morphs);
    let mut fresh = LocalPose::rest(&skeleton, morphs);
    let mut ctx = SamplingContext::default();
    let mut samples = 0;
    for _ in 0..(1 + r.u8() % 8) {
        let t = r.mixed_f32();
        let mode = if r.u8().is_multiple_of(2) {
            RotationMode::Slerp
        } else {
            RotationMode::Nlerp
        };
        let a = sinew_anim::sample(&clip, &skeleton, &mut ctx, t, mode, &mut cached);
        let u = sinew_anim::sample_uncached(&clip, &skeleton, t, mode, &mut fresh);
        assert_eq!(
            a.is_ok(),
            u.is_ok(),
            "sample and sample_uncached disagree at t = {t}"
        );
        if a.is_ok() {
            let flat = |p: &LocalPose| -> Vec<f32> {
                let mut v: Vec<f32> = p.translations.iter().flat_map(|x| x.to_array()).collect();
                v.extend(p.rotations.iter().flat_map(|x| x.to_array()));
                v.extend(p.scales.iter().flat_map(|x| x.to_array()));
                v.extend(&p.morph_weights);
                v
            };
            assert!(
                same_bits(&flat(&cached), &flat(&fresh)),
                "sample and sample_uncached differ at t = {t}"
            );
            samples += 1;
        }
    }
    samples
}

/// Skin binding + LBS and DQS with arbitrary streams, influences and palettes, on one thread
/// and on the pool. Returns the vertices skinned.
///
/// # Panics
/// When `skin` and `skin_par` differ in any bit (their documented invariant).
pub fn skin_streams(bytes: &[u8]) -> usize {
    let mut r = Reader(bytes);
    let n = (r.u8() % 64) as usize;
    let k = 1 + (r.u8() % 8) as usize;
    let palette_len = 1 + (r.u8() % 16) as usize;
    let joints: Vec<u16> = (0..n * k)
        .map(|_| (r.u8() as usize % (palette_len + 1)) as u16)
        .collect();
    let weights: Vec<f32> = (0..n * k).map(|_| r.mixed_f32().abs()).collect();
    let Ok(binding) = SkinBinding::new(k, joints, weights, palette_len) else {
        return 0;
    };
    let mats: Vec<Affine3A> = (0..palette_len)
        .map(|_| {
            let q = Quat::from_xyzw(r.f32(), r.f32(), r.f32(), r.f32() + 8.0).normalize();
            let s = if r.u8().is_multiple_of(4) {
                r.vec3()
            } else {
                Vec3::ONE
            };
            Affine3A::from_scale_rotation_translation(s, q, r.vec3())
        })
        .collect();
    let mut palette = SkinPalette::with_len(palette_len);
    palette.set_from_matrices(&mats);
    let positions: Vec<Vec3> = (0..n).map(|_| r.vec3()).collect();
    let normals: Vec<Vec3> = (0..n).map(|_| r.vec3()).collect();
    let tangents: Vec<Vec4> = (0..n).map(|_| r.vec3().extend(1.0)).collect();
    let input = VertexStreams {
        positions: &positions,
        normals: Some(&normals),
        tangents: Some(&tangents),
    };
    let run = |method, par: bool| {
        let mut pos = vec![Vec3::ZERO; n];
        let mut nrm = vec![Vec3::ZERO; n];
        let mut tan = vec![Vec4::ZERO; n];
        let mut out = VertexStreamsMut {
            positions: &mut pos,
            normals: Some(&mut nrm),
            tangents: Some(&mut tan),
        };
        let r = if par {
            skin_par(method, &binding, &palette, &input, &mut out)
        } else {
            skin(method, &binding, &palette, &input, &mut out)
        };
        r.map(|()| {
            let mut v: Vec<f32> = pos.iter().flat_map(|x| x.to_array()).collect();
            v.extend(nrm.iter().flat_map(|x| x.to_array()));
            v.extend(tan.iter().flat_map(|x| x.to_array()));
            v
        })
    };
    for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
        let one = run(method, false);
        let par = run(method, true);
        assert_eq!(
            one.is_ok(),
            par.is_ok(),
            "{method:?}: skin and skin_par disagree"
        );
        if let (Ok(a), Ok(b)) = (one, par) {
            assert!(same_bits(&a, &b), "{method:?}: skin and skin_par differ");
        }
    }
    n
}

/// A free-form lattice with arbitrary placement, resolution, basis and displacements deforming
/// arbitrary points, and an MLS warp with arbitrary handles, alpha and targets (single thread
/// and pool). Returns the points deformed.
///
/// # Panics
/// When the MLS warp's `apply` and `apply_par` differ in any bit (their documented invariant).
pub fn lattice_and_warp(bytes: &[u8]) -> usize {
    let mut r = Reader(bytes);
    let mut done = 0;
    // Lattice.
    let placement = Affine3A::from_mat3_translation(
        glam::Mat3::from_cols(r.vec3(), r.vec3(), r.vec3()) + glam::Mat3::IDENTITY,
        r.vec3(),
    );
    let res = [
        2 + (r.u8() % 4) as usize,
        2 + (r.u8() % 4) as usize,
        2 + (r.u8() % 4) as usize,
    ];
    let basis = if r.u8().is_multiple_of(2) {
        LatticeBasis::Bernstein
    } else {
        LatticeBasis::BSpline
    };
    let n = (r.u8() % 48) as usize;
    let points: Vec<Vec3> = (0..n).map(|_| r.vec3()).collect();
    if let Ok(mut lattice) = Lattice::new(placement, res, basis) {
        let d: Vec<Vec3> = (0..lattice.len()).map(|_| r.vec3()).collect();
        let _ = lattice.set_displacements(&d);
        if let Ok(binding) = LatticeBinding::bind(&lattice, &points) {
            let normals: Vec<Vec3> = (0..n).map(|_| r.vec3()).collect();
            let input = VertexStreams {
                positions: &points,
                normals: Some(&normals),
                tangents: None,
            };
            let mut pos = vec![Vec3::ZERO; n];
            let mut nrm = vec![Vec3::ZERO; n];
            let mut out = VertexStreamsMut {
                positions: &mut pos,
                normals: Some(&mut nrm),
                tangents: None,
            };
            if sinew_deform::lattice::deform(&lattice, &binding, &input, &mut out).is_ok() {
                done += n;
            }
        }
    }
    // MLS warp.
    let method = match r.u8() % 3 {
        0 => MlsMethod::Affine,
        1 => MlsMethod::Similarity,
        _ => MlsMethod::Rigid,
    };
    let alpha = r.mixed_f32();
    let h = (r.u8() % 8) as usize;
    let handles: Vec<Vec2> = (0..h).map(|_| r.vec2()).collect();
    let m = (r.u8() % 48) as usize;
    let pts: Vec<Vec2> = (0..m).map(|_| r.vec2()).collect();
    if let Ok(warp) = MlsWarp::new(method, alpha, &handles, &pts) {
        let targets: Vec<Vec2> = (0..h).map(|_| r.vec2()).collect();
        let mut a = vec![Vec2::ZERO; m];
        let mut b = vec![Vec2::ZERO; m];
        let ra = warp.apply(&targets, &mut a);
        let rb = warp.apply_par(&targets, &mut b);
        assert_eq!(ra.is_ok(), rb.is_ok(), "MLS apply and apply_par disagree");
        if ra.is_ok() {
            let fa: Vec<f32> = a.iter().flat_map(|v| v.to_array()).collect();
            let fb: Vec<f32> = b.iter().flat_map(|v| v.to_array()).collect();
            assert!(same_bits(&fa, &fb), "MLS apply and apply_par differ");
            done += m;
        }
    }
    done
}
