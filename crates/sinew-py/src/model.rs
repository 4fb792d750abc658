//! `sinew.Model`: a glTF file imported once (sinew-gltf) and converted to a shared
//! [`CharacterModel`], with its source bytes kept so it pickles.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use sinew_character::CharacterModel;

use crate::errors::{gltf_error, io_error, value_error};

/// A character model loaded from glTF: skeleton (joint names, parents), clips (names,
/// durations, events) and meshes. Immutable and shared: instances and batch calls read it from
/// any thread. Pickles by the file's bytes (plus the folder of a `.gltf`'s external buffers).
#[pyclass(module = "sinew", name = "Model", frozen)]
pub struct Model {
    /// The imported file.
    pub gltf: Arc<sinew_gltf::Model>,
    /// The character (what instances, bake and simulate run).
    pub character: Arc<CharacterModel>,
    /// The file's bytes (for pickling).
    bytes: Arc<[u8]>,
    /// The folder relative URIs resolve against (a `.gltf`'s buffers and images).
    base: Option<PathBuf>,
    /// The path it was loaded from, if any.
    path: Option<PathBuf>,
}

impl Model {
    /// Imports `bytes` named `name` (relative URIs against `base`).
    fn from_parts(
        bytes: Arc<[u8]>,
        base: Option<PathBuf>,
        name: &str,
        path: Option<PathBuf>,
    ) -> PyResult<Self> {
        let gltf = sinew_gltf::from_slice(
            &bytes,
            base.as_deref(),
            name,
            &sinew_gltf::LoadOptions::default(),
        )
        .map_err(|e| gltf_error(&e))?;
        let character = CharacterModel::from_gltf(&gltf, name).map_err(value_error)?;
        Ok(Self {
            gltf: Arc::new(gltf),
            character,
            bytes,
            base,
            path,
        })
    }

    /// Resolves a clip given as a name, an index or `None` (the first clip; the rest pose for
    /// a model without clips), with Sinew's message for an unknown one.
    pub fn clip(&self, clip: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
        let text = match clip {
            None => None,
            Some(c) if c.is_none() => None,
            Some(c) => {
                if let Ok(i) = c.extract::<i64>() {
                    Some(i.to_string())
                } else if let Ok(s) = c.extract::<String>() {
                    Some(s)
                } else {
                    return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                        "clip must be a name (str), an index (int) or None, got {}",
                        c.get_type().name()?
                    )));
                }
            }
        };
        sinew_character::bake::find_clip(&self.gltf, text.as_deref()).map_err(value_error)
    }

    /// A clip that must exist (for play and cross-fade).
    pub fn clip_required(&self, clip: &Bound<'_, PyAny>) -> PyResult<usize> {
        if clip.is_none() {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "clip must be a name (str) or an index (int), got None",
            ));
        }
        self.clip(Some(clip))?
            .ok_or_else(|| value_error(format!("model `{}` has no clips", self.character.name)))
    }
}

/// What `Model.__reduce__` hands to `Model._unpickle`: bytes, name, folder, path.
type PickleArgs<'py> = (
    Bound<'py, PyBytes>,
    String,
    Option<PathBuf>,
    Option<PathBuf>,
);

#[pymethods]
impl Model {
    /// Loads a `.gltf` or `.glb` file.
    #[staticmethod]
    fn from_gltf(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let bytes = std::fs::read(&path).map_err(|e| io_error(&path, &e))?;
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let base = Some(
            path.parent()
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
        );
        let bytes: Arc<[u8]> = bytes.into();
        py.detach(|| Self::from_parts(bytes, base, &name, Some(path.clone())))
    }

    /// Loads a model from the bytes of a `.glb` or `.gltf`; `base` is the folder a `.gltf`'s
    /// relative URIs resolve against (`None`: only embedded data).
    #[staticmethod]
    #[pyo3(signature = (data, name = "model.glb", base = None))]
    fn from_bytes(
        py: Python<'_>,
        data: &[u8],
        name: &str,
        base: Option<PathBuf>,
    ) -> PyResult<Self> {
        let bytes: Arc<[u8]> = data.into();
        py.detach(|| Self::from_parts(bytes, base, name, None))
    }

    /// Pickling: rebuilt from the same bytes, folder, name and path.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, PickleArgs<'py>)> {
        let py = slf.py();
        let m = slf.get();
        let ctor = slf.get_type().getattr("_unpickle")?;
        Ok((
            ctor,
            (
                PyBytes::new(py, &m.bytes),
                m.character.name.clone(),
                m.base.clone(),
                m.path.clone(),
            ),
        ))
    }

    /// Used by pickle.
    #[staticmethod]
    fn _unpickle(
        py: Python<'_>,
        data: &[u8],
        name: String,
        base: Option<PathBuf>,
        path: Option<PathBuf>,
    ) -> PyResult<Self> {
        let bytes: Arc<[u8]> = data.into();
        py.detach(|| Self::from_parts(bytes, base, &name, path))
    }

    /// The model's name (the file name).
    #[getter]
    fn name(&self) -> &str {
        &self.character.name
    }

    /// The path it was loaded from (`None` for bytes).
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.path.clone()
    }

    /// Joint names, in skeleton order (every glTF node is a joint).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.character.skeleton.names().to_vec()
    }

    /// Each joint's parent index, -1 for a root.
    #[getter]
    fn parents(&self) -> Vec<i64> {
        (0..self.character.skeleton.len())
            .map(|i| self.character.skeleton.parent(i).map_or(-1, |p| p as i64))
            .collect()
    }

    /// Number of joints.
    #[getter]
    fn joint_count(&self) -> usize {
        self.character.joint_count()
    }

    /// Total vertices over the meshes.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.character.vertex_count()
    }

    /// Clip names, in file order.
    #[getter]
    fn clip_names(&self) -> Vec<String> {
        self.gltf
            .animations
            .iter()
            .map(|a| a.name.clone())
            .collect()
    }

    /// The clips: a list of dicts with `name`, `index`, `start`, `end`, `duration` (seconds on
    /// the glTF timeline) and `events` (names and times).
    #[getter]
    fn clips<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for (i, a) in self.gltf.animations.iter().enumerate() {
            let d = PyDict::new(py);
            d.set_item("name", &a.name)?;
            d.set_item("index", i)?;
            d.set_item("start", a.start)?;
            d.set_item("end", a.end)?;
            d.set_item("duration", a.duration())?;
            let events: Vec<(String, f32)> = self
                .character
                .clips
                .get(i)
                .map(|c| {
                    c.events()
                        .iter()
                        .map(|e| (e.name.to_string(), e.time))
                        .collect()
                })
                .unwrap_or_default();
            d.set_item("events", events)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The meshes (one per glTF primitive of the default scene): a list of dicts with `name`,
    /// `vertices`, `indices` (a uint32 array), `skinned`, `morph_targets`, `has_normals` and
    /// the glTF `node`, `mesh`, `primitive` it came from.
    #[getter]
    fn meshes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for m in &self.character.meshes {
            let d = PyDict::new(py);
            d.set_item("name", &m.name)?;
            d.set_item("vertices", m.vertex_count())?;
            d.set_item("indices", numpy::PyArray1::from_slice(py, &m.indices))?;
            d.set_item("skinned", m.skin.is_some())?;
            d.set_item("morph_targets", m.morph.as_ref().map_or(0, |t| t.len()))?;
            d.set_item("has_normals", m.normals.is_some())?;
            if let Some(s) = m.source {
                d.set_item("node", s.node)?;
                d.set_item("mesh", s.mesh)?;
                d.set_item("primitive", s.primitive)?;
            }
            out.append(d)?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "sinew.Model({:?}: {} joints, {} clips, {} meshes, {} vertices)",
            self.character.name,
            self.character.joint_count(),
            self.gltf.animations.len(),
            self.character.meshes.len(),
            self.character.vertex_count()
        )
    }
}
