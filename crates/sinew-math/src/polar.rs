//! Polar decomposition `M = R · S` of a 3×3 matrix into a rotation `R` (det +1) and a symmetric
//! stretch `S`, used to split skinning matrices with scale or shear into a rigid part (for dual
//! quaternion skinning) and a stretch (blended linearly, Kavan 2008 two-phase skinning).

use glam::{DMat3, DVec3, Mat3, Quat};

/// Decomposes `m = R · S` with `R` a rotation (det +1) and `S` symmetric.
///
/// Computed in f64 from the eigen-decomposition `MᵀM = V Λ Vᵀ` (cyclic Jacobi):
/// `M = U Σ Vᵀ`, `R = U Vᵀ`, `S = V Σ Vᵀ`. When `det M < 0` (a mirror) the axis with the
/// smallest singular value is flipped, so `R` stays a proper rotation (the nearest one) and `S`
/// carries the reflection. Singular matrices (zero scale along some axes) are handled by
/// completing `U` to an orthonormal frame, so the result is always finite for finite input;
/// non-finite input gives `(identity, m)`.
#[allow(clippy::needless_range_loop)] // columns i of U, V and Σ are paired by index
pub fn polar_decompose(m: Mat3) -> (Quat, Mat3) {
    if !m.is_finite() {
        return (Quat::IDENTITY, m);
    }
    let md = m.as_dmat3();
    let (v, lambda) = jacobi_eigen(md.transpose() * md);
    let sigma = lambda.map(|l| l.max(0.0).sqrt());
    let scale = sigma[0].max(sigma[1]).max(sigma[2]).max(1e-300);
    let eps = scale * 1e-9;

    // U columns: M v_i / σ_i for non-degenerate σ_i; degenerate ones completed by cross products.
    let mut u = [DVec3::ZERO; 3];
    let mut ok = [false; 3];
    for i in 0..3 {
        if sigma[i] > eps {
            u[i] = (md * v.col(i)) / sigma[i];
            ok[i] = true;
        }
    }
    complete_frame(&mut u, &ok, &v);
    let mut sig = sigma;
    let mut um = DMat3::from_cols(u[0], u[1], u[2]);
    let mut r = um * v.transpose();
    if r.determinant() < 0.0 {
        // Flip the axis of smallest stretch (closest proper rotation).
        let k = (0..3)
            .min_by(|&a, &b| sigma[a].total_cmp(&sigma[b]))
            .unwrap_or(2);
        u[k] = -u[k];
        sig[k] = -sig[k];
        um = DMat3::from_cols(u[0], u[1], u[2]);
        r = um * v.transpose();
    }
    let s = v * DMat3::from_diagonal(DVec3::from(sig)) * v.transpose();
    // Symmetrise exactly against rounding.
    let s = (s + s.transpose()) * 0.5;
    let q = Quat::from_mat3(&r.as_mat3()).normalize();
    (q, s.as_mat3())
}

/// Fills the columns not marked `ok` so that `u` becomes an orthonormal frame.
fn complete_frame(u: &mut [DVec3; 3], ok: &[bool; 3], v: &DMat3) {
    let good: Vec<usize> = (0..3).filter(|&i| ok[i]).collect();
    match good.len() {
        3 => {
            // Re-orthonormalise (Gram-Schmidt) for numerical hygiene.
            u[0] = u[0].normalize();
            u[1] = (u[1] - u[0] * u[0].dot(u[1])).normalize();
            let c = u[0].cross(u[1]);
            u[2] = if c.dot(u[2]) < 0.0 { -c } else { c };
        }
        2 => {
            let (a, b) = (good[0], good[1]);
            let missing = 3 - a - b;
            u[a] = u[a].normalize();
            u[b] = (u[b] - u[a] * u[a].dot(u[b])).normalize();
            u[missing] = u[a].cross(u[b]);
        }
        1 => {
            let a = good[0];
            u[a] = u[a].normalize();
            let o = u[a].any_orthonormal_vector();
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            u[b] = o;
            u[c] = u[a].cross(o);
        }
        _ => {
            // M = 0: any rotation works; choose U = V so that R = I.
            *u = [v.x_axis, v.y_axis, v.z_axis];
        }
    }
}

/// Cyclic Jacobi eigen-decomposition of a symmetric 3×3: returns (eigenvectors as columns,
/// eigenvalues).
#[allow(clippy::needless_range_loop)] // index form mirrors the textbook Jacobi rotation
fn jacobi_eigen(a: DMat3) -> (DMat3, [f64; 3]) {
    let mut a = a.to_cols_array_2d(); // a[col][row]; symmetric so indexing order does not matter
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0f64]];
    for _sweep in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off <= diag * 1e-30 || off == 0.0 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A <- Jᵀ A J with J the rotation in the (p, q) plane.
            for k in 0..3 {
                let akp = a[k][p];
                let akq = a[k][q];
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let apk = a[p][k];
                let aqk = a[q][k];
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // v[row][col]: column i is the eigenvector i.
    let vm = DMat3::from_cols(
        DVec3::new(v[0][0], v[1][0], v[2][0]),
        DVec3::new(v[0][1], v[1][1], v[2][1]),
        DVec3::new(v[0][2], v[1][2], v[2][2]),
    );
    (vm, [a[0][0], a[1][1], a[2][2]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn check(m: Mat3) {
        let (r, s) = polar_decompose(m);
        let rm = Mat3::from_quat(r);
        assert!(
            (rm * s).abs_diff_eq(
                m,
                1e-5 * (1.0
                    + m.to_cols_array()
                        .iter()
                        .map(|x| x.abs())
                        .fold(0.0, f32::max))
            ),
            "{m:?} -> {rm:?} {s:?}"
        );
        assert!(s.abs_diff_eq(s.transpose(), 1e-6));
        assert!((rm.determinant() - 1.0).abs() < 1e-5);
    }

    #[test]
    fn pure_rotation_has_identity_stretch() {
        let q = Quat::from_euler(glam::EulerRot::ZXY, 0.4, 1.3, -2.2);
        let (r, s) = polar_decompose(Mat3::from_quat(q));
        assert!(r.dot(q).abs() > 1.0 - 1e-6);
        assert!(s.abs_diff_eq(Mat3::IDENTITY, 1e-5));
    }

    #[test]
    fn rotation_times_scale() {
        let q = Quat::from_rotation_y(0.7);
        let sc = Mat3::from_diagonal(Vec3::new(2.0, 0.5, 1.5));
        let (r, s) = polar_decompose(Mat3::from_quat(q) * sc);
        assert!(r.dot(q).abs() > 1.0 - 1e-6);
        assert!(s.abs_diff_eq(sc, 1e-5));
    }

    #[test]
    fn shear_mirror_and_singular() {
        check(Mat3::from_cols(
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.8, 1.0, 0.0),
            Vec3::new(0.0, 0.3, 1.0),
        ));
        check(Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0)));
        check(
            Mat3::from_quat(Quat::from_rotation_x(0.5))
                * Mat3::from_diagonal(Vec3::new(1.0, 0.0, 2.0)),
        );
        check(
            Mat3::from_quat(Quat::from_rotation_z(0.5))
                * Mat3::from_diagonal(Vec3::new(0.0, 0.0, 2.0)),
        );
        check(Mat3::ZERO);
    }
}
