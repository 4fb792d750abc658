//! SE(3) paths: keys are hit exactly, every sample is a unit dual quaternion, the spline's
//! velocity (and so its speed) is continuous at the keys while sclerp's is not, and log/exp
//! invert each other and agree with `DualQuat::pow`.

use glam::{Quat, Vec3};
use sinew_math::se3::{se3_exp, se3_log};
use sinew_math::{DualQuat, Se3Interpolation, Se3Path, Se3PathError};

fn keys() -> (Vec<f32>, Vec<DualQuat>) {
    let times = vec![0.0, 0.7, 1.5, 2.0, 3.2];
    let poses = [
        (Quat::IDENTITY, Vec3::new(0.0, 1.0, 5.0)),
        (Quat::from_rotation_y(0.8), Vec3::new(3.0, 1.5, 4.0)),
        (
            Quat::from_euler(glam::EulerRot::YXZ, 1.9, -0.3, 0.1),
            Vec3::new(4.0, 2.0, 0.0),
        ),
        (Quat::from_rotation_y(2.6), Vec3::new(2.0, 1.0, -3.0)),
        (
            Quat::from_euler(glam::EulerRot::YXZ, 3.0, 0.4, 0.0),
            Vec3::new(-1.0, 0.5, -4.0),
        ),
    ];
    let dq = poses
        .iter()
        .map(|&(r, t)| DualQuat::from_rotation_translation(r, t))
        .collect();
    (times, dq)
}

fn same_transform(a: DualQuat, b: DualQuat, eps: f32) -> bool {
    let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    p.iter()
        .all(|&p| (a.transform_point(p) - b.transform_point(p)).length() <= eps)
}

#[test]
fn passes_through_every_key_exactly_and_stays_unit() {
    let (times, dq) = keys();
    for mode in [Se3Interpolation::Sclerp, Se3Interpolation::Spline] {
        let path = Se3Path::new(&times, &dq, mode).unwrap();
        for (i, (&t, k)) in times.iter().zip(&dq).enumerate() {
            let s = path.sample(t);
            // Bit-equal to the stored key, which is the input up to sign.
            assert_eq!(s, path.keys()[i]);
            assert!(same_transform(s, *k, 1e-6), "{mode:?} key {i}");
        }
        let mut t = -0.5;
        while t < 3.7 {
            let s = path.sample(t);
            assert!(s.is_unit(1e-5), "{mode:?} at {t}: {s:?}");
            t += 0.013;
        }
        // Clamped outside.
        assert_eq!(path.sample(-1.0), path.keys()[0]);
        assert_eq!(path.sample(10.0), path.keys()[4]);
    }
}

/// Body-frame velocity `log(x(t)⁻¹ x(t + h)) / h` from one side.
fn velocity(path: &Se3Path, t: f32, h: f32) -> (Vec3, Vec3) {
    let (a, b) = if h > 0.0 {
        (path.sample(t), path.sample(t + h))
    } else {
        (path.sample(t + h), path.sample(t))
    };
    let (p, v) = se3_log(a.conjugate() * b);
    (p / h.abs(), v / h.abs())
}

#[test]
fn spline_speed_is_continuous_at_the_keys() {
    let (times, dq) = keys();
    let spline = Se3Path::new(&times, &dq, Se3Interpolation::Spline).unwrap();
    let sclerp = Se3Path::new(&times, &dq, Se3Interpolation::Sclerp).unwrap();
    let h = 2e-3;
    let mut sclerp_jump = 0.0f32;
    for &t in &times[1..times.len() - 1] {
        let (wl, vl) = velocity(&spline, t, -h);
        let (wr, vr) = velocity(&spline, t, h);
        let scale = wl.length() + vl.length();
        // One-sided differences differ by O(h · acceleration); the jump itself is zero.
        assert!((wl - wr).length() < 0.02 * scale, "t={t}: {wl:?} vs {wr:?}");
        assert!((vl - vr).length() < 0.02 * scale, "t={t}: {vl:?} vs {vr:?}");
        // Translational speed in the world frame too.
        let speed = |a: f32, b: f32| {
            (spline.sample(b).translation() - spline.sample(a).translation()).length() / (b - a)
        };
        let (sl, sr) = (speed(t - h, t), speed(t, t + h));
        assert!((sl - sr).abs() < 0.02 * sl.max(sr), "t={t}: {sl} vs {sr}");
        let (cl, _) = velocity(&sclerp, t, -h);
        let (cr, _) = velocity(&sclerp, t, h);
        sclerp_jump = sclerp_jump.max((cl - cr).length() / cl.length().max(cr.length()));
    }
    // Sclerp is only C⁰: its angular velocity jumps at some key (the test's keys differ).
    assert!(sclerp_jump > 0.1, "{sclerp_jump}");
}

#[test]
fn sclerp_segments_are_screw_motions() {
    let (times, dq) = keys();
    let path = Se3Path::new(&times, &dq, Se3Interpolation::Sclerp).unwrap();
    let (a, b) = (path.keys()[1], path.keys()[2]);
    let u = 0.3;
    let t = times[1] + u * (times[2] - times[1]);
    let expect = a * (a.conjugate() * b).pow(u);
    assert!(same_transform(path.sample(t), expect, 1e-5));
}

#[test]
fn log_and_exp_invert_each_other_and_match_pow() {
    let cases = [
        (Quat::IDENTITY, Vec3::new(1.0, 2.0, 3.0)),
        (Quat::from_rotation_z(1e-4), Vec3::new(0.5, 0.0, 0.0)),
        (Quat::from_rotation_x(1.2), Vec3::new(0.0, 1.0, -2.0)),
        (
            Quat::from_axis_angle(Vec3::new(1.0, 2.0, -1.0).normalize(), 3.0),
            Vec3::new(-1.0, 0.3, 0.2),
        ),
    ];
    for (r, t) in cases {
        let d = DualQuat::from_rotation_translation(r, t);
        let (phi, v) = se3_log(d);
        assert!(same_transform(se3_exp(phi, v), d, 1e-5));
        for s in [0.25f32, 0.5, 0.9] {
            assert!(
                same_transform(se3_exp(phi * s, v * s), d.pow(s), 1e-4),
                "{r:?} {s}"
            );
        }
    }
}

#[test]
fn bad_keys_are_errors() {
    let k = DualQuat::IDENTITY;
    assert_eq!(
        Se3Path::new(&[], &[], Se3Interpolation::Spline),
        Err(Se3PathError::Empty)
    );
    assert_eq!(
        Se3Path::new(&[0.0, 0.0], &[k, k], Se3Interpolation::Spline),
        Err(Se3PathError::BadTime {
            index: 1,
            time: 0.0
        })
    );
    let bad = DualQuat {
        real: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        dual: Quat::IDENTITY,
    };
    assert_eq!(
        Se3Path::new(&[0.0, 1.0], &[k, bad], Se3Interpolation::Sclerp),
        Err(Se3PathError::BadKey { index: 1 })
    );
    // One key: constant.
    let one = Se3Path::new(&[2.0], &[k], Se3Interpolation::Spline).unwrap();
    assert_eq!(one.sample(5.0), k);
}
