//! Joints mode in a headless Bevy app: after N updates, each joint entity's `GlobalTransform`
//! (Bevy's transform propagation of what Sinew wrote) equals the character's placement times
//! Sinew's model-space pose from a `CharacterInstance` stepped by the same frame times.

mod common;

use bevy_asset::{AssetServer, Assets};
use bevy_transform::components::{GlobalTransform, Transform};
use glam::{Affine3A, Quat, Vec3};
use sinew_bevy::{SinewCharacter, SinewJoint, SinewJoints, SinewModel};
use sinew_ecs::{CharacterInstance, PlayParams};

fn max_affine_diff(a: Affine3A, b: Affine3A) -> f32 {
    a.to_cols_array()
        .iter()
        .zip(b.to_cols_array())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn check(file: &str, clip: &str, placement: Transform, threads: usize) {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, threads);
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>(file.to_owned());
    let e = app
        .world_mut()
        .spawn((
            SinewCharacter::new(handle.clone())
                .with_clip_named(clip.to_owned())
                .with_time_speed(0.05, 0.9),
            placement,
        ))
        .id();
    common::wait_loaded(&mut app, &handle);
    let model = app
        .world()
        .resource::<Assets<SinewModel>>()
        .get(&handle)
        .unwrap()
        .model
        .clone();
    let mut reference = CharacterInstance::new(
        &model,
        0,
        &PlayParams {
            clip: model.clip_index(clip),
            time: 0.05,
            speed: 0.9,
            meshes: None,
        },
    )
    .unwrap();
    let mut evaluated = 0;
    for f in 0..500 {
        let (dt, ev) = if f == 0 {
            common::last(&app, e)
        } else {
            common::step(&mut app, e)
        };
        if ev {
            reference.step(f64::from(dt)).unwrap();
            evaluated += 1;
            if evaluated == 40 {
                break;
            }
        }
    }
    assert_eq!(evaluated, 40);
    let joints = app.world().get::<SinewJoints>(e).expect("joints").0.clone();
    assert_eq!(joints.len(), model.joint_count());
    let root = placement.compute_affine();
    // Scale of the comparison: the largest model-space translation.
    let extent = reference
        .model_pose()
        .iter()
        .map(|m| Vec3::from(m.translation).length())
        .fold(1.0f32, f32::max);
    let mut moved = 0;
    for (j, &je) in joints.iter().enumerate() {
        assert_eq!(
            *app.world().get::<SinewJoint>(je).unwrap(),
            SinewJoint {
                character: e,
                index: j as u16
            }
        );
        let got = app.world().get::<GlobalTransform>(je).unwrap().affine();
        let want = root * reference.model_pose()[j];
        let d = max_affine_diff(got, want);
        assert!(
            d <= 1e-5 * extent.max(root.translation.length()),
            "{file} joint {j} ({}): GlobalTransform differs from Sinew's model pose by {d}",
            model.skeleton.names()[j]
        );
        let rest = root * model.skeleton.rest_model()[j];
        if max_affine_diff(got, rest) > 1e-3 {
            moved += 1;
        }
    }
    assert!(moved > 0, "{file}: no joint moved from rest");
}

#[test]
fn fox_joints_global_transforms_match_model_pose() {
    check("Fox/Fox.glb", "Walk", Transform::IDENTITY, 1);
}

#[test]
fn cesium_man_joints_placed_character_two_threads() {
    let g = sinew_gltf::load(sinew_testdata::gltf("CesiumMan/CesiumMan.glb")).unwrap();
    let clip = sinew_ecs::CharacterModel::from_gltf(&g, "CesiumMan")
        .unwrap()
        .clips[0]
        .name()
        .to_owned();
    let placement = Transform {
        translation: Vec3::new(3.0, 0.5, -2.0),
        rotation: Quat::from_rotation_y(0.7),
        scale: Vec3::splat(1.0),
    };
    check("CesiumMan/CesiumMan.glb", &clip, placement, 2);
}
