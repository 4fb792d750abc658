//! Conversion into sinew-anim: the skeleton/clip path (`anim::to_anim`, then `sinew_anim`'s
//! sample and local → model) gives the node globals of the f64 reference of
//! `common::reference` (spec sampling on the `gltf` crate's reader), for skinned characters,
//! plain node animation, node matrices and cubic splines.

mod common;

use common::reference;
use glam::{Affine3A, Mat4};
use sinew_anim::{LocalPose, RotationMode, SamplingContext, local_to_model, sample};

fn compare(rel: &str) {
    let path = common::model(rel);
    let model = sinew_gltf::load(&path).unwrap();
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let am = sinew_gltf::anim::to_anim(&model).unwrap();
    assert_eq!(am.skeleton.len(), model.nodes.len());
    assert_eq!(am.clips.len(), model.animations.len());
    for (s, k) in model.skins.iter().zip(&am.skins) {
        assert_eq!(s.joints.len(), k.len());
        for (&node, &joint) in s.joints.iter().zip(k.joints()) {
            assert_eq!(
                am.node_to_joint[node], joint,
                "{rel}: skin joint of node {node}"
            );
        }
    }
    let mut local = LocalPose::rest(&am.skeleton, am.morph_count);
    let mut ctx = SamplingContext::new();
    let mut model_space = vec![Affine3A::IDENTITY; model.nodes.len()];
    let mut checked = 0;
    for (ai, a) in model.animations.iter().enumerate() {
        for k in 0..=20 {
            let t = a.start + a.duration() * k as f32 / 20.0;
            let expect = reference::globals(&doc, &reference::sample(&doc, &buffers, ai, t as f64));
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
            for (n, e) in expect.iter().enumerate() {
                let j = am.node_to_joint[n] as usize;
                let got = Mat4::from(model_space[j]).to_cols_array_2d();
                let scale = e.iter().flatten().fold(1.0f64, |m, &x| m.max(x.abs()));
                for c in 0..4 {
                    for r in 0..4 {
                        assert!(
                            (got[c][r] as f64 - e[c][r]).abs() <= 1e-4 * scale,
                            "{rel} clip {ai} t={t} node {n} [{c}][{r}]: {got:?} vs {e:?}"
                        );
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 0, "{rel}: nothing checked");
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

#[test]
fn node_animation_converts() {
    for i in 0..=5 {
        compare(&format!(
            "AssetGenerator/Animation_Node/Animation_Node_{i:02}.gltf"
        ));
    }
    compare("BoxAnimated/BoxAnimated.glb");
}
