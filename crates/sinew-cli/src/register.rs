//! `sinew register A B`: the rigid transform that best maps the points of `A` onto those of
//! `B`, printed with its residual.
//!
//! Inputs are glTF models (every mesh primitive's positions, placed by their node's rest
//! transform unless the node is skinned) or point files (`.xyz`/`.txt`: one `x y z` per line,
//! `#` comments). With the same number of points and no `--icp`, point `i` of `A` corresponds
//! to point `i` of `B` and the closed-form fit ([`sinew_math::fit_rigid`]) is used; otherwise
//! ICP ([`sinew_math::icp`]).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use glam::{Mat4, Vec3};
use sinew_math::{IcpOptions, RigidFit, fit_rigid, icp};

/// Arguments of `sinew register`.
#[derive(clap::Args)]
pub struct Args {
    /// Source points (moved): a glTF model or a point file.
    pub a: PathBuf,
    /// Target points: a glTF model or a point file.
    pub b: PathBuf,
    /// Use ICP even when the point counts match (no correspondences assumed).
    #[arg(long)]
    pub icp: bool,
    /// Most ICP iterations.
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// ICP: ignore pairs farther apart than this.
    #[arg(long)]
    pub max_distance: Option<f32>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Reads the points of a model or a point file.
pub fn load_points(path: &Path) -> anyhow::Result<Vec<Vec3>> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if ext == "xyz" || ext == "txt" {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut pts = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let v: Result<Vec<f32>, _> = l
                .split(|c: char| c.is_whitespace() || c == ',')
                .filter(|s| !s.is_empty())
                .map(str::parse)
                .collect();
            match v.as_deref() {
                Ok([x, y, z]) => pts.push(Vec3::new(*x, *y, *z)),
                _ => bail!(
                    "{}:{}: expected `x y z`, got {line:?}",
                    path.display(),
                    i + 1
                ),
            }
        }
        return Ok(pts);
    }
    let model = sinew_gltf::load(path).with_context(|| format!("loading {}", path.display()))?;
    let anim = sinew_gltf::anim::to_anim(&model).context("building the node hierarchy")?;
    let rest = anim.skeleton.rest_model();
    let mut pts = Vec::new();
    for (n, node) in model.nodes.iter().enumerate() {
        let Some(mesh) = node.mesh else { continue };
        let m = if node.skin.is_some() {
            glam::Affine3A::IDENTITY
        } else {
            rest[anim.node_to_joint[n] as usize]
        };
        for prim in &model.meshes[mesh].primitives {
            pts.extend(prim.positions.iter().map(|&p| m.transform_point3(p)));
        }
    }
    if pts.is_empty() {
        bail!("{}: no mesh positions", path.display());
    }
    Ok(pts)
}

/// Runs `sinew register`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _span = tracing::info_span!("register").entered();
    let a = load_points(&args.a)?;
    let b = load_points(&args.b)?;
    let (fit, method, iterations): (RigidFit, &str, usize) = if a.len() == b.len() && !args.icp {
        (
            fit_rigid(&a, &b, None).context("rigid fit")?,
            "closed form (Horn)",
            0,
        )
    } else {
        let pb = indicatif::ProgressBar::new_spinner();
        pb.set_message(format!("ICP: {} → {} points", a.len(), b.len()));
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        let r = icp(
            &a,
            &b,
            &IcpOptions {
                max_iterations: args.max_iterations,
                max_distance: args.max_distance.unwrap_or(f32::INFINITY),
                ..Default::default()
            },
        )
        .context("ICP")?;
        pb.finish_and_clear();
        if !r.converged {
            tracing::warn!(iterations = r.iterations, "ICP did not converge");
        }
        (r.fit, "ICP", r.iterations)
    };
    let (axis, angle) = fit.rotation.to_axis_angle();
    let m = Mat4::from_rotation_translation(fit.rotation, fit.translation);
    if args.json {
        let v = serde_json::json!({
            "method": method,
            "points": [a.len(), b.len()],
            "iterations": iterations,
            "rotation_xyzw": fit.rotation.to_array(),
            "axis": axis.to_array(),
            "angle_deg": angle.to_degrees(),
            "translation": fit.translation.to_array(),
            "matrix_column_major": m.to_cols_array(),
            "rms": fit.rms,
            "reflection": fit.reflection,
            "degenerate": fit.degenerate,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "method:      {method} ({} → {} points{})",
            a.len(),
            b.len(),
            if iterations > 0 {
                format!(", {iterations} iterations")
            } else {
                String::new()
            }
        );
        println!(
            "rotation:    {:.4}° about [{:.5}, {:.5}, {:.5}] (quaternion xyzw {:?})",
            angle.to_degrees(),
            axis.x,
            axis.y,
            axis.z,
            fit.rotation.to_array()
        );
        println!(
            "translation: [{:.6}, {:.6}, {:.6}]",
            fit.translation.x, fit.translation.y, fit.translation.z
        );
        println!("matrix:");
        for r in 0..3 {
            let row = m.row(r);
            println!(
                "  [{:10.6} {:10.6} {:10.6} {:10.6}]",
                row.x, row.y, row.z, row.w
            );
        }
        println!("rms residual: {:.6e}", fit.rms);
        if fit.reflection {
            println!("note: the data is mirrored; this is the best proper rotation");
        }
        if fit.degenerate {
            println!("note: the points are collinear; the rotation about their line is arbitrary");
        }
    }
    Ok(())
}
