//! Deformed-mesh mode in a headless Bevy app: after N `app.update()`s with a manual time step,
//! each Bevy `Mesh` asset holds the positions (and normals) that a `CharacterInstance` (what
//! `sinew bake` runs) gives stepped by the same frame times, within 1e-5 of the mesh's bounds
//! diagonal; the bounds component holds the deformed positions' bounds.

mod common;

use bevy_asset::{AssetServer, Assets};
use bevy_mesh::{Mesh, Mesh3d, VertexAttributeValues};
use glam::Vec3;
use sinew_bevy::{SinewBounds, SinewCharacter, SinewModel, SinewOutput, SkinMethod};
use sinew_ecs::{Aabb, CharacterInstance, CharacterMeshes, PlayParams};

fn positions(mesh: &Mesh, attr: bevy_mesh::MeshVertexAttribute) -> Vec<Vec3> {
    match mesh.attribute(attr) {
        Some(VertexAttributeValues::Float32x3(v)) => v.iter().map(|p| Vec3::from(*p)).collect(),
        other => panic!("attribute {} is {other:?}", attr.name),
    }
}

/// Runs `file` (clip `clip`, phase `phase`, speed `speed`) for `frames` frames in a Bevy app and
/// in a `CharacterInstance`, and compares every mesh.
fn compare(file: &str, clip: &str, method: SkinMethod, frames: usize) {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 1);
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>(file.to_owned());
    let (phase, speed) = (0.13, 1.1);
    let e = app
        .world_mut()
        .spawn(
            SinewCharacter::new(handle.clone())
                .with_clip_named(clip.to_owned())
                .with_time_speed(phase, speed)
                .with_output(SinewOutput::DeformedMesh(method)),
        )
        .id();
    common::wait_loaded(&mut app, &handle);
    let model = app
        .world()
        .resource::<Assets<SinewModel>>()
        .get(&handle)
        .unwrap()
        .model
        .clone();
    let clip_index = model.clip_index(clip).expect("clip");
    let mut reference = CharacterInstance::new(
        &model,
        0,
        &PlayParams {
            clip: Some(clip_index),
            time: phase,
            speed,
            meshes: Some(method),
        },
    )
    .unwrap();
    let mut stepped = 0.0f64;
    let mut evaluated_frames = 0;
    // Frames until the character is built are not evaluated; from then on each frame's step
    // is applied to the reference too.
    for f in 0..frames + 400 {
        let (dt, evaluated) = if f == 0 {
            common::last(&app, e)
        } else {
            common::step(&mut app, e)
        };
        if evaluated {
            reference.step(f64::from(dt)).unwrap();
            stepped += f64::from(dt);
            evaluated_frames += 1;
            if evaluated_frames == frames {
                break;
            }
        }
    }
    assert_eq!(
        evaluated_frames, frames,
        "the character was not evaluated {frames} times"
    );
    // Bevy's clock stepped by the manual duration (the first frame's step may be 0).
    assert!(
        (stepped - common::DT * frames as f64).abs() <= common::DT + 1e-6,
        "stepped {stepped} s in {frames} frames"
    );
    assert_eq!(
        app.world().get::<sinew_ecs::Character>(e).unwrap().id,
        0,
        "the character was built once"
    );
    let mesh_entities = app.world().get::<CharacterMeshes>(e).unwrap().0.clone();
    assert_eq!(mesh_entities.len(), model.meshes.len());
    let mut compared = 0;
    for (i, &m) in mesh_entities.iter().enumerate() {
        let want = &reference.meshes()[i];
        let handle = &app.world().get::<Mesh3d>(m).expect("Mesh3d").0;
        let mesh = app
            .world()
            .resource::<Assets<Mesh>>()
            .get(handle)
            .expect("mesh asset");
        let got = positions(mesh, Mesh::ATTRIBUTE_POSITION);
        let b = want.bounds.expect("reference bounds");
        let diag = (b.max - b.min).length();
        assert!(diag > 0.0);
        let err = common::max_dist(&got, &want.streams.positions);
        assert!(
            err <= 1e-5 * diag,
            "{file} {method:?} mesh {i}: max position error {err} over diagonal {diag}"
        );
        // The bind pose is far from the animated pose (the comparison is not trivially met).
        let rest_err = common::max_dist(&got, &model.meshes[i].positions);
        assert!(
            rest_err > 1e-3 * diag,
            "{file}: mesh did not move from rest ({rest_err})"
        );
        if !want.streams.normals.is_empty() {
            let n = positions(mesh, Mesh::ATTRIBUTE_NORMAL);
            let nerr = common::max_dist(&n, &want.streams.normals);
            assert!(
                nerr <= 1e-5,
                "{file} {method:?} mesh {i}: normal error {nerr}"
            );
        }
        let bounds = app.world().get::<SinewBounds>(m).unwrap().0;
        let expect = Aabb::from_points(&got);
        assert_eq!(
            bounds, expect,
            "{file} mesh {i}: bounds are not the deformed positions' bounds"
        );
        // The same bounds in the asset's `final_aabb` (what Bevy's culling `Aabb` is made
        // from), and as centre / half extents for copying into an `Aabb` by hand.
        let fa = mesh.final_aabb.expect("final_aabb");
        assert_eq!(
            (Vec3::from(fa.min), Vec3::from(fa.max)),
            (expect.min, expect.max),
            "{file} mesh {i}: final_aabb"
        );
        let (c, h) = app
            .world()
            .get::<SinewBounds>(m)
            .unwrap()
            .center_half_extents();
        assert!(
            (Vec3::from(c) - (expect.min + expect.max) * 0.5).length() <= 1e-6 * diag
                && (Vec3::from(h) - (expect.max - expect.min) * 0.5).length() <= 1e-6 * diag,
            "{file} mesh {i}: centre / half extents"
        );
        compared += 1;
    }
    assert!(compared > 0);
}

#[test]
fn fox_lbs_matches_instance() {
    compare("Fox/Fox.glb", "Walk", SkinMethod::Lbs, 45);
}

#[test]
fn fox_dqs_matches_instance() {
    compare("Fox/Fox.glb", "Run", SkinMethod::Dqs, 45);
}

#[test]
fn cesium_man_lbs_matches_instance() {
    let name = cesium_clip();
    compare("CesiumMan/CesiumMan.glb", &name, SkinMethod::Lbs, 50);
}

#[test]
fn cesium_man_dqs_matches_instance() {
    let name = cesium_clip();
    compare("CesiumMan/CesiumMan.glb", &name, SkinMethod::Dqs, 50);
}

/// CesiumMan's one clip has no name in the file; Sinew names it by index.
fn cesium_clip() -> String {
    let g = sinew_gltf::load(sinew_testdata::gltf("CesiumMan/CesiumMan.glb")).unwrap();
    let m = sinew_ecs::CharacterModel::from_gltf(&g, "CesiumMan").unwrap();
    m.clips[0].name().to_owned()
}
