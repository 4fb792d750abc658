//! Basis functions of the lattice: the binding rule for one point, Bernstein and cubic
//! B-spline weights with their derivatives, and the separable sums over control points.

use glam::{Vec3, Vec3A};

use super::{INSIDE_TOLERANCE, Lattice, LatticeBasis};

/// Separable 4-wide stencil of one vertex: per axis the 4 (clamped) control point indices,
/// already multiplied by the axis stride, their basis weights and the weights' derivatives with
/// respect to the box coordinate along that axis.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Stencil4 {
    pub(super) idx: [[u32; 4]; 3],
    pub(super) w: [[f32; 4]; 3],
    pub(super) dw: [[f32; 4]; 3],
}

/// Box coordinates clamped into the unit cube, or `None` when outside beyond the tolerance.
#[inline]
pub(super) fn inside(s: Vec3) -> Option<Vec3> {
    let t = INSIDE_TOLERANCE;
    if s.cmpge(Vec3::splat(-t)).all() && s.cmple(Vec3::splat(1.0 + t)).all() {
        Some(s.clamp(Vec3::ZERO, Vec3::ONE))
    } else {
        None
    }
}

/// Bernstein polynomial `B_i^n(s) = C(n, i) s^i (1 − s)^(n − i)` (0 when `i > n`).
pub(super) fn bernstein(n: usize, i: usize, s: f64) -> f64 {
    if i > n {
        return 0.0;
    }
    let mut c = 1.0f64;
    for r in 0..i {
        c = c * (n - r) as f64 / (r + 1) as f64;
    }
    c * s.powi(i as i32) * (1.0 - s).powi((n - i) as i32)
}

/// Derivative `d/ds B_i^n(s) = n (B_{i−1}^{n−1}(s) − B_i^{n−1}(s))`.
pub(super) fn bernstein_deriv(n: usize, i: usize, s: f64) -> f64 {
    let lower = if i == 0 {
        0.0
    } else {
        bernstein(n - 1, i - 1, s)
    };
    n as f64 * (lower - bernstein(n - 1, i, s))
}

/// Uniform cubic B-spline weights and their derivatives at `t ∈ [0, 1]`.
fn bspline_weights(t: f32) -> ([f32; 4], [f32; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    let it = 1.0 - t;
    let w = [
        it * it * it / 6.0,
        (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
        (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
        t3 / 6.0,
    ];
    let dw = [
        -0.5 * it * it,
        1.5 * t2 - 2.0 * t,
        -1.5 * t2 + t + 0.5,
        0.5 * t2,
    ];
    (w, dw)
}

/// Cubic Bernstein weights `(1−s)³, 3s(1−s)², 3s²(1−s), s³` and their derivatives.
fn bernstein3_weights(s: f32) -> ([f32; 4], [f32; 4]) {
    let r = 1.0 - s;
    let (r2, s2) = (r * r, s * s);
    let w = [r2 * r, 3.0 * s * r2, 3.0 * s2 * r, s2 * s];
    let (sr6, r23, s23) = (6.0 * (s * r), 3.0 * r2, 3.0 * s2);
    (w, [-r23, r23 - sr6, sr6 - s23, s23])
}

/// The 4-wide stencil of box coordinates `s`, or `None` when outside the box.
pub(super) fn stencil4(lattice: &Lattice, s: Vec3) -> Option<Stencil4> {
    let s = inside(s)?;
    let res = lattice.resolution;
    let strides = [1, res[0], res[0] * res[1]];
    let mut st = Stencil4::default();
    for axis in 0..3 {
        let n = res[axis];
        let sa = s[axis];
        match lattice.basis {
            LatticeBasis::BSpline => {
                let (cell, u) = bspline_cell(sa, n);
                let t = u - cell as f32;
                let (w, dw) = bspline_weights(t);
                let scale = (n - 1) as f32;
                for c in 0..4 {
                    let raw = (cell + c).saturating_sub(1).min(n - 1);
                    st.idx[axis][c] = (raw * strides[axis]) as u32;
                    st.w[axis][c] = w[c];
                    st.dw[axis][c] = dw[c] * scale;
                }
            }
            LatticeBasis::Bernstein => {
                let (w, dw) = bernstein3_weights(sa);
                for c in 0..4 {
                    st.idx[axis][c] = (c * strides[axis]) as u32;
                    st.w[axis][c] = w[c];
                    st.dw[axis][c] = dw[c];
                }
            }
        }
    }
    Some(st)
}

/// B-spline cell along an axis with `n` control points, and the box coordinate scaled to it.
#[inline(always)]
pub(super) fn bspline_cell(sa: f32, n: usize) -> (usize, f32) {
    let u = sa * (n - 1) as f32;
    let cell = (u.floor() as usize).min(n - 2);
    (cell, u)
}

/// Sparse separable sum for a 4-wide stencil: displacement and its derivatives with respect to
/// the three box coordinates.
#[inline(always)]
pub(super) fn eval4(d: &[Vec3A], st: &Stencil4) -> (Vec3A, Vec3A, Vec3A, Vec3A) {
    let [ix, iy, iz] = st.idx;
    let [wx, wy, wz] = st.w;
    let [dx, dy, dz] = st.dw;
    let mut p = Vec3A::ZERO;
    let mut gx = Vec3A::ZERO;
    let mut gy = Vec3A::ZERO;
    let mut gz = Vec3A::ZERO;
    for a in 0..4 {
        let mut f = Vec3A::ZERO;
        let mut fy = Vec3A::ZERO;
        let mut fz = Vec3A::ZERO;
        for b in 0..4 {
            let base = (ix[a] + iy[b]) as usize;
            let d0 = d[base + iz[0] as usize];
            let d1 = d[base + iz[1] as usize];
            let d2 = d[base + iz[2] as usize];
            let d3 = d[base + iz[3] as usize];
            let e = d0 * wz[0] + d1 * wz[1] + d2 * wz[2] + d3 * wz[3];
            let ez = d0 * dz[0] + d1 * dz[1] + d2 * dz[2] + d3 * dz[3];
            f += e * wy[b];
            fy += e * dy[b];
            fz += ez * wy[b];
        }
        p += f * wx[a];
        gx += f * dx[a];
        gy += fy * wx[a];
        gz += fz * wx[a];
    }
    (p, gx, gy, gz)
}

/// Sparse separable sum over full Bernstein rows (any resolution).
pub(super) fn eval_general(
    d: &[Vec3A],
    res: [usize; 3],
    data: &[f32],
) -> (Vec3A, Vec3A, Vec3A, Vec3A) {
    let [l, m, n] = res;
    let half = l + m + n;
    let (wx, rest) = data[..half].split_at(l);
    let (wy, wz) = rest.split_at(m);
    let (dx, rest) = data[half..].split_at(l);
    let (dy, dz) = rest.split_at(m);
    let mut p = Vec3A::ZERO;
    let mut gx = Vec3A::ZERO;
    let mut gy = Vec3A::ZERO;
    let mut gz = Vec3A::ZERO;
    for a in 0..l {
        let mut f = Vec3A::ZERO;
        let mut fy = Vec3A::ZERO;
        let mut fz = Vec3A::ZERO;
        for b in 0..m {
            let mut e = Vec3A::ZERO;
            let mut ez = Vec3A::ZERO;
            for c in 0..n {
                let v = d[a + l * (b + m * c)];
                e += v * wz[c];
                ez += v * dz[c];
            }
            f += e * wy[b];
            fy += e * dy[b];
            fz += ez * wy[b];
        }
        p += f * wx[a];
        gx += f * dx[a];
        gy += fy * wx[a];
        gz += fz * wx[a];
    }
    (p, gx, gy, gz)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bspline_weights_partition_of_unity_and_derivative_sum_zero() {
        for t in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let (w, dw) = bspline_weights(t);
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            assert!(dw.iter().sum::<f32>().abs() < 1e-6);
        }
        // Hand values at t = 0: 1/6, 4/6, 1/6, 0.
        let (w, _) = bspline_weights(0.0);
        assert!((w[0] - 1.0 / 6.0).abs() < 1e-7 && (w[1] - 4.0 / 6.0).abs() < 1e-7);
    }

    #[test]
    fn bernstein_hand_values() {
        assert!((bernstein(3, 1, 0.5) - 0.375).abs() < 1e-12);
        assert!((bernstein_deriv(2, 0, 0.25) - (-1.5)).abs() < 1e-12);
    }
}
