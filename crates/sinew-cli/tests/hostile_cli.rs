//! Rows of `docs/bad-input.md` through the binary: `sinew inspect` and `sinew bake` on hostile
//! files must exit with an error status and the loader's message, never a panic, an abort or a
//! stack overflow (a signal). A chain just under the depth cap must still inspect.

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::{Value, json};

struct Dir(PathBuf);

impl Dir {
    fn new(tag: &str) -> Self {
        let d =
            std::env::temp_dir().join(format!("sinew-cli-hostile-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
    fn write(&self, name: &str, bytes: &[u8]) -> String {
        let p = self.0.join(name);
        std::fs::write(&p, bytes).unwrap();
        p.to_string_lossy().into_owned()
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn sinew(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(args)
        .output()
        .expect("run sinew")
}

/// The command failed with an ordinary exit code (not killed by a signal: no abort, no stack
/// overflow), printed `needle`, and did not panic.
fn assert_refused(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "succeeded: {err}");
    assert!(
        out.status.code().is_some(),
        "killed by a signal ({:?}): {err}",
        out.status
    );
    assert!(!err.contains("panicked"), "panicked: {err}");
    assert!(!err.contains("overflow"), "overflowed: {err}");
    assert!(err.contains(needle), "{err:?} does not mention {needle:?}");
}

fn chain(n: usize) -> Vec<u8> {
    let nodes: Vec<Value> = (0..n)
        .map(|i| {
            if i + 1 < n {
                json!({"name": format!("n{i}"), "children": [i + 1]})
            } else {
                json!({"name": format!("n{i}")})
            }
        })
        .collect();
    serde_json::to_vec(&json!({"asset": {"version": "2.0"}, "nodes": nodes})).unwrap()
}

fn both(file: &str, out_dir: &Dir, needle: &str) {
    assert_refused(&sinew(&["inspect", file]), needle);
    assert_refused(&sinew(&["inspect", file, "--json"]), needle);
    let o = out_dir.0.join("bake.json");
    assert_refused(&sinew(&["bake", file, "-o", o.to_str().unwrap()]), needle);
}

#[test]
fn deep_chain_200k_is_refused_not_overflowed() {
    let d = Dir::new("deep");
    let f = d.write("deep.gltf", &chain(200_000));
    both(&f, &d, "hierarchy limit is 4096");
}

#[test]
fn chain_under_the_cap_inspects() {
    let d = Dir::new("cap");
    let f = d.write("cap.gltf", &chain(4000));
    let out = sinew(&["inspect", &f]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("(depth 3999) [3999] n3999"),
        "deepest line missing"
    );
    let out = sinew(&["inspect", &f, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["parents"].as_array().unwrap().len(), 4000);
    assert_eq!(v["parents"][3999], 3998);
    // The nested tree stops at 32 levels and says how many children it left out.
    let mut n = &v["tree"][0];
    for level in 0..31 {
        assert_eq!(n["index"], level);
        n = &n["children"][0];
    }
    assert_eq!(n["index"], 31);
    assert_eq!(n["children_elided"], 1);
}

#[test]
fn dangling_position_accessor_is_an_error() {
    // gltf-json 1.4.1's own validation panics on this file.
    let d = Dir::new("dangling");
    let j = json!({"asset": {"version": "2.0"}, "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 99}}]}]});
    let f = d.write("dangling.gltf", &serde_json::to_vec(&j).unwrap());
    both(&f, &d, "accessor 99: does not exist");
}

#[test]
fn node_loop_glb_lies_and_empty_files_are_errors() {
    let d = Dir::new("misc");
    let j = json!({"asset": {"version": "2.0"}, "nodes": [{"children": [1]}, {"children": [0]}]});
    let f = d.write("loop.gltf", &serde_json::to_vec(&j).unwrap());
    both(&f, &d, "cycle");
    let mut g = b"glTF\x02\0\0\0".to_vec();
    g.extend(1_000_000u32.to_le_bytes());
    let f = d.write("lies.glb", &g);
    both(&f, &d, "exceeds the file's 12 bytes");
    let f = d.write("empty.gltf", b"");
    both(&f, &d, "the file is empty");
    let f = d.write("escape.gltf", &serde_json::to_vec(&json!({"asset": {"version": "2.0"},
        "buffers": [{"uri": "%2e%2e/x.bin", "byteLength": 4}],
        "bufferViews": [{"buffer": 0, "byteLength": 4}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 1, "type": "SCALAR"}],
        "animations": [{"samplers": [{"input": 0, "output": 0}], "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}],
        "nodes": [{}]})).unwrap());
    both(&f, &d, "escapes the model's folder");
}
