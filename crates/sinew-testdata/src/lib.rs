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

/// Splits `glb` into `dir/<stem>.gltf`, its BIN chunk as `dir/<stem> data.bin` (a URI with an
/// escaped space) and every image embedded in a buffer view as `dir/tex/imageN.<ext>`.
/// Returns the `.gltf` path.
pub fn split_glb(glb: &std::path::Path, dir: &std::path::Path) -> std::path::PathBuf {
    let bytes = std::fs::read(glb).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = &bytes[20..20 + json_len];
    let bin_at = 20 + json_len.div_ceil(4) * 4;
    let bin_len = u32::from_le_bytes(bytes[bin_at..bin_at + 4].try_into().unwrap()) as usize;
    let bin = &bytes[bin_at + 8..bin_at + 8 + bin_len];
    let mut root: serde_json::Value = serde_json::from_slice(json).unwrap();
    let stem = glb.file_stem().unwrap().to_string_lossy().into_owned();
    std::fs::create_dir_all(dir.join("tex")).unwrap();
    std::fs::write(dir.join(format!("{stem} data.bin")), bin).unwrap();
    root["buffers"][0]["uri"] = serde_json::Value::String(format!("{stem}%20data.bin"));
    let views = root["bufferViews"].clone();
    if let Some(images) = root
        .get_mut("images")
        .and_then(serde_json::Value::as_array_mut)
    {
        for (i, img) in images.iter_mut().enumerate() {
            let Some(v) = img.get("bufferView").and_then(serde_json::Value::as_u64) else {
                continue;
            };
            let view = &views[v as usize];
            let off = view
                .get("byteOffset")
                .and_then(serde_json::Value::as_u64)
                .unwrap_or(0) as usize;
            let len = view["byteLength"].as_u64().unwrap() as usize;
            let ext = if img["mimeType"] == "image/jpeg" {
                "jpg"
            } else {
                "png"
            };
            let name = format!("tex/image{i}.{ext}");
            std::fs::write(dir.join(&name), &bin[off..off + len]).unwrap();
            let o = img.as_object_mut().unwrap();
            o.remove("bufferView");
            o.remove("mimeType");
            o.insert("uri".into(), serde_json::Value::String(name));
        }
    }
    let out = dir.join(format!("{stem}.gltf"));
    std::fs::write(&out, serde_json::to_vec_pretty(&root).unwrap()).unwrap();
    out
}
