//! IK in the ECS (Pose stage, after Blend, before Palette; fused and unfused) against the
//! `CharacterInstance`: bit-identical poses, model matrices, palettes and deformed positions
//! with moving two-bone, aim and foot-placement tasks on the Fox; and the tasks do reach.

use std::sync::Arc;

use glam::{Affine3A, Vec3};
use sinew_anim::ik::{GroundPlane, LegSetup};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    AimTask, CharacterIk, CharacterInstance, CharacterModel, FootTask, IkTask, MeshMode,
    PlayParams, Runtime, RuntimeConfig, SpawnParams, TwoBoneTask,
};

fn bits<T: bytemuck::Pod>(v: &[T]) -> &[u32] {
    bytemuck::cast_slice(v)
}

fn fox() -> Arc<CharacterModel> {
    let g = sinew_gltf::load(sinew_testdata::gltf("Fox/Fox.glb")).unwrap();
    CharacterModel::from_gltf(&g, "Fox").unwrap()
}

/// The deepest joint and its ancestors two and four levels up: a chain whose bones each
/// span two joints (the three are not direct parent and child).
fn chain(model: &CharacterModel) -> [usize; 3] {
    let s = &model.skeleton;
    let depth = |mut j: usize| {
        let mut d = 0;
        while let Some(p) = s.parent(j) {
            j = p;
            d += 1;
        }
        d
    };
    let end = (0..s.len()).max_by_key(|&j| depth(j)).unwrap();
    let up = |j: usize, k: usize| (0..k).fold(j, |j, _| s.parent(j).unwrap());
    [up(end, 4), up(end, 2), end]
}

fn tasks(model: &CharacterModel, frame: usize) -> CharacterIk {
    let [start, mid, end] = chain(model);
    let rest = model.skeleton.rest_model();
    let p = |j: usize| Vec3::from(rest[j].translation);
    let reach = (p(mid) - p(start)).length() + (p(end) - p(mid)).length();
    let phase = frame as f32 * 0.05;
    let target = p(end) + Vec3::new(phase.sin(), 0.3 * phase.cos(), 0.2) * 0.1 * reach;
    let head = model.skeleton.len() / 3;
    CharacterIk::new(vec![
        IkTask::TwoBone(TwoBoneTask {
            start,
            mid,
            end,
            target,
            pole: Vec3::Z,
            mid_axis: Vec3::X,
            twist: 0.1,
            soften: 0.97,
            weight: 1.0,
        }),
        IkTask::Aim(AimTask {
            joint: head,
            target: p(head) + Vec3::new(phase.cos(), 0.2, 1.0) * 50.0,
            forward: Vec3::Z,
            offset: Vec3::ZERO,
            up: Vec3::Y,
            pole: Vec3::Y,
            twist: 0.0,
            weight: 0.7,
        }),
        IkTask::Feet(FootTask {
            legs: vec![LegSetup {
                hip: start,
                knee: mid,
                ankle: end,
                knee_axis: Vec3::X,
                ankle_up: Vec3::Y,
                ankle_forward: Vec3::Z,
                ankle_height: 2.0,
            }],
            pelvis: model.skeleton.parent(start).unwrap(),
            root: Affine3A::IDENTITY,
            up: Vec3::Y,
            forward: Vec3::Z,
            ray_height: 50.0,
            ray_length: 100.0,
            soften: 1.0,
            weight: 0.5,
            ground: Arc::new(GroundPlane {
                point: Vec3::new(0.0, 3.0, 0.0),
                normal: (Vec3::Y + 0.1 * Vec3::Z).normalize(),
            }),
        }),
    ])
}

fn run(fused: bool) {
    let model = fox();
    let mut rt = Runtime::new(RuntimeConfig {
        threads: 1,
        fuse_pose_stages: fused,
        ..RuntimeConfig::default()
    })
    .unwrap();
    let dt = f64::from(rt.step_seconds() as f32);
    let mut ecs = Vec::new();
    let mut inst = Vec::new();
    for (k, method) in [SkinMethod::Lbs, SkinMethod::Dqs].into_iter().enumerate() {
        let clip = Some(k % model.clips.len());
        let e = rt
            .spawn(
                &model,
                &SpawnParams {
                    clip,
                    meshes: MeshMode::Cpu(method),
                    ..SpawnParams::default()
                },
            )
            .unwrap();
        rt.world_mut().entity_mut(e).insert(tasks(&model, 0));
        let mut c = CharacterInstance::new(
            &model,
            k as u64,
            &PlayParams {
                clip,
                meshes: Some(method),
                ..PlayParams::default()
            },
        )
        .unwrap();
        c.set_ik(Some(tasks(&model, 0)));
        ecs.push(e);
        inst.push(c);
    }
    let [_, _, end] = chain(&model);
    let mut compared = 0;
    for frame in 0..90 {
        // Move the targets on both sides (tasks only: the remembered poses stay).
        for (&e, c) in ecs.iter().zip(&mut inst) {
            let new = tasks(&model, frame).tasks;
            rt.world_mut().get_mut::<CharacterIk>(e).unwrap().tasks = new.clone();
            c.ik_mut().unwrap().tasks = new;
        }
        rt.run_frame();
        for (i, (&e, c)) in ecs.iter().zip(&mut inst).enumerate() {
            let _ = c.advance(dt);
            c.evaluate();
            c.deform().unwrap();
            let at = format!("fused {fused} frame {frame} character {i}");
            let (pose, ip) = (rt.pose(e).unwrap(), c.pose());
            assert_eq!(bits(&pose.translations), bits(&ip.translations), "{at}: T");
            assert_eq!(bits(&pose.rotations), bits(&ip.rotations), "{at}: R");
            let (mp, imp) = (rt.model_pose(e).unwrap(), c.model_pose());
            for (a, b) in mp.iter().zip(imp) {
                assert_eq!(
                    bits(&a.to_cols_array()),
                    bits(&b.to_cols_array()),
                    "{at}: model"
                );
            }
            for (p, q) in rt.palettes(e).unwrap().iter().zip(c.palettes()) {
                for (a, b) in p.matrices.iter().zip(&q.matrices) {
                    assert_eq!(
                        bits(&a.to_cols_array()),
                        bits(&b.to_cols_array()),
                        "{at}: palette"
                    );
                }
                for (a, b) in p.dual_quats.iter().zip(&q.dual_quats) {
                    assert_eq!(
                        bits(&a.real.to_array()),
                        bits(&b.real.to_array()),
                        "{at}: dq"
                    );
                }
            }
            for (&m, mi) in rt.meshes(e).iter().zip(c.meshes()) {
                let d = rt.deformed(m).unwrap();
                assert_eq!(
                    bits(&d.streams.positions),
                    bits(&mi.streams.positions),
                    "{at}: mesh"
                );
            }
            assert!(Vec3::from(imp[end].translation).is_finite(), "{at}");
            compared += 1;
        }
    }
    assert_eq!(compared, 180);
}

#[test]
fn ik_runtime_equals_instance_unfused() {
    run(false);
}

#[test]
fn ik_runtime_equals_instance_fused() {
    run(true);
}

#[test]
fn two_bone_task_reaches_its_target_in_the_instance() {
    let model = fox();
    let [start, mid, end] = chain(&model);
    let mut c = CharacterInstance::new(&model, 0, &PlayParams::playing(Some(0))).unwrap();
    c.evaluate();
    let m = c.model_pose();
    let p = |j: usize| Vec3::from(m[j].translation);
    // The animated end turned 15° about the start and pulled in by 5%: inside the reach.
    let reach = (p(mid) - p(start)).length() + (p(end) - p(mid)).length();
    let v = p(end) - p(start);
    let axis = v.normalize().any_orthonormal_vector();
    let target = p(start) + glam::Quat::from_axis_angle(axis, 0.26) * v * 0.95;
    // The bend axis: the chain plane's normal, in the mid joint's local space (the job bends
    // about it, so it must be perpendicular to both bones).
    let normal = (p(end) - p(start)).cross(p(mid) - p(start)).normalize();
    let mid_axis = m[mid].inverse().transform_vector3(normal).normalize();
    c.set_ik(Some(CharacterIk::new(vec![IkTask::TwoBone(TwoBoneTask {
        start,
        mid,
        end,
        target,
        pole: Vec3::Z,
        mid_axis,
        twist: 0.0,
        soften: 1.0,
        weight: 1.0,
    })])));
    c.evaluate();
    let got = Vec3::from(c.model_pose()[end].translation);
    assert!(
        (got - target).length() < 1e-4 * reach,
        "{got:?} vs {target:?}"
    );
    // Evaluating again (same clock) gives the same result: the stage does not compound.
    c.evaluate();
    let again = Vec3::from(c.model_pose()[end].translation);
    assert_eq!(bits(&[got]), bits(&[again]));
}
