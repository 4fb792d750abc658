//! `sinew gen_assets` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew gen_assets`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew gen_assets`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew gen_assets` is not available in this build yet")
}
