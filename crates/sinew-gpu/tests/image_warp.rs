//! The GPU image warp (`GpuImageWarp`) against the CPU `sinew_deform::warp::ImageWarp`: a photo
//! (astronaut, scaled to 256²) and a synthetic checkerboard with alpha, warped by moved handles
//! for affine, similarity and rigid MLS; the deformed grid within 1e-5 of the image diagonal,
//! the pixels within 1/255 mean absolute difference per channel, at most 0.1 % of pixels off
//! by more than 8/255 (a pixel centre within the rasteriser's sub-pixel snap — or the f32 vs
//! f64 MLS difference — of a triangle edge may go to the neighbour triangle, or at the
//! image's border be covered on one side only: measured at most 0.003 %, about two pixels of
//! 65,536, on llvmpipe; each such pixel is asserted to lie within 0.01 px of a triangle edge);
//! the identity warp; errors;
//! and a sprite with a `SpriteImage` adopted by `GpuBackend`, frame after frame, against the
//! CPU sprite system's image.

use std::sync::Arc;

use glam::{Mat2, Vec2, Vec3};
use image::RgbaImage;
use sinew_deform::warp::{ImageWarp, MlsMethod};
use sinew_ecs::{
    Deformer, HandleTargets, MeshAsset, Runtime, RuntimeConfig, SpriteImage, WarpStage,
    spawn_sprite,
};
use sinew_gpu::ecs::GpuBackend;
use sinew_gpu::{Deformers, GpuContext, GpuImageWarp};

const SIZE: u32 = 256;

fn photo() -> RgbaImage {
    let src = image::open(sinew_testdata::image("astronaut.png"))
        .expect("astronaut.png (SINEW_SHARED/images)")
        .to_rgba8();
    image::imageops::resize(&src, SIZE, SIZE, image::imageops::FilterType::Triangle)
}

/// 16-pixel squares, colour varying across the image, alpha 255 / 128.
fn checkerboard() -> RgbaImage {
    RgbaImage::from_fn(SIZE, SIZE, |x, y| {
        let on = ((x / 16) + (y / 16)) % 2 == 0;
        if on {
            image::Rgba([255, (x % 256) as u8, (y % 256) as u8, 255])
        } else {
            image::Rgba([0, 40, 200, 128])
        }
    })
}

fn handles() -> Vec<Vec2> {
    vec![
        Vec2::new(40.0, 40.0),
        Vec2::new(215.0, 36.5),
        Vec2::new(128.0, 128.0),
        Vec2::new(45.5, 210.0),
        Vec2::new(200.2, 205.1),
        Vec2::new(128.0, 60.0),
    ]
}

/// Targets: a rotation by `angle` about the centre, a shift and a per-handle wobble, clamped
/// inside the image.
fn moved(angle: f32, shift: Vec2, wobble: f32) -> Vec<Vec2> {
    let c = Vec2::splat(127.5);
    let rot = Mat2::from_angle(angle);
    handles()
        .iter()
        .enumerate()
        .map(|(i, &h)| {
            let w = Vec2::new((1.3 * i as f32).sin(), (0.7 * i as f32 + 1.0).cos()) * wobble;
            (rot * (h - c) + c + shift + w).clamp(Vec2::ZERO, Vec2::splat((SIZE - 1) as f32))
        })
        .collect()
}

/// Mean absolute difference per channel (in 1/255 units), the largest, and the fraction of
/// pixels with a channel off by more than 8.
fn compare(gpu: &[u8], cpu: &[u8]) -> (f64, u8, f64) {
    assert_eq!(gpu.len(), cpu.len());
    let mut sum = 0u64;
    let mut max = 0u8;
    let mut bad = 0usize;
    for (g, c) in gpu.chunks_exact(4).zip(cpu.chunks_exact(4)) {
        let d = g.iter().zip(c).map(|(a, b)| a.abs_diff(*b));
        let m = d.clone().max().unwrap();
        sum += d.map(u64::from).sum::<u64>();
        max = max.max(m);
        bad += usize::from(m > 8);
    }
    (
        sum as f64 / gpu.len() as f64,
        max,
        bad as f64 / (gpu.len() / 4) as f64,
    )
}

/// Distance from `p` to the nearest triangle edge of a deformed `cells × cells` grid.
fn edge_distance(grid: &[Vec2], cells: usize, p: Vec2) -> f32 {
    let n = cells + 1;
    let seg = |a: Vec2, b: Vec2| {
        let d = b - a;
        let t = ((p - a).dot(d) / d.length_squared().max(1e-30)).clamp(0.0, 1.0);
        p.distance(a + t * d)
    };
    let mut best = f32::MAX;
    for j in 0..n {
        for i in 0..n {
            let a = grid[j * n + i];
            if i + 1 < n {
                best = best.min(seg(a, grid[j * n + i + 1]));
            }
            if j + 1 < n {
                best = best.min(seg(a, grid[(j + 1) * n + i]));
            }
            if i + 1 < n && j + 1 < n {
                best = best.min(seg(a, grid[(j + 1) * n + i + 1]));
            }
        }
    }
    best
}

/// Asserts the pixel bounds of the module docs and that every pixel off by more than 8/255
/// has its centre within 0.01 px of a triangle edge of the CPU's deformed grid (`cells` per
/// axis): the GPU's sub-pixel snap (1/256 px on llvmpipe) plus the f32 MLS difference.
fn assert_close(what: &str, gpu: &[u8], cpu: &[u8], grid: &[Vec2], cells: usize) -> (f64, u8, f64) {
    let (mean, max, frac) = compare(gpu, cpu);
    let mut far = 0.0f32;
    for (i, (g, c)) in gpu.chunks_exact(4).zip(cpu.chunks_exact(4)).enumerate() {
        if g.iter().zip(c).any(|(a, b)| a.abs_diff(*b) > 8) {
            let p = Vec2::new((i as u32 % SIZE) as f32, (i as u32 / SIZE) as f32);
            let d = edge_distance(grid, cells, p);
            far = far.max(d);
            assert!(
                d <= 0.01,
                "{what}: pixel {p} differs ({g:?} vs {c:?}) {d} px from any triangle edge"
            );
        }
    }
    // Where the outliers are (a few), to tell edge snapping from a wrong rule.
    let outliers: Vec<_> = gpu
        .chunks_exact(4)
        .zip(cpu.chunks_exact(4))
        .enumerate()
        .filter(|(_, (g, c))| g.iter().zip(*c).any(|(a, b)| a.abs_diff(*b) > 8))
        .take(4)
        .map(|(i, (g, c))| (i as u32 % SIZE, i as u32 / SIZE, g.to_vec(), c.to_vec()))
        .collect();
    if !outliers.is_empty() {
        eprintln!(
            "{what}: outliers (x, y, gpu, cpu) {outliers:?}, at most {far:.5} px from an edge"
        );
    }
    eprintln!(
        "{what}: mean |Δ| {mean:.4}/255, max {max}/255, {:.3} % of pixels > 8/255",
        frac * 100.0
    );
    assert!(mean <= 1.0, "{what}: mean |Δ| {mean}/255 > 1/255");
    assert!(
        frac <= 0.001,
        "{what}: {:.3} % of pixels > 8/255",
        frac * 100.0
    );
    (mean, max, frac)
}

#[test]
fn gpu_image_warp_matches_the_cpu_image_warp() {
    let Some(ctx) = GpuContext::for_tests("GPU image warp") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let diag = (2.0f32).sqrt() * SIZE as f32;
    let images = [("photo", photo()), ("checkerboard", checkerboard())];
    let mut worst = (0.0f64, 0u8, 0.0f64);
    for (name, src) in &images {
        for method in [MlsMethod::Affine, MlsMethod::Similarity, MlsMethod::Rigid] {
            for cells in [32usize, 64] {
                let mut cpu = ImageWarp::new(SIZE, SIZE, method, 1.0, cells, &handles()).unwrap();
                let mut gpu = GpuImageWarp::new(&ctx, &deformers, &cpu, src.as_raw()).unwrap();
                assert_eq!(gpu.size(), (SIZE, SIZE));
                for (k, targets) in [
                    moved(0.2, Vec2::new(6.0, -4.0), 9.0),
                    moved(-0.35, Vec2::new(-10.0, 3.0), 14.0),
                ]
                .iter()
                .enumerate()
                {
                    let mut out = RgbaImage::new(SIZE, SIZE);
                    cpu.warp(targets, src, &mut out).unwrap();
                    gpu.warp(&ctx, targets).unwrap();
                    let grid = gpu.read_grid(&ctx).unwrap();
                    let err = grid
                        .iter()
                        .zip(cpu.deformed_grid())
                        .map(|(a, b)| a.distance(*b))
                        .fold(0.0f32, f32::max);
                    assert!(
                        err <= 1e-5 * diag,
                        "{name} {method:?} {cells} cells pose {k}: grid error {err} px"
                    );
                    let pixels = gpu.read_rgba(&ctx).unwrap();
                    let what = format!("{name} {method:?} {cells} cells pose {k}");
                    let (mean, max, frac) =
                        assert_close(&what, &pixels, out.as_raw(), cpu.deformed_grid(), cells);
                    worst = (worst.0.max(mean), worst.1.max(max), worst.2.max(frac));
                }
            }
        }
    }
    eprintln!(
        "worst over all cases: mean {:.4}/255, max {}/255, {:.3} % > 8/255",
        worst.0,
        worst.1,
        worst.2 * 100.0
    );
}

#[test]
fn identity_gpu_image_warp_reproduces_the_source() {
    let Some(ctx) = GpuContext::for_tests("GPU image warp identity") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let src = checkerboard();
    let mut cpu = ImageWarp::new(SIZE, SIZE, MlsMethod::Rigid, 1.0, 32, &handles()).unwrap();
    let mut gpu = GpuImageWarp::new(&ctx, &deformers, &cpu, src.as_raw()).unwrap();
    gpu.warp(&ctx, &handles()).unwrap();
    let pixels = gpu.read_rgba(&ctx).unwrap();
    let mut out = RgbaImage::new(SIZE, SIZE);
    cpu.warp(&handles(), &src, &mut out).unwrap();
    // At rest every pixel centre samples itself, up to rounding: the CPU's f32 affine map and
    // the GPU's interpolated rest position may land a hair before the centre, moving a
    // fixed-point weight by one step of 1/256 (about one unit per axis, plus rounding, between
    // texels differing by up to 255).
    for (who, img) in [("CPU", &out.as_raw()[..]), ("GPU", &pixels[..])] {
        let (mean, max, _) = compare(img, src.as_raw());
        let changed = img
            .chunks_exact(4)
            .zip(src.as_raw().chunks_exact(4))
            .filter(|(a, b)| a != b)
            .count();
        eprintln!(
            "{who} identity: mean |Δ| {mean:.4}/255, max {max}/255, {:.3} % of pixels not exact",
            100.0 * changed as f64 / (SIZE * SIZE) as f64
        );
        assert!(
            mean <= 0.05 && max <= 3,
            "{who} identity: mean {mean}, max {max}"
        );
    }
    assert_close(
        "identity GPU vs CPU",
        &pixels,
        out.as_raw(),
        cpu.deformed_grid(),
        32,
    );
}

#[test]
fn gpu_image_warp_errors_name_the_input() {
    let Some(ctx) = GpuContext::for_tests("GPU image warp errors") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let cpu = ImageWarp::new(SIZE, SIZE, MlsMethod::Rigid, 1.0, 16, &handles()).unwrap();
    let err = GpuImageWarp::new(&ctx, &deformers, &cpu, &[0; 12])
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("256x256") && err.contains("got 12"), "{err}");
    let src = checkerboard();
    let mut gpu = GpuImageWarp::new(&ctx, &deformers, &cpu, src.as_raw()).unwrap();
    let mut t = handles();
    t[3] = Vec2::new(300.0, 10.0);
    let err = gpu.warp(&ctx, &t).unwrap_err().to_string();
    assert!(err.contains("handle 3") && err.contains("outside"), "{err}");
    let err = gpu.warp(&ctx, &t[..2]).unwrap_err().to_string();
    assert!(err.contains("2 warp targets for 6 handles"), "{err}");
}

/// A flat grid mesh over the image (the sprite's own mesh, warped by its stage).
fn sprite_mesh() -> Arc<MeshAsset> {
    let n = 9;
    let s = (SIZE - 1) as f32 / (n - 1) as f32;
    let p: Vec<Vec3> = (0..n * n)
        .map(|k| Vec3::new((k % n) as f32 * s, (k / n) as f32 * s, 0.0))
        .collect();
    Arc::new(MeshAsset::new("sprite", p, None, None, Vec::new(), None).unwrap())
}

#[test]
fn sprite_image_warps_on_the_gpu_inside_the_ecs() {
    let Some(ctx) = GpuContext::for_tests("GPU sprite image warp") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let src = Arc::new(photo());
    let mut sprites = Vec::new();
    for method in [MlsMethod::Affine, MlsMethod::Similarity, MlsMethod::Rigid] {
        let stage = WarpStage::new(method, 1.0, handles()).unwrap();
        let e = spawn_sprite(
            rt.world_mut(),
            sprite_mesh(),
            vec![Deformer::warp(stage)],
            handles(),
        );
        let image = SpriteImage::new(src.clone(), method, 1.0, 32, &handles()).unwrap();
        rt.world_mut().entity_mut(e).insert(image);
        sprites.push((e, method));
    }
    let adopted: Vec<_> = sprites.iter().map(|s| s.0).collect();
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &adopted)
        .expect("adopt sprites with images");
    for frame in 0..4 {
        let f = frame as f32;
        for &(e, _) in &sprites {
            rt.world_mut().get_mut::<HandleTargets>(e).unwrap().0 =
                moved(0.1 * f, Vec2::new(2.0 * f, -f), 3.0 * f);
        }
        rt.run_frame();
        backend.run(&ctx, rt.world()).expect("gpu run");
        for &(e, method) in &sprites {
            let (gpu, generation) = backend.image(e).expect("sprite image on the GPU");
            assert_eq!(generation, frame as u64 + 1, "{method:?} frame {frame}");
            let pixels = gpu.read_rgba(&ctx).unwrap();
            let cpu = rt.world().get::<SpriteImage>(e).unwrap();
            assert_close(
                &format!("ECS sprite {method:?} frame {frame}"),
                &pixels,
                cpu.output.as_raw(),
                cpu.warp.deformed_grid(),
                cpu.warp.cells(),
            );
        }
    }
    // Targets unchanged: no new GPU warp (the CPU system's trigger).
    rt.run_frame();
    backend.run(&ctx, rt.world()).unwrap();
    assert_eq!(backend.image(sprites[0].0).unwrap().1, 4);
    // Targets the CPU image warp rejects (outside the image): skipped, image kept.
    let mut t = handles();
    t[0] = Vec2::new(-5.0, 0.0);
    rt.world_mut()
        .get_mut::<HandleTargets>(sprites[0].0)
        .unwrap()
        .0 = t;
    rt.run_frame();
    backend.run(&ctx, rt.world()).unwrap();
    assert_eq!(backend.image(sprites[0].0).unwrap().1, 4);
}

/// The GPU-warped image drawn by the renderer (`Renderer::create_grid_for_view` over its sRGB
/// view), one texel per window pixel: the warped pixels, up to the sRGB round trip, with the
/// clear colour where the warp left the image transparent.
#[test]
fn gpu_warped_image_draws_through_the_renderer() {
    use sinew_gpu::{Camera, GridVertex, OFFSCREEN_FORMAT, OffscreenTarget, Renderer, Scene};
    let Some(ctx) = GpuContext::for_tests("GPU warped image drawn") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let src = photo();
    let cpu = ImageWarp::new(SIZE, SIZE, MlsMethod::Rigid, 1.0, 32, &handles()).unwrap();
    let mut gpu = GpuImageWarp::new(&ctx, &deformers, &cpu, src.as_raw()).unwrap();
    gpu.warp(&ctx, &moved(0.3, Vec2::new(8.0, 5.0), 10.0))
        .unwrap();
    let warped = gpu.read_rgba(&ctx).unwrap();
    let mut renderer = Renderer::new(&ctx, OFFSCREEN_FORMAT);
    let s = SIZE as f32;
    let corner = |x: f32, y: f32| GridVertex {
        position: [x * s, y * s],
        uv: [x, y],
    };
    let quad = [
        corner(0.0, 0.0),
        corner(1.0, 0.0),
        corner(0.0, 1.0),
        corner(1.0, 1.0),
    ];
    let grid = renderer
        .create_grid_for_view(
            &ctx,
            gpu.output_view_srgb(),
            gpu.size(),
            &quad,
            &[0, 2, 1, 1, 2, 3],
        )
        .unwrap();
    assert_eq!(grid.image_size(), (SIZE, SIZE));
    let err = grid
        .update_image(&ctx, src.as_raw())
        .unwrap_err()
        .to_string();
    assert!(err.contains("made elsewhere"), "{err}");
    let target = OffscreenTarget::new(&ctx, SIZE, SIZE).unwrap();
    let grids = [&grid];
    let mut scene = Scene::new(Camera::pixels(s, s));
    scene.clear = Some([0.0, 0.0, 0.0, 1.0]);
    scene.background = None;
    scene.grids = &grids;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    let shown = target.read_rgba(&ctx).unwrap();
    let (mut opaque, mut worst) = (0usize, 0u8);
    for (w, d) in warped.chunks_exact(4).zip(shown.chunks_exact(4)) {
        if w[3] == 255 {
            opaque += 1;
            for c in 0..3 {
                worst = worst.max(w[c].abs_diff(d[c]));
            }
        } else if w[3] == 0 {
            assert_eq!(
                &d[..3],
                &[0, 0, 0],
                "transparent pixels show the clear colour"
            );
        }
    }
    eprintln!("drawn warped image: {opaque} opaque pixels, max |Δ| {worst}/255");
    assert!(
        opaque > (SIZE * SIZE) as usize / 2 && worst <= 2,
        "max |Δ| {worst}"
    );
}
