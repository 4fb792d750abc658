//! Skeletons (joint hierarchy in topological order with a rest pose) and skins (a subset of a
//! skeleton's joints with inverse bind matrices).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::{Affine3A, Quat, Vec3};

use crate::error::AnimError;
use crate::pose::LocalPose;

/// Parent index stored for root joints.
pub const NO_PARENT: u16 = u16::MAX;

/// Most joints a skeleton may have (indices `0..=65534`; `u16::MAX` is [`NO_PARENT`]).
pub const MAX_JOINTS: usize = u16::MAX as usize;

/// A local transform as translation, rotation and scale (applied scale first, then rotation,
/// then translation: `T · R · S`, as glTF nodes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Translation in the parent's space, metres.
    pub translation: Vec3,
    /// Unit rotation quaternion.
    pub rotation: Quat,
    /// Per-axis scale.
    pub scale: Vec3,
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
        scale: Vec3::ONE,
    };

    /// A transform from its parts.
    pub fn new(translation: Vec3, rotation: Quat, scale: Vec3) -> Self {
        Self {
            translation,
            rotation,
            scale,
        }
    }

    /// A pure translation.
    pub fn from_translation(translation: Vec3) -> Self {
        Self {
            translation,
            ..Self::IDENTITY
        }
    }

    /// The affine matrix `T · R · S`.
    pub fn to_affine(&self) -> Affine3A {
        Affine3A::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// One joint as given to [`Skeleton::new`], in any order.
#[derive(Clone, Debug, PartialEq)]
pub struct JointDef {
    /// Joint name (need not be unique; [`Skeleton::find`] returns the first match).
    pub name: String,
    /// Index of the parent in the *input* list, `None` for a root.
    pub parent: Option<usize>,
    /// Rest (bind) pose local transform.
    pub rest: Transform,
}

impl JointDef {
    /// A joint definition.
    pub fn new(name: impl Into<String>, parent: Option<usize>, rest: Transform) -> Self {
        Self {
            name: name.into(),
            parent,
            rest,
        }
    }
}

/// How input joint indices map to the skeleton's topological order, kept so that importers can
/// translate their own indices (e.g. glTF node indices) into skeleton joints.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct JointRemap {
    /// `old_to_new[input_index] = skeleton_index`.
    pub old_to_new: Vec<u16>,
    /// `new_to_old[skeleton_index] = input_index`.
    pub new_to_old: Vec<u16>,
}

impl JointRemap {
    /// Whether the input was already in topological order (the remap is the identity).
    pub fn is_identity(&self) -> bool {
        self.new_to_old
            .iter()
            .enumerate()
            .all(|(i, &o)| i == o as usize)
    }
}

/// The one parents-first order of a forest given by parent links (`parents[j]` is joint `j`'s
/// parent, `None` for a root), as input indices: `order[k]` is the input joint placed k-th.
///
/// Rule (Kahn's algorithm with a min-heap): of the joints whose parent is already placed
/// (roots from the start), the one with the smallest input index comes next. So every parent
/// comes before its children, an input that is already topological keeps its order exactly,
/// siblings (and roots) keep their input order, and the result is deterministic: it is the
/// lexicographically smallest topological order. O(n log n); allocates (set-up code).
///
/// [`Skeleton::new`], glTF import (its node order) and `sinew weights` (its rig joints) all
/// order joints with this function.
///
/// # Errors
/// [`AnimError::ParentOutOfRange`] for a parent `≥ parents.len()` (the first such joint), and
/// [`AnimError::Cycle`] when some joints are their own ancestors, naming the smallest index on
/// the cycle that the smallest unplaced joint leads to. Both leave `name` empty (this function
/// sees no names; [`Skeleton::new`] fills it in).
pub fn topological_order(parents: &[Option<usize>]) -> Result<Vec<usize>, AnimError> {
    let n = parents.len();
    // Children of each joint in input order, as one list with per-joint starts.
    let mut start = vec![0usize; n + 1];
    for (joint, p) in parents.iter().enumerate() {
        if let Some(p) = *p {
            if p >= n {
                return Err(AnimError::ParentOutOfRange {
                    joint,
                    name: String::new(),
                    parent: p,
                    count: n,
                });
            }
            start[p + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut children = vec![0usize; start[n]];
    for (j, p) in parents.iter().enumerate() {
        if let Some(p) = *p {
            children[fill[p]] = j;
            fill[p] += 1;
        }
    }
    let mut ready: BinaryHeap<Reverse<usize>> = parents
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_none())
        .map(|(j, _)| Reverse(j))
        .collect();
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    while let Some(Reverse(j)) = ready.pop() {
        order.push(j);
        placed[j] = true;
        ready.extend(children[start[j]..start[j + 1]].iter().map(|&c| Reverse(c)));
    }
    if order.len() < n {
        // Every unplaced joint's parent is unplaced, so n parent steps from one land on a cycle.
        let mut j = placed.iter().position(|&p| !p).unwrap_or(0);
        for _ in 0..n {
            j = parents[j].unwrap_or(j);
        }
        let (mut smallest, mut k) = (j, parents[j].unwrap_or(j));
        while k != j {
            smallest = smallest.min(k);
            k = parents[k].unwrap_or(j);
        }
        return Err(AnimError::Cycle {
            joint: smallest,
            name: String::new(),
        });
    }
    Ok(order)
}

/// A joint hierarchy: names, parents (every parent index is smaller than its child's, so one
/// forward pass computes model transforms) and the rest pose. Immutable once built; share it
/// between instances behind an `Arc`.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    names: Vec<String>,
    parents: Vec<u16>,
    rest: LocalPose,
}

impl Skeleton {
    /// Builds a skeleton from joints in any order. Joints are reordered by [`topological_order`]
    /// (parents before children; an input that is already topological keeps its order, siblings
    /// keep their input order); the returned [`JointRemap`] says where each input joint went.
    ///
    /// Rest rotations that are not unit length are normalised (with a `tracing` warning).
    ///
    /// # Errors
    /// [`AnimError::TooManyJoints`] above 65535 joints, [`AnimError::ParentOutOfRange`],
    /// [`AnimError::Cycle`] (a joint that is its own ancestor, including its own parent; the
    /// smallest input index on the cycle is named),
    /// [`AnimError::BadRestTransform`] for non-finite values or a zero rotation.
    pub fn new(joints: Vec<JointDef>) -> Result<(Skeleton, JointRemap), AnimError> {
        let n = joints.len();
        if n > MAX_JOINTS {
            return Err(AnimError::TooManyJoints { count: n });
        }
        for (i, j) in joints.iter().enumerate() {
            if let Some(p) = j.parent
                && p >= n
            {
                return Err(AnimError::ParentOutOfRange {
                    joint: i,
                    name: j.name.clone(),
                    parent: p,
                    count: n,
                });
            }
            let r = &j.rest;
            if !(r.translation.is_finite() && r.rotation.is_finite() && r.scale.is_finite())
                || r.rotation.length_squared() < 1e-12
            {
                return Err(AnimError::BadRestTransform {
                    joint: i,
                    name: j.name.clone(),
                });
            }
        }
        let parents: Vec<Option<usize>> = joints.iter().map(|j| j.parent).collect();
        let order = topological_order(&parents).map_err(|e| match e {
            AnimError::Cycle { joint, .. } => AnimError::Cycle {
                joint,
                name: joints[joint].name.clone(),
            },
            e => e,
        })?;
        let mut old_to_new = vec![0u16; n];
        for (new, &old) in order.iter().enumerate() {
            old_to_new[old] = new as u16;
        }
        let mut names = Vec::with_capacity(n);
        let mut parents = Vec::with_capacity(n);
        let mut rest = LocalPose::identity(n, 0);
        for (new, &old) in order.iter().enumerate() {
            let j = &joints[old];
            names.push(j.name.clone());
            parents.push(j.parent.map_or(NO_PARENT, |p| old_to_new[p]));
            let mut r = j.rest.rotation;
            let len = r.length();
            if (len - 1.0).abs() > 1e-4 {
                tracing::warn!(joint = new, name = %j.name, length = len, "rest rotation not unit length; normalised");
            }
            r /= len;
            rest.translations[new] = j.rest.translation;
            rest.rotations[new] = r;
            rest.scales[new] = j.rest.scale;
        }
        let new_to_old = order.iter().map(|&o| o as u16).collect();
        Ok((
            Skeleton {
                names,
                parents,
                rest,
            },
            JointRemap {
                old_to_new,
                new_to_old,
            },
        ))
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.parents.len()
    }

    /// Whether the skeleton has no joints.
    pub fn is_empty(&self) -> bool {
        self.parents.is_empty()
    }

    /// Joint names, in skeleton order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Parent of every joint ([`NO_PARENT`] for roots); `parents()[i] < i` for every non-root.
    pub fn parents(&self) -> &[u16] {
        &self.parents
    }

    /// Parent of joint `i`, `None` for a root (or an index out of range).
    pub fn parent(&self, i: usize) -> Option<usize> {
        match self.parents.get(i) {
            Some(&p) if p != NO_PARENT => Some(p as usize),
            _ => None,
        }
    }

    /// The first joint with this name.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The rest (bind) pose as a local pose without morph weights.
    pub fn rest(&self) -> &LocalPose {
        &self.rest
    }

    /// Rest transform of joint `i`.
    pub fn rest_transform(&self, i: usize) -> Option<Transform> {
        self.rest.transform(i)
    }

    /// Model-space rest matrices (allocates; for set-up code, not per frame).
    pub fn rest_model(&self) -> Vec<Affine3A> {
        let mut out = vec![Affine3A::IDENTITY; self.len()];
        // Sizes match by construction.
        let _ = crate::model::local_to_model(self, &self.rest, None, &mut out);
        out
    }
}

/// A skin: the skeleton joints a mesh is bound to, in the order the mesh's joint indices use,
/// and one inverse bind matrix per skin joint. Several skins may share one skeleton and joints.
///
/// The fields are private: [`Skin::new`] and [`Skin::from_rest`] are the only ways to make
/// one, and they validate (joints in the skeleton, finite matrices, one per joint).
#[derive(Clone, Debug, PartialEq)]
pub struct Skin {
    /// Skeleton joint of each skin joint.
    joints: Vec<u16>,
    /// Inverse bind matrix of each skin joint (same length as `joints`).
    inverse_bind: Vec<Affine3A>,
}

impl Skin {
    /// A validated skin. Missing inverse bind matrices (fewer than joints, e.g. none at all as
    /// glTF allows) are identity; a `tracing` warning is emitted when some but not all are given.
    ///
    /// # Errors
    /// [`AnimError::SkinJointOutOfRange`], [`AnimError::InverseBindCount`] (more matrices than
    /// joints), [`AnimError::NonFiniteInverseBind`].
    pub fn new(
        skeleton: &Skeleton,
        joints: Vec<u16>,
        mut inverse_bind: Vec<Affine3A>,
    ) -> Result<Skin, AnimError> {
        for (index, &j) in joints.iter().enumerate() {
            if j as usize >= skeleton.len() {
                return Err(AnimError::SkinJointOutOfRange {
                    index,
                    joint: j as usize,
                    count: skeleton.len(),
                });
            }
        }
        if inverse_bind.len() > joints.len() {
            return Err(AnimError::InverseBindCount {
                joints: joints.len(),
                matrices: inverse_bind.len(),
            });
        }
        for (index, m) in inverse_bind.iter().enumerate() {
            if !m.is_finite() {
                return Err(AnimError::NonFiniteInverseBind { index });
            }
        }
        if !inverse_bind.is_empty() && inverse_bind.len() < joints.len() {
            tracing::warn!(
                joints = joints.len(),
                matrices = inverse_bind.len(),
                "skin has fewer inverse bind matrices than joints; the missing ones are identity"
            );
        }
        inverse_bind.resize(joints.len(), Affine3A::IDENTITY);
        Ok(Skin {
            joints,
            inverse_bind,
        })
    }

    /// A skin over `joints` bound at the skeleton's rest pose: each inverse bind matrix is the
    /// inverse of the joint's rest model matrix.
    ///
    /// # Errors
    /// [`AnimError::SkinJointOutOfRange`].
    pub fn from_rest(skeleton: &Skeleton, joints: Vec<u16>) -> Result<Skin, AnimError> {
        let model = skeleton.rest_model();
        let mut inv = Vec::with_capacity(joints.len());
        for (index, &j) in joints.iter().enumerate() {
            let m = model
                .get(j as usize)
                .ok_or(AnimError::SkinJointOutOfRange {
                    index,
                    joint: j as usize,
                    count: skeleton.len(),
                })?;
            inv.push(m.inverse());
        }
        Skin::new(skeleton, joints, inv)
    }

    /// Skeleton joint of each skin joint (each below the skeleton's length).
    pub fn joints(&self) -> &[u16] {
        &self.joints
    }

    /// Inverse bind matrix of each skin joint: finite, exactly one per joint.
    pub fn inverse_binds(&self) -> &[Affine3A] {
        &self.inverse_bind
    }

    /// Number of skin joints (the palette length).
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the skin has no joints.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }
}
