//! Local poses: per-joint translation, rotation and scale in structure-of-arrays layout, plus
//! morph-target weights.

use glam::{Quat, Vec3};

use crate::skeleton::{Skeleton, Transform};

/// A pose in joint-local space, structure of arrays: `translations[i]`, `rotations[i]`,
/// `scales[i]` are joint `i`'s local transform (`T · R · S`); `morph_weights` are the weights
/// of the morph targets the clip drives (indexed as the clip's morph tracks say).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LocalPose {
    /// Local translations.
    pub translations: Vec<Vec3>,
    /// Local rotations (unit quaternions).
    pub rotations: Vec<Quat>,
    /// Local scales.
    pub scales: Vec<Vec3>,
    /// Morph-target weights.
    pub morph_weights: Vec<f32>,
}

impl LocalPose {
    /// A pose of `joints` identity transforms and `morphs` zero weights.
    pub fn identity(joints: usize, morphs: usize) -> Self {
        Self {
            translations: vec![Vec3::ZERO; joints],
            rotations: vec![Quat::IDENTITY; joints],
            scales: vec![Vec3::ONE; joints],
            morph_weights: vec![0.0; morphs],
        }
    }

    /// The skeleton's rest pose with `morphs` zero morph weights.
    pub fn rest(skeleton: &Skeleton, morphs: usize) -> Self {
        let r = skeleton.rest();
        Self {
            translations: r.translations.clone(),
            rotations: r.rotations.clone(),
            scales: r.scales.clone(),
            morph_weights: vec![0.0; morphs],
        }
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.translations.len()
    }

    /// Whether the pose has no joints.
    pub fn is_empty(&self) -> bool {
        self.translations.is_empty()
    }

    /// Whether the three joint arrays have the same length.
    pub fn is_consistent(&self) -> bool {
        self.rotations.len() == self.translations.len()
            && self.scales.len() == self.translations.len()
    }

    /// Joint `i`'s transform.
    pub fn transform(&self, i: usize) -> Option<Transform> {
        Some(Transform {
            translation: *self.translations.get(i)?,
            rotation: *self.rotations.get(i)?,
            scale: *self.scales.get(i)?,
        })
    }

    /// Sets joint `i`'s transform (ignored when out of range).
    pub fn set_transform(&mut self, i: usize, t: Transform) {
        if let (Some(a), Some(b), Some(c)) = (
            self.translations.get_mut(i),
            self.rotations.get_mut(i),
            self.scales.get_mut(i),
        ) {
            *a = t.translation;
            *b = t.rotation;
            *c = t.scale;
        }
    }

    /// Copies the joint arrays of `other` (same lengths; no allocation).
    pub fn copy_joints_from(&mut self, other: &LocalPose) {
        self.translations.copy_from_slice(&other.translations);
        self.rotations.copy_from_slice(&other.rotations);
        self.scales.copy_from_slice(&other.scales);
    }

    /// Bytes of heap memory this pose holds (capacity, not length).
    pub fn heap_bytes(&self) -> usize {
        self.translations.capacity() * size_of::<Vec3>()
            + self.rotations.capacity() * size_of::<Quat>()
            + self.scales.capacity() * size_of::<Vec3>()
            + self.morph_weights.capacity() * size_of::<f32>()
    }
}
