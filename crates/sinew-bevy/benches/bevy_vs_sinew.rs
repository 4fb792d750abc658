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
//! (`SINEW_BENCH_COUNTS=1000` limits the counts).

use std::sync::Arc;
use std::time::Duration;

use bevy_animation::animation_curves::{AnimatableCurve, AnimatedField};
use bevy_animation::graph::{AnimationGraph, AnimationGraphHandle};
use bevy_animation::{
    AnimatedBy, AnimationClip, AnimationPlayer, AnimationPlugin, AnimationTargetId,
};
use bevy_app::{App, TaskPoolOptions, TaskPoolPlugin, Update};
use bevy_asset::{AssetApp, AssetPlugin, Assets};
use bevy_curve::sample_curves::UnevenSampleAutoCurve;
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Quat, Vec3};
use sinew_bevy::{SinewCharacter, SinewModel, SinewOutput, SinewPlugin, SkinMethod};
use sinew_ecs::CharacterModel;

const FADE: f32 = 0.5;

fn threads() -> usize {
    std::env::var("SINEW_BENCH_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
}

fn counts() -> Vec<usize> {
    std::env::var("SINEW_BENCH_COUNTS")
        .ok()
        .map(|s| s.split(',').filter_map(|c| c.parse().ok()).collect())
        .unwrap_or_else(|| vec![1_000, 10_000])
}

/// splitmix64 of `i` in [0, 1).
fn hash(i: u64) -> f32 {
    let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

fn base_app() -> App {
    let n = threads();
    let mut options = TaskPoolOptions::default();
    options.compute.min_threads = n;
    options.compute.max_threads = n;
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin {
            task_pool_options: options,
        },
        TimePlugin,
        AssetPlugin::default(),
        TransformPlugin,
    ));
    app.init_asset::<bevy_mesh::Mesh>();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
    app
}

fn grid(i: usize, n: usize) -> Transform {
    let side = (n as f64).sqrt().ceil() as usize;
    Transform::from_translation(Vec3::new(
        (i % side) as f32 * 2.0,
        0.0,
        (i / side) as f32 * 2.0,
    ))
}

/// A fox's index in the crowd and the clip it fades to next.
#[derive(Component)]
struct Crowd {
    index: u64,
    walk: usize,
    run: usize,
    to_run: bool,
}

/// Starts a new cross-fade for every fox whose previous one ended (staggered by index).
fn refade(
    mut q: Query<(&mut Crowd, &mut sinew_ecs::AnimationPlayer)>,
    clock: Res<sinew_ecs::SinewClock>,
) {
    let period = (FADE * 60.0).round() as u64;
    for (mut c, mut p) in &mut q {
        if (clock.frame + c.index).is_multiple_of(period) {
            c.to_run = !c.to_run;
            let clip = if c.to_run { c.run } else { c.walk };
            p.cross_fade(clip, FADE);
        }
    }
}

fn sinew_app(model: &Arc<CharacterModel>, n: usize, output: SinewOutput) -> App {
    let mut app = base_app();
    app.add_plugins(SinewPlugin::default());
    app.add_systems(Update, refade);
    let handle = app
        .world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .add(SinewModel {
            model: model.clone(),
        });
    let (walk, run) = (
        model.clip_index("Walk").unwrap(),
        model.clip_index("Run").unwrap(),
    );
    for i in 0..n {
        let to_run = i % 2 == 1;
        let clip = if to_run { run } else { walk };
        let dur = model.clips[clip].duration();
        app.world_mut().spawn((
            SinewCharacter::new(handle.clone())
                .with_clip(clip)
                .with_time_speed(hash(i as u64 * 3) * dur, 0.8 + 0.4 * hash(i as u64 * 3 + 1))
                .with_output(output.clone()),
            grid(i, n),
            Crowd {
                index: i as u64,
                walk,
                run,
                to_run,
            },
        ));
    }
    for _ in 0..3 {
        app.update();
    }
    app
}

/// Bevy's clip of glTF animation `a`, its curves targeting the nodes by name path.
fn bevy_clip(a: &sinew_gltf::Animation, ids: &[AnimationTargetId]) -> AnimationClip {
    let mut clip = AnimationClip::default();
    for c in &a.channels {
        let id = ids[c.node];
        match c.property {
            sinew_gltf::Property::Translation => {
                let keys = c
                    .times
                    .iter()
                    .copied()
                    .zip(c.values.chunks_exact(3).map(Vec3::from_slice));
                clip.add_curve_to_target(
                    id,
                    AnimatableCurve::new(
                        AnimatedField::new_unchecked("translation", |t: &mut Transform| {
                            &mut t.translation
                        }),
                        UnevenSampleAutoCurve::new(keys).unwrap(),
                    ),
                );
            }
            sinew_gltf::Property::Rotation => {
                let keys = c
                    .times
                    .iter()
                    .copied()
                    .zip(c.values.chunks_exact(4).map(Quat::from_slice));
                clip.add_curve_to_target(
                    id,
                    AnimatableCurve::new(
                        AnimatedField::new_unchecked("rotation", |t: &mut Transform| {
                            &mut t.rotation
                        }),
                        UnevenSampleAutoCurve::new(keys).unwrap(),
                    ),
                );
            }
            sinew_gltf::Property::Scale => {
                let keys = c
                    .times
                    .iter()
                    .copied()
                    .zip(c.values.chunks_exact(3).map(Vec3::from_slice));
                clip.add_curve_to_target(
                    id,
                    AnimatableCurve::new(
                        AnimatedField::new_unchecked("scale", |t: &mut Transform| &mut t.scale),
                        UnevenSampleAutoCurve::new(keys).unwrap(),
                    ),
                );
            }
            sinew_gltf::Property::Weights => {}
        }
    }
    clip
}

fn bevy_app(g: &sinew_gltf::Model, n: usize) -> App {
    let mut app = base_app();
    app.add_plugins(AnimationPlugin);
    // Target ids: the names from the scene root down to the node (what bevy_gltf uses).
    let ids: Vec<AnimationTargetId> = (0..g.nodes.len())
        .map(|i| {
            let mut path = vec![g.nodes[i].name.clone()];
            let mut p = g.nodes[i].parent;
            while let Some(q) = p {
                path.push(g.nodes[q].name.clone());
                p = g.nodes[q].parent;
            }
            path.reverse();
            AnimationTargetId::from_iter(path)
        })
        .collect();
    let find = |name: &str| g.animations.iter().find(|a| a.name == name).unwrap();
    let (walk, run) = (bevy_clip(find("Walk"), &ids), bevy_clip(find("Run"), &ids));
    let (walk_len, run_len) = (walk.duration(), run.duration());
    let mut clips = app.world_mut().resource_mut::<Assets<AnimationClip>>();
    let (walk, run) = (clips.add(walk), clips.add(run));
    let (graph, nodes) = AnimationGraph::from_clips([walk, run]);
    let graph = app
        .world_mut()
        .resource_mut::<Assets<AnimationGraph>>()
        .add(graph);
    let order = &g.order;
    for i in 0..n {
        let mut player = AnimationPlayer::default();
        let speed = 0.8 + 0.4 * hash(i as u64 * 3 + 1);
        let phase = hash(i as u64 * 3);
        player
            .play(nodes[0])
            .repeat()
            .set_weight(0.5)
            .set_speed(speed)
            .seek_to(phase * walk_len);
        player
            .play(nodes[1])
            .repeat()
            .set_weight(0.5)
            .set_speed(speed)
            .seek_to(phase * run_len);
        let fox = app
            .world_mut()
            .spawn((player, AnimationGraphHandle(graph.clone()), grid(i, n)))
            .id();
        let mut ents = vec![Entity::PLACEHOLDER; g.nodes.len()];
        for &ni in order {
            let node = &g.nodes[ni];
            let parent = node.parent.map_or(fox, |p| ents[p]);
            ents[ni] = app
                .world_mut()
                .spawn((
                    Name::new(node.name.clone()),
                    Transform {
                        translation: node.translation,
                        rotation: node.rotation,
                        scale: node.scale,
                    },
                    ids[ni],
                    AnimatedBy(fox),
                    ChildOf(parent),
                ))
                .id();
        }
    }
    for _ in 0..3 {
        app.update();
    }
    app
}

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
        let cases: [(&str, MakeApp<'_>); 4] = [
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
