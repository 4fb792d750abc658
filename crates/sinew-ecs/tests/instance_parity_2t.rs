//! ECS Runtime vs `CharacterInstance` with two threads (its own test binary, as when the
//! compute pool was process-wide): bit-identical over 300 frames.

mod common;

#[test]
fn runtime_equals_instance_at_two_threads() {
    let models = common::parity::models();
    let events = common::parity::run(&models, 2, true, 300);
    assert!(events > 20, "only {events} events compared");
}
