//! A small glTF builder for the hostile-input tests: a valid base model (a skinned triangle
//! with a rotation clip, 272 bytes of BIN) that each test mutates one way, and loaders that
//! check the error (kind, file name, object, message) and that nothing panicked.
#![allow(dead_code)]

use std::f32::consts::FRAC_1_SQRT_2;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use sinew_gltf::{ErrorKind, LoadOptions};

pub fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// BIN layout: positions 0..36, indices 36..42 (+2 pad), joints 44..56, weights 56..104,
/// IBMs 104..232, times 232..240, rotations 240..272.
pub fn base_bin() -> Vec<u8> {
    let mut b = f32s(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    for i in [0u16, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b.extend_from_slice(&[0, 0]);
    b.extend_from_slice(&[0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0]);
    b.extend(f32s(&[
        0.5, 0.5, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]));
    let id = glam::Mat4::IDENTITY.to_cols_array();
    let ibm1 = glam::Mat4::from_translation(glam::Vec3::new(0.0, -1.0, 0.0)).to_cols_array();
    b.extend(f32s(&id));
    b.extend(f32s(&ibm1));
    b.extend(f32s(&[0.0, 1.0]));
    b.extend(f32s(&[
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        FRAC_1_SQRT_2,
        FRAC_1_SQRT_2,
    ]));
    assert_eq!(b.len(), 272);
    b
}

pub fn base_json(uri: Option<&str>) -> Value {
    let mut buffer = json!({"byteLength": 272});
    if let Some(u) = uri {
        buffer["uri"] = json!(u);
    }
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 2]}],
        "nodes": [
            {"name": "root", "children": [1]},
            {"name": "tip", "translation": [0.0, 1.0, 0.0]},
            {"name": "body", "mesh": 0, "skin": 0}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 2, "WEIGHTS_0": 3}, "indices": 1}]}],
        "skins": [{"joints": [0, 1], "inverseBindMatrices": 4}],
        "animations": [{"samplers": [{"input": 5, "output": 6}], "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}]}],
        "buffers": [buffer],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6},
            {"buffer": 0, "byteOffset": 44, "byteLength": 12},
            {"buffer": 0, "byteOffset": 56, "byteLength": 48},
            {"buffer": 0, "byteOffset": 104, "byteLength": 128},
            {"buffer": 0, "byteOffset": 232, "byteLength": 8},
            {"buffer": 0, "byteOffset": 240, "byteLength": 32}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5121, "count": 3, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5126, "count": 2, "type": "MAT4"},
            {"bufferView": 5, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 6, "componentType": 5126, "count": 2, "type": "VEC4"}
        ]
    })
}

pub fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&j);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

pub struct Dir(pub PathBuf);

impl Dir {
    pub fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("sinew-gltf-bad-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("sub")).unwrap();
        Self(d)
    }
    pub fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Loads `path` and checks the error: kind, file name, and that the message mentions `needle`.
pub fn expect_err(path: &Path, options: &LoadOptions, kind: ErrorKind, needle: &str) {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let r = std::panic::catch_unwind(|| sinew_gltf::load_with(path, options));
    let r = r.unwrap_or_else(|_| panic!("{name}: loader panicked"));
    let e = r
        .err()
        .unwrap_or_else(|| panic!("{name}: loaded, expected an error mentioning {needle:?}"));
    let msg = e.to_string();
    assert_eq!(e.kind, kind, "{name}: {msg}");
    assert!(
        msg.starts_with(&format!("{name}: ")),
        "{name}: error does not name the file: {msg}"
    );
    assert!(
        msg.contains(needle),
        "{name}: {msg:?} does not mention {needle:?}"
    );
}

pub fn gltf_case(
    dir: &Dir,
    name: &str,
    edit: impl FnOnce(&mut Value, &mut Vec<u8>),
    kind: ErrorKind,
    needle: &str,
) {
    let mut j = base_json(Some(&format!("{name}.bin")));
    let mut b = base_bin();
    edit(&mut j, &mut b);
    dir.write(&format!("{name}.bin"), &b);
    let p = dir.write(&format!("{name}.gltf"), &serde_json::to_vec(&j).unwrap());
    expect_err(&p, &LoadOptions::default(), kind, needle);
}
