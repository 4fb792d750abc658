//! `sinew render`: deform a glTF model on the GPU at a clip time and render it offscreen to a PNG.
//! The model is the viewer's ([`sinew_viewer::model::GpuModel`]): one character of a
//! `sinew_ecs::Runtime` whose meshes `sinew_gpu::ecs::GpuBackend` deforms.

use std::path::PathBuf;

use anyhow::Context as _;
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{Deformers, GpuContext, OffscreenTarget, OrbitCamera, Renderer, Scene};

use sinew_viewer::model::GpuModel;

/// Skinning method flag.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Skin {
    /// Linear blend skinning.
    Lbs,
    /// Dual quaternion skinning.
    Dqs,
}

impl From<Skin> for SkinMethod {
    fn from(s: Skin) -> Self {
        match s {
            Skin::Lbs => SkinMethod::Lbs,
            Skin::Dqs => SkinMethod::Dqs,
        }
    }
}

/// Arguments of `sinew render`.
#[derive(clap::Args)]
pub struct Args {
    /// The glTF model (.gltf or .glb).
    pub model: PathBuf,
    /// Clip name or index (default: the first clip; the rest pose when there is none).
    #[arg(long)]
    pub clip: Option<String>,
    /// Clip time in seconds.
    #[arg(long, default_value_t = 0.0)]
    pub time: f32,
    /// Skinning method.
    #[arg(long, value_enum, default_value_t = Skin::Lbs)]
    pub skin: Skin,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "512x512", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Camera yaw about the model's up axis, degrees (0 = front view).
    #[arg(long, default_value_t = 35.0, allow_negative_numbers = true)]
    pub yaw: f32,
    /// Draw the skeleton on top.
    #[arg(long)]
    pub skeleton: bool,
    /// Output PNG.
    #[arg(short, long, default_value = "frame.png")]
    pub output: PathBuf,
    /// Follow a camera path (JSON, see `camera_path.rs`) and write a frame sequence
    /// `OUTPUT_0000.png`, ….
    #[arg(long)]
    pub camera_path: Option<PathBuf>,
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("size {s:?} is not WIDTHxHEIGHT"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("bad width in {s:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("bad height in {s:?}"))?;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!("size {s:?} must be within 1..=8192 on each side"));
    }
    Ok((w, h))
}

/// Runs `sinew render`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _span = tracing::info_span!("render", model = %args.model.display()).entered();
    let ctx = GpuContext::new()?;
    let deformers = Deformers::new(&ctx);
    let mut m = GpuModel::load(&ctx, &deformers, &args.model)?;
    let clip = m.clip_index(args.clip.as_deref())?;
    m.set_method(args.skin.into());
    if let Some(path) = &args.camera_path {
        return crate::camera_path::render_sequence(&args, path, &ctx, &mut m, clip);
    }
    m.set_pose(&ctx, clip, args.time)?;
    let (w, h) = args.size;
    let target = OffscreenTarget::new(&ctx, w, h)?;
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let (lo, hi) = m.rest_bounds();
    anyhow::ensure!(args.yaw.is_finite(), "--yaw {} is not a number", args.yaw);
    let mut orbit = OrbitCamera::framing(lo, hi);
    orbit.yaw = args.yaw.to_radians();
    let camera = orbit.camera(w as f32 / h as f32);
    let mut lines = Vec::new();
    if args.skeleton {
        m.skeleton_lines([1.0, 0.8, 0.2, 1.0], &mut lines);
    }
    let meshes = m.draw_meshes([0.8, 0.55, 0.35, 1.0]);
    let mut scene = Scene::new(camera);
    scene.meshes = &meshes;
    scene.lines = &lines;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    let rgba = target.read_rgba(&ctx)?;
    image::save_buffer(&args.output, &rgba, w, h, image::ExtendedColorType::Rgba8)
        .with_context(|| format!("writing {}", args.output.display()))?;
    eprintln!(
        "rendered {} ({}, t = {} s, {:?}) at {w}x{h} on {} -> {}",
        m.model.name,
        clip.map_or_else(
            || "rest pose".to_string(),
            |c| format!("clip {:?}", m.model.clips[c].name())
        ),
        args.time,
        m.method(),
        ctx.describe(),
        args.output.display()
    );
    Ok(())
}
