//! Offscreen colour + depth targets and texture read-back to RGBA8 (for PNG capture).

use super::{DEPTH_FORMAT, OFFSCREEN_FORMAT, Renderer, Scene};
use crate::deform::map_and_read;
use crate::{GpuContext, GpuError};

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
