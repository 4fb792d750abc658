//! local→model against an f64 reference, and skinning palettes: identity at the bind pose,
//! matrices and dual quaternions agreeing on rigid joints, stretch flagged when scaled.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use glam::{Affine3A, DMat4, DQuat, DVec3, Quat, Vec3};
use sinew_anim::*;

fn skeleton(scale: Vec3) -> Skeleton {
    tree(8, scale)
}

/// A tree of `n` joints (each the child of joint `(i − 1) / 2`), joint 3 scaled by `scale`.
fn tree(n: usize, scale: Vec3) -> Skeleton {
    let joints = (0..n)
        .map(|i| {
            let f = i as f32;
            JointDef::new(
                format!("j{i}"),
                if i == 0 { None } else { Some((i - 1) / 2) },
                Transform::new(
                    Vec3::new(0.1 * f, 0.3, -0.05 * f),
                    Quat::from_euler(glam::EulerRot::XYZ, 0.2 * f, -0.1, 0.3 * f.sin()),
                    if i == 3 { scale } else { Vec3::ONE },
                ),
            )
        })
        .collect();
    Skeleton::new(joints).unwrap().0
}

fn posed(sk: &Skeleton) -> LocalPose {
    let mut p = LocalPose::rest(sk, 0);
    for j in 0..sk.len() {
        p.rotations[j] = (Quat::from_rotation_y(0.4 + j as f32) * p.rotations[j]).normalize();
        p.translations[j] += Vec3::new(0.0, 0.05 * j as f32, 0.02);
    }
    p
}

#[test]
fn local_to_model_matches_f64_reference() {
    let sk = skeleton(Vec3::new(1.5, 0.8, 1.1));
    let p = posed(&sk);
    let root =
        Affine3A::from_rotation_translation(Quat::from_rotation_z(0.7), Vec3::new(3.0, -1.0, 2.0));
    let mut out = vec![Affine3A::IDENTITY; sk.len()];
    local_to_model(&sk, &p, Some(&root), &mut out).unwrap();
    let droot =
        DMat4::from_rotation_translation(DQuat::from_rotation_z(0.7), DVec3::new(3.0, -1.0, 2.0));
    let mut reference: Vec<DMat4> = Vec::new();
    for j in 0..sk.len() {
        let l = DMat4::from_scale_rotation_translation(
            p.scales[j].as_dvec3(),
            p.rotations[j].as_dquat(),
            p.translations[j].as_dvec3(),
        );
        let m = match sk.parent(j) {
            Some(q) => reference[q] * l,
            None => droot * l,
        };
        reference.push(m);
        let got = glam::Mat4::from(out[j]).as_dmat4();
        assert!(got.abs_diff_eq(m, 1e-5), "joint {j}");
    }
    let mut short = vec![Affine3A::IDENTITY; 3];
    assert!(matches!(
        local_to_model(&sk, &p, None, &mut short),
        Err(AnimError::SizeMismatch { .. })
    ));
}

#[test]
fn rest_pose_palette_is_identity() {
    for scale in [Vec3::ONE, Vec3::new(1.5, 0.8, 1.1)] {
        let sk = skeleton(scale);
        let skin = Skin::from_rest(&sk, (0..sk.len() as u16).rev().collect()).unwrap();
        let model = sk.rest_model();
        let mut pal = SkinPalette::with_len(0);
        compute_palette(&skin, &model, &mut pal).unwrap();
        assert_eq!(pal.len(), sk.len());
        for i in 0..pal.len() {
            assert!(
                pal.matrices[i].abs_diff_eq(Affine3A::IDENTITY, 1e-5),
                "joint {i}: {:?}",
                pal.matrices[i]
            );
            assert!(pal.dual_quats[i].real.dot(Quat::IDENTITY).abs() > 1.0 - 1e-6);
            assert!(pal.dual_quats[i].translation().length() < 1e-5);
        }
        assert!(
            !pal.has_stretch,
            "bind pose has no stretch even when joints are scaled at rest"
        );
    }
}

#[test]
fn matrix_and_dual_quaternion_palettes_agree() {
    let sk = skeleton(Vec3::ONE);
    let skin = Skin::from_rest(&sk, vec![7, 1, 3, 0]).unwrap();
    let mut model = vec![Affine3A::IDENTITY; sk.len()];
    local_to_model(&sk, &posed(&sk), None, &mut model).unwrap();
    let mut pal = SkinPalette::with_len(skin.len());
    compute_palette(&skin, &model, &mut pal).unwrap();
    assert!(!pal.has_stretch);
    for i in 0..skin.len() {
        assert!(pal.dual_quats[i].is_unit(1e-5));
        for p in [
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(0.3, -1.2, 0.7),
            Vec3::splat(2.0),
        ] {
            let a = pal.matrices[i].transform_point3(p);
            let b = pal.dual_quats[i].transform_point(p);
            assert!(a.abs_diff_eq(b, 1e-5), "joint {i}: {a} vs {b}");
        }
        // And with the f64 product of model and inverse bind.
        let j = skin.joints()[i] as usize;
        let m = glam::Mat4::from(model[j]).as_dmat4()
            * glam::Mat4::from(skin.inverse_binds()[i]).as_dmat4();
        assert!(
            glam::Mat4::from(pal.matrices[i])
                .as_dmat4()
                .abs_diff_eq(m, 1e-5)
        );
    }
}

#[test]
fn scaled_joints_set_stretch() {
    let sk = skeleton(Vec3::ONE);
    let skin = Skin::from_rest(&sk, (0..sk.len() as u16).collect()).unwrap();
    for scale in [Vec3::new(2.0, 1.0, 0.5), Vec3::splat(1.7)] {
        let mut p = posed(&sk);
        p.scales[3] = scale;
        let mut model = vec![Affine3A::IDENTITY; sk.len()];
        local_to_model(&sk, &p, None, &mut model).unwrap();
        let mut pal = SkinPalette::with_len(skin.len());
        compute_palette(&skin, &model, &mut pal).unwrap();
        assert!(pal.has_stretch);
        for i in 0..skin.len() {
            assert!(pal.dual_quats[i].is_unit(1e-5));
            let s = pal.stretch[i];
            assert!(s.abs_diff_eq(s.transpose(), 1e-5), "stretch is symmetric");
            for v in [Vec3::new(0.2, 0.5, -0.4), Vec3::new(-1.0, 0.1, 0.3)] {
                let a = pal.matrices[i].transform_point3(v);
                let b = pal.dual_quats[i].transform_point(s * v);
                assert!(a.abs_diff_eq(b, 1e-4), "joint {i}, scale {scale}");
            }
        }
        // Joint 3 itself carries the scale; joints not below it stay rigid.
        assert!(
            pal.stretch[3].abs_diff_eq(glam::Mat3::from_diagonal(scale), 1e-4)
                || scale.x != scale.y
        );
        assert_eq!(pal.stretch[0], glam::Mat3::IDENTITY);
    }
}

#[test]
fn palette_errors() {
    let sk = skeleton(Vec3::ONE);
    let skin = Skin::from_rest(&sk, vec![7]).unwrap();
    let mut pal = SkinPalette::with_len(1);
    let e = compute_palette(&skin, &[Affine3A::IDENTITY; 4], &mut pal).unwrap_err();
    assert_eq!(
        e,
        AnimError::SkinJointOutOfRange {
            index: 0,
            joint: 7,
            count: 4
        }
    );
}

/// A 27-joint chain-and-branch skeleton with varied rotations: three full 8-joint blocks (the
/// SIMD path where the CPU has it) and a 3-joint tail (scalar), every entry checked against
/// the f64 product and the dual quaternion of `DualQuat::from_rigid_affine`; then one scaled
/// joint, whose block falls back to the scalar path while the others stay rigid.
#[test]
fn block_and_tail_palettes_match_the_per_joint_formulas() {
    let joints: Vec<JointDef> = (0..27)
        .map(|i| {
            let f = i as f32;
            JointDef::new(
                format!("j{i}"),
                if i == 0 { None } else { Some((i - 1) / 3) },
                Transform::new(
                    Vec3::new(0.3 * f.sin(), 0.2, -0.1 * f.cos()),
                    Quat::from_euler(glam::EulerRot::YXZ, 1.9 * f, 0.7 * f.cos(), 2.3 * f.sin()),
                    Vec3::ONE,
                ),
            )
        })
        .collect();
    let sk = Skeleton::new(joints).unwrap().0;
    let skin = Skin::from_rest(&sk, (0..27u16).rev().collect()).unwrap();
    for scaled in [None, Some(12usize)] {
        let mut p = posed(&sk);
        for j in 0..sk.len() {
            p.rotations[j] = (Quat::from_rotation_x(2.9 * j as f32) * p.rotations[j]).normalize();
        }
        if let Some(j) = scaled {
            p.scales[j] = Vec3::splat(1.5);
        }
        let mut model = vec![Affine3A::IDENTITY; sk.len()];
        local_to_model(&sk, &p, None, &mut model).unwrap();
        let mut pal = SkinPalette::with_len(0);
        compute_palette(&skin, &model, &mut pal).unwrap();
        assert_eq!(pal.has_stretch, scaled.is_some());
        for i in 0..skin.len() {
            let j = skin.joints()[i] as usize;
            let m = glam::Mat4::from(model[j]).as_dmat4()
                * glam::Mat4::from(skin.inverse_binds()[i]).as_dmat4();
            assert!(
                glam::Mat4::from(pal.matrices[i])
                    .as_dmat4()
                    .abs_diff_eq(m, 1e-5),
                "entry {i}"
            );
            let dq = pal.dual_quats[i];
            assert!(dq.is_unit(1e-5), "entry {i}");
            let rigid = pal.stretch[i].abs_diff_eq(glam::Mat3::IDENTITY, 1e-6);
            if rigid {
                let r = sinew_math::DualQuat::from_rigid_affine(&pal.matrices[i]);
                let sign = if r.real.dot(dq.real) < 0.0 { -1.0 } else { 1.0 };
                assert!(dq.real.abs_diff_eq(r.real * sign, 1e-5), "entry {i}");
                assert!(dq.dual.abs_diff_eq(r.dual * sign, 1e-5), "entry {i}");
            }
            for v in [Vec3::new(0.2, 0.5, -0.4), Vec3::new(-1.0, 0.1, 0.3)] {
                let a = pal.matrices[i].transform_point3(v);
                let b = dq.transform_point(pal.stretch[i] * v);
                assert!(a.abs_diff_eq(b, 1e-4), "entry {i}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn matrices_only_palettes_equal_the_whole_palettes_matrices() {
    // 19 joints: two 8-joint SIMD blocks and a scalar tail; a scaled joint in none, in the
    // second block (that block goes scalar) and in the tail (scaled in the pose, not at rest,
    // so the palette carries the stretch).
    for scaled in [None, Some(11), Some(17)] {
        let sk = tree(19, Vec3::ONE);
        let skin = Skin::from_rest(&sk, (0..sk.len() as u16).rev().collect()).unwrap();
        let mut pose = posed(&sk);
        if let Some(j) = scaled {
            pose.scales[j] = Vec3::new(1.4, 0.7, 1.0);
        }
        let mut model = vec![Affine3A::IDENTITY; sk.len()];
        local_to_model(&sk, &pose, None, &mut model).unwrap();
        let mut whole = SkinPalette::with_len(0);
        compute_palette_parts(&skin, &model, PaletteParts::All, &mut whole).unwrap();
        let mut only = SkinPalette::with_len(sk.len());
        compute_palette_parts(&skin, &model, PaletteParts::Matrices, &mut only).unwrap();
        for (i, (a, b)) in whole.matrices.iter().zip(&only.matrices).enumerate() {
            let (a, b) = (a.to_cols_array(), b.to_cols_array());
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "scaled {scaled:?}: matrix {i} differs: {a:?} vs {b:?}"
            );
        }
        assert_eq!(only.matrices.len(), sk.len());
        assert_eq!(whole.has_stretch, scaled.is_some());
        assert_eq!(only.has_stretch, whole.has_stretch, "scaled {scaled:?}");
        assert!(only.dual_quats.is_empty() && only.stretch.is_empty());
        // Back to whole palettes: the same values as a fresh palette.
        compute_palette_parts(&skin, &model, PaletteParts::All, &mut only).unwrap();
        assert_eq!(only, whole, "scaled {scaled:?}");
    }
}
