//! Centre-of-rotation skinning (Le & Hodgins 2016): the candy-wrapper twist keeps its radius,
//! the 120° bend bulges less than DQS, and centres and skinned vertices match an f64
//! reference of the paper's formulas (`docs/cor.md` eqs. 1–6) on random rigs.

use glam::{Affine3A, DQuat, DVec3, Quat, Vec3};
use sinew_assets::arms::{ArmRig, bend_pose, bent_arm, twist_arm, twist_pose};
use sinew_deform::skin::{
    Backend, SkinBinding, SkinError, SkinInput, SkinMethod, SkinOutput, skin, skin_par_with,
    skin_with,
};
use sinew_math::SkinPalette;

fn deform_with(
    backend: Backend,
    binding: &SkinBinding,
    palette: &SkinPalette,
    method: SkinMethod,
    positions: &[Vec3],
    normals: &[Vec3],
) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut out = vec![Vec3::ZERO; positions.len()];
    let mut nrm = vec![Vec3::ZERO; positions.len()];
    skin_with(
        backend,
        method,
        binding,
        palette,
        &SkinInput {
            positions,
            normals: Some(normals),
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut out,
            normals: Some(&mut nrm),
            tangents: None,
        },
    )
    .unwrap();
    (out, nrm)
}

fn arm_deform(rig: &ArmRig, pose: &[Affine3A; 2], method: SkinMethod) -> Vec<Vec3> {
    let binding =
        SkinBinding::new(rig.influences, rig.joints.clone(), rig.weights.clone(), 2).unwrap();
    binding.bind_cor(&rig.positions, &rig.indices).unwrap();
    let mut palette = SkinPalette::with_len(2);
    palette.set_from_matrices(&rig.skin_matrices(pose));
    deform_with(
        Backend::Auto,
        &binding,
        &palette,
        method,
        &rig.positions,
        &rig.normals,
    )
    .0
}

/// Largest distance of a vertex outside the posed rest envelope of the bent arm: the union of
/// the two capsules of radius r around the upper arm and the forearm.
fn bulge(rig: &ArmRig, angle: f32, positions: &[Vec3]) -> f32 {
    let elbow = Vec3::new(rig.length / 2.0, 0.0, 0.0);
    let dir = Vec3::new(angle.cos(), angle.sin(), 0.0);
    let seg = |p: Vec3, a: Vec3, b: Vec3| {
        let ab = b - a;
        let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        (p - (a + ab * t)).length()
    };
    positions
        .iter()
        .map(|&p| {
            let d = seg(p, Vec3::ZERO, elbow).min(seg(p, elbow, elbow + dir * rig.length / 2.0));
            (d - rig.radius).max(0.0)
        })
        .fold(0.0, f32::max)
}

#[test]
fn twist_180_cor_keeps_radius() {
    let rig = twist_arm();
    let cor = arm_deform(&rig, &twist_pose(std::f32::consts::PI), SkinMethod::Cor);
    let lbs = arm_deform(&rig, &twist_pose(std::f32::consts::PI), SkinMethod::Lbs);
    assert!(rig.min_cross_section_radius(&lbs) < 0.05 * rig.radius);
    for (i, (lo, _, _)) in rig.ring_radii(&cor).into_iter().enumerate() {
        assert!(
            lo >= 0.95 * rig.radius,
            "CoR ring {i}: min radius {lo} < 0.95 r (r = {})",
            rig.radius
        );
    }
    // The far end is turned by 180°.
    let last = (rig.rings - 1) * rig.segments;
    assert!((cor[last] - Vec3::new(rig.length, -rig.radius, 0.0)).length() < 1e-5);
}

#[test]
fn bend_120_cor_bulges_less_than_dqs() {
    let rig = bent_arm();
    let angle = 120f32.to_radians();
    let pose = bend_pose(angle);
    let cor = bulge(&rig, angle, &arm_deform(&rig, &pose, SkinMethod::Cor));
    let dqs = bulge(&rig, angle, &arm_deform(&rig, &pose, SkinMethod::Dqs));
    let rest = bulge(&rig, 0.0, &rig.positions);
    assert!(rest < 1e-6, "the rest arm lies in its envelope ({rest})");
    assert!(dqs > 0.05 * rig.radius, "DQS bulges ({dqs})");
    assert!(
        cor < 0.5 * dqs,
        "CoR bulge {cor} m should be well under DQS's {dqs} m"
    );
}

#[test]
fn cor_needs_centres_and_checks_triangles() {
    let rig = twist_arm();
    let mut binding =
        SkinBinding::new(rig.influences, rig.joints.clone(), rig.weights.clone(), 2).unwrap();
    let palette = SkinPalette::with_len(2);
    let mut out = vec![Vec3::ZERO; rig.positions.len()];
    let r = skin(
        SkinMethod::Cor,
        &binding,
        &palette,
        &SkinInput {
            positions: &rig.positions,
            normals: None,
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut out,
            normals: None,
            tangents: None,
        },
    );
    assert_eq!(r, Err(SkinError::CorNotBound));
    assert_eq!(
        binding.bind_cor(&rig.positions, &[0, 1]).unwrap_err(),
        SkinError::CorIndices { len: 2 }
    );
    let n = rig.positions.len();
    assert_eq!(
        binding
            .bind_cor(&rig.positions, &[0, 1, 2, 3, 4, n as u32])
            .unwrap_err(),
        SkinError::CorIndexOutOfRange {
            triangle: 1,
            index: n as u32,
            vertex_count: n
        }
    );
    let mut bad = rig.positions.clone();
    bad[3] = Vec3::NAN;
    let e = binding.set_cor_centres(bad).unwrap_err();
    assert!(
        matches!(e, SkinError::CorBadCentre { vertex: 3, .. }),
        "{e}"
    );
    assert!(binding.cor_centres().is_none());
}

/// Tiny deterministic generator (no dependency).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

struct RandomRig {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    indices: Vec<u32>,
    joints: Vec<u16>,
    weights: Vec<f32>,
    matrices: Vec<Affine3A>,
}

/// A wavy grid bound to `nj` joints by smooth distance weights (the 4 nearest), with random
/// rigid joint transforms.
fn random_rig(seed: u64, nj: usize) -> RandomRig {
    let mut g = Lcg(seed);
    let (nx, ny) = (18, 14);
    let mut positions = Vec::new();
    for y in 0..ny {
        for x in 0..nx {
            let (u, v) = (x as f64 / (nx - 1) as f64, y as f64 / (ny - 1) as f64);
            positions.push(Vec3::new(
                (2.0 * u) as f32,
                v as f32,
                (0.2 * (6.0 * u).sin() * (4.0 * v).cos() + g.range(-0.01, 0.01)) as f32,
            ));
        }
    }
    let mut indices = Vec::new();
    for y in 0..ny - 1 {
        for x in 0..nx - 1 {
            let i = (y * nx + x) as u32;
            let n = nx as u32;
            indices.extend_from_slice(&[i, i + 1, i + n + 1, i, i + n + 1, i + n]);
        }
    }
    let centres: Vec<DVec3> = (0..nj)
        .map(|_| DVec3::new(g.range(0.0, 2.0), g.range(0.0, 1.0), 0.0))
        .collect();
    let (mut joints, mut weights) = (Vec::new(), Vec::new());
    for p in &positions {
        let mut d: Vec<(f64, u16)> = centres
            .iter()
            .enumerate()
            .map(|(j, c)| ((p.as_dvec3() - *c).length(), j as u16))
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ws: Vec<f64> = d[..4].iter().map(|e| 1.0 / (e.0 + 0.05).powi(3)).collect();
        let sum: f64 = ws.iter().sum();
        for i in 0..4 {
            joints.push(d[i].1);
            weights.push((ws[i] / sum) as f32);
        }
    }
    let matrices = (0..nj)
        .map(|_| {
            let axis =
                DVec3::new(g.range(-1.0, 1.0), g.range(-1.0, 1.0), g.range(-1.0, 1.0)).normalize();
            let q = Quat::from_axis_angle(axis.as_vec3(), g.range(-2.5, 2.5) as f32);
            let t = Vec3::new(
                g.range(-0.5, 0.5) as f32,
                g.range(-0.5, 0.5) as f32,
                g.range(-0.5, 0.5) as f32,
            );
            Affine3A::from_rotation_translation(q, t)
        })
        .collect();
    let normals = vec![Vec3::Z; positions.len()];
    RandomRig {
        positions,
        normals,
        indices,
        joints,
        weights,
        matrices,
    }
}

/// Eq. 1: the weight similarity, dense, in f64 (ordered pairs j ≠ k).
fn similarity(a: &[f64], b: &[f64]) -> f64 {
    let s2 = 0.1f64 * 0.1;
    let mut s = 0.0;
    for j in 0..a.len() {
        for k in 0..a.len() {
            if j != k {
                let d = a[j] * b[k] - a[k] * b[j];
                s += a[j] * a[k] * b[j] * b[k] * (-d * d / s2).exp();
            }
        }
    }
    s
}

/// Eqs. 2–3: centres over all triangles (mean weights, centroid, area); the rest position
/// where the integral is zero.
fn ref_centres(rig: &RandomRig, nj: usize) -> Vec<DVec3> {
    let dense = |v: usize| {
        let mut w = vec![0.0f64; nj];
        for i in 0..4 {
            w[usize::from(rig.joints[v * 4 + i])] += f64::from(rig.weights[v * 4 + i]);
        }
        w
    };
    let tris: Vec<(Vec<f64>, DVec3, f64)> = rig
        .indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| i as usize);
            let [pa, pb, pc] = [a, b, c].map(|i| rig.positions[i].as_dvec3());
            let (wa, wb, wc) = (dense(a), dense(b), dense(c));
            let w: Vec<f64> = (0..nj).map(|j| (wa[j] + wb[j] + wc[j]) / 3.0).collect();
            (
                w,
                (pa + pb + pc) / 3.0,
                0.5 * (pb - pa).cross(pc - pa).length(),
            )
        })
        .collect();
    (0..rig.positions.len())
        .map(|v| {
            let wv = dense(v);
            let (mut num, mut den) = (DVec3::ZERO, 0.0);
            for (w, c, a) in &tris {
                let s = similarity(&wv, w);
                num += *c * s * *a;
                den += s * *a;
            }
            if den > 1e-12 {
                num / den
            } else {
                rig.positions[v].as_dvec3()
            }
        })
        .collect()
}

/// Eqs. 4–6 in f64: `q = normalise(Σ ±w_j q_j)` (signs aligned to the heaviest influence),
/// `t = Σ w_j M_j c − R c`, `v' = R v + t`, `n' = R n`.
fn ref_skin(
    m: &[Affine3A],
    js: &[u16],
    ws: &[f32],
    c: DVec3,
    p: DVec3,
    n: DVec3,
) -> (DVec3, DVec3) {
    let q = |j: u16| {
        let (_, r, _) = m[usize::from(j)].to_scale_rotation_translation();
        DQuat::from_xyzw(
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.z),
            f64::from(r.w),
        )
    };
    let pivot = q(js[0]);
    let mut qb = glam::DVec4::ZERO;
    let mut lc = DVec3::ZERO;
    for (&j, &w) in js.iter().zip(ws) {
        let w = f64::from(w);
        let qj = q(j);
        let s = if qj.dot(pivot) < 0.0 { -w } else { w };
        qb += glam::DVec4::from(qj) * s;
        let mj = m[usize::from(j)];
        let mat = glam::DMat3::from_cols(
            mj.matrix3.x_axis.as_dvec3(),
            mj.matrix3.y_axis.as_dvec3(),
            mj.matrix3.z_axis.as_dvec3(),
        );
        lc += (mat * c + mj.translation.as_dvec3()) * w;
    }
    let r = DQuat::from_vec4(qb).normalize();
    let t = lc - r * c;
    (r * p + t, r * n)
}

#[test]
fn cor_matches_f64_reference_on_random_rigs() {
    for seed in 1..=4u64 {
        let nj = 6;
        let rig = random_rig(seed, nj);
        let binding = SkinBinding::new(4, rig.joints.clone(), rig.weights.clone(), nj).unwrap();
        let centres = binding.bind_cor(&rig.positions, &rig.indices).unwrap();
        let reference = ref_centres(&rig, nj);
        let (lo, hi) = rig.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let diag = f64::from((hi - lo).length());
        for (v, (c, r)) in centres.iter().zip(&reference).enumerate() {
            let e = (c.as_dvec3() - *r).length();
            assert!(
                e <= 1e-5 * diag,
                "seed {seed} vertex {v}: centre {c} vs reference {r} ({e})"
            );
        }
        let mut palette = SkinPalette::with_len(nj);
        palette.set_from_matrices(&rig.matrices);
        let k = binding.influences();
        for backend in [Backend::Auto, Backend::Sse2, Backend::Scalar] {
            let (p, n) = deform_with(
                backend,
                &binding,
                &palette,
                SkinMethod::Cor,
                &rig.positions,
                &rig.normals,
            );
            for v in 0..p.len() {
                let (rp, rn) = ref_skin(
                    &rig.matrices,
                    &binding.joints()[v * k..(v + 1) * k],
                    &binding.weights()[v * k..(v + 1) * k],
                    reference[v],
                    rig.positions[v].as_dvec3(),
                    rig.normals[v].as_dvec3(),
                );
                let e = (p[v].as_dvec3() - rp).length();
                assert!(
                    e <= 1e-5 * diag,
                    "seed {seed} {backend:?} vertex {v}: {} vs {rp} ({e})",
                    p[v]
                );
                assert!((n[v].as_dvec3() - rn).length() < 1e-5, "normal {v}");
            }
        }
    }
}

#[test]
fn cor_par_is_bit_identical_and_single_influence_is_rigid() {
    let rig = random_rig(9, 5);
    let binding = SkinBinding::new(4, rig.joints.clone(), rig.weights.clone(), 5).unwrap();
    binding.bind_cor(&rig.positions, &rig.indices).unwrap();
    let mut palette = SkinPalette::with_len(5);
    palette.set_from_matrices(&rig.matrices);
    let (p, _) = deform_with(
        Backend::Auto,
        &binding,
        &palette,
        SkinMethod::Cor,
        &rig.positions,
        &rig.normals,
    );
    let mut q = vec![Vec3::ZERO; p.len()];
    skin_par_with(
        Backend::Auto,
        SkinMethod::Cor,
        &binding,
        &palette,
        &SkinInput {
            positions: &rig.positions,
            normals: None,
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut q,
            normals: None,
            tangents: None,
        },
    )
    .unwrap();
    assert_eq!(p, q);
    // One influence per vertex: CoR is the joint's rigid transform whatever the centre.
    let n = rig.positions.len();
    let joints: Vec<u16> = (0..n).map(|v| (v % 5) as u16).collect();
    let mut one = SkinBinding::new(1, joints.clone(), vec![1.0; n], 5).unwrap();
    one.set_cor_centres(vec![Vec3::new(3.0, -2.0, 1.0); n])
        .unwrap();
    let (p, _) = deform_with(
        Backend::Auto,
        &one,
        &palette,
        SkinMethod::Cor,
        &rig.positions,
        &rig.normals,
    );
    for v in 0..n {
        let want = rig.matrices[usize::from(joints[v])].transform_point3(rig.positions[v]);
        assert!(
            (p[v] - want).length() < 1e-5,
            "vertex {v}: {} vs {want}",
            p[v]
        );
    }
}
