//! The viewer binary under a display (Xvfb in CI): opens Fox, renders 60 frames, writes a
//! screenshot that is not blank, exits 0; warps a PNG; reports bad input by name; draws the
//! egui panel over the 3D view (and hides it with `--no-ui`); switches the skinning method
//! through the UI state (`--ui`), the Runtime's stacks and the deformed vertices following.
//! Without DISPLAY these are skipped, or fail when SINEW_REQUIRE_GPU=1.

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

/// Runs the viewer binary with `args`, returning its exit status and stderr.
fn viewer(args: &[&std::ffi::OsStr]) -> (std::process::ExitStatus, String) {
    let (status, _, err) = viewer_out(args);
    (status, err)
}

/// Runs the viewer binary with `args`, returning its exit status, stdout and stderr. A
/// failure to reach the X server (not the viewer's fault) is retried once.
fn viewer_out(args: &[&std::ffi::OsStr]) -> (std::process::ExitStatus, String, String) {
    viewer_env(args, &[])
}

/// [`viewer_out`] with extra environment variables.
fn viewer_env(
    args: &[&std::ffi::OsStr],
    envs: &[(&str, &str)],
) -> (std::process::ExitStatus, String, String) {
    let _one = DISPLAY_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let run = || {
        let o = Command::new(env!("CARGO_BIN_EXE_sinew-viewer"))
            .args(args)
            .envs(envs.iter().copied())
            .output()
            .expect("running sinew-viewer");
        (
            o.status,
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (status, out, err) = run();
    if !status.success() && err.contains("cannot open a window") {
        eprintln!("viewer could not reach the display, retrying once: {err}");
        std::thread::sleep(std::time::Duration::from_millis(500));
        return run();
    }
    (status, out, err)
}

/// Runs a scripted viewer session that must write a `w × h` screenshot; `None` when skipped
/// for want of an adapter.
fn screenshot(file: &Path, extra: &[&str], (w, h): (u32, u32)) -> Option<image::RgbaImage> {
    static SHOT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let out = std::env::temp_dir().join(format!(
        "sinew-viewer-{}-{}-{}.png",
        std::process::id(),
        file.file_stem().unwrap_or_default().to_string_lossy(),
        SHOT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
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
    let Some(img) = screenshot(
        &fox,
        &["--frames", "60", "--fixed-dt", "0.033", "--no-ui"],
        (w, h),
    ) else {
        return;
    };
    // Not blank (the panel hidden): the fox, skeleton and ground cover a fair part of the frame, in many colours.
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
    let Some(img) = screenshot(&png, &["--frames", "3", "--no-ui"], (w, h)) else {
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
            &[
                "--frames",
                "20",
                "--fixed-dt",
                "0.05",
                "--no-ui",
                "--keys",
                keys,
            ],
            (w, h),
        )
    };
    // K hides the skeleton; G deforms on the CPU instead; L shows the lattice cage.
    let Some(gpu) = shot("k") else {
        return;
    };
    let cpu = shot("k,g").expect("CPU frame");
    let cage = shot("k,l").expect("lattice frame");
    // Compare the model region.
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

/// The panel's fill colour (`sinew_viewer::ui::PANEL_FILL`) within 3 per channel.
fn is_panel_fill(p: &image::Rgba<u8>) -> bool {
    let [r, g, b, _] = sinew_viewer::ui::PANEL_FILL.to_array();
    p.0[0].abs_diff(r) <= 3 && p.0[1].abs_diff(g) <= 3 && p.0[2].abs_diff(b) <= 3
}

#[test]
fn viewer_draws_the_egui_panel_over_the_3d_view_and_hides_it() {
    let fox = shared().join("gltf/Fox/Fox.glb");
    if !display_or_skip("viewer panel test") {
        return;
    }
    let (w, h) = (640, 400);
    let args = ["--frames", "6", "--fixed-dt", "0.033", "--clip", "Walk"];
    let Some(with) = screenshot(&fox, &args, (w, h)) else {
        return;
    };
    let mut hidden_args = args.to_vec();
    hidden_args.push("--no-ui");
    let without = screenshot(&fox, &hidden_args, (w, h)).expect("frame without the panel");
    if let Ok(dir) = std::env::var("SINEW_VIEWER_SHOT_DIR") {
        let f = Path::new(&dir).join("viewer_egui.png");
        with.save(&f).expect("saving the panel screenshot");
        eprintln!("wrote {}", f.display());
    }
    // The panel (PANEL_WIDTH points wide at the left; Xvfb has one pixel per point) is its
    // fill colour over most of its area; the 3D view there has none of it.
    let pw = sinew_viewer::ui::PANEL_WIDTH as u32 - 4;
    let region = |img: &image::RgbaImage| {
        (0..h)
            .flat_map(|y| (0..pw).map(move |x| (x, y)))
            .filter(|&(x, y)| is_panel_fill(img.get_pixel(x, y)))
            .count()
    };
    let (fill_with, fill_without) = (region(&with), region(&without));
    let area = (pw * h) as usize;
    eprintln!(
        "panel region: {fill_with} of {area} px in the panel fill with the panel, {fill_without} without"
    );
    assert!(
        fill_with > area / 2,
        "only {fill_with} of {area} panel pixels have the panel fill"
    );
    assert!(
        fill_without < area / 100,
        "{fill_without} pixels look like the panel with it hidden"
    );
    // The H key and the `panel=off` action hide it too (both through the UI state).
    for extra in [["--keys", "h"], ["--ui", "2:panel=off"]] {
        let mut a = args.to_vec();
        a.extend(extra);
        let img = screenshot(&fox, &a, (w, h)).expect("frame with the panel hidden");
        let fill = region(&img);
        assert!(fill < area / 100, "{extra:?}: {fill} panel-fill pixels");
    }
    // Text and widgets: the panel holds pixels much brighter than its fill.
    let bright = (0..h)
        .flat_map(|y| (0..pw).map(move |x| (x, y)))
        .filter(|&(x, y)| with.get_pixel(x, y).0[..3].iter().all(|&c| c > 150))
        .count();
    assert!(
        bright > 300,
        "only {bright} bright (text) pixels in the panel"
    );
    // The 3D view in the same frame, framed right of the panel: the model (pixels unlike the
    // sky's vertical gradient, sampled in the top right corner's column) is there.
    let model = |img: &image::RgbaImage| {
        (h / 4..3 * h / 4)
            .flat_map(|y| (pw + 24..w).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let (p, q) = (img.get_pixel(x, y).0, img.get_pixel(w - 1, y).0);
                p.iter().zip(q).any(|(u, v)| u.abs_diff(v) > 24)
            })
            .count()
    };
    let (model_with, model_without) = (model(&with), model(&without));
    eprintln!("model pixels right of the panel: {model_with} with it, {model_without} without");
    assert!(
        model_with > 3000,
        "only {model_with} model pixels right of the panel"
    );

    // Surfaces that cannot be read are screenshotted by rendering the frame offscreen, the
    // panel included (its own egui renderer in the offscreen format): the same picture.
    let out =
        std::env::temp_dir().join(format!("sinew-viewer-{}-offscreen.png", std::process::id()));
    let size = format!("{w}x{h}");
    let mut argv: Vec<&std::ffi::OsStr> = vec![fox.as_os_str()];
    argv.extend(args.iter().map(std::ffi::OsStr::new));
    argv.extend([
        "--size".as_ref(),
        size.as_ref(),
        "--screenshot".as_ref(),
        out.as_os_str(),
    ]);
    let (status, _, err) = viewer_env(&argv, &[("SINEW_VIEWER_OFFSCREEN_SHOT", "1")]);
    assert!(status.success(), "offscreen screenshot run: {err}");
    let off = image::open(&out).expect("offscreen screenshot").to_rgba8();
    let _ = std::fs::remove_file(&out);
    assert_eq!(off.dimensions(), (w, h));
    let fill_off = region(&off);
    // The frame time differs between runs; the rest of the panel and the view agree.
    let differ = off
        .pixels()
        .zip(with.pixels())
        .filter(|(p, q)| p.0.iter().zip(q.0).any(|(u, v)| u.abs_diff(v) > 8))
        .count();
    eprintln!(
        "offscreen screenshot: {fill_off} panel-fill px, {differ} px differ from the surface copy"
    );
    assert!(
        fill_off.abs_diff(fill_with) < area / 50,
        "{fill_off} vs {fill_with}"
    );
    assert!(differ < (w * h / 50) as usize, "{differ} pixels differ");
}

/// The `state ...` lines a `--print-state` run printed, as (frame, key → value) maps.
fn states(out: &str) -> Vec<std::collections::HashMap<String, String>> {
    out.lines()
        .filter_map(|l| l.strip_prefix("state "))
        .map(|l| {
            l.split_whitespace()
                .filter_map(|kv| kv.split_once('='))
                .map(|(k, v)| (k.to_owned(), v.to_owned()))
                .collect()
        })
        .collect()
}

/// Per method (LBS, DQS, CoR, switched by `--ui` at frames 3 and 6 while paused at 40 % of
/// Walk): the methods the viewer applied and the Runtime's stacks hold, and the checksums.
fn method_run(backend: &str) -> Option<Vec<(String, String, f64)>> {
    let fox = shared().join("gltf/Fox/Fox.glb");
    let ui = format!("backend={backend},clip=Walk,pause,seek=0.4,3:method=dqs,6:method=cor");
    let args: Vec<&std::ffi::OsStr> = vec![
        fox.as_os_str(),
        "--frames".as_ref(),
        "9".as_ref(),
        "--fixed-dt".as_ref(),
        "0.033".as_ref(),
        "--size".as_ref(),
        "320x240".as_ref(),
        "--print-state".as_ref(),
        "--ui".as_ref(),
        ui.as_ref(),
    ];
    let (status, out, err) = viewer_out(&args);
    if !status.success() && !sinew_gpu::require_gpu() && sinew_gpu::GpuContext::new().is_err() {
        eprintln!("skipped viewer method test: no GPU adapter");
        return None;
    }
    assert!(status.success(), "sinew-viewer exited with {status}: {err}");
    let s = states(&out);
    assert_eq!(s.len(), 9, "expected one state line per frame: {out}");
    Some(
        s.iter()
            .enumerate()
            .map(|(i, m)| {
                assert_eq!(m["frame"], i.to_string());
                assert_eq!(m["backend"], backend, "{m:?}");
                assert_eq!(m["playing"], "false", "{m:?}");
                (
                    m["method"].clone(),
                    m["runtime_method"].clone(),
                    m["checksum"].parse::<f64>().expect("checksum"),
                )
            })
            .collect(),
    )
}

#[test]
fn viewer_ui_actions_switch_the_skin_method_lbs_dqs_cor() {
    if !display_or_skip("viewer UI method test") {
        return;
    }
    let Some(gpu) = method_run("gpu") else {
        return;
    };
    let cpu = method_run("cpu").expect("CPU run");
    for (run, name) in [(&gpu, "gpu"), (&cpu, "cpu")] {
        eprintln!("{name}: {run:?}");
        for (i, (method, runtime, _)) in run.iter().enumerate() {
            let want = ["lbs", "dqs", "cor"][i / 3];
            assert_eq!(method, want, "{name} frame {i}: UI state");
            assert_eq!(runtime, want, "{name} frame {i}: the Runtime's skin stage");
        }
        // Paused: one pose per method, and each method deforms it differently.
        let sums: Vec<f64> = run.iter().map(|r| r.2).collect();
        for g in 0..3 {
            let a = sums[3 * g];
            for &b in &sums[3 * g..3 * g + 3] {
                assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{name}: {sums:?}");
            }
        }
        for (a, b) in [(0, 3), (3, 6), (0, 6)] {
            assert!(
                (sums[a] - sums[b]).abs() > 1e-5 * sums[a].abs(),
                "{name}: frames {a} and {b} deform alike: {sums:?}"
            );
        }
    }
    // GPU and CPU agree per method, far closer than the methods differ (about 1e-4).
    for (g, c) in gpu.iter().zip(&cpu) {
        assert!(
            (g.2 - c.2).abs() <= 1e-6 * g.2.abs().max(1.0),
            "GPU {} vs CPU {}",
            g.2,
            c.2
        );
    }
}

#[test]
fn viewer_ui_speed_seek_and_pause_drive_the_clock() {
    if !display_or_skip("viewer UI clock test") {
        return;
    }
    let fox = shared().join("gltf/Fox/Fox.glb");
    let args: Vec<&std::ffi::OsStr> = vec![
        fox.as_os_str(),
        "--frames".as_ref(),
        "8".as_ref(),
        "--fixed-dt".as_ref(),
        "0.033".as_ref(),
        "--size".as_ref(),
        "320x240".as_ref(),
        "--print-state".as_ref(),
        "--ui".as_ref(),
        "clip=Walk,speed=0.5,4:seek=0.25s,4:pause".as_ref(),
    ];
    let (status, out, err) = viewer_out(&args);
    if !status.success() && !sinew_gpu::require_gpu() && sinew_gpu::GpuContext::new().is_err() {
        eprintln!("skipped viewer clock test: no GPU adapter");
        return;
    }
    assert!(status.success(), "sinew-viewer exited with {status}: {err}");
    let s = states(&out);
    assert_eq!(s.len(), 8, "{out}");
    let t: Vec<f64> = s.iter().map(|m| m["time"].parse().unwrap()).collect();
    eprintln!("clip times: {t:?}");
    // Playing at half speed from 0 (the panel on screen must not nudge the clock).
    for (i, &ti) in t.iter().enumerate().take(4) {
        let want = 0.5 * 0.033 * (i + 1) as f64;
        assert!(
            (ti - want).abs() < 2e-4,
            "frame {i}: time {ti}, want {want}"
        );
        assert_eq!(s[i]["playing"], "true");
        assert_eq!(s[i]["speed"], "0.500");
    }
    // Seek to 0.25 s and pause: the clock holds there.
    for (i, &ti) in t.iter().enumerate().skip(4) {
        assert!((ti - 0.25).abs() < 2e-4, "frame {i}: time {ti}, want 0.25");
        assert_eq!(s[i]["playing"], "false");
    }
}

#[test]
fn viewer_rejects_unknown_ui_actions_by_name() {
    // Parsed before any window opens: no display needed.
    let o = Command::new(env!("CARGO_BIN_EXE_sinew-viewer"))
        .args(["--ui", "method=dqs,wobble=3", "--frames", "1"])
        .output()
        .expect("running sinew-viewer");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("unknown ui action \"wobble=3\"") && err.contains("method=lbs|dqs|cor"),
        "{err}"
    );
    let o = Command::new(env!("CARGO_BIN_EXE_sinew-viewer"))
        .args(["--ui", "method=phong", "--frames", "1"])
        .output()
        .expect("running sinew-viewer");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("\"phong\""), "{err}");
}

#[test]
fn viewer_mouse_drags_over_the_panel_do_not_orbit_the_camera() {
    if !display_or_skip("viewer mouse test") {
        return;
    }
    if Command::new("xdotool").arg("version").output().is_err() {
        eprintln!("skipped viewer mouse test: xdotool is not installed (apt-get install xdotool)");
        return;
    }
    let fox = shared().join("gltf/Fox/Fox.glb");
    let _one = DISPLAY_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    /// Ends the viewer however the test ends (it was started for 100,000 frames).
    struct Kill(std::process::Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_sinew-viewer"))
        .arg(&fox)
        .args([
            "--size",
            "480x320",
            "--frames",
            "100000",
            "--fixed-dt",
            "0.01",
        ])
        .args(["--print-state", "--ui", "pause"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map(Kill)
        .expect("running sinew-viewer");
    // The latest state line, read on a thread.
    let latest = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let reader = {
        let latest = latest.clone();
        let stdout = child.0.stdout.take().expect("stdout");
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                *latest.lock().unwrap() = line;
            }
        })
    };
    let yaw = || -> Option<f32> {
        let l = latest.lock().unwrap().clone();
        states(&l).first()?.get("yaw")?.parse().ok()
    };
    let wait_for_frames = |what: &str| {
        let start = std::time::Instant::now();
        while yaw().is_none() {
            assert!(
                start.elapsed() < std::time::Duration::from_secs(60),
                "no state line {what}"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        // Let a few frames pass so the panel has been laid out.
        std::thread::sleep(std::time::Duration::from_millis(700));
    };
    wait_for_frames("before the drags");
    // Press at x0, move to x1 in four steps, release (window coordinates).
    let drag = |x0: u32, x1: u32, y: u32| {
        let mut args: Vec<String> = ["search", "--sync", "--name", "Sinew viewer"]
            .map(String::from)
            .to_vec();
        let to = |args: &mut Vec<String>, x: u32| {
            args.extend(["mousemove", "--window", "%1"].map(String::from));
            args.extend([x.to_string(), y.to_string()]);
        };
        to(&mut args, x0);
        args.extend(["mousedown", "1"].map(String::from));
        for k in 1..=4 {
            args.extend(["sleep", "0.05"].map(String::from));
            to(&mut args, x0 + (x1 - x0) * k / 4);
        }
        args.extend(["sleep", "0.05", "mouseup", "1"].map(String::from));
        let o = Command::new("xdotool")
            .args(&args)
            .output()
            .expect("xdotool");
        assert!(
            o.status.success(),
            "xdotool: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
    };
    let before = yaw().expect("yaw");
    // Over the panel (its lower, empty part): egui consumes the press; no orbit.
    drag(60, 180, 300);
    let after_panel = yaw().expect("yaw");
    // Over the 3D view: the same drag orbits.
    drag(300, 420, 300);
    let after_view = yaw().expect("yaw");
    drop(child);
    let _ = reader.join();
    eprintln!("yaw: {before} → {after_panel} (drag over the panel) → {after_view} (over the view)");
    assert_eq!(
        before, after_panel,
        "a drag over the panel orbited the camera"
    );
    assert!(
        (after_view - after_panel).abs() > 0.5,
        "a 120 px drag over the 3D view did not orbit: {after_panel} → {after_view}"
    );
}
