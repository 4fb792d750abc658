//! AVX2 span resampler: eight output pixels of one scanline at a time.
//!
//! Per lane it computes the same source position as the scalar loop (`m0·x + m1·y + m2`,
//! multiply then add, no fusing), the same clamp and truncations, gathers the four RGBA8 taps,
//! and blends each channel in f32. Every intermediate is an integer below 2²⁴, so the f32
//! arithmetic is exact and the pixels equal the scalar [`super::resample::bilinear`] bit for bit.
//! Helpers carry `#[target_feature]` and no closure is used (a closure would not inherit the
//! features and its intrinsics would become calls).

use core::arch::x86_64::*;

use sinew_math::Avx2Fma;

/// What [`SpanKernel::span`] needs and only [`SpanKernel::new`] checks: an [`Avx2Fma`]
/// token and an RGBA8 source of `w × h` pixels, `w, h ≥ 1`, `w·h ≤ i32::MAX` (the gathers'
/// indices are `i32`). The fields are private, so holding one is the proof.
#[derive(Clone, Copy)]
pub(super) struct SpanKernel<'a> {
    _cpu: Avx2Fma,
    src: &'a [u8],
    w: usize,
    h: usize,
}

impl<'a> SpanKernel<'a> {
    /// The kernel over `src` (`w × h` RGBA8 pixels), or `None` when the size is outside what
    /// the gathers address.
    pub(super) fn new(cpu: Avx2Fma, src: &'a [u8], w: usize, h: usize) -> Option<Self> {
        let pixels = w.checked_mul(h)?;
        (w >= 1 && h >= 1 && pixels <= i32::MAX as usize && src.len() >= pixels * 4).then_some(
            Self {
                _cpu: cpu,
                src,
                w,
                h,
            },
        )
    }

    /// Resamples pixels `xs..=xe` of one output `row` (RGBA8) at scanline `yf` through the
    /// affine map `m`, eight at a time; a last group of fewer than 8 is computed in all lanes
    /// (their clamped source coordinates stay inside `src`) and stored under a mask.
    ///
    /// # Safety
    /// `xe < row.len() / 4` (the kernel's token and checked image cover the rest).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn span(self, row: &mut [u8], xs: usize, xe: usize, yf: f32, m: &[f32; 6]) {
        let Self { src, w, h, .. } = self;
        let src32 = src.as_ptr() as *const i32;
        let out = row.as_mut_ptr() as *mut __m256i;
        let lane = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        let (m0, m3) = (_mm256_set1_ps(m[0]), _mm256_set1_ps(m[3]));
        let (m1y, m4y) = (_mm256_set1_ps(m[1] * yf), _mm256_set1_ps(m[4] * yf));
        let (m2, m5) = (_mm256_set1_ps(m[2]), _mm256_set1_ps(m[5]));
        let zero = _mm256_setzero_ps();
        let (wmax, hmax) = (
            _mm256_set1_ps((w - 1) as f32),
            _mm256_set1_ps((h - 1) as f32),
        );
        let (wlast, hlast) = (
            _mm256_set1_epi32(w as i32 - 1),
            _mm256_set1_epi32(h as i32 - 1),
        );
        let wi = _mm256_set1_epi32(w as i32);
        let one = _mm256_set1_epi32(1);
        let c256 = _mm256_set1_ps(256.0);
        let mut x = xs;
        while x <= xe {
            let xf = _mm256_add_ps(_mm256_set1_ps(x as f32), lane);
            let sx = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(m0, xf), m1y), m2);
            let sy = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(m3, xf), m4y), m5);
            // `clamp(0, max)` as the scalar path: max first, so NaN becomes 0 as `NaN as usize`.
            let cx = _mm256_min_ps(_mm256_max_ps(sx, zero), wmax);
            let cy = _mm256_min_ps(_mm256_max_ps(sy, zero), hmax);
            let (x0, y0) = (_mm256_cvttps_epi32(cx), _mm256_cvttps_epi32(cy));
            let fx = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(_mm256_mul_ps(
                _mm256_sub_ps(cx, _mm256_cvtepi32_ps(x0)),
                c256,
            )));
            let fy = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(_mm256_mul_ps(
                _mm256_sub_ps(cy, _mm256_cvtepi32_ps(y0)),
                c256,
            )));
            let x1 = _mm256_min_epi32(_mm256_add_epi32(x0, one), wlast);
            let y1 = _mm256_min_epi32(_mm256_add_epi32(y0, one), hlast);
            let (r0, r1) = (_mm256_mullo_epi32(y0, wi), _mm256_mullo_epi32(y1, wi));
            // SAFETY: the token proves AVX2 and FMA; every index is y·w + x with 0 ≤ x < w,
            // 0 ≤ y < h (clamped above), inside `src` and below i32::MAX (checked by `new`).
            let (p00, p10, p01, p11) = unsafe {
                (
                    _mm256_i32gather_epi32::<4>(src32, _mm256_add_epi32(r0, x0)),
                    _mm256_i32gather_epi32::<4>(src32, _mm256_add_epi32(r0, x1)),
                    _mm256_i32gather_epi32::<4>(src32, _mm256_add_epi32(r1, x0)),
                    _mm256_i32gather_epi32::<4>(src32, _mm256_add_epi32(r1, x1)),
                )
            };
            let (ifx, ify) = (_mm256_sub_ps(c256, fx), _mm256_sub_ps(c256, fy));
            let taps = [p00, p10, p01, p11];
            let acc = _mm256_or_si256(
                _mm256_or_si256(
                    channel::<0>(taps, fx, ifx, fy, ify),
                    channel::<8>(taps, fx, ifx, fy, ify),
                ),
                _mm256_or_si256(
                    channel::<16>(taps, fx, ifx, fy, ify),
                    channel::<24>(taps, fx, ifx, fy, ify),
                ),
            );
            let left = xe + 1 - x;
            if left >= 8 {
                // SAFETY: pixels x..x + 8 ≤ xe + 1 lie in `row`.
                unsafe { _mm256_storeu_si256(out.byte_add(x * 4), acc) };
            } else {
                let mask = _mm256_cmpgt_epi32(
                    _mm256_set1_epi32(left as i32),
                    _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
                );
                // SAFETY: only lanes below `left` (pixels ≤ xe) are written.
                unsafe { _mm256_maskstore_epi32(out.byte_add(x * 4) as *mut i32, mask, acc) };
            }
            x += 8;
        }
    }
}

/// One channel (bits `SH..SH + 8`) of eight bilinear samples, shifted back into place:
/// `((p00·(256−fx) + p10·fx)·(256−fy) + (p01·(256−fx) + p11·fx)·fy + 2¹⁵) >> 16`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn channel<const SH: i32>(
    taps: [__m256i; 4],
    fx: __m256,
    ifx: __m256,
    fy: __m256,
    ify: __m256,
) -> __m256i {
    let [c00, c10, c01, c11] = [
        tap::<SH>(taps[0]),
        tap::<SH>(taps[1]),
        tap::<SH>(taps[2]),
        tap::<SH>(taps[3]),
    ];
    let top = _mm256_fmadd_ps(c00, ifx, _mm256_mul_ps(c10, fx));
    let bot = _mm256_fmadd_ps(c01, ifx, _mm256_mul_ps(c11, fx));
    let v = _mm256_add_ps(
        _mm256_fmadd_ps(top, ify, _mm256_mul_ps(bot, fy)),
        _mm256_set1_ps(32768.0),
    );
    let o = _mm256_cvttps_epi32(_mm256_mul_ps(v, _mm256_set1_ps(1.0 / 65536.0)));
    _mm256_slli_epi32::<SH>(o)
}

/// Channel `SH..SH + 8` of eight RGBA8 pixels, as f32.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn tap<const SH: i32>(p: __m256i) -> __m256 {
    _mm256_cvtepi32_ps(_mm256_and_si256(
        _mm256_srli_epi32::<SH>(p),
        _mm256_set1_epi32(0xFF),
    ))
}
