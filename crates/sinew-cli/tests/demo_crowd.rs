//! `sinew demo` writes the crowd summary under its output folder.

use std::process::Command;

#[test]
fn demo_writes_the_crowd_summary() {
    let dir = std::env::temp_dir().join(format!("sinew-demo-test-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["demo", "--out"])
        .arg(&dir)
        .output()
        .expect("run sinew demo");
    assert!(
        out.status.success(),
        "sinew demo failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("crowd:"), "summary printed: {stdout}");
    let text = std::fs::read_to_string(dir.join("crowd.json")).expect("crowd.json written");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    assert_eq!(v["characters"], 64);
    assert_eq!(v["frames"], 180);
    assert!(v["events"].as_u64().unwrap() > 0, "foot events fired: {v}");
    let (min, max) = (&v["crowd_bounds"]["min"], &v["crowd_bounds"]["max"]);
    for a in 0..3 {
        assert!(
            min[a].as_f64().unwrap() < max[a].as_f64().unwrap(),
            "crowd bounds {min} .. {max}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
