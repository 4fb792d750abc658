//! Every model in the shared folder loads, and what it holds matches the gltf crate's view of it.

mod common;

#[test]
fn every_shared_model_loads() {
    let models = common::all_models();
    assert!(
        models.len() >= 40,
        "expected the whole shared set, found {}",
        models.len()
    );
    let mut failures = Vec::new();
    for path in &models {
        match sinew_gltf::load(path) {
            Ok(m) => {
                // Cross-check counts with the gltf crate's own import of the same file.
                let (doc, _, _) = gltf::import(path).expect("gltf::import");
                assert_eq!(m.nodes.len(), doc.nodes().count(), "{}", path.display());
                assert_eq!(m.meshes.len(), doc.meshes().count(), "{}", path.display());
                assert_eq!(m.skins.len(), doc.skins().count(), "{}", path.display());
                assert_eq!(
                    m.animations.len(),
                    doc.animations().count(),
                    "{}",
                    path.display()
                );
                for (mesh, dm) in m.meshes.iter().zip(doc.meshes()) {
                    for (p, dp) in mesh.primitives.iter().zip(dm.primitives()) {
                        let n = dp.get(&gltf::Semantic::Positions).map_or(0, |a| a.count());
                        assert_eq!(p.vertex_count(), n, "{}", path.display());
                        assert_eq!(p.targets.len(), dp.morph_targets().count());
                    }
                }
            }
            Err(e) => failures.push(e.to_string()),
        }
    }
    assert!(
        failures.is_empty(),
        "models failed to load:\n{}",
        failures.join("\n")
    );
}

#[test]
fn asset_generator_is_included() {
    let n = common::all_models()
        .iter()
        .filter(|p| p.to_string_lossy().contains("AssetGenerator"))
        .count();
    assert!(n >= 25, "AssetGenerator models found: {n}");
}

#[test]
fn accessor_values_match_the_gltf_reader() {
    for rel in [
        "Fox/Fox.glb",
        "CesiumMan/CesiumMan.glb",
        "SimpleSkin/SimpleSkin.gltf",
        "AssetGenerator/Animation_SkinType/Animation_SkinType_01.gltf",
    ] {
        let path = common::model(rel);
        let m = sinew_gltf::load(&path).unwrap();
        let (doc, buffers, _) = gltf::import(&path).unwrap();
        for (mesh, dm) in m.meshes.iter().zip(doc.meshes()) {
            for (p, dp) in mesh.primitives.iter().zip(dm.primitives()) {
                let r = dp.reader(|b| Some(&buffers[b.index()]));
                let pos: Vec<[f32; 3]> = r.read_positions().unwrap().collect();
                assert_eq!(pos.len(), p.positions.len());
                for (a, b) in pos.iter().zip(&p.positions) {
                    assert_eq!(*a, b.to_array(), "{rel}");
                }
                if let Some(j) = r.read_joints(0) {
                    let w: Vec<[f32; 4]> = r.read_weights(0).unwrap().into_f32().collect();
                    for (v, (jj, ww)) in j.into_u16().zip(w).enumerate() {
                        let sum: f32 = ww.iter().sum();
                        for c in 0..4 {
                            if ww[c] > 0.0 {
                                assert_eq!(p.joints[v * 4 + c], jj[c], "{rel} vertex {v}");
                            }
                            assert!(
                                (p.weights[v * 4 + c] - ww[c] / sum).abs() < 1e-6,
                                "{rel} vertex {v}"
                            );
                        }
                    }
                }
            }
        }
    }
}
