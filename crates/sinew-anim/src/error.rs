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
    TooManyJoints { count: usize },
    /// A joint names a parent index that does not exist.
    #[error(
        "skeleton joint {joint} ({name:?}) has parent {parent}, but there are only {count} joints"
    )]
    ParentOutOfRange {
        joint: usize,
        name: String,
        parent: usize,
        count: usize,
    },
    /// The parent links contain a cycle (a joint is its own ancestor).
    #[error("skeleton joint {joint} ({name:?}) is its own ancestor (cycle in the hierarchy)")]
    Cycle { joint: usize, name: String },
    /// A rest transform has a NaN/infinite component or a zero rotation.
    #[error("skeleton joint {joint} ({name:?}) has a non-finite or degenerate rest transform")]
    BadRestTransform { joint: usize, name: String },

    // ---- skin ----
    /// A skin lists a joint index outside the skeleton.
    #[error(
        "skin joint {index} refers to skeleton joint {joint}, but the skeleton has {count} joints"
    )]
    SkinJointOutOfRange {
        index: usize,
        joint: usize,
        count: usize,
    },
    /// More inverse bind matrices than skin joints.
    #[error("skin has {joints} joints but {matrices} inverse bind matrices")]
    InverseBindCount { joints: usize, matrices: usize },
    /// An inverse bind matrix has a non-finite entry.
    #[error("skin inverse bind matrix {index} is not finite")]
    NonFiniteInverseBind { index: usize },

    // ---- clip ----
    /// A track without keys.
    #[error("clip {clip:?}: track {track} ({channel} of target {target}) has no keys")]
    NoKeys {
        clip: String,
        track: usize,
        channel: Channel,
        target: u32,
    },
    /// A key time is NaN or infinite.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) key {key} has a non-finite time"
    )]
    NonFiniteTime {
        clip: String,
        track: usize,
        channel: Channel,
        target: u32,
        key: usize,
    },
    /// Key times must be strictly increasing.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) key {key} time {time} is not after the previous key's {previous}"
    )]
    TimesNotIncreasing {
        clip: String,
        track: usize,
        channel: Channel,
        target: u32,
        key: usize,
        time: f32,
        previous: f32,
    },
    /// Number of values does not match number of keys × elements per key.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) has {found} values, expected {expected} ({keys} keys)"
    )]
    ValueCountMismatch {
        clip: String,
        track: usize,
        channel: Channel,
        target: u32,
        keys: usize,
        expected: usize,
        found: usize,
    },
    /// A key value (or tangent) is NaN or infinite, or a rotation key is the zero quaternion.
    #[error(
        "clip {clip:?}: track {track} ({channel} of target {target}) key {key} has a non-finite or degenerate value"
    )]
    BadValue {
        clip: String,
        track: usize,
        channel: Channel,
        target: u32,
        key: usize,
    },
    /// Two tracks drive the same channel of the same joint (or overlapping morph weights).
    #[error(
        "clip {clip:?}: track {track} drives {channel} of target {target}, already driven by track {previous}"
    )]
    DuplicateTrack {
        clip: String,
        track: usize,
        previous: usize,
        channel: Channel,
        target: u32,
    },
    /// A morph track of width 0.
    #[error("clip {clip:?}: morph track {track} has width 0")]
    ZeroWidth { clip: String, track: usize },
    /// A joint index that cannot be stored (`u16::MAX` is reserved).
    #[error("clip {clip:?}: track {track} targets joint {joint}; joints are limited to 0..65535")]
    JointIndexTooLarge {
        clip: String,
        track: usize,
        joint: usize,
    },
    /// An event time that is NaN, infinite or outside `[0, duration]`.
    #[error(
        "clip {clip:?}: event {event} ({name:?}) at time {time} is outside [0, {duration}] or not finite"
    )]
    BadEventTime {
        clip: String,
        event: usize,
        name: String,
        time: f32,
        duration: f32,
    },
    /// A duration that is negative or not finite.
    #[error("clip {clip:?}: duration {duration} is negative or not finite")]
    BadDuration { clip: String, duration: f32 },

    // ---- sampling / blending / poses ----
    /// A clip animates a joint the skeleton does not have.
    #[error("clip {clip:?} animates joint {joint}, but the skeleton has {count} joints")]
    ClipJointOutOfRange {
        clip: String,
        joint: usize,
        count: usize,
    },
    /// A clip animates morph weights beyond the pose's morph weight count.
    #[error("clip {clip:?} animates morph weights up to {end}, but the pose has {count}")]
    ClipMorphOutOfRange {
        clip: String,
        end: usize,
        count: usize,
    },
    /// A pose, mask or output buffer has the wrong length.
    #[error("{what}: length {found}, expected {expected}")]
    SizeMismatch {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    /// A blend layer has the wrong joint or morph count.
    #[error("blend layer {layer}: {what} has length {found}, expected {expected}")]
    LayerSize {
        layer: usize,
        what: &'static str,
        expected: usize,
        found: usize,
    },
    /// A blend layer weight or mask entry is negative or not finite.
    #[error("blend layer {layer}: weight or mask entry {index} is negative or not finite")]
    BadWeight { layer: usize, index: usize },
    /// Sampling time is not finite.
    #[error("sampling time {time} is not finite")]
    BadSampleTime { time: f32 },
    /// A root transform given to local-to-model is not finite.
    #[error("root transform is not finite")]
    NonFiniteRoot,
}
