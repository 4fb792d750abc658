//! Meshes and primitives: vertex streams, indices, skinning streams (repaired by the one weight
//! rule of `sinew_deform::skin`) and morph targets.

use glam::{Vec2, Vec3, Vec4};
use gltf::json::accessor::Type;
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;
use sinew_deform::skin::{SkinError, repair_influences};

use super::{Builder, vec3s};
use crate::accessor::{F32, U8, U8N, U16, U16N, U32, Want};
use crate::error::{ErrorKind, GltfError, Result, invalid};
use crate::model::*;

const POSITION: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "POSITION",
};
const NORMAL: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "NORMAL",
};
const TANGENT: Want = Want {
    types: &[Type::Vec4],
    components: &[F32],
    what: "TANGENT",
};
const TEXCOORD: Want = Want {
    types: &[Type::Vec2],
    components: &[F32, U8N, U16N],
    what: "TEXCOORD",
};
const JOINTS: Want = Want {
    types: &[Type::Vec4],
    components: &[U8, U16],
    what: "JOINTS",
};
const WEIGHTS: Want = Want {
    types: &[Type::Vec4],
    components: &[F32, U8N, U16N],
    what: "WEIGHTS",
};
const INDICES: Want = Want {
    types: &[Type::Scalar],
    components: &[U8, U16, U32],
    what: "indices",
};
const DELTA: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "morph target delta",
};

impl Builder<'_> {
    pub(super) fn mesh(&self, mi: usize) -> Result<Mesh> {
        let jm = &self.root.meshes[mi];
        if jm.primitives.is_empty() {
            return Err(invalid("mesh", mi, "has no primitives"));
        }
        let mut primitives = Vec::with_capacity(jm.primitives.len());
        for pi in 0..jm.primitives.len() {
            primitives.push(self.primitive(mi, pi).map_err(|mut e| {
                e.context = format!("mesh {mi} primitive {pi}: {}", e.context);
                e
            })?);
        }
        let targets = primitives[0].targets.len();
        if let Some(p) = primitives.iter().position(|p| p.targets.len() != targets) {
            return Err(invalid(
                "mesh",
                mi,
                format!(
                    "primitive {p} has {} morph targets, primitive 0 has {targets}",
                    primitives[p].targets.len()
                ),
            ));
        }
        let weights = match &jm.weights {
            Some(w) if w.len() == targets => {
                if w.iter().any(|x| !x.is_finite()) {
                    return Err(invalid("mesh", mi, "default weights are not finite"));
                }
                w.clone()
            }
            Some(w) => {
                return Err(invalid(
                    "mesh",
                    mi,
                    format!("{} default weights for {targets} morph targets", w.len()),
                ));
            }
            None => vec![0.0; targets],
        };
        Ok(Mesh {
            name: jm.name.clone().unwrap_or_else(|| format!("mesh{mi}")),
            primitives,
            weights,
        })
    }

    pub(super) fn primitive(&self, mi: usize, pi: usize) -> Result<Primitive> {
        let jp = &self.root.meshes[mi].primitives[pi];
        let mode = match jp.mode {
            Checked::Valid(Mode::Points) => PrimitiveMode::Points,
            Checked::Valid(Mode::Lines) => PrimitiveMode::Lines,
            Checked::Valid(Mode::LineLoop) => PrimitiveMode::LineLoop,
            Checked::Valid(Mode::LineStrip) => PrimitiveMode::LineStrip,
            Checked::Valid(Mode::Triangles) => PrimitiveMode::Triangles,
            Checked::Valid(Mode::TriangleStrip) => PrimitiveMode::TriangleStrip,
            Checked::Valid(Mode::TriangleFan) => PrimitiveMode::TriangleFan,
            Checked::Invalid => return Err(GltfError::new(ErrorKind::Invalid, "", "invalid mode")),
        };
        let mut attributes = Vec::new();
        let mut pos = None;
        let mut nrm = None;
        let mut tan = None;
        let mut uv = None;
        let mut joints: Vec<(u32, usize)> = Vec::new();
        let mut weights: Vec<(u32, usize)> = Vec::new();
        for (sem, acc) in &jp.attributes {
            let acc = acc.value();
            let Checked::Valid(sem) = sem else {
                continue;
            };
            attributes.push(match sem {
                Semantic::Positions => {
                    pos = Some(acc);
                    "POSITION".to_owned()
                }
                Semantic::Normals => {
                    nrm = Some(acc);
                    "NORMAL".to_owned()
                }
                Semantic::Tangents => {
                    tan = Some(acc);
                    "TANGENT".to_owned()
                }
                Semantic::TexCoords(k) => {
                    if *k == 0 {
                        uv = Some(acc);
                    }
                    format!("TEXCOORD_{k}")
                }
                Semantic::Colors(k) => format!("COLOR_{k}"),
                Semantic::Joints(k) => {
                    joints.push((*k, acc));
                    format!("JOINTS_{k}")
                }
                Semantic::Weights(k) => {
                    weights.push((*k, acc));
                    format!("WEIGHTS_{k}")
                }
                Semantic::Extras(s) => format!("_{s}"),
            });
        }
        let Some(pos) = pos else {
            return Err(GltfError::new(
                ErrorKind::Invalid,
                "",
                "no POSITION attribute",
            ));
        };
        let positions = vec3s(&self.f32s(pos, &POSITION)?.values);
        let n = positions.len();
        let same_count = |acc: usize, count: usize, what: &str| -> Result<()> {
            if count != n {
                Err(invalid(
                    "accessor",
                    acc,
                    format!("{what} count {count} differs from POSITION count {n}"),
                ))
            } else {
                Ok(())
            }
        };
        let normals = match nrm {
            Some(a) => {
                let d = self.f32s(a, &NORMAL)?;
                same_count(a, d.count, "NORMAL")?;
                Some(vec3s(&d.values))
            }
            None => None,
        };
        let tangents = match tan {
            Some(a) => {
                let d = self.f32s(a, &TANGENT)?;
                same_count(a, d.count, "TANGENT")?;
                Some(d.values.chunks_exact(4).map(Vec4::from_slice).collect())
            }
            None => None,
        };
        let texcoords = match uv {
            Some(a) => {
                let d = self.f32s(a, &TEXCOORD)?;
                same_count(a, d.count, "TEXCOORD_0")?;
                Some(d.values.chunks_exact(2).map(Vec2::from_slice).collect())
            }
            None => None,
        };
        let indices = match jp.indices {
            Some(a) => {
                let a = a.value();
                let d = self.u32s(a, &INDICES)?;
                self.warn_stride(a, "MESH_PRIMITIVE_INDICES_ACCESSOR_WITH_BYTESTRIDE");
                if let Some(k) = d.values.iter().position(|&i| i as usize >= n) {
                    return Err(invalid(
                        "accessor",
                        a,
                        format!(
                            "index {k} = {} out of range (vertex count {n})",
                            d.values[k]
                        ),
                    ));
                }
                Some(d.values)
            }
            None => None,
        };
        // Skinning streams: sets JOINTS_k / WEIGHTS_k for k = 0..sets, contiguous.
        joints.sort_unstable();
        weights.sort_unstable();
        let sets = joints.len();
        if weights.len() != sets
            || joints
                .iter()
                .zip(&weights)
                .enumerate()
                .any(|(k, (j, w))| j.0 != k as u32 || w.0 != k as u32)
        {
            return Err(GltfError::new(
                ErrorKind::Invalid,
                "",
                "JOINTS_n and WEIGHTS_n sets must pair up and be numbered 0, 1, ...",
            ));
        }
        let k = 4 * sets;
        let mut jv = vec![0u16; n * k];
        let mut wv = vec![0f32; n * k];
        for (s, (&(_, ja), &(_, wa))) in joints.iter().zip(&weights).enumerate() {
            let jd = self.u32s(ja, &JOINTS)?;
            same_count(ja, jd.count, "JOINTS")?;
            let wd = self.f32s(wa, &WEIGHTS)?;
            same_count(wa, wd.count, "WEIGHTS")?;
            for v in 0..n {
                for c in 0..4 {
                    let j = jd.values[v * 4 + c];
                    let w = wd.values[v * 4 + c];
                    jv[v * k + s * 4 + c] = u16::try_from(j).map_err(|_| {
                        invalid(
                            "accessor",
                            ja,
                            format!("vertex {v} joint {j} does not fit in u16"),
                        )
                    })?;
                    wv[v * k + s * 4 + c] = w;
                }
            }
        }
        if k > 0 {
            // The one weight repair (sinew_deform::skin): rescale every vertex to sum to 1,
            // all-zero to joint 0, negative or non-finite weights are errors.
            let _span = tracing::info_span!("skin_weights", mesh = mi, primitive = pi).entered();
            repair_influences(&mut jv, &mut wv, k).map_err(|e| match e {
                SkinError::BadWeight {
                    vertex,
                    slot,
                    weight,
                } => invalid(
                    "accessor",
                    weights[slot / 4].1,
                    format!(
                        "vertex {vertex} has weight {weight} (must be finite and non-negative)"
                    ),
                ),
                e => GltfError::new(ErrorKind::Invalid, "", e.to_string()),
            })?;
        }
        let mut targets = Vec::new();
        for (ti, t) in jp.targets.iter().flatten().enumerate() {
            let delta =
                |a: Option<gltf::json::Index<gltf::json::Accessor>>| -> Result<Option<Vec<Vec3>>> {
                    match a {
                        Some(a) => {
                            let a = a.value();
                            let d = self.f32s(a, &DELTA).map_err(|mut e| {
                                e.context = format!("morph target {ti}: {}", e.context);
                                e
                            })?;
                            same_count(a, d.count, "morph target")?;
                            Ok(Some(vec3s(&d.values)))
                        }
                        None => Ok(None),
                    }
                };
            targets.push(MorphTarget {
                positions: delta(t.positions)?,
                normals: delta(t.normals)?,
                tangents: delta(t.tangents)?,
            });
        }
        Ok(Primitive {
            mode,
            positions,
            normals,
            tangents,
            texcoords,
            indices,
            influences: k,
            joints: jv,
            weights: wv,
            targets,
            attributes,
        })
    }
}
