//! Frame by frame, the runtime gives exactly (bit for bit) what calling sinew-anim and
//! sinew-deform directly on the same clip times gives; and its clocks follow an f64 reference
//! of play / cross-fade / speed / pause / seek.

mod common;

use glam::{Affine3A, Vec3};
use sinew_anim::{
    DEFAULT_BLEND_THRESHOLD, Layer, LocalPose, RotationMode, blend, compute_palette,
    local_to_model, sample_uncached,
};
use sinew_deform::skin::{SkinInput, SkinMethod, SkinOutput, skin};
use sinew_ecs::{DeformerStack, PlayerAction, PlayerCommand, Runtime, RuntimeConfig, SpawnParams};
use sinew_math::SkinPalette;

fn bits3(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter().map(|p| p.to_array().map(f32::to_bits)).collect()
}

fn bits_aff(v: &[Affine3A]) -> Vec<[u32; 12]> {
    v.iter()
        .map(|m| m.to_cols_array().map(f32::to_bits))
        .collect()
}

#[test]
fn runtime_matches_direct_calls_frame_by_frame() {
    let model = common::chain_model();
    let hz = 60.0;
    let dt = 1.0 / hz;
    let mut rt = Runtime::new(RuntimeConfig {
        hz,
        threads: 1,
        ..RuntimeConfig::default()
    })
    .unwrap();
    let start = 0.1f64;
    let ch = rt
        .spawn(
            &model,
            &SpawnParams {
                clip: Some(0),
                time: start as f32,
                speed: 1.3,
                ..SpawnParams::default()
            },
        )
        .unwrap();
    let mesh_e = rt.meshes(ch)[0];
    let skel = &model.skeleton;
    let mesh = &model.meshes[0];
    let binding = &mesh.skin.as_ref().unwrap().1;

    // f64 reference clock of the current clip.
    let (mut ref_clip, mut ref_t, mut ref_speed, mut ref_paused) = (0usize, start, 1.3f64, false);
    let mut fade_start: Option<(u32, f64)> = None;
    let mut method = SkinMethod::Lbs;

    let mut layers = [LocalPose::rest(skel, 0), LocalPose::rest(skel, 0)];
    let mut local = LocalPose::rest(skel, 0);
    let mut model_m = vec![Affine3A::IDENTITY; skel.len()];
    let mut palette = SkinPalette::with_len(3);
    let mut out_p = vec![Vec3::ZERO; mesh.vertex_count()];
    let mut out_n = vec![Vec3::ZERO; mesh.vertex_count()];

    for frame in 0..150u32 {
        match frame {
            20 => {
                rt.command(PlayerCommand {
                    character: ch,
                    action: PlayerAction::CrossFade {
                        clip: 1,
                        duration: 0.3,
                    },
                });
                ref_clip = 1;
                ref_t = 0.0;
                fade_start = Some((frame, 0.3));
            }
            50 => {
                rt.command(PlayerCommand {
                    character: ch,
                    action: PlayerAction::SetSpeed(-0.7),
                });
                ref_speed = -0.7;
            }
            60 => {
                rt.world_mut()
                    .get_mut::<DeformerStack>(mesh_e)
                    .unwrap()
                    .set_skin_method(SkinMethod::Dqs);
                method = SkinMethod::Dqs;
            }
            70 => {
                rt.player_mut(ch).unwrap().pause();
                ref_paused = true;
            }
            80 => {
                let mut p = rt.player_mut(ch).unwrap();
                p.resume();
                p.seek(0.2);
                ref_paused = false;
                ref_t = 0.2;
            }
            100 => {
                rt.command(PlayerCommand {
                    character: ch,
                    action: PlayerAction::Play { clip: 0 },
                });
                ref_clip = 0;
                ref_t = 0.0;
            }
            _ => {}
        }
        rt.run_frame();
        if !ref_paused {
            let dur = f64::from(model.clips[ref_clip].duration());
            ref_t = (ref_t + dt * ref_speed).rem_euclid(dur);
        }

        // Clocks against the f64 reference.
        let player = rt
            .world()
            .get::<sinew_ecs::AnimationPlayer>(ch)
            .unwrap()
            .clone();
        let (cur_clip, cur_time) = (player.clip().unwrap(), player.time());
        assert_eq!(cur_clip, ref_clip, "frame {frame}");
        let dur = f64::from(model.clips[ref_clip].duration());
        let diff = (f64::from(cur_time) - ref_t).abs();
        assert!(
            diff.min(dur - diff) < 1e-4,
            "frame {frame}: clock {} vs reference {ref_t}",
            cur_time
        );
        let expect_w = match fade_start {
            Some((f0, d)) if f64::from(frame - f0 + 1) * dt < d - 1e-6 => {
                f64::from(frame - f0 + 1) * dt / d
            }
            _ => 1.0,
        };
        assert!(
            (f64::from(player.current_weight()) - expect_w).abs() < 1e-5,
            "frame {frame}: weight {}",
            player.current_weight()
        );

        // The pipeline on the same clip times, called directly.
        let mut specs = vec![(cur_clip, cur_time, player.current_weight())];
        if let Some((clip, time)) = player.fading() {
            specs.push((clip, time, 1.0 - player.current_weight()));
        }
        for (i, (c, t, _)) in specs.iter().enumerate() {
            sample_uncached(
                &model.clips[*c],
                skel,
                *t,
                RotationMode::Slerp,
                &mut layers[i],
            )
            .unwrap();
        }
        let ls: Vec<Layer> = specs
            .iter()
            .enumerate()
            .map(|(i, s)| Layer::new(&layers[i], s.2))
            .collect();
        blend(skel, &ls, DEFAULT_BLEND_THRESHOLD, &mut local).unwrap();
        local_to_model(skel, &local, None, &mut model_m).unwrap();
        compute_palette(&model.skins[0], &model_m, &mut palette).unwrap();
        let input = SkinInput {
            positions: &mesh.positions,
            normals: mesh.normals.as_deref(),
            tangents: None,
        };
        let mut output = SkinOutput {
            positions: &mut out_p,
            normals: Some(&mut out_n),
            tangents: None,
        };
        skin(method, binding, &palette, &input, &mut output).unwrap();

        let pose = rt.pose(ch).unwrap();
        assert_eq!(
            bits3(&pose.translations),
            bits3(&local.translations),
            "frame {frame}: translations"
        );
        assert_eq!(
            pose.rotations
                .iter()
                .map(|q| q.to_array().map(f32::to_bits))
                .collect::<Vec<_>>(),
            local
                .rotations
                .iter()
                .map(|q| q.to_array().map(f32::to_bits))
                .collect::<Vec<_>>(),
            "frame {frame}: rotations"
        );
        assert_eq!(
            bits_aff(rt.model_pose(ch).unwrap()),
            bits_aff(&model_m),
            "frame {frame}: model matrices"
        );
        let pal = &rt.palettes(ch).unwrap()[0];
        assert_eq!(
            bits_aff(&pal.matrices),
            bits_aff(&palette.matrices),
            "frame {frame}: palette"
        );
        let d = rt.deformed(mesh_e).unwrap();
        assert!(d.updated, "frame {frame}");
        assert_eq!(
            bits3(&d.streams.positions),
            bits3(&out_p),
            "frame {frame}: positions"
        );
        assert_eq!(
            bits3(&d.streams.normals),
            bits3(&out_n),
            "frame {frame}: normals"
        );
        let b = d.bounds.unwrap();
        let (mn, mx) = out_p
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), p| {
                (a.min(*p), b.max(*p))
            });
        assert_eq!((b.min, b.max), (mn, mx), "frame {frame}: bounds");
    }
}
