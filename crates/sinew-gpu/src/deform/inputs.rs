//! Per-frame inputs of a [`DeformBatch`] other than the lattice: skinning method, palettes and
//! morph weights, stored for the next dispatch (uploaded by [`DeformBatch::encode`]).

use bytemuck::{Pod, Zeroable};
use glam::Mat3;
use sinew_deform::skin::SkinMethod;
use sinew_math::SkinPalette;

use super::{DeformBatch, rows_of_affine};
use crate::GpuError;

/// One palette entry as the skin shader reads it (see `shaders/skin.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(super) struct GpuJoint {
    m: [[f32; 4]; 3],
    real: [f32; 4],
    dual: [f32; 4],
    s: [[f32; 4]; 3],
}

impl GpuJoint {
    pub(super) const IDENTITY: Self = Self {
        m: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
        real: [0.0, 0.0, 0.0, 1.0],
        dual: [0.0; 4],
        s: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
    };
}

fn rows_of_mat3(m: &Mat3) -> [[f32; 4]; 3] {
    [
        [m.x_axis.x, m.y_axis.x, m.z_axis.x, 0.0],
        [m.x_axis.y, m.y_axis.y, m.z_axis.y, 0.0],
        [m.x_axis.z, m.y_axis.z, m.z_axis.z, 0.0],
    ]
}

impl DeformBatch {
    /// Chooses LBS, DQS or CoR for a skinned instance (takes effect at the next dispatch).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, or CoR for an instance built
    /// without CoR centres ([`crate::SkinDesc::cor_centres`]).
    pub fn set_method(&mut self, instance: usize, method: SkinMethod) -> Result<(), GpuError> {
        let info = self.info(instance)?;
        if method == SkinMethod::Cor && !info.cor {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: CoR skinning needs CoR centres in its SkinDesc"
            )));
        }
        let m = match method {
            SkinMethod::Lbs => 0,
            SkinMethod::Dqs => 1,
            SkinMethod::Cor => 2,
        };
        if self.instances[instance].method != m {
            self.instances[instance].method = m;
            self.instances_dirty = true;
        }
        Ok(())
    }

    /// Chooses the skinning method of every instance (instances without CoR centres keep
    /// their method when it is CoR).
    pub fn set_method_all(&mut self, method: SkinMethod) {
        for i in 0..self.infos.len() {
            // Cannot fail: every index is inside the batch.
            let _ = self.set_method(i, method);
        }
    }

    /// Stores an instance's palette for the next dispatch (no allocation; uploaded in one write
    /// for the whole batch). The stretch matrices are used (two-phase DQS) when
    /// `palette.has_stretch` is set.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch or a palette of the wrong length.
    pub fn set_palette(&mut self, instance: usize, palette: &SkinPalette) -> Result<(), GpuError> {
        let info = self.info(instance)?;
        let len = info.palette_len;
        if palette.matrices.len() != len || palette.dual_quats.len() != len {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: palette has {} matrices and {} dual quaternions, the mesh needs {len}",
                palette.matrices.len(),
                palette.dual_quats.len()
            )));
        }
        let stretch = palette.has_stretch && palette.stretch.len() == len;
        if palette.has_stretch && !stretch {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: palette flags stretch but has {} stretch matrices for {len} joints",
                palette.stretch.len()
            )));
        }
        let off = self.instances[instance].joint_offset as usize;
        for j in 0..len {
            let dq = palette.dual_quats[j];
            self.palette[off + j] = GpuJoint {
                m: rows_of_affine(&palette.matrices[j]),
                real: dq.real.to_array(),
                dual: dq.dual.to_array(),
                s: if stretch {
                    rows_of_mat3(&palette.stretch[j])
                } else {
                    GpuJoint::IDENTITY.s
                },
            };
        }
        let flag = u32::from(stretch);
        if self.instances[instance].stretch != flag {
            self.instances[instance].stretch = flag;
            self.instances_dirty = true;
        }
        self.palette_dirty = true;
        Ok(())
    }

    /// Stores an instance's morph weights (one per target) for the next dispatch.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, a wrong count or a non-finite weight.
    pub fn set_morph_weights(&mut self, instance: usize, weights: &[f32]) -> Result<(), GpuError> {
        let t = self.info(instance)?.morph_targets;
        if weights.len() != t {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: {} morph weights for {t} targets",
                weights.len()
            )));
        }
        if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: morph weight {i} is not finite"
            )));
        }
        let off = self.instances[instance].weight_offset as usize;
        self.morph_weights[off..off + t].copy_from_slice(weights);
        self.morph_dirty = true;
        Ok(())
    }
}
