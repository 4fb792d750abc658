//! Bind pose and whole-clip playback of `CharacterInstance` on the real models.
#![cfg(feature = "gltf")]

mod common;

use glam::{Affine3A, Vec3};
use sinew_character::{CharacterInstance, DeformContext, Deformer, DeformerStack, Streams};
use sinew_deform::skin::SkinMethod;
use sinew_math::SkinPalette;

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        })
}

/// The skinning stage of the chain with every palette entry the identity (the bind pose:
/// `model(joint) · IBM = I`) reproduces the bind positions of every skinned mesh of every model
/// in the shared folder, LBS and DQS.
#[test]
fn bind_pose_reproduces_bind_positions() {
    let mut skinned = 0;
    for path in common::all_models() {
        let l = common::load(&path);
        for mesh in l.character.meshes.iter().filter(|m| m.skin.is_some()) {
            let (skin, _) = mesh.skin.as_ref().unwrap();
            let mut identity = SkinPalette::with_len(l.character.skins[*skin].len());
            identity.set_from_matrices(&vec![Affine3A::IDENTITY; identity.len()]);
            let (lo, hi) = bounds(&mesh.positions);
            let diag = (hi - lo).length().max(1e-6);
            for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
                let mut stack = DeformerStack::new(vec![Deformer::Skin(method)]);
                let mut out = Streams::default();
                let ctx = DeformContext {
                    mesh,
                    model_pose: &[],
                    palette: Some(&identity),
                    morph_weights: &[],
                    time: 0.0,
                };
                stack.run(&ctx, &mut out).unwrap();
                for (v, (a, b)) in out.positions.iter().zip(&mesh.positions).enumerate() {
                    assert!(
                        (*a - *b).length() <= 1e-5 * diag,
                        "{} {}: {method:?} vertex {v}: {a} vs bind {b}",
                        path.display(),
                        mesh.name
                    );
                }
                if let Some(n) = &mesh.normals {
                    for (v, (a, b)) in out.normals.iter().zip(n).enumerate() {
                        assert!(
                            (*a - b.normalize_or_zero()).length() <= 1e-5,
                            "{} {}: {method:?} normal {v}: {a} vs bind {b}",
                            path.display(),
                            mesh.name
                        );
                    }
                }
                skinned += 1;
            }
        }
    }
    assert!(
        skinned >= 40,
        "only {skinned} skinned meshes × methods checked"
    );
}

/// At the rest pose (no clip) every mesh of every model in the shared folder — skinned,
/// morphed (default weights) or rigid — is where the f64 reference puts it.
#[test]
fn rest_pose_matches_the_reference_on_every_model() {
    let mut checked = 0;
    for path in common::all_models() {
        let l = common::load(&path);
        let mut inst = common::instance(&l.character, None, SkinMethod::Lbs);
        inst.evaluate();
        inst.deform().unwrap();
        let pose = common::reference::rest(&l.doc);
        checked += common::check_against_reference(&path.display().to_string(), &l, &inst, &pose);
    }
    assert!(checked >= 60, "only {checked} meshes checked");
}

/// Bounds of all deformed meshes together.
fn union(inst: &CharacterInstance) -> (Vec3, Vec3) {
    inst.meshes()
        .iter()
        .map(|m| bounds(&m.streams.positions))
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), (l, h)| {
            (lo.min(l), hi.max(h))
        })
}

/// Plays every clip over its whole duration (61 samples, LBS and DQS): positions stay finite and
/// the deformed bounds stay inside the rest bounds scaled 10x about their centre (per axis; a
/// flat axis gets 5% of the diagonal as its half-extent). Also checks that each mesh's bounds
/// are those of its positions.
fn play_all(rel: &str) {
    let l = common::load(&common::model(rel));
    assert!(!l.gltf.animations.is_empty(), "{rel} has no clips");
    let mut rest = common::instance(&l.character, None, SkinMethod::Lbs);
    rest.evaluate();
    rest.deform().unwrap();
    let (blo, bhi) = union(&rest);
    let centre = (blo + bhi) * 0.5;
    let half = ((bhi - blo) * 0.5).max(Vec3::splat((bhi - blo).length() * 0.05));
    let (alo, ahi) = (centre - 10.0 * half, centre + 10.0 * half);
    for (ai, a) in l.gltf.animations.iter().enumerate() {
        let steps = 60;
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            let mut inst = common::instance(&l.character, Some(ai), method);
            for k in 0..=steps {
                let t = a.start + a.duration() * k as f32 / steps as f32;
                common::pose_at(&mut inst, t);
                for m in inst.meshes() {
                    assert!(
                        m.streams.positions.iter().all(|v| v.is_finite()),
                        "{rel} clip {ai} t={t} {}: non-finite",
                        m.mesh.name
                    );
                    let b = m.bounds.expect("bounds after deform");
                    assert_eq!((b.min, b.max), bounds(&m.streams.positions));
                }
                let (lo, hi) = union(&inst);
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
    let l = common::load(&common::model("MorphStressTest/MorphStressTest.gltf"));
    assert_eq!(l.gltf.meshes[0].weights.len(), 8);
    let morphed: Vec<_> = l
        .character
        .meshes
        .iter()
        .filter_map(|m| m.morph.as_ref())
        .collect();
    assert!(!morphed.is_empty() && morphed.iter().all(|t| t.len() == 8));
    play_all("MorphStressTest/MorphStressTest.gltf");
}
