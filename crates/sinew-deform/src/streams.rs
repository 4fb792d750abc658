//! The one vertex-stream view every deformer takes and writes: structure-of-arrays positions
//! and optional normals and tangents, borrowed. Skinning, morph targets, lattices and the
//! deformer chain of `sinew-character` all use these two types (their `*Input` / `*Output`
//! names are aliases), so a stage's output feeds the next stage's input as it is.

use glam::{Vec3, Vec4};

/// Read-only vertex streams: one entry per vertex in each present stream.
#[derive(Clone, Copy, Debug)]
pub struct VertexStreams<'a> {
    /// Positions.
    pub positions: &'a [Vec3],
    /// Unit normals, when the mesh has them.
    pub normals: Option<&'a [Vec3]>,
    /// Tangents: xyz direction, w handedness, when the mesh has them.
    pub tangents: Option<&'a [Vec4]>,
}

/// Vertex streams a deformer writes: the same lengths and the same optional streams as its
/// input (each deformer's docs say what it requires).
#[derive(Debug)]
pub struct VertexStreamsMut<'a> {
    /// Positions.
    pub positions: &'a mut [Vec3],
    /// Normals, when the input has them.
    pub normals: Option<&'a mut [Vec3]>,
    /// Tangents, when the input has them.
    pub tangents: Option<&'a mut [Vec4]>,
}

impl VertexStreams<'_> {
    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

impl VertexStreamsMut<'_> {
    /// A shorter-lived mutable view of the same streams (to pass to a deformer and keep this
    /// one).
    pub fn reborrow(&mut self) -> VertexStreamsMut<'_> {
        VertexStreamsMut {
            positions: self.positions,
            normals: self.normals.as_deref_mut(),
            tangents: self.tangents.as_deref_mut(),
        }
    }
}
