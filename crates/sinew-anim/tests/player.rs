//! Playback: events crossed exactly once and in order over long runs at 24, 30, 60 and 144 Hz
//! with loops (forwards, backwards, ping-pong, clamp, several loops per step), seek, pause,
//! cross-fades and root motion.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use std::sync::Arc;

use glam::{Quat, Vec3};
use sinew_anim::*;

/// Duration 1.3 s (not commensurate with the frame rates), events at 0, 0.31, 0.65 and the end.
fn clip() -> Arc<Clip> {
    Arc::new(
        ClipBuilder::new("walk")
            .translation(
                0,
                Interpolation::Linear,
                &[0.0, 1.3],
                &[Vec3::ZERO, Vec3::new(0.0, 0.0, 2.6)],
            )
            .event("start", 0.0)
            .event("foot_l", 0.31)
            .event("foot_r", 0.65)
            .event("end", 1.3)
            .build()
            .unwrap(),
    )
}

fn run(player: &mut Player, hz: f64, seconds: f64) -> Vec<usize> {
    let mut events = Vec::new();
    let frames = (hz * seconds).round() as usize;
    for _ in 0..frames {
        player.advance(1.0 / hz, &mut events);
    }
    events.iter().map(|e| e.index).collect()
}

/// Expected firing count of an event at `e` after playing `total` seconds forward from 0 in
/// loop mode: `e < duration` fires at `k·d + e` (k ≥ 0) while `< total`; the end event fires at
/// each wrap `k·d ≤ total`, k ≥ 1.
fn expected(e: f64, d: f64, total: f64) -> usize {
    if e >= d {
        (total / d).floor() as usize
    } else if total > e {
        ((total - e) / d).ceil() as usize
    } else {
        0
    }
}

#[test]
fn loop_events_exactly_once_in_order_at_common_rates() {
    let c = clip();
    let times: Vec<f64> = c.events().iter().map(|e| e.time as f64).collect();
    for hz in [24.0, 30.0, 60.0, 144.0] {
        let mut p = Player::new(c.clone());
        let seconds = 1000.0 + 0.5 / hz;
        let fired = run(&mut p, hz, seconds);
        for (i, &idx) in fired.iter().enumerate() {
            assert_eq!(idx, i % 4, "{hz} Hz: event {i} out of order");
        }
        let total = (hz * seconds).round() / hz;
        for (k, &e) in times.iter().enumerate() {
            let n = fired.iter().filter(|&&x| x == k).count();
            assert_eq!(
                n,
                expected(e, 1.3, total),
                "{hz} Hz: event {k} fired {n} times"
            );
        }
    }
}

#[test]
fn backwards_ping_pong_and_clamp() {
    let c = clip();
    for hz in [24.0, 30.0, 60.0, 144.0] {
        let mut p = Player::new(c.clone());
        p.set_speed(-1.0);
        let fired = run(&mut p, hz, 300.0);
        // Backwards from 0: wraps at once (start), then end, foot_r, foot_l, start, ...
        for (i, &idx) in fired.iter().enumerate() {
            assert_eq!(idx, [0, 3, 2, 1][i % 4], "{hz} Hz backwards: event {i}");
        }
        assert!(fired.len() >= 4 * 230);

        let mut p = Player::new(c.clone());
        p.set_loop_mode(LoopMode::PingPong);
        let fired = run(&mut p, hz, 300.0);
        for (i, &idx) in fired.iter().enumerate() {
            assert_eq!(
                idx,
                [0, 1, 2, 3, 2, 1][i % 6],
                "{hz} Hz ping-pong: event {i}"
            );
        }
        assert!(fired.len() >= 6 * 115);

        let mut p = Player::new(c.clone());
        p.set_loop_mode(LoopMode::Clamp);
        assert_eq!(run(&mut p, hz, 100.0), vec![0, 1, 2, 3], "{hz} Hz clamp");
        assert_eq!(p.time(), 1.3);
    }
}

#[test]
fn large_steps_cross_several_loops() {
    let c = clip();
    let mut p = Player::new(c.clone());
    let mut ev = Vec::new();
    // 3.5 s in one step: loops at 1.3 and 2.6, ends at 0.9.
    p.advance(3.5, &mut ev);
    let idx: Vec<usize> = ev.iter().map(|e| e.index).collect();
    assert_eq!(idx, vec![0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2]);
    assert!((p.time() - 0.9).abs() < 1e-5);
    // A huge step is bounded (1000 loops reported) and lands on the right phase.
    let mut p = Player::new(clip());
    ev.clear();
    p.advance(1.0e7 * p.clip().duration() as f64 + 0.5, &mut ev);
    assert!((p.time() - 0.5).abs() < 1e-2, "{}", p.time());
    assert!(ev.len() <= 4 * 1001 + 3);
    // Random step sizes keep the cyclic order.
    let mut p = Player::new(c);
    ev.clear();
    let mut x = 0.123_456_f64;
    for _ in 0..20_000 {
        x = (x * 9301.0 + 49297.0) % 233_280.0;
        p.advance(x / 233_280.0 * 0.2, &mut ev);
    }
    for (i, e) in ev.iter().enumerate() {
        assert_eq!(e.index, i % 4);
    }
}

#[test]
fn seek_pause_and_names() {
    let c = clip();
    let mut p = Player::new(c);
    let mut ev = Vec::new();
    p.seek(0.5);
    p.set_paused(true);
    p.advance(1.0, &mut ev);
    assert!(ev.is_empty());
    assert_eq!(p.time(), 0.5);
    p.set_paused(false);
    p.advance(0.2, &mut ev);
    assert_eq!(ev.len(), 1);
    assert_eq!(&*ev[0].name, "foot_r");
    p.seek(-0.3);
    assert!((p.time() - 1.0).abs() < 1e-6, "seek wraps when looping");
    p.set_loop_mode(LoopMode::Clamp);
    p.seek(7.0);
    assert_eq!(p.time(), 1.3);
}

#[test]
fn cross_fade_blends_and_finishes() {
    let (sk, _) = Skeleton::new(vec![JointDef::new("root", None, Transform::IDENTITY)]).unwrap();
    let a = Arc::new(
        ClipBuilder::new("a")
            .translation(0, Interpolation::Step, &[0.0], &[Vec3::X])
            .duration(1.0)
            .build()
            .unwrap(),
    );
    let b = Arc::new(
        ClipBuilder::new("b")
            .translation(0, Interpolation::Step, &[0.0], &[Vec3::Y])
            .duration(1.0)
            .event("b0", 0.0)
            .build()
            .unwrap(),
    );
    let mut p = Player::new(a);
    let mut bufs = PlayerBuffers::new(&sk, 0);
    let mut out = LocalPose::rest(&sk, 0);
    let mut ev = Vec::new();
    p.advance(0.5, &mut ev);
    p.cross_fade(b.clone(), 0.4);
    p.advance(0.1, &mut ev);
    assert!((p.fade_weight() - 0.25).abs() < 1e-6);
    p.evaluate(&sk, &mut bufs, RotationMode::Slerp, &mut out)
        .unwrap();
    assert!(out.translations[0].abs_diff_eq(Vec3::new(0.75, 0.25, 0.0), 1e-6));
    assert_eq!(
        ev.iter()
            .filter(|e| &*e.name == "b0" && !e.fading_out)
            .count(),
        1
    );
    p.advance(0.35, &mut ev);
    assert!(p.fading_clip().is_none());
    p.evaluate(&sk, &mut bufs, RotationMode::Slerp, &mut out)
        .unwrap();
    assert_eq!(out.translations[0], Vec3::Y);
    assert_eq!(p.clip().id(), b.id());
}

#[test]
fn root_motion_over_loops() {
    let (sk, _) = Skeleton::new(vec![JointDef::new("hips", None, Transform::IDENTITY)]).unwrap();
    // Moves 2 m forward (+z) and turns 0.5 rad per 1 s loop.
    let c = Arc::new(
        ClipBuilder::new("walk")
            .translation(
                0,
                Interpolation::Linear,
                &[0.0, 1.0],
                &[Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 2.0)],
            )
            .rotation(
                0,
                Interpolation::Linear,
                &[0.0, 1.0],
                &[Quat::IDENTITY, Quat::from_rotation_y(0.5)],
            )
            .build()
            .unwrap(),
    );
    let mut p = Player::new(c);
    p.set_root_motion(Some(0));
    let mut ev = Vec::new();
    for _ in 0..250 {
        p.advance(1.0 / 100.0, &mut ev);
    }
    let m = p.take_root_motion();
    assert!(
        m.translation.abs_diff_eq(Vec3::new(0.0, 0.0, 5.0), 1e-4),
        "{}",
        m.translation
    );
    assert!((m.yaw - 1.25).abs() < 1e-4, "{}", m.yaw);
    assert_eq!(p.take_root_motion(), RootMotion::default());
    // The pose holds the root at its start position and heading.
    let mut bufs = PlayerBuffers::new(&sk, 0);
    let mut out = LocalPose::rest(&sk, 0);
    p.evaluate(&sk, &mut bufs, RotationMode::Slerp, &mut out)
        .unwrap();
    assert!(out.translations[0].abs_diff_eq(Vec3::new(0.0, 1.0, 0.0), 1e-5));
    assert!(out.rotations[0].abs_diff_eq(Quat::IDENTITY, 1e-5));
}
