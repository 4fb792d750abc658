//! The `.gltf` / `.glb` asset loader: a file becomes a [`SinewModel`] (Sinew's
//! [`CharacterModel`], built by `sinew-gltf` and [`CharacterModel::from_gltf`]).
//!
//! External files of a `.gltf` / `.glb` (buffers and images) are read through the asset source
//! (so they work from any source, and count as dependencies of the model for hot reload) and
//! handed to `sinew-gltf` as bytes ([`sinew_gltf::from_slice_with_resources`]), which checks
//! their URIs and sizes as it does for files it reads itself.

use std::path::Path;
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
    /// The file's materials, textures and decoded images (for building the app's own
    /// materials; Sinew's evaluation does not read them). Empty for a model not loaded from a
    /// file.
    pub materials: Arc<sinew_gltf::Materials>,
}

impl SinewModel {
    /// A model asset without materials (e.g. one built in code).
    pub fn new(model: Arc<CharacterModel>) -> Self {
        Self {
            model,
            materials: Arc::default(),
        }
    }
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
    /// The glTF container or JSON could not be parsed to find its external files.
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
        let resources = read_external_files(&bytes, &file, load_context).await?;
        // (Entered after the last await: a span guard may not be held across one.)
        let _span = tracing::info_span!("sinew_bevy::load_model", file = %file).entered();
        let name = load_context
            .path()
            .path()
            .file_name()
            .map_or_else(|| file.clone(), |n| n.to_string_lossy().into_owned());
        let mut gltf = sinew_gltf::from_slice_with_resources(
            &bytes,
            &name,
            &sinew_gltf::LoadOptions::default(),
            &|path| {
                resources
                    .iter()
                    .find(|(p, _)| p == path)
                    .map(|(_, b)| b.clone())
            },
        )
        .map_err(|e| SinewLoadError::Model(e.to_string()))?;
        let model = CharacterModel::from_gltf(&gltf, &name)
            .map_err(|e| SinewLoadError::Model(format!("{file}: {e}")))?;
        Ok(SinewModel {
            model,
            materials: Arc::new(std::mem::take(&mut gltf.materials)),
        })
    }

    fn extensions(&self) -> &[&str] {
        &["gltf", "glb"]
    }
}

/// The external files of a `.gltf` / `.glb` (buffers and images that are not data URIs, as
/// `sinew-gltf` lists them: decoded, checked not to leave the model's folder), each read
/// through the asset source relative to the model, so they work from any source and are
/// dependencies of the model for hot reload. Returned as (path, bytes) for
/// [`sinew_gltf::from_slice_with_resources`], which applies its limits to them. A buffer that
/// cannot be read is an error; an image is left out with a warning (as `sinew-gltf` does).
async fn read_external_files(
    bytes: &[u8],
    file: &str,
    load_context: &mut LoadContext<'_>,
) -> Result<Vec<(String, Vec<u8>)>, SinewLoadError> {
    let files = sinew_gltf::external_files(bytes).map_err(|e| SinewLoadError::Json {
        file: file.to_owned(),
        error: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let path = load_context
            .path()
            .resolve_embed(&AssetPath::from_path(Path::new(&f.path)));
        match load_context.read_asset_bytes(path).await {
            Ok(data) => out.push((f.path, data)),
            Err(e) if f.object == "image" => tracing::warn!(
                file,
                image = f.index,
                uri = f.uri,
                error = %e,
                "image not readable: textures using it are drawn without it"
            ),
            Err(e) => {
                return Err(SinewLoadError::Io {
                    file: file.to_owned(),
                    what: format!("{} {} ({})", f.object, f.index, f.uri),
                    error: e.to_string(),
                });
            }
        }
    }
    Ok(out)
}
