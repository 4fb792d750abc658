//! Sinew's errors as Python exceptions: bad input is a `ValueError` carrying Sinew's message,
//! an unreadable file an `OSError` (`FileNotFoundError` when it does not exist).

use pyo3::PyErr;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};

/// A `ValueError` with `e`'s message.
pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A glTF import error: `OSError` for I/O, else `ValueError`.
pub fn gltf_error(e: &sinew_gltf::GltfError) -> PyErr {
    match e.kind {
        sinew_gltf::ErrorKind::Io => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A file read error naming the path.
pub fn io_error(path: &std::path::Path, e: &std::io::Error) -> PyErr {
    let msg = format!("cannot read {}: {e}", path.display());
    if e.kind() == std::io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err(msg)
    } else {
        PyOSError::new_err(msg)
    }
}
