//! World-space deformation of a model's mesh instances, with the glTF semantics: morph targets
//! first (weighted deltas), then skinning with `global(joint) · inverse_bind` — the skinned mesh
//! node's own transform is ignored — while an unskinned primitive is placed by its node's global
//! transform. The math is `sinew-deform`'s; this module only wires a [`Model`] to it.

use glam::{Affine3A, Mat3, Mat4, Vec3, Vec4};
use sinew_deform::morph::{MorphInput, MorphOutput, MorphTargets, morph};
use sinew_deform::skin::{SkinBinding, SkinInput, SkinMethod, SkinOutput, skin};
use sinew_math::SkinPalette;

use crate::error::{ErrorKind, GltfError, Result};
use crate::model::Model;
use crate::sample::{Pose, globals, sample};

/// A node that instances a mesh, reachable from the default scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Instance {
    /// Node index.
    pub node: usize,
    /// Mesh index.
    pub mesh: usize,
    /// Skin index, when the node is skinned.
    pub skin: Option<usize>,
}

/// Mesh instances of the default scene, in depth-first order from its roots.
pub fn instances(model: &Model) -> Vec<Instance> {
    let mut out = Vec::new();
    let mut stack: Vec<usize> = model.scene_roots.iter().rev().copied().collect();
    while let Some(i) = stack.pop() {
        let n = &model.nodes[i];
        if let Some(mesh) = n.mesh {
            out.push(Instance {
                node: i,
                mesh,
                skin: n.skin,
            });
        }
        stack.extend(n.children.iter().rev().copied());
    }
    out
}

/// One deformed primitive (world space).
#[derive(Debug, Clone, PartialEq)]
pub struct DeformedPrimitive {
    /// Node of the instance.
    pub node: usize,
    /// Mesh index.
    pub mesh: usize,
    /// Primitive index.
    pub primitive: usize,
    /// World-space positions.
    pub positions: Vec<Vec3>,
    /// World-space unit normals.
    pub normals: Option<Vec<Vec3>>,
    /// World-space tangents (w kept).
    pub tangents: Option<Vec<Vec4>>,
}

struct PreparedPrimitive {
    binding: Option<SkinBinding>,
    morph: Option<MorphTargets>,
    /// Morph scratch (same lengths as the primitive's streams).
    m_pos: Vec<Vec3>,
    m_nrm: Option<Vec<Vec3>>,
    m_tan: Option<Vec<Vec4>>,
}

fn err(inst: &Instance, p: usize, message: String) -> GltfError {
    GltfError::new(
        ErrorKind::Invalid,
        format!("node {} mesh {} primitive {p}", inst.node, inst.mesh),
        message,
    )
}

/// Everything needed to deform a model's instances frame after frame without allocating:
/// validated skin bindings and morph targets (built once), palettes, pose and output buffers.
pub struct Deformer<'m> {
    model: &'m Model,
    instances: Vec<Instance>,
    prims: Vec<Vec<PreparedPrimitive>>,
    pose: Pose,
    globals: Vec<Mat4>,
    palettes: Vec<SkinPalette>,
    matrices: Vec<Affine3A>,
    out: Vec<DeformedPrimitive>,
}

impl<'m> Deformer<'m> {
    /// Prepares skin bindings and morph targets for every instance of the default scene.
    ///
    /// # Errors
    /// A skin binding or morph target set the deformers reject (named by node, mesh, primitive).
    pub fn new(model: &'m Model) -> Result<Self> {
        let _span = tracing::info_span!("gltf_prepare", file = %model.name).entered();
        let instances = instances(model);
        let mut prims = Vec::with_capacity(instances.len());
        let mut out = Vec::new();
        for inst in &instances {
            let mesh = &model.meshes[inst.mesh];
            let mut v = Vec::with_capacity(mesh.primitives.len());
            for (pi, p) in mesh.primitives.iter().enumerate() {
                let binding = match inst.skin {
                    Some(s) if p.influences > 0 => Some(
                        SkinBinding::new(
                            p.influences,
                            p.joints.clone(),
                            p.weights.clone(),
                            model.skins[s].joints.len(),
                        )
                        .map_err(|e| err(inst, pi, e.to_string()))?,
                    ),
                    _ => None,
                };
                let morph = p
                    .morph_targets()
                    .map_err(|e| err(inst, pi, e.to_string()))?;
                v.push(PreparedPrimitive {
                    binding,
                    morph,
                    m_pos: p.positions.clone(),
                    m_nrm: p.normals.clone(),
                    m_tan: p.tangents.clone(),
                });
                out.push(DeformedPrimitive {
                    node: inst.node,
                    mesh: inst.mesh,
                    primitive: pi,
                    positions: p.positions.clone(),
                    normals: p.normals.clone(),
                    tangents: p.tangents.clone(),
                });
            }
            prims.push(v);
        }
        Ok(Self {
            model,
            instances,
            prims,
            pose: Pose::rest(model),
            globals: vec![Mat4::IDENTITY; model.nodes.len()],
            palettes: model
                .skins
                .iter()
                .map(|s| SkinPalette::with_len(s.joints.len()))
                .collect(),
            matrices: Vec::with_capacity(
                model
                    .skins
                    .iter()
                    .map(|s| s.joints.len())
                    .max()
                    .unwrap_or(0),
            ),
            out,
        })
    }

    /// The instances this deformer handles.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// Samples `animation` at `time` (or the rest pose for `None`) and deforms every primitive.
    ///
    /// # Errors
    /// A deformer error (cannot happen for a model that prepared successfully, but reported
    /// rather than unwrapped).
    pub fn evaluate(
        &mut self,
        animation: Option<usize>,
        time: f32,
        method: SkinMethod,
    ) -> Result<&[DeformedPrimitive]> {
        match animation {
            Some(a) => sample(self.model, a, time, &mut self.pose),
            None => self.pose.reset(self.model),
        }
        self.deform(method, false)
    }

    /// Deforms every primitive at the bind pose: each skin's palette is the identity (as when
    /// `global(joint) = inverse(IBM)`), so skinned primitives must come out at their bind
    /// positions; unskinned primitives are placed by their rest-pose node globals.
    ///
    /// # Errors
    /// As [`Deformer::evaluate`].
    pub fn evaluate_bind(&mut self, method: SkinMethod) -> Result<&[DeformedPrimitive]> {
        self.pose.reset(self.model);
        self.deform(method, true)
    }

    /// Deforms every primitive for an explicit pose.
    ///
    /// # Errors
    /// As [`Deformer::evaluate`]; also a pose whose size does not match the model.
    pub fn evaluate_pose(
        &mut self,
        pose: &Pose,
        method: SkinMethod,
    ) -> Result<&[DeformedPrimitive]> {
        if pose.translations.len() != self.model.nodes.len() {
            return Err(GltfError::new(
                ErrorKind::Invalid,
                "pose",
                "node count differs from the model",
            ));
        }
        self.pose.clone_from(pose);
        self.deform(method, false)
    }

    fn deform(&mut self, method: SkinMethod, bind: bool) -> Result<&[DeformedPrimitive]> {
        let model = self.model;
        globals(model, &self.pose, &mut self.globals);
        for (s, skin) in model.skins.iter().enumerate() {
            self.matrices.clear();
            for (j, &node) in skin.joints.iter().enumerate() {
                self.matrices.push(if bind {
                    Affine3A::IDENTITY
                } else {
                    Affine3A::from_mat4(self.globals[node] * skin.inverse_bind[j])
                });
            }
            self.palettes[s].set_from_matrices(&self.matrices);
        }
        let mut k = 0;
        for (ii, inst) in self.instances.iter().enumerate() {
            let mesh = &model.meshes[inst.mesh];
            let weights = &self.pose.weights[inst.node];
            let g = self.globals[inst.node];
            let normal_m = Mat3::from_mat4(g).inverse().transpose();
            for (pi, p) in mesh.primitives.iter().enumerate() {
                let pp = &mut self.prims[ii][pi];
                let out = &mut self.out[k];
                k += 1;
                // 1. Morph into scratch (or use the rest streams directly).
                let (pos, nrm, tan): (&[Vec3], Option<&[Vec3]>, Option<&[Vec4]>) = match &pp.morph {
                    Some(t) => {
                        morph(
                            t,
                            weights,
                            &MorphInput {
                                positions: &p.positions,
                                normals: p.normals.as_deref(),
                                tangents: p.tangents.as_deref(),
                            },
                            &mut MorphOutput {
                                positions: &mut pp.m_pos,
                                normals: pp.m_nrm.as_deref_mut(),
                                tangents: pp.m_tan.as_deref_mut(),
                            },
                        )
                        .map_err(|e| err(inst, pi, e.to_string()))?;
                        (&pp.m_pos, pp.m_nrm.as_deref(), pp.m_tan.as_deref())
                    }
                    None => (&p.positions, p.normals.as_deref(), p.tangents.as_deref()),
                };
                // 2. Skin (joint globals · IBM), or place rigidly by the node's global.
                match (&pp.binding, inst.skin) {
                    (Some(b), Some(s)) => {
                        skin(
                            method,
                            b,
                            &self.palettes[s],
                            &SkinInput {
                                positions: pos,
                                normals: nrm,
                                tangents: tan,
                            },
                            &mut SkinOutput {
                                positions: &mut out.positions,
                                normals: out.normals.as_deref_mut(),
                                tangents: out.tangents.as_deref_mut(),
                            },
                        )
                        .map_err(|e| err(inst, pi, e.to_string()))?;
                    }
                    _ => {
                        for (o, v) in out.positions.iter_mut().zip(pos) {
                            *o = g.transform_point3(*v);
                        }
                        if let (Some(on), Some(n)) = (out.normals.as_deref_mut(), nrm) {
                            for (o, v) in on.iter_mut().zip(n) {
                                *o = (normal_m * *v).normalize_or_zero();
                            }
                        }
                        if let (Some(ot), Some(t)) = (out.tangents.as_deref_mut(), tan) {
                            for (o, v) in ot.iter_mut().zip(t) {
                                *o = g
                                    .transform_vector3(v.truncate())
                                    .normalize_or_zero()
                                    .extend(v.w);
                            }
                        }
                    }
                }
            }
        }
        Ok(&self.out)
    }
}
