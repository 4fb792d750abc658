//! Lattice (FFD) throughput: 100,000 vertices, 4×4×4 control points, Bernstein and B-spline,
//! positions + normals, serial and on rayon pools of 1 and 2 threads.
//! Run: `cargo bench --bench lattice -- --warm-up-time 1 --measurement-time 3`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3;
use sinew_deform::lattice::{
    Lattice, LatticeBasis, LatticeBinding, LatticeInput, LatticeOutput, deform, deform_par,
};
use std::hint::black_box;

const N: usize = 100_000;

fn setup(basis: LatticeBasis) -> (Lattice, Vec<Vec3>, Vec<Vec3>) {
    let mut lattice =
        Lattice::from_bounds(Vec3::splat(-1.0), Vec3::ONE, [4, 4, 4], basis).expect("lattice");
    let mut seed = 0x9e37_79b9_u32;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed as f32 / u32::MAX as f32
    };
    let d: Vec<Vec3> = (0..64)
        .map(|_| Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.3)
        .collect();
    lattice.set_displacements(&d).expect("displacements");
    let pts: Vec<Vec3> = (0..N)
        .map(|_| Vec3::new(rnd(), rnd(), rnd()) * 2.0 - Vec3::ONE)
        .collect();
    let nrm: Vec<Vec3> = (0..N)
        .map(|_| (Vec3::new(rnd(), rnd(), rnd()) - 0.5).normalize_or(Vec3::Y))
        .collect();
    (lattice, pts, nrm)
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("lattice_100k_4x4x4_pos_nrm");
    group.throughput(Throughput::Elements(N as u64));
    for (basis, name) in [
        (LatticeBasis::BSpline, "bspline"),
        (LatticeBasis::Bernstein, "bernstein"),
    ] {
        let (lattice, pts, nrm) = setup(basis);
        let binding = LatticeBinding::bind(&lattice, &pts).expect("bind");
        let input = LatticeInput {
            positions: &pts,
            normals: Some(&nrm),
            tangents: None,
        };
        let (mut op, mut on) = (vec![Vec3::ZERO; N], vec![Vec3::ZERO; N]);
        group.bench_function(BenchmarkId::new(name, "serial"), |b| {
            b.iter(|| {
                let mut out = LatticeOutput {
                    positions: &mut op,
                    normals: Some(&mut on),
                    tangents: None,
                };
                deform(black_box(&lattice), &binding, &input, &mut out).expect("deform");
            })
        });
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            group.bench_function(BenchmarkId::new(name, format!("par_{threads}t")), |b| {
                b.iter(|| {
                    pool.install(|| {
                        let mut out = LatticeOutput {
                            positions: &mut op,
                            normals: Some(&mut on),
                            tangents: None,
                        };
                        deform_par(black_box(&lattice), &binding, &input, &mut out)
                            .expect("deform");
                    })
                })
            });
        }
        group.bench_function(BenchmarkId::new(name, "bind_serial"), |b| {
            b.iter(|| LatticeBinding::bind(black_box(&lattice), &pts).expect("bind"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
