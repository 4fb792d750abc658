//! `sinew gen-assets`: regenerating gives the committed bytes, twice in a row, and the files load
//! back equal to the procedural rigs.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Mat4;

fn gen_into(dir: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["gen-assets", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

const FILES: [&str; 3] = ["twist_arm.glb", "bent_arm.glb", "character.glb"];

#[test]
fn regenerating_is_byte_identical_to_the_committed_assets() {
    let a = std::env::temp_dir().join(format!("sinew-gen-a-{}", std::process::id()));
    let b = std::env::temp_dir().join(format!("sinew-gen-b-{}", std::process::id()));
    gen_into(&a);
    gen_into(&b);
    let committed = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    for f in FILES {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert_eq!(x, y, "{f} differs between two runs");
        let c = std::fs::read(committed.join(f))
            .unwrap_or_else(|e| panic!("assets/{f}: {e} (run `sinew gen-assets`)"));
        assert_eq!(x, c, "assets/{f} is stale: run `sinew gen-assets`");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn assets_load_back_equal() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    for (f, arm) in [
        ("twist_arm.glb", sinew_assets::arms::twist_arm()),
        ("bent_arm.glb", sinew_assets::arms::bent_arm()),
    ] {
        let m = sinew_gltf::load(dir.join(f)).unwrap();
        let p = &m.meshes[0].primitives[0];
        assert_eq!(p.positions, arm.positions, "{f}");
        assert_eq!(p.normals.as_ref().unwrap(), &arm.normals, "{f}");
        assert_eq!(p.indices.as_ref().unwrap(), &arm.indices, "{f}");
        assert_eq!(p.joints, arm.joints, "{f}");
        for (a, b) in p.weights.iter().zip(&arm.weights) {
            assert!((a - b).abs() < 1e-6, "{f}");
        }
        let ibm: Vec<Mat4> = arm.inverse_bind.iter().map(|&a| Mat4::from(a)).collect();
        assert_eq!(m.skins[0].inverse_bind, ibm, "{f}");
        assert_eq!(m.animations.len(), 1);
        assert!((m.animations[0].end - 2.0).abs() < 1e-6);
    }
    let c = sinew_assets::character::character();
    let m = sinew_gltf::load(dir.join("character.glb")).unwrap();
    let p = &m.meshes[0].primitives[0];
    assert_eq!(p.positions, c.mesh.positions);
    assert_eq!(p.joints.len(), c.mesh.joints.len());
    assert_eq!(m.skins[0].joints.len(), c.skin.len());
    assert_eq!(m.nodes.len(), c.skeleton.len() + 1);
    let names: Vec<&str> = m.animations.iter().map(|a| a.name.as_str()).collect();
    let expect: Vec<&str> = c.clips.iter().map(|k| k.name()).collect();
    assert_eq!(names, expect);
}
