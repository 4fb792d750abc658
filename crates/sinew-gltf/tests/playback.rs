//! Bind pose and whole-clip playback on the real models.

mod common;

use glam::Vec3;
use sinew_deform::skin::SkinMethod;
use sinew_gltf::deform::Deformer;

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        })
}

/// Skinning with every palette matrix at `global(joint) · IBM = identity` (the bind pose)
/// reproduces the bind positions, for every skinned model in the shared folder.
#[test]
fn bind_pose_reproduces_bind_positions() {
    let mut skinned = 0;
    for path in common::all_models() {
        let model = sinew_gltf::load(&path).unwrap();
        if model.skins.is_empty() {
            continue;
        }
        let mut d = Deformer::new(&model).unwrap();
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            let out = d.evaluate_bind(method).unwrap().to_vec();
            for p in out.iter().filter(|p| model.nodes[p.node].skin.is_some()) {
                let src = &model.meshes[p.mesh].primitives[p.primitive];
                if src.influences == 0 {
                    continue;
                }
                let (lo, hi) = bounds(&src.positions);
                let diag = (hi - lo).length().max(1e-6);
                for (v, (a, b)) in p.positions.iter().zip(&src.positions).enumerate() {
                    assert!(
                        (*a - *b).length() <= 1e-5 * diag,
                        "{}: vertex {v}: {a} vs bind {b}",
                        path.display()
                    );
                }
                skinned += 1;
            }
        }
    }
    assert!(skinned >= 20, "only {skinned} skinned primitives checked");
}

/// Bounds of all deformed primitives together.
fn union(prims: &[sinew_gltf::deform::DeformedPrimitive]) -> (Vec3, Vec3) {
    prims
        .iter()
        .map(|p| bounds(&p.positions))
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), (l, h)| {
            (lo.min(l), hi.max(h))
        })
}

/// Plays every clip over its whole duration (61 samples, LBS and DQS): positions stay finite and
/// the deformed bounds stay inside the rest bounds scaled 10x about their centre (per axis; a
/// flat axis gets 5% of the diagonal as its half-extent).
fn play_all(rel: &str) {
    let path = common::model(rel);
    let model = sinew_gltf::load(&path).unwrap();
    assert!(!model.animations.is_empty(), "{rel} has no clips");
    let mut d = Deformer::new(&model).unwrap();
    let (blo, bhi) = union(d.evaluate(None, 0.0, SkinMethod::Lbs).unwrap());
    let centre = (blo + bhi) * 0.5;
    let half = ((bhi - blo) * 0.5).max(Vec3::splat((bhi - blo).length() * 0.05));
    let (alo, ahi) = (centre - 10.0 * half, centre + 10.0 * half);
    for (ai, a) in model.animations.iter().enumerate() {
        let steps = 60;
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            for k in 0..=steps {
                let t = a.start + a.duration() * k as f32 / steps as f32;
                let out = d.evaluate(Some(ai), t, method).unwrap();
                for p in out {
                    assert!(
                        p.positions.iter().all(|v| v.is_finite()),
                        "{rel} clip {ai} t={t}: non-finite"
                    );
                }
                let (lo, hi) = union(out);
                assert!(
                    lo.cmpge(alo).all() && hi.cmple(ahi).all(),
                    "{rel} clip {} t={t}: bounds {lo}..{hi} outside 10x rest bounds {blo}..{bhi}",
                    a.name
                );
            }
        }
    }
}

#[test]
fn fox_plays() {
    play_all("Fox/Fox.glb");
}

#[test]
fn cesium_man_plays() {
    play_all("CesiumMan/CesiumMan.glb");
}

#[test]
fn rigged_figure_plays() {
    play_all("RiggedFigure/RiggedFigure.glb");
}

#[test]
fn recursive_skeletons_plays() {
    play_all("RecursiveSkeletons/RecursiveSkeletons.glb");
}

#[test]
fn morph_stress_test_loads_and_plays() {
    let model = sinew_gltf::load(common::model("MorphStressTest/MorphStressTest.gltf")).unwrap();
    assert_eq!(model.meshes[0].weights.len(), 8);
    play_all("MorphStressTest/MorphStressTest.gltf");
}
