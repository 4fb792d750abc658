//! Building a [`Model`] from glTF JSON + buffers, validating everything the spec requires that
//! the runtime relies on.

use std::path::Path;

use glam::Vec3;
use gltf::json::Root;

use crate::accessor::{Want, read_f32};
use crate::error::{ErrorKind, GltfError, Result, invalid};
use crate::model::*;
use crate::source::{LoadOptions, data_uri, read_limited, resolve_relative_uri, split_container};

/// Extensions that change how geometry is stored; a file requiring them cannot be read here.
const UNSUPPORTED_REQUIRED: &[&str] = &[
    "KHR_draco_mesh_compression",
    "KHR_mesh_quantization",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
];

/// Loads a `.gltf` or `.glb` file with default [`LoadOptions`].
///
/// # Errors
/// Any I/O, container, JSON, URI, limit or validation failure, as a [`GltfError`] naming the
/// file and the glTF object.
pub fn load(path: impl AsRef<Path>) -> Result<Model> {
    load_with(path, &LoadOptions::default())
}

/// Loads a `.gltf` or `.glb` file with explicit limits.
///
/// # Errors
/// As [`load`].
pub fn load_with(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Model> {
    let path = path.as_ref();
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let _span = tracing::info_span!("gltf_load", file = %name).entered();
    let bytes = read_limited(path, options.max_file_bytes, "file").map_err(|e| e.in_file(&name))?;
    let base = path.parent().unwrap_or(Path::new("."));
    from_slice(&bytes, Some(base), &name, options)
}

/// Loads a model from memory. `base` is the folder relative URIs resolve against (`None`: files
/// are refused, only data URIs and the GLB BIN chunk work). `name` labels errors.
///
/// # Errors
/// As [`load`].
pub fn from_slice(
    bytes: &[u8],
    base: Option<&Path>,
    name: &str,
    options: &LoadOptions,
) -> Result<Model> {
    import(bytes, base, name, options).map_err(|e| e.in_file(name))
}

fn import(bytes: &[u8], base: Option<&Path>, name: &str, options: &LoadOptions) -> Result<Model> {
    if bytes.len() as u64 > options.max_file_bytes {
        return Err(GltfError::new(
            ErrorKind::Limit,
            "file",
            format!(
                "{} bytes, over the limit of {}",
                bytes.len(),
                options.max_file_bytes
            ),
        ));
    }
    let container = split_container(bytes)?;
    let root: Root = gltf::json::deserialize::from_slice(container.json)
        .map_err(|e| GltfError::new(ErrorKind::Json, "json", e.to_string()))?;
    for ext in &root.extensions_required {
        if UNSUPPORTED_REQUIRED.contains(&ext.as_str()) {
            return Err(GltfError::new(
                ErrorKind::Unsupported,
                "extensionsRequired",
                format!("{ext} is not supported"),
            ));
        }
    }
    let root = gltf::Document::from_json(root)
        .map_err(|e| GltfError::new(ErrorKind::Json, "json", e.to_string()))?
        .into_json();
    let buffers = load_buffers(&root, container.bin, base, options)?;
    let mut model = Builder {
        root: &root,
        buffers: &buffers,
        max: options.max_buffer_bytes,
    }
    .build(name)?;
    model.materials = crate::material::read(&root, &buffers, base, options)?;
    Ok(model)
}

fn load_buffers(
    root: &Root,
    bin: Option<&[u8]>,
    base: Option<&Path>,
    o: &LoadOptions,
) -> Result<Vec<Vec<u8>>> {
    let mut total = 0u64;
    let mut out = Vec::with_capacity(root.buffers.len());
    for (i, b) in root.buffers.iter().enumerate() {
        let ctx = format!("buffer {i}");
        let declared = b.byte_length.0;
        if declared > o.max_buffer_bytes {
            return Err(GltfError::new(
                ErrorKind::Limit,
                ctx,
                format!(
                    "byteLength {declared} over the limit of {}",
                    o.max_buffer_bytes
                ),
            ));
        }
        let data = match (&b.uri, i, bin) {
            (None, 0, Some(bin)) => bin.to_vec(),
            (None, _, _) => {
                return Err(invalid(
                    "buffer",
                    i,
                    "has no uri and is not the GLB BIN chunk",
                ));
            }
            (Some(uri), _, _) => {
                if let Some(d) = data_uri(uri, &ctx) {
                    d?
                } else {
                    let Some(base) = base else {
                        return Err(GltfError::new(
                            ErrorKind::Uri,
                            ctx,
                            format!("external URI {uri:?} but the model was loaded from memory"),
                        ));
                    };
                    let p = resolve_relative_uri(base, uri, &ctx)?;
                    read_limited(&p, o.max_buffer_bytes, &ctx)?
                }
            }
        };
        if (data.len() as u64) < declared {
            return Err(invalid(
                "buffer",
                i,
                format!(
                    "byteLength {declared} exceeds the {} bytes of data",
                    data.len()
                ),
            ));
        }
        total += data.len() as u64;
        if total > o.max_total_bytes {
            return Err(GltfError::new(
                ErrorKind::Limit,
                ctx,
                format!(
                    "buffers total over the limit of {} bytes",
                    o.max_total_bytes
                ),
            ));
        }
        let mut data = data;
        data.truncate(declared as usize);
        out.push(data);
    }
    Ok(out)
}

mod mesh;
mod nodes;
mod skin_anim;

struct Builder<'a> {
    root: &'a Root,
    buffers: &'a [Vec<u8>],
    max: u64,
}

fn vec3s(v: &[f32]) -> Vec<Vec3> {
    v.chunks_exact(3).map(Vec3::from_slice).collect()
}

impl Builder<'_> {
    fn f32s(&self, index: usize, want: &Want) -> Result<crate::accessor::Decoded<f32>> {
        read_f32(self.root, self.buffers, index, want, self.max)
    }

    fn build(&self, name: &str) -> Result<Model> {
        let (nodes, order) = self.nodes()?;
        let meshes = (0..self.root.meshes.len())
            .map(|i| self.mesh(i))
            .collect::<Result<Vec<_>>>()?;
        let skins = (0..self.root.skins.len())
            .map(|i| self.skin(i))
            .collect::<Result<Vec<_>>>()?;
        let mut model = Model {
            name: name.to_owned(),
            nodes,
            order,
            scene_roots: Vec::new(),
            meshes,
            skins,
            animations: Vec::new(),
            materials: Default::default(),
        };
        self.check_instances(&mut model)?;
        model.animations = (0..self.root.animations.len())
            .map(|i| self.animation(i, &model))
            .collect::<Result<Vec<_>>>()?;
        for a in &model.animations {
            for c in &a.channels {
                if c.property != Property::Weights {
                    model.nodes[c.node].animated = true;
                }
            }
        }
        model.scene_roots = self.scene_roots(&model)?;
        Ok(model)
    }
}
