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

// Tracks sharing one key array are stored interleaved and sampled as a group (see `Clip`).
// Groups are checked against the same tracks each built into a clip of its own (never grouped).

// 41: a full group runs the 32- and 16-lane slerp blocks (the last one part empty); random
// groups mostly the 16- and 8-lane ones.
const GROUP_JOINTS: usize = 41;

/// Per joint: which of T, R, S are keyed, and each channel's interpolation.
type GroupSpec = Vec<([bool; 3], [u8; 3])>;

fn group_values(j: usize, c: usize, n: usize) -> (Vec<Vec3>, Vec<Quat>) {
    let v = (0..n)
        .map(|k| {
            Vec3::new(
                k as f32 * 0.5 + j as f32,
                (k * c) as f32 * 0.1,
                1.0 - j as f32,
            )
        })
        .collect();
    // Some keys stored in the other hemisphere (−q, the same rotation), so consecutive keys
    // of a track have negative dot products and slerp takes the flipped arc.
    let q = (0..n)
        .map(|k| {
            let q = Quat::from_euler(
                glam::EulerRot::XYZ,
                0.4 * k as f32 + j as f32,
                0.3 * j as f32,
                -1.1 * k as f32,
            );
            if (k + j) % 3 == 1 { -q } else { q }
        })
        .collect();
    (v, q)
}

fn add_track(b: ClipBuilder, j: usize, c: usize, ip: Interpolation, ts: &[f32]) -> ClipBuilder {
    let (v, q) = group_values(j, c, ts.len() * ip.elements_per_key());
    match c {
        0 => b.translation(j, ip, ts, &v),
        1 => b.rotation(j, ip, ts, &q),
        _ => b.scale(j, ip, ts, &v),
    }
}

fn group_skeleton() -> Skeleton {
    Skeleton::new(
        (0..GROUP_JOINTS)
            .map(|i| JointDef::new(format!("{i}"), i.checked_sub(1), Transform::IDENTITY))
            .collect(),
    )
    .unwrap()
    .0
}

fn channel_bits(p: &LocalPose, j: usize, c: usize) -> Vec<u32> {
    let v = match c {
        0 => p.translations[j].to_array().to_vec(),
        1 => p.rotations[j].to_array().to_vec(),
        _ => p.scales[j].to_array().to_vec(),
    };
    v.into_iter().map(f32::to_bits).collect()
}

fn check_groups(spec: &GroupSpec, gaps: &[f32], ts: &[f32]) -> Result<(), TestCaseError> {
    let sk = group_skeleton();
    let keys = times(gaps);
    let mut b = ClipBuilder::new("grouped");
    let mut singles = Vec::new();
    for (j, (present, kinds)) in spec.iter().enumerate() {
        for c in 0..3 {
            if present[c] {
                let ip = interp(kinds[c]);
                b = add_track(b, j, c, ip, &keys);
                let one = add_track(ClipBuilder::new("single"), j, c, ip, &keys);
                singles.push((j, c, one.build().unwrap()));
            }
        }
    }
    let clip = b.build().unwrap();
    for mode in [RotationMode::Slerp, RotationMode::Nlerp] {
        let mut ctx = SamplingContext::new();
        let (mut a, mut u, mut s) = (
            LocalPose::rest(&sk, 0),
            LocalPose::rest(&sk, 0),
            LocalPose::rest(&sk, 0),
        );
        for &t in ts {
            sample(&clip, &sk, &mut ctx, t, mode, &mut a).unwrap();
            sample_uncached(&clip, &sk, t, mode, &mut u).unwrap();
            prop_assert_eq!(bits(&a), bits(&u), "cached vs uncached at time {}", t);
            for (j, c, one) in &singles {
                sample_uncached(one, &sk, t, mode, &mut s).unwrap();
                prop_assert_eq!(
                    channel_bits(&a, *j, *c),
                    channel_bits(&s, *j, *c),
                    "joint {} channel {} at time {}",
                    j,
                    c,
                    t
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Forward playback over clips whose tracks all share one key array, with missing tracks
    /// (groups over non-consecutive joints) and mixed interpolations (groups broken by cubic
    /// splines or a change of interpolation).
    #[test]
    fn shared_key_groups(
        spec in prop::collection::vec((any::<[bool; 3]>(), any::<[u8; 3]>()), GROUP_JOINTS),
        gaps in prop::collection::vec(0.01f32..0.3, 1..20),
        steps in prop::collection::vec(0.0f32..0.15, 1..80),
    ) {
        let mut t = -0.3f32;
        let ts: Vec<f32> = steps.iter().map(|d| { t += d; t }).collect();
        check_groups(&spec, &gaps, &ts)?;
    }
}

/// Every joint keyed LINEAR on one key array: one group per channel, spanning a full 8-lane
/// slerp batch and a tail, with key times hit exactly.
#[test]
fn full_groups_on_and_between_keys() {
    let spec: GroupSpec = vec![([true; 3], [1; 3]); GROUP_JOINTS];
    let gaps = [0.1, 0.25, 0.05, 0.3];
    let keys = times(&gaps);
    let mut ts: Vec<f32> = keys
        .iter()
        .flat_map(|&k| [k.next_down(), k, k.next_up()])
        .collect();
    ts.extend([-1.0, 0.0, 0.13, 0.41, 5.0]);
    check_groups(&spec, &gaps, &ts).unwrap();
    // The clip really is interleaved: each channel one group of all joints.
    let mut b = ClipBuilder::new("grouped");
    for j in 0..GROUP_JOINTS {
        for c in 0..3 {
            b = add_track(b, j, c, Interpolation::Linear, &keys);
        }
    }
    let clip = b.build().unwrap();
    for (i, tr) in clip.tracks().iter().enumerate() {
        assert_eq!(tr.value_stride as usize, GROUP_JOINTS, "track {i}");
        assert_eq!(tr.value_offset as usize % GROUP_JOINTS, i % GROUP_JOINTS);
        // The element accessors undo the interleaving: each track's keys, in order.
        let (v, q) = group_values(tr.target as usize, i / GROUP_JOINTS, keys.len());
        match tr.channel {
            Channel::Rotation => {
                assert_eq!(clip.quat_elements(tr).collect::<Vec<_>>(), q, "track {i}");
                assert_eq!(clip.vec3_elements(tr).count(), 0);
            }
            _ => {
                assert_eq!(clip.vec3_elements(tr).collect::<Vec<_>>(), v, "track {i}");
                assert_eq!(clip.quat_elements(tr).count(), 0);
            }
        }
    }
}
