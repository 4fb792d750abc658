//! Pipeline setup: the render shader module, bind group layouts and the mesh, line, point and
//! grid pipelines of a [`Renderer`].

use super::material::material_layout;
use super::{
    DEPTH_FORMAT, Dynamic, Globals, GpuMaterial, GridVertex, LineVertex, MaterialDesc,
    MeshPipelines, PointSprite, Renderer, UNIFORM_STRIDE, VertexAttributes,
};
use crate::GpuContext;
use crate::deform::GpuVertex;

impl Renderer {
    /// Builds the pipelines for colour targets of `format`.
    pub fn new(ctx: &GpuContext, format: wgpu::TextureFormat) -> Self {
        let device = &ctx.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("render"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../../../shaders/render.wgsl").into(),
            ),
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
        let material_bgl = material_layout(device);
        let mesh_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh"),
            bind_group_layouts: &[Some(&globals_bgl), Some(&mesh_bgl), Some(&material_bgl)],
            immediate_size: 0,
        });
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
                        depth: (bool, wgpu::CompareFunction),
                        cull_mode: Option<wgpu::Face>| {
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
                    cull_mode,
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
        let mesh = |label: &str, blend: bool, cull: bool| {
            pipeline(
                label,
                &mesh_layout,
                "vs_mesh",
                "fs_mesh",
                &[Some(GpuVertex::LAYOUT), Some(VertexAttributes::LAYOUT)],
                wgpu::PrimitiveTopology::TriangleList,
                // Blended meshes are depth tested but do not hide what is drawn after them.
                (!blend, wgpu::CompareFunction::Less),
                cull.then_some(wgpu::Face::Back),
            )
        };
        let mesh_pipelines = MeshPipelines {
            opaque_two_sided: mesh("mesh", false, false),
            opaque_culled: mesh("mesh_culled", false, true),
            blend_two_sided: mesh("mesh_blend", true, false),
            blend_culled: mesh("mesh_blend_culled", true, true),
        };
        let sky_pipeline = pipeline(
            "sky",
            &plain_layout,
            "vs_sky",
            "fs_sky",
            &[],
            wgpu::PrimitiveTopology::TriangleList,
            (false, wgpu::CompareFunction::Always),
            None,
        );
        let ground_pipeline = pipeline(
            "ground",
            &plain_layout,
            "vs_ground",
            "fs_ground",
            &[],
            wgpu::PrimitiveTopology::TriangleList,
            (false, wgpu::CompareFunction::LessEqual),
            None,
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
            None,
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
            None,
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
            None,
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
        let legacy_material = GpuMaterial::build(ctx, &MaterialDesc::default(), true)
            .expect("the default material is valid");
        Self {
            format,
            mesh_pipelines,
            sky_pipeline,
            ground_pipeline,
            legacy_material,
            default_attributes: Dynamic::new(
                ctx,
                "default_attributes",
                wgpu::BufferUsages::VERTEX,
                0,
            ),
            order: Vec::new(),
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
}
