//! The block loop shared by the SIMD skinning kernels (`avx2`, 8 vertices per block; `sse2`,
//! 4): it hands each kernel raw pointers to one block of vertices at a time, and runs the
//! tail (fewer than a block) through the same block code on padded stack copies, so every
//! vertex sees exactly the same operations wherever it sits — results do not depend on
//! chunking or thread count.

use glam::{Vec3, Vec4};

use super::range::Parts;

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
    /// CoR centres (xyz per vertex); null unless the method is CoR.
    pub cor: *const f32,
    pub pos_out: *mut f32,
    pub nrm_out: *mut f32,
    pub tan_out: *mut f32,
}

impl Block {
    /// The next block of `w` vertices (`k` influences each); absent streams stay null.
    ///
    /// # Safety
    /// The streams must extend at least `w` vertices past this block's start (pointer
    /// arithmetic only: nothing is read).
    #[inline(always)]
    pub unsafe fn advance(self, w: usize, k: usize, has_n: bool, has_t: bool) -> Block {
        // SAFETY: offsets within the streams (the caller's contract); absent streams (null)
        // are not offset.
        unsafe {
            let opt = |p: *const f32, on: bool, width: usize| if on { p.add(w * width) } else { p };
            let opt_mut =
                |p: *mut f32, on: bool, width: usize| if on { p.add(w * width) } else { p };
            Block {
                joints: self.joints.add(w * k),
                weights: self.weights.add(w * k),
                pos_in: self.pos_in.add(w * 3),
                nrm_in: opt(self.nrm_in, has_n, 3),
                tan_in: opt(self.tan_in, has_t, 4),
                cor: opt(self.cor, !self.cor.is_null(), 3),
                pos_out: self.pos_out.add(w * 3),
                nrm_out: opt_mut(self.nrm_out, has_n, 3),
                tan_out: opt_mut(self.tan_out, has_t, 4),
            }
        }
    }
}

/// Calls `blocks(first, count, has_normals, has_tangents)` once for the `count` full blocks of
/// `W` vertices of `r` (consecutive, from `first`: the callee steps with [`Block::advance`], so
/// its loop runs inside the kernel's `#[target_feature]` code with the block inlined), then
/// once with `count = 1` for the tail, padded to `W` by repeating its last vertex, whose
/// results are copied back. Normals (tangents) are present when both their input and output
/// are.
///
/// # Safety
/// `W ≤ 8`, `r.k ≤ MAX_K` and `r` is an opened `Range` (streams of one length); `blocks`
/// reads at most `count · W` vertices (`r.k` influences each) from the inputs, writes at most
/// `count · W` to the outputs, and leaves the normal and tangent pointers alone when their
/// flag is false.
pub(crate) unsafe fn drive<const W: usize>(
    r: Parts,
    mut blocks: impl FnMut(Block, usize, bool, bool),
) {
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
    let has_c = !r.centres.is_empty();
    let cor = if has_c {
        r.centres.as_ptr().cast::<f32>()
    } else {
        core::ptr::null()
    };
    let pos_in = r.pos_in.as_ptr().cast::<f32>();
    let pos_out = r.pos_out.as_mut_ptr().cast::<f32>();
    let full = n / W;
    if full > 0 {
        // The `full` blocks lie inside every stream (all have length n, checked by the caller);
        // absent streams stay null and are never offset or dereferenced.
        blocks(
            Block {
                joints: r.joints.as_ptr(),
                weights: r.weights.as_ptr(),
                pos_in,
                nrm_in,
                tan_in,
                cor,
                pos_out,
                nrm_out: nrm_out_p,
                tan_out: tan_out_p,
            },
            full,
            has_n,
            has_t,
        );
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
    let mut c_in = [Vec3::ZERO; MAX_W];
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
        if has_c {
            c_in[lane] = r.centres[v];
        }
        if let Some(s) = r.nrm_in {
            n_in[lane] = s[v];
        }
        if let Some(s) = r.tan_in {
            t_in[lane] = s[v];
        }
    }
    blocks(
        Block {
            joints: joints.as_ptr(),
            weights: weights.as_ptr(),
            pos_in: p_in.as_ptr().cast::<f32>(),
            nrm_in: n_in.as_ptr().cast::<f32>(),
            tan_in: t_in.as_ptr().cast::<f32>(),
            cor: if has_c {
                c_in.as_ptr().cast::<f32>()
            } else {
                core::ptr::null()
            },
            pos_out: p_out.as_mut_ptr().cast::<f32>(),
            nrm_out: n_out.as_mut_ptr().cast::<f32>(),
            tan_out: t_out.as_mut_ptr().cast::<f32>(),
        },
        1,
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
/// (the module's `lbs_block` / `dqs_block` over [`drive`]). `$token` is the type whose value
/// proves the CPU has `$feature` (`()` for the SSE2 baseline). The invoking module supplies
/// `lbs_block::<K>(k, matrices, has_n, has_t, block)` and `dqs_block::<K>(k, dual_quats, ...)`.
macro_rules! kernel_entry {
    ($feature:literal, $w:literal, $token:ty $(, $cor:ident)?) => {
        /// Runs the range's method over it (rigid palettes for DQS). `cpu` proves the CPU has
        /// the kernel's features and `r` is validated (`Range::new`), so this is safe.
        ///
        /// Panics when `r` holds joint indices (a range built for the scalar path) instead of
        /// joint rows.
        pub(crate) fn run(cpu: $token, r: crate::skin::range::Range) {
            assert!(r.rows(), "skin: a SIMD kernel given a scalar range");
            let r = r.into_parts();
            // SAFETY: `cpu` is the token only detection of the kernel's features creates (or,
            // for SSE2, the x86-64 baseline); `r` comes from `Range::new`, which checked every
            // stream against one length, took the joint rows of a validated `SkinBinding`
            // (joints below its palette length), the palette against that length, and
            // `r.k <= MAX_K` for this SIMD path.
            unsafe {
                #[allow(unreachable_patterns)]
                match (r.method, r.k) {
                    (SkinMethod::Lbs, 4) => drive::<4, 0>(cpu, r),
                    (SkinMethod::Lbs, 8) => drive::<8, 0>(cpu, r),
                    (SkinMethod::Lbs, _) => drive::<0, 0>(cpu, r),
                    (SkinMethod::Dqs, 4) => drive::<4, 1>(cpu, r),
                    (SkinMethod::Dqs, 8) => drive::<8, 1>(cpu, r),
                    (SkinMethod::Dqs, _) => drive::<0, 1>(cpu, r),
                    $(
                    (SkinMethod::Cor, 4) => { let _ = stringify!($cor); drive::<4, 2>(cpu, r) }
                    (SkinMethod::Cor, 8) => drive::<8, 2>(cpu, r),
                    (SkinMethod::Cor, _) => drive::<0, 2>(cpu, r),
                    )?
                    // `choose_path` sends CoR to the scalar path where a kernel has no CoR.
                    (SkinMethod::Cor, _) => unreachable!("skin: no CoR kernel for {}", $feature),
                }
            }
        }

        /// Runs the block kernel over the range through the shared block loop
        /// (`blocks::drive`). `K = 0` means "read K at run time"; `M` is the method (0 LBS,
        /// 1 DQS, 2 CoR).
        ///
        /// # Safety
        /// `r` is an opened `Range` of joint rows with `r.k <= MAX_K` (the token proves the
        /// CPU's features).
        #[target_feature(enable = $feature)]
        unsafe fn drive<const K: usize, const M: u8>(
            _cpu: $token,
            r: crate::skin::range::Parts,
        ) {
            let palette = r.palette;
            let k = if K == 0 { r.k } else { K };
            let mats = palette.matrices.as_ptr().cast::<f32>();
            let dqs = palette.dual_quats.as_ptr().cast::<f32>();
            // SAFETY: the block kernels read and write exactly `$w` vertices of each block they
            // are given and touch normals and tangents only when present; k ≤ MAX_K and the
            // joint indices are below the palette length (`run`'s contract).
            unsafe {
                crate::skin::blocks::drive::<$w>(r, |first, count, has_n, has_t| {
                    run_blocks::<K, M>(k, mats, dqs, has_n, has_t, first, count)
                });
            }
        }

        /// Runs `count` consecutive blocks from `first`, in this module's target features so
        /// the block kernel inlines into the loop.
        ///
        /// # Safety
        /// The CPU has the module's features; the streams hold `count` blocks from `first`
        /// (normals and tangents when their flags are set); joint rows of joints below the palette
        /// length.
        #[target_feature(enable = $feature)]
        unsafe fn run_blocks<const K: usize, const M: u8>(
            k: usize,
            mats: *const f32,
            dqs: *const f32,
            has_n: bool,
            has_t: bool,
            first: crate::skin::blocks::Block,
            count: usize,
        ) {
            let mut blk = first;
            for b in 0..count {
                // SAFETY: block b lies inside the streams (the caller's contract); the pointer
                // step after the last block is not taken.
                unsafe {
                    match M {
                        0 => lbs_block::<K>(k, mats, has_n, has_t, blk),
                        1 => dqs_block::<K>(k, dqs, has_n, has_t, blk),
                        _ => {
                            $(
                            let _ = stringify!($cor);
                            cor_block::<K>(k, mats, dqs, has_n, has_t, blk);
                            )?
                        }
                    }
                    if b + 1 < count {
                        blk = blk.advance($w, k, has_n, has_t);
                    }
                }
            }
        }
    };
}
pub(crate) use kernel_entry;

/// The LBS transform of one block once the columns are blended, written once for both SIMD
/// kernels: positions by `[c0 c1 c2 | c3]`, normals by the cofactor matrix (the
/// inverse-transpose up to the determinant, whose sign flips them back), tangents by the
/// matrix, both renormalised. It expands to calls of the invoking module's lane helpers
/// (`load3`, `store3`, `load4`, `store4`, `madd`, `scale`, `cross`, `dot`,
/// `normalize_or_zero`, `flip_if_negative`), so each kernel keeps its own arithmetic (FMA in
/// AVX2, separate products in SSE2, bit-identical to the scalar path). Use inside the
/// kernel's `unsafe` block function, with `blk`'s stream pointers valid for one block.
macro_rules! lbs_transform {
    ($blk:expr, $has_n:expr, $has_t:expr, [$c0:expr, $c1:expr, $c2:expr, $c3:expr]) => {{
        let (blk, c0, c1, c2, c3) = ($blk, $c0, $c1, $c2, $c3);
        // SAFETY: the stream pointers are valid for one block when present (the caller's
        // contract).
        unsafe {
            let p = load3(blk.pos_in);
            let out = madd(c2, p.z, madd(c1, p.y, madd(c0, p.x, c3)));
            store3(blk.pos_out, out);
            if $has_n {
                let n = load3(blk.nrm_in);
                let k0 = cross(c1, c2);
                let k1 = cross(c2, c0);
                let k2 = cross(c0, c1);
                let det = dot(c0, k0);
                let m = madd(k2, n.z, madd(k1, n.y, scale(k0, n.x)));
                store3(blk.nrm_out, normalize_or_zero(flip_if_negative(m, det)));
            }
            if $has_t {
                let t = load4(blk.tan_in);
                let d = madd(c2, t[2], madd(c1, t[1], scale(c0, t[0])));
                let d = normalize_or_zero(d);
                store4(blk.tan_out, [d.x, d.y, d.z, t[3]]);
            }
        }
    }};
}
pub(crate) use lbs_transform;

/// The DQS transform of one block once the dual quaternions are blended: `acc` holds the 8
/// SoA rows of the blended dual quaternion, real `(b0, a0)` then dual `(be, ae)`. Written once
/// for both SIMD kernels as [`lbs_transform`] is, with the invoking module's helpers (also
/// `v3_at`, `dq_scale` for `s = 2 / |real|²`, `add`, `sub_scaled` (`a·s − b·t` per
/// component) and `inv_len`): `p + s·(b0 × (b0 × p + a0 p) + a0 be − ae b0 + b0 × be)`;
/// normals and tangents rotated and divided by their rest length (a rotation keeps length; see
/// the scalar path's `dq_vector`).
macro_rules! dqs_transform {
    ($blk:expr, $has_n:expr, $has_t:expr, $acc:expr) => {{
        let (blk, acc) = ($blk, $acc);
        let (b0, a0, be, ae) = (v3_at(&acc, 0), acc[3], v3_at(&acc, 4), acc[7]);
        let s = dq_scale(b0, a0);
        // SAFETY: the stream pointers are valid for one block when present (the caller's
        // contract).
        unsafe {
            let p = load3(blk.pos_in);
            let rot = cross(b0, madd(p, a0, cross(b0, p)));
            let tr = add(sub_scaled(be, a0, b0, ae), cross(b0, be));
            store3(blk.pos_out, madd(add(rot, tr), s, p));
            if $has_n {
                let n = load3(blk.nrm_in);
                let r = cross(b0, madd(n, a0, cross(b0, n)));
                store3(blk.nrm_out, scale(madd(r, s, n), inv_len(n)));
            }
            if $has_t {
                let t = load4(blk.tan_in);
                let tv = V3 {
                    x: t[0],
                    y: t[1],
                    z: t[2],
                };
                let r = cross(b0, madd(tv, a0, cross(b0, tv)));
                let d = scale(madd(r, s, tv), inv_len(tv));
                store4(blk.tan_out, [d.x, d.y, d.z, t[3]]);
            }
        }
    }};
}
pub(crate) use dqs_transform;
