//! Portable scalar skinning, one vertex at a time (plain multiply/add, no FMA): the fallback
//! on CPUs without AVX2+FMA and the path for two-phase DQS (palettes with stretch).

use glam::{Mat3, Vec3, Vec4};
use sinew_math::SkinPalette;

use super::SkinMethod;
use super::range::{Parts, Range};

/// Smallest squared length that is normalised; shorter vectors come out as zero.
pub(crate) const TINY: f32 = 1e-30;

/// `1 / sqrt(max(|v|², TINY))`: what [`normalize_or_zero`] scales by.
#[inline]
fn inv_len(v: Vec3) -> f32 {
    let l2 = v.x * v.x + v.y * v.y + v.z * v.z;
    1.0 / l2.max(TINY).sqrt()
}

#[inline]
fn normalize_or_zero(v: Vec3) -> Vec3 {
    v * inv_len(v)
}

/// Cofactor-based inverse-transpose direction: `n ↦ det(M)·M⁻ᵀ n` with the sign of det removed.
#[inline]
fn cofactor_apply(c0: Vec3, c1: Vec3, c2: Vec3, n: Vec3) -> Vec3 {
    let k0 = c1.cross(c2);
    let k1 = c2.cross(c0);
    let k2 = c0.cross(c1);
    let det = c0.dot(k0);
    let v = k0 * n.x + k1 * n.y + k2 * n.z;
    if det < 0.0 { -v } else { v }
}

/// Runs the range's method over it (the scalar loops index with bounds checks; the range's
/// validation is what the SIMD kernels need).
pub(crate) fn run(r: Range) {
    assert!(!r.rows(), "skin: the scalar kernel given a SIMD range");
    let r = r.into_parts();
    let (method, palette) = (r.method, r.palette);
    match method {
        SkinMethod::Lbs => lbs(palette, r),
        SkinMethod::Dqs if palette.has_stretch => dqs_stretch(palette, r),
        SkinMethod::Dqs => dqs(palette, r),
        SkinMethod::Cor => cor(palette, r),
    }
}

fn lbs(palette: &SkinPalette, r: Parts) {
    let k = r.k;
    let mats = &palette.matrices;
    let n = r.pos_in.len();
    let mut nrm_out = r.nrm_out;
    let mut tan_out = r.tan_out;
    for v in 0..n {
        let js = &r.joints[v * k..(v + 1) * k];
        let ws = &r.weights[v * k..(v + 1) * k];
        let (mut c0, mut c1, mut c2, mut c3) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
        for (&j, &w) in js.iter().zip(ws) {
            let m = &mats[usize::from(j)];
            c0 += Vec3::from(m.matrix3.x_axis) * w;
            c1 += Vec3::from(m.matrix3.y_axis) * w;
            c2 += Vec3::from(m.matrix3.z_axis) * w;
            c3 += Vec3::from(m.translation) * w;
        }
        let p = r.pos_in[v];
        r.pos_out[v] = c3 + c0 * p.x + c1 * p.y + c2 * p.z;
        if let (Some(ni), Some(no)) = (r.nrm_in, nrm_out.as_deref_mut()) {
            no[v] = normalize_or_zero(cofactor_apply(c0, c1, c2, ni[v]));
        }
        if let (Some(ti), Some(to)) = (r.tan_in, tan_out.as_deref_mut()) {
            let t = ti[v];
            let d = normalize_or_zero(c0 * t.x + c1 * t.y + c2 * t.z);
            to[v] = d.extend(t.w);
        }
    }
}

/// Blends the joints' rotation quaternions (the real parts of their dual quaternions),
/// sign-aligned to slot 0 like [`blend_dq`]; unnormalised.
#[inline]
fn blend_rotation(palette: &SkinPalette, js: &[u16], ws: &[f32]) -> Vec4 {
    let dqs = &palette.dual_quats;
    let pivot = Vec4::from(dqs[usize::from(js[0])].real);
    let mut br = Vec4::ZERO;
    for (&j, &w) in js.iter().zip(ws) {
        let real = Vec4::from(dqs[usize::from(j)].real);
        let d = real.x * pivot.x + real.y * pivot.y + real.z * pivot.z + real.w * pivot.w;
        br += real * if d < 0.0 { -w } else { w };
    }
    br
}

/// The blended matrix's columns `(c0, c1, c2, c3)`: `Σ w_j M_j`.
#[inline]
fn blend_matrix(palette: &SkinPalette, js: &[u16], ws: &[f32]) -> [Vec3; 4] {
    let mut c = [Vec3::ZERO; 4];
    for (&j, &w) in js.iter().zip(ws) {
        let m = &palette.matrices[usize::from(j)];
        c[0] += Vec3::from(m.matrix3.x_axis) * w;
        c[1] += Vec3::from(m.matrix3.y_axis) * w;
        c[2] += Vec3::from(m.matrix3.z_axis) * w;
        c[3] += Vec3::from(m.translation) * w;
    }
    c
}

/// Centre-of-rotation skinning: `v' = R S (v − c) + Σ w_j M_j c` with `R` the blended
/// rotation and `S` the blended stretch (identity for rigid palettes); normals and tangents
/// by `S` (normals by its inverse-transpose) then `R`.
fn cor(palette: &SkinPalette, r: Parts) {
    let k = r.k;
    let n = r.pos_in.len();
    let stretch = palette.has_stretch;
    let mut nrm_out = r.nrm_out;
    let mut tan_out = r.tan_out;
    for v in 0..n {
        let js = &r.joints[v * k..(v + 1) * k];
        let ws = &r.weights[v * k..(v + 1) * k];
        let [c0, c1, c2, c3] = blend_matrix(palette, js, ws);
        let br = blend_rotation(palette, js, ws);
        let (b0, a0, _, _, s) = dq_parts(br, Vec4::ZERO);
        let c = r.centres[v];
        let lc = c3 + c0 * c.x + c1 * c.y + c2 * c.z;
        let mut sb = Mat3::IDENTITY;
        if stretch {
            sb = Mat3::ZERO;
            for (&j, &w) in js.iter().zip(ws) {
                let m = &palette.stretch[usize::from(j)];
                sb.x_axis += m.x_axis * w;
                sb.y_axis += m.y_axis * w;
                sb.z_axis += m.z_axis * w;
            }
        }
        let d = r.pos_in[v] - c;
        let d = if stretch {
            sb.x_axis * d.x + sb.y_axis * d.y + sb.z_axis * d.z
        } else {
            d
        };
        r.pos_out[v] = dq_vector(b0, a0, s, d) + lc;
        if let (Some(ni), Some(no)) = (r.nrm_in, nrm_out.as_deref_mut()) {
            let ns = if stretch {
                cofactor_apply(sb.x_axis, sb.y_axis, sb.z_axis, ni[v])
            } else {
                ni[v]
            };
            no[v] = dq_vector(b0, a0, s, ns) * inv_len(ns);
        }
        if let (Some(ti), Some(to)) = (r.tan_in, tan_out.as_deref_mut()) {
            let t = ti[v];
            let d = t.truncate();
            let d = if stretch {
                sb.x_axis * d.x + sb.y_axis * d.y + sb.z_axis * d.z
            } else {
                d
            };
            to[v] = (dq_vector(b0, a0, s, d) * inv_len(d)).extend(t.w);
        }
    }
}

/// Blends the joints' dual quaternions, sign-aligned to slot 0 (the pivot: influences are
/// sorted heaviest first at bind time). Returns (real, dual) unnormalised.
#[inline]
fn blend_dq(palette: &SkinPalette, js: &[u16], ws: &[f32]) -> (Vec4, Vec4) {
    let dqs = &palette.dual_quats;
    let pivot = Vec4::from(dqs[usize::from(js[0])].real);
    let mut br = Vec4::ZERO;
    let mut bd = Vec4::ZERO;
    for (&j, &w) in js.iter().zip(ws) {
        let dq = &dqs[usize::from(j)];
        let real = Vec4::from(dq.real);
        let d = real.x * pivot.x + real.y * pivot.y + real.z * pivot.z + real.w * pivot.w;
        let w = if d < 0.0 { -w } else { w };
        br += real * w;
        bd += Vec4::from(dq.dual) * w;
    }
    (br, bd)
}

/// Splits a blended (unnormalised) dual quaternion into `(b0v, b0w, bev, bew, s = 2/|b0|²)`,
/// the ingredients of Kavan's formulas with the normalisation folded into `s`.
#[inline]
fn dq_parts(br: Vec4, bd: Vec4) -> (Vec3, f32, Vec3, f32, f32) {
    let l2 = br.x * br.x + br.y * br.y + br.z * br.z + br.w * br.w;
    let s = 2.0 / l2.max(TINY);
    (br.truncate(), br.w, bd.truncate(), bd.w, s)
}

#[inline]
fn dq_point(b0: Vec3, a0: f32, be: Vec3, ae: f32, s: f32, p: Vec3) -> Vec3 {
    let rot = b0.cross(b0.cross(p) + p * a0);
    let tr = be * a0 - b0 * ae + b0.cross(be);
    p + (rot + tr) * s
}

/// `v` rotated by the blended rotation (`s = 2/|b|²` folds in the normalisation). A rotation
/// keeps length, so DQS normals and tangents are divided by their rest length ([`inv_len`],
/// independent of the blend) instead of renormalised afterwards: unit to rounding, and the
/// division no longer waits at the end of the blend's dependency chain.
#[inline]
fn dq_vector(b0: Vec3, a0: f32, s: f32, v: Vec3) -> Vec3 {
    v + b0.cross(b0.cross(v) + v * a0) * s
}

fn dqs(palette: &SkinPalette, r: Parts) {
    let k = r.k;
    let n = r.pos_in.len();
    let mut nrm_out = r.nrm_out;
    let mut tan_out = r.tan_out;
    for v in 0..n {
        let js = &r.joints[v * k..(v + 1) * k];
        let ws = &r.weights[v * k..(v + 1) * k];
        let (br, bd) = blend_dq(palette, js, ws);
        let (b0, a0, be, ae, s) = dq_parts(br, bd);
        r.pos_out[v] = dq_point(b0, a0, be, ae, s, r.pos_in[v]);
        if let (Some(ni), Some(no)) = (r.nrm_in, nrm_out.as_deref_mut()) {
            no[v] = dq_vector(b0, a0, s, ni[v]) * inv_len(ni[v]);
        }
        if let (Some(ti), Some(to)) = (r.tan_in, tan_out.as_deref_mut()) {
            let t = ti[v];
            let d = t.truncate();
            to[v] = (dq_vector(b0, a0, s, d) * inv_len(d)).extend(t.w);
        }
    }
}

/// Two-phase DQS: blend `S_j` linearly on the rest vertex, then DQS with `(R_j, t_j)`.
fn dqs_stretch(palette: &SkinPalette, r: Parts) {
    let k = r.k;
    let n = r.pos_in.len();
    let mut nrm_out = r.nrm_out;
    let mut tan_out = r.tan_out;
    for v in 0..n {
        let js = &r.joints[v * k..(v + 1) * k];
        let ws = &r.weights[v * k..(v + 1) * k];
        let mut sb = Mat3::ZERO;
        for (&j, &w) in js.iter().zip(ws) {
            let m = &palette.stretch[usize::from(j)];
            sb.x_axis += m.x_axis * w;
            sb.y_axis += m.y_axis * w;
            sb.z_axis += m.z_axis * w;
        }
        let (br, bd) = blend_dq(palette, js, ws);
        let (b0, a0, be, ae, s) = dq_parts(br, bd);
        let p = r.pos_in[v];
        let ps = sb.x_axis * p.x + sb.y_axis * p.y + sb.z_axis * p.z;
        r.pos_out[v] = dq_point(b0, a0, be, ae, s, ps);
        if let (Some(ni), Some(no)) = (r.nrm_in, nrm_out.as_deref_mut()) {
            let ns = cofactor_apply(sb.x_axis, sb.y_axis, sb.z_axis, ni[v]);
            no[v] = dq_vector(b0, a0, s, ns) * inv_len(ns);
        }
        if let (Some(ti), Some(to)) = (r.tan_in, tan_out.as_deref_mut()) {
            let t = ti[v];
            let d = sb.x_axis * t.x + sb.y_axis * t.y + sb.z_axis * t.z;
            to[v] = (dq_vector(b0, a0, s, d) * inv_len(d)).extend(t.w);
        }
    }
}
