//! Property tests for sinew-math: quaternion log/exp/pow/slerp, dual quaternion algebra and
//! blending, polar decomposition.

use glam::{Affine3A, Mat3, Quat, Vec3, Vec4};
use proptest::prelude::*;
use sinew_math::{DualQuat, polar_decompose, quat};

fn unit_quat() -> impl Strategy<Value = Quat> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
        .prop_filter("non-degenerate", |(x, y, z, w)| {
            x * x + y * y + z * z + w * w > 0.05
        })
        .prop_map(|(x, y, z, w)| Quat::from_xyzw(x, y, z, w).normalize())
}

fn vec3(r: f32) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn rigid() -> impl Strategy<Value = DualQuat> {
    (unit_quat(), vec3(5.0)).prop_map(|(r, t)| DualQuat::from_rotation_translation(r, t))
}

fn same_rotation(a: Quat, b: Quat, eps: f32) -> bool {
    quat::angle_between(a, b) < eps
}

fn qclose(a: Quat, b: Quat, eps: f32) -> bool {
    (Vec4::from(a) - Vec4::from(b)).abs().max_element() < eps
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn log_exp_round_trip(q in unit_quat()) {
        let back = quat::exp(quat::log(q));
        prop_assert!(qclose(back, q, 2e-6), "{q:?} -> {back:?}");
    }

    #[test]
    fn exp_log_round_trip(v in vec3(3.0)) {
        // log's half angle lies in [0, π]; inside that ball exp is invertible.
        prop_assume!(v.length() < 3.1);
        let back = quat::log(quat::exp(v));
        prop_assert!((back - v).length() < 1e-4, "{v:?} -> {back:?}");
    }

    #[test]
    fn slerp_pow_equals_glam_slerp(a in unit_quat(), b in unit_quat(), t in 0.0f32..1.0) {
        prop_assume!(quat::angle_between(a, b) < 3.1);
        let mine = quat::slerp_pow(a, b, t);
        let glam = a.slerp(b, t);
        prop_assert!(same_rotation(mine, glam, 2e-3), "{mine:?} vs {glam:?}");
        // Both start from a's sign, so they agree as quaternions too.
        prop_assert!(qclose(mine, glam, 1e-3));
    }

    #[test]
    fn pow_adds_exponents(q in unit_quat(), s in -2.0f32..2.0, t in -2.0f32..2.0) {
        let lhs = quat::pow(q, s) * quat::pow(q, t);
        let rhs = quat::pow(q, s + t);
        prop_assert!(same_rotation(lhs, rhs, 1e-3));
    }

    #[test]
    fn angle_between_matches_relative_rotation(a in unit_quat(), axis in vec3(1.0), angle in 0.0f32..3.1) {
        prop_assume!(axis.length() > 0.1);
        let b = Quat::from_axis_angle(axis.normalize(), angle) * a;
        prop_assert!((quat::angle_between(a, b) - angle).abs() < 1e-3);
    }

    #[test]
    fn quat_blend_of_equal_rotations_is_that_rotation(q in unit_quat(), w in proptest::collection::vec(0.01f32..1.0, 1..8), flips in proptest::collection::vec(any::<bool>(), 8)) {
        let qs: Vec<Quat> = w.iter().zip(&flips).map(|(_, &f)| if f { -q } else { q }).collect();
        let b = quat::blend(&qs, &w);
        prop_assert!(same_rotation(b, q, 1e-3));
    }

    #[test]
    fn blended_unit_dual_quat_is_unit_rigid(dqs in proptest::collection::vec(rigid(), 1..8), w in proptest::collection::vec(0.0f32..1.0, 8)) {
        let w = &w[..dqs.len()];
        prop_assume!(w.iter().sum::<f32>() > 0.05);
        let b = DualQuat::blend(&dqs, w);
        prop_assert!(b.is_unit(1e-5), "{b:?} norm {:?}", b.norm());
        // Rigid: the affine form is orthonormal with det 1, and it preserves distances.
        let a = b.to_affine();
        let m = Mat3::from(a.matrix3);
        prop_assert!((m.transpose() * m).abs_diff_eq(Mat3::IDENTITY, 1e-5));
        prop_assert!((m.determinant() - 1.0).abs() < 1e-5);
        let p = Vec3::new(0.3, -1.2, 2.0);
        let q = Vec3::new(-0.7, 0.4, 1.1);
        let d0 = (p - q).length();
        let d1 = (b.transform_point(p) - b.transform_point(q)).length();
        prop_assert!((d0 - d1).abs() < 1e-4);
        prop_assert!((b.transform_point(p) - a.transform_point3(p)).length() < 1e-4);
    }

    #[test]
    fn sclerp_endpoints(a in rigid(), b in rigid()) {
        prop_assume!(a.real.dot(b.real).abs() > 0.02);
        let p = Vec3::new(0.5, 1.0, -0.25);
        let s0 = DualQuat::sclerp(a, b, 0.0);
        let s1 = DualQuat::sclerp(a, b, 1.0);
        prop_assert!((s0.transform_point(p) - a.transform_point(p)).length() < 1e-4);
        prop_assert!((s1.transform_point(p) - b.transform_point(p)).length() < 2e-4,
            "{:?} vs {:?}", s1.transform_point(p), b.transform_point(p));
        prop_assert!(same_rotation(s0.real, a.real, 1e-3));
        prop_assert!(same_rotation(s1.real, b.real, 1e-3));
    }

    #[test]
    fn sclerp_is_rigid_and_halves_compose(a in rigid(), b in rigid()) {
        prop_assume!(a.real.dot(b.real).abs() > 0.02);
        let h = DualQuat::sclerp(a, b, 0.5);
        prop_assert!(h.is_unit(1e-5));
        // a (a* b)^½ (a* b)^½ = b: the half step from a, applied twice relative to a, reaches b.
        let rel = a.conjugate() * h;
        let p = Vec3::new(-0.3, 0.2, 0.9);
        let twice = (a * rel * rel).transform_point(p);
        prop_assert!((twice - b.transform_point(p)).length() < 5e-4, "{twice:?} vs {:?}", b.transform_point(p));
    }

    #[test]
    fn dual_quat_composition_matches_matrices(a in rigid(), b in rigid(), p in vec3(3.0)) {
        let dq = (a * b).transform_point(p);
        let m = (a.to_affine() * b.to_affine()).transform_point3(p);
        prop_assert!((dq - m).length() < 1e-4);
        let inv = (a * a.conjugate()).transform_point(p);
        prop_assert!((inv - p).length() < 1e-4);
    }

    #[test]
    fn affine_round_trip(r in unit_quat(), t in vec3(5.0)) {
        let a = Affine3A::from_rotation_translation(r, t);
        let dq = DualQuat::from_rigid_affine(&a);
        prop_assert!(dq.to_affine().abs_diff_eq(a, 1e-5));
        prop_assert!((dq.translation() - t).length() < 1e-5);
    }

    #[test]
    fn polar_reconstructs(m in proptest::array::uniform9(-2.0f32..2.0)) {
        let m = Mat3::from_cols_array(&m);
        let (r, s) = polar_decompose(m);
        let rm = Mat3::from_quat(r);
        prop_assert!((rm * s).abs_diff_eq(m, 2e-5), "{m:?}");
        prop_assert!(s.abs_diff_eq(s.transpose(), 1e-6));
        prop_assert!((rm.determinant() - 1.0).abs() < 1e-5);
        if m.determinant() > 1e-3 {
            // Proper matrices have a positive-definite stretch.
            let v = Vec3::new(0.3, -0.8, 0.5);
            prop_assert!(v.dot(s * v) > 0.0);
        }
    }

    #[test]
    fn polar_of_rotation_scale(r in unit_quat(), sc in (0.2f32..3.0, 0.2f32..3.0, 0.2f32..3.0)) {
        let d = Mat3::from_diagonal(Vec3::new(sc.0, sc.1, sc.2));
        let (r2, s) = polar_decompose(Mat3::from_quat(r) * d);
        prop_assert!(same_rotation(r, r2, 1e-3));
        prop_assert!(s.abs_diff_eq(d, 1e-4));
    }
}
