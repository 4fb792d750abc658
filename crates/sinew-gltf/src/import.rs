//! Building a [`Model`] from glTF JSON + buffers, validating everything the spec requires that
//! the runtime relies on.

use std::cell::{Cell, OnceCell, RefCell};
use std::path::Path;

use glam::Vec3;
use gltf::json::Root;

use crate::accessor::{Budget, Want, read_f32, read_u32};
use crate::error::{ErrorKind, GltfError, Result, invalid};
use crate::model::*;
use crate::source::{External, LoadOptions, data_uri, read_limited, split_container};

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
    import(bytes, External::from(base), name, options).map_err(|e| e.in_file(name))
}

/// Loads a model from memory whose external files (buffer and image URIs that are not data
/// URIs, see [`crate::external_files`]) the caller reads itself, e.g. through an asset system:
/// `resources` gets each one's path relative to the model's folder (decoded, `/`-separated,
/// checked not to leave the folder, as [`load`] checks it) and returns its bytes, or `None`
/// (a missing buffer is an error, a missing image a warning). The limits of `options` apply
/// as to files [`load`] reads: a buffer is cut at its `byteLength`, an image at
/// [`LoadOptions::max_buffer_bytes`].
///
/// # Errors
/// As [`load`].
pub fn from_slice_with_resources(
    bytes: &[u8],
    name: &str,
    options: &LoadOptions,
    resources: &dyn Fn(&str) -> Option<Vec<u8>>,
) -> Result<Model> {
    import(bytes, External::Provided(resources), name, options).map_err(|e| e.in_file(name))
}

fn import(
    bytes: &[u8],
    external: External<'_>,
    name: &str,
    options: &LoadOptions,
) -> Result<Model> {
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
    if bytes.is_empty() {
        return Err(GltfError::new(ErrorKind::Json, "file", "the file is empty"));
    }
    let container = split_container(bytes)?;
    // No gltf-json validation (it panics on some dangling indices and refuses valid files):
    // the builder checks every index and value it reads.
    let (root, repairs) = crate::json::parse(container.json)?;
    for ext in &root.extensions_required {
        if UNSUPPORTED_REQUIRED.contains(&ext.as_str()) {
            return Err(GltfError::new(
                ErrorKind::Unsupported,
                "extensionsRequired",
                format!("{ext} is not supported"),
            ));
        }
    }
    let buffers = Buffers::new(&root, container.bin, external, options);
    let builder = Builder {
        root: &root,
        buffers: &buffers,
        max: options.max_buffer_bytes,
        options,
        decoded: Cell::new(0),
        repairs: &repairs,
        warnings: RefCell::new(Vec::new()),
    };
    for w in container.warnings.iter().chain(&repairs.warnings) {
        builder.warn(w.clone());
    }
    let mut model = builder.build(name)?;
    model.materials = crate::material::read(&root, &buffers, external, options, &builder.budget())?;
    Ok(model)
}

/// The buffers of a model, each read (file, data URI or GLB BIN chunk) only when an accessor
/// first needs it: a placeholder buffer nothing reads is never touched.
pub(crate) struct Buffers<'a> {
    root: &'a Root,
    bin: Option<&'a [u8]>,
    external: External<'a>,
    options: &'a LoadOptions,
    slots: Vec<OnceCell<Vec<u8>>>,
    total: Cell<u64>,
}

impl<'a> Buffers<'a> {
    fn new(
        root: &'a Root,
        bin: Option<&'a [u8]>,
        external: External<'a>,
        options: &'a LoadOptions,
    ) -> Self {
        Self {
            root,
            bin,
            external,
            options,
            slots: (0..root.buffers.len()).map(|_| OnceCell::new()).collect(),
            total: Cell::new(0),
        }
    }

    /// The bytes of buffer `i` (exactly `byteLength` of them), loading it on first use.
    pub(crate) fn get(&self, i: usize) -> Result<&[u8]> {
        let slot = self
            .slots
            .get(i)
            .ok_or_else(|| invalid("buffer", i, "does not exist"))?;
        if let Some(d) = slot.get() {
            return Ok(d);
        }
        let data = self.load(i)?;
        Ok(slot.get_or_init(|| data))
    }

    fn load(&self, i: usize) -> Result<Vec<u8>> {
        let o = self.options;
        let b = &self.root.buffers[i];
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
        let total = self.total.get().saturating_add(declared);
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
        let mut data = match (&b.uri, i, self.bin) {
            (None, 0, Some(bin)) => bin
                .get(..(declared as usize).min(bin.len()))
                .unwrap_or(bin)
                .to_vec(),
            (None, _, _) => {
                return Err(invalid(
                    "buffer",
                    i,
                    "is used but has no uri and is not the GLB BIN chunk",
                ));
            }
            (Some(uri), _, _) => {
                if let Some(d) = data_uri(uri, &ctx) {
                    d?
                } else {
                    // At most byteLength bytes, from a regular file inside the folder (or
                    // from the caller, the URI checked the same way).
                    self.external.read(uri, declared, &ctx)?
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
        data.truncate(declared as usize);
        self.total.set(total);
        Ok(data)
    }
}

mod mesh;
mod nodes;
mod skin_anim;

struct Builder<'a> {
    root: &'a Root,
    buffers: &'a Buffers<'a>,
    max: u64,
    options: &'a LoadOptions,
    /// Bytes decoded from accessors so far (the decoded-bytes budget).
    decoded: Cell<u64>,
    repairs: &'a crate::json::Repairs,
    warnings: RefCell<Vec<String>>,
}

fn vec3s(v: &[f32]) -> Vec<Vec3> {
    v.chunks_exact(3).map(Vec3::from_slice).collect()
}

impl Builder<'_> {
    fn f32s(&self, index: usize, want: &Want) -> Result<crate::accessor::Decoded<f32>> {
        read_f32(
            self.root,
            self.buffers,
            index,
            want,
            self.max,
            &self.budget(),
        )
    }

    fn u32s(&self, index: usize, want: &Want) -> Result<crate::accessor::Decoded<u32>> {
        read_u32(
            self.root,
            self.buffers,
            index,
            want,
            self.max,
            &self.budget(),
        )
    }

    pub(crate) fn budget(&self) -> Budget<'_> {
        Budget {
            used: &self.decoded,
            limit: self.options.max_decoded_bytes,
        }
    }

    /// Warns when accessor `a` (already read: it exists) lies in a buffer view with a
    /// `byteStride` where the spec forbids one (the data is still read with that stride).
    fn warn_stride(&self, a: usize, code: &str) {
        let stride = self.root.accessors[a]
            .buffer_view
            .and_then(|v| self.root.buffer_views.get(v.value()))
            .and_then(|v| v.byte_stride);
        if let Some(s) = stride {
            self.warn(format!(
                "accessor {a}: its buffer view has byteStride {} where none is allowed ({code}); read with that stride",
                s.0
            ));
        }
    }

    /// Records a warning (also sent to `tracing`), `"<object>: <message>"`.
    fn warn(&self, message: String) {
        tracing::warn!("{message}");
        self.warnings.borrow_mut().push(message);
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
            warnings: Vec::new(),
            materials: Default::default(),
        };
        self.check_instances(&mut model)?;
        self.check_skins(&mut model)?;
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
        model.warnings = self.warnings.take();
        Ok(model)
    }
}
