//! `sinew simulate` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew simulate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew simulate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew simulate` is not available in this build yet")
}
