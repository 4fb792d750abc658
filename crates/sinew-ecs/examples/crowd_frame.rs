//! Times Sinew frames for a crowd of built-in characters cross-fading walk/run, stages
//! Advance..Palette (no meshes) — a quick check of the ECS overhead without the glTF loader.
//! `cargo run --release -p sinew-ecs --example crowd_frame -- [COUNT] [THREADS] [FRAMES]`

use std::time::Instant;

use sinew_deform::skin::SkinBinding;
use sinew_ecs::{
    CharacterModel, MeshAsset, MeshMode, PlayerAction, PlayerCommand, Runtime, RuntimeConfig,
    STAGES, SpawnParams,
};

fn main() {
    let mut args = std::env::args()
        .skip(1)
        .map(|a| a.parse::<usize>().expect("numeric argument"));
    let count = args.next().unwrap_or(10_000);
    let threads = args.next().unwrap_or(2);
    let frames = args.next().unwrap_or(300);
    let c = sinew_assets::character::character();
    let m = c.mesh;
    let binding =
        SkinBinding::new(m.influences, m.joints, m.weights, c.skin.len()).expect("binding");
    let mesh = MeshAsset::new(
        "character",
        m.positions,
        Some(m.normals),
        None,
        m.indices,
        Some((0, binding)),
    )
    .expect("mesh");
    let model = CharacterModel::new("character", c.skeleton, vec![c.skin], c.clips, vec![mesh])
        .expect("model");
    let mut rt = Runtime::new(RuntimeConfig {
        threads,
        ..RuntimeConfig::default()
    })
    .expect("runtime");
    let chars: Vec<_> = (0..count)
        .map(|i| {
            let p = SpawnParams {
                clip: Some(i % 2),
                time: (i % 97) as f32 / 97.0 * 0.7,
                speed: 0.8 + (i % 41) as f32 / 41.0 * 0.4,
                meshes: MeshMode::None,
                ..SpawnParams::default()
            };
            rt.spawn(&model, &p).expect("spawn")
        })
        .collect();
    let mut b = vec![false; count];
    let mut totals = [0.0f64; 8];
    let mut frame_total = 0.0;
    for f in 0..frames {
        for (i, &e) in chars.iter().enumerate() {
            if (f + i).is_multiple_of(60) {
                b[i] = !b[i];
                rt.command(PlayerCommand {
                    character: e,
                    action: PlayerAction::CrossFade {
                        clip: usize::from(b[i]),
                        duration: 1.0,
                    },
                });
            }
        }
        let t = Instant::now();
        rt.run_frame();
        if f >= 60 {
            frame_total += t.elapsed().as_secs_f64();
            for (k, d) in rt.stage_times().0.iter().enumerate() {
                totals[k] += d.as_secs_f64();
            }
        }
    }
    let n = (frames - 60) as f64;
    println!(
        "{count} characters × {} joints, {} threads: frame {:.3} ms mean",
        model.joint_count(),
        rt.threads(),
        frame_total / n * 1e3
    );
    for (k, name) in STAGES.iter().enumerate() {
        println!("  {name:<8} {:.3} ms", totals[k] / n * 1e3);
    }
}
