//! Conversion into sinew-anim: the skeleton/clip path gives the same node globals as the
//! importer's own glTF sampler, for skinned characters, plain node animation and cubic splines.

mod common;

use glam::{Affine3A, Mat4};
use sinew_anim::{LocalPose, RotationMode, SamplingContext, local_to_model, sample};
use sinew_gltf::sample::{Pose, globals};

fn compare(rel: &str) {
    let model = sinew_gltf::load(common::model(rel)).unwrap();
    let am = sinew_gltf::anim::to_anim(&model).unwrap();
    assert_eq!(am.skeleton.len(), model.nodes.len());
    assert_eq!(am.clips.len(), model.animations.len());
    for (s, k) in model.skins.iter().zip(&am.skins) {
        assert_eq!(s.joints.len(), k.len());
    }
    let mut pose = Pose::rest(&model);
    let mut g = vec![Mat4::IDENTITY; model.nodes.len()];
    let mut local = LocalPose::rest(&am.skeleton, am.morph_count);
    let mut ctx = SamplingContext::new();
    let mut model_space = vec![Affine3A::IDENTITY; model.nodes.len()];
    for (ai, a) in model.animations.iter().enumerate() {
        for k in 0..=20 {
            let t = a.start + a.duration() * k as f32 / 20.0;
            sinew_gltf::sample::sample(&model, ai, t, &mut pose);
            globals(&model, &pose, &mut g);
            sample(
                &am.clips[ai],
                &am.skeleton,
                &mut ctx,
                t,
                RotationMode::Slerp,
                &mut local,
            )
            .unwrap();
            local_to_model(&am.skeleton, &local, None, &mut model_space).unwrap();
            for (n, gn) in g.iter().enumerate().take(model.nodes.len()) {
                let j = am.node_to_joint[n] as usize;
                let a = Mat4::from(model_space[j]);
                let scale = gn
                    .abs()
                    .to_cols_array()
                    .iter()
                    .fold(1.0f32, |m, &x| m.max(x));
                assert!(
                    a.abs_diff_eq(*gn, 1e-4 * scale),
                    "{rel} clip {ai} t={t} node {n}: {a} vs {}",
                    *gn
                );
            }
        }
    }
}

#[test]
fn fox_converts() {
    compare("Fox/Fox.glb");
}

#[test]
fn cesium_man_converts() {
    compare("CesiumMan/CesiumMan.glb");
}

#[test]
fn interpolation_test_converts() {
    compare("InterpolationTest/InterpolationTest.glb");
}

#[test]
fn recursive_skeletons_converts() {
    compare("RecursiveSkeletons/RecursiveSkeletons.glb");
}
