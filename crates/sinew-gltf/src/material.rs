//! glTF materials (metallic-roughness base colour, normal map, emissive, alpha mode,
//! double-sided) and the per-primitive streams a renderer needs beyond the geometry: which
//! material, every texture coordinate set and `COLOR_0`.
//!
//! Images are decoded once per load ([`crate::texture`]) and held as [`SharedImage`]s so every
//! material, mesh and character instance that uses them shares one copy. An image that cannot
//! be read or decoded does not fail the load (the geometry and animation are still good): it is
//! reported with a `tracing` warning naming the image, and textures that use it are left out
//! (the material keeps its factors).

use glam::{Vec2, Vec4};
use gltf::json::Root;
use gltf::json::accessor::Type;
use gltf::json::material::AlphaMode as JsonAlphaMode;
use gltf::json::mesh::Semantic;
use gltf::json::validation::Checked;

use crate::accessor::{Budget, F32, U8N, U16N, Want, read_f32};
use crate::error::{Result, invalid};
use crate::import::Buffers;
use crate::source::External;
use crate::source::LoadOptions;
pub use crate::texture::Sampler;
pub use crate::texture::{Filter, Image, SharedImage, Texture, Wrap};

const TEXCOORD: Want = Want {
    types: &[Type::Vec2],
    components: &[F32, U8N, U16N],
    what: "TEXCOORD",
};
const COLOR: Want = Want {
    types: &[Type::Vec3, Type::Vec4],
    components: &[F32, U8N, U16N],
    what: "COLOR_0",
};

/// How a material's alpha is used.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha ignored, fully opaque.
    #[default]
    Opaque,
    /// Fragments with alpha below the cutoff are discarded, the rest are opaque.
    Mask(f32),
    /// Alpha blended over what is behind (drawn after opaque meshes, back to front).
    Blend,
}

/// A material's use of a texture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    /// Index in [`Materials::textures`].
    pub texture: usize,
    /// Which `TEXCOORD_n` set it reads.
    pub texcoord: u32,
    /// Normal maps: the scale of the tangent-space x and y; 1 otherwise.
    pub scale: f32,
}

/// A glTF material (the parts Sinew's renderer draws).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name, or `"material<i>"`.
    pub name: String,
    /// Base colour factor, linear RGBA.
    pub base_color_factor: [f32; 4],
    /// Base colour texture (sRGB), multiplied with the factor.
    pub base_color_texture: Option<TextureRef>,
    /// Metalness factor in 0..1.
    pub metallic: f32,
    /// Roughness factor in 0..1.
    pub roughness: f32,
    /// Tangent-space normal map (linear).
    pub normal_texture: Option<TextureRef>,
    /// Emissive factor, linear RGB.
    pub emissive_factor: [f32; 3],
    /// Emissive texture (sRGB), multiplied with the factor.
    pub emissive_texture: Option<TextureRef>,
    /// Alpha mode (and cutoff).
    pub alpha_mode: AlphaMode,
    /// Whether back faces are drawn (lit with the flipped normal).
    pub double_sided: bool,
}

impl Default for Material {
    /// glTF's default material: white, fully rough dielectric... as the spec gives it
    /// (metallic 1, roughness 1), opaque, single-sided.
    fn default() -> Self {
        Self {
            name: "default".into(),
            base_color_factor: [1.0; 4],
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            normal_texture: None,
            emissive_factor: [0.0; 3],
            emissive_texture: None,
            alpha_mode: AlphaMode::Opaque,
            double_sided: false,
        }
    }
}

/// What a primitive adds to its geometry for drawing.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PrimitiveLook {
    /// Index in [`Materials::materials`]; `None`: glTF's default material.
    pub material: Option<usize>,
    /// `TEXCOORD_0`, `TEXCOORD_1`, … (contiguous from 0; one entry per vertex each).
    pub texcoords: Vec<Vec<Vec2>>,
    /// `COLOR_0` as linear RGBA (RGB files get alpha 1).
    pub colors: Option<Vec<Vec4>>,
}

/// Every material, texture and image of a file, and each primitive's look.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Materials {
    /// Decoded images (`None` where the image could not be read; warned at load).
    pub images: Vec<Option<SharedImage>>,
    /// Textures (image + sampler).
    pub textures: Vec<Texture>,
    /// Materials in file order.
    pub materials: Vec<Material>,
    /// `primitives[mesh][primitive]`, parallel to [`crate::Model::meshes`].
    pub primitives: Vec<Vec<PrimitiveLook>>,
}

impl Materials {
    /// The image and sampler a texture reference resolves to (`None` when the image failed).
    pub fn resolve(&self, t: &TextureRef) -> Option<(&SharedImage, Sampler)> {
        let tex = self.textures.get(t.texture)?;
        let img = self.images.get(tex.image?)?.as_ref()?;
        Some((img, tex.sampler))
    }

    /// The look of primitive `p` of mesh `m`.
    pub fn primitive(&self, m: usize, p: usize) -> Option<&PrimitiveLook> {
        self.primitives.get(m)?.get(p)
    }

    /// The material of primitive `p` of mesh `m` (glTF's default material when it has none).
    pub fn material_of(&self, m: usize, p: usize) -> Material {
        self.primitive(m, p)
            .and_then(|l| l.material)
            .and_then(|i| self.materials.get(i))
            .cloned()
            .unwrap_or_default()
    }
}

fn texture_ref(
    root: &Root,
    index: usize,
    texcoord: u32,
    scale: f32,
    what: &str,
    mi: usize,
) -> Result<TextureRef> {
    if index >= root.textures.len() {
        return Err(invalid(
            "material",
            mi,
            format!(
                "{what} uses texture {index}, the file has {}",
                root.textures.len()
            ),
        ));
    }
    Ok(TextureRef {
        texture: index,
        texcoord,
        scale,
    })
}

fn unit(x: f32, what: &str, mi: usize) -> Result<f32> {
    if x.is_finite() && (0.0..=1.0).contains(&x) {
        Ok(x)
    } else {
        Err(invalid(
            "material",
            mi,
            format!("{what} {x} is not within 0..1"),
        ))
    }
}

fn material(root: &Root, mi: usize) -> Result<Material> {
    let jm = &root.materials[mi];
    let pbr = &jm.pbr_metallic_roughness;
    let mut base = pbr.base_color_factor.0;
    for (c, v) in base.iter_mut().enumerate() {
        *v = unit(*v, &format!("baseColorFactor[{c}]"), mi)?;
    }
    let mut emissive = jm.emissive_factor.0;
    for (c, v) in emissive.iter_mut().enumerate() {
        if !v.is_finite() || *v < 0.0 {
            return Err(invalid(
                "material",
                mi,
                format!("emissiveFactor[{c}] {v} is not a finite non-negative number"),
            ));
        }
    }
    let alpha_mode = match jm.alpha_mode {
        Checked::Valid(JsonAlphaMode::Mask) => {
            let cutoff = jm.alpha_cutoff.map_or(0.5, |c| c.0);
            if !cutoff.is_finite() || cutoff < 0.0 {
                return Err(invalid(
                    "material",
                    mi,
                    format!("alphaCutoff {cutoff} is not a finite non-negative number"),
                ));
            }
            AlphaMode::Mask(cutoff)
        }
        Checked::Valid(JsonAlphaMode::Blend) => AlphaMode::Blend,
        _ => AlphaMode::Opaque,
    };
    let base_color_texture = pbr
        .base_color_texture
        .as_ref()
        .map(|t| {
            texture_ref(
                root,
                t.index.value(),
                t.tex_coord,
                1.0,
                "baseColorTexture",
                mi,
            )
        })
        .transpose()?;
    let normal_texture = jm
        .normal_texture
        .as_ref()
        .map(|t| {
            if !t.scale.is_finite() {
                return Err(invalid("material", mi, "normalTexture.scale is not finite"));
            }
            texture_ref(
                root,
                t.index.value(),
                t.tex_coord,
                t.scale,
                "normalTexture",
                mi,
            )
        })
        .transpose()?;
    let emissive_texture = jm
        .emissive_texture
        .as_ref()
        .map(|t| {
            texture_ref(
                root,
                t.index.value(),
                t.tex_coord,
                1.0,
                "emissiveTexture",
                mi,
            )
        })
        .transpose()?;
    Ok(Material {
        name: jm.name.clone().unwrap_or_else(|| format!("material{mi}")),
        base_color_factor: base,
        base_color_texture,
        metallic: unit(pbr.metallic_factor.0, "metallicFactor", mi)?,
        roughness: unit(pbr.roughness_factor.0, "roughnessFactor", mi)?,
        normal_texture,
        emissive_factor: emissive,
        emissive_texture,
        alpha_mode,
        double_sided: jm.double_sided,
    })
}

fn look(
    root: &Root,
    buffers: &Buffers<'_>,
    mi: usize,
    pi: usize,
    max: u64,
    budget: &Budget<'_>,
) -> Result<PrimitiveLook> {
    let jp = &root.meshes[mi].primitives[pi];
    let ctx = |mut e: crate::GltfError| {
        e.context = format!("mesh {mi} primitive {pi}: {}", e.context);
        e
    };
    let material = jp.material.map(|m| m.value());
    if let Some(m) = material
        && m >= root.materials.len()
    {
        return Err(invalid(
            "mesh",
            mi,
            format!(
                "primitive {pi} uses material {m}, the file has {}",
                root.materials.len()
            ),
        ));
    }
    let n = jp
        .attributes
        .iter()
        .find(|(s, _)| matches!(s, Checked::Valid(Semantic::Positions)))
        .and_then(|(_, a)| root.accessors.get(a.value()))
        .map_or(0, |a| a.count.0 as usize);
    let mut sets: Vec<(u32, usize)> = Vec::new();
    let mut color = None;
    for (sem, acc) in &jp.attributes {
        match sem {
            Checked::Valid(Semantic::TexCoords(k)) => sets.push((*k, acc.value())),
            Checked::Valid(Semantic::Colors(0)) => color = Some(acc.value()),
            _ => {}
        }
    }
    sets.sort_unstable();
    let mut texcoords = Vec::with_capacity(sets.len());
    for (want_k, &(k, a)) in sets.iter().enumerate() {
        if k != want_k as u32 {
            return Err(ctx(invalid(
                "accessor",
                a,
                format!("TEXCOORD_{k} without TEXCOORD_{want_k}: sets must be numbered 0, 1, ..."),
            )));
        }
        let d = read_f32(root, buffers, a, &TEXCOORD, max, budget).map_err(ctx)?;
        if d.count != n {
            return Err(ctx(invalid(
                "accessor",
                a,
                format!(
                    "TEXCOORD_{k} count {} differs from POSITION count {n}",
                    d.count
                ),
            )));
        }
        texcoords.push(d.values.chunks_exact(2).map(Vec2::from_slice).collect());
    }
    let colors = match color {
        Some(a) => {
            let d = read_f32(root, buffers, a, &COLOR, max, budget).map_err(ctx)?;
            if d.count != n {
                return Err(ctx(invalid(
                    "accessor",
                    a,
                    format!("COLOR_0 count {} differs from POSITION count {n}", d.count),
                )));
            }
            let c = d.components;
            Some(
                d.values
                    .chunks_exact(c)
                    .map(|v| Vec4::new(v[0], v[1], v[2], if c == 4 { v[3] } else { 1.0 }))
                    .collect(),
            )
        }
        None => None,
    };
    Ok(PrimitiveLook {
        material,
        texcoords,
        colors,
    })
}

/// Reads the materials, textures, images and primitive looks of a parsed file.
///
/// # Errors
/// Out-of-range material or texture indices, factors outside the spec's ranges, bad
/// `TEXCOORD_n` / `COLOR_0` accessors (naming mesh, primitive and accessor). Unreadable images
/// are warnings, not errors (see the module docs).
pub(crate) fn read(
    root: &Root,
    buffers: &Buffers<'_>,
    external: External<'_>,
    options: &LoadOptions,
    budget: &Budget<'_>,
) -> Result<Materials> {
    let _span = tracing::info_span!("gltf_materials", images = root.images.len()).entered();
    let images = (0..root.images.len())
        .map(|i| {
            match crate::texture::load_image(root, buffers, i, external, options) {
                Ok(img) => Some(SharedImage::new(img)),
                Err(e) => {
                    tracing::warn!(image = i, error = %e, "image left out: textures using it are drawn without it");
                    None
                }
            }
        })
        .collect();
    let mut textures = Vec::with_capacity(root.textures.len());
    for (ti, t) in root.textures.iter().enumerate() {
        // A texture without `source` (its image comes from an extension Sinew does not read)
        // is valid glTF: the JSON layer gives it the placeholder index u32::MAX.
        let image = t.source.value();
        let image = if image == u32::MAX as usize {
            tracing::warn!(
                texture = ti,
                "texture has no source image: drawn without it"
            );
            None
        } else {
            Some(image)
        };
        if let Some(image) = image
            && image >= root.images.len()
        {
            return Err(invalid(
                "texture",
                ti,
                format!("source {image}, the file has {} images", root.images.len()),
            ));
        }
        textures.push(Texture {
            image,
            sampler: crate::texture::sampler(root, t.sampler.map(|s| s.value())),
        });
    }
    let materials = (0..root.materials.len())
        .map(|i| material(root, i))
        .collect::<Result<Vec<_>>>()?;
    let primitives = (0..root.meshes.len())
        .map(|mi| {
            (0..root.meshes[mi].primitives.len())
                .map(|pi| look(root, buffers, mi, pi, options.max_buffer_bytes, budget))
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Materials {
        images,
        textures,
        materials,
        primitives,
    })
}

/// MikkTSpace input over an indexed triangle list.
struct MikkInput<'a> {
    positions: &'a [glam::Vec3],
    normals: &'a [glam::Vec3],
    uvs: &'a [Vec2],
    indices: &'a [u32],
    out: Vec<Vec4>,
}

impl mikktspace::Geometry for MikkInput<'_> {
    fn num_faces(&self) -> usize {
        self.indices.len() / 3
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.positions[self.indices[face * 3 + vert] as usize].to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[self.indices[face * 3 + vert] as usize].to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[self.indices[face * 3 + vert] as usize].to_array()
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        // Indexed meshes share vertices between faces: a vertex gets the tangent of its last
        // corner (MikkTSpace gives equal tangents to corners it does not split).
        self.out[self.indices[face * 3 + vert] as usize] = Vec4::from_array(tangent);
    }
}

/// MikkTSpace tangents (xyz, handedness w) of an indexed triangle list, as glTF asks for
/// primitives with a normal map and no `TANGENT`. `None` when the streams disagree in length,
/// an index is out of range, or MikkTSpace finds nothing to do (no faces).
pub fn generate_tangents(
    positions: &[glam::Vec3],
    normals: &[glam::Vec3],
    uvs: &[Vec2],
    indices: &[u32],
) -> Option<Vec<Vec4>> {
    let n = positions.len();
    if normals.len() != n
        || uvs.len() != n
        || !indices.len().is_multiple_of(3)
        || indices.iter().any(|&i| i as usize >= n)
    {
        return None;
    }
    let mut m = MikkInput {
        positions,
        normals,
        uvs,
        indices,
        out: vec![Vec4::new(1.0, 0.0, 0.0, 1.0); n],
    };
    mikktspace::generate_tangents(&mut m).then_some(m.out)
}

/// Gives every triangle primitive whose material has a normal map, and that has normals and
/// the normal map's texture coordinates but no `TANGENT`, MikkTSpace tangents (logged at
/// `info`). Returns how many primitives got tangents; call before building characters so the
/// deformer chain carries them.
pub fn add_missing_tangents(model: &mut crate::Model) -> usize {
    let _span = tracing::info_span!("mikktspace", model = %model.name).entered();
    let mut count = 0;
    for (mi, mesh) in model.meshes.iter_mut().enumerate() {
        for (pi, prim) in mesh.primitives.iter_mut().enumerate() {
            if prim.tangents.is_some() || prim.mode != crate::PrimitiveMode::Triangles {
                continue;
            }
            let mat = model.materials.material_of(mi, pi);
            let Some(nt) = mat.normal_texture else {
                continue;
            };
            let Some(uvs) = model
                .materials
                .primitive(mi, pi)
                .and_then(|l| l.texcoords.get(nt.texcoord as usize))
            else {
                tracing::warn!(
                    mesh = mi,
                    primitive = pi,
                    set = nt.texcoord,
                    "normal map without its texture coordinates; drawn without it"
                );
                continue;
            };
            let Some(normals) = &prim.normals else {
                continue;
            };
            let indices = prim
                .indices
                .clone()
                .unwrap_or_else(|| (0..prim.positions.len() as u32).collect());
            match generate_tangents(&prim.positions, normals, uvs, &indices) {
                Some(t) => {
                    tracing::info!(mesh = mi, primitive = pi, "MikkTSpace tangents generated");
                    prim.tangents = Some(t);
                    count += 1;
                }
                None => {
                    tracing::warn!(
                        mesh = mi,
                        primitive = pi,
                        "MikkTSpace could not build tangents"
                    )
                }
            }
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn mikktspace_tangent_of_a_quad_follows_u() {
        // A quad in the xy plane, u along +x, v along -y (glTF's image-down v).
        let p = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let n = [Vec3::Z; 4];
        let uv = [
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ];
        let t = generate_tangents(&p, &n, &uv, &[0, 1, 2, 0, 2, 3]).unwrap();
        for t in t {
            assert!((t.truncate() - Vec3::X).length() < 1e-5, "{t}");
            assert_eq!(t.w.abs(), 1.0);
        }
        // Mismatched streams are refused, not read out of bounds.
        assert!(generate_tangents(&p, &n[..3], &uv, &[0, 1, 2]).is_none());
        assert!(generate_tangents(&p, &n, &uv, &[0, 1, 9]).is_none());
    }
}
