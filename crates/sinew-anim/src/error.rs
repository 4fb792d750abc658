//! The crate's single error type.

use std::fmt;

/// Which channel a clip track drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// Local translation of a joint (`Vec3`).
    Translation,
    /// Local rotation of a joint (unit `Quat`).
    Rotation,
    /// Local scale of a joint (`Vec3`).
    Scale,
    /// A run of `width` morph-target weights (`f32` each).
    MorphWeights,
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Channel::Translation => "translation",
            Channel::Rotation => "rotation",
            Channel::Scale => "scale",
            Channel::MorphWeights => "morph weights",
        })
    }
}

/// Everything that can go wrong in sinew-anim. Messages name the object (clip, track, joint,
/// layer) and the index so that the caller can find the bad data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnimError {
    // ---- skeleton ----
    /// More joints than `u16` indices allow (the sentinel `u16::MAX` means "no parent").
    #[error("skeleton has {count} joints; at most 65535 are supported")]
    TooManyJoints {
        /// How many there are.
        count: usize,
    },
    /// A joint names a parent index that does not exist.
    #[error(
        "skeleton joint {joint} ({name:?}) has parent {parent}, but there are only {count} joints"
    )]
    ParentOutOfRange {
        /// Joint index.
        joint: usize,
        /// Joint name.
        name: String,
        /// The parent index given.
        parent: usize,
        /// How many there are.
        count: usize,
    },
    /// The parent links contain a cycle (a joint is its own ancestor).
    #[error("skeleton joint {joint} ({name:?}) is its own ancestor (cycle in the hierarchy)")]
    Cycle {
        /// Joint index.
        joint: usize,
        /// Joint name.
        name: String,
    },
    /// A rest transform has a NaN/infinite component or a zero rotation.
    #[error("skeleton joint {joint} ({name:?}) has a non-finite or degenerate rest transform")]
    BadRestTransform {
        /// Joint index.
        joint: usize,
        /// Joint name.
        name: String,
    },

    // ---- skin ----
    /// A skin lists a joint index outside the skeleton.
    #[error(
        "skin joint {index} refers to skeleton joint {joint}, but the skeleton has {count} joints"
    )]
    SkinJointOutOfRange {
        /// Index of the offending element.
        index: usize,
        /// Joint index.
        joint: usize,
        /// How many there are.
        count: usize,
    },
    /// More inverse bind matrices than skin joints.
    #[error("skin has {joints} joints but {matrices} inverse bind matrices")]
    InverseBindCount {
        /// Joints of the skin.
        joints: usize,
        /// Inverse bind matrices given.
        matrices: usize,
    },
    /// An inverse bind matrix has a non-finite entry.
    #[error("skin inverse bind matrix {index} is not finite")]
    NonFiniteInverseBind {
        /// Index of the offending element.
        index: usize,
    },

    // ---- clip ----
    /// A track without keys.
    #[error("clip {clip:?}: track {track} ({channel} of target {target}) has no keys")]
    NoKeys {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// The channel the track drives.
        channel: Channel,
        /// Joint (or first morph weight) the track drives.
        target: u32,
    },
    /// A key time is NaN or infinite.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) key {key} has a non-finite time"
    )]
    NonFiniteTime {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// The channel the track drives.
        channel: Channel,
        /// Joint (or first morph weight) the track drives.
        target: u32,
        /// Key index in the track.
        key: usize,
    },
    /// Key times must be strictly increasing.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) key {key} time {time} is not after the previous key's {previous}"
    )]
    TimesNotIncreasing {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// The channel the track drives.
        channel: Channel,
        /// Joint (or first morph weight) the track drives.
        target: u32,
        /// Key index in the track.
        key: usize,
        /// The time given, seconds.
        time: f32,
        /// The previous value, which this one must exceed.
        previous: f32,
    },
    /// Number of values does not match number of keys × elements per key.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) has {found} values, expected {expected} ({keys} keys)"
    )]
    ValueCountMismatch {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// The channel the track drives.
        channel: Channel,
        /// Joint (or first morph weight) the track drives.
        target: u32,
        /// Number of keys.
        keys: usize,
        /// The length required.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// A key value (or tangent) is NaN or infinite, or a rotation key is the zero quaternion.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) key {key} has a non-finite or degenerate value"
    )]
    BadValue {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// The channel the track drives.
        channel: Channel,
        /// Joint (or first morph weight) the track drives.
        target: u32,
        /// Key index in the track.
        key: usize,
    },
    /// Two tracks drive the same channel of the same joint (or overlapping morph weights).
    #[error(
        "clip {clip:?}: track {track} drives {channel} of target {target}, already driven by track {previous}"
    )]
    DuplicateTrack {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// The previous value, which this one must exceed.
        previous: usize,
        /// The channel the track drives.
        channel: Channel,
        /// Joint (or first morph weight) the track drives.
        target: u32,
    },
    /// A morph track of width 0.
    #[error("clip {clip:?}: morph track {track} has width 0")]
    ZeroWidth {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
    },
    /// A joint index that cannot be stored (`u16::MAX` is reserved).
    #[error("clip {clip:?}: track {track} targets joint {joint}; joints are limited to 0..65535")]
    JointIndexTooLarge {
        /// Name of the clip.
        clip: String,
        /// Track index in the clip.
        track: usize,
        /// Joint index.
        joint: usize,
    },
    /// An event time that is NaN, infinite or outside `[0, duration]`.
    #[error(
        "clip {clip:?}: event {event} ({name:?}) at time {time} is outside [0, {duration}] or not finite"
    )]
    BadEventTime {
        /// Name of the clip.
        clip: String,
        /// Event index in the clip.
        event: usize,
        /// Joint name.
        name: String,
        /// The time given, seconds.
        time: f32,
        /// The duration given, seconds.
        duration: f32,
    },
    /// A duration that is negative or not finite.
    #[error("clip {clip:?}: duration {duration} is negative or not finite")]
    BadDuration {
        /// Name of the clip.
        clip: String,
        /// The duration given, seconds.
        duration: f32,
    },

    // ---- sampling / blending / poses ----
    /// A clip animates a joint the skeleton does not have.
    #[error("clip {clip:?} animates joint {joint}, but the skeleton has {count} joints")]
    ClipJointOutOfRange {
        /// Name of the clip.
        clip: String,
        /// Joint index.
        joint: usize,
        /// How many there are.
        count: usize,
    },
    /// A clip animates morph weights beyond the pose's morph weight count.
    #[error("clip {clip:?} animates morph weights up to {end}, but the pose has {count}")]
    ClipMorphOutOfRange {
        /// Name of the clip.
        clip: String,
        /// One past the last index used.
        end: usize,
        /// How many there are.
        count: usize,
    },
    /// A pose, mask or output buffer has the wrong length.
    #[error("{what}: length {found}, expected {expected}")]
    SizeMismatch {
        /// Which array.
        what: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// A blend layer has the wrong joint or morph count.
    #[error("blend layer {layer}: {what} has length {found}, expected {expected}")]
    LayerSize {
        /// Layer index.
        layer: usize,
        /// Which array.
        what: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// A blend layer weight or mask entry is negative or not finite.
    #[error("blend layer {layer}: weight or mask entry {index} is negative or not finite")]
    BadWeight {
        /// Layer index.
        layer: usize,
        /// Index of the offending element.
        index: usize,
    },
    /// Sampling time is not finite.
    #[error("sampling time {time} is not finite")]
    BadSampleTime {
        /// The time given, seconds.
        time: f32,
    },
    /// A root transform given to local-to-model is not finite.
    #[error("root transform is not finite")]
    NonFiniteRoot,
}
