//! 1,000 characters × 200 frames with spawns and despawns mid-run.

mod common;

use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    Entity, MeshMode, PlayerAction, PlayerCommand, Runtime, RuntimeConfig, SpawnParams,
};

#[test]
fn thousand_characters_two_hundred_frames_with_churn() {
    let model = common::chain_model();
    let rest = sinew_anim::LocalPose::rest(&model.skeleton, 0);
    let mut rt = Runtime::new(RuntimeConfig {
        threads: 2,
        ..RuntimeConfig::default()
    })
    .unwrap();
    let spawn = |rt: &mut Runtime, i: usize| {
        let p = SpawnParams {
            clip: Some(i % 2),
            time: (i % 17) as f32 * 0.05,
            speed: 0.5 + (i % 5) as f32 * 0.25,
            meshes: if i.is_multiple_of(4) {
                MeshMode::Cpu(SkinMethod::Dqs)
            } else {
                MeshMode::None
            },
            ..SpawnParams::default()
        };
        rt.spawn(&model, &p).unwrap()
    };
    let mut live: Vec<Entity> = (0..1000).map(|i| spawn(&mut rt, i)).collect();
    let mut despawned: Vec<Entity> = Vec::new();
    let mut next = 1000;
    for frame in 0..200 {
        if frame % 20 == 10 {
            // Despawn every 20th live character (about 50), spawn 60 new ones, cross-fade 100.
            let mut k = 0;
            let mut gone = Vec::new();
            live.retain(|&e| {
                k += 1;
                if k % 20 == 0 {
                    gone.push(e);
                    false
                } else {
                    true
                }
            });
            for &e in &gone {
                assert!(rt.despawn(e), "despawn {e:?}");
            }
            despawned.extend(gone);
            for _ in 0..60 {
                live.push(spawn(&mut rt, next));
                next += 1;
            }
            for &e in live.iter().step_by(10) {
                rt.command(PlayerCommand {
                    character: e,
                    action: PlayerAction::CrossFade {
                        clip: frame % 2,
                        duration: 0.2,
                    },
                });
            }
        }
        rt.run_frame();
        let x = rt.extracted();
        assert_eq!(
            x.characters,
            live.len(),
            "frame {frame}: every live character evaluated"
        );
        assert_eq!(x.joints, live.len() * 3);
        assert_eq!(rt.character_count(), live.len());
    }
    assert!(live.len() > 1000, "net growth: {}", live.len());
    for &e in &despawned {
        assert!(rt.pose(e).is_none(), "despawned character still present");
    }
    // Every live character is animated (off its rest pose) with finite values, and every mesh
    // of a live character was deformed in the last frame.
    for &e in &live {
        let pose = rt.pose(e).unwrap();
        assert_ne!(pose, &rest);
        assert!(rt.model_pose(e).unwrap().iter().all(|m| m.is_finite()));
        for &m in rt.meshes(e) {
            let d = rt.deformed(m).unwrap();
            assert!(d.updated && d.streams.positions.iter().all(|p| p.is_finite()));
        }
    }
}
