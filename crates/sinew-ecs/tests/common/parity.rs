//! ECS Runtime against `CharacterInstance`: the same characters, fed the same commands, must
//! give bit-identical clocks, events, root motion, poses, palettes and deformed streams, frame
//! after frame (the ECS systems and the instance run the same per-character stages).

#![allow(dead_code)]

use std::sync::Arc;

use glam::{Affine3A, Vec3};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    CharacterInstance, CharacterModel, CharacterTransform, MeshMode, PlayParams, PlayerAction,
    PlayerCommand, RootMotionDelta, Runtime, RuntimeConfig, SpawnParams,
};

/// The commands of the script at `frame` for character `i` (same for both sides).
fn script(frame: usize, i: usize, clips: usize) -> Vec<PlayerAction> {
    let other = (i + 1) % clips;
    match (frame + 7 * i) % 300 {
        40 => vec![PlayerAction::CrossFade {
            clip: other,
            duration: 0.4,
        }],
        95 => vec![PlayerAction::SetSpeed(-1.3)],
        130 => vec![PlayerAction::CrossFade {
            clip: i % clips,
            duration: 0.25,
        }],
        // A cross-fade cut by another one.
        140 => vec![PlayerAction::CrossFade {
            clip: other,
            duration: 0.3,
        }],
        170 => vec![PlayerAction::SetLoopMode(sinew_ecs::LoopMode::PingPong)],
        200 => vec![PlayerAction::Pause],
        210 => vec![PlayerAction::Resume, PlayerAction::SetSpeed(1.7)],
        230 => vec![PlayerAction::Seek(0.3)],
        260 => vec![PlayerAction::Play { clip: other }],
        _ => Vec::new(),
    }
}

fn bits<T: bytemuck::Pod>(v: &[T]) -> &[u32] {
    bytemuck::cast_slice(v)
}

/// Runs `frames` frames of `models` (several characters each, LBS and DQS meshes, root motion
/// applied) on a Runtime with `threads` and on instances, asserting bit equality every frame.
/// Returns the number of events compared.
pub fn run(models: &[Arc<CharacterModel>], threads: usize, fused: bool, frames: usize) -> usize {
    let mut rt = Runtime::new(RuntimeConfig {
        threads,
        fuse_pose_stages: fused,
        ..RuntimeConfig::default()
    })
    .unwrap();
    assert_eq!(rt.threads(), threads);
    let dt = rt.step_seconds() as f32;
    let mut ecs = Vec::new();
    let mut inst = Vec::new();
    let mut placed = Vec::new();
    let mut id = 0u64;
    for model in models {
        for k in 0..4usize {
            let method = if k % 2 == 0 {
                SkinMethod::Lbs
            } else {
                SkinMethod::Dqs
            };
            let clip = Some(k % model.clips.len());
            let (time, speed) = (0.11 * k as f32, 0.8 + 0.15 * k as f32);
            let start = Affine3A::from_translation(Vec3::new(k as f32, 0.0, 0.0));
            let e = rt
                .spawn(
                    model,
                    &SpawnParams {
                        clip,
                        time,
                        speed,
                        transform: start,
                        meshes: MeshMode::Cpu(method),
                        ..SpawnParams::default()
                    },
                )
                .unwrap();
            let mut c = CharacterInstance::new(
                model,
                id,
                &PlayParams {
                    clip,
                    time,
                    speed,
                    meshes: Some(method),
                },
            )
            .unwrap();
            id += 1;
            // Root motion from the root joint, applied to the ECS character's placement.
            rt.player_mut(e).unwrap().set_root_motion(Some(0));
            rt.world_mut().entity_mut(e).insert(RootMotionDelta {
                apply: true,
                ..Default::default()
            });
            c.player_mut().set_root_motion(Some(0));
            ecs.push(e);
            inst.push(c);
            placed.push(start);
        }
    }
    let mut events = 0;
    let (mut moved, mut faded) = (0usize, 0usize);
    for frame in 0..frames {
        for (i, (&e, c)) in ecs.iter().zip(&mut inst).enumerate() {
            for action in script(frame, i, c.model().clips.len()) {
                rt.command(PlayerCommand {
                    character: e,
                    action,
                });
                c.player_mut().apply(action);
            }
        }
        rt.run_frame();
        let mut fired = Vec::new();
        for (i, (&e, c)) in ecs.iter().zip(&mut inst).enumerate() {
            let got: Vec<_> = c
                .advance(f64::from(dt))
                .map(|(clip, ev)| (clip, ev.name.clone(), ev.time.to_bits(), ev.fading_out))
                .collect();
            let motion = c.take_root_motion();
            moved += usize::from(motion.yaw != 0.0 || motion.translation != Vec3::ZERO);
            faded += usize::from(c.player().fading().is_some());
            c.evaluate();
            c.deform().unwrap();
            placed[i] = RootMotionDelta::moved(placed[i], motion);
            let want: Vec<_> = rt
                .events()
                .iter()
                .filter(|ev| ev.character == e)
                .map(|ev| (ev.clip, ev.name.clone(), ev.time.to_bits(), ev.fading_out))
                .collect();
            assert_eq!(got, want, "frame {frame} character {i}: events");
            fired.extend(got);
            let w = rt.world();
            let player = w.get::<sinew_ecs::AnimationPlayer>(e).unwrap();
            let at = format!("frame {frame} character {i}");
            assert_eq!(player.clip(), c.player().clip(), "{at}: clip");
            assert_eq!(
                player.time().to_bits(),
                c.player().time().to_bits(),
                "{at}: clock"
            );
            assert_eq!(player.fading(), c.player().fading(), "{at}: fade");
            let rm = w.get::<RootMotionDelta>(e).unwrap().delta;
            assert_eq!(
                bits(&[rm.translation.x, rm.translation.y, rm.translation.z, rm.yaw]),
                bits(&[
                    motion.translation.x,
                    motion.translation.y,
                    motion.translation.z,
                    motion.yaw
                ]),
                "{at}: root motion"
            );
            let placement = w.get::<CharacterTransform>(e).unwrap().0;
            assert_eq!(
                bits(&placement.to_cols_array()),
                bits(&placed[i].to_cols_array()),
                "{at}: placement"
            );
            let pose = rt.pose(e).unwrap();
            let ip = c.pose();
            assert_eq!(bits(&pose.translations), bits(&ip.translations), "{at}: T");
            assert_eq!(bits(&pose.rotations), bits(&ip.rotations), "{at}: R");
            assert_eq!(bits(&pose.scales), bits(&ip.scales), "{at}: S");
            assert_eq!(
                bits(&pose.morph_weights),
                bits(&ip.morph_weights),
                "{at}: morph"
            );
            let (mp, imp) = (rt.model_pose(e).unwrap(), c.model_pose());
            for (a, b) in mp.iter().zip(imp) {
                assert_eq!(
                    bits(&a.to_cols_array()),
                    bits(&b.to_cols_array()),
                    "{at}: model"
                );
            }
            for (p, q) in rt.palettes(e).unwrap().iter().zip(c.palettes()) {
                assert_eq!(p.matrices.len(), q.matrices.len(), "{at}");
                for (a, b) in p.matrices.iter().zip(&q.matrices) {
                    assert_eq!(bits(&a.to_cols_array()), bits(&b.to_cols_array()), "{at}");
                }
                assert_eq!(p.dual_quats.len(), q.dual_quats.len(), "{at}: dq parts");
                for (a, b) in p.dual_quats.iter().zip(&q.dual_quats) {
                    assert_eq!(bits(&a.real.to_array()), bits(&b.real.to_array()), "{at}");
                    assert_eq!(bits(&a.dual.to_array()), bits(&b.dual.to_array()), "{at}");
                }
            }
            let meshes = rt.meshes(e);
            assert_eq!(meshes.len(), c.meshes().len());
            for (&m, im) in meshes.iter().zip(c.meshes()) {
                let d = rt.deformed(m).unwrap();
                assert!(d.updated, "{at}: mesh updated");
                assert_eq!(
                    bits(&d.streams.positions),
                    bits(&im.streams.positions),
                    "{at}"
                );
                assert_eq!(bits(&d.streams.normals), bits(&im.streams.normals), "{at}");
                assert_eq!(
                    bits(&d.streams.tangents),
                    bits(&im.streams.tangents),
                    "{at}"
                );
                assert_eq!(d.bounds, im.bounds, "{at}: bounds");
            }
        }
        events += fired.len();
    }
    assert!(
        moved > frames,
        "root motion on only {moved} character frames"
    );
    assert!(faded > 50, "cross-fades on only {faded} character frames");
    events
}

/// The characters of the parity tests: the hand-built chain (events, root translation and
/// yaw) and the Fox (a real glTF rig with three clips).
pub fn models() -> Vec<Arc<CharacterModel>> {
    let fox = sinew_testdata::gltf("Fox/Fox.glb");
    let g = sinew_gltf::load(&fox).unwrap();
    vec![
        super::chain_model(),
        CharacterModel::from_gltf(&g, "Fox").unwrap(),
    ]
}
