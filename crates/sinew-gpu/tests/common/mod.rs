//! Shared helpers of the GPU tests: procedural rigs and an f64 reference that shares no code
//! with the WGSL kernels or sinew-deform.
#![allow(dead_code, clippy::needless_range_loop)]

use glam::{Affine3A, Mat3, Quat, Vec3};
use sinew_math::{DualQuat, SkinPalette};

pub type V3 = [f64; 3];

pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
pub fn normalize(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}
pub fn v64(v: Vec3) -> V3 {
    [v.x as f64, v.y as f64, v.z as f64]
}
pub fn v32(v: V3) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

/// Row-major 3x3.
pub type M3 = [[f64; 3]; 3];

pub fn mat_vec(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
pub fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}
/// det · M^-T applied to n (normal transform up to scale), sign of det folded in.
pub fn normal_transform(m: &M3, n: V3) -> V3 {
    let c0 = cross(m[1], m[2]);
    let c1 = cross(m[2], m[0]);
    let c2 = cross(m[0], m[1]);
    let det = dot(m[0], c0);
    let r = [dot(c0, n), dot(c1, n), dot(c2, n)];
    normalize(if det < 0.0 { scale(r, -1.0) } else { r })
}

/// Quaternion (x, y, z, w) rotation matrix, row-major.
pub fn quat_mat(q: [f64; 4]) -> M3 {
    let [x, y, z, w] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let (av, aw) = ([a[0], a[1], a[2]], a[3]);
    let (bv, bw) = ([b[0], b[1], b[2]], b[3]);
    let v = add(add(scale(bv, aw), scale(av, bw)), cross(av, bv));
    [v[0], v[1], v[2], aw * bw - dot(av, bv)]
}
pub fn axis_angle(axis: V3, angle: f64) -> [f64; 4] {
    let a = normalize(axis);
    let s = (angle * 0.5).sin();
    [a[0] * s, a[1] * s, a[2] * s, (angle * 0.5).cos()]
}

/// A joint's skinning transform M = [R S | t] in f64.
#[derive(Clone, Copy, Debug)]
pub struct RefJoint {
    pub q: [f64; 4],
    pub t: V3,
    pub s: M3,
}

impl RefJoint {
    pub fn rigid(q: [f64; 4], t: V3) -> Self {
        Self {
            q,
            t,
            s: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }
    pub fn linear(&self) -> M3 {
        mat_mul(&quat_mat(self.q), &self.s)
    }
}

/// The f32 palette for the GPU, filled field by field (no decomposition involved).
pub fn palette(joints: &[RefJoint]) -> SkinPalette {
    let mut p = SkinPalette::with_len(joints.len());
    let mut stretch = false;
    for (i, j) in joints.iter().enumerate() {
        let l = j.linear();
        let m = Mat3::from_cols(
            Vec3::new(l[0][0] as f32, l[1][0] as f32, l[2][0] as f32),
            Vec3::new(l[0][1] as f32, l[1][1] as f32, l[2][1] as f32),
            Vec3::new(l[0][2] as f32, l[1][2] as f32, l[2][2] as f32),
        );
        p.matrices[i] = Affine3A::from_mat3_translation(m, v32(j.t));
        let q = j.q;
        let d = quat_mul([j.t[0], j.t[1], j.t[2], 0.0], q);
        p.dual_quats[i] = DualQuat {
            real: Quat::from_xyzw(q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32),
            dual: Quat::from_xyzw(
                (0.5 * d[0]) as f32,
                (0.5 * d[1]) as f32,
                (0.5 * d[2]) as f32,
                (0.5 * d[3]) as f32,
            ),
        };
        let s = j.s;
        let sm = Mat3::from_cols(
            Vec3::new(s[0][0] as f32, s[1][0] as f32, s[2][0] as f32),
            Vec3::new(s[0][1] as f32, s[1][1] as f32, s[2][1] as f32),
            Vec3::new(s[0][2] as f32, s[1][2] as f32, s[2][2] as f32),
        );
        if p.stretch.len() <= i {
            p.stretch.resize(joints.len(), Mat3::IDENTITY);
        }
        p.stretch[i] = sm;
        stretch |=
            (0..3).any(|a| (0..3).any(|b| (s[a][b] - if a == b { 1.0 } else { 0.0 }).abs() > 1e-6));
    }
    p.has_stretch = stretch;
    p
}

/// f64 LBS of one vertex.
pub fn ref_lbs(joints: &[RefJoint], js: &[u16], ws: &[f32], p: V3, n: V3) -> (V3, V3) {
    let mut m = [[0.0; 3]; 3];
    let mut t = [0.0; 3];
    for (&j, &w) in js.iter().zip(ws) {
        let w = w as f64;
        let l = joints[j as usize].linear();
        for a in 0..3 {
            for b in 0..3 {
                m[a][b] += w * l[a][b];
            }
        }
        t = add(t, scale(joints[j as usize].t, w));
    }
    (add(mat_vec(&m, p), t), normal_transform(&m, n))
}

/// f64 DQS (pivot = heaviest weight, first on ties; two-phase stretch) of one vertex.
pub fn ref_dqs(joints: &[RefJoint], js: &[u16], ws: &[f32], p: V3, n: V3) -> (V3, V3) {
    let mut pivot = 0;
    for k in 0..ws.len() {
        if ws[k] > ws[pivot] {
            pivot = k;
        }
    }
    let pq = joints[js[pivot] as usize].q;
    let mut s = [[0.0; 3]; 3];
    let mut b0 = [0.0; 4];
    let mut be = [0.0; 4];
    for (&j, &w) in js.iter().zip(ws) {
        let jt = &joints[j as usize];
        let w = w as f64;
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] += w * jt.s[a][b];
            }
        }
        let d = quat_mul([jt.t[0], jt.t[1], jt.t[2], 0.0], jt.q);
        let sign = if (0..4).map(|i| jt.q[i] * pq[i]).sum::<f64>() < 0.0 {
            -w
        } else {
            w
        };
        for i in 0..4 {
            b0[i] += sign * jt.q[i];
            be[i] += sign * 0.5 * d[i];
        }
    }
    let len = b0.iter().map(|x| x * x).sum::<f64>().sqrt();
    let c0: Vec<f64> = b0.iter().map(|x| x / len).collect();
    let ce: Vec<f64> = be.iter().map(|x| x / len).collect();
    // Rotation of the normalised real part, translation 2 cε c0*.
    let r = quat_mat([c0[0], c0[1], c0[2], c0[3]]);
    let tq = quat_mul(
        [ce[0], ce[1], ce[2], ce[3]],
        [-c0[0], -c0[1], -c0[2], c0[3]],
    );
    let t = [2.0 * tq[0], 2.0 * tq[1], 2.0 * tq[2]];
    let ps = mat_vec(&s, p);
    let ns = normal_transform(&s, n);
    (add(mat_vec(&r, ps), t), normalize(mat_vec(&r, ns)))
}

/// A capped-free cylinder along +Y: `rings × segments` vertices with radial normals,
/// triangle indices, and smooth weights over `joints` joints spaced along the axis
/// (K = 4 with zero-weight padding).
impl Rig {
    /// The rig as a skinned mesh over `palette_len` joints (no morph, no lattice).
    pub fn skinned_mesh(&self, palette_len: usize) -> sinew_gpu::MeshDesc<'_> {
        sinew_gpu::MeshDesc {
            positions: &self.positions,
            normals: &self.normals,
            morph: None,
            skin: Some(sinew_gpu::SkinDesc {
                influences: self.k,
                joints: &self.joints,
                weights: &self.weights,
                palette_len,
                cor_centres: None,
            }),
            lattice: None,
            tangents: None,
            warp: None,
        }
    }
}

pub struct Rig {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<u32>,
    pub joints: Vec<u16>,
    pub weights: Vec<f32>,
    pub k: usize,
}

pub fn cylinder(
    rings: usize,
    segments: usize,
    radius: f32,
    length: f32,
    joint_count: usize,
) -> Rig {
    let k = 4;
    let mut r = Rig {
        positions: vec![],
        normals: vec![],
        indices: vec![],
        joints: vec![],
        weights: vec![],
        k,
    };
    for i in 0..rings {
        let y = length * i as f32 / (rings - 1) as f32;
        for s in 0..segments {
            let a = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = Vec3::new(a.cos(), 0.0, a.sin());
            r.positions.push(n * radius + Vec3::Y * y);
            r.normals.push(n);
            // Hat functions around each joint's position along the axis.
            let seg = length / (joint_count - 1).max(1) as f32;
            let mut ws: Vec<(u16, f32)> = (0..joint_count)
                .map(|j| {
                    (
                        j as u16,
                        (1.0 - ((y - seg * j as f32) / seg).abs()).max(0.0),
                    )
                })
                .filter(|(_, w)| *w > 0.0)
                .collect();
            ws.truncate(k);
            let sum: f32 = ws.iter().map(|w| w.1).sum();
            for slot in 0..k {
                match ws.get(slot) {
                    Some(&(j, w)) => {
                        r.joints.push(j);
                        r.weights.push(w / sum);
                    }
                    None => {
                        r.joints.push(0);
                        r.weights.push(0.0);
                    }
                }
            }
        }
    }
    for i in 0..rings - 1 {
        for s in 0..segments {
            let a = (i * segments + s) as u32;
            let b = (i * segments + (s + 1) % segments) as u32;
            let c = a + segments as u32;
            let d = b + segments as u32;
            r.indices.extend([a, c, b, b, c, d]);
        }
    }
    r
}

/// Bounding-box diagonal of points.
pub fn bbox_diag(p: &[V3]) -> f64 {
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for v in p {
        for a in 0..3 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    norm(sub(hi, lo))
}

/// Asserts GPU positions within 1e-5 × bbox diagonal and normals within 1e-3 rad of the reference.
pub fn assert_close(what: &str, gpu_p: &[Vec3], gpu_n: &[Vec3], ref_p: &[V3], ref_n: &[V3]) {
    assert_eq!(gpu_p.len(), ref_p.len(), "{what}: vertex count");
    let tol = 1e-5 * bbox_diag(ref_p).max(1e-9);
    let mut worst_p = 0.0f64;
    let mut worst_n = 0.0f64;
    for i in 0..ref_p.len() {
        let dp = norm(sub(v64(gpu_p[i]), ref_p[i]));
        assert!(
            dp <= tol,
            "{what}: vertex {i} position off by {dp:e} (> {tol:e}): gpu {:?} ref {:?}",
            gpu_p[i],
            ref_p[i]
        );
        let g = normalize(v64(gpu_n[i]));
        let ang = dot(g, ref_n[i]).clamp(-1.0, 1.0).acos();
        assert!(
            ang <= 1e-3,
            "{what}: vertex {i} normal off by {ang:e} rad: gpu {:?} ref {:?}",
            gpu_n[i],
            ref_n[i]
        );
        worst_p = worst_p.max(dp);
        worst_n = worst_n.max(ang);
    }
    eprintln!(
        "{what}: {} vertices, worst position error {worst_p:.3e} (tol {tol:.3e}), worst normal error {worst_n:.3e} rad",
        ref_p.len()
    );
}
