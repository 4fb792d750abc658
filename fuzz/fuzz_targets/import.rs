//! glTF / GLB bytes → import → sinew-anim model → one frame (sampling, palette, LBS + DQS).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if data.len() <= sinew_gltf::fuzz::MAX_INPUT {
        let _ = sinew_gltf::fuzz::import_one_frame(data);
    }
});
