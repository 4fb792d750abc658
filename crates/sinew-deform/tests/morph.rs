//! Morph deformer: hand-computed values, an f64 reference, zero-weight skipping and errors.

use glam::{Vec3, Vec4};
use proptest::prelude::*;
use sinew_deform::morph::{MorphDeltas, MorphError, MorphInput, MorphOutput, MorphTargets, morph};

fn two_targets() -> MorphTargets {
    MorphTargets::new(
        2,
        vec![
            MorphDeltas {
                positions: Some(vec![Vec3::X, Vec3::Y]),
                normals: Some(vec![Vec3::ZERO, Vec3::X]),
                tangents: None,
            },
            MorphDeltas {
                positions: Some(vec![Vec3::Z, Vec3::new(0.0, -2.0, 0.0)]),
                normals: None,
                tangents: None,
            },
        ],
    )
    .unwrap()
}

fn input(pos: &[Vec3]) -> MorphInput<'_> {
    MorphInput {
        positions: pos,
        normals: None,
        tangents: None,
    }
}

fn output(pos: &mut [Vec3]) -> MorphOutput<'_> {
    MorphOutput {
        positions: pos,
        normals: None,
        tangents: None,
    }
}

#[test]
fn weighted_sum_by_hand() {
    let t = two_targets();
    let pos = [Vec3::ZERO, Vec3::ONE];
    let nrm = [Vec3::Y, Vec3::Y];
    let mut out = [Vec3::ZERO; 2];
    let mut on = [Vec3::ZERO; 2];
    morph(
        &t,
        &[0.5, 0.25],
        &MorphInput {
            positions: &pos,
            normals: Some(&nrm),
            tangents: None,
        },
        &mut MorphOutput {
            positions: &mut out,
            normals: Some(&mut on),
            tangents: None,
        },
    )
    .unwrap();
    assert_eq!(out[0], Vec3::new(0.5, 0.0, 0.25));
    assert_eq!(out[1], Vec3::new(1.0, 1.0, 1.0)); // 1 + 0.5 - 0.5
    assert_eq!(on[0], Vec3::Y);
    let e = Vec3::new(0.5, 1.0, 0.0).normalize();
    assert!((on[1] - e).length() < 1e-6);
}

#[test]
fn zero_weights_are_skipped() {
    // A delta of 1e30 times a zero weight would still be fine, but an infinite product is not:
    // skipping means the output is exactly the input.
    let t = MorphTargets::new(
        1,
        vec![MorphDeltas {
            positions: Some(vec![Vec3::splat(3e38)]),
            ..Default::default()
        }],
    )
    .unwrap();
    let pos = [Vec3::new(1.0, 2.0, 3.0)];
    let mut out = [Vec3::ZERO];
    morph(&t, &[0.0], &input(&pos), &mut output(&mut out)).unwrap();
    assert_eq!(out, pos);
}

#[test]
fn tangent_handedness_is_kept() {
    let t = MorphTargets::new(
        1,
        vec![MorphDeltas {
            tangents: Some(vec![Vec3::Y]),
            ..Default::default()
        }],
    )
    .unwrap();
    let pos = [Vec3::ZERO];
    let tan = [Vec4::new(1.0, 0.0, 0.0, -1.0)];
    let mut out = [Vec3::ZERO];
    let mut ot = [Vec4::ZERO];
    morph(
        &t,
        &[1.0],
        &MorphInput {
            positions: &pos,
            normals: None,
            tangents: Some(&tan),
        },
        &mut MorphOutput {
            positions: &mut out,
            normals: None,
            tangents: Some(&mut ot),
        },
    )
    .unwrap();
    let s = std::f32::consts::FRAC_1_SQRT_2;
    assert!((ot[0] - Vec4::new(s, s, 0.0, -1.0)).length() < 1e-6);
}

#[test]
fn errors_are_named() {
    assert!(matches!(
        MorphTargets::new(
            3,
            vec![MorphDeltas {
                positions: Some(vec![Vec3::ZERO; 2]),
                ..Default::default()
            }]
        ),
        Err(MorphError::TargetLength {
            target: 0,
            stream: "positions",
            len: 2,
            expected: 3
        })
    ));
    assert!(matches!(
        MorphTargets::new(
            1,
            vec![MorphDeltas {
                normals: Some(vec![Vec3::NAN]),
                ..Default::default()
            }]
        ),
        Err(MorphError::NonFiniteDelta {
            target: 0,
            stream: "normals",
            vertex: 0
        })
    ));
    let t = two_targets();
    let pos = [Vec3::ZERO; 2];
    let mut out = [Vec3::ZERO; 2];
    let r = morph(&t, &[1.0], &input(&pos), &mut output(&mut out));
    assert_eq!(
        r,
        Err(MorphError::WeightCount {
            weights: 1,
            targets: 2
        })
    );
    let r = morph(&t, &[f32::NAN, 0.0], &input(&pos), &mut output(&mut out));
    assert!(matches!(
        r,
        Err(MorphError::NonFiniteWeight { index: 0, .. })
    ));
    let mut on = [Vec3::ZERO; 2];
    let r = morph(
        &t,
        &[1.0, 0.0],
        &input(&pos),
        &mut MorphOutput {
            positions: &mut out,
            normals: Some(&mut on),
            tangents: None,
        },
    );
    assert!(matches!(
        r,
        Err(MorphError::Stream {
            stream: "normals",
            ..
        })
    ));
    let mut short = [Vec3::ZERO; 1];
    let r = morph(&t, &[1.0, 0.0], &input(&pos), &mut output(&mut short));
    assert!(matches!(r, Err(MorphError::Stream { .. })));
}

proptest! {
    /// Positions equal an f64 reference sum of weighted deltas.
    #[test]
    fn matches_f64_reference(
        base in proptest::collection::vec(proptest::array::uniform3(-10.0f32..10.0), 1..20),
        seed in proptest::collection::vec(proptest::array::uniform3(-1.0f32..1.0), 60),
        weights in proptest::collection::vec(prop_oneof![Just(0.0f32), -2.0f32..2.0], 3),
    ) {
        let n = base.len();
        let deltas: Vec<Vec<[f32; 3]>> = (0..3)
            .map(|t| (0..n).map(|v| seed[(t * 20 + v) % seed.len()]).collect())
            .collect();
        let targets = MorphTargets::new(n, deltas.iter().map(|d| MorphDeltas {
            positions: Some(d.iter().map(|&a| Vec3::from(a)).collect()),
            ..Default::default()
        }).collect()).unwrap();
        let pos: Vec<Vec3> = base.iter().map(|&a| Vec3::from(a)).collect();
        let mut out = vec![Vec3::ZERO; n];
        morph(&targets, &weights, &input(&pos), &mut output(&mut out)).unwrap();
        for v in 0..n {
            for c in 0..3 {
                let mut r = base[v][c] as f64;
                for t in 0..3 {
                    r += weights[t] as f64 * deltas[t][v][c] as f64;
                }
                prop_assert!((out[v][c] as f64 - r).abs() < 1e-4, "v{v} c{c}: {} vs {r}", out[v][c]);
            }
        }
    }
}
