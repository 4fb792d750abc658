//! `sinew bake` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew bake`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew bake`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew bake` is not available in this build yet")
}
