//! `sinew weights MODEL.glb --method heat [--max-influences K] -o OUT.glb`: computes automatic
//! skin weights by bone heat for a model's skinned mesh and writes the model back as a rig
//! (skeleton, skinned mesh with JOINTS_0/WEIGHTS_0 — and JOINTS_1/WEIGHTS_1 for K = 8 — and the
//! joints' animations) through `sinew_gltf::export::rig_glb`.
//!
//! Bones come from the skin's joints at bind time (inverse bind matrices): a segment from each
//! joint to each child joint, owned by the parent. All triangle primitives of the skinned mesh
//! are solved together.

use std::path::PathBuf;

use anyhow::{Context, bail};
use glam::{Mat4, Vec3};
use indicatif::{ProgressBar, ProgressStyle};
use sinew_gltf::export::{Rig, RigChannel, RigClip, RigJoint, RigMesh, rig_glb};
use sinew_gltf::{Model, PrimitiveMode, Property};
use sinew_weights::{Bone, HeatOptions, OpenMeshPolicy, bone_heat};

/// Weighting method.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Method {
    /// Bone heat (Baran & Popović 2007).
    Heat,
}

/// Arguments of `sinew weights`.
#[derive(clap::Args)]
pub struct Args {
    /// Input model (.glb or .gltf) with a skin.
    pub model: PathBuf,
    /// Weighting method.
    #[arg(long, value_enum, default_value = "heat")]
    pub method: Method,
    /// Influences kept per vertex (1..=8; written as 4 or 8 with zero padding).
    #[arg(long, default_value_t = 4)]
    pub max_influences: usize,
    /// Go on (with a warning) when the mesh is not closed; bone visibility may see through holes.
    #[arg(long)]
    pub allow_open_mesh: bool,
    /// Output .glb.
    #[arg(short, long)]
    pub output: PathBuf,
}

fn spinner(msg: &str) -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{elapsed}]")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    pb.set_message(msg.to_string());
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb
}

/// Vertex-normal fallback for meshes without normals (area-weighted face normals).
fn face_normals(p: &[Vec3], idx: &[u32]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; p.len()];
    for t in idx.chunks_exact(3) {
        let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
        let f = (p[b] - p[a]).cross(p[c] - p[a]);
        n[a] += f;
        n[b] += f;
        n[c] += f;
    }
    n.iter()
        .map(|v| v.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

/// Runs `sinew weights`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _span = tracing::info_span!("weights", model = %args.model.display()).entered();
    if !(1..=8).contains(&args.max_influences) {
        bail!(
            "--max-influences must be between 1 and 8, got {}",
            args.max_influences
        );
    }
    let model: Model = sinew_gltf::load(&args.model)
        .with_context(|| format!("loading {}", args.model.display()))?;
    let Some((node_idx, mesh_idx, skin_idx)) = model
        .nodes
        .iter()
        .enumerate()
        .find_map(|(i, n)| Some((i, n.mesh?, n.skin?)))
    else {
        bail!(
            "{}: no node has both a mesh and a skin (bone heat needs a skeleton)",
            args.model.display()
        );
    };
    let skin = &model.skins[skin_idx];
    let mesh = &model.meshes[mesh_idx];
    let nj = skin.joints.len();
    if nj == 0 {
        bail!("skin {skin_idx} has no joints");
    }

    // Gather triangles of every triangle primitive.
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    for (pi, prim) in mesh.primitives.iter().enumerate() {
        if prim.mode != PrimitiveMode::Triangles {
            tracing::warn!(primitive = pi, "skipping non-triangle primitive");
            continue;
        }
        let base = positions.len() as u32;
        let local: Vec<u32> = match &prim.indices {
            Some(i) => i.clone(),
            None => (0..prim.positions.len() as u32).collect(),
        };
        positions.extend_from_slice(&prim.positions);
        normals.extend(
            prim.normals
                .clone()
                .unwrap_or_else(|| face_normals(&prim.positions, &local)),
        );
        indices.extend(local.iter().map(|i| i + base));
    }
    if indices.is_empty() {
        bail!("mesh {mesh_idx} ({}) has no triangles", mesh.name);
    }
    let triangles: Vec<[u32; 3]> = indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();

    // Bones at bind time, in mesh space.
    let joint_pos: Vec<Vec3> = skin
        .inverse_bind
        .iter()
        .map(|m| m.inverse().w_axis.truncate())
        .collect();
    let skin_of_node = |n: usize| skin.joints.iter().position(|&j| j == n);
    let parent_in_skin: Vec<Option<usize>> = skin
        .joints
        .iter()
        .map(|&n| {
            let mut p = model.nodes[n].parent;
            while let Some(q) = p {
                if let Some(s) = skin_of_node(q) {
                    return Some(s);
                }
                p = model.nodes[q].parent;
            }
            None
        })
        .collect();
    let parents_u16: Vec<Option<u16>> =
        parent_in_skin.iter().map(|p| p.map(|v| v as u16)).collect();
    let bones: Vec<Bone> = sinew_weights::bones_from_skeleton(&joint_pos, &parents_u16);

    let opts = HeatOptions {
        open_mesh: if args.allow_open_mesh {
            OpenMeshPolicy::Proceed
        } else {
            OpenMeshPolicy::Error
        },
        ..Default::default()
    };
    let pb = spinner(&format!(
        "bone heat: {} vertices, {} bones",
        positions.len(),
        bones.len()
    ));
    let w = bone_heat(&positions, &triangles, &bones, nj, &opts);
    pb.finish_and_clear();
    let w = w.context("bone heat")?;
    let k = if args.max_influences <= 4 { 4 } else { 8 };
    let mut inf = w.to_influences(args.max_influences);
    if inf.influences != k {
        // Pad each group to the exported width with zero weights.
        let mut j = vec![0u16; positions.len() * k];
        let mut wt = vec![0f32; positions.len() * k];
        for v in 0..positions.len() {
            j[v * k..v * k + inf.influences]
                .copy_from_slice(&inf.joints[v * inf.influences..(v + 1) * inf.influences]);
            wt[v * k..v * k + inf.influences]
                .copy_from_slice(&inf.weights[v * inf.influences..(v + 1) * inf.influences]);
        }
        inf.joints = j;
        inf.weights = wt;
        inf.influences = k;
    }

    // The one weight repair (a no-op on bone heat's groups, which sum to 1 to f32 precision).
    sinew_deform::skin::repair_influences(&mut inf.joints, &mut inf.weights, k)
        .context("skin weights")?;

    // Rig joints in the one parents-first order.
    let order = sinew_anim::topological_order(&parent_in_skin)
        .with_context(|| format!("skin {skin_idx}: joint hierarchy"))?;
    let mut new_of = vec![0usize; nj];
    for (n, &o) in order.iter().enumerate() {
        new_of[o] = n;
    }
    // Rest globals by the sinew-anim jobs: every node is a joint of the model's skeleton.
    let anim = sinew_gltf::anim::to_anim(&model).context("building the skeleton")?;
    let pose = sinew_anim::LocalPose::rest(&anim.skeleton, 0);
    let mut model_space = vec![glam::Affine3A::IDENTITY; anim.skeleton.len()];
    sinew_anim::local_to_model(&anim.skeleton, &pose, None, &mut model_space)
        .context("rest pose")?;
    let globals: Vec<Mat4> = anim
        .node_to_joint
        .iter()
        .map(|&j| Mat4::from(model_space[j as usize]))
        .collect();
    let joints: Vec<RigJoint> = order
        .iter()
        .map(|&j| {
            let n = skin.joints[j];
            // A root joint keeps its full model-space rest transform (ancestors outside the skin).
            let m = match parent_in_skin[j] {
                Some(p) => globals[skin.joints[p]].inverse() * globals[n],
                None => globals[n],
            };
            let (s, r, t) = m.to_scale_rotation_translation();
            RigJoint {
                name: model.nodes[n].name.clone(),
                parent: parent_in_skin[j].map(|p| new_of[p]),
                translation: t,
                rotation: r,
                scale: s,
            }
        })
        .collect();
    let joints_remapped: Vec<u16> = inf
        .joints
        .iter()
        .map(|&j| new_of[j as usize] as u16)
        .collect();
    let inverse_bind: Vec<Mat4> = order.iter().map(|&j| skin.inverse_bind[j]).collect();
    let node_to_joint = |n: usize| skin_of_node(n).map(|s| new_of[s]);
    let clips: Vec<RigClip> = model
        .animations
        .iter()
        .map(|a| RigClip {
            name: a.name.clone(),
            channels: a
                .channels
                .iter()
                .filter(|c| c.property != Property::Weights)
                .filter_map(|c| {
                    Some(RigChannel {
                        joint: node_to_joint(c.node)?,
                        property: c.property,
                        interpolation: c.interpolation,
                        times: c.times.clone(),
                        values: c.values.clone(),
                    })
                })
                .collect(),
        })
        .collect();
    let rig = Rig {
        joints,
        mesh: RigMesh {
            name: if mesh.name.is_empty() {
                format!("mesh{mesh_idx}")
            } else {
                mesh.name.clone()
            },
            positions,
            normals,
            indices,
            influences: inf.influences,
            joints: joints_remapped,
            weights: inf.weights,
            // Every rig joint is a skin joint, in the same order.
            skin_joints: (0..order.len()).collect(),
            inverse_bind,
        },
        clips,
    };
    let bytes = rig_glb(&rig).context("writing the rig")?;
    std::fs::write(&args.output, bytes)
        .with_context(|| format!("writing {}", args.output.display()))?;
    eprintln!(
        "{}: bone heat on node {node_idx} ({} vertices, {} joints, {} influences) -> {}",
        args.model.display(),
        rig.mesh.positions.len(),
        nj,
        args.max_influences,
        args.output.display()
    );
    Ok(())
}
