//! Exported rigs and baked meshes load back equal; 8 influences (JOINTS_1/WEIGHTS_1) round-trip.
//! (That the loaded rig skins like an f64 reference is checked on the one evaluation path, in
//! `sinew-character`'s `tests/export_roundtrip.rs`.)

use glam::{Mat4, Quat, Vec3};
use sinew_gltf::export::{
    BakedFrame, BakedPrimitive, Rig, RigChannel, RigClip, RigJoint, RigMesh, baked_glb, rig_glb,
};
use sinew_gltf::{Interpolation, LoadOptions, PrimitiveMode, Property};

/// A chain of 8 joints along +y, one unit apart; three vertices, each weighted on all 8.
fn chain_rig() -> Rig {
    let joints = (0..8)
        .map(|j| RigJoint {
            name: format!("j{j}"),
            parent: if j == 0 { None } else { Some(j - 1) },
            translation: if j == 0 { Vec3::ZERO } else { Vec3::Y },
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
        })
        .collect();
    let positions = vec![
        Vec3::new(0.5, 0.0, 0.0),
        Vec3::new(0.5, 3.5, 0.0),
        Vec3::new(-0.5, 7.0, 0.2),
    ];
    let mut jv = Vec::new();
    let mut wv = Vec::new();
    for v in 0..3 {
        for k in 0..8u16 {
            jv.push((k + v as u16) % 8);
            wv.push((k as f32 + 1.0) / 36.0);
        }
    }
    let inverse_bind = (0..8)
        .map(|j| Mat4::from_translation(Vec3::new(0.0, -(j as f32), 0.0)))
        .collect();
    let times = vec![0.0, 1.0];
    let rot: Vec<f32> = [Quat::IDENTITY, Quat::from_rotation_z(0.3)]
        .iter()
        .flat_map(|q| q.to_array())
        .collect();
    let channels = (0..8)
        .map(|j| RigChannel {
            joint: j,
            property: Property::Rotation,
            interpolation: Interpolation::Linear,
            times: times.clone(),
            values: rot.clone(),
        })
        .collect();
    Rig {
        joints,
        mesh: RigMesh {
            name: "chain".into(),
            positions,
            normals: vec![Vec3::Z; 3],
            indices: vec![0, 1, 2],
            influences: 8,
            joints: jv,
            weights: wv,
            skin_joints: (0..8).collect(),
            inverse_bind,
        },
        clips: vec![RigClip {
            name: "curl".into(),
            channels,
        }],
    }
}

#[test]
fn eight_influences_round_trip() {
    let rig = chain_rig();
    let bytes = rig_glb(&rig).unwrap();
    assert_eq!(bytes, rig_glb(&rig).unwrap(), "export is deterministic");
    let m = sinew_gltf::from_slice(&bytes, None, "chain.glb", &LoadOptions::default()).unwrap();
    let p = &m.meshes[0].primitives[0];
    assert_eq!(p.influences, 8);
    assert!(
        p.attributes.contains(&"JOINTS_1".to_string())
            && p.attributes.contains(&"WEIGHTS_1".to_string())
    );
    assert_eq!(p.joints, rig.mesh.joints);
    for (a, b) in p.weights.iter().zip(&rig.mesh.weights) {
        assert!((a - b).abs() < 1e-6);
    }
    assert_eq!(m.skins[0].inverse_bind, rig.mesh.inverse_bind);
    assert_eq!(p.max_influences(), 8);
}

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
