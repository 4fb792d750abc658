//! The built-in character: a 22-joint humanoid skeleton (Y up, facing +Z, T-pose rest), a
//! skinned mesh of merged per-bone capsules (about 6,000 vertices, 4 influences per vertex,
//! weights from distance to the neighbouring bones, normalised), inverse bind matrices of the
//! rest pose, and two procedural looping clips, `walk` (1.0 s) and `run` (0.7 s), keyed at
//! 30 keys/s, with events `foot_l` / `foot_r` at the foot contacts. The clips play in place
//! (the hips bob and sway but do not travel).

use std::f32::consts::{PI, TAU};

use glam::{Quat, Vec3};
use sinew_anim::{Clip, ClipBuilder, Interpolation, JointDef, Skeleton, Skin, Transform};

/// Influences per vertex in [`CharacterMesh`].
pub const INFLUENCES: usize = 4;

/// The character's mesh streams (structure of arrays, as sinew-deform takes them).
#[derive(Clone, Debug, PartialEq)]
pub struct CharacterMesh {
    /// Bind-pose positions, metres.
    pub positions: Vec<Vec3>,
    /// Bind-pose unit normals.
    pub normals: Vec<Vec3>,
    /// Triangle list (counter-clockwise seen from outside).
    pub indices: Vec<u32>,
    /// [`INFLUENCES`] skin joint indices per vertex.
    pub joints: Vec<u16>,
    /// [`INFLUENCES`] weights per vertex, summing to 1, heaviest first, zero-padded.
    pub weights: Vec<f32>,
    /// Influences per vertex (= [`INFLUENCES`]).
    pub influences: usize,
}

/// Skeleton, skin, mesh and clips of the built-in character.
#[derive(Clone, Debug)]
pub struct Character {
    /// 22 joints, hips first.
    pub skeleton: Skeleton,
    /// Every skeleton joint, in skeleton order, bound at the rest pose.
    pub skin: Skin,
    /// The skinned mesh.
    pub mesh: CharacterMesh,
    /// `walk` then `run`.
    pub clips: Vec<Clip>,
}

impl Character {
    /// The clip with this name.
    pub fn clip(&self, name: &str) -> Option<&Clip> {
        self.clips.iter().find(|c| c.name() == name)
    }
}

/// Joint names, in skeleton order.
pub const JOINT_NAMES: [&str; 22] = [
    "hips",
    "spine",
    "spine1",
    "spine2",
    "neck",
    "head",
    "shoulder_l",
    "upper_arm_l",
    "forearm_l",
    "hand_l",
    "shoulder_r",
    "upper_arm_r",
    "forearm_r",
    "hand_r",
    "thigh_l",
    "shin_l",
    "foot_l",
    "toe_l",
    "thigh_r",
    "shin_r",
    "foot_r",
    "toe_r",
];

const HIPS: usize = 0;
const SPINE: usize = 1;
const SPINE2: usize = 3;
const NECK: usize = 4;
const HEAD: usize = 5;
const UPPER_ARM: [usize; 2] = [7, 11];
const FOREARM: [usize; 2] = [8, 12];
const THIGH: [usize; 2] = [14, 18];
const SHIN: [usize; 2] = [15, 19];
const FOOT: [usize; 2] = [16, 20];
const TOE: [usize; 2] = [17, 21];

/// Hips height in the rest pose, metres.
pub const HIPS_HEIGHT: f32 = 1.0;

fn joint_defs() -> Vec<JointDef> {
    let v = Vec3::new;
    // (parent, local offset); left is +X (the character faces +Z).
    let table: [(Option<usize>, Vec3); 22] = [
        (None, v(0.0, HIPS_HEIGHT, 0.0)),
        (Some(0), v(0.0, 0.10, 0.0)),
        (Some(1), v(0.0, 0.15, 0.0)),
        (Some(2), v(0.0, 0.15, 0.0)),
        (Some(3), v(0.0, 0.15, 0.0)),
        (Some(4), v(0.0, 0.10, 0.0)),
        (Some(3), v(0.08, 0.10, 0.0)),
        (Some(6), v(0.12, 0.0, 0.0)),
        (Some(7), v(0.28, 0.0, 0.0)),
        (Some(8), v(0.25, 0.0, 0.0)),
        (Some(3), v(-0.08, 0.10, 0.0)),
        (Some(10), v(-0.12, 0.0, 0.0)),
        (Some(11), v(-0.28, 0.0, 0.0)),
        (Some(12), v(-0.25, 0.0, 0.0)),
        (Some(0), v(0.10, -0.05, 0.0)),
        (Some(14), v(0.0, -0.45, 0.0)),
        (Some(15), v(0.0, -0.42, 0.0)),
        (Some(16), v(0.0, -0.06, 0.14)),
        (Some(0), v(-0.10, -0.05, 0.0)),
        (Some(18), v(0.0, -0.45, 0.0)),
        (Some(19), v(0.0, -0.42, 0.0)),
        (Some(20), v(0.0, -0.06, 0.14)),
    ];
    table
        .iter()
        .zip(JOINT_NAMES)
        .map(|(&(parent, t), name)| JointDef::new(name, parent, Transform::from_translation(t)))
        .collect()
}

/// One capsule of the mesh: owned by `joint`, from model point `a` to `b`.
struct Bone {
    joint: usize,
    a: Vec3,
    b: Vec3,
    radius: f32,
}

fn bones(model: &[Vec3]) -> Vec<Bone> {
    let seg = |joint: usize, child: usize, radius: f32| Bone {
        joint,
        a: model[joint],
        b: model[child],
        radius,
    };
    let tip = |joint: usize, d: Vec3, radius: f32| Bone {
        joint,
        a: model[joint],
        b: model[joint] + d,
        radius,
    };
    let mut v = vec![
        Bone {
            joint: HIPS,
            a: model[THIGH[0]],
            b: model[THIGH[1]],
            radius: 0.12,
        },
        seg(HIPS, SPINE, 0.13),
        seg(SPINE, 2, 0.14),
        seg(2, SPINE2, 0.15),
        seg(SPINE2, NECK, 0.13),
        seg(NECK, HEAD, 0.05),
        tip(HEAD, Vec3::new(0.0, 0.2, 0.02), 0.1),
    ];
    for side in 0..2 {
        let s = if side == 0 { 1.0 } else { -1.0 };
        let shoulder = UPPER_ARM[side] - 1;
        v.push(seg(shoulder, UPPER_ARM[side], 0.05));
        v.push(seg(UPPER_ARM[side], FOREARM[side], 0.05));
        v.push(seg(FOREARM[side], FOREARM[side] + 1, 0.04));
        v.push(tip(FOREARM[side] + 1, Vec3::new(0.1 * s, 0.0, 0.0), 0.035));
        v.push(seg(THIGH[side], SHIN[side], 0.08));
        v.push(seg(SHIN[side], FOOT[side], 0.06));
        v.push(seg(FOOT[side], TOE[side], 0.045));
        v.push(tip(TOE[side], Vec3::new(0.0, 0.0, 0.06), 0.035));
    }
    v
}

/// Distance from `p` to segment `a b`.
fn seg_dist(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
    (p - (a + ab * t)).length()
}

const AROUND: usize = 24;
const CAP_RINGS: usize = 6;
const BODY_RINGS: usize = 10;

/// Appends a capsule around `bone` (rings × AROUND vertices, pole rings degenerate).
fn capsule(bone: &Bone, pos: &mut Vec<Vec3>, nrm: &mut Vec<Vec3>, idx: &mut Vec<u32>) {
    let axis = (bone.b - bone.a).normalize();
    let len = (bone.b - bone.a).length();
    let (u, w) = axis.any_orthonormal_pair();
    let base = pos.len() as u32;
    // (height along the axis, ring radius factor, axial normal component)
    let mut rings: Vec<(f32, f32, f32)> = Vec::new();
    for i in 0..=CAP_RINGS {
        let phi = -PI / 2.0 + (i as f32 / CAP_RINGS as f32) * (PI / 2.0);
        rings.push((bone.radius * phi.sin(), phi.cos(), phi.sin()));
    }
    for i in 1..BODY_RINGS {
        rings.push((len * i as f32 / BODY_RINGS as f32, 1.0, 0.0));
    }
    for i in 0..=CAP_RINGS {
        let phi = (i as f32 / CAP_RINGS as f32) * (PI / 2.0);
        rings.push((len + bone.radius * phi.sin(), phi.cos(), phi.sin()));
    }
    for &(h, rho, nz) in &rings {
        for k in 0..AROUND {
            let a = TAU * k as f32 / AROUND as f32;
            let radial = u * a.cos() + w * a.sin();
            pos.push(bone.a + axis * h + radial * (bone.radius * rho));
            nrm.push((radial * rho + axis * nz).normalize());
        }
    }
    for r in 0..rings.len() as u32 - 1 {
        for k in 0..AROUND as u32 {
            let k1 = (k + 1) % AROUND as u32;
            let (a, b) = (base + r * AROUND as u32 + k, base + r * AROUND as u32 + k1);
            let (c, d) = (a + AROUND as u32, b + AROUND as u32);
            idx.extend_from_slice(&[a, b, d, a, d, c]);
        }
    }
}

fn mesh(skeleton: &Skeleton) -> CharacterMesh {
    let model: Vec<Vec3> = skeleton
        .rest_model()
        .iter()
        .map(|m| Vec3::from(m.translation))
        .collect();
    let bones = bones(&model);
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    let mut joints = Vec::new();
    let mut weights = Vec::new();
    for (bi, bone) in bones.iter().enumerate() {
        let start = positions.len();
        capsule(bone, &mut positions, &mut normals, &mut indices);
        // Candidate bones: this one, and those whose joint is this joint's parent or child.
        let parent = skeleton.parent(bone.joint);
        let cands: Vec<usize> = (0..bones.len())
            .filter(|&o| {
                let j = bones[o].joint;
                o == bi
                    || j == bone.joint
                    || Some(j) == parent
                    || skeleton.parent(j) == Some(bone.joint)
            })
            .collect();
        for p in &positions[start..] {
            // Weight ∝ 1 / (d / r)^4 per joint (a joint's bones merged by the nearest), top 4.
            let mut per_joint: Vec<(u16, f32)> = Vec::new();
            for &o in &cands {
                let d = seg_dist(*p, bones[o].a, bones[o].b) / bones[o].radius;
                let w = 1.0 / (d.powi(4) + 1e-3);
                let j = bones[o].joint as u16;
                match per_joint.iter_mut().find(|e| e.0 == j) {
                    Some(e) => e.1 = e.1.max(w),
                    None => per_joint.push((j, w)),
                }
            }
            per_joint.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            per_joint.truncate(INFLUENCES);
            let sum: f32 = per_joint.iter().map(|e| e.1).sum();
            for k in 0..INFLUENCES {
                let (j, w) = per_joint.get(k).copied().unwrap_or((per_joint[0].0, 0.0));
                joints.push(j);
                weights.push(w / sum);
            }
        }
    }
    CharacterMesh {
        positions,
        normals,
        indices,
        joints,
        weights,
        influences: INFLUENCES,
    }
}

/// Keys per second of the procedural clips.
pub const KEYS_PER_SECOND: f32 = 30.0;

struct Gait {
    name: &'static str,
    period: f32,
    thigh: f32,
    knee: f32,
    arm: f32,
    elbow: f32,
    bob: f32,
    lean: f32,
    twist: f32,
}

/// A looping gait: phase `p = 2π t / period`; the left thigh swings forward by `thigh·sin p`
/// (forward-most, heel strike, at `t = period/4`), the right half a period later; arms swing
/// opposite. Rotations about +X move a hanging limb's end backwards (−Z).
fn gait(skeleton: &Skeleton, g: &Gait) -> Clip {
    let n = (g.period * KEYS_PER_SECOND).round() as usize;
    let times: Vec<f32> = (0..=n).map(|k| g.period * k as f32 / n as f32).collect();
    let phase = |t: f32| TAU * t / g.period;
    let mut b = ClipBuilder::new(g.name).duration(g.period);
    let rest = skeleton.rest();
    let rot = |f: &dyn Fn(f32) -> Quat| -> Vec<Quat> {
        times.iter().map(|&t| f(phase(t)).normalize()).collect()
    };

    let hips_t: Vec<Vec3> = times
        .iter()
        .map(|&t| {
            let p = phase(t);
            rest.translations[HIPS]
                + Vec3::new(0.02 * p.sin(), -g.bob * (0.5 + 0.5 * (2.0 * p).cos()), 0.0)
        })
        .collect();
    b = b.translation(HIPS, Interpolation::Linear, &times, &hips_t);
    b = b.rotation(
        HIPS,
        Interpolation::Linear,
        &times,
        &rot(&|p| Quat::from_rotation_y(g.twist * p.sin())),
    );
    b = b.rotation(
        SPINE,
        Interpolation::Linear,
        &times,
        &rot(&|p| Quat::from_rotation_x(g.lean) * Quat::from_rotation_z(0.03 * p.sin())),
    );
    b = b.rotation(
        SPINE2,
        Interpolation::Linear,
        &times,
        &rot(&|p| Quat::from_rotation_y(-1.5 * g.twist * p.sin())),
    );
    b = b.rotation(
        HEAD,
        Interpolation::Linear,
        &times,
        &rot(&|p| Quat::from_rotation_x(-g.lean + 0.02 * (2.0 * p).sin())),
    );
    for side in 0..2 {
        let off = if side == 0 { 0.0 } else { PI };
        let s = if side == 0 { 1.0 } else { -1.0 };
        // Legs: thigh swing (negative X rotation = forward), knee bends during the swing phase.
        b = b.rotation(
            THIGH[side],
            Interpolation::Linear,
            &times,
            &rot(&|p| Quat::from_rotation_x(-g.thigh * (p + off).sin())),
        );
        b = b.rotation(
            SHIN[side],
            Interpolation::Linear,
            &times,
            &rot(&|p| {
                Quat::from_rotation_x(g.knee * (0.5 - 0.5 * (p + off + 0.6 * PI).cos()).powi(2))
            }),
        );
        b = b.rotation(
            FOOT[side],
            Interpolation::Linear,
            &times,
            &rot(&|p| Quat::from_rotation_x(0.25 * g.thigh * (p + off).cos())),
        );
        // Arms: lowered from the T-pose (about Z), swinging opposite to the leg of their side;
        // elbows bend forward (+Z).
        b = b.rotation(
            UPPER_ARM[side],
            Interpolation::Linear,
            &times,
            &rot(&|p| {
                Quat::from_rotation_x(g.arm * (p + off).sin()) * Quat::from_rotation_z(-1.3 * s)
            }),
        );
        b = b.rotation(
            FOREARM[side],
            Interpolation::Linear,
            &times,
            &rot(&|p| Quat::from_rotation_y(-s * (g.elbow + 0.3 * g.elbow * (p + off).sin()))),
        );
    }
    b.event("foot_l", g.period * 0.25)
        .event("foot_r", g.period * 0.75)
        .build()
        .expect("procedural gait clips are valid")
}

/// The built-in character. Deterministic; builds in a few milliseconds.
pub fn character() -> Character {
    let (skeleton, _) = Skeleton::new(joint_defs()).expect("built-in skeleton is valid");
    let all: Vec<u16> = (0..skeleton.len() as u16).collect();
    let skin = Skin::from_rest(&skeleton, all).expect("built-in skin is valid");
    let mesh = mesh(&skeleton);
    let walk = Gait {
        name: "walk",
        period: 1.0,
        thigh: 0.45,
        knee: 0.9,
        arm: 0.35,
        elbow: 0.3,
        bob: 0.03,
        lean: 0.05,
        twist: 0.08,
    };
    let run = Gait {
        name: "run",
        period: 0.7,
        thigh: 0.8,
        knee: 1.6,
        arm: 0.7,
        elbow: 1.2,
        bob: 0.06,
        lean: 0.25,
        twist: 0.15,
    };
    let clips = vec![gait(&skeleton, &walk), gait(&skeleton, &run)];
    Character {
        skeleton,
        skin,
        mesh,
        clips,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sinew_anim::{
        LocalPose, RotationMode, SamplingContext, SkinPalette, compute_palette, local_to_model,
        sample,
    };

    #[test]
    fn character_is_complete_and_consistent() {
        let c = character();
        assert_eq!(c.skeleton.len(), 22);
        assert_eq!(c.skin.len(), 22);
        let n = c.mesh.positions.len();
        assert!((2000..20_000).contains(&n), "{n} vertices");
        assert_eq!(c.mesh.normals.len(), n);
        assert_eq!(c.mesh.joints.len(), 4 * n);
        assert_eq!(c.mesh.weights.len(), 4 * n);
        assert_eq!(c.mesh.indices.len() % 3, 0);
        assert!(c.mesh.indices.iter().all(|&i| (i as usize) < n));
        for v in 0..n {
            let w = &c.mesh.weights[4 * v..4 * v + 4];
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5, "vertex {v}");
            assert!(w.windows(2).all(|p| p[0] >= p[1]) && w.iter().all(|x| *x >= 0.0));
            assert!(
                c.mesh.joints[4 * v..4 * v + 4]
                    .iter()
                    .all(|&j| (j as usize) < c.skin.len())
            );
            assert!((c.mesh.normals[v].length() - 1.0).abs() < 1e-4);
        }
        // Feet near the ground, head near 1.75 m.
        let model = c.skeleton.rest_model();
        assert!(model[TOE[0]].translation.y.abs() < 0.05);
        assert!((model[HEAD].translation.y - 1.65).abs() < 0.01);
    }

    #[test]
    fn clips_loop_with_foot_events() {
        let c = character();
        for name in ["walk", "run"] {
            let clip = c.clip(name).unwrap();
            let names: Vec<&str> = clip.events().iter().map(|e| &*e.name).collect();
            assert_eq!(names, ["foot_l", "foot_r"]);
            let mut ctx = SamplingContext::for_clip(clip);
            let mut a = LocalPose::rest(&c.skeleton, 0);
            let mut b = LocalPose::rest(&c.skeleton, 0);
            sample(
                clip,
                &c.skeleton,
                &mut ctx,
                0.0,
                RotationMode::Slerp,
                &mut a,
            )
            .unwrap();
            sample(
                clip,
                &c.skeleton,
                &mut ctx,
                clip.duration(),
                RotationMode::Slerp,
                &mut b,
            )
            .unwrap();
            for j in 0..c.skeleton.len() {
                assert!(
                    a.translations[j].abs_diff_eq(b.translations[j], 1e-5),
                    "{name} loops (joint {j})"
                );
                assert!(
                    a.rotations[j].dot(b.rotations[j]).abs() > 1.0 - 1e-5,
                    "{name} loops (joint {j})"
                );
            }
            // At the left foot contact, the left foot is in front of the right one.
            let mut m = vec![glam::Affine3A::IDENTITY; c.skeleton.len()];
            sample(
                clip,
                &c.skeleton,
                &mut ctx,
                clip.events()[0].time,
                RotationMode::Slerp,
                &mut a,
            )
            .unwrap();
            local_to_model(&c.skeleton, &a, None, &mut m).unwrap();
            assert!(
                m[FOOT[0]].translation.z > m[FOOT[1]].translation.z + 0.1,
                "{name}"
            );
        }
    }

    #[test]
    fn rest_pose_palette_is_identity() {
        let c = character();
        let mut pal = SkinPalette::with_len(0);
        compute_palette(&c.skin, &c.skeleton.rest_model(), &mut pal).unwrap();
        assert!(!pal.has_stretch);
        for m in &pal.matrices {
            assert!(m.abs_diff_eq(glam::Affine3A::IDENTITY, 1e-5));
        }
    }
}
