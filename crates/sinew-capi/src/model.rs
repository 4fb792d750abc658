//! `SinewModel`: a shared, immutable, reference-counted character model (skeleton, skins,
//! clips, meshes) loaded from glTF.

use std::ffi::c_char;
use std::path::Path;
use std::sync::Arc;

use sinew_character::CharacterModel;

use crate::status::{
    Error, Result, SinewStatus, borrow, c_str, check_struct_size, copy_str, guard, guard_value,
    out_ptr, write_out,
};

/// A character model (opaque). Immutable once loaded; reference counted.
///
/// Thread contract: every `sinew_model_*` call may be made from any thread at the same time
/// (the model is never changed). `sinew_model_retain` / `sinew_model_release` are atomic; the
/// model is freed by the release that drops the last reference (instances and worlds hold
/// their own references, so a model may be released while they live).
pub struct SinewModel {
    pub(crate) model: Arc<CharacterModel>,
}

/// Facts about one mesh of a model (see `sinew_model_mesh_info`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct SinewMeshInfo {
    /// Size of this struct in bytes, set by the caller (`sizeof(SinewMeshInfo)`).
    pub struct_size: u32,
    /// Vertices (the length of every vertex stream).
    pub vertex_count: u32,
    /// Triangle indices (0 for a non-indexed mesh).
    pub index_count: u32,
    /// 1 when the mesh has normals (then `normals` may be read).
    pub has_normals: u32,
    /// 1 when the mesh has tangents (xyz + handedness w).
    pub has_tangents: u32,
    /// Morph targets of the mesh.
    pub morph_targets: u32,
    /// Skin index (into the instance's palettes), or -1 for an unskinned mesh.
    pub skin: i32,
}

fn to_model_error(e: impl std::fmt::Display, io: bool) -> Error {
    Error::new(
        if io {
            SinewStatus::SinewEIo
        } else {
            SinewStatus::SinewEModel
        },
        e.to_string(),
    )
}

fn from_gltf(g: &sinew_gltf::Model, name: &str) -> Result<Arc<CharacterModel>> {
    CharacterModel::from_gltf(g, name).map_err(|e| to_model_error(e, false))
}

fn gltf_error(e: sinew_gltf::GltfError) -> Error {
    let io = matches!(e.kind, sinew_gltf::ErrorKind::Io);
    to_model_error(e, io)
}

fn publish(model: Arc<CharacterModel>, out: *mut *mut SinewModel) {
    let handle = model_handle(model);
    // SAFETY: `out` was checked non-NULL by the caller.
    unsafe { write_out(out, handle) };
}

/// A model handle for a model built in Rust (procedural rigs, tests, a Rust host handing
/// models to C code). The handle holds one reference; release it with `sinew_model_release`.
pub fn model_handle(model: Arc<CharacterModel>) -> *mut SinewModel {
    Arc::into_raw(Arc::new(SinewModel { model })).cast_mut()
}

/// Loads a character model from a `.gltf` or `.glb` file. On success `*out` holds one
/// reference (release it with `sinew_model_release`).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_UTF8`, `SINEW_E_IO` (unreadable file), `SINEW_E_MODEL`
/// (malformed glTF or not a character; the message names file, object and index).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `out` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_load(
    path: *const c_char,
    out: *mut *mut SinewModel,
) -> SinewStatus {
    guard("sinew_model_load", || {
        // SAFETY: as documented.
        let path = unsafe { c_str(path, "path") }?;
        let out = out_ptr(out, "out")?;
        let g = sinew_gltf::load(path).map_err(gltf_error)?;
        let name = Path::new(path)
            .file_stem()
            .map_or_else(|| path.to_owned(), |s| s.to_string_lossy().into_owned());
        publish(from_gltf(&g, &name)?, out);
        Ok(())
    })
}

/// Loads a character model from `.gltf` or `.glb` bytes in memory. `folder` (may be NULL) is
/// where relative buffer and image URIs resolve; with NULL only the GLB chunk and data URIs
/// are read. `name` (may be NULL: "model") labels messages. The bytes are not kept.
///
/// Errors: as `sinew_model_load`.
///
/// # Safety
/// `bytes` is valid for `len` bytes; `folder` and `name` are NULL or NUL-terminated; `out` is
/// NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_load_bytes(
    bytes: *const u8,
    len: usize,
    folder: *const c_char,
    name: *const c_char,
    out: *mut *mut SinewModel,
) -> SinewStatus {
    guard("sinew_model_load_bytes", || {
        if bytes.is_null() {
            return Err(Error::null("bytes"));
        }
        let out = out_ptr(out, "out")?;
        // SAFETY: `bytes` is valid for `len` bytes by the caller's contract.
        let data = unsafe { std::slice::from_raw_parts(bytes, len) };
        let folder = if folder.is_null() {
            None
        } else {
            // SAFETY: non-NULL, NUL-terminated by contract.
            Some(Path::new(unsafe { c_str(folder, "folder") }?))
        };
        let name = if name.is_null() {
            "model"
        } else {
            // SAFETY: non-NULL, NUL-terminated by contract.
            unsafe { c_str(name, "name") }?
        };
        let g = sinew_gltf::from_slice(data, folder, name, &sinew_gltf::LoadOptions::default())
            .map_err(gltf_error)?;
        publish(from_gltf(&g, name)?, out);
        Ok(())
    })
}

/// Adds a reference to `model` (NULL is ignored).
///
/// # Safety
/// `model` is NULL or a live model handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_retain(model: *const SinewModel) {
    guard_value("sinew_model_retain", (), || {
        if !model.is_null() {
            // SAFETY: a live handle made by `Arc::into_raw`.
            unsafe { Arc::increment_strong_count(model) };
        }
    });
}

/// Drops a reference to `model`, freeing it with the last one (NULL is ignored).
///
/// # Safety
/// `model` is NULL or a live model handle; the caller gives up this reference.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_release(model: *const SinewModel) {
    guard_value("sinew_model_release", (), || {
        if !model.is_null() {
            // SAFETY: a live handle made by `Arc::into_raw`; this reference is given up.
            drop(unsafe { Arc::from_raw(model) });
        }
    });
}

/// The model behind a handle, or a NULL error.
///
/// # Safety
/// `model` is NULL or a live model handle.
pub(crate) unsafe fn model_ref<'a>(model: *const SinewModel) -> Result<&'a SinewModel> {
    // SAFETY: as documented.
    unsafe { borrow(model, "model") }
}

/// A count of a model, through `out`.
unsafe fn count(
    name: &str,
    model: *const SinewModel,
    out: *mut u32,
    f: impl FnOnce(&CharacterModel) -> usize,
) -> SinewStatus {
    guard(name, || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let out = out_ptr(out, "out")?;
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, f(&m.model) as u32) };
        Ok(())
    })
}

/// Number of clips of the model.
///
/// # Safety
/// `model` is NULL or a live handle; `out` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_clip_count(
    model: *const SinewModel,
    out: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe { count("sinew_model_clip_count", model, out, |m| m.clips.len()) }
}

/// Number of joints of the model's skeleton.
///
/// # Safety
/// As `sinew_model_clip_count`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_joint_count(
    model: *const SinewModel,
    out: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe { count("sinew_model_joint_count", model, out, |m| m.joint_count()) }
}

/// Number of meshes of the model (the `mesh` indices of the instance and world calls).
///
/// # Safety
/// As `sinew_model_clip_count`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_mesh_count(
    model: *const SinewModel,
    out: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe { count("sinew_model_mesh_count", model, out, |m| m.meshes.len()) }
}

/// Number of skins of the model (one palette each).
///
/// # Safety
/// As `sinew_model_clip_count`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_skin_count(
    model: *const SinewModel,
    out: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe { count("sinew_model_skin_count", model, out, |m| m.skins.len()) }
}

/// Joints of skin `skin` (the length of its palette).
///
/// # Safety
/// As `sinew_model_clip_count`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_skin_joint_count(
    model: *const SinewModel,
    skin: u32,
    out: *mut u32,
) -> SinewStatus {
    guard("sinew_model_skin_joint_count", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let out = out_ptr(out, "out")?;
        let s = skin_of(&m.model, skin)?;
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, s as u32) };
        Ok(())
    })
}

pub(crate) fn skin_of(m: &CharacterModel, skin: u32) -> Result<usize> {
    m.skins.get(skin as usize).map(|s| s.len()).ok_or_else(|| {
        Error::invalid(format!(
            "model `{}`: skin {skin} requested, but the model has {} skins",
            m.name,
            m.skins.len()
        ))
    })
}

pub(crate) fn mesh_of(m: &CharacterModel, mesh: u32) -> Result<&sinew_character::MeshAsset> {
    m.meshes.get(mesh as usize).map(|a| &**a).ok_or_else(|| {
        Error::invalid(format!(
            "model `{}`: mesh {mesh} requested, but the model has {} meshes",
            m.name,
            m.meshes.len()
        ))
    })
}

pub(crate) fn clip_of(m: &CharacterModel, clip: u32) -> Result<usize> {
    let c = clip as usize;
    if c < m.clips.len() {
        Ok(c)
    } else {
        Err(Error::new(
            SinewStatus::SinewENotFound,
            format!(
                "model `{}`: clip {clip} requested, but the model has {} clips",
                m.name,
                m.clips.len()
            ),
        ))
    }
}

/// Index of the clip called `name`.
///
/// Errors: `SINEW_E_NOT_FOUND` (the message lists the model's clips).
///
/// # Safety
/// `model` is NULL or a live handle; `name` NULL or NUL-terminated; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_clip_index(
    model: *const SinewModel,
    name: *const c_char,
    out: *mut u32,
) -> SinewStatus {
    guard("sinew_model_clip_index", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        // SAFETY: the caller's contract.
        let name = unsafe { c_str(name, "name") }?;
        let out = out_ptr(out, "out")?;
        let Some(i) = m.model.clip_index(name) else {
            let names: Vec<&str> = m.model.clips.iter().map(|c| c.name()).collect();
            return Err(Error::new(
                SinewStatus::SinewENotFound,
                format!(
                    "model `{}` has no clip named `{name}` (clips: {})",
                    m.model.name,
                    names.join(", ")
                ),
            ));
        };
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, i as u32) };
        Ok(())
    })
}

/// Copies the name of clip `clip` and a NUL into `buf` (`len` bytes); `written` as in
/// `sinew_last_error` (`SINEW_E_BUFFER_TOO_SMALL` with the size needed).
///
/// # Safety
/// `model` NULL or live; `buf` NULL or valid for `len` bytes; `written` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_clip_name(
    model: *const SinewModel,
    clip: u32,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> SinewStatus {
    guard("sinew_model_clip_name", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let written = out_ptr(written, "written")?;
        let c = clip_of(&m.model, clip)?;
        // SAFETY: the caller's contract.
        unsafe { copy_str(m.model.clips[c].name(), buf, len, written) }
    })
}

/// Duration of clip `clip`, seconds.
///
/// # Safety
/// `model` NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_clip_duration(
    model: *const SinewModel,
    clip: u32,
    out: *mut f32,
) -> SinewStatus {
    guard("sinew_model_clip_duration", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let out = out_ptr(out, "out")?;
        let c = clip_of(&m.model, clip)?;
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, m.model.clips[c].duration()) };
        Ok(())
    })
}

/// Copies the name of event `event` of clip `clip` (see `SinewEvent`) into `buf`, as
/// `sinew_model_clip_name` does.
///
/// # Safety
/// As `sinew_model_clip_name`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_event_name(
    model: *const SinewModel,
    clip: u32,
    event: u32,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> SinewStatus {
    guard("sinew_model_event_name", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let written = out_ptr(written, "written")?;
        let c = &m.model.clips[clip_of(&m.model, clip)?];
        let e = c.events().get(event as usize).ok_or_else(|| {
            Error::new(
                SinewStatus::SinewENotFound,
                format!(
                    "clip `{}`: event {event} requested, but the clip has {} events",
                    c.name(),
                    c.events().len()
                ),
            )
        })?;
        // SAFETY: the caller's contract.
        unsafe { copy_str(&e.name, buf, len, written) }
    })
}

/// Facts about mesh `mesh` (vertex and index counts, which streams it has, its skin).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_STRUCT_SIZE` (`out->struct_size` too small),
/// `SINEW_E_INVALID_ARGUMENT` (mesh index past the meshes).
///
/// # Safety
/// `model` NULL or live; `out` NULL or valid for `out->struct_size` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_mesh_info(
    model: *const SinewModel,
    mesh: u32,
    out: *mut SinewMeshInfo,
) -> SinewStatus {
    guard("sinew_model_mesh_info", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let out = out_ptr(out, "out")?;
        // SAFETY: non-NULL; struct_size is its first field.
        unsafe { check_struct_size(out, "SinewMeshInfo") }?;
        let a = mesh_of(&m.model, mesh)?;
        let info = SinewMeshInfo {
            struct_size: size_of::<SinewMeshInfo>() as u32,
            vertex_count: a.vertex_count() as u32,
            index_count: a.indices.len() as u32,
            has_normals: a.normals.is_some().into(),
            has_tangents: a.tangents.is_some().into(),
            morph_targets: a.morph.as_ref().map_or(0, |t| t.len()) as u32,
            skin: a.skin.as_ref().map_or(-1, |(s, _)| *s as i32),
        };
        // SAFETY: checked non-NULL and large enough.
        unsafe { write_out(out, info) };
        Ok(())
    })
}

/// Copies mesh `mesh`'s triangle indices into `out` (`capacity` indices). `needed` gets the
/// index count; with `capacity` below it the call returns `SINEW_E_BUFFER_TOO_SMALL` and
/// writes nothing else (pass `out` NULL, `capacity` 0 to query).
///
/// # Safety
/// `model` NULL or live; `out` NULL or valid for `capacity` indices; `needed` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_model_mesh_indices(
    model: *const SinewModel,
    mesh: u32,
    out: *mut u32,
    capacity: usize,
    needed: *mut usize,
) -> SinewStatus {
    guard("sinew_model_mesh_indices", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        let needed = out_ptr(needed, "needed")?;
        let a = mesh_of(&m.model, mesh)?;
        let n = a.indices.len();
        // SAFETY: checked non-NULL.
        unsafe { write_out(needed, n) };
        if capacity < n || (out.is_null() && n > 0) {
            return Err(crate::too_small("index buffer", capacity, n));
        }
        if n > 0 {
            // SAFETY: `out` holds `capacity >= n` indices.
            unsafe { std::ptr::copy_nonoverlapping(a.indices.as_ptr(), out, n) };
        }
        Ok(())
    })
}
