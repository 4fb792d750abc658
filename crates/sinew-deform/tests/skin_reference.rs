//! Skinning against a straightforward f64 reference written here (per vertex, per influence;
//! no code shared with the kernels) on random rigs with 1, 4 and 8 influences.

use glam::{Affine3A, DMat3, DQuat, DVec3, Mat3, Quat, Vec3, Vec4};
use proptest::prelude::*;
use sinew_deform::skin::{
    Backend, SkinBinding, SkinInput, SkinMethod, SkinOutput, skin_par_with, skin_with,
};
use sinew_math::SkinPalette;

/// splitmix64, so rigs are reproducible from a proptest seed.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn f(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f()
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(
                self.range(-1., 1.),
                self.range(-1., 1.),
                self.range(-1., 1.),
            );
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
    fn quat(&mut self) -> Quat {
        loop {
            let q = Vec4::new(
                self.range(-1., 1.),
                self.range(-1., 1.),
                self.range(-1., 1.),
                self.range(-1., 1.),
            );
            if q.length_squared() > 0.01 && q.length_squared() <= 1.0 {
                return Quat::from_vec4(q.normalize());
            }
        }
    }
}

struct Rig {
    k: usize,
    joints: Vec<u16>,
    weights: Vec<f32>,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    tangents: Vec<Vec4>,
    matrices: Vec<Affine3A>,
    /// Per joint (R, S, t) with M = R S + t, for the two-phase reference.
    parts: Vec<(Quat, Mat3, Vec3)>,
}

fn random_rig(seed: u64, k: usize, n: usize, joints: usize, stretch: bool) -> Rig {
    let mut rng = Rng(seed);
    let mut parts = Vec::new();
    let mut matrices = Vec::new();
    for _ in 0..joints {
        let r = rng.quat();
        let t = Vec3::new(rng.range(-2., 2.), rng.range(-2., 2.), rng.range(-2., 2.));
        let s = if stretch {
            let q = Mat3::from_quat(rng.quat());
            let d = Mat3::from_diagonal(Vec3::new(
                rng.range(0.5, 1.8),
                rng.range(0.5, 1.8),
                rng.range(0.5, 1.8),
            ));
            q * d * q.transpose()
        } else {
            Mat3::IDENTITY
        };
        parts.push((r, s, t));
        matrices.push(Affine3A::from_mat3_translation(Mat3::from_quat(r) * s, t));
    }
    let mut jv = Vec::new();
    let mut wv = Vec::new();
    for _ in 0..n {
        let mut w: Vec<f32> = (0..k)
            .map(|i| {
                if i > 0 && rng.f() < 0.25 {
                    0.0
                } else {
                    rng.range(0.05, 1.0)
                }
            })
            .collect();
        let sum: f32 = w.iter().sum();
        w.iter_mut().for_each(|x| *x /= sum);
        for &wi in &w {
            jv.push((rng.next() % joints as u64) as u16);
            wv.push(wi);
        }
    }
    let positions = (0..n)
        .map(|_| Vec3::new(rng.range(-1., 1.), rng.range(-1., 1.), rng.range(-1., 1.)))
        .collect();
    let normals = (0..n).map(|_| rng.unit()).collect();
    let tangents = (0..n)
        .map(|_| rng.unit().extend(if rng.f() < 0.5 { -1.0 } else { 1.0 }))
        .collect();
    Rig {
        k,
        joints: jv,
        weights: wv,
        positions,
        normals,
        tangents,
        matrices,
        parts,
    }
}

fn d3(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// Reference LBS of vertex v: (position, normal, tangent xyz).
fn ref_lbs(rig: &Rig, v: usize) -> (DVec3, DVec3, DVec3) {
    let mut m = DMat3::ZERO;
    let mut t = DVec3::ZERO;
    let mut wsum = 0.0;
    for i in 0..rig.k {
        let w = f64::from(rig.weights[v * rig.k + i]);
        let a = &rig.matrices[usize::from(rig.joints[v * rig.k + i])];
        m += Mat3::from(a.matrix3).as_dmat3() * w;
        t += d3(Vec3::from(a.translation)) * w;
        wsum += w;
    }
    let (m, t) = (m * (1.0 / wsum), t / wsum);
    let p = m * d3(rig.positions[v]) + t;
    let n = (m.inverse().transpose() * d3(rig.normals[v])).normalize();
    let tg = (m * d3(rig.tangents[v].truncate())).normalize();
    (p, n, tg)
}

/// Quaternion product on (w, x, y, z) arrays in f64.
fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// Reference DQS (two-phase when the rig has stretch) of vertex v.
fn ref_dqs(rig: &Rig, v: usize) -> (DVec3, DVec3, DVec3) {
    let k = rig.k;
    let ws: Vec<f64> = (0..k).map(|i| f64::from(rig.weights[v * k + i])).collect();
    let js: Vec<usize> = (0..k).map(|i| usize::from(rig.joints[v * k + i])).collect();
    // Pivot: the largest weight, first on ties.
    let mut pivot = 0;
    for i in 1..k {
        if ws[i] > ws[pivot] {
            pivot = i;
        }
    }
    let real_of = |j: usize| {
        let q = rig.parts[j].0.as_dquat();
        [q.w, q.x, q.y, q.z]
    };
    let p0 = real_of(js[pivot]);
    let mut b0 = [0.0; 4];
    let mut be = [0.0; 4];
    let mut s = DMat3::ZERO;
    for i in 0..k {
        let (_, sj, tj) = rig.parts[js[i]];
        let q = real_of(js[i]);
        let t = d3(tj);
        let d = qmul([0.0, t.x, t.y, t.z], q).map(|x| 0.5 * x);
        let dot: f64 = (0..4).map(|c| q[c] * p0[c]).sum();
        let w = if dot < 0.0 { -ws[i] } else { ws[i] };
        for c in 0..4 {
            b0[c] += w * q[c];
            be[c] += w * d[c];
        }
        s += sj.as_dmat3() * ws[i];
    }
    let len = (0..4).map(|c| b0[c] * b0[c]).sum::<f64>().sqrt();
    let c0 = b0.map(|x| x / len);
    let ce = be.map(|x| x / len);
    let tq = qmul(ce, [c0[0], -c0[1], -c0[2], -c0[3]]);
    let t = DVec3::new(2.0 * tq[1], 2.0 * tq[2], 2.0 * tq[3]);
    let r = DMat3::from_quat(DQuat::from_xyzw(c0[1], c0[2], c0[3], c0[0]));
    let p = r * (s * d3(rig.positions[v])) + t;
    let n = (r * (s.inverse().transpose() * d3(rig.normals[v]))).normalize();
    let tg = (r * (s * d3(rig.tangents[v].truncate()))).normalize();
    (p, n, tg)
}

struct Out {
    p: Vec<Vec3>,
    n: Vec<Vec3>,
    t: Vec<Vec4>,
}

fn run(rig: &Rig, method: SkinMethod, backend: Backend, par: bool) -> Out {
    let nv = rig.positions.len();
    let binding = SkinBinding::new(
        rig.k,
        rig.joints.clone(),
        rig.weights.clone(),
        rig.matrices.len(),
    )
    .unwrap();
    let mut palette = SkinPalette::with_len(0);
    palette.set_from_matrices(&rig.matrices);
    let mut out = Out {
        p: vec![Vec3::ZERO; nv],
        n: vec![Vec3::ZERO; nv],
        t: vec![Vec4::ZERO; nv],
    };
    let input = SkinInput {
        positions: &rig.positions,
        normals: Some(&rig.normals),
        tangents: Some(&rig.tangents),
    };
    let mut output = SkinOutput {
        positions: &mut out.p,
        normals: Some(&mut out.n),
        tangents: Some(&mut out.t),
    };
    if par {
        skin_par_with(backend, method, &binding, &palette, &input, &mut output).unwrap();
    } else {
        skin_with(backend, method, &binding, &palette, &input, &mut output).unwrap();
    }
    out
}

fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

fn check_against_reference(
    rig: &Rig,
    method: SkinMethod,
    backend: Backend,
) -> Result<(), TestCaseError> {
    let out = run(rig, method, backend, false);
    let reference: Vec<_> = (0..rig.positions.len())
        .map(|v| {
            if method == SkinMethod::Lbs {
                ref_lbs(rig, v)
            } else {
                ref_dqs(rig, v)
            }
        })
        .collect();
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for r in &reference {
        lo = lo.min(r.0);
        hi = hi.max(r.0);
    }
    let diag = (hi - lo).length().max(1e-3);
    for (v, r) in reference.iter().enumerate() {
        let e = (d3(out.p[v]) - r.0).length();
        prop_assert!(
            e <= 1e-5 * diag,
            "{method:?} {backend:?} k={} vertex {v}: position error {e} (diag {diag})",
            rig.k
        );
        let n = d3(out.n[v]);
        prop_assert!((n.length() - 1.0).abs() < 1e-5, "normal not unit: {n:?}");
        let a = angle(n, r.1);
        prop_assert!(
            a < 1e-4,
            "{method:?} {backend:?} k={} vertex {v}: normal off by {a} rad",
            rig.k
        );
        let t = out.t[v];
        prop_assert!((d3(t.truncate()).length() - 1.0).abs() < 1e-5);
        prop_assert!(angle(d3(t.truncate()), r.2) < 1e-4, "tangent off");
        prop_assert_eq!(t.w, rig.tangents[v].w);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn lbs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, n, 12, false);
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Scalar)?;
    }

    #[test]
    fn dqs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, n, 12, false);
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Scalar)?;
    }

    #[test]
    fn two_phase_dqs_and_lbs_with_stretch_match_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..50) {
        let rig = random_rig(seed, k, n, 6, true);
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Auto)?;
    }

    #[test]
    fn odd_influence_counts_match_reference(seed in any::<u64>(), k in prop::sample::select(vec![2usize, 3, 5, 13, 33]), n in 16usize..40) {
        let rig = random_rig(seed, k, n, 9, false);
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Auto)?;
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Auto)?;
    }

    #[test]
    fn parallel_is_bit_identical(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in prop::sample::select(vec![1usize, 7, 8, 4095, 4097, 9000]), dqs in any::<bool>()) {
        let rig = random_rig(seed, k, n, 16, false);
        let method = if dqs { SkinMethod::Dqs } else { SkinMethod::Lbs };
        for backend in [Backend::Auto, Backend::Scalar] {
            let a = run(&rig, method, backend, false);
            let b = run(&rig, method, backend, true);
            let bits = |o: &Out| -> Vec<u32> {
                o.p.iter().chain(&o.n).flat_map(|v| v.to_array()).chain(o.t.iter().flat_map(|v| v.to_array())).map(f32::to_bits).collect()
            };
            prop_assert!(bits(&a) == bits(&b), "{method:?} {backend:?} n={n}: parallel differs");
        }
    }

    #[test]
    fn scalar_and_simd_agree(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 1usize..100, dqs in any::<bool>()) {
        let rig = random_rig(seed, k, n, 16, false);
        let method = if dqs { SkinMethod::Dqs } else { SkinMethod::Lbs };
        let a = run(&rig, method, Backend::Auto, false);
        let b = run(&rig, method, Backend::Scalar, false);
        for v in 0..n {
            prop_assert!((a.p[v] - b.p[v]).length() < 2e-5);
            // Directions compare by angle, the 1e-4 rad criterion: with 8 random
            // influences the blended matrix can be near-singular, and the normal (from its
            // cofactors) then amplifies the FMA/non-FMA rounding difference beyond any fixed
            // component tolerance (seen on CI: seed 5297453906608224171, k = 8, n = 89, LBS).
            let angle = |x: glam::Vec3, y: glam::Vec3| x.cross(y).length().atan2(x.dot(y));
            prop_assert!(angle(a.n[v], b.n[v]) < 1e-4, "normal {v}: {} rad", angle(a.n[v], b.n[v]));
            prop_assert!(angle(a.t[v].truncate(), b.t[v].truncate()) < 1e-4);
            prop_assert!(a.t[v].w == b.t[v].w);
        }
    }
}
