//! The block loop shared by the SIMD skinning kernels (`avx2`, 8 vertices per block; `sse2`,
//! 4): it hands each kernel raw pointers to one block of vertices at a time, and runs the
//! tail (fewer than a block) through the same block code on padded stack copies, so every
//! vertex sees exactly the same operations wherever it sits — results do not depend on
//! chunking or thread count.

use glam::{Vec3, Vec4};

use super::Range;

/// Largest K the tail buffers hold; larger K use the scalar path (decided per call).
pub(crate) const MAX_K: usize = 32;

/// Most vertices per block of any kernel.
const MAX_W: usize = 8;

/// Raw pointers to one block of vertices, `k` influences each (null for absent streams).
#[derive(Clone, Copy)]
pub(crate) struct Block {
    pub joints: *const u16,
    pub weights: *const f32,
    pub pos_in: *const f32,
    pub nrm_in: *const f32,
    pub tan_in: *const f32,
    pub pos_out: *mut f32,
    pub nrm_out: *mut f32,
    pub tan_out: *mut f32,
}

/// Calls `block(blk, has_normals, has_tangents)` for every full block of `W` vertices of `r`,
/// then once for the tail, padded to `W` by repeating its last vertex, whose results are
/// copied back. Normals (tangents) are present when both their input and output are.
///
/// # Safety
/// `W ≤ 8` and `r.k ≤ MAX_K`; `block` reads at most `W` vertices (`r.k` influences each) from
/// the block's inputs, writes at most `W` to its outputs, and leaves the normal and tangent
/// pointers alone when their flag is false.
pub(crate) unsafe fn drive<const W: usize>(r: Range, mut block: impl FnMut(Block, bool, bool)) {
    debug_assert!(W <= MAX_W && r.k <= MAX_K);
    let k = r.k;
    let n = r.pos_in.len();
    let has_n = r.nrm_in.is_some() && r.nrm_out.is_some();
    let has_t = r.tan_in.is_some() && r.tan_out.is_some();
    let nrm_in = r
        .nrm_in
        .map_or(core::ptr::null(), |s| s.as_ptr().cast::<f32>());
    let tan_in = r
        .tan_in
        .map_or(core::ptr::null(), |s| s.as_ptr().cast::<f32>());
    let mut nrm_out = r.nrm_out;
    let mut tan_out = r.tan_out;
    let nrm_out_p = nrm_out
        .as_deref_mut()
        .map_or(core::ptr::null_mut(), |s| s.as_mut_ptr().cast::<f32>());
    let tan_out_p = tan_out
        .as_deref_mut()
        .map_or(core::ptr::null_mut(), |s| s.as_mut_ptr().cast::<f32>());
    let pos_in = r.pos_in.as_ptr().cast::<f32>();
    let pos_out = r.pos_out.as_mut_ptr().cast::<f32>();
    let full = n / W;
    // SAFETY: blocks b < full lie inside every stream (all have length n, checked by the
    // caller); absent streams stay null and are never offset or dereferenced.
    unsafe {
        for b in 0..full {
            let v = b * W;
            let opt = |p: *const f32, on: bool, width: usize| if on { p.add(v * width) } else { p };
            let opt_mut =
                |p: *mut f32, on: bool, width: usize| if on { p.add(v * width) } else { p };
            block(
                Block {
                    joints: r.joints.as_ptr().add(v * k),
                    weights: r.weights.as_ptr().add(v * k),
                    pos_in: pos_in.add(v * 3),
                    nrm_in: opt(nrm_in, has_n, 3),
                    tan_in: opt(tan_in, has_t, 4),
                    pos_out: pos_out.add(v * 3),
                    nrm_out: opt_mut(nrm_out_p, has_n, 3),
                    tan_out: opt_mut(tan_out_p, has_t, 4),
                },
                has_n,
                has_t,
            );
        }
    }
    let start = full * W;
    let rem = n - start;
    if rem == 0 {
        return;
    }
    // Tail: pad to W by repeating the last vertex, run the same block code, copy back.
    let mut joints = [0u16; MAX_W * MAX_K];
    let mut weights = [0f32; MAX_W * MAX_K];
    let mut p_in = [Vec3::ZERO; MAX_W];
    let mut n_in = [Vec3::Z; MAX_W];
    let mut t_in = [Vec4::X; MAX_W];
    let mut p_out = [Vec3::ZERO; MAX_W];
    let mut n_out = [Vec3::ZERO; MAX_W];
    let mut t_out = [Vec4::ZERO; MAX_W];
    for lane in 0..W {
        let v = start + lane.min(rem - 1);
        joints[lane * k..(lane + 1) * k].copy_from_slice(&r.joints[v * k..(v + 1) * k]);
        weights[lane * k..(lane + 1) * k].copy_from_slice(&r.weights[v * k..(v + 1) * k]);
        p_in[lane] = r.pos_in[v];
        if let Some(s) = r.nrm_in {
            n_in[lane] = s[v];
        }
        if let Some(s) = r.tan_in {
            t_in[lane] = s[v];
        }
    }
    block(
        Block {
            joints: joints.as_ptr(),
            weights: weights.as_ptr(),
            pos_in: p_in.as_ptr().cast::<f32>(),
            nrm_in: n_in.as_ptr().cast::<f32>(),
            tan_in: t_in.as_ptr().cast::<f32>(),
            pos_out: p_out.as_mut_ptr().cast::<f32>(),
            nrm_out: n_out.as_mut_ptr().cast::<f32>(),
            tan_out: t_out.as_mut_ptr().cast::<f32>(),
        },
        has_n,
        has_t,
    );
    r.pos_out[start..].copy_from_slice(&p_out[..rem]);
    if let Some(s) = nrm_out {
        s[start..].copy_from_slice(&n_out[..rem]);
    }
    if let Some(s) = tan_out {
        s[start..].copy_from_slice(&t_out[..rem]);
    }
}

/// Defines a SIMD kernel module's entry points, compiled with `$feature` for blocks of `$w`
/// vertices: `run` (picks a `drive` monomorphised for K = 4, 8 or any, LBS or DQS) and `drive`
/// (the module's `lbs_block` / `dqs_block` over [`drive`]). The invoking module supplies
/// `lbs_block::<K>(k, matrices, has_n, has_t, block)` and `dqs_block::<K>(k, dual_quats, ...)`.
macro_rules! kernel_entry {
    ($feature:literal, $w:literal) => {
        /// Runs `method` over the range (rigid palettes for DQS).
        ///
        /// # Safety
        /// The CPU must have the kernel's features, every joint index in `r.joints` must be
        /// below the palette length (guaranteed by `SkinBinding` validation and the palette
        /// length check), and `r.k <= MAX_K`.
        pub(crate) unsafe fn run(method: SkinMethod, palette: &SkinPalette, r: Range) {
            // SAFETY: forwarded contract.
            unsafe {
                match (method, r.k) {
                    (SkinMethod::Lbs, 4) => drive::<4, false>(palette, r),
                    (SkinMethod::Lbs, 8) => drive::<8, false>(palette, r),
                    (SkinMethod::Lbs, _) => drive::<0, false>(palette, r),
                    (SkinMethod::Dqs, 4) => drive::<4, true>(palette, r),
                    (SkinMethod::Dqs, 8) => drive::<8, true>(palette, r),
                    (SkinMethod::Dqs, _) => drive::<0, true>(palette, r),
                }
            }
        }

        /// Runs the block kernel over the range through the shared block loop
        /// (`blocks::drive`). `K = 0` means "read K at run time".
        ///
        /// # Safety
        /// As [`run`].
        #[target_feature(enable = $feature)]
        unsafe fn drive<const K: usize, const DQS: bool>(palette: &SkinPalette, r: Range) {
            let k = if K == 0 { r.k } else { K };
            let mats = palette.matrices.as_ptr().cast::<f32>();
            let dqs = palette.dual_quats.as_ptr().cast::<f32>();
            // SAFETY: the block kernels read and write exactly `$w` vertices of the block they
            // are given and touch normals and tangents only when present; k ≤ MAX_K and the
            // joint indices are below the palette length (`run`'s contract).
            unsafe {
                super::blocks::drive::<$w>(r, |blk, has_n, has_t| {
                    if DQS {
                        dqs_block::<K>(k, dqs, has_n, has_t, blk);
                    } else {
                        lbs_block::<K>(k, mats, has_n, has_t, blk);
                    }
                });
            }
        }
    };
}
pub(crate) use kernel_entry;
