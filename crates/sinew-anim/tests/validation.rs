//! Clip validation: every bad input gives a named error with the track and key index.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use glam::{Quat, Vec3};
use sinew_anim::*;

#[test]
fn named_clip_errors() {
    let v2 = [Vec3::ZERO, Vec3::ONE];
    let e = ClipBuilder::new("c")
        .translation(0, Interpolation::Linear, &[], &[])
        .build()
        .unwrap_err();
    assert!(matches!(e, AnimError::NoKeys { track: 0, .. }));
    let e = ClipBuilder::new("c")
        .scale(3, Interpolation::Linear, &[0.0, 1.0], &v2)
        .translation(2, Interpolation::Linear, &[0.0, f32::NAN], &v2)
        .build()
        .unwrap_err();
    assert!(
        matches!(
            e,
            AnimError::NonFiniteTime {
                track: 1,
                key: 1,
                target: 2,
                channel: Channel::Translation,
                ..
            }
        ),
        "{e}"
    );
    let e = ClipBuilder::new("walk")
        .rotation(
            5,
            Interpolation::Linear,
            &[0.0, 1.0, 1.0],
            &[Quat::IDENTITY; 3],
        )
        .build()
        .unwrap_err();
    assert!(matches!(
        e,
        AnimError::TimesNotIncreasing {
            track: 0,
            key: 2,
            target: 5,
            ..
        }
    ));
    assert!(
        e.to_string().contains("walk")
            && e.to_string().contains("key 2")
            && e.to_string().contains("rotation"),
        "{e}"
    );
    let e = ClipBuilder::new("c")
        .translation(0, Interpolation::CubicSpline, &[0.0, 1.0], &v2)
        .build()
        .unwrap_err();
    assert!(matches!(
        e,
        AnimError::ValueCountMismatch {
            expected: 6,
            found: 2,
            keys: 2,
            ..
        }
    ));
    let e = ClipBuilder::new("c")
        .translation(
            0,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[Vec3::ZERO, Vec3::INFINITY],
        )
        .build()
        .unwrap_err();
    assert!(matches!(e, AnimError::BadValue { key: 1, .. }));
    let e = ClipBuilder::new("c")
        .rotation(
            0,
            Interpolation::Linear,
            &[0.0],
            &[Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)],
        )
        .build()
        .unwrap_err();
    assert!(matches!(
        e,
        AnimError::BadValue {
            key: 0,
            channel: Channel::Rotation,
            ..
        }
    ));
    let e = ClipBuilder::new("c")
        .translation(1, Interpolation::Linear, &[0.0], &[Vec3::ZERO])
        .translation(1, Interpolation::Step, &[0.0], &[Vec3::ZERO])
        .build()
        .unwrap_err();
    assert!(matches!(
        e,
        AnimError::DuplicateTrack {
            track: 1,
            previous: 0,
            ..
        }
    ));
    let e = ClipBuilder::new("c")
        .morph_weights(0, 3, Interpolation::Linear, &[0.0], &[0.0; 3])
        .morph_weights(2, 1, Interpolation::Linear, &[0.0], &[0.0])
        .build()
        .unwrap_err();
    assert!(matches!(e, AnimError::DuplicateTrack { .. }));
    let e = ClipBuilder::new("c")
        .translation(0, Interpolation::Linear, &[0.0, 1.0], &v2)
        .event("late", 2.0)
        .duration(1.0)
        .build()
        .unwrap_err();
    assert!(matches!(e, AnimError::BadEventTime { event: 0, .. }));
    let e = ClipBuilder::new("c")
        .translation(70_000, Interpolation::Linear, &[0.0], &[Vec3::ZERO])
        .build()
        .unwrap_err();
    assert!(matches!(e, AnimError::JointIndexTooLarge { .. }));
}

#[test]
fn sampling_checks_sizes() {
    let (sk, _) = Skeleton::new(vec![JointDef::new("a", None, Transform::IDENTITY)]).unwrap();
    let clip = ClipBuilder::new("c")
        .translation(3, Interpolation::Linear, &[0.0], &[Vec3::ZERO])
        .build()
        .unwrap();
    let mut pose = LocalPose::rest(&sk, 0);
    let mut ctx = SamplingContext::new();
    let e = sample(&clip, &sk, &mut ctx, 0.0, RotationMode::Slerp, &mut pose).unwrap_err();
    assert_eq!(
        e,
        AnimError::ClipJointOutOfRange {
            clip: "c".into(),
            joint: 3,
            count: 1
        }
    );
    let clip = ClipBuilder::new("m")
        .morph_weights(0, 2, Interpolation::Linear, &[0.0], &[0.0; 2])
        .build()
        .unwrap();
    assert!(matches!(
        sample(&clip, &sk, &mut ctx, 0.0, RotationMode::Slerp, &mut pose),
        Err(AnimError::ClipMorphOutOfRange { .. })
    ));
    let clip = ClipBuilder::new("t")
        .translation(0, Interpolation::Linear, &[0.0], &[Vec3::ZERO])
        .build()
        .unwrap();
    assert!(matches!(
        sample(
            &clip,
            &sk,
            &mut ctx,
            f32::NAN,
            RotationMode::Slerp,
            &mut pose
        ),
        Err(AnimError::BadSampleTime { .. })
    ));
    let mut small = LocalPose::identity(0, 0);
    assert!(matches!(
        sample(&clip, &sk, &mut ctx, 0.0, RotationMode::Slerp, &mut small),
        Err(AnimError::SizeMismatch { .. })
    ));
}

#[test]
fn non_unit_rotation_keys_are_normalised() {
    let clip = ClipBuilder::new("c")
        .rotation(
            0,
            Interpolation::Linear,
            &[0.0],
            &[Quat::from_xyzw(0.0, 0.0, 0.0, 3.0)],
        )
        .build()
        .unwrap();
    assert_eq!(clip.quat_values()[0], Quat::IDENTITY);
}
