//! The `.gltf` / `.glb` asset loader: a file becomes a [`SinewModel`] (Sinew's
//! [`CharacterModel`], built by `sinew-gltf` and [`CharacterModel::from_gltf`]).
//!
//! External buffers of a `.gltf` are read through the asset source (so they work from any
//! source, and count as dependencies of the model for hot reload) and handed to `sinew-gltf`
//! as data URIs.

use std::sync::Arc;

use bevy_asset::io::Reader;
use bevy_asset::{Asset, AssetLoader, AssetPath, LoadContext};
use bevy_reflect::TypePath;
use sinew_ecs::CharacterModel;

/// A character model as a Bevy asset: the shared, immutable [`CharacterModel`] every character
/// spawned from it animates.
#[derive(Asset, TypePath, Clone, Debug)]
pub struct SinewModel {
    /// The model (skeleton, skins, clips, meshes).
    pub model: Arc<CharacterModel>,
}

/// Why a model file could not be loaded (names the file and the glTF object).
#[derive(Debug, thiserror::Error)]
pub enum SinewLoadError {
    /// Reading the file or one of its buffers failed.
    #[error("{file}: reading {what}: {error}")]
    Io {
        /// The asset path.
        file: String,
        /// What was being read (the file, or `buffer N (uri)`).
        what: String,
        /// The underlying error.
        error: String,
    },
    /// The glTF JSON could not be parsed to find its buffers.
    #[error("{file}: glTF JSON: {error}")]
    Json {
        /// The asset path.
        file: String,
        /// The parser's message.
        error: String,
    },
    /// `sinew-gltf` or [`CharacterModel::from_gltf`] rejected the file.
    #[error("{0}")]
    Model(String),
}

/// Loads `.gltf` and `.glb` files as [`SinewModel`]s. In an app that also has `bevy_gltf`
/// (same extensions), ask for the type: `asset_server.load::<SinewModel>("fox.glb")`.
#[derive(Clone, Copy, Debug, Default, TypePath)]
pub struct SinewGltfLoader;

impl AssetLoader for SinewGltfLoader {
    type Asset = SinewModel;
    type Settings = ();
    type Error = SinewLoadError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<SinewModel, SinewLoadError> {
        let file = load_context.path().to_string();
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .await
            .map_err(|e| SinewLoadError::Io {
                file: file.clone(),
                what: "the file".into(),
                error: e.to_string(),
            })?;
        let bytes = inline_external_buffers(bytes, &file, load_context).await?;
        // (Entered after the last await: a span guard may not be held across one.)
        let _span = tracing::info_span!("sinew_bevy::load_model", file = %file).entered();
        let name = load_context
            .path()
            .path()
            .file_name()
            .map_or_else(|| file.clone(), |n| n.to_string_lossy().into_owned());
        let gltf = sinew_gltf::from_slice(&bytes, None, &name, &sinew_gltf::LoadOptions::default())
            .map_err(|e| SinewLoadError::Model(e.to_string()))?;
        let model = CharacterModel::from_gltf(&gltf, &name)
            .map_err(|e| SinewLoadError::Model(format!("{file}: {e}")))?;
        Ok(SinewModel { model })
    }

    fn extensions(&self) -> &[&str] {
        &["gltf", "glb"]
    }
}

/// A `.gltf` (JSON) whose buffers name files: reads each through the asset source, relative
/// to the model, and rewrites its URI to a data URI, so `sinew-gltf` needs no file system.
/// GLB files and JSON without external buffers are returned unchanged.
async fn inline_external_buffers(
    bytes: Vec<u8>,
    file: &str,
    load_context: &mut LoadContext<'_>,
) -> Result<Vec<u8>, SinewLoadError> {
    if bytes.starts_with(b"glTF") {
        return Ok(bytes);
    }
    let mut root: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| SinewLoadError::Json {
            file: file.to_owned(),
            error: e.to_string(),
        })?;
    let Some(buffers) = root.get_mut("buffers").and_then(|b| b.as_array_mut()) else {
        return Ok(bytes);
    };
    let mut changed = false;
    for (i, buffer) in buffers.iter_mut().enumerate() {
        let Some(uri) = buffer.get("uri").and_then(|u| u.as_str()) else {
            continue;
        };
        if uri.starts_with("data:") {
            continue;
        }
        let decoded = percent_decode(uri);
        let path: AssetPath<'static> =
            load_context
                .path()
                .resolve_embed_str(&decoded)
                .map_err(|e| SinewLoadError::Io {
                    file: file.to_owned(),
                    what: format!("buffer {i} ({uri})"),
                    error: e.to_string(),
                })?;
        let data = load_context
            .read_asset_bytes(path)
            .await
            .map_err(|e| SinewLoadError::Io {
                file: file.to_owned(),
                what: format!("buffer {i} ({uri})"),
                error: e.to_string(),
            })?;
        let mut data_uri = String::from("data:application/octet-stream;base64,");
        base64_encode(&data, &mut data_uri);
        buffer["uri"] = serde_json::Value::String(data_uri);
        changed = true;
    }
    if !changed {
        return Ok(bytes);
    }
    serde_json::to_vec(&root).map_err(|e| SinewLoadError::Json {
        file: file.to_owned(),
        error: e.to_string(),
    })
}

/// `%XX` escapes of a relative URI decoded (glTF URIs are RFC 3986); anything malformed is
/// kept as written.
fn percent_decode(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2]))
        {
            out.push(h << 4 | l);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap_or_else(|_| uri.to_owned())
}

fn hex(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Standard base64 (RFC 4648, with padding) of `data`, appended to `out`.
fn base64_encode(data: &[u8], out: &mut String) {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    out.reserve(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        // RFC 4648 §10 test vectors.
        for (input, want) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            base64_encode(input.as_bytes(), &mut s);
            assert_eq!(s, want, "base64 of {input:?}");
        }
    }

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        assert_eq!(percent_decode("plain.bin"), "plain.bin");
        assert_eq!(percent_decode("bad%zz.bin"), "bad%zz.bin");
        assert_eq!(percent_decode("end%2"), "end%2");
    }
}
