//! The candy-wrapper test on the shared procedural arms (sinew-assets): at 180° twist LBS
//! collapses the middle (< 5 % of r) while DQS keeps the radius within 1 % everywhere; at 120°
//! bend DQS keeps the enclosed volume within 5 % of rest.

use glam::Vec3;
use sinew_assets::arms::{ArmRig, bend_pose, bent_arm, twist_arm, twist_pose};
use sinew_deform::skin::{SkinBinding, SkinInput, SkinMethod, SkinOutput, skin};
use sinew_math::SkinPalette;

fn deform(rig: &ArmRig, pose: &[glam::Affine3A; 2], method: SkinMethod) -> Vec<Vec3> {
    let binding =
        SkinBinding::new(rig.influences, rig.joints.clone(), rig.weights.clone(), 2).unwrap();
    let mut palette = SkinPalette::with_len(2);
    palette.set_from_matrices(&rig.skin_matrices(pose));
    let mut out = vec![Vec3::ZERO; rig.positions.len()];
    let mut nrm = vec![Vec3::ZERO; rig.positions.len()];
    skin(
        method,
        &binding,
        &palette,
        &SkinInput {
            positions: &rig.positions,
            normals: Some(&rig.normals),
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut out,
            normals: Some(&mut nrm),
            tangents: None,
        },
    )
    .unwrap();
    out
}

#[test]
fn twist_180_lbs_collapses_dqs_keeps_radius() {
    let rig = twist_arm();
    let pose = twist_pose(std::f32::consts::PI);
    let lbs = deform(&rig, &pose, SkinMethod::Lbs);
    let dqs = deform(&rig, &pose, SkinMethod::Dqs);
    let mid = rig.ring_radii(&lbs)[rig.rings / 2];
    assert!(
        mid.2 < 0.05 * rig.radius,
        "LBS mid-ring radius {} (r = {})",
        mid.2,
        rig.radius
    );
    for (i, (lo, _, hi)) in rig.ring_radii(&dqs).into_iter().enumerate() {
        assert!(
            (lo / rig.radius - 1.0).abs() < 0.01 && (hi / rig.radius - 1.0).abs() < 0.01,
            "DQS ring {i}: radius in [{lo}, {hi}], r = {}",
            rig.radius
        );
    }
    // The DQS twist is real: the far end is turned by 180°.
    let last = (rig.rings - 1) * rig.segments;
    assert!((dqs[last] - Vec3::new(rig.length, -rig.radius, 0.0)).length() < 1e-5);
}

#[test]
fn bend_120_dqs_keeps_volume() {
    let rig = bent_arm();
    let rest = rig.enclosed_volume(&rig.positions);
    let pose = bend_pose(120f32.to_radians());
    let dqs = deform(&rig, &pose, SkinMethod::Dqs);
    let lbs = deform(&rig, &pose, SkinMethod::Lbs);
    let vd = rig.enclosed_volume(&dqs) / rest;
    let vl = rig.enclosed_volume(&lbs) / rest;
    assert!((vd - 1.0).abs() < 0.05, "DQS volume ratio {vd}");
    // LBS loses more volume than DQS at the elbow.
    assert!(vl < vd, "LBS {vl} vs DQS {vd}");
}
