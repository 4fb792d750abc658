//! Where Sinew's tests and benchmarks find the shared test data: the real glTF models and
//! photos in `../shared` beside the checkout, or wherever `$SINEW_SHARED` points.
//!
//! The data is never copied into the repository. A missing folder or file is a test failure
//! with a message saying what to set, never a silent skip (CI requires the folder).
//! Only tests and benchmarks depend on this crate (as a dev-dependency).

#![forbid(unsafe_code)]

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
