//! The MLS warp stage of a [`DeformBatch`]: what a mesh hands in ([`WarpDesc`]), the
//! per-instance parameters `shaders/warp.wgsl` reads, and the per-frame handle targets.
//!
//! The rule is `sinew_deform::warp::MlsWarp`'s as `sinew_character::WarpStage` runs it: the
//! stage binds each vertex to its input xy at the first dispatch (the CPU stage binds to its
//! first input), then every dispatch maps those bound points for the current targets, keeping
//! the input's z, normals and tangents. The GPU evaluates the weights per frame in f32 (the CPU
//! precomputes them once in f64), with the coordinates taken relative to each point.

use bytemuck::{Pod, Zeroable};
use glam::Vec2;
use sinew_deform::warp::{MlsMethod, MlsWarp};

use super::{DeformBatch, invalid};
use crate::GpuError;

/// The MLS warp of a mesh in a batch (its xy; see the module docs of `deform::warp`).
#[derive(Clone, Copy, Debug)]
pub struct WarpDesc<'a> {
    /// Affine, similarity or rigid.
    pub method: MlsMethod,
    /// Weight exponent α (1 in the paper).
    pub alpha: f32,
    /// Rest handle positions (xy); the targets start here (identity) until
    /// [`DeformBatch::set_warp_targets`].
    pub rest_handles: &'a [Vec2],
}

/// One instance's warp as the shader reads it (see `shaders/warp.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub(super) struct GpuWarp {
    pub(super) handle_offset: u32,
    pub(super) handle_count: u32,
    method: u32,
    alpha: f32,
    pub(super) bind: u32,
    _pad: [u32; 3],
}

/// Validates mesh `mesh`'s warp (as `MlsWarp::new` does: enough handles, none coincident, not
/// collinear for affine, finite, α > 0) and returns its parameters at `handle_offset`.
pub(super) fn prepare(
    mesh: usize,
    desc: &WarpDesc<'_>,
    handle_offset: usize,
) -> Result<GpuWarp, GpuError> {
    MlsWarp::new(desc.method, desc.alpha, desc.rest_handles, &[])
        .map_err(|e| invalid(mesh, format!("warp: {e}")))?;
    Ok(GpuWarp {
        handle_offset: super::to_u32(handle_offset)?,
        handle_count: super::to_u32(desc.rest_handles.len())?,
        method: match desc.method {
            MlsMethod::Affine => 0,
            MlsMethod::Similarity => 1,
            MlsMethod::Rigid => 2,
        },
        alpha: desc.alpha,
        bind: 1,
        _pad: [0; 3],
    })
}

impl DeformBatch {
    /// Stores an instance's handle targets (one per rest handle) for the next dispatch (no
    /// allocation; the targets of every instance are uploaded in one write).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the instance for one outside the batch or without a warp,
    /// a wrong count, or a non-finite target.
    pub fn set_warp_targets(&mut self, instance: usize, targets: &[Vec2]) -> Result<(), GpuError> {
        let info = self.info(instance)?;
        if info.handles == 0 {
            return Err(GpuError::Invalid(format!(
                "instance {instance} has no warp in this batch"
            )));
        }
        if targets.len() != info.handles {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: {} warp targets for {} handles",
                targets.len(),
                info.handles
            )));
        }
        if let Some(i) = targets.iter().position(|t| !t.is_finite()) {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: warp target {i} is not finite"
            )));
        }
        let off = self.warps[instance].handle_offset as usize;
        for (d, s) in self.targets[off..off + targets.len()]
            .iter_mut()
            .zip(targets)
        {
            *d = s.to_array();
        }
        self.warp_dirty = true;
        Ok(())
    }

    /// Binds an instance's warp again at the next dispatch, to that dispatch's input xy (as a
    /// new CPU `WarpStage` would bind to its first input).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch or without a warp.
    pub fn rebind_warp(&mut self, instance: usize) -> Result<(), GpuError> {
        if self.info(instance)?.handles == 0 {
            return Err(GpuError::Invalid(format!(
                "instance {instance} has no warp in this batch"
            )));
        }
        self.warps[instance].bind = 1;
        self.warp_params_dirty = true;
        Ok(())
    }

    /// After a dispatch: warped instances keep their bound points from now on.
    pub(super) fn warp_bound(&mut self) {
        for w in &mut self.warps {
            if w.bind == 1 {
                w.bind = 0;
                self.warp_params_dirty = true;
            }
        }
    }
}
