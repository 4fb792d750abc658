//! Animation clips: T/R/S tracks per joint, morph-weight tracks and named events, with all keys
//! in a few contiguous buffers, validated once by [`ClipBuilder::build`].

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::{Quat, Vec3};

use crate::error::{AnimError, Channel};
use crate::pose::LocalPose;

/// How values between two keys are computed, as glTF 2.0 defines it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Interpolation {
    /// The value of the key at or before the time.
    Step,
    /// Linear for vectors and weights, spherical linear (shortest arc) for rotations.
    #[default]
    Linear,
    /// Cubic Hermite spline. Each key stores `[in-tangent, value, out-tangent]`; tangents are
    /// multiplied by the key interval; rotations are normalised afterwards.
    CubicSpline,
}

impl Interpolation {
    /// Stored elements per key and component (3 for cubic splines: in-tangent, value, out-tangent).
    pub fn elements_per_key(self) -> usize {
        match self {
            Interpolation::CubicSpline => 3,
            _ => 1,
        }
    }
}

/// One track's description; its keys live in the clip's shared buffers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Track {
    /// What the track drives.
    pub channel: Channel,
    /// Joint index (T/R/S) or index of the first morph weight (morph tracks).
    pub target: u32,
    /// Components per value: 1 for T/R/S, the number of morph weights for morph tracks.
    pub width: u32,
    /// Interpolation between keys.
    pub interpolation: Interpolation,
    /// Offset of the first key time in [`Clip::times`].
    pub key_offset: u32,
    /// Number of keys (at least 1).
    pub key_count: u32,
    /// Offset of the first value in the channel's value buffer ([`Clip::vec3_values`] for
    /// translation and scale, [`Clip::quat_values`] for rotation, [`Clip::float_values`] for
    /// morph weights), in elements.
    pub value_offset: u32,
    /// Distance between the track's consecutive stored elements, in elements: 1, or the number
    /// of tracks in its interleaved group (see [`Clip`]). Element `e` of the track is at
    /// `value_offset + e · value_stride` (for morph tracks, times the width).
    pub value_stride: u32,
}

/// A run of consecutive tracks of one channel (T, R or S) that [`crate::sample`] evaluates
/// together: a single track, or an interleaved group (tracks sharing one key array, LINEAR or
/// STEP, values stored key-major).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Run {
    /// Index of the first track in [`Clip::tracks`].
    pub start: u32,
    /// Number of tracks (1 for a track sampled alone).
    pub len: u32,
    /// Whether the tracks drive consecutive joints `target, target + 1, …`.
    pub dense: bool,
}

/// A named marker at a clip time (e.g. a foot contact).
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Event name, shared (cloning it does not allocate).
    pub name: Arc<str>,
    /// Clip time in seconds, in `[0, duration]`.
    pub time: f32,
}

static NEXT_CLIP_ID: AtomicU64 = AtomicU64::new(1);

/// An immutable animation clip. Build it with [`ClipBuilder`]; share it between players behind an
/// `Arc` (players hold `Arc<Clip>`; nothing per instance copies key data).
///
/// Tracks are stored sorted: translation tracks by joint, then rotation tracks, then scale
/// tracks, then morph tracks; a sampling context keeps one cursor per track in that order.
///
/// Consecutive tracks of one channel that share their key times (glTF exporters key every
/// joint at the same frames) and interpolate LINEAR or STEP form a group whose values are
/// stored interleaved, key-major: the group's values at key 0, then at key 1, and so on
/// ([`Track::value_stride`] = group size). Sampling such a group locates the time once and
/// reads two contiguous rows, instead of two scattered keys per track.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    id: u64,
    name: String,
    duration: f32,
    tracks: Vec<Track>,
    /// End (exclusive) of the translation, rotation and scale track ranges.
    ends: [usize; 3],
    times: Vec<f32>,
    vec3s: Vec<Vec3>,
    quats: Vec<Quat>,
    floats: Vec<f32>,
    events: Vec<Event>,
    /// T, R and S tracks split into runs sampled together, in track order.
    runs: Vec<Run>,
    /// End (exclusive) of the translation and rotation runs in `runs`.
    run_ends: [usize; 2],
    joint_end: usize,
    morph_end: usize,
    morph_covered: usize,
}

impl Clip {
    /// Clip name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A process-unique id (sampling contexts use it to notice a clip change).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Duration in seconds (the clip time range is `[0, duration]`).
    pub fn duration(&self) -> f32 {
        self.duration
    }

    /// All tracks, sorted as described on [`Clip`].
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Translation tracks (sorted by joint).
    pub fn translation_tracks(&self) -> &[Track] {
        &self.tracks[..self.ends[0]]
    }

    /// Rotation tracks (sorted by joint).
    pub fn rotation_tracks(&self) -> &[Track] {
        &self.tracks[self.ends[0]..self.ends[1]]
    }

    /// Scale tracks (sorted by joint).
    pub fn scale_tracks(&self) -> &[Track] {
        &self.tracks[self.ends[1]..self.ends[2]]
    }

    /// Morph-weight tracks (sorted by first weight).
    pub fn morph_tracks(&self) -> &[Track] {
        &self.tracks[self.ends[2]..]
    }

    /// Range ends of the T, R, S track groups in [`Clip::tracks`].
    pub(crate) fn ends(&self) -> [usize; 3] {
        self.ends
    }

    /// The translation, rotation and scale runs (see [`Run`]).
    pub(crate) fn runs(&self) -> [&[Run]; 3] {
        let [a, b] = self.run_ends;
        [&self.runs[..a], &self.runs[a..b], &self.runs[b..]]
    }

    /// The stored elements of a translation or scale track: `key_count` values, or
    /// `3 · key_count` for cubic splines (`[in-tangent, value, out-tangent]` per key).
    /// Empty for other channels.
    pub fn vec3_elements<'a>(&'a self, track: &Track) -> impl Iterator<Item = Vec3> + 'a {
        let (offset, stride) = (track.value_offset as usize, track.value_stride as usize);
        let n = match track.channel {
            Channel::Translation | Channel::Scale => {
                track.key_count as usize * track.interpolation.elements_per_key()
            }
            _ => 0,
        };
        (0..n).map(move |e| self.vec3s[offset + e * stride])
    }

    /// The stored elements of a rotation track (as [`Clip::vec3_elements`]); empty for other
    /// channels.
    pub fn quat_elements<'a>(&'a self, track: &Track) -> impl Iterator<Item = Quat> + 'a {
        let (offset, stride) = (track.value_offset as usize, track.value_stride as usize);
        let n = match track.channel {
            Channel::Rotation => track.key_count as usize * track.interpolation.elements_per_key(),
            _ => 0,
        };
        (0..n).map(move |e| self.quats[offset + e * stride])
    }

    /// All key times (each track's are `times[key_offset..key_offset + key_count]`).
    pub fn times(&self) -> &[f32] {
        &self.times
    }

    /// Translation and scale values.
    pub fn vec3_values(&self) -> &[Vec3] {
        &self.vec3s
    }

    /// Rotation values (unit quaternions; cubic-spline tangents are not normalised).
    pub fn quat_values(&self) -> &[Quat] {
        &self.quats
    }

    /// Morph weight values.
    pub fn float_values(&self) -> &[f32] {
        &self.floats
    }

    /// Key times of one track.
    pub fn track_times(&self, track: &Track) -> &[f32] {
        &self.times[track.key_offset as usize..(track.key_offset + track.key_count) as usize]
    }

    /// Events sorted by time (stable for equal times).
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// One past the largest joint index any track drives (0 without joint tracks).
    pub fn joint_end(&self) -> usize {
        self.joint_end
    }

    /// One past the largest morph weight index any track drives.
    pub fn morph_end(&self) -> usize {
        self.morph_end
    }

    /// Whether every joint `0..joints` has a translation, a rotation and a scale track, so a
    /// sample need not start from the rest pose.
    pub fn covers_all_joints(&self, joints: usize) -> bool {
        self.ends[0] == joints
            && self.ends[1] - self.ends[0] == joints
            && self.ends[2] - self.ends[1] == joints
    }

    /// Whether the morph tracks drive every weight `0..morphs`.
    pub fn covers_all_morphs(&self, morphs: usize) -> bool {
        self.morph_covered == morphs && self.morph_end == morphs
    }

    /// Bytes of key data (times and values) this clip holds; shared by every player of it.
    pub fn data_bytes(&self) -> usize {
        self.times.len() * 4
            + self.vec3s.len() * size_of::<Vec3>()
            + self.quats.len() * size_of::<Quat>()
            + self.floats.len() * 4
            + self.tracks.len() * size_of::<Track>()
    }

    /// The same clip made additive against a reference pose: translation keys become
    /// `t − t_ref`, rotations `q · q_ref⁻¹` (so that applying the delta as `q_add · q_ref`
    /// gives back `q`), scales `s / s_ref` (per component; a zero reference component is
    /// treated as 1), morph weights `w − w_ref` (missing reference weights are 0). These maps
    /// are linear in the keys (and right-multiplication by a unit quaternion commutes with slerp
    /// and with normalisation), so every interpolation mode stays exact.
    ///
    /// # Errors
    /// [`AnimError::ClipJointOutOfRange`] when the reference pose has fewer joints than the clip drives.
    pub fn to_additive(&self, reference: &LocalPose) -> Result<Clip, AnimError> {
        if self.joint_end > reference.len() || !reference.is_consistent() {
            return Err(AnimError::ClipJointOutOfRange {
                clip: self.name.clone(),
                joint: self.joint_end.saturating_sub(1),
                count: reference.len(),
            });
        }
        let mut out = self.clone();
        out.id = NEXT_CLIP_ID.fetch_add(1, Ordering::Relaxed);
        out.name = format!("{} (additive)", self.name);
        for tr in &self.tracks {
            let j = tr.target as usize;
            let cubic = tr.interpolation == Interpolation::CubicSpline;
            let elements = tr.interpolation.elements_per_key() * tr.key_count as usize;
            // Stored positions of the track's elements (strided in interleaved groups).
            let at = |e: usize| tr.value_offset as usize + e * tr.value_stride as usize;
            match tr.channel {
                Channel::Translation => {
                    let r = reference.translations[j];
                    for e in 0..elements {
                        // Tangents (cubic elements 0 and 2) are derivatives: unchanged.
                        if !cubic || e % 3 == 1 {
                            out.vec3s[at(e)] -= r;
                        }
                    }
                }
                Channel::Rotation => {
                    let inv = reference.rotations[j].inverse();
                    for e in 0..elements {
                        out.quats[at(e)] *= inv;
                    }
                }
                Channel::Scale => {
                    let s = reference.scales[j];
                    let s = Vec3::select(s.abs().cmplt(Vec3::splat(1e-8)), Vec3::ONE, s);
                    for e in 0..elements {
                        out.vec3s[at(e)] /= s;
                    }
                }
                Channel::MorphWeights => {
                    let per = tr.interpolation.elements_per_key() * tr.width as usize;
                    let range = tr.value_offset as usize
                        ..tr.value_offset as usize + per * tr.key_count as usize;
                    let w = tr.width as usize;
                    for (e, v) in out.floats[range].iter_mut().enumerate() {
                        let elem = e / w;
                        if !cubic || elem % 3 == 1 {
                            let idx = j + e % w;
                            *v -= reference.morph_weights.get(idx).copied().unwrap_or(0.0);
                        }
                    }
                }
            }
        }
        Ok(out)
    }
}

impl Clip {
    /// Finds the runs of T, R and S tracks (see [`Run`]) and stores each group of two or more
    /// tracks interleaved. Build appends every track's values in track order, so a group's
    /// values are one contiguous region, transposed here from track-major to key-major.
    fn interleave_groups(&mut self) {
        let mut runs = Vec::new();
        let mut start = 0usize;
        let end = self.ends[2];
        while start < end {
            let first = self.tracks[start];
            let groupable = first.interpolation != Interpolation::CubicSpline;
            let mut stop = start + 1;
            while groupable
                && stop < end
                && self.tracks[stop].channel == first.channel
                && self.tracks[stop].interpolation == first.interpolation
                && self.tracks[stop].key_offset == first.key_offset
                && self.tracks[stop].key_count == first.key_count
            {
                stop += 1;
            }
            let len = stop - start;
            let dense =
                (start..stop).all(|i| self.tracks[i].target == first.target + (i - start) as u32);
            if len > 1 {
                let (base, n) = (first.value_offset as usize, first.key_count as usize);
                match first.channel {
                    Channel::Rotation => transpose(&mut self.quats[base..base + len * n], len, n),
                    _ => transpose(&mut self.vec3s[base..base + len * n], len, n),
                }
                for (g, tr) in self.tracks[start..stop].iter_mut().enumerate() {
                    tr.value_offset = (base + g) as u32;
                    tr.value_stride = len as u32;
                }
            }
            runs.push(Run {
                start: start as u32,
                len: len as u32,
                dense,
            });
            start = stop;
        }
        // Runs never cross a channel boundary, so each channel's runs end where its tracks do.
        let end_of = |tracks: usize| runs.partition_point(|r: &Run| (r.start as usize) < tracks);
        self.run_ends = [end_of(self.ends[0]), end_of(self.ends[1])];
        self.runs = runs;
    }
}

/// Rewrites `rows × cols` values stored row by row as `cols × rows` (row `r`, column `c` moves
/// to `c · rows + r`).
fn transpose<T: Copy>(values: &mut [T], rows: usize, cols: usize) {
    let src = values.to_vec();
    for r in 0..rows {
        for c in 0..cols {
            values[c * rows + r] = src[r * cols + c];
        }
    }
}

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

    /// Adds a translation track for `joint`. For [`Interpolation::CubicSpline`], `values` holds
    /// three entries per key: in-tangent, value, out-tangent (glTF layout).
    pub fn translation(
        mut self,
        joint: usize,
        interpolation: Interpolation,
        times: &[f32],
        values: &[Vec3],
    ) -> Self {
        let t = self.push_times(times);
        let o = self.vec3s.len();
        self.vec3s.extend_from_slice(values);
        self.pending.push(Pending {
            channel: Channel::Translation,
            target: joint,
            width: 1,
            interpolation,
            times: t,
            values: (o, values.len()),
        });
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
        let t = self.push_times(times);
        let o = self.quats.len();
        self.quats.extend_from_slice(values);
        self.pending.push(Pending {
            channel: Channel::Rotation,
            target: joint,
            width: 1,
            interpolation,
            times: t,
            values: (o, values.len()),
        });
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
        let t = self.push_times(times);
        let o = self.vec3s.len();
        self.vec3s.extend_from_slice(values);
        self.pending.push(Pending {
            channel: Channel::Scale,
            target: joint,
            width: 1,
            interpolation,
            times: t,
            values: (o, values.len()),
        });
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
