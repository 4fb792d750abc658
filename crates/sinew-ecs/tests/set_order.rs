//! The Sinew sets run in order: a probe system in each set records its set, on bevy's
//! multi-threaded executor (where order is not an accident of insertion order).

mod common;

use bevy_ecs::prelude::*;
use sinew_ecs::{SinewClock, SinewSet, SpawnParams, install, spawn_character};

#[derive(Resource, Default)]
struct Trace(Vec<(u64, SinewSet)>);

fn probe(set: SinewSet) -> impl FnMut(ResMut<Trace>, Res<SinewClock>) {
    move |mut t: ResMut<Trace>, clock: Res<SinewClock>| t.0.push((clock.frame, set))
}

#[test]
fn sets_run_in_order_every_frame() {
    let mut world = World::new();
    let mut schedule = Schedule::default();
    install(&mut world, &mut schedule);
    world.init_resource::<Trace>();
    // Added in reverse order so that insertion order cannot explain the result.
    for set in SinewSet::ALL.into_iter().rev() {
        schedule.add_systems(probe(set).in_set(set));
    }
    world.resource_mut::<SinewClock>().dt = 1.0 / 60.0;
    let model = common::chain_model();
    spawn_character(&mut world, &model, 0, &SpawnParams::default()).unwrap();
    for _ in 0..3 {
        schedule.run(&mut world);
    }
    let trace = &world.resource::<Trace>().0;
    assert_eq!(trace.len(), 3 * 8);
    for (frame, chunk) in trace.chunks(8).enumerate() {
        let sets: Vec<SinewSet> = chunk.iter().map(|t| t.1).collect();
        assert_eq!(sets, SinewSet::ALL.to_vec(), "frame {frame}");
        // The Advance probe may run before or after the clock tick inside Advance; every later
        // set sees this frame's number.
        for (f, set) in &chunk[1..] {
            assert_eq!(*f, frame as u64 + 1, "{set:?} in frame {frame}");
        }
    }
}

#[test]
fn a_user_system_after_pose_sees_this_frames_pose() {
    #[derive(Resource, Default)]
    struct Seen(Vec<f32>);
    let mut world = World::new();
    let mut schedule = Schedule::default();
    install(&mut world, &mut schedule);
    world.init_resource::<Seen>();
    schedule.add_systems(
        (|q: Query<&sinew_ecs::ModelPose>, mut seen: ResMut<Seen>| {
            for m in &q {
                seen.0.push(m.0[2].translation.x);
            }
        })
        .in_set(SinewSet::Palette),
    );
    world.resource_mut::<SinewClock>().dt = 0.25;
    let model = common::chain_model();
    spawn_character(&mut world, &model, 0, &SpawnParams::default()).unwrap();
    schedule.run(&mut world);
    schedule.run(&mut world);
    let seen = &world.resource::<Seen>().0;
    // The bend clip moves the tip sideways (negative x for a +z rotation of the mid joint).
    assert_eq!(seen.len(), 2);
    assert!(
        seen[0] < -0.1 && seen[1] < seen[0],
        "tip x per frame: {seen:?}"
    );
}
