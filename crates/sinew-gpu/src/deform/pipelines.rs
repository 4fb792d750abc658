//! The compute pipelines of the four stages (WGSL from the top-level `shaders/`), compiled once
//! per device and shared between batches.

use crate::GpuContext;

/// The compiled compute pipelines of the four stages (morph, skin, lattice, warp); build once
/// per device, share between batches.
#[derive(Clone, Debug)]
pub struct Deformers {
    pub(super) morph: wgpu::ComputePipeline,
    pub(super) skin: wgpu::ComputePipeline,
    pub(super) lattice: wgpu::ComputePipeline,
    pub(super) warp: wgpu::ComputePipeline,
}

/// WGSL source of a stage: the shared declarations followed by the stage's own file.
fn stage_source(stage: &str) -> String {
    let common = include_str!("../../../../shaders/common.wgsl");
    let body = match stage {
        "morph" => include_str!("../../../../shaders/morph.wgsl"),
        "skin" => include_str!("../../../../shaders/skin.wgsl"),
        "lattice" => include_str!("../../../../shaders/lattice.wgsl"),
        _ => include_str!("../../../../shaders/warp.wgsl"),
    };
    format!("{common}\n{body}")
}

impl Deformers {
    /// Compiles the morph, skin, lattice and warp pipelines on `ctx`'s device.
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
            warp: make("warp"),
        }
    }
}

/// One recorded stage of a batch: its pipeline and the bind group of its buffers.
pub(super) struct Stage {
    pub(super) pipeline: wgpu::ComputePipeline,
    pub(super) bind_group: wgpu::BindGroup,
}
