//! Forward renderer: lit meshes drawn straight from vertex buffers (deformer outputs),
//! overlay lines and point sprites, textured 2D grids; to a surface view or offscreen.

mod camera;
pub mod gltf;
mod grid;
mod material;
mod pipelines;
mod scene;
mod target;

pub use camera::{Camera, OrbitCamera};
pub use grid::{GridVertex, TexturedGrid};
pub use material::{
    AlphaMode, GpuMaterial, GpuTexture, MaterialDesc, SamplerDesc, TextureSlot, VertexAttributes,
    attribute_buffer,
};
pub use scene::{
    BACKGROUND_GRADIENT, DrawMesh, Ground, LineVertex, MeshLook, PointSprite, Scene, Shading,
    index_buffer,
};
pub use target::{OffscreenTarget, depth_view, read_texture_rgba};

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

use crate::GpuContext;

/// Depth format of every target.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Colour format of offscreen targets (sRGB, so PNGs look like the window).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const UNIFORM_STRIDE: u64 = 256;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
    eye: [f32; 4],
    viewport: [f32; 4],
    sky_top: [f32; 4],
    sky_bottom: [f32; 4],
    ground: [f32; 4],
    ground_extent: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MeshUniform {
    model: [[f32; 4]; 4],
    color: [f32; 4],
}

/// Growable buffer for per-frame data.
struct Dynamic {
    buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl Dynamic {
    fn new(ctx: &GpuContext, label: &'static str, usage: wgpu::BufferUsages, size: u64) -> Self {
        let usage = usage | wgpu::BufferUsages::COPY_DST;
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        });
        Self {
            buffer,
            usage,
            label,
        }
    }

    /// Makes room for `size` bytes; true when the buffer was re-created.
    fn reserve(&mut self, ctx: &GpuContext, size: u64) -> bool {
        if size <= self.buffer.size() {
            return false;
        }
        let size = size.next_power_of_two();
        self.buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(self.label),
            size,
            usage: self.usage,
            mapped_at_creation: false,
        });
        true
    }
}

/// Mesh pipelines by (blended, back faces culled).
struct MeshPipelines {
    opaque_two_sided: wgpu::RenderPipeline,
    opaque_culled: wgpu::RenderPipeline,
    blend_two_sided: wgpu::RenderPipeline,
    blend_culled: wgpu::RenderPipeline,
}

impl MeshPipelines {
    fn get(&self, blend: bool, cull: bool) -> &wgpu::RenderPipeline {
        match (blend, cull) {
            (false, false) => &self.opaque_two_sided,
            (false, true) => &self.opaque_culled,
            (true, false) => &self.blend_two_sided,
            (true, true) => &self.blend_culled,
        }
    }
}

/// Pipelines and per-frame buffers of the forward renderer, for one colour format.
pub struct Renderer {
    format: wgpu::TextureFormat,
    mesh_pipelines: MeshPipelines,
    sky_pipeline: wgpu::RenderPipeline,
    ground_pipeline: wgpu::RenderPipeline,
    legacy_material: GpuMaterial,
    default_attributes: Dynamic,
    order: Vec<(usize, f32)>,
    line_pipeline: wgpu::RenderPipeline,
    point_pipeline: wgpu::RenderPipeline,
    grid_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    globals_bg: wgpu::BindGroup,
    mesh_bgl: wgpu::BindGroupLayout,
    grid_bgl: wgpu::BindGroupLayout,
    mesh_uniforms: Dynamic,
    mesh_bg: wgpu::BindGroup,
    lines: Dynamic,
    points: Dynamic,
    sampler: wgpu::Sampler,
    staging: Vec<u8>,
}

impl Renderer {
    fn mesh_bind_group(
        ctx: &GpuContext,
        layout: &wgpu::BindGroupLayout,
        buffer: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("mesh"),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<MeshUniform>() as u64),
                }),
            }],
        })
    }

    /// The colour format the pipelines were built for.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Records the scene into `encoder`, clearing `color` and `depth` (both `width × height`).
    pub fn render(
        &mut self,
        ctx: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        color: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        (width, height): (u32, u32),
        scene: &Scene<'_>,
    ) {
        let _span = tracing::trace_span!("gpu_render", meshes = scene.meshes.len()).entered();
        let shading = match scene.shading {
            Shading::Lit => 0.0,
            Shading::Unlit => 1.0,
            Shading::TexCoords => 2.0,
        };
        let [sky_top, sky_bottom] = scene.background.unwrap_or([[0.0; 4]; 2]);
        let ground = scene.ground.unwrap_or(Ground {
            center: Vec3::ZERO,
            spacing: 1.0,
            extent: 1.0,
            opacity: 0.0,
        });
        let g = Globals {
            view_proj: scene.camera.view_proj().to_cols_array_2d(),
            light_dir: scene.light_dir.normalize_or(Vec3::Y).extend(0.0).to_array(),
            eye: scene.camera.eye.extend(1.0).to_array(),
            viewport: [
                width as f32,
                height as f32,
                scene.ambient.clamp(0.0, 1.0),
                shading,
            ],
            sky_top,
            sky_bottom,
            ground: [
                ground.center.x,
                ground.center.y,
                ground.center.z,
                ground.spacing.max(1e-6),
            ],
            ground_extent: [
                ground.extent.max(1e-6),
                ground.opacity.clamp(0.0, 1.0),
                0.0,
                0.0,
            ],
        };
        ctx.queue
            .write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        let need = UNIFORM_STRIDE * scene.meshes.len().max(1) as u64;
        if self.mesh_uniforms.reserve(ctx, need) {
            self.mesh_bg = Self::mesh_bind_group(ctx, &self.mesh_bgl, &self.mesh_uniforms.buffer);
        }
        // Meshes without a look read default attributes (white, uv 0) at the same vertex
        // indices as their deformed buffer.
        let attr_size = std::mem::size_of::<VertexAttributes>() as u64;
        let legacy_need = scene
            .meshes
            .iter()
            .filter(|m| m.look.is_none())
            .map(|m| {
                (m.vertices.size() / std::mem::size_of::<crate::GpuVertex>() as u64).max(1)
                    * attr_size
            })
            .max()
            .unwrap_or(0);
        if self.default_attributes.reserve(ctx, legacy_need) {
            let n = (self.default_attributes.buffer.size() / attr_size) as usize;
            let fill = vec![VertexAttributes::default(); n];
            ctx.queue.write_buffer(
                &self.default_attributes.buffer,
                0,
                bytemuck::cast_slice(&fill),
            );
        }
        // Draw order: opaque and masked meshes as given, then blended ones back to front.
        let view_proj = scene.camera.view_proj();
        self.order.clear();
        let mut blended = Vec::new();
        for (i, m) in scene.meshes.iter().enumerate() {
            match m.look {
                Some(l) if l.material.alpha_mode == AlphaMode::Blend => {
                    let c = view_proj * (m.model * l.center.extend(1.0));
                    blended.push((i, if c.w.abs() > 1e-9 { c.z / c.w } else { c.z }));
                }
                _ => self.order.push((i, 0.0)),
            }
        }
        blended.sort_by(|a, b| b.1.total_cmp(&a.1));
        let first_blend = self.order.len();
        self.order.extend(blended);
        self.staging.clear();
        self.staging.resize(need as usize, 0);
        for (i, m) in scene.meshes.iter().enumerate() {
            let u = MeshUniform {
                model: m.model.to_cols_array_2d(),
                color: m.color,
            };
            let at = i * UNIFORM_STRIDE as usize;
            self.staging[at..at + std::mem::size_of::<MeshUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&u));
        }
        ctx.queue
            .write_buffer(&self.mesh_uniforms.buffer, 0, &self.staging);
        if !scene.lines.is_empty() {
            let bytes: &[u8] = bytemuck::cast_slice(scene.lines);
            self.lines.reserve(ctx, bytes.len() as u64);
            ctx.queue.write_buffer(&self.lines.buffer, 0, bytes);
        }
        if !scene.points.is_empty() {
            let bytes: &[u8] = bytemuck::cast_slice(scene.points);
            self.points.reserve(ctx, bytes.len() as u64);
            ctx.queue.write_buffer(&self.points.buffer, 0, bytes);
        }
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: color,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: match scene.clear {
                        Some(c) => wgpu::LoadOp::Clear(wgpu::Color {
                            r: c[0],
                            g: c[1],
                            b: c[2],
                            a: c[3],
                        }),
                        None => wgpu::LoadOp::Load,
                    },
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: if scene.clear.is_some() {
                        wgpu::LoadOp::Clear(1.0)
                    } else {
                        wgpu::LoadOp::Load
                    },
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.globals_bg, &[]);
        if scene.background.is_some() {
            pass.set_pipeline(&self.sky_pipeline);
            pass.draw(0..3, 0..1);
        }
        if !scene.grids.is_empty() {
            pass.set_pipeline(&self.grid_pipeline);
            for grid in scene.grids {
                pass.set_bind_group(1, &grid.bind_group, &[]);
                pass.set_vertex_buffer(0, grid.vertices.slice(..));
                pass.set_index_buffer(grid.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..grid.index_count, 0, 0..1);
            }
        }
        for (k, &(i, _)) in self.order.iter().enumerate() {
            if k == first_blend && scene.ground.is_some() {
                // The ground after the opaque meshes (it blends over the background and is
                // hidden by the model), before the blended ones (seen through them).
                pass.set_pipeline(&self.ground_pipeline);
                pass.draw(0..6, 0..1);
            }
            let m = &scene.meshes[i];
            let (material, cull) = match &m.look {
                Some(l) => (l.material, !l.material.double_sided && !l.material.legacy),
                None => (&self.legacy_material, false),
            };
            let blend = material.alpha_mode == AlphaMode::Blend && !material.legacy;
            pass.set_pipeline(self.mesh_pipelines.get(blend, cull));
            pass.set_bind_group(1, &self.mesh_bg, &[(i as u64 * UNIFORM_STRIDE) as u32]);
            pass.set_bind_group(2, &material.bind_group, &[]);
            pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
            match &m.look {
                Some(l) => {
                    // The attributes start at the mesh's first vertex: offset the deformed
                    // buffer instead of the indices.
                    let stride = std::mem::size_of::<crate::GpuVertex>() as u64;
                    let offset = (m.base_vertex.max(0) as u64 * stride).min(m.vertices.size());
                    pass.set_vertex_buffer(0, m.vertices.slice(offset..));
                    pass.set_vertex_buffer(1, l.attributes.slice(..));
                    pass.draw_indexed(0..m.index_count, 0, 0..1);
                }
                None => {
                    pass.set_vertex_buffer(0, m.vertices.slice(..));
                    pass.set_vertex_buffer(1, self.default_attributes.buffer.slice(..));
                    pass.draw_indexed(0..m.index_count, m.base_vertex, 0..1);
                }
            }
        }
        if first_blend == self.order.len() && scene.ground.is_some() {
            pass.set_pipeline(&self.ground_pipeline);
            pass.draw(0..6, 0..1);
        }
        if !scene.lines.is_empty() {
            pass.set_pipeline(&self.line_pipeline);
            pass.set_vertex_buffer(0, self.lines.buffer.slice(..));
            pass.draw(0..scene.lines.len() as u32, 0..1);
        }
        if !scene.points.is_empty() {
            pass.set_pipeline(&self.point_pipeline);
            pass.set_vertex_buffer(0, self.points.buffer.slice(..));
            pass.draw(0..6, 0..scene.points.len() as u32);
        }
    }
}
