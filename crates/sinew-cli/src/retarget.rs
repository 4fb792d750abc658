//! `sinew retarget SRC --clip C --onto DST [--map FILE] -o OUT.glb`: a clip of one model played
//! on another model's skeleton ([`sinew_anim::retarget`]), written as a GLB holding the target's
//! skeleton, its first skinned mesh and the retargeted clip.
//!
//! Without `--map`, joints are paired by equal names; a map file has one
//! `source_name = target_name` per line (`#` comments).

use std::path::PathBuf;

use anyhow::{Context as _, bail, ensure};
use glam::{Mat4, Vec3};
use sinew_anim::Channel;
use sinew_anim::retarget::{BoneMap, Retargeter};
use sinew_gltf::export::{Rig, RigChannel, RigClip, RigJoint, RigMesh, rig_glb};
use sinew_gltf::{Interpolation, Property};

/// Arguments of `sinew retarget`.
#[derive(clap::Args)]
pub struct Args {
    /// The model whose clip is retargeted.
    pub source: PathBuf,
    /// Clip name or index in the source (default: the first).
    #[arg(long)]
    pub clip: Option<String>,
    /// The model the clip is put on.
    #[arg(long)]
    pub onto: PathBuf,
    /// Bone map file (`source_name = target_name` per line); default: equal names.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Translation scale (default: the ratio of hip heights).
    #[arg(long)]
    pub scale: Option<f32>,
    /// Output GLB.
    #[arg(short, long)]
    pub output: PathBuf,
}

fn clip_index(clips: &[sinew_anim::Clip], name: Option<&str>) -> anyhow::Result<usize> {
    ensure!(!clips.is_empty(), "the source model has no clips");
    let Some(name) = name else { return Ok(0) };
    if let Some(i) = clips.iter().position(|c| c.name() == name) {
        return Ok(i);
    }
    if let Ok(i) = name.parse::<usize>()
        && i < clips.len()
    {
        return Ok(i);
    }
    let names: Vec<&str> = clips.iter().map(|c| c.name()).collect();
    bail!("no clip {name:?} in the source; it has {names:?}")
}

/// Runs `sinew retarget`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _span = tracing::info_span!("retarget").entered();
    let src = sinew_gltf::load(&args.source)
        .with_context(|| format!("loading {}", args.source.display()))?;
    let dst =
        sinew_gltf::load(&args.onto).with_context(|| format!("loading {}", args.onto.display()))?;
    let sa = sinew_gltf::anim::to_anim(&src).context("source skeleton")?;
    let da = sinew_gltf::anim::to_anim(&dst).context("target skeleton")?;
    let ci = clip_index(&sa.clips, args.clip.as_deref())?;
    let map = match &args.map {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            BoneMap::parse(&sa.skeleton, &da.skeleton, &text)
                .with_context(|| format!("bone map {}", p.display()))?
        }
        None => BoneMap::by_name(&sa.skeleton, &da.skeleton),
    };
    ensure!(
        !map.pairs.is_empty(),
        "no joint names are shared by the two skeletons; give a --map file"
    );
    let mut r = Retargeter::new(&sa.skeleton, &da.skeleton, &map)?;
    if let Some(s) = args.scale {
        ensure!(s.is_finite() && s > 0.0, "--scale {s} must be positive");
        r = r.with_scale(s);
    }
    let clip = &sa.clips[ci];
    let out = r.retarget_clip(clip, clip.name())?;

    // The target's first skinned mesh node.
    let (node, skin_i) = dst
        .nodes
        .iter()
        .enumerate()
        .find_map(|(i, n)| Some((i, n.skin?)).filter(|_| n.mesh.is_some()))
        .context("the target model has no skinned mesh")?;
    let mesh = &dst.meshes[dst.nodes[node].mesh.unwrap_or(0)];
    let prim = mesh
        .primitives
        .iter()
        .find(|p| p.influences > 0 && p.indices.is_some())
        .or_else(|| mesh.primitives.iter().find(|p| p.influences > 0))
        .context("the target's skinned mesh has no skinned primitive")?;
    let skel = &da.skeleton;
    let joints: Vec<RigJoint> = (0..skel.len())
        .map(|j| {
            let t = skel.rest_transform(j).unwrap_or_default();
            RigJoint {
                name: skel.names()[j].clone(),
                parent: skel.parent(j),
                translation: t.translation,
                rotation: t.rotation,
                scale: t.scale,
            }
        })
        .collect();
    // The exporter's skin lists every rig joint: vertex joint indices go from the glTF skin's
    // order to skeleton joints, non-skin joints get an identity inverse bind (no vertex uses
    // them).
    let skin = &dst.skins[skin_i];
    let skin_to_joint: Vec<usize> = skin
        .joints
        .iter()
        .map(|&n| da.node_to_joint[n] as usize)
        .collect();
    let mut inverse_bind = vec![Mat4::IDENTITY; skel.len()];
    for (k, &j) in skin_to_joint.iter().enumerate() {
        inverse_bind[j] = skin.inverse_bind.get(k).copied().unwrap_or(Mat4::IDENTITY);
    }
    let vertex_joints: Vec<u16> = prim
        .joints
        .iter()
        .map(|&k| skin_to_joint.get(k as usize).map_or(0, |&j| j as u16))
        .collect();
    let indices = match &prim.indices {
        Some(i) => i.clone(),
        None => (0..prim.positions.len() as u32).collect(),
    };
    let normals = match &prim.normals {
        Some(n) => n.clone(),
        None => sinew_viewer::model::smooth_normals(&prim.positions, &indices),
    };
    let channels = out
        .tracks()
        .iter()
        .filter(|t| t.channel != Channel::MorphWeights)
        .map(|t| {
            let (property, values): (Property, Vec<f32>) = match t.channel {
                Channel::Rotation => (
                    Property::Rotation,
                    out.quat_elements(t).flat_map(|q| q.to_array()).collect(),
                ),
                Channel::Translation => (
                    Property::Translation,
                    out.vec3_elements(t).flat_map(|v| v.to_array()).collect(),
                ),
                _ => (
                    Property::Scale,
                    out.vec3_elements(t).flat_map(|v| v.to_array()).collect(),
                ),
            };
            RigChannel {
                joint: t.target as usize,
                property,
                interpolation: Interpolation::Linear,
                times: out.track_times(t).to_vec(),
                values,
            }
        })
        .collect();
    let rig = Rig {
        joints,
        mesh: RigMesh {
            name: if mesh.name.is_empty() {
                "mesh".into()
            } else {
                mesh.name.clone()
            },
            positions: prim.positions.clone(),
            normals: if normals.len() == prim.positions.len() {
                normals
            } else {
                vec![Vec3::Y; prim.positions.len()]
            },
            indices,
            influences: prim.influences,
            joints: vertex_joints,
            weights: prim.weights.clone(),
            skin_joints: (0..skel.len()).collect(),
            inverse_bind,
        },
        clips: vec![RigClip {
            name: out.name().to_string(),
            channels,
        }],
    };
    let bytes = rig_glb(&rig).context("writing the retargeted rig")?;
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&args.output, bytes)
        .with_context(|| format!("writing {}", args.output.display()))?;
    eprintln!(
        "retargeted {:?} ({} joints mapped, translation scale {:.4}) onto {} -> {}",
        clip.name(),
        map.pairs.len(),
        r.scale(),
        args.onto.display(),
        args.output.display()
    );
    Ok(())
}
