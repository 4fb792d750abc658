//! Harmonic coordinates: linear precision, harmonicity, bounds, a known Laplace solution.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use sinew_assets::shapes as common;

use glam::{DVec2, DVec3, Vec2, Vec3};
use sinew_weights::harmonic::{HarmonicCoords2, HarmonicCoords3};

#[test]
fn square_corner_coordinate_is_xy() {
    // f(x, y) = x y is harmonic and linear along every edge of the unit square, with values
    // (0, 0, 1, 0) at the corners: it is exactly the harmonic coordinate of corner (1, 1).
    let cage = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    let h = HarmonicCoords2::new(&cage, 0.0005).expect("harmonic");
    let mut w = [0.0; 4];
    let mut worst = 0.0f64;
    for &(x, y) in &[(0.5, 0.5), (0.25, 0.75), (0.1, 0.9), (0.8, 0.3), (0.6, 0.6)] {
        assert!(h.eval(Vec2::new(x as f32, y as f32), &mut w));
        worst = worst.max((w[2] - x * y).abs());
        // Symmetric corners: (1-x) y for corner 3, x (1-y) for corner 1, (1-x)(1-y) for corner 0.
        worst = worst.max((w[0] - (1.0 - x) * (1.0 - y)).abs());
    }
    assert!(worst < 2e-3, "max error vs x·y: {worst}");
}

#[test]
fn polygon_properties() {
    // An L-shaped (non-convex) cage.
    let cage = [
        Vec2::new(0.0, 0.0),
        Vec2::new(2.0, 0.0),
        Vec2::new(2.0, 1.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 2.0),
        Vec2::new(0.0, 2.0),
    ];
    let h = HarmonicCoords2::new(&cage, 0.01).expect("harmonic");
    let c: Vec<DVec2> = cage.iter().map(|p| p.as_dvec2()).collect();
    let n = h.domain.positions.len();
    assert!(n > 100);
    for v in 0..n {
        let row = h.weights.row(v);
        assert!(
            (row.iter().sum::<f64>() - 1.0).abs() < 1e-6,
            "partition at {v}"
        );
        assert!(
            row.iter().all(|&w| w > -1e-9 && w < 1.0 + 1e-9),
            "bounds at {v}: {row:?}"
        );
        let r: DVec2 = c.iter().zip(row).map(|(p, w)| *p * *w).sum();
        assert!(
            (r - h.domain.positions[v]).length() < 1e-6 * 2.0,
            "reproduction at {v}"
        );
    }
    // Cage vertex i has coordinate e_i.
    for (i, p) in cage.iter().enumerate() {
        let mut w = vec![0.0; cage.len()];
        assert!(h.eval(*p, &mut w));
        assert!((w[i] - 1.0).abs() < 1e-9, "{i}: {w:?}");
    }
    // Interior Laplacian ≈ 0.
    let l = h.laplacian();
    let mut col = vec![0.0; n];
    let mut lc = vec![0.0; n];
    for i in 0..cage.len() {
        for v in 0..n {
            col[v] = h.weights.get(v, i);
        }
        l.mul_vec(&col, &mut lc);
        for v in 0..n {
            if !h.domain.on_boundary[v] {
                assert!(lc[v].abs() < 1e-9, "Laplacian at {v}: {}", lc[v]);
            }
        }
    }
    // Points between vertices.
    let mut w = vec![0.0; cage.len()];
    for &(x, y) in &[(0.5f32, 1.5f32), (1.5, 0.5), (0.9, 0.9)] {
        assert!(h.eval(Vec2::new(x, y), &mut w));
        let r: DVec2 = c.iter().zip(&w).map(|(p, w)| *p * *w).sum();
        assert!((r - DVec2::new(x as f64, y as f64)).length() < 1e-5);
    }
    assert!(!h.eval(Vec2::new(1.5, 1.5), &mut w), "outside the L");
}

#[test]
fn one_dimensional_laplace_strip() {
    // A long thin rectangle 0..4 × 0..0.25: the coordinate sum of the two x = 4 corners solves
    // u'' = 0 with u(0) = 0, u(4) = 1 — u = x/4 (exact for P1 elements).
    let cage = [
        Vec2::new(0.0, 0.0),
        Vec2::new(4.0, 0.0),
        Vec2::new(4.0, 0.25),
        Vec2::new(0.0, 0.25),
    ];
    let h = HarmonicCoords2::new(&cage, 0.002).expect("harmonic");
    for (v, p) in h.domain.positions.iter().enumerate() {
        let u = h.weights.get(v, 1) + h.weights.get(v, 2);
        assert!((u - p.x / 4.0).abs() < 1e-9, "at {p}: {u}");
    }
}

#[test]
fn self_intersecting_and_empty_cages_are_errors() {
    let bow = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(0.0, 1.0),
    ];
    let e = HarmonicCoords2::new(&bow, 0.01).unwrap_err();
    assert!(e.to_string().contains("self-intersecting"), "{e}");
    let e = HarmonicCoords2::new(&[], 0.01).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let e = HarmonicCoords3::new(&[], &[], 16).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
}

#[test]
fn cube_cage_3d() {
    let (v, t) = common::box_cage(Vec3::ZERO, Vec3::new(2.0, 1.0, 1.0));
    let h = HarmonicCoords3::new(&v, &t, 16).expect("harmonic 3d");
    assert!(
        h.max_interior_laplacian() < 1e-9,
        "{}",
        h.max_interior_laplacian()
    );
    let c: Vec<DVec3> = v.iter().map(|p| p.as_dvec3()).collect();
    let mut w = vec![0.0; 8];
    for &p in &[
        DVec3::new(1.0, 0.5, 0.5),
        DVec3::new(0.1, 0.2, 0.9),
        DVec3::new(1.9, 0.95, 0.05),
        DVec3::new(0.7, 0.33, 0.61),
    ] {
        h.eval(p, &mut w);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{w:?}");
        let r: DVec3 = c.iter().zip(&w).map(|(a, b)| *a * *b).sum();
        assert!((r - p).length() < 1e-6 * 2.0, "at {p}: {r}");
        // Non-negative up to the grid discretisation near the cage (boundary nodes lie up to
        // one cell outside, where the MVC extension can be slightly negative).
        assert!(w.iter().all(|&x| x > -0.01), "non-negative at {p}: {w:?}");
    }
    // Deep inside: strictly positive.
    h.eval(DVec3::new(1.0, 0.5, 0.5), &mut w);
    assert!(w.iter().all(|&x| x > 0.0), "{w:?}");
}
