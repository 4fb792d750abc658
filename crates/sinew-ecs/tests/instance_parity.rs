//! ECS Runtime vs `CharacterInstance`, one compute thread, fused and unfused pose stages:
//! bit-identical clocks, events, root motion, poses, palettes and deformed streams over 300
//! frames with cross-fades (one cut by another), speed changes, backwards and ping-pong play,
//! pause, seek and play.

mod common;

#[test]
fn runtime_equals_instance_at_one_thread() {
    let models = common::parity::models();
    let fused = common::parity::run(&models, 1, true, 300);
    let unfused = common::parity::run(&models, 1, false, 300);
    assert_eq!(fused, unfused);
    assert!(fused > 20, "only {fused} events compared");
}
