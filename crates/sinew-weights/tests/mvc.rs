//! Mean value coordinates: closed forms, partition of unity, linear precision, special cases.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use sinew_assets::shapes as common;

use glam::{DVec2, DVec3, Vec3};
use proptest::prelude::*;
use sinew_weights::mvc::{mvc2, mvc3};

fn square() -> Vec<DVec2> {
    vec![
        DVec2::new(0.0, 0.0),
        DVec2::new(1.0, 0.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(0.0, 1.0),
    ]
}

/// Closed form of Floater's coordinates for the unit square at its centre: by symmetry all 1/4.
/// At a general point, w_i ∝ (tan(α_{i−1}/2) + tan(α_i/2)) / r_i with the angles computed here
/// by acos (a different route from the kernel's determinant form).
fn reference_mvc2(poly: &[DVec2], x: DVec2) -> Vec<f64> {
    let n = poly.len();
    let ang = |i: usize| {
        let a = poly[i] - x;
        let b = poly[(i + 1) % n] - x;
        (a.dot(b) / (a.length() * b.length()))
            .clamp(-1.0, 1.0)
            .acos()
            * a.perp_dot(b).signum()
    };
    let mut w: Vec<f64> = (0..n)
        .map(|i| {
            ((ang((i + n - 1) % n) / 2.0).tan() + (ang(i) / 2.0).tan()) / (poly[i] - x).length()
        })
        .collect();
    let s: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= s);
    w
}

#[test]
fn square_closed_form() {
    let sq = square();
    let mut w = [0.0; 4];
    mvc2(&sq, DVec2::new(0.5, 0.5), &mut w);
    for v in w {
        assert!((v - 0.25).abs() < 1e-12, "{w:?}");
    }
    // Point (0.25, 0.5): hand-computed. Vertices (0,0),(1,0),(1,1),(0,1).
    // r0 = r3 = sqrt(0.0625+0.25) = 0.5590170, r1 = r2 = sqrt(0.5625+0.25) = 0.9013878.
    // Angles: α0 (v0→v1) = α2 (v2→v3) = atan(0.25/0.5)+atan(0.75/0.5) = 0.4636476+0.9827937 = 1.4464413,
    // α1 (v1→v2) = 2 atan(0.5/0.75) = 1.1760052, α3 (v3→v0) = 2 atan(0.5/0.25) = 2.2142974.
    let r0 = 0.3125f64.sqrt();
    let r1 = 0.8125f64.sqrt();
    let a0 = (0.5f64).atan() + (1.5f64).atan();
    let a1 = 2.0 * (0.5f64 / 0.75).atan();
    let a3 = 2.0 * (2.0f64).atan();
    let t = |a: f64| (a / 2.0).tan();
    let raw = [
        (t(a3) + t(a0)) / r0,
        (t(a0) + t(a1)) / r1,
        (t(a1) + t(a0)) / r1,
        (t(a0) + t(a3)) / r0,
    ];
    let s: f64 = raw.iter().sum();
    mvc2(&sq, DVec2::new(0.25, 0.5), &mut w);
    for i in 0..4 {
        assert!(
            (w[i] - raw[i] / s).abs() < 1e-12,
            "{i}: {} vs {}",
            w[i],
            raw[i] / s
        );
    }
}

#[test]
fn vertex_and_edge_cases() {
    let sq = square();
    let mut w = [0.0; 4];
    mvc2(&sq, DVec2::new(1.0, 1.0), &mut w);
    assert_eq!(w, [0.0, 0.0, 1.0, 0.0]);
    mvc2(&sq, DVec2::new(1.0, 0.3), &mut w);
    assert!(
        (w[1] - 0.7).abs() < 1e-12 && (w[2] - 0.3).abs() < 1e-12 && w[0] == 0.0 && w[3] == 0.0,
        "{w:?}"
    );
    // Just off the edge: continuous.
    mvc2(&sq, DVec2::new(1.0 - 1e-9, 0.3), &mut w);
    assert!(
        (w[1] - 0.7).abs() < 1e-6 && (w[2] - 0.3).abs() < 1e-6,
        "{w:?}"
    );
}

fn star() -> Vec<DVec2> {
    (0..10)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 10.0;
            let r = if i % 2 == 0 { 2.0 } else { 0.9 };
            DVec2::new(r * a.cos(), r * a.sin())
        })
        .collect()
}

proptest! {
    #[test]
    fn mvc2_linear_precision(x in -0.85f64..0.85, y in -0.85f64..0.85) {
        let poly = star();
        let p = DVec2::new(x, y);
        let mut w = vec![0.0; poly.len()];
        mvc2(&poly, p, &mut w);
        let s: f64 = w.iter().sum();
        prop_assert!((s - 1.0).abs() < 1e-9);
        let r: DVec2 = poly.iter().zip(&w).map(|(c, w)| *c * *w).sum();
        prop_assert!((r - p).length() < 1e-6 * 4.0, "{r} vs {p}");
        let reference = reference_mvc2(&poly, p);
        for (a, b) in w.iter().zip(&reference) {
            prop_assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn mvc3_linear_precision(x in -0.9f64..0.9, y in -0.9f64..0.9, z in -0.9f64..0.9) {
        let (v, t) = common::uv_sphere(1.5, 6, 8);
        let cv: Vec<DVec3> = v.iter().map(|p| p.as_dvec3()).collect();
        let p = DVec3::new(x, y, z);
        let n = cv.len();
        let (mut w, mut d, mut u) = (vec![0.0; n], vec![0.0; n], vec![DVec3::ZERO; n]);
        mvc3(&cv, &t, p, &mut w, &mut d, &mut u);
        prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let r: DVec3 = cv.iter().zip(&w).map(|(c, w)| *c * *w).sum();
        prop_assert!((r - p).length() < 1e-6 * 3.0, "{r} vs {p}");
    }
}

fn check3(cv: &[DVec3], t: &[[u32; 3]], p: DVec3, size: f64) -> Vec<f64> {
    let n = cv.len();
    let (mut w, mut d, mut u) = (vec![0.0; n], vec![0.0; n], vec![DVec3::ZERO; n]);
    mvc3(cv, t, p, &mut w, &mut d, &mut u);
    assert!(
        (w.iter().sum::<f64>() - 1.0).abs() < 1e-6,
        "sum at {p}: {w:?}"
    );
    let r: DVec3 = cv.iter().zip(&w).map(|(c, w)| *c * *w).sum();
    assert!(
        (r - p).length() <= 1e-6 * size,
        "reproduction at {p}: {r} (err {})",
        (r - p).length()
    );
    w
}

#[test]
fn mvc3_cube_centre_and_near_faces_edges() {
    let (v, t) = common::box_cage(Vec3::ZERO, Vec3::ONE);
    let cv: Vec<DVec3> = v.iter().map(|p| p.as_dvec3()).collect();
    // Centre: all corners equal by symmetry.
    let w = check3(&cv, &t, DVec3::splat(0.5), 1.0);
    // 3D MVC depend on the triangulation: corners 0 and 7 have no face diagonal (degree 3),
    // the others degree 5; the cube's symmetries that keep the diagonals give equal pairs.
    assert!((w[0] - w[7]).abs() < 1e-12, "{w:?}");
    for k in 2..7 {
        assert!((w[k] - w[1]).abs() < 1e-12, "{w:?}");
    }
    assert!(w[0] < w[1]);
    // On a face: barycentric of that face's triangle.
    let w = check3(&cv, &t, DVec3::new(0.25, 0.5, 0.0), 1.0);
    assert!(w[4..].iter().all(|x| x.abs() < 1e-12), "{w:?}");
    // On a vertex.
    let w = check3(&cv, &t, DVec3::new(1.0, 1.0, 1.0), 1.0);
    assert_eq!(w[7], 1.0);
    // Near faces and edges, inside and outside.
    for eps in [1e-3, 1e-5, 1e-7, 1e-9] {
        check3(&cv, &t, DVec3::new(0.3, 0.6, eps), 1.0);
        check3(&cv, &t, DVec3::new(0.3, 0.6, -eps), 1.0);
        check3(&cv, &t, DVec3::new(eps, 0.4, eps), 1.0); // near the edge x = z = 0
        check3(&cv, &t, DVec3::new(0.5, 0.5 + eps, 0.0), 1.0); // on the face near the diagonal edge
        check3(&cv, &t, DVec3::new(0.5, eps, 0.0), 1.0); // on the face near the cube edge
    }
    // Outside the cage: still linear precise.
    check3(&cv, &t, DVec3::new(1.5, 0.2, 0.4), 1.0);
}
