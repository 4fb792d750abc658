//! Files the Khronos glTF-Validator calls valid but gltf-json 1.4.1's validation refuses: each is
//! written here as a small file, must load, and (where it has a clip) play one frame.

mod common;

use common::hostile::*;
use glam::{Quat, Vec3};
use serde_json::{Value, json};
use sinew_anim::{LocalPose, RotationMode};
use sinew_gltf::{LoadOptions, Model};

/// Writes `j` + the base BIN as `name.gltf` / `name.bin` and loads it.
fn load_gltf(d: &Dir, name: &str, mut j: Value, bin: &[u8]) -> Model {
    j["buffers"][0]["uri"] = json!(format!("{name}.bin"));
    d.write(&format!("{name}.bin"), bin);
    let p = d.write(&format!("{name}.gltf"), &serde_json::to_vec(&j).unwrap());
    sinew_gltf::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Samples clip 0 at `t` and returns the local rotation of node `node`.
fn play(model: &Model, t: f32, node: usize) -> Quat {
    let anim = sinew_gltf::anim::to_anim(model).unwrap();
    let mut pose = LocalPose::rest(&anim.skeleton, anim.morph_count);
    sinew_anim::sample_uncached(
        &anim.clips[0],
        &anim.skeleton,
        t,
        RotationMode::Slerp,
        &mut pose,
    )
    .unwrap();
    pose.rotations[anim.node_to_joint[node] as usize]
}

/// The base clip turns node 1 from identity (t = 0) to 90 degrees about z (t = 1).
fn assert_plays(model: &Model) {
    let half = Quat::from_rotation_z(std::f32::consts::FRAC_PI_4);
    let q = play(model, 0.5, 1);
    assert!(q.dot(half).abs() > 1.0 - 1e-5, "{q:?} vs {half:?}");
}

#[test]
fn accessor_without_buffer_view_reads_zeros_and_sparse_over_zeros() {
    let d = Dir::new("valid_zeros");
    let mut j = base_json(None);
    // Accessor 7: three VEC3 zeros (no bufferView). Accessor 8: zeros with vertex 2 replaced
    // by the sparse value (1, 0, 0) read from the POSITION view at byte 12.
    let acc = j["accessors"].as_array_mut().unwrap();
    acc.push(json!({"componentType": 5126, "count": 3, "type": "VEC3"}));
    acc.push(json!({"componentType": 5126, "count": 3, "type": "VEC3",
        "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123, "byteOffset": 4},
                   "values": {"bufferView": 0, "byteOffset": 12}}}));
    j["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": 7}, {"POSITION": 8}]);
    j["meshes"][0]["weights"] = json!([0.5, 1.0]);
    let m = load_gltf(&d, "zeros", j, &base_bin());
    let t = &m.meshes[0].primitives[0].targets;
    assert_eq!(t[0].positions.as_deref(), Some(&[Vec3::ZERO; 3][..]));
    assert_eq!(
        t[1].positions.as_deref(),
        Some(&[Vec3::ZERO, Vec3::ZERO, Vec3::X][..])
    );
    assert_plays(&m);
}

#[test]
fn texture_without_source_loads() {
    let d = Dir::new("valid_texture");
    let mut j = base_json(None);
    j["samplers"] = json!([{}]);
    j["textures"] = json!([{"sampler": 0}]);
    j["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    j["meshes"][0]["primitives"][0]["material"] = json!(0);
    let m = load_gltf(&d, "texture", j, &base_bin());
    assert_eq!(m.meshes[0].primitives[0].positions.len(), 3);
    assert_plays(&m);
}

#[test]
fn scene_without_nodes_loads() {
    let d = Dir::new("valid_scene");
    let mut j = base_json(None);
    j["scenes"] = json!([{}, {"nodes": [0, 2]}]);
    j["scene"] = json!(0);
    let m = load_gltf(&d, "scene", j, &base_bin());
    assert!(m.scene_roots.is_empty());
    assert_plays(&m);
}

#[test]
fn channel_without_target_node_is_skipped_with_a_warning() {
    let d = Dir::new("valid_pointer");
    let mut j = base_json(None);
    j["extensionsUsed"] = json!(["KHR_animation_pointer"]);
    let ch = j["animations"][0]["channels"].as_array_mut().unwrap();
    ch.insert(
        0,
        json!({"sampler": 0, "target": {"path": "pointer",
            "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/1/rotation"}}}}),
    );
    let m = load_gltf(&d, "pointer", j, &base_bin());
    assert_eq!(m.animations[0].channels.len(), 1);
    assert_eq!(m.animations[0].channels[0].node, 1);
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("animation 0: channel 0: target has no node")),
        "{:?}",
        m.warnings
    );
    assert_plays(&m);
}

#[test]
fn integers_written_as_floats_load() {
    let d = Dir::new("valid_floats");
    let mut j = base_json(None);
    j["scene"] = json!(0.0);
    j["nodes"][0]["children"] = json!([1.0]);
    j["accessors"][0]["count"] = json!(3.0);
    j["accessors"][0]["componentType"] = json!(5126.0);
    j["bufferViews"][1]["byteOffset"] = json!(36.0);
    j["animations"][0]["channels"][0]["target"]["node"] = json!(1.0);
    j["buffers"][0]["byteLength"] = json!(272.0);
    let m = load_gltf(&d, "floats", j, &base_bin());
    assert_eq!(m.nodes[1].parent, Some(0));
    assert_eq!(
        m.meshes[0].primitives[0].indices.as_deref(),
        Some(&[0, 1, 2][..])
    );
    assert_plays(&m);
}

#[test]
fn unused_placeholder_buffer_without_uri_is_never_read() {
    let d = Dir::new("valid_placeholder");
    let mut j = base_json(None);
    j["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": 1024}));
    let m = load_gltf(&d, "placeholder", j, &base_bin());
    assert_plays(&m);
    // The same model as GLB: buffer 0 is the BIN chunk, buffer 1 still never read.
    let mut j = base_json(None);
    j["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": 1024}));
    let p = d.write("placeholder.glb", &glb(&j, &base_bin()));
    let g = sinew_gltf::load_with(&p, &LoadOptions::default()).unwrap();
    assert_eq!(g.meshes, m.meshes);
}

#[test]
fn each_valid_case_survives_one_frame_of_skinning() {
    // The fuzz entry point runs import → clips → palette → LBS and DQS on in-memory GLBs.
    let mut j = base_json(None);
    j["scenes"] = json!([{}]);
    j["accessors"][0]["count"] = json!(3.0);
    j["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": 8}));
    let s = sinew_gltf::fuzz::import_one_frame(&glb(&j, &base_bin())).unwrap();
    assert_eq!(s.joints, 3);
    assert_eq!(s.skinned_vertices, 3);
    assert_eq!(s.clips, 1);
}
