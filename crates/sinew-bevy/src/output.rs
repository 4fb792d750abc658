//! Between Bevy and Sinew's components: the clock and placements going in (Prepare), joint
//! `Transform`s, mesh assets, bounds and root motion coming out (Output). Copies only; every
//! computation is Sinew's (its systems) or Bevy's (transform propagation).

use bevy_asset::{Assets, RenderAssetUsages};
use bevy_ecs::prelude::*;
use bevy_mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use bevy_time::Time;
use bevy_transform::components::Transform;
use sinew_ecs::{
    Aabb, CharacterPose, CharacterTransform, DeformedMesh, FrameState, MeshAsset, RootMotionDelta,
    SinewClock, Topology,
};

use crate::character::SinewJoint;

/// Bounds of a deformed mesh's current positions (model space of its character), updated with
/// the mesh. (Bevy's `Aabb` lives in `bevy_camera`, which sits on the render stack; copy these
/// into it where you have it.)
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct SinewBounds(pub Aabb);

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
    mesh
}

/// Prepare: Bevy's frame time becomes Sinew's step.
pub(crate) fn feed_clock(time: Res<Time>, mut clock: ResMut<SinewClock>) {
    let _span = tracing::trace_span!("sinew_bevy::feed_clock").entered();
    clock.dt = time.delta_secs();
}

/// Prepare: a character's `Transform` (moved by you since last frame) becomes its Sinew
/// placement, which attachments and root motion use.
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

/// Output: each joint entity's `Transform` is its joint's local transform in the character's
/// blended pose (skipped when the character was not evaluated this frame, so change detection
/// stays quiet). Parallel over joints; each reads its character's pose.
pub(crate) fn write_joints(
    mut joints: Query<(&SinewJoint, &mut Transform)>,
    characters: Query<(&CharacterPose, &FrameState)>,
) {
    let _span = tracing::trace_span!("sinew_bevy::write_joints").entered();
    joints.par_iter_mut().for_each(|(j, mut t)| {
        let Ok((pose, fs)) = characters.get(j.character) else {
            return;
        };
        let i = usize::from(j.index);
        if !fs.evaluate || i >= pose.0.translations.len() {
            return;
        }
        *t = Transform {
            translation: pose.0.translations[i],
            rotation: pose.0.rotations[i],
            scale: pose.0.scales[i],
        };
    });
}

/// Output: each mesh Sinew rewrote this frame is copied into its Bevy mesh asset (positions,
/// and normals where both have them), and its bounds into [`SinewBounds`].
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
        if let Some(b) = d.bounds {
            bounds.0 = b;
        }
        let Some(mut mesh) = meshes.get_mut(&handle.0) else {
            continue;
        };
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

/// Copies `src` into `dst` (same length by construction: both are the mesh's vertex count).
fn copy_vec3s(src: &[glam::Vec3], dst: &mut [[f32; 3]]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = s.to_array();
    }
}
