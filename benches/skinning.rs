//! Skinning throughput: LBS, DQS and CoR (centre-of-rotation, `docs/cor.md`; its centres are
//! random points here, which does not change the work) over 100,000 vertices, 64 joints, 4 influences, positions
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
//!
//! Two modes:
//! - `cargo bench --bench skinning` — criterion, one job after the other.
//! - `cargo bench --bench skinning -- --interleaved [ROUNDS]` — every job once per turn, turn
//!   after turn (ROUNDS turns of one untimed and 5 timed calls each, default 40), then the
//!   median call of each and the ratios. On a host whose speed drifts over minutes this
//!   keeps the single-thread ratios honest: every job sees the same moments. Thread scaling is
//!   not one of them: on the 2-vCPU VM this was written on, pool calls made right after tens
//!   of milliseconds of single-threaded work ran 0.8–1.5× one thread here, against 1.5–1.8× in
//!   criterion's back-to-back loop; take thread scaling from the criterion mode.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput};
use glam::{Affine3A, Mat4, Quat, Vec3, Vec4};
use sinew_deform::skin::{
    Backend, SkinBinding, SkinInput, SkinMethod, SkinOutput, skin_par_with, skin_with,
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

/// The benchmark rig (random rigid joints, random vertices and 4 weights, heaviest first) and
/// every buffer the jobs read and write.
struct Bench {
    palette: SkinPalette,
    binding: SkinBinding,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    out_p: Vec<Vec3>,
    out_n: Vec<Vec3>,
    src: Vec<u8>,
    dst: Vec<u8>,
    /// ozz's inputs: 4×4 matrices, and K − 1 weights per vertex (the last is 1 − their sum).
    ozz_mats: Vec<Mat4>,
    ozz_weights: Vec<f32>,
}

impl Bench {
    fn new() -> Self {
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
        let mut binding =
            SkinBinding::new(K, joints, weights, JOINTS).expect("valid benchmark rig");
        binding
            .set_cor_centres(
                (0..VERTICES)
                    .map(|_| Vec3::new(rng.s(), rng.s(), rng.s()))
                    .collect(),
            )
            .expect("finite CoR centres");
        let ozz_weights = binding
            .weights()
            .chunks(K)
            .flat_map(|w| w[..K - 1].iter().copied())
            .collect();
        let mut b = Bench {
            palette,
            binding,
            positions,
            normals,
            out_p: vec![Vec3::ZERO; VERTICES],
            out_n: vec![Vec3::ZERO; VERTICES],
            src: vec![1u8; 72 * VERTICES],
            dst: vec![0u8; 72 * VERTICES],
            ozz_mats: mats.iter().map(|m| Mat4::from(*m)).collect(),
            ozz_weights,
        };
        // The ozz loop computes the same positions (its normals follow another rule).
        b.run(Job::Ozz);
        let ozz = b.out_p.clone();
        b.run(Job::Skin(SkinMethod::Lbs, Backend::Auto, false));
        let worst = ozz
            .iter()
            .zip(&b.out_p)
            .map(|(a, c)| (*a - *c).abs().max_element())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-4,
            "ozz loop and Sinew LBS positions differ by {worst}"
        );
        b
    }

    fn run(&mut self, job: Job) {
        match job {
            Job::Memcpy => {
                self.dst.copy_from_slice(black_box(&self.src));
                black_box(&mut self.dst);
            }
            Job::Ozz => {
                ozz_skinning_4_pn(
                    &self.ozz_mats,
                    self.binding.joints(),
                    &self.ozz_weights,
                    black_box(&self.positions),
                    &self.normals,
                    &mut self.out_p,
                    &mut self.out_n,
                )
                .expect("ozz loop");
            }
            Job::Skin(method, backend, par) => {
                let input = SkinInput {
                    positions: black_box(&self.positions),
                    normals: Some(&self.normals),
                    tangents: None,
                };
                let mut out = SkinOutput {
                    positions: &mut self.out_p,
                    normals: Some(&mut self.out_n),
                    tangents: None,
                };
                let f = if par { skin_par_with } else { skin_with };
                f(
                    backend,
                    method,
                    &self.binding,
                    &self.palette,
                    &input,
                    &mut out,
                )
                .expect("skinning");
            }
        }
        black_box(&mut self.out_p);
    }
}

/// One measured thing.
#[derive(Clone, Copy)]
enum Job {
    Memcpy,
    Ozz,
    /// Method, backend, on the rayon pool.
    Skin(SkinMethod, Backend, bool),
}

/// Every job, named as criterion reports it.
fn jobs() -> Vec<(String, Job)> {
    use SkinMethod::{Cor, Dqs, Lbs};
    let threads = rayon::current_num_threads();
    let mut v = vec![("memcpy_72B_per_vertex".to_string(), Job::Memcpy)];
    for (name, method, backend) in [
        ("lbs_1t", Lbs, Backend::Auto),
        ("dqs_1t", Dqs, Backend::Auto),
        ("cor_1t", Cor, Backend::Auto),
        ("lbs_1t_avx2", Lbs, Backend::Avx2),
        ("dqs_1t_avx2", Dqs, Backend::Avx2),
        ("cor_1t_avx2", Cor, Backend::Avx2),
        ("lbs_1t_scalar", Lbs, Backend::Scalar),
        ("dqs_1t_scalar", Dqs, Backend::Scalar),
        ("cor_1t_scalar", Cor, Backend::Scalar),
        ("lbs_1t_sse2", Lbs, Backend::Sse2),
        ("dqs_1t_sse2", Dqs, Backend::Sse2),
    ] {
        v.push((name.to_string(), Job::Skin(method, backend, false)));
    }
    v.push(("ozz_loop_lbs_1t".to_string(), Job::Ozz));
    for (name, method) in [("lbs_par", Lbs), ("dqs_par", Dqs), ("cor_par", Cor)] {
        v.push((
            format!("{name}_{threads}t"),
            Job::Skin(method, Backend::Auto, true),
        ));
    }
    v
}

fn criterion_mode() {
    let mut c = Criterion::default().configure_from_args();
    let mut b = Bench::new();
    let mut g = c.benchmark_group("skinning_100k_v_64j_4i");
    g.throughput(Throughput::Elements(VERTICES as u64));
    for (name, job) in jobs() {
        g.bench_function(name, |t| t.iter(|| b.run(job)));
    }
    g.finish();
    c.final_summary();
}

fn interleaved_mode(rounds: usize) {
    const CALLS: usize = 5;
    let mut b = Bench::new();
    let jobs = jobs();
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(rounds * CALLS); jobs.len()];
    for _ in 0..rounds {
        for ((_, job), t) in jobs.iter().zip(&mut times) {
            // One untimed call first: it wakes the thread pool and warms the caches with this
            // job's data, as the calls before it do in criterion's loop.
            b.run(*job);
            for _ in 0..CALLS {
                let start = Instant::now();
                b.run(*job);
                t.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    let median = |t: &mut Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let med: Vec<f64> = times.iter_mut().map(median).collect();
    let of = |name: &str| med[jobs.iter().position(|(n, _)| n.starts_with(name)).unwrap()];
    println!("skinning_100k_v_64j_4i, interleaved: {rounds} turns of {CALLS} calls, median call");
    println!(
        "{:24} {:>10} {:>10} {:>9} {:>9}",
        "job", "µs", "ns/vertex", "×memcpy", "×ozz"
    );
    for ((name, _), m) in jobs.iter().zip(&med) {
        println!(
            "{name:24} {m:10.1} {:10.2} {:9.2} {:9.2}",
            m * 1e3 / VERTICES as f64,
            m / of("memcpy"),
            m / of("ozz_loop"),
        );
    }
    println!(
        "DQS / LBS: {:.2} (AVX2 build {:.2}); CoR / DQS: {:.2} (AVX2 build {:.2}); \
         all threads / 1 thread (see the module doc): LBS {:.2}×, DQS {:.2}×",
        of("dqs_1t") / of("lbs_1t"),
        of("dqs_1t_avx2") / of("lbs_1t_avx2"),
        of("cor_1t") / of("dqs_1t"),
        of("cor_1t_avx2") / of("dqs_1t_avx2"),
        of("lbs_1t") / of("lbs_par"),
        of("dqs_1t") / of("dqs_par"),
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--interleaved") {
        let rounds = args.get(i + 1).and_then(|s| s.parse().ok()).unwrap_or(40);
        interleaved_mode(rounds);
    } else {
        criterion_mode();
    }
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
