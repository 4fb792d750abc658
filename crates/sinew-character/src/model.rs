//! Shared, immutable character data: a skeleton, its skins, clips and meshes, loaded once and
//! shared by every instance behind an `Arc`.

use std::sync::Arc;

use glam::{Vec3, Vec4};
use sinew_anim::{Clip, Skeleton, Skin};
use sinew_deform::morph::MorphTargets;
use sinew_deform::skin::SkinBinding;

use crate::error::CharacterError;

/// An axis-aligned bounding box (model space of the character).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Aabb {
    /// The empty box (min = +inf, max = -inf); growing it by any point gives that point.
    pub const EMPTY: Self = Self {
        min: Vec3::INFINITY,
        max: Vec3::NEG_INFINITY,
    };

    /// The bounds of `points` ([`Aabb::EMPTY`] for none; NaN coordinates are ignored).
    ///
    /// Runs over the coordinates as one float array, 24 at a time (8 points) into 8-lane
    /// minima and maxima, so it vectorises instead of chaining one `min` per point; the lanes
    /// are folded per axis at the end. Minimum and maximum do not depend on order, so this is
    /// the per-point fold's result.
    pub fn from_points(points: &[Vec3]) -> Self {
        let flat: &[f32] = bytemuck::cast_slice(points);
        let mut lo = [[f32::INFINITY; 8]; 3];
        let mut hi = [[f32::NEG_INFINITY; 8]; 3];
        let chunks = flat.chunks_exact(24);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..3 {
                for i in 0..8 {
                    // `v < lo ? v : lo` is one `minps` with the NaN case keeping `lo`
                    // (`f32::min` needs extra work to say the same).
                    let v = c[8 * k + i];
                    lo[k][i] = if v < lo[k][i] { v } else { lo[k][i] };
                    hi[k][i] = if v > hi[k][i] { v } else { hi[k][i] };
                }
            }
        }
        let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for k in 0..3 {
            for i in 0..8 {
                // Float 8k + i of a 24-float chunk is axis (8k + i) mod 3.
                let axis = (8 * k + i) % 3;
                min[axis] = min[axis].min(lo[k][i]);
                max[axis] = max[axis].max(hi[k][i]);
            }
        }
        // The remainder starts on a point boundary (24 is a multiple of 3).
        for (i, &v) in rest.iter().enumerate() {
            min[i % 3] = min[i % 3].min(v);
            max[i % 3] = max[i % 3].max(v);
        }
        Self {
            min: Vec3::from(min),
            max: Vec3::from(max),
        }
    }

    /// Whether no point was added.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
}

/// How a mesh's indices (or, without indices, its vertices) form primitives (glTF's modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Topology {
    /// Triangle list (what renderers and the GPU backend draw).
    #[default]
    Triangles,
    /// Any other glTF primitive mode (points, lines, strips, fans), by its glTF number; deformed
    /// like any mesh, not drawn by Sinew's renderer.
    Other(u32),
}

/// Where a mesh came from in its source file, so results can be reported per file object
/// (`sinew bake` writes node, mesh and primitive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshSource {
    /// glTF node that instances the mesh.
    pub node: usize,
    /// glTF mesh index.
    pub mesh: usize,
    /// Primitive index within the mesh.
    pub primitive: usize,
}

/// One mesh of a character: bind-pose vertex streams (structure of arrays) and, when skinned,
/// the validated binding to one of the character's skins; an unskinned mesh may instead follow
/// one joint rigidly ([`MeshAsset::joint`]).
#[derive(Debug)]
pub struct MeshAsset {
    /// Name used in messages.
    pub name: String,
    /// Bind-pose positions.
    pub positions: Vec<Vec3>,
    /// Bind-pose normals (same length as `positions`).
    pub normals: Option<Vec<Vec3>>,
    /// Bind-pose tangents, xyz + handedness w (same length as `positions`).
    pub tangents: Option<Vec<Vec4>>,
    /// Triangle indices (checked to be below the vertex count).
    pub indices: Vec<u32>,
    /// Index of the skin (in [`CharacterModel::skins`]) and the binding of its vertices.
    pub skin: Option<(usize, SkinBinding)>,
    /// Morph targets, driven by the character's morph weights from [`Self::morph_offset`].
    pub morph: Option<MorphTargets>,
    /// Index of the character morph weight that drives the first target (several morphed
    /// meshes of one model read different runs of the weights).
    pub morph_offset: usize,
    /// Bounds of the bind pose.
    pub rest_bounds: Aabb,
    /// For an unskinned mesh: the skeleton joint whose model matrix places it
    /// ([`Deformer::Rigid`](crate::Deformer::Rigid)); a glTF mesh node is its own joint.
    pub joint: Option<u16>,
    /// Where the mesh came from (node, mesh, primitive of a glTF file).
    pub source: Option<MeshSource>,
    /// The primitive topology of `indices`.
    pub topology: Topology,
}

impl MeshAsset {
    /// A validated mesh.
    ///
    /// # Errors
    /// [`CharacterError::MeshStream`] when normals, tangents or the skin binding do not have one entry
    /// per position, [`CharacterError::MeshIndex`] for an index past the vertex count,
    /// [`CharacterError::NonFinite`] for a non-finite position.
    pub fn new(
        name: impl Into<String>,
        positions: Vec<Vec3>,
        normals: Option<Vec<Vec3>>,
        tangents: Option<Vec<Vec4>>,
        indices: Vec<u32>,
        skin: Option<(usize, SkinBinding)>,
    ) -> Result<Self, CharacterError> {
        let name = name.into();
        let n = positions.len();
        let check = |stream: &'static str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(CharacterError::MeshStream {
                    mesh: name.clone(),
                    stream,
                    expected: n,
                    found: len,
                })
            }
        };
        if let Some(v) = &normals {
            check("normals", v.len())?;
        }
        if let Some(v) = &tangents {
            check("tangents", v.len())?;
        }
        if let Some((_, b)) = &skin {
            check("skin binding", b.vertex_count())?;
        }
        if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
            return Err(CharacterError::NonFinite { mesh: name, index });
        }
        if let Some((index, &value)) = indices.iter().enumerate().find(|(_, i)| **i as usize >= n) {
            return Err(CharacterError::MeshIndex {
                mesh: name,
                index,
                value,
                vertices: n,
            });
        }
        let rest_bounds = Aabb::from_points(&positions);
        Ok(Self {
            name,
            positions,
            normals,
            tangents,
            indices,
            skin,
            morph: None,
            morph_offset: 0,
            rest_bounds,
            joint: None,
            source: None,
            topology: Topology::Triangles,
        })
    }

    /// The mesh placed rigidly by skeleton joint `joint` (checked against the skeleton by
    /// [`CharacterModel::new`]).
    pub fn with_joint(mut self, joint: u16) -> Self {
        self.joint = Some(joint);
        self
    }

    /// The mesh with its source provenance and topology.
    pub fn with_source(mut self, source: MeshSource, topology: Topology) -> Self {
        self.source = Some(source);
        self.topology = topology;
        self
    }

    /// Adds morph targets.
    ///
    /// # Errors
    /// [`CharacterError::MeshStream`] when the targets are not for this mesh's vertex count.
    pub fn with_morph(self, targets: MorphTargets) -> Result<Self, CharacterError> {
        self.with_morph_at(targets, 0)
    }

    /// Adds morph targets driven by the character's morph weights `first..first + len`.
    ///
    /// # Errors
    /// As [`Self::with_morph`].
    pub fn with_morph_at(
        mut self,
        targets: MorphTargets,
        first: usize,
    ) -> Result<Self, CharacterError> {
        if targets.vertex_count() != self.vertex_count() {
            return Err(CharacterError::MeshStream {
                mesh: self.name,
                stream: "morph targets",
                expected: self.positions.len(),
                found: targets.vertex_count(),
            });
        }
        self.morph = Some(targets);
        self.morph_offset = first;
        Ok(self)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
}

/// Everything instances of one character share: skeleton, skins, clips and meshes.
#[derive(Debug)]
pub struct CharacterModel {
    /// Name used in messages (e.g. the file name).
    pub name: String,
    /// The joint hierarchy.
    pub skeleton: Arc<Skeleton>,
    /// Skins over the skeleton (one palette each per instance).
    pub skins: Vec<Arc<Skin>>,
    /// Clips, played by index (shared with every player of the model).
    pub clips: Arc<[Arc<Clip>]>,
    /// Meshes; each instance spawns one mesh entity per mesh.
    pub meshes: Vec<Arc<MeshAsset>>,
    /// Size of each pose's morph weight array: the most weights any clip drives or any mesh
    /// has targets for.
    pub morph_count: usize,
    /// Morph weights of the rest pose (what a character playing no clip shows), zero past
    /// their end.
    pub rest_morph_weights: Vec<f32>,
}

impl CharacterModel {
    /// A validated model, ready to be shared.
    ///
    /// # Errors
    /// [`CharacterError::SkinIndex`] for a mesh naming a skin that does not exist,
    /// [`CharacterError::SkinJoint`] for a skin joint outside the skeleton, [`CharacterError::PaletteSize`]
    /// for a mesh bound to a palette of another size than its skin.
    pub fn new(
        name: impl Into<String>,
        skeleton: Skeleton,
        skins: Vec<Skin>,
        clips: Vec<Clip>,
        meshes: Vec<MeshAsset>,
    ) -> Result<Arc<Self>, CharacterError> {
        Self::with_rest_morphs(name, skeleton, skins, clips, meshes, Vec::new())
    }

    /// As [`CharacterModel::new`], with the rest pose's morph weights (glTF's default weights).
    ///
    /// # Errors
    /// As [`CharacterModel::new`].
    pub fn with_rest_morphs(
        name: impl Into<String>,
        skeleton: Skeleton,
        skins: Vec<Skin>,
        clips: Vec<Clip>,
        meshes: Vec<MeshAsset>,
        rest_morph_weights: Vec<f32>,
    ) -> Result<Arc<Self>, CharacterError> {
        let name = name.into();
        for (s, skin) in skins.iter().enumerate() {
            if let Some((index, &joint)) = skin
                .joints()
                .iter()
                .enumerate()
                .find(|(_, j)| **j as usize >= skeleton.len())
            {
                return Err(CharacterError::SkinJoint {
                    model: name,
                    skin: s,
                    index,
                    joint,
                    joints: skeleton.len(),
                });
            }
        }
        for (m, mesh) in meshes.iter().enumerate() {
            if let Some(joint) = mesh.joint
                && joint as usize >= skeleton.len()
            {
                return Err(CharacterError::MeshJoint {
                    model: name,
                    mesh: m,
                    joint,
                    joints: skeleton.len(),
                });
            }
            if let Some((skin, binding)) = &mesh.skin {
                let Some(s) = skins.get(*skin) else {
                    return Err(CharacterError::SkinIndex {
                        model: name,
                        mesh: m,
                        skin: *skin,
                        skins: skins.len(),
                    });
                };
                if binding.palette_len() != s.len() {
                    return Err(CharacterError::PaletteSize {
                        model: name,
                        mesh: m,
                        binding: binding.palette_len(),
                        skin: s.len(),
                    });
                }
            }
        }
        let morph_count = clips
            .iter()
            .map(|c| c.morph_end())
            .chain(
                meshes
                    .iter()
                    .map(|m| m.morph.as_ref().map_or(0, |t| m.morph_offset + t.len())),
            )
            .chain([rest_morph_weights.len()])
            .max()
            .unwrap_or(0);
        Ok(Arc::new(Self {
            rest_morph_weights,
            name,
            skeleton: Arc::new(skeleton),
            skins: skins.into_iter().map(Arc::new).collect(),
            clips: clips.into_iter().map(Arc::new).collect::<Vec<_>>().into(),
            meshes: meshes.into_iter().map(Arc::new).collect(),
            morph_count,
        }))
    }

    /// Index of the clip called `name`.
    pub fn clip_index(&self, name: &str) -> Option<usize> {
        self.clips.iter().position(|c| c.name() == name)
    }

    /// Number of joints of the skeleton.
    pub fn joint_count(&self) -> usize {
        self.skeleton.len()
    }

    /// Total vertices over all meshes.
    pub fn vertex_count(&self) -> usize {
        self.meshes.iter().map(|m| m.vertex_count()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunked bounds equal the per-point fold for every length around the chunk size,
    /// NaN coordinates ignored.
    #[test]
    fn bounds_equal_the_per_point_fold() {
        let mut seed = 0x9E37_79B9u32;
        let mut f = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed % 20_000) as f32 / 100.0 - 100.0
        };
        for n in 0..60 {
            let mut pts: Vec<Vec3> = (0..n).map(|_| Vec3::new(f(), f(), f())).collect();
            if n % 7 == 3 {
                pts[n / 2].y = f32::NAN;
            }
            // (glam's `Vec3::min` is `a < b ? a : b`, which lets a NaN drop the points
            // before it; `f32::min` ignores NaN, as `from_points` does.)
            let fold = pts.iter().fold(Aabb::EMPTY, |b, &p| Aabb {
                min: Vec3::new(b.min.x.min(p.x), b.min.y.min(p.y), b.min.z.min(p.z)),
                max: Vec3::new(b.max.x.max(p.x), b.max.y.max(p.y), b.max.z.max(p.z)),
            });
            let got = Aabb::from_points(&pts);
            assert_eq!((got.min, got.max), (fold.min, fold.max), "{n} points");
            assert_eq!(got.is_empty(), n == 0);
        }
    }
}
