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
            if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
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
                for (k, q) in values.chunks_exact_mut(4).enumerate() {
                    let is_tangent = parts == 3 && k % 3 != 1;
                    let len2: f32 = q.iter().map(|x| x * x).sum();
                    if !is_tangent {
                        if len2 < 1e-12 {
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
