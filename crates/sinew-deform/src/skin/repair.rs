//! The one weight repair: every place that takes skin weights (glTF import, `sinew weights`,
//! [`super::SkinBinding::new`], [`crate::skin2d::Skin2dBinding::new`]) runs
//! [`repair_influences`], so weights follow one rule wherever they come from.

use super::SkinError;

/// Tolerance on a vertex's weight sum beyond which [`repair_influences`] warns (it rescales
/// every vertex whose sum is not 1 to `f32` precision, warned or not).
pub const WEIGHT_SUM_EPS: f32 = 1e-4;

/// What [`repair_influences`] changed. Vertex indices count groups of K.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RepairReport {
    /// Vertices whose weights were divided by their sum.
    pub rescaled: usize,
    /// Of those, the vertices whose sum was off 1 by more than [`WEIGHT_SUM_EPS`] (warned).
    pub off_tolerance: usize,
    /// The first vertex counted in `off_tolerance`.
    pub first_off_tolerance: Option<usize>,
    /// Vertices whose weights were all zero, bound to joint 0 (warned).
    pub all_zero: usize,
    /// The first vertex counted in `all_zero`.
    pub first_all_zero: Option<usize>,
}

/// Repairs skin influences in place: `joints` and `weights` hold K = `influences` entries per
/// vertex. The rule, vertex by vertex:
///
/// - a weight that is NaN, infinite or negative is an error ([`SkinError::BadWeight`] naming
///   the vertex and slot; nothing is guessed);
/// - all weights zero: the vertex is bound to joint 0 (a skin's first joint, by convention its
///   root) with weight 1 and its other slots are cleared (joint 0, weight 0);
/// - otherwise each weight is divided by the vertex's sum taken in f64, so the result sums to 1
///   as exactly as `f32` allows (weights summing to 0.99998 come out summing to 1 within an
///   ulp or two). A vertex whose f64 sum is already within `K · f32::EPSILON` of 1 (weights
///   normalised in f32, e.g. by this function) is left bit for bit as it is, so the repair is
///   idempotent and running it twice (import, then bind) changes nothing the second time.
///
/// One `tracing` warning per kind of repair (with the count and the first vertex) is emitted
/// for sums off 1 by more than [`WEIGHT_SUM_EPS`] and for all-zero vertices; rescaling within
/// the tolerance is silent. Joint indices are not range-checked here (the palette length is
/// known only to the binding); nothing is reordered.
///
/// # Errors
/// [`SkinError::NoInfluences`] for K = 0, [`SkinError::LengthMismatch`] when the lengths
/// differ or are not a multiple of K, [`SkinError::BadWeight`] (the first bad weight); on an
/// error nothing is changed.
pub fn repair_influences(
    joints: &mut [u16],
    weights: &mut [f32],
    influences: usize,
) -> Result<RepairReport, SkinError> {
    let k = influences;
    if k == 0 {
        return Err(SkinError::NoInfluences);
    }
    if !joints.len().is_multiple_of(k) {
        return Err(SkinError::LengthMismatch {
            what: "joints (not a multiple of influences per vertex)",
            expected: joints.len().div_ceil(k) * k,
            found: joints.len(),
        });
    }
    if weights.len() != joints.len() {
        return Err(SkinError::LengthMismatch {
            what: "weights",
            expected: joints.len(),
            found: weights.len(),
        });
    }
    let mut report = RepairReport::default();
    let exact = k as f64 * f64::from(f32::EPSILON);
    if let Some(i) = weights.iter().position(|w| !w.is_finite() || *w < 0.0) {
        return Err(SkinError::BadWeight {
            vertex: i / k,
            slot: i % k,
            weight: weights[i],
        });
    }
    for (v, (js, ws)) in joints
        .chunks_exact_mut(k)
        .zip(weights.chunks_exact_mut(k))
        .enumerate()
    {
        let sum: f64 = ws.iter().map(|&w| f64::from(w)).sum();
        if sum == 0.0 {
            js.fill(0);
            ws.fill(0.0);
            ws[0] = 1.0;
            report.all_zero += 1;
            report.first_all_zero.get_or_insert(v);
        } else if (sum - 1.0).abs() > exact {
            for w in ws.iter_mut() {
                *w = (f64::from(*w) / sum) as f32;
            }
            report.rescaled += 1;
            if (sum - 1.0).abs() > f64::from(WEIGHT_SUM_EPS) {
                report.off_tolerance += 1;
                report.first_off_tolerance.get_or_insert(v);
            }
        }
    }
    if let Some(first_vertex) = report.first_off_tolerance {
        tracing::warn!(
            count = report.off_tolerance,
            first_vertex,
            "skin weights did not sum to 1 (beyond {WEIGHT_SUM_EPS}); renormalised"
        );
    }
    if let Some(first_vertex) = report.first_all_zero {
        tracing::warn!(
            count = report.all_zero,
            first_vertex,
            "skin weights all zero; bound to joint 0 (root)"
        );
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rescales_every_vertex_and_is_idempotent() {
        // The lbs_equals_dqs_for_translations failure: these sum to 0.99998 in f32, inside the
        // warning tolerance, and are rescaled anyway.
        let mut j = vec![0u16, 1, 2, 3, 1, 0, 0, 0];
        let mut w = vec![
            0.1603281f32,
            0.5375561,
            0.13712546,
            0.16497491,
            3.0,
            1.0,
            0.0,
            0.0,
        ];
        let r = repair_influences(&mut j, &mut w, 4).unwrap();
        assert_eq!(r.rescaled, 2);
        assert_eq!((r.off_tolerance, r.first_off_tolerance), (1, Some(1)));
        assert_eq!(r.all_zero, 0);
        let s: f64 = w[..4].iter().map(|&x| f64::from(x)).sum();
        assert!((s - 1.0).abs() < 2.0 * f64::from(f32::EPSILON), "sum {s}");
        assert_eq!(&w[4..], &[0.75, 0.25, 0.0, 0.0]);
        let before = w.clone();
        let again = repair_influences(&mut j, &mut w, 4).unwrap();
        assert_eq!(again, RepairReport::default());
        assert_eq!(w, before, "a second repair changes no bit");
    }

    #[test]
    fn all_zero_binds_to_joint_zero_and_bad_weights_are_errors() {
        let mut j = vec![3u16, 2];
        let mut w = vec![0.0f32, 0.0];
        let r = repair_influences(&mut j, &mut w, 2).unwrap();
        assert_eq!((r.all_zero, r.first_all_zero), (1, Some(0)));
        assert_eq!((j, w), (vec![0, 0], vec![1.0, 0.0]));
        for bad in [f32::NAN, f32::INFINITY, -0.5] {
            let mut j = vec![0u16; 4];
            let mut w = vec![0.5, 0.5, 0.2, bad];
            assert_eq!(
                repair_influences(&mut j, &mut w, 2).map_err(|e| e.to_string()),
                Err(SkinError::BadWeight {
                    vertex: 1,
                    slot: 1,
                    weight: bad
                }
                .to_string())
            );
        }
        assert_eq!(
            repair_influences(&mut [], &mut [], 0),
            Err(SkinError::NoInfluences)
        );
        assert!(matches!(
            repair_influences(&mut [0; 3], &mut [1.0; 3], 2),
            Err(SkinError::LengthMismatch { .. })
        ));
    }
}
