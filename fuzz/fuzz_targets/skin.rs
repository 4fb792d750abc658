//! Skin binding + LBS / DQS with arbitrary streams and palettes (one thread vs the pool).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = sinew_gltf::fuzz::skin_streams(data);
});
