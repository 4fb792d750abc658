//! Load the Fox, play its Walk clip for half a second, print a skinned vertex:
//! `cargo run --example play_fox [-- path/to/Fox.glb]`.

use sinew::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or("../shared/gltf/Fox/Fox.glb".into());
    let model = CharacterModel::from_gltf(&sinew::gltf::load(&path)?, "Fox")?;
    let walk = model.clip_index("Walk");
    let mut fox = CharacterInstance::new(&model, 0, &PlayParams { clip: walk, ..Default::default() })?;
    fox.step(0.5)?;
    println!("Fox vertex 0 after 0.5 s of Walk: {}", fox.meshes()[0].streams.positions[0]);
    Ok(())
}
