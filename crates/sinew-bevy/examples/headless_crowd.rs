//! A headless Bevy app with N Foxes animated by Sinew, cross-fading between Walk and Run;
//! prints frame times.
//!
//! ```text
//! SINEW_SHARED=../shared cargo run --release -p sinew-bevy --example headless_crowd -- \
//!     [COUNT=1000] [FRAMES=120] [joints|mesh|pose] [THREADS=1]
//! ```
//! (`mesh` deforms each Fox on the CPU with LBS into a Bevy `Mesh` asset; `joints` writes
//! Sinew's pose into one Bevy entity per joint; `pose` stops at the palettes.)

use std::time::{Duration, Instant};

use bevy_app::{App, TaskPoolOptions, TaskPoolPlugin, Update};
use bevy_asset::{AssetApp, AssetPlugin, AssetServer, Assets};
use bevy_ecs::prelude::*;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use glam::Vec3;
use sinew_bevy::{
    AnimationEvent, AnimationPlayer, JointSource, SinewCharacter, SinewModel, SinewOutput,
    SinewPlugin, SkinMethod,
};

/// Which fox fades to which clip next.
#[derive(Component)]
struct Fox {
    index: u64,
    to_run: bool,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let frames: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(120);
    let output = match args.get(2).map(String::as_str) {
        Some("mesh") => SinewOutput::DeformedMesh(SkinMethod::Lbs),
        Some("pose") => SinewOutput::PoseOnly,
        _ => SinewOutput::Joints(JointSource::Spawn),
    };
    let threads: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(1);
    let shared = std::env::var("SINEW_SHARED").unwrap_or_else(|_| "../shared".into());

    let mut options = TaskPoolOptions::default();
    options.compute.min_threads = threads;
    options.compute.max_threads = threads;
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin {
            task_pool_options: options,
        },
        TimePlugin,
        AssetPlugin {
            file_path: format!("{shared}/gltf"),
            ..AssetPlugin::default()
        },
        TransformPlugin,
    ));
    app.init_asset::<bevy_mesh::Mesh>();
    app.add_plugins(SinewPlugin::default());
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
    app.add_systems(Update, (fade, count_events));
    app.init_resource::<EventCount>();

    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>("Fox/Fox.glb");
    let side = (count as f64).sqrt().ceil() as usize;
    for i in 0..count {
        let to_run = i % 2 == 1;
        app.world_mut().spawn((
            SinewCharacter::new(handle.clone())
                .with_clip_named(if to_run { "Run" } else { "Walk" })
                .with_time_speed((i % 17) as f32 * 0.04, 0.8 + (i % 5) as f32 * 0.1)
                .with_output(output.clone()),
            Transform::from_translation(Vec3::new(
                (i % side) as f32 * 2.0,
                0.0,
                (i / side) as f32 * 2.0,
            )),
            Fox {
                index: i as u64,
                to_run,
            },
        ));
    }
    // Load the model and build the characters.
    let t0 = Instant::now();
    while !app
        .world()
        .resource::<Assets<SinewModel>>()
        .contains(handle.id())
    {
        if t0.elapsed() > Duration::from_secs(30) {
            eprintln!("Fox/Fox.glb did not load from {shared}/gltf (set SINEW_SHARED)");
            std::process::exit(1);
        }
        app.update();
        std::thread::sleep(Duration::from_millis(2));
    }
    app.update();
    println!(
        "{count} foxes built in {:.1} ms ({output:?}, {threads} compute thread(s))",
        t0.elapsed().as_secs_f64() * 1e3
    );

    let mut times = Vec::with_capacity(frames);
    for _ in 0..frames {
        let t = Instant::now();
        app.update();
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!(
        "{frames} frames: median {:.2} ms, p90 {:.2} ms, min {:.2} ms, max {:.2} ms; {} animation events",
        pct(0.5),
        pct(0.9),
        times[0],
        times[times.len() - 1],
        app.world().resource::<EventCount>().0
    );
}

/// Each fox starts a new half-second cross-fade to its other clip when the last one ends.
fn fade(
    mut q: Query<(&mut Fox, &mut AnimationPlayer, &sinew_ecs::Character)>,
    mut frame: Local<u64>,
) {
    *frame += 1;
    for (mut f, mut p, ch) in &mut q {
        if (*frame + f.index).is_multiple_of(30) {
            f.to_run = !f.to_run;
            if let Some(clip) = ch.model.clip_index(if f.to_run { "Run" } else { "Walk" }) {
                p.cross_fade(clip, 0.5);
            }
        }
    }
}

#[derive(Resource, Default)]
struct EventCount(usize);

fn count_events(mut reader: MessageReader<AnimationEvent>, mut n: ResMut<EventCount>) {
    n.0 += reader.read().count();
}
