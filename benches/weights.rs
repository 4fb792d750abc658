//! Weights benchmarks: bone heat (10k vertices, 20 bones), BBW on a 2D domain (~10k vertices,
//! 10 handles), 3D MVC binding (100k points, 1000-triangle cage) and cage deformation per frame.
//!
//! Short run: `cargo bench --bench weights -- --warm-up-time 1 --measurement-time 3 --sample-size 10`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Vec2, Vec3};
use sinew_deform::cage::{CageBinding, deform_par};
use sinew_weights::cage::{CageCoordinates, bind_cage};
use sinew_weights::domain2d::Domain2;
use sinew_weights::{BbwOptions, Bone, Handle2, HeatOptions, bbw, bone_heat};

/// Closed tube along +Y, `rings × segments` vertices plus two cap centres.
fn tube(rings: usize, segments: usize, length: f32, radius: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = Vec::with_capacity(rings * segments + 2);
    for r in 0..rings {
        let y = length * r as f32 / (rings - 1) as f32;
        let wobble = 1.0 + 0.15 * (y * 3.0).sin();
        for s in 0..segments {
            let a = std::f32::consts::TAU * s as f32 / segments as f32;
            p.push(Vec3::new(
                radius * wobble * a.cos(),
                y,
                radius * wobble * a.sin(),
            ));
        }
    }
    let mut t = Vec::new();
    for r in 0..rings - 1 {
        for s in 0..segments {
            let a = (r * segments + s) as u32;
            let b = (r * segments + (s + 1) % segments) as u32;
            let (c, d) = (a + segments as u32, b + segments as u32);
            t.push([a, c, b]);
            t.push([b, c, d]);
        }
    }
    let (bottom, top) = (p.len() as u32, p.len() as u32 + 1);
    p.push(Vec3::ZERO);
    p.push(Vec3::new(0.0, length, 0.0));
    let off = ((rings - 1) * segments) as u32;
    for s in 0..segments {
        let (a, b) = (s as u32, ((s + 1) % segments) as u32);
        t.push([bottom, a, b]);
        t.push([top, off + b, off + a]);
    }
    (p, t)
}

fn sphere(stacks: usize, slices: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = vec![Vec3::Y];
    for i in 1..stacks {
        let phi = std::f32::consts::PI * i as f32 / stacks as f32;
        for j in 0..slices {
            let th = std::f32::consts::TAU * j as f32 / slices as f32;
            p.push(Vec3::new(
                phi.sin() * th.cos(),
                phi.cos(),
                phi.sin() * th.sin(),
            ));
        }
    }
    p.push(-Vec3::Y);
    let south = (p.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * slices + j % slices) as u32;
    let mut t = Vec::new();
    for j in 0..slices {
        t.push([0, ring(1, j + 1), ring(1, j)]);
        t.push([south, ring(stacks - 1, j), ring(stacks - 1, j + 1)]);
    }
    for i in 1..stacks - 1 {
        for j in 0..slices {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            t.push([a, b, c]);
            t.push([b, d, c]);
        }
    }
    (p, t)
}

fn bench_heat(c: &mut Criterion) {
    let (p, t) = tube(250, 40, 4.0, 0.3);
    let bones: Vec<Bone> = (0..20)
        .map(|j| Bone {
            start: Vec3::new(0.0, 0.2 * j as f32, 0.0),
            end: Vec3::new(0.0, 0.2 * (j + 1) as f32, 0.0),
            joint: j as u16,
        })
        .collect();
    let mut g = c.benchmark_group("weights");
    g.sample_size(10);
    g.throughput(Throughput::Elements(p.len() as u64));
    g.bench_function(format!("bone_heat_{}v_20bones", p.len()), |b| {
        b.iter(|| bone_heat(&p, &t, &bones, 20, &HeatOptions::default()).expect("heat"))
    });

    let outline = [
        Vec2::new(0.0, 0.0),
        Vec2::new(100.0, 0.0),
        Vec2::new(100.0, 100.0),
        Vec2::new(0.0, 100.0),
    ];
    let handles: Vec<Handle2> = (0..10)
        .map(|i| {
            let a = std::f32::consts::TAU * i as f32 / 10.0;
            Handle2::Point(Vec2::new(50.0 + 35.0 * a.cos(), 50.0 + 35.0 * a.sin()))
        })
        .collect();
    let d = Domain2::from_polygon(&outline, &handles, 0.75).expect("domain");
    let p3 = d.positions3();
    g.throughput(Throughput::Elements(p3.len() as u64));
    g.bench_function(format!("bbw_2d_{}v_10handles_per_handle", p3.len()), |b| {
        b.iter(|| {
            bbw(
                &p3,
                &d.triangles,
                &d.handle_vertices,
                &BbwOptions::default(),
            )
            .expect("bbw")
        })
    });

    let (cv, ct) = sphere(21, 25);
    assert_eq!(ct.len(), 1000);
    let pts: Vec<Vec3> = (0..100_000)
        .map(|i| {
            let f = i as f32;
            Vec3::new((f * 0.37).sin(), (f * 0.91).cos(), (f * 0.53).sin()) * 0.55
        })
        .collect();
    g.throughput(Throughput::Elements(pts.len() as u64));
    g.bench_function("mvc3_bind_100k_points_1000_tri_cage", |b| {
        b.iter(|| bind_cage(&pts, &cv, &ct, CageCoordinates::MeanValue, 1e-4).expect("bind"))
    });

    let binding: CageBinding =
        bind_cage(&pts, &cv, &ct, CageCoordinates::MeanValue, 1e-4).expect("bind");
    eprintln!(
        "cage binding: {} non-zeros for {} points ({:.1} per point)",
        binding.nnz(),
        pts.len(),
        binding.nnz() as f64 / pts.len() as f64
    );
    let posed: Vec<Vec3> = cv
        .iter()
        .map(|v| *v * Vec3::new(1.2, 0.9, 1.0) + Vec3::X * 0.1)
        .collect();
    let mut out = vec![Vec3::ZERO; pts.len()];
    g.bench_function("cage_deform_100k_vertices", |b| {
        b.iter(|| deform_par(&binding, &posed, &mut out).expect("deform"))
    });
    g.finish();
}

criterion_group!(benches, bench_heat);
criterion_main!(benches);
