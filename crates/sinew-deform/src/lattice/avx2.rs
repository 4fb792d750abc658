//! AVX2+FMA lattice kernel: eight vertices per block, one SIMD lane per vertex.
//!
//! A block qualifies (decided at bind time) when its eight vertices are inside the box and
//! share one 4×4×4 window of control points, so every control point of the window is loaded
//! once per block and broadcast to all lanes. The per-axis basis weights are computed in the
//! lanes from the bound box coordinates (B-spline weights folded into the window where indices
//! clamp at the border, or cubic Bernstein), then the tensor product is contracted axis by axis:
//! `z` first (value and `∂/∂u`), then `y`, then `x`. Normals go by the Jacobian's cofactor
//! matrix, tangents by the Jacobian, both renormalised as in the scalar path.
//!
//! Every helper is itself a `#[target_feature]` function and no closure appears: a closure (or
//! a helper without the attribute) does not inherit the features, and its intrinsics then
//! compile to out-of-line calls, several times slower.

#![allow(clippy::needless_range_loop)] // lane and component indices mirror the math

use core::arch::x86_64::*;

use glam::{Mat3A, Vec3, Vec3A, Vec4};

const _: () = assert!(size_of::<Vec3>() == 12);
const _: () = assert!(size_of::<Vec3A>() == 16);
const _: () = assert!(size_of::<Vec4>() == 16);

/// What the block kernel needs from the lattice, fixed for a whole call.
#[derive(Clone, Copy)]
pub(super) struct Setup<'a> {
    /// Displacements, flat index `i + l·(j + m·k)`.
    pub d: &'a [Vec3A],
    /// Resolution `(l, m, n)`; every axis ≥ 4 for B-splines, exactly 4 for Bernstein.
    pub res: [usize; 3],
    /// Uniform cubic B-spline (else cubic Bernstein on a 4×4×4 lattice).
    pub bspline: bool,
    /// Linear part of the inverse placement.
    pub inv_lin: Mat3A,
}

/// Raw pointers to one block of 8 vertices (null for absent streams).
#[derive(Clone, Copy)]
pub(super) struct Block {
    pub local: *const Vec3,
    pub pos_in: *const Vec3,
    pub nrm_in: *const Vec3,
    pub tan_in: *const Vec4,
    pub pos_out: *mut Vec3,
    pub nrm_out: *mut Vec3,
    pub tan_out: *mut Vec4,
}

type W4 = [__m256; 4];

/// Per-axis weights and derivatives over the window positions `0..4`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn axis_weights(s: __m256, n: usize, window: u16, bspline: bool) -> (W4, W4) {
    {
        let one = _mm256_set1_ps(1.0);
        if !bspline {
            // Cubic Bernstein: (1−s)³, 3s(1−s)², 3s²(1−s), s³ and their derivatives.
            let r = _mm256_sub_ps(one, s);
            let three = _mm256_set1_ps(3.0);
            let r2 = _mm256_mul_ps(r, r);
            let s2 = _mm256_mul_ps(s, s);
            let w = [
                _mm256_mul_ps(r2, r),
                _mm256_mul_ps(_mm256_mul_ps(three, s), r2),
                _mm256_mul_ps(_mm256_mul_ps(three, s2), r),
                _mm256_mul_ps(s2, s),
            ];
            let sr6 = _mm256_mul_ps(_mm256_set1_ps(6.0), _mm256_mul_ps(s, r));
            let r23 = _mm256_mul_ps(three, r2);
            let s23 = _mm256_mul_ps(three, s2);
            let dw = [
                _mm256_sub_ps(_mm256_setzero_ps(), r23),
                _mm256_sub_ps(r23, sr6),
                _mm256_sub_ps(sr6, s23),
                s23,
            ];
            return (w, dw);
        }
        // Same f32 operations as the scalar stencil, so the cell matches the bound window.
        let scale = _mm256_set1_ps((n - 1) as f32);
        let u = _mm256_mul_ps(s, scale);
        let cell = _mm256_min_ps(_mm256_floor_ps(u), _mm256_set1_ps((n - 2) as f32));
        let t = _mm256_sub_ps(u, cell);
        let t2 = _mm256_mul_ps(t, t);
        let t3 = _mm256_mul_ps(t2, t);
        let it = _mm256_sub_ps(one, t);
        let sixth = _mm256_set1_ps(1.0 / 6.0);
        let c3 = _mm256_set1_ps(3.0);
        let c6 = _mm256_set1_ps(6.0);
        let c4 = _mm256_set1_ps(4.0);
        let half = _mm256_set1_ps(0.5);
        let c15 = _mm256_set1_ps(1.5);
        let c2 = _mm256_set1_ps(2.0);
        // Written as in `bspline_weights` (x / 6 as × (1/6) is the one difference).
        let w0 = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(it, it), it), sixth);
        let w1 = _mm256_mul_ps(
            _mm256_add_ps(
                _mm256_sub_ps(_mm256_mul_ps(c3, t3), _mm256_mul_ps(c6, t2)),
                c4,
            ),
            sixth,
        );
        let w2 = _mm256_mul_ps(
            _mm256_add_ps(
                _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_mul_ps(_mm256_set1_ps(-3.0), t3),
                        _mm256_mul_ps(c3, t2),
                    ),
                    _mm256_mul_ps(c3, t),
                ),
                one,
            ),
            sixth,
        );
        let w3 = _mm256_mul_ps(t3, sixth);
        let d0 = _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(-0.5), it), it);
        let d1 = _mm256_sub_ps(_mm256_mul_ps(c15, t2), _mm256_mul_ps(c2, t));
        let d2 = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(-1.5), t2), t),
            half,
        );
        let d3 = _mm256_mul_ps(half, t2);
        let (d0, d1, d2, d3) = (
            _mm256_mul_ps(d0, scale),
            _mm256_mul_ps(d1, scale),
            _mm256_mul_ps(d2, scale),
            _mm256_mul_ps(d3, scale),
        );
        // Stencil index of weight c is clamp(cell − 1 + c, 0, n − 1); relative to the window
        // start that is c − 1 at the low border (cell = window), c + 1 at the high border
        // (cell = window + 2, duplicates at the end) and c otherwise.
        let ws = window as f32;
        let lo = _mm256_cmp_ps::<_CMP_EQ_OQ>(cell, _mm256_set1_ps(ws));
        let hi = _mm256_cmp_ps::<_CMP_EQ_OQ>(cell, _mm256_set1_ps(ws + 2.0));
        (
            fold([w0, w1, w2, w3], lo, hi),
            fold([d0, d1, d2, d3], lo, hi),
        )
    }
}

/// Stencil weights `[a b c d]` moved onto the window: `[a+b c d 0]` at the low border,
/// `[0 a b c+d]` at the high border, unchanged inside.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn fold(w: W4, lo: __m256, hi: __m256) -> W4 {
    let [a, b, c, d] = w;
    let z = _mm256_setzero_ps();
    [
        _mm256_blendv_ps(_mm256_blendv_ps(a, z, hi), _mm256_add_ps(a, b), lo),
        _mm256_blendv_ps(_mm256_blendv_ps(b, a, hi), c, lo),
        _mm256_blendv_ps(_mm256_blendv_ps(c, b, hi), d, lo),
        _mm256_blendv_ps(_mm256_blendv_ps(d, _mm256_add_ps(c, d), hi), z, lo),
    ]
}

/// Renormalises `v` where its length is positive and finite, else keeps `fallback`
/// (the scalar path's `try_normalize(..).unwrap_or(..)`).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn normalize_or(v: [__m256; 3], fallback: [__m256; 3]) -> [__m256; 3] {
    {
        let len2 = _mm256_fmadd_ps(
            v[0],
            v[0],
            _mm256_fmadd_ps(v[1], v[1], _mm256_mul_ps(v[2], v[2])),
        );
        let rcp = _mm256_div_ps(_mm256_set1_ps(1.0), _mm256_sqrt_ps(len2));
        let ok = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(rcp, _mm256_setzero_ps()),
            _mm256_cmp_ps::<_CMP_LT_OQ>(rcp, _mm256_set1_ps(f32::INFINITY)),
        );
        let mut out = fallback;
        for k in 0..3 {
            out[k] = _mm256_blendv_ps(fallback[k], _mm256_mul_ps(v[k], rcp), ok);
        }
        out
    }
}

/// Loads component `k` of eight consecutive `stride`-float records.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn gather<const STRIDE: i32>(base: *const f32, k: usize) -> __m256 {
    // SAFETY: the caller guarantees AVX2 and that `base` addresses eight `STRIDE`-float
    // records, so every gathered float `base + k + i·STRIDE` (i < 8, k < STRIDE) is in bounds.
    unsafe {
        let idx = _mm256_mullo_epi32(
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
            _mm256_set1_epi32(STRIDE),
        );
        _mm256_i32gather_ps::<4>(base.add(k), idx)
    }
}

/// Loads components `0..3` of eight consecutive `STRIDE`-float records.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn gather3<const STRIDE: i32>(base: *const f32) -> [__m256; 3] {
    // SAFETY: as `gather`, for components 0..3 of records of at least 3 floats.
    unsafe {
        [
            gather::<STRIDE>(base, 0),
            gather::<STRIDE>(base, 1),
            gather::<STRIDE>(base, 2),
        ]
    }
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn lanes(v: __m256) -> [f32; 8] {
    // SAFETY: both types are 32 plain bytes.
    unsafe { core::mem::transmute::<__m256, [f32; 8]>(v) }
}

/// `a × b` per lane.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn cross(a: &[__m256; 3], b: &[__m256; 3]) -> [__m256; 3] {
    [
        _mm256_fmsub_ps(a[1], b[2], _mm256_mul_ps(a[2], b[1])),
        _mm256_fmsub_ps(a[2], b[0], _mm256_mul_ps(a[0], b[2])),
        _mm256_fmsub_ps(a[0], b[1], _mm256_mul_ps(a[1], b[0])),
    ]
}

/// `M v` per lane, `m[c][k]` = component `k` of column `c`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn apply(m: &[[__m256; 3]; 3], v: &[__m256; 3]) -> [__m256; 3] {
    let mut out = [_mm256_setzero_ps(); 3];
    for k in 0..3 {
        out[k] = _mm256_fmadd_ps(
            m[0][k],
            v[0],
            _mm256_fmadd_ps(m[1][k], v[1], _mm256_mul_ps(m[2][k], v[2])),
        );
    }
    out
}

/// Deforms one qualifying block whose window starts at `window` (per axis).
///
/// # Safety
/// The CPU has AVX2 and FMA; every non-null pointer in `b` addresses 8 records; the window fits
/// in the lattice (`window[a] + 4 ≤ res[a]`); `setup.d` has `l·m·n` entries.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn block(setup: &Setup, window: [u16; 3], b: Block) {
    // SAFETY: the caller guarantees this function's contract (above); every load and store
    // below stays inside the 8 records of `b` and the window of `setup.d`.
    unsafe {
        let [l, m, n] = setup.res;
        let local = b.local as *const f32;
        let s = gather3::<3>(local);
        let (wx, dx) = axis_weights(s[0], l, window[0], setup.bspline);
        let (wy, dy) = axis_weights(s[1], m, window[1], setup.bspline);
        let (wz, dz) = axis_weights(s[2], n, window[2], setup.bspline);

        let zero = _mm256_setzero_ps();
        let mut p = [zero; 3];
        let mut gx = [zero; 3];
        let mut gy = [zero; 3];
        let mut gz = [zero; 3];
        let origin = window[0] as usize + l * (window[1] as usize + m * window[2] as usize);
        let dp = setup.d.as_ptr() as *const f32;
        let lm = l * m;
        for a in 0..4 {
            let mut f = [zero; 3];
            let mut fy = [zero; 3];
            let mut fz = [zero; 3];
            for bj in 0..4 {
                let base = origin + a + l * bj;
                let mut e = [zero; 3];
                let mut ez = [zero; 3];
                for c in 0..4 {
                    let q = dp.add(4 * (base + c * lm));
                    for k in 0..3 {
                        let v = _mm256_broadcast_ss(&*q.add(k));
                        e[k] = _mm256_fmadd_ps(v, wz[c], e[k]);
                        ez[k] = _mm256_fmadd_ps(v, dz[c], ez[k]);
                    }
                }
                for k in 0..3 {
                    f[k] = _mm256_fmadd_ps(e[k], wy[bj], f[k]);
                    fy[k] = _mm256_fmadd_ps(e[k], dy[bj], fy[k]);
                    fz[k] = _mm256_fmadd_ps(ez[k], wy[bj], fz[k]);
                }
            }
            for k in 0..3 {
                p[k] = _mm256_fmadd_ps(f[k], wx[a], p[k]);
                gx[k] = _mm256_fmadd_ps(f[k], dx[a], gx[k]);
                gy[k] = _mm256_fmadd_ps(fy[k], wx[a], gy[k]);
                gz[k] = _mm256_fmadd_ps(fz[k], wx[a], gz[k]);
            }
        }

        let pin = b.pos_in as *const f32;
        let pin = gather3::<3>(pin);
        let out = [
            lanes(_mm256_add_ps(pin[0], p[0])),
            lanes(_mm256_add_ps(pin[1], p[1])),
            lanes(_mm256_add_ps(pin[2], p[2])),
        ];
        for i in 0..8 {
            *b.pos_out.add(i) = Vec3::new(out[0][i], out[1][i], out[2][i]);
        }
        if b.nrm_out.is_null() && b.tan_out.is_null() {
            return;
        }

        // J = I + G · L⁻¹ with G = [gx gy gz]; column j of G·L⁻¹ is Σ_i G_i · L⁻¹[j][i].
        let inv = setup.inv_lin.to_cols_array_2d();
        let g = [gx, gy, gz];
        let mut jac = [[zero; 3]; 3];
        for j in 0..3 {
            for k in 0..3 {
                let mut acc = _mm256_set1_ps(if j == k { 1.0 } else { 0.0 });
                for (i, gi) in g.iter().enumerate() {
                    acc = _mm256_fmadd_ps(gi[k], _mm256_set1_ps(inv[j][i]), acc);
                }
                jac[j][k] = acc;
            }
        }
        let cof = [
            cross(&jac[1], &jac[2]),
            cross(&jac[2], &jac[0]),
            cross(&jac[0], &jac[1]),
        ];
        let det = _mm256_fmadd_ps(
            jac[0][0],
            cof[0][0],
            _mm256_fmadd_ps(jac[0][1], cof[0][1], _mm256_mul_ps(jac[0][2], cof[0][2])),
        );
        let sign = _mm256_blendv_ps(
            _mm256_set1_ps(1.0),
            _mm256_set1_ps(-1.0),
            _mm256_cmp_ps::<_CMP_LT_OQ>(det, zero),
        );
        if !b.nrm_out.is_null() && !b.nrm_in.is_null() {
            let nin = b.nrm_in as *const f32;
            let nv = gather3::<3>(nin);
            let mut v = apply(&cof, &nv);
            for c in &mut v {
                *c = _mm256_mul_ps(*c, sign);
            }
            let r = normalize_or(v, nv);
            let r = [lanes(r[0]), lanes(r[1]), lanes(r[2])];
            for i in 0..8 {
                *b.nrm_out.add(i) = Vec3::new(r[0][i], r[1][i], r[2][i]);
            }
        }
        if !b.tan_out.is_null() && !b.tan_in.is_null() {
            let tin = b.tan_in as *const f32;
            let tv = gather3::<4>(tin);
            let tw = lanes(_mm256_mul_ps(gather::<4>(tin, 3), sign));
            let r = normalize_or(apply(&jac, &tv), tv);
            let r = [lanes(r[0]), lanes(r[1]), lanes(r[2])];
            for i in 0..8 {
                *b.tan_out.add(i) = Vec4::new(r[0][i], r[1][i], r[2][i], tw[i]);
            }
        }
    }
}
