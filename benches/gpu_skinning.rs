//! GPU skinning throughput: LBS and DQS over 1,000,000 vertices in one batch (100 instances of
//! 10,000 vertices, 4 influences, 32-joint palettes), one dispatch per frame, palette upload of
//! every instance included, waiting for completion. Prints the adapter; numbers from a
//! software adapter (llvmpipe) are for regressions only. Without an adapter it reports the skip.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Affine3A, Quat, Vec3};
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{DeformBatch, Deformers, GpuContext, MeshDesc, SkinDesc};
use sinew_math::SkinPalette;

const INSTANCES: usize = 100;
const VERTS: usize = 10_000;
const JOINTS: usize = 32;
const K: usize = 4;

fn mesh() -> (Vec<Vec3>, Vec<Vec3>, Vec<u16>, Vec<f32>) {
    let mut p = Vec::with_capacity(VERTS);
    let mut n = Vec::with_capacity(VERTS);
    let mut j = Vec::with_capacity(VERTS * K);
    let mut w = Vec::with_capacity(VERTS * K);
    for v in 0..VERTS {
        let a = v as f32 * 0.37;
        let y = v as f32 / VERTS as f32 * 2.0;
        p.push(Vec3::new(a.cos() * 0.2, y, a.sin() * 0.2));
        n.push(Vec3::new(a.cos(), 0.0, a.sin()));
        let base = (v * JOINTS / VERTS) as u16;
        for k in 0..K as u16 {
            j.push((base + k) % JOINTS as u16);
        }
        w.extend([0.4, 0.3, 0.2, 0.1]);
    }
    (p, n, j, w)
}

fn bench(c: &mut Criterion) {
    let ctx = match GpuContext::new() {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("gpu_skinning skipped: {e}");
            return;
        }
    };
    eprintln!("gpu_skinning adapter: {}", ctx.describe());
    let deformers = Deformers::new(&ctx);
    let (p, n, j, w) = mesh();
    let skin = SkinDesc {
        influences: K,
        joints: &j,
        weights: &w,
        palette_len: JOINTS,
        cor_centres: None,
    };
    let desc = MeshDesc {
        positions: &p,
        normals: &n,
        morph: None,
        skin: Some(skin),
        lattice: None,
        tangents: None,
        warp: None,
    };
    let mut batch = DeformBatch::new(&ctx, &deformers, &vec![desc; INSTANCES]).expect("batch");
    // Two animated palettes (computed up front: the benchmark measures upload + dispatch, not
    // palette math), alternated per frame so every upload carries new data.
    let palettes: Vec<SkinPalette> = (0..2)
        .map(|f| {
            let mats: Vec<Affine3A> = (0..JOINTS)
                .map(|i| {
                    let a = f as f32 * 0.3 + i as f32 * 0.1;
                    Affine3A::from_rotation_translation(
                        Quat::from_rotation_y(a),
                        Vec3::new(0.0, 0.01 * a.sin(), 0.0),
                    )
                })
                .collect();
            let mut pal = SkinPalette::with_len(JOINTS);
            pal.set_from_matrices(&mats);
            pal
        })
        .collect();
    let mut frame = 0u32;
    let mut group = c.benchmark_group("gpu_skinning");
    group.throughput(Throughput::Elements((INSTANCES * VERTS) as u64));
    group.sample_size(10);
    for (name, method) in [("lbs_1M", SkinMethod::Lbs), ("dqs_1M", SkinMethod::Dqs)] {
        batch.set_method_all(method);
        group.bench_function(name, |b| {
            b.iter(|| {
                frame += 1;
                let pal = &palettes[(frame % 2) as usize];
                for i in 0..INSTANCES {
                    batch.set_palette(i, pal).expect("palette");
                }
                batch.run(&ctx);
                ctx.wait().expect("gpu wait");
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
