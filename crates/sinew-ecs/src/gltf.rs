//! Building a [`CharacterModel`] from an imported glTF model (feature `gltf`, on by default).
//!
//! The skeleton, skins and clips come from [`sinew_gltf::anim::to_anim`] (every node a joint,
//! clips on the glTF timeline, one run of morph-weight slots per morphed node); every skinned
//! triangle primitive becomes a [`MeshAsset`] with its morph targets reading the slots of its
//! node. Unskinned primitives are left out: the runtime deforms skinned meshes.

use std::sync::Arc;

use sinew_deform::skin::SkinBinding;

use crate::{CharacterModel, EcsError, MeshAsset};

impl CharacterModel {
    /// Converts an imported glTF model; `name` is used in messages (e.g. the file name).
    ///
    /// # Errors
    /// [`EcsError::Gltf`] for what the conversion to `sinew-anim` rejects, and for a skin
    /// binding or morph targets that do not fit their primitive (naming mesh and primitive);
    /// the errors of [`MeshAsset::new`] and [`CharacterModel::new`].
    pub fn from_gltf(g: &sinew_gltf::Model, name: &str) -> Result<Arc<Self>, EcsError> {
        let anim = sinew_gltf::anim::to_anim(g).map_err(|e| EcsError::Gltf {
            model: name.to_owned(),
            what: "skeleton, skins and clips".into(),
            error: e.to_string(),
        })?;
        let prim_err = |mesh: usize, prim: usize, e: String| EcsError::Gltf {
            model: name.to_owned(),
            what: format!("mesh {mesh} primitive {prim}"),
            error: e,
        };
        let mut meshes = Vec::new();
        for (ni, node) in g.nodes.iter().enumerate() {
            let (Some(mi), Some(si)) = (node.mesh, node.skin) else {
                continue;
            };
            let (Some(mesh), Some(skin)) = (g.meshes.get(mi), anim.skins.get(si)) else {
                return Err(EcsError::Gltf {
                    model: name.to_owned(),
                    what: format!("node {ni}"),
                    error: format!("mesh {mi} or skin {si} does not exist"),
                });
            };
            for (pi, p) in mesh.primitives.iter().enumerate() {
                if p.influences == 0 || p.mode != sinew_gltf::PrimitiveMode::Triangles {
                    continue;
                }
                let binding = SkinBinding::new(
                    p.influences,
                    p.joints.clone(),
                    p.weights.clone(),
                    skin.len(),
                )
                .map_err(|e| prim_err(mi, pi, e.to_string()))?;
                let mut asset = MeshAsset::new(
                    format!("{name}/{}#{pi}", mesh.name),
                    p.positions.clone(),
                    p.normals.clone(),
                    p.tangents.clone(),
                    p.indices.clone().unwrap_or_default(),
                    Some((si, binding)),
                )?;
                let targets = p
                    .morph_targets()
                    .map_err(|e| prim_err(mi, pi, e.to_string()))?;
                if let (Some(targets), Some(first)) = (targets, anim.morph_offsets[ni]) {
                    asset = asset.with_morph_at(targets, first)?;
                }
                meshes.push(asset);
            }
        }
        CharacterModel::new(name, anim.skeleton, anim.skins, anim.clips, meshes)
    }
}
