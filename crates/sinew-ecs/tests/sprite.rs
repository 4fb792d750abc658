//! Sprites: a flat grid mesh and an image warped by MLS handles in the Deform set, with the
//! handles moved from outside and by a `HandleAnimation`.

use std::sync::Arc;

use glam::{Vec2, Vec3};
use sinew_deform::warp::MlsMethod;
use sinew_ecs::*;

/// A flat grid over `[0, size]²` with `n × n` vertices, normals +z.
fn grid(n: usize, size: f32) -> Arc<MeshAsset> {
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let s = size / (n - 1) as f32;
            p.push(Vec3::new(i as f32 * s, j as f32 * s, 0.5));
        }
    }
    let normals = vec![Vec3::Z; p.len()];
    Arc::new(MeshAsset::new("grid", p, Some(normals), None, Vec::new(), None).unwrap())
}

fn handles() -> Vec<Vec2> {
    vec![
        Vec2::new(4.0, 4.0),
        Vec2::new(28.0, 6.0),
        Vec2::new(26.0, 27.0),
        Vec2::new(5.0, 25.0),
    ]
}

fn runtime() -> Runtime {
    Runtime::new(RuntimeConfig::default()).unwrap()
}

fn deformed(rt: &Runtime, e: Entity) -> &DeformedMesh {
    rt.world().get::<DeformedMesh>(e).unwrap()
}

#[test]
fn rigid_motion_of_the_handles_moves_the_sprite_rigidly_and_handles_interpolate() {
    let mut rt = runtime();
    let mesh = grid(9, 32.0);
    let stage = WarpStage::new(MlsMethod::Rigid, 1.0, handles()).unwrap();
    let e = spawn_sprite(
        rt.world_mut(),
        mesh.clone(),
        vec![Deformer::warp(stage)],
        handles(),
    );
    rt.run_frame();
    assert_eq!(rt.extracted().sprites, vec![e], "Extract lists the sprite");
    // Targets at rest: identity.
    let d = deformed(&rt, e);
    assert!(d.updated);
    for (a, b) in d.streams.positions.iter().zip(&mesh.positions) {
        assert!((*a - *b).length() < 1e-4, "{a} vs {b}");
    }
    // A global rotation + translation of the handles is reproduced everywhere.
    let rot = glam::Mat2::from_angle(0.4);
    let map = |p: Vec2| rot * p + Vec2::new(3.0, -2.0);
    rt.world_mut().get_mut::<HandleTargets>(e).unwrap().0 =
        handles().into_iter().map(map).collect();
    rt.run_frame();
    let d = deformed(&rt, e);
    for (a, b) in d.streams.positions.iter().zip(&mesh.positions) {
        let want = map(b.truncate());
        assert!((a.truncate() - want).length() < 1e-3, "{a} vs {want}");
        assert_eq!(a.z, 0.5, "z passes through");
    }
    assert!(d.streams.normals.iter().all(|n| *n == Vec3::Z));
    assert!(d.bounds.is_some());
}

#[test]
fn a_vertex_on_a_handle_follows_its_target() {
    let mut rt = runtime();
    // A 9 × 9 grid over [0, 32]² has vertices every 4 units: (4, 4) and (28, 28) are on it.
    let hs = vec![
        Vec2::new(4.0, 4.0),
        Vec2::new(28.0, 28.0),
        Vec2::new(4.0, 28.0),
    ];
    let stage = WarpStage::new(MlsMethod::Affine, 1.0, hs.clone()).unwrap();
    let targets = vec![
        Vec2::new(6.0, 3.0),
        Vec2::new(30.0, 25.0),
        Vec2::new(2.0, 29.0),
    ];
    let e = spawn_sprite(
        rt.world_mut(),
        grid(9, 32.0),
        vec![Deformer::warp(stage)],
        targets.clone(),
    );
    rt.run_frame();
    let d = deformed(&rt, e);
    for (h, t) in hs.iter().zip(&targets) {
        let i = (h.y / 4.0) as usize * 9 + (h.x / 4.0) as usize;
        assert!((d.streams.positions[i].truncate() - *t).length() < 1e-4);
    }
}

#[test]
fn handle_animation_interpolates_loops_and_drives_the_warp() {
    let rest = handles();
    let moved: Vec<Vec2> = rest.iter().map(|p| *p + Vec2::new(8.0, 0.0)).collect();
    let anim = HandleAnimation::new(vec![0.0, 1.0], &[rest.clone(), moved], true).unwrap();
    let mut out = Vec::new();
    anim.sample(0.25, &mut out);
    assert!((out[0] - (rest[0] + Vec2::new(2.0, 0.0))).length() < 1e-5);
    anim.sample(1.25, &mut out); // loops back to 0.25
    assert!((out[0] - (rest[0] + Vec2::new(2.0, 0.0))).length() < 1e-5);
    let clamped = HandleAnimation::new(anim_times(), &[rest.clone(), rest.clone()], false).unwrap();
    clamped.sample(-3.0, &mut out);
    assert_eq!(out, rest);

    // In the runtime: at 60 Hz, after 30 frames the clock is at 0.5 s, the handles moved by 4.
    let mut rt = runtime();
    let mesh = grid(9, 32.0);
    let stage = WarpStage::new(MlsMethod::Similarity, 1.0, rest.clone()).unwrap();
    let e = spawn_sprite(
        rt.world_mut(),
        mesh.clone(),
        vec![Deformer::warp(stage)],
        rest.clone(),
    );
    rt.world_mut().entity_mut(e).insert(anim);
    for _ in 0..30 {
        rt.run_frame();
    }
    let t = rt.time();
    let shift = 8.0 * (t as f32).rem_euclid(1.0);
    let d = deformed(&rt, e);
    for (a, b) in d.streams.positions.iter().zip(&mesh.positions) {
        assert!((a.truncate() - (b.truncate() + Vec2::new(shift, 0.0))).length() < 1e-3);
    }
}

fn anim_times() -> Vec<f32> {
    vec![0.0, 2.0]
}

#[test]
fn bad_handle_animations_are_named_errors() {
    let a = vec![Vec2::ZERO, Vec2::ONE];
    assert_eq!(
        HandleAnimation::new(vec![0.0], &[], false),
        Err(HandleAnimationError::Count { times: 1, keys: 0 })
    );
    assert_eq!(
        HandleAnimation::new(vec![0.0, 1.0], &[a.clone(), vec![Vec2::ZERO]], false),
        Err(HandleAnimationError::KeySize {
            key: 1,
            found: 1,
            expected: 2
        })
    );
    assert_eq!(
        HandleAnimation::new(vec![1.0, 1.0], &[a.clone(), a.clone()], false),
        Err(HandleAnimationError::BadKey { key: 1 })
    );
    assert!(WarpStage::new(MlsMethod::Rigid, 1.0, vec![Vec2::ONE, Vec2::ONE]).is_err());
}

#[test]
fn sprite_image_is_rewarped_when_targets_move() {
    let (w, h) = (32u32, 32u32);
    let src = Arc::new(image::RgbaImage::from_fn(w, h, |x, y| {
        image::Rgba([(x * 8) as u8, (y * 8) as u8, ((x + y) * 4) as u8, 255])
    }));
    let mut rt = runtime();
    let stage = WarpStage::new(MlsMethod::Rigid, 1.0, handles()).unwrap();
    let e = spawn_sprite(
        rt.world_mut(),
        grid(5, 31.0),
        vec![Deformer::warp(stage)],
        handles(),
    );
    let img = SpriteImage::new(src.clone(), MlsMethod::Rigid, 1.0, 16, &handles()).unwrap();
    rt.world_mut().entity_mut(e).insert(img);
    rt.run_frame();
    assert_eq!(rt.world().get::<SpriteImage>(e).unwrap().generation, 1);
    rt.run_frame();
    assert_eq!(
        rt.world().get::<SpriteImage>(e).unwrap().generation,
        1,
        "unchanged targets: no rework"
    );
    // Shift every handle by (3, 0): the picture moves 3 pixels right.
    rt.world_mut().get_mut::<HandleTargets>(e).unwrap().0 =
        handles().iter().map(|p| *p + Vec2::new(3.0, 0.0)).collect();
    rt.run_frame();
    let s = rt.world().get::<SpriteImage>(e).unwrap();
    assert_eq!(s.generation, 2);
    for y in 4..28 {
        for x in 4..25 {
            let a = s.output.get_pixel(x + 3, y).0;
            let b = src.get_pixel(x, y).0;
            for c in 0..4 {
                assert!(
                    (a[c] as i32 - b[c] as i32).abs() <= 2,
                    "({x},{y}) {a:?} vs {b:?}"
                );
            }
        }
    }
}
