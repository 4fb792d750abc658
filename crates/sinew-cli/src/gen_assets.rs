//! `sinew gen-assets [--out DIR]`: writes the project's own demo assets — the procedural twist
//! arm, bent arm and the built-in character, each with its clips — as `.glb` files through
//! Sinew's exporter. The output is deterministic: regenerating gives identical bytes.

use std::path::PathBuf;

use anyhow::Context;
use glam::{Affine3A, Mat4, Quat, Vec3};
use sinew_assets::arms::{self, ArmRig};
use sinew_gltf::export::{Rig, RigChannel, RigClip, RigJoint, RigMesh, rig_glb};
use sinew_gltf::{Interpolation, Property};

/// Arguments of `sinew gen-assets`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder (default: `assets/` of the workspace).
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets"))]
    pub out: PathBuf,
}

/// Keys of the arm clips: this many poses over [0, max angle], spread over `ARM_SECONDS`.
const ARM_KEYS: usize = 17;
const ARM_SECONDS: f32 = 2.0;

fn trs(a: &Affine3A) -> (Vec3, Quat, Vec3) {
    let (s, r, t) = a.to_scale_rotation_translation();
    (t, r.normalize(), s)
}

/// A two-joint arm rig with one clip driving `pose(angle)` from 0 to `max_angle`.
fn arm_rig(
    name: &str,
    arm: &ArmRig,
    clip: &str,
    pose: fn(f32) -> [Affine3A; 2],
    max_angle: f32,
) -> Rig {
    // Joint 0 is the root, joint 1 its child; locals come from the pose's model-space globals.
    let locals = |g: &[Affine3A; 2]| [g[0], g[0].inverse() * g[1]];
    let rest = locals(&pose(0.0));
    let joints = (0..2)
        .map(|j| {
            let (t, r, s) = trs(&rest[j]);
            RigJoint {
                name: format!("{name}_joint{j}"),
                parent: if j == 0 { None } else { Some(0) },
                translation: t,
                rotation: r,
                scale: s,
            }
        })
        .collect();
    let times: Vec<f32> = (0..ARM_KEYS)
        .map(|k| ARM_SECONDS * k as f32 / (ARM_KEYS - 1) as f32)
        .collect();
    let poses: Vec<[Affine3A; 2]> = (0..ARM_KEYS)
        .map(|k| locals(&pose(max_angle * k as f32 / (ARM_KEYS - 1) as f32)))
        .collect();
    let mut channels = Vec::new();
    for j in 0..2 {
        let (mut tv, mut rv) = (Vec::new(), Vec::new());
        for p in &poses {
            let (t, r, _) = trs(&p[j]);
            tv.extend(t.to_array());
            rv.extend(r.to_array());
        }
        channels.push(RigChannel {
            joint: j,
            property: Property::Translation,
            interpolation: Interpolation::Linear,
            times: times.clone(),
            values: tv,
        });
        channels.push(RigChannel {
            joint: j,
            property: Property::Rotation,
            interpolation: Interpolation::Linear,
            times: times.clone(),
            values: rv,
        });
    }
    Rig {
        joints,
        mesh: RigMesh {
            name: name.to_owned(),
            positions: arm.positions.clone(),
            normals: arm.normals.clone(),
            indices: arm.indices.clone(),
            influences: arm.influences,
            joints: arm.joints.clone(),
            weights: arm.weights.clone(),
            skin_joints: vec![0, 1],
            inverse_bind: arm.inverse_bind.iter().map(|&m| Mat4::from(m)).collect(),
        },
        clips: vec![RigClip {
            name: clip.to_owned(),
            channels,
        }],
    }
}

/// The twist arm with a 0 → 180° twist clip.
pub fn twist_arm_rig() -> Rig {
    arm_rig(
        "twist_arm",
        &arms::twist_arm(),
        "twist",
        arms::twist_pose,
        std::f32::consts::PI,
    )
}

/// The bent arm with a 0 → 120° bend clip.
pub fn bent_arm_rig() -> Rig {
    arm_rig(
        "bent_arm",
        &arms::bent_arm(),
        "bend",
        arms::bend_pose,
        120f32.to_radians(),
    )
}

fn interp(i: sinew_anim::Interpolation) -> Interpolation {
    match i {
        sinew_anim::Interpolation::Step => Interpolation::Step,
        sinew_anim::Interpolation::Linear => Interpolation::Linear,
        sinew_anim::Interpolation::CubicSpline => Interpolation::CubicSpline,
    }
}

/// The built-in character (skeleton, skinned mesh, walk/run clips) as a rig.
pub fn character_rig() -> Rig {
    let c = sinew_assets::character::character();
    let sk = &c.skeleton;
    let rest = sk.rest();
    let joints = (0..sk.len())
        .map(|j| RigJoint {
            name: sk.names()[j].clone(),
            parent: sk.parent(j),
            translation: rest.translations[j],
            rotation: rest.rotations[j],
            scale: rest.scales[j],
        })
        .collect();
    let clips = c
        .clips
        .iter()
        .map(|clip| {
            let mut channels = Vec::new();
            for t in clip.tracks() {
                let times = clip.track_times(t).to_vec();
                let (property, values): (Property, Vec<f32>) = match t.channel {
                    sinew_anim::Channel::Translation => (
                        Property::Translation,
                        clip.vec3_elements(t).flat_map(|v| v.to_array()).collect(),
                    ),
                    sinew_anim::Channel::Scale => (
                        Property::Scale,
                        clip.vec3_elements(t).flat_map(|v| v.to_array()).collect(),
                    ),
                    sinew_anim::Channel::Rotation => (
                        Property::Rotation,
                        clip.quat_elements(t).flat_map(|v| v.to_array()).collect(),
                    ),
                    _ => continue,
                };
                channels.push(RigChannel {
                    joint: t.target as usize,
                    property,
                    interpolation: interp(t.interpolation),
                    times,
                    values,
                });
            }
            RigClip {
                name: clip.name().to_owned(),
                channels,
            }
        })
        .collect();
    Rig {
        joints,
        mesh: RigMesh {
            name: "character".to_owned(),
            positions: c.mesh.positions.clone(),
            normals: c.mesh.normals.clone(),
            indices: c.mesh.indices.clone(),
            influences: c.mesh.influences,
            joints: c.mesh.joints.clone(),
            weights: c.mesh.weights.clone(),
            skin_joints: c.skin.joints().iter().map(|&j| j as usize).collect(),
            inverse_bind: c
                .skin
                .inverse_binds()
                .iter()
                .map(|&m| Mat4::from(m))
                .collect(),
        },
        clips,
    }
}

/// The generated files: (file name, bytes).
pub fn generate() -> anyhow::Result<Vec<(&'static str, Vec<u8>)>> {
    let mut files = vec![
        ("twist_arm.glb", rig_glb(&twist_arm_rig())?),
        ("bent_arm.glb", rig_glb(&bent_arm_rig())?),
        ("character.glb", rig_glb(&character_rig())?),
    ];
    files.extend(crate::gen_material_assets::generate()?);
    Ok(files)
}

/// Runs `sinew gen-assets`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _span = tracing::info_span!("gen_assets", out = %args.out.display()).entered();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    for (name, bytes) in generate()? {
        let p = args.out.join(name);
        std::fs::write(&p, &bytes).with_context(|| format!("cannot write {}", p.display()))?;
        eprintln!("wrote {} ({} bytes)", p.display(), bytes.len());
    }
    Ok(())
}
