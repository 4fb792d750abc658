//! `sinew-viewer [MODEL] [--clip C] [--frames N --screenshot F.png] [--ui ACTION,...]`: the
//! Sinew viewer window.

use std::path::PathBuf;

use clap::Parser;
use sinew_viewer::app::{Options, run};
use sinew_viewer::ui::ScheduledAction;

/// Sinew viewer: play a glTF's clips deformed on the GPU (or CPU), LBS, DQS or CoR.
#[derive(Parser)]
#[command(name = "sinew-viewer", version, about)]
struct Cli {
    /// Model to open (.gltf/.glb); a file can also be dropped on the window.
    model: Option<PathBuf>,
    /// Clip name or index (default: the first).
    #[arg(long)]
    clip: Option<String>,
    /// Quit after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Write the last frame to this PNG (with --frames).
    #[arg(long, requires = "frames")]
    screenshot: Option<PathBuf>,
    /// Window size, WIDTHxHEIGHT.
    #[arg(long, default_value = "960x640")]
    size: String,
    /// Start with dual quaternion skinning.
    #[arg(long)]
    dqs: bool,
    /// Start with CPU deformation.
    #[arg(long)]
    cpu: bool,
    /// Advance the clip by this many seconds per frame instead of the wall clock.
    #[arg(long)]
    fixed_dt: Option<f32>,
    /// Key presses to apply at start, comma separated (e.g. `m,g,l`; `space` for Space).
    #[arg(long, value_delimiter = ',')]
    keys: Vec<String>,
    /// UI actions applied through the panel's state, comma separated, each `ACTION` (before
    /// the first frame) or `FRAME:ACTION`: method=lbs|dqs|cor, backend=gpu|cpu,
    /// clip=INDEX|NAME|rest, fade=SECONDS, speed=X, play, pause, seek=FRACTION|SECONDSs,
    /// skeleton=on|off, lattice=on|off, handles=on|off, panel=on|off, reset.
    #[arg(long, value_delimiter = ',')]
    ui: Vec<ScheduledAction>,
    /// Start with the egui panel hidden (H shows it).
    #[arg(long)]
    no_ui: bool,
    /// Print the applied state (method, backend, clip, time, a checksum of the deformed
    /// positions) after every frame on stdout.
    #[arg(long)]
    print_state: bool,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("SINEW_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let (w, h) = cli
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .filter(|&(w, h)| w > 0 && h > 0)
        .ok_or_else(|| anyhow::anyhow!("--size {:?} is not WIDTHxHEIGHT", cli.size))?;
    run(Options {
        model: cli.model,
        clip: cli.clip,
        frames: cli.frames,
        screenshot: cli.screenshot,
        size: (w, h),
        dqs: cli.dqs,
        cpu: cli.cpu,
        fixed_dt: cli.fixed_dt,
        keys: cli.keys,
        ui: cli.ui,
        no_ui: cli.no_ui,
        print_state: cli.print_state,
    })
}
