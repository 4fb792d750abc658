//! Root motion reaches the ECS: the player extracts the root's horizontal translation and yaw,
//! Advance writes this frame's delta into `RootMotionDelta` and, with `apply`, moves the
//! character's `CharacterTransform`; the pose keeps the root at its clip-start position.

use std::f32::consts::FRAC_PI_2;

use glam::{Affine3A, Quat, Vec3};
use sinew_anim::{ClipBuilder, Interpolation, JointDef, Skeleton, Skin, Transform};
use sinew_ecs::{
    CharacterModel, CharacterTransform, MeshMode, RootMotionDelta, Runtime, RuntimeConfig,
    SpawnParams,
};

/// A root walking 2 m along +X over one second while turning 90° about +Y.
fn walker() -> std::sync::Arc<CharacterModel> {
    let (skeleton, _) = Skeleton::new(vec![
        JointDef::new("root", None, Transform::IDENTITY),
        JointDef::new("head", Some(0), Transform::from_translation(Vec3::Y)),
    ])
    .unwrap();
    let clip = ClipBuilder::new("walk")
        .translation(
            0,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[Vec3::ZERO, Vec3::new(2.0, 0.5, 0.0)],
        )
        .rotation(
            0,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[Quat::IDENTITY, Quat::from_rotation_y(FRAC_PI_2)],
        )
        .build()
        .unwrap();
    let skin = Skin::from_rest(&skeleton, vec![0, 1]).unwrap();
    CharacterModel::new("walker", skeleton, vec![skin], vec![clip], Vec::new()).unwrap()
}

#[test]
fn root_motion_moves_the_character_and_holds_the_root() {
    let model = walker();
    let mut rt = Runtime::new(RuntimeConfig {
        hz: 10.0,
        ..RuntimeConfig::default()
    })
    .unwrap();
    let a = rt
        .spawn(
            &model,
            &SpawnParams {
                meshes: MeshMode::None,
                ..SpawnParams::default()
            },
        )
        .unwrap();
    rt.player_mut(a).unwrap().set_root_motion(Some(0));
    rt.world_mut().entity_mut(a).insert(RootMotionDelta {
        apply: true,
        ..Default::default()
    });
    let mut sum = Vec3::ZERO;
    let mut yaw = 0.0;
    for frame in 1..=5 {
        rt.run_frame();
        let d = rt.world().get::<RootMotionDelta>(a).unwrap().delta;
        // 0.1 s per frame: 0.2 m along x, 9° of yaw (the 0.05 m rise stays in the pose).
        assert!(
            (d.translation - Vec3::new(0.2, 0.0, 0.0)).length() < 1e-5,
            "frame {frame}: {d:?}"
        );
        assert!(
            (d.yaw - FRAC_PI_2 / 10.0).abs() < 1e-5,
            "frame {frame}: yaw {}",
            d.yaw
        );
        sum += d.translation;
        yaw += d.yaw;
        // The pose holds the root at its clip-start horizontal position and yaw.
        let pose = rt.pose(a).unwrap();
        let t = pose.translations[0];
        assert!(
            t.x.abs() < 1e-6 && t.z.abs() < 1e-6,
            "frame {frame}: root at {t}"
        );
        assert!(
            (t.y - 0.05 * frame as f32).abs() < 1e-5,
            "frame {frame}: height {}",
            t.y
        );
        let fwd = pose.rotations[0] * Vec3::Z;
        assert!(
            (fwd - Vec3::Z).length() < 1e-5,
            "frame {frame}: root turned {fwd}"
        );
    }
    assert!((sum.x - 1.0).abs() < 1e-4 && (yaw - FRAC_PI_2 / 2.0).abs() < 1e-4);
    // The placement moved by each frame's delta, in the character's turning frame.
    let mut expect = Affine3A::IDENTITY;
    for _ in 0..5 {
        expect *= Affine3A::from_rotation_translation(
            Quat::from_rotation_y(FRAC_PI_2 / 10.0),
            Vec3::new(0.2, 0.0, 0.0),
        );
    }
    let got = rt.world().get::<CharacterTransform>(a).unwrap().0;
    assert!(
        got.abs_diff_eq(expect, 1e-4),
        "placement {got:?}, expected {expect:?}"
    );

    // Without `apply`, the delta is reported and the placement stays.
    rt.world_mut().get_mut::<RootMotionDelta>(a).unwrap().apply = false;
    rt.run_frame();
    assert!(
        rt.world()
            .get::<RootMotionDelta>(a)
            .unwrap()
            .delta
            .translation
            .x
            > 0.1
    );
    assert!(
        rt.world()
            .get::<CharacterTransform>(a)
            .unwrap()
            .0
            .abs_diff_eq(got, 0.0)
    );
}
