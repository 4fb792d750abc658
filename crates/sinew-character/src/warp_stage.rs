//! The 2D moving-least-squares warp stage of the deformer chain (sprites and flat meshes):
//! `sinew_deform::warp::MlsWarp` over a mesh's xy.

use glam::{Vec2, Vec3};
use sinew_deform::warp::{MlsMethod, MlsWarp, WarpError};

use crate::chain::{Deformer, DeformerError, StreamsMut, StreamsRef};

/// MLS warp of a mesh's xy coordinates (a sprite lies in the z = 0 plane, or any plane of
/// constant z): bound once to the first input's xy, then each frame maps those points for the
/// current [`WarpStage::targets`]. z, normals and tangents pass through unchanged (a warp in
/// the plane keeps a flat sprite's normals). Run it first in the stack, or after stages that
/// do not move the vertices: it warps the points it was bound to, not later inputs.
pub struct WarpStage {
    /// Rest handle positions (the coordinates of the mesh's xy).
    pub rest_handles: Vec<Vec2>,
    /// Handle targets this frame (same length); sprite entities copy them from their
    /// `HandleTargets` (sinew-ecs) before the stack runs.
    pub targets: Vec<Vec2>,
    method: MlsMethod,
    alpha: f32,
    warp: Option<MlsWarp>,
    out: Vec<Vec2>,
}

impl WarpStage {
    /// A warp with `method` and weight exponent `alpha` (1 in the paper) over `rest_handles`;
    /// targets start at the rest handles (identity).
    ///
    /// # Errors
    /// What `MlsWarp` rejects about the handles (too few, coincident, collinear for affine,
    /// non-finite) or α.
    pub fn new(method: MlsMethod, alpha: f32, rest_handles: Vec<Vec2>) -> Result<Self, WarpError> {
        // Validate now (on the handles alone) so a bad stage fails at construction.
        MlsWarp::new(method, alpha, &rest_handles, &[])?;
        Ok(Self {
            targets: rest_handles.clone(),
            rest_handles,
            method,
            alpha,
            warp: None,
            out: Vec::new(),
        })
    }

    /// The MLS method (so another backend, e.g. sinew-gpu's, runs the same warp).
    pub fn method(&self) -> MlsMethod {
        self.method
    }

    /// The weight exponent α.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    pub(crate) fn run(
        &mut self,
        input: StreamsRef<'_>,
        output: StreamsMut<'_>,
    ) -> Result<(), DeformerError> {
        let err = |message: String| DeformerError {
            stage: "warp".into(),
            message,
        };
        let n = input.positions.len();
        if self.warp.as_ref().is_none_or(|w| w.point_count() != n) {
            let xy: Vec<Vec2> = input.positions.iter().map(|p| p.truncate()).collect();
            self.warp = Some(
                MlsWarp::new(self.method, self.alpha, &self.rest_handles, &xy)
                    .map_err(|e| err(e.to_string()))?,
            );
            self.out.resize(n, Vec2::ZERO);
        }
        let Some(warp) = &self.warp else {
            return Ok(());
        };
        warp.apply(&self.targets, &mut self.out)
            .map_err(|e| err(e.to_string()))?;
        for ((o, p), q) in output
            .positions
            .iter_mut()
            .zip(input.positions)
            .zip(&self.out)
        {
            *o = Vec3::new(q.x, q.y, p.z);
        }
        if let (Some(o), Some(i)) = (output.normals, input.normals) {
            o.copy_from_slice(i);
        }
        if let (Some(o), Some(i)) = (output.tangents, input.tangents) {
            o.copy_from_slice(i);
        }
        Ok(())
    }
}

impl Deformer {
    /// A [`WarpStage`] as a stack stage.
    pub fn warp(stage: WarpStage) -> Self {
        Self::Warp(Box::new(stage))
    }
}
