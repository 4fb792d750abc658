//! `sinew warp`: image warp over point handles, one output image or an interpolated sequence:
//! moving least squares (`sinew_deform::warp::ImageWarp`), or bounded biharmonic weights on a
//! triangulation of the image's opaque pixels (`sinew_weights::bbw`) skinned by the handles'
//! translations (`sinew_deform::skin2d`).

use anyhow::{Context, bail};
use glam::Affine2;
use glam::Vec2;
use sinew_deform::skin2d::{Skin2dBinding, Skin2dMethod, skin2d, warp_image_mesh};
use sinew_deform::warp::{ImageWarp, MlsMethod};
use sinew_weights::domain2d::{Domain2, Handle2};
use sinew_weights::{BbwOptions, bbw};
use std::path::{Path, PathBuf};

/// MLS method names on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Method {
    /// Per-point best rigid map (as-rigid-as-possible look).
    Rigid,
    /// Per-point best similarity (rotation + uniform scale).
    Similarity,
    /// Per-point best affine map (needs 3 handles not on one line).
    Affine,
    /// Bounded biharmonic weights over the opaque pixels (shape-aware: parts joined only
    /// through transparent pixels move apart), each handle translating its region.
    Bbw,
}

impl Method {
    /// The MLS method, `None` for BBW.
    fn mls(self) -> Option<MlsMethod> {
        match self {
            Method::Rigid => Some(MlsMethod::Rigid),
            Method::Similarity => Some(MlsMethod::Similarity),
            Method::Affine => Some(MlsMethod::Affine),
            Method::Bbw => None,
        }
    }
}

/// The BBW warp of one image: a triangulated domain, its weights as 2D skinning influences.
struct BbwWarp {
    width: usize,
    height: usize,
    rest: Vec<Vec2>,
    triangles: Vec<[u32; 3]>,
    binding: Skin2dBinding,
    deformed: Vec<Vec2>,
    transforms: Vec<Affine2>,
}

impl BbwWarp {
    /// Triangulates the pixels with alpha > 0 (grid points every `max(w, h) / cells` pixels,
    /// handles inserted as vertices) and solves BBW for the handles (per-handle QPs, then
    /// normalised; at most 4 influences per vertex).
    fn new(src: &image::RgbaImage, cells: usize, rest_handles: &[Vec2]) -> anyhow::Result<Self> {
        let (w, h) = (src.width() as usize, src.height() as usize);
        let alpha: Vec<u8> = src.pixels().map(|p| p.0[3]).collect();
        let spacing = w.max(h) as f64 / cells.max(1) as f64;
        // The CLI puts pixel centres at integer coordinates, the domain at x + 0.5.
        let handles: Vec<Handle2> = rest_handles
            .iter()
            .map(|&p| Handle2::Point(p + Vec2::splat(0.5)))
            .collect();
        let domain = Domain2::from_alpha_mask(&alpha, w, h, 0, spacing, &handles)
            .context("cannot triangulate the image for BBW")?;
        let weights = bbw(
            &domain.positions3(),
            &domain.triangles,
            &domain.handle_vertices,
            &BbwOptions::default(),
        )
        .context("bounded biharmonic weights failed")?;
        let inf = weights.to_influences(4);
        let binding = Skin2dBinding::new(inf.influences, inf.joints, inf.weights, handles.len())
            .context("BBW influences")?;
        let rest = domain.positions_f32();
        Ok(Self {
            width: w,
            height: h,
            deformed: rest.clone(),
            rest,
            triangles: domain.triangles,
            binding,
            transforms: vec![Affine2::IDENTITY; handles.len()],
        })
    }

    /// Warps `src` for handle `targets` (each handle translates by target − rest).
    fn warp(
        &mut self,
        rest_handles: &[Vec2],
        targets: &[Vec2],
        src: &image::RgbaImage,
        dst: &mut image::RgbaImage,
    ) -> anyhow::Result<()> {
        for ((t, p), q) in self.transforms.iter_mut().zip(rest_handles).zip(targets) {
            *t = Affine2::from_translation(*q - *p);
        }
        skin2d(
            Skin2dMethod::Lbs,
            &self.binding,
            &self.transforms,
            &self.rest,
            &mut self.deformed,
        )?;
        dst.fill(0);
        warp_image_mesh(
            src.as_raw(),
            self.width,
            self.height,
            &self.rest,
            &self.deformed,
            &self.triangles,
            dst,
            self.width,
            self.height,
        )?;
        Ok(())
    }
}

/// The warp `sinew warp` runs: MLS or BBW.
enum Warper {
    Mls(Box<ImageWarp>),
    Bbw(Box<BbwWarp>),
}

impl Warper {
    fn warp(
        &mut self,
        rest: &[Vec2],
        targets: &[Vec2],
        src: &image::RgbaImage,
        dst: &mut image::RgbaImage,
    ) -> anyhow::Result<()> {
        match self {
            Warper::Mls(w) => Ok(w.warp(targets, src, dst)?),
            Warper::Bbw(w) => {
                if targets.len() != rest.len() {
                    bail!("{} targets for {} handles", targets.len(), rest.len());
                }
                w.warp(rest, targets, src, dst)
            }
        }
    }
}

/// Arguments of `sinew warp`.
#[derive(clap::Args)]
pub struct Args {
    /// Input image (PNG or any format the `image` crate was built with).
    pub input: PathBuf,
    /// Handles as "x,y>x2,y2; x,y>x2,y2; ..." (rest position > target, pixel centres).
    #[arg(
        long,
        required_unless_present = "handles_file",
        conflicts_with = "handles_file"
    )]
    pub handles: Option<String>,
    /// JSON file of handles: `[{"from": [x, y], "to": [x2, y2]}, ...]`.
    #[arg(long)]
    pub handles_file: Option<PathBuf>,
    /// Warp method: MLS rigid, similarity or affine, or bbw.
    #[arg(long, value_enum, default_value = "rigid")]
    pub method: Method,
    /// Weight exponent α in w = 1/|p − v|^(2α).
    #[arg(long, default_value_t = 1.0)]
    pub alpha: f32,
    /// Grid cells per axis (MLS: the warped grid; BBW: the triangulation's spacing is
    /// max(width, height) / grid pixels).
    #[arg(long, default_value_t = 64)]
    pub grid: usize,
    /// Output PNG (with --frames: OUT_000.png, OUT_001.png, ...).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write K frames interpolating the targets from the rest handles (frame 0) to the given
    /// targets (frame K−1).
    #[arg(long)]
    pub frames: Option<usize>,
}

/// One handle of a `--handles-file`.
#[derive(serde::Deserialize)]
struct HandleJson {
    from: [f32; 2],
    to: [f32; 2],
}

/// Parses `"x,y>x2,y2; ..."` into rest handles and targets.
pub fn parse_handles(s: &str) -> anyhow::Result<(Vec<Vec2>, Vec<Vec2>)> {
    let (mut rest, mut targets) = (Vec::new(), Vec::new());
    for (i, item) in s
        .split(';')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .enumerate()
    {
        let parse = || -> Option<(Vec2, Vec2)> {
            let (a, b) = item.split_once('>')?;
            let point = |t: &str| -> Option<Vec2> {
                let (x, y) = t.split_once(',')?;
                let v = Vec2::new(x.trim().parse().ok()?, y.trim().parse().ok()?);
                v.is_finite().then_some(v)
            };
            Some((point(a)?, point(b)?))
        };
        let (p, q) = parse()
            .with_context(|| format!("handle {i} (`{item}`): expected `x,y>x2,y2` with numbers"))?;
        rest.push(p);
        targets.push(q);
    }
    Ok((rest, targets))
}

fn read_handles_file(path: &Path) -> anyhow::Result<(Vec<Vec2>, Vec<Vec2>)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read handles file {}", path.display()))?;
    let list: Vec<HandleJson> = serde_json::from_str(&text).with_context(|| {
        format!(
            "handles file {} is not a JSON list of {{\"from\": [x, y], \"to\": [x, y]}}",
            path.display()
        )
    })?;
    Ok(list
        .iter()
        .map(|h| (Vec2::from(h.from), Vec2::from(h.to)))
        .unzip())
}

/// `OUT.png` → `OUT_007.png`.
fn frame_path(out: &Path, k: usize) -> PathBuf {
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("frame");
    let ext = out.extension().and_then(|s| s.to_str()).unwrap_or("png");
    out.with_file_name(format!("{stem}_{k:03}.{ext}"))
}

/// Runs `sinew warp`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (rest, targets) = match (&args.handles, &args.handles_file) {
        (Some(s), _) => parse_handles(s)?,
        (None, Some(f)) => read_handles_file(f)?,
        (None, None) => bail!("give --handles or --handles-file"),
    };
    let src = image::open(&args.input)
        .with_context(|| format!("cannot read image {}", args.input.display()))?
        .to_rgba8();
    let (w, h) = src.dimensions();
    let _span = tracing::info_span!("sinew_warp", w, h, handles = rest.len()).entered();
    let mut warp = match args.method.mls() {
        Some(m) => Warper::Mls(Box::new(
            ImageWarp::new(w, h, m, args.alpha, args.grid, &rest)
                .with_context(|| format!("cannot set up the warp of {}", args.input.display()))?,
        )),
        None => Warper::Bbw(Box::new(
            BbwWarp::new(&src, args.grid, &rest).with_context(|| {
                format!("cannot set up the BBW warp of {}", args.input.display())
            })?,
        )),
    };
    let mut dst = image::RgbaImage::new(w, h);
    if let Some(parent) = args.output.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create output folder {}", parent.display()))?;
    }
    match args.frames {
        None => {
            warp.warp(&rest, &targets, &src, &mut dst)
                .context("cannot warp to the given targets")?;
            dst.save(&args.output)
                .with_context(|| format!("cannot write {}", args.output.display()))?;
            eprintln!("wrote {}", args.output.display());
        }
        Some(0) => bail!("--frames must be at least 1"),
        Some(k) => {
            let bar = indicatif::ProgressBar::new(k as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            let mut frame_targets = targets.clone();
            for f in 0..k {
                let t = if k == 1 {
                    1.0
                } else {
                    f as f32 / (k - 1) as f32
                };
                for ((ft, p), q) in frame_targets.iter_mut().zip(&rest).zip(&targets) {
                    *ft = p.lerp(*q, t);
                }
                warp.warp(&rest, &frame_targets, &src, &mut dst)
                    .with_context(|| format!("cannot warp frame {f}"))?;
                let path = frame_path(&args.output, f);
                dst.save(&path)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                bar.inc(1);
            }
            bar.finish_with_message(format!(
                "written as {}",
                frame_path(&args.output, 0).display()
            ));
        }
    }
    Ok(())
}
