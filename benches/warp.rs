//! MLS rigid image warp: 1024×1024 RGBA8, 16 handles, 64×64 grid, handles moving every frame
//! (per-frame = MLS of the grid + triangle setup + rasterisation/resampling), on rayon pools of
//! 1 and 2 threads; the precomputation (`ImageWarp::new`) is measured separately.
//! Run: `cargo bench --bench warp -- --warm-up-time 1 --measurement-time 3`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use glam::Vec2;
use image::{Rgba, RgbaImage};
use sinew_deform::warp::{ImageWarp, MlsMethod};
use std::hint::black_box;

const W: u32 = 1024;

fn handles() -> Vec<Vec2> {
    (0..16)
        .map(|i| {
            let (x, y) = (i % 4, i / 4);
            Vec2::new(128.0 + 256.0 * x as f32, 128.0 + 256.0 * y as f32)
        })
        .collect()
}

fn targets(rest: &[Vec2], frame: u64) -> Vec<Vec2> {
    let t = frame as f32 * 0.05;
    rest.iter()
        .enumerate()
        .map(|(i, p)| *p + 40.0 * Vec2::new((t + i as f32).sin(), (1.3 * t + 0.7 * i as f32).cos()))
        .collect()
}

fn bench(c: &mut Criterion) {
    let src = RgbaImage::from_fn(W, W, |x, y| {
        Rgba([
            (x / 4) as u8,
            (y / 4) as u8,
            (((x / 32 + y / 32) % 2) * 255) as u8,
            255,
        ])
    });
    let rest = handles();
    let mut group = c.benchmark_group("warp_1024_rigid_16h_64grid");
    group.bench_function("precompute", |b| {
        b.iter(|| ImageWarp::new(W, W, MlsMethod::Rigid, 1.0, 64, black_box(&rest)).expect("warp"))
    });
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut warp = ImageWarp::new(W, W, MlsMethod::Rigid, 1.0, 64, &rest).expect("warp");
        let mut dst = RgbaImage::new(W, W);
        let mut frame = 0u64;
        group.bench_function(BenchmarkId::new("frame", format!("{threads}t")), |b| {
            b.iter(|| {
                frame += 1;
                let q = targets(&rest, frame);
                pool.install(|| warp.warp(&q, &src, &mut dst).expect("frame"));
            })
        });
        let mut frame = 0u64;
        group.bench_function(BenchmarkId::new("grid_only", format!("{threads}t")), |b| {
            b.iter(|| {
                frame += 1;
                let q = targets(&rest, frame);
                pool.install(|| warp.deform_grid(&q).expect("grid"));
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
