//! Joints mode in a headless Bevy app: after N updates, each joint entity's `GlobalTransform`
//! (Bevy's transform propagation of what Sinew wrote) equals the character's placement times
//! Sinew's model-space pose from a `CharacterInstance` stepped by the same frame times.

mod common;

use bevy_asset::{AssetServer, Assets};
use bevy_transform::components::{GlobalTransform, Transform};
use glam::{Affine3A, Quat, Vec3};
use sinew_bevy::{
    JointSource, SinewCharacter, SinewGlobalJoint, SinewJoint, SinewJoints, SinewModel, SinewOutput,
};
use sinew_ecs::{CharacterInstance, PlayParams};

fn max_affine_diff(a: Affine3A, b: Affine3A) -> f32 {
    a.to_cols_array()
        .iter()
        .zip(b.to_cols_array())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn check(file: &str, clip: &str, placement: Transform, threads: usize, source: JointSource) {
    let global = source == JointSource::SpawnGlobal;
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
                .with_time_speed(0.05, 0.9)
                .with_output(SinewOutput::Joints(source)),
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
        // Global joints have no local transform and are not in the hierarchy.
        assert_eq!(app.world().get::<Transform>(je).is_none(), global);
        assert_eq!(app.world().get::<SinewGlobalJoint>(je).is_some(), global);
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
    check(
        "Fox/Fox.glb",
        "Walk",
        Transform::IDENTITY,
        1,
        JointSource::Spawn,
    );
}

#[test]
fn fox_global_joints_match_model_pose() {
    check(
        "Fox/Fox.glb",
        "Walk",
        Transform::IDENTITY,
        1,
        JointSource::SpawnGlobal,
    );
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
    check(
        "CesiumMan/CesiumMan.glb",
        &clip,
        placement,
        2,
        JointSource::Spawn,
    );
    check(
        "CesiumMan/CesiumMan.glb",
        &clip,
        placement,
        2,
        JointSource::SpawnGlobal,
    );
}

/// Several characters' joints in one table, interleaved (two bound to entities spawned
/// alternately, so their rows alternate): each joint's `GlobalTransform` is its own
/// character's placement times that character's model-space pose, and a character that is not
/// evaluated (here `SkipAnimation`) has its joints left alone: not written, not marked changed.
#[test]
fn interleaved_characters_write_their_own_joints_and_skipped_ones_are_left_alone() {
    use bevy_ecs::prelude::*;
    use sinew_bevy::{JointSource, SinewOutput};
    use sinew_ecs::{ModelPose, SkipAnimation};

    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 2);
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>("Fox/Fox.glb");
    common::wait_loaded(&mut app, &handle);
    let model = app
        .world()
        .resource::<Assets<SinewModel>>()
        .get(&handle)
        .unwrap()
        .model
        .clone();
    let skeleton = &model.skeleton;
    let n = skeleton.len();
    let placements = [
        Transform::from_xyz(0.0, 0.0, 0.0),
        Transform::from_xyz(150.0, 0.0, -40.0).with_rotation(Quat::from_rotation_y(1.1)),
        Transform::from_xyz(-90.0, 10.0, 60.0).with_scale(Vec3::splat(0.5)),
    ];
    let chars: Vec<Entity> = placements
        .iter()
        .map(|p| app.world_mut().spawn(*p).id())
        .collect();
    // B's and C's joint entities spawned alternately, parented as the skeleton is.
    let mut existing = [Vec::with_capacity(n), Vec::with_capacity(n)];
    for j in 0..n {
        for (k, list) in existing.iter_mut().enumerate() {
            let parent = skeleton.parent(j).map_or(chars[k + 1], |p| list[p]);
            list.push(
                app.world_mut()
                    .spawn((Transform::IDENTITY, ChildOf(parent)))
                    .id(),
            );
        }
    }
    let outputs = [
        SinewOutput::Joints(JointSource::Spawn),
        SinewOutput::Joints(JointSource::Existing(existing[0].clone())),
        SinewOutput::Joints(JointSource::Existing(existing[1].clone())),
    ];
    for (i, (&e, output)) in chars.iter().zip(outputs).enumerate() {
        app.world_mut().entity_mut(e).insert(
            SinewCharacter::new(handle.clone())
                .with_clip(i % model.clips.len())
                .with_time_speed(0.1 + 0.3 * i as f32, 0.8 + 0.2 * i as f32)
                .with_output(output),
        );
    }
    for _ in 0..8 {
        app.update();
    }
    let check = |app: &bevy_app::App, k: usize| {
        let e = chars[k];
        let joints = &app.world().get::<SinewJoints>(e).unwrap().0;
        let pose = &app.world().get::<ModelPose>(e).unwrap().0;
        let root = placements[k].compute_affine();
        for (j, &je) in joints.iter().enumerate() {
            let got = app.world().get::<GlobalTransform>(je).unwrap().affine();
            let want = root * pose[j];
            let d = max_affine_diff(got, want);
            assert!(
                d <= 1e-5 * 200.0,
                "character {k} joint {j}: GlobalTransform differs from its model pose by {d}"
            );
        }
    };
    for k in 0..3 {
        check(&app, k);
    }
    // C stops being evaluated; its joints keep what they hold, even a value Sinew never wrote.
    app.world_mut().entity_mut(chars[2]).insert(SkipAnimation);
    app.update();
    assert!(
        !app.world()
            .get::<sinew_ecs::FrameState>(chars[2])
            .unwrap()
            .evaluate
    );
    let sentinel = Transform::from_xyz(1.0, 2.0, 3.0);
    let c_joints = existing[1].clone();
    for &je in &c_joints {
        *app.world_mut().get_mut::<Transform>(je).unwrap() = sentinel;
    }
    let ticks: Vec<_> = c_joints
        .iter()
        .map(|&je| {
            app.world()
                .entity(je)
                .get_change_ticks::<Transform>()
                .unwrap()
                .changed
        })
        .collect();
    let a_before: Vec<Transform> = app
        .world()
        .get::<SinewJoints>(chars[0])
        .unwrap()
        .0
        .iter()
        .map(|&je| *app.world().get::<Transform>(je).unwrap())
        .collect();
    for _ in 0..3 {
        app.update();
    }
    for (j, &je) in c_joints.iter().enumerate() {
        assert_eq!(
            *app.world().get::<Transform>(je).unwrap(),
            sentinel,
            "C joint {j} was written"
        );
        assert_eq!(
            app.world()
                .entity(je)
                .get_change_ticks::<Transform>()
                .unwrap()
                .changed,
            ticks[j],
            "C joint {j} was marked changed"
        );
    }
    // A and B went on, and still match their poses.
    let a_after: Vec<Transform> = app
        .world()
        .get::<SinewJoints>(chars[0])
        .unwrap()
        .0
        .iter()
        .map(|&je| *app.world().get::<Transform>(je).unwrap())
        .collect();
    assert_ne!(a_before, a_after, "A's joints did not move");
    check(&app, 0);
    check(&app, 1);
}
