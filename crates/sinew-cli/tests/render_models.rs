//! The viewer's model (one character of the ECS Runtime, its meshes on the GPU backend) on the
//! shared glTF models: GPU output equal to the Runtime's CPU Deform set on Fox, CesiumMan and
//! RiggedFigure at several times (LBS and DQS), with and without a bent lattice cage, on morph
//! models and on node-transformed (rigid) meshes; an offscreen render of Fox whose silhouette
//! matches the CPU-projected, CPU-deformed triangles; and the `sinew render` command.

use glam::Vec3;
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{Deformers, GpuContext, OffscreenTarget, OrbitCamera, Renderer, Scene};
use sinew_testdata::shared_dir as shared;
use sinew_viewer::model::GpuModel;

/// Angle between two normals, accurate near zero (unlike `acos` of the dot product).
fn angle(a: Vec3, b: Vec3) -> f32 {
    a.cross(b).length().atan2(a.dot(b))
}

/// A smooth, non-trivial cage displacement (up to 5 % of the cage size) so the lattice
/// stage is exercised, not just the identity.
fn bend_cage(m: &mut GpuModel, phase: f32) {
    let size = m.cage.hi - m.cage.lo;
    for (c, d) in m.cage.disp.iter_mut().enumerate() {
        let a = c as f32 * 0.7 + phase;
        *d = Vec3::new(a.sin(), (1.3 * a).cos(), (0.4 * a).sin()) * size * 0.05;
    }
}

/// Holds `clip` at `t` and deforms on both paths (the GPU backend, then the Runtime's CPU
/// Deform set), checking every vertex of every part; returns the worst position error
/// (relative to the bounding-box diagonal) and normal angle. Leaves the model on the GPU.
fn compare(
    ctx: &GpuContext,
    m: &mut GpuModel,
    clip: Option<usize>,
    t: f32,
    what: &str,
) -> (f32, f32) {
    m.set_gpu(true);
    m.set_pose(ctx, clip, t).unwrap();
    let gpu: Vec<(Vec<Vec3>, Vec<Vec3>)> = (0..m.parts.len())
        .map(|i| m.read_back(ctx, i).unwrap())
        .collect();
    m.set_gpu(false);
    m.set_pose(ctx, clip, t).unwrap();
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for i in 0..m.parts.len() {
        for p in &m.cpu_streams(i).unwrap().positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
    }
    let d = (hi - lo).length();
    assert!(d > 0.0, "{what}: empty bounding box");
    let tol = 1e-5 * d;
    let (mut worst_p, mut worst_n) = (0.0f32, 0.0f32);
    for (i, (gp, gn)) in gpu.iter().enumerate() {
        let cpu = m.cpu_streams(i).unwrap();
        assert_eq!(gp.len(), cpu.positions.len(), "{what}: readback length");
        assert!(
            !cpu.normals.is_empty(),
            "{what}: part {i} has normals to compare"
        );
        for (v, (g, c)) in gp.iter().zip(&cpu.positions).enumerate() {
            let dp = (*g - *c).length();
            assert!(
                dp <= tol,
                "{what}: part {i} vertex {v} off by {dp:e} > {tol:e}"
            );
            worst_p = worst_p.max(dp);
        }
        for (v, (g, c)) in gn.iter().zip(&cpu.normals).enumerate() {
            let ang = angle(*g, *c);
            assert!(
                ang <= 1e-3,
                "{what}: part {i} vertex {v} normal off by {ang:e} rad: GPU {g}, CPU {c}"
            );
            worst_n = worst_n.max(ang);
        }
    }
    m.set_gpu(true);
    eprintln!("{what}: worst {worst_p:.2e} (tol {tol:.2e}), normals {worst_n:.2e} rad");
    (worst_p / d, worst_n)
}

#[test]
fn gpu_equals_cpu_kernels_on_fox_cesiumman_riggedfigure() {
    let dir = shared();
    let Some(ctx) = GpuContext::for_tests("GPU/CPU parity on glTF models") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    for file in [
        "Fox/Fox.glb",
        "CesiumMan/CesiumMan.glb",
        "RiggedFigure/RiggedFigure.glb",
    ] {
        let mut m = GpuModel::load(&ctx, &deformers, &dir.join("gltf").join(file)).unwrap();
        assert!(
            m.parts
                .iter()
                .any(|p| m.model.meshes[p.mesh].skin.is_some()),
            "{file} is skinned"
        );
        let clip = m.clip_index(None).unwrap();
        let clip = clip.unwrap_or_else(|| panic!("{file} has a clip"));
        let duration = m.model.clips[clip].duration();
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            m.set_method(method);
            for (k, f) in [0.1f32, 0.45, 0.8].into_iter().enumerate() {
                let t = f * duration;
                // Skin only (identity lattice), then skin followed by a bent lattice.
                m.cage.disp.iter_mut().for_each(|d| *d = Vec3::ZERO);
                compare(
                    &ctx,
                    &mut m,
                    Some(clip),
                    t,
                    &format!("{file} {method:?} t={t:.3}"),
                );
                bend_cage(&mut m, k as f32);
                compare(
                    &ctx,
                    &mut m,
                    Some(clip),
                    t,
                    &format!("{file} {method:?} t={t:.3} + lattice"),
                );
            }
        }
    }
}

#[test]
fn gpu_equals_cpu_morph_on_morph_models() {
    let dir = shared();
    let Some(ctx) = GpuContext::for_tests("GPU/CPU morph parity on glTF models") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    for file in [
        "AnimatedMorphSphere/AnimatedMorphSphere.gltf",
        "MorphStressTest/MorphStressTest.gltf",
    ] {
        let mut m = GpuModel::load(&ctx, &deformers, &dir.join("gltf").join(file)).unwrap();
        let targets: usize = m
            .parts
            .iter()
            .map(|p| m.model.meshes[p.mesh].morph.as_ref().map_or(0, |t| t.len()))
            .sum();
        assert!(targets > 0, "{file} has morph targets");
        let clip = m.clip_index(None).unwrap().unwrap();
        let duration = m.model.clips[clip].duration();
        // The rest pose as drawn (rigid meshes placed by their node), to see the morph move it.
        m.set_pose(&ctx, None, 0.0).unwrap();
        let rest: Vec<Vec<Vec3>> = (0..m.parts.len())
            .map(|i| m.read_back(&ctx, i).unwrap().0)
            .collect();
        let mut moved = 0.0f32;
        for f in [0.2f32, 0.5, 0.9] {
            let t = f * duration;
            m.cage.disp.iter_mut().for_each(|d| *d = Vec3::ZERO);
            compare(&ctx, &mut m, Some(clip), t, &format!("{file} t={t:.3}"));
            m.set_pose(&ctx, Some(clip), t).unwrap();
            for (i, r) in rest.iter().enumerate() {
                let (gp, _) = m.read_back(&ctx, i).unwrap();
                moved = gp
                    .iter()
                    .zip(r)
                    .map(|(a, b)| (*a - *b).length())
                    .fold(moved, f32::max);
            }
            bend_cage(&mut m, f);
            compare(
                &ctx,
                &mut m,
                Some(clip),
                t,
                &format!("{file} t={t:.3} + lattice"),
            );
        }
        assert!(
            moved > 1e-3,
            "{file}: the morph moved vertices (max {moved})"
        );
    }
}

#[test]
fn gpu_equals_cpu_lattice_on_transformed_unskinned_meshes() {
    let dir = shared();
    let Some(ctx) = GpuContext::for_tests("GPU/CPU lattice parity on node-transformed meshes")
    else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    for file in [
        "InterpolationTest/InterpolationTest.glb",
        "AnimatedMorphSphere/AnimatedMorphSphere.gltf",
    ] {
        let mut m = GpuModel::load(&ctx, &deformers, &dir.join("gltf").join(file)).unwrap();
        let placed = m
            .parts
            .iter()
            .filter(|p| m.model.meshes[p.mesh].joint.is_some())
            .count();
        eprintln!(
            "{file}: {placed} of {} parts placed rigidly by their node",
            m.parts.len()
        );
        let clip = m.clip_index(None).unwrap();
        for (k, t) in [0.0f32, 0.7].into_iter().enumerate() {
            bend_cage(&mut m, k as f32 + 0.5);
            compare(&ctx, &mut m, clip, t, &format!("{file} t={t} + lattice"));
        }
        if file.starts_with("InterpolationTest") {
            assert!(placed > 0, "{file} has node-transformed meshes");
            // At the rest pose a cage displacement moves the model-space vertices by the
            // lattice's own amount: the lattice works in model space, not in the mesh's.
            m.cage
                .disp
                .iter_mut()
                .for_each(|d| *d = Vec3::new(0.0, 0.1, 0.0));
            m.set_pose(&ctx, None, 0.0).unwrap();
            let pose = m.runtime.model_pose(m.character).unwrap().to_vec();
            for (i, p) in m.parts.iter().enumerate() {
                let (moved, _) = m.read_back(&ctx, i).unwrap();
                let mesh = &m.model.meshes[p.mesh];
                let place = mesh
                    .joint
                    .map_or(glam::Affine3A::IDENTITY, |j| pose[j as usize]);
                for (a, r) in moved.iter().zip(&mesh.positions) {
                    let d = *a - place.transform_point3(*r);
                    assert!(
                        (d - Vec3::new(0.0, 0.1, 0.0)).length() < 1e-4,
                        "{file} part {i}: moved by {d}"
                    );
                }
            }
        }
    }
}

/// Pixel-centre coverage of a triangle (any winding).
fn raster(mask: &mut [bool], w: u32, h: u32, a: (f32, f32), b: (f32, f32), c: (f32, f32)) {
    let edge = |p: (f32, f32), q: (f32, f32), x: f32, y: f32| {
        (q.0 - p.0) * (y - p.1) - (q.1 - p.1) * (x - p.0)
    };
    let area = edge(a, b, c.0, c.1);
    if area.abs() < 1e-12 {
        return;
    }
    let x0 = a.0.min(b.0).min(c.0).floor().max(0.0) as u32;
    let x1 = (a.0.max(b.0).max(c.0).ceil() as i64).clamp(0, w as i64) as u32;
    let y0 = a.1.min(b.1).min(c.1).floor().max(0.0) as u32;
    let y1 = (a.1.max(b.1).max(c.1).ceil() as i64).clamp(0, h as i64) as u32;
    for y in y0..y1 {
        for x in x0..x1 {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let e0 = edge(a, b, px, py) * area.signum();
            let e1 = edge(b, c, px, py) * area.signum();
            let e2 = edge(c, a, px, py) * area.signum();
            if e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0 {
                mask[(y * w + x) as usize] = true;
            }
        }
    }
}

#[test]
fn fox_render_silhouette_matches_cpu_projection() {
    let dir = shared();
    let Some(ctx) = GpuContext::for_tests("Fox silhouette render") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mut m = GpuModel::load(&ctx, &deformers, &dir.join("gltf/Fox/Fox.glb")).unwrap();
    let clip = m.clip_index(Some("Survey")).unwrap();
    m.set_pose(&ctx, clip, 1.3).unwrap();
    let (w, h) = (256u32, 256u32);
    let (lo, hi) = m.rest_bounds();
    let mut orbit = OrbitCamera::framing(lo, hi);
    orbit.yaw = 0.6;
    let cam = orbit.camera(1.0);
    let target = OffscreenTarget::new(&ctx, w, h).unwrap();
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let meshes = m.draw_meshes([0.9, 0.6, 0.3, 1.0]);
    let mut scene = Scene::new(cam);
    scene.clear = Some([0.0, 0.0, 0.0, 1.0]);
    scene.meshes = &meshes;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    drop(meshes);
    let rgba = target.read_rgba(&ctx).unwrap();
    let gpu: Vec<bool> = rgba
        .chunks_exact(4)
        .map(|p| p[0] > 4 || p[1] > 4 || p[2] > 4)
        .collect();

    // The same pose deformed by the Runtime on the CPU, projected and rasterised here.
    m.set_gpu(false);
    m.set_pose(&ctx, clip, 1.3).unwrap();
    let mut cpu = vec![false; (w * h) as usize];
    for (i, part) in m.parts.iter().enumerate() {
        let streams = m.cpu_streams(i).unwrap();
        let proj: Vec<Option<(f32, f32)>> = streams
            .positions
            .iter()
            .map(|v| cam.project(*v, w as f32, h as f32))
            .collect();
        for t in part.indices.chunks_exact(3) {
            if let (Some(a), Some(b), Some(c)) = (
                proj[t[0] as usize],
                proj[t[1] as usize],
                proj[t[2] as usize],
            ) {
                raster(&mut cpu, w, h, a, b, c);
            }
        }
    }
    let inter = gpu.iter().zip(&cpu).filter(|(a, b)| **a && **b).count();
    let union = gpu.iter().zip(&cpu).filter(|(a, b)| **a || **b).count();
    let iou = inter as f32 / union.max(1) as f32;
    eprintln!(
        "Fox silhouette: GPU {} px, CPU {} px, IoU {iou:.4}",
        gpu.iter().filter(|&&b| b).count(),
        cpu.iter().filter(|&&b| b).count()
    );
    assert!(
        union > 2000,
        "the fox covers a reasonable part of the frame ({union} px)"
    );
    assert!(iou > 0.9, "silhouette IoU {iou}");
}

/// Runs the `sinew` binary.
fn sinew(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(args)
        .output()
        .expect("running sinew")
}

#[test]
fn sinew_render_writes_a_png_of_the_requested_size() {
    let dir = shared();
    if GpuContext::for_tests("sinew render").is_none() {
        return;
    }
    let fox = dir.join("gltf/Fox/Fox.glb");
    let out = std::env::temp_dir().join(format!("sinew-render-{}.png", std::process::id()));
    let o = sinew(&[
        "render".as_ref(),
        fox.as_os_str(),
        "--clip".as_ref(),
        "Walk".as_ref(),
        "--time".as_ref(),
        "0.3".as_ref(),
        "--skin".as_ref(),
        "dqs".as_ref(),
        "--size".as_ref(),
        "200x120".as_ref(),
        "--skeleton".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert!(
        o.status.success(),
        "sinew render failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let img = image::open(&out).expect("rendered PNG").to_rgba8();
    let _ = std::fs::remove_file(&out);
    assert_eq!(img.dimensions(), (200, 120));
    let bg = *img.get_pixel(0, 0);
    eprintln!(
        "sinew render: {}",
        String::from_utf8_lossy(&o.stderr).trim()
    );
    let covered = img.pixels().filter(|p| p.0 != bg.0).count();
    assert!(covered > 800, "the fox covers {covered} of 24000 pixels");

    // Bad input is an error naming the object, not a panic.
    let o = sinew(&[
        "render".as_ref(),
        fox.as_os_str(),
        "--clip".as_ref(),
        "Nope".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "an unknown clip must fail");
    assert!(err.contains("\"Nope\"") && err.contains("Survey"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let missing = dir.join("gltf/NoSuchModel.glb");
    let o = sinew(&["render".as_ref(), missing.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("NoSuchModel.glb"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let o = sinew(&[
        "render".as_ref(),
        fox.as_os_str(),
        "--size".as_ref(),
        "0x10".as_ref(),
    ]);
    assert!(!o.status.success(), "a zero size must fail");
}

#[test]
fn without_an_adapter_render_fails_by_saying_how_to_get_one_and_demo_keeps_going() {
    let dir = shared();
    // No DX12 on this platform: wgpu finds no adapter, as on a machine without a GPU driver.
    let fox = dir.join("gltf/Fox/Fox.glb");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
        .env("WGPU_BACKEND", "dx12")
        .args(["render".as_ref(), fox.as_os_str()])
        .output()
        .expect("running sinew");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "render without an adapter must fail");
    assert!(
        err.contains("no GPU adapter") && err.contains("mesa-vulkan-drivers"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn demo_writes_gpu_pictures_or_says_it_skipped_them() {
    let out = std::env::temp_dir().join(format!("sinew-demo-gpu-{}", std::process::id()));
    let run = |backend: Option<&str>| {
        let _ = std::fs::remove_dir_all(&out);
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_sinew"));
        cmd.args(["demo".as_ref(), "--out".as_ref(), out.as_os_str()]);
        if let Some(b) = backend {
            cmd.env("WGPU_BACKEND", b);
        }
        let o = cmd.output().expect("running sinew demo");
        assert!(
            o.status.success(),
            "sinew demo failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let stdout = run(Some("dx12"));
    assert!(stdout.contains("gpu demo: skipped"), "{stdout}");
    assert!(out.join("warp_rigid.png").is_file(), "CPU outputs kept");
    assert!(!out.join("gpu_arms.png").exists());
    if GpuContext::for_tests("demo GPU pictures").is_some() {
        let stdout = run(None);
        for f in ["gpu_arms.png", "gpu_lattice.png", "gpu_warp.png"] {
            let img = image::open(out.join(f))
                .unwrap_or_else(|e| panic!("{f}: {e}\n{stdout}"))
                .to_rgba8();
            let first = *img.get_pixel(0, 0);
            let differing = img.pixels().filter(|p| p.0 != first.0).count();
            assert!(differing > 10_000, "{f} nearly blank ({differing} pixels)");
        }
        assert!(
            stdout.contains("gpu lattice:") && stdout.contains("gpu warp:"),
            "{stdout}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
