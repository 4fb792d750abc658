//! `sinew.Instance`: one character on the one evaluation path
//! ([`sinew_character::CharacterInstance`]), driven from Python.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sinew_anim::LoopMode;
use sinew_character::{CharacterInstance, PlayParams};

use crate::arrays::Buffer;
use crate::errors::value_error;
use crate::model::Model;

/// One character of a [`Model`]: its player (clip, time, speed, cross-fades, loop mode, root
/// motion), pose, palettes and deformed meshes.
#[pyclass(module = "sinew", name = "Instance")]
pub struct Instance {
    model: Py<Model>,
    inner: CharacterInstance,
    deforms: bool,
}

/// A finite number or a `ValueError` naming it.
fn finite(what: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be finite, got {v}"
        )))
    }
}

/// Row-major 4×4 matrices of an affine transform, appended to `out` (16 floats).
pub fn write_matrix(m: &glam::Affine3A, out: &mut [f32]) {
    let c = glam::Mat4::from(*m).transpose().to_cols_array();
    out.copy_from_slice(&c);
}

impl Instance {
    fn model<'a>(&'a self, py: Python<'a>) -> &'a Model {
        // `frozen` class: `get` needs no borrow.
        self.model.bind(py).get()
    }
}

#[pymethods]
impl Instance {
    /// A character of `model` playing `clip` (a name, an index, or `None` for the first clip)
    /// from `time` at `speed`; meshes skinned with `skin` ("lbs", "dqs"), or not deformed at
    /// all with `skin=None` (pose and palettes only).
    #[new]
    #[pyo3(signature = (model, clip = None, time = 0.0, speed = 1.0, skin = Some("lbs")))]
    fn new(
        py: Python<'_>,
        model: Py<Model>,
        clip: Option<&Bound<'_, PyAny>>,
        time: f64,
        speed: f64,
        skin: Option<&str>,
    ) -> PyResult<Self> {
        let m = model.bind(py).get();
        let clip = m.clip(clip)?;
        let meshes = skin.map(crate::skin_method).transpose()?;
        let params = PlayParams {
            clip,
            time: finite("time", time)? as f32,
            speed: finite("speed", speed)? as f32,
            meshes,
        };
        let mut inner = CharacterInstance::new(&m.character, 0, &params).map_err(value_error)?;
        inner.evaluate();
        if meshes.is_some() {
            inner.deform().map_err(value_error)?;
        }
        Ok(Self {
            model,
            inner,
            deforms: meshes.is_some(),
        })
    }

    /// Switches to `clip` (name or index) at time 0 immediately.
    fn play(&mut self, py: Python<'_>, clip: &Bound<'_, PyAny>) -> PyResult<()> {
        let c = self.model(py).clip_required(clip)?;
        self.inner.player_mut().play(c);
        Ok(())
    }

    /// Fades from the current clip to `clip` (from its time 0) over `duration` seconds.
    fn cross_fade(
        &mut self,
        py: Python<'_>,
        clip: &Bound<'_, PyAny>,
        duration: f64,
    ) -> PyResult<()> {
        let c = self.model(py).clip_required(clip)?;
        let d = finite("duration", duration)?;
        self.inner.player_mut().cross_fade(c, d as f32);
        Ok(())
    }

    /// Moves the current clip's clock to `time` (wrapped when looping, clamped otherwise).
    fn seek(&mut self, time: f64) -> PyResult<()> {
        let t = finite("time", time)?;
        self.inner.player_mut().seek(t as f32);
        Ok(())
    }

    /// Pauses the clocks.
    fn pause(&mut self) {
        self.inner.player_mut().pause();
    }

    /// Resumes the clocks.
    fn resume(&mut self) {
        self.inner.player_mut().resume();
    }

    /// Whether the clocks are paused.
    #[getter]
    fn paused(&self) -> bool {
        self.inner.player().is_paused()
    }

    /// Playback speed (negative plays backwards).
    #[getter]
    fn get_speed(&self) -> f32 {
        self.inner.player().speed()
    }

    /// Sets the playback speed.
    #[setter]
    fn set_speed(&mut self, speed: f64) -> PyResult<()> {
        let s = finite("speed", speed)?;
        self.inner.player_mut().set_speed(s as f32);
        Ok(())
    }

    /// Loop mode: "loop", "clamp" or "pingpong".
    #[getter]
    fn get_loop_mode(&self) -> &'static str {
        match self.inner.player().loop_mode() {
            LoopMode::Loop => "loop",
            LoopMode::Clamp => "clamp",
            LoopMode::PingPong => "pingpong",
        }
    }

    /// Sets the loop mode.
    #[setter]
    fn set_loop_mode(&mut self, mode: &str) -> PyResult<()> {
        let m = match mode.to_ascii_lowercase().as_str() {
            "loop" => LoopMode::Loop,
            "clamp" => LoopMode::Clamp,
            "pingpong" | "ping_pong" => LoopMode::PingPong,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "loop_mode must be \"loop\", \"clamp\" or \"pingpong\", got {mode:?}"
                )));
            }
        };
        self.inner.player_mut().set_loop_mode(m);
        Ok(())
    }

    /// Switches the meshes' skinning method ("lbs", "dqs").
    fn set_skin(&mut self, skin: &str) -> PyResult<()> {
        self.inner.set_skin_method(crate::skin_method(skin)?);
        Ok(())
    }

    /// Extracts root motion from `joint` (index or name), or stops with `None`.
    #[pyo3(signature = (joint))]
    fn set_root_motion(
        &mut self,
        py: Python<'_>,
        joint: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let skel = &self.model(py).character.skeleton;
        let j =
            match joint {
                None => None,
                Some(j) => {
                    if let Ok(i) = j.extract::<usize>() {
                        if i >= skel.len() {
                            return Err(PyValueError::new_err(format!(
                                "joint {i} is past the skeleton's {} joints",
                                skel.len()
                            )));
                        }
                        Some(i)
                    } else {
                        let name: String = j.extract()?;
                        Some(skel.find(&name).ok_or_else(|| {
                            PyValueError::new_err(format!("no joint named {name:?}"))
                        })?)
                    }
                }
            };
        self.inner.player_mut().set_root_motion(j);
        Ok(())
    }

    /// The clip playing (the one fading in during a cross-fade), `None` at the rest pose.
    #[getter]
    fn clip(&self) -> Option<String> {
        self.inner
            .player()
            .clip()
            .and_then(|c| self.inner.model().clips.get(c))
            .map(|c| c.name().to_string())
    }

    /// The current clip's time, seconds.
    #[getter]
    fn clip_time(&self) -> f32 {
        self.inner.player().time()
    }

    /// Time advanced so far, seconds.
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// During a cross-fade: (clip fading out, weight of the clip fading in, from 0 to 1);
    /// else `None`.
    #[getter]
    fn fading(&self) -> Option<(String, f32)> {
        let p = self.inner.player();
        p.fading().map(|(c, _)| {
            (
                self.inner
                    .model()
                    .clips
                    .get(c)
                    .map_or_else(String::new, |c| c.name().to_string()),
                p.current_weight(),
            )
        })
    }

    /// Advances the clocks by `dt` seconds, evaluates the pose (and deforms the meshes), and
    /// returns `(events, root_motion)`: the events crossed, in order, as dicts (`clip`,
    /// `clip_name`, `name`, `time`, `fading_out`), and the root motion since the last call as
    /// a dict (`translation` [x, y, z], `yaw` radians).
    fn advance<'py>(
        &mut self,
        py: Python<'py>,
        dt: f64,
    ) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyDict>)> {
        let dt = finite("dt", dt)?;
        let events = PyList::empty(py);
        let clips = self.inner.model().clips.clone();
        for (clip, e) in self.inner.advance(dt) {
            let d = PyDict::new(py);
            d.set_item("clip", clip)?;
            d.set_item("clip_name", clips.get(clip).map_or("", |c| c.name()))?;
            d.set_item("name", &*e.name)?;
            d.set_item("time", e.time)?;
            d.set_item("fading_out", e.fading_out)?;
            events.append(d)?;
        }
        let rm = self.inner.take_root_motion();
        self.inner.evaluate();
        if self.deforms {
            self.inner.deform().map_err(value_error)?;
        }
        let root = PyDict::new(py);
        root.set_item("translation", rm.translation.to_array())?;
        root.set_item("yaw", rm.yaw)?;
        Ok((events, root))
    }

    /// Model-space joint matrices `[J, 4, 4]` (row-major: `m @ [x, y, z, 1]`), float32;
    /// written into `out` when given.
    #[pyo3(signature = (out = None))]
    fn pose<'py>(
        &self,
        py: Python<'py>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let joints = self.inner.model_pose();
        let shape = [joints.len(), 4, 4];
        let mut buf = match out {
            Some(o) => Buffer::Out(o.clone(), crate::arrays::out_array(o, "out", &shape)?),
            None => Buffer::New(vec![0.0; joints.len() * 16]),
        };
        let s = buf.slice()?;
        for (m, dst) in joints.iter().zip(s.chunks_exact_mut(16)) {
            write_matrix(m, dst);
        }
        buf.finish(py, &shape)
    }

    /// Morph weights of the current pose.
    fn morph_weights(&self) -> Vec<f32> {
        self.inner.pose().morph_weights.clone()
    }

    /// Deformed positions of mesh `mesh` `[V, 3]` (model space), a copy.
    #[pyo3(signature = (mesh = 0))]
    fn positions<'py>(&self, py: Python<'py>, mesh: usize) -> PyResult<Bound<'py, PyAny>> {
        let m = self.mesh(mesh)?;
        let v: Vec<f32> = m
            .streams
            .positions
            .iter()
            .flat_map(|p| p.to_array())
            .collect();
        Ok(crate::arrays::owned(py, v, &[m.streams.positions.len(), 3])?.into_any())
    }

    /// Deformed normals of mesh `mesh` `[V, 3]`, a copy (`None` for a mesh without normals).
    #[pyo3(signature = (mesh = 0))]
    fn normals<'py>(&self, py: Python<'py>, mesh: usize) -> PyResult<Option<Bound<'py, PyAny>>> {
        let m = self.mesh(mesh)?;
        if m.streams.normals.is_empty() {
            return Ok(None);
        }
        let v: Vec<f32> = m
            .streams
            .normals
            .iter()
            .flat_map(|p| p.to_array())
            .collect();
        Ok(Some(
            crate::arrays::owned(py, v, &[m.streams.normals.len(), 3])?.into_any(),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "sinew.Instance({:?}, clip={:?}, time={})",
            self.inner.model().name,
            self.clip(),
            self.inner.player().time()
        )
    }
}

impl Instance {
    fn mesh(&self, mesh: usize) -> PyResult<&sinew_character::MeshInstance> {
        if !self.deforms {
            return Err(PyValueError::new_err(
                "this instance does not deform meshes (created with skin=None)",
            ));
        }
        self.inner.meshes().get(mesh).ok_or_else(|| {
            PyValueError::new_err(format!(
                "mesh {mesh} is past the model's {} meshes",
                self.inner.meshes().len()
            ))
        })
    }
}
