//! InterpolationTest.glb: each of the 9 clips, converted with `sinew_gltf::anim::to_anim` and
//! sampled by `sinew_anim::sample` (the sampler every character runs through) at key times,
//! between keys and outside the key range, equals the glTF 2.0 spec formulas evaluated here in
//! f64 on data read with the `gltf` crate's reader (an independent decoding path).

mod common;

use gltf::animation::util::ReadOutputs;
use gltf::animation::{Interpolation, Property};
use sinew_anim::{LocalPose, RotationMode, SamplingContext};

type V = Vec<f64>;

fn lerp(a: &[f64], b: &[f64], s: f64) -> V {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
}

fn normalize(v: V) -> V {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

/// The spec's slerp (Appendix "Interpolation"): shortest path, then the sine formula.
fn slerp(a: &[f64], b: &[f64], s: f64) -> V {
    let mut d: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let b: V = if d < 0.0 {
        d = -d;
        b.iter().map(|x| -x).collect()
    } else {
        b.to_vec()
    };
    if d > 0.999_999 {
        return normalize(lerp(a, &b, s));
    }
    let th = d.acos();
    let (wa, wb) = (((1.0 - s) * th).sin() / th.sin(), (s * th).sin() / th.sin());
    a.iter().zip(&b).map(|(x, y)| wa * x + wb * y).collect()
}

/// Reference value of a sampler at `t`. `keys[k]` is the value (for cubic: [in, value, out]).
fn reference(interp: Interpolation, rotation: bool, times: &[f64], keys: &[Vec<V>], t: f64) -> V {
    let value = |k: usize| {
        if interp == Interpolation::CubicSpline {
            keys[k][1].clone()
        } else {
            keys[k][0].clone()
        }
    };
    let n = times.len();
    if t <= times[0] {
        return value(0);
    }
    if t >= times[n - 1] {
        return value(n - 1);
    }
    let k = (0..n - 1).rev().find(|&k| times[k] <= t).unwrap();
    let td = times[k + 1] - times[k];
    let s = (t - times[k]) / td;
    match interp {
        Interpolation::Step => value(k),
        Interpolation::Linear if rotation => slerp(&value(k), &value(k + 1), s),
        Interpolation::Linear => lerp(&value(k), &value(k + 1), s),
        Interpolation::CubicSpline => {
            let (vk, bk) = (&keys[k][1], &keys[k][2]);
            let (vk1, ak1) = (&keys[k + 1][1], &keys[k + 1][0]);
            let (s2, s3) = (s * s, s * s * s);
            let r: V = (0..vk.len())
                .map(|i| {
                    (2.0 * s3 - 3.0 * s2 + 1.0) * vk[i]
                        + (s3 - 2.0 * s2 + s) * td * bk[i]
                        + (-2.0 * s3 + 3.0 * s2) * vk1[i]
                        + (s3 - s2) * td * ak1[i]
                })
                .collect();
            if rotation { normalize(r) } else { r }
        }
    }
}

#[test]
fn interpolation_test_matches_the_spec() {
    let path = common::model("InterpolationTest/InterpolationTest.glb");
    let model = sinew_gltf::load(&path).unwrap();
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    assert_eq!(doc.animations().count(), 9);
    let am = sinew_gltf::anim::to_anim(&model).unwrap();
    let mut pose = LocalPose::rest(&am.skeleton, am.morph_count);
    let mut ctx = SamplingContext::new();
    let mut checked = 0;
    for (ai, anim) in doc.animations().enumerate() {
        for ch in anim.channels() {
            let r = ch.reader(|b| Some(&buffers[b.index()]));
            let times: Vec<f64> = r.read_inputs().unwrap().map(f64::from).collect();
            let flat: Vec<V> = match r.read_outputs().unwrap() {
                ReadOutputs::Translations(it) | ReadOutputs::Scales(it) => {
                    it.map(|v| v.iter().map(|&x| x as f64).collect()).collect()
                }
                ReadOutputs::Rotations(it) => it
                    .into_f32()
                    .map(|v| v.iter().map(|&x| x as f64).collect())
                    .collect(),
                ReadOutputs::MorphTargetWeights(_) => {
                    unreachable!("InterpolationTest has no weights")
                }
            };
            let interp = ch.sampler().interpolation();
            let rotation = ch.target().property() == Property::Rotation;
            let parts = if interp == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            let keys: Vec<Vec<V>> = flat.chunks(parts).map(|c| c.to_vec()).collect();
            let keys: Vec<Vec<V>> = if rotation && interp != Interpolation::CubicSpline {
                keys.into_iter()
                    .map(|k| vec![normalize(k[0].clone())])
                    .collect()
            } else {
                keys
            };
            let node = ch.target().node().index();
            let joint = am.node_to_joint[node] as usize;
            let mut ts = vec![times[0] - 0.5, times[times.len() - 1] + 0.5];
            for w in times.windows(2) {
                ts.extend([
                    w[0],
                    w[0] + 0.25 * (w[1] - w[0]),
                    0.5 * (w[0] + w[1]),
                    w[0] + 0.9 * (w[1] - w[0]),
                ]);
            }
            ts.push(times[times.len() - 1]);
            for &t in &ts {
                let expect = reference(interp, rotation, &times, &keys, t);
                sinew_anim::sample(
                    &am.clips[ai],
                    &am.skeleton,
                    &mut ctx,
                    t as f32,
                    RotationMode::Slerp,
                    &mut pose,
                )
                .unwrap();
                let got: Vec<f64> = match ch.target().property() {
                    Property::Translation => {
                        pose.translations[joint].to_array().map(f64::from).to_vec()
                    }
                    Property::Scale => pose.scales[joint].to_array().map(f64::from).to_vec(),
                    Property::Rotation => pose.rotations[joint].to_array().map(f64::from).to_vec(),
                    Property::MorphTargetWeights => unreachable!(),
                };
                // Quaternions q and -q are the same rotation.
                let sign =
                    if rotation && got.iter().zip(&expect).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                        -1.0
                    } else {
                        1.0
                    };
                for (g, e) in got.iter().zip(&expect) {
                    assert!(
                        (sign * g - e).abs() <= 1e-5 * e.abs().max(1.0),
                        "clip {ai} {:?} {:?} node {node} t={t}: got {got:?}, expected {expect:?}",
                        anim.name(),
                        interp
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "only {checked} samples checked");
}
