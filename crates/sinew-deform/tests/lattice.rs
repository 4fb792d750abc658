//! Lattice (FFD) tests: identity, an f64 Bernstein reference written here, B-spline locality,
//! normals/tangents against finite differences, parallel == serial, errors.

use glam::{DMat3, DVec3, Quat, Vec3, Vec4};
use proptest::prelude::*;
use sinew_deform::lattice::{
    INSIDE_TOLERANCE, Lattice, LatticeBasis, LatticeBinding, LatticeError, LatticeInput,
    LatticeOutput, deform, deform_par,
};

/// Small deterministic generator (xorshift), so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn vec(&mut self, a: f64, b: f64) -> Vec3 {
        Vec3::new(
            self.range(a, b) as f32,
            self.range(a, b) as f32,
            self.range(a, b) as f32,
        )
    }
    fn usize(&mut self, a: usize, b: usize) -> usize {
        a + ((b - a + 1) as f64 * self.next()) as usize % (b - a + 1)
    }
}

/// A rotated, non-uniformly scaled, translated box.
fn placement(rng: &mut Rng) -> glam::Affine3A {
    let axis = rng.vec(-1.0, 1.0).normalize_or(Vec3::Y);
    let rot = Quat::from_axis_angle(axis, rng.range(-3.0, 3.0) as f32);
    let scale = rng.vec(0.5, 2.5);
    let t = rng.vec(-2.0, 2.0);
    glam::Affine3A::from_scale_rotation_translation(scale, rot, t)
}

fn box_size(p: &glam::Affine3A) -> f64 {
    (p.matrix3 * glam::Vec3A::ONE).length() as f64
}

fn run(lattice: &Lattice, pts: &[Vec3], normals: Option<&[Vec3]>) -> (Vec3, Vec<Vec3>, Vec<Vec3>) {
    let binding = LatticeBinding::bind(lattice, pts).expect("bind");
    let mut out = vec![Vec3::ZERO; pts.len()];
    let mut out_n = vec![Vec3::ZERO; pts.len()];
    let input = LatticeInput {
        positions: pts,
        normals,
        tangents: None,
    };
    let mut output = LatticeOutput {
        positions: &mut out,
        normals: normals.map(|_| &mut out_n[..]),
        tangents: None,
    };
    deform(lattice, &binding, &input, &mut output).expect("deform");
    (Vec3::ZERO, out, out_n)
}

#[test]
fn zero_displacement_is_identity() {
    let mut rng = Rng(0x1234_5678);
    for basis in [LatticeBasis::Bernstein, LatticeBasis::BSpline] {
        for res in [[2, 2, 2], [4, 4, 4], [3, 5, 7]] {
            let pl = placement(&mut rng);
            let lattice = Lattice::new(pl, res, basis).unwrap();
            // Points inside and outside the box.
            let pts: Vec<Vec3> = (0..500)
                .map(|_| pl.transform_point3(rng.vec(-0.3, 1.3)))
                .collect();
            let normals: Vec<Vec3> = (0..500).map(|_| rng.vec(-1.0, 1.0).normalize()).collect();
            let (_, out, out_n) = run(&lattice, &pts, Some(&normals));
            for i in 0..pts.len() {
                assert!(
                    (out[i] - pts[i]).length() <= 1e-6,
                    "{basis:?} {res:?} vertex {i}"
                );
                assert!(
                    (out_n[i] - normals[i]).length() <= 1e-6,
                    "{basis:?} normal {i}"
                );
            }
        }
    }
}

/// f64 reference of Sederberg & Parry: X(s,t,u) = Σ B_i^l(s) B_j^m(t) B_k^n(u) P_ijk, with P the
/// displaced control points and (s,t,u) from the f64 inverse of the placement.
fn bernstein_reference(
    pl: &glam::Affine3A,
    res: [usize; 3],
    disp: &[Vec3],
    x: Vec3,
) -> Option<DVec3> {
    fn binom(n: usize, k: usize) -> f64 {
        (1..=k).fold(1.0, |acc, r| acc * (n + 1 - r) as f64 / r as f64)
    }
    fn b(n: usize, i: usize, s: f64) -> f64 {
        binom(n, i) * s.powi(i as i32) * (1.0 - s).powi((n - i) as i32)
    }
    let m = DMat3::from_cols(
        pl.matrix3.x_axis.as_dvec3(),
        pl.matrix3.y_axis.as_dvec3(),
        pl.matrix3.z_axis.as_dvec3(),
    );
    let t = pl.translation.as_dvec3();
    let s = m.inverse() * (x.as_dvec3() - t);
    if s.min_element() < 0.0 || s.max_element() > 1.0 {
        return None;
    }
    let [l, mm, n] = res;
    let mut acc = DVec3::ZERO;
    for k in 0..n {
        for j in 0..mm {
            for i in 0..l {
                let grid = DVec3::new(
                    i as f64 / (l - 1) as f64,
                    j as f64 / (mm - 1) as f64,
                    k as f64 / (n - 1) as f64,
                );
                let p = m * grid + t + disp[i + l * (j + mm * k)].as_dvec3();
                acc += b(l - 1, i, s.x) * b(mm - 1, j, s.y) * b(n - 1, k, s.z) * p;
            }
        }
    }
    Some(acc)
}

#[test]
fn bernstein_equals_f64_triple_sum() {
    let mut rng = Rng(0xdead_beef);
    for trial in 0..24 {
        let res = if trial % 3 == 0 {
            [4, 4, 4]
        } else {
            [rng.usize(2, 6), rng.usize(2, 6), rng.usize(2, 6)]
        };
        let pl = placement(&mut rng);
        let size = box_size(&pl);
        let mut lattice = Lattice::new(pl, res, LatticeBasis::Bernstein).unwrap();
        let disp: Vec<Vec3> = (0..lattice.len())
            .map(|_| rng.vec(-0.3, 0.3) * size as f32)
            .collect();
        lattice.set_displacements(&disp).unwrap();
        let pts: Vec<Vec3> = (0..300)
            .map(|_| pl.transform_point3(rng.vec(0.001, 0.999)))
            .collect();
        let (_, out, _) = run(&lattice, &pts, None);
        let mut checked = 0;
        for (i, p) in pts.iter().enumerate() {
            let Some(r) = bernstein_reference(&pl, res, &disp, *p) else {
                continue;
            };
            checked += 1;
            let err = (out[i].as_dvec3() - r).length() / size;
            assert!(
                err <= 1e-5,
                "trial {trial} res {res:?} vertex {i}: rel err {err}"
            );
            // The direct evaluation path agrees too.
            let direct = lattice.deform_point(*p).as_dvec3();
            assert!((direct - r).length() / size <= 1e-5);
        }
        assert!(checked > 250);
    }
}

#[test]
fn trilinear_hand_value() {
    // 2x2x2 Bernstein = trilinear: the centre moves by 1/8 of a corner's displacement.
    let mut lattice = Lattice::from_bounds(
        Vec3::ZERO,
        Vec3::splat(2.0),
        [2, 2, 2],
        LatticeBasis::Bernstein,
    )
    .unwrap();
    lattice
        .set_displacement(1, 1, 1, Vec3::new(0.8, 0.0, -1.6))
        .unwrap();
    let (_, out, _) = run(&lattice, &[Vec3::ONE, Vec3::new(2.0, 2.0, 2.0)], None);
    assert!((out[0] - Vec3::new(1.1, 1.0, 0.8)).length() < 1e-6);
    assert!((out[1] - Vec3::new(2.8, 2.0, 0.4)).length() < 1e-6);
    assert!((lattice.control_point(1, 1, 1).unwrap() - Vec3::new(2.8, 2.0, 0.4)).length() < 1e-6);
}

#[test]
fn bspline_moving_one_control_point_is_local() {
    let mut rng = Rng(42);
    let res = [6, 5, 7];
    let pl = placement(&mut rng);
    let inv = pl.inverse();
    let pts: Vec<Vec3> = (0..4000)
        .map(|_| pl.transform_point3(rng.vec(0.0, 1.0)))
        .collect();
    for (i, j, k) in [(0, 0, 0), (2, 3, 3), (5, 4, 6), (3, 0, 5)] {
        let mut lattice = Lattice::new(pl, res, LatticeBasis::BSpline).unwrap();
        let (_, before, _) = run(&lattice, &pts, None);
        lattice
            .set_displacement(i, j, k, Vec3::new(0.3, -0.2, 0.5))
            .unwrap();
        let (_, after, _) = run(&lattice, &pts, None);
        let idx = [i, j, k];
        let (mut outside, mut inside) = (0, 0);
        for v in 0..pts.len() {
            let s = inv.transform_point3(pts[v]);
            // Scaled coordinate distance to the control point's knot, per axis.
            let dist: Vec<f32> = (0..3)
                .map(|a| (s[a] * (res[a] - 1) as f32 - idx[a] as f32).abs())
                .collect();
            let moved = (after[v] - before[v]).length();
            if dist.iter().any(|&d| d > 2.0 + 1e-3) {
                outside += 1;
                assert_eq!(
                    after[v], before[v],
                    "vertex {v} outside support of ({i},{j},{k}) moved"
                );
            } else if dist.iter().all(|&d| d < 1.0) {
                inside += 1;
                assert!(
                    moved > 1e-4,
                    "vertex {v} in support of ({i},{j},{k}) did not move"
                );
            }
        }
        assert!(outside > 100 && inside > 10, "{outside} {inside}");
    }
}

/// Unit tangent-plane frames at random interior points; compares the kernel's normals and
/// tangents with finite differences of the deformed positions.
fn check_normals_fd(basis: LatticeBasis, res: [usize; 3], seed: u64) {
    let mut rng = Rng(seed);
    let pl = placement(&mut rng);
    let size = box_size(&pl) as f32;
    let mut lattice = Lattice::new(pl, res, basis).unwrap();
    let disp: Vec<Vec3> = (0..lattice.len())
        .map(|_| rng.vec(-0.08, 0.08) * size)
        .collect();
    lattice.set_displacements(&disp).unwrap();
    let h = 1e-3 * size;
    let count = 300;
    let mut centre = Vec::new();
    let mut normals = Vec::new();
    let mut tangents = Vec::new();
    let mut stencil = Vec::new();
    for _ in 0..count {
        let x = pl.transform_point3(rng.vec(0.05, 0.95));
        let e1 = rng.vec(-1.0, 1.0).normalize();
        let e2 = e1.cross(rng.vec(-1.0, 1.0)).normalize();
        let sign = if rng.next() < 0.5 { -1.0 } else { 1.0 };
        centre.push(x);
        normals.push(e1.cross(e2));
        tangents.push(e1.extend(sign));
        stencil.extend([
            x + h * e1,
            x - h * e1,
            x + 2.0 * h * e1,
            x - 2.0 * h * e1,
            x + h * e2,
            x - h * e2,
            x + 2.0 * h * e2,
            x - 2.0 * h * e2,
        ]);
    }
    let binding = LatticeBinding::bind(&lattice, &centre).unwrap();
    let mut out = vec![Vec3::ZERO; count];
    let mut out_n = vec![Vec3::ZERO; count];
    let mut out_t = vec![Vec4::ZERO; count];
    deform(
        &lattice,
        &binding,
        &LatticeInput {
            positions: &centre,
            normals: Some(&normals),
            tangents: Some(&tangents),
        },
        &mut LatticeOutput {
            positions: &mut out,
            normals: Some(&mut out_n),
            tangents: Some(&mut out_t),
        },
    )
    .unwrap();
    let (_, fd, _) = run(&lattice, &stencil, None);
    for v in 0..count {
        // Fourth-order central differences (Richardson), up to a common factor 12h.
        let f = &fd[8 * v..8 * v + 8];
        let du = 8.0 * (f[0] - f[1]) - (f[2] - f[3]);
        let dv = 8.0 * (f[4] - f[5]) - (f[6] - f[7]);
        let n_fd = du.cross(dv).normalize();
        let angle = out_n[v].angle_between(n_fd);
        assert!(
            angle <= 1e-3,
            "{basis:?} vertex {v}: normal off by {angle} rad"
        );
        let t_angle = out_t[v].truncate().angle_between(du.normalize());
        assert!(
            t_angle <= 1e-3,
            "{basis:?} vertex {v}: tangent off by {t_angle} rad"
        );
        assert!((out_n[v].length() - 1.0).abs() < 1e-5);
        assert_eq!(
            out_t[v].w, tangents[v].w,
            "no inversion here: handedness kept"
        );
    }
}

#[test]
fn normals_and_tangents_match_finite_differences() {
    check_normals_fd(LatticeBasis::BSpline, [4, 4, 4], 7);
    check_normals_fd(LatticeBasis::BSpline, [5, 3, 6], 8);
    check_normals_fd(LatticeBasis::Bernstein, [4, 4, 4], 9);
    check_normals_fd(LatticeBasis::Bernstein, [3, 5, 2], 10);
}

#[test]
fn mirrored_lattice_flips_tangent_handedness() {
    // Displacing x by −2x (a mirror through the box's x mid-plane) on a 2x2x2 trilinear
    // lattice: J = diag(−1, 1, 1).
    let mut lattice = Lattice::from_bounds(
        Vec3::splat(-1.0),
        Vec3::ONE,
        [2, 2, 2],
        LatticeBasis::Bernstein,
    )
    .unwrap();
    for k in 0..2 {
        for j in 0..2 {
            for i in 0..2 {
                let x = if i == 0 { -1.0 } else { 1.0 };
                lattice
                    .set_displacement(i, j, k, Vec3::new(-2.0 * x, 0.0, 0.0))
                    .unwrap();
            }
        }
    }
    let pts = [Vec3::new(0.5, 0.2, 0.1)];
    let n = [Vec3::new(1.0, 1.0, 0.0).normalize()];
    let t = [Vec4::new(0.0, 0.0, 1.0, 1.0)];
    let b = LatticeBinding::bind(&lattice, &pts).unwrap();
    let (mut op, mut on, mut ot) = ([Vec3::ZERO], [Vec3::ZERO], [Vec4::ZERO]);
    deform(
        &lattice,
        &b,
        &LatticeInput {
            positions: &pts,
            normals: Some(&n),
            tangents: Some(&t),
        },
        &mut LatticeOutput {
            positions: &mut op,
            normals: Some(&mut on),
            tangents: Some(&mut ot),
        },
    )
    .unwrap();
    assert!((op[0] - Vec3::new(-0.5, 0.2, 0.1)).length() < 1e-6);
    assert!((on[0] - Vec3::new(-1.0, 1.0, 0.0).normalize()).length() < 1e-6);
    assert!((ot[0] - Vec4::new(0.0, 0.0, 1.0, -1.0)).length() < 1e-6);
}

#[test]
fn outside_points_are_unchanged_and_several_meshes_share_a_lattice() {
    let mut lattice =
        Lattice::from_bounds(Vec3::ZERO, Vec3::ONE, [4, 4, 4], LatticeBasis::BSpline).unwrap();
    for idx in 0..lattice.len() {
        lattice.displacements_mut()[idx] = glam::Vec3A::new(0.1, 0.05, -0.02);
    }
    let mesh_a = [Vec3::new(0.5, 0.5, 0.5), Vec3::new(1.5, 0.5, 0.5)];
    let mesh_b = [
        Vec3::new(-0.1, 0.2, 0.2),
        Vec3::new(0.25, 0.75, 0.1),
        Vec3::splat(1.0),
    ];
    let (_, a, _) = run(&lattice, &mesh_a, None);
    let (_, b, _) = run(&lattice, &mesh_b, None);
    // A uniform displacement translates every inside point (partition of unity).
    let d = Vec3::new(0.1, 0.05, -0.02);
    assert!((a[0] - (mesh_a[0] + d)).length() < 1e-6);
    assert_eq!(a[1], mesh_a[1]);
    assert_eq!(b[0], mesh_b[0]);
    assert!((b[1] - (mesh_b[1] + d)).length() < 1e-6);
    assert!(
        (b[2] - (mesh_b[2] + d)).length() < 1e-6,
        "box boundary counts as inside"
    );
    let binding = LatticeBinding::bind(&lattice, &mesh_b).unwrap();
    assert_eq!(binding.inside(), &[false, true, true]);
}

/// The binding rule: inside within `INSIDE_TOLERANCE` of the faces (coordinates clamped into
/// the box), outside beyond it and then unchanged — positions, normals and tangents — for
/// both bases, with every control point displaced (so the box faces themselves move).
#[test]
fn binding_rule_tolerance_band_and_outside_points_unchanged() {
    let mut rng = Rng(4242);
    let eps = INSIDE_TOLERANCE;
    for (basis, res) in [
        (LatticeBasis::Bernstein, [3, 2, 4]),
        (LatticeBasis::Bernstein, [4, 4, 4]),
        (LatticeBasis::BSpline, [5, 4, 4]),
    ] {
        let place = glam::Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 1.0, 4.0),
            Quat::IDENTITY,
            Vec3::new(-1.0, 0.5, 2.0),
        );
        let mut lattice = Lattice::new(place, res, basis).unwrap();
        for d in lattice.displacements_mut() {
            *d = rng.vec(-0.3, 0.3).into();
        }
        // Box coordinates: (s, inside?) with s on x; y, z mid-box.
        let cases = [
            (0.5, true),
            (0.0, true),
            (1.0, true),
            (-0.5 * eps, true),
            (1.0 + 0.5 * eps, true),
            (-3.0 * eps, false),
            (1.0 + 3.0 * eps, false),
            (-0.25, false),
            (7.0, false),
        ];
        let pts: Vec<Vec3> = cases
            .iter()
            .map(|(s, _)| place.transform_point3(Vec3::new(*s, 0.3, 0.6)))
            .collect();
        let normals = vec![Vec3::new(0.6, 0.0, 0.8); pts.len()];
        let tangents = vec![Vec4::new(0.0, 1.0, 0.0, 1.0); pts.len()];
        let binding = LatticeBinding::bind(&lattice, &pts).unwrap();
        let (mut op, mut on, mut ot) = (
            vec![Vec3::ZERO; pts.len()],
            vec![Vec3::ZERO; pts.len()],
            vec![Vec4::ZERO; pts.len()],
        );
        deform(
            &lattice,
            &binding,
            &LatticeInput {
                positions: &pts,
                normals: Some(&normals),
                tangents: Some(&tangents),
            },
            &mut LatticeOutput {
                positions: &mut op,
                normals: Some(&mut on),
                tangents: Some(&mut ot),
            },
        )
        .unwrap();
        for (v, &(s, inside)) in cases.iter().enumerate() {
            let what = format!("{basis:?} {res:?} s = {s}");
            assert_eq!(binding.inside()[v], inside, "{what}");
            assert_eq!(lattice.bind_coords(pts[v]).is_some(), inside, "{what}");
            if inside {
                let c = binding.local_coords()[v];
                assert!(c.x >= 0.0 && c.x <= 1.0, "{what}: coordinates clamped, {c}");
                assert_eq!(Some(c), lattice.bind_coords(pts[v]), "{what}");
                // The deformation is the lattice's at the clamped point.
                let want = lattice.deform_point(pts[v]);
                assert!(
                    (op[v] - want).length() < 1e-5,
                    "{what}: {} vs {want}",
                    op[v]
                );
                assert!(
                    (op[v] - pts[v]).length() > 1e-3,
                    "{what}: inside point moved"
                );
            } else {
                assert_eq!(op[v], pts[v], "{what}: outside position unchanged");
                assert_eq!(on[v], normals[v], "{what}: outside normal unchanged");
                assert_eq!(ot[v], tangents[v], "{what}: outside tangent unchanged");
                assert_eq!(lattice.deform_point(pts[v]), pts[v], "{what}");
            }
        }
    }
}

#[test]
fn parallel_is_bit_identical_and_rebind_reuses() {
    let mut rng = Rng(99);
    for (basis, res) in [
        (LatticeBasis::BSpline, [4, 4, 4]),
        (LatticeBasis::Bernstein, [3, 4, 5]),
    ] {
        let pl = placement(&mut rng);
        let mut lattice = Lattice::new(pl, res, basis).unwrap();
        let disp: Vec<Vec3> = (0..lattice.len()).map(|_| rng.vec(-0.2, 0.2)).collect();
        lattice.set_displacements(&disp).unwrap();
        let n = 10_000;
        let pts: Vec<Vec3> = (0..n)
            .map(|_| pl.transform_point3(rng.vec(-0.1, 1.1)))
            .collect();
        let nrm: Vec<Vec3> = (0..n).map(|_| rng.vec(-1.0, 1.0).normalize()).collect();
        let tan: Vec<Vec4> = (0..n)
            .map(|_| rng.vec(-1.0, 1.0).normalize().extend(1.0))
            .collect();
        let b1 = LatticeBinding::bind(&lattice, &pts).unwrap();
        let b2 = LatticeBinding::bind_par(&lattice, &pts).unwrap();
        assert_eq!(b1, b2);
        let input = LatticeInput {
            positions: &pts,
            normals: Some(&nrm),
            tangents: Some(&tan),
        };
        let mut r1 = (
            vec![Vec3::ZERO; n],
            vec![Vec3::ZERO; n],
            vec![Vec4::ZERO; n],
        );
        let mut r2 = r1.clone();
        deform(
            &lattice,
            &b1,
            &input,
            &mut LatticeOutput {
                positions: &mut r1.0,
                normals: Some(&mut r1.1),
                tangents: Some(&mut r1.2),
            },
        )
        .unwrap();
        deform_par(
            &lattice,
            &b1,
            &input,
            &mut LatticeOutput {
                positions: &mut r2.0,
                normals: Some(&mut r2.1),
                tangents: Some(&mut r2.2),
            },
        )
        .unwrap();
        assert_eq!(r1, r2);
        // Rebinding to moved positions equals a fresh binding.
        let moved: Vec<Vec3> = pts.iter().map(|p| *p * 0.9).collect();
        let mut b3 = b1.clone();
        b3.rebind(&lattice, &moved).unwrap();
        assert_eq!(b3, LatticeBinding::bind(&lattice, &moved).unwrap());
    }
}

#[test]
fn errors_are_named() {
    assert_eq!(
        Lattice::new(glam::Affine3A::IDENTITY, [4, 1, 4], LatticeBasis::BSpline).unwrap_err(),
        LatticeError::Resolution { axis: 1, value: 1 }
    );
    let flat = glam::Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
    assert!(matches!(
        Lattice::new(flat, [2, 2, 2], LatticeBasis::Bernstein),
        Err(LatticeError::SingularPlacement { .. })
    ));
    let mut lattice =
        Lattice::from_bounds(Vec3::ZERO, Vec3::ONE, [3, 3, 3], LatticeBasis::BSpline).unwrap();
    assert!(matches!(
        lattice.set_displacement(3, 0, 0, Vec3::X),
        Err(LatticeError::ControlPointIndex { i: 3, .. })
    ));
    assert_eq!(
        lattice.set_displacements(&[Vec3::ZERO; 5]).unwrap_err(),
        LatticeError::DisplacementCount {
            expected: 27,
            got: 5
        }
    );
    assert_eq!(
        lattice.set_displacement(1, 1, 1, Vec3::NAN).unwrap_err(),
        LatticeError::NonFiniteDisplacement { index: 13 }
    );
    assert_eq!(
        LatticeBinding::bind(&lattice, &[Vec3::ZERO, Vec3::INFINITY]).unwrap_err(),
        LatticeError::NonFinitePosition { index: 1 }
    );
    let pts = [Vec3::splat(0.5); 3];
    let binding = LatticeBinding::bind(&lattice, &pts).unwrap();
    let mut out = [Vec3::ZERO; 2];
    let err = deform(
        &lattice,
        &binding,
        &LatticeInput {
            positions: &pts,
            normals: None,
            tangents: None,
        },
        &mut LatticeOutput {
            positions: &mut out,
            normals: None,
            tangents: None,
        },
    )
    .unwrap_err();
    assert_eq!(
        err,
        LatticeError::StreamLength {
            stream: "output positions",
            got: 2,
            expected: 3
        }
    );
    let mut out = [Vec3::ZERO; 3];
    let mut out_n = [Vec3::ZERO; 3];
    assert_eq!(
        deform(
            &lattice,
            &binding,
            &LatticeInput {
                positions: &pts,
                normals: None,
                tangents: None
            },
            &mut LatticeOutput {
                positions: &mut out,
                normals: Some(&mut out_n),
                tangents: None
            },
        )
        .unwrap_err(),
        LatticeError::MissingInput { stream: "normals" }
    );
    // Moving the box invalidates bindings.
    let moved = Lattice::from_bounds(
        Vec3::ZERO,
        Vec3::splat(2.0),
        [3, 3, 3],
        LatticeBasis::BSpline,
    )
    .unwrap();
    assert_eq!(
        deform(
            &moved,
            &binding,
            &LatticeInput {
                positions: &pts,
                normals: None,
                tangents: None
            },
            &mut LatticeOutput {
                positions: &mut out,
                normals: None,
                tangents: None
            },
        )
        .unwrap_err(),
        LatticeError::BindingMismatch
    );
}

proptest! {
    /// Translating every control point by the same vector translates every inside point by it
    /// (both bases are partitions of unity).
    #[test]
    fn uniform_displacement_translates(
        dx in -1.0f32..1.0, dy in -1.0f32..1.0, dz in -1.0f32..1.0,
        sx in 0.0f32..1.0, sy in 0.0f32..1.0, sz in 0.0f32..1.0,
        l in 2usize..7, m in 2usize..7, n in 2usize..7, bspline in any::<bool>(),
    ) {
        let basis = if bspline { LatticeBasis::BSpline } else { LatticeBasis::Bernstein };
        let mut lattice = Lattice::from_bounds(
            Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 3.0, 2.5), [l, m, n], basis).unwrap();
        let d = Vec3::new(dx, dy, dz);
        lattice.set_displacements(&vec![d; l * m * n]).unwrap();
        let p = Vec3::new(-1.0 + 2.0 * sx, 3.0 * sy, 2.0 + 0.5 * sz);
        let (_, out, _) = run(&lattice, &[p], None);
        prop_assert!((out[0] - (p + d)).length() < 2e-6);
    }
}

/// Angle between two directions, in radians (atan2 form: exact near 0, unlike acos).
fn angle(a: Vec3, b: Vec3) -> f32 {
    a.cross(b).length().atan2(a.dot(b))
}

#[test]
fn simd_blocks_agree_with_the_scalar_path() {
    use sinew_deform::Backend;
    use sinew_deform::lattice::deform_with;
    let mut rng = Rng(7);
    for (basis, res) in [
        (LatticeBasis::BSpline, [4, 4, 4]),
        (LatticeBasis::BSpline, [5, 6, 7]),
        (LatticeBasis::BSpline, [4, 9, 4]),
        (LatticeBasis::Bernstein, [4, 4, 4]),
    ] {
        let pl = placement(&mut rng);
        let mut lattice = Lattice::new(pl, res, basis).unwrap();
        let disp: Vec<Vec3> = (0..lattice.len()).map(|_| rng.vec(-0.3, 0.3)).collect();
        lattice.set_displacements(&disp).unwrap();
        // A coherent grid of points (most blocks share a window), then random ones, some
        // outside the box, and a tail that is not a multiple of 8.
        let mut pts: Vec<Vec3> = Vec::new();
        for k in 0..12 {
            for j in 0..12 {
                for i in 0..16 {
                    let s = Vec3::new(i as f32 / 15.0, j as f32 / 11.0, k as f32 / 11.0);
                    pts.push(pl.transform_point3(s));
                }
            }
        }
        pts.extend((0..1003).map(|_| pl.transform_point3(rng.vec(-0.1, 1.1))));
        let n = pts.len();
        let nrm: Vec<Vec3> = (0..n).map(|_| rng.vec(-1.0, 1.0).normalize()).collect();
        let tan: Vec<Vec4> = (0..n)
            .map(|i| {
                let w = if i % 3 == 0 { -1.0 } else { 1.0 };
                rng.vec(-1.0, 1.0).normalize().extend(w)
            })
            .collect();
        let binding = LatticeBinding::bind(&lattice, &pts).unwrap();
        assert!(
            binding.simd_blocks() >= 12 * 12 * 16 / 8 / 2,
            "{basis:?} {res:?}: only {} SIMD blocks",
            binding.simd_blocks()
        );
        let input = LatticeInput {
            positions: &pts,
            normals: Some(&nrm),
            tangents: Some(&tan),
        };
        let run = |backend: Backend| {
            let mut r = (
                vec![Vec3::ZERO; n],
                vec![Vec3::ZERO; n],
                vec![Vec4::ZERO; n],
            );
            deform_with(
                &lattice,
                &binding,
                &input,
                &mut LatticeOutput {
                    positions: &mut r.0,
                    normals: Some(&mut r.1),
                    tangents: Some(&mut r.2),
                },
                backend,
            )
            .unwrap();
            r
        };
        let (sp, sn, st) = run(Backend::Scalar);
        let (ap, an, at) = run(Backend::Auto);
        let size = box_size(&pl) as f32;
        for v in 0..n {
            assert!(
                (sp[v] - ap[v]).length() <= 1e-5 * size,
                "{basis:?} {res:?} vertex {v}: {} vs {}",
                sp[v],
                ap[v]
            );
            assert!(angle(sn[v], an[v]) <= 1e-4, "{basis:?} {res:?} normal {v}");
            assert!(
                angle(st[v].truncate(), at[v].truncate()) <= 1e-4,
                "{basis:?} {res:?} tangent {v}"
            );
            assert_eq!(st[v].w, at[v].w, "{basis:?} {res:?} handedness {v}");
            assert!((an[v].length() - 1.0).abs() < 1e-5);
        }
    }
}
