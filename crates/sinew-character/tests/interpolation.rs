//! InterpolationTest.glb on a `CharacterInstance`: the blended local pose of every node for each
//! of the 9 clips (STEP, LINEAR, CUBICSPLINE of T, R and S), at key times and between them,
//! equals the f64 spec reference of `common::reference`.
#![cfg(feature = "gltf")]

mod common;

use common::reference;
use sinew_deform::skin::SkinMethod;

#[test]
fn instance_pose_matches_the_spec_reference() {
    let l = common::load(&common::model("InterpolationTest/InterpolationTest.glb"));
    let node_to_joint = sinew_gltf::anim::to_anim(&l.gltf).unwrap().node_to_joint;
    assert_eq!(l.character.clips.len(), 9);
    let mut checked = 0;
    for (ai, a) in l.gltf.animations.iter().enumerate() {
        let mut inst = common::instance(&l.character, Some(ai), SkinMethod::Lbs);
        let mut times = a.key_times();
        times.extend(
            a.key_times()
                .windows(2)
                .map(|w| w[0] + 0.37 * (w[1] - w[0])),
        );
        for t in times {
            common::pose_at(&mut inst, t);
            let e = reference::sample(&l.doc, &l.buffers, ai, t as f64);
            let pose = inst.pose();
            for (node, &j) in node_to_joint.iter().enumerate() {
                let j = j as usize;
                let q = pose.rotations[j].to_array().map(f64::from);
                let sign = if (0..4).map(|i| q[i] * e.r[node][i]).sum::<f64>() < 0.0 {
                    -1.0
                } else {
                    1.0
                };
                let pairs = pose.translations[j]
                    .to_array()
                    .map(f64::from)
                    .into_iter()
                    .zip(e.t[node])
                    .chain(
                        pose.scales[j]
                            .to_array()
                            .map(f64::from)
                            .into_iter()
                            .zip(e.s[node]),
                    )
                    .chain(q.into_iter().map(|x| sign * x).zip(e.r[node]));
                for (g, x) in pairs {
                    assert!(
                        (g - x).abs() <= 1e-5 * x.abs().max(1.0),
                        "clip {ai} {:?} t={t} node {node}: got {g}, expected {x}",
                        a.name
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "only {checked} node poses checked");
}
