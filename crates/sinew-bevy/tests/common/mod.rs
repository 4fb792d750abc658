//! A headless Bevy app with Sinew: the minimal plugins (task pools, manual time, assets,
//! transforms) and `SinewPlugin`, plus helpers to wait for models and step frames.

#![allow(dead_code)]

use std::path::Path;
use std::time::Duration;

use bevy_app::{App, TaskPoolOptions, TaskPoolPlugin};
use bevy_asset::{AssetApp, AssetPlugin, Assets, Handle};
use bevy_ecs::prelude::*;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use sinew_bevy::{SinewModel, SinewPlugin};

/// The fixed frame step of the tests.
pub const DT: f64 = 1.0 / 60.0;

/// An app reading assets from `root`, stepping `DT` per update, on `threads` compute threads.
pub fn app(root: &Path, threads: usize) -> App {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin {
            task_pool_options: TaskPoolOptions::with_num_threads(threads),
        },
        TimePlugin,
        AssetPlugin {
            file_path: root.to_string_lossy().into_owned(),
            ..AssetPlugin::default()
        },
        TransformPlugin,
    ));
    app.init_asset::<bevy_mesh::Mesh>();
    app.add_plugins(SinewPlugin::default());
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        DT,
    )));
    app
}

/// Updates until `handle`'s model is loaded (at most ~10 s of polling).
pub fn wait_loaded(app: &mut App, handle: &Handle<SinewModel>) {
    for _ in 0..2000 {
        if app
            .world()
            .resource::<Assets<SinewModel>>()
            .contains(handle.id())
        {
            return;
        }
        let server = app.world().resource::<bevy_asset::AssetServer>();
        if let Some(bevy_asset::LoadState::Failed(e)) = server.get_load_state(handle.id()) {
            panic!("model failed to load: {e}");
        }
        app.update();
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("model did not load");
}

/// Largest distance between matching points.
pub fn max_dist(a: &[glam::Vec3], b: &[glam::Vec3]) -> f32 {
    assert_eq!(a.len(), b.len(), "point counts differ");
    a.iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f32::max)
}

/// The Sinew step of the last update and whether `character` was evaluated in it (a
/// character can be built and evaluated in the update that finished loading its model).
pub fn last(app: &App, character: Entity) -> (f32, bool) {
    let dt = app.world().resource::<sinew_ecs::SinewClock>().dt;
    let evaluated = app
        .world()
        .get::<sinew_ecs::FrameState>(character)
        .is_some_and(|f| f.evaluate);
    (dt, evaluated)
}

/// Runs `app.update()` and returns the Sinew step of that frame and whether `character` was
/// evaluated in it.
pub fn step(app: &mut App, character: Entity) -> (f32, bool) {
    app.update();
    last(app, character)
}
