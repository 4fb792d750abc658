//! `from_slice_with_resources`: a `.gltf` whose buffers and images are files, handed over by the
//! caller instead of read by Sinew, gives the same model as `load` reading them itself (and as
//! the `.glb` it was split from); the URI rules and limits are the same.

use std::path::{Path, PathBuf};

use sinew_gltf::{ErrorKind, LoadOptions, external_files, from_slice_with_resources, load};

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-gltf-resources-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Loads `gltf` through the caller path, reading what `external_files` lists from its folder.
fn load_provided(
    gltf: &Path,
    options: &LoadOptions,
) -> Result<sinew_gltf::Model, sinew_gltf::GltfError> {
    let bytes = std::fs::read(gltf).unwrap();
    let dir = gltf.parent().unwrap();
    let files = external_files(&bytes).unwrap();
    let read: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|f| (f.path.clone(), std::fs::read(dir.join(&f.path)).unwrap()))
        .collect();
    let name = gltf.file_name().unwrap().to_string_lossy().into_owned();
    from_slice_with_resources(&bytes, &name, options, &|p| {
        read.iter().find(|(k, _)| k == p).map(|(_, b)| b.clone())
    })
}

fn same_as_file_and_glb(model: &str, tag: &str) {
    let glb = sinew_testdata::gltf(model);
    let dir = temp_dir(tag);
    let gltf = sinew_testdata::split_glb(&glb, &dir);
    let from_files = load(&gltf).unwrap();
    let provided = load_provided(&gltf, &LoadOptions::default()).unwrap();
    // Everything equal, warnings and decoded images included.
    assert_eq!(provided, from_files, "{model}: provided vs read by load");
    assert!(
        provided.materials.images.iter().all(Option::is_some),
        "{model}: an image was left out"
    );
    assert!(!provided.materials.images.is_empty(), "{model}: no images");
    // And the same geometry, rig, clips and pixels as the .glb (image names differ: the URI).
    let from_glb = load(&glb).unwrap();
    assert_eq!(provided.meshes, from_glb.meshes, "{model}: meshes vs .glb");
    assert_eq!(provided.nodes, from_glb.nodes);
    assert_eq!(provided.skins, from_glb.skins);
    assert_eq!(provided.animations, from_glb.animations);
    for (a, b) in provided
        .materials
        .images
        .iter()
        .zip(&from_glb.materials.images)
    {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        assert_eq!((a.width, a.height), (b.width, b.height));
        assert!(a.rgba == b.rgba, "{model}: pixels differ from the .glb's");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fox_split_into_files_equals_load() {
    same_as_file_and_glb("Fox/Fox.glb", "fox");
}

#[test]
fn cesium_man_split_into_files_equals_load() {
    same_as_file_and_glb("CesiumMan/CesiumMan.glb", "cesium");
}

#[test]
fn subfolder_textures_of_a_real_gltf() {
    let gltf = sinew_testdata::gltf("AssetGenerator/Animation_Node/Animation_Node_00.gltf");
    let files = external_files(&std::fs::read(&gltf).unwrap()).unwrap();
    assert!(files.iter().any(|f| f.object == "buffer"));
    assert!(
        files
            .iter()
            .any(|f| f.object == "image" && f.path.starts_with("Textures/")),
        "{files:?}"
    );
    assert_eq!(
        load_provided(&gltf, &LoadOptions::default()).unwrap(),
        load(&gltf).unwrap()
    );
}

#[test]
fn data_uri_gltf_needs_no_resources() {
    let gltf = sinew_testdata::gltf("SimpleSkin/SimpleSkin.gltf");
    let bytes = std::fs::read(&gltf).unwrap();
    assert!(external_files(&bytes).unwrap().is_empty());
    let m = from_slice_with_resources(&bytes, "SimpleSkin.gltf", &LoadOptions::default(), &|p| {
        panic!("asked for {p}")
    })
    .unwrap();
    assert_eq!(m, load(&gltf).unwrap());
}

#[test]
fn missing_buffer_is_an_error_missing_image_a_warning() {
    let dir = temp_dir("missing");
    let gltf = sinew_testdata::split_glb(&sinew_testdata::gltf("Fox/Fox.glb"), &dir);
    let bytes = std::fs::read(&gltf).unwrap();
    let e = from_slice_with_resources(&bytes, "Fox.gltf", &LoadOptions::default(), &|_| None)
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::Io, "{e}");
    assert!(e.to_string().contains("Fox data.bin"), "{e}");
    // Only the buffer: the model loads, its image is left out.
    let bin = std::fs::read(dir.join("Fox data.bin")).unwrap();
    let m = from_slice_with_resources(&bytes, "Fox.gltf", &LoadOptions::default(), &|p| {
        (p == "Fox data.bin").then(|| bin.clone())
    })
    .unwrap();
    assert!(m.materials.images.iter().all(Option::is_none));
    assert_eq!(m.meshes, load(&gltf).unwrap().meshes);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn uris_are_checked_before_the_caller_is_asked() {
    for bad in ["../outside.bin", "/etc/passwd", "file:///etc/passwd"] {
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":12,"uri":"{bad}"}}],
                "bufferViews":[{{"buffer":0,"byteLength":12}}],
                "accessors":[{{"bufferView":0,"componentType":5126,"count":1,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}}],
                "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}]}}"#
        );
        let e =
            from_slice_with_resources(json.as_bytes(), "bad.gltf", &LoadOptions::default(), &|p| {
                panic!("asked for {p} (URI {bad})")
            })
            .unwrap_err();
        assert_eq!(e.kind, ErrorKind::Uri, "{bad}: {e}");
        assert!(external_files(json.as_bytes()).unwrap().is_empty());
    }
}

#[test]
fn provided_buffers_obey_the_limits() {
    let dir = temp_dir("limits");
    let gltf = sinew_testdata::split_glb(&sinew_testdata::gltf("Fox/Fox.glb"), &dir);
    let options = LoadOptions {
        max_buffer_bytes: 1000,
        ..LoadOptions::default()
    };
    let e = load_provided(&gltf, &options).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Limit, "{e}");
    let options = LoadOptions {
        max_decoded_bytes: 1000,
        ..LoadOptions::default()
    };
    let e = load_provided(&gltf, &options).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Limit, "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
