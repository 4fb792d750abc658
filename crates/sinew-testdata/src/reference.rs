//! A straightforward f64 reference of glTF evaluation, written for the tests and sharing no
//! code with the crate: data comes from the `gltf` crate's readers, matrices are `[[f64; 4]; 4]`
//! (column-major: `m[col][row]`), sampling follows the spec text.

// Test-only: the functions are named after the spec steps they compute, documented above.
#![allow(missing_docs)]

use gltf::animation::util::ReadOutputs;
use gltf::animation::{Interpolation, Property};

pub type M4 = [[f64; 4]; 4];

pub const ID: M4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

pub fn mul(a: &M4, b: &M4) -> M4 {
    let mut r = [[0.0; 4]; 4];
    for c in 0..4 {
        for row in 0..4 {
            r[c][row] = (0..4).map(|k| a[k][row] * b[c][k]).sum();
        }
    }
    r
}

pub fn point(m: &M4, p: [f64; 3]) -> [f64; 3] {
    let mut r = [0.0; 3];
    for row in 0..3 {
        r[row] = m[0][row] * p[0] + m[1][row] * p[1] + m[2][row] * p[2] + m[3][row];
    }
    r
}

pub fn trs(t: [f64; 3], q: [f64; 4], s: [f64; 3]) -> M4 {
    let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
    let [x, y, z, w] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + z * w),
            2.0 * (x * z - y * w),
        ],
        [
            2.0 * (x * y - z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + x * w),
        ],
        [
            2.0 * (x * z + y * w),
            2.0 * (y * z - x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    let mut m = ID;
    for c in 0..3 {
        for row in 0..3 {
            m[c][row] = r[c][row] * s[c];
        }
    }
    m[3] = [t[0], t[1], t[2], 1.0];
    m
}

/// Per-node local TRS (f64) plus morph weights, as the reference pose.
#[derive(Clone)]
pub struct RefPose {
    pub t: Vec<[f64; 3]>,
    pub r: Vec<[f64; 4]>,
    pub s: Vec<[f64; 3]>,
    pub matrix: Vec<Option<M4>>,
    pub weights: Vec<Vec<f64>>,
}

fn f(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

pub fn rest(doc: &gltf::Document) -> RefPose {
    let mut p = RefPose {
        t: vec![],
        r: vec![],
        s: vec![],
        matrix: vec![],
        weights: vec![],
    };
    for n in doc.nodes() {
        let (t, r, s) = n.transform().decomposed();
        p.t.push([t[0] as f64, t[1] as f64, t[2] as f64]);
        p.r.push([r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64]);
        p.s.push([s[0] as f64, s[1] as f64, s[2] as f64]);
        p.matrix.push(match n.transform() {
            gltf::scene::Transform::Matrix { matrix } => Some(matrix.map(|c| c.map(|x| x as f64))),
            _ => None,
        });
        let w = n
            .weights()
            .map(f)
            .or_else(|| n.mesh().and_then(|m| m.weights().map(f)));
        let targets = n.mesh().map_or(0, |m| {
            m.primitives()
                .next()
                .map_or(0, |p| p.morph_targets().count())
        });
        p.weights.push(w.unwrap_or_else(|| vec![0.0; targets]));
    }
    p
}

fn lerp(a: &[f64], b: &[f64], s: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
}

fn slerp(a: &[f64], b: &[f64], s: f64) -> Vec<f64> {
    let mut d: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let b: Vec<f64> = if d < 0.0 {
        d = -d;
        b.iter().map(|x| -x).collect()
    } else {
        b.to_vec()
    };
    if d > 0.999_999 {
        return lerp(a, &b, s);
    }
    let th = d.acos();
    let (wa, wb) = (((1.0 - s) * th).sin() / th.sin(), (s * th).sin() / th.sin());
    a.iter().zip(&b).map(|(x, y)| wa * x + wb * y).collect()
}

/// The spec's cubic Hermite spline between keys `k` and `k + 1` (`keys[k]` = in-tangent,
/// value, out-tangent), at fraction `s` of an interval `td` seconds long.
fn hermite(keys: &[[Vec<f64>; 3]], k: usize, s: f64, td: f64) -> Vec<f64> {
    let (vk, bk) = (&keys[k][1], &keys[k][2]);
    let (vk1, ak1) = (&keys[k + 1][1], &keys[k + 1][0]);
    let (s2, s3) = (s * s, s * s * s);
    (0..vk.len())
        .map(|i| {
            (2.0 * s3 - 3.0 * s2 + 1.0) * vk[i]
                + (s3 - 2.0 * s2 + s) * td * bk[i]
                + (-2.0 * s3 + 3.0 * s2) * vk1[i]
                + (s3 - s2) * td * ak1[i]
        })
        .collect()
}

fn normalized(v: Vec<f64>) -> Vec<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

/// Samples animation `ai` at `t` on top of the rest pose (STEP, LINEAR with slerp for
/// rotations, CUBICSPLINE Hermite with the result normalised for rotations, as the spec says;
/// values clamp to the first and last key outside the key range).
pub fn sample(doc: &gltf::Document, buffers: &[gltf::buffer::Data], ai: usize, t: f64) -> RefPose {
    let mut p = rest(doc);
    let anim = doc.animations().nth(ai).expect("animation");
    for ch in anim.channels() {
        let r = ch.reader(|b| Some(&buffers[b.index()]));
        let times: Vec<f64> = r.read_inputs().unwrap().map(f64::from).collect();
        let node = ch.target().node().index();
        let vals: Vec<Vec<f64>> = match r.read_outputs().unwrap() {
            ReadOutputs::Translations(it) | ReadOutputs::Scales(it) => it.map(|v| f(&v)).collect(),
            // Quantised (or slightly off) keys are normalised before interpolating, as the
            // spec requires unit quaternions; cubic tangents are not unit and stay as they are.
            ReadOutputs::Rotations(it) => it
                .into_f32()
                .map(|v| {
                    let v = f(&v);
                    if ch.sampler().interpolation() == Interpolation::CubicSpline {
                        v
                    } else {
                        normalized(v)
                    }
                })
                .collect(),
            ReadOutputs::MorphTargetWeights(it) => {
                let w: Vec<f64> = it.into_f32().map(f64::from).collect();
                let n = p.weights[node].len();
                w.chunks(n).map(|c| c.to_vec()).collect()
            }
        };
        let interp = ch.sampler().interpolation();
        let rotation = ch.target().property() == Property::Rotation;
        // Per key: [in-tangent, value, out-tangent] (the value alone for STEP and LINEAR).
        let keys: Vec<[Vec<f64>; 3]> = if interp == Interpolation::CubicSpline {
            vals.chunks(3)
                .map(|c| [c[0].clone(), c[1].clone(), c[2].clone()])
                .collect()
        } else {
            vals.into_iter()
                .map(|v| [Vec::new(), v, Vec::new()])
                .collect()
        };
        let n = times.len();
        let v = if t <= times[0] {
            keys[0][1].clone()
        } else if t >= times[n - 1] {
            keys[n - 1][1].clone()
        } else {
            let k = (0..n - 1).rev().find(|&k| times[k] <= t).unwrap();
            let td = times[k + 1] - times[k];
            let s = (t - times[k]) / td;
            match interp {
                Interpolation::Step => keys[k][1].clone(),
                Interpolation::Linear if rotation => slerp(&keys[k][1], &keys[k + 1][1], s),
                Interpolation::Linear => lerp(&keys[k][1], &keys[k + 1][1], s),
                Interpolation::CubicSpline if rotation => normalized(hermite(&keys, k, s, td)),
                Interpolation::CubicSpline => hermite(&keys, k, s, td),
            }
        };
        match ch.target().property() {
            Property::Translation => p.t[node] = [v[0], v[1], v[2]],
            Property::Scale => p.s[node] = [v[0], v[1], v[2]],
            Property::Rotation => {
                p.r[node] = [v[0], v[1], v[2], v[3]];
                p.matrix[node] = None;
            }
            Property::MorphTargetWeights => p.weights[node] = v,
        }
        if ch.target().property() != Property::MorphTargetWeights {
            p.matrix[node] = None;
        }
    }
    p
}

/// Global matrix of every node.
pub fn globals(doc: &gltf::Document, p: &RefPose) -> Vec<M4> {
    let mut g = vec![ID; doc.nodes().count()];
    fn walk(n: gltf::Node, parent: &M4, p: &RefPose, g: &mut Vec<M4>) {
        let i = n.index();
        let local = p.matrix[i].unwrap_or_else(|| trs(p.t[i], p.r[i], p.s[i]));
        g[i] = mul(parent, &local);
        let gi = g[i];
        for c in n.children() {
            walk(c, &gi, p, g);
        }
    }
    let mut is_child = vec![false; g.len()];
    for n in doc.nodes() {
        for c in n.children() {
            is_child[c.index()] = true;
        }
    }
    for n in doc.nodes() {
        if !is_child[n.index()] {
            walk(n, &ID, p, &mut g);
        }
    }
    g
}

/// World-space positions of (node, primitive) under the reference pose: morph deltas, then
/// skinning `Σ w_i · G(joint_i) · IBM_i · v` (weights renormalised), or the node's global.
pub fn positions(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    pose: &RefPose,
    node: usize,
    prim: usize,
) -> Vec<[f64; 3]> {
    let g = globals(doc, pose);
    let n = doc.nodes().nth(node).unwrap();
    let p = n.mesh().unwrap().primitives().nth(prim).unwrap();
    let r = p.reader(|b| Some(&buffers[b.index()]));
    let mut pos: Vec<[f64; 3]> = r
        .read_positions()
        .unwrap()
        .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    for (ti, (tp, _, _)) in r.read_morph_targets().enumerate() {
        if let Some(tp) = tp {
            let w = pose.weights[node][ti];
            for (v, d) in pos.iter_mut().zip(tp) {
                for c in 0..3 {
                    v[c] += w * d[c] as f64;
                }
            }
        }
    }
    match (n.skin(), r.read_joints(0)) {
        (Some(skin), Some(joints)) => {
            let sr = skin.reader(|b| Some(&buffers[b.index()]));
            let ibm: Vec<M4> = match sr.read_inverse_bind_matrices() {
                Some(it) => it.map(|m| m.map(|c| c.map(|x| x as f64))).collect(),
                None => vec![ID; skin.joints().count()],
            };
            let jn: Vec<usize> = skin.joints().map(|j| j.index()).collect();
            let pal: Vec<M4> = jn.iter().zip(&ibm).map(|(&j, b)| mul(&g[j], b)).collect();
            let weights: Vec<[f32; 4]> = r.read_weights(0).unwrap().into_f32().collect();
            joints
                .into_u16()
                .zip(weights)
                .zip(&pos)
                .map(|((j, w), v)| {
                    let sum: f64 = w.iter().map(|&x| x as f64).sum();
                    let mut o = [0.0; 3];
                    for k in 0..4 {
                        if w[k] > 0.0 {
                            let q = point(&pal[j[k] as usize], *v);
                            for c in 0..3 {
                                o[c] += w[k] as f64 / sum * q[c];
                            }
                        }
                    }
                    o
                })
                .collect()
        }
        _ => pos.iter().map(|v| point(&g[node], *v)).collect(),
    }
}
