//! `sinew render` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew render`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew render`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew render` is not available in this build yet")
}
