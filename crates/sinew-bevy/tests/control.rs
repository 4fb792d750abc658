//! Control from Bevy: events as messages (each once), commands (cross-fade by name, speed),
//! root motion moving the `Transform`, models added in code, and reload rebuilding characters
//! (a model replaced in `Assets`, and a file reloaded through the asset server).

mod common;

use std::sync::Arc;

use bevy_app::Update;
use bevy_asset::{AssetServer, Assets};
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use sinew_anim::{ClipBuilder, Interpolation, JointDef, Skeleton, Transform as JointTransform};
use sinew_bevy::{
    AnimationEvent, AnimationPlayer, RootMotionDelta, SinewCharacter, SinewCommandsExt,
    SinewJoints, SinewModel,
};
use sinew_ecs::CharacterModel;

/// A 2-joint chain (`joints` joints when more are asked for) with a 1 s clip "wave" that has
/// events at 0.25 and 0.75 s and moves the root 1 m along +x per loop, and a clip "still".
fn event_model(joints: usize) -> Arc<CharacterModel> {
    let defs = (0..joints)
        .map(|j| {
            JointDef::new(
                format!("j{j}"),
                j.checked_sub(1),
                JointTransform::from_translation(if j == 0 { Vec3::ZERO } else { Vec3::Y }),
            )
        })
        .collect();
    let (skeleton, _) = Skeleton::new(defs).unwrap();
    let z = |d: f32| Quat::from_rotation_z(d.to_radians());
    let wave = ClipBuilder::new("wave")
        .rotation(
            1,
            Interpolation::Linear,
            &[0.0, 0.5, 1.0],
            &[z(0.0), z(60.0), z(0.0)],
        )
        .translation(
            0,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[Vec3::ZERO, Vec3::X],
        )
        .event("down", 0.25)
        .event("up", 0.75)
        .build()
        .unwrap();
    let still = ClipBuilder::new("still")
        .rotation(1, Interpolation::Linear, &[0.0, 1.0], &[z(30.0), z(30.0)])
        .build()
        .unwrap();
    CharacterModel::new("chain", skeleton, Vec::new(), vec![wave, still], Vec::new()).unwrap()
}

#[derive(Resource, Default)]
struct Seen(Vec<(Entity, String, f32)>);

fn collect(mut reader: MessageReader<AnimationEvent>, mut seen: ResMut<Seen>) {
    for ev in reader.read() {
        seen.0.push((ev.character, ev.name.to_string(), ev.time));
    }
}

#[test]
fn events_arrive_once_each_as_messages() {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 1);
    app.init_resource::<Seen>().add_systems(Update, collect);
    let handle = app
        .world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .add(SinewModel::new(event_model(2)));
    let e = app.world_mut().spawn(SinewCharacter::new(handle)).id();
    let mut clock = 0.0f64;
    for _ in 0..150 {
        let (dt, ev) = common::step(&mut app, e);
        if ev {
            clock += f64::from(dt);
        }
    }
    // Let the last frame's messages be read by Update.
    app.update();
    let end = clock;
    // Crossings of 0.25 + k and 0.75 + k in (0, end] (the clip loops every 1 s).
    let crossings = |at: f64| ((end - at).floor() + 1.0).max(0.0) as usize;
    let seen = &app.world().resource::<Seen>().0;
    let downs = seen.iter().filter(|s| s.1 == "down").count();
    let ups = seen.iter().filter(|s| s.1 == "up").count();
    assert!(end > 2.0, "clock {end}");
    assert_eq!(downs, crossings(0.25), "down events over {end} s: {seen:?}");
    assert_eq!(ups, crossings(0.75), "up events over {end} s: {seen:?}");
    assert!(seen.iter().all(|s| s.0 == e));
    // In order: down, up, down, up...
    for (i, s) in seen.iter().enumerate() {
        assert_eq!(s.1, if i % 2 == 0 { "down" } else { "up" }, "{seen:?}");
    }
}

#[test]
fn commands_cross_fade_and_speed() {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 1);
    let handle = app
        .world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .add(SinewModel::new(event_model(2)));
    let e = app.world_mut().spawn(SinewCharacter::new(handle)).id();
    for _ in 0..5 {
        app.update();
    }
    assert_eq!(
        app.world().get::<AnimationPlayer>(e).unwrap().clip(),
        Some(0)
    );
    app.world_mut()
        .commands()
        .entity(e)
        .sinew_cross_fade_named("still", 0.5)
        .sinew_speed(2.0);
    app.world_mut().flush();
    app.update();
    let p = app.world().get::<AnimationPlayer>(e).unwrap();
    assert_eq!(p.clip(), Some(1), "cross-fade target is current");
    assert_eq!(p.fading().map(|f| f.0), Some(0), "old clip fades out");
    assert_eq!(p.speed(), 2.0);
    // After the fade only "still" contributes: joint 1 holds 30°.
    for _ in 0..60 {
        app.update();
    }
    let p = app.world().get::<AnimationPlayer>(e).unwrap();
    assert_eq!(p.fading(), None);
    let joints = app.world().get::<SinewJoints>(e).unwrap().0.clone();
    let t = app.world().get::<Transform>(joints[1]).unwrap();
    assert!(
        t.rotation
            .angle_between(Quat::from_rotation_z(30f32.to_radians()))
            < 1e-5,
        "joint 1 rotation {:?}",
        t.rotation
    );
}

#[test]
fn root_motion_moves_the_transform() {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 1);
    let handle = app
        .world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .add(SinewModel::new(event_model(2)));
    let start = Vec3::new(5.0, 0.0, 1.0);
    let e = app
        .world_mut()
        .spawn((
            SinewCharacter::new(handle),
            Transform::from_translation(start),
            RootMotionDelta {
                apply: true,
                ..Default::default()
            },
        ))
        .id();
    // Build, then extract the root joint's motion.
    app.update();
    app.world_mut()
        .get_mut::<AnimationPlayer>(e)
        .unwrap()
        .set_root_motion(Some(0));
    let mut clock = 0.0f64;
    let mut summed = Vec3::ZERO;
    for _ in 0..90 {
        let (dt, ev) = common::step(&mut app, e);
        if ev {
            clock += f64::from(dt);
            summed += app
                .world()
                .get::<RootMotionDelta>(e)
                .unwrap()
                .delta
                .translation;
        }
    }
    let t = app.world().get::<Transform>(e).unwrap().translation;
    // The clip moves the root 1 m along x per second of clip time (speed 1).
    let travelled = t - start;
    assert!(
        (travelled - summed).length() < 1e-4,
        "{travelled} vs deltas {summed}"
    );
    assert!(
        (travelled.x - clock as f32).abs() < 0.02,
        "moved {travelled} in {clock} s"
    );
    assert!(travelled.y.abs() < 1e-5 && travelled.z.abs() < 1e-5);
}

#[test]
fn replacing_the_model_rebuilds_the_character() {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 1);
    let handle = app
        .world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .add(SinewModel::new(event_model(2)));
    let e = app
        .world_mut()
        .spawn(SinewCharacter::new(handle.clone()))
        .id();
    for _ in 0..3 {
        app.update();
    }
    let old = app.world().get::<SinewJoints>(e).unwrap().0.clone();
    assert_eq!(old.len(), 2);
    app.world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .insert(handle.id(), SinewModel::new(event_model(4)))
        .unwrap();
    for _ in 0..3 {
        app.update();
    }
    let new = app.world().get::<SinewJoints>(e).unwrap().0.clone();
    assert_eq!(new.len(), 4, "rebuilt from the new model");
    for j in old {
        assert!(
            app.world().get_entity(j).is_err(),
            "old joint entity {j:?} despawned"
        );
    }
    assert_eq!(
        app.world()
            .get::<sinew_ecs::Character>(e)
            .unwrap()
            .model
            .joint_count(),
        4
    );
}

#[test]
fn reloading_the_file_rebuilds_the_character() {
    let tmp = std::env::temp_dir().join(format!("sinew-bevy-reload-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let file = tmp.join("model.glb");
    std::fs::copy(sinew_testdata::gltf("Fox/Fox.glb"), &file).unwrap();
    let mut app = common::app(&tmp, 1);
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>("model.glb");
    let e = app
        .world_mut()
        .spawn(SinewCharacter::new(handle.clone()))
        .id();
    common::wait_loaded(&mut app, &handle);
    app.update();
    let fox_joints = app.world().get::<SinewJoints>(e).unwrap().0.len();
    std::fs::copy(sinew_testdata::gltf("CesiumMan/CesiumMan.glb"), &file).unwrap();
    app.world().resource::<AssetServer>().reload("model.glb");
    let cesium = sinew_ecs::CharacterModel::from_gltf(
        &sinew_gltf::load(sinew_testdata::gltf("CesiumMan/CesiumMan.glb")).unwrap(),
        "CesiumMan",
    )
    .unwrap()
    .joint_count();
    assert_ne!(fox_joints, cesium);
    let mut rebuilt = false;
    for _ in 0..2000 {
        app.update();
        if app
            .world()
            .get::<SinewJoints>(e)
            .is_some_and(|j| j.0.len() == cesium)
        {
            rebuilt = true;
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::fs::remove_dir_all(&tmp).ok();
    assert!(rebuilt, "character not rebuilt from the reloaded file");
}
