//! Free-form lattice and MLS image warp with arbitrary handles and points.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = sinew_gltf::fuzz::lattice_and_warp(data);
});
