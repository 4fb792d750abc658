//! Shared helpers of the integration tests: where the test models are.
#![allow(dead_code)]

pub mod reference;

pub use sinew_testdata::gltf_dir;
use std::path::{Path, PathBuf};

/// A model under the shared folder, e.g. `model("Fox/Fox.glb")`.
pub fn model(rel: &str) -> PathBuf {
    let p = gltf_dir().join(rel);
    assert!(p.is_file(), "missing test model {}", p.display());
    p
}

/// Every `.gltf` / `.glb` under the shared folder, sorted.
pub fn all_models() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .expect("read_dir")
            .flatten()
            .map(|e| e.path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")) {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&gltf_dir(), &mut out);
    out
}

/// Diagonal of the axis-aligned bounds of `points`.
pub fn diagonal(points: impl IntoIterator<Item = [f64; 3]>) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>().sqrt()
}
