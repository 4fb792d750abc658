//! Two models, one app after the other in one process, in Sinew's fused pose path (the
//! plugin's default), whose per-thread layer scratch is reused across skeletons of different
//! sizes: every model's poses, palettes and deformed mesh stay bit-identical to a
//! `CharacterInstance`.

mod common;
use bevy_asset::{AssetServer, Assets};
use sinew_bevy::{SinewCharacter, SinewModel, SinewOutput, SkinMethod};
use sinew_ecs::{CharacterInstance, CharacterPose, ModelPose, PlayParams, SkinPalettes};
/// Compares `frames` frames of `file`'s clip `clip` (DQS meshes) with an instance.
fn one(file: &str, clip: usize, frames: usize) {
    let dir = sinew_testdata::gltf_dir();
    let mut app = common::app(&dir, 1);
    assert!(
        app.world()
            .resource::<sinew_ecs::SinewSettings>()
            .fuse_pose_stages
    );
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<SinewModel>(file.to_owned());
    let e = app
        .world_mut()
        .spawn(
            SinewCharacter::new(handle.clone())
                .with_clip(clip)
                .with_time_speed(0.13, 1.1)
                .with_output(SinewOutput::DeformedMesh(SkinMethod::Dqs)),
        )
        .id();
    common::wait_loaded(&mut app, &handle);
    let model = app
        .world()
        .resource::<Assets<SinewModel>>()
        .get(&handle)
        .unwrap()
        .model
        .clone();
    let mut r = CharacterInstance::new(
        &model,
        0,
        &PlayParams {
            clip: Some(clip),
            time: 0.13,
            speed: 1.1,
            meshes: Some(SkinMethod::Dqs),
        },
    )
    .unwrap();
    let mut n = 0;
    for f in 0..frames + 100 {
        let (dt, ev) = if f == 0 {
            common::last(&app, e)
        } else {
            common::step(&mut app, e)
        };
        if !ev {
            continue;
        }
        n += 1;
        if n > frames {
            break;
        }
        r.step(f64::from(dt)).unwrap();
        let pose = &app.world().get::<CharacterPose>(e).unwrap().0;
        let dp = pose
            .rotations
            .iter()
            .zip(&r.pose().rotations)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        let dt_ = pose
            .translations
            .iter()
            .zip(&r.pose().translations)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        let mp = &app.world().get::<ModelPose>(e).unwrap().0;
        let dmp = mp
            .iter()
            .zip(r.model_pose())
            .map(|(a, b)| (a.translation - b.translation).length())
            .fold(0.0f32, f32::max);
        let p = &app.world().get::<SkinPalettes>(e).unwrap().0[0];
        let q = &r.palettes()[0];
        let dq = p
            .dual_quats
            .iter()
            .zip(&q.dual_quats)
            .map(|(a, b)| (a.real - b.real).length() + (a.dual - b.dual).length())
            .fold(0.0f32, f32::max);
        let ds = p
            .stretch
            .iter()
            .zip(&q.stretch)
            .map(|(a, b)| {
                (*a - *b)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .fold(0.0f32, |x, y| x.max(*y))
            })
            .fold(0.0f32, f32::max);
        let m = app.world().get::<sinew_ecs::CharacterMeshes>(e).unwrap().0[0];
        let d = app.world().get::<sinew_ecs::DeformedMesh>(m).unwrap();
        let dm = common::max_dist(&d.streams.positions, &r.meshes()[0].streams.positions);
        assert_eq!(
            [dp, dt_, dmp, dq, ds, dm],
            [0.0; 6],
            "{file} frame {f}: rotation, translation, model, dual quaternion, stretch, mesh differences"
        );
    }
}
#[test]
fn models_one_after_another_match_instance() {
    one("CesiumMan/CesiumMan.glb", 0, 5);
    one("Fox/Fox.glb", 2, 8);
    one("CesiumMan/CesiumMan.glb", 0, 60);
}
