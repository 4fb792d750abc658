//! Batched compute deformers: morph → skin (LBS | DQS, two-phase for stretch) → lattice.
//!
//! A [`DeformBatch`] holds many mesh instances in a few big buffers that are created once:
//! rest vertices, influences, morph deltas, lattice weights, and the per-frame inputs
//! (palettes, morph weights, lattice displacements), which are uploaded with one
//! `write_buffer` each when they changed. Each stage is one dispatch over every vertex of the
//! batch; an instance finds its data through per-instance offsets. The final stage writes the
//! output buffer, which is also a vertex buffer (interleaved [`GpuVertex`]) that the renderer
//! draws from directly. Reading it back ([`DeformBatch::read_back`]) is for tests and baking.

use std::ops::Range;

use bytemuck::{Pod, Zeroable};
use glam::{Affine3A, Mat3, Vec3};
use sinew_deform::skin::SkinMethod;
use sinew_math::SkinPalette;
use wgpu::util::DeviceExt;

use crate::{GpuContext, GpuError};

const WORKGROUP: u32 = 64;

/// One interleaved vertex as the deformers write it and the renderer reads it
/// (position `w` = 1, normal `w` = 0). Stride 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuVertex {
    /// Position (x, y, z, 1).
    pub position: [f32; 4],
    /// Unit normal (x, y, z, 0).
    pub normal: [f32; 4],
}

impl GpuVertex {
    /// Builds a vertex from a position and a normal.
    pub fn new(p: Vec3, n: Vec3) -> Self {
        Self {
            position: [p.x, p.y, p.z, 1.0],
            normal: [n.x, n.y, n.z, 0.0],
        }
    }

    /// The wgpu vertex layout of this struct: position at location 0, normal at location 1.
    pub const LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<GpuVertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4],
    };
}

/// One bound lattice weight of a vertex: control point, weight and the weight's gradient on
/// the rest shape (for the normal transform).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LatticeEntry {
    /// Control point index within the instance's lattice.
    pub control_point: u32,
    /// Weight of the control point at the vertex.
    pub weight: f32,
    /// Gradient of that weight with respect to the rest position.
    pub gradient: [f32; 3],
}

/// Skinning data of a mesh: K influences per vertex, joint indices into its palette.
#[derive(Clone, Copy, Debug)]
pub struct SkinDesc<'a> {
    /// Influences per vertex (K).
    pub influences: usize,
    /// Joint indices, K per vertex.
    pub joints: &'a [u16],
    /// Weights, K per vertex (normalised by the caller, e.g. through `SkinBinding`).
    pub weights: &'a [f32],
    /// Number of palette entries the mesh's palettes have.
    pub palette_len: usize,
}

/// Morph targets of a mesh: per target, one delta per vertex.
#[derive(Clone, Copy, Debug)]
pub struct MorphDesc<'a> {
    /// Position deltas, one `Vec` of vertex-count entries per target.
    pub position_deltas: &'a [Vec<Vec3>],
    /// Normal deltas (same shape) when the targets have them.
    pub normal_deltas: Option<&'a [Vec<Vec3>]>,
}

/// Lattice binding of a mesh: sparse weights per vertex.
#[derive(Clone, Copy, Debug)]
pub struct LatticeDesc<'a> {
    /// Number of control points of the lattice.
    pub control_points: usize,
    /// Per vertex `[first entry, entry count]` into `entries`.
    pub ranges: &'a [[u32; 2]],
    /// The weights.
    pub entries: &'a [LatticeEntry],
}

/// One mesh to put in a batch.
#[derive(Clone, Copy, Debug)]
pub struct MeshDesc<'a> {
    /// Rest positions.
    pub positions: &'a [Vec3],
    /// Rest normals (same length as `positions`).
    pub normals: &'a [Vec3],
    /// Morph targets, applied first.
    pub morph: Option<MorphDesc<'a>>,
    /// Skinning, applied after morphing.
    pub skin: Option<SkinDesc<'a>>,
    /// Lattice, applied last.
    pub lattice: Option<LatticeDesc<'a>>,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
struct GpuInstance {
    vertex_offset: u32,
    vertex_count: u32,
    joint_offset: u32,
    joint_count: u32,
    influence_offset: u32,
    influences: u32,
    method: u32,
    stretch: u32,
    morph_offset: u32,
    morph_count: u32,
    weight_offset: u32,
    lattice_offset: u32,
    lattice: u32,
    _pad: [u32; 3],
}

/// One palette entry as the skin shader reads it (see `shaders/skin.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct GpuJoint {
    m: [[f32; 4]; 3],
    real: [f32; 4],
    dual: [f32; 4],
    s: [[f32; 4]; 3],
}

impl GpuJoint {
    const IDENTITY: Self = Self {
        m: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
        real: [0.0, 0.0, 0.0, 1.0],
        dual: [0.0; 4],
        s: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
    };
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
struct Params {
    total_vertices: u32,
    row_pitch: u32,
    _pad: [u32; 2],
}

fn rows_of_affine(a: &Affine3A) -> [[f32; 4]; 3] {
    let m = a.matrix3;
    let t = a.translation;
    [
        [m.x_axis.x, m.y_axis.x, m.z_axis.x, t.x],
        [m.x_axis.y, m.y_axis.y, m.z_axis.y, t.y],
        [m.x_axis.z, m.y_axis.z, m.z_axis.z, t.z],
    ]
}

fn rows_of_mat3(m: &Mat3) -> [[f32; 4]; 3] {
    [
        [m.x_axis.x, m.y_axis.x, m.z_axis.x, 0.0],
        [m.x_axis.y, m.y_axis.y, m.z_axis.y, 0.0],
        [m.x_axis.z, m.y_axis.z, m.z_axis.z, 0.0],
    ]
}

/// The compiled compute pipelines of the three stages; build once per device, share between batches.
#[derive(Clone, Debug)]
pub struct Deformers {
    morph: wgpu::ComputePipeline,
    skin: wgpu::ComputePipeline,
    lattice: wgpu::ComputePipeline,
}

/// WGSL source of a stage: the shared declarations followed by the stage's own file.
fn stage_source(stage: &str) -> String {
    let common = include_str!("../../../shaders/common.wgsl");
    let body = match stage {
        "morph" => include_str!("../../../shaders/morph.wgsl"),
        "skin" => include_str!("../../../shaders/skin.wgsl"),
        _ => include_str!("../../../shaders/lattice.wgsl"),
    };
    format!("{common}\n{body}")
}

impl Deformers {
    /// Compiles the morph, skin and lattice pipelines on `ctx`'s device.
    pub fn new(ctx: &GpuContext) -> Self {
        let make = |stage: &str| {
            let module = ctx
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(stage),
                    source: wgpu::ShaderSource::Wgsl(stage_source(stage).into()),
                });
            ctx.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(stage),
                    layout: None,
                    module: &module,
                    entry_point: Some("main"),
                    compilation_options: Default::default(),
                    cache: None,
                })
        };
        Self {
            morph: make("morph"),
            skin: make("skin"),
            lattice: make("lattice"),
        }
    }
}

struct Stage {
    pipeline: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

/// Where one instance lives in a batch.
#[derive(Clone, Debug)]
pub struct InstanceInfo {
    /// Vertex range of the instance in the output buffer (use as `base_vertex` when drawing).
    pub vertices: Range<u32>,
    /// Palette entries of the instance (0 when not skinned).
    pub palette_len: usize,
    /// Morph targets of the instance.
    pub morph_targets: usize,
    /// Lattice control points of the instance.
    pub control_points: usize,
}

/// Many mesh instances deformed together on the GPU (see the module docs).
pub struct DeformBatch {
    infos: Vec<InstanceInfo>,
    instances: Vec<GpuInstance>,
    palette: Vec<GpuJoint>,
    morph_weights: Vec<f32>,
    displacements: Vec<[f32; 4]>,
    instances_dirty: bool,
    palette_dirty: bool,
    morph_dirty: bool,
    lattice_dirty: bool,
    instance_buf: wgpu::Buffer,
    palette_buf: wgpu::Buffer,
    morph_weight_buf: wgpu::Buffer,
    displacement_buf: wgpu::Buffer,
    rest: wgpu::Buffer,
    output: wgpu::Buffer,
    stages: Vec<Stage>,
    total_vertices: u32,
    workgroups: (u32, u32),
}

fn invalid(mesh: usize, what: String) -> GpuError {
    GpuError::Invalid(format!("mesh {mesh}: {what}"))
}

fn storage(ctx: &GpuContext, label: &str, bytes: &[u8], extra: wgpu::BufferUsages) -> wgpu::Buffer {
    // wgpu refuses zero-sized bindings: pad empty data to one 16-byte element.
    let pad = [0u8; 32];
    let contents = if bytes.is_empty() { &pad[..] } else { bytes };
    ctx.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | extra,
        })
}

fn check_finite(mesh: usize, what: &str, v: &[Vec3]) -> Result<(), GpuError> {
    match v.iter().position(|p| !p.is_finite()) {
        Some(i) => Err(invalid(mesh, format!("{what}[{i}] is not finite"))),
        None => Ok(()),
    }
}

impl DeformBatch {
    /// Validates the meshes and creates every buffer of the batch (once).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the mesh and index for mismatched lengths, joint or
    /// control-point indices out of range, weight ranges outside the entries, non-finite data,
    /// or a batch larger than the device's storage binding limit.
    pub fn new(
        ctx: &GpuContext,
        deformers: &Deformers,
        meshes: &[MeshDesc<'_>],
    ) -> Result<Self, GpuError> {
        let _span = tracing::info_span!("gpu_batch_new", meshes = meshes.len()).entered();
        let mut instances = Vec::with_capacity(meshes.len());
        let mut infos = Vec::with_capacity(meshes.len());
        let mut rest = Vec::new();
        let mut vertex_instance = Vec::new();
        let mut influences: Vec<[u32; 2]> = Vec::new();
        let mut deltas: Vec<GpuVertex> = Vec::new();
        let mut ranges: Vec<[u32; 2]> = Vec::new();
        let mut entries: Vec<LatticeEntry> = Vec::new();
        let (mut joints, mut weights, mut cps) = (0usize, 0usize, 0usize);
        let (mut any_morph, mut any_skin, mut any_lattice) = (false, false, false);
        for (mi, m) in meshes.iter().enumerate() {
            let n = m.positions.len();
            if m.normals.len() != n {
                return Err(invalid(
                    mi,
                    format!("{} normals for {n} positions", m.normals.len()),
                ));
            }
            check_finite(mi, "positions", m.positions)?;
            check_finite(mi, "normals", m.normals)?;
            let mut inst = GpuInstance {
                vertex_offset: to_u32(rest.len())?,
                vertex_count: to_u32(n)?,
                ..Default::default()
            };
            let mut info = InstanceInfo {
                vertices: inst.vertex_offset..inst.vertex_offset + inst.vertex_count,
                palette_len: 0,
                morph_targets: 0,
                control_points: 0,
            };
            rest.extend(
                m.positions
                    .iter()
                    .zip(m.normals)
                    .map(|(p, q)| GpuVertex::new(*p, *q)),
            );
            vertex_instance.extend(std::iter::repeat_n(to_u32(mi)?, n));
            if let Some(md) = &m.morph {
                let t = md.position_deltas.len();
                if let Some(nd) = md.normal_deltas
                    && nd.len() != t
                {
                    return Err(invalid(
                        mi,
                        format!("{} normal delta targets for {t} position targets", nd.len()),
                    ));
                }
                inst.morph_offset = to_u32(deltas.len())?;
                inst.morph_count = to_u32(t)?;
                inst.weight_offset = to_u32(weights)?;
                for (ti, pd) in md.position_deltas.iter().enumerate() {
                    if pd.len() != n {
                        return Err(invalid(
                            mi,
                            format!("morph target {ti} has {} deltas for {n} vertices", pd.len()),
                        ));
                    }
                    check_finite(mi, &format!("morph target {ti} deltas"), pd)?;
                    let nd = md.normal_deltas.map(|nd| &nd[ti]);
                    if let Some(nd) = nd {
                        if nd.len() != n {
                            return Err(invalid(
                                mi,
                                format!(
                                    "morph target {ti} has {} normal deltas for {n} vertices",
                                    nd.len()
                                ),
                            ));
                        }
                        check_finite(mi, &format!("morph target {ti} normal deltas"), nd)?;
                    }
                    deltas.extend(
                        (0..n).map(|v| GpuVertex::new(pd[v], nd.map_or(Vec3::ZERO, |nd| nd[v]))),
                    );
                }
                weights += t;
                info.morph_targets = t;
                any_morph |= t > 0;
            }
            if let Some(sd) = &m.skin {
                let k = sd.influences;
                if k == 0 || sd.joints.len() != k * n || sd.weights.len() != k * n {
                    return Err(invalid(
                        mi,
                        format!(
                            "skin needs {k} > 0 influences x {n} vertices, got {} joints and {} weights",
                            sd.joints.len(),
                            sd.weights.len()
                        ),
                    ));
                }
                if let Some(i) = sd.joints.iter().position(|&j| j as usize >= sd.palette_len) {
                    return Err(invalid(
                        mi,
                        format!(
                            "joint index {} at influence {i} (vertex {}) is outside the palette of {}",
                            sd.joints[i],
                            i / k,
                            sd.palette_len
                        ),
                    ));
                }
                if let Some(i) = sd.weights.iter().position(|w| !w.is_finite()) {
                    return Err(invalid(
                        mi,
                        format!("weight {i} (vertex {}) is not finite", i / k),
                    ));
                }
                inst.influence_offset = to_u32(influences.len())?;
                inst.influences = to_u32(k)?;
                inst.joint_offset = to_u32(joints)?;
                inst.joint_count = to_u32(sd.palette_len)?;
                influences.extend(
                    sd.joints
                        .iter()
                        .zip(sd.weights)
                        .map(|(&j, &w)| [j as u32, w.to_bits()]),
                );
                joints += sd.palette_len;
                info.palette_len = sd.palette_len;
                any_skin = true;
            }
            let base_ranges = ranges.len();
            ranges.resize(base_ranges + n, [0, 0]);
            if let Some(ld) = &m.lattice {
                if ld.ranges.len() != n {
                    return Err(invalid(
                        mi,
                        format!(
                            "lattice has {} vertex ranges for {n} vertices",
                            ld.ranges.len()
                        ),
                    ));
                }
                if let Some(e) = ld
                    .entries
                    .iter()
                    .position(|e| e.control_point as usize >= ld.control_points)
                {
                    return Err(invalid(
                        mi,
                        format!(
                            "lattice entry {e} names control point {} of {}",
                            ld.entries[e].control_point, ld.control_points
                        ),
                    ));
                }
                let first = to_u32(entries.len())?;
                for (v, r) in ld.ranges.iter().enumerate() {
                    if r[0] as usize + r[1] as usize > ld.entries.len() {
                        return Err(invalid(
                            mi,
                            format!(
                                "lattice range of vertex {v} ({}, {}) is outside the {} entries",
                                r[0],
                                r[1],
                                ld.entries.len()
                            ),
                        ));
                    }
                    ranges[base_ranges + v] = [first + r[0], r[1]];
                }
                entries.extend_from_slice(ld.entries);
                inst.lattice = 1;
                inst.lattice_offset = to_u32(cps)?;
                cps += ld.control_points;
                info.control_points = ld.control_points;
                any_lattice = true;
            }
            instances.push(inst);
            infos.push(info);
        }
        let total = rest.len();
        let vbytes = (total.max(1) * std::mem::size_of::<GpuVertex>()) as u64;
        let limits = ctx.device.limits();
        if vbytes > limits.max_storage_buffer_binding_size || vbytes > limits.max_buffer_size {
            return Err(GpuError::Invalid(format!(
                "batch of {total} vertices ({vbytes} bytes) exceeds the device's storage binding limit"
            )));
        }

        use wgpu::BufferUsages as U;
        let instance_buf = storage(
            ctx,
            "instances",
            bytemuck::cast_slice(&instances),
            U::COPY_DST,
        );
        let vi_buf = storage(
            ctx,
            "vertex_instance",
            bytemuck::cast_slice(&vertex_instance),
            U::empty(),
        );
        let rest_buf = storage(ctx, "rest", bytemuck::cast_slice(&rest), U::COPY_SRC);
        let mk_vertices = |label: &str| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: vbytes,
                usage: U::STORAGE | U::VERTEX | U::COPY_SRC | U::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let output = mk_vertices("deformed");
        let palette = vec![GpuJoint::IDENTITY; joints];
        let palette_buf = storage(ctx, "palette", bytemuck::cast_slice(&palette), U::COPY_DST);
        let influence_buf = storage(
            ctx,
            "influences",
            bytemuck::cast_slice(&influences),
            U::empty(),
        );
        let delta_buf = storage(
            ctx,
            "morph_deltas",
            bytemuck::cast_slice(&deltas),
            U::empty(),
        );
        let morph_weights = vec![0.0f32; weights];
        let morph_weight_buf = storage(
            ctx,
            "morph_weights",
            bytemuck::cast_slice(&morph_weights),
            U::COPY_DST,
        );
        let range_buf = storage(
            ctx,
            "lattice_ranges",
            bytemuck::cast_slice(&ranges),
            U::empty(),
        );
        let entry_buf = storage(
            ctx,
            "lattice_entries",
            bytemuck::cast_slice(&entries),
            U::empty(),
        );
        let displacements = vec![[0.0f32; 4]; cps];
        let displacement_buf = storage(
            ctx,
            "lattice_displacements",
            bytemuck::cast_slice(&displacements),
            U::COPY_DST,
        );

        let max_x = limits.max_compute_workgroups_per_dimension.max(1);
        let groups = (total as u32).div_ceil(WORKGROUP).max(1);
        let gx = groups.min(max_x);
        let gy = groups.div_ceil(gx);
        let params = Params {
            total_vertices: total as u32,
            row_pitch: gx * WORKGROUP,
            _pad: [0; 2],
        };
        let params_buf = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("deform_params"),
                contents: bytemuck::bytes_of(&params),
                usage: U::UNIFORM,
            });

        // The chain of active stages, ping-ponging through scratch buffers, ending in `output`.
        let active: Vec<&str> = [
            ("morph", any_morph),
            ("skin", any_skin),
            ("lattice", any_lattice),
        ]
        .iter()
        .filter(|(_, on)| *on)
        .map(|(s, _)| *s)
        .collect();
        let scratch = [mk_vertices("scratch_a"), mk_vertices("scratch_b")];
        let mut stages = Vec::new();
        let mut src = &rest_buf;
        for (i, name) in active.iter().enumerate() {
            let dst = if i + 1 == active.len() {
                &output
            } else {
                &scratch[i % 2]
            };
            let (pipeline, extra): (&wgpu::ComputePipeline, Vec<&wgpu::Buffer>) = match *name {
                "morph" => (&deformers.morph, vec![&delta_buf, &morph_weight_buf]),
                "skin" => (&deformers.skin, vec![&influence_buf, &palette_buf]),
                _ => (
                    &deformers.lattice,
                    vec![&range_buf, &entry_buf, &displacement_buf],
                ),
            };
            let mut bufs = vec![&instance_buf, &vi_buf, src, dst];
            bufs.extend(extra);
            bufs.push(&params_buf);
            let layout = pipeline.get_bind_group_layout(0);
            let entries: Vec<wgpu::BindGroupEntry<'_>> = bufs
                .iter()
                .enumerate()
                .map(|(b, buf)| wgpu::BindGroupEntry {
                    binding: b as u32,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(name),
                layout: &layout,
                entries: &entries,
            });
            stages.push(Stage {
                pipeline: pipeline.clone(),
                bind_group,
            });
            src = dst;
        }
        if stages.is_empty() {
            // Nothing deforms: the output is the rest pose.
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&rest_buf, 0, &output, 0, vbytes.min(rest_buf.size()));
            ctx.queue.submit([enc.finish()]);
        }
        Ok(Self {
            infos,
            instances,
            palette,
            morph_weights,
            displacements,
            instances_dirty: false,
            palette_dirty: true,
            morph_dirty: true,
            lattice_dirty: true,
            instance_buf,
            palette_buf,
            morph_weight_buf,
            displacement_buf,
            rest: rest_buf,
            output,
            stages,
            total_vertices: total as u32,
            workgroups: (gx, gy),
        })
    }

    /// The instances of the batch, in the order they were given.
    pub fn instances(&self) -> &[InstanceInfo] {
        &self.infos
    }

    /// Total vertices of the batch.
    pub fn vertex_count(&self) -> u32 {
        self.total_vertices
    }

    /// The output buffer: interleaved [`GpuVertex`] for every vertex of the batch, usable as a
    /// vertex buffer ([`GpuVertex::LAYOUT`]) and as a storage buffer.
    pub fn output(&self) -> &wgpu::Buffer {
        &self.output
    }

    /// The rest-pose vertex buffer (same layout as [`DeformBatch::output`]).
    pub fn rest(&self) -> &wgpu::Buffer {
        &self.rest
    }

    fn info(&self, instance: usize) -> Result<&InstanceInfo, GpuError> {
        self.infos.get(instance).ok_or_else(|| {
            GpuError::Invalid(format!(
                "instance {instance} is outside the batch of {}",
                self.infos.len()
            ))
        })
    }

    /// Chooses LBS or DQS for a skinned instance (takes effect at the next dispatch).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch.
    pub fn set_method(&mut self, instance: usize, method: SkinMethod) -> Result<(), GpuError> {
        self.info(instance)?;
        let m = match method {
            SkinMethod::Lbs => 0,
            SkinMethod::Dqs => 1,
        };
        if self.instances[instance].method != m {
            self.instances[instance].method = m;
            self.instances_dirty = true;
        }
        Ok(())
    }

    /// Chooses the skinning method of every instance.
    pub fn set_method_all(&mut self, method: SkinMethod) {
        for i in 0..self.infos.len() {
            // Cannot fail: every index is inside the batch.
            let _ = self.set_method(i, method);
        }
    }

    /// Stores an instance's palette for the next dispatch (no allocation; uploaded in one write
    /// for the whole batch). The stretch matrices are used (two-phase DQS) when
    /// `palette.has_stretch` is set.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch or a palette of the wrong length.
    pub fn set_palette(&mut self, instance: usize, palette: &SkinPalette) -> Result<(), GpuError> {
        let info = self.info(instance)?;
        let len = info.palette_len;
        if palette.matrices.len() != len || palette.dual_quats.len() != len {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: palette has {} matrices and {} dual quaternions, the mesh needs {len}",
                palette.matrices.len(),
                palette.dual_quats.len()
            )));
        }
        let stretch = palette.has_stretch && palette.stretch.len() == len;
        if palette.has_stretch && !stretch {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: palette flags stretch but has {} stretch matrices for {len} joints",
                palette.stretch.len()
            )));
        }
        let off = self.instances[instance].joint_offset as usize;
        for j in 0..len {
            let dq = palette.dual_quats[j];
            self.palette[off + j] = GpuJoint {
                m: rows_of_affine(&palette.matrices[j]),
                real: dq.real.to_array(),
                dual: dq.dual.to_array(),
                s: if stretch {
                    rows_of_mat3(&palette.stretch[j])
                } else {
                    GpuJoint::IDENTITY.s
                },
            };
        }
        let flag = u32::from(stretch);
        if self.instances[instance].stretch != flag {
            self.instances[instance].stretch = flag;
            self.instances_dirty = true;
        }
        self.palette_dirty = true;
        Ok(())
    }

    /// Stores an instance's morph weights (one per target) for the next dispatch.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, a wrong count or a non-finite weight.
    pub fn set_morph_weights(&mut self, instance: usize, weights: &[f32]) -> Result<(), GpuError> {
        let t = self.info(instance)?.morph_targets;
        if weights.len() != t {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: {} morph weights for {t} targets",
                weights.len()
            )));
        }
        if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: morph weight {i} is not finite"
            )));
        }
        let off = self.instances[instance].weight_offset as usize;
        self.morph_weights[off..off + t].copy_from_slice(weights);
        self.morph_dirty = true;
        Ok(())
    }

    /// Stores an instance's lattice control-point displacements (current − rest) for the next dispatch.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, a wrong count or non-finite values.
    pub fn set_lattice_displacements(
        &mut self,
        instance: usize,
        displacements: &[Vec3],
    ) -> Result<(), GpuError> {
        let c = self.info(instance)?.control_points;
        if displacements.len() != c {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: {} displacements for {c} control points",
                displacements.len()
            )));
        }
        check_finite(instance, "lattice displacements", displacements)?;
        let off = self.instances[instance].lattice_offset as usize;
        for (d, s) in self.displacements[off..off + c]
            .iter_mut()
            .zip(displacements)
        {
            *d = [s.x, s.y, s.z, 0.0];
        }
        self.lattice_dirty = true;
        Ok(())
    }

    /// Uploads what changed since the last call (one write per input buffer) and records one
    /// dispatch per active stage into `encoder`.
    pub fn encode(&mut self, ctx: &GpuContext, encoder: &mut wgpu::CommandEncoder) {
        let _span = tracing::trace_span!("gpu_deform", vertices = self.total_vertices).entered();
        if self.instances_dirty {
            ctx.queue
                .write_buffer(&self.instance_buf, 0, bytemuck::cast_slice(&self.instances));
            self.instances_dirty = false;
        }
        if self.palette_dirty && !self.palette.is_empty() {
            ctx.queue
                .write_buffer(&self.palette_buf, 0, bytemuck::cast_slice(&self.palette));
        }
        self.palette_dirty = false;
        if self.morph_dirty && !self.morph_weights.is_empty() {
            ctx.queue.write_buffer(
                &self.morph_weight_buf,
                0,
                bytemuck::cast_slice(&self.morph_weights),
            );
        }
        self.morph_dirty = false;
        if self.lattice_dirty && !self.displacements.is_empty() {
            ctx.queue.write_buffer(
                &self.displacement_buf,
                0,
                bytemuck::cast_slice(&self.displacements),
            );
        }
        self.lattice_dirty = false;
        if self.total_vertices == 0 {
            return;
        }
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("deform"),
            timestamp_writes: None,
        });
        for stage in &self.stages {
            pass.set_pipeline(&stage.pipeline);
            pass.set_bind_group(0, &stage.bind_group, &[]);
            pass.dispatch_workgroups(self.workgroups.0, self.workgroups.1, 1);
        }
    }

    /// Uploads, dispatches and submits (no wait).
    pub fn run(&mut self, ctx: &GpuContext) {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("deform"),
            });
        self.encode(ctx, &mut encoder);
        ctx.queue.submit([encoder.finish()]);
    }

    /// Reads an instance's deformed positions and normals back (for tests and baking only:
    /// this waits for the GPU).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, [`GpuError::Readback`] when mapping fails.
    pub fn read_back(
        &self,
        ctx: &GpuContext,
        instance: usize,
    ) -> Result<(Vec<Vec3>, Vec<Vec3>), GpuError> {
        let r = self.info(instance)?.vertices.clone();
        let verts: Vec<GpuVertex> = read_buffer(
            ctx,
            &self.output,
            r.start as u64 * 32,
            (r.end - r.start) as u64 * 32,
            "deformed vertices",
        )?;
        Ok((
            verts
                .iter()
                .map(|v| Vec3::new(v.position[0], v.position[1], v.position[2]))
                .collect(),
            verts
                .iter()
                .map(|v| Vec3::new(v.normal[0], v.normal[1], v.normal[2]))
                .collect(),
        ))
    }
}

fn to_u32(n: usize) -> Result<u32, GpuError> {
    u32::try_from(n)
        .map_err(|_| GpuError::Invalid(format!("batch too large: {n} does not fit in 32 bits")))
}

/// Copies `size` bytes of `buffer` from `offset` into a mappable buffer, waits, and returns them
/// as `T`s (for tests, baking and screenshots).
///
/// # Errors
/// [`GpuError::Readback`] when mapping fails.
pub fn read_buffer<T: Pod>(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    offset: u64,
    size: u64,
    what: &'static str,
) -> Result<Vec<T>, GpuError> {
    if size == 0 {
        return Ok(Vec::new());
    }
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(buffer, offset, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    map_and_read(ctx, &staging, what)
}

/// Maps a `MAP_READ` buffer, waits and copies its contents out.
pub(crate) fn map_and_read<T: Pod>(
    ctx: &GpuContext,
    staging: &wgpu::Buffer,
    what: &'static str,
) -> Result<Vec<T>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    staging.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Readback {
            what,
            reason: e.to_string(),
        })?;
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            return Err(GpuError::Readback {
                what,
                reason: e.to_string(),
            });
        }
        Err(e) => {
            return Err(GpuError::Readback {
                what,
                reason: e.to_string(),
            });
        }
    }
    let out = {
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback {
                what,
                reason: e.to_string(),
            })?;
        bytemuck::cast_slice::<u8, T>(&view).to_vec()
    };
    staging.unmap();
    Ok(out)
}

/// Bernstein (Sederberg–Parry) lattice weights of `positions` in the box `lo..hi` with
/// `res` control points per axis (degree `res − 1`, flat index `i + rx·(j + ry·k)`), as the
/// sparse entries [`LatticeDesc`] takes. Points outside the box are clamped to it (their
/// displacement follows the nearest face).
///
/// # Errors
/// [`GpuError::Invalid`] for fewer than 2 control points on an axis or an empty box.
pub fn bernstein_binding(
    lo: Vec3,
    hi: Vec3,
    res: [usize; 3],
    positions: &[Vec3],
) -> Result<(Vec<[u32; 2]>, Vec<LatticeEntry>), GpuError> {
    if res.iter().any(|&r| !(2..=32).contains(&r)) {
        return Err(GpuError::Invalid(format!(
            "lattice resolution {res:?} must be 2..=32 per axis"
        )));
    }
    let size = hi - lo;
    if size.min_element().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(GpuError::Invalid(format!(
            "lattice box {lo}..{hi} is empty"
        )));
    }
    let basis = |n: usize, s: f32, out: &mut [f32], d: &mut [f32]| {
        // B_i^n(s) and derivatives, via binomials.
        let deg = n - 1;
        let bern = |deg: usize, i: usize| -> f32 {
            let binom = (0..i).fold(1.0f32, |a, k| a * (deg - k) as f32 / (k + 1) as f32);
            binom * s.powi(i as i32) * (1.0 - s).powi((deg - i) as i32)
        };
        for i in 0..n {
            out[i] = bern(deg, i);
            let a = if i > 0 { bern(deg - 1, i - 1) } else { 0.0 };
            let b = if i < deg { bern(deg - 1, i) } else { 0.0 };
            d[i] = deg as f32 * (a - b);
        }
    };
    let mut ranges = Vec::with_capacity(positions.len());
    let mut entries = Vec::with_capacity(positions.len() * res[0] * res[1] * res[2]);
    let (mut bx, mut by, mut bz) = ([0f32; 32], [0f32; 32], [0f32; 32]);
    let (mut dx, mut dy, mut dz) = ([0f32; 32], [0f32; 32], [0f32; 32]);
    for p in positions {
        let s = ((*p - lo) / size).clamp(Vec3::ZERO, Vec3::ONE);
        basis(res[0], s.x, &mut bx, &mut dx);
        basis(res[1], s.y, &mut by, &mut dy);
        basis(res[2], s.z, &mut bz, &mut dz);
        let first = to_u32(entries.len())?;
        for k in 0..res[2] {
            for j in 0..res[1] {
                for i in 0..res[0] {
                    entries.push(LatticeEntry {
                        control_point: (i + res[0] * (j + res[1] * k)) as u32,
                        weight: bx[i] * by[j] * bz[k],
                        gradient: [
                            dx[i] * by[j] * bz[k] / size.x,
                            bx[i] * dy[j] * bz[k] / size.y,
                            bx[i] * by[j] * dz[k] / size.z,
                        ],
                    });
                }
            }
        }
        ranges.push([first, to_u32(entries.len())? - first]);
    }
    Ok((ranges, entries))
}

/// The bytes of a vertex slice (for uploading CPU-deformed vertices into a vertex buffer).
pub fn vertex_bytes(v: &[GpuVertex]) -> &[u8] {
    bytemuck::cast_slice(v)
}
