//! Procedural arms shared by the demo, tests and benchmarks: the "twist arm" and the "bent arm".
//!
//! Both are a closed cylinder of radius `r` along +x from `x = 0` to `x = length`, with two
//! joints: joint 0 at the origin (the upper arm) and joint 1 at `x = length / 2` (the elbow).
//! Weights blend linearly from joint 0 to joint 1 across the middle third
//! (`length/3 ≤ x ≤ 2·length/3`), stored with K = 4 influences per vertex (zero padded).
//! The mesh is closed (a triangle fan caps each end, outward winding) so enclosed volume can be
//! measured. [`twist_pose`] turns the forearm about the cylinder axis (the candy-wrapper case);
//! [`bend_pose`] bends it about the z axis at the elbow.

use glam::{Affine3A, Vec3};

/// A two-joint skinned cylinder with its mesh, weights and inverse bind matrices.
#[derive(Clone, Debug)]
pub struct ArmRig {
    /// Rest positions: `rings × segments` side vertices (ring-major), then the two cap centres.
    pub positions: Vec<Vec3>,
    /// Rest normals (radial on the side, ±x at the cap centres).
    pub normals: Vec<Vec3>,
    /// Triangle list, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
    /// Joint indices, `influences` per vertex.
    pub joints: Vec<u16>,
    /// Weights, `influences` per vertex, summing to 1.
    pub weights: Vec<f32>,
    /// Influences per vertex (4).
    pub influences: usize,
    /// Cylinder radius `r` (m).
    pub radius: f32,
    /// Cylinder length (m).
    pub length: f32,
    /// Inverse bind matrices of joint 0 (origin) and joint 1 (elbow at `length / 2`).
    pub inverse_bind: Vec<Affine3A>,
    /// Number of rings along x.
    pub rings: usize,
    /// Vertices per ring.
    pub segments: usize,
}

/// Radius of the procedural arms (m).
pub const ARM_RADIUS: f32 = 0.05;
/// Length of the procedural arms (m).
pub const ARM_LENGTH: f32 = 0.6;
const RINGS: usize = 61;
const SEGMENTS: usize = 48;

/// The twist arm: the cylinder described in the module docs, posed with [`twist_pose`].
pub fn twist_arm() -> ArmRig {
    arm(ARM_RADIUS, ARM_LENGTH, RINGS, SEGMENTS)
}

/// The bent arm: the same cylinder, posed with [`bend_pose`].
pub fn bent_arm() -> ArmRig {
    arm(ARM_RADIUS, ARM_LENGTH, RINGS, SEGMENTS)
}

/// Builds a capped cylinder of `rings × segments` side vertices with the two-bone weights.
pub fn arm(radius: f32, length: f32, rings: usize, segments: usize) -> ArmRig {
    let rings = rings.max(2);
    let segments = segments.max(3);
    let k = 4;
    let mut positions = Vec::with_capacity(rings * segments + 2);
    let mut normals = Vec::with_capacity(rings * segments + 2);
    let mut joints = Vec::with_capacity((rings * segments + 2) * k);
    let mut weights = Vec::with_capacity((rings * segments + 2) * k);
    let mut push_weights = |x: f32| {
        let w1 = ((x - length / 3.0) / (length / 3.0)).clamp(0.0, 1.0);
        joints.extend_from_slice(&[0, 1, 0, 0]);
        weights.extend_from_slice(&[1.0 - w1, w1, 0.0, 0.0]);
    };
    for i in 0..rings {
        let x = length * i as f32 / (rings - 1) as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let (sin, cos) = phi.sin_cos();
            positions.push(Vec3::new(x, radius * cos, radius * sin));
            normals.push(Vec3::new(0.0, cos, sin));
            push_weights(x);
        }
    }
    positions.push(Vec3::ZERO);
    normals.push(Vec3::NEG_X);
    push_weights(0.0);
    positions.push(Vec3::new(length, 0.0, 0.0));
    normals.push(Vec3::X);
    push_weights(length);

    let idx = |i: usize, s: usize| (i * segments + s % segments) as u32;
    let mut indices = Vec::with_capacity((rings - 1) * segments * 6 + segments * 6);
    for i in 0..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (idx(i, s), idx(i + 1, s), idx(i + 1, s + 1), idx(i, s + 1));
            indices.extend_from_slice(&[a, c, b, a, d, c]);
        }
    }
    let c0 = (rings * segments) as u32;
    let c1 = c0 + 1;
    for s in 0..segments {
        indices.extend_from_slice(&[c0, idx(0, s + 1), idx(0, s)]);
        indices.extend_from_slice(&[c1, idx(rings - 1, s), idx(rings - 1, s + 1)]);
    }
    ArmRig {
        positions,
        normals,
        indices,
        joints,
        weights,
        influences: k,
        radius,
        length,
        inverse_bind: vec![
            Affine3A::IDENTITY,
            Affine3A::from_translation(Vec3::new(-length / 2.0, 0.0, 0.0)),
        ],
        rings,
        segments,
    }
}

/// Joint globals (model space) twisting the forearm by `angle_rad` about the x axis.
pub fn twist_pose(angle_rad: f32) -> [Affine3A; 2] {
    [
        Affine3A::IDENTITY,
        Affine3A::from_translation(Vec3::new(ARM_LENGTH / 2.0, 0.0, 0.0))
            * Affine3A::from_rotation_x(angle_rad),
    ]
}

/// Joint globals (model space) bending the forearm by `angle_rad` about the z axis at the elbow.
pub fn bend_pose(angle_rad: f32) -> [Affine3A; 2] {
    [
        Affine3A::IDENTITY,
        Affine3A::from_translation(Vec3::new(ARM_LENGTH / 2.0, 0.0, 0.0))
            * Affine3A::from_rotation_z(angle_rad),
    ]
}

impl ArmRig {
    /// Skinning matrices `global[j] · inverse_bind[j]` for a pose from [`twist_pose`] or
    /// [`bend_pose`].
    pub fn skin_matrices(&self, globals: &[Affine3A; 2]) -> [Affine3A; 2] {
        [
            globals[0] * self.inverse_bind[0],
            globals[1] * self.inverse_bind[1],
        ]
    }

    /// Per ring: the distances of its vertices from the ring's centroid, as `(min, mean, max)`.
    pub fn ring_radii(&self, positions: &[Vec3]) -> Vec<(f32, f32, f32)> {
        (0..self.rings)
            .map(|i| {
                let ring = &positions[i * self.segments..(i + 1) * self.segments];
                let c = ring.iter().copied().sum::<Vec3>() / ring.len() as f32;
                let mut lo = f32::INFINITY;
                let mut hi = 0.0f32;
                let mut sum = 0.0;
                for p in ring {
                    let d = (*p - c).length();
                    lo = lo.min(d);
                    hi = hi.max(d);
                    sum += d;
                }
                (lo, sum / ring.len() as f32, hi)
            })
            .collect()
    }

    /// Smallest mean cross-section radius over the rings (`r` at rest; → 0 when LBS collapses).
    pub fn min_cross_section_radius(&self, positions: &[Vec3]) -> f32 {
        self.ring_radii(positions)
            .iter()
            .map(|r| r.1)
            .fold(f32::INFINITY, f32::min)
    }

    /// Volume enclosed by the (closed) mesh with these positions.
    pub fn enclosed_volume(&self, positions: &[Vec3]) -> f32 {
        enclosed_volume(positions, &self.indices)
    }
}

/// Volume enclosed by a closed, outward-wound triangle mesh (divergence theorem, in f64).
pub fn enclosed_volume(positions: &[Vec3], indices: &[u32]) -> f32 {
    let mut v = 0.0f64;
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| positions[i as usize].as_dvec3());
        v += a.dot(b.cross(c));
    }
    (v / 6.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_arm_is_a_closed_cylinder() {
        let a = twist_arm();
        assert_eq!(a.positions.len(), a.rings * a.segments + 2);
        assert_eq!(a.joints.len(), a.positions.len() * 4);
        // Every edge of a closed mesh is shared by exactly two triangles, in opposite directions.
        let mut edges = std::collections::HashMap::new();
        for t in a.indices.chunks_exact(3) {
            for e in 0..3 {
                *edges.entry((t[e], t[(e + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(u, v), &n) in &edges {
            assert_eq!(n, 1);
            assert_eq!(edges.get(&(v, u)), Some(&1));
        }
        // Volume of the inscribed prism: (S/2) r² sin(2π/S) · L.
        let s = a.segments as f32;
        let expect = 0.5 * s * a.radius * a.radius * (std::f32::consts::TAU / s).sin() * a.length;
        let vol = a.enclosed_volume(&a.positions);
        assert!((vol / expect - 1.0).abs() < 1e-4, "{vol} vs {expect}");
        assert!((a.min_cross_section_radius(&a.positions) - a.radius).abs() < 1e-6);
    }

    #[test]
    fn weights_blend_across_middle_third() {
        let a = bent_arm();
        for (v, p) in a.positions.iter().enumerate() {
            let w = &a.weights[v * 4..v * 4 + 4];
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            if p.x <= a.length / 3.0 {
                assert_eq!(w[1], 0.0);
            } else if p.x >= 2.0 * a.length / 3.0 {
                assert_eq!(w[1], 1.0);
            }
        }
        // The middle ring is a 50/50 blend.
        let mid = (a.rings / 2) * a.segments;
        assert!((a.weights[mid * 4 + 1] - 0.5).abs() < 1e-5);
    }

    #[test]
    fn poses_at_zero_are_rest() {
        let a = twist_arm();
        for pose in [twist_pose(0.0), bend_pose(0.0)] {
            for m in a.skin_matrices(&pose) {
                assert!(m.abs_diff_eq(Affine3A::IDENTITY, 1e-6));
            }
        }
    }
}
