//! Rigid registration: exact recovery, the f64 least-squares optimum with noise (checked against
//! an independent polar-decomposition reference), weights, reflections, errors and ICP.

use glam::{DMat3, DVec3, Quat, Vec3};
use sinew_math::quat::angle_between;
use sinew_math::{IcpOptions, PointTree, RegistrationError, fit_rigid, icp};

/// xorshift64*: a tiny deterministic generator for test data.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (x >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.next()
    }
    fn vec(&mut self, s: f32) -> Vec3 {
        Vec3::new(self.range(-s, s), self.range(-s, s), self.range(-s, s))
    }
    fn rotation(&mut self) -> Quat {
        let axis = loop {
            let v = self.vec(1.0);
            if v.length() > 0.1 {
                break v.normalize();
            }
        };
        Quat::from_axis_angle(axis, self.range(-3.1, 3.1))
    }
}

#[test]
fn noiseless_random_transforms_are_recovered() {
    let mut rng = Rng(0x1234_5678);
    for _case in 0..50 {
        let r = rng.rotation();
        let t = rng.vec(10.0);
        let src: Vec<Vec3> = (0..40).map(|_| rng.vec(2.0)).collect();
        let dst: Vec<Vec3> = src.iter().map(|&p| r * p + t).collect();
        let fit = fit_rigid(&src, &dst, None).unwrap();
        assert!(
            angle_between(fit.rotation, r) < 1e-5,
            "rotation {:?} vs {:?}",
            fit.rotation,
            r
        );
        assert!(
            (fit.translation - t).length() < 1e-5 * 10.0,
            "{:?} vs {t:?}",
            fit.translation
        );
        for (p, q) in src.iter().zip(&dst) {
            assert!((fit.transform_point(*p) - *q).length() < 1e-5 * 10.0);
        }
        assert!(fit.rms < 1e-5);
        assert!(!fit.reflection && !fit.degenerate);
    }
}

/// Independent f64 reference: the optimal rotation is the orthogonal polar factor of
/// `M = Σ w (q − q̄)(p − p̄)ᵀ` (when `det M > 0`), found by Newton's iteration
/// `X ← (X + X⁻ᵀ) / 2`; then `t = q̄ − R p̄`.
fn reference_fit(src: &[Vec3], dst: &[Vec3], w: &[f64]) -> (DMat3, DVec3) {
    let ws: f64 = w.iter().sum();
    let pc = src
        .iter()
        .zip(w)
        .map(|(p, &w)| p.as_dvec3() * w)
        .sum::<DVec3>()
        / ws;
    let qc = dst
        .iter()
        .zip(w)
        .map(|(q, &w)| q.as_dvec3() * w)
        .sum::<DVec3>()
        / ws;
    let mut m = DMat3::ZERO;
    for ((p, q), &w) in src.iter().zip(dst).zip(w) {
        let (p, q) = (p.as_dvec3() - pc, q.as_dvec3() - qc);
        // Outer product q pᵀ: column j is q * p[j].
        m += DMat3::from_cols(q * p.x, q * p.y, q * p.z) * w;
    }
    assert!(m.determinant() > 0.0);
    let mut x = m;
    for _ in 0..100 {
        x = (x + x.inverse().transpose()) * 0.5;
    }
    (x, qc - x * pc)
}

fn cost(src: &[Vec3], dst: &[Vec3], w: &[f64], r: DMat3, t: DVec3) -> f64 {
    src.iter()
        .zip(dst)
        .zip(w)
        .map(|((p, q), &w)| w * (r * p.as_dvec3() + t - q.as_dvec3()).length_squared())
        .sum()
}

#[test]
fn noisy_points_match_the_f64_least_squares_optimum() {
    let mut rng = Rng(99);
    for case in 0..20 {
        let r = rng.rotation();
        let t = rng.vec(3.0);
        let n = 60;
        let src: Vec<Vec3> = (0..n).map(|_| rng.vec(1.0)).collect();
        let dst: Vec<Vec3> = src.iter().map(|&p| r * p + t + rng.vec(0.05)).collect();
        let weights: Vec<f32> = (0..n)
            .map(|_| {
                if case % 2 == 0 {
                    1.0
                } else {
                    rng.range(0.1, 3.0)
                }
            })
            .collect();
        let wd: Vec<f64> = weights.iter().map(|&w| w as f64).collect();
        let (r_ref, t_ref) = reference_fit(&src, &dst, &wd);
        let fit = fit_rigid(&src, &dst, Some(&weights)).unwrap();
        let r_fit = DMat3::from_quat(fit.rotation.as_dquat().normalize());
        let q_ref = glam::DQuat::from_mat3(&r_ref).as_quat();
        assert!(angle_between(fit.rotation, q_ref) < 2e-5, "case {case}");
        assert!(
            (fit.translation.as_dvec3() - t_ref).length() < 2e-5,
            "case {case}"
        );
        // Same cost as the optimum (to f32 rounding of the result), and the recorded rms is it.
        let c_ref = cost(&src, &dst, &wd, r_ref, t_ref);
        let c_fit = cost(&src, &dst, &wd, r_fit, fit.translation.as_dvec3());
        assert!(
            c_fit >= c_ref - 1e-9 && c_fit - c_ref < 1e-6 * c_ref.max(1.0),
            "case {case}: {c_fit} vs {c_ref}"
        );
        let ws: f64 = wd.iter().sum();
        assert!(((c_fit / ws).sqrt() - fit.rms as f64).abs() < 1e-5);
    }
}

#[test]
fn zero_weights_ignore_outliers() {
    let mut rng = Rng(7);
    let r = Quat::from_rotation_y(0.7);
    let t = Vec3::new(1.0, -2.0, 0.5);
    let src: Vec<Vec3> = (0..20).map(|_| rng.vec(1.0)).collect();
    let mut dst: Vec<Vec3> = src.iter().map(|&p| r * p + t).collect();
    dst[3] += Vec3::splat(100.0);
    let mut w = vec![1.0f32; 20];
    w[3] = 0.0;
    let fit = fit_rigid(&src, &dst, Some(&w)).unwrap();
    assert!(angle_between(fit.rotation, r) < 1e-5);
    assert!((fit.translation - t).length() < 1e-5);
}

#[test]
fn mirrored_data_gives_the_best_proper_rotation_and_flags_it() {
    let mut rng = Rng(3);
    let src: Vec<Vec3> = (0..30)
        .map(|_| rng.vec(1.0) * Vec3::new(3.0, 2.0, 1.0))
        .collect();
    // A pure reflection z → −z: no rotation reproduces it; the fit must be flagged and be the
    // best *proper* rotation: no rotation nearby (or the identity) does better.
    let dst: Vec<Vec3> = src.iter().map(|p| Vec3::new(p.x, p.y, -p.z)).collect();
    let fit = fit_rigid(&src, &dst, None).unwrap();
    assert!(fit.reflection);
    assert!((glam::Mat3::from_quat(fit.rotation).determinant() - 1.0).abs() < 1e-5);
    let w = vec![1.0f64; src.len()];
    let cost_of = |q: Quat| {
        // The optimal translation for a rotation maps centroid onto centroid.
        let r = DMat3::from_quat(q.as_dquat().normalize());
        let pc = src.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / src.len() as f64;
        let qc = dst.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / src.len() as f64;
        cost(&src, &dst, &w, r, qc - r * pc)
    };
    let best = cost_of(fit.rotation);
    assert!(best <= cost_of(Quat::IDENTITY) + 1e-9);
    for _ in 0..500 {
        let d = Quat::from_scaled_axis(rng.vec(0.05));
        assert!(best <= cost_of(d * fit.rotation) + 1e-9);
    }
}

#[test]
fn bad_input_is_an_error_naming_the_index() {
    let a = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let b = [Vec3::ZERO, Vec3::X, Vec3::new(f32::NAN, 0.0, 0.0)];
    assert_eq!(
        fit_rigid(&a, &b, None),
        Err(RegistrationError::NonFinite {
            what: "target",
            index: 2
        })
    );
    assert!(matches!(
        fit_rigid(&a, &a[..2], None),
        Err(RegistrationError::SizeMismatch { .. })
    ));
    assert_eq!(
        fit_rigid(&a, &a, Some(&[1.0, -1.0, 1.0])),
        Err(RegistrationError::NegativeWeight {
            index: 1,
            value: -1.0
        })
    );
    assert!(matches!(
        fit_rigid(&a, &a, Some(&[0.0; 3])),
        Err(RegistrationError::NoPoints { .. })
    ));
    assert!(fit_rigid(&[], &[], None).is_err());
    // Collinear points: a fit exists but the rotation about the line is not unique.
    let line = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
    assert!(fit_rigid(&line, &line, None).unwrap().degenerate);
}

#[test]
fn kd_tree_matches_brute_force() {
    let mut rng = Rng(11);
    let pts: Vec<Vec3> = (0..500).map(|_| rng.vec(5.0)).collect();
    let tree = PointTree::new(&pts).unwrap();
    for _ in 0..200 {
        let q = rng.vec(6.0);
        let (i, d2) = tree.nearest(q);
        let best = pts
            .iter()
            .map(|p| p.distance_squared(q))
            .fold(f32::INFINITY, f32::min);
        assert_eq!(d2, best);
        assert_eq!(pts[i].distance_squared(q), best);
    }
}

/// A bumpy, asymmetric surface sample (no symmetry ICP could lock onto).
fn surface(rng: &mut Rng, n: usize) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            let (u, v) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            Vec3::new(
                1.5 * u,
                v,
                0.4 * (2.0 * u).sin() * (1.0 + v) + 0.3 * u * u * v + 0.2 * v * v,
            )
        })
        .collect()
}

#[test]
fn icp_converges_from_thirty_degrees() {
    let mut rng = Rng(2024);
    let target = surface(&mut rng, 2000);
    for (k, axis) in [Vec3::Z, Vec3::X, Vec3::new(1.0, 1.0, 0.5).normalize()]
        .into_iter()
        .enumerate()
    {
        let r = Quat::from_axis_angle(axis, 30f32.to_radians());
        let t = Vec3::new(0.1, -0.05, 0.08);
        // The source is the target moved by the inverse, so ICP must find (r, t).
        let inv = r.inverse();
        let source: Vec<Vec3> = target.iter().map(|&q| inv * (q - t)).collect();
        let res = icp(&source, &target, &IcpOptions::default()).unwrap();
        assert!(res.converged, "case {k}: {res:?}");
        assert!(
            angle_between(res.fit.rotation, r) < 1e-4,
            "case {k}: {res:?}"
        );
        assert!(
            (res.fit.translation - t).length() < 1e-4,
            "case {k}: {res:?}"
        );
        assert!(res.fit.rms < 1e-4, "case {k}");
        assert_eq!(res.matched, source.len());
    }
}
