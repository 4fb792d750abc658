//! Helpers shared by the integration tests (each test binary compiles its own copy).

pub mod skin_ref;
