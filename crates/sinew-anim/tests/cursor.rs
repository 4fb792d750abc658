//! The cached-cursor sampler equals binary-search sampling, bit for bit, for forward, backward
//! and random time sequences over random clips.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use glam::{Quat, Vec3};
use proptest::prelude::*;
use sinew_anim::*;

const JOINTS: usize = 4;

fn interp(i: u8) -> Interpolation {
    match i % 3 {
        0 => Interpolation::Step,
        1 => Interpolation::Linear,
        _ => Interpolation::CubicSpline,
    }
}

/// Strictly increasing times from positive gaps.
fn times(gaps: &[f32]) -> Vec<f32> {
    let mut t = -0.1f32;
    gaps.iter()
        .map(|g| {
            t += g;
            t
        })
        .collect()
}

fn build(spec: &[(u8, Vec<f32>)]) -> Clip {
    let mut b = ClipBuilder::new("random");
    for (i, (kind, gaps)) in spec.iter().enumerate() {
        let ts = times(gaps);
        let ip = interp(*kind);
        let n = ts.len() * ip.elements_per_key();
        let joint = i % JOINTS;
        let v: Vec<Vec3> = (0..n)
            .map(|k| Vec3::new(k as f32, (k * k) as f32 * 0.1, -(i as f32)))
            .collect();
        let q: Vec<Quat> = (0..n)
            .map(|k| {
                Quat::from_euler(
                    glam::EulerRot::XYZ,
                    k as f32,
                    0.3 * i as f32,
                    1.7 * k as f32,
                )
            })
            .collect();
        b = match i / JOINTS {
            0 => b.translation(joint, ip, &ts, &v),
            1 => b.rotation(joint, ip, &ts, &q),
            2 => b.scale(joint, ip, &ts, &v),
            _ => b.morph_weights(
                2 * joint,
                2,
                ip,
                &ts,
                &(0..2 * n).map(|k| k as f32 * 0.25).collect::<Vec<_>>(),
            ),
        };
    }
    b.build().unwrap()
}

fn skeleton() -> Skeleton {
    Skeleton::new(
        (0..JOINTS)
            .map(|i| JointDef::new(format!("{i}"), i.checked_sub(1), Transform::IDENTITY))
            .collect(),
    )
    .unwrap()
    .0
}

fn bits(p: &LocalPose) -> Vec<u32> {
    p.translations
        .iter()
        .chain(&p.scales)
        .flat_map(|v| v.to_array())
        .chain(p.rotations.iter().flat_map(|q| q.to_array()))
        .chain(p.morph_weights.iter().copied())
        .map(f32::to_bits)
        .collect()
}

fn check(clip: &Clip, ts: &[f32], mode: RotationMode) -> Result<(), TestCaseError> {
    let sk = skeleton();
    let mut ctx = SamplingContext::new();
    let mut a = LocalPose::rest(&sk, 2 * JOINTS);
    let mut b = LocalPose::rest(&sk, 2 * JOINTS);
    for &t in ts {
        sample(clip, &sk, &mut ctx, t, mode, &mut a).unwrap();
        sample_uncached(clip, &sk, t, mode, &mut b).unwrap();
        prop_assert_eq!(bits(&a), bits(&b), "time {}", t);
    }
    Ok(())
}

fn spec() -> impl Strategy<Value = Vec<(u8, Vec<f32>)>> {
    prop::collection::vec(
        (0u8..3, prop::collection::vec(0.001f32..0.3, 1..40)),
        1..(4 * JOINTS),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn forward(spec in spec(), steps in prop::collection::vec(0.0f32..0.2, 1..200), nlerp in any::<bool>()) {
        let clip = build(&spec);
        let mut t = -0.5f32;
        let ts: Vec<f32> = steps.iter().map(|d| { t += d; t }).collect();
        check(&clip, &ts, if nlerp { RotationMode::Nlerp } else { RotationMode::Slerp })?;
    }

    #[test]
    fn backward(spec in spec(), steps in prop::collection::vec(0.0f32..0.2, 1..200)) {
        let clip = build(&spec);
        let mut t = 12.0f32;
        let ts: Vec<f32> = steps.iter().map(|d| { t -= d; t }).collect();
        check(&clip, &ts, RotationMode::Slerp)?;
    }

    #[test]
    fn random(spec in spec(), ts in prop::collection::vec(-1.0f32..13.0, 1..200)) {
        let clip = build(&spec);
        check(&clip, &ts, RotationMode::Slerp)?;
    }

    /// Times exactly on keys (and their neighbours) hit the interval edges.
    #[test]
    fn on_keys(spec in spec(), picks in prop::collection::vec((any::<prop::sample::Index>(), -1i32..=1), 1..100)) {
        let clip = build(&spec);
        let all = clip.times();
        let ts: Vec<f32> = picks.iter().map(|(i, d)| {
            let t = all[i.index(all.len())];
            match d { -1 => t.next_down(), 1 => t.next_up(), _ => t }
        }).collect();
        check(&clip, &ts, RotationMode::Slerp)?;
    }
}
