//! Batched compute deformers: morph → skin (LBS | DQS | CoR, two-phase for stretch) → lattice
//! → MLS warp, the order of the CPU deformer chain.
//!
//! A [`DeformBatch`] holds many mesh instances in a few big buffers that are created once:
//! rest vertices (and tangents), influences, morph deltas, lattice box coordinates, warp
//! handles and bound points, and the per-frame inputs (palettes, morph weights, lattice
//! displacements and placements, warp targets), which are uploaded with one `write_buffer`
//! each — for all instances together — when they changed. Each stage is one dispatch over
//! every vertex of the batch, whatever mix of meshes and skinning methods it holds; an
//! instance finds its data through per-instance offsets, and an instance without the stage
//! passes its vertices through. [`DeformBatch::frame_stats`] reports the writes and
//! dispatches of the last frame. The final stage writes the output buffer, which is also a
//! vertex buffer (interleaved [`GpuVertex`]) that the renderer draws from directly; when a
//! mesh has tangents, they follow all vertices in the same buffer
//! ([`DeformBatch::tangent_offset`]). Reading it back ([`DeformBatch::read_back`],
//! [`DeformBatch::read_back_tangents`]) is for tests and baking.

use std::ops::Range;

use bytemuck::{Pod, Zeroable};
use glam::{Affine3A, Vec3, Vec4};
use wgpu::util::DeviceExt;

use crate::{GpuContext, GpuError};

mod inputs;
mod lattice;
mod pipelines;
mod readback;
mod warp;

use inputs::GpuJoint;
use lattice::{GpuLattice, LatticeState};
pub use lattice::{LatticeBindMode, LatticeDesc, MAX_GPU_BERNSTEIN};
pub use pipelines::Deformers;
use pipelines::Stage;
pub(crate) use readback::map_and_read;
pub use readback::{read_buffer, vertex_bytes};
use warp::GpuWarp;
pub use warp::WarpDesc;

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
    /// CoR centres of rotation, one per vertex (`SkinBinding::cor_centres`), when the mesh
    /// may be skinned with `SkinMethod::Cor`.
    pub cor_centres: Option<&'a [Vec3]>,
}

/// Morph targets of a mesh: per target, one delta per vertex.
#[derive(Clone, Copy, Debug)]
pub struct MorphDesc<'a> {
    /// Position deltas, one `Vec` of vertex-count entries per target.
    pub position_deltas: &'a [Vec<Vec3>],
    /// Normal deltas (same shape) when the targets have them.
    pub normal_deltas: Option<&'a [Vec<Vec3>]>,
    /// Tangent (xyz) deltas (same shape) when the targets have them; used only when the mesh
    /// has tangents.
    pub tangent_deltas: Option<&'a [Vec<Vec3>]>,
}

/// One mesh to put in a batch.
#[derive(Clone, Copy, Debug)]
pub struct MeshDesc<'a> {
    /// Rest positions.
    pub positions: &'a [Vec3],
    /// Rest normals (same length as `positions`).
    pub normals: &'a [Vec3],
    /// Rest tangents (xyz, handedness w; same length) when the mesh has them: every stage
    /// transforms them as the CPU chain does, into the output's tangent region.
    pub tangents: Option<&'a [Vec4]>,
    /// Morph targets, applied first.
    pub morph: Option<MorphDesc<'a>>,
    /// Skinning, applied after morphing.
    pub skin: Option<SkinDesc<'a>>,
    /// Lattice, applied after skinning.
    pub lattice: Option<LatticeDesc<'a>>,
    /// 2D MLS warp of the xy, applied last.
    pub warp: Option<WarpDesc<'a>>,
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
    warp: u32,
    tangents: u32,
    _pad: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
struct Params {
    total_vertices: u32,
    row_pitch: u32,
    tangent_base: u32,
    _pad: u32,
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
    /// Whether the instance has CoR centres (so `SkinMethod::Cor` may be chosen).
    pub cor: bool,
    /// Whether the instance has tangents (deformed into [`DeformBatch::tangent_offset`]).
    pub tangents: bool,
    /// Warp handles of the instance (0 without a warp).
    pub handles: usize,
}

/// What the last [`DeformBatch::encode`] did: the evidence that a frame costs one upload per
/// changed input buffer (for every instance together) and one dispatch per stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// `write_buffer` calls.
    pub writes: u32,
    /// Bytes those calls uploaded.
    pub bytes: u64,
    /// Of those, writes of the palette buffer (all instances' palettes): 0 or 1.
    pub palette_writes: u32,
    /// Compute dispatches (one per active stage).
    pub dispatches: u32,
}

/// Many mesh instances deformed together on the GPU (see the module docs).
pub struct DeformBatch {
    infos: Vec<InstanceInfo>,
    instances: Vec<GpuInstance>,
    palette: Vec<GpuJoint>,
    morph_weights: Vec<f32>,
    displacements: Vec<[f32; 4]>,
    lattices: Vec<GpuLattice>,
    lattice_states: Vec<Option<LatticeState>>,
    warps: Vec<GpuWarp>,
    targets: Vec<[f32; 2]>,
    warp_dirty: bool,
    warp_params_dirty: bool,
    warp_buf: wgpu::Buffer,
    target_buf: wgpu::Buffer,
    bound_buf: wgpu::Buffer,
    coord_buf: wgpu::Buffer,
    stats: FrameStats,
    tangent_base: Option<u32>,
    instances_dirty: bool,
    palette_dirty: bool,
    morph_dirty: bool,
    lattice_dirty: bool,
    lattice_params_dirty: bool,
    instance_buf: wgpu::Buffer,
    palette_buf: wgpu::Buffer,
    morph_weight_buf: wgpu::Buffer,
    displacement_buf: wgpu::Buffer,
    lattice_buf: wgpu::Buffer,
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
    /// [`GpuError::Invalid`] naming the mesh and index for mismatched lengths, joint indices
    /// out of range, a lattice binding made for another mesh or lattice, a Bernstein lattice
    /// finer than [`MAX_GPU_BERNSTEIN`] per axis, warp handles `MlsWarp` rejects (too few,
    /// coincident, collinear for affine, α ≤ 0), non-finite data, or a batch larger than the
    /// device's storage binding limit.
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
        // CoR centres per batch vertex; filled only when some mesh has them.
        let mut centres: Vec<[f32; 4]> = Vec::new();
        let mut deltas: Vec<GpuVertex> = Vec::new();
        // Tangents and morph tangent deltas per batch vertex / delta; filled only when some
        // mesh has them.
        let mut tangents: Vec<[f32; 4]> = Vec::new();
        let mut tangent_deltas: Vec<[f32; 4]> = Vec::new();
        let mut warps: Vec<GpuWarp> = Vec::with_capacity(meshes.len());
        let mut rest_handles: Vec<[f32; 2]> = Vec::new();
        let mut coords: Vec<[f32; 4]> = Vec::new();
        let mut lattices: Vec<GpuLattice> = Vec::with_capacity(meshes.len());
        let mut lattice_states = Vec::with_capacity(meshes.len());
        let mut displacements: Vec<[f32; 4]> = Vec::new();
        let (mut joints, mut weights, mut cps) = (0usize, 0usize, 0usize);
        let (mut any_morph, mut any_skin, mut any_lattice, mut any_warp) =
            (false, false, false, false);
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
            if let Some(t) = m.tangents {
                if t.len() != n {
                    return Err(invalid(
                        mi,
                        format!("{} tangents for {n} positions", t.len()),
                    ));
                }
                if let Some(i) = t.iter().position(|t| !t.is_finite()) {
                    return Err(invalid(mi, format!("tangents[{i}] is not finite")));
                }
            }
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
                cor: false,
                tangents: m.tangents.is_some(),
                handles: 0,
            };
            rest.extend(
                m.positions
                    .iter()
                    .zip(m.normals)
                    .map(|(p, q)| GpuVertex::new(*p, *q)),
            );
            vertex_instance.extend(std::iter::repeat_n(to_u32(mi)?, n));
            if let Some(t) = m.tangents {
                tangents.resize(rest.len() - n, [0.0; 4]);
                tangents.extend(t.iter().map(|t| t.to_array()));
                inst.tangents = 1;
            }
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
                // Tangent deltas matter only where there are tangents to add them to.
                let td = md.tangent_deltas.filter(|_| m.tangents.is_some());
                if let Some(td) = td {
                    if td.len() != t {
                        return Err(invalid(
                            mi,
                            format!(
                                "{} tangent delta targets for {t} position targets",
                                td.len()
                            ),
                        ));
                    }
                    tangent_deltas.resize(deltas.len(), [0.0; 4]);
                    inst.tangents |= 2;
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
                    if let Some(td) = td {
                        let td = &td[ti];
                        if td.len() != n {
                            return Err(invalid(
                                mi,
                                format!(
                                    "morph target {ti} has {} tangent deltas for {n} vertices",
                                    td.len()
                                ),
                            ));
                        }
                        check_finite(mi, &format!("morph target {ti} tangent deltas"), td)?;
                        tangent_deltas.extend(td.iter().map(|d| [d.x, d.y, d.z, 0.0]));
                    }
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
                if let Some(c) = sd.cor_centres {
                    if c.len() != n {
                        return Err(invalid(
                            mi,
                            format!("{} CoR centres for {n} vertices", c.len()),
                        ));
                    }
                    check_finite(mi, "CoR centres", c)?;
                    centres.resize(rest.len() - n, [0.0; 4]);
                    centres.extend(c.iter().map(|p| [p.x, p.y, p.z, 0.0]));
                    info.cor = true;
                }
                joints += sd.palette_len;
                info.palette_len = sd.palette_len;
                any_skin = true;
            }
            let base = coords.len();
            coords.resize(base + n, [0.0; 4]);
            match &m.lattice {
                Some(ld) => {
                    let (state, gpu) = lattice::prepare(mi, n, ld, &mut coords[base..])?;
                    inst.lattice = 1;
                    inst.lattice_offset = to_u32(cps)?;
                    cps += ld.lattice.len();
                    displacements.extend(
                        ld.lattice
                            .displacements()
                            .iter()
                            .map(|d| [d.x, d.y, d.z, 0.0]),
                    );
                    info.control_points = ld.lattice.len();
                    any_lattice = true;
                    lattices.push(gpu);
                    lattice_states.push(Some(state));
                }
                None => {
                    lattices.push(GpuLattice::default());
                    lattice_states.push(None);
                }
            }
            match &m.warp {
                Some(wd) => {
                    let gpu = warp::prepare(mi, wd, rest_handles.len())?;
                    rest_handles.extend(wd.rest_handles.iter().map(|h| h.to_array()));
                    inst.warp = 1;
                    info.handles = wd.rest_handles.len();
                    any_warp = true;
                    warps.push(gpu);
                }
                None => warps.push(GpuWarp::default()),
            }
            instances.push(inst);
            infos.push(info);
        }
        let total = rest.len();
        let any_tangents = !tangents.is_empty();
        if any_tangents {
            tangents.resize(total, [0.0; 4]);
        }
        if !tangent_deltas.is_empty() {
            tangent_deltas.resize(deltas.len(), [0.0; 4]);
        }
        // Positions and normals of every vertex, then (when some mesh has them) the tangents.
        let vbytes = (total.max(1) * std::mem::size_of::<GpuVertex>()
            + tangents.len() * std::mem::size_of::<[f32; 4]>()) as u64;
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
        let mut rest_bytes: Vec<u8> = bytemuck::cast_slice(&rest).to_vec();
        if any_tangents {
            rest_bytes.resize(total.max(1) * std::mem::size_of::<GpuVertex>(), 0);
            rest_bytes.extend_from_slice(bytemuck::cast_slice(&tangents));
        }
        let rest_buf = storage(ctx, "rest", &rest_bytes, U::COPY_SRC);
        drop(rest_bytes);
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
        let centre_buf = storage(
            ctx,
            "cor_centres",
            bytemuck::cast_slice(&centres),
            U::empty(),
        );
        let delta_buf = storage(
            ctx,
            "morph_deltas",
            bytemuck::cast_slice(&deltas),
            U::empty(),
        );
        let tangent_delta_buf = storage(
            ctx,
            "morph_tangent_deltas",
            bytemuck::cast_slice(&tangent_deltas),
            U::empty(),
        );
        let targets = rest_handles.clone();
        let handle_buf = storage(
            ctx,
            "warp_rest_handles",
            bytemuck::cast_slice(&rest_handles),
            U::empty(),
        );
        let target_buf = storage(
            ctx,
            "warp_targets",
            bytemuck::cast_slice(&targets),
            U::COPY_DST,
        );
        let warp_buf = storage(ctx, "warps", bytemuck::cast_slice(&warps), U::COPY_DST);
        let bound_buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("warp_bound_points"),
            size: if any_warp { total as u64 * 8 } else { 32 },
            usage: U::STORAGE | U::COPY_SRC | U::COPY_DST,
            mapped_at_creation: false,
        });
        let morph_weights = vec![0.0f32; weights];
        let morph_weight_buf = storage(
            ctx,
            "morph_weights",
            bytemuck::cast_slice(&morph_weights),
            U::COPY_DST,
        );
        let lattice_buf = storage(
            ctx,
            "lattices",
            bytemuck::cast_slice(&lattices),
            U::COPY_DST,
        );
        let coord_buf = storage(
            ctx,
            "lattice_coords",
            bytemuck::cast_slice(&coords),
            U::COPY_SRC | U::COPY_DST,
        );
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
            tangent_base: 2 * total as u32,
            _pad: 0,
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
            ("warp", any_warp),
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
                "morph" => (
                    &deformers.morph,
                    vec![&delta_buf, &morph_weight_buf, &tangent_delta_buf],
                ),
                "skin" => (
                    &deformers.skin,
                    vec![&influence_buf, &palette_buf, &centre_buf],
                ),
                "lattice" => (
                    &deformers.lattice,
                    vec![&lattice_buf, &coord_buf, &displacement_buf],
                ),
                _ => (
                    &deformers.warp,
                    vec![&warp_buf, &handle_buf, &target_buf, &bound_buf],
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
            lattices,
            lattice_states,
            warps,
            targets,
            warp_dirty: false,
            warp_params_dirty: false,
            warp_buf,
            target_buf,
            bound_buf,
            coord_buf,
            stats: FrameStats::default(),
            tangent_base: any_tangents.then_some(2 * total as u32),
            instances_dirty: false,
            palette_dirty: true,
            morph_dirty: true,
            lattice_dirty: false,
            lattice_params_dirty: false,
            instance_buf,
            palette_buf,
            morph_weight_buf,
            displacement_buf,
            lattice_buf,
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

    /// Uploads what changed since the last call (one write per input buffer) and records one
    /// dispatch per active stage into `encoder`.
    pub fn encode(&mut self, ctx: &GpuContext, encoder: &mut wgpu::CommandEncoder) {
        let _span = tracing::trace_span!("gpu_deform", vertices = self.total_vertices).entered();
        let mut stats = FrameStats::default();
        let mut write = |buf: &wgpu::Buffer, bytes: &[u8]| {
            ctx.queue.write_buffer(buf, 0, bytes);
            stats.writes += 1;
            stats.bytes += bytes.len() as u64;
        };
        if self.instances_dirty {
            write(&self.instance_buf, bytemuck::cast_slice(&self.instances));
            self.instances_dirty = false;
        }
        // Every instance's palette in one write.
        let palette_write = self.palette_dirty && !self.palette.is_empty();
        if palette_write {
            write(&self.palette_buf, bytemuck::cast_slice(&self.palette));
        }
        self.palette_dirty = false;
        if self.morph_dirty && !self.morph_weights.is_empty() {
            write(
                &self.morph_weight_buf,
                bytemuck::cast_slice(&self.morph_weights),
            );
        }
        self.morph_dirty = false;
        if self.lattice_dirty && !self.displacements.is_empty() {
            write(
                &self.displacement_buf,
                bytemuck::cast_slice(&self.displacements),
            );
        }
        self.lattice_dirty = false;
        if self.lattice_params_dirty {
            write(&self.lattice_buf, bytemuck::cast_slice(&self.lattices));
            self.lattice_params_dirty = false;
        }
        if self.warp_dirty && !self.targets.is_empty() {
            write(&self.target_buf, bytemuck::cast_slice(&self.targets));
        }
        self.warp_dirty = false;
        if self.warp_params_dirty {
            write(&self.warp_buf, bytemuck::cast_slice(&self.warps));
            self.warp_params_dirty = false;
        }
        stats.palette_writes = u32::from(palette_write);
        if self.total_vertices == 0 {
            self.stats = stats;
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
            stats.dispatches += 1;
        }
        drop(pass);
        self.stats = stats;
        self.lattice_bound();
        self.warp_bound();
    }

    /// Takes over the bindings `old` made for its first `instances` instances — the points its
    /// warp stages bound and the box coordinates of its lattices bound once — for a batch that
    /// starts with the same meshes (as [`crate::ecs::GpuBackend::adopt`] rebuilds it), so
    /// those instances keep their first binding instead of binding again to a later input, as
    /// the CPU stages do. Instances that `old` has not dispatched yet, or whose vertex range,
    /// handle count, lattice layout or placement differ, bind anew. One copy per kept binding,
    /// submitted at once.
    pub fn keep_bindings_from(&mut self, ctx: &GpuContext, old: &DeformBatch, instances: usize) {
        let _span = tracing::debug_span!("gpu_keep_bindings", instances).entered();
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("keep_bindings"),
            });
        let mut copies = 0;
        let n = instances.min(self.infos.len()).min(old.infos.len());
        for i in 0..n {
            let (new, was) = (&self.infos[i], &old.infos[i]);
            if new.vertices != was.vertices {
                continue;
            }
            let (start, end) = (new.vertices.start as u64, new.vertices.end as u64);
            if new.handles > 0
                && new.handles == was.handles
                && old.warps[i].bind == 0
                && old.instances[i].warp == 1
            {
                enc.copy_buffer_to_buffer(
                    &old.bound_buf,
                    start * 8,
                    &self.bound_buf,
                    start * 8,
                    (end - start) * 8,
                );
                self.warps[i].bind = 0;
                self.warp_params_dirty = true;
                copies += 1;
            }
            if let (Some(a), Some(b)) = (&old.lattice_states[i], &self.lattice_states[i])
                && lattice::keeps_binding(a, b)
                && old.lattices[i].bind == 0
            {
                enc.copy_buffer_to_buffer(
                    &old.coord_buf,
                    start * 16,
                    &self.coord_buf,
                    start * 16,
                    (end - start) * 16,
                );
                self.lattices[i].bind = 0;
                self.lattice_params_dirty = true;
                copies += 1;
            }
        }
        if copies > 0 {
            ctx.queue.submit([enc.finish()]);
        }
    }

    /// Uploads and dispatches of the last [`DeformBatch::encode`] (or [`DeformBatch::run`]).
    pub fn frame_stats(&self) -> FrameStats {
        self.stats
    }

    /// Byte offset of the tangent region in [`DeformBatch::output`] (and the rest buffer), or
    /// `None` when no mesh of the batch has tangents: vertex `v`'s tangent (xyz, handedness w,
    /// four `f32`) is at `offset + 16·v`, so `output.slice(offset..)` is a vertex buffer of
    /// `Float32x4` tangents indexed like the vertices.
    pub fn tangent_offset(&self) -> Option<u64> {
        self.tangent_base.map(|b| b as u64 * 16)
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
}

fn to_u32(n: usize) -> Result<u32, GpuError> {
    u32::try_from(n)
        .map_err(|_| GpuError::Invalid(format!("batch too large: {n} does not fit in 32 bits")))
}
