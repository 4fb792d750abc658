//! Materials of the forward renderer: textures (RGBA8, sRGB or linear, with CPU-built mipmaps
//! and their sampler), a material's factors and textures in one bind group, and the static
//! per-vertex attributes (texture coordinates, vertex colour, tangent) drawn beside a deformed
//! vertex buffer.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use crate::{GpuContext, GpuError};

/// How a material's alpha is used (glTF's alpha modes).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha ignored: fully opaque.
    #[default]
    Opaque,
    /// Fragments with alpha below the cutoff are discarded; the rest are opaque.
    Mask(f32),
    /// Blended over what is behind; drawn after the opaque meshes, back to front.
    Blend,
}

/// How a texture is sampled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerDesc {
    /// Magnification filter.
    pub mag: wgpu::FilterMode,
    /// Minification filter.
    pub min: wgpu::FilterMode,
    /// Filter between mip levels; `None`: level 0 only (no mipmaps are built).
    pub mipmap: Option<wgpu::MipmapFilterMode>,
    /// Address mode along u.
    pub wrap_u: wgpu::AddressMode,
    /// Address mode along v.
    pub wrap_v: wgpu::AddressMode,
}

impl Default for SamplerDesc {
    /// Linear filters, trilinear mipmaps, repeat.
    fn default() -> Self {
        Self {
            mag: wgpu::FilterMode::Linear,
            min: wgpu::FilterMode::Linear,
            mipmap: Some(wgpu::MipmapFilterMode::Linear),
            wrap_u: wgpu::AddressMode::Repeat,
            wrap_v: wgpu::AddressMode::Repeat,
        }
    }
}

/// An uploaded texture with its sampler. Create it once and share it (`Arc`) between every
/// material and instance that draws it.
pub struct GpuTexture {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    sampler: wgpu::Sampler,
}

fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(l: f32) -> u8 {
    let l = l.clamp(0.0, 1.0);
    let s = if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// The next mip level of an RGBA8 image: 2×2 box filter (odd edges repeat their last texel),
/// colour channels averaged in linear light when `srgb`, alpha always linear.
pub fn downsample(width: u32, height: u32, rgba: &[u8], srgb: bool) -> (u32, u32, Vec<u8>) {
    let (w2, h2) = ((width / 2).max(1), (height / 2).max(1));
    let mut out = vec![0u8; (w2 * h2 * 4) as usize];
    let at = |x: u32, y: u32| ((y.min(height - 1) * width + x.min(width - 1)) * 4) as usize;
    for y in 0..h2 {
        for x in 0..w2 {
            let src = [
                at(2 * x, 2 * y),
                at(2 * x + 1, 2 * y),
                at(2 * x, 2 * y + 1),
                at(2 * x + 1, 2 * y + 1),
            ];
            let o = ((y * w2 + x) * 4) as usize;
            for c in 0..4 {
                if srgb && c < 3 {
                    let l: f32 = src.iter().map(|&s| srgb_to_linear(rgba[s + c])).sum();
                    out[o + c] = linear_to_srgb(l * 0.25);
                } else {
                    let s: u32 = src.iter().map(|&s| rgba[s + c] as u32).sum();
                    out[o + c] = ((s + 2) / 4) as u8;
                }
            }
        }
    }
    (w2, h2, out)
}

impl GpuTexture {
    /// Uploads `width × height` RGBA8 pixels (top row first). `srgb`: colour data (base
    /// colour, emissive), sampled as linear values; otherwise the bytes are linear (normal
    /// maps). A full mip chain is built on the CPU when the sampler uses mipmaps.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an empty image, a byte count other than `width · height · 4`,
    /// or a side above the device's limit.
    pub fn from_rgba8(
        ctx: &GpuContext,
        label: &str,
        (width, height): (u32, u32),
        rgba: &[u8],
        srgb: bool,
        sampler: &SamplerDesc,
    ) -> Result<Self, GpuError> {
        let _span = tracing::debug_span!("gpu_texture", label, width, height).entered();
        let max = ctx.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(GpuError::Invalid(format!(
                "texture {label}: size {width}x{height} must be within 1..={max}"
            )));
        }
        if rgba.len() != width as usize * height as usize * 4 {
            return Err(GpuError::Invalid(format!(
                "texture {label}: {width}x{height} needs {} RGBA bytes, got {}",
                width as usize * height as usize * 4,
                rgba.len()
            )));
        }
        let mut levels = vec![(width, height, rgba.to_vec())];
        if sampler.mipmap.is_some() {
            while let Some((w, h, px)) = levels.last()
                && (*w > 1 || *h > 1)
            {
                let next = downsample(*w, *h, px, srgb);
                levels.push(next);
            }
        }
        let mut data = Vec::with_capacity(rgba.len() * 4 / 3 + 16);
        for (_, _, px) in &levels {
            data.extend_from_slice(px);
        }
        let format = if srgb {
            wgpu::TextureFormat::Rgba8UnormSrgb
        } else {
            wgpu::TextureFormat::Rgba8Unorm
        };
        let texture = ctx.device.create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: levels.len() as u32,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &data,
        );
        let view = texture.create_view(&Default::default());
        let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some(label),
            address_mode_u: sampler.wrap_u,
            address_mode_v: sampler.wrap_v,
            mag_filter: sampler.mag,
            min_filter: sampler.min,
            mipmap_filter: sampler.mipmap.unwrap_or(wgpu::MipmapFilterMode::Nearest),
            lod_max_clamp: if sampler.mipmap.is_some() { 32.0 } else { 0.0 },
            ..Default::default()
        });
        Ok(Self {
            texture,
            view,
            sampler,
        })
    }

    /// A 1×1 texture of one RGBA8 value (the stand-in for a material without that texture).
    pub fn solid(ctx: &GpuContext, label: &str, rgba: [u8; 4], srgb: bool) -> Self {
        Self::from_rgba8(
            ctx,
            label,
            (1, 1),
            &rgba,
            srgb,
            &SamplerDesc {
                mipmap: None,
                ..Default::default()
            },
        )
        .expect("a 1x1 texture is valid")
    }

    /// Size of level 0 in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.texture.width(), self.texture.height())
    }

    /// Number of mip levels.
    pub fn mip_levels(&self) -> u32 {
        self.texture.mip_level_count()
    }
}

/// A texture a material reads, and which texture coordinate set (0 or 1) it reads it with.
#[derive(Clone, Copy)]
pub struct TextureSlot<'a> {
    /// The texture.
    pub texture: &'a GpuTexture,
    /// `TEXCOORD_n` set (0 or 1; the vertex attributes carry two).
    pub texcoord: u32,
}

/// What a material is made of (glTF metallic-roughness, the parts the renderer draws).
#[derive(Clone, Copy)]
pub struct MaterialDesc<'a> {
    /// Name for messages and labels.
    pub name: &'a str,
    /// Base colour factor, linear RGBA.
    pub base_color: [f32; 4],
    /// Base colour texture (sRGB).
    pub base_color_texture: Option<TextureSlot<'a>>,
    /// Tangent-space normal map (linear) and its xy scale.
    pub normal_texture: Option<(TextureSlot<'a>, f32)>,
    /// Emissive factor, linear RGB.
    pub emissive: [f32; 3],
    /// Emissive texture (sRGB).
    pub emissive_texture: Option<TextureSlot<'a>>,
    /// Metalness in 0..1.
    pub metallic: f32,
    /// Roughness in 0..1.
    pub roughness: f32,
    /// Alpha mode.
    pub alpha_mode: AlphaMode,
    /// Draw back faces too (lit with the flipped normal); otherwise they are culled.
    pub double_sided: bool,
}

impl Default for MaterialDesc<'_> {
    /// White, rough, dielectric, opaque, single-sided, no textures.
    fn default() -> Self {
        Self {
            name: "material",
            base_color: [1.0; 4],
            base_color_texture: None,
            normal_texture: None,
            emissive: [0.0; 3],
            emissive_texture: None,
            metallic: 0.0,
            roughness: 1.0,
            alpha_mode: AlphaMode::Opaque,
            double_sided: false,
        }
    }
}

/// Alpha handling codes shared with the shader (`MaterialUniform::params.y`).
pub(super) const ALPHA_OPAQUE: f32 = 0.0;
pub(super) const ALPHA_MASK: f32 = 1.0;
pub(super) const ALPHA_BLEND: f32 = 2.0;
/// Meshes drawn without a material: alpha of the mesh colour kept, two-sided lighting facing
/// the eye (the renderer's behaviour before materials).
pub(super) const ALPHA_LEGACY: f32 = 3.0;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct MaterialUniform {
    pub base_color: [f32; 4],
    /// rgb emissive, w normal scale.
    pub emissive: [f32; 4],
    /// x alpha cutoff, y alpha mode, z metallic, w roughness.
    pub params: [f32; 4],
    /// x base texcoord set, y normal set, z emissive set, w 1 when a normal map is bound.
    pub sets: [u32; 4],
}

/// A material ready to draw: its bind group, alpha mode and sidedness.
pub struct GpuMaterial {
    pub(super) bind_group: wgpu::BindGroup,
    /// Alpha mode (chooses the pipeline and the draw order).
    pub alpha_mode: AlphaMode,
    /// Whether back faces are drawn.
    pub double_sided: bool,
    pub(super) legacy: bool,
}

/// The bind group layout of materials (group 2). wgpu deduplicates layouts with equal
/// entries, so the renderer's pipelines and every material's bind group agree.
pub(super) fn material_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let tex = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    };
    let samp = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        count: None,
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("material"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            tex(1),
            samp(2),
            tex(3),
            samp(4),
            tex(5),
            samp(6),
        ],
    })
}

impl GpuMaterial {
    /// Uploads a material (its factors; the textures are referenced, not copied).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the material for a non-finite factor, a negative alpha
    /// cutoff, or a texture coordinate set other than 0 or 1.
    pub fn new(ctx: &GpuContext, desc: &MaterialDesc<'_>) -> Result<Self, GpuError> {
        Self::build(ctx, desc, false)
    }

    pub(super) fn build(
        ctx: &GpuContext,
        desc: &MaterialDesc<'_>,
        legacy: bool,
    ) -> Result<Self, GpuError> {
        let bad = |m: String| GpuError::Invalid(format!("material {:?}: {m}", desc.name));
        let scalars = [desc.metallic, desc.roughness];
        let mut factors = desc.base_color.iter().chain(&desc.emissive).chain(&scalars);
        if factors.any(|v| !v.is_finite()) {
            return Err(bad("a factor is not finite".into()));
        }
        let (cutoff, mode) = match desc.alpha_mode {
            _ if legacy => (0.0, ALPHA_LEGACY),
            AlphaMode::Opaque => (0.0, ALPHA_OPAQUE),
            AlphaMode::Mask(c) if c.is_finite() && c >= 0.0 => (c, ALPHA_MASK),
            AlphaMode::Mask(c) => return Err(bad(format!("alpha cutoff {c} is not >= 0"))),
            AlphaMode::Blend => (0.0, ALPHA_BLEND),
        };
        let slots = [
            desc.base_color_texture,
            desc.normal_texture.map(|n| n.0),
            desc.emissive_texture,
        ];
        for (s, what) in slots.iter().zip(["base colour", "normal", "emissive"]) {
            if let Some(s) = s
                && s.texcoord > 1
            {
                return Err(bad(format!(
                    "{what} texture reads TEXCOORD_{}; only sets 0 and 1 are drawn",
                    s.texcoord
                )));
            }
        }
        let scale = desc.normal_texture.map_or(1.0, |n| n.1);
        if !scale.is_finite() {
            return Err(bad("normal scale is not finite".into()));
        }
        let u = MaterialUniform {
            base_color: desc.base_color,
            emissive: [desc.emissive[0], desc.emissive[1], desc.emissive[2], scale],
            params: [
                cutoff,
                mode,
                desc.metallic.clamp(0.0, 1.0),
                desc.roughness.clamp(0.0, 1.0),
            ],
            sets: [
                slots[0].map_or(0, |s| s.texcoord),
                slots[1].map_or(0, |s| s.texcoord),
                slots[2].map_or(0, |s| s.texcoord),
                u32::from(desc.normal_texture.is_some()),
            ],
        };
        let buffer = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("material"),
                contents: bytemuck::bytes_of(&u),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let white;
        let flat;
        let base = match desc.base_color_texture {
            Some(s) => s.texture,
            None => {
                white = GpuTexture::solid(ctx, "white", [255; 4], true);
                &white
            }
        };
        let normal = match desc.normal_texture {
            Some((s, _)) => s.texture,
            None => {
                flat = GpuTexture::solid(ctx, "flat_normal", [128, 128, 255, 255], false);
                &flat
            }
        };
        let emissive = desc.emissive_texture.map_or(base, |s| s.texture);
        let layout = material_layout(&ctx.device);
        let entries = [
            wgpu::BindGroupEntry {
                binding: 0,
                resource: buffer.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(&base.view),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: wgpu::BindingResource::Sampler(&base.sampler),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: wgpu::BindingResource::TextureView(&normal.view),
            },
            wgpu::BindGroupEntry {
                binding: 4,
                resource: wgpu::BindingResource::Sampler(&normal.sampler),
            },
            wgpu::BindGroupEntry {
                binding: 5,
                resource: wgpu::BindingResource::TextureView(&emissive.view),
            },
            wgpu::BindGroupEntry {
                binding: 6,
                resource: wgpu::BindingResource::Sampler(&emissive.sampler),
            },
        ];
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(desc.name),
            layout: &layout,
            entries: &entries,
        });
        Ok(Self {
            bind_group,
            alpha_mode: desc.alpha_mode,
            double_sided: desc.double_sided,
            legacy,
        })
    }
}

/// Static per-vertex attributes drawn beside a deformed [`crate::GpuVertex`] buffer: two
/// texture coordinate sets, a vertex colour (linear RGBA) and a tangent (xyz, handedness w).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct VertexAttributes {
    /// `TEXCOORD_0`.
    pub uv0: [f32; 2],
    /// `TEXCOORD_1` (or a copy of set 0).
    pub uv1: [f32; 2],
    /// `COLOR_0`, linear RGBA (white without one).
    pub color: [f32; 4],
    /// Rest tangent (xyz, handedness w); re-orthogonalised against the deformed normal in the
    /// shader.
    pub tangent: [f32; 4],
}

impl Default for VertexAttributes {
    fn default() -> Self {
        Self {
            uv0: [0.0; 2],
            uv1: [0.0; 2],
            color: [1.0; 4],
            tangent: [1.0, 0.0, 0.0, 1.0],
        }
    }
}

impl VertexAttributes {
    /// The wgpu vertex layout: uv0, uv1, colour, tangent at locations 2..=5.
    pub const LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<VertexAttributes>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &wgpu::vertex_attr_array![2 => Float32x2, 3 => Float32x2, 4 => Float32x4, 5 => Float32x4],
    };
}

/// A vertex buffer of attributes (one per vertex of the mesh, in its order).
pub fn attribute_buffer(ctx: &GpuContext, attributes: &[VertexAttributes]) -> wgpu::Buffer {
    let pad = [VertexAttributes::default()];
    let contents = if attributes.is_empty() {
        &pad[..]
    } else {
        attributes
    };
    ctx.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("vertex_attributes"),
            contents: bytemuck::cast_slice(contents),
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsample_averages_in_linear_light_for_srgb() {
        // Black and white texels: the linear mean is 0.5, which is sRGB 188, not 128.
        let px = [
            0, 0, 0, 255, 255, 255, 255, 255, 0, 0, 0, 255, 255, 255, 255, 255,
        ];
        let (w, h, out) = downsample(2, 2, &px, true);
        assert_eq!((w, h), (1, 1));
        assert_eq!(out, vec![188, 188, 188, 255]);
        let (_, _, lin) = downsample(2, 2, &px, false);
        assert_eq!(lin, vec![128, 128, 128, 255]);
        // Odd sizes: 3x1 -> 1x1 from texels 0 and 1.
        let px = [10, 20, 30, 40, 30, 40, 50, 60, 99, 99, 99, 99];
        let (w, h, out) = downsample(3, 1, &px, false);
        assert_eq!((w, h), (1, 1));
        assert_eq!(out, vec![20, 30, 40, 50]);
    }
}
