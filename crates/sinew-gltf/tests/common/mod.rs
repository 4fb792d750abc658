//! Shared helpers of the integration tests: where the test models are.
#![allow(dead_code, unused_imports)]

pub mod hostile;

pub use sinew_testdata::{all_models, diagonal, reference};

pub use sinew_testdata::gltf_dir;
use std::path::PathBuf;

/// A model under the shared folder, e.g. `model("Fox/Fox.glb")`.
pub fn model(rel: &str) -> PathBuf {
    let p = gltf_dir().join(rel);
    assert!(p.is_file(), "missing test model {}", p.display());
    p
}
