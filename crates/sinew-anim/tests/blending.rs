//! Blending identities: one layer reproduces its pose, w / 1−w of the same pose reproduce it,
//! masks isolate joints, additive layers of the reference are the identity, zero weight falls
//! back to the rest pose.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use glam::{Quat, Vec3};
use sinew_anim::*;

fn skeleton() -> Skeleton {
    skeleton_of(6)
}

/// A chain of `n` joints.
fn skeleton_of(n: usize) -> Skeleton {
    let joints = (0..n)
        .map(|i| {
            JointDef::new(
                format!("j{i}"),
                i.checked_sub(1),
                Transform::new(
                    Vec3::new(0.0, 0.5 * i as f32, 0.1),
                    Quat::from_rotation_x(0.1 * i as f32),
                    Vec3::ONE,
                ),
            )
        })
        .collect();
    Skeleton::new(joints).unwrap().0
}

fn pose(seed: f32, n: usize) -> LocalPose {
    let mut p = LocalPose::identity(n, 2);
    for j in 0..n {
        let f = seed + j as f32;
        p.translations[j] = Vec3::new(f.sin(), f.cos() * 2.0, 0.3 * f);
        p.rotations[j] =
            Quat::from_euler(glam::EulerRot::YXZ, f * 0.7, -0.4 * f, 0.2 + f).normalize();
        p.scales[j] = Vec3::new(1.0 + 0.1 * f.sin(), 1.0, 0.9);
    }
    p.morph_weights = vec![0.25 * seed, 0.5];
    p
}

fn same_rot(a: Quat, b: Quat, eps: f32) -> bool {
    a.dot(b).abs() > 1.0 - eps
}

fn assert_close(a: &LocalPose, b: &LocalPose, eps: f32) {
    for j in 0..a.len() {
        assert!(
            a.translations[j].abs_diff_eq(b.translations[j], eps),
            "t{j}: {} vs {}",
            a.translations[j],
            b.translations[j]
        );
        assert!(
            same_rot(a.rotations[j], b.rotations[j], eps),
            "r{j}: {} vs {}",
            a.rotations[j],
            b.rotations[j]
        );
        assert!(a.scales[j].abs_diff_eq(b.scales[j], eps), "s{j}");
    }
    for (x, y) in a.morph_weights.iter().zip(&b.morph_weights) {
        assert!((x - y).abs() < eps);
    }
}

#[test]
fn single_layer_and_complementary_weights_reproduce() {
    let sk = skeleton();
    let p = pose(0.3, sk.len());
    let mut out = LocalPose::identity(sk.len(), 2);
    blend(
        &sk,
        &[Layer::new(&p, 1.0)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    assert_close(&out, &p, 1e-6);
    for w in [0.0f32, 0.1, 0.37, 0.5, 0.9, 1.0] {
        blend(
            &sk,
            &[Layer::new(&p, w), Layer::new(&p, 1.0 - w)],
            DEFAULT_BLEND_THRESHOLD,
            &mut out,
        )
        .unwrap();
        assert_close(&out, &p, 1e-6);
    }
}

#[test]
fn two_layer_blend_matches_f64_reference() {
    let sk = skeleton();
    let (a, b) = (pose(0.3, sk.len()), pose(2.0, sk.len()));
    let w = 0.3f64;
    let mut out = LocalPose::identity(sk.len(), 2);
    blend(
        &sk,
        &[Layer::new(&a, w as f32), Layer::new(&b, 1.0 - w as f32)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    for j in 0..sk.len() {
        let ta = a.translations[j].as_dvec3();
        let tb = b.translations[j].as_dvec3();
        let t = ta * w + tb * (1.0 - w);
        assert!(out.translations[j].as_dvec3().abs_diff_eq(t, 1e-6));
        // Pivot = heavier layer (b); a flipped into b's hemisphere; weighted sum normalised.
        let qa = a.rotations[j].as_dquat();
        let qb = b.rotations[j].as_dquat();
        let qa = if qa.dot(qb) < 0.0 { -qa } else { qa };
        let q = (qa * w + qb * (1.0 - w)).normalize();
        assert!(
            out.rotations[j].as_dquat().abs_diff_eq(q, 1e-6),
            "joint {j}"
        );
    }
}

#[test]
fn masks_isolate_joints() {
    let sk = skeleton();
    let (a, b) = (pose(0.3, sk.len()), pose(2.0, sk.len()));
    let upper = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
    let lower = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
    let mut out = LocalPose::identity(sk.len(), 2);
    blend(
        &sk,
        &[
            Layer::new(&a, 1.0).with_mask(&lower),
            Layer::new(&b, 1.0).with_mask(&upper),
        ],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    for j in 0..sk.len() {
        let src = if j < 3 { &a } else { &b };
        assert!(out.translations[j].abs_diff_eq(src.translations[j], 1e-6));
        assert!(same_rot(out.rotations[j], src.rotations[j], 1e-6));
    }
    // A partial mask weighs the two layers per joint.
    let half = [0.5; 6];
    blend(
        &sk,
        &[Layer::new(&a, 1.0).with_mask(&half), Layer::new(&b, 1.0)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    let expect = a.translations[4] * (1.0 / 3.0) + b.translations[4] * (2.0 / 3.0);
    assert!(out.translations[4].abs_diff_eq(expect, 1e-5));
}

#[test]
fn additive_identity_and_round_trip() {
    let sk = skeleton();
    let reference = pose(0.3, sk.len());
    let base = pose(1.1, sk.len());
    let target = pose(2.5, sk.len());
    let mut delta = LocalPose::identity(sk.len(), 2);
    // The reference made additive against itself is the identity.
    make_additive(&reference, &reference, &mut delta).unwrap();
    let mut out = LocalPose::identity(sk.len(), 2);
    blend(
        &sk,
        &[Layer::new(&base, 1.0), Layer::additive(&delta, 1.0)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    assert_close(&out, &base, 1e-6);
    // Additive(target − reference) on top of the reference gives the target.
    make_additive(&reference, &target, &mut delta).unwrap();
    blend(
        &sk,
        &[Layer::new(&reference, 1.0), Layer::additive(&delta, 1.0)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    assert_close(&out, &target, 1e-5);
    // Weight 0 additive changes nothing.
    blend(
        &sk,
        &[Layer::new(&base, 1.0), Layer::additive(&delta, 0.0)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    assert_close(&out, &base, 1e-6);
}

#[test]
fn additive_clip_of_reference_is_identity() {
    let sk = skeleton();
    let times = [0.0, 0.5, 1.0];
    let mut b = ClipBuilder::new("c");
    for j in 0..sk.len() {
        let q: Vec<Quat> = times
            .iter()
            .map(|t| Quat::from_rotation_z(t + j as f32))
            .collect();
        let v: Vec<Vec3> = times.iter().map(|t| Vec3::new(*t, j as f32, 1.0)).collect();
        b = b
            .rotation(j, Interpolation::Linear, &times, &q)
            .translation(j, Interpolation::Linear, &times, &v)
            .scale(j, Interpolation::Linear, &times, &[Vec3::ONE * 2.0; 3]);
    }
    let clip = b.build().unwrap();
    let mut ctx = SamplingContext::new();
    let mut p = LocalPose::rest(&sk, 0);
    for t in [0.0f32, 0.3, 0.77, 1.0] {
        // Reference = the clip's own pose at t: its additive version sampled at t is identity.
        sample(&clip, &sk, &mut ctx, t, RotationMode::Slerp, &mut p).unwrap();
        let add = clip.to_additive(&p).unwrap();
        let mut d = LocalPose::rest(&sk, 0);
        sample_uncached(&add, &sk, t, RotationMode::Slerp, &mut d).unwrap();
        for j in 0..sk.len() {
            assert!(d.translations[j].abs_diff_eq(Vec3::ZERO, 1e-6));
            assert!(same_rot(d.rotations[j], Quat::IDENTITY, 1e-6));
            assert!(d.scales[j].abs_diff_eq(Vec3::ONE, 1e-6));
        }
    }
}

#[test]
fn zero_weight_falls_back_to_rest() {
    let sk = skeleton();
    let p = pose(0.3, sk.len());
    let mut out = LocalPose::identity(sk.len(), 2);
    blend(
        &sk,
        &[Layer::new(&p, 0.0)],
        DEFAULT_BLEND_THRESHOLD,
        &mut out,
    )
    .unwrap();
    for j in 0..sk.len() {
        assert_eq!(out.transform(j), sk.rest_transform(j));
    }
    blend(&sk, &[], DEFAULT_BLEND_THRESHOLD, &mut out).unwrap();
    assert_eq!(out.translations, sk.rest().translations);
    // Between 0 and the threshold the rest pose fills in continuously: weight 0.05 of 0.1.
    blend(&sk, &[Layer::new(&p, 0.05)], 0.1, &mut out).unwrap();
    let expect = (p.translations[2] + sk.rest().translations[2]) * 0.5;
    assert!(out.translations[2].abs_diff_eq(expect, 1e-6));
}

#[test]
fn bad_layers_are_errors() {
    let sk = skeleton();
    let p = pose(0.3, sk.len());
    let short = LocalPose::identity(2, 2);
    let mut out = LocalPose::identity(sk.len(), 2);
    assert!(matches!(
        blend(
            &sk,
            &[Layer::new(&p, 1.0), Layer::new(&short, 1.0)],
            0.1,
            &mut out
        ),
        Err(AnimError::LayerSize { layer: 1, .. })
    ));
    assert!(matches!(
        blend(&sk, &[Layer::new(&p, f32::NAN)], 0.1, &mut out),
        Err(AnimError::BadWeight { layer: 0, .. })
    ));
    let mask = [1.0, 1.0, -1.0, 1.0, 1.0, 1.0];
    assert!(matches!(
        blend(&sk, &[Layer::new(&p, 1.0).with_mask(&mask)], 0.1, &mut out),
        Err(AnimError::BadWeight { layer: 0, index: 2 })
    ));
    assert!(matches!(
        blend(
            &sk,
            &[Layer::new(&p, 1.0).with_mask(&mask[..3])],
            0.1,
            &mut out
        ),
        Err(AnimError::LayerSize { .. })
    ));
}

/// The per-joint rotation blend is sinew-math's `quat::blend` (pivot = heaviest weight).
#[test]
fn rotation_blend_matches_sinew_math() {
    let sk = skeleton();
    let poses = [
        pose(0.3, sk.len()),
        pose(2.0, sk.len()),
        pose(4.4, sk.len()),
    ];
    let mask = [0.2, 1.0, 0.0, 0.7, 0.5, 1.0];
    for w in [[0.2f32, 0.5, 0.3], [1.0, 1.0, 1.0], [0.6, 0.1, 0.9]] {
        let layers = [
            Layer::new(&poses[0], w[0]),
            Layer::new(&poses[1], w[1]).with_mask(&mask),
            Layer::new(&poses[2], w[2]),
        ];
        let mut out = LocalPose::identity(sk.len(), 2);
        blend(&sk, &layers, DEFAULT_BLEND_THRESHOLD, &mut out).unwrap();
        for j in 0..sk.len() {
            let ws = [w[0], w[1] * mask[j], w[2]];
            let qs = [
                poses[0].rotations[j],
                poses[1].rotations[j],
                poses[2].rotations[j],
            ];
            let expect = sinew_math::quat::blend(&qs, &ws);
            assert!(
                same_rot(out.rotations[j], expect, 1e-6),
                "joint {j}: {} vs {expect}",
                out.rotations[j]
            );
        }
    }
}

/// Layers without masks take a whole-array path; with masks of ones they take the per-joint
/// path. Both compute the same sums in the same order, so they agree exactly — including
/// weights below the threshold (rest-pose fill-in), a zero-weight layer, and opposite
/// hemispheres.
#[test]
fn unmasked_path_equals_masked_path() {
    // Odd and even joint counts (the SIMD rotation loops take two joints per step and
    // normalise eight at a time, then two, then one), a layer in
    // the opposite hemisphere, and one layer's rotations mixing signs joint by joint.
    for n in [1, 5, 6, 7, 8, 9, 16, 19] {
        let sk = skeleton_of(n);
        let ones = vec![1.0f32; n];
        let mut far = pose(5.1, n);
        for q in &mut far.rotations {
            *q = -*q;
        }
        let mut mixed = pose(1.3, n);
        for (j, q) in mixed.rotations.iter_mut().enumerate() {
            if j % 3 == 1 {
                *q = -*q;
            }
        }
        // Zero rotations on some joints: alone they sum to zero and fall back to the pivot.
        let mut zeroed = pose(0.9, n);
        for (j, q) in zeroed.rotations.iter_mut().enumerate() {
            if j % 4 == 2 {
                *q = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
            }
        }
        let poses = [pose(0.3, n), pose(2.0, n), far, mixed, zeroed];
        for w in [
            [0.2f32, 0.5, 0.3, 0.1, 0.0],
            [1.0, 0.0, 2.5, 0.0, 0.0],
            [0.02, 0.01, 0.03, 0.0, 0.0],
            [0.0, 0.0, 0.05, 0.0, 0.0],
            [0.7, 0.7, 0.7, 0.7, 0.7],
            [0.0, 0.4, 0.0, 0.6, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0],
        ] {
            let plain: Vec<Layer> = (0..5).map(|i| Layer::new(&poses[i], w[i])).collect();
            let masked: Vec<Layer> = plain.iter().map(|l| l.with_mask(&ones)).collect();
            let (mut a, mut b) = (LocalPose::identity(n, 2), LocalPose::identity(n, 2));
            blend(&sk, &plain, DEFAULT_BLEND_THRESHOLD, &mut a).unwrap();
            blend(&sk, &masked, DEFAULT_BLEND_THRESHOLD, &mut b).unwrap();
            assert_eq!(a, b, "{n} joints, weights {w:?}");
        }
    }
}
