//! `sinew inspect` end to end, through the binary.

use std::path::{Path, PathBuf};
use std::process::Command;

fn model(rel: &str) -> PathBuf {
    let shared = std::env::var_os("SINEW_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let p = shared.join("gltf").join(rel);
    assert!(p.is_file(), "missing test model {} (set SINEW_SHARED)", p.display());
    p
}

fn sinew(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("run sinew");
    assert!(out.status.success(), "sinew {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sinew-cli-{}-{name}", std::process::id()))
}

#[test]
fn inspect_fox_json() {
    let out = sinew(&["inspect", model("Fox/Fox.glb").to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["skins"][0]["joints"].as_array().unwrap().len(), 24);
    assert_eq!(v["skins"][0]["max_influences"], 4);
    assert_eq!(v["meshes"][0]["primitives"][0]["vertices"], 1728);
    let clips: Vec<&str> = v["clips"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(clips, ["Survey", "Walk", "Run"]);
    assert!((v["clips"][1]["duration"].as_f64().unwrap() - 0.708).abs() < 1e-3);
    assert_eq!(v["clips"][0]["interpolations"][0], "LINEAR");
}

#[test]
fn inspect_text_lists_morph_targets() {
    let out = sinew(&["inspect", model("AnimatedMorphCube/AnimatedMorphCube.gltf").to_str().unwrap()]);
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(s.contains("morph target 0: POSITION NORMAL TANGENT"), "{s}");
    assert!(s.contains("clips (1)"), "{s}");
}

