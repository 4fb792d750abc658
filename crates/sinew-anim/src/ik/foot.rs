//! Foot placement: legs put on uneven ground with two-bone IK, the pelvis lowered so the lower
//! foot can reach, ankles aimed to the ground normal (the recipe of ozz's foot-IK sample).

use glam::{Affine3A, Vec3};

use super::{
    AimIkJob, IkError, TwoBoneIkJob, apply_correction, check_finite, check_finite_vec, check_unit,
    is_ancestor, update_model_from,
};
use crate::pose::LocalPose;
use crate::skeleton::Skeleton;

const JOB: &str = "foot placement";

/// A ray's hit on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundHit {
    /// Hit point.
    pub point: Vec3,
    /// Unit surface normal there.
    pub normal: Vec3,
}

/// The ground, as the foot placement job queries it: a ray cast in world space.
pub trait Ground {
    /// The first hit of the ray `origin + s · direction` for `0 ≤ s ≤ max_distance`
    /// (`direction` unit length), if any.
    fn raycast(&self, origin: Vec3, direction: Vec3, max_distance: f32) -> Option<GroundHit>;
}

impl<F> Ground for F
where
    F: Fn(Vec3, Vec3, f32) -> Option<GroundHit>,
{
    fn raycast(&self, origin: Vec3, direction: Vec3, max_distance: f32) -> Option<GroundHit> {
        self(origin, direction, max_distance)
    }
}

/// An infinite plane `normal · x = normal · point`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPlane {
    /// A point on the plane.
    pub point: Vec3,
    /// Unit normal (the side feet stand on).
    pub normal: Vec3,
}

impl Ground for GroundPlane {
    fn raycast(&self, origin: Vec3, direction: Vec3, max_distance: f32) -> Option<GroundHit> {
        let denom = self.normal.dot(direction);
        if denom.abs() < 1e-12 {
            return None;
        }
        let s = self.normal.dot(self.point - origin) / denom;
        (0.0..=max_distance).contains(&s).then(|| GroundHit {
            point: origin + direction * s,
            normal: self.normal,
        })
    }
}

/// A height field over the xz plane (y up): `heights[z * width + x]` at
/// `origin + (x, z) · cell`, bilinear between samples, clamped at the borders. Rays are marched
/// in steps of a quarter cell and the crossing refined by bisection; the normal is the
/// gradient of the bilinear surface at the hit.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightField {
    /// World (x, z) of sample (0, 0).
    pub origin: [f32; 2],
    /// Sample spacing.
    pub cell: f32,
    /// Samples along x.
    pub width: usize,
    /// Samples along z.
    pub depth: usize,
    /// Heights, row-major in z.
    pub heights: Vec<f32>,
}

impl HeightField {
    /// Bilinear height and its gradient `(∂h/∂x, ∂h/∂z)` at world `(x, z)`.
    pub fn height_gradient(&self, x: f32, z: f32) -> (f32, f32, f32) {
        if self.width == 0 || self.depth == 0 || self.heights.len() < self.width * self.depth {
            return (0.0, 0.0, 0.0);
        }
        let fx = ((x - self.origin[0]) / self.cell).clamp(0.0, (self.width - 1) as f32);
        let fz = ((z - self.origin[1]) / self.cell).clamp(0.0, (self.depth - 1) as f32);
        let (x0, z0) = (
            (fx.floor() as usize).min(self.width.saturating_sub(2)),
            (fz.floor() as usize).min(self.depth.saturating_sub(2)),
        );
        let (x1, z1) = ((x0 + 1).min(self.width - 1), (z0 + 1).min(self.depth - 1));
        let (u, v) = (fx - x0 as f32, fz - z0 as f32);
        let h = |i: usize, j: usize| self.heights[j * self.width + i];
        let (h00, h10, h01, h11) = (h(x0, z0), h(x1, z0), h(x0, z1), h(x1, z1));
        let height =
            h00 * (1.0 - u) * (1.0 - v) + h10 * u * (1.0 - v) + h01 * (1.0 - u) * v + h11 * u * v;
        let dx = ((h10 - h00) * (1.0 - v) + (h11 - h01) * v) / self.cell;
        let dz = ((h01 - h00) * (1.0 - u) + (h11 - h10) * u) / self.cell;
        (height, dx, dz)
    }
}

impl Ground for HeightField {
    fn raycast(&self, origin: Vec3, direction: Vec3, max_distance: f32) -> Option<GroundHit> {
        let above = |s: f32| {
            let p = origin + direction * s;
            p.y - self.height_gradient(p.x, p.z).0
        };
        let hit = |s: f32| {
            let p = origin + direction * s;
            let (h, dx, dz) = self.height_gradient(p.x, p.z);
            GroundHit {
                point: Vec3::new(p.x, h, p.z),
                normal: Vec3::new(-dx, 1.0, -dz).normalize(),
            }
        };
        if above(0.0) <= 0.0 {
            return None;
        }
        let horizontal = (direction.x * direction.x + direction.z * direction.z).sqrt();
        if horizontal < 1e-6 {
            // Vertical ray: the hit is straight below (or above) the origin.
            let s = above(0.0) / -direction.y;
            return (direction.y < 0.0 && s <= max_distance).then(|| hit(s));
        }
        let step = (0.25 * self.cell / horizontal).min(max_distance);
        let mut s0 = 0.0;
        while s0 < max_distance {
            let s1 = (s0 + step).min(max_distance);
            if above(s1) <= 0.0 {
                let (mut a, mut b) = (s0, s1);
                for _ in 0..40 {
                    let m = 0.5 * (a + b);
                    if above(m) > 0.0 { a = m } else { b = m }
                }
                return Some(hit(b));
            }
            s0 = s1;
        }
        None
    }
}

/// One leg of a [`FootPlacementJob`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegSetup {
    /// Hip (start of the two-bone chain).
    pub hip: usize,
    /// Knee (mid joint).
    pub knee: usize,
    /// Ankle (end joint; its position is placed on the ground).
    pub ankle: usize,
    /// The knee's bend axis in its local space (see [`TwoBoneIkJob`]).
    pub knee_axis: Vec3,
    /// The ankle's local axis that should align with the ground normal (the foot's up).
    pub ankle_up: Vec3,
    /// The ankle's local axis pointing along the foot (kept facing the character's forward).
    pub ankle_forward: Vec3,
    /// Height of the ankle above the sole: the ankle goes to `hit + normal · ankle_height`.
    pub ankle_height: f32,
}

/// Places feet on the ground. World space is `root · model`; the ground is queried in world
/// space with rays cast down (`-up`) through each ankle.
///
/// Steps: (1) a ray from `ankle + up · ray_height` down finds the ground under each foot, and
/// the ankle target is `hit + normal · ankle_height`; (2) the pelvis is lowered along `up` by
/// the largest downward correction among the legs (it is never raised), so that the lowest
/// foot can reach; (3) two-bone IK moves each ankle to its target with the knee's pole along
/// `forward`; (4) each ankle is aimed so its `ankle_up` axis matches the normal. Legs whose
/// ray misses keep their pose. `weight` scales everything.
#[derive(Clone, Copy)]
pub struct FootPlacementJob<'a> {
    /// The skeleton.
    pub skeleton: &'a Skeleton,
    /// The legs.
    pub legs: &'a [LegSetup],
    /// The joint moved to lower the body (an ancestor of every hip).
    pub pelvis: usize,
    /// Model-to-world transform (the character's placement).
    pub root: Affine3A,
    /// World up, unit.
    pub up: Vec3,
    /// World forward of the character, the knees' pole direction.
    pub forward: Vec3,
    /// How far above the ankle rays start.
    pub ray_height: f32,
    /// How far the rays reach below their start.
    pub ray_length: f32,
    /// Soften ratio of the leg chains (see [`TwoBoneIkJob::soften`]).
    pub soften: f32,
    /// Blend between the input pose (`0`) and the full placement (`1`).
    pub weight: f32,
    /// The ground.
    pub ground: &'a dyn Ground,
}

/// Outputs of [`FootPlacementJob::run`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootPlacementOutput {
    /// How far the pelvis was moved along `up` (≤ 0).
    pub pelvis_offset: f32,
    /// Legs whose ray hit the ground.
    pub grounded: usize,
    /// Legs whose IK reached its target.
    pub reached: usize,
}

impl FootPlacementJob<'_> {
    /// Checks the setup against the skeleton and the buffers.
    ///
    /// # Errors
    /// [`IkError`] naming the bad input or joint.
    pub fn validate(&self, pose: &LocalPose, model: &[Affine3A]) -> Result<(), IkError> {
        let n = self.skeleton.len();
        if pose.len() != n || !pose.is_consistent() {
            return Err(IkError::SizeMismatch {
                job: JOB,
                what: "local pose",
                expected: n,
                found: pose.len(),
            });
        }
        if model.len() != n {
            return Err(IkError::SizeMismatch {
                job: JOB,
                what: "model matrices",
                expected: n,
                found: model.len(),
            });
        }
        let check_joint = |what: &'static str, joint: usize| {
            if joint < n {
                Ok(())
            } else {
                Err(IkError::JointOutOfRange {
                    job: JOB,
                    what,
                    joint,
                    count: n,
                })
            }
        };
        check_joint("pelvis", self.pelvis)?;
        check_unit(JOB, "up", self.up)?;
        check_finite_vec(JOB, "forward", self.forward)?;
        check_finite(JOB, "ray_height", self.ray_height)?;
        check_finite(JOB, "ray_length", self.ray_length)?;
        check_finite(JOB, "soften", self.soften)?;
        check_finite(JOB, "weight", self.weight)?;
        if !self.root.is_finite() || !self.root.matrix3.determinant().is_normal() {
            return Err(IkError::Singular {
                job: JOB,
                what: "root",
            });
        }
        for leg in self.legs {
            check_joint("hip", leg.hip)?;
            check_joint("knee", leg.knee)?;
            check_joint("ankle", leg.ankle)?;
            let link = |what, a: usize, c: usize| {
                if a != c && is_ancestor(self.skeleton, a, c) {
                    Ok(())
                } else {
                    Err(IkError::NotAChain {
                        job: JOB,
                        what,
                        ancestor: a,
                        child: c,
                    })
                }
            };
            link("pelvis → hip", self.pelvis, leg.hip).or_else(|e| {
                if self.pelvis == leg.hip {
                    Ok(())
                } else {
                    Err(e)
                }
            })?;
            link("hip → knee", leg.hip, leg.knee)?;
            link("knee → ankle", leg.knee, leg.ankle)?;
            check_unit(JOB, "knee_axis", leg.knee_axis)?;
            check_unit(JOB, "ankle_up", leg.ankle_up)?;
            check_unit(JOB, "ankle_forward", leg.ankle_forward)?;
            check_finite(JOB, "ankle_height", leg.ankle_height)?;
        }
        Ok(())
    }

    /// Validates, then places the feet: `pose` is corrected in place and `model` (which must
    /// be `local_to_model` of `pose`, without a root) is kept up to date. Allocates nothing.
    ///
    /// # Errors
    /// As [`FootPlacementJob::validate`].
    pub fn run(
        &self,
        pose: &mut LocalPose,
        model: &mut [Affine3A],
    ) -> Result<FootPlacementOutput, IkError> {
        self.validate(pose, model)?;
        let _span = tracing::trace_span!("foot_placement", legs = self.legs.len()).entered();
        let weight = self.weight.clamp(0.0, 1.0);
        let mut out = FootPlacementOutput::default();
        if weight == 0.0 || self.legs.is_empty() {
            return Ok(out);
        }
        let inv_root = self.root.inverse();
        let down = -self.up;
        // (1) Ground under each ankle: the largest downward correction.
        let mut lowest = 0.0f32;
        for leg in self.legs {
            let ankle = self
                .root
                .transform_point3(Vec3::from(model[leg.ankle].translation));
            let origin = ankle + self.up * self.ray_height;
            if let Some(hit) = self
                .ground
                .raycast(origin, down, self.ray_height + self.ray_length)
            {
                let target = hit.point + hit.normal * leg.ankle_height;
                lowest = lowest.min((target - ankle).dot(self.up));
            }
        }
        // (2) Lower the pelvis (in its parent's frame).
        let offset_world = self.up * (lowest * weight);
        if lowest < 0.0 {
            let parent_world = match self.skeleton.parent(self.pelvis) {
                Some(p) => self.root * model[p],
                None => self.root,
            };
            let delta = parent_world.inverse().transform_vector3(offset_world);
            pose.translations[self.pelvis] += delta;
            update_model_from(self.skeleton, pose, None, self.pelvis, model)?;
        }
        out.pelvis_offset = lowest * weight;
        // (3) + (4) per leg.
        let pole = inv_root.transform_vector3(self.forward);
        for leg in self.legs {
            let ankle = self
                .root
                .transform_point3(Vec3::from(model[leg.ankle].translation));
            // Re-cast from the lowered ankle along the same vertical line: the hit is the same
            // (the pelvis moved along `up`), measured from the current position.
            let origin = ankle + self.up * (self.ray_height - out.pelvis_offset);
            let Some(hit) = self.ground.raycast(
                origin,
                down,
                self.ray_height - out.pelvis_offset + self.ray_length,
            ) else {
                continue;
            };
            out.grounded += 1;
            let target_world = hit.point + hit.normal * leg.ankle_height;
            let target = inv_root.transform_point3(target_world);
            let ik = TwoBoneIkJob {
                start_joint: model[leg.hip],
                mid_joint: model[leg.knee],
                end_joint: model[leg.ankle],
                target,
                pole_vector: pole,
                mid_axis: leg.knee_axis,
                twist_angle: 0.0,
                soften: self.soften,
                weight,
            }
            .run()?;
            if ik.reached {
                out.reached += 1;
            }
            apply_correction(pose, leg.hip, ik.start_correction);
            apply_correction(pose, leg.knee, ik.mid_correction);
            update_model_from(self.skeleton, pose, None, leg.hip, model)?;
            // Ankle: its up axis onto the normal, its forward axis towards the pole.
            let normal = inv_root.transform_vector3(hit.normal).normalize_or_zero();
            let ankle_pos = Vec3::from(model[leg.ankle].translation);
            let aim = AimIkJob {
                joint: model[leg.ankle],
                target: ankle_pos + normal,
                forward: leg.ankle_up,
                offset: Vec3::ZERO,
                up: leg.ankle_forward,
                pole_vector: pole,
                twist_angle: 0.0,
                weight,
            }
            .run()?;
            apply_correction(pose, leg.ankle, aim.correction);
            update_model_from(self.skeleton, pose, None, leg.ankle, model)?;
        }
        Ok(out)
    }
}
