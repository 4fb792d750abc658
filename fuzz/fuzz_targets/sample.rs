//! Clip sampling with arbitrary tracks, keys and times (cached vs uncached sampler).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = sinew_gltf::fuzz::sample_clip(data);
});
