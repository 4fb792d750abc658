//! ECS Runtime vs `CharacterInstance` with two compute threads (bevy's pool is process-wide,
//! so this thread count has its own test binary): bit-identical over 300 frames.

mod common;

#[test]
fn runtime_equals_instance_at_two_threads() {
    let models = common::parity::models();
    let events = common::parity::run(&models, 2, true, 300);
    assert!(events > 20, "only {events} events compared");
}
