//! Cage binding end to end: coordinates from sinew-weights, deformation by sinew-deform.
//! Affine cage motions must move bound points by the same affine map (linear precision +
//! partition of unity), and translations must survive pruning exactly.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use sinew_assets::shapes as common;

use glam::{Affine3A, Mat3, Vec3};
use sinew_deform::cage::deform;
use sinew_weights::cage::{CageCoordinates, bind_cage};

#[test]
fn affine_cage_motion_is_reproduced() {
    let (cv, ct) = common::uv_sphere(1.0, 8, 12);
    let pts: Vec<Vec3> = (0..300)
        .map(|i| {
            let f = i as f32;
            Vec3::new(
                (f * 0.37).sin(),
                (f * 0.91).cos(),
                (f * 0.53).sin() * (f * 0.11).cos(),
            ) * 0.6
        })
        .collect();
    let a = Affine3A::from_mat3_translation(
        Mat3::from_cols(
            Vec3::new(1.2, 0.1, 0.0),
            Vec3::new(-0.2, 0.9, 0.3),
            Vec3::new(0.0, 0.1, 1.1),
        ),
        Vec3::new(0.5, -1.0, 2.0),
    );
    let moved: Vec<Vec3> = cv.iter().map(|p| a.transform_point3(*p)).collect();
    for coords in [
        CageCoordinates::MeanValue,
        CageCoordinates::Harmonic { resolution: 24 },
    ] {
        let b = bind_cage(&pts, &cv, &ct, coords, 0.0).expect("bind");
        assert_eq!(b.vertex_count(), pts.len());
        let mut out = vec![Vec3::ZERO; pts.len()];
        deform(&b, &cv, &mut out).unwrap();
        for (o, p) in out.iter().zip(&pts) {
            assert!((*o - *p).length() < 2e-5, "{coords:?}: rest {p} -> {o}");
        }
        deform(&b, &moved, &mut out).unwrap();
        for (o, p) in out.iter().zip(&pts) {
            assert!((*o - a.transform_point3(*p)).length() < 5e-5, "{coords:?}");
        }
        // Pruned: fewer entries, translation still exact.
        let pruned = bind_cage(&pts, &cv, &ct, coords, 1e-3).expect("bind pruned");
        assert!(pruned.nnz() < b.nnz());
        let shifted: Vec<Vec3> = cv.iter().map(|p| *p + Vec3::new(3.0, 0.0, -1.0)).collect();
        let mut rest = vec![Vec3::ZERO; pts.len()];
        deform(&pruned, &cv, &mut rest).unwrap();
        deform(&pruned, &shifted, &mut out).unwrap();
        for (o, r) in out.iter().zip(&rest) {
            assert!((*o - *r - Vec3::new(3.0, 0.0, -1.0)).length() < 1e-5);
        }
    }
}

#[test]
fn empty_cage_is_an_error() {
    let e = bind_cage(&[Vec3::ZERO], &[], &[], CageCoordinates::MeanValue, 0.0).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
}
