//! Mean value coordinates.
//!
//! - [`mvc2`]: Floater (2003) for a closed 2D polygon, `w_i ∝ (tan(α_{i−1}/2) + tan(α_i/2)) / r_i`,
//!   with `tan(α/2) = det / (r r' + D) = (r r' − D) / det` (`D = s_i·s_{i+1}`; the form without
//!   cancellation is picked by the sign of `D`, no trigonometry). A point
//!   on a vertex gets that vertex's unit coordinate; a point on an edge gets the edge's linear
//!   interpolation. Valid inside and outside the polygon (outside, weights can be negative);
//!   reproduces linear functions.
//! - [`mvc3`]: Ju, Schaefer & Warren (2005) for a closed triangle cage, the closed form per
//!   triangle with the paper's robust branches: a point on a vertex gets that vertex; a point
//!   on a triangle (`π − h < ε`) gets the triangle's barycentric coordinates; a triangle whose
//!   plane contains the point (outside the triangle, `|s_i| ≤ ε`) is skipped. All in `f64`.
//!   Valid inside and outside a closed, consistently oriented cage (the orientation sign cancels
//!   in the normalisation); reproduces linear functions.

use glam::{DVec2, DVec3};

/// Relative tolerance for the on-vertex / on-edge / on-face cases.
pub const MVC_EPS: f64 = 1e-10;

/// 2D mean value coordinates of `x` with respect to the closed polygon `poly` (implicitly closed,
/// no repeated last vertex). Writes `poly.len()` weights to `out`; they sum to 1.
///
/// # Panics
/// Never for finite input; `out` must have `poly.len()` entries (checked by the caller —
/// `debug_assert` only).
pub fn mvc2(poly: &[DVec2], x: DVec2, out: &mut [f64]) {
    let n = poly.len();
    debug_assert_eq!(out.len(), n);
    out.iter_mut().for_each(|w| *w = 0.0);
    if n == 0 {
        return;
    }
    let scale = poly
        .iter()
        .map(|p| (*p - x).length())
        .fold(0.0f64, f64::max)
        .max(f64::MIN_POSITIVE);
    let eps = MVC_EPS * scale;
    // On a vertex.
    for (i, p) in poly.iter().enumerate() {
        if (*p - x).length() <= eps {
            out[i] = 1.0;
            return;
        }
    }
    // On an edge.
    for i in 0..n {
        let j = (i + 1) % n;
        let (si, sj) = (poly[i] - x, poly[j] - x);
        let (ri, rj) = (si.length(), sj.length());
        let area = si.perp_dot(sj);
        if area.abs() <= eps * (ri + rj) && si.dot(sj) < 0.0 {
            out[i] = rj / (ri + rj);
            out[j] = ri / (ri + rj);
            return;
        }
    }
    let mut sum = 0.0;
    // tan(α/2) = det / (r r' + D) = (r r' − D) / det; the first form is exact near α = 0
    // (x on an edge's extension), the second near α = ±π (x next to an edge).
    let tan_half = |i: usize| -> f64 {
        let j = (i + 1) % n;
        let (si, sj) = (poly[i] - x, poly[j] - x);
        let (rr, d, det) = (si.length() * sj.length(), si.dot(sj), si.perp_dot(sj));
        if d >= 0.0 {
            det / (rr + d)
        } else {
            (rr - d) / det
        }
    };
    let mut prev = tan_half(n - 1);
    for (i, w) in out.iter_mut().enumerate() {
        let cur = tan_half(i);
        *w = (prev + cur) / (poly[i] - x).length();
        sum += *w;
        prev = cur;
    }
    if sum.abs() > f64::MIN_POSITIVE {
        out.iter_mut().for_each(|w| *w /= sum);
    }
}

/// 3D mean value coordinates of `x` with respect to the closed triangle cage
/// (`vertices`, `triangles`, indices validated by the caller). Writes `vertices.len()` weights to
/// `out` (they sum to 1); `scratch` must have room for `vertices.len()` distances and unit
/// vectors (`d`, `u`), so the call allocates nothing.
pub fn mvc3(
    vertices: &[DVec3],
    triangles: &[[u32; 3]],
    x: DVec3,
    out: &mut [f64],
    scratch_d: &mut [f64],
    scratch_u: &mut [DVec3],
) {
    let n = vertices.len();
    out.iter_mut().for_each(|w| *w = 0.0);
    let mut scale = 0.0f64;
    for j in 0..n {
        let v = vertices[j] - x;
        let d = v.length();
        scratch_d[j] = d;
        scale = scale.max(d);
    }
    let eps_d = MVC_EPS * scale.max(f64::MIN_POSITIVE);
    for j in 0..n {
        if scratch_d[j] <= eps_d {
            out[j] = 1.0;
            return;
        }
        scratch_u[j] = (vertices[j] - x) / scratch_d[j];
    }
    let eps = 1e-9;
    let mut total = 0.0;
    for t in triangles {
        let idx = t.map(|v| v as usize);
        let u = idx.map(|v| scratch_u[v]);
        let d = idx.map(|v| scratch_d[v]);
        // Angle between the unit vectors by atan2(|a × b|, a · b): well conditioned near 0 and
        // π, unlike the paper's 2 asin(l / 2) (which loses half the digits near π, i.e. right
        // next to an edge).
        let mut theta = [0.0; 3];
        for i in 0..3 {
            let (a, b) = (u[(i + 1) % 3], u[(i + 2) % 3]);
            theta[i] = a.cross(b).length().atan2(a.dot(b));
        }
        let h = 0.5 * (theta[0] + theta[1] + theta[2]);
        if std::f64::consts::PI - h < eps {
            // x lies on this triangle: barycentric coordinates (signed sub-triangle areas,
            // so a point a hair outside across an edge is still reproduced exactly).
            out.iter_mut().for_each(|w| *w = 0.0);
            let p = idx.map(|v| vertices[v]);
            let nrm = (p[1] - p[0]).cross(p[2] - p[0]);
            let nn = nrm.length_squared();
            if nn > 0.0 {
                for i in 0..3 {
                    let (a, b) = (p[(i + 1) % 3] - x, p[(i + 2) % 3] - x);
                    out[idx[i]] += a.cross(b).dot(nrm) / nn;
                }
            }
            // Repeated indices (degenerate triangle) could make this not sum to 1; renormalise.
            let tot: f64 = out.iter().sum();
            if tot.abs() > 0.0 {
                out.iter_mut().for_each(|w| *w /= tot);
            }
            return;
        }
        let sign = u[0].dot(u[1].cross(u[2])).signum();
        let mut c = [0.0; 3];
        let mut s = [0.0; 3];
        let mut skip = false;
        for i in 0..3 {
            let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
            c[i] =
                (2.0 * h.sin() * (h - theta[i]).sin()) / (theta[i1].sin() * theta[i2].sin()) - 1.0;
            c[i] = c[i].clamp(-1.0, 1.0);
            s[i] = sign * (1.0 - c[i] * c[i]).max(0.0).sqrt();
            if s[i].abs() <= eps || !c[i].is_finite() {
                skip = true;
            }
        }
        if skip {
            continue;
        }
        for i in 0..3 {
            let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
            let w = (theta[i] - c[i1] * theta[i2] - c[i2] * theta[i1])
                / (d[i] * theta[i1].sin() * s[i2]);
            out[idx[i]] += w;
            total += w;
        }
    }
    if total.abs() > f64::MIN_POSITIVE {
        out.iter_mut().for_each(|w| *w /= total);
    }
}
