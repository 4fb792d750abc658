//! Cage deformer: binding validation, pruning, the per-frame product against an f64 reference.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use glam::{DVec3, Vec3};
use proptest::prelude::*;
use sinew_deform::cage::{CageBinding, CageDeformer, CageError, deform, deform_par};

#[test]
fn prune_and_renormalise() {
    let rows = [0.5, 0.3, 0.199, 0.001, /* row 1 */ 0.0, 0.0, 2.0, -1.0];
    let b = CageBinding::from_dense_rows(4, &rows, 0.01).expect("binding");
    assert_eq!(b.vertex_count(), 2);
    assert_eq!(b.nnz(), 5);
    let (i, w) = b.row(0);
    assert_eq!(i, &[0, 1, 2]);
    let s = 0.5 + 0.3 + 0.199;
    for (a, e) in w.iter().zip([0.5 / s, 0.3 / s, 0.199 / s]) {
        assert!((*a as f64 - e).abs() < 1e-7);
    }
    let (i, w) = b.row(1);
    assert_eq!(i, &[2, 3]);
    assert_eq!(w, &[2.0, -1.0]);
}

#[test]
fn errors() {
    assert_eq!(
        CageBinding::from_dense_rows(0, &[], 0.0),
        Err(CageError::EmptyCage)
    );
    assert!(matches!(
        CageBinding::from_dense_rows(3, &[1.0, 0.0], 0.0),
        Err(CageError::LengthMismatch { .. })
    ));
    assert_eq!(
        CageBinding::from_dense_rows(2, &[1.0, f64::NAN], 0.0),
        Err(CageError::NonFinite { vertex: 0, slot: 1 })
    );
    assert!(matches!(
        CageBinding::from_dense_rows(2, &[1e-5, 1e-5], 0.1),
        Err(CageError::ZeroSum { vertex: 0, .. })
    ));
    assert_eq!(
        CageBinding::from_csr(2, vec![0, 1], vec![5], vec![1.0]),
        Err(CageError::IndexOutOfRange {
            vertex: 0,
            index: 5,
            cage_vertices: 2
        })
    );
    assert!(matches!(
        CageBinding::from_csr(2, vec![0, 2], vec![0], vec![1.0]),
        Err(CageError::BadOffsets(_))
    ));
    assert!(matches!(
        CageBinding::from_csr(2, vec![0, 1], vec![0], vec![]),
        Err(CageError::LengthMismatch { .. })
    ));
    assert!(matches!(
        CageBinding::from_csr(2, vec![1, 1], vec![0], vec![1.0]),
        Err(CageError::BadOffsets(_))
    ));
    let b = CageBinding::from_csr(2, vec![0, 1], vec![1], vec![1.0]).expect("ok");
    let mut out = [Vec3::ZERO; 1];
    assert!(matches!(
        deform(&b, &[Vec3::ZERO], &mut out),
        Err(CageError::LengthMismatch { .. })
    ));
    let mut out2 = [Vec3::ZERO; 2];
    assert!(matches!(
        deform(&b, &[Vec3::ZERO; 2], &mut out2),
        Err(CageError::LengthMismatch { .. })
    ));
    assert!(CageDeformer::new(b, vec![Vec3::ZERO]).is_err());
}

proptest! {
    #[test]
    fn product_matches_f64_reference(seed in 0u64..1000, n in 1usize..9000) {
        // Deterministic pseudo-random rows over an 8-vertex cage.
        let m = 8;
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut rnd = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((s >> 33) as f64) / (1u64 << 31) as f64 };
        let rows: Vec<f64> = (0..n * m).map(|_| rnd() + 0.01).collect();
        let cage: Vec<Vec3> = (0..m).map(|_| Vec3::new(rnd() as f32, rnd() as f32, rnd() as f32) * 4.0 - 2.0).collect();
        let b = CageBinding::from_dense_rows(m, &rows, 0.0).unwrap();
        let mut out = vec![Vec3::ZERO; n];
        let mut out_par = vec![Vec3::ZERO; n];
        deform(&b, &cage, &mut out).unwrap();
        deform_par(&b, &cage, &mut out_par).unwrap();
        prop_assert_eq!(&out, &out_par);
        for v in 0..n {
            let row = &rows[v * m..(v + 1) * m];
            let sum: f64 = row.iter().sum();
            let r: DVec3 = row.iter().zip(&cage).map(|(w, c)| c.as_dvec3() * (*w / sum)).sum();
            prop_assert!((out[v].as_dvec3() - r).length() < 1e-5, "{v}");
        }
    }
}

#[test]
fn deformer_translates_with_the_cage() {
    let rows = [0.25; 8];
    let b = CageBinding::from_dense_rows(4, &rows, 0.0).unwrap();
    let rest: Vec<Vec3> = vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::ONE];
    let d = CageDeformer::new(b, rest.clone()).unwrap();
    let moved: Vec<Vec3> = rest.iter().map(|p| *p + Vec3::new(1.0, 2.0, 3.0)).collect();
    let mut out = [Vec3::ZERO; 2];
    d.apply(&moved, &mut out).unwrap();
    let c = (Vec3::X + Vec3::Y + Vec3::Z + Vec3::ONE) / 4.0 + Vec3::new(1.0, 2.0, 3.0);
    for o in out {
        assert!((o - c).length() < 1e-6);
    }
}
