//! Corrupted files made here: each must give a named error (file, glTF object, index) and never
//! panic. A valid base model (a skinned triangle with a rotation clip) is mutated one way each.

mod common;

use common::hostile::*;
use serde_json::json;
use sinew_gltf::{ErrorKind, LoadOptions};

#[test]
fn base_model_is_valid() {
    let d = Dir::new("base");
    d.write("m.bin", &base_bin());
    let p = d.write(
        "m.gltf",
        &serde_json::to_vec(&base_json(Some("m.bin"))).unwrap(),
    );
    let m = sinew_gltf::load(&p).unwrap();
    assert_eq!(m.skins[0].joints, vec![0, 1]);
    assert_eq!(m.animations[0].channels.len(), 1);
    let p = d.write("m.glb", &glb(&base_json(None), &base_bin()));
    let g = sinew_gltf::load(&p).unwrap();
    assert_eq!(g.meshes, m.meshes);
    assert_eq!(g.animations, m.animations);
}

#[test]
fn corrupted_containers() {
    let d = Dir::new("glb");
    let good = glb(&base_json(None), &base_bin());
    let o = LoadOptions::default();
    // 1. Truncated GLB.
    let p = d.write("truncated.glb", &good[..good.len() / 2]);
    expect_err(&p, &o, ErrorKind::Container, "glb header");
    // 2. JSON chunk length runs past the end.
    let mut bad = good.clone();
    bad[12..16].copy_from_slice(&100_000u32.to_le_bytes());
    let p = d.write("chunk_length.glb", &bad);
    expect_err(&p, &o, ErrorKind::Container, "glb chunk 0");
    // 3. Wrong version.
    let mut bad = good.clone();
    bad[4] = 1;
    let p = d.write("version.glb", &bad);
    expect_err(&p, &o, ErrorKind::Container, "version 1");
    // 4. Header only, shorter than 12 bytes.
    let p = d.write("tiny.glb", b"glTF\x02\0");
    expect_err(&p, &o, ErrorKind::Container, "12-byte header");
    // 5. BIN chunk shorter than the buffer's byteLength.
    let mut short = good.clone();
    let cut = short.len() - 16;
    short.truncate(cut);
    let total = short.len() as u32;
    short[8..12].copy_from_slice(&total.to_le_bytes());
    let bin_len_at = 12 + 8 + u32::from_le_bytes(good[12..16].try_into().unwrap()) as usize;
    short[bin_len_at..bin_len_at + 4].copy_from_slice(&(272u32 - 16).to_le_bytes());
    let p = d.write("short_bin.glb", &short);
    expect_err(&p, &o, ErrorKind::Invalid, "buffer 0");
    // 6. Not JSON at all.
    let p = d.write("garbage.gltf", b"{ this is not json");
    expect_err(&p, &o, ErrorKind::Json, "json");
    // 7. File over the size limit.
    let p = d.write("big.glb", &good);
    expect_err(
        &p,
        &LoadOptions {
            max_file_bytes: 100,
            ..o
        },
        ErrorKind::Limit,
        "limit",
    );
    // 8. Missing main file.
    expect_err(&d.0.join("absent.gltf"), &o, ErrorKind::Io, "cannot read");
}

#[test]
fn corrupted_gltf_data() {
    let d = Dir::new("data");
    use ErrorKind::*;
    // 9. Accessor past the end of its buffer view.
    gltf_case(
        &d,
        "accessor_past_view",
        |j, _| j["accessors"][0]["count"] = json!(96),
        Invalid,
        "accessor 0: count 96",
    );
    // 10. Buffer view past the end of the buffer.
    gltf_case(
        &d,
        "view_past_buffer",
        |j, _| j["bufferViews"][6]["byteLength"] = json!(64),
        Invalid,
        "buffer view 6",
    );
    // 11. Joint index out of range for the skin.
    gltf_case(&d, "joint_range", |_, b| b[45] = 7, Invalid, "uses joint 7");
    // 12. NaN key time.
    gltf_case(
        &d,
        "nan_key",
        |_, b| b[236..240].copy_from_slice(&f32::NAN.to_le_bytes()),
        Invalid,
        "not finite",
    );
    // 13. Non-increasing key times.
    gltf_case(
        &d,
        "key_order",
        |_, b| b[236..240].copy_from_slice(&0.0f32.to_le_bytes()),
        Invalid,
        "strictly increasing",
    );
    // 14. `../` URI escaping the folder.
    gltf_case(
        &d,
        "escape",
        |j, _| j["buffers"][0]["uri"] = json!("../escape.bin"),
        Uri,
        "escapes",
    );
    // 15. Absolute URI.
    gltf_case(
        &d,
        "absolute",
        |j, _| j["buffers"][0]["uri"] = json!("/etc/passwd"),
        Uri,
        "absolute",
    );
    // 16. Missing buffer file.
    gltf_case(
        &d,
        "missing_bin",
        |j, _| j["buffers"][0]["uri"] = json!("sub/nothere.bin"),
        Io,
        "buffer 0",
    );
    // 17. Empty mesh.
    gltf_case(
        &d,
        "empty_mesh",
        |j, _| j["meshes"][0]["primitives"] = json!([]),
        Invalid,
        "mesh 0",
    );
    // 18. Cycle in children.
    gltf_case(
        &d,
        "cycle",
        |j, _| j["nodes"][1]["children"] = json!([0]),
        Invalid,
        "cycle",
    );
    // 19. A node that is its own child.
    gltf_case(
        &d,
        "self_child",
        |j, _| j["nodes"][2]["children"] = json!([2]),
        Invalid,
        "node 2",
    );
    // 20. Node with two parents.
    gltf_case(
        &d,
        "two_parents",
        |j, _| j["nodes"][2]["children"] = json!([1]),
        Invalid,
        "two parents",
    );
    // 21. NaN position.
    gltf_case(
        &d,
        "nan_position",
        |_, b| b[4..8].copy_from_slice(&f32::NAN.to_le_bytes()),
        Invalid,
        "POSITION element 0",
    );
    // 22. Index out of range.
    gltf_case(
        &d,
        "index_range",
        |_, b| b[36..38].copy_from_slice(&9u16.to_le_bytes()),
        Invalid,
        "out of range",
    );
    // 23. Wrong component type for POSITION.
    gltf_case(
        &d,
        "position_type",
        |j, _| j["accessors"][0]["componentType"] = json!(5121),
        Invalid,
        "POSITION does not allow",
    );
    // 24. Byte stride smaller than the element.
    gltf_case(
        &d,
        "stride",
        |j, _| j["bufferViews"][0]["byteStride"] = json!(8),
        Invalid,
        "byteStride 8",
    );
    // 25. Fewer inverse bind matrices than joints.
    gltf_case(
        &d,
        "ibm_count",
        |j, _| j["accessors"][4]["count"] = json!(1),
        Invalid,
        "skin 0",
    );
    // 26. Output count does not match the keys.
    gltf_case(
        &d,
        "output_count",
        |j, _| j["accessors"][6]["count"] = json!(1),
        Invalid,
        "animation 0: sampler 0",
    );
    // 27. Reference to a mesh that does not exist.
    gltf_case(
        &d,
        "dangling_mesh",
        |j, _| j["nodes"][2]["mesh"] = json!(5),
        Invalid,
        "node 2: mesh 5 does not exist",
    );
    // 28. Bad base64 in a data URI.
    gltf_case(
        &d,
        "data_uri",
        |j, _| j["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@@"),
        Uri,
        "base64",
    );
    // 29. Sparse index out of range (the u16 at byte 14 of the positions is 0x3F80 = 16256).
    gltf_case(
        &d,
        "sparse",
        |j, _| {
            j["accessors"][0]["sparse"] = json!({"count": 1, "indices": {"bufferView": 0, "componentType": 5123, "byteOffset": 14}, "values": {"bufferView": 0}});
        },
        Invalid,
        "sparse index 0 = 16256",
    );
    // 30. Buffer over the size limit.
    let mut j = base_json(Some("lim.bin"));
    j["buffers"][0]["byteLength"] = json!(272);
    d.write("lim.bin", &base_bin());
    let p = d.write("lim.gltf", &serde_json::to_vec(&j).unwrap());
    expect_err(
        &p,
        &LoadOptions {
            max_buffer_bytes: 100,
            ..LoadOptions::default()
        },
        Limit,
        "buffer 0",
    );
    // 31. Required compression extension.
    gltf_case(
        &d,
        "draco",
        |j, _| {
            j["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
            j["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
        },
        Unsupported,
        "KHR_draco_mesh_compression",
    );
}

#[test]
fn sparse_accessors_substitute_values() {
    let d = Dir::new("sparse_ok");
    let mut j = base_json(Some("s.bin"));
    // Replace vertex 2 with vertex 1's position (read from the POSITION view at offset 12).
    j["accessors"][0]["sparse"] = json!({"count": 1, "indices": {"bufferView": 1, "componentType": 5123, "byteOffset": 2}, "values": {"bufferView": 0, "byteOffset": 12}});
    // Sparse index 1 is at byte 2 of view 1: indices [0, 1, 2] as u16 -> index value 1.
    d.write("s.bin", &base_bin());
    let p = d.write("s.gltf", &serde_json::to_vec(&j).unwrap());
    let m = sinew_gltf::load(&p).unwrap();
    let pos = &m.meshes[0].primitives[0].positions;
    assert_eq!(pos[0], glam::Vec3::ZERO);
    assert_eq!(pos[1], glam::Vec3::X);
    assert_eq!(pos[2], glam::Vec3::Y);
    // Index value at byte 2 is 1: vertex 1 replaced by vertex 1 (X) — make it visibly change by
    // pointing the values at vertex 2's position instead.
    j["accessors"][0]["sparse"]["values"]["byteOffset"] = json!(24);
    let p = d.write("s2.gltf", &serde_json::to_vec(&j).unwrap());
    let m = sinew_gltf::load(&p).unwrap();
    assert_eq!(m.meshes[0].primitives[0].positions[1], glam::Vec3::Y);
}

#[test]
fn weights_are_renormalised() {
    let d = Dir::new("renorm");
    let mut b = base_bin();
    // Vertex 0 weights 0.5, 0.5 -> 0.25, 0.25: renormalised back to 0.5, 0.5.
    b[56..64].copy_from_slice(&f32s(&[0.25, 0.25]));
    d.write("r.bin", &b);
    let p = d.write(
        "r.gltf",
        &serde_json::to_vec(&base_json(Some("r.bin"))).unwrap(),
    );
    let m = sinew_gltf::load(&p).unwrap();
    assert_eq!(
        &m.meshes[0].primitives[0].weights[..4],
        &[0.5, 0.5, 0.0, 0.0]
    );
}

#[test]
fn weights_follow_the_one_repair_rule() {
    let d = Dir::new("weight_rule");
    // Vertex 1 slot 1 (bytes 76..80): a negative weight is an error naming the WEIGHTS
    // accessor (3) and the vertex; a NaN one is refused by the accessor reader already.
    for (name, bad, needle) in [
        ("neg", -0.5f32, "accessor 3: vertex 1 has weight -0.5"),
        (
            "nan",
            f32::NAN,
            "accessor 3: WEIGHTS element 1 component 1 is not finite",
        ),
    ] {
        gltf_case(
            &d,
            name,
            |_, b| b[76..80].copy_from_slice(&f32s(&[bad])),
            ErrorKind::Invalid,
            needle,
        );
    }
    // All-zero vertex 0: bound to joint 0 with weight 1.
    let mut b = base_bin();
    b[56..72].copy_from_slice(&f32s(&[0.0; 4]));
    d.write("z.bin", &b);
    let p = d.write(
        "z.gltf",
        &serde_json::to_vec(&base_json(Some("z.bin"))).unwrap(),
    );
    let m = sinew_gltf::load(&p).unwrap();
    let prim = &m.meshes[0].primitives[0];
    assert_eq!(&prim.joints[..4], &[0, 0, 0, 0]);
    assert_eq!(&prim.weights[..4], &[1.0, 0.0, 0.0, 0.0]);
}
