//! Playback: clip clocks with speed, loop modes, pause, seek, cross-fades, events and root
//! motion. The player holds only clocks and `Arc<Clip>`s; the buffers it samples into live in
//! [`PlayerBuffers`] so that callers decide where runtime memory goes.

use std::f32::consts::PI;
use std::sync::Arc;

use glam::{Quat, Vec3};

use crate::blend::{DEFAULT_BLEND_THRESHOLD, Layer, blend};
use crate::clip::{Clip, Track};
use crate::error::{AnimError, Channel};
use crate::pose::LocalPose;
use crate::sample::{RotationMode, SamplingContext, eval_quat, eval_vec3, sample};
use crate::skeleton::Skeleton;

/// What happens at the ends of a clip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LoopMode {
    /// Wrap around (time `duration` is time 0 of the next loop).
    #[default]
    Loop,
    /// Stop at the end (or the start when playing backwards).
    Clamp,
    /// Reverse direction at each end.
    PingPong,
}

/// An event crossed during [`Player::advance`].
#[derive(Clone, Debug, PartialEq)]
pub struct FiredEvent {
    /// The event's name (shared; cloning does not allocate).
    pub name: Arc<str>,
    /// Its clip time.
    pub time: f32,
    /// Its index in [`Clip::events`].
    pub index: usize,
    /// Id of the clip it belongs to ([`Clip::id`]).
    pub clip_id: u64,
    /// Whether it came from the clip being faded out.
    pub fading_out: bool,
}

/// Root motion accumulated by [`Player::advance`]: the root joint's change in horizontal local
/// translation (x, z) and in yaw (rotation about +Y) over the clip time played, including
/// across loop wraps. Exactly what [`Player::hold_root`] takes out of the pose: the root's
/// height stays in the pose, so `y` is always 0 and a host can apply the motion as it is.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RootMotion {
    /// Translation delta in the root joint's parent space (`y` = 0).
    pub translation: Vec3,
    /// Yaw delta in radians.
    pub yaw: f32,
}

#[derive(Clone, Debug)]
struct ClipClock {
    clip: Arc<Clip>,
    time: f64,
    /// Ping-pong: currently playing against the speed's sign.
    reversed: bool,
}

#[derive(Clone, Debug)]
struct Fade {
    from: ClipClock,
    elapsed: f32,
    duration: f32,
}

/// A clip player: clip time (f64 internally, so event detection never double-counts through
/// rounding), speed (negative plays backwards), loop mode, pause, seek and cross-fades.
///
/// Event rule: a step from time `a` to `b` reports events with `a ≤ e < b` (forwards) or
/// `b < e ≤ a` (backwards), in the order they are crossed; at a loop wrap, events at the end
/// being left are reported too (time `duration` is the same instant as time 0), and clamping at
/// an end reports the events at that end once. Over any sequence of steps each event is thus
/// reported exactly once per pass.
#[derive(Clone, Debug)]
pub struct Player {
    current: ClipClock,
    fade: Option<Fade>,
    speed: f32,
    mode: LoopMode,
    paused: bool,
    root_joint: Option<usize>,
    root_motion: RootMotion,
}

impl Player {
    /// A player at time 0, speed 1, looping.
    pub fn new(clip: Arc<Clip>) -> Self {
        Self {
            current: ClipClock {
                clip,
                time: 0.0,
                reversed: false,
            },
            fade: None,
            speed: 1.0,
            mode: LoopMode::Loop,
            paused: false,
            root_joint: None,
            root_motion: RootMotion::default(),
        }
    }

    /// The clip playing (the one faded in, during a cross-fade).
    pub fn clip(&self) -> &Arc<Clip> {
        &self.current.clip
    }

    /// The clip being faded out, if a cross-fade is running.
    pub fn fading_clip(&self) -> Option<&Arc<Clip>> {
        self.fade.as_ref().map(|f| &f.from.clip)
    }

    /// Current clip time in seconds.
    pub fn time(&self) -> f32 {
        self.current.time as f32
    }

    /// Clip time of the clip being faded out, if a cross-fade is running.
    pub fn fading_time(&self) -> Option<f32> {
        self.fade.as_ref().map(|f| f.from.time as f32)
    }

    /// The joint root motion is extracted from ([`Player::set_root_motion`]), if any.
    pub fn root_motion_joint(&self) -> Option<usize> {
        self.root_joint
    }

    /// Playback speed (1 = real time; negative = backwards).
    pub fn speed(&self) -> f32 {
        self.speed
    }

    /// Sets the speed; non-finite values are ignored with a warning.
    pub fn set_speed(&mut self, speed: f32) {
        if speed.is_finite() {
            self.speed = speed;
        } else {
            tracing::warn!(speed, "non-finite player speed ignored");
        }
    }

    /// Loop mode.
    pub fn loop_mode(&self) -> LoopMode {
        self.mode
    }

    /// Sets the loop mode.
    pub fn set_loop_mode(&mut self, mode: LoopMode) {
        self.mode = mode;
    }

    /// Whether paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Pauses or resumes (a paused player's clocks and fades do not move).
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Jumps to `time` (wrapped for looping, clamped otherwise); reports no events. A running
    /// cross-fade continues.
    pub fn seek(&mut self, time: f32) {
        let d = self.current.clip.duration() as f64;
        let t = if time.is_finite() { time as f64 } else { 0.0 };
        self.current.time = match self.mode {
            _ if d <= 0.0 => 0.0,
            LoopMode::Loop => t.rem_euclid(d),
            _ => t.clamp(0.0, d),
        };
    }

    /// Switches to `clip` at time 0 immediately (cancels any fade).
    pub fn play(&mut self, clip: Arc<Clip>) {
        self.current = ClipClock {
            clip,
            time: 0.0,
            reversed: false,
        };
        self.fade = None;
    }

    /// Starts `to` at time 0 and fades it in linearly over `duration` seconds of player time
    /// while the current clip keeps playing and fades out. A fade already running is cut (its
    /// outgoing clip dropped). `duration ≤ 0` (or non-finite) is [`Player::play`].
    pub fn cross_fade(&mut self, to: Arc<Clip>, duration: f32) {
        if !(duration.is_finite() && duration > 0.0) {
            self.play(to);
            return;
        }
        let from = std::mem::replace(
            &mut self.current,
            ClipClock {
                clip: to,
                time: 0.0,
                reversed: false,
            },
        );
        self.fade = Some(Fade {
            from,
            elapsed: 0.0,
            duration,
        });
    }

    /// Weight of the current clip: `elapsed / duration` during a fade, else 1.
    pub fn fade_weight(&self) -> f32 {
        self.fade
            .as_ref()
            .map_or(1.0, |f| (f.elapsed / f.duration).clamp(0.0, 1.0))
    }

    /// Extracts root motion from `joint` (its translation and yaw changes accumulate in
    /// [`Player::take_root_motion`], and [`Player::evaluate`] holds the joint at its clip-start
    /// horizontal position and yaw), or stops extracting with `None`.
    pub fn set_root_motion(&mut self, joint: Option<usize>) {
        self.root_joint = joint;
        self.root_motion = RootMotion::default();
    }

    /// Returns the root motion accumulated since the last call and resets it.
    pub fn take_root_motion(&mut self) -> RootMotion {
        std::mem::take(&mut self.root_motion)
    }

    /// Advances by `dt` seconds of player time (scaled by the speed) and appends the events
    /// crossed to `events` (no allocation once `events` has capacity). A step longer than
    /// [`MAX_LOOPS_PER_STEP`] loops skips the excess whole loops with a `tracing` warning.
    pub fn advance(&mut self, dt: f64, events: &mut Vec<FiredEvent>) {
        if self.paused || !dt.is_finite() {
            return;
        }
        let delta = dt * self.speed as f64;
        let w = {
            let mut done = false;
            if let Some(f) = &mut self.fade {
                f.elapsed += dt.abs() as f32;
                done = f.elapsed >= f.duration;
            }
            if done {
                self.fade = None;
            }
            self.fade_weight()
        };
        let root = self.root_joint;
        let mut rm = RootMotion::default();
        advance_clock(
            &mut self.current,
            delta,
            self.mode,
            events,
            false,
            root,
            w,
            &mut rm,
        );
        if let Some(f) = &mut self.fade {
            advance_clock(
                &mut f.from,
                delta,
                self.mode,
                events,
                true,
                root,
                1.0 - w,
                &mut rm,
            );
        }
        self.root_motion.translation += rm.translation;
        self.root_motion.yaw += rm.yaw;
    }

    /// Samples the player's clip(s) into `out`, cross-fading when a fade runs. `out` must be
    /// sized like `bufs` (see [`PlayerBuffers::new`]).
    ///
    /// # Errors
    /// As [`sample`] and [`blend`].
    pub fn evaluate(
        &self,
        skeleton: &Skeleton,
        bufs: &mut PlayerBuffers,
        mode: RotationMode,
        out: &mut LocalPose,
    ) -> Result<(), AnimError> {
        let PlayerBuffers { contexts, poses } = bufs;
        let (c0, c1) = contexts.split_at_mut(1);
        let (ctx_cur, ctx_old) = if c1[0].clip_id() == self.current.clip.id() {
            (&mut c1[0], &mut c0[0])
        } else {
            (&mut c0[0], &mut c1[0])
        };
        match &self.fade {
            None => {
                sample(
                    &self.current.clip,
                    skeleton,
                    ctx_cur,
                    self.current.time as f32,
                    mode,
                    out,
                )?;
                self.hold_root(&self.current.clip, out);
            }
            Some(f) => {
                let (p0, p1) = poses.split_at_mut(1);
                sample(
                    &self.current.clip,
                    skeleton,
                    ctx_cur,
                    self.current.time as f32,
                    mode,
                    &mut p0[0],
                )?;
                self.hold_root(&self.current.clip, &mut p0[0]);
                sample(
                    &f.from.clip,
                    skeleton,
                    ctx_old,
                    f.from.time as f32,
                    mode,
                    &mut p1[0],
                )?;
                self.hold_root(&f.from.clip, &mut p1[0]);
                let w = self.fade_weight();
                blend(
                    skeleton,
                    &[Layer::new(&p1[0], 1.0 - w), Layer::new(&p0[0], w)],
                    DEFAULT_BLEND_THRESHOLD,
                    out,
                )?;
            }
        }
        Ok(())
    }

    /// With root motion on, holds the root joint of `pose` (sampled from `clip`, the current
    /// or the fading clip) at the clip's start horizontal position and yaw, as
    /// [`Player::evaluate`] does; the motion itself is reported by [`Player::advance`]. A no-op
    /// without root motion. For hosts that sample the player's clips themselves (one pose per
    /// layer, blended later).
    pub fn hold_root(&self, clip: &Clip, pose: &mut LocalPose) {
        let Some(j) = self.root_joint else { return };
        if j >= pose.len() {
            return;
        }
        if let Some(tr) = find_track(clip, Channel::Translation, j) {
            let start = eval_vec3(tr, clip, &mut 0, 0.0);
            let t = &mut pose.translations[j];
            t.x = start.x;
            t.z = start.z;
        }
        if let Some(tr) = find_track(clip, Channel::Rotation, j) {
            let now = pose.rotations[j];
            let start = eval_quat(tr, clip, &mut 0, 0.0, RotationMode::Slerp);
            let d = wrap_angle(yaw(now) - yaw(start));
            pose.rotations[j] = (Quat::from_rotation_y(-d) * now).normalize();
        }
    }
}

/// Sampling contexts and scratch poses for one [`Player`]: the per-instance runtime state.
#[derive(Clone, Debug)]
pub struct PlayerBuffers {
    contexts: [SamplingContext; 2],
    poses: [LocalPose; 2],
}

impl PlayerBuffers {
    /// Buffers for a skeleton with `morphs` morph weights (the output pose should match).
    pub fn new(skeleton: &Skeleton, morphs: usize) -> Self {
        Self {
            contexts: [SamplingContext::new(), SamplingContext::new()],
            poses: [
                LocalPose::rest(skeleton, morphs),
                LocalPose::rest(skeleton, morphs),
            ],
        }
    }

    /// Sizes the contexts for `clip` so that sampling it allocates nothing later.
    pub fn reserve_for(&mut self, clip: &Clip) {
        for c in &mut self.contexts {
            c.reserve(clip.tracks().len());
        }
    }

    /// Bytes of heap memory held (contexts + scratch poses).
    pub fn heap_bytes(&self) -> usize {
        self.contexts.iter().map(|c| c.heap_bytes()).sum::<usize>()
            + self.poses.iter().map(|p| p.heap_bytes()).sum::<usize>()
    }
}

fn find_track(clip: &Clip, channel: Channel, joint: usize) -> Option<&Track> {
    let group = match channel {
        Channel::Translation => clip.translation_tracks(),
        Channel::Rotation => clip.rotation_tracks(),
        _ => clip.scale_tracks(),
    };
    group
        .binary_search_by_key(&(joint as u32), |t| t.target)
        .ok()
        .map(|i| &group[i])
}

fn yaw(q: Quat) -> f32 {
    let f = q * Vec3::Z;
    f.x.atan2(f.z)
}

fn wrap_angle(a: f32) -> f32 {
    let r = (a + PI).rem_euclid(2.0 * PI) - PI;
    if r <= -PI { r + 2.0 * PI } else { r }
}

struct Segments<'a> {
    clip: &'a Clip,
    events: &'a mut Vec<FiredEvent>,
    fading: bool,
    root: Option<(Option<&'a Track>, Option<&'a Track>)>,
    weight: f32,
    rm: &'a mut RootMotion,
}

impl Segments<'_> {
    fn push(&mut self, i: usize) {
        let e = &self.clip.events()[i];
        self.events.push(FiredEvent {
            name: e.name.clone(),
            time: e.time,
            index: i,
            clip_id: self.clip.id(),
            fading_out: self.fading,
        });
    }

    /// Events with `a ≤ e < b`, increasing.
    fn forward(&mut self, a: f64, b: f64) {
        let ev = self.clip.events();
        let lo = ev.partition_point(|e| (e.time as f64) < a);
        let hi = ev.partition_point(|e| (e.time as f64) < b);
        for i in lo..hi {
            self.push(i);
        }
        self.motion(a, b);
    }

    /// Events with `b < e ≤ a`, decreasing (b < a).
    fn backward(&mut self, a: f64, b: f64) {
        let ev = self.clip.events();
        let lo = ev.partition_point(|e| (e.time as f64) <= b);
        let hi = ev.partition_point(|e| (e.time as f64) <= a);
        for i in (lo..hi).rev() {
            self.push(i);
        }
        self.motion(a, b);
    }

    /// Events exactly at `x`.
    fn at(&mut self, x: f64) {
        let ev = self.clip.events();
        let lo = ev.partition_point(|e| (e.time as f64) < x);
        let hi = ev.partition_point(|e| (e.time as f64) <= x);
        for i in lo..hi {
            self.push(i);
        }
    }

    fn motion(&mut self, a: f64, b: f64) {
        let Some((tt, rt)) = self.root else { return };
        let (a, b) = (a as f32, b as f32);
        if let Some(tr) = tt {
            let d = eval_vec3(tr, self.clip, &mut 0, b) - eval_vec3(tr, self.clip, &mut 0, a);
            self.rm.translation += Vec3::new(d.x, 0.0, d.z) * self.weight;
        }
        if let Some(tr) = rt {
            let qa = eval_quat(tr, self.clip, &mut 0, a, RotationMode::Slerp);
            let qb = eval_quat(tr, self.clip, &mut 0, b, RotationMode::Slerp);
            self.rm.yaw += wrap_angle(yaw(qb) - yaw(qa)) * self.weight;
        }
    }
}

/// Most whole loops one [`Player::advance`] step plays out (events reported for each).
pub const MAX_LOOPS_PER_STEP: f64 = 1000.0;

#[allow(clippy::too_many_arguments)]
fn advance_clock(
    c: &mut ClipClock,
    delta: f64,
    mode: LoopMode,
    events: &mut Vec<FiredEvent>,
    fading: bool,
    root: Option<usize>,
    weight: f32,
    rm: &mut RootMotion,
) {
    // Borrowed, not cloned: a crowd shares one `Arc<Clip>`, and a clone per step would make
    // every thread bump the same reference count.
    let ClipClock {
        clip,
        time: clock,
        reversed,
    } = c;
    let clip: &Clip = clip;
    let d = clip.duration() as f64;
    if d <= 0.0 {
        *clock = 0.0;
        return;
    }
    let root = root.map(|j| {
        (
            find_track(clip, Channel::Translation, j),
            find_track(clip, Channel::Rotation, j),
        )
    });
    let mut seg = Segments {
        clip,
        events,
        fading,
        root,
        weight,
        rm,
    };
    let mut t = clock.clamp(0.0, d);
    let mut forward = (delta >= 0.0) != *reversed;
    let mut rem = delta.abs();
    // A step spanning more than MAX_LOOPS_PER_STEP whole loops skips the excess (same final
    // phase; the skipped loops' events and root motion are not reported) so that a huge `dt`
    // cannot stall the frame.
    let period = if mode == LoopMode::PingPong {
        2.0 * d
    } else {
        d
    };
    let whole = (rem / period).floor() - MAX_LOOPS_PER_STEP;
    if mode != LoopMode::Clamp && whole > 0.0 {
        tracing::warn!(clip = %clip.name(), skipped_loops = whole, "player step spans too many loops; skipping");
        rem -= whole * period;
    }
    while rem > 0.0 {
        if forward {
            let room = d - t;
            if rem < room {
                seg.forward(t, t + rem);
                t += rem;
                rem = 0.0;
            } else {
                seg.forward(t, d);
                rem -= room;
                match mode {
                    LoopMode::Loop => {
                        seg.at(d);
                        t = 0.0;
                    }
                    LoopMode::Clamp => {
                        if room > 0.0 {
                            seg.at(d);
                        }
                        t = d;
                        rem = 0.0;
                    }
                    LoopMode::PingPong => {
                        t = d;
                        forward = false;
                        *reversed = !*reversed;
                    }
                }
            }
        } else {
            let room = t;
            if rem < room {
                seg.backward(t, t - rem);
                t -= rem;
                rem = 0.0;
            } else {
                seg.backward(t, 0.0);
                rem -= room;
                match mode {
                    LoopMode::Loop => {
                        seg.at(0.0);
                        t = d;
                    }
                    LoopMode::Clamp => {
                        if room > 0.0 {
                            seg.at(0.0);
                        }
                        t = 0.0;
                        rem = 0.0;
                    }
                    LoopMode::PingPong => {
                        t = 0.0;
                        forward = true;
                        *reversed = !*reversed;
                    }
                }
            }
        }
    }
    // Loop mode keeps time in [0, d) going forwards and (0, d] going backwards.
    *clock = t;
}
