//! A character's player: [`sinew_anim::Player`] (its f64 clock, loop modes, cross-fades, events
//! and root motion) addressed by clip index in the character's model, plus the sampling cursors
//! of its clips. The ECS, the [`CharacterInstance`](crate::CharacterInstance) and every host
//! built on them play clips through this one type.

use std::sync::Arc;

use sinew_anim::{Clip, FiredEvent, LoopMode, Player, RootMotion, SamplingContext};

/// A control action (see the [`AnimationPlayer`] method of the same name); hosts queue them
/// (the ECS as `PlayerCommand` messages, the C ABI and Python as calls).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlayerAction {
    /// [`AnimationPlayer::play`].
    Play {
        /// Clip index in the model.
        clip: usize,
    },
    /// [`AnimationPlayer::cross_fade`].
    CrossFade {
        /// Clip index in the model.
        clip: usize,
        /// Fade length, seconds.
        duration: f32,
    },
    /// [`AnimationPlayer::set_speed`].
    SetSpeed(f32),
    /// [`AnimationPlayer::pause`].
    Pause,
    /// [`AnimationPlayer::resume`].
    Resume,
    /// [`AnimationPlayer::seek`].
    Seek(f32),
    /// [`AnimationPlayer::set_loop_mode`].
    SetLoopMode(LoopMode),
}

/// A character's playback state: a [`sinew_anim::Player`] over the model's clips (none: the
/// character holds its rest pose), the clip indices it plays, the sampling cursors of the
/// current and the fading clip, and the events its last [`advance`](Self::advance) crossed.
#[cfg_attr(feature = "bevy", derive(bevy_ecs::component::Component))]
#[derive(Clone, Debug)]
pub struct AnimationPlayer {
    clips: Arc<[Arc<Clip>]>,
    player: Option<Player>,
    current: usize,
    fading: Option<usize>,
    /// Sampling cursors, matched to the current and the fading clip by clip id.
    contexts: [SamplingContext; 2],
    fired: Vec<FiredEvent>,
    /// Clip indices (current, fading) when `fired` was filled.
    fired_clips: (usize, Option<usize>),
}

impl AnimationPlayer {
    /// A player over `clips` (the model's) playing `clip` from `time` at speed 1, looping, or
    /// holding the rest pose for `None`. An index past the clips is treated as `None` with a
    /// warning.
    pub fn new(clips: Arc<[Arc<Clip>]>, clip: Option<usize>, time: f32) -> Self {
        let mut p = Self {
            clips,
            player: None,
            current: 0,
            fading: None,
            contexts: Default::default(),
            fired: Vec::with_capacity(8),
            fired_clips: (0, None),
        };
        if let Some(c) = clip {
            p.play(c);
            p.seek(time);
        }
        p
    }

    fn clip_arc(&self, clip: usize) -> Option<Arc<Clip>> {
        let c = self.clips.get(clip).cloned();
        if c.is_none() {
            tracing::warn!(
                clip,
                clips = self.clips.len(),
                "clip index out of range; ignored"
            );
        }
        c
    }

    /// Switches to `clip` at time 0 immediately (cancels any fade). Speed, loop mode and root
    /// motion settings carry over.
    pub fn play(&mut self, clip: usize) {
        let Some(c) = self.clip_arc(clip) else { return };
        match &mut self.player {
            Some(p) => p.play(c),
            None => self.player = Some(Player::new(c)),
        }
        self.current = clip;
        self.fading = None;
        for ctx in &mut self.contexts {
            ctx.reserve(self.clips[clip].tracks().len());
        }
    }

    /// Fades from the current clip to `clip` (from time 0) over `duration` seconds; see
    /// [`Player::cross_fade`]. Without a current clip, or for `duration ≤ 0`, it is
    /// [`play`](Self::play).
    pub fn cross_fade(&mut self, clip: usize, duration: f32) {
        let Some(c) = self.clip_arc(clip) else { return };
        let Some(p) = &mut self.player else {
            self.play(clip);
            return;
        };
        p.cross_fade(c, duration);
        self.fading = p.fading_clip().is_some().then_some(self.current);
        self.current = clip;
    }

    /// Sets the speed (negative plays backwards); non-finite values are ignored with a warning.
    pub fn set_speed(&mut self, speed: f32) {
        match &mut self.player {
            Some(p) => p.set_speed(speed),
            None => tracing::debug!("speed set on a player without a clip; ignored"),
        }
    }

    /// Playback speed (1 without a clip).
    pub fn speed(&self) -> f32 {
        self.player.as_ref().map_or(1.0, Player::speed)
    }

    /// Stops the clocks.
    pub fn pause(&mut self) {
        if let Some(p) = &mut self.player {
            p.set_paused(true);
        }
    }

    /// Restarts the clocks.
    pub fn resume(&mut self) {
        if let Some(p) = &mut self.player {
            p.set_paused(false);
        }
    }

    /// Whether the clocks are stopped.
    pub fn is_paused(&self) -> bool {
        self.player.as_ref().is_some_and(Player::is_paused)
    }

    /// End-of-clip behaviour.
    pub fn loop_mode(&self) -> LoopMode {
        self.player
            .as_ref()
            .map_or_else(LoopMode::default, Player::loop_mode)
    }

    /// Sets the end-of-clip behaviour.
    pub fn set_loop_mode(&mut self, mode: LoopMode) {
        if let Some(p) = &mut self.player {
            p.set_loop_mode(mode);
        }
    }

    /// Moves the current clip's clock to `time` (wrapped when looping, clamped otherwise)
    /// without reporting the events in between.
    pub fn seek(&mut self, time: f32) {
        if let Some(p) = &mut self.player {
            p.seek(time);
        }
    }

    /// Extracts root motion from skeleton joint `joint` (see [`Player::set_root_motion`]), or
    /// stops with `None`.
    pub fn set_root_motion(&mut self, joint: Option<usize>) {
        if let Some(p) = &mut self.player {
            p.set_root_motion(joint);
        }
    }

    /// The root motion accumulated since the last call, reset (zero without root motion).
    pub fn take_root_motion(&mut self) -> RootMotion {
        self.player
            .as_mut()
            .map_or_else(RootMotion::default, Player::take_root_motion)
    }

    /// Applies a [`PlayerAction`].
    pub fn apply(&mut self, action: PlayerAction) {
        match action {
            PlayerAction::Play { clip } => self.play(clip),
            PlayerAction::CrossFade { clip, duration } => self.cross_fade(clip, duration),
            PlayerAction::SetSpeed(s) => self.set_speed(s),
            PlayerAction::Pause => self.pause(),
            PlayerAction::Resume => self.resume(),
            PlayerAction::Seek(t) => self.seek(t),
            PlayerAction::SetLoopMode(m) => self.set_loop_mode(m),
        }
    }

    /// The clip playing (the one fading in during a cross-fade), `None` at the rest pose.
    pub fn clip(&self) -> Option<usize> {
        self.player.as_ref().map(|_| self.current)
    }

    /// The current clip's time, seconds (0 without a clip).
    pub fn time(&self) -> f32 {
        self.player.as_ref().map_or(0.0, Player::time)
    }

    /// The clip fading out and its time, during a cross-fade.
    pub fn fading(&self) -> Option<(usize, f32)> {
        let t = self.player.as_ref()?.fading_time()?;
        Some((self.fading?, t))
    }

    /// Weight of the current clip: the fade's progress during a cross-fade, else 1.
    pub fn current_weight(&self) -> f32 {
        self.player.as_ref().map_or(1.0, Player::fade_weight)
    }

    /// The underlying clock.
    pub fn player(&self) -> Option<&Player> {
        self.player.as_ref()
    }

    /// The model's clips this player indexes.
    pub fn clips(&self) -> &Arc<[Arc<Clip>]> {
        &self.clips
    }

    /// Advances the clocks by `dt` seconds (scaled by the speed), ends finished fades, and
    /// keeps the events crossed (current and fading clip, in order) for
    /// [`fired`](Self::fired). Allocation-free once the event buffer has grown.
    pub fn advance(&mut self, dt: f64) {
        self.fired.clear();
        self.fired_clips = (self.current, self.fading);
        let Some(p) = &mut self.player else { return };
        p.advance(dt, &mut self.fired);
        if p.fading_clip().is_none() {
            self.fading = None;
        }
    }

    /// Forgets the events of the last advance (a frame that did not advance reports none).
    pub fn clear_fired(&mut self) {
        self.fired.clear();
    }

    /// The events the last [`advance`](Self::advance) crossed, each with the index of its
    /// clip in the model.
    pub fn fired(&self) -> impl ExactSizeIterator<Item = (usize, &FiredEvent)> {
        let (cur, fading) = self.fired_clips;
        self.fired.iter().map(move |e| {
            (
                if e.fading_out {
                    fading.unwrap_or(cur)
                } else {
                    cur
                },
                e,
            )
        })
    }

    /// The layers to sample this frame, current first: `(clip, time, weight)` with the
    /// sampling context of that clip, and the player (for [`Player::hold_root`]).
    pub(crate) fn layers_mut(&mut self) -> (Option<&Player>, [Option<Layer<'_>>; 2]) {
        let Some(p) = &self.player else {
            return (None, [None, None]);
        };
        let cur = p.clip().id();
        let old = p.fading_clip().map(|c| c.id());
        let [c0, c1] = &mut self.contexts;
        let (ctx_cur, ctx_old) = if c1.clip_id() == cur || old.is_some_and(|o| c0.clip_id() == o) {
            (c1, c0)
        } else {
            (c0, c1)
        };
        let w = p.fade_weight();
        let current = Layer {
            clip: p.clip(),
            time: p.time(),
            weight: w,
            context: ctx_cur,
        };
        let fading = match (p.fading_clip(), p.fading_time()) {
            (Some(clip), Some(time)) => Some(Layer {
                clip,
                time,
                weight: 1.0 - w,
                context: ctx_old,
            }),
            _ => None,
        };
        (Some(p), [Some(current), fading])
    }

    /// The sampling contexts (for prefetching a crowd's cursors).
    pub fn contexts(&self) -> &[SamplingContext; 2] {
        &self.contexts
    }
}

/// One clip to sample this frame.
pub(crate) struct Layer<'a> {
    pub(crate) clip: &'a Arc<Clip>,
    pub(crate) time: f32,
    pub(crate) weight: f32,
    pub(crate) context: &'a mut SamplingContext,
}
