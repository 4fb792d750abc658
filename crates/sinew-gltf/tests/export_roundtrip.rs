//! Baked meshes exported as `.glb` load back equal. (Exported rigs, 8 influences through
//! JOINTS_1/WEIGHTS_1, are checked in `sinew-character`'s `tests/export_roundtrip.rs`: the
//! round trip and that the loaded rig skins like an f64 reference.)

use glam::Vec3;
use sinew_gltf::export::{BakedFrame, BakedPrimitive, baked_glb};
use sinew_gltf::{LoadOptions, PrimitiveMode};

#[test]
fn baked_glb_loads_back_equal() {
    let prim = |t: f32| BakedPrimitive {
        node: 3,
        mesh: 1,
        primitive: 0,
        mode: PrimitiveMode::Triangles,
        positions: vec![Vec3::ZERO, Vec3::X * t, Vec3::Y],
        normals: Some(vec![Vec3::Z; 3]),
        indices: Some(vec![0, 1, 2]),
    };
    let frames = vec![
        BakedFrame {
            time: 0.0,
            primitives: vec![prim(1.0)],
        },
        BakedFrame {
            time: 0.5,
            primitives: vec![prim(2.0)],
        },
    ];
    let bytes = baked_glb(&frames).unwrap();
    let m = sinew_gltf::from_slice(&bytes, None, "baked.glb", &LoadOptions::default()).unwrap();
    assert_eq!(m.meshes.len(), 2);
    assert_eq!(
        m.meshes[1].primitives[0].positions,
        frames[1].primitives[0].positions
    );
    assert_eq!(
        m.meshes[0].primitives[0].normals.as_ref().unwrap(),
        &vec![Vec3::Z; 3]
    );
    assert_eq!(m.scene_roots, vec![0], "scene 0 shows frame 0");
    let mut bad = frames.clone();
    bad[0].primitives[0].normals = Some(vec![Vec3::Z]);
    assert!(baked_glb(&bad).is_err());
}
