//! Load + prepare of Fox.glb and CesiumMan.glb with sinew-gltf (parse, validate, decode every
//! accessor) and `sinew_character::CharacterModel::from_gltf` (skeleton, clips, skin bindings and
//! morph targets: what every character instance shares) versus `gltf::import` alone (parse +
//! buffers, no accessor decoding) on the same file, in the same criterion group.
//!
//! `cargo bench --bench gltf_load -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use sinew_gltf::gltf;
use sinew_testdata::gltf_dir as shared;

fn bench(c: &mut Criterion) {
    for rel in ["Fox/Fox.glb", "CesiumMan/CesiumMan.glb"] {
        let path = shared().join(rel);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut g = c.benchmark_group(format!("gltf_load/{name}"));
        g.bench_function("gltf_import", |b| {
            b.iter(|| std::hint::black_box(gltf::import(&path).expect("gltf::import")))
        });
        g.bench_function("sinew_load_prepare", |b| {
            b.iter(|| {
                let model = sinew_gltf::load(&path).expect("load");
                let character =
                    sinew_character::CharacterModel::from_gltf(&model, &name).expect("prepare");
                std::hint::black_box(character.meshes.len());
                std::hint::black_box(&model);
            })
        });
        g.bench_function("sinew_load", |b| {
            b.iter(|| std::hint::black_box(sinew_gltf::load(&path).expect("load")))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
