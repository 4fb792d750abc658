//! What a frame draws: lit meshes, overlay lines and points, and the scene that gathers them.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

use super::{Camera, GpuMaterial, TexturedGrid};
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
    /// Base colour, linear RGBA (multiplied with the material's, when there is one).
    pub color: [f32; 4],
    /// Material and static vertex attributes; `None`: flat `color`, lit from both sides
    /// (the look of meshes before materials).
    pub look: Option<MeshLook<'a>>,
}

/// A mesh's material and the vertex attributes (texture coordinates, colours, tangents) its
/// textures read, one [`super::VertexAttributes`] per vertex starting at the mesh's first
/// vertex (`base_vertex` of the deformed buffer is vertex 0 of the attributes).
#[derive(Clone, Copy)]
pub struct MeshLook<'a> {
    /// The material.
    pub material: &'a GpuMaterial,
    /// [`super::VertexAttributes`] buffer.
    pub attributes: &'a wgpu::Buffer,
    /// Centre of the mesh in the space of its vertices (blended meshes are sorted by it,
    /// back to front).
    pub center: Vec3,
}

impl std::fmt::Debug for MeshLook<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshLook")
            .field("alpha_mode", &self.material.alpha_mode)
            .field("center", &self.center)
            .finish()
    }
}

/// How meshes are shaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Shading {
    /// Directional light + ambient (the default).
    #[default]
    Lit,
    /// Base colour (factor × texture × vertex colour) + emissive, no lighting: what tests
    /// compare with textures.
    Unlit,
    /// The base colour texture's coordinates, wrapped into 0..1, 12 bits each: red = u's high
    /// 8 bits, green = v's high 8 bits, blue = u's low 4 bits × 16 + v's low 4 bits (bytes of
    /// the sRGB target). For tests that sample the texture where each pixel did.
    TexCoords,
}

/// A ground grid on a horizontal plane (e.g. at a model's feet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ground {
    /// Centre of the grid; its y is the plane's height.
    pub center: Vec3,
    /// Distance between grid lines (every fifth line is brighter).
    pub spacing: f32,
    /// Half the side of the square; the grid fades out towards it.
    pub extent: f32,
    /// Opacity in 0..1.
    pub opacity: f32,
}

impl Ground {
    /// A grid under the box `lo..hi` (at its lowest y, centred below it), lines at a round
    /// spacing (a power of ten times 1, 2 or 5) about a tenth of the box's largest side.
    pub fn under(lo: Vec3, hi: Vec3) -> Self {
        let size = (hi - lo).max_element().max(1e-3);
        let raw = size / 10.0;
        let p = 10f32.powf(raw.log10().floor());
        let spacing = [1.0, 2.0, 5.0, 10.0]
            .into_iter()
            .map(|k| k * p)
            .find(|s| *s >= raw)
            .unwrap_or(10.0 * p);
        let c = (lo + hi) * 0.5;
        Self {
            center: Vec3::new(c.x, lo.y, c.z),
            spacing,
            extent: size * 2.5,
            opacity: 1.0,
        }
    }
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
    /// How meshes are shaded.
    pub shading: Shading,
    /// Vertical background gradient (top, bottom; linear RGBA) drawn behind everything after
    /// the clear; `None`: just the clear colour.
    pub background: Option<[[f32; 4]; 2]>,
    /// Ground grid, drawn after the opaque meshes (depth tested).
    pub ground: Option<Ground>,
}

/// The default background gradient (linear RGBA): blue-grey above, darker below.
pub const BACKGROUND_GRADIENT: [[f32; 4]; 2] = [[0.20, 0.24, 0.30, 1.0], [0.035, 0.04, 0.05, 1.0]];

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
            shading: Shading::Lit,
            background: None,
            ground: None,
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
