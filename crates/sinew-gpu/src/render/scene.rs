//! What a frame draws: lit meshes, overlay lines and points, and the scene that gathers them.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

use super::{Camera, TexturedGrid};
use crate::GpuContext;
#[cfg(doc)]
use crate::deform::GpuVertex;

/// A mesh to draw: a vertex buffer of [`GpuVertex`] (e.g. [`crate::DeformBatch::output`]) and an index buffer.
#[derive(Clone, Copy, Debug)]
pub struct DrawMesh<'a> {
    /// Vertex buffer ([`GpuVertex::LAYOUT`]).
    pub vertices: &'a wgpu::Buffer,
    /// Added to every index (the instance's first vertex in a batch).
    pub base_vertex: i32,
    /// `u32` index buffer (triangle list).
    pub indices: &'a wgpu::Buffer,
    /// Number of indices.
    pub index_count: u32,
    /// Model matrix applied when drawing (identity for model-space outputs).
    pub model: Mat4,
    /// Base colour, linear RGBA.
    pub color: [f32; 4],
}

/// One end of an overlay line.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct LineVertex {
    /// Position in the scene camera's space.
    pub position: [f32; 3],
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// An overlay point drawn as a square of `size` pixels (half-width).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct PointSprite {
    /// Position in the scene camera's space.
    pub position: [f32; 3],
    /// Half-width in pixels.
    pub size: f32,
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// Everything drawn in one frame.
pub struct Scene<'a> {
    /// Camera of the frame.
    pub camera: Camera,
    /// Lit meshes.
    pub meshes: &'a [DrawMesh<'a>],
    /// Textured grids, drawn before the meshes.
    pub grids: &'a [&'a TexturedGrid],
    /// Overlay line list (pairs of vertices), drawn on top.
    pub lines: &'a [LineVertex],
    /// Overlay points, drawn on top of the lines.
    pub points: &'a [PointSprite],
    /// Clear colour (linear RGBA); `None` keeps what the target holds (overlay passes).
    pub clear: Option<[f64; 4]>,
    /// Direction towards the light (world space).
    pub light_dir: Vec3,
    /// Ambient fraction in 0..1.
    pub ambient: f32,
}

impl<'a> Scene<'a> {
    /// An empty scene with a grey background and a light from the upper front left.
    pub fn new(camera: Camera) -> Self {
        Self {
            camera,
            meshes: &[],
            grids: &[],
            lines: &[],
            points: &[],
            clear: Some([0.08, 0.09, 0.11, 1.0]),
            light_dir: Vec3::new(-0.4, 0.8, 0.6).normalize(),
            ambient: 0.25,
        }
    }
}

/// A `u32` index buffer (also usable as a copy destination).
pub fn index_buffer(ctx: &GpuContext, indices: &[u32]) -> wgpu::Buffer {
    let pad = [0u32; 4];
    let contents: &[u32] = if indices.is_empty() { &pad } else { indices };
    ctx.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: bytemuck::cast_slice(contents),
            usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::COPY_DST,
        })
}
