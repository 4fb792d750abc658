//! The viewer's image-warp mode without a window: dragging a handle moves the GPU-drawn grid
//! where the CPU warp says, and the rendered picture changes. Needs an adapter (skipped
//! without one, fails with SINEW_REQUIRE_GPU=1).

use glam::Vec2;
use sinew_gpu::{Camera, GpuContext, OffscreenTarget, Renderer, Scene};
use sinew_viewer::warp_image::WarpImage;

fn render(ctx: &GpuContext, r: &mut Renderer, img: &WarpImage, size: (u32, u32)) -> Vec<u8> {
    let target = OffscreenTarget::new(ctx, size.0, size.1).unwrap();
    let grids = [img.grid()];
    let mut scene = Scene::new(Camera::pixels(size.0 as f32, size.1 as f32));
    scene.grids = &grids;
    scene.clear = Some([0.0, 0.0, 0.0, 1.0]);
    target.render(ctx, r, &scene, |_| {});
    target.read_rgba(ctx).unwrap()
}

#[test]
fn dragging_a_warp_handle_moves_the_image() {
    let Some(ctx) = GpuContext::for_tests("viewer image warp") else {
        return;
    };
    let mut r = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    // A 64×64 image: left half red, right half blue.
    let (w, h) = (64u32, 64u32);
    let rgba: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            if i % w < w / 2 {
                [255, 0, 0, 255]
            } else {
                [0, 0, 255, 255]
            }
        })
        .collect();
    let mut img = WarpImage::new(&ctx, &r, "halves".into(), w, h, rgba).unwrap();
    let size = (128u32, 184u32);
    img.update(&ctx, size, true).unwrap();
    let before = render(&ctx, &mut r, &img, size);
    // Window ↔ image mapping round-trips, and picking finds the centre handle.
    let centre = img.to_window(img.targets[4], size);
    assert!((img.to_image(centre, size) - img.targets[4]).length() < 1e-3);
    assert_eq!(img.pick(centre + Vec2::new(2.0, -1.0), size, 12.0), Some(4));
    assert_eq!(img.pick(Vec2::new(-100.0, -100.0), size, 12.0), None);
    // Drag the centre handle right by 20 window pixels (10 image pixels at scale ~1.9).
    let (scale, _) = img.layout(size.0, size.1);
    let from = img.targets[4];
    img.drag(4, Vec2::new(20.0, 0.0), size);
    assert!((img.targets[4] - from - Vec2::new(20.0 / scale, 0.0)).length() < 1e-3);
    img.update(&ctx, size, false).unwrap();
    let after = render(&ctx, &mut r, &img, size);
    // CPU mode (sinew-deform's rasteriser on the rest grid) shows the same picture, up to
    // resampling: the image is drawn at about twice its size either way.
    img.set_cpu(true);
    assert!(img.cpu());
    img.update(&ctx, size, false).unwrap();
    let cpu = render(&ctx, &mut r, &img, size);
    let differ = after
        .chunks_exact(4)
        .zip(cpu.chunks_exact(4))
        .filter(|(a, b)| a.iter().zip(*b).any(|(x, y)| x.abs_diff(*y) > 64))
        .count();
    eprintln!(
        "GPU vs CPU warp: {differ} of {} pixels differ",
        size.0 * size.1
    );
    assert!(
        differ * 50 < (size.0 * size.1) as usize,
        "{differ} pixels differ"
    );
    img.set_cpu(false);
    img.update(&ctx, size, false).unwrap();
    assert_eq!(render(&ctx, &mut r, &img, size), after, "back to GPU mode");
    // The red/blue boundary moved right through the centre row: more red there now.
    let red = |px: &[u8], y: u32| {
        (0..size.0)
            .filter(|&x| {
                let p = &px[((y * size.0 + x) * 4) as usize..][..4];
                p[0] > 128 && p[2] < 128
            })
            .count()
    };
    let y = centre.y as u32;
    eprintln!(
        "red pixels on the centre row: {} -> {}",
        red(&before, y),
        red(&after, y)
    );
    assert!(
        red(&after, y) >= red(&before, y) + 10,
        "the boundary moved right"
    );
    // Dragging far outside clamps to the image; reset restores the rest handles.
    img.drag(4, Vec2::new(1e5, -1e5), size);
    assert_eq!(img.targets[4], Vec2::new((w - 1) as f32, 0.0));
    img.update(&ctx, size, false).unwrap();
    img.reset();
    assert_eq!(img.targets, img.rest);
    img.update(&ctx, size, false).unwrap();
    assert_eq!(render(&ctx, &mut r, &img, size), before);
}
