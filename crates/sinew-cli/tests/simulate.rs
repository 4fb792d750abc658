//! `sinew simulate` end to end: the JSON report's fields, determinism across thread counts
//! and runs, the Fox model, and clear errors.

use sinew_testdata::shared_dir as shared;
use std::process::Command;

fn simulate(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .arg("simulate")
        .args(args)
        .arg("--json")
        .output()
        .expect("run sinew");
    assert!(
        out.status.success(),
        "sinew simulate {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).expect("utf-8 stdout");
    assert_eq!(
        stdout.trim().lines().count(),
        1,
        "one JSON object on stdout: {stdout}"
    );
    serde_json::from_str(stdout.trim()).expect("valid JSON")
}

fn stat_ok(v: &serde_json::Value, what: &str) {
    for k in ["mean", "p50", "p95"] {
        let x = v[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{what}.{k} missing in {v}"));
        assert!(x.is_finite() && x >= 0.0, "{what}.{k} = {x}");
    }
    assert!(v["p50"].as_f64() <= v["p95"].as_f64(), "{what}: p50 > p95");
}

#[test]
fn json_report_has_every_field_and_is_deterministic_across_threads() {
    let base = [
        "--count",
        "40",
        "--seconds",
        "0.5",
        "--hz",
        "60",
        "--skin",
        "dqs",
    ];
    let one = simulate(&[&base[..], &["--threads", "1"]].concat());
    let two = simulate(&[&base[..], &["--threads", "2"]].concat());
    let two_again = simulate(&[&base[..], &["--threads", "2"]].concat());
    stat_ok(&one["frame_ms"], "frame_ms");
    for stage in [
        "advance", "sample", "blend", "pose", "palette", "deform", "bounds", "extract",
    ] {
        stat_ok(&one["stages"][stage], stage);
    }
    assert_eq!(one["frames"], 30);
    assert_eq!(one["count"], 40);
    let j = one["joints_per_character"].as_u64().unwrap();
    let v = one["vertices_per_character"].as_u64().unwrap();
    assert!(
        j >= 20 && v > 0,
        "built-in character: {j} joints, {v} vertices"
    );
    assert!(one["joints_per_s"].as_f64().unwrap() > 0.0);
    assert!(one["vertices_per_s"].as_f64().unwrap() > 0.0);
    assert!(one["peak_rss_bytes"].as_u64().unwrap() > 1 << 20);
    let h = one["state_hash"].as_str().unwrap();
    assert_eq!(h.len(), 16);
    assert_eq!(one["state_hash"], two["state_hash"], "1 vs 2 threads");
    assert_eq!(two["state_hash"], two_again["state_hash"], "two runs");
    assert_eq!(two["threads"], 2);
}

#[test]
fn fox_without_skinning_runs_advance_to_palette_only() {
    let fox = shared().join("gltf/Fox/Fox.glb");
    let r = simulate(&[
        "--model",
        fox.to_str().unwrap(),
        "--count",
        "30",
        "--seconds",
        "0.25",
        "--skin",
        "none",
        "--threads",
        "1",
    ]);
    // Every glTF node is a joint: Fox's 24 skin joints plus its mesh node and scene root.
    assert_eq!(r["joints_per_character"], 26);
    assert_eq!(r["vertices_per_character"], 0);
    assert_eq!(r["vertices_per_s"], 0.0);
    assert!(r["joints_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(
        r["stages"]["deform"]["p95"].as_f64().map(|x| x < 1.0),
        Some(true)
    );
}

#[test]
fn bad_arguments_fail_with_a_clear_message() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_sinew"))
            .arg("simulate")
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&["--count", "0"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--count"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&["--model", "/nonexistent/model.glb", "--count", "1"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("/nonexistent/model.glb"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
