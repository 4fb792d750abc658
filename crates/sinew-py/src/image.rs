//! `sinew.warp_image` (MLS grid warp, `sinew_deform::warp`) and `sinew.bone_heat`
//! (`sinew_weights::bone_heat`), with the GIL released.

use glam::{Vec2, Vec3};
use numpy::PyUntypedArray;
use numpy::prelude::*;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use sinew_deform::warp::{ImageWarp, MlsMethod};
use sinew_weights::{HeatOptions, OpenMeshPolicy};

use crate::arrays::{float_rows, index_rows};
use crate::errors::value_error;

fn points(v: &[f32]) -> Vec<Vec2> {
    v.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect()
}

/// Warps an RGBA image (`[H, W, 4]` uint8, borrowed read-only) by moving least squares so
/// that the points `src_handles` (`[N, 2]`, pixel x, y) move to `dst_handles`, with `method`
/// "rigid", "similarity" or "affine", weight exponent `alpha`, on a `grid × grid` cell grid
/// (default 64, at most the image's smaller side) — what `sinew warp` does. Returns a new `[H, W, 4]` uint8 array (no copy), or writes `out`.
#[pyfunction]
#[pyo3(signature = (rgba, src_handles, dst_handles, method = "rigid", *, alpha = 1.0, grid = None, out = None))]
#[allow(clippy::too_many_arguments)]
pub fn warp_image<'py>(
    py: Python<'py>,
    rgba: &Bound<'py, PyAny>,
    src_handles: &Bound<'py, PyAny>,
    dst_handles: &Bound<'py, PyAny>,
    method: &str,
    alpha: f32,
    grid: Option<usize>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let method: MlsMethod = method.parse().map_err(PyValueError::new_err)?;
    let a = rgba
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err("rgba must be a numpy array of shape [H, W, 4]"))?;
    let shape = a.shape().to_vec();
    if shape.len() != 3 || shape[2] != 4 {
        return Err(PyValueError::new_err(format!(
            "rgba must have shape [H, W, 4], got {shape:?}"
        )));
    }
    let img = rgba.cast::<numpy::PyArray3<u8>>().map_err(|_| {
        PyTypeError::new_err(format!("rgba must be uint8, got dtype {}", a.dtype()))
    })?;
    let (h, w) = (shape[0], shape[1]);
    let grid = grid.unwrap_or_else(|| 64.min(w.min(h)).max(1));
    let (wu, hu) = (
        u32::try_from(w).map_err(value_error)?,
        u32::try_from(h).map_err(value_error)?,
    );
    let src = points(&float_rows(src_handles, "src_handles", 2)?);
    let dst = points(&float_rows(dst_handles, "dst_handles", 2)?);
    if src.len() != dst.len() {
        return Err(PyValueError::new_err(format!(
            "src_handles has {} points but dst_handles has {}",
            src.len(),
            dst.len()
        )));
    }
    let ro = img.readonly();
    let pixels: Vec<u8> = match ro.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => ro.as_array().iter().copied().collect(),
    };
    let src_img = image::RgbaImage::from_raw(wu, hu, pixels)
        .ok_or_else(|| PyValueError::new_err("rgba: pixel buffer does not match its shape"))?;
    let result = py.detach(|| -> Result<image::RgbaImage, String> {
        let mut warp =
            ImageWarp::new(wu, hu, method, alpha, grid, &src).map_err(|e| e.to_string())?;
        let mut dst_img = image::RgbaImage::new(wu, hu);
        warp.warp(&dst, &src_img, &mut dst_img)
            .map_err(|e| e.to_string())?;
        Ok(dst_img)
    });
    let dst_img = result.map_err(PyValueError::new_err)?;
    let raw = dst_img.into_raw();
    match out {
        Some(o) => {
            let oa = o.cast::<numpy::PyArray3<u8>>().map_err(|_| {
                PyTypeError::new_err("out must be a uint8 numpy array of shape [H, W, 4]")
            })?;
            if oa.shape() != shape.as_slice() {
                return Err(PyValueError::new_err(format!(
                    "out must have shape {shape:?}, got {:?}",
                    oa.shape()
                )));
            }
            let mut rw = oa
                .try_readwrite()
                .map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
            let s = rw
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(format!("out must be C-contiguous: {e}")))?;
            s.copy_from_slice(&raw);
            Ok(o.clone())
        }
        None => {
            let arr =
                numpy::ndarray::Array3::from_shape_vec((h, w, 4), raw).map_err(value_error)?;
            Ok(arr.into_pyarray(py).into_any())
        }
    }
}

/// Bone-heat skin weights (Baran & Popović 2007, `sinew weights`' solver): for a closed
/// triangle mesh (`positions` `[V, 3]`, `triangles` `[F, 3]` integer indices) and a skeleton
/// given by model-space `joint_positions` `[J, 3]` and `parents` (`[J]`, -1 for a root; each
/// joint with a parent makes a bone from the parent to it), returns the weights `[V, J]`
/// (float64, rows summing to 1, no copy). `visibility` tests bone visibility (the paper's
/// method), `weld` merges coincident vertices first, `allow_open_mesh` accepts meshes with
/// holes.
#[pyfunction]
#[pyo3(signature = (positions, triangles, joint_positions, parents, *, visibility = true, weld = true, allow_open_mesh = false))]
#[allow(clippy::too_many_arguments)]
pub fn bone_heat<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    triangles: &Bound<'py, PyAny>,
    joint_positions: &Bound<'py, PyAny>,
    parents: Vec<i64>,
    visibility: bool,
    weld: bool,
    allow_open_mesh: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let p = float_rows(positions, "positions", 3)?;
    let p: Vec<Vec3> = p.chunks_exact(3).map(Vec3::from_slice).collect();
    let t = index_rows(triangles, "triangles", 3)?;
    let t: Vec<[u32; 3]> = t.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let j = float_rows(joint_positions, "joint_positions", 3)?;
    let j: Vec<Vec3> = j.chunks_exact(3).map(Vec3::from_slice).collect();
    if parents.len() != j.len() {
        return Err(PyValueError::new_err(format!(
            "parents has {} entries but joint_positions has {} joints",
            parents.len(),
            j.len()
        )));
    }
    let joints = j.len();
    let parents: Vec<Option<u16>> = parents
        .iter()
        .enumerate()
        .map(|(i, &q)| match q {
            -1 => Ok(None),
            q if q >= 0 && (q as usize) < joints && q as usize != i => Ok(Some(q as u16)),
            q => Err(PyValueError::new_err(format!(
                "parents[{i}] is {q}: must be -1 or another joint's index below {joints}"
            ))),
        })
        .collect::<PyResult<_>>()?;
    if joints > usize::from(u16::MAX) {
        return Err(PyValueError::new_err(format!(
            "{joints} joints: at most {} are supported",
            u16::MAX
        )));
    }
    let bones = sinew_weights::bones_from_skeleton(&j, &parents);
    let options = HeatOptions {
        visibility,
        weld,
        open_mesh: if allow_open_mesh {
            OpenMeshPolicy::Proceed
        } else {
            OpenMeshPolicy::Error
        },
        ..HeatOptions::default()
    };
    let w = py
        .detach(|| sinew_weights::bone_heat(&p, &t, &bones, joints, &options))
        .map_err(value_error)?;
    let arr =
        numpy::ndarray::Array2::from_shape_vec((w.rows, w.cols), w.values).map_err(value_error)?;
    Ok(arr.into_pyarray(py).into_any())
}
