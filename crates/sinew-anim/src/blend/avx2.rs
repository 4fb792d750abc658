//! AVX2 rotation loops of the unmasked blend: two quaternions per 256-bit register, the sign
//! choice and the zero-length fallback as selects instead of branches (hemisphere flips are
//! data-dependent and mispredict). Each quaternion gets exactly the scalar path's operations:
//! glam's 4-lane dot (`(x·x' + z·z') + (y·y' + w·w')`, no FMA), `q · ±w` added to the sum, and
//! `q · (1 / √|q|²)`; so the bits are the same.

use core::arch::x86_64::*;

use glam::Quat;
use sinew_math::Avx2Fma;

const _: () = assert!(size_of::<Quat>() == 16);

/// Per 128-bit lane: glam's `dot4_into_m128` (the dot product in all four floats).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn dot4(a: __m256, b: __m256) -> __m256 {
    let p = _mm256_mul_ps(a, b);
    let pairs = _mm256_add_ps(p, _mm256_shuffle_ps::<0b01_00_11_10>(p, p));
    _mm256_add_ps(pairs, _mm256_shuffle_ps::<0b10_11_00_01>(pairs, pairs))
}

/// Loads one or two quaternions (the upper half zero when one).
///
/// # Safety
/// `p` valid for reading 4 floats, 8 when `two`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load(p: *const f32, two: bool) -> __m256 {
    // SAFETY: as the caller guarantees.
    unsafe {
        if two {
            _mm256_loadu_ps(p)
        } else {
            _mm256_castps128_ps256(_mm_loadu_ps(p))
        }
    }
}

/// Stores one or two quaternions.
///
/// # Safety
/// `p` valid for writing 4 floats, 8 when `two`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn store(p: *mut f32, v: __m256, two: bool) {
    // SAFETY: as the caller guarantees.
    unsafe {
        if two {
            _mm256_storeu_ps(p, v)
        } else {
            _mm_storeu_ps(p, _mm256_castps256_ps128(v))
        }
    }
}

/// `acc[j] += lq[j] · (−w if lq[j]·pivots[j] < 0 else w)` for every `j` below the shortest
/// slice's length; with `first`, `acc[j] = 0 + …` (without reading `acc`).
#[inline(always)]
pub(super) fn accumulate(
    cpu: Avx2Fma,
    acc: &mut [Quat],
    lq: &[Quat],
    pivots: &[Quat],
    w: f32,
    first: bool,
) {
    // SAFETY: `cpu` is an `Avx2Fma` token, which only detection of AVX2 and FMA creates.
    unsafe { accumulate_avx2(cpu, acc, lq, pivots, w, first) }
}

/// [`accumulate`] compiled for AVX2 and FMA (the token proves the CPU has them).
#[target_feature(enable = "avx2,fma")]
fn accumulate_avx2(
    _cpu: Avx2Fma,
    acc: &mut [Quat],
    lq: &[Quat],
    pivots: &[Quat],
    w: f32,
    first: bool,
) {
    let n = acc.len().min(lq.len()).min(pivots.len());
    let wv = _mm256_set1_ps(w);
    let sign = _mm256_set1_ps(-0.0);
    let zero = _mm256_setzero_ps();
    let (a, q, p) = (
        acc.as_mut_ptr() as *mut f32,
        lq.as_ptr() as *const f32,
        pivots.as_ptr() as *const f32,
    );
    let mut j = 0;
    while j < n {
        let two = j + 2 <= n;
        // SAFETY: j (and j + 1 when `two`) < n: 4 floats per quaternion in every slice.
        unsafe {
            let (qv, pv) = (load(q.add(4 * j), two), load(p.add(4 * j), two));
            let av = if first { zero } else { load(a.add(4 * j), two) };
            let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(dot4(qv, pv), zero);
            let ws = _mm256_xor_ps(wv, _mm256_and_ps(neg, sign));
            store(a.add(4 * j), _mm256_add_ps(av, _mm256_mul_ps(qv, ws)), two);
        }
        j += 2;
    }
}

/// `q[j] = q[j] · (1 / √|q[j]|²)` when `|q[j]|² > 1e-24`, else `pivots[j]`, for every `j`
/// below the shorter slice's length. Eight quaternions share one square root and one
/// division: their squared lengths are packed into one register and the results spread back.
#[inline(always)]
pub(super) fn normalize(cpu: Avx2Fma, q: &mut [Quat], pivots: &[Quat]) {
    // SAFETY: `cpu` is an `Avx2Fma` token, which only detection of AVX2 and FMA creates.
    unsafe { normalize_avx2(cpu, q, pivots) }
}

/// [`normalize`] compiled for AVX2 and FMA (the token proves the CPU has them).
#[target_feature(enable = "avx2,fma")]
fn normalize_avx2(_cpu: Avx2Fma, q: &mut [Quat], pivots: &[Quat]) {
    let n = q.len().min(pivots.len());
    let one = _mm256_set1_ps(1.0);
    let tiny = _mm256_set1_ps(1e-24);
    let (qp, pp) = (q.as_mut_ptr() as *mut f32, pivots.as_ptr() as *const f32);
    let mut j = 0;
    while j + 8 <= n {
        // SAFETY: j + 8 <= n: 32 floats from 4·j in both slices.
        unsafe {
            let mut qv = [_mm256_setzero_ps(); 4];
            let mut len2 = [_mm256_setzero_ps(); 4];
            for k in 0..4 {
                qv[k] = _mm256_loadu_ps(qp.add(4 * j + 8 * k));
                len2[k] = dot4(qv[k], qv[k]);
            }
            // [l0 l2 l4 l6 | l1 l3 l5 l7] (each dot4 holds a pair, one per 128-bit half).
            let ab = _mm256_unpacklo_ps(len2[0], len2[1]);
            let cd = _mm256_unpacklo_ps(len2[2], len2[3]);
            let packed = _mm256_castpd_ps(_mm256_unpacklo_pd(
                _mm256_castps_pd(ab),
                _mm256_castps_pd(cd),
            ));
            let inv = _mm256_div_ps(one, _mm256_sqrt_ps(packed));
            let spread = [
                _mm256_permute_ps::<0x00>(inv),
                _mm256_permute_ps::<0x55>(inv),
                _mm256_permute_ps::<0xAA>(inv),
                _mm256_permute_ps::<0xFF>(inv),
            ];
            for k in 0..4 {
                let pv = _mm256_loadu_ps(pp.add(4 * j + 8 * k));
                let r = _mm256_mul_ps(qv[k], spread[k]);
                let ok = _mm256_cmp_ps::<_CMP_GT_OQ>(len2[k], tiny);
                _mm256_storeu_ps(qp.add(4 * j + 8 * k), _mm256_blendv_ps(pv, r, ok));
            }
        }
        j += 8;
    }
    while j < n {
        let two = j + 2 <= n;
        // SAFETY: j (and j + 1 when `two`) < n: 4 floats per quaternion in both slices.
        unsafe {
            let (qv, pv) = (load(qp.add(4 * j), two), load(pp.add(4 * j), two));
            let len2 = dot4(qv, qv);
            let r = _mm256_mul_ps(qv, _mm256_div_ps(one, _mm256_sqrt_ps(len2)));
            let ok = _mm256_cmp_ps::<_CMP_GT_OQ>(len2, tiny);
            store(qp.add(4 * j), _mm256_blendv_ps(pv, r, ok), two);
        }
        j += 2;
    }
}
