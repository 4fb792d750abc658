//! Batch calls that loop in Rust with the GIL released: `sinew.bake` (the frame loop of
//! `sinew bake`, [`sinew_character::bake`]) and `sinew.simulate` (the crowd of
//! `sinew simulate`, [`sinew_ecs::crowd`]).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sinew_ecs::MeshMode;
use sinew_ecs::crowd::SimulateConfig;

use crate::arrays::{Buffer, float_vector};
use crate::errors::value_error;
use crate::instance::write_matrix;
use crate::model::Model;

/// Bakes `clip` of `model` at `times` (seconds on the glTF timeline, clamped to the clip's
/// range; or every `1/fps` s; or, with neither, at the clip's key times) with meshes skinned
/// by `skin`, exactly as `sinew bake`. Returns a dict: `times` `[T]`, `positions` `[T, V, 3]`
/// and `normals` `[T, V, 3]` (model space; the meshes concatenated in the model's order;
/// `normals` is `None` unless every mesh has normals), `joints` `[T, J, 4, 4]` model-space
/// joint matrices (row-major), and `primitives`: per mesh its glTF `node`, `mesh`,
/// `primitive` and its `start` and `count` along V. Arrays are float32, handed over without a
/// copy, or written into the arrays of `out` (a dict with any of `positions`, `normals`,
/// `joints`).
#[pyfunction]
#[pyo3(signature = (model, clip = None, times = None, *, fps = None, skin = "lbs", out = None))]
pub fn bake<'py>(
    py: Python<'py>,
    model: &Bound<'py, Model>,
    clip: Option<&Bound<'py, PyAny>>,
    times: Option<&Bound<'py, PyAny>>,
    fps: Option<f64>,
    skin: &str,
    out: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let _span = tracing::info_span!("py_bake").entered();
    let m = model.get();
    let method = crate::skin_method(skin)?;
    let clip = m.clip(clip)?;
    let given = times.map(|t| float_vector(t, "times")).transpose()?;
    let times =
        sinew_character::bake::sample_times(&m.gltf, clip, given.as_deref(), fps.map(|f| f as f32))
            .map_err(value_error)?;

    let character = m.character.clone();
    let meshes: Vec<_> = character
        .meshes
        .iter()
        .filter(|a| a.source.is_some())
        .cloned()
        .collect();
    let vertices: usize = meshes.iter().map(|a| a.vertex_count()).sum();
    let with_normals = !meshes.is_empty() && meshes.iter().all(|a| a.normals.is_some());
    let joints = character.joint_count();
    let t = times.len();
    let vshape = [t, vertices, 3];
    let jshape = [t, joints, 4, 4];

    let mut positions = Buffer::get(out, "positions", &vshape)?;
    let mut normals = with_normals
        .then(|| Buffer::get(out, "normals", &vshape))
        .transpose()?;
    let mut matrices = Buffer::get(out, "joints", &jshape)?;
    {
        let pos = positions.slice()?;
        let mut nrm = normals.as_mut().map(Buffer::slice).transpose()?;
        let mat = matrices.slice()?;
        let times = &times;
        py.detach(|| {
            sinew_character::bake::bake_frames(&character, clip, times, method, |f, inst| {
                let mut v0 = 0;
                for mi in inst.meshes() {
                    if mi.mesh.source.is_none() {
                        continue;
                    }
                    let s = &mi.streams;
                    let n = s.positions.len();
                    let base = (f * vertices + v0) * 3;
                    let dst = &mut pos[base..base + n * 3];
                    for (d, p) in dst.chunks_exact_mut(3).zip(&s.positions) {
                        d.copy_from_slice(&p.to_array());
                    }
                    if let Some(nrm) = nrm.as_deref_mut() {
                        if s.normals.len() != n {
                            return Err(sinew_character::CharacterError::Deform {
                                mesh: mi.mesh.name.clone(),
                                error: format!(
                                    "{} deformed normals for {n} positions",
                                    s.normals.len()
                                ),
                            });
                        }
                        let dst = &mut nrm[base..base + n * 3];
                        for (d, p) in dst.chunks_exact_mut(3).zip(&s.normals) {
                            d.copy_from_slice(&p.to_array());
                        }
                    }
                    v0 += n;
                }
                let jm = &mut mat[f * joints * 16..(f + 1) * joints * 16];
                for (m, d) in inst.model_pose().iter().zip(jm.chunks_exact_mut(16)) {
                    write_matrix(m, d);
                }
                Ok(())
            })
        })
        .map_err(value_error)?;
    }

    let d = PyDict::new(py);
    d.set_item("model", &character.name)?;
    d.set_item("clip", clip.map(|c| m.gltf.animations[c].name.clone()))?;
    d.set_item("skin", skin.to_ascii_lowercase())?;
    d.set_item("times", crate::arrays::owned(py, times, &[t])?)?;
    d.set_item("positions", positions.finish(py, &vshape)?)?;
    match normals {
        Some(n) => d.set_item("normals", n.finish(py, &vshape)?)?,
        None => d.set_item("normals", py.None())?,
    }
    d.set_item("joints", matrices.finish(py, &jshape)?)?;
    let prims = PyList::empty(py);
    let mut start = 0;
    for a in &meshes {
        let Some(s) = a.source else { continue };
        let p = PyDict::new(py);
        p.set_item("node", s.node)?;
        p.set_item("mesh", s.mesh)?;
        p.set_item("primitive", s.primitive)?;
        p.set_item("start", start)?;
        p.set_item("count", a.vertex_count())?;
        start += a.vertex_count();
        prims.append(p)?;
    }
    d.set_item("primitives", prims)?;
    Ok(d)
}

/// Runs `count` characters of `model` for `seconds` at `hz` fixed steps through the Sinew
/// runtime, exactly as `sinew simulate --model FILE` does (same crowd, same cross-fade
/// schedule), with meshes skinned by `skin` ("lbs", "dqs", or "none" for no meshes) on
/// `threads` compute threads (default: all cores; the process's first runtime fixes the pool).
/// Returns the dict `sinew simulate --json` prints (timings, throughput, peak memory,
/// `state_hash` as 16 hex digits).
#[pyfunction]
#[pyo3(signature = (model, count = 1000, seconds = 5.0, hz = 60.0, skin = "lbs", threads = None))]
pub fn simulate<'py>(
    py: Python<'py>,
    model: &Bound<'py, Model>,
    count: usize,
    seconds: f64,
    hz: f64,
    skin: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = model.get();
    let meshes = if skin.eq_ignore_ascii_case("none") {
        MeshMode::None
    } else {
        MeshMode::Cpu(crate::skin_method(skin)?)
    };
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(PyValueError::new_err("threads must be at least 1"));
    }
    let config = SimulateConfig {
        count,
        seconds,
        hz,
        meshes,
        threads,
    };
    let character = m.character.clone();
    let r = py
        .detach(|| sinew_ecs::crowd::simulate(&character, &config, |_| {}))
        .map_err(value_error)?;
    let stat = |s: sinew_ecs::crowd::Stat| -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("mean", s.mean)?;
        d.set_item("p50", s.p50)?;
        d.set_item("p95", s.p95)?;
        Ok(d)
    };
    let d = PyDict::new(py);
    d.set_item("model", &character.name)?;
    d.set_item("count", count)?;
    d.set_item("joints_per_character", character.joint_count())?;
    d.set_item(
        "vertices_per_character",
        if meshes == MeshMode::None {
            0
        } else {
            character.vertex_count()
        },
    )?;
    d.set_item("frames", r.frames)?;
    d.set_item("hz", hz)?;
    d.set_item("threads", r.threads)?;
    d.set_item("skin", skin.to_ascii_lowercase())?;
    d.set_item("frame_ms", stat(r.frame_ms)?)?;
    let stages = PyDict::new(py);
    for (name, s) in r.stages {
        stages.set_item(name, stat(s)?)?;
    }
    d.set_item("stages", stages)?;
    d.set_item("joints_per_s", r.joints_per_s)?;
    d.set_item("vertices_per_s", r.vertices_per_s)?;
    d.set_item("peak_rss_bytes", r.peak_rss_bytes)?;
    d.set_item("state_hash", format!("{:016x}", r.state_hash))?;
    Ok(d)
}
