//! Moving arrays between Python and Rust: results handed over without copying (the numpy
//! array's memory is the Rust `Vec`, owned by a Rust object set as its `base`), inputs and
//! `out=` arrays checked once (dtype, shape, layout) with Sinew's messages.

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::prelude::*;
use numpy::{PyArrayDyn, PyReadwriteArrayDyn, PyUntypedArray};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A numpy array of `shape` over `data` (no copy). `data.len()` must be the shape's product.
pub fn owned<'py>(
    py: Python<'py>,
    data: Vec<f32>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| PyValueError::new_err(format!("internal: array of shape {shape:?}: {e}")))?;
    Ok(a.into_pyarray(py))
}

/// A numpy array's dtype as text, for messages.
fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype().to_string()
}

/// A 1-D sequence of numbers as `f32`: a float32 or float64 numpy array, or a list or tuple
/// of numbers. Values are converted as they are (non-finite values are for the caller to
/// reject with its own message).
///
/// # Errors
/// `TypeError` for another dtype or a non-numeric sequence, `ValueError` for an array that is
/// not 1-D.
pub fn float_vector(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f32>> {
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        if a.ndim() != 1 {
            return Err(PyValueError::new_err(format!(
                "{what} must be a 1-D array, got shape {:?}",
                a.shape()
            )));
        }
        if let Ok(a) = obj.cast::<numpy::PyArray1<f32>>() {
            return Ok(a.readonly().as_array().to_vec());
        }
        if let Ok(a) = obj.cast::<numpy::PyArray1<f64>>() {
            return Ok(a.readonly().as_array().iter().map(|&v| v as f32).collect());
        }
        return Err(PyTypeError::new_err(format!(
            "{what} must be float32 or float64, got dtype {}",
            dtype_name(a)
        )));
    }
    obj.extract::<Vec<f64>>()
        .map(|v| v.into_iter().map(|x| x as f32).collect())
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "{what} must be a 1-D float array or a sequence of numbers, got {}",
                obj.get_type()
                    .name()
                    .map_or_else(|_| "?".to_string(), |n| n.to_string())
            ))
        })
}

/// A caller's `out=` array: float32, C-contiguous, writeable, of exactly `shape`.
///
/// # Errors
/// `TypeError` for a non-array or another dtype, `ValueError` for another shape, a
/// non-contiguous or read-only array.
pub fn out_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    shape: &[usize],
) -> PyResult<PyReadwriteArrayDyn<'py, f32>> {
    let a = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err(format!("{what} must be a numpy array")))?;
    if a.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape {shape:?}, got {:?}",
            a.shape()
        )));
    }
    let f = obj.cast::<PyArrayDyn<f32>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be float32, got dtype {}",
            dtype_name(a)
        ))
    })?;
    if !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!(
            "{what} must be C-contiguous"
        )));
    }
    f.try_readwrite().map_err(|e| {
        PyValueError::new_err(format!(
            "{what} must be writeable and not in use elsewhere: {e}"
        ))
    })
}

/// Either a caller's `out=` array (checked by [`out_array`]) or a new zeroed buffer, to be
/// written by a loop and returned as an array.
pub enum Buffer<'py> {
    /// The caller's array.
    Out(Bound<'py, PyAny>, PyReadwriteArrayDyn<'py, f32>),
    /// A new buffer, handed to numpy when done.
    New(Vec<f32>),
}

impl<'py> Buffer<'py> {
    /// The caller's array under `key` of `out` if given, else a new buffer of `shape`.
    pub fn get(
        out: Option<&Bound<'py, pyo3::types::PyDict>>,
        key: &str,
        shape: &[usize],
    ) -> PyResult<Self> {
        if let Some(o) = out.map(|d| d.get_item(key)).transpose()?.flatten() {
            let rw = out_array(&o, &format!("out[{key:?}]"), shape)?;
            return Ok(Self::Out(o, rw));
        }
        Ok(Self::New(vec![0.0; shape.iter().product()]))
    }

    /// The memory to write.
    pub fn slice(&mut self) -> PyResult<&mut [f32]> {
        match self {
            Self::Out(_, rw) => rw
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(format!("out array: {e}"))),
            Self::New(v) => Ok(v.as_mut_slice()),
        }
    }

    /// The result as a Python object: the caller's array, or the new buffer without a copy.
    pub fn finish(self, py: Python<'py>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
        match self {
            Self::Out(o, rw) => {
                drop(rw);
                Ok(o)
            }
            Self::New(v) => Ok(owned(py, v, shape)?.into_any()),
        }
    }
}

/// An `[N, cols]` array of numbers as `f32` rows: a float32/float64 numpy array or a list of
/// rows. `TypeError` for another dtype, `ValueError` for another shape or a non-finite value.
pub fn float_rows(obj: &Bound<'_, PyAny>, what: &str, cols: usize) -> PyResult<Vec<f32>> {
    let v: Vec<f32> = if let Ok(a) = obj.cast::<PyUntypedArray>() {
        if a.ndim() != 2 || a.shape()[1] != cols {
            return Err(PyValueError::new_err(format!(
                "{what} must have shape [N, {cols}], got {:?}",
                a.shape()
            )));
        }
        if let Ok(a) = obj.cast::<numpy::PyArray2<f32>>() {
            a.readonly().as_array().iter().copied().collect()
        } else if let Ok(a) = obj.cast::<numpy::PyArray2<f64>>() {
            a.readonly().as_array().iter().map(|&x| x as f32).collect()
        } else {
            return Err(PyTypeError::new_err(format!(
                "{what} must be float32 or float64, got dtype {}",
                dtype_name(a)
            )));
        }
    } else {
        let rows: Vec<Vec<f64>> = obj.extract().map_err(|_| {
            PyTypeError::new_err(format!("{what} must be an [N, {cols}] float array"))
        })?;
        if let Some(i) = rows.iter().position(|r| r.len() != cols) {
            return Err(PyValueError::new_err(format!(
                "{what} row {i} has {} values, expected {cols}",
                rows[i].len()
            )));
        }
        rows.into_iter().flatten().map(|x| x as f32).collect()
    };
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}[{}][{}] is {}, not a finite number",
            i / cols,
            i % cols,
            v[i]
        )));
    }
    Ok(v)
}

/// An `[N, cols]` array of non-negative integers (any integer dtype, or a list of rows) as
/// `u32`. `TypeError` for a float or other dtype, `ValueError` for another shape or a value
/// outside `u32`.
pub fn index_rows(obj: &Bound<'_, PyAny>, what: &str, cols: usize) -> PyResult<Vec<u32>> {
    let rows: Vec<i64> = if let Ok(a) = obj.cast::<PyUntypedArray>() {
        if a.ndim() != 2 || a.shape()[1] != cols {
            return Err(PyValueError::new_err(format!(
                "{what} must have shape [N, {cols}], got {:?}",
                a.shape()
            )));
        }
        let kind = a.dtype().kind();
        if kind != b'i' && kind != b'u' {
            return Err(PyTypeError::new_err(format!(
                "{what} must be an integer array, got dtype {}",
                dtype_name(a)
            )));
        }
        // Any integer dtype: read through Python's conversion of the flattened array.
        obj.call_method0("ravel")?
            .call_method0("tolist")?
            .extract()?
    } else {
        let r: Vec<Vec<i64>> = obj.extract().map_err(|_| {
            PyTypeError::new_err(format!("{what} must be an [N, {cols}] integer array"))
        })?;
        if let Some(i) = r.iter().position(|x| x.len() != cols) {
            return Err(PyValueError::new_err(format!(
                "{what} row {i} has {} values, expected {cols}",
                r[i].len()
            )));
        }
        r.into_iter().flatten().collect()
    };
    rows.iter()
        .enumerate()
        .map(|(i, &x)| {
            u32::try_from(x).map_err(|_| {
                PyValueError::new_err(format!(
                    "{what}[{}][{}] is {x}, not a valid index",
                    i / cols,
                    i % cols
                ))
            })
        })
        .collect()
}
