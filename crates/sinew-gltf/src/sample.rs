//! **Deprecated, for removal; hidden from the docs.** A second evaluation path that must not
//! grow users: characters are sampled, posed and deformed by `sinew-character`
//! (`CharacterModel::from_gltf`, `CharacterInstance`), glTF clips by `sinew_anim` through
//! [`crate::anim::to_anim`]. It stays only until its last users — the viewer
//! (`crates/sinew-viewer/src/model.rs`) and `sinew weights` (`crates/sinew-cli/src/weights.rs`)
//! — move there; then this file is deleted. Tests compare with an f64 reference of their own.
//!
//! Evaluating a model's animations: sampling channels (STEP, LINEAR with slerp, CUBICSPLINE
//! Hermite as the glTF spec defines it) into a per-node pose, and node globals from a pose.
//! Allocation-free once the [`Pose`] is built.

use glam::{Mat4, Quat, Vec3};

use crate::model::{Channel, Interpolation, Model, Property};

/// Local transforms (and morph weights) of every node of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Local translation per node.
    pub translations: Vec<Vec3>,
    /// Local rotation per node.
    pub rotations: Vec<Quat>,
    /// Local scale per node.
    pub scales: Vec<Vec3>,
    /// Morph weights per node (empty for nodes without a morphed mesh).
    pub weights: Vec<Vec<f32>>,
}

impl Pose {
    /// The model's rest pose (node TRS, node weights or the mesh's default weights).
    pub fn rest(model: &Model) -> Self {
        let mut p = Self {
            translations: model.nodes.iter().map(|n| n.translation).collect(),
            rotations: model.nodes.iter().map(|n| n.rotation).collect(),
            scales: model.nodes.iter().map(|n| n.scale).collect(),
            weights: vec![Vec::new(); model.nodes.len()],
        };
        p.reset(model);
        p
    }

    /// Resets to the rest pose without allocating (after the first call).
    pub fn reset(&mut self, model: &Model) {
        for (i, n) in model.nodes.iter().enumerate() {
            self.translations[i] = n.translation;
            self.rotations[i] = n.rotation;
            self.scales[i] = n.scale;
            let w = &mut self.weights[i];
            w.clear();
            if let Some(nw) = &n.weights {
                w.extend_from_slice(nw);
            } else if let Some(m) = n.mesh.and_then(|m| model.meshes.get(m)) {
                w.extend_from_slice(&m.weights);
            }
        }
    }
}

/// Index `k` of the key interval `[times[k], times[k+1])` holding `t`, and the fraction in it.
/// Before the first key: `(0, 0)`; at or after the last: `(last, 0)`.
fn locate(times: &[f32], t: f32) -> (usize, f32) {
    let n = times.len();
    if n == 0 || t <= times[0] {
        return (0, 0.0);
    }
    if t >= times[n - 1] {
        return (n - 1, 0.0);
    }
    let k = times.partition_point(|&x| x <= t) - 1;
    let s = (t - times[k]) / (times[k + 1] - times[k]);
    (k, s)
}

/// glTF's slerp: shortest arc, linear fallback for nearly equal quaternions.
pub fn slerp(a: Quat, b: Quat, s: f32) -> Quat {
    let mut d = a.dot(b);
    let b = if d < 0.0 {
        d = -d;
        -b
    } else {
        b
    };
    if d > 0.9995 {
        return a.lerp(b, s).normalize();
    }
    let th = d.acos();
    let st = th.sin();
    (a * ((1.0 - s) * th).sin() / st + b * (s * th).sin() / st).normalize()
}

/// Samples one channel at time `t` into `out` (`channel.width` values).
pub fn sample_channel(c: &Channel, t: f32, out: &mut [f32]) {
    let w = c.width;
    let (k, s) = locate(&c.times, t);
    let last = c.times.len() - 1;
    match c.interpolation {
        Interpolation::Step => out.copy_from_slice(&c.values[k * w..k * w + w]),
        Interpolation::Linear => {
            if s == 0.0 || k == last {
                out.copy_from_slice(&c.values[k * w..k * w + w]);
            } else if c.property == Property::Rotation {
                let a = Quat::from_slice(&c.values[k * 4..k * 4 + 4]);
                let b = Quat::from_slice(&c.values[k * 4 + 4..k * 4 + 8]);
                slerp(a, b, s).write_to_slice(out);
            } else {
                let (a, b) = (
                    &c.values[k * w..k * w + w],
                    &c.values[(k + 1) * w..(k + 2) * w],
                );
                for i in 0..w {
                    out[i] = a[i] + (b[i] - a[i]) * s;
                }
            }
        }
        Interpolation::CubicSpline => {
            // Per key: in-tangent a, value v, out-tangent b (each `w` values).
            let v = |key: usize, part: usize, i: usize| c.values[(key * 3 + part) * w + i];
            if s == 0.0 || k == last {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = v(k, 1, i);
                }
            } else {
                let td = c.times[k + 1] - c.times[k];
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                for (i, o) in out.iter_mut().enumerate() {
                    *o = h00 * v(k, 1, i)
                        + h10 * td * v(k, 2, i)
                        + h01 * v(k + 1, 1, i)
                        + h11 * td * v(k + 1, 0, i);
                }
            }
            if c.property == Property::Rotation {
                let q = Quat::from_slice(out).normalize();
                q.write_to_slice(out);
            }
        }
    }
}

/// Samples animation `anim` of `model` at time `t` (glTF timeline seconds; clamped to the keys
/// of each channel) on top of the rest pose.
pub fn sample(model: &Model, anim: usize, t: f32, pose: &mut Pose) {
    pose.reset(model);
    let Some(a) = model.animations.get(anim) else {
        return;
    };
    let mut buf = [0f32; 4];
    for c in &a.channels {
        let n = c.node;
        match c.property {
            Property::Translation => {
                sample_channel(c, t, &mut buf[..3]);
                pose.translations[n] = Vec3::from_slice(&buf[..3]);
            }
            Property::Scale => {
                sample_channel(c, t, &mut buf[..3]);
                pose.scales[n] = Vec3::from_slice(&buf[..3]);
            }
            Property::Rotation => {
                sample_channel(c, t, &mut buf);
                pose.rotations[n] = Quat::from_slice(&buf);
            }
            Property::Weights => {
                let w = &mut pose.weights[n];
                if w.len() == c.width {
                    sample_channel(c, t, w);
                }
            }
        }
    }
}

/// Local matrix of node `i` in `pose` (the node's matrix when it has one and is not animated).
pub fn local_matrix(model: &Model, pose: &Pose, i: usize) -> Mat4 {
    match model.nodes[i].matrix {
        Some(m) if !model.nodes[i].animated => m,
        _ => Mat4::from_scale_rotation_translation(
            pose.scales[i],
            pose.rotations[i],
            pose.translations[i],
        ),
    }
}

/// Global (model-space) matrix of every node; `out.len()` must equal the node count.
pub fn globals(model: &Model, pose: &Pose, out: &mut [Mat4]) {
    for &i in &model.order {
        let local = local_matrix(model, pose, i);
        out[i] = match model.nodes[i].parent {
            Some(p) => out[p] * local,
            None => local,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_clamps_and_finds() {
        let t = [0.0, 1.0, 3.0];
        assert_eq!(locate(&t, -1.0), (0, 0.0));
        assert_eq!(locate(&t, 0.5), (0, 0.5));
        assert_eq!(locate(&t, 1.0), (1, 0.0));
        assert_eq!(locate(&t, 2.0), (1, 0.5));
        assert_eq!(locate(&t, 9.0), (2, 0.0));
    }

    #[test]
    fn slerp_takes_the_short_way() {
        let a = Quat::IDENTITY;
        let b = -Quat::from_rotation_z(1.0);
        let m = slerp(a, b, 0.5);
        assert!(m.angle_between(Quat::from_rotation_z(0.5)) < 1e-5);
    }
}
