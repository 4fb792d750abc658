//! The viewer binary under a display (Xvfb in CI): opens Fox, renders 60 frames, writes a
//! screenshot that is not blank, exits 0. Without DISPLAY it is skipped, or fails when
//! SINEW_REQUIRE_GPU=1.

use std::path::PathBuf;
use std::process::Command;

fn shared() -> PathBuf {
    let dir = std::env::var_os("SINEW_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    assert!(
        dir.join("gltf").is_dir(),
        "test data missing: {} has no gltf/ (set SINEW_SHARED)",
        dir.display()
    );
    dir
}

#[test]
fn viewer_renders_60_frames_of_fox_and_writes_a_screenshot() {
    let fox = shared().join("gltf/Fox/Fox.glb");
    let display = std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty())
        || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| !d.is_empty());
    if !display {
        assert!(
            !sinew_gpu::require_gpu(),
            "SINEW_REQUIRE_GPU=1 but DISPLAY is not set (run under xvfb-run)"
        );
        eprintln!("skipped viewer test: no DISPLAY (run under xvfb-run)");
        return;
    }
    let out = std::env::temp_dir().join(format!("sinew-viewer-{}.png", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_sinew-viewer"))
        .arg(&fox)
        .args([
            "--frames",
            "60",
            "--fixed-dt",
            "0.033",
            "--size",
            "256x192",
            "--screenshot",
        ])
        .arg(&out)
        .status()
        .expect("running sinew-viewer");
    if !status.success() && !sinew_gpu::require_gpu() && sinew_gpu::GpuContext::new().is_err() {
        eprintln!("skipped viewer test: no GPU adapter");
        return;
    }
    assert!(status.success(), "sinew-viewer exited with {status}");
    let img = image::open(&out).expect("screenshot").to_rgba8();
    assert_eq!(img.dimensions(), (256, 192));
    // Not blank: many pixels differ from the background, with several distinct colours.
    let bg = *img.get_pixel(255, 100);
    let differing = img.pixels().filter(|p| p.0 != bg.0).count();
    let mut colours: Vec<[u8; 4]> = img.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    let _ = std::fs::remove_file(&out);
    assert!(
        differing > 2000,
        "screenshot nearly blank: {differing} pixels differ from the background"
    );
    assert!(
        colours.len() > 20,
        "screenshot has only {} colours",
        colours.len()
    );
}
