//! Demo section "arms": the candy-wrapper comparison of LBS and DQS on the procedural arms.
//!
//! Twists the twist arm from 0° to 180° and bends the bent arm from 0° to 120° over 30 frames
//! each, skins both with LBS and DQS, prints per frame the minimum cross-section radius / r
//! and the enclosed volume / rest volume for each method, and writes the last frame's meshes as
//! `twist_lbs.obj`, `twist_dqs.obj`, `bend_lbs.obj`, `bend_dqs.obj`.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use glam::{Affine3A, Vec3};
use sinew_assets::arms::{ArmRig, bend_pose, bent_arm, twist_arm, twist_pose};
use sinew_deform::skin::{SkinBinding, SkinInput, SkinMethod, SkinOutput, skin};
use sinew_math::SkinPalette;

/// Frames per animation.
const FRAMES: usize = 30;

/// Skinned streams of one frame.
struct Skinned {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
}

/// Reusable skinning state for one rig.
struct ArmSkinner {
    rig: ArmRig,
    binding: SkinBinding,
    palette: SkinPalette,
    rest_volume: f32,
}

impl ArmSkinner {
    fn new(rig: ArmRig) -> anyhow::Result<Self> {
        let binding = SkinBinding::new(rig.influences, rig.joints.clone(), rig.weights.clone(), 2)
            .context("binding the procedural arm")?;
        let rest_volume = rig.enclosed_volume(&rig.positions);
        Ok(Self {
            rig,
            binding,
            palette: SkinPalette::with_len(2),
            rest_volume,
        })
    }

    fn skin(
        &mut self,
        pose: &[Affine3A; 2],
        method: SkinMethod,
        out: &mut Skinned,
    ) -> anyhow::Result<()> {
        self.palette
            .set_from_matrices(&self.rig.skin_matrices(pose));
        skin(
            method,
            &self.binding,
            &self.palette,
            &SkinInput {
                positions: &self.rig.positions,
                normals: Some(&self.rig.normals),
                tangents: None,
            },
            &mut SkinOutput {
                positions: &mut out.positions,
                normals: Some(&mut out.normals),
                tangents: None,
            },
        )?;
        Ok(())
    }

    /// (min cross-section radius / r, volume / rest volume).
    fn measure(&self, s: &Skinned) -> (f32, f32) {
        (
            self.rig.min_cross_section_radius(&s.positions) / self.rig.radius,
            self.rig.enclosed_volume(&s.positions) / self.rest_volume,
        )
    }
}

/// Runs this demo section, writing under `out`.
pub fn run(out: &Path) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_arms").entered();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    type Pose = fn(f32) -> [Affine3A; 2];
    let cases: [(&str, ArmRig, f32, Pose); 2] = [
        ("twist", twist_arm(), 180.0, twist_pose),
        ("bend", bent_arm(), 120.0, bend_pose),
    ];
    for (name, rig, max_deg, pose_fn) in cases {
        let mut sk = ArmSkinner::new(rig)?;
        let n = sk.rig.positions.len();
        let mut lbs = Skinned {
            positions: vec![Vec3::ZERO; n],
            normals: vec![Vec3::ZERO; n],
        };
        let mut dqs = Skinned {
            positions: vec![Vec3::ZERO; n],
            normals: vec![Vec3::ZERO; n],
        };
        println!(
            "\n{name} arm (r = {} m, {} vertices), 0° to {max_deg}°",
            sk.rig.radius, n
        );
        println!(
            "{:>5} {:>8} | {:>12} {:>12} | {:>12} {:>12}",
            "frame", "angle", "LBS r_min/r", "LBS V/V0", "DQS r_min/r", "DQS V/V0"
        );
        for frame in 0..FRAMES {
            let deg = max_deg * frame as f32 / (FRAMES - 1) as f32;
            let pose = pose_fn(deg.to_radians());
            sk.skin(&pose, SkinMethod::Lbs, &mut lbs)?;
            sk.skin(&pose, SkinMethod::Dqs, &mut dqs)?;
            let (lr, lv) = sk.measure(&lbs);
            let (dr, dv) = sk.measure(&dqs);
            println!("{frame:>5} {deg:>7.1}° | {lr:>12.4} {lv:>12.4} | {dr:>12.4} {dv:>12.4}");
        }
        for (method, s) in [("lbs", &lbs), ("dqs", &dqs)] {
            let path = out.join(format!("{name}_{method}.obj"));
            write_obj(&path, &s.positions, &s.normals, &sk.rig.indices)
                .with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// Writes a triangle mesh with per-vertex normals as Wavefront OBJ.
fn write_obj(
    path: &Path,
    positions: &[Vec3],
    normals: &[Vec3],
    indices: &[u32],
) -> anyhow::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "# sinew demo arms")?;
    for p in positions {
        writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
    }
    for n in normals {
        writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
    }
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [t[0] + 1, t[1] + 1, t[2] + 1];
        writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    w.flush()?;
    Ok(())
}
