//! Load the Fox, play its Walk clip for half a second, print a skinned vertex:
//! `cargo run --example play_fox [-- path/to/Fox.glb]`.

use sinew::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1);
    let path = path.as_deref().unwrap_or("../shared/gltf/Fox/Fox.glb");
    let model = CharacterModel::from_gltf(&sinew::gltf::load(path)?, "Fox")?;
    let mut fox =
        CharacterInstance::new(&model, 0, &PlayParams::playing(model.clip_index("Walk")))?;
    fox.step(0.5)?;
    let v = fox.meshes()[0].streams.positions[0];
    println!("Fox vertex 0 after 0.5 s of Walk: {v}");
    Ok(())
}
