//! Control from Bevy's `Commands`: each call queues one of Sinew's [`PlayerCommand`]
//! messages, which Sinew's Advance set applies to the character's player at the start of its
//! next frame (the same path as writing the message yourself).

use std::borrow::Cow;

use bevy_ecs::prelude::*;
use sinew_ecs::{Character, LoopMode, PlayerAction, PlayerCommand};

/// Player control on a character's `EntityCommands`.
pub trait SinewCommandsExt {
    /// Queues `action` for this character.
    fn sinew(&mut self, action: PlayerAction) -> &mut Self;

    /// Plays clip `clip` from its start.
    fn sinew_play(&mut self, clip: usize) -> &mut Self {
        self.sinew(PlayerAction::Play { clip })
    }

    /// Cross-fades to clip `clip` over `duration` seconds (the old clip becomes the fading
    /// layer, blended out linearly).
    fn sinew_cross_fade(&mut self, clip: usize, duration: f32) -> &mut Self {
        self.sinew(PlayerAction::CrossFade { clip, duration })
    }

    /// Sets the playback speed.
    fn sinew_speed(&mut self, speed: f32) -> &mut Self {
        self.sinew(PlayerAction::SetSpeed(speed))
    }

    /// Sets the loop mode.
    fn sinew_loop_mode(&mut self, mode: LoopMode) -> &mut Self {
        self.sinew(PlayerAction::SetLoopMode(mode))
    }

    /// Cross-fades to the clip named `name` (a warning, and nothing else, when the character's
    /// model has no such clip or the entity is not a built character).
    fn sinew_cross_fade_named(
        &mut self,
        name: impl Into<Cow<'static, str>>,
        duration: f32,
    ) -> &mut Self;
}

impl SinewCommandsExt for EntityCommands<'_> {
    fn sinew(&mut self, action: PlayerAction) -> &mut Self {
        self.queue(move |entity: EntityWorldMut<'_>| {
            let character = entity.id();
            entity
                .into_world_mut()
                .write_message(PlayerCommand { character, action });
        })
    }

    fn sinew_cross_fade_named(
        &mut self,
        name: impl Into<Cow<'static, str>>,
        duration: f32,
    ) -> &mut Self {
        let name = name.into();
        self.queue(move |entity: EntityWorldMut<'_>| {
            let character = entity.id();
            let Some(clip) = entity
                .get::<Character>()
                .and_then(|c| c.model.clip_index(&name))
            else {
                tracing::warn!(entity = ?character, clip = %name, "cross-fade to a clip the character does not have (or not built yet); ignored");
                return;
            };
            entity.into_world_mut().write_message(PlayerCommand {
                character,
                action: PlayerAction::CrossFade { clip, duration },
            });
        })
    }
}
