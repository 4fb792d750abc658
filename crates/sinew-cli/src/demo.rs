//! `sinew demo` (placeholder until its issue lands; it fails with a clear message).

/// Arguments of `sinew demo`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `sinew demo`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`sinew demo` is not available in this build yet")
}
