//! An f64 reference skinning and a random-rig generator for the skinning tests.
//!
//! The reference is written here, per vertex and per influence, in f64, and shares no code
//! with `sinew_deform`'s kernels: [`ref_lbs`] blends the joint matrices, [`ref_dqs`] blends
//! dual quaternions (two-phase, with the blended stretch applied first, when the rig has
//! stretch). [`random_rig`] builds reproducible rigs from a seed (splitmix64), [`run`] skins
//! one with a given method and backend, and [`check_against_reference`] compares the result
//! with the reference.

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
    /// A point of the unit N-ball outside radius 0.1 (rejection sampling).
    fn ball<const N: usize>(&mut self) -> [f32; N] {
        loop {
            let a: [f32; N] = std::array::from_fn(|_| self.range(-1., 1.));
            let l2: f32 = a.iter().map(|x| x * x).sum();
            if l2 > 0.01 && l2 <= 1.0 {
                return a;
            }
        }
    }
    fn unit(&mut self) -> Vec3 {
        Vec3::from_array(self.ball()).normalize()
    }
    fn quat(&mut self) -> Quat {
        Quat::from_vec4(Vec4::from_array(self.ball()).normalize())
    }
}

/// A rig: `k` influences per vertex, joints as M = R S + t (S the identity unless `stretch`).
#[derive(Clone)]
pub struct Rig {
    pub k: usize,
    pub joints: Vec<u16>,
    pub weights: Vec<f32>,
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub tangents: Vec<Vec4>,
    pub matrices: Vec<Affine3A>,
    /// Per joint (R, S, t) with M = R S + t, for the two-phase reference.
    pub parts: Vec<(Quat, Mat3, Vec3)>,
    /// Whether the joints have a stretch S (else they are rigid and S is the identity).
    pub stretch: bool,
}

/// `n` vertices, `k` influences each (a quarter of the non-first ones zero), `joints` joints,
/// rigid, or with a random symmetric stretch (scales 0.5 to 1.8) when `stretch`. When
/// `used < k`, only the first `used` slots get weights and the rest are zero padding on
/// random joints.
pub fn random_rig(seed: u64, k: usize, used: usize, n: usize, joints: usize, stretch: bool) -> Rig {
    let mut rng = Rng(seed);
    let mut parts = Vec::new();
    let mut matrices = Vec::new();
    for _ in 0..joints {
        let r = rng.quat();
        let t = Vec3::new(rng.range(-2., 2.), rng.range(-2., 2.), rng.range(-2., 2.));
        if stretch {
            let q = Mat3::from_quat(rng.quat());
            let d = Mat3::from_diagonal(Vec3::new(
                rng.range(0.5, 1.8),
                rng.range(0.5, 1.8),
                rng.range(0.5, 1.8),
            ));
            let s = q * d * q.transpose();
            parts.push((r, s, t));
            matrices.push(Affine3A::from_mat3_translation(Mat3::from_quat(r) * s, t));
        } else {
            parts.push((r, Mat3::IDENTITY, t));
            matrices.push(Affine3A::from_rotation_translation(r, t));
        }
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
        stretch,
    }
}

pub fn d3(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// Reference LBS of vertex v: (position, normal, tangent xyz).
pub fn ref_lbs(rig: &Rig, v: usize) -> (DVec3, DVec3, DVec3) {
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

/// Reference DQS of vertex v: blend `(q, ½ t q)` sign-aligned to the heaviest influence
/// (first on ties), normalise, apply the rotation and translation. When the rig has stretch
/// (two-phase), the weighted sum of the joints' S is applied first (its inverse transpose to
/// normals).
pub fn ref_dqs(rig: &Rig, v: usize) -> (DVec3, DVec3, DVec3) {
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
    let (pos, nrm, tan) = (
        d3(rig.positions[v]),
        d3(rig.normals[v]),
        d3(rig.tangents[v].truncate()),
    );
    let (pos, nrm, tan) = if rig.stretch {
        (s * pos, s.inverse().transpose() * nrm, s * tan)
    } else {
        (pos, nrm, tan)
    };
    let p = r * pos + t;
    let n = (r * nrm).normalize();
    let tg = (r * tan).normalize();
    (p, n, tg)
}

/// Skinned positions, normals and tangents.
pub struct Out {
    pub p: Vec<Vec3>,
    pub n: Vec<Vec3>,
    pub t: Vec<Vec4>,
}

impl Out {
    /// Every output component's bits: positions, normals, then tangents.
    pub fn bits(&self) -> Vec<u32> {
        self.p
            .iter()
            .chain(&self.n)
            .flat_map(|v| v.to_array())
            .chain(self.t.iter().flat_map(|v| v.to_array()))
            .map(f32::to_bits)
            .collect()
    }
}

/// Skins `rig` (positions, normals and tangents) with `method` on `backend`, in parallel
/// when `par`.
pub fn run(rig: &Rig, method: SkinMethod, backend: Backend, par: bool) -> Out {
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

/// Angle between two directions, in radians.
pub fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// Diagonal of the bounding box of the reference positions (at least 1e-3). The tolerance
/// tests use at least 16 vertices so that the box is not degenerate (one vertex has none);
/// smaller counts are covered bit for bit by the tail and thread tests.
pub fn diag(points: impl Iterator<Item = DVec3>) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (hi - lo).length().max(1e-3)
}

/// Positions within 1e-5 × the bounding-box diagonal of the reference, normals and tangents
/// unit and within 1e-4 rad of it, tangent handedness copied.
pub fn check_against_reference(
    rig: &Rig,
    method: SkinMethod,
    backend: Backend,
) -> Result<(), TestCaseError> {
    let out = run(rig, method, backend, false);
    let reference: Vec<_> = (0..rig.positions.len())
        .map(|v| match method {
            SkinMethod::Lbs => ref_lbs(rig, v),
            SkinMethod::Dqs => ref_dqs(rig, v),
            // CoR's reference (the paper's formulas) is in `skin_cor.rs`.
            SkinMethod::Cor => unreachable!("no CoR reference in this module"),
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
