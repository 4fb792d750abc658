//! Forward renderer: lit meshes drawn straight from vertex buffers (deformer outputs),
//! overlay lines and point sprites, textured 2D grids; to a surface view or offscreen.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

use crate::deform::{GpuVertex, map_and_read};
use crate::{GpuContext, GpuError};

/// Depth format of every target.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Colour format of offscreen targets (sRGB, so PNGs look like the window).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const UNIFORM_STRIDE: u64 = 256;

/// View and projection of a frame.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// World → view.
    pub view: Mat4,
    /// View → clip (wgpu depth range 0..1).
    pub proj: Mat4,
    /// Eye position (for two-sided lighting).
    pub eye: Vec3,
}

impl Camera {
    /// World → clip.
    pub fn view_proj(&self) -> Mat4 {
        self.proj * self.view
    }

    /// A 2D camera mapping pixel coordinates `(0, 0)..(width, height)` (y down) to the target.
    pub fn pixels(width: f32, height: f32) -> Self {
        Self {
            view: Mat4::IDENTITY,
            proj: glam::camera::rh::proj::directx::orthographic(0.0, width, height, 0.0, -1.0, 1.0),
            eye: Vec3::new(width * 0.5, height * 0.5, 10.0),
        }
    }

    /// Projects a world point to pixel coordinates of a `width × height` target (y down);
    /// `None` behind the camera.
    pub fn project(&self, p: Vec3, width: f32, height: f32) -> Option<(f32, f32)> {
        let c = self.view_proj() * p.extend(1.0);
        if c.w <= 1e-6 {
            return None;
        }
        let ndc = c.truncate() / c.w;
        Some(((ndc.x * 0.5 + 0.5) * width, (0.5 - ndc.y * 0.5) * height))
    }
}

/// Orbit camera around a target: yaw about +Y, pitch above the horizon, distance.
#[derive(Clone, Copy, Debug)]
pub struct OrbitCamera {
    /// Point looked at.
    pub target: Vec3,
    /// Distance from the target.
    pub distance: f32,
    /// Rotation about +Y, radians.
    pub yaw: f32,
    /// Elevation, radians (clamped to ±1.5).
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// A camera that frames the box `min..max` from the front (+Z), slightly above.
    pub fn framing(min: Vec3, max: Vec3) -> Self {
        let radius = ((max - min).length() * 0.5).max(1e-3);
        let fov_y = 45f32.to_radians();
        Self {
            target: (min + max) * 0.5,
            distance: radius / (fov_y * 0.5).sin() * 1.05,
            yaw: 0.0,
            pitch: 0.25,
            fov_y,
        }
    }

    /// Rotates by mouse-like deltas (radians).
    pub fn orbit(&mut self, d_yaw: f32, d_pitch: f32) {
        self.yaw += d_yaw;
        self.pitch = (self.pitch + d_pitch).clamp(-1.5, 1.5);
    }

    /// Multiplies the distance by `factor` (zoom).
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance * factor).max(1e-3);
    }

    /// Eye position.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(sy * cp, sp, cy * cp)
    }

    /// The camera for a target of the given aspect ratio (width / height).
    pub fn camera(&self, aspect: f32) -> Camera {
        let eye = self.eye();
        let near = (self.distance * 0.01).max(1e-4);
        Camera {
            view: glam::camera::rh::view::look_at_mat4(eye, self.target, Vec3::Y),
            proj: glam::camera::rh::proj::directx::perspective(
                self.fov_y,
                aspect.max(1e-3),
                near,
                self.distance * 10.0 + 10.0,
            ),
            eye,
        }
    }
}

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

/// A vertex of a textured 2D grid.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GridVertex {
    /// Position in the scene camera's space (z = 0).
    pub position: [f32; 2],
    /// Texture coordinate.
    pub uv: [f32; 2],
}

/// A textured triangle grid (a warped image): texture, vertices (updatable), indices.
pub struct TexturedGrid {
    bind_group: wgpu::BindGroup,
    texture: wgpu::Texture,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    vertex_count: usize,
}

impl TexturedGrid {
    /// Replaces the grid's vertex positions/uvs (same count as at creation).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when the count differs.
    pub fn update(&self, ctx: &GpuContext, vertices: &[GridVertex]) -> Result<(), GpuError> {
        if vertices.len() != self.vertex_count {
            return Err(GpuError::Invalid(format!(
                "grid has {} vertices, got {}",
                self.vertex_count,
                vertices.len()
            )));
        }
        ctx.queue
            .write_buffer(&self.vertices, 0, bytemuck::cast_slice(vertices));
        Ok(())
    }

    /// Size of the grid's image in pixels.
    pub fn image_size(&self) -> (u32, u32) {
        (self.texture.width(), self.texture.height())
    }

    /// Replaces the grid's image with RGBA8 (sRGB) pixels of the same size, e.g. an image
    /// warped on the CPU and drawn on an undeformed grid.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when `rgba` is not `width × height × 4` bytes of the grid's image.
    pub fn update_image(&self, ctx: &GpuContext, rgba: &[u8]) -> Result<(), GpuError> {
        let (width, height) = self.image_size();
        if rgba.len() != width as usize * height as usize * 4 {
            return Err(GpuError::Invalid(format!(
                "grid image of {width}x{height} needs {} RGBA bytes, got {}",
                width as usize * height as usize * 4,
                rgba.len()
            )));
        }
        ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(width * 4),
                rows_per_image: Some(height),
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        Ok(())
    }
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

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
    eye: [f32; 4],
    viewport: [f32; 4],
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

/// Pipelines and per-frame buffers of the forward renderer, for one colour format.
pub struct Renderer {
    format: wgpu::TextureFormat,
    mesh_pipeline: wgpu::RenderPipeline,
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
    /// Builds the pipelines for colour targets of `format`.
    pub fn new(ctx: &GpuContext, format: wgpu::TextureFormat) -> Self {
        let device = &ctx.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("render"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../shaders/render.wgsl").into()),
        });
        let uniform_entry = |dynamic: bool| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: None,
            },
            count: None,
        };
        let globals_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[uniform_entry(false)],
        });
        let mesh_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("mesh"),
            entries: &[uniform_entry(true)],
        });
        let grid_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("grid"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let layout = |second: Option<&wgpu::BindGroupLayout>| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: None,
                bind_group_layouts: &[Some(&globals_bgl), second],
                immediate_size: 0,
            })
        };
        let mesh_layout = layout(Some(&mesh_bgl));
        let plain_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&globals_bgl)],
            immediate_size: 0,
        });
        let grid_layout = layout(Some(&grid_bgl));
        let pipeline = |label: &str,
                        layout: &wgpu::PipelineLayout,
                        vs: &str,
                        fs: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        topology: wgpu::PrimitiveTopology,
                        depth: (bool, wgpu::CompareFunction)| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth.0),
                    depth_compare: Some(depth.1),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_pipeline = pipeline(
            "mesh",
            &mesh_layout,
            "vs_mesh",
            "fs_mesh",
            &[Some(GpuVertex::LAYOUT)],
            wgpu::PrimitiveTopology::TriangleList,
            (true, wgpu::CompareFunction::Less),
        );
        let line_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<LineVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
        };
        let line_pipeline = pipeline(
            "lines",
            &plain_layout,
            "vs_line",
            "fs_color",
            &[Some(line_layout)],
            wgpu::PrimitiveTopology::LineList,
            (false, wgpu::CompareFunction::Always),
        );
        let point_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<PointSprite>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32, 2 => Float32x4],
        };
        let point_pipeline = pipeline(
            "points",
            &plain_layout,
            "vs_point",
            "fs_color",
            &[Some(point_layout)],
            wgpu::PrimitiveTopology::TriangleList,
            (false, wgpu::CompareFunction::Always),
        );
        let grid_vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<GridVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2],
        };
        let grid_pipeline = pipeline(
            "grid",
            &grid_layout,
            "vs_grid",
            "fs_grid",
            &[Some(grid_vertex_layout)],
            wgpu::PrimitiveTopology::TriangleList,
            (true, wgpu::CompareFunction::LessEqual),
        );

        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let globals_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &globals_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let mesh_uniforms = Dynamic::new(
            ctx,
            "mesh_uniforms",
            wgpu::BufferUsages::UNIFORM,
            UNIFORM_STRIDE * 16,
        );
        let mesh_bg = Self::mesh_bind_group(ctx, &mesh_bgl, &mesh_uniforms.buffer);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("grid"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self {
            format,
            mesh_pipeline,
            line_pipeline,
            point_pipeline,
            grid_pipeline,
            globals,
            globals_bg,
            mesh_bgl,
            grid_bgl,
            mesh_uniforms,
            mesh_bg,
            lines: Dynamic::new(ctx, "lines", wgpu::BufferUsages::VERTEX, 4096),
            points: Dynamic::new(ctx, "points", wgpu::BufferUsages::VERTEX, 4096),
            sampler,
            staging: Vec::new(),
        }
    }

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

    /// Uploads an RGBA8 (sRGB) image and a grid over it.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when `rgba` is not `width × height × 4` bytes or an index is out of range.
    pub fn create_grid(
        &self,
        ctx: &GpuContext,
        rgba: &[u8],
        width: u32,
        height: u32,
        vertices: &[GridVertex],
        indices: &[u32],
    ) -> Result<TexturedGrid, GpuError> {
        if rgba.len() != (width as usize) * (height as usize) * 4 || width == 0 || height == 0 {
            return Err(GpuError::Invalid(format!(
                "image of {width}x{height} needs {} RGBA bytes, got {}",
                width as usize * height as usize * 4,
                rgba.len()
            )));
        }
        if let Some(i) = indices.iter().position(|&i| i as usize >= vertices.len()) {
            return Err(GpuError::Invalid(format!(
                "grid index {i} = {} is outside {} vertices",
                indices[i],
                vertices.len()
            )));
        }
        let texture = ctx.device.create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some("grid_image"),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8UnormSrgb,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            rgba,
        );
        let view = texture.create_view(&Default::default());
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("grid"),
            layout: &self.grid_bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        let vb = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("grid_vertices"),
                contents: bytemuck::cast_slice(vertices),
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            });
        let ib = index_buffer(ctx, indices);
        Ok(TexturedGrid {
            bind_group,
            texture,
            vertices: vb,
            indices: ib,
            index_count: indices.len() as u32,
            vertex_count: vertices.len(),
        })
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
        let g = Globals {
            view_proj: scene.camera.view_proj().to_cols_array_2d(),
            light_dir: scene.light_dir.normalize_or(Vec3::Y).extend(0.0).to_array(),
            eye: scene.camera.eye.extend(1.0).to_array(),
            viewport: [
                width as f32,
                height as f32,
                scene.ambient.clamp(0.0, 1.0),
                0.0,
            ],
        };
        ctx.queue
            .write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        let need = UNIFORM_STRIDE * scene.meshes.len().max(1) as u64;
        if self.mesh_uniforms.reserve(ctx, need) {
            self.mesh_bg = Self::mesh_bind_group(ctx, &self.mesh_bgl, &self.mesh_uniforms.buffer);
        }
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
        if !scene.grids.is_empty() {
            pass.set_pipeline(&self.grid_pipeline);
            for grid in scene.grids {
                pass.set_bind_group(1, &grid.bind_group, &[]);
                pass.set_vertex_buffer(0, grid.vertices.slice(..));
                pass.set_index_buffer(grid.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..grid.index_count, 0, 0..1);
            }
        }
        if !scene.meshes.is_empty() {
            pass.set_pipeline(&self.mesh_pipeline);
            for (i, m) in scene.meshes.iter().enumerate() {
                pass.set_bind_group(1, &self.mesh_bg, &[(i as u64 * UNIFORM_STRIDE) as u32]);
                pass.set_vertex_buffer(0, m.vertices.slice(..));
                pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..m.index_count, m.base_vertex, 0..1);
            }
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

/// Creates a depth texture view of the given size.
pub fn depth_view(ctx: &GpuContext, width: u32, height: u32) -> wgpu::TextureView {
    ctx.device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d {
                width: width.max(1),
                height: height.max(1),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

/// An offscreen colour + depth target that can be read back as RGBA8 (sRGB).
pub struct OffscreenTarget {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    depth: wgpu::TextureView,
    width: u32,
    height: u32,
}

impl OffscreenTarget {
    /// Creates a `width × height` target in [`OFFSCREEN_FORMAT`].
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for a zero or too large size.
    pub fn new(ctx: &GpuContext, width: u32, height: u32) -> Result<Self, GpuError> {
        let max = ctx.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(GpuError::Invalid(format!(
                "offscreen size {width}x{height} must be within 1..={max}"
            )));
        }
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("offscreen"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: OFFSCREEN_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        Ok(Self {
            texture,
            view,
            depth: depth_view(ctx, width, height),
            width,
            height,
        })
    }

    /// Size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Colour view to render into.
    pub fn view(&self) -> &wgpu::TextureView {
        &self.view
    }

    /// Depth view to render with.
    pub fn depth(&self) -> &wgpu::TextureView {
        &self.depth
    }

    /// Renders `scene` (after whatever `prepare` records, e.g. deformer dispatches) and submits.
    pub fn render(
        &self,
        ctx: &GpuContext,
        renderer: &mut Renderer,
        scene: &Scene<'_>,
        prepare: impl FnOnce(&mut wgpu::CommandEncoder),
    ) {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("offscreen"),
            });
        prepare(&mut encoder);
        renderer.render(
            ctx,
            &mut encoder,
            &self.view,
            &self.depth,
            (self.width, self.height),
            scene,
        );
        ctx.queue.submit([encoder.finish()]);
    }

    /// Reads the colour target back as tightly packed RGBA8 rows, top row first.
    ///
    /// # Errors
    /// [`GpuError::Readback`] when mapping fails.
    pub fn read_rgba(&self, ctx: &GpuContext) -> Result<Vec<u8>, GpuError> {
        read_texture_rgba(ctx, &self.texture, self.width, self.height)
    }
}

/// Reads an RGBA8/BGRA8 texture (`COPY_SRC`) back as RGBA8 rows (BGRA is swizzled).
///
/// # Errors
/// [`GpuError::Readback`] when mapping fails.
pub fn read_texture_rgba(
    ctx: &GpuContext,
    texture: &wgpu::Texture,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, GpuError> {
    let row = width * 4;
    let padded =
        row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("texture_readback"),
        size: padded as u64 * height as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    enc.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &staging,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    ctx.queue.submit([enc.finish()]);
    let data: Vec<u8> = map_and_read(ctx, &staging, "colour target")?;
    let bgra = matches!(
        texture.format(),
        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
    );
    let mut out = Vec::with_capacity((row * height) as usize);
    for y in 0..height as usize {
        let line = &data[y * padded as usize..y * padded as usize + row as usize];
        if bgra {
            out.extend(line.chunks_exact(4).flat_map(|p| [p[2], p[1], p[0], p[3]]));
        } else {
            out.extend_from_slice(line);
        }
    }
    Ok(out)
}
