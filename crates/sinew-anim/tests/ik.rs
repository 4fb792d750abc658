//! IK jobs: two-bone (reach, pole plane, unreachable, weight, soften, twist, non-direct chains,
//! target at the start), aim (offset forward through the target, up in the pole plane, target
//! at the joint) and foot placement (tilted plane, steps).

use glam::{Affine3A, Quat, Vec3};
use sinew_anim::ik::{
    AimIkJob, FootPlacementJob, GroundPlane, HeightField, IkError, LegSetup, TwoBoneIkJob,
    apply_correction, update_model_from,
};
use sinew_anim::{JointDef, LocalPose, Skeleton, Transform, local_to_model};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (x >> 40) as f32 / (1u64 << 24) as f32
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.next(), self.next(), self.next()) * 2.0 - Vec3::ONE;
            let l = v.length();
            if l > 0.2 && l <= 1.0 {
                return v / l;
            }
        }
    }
}

fn t(x: f32, y: f32, z: f32) -> Transform {
    Transform::from_translation(Vec3::new(x, y, z))
}

/// root → shoulder → twist → elbow → roll → wrist: the IK chain shoulder/elbow/wrist has an
/// intermediate joint in each bone. Bones 0.5 and 0.45; the elbow is bent a little, about its
/// local z.
fn arm() -> (Skeleton, usize, usize, usize) {
    let mut elbow = t(0.2, 0.0, 0.0);
    elbow.rotation = Quat::from_rotation_z(0.4);
    let mut twist = t(0.3, 0.0, 0.0);
    twist.rotation = Quat::from_rotation_x(0.3);
    let (s, _) = Skeleton::new(vec![
        JointDef::new("root", None, Transform::IDENTITY),
        JointDef::new("shoulder", Some(0), t(0.0, 1.0, 0.0)),
        JointDef::new("twist", Some(1), twist),
        JointDef::new("elbow", Some(2), elbow),
        JointDef::new("roll", Some(3), t(0.25, 0.0, 0.0)),
        JointDef::new("wrist", Some(4), t(0.2, 0.0, 0.0)),
    ])
    .unwrap();
    (s, 1, 3, 5)
}

fn pos(m: &Affine3A) -> Vec3 {
    Vec3::from(m.translation)
}

struct Solved {
    model: Vec<Affine3A>,
    reached: bool,
}

fn solve(
    skel: &Skeleton,
    target: Vec3,
    pole: Vec3,
    twist: f32,
    soften: f32,
    weight: f32,
) -> Solved {
    let (_, s, m, e) = arm();
    let mut pose = LocalPose::rest(skel, 0);
    let mut model = vec![Affine3A::IDENTITY; skel.len()];
    local_to_model(skel, &pose, None, &mut model).unwrap();
    let out = TwoBoneIkJob {
        start_joint: model[s],
        mid_joint: model[m],
        end_joint: model[e],
        target,
        pole_vector: pole,
        // Chosen so that (end − start) × (mid − start) points along it at rest: the elbow
        // bends about its local z, the rest bend puts the elbow on the −z side of that cross.
        mid_axis: -Vec3::Z,
        twist_angle: twist,
        soften,
        weight,
    }
    .run()
    .unwrap();
    assert!(out.start_correction.is_finite() && out.mid_correction.is_finite());
    apply_correction(&mut pose, s, out.start_correction);
    apply_correction(&mut pose, m, out.mid_correction);
    update_model_from(skel, &pose, None, s, &mut model).unwrap();
    // The partial update equals a full recomputation.
    let mut full = vec![Affine3A::IDENTITY; skel.len()];
    local_to_model(skel, &pose, None, &mut full).unwrap();
    for (a, b) in model.iter().zip(&full) {
        assert!(a.abs_diff_eq(*b, 1e-6));
    }
    Solved {
        model,
        reached: out.reached,
    }
}

fn lengths(skel: &Skeleton) -> (f32, f32) {
    let m = skel.rest_model();
    (
        (pos(&m[3]) - pos(&m[1])).length(),
        (pos(&m[5]) - pos(&m[3])).length(),
    )
}

#[test]
fn random_reachable_targets_are_reached_with_the_bend_in_the_pole_plane() {
    let (skel, s, m, e) = arm();
    let (l1, l2) = lengths(&skel);
    let chain = l1 + l2;
    let start = pos(&skel.rest_model()[s]);
    let mut rng = Rng(42);
    for case in 0..200 {
        let dir = rng.unit();
        let dist = (l1 - l2).abs() + 0.02 + rng.next() * (chain * 0.97 - (l1 - l2).abs() - 0.02);
        let target = start + dir * dist;
        let pole = loop {
            let p = rng.unit();
            if p.cross(dir).length() > 0.3 {
                break p;
            }
        };
        let r = solve(&skel, target, pole, 0.0, 1.0, 1.0);
        let end = pos(&r.model[e]);
        assert!(
            (end - target).length() < 1e-4 * chain,
            "case {case}: {end:?} vs {target:?}"
        );
        assert!(r.reached, "case {case}");
        let mid = pos(&r.model[m]) - start;
        let n = dir.cross(pole).normalize();
        assert!(
            mid.dot(n).abs() < 1e-4 * chain,
            "case {case}: off plane {}",
            mid.dot(n)
        );
        // On the pole's side of the start–target line.
        let pole_perp = (pole - dir * pole.dot(dir)).normalize();
        assert!(
            mid.dot(pole_perp) > 0.0,
            "case {case}: bends away from the pole"
        );
        // Bone lengths kept.
        assert!((mid.length() - l1).abs() < 1e-5);
    }
}

#[test]
fn unreachable_targets_give_a_straight_chain_towards_them() {
    let (skel, s, m, e) = arm();
    let (l1, l2) = lengths(&skel);
    let chain = l1 + l2;
    let start = pos(&skel.rest_model()[s]);
    let mut rng = Rng(5);
    for case in 0..50 {
        let dir = rng.unit();
        let target = start + dir * chain * (1.05 + rng.next());
        let r = solve(
            &skel,
            target,
            Vec3::Y.cross(dir).normalize_or(Vec3::X),
            0.0,
            1.0,
            1.0,
        );
        assert!(!r.reached, "case {case}");
        let end = pos(&r.model[e]);
        assert!(
            (end - (start + dir * chain)).length() < 1e-4 * chain,
            "case {case}: {end:?}"
        );
        let mid = pos(&r.model[m]) - start;
        assert!(
            (mid - dir * l1).length() < 1e-3 * chain,
            "case {case}: mid {mid:?}"
        );
    }
    // Closer than |l1 − l2| is not reachable either.
    let r = solve(&skel, start + Vec3::X * 0.01, Vec3::Y, 0.0, 1.0, 1.0);
    assert!(!r.reached);
}

#[test]
fn weight_zero_changes_nothing() {
    let (skel, s, m, e) = arm();
    let model = skel.rest_model();
    let out = TwoBoneIkJob {
        start_joint: model[s],
        mid_joint: model[m],
        end_joint: model[e],
        target: Vec3::new(0.3, 0.5, 0.2),
        pole_vector: Vec3::Z,
        mid_axis: -Vec3::Z,
        weight: 0.0,
        ..Default::default()
    }
    .run()
    .unwrap();
    assert_eq!(out.start_correction, Quat::IDENTITY);
    assert_eq!(out.mid_correction, Quat::IDENTITY);
    // Half weight is half the full rotation (slerp from identity).
    let full = TwoBoneIkJob {
        start_joint: model[s],
        mid_joint: model[m],
        end_joint: model[e],
        target: Vec3::new(0.3, 0.5, 0.2),
        pole_vector: Vec3::Z,
        mid_axis: -Vec3::Z,
        ..Default::default()
    };
    let a = full.run().unwrap();
    let h = TwoBoneIkJob {
        weight: 0.5,
        ..full
    }
    .run()
    .unwrap();
    let twice = h.start_correction * h.start_correction;
    assert!(sinew_math::quat::angle_between(twice, a.start_correction) < 1e-5);
}

#[test]
fn soften_matches_the_eased_distance() {
    let (skel, s, _m, e) = arm();
    let (l1, l2) = lengths(&skel);
    let chain = (l1 + l2) as f64;
    let start = pos(&skel.rest_model()[s]);
    let dir = Vec3::new(0.3, -0.8, 0.5).normalize();
    for (soften, ratio) in [(0.5f64, 0.9f64), (0.8, 0.95), (0.8, 1.3), (0.0, 0.6)] {
        let d = chain * ratio;
        // Worked out here: da = soften · L, ds = L − da, α = (d − da)/ds,
        // reach = da + ds − ds · 3⁴/(α + 3)⁴.
        let da = chain * soften;
        let ds = chain - da;
        let alpha = (d - da) / ds;
        let expect = da + ds - ds * 81.0 / (alpha + 3.0).powi(4);
        let target = start + dir * d as f32;
        let r = solve(&skel, target, Vec3::Z, 0.0, soften as f32, 1.0);
        let end = pos(&r.model[e]) - start;
        assert!(
            (end.length() as f64 - expect).abs() < 1e-4 * chain,
            "soften {soften} ratio {ratio}: {} vs {expect}",
            end.length()
        );
        assert!(end.normalize().dot(dir) > 1.0 - 1e-6);
        assert!(!r.reached);
    }
    // Below the softening threshold nothing changes: the target is reached exactly.
    let target = start + dir * (0.4 * chain as f32);
    let r = solve(&skel, target, Vec3::Z, 0.0, 0.5, 1.0);
    assert!((pos(&r.model[e]) - target).length() < 1e-4 * chain as f32);
    assert!(r.reached);
}

#[test]
fn twist_rotates_the_chain_plane_about_the_target_axis() {
    let (skel, s, m, e) = arm();
    let start = pos(&skel.rest_model()[s]);
    let target = start + Vec3::new(0.4, -0.3, 0.35);
    let axis = (target - start).normalize();
    let base = solve(&skel, target, Vec3::Y, 0.0, 1.0, 1.0);
    for twist in [0.3f32, -1.0, 2.5] {
        let r = solve(&skel, target, Vec3::Y, twist, 1.0, 1.0);
        // Expected: the untwisted elbow rotated by `twist` about start → target (Rodrigues).
        let v = pos(&base.model[m]) - start;
        let (sin, cos) = twist.sin_cos();
        let expect = start + v * cos + axis.cross(v) * sin + axis * axis.dot(v) * (1.0 - cos);
        assert!((pos(&r.model[m]) - expect).length() < 1e-4, "twist {twist}");
        assert!((pos(&r.model[e]) - target).length() < 1e-4);
    }
}

#[test]
fn target_at_the_start_gives_no_nan() {
    let (skel, s, m, e) = arm();
    let start = pos(&skel.rest_model()[s]);
    let r = solve(&skel, start, Vec3::Z, 0.0, 1.0, 1.0);
    assert!(r.model.iter().all(|a| a.is_finite()));
    assert!(!r.reached);
    let _ = (m, e);
    let r = solve(&skel, start, Vec3::Z, 0.0, 0.7, 1.0);
    assert!(r.model.iter().all(|a| a.is_finite()));
}

#[test]
fn bad_inputs_are_errors() {
    let job = TwoBoneIkJob {
        mid_axis: Vec3::new(0.0, 0.0, 2.0),
        ..Default::default()
    };
    assert!(matches!(
        job.run(),
        Err(IkError::NotNormalized {
            what: "mid_axis",
            ..
        })
    ));
    let job = TwoBoneIkJob {
        target: Vec3::NAN,
        ..Default::default()
    };
    assert!(matches!(
        job.run(),
        Err(IkError::NonFinite { what: "target", .. })
    ));
    let job = TwoBoneIkJob {
        start_joint: Affine3A::from_scale(Vec3::ZERO),
        ..Default::default()
    };
    assert!(matches!(
        job.run(),
        Err(IkError::Singular {
            what: "start_joint",
            ..
        })
    ));
}

#[test]
fn aim_points_the_offset_forward_axis_at_the_target() {
    let mut rng = Rng(77);
    let forward = Vec3::new(1.0, 0.2, 0.0).normalize();
    let up = Vec3::new(-0.2, 1.0, 0.0).normalize();
    let offset = Vec3::new(0.0, 0.1, 0.05);
    for case in 0..200 {
        let rot = Quat::from_scaled_axis(rng.unit() * 2.0);
        let joint = Affine3A::from_rotation_translation(rot, rng.unit());
        let target = Vec3::from(joint.translation) + rng.unit() * (0.5 + 2.0 * rng.next());
        let pole = rng.unit();
        let out = AimIkJob {
            joint,
            target,
            forward,
            offset,
            up,
            pole_vector: pole,
            twist_angle: 0.0,
            weight: 1.0,
        }
        .run()
        .unwrap();
        assert!(out.reached);
        let m = joint * Affine3A::from_quat(out.correction);
        let origin = m.transform_point3(offset);
        let dir = m.transform_vector3(forward);
        // atan2(|a × b|, a · b) in f64: accurate for small angles (acos is not).
        let (a, b) = (dir.as_dvec3(), (target - origin).as_dvec3());
        let angle = a.cross(b).length().atan2(a.dot(b));
        assert!(angle < 1e-4, "case {case}: {angle} rad");
        // The up axis lies in the plane of the aim direction and the pole, on its side.
        let to_target = target - Vec3::from(m.translation);
        let n = pole.cross(to_target);
        if n.length() > 1e-2 {
            let up_m = m.transform_vector3(up);
            assert!(up_m.dot(n.normalize()).abs() < 1e-4, "case {case}");
            assert!(
                up_m.dot(pole - to_target.normalize() * pole.dot(to_target.normalize())) > -1e-4
            );
        }
    }
}

#[test]
fn aim_at_the_joint_gives_no_correction() {
    let joint =
        Affine3A::from_rotation_translation(Quat::from_rotation_y(0.4), Vec3::new(1.0, 2.0, 3.0));
    let out = AimIkJob {
        joint,
        target: Vec3::new(1.0, 2.0, 3.0),
        ..Default::default()
    }
    .run()
    .unwrap();
    assert_eq!(out.correction, Quat::IDENTITY);
    assert!(!out.reached);
    // Weight 0: none either.
    let out = AimIkJob {
        joint,
        target: Vec3::new(5.0, 2.0, 3.0),
        weight: 0.0,
        ..Default::default()
    }
    .run()
    .unwrap();
    assert_eq!(out.correction, Quat::IDENTITY);
}

/// A biped in metres: pelvis at 1 m, thigh and shin 0.45 m with the knee 3 cm forward, ankle
/// 0.1 m above the sole (so the rest pose stands on y = 0), facing +z.
fn biped() -> (Skeleton, Vec<LegSetup>) {
    let mut joints = vec![
        JointDef::new("root", None, Transform::IDENTITY),
        JointDef::new("pelvis", Some(0), t(0.0, 1.0, 0.0)),
    ];
    let mut legs = Vec::new();
    for (side, x) in [("l", 0.1f32), ("r", -0.1)] {
        let hip = joints.len();
        joints.push(JointDef::new(
            format!("hip_{side}"),
            Some(1),
            t(x, 0.0, 0.0),
        ));
        joints.push(JointDef::new(
            format!("knee_{side}"),
            Some(hip),
            t(0.0, -0.45, 0.03),
        ));
        joints.push(JointDef::new(
            format!("ankle_{side}"),
            Some(hip + 1),
            t(0.0, -0.449, -0.03),
        ));
        joints.push(JointDef::new(
            format!("toe_{side}"),
            Some(hip + 2),
            t(0.0, -0.1, 0.15),
        ));
        legs.push(LegSetup {
            hip,
            knee: hip + 1,
            ankle: hip + 2,
            knee_axis: -Vec3::X,
            ankle_up: Vec3::Y,
            ankle_forward: Vec3::Z,
            ankle_height: 0.1,
        });
    }
    (Skeleton::new(joints).unwrap().0, legs)
}

fn knee_forward(model: &[Affine3A], leg: &LegSetup) -> f32 {
    let (h, k, a) = (
        pos(&model[leg.hip]),
        pos(&model[leg.knee]),
        pos(&model[leg.ankle]),
    );
    let d = (a - h).normalize();
    let off = (k - h) - d * (k - h).dot(d);
    off.dot(Vec3::Z)
}

fn place(ground: &dyn sinew_anim::ik::Ground) -> (Skeleton, Vec<LegSetup>, Vec<Affine3A>, f32) {
    let (skel, legs) = biped();
    let mut pose = LocalPose::rest(&skel, 0);
    let mut model = vec![Affine3A::IDENTITY; skel.len()];
    local_to_model(&skel, &pose, None, &mut model).unwrap();
    let out = FootPlacementJob {
        skeleton: &skel,
        legs: &legs,
        pelvis: 1,
        root: Affine3A::IDENTITY,
        up: Vec3::Y,
        forward: Vec3::Z,
        ray_height: 0.5,
        ray_length: 1.0,
        soften: 1.0,
        weight: 1.0,
        ground,
    }
    .run(&mut pose, &mut model)
    .unwrap();
    assert_eq!(out.grounded, 2);
    assert_eq!(out.reached, 2);
    assert!(model.iter().all(|m| m.is_finite()));
    let mut full = vec![Affine3A::IDENTITY; skel.len()];
    local_to_model(&skel, &pose, None, &mut full).unwrap();
    for (a, b) in model.iter().zip(&full) {
        assert!(a.abs_diff_eq(*b, 1e-5));
    }
    (skel, legs, model, out.pelvis_offset)
}

#[test]
fn feet_stand_on_a_tilted_plane() {
    let normal = Quat::from_rotation_x(-0.2) * Vec3::Y;
    let plane = GroundPlane {
        point: Vec3::new(0.0, -0.05, 0.0),
        normal,
    };
    let (_skel, legs, model, offset) = place(&plane);
    assert!(offset < 0.0);
    for leg in &legs {
        let ankle = pos(&model[leg.ankle]);
        let height = (ankle - plane.point).dot(normal);
        assert!((height - leg.ankle_height).abs() < 1e-3, "{height}");
        assert!(knee_forward(&model, leg) > 0.0);
        let up = model[leg.ankle].transform_vector3(leg.ankle_up).normalize();
        assert!(up.angle_between(normal) < 1e-3);
    }
}

#[test]
fn feet_stand_on_steps() {
    // x < 0: floor at −0.08; x > 0: a step at +0.12 (a one-cell ramp in between).
    let (w, d) = (21usize, 21usize);
    let heights = (0..d)
        .flat_map(|_| (0..w).map(|i| if i <= 10 { -0.08 } else { 0.12 }))
        .collect();
    let field = HeightField {
        origin: [-0.5, -0.5],
        cell: 0.05,
        width: w,
        depth: d,
        heights,
    };
    let (_skel, legs, model, offset) = place(&field);
    // Lowered by the right foot's correction: its target minus its rest ankle height.
    let rest_ankle = pos(&biped().0.rest_model()[legs[1].ankle]).y;
    assert!(
        (offset - (-0.08 + 0.1 - rest_ankle)).abs() < 1e-4,
        "{offset}"
    );
    for (leg, floor) in legs.iter().zip([0.12f32, -0.08]) {
        let ankle = pos(&model[leg.ankle]);
        assert!(
            (ankle.y - floor - leg.ankle_height).abs() < 1e-3,
            "{ankle:?}"
        );
        assert!(knee_forward(&model, leg) > 0.0);
    }
}
