//! Deformed positions of the AssetGenerator skin/sampler models and the morph samples equal the
//! f64 reference of `common::reference` (≤ 1e-5 × bounding-box diagonal).

mod common;

use common::reference;
use sinew_deform::skin::SkinMethod;
use sinew_gltf::deform::Deformer;

/// Compares every deformed primitive of `rel` at `times` (fractions of the first clip's end;
/// the rest pose when the model has no clip) with the reference.
fn check(rel: &str, fractions: &[f64]) -> usize {
    let path = common::model(rel);
    let model = sinew_gltf::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let mut d = Deformer::new(&model).unwrap();
    let mut checked = 0;
    let clip = if model.animations.is_empty() {
        None
    } else {
        Some(0)
    };
    for &fr in fractions {
        let (t, pose) = match clip {
            Some(c) => {
                let t = model.animations[c].end as f64 * fr;
                (t, reference::sample(&doc, &buffers, c, t))
            }
            None => (0.0, reference::rest(&doc)),
        };
        let out = d
            .evaluate(clip, t as f32, SkinMethod::Lbs)
            .unwrap()
            .to_vec();
        assert!(!out.is_empty(), "{rel}: nothing to deform");
        for p in &out {
            let expect = reference::positions(&doc, &buffers, &pose, p.node, p.primitive);
            let diag = common::diagonal(expect.iter().copied()).max(1e-3);
            assert_eq!(expect.len(), p.positions.len());
            for (v, (e, g)) in expect.iter().zip(&p.positions).enumerate() {
                let err = (0..3)
                    .map(|c| (e[c] - g[c] as f64).powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!(
                    err <= 1e-5 * diag,
                    "{rel} t={t} node {} prim {} vertex {v}: got {g:?}, expected {e:?}",
                    p.node,
                    p.primitive
                );
            }
            checked += 1;
        }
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

#[test]
fn morph_models_match_weighted_deltas() {
    for rel in [
        "SimpleMorph/SimpleMorph.gltf",
        "AnimatedMorphCube/AnimatedMorphCube.gltf",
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
