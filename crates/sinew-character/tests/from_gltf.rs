//! `CharacterModel::from_gltf` keeps every primitive of every mesh node of the default scene —
//! skinned, morphed and rigid — once each, in depth-first order, with its provenance
//! (`MeshAsset::source`), and places unskinned primitives rigidly by their own node.
#![cfg(feature = "gltf")]

mod common;

use common::reference;
use glam::Mat4;
use sinew_character::{MeshSource, Topology};
use sinew_deform::skin::SkinMethod;

/// (node, mesh, primitive) of every primitive of every mesh node of the default scene (scene 0
/// without a `scene`), depth-first from the scene's roots, read from the `gltf` crate's
/// document.
fn expected_sources(doc: &gltf::Document) -> Vec<MeshSource> {
    fn walk(n: gltf::Node, out: &mut Vec<MeshSource>) {
        if let Some(m) = n.mesh() {
            for p in m.primitives() {
                out.push(MeshSource {
                    node: n.index(),
                    mesh: m.index(),
                    primitive: p.index(),
                });
            }
        }
        for c in n.children() {
            walk(c, out);
        }
    }
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .expect("every shared model has a scene");
    let mut out = Vec::new();
    for n in scene.nodes() {
        walk(n, &mut out);
    }
    out
}

#[test]
fn every_scene_primitive_is_a_mesh_once_with_its_source() {
    let mut rigid = 0;
    let mut skinned = 0;
    for path in common::all_models() {
        let l = common::load(&path);
        let what = path.display();
        let expect = expected_sources(&l.doc);
        let got: Vec<MeshSource> = l
            .character
            .meshes
            .iter()
            .map(|m| {
                m.source
                    .unwrap_or_else(|| panic!("{what}: {} has no source", m.name))
            })
            .collect();
        assert_eq!(got, expect, "{what}: meshes and their sources");
        for (m, src) in l.character.meshes.iter().zip(&expect) {
            let node = l.doc.nodes().nth(src.node).unwrap();
            let prim = node
                .mesh()
                .unwrap()
                .primitives()
                .nth(src.primitive)
                .unwrap();
            let count = prim
                .get(&gltf::Semantic::Positions)
                .map_or(0, |a| a.count());
            assert_eq!(m.vertex_count(), count, "{what}: {src:?} vertex count");
            let is_skinned =
                node.skin().is_some() && prim.get(&gltf::Semantic::Joints(0)).is_some();
            match (&m.skin, node.skin()) {
                (Some((s, b)), Some(skin)) => {
                    assert!(is_skinned, "{what}: {src:?}");
                    assert_eq!(*s, skin.index(), "{what}: {src:?} skin");
                    assert_eq!(b.palette_len(), skin.joints().count(), "{what}: {src:?}");
                    assert_eq!(m.joint, None, "{what}: {src:?} skinned and rigid");
                    skinned += 1;
                }
                (None, _) => {
                    assert!(!is_skinned, "{what}: {src:?} lost its skin");
                    assert!(
                        m.joint.is_some(),
                        "{what}: {src:?} unskinned without a joint"
                    );
                    rigid += 1;
                }
                (Some(_), None) => panic!("{what}: {src:?} skinned on an unskinned node"),
            }
            let targets = prim.morph_targets().count();
            assert_eq!(
                m.morph.as_ref().map_or(0, |t| t.len()),
                targets,
                "{what}: {src:?} morph targets"
            );
            let triangles = prim.mode() == gltf::mesh::Mode::Triangles;
            assert_eq!(
                m.topology == Topology::Triangles,
                triangles,
                "{what}: {src:?}"
            );
        }
    }
    assert!(
        skinned >= 20 && rigid >= 30,
        "{skinned} skinned, {rigid} rigid meshes"
    );
}

/// Each rigid mesh's joint carries its node's global matrix (f64 reference) at the rest pose and
/// through the first clip, so the mesh follows its node — including a mesh node below a skin
/// joint (Animation_Skin_04), two animated mesh nodes (BoxAnimated) and a cubic-spline rotation
/// (Animation_Node_05).
#[test]
fn rigid_meshes_follow_their_node() {
    for rel in [
        "AnimatedCube/AnimatedCube.gltf",
        "BoxAnimated/BoxAnimated.glb",
        "AssetGenerator/Animation_Skin/Animation_Skin_04.gltf",
        "AssetGenerator/Animation_Node/Animation_Node_05.gltf",
        "InterpolationTest/InterpolationTest.glb",
    ] {
        let l = common::load(&common::model(rel));
        let rigid: Vec<_> = l
            .character
            .meshes
            .iter()
            .filter(|m| m.skin.is_none())
            .map(|m| (m.source.unwrap().node, m.joint.unwrap() as usize))
            .collect();
        assert!(!rigid.is_empty(), "{rel}: no rigid mesh");
        let end = l.gltf.animations[0].end as f64;
        let mut inst = common::instance(&l.character, Some(0), SkinMethod::Lbs);
        for fr in [0.0, 0.2, 0.5, 0.9, 1.0] {
            let t = end * fr;
            common::pose_at(&mut inst, t as f32);
            let g = reference::globals(&l.doc, &reference::sample(&l.doc, &l.buffers, 0, t));
            for &(node, joint) in &rigid {
                let got = Mat4::from(inst.model_pose()[joint]).to_cols_array_2d();
                let e = &g[node];
                let scale = e.iter().flatten().fold(1.0f64, |m, &x| m.max(x.abs()));
                for c in 0..4 {
                    for r in 0..4 {
                        assert!(
                            (got[c][r] as f64 - e[c][r]).abs() <= 1e-5 * scale,
                            "{rel} t={t} node {node} joint {joint} [{c}][{r}]: {got:?} vs {e:?}"
                        );
                    }
                }
            }
        }
    }
}
