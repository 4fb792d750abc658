//! GPU deformers and renderer on the shared glTF models: parity with sinew-deform's CPU
//! kernels on Fox, CesiumMan and RiggedFigure at several times (LBS and DQS), and an offscreen
//! render of Fox whose silhouette matches the CPU-projected, CPU-skinned triangles.

#[allow(dead_code)]
#[path = "../../sinew-viewer/src/model.rs"]
mod model;

use std::path::PathBuf;

use glam::Vec3;
use model::GpuModel;
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{Deformers, GpuContext, GpuVertex, OffscreenTarget, OrbitCamera, Renderer, Scene};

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

fn diag(p: &[GpuVertex]) -> f32 {
    let mut lo = Vec3::splat(f32::MAX);
    let mut hi = Vec3::splat(f32::MIN);
    for v in p {
        let q = Vec3::from_slice(&v.position[..3]);
        lo = lo.min(q);
        hi = hi.max(q);
    }
    (hi - lo).length()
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
        let clip = m.clip_index(None).unwrap();
        let duration = clip.map_or(0.0, |c| m.model.animations[c].duration());
        let mut cpu = Vec::new();
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            m.set_method(method);
            for f in [0.1f32, 0.45, 0.8] {
                let t = clip.map_or(0.0, |c| m.model.animations[c].start) + f * duration;
                m.set_pose(clip, t).unwrap();
                m.batch.run(&ctx);
                m.cpu_deform(&mut cpu).unwrap();
                let tol = 1e-5 * diag(&cpu);
                let (mut worst_p, mut worst_n) = (0.0f32, 0.0f32);
                for part in &m.parts {
                    let r = m.batch.instances()[part.instance].vertices.clone();
                    let (gp, gn) = m.batch.read_back(&ctx, part.instance).unwrap();
                    for (i, v) in cpu[r.start as usize..r.end as usize].iter().enumerate() {
                        let dp = (gp[i] - Vec3::from_slice(&v.position[..3])).length();
                        let cn = Vec3::from_slice(&v.normal[..3]);
                        let ang = gn[i]
                            .normalize()
                            .dot(cn.normalize())
                            .clamp(-1.0, 1.0)
                            .acos();
                        assert!(
                            dp <= tol,
                            "{file} {method:?} t={t}: vertex {i} off by {dp:e} > {tol:e}"
                        );
                        assert!(
                            ang <= 1e-3,
                            "{file} {method:?} t={t}: vertex {i} normal off by {ang:e} rad"
                        );
                        worst_p = worst_p.max(dp);
                        worst_n = worst_n.max(ang);
                    }
                }
                eprintln!(
                    "{file} {method:?} t={t:.3}: worst {worst_p:.2e} (tol {tol:.2e}), normals {worst_n:.2e} rad"
                );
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
    m.set_pose(clip, 1.3).unwrap();
    m.batch.run(&ctx);
    let (w, h) = (256u32, 256u32);
    let (lo, hi) = m.rest_bounds();
    let mut orbit = OrbitCamera::framing(lo, hi);
    orbit.yaw = 0.6;
    let cam = orbit.camera(1.0);
    let target = OffscreenTarget::new(&ctx, w, h).unwrap();
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let meshes = m.draw_meshes(m.batch.output(), [0.9, 0.6, 0.3, 1.0]);
    let mut scene = Scene::new(cam);
    scene.clear = Some([0.0, 0.0, 0.0, 1.0]);
    scene.meshes = &meshes;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    let rgba = target.read_rgba(&ctx).unwrap();
    let gpu: Vec<bool> = rgba
        .chunks_exact(4)
        .map(|p| p[0] > 4 || p[1] > 4 || p[2] > 4)
        .collect();

    let mut cpu_vertices = Vec::new();
    m.cpu_deform(&mut cpu_vertices).unwrap();
    let mut cpu = vec![false; (w * h) as usize];
    for part in &m.parts {
        let base = m.batch.instances()[part.instance].vertices.start as usize;
        let model = m.part_model_matrix(part);
        let proj: Vec<Option<(f32, f32)>> = cpu_vertices[base..base + part.normals.len()]
            .iter()
            .map(|v| {
                cam.project(
                    model.transform_point3(Vec3::from_slice(&v.position[..3])),
                    w as f32,
                    h as f32,
                )
            })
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
