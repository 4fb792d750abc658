//! AVX2+FMA kernels: eight vertices per block, structure-of-arrays inside the block.
//!
//! Per block: each vertex's K influences are gathered from the palette (LBS: matrices blended
//! per vertex with 256-bit FMAs, then an 8×8 transpose; DQS: each influence slot's dual
//! quaternions transposed to SoA, sign-aligned to the pivot and accumulated), positions and
//! normals are transposed from xyz-interleaved to SoA, transformed 8 at a time, and transposed
//! back. A tail of fewer than 8 vertices is copied into padded stack buffers and run through the
//! same block code, so every vertex sees exactly the same operations wherever it sits: results
//! do not depend on chunking or thread count.

use core::arch::x86_64::*;

use sinew_math::simd::{load4, transpose8};

use glam::{Affine3A, Vec3, Vec4};
use sinew_math::{Avx2Fma, DualQuat};

use super::{SkinMethod, blocks::Block, scalar::TINY};

const _: () = assert!(size_of::<Affine3A>() == 64);
const _: () = assert!(size_of::<DualQuat>() == 32);
const _: () = assert!(size_of::<Vec3>() == 12);
const _: () = assert!(size_of::<Vec4>() == 16);

/// Largest K this kernel takes (the shared block loop's tail buffers).
pub(crate) use super::blocks::MAX_K;

super::blocks::kernel_entry!("avx2,fma", 8, Avx2Fma, cor);

/// Eight lanes of a 3-vector.
#[derive(Clone, Copy)]
struct V3 {
    x: __m256,
    y: __m256,
    z: __m256,
}

#[target_feature(enable = "avx2,fma")]
fn cross(a: V3, b: V3) -> V3 {
    V3 {
        x: _mm256_fmsub_ps(a.y, b.z, _mm256_mul_ps(a.z, b.y)),
        y: _mm256_fmsub_ps(a.z, b.x, _mm256_mul_ps(a.x, b.z)),
        z: _mm256_fmsub_ps(a.x, b.y, _mm256_mul_ps(a.y, b.x)),
    }
}

#[target_feature(enable = "avx2,fma")]
fn dot(a: V3, b: V3) -> __m256 {
    _mm256_fmadd_ps(a.z, b.z, _mm256_fmadd_ps(a.y, b.y, _mm256_mul_ps(a.x, b.x)))
}

#[target_feature(enable = "avx2,fma")]
fn add(a: V3, b: V3) -> V3 {
    V3 {
        x: _mm256_add_ps(a.x, b.x),
        y: _mm256_add_ps(a.y, b.y),
        z: _mm256_add_ps(a.z, b.z),
    }
}

#[target_feature(enable = "avx2,fma")]
fn sub(a: V3, b: V3) -> V3 {
    V3 {
        x: _mm256_sub_ps(a.x, b.x),
        y: _mm256_sub_ps(a.y, b.y),
        z: _mm256_sub_ps(a.z, b.z),
    }
}

/// Rows `i`, `i + 1`, `i + 2` of a set of SoA rows as a 3-vector (a blended column, or the
/// vector part of a blended quaternion).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn v3_at(rows: &[__m256], i: usize) -> V3 {
    V3 {
        x: rows[i],
        y: rows[i + 1],
        z: rows[i + 2],
    }
}

/// `2 / max(|b0|² + a0², TINY)`: the DQS transform's scale for a blended, unnormalised real
/// part `(b0, a0)`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn dq_scale(b0: V3, a0: __m256) -> __m256 {
    let l2 = _mm256_fmadd_ps(a0, a0, dot(b0, b0));
    _mm256_div_ps(_mm256_set1_ps(2.0), _mm256_max_ps(l2, _mm256_set1_ps(TINY)))
}

/// `a * s + b` per component.
#[target_feature(enable = "avx2,fma")]
fn madd(a: V3, s: __m256, b: V3) -> V3 {
    V3 {
        x: _mm256_fmadd_ps(a.x, s, b.x),
        y: _mm256_fmadd_ps(a.y, s, b.y),
        z: _mm256_fmadd_ps(a.z, s, b.z),
    }
}

/// `a * s − b * t` per component (one rounding: `fnmadd(b, t, a * s)`).
#[target_feature(enable = "avx2,fma")]
fn sub_scaled(a: V3, s: __m256, b: V3, t: __m256) -> V3 {
    V3 {
        x: _mm256_fnmadd_ps(b.x, t, _mm256_mul_ps(a.x, s)),
        y: _mm256_fnmadd_ps(b.y, t, _mm256_mul_ps(a.y, s)),
        z: _mm256_fnmadd_ps(b.z, t, _mm256_mul_ps(a.z, s)),
    }
}

#[target_feature(enable = "avx2,fma")]
fn scale(a: V3, s: __m256) -> V3 {
    V3 {
        x: _mm256_mul_ps(a.x, s),
        y: _mm256_mul_ps(a.y, s),
        z: _mm256_mul_ps(a.z, s),
    }
}

#[target_feature(enable = "avx2,fma")]
fn normalize_or_zero(v: V3) -> V3 {
    scale(v, inv_len(v))
}

/// `1 / sqrt(max(|v|², TINY))`, the factor [`normalize_or_zero`] scales by.
#[target_feature(enable = "avx2,fma")]
fn inv_len(v: V3) -> __m256 {
    let l2 = dot(v, v);
    _mm256_div_ps(
        _mm256_set1_ps(1.0),
        _mm256_sqrt_ps(_mm256_max_ps(l2, _mm256_set1_ps(TINY))),
    )
}

/// Negates `v` in the lanes where `m` is negative.
#[target_feature(enable = "avx2,fma")]
fn flip_if_negative(v: V3, m: __m256) -> V3 {
    let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(m, _mm256_setzero_ps());
    let s = _mm256_and_ps(neg, _mm256_set1_ps(-0.0));
    V3 {
        x: _mm256_xor_ps(v.x, s),
        y: _mm256_xor_ps(v.y, s),
        z: _mm256_xor_ps(v.z, s),
    }
}

/// `_MM_SHUFFLE(d, c, b, a)`.
const fn sh(d: i32, c: i32, b: i32, a: i32) -> i32 {
    (d << 6) | (c << 4) | (b << 2) | a
}

/// Loads 8 interleaved xyz vectors (24 floats) as SoA ([`sinew_math::simd::load3`]).
///
/// # Safety
/// `p` must be valid for reading 24 floats.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load3(p: *const f32) -> V3 {
    // SAFETY: the caller guarantees the 24 floats.
    let [x, y, z] = unsafe { sinew_math::simd::load3(p) };
    V3 { x, y, z }
}

/// Stores SoA as 8 interleaved xyz vectors (24 floats).
///
/// # Safety
/// `p` must be valid for writing 24 floats.
#[target_feature(enable = "avx2,fma")]
unsafe fn store3(p: *mut f32, v: V3) {
    let rxy = _mm256_shuffle_ps::<{ sh(2, 0, 2, 0) }>(v.x, v.y);
    let ryz = _mm256_shuffle_ps::<{ sh(3, 1, 3, 1) }>(v.y, v.z);
    let rzx = _mm256_shuffle_ps::<{ sh(3, 1, 2, 0) }>(v.z, v.x);
    let r03 = _mm256_shuffle_ps::<{ sh(2, 0, 2, 0) }>(rxy, rzx);
    let r14 = _mm256_shuffle_ps::<{ sh(3, 1, 2, 0) }>(ryz, rxy);
    let r25 = _mm256_shuffle_ps::<{ sh(3, 1, 3, 1) }>(rzx, ryz);
    // SAFETY: three 8-float stores covering exactly the 24 floats the caller guarantees.
    unsafe {
        _mm256_storeu_ps(p, _mm256_permute2f128_ps::<0x20>(r03, r14));
        _mm256_storeu_ps(p.add(8), _mm256_permute2f128_ps::<0x30>(r25, r03));
        _mm256_storeu_ps(p.add(16), _mm256_permute2f128_ps::<0x31>(r14, r25));
    }
}

/// Stores SoA `(x, y, z, w)` as 8 xyzw vectors (32 floats).
///
/// # Safety
/// `p` must be valid for writing 32 floats.
#[target_feature(enable = "avx2,fma")]
unsafe fn store4(p: *mut f32, v: [__m256; 4]) {
    let u0 = _mm256_unpacklo_ps(v[0], v[1]);
    let u1 = _mm256_unpackhi_ps(v[0], v[1]);
    let u2 = _mm256_unpacklo_ps(v[2], v[3]);
    let u3 = _mm256_unpackhi_ps(v[2], v[3]);
    let q = [
        _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(u0, u2),
        _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(u0, u2),
        _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(u1, u3),
        _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(u1, u3),
    ];
    // SAFETY: 8 stores of 4 floats within the 32 the caller guarantees.
    unsafe {
        for (i, qi) in q.iter().enumerate() {
            _mm_storeu_ps(p.add(4 * i), _mm256_castps256_ps128(*qi));
            _mm_storeu_ps(p.add(4 * (i + 4)), _mm256_extractf128_ps::<1>(*qi));
        }
    }
}

/// The block kernels (`load_weights`, `lbs_block`, `dqs_block`) for one feature set: invoked
/// here for AVX2+FMA and in [`vl`] for AVX2+FMA+AVX-512F/VL, so each build inlines its own
/// copy into its block loop (a `#[target_feature]` function called from two builds is not
/// inlined into either).
macro_rules! block_kernels {
    ($feature:literal) => {
        /// Weights of influence slot `i` for the 8 vertices of a block, for every slot.
        ///
        /// # Safety
        /// `w` must be valid for reading `8 * k` floats; `k <= MAX_K`.
        #[target_feature(enable = $feature)]
        unsafe fn load_weights<const K: usize>(k: usize, w: *const f32) -> [__m256; MAX_K] {
            let mut out = [_mm256_setzero_ps(); MAX_K];
            // SAFETY: every read is below 8 * k.
            unsafe {
                if K == 4 {
                    let r0 = _mm256_loadu_ps(w);
                    let r1 = _mm256_loadu_ps(w.add(8));
                    let r2 = _mm256_loadu_ps(w.add(16));
                    let r3 = _mm256_loadu_ps(w.add(24));
                    let p0 = _mm256_permute2f128_ps::<0x20>(r0, r2);
                    let p1 = _mm256_permute2f128_ps::<0x31>(r0, r2);
                    let p2 = _mm256_permute2f128_ps::<0x20>(r1, r3);
                    let p3 = _mm256_permute2f128_ps::<0x31>(r1, r3);
                    let t0 = _mm256_unpacklo_ps(p0, p1);
                    let t1 = _mm256_unpackhi_ps(p0, p1);
                    let t2 = _mm256_unpacklo_ps(p2, p3);
                    let t3 = _mm256_unpackhi_ps(p2, p3);
                    out[0] = _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(t0, t2);
                    out[1] = _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(t0, t2);
                    out[2] = _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(t1, t3);
                    out[3] = _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(t1, t3);
                } else if K == 8 {
                    let rows = [0, 1, 2, 3, 4, 5, 6, 7].map(|v| _mm256_loadu_ps(w.add(8 * v)));
                    out[..8].copy_from_slice(&transpose8(rows));
                } else {
                    for (i, o) in out.iter_mut().enumerate().take(k) {
                        *o = _mm256_setr_ps(
                            *w.add(i),
                            *w.add(k + i),
                            *w.add(2 * k + i),
                            *w.add(3 * k + i),
                            *w.add(4 * k + i),
                            *w.add(5 * k + i),
                            *w.add(6 * k + i),
                            *w.add(7 * k + i),
                        );
                    }
                }
            }
            out
        }

        /// LBS of one block.
        ///
        /// # Safety
        /// AVX2+FMA; `blk` valid for 8 vertices; its joints are joint rows (`joint × 8`) of
        /// joints below the palette length (`mats` points at the palette's `Affine3A`s, 16
        /// floats each).
        #[target_feature(enable = $feature)]
        unsafe fn lbs_block<const K: usize>(
            k: usize,
            mats: *const f32,
            has_n: bool,
            has_t: bool,
            blk: Block,
        ) {
            let k = if K == 0 { k } else { K };
            let mut a = [_mm256_setzero_ps(); 8];
            let mut b = [_mm256_setzero_ps(); 8];
            // SAFETY: joints/weights hold 8*k entries; twice a joint row is the float offset of
            // a 64-byte palette entry. Each index is read with `read_volatile` to keep it a
            // plain scalar load: LLVM otherwise packs a vertex's indices into a vector and
            // extracts every lane (two µops each), which measured 5 % slower.
            unsafe {
                for v in 0..8 {
                    let js = blk.joints.add(v * k);
                    let ws = blk.weights.add(v * k);
                    let mut acc_a = _mm256_setzero_ps();
                    let mut acc_b = _mm256_setzero_ps();
                    for i in 0..k {
                        let m = mats.add(usize::from(js.add(i).read_volatile()) * 2);
                        let w = _mm256_broadcast_ss(&*ws.add(i));
                        acc_a = _mm256_fmadd_ps(w, _mm256_loadu_ps(m), acc_a);
                        acc_b = _mm256_fmadd_ps(w, _mm256_loadu_ps(m.add(8)), acc_b);
                    }
                    a[v] = acc_a;
                    b[v] = acc_b;
                }
            }
            let ta = transpose8(a);
            let tb = transpose8(b);
            let (c0, c1, c2, c3) = (v3_at(&ta, 0), v3_at(&ta, 4), v3_at(&tb, 0), v3_at(&tb, 4));
            crate::skin::blocks::lbs_transform!(blk, has_n, has_t, [c0, c1, c2, c3]);
        }

        /// DQS of one block (rigid palette).
        ///
        /// # Safety
        /// AVX2+FMA; `blk` valid for 8 vertices; its joints are joint rows (`joint × 8`) of
        /// joints below the palette length (`dqs` points at the palette's `DualQuat`s, 8 floats
        /// each).
        #[target_feature(enable = $feature)]
        unsafe fn dqs_block<const K: usize>(
            k: usize,
            dqs: *const f32,
            has_n: bool,
            has_t: bool,
            blk: Block,
        ) {
            let k = if K == 0 { k } else { K };
            // SAFETY: weights hold 8*k floats.
            let w = unsafe { load_weights::<K>(k, blk.weights) };
            let zero = _mm256_setzero_ps();
            let sign = _mm256_set1_ps(-0.0);
            let mut acc = [zero; 8];
            let mut pivot = [zero; 4];
            for (i, &wi) in w.iter().enumerate().take(k) {
                // SAFETY: joints hold 8*k entries; each joint row is the float offset of a
                // 32-byte palette entry.
                let rows = unsafe {
                    [0, 1, 2, 3, 4, 5, 6, 7].map(|v| {
                        let row = usize::from(*blk.joints.add(v * k + i));
                        _mm256_loadu_ps(dqs.add(row))
                    })
                };
                let t = transpose8(rows);
                if i == 0 {
                    pivot = [t[0], t[1], t[2], t[3]];
                    for e in 0..8 {
                        acc[e] = _mm256_mul_ps(wi, t[e]);
                    }
                } else {
                    let d = _mm256_fmadd_ps(
                        t[3],
                        pivot[3],
                        _mm256_fmadd_ps(
                            t[2],
                            pivot[2],
                            _mm256_fmadd_ps(t[1], pivot[1], _mm256_mul_ps(t[0], pivot[0])),
                        ),
                    );
                    let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(d, zero);
                    let ws = _mm256_xor_ps(wi, _mm256_and_ps(neg, sign));
                    for e in 0..8 {
                        acc[e] = _mm256_fmadd_ps(ws, t[e], acc[e]);
                    }
                }
            }
            crate::skin::blocks::dqs_transform!(blk, has_n, has_t, acc);
        }

        /// CoR of one block (rigid palette): `v' = R (v − c) + (Σ w_j M_j) c`, `R` the
        /// sign-aligned blend of the rotation quaternions; normals and tangents rotated by `R`
        /// (as DQS: divided by their rest length).
        ///
        /// # Safety
        /// AVX2+FMA; `blk` valid for 8 vertices, with its CoR centres; its joints are joint
        /// rows (`joint × 8`) of joints below the palette length (`mats` at the palette's
        /// `Affine3A`s, `dqs` at its `DualQuat`s).
        #[target_feature(enable = $feature)]
        unsafe fn cor_block<const K: usize>(
            k: usize,
            mats: *const f32,
            dqs: *const f32,
            has_n: bool,
            has_t: bool,
            blk: Block,
        ) {
            let k = if K == 0 { k } else { K };
            let zero = _mm256_setzero_ps();
            let mut a = [zero; 8];
            let mut b = [zero; 8];
            // SAFETY: as `lbs_block` (joints/weights hold 8*k entries; twice a joint row is
            // the float offset of a 64-byte palette entry).
            unsafe {
                for v in 0..8 {
                    let js = blk.joints.add(v * k);
                    let ws = blk.weights.add(v * k);
                    let mut acc_a = zero;
                    let mut acc_b = zero;
                    for i in 0..k {
                        let m = mats.add(usize::from(js.add(i).read_volatile()) * 2);
                        let w = _mm256_broadcast_ss(&*ws.add(i));
                        acc_a = _mm256_fmadd_ps(w, _mm256_loadu_ps(m), acc_a);
                        acc_b = _mm256_fmadd_ps(w, _mm256_loadu_ps(m.add(8)), acc_b);
                    }
                    a[v] = acc_a;
                    b[v] = acc_b;
                }
            }
            let ta = transpose8(a);
            let tb = transpose8(b);
            let (c0, c1, c2, c3) = (v3_at(&ta, 0), v3_at(&ta, 4), v3_at(&tb, 0), v3_at(&tb, 4));
            // SAFETY: weights hold 8*k floats.
            let w = unsafe { load_weights::<K>(k, blk.weights) };
            let sign = _mm256_set1_ps(-0.0);
            let mut q = [zero; 4];
            let mut pivot = [zero; 4];
            for (i, &wi) in w.iter().enumerate().take(k) {
                // SAFETY: joints hold 8*k entries; each joint row is the float offset of a
                // 32-byte palette entry whose first 16 bytes are the rotation quaternion.
                let t = unsafe {
                    let ld =
                        |v: usize| _mm_loadu_ps(dqs.add(usize::from(*blk.joints.add(v * k + i))));
                    let r0 = _mm256_set_m128(ld(4), ld(0));
                    let r1 = _mm256_set_m128(ld(5), ld(1));
                    let r2 = _mm256_set_m128(ld(6), ld(2));
                    let r3 = _mm256_set_m128(ld(7), ld(3));
                    let t0 = _mm256_unpacklo_ps(r0, r1);
                    let t1 = _mm256_unpackhi_ps(r0, r1);
                    let t2 = _mm256_unpacklo_ps(r2, r3);
                    let t3 = _mm256_unpackhi_ps(r2, r3);
                    [
                        _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(t0, t2),
                        _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(t0, t2),
                        _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(t1, t3),
                        _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(t1, t3),
                    ]
                };
                if i == 0 {
                    pivot = t;
                    for e in 0..4 {
                        q[e] = _mm256_mul_ps(wi, t[e]);
                    }
                } else {
                    let d = _mm256_fmadd_ps(
                        t[3],
                        pivot[3],
                        _mm256_fmadd_ps(
                            t[2],
                            pivot[2],
                            _mm256_fmadd_ps(t[1], pivot[1], _mm256_mul_ps(t[0], pivot[0])),
                        ),
                    );
                    let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(d, zero);
                    let ws = _mm256_xor_ps(wi, _mm256_and_ps(neg, sign));
                    for e in 0..4 {
                        q[e] = _mm256_fmadd_ps(ws, t[e], q[e]);
                    }
                }
            }
            let (b0, a0) = (v3_at(&q, 0), q[3]);
            let s = dq_scale(b0, a0);
            // SAFETY: the stream pointers (and the centres) are valid for one block when
            // present (the caller's contract).
            unsafe {
                let c = load3(blk.cor);
                let lc = madd(c2, c.z, madd(c1, c.y, madd(c0, c.x, c3)));
                let d = sub(load3(blk.pos_in), c);
                let rot = cross(b0, madd(d, a0, cross(b0, d)));
                store3(blk.pos_out, add(madd(rot, s, d), lc));
                if has_n {
                    let n = load3(blk.nrm_in);
                    let r = cross(b0, madd(n, a0, cross(b0, n)));
                    store3(blk.nrm_out, scale(madd(r, s, n), inv_len(n)));
                }
                if has_t {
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
        }
    };
}

block_kernels!("avx2,fma");

/// The same kernels built with AVX-512F and AVX-512VL enabled as well, for CPUs that have
/// them. Still 8 lanes and the same intrinsics — every operation and result bit is the
/// 16-register build's — but the block code (inlined into this build's `run_blocks`) gets 32
/// vector registers and EVEX encodings, which removes the 16-register build's spills.
pub(crate) mod vl {
    use super::*;

    crate::skin::blocks::kernel_entry!("avx2,fma,avx512f,avx512vl", 8, Avx512Vl, cor);
    block_kernels!("avx2,fma,avx512f,avx512vl");

    /// Proof that the CPU has what this build needs: AVX2 and FMA (the [`Avx2Fma`] token it
    /// holds) and AVX-512F and AVX-512VL. Only [`Avx512Vl::detect`] makes one.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(crate) struct Avx512Vl(Avx2Fma);

    impl Avx512Vl {
        /// The token, when the CPU has AVX2, FMA, AVX-512F and AVX-512VL (run-time detection,
        /// cached by the standard library).
        pub(crate) fn detect() -> Option<Self> {
            let cpu = Avx2Fma::detect()?;
            (std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl"))
            .then_some(Self(cpu))
        }
    }
}
