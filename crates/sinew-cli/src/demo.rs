//! `sinew demo`: the main job, on built-in data. Each section lives in its own module and
//! writes under the output folder (default `out/demo/`).

use std::path::PathBuf;

/// Arguments of `sinew demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

/// Runs every demo section in order.
pub fn run(args: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)?;
    crate::demo_arms::run(&args.out)?;
    crate::demo_crowd::run(&args.out)?;
    crate::demo_lattice_warp::run(&args.out)?;
    crate::demo_gpu::run(&args.out)?;
    Ok(())
}
