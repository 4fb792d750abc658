//! GPU deformers against an f64 reference on procedural rigs: morph, LBS, DQS (rigid and
//! two-phase with stretch) and lattice, each alone and chained, all in one batch.

#![allow(clippy::needless_range_loop)] // index-based f64 reference code

mod common;

use common::*;
use glam::Vec3;
use sinew_deform::lattice::{self as ffd, LatticeBasis, LatticeBinding};
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{
    DeformBatch, Deformers, GpuContext, LatticeBindMode, LatticeDesc, MeshDesc, MorphDesc, SkinDesc,
};

/// Three joints along the cylinder: root fixed, middle twisted and bent, tip twisted 150°
/// (past a quarter turn, so LBS collapses and DQS needs hemisphere handling).
fn twist_joints(t: f64) -> Vec<RefJoint> {
    vec![
        RefJoint::rigid([0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
        RefJoint::rigid(axis_angle([0.2, 1.0, 0.1], 1.3 * t), [0.05 * t, 0.1, -0.02]),
        RefJoint::rigid(axis_angle([0.0, 1.0, 0.3], 2.6 * t), [0.1, 0.2 * t, 0.05]),
    ]
}

/// Joints with non-uniform scale and shear (symmetric stretch) for two-phase DQS.
fn stretch_joints() -> Vec<RefJoint> {
    let mut j = twist_joints(0.8);
    j[1].s = [[1.3, 0.1, 0.0], [0.1, 0.9, 0.05], [0.0, 0.05, 1.1]];
    j[2].s = [[0.7, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, 0.8]];
    j
}

fn bernstein(n: usize, i: usize, s: f64) -> f64 {
    let binom = (0..i).fold(1.0, |acc, k| acc * (n - k) as f64 / (k + 1) as f64);
    binom * s.powi(i as i32) * (1.0 - s).powi((n - i) as i32)
}

fn bernstein_d(n: usize, i: usize, s: f64) -> f64 {
    // d/ds B_i^n = n (B_{i-1}^{n-1} - B_i^{n-1})
    let a = if i > 0 {
        bernstein(n - 1, i - 1, s)
    } else {
        0.0
    };
    let b = if i < n { bernstein(n - 1, i, s) } else { 0.0 };
    n as f64 * (a - b)
}

/// A 3×3×3 Bernstein lattice (degree 2) over a box: rest control points, displacements,
/// and per-vertex weights with gradients.
struct Lattice {
    lo: V3,
    size: V3,
    rest: Vec<V3>,
    disp: Vec<V3>,
}

impl Lattice {
    fn new(lo: V3, hi: V3) -> Self {
        let size = sub(hi, lo);
        let mut rest = vec![];
        let mut disp = vec![];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    let p = [
                        lo[0] + size[0] * i as f64 / 2.0,
                        lo[1] + size[1] * j as f64 / 2.0,
                        lo[2] + size[2] * k as f64 / 2.0,
                    ];
                    rest.push(p);
                    let f = (i * 9 + j * 3 + k) as f64;
                    disp.push([
                        0.05 * (f * 0.7).sin(),
                        0.08 * (f * 1.3).cos(),
                        0.04 * (f * 0.4).sin(),
                    ]);
                }
            }
        }
        Self {
            lo,
            size,
            rest,
            disp,
        }
    }

    fn weights(&self, p: V3) -> Vec<(usize, f64, V3)> {
        let s = [
            (p[0] - self.lo[0]) / self.size[0],
            (p[1] - self.lo[1]) / self.size[1],
            (p[2] - self.lo[2]) / self.size[2],
        ];
        let mut out = vec![];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    let (bi, bj, bk) = (
                        bernstein(2, i, s[0]),
                        bernstein(2, j, s[1]),
                        bernstein(2, k, s[2]),
                    );
                    let g = [
                        bernstein_d(2, i, s[0]) * bj * bk / self.size[0],
                        bi * bernstein_d(2, j, s[1]) * bk / self.size[1],
                        bi * bj * bernstein_d(2, k, s[2]) / self.size[2],
                    ];
                    out.push((i * 9 + j * 3 + k, bi * bj * bk, g));
                }
            }
        }
        out
    }

    /// Sederberg–Parry FFD of a rest point (absolute control points), and its Jacobian rows.
    fn ffd(&self, p: V3) -> (V3, M3) {
        let mut x = [0.0; 3];
        let mut jac = [[0.0; 3]; 3];
        for (c, w, g) in self.weights(p) {
            let pc = add(self.rest[c], self.disp[c]);
            x = add(x, scale(pc, w));
            for a in 0..3 {
                for b in 0..3 {
                    jac[a][b] += pc[a] * g[b];
                }
            }
        }
        (x, jac)
    }

    /// The same lattice as `sinew_deform`'s (flat index `i + 3·(j + 3·k)`).
    fn to_sinew(&self) -> ffd::Lattice {
        let lo = v32(self.lo);
        let hi = v32(add(self.lo, self.size));
        let mut l = ffd::Lattice::from_bounds(lo, hi, [3, 3, 3], LatticeBasis::Bernstein).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    l.set_displacement(i, j, k, v32(self.disp[i * 9 + j * 3 + k]))
                        .unwrap();
                }
            }
        }
        l
    }
}

fn morph_targets(rig: &Rig) -> (Vec<Vec<Vec3>>, Vec<Vec<Vec3>>) {
    let bulge: Vec<Vec3> = rig
        .positions
        .iter()
        .map(|p| Vec3::new(p.x, 0.0, p.z) * 0.3 * (p.y * 2.0).sin())
        .collect();
    let shift: Vec<Vec3> = rig
        .positions
        .iter()
        .map(|p| Vec3::new(0.02 * p.y, 0.0, -0.01))
        .collect();
    let nd: Vec<Vec3> = rig
        .normals
        .iter()
        .map(|n| Vec3::new(0.0, 0.2, 0.0) * n.x)
        .collect();
    (
        vec![bulge, shift],
        vec![nd, vec![Vec3::ZERO; rig.positions.len()]],
    )
}

fn ref_morph(
    rig: &Rig,
    deltas: &(Vec<Vec<Vec3>>, Vec<Vec<Vec3>>),
    w: &[f32],
) -> (Vec<V3>, Vec<V3>) {
    let mut ps = vec![];
    let mut ns = vec![];
    for v in 0..rig.positions.len() {
        let mut p = v64(rig.positions[v]);
        let mut n = v64(rig.normals[v]);
        for t in 0..w.len() {
            p = add(p, scale(v64(deltas.0[t][v]), w[t] as f64));
            n = add(n, scale(v64(deltas.1[t][v]), w[t] as f64));
        }
        ps.push(p);
        ns.push(normalize(n));
    }
    (ps, ns)
}

fn ref_skin(
    method: SkinMethod,
    rig: &Rig,
    joints: &[RefJoint],
    p: &[V3],
    n: &[V3],
) -> (Vec<V3>, Vec<V3>) {
    let k = rig.k;
    (0..p.len())
        .map(|v| {
            let js = &rig.joints[v * k..v * k + k];
            let ws = &rig.weights[v * k..v * k + k];
            match method {
                SkinMethod::Lbs => ref_lbs(joints, js, ws, p[v], n[v]),
                SkinMethod::Dqs => ref_dqs(joints, js, ws, p[v], n[v]),
                // CoR's GPU parity is `cor_parity.rs` (against the CPU kernel).
                SkinMethod::Cor => unreachable!("no CoR reference here"),
            }
        })
        .unzip()
}

#[test]
fn gpu_matches_f64_reference_on_procedural_rigs() {
    let Some(ctx) = GpuContext::for_tests("GPU parity on procedural rigs") else {
        return;
    };
    eprintln!("adapter: {}", ctx.describe());
    let deformers = Deformers::new(&ctx);
    let rig = cylinder(24, 16, 0.2, 2.0, 3);
    let n = rig.positions.len();
    let skin = SkinDesc {
        influences: rig.k,
        joints: &rig.joints,
        weights: &rig.weights,
        palette_len: 3,
        cor_centres: None,
    };
    let deltas = morph_targets(&rig);
    let lattice = Lattice::new([-0.3, -0.1, -0.3], [0.3, 2.1, 0.3]);
    let sinew_lattice = lattice.to_sinew();
    let binding = LatticeBinding::bind(&sinew_lattice, &rig.positions).unwrap();
    assert!(
        binding.inside().iter().all(|&i| i),
        "the rig lies inside the box"
    );
    let lat = LatticeDesc {
        lattice: &sinew_lattice,
        bind: LatticeBindMode::Cpu(&binding),
    };
    let morph = MorphDesc {
        position_deltas: &deltas.0,
        normal_deltas: Some(&deltas.1),
        tangent_deltas: None,
    };
    let base = MeshDesc {
        positions: &rig.positions,
        normals: &rig.normals,
        morph: None,
        skin: None,
        lattice: None,
        tangents: None,
        warp: None,
    };
    let meshes = [
        MeshDesc {
            skin: Some(skin),
            ..base
        }, // 0: LBS
        MeshDesc {
            skin: Some(skin),
            ..base
        }, // 1: DQS
        MeshDesc {
            skin: Some(skin),
            ..base
        }, // 2: DQS two-phase
        MeshDesc {
            morph: Some(morph),
            ..base
        }, // 3: morph only
        MeshDesc {
            lattice: Some(lat),
            ..base
        }, // 4: lattice only
        MeshDesc {
            morph: Some(morph),
            skin: Some(skin),
            lattice: Some(lat),
            ..base
        }, // 5: all three
        base, // 6: nothing
    ];
    let mut batch = DeformBatch::new(&ctx, &deformers, &meshes).expect("batch");
    assert_eq!(batch.vertex_count() as usize, 7 * n);
    let weights = [0.7f32, -0.4];
    let rest_p: Vec<V3> = rig.positions.iter().map(|p| v64(*p)).collect();
    let rest_n: Vec<V3> = rig.normals.iter().map(|p| v64(*p)).collect();

    for &t in &[0.25f64, 0.6, 1.0] {
        let joints = twist_joints(t);
        let pal = palette(&joints);
        let spal = palette(&stretch_joints());
        assert!(spal.has_stretch && !pal.has_stretch);
        batch.set_palette(0, &pal).unwrap();
        batch.set_method(0, SkinMethod::Lbs).unwrap();
        batch.set_palette(1, &pal).unwrap();
        batch.set_method(1, SkinMethod::Dqs).unwrap();
        batch.set_palette(2, &spal).unwrap();
        batch.set_method(2, SkinMethod::Dqs).unwrap();
        batch.set_morph_weights(3, &weights).unwrap();
        batch.set_lattice(4, &sinew_lattice).unwrap();
        batch.set_morph_weights(5, &weights).unwrap();
        batch.set_palette(5, &pal).unwrap();
        batch.set_method(5, SkinMethod::Dqs).unwrap();
        batch.set_lattice(5, &sinew_lattice).unwrap();
        batch.run(&ctx);

        let check = |i: usize, what: &str, rp: &[V3], rn: &[V3]| {
            let (gp, gn) = batch.read_back(&ctx, i).unwrap();
            assert_close(&format!("{what} t={t}"), &gp, &gn, rp, rn);
        };
        let (p, q) = ref_skin(SkinMethod::Lbs, &rig, &joints, &rest_p, &rest_n);
        check(0, "LBS", &p, &q);
        let (p, q) = ref_skin(SkinMethod::Dqs, &rig, &joints, &rest_p, &rest_n);
        check(1, "DQS", &p, &q);
        let (p, q) = ref_skin(SkinMethod::Dqs, &rig, &stretch_joints(), &rest_p, &rest_n);
        check(2, "DQS two-phase", &p, &q);
        let (mp, mn) = ref_morph(&rig, &deltas, &weights);
        check(3, "morph", &mp, &mn);
        let (lp, ln): (Vec<V3>, Vec<V3>) = rest_p
            .iter()
            .zip(&rest_n)
            .map(|(p, n)| {
                let (x, j) = lattice.ffd(*p);
                (x, normal_transform(&j, *n))
            })
            .unzip();
        check(4, "lattice", &lp, &ln);
        // Chain: morph, then DQS, then the lattice displacement bound on the rest shape.
        let (sp, sn) = ref_skin(SkinMethod::Dqs, &rig, &joints, &mp, &mn);
        let (cp, cn): (Vec<V3>, Vec<V3>) = (0..n)
            .map(|v| {
                let mut dp = [0.0; 3];
                let mut jac = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
                for (c, w, g) in lattice.weights(rest_p[v]) {
                    dp = add(dp, scale(lattice.disp[c], w));
                    for a in 0..3 {
                        for b in 0..3 {
                            jac[a][b] += lattice.disp[c][a] * g[b];
                        }
                    }
                }
                (add(sp[v], dp), normal_transform(&jac, sn[v]))
            })
            .unzip();
        check(5, "morph+DQS+lattice", &cp, &cn);
        check(6, "no deformer", &rest_p, &rest_n);
    }
}

#[test]
fn lbs_collapses_and_dqs_keeps_volume_on_a_half_turn() {
    let Some(ctx) = GpuContext::for_tests("GPU candy-wrapper check") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let rig = cylinder(21, 16, 0.2, 2.0, 2);
    let m = rig.skinned_mesh(2);
    let mut batch = DeformBatch::new(&ctx, &deformers, &[m, m]).unwrap();
    let joints = vec![
        RefJoint::rigid([0.0, 0.0, 0.0, 1.0], [0.0; 3]),
        RefJoint::rigid(
            axis_angle([0.0, 1.0, 0.0], std::f64::consts::PI * 0.999),
            [0.0; 3],
        ),
    ];
    let pal = palette(&joints);
    batch.set_palette(0, &pal).unwrap();
    batch.set_palette(1, &pal).unwrap();
    batch.set_method(0, SkinMethod::Lbs).unwrap();
    batch.set_method(1, SkinMethod::Dqs).unwrap();
    batch.run(&ctx);
    let (lbs, _) = batch.read_back(&ctx, 0).unwrap();
    let (dqs, _) = batch.read_back(&ctx, 1).unwrap();
    // Middle ring (y = 1): radius of LBS near 0, DQS keeps 0.2.
    let mid = 10 * 16..11 * 16;
    let r = |p: &Vec3| (p.x * p.x + p.z * p.z).sqrt();
    let lbs_r = lbs[mid.clone()].iter().map(r).fold(0.0f32, f32::max);
    let dqs_r = dqs[mid].iter().map(r).fold(f32::MAX, f32::min);
    assert!(lbs_r < 0.01, "LBS mid-ring radius {lbs_r}");
    assert!((dqs_r - 0.2).abs() < 1e-4, "DQS mid-ring radius {dqs_r}");
}

#[test]
fn bad_input_is_an_error_naming_mesh_and_index() {
    let Some(ctx) = GpuContext::for_tests("GPU input validation") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let rig = cylinder(3, 4, 0.2, 1.0, 2);
    let mut joints = rig.joints.clone();
    joints[5] = 7;
    let skin = SkinDesc {
        influences: rig.k,
        joints: &joints,
        weights: &rig.weights,
        palette_len: 2,
        cor_centres: None,
    };
    let good = MeshDesc {
        positions: &rig.positions,
        normals: &rig.normals,
        morph: None,
        skin: None,
        lattice: None,
        tangents: None,
        warp: None,
    };
    let bad = MeshDesc {
        skin: Some(skin),
        ..good
    };
    let err = DeformBatch::new(&ctx, &deformers, &[good, bad])
        .err()
        .expect("must fail")
        .to_string();
    assert!(
        err.contains("mesh 1") && err.contains("joint index 7") && err.contains("vertex 1"),
        "{err}"
    );
    let short = MeshDesc {
        normals: &rig.normals[1..],
        ..good
    };
    let err = DeformBatch::new(&ctx, &deformers, &[short])
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("mesh 0") && err.contains("normals"), "{err}");
    let mut batch = DeformBatch::new(&ctx, &deformers, &[good]).unwrap();
    assert!(batch.set_morph_weights(0, &[1.0]).is_err());
    assert!(batch.set_morph_weights(3, &[]).is_err());
}
