//! `sinew warp`: moving-least-squares image warp over point handles
//! (`sinew_deform::warp::ImageWarp`), one output image or an interpolated sequence.

use anyhow::{Context, bail};
use glam::Vec2;
use sinew_deform::warp::{ImageWarp, MlsMethod};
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
}

impl From<Method> for MlsMethod {
    fn from(m: Method) -> Self {
        match m {
            Method::Rigid => MlsMethod::Rigid,
            Method::Similarity => MlsMethod::Similarity,
            Method::Affine => MlsMethod::Affine,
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
    /// MLS method.
    #[arg(long, value_enum, default_value = "rigid")]
    pub method: Method,
    /// Weight exponent α in w = 1/|p − v|^(2α).
    #[arg(long, default_value_t = 1.0)]
    pub alpha: f32,
    /// Grid cells per axis.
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
    let mut warp = ImageWarp::new(w, h, args.method.into(), args.alpha, args.grid, &rest)
        .with_context(|| format!("cannot set up the warp of {}", args.input.display()))?;
    let mut dst = image::RgbaImage::new(w, h);
    if let Some(parent) = args.output.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create output folder {}", parent.display()))?;
    }
    match args.frames {
        None => {
            warp.warp(&targets, &src, &mut dst)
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
                warp.warp(&frame_targets, &src, &mut dst)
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
