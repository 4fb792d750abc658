//! Deformed positions of a `CharacterInstance` (the one evaluation path: sample, blend,
//! local → model, palettes, then each mesh's chain) on the AssetGenerator skin, sampler and
//! node models, the skinned samples and the morph samples equal the f64 reference of
//! `common::reference` (≤ 1e-5 × bounding-box diagonal), for every primitive of every scene
//! mesh node — skinned, morphed and rigid — with LBS.
#![cfg(feature = "gltf")]

mod common;

use common::reference;
use sinew_deform::skin::SkinMethod;

/// Compares every mesh of `rel` at `fractions` of the first clip's end (the rest pose when the
/// model has no clip) with the reference; returns the number of meshes checked.
fn check(rel: &str, fractions: &[f64]) -> usize {
    let l = common::load(&common::model(rel));
    let clip = (!l.gltf.animations.is_empty()).then_some(0);
    let mut inst = common::instance(&l.character, clip, SkinMethod::Lbs);
    assert!(!inst.meshes().is_empty(), "{rel}: nothing to deform");
    let mut checked = 0;
    for &fr in fractions {
        let (t, pose) = match clip {
            Some(c) => {
                let t = l.gltf.animations[c].end as f64 * fr;
                (t, reference::sample(&l.doc, &l.buffers, c, t))
            }
            None => (0.0, reference::rest(&l.doc)),
        };
        common::pose_at(&mut inst, t as f32);
        checked += common::check_against_reference(&format!("{rel} t={t}"), &l, &inst, &pose);
    }
    checked
}

const FRACTIONS: &[f64] = &[0.0, 0.13, 0.25, 0.5, 0.77, 1.0];

#[test]
fn animation_skin_00_to_11() {
    for i in 0..=11 {
        let n = check(
            &format!("AssetGenerator/Animation_Skin/Animation_Skin_{i:02}.gltf"),
            FRACTIONS,
        );
        assert!(n > 0);
    }
}

#[test]
fn animation_skin_type_00_to_03() {
    for i in 0..=3 {
        check(
            &format!("AssetGenerator/Animation_SkinType/Animation_SkinType_{i:02}.gltf"),
            FRACTIONS,
        );
    }
}

#[test]
fn animation_sampler_type_00_to_02() {
    for i in 0..=2 {
        check(
            &format!("AssetGenerator/Animation_SamplerType/Animation_SamplerType_{i:02}.gltf"),
            FRACTIONS,
        );
    }
}

/// Rigid meshes under node animation: T/R/S LINEAR, T STEP, T and R CUBICSPLINE.
#[test]
fn animation_node_00_to_05() {
    for i in 0..=5 {
        check(
            &format!("AssetGenerator/Animation_Node/Animation_Node_{i:02}.gltf"),
            FRACTIONS,
        );
    }
}

#[test]
fn morph_models_match_weighted_deltas() {
    for rel in [
        "SimpleMorph/SimpleMorph.gltf",
        "AnimatedMorphCube/AnimatedMorphCube.gltf",
        "MorphPrimitivesTest/MorphPrimitivesTest.gltf",
    ] {
        check(rel, &[0.0, 0.1, 0.3, 0.5, 0.62, 0.9, 1.0]);
    }
}

#[test]
fn simple_skin_and_rigged_simple_match() {
    check("SimpleSkin/SimpleSkin.gltf", FRACTIONS);
    check("RiggedSimple/RiggedSimple.glb", FRACTIONS);
    check("RiggedFigure/RiggedFigure.glb", FRACTIONS);
}

/// Unskinned mesh nodes placed rigidly by their animated nodes.
#[test]
fn rigid_node_animation_matches() {
    for rel in [
        "AnimatedCube/AnimatedCube.gltf",
        "BoxAnimated/BoxAnimated.glb",
        "AnimatedTriangle/AnimatedTriangle.gltf",
        "InterpolationTest/InterpolationTest.glb",
    ] {
        assert!(check(rel, FRACTIONS) > 0, "{rel}");
    }
}
