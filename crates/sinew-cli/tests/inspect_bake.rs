//! `sinew inspect` and `sinew bake` end to end, through the binary.

use sinew_testdata::gltf as model;
use std::path::PathBuf;
use std::process::Command;

fn sinew(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(args)
        .output()
        .expect("run sinew");
    assert!(
        out.status.success(),
        "sinew {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    let clips: Vec<&str> = v["clips"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(clips, ["Survey", "Walk", "Run"]);
    assert!((v["clips"][1]["duration"].as_f64().unwrap() - 0.708).abs() < 1e-3);
    assert_eq!(v["clips"][0]["interpolations"][0], "LINEAR");
}

#[test]
fn inspect_text_lists_morph_targets() {
    let out = sinew(&[
        "inspect",
        model("AnimatedMorphCube/AnimatedMorphCube.gltf")
            .to_str()
            .unwrap(),
    ]);
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(s.contains("morph target 0: POSITION NORMAL TANGENT"), "{s}");
    assert!(s.contains("clips (1)"), "{s}");
}

#[test]
fn bake_json_schema_and_values() {
    let out = tmp("simple_skin.json");
    sinew(&[
        "bake",
        model("SimpleSkin/SimpleSkin.gltf").to_str().unwrap(),
        "--times",
        "0,1.5,99",
        "--skin",
        "dqs",
        "-o",
        out.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let _ = std::fs::remove_file(&out);
    assert_eq!(v["model"], "SimpleSkin.gltf");
    assert_eq!(v["skin"], "dqs");
    assert!(v["clip"].is_string());
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[0]["time"], 0.0);
    assert_eq!(frames[2]["time"], 5.5, "times clamp to the clip range");
    let p = &frames[0]["primitives"][0];
    assert_eq!(p["node"], 0);
    assert_eq!(p["mesh"], 0);
    assert_eq!(p["primitive"], 0);
    let pos: Vec<f64> = p["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(pos.len(), 30);
    // At t = 0 SimpleSkin is in its bind pose: the first vertex stays at its bind position
    // (-0.5, 0, 0), read by hand from the file's POSITION accessor.
    assert!((pos[0] + 0.5).abs() < 1e-6 && pos[1].abs() < 1e-6 && pos[2].abs() < 1e-6);
    // The top vertices move as the joint rotates.
    let later: Vec<f64> = frames[1]["primitives"][0]["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((later[27] - pos[27]).abs() > 0.01);
}

#[test]
fn bake_glb_loads_back() {
    let out = tmp("fox.glb");
    sinew(&[
        "bake",
        model("Fox/Fox.glb").to_str().unwrap(),
        "--clip",
        "Walk",
        "--fps",
        "10",
        "--format",
        "glb",
        "-o",
        out.to_str().unwrap(),
    ]);
    let m = sinew_gltf::load(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    // 0.708 s at 10 fps: 8 grid frames plus the clip end, one primitive each.
    assert_eq!(m.meshes.len(), 9);
    assert!(m.skins.is_empty());
    assert_eq!(m.meshes[0].primitives[0].vertex_count(), 1728);
}

#[test]
fn bake_rejects_unknown_clip() {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args([
            "bake",
            model("Fox/Fox.glb").to_str().unwrap(),
            "--clip",
            "Dance",
            "-o",
            "/dev/null",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no clip \"Dance\""));
}
