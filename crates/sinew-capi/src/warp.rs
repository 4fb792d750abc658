//! `SinewWarp`: an MLS image warp (`sinew_deform::warp::ImageWarp`) of a caller-owned RGBA8
//! buffer.

use glam::Vec2;
use image::RgbaImage;
use sinew_deform::warp::{ImageWarp, MlsMethod};

use crate::status::{
    Error, Result, SinewStatus, borrow, borrow_mut, check_struct_size, guard, out_ptr, write_out,
};

/// An image warp (opaque): a grid over a `width × height` image moved by moving-least-squares
/// from rest handles to per-call targets, and its resampling buffers.
///
/// Thread contract: one thread at a time; different warps may run on different threads. The
/// warp itself runs on Sinew's rayon pool. `sinew_warp_apply` allocates nothing.
pub struct SinewWarp {
    warp: ImageWarp,
    targets: Vec<Vec2>,
    src: RgbaImage,
    dst: RgbaImage,
}

/// MLS families (`SinewWarpDesc::method`).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SinewMlsMethod {
    /// Best affine map per point (needs 3 non-collinear handles).
    SinewMlsAffine = 0,
    /// Best similarity per point (needs 2 handles).
    SinewMlsSimilarity = 1,
    /// Best rigid map per point (needs 2 handles).
    SinewMlsRigid = 2,
}

/// How a warp is built (see `sinew_warp_create`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SinewWarpDesc {
    /// Size of this struct in bytes (`sizeof(SinewWarpDesc)`).
    pub struct_size: u32,
    /// Image width in pixels (>= 2).
    pub width: u32,
    /// Image height in pixels (>= 2).
    pub height: u32,
    /// Grid cells per axis (1 ..= min(width, height)).
    pub cells: u32,
    /// A `SinewMlsMethod`.
    pub method: u32,
    /// Weight falloff exponent α (weights `1 / |p - v|^(2α)`), > 0; 1 is the paper's.
    pub alpha: f32,
    /// Rest handle positions, `handle_count` pairs of x, y in pixels (inside the image).
    pub rest_handles: *const f32,
    /// Number of handles.
    pub handle_count: u32,
    /// Reserved, set to 0.
    pub reserved: u32,
}

/// Builds a warp (the MLS weights are precomputed here). On success `*out` holds it (destroy
/// with `sinew_warp_destroy`).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_STRUCT_SIZE`, `SINEW_E_INVALID_ARGUMENT` (image size,
/// grid, method, too few / coincident / collinear handles, handles outside the image).
///
/// # Safety
/// `desc` NULL or valid for `desc->struct_size` bytes, its `rest_handles` valid for
/// `2 * handle_count` floats; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_warp_create(
    desc: *const SinewWarpDesc,
    out: *mut *mut SinewWarp,
) -> SinewStatus {
    guard("sinew_warp_create", || {
        // SAFETY: the caller's contract.
        let d = unsafe { borrow(desc, "desc") }?;
        // SAFETY: non-NULL; struct_size is the first field.
        unsafe { check_struct_size(desc, "SinewWarpDesc") }?;
        let out = out_ptr(out, "out")?;
        let method = match d.method {
            0 => MlsMethod::Affine,
            1 => MlsMethod::Similarity,
            2 => MlsMethod::Rigid,
            m => return Err(Error::invalid(format!("unknown MLS method {m}"))),
        };
        // SAFETY: `rest_handles` holds `2 * handle_count` floats by contract.
        let rest = unsafe { points(d.rest_handles, d.handle_count, "desc.rest_handles") }?;
        let warp = ImageWarp::new(d.width, d.height, method, d.alpha, d.cells as usize, &rest)
            .map_err(|e| Error::invalid(e.to_string()))?;
        let handle = Box::into_raw(Box::new(SinewWarp {
            warp,
            targets: rest,
            src: RgbaImage::new(d.width, d.height),
            dst: RgbaImage::new(d.width, d.height),
        }));
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, handle) };
        Ok(())
    })
}

/// Reads `n` x, y pairs.
///
/// # Safety
/// `p` NULL or valid for `2 * n` floats.
unsafe fn points(p: *const f32, n: u32, what: &str) -> Result<Vec<Vec2>> {
    if p.is_null() {
        return Err(Error::null(what));
    }
    // SAFETY: the caller's contract.
    let s = unsafe { std::slice::from_raw_parts(p, 2 * n as usize) };
    Ok(s.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect())
}

/// Destroys a warp (NULL is ignored).
///
/// # Safety
/// `warp` NULL or a live warp not used by another thread; invalid afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_warp_destroy(warp: *mut SinewWarp) {
    crate::status::guard_value("sinew_warp_destroy", (), || {
        if !warp.is_null() {
            // SAFETY: made by `Box::into_raw` in `sinew_warp_create`.
            drop(unsafe { Box::from_raw(warp) });
        }
    });
}

/// Warps the RGBA8 image `src` into `dst` (both `width × height` of the warp, rows
/// `src_stride` / `dst_stride` bytes apart, 0 = `4 * width`) for handle `targets`
/// (`handle_count` x, y pairs, inside the image). Output pixels no deformed cell covers are
/// transparent black. `src` and `dst` must not overlap.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (handle count, a stride below one row,
/// targets outside the image or not finite); nothing is written then.
///
/// # Safety
/// `warp` NULL or live and used by this thread only; `targets` NULL or `2 * handle_count`
/// floats; `src` / `dst` NULL or `height` rows of their stride.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_warp_apply(
    warp: *mut SinewWarp,
    targets: *const f32,
    handle_count: u32,
    src: *const u8,
    src_stride: u32,
    dst: *mut u8,
    dst_stride: u32,
) -> SinewStatus {
    guard("sinew_warp_apply", || {
        // SAFETY: the caller's contract.
        let w = unsafe { borrow_mut(warp, "warp") }?;
        if targets.is_null() {
            return Err(Error::null("targets"));
        }
        if src.is_null() {
            return Err(Error::null("src"));
        }
        let dst = out_ptr(dst, "dst")?;
        let n = w.targets.len();
        if handle_count as usize != n {
            return Err(Error::invalid(format!(
                "{handle_count} targets given, the warp has {n} handles"
            )));
        }
        let (width, height) = (w.warp.width() as usize, w.warp.height() as usize);
        let row = 4 * width;
        let stride = |s: u32, name: &str| -> Result<usize> {
            match s as usize {
                0 => Ok(row),
                s if s >= row => Ok(s),
                s => Err(Error::invalid(format!(
                    "{name} is {s} bytes, less than one row ({row})"
                ))),
            }
        };
        let (ss, ds) = (
            stride(src_stride, "src_stride")?,
            stride(dst_stride, "dst_stride")?,
        );
        // SAFETY: `targets` holds `2 * n` floats by contract.
        let t = unsafe { std::slice::from_raw_parts(targets, 2 * n) };
        for (o, c) in w.targets.iter_mut().zip(t.chunks_exact(2)) {
            *o = Vec2::new(c[0], c[1]);
        }
        for (y, r) in w.src.chunks_exact_mut(row).enumerate() {
            // SAFETY: `src` holds `height` rows `ss` bytes apart, each at least `row` long.
            let s = unsafe { std::slice::from_raw_parts(src.add(y * ss), row) };
            r.copy_from_slice(s);
        }
        let SinewWarp {
            warp,
            targets,
            src: s,
            dst: d,
        } = w;
        warp.warp(targets, s, d)
            .map_err(|e| Error::invalid(e.to_string()))?;
        for (y, r) in d.chunks_exact(row).enumerate().take(height) {
            // SAFETY: `dst` holds `height` rows `ds` bytes apart, each at least `row` long, and
            // does not overlap `src` or the warp's buffers.
            unsafe { std::ptr::copy_nonoverlapping(r.as_ptr(), dst.add(y * ds), row) };
        }
        Ok(())
    })
}
