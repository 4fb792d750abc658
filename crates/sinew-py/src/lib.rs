//! Python bindings of Sinew: the extension module `sinew._sinew`, re-exported by the Python
//! package `sinew` (crates/sinew-py/python/sinew), built with maturin.
//!
//! - [`Model`](model::Model): a glTF file loaded once (skeleton, clips, meshes) and shared by
//!   instances and batch calls; it pickles by its source bytes so it ships to worker processes.
//! - [`Instance`](instance::Instance): one character on the one evaluation path
//!   ([`sinew_character::CharacterInstance`]): play, cross-fade, speed, advance, pose.
//! - Batch calls that loop in Rust with the GIL released: [`bake`](batch::bake) (the same
//!   frames as `sinew bake`, through [`sinew_character::bake`]) and
//!   [`simulate`](batch::simulate) (the same crowd, statistics and state hash as
//!   `sinew simulate`, through [`sinew_ecs::crowd`]); [`warp_image`](image::warp_image) and
//!   [`bone_heat`](image::bone_heat).
//!
//! Arrays come back without copies (a numpy array over the Rust `Vec`, kept alive by a Rust
//! object as its `base`); input arrays are borrowed read-only; `out=` arrays are written in
//! place. Bad input raises `ValueError` / `TypeError` with Sinew's message.

use pyo3::prelude::*;

mod arrays;
mod batch;
mod errors;
mod image;
mod instance;
mod model;

/// Parses a skinning method name (`SkinMethod::name`: "lbs", "dqs", "cor"; case-insensitive).
fn skin_method(name: &str) -> PyResult<sinew_deform::skin::SkinMethod> {
    use sinew_deform::skin::SkinMethod;
    SkinMethod::ALL
        .into_iter()
        .find(|m| m.name().eq_ignore_ascii_case(name))
        .ok_or_else(|| {
            let names = SkinMethod::ALL.map(SkinMethod::name);
            pyo3::exceptions::PyValueError::new_err(format!(
                "skin must be one of {names:?}, got {name:?}"
            ))
        })
}

/// The extension module.
#[pymodule]
fn _sinew(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::Model>()?;
    m.add_class::<instance::Instance>()?;
    m.add_function(wrap_pyfunction!(batch::bake, m)?)?;
    m.add_function(wrap_pyfunction!(batch::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(image::warp_image, m)?)?;
    m.add_function(wrap_pyfunction!(image::bone_heat, m)?)?;
    let names = sinew_deform::skin::SkinMethod::ALL.map(sinew_deform::skin::SkinMethod::name);
    m.add("SKIN_METHODS", names.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
