//! The apps the `bevy_vs_sinew` bench and the `frame_cost` example measure: N Foxes in a Bevy
//! 0.20 `App` (task pools, time, assets, transforms), animated by `SinewPlugin` or by
//! `bevy_animation`, built the same way for both (see the bench's docs).

#![allow(dead_code)]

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
use glam::{Quat, Vec3};
use sinew_bevy::{SinewCharacter, SinewModel, SinewOutput, SinewPlugin};
use sinew_ecs::CharacterModel;

const FADE: f32 = 0.5;

pub fn threads() -> usize {
    std::env::var("SINEW_BENCH_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
}

pub fn counts() -> Vec<usize> {
    std::env::var("SINEW_BENCH_COUNTS")
        .ok()
        .map(|s| s.split(',').filter_map(|c| c.parse().ok()).collect())
        .unwrap_or_else(|| vec![1_000, 10_000])
}

/// splitmix64 of `i` in [0, 1).
pub fn hash(i: u64) -> f32 {
    let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

pub fn base_app() -> App {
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

pub fn grid(i: usize, n: usize) -> Transform {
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

pub fn sinew_app(model: &Arc<CharacterModel>, n: usize, output: SinewOutput) -> App {
    let mut app = base_app();
    app.add_plugins(SinewPlugin::default());
    app.add_systems(Update, refade);
    let handle = app
        .world_mut()
        .resource_mut::<Assets<SinewModel>>()
        .add(SinewModel::new(model.clone()));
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

pub fn bevy_app(g: &sinew_gltf::Model, n: usize) -> App {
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
