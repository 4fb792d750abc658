//! Between Bevy and Sinew's components: the clock and placements going in (Prepare), joint
//! `Transform`s, mesh assets, bounds and root motion coming out (Output). Copies only; every
//! computation is Sinew's (its systems) or Bevy's (transform propagation).

use bevy_asset::{Assets, RenderAssetUsages};
use bevy_ecs::change_detection::ContiguousMut;
use bevy_ecs::prelude::*;
use bevy_mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use bevy_time::Time;
use bevy_transform::components::{GlobalTransform, Transform};
use sinew_ecs::{
    Aabb, CharacterPose, CharacterTransform, DeformedMesh, FrameState, MeshAsset, RootMotionDelta,
    SinewClock, Topology,
};

use crate::character::{SinewGlobalJoint, SinewJoint};

/// Bounds of a deformed mesh's current positions, in the mesh entity's space (the model space
/// of its character: the mesh entity is a child of the character at identity). In
/// deformed-mesh mode they are the bounds of the positions written into the `Mesh` asset this
/// frame (Sinew's Bounds set over its deformed stream, never the bind pose once the character
/// has been evaluated); frames in which the character is not evaluated keep the last ones.
/// Before its first evaluation it holds the mesh's rest bounds.
///
/// Bevy culls with `bevy_camera::primitives::Aabb` (on the render stack, so not a dependency
/// here). The plugin also writes these bounds into the `Mesh` asset's `final_aabb` with the
/// positions, which `bevy_camera`'s `MeshAabb::compute_aabb` returns as they are (instead of
/// walking the positions again) when it refreshes an entity's `Aabb` after the asset changed.
/// Where the `Aabb` is not refreshed automatically (older Bevy, or `NoAutoAabb`), copy these
/// into it after [`crate::SinewBevySet::Output`] and before visibility is checked:
///
/// ```ignore
/// fn copy_bounds(mut q: Query<(&SinewBounds, &mut Aabb), Changed<SinewBounds>>) {
///     for (b, mut aabb) in &mut q {
///         let (center, half_extents) = b.center_half_extents();
///         *aabb = Aabb { center, half_extents };
///     }
/// }
/// app.add_systems(PostUpdate, copy_bounds
///     .after(SinewBevySet::Output)
///     .before(VisibilitySystems::CheckVisibility));
/// ```
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct SinewBounds(pub Aabb);

impl SinewBounds {
    /// Centre and half extents, the fields of Bevy's `Aabb` (`bevy_camera::primitives`). An
    /// empty box (a mesh without positions) gives zero extents at the origin.
    pub fn center_half_extents(&self) -> (glam::Vec3A, glam::Vec3A) {
        let Aabb { min, max } = self.0;
        if !(min.cmple(max).all()) {
            return (glam::Vec3A::ZERO, glam::Vec3A::ZERO);
        }
        (
            glam::Vec3A::from((min + max) * 0.5),
            glam::Vec3A::from((max - min) * 0.5),
        )
    }
}

/// A Bevy mesh of Sinew's mesh at rest: positions, normals (when it has them) and indices, kept
/// in the main world too so Output can rewrite them.
pub(crate) fn mesh_from_asset(m: &MeshAsset) -> Mesh {
    let topology = match m.topology {
        Topology::Triangles | Topology::Other(4) => PrimitiveTopology::TriangleList,
        Topology::Other(0) => PrimitiveTopology::PointList,
        Topology::Other(1) => PrimitiveTopology::LineList,
        Topology::Other(3) => PrimitiveTopology::LineStrip,
        Topology::Other(5) => PrimitiveTopology::TriangleStrip,
        Topology::Other(mode) => {
            tracing::warn!(
                mesh = m.name,
                mode,
                "glTF primitive mode has no Bevy topology; drawn as points"
            );
            PrimitiveTopology::PointList
        }
    };
    let mut mesh = Mesh::new(topology, RenderAssetUsages::default());
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_POSITION,
        m.positions.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
    );
    if let Some(n) = &m.normals {
        mesh.insert_attribute(
            Mesh::ATTRIBUTE_NORMAL,
            n.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
        );
    }
    if !m.indices.is_empty() {
        mesh.insert_indices(Indices::U32(m.indices.clone()));
    }
    mesh.final_aabb = mesh_aabb(m.rest_bounds);
    mesh
}

/// Prepare: Bevy's frame time becomes Sinew's step.
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn feed_clock(time: Res<Time>, mut clock: ResMut<SinewClock>) {
    let _span = tracing::trace_span!("sinew_bevy::feed_clock").entered();
    clock.dt = time.delta_secs();
}

/// Prepare: a character's `Transform` (moved by you since last frame) becomes its Sinew
/// placement, which attachments and root motion use.
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn placements_in(
    mut q: Query<(&Transform, &mut CharacterTransform), Changed<Transform>>,
) {
    let _span = tracing::trace_span!("sinew_bevy::placements_in").entered();
    for (t, mut p) in &mut q {
        p.0 = t.compute_affine();
    }
}

/// Output: root motion that Advance applied to a placement ([`RootMotionDelta::apply`]) moves
/// the entity's `Transform`.
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn root_motion_out(
    mut q: Query<(
        &RootMotionDelta,
        &CharacterTransform,
        &FrameState,
        &mut Transform,
    )>,
) {
    let _span = tracing::trace_span!("sinew_bevy::root_motion_out").entered();
    for (rm, p, fs, mut t) in &mut q {
        if rm.apply && fs.evaluate {
            *t = Transform::from_matrix(glam::Mat4::from(p.0));
        }
    }
}

/// After transform propagation: each [`JointSource::SpawnGlobal`](crate::JointSource) joint's
/// `GlobalTransform` is its character's (just propagated) `GlobalTransform` × the joint's
/// model-space matrix from Sinew's pose. Written every frame (a character not evaluated this
/// frame may still have moved), walking the joints' table slices as [`write_joints`] does:
/// one character lookup per run of its joints.
#[inline(never)]
pub(crate) fn write_global_joints(
    mut joints: Query<(&SinewJoint, &mut GlobalTransform), With<SinewGlobalJoint>>,
    characters: Query<(&sinew_ecs::ModelPose, &GlobalTransform), Without<SinewGlobalJoint>>,
) {
    let _span = tracing::trace_span!("sinew_bevy::write_global_joints").entered();
    let global = |model: &sinew_ecs::ModelPose, place: &GlobalTransform, j: &SinewJoint| {
        let m = model.0.get(usize::from(j.index))?;
        Some(GlobalTransform::from(place.affine() * *m))
    };
    let Ok(slices) = joints.contiguous_par_iter_mut() else {
        // Table components are always dense; kept for the day one of them is not.
        joints.par_iter_mut().for_each(|(j, mut g)| {
            if let Ok((model, place)) = characters.get(j.character)
                && let Some(v) = global(model, place, j)
            {
                *g = v;
            }
        });
        return;
    };
    slices.for_each(|(owners, mut globals)| {
        let values: &mut [GlobalTransform] = &mut globals;
        for (run, character) in character_runs(owners) {
            if let Ok((model, place)) = characters.get(character) {
                for (g, j) in values[run.clone()].iter_mut().zip(&owners[run]) {
                    if let Some(v) = global(model, place, j) {
                        *g = v;
                    }
                }
            }
        }
    });
}

/// The runs of consecutive joints of one character in a table slice, with that character.
fn character_runs(
    owners: &[SinewJoint],
) -> impl Iterator<Item = (std::ops::Range<usize>, Entity)> + '_ {
    let n = owners.len();
    let mut start = 0;
    std::iter::from_fn(move || {
        let character = owners.get(start)?.character;
        let end = owners[start..]
            .iter()
            .position(|j| j.character != character)
            .map_or(n, |k| start + k);
        let run = start..end;
        start = end;
        Some((run, character))
    })
}

/// Output: each joint entity's `Transform` is its joint's local transform in its character's
/// blended pose; characters not evaluated this frame are skipped (their joints are neither
/// written nor marked changed, so propagation stays quiet).
///
/// Written character by character: the joints are walked as the contiguous table slices they
/// are stored in (a character's joints are spawned together, so they lie in runs: about 6
/// joints long for the Fox, whose joints are split over two tables, with and without
/// `Children`), and each run of one character's joints looks its pose up once, copies it into
/// the run's `Transform`s and marks only them changed; parallel over the slices. No per-joint
/// entity lookup and no unsafe: each joint entity is written by the one character its
/// [`SinewJoint`] names. (1,000 Foxes, one thread: 1.37 M instructions a frame, against 2.50 M
/// for a lookup per joint; callgrind, `examples/frame_cost.rs`.)
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn write_joints(
    mut joints: Query<(&SinewJoint, &mut Transform)>,
    characters: Query<(&CharacterPose, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew_bevy::write_joints").entered();
    let Ok(slices) = joints.contiguous_par_iter_mut() else {
        // Table components are always dense; kept for the day one of them is not.
        joints.par_iter_mut().for_each(|(j, mut t)| {
            if let Ok((pose, fs)) = characters.get(j.character)
                && fs.evaluate
                && let Some(v) = joint_transform(&pose.0, j.index)
            {
                *t = v;
            }
        });
        return;
    };
    slices.for_each(|(owners, transforms)| {
        // Change ticks are set run by run, for the runs written.
        let (values, mut ticks) = ContiguousMut::bypass_change_detection_split(transforms);
        for (run, character) in character_runs(owners) {
            if let Ok((pose, fs)) = characters.get(character)
                && fs.evaluate
            {
                copy_run(&pose.0, &owners[run.clone()], &mut values[run.clone()]);
                ticks
                    .reborrow()
                    .slice(run.start as u32..run.end as u32)
                    .mark_all_as_changed();
            }
        }
    });
}

/// One run of a character's joints: each `Transform` from its joint's slot of `pose` (a
/// stale [`SinewJoint`] past the pose's end is left as it is).
#[inline]
fn copy_run(pose: &sinew_anim::LocalPose, owners: &[SinewJoint], out: &mut [Transform]) {
    let len = pose
        .translations
        .len()
        .min(pose.rotations.len())
        .min(pose.scales.len());
    let (tr, ro, sc) = (
        &pose.translations[..len],
        &pose.rotations[..len],
        &pose.scales[..len],
    );
    for (t, j) in out.iter_mut().zip(owners) {
        let i = usize::from(j.index);
        if i < len {
            *t = Transform {
                translation: tr[i],
                rotation: ro[i],
                scale: sc[i],
            };
        }
    }
}

/// Joint `index`'s local transform in `pose` (`None` past its end: a stale [`SinewJoint`]).
#[inline]
fn joint_transform(pose: &sinew_anim::LocalPose, index: u16) -> Option<Transform> {
    let i = usize::from(index);
    Some(Transform {
        translation: *pose.translations.get(i)?,
        rotation: *pose.rotations.get(i)?,
        scale: *pose.scales.get(i)?,
    })
}

/// Output: each mesh Sinew rewrote this frame is copied into its Bevy mesh asset (positions,
/// and normals where both have them), and its bounds into [`SinewBounds`].
// Out of line, so profilers see the system by name.
#[inline(never)]
pub(crate) fn write_meshes(
    mut q: Query<(&DeformedMesh, &Mesh3d, &mut SinewBounds)>,
    meshes: Option<ResMut<Assets<Mesh>>>,
) {
    let _span = tracing::trace_span!("sinew_bevy::write_meshes").entered();
    // (Without `Assets<Mesh>` no deformed-mesh character is built: see `build_characters`.)
    let Some(mut meshes) = meshes else { return };
    for (d, handle, mut bounds) in &mut q {
        if !d.updated {
            continue;
        }
        let Some(mut mesh) = meshes.get_mut(&handle.0) else {
            continue;
        };
        if let Some(b) = d.bounds {
            bounds.0 = b;
            // What bevy_camera builds the entity's culling `Aabb` from when the asset changes
            // (instead of walking the positions again).
            mesh.final_aabb = mesh_aabb(b);
        }
        if let Some(VertexAttributeValues::Float32x3(p)) =
            mesh.attribute_mut(Mesh::ATTRIBUTE_POSITION)
        {
            copy_vec3s(&d.streams.positions, p);
        }
        if !d.streams.normals.is_empty()
            && let Some(VertexAttributeValues::Float32x3(n)) =
                mesh.attribute_mut(Mesh::ATTRIBUTE_NORMAL)
        {
            copy_vec3s(&d.streams.normals, n);
        }
    }
}

/// Sinew's bounds as Bevy's mesh bounds (`None` for an empty box: no positions).
pub(crate) fn mesh_aabb(b: Aabb) -> Option<bevy_shape::Aabb3d> {
    b.min.cmple(b.max).all().then(|| bevy_shape::Aabb3d {
        min: b.min.into(),
        max: b.max.into(),
    })
}

/// Copies `src` into `dst` (same length by construction: both are the mesh's vertex count).
/// A plain loop, about 3 instructions a point; a `memcpy` (`rep movsb` at this size) is no
/// faster for a copy this size that is bound by memory bandwidth, and counts one instruction
/// a byte under callgrind, which the plugin's overhead is measured with.
fn copy_vec3s(src: &[glam::Vec3], dst: &mut [[f32; 3]]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = s.to_array();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec3, Vec3A};

    #[test]
    fn bounds_as_centre_and_half_extents() {
        let b = SinewBounds(Aabb {
            min: Vec3::new(-1.0, 2.0, -4.0),
            max: Vec3::new(3.0, 2.0, 0.0),
        });
        assert_eq!(
            b.center_half_extents(),
            (Vec3A::new(1.0, 2.0, -2.0), Vec3A::new(2.0, 0.0, 2.0))
        );
        assert_eq!(
            SinewBounds(Aabb::EMPTY).center_half_extents(),
            (Vec3A::ZERO, Vec3A::ZERO)
        );
        assert_eq!(mesh_aabb(Aabb::EMPTY), None);
        let m = mesh_aabb(b.0).unwrap();
        assert_eq!((m.min, m.max), (Vec3A::from(b.0.min), Vec3A::from(b.0.max)));
    }

    #[test]
    fn vec3s_copied_in_order() {
        let src = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(-4.0, 5.5, 6.0)];
        let mut dst = [[0.0; 3]; 2];
        copy_vec3s(&src, &mut dst);
        assert_eq!(dst, [[1.0, 2.0, 3.0], [-4.0, 5.5, 6.0]]);
    }
}
