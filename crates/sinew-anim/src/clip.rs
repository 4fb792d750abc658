//! Animation clips: T/R/S tracks per joint, morph-weight tracks and named events, with all keys
//! in a few contiguous buffers, validated once by [`ClipBuilder::build`].

mod builder;
mod groups;

pub use builder::ClipBuilder;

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
