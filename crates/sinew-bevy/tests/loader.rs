//! The asset loader: a `.gltf` with external buffers and images (Fox and CesiumMan split out
//! of their `.glb`, the buffer under a URI with an escaped space, the images in a subfolder),
//! read through Bevy's asset source and handed to sinew-gltf as bytes, gives the model
//! sinew-gltf's own file path gives; a data-URI `.gltf` still loads; a missing buffer fails the
//! load naming it.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use bevy_asset::{AssetServer, Assets, Handle, LoadState};
use sinew_bevy::SinewModel;
use sinew_ecs::CharacterModel;

fn temp_root(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-bevy-loader-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(root: &Path, file: &str) -> (bevy_app::App, Handle<SinewModel>) {
    let app = common::app(root, 1);
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>(file.to_owned());
    (app, handle)
}

/// Largest coordinate difference between two models' meshes (positions, normals), and checks
/// the rig and clips agree.
fn max_mesh_diff(a: &CharacterModel, b: &CharacterModel) -> f32 {
    assert_eq!(a.meshes.len(), b.meshes.len());
    assert_eq!(a.skeleton.names(), b.skeleton.names());
    assert_eq!(a.clips.len(), b.clips.len());
    for (x, y) in a.clips.iter().zip(b.clips.iter()) {
        assert_eq!(x.name(), y.name());
        assert_eq!(x.duration(), y.duration());
    }
    let mut d = 0.0f32;
    for (m, n) in a.meshes.iter().zip(&b.meshes) {
        assert_eq!(m.positions.len(), n.positions.len());
        assert_eq!(m.indices, n.indices);
        d = d.max(common::max_dist(&m.positions, &n.positions));
        if let (Some(p), Some(q)) = (&m.normals, &n.normals) {
            d = d.max(common::max_dist(p, q));
        }
    }
    d
}

fn split_model_loads_like_sinew_gltf(glb_rel: &str, tag: &str) {
    let root = temp_root(tag);
    let stem = Path::new(glb_rel)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let gltf = sinew_testdata::split_glb(&sinew_testdata::gltf(glb_rel), &root.join(&stem));
    let (mut app, handle) = load(&root, &format!("{stem}/{stem}.gltf"));
    common::wait_loaded(&mut app, &handle);
    let assets = app.world().resource::<Assets<SinewModel>>();
    let loaded = assets.get(&handle).unwrap();
    // sinew-gltf's own path: the same .gltf read from the file system, and the .glb.
    let own = sinew_gltf::load(&gltf).unwrap();
    let own_model = CharacterModel::from_gltf(&own, &format!("{stem}.gltf")).unwrap();
    let glb_model = CharacterModel::from_gltf(
        &sinew_gltf::load(sinew_testdata::gltf(glb_rel)).unwrap(),
        &stem,
    )
    .unwrap();
    let d = max_mesh_diff(&loaded.model, &own_model);
    assert!(
        d <= 1e-6,
        "{glb_rel}: loader vs sinew-gltf's load differ by {d}"
    );
    let d = max_mesh_diff(&loaded.model, &glb_model);
    assert!(d <= 1e-6, "{glb_rel}: loader vs the .glb differ by {d}");
    // The images came through the asset source and were decoded.
    assert_eq!(*loaded.materials, own.materials, "{glb_rel}: materials");
    assert!(!loaded.materials.images.is_empty());
    assert!(loaded.materials.images.iter().all(Option::is_some));
    drop(app);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn fox_gltf_with_external_files_equals_sinew_gltf_load() {
    split_model_loads_like_sinew_gltf("Fox/Fox.glb", "fox");
}

#[test]
fn cesium_man_gltf_with_external_files_equals_sinew_gltf_load() {
    split_model_loads_like_sinew_gltf("CesiumMan/CesiumMan.glb", "cesium");
}

#[test]
fn data_uri_gltf_still_loads() {
    let dir = sinew_testdata::gltf_dir();
    let (mut app, handle) = load(&dir, "SimpleSkin/SimpleSkin.gltf");
    common::wait_loaded(&mut app, &handle);
    let loaded = app
        .world()
        .resource::<Assets<SinewModel>>()
        .get(&handle)
        .unwrap()
        .model
        .clone();
    let want = CharacterModel::from_gltf(
        &sinew_gltf::load(sinew_testdata::gltf("SimpleSkin/SimpleSkin.gltf")).unwrap(),
        "SimpleSkin.gltf",
    )
    .unwrap();
    assert!(!loaded.meshes.is_empty());
    assert_eq!(max_mesh_diff(&loaded, &want), 0.0);
}

#[test]
fn missing_buffer_fails_the_load_naming_it() {
    let root = temp_root("missing");
    sinew_testdata::split_glb(&sinew_testdata::gltf("Fox/Fox.glb"), &root.join("Fox"));
    std::fs::remove_file(root.join("Fox/Fox data.bin")).unwrap();
    let (mut app, handle) = load(&root, "Fox/Fox.gltf");
    let mut failed = None;
    for _ in 0..2000 {
        app.update();
        let server = app.world().resource::<AssetServer>();
        if let Some(LoadState::Failed(e)) = server.get_load_state(handle.id()) {
            failed = Some(e.to_string());
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let e = failed.expect("the load did not fail");
    assert!(
        e.contains("buffer 0") && e.contains("Fox%20data.bin"),
        "{e}"
    );
    drop(app);
    let _ = std::fs::remove_dir_all(&root);
}
