//! AVX2 building blocks shared by the 8-lane kernels of the other crates (skinning, palettes,
//! local → model).
//! Callable only from `#[target_feature(enable = "avx2,fma")]` code, where they inline.

use core::arch::x86_64::*;

/// Standard 8×8 transpose of eight 8-lane rows: `out[j]` holds element `j` of every row
/// (`out[j][i] = rows[i][j]`). Turns eight 8-float records into eight lanes per field and back.
///
/// # Safety
/// The CPU must have AVX2 and FMA (a [`crate::Avx2Fma`] token); from code compiled with those
/// features it is a safe call.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
    let t0 = _mm256_unpacklo_ps(r[0], r[1]);
    let t1 = _mm256_unpackhi_ps(r[0], r[1]);
    let t2 = _mm256_unpacklo_ps(r[2], r[3]);
    let t3 = _mm256_unpackhi_ps(r[2], r[3]);
    let t4 = _mm256_unpacklo_ps(r[4], r[5]);
    let t5 = _mm256_unpackhi_ps(r[4], r[5]);
    let t6 = _mm256_unpacklo_ps(r[6], r[7]);
    let t7 = _mm256_unpackhi_ps(r[6], r[7]);
    let s0 = _mm256_shuffle_ps::<0x44>(t0, t2);
    let s1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
    let s2 = _mm256_shuffle_ps::<0x44>(t1, t3);
    let s3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
    let s4 = _mm256_shuffle_ps::<0x44>(t4, t6);
    let s5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
    let s6 = _mm256_shuffle_ps::<0x44>(t5, t7);
    let s7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
    [
        _mm256_permute2f128_ps::<0x20>(s0, s4),
        _mm256_permute2f128_ps::<0x20>(s1, s5),
        _mm256_permute2f128_ps::<0x20>(s2, s6),
        _mm256_permute2f128_ps::<0x20>(s3, s7),
        _mm256_permute2f128_ps::<0x31>(s0, s4),
        _mm256_permute2f128_ps::<0x31>(s1, s5),
        _mm256_permute2f128_ps::<0x31>(s2, s6),
        _mm256_permute2f128_ps::<0x31>(s3, s7),
    ]
}

/// `_mm256_shuffle_ps` immediate selecting lanes `(a, b, c, d)` from low to high.
const fn sh(d: i32, c: i32, b: i32, a: i32) -> i32 {
    (d << 6) | (c << 4) | (b << 2) | a
}

/// Loads 8 interleaved xyz vectors (24 floats, e.g. 8 `glam::Vec3`) as SoA `[x, y, z]`.
///
/// # Safety
/// `p` must be valid for reading 24 floats.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn load3(p: *const f32) -> [__m256; 3] {
    // SAFETY: 6 loads of 4 floats within the 24 the caller guarantees.
    unsafe {
        let m03 = _mm256_insertf128_ps::<1>(
            _mm256_castps128_ps256(_mm_loadu_ps(p)),
            _mm_loadu_ps(p.add(12)),
        );
        let m14 = _mm256_insertf128_ps::<1>(
            _mm256_castps128_ps256(_mm_loadu_ps(p.add(4))),
            _mm_loadu_ps(p.add(16)),
        );
        let m25 = _mm256_insertf128_ps::<1>(
            _mm256_castps128_ps256(_mm_loadu_ps(p.add(8))),
            _mm_loadu_ps(p.add(20)),
        );
        let xy = _mm256_shuffle_ps::<{ sh(2, 1, 3, 2) }>(m14, m25);
        let yz = _mm256_shuffle_ps::<{ sh(1, 0, 2, 1) }>(m03, m14);
        [
            _mm256_shuffle_ps::<{ sh(2, 0, 3, 0) }>(m03, xy),
            _mm256_shuffle_ps::<{ sh(3, 1, 2, 0) }>(yz, xy),
            _mm256_shuffle_ps::<{ sh(3, 0, 3, 1) }>(yz, m25),
        ]
    }
}

/// Loads 8 xyzw vectors (32 floats, e.g. 8 `glam::Vec4` or `glam::Quat`) as SoA `[x, y, z, w]`.
///
/// # Safety
/// `p` must be valid for reading 32 floats.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn load4(p: *const f32) -> [__m256; 4] {
    // SAFETY: 8 loads of 4 floats within the 32 the caller guarantees.
    let q = unsafe {
        [0, 1, 2, 3].map(|i| {
            _mm256_insertf128_ps::<1>(
                _mm256_castps128_ps256(_mm_loadu_ps(p.add(4 * i))),
                _mm_loadu_ps(p.add(4 * (i + 4))),
            )
        })
    };
    let u0 = _mm256_unpacklo_ps(q[0], q[1]);
    let u1 = _mm256_unpackhi_ps(q[0], q[1]);
    let u2 = _mm256_unpacklo_ps(q[2], q[3]);
    let u3 = _mm256_unpackhi_ps(q[2], q[3]);
    [
        _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(u0, u2),
        _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(u0, u2),
        _mm256_shuffle_ps::<{ sh(1, 0, 1, 0) }>(u1, u3),
        _mm256_shuffle_ps::<{ sh(3, 2, 3, 2) }>(u1, u3),
    ]
}
