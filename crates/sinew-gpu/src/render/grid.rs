//! Textured 2D grids (warped images): their vertices, the uploaded grid and its creation.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::{Renderer, index_buffer};
use crate::{GpuContext, GpuError};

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
    pub(super) bind_group: wgpu::BindGroup,
    /// The grid's own texture (`None` when it draws a view made elsewhere,
    /// [`Renderer::create_grid_for_view`]).
    texture: Option<wgpu::Texture>,
    size: (u32, u32),
    pub(super) vertices: wgpu::Buffer,
    pub(super) indices: wgpu::Buffer,
    pub(super) index_count: u32,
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
        self.size
    }

    /// Replaces the grid's image with RGBA8 (sRGB) pixels of the same size, e.g. an image
    /// warped on the CPU and drawn on an undeformed grid.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when `rgba` is not `width × height × 4` bytes of the grid's image,
    /// or the grid draws a view it does not own ([`Renderer::create_grid_for_view`]).
    pub fn update_image(&self, ctx: &GpuContext, rgba: &[u8]) -> Result<(), GpuError> {
        let (width, height) = self.image_size();
        let Some(texture) = &self.texture else {
            return Err(GpuError::Invalid(
                "this grid draws a texture view made elsewhere; update that texture".into(),
            ));
        };
        if rgba.len() != width as usize * height as usize * 4 {
            return Err(GpuError::Invalid(format!(
                "grid image of {width}x{height} needs {} RGBA bytes, got {}",
                width as usize * height as usize * 4,
                rgba.len()
            )));
        }
        ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture,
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

impl Renderer {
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
        let mut grid = self.create_grid_for_view(ctx, &view, (width, height), vertices, indices)?;
        grid.texture = Some(texture);
        Ok(grid)
    }

    /// A grid drawing a texture view made elsewhere (filterable, sRGB for colour images), e.g.
    /// [`crate::GpuImageWarp::output_view_srgb`]: the image warped on the GPU. `size` is the
    /// view's size in pixels ([`TexturedGrid::image_size`]).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] when an index is out of range.
    pub fn create_grid_for_view(
        &self,
        ctx: &GpuContext,
        view: &wgpu::TextureView,
        size: (u32, u32),
        vertices: &[GridVertex],
        indices: &[u32],
    ) -> Result<TexturedGrid, GpuError> {
        if let Some(i) = indices.iter().position(|&i| i as usize >= vertices.len()) {
            return Err(GpuError::Invalid(format!(
                "grid index {i} = {} is outside {} vertices",
                indices[i],
                vertices.len()
            )));
        }
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("grid"),
            layout: &self.grid_bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(view),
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
            texture: None,
            size,
            vertices: vb,
            indices: ib,
            index_count: indices.len() as u32,
            vertex_count: vertices.len(),
        })
    }
}
