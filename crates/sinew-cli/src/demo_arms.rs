//! Demo section "arms": the candy-wrapper comparison of LBS, DQS and centre-of-rotation
//! skinning (CoR, Le & Hodgins 2016) on the procedural arms.
//!
//! Twists the twist arm from 0° to 180° and bends the bent arm from 0° to 120° over 30 frames
//! each, skins both with LBS, DQS and CoR, prints per frame the minimum cross-section radius /
//! r, the enclosed volume / rest volume and the bulge (largest distance outside the posed rest
//! envelope, the union of the two bones' capsules of radius r, in units of r) for each method,
//! and writes the last frame's meshes as `twist_{lbs,dqs,cor}.obj` and `bend_{lbs,dqs,cor}.obj`.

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
        binding
            .bind_cor(&rig.positions, &rig.indices)
            .context("CoR centres of the procedural arm")?;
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

    /// (min cross-section radius / r, volume / rest volume, bulge / r) at a pose whose forearm
    /// points along `dir`.
    fn measure(&self, s: &Skinned, dir: Vec3) -> (f32, f32, f32) {
        (
            self.rig.min_cross_section_radius(&s.positions) / self.rig.radius,
            self.rig.enclosed_volume(&s.positions) / self.rest_volume,
            bulge(&self.rig, dir, &s.positions) / self.rig.radius,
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
        let blank = || Skinned {
            positions: vec![Vec3::ZERO; n],
            normals: vec![Vec3::ZERO; n],
        };
        let mut skinned = [blank(), blank(), blank()];
        println!(
            "\n{name} arm (r = {} m, {} vertices), 0° to {max_deg}°; bulge = max distance outside the rest envelope / r",
            sk.rig.radius, n
        );
        let mut head = format!("{:>5} {:>8}", "frame", "angle");
        for m in SkinMethod::ALL {
            let m = m.name().to_uppercase();
            head += &format!(
                " | {:>10} {:>9} {:>9}",
                format!("{m} r_min/r"),
                format!("{m} V/V0"),
                format!("{m} bulge")
            );
        }
        println!("{head}");
        for frame in 0..FRAMES {
            let deg = max_deg * frame as f32 / (FRAMES - 1) as f32;
            let pose = pose_fn(deg.to_radians());
            // The forearm's direction: +x rotated by the bend (the twist keeps it on +x).
            let dir = pose[1].transform_vector3(Vec3::X);
            let mut row = format!("{frame:>5} {deg:>7.1}°");
            for (m, out) in SkinMethod::ALL.into_iter().zip(skinned.iter_mut()) {
                sk.skin(&pose, m, out)?;
                let (r, v, b) = sk.measure(out, dir);
                row += &format!(" | {r:>10.4} {v:>9.4} {b:>9.4}");
            }
            println!("{row}");
        }
        for (method, s) in SkinMethod::ALL.into_iter().zip(&skinned) {
            let path = out.join(format!("{name}_{}.obj", method.name()));
            write_obj(&path, &s.positions, &s.normals, &sk.rig.indices)
                .with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// Largest distance of a vertex outside the posed rest envelope of the arm: the union of the
/// capsules of radius r around the upper arm (origin to elbow) and the forearm (from the elbow
/// along `dir`, half the arm's length).
pub fn bulge(rig: &ArmRig, dir: Vec3, positions: &[Vec3]) -> f32 {
    let elbow = Vec3::new(rig.length / 2.0, 0.0, 0.0);
    let hand = elbow + dir.normalize_or_zero() * rig.length / 2.0;
    let seg = |p: Vec3, a: Vec3, b: Vec3| {
        let ab = b - a;
        let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        (p - (a + ab * t)).length()
    };
    positions
        .iter()
        .map(|&p| (seg(p, Vec3::ZERO, elbow).min(seg(p, elbow, hand)) - rig.radius).max(0.0))
        .fold(0.0, f32::max)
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
