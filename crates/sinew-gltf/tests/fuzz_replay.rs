//! Replays every input under `tests/fuzz_regressions/<target>/` (crashes the fuzzer found,
//! minimised, plus seeds) through the same `sinew_gltf::fuzz` functions the cargo-fuzz targets
//! call, and runs each function on a fixed set of pseudo-random and mutated inputs, so a plain
//! `cargo test` covers what fuzzing found without libFuzzer.

mod common;

use std::path::Path;

use common::hostile::{base_bin, base_json, glb};
use sinew_gltf::fuzz;

fn replay(target: &str, f: impl Fn(&[u8])) -> usize {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_regressions")
        .join(target);
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() && p.extension().is_none_or(|x| x != "md") {
            let bytes = std::fs::read(&p).unwrap();
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(&bytes)));
            assert!(r.is_ok(), "{target}: {} panics", p.display());
            n += 1;
        }
    }
    n
}

/// xorshift64*: fixed, so the inputs are the same on every run.
fn noise(seed: u64, len: usize) -> Vec<u8> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..len)
        .map(|_| {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect()
}

#[test]
fn import_regressions_and_mutations() {
    replay("import", |b| {
        let _ = fuzz::import_one_frame(b);
    });
    let good = glb(&base_json(None), &base_bin());
    let s = fuzz::import_one_frame(&good).unwrap();
    assert_eq!((s.joints, s.skinned_vertices, s.clips), (3, 3, 1));
    // Every single-byte change of the base GLB at a stride of 3, each to three values.
    for at in (0..good.len()).step_by(3) {
        for v in [0u8, 0xFF, good[at].wrapping_add(1)] {
            let mut m = good.clone();
            m[at] = v;
            let r = std::panic::catch_unwind(|| fuzz::import_one_frame(&m));
            assert!(r.is_ok(), "byte {at} = {v:#x} panics");
        }
    }
    // Truncations.
    for n in (0..good.len()).step_by(7) {
        let _ = fuzz::import_one_frame(&good[..n]);
    }
    // Over the 1 MiB cap: refused before parsing.
    assert!(fuzz::import_one_frame(&vec![b' '; fuzz::MAX_INPUT + 1]).is_err());
}

#[test]
fn sample_regressions_and_noise() {
    replay("sample", |b| {
        fuzz::sample_clip(b);
    });
    let sampled: usize = (0..400).map(|i| fuzz::sample_clip(&noise(i, 300))).sum();
    assert!(sampled > 0, "no noise input got past the clip builder");
}

#[test]
fn skin_regressions_and_noise() {
    replay("skin", |b| {
        fuzz::skin_streams(b);
    });
    let skinned: usize = (0..200).map(|i| fuzz::skin_streams(&noise(i, 2000))).sum();
    assert!(skinned > 0, "no noise input got past the skin binding");
}

#[test]
fn warp_regressions_and_noise() {
    replay("warp", |b| {
        fuzz::lattice_and_warp(b);
    });
    let warped: usize = (0..200)
        .map(|i| fuzz::lattice_and_warp(&noise(i, 1500)))
        .sum();
    assert!(
        warped > 0,
        "no noise input got past the lattice or MLS validation"
    );
}
