//! Blending local poses: normalised weighted layers with per-joint masks, additive layers, and
//! a rest-pose fallback where the total weight vanishes.

use glam::{Quat, Vec3};

use crate::error::AnimError;
use crate::pose::LocalPose;
use crate::skeleton::Skeleton;

#[cfg(target_arch = "x86_64")]
mod avx2;

/// How a layer combines with the others.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BlendMode {
    /// Normalised weighted average with the other normal layers.
    #[default]
    Normal,
    /// Applied on top of the normal result: rotation `q_add^w · q`, translation `t + w·t_add`,
    /// scale `s · lerp(1, s_add, w)`, morph weights `m + w·m_add`. Make additive poses with
    /// [`make_additive`] or clips with [`crate::Clip::to_additive`].
    Additive,
}

/// One input of [`blend`].
#[derive(Clone, Copy, Debug)]
pub struct Layer<'a> {
    /// The layer's pose (as many joints as the skeleton).
    pub pose: &'a LocalPose,
    /// Layer weight, ≥ 0.
    pub weight: f32,
    /// Optional per-joint weight multiplier in `[0, 1]`, one per skeleton joint.
    pub mask: Option<&'a [f32]>,
    /// Normal or additive.
    pub mode: BlendMode,
}

impl<'a> Layer<'a> {
    /// A normal layer without a mask.
    pub fn new(pose: &'a LocalPose, weight: f32) -> Self {
        Self {
            pose,
            weight,
            mask: None,
            mode: BlendMode::Normal,
        }
    }

    /// An additive layer without a mask.
    pub fn additive(pose: &'a LocalPose, weight: f32) -> Self {
        Self {
            pose,
            weight,
            mask: None,
            mode: BlendMode::Additive,
        }
    }

    /// The same layer with a per-joint mask.
    pub fn with_mask(mut self, mask: &'a [f32]) -> Self {
        self.mask = Some(mask);
        self
    }
}

/// Default for [`blend`]'s `threshold`: below this total weight the rest pose fills in.
pub const DEFAULT_BLEND_THRESHOLD: f32 = 0.1;

/// Blends `layers` into `out`.
///
/// Per joint `j`, each normal layer `i` has weight `w_i = weight_i · mask_i[j]`. With
/// `W = Σ w_i`, the rest pose joins as an extra layer of weight `max(0, threshold − W)` (as
/// ozz-animation does), so a joint whose weights vanish falls back smoothly to the rest pose and
/// weights summing to ≥ `threshold` are simply normalised. Translation and scale are weighted
/// means; rotation is the hemisphere-aligned weighted sum of quaternions, normalised, aligned to
/// the quaternion of the heaviest weight (first on ties), as `sinew_math::quat::blend` does.
/// Morph weights are the weighted mean over normal layers (0 with no weight). Additive layers
/// are then applied in order (see [`BlendMode::Additive`]).
///
/// `threshold` must be > 0 (use [`DEFAULT_BLEND_THRESHOLD`]); values ≤ 0 are treated as 1e-6.
/// No allocation.
///
/// # Errors
/// [`AnimError::SizeMismatch`] for `out`, [`AnimError::LayerSize`] for a layer pose or mask of
/// the wrong length, [`AnimError::BadWeight`] for a negative or non-finite weight or mask entry
/// (index `usize::MAX` names the layer weight itself).
pub fn blend(
    skeleton: &Skeleton,
    layers: &[Layer],
    threshold: f32,
    out: &mut LocalPose,
) -> Result<(), AnimError> {
    let n = skeleton.len();
    let m = out.morph_weights.len();
    if out.translations.len() != n || !out.is_consistent() {
        return Err(AnimError::SizeMismatch {
            what: "blend: output pose joints",
            expected: n,
            found: out.translations.len(),
        });
    }
    for (li, l) in layers.iter().enumerate() {
        if l.pose.len() != n || !l.pose.is_consistent() {
            return Err(AnimError::LayerSize {
                layer: li,
                what: "pose joints",
                expected: n,
                found: l.pose.len(),
            });
        }
        if l.pose.morph_weights.len() != m {
            return Err(AnimError::LayerSize {
                layer: li,
                what: "pose morph weights",
                expected: m,
                found: l.pose.morph_weights.len(),
            });
        }
        if !(l.weight.is_finite() && l.weight >= 0.0) {
            return Err(AnimError::BadWeight {
                layer: li,
                index: usize::MAX,
            });
        }
        if let Some(mask) = l.mask {
            if mask.len() != n {
                return Err(AnimError::LayerSize {
                    layer: li,
                    what: "mask",
                    expected: n,
                    found: mask.len(),
                });
            }
            if let Some(i) = mask.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
                return Err(AnimError::BadWeight {
                    layer: li,
                    index: i,
                });
            }
        }
    }
    let threshold = if threshold > 0.0 { threshold } else { 1e-6 };
    let rest = skeleton.rest();
    if layers
        .iter()
        .all(|l| l.mask.is_none() && l.mode == BlendMode::Normal)
    {
        uniform_blend_dispatch(skeleton, layers, threshold, out);
        blend_morphs(layers, out);
        return Ok(());
    }
    let w_of = |l: &Layer, j: usize| -> f32 { l.mask.map_or(l.weight, |mk| l.weight * mk[j]) };

    for j in 0..n {
        // Pivot: the heaviest normal layer (rest pose if its fill-in weight is heavier).
        let mut total = 0.0f32;
        let mut pivot = rest.rotations[j];
        let mut pivot_w = -1.0f32;
        for l in layers.iter().filter(|l| l.mode == BlendMode::Normal) {
            let w = w_of(l, j);
            total += w;
            if w > pivot_w {
                pivot_w = w;
                pivot = l.pose.rotations[j];
            }
        }
        let rest_w = (threshold - total).max(0.0);
        if rest_w > pivot_w {
            pivot = rest.rotations[j];
        }
        let mut t = rest.translations[j] * rest_w;
        let mut s = rest.scales[j] * rest_w;
        let rq = rest.rotations[j];
        let mut q = if rq.dot(pivot) < 0.0 {
            -rq * rest_w
        } else {
            rq * rest_w
        };
        for l in layers.iter().filter(|l| l.mode == BlendMode::Normal) {
            let w = w_of(l, j);
            if w == 0.0 {
                continue;
            }
            t += l.pose.translations[j] * w;
            s += l.pose.scales[j] * w;
            let lq = l.pose.rotations[j];
            q += if lq.dot(pivot) < 0.0 { lq * -w } else { lq * w };
        }
        if total > 0.0 {
            let inv = (total + rest_w).recip();
            t *= inv;
            s *= inv;
            let len2 = q.length_squared();
            q = if len2 > 1e-24 {
                q * len2.sqrt().recip()
            } else {
                pivot
            };
        } else {
            // No normal weight at all: exactly the rest pose.
            (t, q, s) = (rest.translations[j], rest.rotations[j], rest.scales[j]);
        }
        for l in layers.iter().filter(|l| l.mode == BlendMode::Additive) {
            let w = w_of(l, j);
            if w == 0.0 {
                continue;
            }
            let a = l.pose.rotations[j];
            let qa = if w == 1.0 {
                a
            } else {
                crate::sample::nlerp(Quat::IDENTITY, a, w)
            };
            q = (qa * q).normalize();
            t += l.pose.translations[j] * w;
            s *= Vec3::ONE.lerp(l.pose.scales[j], w);
        }
        out.translations[j] = t;
        out.rotations[j] = q;
        out.scales[j] = s;
    }

    blend_morphs(layers, out);
    Ok(())
}

/// Morph weights: weighted mean over normal layers (0 without weight), plus additive layers.
fn blend_morphs(layers: &[Layer], out: &mut LocalPose) {
    let m = out.morph_weights.len();
    if m == 0 {
        return;
    }
    let total: f32 = layers
        .iter()
        .filter(|l| l.mode == BlendMode::Normal)
        .map(|l| l.weight)
        .sum();
    for k in 0..m {
        let mut acc = 0.0;
        for l in layers.iter().filter(|l| l.mode == BlendMode::Normal) {
            acc += l.pose.morph_weights[k] * l.weight;
        }
        let mut v = if total > 0.0 { acc / total } else { 0.0 };
        for l in layers.iter().filter(|l| l.mode == BlendMode::Additive) {
            v += l.pose.morph_weights[k] * l.weight;
        }
        out.morph_weights[k] = v;
    }
}

sinew_math::dispatch_avx2! {
    /// [`uniform_blend`], compiled for AVX2 where the CPU has it (same bits either way).
    fn uniform_blend_dispatch(
        skeleton: &Skeleton,
        layers: &[Layer],
        threshold: f32,
        out: &mut LocalPose,
    ) => uniform_blend
}

/// The common case of [`blend`]: normal layers without masks, so the weights, the pivot layer
/// and the rest-pose fill-in are the same for every joint. Same arithmetic as the general path
/// (each component is the same sum in the same order), but layer by layer over whole arrays,
/// so translations and scales run as flat float loops the compiler vectorises.
#[inline(always)]
fn uniform_blend(skeleton: &Skeleton, layers: &[Layer], threshold: f32, out: &mut LocalPose) {
    #[cfg(target_arch = "x86_64")]
    let cpu = sinew_math::Avx2Fma::detect();
    let rest = skeleton.rest();
    let total: f32 = layers.iter().map(|l| l.weight).sum();
    if total <= 0.0 {
        out.copy_joints_from(rest);
        return;
    }
    let rest_w = (threshold - total).max(0.0);
    // Heaviest layer (first on ties), or the rest pose if its fill-in weight is heavier.
    let mut pivot_layer = None;
    let mut pivot_w = -1.0f32;
    for (i, l) in layers.iter().enumerate() {
        if l.weight > pivot_w {
            pivot_w = l.weight;
            pivot_layer = Some(i);
        }
    }
    if rest_w > pivot_w {
        pivot_layer = None;
    }
    let inv = (total + rest_w).recip();
    let n = skeleton.len();
    let pivots: &[Quat] = match pivot_layer {
        Some(i) => &layers[i].pose.rotations[..n],
        None => &rest.rotations[..n],
    };
    let (t, q, s) = (
        &mut out.translations[..n],
        &mut out.rotations[..n],
        &mut out.scales[..n],
    );
    // Without a rest-pose fill-in (the usual case) the rest terms are zero: the first layer
    // then writes `0 + x·w` straight into the output (the same bits as adding to a zeroed
    // array, without filling one and reading it back).
    let mut first = rest_w == 0.0;
    if !first {
        for j in 0..n {
            let rq = rest.rotations[j];
            let rq = if rq.dot(pivots[j]) < 0.0 { -rq } else { rq };
            t[j] = rest.translations[j] * rest_w;
            s[j] = rest.scales[j] * rest_w;
            q[j] = rq * rest_w;
        }
    }
    for l in layers {
        let w = l.weight;
        if w == 0.0 {
            continue;
        }
        mul_add(flat(t), flat_ref(&l.pose.translations[..n]), w, first);
        mul_add(flat(s), flat_ref(&l.pose.scales[..n]), w, first);
        let lq = &l.pose.rotations[..n];
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = cpu {
            avx2::accumulate(cpu, q, lq, pivots, w, first);
            first = false;
            continue;
        }
        let zero = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
        for ((q, lq), p) in q.iter_mut().zip(lq).zip(pivots) {
            let acc = if first { zero } else { *q };
            *q = acc + if lq.dot(*p) < 0.0 { *lq * -w } else { *lq * w };
        }
        first = false;
    }
    // A positive total (checked above) has a layer of non-zero weight, which wrote the sums.
    debug_assert!(!first);
    // Two plain loops (a chained iterator does not vectorise).
    for x in flat(t) {
        *x *= inv;
    }
    for x in flat(s) {
        *x *= inv;
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = cpu {
        avx2::normalize(cpu, q, pivots);
        return;
    }
    for (q, p) in q.iter_mut().zip(pivots) {
        let len2 = q.length_squared();
        *q = if len2 > 1e-24 {
            *q * len2.sqrt().recip()
        } else {
            *p
        };
    }
}

/// `acc[i] += x[i] · w` (the general path's `t += l.t · w`, component by component); with
/// `first`, `acc[i] = 0 + x[i] · w` (the same as adding to zeros).
#[inline(always)]
fn mul_add(acc: &mut [f32], x: &[f32], w: f32, first: bool) {
    if first {
        for (a, x) in acc.iter_mut().zip(x) {
            *a = 0.0 + x * w;
        }
    } else {
        for (a, x) in acc.iter_mut().zip(x) {
            *a += x * w;
        }
    }
}

/// The components of `v` as one float slice (`Vec3` is three packed `f32`s).
#[inline]
fn flat(v: &mut [Vec3]) -> &mut [f32] {
    bytemuck::cast_slice_mut(v)
}

/// Read-only [`flat`].
#[inline]
fn flat_ref(v: &[Vec3]) -> &[f32] {
    bytemuck::cast_slice(v)
}

/// Writes the additive delta of `pose` against `reference` into `out`: `t − t_ref`,
/// `q · q_ref⁻¹`, `s / s_ref` (zero reference components treated as 1), `w − w_ref`.
/// Applying it additively with weight 1 on top of `reference` gives back `pose`.
///
/// # Errors
/// [`AnimError::SizeMismatch`] when the three poses differ in joint or morph count.
pub fn make_additive(
    reference: &LocalPose,
    pose: &LocalPose,
    out: &mut LocalPose,
) -> Result<(), AnimError> {
    let n = reference.len();
    for (what, found) in [
        ("make_additive: pose joints", pose.len()),
        ("make_additive: output joints", out.len()),
    ] {
        if found != n {
            return Err(AnimError::SizeMismatch {
                what,
                expected: n,
                found,
            });
        }
    }
    if !(reference.is_consistent() && pose.is_consistent() && out.is_consistent()) {
        return Err(AnimError::SizeMismatch {
            what: "make_additive: pose arrays",
            expected: n,
            found: 0,
        });
    }
    let m = reference.morph_weights.len();
    for (what, found) in [
        (
            "make_additive: pose morph weights",
            pose.morph_weights.len(),
        ),
        (
            "make_additive: output morph weights",
            out.morph_weights.len(),
        ),
    ] {
        if found != m {
            return Err(AnimError::SizeMismatch {
                what,
                expected: m,
                found,
            });
        }
    }
    for j in 0..n {
        out.translations[j] = pose.translations[j] - reference.translations[j];
        out.rotations[j] = (pose.rotations[j] * reference.rotations[j].inverse()).normalize();
        let s = reference.scales[j];
        let s = Vec3::select(s.abs().cmplt(Vec3::splat(1e-8)), Vec3::ONE, s);
        out.scales[j] = pose.scales[j] / s;
    }
    for k in 0..m {
        out.morph_weights[k] = pose.morph_weights[k] - reference.morph_weights[k];
    }
    Ok(())
}
