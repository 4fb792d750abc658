//! Skinning throughput: LBS and DQS over 100,000 vertices, 64 joints, 4 influences, positions
//! and normals, on one thread and on all rayon threads, against a memcpy of the same bytes the
//! kernels touch (72 B per vertex: position, normal, 4 weights and 4 u16 joints in; position and
//! normal out — the memcpy copies a 72 B/vertex buffer). `lbs_1t`/`dqs_1t` run the automatic
//! backend (AVX2+FMA where the CPU has them); `_sse2` and `_scalar` force the 4-wide SSE2 path
//! (what x86-64 CPUs without AVX2 run) and the portable scalar path.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Affine3A, Quat, Vec3};
use sinew_deform::skin::{
    Backend, SkinBinding, SkinInput, SkinMethod, SkinOutput, skin_par, skin_with,
};
use sinew_math::SkinPalette;

const VERTICES: usize = 100_000;
const JOINTS: usize = 64;
const K: usize = 4;

/// Deterministic xorshift so every run measures the same data.
struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn s(&mut self) -> f32 {
        self.f() * 2.0 - 1.0
    }
}

fn bench(c: &mut Criterion) {
    let mut rng = Rng(0x5EED_1234_ABCD_9876);
    let mats: Vec<Affine3A> = (0..JOINTS)
        .map(|_| {
            let axis = Vec3::new(rng.s(), rng.s(), rng.s()).normalize_or(Vec3::X);
            Affine3A::from_rotation_translation(
                Quat::from_axis_angle(axis, rng.s() * 3.0),
                Vec3::new(rng.s(), rng.s(), rng.s()),
            )
        })
        .collect();
    let mut palette = SkinPalette::with_len(JOINTS);
    palette.set_from_matrices(&mats);
    let positions: Vec<Vec3> = (0..VERTICES)
        .map(|_| Vec3::new(rng.s(), rng.s(), rng.s()))
        .collect();
    let normals: Vec<Vec3> = (0..VERTICES)
        .map(|_| Vec3::new(rng.s(), rng.s(), rng.s()).normalize_or(Vec3::Y))
        .collect();
    let mut joints = Vec::with_capacity(VERTICES * K);
    let mut weights = Vec::with_capacity(VERTICES * K);
    for _ in 0..VERTICES {
        let w: [f32; K] = [
            0.4 + rng.f(),
            0.1 + rng.f() * 0.3,
            rng.f() * 0.2,
            rng.f() * 0.1,
        ];
        let sum: f32 = w.iter().sum();
        for wi in w {
            joints.push((rng.f() * JOINTS as f32) as u16 % JOINTS as u16);
            weights.push(wi / sum);
        }
    }
    let binding = SkinBinding::new(K, joints, weights, JOINTS).expect("valid benchmark rig");
    let mut out_p = vec![Vec3::ZERO; VERTICES];
    let mut out_n = vec![Vec3::ZERO; VERTICES];
    let input = SkinInput {
        positions: &positions,
        normals: Some(&normals),
        tangents: None,
    };

    let bytes = 72 * VERTICES;
    let src = vec![1u8; bytes];
    let mut dst = vec![0u8; bytes];

    let threads = rayon::current_num_threads();
    let mut g = c.benchmark_group("skinning_100k_v_64j_4i");
    g.throughput(Throughput::Elements(VERTICES as u64));
    g.bench_function("memcpy_72B_per_vertex", |b| {
        b.iter(|| {
            dst.copy_from_slice(black_box(&src));
            black_box(&mut dst);
        })
    });
    for (name, method, backend) in [
        ("lbs_1t", SkinMethod::Lbs, Backend::Auto),
        ("dqs_1t", SkinMethod::Dqs, Backend::Auto),
        ("lbs_1t_scalar", SkinMethod::Lbs, Backend::Scalar),
        ("dqs_1t_scalar", SkinMethod::Dqs, Backend::Scalar),
        ("lbs_1t_sse2", SkinMethod::Lbs, Backend::Sse2),
        ("dqs_1t_sse2", SkinMethod::Dqs, Backend::Sse2),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut out = SkinOutput {
                    positions: &mut out_p,
                    normals: Some(&mut out_n),
                    tangents: None,
                };
                skin_with(
                    backend,
                    method,
                    &binding,
                    &palette,
                    black_box(&input),
                    &mut out,
                )
                .expect("skinning");
                black_box(&mut out_p);
            })
        });
    }
    for (name, method) in [("lbs_par", SkinMethod::Lbs), ("dqs_par", SkinMethod::Dqs)] {
        g.bench_function(format!("{name}_{threads}t"), |b| {
            b.iter(|| {
                let mut out = SkinOutput {
                    positions: &mut out_p,
                    normals: Some(&mut out_n),
                    tangents: None,
                };
                skin_par(method, &binding, &palette, black_box(&input), &mut out)
                    .expect("skinning");
                black_box(&mut out_p);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
