//! The viewer binary under a display (Xvfb in CI): opens Fox, renders 60 frames, writes a
//! screenshot that is not blank, exits 0; warps a PNG; reports bad input by name. Without
//! DISPLAY these are skipped, or fail when SINEW_REQUIRE_GPU=1.

use sinew_testdata::shared_dir as shared;
use std::path::Path;
use std::process::Command;

/// True when a display is available; otherwise prints why `what` is skipped, or fails when
/// SINEW_REQUIRE_GPU=1 (CI runs the suite under xvfb-run).
fn display_or_skip(what: &str) -> bool {
    let display = std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty())
        || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| !d.is_empty());
    if !display {
        assert!(
            !sinew_gpu::require_gpu(),
            "SINEW_REQUIRE_GPU=1 but neither DISPLAY nor WAYLAND_DISPLAY is set (run under xvfb-run)"
        );
        eprintln!("skipped {what}: no DISPLAY or WAYLAND_DISPLAY (run under xvfb-run -a)");
    }
    display
}

/// One viewer window at a time: parallel clients of one Xvfb have been seen to fail to connect.
static DISPLAY_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs the viewer binary with `args`, returning its exit status and stderr. A failure to
/// reach the X server (not the viewer's fault) is retried once.
fn viewer(args: &[&std::ffi::OsStr]) -> (std::process::ExitStatus, String) {
    let _one = DISPLAY_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let run = || {
        let o = Command::new(env!("CARGO_BIN_EXE_sinew-viewer"))
            .args(args)
            .output()
            .expect("running sinew-viewer");
        (o.status, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (status, err) = run();
    if !status.success() && err.contains("cannot open a window") {
        eprintln!("viewer could not reach the display, retrying once: {err}");
        std::thread::sleep(std::time::Duration::from_millis(500));
        return run();
    }
    (status, err)
}

/// Runs a scripted viewer session that must write a `w × h` screenshot; `None` when skipped
/// for want of an adapter.
fn screenshot(file: &Path, extra: &[&str], (w, h): (u32, u32)) -> Option<image::RgbaImage> {
    let out = std::env::temp_dir().join(format!(
        "sinew-viewer-{}-{}.png",
        std::process::id(),
        file.file_stem().unwrap_or_default().to_string_lossy()
    ));
    let size = format!("{w}x{h}");
    let mut args: Vec<&std::ffi::OsStr> = vec![file.as_os_str()];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    args.extend([
        "--size".as_ref(),
        size.as_ref(),
        "--screenshot".as_ref(),
        out.as_os_str(),
    ]);
    let (status, err) = viewer(&args);
    if !status.success() && !sinew_gpu::require_gpu() && sinew_gpu::GpuContext::new().is_err() {
        eprintln!("skipped viewer test: no GPU adapter");
        return None;
    }
    assert!(status.success(), "sinew-viewer exited with {status}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let img = image::open(&out).expect("screenshot").to_rgba8();
    let _ = std::fs::remove_file(&out);
    assert_eq!(img.dimensions(), (w, h));
    Some(img)
}

/// Pixels that differ from the background (sampled at a spot the picture leaves empty) and
/// the number of distinct colours.
fn content(img: &image::RgbaImage, bg_at: (u32, u32)) -> (usize, usize) {
    let bg = *img.get_pixel(bg_at.0, bg_at.1);
    let differing = img.pixels().filter(|p| p.0 != bg.0).count();
    let mut colours: Vec<[u8; 4]> = img.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    (differing, colours.len())
}

#[test]
fn viewer_renders_60_frames_of_fox_and_writes_a_screenshot() {
    let fox = shared().join("gltf/Fox/Fox.glb");
    if !display_or_skip("viewer test") {
        return;
    }
    let (w, h) = (256, 192);
    let Some(img) = screenshot(&fox, &["--frames", "60", "--fixed-dt", "0.033"], (w, h)) else {
        return;
    };
    // Not blank: the fox, skeleton and text cover a fair part of the frame, in many colours.
    let (differing, colours) = content(&img, (w - 1, h / 2));
    eprintln!(
        "viewer screenshot: {differing} of {} pixels differ from the background, {colours} colours",
        w * h
    );
    assert!(
        differing as u32 > w * h / 25,
        "screenshot nearly blank: {differing} pixels differ from the background"
    );
    assert!(colours > 20, "screenshot has only {colours} colours");
    // The model is drawn in the middle, not only the text lines at the top and bottom.
    let middle = (h / 4..3 * h / 4)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0 != img.get_pixel(w - 1, h / 2).0)
        .count();
    assert!(
        middle > 500,
        "only {middle} model pixels in the middle of the frame"
    );
}

#[test]
fn viewer_warps_a_png_and_writes_a_screenshot() {
    let png = shared().join("images/chelsea.png");
    if !display_or_skip("viewer image test") {
        return;
    }
    let (w, h) = (240, 200);
    let Some(img) = screenshot(&png, &["--frames", "3"], (w, h)) else {
        return;
    };
    // The photo fills most of the window (background only in the margins).
    let (differing, colours) = content(&img, (1, h / 2));
    eprintln!(
        "viewer image screenshot: {differing} of {} pixels differ, {colours} colours",
        w * h
    );
    assert!(
        differing as u32 > w * h / 2,
        "image mostly missing: {differing} pixels"
    );
    assert!(colours > 500, "photo has only {colours} colours");
}

#[test]
fn viewer_reports_bad_input_by_name_without_panicking() {
    if !display_or_skip("viewer bad-input test") {
        return;
    }
    let dir = shared();
    let missing = dir.join("gltf/NoSuchModel.glb");
    let (status, err) = viewer(&[missing.as_os_str(), "--frames".as_ref(), "2".as_ref()]);
    assert!(!status.success(), "a missing file must fail");
    assert!(err.contains("NoSuchModel.glb"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    if sinew_gpu::GpuContext::new().is_ok() {
        let fox = dir.join("gltf/Fox/Fox.glb");
        let (status, err) = viewer(&[
            fox.as_os_str(),
            "--clip".as_ref(),
            "Nope".as_ref(),
            "--frames".as_ref(),
            "2".as_ref(),
        ]);
        assert!(!status.success(), "an unknown clip must fail");
        assert!(err.contains("\"Nope\"") && err.contains("Walk"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let (status, err) = viewer(&[
        "--size".as_ref(),
        "0x0".as_ref(),
        "--frames".as_ref(),
        "1".as_ref(),
    ]);
    assert!(!status.success() && err.contains("--size"), "{err}");
}

#[test]
fn viewer_keys_switch_cpu_deformation_and_the_lattice_overlay() {
    let fox = shared().join("gltf/Fox/Fox.glb");
    if !display_or_skip("viewer keys test") {
        return;
    }
    let (w, h) = (256, 192);
    let shot = |keys: &str| {
        screenshot(
            &fox,
            &["--frames", "20", "--fixed-dt", "0.05", "--keys", keys],
            (w, h),
        )
    };
    // K hides the skeleton; G deforms on the CPU instead; L shows the lattice cage.
    let Some(gpu) = shot("k") else {
        return;
    };
    let cpu = shot("k,g").expect("CPU frame");
    let cage = shot("k,l").expect("lattice frame");
    // Compare the model region only (the status line names the path, and the frame time).
    let differ = |a: &image::RgbaImage, b: &image::RgbaImage| {
        (30..h - 30)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let (p, q) = (a.get_pixel(x, y).0, b.get_pixel(x, y).0);
                p.iter().zip(q).any(|(u, v)| u.abs_diff(v) > 8)
            })
            .count()
    };
    let (d_cpu, d_cage) = (differ(&gpu, &cpu), differ(&gpu, &cage));
    eprintln!("model region: CPU vs GPU {d_cpu} px differ, cage shown {d_cage} px differ");
    assert!(d_cpu < 50, "CPU and GPU frames differ in {d_cpu} pixels");
    assert!(
        d_cage > 500,
        "the lattice cage changed only {d_cage} pixels"
    );
    let (status, err) = viewer(&[
        fox.as_os_str(),
        "--keys".as_ref(),
        "xyz".as_ref(),
        "--frames".as_ref(),
        "1".as_ref(),
    ]);
    assert!(!status.success() && err.contains("\"xyz\""), "{err}");
}
