//! Control surface: events as messages, update-rate LOD, the skip marker, attachments.

mod common;

use glam::{Affine3A, Vec3};
use sinew_ecs::{
    AnimationEvent, AnimationPlayer, AttachmentTransform, JointAttachment, Runtime, RuntimeConfig,
    SkipAnimation, SpawnParams, UpdateRate,
};

fn runtime(hz: f64) -> Runtime {
    Runtime::new(RuntimeConfig {
        hz,
        threads: 1,
        ..RuntimeConfig::default()
    })
    .unwrap()
}

#[test]
fn events_arrive_once_per_crossing_in_order() {
    let model = common::chain_model();
    let mut rt = runtime(20.0);
    let a = rt
        .spawn(
            &model,
            &SpawnParams {
                clip: Some(0),
                time: 0.12,
                ..SpawnParams::default()
            },
        )
        .unwrap();
    let mut events = Vec::new();
    let mut frames_of = Vec::new();
    for f in 0..40 {
        rt.run_frame();
        events.extend_from_slice(rt.events());
        frames_of.extend(std::iter::repeat_n(f, rt.events().len()));
    }
    let names: Vec<&str> = events.iter().map(|e: &AnimationEvent| &*e.name).collect();
    // Clock 0.12 → 2.12 over two loops of the 1 s bend clip: step 0.25, lift 0.75, twice.
    assert_eq!(names, ["step", "lift", "step", "lift"]);
    assert!(events.iter().all(|e| e.character == a && e.clip == 0));
    // step (0.25) is crossed by frame 2 (0.22 → 0.27), and again 20 frames (one loop) later.
    assert_eq!(frames_of[0], 2, "frames of events: {frames_of:?}");
    assert_eq!(frames_of[2], 22, "frames of events: {frames_of:?}");
}

#[test]
fn events_fire_backwards_and_in_clamp_mode() {
    let model = common::chain_model();
    let mut rt = runtime(10.0);
    let a = rt
        .spawn(
            &model,
            &SpawnParams {
                clip: Some(0),
                time: 0.9,
                speed: -1.0,
                ..SpawnParams::default()
            },
        )
        .unwrap();
    let mut events = Vec::new();
    for _ in 0..10 {
        rt.run_frame();
        events.extend_from_slice(rt.events());
    }
    let names: Vec<&str> = events.iter().map(|e| &*e.name).collect();
    assert_eq!(
        names,
        ["lift", "step"],
        "backwards from 0.9 to -0.1 (wrapping to 0.9)"
    );
    let t = rt.world().get::<AnimationPlayer>(a).unwrap().time();
    assert!((t - 0.9).abs() < 1e-4, "clock {t}");

    rt.player_mut(a)
        .unwrap()
        .set_loop_mode(sinew_ecs::LoopMode::Clamp);
    rt.player_mut(a).unwrap().set_speed(1.0);
    events.clear();
    for _ in 0..30 {
        rt.run_frame();
        events.extend_from_slice(rt.events());
    }
    assert!(
        events.is_empty(),
        "clamped at the end after passing no event: {events:?}"
    );
    assert_eq!(rt.world().get::<AnimationPlayer>(a).unwrap().time(), 1.0);
}

#[test]
fn update_rate_lod_evaluates_every_nth_frame_and_keeps_time() {
    let model = common::chain_model();
    let mut rt = runtime(60.0);
    let every = rt.spawn(&model, &SpawnParams::default()).unwrap();
    let lod = rt
        .spawn(
            &model,
            &SpawnParams {
                update_rate: UpdateRate {
                    interval: 3,
                    offset: 0,
                },
                ..SpawnParams::default()
            },
        )
        .unwrap();
    let mut evaluated = Vec::new();
    for _ in 0..12 {
        let before = rt.pose(lod).unwrap().clone();
        rt.run_frame();
        evaluated.push(rt.extracted().characters);
        let changed = rt.pose(lod).unwrap() != &before;
        let frame = rt.frame();
        // First frame always; then frames where frame % 3 == 0.
        assert_eq!(
            changed,
            frame == 1 || frame.is_multiple_of(3),
            "frame {frame}"
        );
        if frame.is_multiple_of(3) {
            let t = |e| rt.world().get::<AnimationPlayer>(e).unwrap().time();
            assert!(
                (t(every) - t(lod)).abs() < 1e-5,
                "frame {frame}: {} vs {}",
                t(every),
                t(lod)
            );
        }
    }
    assert_eq!(evaluated, [2, 1, 2, 1, 1, 2, 1, 1, 2, 1, 1, 2]);
}

#[test]
fn skipped_characters_keep_everything() {
    let model = common::chain_model();
    let mut rt = runtime(60.0);
    let a = rt.spawn(&model, &SpawnParams::default()).unwrap();
    rt.run_frame();
    rt.world_mut().entity_mut(a).insert(SkipAnimation);
    let pose = rt.pose(a).unwrap().clone();
    let clock = rt.world().get::<AnimationPlayer>(a).unwrap().time();
    let mesh = rt.meshes(a)[0];
    let gen0 = rt.deformed(mesh).unwrap().generation;
    for _ in 0..5 {
        rt.run_frame();
        assert_eq!(rt.extracted().characters, 0);
    }
    assert_eq!(rt.pose(a).unwrap(), &pose);
    assert_eq!(rt.world().get::<AnimationPlayer>(a).unwrap().time(), clock);
    assert_eq!(rt.deformed(mesh).unwrap().generation, gen0);
    rt.world_mut().entity_mut(a).remove::<SkipAnimation>();
    rt.run_frame();
    assert_ne!(rt.pose(a).unwrap(), &pose);
    assert_eq!(rt.deformed(mesh).unwrap().generation, gen0 + 1);
}

#[test]
fn attachments_follow_their_joint() {
    let model = common::chain_model();
    let mut rt = runtime(30.0);
    let place = Affine3A::from_translation(Vec3::new(5.0, 0.0, -2.0));
    let a = rt
        .spawn(
            &model,
            &SpawnParams {
                transform: place,
                ..SpawnParams::default()
            },
        )
        .unwrap();
    let offset = Affine3A::from_translation(Vec3::new(0.0, 0.3, 0.0));
    let prop = rt
        .world_mut()
        .spawn((
            JointAttachment {
                character: a,
                joint: 2,
                offset,
            },
            AttachmentTransform::default(),
        ))
        .id();
    for _ in 0..7 {
        rt.run_frame();
        let tip = rt.model_pose(a).unwrap()[2];
        let got = rt.world().get::<AttachmentTransform>(prop).unwrap().0;
        let want = place * tip * offset;
        assert!(got.abs_diff_eq(want, 1e-6), "{got:?} vs {want:?}");
    }
}
