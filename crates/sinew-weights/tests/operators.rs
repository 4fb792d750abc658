//! Cotangent Laplacian and mass matrix against hand-computed values.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use glam::DVec3;
use sinew_weights::operators::{COT_MAX, CotanClamp, cotan_laplacian, mass_barycentric};

#[test]
fn right_triangle_by_hand() {
    // Right isosceles triangle: angle 90° at 0 (cot 0), 45° at 1 and 2 (cot 1).
    let p = [DVec3::ZERO, DVec3::X, DVec3::Y];
    let l = cotan_laplacian(&p, &[[0, 1, 2]], CotanClamp::Exact);
    // Edge (1,2) is opposite the 90° angle: 0. Edges (0,1), (0,2): ½ cot 45° = ½.
    assert!((l.get(0, 1) - 0.5).abs() < 1e-12);
    assert!((l.get(0, 2) - 0.5).abs() < 1e-12);
    assert!(l.get(1, 2).abs() < 1e-12);
    assert!((l.get(0, 0) + 1.0).abs() < 1e-12);
    assert!((l.get(1, 1) + 0.5).abs() < 1e-12);
    let m = mass_barycentric(&p, &[[0, 1, 2]]);
    for x in m {
        assert!((x - 1.0 / 6.0).abs() < 1e-12);
    }
}

#[test]
fn obtuse_pair_and_clamping() {
    // Two triangles sharing edge (0,1), both very obtuse opposite it: the summed weight is
    // negative; NonNegative clamps it to 0, Exact keeps it.
    let p = [
        DVec3::new(-1.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 0.1, 0.0),
        DVec3::new(0.0, -0.1, 0.0),
    ];
    let t = [[0, 1, 2], [1, 0, 3]];
    let exact = cotan_laplacian(&p, &t, CotanClamp::Exact);
    // Angle at 2: vectors (-1,-0.1), (1,-0.1): cot = (−1 + 0.01)/0.2 = −4.95; both sides: w = −4.95.
    assert!((exact.get(0, 1) + 4.95).abs() < 1e-9, "{}", exact.get(0, 1));
    let clamped = cotan_laplacian(&p, &t, CotanClamp::NonNegative);
    assert_eq!(clamped.get(0, 1), 0.0);
    for l in [&exact, &clamped] {
        for i in 0..4 {
            let s: f64 = (0..4).map(|j| l.get(i, j)).sum();
            assert!(s.abs() < 1e-12, "row {i} sums to {s}");
            for j in 0..4 {
                assert_eq!(l.get(i, j), l.get(j, i));
            }
        }
    }
}

#[test]
fn degenerate_triangle_is_finite() {
    let p = [DVec3::ZERO, DVec3::X, DVec3::new(2.0, 0.0, 0.0)];
    let l = cotan_laplacian(&p, &[[0, 1, 2], [0, 0, 1]], CotanClamp::Exact);
    assert!(l.values.iter().all(|v| v.is_finite()));
    assert!(l.values.iter().all(|v| v.abs() <= COT_MAX));
}

#[test]
fn linear_functions_in_kernel_at_interior_vertices() {
    // A 5×5 grid with jittered interior vertices (cotangents exact).
    let n = 5;
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let interior = i > 0 && j > 0 && i < n - 1 && j < n - 1;
            let jit = if interior {
                0.13 * ((i * 7 + j * 3) % 5) as f64 / 5.0
            } else {
                0.0
            };
            p.push(DVec3::new(i as f64 + jit, j as f64 - jit, 0.0));
        }
    }
    let mut t = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            t.push([a, a + 1, a + n as u32 + 1]);
            t.push([a, a + n as u32 + 1, a + n as u32]);
        }
    }
    let l = cotan_laplacian(&p, &t, CotanClamp::Exact);
    let f: Vec<f64> = p.iter().map(|q| 2.0 * q.x - 3.0 * q.y + 1.0).collect();
    let mut lf = vec![0.0; p.len()];
    l.mul_vec(&f, &mut lf);
    for j in 1..n - 1 {
        for i in 1..n - 1 {
            assert!(
                lf[j * n + i].abs() < 1e-10,
                "vertex ({i},{j}): {}",
                lf[j * n + i]
            );
        }
    }
}
