//! glTF default morph weights (a node's `weights`, else its mesh's) are what a character shows at
//! the rest pose and under clips that do not animate those weights, and a clip that animates one
//! node's weights leaves the others at their defaults — compared with the f64 reference of
//! `common::reference` and with the weights themselves.
#![cfg(feature = "gltf")]

mod common;

use common::{Loaded, reference};
use sinew_character::CharacterModel;
use sinew_deform::skin::SkinMethod;
use sinew_gltf::LoadOptions;

/// Standard base64 with padding (for the test model's data URI).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = ((c[0] as u32) << 16)
            | ((*c.get(1).unwrap_or(&0) as u32) << 8)
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// A triangle with one morph target (mesh default weight 0.25), instanced by node 0 ("A", its
/// own `weights` [0.75], child of node 2 "C") and node 1 ("B", mesh defaults). Clip 0 "turn"
/// rotates C (no weights); clip 1 "blink" animates A's weight from 0 to 1 over one second.
fn two_morphed_nodes() -> Vec<u8> {
    let mut bin: Vec<f32> = Vec::new();
    bin.extend([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]); // positions, offset 0
    bin.extend([0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0]); // target deltas, offset 36
    bin.extend([0.0, 1.0]); // key times, offset 72
    let q = glam::Quat::from_rotation_z(0.5);
    bin.extend([0.0, 0.0, 0.0, 1.0, q.x, q.y, q.z, q.w]); // rotations, offset 80
    bin.extend([0.0, 1.0]); // weights, offset 112
    let bytes: Vec<u8> = bin.iter().flat_map(|f| f.to_le_bytes()).collect();
    assert_eq!(bytes.len(), 120);
    gltf_json(&base64(&bytes)).into_bytes()
}

/// The test model's JSON, its buffer given as base64 `data`.
fn gltf_json(data: &str) -> String {
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [2, 1]}}],
  "nodes": [
    {{"name": "A", "mesh": 0, "weights": [0.75]}},
    {{"name": "B", "mesh": 0, "translation": [2.0, 0.0, 0.0]}},
    {{"name": "C", "children": [0], "translation": [0.0, 1.0, 0.0]}}
  ],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "targets": [{{"POSITION": 1}}]}}], "weights": [0.25]}}],
  "animations": [
    {{"name": "turn", "samplers": [{{"input": 2, "output": 3, "interpolation": "LINEAR"}}], "channels": [{{"sampler": 0, "target": {{"node": 2, "path": "rotation"}}}}]}},
    {{"name": "blink", "samplers": [{{"input": 2, "output": 4, "interpolation": "LINEAR"}}], "channels": [{{"sampler": 0, "target": {{"node": 0, "path": "weights"}}}}]}}
  ],
  "accessors": [
    {{"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}},
    {{"bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 1.0], "max": [0.0, 0.0, 2.0]}},
    {{"bufferView": 0, "byteOffset": 72, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]}},
    {{"bufferView": 0, "byteOffset": 80, "componentType": 5126, "count": 2, "type": "VEC4"}},
    {{"bufferView": 0, "byteOffset": 112, "componentType": 5126, "count": 2, "type": "SCALAR"}}
  ],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 120}}],
  "buffers": [{{"byteLength": 120, "uri": "data:application/octet-stream;base64,{data}"}}]
}}"#
    )
}

fn load_synthetic() -> Loaded {
    let bytes = two_morphed_nodes();
    let gltf = sinew_gltf::from_slice(
        &bytes,
        None,
        "two_morphed_nodes.gltf",
        &LoadOptions::default(),
    )
    .unwrap();
    let character = CharacterModel::from_gltf(&gltf, "two_morphed_nodes").unwrap();
    let (doc, buffers, _) = gltf::import_slice(&bytes).unwrap();
    Loaded {
        gltf,
        character,
        doc,
        buffers,
    }
}

/// The character morph weight slot of the mesh instanced by `node`.
fn slot(l: &Loaded, node: usize) -> usize {
    let m = l
        .character
        .meshes
        .iter()
        .find(|m| m.source.is_some_and(|s| s.node == node))
        .unwrap();
    assert!(m.morph.is_some());
    m.morph_offset
}

#[test]
fn defaults_hold_at_rest_and_under_clips_that_do_not_animate_them() {
    let l = load_synthetic();
    let (a, b) = (slot(&l, 0), slot(&l, 1));
    assert_ne!(a, b, "each morphed node has its own weight slots");
    assert_eq!(l.character.rest_morph_weights[a], 0.75);
    assert_eq!(l.character.rest_morph_weights[b], 0.25);

    // Rest pose.
    let mut inst = common::instance(&l.character, None, SkinMethod::Lbs);
    inst.evaluate();
    inst.deform().unwrap();
    assert_eq!(inst.pose().morph_weights[a], 0.75);
    assert_eq!(inst.pose().morph_weights[b], 0.25);
    let n = common::check_against_reference("rest", &l, &inst, &reference::rest(&l.doc));
    assert_eq!(n, 2);
    // Hand-computed: A's vertex 2 is (0, 1, 0) + 0.75 (0, 0, 2), then C's translation (0, 1, 0).
    let m_a = inst
        .meshes()
        .iter()
        .find(|m| m.mesh.source.unwrap().node == 0)
        .unwrap();
    assert!((m_a.streams.positions[2] - glam::Vec3::new(0.0, 2.0, 1.5)).length() < 1e-6);

    // "turn" rotates C and animates no weights: both nodes keep their defaults.
    let mut turn = common::instance(&l.character, Some(0), SkinMethod::Lbs);
    for t in [0.0f32, 0.3, 0.5, 1.0] {
        common::pose_at(&mut turn, t);
        assert_eq!(turn.pose().morph_weights[a], 0.75, "turn t={t}");
        assert_eq!(turn.pose().morph_weights[b], 0.25, "turn t={t}");
        let pose = reference::sample(&l.doc, &l.buffers, 0, t as f64);
        common::check_against_reference(&format!("turn t={t}"), &l, &turn, &pose);
    }

    // "blink" animates A's weight only: B keeps its mesh default.
    let mut blink = common::instance(&l.character, Some(1), SkinMethod::Lbs);
    for t in [0.0f32, 0.3, 0.5, 1.0] {
        common::pose_at(&mut blink, t);
        assert!(
            (blink.pose().morph_weights[a] - t).abs() < 1e-6,
            "blink t={t}"
        );
        assert_eq!(blink.pose().morph_weights[b], 0.25, "blink t={t}");
        let pose = reference::sample(&l.doc, &l.buffers, 1, t as f64);
        common::check_against_reference(&format!("blink t={t}"), &l, &blink, &pose);
    }
}

/// SimpleMorph (mesh weights [0.5, 0.5], a clip that animates them) and MorphPrimitivesTest
/// (mesh weights [0.5], two primitives sharing them, no clip): the rest pose shows the defaults.
#[test]
fn sample_models_rest_at_their_default_weights() {
    for (rel, defaults) in [
        ("SimpleMorph/SimpleMorph.gltf", &[0.5f32, 0.5][..]),
        ("MorphPrimitivesTest/MorphPrimitivesTest.gltf", &[0.5][..]),
    ] {
        let l = common::load(&common::model(rel));
        let mut inst = common::instance(&l.character, None, SkinMethod::Lbs);
        inst.evaluate();
        inst.deform().unwrap();
        for m in inst.meshes() {
            let first = m.mesh.morph_offset;
            assert_eq!(
                &inst.pose().morph_weights[first..first + defaults.len()],
                defaults,
                "{rel} {}",
                m.mesh.name
            );
        }
        let n = common::check_against_reference(rel, &l, &inst, &reference::rest(&l.doc));
        assert_eq!(n, l.gltf.meshes[0].primitives.len(), "{rel}");
    }
}
