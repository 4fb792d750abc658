//! The MLS image warp on the GPU ([`GpuImageWarp`]): `sinew_deform::warp::ImageWarp`'s rule —
//! a regular grid over the image moved by MLS, its triangles rasterised, each covered pixel
//! centre sampling the source at the same barycentric point of the rest triangle, bilinearly,
//! uncovered pixels transparent black — with the grid moved by a [`DeformBatch`]'s warp stage
//! (the one MLS kernel, `shaders/warp.wgsl`) and rasterised by a render pass
//! (`shaders/image_warp.wgsl`) into an offscreen RGBA8 texture.
//!
//! Same definition as the CPU, term by term:
//! - the grid is the CPU warp's own ([`ImageWarp::rest_grid`], `(cells + 1)²` vertices over
//!   the pixels' outer edges), its triangles in the CPU's order (per cell `a b d`, `a d c`);
//! - pixel `(x, y)` has its centre at the integer point `(x, y)` (vertices are shifted by ½
//!   into framebuffer space, whose centres are at `x + ½`);
//! - coverage: the GPU's top-left rule is the CPU's half-open rule (left and top edges in),
//!   up to the rasteriser's sub-pixel snapping, so only pixel centres within about 1/256 px
//!   of a triangle edge may go to the neighbour triangle (and sample almost the same point);
//!   primitives in grid order, so where the grid folds the later triangle wins, as on the CPU;
//! - sampling: the rest position is interpolated linearly (the CPU's per-triangle affine map),
//!   clamped to `[0, W−1] × [0, H−1]` and filtered bilinearly in the shader with the CPU's
//!   8-bit fixed-point weights from exactly loaded texels (an `Rgba8Uint` source, no hardware
//!   filtering), written as `k / 255` into an `Rgba8Unorm` target (exact);
//! - differences left: the GPU evaluates the MLS weights per frame in f32 (the CPU in f64, once),
//!   and interpolation rounding may move a weight's fixed-point fraction by one step (one unit
//!   of a channel where neighbouring texels differ).
//!
//! The output texture also has an `Rgba8UnormSrgb` view ([`GpuImageWarp::output_view_srgb`])
//! for drawing the warped image as sRGB, e.g. on a rest quad through
//! [`crate::Renderer::create_grid_for_view`] (texel for texel at one texel per pixel).
//!
//! Per frame: [`GpuImageWarp::warp`] (or [`GpuImageWarp::encode`] into the caller's encoder)
//! uploads the targets, dispatches the warp stage over the grid and rasterises; nothing is
//! read back unless asked ([`GpuImageWarp::read_rgba`], [`GpuImageWarp::read_grid`]).

use glam::{Vec2, Vec3};
use sinew_deform::warp::ImageWarp;
use wgpu::util::DeviceExt;

use crate::{DeformBatch, Deformers, GpuContext, GpuError, MeshDesc, WarpDesc, read_texture_rgba};

/// Format of [`GpuImageWarp::output`] (linear bytes; view it as sRGB to display).
pub const IMAGE_WARP_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// An RGBA8 image warped on the GPU by MLS handles, pixel for pixel by the CPU
/// `ImageWarp`'s rule (see the module docs): source uploaded once, per frame one warp
/// dispatch over the grid vertices and one render pass.
pub struct GpuImageWarp {
    width: u32,
    height: u32,
    handles: usize,
    batch: DeformBatch,
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    rest: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    output: wgpu::Texture,
    view: wgpu::TextureView,
    view_srgb: wgpu::TextureView,
    _source: wgpu::Texture,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ImageParams {
    size: [f32; 2],
    _pad: [f32; 2],
}

impl GpuImageWarp {
    /// Uploads `rgba` (tightly packed RGBA8 rows of `warp`'s size, e.g. `RgbaImage::as_raw`)
    /// and builds the GPU twin of the CPU `warp`: its grid, MLS method, α and rest handles.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when `rgba` is not `width × height × 4` bytes, the image is
    /// larger than the device's textures, or what [`DeformBatch::new`] rejects.
    pub fn new(
        ctx: &GpuContext,
        deformers: &Deformers,
        warp: &ImageWarp,
        rgba: &[u8],
    ) -> Result<Self, GpuError> {
        let (width, height) = (warp.width(), warp.height());
        let _span = tracing::info_span!("gpu_image_warp_new", width, height).entered();
        let expected = width as usize * height as usize * 4;
        if rgba.len() != expected {
            return Err(GpuError::Invalid(format!(
                "image warp: a {width}x{height} image needs {expected} RGBA bytes, got {}",
                rgba.len()
            )));
        }
        let max = ctx.device.limits().max_texture_dimension_2d;
        if width > max || height > max {
            return Err(GpuError::Invalid(format!(
                "image warp: {width}x{height} exceeds the device's {max} texels per side"
            )));
        }
        let mls = warp.mls();
        let rest_grid = warp.rest_grid();
        let positions: Vec<Vec3> = rest_grid.iter().map(|p| p.extend(0.0)).collect();
        let normals = vec![Vec3::Z; positions.len()];
        let batch = DeformBatch::new(
            ctx,
            deformers,
            &[MeshDesc {
                positions: &positions,
                normals: &normals,
                tangents: None,
                morph: None,
                skin: None,
                lattice: None,
                warp: Some(WarpDesc {
                    method: mls.method(),
                    alpha: mls.alpha(),
                    rest_handles: mls.rest_handles(),
                }),
            }],
        )
        .map_err(|e| GpuError::Invalid(format!("image warp: {e}")))?;
        let device = &ctx.device;
        let extent = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let source = device.create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some("image_warp_source"),
                size: extent,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8Uint,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            rgba,
        );
        let output = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("image_warp_output"),
            size: extent,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: IMAGE_WARP_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[wgpu::TextureFormat::Rgba8UnormSrgb],
        });
        let view = output.create_view(&Default::default());
        let view_srgb = output.create_view(&wgpu::TextureViewDescriptor {
            format: Some(wgpu::TextureFormat::Rgba8UnormSrgb),
            ..Default::default()
        });
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("image_warp_params"),
            contents: bytemuck::bytes_of(&ImageParams {
                size: [width as f32, height as f32],
                _pad: [0.0; 2],
            }),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("image_warp"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Uint,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let source_view = source.create_view(&Default::default());
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("image_warp"),
            layout: &bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&source_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: params.as_entire_binding(),
                },
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("image_warp"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../../shaders/image_warp.wgsl").into(),
            ),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("image_warp"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        // Deformed positions straight from the batch output (GpuVertex: position at offset 0),
        // rest positions from a static buffer.
        let deformed_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<crate::GpuVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x4],
        };
        let rest_layout = wgpu::VertexBufferLayout {
            array_stride: 8,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![1 => Float32x2],
        };
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("image_warp"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(deformed_layout), Some(rest_layout)],
            },
            // Folded triangles turn over: no culling, as the CPU covers either winding.
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: IMAGE_WARP_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let rest_xy: Vec<[f32; 2]> = rest_grid.iter().map(|p| p.to_array()).collect();
        let rest = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("image_warp_rest"),
            contents: bytemuck::cast_slice(&rest_xy),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let tris = grid_triangles(warp.cells());
        let indices = crate::index_buffer(ctx, &tris);
        Ok(Self {
            width,
            height,
            handles: mls.handle_count(),
            batch,
            pipeline,
            bind_group,
            rest,
            indices,
            index_count: tris.len() as u32,
            output,
            view,
            view_srgb,
            _source: source,
        })
    }

    /// Image size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Rest handles of the warp.
    pub fn handle_count(&self) -> usize {
        self.handles
    }

    /// The batch that moves the grid (one instance; its output holds the deformed grid).
    pub fn batch(&self) -> &DeformBatch {
        &self.batch
    }

    /// Records the grid's warp dispatch for handle `targets` and the raster pass into
    /// `encoder` (not submitted).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the handle, as the CPU `ImageWarp::deform_grid` rejects
    /// it: a wrong count, or a target not finite or outside `[0, W−1] × [0, H−1]`.
    pub fn encode(
        &mut self,
        ctx: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        targets: &[Vec2],
    ) -> Result<(), GpuError> {
        let _span =
            tracing::trace_span!("gpu_image_warp", w = self.width, h = self.height).entered();
        let max = Vec2::new((self.width - 1) as f32, (self.height - 1) as f32);
        if let Some(i) = targets
            .iter()
            .position(|p| !(p.cmpge(Vec2::ZERO).all() && p.cmple(max).all()))
        {
            return Err(GpuError::Invalid(format!(
                "image warp: target handle {i} at ({}, {}) is outside the {}x{} image",
                targets[i].x, targets[i].y, self.width, self.height
            )));
        }
        self.batch
            .set_warp_targets(0, targets)
            .map_err(|e| GpuError::Invalid(format!("image warp: {e}")))?;
        self.batch.encode(ctx, encoder);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("image_warp"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &self.view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.batch.output().slice(..));
        pass.set_vertex_buffer(1, self.rest.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.index_count, 0, 0..1);
        Ok(())
    }

    /// [`GpuImageWarp::encode`] and submit (no wait).
    ///
    /// # Errors
    /// As [`GpuImageWarp::encode`].
    pub fn warp(&mut self, ctx: &GpuContext, targets: &[Vec2]) -> Result<(), GpuError> {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("image_warp"),
            });
        self.encode(ctx, &mut encoder, targets)?;
        ctx.queue.submit([encoder.finish()]);
        Ok(())
    }

    /// The warped image ([`IMAGE_WARP_FORMAT`], `COPY_SRC` and `TEXTURE_BINDING`).
    pub fn output(&self) -> &wgpu::Texture {
        &self.output
    }

    /// An `Rgba8UnormSrgb` view of the output, to draw the warped image as sRGB.
    pub fn output_view_srgb(&self) -> &wgpu::TextureView {
        &self.view_srgb
    }

    /// Reads the warped image back as tightly packed RGBA8 rows, top row first (waits for the
    /// GPU).
    ///
    /// # Errors
    /// [`GpuError::Readback`] when mapping fails.
    pub fn read_rgba(&self, ctx: &GpuContext) -> Result<Vec<u8>, GpuError> {
        read_texture_rgba(ctx, &self.output, self.width, self.height)
    }

    /// Reads the deformed grid vertices (xy) back (waits for the GPU).
    ///
    /// # Errors
    /// [`GpuError::Readback`] when mapping fails.
    pub fn read_grid(&self, ctx: &GpuContext) -> Result<Vec<Vec2>, GpuError> {
        let (p, _) = self.batch.read_back(ctx, 0)?;
        Ok(p.iter().map(|v| v.truncate()).collect())
    }
}

/// Triangle indices of a `cells × cells` grid of `(cells + 1)²` row-major vertices, in
/// `ImageWarp`'s order: per cell (row by row) `a b d` then `a d c` (`a` top left, `b` right of
/// it, `c` below it, `d` diagonal).
fn grid_triangles(cells: usize) -> Vec<u32> {
    let n = cells as u32 + 1;
    let mut out = Vec::with_capacity(cells * cells * 6);
    for j in 0..cells as u32 {
        for i in 0..cells as u32 {
            let a = j * n + i;
            let (b, c, d) = (a + 1, a + n, a + n + 1);
            out.extend([a, b, d, a, d, c]);
        }
    }
    out
}
