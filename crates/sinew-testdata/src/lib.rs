//! Where Sinew's tests and benchmarks find the shared test data: the real glTF models and
//! photos in `../shared` beside the checkout, or wherever `$SINEW_SHARED` points.
//!
//! The data is never copied into the repository. A missing folder or file is a test failure
//! with a message saying what to set, never a silent skip (CI requires the folder).
//! Only tests and benchmarks depend on this crate (as a dev-dependency).

#![forbid(unsafe_code)]

/// An f64 reference of glTF evaluation (the `gltf` crate's readers, the spec's formulas),
/// sharing no code with Sinew: what the glTF and character tests compare against.
pub mod reference;

use std::path::PathBuf;

/// The shared test data folder: `$SINEW_SHARED`, else `shared/` beside the checkout.
///
/// # Panics
/// When the folder has no `gltf/` subfolder (the test cannot run without its data).
pub fn shared_dir() -> PathBuf {
    let dir = std::env::var_os("SINEW_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    assert!(
        dir.join("gltf").is_dir(),
        "shared test data missing: {} has no gltf/ folder (set SINEW_SHARED)",
        dir.display()
    );
    dir
}

/// The shared glTF models folder (`<shared>/gltf`).
///
/// # Panics
/// As [`shared_dir`].
pub fn gltf_dir() -> PathBuf {
    shared_dir().join("gltf")
}

/// One shared model, e.g. `gltf("Fox/Fox.glb")`.
///
/// # Panics
/// When the file does not exist (naming it), or as [`shared_dir`].
pub fn gltf(rel: &str) -> PathBuf {
    let p = gltf_dir().join(rel);
    assert!(
        p.is_file(),
        "missing test model {} (set SINEW_SHARED)",
        p.display()
    );
    p
}

/// One shared photo, e.g. `image("astronaut.png")`.
///
/// # Panics
/// When the file does not exist (naming it), or as [`shared_dir`].
pub fn image(rel: &str) -> PathBuf {
    let p = shared_dir().join("images").join(rel);
    assert!(
        p.is_file(),
        "missing test image {} (set SINEW_SHARED)",
        p.display()
    );
    p
}

/// Every `.gltf` / `.glb` under the shared glTF folder, sorted by path.
pub fn all_models() -> Vec<PathBuf> {
    fn walk(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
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

/// Diagonal of the axis-aligned bounds of `points` (the scale tests measure errors against).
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
