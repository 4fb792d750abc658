//! `sinew warp` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew warp`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew warp`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew warp` is not available in this build yet")
}
