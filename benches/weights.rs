//! Weights benchmarks: bone heat (10k vertices, 20 bones), BBW on a 2D domain (~10k vertices,
//! 10 handles), 3D MVC binding (100k points, 1000-triangle cage) and cage deformation per frame.
//!
//! Short run: `cargo bench --bench weights -- --warm-up-time 1 --measurement-time 3 --sample-size 10`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Vec2, Vec3};
use sinew_assets::shapes::{closed_cylinder, uv_sphere};
use sinew_deform::cage::{CageBinding, deform_par};
use sinew_weights::cage::{CageCoordinates, bind_cage};
use sinew_weights::domain2d::Domain2;
use sinew_weights::{BbwOptions, Bone, Handle2, HeatOptions, bbw, bone_heat};

/// Closed tube along +Y with a wobbling radius, `rings × segments` vertices plus two cap centres.
fn tube(rings: usize, segments: usize, length: f32, radius: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (mut p, t) = closed_cylinder(radius, length, rings, segments, 0.0);
    for v in &mut p {
        let wobble = 1.0 + 0.15 * (v.y * 3.0).sin();
        (v.x, v.z) = (v.x * wobble, v.z * wobble);
    }
    (p, t)
}

fn sphere(stacks: usize, slices: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    uv_sphere(1.0, stacks, slices)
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
