//! `sinew inspect` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew inspect`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew inspect`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew inspect` is not available in this build yet")
}
