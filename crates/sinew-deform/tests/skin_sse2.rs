//! The 4-wide SSE2 skinning path (forced with `Backend::Sse2`, which on x86-64 runs it even
//! where AVX2 is available) against a straightforward f64 reference written here (per vertex,
//! per influence; no code shared with the kernels), against the scalar and AVX2 paths, across
//! thread counts, on tails (vertex counts that are not multiples of 4) and on zero-weight
//! padding. On other architectures `Backend::Sse2` is the scalar path and these tests check
//! that instead.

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

/// A rigid rig: K influences per vertex, joints as (rotation, translation).
#[derive(Clone)]
struct Rig {
    k: usize,
    joints: Vec<u16>,
    weights: Vec<f32>,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    tangents: Vec<Vec4>,
    matrices: Vec<Affine3A>,
    parts: Vec<(Quat, Vec3)>,
}

/// `n` vertices, `k` influences each (a quarter of the non-first ones zero), `joints` rigid
/// joints. When `used < k`, only the first `used` slots get weights and the rest are zero
/// padding on random joints.
fn random_rig(seed: u64, k: usize, used: usize, n: usize, joints: usize) -> Rig {
    let mut rng = Rng(seed);
    let mut parts = Vec::new();
    let mut matrices = Vec::new();
    for _ in 0..joints {
        let r = rng.quat();
        let t = Vec3::new(rng.range(-2., 2.), rng.range(-2., 2.), rng.range(-2., 2.));
        parts.push((r, t));
        matrices.push(Affine3A::from_rotation_translation(r, t));
    }
    let mut jv = Vec::new();
    let mut wv = Vec::new();
    for _ in 0..n {
        let mut w: Vec<f32> = (0..k)
            .map(|i| {
                if i >= used || (i > 0 && rng.f() < 0.25) {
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

/// Reference DQS (rigid joints) of vertex v: blend `(q, ½ t q)` sign-aligned to the heaviest
/// influence (first on ties), normalise, apply the rotation and translation.
fn ref_dqs(rig: &Rig, v: usize) -> (DVec3, DVec3, DVec3) {
    let k = rig.k;
    let ws: Vec<f64> = (0..k).map(|i| f64::from(rig.weights[v * k + i])).collect();
    let js: Vec<usize> = (0..k).map(|i| usize::from(rig.joints[v * k + i])).collect();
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
    for i in 0..k {
        let q = real_of(js[i]);
        let t = d3(rig.parts[js[i]].1);
        let d = qmul([0.0, t.x, t.y, t.z], q).map(|x| 0.5 * x);
        let dot: f64 = (0..4).map(|c| q[c] * p0[c]).sum();
        let w = if dot < 0.0 { -ws[i] } else { ws[i] };
        for c in 0..4 {
            b0[c] += w * q[c];
            be[c] += w * d[c];
        }
    }
    let len = (0..4).map(|c| b0[c] * b0[c]).sum::<f64>().sqrt();
    let c0 = b0.map(|x| x / len);
    let ce = be.map(|x| x / len);
    let tq = qmul(ce, [c0[0], -c0[1], -c0[2], -c0[3]]);
    let t = DVec3::new(2.0 * tq[1], 2.0 * tq[2], 2.0 * tq[3]);
    let r = DMat3::from_quat(DQuat::from_xyzw(c0[1], c0[2], c0[3], c0[0]));
    let p = r * d3(rig.positions[v]) + t;
    let n = (r * d3(rig.normals[v])).normalize();
    let tg = (r * d3(rig.tangents[v].truncate())).normalize();
    (p, n, tg)
}

struct Out {
    p: Vec<Vec3>,
    n: Vec<Vec3>,
    t: Vec<Vec4>,
}

impl Out {
    fn bits(&self) -> Vec<u32> {
        self.p
            .iter()
            .chain(&self.n)
            .flat_map(|v| v.to_array())
            .chain(self.t.iter().flat_map(|v| v.to_array()))
            .map(f32::to_bits)
            .collect()
    }
}

fn run(rig: &Rig, method: SkinMethod, backend: Backend, par: bool) -> Out {
    let nv = rig.positions.len();
    let binding = SkinBinding::new(
        rig.k,
        rig.joints.clone(),
        rig.weights.clone(),
        rig.matrices.len(),
    )
    .expect("valid test rig");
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
        skin_par_with(backend, method, &binding, &palette, &input, &mut output).expect("skinning");
    } else {
        skin_with(backend, method, &binding, &palette, &input, &mut output).expect("skinning");
    }
    out
}

fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// Diagonal of the bounding box of the reference positions (at least 1e-3). The tolerance
/// tests use at least 16 vertices so that the box is not degenerate (one vertex has none);
/// smaller counts are covered bit for bit by the tail and thread tests.
fn diag(points: impl Iterator<Item = DVec3>) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (hi - lo).length().max(1e-3)
}

/// Positions within 1e-5 × the bounding-box diagonal of the reference, normals and tangents
/// unit and within 1e-4 rad of it, tangent handedness copied.
fn check_against_reference(
    rig: &Rig,
    method: SkinMethod,
    backend: Backend,
) -> Result<(), TestCaseError> {
    let out = run(rig, method, backend, false);
    let reference: Vec<_> = (0..rig.positions.len())
        .map(|v| match method {
            SkinMethod::Lbs => ref_lbs(rig, v),
            SkinMethod::Dqs => ref_dqs(rig, v),
        })
        .collect();
    let diag = diag(reference.iter().map(|r| r.0));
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
        let t = d3(out.t[v].truncate());
        prop_assert!((t.length() - 1.0).abs() < 1e-5, "tangent not unit: {t:?}");
        let a = angle(t, r.2);
        prop_assert!(
            a < 1e-4,
            "{method:?} {backend:?} k={} vertex {v}: tangent off by {a} rad",
            rig.k
        );
        prop_assert_eq!(out.t[v].w, rig.tangents[v].w);
    }
    Ok(())
}

/// Two backends' outputs agree: positions within 1e-5 × bounding-box diagonal, directions
/// within 1e-4 rad, handedness equal.
fn check_agree(rig: &Rig, method: SkinMethod, a: Backend, b: Backend) -> Result<(), TestCaseError> {
    let x = run(rig, method, a, false);
    let y = run(rig, method, b, false);
    let diag = diag(x.p.iter().map(|&p| d3(p)));
    for v in 0..rig.positions.len() {
        let e = (d3(x.p[v]) - d3(y.p[v])).length();
        prop_assert!(
            e <= 1e-5 * diag,
            "{method:?} {a:?}/{b:?} vertex {v}: positions differ by {e}"
        );
        let an = angle(d3(x.n[v]), d3(y.n[v]));
        prop_assert!(
            an < 1e-4,
            "{method:?} {a:?}/{b:?} vertex {v}: normals {an} rad"
        );
        let at = angle(d3(x.t[v].truncate()), d3(y.t[v].truncate()));
        prop_assert!(
            at < 1e-4,
            "{method:?} {a:?}/{b:?} vertex {v}: tangents {at} rad"
        );
        prop_assert_eq!(x.t[v].w, y.t[v].w);
    }
    Ok(())
}

fn method_of(dqs: bool) -> SkinMethod {
    if dqs {
        SkinMethod::Dqs
    } else {
        SkinMethod::Lbs
    }
}

// Vertex counts from 16 up cover every remainder mod 4, so tails run in every test below.
proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn sse2_lbs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, k, n, 12);
        check_against_reference(&rig, SkinMethod::Lbs, Backend::Sse2)?;
    }

    #[test]
    fn sse2_dqs_matches_f64_reference(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..90) {
        let rig = random_rig(seed, k, k, n, 12);
        check_against_reference(&rig, SkinMethod::Dqs, Backend::Sse2)?;
    }

    #[test]
    fn sse2_odd_influence_counts_match_reference(seed in any::<u64>(), k in prop::sample::select(vec![2usize, 3, 5, 13, 32, 33]), n in 16usize..40, dqs in any::<bool>()) {
        // K = 33 exceeds the SIMD paths' limit and runs on the scalar path.
        let rig = random_rig(seed, k, k, n, 9);
        check_against_reference(&rig, method_of(dqs), Backend::Sse2)?;
    }

    #[test]
    fn sse2_scalar_and_avx2_agree(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in 16usize..100, dqs in any::<bool>()) {
        // `Auto` is the AVX2 path on CPUs that have it (else SSE2 again).
        let rig = random_rig(seed, k, k, n, 16);
        let method = method_of(dqs);
        check_agree(&rig, method, Backend::Sse2, Backend::Scalar)?;
        check_agree(&rig, method, Backend::Sse2, Backend::Auto)?;
        check_agree(&rig, method, Backend::Scalar, Backend::Auto)?;
    }

    #[test]
    fn sse2_is_bit_identical_to_scalar(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 3, 4, 8]), n in 1usize..100, dqs in any::<bool>()) {
        // Without FMA both paths round every product and add in the same order, and both
        // normalise with an exact square root and division, so they give the same bits.
        let rig = random_rig(seed, k, k, n, 16);
        let method = method_of(dqs);
        let a = run(&rig, method, Backend::Sse2, false);
        let b = run(&rig, method, Backend::Scalar, false);
        prop_assert!(a.bits() == b.bits(), "{method:?} k={k} n={n}: SSE2 and scalar differ");
    }

    #[test]
    fn sse2_parallel_is_bit_identical(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 8]), n in prop::sample::select(vec![1usize, 3, 4, 5, 4095, 4097, 9001]), dqs in any::<bool>()) {
        let rig = random_rig(seed, k, k, n, 16);
        let method = method_of(dqs);
        let a = run(&rig, method, Backend::Sse2, false);
        let b = run(&rig, method, Backend::Sse2, true);
        prop_assert!(a.bits() == b.bits(), "{method:?} n={n}: parallel differs");
    }

    #[test]
    fn sse2_tails_do_not_depend_on_block_position(seed in any::<u64>(), k in prop::sample::select(vec![1usize, 4, 5, 8]), n in 9usize..40, dqs in any::<bool>()) {
        // Skinning the first m vertices alone (m not a multiple of 4, so its last vertices are
        // a padded tail) gives the same bits as those vertices inside a full block.
        let rig = random_rig(seed, k, k, n, 10);
        let method = method_of(dqs);
        let full = run(&rig, method, Backend::Sse2, false);
        for m in [1usize, 2, 3, 5, 6, 7, n - 1] {
            let mut part = rig.clone();
            part.joints.truncate(m * k);
            part.weights.truncate(m * k);
            part.positions.truncate(m);
            part.normals.truncate(m);
            part.tangents.truncate(m);
            let o = run(&part, method, Backend::Sse2, false);
            let prefix = Out {
                p: full.p[..m].to_vec(),
                n: full.n[..m].to_vec(),
                t: full.t[..m].to_vec(),
            };
            prop_assert!(o.bits() == prefix.bits(), "{method:?} k={k} m={m}: tail differs");
        }
    }

    #[test]
    fn sse2_zero_weight_padding_matches_reference(seed in any::<u64>(), used in 1usize..4, n in 16usize..60, dqs in any::<bool>()) {
        // K = 8 slots, only the first `used` weighted; the zero-weight slots point at random
        // joints and must not change the result beyond rounding.
        let padded = random_rig(seed, 8, used, n, 12);
        let method = method_of(dqs);
        check_against_reference(&padded, method, Backend::Sse2)?;
        let mut compact = padded.clone();
        compact.k = used;
        compact.joints = padded.joints.chunks(8).flat_map(|c| c[..used].to_vec()).collect();
        compact.weights = padded.weights.chunks(8).flat_map(|c| c[..used].to_vec()).collect();
        let a = run(&padded, method, Backend::Sse2, false);
        let b = run(&compact, method, Backend::Sse2, false);
        let diag = diag(b.p.iter().map(|&p| d3(p)));
        for v in 0..n {
            let e = (d3(a.p[v]) - d3(b.p[v])).length();
            prop_assert!(e <= 1e-5 * diag, "vertex {v}: padding moved the position by {e}");
            prop_assert!(angle(d3(a.n[v]), d3(b.n[v])) < 1e-4, "vertex {v}: normal");
            prop_assert!(angle(d3(a.t[v].truncate()), d3(b.t[v].truncate())) < 1e-4, "vertex {v}: tangent");
        }
    }
}

/// A vertex bound with all-zero weights is repaired to joint 0 with weight 1 at bind time; the
/// SSE2 path then skins it rigidly by joint 0, in a block and in a tail.
#[test]
fn sse2_all_zero_weights_follow_joint_zero() {
    for n in [4usize, 6] {
        let mut rig = random_rig(7, 4, 4, n, 5);
        let v = n - 1;
        rig.weights[v * 4..(v + 1) * 4].fill(0.0);
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            let out = run(&rig, method, Backend::Sse2, false);
            let m = rig.matrices[0];
            let p = m.transform_point3(rig.positions[v]);
            let nrm = m.transform_vector3(rig.normals[v]);
            let t = m.transform_vector3(rig.tangents[v].truncate());
            assert!(
                (out.p[v] - p).length() < 1e-5,
                "{method:?} n={n}: {:?} vs {p:?}",
                out.p[v]
            );
            assert!((out.n[v] - nrm).length() < 1e-5, "{method:?} n={n}: normal");
            assert!(
                (out.t[v].truncate() - t).length() < 1e-5,
                "{method:?} n={n}: tangent"
            );
            assert_eq!(out.t[v].w, rig.tangents[v].w);
        }
    }
}
