//! `sinew simulate`: many characters headless through the Sinew runtime, with per-stage
//! timings, throughput, peak memory and a hash of the final state.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sinew_deform::skin::SkinMethod;
use sinew_ecs::crowd::SimulateConfig;
/// The crowd (spawning, schedule, statistics) lives in [`sinew_ecs::crowd`], shared with
/// Python's `sinew.simulate`.
pub use sinew_ecs::crowd::{Setup, Stat, pick_clips, run_crowd, spawn_crowd};
use sinew_ecs::{CharacterModel, MeshMode, STAGES};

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

/// Runs `sinew simulate` ([`sinew_ecs::crowd::simulate`]).
pub fn run(args: Args) -> anyhow::Result<()> {
    // Checked here too so that messages name the flags.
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
    let config = SimulateConfig {
        count: args.count,
        seconds: args.seconds,
        hz: args.hz,
        meshes,
        threads,
    };
    let frames = (args.seconds * args.hz).round().max(1.0) as u64;
    let bar = indicatif::ProgressBar::new(frames);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} simulate [{bar:30}] {pos}/{len} frames {elapsed_precise}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let r = sinew_ecs::crowd::simulate(&model, &config, |_| bar.inc(1))?;
    bar.finish_and_clear();
    let mut stages = serde_json::Map::new();
    for (name, stat) in r.stages {
        stages.insert(name.to_string(), serde_json::to_value(stat)?);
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
        frames: r.frames,
        hz: args.hz,
        threads: r.threads,
        skin: format!("{:?}", args.skin).to_lowercase(),
        frame_ms: r.frame_ms,
        stages,
        joints_per_s: r.joints_per_s,
        vertices_per_s: r.vertices_per_s,
        peak_rss_bytes: r.peak_rss_bytes,
        state_hash: format!("{:016x}", r.state_hash),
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
