//! 1,000 and 10,000 Foxes blending Walk and Run in a Bevy 0.20 `App`, one `app.update()` per
//! iteration (the whole frame: time, animation, Sinew's output, transform propagation):
//! - `sinew_joints`: `SinewPlugin`, joints mode (Sinew's pose into one Bevy entity per glTF
//!   node, then Bevy's propagation);
//! - `sinew_mesh_lbs`: `SinewPlugin`, deformed-mesh mode with CPU LBS into `Mesh` assets;
//! - `sinew_pose`: `SinewPlugin`, pose and palettes only (what a GPU skinning host reads);
//! - `bevy_animation`: Bevy's `AnimationPlayer` + `AnimationGraph` (`AnimationPlugin`) over
//!   the same node entities, its clips built from the same glTF data through its public API
//!   (`AnimationClip` curves on `AnimationTargetId`s).
//!
//! Each Sinew fox is always cross-fading between its two clips (a new fade starts as the last
//! ends), so two clips are sampled and blended every frame; each Bevy fox plays both clips of
//! its graph at weight 0.5. Phases and speeds vary per fox.
//!
//! The compute pool is process-wide, so one process measures one thread count:
//! `SINEW_BENCH_THREADS=1 cargo bench -p sinew-bevy --bench bevy_vs_sinew` and again with 2
//! (`SINEW_BENCH_COUNTS=1000` limits the counts). The apps are built in `common/` (shared with
//! the `frame_cost` example, which counts instructions of the same frames under callgrind).

use std::time::Duration;

use bevy_app::App;
use criterion::{Criterion, criterion_group, criterion_main};
use sinew_bevy::{SinewOutput, SkinMethod};
use sinew_ecs::CharacterModel;

mod common;
use common::{bevy_app, counts, sinew_app, threads};

/// Builds one case's app.
type MakeApp<'a> = Box<dyn Fn() -> App + 'a>;

fn bench(c: &mut Criterion) {
    let t = threads();
    let path = sinew_testdata::gltf("Fox/Fox.glb");
    let g = sinew_gltf::load(&path).unwrap();
    let model = CharacterModel::from_gltf(&g, "Fox").unwrap();
    let mut group = c.benchmark_group(format!("bevy_app_frame_{t}t"));
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(4));
    for n in counts() {
        let cases: [(&str, MakeApp<'_>); 5] = [
            ("bevy_animation", Box::new(|| bevy_app(&g, n))),
            (
                "sinew_joints",
                Box::new(|| {
                    sinew_app(
                        &model,
                        n,
                        SinewOutput::Joints(sinew_bevy::JointSource::Spawn),
                    )
                }),
            ),
            (
                "sinew_global_joints",
                Box::new(|| {
                    sinew_app(
                        &model,
                        n,
                        SinewOutput::Joints(sinew_bevy::JointSource::SpawnGlobal),
                    )
                }),
            ),
            (
                "sinew_pose",
                Box::new(|| sinew_app(&model, n, SinewOutput::PoseOnly)),
            ),
            (
                "sinew_mesh_lbs",
                Box::new(|| sinew_app(&model, n, SinewOutput::DeformedMesh(SkinMethod::Lbs))),
            ),
        ];
        for (name, make) in cases {
            let mut app = make();
            group.bench_function(format!("{name}/{n}"), |b| b.iter(|| app.update()));
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
