//! Files the Khronos glTF-Validator calls valid but gltf-json 1.4.1's validation refuses: each is
//! written here as a small file, must load, and (where it has a clip) play one frame.
//!
//! The cases are defined once, in [`CASES`]. The named tests load each from a `.gltf` beside a
//! `.bin`; `every_case_dumps_as_self_contained_files_that_load` writes each as a `.gltf` with
//! the buffer embedded as a base64 data URI and as a `.glb`, and loads those back. With
//! `SINEW_DUMP_VALID_CASES=<dir>` it writes them into `<dir>` and keeps them, for other loaders
//! (`scripts/check-threejs` runs three.js's GLTFLoader on them).

mod common;

use std::path::{Path, PathBuf};

use common::hostile::*;
use glam::{Quat, Vec3};
use serde_json::{Value, json};
use sinew_anim::{LocalPose, RotationMode};
use sinew_gltf::Model;

/// One valid case: the file stem, its glTF JSON (over [`base_bin`]; buffer 0 without a `uri`,
/// so the writer decides where the bytes live) and what must hold once it is loaded.
struct Case {
    name: &'static str,
    json: fn() -> Value,
    check: fn(&Model),
}

/// Every valid case, in the order of the list.
const CASES: [Case; 6] = [
    Case {
        name: "zeros",
        json: zeros_json,
        check: zeros_check,
    },
    Case {
        name: "texture",
        json: texture_json,
        check: texture_check,
    },
    Case {
        name: "scene",
        json: scene_json,
        check: scene_check,
    },
    Case {
        name: "pointer",
        json: pointer_json,
        check: pointer_check,
    },
    Case {
        name: "floats",
        json: floats_json,
        check: floats_check,
    },
    Case {
        name: "placeholder",
        json: placeholder_json,
        check: placeholder_check,
    },
];

fn case(name: &str) -> &'static Case {
    CASES.iter().find(|c| c.name == name).unwrap()
}

/// Accessor 7: three VEC3 zeros (no bufferView). Accessor 8: zeros with vertex 2 replaced by
/// the sparse value (1, 0, 0) read from the POSITION view at byte 12. Both are morph targets,
/// with the `min` / `max` the spec asks of POSITION accessors (three.js warns without them).
fn zeros_json() -> Value {
    let mut j = base_json(None);
    let acc = j["accessors"].as_array_mut().unwrap();
    acc.push(json!({"componentType": 5126, "count": 3, "type": "VEC3",
        "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}));
    acc.push(json!({"componentType": 5126, "count": 3, "type": "VEC3",
        "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 0.0],
        "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123, "byteOffset": 4},
                   "values": {"bufferView": 0, "byteOffset": 12}}}));
    j["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": 7}, {"POSITION": 8}]);
    j["meshes"][0]["weights"] = json!([0.5, 1.0]);
    j
}

fn zeros_check(m: &Model) {
    let t = &m.meshes[0].primitives[0].targets;
    assert_eq!(t[0].positions.as_deref(), Some(&[Vec3::ZERO; 3][..]));
    assert_eq!(
        t[1].positions.as_deref(),
        Some(&[Vec3::ZERO, Vec3::ZERO, Vec3::X][..])
    );
    assert_plays(m);
}

/// A material whose base colour texture has a sampler but no `source` image.
fn texture_json() -> Value {
    let mut j = base_json(None);
    j["samplers"] = json!([{}]);
    j["textures"] = json!([{"sampler": 0}]);
    j["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    j["meshes"][0]["primitives"][0]["material"] = json!(0);
    j
}

fn texture_check(m: &Model) {
    assert_eq!(m.meshes[0].primitives[0].positions.len(), 3);
    assert_plays(m);
}

/// The default scene (0) is `{}`, without `nodes`.
fn scene_json() -> Value {
    let mut j = base_json(None);
    j["scenes"] = json!([{}, {"nodes": [0, 2]}]);
    j["scene"] = json!(0);
    j
}

fn scene_check(m: &Model) {
    assert!(m.scene_roots.is_empty());
    assert_plays(m);
}

/// Channel 0 targets a KHR_animation_pointer path (no `node`); channel 1 is the base rotation.
fn pointer_json() -> Value {
    let mut j = base_json(None);
    j["extensionsUsed"] = json!(["KHR_animation_pointer"]);
    let ch = j["animations"][0]["channels"].as_array_mut().unwrap();
    ch.insert(
        0,
        json!({"sampler": 0, "target": {"path": "pointer",
            "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/1/rotation"}}}}),
    );
    j
}

fn pointer_check(m: &Model) {
    assert_eq!(m.animations[0].channels.len(), 1);
    assert_eq!(m.animations[0].channels[0].node, 1);
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("animation 0: channel 0: target has no node")),
        "{:?}",
        m.warnings
    );
    assert_plays(m);
}

/// Integers written as `1.0`: the scene index, a child, a count, a component type, a byte
/// offset, a channel's node and a byte length.
fn floats_json() -> Value {
    let mut j = base_json(None);
    j["scene"] = json!(0.0);
    j["nodes"][0]["children"] = json!([1.0]);
    j["accessors"][0]["count"] = json!(3.0);
    j["accessors"][0]["componentType"] = json!(5126.0);
    j["bufferViews"][1]["byteOffset"] = json!(36.0);
    j["animations"][0]["channels"][0]["target"]["node"] = json!(1.0);
    j["buffers"][0]["byteLength"] = json!(272.0);
    j
}

fn floats_check(m: &Model) {
    assert_eq!(m.nodes[1].parent, Some(0));
    assert_eq!(
        m.meshes[0].primitives[0].indices.as_deref(),
        Some(&[0, 1, 2][..])
    );
    assert_plays(m);
}

/// Buffer 1 (1 KiB, no `uri`) is referenced by nothing, so it is never read.
fn placeholder_json() -> Value {
    let mut j = base_json(None);
    j["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": 1024}));
    j
}

fn placeholder_check(m: &Model) {
    assert_eq!(m.meshes[0].primitives[0].positions.len(), 3);
    assert_plays(m);
}

/// Writes `j` + the base BIN as `name.gltf` / `name.bin` and loads it.
fn load_gltf(d: &Dir, name: &str, mut j: Value, bin: &[u8]) -> Model {
    j["buffers"][0]["uri"] = json!(format!("{name}.bin"));
    d.write(&format!("{name}.bin"), bin);
    let p = d.write(&format!("{name}.gltf"), &serde_json::to_vec(&j).unwrap());
    sinew_gltf::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Loads case `name` from a `.gltf` beside its `.bin` and runs its check; `tag` keeps the
/// temporary folders of tests running in parallel apart.
fn run_case(name: &str, tag: &str) -> Model {
    let c = case(name);
    let d = Dir::new(&format!("valid_{tag}_{name}"));
    let m = load_gltf(&d, c.name, (c.json)(), &base_bin());
    (c.check)(&m);
    m
}

/// Standard base64 with padding (RFC 4648 §4), for data URIs.
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                s.push(char::from(A[(n >> (18 - 6 * i) & 63) as usize]));
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Writes case `c` into `dir` as `<name>.gltf` (buffer 0 as a base64 data URI, so a loader
/// needs no other file) and `<name>.glb` (buffer 0 is the BIN chunk); returns both paths.
fn write_self_contained(dir: &Path, c: &Case) -> [PathBuf; 2] {
    let bin = base_bin();
    let mut j = (c.json)();
    let glb_path = dir.join(format!("{}.glb", c.name));
    std::fs::write(&glb_path, glb(&j, &bin)).unwrap();
    j["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64(&bin)
    ));
    let gltf_path = dir.join(format!("{}.gltf", c.name));
    std::fs::write(&gltf_path, serde_json::to_vec_pretty(&j).unwrap()).unwrap();
    [gltf_path, glb_path]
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
fn base64_matches_rfc_4648_vectors() {
    for (raw, enc) in [
        ("", ""),
        ("f", "Zg=="),
        ("fo", "Zm8="),
        ("foo", "Zm9v"),
        ("foob", "Zm9vYg=="),
        ("fooba", "Zm9vYmE="),
        ("foobar", "Zm9vYmFy"),
    ] {
        assert_eq!(base64(raw.as_bytes()), enc, "{raw:?}");
    }
}

#[test]
fn accessor_without_buffer_view_reads_zeros_and_sparse_over_zeros() {
    run_case("zeros", "one");
}

#[test]
fn texture_without_source_loads() {
    run_case("texture", "one");
}

#[test]
fn scene_without_nodes_loads() {
    run_case("scene", "one");
}

#[test]
fn channel_without_target_node_is_skipped_with_a_warning() {
    run_case("pointer", "one");
}

#[test]
fn integers_written_as_floats_load() {
    run_case("floats", "one");
}

#[test]
fn unused_placeholder_buffer_without_uri_is_never_read() {
    run_case("placeholder", "one");
}

#[test]
fn every_case_dumps_as_self_contained_files_that_load() {
    let tmp;
    let dir = match std::env::var_os("SINEW_DUMP_VALID_CASES") {
        Some(d) => {
            let d = PathBuf::from(d);
            std::fs::create_dir_all(&d).unwrap();
            d
        }
        None => {
            tmp = Dir::new("valid_dump");
            tmp.0.clone()
        }
    };
    for c in &CASES {
        let on_disk = run_case(c.name, "dump");
        for p in write_self_contained(&dir, c) {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let text = std::fs::read(&p).unwrap();
            // Self-contained: the only URI left is the data URI (the .gltf) or none (the .glb).
            let uris = String::from_utf8_lossy(&text).matches("\"uri\"").count();
            assert_eq!(uris, usize::from(name.ends_with(".gltf")), "{name}");
            let m = sinew_gltf::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            (c.check)(&m);
            assert_eq!(m.meshes, on_disk.meshes, "{name}");
            assert_eq!(m.animations, on_disk.animations, "{name}");
        }
    }
}

#[test]
fn each_valid_case_survives_one_frame_of_skinning() {
    // The fuzz entry point runs import → clips → palette → LBS and DQS on in-memory GLBs.
    for c in &CASES {
        let s = sinew_gltf::fuzz::import_one_frame(&glb(&(c.json)(), &base_bin()))
            .unwrap_or_else(|e| panic!("{}: {e}", c.name));
        assert_eq!(s.joints, 3, "{}", c.name);
        assert_eq!(s.skinned_vertices, 3, "{}", c.name);
        assert_eq!(s.clips, 1, "{}", c.name);
    }
}
