//! A glTF model deformed on the GPU: every triangle primitive of every mesh node is one
//! instance of a single [`DeformBatch`] (one dispatch per stage for the whole model), its
//! palette computed each frame from the sampled pose (`sinew_gltf::sample`), drawn straight
//! from the batch output.
//!
//! This file is shared by the viewer and by `sinew render` (the CLI includes it by path).

use std::path::Path;

use anyhow::Context as _;
use glam::{Affine3A, Mat4, Vec3};
use sinew_deform::lattice::{Lattice, LatticeBasis, LatticeBinding};
use sinew_deform::skin::SkinMethod;
use sinew_gltf::sample::{self, Pose};
use sinew_gltf::{Model, PrimitiveMode};
use sinew_gpu::{
    DeformBatch, Deformers, DrawMesh, GpuContext, LatticeBindMode, LatticeDesc, LineVertex,
    MeshDesc, MorphDesc, SkinDesc,
};
use sinew_math::SkinPalette;

/// Per morph target, one delta per vertex.
type Targets = Vec<Vec<Vec3>>;

/// One drawn primitive.
pub struct Part {
    /// Node that instances the mesh.
    pub node: usize,
    /// Mesh index.
    pub mesh: usize,
    /// Primitive index within the mesh.
    pub primitive: usize,
    /// Skin of the node, when skinned.
    pub skin: Option<usize>,
    /// Instance index in the batch.
    pub instance: usize,
    /// Rest normals used (the file's, or computed smooth normals when it has none).
    pub normals: Vec<Vec3>,
    /// Triangle indices (the file's, or 0..n).
    pub indices: Vec<u32>,
    /// Where the part sits in model space at the rest pose, i.e. the space the cage is
    /// bound in: identity for skinned parts, the node's rest global otherwise. The lattice
    /// stage works on the part's own coordinates: its lattice is the cage placed by
    /// `bind⁻¹`, and displacements are uploaded as `bind⁻¹ · d`.
    pub bind: Mat4,
    index_buffer: sinew_gpu::wgpu::Buffer,
}

/// A lattice cage around a model: control points (rest + displacement), flat index
/// `i + rx·(j + ry·k)`, edited by the viewer and applied by the batch's lattice stage.
pub struct Cage {
    /// Control points per axis.
    pub res: [usize; 3],
    /// Box corner (min).
    pub lo: Vec3,
    /// Box corner (max).
    pub hi: Vec3,
    /// Rest control points.
    pub rest: Vec<Vec3>,
    /// Displacements (current − rest).
    pub disp: Vec<Vec3>,
}

impl Cage {
    /// A cage padded by 5% around `lo..hi`.
    pub fn around(lo: Vec3, hi: Vec3, res: [usize; 3]) -> Self {
        let pad = (hi - lo) * 0.05 + Vec3::splat(1e-3);
        let (lo, hi) = (lo - pad, hi + pad);
        let mut rest = Vec::new();
        for k in 0..res[2] {
            for j in 0..res[1] {
                for i in 0..res[0] {
                    let f = Vec3::new(
                        i as f32 / (res[0] - 1) as f32,
                        j as f32 / (res[1] - 1) as f32,
                        k as f32 / (res[2] - 1) as f32,
                    );
                    rest.push(lo + (hi - lo) * f);
                }
            }
        }
        let n = rest.len();
        Self {
            res,
            lo,
            hi,
            rest,
            disp: vec![Vec3::ZERO; n],
        }
    }

    /// Flat index of control point `(i, j, k)`.
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.res[0] * (j + self.res[1] * k)
    }

    /// Current control point `c`.
    pub fn point(&self, c: usize) -> Vec3 {
        self.rest[c] + self.disp[c]
    }

    /// Cage edges as a line list.
    pub fn lines(&self, color: [f32; 4], out: &mut Vec<LineVertex>) {
        for k in 0..self.res[2] {
            for j in 0..self.res[1] {
                for i in 0..self.res[0] {
                    let a = self.index(i, j, k);
                    for (di, dj, dk) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                        let (ni, nj, nk) = (i + di, j + dj, k + dk);
                        if ni < self.res[0] && nj < self.res[1] && nk < self.res[2] {
                            out.push(LineVertex {
                                position: self.point(a).to_array(),
                                color,
                            });
                            out.push(LineVertex {
                                position: self.point(self.index(ni, nj, nk)).to_array(),
                                color,
                            });
                        }
                    }
                }
            }
        }
    }
}

/// The CPU path of one part: sinew-deform's validated bindings, built once.
struct CpuPart {
    skin: Option<sinew_deform::skin::SkinBinding>,
    morph: Option<sinew_deform::morph::MorphTargets>,
    lattice: sinew_deform::lattice::LatticeBinding,
    a: Vec<Vec3>,
    an: Vec<Vec3>,
    b: Vec<Vec3>,
    bn: Vec<Vec3>,
}

/// A loaded model, its GPU batch and its current pose.
pub struct GpuModel {
    /// The imported glTF.
    pub model: Model,
    /// Drawn primitives.
    pub parts: Vec<Part>,
    /// The deformer batch (output = vertex buffer).
    pub batch: DeformBatch,
    pose: Pose,
    globals: Vec<Mat4>,
    palettes: Vec<SkinPalette>,
    skin_matrices: Vec<Affine3A>,
    method: SkinMethod,
    /// The lattice cage applied after skinning (identity until its points move).
    pub cage: Cage,
    bounds: (Vec3, Vec3),
    cpu: Option<(Vec<CpuPart>, sinew_deform::lattice::Lattice)>,
}

/// Smooth per-vertex normals from triangles (area weighted), +Y where undefined.
pub fn smooth_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
        let f = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
        n[a] += f;
        n[b] += f;
        n[c] += f;
    }
    n.iter()
        .map(|v| v.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

impl GpuModel {
    /// Loads a `.gltf`/`.glb` and uploads it.
    ///
    /// # Errors
    /// Import errors (naming the file), a model without triangle meshes, or GPU input errors.
    pub fn load(ctx: &GpuContext, deformers: &Deformers, path: &Path) -> anyhow::Result<Self> {
        let model =
            sinew_gltf::load(path).with_context(|| format!("loading {}", path.display()))?;
        Self::new(ctx, deformers, model)
    }

    /// Uploads an imported model.
    ///
    /// # Errors
    /// A model without triangle meshes, or GPU input errors naming the mesh.
    pub fn new(ctx: &GpuContext, deformers: &Deformers, model: Model) -> anyhow::Result<Self> {
        let _span = tracing::info_span!("gpu_model", model = %model.name).entered();
        let mut parts = Vec::new();
        let mut rest_globals = vec![Mat4::IDENTITY; model.nodes.len()];
        sample::globals(&model, &Pose::rest(&model), &mut rest_globals);
        for (ni, node) in model.nodes.iter().enumerate() {
            let Some(mi) = node.mesh else { continue };
            for (pi, prim) in model.meshes[mi].primitives.iter().enumerate() {
                if prim.mode != PrimitiveMode::Triangles {
                    tracing::warn!(model = %model.name, mesh = mi, primitive = pi, mode = ?prim.mode, "only triangle lists are drawn; primitive skipped");
                    continue;
                }
                let indices = prim
                    .indices
                    .clone()
                    .unwrap_or_else(|| (0..prim.vertex_count() as u32).collect());
                let normals = prim
                    .normals
                    .clone()
                    .unwrap_or_else(|| smooth_normals(&prim.positions, &indices));
                let skin = node.skin.filter(|_| prim.influences > 0);
                parts.push(Part {
                    node: ni,
                    mesh: mi,
                    primitive: pi,
                    skin,
                    instance: parts.len(),
                    bind: if skin.is_some() {
                        Mat4::IDENTITY
                    } else {
                        rest_globals[ni]
                    },
                    normals,
                    index_buffer: sinew_gpu::index_buffer(ctx, &indices),
                    indices,
                });
            }
        }
        anyhow::ensure!(
            !parts.is_empty(),
            "{}: no triangle meshes to draw",
            model.name
        );
        let bounds = rest_bounds(&model, &parts);
        let cage = Cage::around(bounds.0, bounds.1, [3, 3, 3]);
        // Per part, the cage in the part's own coordinates and the CPU binding of its rest
        // positions (the GPU evaluates the lattice at exactly those box coordinates).
        let cage_box = Lattice::from_bounds(cage.lo, cage.hi, cage.res, LatticeBasis::Bernstein)?;
        let lattice: Vec<(Lattice, LatticeBinding)> = parts
            .iter()
            .map(|p| {
                let positions = &model.meshes[p.mesh].primitives[p.primitive].positions;
                let placement = Affine3A::from_mat4(p.bind.inverse()) * cage_box.placement();
                let lat = Lattice::new(placement, cage.res, LatticeBasis::Bernstein).with_context(
                    || {
                        format!(
                            "{}: cage of mesh {} primitive {}",
                            model.name, p.mesh, p.primitive
                        )
                    },
                )?;
                let binding = LatticeBinding::bind(&lat, positions)?;
                anyhow::Ok((lat, binding))
            })
            .collect::<Result<_, _>>()?;
        let morph_deltas: Vec<(Targets, Targets)> = parts
            .iter()
            .map(|p| {
                let prim = &model.meshes[p.mesh].primitives[p.primitive];
                let n = prim.vertex_count();
                let pos = prim
                    .targets
                    .iter()
                    .map(|t| t.positions.clone().unwrap_or_else(|| vec![Vec3::ZERO; n]))
                    .collect();
                let nrm = prim
                    .targets
                    .iter()
                    .map(|t| t.normals.clone().unwrap_or_else(|| vec![Vec3::ZERO; n]))
                    .collect();
                (pos, nrm)
            })
            .collect();
        let descs: Vec<MeshDesc<'_>> = parts
            .iter()
            .zip(&morph_deltas)
            .zip(&lattice)
            .map(|((p, (dp, dn)), (lat, binding))| {
                let prim = &model.meshes[p.mesh].primitives[p.primitive];
                MeshDesc {
                    positions: &prim.positions,
                    normals: &p.normals,
                    morph: (!dp.is_empty()).then_some(MorphDesc {
                        position_deltas: dp,
                        normal_deltas: Some(dn),
                    }),
                    skin: p.skin.map(|s| SkinDesc {
                        influences: prim.influences,
                        joints: &prim.joints,
                        weights: &prim.weights,
                        palette_len: model.skins[s].joints.len(),
                    }),
                    lattice: Some(LatticeDesc {
                        lattice: lat,
                        bind: LatticeBindMode::Cpu(binding),
                    }),
                }
            })
            .collect();
        let batch = DeformBatch::new(ctx, deformers, &descs)
            .with_context(|| format!("{}: GPU upload", model.name))?;
        let palettes = model
            .skins
            .iter()
            .map(|s| SkinPalette::with_len(s.joints.len()))
            .collect();
        let mut me = Self {
            pose: Pose::rest(&model),
            globals: vec![Mat4::IDENTITY; model.nodes.len()],
            palettes,
            skin_matrices: Vec::new(),
            parts,
            batch,
            model,
            method: SkinMethod::Lbs,
            cage,
            bounds,
            cpu: None,
        };
        me.set_pose(None, 0.0)?;
        Ok(me)
    }

    /// Index of the clip named `name` (or given as a number); `None` → the first clip, if any.
    ///
    /// # Errors
    /// When no clip has that name; the message lists the clips.
    pub fn clip_index(&self, name: Option<&str>) -> anyhow::Result<Option<usize>> {
        let anims = &self.model.animations;
        let Some(name) = name else {
            return Ok((!anims.is_empty()).then_some(0));
        };
        if let Some(i) = anims.iter().position(|a| a.name == name) {
            return Ok(Some(i));
        }
        if let Ok(i) = name.parse::<usize>()
            && i < anims.len()
        {
            return Ok(Some(i));
        }
        let names: Vec<&str> = anims.iter().map(|a| a.name.as_str()).collect();
        anyhow::bail!("{}: no clip {name:?}; clips are {names:?}", self.model.name)
    }

    /// Samples `clip` at `t` (rest pose for `None`) and stores palettes and morph weights
    /// for the next dispatch.
    ///
    /// # Errors
    /// A clip index outside the model, a non-finite time, or GPU input errors (non-finite
    /// weights from the file).
    pub fn set_pose(&mut self, clip: Option<usize>, t: f32) -> anyhow::Result<()> {
        if let Some(c) = clip {
            anyhow::ensure!(
                c < self.model.animations.len(),
                "{}: clip {c} is outside its {} clips",
                self.model.name,
                self.model.animations.len()
            );
        }
        anyhow::ensure!(
            t.is_finite(),
            "{}: clip time {t} is not finite",
            self.model.name
        );
        match clip {
            Some(c) => sample::sample(&self.model, c, t, &mut self.pose),
            None => self.pose.reset(&self.model),
        }
        sample::globals(&self.model, &self.pose, &mut self.globals);
        for (si, skin) in self.model.skins.iter().enumerate() {
            self.skin_matrices.clear();
            self.skin_matrices.extend(
                skin.joints
                    .iter()
                    .zip(&skin.inverse_bind)
                    .map(|(&j, ib)| Affine3A::from_mat4(self.globals[j] * *ib)),
            );
            self.palettes[si].set_from_matrices(&self.skin_matrices);
        }
        for p in &self.parts {
            if let Some(s) = p.skin {
                self.batch.set_palette(p.instance, &self.palettes[s])?;
            }
            let targets = self.batch.instances()[p.instance].morph_targets;
            if targets > 0 {
                let w = self.morph_weights(p);
                if w.len() == targets {
                    self.batch.set_morph_weights(p.instance, &w)?;
                }
            }
        }
        Ok(())
    }

    /// Current morph weights of a part (sampled, else the node's or mesh's defaults).
    pub fn morph_weights(&self, p: &Part) -> Vec<f32> {
        let sampled = &self.pose.weights[p.node];
        if !sampled.is_empty() {
            return sampled.clone();
        }
        self.model.nodes[p.node]
            .weights
            .clone()
            .unwrap_or_else(|| self.model.meshes[p.mesh].weights.clone())
    }

    /// The current palette of a skin.
    pub fn palette(&self, skin: usize) -> &SkinPalette {
        &self.palettes[skin]
    }

    /// Node globals of the current pose.
    pub fn globals(&self) -> &[Mat4] {
        &self.globals
    }

    /// Chooses LBS or DQS for every skinned part.
    pub fn set_method(&mut self, method: SkinMethod) {
        self.method = method;
        self.batch.set_method_all(method);
    }

    /// The current skinning method.
    pub fn method(&self) -> SkinMethod {
        self.method
    }

    /// Model matrix a part is drawn with: identity for skinned parts (the glTF rule: a
    /// skinned mesh ignores its node's transform), the node's global otherwise.
    pub fn part_model_matrix(&self, p: &Part) -> Mat4 {
        if p.skin.is_some() {
            Mat4::IDENTITY
        } else {
            self.globals[p.node]
        }
    }

    /// Draw list of every part from `vertices` (the batch output, or a CPU-filled buffer of the same layout).
    pub fn draw_meshes<'a>(
        &'a self,
        vertices: &'a sinew_gpu::wgpu::Buffer,
        color: [f32; 4],
    ) -> Vec<DrawMesh<'a>> {
        self.parts
            .iter()
            .map(|p| DrawMesh {
                vertices,
                base_vertex: self.batch.instances()[p.instance].vertices.start as i32,
                indices: &p.index_buffer,
                index_count: p.indices.len() as u32,
                model: self.part_model_matrix(p),
                color,
            })
            .collect()
    }

    /// Skeleton overlay: a line from every skin joint to its parent joint (current pose).
    pub fn skeleton_lines(&self, color: [f32; 4], out: &mut Vec<LineVertex>) {
        for skin in &self.model.skins {
            for &j in &skin.joints {
                if let Some(parent) = self.model.nodes[j].parent
                    && skin.joints.contains(&parent)
                {
                    for n in [parent, j] {
                        out.push(LineVertex {
                            position: self.globals[n].w_axis.truncate().to_array(),
                            color,
                        });
                    }
                }
            }
        }
    }

    /// Bounds of the rest positions of every part, in model space.
    pub fn rest_bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// Uploads the cage's displacements to every part's lattice stage.
    ///
    /// # Errors
    /// Non-finite displacements.
    pub fn upload_cage(&mut self) -> anyhow::Result<()> {
        let mut local = Vec::new();
        for p in &self.parts {
            if p.bind == Mat4::IDENTITY {
                self.batch
                    .set_lattice_displacements(p.instance, &self.cage.disp)?;
            } else {
                let inv = glam::Mat3::from_mat4(p.bind).inverse();
                local.clear();
                local.extend(self.cage.disp.iter().map(|d| inv * *d));
                self.batch.set_lattice_displacements(p.instance, &local)?;
            }
        }
        Ok(())
    }

    /// Deforms every part on the CPU with sinew-deform's kernels (morph → skin → lattice, the
    /// same chain as the GPU batch) into `out`, laid out like the batch output, so the same
    /// draw list can draw it. Bindings are built on first use.
    ///
    /// # Errors
    /// Binding or kernel errors naming the part.
    pub fn cpu_deform(&mut self, out: &mut Vec<sinew_gpu::GpuVertex>) -> anyhow::Result<()> {
        use sinew_deform::{lattice, morph, skin};
        let _span = tracing::trace_span!("cpu_deform").entered();
        if self.cpu.is_none() {
            let lat = lattice::Lattice::from_bounds(
                self.cage.lo,
                self.cage.hi,
                self.cage.res,
                lattice::LatticeBasis::Bernstein,
            )?;
            let mut parts = Vec::with_capacity(self.parts.len());
            for p in &self.parts {
                let prim = &self.model.meshes[p.mesh].primitives[p.primitive];
                let n = prim.vertex_count();
                let skin = match p.skin {
                    Some(s) => Some(
                        skin::SkinBinding::new(
                            prim.influences,
                            prim.joints.clone(),
                            prim.weights.clone(),
                            self.model.skins[s].joints.len(),
                        )
                        .with_context(|| {
                            format!(
                                "{}: mesh {} primitive {}",
                                self.model.name, p.mesh, p.primitive
                            )
                        })?,
                    ),
                    None => None,
                };
                let morph = if prim.targets.is_empty() {
                    None
                } else {
                    let targets = prim
                        .targets
                        .iter()
                        .map(|t| morph::MorphDeltas {
                            positions: t.positions.clone(),
                            normals: t.normals.clone(),
                            tangents: None,
                        })
                        .collect();
                    Some(morph::MorphTargets::new(n, targets)?)
                };
                parts.push(CpuPart {
                    skin,
                    morph,
                    lattice: if p.bind == Mat4::IDENTITY {
                        lattice::LatticeBinding::bind(&lat, &prim.positions)?
                    } else {
                        let placed: Vec<Vec3> = prim
                            .positions
                            .iter()
                            .map(|v| p.bind.transform_point3(*v))
                            .collect();
                        lattice::LatticeBinding::bind(&lat, &placed)?
                    },
                    a: vec![Vec3::ZERO; n],
                    an: vec![Vec3::ZERO; n],
                    b: vec![Vec3::ZERO; n],
                    bn: vec![Vec3::ZERO; n],
                });
            }
            self.cpu = Some((parts, lat));
        }
        let weights: Vec<Vec<f32>> = self.parts.iter().map(|p| self.morph_weights(p)).collect();
        let Some((cpu, lat)) = self.cpu.as_mut() else {
            return Ok(());
        };
        lat.set_displacements(&self.cage.disp)?;
        out.clear();
        for ((p, c), w) in self.parts.iter().zip(cpu.iter_mut()).zip(&weights) {
            let prim = &self.model.meshes[p.mesh].primitives[p.primitive];
            c.a.copy_from_slice(&prim.positions);
            c.an.copy_from_slice(&p.normals);
            if let Some(t) = &c.morph
                && w.len() == t.len()
            {
                let input = morph::MorphInput {
                    positions: &prim.positions,
                    normals: Some(&p.normals),
                    tangents: None,
                };
                morph::morph(
                    t,
                    w,
                    &input,
                    &mut morph::MorphOutput {
                        positions: &mut c.a,
                        normals: Some(&mut c.an),
                        tangents: None,
                    },
                )?;
            }
            if let (Some(b), Some(s)) = (&c.skin, p.skin) {
                let input = skin::SkinInput {
                    positions: &c.a,
                    normals: Some(&c.an),
                    tangents: None,
                };
                skin::skin_par(
                    self.method,
                    b,
                    &self.palettes[s],
                    &input,
                    &mut skin::SkinOutput {
                        positions: &mut c.b,
                        normals: Some(&mut c.bn),
                        tangents: None,
                    },
                )?;
                std::mem::swap(&mut c.a, &mut c.b);
                std::mem::swap(&mut c.an, &mut c.bn);
            }
            // The cage lives in model space: take a non-skinned part there and back
            // (normals by the inverse transpose, then by the transpose).
            let placed = p.bind != Mat4::IDENTITY;
            if placed {
                let nm = glam::Mat3::from_mat4(p.bind).inverse().transpose();
                c.a.iter_mut()
                    .for_each(|v| *v = p.bind.transform_point3(*v));
                c.an.iter_mut()
                    .for_each(|n| *n = (nm * *n).normalize_or_zero());
            }
            let input = lattice::LatticeInput {
                positions: &c.a,
                normals: Some(&c.an),
                tangents: None,
            };
            lattice::deform(
                lat,
                &c.lattice,
                &input,
                &mut lattice::LatticeOutput {
                    positions: &mut c.b,
                    normals: Some(&mut c.bn),
                    tangents: None,
                },
            )?;
            if placed {
                let inv = p.bind.inverse();
                let lt = glam::Mat3::from_mat4(p.bind).transpose();
                c.b.iter_mut().for_each(|v| *v = inv.transform_point3(*v));
                c.bn.iter_mut()
                    .for_each(|n| *n = (lt * *n).normalize_or_zero());
            }
            out.extend(
                c.b.iter()
                    .zip(&c.bn)
                    .map(|(p, n)| sinew_gpu::GpuVertex::new(*p, *n)),
            );
        }
        Ok(())
    }

    /// Records the model's deformer dispatches (uploads included).
    pub fn encode(&mut self, ctx: &GpuContext, encoder: &mut sinew_gpu::wgpu::CommandEncoder) {
        self.batch.encode(ctx, encoder);
    }

    /// Reads a part's deformed positions and normals back, in model space (model matrix applied).
    ///
    /// # Errors
    /// A part index outside the model, or readback failures.
    pub fn read_back(
        &self,
        ctx: &GpuContext,
        part: usize,
    ) -> anyhow::Result<(Vec<Vec3>, Vec<Vec3>)> {
        let p = self.parts.get(part).with_context(|| {
            format!(
                "{}: part {part} is outside its {} parts",
                self.model.name,
                self.parts.len()
            )
        })?;
        let (mut pos, mut nrm) = self.batch.read_back(ctx, p.instance)?;
        let m = self.part_model_matrix(p);
        if m != Mat4::IDENTITY {
            let nm = glam::Mat3::from_mat4(m).inverse().transpose();
            pos.iter_mut().for_each(|v| *v = m.transform_point3(*v));
            nrm.iter_mut()
                .for_each(|v| *v = (nm * *v).normalize_or_zero());
        }
        Ok((pos, nrm))
    }
}

/// Bounds of the parts' rest positions in model space (skinned parts: bind-space positions,
/// which glTF skins place in model space at the bind pose).
fn rest_bounds(model: &Model, parts: &[Part]) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::MAX);
    let mut hi = Vec3::splat(f32::MIN);
    let rest = Pose::rest(model);
    let mut g = vec![Mat4::IDENTITY; model.nodes.len()];
    sample::globals(model, &rest, &mut g);
    for p in parts {
        let m = if p.skin.is_some() {
            Mat4::IDENTITY
        } else {
            g[p.node]
        };
        for v in &model.meshes[p.mesh].primitives[p.primitive].positions {
            let w = m.transform_point3(*v);
            lo = lo.min(w);
            hi = hi.max(w);
        }
    }
    (lo, hi)
}
