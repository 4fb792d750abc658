//! Hand-computed STEP / LINEAR / CUBICSPLINE values on translation, rotation, scale and morph
//! weights, before the first key, at keys, between keys and after the last key.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use glam::{Quat, Vec3};
use sinew_anim::*;

fn skeleton(n: usize) -> Skeleton {
    let joints = (0..n)
        .map(|i| JointDef::new(format!("j{i}"), i.checked_sub(1), Transform::IDENTITY))
        .collect();
    Skeleton::new(joints).unwrap().0
}

fn at(clip: &Clip, t: f32, mode: RotationMode, morphs: usize) -> LocalPose {
    let sk = skeleton(2);
    let mut pose = LocalPose::rest(&sk, morphs);
    let mut ctx = SamplingContext::for_clip(clip);
    sample(clip, &sk, &mut ctx, t, mode, &mut pose).unwrap();
    pose
}

fn close3(a: Vec3, b: Vec3) {
    assert!(a.abs_diff_eq(b, 1e-6), "{a} != {b}");
}

/// Same rotation up to sign (quaternion double cover).
fn close_q(a: Quat, b: Quat) {
    let d = a.dot(b).abs();
    assert!(
        (1.0 - d) < 1e-6 && a.abs_diff_eq(b * a.dot(b).signum(), 1e-5),
        "{a} != {b}"
    );
}

#[test]
fn translation_step_linear_cubic() {
    let step = ClipBuilder::new("step")
        .translation(
            0,
            Interpolation::Step,
            &[0.0, 1.0, 2.0],
            &[Vec3::X, Vec3::Y, Vec3::Z],
        )
        .build()
        .unwrap();
    for (t, v) in [
        (-1.0, Vec3::X),
        (0.0, Vec3::X),
        (0.5, Vec3::X),
        (1.0, Vec3::Y),
        (1.999, Vec3::Y),
        (2.0, Vec3::Z),
        (5.0, Vec3::Z),
    ] {
        assert_eq!(
            at(&step, t, RotationMode::Slerp, 0).translations[0],
            v,
            "step at {t}"
        );
    }

    let lin = ClipBuilder::new("lin")
        .translation(
            0,
            Interpolation::Linear,
            &[1.0, 3.0],
            &[Vec3::ZERO, Vec3::new(2.0, 4.0, -6.0)],
        )
        .build()
        .unwrap();
    for (t, v) in [
        (0.0, Vec3::ZERO),
        (1.0, Vec3::ZERO),
        (2.0, Vec3::new(1.0, 2.0, -3.0)),
        (2.5, Vec3::new(1.5, 3.0, -4.5)),
        (3.0, Vec3::new(2.0, 4.0, -6.0)),
        (10.0, Vec3::new(2.0, 4.0, -6.0)),
    ] {
        close3(at(&lin, t, RotationMode::Slerp, 0).translations[0], v);
    }

    // Keys at 0 and 2 (td = 2): v0 = (1,0,0) out-tangent b0 = (1,0,0); in-tangent a1 = (0,2,0), v1 = (3,0,0).
    // p(u) = h00 v0 + td h10 b0 + h01 v1 + td h11 a1.
    // u = 1/2: h = (1/2, 1/8, 1/2, -1/8) -> (0.5 + 0.25 + 1.5, -0.5, 0) = (2.25, -0.5, 0).
    // u = 1/4: h = (0.84375, 0.140625, 0.15625, -0.046875) -> (1.59375, -0.1875, 0).
    let cub = ClipBuilder::new("cub")
        .translation(
            0,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &[
                Vec3::new(9.0, 9.0, 9.0),
                Vec3::X,
                Vec3::X,
                Vec3::new(0.0, 2.0, 0.0),
                Vec3::new(3.0, 0.0, 0.0),
                Vec3::splat(7.0),
            ],
        )
        .build()
        .unwrap();
    for (t, v) in [
        (-1.0, Vec3::X),
        (0.0, Vec3::X),
        (0.5, Vec3::new(1.59375, -0.1875, 0.0)),
        (1.0, Vec3::new(2.25, -0.5, 0.0)),
        (2.0, Vec3::new(3.0, 0.0, 0.0)),
        (3.0, Vec3::new(3.0, 0.0, 0.0)),
    ] {
        close3(at(&cub, t, RotationMode::Slerp, 0).translations[0], v);
    }
}

#[test]
fn rotation_step_linear_cubic() {
    let r90 = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    let step = ClipBuilder::new("step")
        .rotation(1, Interpolation::Step, &[0.0, 1.0], &[Quat::IDENTITY, r90])
        .build()
        .unwrap();
    assert_eq!(
        at(&step, -1.0, RotationMode::Slerp, 0).rotations[1],
        Quat::IDENTITY
    );
    assert_eq!(
        at(&step, 0.999, RotationMode::Slerp, 0).rotations[1],
        Quat::IDENTITY
    );
    assert_eq!(at(&step, 1.0, RotationMode::Slerp, 0).rotations[1], r90);
    assert_eq!(at(&step, 3.0, RotationMode::Slerp, 0).rotations[1], r90);

    // Slerp from identity to 90° about z: 45° at t = 0.5, 22.5° at 0.25 — also when the second
    // key is stored in the other hemisphere (-q), the shortest arc is taken.
    let q45 = Quat::from_xyzw(0.0, 0.0, 0.382_683_43, 0.923_879_5);
    let q22 = Quat::from_xyzw(0.0, 0.0, 0.195_090_32, 0.980_785_3);
    for second in [r90, -r90] {
        let lin = ClipBuilder::new("lin")
            .rotation(
                1,
                Interpolation::Linear,
                &[0.0, 1.0],
                &[Quat::IDENTITY, second],
            )
            .build()
            .unwrap();
        close_q(
            at(&lin, -0.5, RotationMode::Slerp, 0).rotations[1],
            Quat::IDENTITY,
        );
        close_q(
            at(&lin, 0.0, RotationMode::Slerp, 0).rotations[1],
            Quat::IDENTITY,
        );
        close_q(at(&lin, 0.5, RotationMode::Slerp, 0).rotations[1], q45);
        close_q(at(&lin, 0.25, RotationMode::Slerp, 0).rotations[1], q22);
        close_q(at(&lin, 1.0, RotationMode::Slerp, 0).rotations[1], r90);
        close_q(at(&lin, 2.0, RotationMode::Slerp, 0).rotations[1], r90);
        // nlerp equals slerp at u = 1/2; at u = 1/4 it is normalise(0.75·I + 0.25·r90)
        // = (0, 0, 0.187_365, 0.982_290) (21.6° instead of 22.5°).
        close_q(at(&lin, 0.5, RotationMode::Nlerp, 0).rotations[1], q45);
        close_q(
            at(&lin, 0.25, RotationMode::Nlerp, 0).rotations[1],
            Quat::from_xyzw(0.0, 0.0, 0.187_365, 0.982_290),
        );
    }

    // Cubic, td = 1, v0 = I with out-tangent b0 = (0,0,1,0), v1 = r90 with in-tangent 0.
    // u = 1/2: 0.5·(0,0,0,1) + 0.125·(0,0,1,0) + 0.5·(0,0,s,s) = (0,0,0.478553,0.853553),
    // normalised: (0, 0, 0.489_043, 0.872_269).
    let zero = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    let cub = ClipBuilder::new("cub")
        .rotation(
            1,
            Interpolation::CubicSpline,
            &[0.0, 1.0],
            &[
                zero,
                Quat::IDENTITY,
                Quat::from_xyzw(0.0, 0.0, 1.0, 0.0),
                zero,
                r90,
                zero,
            ],
        )
        .build()
        .unwrap();
    close_q(
        at(&cub, -1.0, RotationMode::Slerp, 0).rotations[1],
        Quat::IDENTITY,
    );
    close_q(
        at(&cub, 0.0, RotationMode::Slerp, 0).rotations[1],
        Quat::IDENTITY,
    );
    close_q(
        at(&cub, 0.5, RotationMode::Slerp, 0).rotations[1],
        Quat::from_xyzw(0.0, 0.0, 0.489_043, 0.872_269),
    );
    close_q(at(&cub, 1.0, RotationMode::Slerp, 0).rotations[1], r90);
    close_q(at(&cub, 4.0, RotationMode::Slerp, 0).rotations[1], r90);
    let q = at(&cub, 0.3, RotationMode::Slerp, 0).rotations[1];
    assert!(
        (q.length() - 1.0).abs() < 1e-6,
        "cubic rotations are normalised"
    );
}

#[test]
fn scale_step_linear_cubic() {
    let a = Vec3::ONE;
    let b = Vec3::new(3.0, 2.0, 1.0);
    let step = ClipBuilder::new("s")
        .scale(0, Interpolation::Step, &[0.5, 1.5], &[a, b])
        .build()
        .unwrap();
    assert_eq!(at(&step, 0.0, RotationMode::Slerp, 0).scales[0], a);
    assert_eq!(at(&step, 1.0, RotationMode::Slerp, 0).scales[0], a);
    assert_eq!(at(&step, 1.5, RotationMode::Slerp, 0).scales[0], b);
    let lin = ClipBuilder::new("s")
        .scale(0, Interpolation::Linear, &[0.5, 1.5], &[a, b])
        .build()
        .unwrap();
    close3(
        at(&lin, 1.0, RotationMode::Slerp, 0).scales[0],
        Vec3::new(2.0, 1.5, 1.0),
    );
    close3(
        at(&lin, 0.75, RotationMode::Slerp, 0).scales[0],
        Vec3::new(1.5, 1.25, 1.0),
    );
    close3(at(&lin, 9.0, RotationMode::Slerp, 0).scales[0], b);
    // Cubic with zero tangents is smoothstep: u = 1/4 -> h01 = 0.15625.
    let z = Vec3::ZERO;
    let cub = ClipBuilder::new("s")
        .scale(
            0,
            Interpolation::CubicSpline,
            &[0.5, 1.5],
            &[z, a, z, z, b, z],
        )
        .build()
        .unwrap();
    close3(
        at(&cub, 0.75, RotationMode::Slerp, 0).scales[0],
        a + (b - a) * 0.15625,
    );
    close3(at(&cub, 0.0, RotationMode::Slerp, 0).scales[0], a);
    close3(at(&cub, 1.5, RotationMode::Slerp, 0).scales[0], b);
    close3(at(&cub, 2.5, RotationMode::Slerp, 0).scales[0], b);
}

#[test]
fn morph_weights_and_untracked_channels() {
    let clip = ClipBuilder::new("m")
        .morph_weights(
            1,
            2,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[0.0, 1.0, 1.0, 0.0],
        )
        .morph_weights(
            0,
            1,
            Interpolation::CubicSpline,
            &[0.0, 1.0],
            &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        )
        .build()
        .unwrap();
    let p = at(&clip, 0.25, RotationMode::Slerp, 4);
    assert!((p.morph_weights[1] - 0.25).abs() < 1e-6 && (p.morph_weights[2] - 0.75).abs() < 1e-6);
    assert!((p.morph_weights[0] - 0.15625).abs() < 1e-6);
    assert_eq!(p.morph_weights[3], 0.0, "untracked weight is 0");

    // Untracked joints take the skeleton's rest pose.
    let (sk, _) = Skeleton::new(vec![
        JointDef::new(
            "a",
            None,
            Transform::from_translation(Vec3::new(1.0, 2.0, 3.0)),
        ),
        JointDef::new(
            "b",
            Some(0),
            Transform::new(Vec3::X, Quat::from_rotation_y(0.3), Vec3::splat(2.0)),
        ),
    ])
    .unwrap();
    let clip = ClipBuilder::new("t")
        .translation(0, Interpolation::Linear, &[0.0], &[Vec3::ZERO])
        .build()
        .unwrap();
    let mut pose = LocalPose::identity(2, 0);
    sample_uncached(&clip, &sk, 0.5, RotationMode::Slerp, &mut pose).unwrap();
    assert_eq!(pose.translations[0], Vec3::ZERO);
    assert_eq!(pose.transform(1), sk.rest_transform(1));
    assert_eq!(pose.rotations[0], Quat::IDENTITY);
}

/// The documented nlerp error bound: ≤ 0.0043·α³ for keys α apart (α ≤ 120°).
#[test]
fn nlerp_error_bound() {
    let sk = skeleton(1);
    for deg in [10.0f32, 30.0, 60.0, 90.0, 120.0] {
        let alpha = deg.to_radians();
        let b = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), alpha);
        let a = Quat::from_rotation_x(0.4);
        let clip = ClipBuilder::new("r")
            .rotation(0, Interpolation::Linear, &[0.0, 1.0], &[a, b * a])
            .build()
            .unwrap();
        let mut ps = LocalPose::rest(&sk, 0);
        let mut pn = LocalPose::rest(&sk, 0);
        let mut worst = 0.0f64;
        for i in 0..=200 {
            let t = i as f32 / 200.0;
            sample_uncached(&clip, &sk, t, RotationMode::Slerp, &mut ps).unwrap();
            sample_uncached(&clip, &sk, t, RotationMode::Nlerp, &mut pn).unwrap();
            let (qs, qn) = (ps.rotations[0], pn.rotations[0]);
            let qn = if qs.dot(qn) < 0.0 { -qn } else { qn };
            // Rotation angle between them: 4·asin(|qs − qn| / 2) (accurate for small angles).
            let diff = (qs - qn).length() as f64;
            worst = worst.max(4.0 * (diff / 2.0).min(1.0).asin());
        }
        let bound = 0.0043 * (alpha as f64).powi(3);
        assert!(
            worst <= bound + 1e-6,
            "α = {deg}°: error {worst} > bound {bound}"
        );
        assert!(
            worst > 0.5 * bound,
            "α = {deg}°: error {worst} far below the bound {bound}: bound is not tight"
        );
    }
}
