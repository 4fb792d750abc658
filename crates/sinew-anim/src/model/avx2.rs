//! The independent half of local → model in AVX2 lanes: 8 joints' local matrices
//! `T · R · S` at once, with glam's arithmetic (`Mat3A::from_quat`, then each axis times its
//! scale), so the 12 matrix entries have the same bits as
//! `Affine3A::from_scale_rotation_translation`. The padding lanes of the stored `Vec3A`s are
//! zero (glam leaves them unspecified and nothing reads them).

use core::arch::x86_64::*;

use glam::{Affine3A, Quat, Vec3};
use sinew_math::Avx2Fma;
use sinew_math::simd::{load3, load4, transpose8};

use crate::Skeleton;

/// Joints per block.
pub(super) const W: usize = 8;

const _: () = assert!(size_of::<Affine3A>() == 64);

/// `out[i] = Affine3A::from_scale_rotation_translation(s[i], r[i], t[i])` for every full
/// block of 8 joints (`i < n / 8 * 8`, `n` the shortest slice's length); returns the number of
/// joints written, for the caller to finish the tail.
#[inline(always)]
pub(super) fn local_blocks(
    cpu: Avx2Fma,
    t: &[Vec3],
    r: &[Quat],
    s: &[Vec3],
    out: &mut [Affine3A],
) -> usize {
    let n = t.len().min(r.len()).min(s.len()).min(out.len());
    let blocks = n / W * W;
    for start in (0..blocks).step_by(W) {
        // SAFETY: `cpu` is an `Avx2Fma` token, which only detection of AVX2 and FMA creates;
        // start + 8 <= blocks <= n, the length of the shortest slice.
        unsafe { local_block(cpu, t, r, s, out, start) };
    }
    blocks
}

/// `out[i] = Affine3A::from_scale_rotation_translation(s[i], r[i], t[i])` for
/// `i in start..start + 8`.
///
/// # Safety
/// Every slice must hold at least `start + 8` elements (the token proves AVX2 and FMA).
#[target_feature(enable = "avx2,fma")]
unsafe fn local_block(
    _cpu: Avx2Fma,
    t: &[Vec3],
    r: &[Quat],
    s: &[Vec3],
    out: &mut [Affine3A],
    start: usize,
) {
    debug_assert!(start + W <= t.len().min(r.len()).min(s.len()).min(out.len()));
    // SAFETY: the caller guarantees 8 elements from `start` in every slice; `Vec3` is 3 packed
    // f32, `Quat` 4, `Affine3A` 16 (3 axes and the translation, each 4 lanes).
    unsafe {
        let [x, y, z, w] = load4(r.as_ptr().add(start).cast());
        let [tx, ty, tz] = load3(t.as_ptr().add(start).cast());
        let [sx, sy, sz] = load3(s.as_ptr().add(start).cast());
        let one = _mm256_set1_ps(1.0);
        let (x2, y2, z2) = (
            _mm256_add_ps(x, x),
            _mm256_add_ps(y, y),
            _mm256_add_ps(z, z),
        );
        let (xx, xy, xz) = (
            _mm256_mul_ps(x, x2),
            _mm256_mul_ps(x, y2),
            _mm256_mul_ps(x, z2),
        );
        let (yy, yz, zz) = (
            _mm256_mul_ps(y, y2),
            _mm256_mul_ps(y, z2),
            _mm256_mul_ps(z, z2),
        );
        let (wx, wy, wz) = (
            _mm256_mul_ps(w, x2),
            _mm256_mul_ps(w, y2),
            _mm256_mul_ps(w, z2),
        );
        let zero = _mm256_setzero_ps();
        // Columns of the rotation, each times its scale (glam: `x_axis * scale.x`, ...).
        let first = transpose8([
            _mm256_mul_ps(_mm256_sub_ps(one, _mm256_add_ps(yy, zz)), sx),
            _mm256_mul_ps(_mm256_add_ps(xy, wz), sx),
            _mm256_mul_ps(_mm256_sub_ps(xz, wy), sx),
            zero,
            _mm256_mul_ps(_mm256_sub_ps(xy, wz), sy),
            _mm256_mul_ps(_mm256_sub_ps(one, _mm256_add_ps(xx, zz)), sy),
            _mm256_mul_ps(_mm256_add_ps(yz, wx), sy),
            zero,
        ]);
        let second = transpose8([
            _mm256_mul_ps(_mm256_add_ps(xz, wy), sz),
            _mm256_mul_ps(_mm256_sub_ps(yz, wx), sz),
            _mm256_mul_ps(_mm256_sub_ps(one, _mm256_add_ps(xx, yy)), sz),
            zero,
            tx,
            ty,
            tz,
            zero,
        ]);
        let dst = out.as_mut_ptr().add(start).cast::<f32>();
        for j in 0..W {
            _mm256_storeu_ps(dst.add(16 * j), first[j]);
            _mm256_storeu_ps(dst.add(16 * j + 8), second[j]);
        }
    }
}

/// The chain pass of local → model, in place: `out[i] = parent · out[i]` for `i` in order,
/// where the parent is `out[parents[i]]` (already final: parents precede children) or `root`
/// for [`crate::NO_PARENT`]. Two columns per 256-bit register, in glam's operation order for
/// `Affine3A * Affine3A` (`(x·r.x + y·r.y) + z·r.z` per column, the parent's translation added
/// last), so every lane has the same bits as glam's product.
///
/// Panics when `out` is longer than the skeleton.
#[inline(always)]
pub(super) fn chain(cpu: Avx2Fma, skeleton: &Skeleton, root: &Affine3A, out: &mut [Affine3A]) {
    let parents = skeleton.parents();
    assert!(parents.len() >= out.len());
    // SAFETY: `cpu` is an `Avx2Fma` token, which only detection of AVX2 and FMA creates;
    // `parents` covers `out` (asserted) and every parent precedes its child (`Skeleton`
    // validation, the only way to make one).
    unsafe { chain_raw(cpu, parents, root, out) }
}

/// [`chain`] over a raw parent array.
///
/// # Safety
/// `parents.len() >= out.len()` and every parent index is below its child's (the token proves
/// AVX2 and FMA).
#[target_feature(enable = "avx2,fma")]
unsafe fn chain_raw(_cpu: Avx2Fma, parents: &[u16], root: &Affine3A, out: &mut [Affine3A]) {
    let n = out.len();
    debug_assert!(parents.len() >= n);
    let base = out.as_mut_ptr() as *mut f32;
    let root = root as *const Affine3A as *const f32;
    for i in 0..n {
        // SAFETY: i < n; parents[i] < i (caller), so both records lie inside `out`; 16 floats
        // per Affine3A (three axes, then the translation).
        unsafe {
            let p = match *parents.get_unchecked(i) {
                crate::NO_PARENT => root,
                q => base.add(16 * q as usize) as *const f32,
            };
            let c = base.add(16 * i);
            let p0 = _mm256_broadcast_ps(&*(p as *const __m128));
            let p1 = _mm256_broadcast_ps(&*(p.add(4) as *const __m128));
            let p2 = _mm256_broadcast_ps(&*(p.add(8) as *const __m128));
            let pt = _mm256_broadcast_ps(&*(p.add(12) as *const __m128));
            let mul = |r: __m256| {
                let x = _mm256_mul_ps(p0, _mm256_shuffle_ps::<0x00>(r, r));
                let y = _mm256_mul_ps(p1, _mm256_shuffle_ps::<0x55>(r, r));
                let z = _mm256_mul_ps(p2, _mm256_shuffle_ps::<0xAA>(r, r));
                _mm256_add_ps(_mm256_add_ps(x, y), z)
            };
            let m01 = mul(_mm256_loadu_ps(c));
            let m23 = mul(_mm256_loadu_ps(c.add(8)));
            // Upper half (the translation) plus the parent's translation; lower half (the
            // z axis) as it is.
            let m23 = _mm256_blend_ps::<0xF0>(m23, _mm256_add_ps(m23, pt));
            _mm256_storeu_ps(c, m01);
            _mm256_storeu_ps(c.add(8), m23);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Same bits as glam for every matrix entry, on rotations, non-unit and negative scales.
    #[test]
    fn block_matches_glam() {
        let Some(cpu) = Avx2Fma::detect() else {
            return;
        };
        let n = 19;
        let t: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(i as f32 * 0.3 - 1.0, 0.7 * i as f32, -2.5))
            .collect();
        let r: Vec<Quat> = (0..n)
            .map(|i| Quat::from_euler(glam::EulerRot::YXZ, i as f32 * 0.9, 1.3 - i as f32, 0.2))
            .collect();
        let s: Vec<Vec3> = (0..n)
            .map(|i| {
                Vec3::new(
                    1.0 + 0.1 * i as f32,
                    if i % 3 == 0 { -1.0 } else { 1.0 },
                    0.5,
                )
            })
            .collect();
        let mut out = vec![Affine3A::IDENTITY; n];
        for start in [0, 8, 11] {
            // SAFETY: `cpu` proves AVX2 and FMA; start + 8 <= 19.
            unsafe { local_block(cpu, &t, &r, &s, &mut out, start) };
            for i in start..start + W {
                let want = Affine3A::from_scale_rotation_translation(s[i], r[i], t[i]);
                let bits = |m: &Affine3A| m.to_cols_array().map(f32::to_bits);
                assert_eq!(bits(&out[i]), bits(&want), "joint {i}");
            }
        }
    }

    /// The chain pass gives glam's products bit for bit, roots included.
    #[test]
    fn chain_matches_glam() {
        let Some(cpu) = Avx2Fma::detect() else {
            return;
        };
        let n = 13;
        let parents: Vec<u16> = (0..n as u16)
            .map(|i| match i {
                0 | 5 => crate::NO_PARENT,
                _ => (i - 1) / 2,
            })
            .collect();
        let local: Vec<Affine3A> = (0..n)
            .map(|i| {
                let f = i as f32;
                Affine3A::from_scale_rotation_translation(
                    Vec3::new(1.0 + 0.2 * f, if i % 4 == 1 { -0.7 } else { 1.1 }, 0.9),
                    Quat::from_euler(glam::EulerRot::XZY, 0.4 * f, -1.1 + f, 2.0 * f.sin()),
                    Vec3::new(f - 3.0, 0.25 * f, -1.5 * f.cos()),
                )
            })
            .collect();
        let root = Affine3A::from_scale_rotation_translation(
            Vec3::splat(1.7),
            Quat::from_rotation_z(0.6),
            Vec3::new(3.0, -2.0, 0.5),
        );
        let mut want = local.clone();
        for i in 0..n {
            let p = parents[i];
            want[i] = if p == crate::NO_PARENT {
                root
            } else {
                want[p as usize]
            } * local[i];
        }
        let mut got = local.clone();
        // SAFETY: `cpu` proves AVX2 and FMA; parents precede children.
        unsafe { chain_raw(cpu, &parents, &root, &mut got) };
        let bits = |m: &Affine3A| m.to_cols_array().map(f32::to_bits);
        for i in 0..n {
            assert_eq!(bits(&got[i]), bits(&want[i]), "joint {i}");
        }
    }
}
