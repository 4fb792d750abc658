//! Skinning throughput: LBS and DQS over 100,000 vertices, 64 joints, 4 influences, positions
//! and normals, on one thread and on all rayon threads, against a memcpy of the same bytes the
//! kernels touch (72 B per vertex: position, normal, 4 weights and 4 u16 joints in; position and
//! normal out — the memcpy copies a 72 B/vertex buffer). `lbs_1t`/`dqs_1t` run the automatic
//! backend (AVX2+FMA where the CPU has them, built with AVX-512F/VL too where it has those);
//! `_avx2` forces the 16-register AVX2 build; `_sse2` and `_scalar` force the 4-wide SSE2 path
//! (what x86-64 CPUs without AVX2 run) and the portable scalar path.
//!
//! `ozz_loop_lbs_1t` is the reference the issue names: ozz-animation-rs 0.11's
//! `SkinningJob` loop for 4 influences, positions and normals (`skinning_4_pn`), transcribed onto
//! this workspace's glam (the crate itself needs glam 0.30's nightly `core-simd` feature, which
//! no longer builds on this toolchain). It does less than Sinew's LBS — normals by the blended
//! matrix, not renormalised — and is measured in the same run, so `lbs_1t / ozz_loop_lbs_1t`
//! is the ratio to ozz on this machine.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Affine3A, Mat4, Quat, Vec3, Vec4};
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
        ("lbs_1t_avx2", SkinMethod::Lbs, Backend::Avx2),
        ("dqs_1t_avx2", SkinMethod::Dqs, Backend::Avx2),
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
    // ozz's inputs: the same joints, K − 1 weights per vertex (the last is 1 − their sum), 4×4
    // matrices.
    let ozz_mats: Vec<Mat4> = mats.iter().map(|m| Mat4::from(*m)).collect();
    let ozz_weights: Vec<f32> = binding
        .weights()
        .chunks(K)
        .flat_map(|w| w[..K - 1].iter().copied())
        .collect();
    let mut ozz_p = vec![Vec3::ZERO; VERTICES];
    let mut ozz_n = vec![Vec3::ZERO; VERTICES];
    ozz_skinning_4_pn(
        &ozz_mats,
        binding.joints(),
        &ozz_weights,
        &positions,
        &normals,
        &mut ozz_p,
        &mut ozz_n,
    )
    .expect("ozz loop");
    let mut out = SkinOutput {
        positions: &mut out_p,
        normals: Some(&mut out_n),
        tangents: None,
    };
    skin_with(
        Backend::Auto,
        SkinMethod::Lbs,
        &binding,
        &palette,
        &input,
        &mut out,
    )
    .expect("skin");
    let worst = ozz_p
        .iter()
        .zip(&out_p)
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(
        worst < 1e-4,
        "ozz loop and Sinew LBS positions differ by {worst}"
    );
    g.bench_function("ozz_loop_lbs_1t", |b| {
        b.iter(|| {
            ozz_skinning_4_pn(
                &ozz_mats,
                binding.joints(),
                &ozz_weights,
                black_box(&positions),
                &normals,
                &mut ozz_p,
                &mut ozz_n,
            )
            .expect("ozz loop");
            black_box(&mut ozz_p);
        })
    });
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

/// ozz-animation-rs 0.11.0 `SkinningJob::skinning_4_pn` (`skinning_impl!` with n = 4, no
/// inverse-transpose matrices): one vertex at a time, 4-wide glam vectors, bounds-checked
/// palette lookups, the last weight derived as 1 − the others.
fn ozz_skinning_4_pn(
    matrices: &[Mat4],
    indices: &[u16],
    weights: &[f32],
    in_positions: &[Vec3],
    in_normals: &[Vec3],
    out_positions: &mut [Vec3],
    out_normals: &mut [Vec3],
) -> Option<()> {
    #[inline(always)]
    fn mat4_col_mul(m: &Mat4, v: Vec4) -> Mat4 {
        Mat4::from_cols(m.x_axis * v, m.y_axis * v, m.z_axis * v, m.w_axis * v)
    }
    const N: usize = 4;
    for i in 0..in_positions.len() {
        let weight_offset = i * (N - 1);
        let index_offset = i * N;
        let weight = Vec4::splat(weights[weight_offset]);
        let mut weight_sum = weight;
        let joint_index = indices[index_offset] as usize;
        let mut transform = mat4_col_mul(matrices.get(joint_index)?, weight);
        for j in 1..N - 1 {
            let weight = Vec4::splat(weights[weight_offset + j]);
            weight_sum += weight;
            let joint_index = indices[index_offset + j] as usize;
            transform += mat4_col_mul(matrices.get(joint_index)?, weight);
        }
        let weight = Vec4::ONE - weight_sum;
        let joint_index = indices[index_offset + N - 1] as usize;
        transform += mat4_col_mul(matrices.get(joint_index)?, weight);
        out_positions[i] = transform.transform_point3(in_positions[i]);
        out_normals[i] = transform.transform_vector3(in_normals[i]);
    }
    Some(())
}

criterion_group!(benches, bench);
criterion_main!(benches);
