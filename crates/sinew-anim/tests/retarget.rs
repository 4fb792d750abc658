//! Retargeting onto the same skeleton (identity), onto a uniformly scaled copy (rotations
//! equal, translations scaled), onto a renamed rig through a map file; mirroring.

use glam::{Affine3A, Quat, Vec3};
use sinew_anim::mirror::{MirrorMap, mirror_clip};
use sinew_anim::retarget::{BoneMap, RetargetError, Retargeter};
use sinew_anim::{
    Clip, ClipBuilder, Interpolation, JointDef, LocalPose, RotationMode, Skeleton, Transform,
    local_to_model, sample_uncached,
};

fn tr(x: f32, y: f32, z: f32, r: Quat) -> Transform {
    Transform {
        translation: Vec3::new(x, y, z),
        rotation: r,
        scale: Vec3::ONE,
    }
}

/// A small symmetric humanoid with non-trivial rest rotations; `k` scales every rest
/// translation; `prefix` renames the joints.
fn rig(k: f32, prefix: &str) -> Skeleton {
    let n = |s: &str| format!("{prefix}{s}");
    let j = vec![
        JointDef::new(
            n("hips"),
            None,
            tr(0.0, 1.0 * k, 0.0, Quat::from_rotation_y(0.1)),
        ),
        JointDef::new(n("spine"), Some(0), tr(0.0, 0.3 * k, 0.0, Quat::IDENTITY)),
        JointDef::new(
            n("LeftArm"),
            Some(1),
            tr(0.2 * k, 0.2 * k, 0.0, Quat::from_rotation_z(-1.2)),
        ),
        JointDef::new(
            n("LeftHand"),
            Some(2),
            tr(0.0, 0.3 * k, 0.0, Quat::from_rotation_x(0.2)),
        ),
        JointDef::new(
            n("RightArm"),
            Some(1),
            tr(-0.2 * k, 0.2 * k, 0.0, Quat::from_rotation_z(1.2)),
        ),
        JointDef::new(
            n("RightHand"),
            Some(4),
            tr(0.0, 0.3 * k, 0.0, Quat::from_rotation_x(0.2)),
        ),
    ];
    Skeleton::new(j).unwrap().0
}

fn clip() -> Clip {
    let times = [0.0, 0.5, 1.0];
    ClipBuilder::new("wave")
        .translation(
            0,
            Interpolation::Linear,
            &times,
            &[
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.1, 0.95, 0.3),
                Vec3::new(0.2, 1.0, 0.6),
            ],
        )
        .rotation(
            0,
            Interpolation::Linear,
            &times,
            &[
                Quat::from_rotation_y(0.1),
                Quat::from_rotation_y(0.3),
                Quat::from_rotation_y(0.1) * Quat::from_rotation_x(0.2),
            ],
        )
        .rotation(
            2,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[
                Quat::from_rotation_z(-1.2),
                Quat::from_rotation_z(0.3) * Quat::from_rotation_x(0.5),
            ],
        )
        .rotation(
            5,
            Interpolation::Linear,
            &[0.0, 0.4, 1.0],
            &[
                Quat::from_rotation_x(0.2),
                Quat::from_rotation_y(0.9),
                Quat::from_rotation_x(-0.4),
            ],
        )
        .build()
        .unwrap()
}

/// Same rotation (either sign) within `eps` radians.
fn qeq(a: Quat, b: Quat, eps: f32) -> bool {
    sinew_math::quat::angle_between(a, b) <= eps
}

fn sample(clip: &Clip, s: &Skeleton, t: f32) -> LocalPose {
    let mut p = LocalPose::rest(s, 0);
    sample_uncached(clip, s, t, RotationMode::Slerp, &mut p).unwrap();
    p
}

fn model(s: &Skeleton, p: &LocalPose) -> Vec<Affine3A> {
    let mut m = vec![Affine3A::IDENTITY; s.len()];
    local_to_model(s, p, None, &mut m).unwrap();
    m
}

#[test]
fn same_skeleton_is_identity() {
    let s = rig(1.0, "");
    let c = clip();
    let mut r = Retargeter::new(&s, &s, &BoneMap::by_name(&s, &s)).unwrap();
    assert_eq!(r.scale(), 1.0);
    let out = r.retarget_clip(&c, "copy").unwrap();
    for i in 0..=20 {
        let t = i as f32 * 0.05;
        let (a, b) = (sample(&c, &s, t), sample(&out, &s, t));
        for j in 0..s.len() {
            assert!(
                a.translations[j].abs_diff_eq(b.translations[j], 1e-6),
                "t={t} j={j}"
            );
            assert!(qeq(a.rotations[j], b.rotations[j], 1e-6), "t={t} j={j}");
            assert!(a.scales[j].abs_diff_eq(b.scales[j], 1e-6));
        }
    }
}

#[test]
fn uniformly_scaled_copy_keeps_rotations_and_scales_translations() {
    let (s, d) = (rig(1.0, ""), rig(2.5, ""));
    let c = clip();
    let mut r = Retargeter::new(&s, &d, &BoneMap::by_name(&s, &d)).unwrap();
    assert!((r.scale() - 2.5).abs() < 1e-6);
    let out = r.retarget_clip(&c, "big").unwrap();
    for t in [0.0f32, 0.4, 0.5, 1.0] {
        let (a, b) = (sample(&c, &s, t), sample(&out, &d, t));
        for j in 0..s.len() {
            assert!(qeq(a.rotations[j], b.rotations[j], 1e-6), "t={t} j={j}");
            assert!(
                (a.translations[j] * 2.5).abs_diff_eq(b.translations[j], 1e-5),
                "t={t} j={j}"
            );
        }
        // And so every model-space position is scaled.
        let (ma, mb) = (model(&s, &a), model(&d, &b));
        for j in 0..s.len() {
            assert!(
                (Vec3::from(ma[j].translation) * 2.5).abs_diff_eq(mb[j].translation.into(), 1e-5)
            );
        }
    }
}

#[test]
fn renamed_rig_through_a_map_file() {
    let (s, d) = (rig(1.0, ""), rig(1.0, "mixamorig:"));
    assert!(BoneMap::by_name(&s, &d).pairs.is_empty());
    let text = "# source = target\nhips = mixamorig:hips\nspine=mixamorig:spine\n\nLeftArm = mixamorig:LeftArm\nLeftHand = mixamorig:LeftHand\nRightArm = mixamorig:RightArm\nRightHand = mixamorig:RightHand\n";
    let map = BoneMap::parse(&s, &d, text).unwrap();
    assert_eq!(map.pairs.len(), 6);
    let c = clip();
    let out = Retargeter::new(&s, &d, &map)
        .unwrap()
        .retarget_clip(&c, "x")
        .unwrap();
    let (a, b) = (sample(&c, &s, 0.7), sample(&out, &d, 0.7));
    assert!(
        a.rotations
            .iter()
            .zip(&b.rotations)
            .all(|(x, y)| qeq(*x, *y, 1e-6))
    );
    // Errors name the line.
    assert_eq!(
        BoneMap::parse(&s, &d, "hips = mixamorig:hips\nnope = mixamorig:spine"),
        Err(RetargetError::UnknownJoint {
            line: 2,
            name: "nope".into(),
            side: "source"
        })
    );
    assert!(matches!(
        BoneMap::parse(&s, &d, "hips mixamorig:hips"),
        Err(RetargetError::BadLine { line: 1, .. })
    ));
    assert!(matches!(
        BoneMap::parse(&s, &d, "hips = mixamorig:hips\nspine = mixamorig:hips"),
        Err(RetargetError::DuplicateTarget { .. })
    ));
    assert!(matches!(
        Retargeter::new(&s, &d, &BoneMap::default()),
        Err(RetargetError::Empty)
    ));
}

#[test]
#[allow(clippy::needless_range_loop)]
fn mirroring_reflects_model_positions_and_swaps_sides() {
    // The rig's rest rotations must be mirror-symmetric for an exact check: use one without
    // the hips' yaw.
    let mut j: Vec<JointDef> = Vec::new();
    let s0 = rig(1.0, "");
    for i in 0..s0.len() {
        let mut rest = s0.rest_transform(i).unwrap();
        if i == 0 {
            rest.rotation = Quat::IDENTITY;
        }
        j.push(JointDef::new(s0.names()[i].clone(), s0.parent(i), rest));
    }
    let s = Skeleton::new(j).unwrap().0;
    let map = MirrorMap::by_pattern(&s, &[]);
    assert_eq!(map.paired(), 4);
    assert_eq!(map.counterpart[2], 4);
    let c = clip();
    let m = mirror_clip(&s, &c, &map, Vec3::X, "mirrored").unwrap();
    let reflect = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
    for t in [0.0f32, 0.4, 0.5, 1.0] {
        let (a, b) = (model(&s, &sample(&c, &s, t)), model(&s, &sample(&m, &s, t)));
        for jnt in 0..s.len() {
            let other = map.counterpart[jnt];
            let want = reflect(Vec3::from(a[other].translation));
            assert!(
                want.abs_diff_eq(b[jnt].translation.into(), 1e-5),
                "t={t} joint {jnt}"
            );
        }
    }
    // Mirroring twice gives the clip back.
    let back = mirror_clip(&s, &m, &map, Vec3::X, "back").unwrap();
    for t in [0.0f32, 0.5, 1.0] {
        let (a, b) = (sample(&c, &s, t), sample(&back, &s, t));
        for jnt in 0..s.len() {
            assert!(qeq(a.rotations[jnt], b.rotations[jnt], 1e-5));
            assert!(a.translations[jnt].abs_diff_eq(b.translations[jnt], 1e-5));
        }
    }
}
