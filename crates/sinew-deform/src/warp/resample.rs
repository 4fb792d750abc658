//! Resampling through prepared triangles: fixed bands of output rows on the rayon pool, each
//! filled by [`crate::raster`]'s spans with bilinear samples (eight pixels a step with AVX2).

use image::RgbaImage;
use rayon::prelude::*;

use super::BAND_ROWS;
#[cfg(target_arch = "x86_64")]
use super::avx2;
use crate::raster::Triangle;

/// Rasterises prepared triangles into `dst` (same size as `src`), in fixed row bands.
pub(super) fn rasterise(tris: &[Triangle], src: &RgbaImage, dst: &mut RgbaImage) {
    let (w, h) = src.dimensions();
    let (w, h) = (w as usize, h as usize);
    let src_raw: &[u8] = src.as_raw();
    let dst_raw: &mut [u8] = dst;
    // Eight pixels per step with AVX2 where the CPU has it (same pixels as the scalar loop).
    #[cfg(target_arch = "x86_64")]
    let simd =
        sinew_math::Avx2Fma::detect().and_then(|cpu| avx2::SpanKernel::new(cpu, src_raw, w, h));
    dst_raw
        .par_chunks_mut(BAND_ROWS * w * 4)
        .enumerate()
        .for_each(|(band, rows)| {
            let by0 = (band * BAND_ROWS) as i32;
            #[cfg(target_arch = "x86_64")]
            if let Some(kernel) = simd {
                // SAFETY: `kernel` holds an `Avx2Fma` token, which only detection of AVX2 and
                // FMA creates.
                unsafe { raster_band_avx2(kernel, tris, src_raw, w, h, by0, rows) };
                return;
            }
            raster_band(
                #[cfg(target_arch = "x86_64")]
                None,
                tris,
                src_raw,
                w,
                h,
                by0,
                rows,
            );
        });
}

/// [`raster_band`] compiled for AVX2+FMA, so the span kernel inlines and its constants are
/// hoisted out of the triangle loop; `kernel`'s token proves the CPU has them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn raster_band_avx2(
    kernel: avx2::SpanKernel,
    tris: &[Triangle],
    src: &[u8],
    w: usize,
    h: usize,
    by0: i32,
    rows: &mut [u8],
) {
    raster_band(Some(kernel), tris, src, w, h, by0, rows);
}

/// Clears and fills the output rows `by0..` of one band (`rows`, whole RGBA8 rows) with every
/// triangle's spans, through the AVX2 span kernel when given one (only by
/// [`raster_band_avx2`], so the kernel inlines).
#[inline(always)]
fn raster_band(
    #[cfg(target_arch = "x86_64")] kernel: Option<avx2::SpanKernel>,
    tris: &[Triangle],
    src: &[u8],
    w: usize,
    h: usize,
    by0: i32,
    rows: &mut [u8],
) {
    rows.fill(0);
    let by1 = by0 + (rows.len() / (w * 4)) as i32 - 1;
    for t in tris {
        for y in t.rows(by0.max(0), by1.min(h as i32 - 1)) {
            let yf = y as f32;
            let Some((xs, xe)) = t.span(yf, w) else {
                continue;
            };
            let row = &mut rows[(y - by0) as usize * w * 4..][..w * 4];
            let m = t.map();
            #[cfg(target_arch = "x86_64")]
            if let Some(kernel) = kernel {
                // SAFETY: xe < w = row.len() / 4 (`span`); the kernel's token and checked image
                // are the rest of its contract.
                unsafe { kernel.span(row, xs, xe, yf, m) };
                continue;
            }
            for x in xs..=xe {
                let xf = x as f32;
                let sx = m[0] * xf + m[1] * yf + m[2];
                let sy = m[3] * xf + m[4] * yf + m[5];
                let px = bilinear(src, w, h, sx, sy);
                row[x * 4..x * 4 + 4].copy_from_slice(&px);
            }
        }
    }
}

/// Bilinear RGBA8 sample at pixel-centre coordinates `(x, y)`, clamped to the image.
#[inline(always)]
pub(super) fn bilinear(src: &[u8], w: usize, h: usize, x: f32, y: f32) -> [u8; 4] {
    let x = x.clamp(0.0, (w - 1) as f32);
    let y = y.clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let fx = ((x - x0 as f32) * 256.0) as u32;
    let fy = ((y - y0 as f32) * 256.0) as u32;
    let (p00, p10) = ((y0 * w + x0) * 4, (y0 * w + x1) * 4);
    let (p01, p11) = ((y1 * w + x0) * 4, (y1 * w + x1) * 4);
    let mut out = [0u8; 4];
    for (c, o) in out.iter_mut().enumerate() {
        let top = src[p00 + c] as u32 * (256 - fx) + src[p10 + c] as u32 * fx;
        let bot = src[p01 + c] as u32 * (256 - fx) + src[p11 + c] as u32 * fx;
        *o = ((top * (256 - fy) + bot * fy + (1 << 15)) >> 16) as u8;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_hand_values() {
        // 2x1 image: black and white.
        let src = [0u8, 0, 0, 255, 255, 255, 255, 255];
        assert_eq!(bilinear(&src, 2, 1, 0.0, 0.0), [0, 0, 0, 255]);
        assert_eq!(bilinear(&src, 2, 1, 1.0, 0.0), [255, 255, 255, 255]);
        assert_eq!(bilinear(&src, 2, 1, 0.5, 0.0), [128, 128, 128, 255]);
    }

    /// The AVX2 span resampler gives the scalar loop's pixels bit for bit (and writes nothing
    /// outside the span), for maps that magnify, minify, rotate, leave the image (clamping)
    /// and produce NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_span_equals_scalar_pixels() {
        let Some(cpu) = sinew_math::Avx2Fma::detect() else {
            return;
        };
        let (w, h) = (37usize, 23usize);
        let src: Vec<u8> = (0..w * h * 4)
            .map(|i| (i.wrapping_mul(2654435761) >> 7) as u8)
            .collect();
        let kernel = avx2::SpanKernel::new(cpu, &src, w, h).unwrap();
        let maps: [[f32; 6]; 6] = [
            [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            [0.37, 0.11, 3.3, -0.2, 0.9, 1.7],
            [2.7, -1.3, -5.0, 0.8, 1.9, -3.0],
            [0.999, 0.013, 0.4999, -0.013, 0.999, 0.5001],
            [-1.0, 0.0, 36.0, 0.0, -1.0, 22.0],
            [f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0],
        ];
        for m in &maps {
            for y in 0..h {
                let yf = y as f32;
                for (xs, xe) in [(0, w - 1), (3, 20), (5, 12), (9, 9)] {
                    let mut simd_row = vec![0u8; w * 4];
                    // SAFETY: xe < w, the row's width.
                    unsafe { kernel.span(&mut simd_row, xs, xe, yf, m) };
                    let mut scalar_row = vec![0u8; w * 4];
                    for x in xs..=xe {
                        let xf = x as f32;
                        let sx = m[0] * xf + m[1] * yf + m[2];
                        let sy = m[3] * xf + m[4] * yf + m[5];
                        scalar_row[x * 4..x * 4 + 4].copy_from_slice(&bilinear(&src, w, h, sx, sy));
                    }
                    assert_eq!(simd_row, scalar_row, "map {m:?} row {y} pixels {xs}..={xe}");
                }
            }
        }
    }
}
