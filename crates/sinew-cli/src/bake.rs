//! `sinew bake MODEL [--clip NAME|INDEX] [--times T1,T2,...|--fps F] [--skin lbs|dqs]
//! [--format json|glb] -o OUT`: plays a clip on a [`CharacterInstance`] (the one evaluation
//! path: sample, blend, local → model, palettes, then each mesh's chain — morph targets, then
//! skinning or rigid placement) and writes the deformed meshes in world space.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use serde_json::json;
use sinew_character::CharacterModel;
use sinew_deform::skin::SkinMethod;
use sinew_gltf::Model;
use sinew_gltf::export::{BakedFrame, BakedPrimitive, baked_glb};

/// Skinning method on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Skin {
    /// Linear blend skinning.
    Lbs,
    /// Dual quaternion skinning.
    Dqs,
    /// Centre-of-rotation skinning (Le & Hodgins 2016).
    Cor,
}

/// Output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// JSON with flattened positions and normals per primitive per frame.
    Json,
    /// A GLB with one static mesh per primitive per frame.
    Glb,
}

/// Arguments of `sinew bake`.
#[derive(clap::Args)]
pub struct Args {
    /// The `.gltf` or `.glb` file.
    pub model: PathBuf,
    /// Clip name or index (default: the first clip; the rest pose if the model has none).
    #[arg(long)]
    pub clip: Option<String>,
    /// Comma-separated times in seconds on the glTF timeline (clamped to the clip's range).
    #[arg(long, value_delimiter = ',', conflicts_with = "fps")]
    pub times: Option<Vec<f32>>,
    /// Sample the clip's range at this many frames per second instead of at its key times.
    #[arg(long)]
    pub fps: Option<f32>,
    /// Skinning method.
    #[arg(long, value_enum, default_value_t = Skin::Lbs)]
    pub skin: Skin,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Output file.
    #[arg(short = 'o', long)]
    pub out: PathBuf,
}

/// Resolves `--clip` to an animation index ([`sinew_character::bake::find_clip`]).
pub fn find_clip(model: &Model, clip: Option<&str>) -> anyhow::Result<Option<usize>> {
    Ok(sinew_character::bake::find_clip(model, clip)?)
}

/// The sample times ([`sinew_character::bake::sample_times`]): given times clamped to the clip
/// range, an fps grid, or all key times.
pub fn sample_times(
    model: &Model,
    clip: Option<usize>,
    times: Option<&[f32]>,
    fps: Option<f32>,
) -> anyhow::Result<Vec<f32>> {
    Ok(sinew_character::bake::sample_times(
        model, clip, times, fps,
    )?)
}

/// Bakes the frames (also used by tests) through [`sinew_character::bake::bake_frames`].
pub fn bake(
    model: &Model,
    clip: Option<usize>,
    times: &[f32],
    method: SkinMethod,
) -> anyhow::Result<Vec<BakedFrame>> {
    let _span = tracing::info_span!("bake", model = %model.name, frames = times.len()).entered();
    let character = CharacterModel::from_gltf(model, &model.name)?;
    let bar = indicatif::ProgressBar::new(times.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("baking");
    let mut frames = Vec::with_capacity(times.len());
    sinew_character::bake::bake_frames(&character, clip, times, method, |i, instance| {
        let mut primitives = Vec::with_capacity(instance.meshes().len());
        for m in instance.meshes() {
            let Some(source) = m.mesh.source else {
                continue;
            };
            let src = &model.meshes[source.mesh].primitives[source.primitive];
            primitives.push(BakedPrimitive {
                node: source.node,
                mesh: source.mesh,
                primitive: source.primitive,
                mode: src.mode,
                positions: m.streams.positions.clone(),
                normals: (!m.streams.normals.is_empty()).then(|| m.streams.normals.clone()),
                indices: src.indices.clone(),
            });
        }
        frames.push(BakedFrame {
            time: times[i],
            primitives,
        });
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    Ok(frames)
}

/// The JSON document of `sinew bake --format json`.
pub fn frames_json(
    model: &Model,
    clip: Option<usize>,
    method: SkinMethod,
    frames: &[BakedFrame],
) -> serde_json::Value {
    let flat = |v: &[glam::Vec3]| -> Vec<f32> { v.iter().flat_map(|p| p.to_array()).collect() };
    json!({
        "model": model.name,
        "clip": clip.map_or(String::new(), |c| model.animations[c].name.clone()),
        "skin": method.name(),
        "frames": frames.iter().map(|f| json!({
            "time": f.time,
            "primitives": f.primitives.iter().map(|p| json!({
                "node": p.node,
                "mesh": p.mesh,
                "primitive": p.primitive,
                "positions": flat(&p.positions),
                "normals": p.normals.as_deref().map(flat).unwrap_or_default(),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// Runs `sinew bake`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let model = sinew_gltf::load(&args.model)?;
    let clip = find_clip(&model, args.clip.as_deref())?;
    let times = sample_times(&model, clip, args.times.as_deref(), args.fps)?;
    let method = match args.skin {
        Skin::Lbs => SkinMethod::Lbs,
        Skin::Dqs => SkinMethod::Dqs,
        Skin::Cor => SkinMethod::Cor,
    };
    let frames = bake(&model, clip, &times, method)?;
    let bytes = match args.format {
        Format::Json => serde_json::to_vec(&frames_json(&model, clip, method, &frames))?,
        Format::Glb => baked_glb(&frames)?,
    };
    let mut f = std::fs::File::create(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    f.write_all(&bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    tracing::info!(frames = frames.len(), out = %args.out.display(), "baked");
    Ok(())
}
