//! Skinning against a straightforward f64 reference (`common::skin_ref`: per vertex, per
//! influence; no code shared with the kernels) on random rigs with 1, 4 and 8 influences.

mod common;

use common::skin_ref::{check_against_reference, random_rig, run};
use proptest::prelude::*;
use sinew_deform::skin::{Backend, SkinMethod};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn lbs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, k, n, 12, false);
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Avx2)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Scalar)?;
    }

    #[test]
    fn dqs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, k, n, 12, false);
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Avx2)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Scalar)?;
    }

    #[test]
    fn two_phase_dqs_and_lbs_with_stretch_match_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..50) {
        let rig = random_rig(seed, k, k, n, 6, true);
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Avx2)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Avx2)?;
    }

    #[test]
    fn odd_influence_counts_match_reference(seed in any::<u64>(), k in prop::sample::select(vec![2usize, 3, 5, 13, 33]), n in 16usize..40) {
        let rig = random_rig(seed, k, k, n, 9, false);
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Avx2)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Avx2)?;
    }

    #[test]
    fn parallel_is_bit_identical(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in prop::sample::select(vec![1usize, 7, 8, 4095, 4097, 9000]), dqs in any::<bool>()) {
        let rig = random_rig(seed, k, k, n, 16, false);
        let method = if dqs { SkinMethod::Dqs } else { SkinMethod::Lbs };
        for backend in [Backend::Auto, Backend::Scalar] {
            let a = run(&rig, method, backend, false);
            let b = run(&rig, method, backend, true);
            prop_assert!(a.bits() == b.bits(), "{method:?} {backend:?} n={n}: parallel differs");
        }
    }

    #[test]
    fn avx512_build_is_bit_identical_to_avx2(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 3, 4, 5, 8, 13, 32]), n in 1usize..100, dqs in any::<bool>()) {
        // `Auto` runs the AVX2 kernels built with AVX-512F/VL where the CPU has them (else the
        // same path as `Avx2`): the same operations, so the same bits, for every K (4 and 8
        // are specialised, the others read K at run time) and in tails.
        let rig = random_rig(seed, k, k, n, 16, false);
        let method = if dqs { SkinMethod::Dqs } else { SkinMethod::Lbs };
        let a = run(&rig, method, Backend::Auto, false);
        let b = run(&rig, method, Backend::Avx2, false);
        prop_assert!(a.bits() == b.bits(), "{method:?} k={k} n={n}: Auto and Avx2 differ");
    }

    #[test]
    fn scalar_and_simd_agree(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 1usize..100, dqs in any::<bool>()) {
        let rig = random_rig(seed, k, k, n, 16, false);
        let method = if dqs { SkinMethod::Dqs } else { SkinMethod::Lbs };
        let a = run(&rig, method, Backend::Auto, false);
        let b = run(&rig, method, Backend::Scalar, false);
        for v in 0..n {
            prop_assert!((a.p[v] - b.p[v]).length() < 2e-5);
            // Directions compare by angle, the 1e-4 rad criterion: with 8 random
            // influences the blended matrix can be near-singular, and the normal (from its
            // cofactors) then amplifies the FMA/non-FMA rounding difference beyond any fixed
            // component tolerance (seen on CI: seed 5297453906608224171, k = 8, n = 89, LBS).
            let angle = |x: glam::Vec3, y: glam::Vec3| x.cross(y).length().atan2(x.dot(y));
            prop_assert!(angle(a.n[v], b.n[v]) < 1e-4, "normal {v}: {} rad", angle(a.n[v], b.n[v]));
            prop_assert!(angle(a.t[v].truncate(), b.t[v].truncate()) < 1e-4);
            prop_assert!(a.t[v].w == b.t[v].w);
        }
    }
}

/// The SIMD paths address the palette by `joint × 8` in `u16`: up to `MAX_SIMD_JOINTS` joints
/// they run (and the last joints are reached), beyond it the binding runs scalar — both match
/// the reference, and the large one gives the scalar path's bits.
#[test]
fn palettes_at_and_beyond_the_simd_limit() {
    use sinew_deform::skin::MAX_SIMD_JOINTS;
    for (joints, seed) in [(MAX_SIMD_JOINTS, 7u64), (MAX_SIMD_JOINTS + 1, 8)] {
        let mut rig = random_rig(seed, 4, 4, 61, joints, false);
        // Make sure the highest joints are used.
        rig.joints[0] = (joints - 1) as u16;
        rig.joints[5] = (joints - 1) as u16;
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            check_against_reference(&rig, method, Backend::Auto).unwrap();
            if joints > MAX_SIMD_JOINTS {
                let a = run(&rig, method, Backend::Auto, false);
                let b = run(&rig, method, Backend::Scalar, false);
                assert!(
                    a.bits() == b.bits(),
                    "{method:?}: beyond the limit is not scalar"
                );
            }
        }
    }
}
