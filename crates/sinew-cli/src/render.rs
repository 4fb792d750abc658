//! `sinew render`: deform a glTF model on the GPU at a clip time and render it offscreen to a PNG.
//! The model is the viewer's ([`sinew_viewer::model::GpuModel`]): one character of a
//! `sinew_ecs::Runtime` whose meshes `sinew_gpu::ecs::GpuBackend` deforms.

use std::path::PathBuf;

use anyhow::Context as _;
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{
    BACKGROUND_GRADIENT, Deformers, GpuContext, Ground, OffscreenTarget, OrbitCamera, Renderer,
    Scene, Shading,
};

use sinew_viewer::model::GpuModel;

/// Skinning method flag.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Skin {
    /// Linear blend skinning.
    Lbs,
    /// Dual quaternion skinning.
    Dqs,
    /// LBS (left) and DQS (right) side by side in one image twice as wide.
    Both,
}

impl Skin {
    /// The skinning methods to render, left to right.
    fn methods(self) -> &'static [SkinMethod] {
        match self {
            Skin::Lbs => &[SkinMethod::Lbs],
            Skin::Dqs => &[SkinMethod::Dqs],
            Skin::Both => &[SkinMethod::Lbs, SkinMethod::Dqs],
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
    /// Ground grid at the model's feet (`--grid false` to leave it out).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    pub grid: bool,
    /// Background: `gradient` (default), `flat` (the old dark grey), or one or two colours
    /// `#rrggbb` / `#rrggbb,#rrggbb` (top, bottom).
    #[arg(long, default_value = "gradient", value_parser = parse_background)]
    pub background: Background,
    /// Shading: `lit` (default); `unlit` (base colour only) and `texcoords` (texture
    /// coordinates as colours) are for checking textures.
    #[arg(long, value_enum, default_value_t = ShadingArg::Lit)]
    pub shading: ShadingArg,
    /// Draw every part in one flat colour instead of its material.
    #[arg(long)]
    pub untextured: bool,
    /// After the image, draw the last frame this many times more and print the median frame
    /// time (record + submit + wait for the GPU; no readback).
    #[arg(long, default_value_t = 0)]
    pub bench_frames: usize,
    /// Output PNG.
    #[arg(short, long, default_value = "frame.png")]
    pub output: PathBuf,
    /// Follow a camera path (JSON, see `camera_path.rs`) and write a frame sequence
    /// `OUTPUT_0000.png`, ….
    #[arg(long)]
    pub camera_path: Option<PathBuf>,
}

/// Shading flag.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ShadingArg {
    /// Directional light + ambient.
    Lit,
    /// Base colour and emissive, no lighting.
    Unlit,
    /// Texture coordinates encoded as colours (see `sinew_gpu::Shading::TexCoords`).
    Texcoords,
}

/// A background: clear colour plus an optional vertical gradient (linear RGBA).
#[derive(Clone, Copy, Debug)]
pub struct Background {
    /// Clear colour.
    pub clear: [f64; 4],
    /// Gradient top and bottom.
    pub gradient: Option<[[f32; 4]; 2]>,
}

fn hex_colour(s: &str) -> Result<[f32; 4], String> {
    let h = s.trim().trim_start_matches('#');
    if h.len() != 6 || !h.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!("colour {s:?} is not #rrggbb"));
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).map_err(|e| e.to_string());
    // sRGB bytes to the linear values the renderer works in.
    let lin = |b: u8| {
        let c = b as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    Ok([lin(byte(0)?), lin(byte(2)?), lin(byte(4)?), 1.0])
}

/// Parses `--background`.
pub fn parse_background(s: &str) -> Result<Background, String> {
    let flat = |c: [f32; 4]| Background {
        clear: c.map(f64::from),
        gradient: None,
    };
    match s.trim() {
        "gradient" => Ok(Background {
            clear: BACKGROUND_GRADIENT[1].map(f64::from),
            gradient: Some(BACKGROUND_GRADIENT),
        }),
        "flat" => Ok(flat([0.08, 0.09, 0.11, 1.0])),
        other => match other.split_once(',') {
            Some((top, bottom)) => {
                let (t, b) = (hex_colour(top)?, hex_colour(bottom)?);
                Ok(Background {
                    clear: b.map(f64::from),
                    gradient: Some([t, b]),
                })
            }
            None => hex_colour(other).map(flat).map_err(|e| {
                format!("{e}; --background takes gradient, flat, #rrggbb or #rrggbb,#rrggbb")
            }),
        },
    }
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
    if let Some(path) = &args.camera_path {
        m.textured = !args.untextured;
        m.grid = args.grid;
        m.set_method(args.skin.methods()[0]);
        return crate::camera_path::render_sequence(&args, path, &ctx, &mut m, clip);
    }
    let (w, h) = args.size;
    let target = OffscreenTarget::new(&ctx, w, h)?;
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    anyhow::ensure!(args.yaw.is_finite(), "--yaw {} is not a number", args.yaw);
    m.textured = !args.untextured;
    m.grid = args.grid;
    let methods = args.skin.methods();
    let mut shots = Vec::with_capacity(methods.len());
    let mut framed = None;
    for &method in methods {
        m.set_method(method);
        m.set_pose(&ctx, clip, args.time)?;
        // Frame the pose as deformed (a walk cycle can leave the rest bounds); side-by-side
        // shots share the first one's framing.
        let (lo, hi) = match framed {
            Some(b) => b,
            None => *framed.insert(m.deformed_bounds(&ctx)?),
        };
        let mut orbit = OrbitCamera::framing(lo, hi);
        orbit.yaw = args.yaw.to_radians();
        let camera = orbit.camera(w as f32 / h as f32);
        let mut lines = Vec::new();
        if args.skeleton {
            m.skeleton_lines([1.0, 0.8, 0.2, 1.0], &mut lines);
        }
        let meshes = m.draw_meshes([0.8, 0.55, 0.35, 1.0]);
        let mut scene = Scene::new(camera);
        m.dress(&mut scene);
        scene.ground = args.grid.then(|| Ground::under(lo, hi));
        scene.clear = Some(args.background.clear);
        scene.background = args.background.gradient;
        scene.shading = match args.shading {
            ShadingArg::Lit => Shading::Lit,
            ShadingArg::Unlit => Shading::Unlit,
            ShadingArg::Texcoords => Shading::TexCoords,
        };
        scene.meshes = &meshes;
        scene.lines = &lines;
        target.render(&ctx, &mut renderer, &scene, |_| {});
        shots.push(target.read_rgba(&ctx)?);
        if args.bench_frames > 0 && shots.len() == methods.len() {
            let _span = tracing::info_span!("render_bench", frames = args.bench_frames).entered();
            let mut ms = Vec::with_capacity(args.bench_frames);
            for _ in 0..args.bench_frames {
                let t = std::time::Instant::now();
                target.render(&ctx, &mut renderer, &scene, |_| {});
                ctx.wait()?;
                ms.push(t.elapsed().as_secs_f64() * 1e3);
            }
            ms.sort_by(f64::total_cmp);
            eprintln!(
                "frame time: median {:.3} ms (min {:.3}, max {:.3}) over {} frames of {w}x{h}",
                ms[ms.len() / 2],
                ms[0],
                ms[ms.len() - 1],
                ms.len()
            );
        }
    }
    // Side by side: row y of the output is row y of every shot, left to right.
    let out_w = w * shots.len() as u32;
    let rgba: Vec<u8> = (0..h as usize)
        .flat_map(|y| {
            shots.iter().flat_map(move |s| {
                s[y * w as usize * 4..(y + 1) * w as usize * 4]
                    .iter()
                    .copied()
            })
        })
        .collect();
    image::save_buffer(
        &args.output,
        &rgba,
        out_w,
        h,
        image::ExtendedColorType::Rgba8,
    )
    .with_context(|| format!("writing {}", args.output.display()))?;
    eprintln!(
        "rendered {} ({}, t = {} s, {:?}) at {out_w}x{h} on {} -> {}",
        m.model.name,
        clip.map_or_else(
            || "rest pose".to_string(),
            |c| format!("clip {:?}", m.model.clips[c].name())
        ),
        args.time,
        methods,
        ctx.describe(),
        args.output.display()
    );
    Ok(())
}
