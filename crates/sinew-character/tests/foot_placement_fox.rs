//! Foot placement on the shared Fox, scaled to metres (its file is in centimetres): the hind
//! paws stand on a tilted plane and on steps within 1 mm, the knees bend forward, nothing is
//! NaN. The Walk clip's pose at several times is placed by `FootPlacementJob`, the job
//! `sinew_character::ik::apply` runs for a `FootTask`.

use std::sync::Arc;

use glam::{Affine3A, Quat, Vec3};
use sinew_anim::ik::{FootPlacementJob, Ground, GroundPlane, HeightField, LegSetup};
use sinew_anim::{JointDef, LocalPose, RotationMode, Skeleton, local_to_model, sample_uncached};

struct Fox {
    skeleton: Skeleton,
    walk: sinew_anim::Clip,
}

/// The Fox's skeleton with every rest translation in metres, and its Walk clip with
/// translations in metres too.
fn fox() -> Fox {
    let g = sinew_gltf::load(sinew_testdata::gltf("Fox/Fox.glb")).unwrap();
    let a = sinew_gltf::anim::to_anim(&g).unwrap();
    let s = &a.skeleton;
    let joints = (0..s.len())
        .map(|j| {
            let mut t = s.rest_transform(j).unwrap();
            t.translation *= 0.01;
            JointDef::new(s.names()[j].clone(), s.parent(j), t)
        })
        .collect();
    let (skeleton, remap) = Skeleton::new(joints).unwrap();
    assert!(remap.is_identity());
    let walk = a.clips.iter().find(|c| c.name() == "Walk").unwrap();
    // The clip's translation keys in metres: rebuild it through the scaled rest (the clip's
    // translations are the joints' offsets, so scaling them scales the fox uniformly).
    let mut b = sinew_anim::ClipBuilder::new("Walk (m)");
    for t in walk.tracks() {
        let times = walk.track_times(t).to_vec();
        match t.channel {
            sinew_anim::Channel::Translation => {
                let v: Vec<Vec3> = walk.vec3_elements(t).map(|v| v * 0.01).collect();
                b = b.translation(t.target as usize, t.interpolation, &times, &v);
            }
            sinew_anim::Channel::Rotation => {
                let v: Vec<Quat> = walk.quat_elements(t).collect();
                b = b.rotation(t.target as usize, t.interpolation, &times, &v);
            }
            sinew_anim::Channel::Scale => {
                let v: Vec<Vec3> = walk.vec3_elements(t).collect();
                b = b.scale(t.target as usize, t.interpolation, &times, &v);
            }
            sinew_anim::Channel::MorphWeights => {}
        }
    }
    Fox {
        skeleton,
        walk: b.build().unwrap(),
    }
}

fn pos(m: &Affine3A) -> Vec3 {
    Vec3::from(m.translation)
}

struct Placed {
    model: Vec<Affine3A>,
    legs: Vec<LegSetup>,
    forward: Vec3,
}

fn place(fox: &Fox, time: f32, ground: &dyn Ground) -> Placed {
    let s = &fox.skeleton;
    let mut pose = LocalPose::rest(s, 0);
    sample_uncached(&fox.walk, s, time, RotationMode::Slerp, &mut pose).unwrap();
    let mut model = vec![Affine3A::IDENTITY; s.len()];
    local_to_model(s, &pose, None, &mut model).unwrap();
    let j = |n: &str| s.find(n).unwrap();
    let hip = j("b_Hip_01");
    let head = j("b_Head_05");
    let forward = (pos(&model[head]) - pos(&model[hip])) * Vec3::new(1.0, 0.0, 1.0);
    let forward = forward.normalize();
    let rest = s.rest_model();
    let legs: Vec<LegSetup> = [
        ("b_LeftLeg01_015", "b_LeftLeg02_016", "b_LeftFoot01_017"),
        ("b_RightLeg01_019", "b_RightLeg02_020", "b_RightFoot01_021"),
    ]
    .iter()
    .map(|&(h, k, a)| {
        let (h, k, a) = (j(h), j(k), j(a));
        // Bend axis: the chain plane's normal in the knee's frame, oriented as the job wants
        // ((end − start) × (mid − start)).
        let p = |i: usize| pos(&model[i]);
        let n = (p(a) - p(h)).cross(p(k) - p(h)).normalize();
        let inv_ankle = model[a].inverse();
        LegSetup {
            hip: h,
            knee: k,
            ankle: a,
            knee_axis: model[k].inverse().transform_vector3(n).normalize(),
            ankle_up: inv_ankle.transform_vector3(Vec3::Y).normalize(),
            ankle_forward: inv_ankle.transform_vector3(forward).normalize(),
            // The rest ankle height above y = 0, where the fox stands.
            ankle_height: pos(&rest[a]).y,
        }
    })
    .collect();
    let out = FootPlacementJob {
        skeleton: s,
        legs: &legs,
        pelvis: hip,
        root: Affine3A::IDENTITY,
        up: Vec3::Y,
        forward,
        ray_height: 0.5,
        ray_length: 1.0,
        soften: 1.0,
        weight: 1.0,
        ground,
    }
    .run(&mut pose, &mut model)
    .unwrap();
    assert_eq!(out.grounded, 2, "t={time}");
    assert_eq!(out.reached, 2, "t={time}");
    assert!(model.iter().all(|m| m.is_finite()));
    Placed {
        model,
        legs,
        forward,
    }
}

fn knee_forward(p: &Placed, leg: &LegSetup) -> f32 {
    let (h, k, a) = (
        pos(&p.model[leg.hip]),
        pos(&p.model[leg.knee]),
        pos(&p.model[leg.ankle]),
    );
    let d = (a - h).normalize();
    ((k - h) - d * (k - h).dot(d)).dot(p.forward)
}

#[test]
fn fox_hind_paws_on_a_tilted_plane() {
    let fox = fox();
    let normal = (Quat::from_rotation_x(0.15) * Quat::from_rotation_z(0.1)) * Vec3::Y;
    let plane = Arc::new(GroundPlane {
        point: Vec3::new(0.0, -0.03, 0.0),
        normal,
    });
    for time in [0.0f32, 0.2, 0.45] {
        let p = place(&fox, time, plane.as_ref());
        for leg in &p.legs {
            let height = (pos(&p.model[leg.ankle]) - plane.point).dot(normal);
            assert!(
                (height - leg.ankle_height).abs() < 1e-3,
                "t={time}: {height} vs {}",
                leg.ankle_height
            );
            assert!(
                knee_forward(&p, leg) > 0.0,
                "t={time}: knee bends backwards"
            );
        }
    }
}

#[test]
fn fox_hind_paws_on_steps() {
    let fox = fox();
    // Left of x = 0 a step 4 cm up, right of it 3 cm down (one-cell ramp between).
    let (w, d) = (41usize, 41usize);
    let heights = (0..d)
        .flat_map(|_| (0..w).map(|i| if i <= 20 { -0.03 } else { 0.04 }))
        .collect();
    let field = HeightField {
        origin: [-0.2, -0.2],
        cell: 0.01,
        width: w,
        depth: d,
        heights,
    };
    for time in [0.0f32, 0.3] {
        let p = place(&fox, time, &field);
        for leg in &p.legs {
            let a = pos(&p.model[leg.ankle]);
            let floor = field.height_gradient(a.x, a.z).0;
            assert!(
                (a.y - floor - leg.ankle_height).abs() < 1e-3,
                "t={time}: {a:?} over {floor}"
            );
            assert!(knee_forward(&p, leg) > 0.0, "t={time}");
        }
    }
}
