//! The 4-wide SSE2 skinning path (forced with `Backend::Sse2`, which on x86-64 runs it even
//! where AVX2 is available) against a straightforward f64 reference (`common::skin_ref`: per
//! vertex, per influence; no code shared with the kernels), against the scalar and AVX2
//! paths, across thread counts, on tails (vertex counts that are not multiples of 4) and on
//! zero-weight padding. On other architectures `Backend::Sse2` is the scalar path and these
//! tests check that instead.

mod common;

use common::skin_ref::{Out, Rig, angle, check_against_reference, d3, diag, random_rig, run};
use proptest::prelude::*;
use sinew_deform::skin::{Backend, SkinMethod};

/// Two backends' outputs agree: positions within 1e-5 × bounding-box diagonal, directions
/// within 1e-4 rad, handedness equal.
fn check_agree(rig: &Rig, method: SkinMethod, a: Backend, b: Backend) -> Result<(), TestCaseError> {
    let x = run(rig, method, a, false);
    let y = run(rig, method, b, false);
    let diag = diag(x.p.iter().map(|&p| d3(p)));
    for v in 0..rig.positions.len() {
        let e = (d3(x.p[v]) - d3(y.p[v])).length();
        prop_assert!(
            e <= 1e-5 * diag,
            "{method:?} {a:?}/{b:?} vertex {v}: positions differ by {e}"
        );
        let an = angle(d3(x.n[v]), d3(y.n[v]));
        prop_assert!(
            an < 1e-4,
            "{method:?} {a:?}/{b:?} vertex {v}: normals {an} rad"
        );
        let at = angle(d3(x.t[v].truncate()), d3(y.t[v].truncate()));
        prop_assert!(
            at < 1e-4,
            "{method:?} {a:?}/{b:?} vertex {v}: tangents {at} rad"
        );
        prop_assert_eq!(x.t[v].w, y.t[v].w);
    }
    Ok(())
}

fn method_of(dqs: bool) -> SkinMethod {
    if dqs {
        SkinMethod::Dqs
    } else {
        SkinMethod::Lbs
    }
}

// Vertex counts from 16 up cover every remainder mod 4, so tails run in every test below.
proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn sse2_lbs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, k, n, 12, false);
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Sse2)?;
    }

    #[test]
    fn sse2_dqs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, k, n, 12, false);
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Sse2)?;
    }

    #[test]
    fn sse2_odd_influence_counts_match_reference(seed in any::<u64>(), k in prop::sample::select(vec![2usize, 3, 5, 13, 32, 33]), n in 16usize..40, dqs in any::<bool>()) {
        // K = 33 exceeds the SIMD paths' limit and runs on the scalar path.
        let rig = random_rig(seed, k, k, n, 9, false);
        check_against_reference(&rig, method_of(dqs), Backend::Sse2)?;
    }

    #[test]
    fn sse2_scalar_and_avx2_agree(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..100, dqs in any::<bool>()) {
        // `Auto` is the AVX2 path on CPUs that have it (else SSE2 again).
        let rig = random_rig(seed, k, k, n, 16, false);
        let method = method_of(dqs);
        check_agree(&rig, method, Backend::Sse2, Backend::Scalar)?;
        check_agree(&rig, method, Backend::Sse2, Backend::Auto)?;
        check_agree(&rig, method, Backend::Scalar, Backend::Auto)?;
    }

    #[test]
    fn sse2_is_bit_identical_to_scalar(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 3, 4, 8]), n in 1usize..100, dqs in any::<bool>()) {
        // Without FMA both paths round every product and add in the same order, and both
        // normalise with an exact square root and division, so they give the same bits.
        let rig = random_rig(seed, k, k, n, 16, false);
        let method = method_of(dqs);
        let a = run(&rig, method, Backend::Sse2, false);
        let b = run(&rig, method, Backend::Scalar, false);
        prop_assert!(a.bits() == b.bits(), "{method:?} k={k} n={n}: SSE2 and scalar differ");
    }

    #[test]
    fn sse2_parallel_is_bit_identical(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in prop::sample::select(vec![1usize, 3, 4, 5, 4095, 4097, 9001]), dqs in any::<bool>()) {
        let rig = random_rig(seed, k, k, n, 16, false);
        let method = method_of(dqs);
        let a = run(&rig, method, Backend::Sse2, false);
        let b = run(&rig, method, Backend::Sse2, true);
        prop_assert!(a.bits() == b.bits(), "{method:?} n={n}: parallel differs");
    }

    #[test]
    fn sse2_tails_do_not_depend_on_block_position(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 5, 8]), n in 9usize..40, dqs in any::<bool>()) {
        // Skinning the first m vertices alone (m not a multiple of 4, so its last vertices are
        // a padded tail) gives the same bits as those vertices inside a full block.
        let rig = random_rig(seed, k, k, n, 10, false);
        let method = method_of(dqs);
        let full = run(&rig, method, Backend::Sse2, false);
        for m in [1usize, 2, 3, 5, 6, 7, n - 1] {
            let mut part = rig.clone();
            part.joints.truncate(m * k);
            part.weights.truncate(m * k);
            part.positions.truncate(m);
            part.normals.truncate(m);
            part.tangents.truncate(m);
            let o = run(&part, method, Backend::Sse2, false);
            let prefix = Out {
                p: full.p[..m].to_vec(),
                n: full.n[..m].to_vec(),
                t: full.t[..m].to_vec(),
            };
            prop_assert!(o.bits() == prefix.bits(), "{method:?} k={k} m={m}: tail differs");
        }
    }

    #[test]
    fn sse2_zero_weight_padding_matches_reference(seed in any::<u64>(), used in 1usize..4, n in 16usize..60, dqs in any::<bool>()) {
        // K = 8 slots, only the first `used` weighted; the zero-weight slots point at random
        // joints and must not change the result beyond rounding.
        let padded = random_rig(seed, 8, used, n, 12, false);
        let method = method_of(dqs);
        check_against_reference(&padded, method, Backend::Sse2)?;
        let mut compact = padded.clone();
        compact.k = used;
        compact.joints = padded.joints.chunks(8).flat_map(|c| c[..used].to_vec()).collect();
        compact.weights = padded.weights.chunks(8).flat_map(|c| c[..used].to_vec()).collect();
        let a = run(&padded, method, Backend::Sse2, false);
        let b = run(&compact, method, Backend::Sse2, false);
        let diag = diag(b.p.iter().map(|&p| d3(p)));
        for v in 0..n {
            let e = (d3(a.p[v]) - d3(b.p[v])).length();
            prop_assert!(e <= 1e-5 * diag, "vertex {v}: padding moved the position by {e}");
            prop_assert!(angle(d3(a.n[v]), d3(b.n[v])) < 1e-4, "vertex {v}: normal");
            prop_assert!(angle(d3(a.t[v].truncate()), d3(b.t[v].truncate())) < 1e-4, "vertex {v}: tangent");
        }
    }
}

/// A vertex bound with all-zero weights is repaired to joint 0 with weight 1 at bind time; the
/// SSE2 path then skins it rigidly by joint 0, in a block and in a tail.
#[test]
fn sse2_all_zero_weights_follow_joint_zero() {
    for n in [4usize, 6] {
        let mut rig = random_rig(7, 4, 4, n, 5, false);
        let v = n - 1;
        rig.weights[v * 4..(v + 1) * 4].fill(0.0);
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            let out = run(&rig, method, Backend::Sse2, false);
            let m = rig.matrices[0];
            let p = m.transform_point3(rig.positions[v]);
            let nrm = m.transform_vector3(rig.normals[v]);
            let t = m.transform_vector3(rig.tangents[v].truncate());
            assert!(
                (out.p[v] - p).length() < 1e-5,
                "{method:?} n={n}: {:?} vs {p:?}",
                out.p[v]
            );
            assert!((out.n[v] - nrm).length() < 1e-5, "{method:?} n={n}: normal");
            assert!(
                (out.t[v].truncate() - t).length() < 1e-5,
                "{method:?} n={n}: tangent"
            );
            assert_eq!(out.t[v].w, rig.tangents[v].w);
        }
    }
}
