//! A small hand-built character shared by the integration tests: a 3-joint chain along +Y,
//! two clips (bend with events, twist) and a skinned column mesh with normals.

#![allow(dead_code)]

pub mod parity;

use std::sync::Arc;

use glam::{Quat, Vec3};
use sinew_anim::{ClipBuilder, Interpolation, JointDef, Skeleton, Skin, Transform};
use sinew_deform::skin::SkinBinding;
use sinew_ecs::{CharacterModel, MeshAsset};

/// Vertices of the column mesh.
pub const VERTS: usize = 24;

/// The test character.
pub fn chain_model() -> Arc<CharacterModel> {
    let (skeleton, _) = Skeleton::new(vec![
        JointDef::new("root", None, Transform::IDENTITY),
        JointDef::new("mid", Some(0), Transform::from_translation(Vec3::Y)),
        JointDef::new("tip", Some(1), Transform::from_translation(Vec3::Y)),
    ])
    .expect("skeleton");
    let z = |deg: f32| Quat::from_rotation_z(deg.to_radians());
    let bend = ClipBuilder::new("bend")
        .rotation(
            1,
            Interpolation::Linear,
            &[0.0, 0.5, 1.0],
            &[z(0.0), z(80.0), z(0.0)],
        )
        .rotation(2, Interpolation::Linear, &[0.0, 1.0], &[z(0.0), z(-40.0)])
        .translation(
            0,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[Vec3::ZERO, Vec3::new(0.0, 0.2, 0.0)],
        )
        .event("step", 0.25)
        .event("lift", 0.75)
        .build()
        .expect("bend clip");
    let y = |deg: f32| Quat::from_rotation_y(deg.to_radians());
    let twist = ClipBuilder::new("twist")
        .rotation(
            0,
            Interpolation::Linear,
            &[0.0, 0.4, 0.8],
            &[y(0.0), y(90.0), y(0.0)],
        )
        .rotation(1, Interpolation::Linear, &[0.0, 0.8], &[z(10.0), z(-30.0)])
        .event("turn", 0.4)
        .build()
        .expect("twist clip");
    let skin = Skin::from_rest(&skeleton, vec![0, 1, 2]).expect("skin");
    // A column of rings along y in [0, 2].
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut joints = Vec::new();
    let mut weights = Vec::new();
    for i in 0..VERTS {
        let h = 2.0 * (i / 4) as f32 / ((VERTS / 4 - 1) as f32);
        let a = (i % 4) as f32 * std::f32::consts::FRAC_PI_2;
        let n = Vec3::new(a.cos(), 0.0, a.sin());
        positions.push(n * 0.1 + Vec3::Y * h);
        normals.push(n);
        let (j0, w1) = if h < 1.0 { (0u16, h) } else { (1u16, h - 1.0) };
        joints.extend_from_slice(&[j0, j0 + 1, 0, 0]);
        weights.extend_from_slice(&[1.0 - w1, w1, 0.0, 0.0]);
    }
    let binding = SkinBinding::new(4, joints, weights, 3).expect("binding");
    let mesh = MeshAsset::new(
        "column",
        positions,
        Some(normals),
        None,
        Vec::new(),
        Some((0, binding)),
    )
    .expect("mesh");
    CharacterModel::new("chain", skeleton, vec![skin], vec![bend, twist], vec![mesh])
        .expect("model")
}
