//! SSE2 kernels: four vertices per block, structure-of-arrays inside the block, for x86-64
//! CPUs without AVX2+FMA (SSE2 is part of the x86-64 baseline, so no run-time detection).
//!
//! The same algorithm and block structure as the AVX2 kernels (`avx2.rs`) at half the width:
//! per block, each vertex's K influences are read from the palette (LBS: the four columns of
//! the matrices blended per vertex in 128-bit registers, then 4×4 transposes; DQS: each
//! influence slot's dual quaternions transposed to SoA, sign-aligned to the pivot and
//! accumulated), positions, normals and tangents are transposed from interleaved to SoA,
//! transformed four at a time and transposed back. A tail of fewer than 4 vertices is copied
//! into padded stack buffers and run through the same block code, so every vertex sees exactly
//! the same operations wherever it sits: results do not depend on chunking or thread count.
//!
//! Without FMA every product is rounded before it is added, in the same order as the scalar
//! path (`scalar.rs`); normalisation is an exact `sqrt` and division (no `rsqrt`
//! approximation), and sign flips are XORs of the sign bit, so no SSE4.1 blend is needed.
//! The operations therefore match the scalar path's one for one (its results are expected to
//! agree bit for bit; the tests hold it to the reference tolerance).
//!
//! Every function here is `#[target_feature(enable = "sse2")]` (which the x86-64 baseline
//! always has; the attribute is what lets the intrinsics be called safely, and it cannot be
//! combined with `#[inline(always)]`) and the helpers are `#[inline]`: they share the callers'
//! feature set, so the block code compiles to straight-line SSE with no calls to intrinsic
//! wrappers (checked with `objdump -d -C` on the bench binary).

use core::arch::x86_64::*;

use glam::{Affine3A, Vec3, Vec4};
use sinew_math::DualQuat;

use super::{SkinMethod, blocks::Block, scalar::TINY};

const _: () = assert!(size_of::<Affine3A>() == 64);
const _: () = assert!(size_of::<DualQuat>() == 32);
const _: () = assert!(size_of::<Vec3>() == 12);
const _: () = assert!(size_of::<Vec4>() == 16);

/// Largest K the tail buffers hold (the same as the AVX2 path); larger K use the scalar path.
pub(crate) use super::blocks::MAX_K;

/// Vertices per block.
const W: usize = 4;

super::blocks::kernel_entry!("sse2", 4, ());

/// Four lanes of a 3-vector.
#[derive(Clone, Copy)]
struct V3 {
    x: __m128,
    y: __m128,
    z: __m128,
}

#[inline]
#[target_feature(enable = "sse2")]
fn cross(a: V3, b: V3) -> V3 {
    V3 {
        x: _mm_sub_ps(_mm_mul_ps(a.y, b.z), _mm_mul_ps(a.z, b.y)),
        y: _mm_sub_ps(_mm_mul_ps(a.z, b.x), _mm_mul_ps(a.x, b.z)),
        z: _mm_sub_ps(_mm_mul_ps(a.x, b.y), _mm_mul_ps(a.y, b.x)),
    }
}

/// `(a.x b.x + a.y b.y) + a.z b.z`, the scalar path's order.
#[inline]
#[target_feature(enable = "sse2")]
fn dot(a: V3, b: V3) -> __m128 {
    _mm_add_ps(
        _mm_add_ps(_mm_mul_ps(a.x, b.x), _mm_mul_ps(a.y, b.y)),
        _mm_mul_ps(a.z, b.z),
    )
}

#[inline]
#[target_feature(enable = "sse2")]
fn add(a: V3, b: V3) -> V3 {
    V3 {
        x: _mm_add_ps(a.x, b.x),
        y: _mm_add_ps(a.y, b.y),
        z: _mm_add_ps(a.z, b.z),
    }
}

/// `b + a * s` per component (product rounded, then added).
#[inline]
#[target_feature(enable = "sse2")]
fn madd(a: V3, s: __m128, b: V3) -> V3 {
    V3 {
        x: _mm_add_ps(b.x, _mm_mul_ps(a.x, s)),
        y: _mm_add_ps(b.y, _mm_mul_ps(a.y, s)),
        z: _mm_add_ps(b.z, _mm_mul_ps(a.z, s)),
    }
}

/// `a * s − b * t` per component (both products rounded, then subtracted).
#[inline]
#[target_feature(enable = "sse2")]
fn sub_scaled(a: V3, s: __m128, b: V3, t: __m128) -> V3 {
    V3 {
        x: _mm_sub_ps(_mm_mul_ps(a.x, s), _mm_mul_ps(b.x, t)),
        y: _mm_sub_ps(_mm_mul_ps(a.y, s), _mm_mul_ps(b.y, t)),
        z: _mm_sub_ps(_mm_mul_ps(a.z, s), _mm_mul_ps(b.z, t)),
    }
}

#[inline]
#[target_feature(enable = "sse2")]
fn scale(a: V3, s: __m128) -> V3 {
    V3 {
        x: _mm_mul_ps(a.x, s),
        y: _mm_mul_ps(a.y, s),
        z: _mm_mul_ps(a.z, s),
    }
}

/// Rows `i`, `i + 1`, `i + 2` of a set of SoA rows as a 3-vector (the vector part of a
/// blended quaternion).
#[inline]
#[target_feature(enable = "sse2")]
fn v3_at(rows: &[__m128], i: usize) -> V3 {
    V3 {
        x: rows[i],
        y: rows[i + 1],
        z: rows[i + 2],
    }
}

/// `2 / max(|b0|² + a0², TINY)`: the DQS transform's scale for a blended, unnormalised real
/// part `(b0, a0)` (separate products, as the scalar path).
#[inline]
#[target_feature(enable = "sse2")]
fn dq_scale(b0: V3, a0: __m128) -> __m128 {
    let l2 = _mm_add_ps(dot(b0, b0), _mm_mul_ps(a0, a0));
    _mm_div_ps(_mm_set1_ps(2.0), _mm_max_ps(l2, _mm_set1_ps(TINY)))
}

/// `v / sqrt(max(|v|², TINY))`: exact square root and division, as the scalar path.
#[inline]
#[target_feature(enable = "sse2")]
fn normalize_or_zero(v: V3) -> V3 {
    scale(v, inv_len(v))
}

/// `1 / sqrt(max(|v|², TINY))`, the factor [`normalize_or_zero`] scales by: exact square
/// root and division, as the scalar path.
#[inline]
#[target_feature(enable = "sse2")]
fn inv_len(v: V3) -> __m128 {
    let l2 = dot(v, v);
    _mm_div_ps(
        _mm_set1_ps(1.0),
        _mm_sqrt_ps(_mm_max_ps(l2, _mm_set1_ps(TINY))),
    )
}

/// Negates `v` in the lanes where `m` is negative (sign-bit XOR under a compare mask).
#[inline]
#[target_feature(enable = "sse2")]
fn flip_if_negative(v: V3, m: __m128) -> V3 {
    let neg = _mm_cmplt_ps(m, _mm_setzero_ps());
    let s = _mm_and_ps(neg, _mm_set1_ps(-0.0));
    V3 {
        x: _mm_xor_ps(v.x, s),
        y: _mm_xor_ps(v.y, s),
        z: _mm_xor_ps(v.z, s),
    }
}

/// `_MM_SHUFFLE(d, c, b, a)`.
const fn sh(d: i32, c: i32, b: i32, a: i32) -> i32 {
    (d << 6) | (c << 4) | (b << 2) | a
}

/// 4×4 transpose: row `i` of the input becomes lane `i` of every output.
#[inline]
#[target_feature(enable = "sse2")]
fn transpose4(r: [__m128; 4]) -> [__m128; 4] {
    let t0 = _mm_unpacklo_ps(r[0], r[1]);
    let t1 = _mm_unpackhi_ps(r[0], r[1]);
    let t2 = _mm_unpacklo_ps(r[2], r[3]);
    let t3 = _mm_unpackhi_ps(r[2], r[3]);
    [
        _mm_movelh_ps(t0, t2),
        _mm_movehl_ps(t2, t0),
        _mm_movelh_ps(t1, t3),
        _mm_movehl_ps(t3, t1),
    ]
}

/// Loads 4 interleaved xyz vectors (12 floats) as SoA.
///
/// # Safety
/// `p` must be valid for reading 12 floats.
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn load3(p: *const f32) -> V3 {
    // SAFETY: 3 loads of 4 floats within the 12 the caller guarantees.
    let (m0, m1, m2) = unsafe {
        (
            _mm_loadu_ps(p),
            _mm_loadu_ps(p.add(4)),
            _mm_loadu_ps(p.add(8)),
        )
    };
    // m0 = x0 y0 z0 x1, m1 = y1 z1 x2 y2, m2 = z2 x3 y3 z3.
    let xy = _mm_shuffle_ps::<{ sh(2, 1, 3, 2) }>(m1, m2); // x2 y2 x3 y3
    let yz = _mm_shuffle_ps::<{ sh(1, 0, 2, 1) }>(m0, m1); // y0 z0 y1 z1
    V3 {
        x: _mm_shuffle_ps::<{ sh(2, 0, 3, 0) }>(m0, xy),
        y: _mm_shuffle_ps::<{ sh(3, 1, 2, 0) }>(yz, xy),
        z: _mm_shuffle_ps::<{ sh(3, 0, 3, 1) }>(yz, m2),
    }
}

/// Stores SoA as 4 interleaved xyz vectors (12 floats).
///
/// # Safety
/// `p` must be valid for writing 12 floats.
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn store3(p: *mut f32, v: V3) {
    let rxy = _mm_shuffle_ps::<{ sh(2, 0, 2, 0) }>(v.x, v.y); // x0 x2 y0 y2
    let ryz = _mm_shuffle_ps::<{ sh(3, 1, 3, 1) }>(v.y, v.z); // y1 y3 z1 z3
    let rzx = _mm_shuffle_ps::<{ sh(3, 1, 2, 0) }>(v.z, v.x); // z0 z2 x1 x3
    let r0 = _mm_shuffle_ps::<{ sh(2, 0, 2, 0) }>(rxy, rzx); // x0 y0 z0 x1
    let r1 = _mm_shuffle_ps::<{ sh(3, 1, 2, 0) }>(ryz, rxy); // y1 z1 x2 y2
    let r2 = _mm_shuffle_ps::<{ sh(3, 1, 3, 1) }>(rzx, ryz); // z2 x3 y3 z3
    // SAFETY: three 4-float stores covering exactly the 12 floats the caller guarantees.
    unsafe {
        _mm_storeu_ps(p, r0);
        _mm_storeu_ps(p.add(4), r1);
        _mm_storeu_ps(p.add(8), r2);
    }
}

/// Loads 4 xyzw vectors (16 floats) as SoA `(x, y, z, w)`.
///
/// # Safety
/// `p` must be valid for reading 16 floats.
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn load4(p: *const f32) -> [__m128; 4] {
    // SAFETY: 4 loads of 4 floats within the 16 the caller guarantees.
    let q = unsafe {
        [
            _mm_loadu_ps(p),
            _mm_loadu_ps(p.add(4)),
            _mm_loadu_ps(p.add(8)),
            _mm_loadu_ps(p.add(12)),
        ]
    };
    transpose4(q)
}

/// Stores SoA `(x, y, z, w)` as 4 xyzw vectors (16 floats).
///
/// # Safety
/// `p` must be valid for writing 16 floats.
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn store4(p: *mut f32, v: [__m128; 4]) {
    let q = transpose4(v);
    // SAFETY: 4 stores of 4 floats within the 16 the caller guarantees.
    unsafe {
        _mm_storeu_ps(p, q[0]);
        _mm_storeu_ps(p.add(4), q[1]);
        _mm_storeu_ps(p.add(8), q[2]);
        _mm_storeu_ps(p.add(12), q[3]);
    }
}

/// Weights of the 4 vertices of a block for every slot when `K` is 4 or 8 (two 4×4
/// transposes at most; slots past K are zero), else nothing (see [`slot_weights`]).
///
/// # Safety
/// `w` must be valid for reading `4 * K` floats.
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn load_weights<const K: usize>(w: *const f32) -> [__m128; 8] {
    let z = _mm_setzero_ps();
    // SAFETY: every read is below 4 * K.
    unsafe {
        if K == 4 {
            let t = transpose4([0, 1, 2, 3].map(|v| _mm_loadu_ps(w.add(4 * v))));
            [t[0], t[1], t[2], t[3], z, z, z, z]
        } else if K == 8 {
            let lo = transpose4([0, 1, 2, 3].map(|v| _mm_loadu_ps(w.add(8 * v))));
            let hi = transpose4([0, 1, 2, 3].map(|v| _mm_loadu_ps(w.add(8 * v + 4))));
            [lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]]
        } else {
            [z; 8]
        }
    }
}

/// Weights of influence slot `i` for the 4 vertices of a block (any K).
///
/// # Safety
/// `w` must be valid for reading `4 * k` floats; `i < k`.
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn slot_weights(k: usize, w: *const f32, i: usize) -> __m128 {
    // SAFETY: every read is below 4 * k.
    unsafe {
        _mm_setr_ps(
            *w.add(i),
            *w.add(k + i),
            *w.add(2 * k + i),
            *w.add(3 * k + i),
        )
    }
}

/// LBS of one block.
///
/// # Safety
/// `blk` valid for 4 vertices; its joints are joint rows (`joint × 8`) of joints below the
/// palette length (`mats` points at the palette's `Affine3A`s, 16 floats each).
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn lbs_block<const K: usize>(
    k: usize,
    mats: *const f32,
    has_n: bool,
    has_t: bool,
    blk: Block,
) {
    let k = if K == 0 { k } else { K };
    // cols[c][v]: column c (x axis, y axis, z axis, translation) of vertex v's blended matrix.
    let mut cols = [[_mm_setzero_ps(); W]; 4];
    // SAFETY: joints/weights hold 4*k entries; twice a joint row is the float offset of a
    // 64-byte palette entry.
    unsafe {
        for v in 0..W {
            let js = blk.joints.add(v * k);
            let ws = blk.weights.add(v * k);
            let mut acc = [_mm_setzero_ps(); 4];
            for i in 0..k {
                let m = mats.add(usize::from(*js.add(i)) * 2);
                let w = _mm_load1_ps(ws.add(i));
                for (c, a) in acc.iter_mut().enumerate() {
                    *a = _mm_add_ps(*a, _mm_mul_ps(_mm_loadu_ps(m.add(4 * c)), w));
                }
            }
            for (col, a) in cols.iter_mut().zip(acc) {
                col[v] = a;
            }
        }
    }
    let [c0, c1, c2, c3] = cols.map(|c| {
        // Lane v of t[e] is component e of vertex v's column; t[3] is the padding.
        let t = transpose4(c);
        v3_at(&t, 0)
    });
    super::blocks::lbs_transform!(blk, has_n, has_t, [c0, c1, c2, c3]);
}

/// DQS of one block (rigid palette).
///
/// # Safety
/// `blk` valid for 4 vertices; its joints are joint rows (`joint × 8`) of joints below the
/// palette length (`dqs` points at the palette's `DualQuat`s, 8 floats each).
#[inline]
#[target_feature(enable = "sse2")]
unsafe fn dqs_block<const K: usize>(
    k: usize,
    dqs: *const f32,
    has_n: bool,
    has_t: bool,
    blk: Block,
) {
    let k = if K == 0 { k } else { K };
    // SAFETY: weights hold 4*k floats.
    let w = unsafe { load_weights::<K>(blk.weights) };
    let zero = _mm_setzero_ps();
    let sign = _mm_set1_ps(-0.0);
    let mut acc = [zero; 8];
    let mut pivot = [zero; 4];
    for i in 0..k {
        let wi = match w.get(i) {
            Some(&wi) if K == 4 || K == 8 => wi,
            // SAFETY: weights hold 4*k floats and i < k.
            _ => unsafe { slot_weights(k, blk.weights, i) },
        };
        // SAFETY: joints hold 4*k entries; each joint row is the float offset of a 32-byte
        // palette entry.
        let (real, dual) = unsafe {
            let q = [0, 1, 2, 3].map(|v| dqs.add(usize::from(*blk.joints.add(v * k + i))));
            (
                transpose4(q.map(|p| _mm_loadu_ps(p))),
                transpose4(q.map(|p| _mm_loadu_ps(p.add(4)))),
            )
        };
        // The pivot (slot 0) is never flipped; accumulating from +0 as the scalar path does
        // keeps even the sign of zero components identical.
        let ws = if i == 0 {
            pivot = real;
            wi
        } else {
            let d = _mm_add_ps(
                _mm_add_ps(
                    _mm_add_ps(_mm_mul_ps(real[0], pivot[0]), _mm_mul_ps(real[1], pivot[1])),
                    _mm_mul_ps(real[2], pivot[2]),
                ),
                _mm_mul_ps(real[3], pivot[3]),
            );
            let neg = _mm_cmplt_ps(d, zero);
            _mm_xor_ps(wi, _mm_and_ps(neg, sign))
        };
        for e in 0..4 {
            acc[e] = _mm_add_ps(acc[e], _mm_mul_ps(real[e], ws));
            acc[e + 4] = _mm_add_ps(acc[e + 4], _mm_mul_ps(dual[e], ws));
        }
    }
    super::blocks::dqs_transform!(blk, has_n, has_t, acc);
}
