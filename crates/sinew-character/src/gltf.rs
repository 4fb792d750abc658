//! Building a [`CharacterModel`] from an imported glTF model (feature `gltf`, on by default).
//!
//! The skeleton, skins and clips come from [`sinew_gltf::anim::to_anim`] (every node a joint,
//! clips on the glTF timeline, one run of morph-weight slots per morphed node). Every primitive
//! of every mesh node of the default scene becomes a [`MeshAsset`], in depth-first order from
//! the scene's roots, with its provenance ([`MeshSource`]): skinned primitives bound to their
//! node's skin (the glTF rule: the skinned node's own transform is ignored), the others placed
//! rigidly by their node ([`MeshAsset::joint`]); morph targets read their node's weight slots.

use std::sync::Arc;

use sinew_deform::skin::SkinBinding;

use crate::error::CharacterError;
use crate::model::{CharacterModel, MeshAsset, MeshSource, Topology};

/// Mesh nodes of the default scene, depth-first from its roots (the order meshes are listed).
fn mesh_nodes(g: &sinew_gltf::Model) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack: Vec<usize> = g.scene_roots.iter().rev().copied().collect();
    while let Some(i) = stack.pop() {
        let Some(n) = g.nodes.get(i) else { continue };
        if n.mesh.is_some() {
            out.push(i);
        }
        stack.extend(n.children.iter().rev().copied());
    }
    out
}

impl CharacterModel {
    /// Converts an imported glTF model; `name` is used in messages (e.g. the file name).
    ///
    /// # Errors
    /// [`CharacterError::Gltf`] for what the conversion to `sinew-anim` rejects, and for a
    /// skin binding or morph targets that do not fit their primitive (naming node, mesh and
    /// primitive); the errors of [`MeshAsset::new`] and [`CharacterModel::new`].
    pub fn from_gltf(g: &sinew_gltf::Model, name: &str) -> Result<Arc<Self>, CharacterError> {
        let _span = tracing::info_span!("character_from_gltf", model = name).entered();
        let anim = sinew_gltf::anim::to_anim(g).map_err(|e| CharacterError::Gltf {
            model: name.to_owned(),
            what: "skeleton, skins and clips".into(),
            error: e.to_string(),
        })?;
        let gltf_err = |what: String, e: String| CharacterError::Gltf {
            model: name.to_owned(),
            what,
            error: e,
        };
        let mut meshes = Vec::new();
        for ni in mesh_nodes(g) {
            let node = &g.nodes[ni];
            let Some(mi) = node.mesh else { continue };
            let Some(mesh) = g.meshes.get(mi) else {
                return Err(gltf_err(
                    format!("node {ni}"),
                    format!("mesh {mi} does not exist"),
                ));
            };
            let skin = match node.skin {
                Some(si) => Some((
                    si,
                    anim.skins.get(si).ok_or_else(|| {
                        gltf_err(format!("node {ni}"), format!("skin {si} does not exist"))
                    })?,
                )),
                None => None,
            };
            for (pi, p) in mesh.primitives.iter().enumerate() {
                let what = || format!("node {ni} mesh {mi} primitive {pi}");
                let binding = match skin {
                    Some((si, s)) if p.influences > 0 => Some((
                        si,
                        SkinBinding::new(
                            p.influences,
                            p.joints.clone(),
                            p.weights.clone(),
                            s.len(),
                        )
                        .map_err(|e| gltf_err(what(), e.to_string()))?,
                    )),
                    _ => None,
                };
                let rigid = binding.is_none();
                let topology = match p.mode {
                    sinew_gltf::PrimitiveMode::Triangles => Topology::Triangles,
                    m => Topology::Other(m.gl()),
                };
                let mut asset = MeshAsset::new(
                    format!("{name}/{}#{pi}", mesh.name),
                    p.positions.clone(),
                    p.normals.clone(),
                    p.tangents.clone(),
                    p.indices.clone().unwrap_or_default(),
                    binding,
                )?
                .with_source(
                    MeshSource {
                        node: ni,
                        mesh: mi,
                        primitive: pi,
                    },
                    topology,
                );
                if rigid {
                    asset = asset.with_joint(anim.node_to_joint[ni]);
                }
                let targets = p
                    .morph_targets()
                    .map_err(|e| gltf_err(what(), e.to_string()))?;
                if let (Some(targets), Some(first)) = (targets, anim.morph_offsets[ni]) {
                    asset = asset.with_morph_at(targets, first)?;
                }
                meshes.push(asset);
            }
        }
        CharacterModel::with_rest_morphs(
            name,
            anim.skeleton,
            anim.skins,
            anim.clips,
            meshes,
            anim.rest_morph_weights,
        )
    }
}
