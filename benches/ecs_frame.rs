//! One Sinew frame through the ECS runtime (criterion).
//!
//! - `fox_10k_advance_to_palette`: 10,000 Fox instances (24 joints) cross-fading Walk/Run, with
//!   staggered fades so every character always blends two clips; stages Advance..Palette (no
//!   mesh entities, so Deform/Bounds do nothing). Target ≤ 8 ms per frame on 2 cores.
//! - `fox_100_dqs`: 100 Fox instances with CPU dual quaternion skinning (1,728 vertices each);
//!   throughput in vertices.
//!
//! Threads: all cores (bevy's compute pool). The Fox model is read from
//! `$SINEW_SHARED/gltf/Fox/Fox.glb` (default `../shared`); a missing file is a failure.

use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    CharacterModel, Entity, MeshMode, PlayerAction, PlayerCommand, Runtime, RuntimeConfig,
    SpawnParams,
};
use sinew_testdata::shared_dir as shared;

/// Fox.glb as a `CharacterModel` (the conversion `sinew simulate --model` uses).
fn fox() -> Arc<CharacterModel> {
    let path = shared().join("gltf/Fox/Fox.glb");
    let g =
        sinew_gltf::load(&path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
    CharacterModel::from_gltf(&g, "Fox").expect("Fox model")
}

struct Crowd {
    rt: Runtime,
    chars: Vec<Entity>,
    clips: [usize; 2],
    playing_b: Vec<bool>,
    frame: u64,
}

impl Crowd {
    fn new(model: &Arc<CharacterModel>, count: usize, meshes: MeshMode) -> Self {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut rt = Runtime::new(RuntimeConfig {
            hz: 60.0,
            threads,
            ..RuntimeConfig::default()
        })
        .unwrap();
        let walk = model.clip_index("Walk").expect("Walk clip");
        let run = model.clip_index("Run").expect("Run clip");
        let chars = (0..count)
            .map(|i| {
                let clip = if i % 2 == 0 { walk } else { run };
                let p = SpawnParams {
                    clip: Some(clip),
                    time: (i % 97) as f32 / 97.0 * model.clips[clip].duration(),
                    speed: 0.8 + (i % 41) as f32 / 41.0 * 0.4,
                    meshes,
                    ..SpawnParams::default()
                };
                rt.spawn(model, &p).unwrap()
            })
            .collect();
        let playing_b = (0..count).map(|i| i % 2 == 1).collect();
        let mut c = Self {
            rt,
            chars,
            clips: [walk, run],
            playing_b,
            frame: 0,
        };
        for _ in 0..120 {
            c.frame();
        }
        c
    }

    /// One frame: staggered cross-fades (each character fades to the other clip over 1 s,
    /// every second), then the schedule.
    fn frame(&mut self) {
        let period = 60;
        for (i, &e) in self.chars.iter().enumerate() {
            if (self.frame + i as u64).is_multiple_of(period) {
                self.playing_b[i] = !self.playing_b[i];
                let clip = self.clips[usize::from(self.playing_b[i])];
                self.rt.command(PlayerCommand {
                    character: e,
                    action: PlayerAction::CrossFade {
                        clip,
                        duration: 1.0,
                    },
                });
            }
        }
        self.rt.run_frame();
        self.frame += 1;
    }
}

fn bench(c: &mut Criterion) {
    let model = fox();
    assert_eq!(model.skins[0].len(), 24, "Fox skin has 24 joints");
    let mut g = c.benchmark_group("ecs_frame");
    g.sample_size(20);
    {
        let mut crowd = Crowd::new(&model, 10_000, MeshMode::None);
        g.throughput(Throughput::Elements(10_000 * 24));
        g.bench_function("fox_10k_advance_to_palette", |b| b.iter(|| crowd.frame()));
    }
    {
        let mut crowd = Crowd::new(&model, 100, MeshMode::Cpu(SkinMethod::Dqs));
        g.throughput(Throughput::Elements(100 * model.vertex_count() as u64));
        g.bench_function("fox_100_dqs", |b| b.iter(|| crowd.frame()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
