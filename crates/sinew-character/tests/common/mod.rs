//! Shared helpers of the integration tests: where the test models are, loading one both ways
//! (sinew-gltf into a `CharacterModel`, the `gltf` crate for the f64 reference), and comparing
//! deformed positions with the reference.
#![allow(dead_code, unused_imports)]

pub use sinew_testdata::{all_models, diagonal, reference};

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sinew_anim::LoopMode;
use sinew_character::{CharacterInstance, CharacterModel, PlayParams};
use sinew_deform::skin::SkinMethod;
pub use sinew_testdata::gltf_dir;

/// A model under the shared folder, e.g. `model("Fox/Fox.glb")`.
pub fn model(rel: &str) -> PathBuf {
    sinew_testdata::gltf(rel)
}

/// A model loaded both ways: sinew-gltf's import, the character built from it, and the `gltf`
/// crate's document and buffers (the reference's independent decoding path).
pub struct Loaded {
    /// sinew-gltf's import.
    pub gltf: sinew_gltf::Model,
    /// `CharacterModel::from_gltf` of it.
    pub character: Arc<CharacterModel>,
    /// The `gltf` crate's document.
    pub doc: gltf::Document,
    /// The `gltf` crate's buffers.
    pub buffers: Vec<gltf::buffer::Data>,
}

/// Loads `path` both ways, panicking with the file's name on failure.
pub fn load(path: &Path) -> Loaded {
    let name = path.display().to_string();
    let gltf = sinew_gltf::load(path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let character =
        CharacterModel::from_gltf(&gltf, &name).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (doc, buffers, _) = gltf::import(path).unwrap_or_else(|e| panic!("{name}: {e}"));
    Loaded {
        gltf,
        character,
        doc,
        buffers,
    }
}

/// An instance of `model` playing `clip` with `method`, clamped at the clip's ends (the tests
/// seek to absolute clip times, as `sinew bake` does).
pub fn instance(
    model: &Arc<CharacterModel>,
    clip: Option<usize>,
    method: SkinMethod,
) -> CharacterInstance {
    let mut i = CharacterInstance::new(
        model,
        0,
        &PlayParams {
            clip,
            time: 0.0,
            speed: 1.0,
            meshes: Some(method),
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", model.name));
    i.player_mut().set_loop_mode(LoopMode::Clamp);
    i
}

/// Evaluates and deforms `inst` at clip time `t`.
pub fn pose_at(inst: &mut CharacterInstance, t: f32) {
    inst.player_mut().seek(t);
    inst.evaluate();
    inst.deform()
        .unwrap_or_else(|e| panic!("{}: t = {t}: {e}", inst.model().name));
}

/// Checks every mesh of `inst` (after [`pose_at`]) against the reference positions of its
/// source primitive under `pose`: each vertex within `1e-5 ×` the bounding-box diagonal of the
/// expected positions (at least 1e-3). Returns the number of meshes checked.
pub fn check_against_reference(
    what: &str,
    l: &Loaded,
    inst: &CharacterInstance,
    pose: &reference::RefPose,
) -> usize {
    let mut checked = 0;
    for m in inst.meshes() {
        let src = m
            .mesh
            .source
            .unwrap_or_else(|| panic!("{what}: mesh {} has no source", m.mesh.name));
        let expect = reference::positions(&l.doc, &l.buffers, pose, src.node, src.primitive);
        let got = &m.streams.positions;
        assert_eq!(expect.len(), got.len(), "{what}: {src:?}");
        let diag = diagonal(expect.iter().copied()).max(1e-3);
        for (v, (e, g)) in expect.iter().zip(got).enumerate() {
            let err = (0..3)
                .map(|c| (e[c] - g[c] as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(
                err <= 1e-5 * diag,
                "{what}: node {} mesh {} prim {} vertex {v}: got {g:?}, expected {e:?} (error {err}, diagonal {diag})",
                src.node,
                src.mesh,
                src.primitive
            );
        }
        checked += 1;
    }
    checked
}
