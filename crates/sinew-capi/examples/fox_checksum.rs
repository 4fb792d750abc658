//! Prints the Fox scenario's checksum lines computed in Rust through `CharacterInstance` (no
//! ABI): `scripts/test-capi` checks that the C and C# programs print exactly these lines.
//!
//! `cargo run -p sinew-capi --example fox_checksum -- path/to/Fox.glb`

#[path = "../tests/scenario/mod.rs"]
mod scenario;

use sinew_character::CharacterModel;
use sinew_deform::skin::SkinMethod;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: fox_checksum path/to/Fox.glb")?;
    let g = sinew_gltf::load(&path)?;
    let model = CharacterModel::from_gltf(&g, "Fox")?;
    for (method, label) in [(SkinMethod::Dqs, "dqs"), (SkinMethod::Lbs, "lbs")] {
        let (fox, events) = scenario::run_rust(&model, method, |_, _| {});
        println!("{}", scenario::rust_line(label, &fox, events));
    }
    Ok(())
}
