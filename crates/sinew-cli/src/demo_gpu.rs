//! Demo section (placeholder until its issue lands: it does nothing yet).

/// Runs this demo section, writing under `out`.
pub fn run(_out: &std::path::Path) -> anyhow::Result<()> {
    Ok(())
}
