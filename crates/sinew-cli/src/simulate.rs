//! `sinew simulate`: many characters headless through the Sinew runtime, with per-stage
//! timings, throughput, peak memory and a hash of the final state.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use glam::{Affine3A, Vec3};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    CharacterModel, MeshMode, PlayerAction, PlayerCommand, Runtime, RuntimeConfig, STAGES,
    SpawnParams,
};

/// Skinning choice on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SkinArg {
    /// No mesh entities: stages Advance..Palette only.
    None,
    /// Linear blend skinning on the CPU.
    Lbs,
    /// Dual quaternion skinning on the CPU.
    Dqs,
    /// Centre-of-rotation skinning on the CPU.
    Cor,
}

/// Arguments of `sinew simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// glTF model to instance (default: the built-in procedural character).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Number of characters.
    #[arg(long, default_value_t = 1000)]
    pub count: usize,
    /// Simulated seconds.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Fixed step rate (steps per second).
    #[arg(long, default_value_t = 60.0)]
    pub hz: f64,
    /// Mesh deformation.
    #[arg(long, value_enum, default_value_t = SkinArg::Lbs)]
    pub skin: SkinArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Mean, median and 95th percentile of a series, milliseconds.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
}

impl Stat {
    /// Statistics of `samples` (sorted in place).
    pub fn of(samples: &mut [f64]) -> Self {
        if samples.is_empty() {
            return Self {
                mean: 0.0,
                p50: 0.0,
                p95: 0.0,
            };
        }
        samples.sort_by(f64::total_cmp);
        let rank = |q: f64| {
            samples[((q * samples.len() as f64).ceil() as usize).clamp(1, samples.len()) - 1]
        };
        Self {
            mean: samples.iter().sum::<f64>() / samples.len() as f64,
            p50: rank(0.5),
            p95: rank(0.95),
        }
    }
}

/// The result of a simulation (what `--json` prints).
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// Model name.
    pub model: String,
    /// Characters.
    pub count: usize,
    /// Joints per character.
    pub joints_per_character: usize,
    /// Vertices per character.
    pub vertices_per_character: usize,
    /// Frames run.
    pub frames: u64,
    /// Step rate.
    pub hz: f64,
    /// Compute threads.
    pub threads: usize,
    /// Skinning.
    pub skin: String,
    /// Whole-frame time.
    pub frame_ms: Stat,
    /// Per-stage time, by stage name.
    pub stages: serde_json::Map<String, serde_json::Value>,
    /// Joints evaluated per second of frame time.
    pub joints_per_s: f64,
    /// Vertices deformed per second of frame time.
    pub vertices_per_s: f64,
    /// Peak resident memory of the process (VmHWM).
    pub peak_rss_bytes: u64,
    /// Hash of the final state (hex).
    pub state_hash: String,
}

/// Loads the model to simulate: a glTF file, or the built-in character.
pub fn load_model(path: Option<&Path>) -> anyhow::Result<Arc<CharacterModel>> {
    match path {
        Some(p) => crate::demo_crowd::model_from_gltf(p),
        None => crate::demo_crowd::builtin_model(),
    }
}

/// Picks the two clips to cross-fade between: "Walk" and "Run" when the model has them, else
/// the first two; a model with one clip plays it alone (and one without clips holds its rest
/// pose).
pub fn pick_clips(model: &CharacterModel) -> (usize, Option<usize>) {
    let find = |name: &str| {
        model
            .clips
            .iter()
            .position(|c| c.name().eq_ignore_ascii_case(name))
    };
    match (find("walk"), find("run")) {
        (Some(w), Some(r)) => (w, Some(r)),
        _ => (0, (model.clips.len() > 1).then_some(1)),
    }
}

/// A deterministic number in [0, 1) from an index (splitmix64).
pub fn unit_hash(i: u64) -> f32 {
    let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// Simulation settings independent of the command line.
pub struct Setup<'a> {
    /// Model.
    pub model: &'a Arc<CharacterModel>,
    /// Characters.
    pub count: usize,
    /// Frames to run.
    pub frames: u64,
    /// Meshes.
    pub meshes: MeshMode,
    /// Cross-fade period, seconds: each character fades to the other clip over this long,
    /// then immediately back, so it is always blending two clips.
    pub fade_period: f32,
}

/// Spawns `count` characters in a grid with varied clips, phases and speeds.
pub fn spawn_crowd(rt: &mut Runtime, s: &Setup) -> anyhow::Result<Vec<sinew_ecs::Entity>> {
    let (a, b) = pick_clips(s.model);
    let side = (s.count as f64).sqrt().ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(s.count);
    for i in 0..s.count {
        let clip = if s.model.clips.is_empty() {
            None
        } else if b.is_some() && i % 2 == 1 {
            b
        } else {
            Some(a)
        };
        let dur = clip.map_or(1.0, |c| s.model.clips[c].duration()).max(1e-3);
        let p = SpawnParams {
            clip,
            time: unit_hash(i as u64 * 3) * dur,
            speed: 0.8 + 0.4 * unit_hash(i as u64 * 3 + 1),
            transform: Affine3A::from_translation(Vec3::new(
                (i % side) as f32 * 2.0,
                0.0,
                (i / side) as f32 * 2.0,
            )),
            meshes: s.meshes,
            ..SpawnParams::default()
        };
        out.push(
            rt.spawn(s.model, &p)
                .with_context(|| format!("spawning character {i}"))?,
        );
    }
    Ok(out)
}

/// Runs the crowd for `frames` fixed steps, cross-fading each character between its two clips
/// on a staggered schedule, calling `on_frame` after each. Returns per-frame (total, stages)
/// times and the joint/vertex totals.
pub fn run_crowd(
    rt: &mut Runtime,
    s: &Setup,
    characters: &[sinew_ecs::Entity],
    mut on_frame: impl FnMut(&mut Runtime, u64),
) -> (Vec<f64>, Vec<[f64; 8]>, u64, u64) {
    let (a, b) = pick_clips(s.model);
    let step = rt.step_seconds();
    let period_frames = ((f64::from(s.fade_period) / step).round() as u64).max(1);
    let mut frame_ms = Vec::with_capacity(s.frames as usize);
    let mut stage_ms = Vec::with_capacity(s.frames as usize);
    let (mut joints, mut vertices) = (0u64, 0u64);
    let mut playing_b: Vec<bool> = (0..characters.len())
        .map(|i| b.is_some() && i % 2 == 1)
        .collect();
    for f in 0..s.frames {
        if let Some(b) = b {
            for (i, &e) in characters.iter().enumerate() {
                // Stagger: character i switches on frames where (f + i) % period == 0.
                if (f + i as u64).is_multiple_of(period_frames) {
                    playing_b[i] = !playing_b[i];
                    let clip = if playing_b[i] { b } else { a };
                    rt.command(PlayerCommand {
                        character: e,
                        action: PlayerAction::CrossFade {
                            clip,
                            duration: s.fade_period,
                        },
                    });
                }
            }
        }
        let t0 = Instant::now();
        rt.run_frame();
        let dt = t0.elapsed();
        frame_ms.push(ms(dt));
        let st = rt.stage_times();
        stage_ms.push(st.0.map(ms));
        let x = rt.extracted();
        joints += x.joints as u64;
        vertices += x.vertices as u64;
        on_frame(rt, f);
    }
    (frame_ms, stage_ms, joints, vertices)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Peak resident set size from `/proc/self/status` (VmHWM), bytes; 0 where unavailable.
pub fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Runs `sinew simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _span =
        tracing::info_span!("simulate", count = args.count, seconds = args.seconds).entered();
    anyhow::ensure!(args.count > 0, "--count must be at least 1");
    anyhow::ensure!(
        args.seconds.is_finite() && args.seconds > 0.0,
        "--seconds must be positive, got {}",
        args.seconds
    );
    anyhow::ensure!(
        args.hz.is_finite() && args.hz > 0.0,
        "--hz must be positive, got {}",
        args.hz
    );
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(threads > 0, "--threads must be at least 1");
    let model = load_model(args.model.as_deref())?;
    let meshes = match args.skin {
        SkinArg::None => MeshMode::None,
        SkinArg::Lbs => MeshMode::Cpu(SkinMethod::Lbs),
        SkinArg::Dqs => MeshMode::Cpu(SkinMethod::Dqs),
        SkinArg::Cor => MeshMode::Cpu(SkinMethod::Cor),
    };
    let frames = (args.seconds * args.hz).round().max(1.0) as u64;
    let mut rt = Runtime::new(RuntimeConfig {
        hz: args.hz,
        threads,
        ..RuntimeConfig::default()
    })?;
    let setup = Setup {
        model: &model,
        count: args.count,
        frames,
        meshes,
        fade_period: 1.0,
    };
    let characters = spawn_crowd(&mut rt, &setup)?;

    let bar = indicatif::ProgressBar::new(frames);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} simulate [{bar:30}] {pos}/{len} frames {elapsed_precise}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (mut frame_ms, stage_ms, joints, vertices) =
        run_crowd(&mut rt, &setup, &characters, |_, _| bar.inc(1));
    bar.finish_and_clear();

    let total_s: f64 = frame_ms.iter().sum::<f64>() / 1e3;
    let mut stages = serde_json::Map::new();
    for (k, name) in STAGES.iter().enumerate() {
        let mut v: Vec<f64> = stage_ms.iter().map(|s| s[k]).collect();
        stages.insert((*name).to_string(), serde_json::to_value(Stat::of(&mut v))?);
    }
    let report = Report {
        model: model.name.clone(),
        count: args.count,
        joints_per_character: model.joint_count(),
        vertices_per_character: if meshes == MeshMode::None {
            0
        } else {
            model.vertex_count()
        },
        frames,
        hz: args.hz,
        threads: rt.threads(),
        skin: format!("{:?}", args.skin).to_lowercase(),
        frame_ms: Stat::of(&mut frame_ms),
        stages,
        joints_per_s: if total_s > 0.0 {
            joints as f64 / total_s
        } else {
            0.0
        },
        vertices_per_s: if total_s > 0.0 {
            vertices as f64 / total_s
        } else {
            0.0
        },
        peak_rss_bytes: peak_rss_bytes(),
        state_hash: format!("{:016x}", rt.state_hash()),
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_table(&report);
    }
    Ok(())
}

fn print_table(r: &Report) {
    println!(
        "{} × {} ({} joints, {} vertices each), {} frames at {} Hz, {} threads, skin {}",
        r.count,
        r.model,
        r.joints_per_character,
        r.vertices_per_character,
        r.frames,
        r.hz,
        r.threads,
        r.skin
    );
    println!(
        "{:<10} {:>10} {:>10} {:>10}",
        "stage", "mean ms", "p50 ms", "p95 ms"
    );
    for name in STAGES {
        if let Some(s) = r.stages.get(name) {
            let g = |k: &str| s.get(k).and_then(serde_json::Value::as_f64).unwrap_or(0.0);
            println!(
                "{:<10} {:>10.3} {:>10.3} {:>10.3}",
                name,
                g("mean"),
                g("p50"),
                g("p95")
            );
        }
    }
    println!(
        "{:<10} {:>10.3} {:>10.3} {:>10.3}",
        "frame", r.frame_ms.mean, r.frame_ms.p50, r.frame_ms.p95
    );
    println!("joints/s   {:.3e}", r.joints_per_s);
    println!("vertices/s {:.3e}", r.vertices_per_s);
    println!(
        "peak RSS   {:.1} MiB",
        r.peak_rss_bytes as f64 / (1024.0 * 1024.0)
    );
    println!("state hash {}", r.state_hash);
}
