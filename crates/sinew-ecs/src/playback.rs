//! Playback messages. The player itself is `sinew_character::AnimationPlayer` (a
//! `sinew_anim::Player` by clip index), stored as a component; this module adds the bevy_ecs
//! messages that control it from outside and report the events it crosses.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use sinew_character::PlayerAction;

/// Animation event delivered as a bevy_ecs message (read it with `MessageReader`).
#[derive(Message, Clone, Debug, PartialEq)]
pub struct AnimationEvent {
    /// The character whose clock crossed the event.
    pub character: Entity,
    /// Clip index in the character's model.
    pub clip: usize,
    /// Event name (shared; no allocation per event).
    pub name: Arc<str>,
    /// Event time in the clip, seconds.
    pub time: f32,
    /// Whether it came from the clip being faded out.
    pub fading_out: bool,
}

/// A control request from outside the character's own systems, applied at the start of
/// Advance (write it with `MessageWriter<PlayerCommand>` or [`Runtime::command`](crate::Runtime::command)).
#[derive(Message, Clone, Copy, Debug, PartialEq)]
pub struct PlayerCommand {
    /// The character.
    pub character: Entity,
    /// What to do.
    pub action: PlayerAction,
}
