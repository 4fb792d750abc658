//! The hostile-input table of `docs/bad-input.md`, one test per row (same names). Each row
//! mutates the valid base model of `common::hostile` one way (or writes raw bytes) and checks
//! the documented outcome: an error of the stated kind whose message names the file, the
//! object and what is wrong; or the documented repair and its warning. Every load runs under
//! `catch_unwind`, so a panic fails the row instead of passing as an error.

mod common;

use common::hostile::*;
use serde_json::{Value, json};
use sinew_gltf::{ErrorKind, LoadOptions, Model};

/// A row that must fail with `kind` and a message containing `needle`.
macro_rules! err_row {
    ($name:ident, $kind:ident, $needle:expr, $edit:expr) => {
        #[test]
        fn $name() {
            let d = Dir::new(stringify!($name));
            gltf_case(&d, stringify!($name), $edit, ErrorKind::$kind, $needle);
        }
    };
}

/// Writes the edited base model and loads it; the load must succeed.
fn ok_case(name: &str, edit: impl FnOnce(&mut Value, &mut Vec<u8>)) -> Model {
    let d = Dir::new(name);
    let mut j = base_json(Some(&format!("{name}.bin")));
    let mut b = base_bin();
    edit(&mut j, &mut b);
    d.write(&format!("{name}.bin"), &b);
    let p = d.write(&format!("{name}.gltf"), &serde_json::to_vec(&j).unwrap());
    let r = std::panic::catch_unwind(|| sinew_gltf::load(&p))
        .unwrap_or_else(|_| panic!("{name}: loader panicked"));
    r.unwrap_or_else(|e| panic!("{name}: expected to load (with a repair), got {e}"))
}

fn assert_warned(m: &Model, needle: &str) {
    assert!(
        m.warnings.iter().any(|w| w.contains(needle)),
        "no warning mentions {needle:?}: {:?}",
        m.warnings
    );
}

/// Loads raw bytes written as `name` and checks the error.
fn bytes_case(name: &str, bytes: &[u8], kind: ErrorKind, needle: &str) {
    let d = Dir::new(name);
    let p = d.write(name, bytes);
    expect_err(&p, &LoadOptions::default(), kind, needle);
}

fn set_f32(b: &mut [u8], at: usize, v: &[f32]) {
    b[at..at + 4 * v.len()].copy_from_slice(&f32s(v));
}

/// A GLB from explicit chunks `(type, body)`; `pad` pads each body to 4 bytes.
fn glb_chunks(chunks: &[(&[u8; 4], Vec<u8>)], pad: bool) -> Vec<u8> {
    let mut body = Vec::new();
    for (kind, data) in chunks {
        let mut data = data.clone();
        if pad {
            while !data.len().is_multiple_of(4) {
                data.push(if kind == &b"JSON" { b' ' } else { 0 });
            }
        }
        body.extend((data.len() as u32).to_le_bytes());
        body.extend(*kind);
        body.extend(&data);
    }
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + body.len()) as u32).to_le_bytes());
    out.extend(body);
    out
}

fn json_bytes(j: &Value) -> Vec<u8> {
    serde_json::to_vec(j).unwrap()
}

// ---- Node hierarchy -------------------------------------------------------------------------

err_row!(
    node_loop,
    Invalid,
    "cycle",
    |j, _| j["nodes"][1]["children"] = json!([0])
);
err_row!(
    node_own_child,
    Invalid,
    "node 2: is its own child",
    |j, _| j["nodes"][2]["children"] = json!([2])
);
err_row!(node_two_parents, Invalid, "two parents", |j, _| j["nodes"]
    [2]["children"] =
    json!([1]));
err_row!(
    node_child_missing,
    Invalid,
    "child 9 does not exist",
    |j, _| j["nodes"][1]["children"] = json!([9])
);
err_row!(
    scene_non_root_node,
    Invalid,
    "node 1 is not a root node",
    |j, _| j["scenes"][0]["nodes"] = json!([0, 1])
);
err_row!(scene_missing, Invalid, "scene 3: does not exist", |j, _| {
    j["scene"] = json!(3)
});
err_row!(index_over_u32, Json, "larger than", |j, _| j["nodes"][2]
    ["mesh"] =
    json!(4_294_967_296u64));
err_row!(
    mesh_missing,
    Invalid,
    "mesh 5 does not exist",
    |j, _| j["nodes"][2]["mesh"] = json!(5)
);
err_row!(
    skin_missing,
    Invalid,
    "skin 4 does not exist",
    |j, _| j["nodes"][2]["skin"] = json!(4)
);
// gltf-json 1.4.1's own validation panics on this one (mesh.rs:151).
err_row!(
    position_accessor_missing,
    Invalid,
    "accessor 99: does not exist",
    |j, _| j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)
);
err_row!(
    buffer_view_missing,
    Invalid,
    "buffer view 42: does not exist",
    |j, _| j["accessors"][0]["bufferView"] = json!(42)
);
err_row!(
    buffer_missing,
    Invalid,
    "buffer 3 does not exist",
    |j, _| j["bufferViews"][0]["buffer"] = json!(3)
);

/// A chain of `n` nodes, node i the parent of node i + 1.
fn chain(n: usize) -> Vec<u8> {
    let nodes: Vec<Value> = (0..n)
        .map(|i| {
            if i + 1 < n {
                json!({"children": [i + 1]})
            } else {
                json!({})
            }
        })
        .collect();
    json_bytes(&json!({"asset": {"version": "2.0"}, "nodes": nodes}))
}

#[test]
fn deep_chain_200k() {
    // 200,000 nodes deep: an error from the depth cap, not a stack overflow.
    bytes_case(
        "deep_chain_200k.gltf",
        &chain(200_000),
        ErrorKind::Limit,
        "hierarchy limit is 4096",
    );
}

#[test]
fn deep_chain_at_the_cap_loads_and_converts() {
    let d = Dir::new("deep_chain_cap");
    let p = d.write("cap.gltf", &chain(4096));
    let m = sinew_gltf::load(&p).unwrap();
    assert_eq!(m.order.len(), 4096);
    assert_eq!(m.order[..3], [0, 1, 2]);
    let a = sinew_gltf::anim::to_anim(&m).unwrap();
    assert_eq!(a.skeleton.len(), 4096);
    let p = d.write("over.gltf", &chain(4097));
    expect_err(&p, &LoadOptions::default(), ErrorKind::Limit, "node 4096");
}

// ---- Skins ----------------------------------------------------------------------------------

err_row!(joint_out_of_range, Invalid, "uses joint 7", |_, b| b[45] =
    7);
err_row!(
    joint_listed_twice,
    Invalid,
    "node 0 is listed twice as a joint",
    |j, _| j["skins"][0]["joints"] = json!([0, 0])
);
err_row!(
    joint_node_missing,
    Invalid,
    "joint node 50 does not exist",
    |j, _| j["skins"][0]["joints"] = json!([0, 50])
);
err_row!(joints_without_weights, Invalid, "must pair up", |j, _| {
    j["meshes"][0]["primitives"][0]["attributes"]
        .as_object_mut()
        .unwrap()
        .remove("WEIGHTS_0");
});
err_row!(
    weight_negative,
    Invalid,
    "accessor 3: vertex 1 has weight -0.5",
    |_, b| set_f32(b, 76, &[-0.5])
);
err_row!(
    weight_nan,
    Invalid,
    "WEIGHTS element 1 component 1 is not finite",
    |_, b| set_f32(b, 76, &[f32::NAN])
);
err_row!(
    ibm_too_few,
    Invalid,
    "has 1 matrices for 2 joints",
    |j, _| j["accessors"][4]["count"] = json!(1)
);
// IBM 1 with a zero first column: affine, but singular.
err_row!(
    ibm_singular,
    Invalid,
    "inverse bind matrix 1 (accessor 4) is singular",
    |_, b| { b[168..180].fill(0) }
);
err_row!(ibm_not_affine, Invalid, "not affine", |_, b| set_f32(
    b,
    168 + 12,
    &[1.0]
));
err_row!(
    ibm_wrong_component_type,
    Invalid,
    "inverseBindMatrices does not allow componentType U8",
    |j, _| j["accessors"][4]["componentType"] = json!(5121)
);
err_row!(
    skin_skeleton_missing,
    Invalid,
    "skeleton node 77 does not exist",
    |j, _| j["skins"][0]["skeleton"] = json!(77)
);

#[test]
fn weights_all_zero() {
    let m = ok_case("weights_all_zero", |_, b| set_f32(b, 56, &[0.0; 4]));
    let p = &m.meshes[0].primitives[0];
    assert_eq!(&p.joints[..4], &[0, 0, 0, 0]);
    assert_eq!(&p.weights[..4], &[1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn weights_not_normalised() {
    let m = ok_case("weights_not_normalised", |_, b| {
        set_f32(b, 56, &[0.25, 0.25])
    });
    assert_eq!(
        &m.meshes[0].primitives[0].weights[..4],
        &[0.5, 0.5, 0.0, 0.0]
    );
}

#[test]
fn skin_skeleton_invalid() {
    // Node 1 is a child of joint 0, so it cannot be the skeleton root of joint 0.
    let m = ok_case("skin_skeleton_invalid", |j, _| {
        j["skins"][0]["skeleton"] = json!(1)
    });
    assert_warned(&m, "SKIN_SKELETON_INVALID");
    assert_eq!(m.skins[0].skeleton, None);
    // A valid skeleton is kept.
    let m = ok_case("skin_skeleton_valid", |j, _| {
        j["skins"][0]["skeleton"] = json!(0)
    });
    assert_eq!(m.skins[0].skeleton, Some(0));
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

#[test]
fn skin_no_common_root() {
    let m = ok_case("skin_no_common_root", |j, _| {
        j["skins"][0]["joints"] = json!([1, 2])
    });
    assert_warned(
        &m,
        "skin 0: joints hang from 2 different roots [0, 2] (SKIN_NO_COMMON_ROOT)",
    );
}

// ---- Accessors and buffer views -------------------------------------------------------------

err_row!(
    accessor_count_overflow,
    Limit,
    "accessor 0: count 4611686018427387904",
    |j, _| j["accessors"][0]["count"] = json!(1u64 << 62)
);
err_row!(
    accessor_count_zero,
    Invalid,
    "accessor 1: count is 0",
    |j, _| j["accessors"][1]["count"] = json!(0)
);
err_row!(
    accessor_offset_past_end,
    Invalid,
    "exceeds buffer view 0 length 36",
    |j, _| j["accessors"][0]["byteOffset"] = json!(1000)
);
err_row!(
    buffer_view_too_long,
    Invalid,
    "buffer view 6: offset 240 + length 64 exceeds buffer 0 byteLength 272",
    |j, _| j["bufferViews"][6]["byteLength"] = json!(64)
);
err_row!(
    buffer_view_offset_overflow,
    Invalid,
    "buffer view 0",
    |j, _| j["bufferViews"][0]["byteOffset"] = json!(u64::MAX - 8)
);
err_row!(
    stride_smaller_than_element,
    Invalid,
    "byteStride 8 is smaller than the element size 12",
    |j, _| j["bufferViews"][0]["byteStride"] = json!(8)
);
err_row!(
    stride_not_multiple_of_4,
    Invalid,
    "byteStride 14 is not a multiple of 4",
    |j, _| j["bufferViews"][0]["byteStride"] = json!(14)
);
err_row!(
    stride_too_large,
    Invalid,
    "byteStride 256",
    |j, _| j["bufferViews"][0]["byteStride"] = json!(256)
);
err_row!(
    sparse_huge_without_view,
    Limit,
    "count 1099511627776",
    |j, _| {
        j["accessors"][0] = json!({"componentType": 5126, "count": 1u64 << 40, "type": "VEC3",
            "sparse": {"count": 1u64 << 40, "indices": {"bufferView": 1, "componentType": 5123},
                       "values": {"bufferView": 0}}});
    }
);
// View 1 read as bytes is [0, 0, 1, 0, 2, 0]: sparse indices 0, 0.
err_row!(
    sparse_indices_not_increasing,
    Invalid,
    "sparse indices not strictly increasing at 1",
    |j, _| {
        j["accessors"][0]["sparse"] = json!({"count": 2, "indices": {"bufferView": 1, "componentType": 5121},
            "values": {"bufferView": 0}});
    }
);
// The u16 at byte 14 of the positions is 0x3F80 = 16256.
err_row!(
    sparse_index_out_of_range,
    Invalid,
    "sparse index 0 = 16256 out of range",
    |j, _| {
        j["accessors"][0]["sparse"] = json!({"count": 1, "indices": {"bufferView": 0, "componentType": 5123, "byteOffset": 14},
            "values": {"bufferView": 0}});
    }
);
err_row!(
    sparse_count_over_count,
    Invalid,
    "sparse count 4 must be in 1..=3",
    |j, _| {
        j["accessors"][0]["sparse"] = json!({"count": 4, "indices": {"bufferView": 1, "componentType": 5123},
            "values": {"bufferView": 0}});
    }
);
err_row!(
    sparse_indices_float,
    Invalid,
    "sparse indices componentType invalid",
    |j, _| {
        j["accessors"][0]["sparse"] = json!({"count": 1, "indices": {"bufferView": 1, "componentType": 5126},
            "values": {"bufferView": 0}});
    }
);
err_row!(
    index_out_of_range,
    Invalid,
    "index 0 = 9 out of range (vertex count 3)",
    |_, b| b[36..38].copy_from_slice(&9u16.to_le_bytes())
);
err_row!(
    position_nan,
    Invalid,
    "POSITION element 0 component 1 is not finite",
    |_, b| set_f32(b, 4, &[f32::NAN])
);
err_row!(
    position_infinite,
    Invalid,
    "POSITION element 2 component 0 is not finite",
    |_, b| set_f32(b, 24, &[f32::INFINITY])
);
err_row!(
    position_wrong_component_type,
    Invalid,
    "POSITION does not allow componentType U8",
    |j, _| j["accessors"][0]["componentType"] = json!(5121)
);
err_row!(
    accessor_type_invalid,
    Invalid,
    "accessor 0: invalid type or componentType",
    |j, _| j["accessors"][0]["type"] = json!("VEC7")
);
err_row!(
    byte_offset_without_view,
    Invalid,
    "byteOffset without a bufferView",
    |j, _| j["accessors"][0] =
        json!({"componentType": 5126, "count": 3, "type": "VEC3", "byteOffset": 4})
);
err_row!(
    attribute_counts_differ,
    Invalid,
    "JOINTS count 2 differs from POSITION count 3",
    |j, _| j["accessors"][2]["count"] = json!(2)
);

#[test]
fn decoded_bytes_budget() {
    let d = Dir::new("decoded_bytes_budget");
    d.write("m.bin", &base_bin());
    let p = d.write("m.gltf", &json_bytes(&base_json(Some("m.bin"))));
    let tight = LoadOptions {
        max_decoded_bytes: 40,
        ..LoadOptions::default()
    };
    expect_err(
        &p,
        &tight,
        ErrorKind::Limit,
        "over the budget of 40 decoded bytes",
    );
}

// ---- Animations -----------------------------------------------------------------------------

err_row!(
    times_not_increasing,
    Invalid,
    "key times not strictly increasing at key 1 (1 then 1)",
    |_, b| set_f32(b, 232, &[1.0])
);
err_row!(
    times_decreasing,
    Invalid,
    "key times not strictly increasing at key 1 (2 then 1)",
    |_, b| set_f32(b, 232, &[2.0])
);
err_row!(
    times_nan,
    Invalid,
    "animation input element 1 component 0 is not finite",
    |_, b| set_f32(b, 236, &[f32::NAN])
);
err_row!(
    times_empty,
    Invalid,
    "accessor 5: count is 0",
    |j, _| j["accessors"][5]["count"] = json!(0)
);
err_row!(
    cubicspline_count,
    Invalid,
    "expected 2 keys x 3 x 4 = 24",
    |j, _| j["animations"][0]["samplers"][0]["interpolation"] = json!("CUBICSPLINE")
);
err_row!(
    output_count_mismatch,
    Invalid,
    "animation 0: sampler 0: output accessor 6 has 4 values",
    |j, _| j["accessors"][6]["count"] = json!(1)
);
err_row!(
    rotation_wrong_component_type,
    Invalid,
    "rotation output does not allow componentType U32",
    |j, _| j["accessors"][6]["componentType"] = json!(5125)
);
err_row!(
    rotation_key_zero,
    Invalid,
    "rotation key 0 is a zero quaternion",
    |_, b| set_f32(b, 240, &[0.0; 4])
);
err_row!(
    channel_node_missing,
    Invalid,
    "animation 0: channel 0: target node 9 does not exist",
    |j, _| j["animations"][0]["channels"][0]["target"]["node"] = json!(9)
);
err_row!(
    channel_sampler_missing,
    Invalid,
    "channel 0: sampler 7 does not exist",
    |j, _| j["animations"][0]["channels"][0]["sampler"] = json!(7)
);
err_row!(
    weights_channel_without_morphs,
    Invalid,
    "animates weights of node 1, which has no morph targets",
    |j, _| j["animations"][0]["channels"][0]["target"]["path"] = json!("weights")
);
err_row!(
    interpolation_invalid,
    Invalid,
    "sampler 0: invalid interpolation",
    |j, _| j["animations"][0]["samplers"][0]["interpolation"] = json!("QUADRATIC")
);

#[test]
fn rotation_key_non_unit() {
    let m = ok_case("rotation_key_non_unit", |_, b| {
        set_f32(b, 240, &[0.0, 0.0, 0.0, 2.0])
    });
    assert_warned(
        &m,
        "rotation key 0 has length 2 (ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION)",
    );
    assert_eq!(
        &m.animations[0].channels[0].values[..4],
        &[0.0, 0.0, 0.0, 1.0]
    );
}

#[test]
fn scale_keys_zero() {
    // Zero scale is valid (it hides a part): the clip plays and a frame stays finite.
    let mut j = base_json(None);
    j["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"componentType": 5126, "count": 2, "type": "VEC3"}));
    j["animations"][0]["samplers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"input": 5, "output": 7}));
    j["animations"][0]["channels"]
        .as_array_mut()
        .unwrap()
        .push(json!({"sampler": 1, "target": {"node": 1, "path": "scale"}}));
    let s = sinew_gltf::fuzz::import_one_frame(&glb(&j, &base_bin())).unwrap();
    assert_eq!(s.skinned_vertices, 3);
}

#[test]
fn sampler_view_with_byte_stride() {
    // A byteStride on the key-times view is not allowed; the keys are still read with it.
    let m = ok_case("sampler_view_with_byte_stride", |j, _| {
        j["bufferViews"][5]["byteStride"] = json!(4)
    });
    assert_warned(
        &m,
        "accessor 5: its buffer view has byteStride 4 where none is allowed (ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE)",
    );
    assert_eq!(m.animations[0].channels[0].times, [0.0, 1.0]);
}

// ---- Morph targets --------------------------------------------------------------------------

err_row!(
    morph_target_count_mismatch,
    Invalid,
    "mesh 0: primitive 1 has 0 morph targets, primitive 0 has 1",
    |j, _| {
        let mut p0 = j["meshes"][0]["primitives"][0].clone();
        let p1 = p0.clone();
        p0["targets"] = json!([{"POSITION": 0}]);
        j["meshes"][0]["primitives"] = json!([p0, p1]);
    }
);
err_row!(
    morph_target_vertex_count,
    Invalid,
    "morph target count 2 differs from POSITION count 3",
    |j, _| {
        j["accessors"]
            .as_array_mut()
            .unwrap()
            .push(json!({"componentType": 5126, "count": 2, "type": "VEC3"}));
        j["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": 7}]);
    }
);
err_row!(
    mesh_weights_length,
    Invalid,
    "mesh 0: 1 default weights for 0 morph targets",
    |j, _| j["meshes"][0]["weights"] = json!([1.0])
);
err_row!(
    node_weights_length,
    Invalid,
    "node 2: 2 morph weights for mesh 0 with 0 targets",
    |j, _| j["nodes"][2]["weights"] = json!([1.0, 0.5])
);

// ---- Node transforms ------------------------------------------------------------------------

err_row!(node_matrix_shear, Invalid, "NODE_MATRIX_NON_TRS", |j, _| {
    j["nodes"][1]["matrix"] = json!([
        1.0, 0.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0
    ])
});
err_row!(
    node_matrix_projection,
    Invalid,
    "NODE_MATRIX_NON_TRS",
    |j, _| {
        j["nodes"][1].as_object_mut().unwrap().remove("translation");
        j["nodes"][1]["matrix"] = json!([
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0
        ]);
    }
);
err_row!(
    node_rotation_zero,
    Invalid,
    "node 1: rotation is a zero quaternion",
    |j, _| j["nodes"][1]["rotation"] = json!([0.0, 0.0, 0.0, 0.0])
);
err_row!(
    node_translation_overflow,
    Invalid,
    "node 1: translation, rotation or scale is not finite",
    |j, _| j["nodes"][1]["translation"] = json!([1e39, 0.0, 0.0])
);

#[test]
fn node_rotation_non_unit() {
    let m = ok_case("node_rotation_non_unit", |j, _| {
        j["nodes"][0]["rotation"] = json!([0.0, 0.0, 0.0, 3.0])
    });
    assert_warned(&m, "node 0: rotation has length 3 (ROTATION_NON_UNIT)");
    assert_eq!(m.nodes[0].rotation, glam::Quat::IDENTITY);
}

#[test]
fn node_matrix_and_trs() {
    let m = ok_case("node_matrix_and_trs", |j, _| {
        j["nodes"][1]["matrix"] = json!([
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0
        ]);
    });
    assert_warned(&m, "NODE_MATRIX_TRS");
    assert_eq!(m.nodes[1].translation, glam::Vec3::new(0.0, 2.0, 0.0));
}

// ---- URIs and buffer files ------------------------------------------------------------------

err_row!(
    uri_bad_base64,
    Uri,
    "base64",
    |j, _| j["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@@")
);
err_row!(uri_percent_ff, Uri, "malformed URI \"%FF.bin\"", |j, _| j
    ["buffers"][0]["uri"] =
    json!("%FF.bin"));
err_row!(
    uri_percent_truncated,
    Uri,
    "malformed URI",
    |j, _| j["buffers"][0]["uri"] = json!("m%2")
);
err_row!(
    uri_dot_dot,
    Uri,
    "escapes the model's folder",
    |j, _| j["buffers"][0]["uri"] = json!("../escape.bin")
);
err_row!(
    uri_encoded_dot_dot,
    Uri,
    "escapes the model's folder",
    |j, _| j["buffers"][0]["uri"] = json!("sub/%2e%2e/%2E%2E/escape.bin")
);
err_row!(uri_absolute, Uri, "is absolute or has a scheme", |j, _| j
    ["buffers"][0]["uri"] =
    json!("/etc/passwd"));
err_row!(
    uri_file_scheme,
    Uri,
    "is absolute or has a scheme",
    |j, _| j["buffers"][0]["uri"] = json!("file:///etc/passwd")
);
err_row!(uri_dev_zero, Uri, "is absolute or has a scheme", |j, _| j
    ["buffers"][0]["uri"] =
    json!("/dev/zero"));
err_row!(uri_nul, Uri, "NUL byte", |j, _| j["buffers"][0]["uri"] =
    json!("m%00.bin"));
err_row!(
    uri_directory,
    Uri,
    "is not a regular file",
    |j, _| j["buffers"][0]["uri"] = json!("sub")
);
err_row!(
    uri_missing_file,
    Io,
    "buffer 0: cannot read",
    |j, _| j["buffers"][0]["uri"] = json!("sub/nothere.bin")
);
err_row!(
    buffer_file_shorter,
    Invalid,
    "buffer 0: byteLength 272 exceeds the 200 bytes of data",
    |_, b| b.truncate(200)
);
err_row!(
    buffer_used_without_uri,
    Invalid,
    "buffer 0: is used but has no uri",
    |j, _| {
        j["buffers"][0].as_object_mut().unwrap().remove("uri");
    }
);

#[cfg(unix)]
#[test]
fn uri_link_to_dev_zero() {
    // A link inside the folder that points at a device outside it.
    let d = Dir::new("uri_link_to_dev_zero");
    std::os::unix::fs::symlink("/dev/zero", d.0.join("zero.bin")).unwrap();
    let p = d.write("m.gltf", &json_bytes(&base_json(Some("zero.bin"))));
    expect_err(
        &p,
        &LoadOptions::default(),
        ErrorKind::Uri,
        "outside the model's folder",
    );
}

#[test]
fn buffer_file_longer() {
    // Only byteLength bytes are read; the rest of the file is never loaded.
    let m = ok_case("buffer_file_longer", |_, b| b.extend([0xAB; 1000]));
    assert_eq!(m.meshes[0].primitives[0].positions.len(), 3);
}

#[test]
fn external_uri_from_memory() {
    let j = base_json(Some("m.bin"));
    let e = sinew_gltf::from_slice(&json_bytes(&j), None, "mem.gltf", &LoadOptions::default())
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::Uri);
    assert!(e.to_string().contains("loaded from memory"), "{e}");
}

// ---- GLB container and JSON text ------------------------------------------------------------

fn base_glb() -> Vec<u8> {
    glb(&base_json(None), &base_bin())
}

#[test]
fn glb_length_too_long() {
    let mut g = base_glb();
    let n = g.len() as u32 + 100;
    g[8..12].copy_from_slice(&n.to_le_bytes());
    bytes_case(
        "glb_length_too_long.glb",
        &g,
        ErrorKind::Container,
        "exceeds the file's",
    );
}

#[test]
fn glb_length_too_short() {
    let mut g = base_glb();
    let n = g.len() as u32 - 8;
    g[8..12].copy_from_slice(&n.to_le_bytes());
    bytes_case(
        "glb_length_too_short.glb",
        &g,
        ErrorKind::Container,
        "glb chunk 1",
    );
}

#[test]
fn glb_trailing_bytes() {
    let mut g = base_glb();
    g.extend([0u8; 16]);
    let d = Dir::new("glb_trailing_bytes");
    let m = sinew_gltf::load(d.write("t.glb", &g)).unwrap();
    assert_warned(&m, "trailing bytes ignored");
}

#[test]
fn glb_second_bin_chunk() {
    let j = json_bytes(&base_json(None));
    let g = glb_chunks(
        &[(b"JSON", j), (b"BIN\0", base_bin()), (b"BIN\0", base_bin())],
        true,
    );
    bytes_case(
        "glb_second_bin_chunk.glb",
        &g,
        ErrorKind::Container,
        "glb chunk 2: BIN chunk is not the second chunk",
    );
}

#[test]
fn glb_second_json_chunk() {
    let j = json_bytes(&base_json(None));
    let g = glb_chunks(
        &[(b"JSON", j.clone()), (b"BIN\0", base_bin()), (b"JSON", j)],
        true,
    );
    bytes_case(
        "glb_second_json_chunk.glb",
        &g,
        ErrorKind::Container,
        "a second JSON chunk",
    );
}

#[test]
fn glb_first_chunk_not_json() {
    let g = glb_chunks(&[(b"BIN\0", base_bin())], true);
    bytes_case(
        "glb_first_chunk_not_json.glb",
        &g,
        ErrorKind::Container,
        "expected JSON",
    );
}

#[test]
fn glb_chunk_length_unaligned() {
    // A JSON chunk of unpadded length: read as declared, with the validator's code as warning.
    let mut j = json_bytes(&base_json(None));
    while j.len() % 4 != 1 {
        j.push(b' ');
    }
    let g = glb_chunks(&[(b"JSON", j.clone()), (b"BIN\0", base_bin())], false);
    // Without padding the BIN chunk header would sit at an unaligned offset: pad after JSON.
    let mut fixed = g[..12].to_vec();
    fixed.extend((j.len() as u32).to_le_bytes());
    fixed.extend(b"JSON");
    fixed.extend(&j);
    fixed.extend([0u8; 3]);
    fixed.extend(272u32.to_le_bytes());
    fixed.extend(b"BIN\0");
    fixed.extend(base_bin());
    let n = fixed.len() as u32;
    fixed[8..12].copy_from_slice(&n.to_le_bytes());
    let d = Dir::new("glb_chunk_length_unaligned");
    let m = sinew_gltf::load(d.write("u.glb", &fixed)).unwrap();
    assert_warned(&m, "GLB_CHUNK_LENGTH_UNALIGNED");
}

#[test]
fn glb_chunk_too_big() {
    let mut g = base_glb();
    g[12..16].copy_from_slice(&100_000u32.to_le_bytes());
    bytes_case(
        "glb_chunk_too_big.glb",
        &g,
        ErrorKind::Container,
        "glb chunk 0: chunk length 100000",
    );
}

#[test]
fn glb_bin_shorter_than_buffer() {
    let j = json_bytes(&base_json(None));
    let g = glb_chunks(
        &[(b"JSON", j), (b"BIN\0", base_bin()[..200].to_vec())],
        true,
    );
    bytes_case(
        "glb_bin_shorter_than_buffer.glb",
        &g,
        ErrorKind::Invalid,
        "byteLength 272 exceeds the 200 bytes",
    );
}

#[test]
fn glb_version_1() {
    let mut g = base_glb();
    g[4] = 1;
    bytes_case("glb_version_1.glb", &g, ErrorKind::Container, "version 1");
}

#[test]
fn glb_header_truncated() {
    bytes_case(
        "glb_header_truncated.glb",
        b"glTF\x02\0",
        ErrorKind::Container,
        "12-byte header",
    );
}

#[test]
fn glb_without_json_chunk() {
    bytes_case(
        "glb_without_json_chunk.glb",
        b"glTF\x02\0\0\0\x0c\0\0\0",
        ErrorKind::Container,
        "no JSON chunk",
    );
}

#[test]
fn glb_chunk_header_truncated() {
    let mut g = b"glTF\x02\0\0\0\x10\0\0\0".to_vec();
    g.extend([0u8; 4]);
    bytes_case(
        "glb_chunk_header_truncated.glb",
        &g,
        ErrorKind::Container,
        "chunk header at byte 12",
    );
}

#[test]
fn empty_file() {
    bytes_case("empty_file.gltf", b"", ErrorKind::Json, "the file is empty");
}

#[test]
fn json_garbage() {
    bytes_case(
        "json_garbage.gltf",
        b"{ this is not json",
        ErrorKind::Json,
        "json",
    );
}

#[test]
fn json_root_not_object() {
    bytes_case(
        "json_root_not_object.gltf",
        b"[1, 2, 3]",
        ErrorKind::Json,
        "not a JSON object",
    );
}

#[test]
fn json_nested_too_deep() {
    let mut t = br#"{"asset":{"version":"2.0"},"extras":"#.to_vec();
    t.extend(std::iter::repeat_n(b'[', 100_000));
    t.extend(std::iter::repeat_n(b']', 100_000));
    t.push(b'}');
    bytes_case(
        "json_nested_too_deep.gltf",
        &t,
        ErrorKind::Json,
        "recursion limit",
    );
}

#[test]
fn json_missing_asset() {
    bytes_case("json_missing_asset.gltf", b"{}", ErrorKind::Json, "asset");
}

#[test]
fn file_over_limit() {
    let d = Dir::new("file_over_limit");
    let p = d.write("big.glb", &base_glb());
    let o = LoadOptions {
        max_file_bytes: 100,
        ..LoadOptions::default()
    };
    expect_err(&p, &o, ErrorKind::Limit, "over the limit of 100");
}

err_row!(
    required_extension_unsupported,
    Unsupported,
    "KHR_draco_mesh_compression is not supported",
    |j, _| {
        j["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
        j["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    }
);
