//! The per-character player: clocks, loop/clamp, cross-fades, speed, pause, seek, and the
//! events a clock crosses. It only keeps time; sampling and blending are `sinew-anim` jobs run
//! by the Sample and Blend sets over the layers this reports.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use sinew_anim::{Clip, SamplingContext};

/// What a clock does at the end of its clip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LoopMode {
    /// Wrap around (events at the wrap fire once per loop).
    #[default]
    Loop,
    /// Stop at the ends.
    Clamp,
}

/// One clip being played: its clock and its sampling cursors.
#[derive(Clone, Debug)]
pub struct PlayLayer {
    /// Index of the clip in the character's model.
    pub clip: usize,
    /// Clip time, seconds, in `[0, duration]`.
    pub time: f32,
    /// Sampling cursors (kept with the layer so a cross-fade does not reset them).
    pub(crate) context: SamplingContext,
}

impl PlayLayer {
    fn new(clip: usize, time: f32, context: SamplingContext) -> Self {
        Self {
            clip,
            time,
            context,
        }
    }
}

/// A cross-fade in progress: the layer fading out and how far the fade is.
#[derive(Clone, Debug)]
pub struct Fade {
    /// The layer fading out.
    pub from: PlayLayer,
    /// Seconds elapsed since the fade began.
    pub elapsed: f32,
    /// Fade length, seconds (> 0).
    pub duration: f32,
}

/// An event a clock crossed this frame (buffered per character, then written as an
/// [`AnimationEvent`] message in character order).
#[derive(Clone, Debug, PartialEq)]
pub struct FiredEvent {
    /// Clip index.
    pub clip: usize,
    /// Event name.
    pub name: Arc<str>,
    /// Event time in the clip.
    pub time: f32,
}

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

/// A control action (see the [`AnimationPlayer`] method of the same name).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlayerAction {
    /// [`AnimationPlayer::play`].
    Play { clip: usize },
    /// [`AnimationPlayer::cross_fade`].
    CrossFade { clip: usize, duration: f32 },
    /// [`AnimationPlayer::set_speed`].
    SetSpeed(f32),
    /// [`AnimationPlayer::pause`].
    Pause,
    /// [`AnimationPlayer::resume`].
    Resume,
    /// [`AnimationPlayer::seek`].
    Seek(f32),
}

/// A character's playback state: the current clip, an optional fade from the previous one,
/// speed, pause and loop mode. Control it directly (from a system with `Query<&mut
/// AnimationPlayer>`, or `Runtime::player_mut`) or with [`PlayerCommand`] messages.
#[derive(Component, Clone, Debug, Default)]
pub struct AnimationPlayer {
    current: Option<PlayLayer>,
    fade: Option<Fade>,
    /// Playback speed (negative plays backwards).
    pub speed: f32,
    /// Whether the clocks are stopped.
    pub paused: bool,
    /// End-of-clip behaviour.
    pub loop_mode: LoopMode,
    pub(crate) fired: Vec<FiredEvent>,
    /// A sampling context kept from a finished layer, reused by the next one (so switching
    /// clips does not allocate once every clip has been seen).
    spare: Option<SamplingContext>,
}

impl AnimationPlayer {
    /// A player of `clip` from `time` at speed 1, looping.
    pub fn new(clip: usize, time: f32) -> Self {
        Self {
            current: Some(PlayLayer::new(clip, time, SamplingContext::new())),
            speed: 1.0,
            fired: Vec::with_capacity(8),
            spare: Some(SamplingContext::new()),
            ..Self::default()
        }
    }

    fn take_context(&mut self) -> SamplingContext {
        self.spare.take().unwrap_or_default()
    }

    /// Switches to `clip` at time 0 immediately (cancels any fade).
    pub fn play(&mut self, clip: usize) {
        if let Some(f) = self.fade.take() {
            self.spare = Some(f.from.context);
        }
        let ctx = match self.current.take() {
            Some(c) => c.context,
            None => self.take_context(),
        };
        self.current = Some(PlayLayer::new(clip, 0.0, ctx));
    }

    /// Fades from the current clip to `clip` (from time 0) over `duration` seconds. A fade
    /// started during another one replaces it: the clip that was fading out is dropped.
    /// A duration ≤ 0 is [`play`](Self::play).
    pub fn cross_fade(&mut self, clip: usize, duration: f32) {
        if duration.is_nan() || duration <= 0.0 {
            self.play(clip);
            return;
        }
        let ctx = match self.fade.take() {
            Some(f) => f.from.context,
            None => self.take_context(),
        };
        let next = PlayLayer::new(clip, 0.0, ctx);
        self.fade = self.current.replace(next).map(|from| Fade {
            from,
            elapsed: 0.0,
            duration,
        });
    }

    /// Sets the speed.
    pub fn set_speed(&mut self, speed: f32) {
        if speed.is_finite() {
            self.speed = speed;
        } else {
            tracing::warn!(speed, "ignoring non-finite playback speed");
        }
    }

    /// Stops the clocks.
    pub fn pause(&mut self) {
        self.paused = true;
    }

    /// Restarts the clocks.
    pub fn resume(&mut self) {
        self.paused = false;
    }

    /// Moves the current clip's clock to `time` (clamped to the clip by Advance) without
    /// firing the events in between.
    pub fn seek(&mut self, time: f32) {
        if let Some(c) = &mut self.current
            && time.is_finite()
        {
            c.time = time;
        }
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
        }
    }

    /// The current layer (fading in when a fade runs).
    pub fn current(&self) -> Option<&PlayLayer> {
        self.current.as_ref()
    }

    /// The fade in progress.
    pub fn fade(&self) -> Option<&Fade> {
        self.fade.as_ref()
    }

    /// Weight of the current layer: `elapsed / duration` during a fade, else 1.
    pub fn current_weight(&self) -> f32 {
        self.fade
            .as_ref()
            .map_or(1.0, |f| (f.elapsed / f.duration).clamp(0.0, 1.0))
    }

    /// The sampling contexts of the layers (current first), for prefetching.
    pub(crate) fn contexts(&self) -> impl Iterator<Item = &SamplingContext> {
        let from = self.fade.as_ref().map(|f| &f.from);
        self.current.iter().chain(from).map(|l| &l.context)
    }

    /// Layers to sample this frame: `(layer, weight)`, current first.
    pub(crate) fn layers_mut(&mut self) -> [Option<(&mut PlayLayer, f32)>; 2] {
        let w = self.current_weight();
        [
            self.current.as_mut().map(|c| (c, w)),
            self.fade.as_mut().map(|f| (&mut f.from, 1.0 - w)),
        ]
    }

    /// Advances the clocks by `dt` seconds of frame time (scaled by the speed), ends finished
    /// fades, and buffers the events the current clip crossed.
    pub(crate) fn advance(&mut self, dt: f32, clips: &[Arc<Clip>]) {
        self.fired.clear();
        if self.paused || dt <= 0.0 {
            return;
        }
        let d = dt * self.speed;
        if let Some(c) = &mut self.current
            && let Some(clip) = clips.get(c.clip)
        {
            c.time = step_clock(
                clip,
                c.time,
                d,
                self.loop_mode,
                Some((c.clip, &mut self.fired)),
            );
        }
        if let Some(f) = &mut self.fade {
            if let Some(clip) = clips.get(f.from.clip) {
                f.from.time = step_clock(clip, f.from.time, d, self.loop_mode, None);
            }
            f.elapsed += dt;
            if f.elapsed >= f.duration
                && let Some(done) = self.fade.take()
            {
                self.spare = Some(done.from.context);
            }
        }
    }
}

/// Moves a clock by `d` seconds, wrapping or clamping, and collects the events crossed: moving
/// forward, the events in `[t0, t1)` (and the one at the very end when a clamped clock reaches
/// it); moving backward, those in `(t1, t0]`. A wrap visits the rest of the clip and continues
/// from the other end, so each event fires once per loop. At most 8 wraps are reported per step
/// (more means a degenerate clip or time step; the clock is still moved exactly).
fn step_clock(
    clip: &Clip,
    t0: f32,
    d: f32,
    mode: LoopMode,
    mut fire: Option<(usize, &mut Vec<FiredEvent>)>,
) -> f32 {
    let dur = clip.duration();
    if dur.is_nan() || dur <= 0.0 {
        return 0.0;
    }
    let events = clip.events();
    // Events with lo <= time < hi (forward) or lo < time <= hi (backward).
    let mut emit = |lo: f32, hi: f32, forward: bool| {
        if let Some((ci, out)) = fire.as_mut() {
            for e in events {
                let inside = if forward {
                    e.time >= lo && e.time < hi
                } else {
                    e.time > lo && e.time <= hi
                };
                if inside {
                    out.push(FiredEvent {
                        clip: *ci,
                        name: e.name.clone(),
                        time: e.time,
                    });
                }
            }
        }
    };
    let t0 = t0.clamp(0.0, dur);
    match mode {
        LoopMode::Clamp => {
            // A clock resting at an end does not fire that end's events again.
            if (d > 0.0 && t0 >= dur) || (d < 0.0 && t0 <= 0.0) {
                return t0;
            }
            let t1 = (t0 + d).clamp(0.0, dur);
            if d > 0.0 {
                let hi = if t1 >= dur { f32::INFINITY } else { t1 };
                emit(t0, hi, true);
            } else if t1 <= 0.0 {
                emit(f32::NEG_INFINITY, t0, false);
            } else {
                emit(t1, t0, false);
            }
            t1
        }
        LoopMode::Loop => {
            let forward = d > 0.0;
            let mut t = t0;
            let mut left = d.abs();
            let mut wraps = 0u32;
            loop {
                let report = wraps < 8;
                if forward {
                    if t + left < dur {
                        if report {
                            emit(t, t + left, true);
                        }
                        return t + left;
                    }
                    if report {
                        emit(t, f32::INFINITY, true);
                    }
                    left -= dur - t;
                    t = 0.0;
                } else {
                    if t - left > 0.0 {
                        if report {
                            emit(t - left, t, false);
                        }
                        return t - left;
                    }
                    if report {
                        emit(f32::NEG_INFINITY, t, false);
                    }
                    left -= t;
                    t = dur;
                }
                wraps += 1;
                if wraps >= 8 {
                    // Degenerate step: place the clock exactly, without reporting further loops.
                    let r = left.rem_euclid(dur);
                    return if forward {
                        r
                    } else {
                        (dur - r).rem_euclid(dur)
                    };
                }
            }
        }
    }
}
