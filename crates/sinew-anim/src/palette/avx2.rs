//! AVX2+FMA palette kernel: eight skin joints per block, one lane per joint.
//!
//! Per block: load the eight model matrices (through the skin's joint indices) and inverse
//! bind matrices and transpose them into structure-of-arrays lanes, multiply, test every product for rigidity with
//! the scalar rule, and when all eight are rigid extract the rotation quaternion branch-free
//! (the four cases of glam's `Quat::from_mat3a`, chosen per lane by selects, same arithmetic),
//! renormalise it, form the dual quaternion, and transpose the results back into the
//! array-of-structures palette. A block with any non-rigid joint is left to the scalar path.
//! Helpers are `#[target_feature]` functions and no closure is used: a closure would not
//! inherit the features and its intrinsics would become calls.

use core::arch::x86_64::*;

use sinew_math::simd::transpose8;

use glam::{Affine3A, Mat3};
use sinew_math::{Avx2Fma, DualQuat, palette::STRETCH_EPS};

const _: () = assert!(size_of::<Affine3A>() == 64);
const _: () = assert!(size_of::<DualQuat>() == 32);

/// Eight lanes of the 12 floats of an affine map: `m[c][r]` = row `r` of column `c`
/// (column 3 is the translation).
type Lanes = [[__m256; 3]; 4];

/// Loads eight `Affine3A`s (16 floats each, `rec[l]` the first float of lane `l`'s) into
/// lanes: two 256-bit loads per record and two 8×8 transposes (cheaper than 12 gathers).
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load_affine(rec: [*const f32; 8]) -> Lanes {
    // SAFETY: the caller guarantees each pointer addresses a whole Affine3A.
    let (lo, hi) = unsafe {
        (
            [
                _mm256_loadu_ps(rec[0]),
                _mm256_loadu_ps(rec[1]),
                _mm256_loadu_ps(rec[2]),
                _mm256_loadu_ps(rec[3]),
                _mm256_loadu_ps(rec[4]),
                _mm256_loadu_ps(rec[5]),
                _mm256_loadu_ps(rec[6]),
                _mm256_loadu_ps(rec[7]),
            ],
            [
                _mm256_loadu_ps(rec[0].add(8)),
                _mm256_loadu_ps(rec[1].add(8)),
                _mm256_loadu_ps(rec[2].add(8)),
                _mm256_loadu_ps(rec[3].add(8)),
                _mm256_loadu_ps(rec[4].add(8)),
                _mm256_loadu_ps(rec[5].add(8)),
                _mm256_loadu_ps(rec[6].add(8)),
                _mm256_loadu_ps(rec[7].add(8)),
            ],
        )
    };
    let (a, b) = (transpose8(lo), transpose8(hi));
    [
        [a[0], a[1], a[2]],
        [a[4], a[5], a[6]],
        [b[0], b[1], b[2]],
        [b[4], b[5], b[6]],
    ]
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn dot3(a: &[__m256; 3], b: &[__m256; 3]) -> __m256 {
    _mm256_fmadd_ps(
        a[2],
        b[2],
        _mm256_fmadd_ps(a[1], b[1], _mm256_mul_ps(a[0], b[0])),
    )
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn cross3(a: &[__m256; 3], b: &[__m256; 3]) -> [__m256; 3] {
    [
        _mm256_fmsub_ps(a[1], b[2], _mm256_mul_ps(a[2], b[1])),
        _mm256_fmsub_ps(a[2], b[0], _mm256_mul_ps(a[0], b[2])),
        _mm256_fmsub_ps(a[0], b[1], _mm256_mul_ps(a[1], b[0])),
    ]
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn abs(v: __m256) -> __m256 {
    _mm256_andnot_ps(_mm256_set1_ps(-0.0), v)
}

/// The products `a = model[joints[l]] · inverse_bind[l]` for the eight skin joints
/// `first..first + 8`, and whether all eight are rigid (det > 0 and `|MᵀM − I| ≤ STRETCH_EPS`
/// entry-wise: the scalar `classify`).
///
/// # Safety
/// The CPU has AVX2 and FMA; `joints[first..first + 8]` are valid indices into `model`;
/// `inverse_bind` has at least `first + 8` entries.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn products(
    first: usize,
    joints: &[u16],
    model: &[Affine3A],
    inverse_bind: &[Affine3A],
) -> (Lanes, bool) {
    let js = &joints[first..first + 8];
    let mp = model.as_ptr() as *const f32;
    let ip = inverse_bind[first..first + 8].as_ptr() as *const f32;
    // SAFETY: joint indices are valid for `model` and 8 inverse binds exist at `first`
    // (caller); 16 floats per record.
    let (m, ib) = unsafe {
        let mut mrec = [mp; 8];
        let mut irec = [ip; 8];
        for l in 0..8 {
            mrec[l] = mp.add(16 * js[l] as usize);
            irec[l] = ip.add(16 * l);
        }
        (load_affine(mrec), load_affine(irec))
    };
    // a = m · ib: column c = M·ib_c (+ m_t for the translation).
    let mut a: Lanes = [[_mm256_setzero_ps(); 3]; 4];
    for c in 0..4 {
        for r in 0..3 {
            let mut acc = if c == 3 { m[3][r] } else { _mm256_setzero_ps() };
            for k in 0..3 {
                acc = _mm256_fmadd_ps(m[k][r], ib[c][k], acc);
            }
            a[c][r] = acc;
        }
    }
    let (c0, c1, c2) = (&a[0], &a[1], &a[2]);
    let one = _mm256_set1_ps(1.0);
    let eps = _mm256_set1_ps(STRETCH_EPS);
    let det = dot3(c0, &cross3(c1, c2));
    let mut dev = abs(_mm256_sub_ps(dot3(c0, c0), one));
    dev = _mm256_max_ps(dev, abs(_mm256_sub_ps(dot3(c1, c1), one)));
    dev = _mm256_max_ps(dev, abs(_mm256_sub_ps(dot3(c2, c2), one)));
    dev = _mm256_max_ps(dev, abs(dot3(c0, c1)));
    dev = _mm256_max_ps(dev, abs(dot3(c0, c2)));
    dev = _mm256_max_ps(dev, abs(dot3(c1, c2)));
    let rigid = _mm256_and_ps(
        _mm256_cmp_ps::<_CMP_GT_OQ>(det, _mm256_setzero_ps()),
        _mm256_cmp_ps::<_CMP_LE_OQ>(dev, eps),
    );
    (a, _mm256_movemask_ps(rigid) == 0xFF)
}

/// Stores the eight lanes of `a` as the `Affine3A`s `first..first + 8` of `matrices`.
///
/// # Safety
/// The CPU has AVX2 and FMA; `matrices` has at least `first + 8` entries.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn store_matrices(first: usize, a: &Lanes, matrices: &mut [Affine3A]) {
    let zero = _mm256_setzero_ps();
    let lo = transpose8([
        a[0][0], a[0][1], a[0][2], zero, a[1][0], a[1][1], a[1][2], zero,
    ]);
    let hi = transpose8([
        a[2][0], a[2][1], a[2][2], zero, a[3][0], a[3][1], a[3][2], zero,
    ]);
    let mp = matrices[first..first + 8].as_mut_ptr() as *mut f32;
    for l in 0..8 {
        // SAFETY: the 8 entries exist (checked by the slice above); 16 floats per Affine3A.
        unsafe {
            _mm256_storeu_ps(mp.add(l * 16), lo[l]);
            _mm256_storeu_ps(mp.add(l * 16 + 8), hi[l]);
        }
    }
}

/// Matrices `first..first + 8` alone (for `PaletteParts::Matrices`) when all eight are rigid
/// (the values [`block`] stores); returns false (writing nothing) when any is not.
///
/// # Safety
/// As [`products`] (the token proves AVX2 and FMA); `matrices` has at least `first + 8`
/// entries.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn matrix_block(
    _cpu: Avx2Fma,
    first: usize,
    joints: &[u16],
    model: &[Affine3A],
    inverse_bind: &[Affine3A],
    matrices: &mut [Affine3A],
) -> bool {
    // SAFETY: forwarded from the caller.
    unsafe {
        let (a, rigid) = products(first, joints, model, inverse_bind);
        if rigid {
            store_matrices(first, &a, matrices);
        }
        rigid
    }
}

/// Palette entries `first..first + 8` when all eight are rigid; returns false (writing
/// nothing) when any is not, for the scalar path to handle the block.
///
/// # Safety
/// `joints[first..first + 8]` are valid indices into `model`; `inverse_bind`, `matrices`,
/// `dual_quats` (and `stretch` when `write_stretch`) have at least `first + 8` entries. The
/// token proves AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn block(
    _cpu: Avx2Fma,
    first: usize,
    joints: &[u16],
    model: &[Affine3A],
    inverse_bind: &[Affine3A],
    matrices: &mut [Affine3A],
    dual_quats: &mut [DualQuat],
    stretch: &mut [Mat3],
    write_stretch: bool,
) -> bool {
    // SAFETY: forwarded from the caller.
    let (a, rigid) = unsafe { products(first, joints, model, inverse_bind) };
    if !rigid {
        return false;
    }
    let (c0, c1, c2) = (&a[0], &a[1], &a[2]);
    let one = _mm256_set1_ps(1.0);

    // Quaternion of the rotation, as glam's from_rotation_axes (mRC = row C of column R).
    let (m00, m01, m02) = (c0[0], c0[1], c0[2]);
    let (m10, m11, m12) = (c1[0], c1[1], c1[2]);
    let (m20, m21, m22) = (c2[0], c2[1], c2[2]);
    let zero = _mm256_setzero_ps();
    let upper = _mm256_cmp_ps::<_CMP_LE_OQ>(m22, zero); // x or y case
    let dif10 = _mm256_sub_ps(m11, m00);
    let sum10 = _mm256_add_ps(m11, m00);
    let omm22 = _mm256_sub_ps(one, m22);
    let opm22 = _mm256_add_ps(one, m22);
    let xcase = _mm256_and_ps(upper, _mm256_cmp_ps::<_CMP_LE_OQ>(dif10, zero));
    let ycase = _mm256_andnot_ps(xcase, upper);
    let zcase = _mm256_andnot_ps(upper, _mm256_cmp_ps::<_CMP_LE_OQ>(sum10, zero));
    let four = _mm256_blendv_ps(
        _mm256_blendv_ps(
            _mm256_add_ps(opm22, sum10),
            _mm256_sub_ps(opm22, sum10),
            zcase,
        ),
        _mm256_blendv_ps(
            _mm256_add_ps(omm22, dif10),
            _mm256_sub_ps(omm22, dif10),
            xcase,
        ),
        upper,
    );
    let inv = _mm256_div_ps(_mm256_set1_ps(0.5), _mm256_sqrt_ps(four));
    let diag = _mm256_mul_ps(four, inv);
    let p01 = _mm256_mul_ps(_mm256_add_ps(m01, m10), inv);
    let p02 = _mm256_mul_ps(_mm256_add_ps(m02, m20), inv);
    let p12 = _mm256_mul_ps(_mm256_add_ps(m12, m21), inv);
    let d12 = _mm256_mul_ps(_mm256_sub_ps(m12, m21), inv);
    let d20 = _mm256_mul_ps(_mm256_sub_ps(m20, m02), inv);
    let d01 = _mm256_mul_ps(_mm256_sub_ps(m01, m10), inv);
    // x: (diag, p01, p02, d12)  y: (p01, diag, p12, d20)  z: (p02, p12, diag, d01)
    // w: (d12, d20, d01, diag)
    let qx = sel4(xcase, ycase, zcase, diag, p01, p02, d12);
    let qy = sel4(xcase, ycase, zcase, p01, diag, p12, d20);
    let qz = sel4(xcase, ycase, zcase, p02, p12, diag, d01);
    let qw = sel4(xcase, ycase, zcase, d12, d20, d01, diag);
    // Renormalise: q · (3 − |q|²)/2, as the scalar path.
    let n2 = _mm256_fmadd_ps(
        qw,
        qw,
        _mm256_fmadd_ps(qz, qz, _mm256_fmadd_ps(qy, qy, _mm256_mul_ps(qx, qx))),
    );
    let s = _mm256_fnmadd_ps(_mm256_set1_ps(0.5), n2, _mm256_set1_ps(1.5));
    let (qx, qy, qz, qw) = (
        _mm256_mul_ps(qx, s),
        _mm256_mul_ps(qy, s),
        _mm256_mul_ps(qz, s),
        _mm256_mul_ps(qw, s),
    );
    // dual = ½ (t, 0) · q.
    let [tx, ty, tz] = a[3];
    let h = _mm256_set1_ps(0.5);
    let dx = _mm256_mul_ps(
        h,
        _mm256_fmsub_ps(tx, qw, _mm256_fmsub_ps(tz, qy, _mm256_mul_ps(ty, qz))),
    );
    let dy = _mm256_mul_ps(
        h,
        _mm256_fmsub_ps(ty, qw, _mm256_fmsub_ps(tx, qz, _mm256_mul_ps(tz, qx))),
    );
    let dz = _mm256_mul_ps(
        h,
        _mm256_fmsub_ps(tz, qw, _mm256_fmsub_ps(ty, qx, _mm256_mul_ps(tx, qy))),
    );
    let dw = _mm256_mul_ps(
        h,
        _mm256_sub_ps(
            zero,
            _mm256_fmadd_ps(tz, qz, _mm256_fmadd_ps(ty, qy, _mm256_mul_ps(tx, qx))),
        ),
    );

    let dq = transpose8([qx, qy, qz, qw, dx, dy, dz, dw]);
    let dp = dual_quats[first..first + 8].as_mut_ptr() as *mut f32;
    // SAFETY: the 8 entries exist (caller; the slices above check); 8 floats per DualQuat.
    unsafe {
        store_matrices(first, &a, matrices);
        for (l, d) in dq.iter().enumerate() {
            _mm256_storeu_ps(dp.add(l * 8), *d);
        }
    }
    if write_stretch {
        stretch[first..first + 8].fill(Mat3::IDENTITY);
    }
    true
}

/// Per lane: `x` where `xm`, else `y` where `ym`, else `z` where `zm`, else `w`.
#[inline]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn sel4(xm: __m256, ym: __m256, zm: __m256, x: __m256, y: __m256, z: __m256, w: __m256) -> __m256 {
    _mm256_blendv_ps(_mm256_blendv_ps(_mm256_blendv_ps(w, z, zm), y, ym), x, xm)
}
