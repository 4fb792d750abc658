//! Skins (joints, inverse bind matrices) and animations (samplers and channels).

use glam::Mat4;
use gltf::json::accessor::Type;
use gltf::json::validation::Checked;

use super::Builder;
use crate::accessor::{F32, I8N, I16N, U8N, U16N, Want};
use crate::error::{GltfError, Result, invalid};
use crate::model::*;

const IBM: Want = Want {
    types: &[Type::Mat4],
    components: &[F32],
    what: "inverseBindMatrices",
};
const TIMES: Want = Want {
    types: &[Type::Scalar],
    components: &[F32],
    what: "animation input",
};
const OUT_VEC3: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "translation/scale output",
};
const OUT_ROT: Want = Want {
    types: &[Type::Vec4],
    components: &[F32, I8N, U8N, I16N, U16N],
    what: "rotation output",
};
const OUT_WEIGHTS: Want = Want {
    types: &[Type::Scalar],
    components: &[F32, I8N, U8N, I16N, U16N],
    what: "weights output",
};

impl Builder<'_> {
    pub(super) fn skin(&self, si: usize) -> Result<Skin> {
        let js = &self.root.skins[si];
        let n = js.joints.len();
        if n == 0 {
            return Err(invalid("skin", si, "has no joints"));
        }
        if n > u16::MAX as usize {
            return Err(invalid(
                "skin",
                si,
                format!("{n} joints, at most 65535 supported"),
            ));
        }
        let joints: Vec<usize> = js.joints.iter().map(|j| j.value()).collect();
        let mut sorted = joints.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(invalid(
                "skin",
                si,
                format!("node {} is listed twice as a joint", w[0]),
            ));
        }
        if let Some(&j) = joints.iter().find(|&&j| j >= self.root.nodes.len()) {
            return Err(invalid(
                "skin",
                si,
                format!("joint node {j} does not exist"),
            ));
        }
        let (inverse_bind, has) = match js.inverse_bind_matrices {
            Some(a) => {
                let a = a.value();
                let d = self.f32s(a, &IBM)?;
                self.warn_stride(a, "SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE");
                if d.count < n {
                    return Err(invalid(
                        "skin",
                        si,
                        format!(
                            "inverseBindMatrices accessor {a} has {} matrices for {n} joints",
                            d.count
                        ),
                    ));
                }
                let m: Vec<Mat4> = d
                    .values
                    .chunks_exact(16)
                    .take(n)
                    .map(Mat4::from_cols_slice)
                    .collect();
                for (k, ibm) in m.iter().enumerate() {
                    check_ibm(ibm).map_err(|why| {
                        invalid(
                            "skin",
                            si,
                            format!(
                                "inverse bind matrix {k} (accessor {a}) is {why} (ACCESSOR_INVALID_IBM)"
                            ),
                        )
                    })?;
                }
                (m, true)
            }
            None => (vec![Mat4::IDENTITY; n], false),
        };
        Ok(Skin {
            name: js.name.clone().unwrap_or_else(|| format!("skin{si}")),
            joints,
            inverse_bind,
            has_inverse_bind: has,
            skeleton: js.skeleton.map(|s| s.value()),
        })
    }

    /// Skin checks that need the hierarchy: the `skeleton` node must exist and be an ancestor
    /// (or itself) of every joint (else SKIN_SKELETON_INVALID: warned and ignored), and the
    /// joints should share one root (SKIN_NO_COMMON_ROOT: warned; every node is a joint of the
    /// one skeleton here, so skinning does not need it).
    pub(super) fn check_skins(&self, model: &mut Model) -> Result<()> {
        let root_of = |mut i: usize| {
            // Bounded: the hierarchy is a forest (checked), so this ends within its depth.
            while let Some(p) = model.nodes[i].parent {
                i = p;
            }
            i
        };
        let is_ancestor_or_self = |a: usize, mut i: usize| loop {
            if i == a {
                return true;
            }
            match model.nodes[i].parent {
                Some(p) => i = p,
                None => return false,
            }
        };
        let mut ignore = Vec::new();
        for (si, skin) in model.skins.iter().enumerate() {
            let mut roots: Vec<usize> = skin.joints.iter().map(|&j| root_of(j)).collect();
            roots.sort_unstable();
            roots.dedup();
            if roots.len() > 1 {
                self.warn(format!(
                    "skin {si}: joints hang from {} different roots {roots:?} (SKIN_NO_COMMON_ROOT)",
                    roots.len()
                ));
            }
            if let Some(k) = skin.skeleton {
                if k >= model.nodes.len() {
                    return Err(invalid(
                        "skin",
                        si,
                        format!("skeleton node {k} does not exist"),
                    ));
                }
                if let Some(&j) = skin.joints.iter().find(|&&j| !is_ancestor_or_self(k, j)) {
                    self.warn(format!(
                        "skin {si}: skeleton node {k} is not an ancestor of joint node {j} (SKIN_SKELETON_INVALID); skeleton ignored"
                    ));
                    ignore.push(si);
                }
            }
        }
        for si in ignore {
            model.skins[si].skeleton = None;
        }
        Ok(())
    }

    pub(super) fn animation(&self, ai: usize, model: &Model) -> Result<Animation> {
        let ja = &self.root.animations[ai];
        let ctx = |e: GltfError| {
            let mut e = e;
            e.context = if e.context.is_empty() {
                format!("animation {ai}")
            } else {
                format!("animation {ai}: {}", e.context)
            };
            e
        };
        let mut channels = Vec::with_capacity(ja.channels.len());
        for (ci, ch) in ja.channels.iter().enumerate() {
            if self.repairs.channels_without_node.contains(&(ai, ci)) {
                self.warn(format!(
                    "animation {ai}: channel {ci}: target has no node (e.g. KHR_animation_pointer); skipped"
                ));
                continue;
            }
            let si = ch.sampler.value();
            let sampler = ja.samplers.get(si).ok_or_else(|| {
                ctx(invalid(
                    "channel",
                    ci,
                    format!("sampler {si} does not exist"),
                ))
            })?;
            let node = ch.target.node.value();
            if node >= model.nodes.len() {
                return Err(ctx(invalid(
                    "channel",
                    ci,
                    format!("target node {node} does not exist"),
                )));
            }
            let property = match ch.target.path {
                Checked::Valid(gltf::json::animation::Property::Translation) => {
                    Property::Translation
                }
                Checked::Valid(gltf::json::animation::Property::Rotation) => Property::Rotation,
                Checked::Valid(gltf::json::animation::Property::Scale) => Property::Scale,
                Checked::Valid(gltf::json::animation::Property::MorphTargetWeights) => {
                    Property::Weights
                }
                Checked::Invalid => return Err(ctx(invalid("channel", ci, "invalid target path"))),
            };
            let interpolation = match sampler.interpolation {
                Checked::Valid(gltf::json::animation::Interpolation::Step) => Interpolation::Step,
                Checked::Valid(gltf::json::animation::Interpolation::Linear) => {
                    Interpolation::Linear
                }
                Checked::Valid(gltf::json::animation::Interpolation::CubicSpline) => {
                    Interpolation::CubicSpline
                }
                Checked::Invalid => {
                    return Err(ctx(invalid("sampler", si, "invalid interpolation")));
                }
            };
            let input = sampler.input.value();
            let times = self.f32s(input, &TIMES).map_err(&ctx)?.values;
            self.warn_stride(input, "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE");
            // NaN-proof: `!(next > prev)` also catches NaN (read_f32 refuses those already).
            if let Some(k) = times.windows(2).position(|w| !(w[1] > w[0])) {
                return Err(ctx(invalid(
                    "sampler",
                    si,
                    format!(
                        "input accessor {input}: key times not strictly increasing at key {} ({} then {})",
                        k + 1,
                        times[k],
                        times[k + 1]
                    ),
                )));
            }
            if interpolation == Interpolation::CubicSpline && times.len() < 2 {
                return Err(ctx(invalid(
                    "sampler",
                    si,
                    "CUBICSPLINE needs at least 2 keys",
                )));
            }
            let output = sampler.output.value();
            let (want, width) = match property {
                Property::Translation | Property::Scale => (&OUT_VEC3, 3),
                Property::Rotation => (&OUT_ROT, 4),
                Property::Weights => {
                    let targets = model.nodes[node]
                        .mesh
                        .and_then(|m| model.meshes.get(m))
                        .map_or(0, |m| m.weights.len());
                    if targets == 0 {
                        return Err(ctx(invalid(
                            "channel",
                            ci,
                            format!("animates weights of node {node}, which has no morph targets"),
                        )));
                    }
                    (&OUT_WEIGHTS, targets)
                }
            };
            let d = self.f32s(output, want).map_err(&ctx)?;
            self.warn_stride(output, "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE");
            let parts = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            let expect = times.len() * parts * width;
            if d.values.len() != expect {
                return Err(ctx(invalid(
                    "sampler",
                    si,
                    format!(
                        "output accessor {output} has {} values, expected {} keys x {parts} x {width} = {expect}",
                        d.values.len(),
                        times.len()
                    ),
                )));
            }
            let mut values = d.values;
            if property == Property::Rotation {
                let mut non_unit = None;
                for (k, q) in values.chunks_exact_mut(4).enumerate() {
                    let is_tangent = parts == 3 && k % 3 != 1;
                    let len2: f32 = q.iter().map(|x| x * x).sum();
                    if !is_tangent {
                        if non_unit.is_none() && !((len2.sqrt() - 1.0).abs() <= 1e-3) {
                            non_unit = Some((k / parts, len2.sqrt()));
                        }
                        if !(len2 >= 1e-12) {
                            return Err(ctx(invalid(
                                "sampler",
                                si,
                                format!("rotation key {} is a zero quaternion", k / parts),
                            )));
                        }
                        let inv = len2.sqrt().recip();
                        q.iter_mut().for_each(|x| *x *= inv);
                    }
                }
                let normalized = self.root.accessors[output].normalized;
                if let Some((k, len)) = non_unit
                    && !normalized
                {
                    self.warn(format!(
                        "animation {ai}: sampler {si}: rotation key {k} has length {len} (ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION); keys normalised"
                    ));
                }
            }
            channels.push(Channel {
                node,
                property,
                interpolation,
                sampler: si,
                times,
                values,
                width,
            });
        }
        let start = channels
            .iter()
            .filter_map(|c| c.times.first())
            .copied()
            .fold(f32::INFINITY, f32::min);
        let end = channels
            .iter()
            .filter_map(|c| c.times.last())
            .copied()
            .fold(f32::NEG_INFINITY, f32::max);
        let (start, end) = if channels.is_empty() {
            (0.0, 0.0)
        } else {
            (start, end)
        };
        Ok(Animation {
            name: ja.name.clone().unwrap_or_else(|| format!("animation{ai}")),
            channels,
            start,
            end,
        })
    }
}

/// Why an inverse bind matrix cannot be one: not affine (last row not `0 0 0 1`), singular, or
/// so close to singular that its inverse (the bind pose) is meaningless.
fn check_ibm(m: &Mat4) -> std::result::Result<(), &'static str> {
    let row = m.row(3);
    let scale =
        m.x_axis.truncate().length() + m.y_axis.truncate().length() + m.z_axis.truncate().length();
    let tol = 1e-3 * scale.max(1.0);
    if !((row - glam::Vec4::W).abs().max_element() <= tol) {
        return Err("not affine (its last row is not 0 0 0 1)");
    }
    let s = scale / 3.0;
    let det = glam::Mat3::from_mat4(*m).determinant();
    // Relative to the size of the matrix: a uniform scale s has determinant s^3.
    if !(det.abs() > 1e-6 * s * s * s) || !(s > 0.0) {
        return Err("singular (determinant 0)");
    }
    Ok(())
}
