//! `sinew weights` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew weights`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew weights`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew weights` is not available in this build yet")
}
