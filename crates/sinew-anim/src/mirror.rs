//! Mirroring: a clip reflected across a plane, left and right swapped.
//!
//! A [`MirrorMap`] pairs every joint with its counterpart (by name pattern: `Left`↔`Right`,
//! `_L`↔`_R`, …; unpaired joints map to themselves). [`mirror_clip`] then plays each joint's
//! counterpart's motion reflected across the plane through the model origin with the given
//! normal: it is [`Retargeter`] from the skeleton onto itself with the map swapped and
//! [`Retargeter::reflection`] on, so model-space rest deltas are mirrored (`M R M`, `M t`)
//! whatever the joints' local axis conventions, provided the rest pose is symmetric.

use glam::Vec3;

use crate::clip::Clip;
use crate::retarget::{BoneMap, RetargetError, Retargeter};
use crate::skeleton::Skeleton;

/// Name patterns tried by [`MirrorMap::by_pattern`] when none are given, as (left, right).
pub const DEFAULT_PATTERNS: &[(&str, &str)] = &[
    ("Left", "Right"),
    ("left", "right"),
    ("LEFT", "RIGHT"),
    ("_L", "_R"),
    ("_l", "_r"),
    (".L", ".R"),
    (".l", ".r"),
    ("L_", "R_"),
    ("l_", "r_"),
];

/// Each joint's mirror counterpart.
#[derive(Debug, Clone, PartialEq)]
pub struct MirrorMap {
    /// `counterpart[i]` is the joint that plays `i`'s mirrored role (`i` itself when unpaired).
    pub counterpart: Vec<usize>,
}

impl MirrorMap {
    /// Pairs joints whose names differ by one pattern replacement (each `(left, right)` is
    /// tried both ways, first occurrence only); joints without a counterpart map to
    /// themselves. `patterns` empty means [`DEFAULT_PATTERNS`].
    pub fn by_pattern(skeleton: &Skeleton, patterns: &[(&str, &str)]) -> Self {
        let patterns = if patterns.is_empty() {
            DEFAULT_PATTERNS
        } else {
            patterns
        };
        let counterpart = skeleton
            .names()
            .iter()
            .enumerate()
            .map(|(i, name)| {
                for &(l, r) in patterns {
                    for (from, to) in [(l, r), (r, l)] {
                        if name.contains(from)
                            && let Some(j) = skeleton.find(&name.replacen(from, to, 1))
                            && j != i
                        {
                            return j;
                        }
                    }
                }
                i
            })
            .collect();
        Self { counterpart }
    }

    /// Number of joints paired with another joint.
    pub fn paired(&self) -> usize {
        self.counterpart
            .iter()
            .enumerate()
            .filter(|&(i, &j)| i != j)
            .count()
    }
}

/// The clip mirrored across the plane through the model origin with normal `normal` (e.g.
/// `Vec3::X` for a character facing ±Z), left and right swapped by `map`.
///
/// # Errors
/// Those of [`Retargeter::retarget_clip`]; [`RetargetError::Empty`] for an empty skeleton.
pub fn mirror_clip(
    skeleton: &Skeleton,
    clip: &Clip,
    map: &MirrorMap,
    normal: Vec3,
    name: &str,
) -> Result<Clip, RetargetError> {
    // Target joint d plays source joint counterpart[d].
    let pairs = map
        .counterpart
        .iter()
        .enumerate()
        .map(|(d, &s)| (s, d))
        .collect();
    let mut r = Retargeter::new(skeleton, skeleton, &BoneMap { pairs })?
        .with_scale(1.0)
        .reflection(normal);
    r.retarget_clip(clip, name)
}
