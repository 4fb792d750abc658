//! One lattice rule for CPU and GPU: the GPU lattice stage, bound from a CPU `LatticeBinding`
//! or on the GPU (once, or every dispatch), matches `sinew_deform::lattice::deform` on points
//! inside the box, on its faces, edges and corners, within the inside tolerance, and outside
//! it (left unchanged, bit for bit), with displaced control points, for Bernstein lattices
//! (cubic and other degrees) and B-spline lattices in rotated, sheared placements.
//!
//! Tolerance: positions within `1e-5 ×` the box diagonal, normals within `1e-4` rad.

use glam::{Affine3A, Mat3, Quat, Vec3};
use sinew_deform::Backend;
use sinew_deform::lattice::{
    self, INSIDE_TOLERANCE, Lattice, LatticeBasis, LatticeBinding, LatticeInput, LatticeOutput,
};
use sinew_gpu::{DeformBatch, Deformers, GpuContext, LatticeBindMode, LatticeDesc, MeshDesc};

/// Small deterministic generator (xorshift).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.next()
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            if v.length() > 0.2 && v.length() < 1.0 {
                return v.normalize();
            }
        }
    }
}

/// Box coordinates of the test points: inside, on faces, edges and corners, inside the
/// tolerance band, and outside (near and far).
fn box_coords(rng: &mut Rng) -> Vec<Vec3> {
    let mut s = Vec::new();
    for _ in 0..200 {
        s.push(Vec3::new(rng.next(), rng.next(), rng.next()));
    }
    for axis in 0..3 {
        for face in [0.0, 1.0] {
            for _ in 0..12 {
                let mut p = Vec3::new(rng.next(), rng.next(), rng.next());
                p[axis] = face;
                s.push(p);
            }
        }
    }
    for c in 0..8 {
        s.push(Vec3::new(
            (c & 1) as f32,
            ((c >> 1) & 1) as f32,
            ((c >> 2) & 1) as f32,
        ));
    }
    for axis in 0..3 {
        for off in [-0.4 * INSIDE_TOLERANCE, 1.0 + 0.4 * INSIDE_TOLERANCE] {
            let mut p = Vec3::new(rng.next(), rng.next(), rng.next());
            p[axis] = off;
            s.push(p);
        }
    }
    for axis in 0..3 {
        for off in [-0.05, -1e-3, 1.0 + 1e-3, 1.02, 1.7, -3.0] {
            let mut p = Vec3::new(rng.next(), rng.next(), rng.next());
            p[axis] = off;
            s.push(p);
        }
    }
    s
}

/// The test points of [`box_coords`] placed in `lattice`'s box, with random unit normals.
fn points(lattice: &Lattice, rng: &mut Rng) -> (Vec<Vec3>, Vec<Vec3>) {
    let p: Vec<Vec3> = box_coords(rng)
        .iter()
        .map(|s| lattice.placement().transform_point3(*s))
        .collect();
    let n = p.iter().map(|_| rng.unit()).collect();
    (p, n)
}

fn lattices() -> Vec<Lattice> {
    let rotated = Affine3A::from_mat3_translation(
        Mat3::from_quat(Quat::from_euler(glam::EulerRot::XYZ, 0.4, -0.7, 0.25))
            * Mat3::from_cols(
                Vec3::new(1.3, 0.0, 0.0),
                Vec3::new(0.2, 0.8, 0.0),
                Vec3::new(0.0, 0.1, 1.6),
            ),
        Vec3::new(-0.4, 0.3, 0.2),
    );
    let aligned = Affine3A::from_scale_rotation_translation(
        Vec3::new(2.0, 1.0, 0.5),
        Quat::IDENTITY,
        Vec3::new(-1.0, 0.0, 0.5),
    );
    vec![
        Lattice::new(rotated, [3, 4, 2], LatticeBasis::Bernstein).unwrap(),
        Lattice::new(aligned, [4, 4, 4], LatticeBasis::Bernstein).unwrap(),
        Lattice::new(rotated, [5, 4, 6], LatticeBasis::BSpline).unwrap(),
        Lattice::new(aligned, [4, 4, 4], LatticeBasis::BSpline).unwrap(),
        Lattice::new(aligned, [2, 3, 2], LatticeBasis::BSpline).unwrap(),
    ]
}

fn displace(lattice: &mut Lattice, rng: &mut Rng, amount: f32) {
    let size = lattice.placement().matrix3 * glam::Vec3A::ONE;
    let scale = size.length() * amount;
    for d in lattice.displacements_mut() {
        *d = (rng.unit() * scale * rng.next()).into();
    }
}

fn diagonal(lattice: &Lattice) -> f32 {
    let p = lattice.placement();
    (p.transform_point3(Vec3::ONE) - p.transform_point3(Vec3::ZERO)).length()
}

/// The CPU reference (scalar path) of one lattice over `positions`.
fn cpu(lattice: &Lattice, positions: &[Vec3], normals: &[Vec3]) -> (Vec<Vec3>, Vec<Vec3>) {
    let binding = LatticeBinding::bind(lattice, positions).unwrap();
    let n = positions.len();
    let (mut p, mut q) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
    lattice::deform_with(
        lattice,
        &binding,
        &LatticeInput {
            positions,
            normals: Some(normals),
            tangents: None,
        },
        &mut LatticeOutput {
            positions: &mut p,
            normals: Some(&mut q),
            tangents: None,
        },
        Backend::Scalar,
    )
    .unwrap();
    (p, q)
}

#[allow(clippy::too_many_arguments)]
fn assert_agree(
    what: &str,
    lattice: &Lattice,
    inside: &[bool],
    rest: &[Vec3],
    rest_n: &[Vec3],
    gpu: &(Vec<Vec3>, Vec<Vec3>),
    cpu: &(Vec<Vec3>, Vec<Vec3>),
) {
    let tol = 1e-5 * diagonal(lattice);
    let mut moved = 0;
    for v in 0..rest.len() {
        let (gp, gn) = (gpu.0[v], gpu.1[v]);
        let (cp, cn) = (cpu.0[v], cpu.1[v]);
        if inside[v] {
            assert!(
                (gp - cp).length() <= tol,
                "{what}: vertex {v} (inside): GPU {gp} vs CPU {cp}, tolerance {tol}"
            );
            let angle = gn.cross(cn).length().atan2(gn.dot(cn));
            assert!(angle <= 1e-4, "{what}: normal {v}: {angle} rad");
            moved += usize::from((cp - rest[v]).length() > 10.0 * tol);
        } else {
            assert_eq!(cp, rest[v], "{what}: CPU moved outside vertex {v}");
            assert_eq!(gp, rest[v], "{what}: GPU moved outside vertex {v}");
            assert_eq!(gn, rest_n[v], "{what}: GPU turned outside normal {v}");
        }
    }
    let inside_count = inside.iter().filter(|&&i| i).count();
    assert!(
        moved * 10 > inside_count * 9,
        "{what}: only {moved} of {inside_count} inside vertices moved"
    );
}

#[test]
fn gpu_lattice_matches_cpu_inside_on_and_outside_the_box() {
    let Some(ctx) = GpuContext::for_tests("lattice CPU/GPU parity") else {
        return;
    };
    eprintln!("adapter: {}", ctx.describe());
    let deformers = Deformers::new(&ctx);
    let mut rng = Rng(0x5eed_1a77_1ce5);
    let mut lats = lattices();
    let mut meshes_data = Vec::new();
    for lat in &mut lats {
        displace(lat, &mut rng, 0.15);
        let (p, n) = points(lat, &mut rng);
        let binding = LatticeBinding::bind(lat, &p).unwrap();
        let outside = binding.inside().iter().filter(|&&i| !i).count();
        assert_eq!(
            outside, 18,
            "the far points are outside, the band is inside"
        );
        meshes_data.push((p, n, binding));
    }
    // Per lattice three instances: CPU binding uploaded, bound once on the GPU, bound each frame.
    let mut descs = Vec::new();
    for (lat, (p, n, binding)) in lats.iter().zip(&meshes_data) {
        for bind in [
            LatticeBindMode::Cpu(binding),
            LatticeBindMode::Once,
            LatticeBindMode::EachFrame,
        ] {
            descs.push(MeshDesc {
                positions: p,
                normals: n,
                morph: None,
                skin: None,
                lattice: Some(LatticeDesc { lattice: lat, bind }),
                tangents: None,
                warp: None,
            });
        }
    }
    let mut batch = DeformBatch::new(&ctx, &deformers, &descs).expect("batch");
    for frame in 0..2 {
        if frame == 1 {
            // New displacements: the once-bound instances keep their coordinates.
            for (li, lat) in lats.iter_mut().enumerate() {
                displace(lat, &mut rng, 0.3);
                for m in 0..3 {
                    batch.set_lattice(3 * li + m, lat).unwrap();
                }
            }
        }
        batch.run(&ctx);
        for (li, (lat, (p, n, binding))) in lats.iter().zip(&meshes_data).enumerate() {
            let want = cpu(lat, p, n);
            for (m, mode) in ["CPU binding", "GPU once", "GPU each frame"]
                .iter()
                .enumerate()
            {
                let got = batch.read_back(&ctx, 3 * li + m).unwrap();
                let what = format!(
                    "frame {frame}, {:?} {:?} lattice {li}, {mode}",
                    lat.basis(),
                    lat.resolution()
                );
                assert_agree(&what, lat, binding.inside(), p, n, &got, &want);
            }
        }
    }
}

#[test]
fn moving_a_gpu_bound_lattice_rebinds_and_cpu_bindings_refuse_it() {
    let Some(ctx) = GpuContext::for_tests("lattice rebinding") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mut rng = Rng(77);
    let mut lat = lattices().swap_remove(2);
    displace(&mut lat, &mut rng, 0.2);
    let (p, n) = points(&lat, &mut rng);
    let binding = LatticeBinding::bind(&lat, &p).unwrap();
    let desc = |bind| MeshDesc {
        positions: &p,
        normals: &n,
        morph: None,
        skin: None,
        lattice: Some(LatticeDesc {
            lattice: &lat,
            bind,
        }),
        tangents: None,
        warp: None,
    };
    let mut batch = DeformBatch::new(
        &ctx,
        &deformers,
        &[
            desc(LatticeBindMode::Cpu(&binding)),
            desc(LatticeBindMode::Once),
        ],
    )
    .unwrap();
    batch.run(&ctx);
    // Move the box by a third of its size: other points are inside now.
    let mut moved = Lattice::new(
        Affine3A::from_translation((lat.placement().matrix3 * glam::Vec3A::splat(0.3)).into())
            * lat.placement(),
        lat.resolution(),
        lat.basis(),
    )
    .unwrap();
    moved
        .displacements_mut()
        .copy_from_slice(lat.displacements());
    let err = batch.set_lattice(0, &moved).unwrap_err().to_string();
    assert!(
        err.contains("instance 0") && err.contains("bound on the CPU"),
        "{err}"
    );
    batch.set_lattice(1, &moved).unwrap();
    batch.run(&ctx);
    let got = batch.read_back(&ctx, 1).unwrap();
    let rebound = LatticeBinding::bind(&moved, &p).unwrap();
    assert_ne!(rebound.inside(), binding.inside());
    let want = cpu(&moved, &p, &n);
    assert_agree(
        "moved lattice",
        &moved,
        rebound.inside(),
        &p,
        &n,
        &got,
        &want,
    );
    // A lattice of another layout, and one too fine for the GPU's Bernstein arrays.
    let other = Lattice::new(lat.placement(), [4, 4, 4], lat.basis()).unwrap();
    let err = batch.set_lattice(1, &other).unwrap_err().to_string();
    assert!(
        err.contains("instance 1") && err.contains("[5, 4, 6]"),
        "{err}"
    );
    let fine = Lattice::new(lat.placement(), [2, 40, 2], LatticeBasis::Bernstein).unwrap();
    let err = DeformBatch::new(
        &ctx,
        &deformers,
        &[MeshDesc {
            lattice: Some(LatticeDesc {
                lattice: &fine,
                bind: LatticeBindMode::Once,
            }),
            ..desc(LatticeBindMode::Once)
        }],
    )
    .err()
    .expect("too fine")
    .to_string();
    assert!(err.contains("mesh 0") && err.contains("axis 1"), "{err}");
    let err = DeformBatch::new(
        &ctx,
        &deformers,
        &[MeshDesc {
            positions: &p[1..],
            normals: &n[1..],
            ..desc(LatticeBindMode::Cpu(&binding))
        }],
    )
    .err()
    .expect("binding of another mesh")
    .to_string();
    assert!(err.contains("mesh 0") && err.contains("binding"), "{err}");
}
