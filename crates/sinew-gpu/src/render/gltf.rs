//! glTF materials on the GPU: every texture of a [`sinew_gltf::Materials`] uploaded once (as
//! sRGB or linear, by how materials use it) and shared by every material and mesh drawing it,
//! and each primitive's static vertex attributes.

use std::collections::HashMap;
use std::sync::Arc;

use glam::Vec4;
use sinew_gltf::material::{
    AlphaMode as GltfAlpha, Filter, Materials, PrimitiveLook, Sampler, TextureRef, Wrap,
};

use super::{
    AlphaMode, GpuMaterial, GpuTexture, MaterialDesc, SamplerDesc, TextureSlot, VertexAttributes,
};
use crate::{GpuContext, GpuError};

fn sampler_desc(s: &Sampler) -> SamplerDesc {
    let filter = |f: Filter| match f {
        Filter::Nearest => wgpu::FilterMode::Nearest,
        Filter::Linear => wgpu::FilterMode::Linear,
    };
    let wrap = |w: Wrap| match w {
        Wrap::Repeat => wgpu::AddressMode::Repeat,
        Wrap::ClampToEdge => wgpu::AddressMode::ClampToEdge,
        Wrap::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
    };
    SamplerDesc {
        mag: filter(s.mag),
        min: filter(s.min),
        mipmap: s.mipmap.map(|m| match m {
            Filter::Nearest => wgpu::MipmapFilterMode::Nearest,
            Filter::Linear => wgpu::MipmapFilterMode::Linear,
        }),
        wrap_u: wrap(s.wrap_u),
        wrap_v: wrap(s.wrap_v),
    }
}

/// The GPU side of a file's materials: textures (each uploaded once per colour space) and one
/// [`GpuMaterial`] per glTF material, plus glTF's default material. Hold it in an `Arc` to
/// share it between instances of the model.
pub struct GltfMaterials {
    textures: HashMap<(usize, bool), Arc<GpuTexture>>,
    materials: Vec<GpuMaterial>,
    default: GpuMaterial,
}

impl GltfMaterials {
    /// Uploads the textures and materials of `m`. A texture whose image failed to load (see
    /// [`sinew_gltf::material`]) is left out of its materials.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the material or texture (a texture over the device's size
    /// limit, a texture coordinate set above 1).
    pub fn new(ctx: &GpuContext, m: &Materials) -> Result<Self, GpuError> {
        let _span = tracing::info_span!(
            "gpu_materials",
            materials = m.materials.len(),
            textures = m.textures.len()
        )
        .entered();
        let mut textures: HashMap<(usize, bool), Arc<GpuTexture>> = HashMap::new();
        let mut upload =
            |t: &TextureRef, srgb: bool| -> Result<Option<Arc<GpuTexture>>, GpuError> {
                if let Some(tex) = textures.get(&(t.texture, srgb)) {
                    return Ok(Some(tex.clone()));
                }
                let Some((img, sampler)) = m.resolve(t) else {
                    return Ok(None);
                };
                let tex = Arc::new(
                    GpuTexture::from_rgba8(
                        ctx,
                        &format!("texture {} ({})", t.texture, img.name),
                        (img.width, img.height),
                        &img.rgba,
                        srgb,
                        &sampler_desc(&sampler),
                    )
                    .map_err(|e| GpuError::Invalid(format!("glTF texture {}: {e}", t.texture)))?,
                );
                textures.insert((t.texture, srgb), tex.clone());
                Ok(Some(tex))
            };
        let mut materials = Vec::with_capacity(m.materials.len());
        for mat in &m.materials {
            let base = mat
                .base_color_texture
                .as_ref()
                .map(|t| upload(t, true))
                .transpose()?
                .flatten();
            let normal = mat
                .normal_texture
                .as_ref()
                .map(|t| upload(t, false))
                .transpose()?
                .flatten();
            let emissive = mat
                .emissive_texture
                .as_ref()
                .map(|t| upload(t, true))
                .transpose()?
                .flatten();
            fn slot<'t>(
                tex: &'t Option<Arc<GpuTexture>>,
                r: &Option<TextureRef>,
            ) -> Option<TextureSlot<'t>> {
                tex.as_deref()
                    .zip(r.as_ref())
                    .map(|(texture, r)| TextureSlot {
                        texture,
                        texcoord: r.texcoord,
                    })
            }
            let desc = MaterialDesc {
                name: &mat.name,
                base_color: mat.base_color_factor,
                base_color_texture: slot(&base, &mat.base_color_texture),
                normal_texture: slot(&normal, &mat.normal_texture)
                    .zip(mat.normal_texture.map(|n| n.scale)),
                emissive: mat.emissive_factor,
                emissive_texture: slot(&emissive, &mat.emissive_texture),
                metallic: mat.metallic,
                roughness: mat.roughness,
                alpha_mode: match mat.alpha_mode {
                    GltfAlpha::Opaque => AlphaMode::Opaque,
                    GltfAlpha::Mask(c) => AlphaMode::Mask(c),
                    GltfAlpha::Blend => AlphaMode::Blend,
                },
                double_sided: mat.double_sided,
            };
            materials.push(GpuMaterial::new(ctx, &desc)?);
        }
        let d = sinew_gltf::material::Material::default();
        let default = GpuMaterial::new(
            ctx,
            &MaterialDesc {
                name: "default",
                metallic: d.metallic,
                roughness: d.roughness,
                ..MaterialDesc::default()
            },
        )?;
        Ok(Self {
            textures,
            materials,
            default,
        })
    }

    /// The material at glTF index `index` (glTF's default material for `None` or an index
    /// outside the file's materials).
    pub fn material(&self, index: Option<usize>) -> &GpuMaterial {
        index
            .and_then(|i| self.materials.get(i))
            .unwrap_or(&self.default)
    }

    /// Number of distinct GPU textures uploaded (a texture used both as colour and as data
    /// counts twice).
    pub fn texture_count(&self) -> usize {
        self.textures.len()
    }
}

/// The static vertex attributes of a primitive with `n` vertices: its first two texture
/// coordinate sets (set 1 repeats set 0 when absent), `COLOR_0` (white without one) and
/// `tangents` (+X, handedness 1 without them). Streams of another length than `n` are ignored
/// with a warning naming `what`.
pub fn vertex_attributes(
    what: &str,
    n: usize,
    look: Option<&PrimitiveLook>,
    tangents: Option<&[Vec4]>,
) -> Vec<VertexAttributes> {
    let mut out = vec![VertexAttributes::default(); n];
    let Some(look) = look else {
        return out;
    };
    let fits = |len: usize, stream: &str| {
        if len == n {
            true
        } else {
            tracing::warn!(
                mesh = what,
                stream,
                len,
                vertices = n,
                "stream length differs from the vertex count; ignored"
            );
            false
        }
    };
    if look.texcoords.len() > 2 {
        tracing::warn!(
            mesh = what,
            sets = look.texcoords.len(),
            "only TEXCOORD_0 and TEXCOORD_1 are drawn"
        );
    }
    if let Some(uv0) = look
        .texcoords
        .first()
        .filter(|s| fits(s.len(), "TEXCOORD_0"))
    {
        let uv1 = look
            .texcoords
            .get(1)
            .filter(|s| fits(s.len(), "TEXCOORD_1"))
            .unwrap_or(uv0);
        for (o, (a, b)) in out.iter_mut().zip(uv0.iter().zip(uv1)) {
            o.uv0 = a.to_array();
            o.uv1 = b.to_array();
        }
    }
    if let Some(c) = look.colors.as_ref().filter(|c| fits(c.len(), "COLOR_0")) {
        for (o, c) in out.iter_mut().zip(c) {
            o.color = c.to_array();
        }
    }
    if let Some(t) = tangents.filter(|t| fits(t.len(), "TANGENT")) {
        for (o, t) in out.iter_mut().zip(t) {
            o.tangent = t.to_array();
        }
    }
    out
}
