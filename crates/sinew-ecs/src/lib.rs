//! Sinew ECS runtime on bevy_ecs: components, system sets, headless driver.
