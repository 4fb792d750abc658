//! A rig exported with `sinew_gltf::export::rig_glb` (8 influences per vertex, JOINTS_1 and
//! WEIGHTS_1) loads back equal and skins on a `CharacterInstance` like an f64 reference written
//! here.
#![cfg(feature = "gltf")]

mod common;

use glam::{Mat4, Quat, Vec3};
use sinew_character::CharacterModel;
use sinew_deform::skin::SkinMethod;
use sinew_gltf::export::{Rig, RigChannel, RigClip, RigJoint, RigMesh, rig_glb};
use sinew_gltf::{Interpolation, LoadOptions, Property};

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

/// The f64 reference at clip time `t`: every joint rotated by `0.3 t` rad about z relative to its
/// parent (the clip's slerp from identity to 0.3 rad over one second), LBS of each vertex's 8
/// influences.
fn reference(rig: &Rig, t: f64) -> Vec<[f64; 3]> {
    let ang = 0.3 * t;
    let mut g = Vec::new();
    let (mut c, mut s, mut tx, mut ty) = (1.0f64, 0.0f64, 0.0f64, 0.0f64);
    for j in 0..8 {
        if j > 0 {
            // translate by (0,1) in the parent's frame
            tx += -s;
            ty += c;
        }
        let a = ang * (j + 1) as f64;
        (c, s) = (a.cos(), a.sin());
        g.push((c, s, tx, ty));
    }
    rig.mesh
        .positions
        .iter()
        .enumerate()
        .map(|(v, pos)| {
            let mut e = [0.0f64; 3];
            for k in 0..8 {
                let j = rig.mesh.joints[v * 8 + k] as usize;
                let w = rig.mesh.weights[v * 8 + k] as f64;
                let (c, s, tx, ty) = g[j];
                let (x, y) = (pos.x as f64, pos.y as f64 - j as f64);
                e[0] += w * (c * x - s * y + tx);
                e[1] += w * (s * x + c * y + ty);
                e[2] += w * pos.z as f64;
            }
            e
        })
        .collect()
}

#[test]
fn exported_eight_influence_rig_skins_like_the_reference() {
    let rig = chain_rig();
    let bytes = rig_glb(&rig).unwrap();
    let m = sinew_gltf::from_slice(&bytes, None, "chain.glb", &LoadOptions::default()).unwrap();
    let character = CharacterModel::from_gltf(&m, "chain.glb").unwrap();
    assert_eq!(character.meshes.len(), 1);
    let (_, binding) = character.meshes[0].skin.as_ref().expect("skinned");
    assert_eq!(binding.influences(), 8);
    let mut inst = common::instance(&character, Some(0), SkinMethod::Lbs);
    for t in [0.0, 0.25, 0.5, 1.0] {
        common::pose_at(&mut inst, t as f32);
        let got = &inst.meshes()[0].streams.positions;
        for (v, (g, e)) in got.iter().zip(reference(&rig, t)).enumerate() {
            for i in 0..3 {
                assert!(
                    (g[i] as f64 - e[i]).abs() < 1e-5 * 8.0,
                    "t = {t} vertex {v}: {g} vs {e:?}"
                );
            }
        }
    }
}
