//! `sinew register` (point files and meshes) and `sinew retarget` (RiggedFigure's clip onto
//! CesiumMan through a map file; the GLB re-imports and plays what the library computes).

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{Quat, Vec3};
use sinew_anim::retarget::{BoneMap, Retargeter};
use sinew_anim::{LocalPose, RotationMode, sample_uncached};
use sinew_testdata::gltf as model;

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

fn write_points(path: &Path, pts: &[Vec3]) {
    let text: String = pts
        .iter()
        .map(|p| format!("{} {} {}\n", p.x, p.y, p.z))
        .collect();
    std::fs::write(path, format!("# test points\n{text}")).unwrap();
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap()
}

fn quat(v: &serde_json::Value) -> Quat {
    let a: Vec<f32> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    Quat::from_xyzw(a[0], a[1], a[2], a[3])
}

#[test]
fn register_point_files_recovers_the_transform() {
    let src: Vec<Vec3> = (0..200)
        .map(|i| {
            let t = i as f32 * 0.37;
            Vec3::new(
                t.sin() * 2.0,
                (t * 0.7).cos(),
                (t * 1.3).sin() * 0.5 + 0.1 * t.cos(),
            )
        })
        .collect();
    let r = Quat::from_axis_angle(Vec3::new(0.3, 1.0, -0.2).normalize(), 0.5);
    let t = Vec3::new(0.5, -1.0, 2.0);
    let dst: Vec<Vec3> = src.iter().map(|&p| r * p + t).collect();
    let (a, b) = (tmp("reg_a.xyz"), tmp("reg_b.xyz"));
    write_points(&a, &src);
    write_points(&b, &dst);
    // Correspondences (same count).
    let v = json(&sinew(&[
        "register",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["method"], "closed form (Horn)");
    assert!(sinew_math::quat::angle_between(quat(&v["rotation_xyzw"]), r) < 1e-4);
    assert!(v["rms"].as_f64().unwrap() < 1e-4);
    // ICP (30° is within reach; here 0.5 rad ≈ 29°).
    let v = json(&sinew(&[
        "register",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--json",
        "--icp",
    ]));
    assert_eq!(v["method"], "ICP");
    assert!(
        sinew_math::quat::angle_between(quat(&v["rotation_xyzw"]), r) < 1e-3,
        "{v}"
    );
    // Text output names the residual.
    let out = sinew(&["register", a.to_str().unwrap(), b.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("rms residual"));
    let _ = (std::fs::remove_file(a), std::fs::remove_file(b));
}

#[test]
fn register_a_mesh_onto_itself_is_the_identity() {
    let fox = model("Fox/Fox.glb");
    let f = fox.to_str().unwrap();
    let v = json(&sinew(&["register", f, f, "--json"]));
    assert!(sinew_math::quat::angle_between(quat(&v["rotation_xyzw"]), Quat::IDENTITY) < 1e-5);
    assert!(v["rms"].as_f64().unwrap() < 1e-3);
}

#[test]
fn register_rejects_bad_point_files() {
    let a = tmp("bad.xyz");
    std::fs::write(&a, "1 2 3\n4 5\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["register", a.to_str().unwrap(), a.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(":2:"));
    let _ = std::fs::remove_file(a);
}

#[test]
fn retarget_between_differently_named_rigs_writes_a_playable_glb() {
    let src = model("RiggedFigure/RiggedFigure.glb");
    let dst = model("CesiumMan/CesiumMan.glb");
    let map =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/riggedfigure_to_cesiumman.map");
    let out = tmp("retarget.glb");
    sinew(&[
        "retarget",
        src.to_str().unwrap(),
        "--onto",
        dst.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    // The GLB re-imports: one skin, one clip, and the clip is what the library computes.
    let g = sinew_gltf::load(&out).unwrap();
    assert_eq!(g.skins.len(), 1);
    assert_eq!(g.animations.len(), 1);
    let back = sinew_gltf::anim::to_anim(&g).unwrap();
    let (sa, da) = (
        sinew_gltf::anim::to_anim(&sinew_gltf::load(&src).unwrap()).unwrap(),
        sinew_gltf::anim::to_anim(&sinew_gltf::load(&dst).unwrap()).unwrap(),
    );
    let text = std::fs::read_to_string(&map).unwrap();
    let bm = BoneMap::parse(&sa.skeleton, &da.skeleton, &text).unwrap();
    assert_eq!(bm.pairs.len(), 19);
    let mut r = Retargeter::new(&sa.skeleton, &da.skeleton, &bm).unwrap();
    let expect = r.retarget_clip(&sa.clips[0], "x").unwrap();
    // Exported joints keep their names; find each target joint in the re-imported skeleton.
    let clip = &back.clips[0];
    for t in [0.0f32, 0.3, 0.77, clip.duration()] {
        let mut a = LocalPose::rest(&da.skeleton, 0);
        sample_uncached(&expect, &da.skeleton, t, RotationMode::Slerp, &mut a).unwrap();
        let mut b = LocalPose::rest(&back.skeleton, 0);
        sample_uncached(clip, &back.skeleton, t, RotationMode::Slerp, &mut b).unwrap();
        for (s, d) in &bm.pairs {
            let _ = s;
            let name = &da.skeleton.names()[*d];
            let j = back.skeleton.find(name).unwrap();
            assert!(sinew_math::quat::angle_between(a.rotations[*d], b.rotations[j]) < 1e-5);
            assert!(a.translations[*d].abs_diff_eq(b.translations[j], 1e-5));
        }
    }
    let _ = std::fs::remove_file(out);
}
