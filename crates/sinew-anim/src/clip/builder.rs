//! [`ClipBuilder`]: collects tracks and events, validates them once and copies them into a
//! [`Clip`]'s buffers in sampling order.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use glam::{Quat, Vec3};

use super::{Clip, Event, Interpolation, NEXT_CLIP_ID, Track};
use crate::error::{AnimError, Channel};

struct Pending {
    channel: Channel,
    target: usize,
    width: usize,
    interpolation: Interpolation,
    times: (usize, usize),
    values: (usize, usize),
}

/// Collects tracks and events, then validates everything at once in [`ClipBuilder::build`].
///
/// ```
/// use glam::{Quat, Vec3};
/// use sinew_anim::{ClipBuilder, Interpolation};
/// let clip = ClipBuilder::new("nod")
///     .rotation(1, Interpolation::Linear, &[0.0, 1.0], &[Quat::IDENTITY, Quat::from_rotation_x(0.5)])
///     .translation(0, Interpolation::Step, &[0.0], &[Vec3::Y])
///     .event("top", 0.5)
///     .build()
///     .unwrap();
/// assert_eq!(clip.duration(), 1.0);
/// ```
#[derive(Default)]
pub struct ClipBuilder {
    name: String,
    duration: Option<f32>,
    pending: Vec<Pending>,
    times: Vec<f32>,
    vec3s: Vec<Vec3>,
    quats: Vec<Quat>,
    floats: Vec<f32>,
    events: Vec<(String, f32)>,
}

impl ClipBuilder {
    /// An empty clip named `name`.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            ..Self::default()
        }
    }

    /// Sets the duration explicitly (default: the latest key or event time).
    pub fn duration(mut self, seconds: f32) -> Self {
        self.duration = Some(seconds);
        self
    }

    fn push_times(&mut self, times: &[f32]) -> (usize, usize) {
        let o = self.times.len();
        self.times.extend_from_slice(times);
        (o, times.len())
    }

    /// Records a track whose values were just appended at `values` (offset, count).
    fn push_track(
        &mut self,
        channel: Channel,
        joint: usize,
        interpolation: Interpolation,
        times: &[f32],
        values: (usize, usize),
    ) {
        let times = self.push_times(times);
        self.pending.push(Pending {
            channel,
            target: joint,
            width: 1,
            interpolation,
            times,
            values,
        });
    }

    /// Adds a translation track for `joint`. For [`Interpolation::CubicSpline`], `values` holds
    /// three entries per key: in-tangent, value, out-tangent (glTF layout).
    pub fn translation(
        mut self,
        joint: usize,
        interpolation: Interpolation,
        times: &[f32],
        values: &[Vec3],
    ) -> Self {
        let o = self.vec3s.len();
        self.vec3s.extend_from_slice(values);
        self.push_track(
            Channel::Translation,
            joint,
            interpolation,
            times,
            (o, values.len()),
        );
        self
    }

    /// Adds a rotation track for `joint` (see [`ClipBuilder::translation`] for the layout).
    /// Non-unit rotation keys are normalised with a warning.
    pub fn rotation(
        mut self,
        joint: usize,
        interpolation: Interpolation,
        times: &[f32],
        values: &[Quat],
    ) -> Self {
        let o = self.quats.len();
        self.quats.extend_from_slice(values);
        self.push_track(
            Channel::Rotation,
            joint,
            interpolation,
            times,
            (o, values.len()),
        );
        self
    }

    /// Adds a scale track for `joint` (see [`ClipBuilder::translation`] for the layout).
    pub fn scale(
        mut self,
        joint: usize,
        interpolation: Interpolation,
        times: &[f32],
        values: &[Vec3],
    ) -> Self {
        let o = self.vec3s.len();
        self.vec3s.extend_from_slice(values);
        self.push_track(
            Channel::Scale,
            joint,
            interpolation,
            times,
            (o, values.len()),
        );
        self
    }

    /// Adds a morph-weight track driving weights `first..first + width`. Values per key are
    /// `width` floats (cubic: `width` in-tangents, `width` values, `width` out-tangents).
    pub fn morph_weights(
        mut self,
        first: usize,
        width: usize,
        interpolation: Interpolation,
        times: &[f32],
        values: &[f32],
    ) -> Self {
        let t = self.push_times(times);
        let o = self.floats.len();
        self.floats.extend_from_slice(values);
        self.pending.push(Pending {
            channel: Channel::MorphWeights,
            target: first,
            width,
            interpolation,
            times: t,
            values: (o, values.len()),
        });
        self
    }

    /// Adds a named event at `time` seconds.
    pub fn event(mut self, name: impl Into<String>, time: f32) -> Self {
        self.events.push((name.into(), time));
        self
    }

    /// Validates and builds the clip.
    ///
    /// # Errors
    /// Per track (numbered in the order they were added): [`AnimError::NoKeys`],
    /// [`AnimError::NonFiniteTime`], [`AnimError::TimesNotIncreasing`],
    /// [`AnimError::ValueCountMismatch`], [`AnimError::BadValue`] (non-finite, or a zero
    /// rotation), [`AnimError::DuplicateTrack`], [`AnimError::ZeroWidth`],
    /// [`AnimError::JointIndexTooLarge`]; per event [`AnimError::BadEventTime`];
    /// [`AnimError::BadDuration`].
    pub fn build(self) -> Result<Clip, AnimError> {
        let clip = self.name.clone();
        let mut latest = 0.0f32;
        for (ti, p) in self.pending.iter().enumerate() {
            let target = p.target as u32;
            let channel = p.channel;
            if p.channel != Channel::MorphWeights && p.target >= crate::skeleton::MAX_JOINTS {
                return Err(AnimError::JointIndexTooLarge {
                    clip,
                    track: ti,
                    joint: p.target,
                });
            }
            if p.width == 0 {
                return Err(AnimError::ZeroWidth { clip, track: ti });
            }
            let times = &self.times[p.times.0..p.times.0 + p.times.1];
            if times.is_empty() {
                return Err(AnimError::NoKeys {
                    clip,
                    track: ti,
                    channel,
                    target,
                });
            }
            for (k, &t) in times.iter().enumerate() {
                if !t.is_finite() {
                    return Err(AnimError::NonFiniteTime {
                        clip,
                        track: ti,
                        channel,
                        target,
                        key: k,
                    });
                }
                if k > 0 && t <= times[k - 1] {
                    return Err(AnimError::TimesNotIncreasing {
                        clip,
                        track: ti,
                        channel,
                        target,
                        key: k,
                        time: t,
                        previous: times[k - 1],
                    });
                }
            }
            latest = latest.max(times[times.len() - 1]);
            let per_key = p.interpolation.elements_per_key() * p.width;
            let expected = per_key * times.len();
            if p.values.1 != expected {
                return Err(AnimError::ValueCountMismatch {
                    clip,
                    track: ti,
                    channel,
                    target,
                    keys: times.len(),
                    expected,
                    found: p.values.1,
                });
            }
            let bad = |e: usize| AnimError::BadValue {
                clip: clip.clone(),
                track: ti,
                channel,
                target,
                key: e / per_key,
            };
            match p.channel {
                Channel::Translation | Channel::Scale => {
                    if let Some(e) = self.vec3s[p.values.0..p.values.0 + p.values.1]
                        .iter()
                        .position(|v| !v.is_finite())
                    {
                        return Err(bad(e));
                    }
                }
                Channel::Rotation => {
                    let vals = &self.quats[p.values.0..p.values.0 + p.values.1];
                    for (e, q) in vals.iter().enumerate() {
                        let is_value = p.interpolation != Interpolation::CubicSpline || e % 3 == 1;
                        if !q.is_finite() || (is_value && q.length_squared() < 1e-12) {
                            return Err(bad(e));
                        }
                    }
                }
                Channel::MorphWeights => {
                    if let Some(e) = self.floats[p.values.0..p.values.0 + p.values.1]
                        .iter()
                        .position(|v| !v.is_finite())
                    {
                        return Err(bad(e));
                    }
                }
            }
        }
        // Sort: channel, then target; duplicates / overlapping morph ranges are errors.
        let mut order: Vec<usize> = (0..self.pending.len()).collect();
        order.sort_by_key(|&i| (self.pending[i].channel, self.pending[i].target));
        for w in order.windows(2) {
            let (a, b) = (&self.pending[w[0]], &self.pending[w[1]]);
            let clash = a.channel == b.channel
                && if a.channel == Channel::MorphWeights {
                    a.target + a.width > b.target
                } else {
                    a.target == b.target
                };
            if clash {
                let (prev, track) = (w[0].min(w[1]), w[0].max(w[1]));
                let p = &self.pending[track];
                return Err(AnimError::DuplicateTrack {
                    clip,
                    track,
                    previous: prev,
                    channel: p.channel,
                    target: p.target as u32,
                });
            }
        }
        let duration = match self.duration {
            Some(d) if !(d.is_finite() && d >= 0.0) => {
                return Err(AnimError::BadDuration { clip, duration: d });
            }
            Some(d) => d,
            None => self
                .events
                .iter()
                .map(|e| e.1)
                .filter(|t| t.is_finite())
                .fold(latest, f32::max),
        };
        let mut events = Vec::with_capacity(self.events.len());
        for (i, (name, time)) in self.events.iter().enumerate() {
            if !(time.is_finite() && *time >= 0.0 && *time <= duration) {
                return Err(AnimError::BadEventTime {
                    clip,
                    event: i,
                    name: name.clone(),
                    time: *time,
                    duration,
                });
            }
            events.push(Event {
                name: Arc::from(name.as_str()),
                time: *time,
            });
        }
        events.sort_by(|a, b| a.time.total_cmp(&b.time));

        // Copy into final buffers in sampling order.
        let mut out = Clip {
            id: NEXT_CLIP_ID.fetch_add(1, Ordering::Relaxed),
            name: self.name.clone(),
            duration,
            tracks: Vec::with_capacity(order.len()),
            ends: [0; 3],
            times: Vec::with_capacity(self.times.len()),
            vec3s: Vec::with_capacity(self.vec3s.len()),
            quats: Vec::with_capacity(self.quats.len()),
            floats: Vec::with_capacity(self.floats.len()),
            events,
            runs: Vec::new(),
            run_ends: [0; 2],
            joint_end: 0,
            morph_end: 0,
            morph_covered: 0,
        };
        let mut renormalised = 0usize;
        // Tracks with bit-identical key times share one copy (glTF samplers usually share their
        // input accessor), so sampling locates a time once per distinct key array.
        let mut shared_times: HashMap<Vec<u32>, u32> = HashMap::new();
        for &i in &order {
            let p = &self.pending[i];
            let times = &self.times[p.times.0..p.times.0 + p.times.1];
            let bits: Vec<u32> = times.iter().map(|t| t.to_bits()).collect();
            let key_offset = *shared_times.entry(bits).or_insert_with(|| {
                let o = out.times.len() as u32;
                out.times.extend_from_slice(times);
                o
            });
            let vr = p.values.0..p.values.0 + p.values.1;
            let value_offset = match p.channel {
                Channel::Translation | Channel::Scale => {
                    let o = out.vec3s.len();
                    out.vec3s.extend_from_slice(&self.vec3s[vr]);
                    o
                }
                Channel::Rotation => {
                    let o = out.quats.len();
                    for (e, q) in self.quats[vr].iter().enumerate() {
                        let is_value = p.interpolation != Interpolation::CubicSpline || e % 3 == 1;
                        let mut q = *q;
                        if is_value && (q.length_squared() - 1.0).abs() > 1e-4 {
                            renormalised += 1;
                            q = q.normalize();
                        }
                        out.quats.push(q);
                    }
                    o
                }
                Channel::MorphWeights => {
                    let o = out.floats.len();
                    out.floats.extend_from_slice(&self.floats[vr]);
                    o
                }
            } as u32;
            match p.channel {
                Channel::MorphWeights => {
                    out.morph_end = out.morph_end.max(p.target + p.width);
                    out.morph_covered += p.width;
                }
                _ => out.joint_end = out.joint_end.max(p.target + 1),
            }
            out.tracks.push(Track {
                channel: p.channel,
                target: p.target as u32,
                width: p.width as u32,
                interpolation: p.interpolation,
                key_offset,
                key_count: p.times.1 as u32,
                value_offset,
                value_stride: 1,
            });
        }
        if renormalised > 0 {
            tracing::warn!(clip = %self.name, keys = renormalised, "rotation keys not unit length; normalised");
        }
        let count = |c: Channel| out.tracks.iter().filter(|t| t.channel == c).count();
        let t = count(Channel::Translation);
        let r = t + count(Channel::Rotation);
        let s = r + count(Channel::Scale);
        out.ends = [t, r, s];
        out.interleave_groups();
        Ok(out)
    }
}
