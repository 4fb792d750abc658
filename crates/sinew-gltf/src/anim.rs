//! Conversion of an imported [`Model`] into `sinew-anim`'s runtime types: every node becomes a
//! joint of one [`Skeleton`] (so animations of plain nodes play as well as skinned characters),
//! skins map their glTF joint nodes to skeleton joints, animations become [`Clip`]s on the glTF
//! timeline (times are not shifted), and each morphed node gets a run of morph-weight slots.

use glam::Affine3A;
use sinew_anim::{Clip, ClipBuilder, JointDef, Skeleton, Transform};

use crate::error::{ErrorKind, GltfError, Result};
use crate::model::{Interpolation, Model, Property};

/// A model in `sinew-anim`'s terms.
#[derive(Debug, Clone)]
pub struct AnimModel {
    /// One joint per glTF node, in topological order.
    pub skeleton: Skeleton,
    /// Skeleton joint of each glTF node.
    pub node_to_joint: Vec<u16>,
    /// One skin per glTF skin.
    pub skins: Vec<sinew_anim::Skin>,
    /// One clip per glTF animation.
    pub clips: Vec<Clip>,
    /// First morph-weight slot of each node (nodes whose mesh has morph targets).
    pub morph_offsets: Vec<Option<usize>>,
    /// Total morph-weight slots.
    pub morph_count: usize,
    /// Default weight of each slot: the node's `weights`, else its mesh's (glTF's rule for a
    /// node no animation drives). Every clip holds these for the nodes it does not animate.
    pub rest_morph_weights: Vec<f32>,
}

fn interp(i: Interpolation) -> sinew_anim::Interpolation {
    match i {
        Interpolation::Step => sinew_anim::Interpolation::Step,
        Interpolation::Linear => sinew_anim::Interpolation::Linear,
        Interpolation::CubicSpline => sinew_anim::Interpolation::CubicSpline,
    }
}

fn anim_err(context: String, e: impl std::fmt::Display) -> GltfError {
    GltfError::new(ErrorKind::Invalid, context, e.to_string())
}

/// Converts `model` to a skeleton, skins and clips.
///
/// Nodes given as a matrix become their TRS decomposition (exact for matrices without shear;
/// a shear is lost, with a `tracing` warning).
///
/// # Errors
/// Whatever `sinew-anim` rejects (reported with the glTF object it came from).
pub fn to_anim(model: &Model) -> Result<AnimModel> {
    let defs = model
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            if let Some(m) = n.matrix {
                let back =
                    glam::Mat4::from_scale_rotation_translation(n.scale, n.rotation, n.translation);
                if !back.abs_diff_eq(
                    m,
                    1e-4 * m
                        .abs()
                        .to_cols_array()
                        .iter()
                        .fold(1.0f32, |a, &b| a.max(b)),
                ) {
                    tracing::warn!(
                        node = i,
                        "node matrix has shear; the skeleton keeps its TRS part"
                    );
                }
            }
            JointDef::new(
                n.name.clone(),
                n.parent,
                Transform::new(n.translation, n.rotation, n.scale),
            )
        })
        .collect();
    let (skeleton, remap) =
        Skeleton::new(defs).map_err(|e| anim_err("nodes".into(), e).in_file(&model.name))?;
    let node_to_joint = remap.old_to_new.clone();
    let skins = model
        .skins
        .iter()
        .enumerate()
        .map(|(i, s)| {
            sinew_anim::Skin::new(
                &skeleton,
                s.joints.iter().map(|&j| node_to_joint[j]).collect(),
                s.inverse_bind
                    .iter()
                    .map(|&m| Affine3A::from_mat4(m))
                    .collect(),
            )
            .map_err(|e| anim_err(format!("skin {i}"), e).in_file(&model.name))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut morph_offsets = vec![None; model.nodes.len()];
    let mut morph_count = 0;
    let mut rest_morph_weights = Vec::new();
    for (i, n) in model.nodes.iter().enumerate() {
        if let Some(m) = n.mesh.and_then(|m| model.meshes.get(m))
            && !m.weights.is_empty()
        {
            morph_offsets[i] = Some(morph_count);
            morph_count += m.weights.len();
            let w = n
                .weights
                .as_deref()
                .filter(|w| w.len() == m.weights.len())
                .unwrap_or(&m.weights);
            rest_morph_weights.extend_from_slice(w);
        }
    }
    let clips = model
        .animations
        .iter()
        .enumerate()
        .map(|(ai, a)| {
            let mut b = ClipBuilder::new(a.name.clone());
            for c in &a.channels {
                let j = node_to_joint[c.node] as usize;
                let it = interp(c.interpolation);
                b = match c.property {
                    Property::Translation => b.translation(j, it, &c.times, &vec3s(&c.values)),
                    Property::Scale => b.scale(j, it, &c.times, &vec3s(&c.values)),
                    Property::Rotation => {
                        let q: Vec<glam::Quat> = c
                            .values
                            .chunks_exact(4)
                            .map(glam::Quat::from_slice)
                            .collect();
                        b.rotation(j, it, &c.times, &q)
                    }
                    Property::Weights => match morph_offsets[c.node] {
                        Some(first) => b.morph_weights(first, c.width, it, &c.times, &c.values),
                        None => b,
                    },
                };
            }
            // Morphed nodes this animation does not drive keep their default weights.
            for (node, first) in morph_offsets.iter().enumerate() {
                let Some(first) = *first else { continue };
                let driven = a
                    .channels
                    .iter()
                    .any(|c| c.node == node && c.property == Property::Weights);
                if !driven {
                    let width = model.nodes[node]
                        .mesh
                        .and_then(|m| model.meshes.get(m))
                        .map_or(0, |m| m.weights.len());
                    b = b.morph_weights(
                        first,
                        width,
                        sinew_anim::Interpolation::Step,
                        &[0.0],
                        &rest_morph_weights[first..first + width],
                    );
                }
            }
            if a.end > 0.0 {
                b = b.duration(a.end);
            }
            b.build()
                .map_err(|e| anim_err(format!("animation {ai}"), e).in_file(&model.name))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(AnimModel {
        skeleton,
        node_to_joint,
        skins,
        clips,
        morph_offsets,
        morph_count,
        rest_morph_weights,
    })
}

fn vec3s(v: &[f32]) -> Vec<glam::Vec3> {
    v.chunks_exact(3).map(glam::Vec3::from_slice).collect()
}
