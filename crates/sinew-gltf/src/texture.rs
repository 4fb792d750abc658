//! Images and textures of a glTF file: PNG / JPEG decoded once to RGBA8 (embedded in a buffer
//! view, a data URI, or a file beside the model under the same URI rules as buffers), and the
//! samplers that say how they are filtered and wrapped.

use std::sync::Arc;

use gltf::json::Root;
use gltf::json::texture::{MagFilter, MinFilter, WrappingMode};
use gltf::json::validation::Checked;

use crate::error::{ErrorKind, GltfError, Result};
use crate::import::Buffers;
use crate::source::{External, LoadOptions, data_uri};

/// A decoded image: tightly packed RGBA8 rows, top row first (glTF's UV (0, 0) is its top-left
/// corner). The bytes are as stored: sRGB-encoded for colour textures, linear for normal maps.
#[derive(Clone, PartialEq, Eq)]
pub struct Image {
    /// Name (the glTF image's name, URI or `"image<i>"`), for messages.
    pub name: String,
    /// Width in pixels (at least 1).
    pub width: u32,
    /// Height in pixels (at least 1).
    pub height: u32,
    /// `width · height · 4` bytes.
    pub rgba: Vec<u8>,
}

impl std::fmt::Debug for Image {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Image({:?}, {}x{})", self.name, self.width, self.height)
    }
}

impl Image {
    /// Decodes PNG or JPEG bytes (the format is sniffed from the data).
    ///
    /// # Errors
    /// [`ErrorKind::Invalid`] naming `name` when the bytes are not a PNG / JPEG image the
    /// `image` crate can decode, or the image is empty.
    pub fn decode(name: &str, bytes: &[u8]) -> Result<Self> {
        let err = |m: String| GltfError::new(ErrorKind::Invalid, format!("image {name}"), m);
        let format = image::guess_format(bytes).map_err(|e| err(e.to_string()))?;
        if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
            return Err(err(format!(
                "{format:?} is not PNG or JPEG (the formats glTF allows)"
            )));
        }
        let img = image::load_from_memory_with_format(bytes, format)
            .map_err(|e| err(e.to_string()))?
            .into_rgba8();
        let (width, height) = img.dimensions();
        if width == 0 || height == 0 {
            return Err(err("image is empty".into()));
        }
        Ok(Self {
            name: name.to_owned(),
            width,
            height,
            rgba: img.into_raw(),
        })
    }

    /// The RGBA8 texel at integer coordinates (clamped to the image).
    pub fn texel(&self, x: i64, y: i64) -> [u8; 4] {
        let x = x.clamp(0, self.width as i64 - 1) as usize;
        let y = y.clamp(0, self.height as i64 - 1) as usize;
        let at = (y * self.width as usize + x) * 4;
        [
            self.rgba[at],
            self.rgba[at + 1],
            self.rgba[at + 2],
            self.rgba[at + 3],
        ]
    }
}

/// How texture coordinates outside 0..1 map into the image (glTF sampler wrap modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Wrap {
    /// Tile (glTF's default).
    #[default]
    Repeat,
    /// Clamp to the edge texel.
    ClampToEdge,
    /// Tile, mirroring every other tile.
    MirroredRepeat,
}

impl Wrap {
    /// Maps a coordinate into 0..1 the way the GPU's address mode does.
    pub fn apply(self, t: f32) -> f32 {
        match self {
            Self::Repeat => t - t.floor(),
            Self::ClampToEdge => t.clamp(0.0, 1.0),
            Self::MirroredRepeat => {
                let m = t.rem_euclid(2.0);
                if m > 1.0 { 2.0 - m } else { m }
            }
        }
    }
}

/// Texel filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Filter {
    /// Nearest texel.
    Nearest,
    /// Bilinear (the default when the file does not say).
    #[default]
    Linear,
}

/// A glTF sampler: filters and wrap modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sampler {
    /// Magnification filter.
    pub mag: Filter,
    /// Minification filter within a mip level.
    pub min: Filter,
    /// Filter between mip levels; `None`: no mipmaps (the file chose `NEAREST` or `LINEAR`
    /// minification).
    pub mipmap: Option<Filter>,
    /// Wrap along u.
    pub wrap_u: Wrap,
    /// Wrap along v.
    pub wrap_v: Wrap,
}

impl Default for Sampler {
    /// What glTF leaves to the renderer when a texture has no sampler: linear filters with
    /// trilinear mipmaps, repeat wrap.
    fn default() -> Self {
        Self {
            mag: Filter::Linear,
            min: Filter::Linear,
            mipmap: Some(Filter::Linear),
            wrap_u: Wrap::Repeat,
            wrap_v: Wrap::Repeat,
        }
    }
}

/// A texture: an image (shared, decoded once per file) and how it is sampled.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Index of the image in [`crate::Materials::images`]; `None` for a texture without
    /// `source` (valid glTF: an extension supplies the image), drawn without it.
    pub image: Option<usize>,
    /// The sampler.
    pub sampler: Sampler,
}

fn wrap(w: &Checked<WrappingMode>) -> Wrap {
    match w {
        Checked::Valid(WrappingMode::ClampToEdge) => Wrap::ClampToEdge,
        Checked::Valid(WrappingMode::MirroredRepeat) => Wrap::MirroredRepeat,
        _ => Wrap::Repeat,
    }
}

/// The sampler of glTF sampler `i` (`None`: the default sampler).
pub(crate) fn sampler(root: &Root, i: Option<usize>) -> Sampler {
    let Some(s) = i.and_then(|i| root.samplers.get(i)) else {
        return Sampler::default();
    };
    let mag = match s.mag_filter {
        Some(Checked::Valid(MagFilter::Nearest)) => Filter::Nearest,
        _ => Filter::Linear,
    };
    let (min, mipmap) = match s.min_filter {
        Some(Checked::Valid(MinFilter::Nearest)) => (Filter::Nearest, None),
        Some(Checked::Valid(MinFilter::Linear)) => (Filter::Linear, None),
        Some(Checked::Valid(MinFilter::NearestMipmapNearest)) => {
            (Filter::Nearest, Some(Filter::Nearest))
        }
        Some(Checked::Valid(MinFilter::LinearMipmapNearest)) => {
            (Filter::Linear, Some(Filter::Nearest))
        }
        Some(Checked::Valid(MinFilter::NearestMipmapLinear)) => {
            (Filter::Nearest, Some(Filter::Linear))
        }
        _ => (Filter::Linear, Some(Filter::Linear)),
    };
    Sampler {
        mag,
        min,
        mipmap,
        wrap_u: wrap(&s.wrap_s),
        wrap_v: wrap(&s.wrap_t),
    }
}

/// Reads and decodes image `i`: from its buffer view (GLB), a data URI, or a file resolved
/// like buffer URIs (confined to the model's folder, or handed over by the caller).
pub(crate) fn load_image(
    root: &Root,
    buffers: &Buffers<'_>,
    i: usize,
    external: External<'_>,
    options: &LoadOptions,
) -> Result<Image> {
    let ctx = format!("image {i}");
    let ji = &root.images[i];
    let name = ji
        .name
        .clone()
        .or_else(|| ji.uri.clone().filter(|u| !u.starts_with("data:")))
        .unwrap_or_else(|| format!("image{i}"));
    let bytes: Vec<u8> = match (&ji.buffer_view, &ji.uri) {
        (Some(v), _) => {
            let view = root.buffer_views.get(v.value()).ok_or_else(|| {
                GltfError::new(ErrorKind::Invalid, &ctx, "buffer view out of range")
            })?;
            let buf = buffers.get(view.buffer.value()).map_err(|mut e| {
                e.context = format!("{ctx}: {}", e.context);
                e
            })?;
            let start = view.byte_offset.map_or(0, |o| o.0) as usize;
            let end = start.saturating_add(view.byte_length.0 as usize);
            buf.get(start..end)
                .ok_or_else(|| {
                    GltfError::new(
                        ErrorKind::Invalid,
                        &ctx,
                        format!(
                            "buffer view {} bytes {start}..{end} outside its buffer of {}",
                            v.value(),
                            buf.len()
                        ),
                    )
                })?
                .to_vec()
        }
        (None, Some(uri)) => match data_uri(uri, &ctx) {
            Some(d) => d?,
            None => external.read(uri, options.max_buffer_bytes, &ctx)?,
        },
        (None, None) => {
            return Err(GltfError::new(
                ErrorKind::Invalid,
                &ctx,
                "has neither a uri nor a bufferView",
            ));
        }
    };
    let _span = tracing::debug_span!("decode_image", image = i, bytes = bytes.len()).entered();
    Image::decode(&name, &bytes).map_err(|mut e| {
        e.context = format!("{ctx} ({name})");
        e
    })
}

/// Shared images, so several materials (or several loads) can hold one decoded copy.
pub type SharedImage = Arc<Image>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_modes_match_the_gpu() {
        assert_eq!(Wrap::Repeat.apply(1.25), 0.25);
        assert_eq!(Wrap::Repeat.apply(-0.25), 0.75);
        assert_eq!(Wrap::ClampToEdge.apply(1.5), 1.0);
        assert_eq!(Wrap::ClampToEdge.apply(-0.5), 0.0);
        assert_eq!(Wrap::MirroredRepeat.apply(1.25), 0.75);
        assert_eq!(Wrap::MirroredRepeat.apply(2.25), 0.25);
        assert_eq!(Wrap::MirroredRepeat.apply(-0.25), 0.25);
    }

    #[test]
    fn png_round_trip_and_garbage_is_an_error() {
        let mut png = Vec::new();
        let px: Vec<u8> = (0..2 * 3 * 4).map(|i| (i * 10) as u8).collect();
        image::write_buffer_with_format(
            &mut std::io::Cursor::new(&mut png),
            &px,
            2,
            3,
            image::ExtendedColorType::Rgba8,
            image::ImageFormat::Png,
        )
        .unwrap();
        let img = Image::decode("t", &png).unwrap();
        assert_eq!((img.width, img.height), (2, 3));
        assert_eq!(img.rgba, px);
        assert_eq!(img.texel(1, 2), [200, 210, 220, 230]);
        assert_eq!(img.texel(5, -1), img.texel(1, 0));
        let e = Image::decode("junk.png", b"not an image").unwrap_err();
        assert!(e.to_string().contains("junk.png"), "{e}");
    }
}
