//! The free-form lattice stage of the deformer chain (`sinew_deform::lattice`), with shape keys
//! driven by the character's morph weights.

use glam::Vec3;
use sinew_deform::lattice::{self, Lattice, LatticeBinding};

use crate::chain::{DeformContext, DeformerError, StreamsMut, StreamsRef};

/// When a [`LatticeStage`] binds its vertices to the lattice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LatticeBind {
    /// Once, to the first input seen: right when the stage's input does not change from frame
    /// to frame (the lattice alone, or before skinning).
    Once,
    /// Every frame, to that frame's input (after skinning, in the character's model space);
    /// the rebind reuses its storage.
    EachFrame,
}

/// A free-form lattice stage (`sinew_deform::lattice`). Move its control points between
/// frames through [`LatticeStage::lattice`] (from a system or from outside), or drive them from
/// clip tracks with [`LatticeShapeKeys`].
pub struct LatticeStage {
    /// The lattice (placement, resolution, basis, displacements).
    pub lattice: Lattice,
    /// When to bind.
    pub bind: LatticeBind,
    /// Shape keys that set the displacements each frame from the character's morph weights.
    pub shape_keys: Option<LatticeShapeKeys>,
    binding: Option<LatticeBinding>,
}

/// Lattice shape keys (as Blender animates lattices): each frame the stage sets every control
/// point's displacement to `base + Σ_k w[first_weight + k] · keys[k]`, where `w` are the
/// character's morph weights. Clips drive them with ordinary morph-weight tracks
/// (`ClipBuilder::morph_weights`), so lattice animation blends and cross-fades like the rest of
/// the pose.
#[derive(Clone, Debug, PartialEq)]
pub struct LatticeShapeKeys {
    /// Displacements with every weight at zero (flat lattice order).
    pub base: Vec<Vec3>,
    /// Morph weight that drives key 0; key `k` reads weight `first_weight + k`.
    pub first_weight: usize,
    keys: Vec<Vec<Vec3>>,
}

impl LatticeShapeKeys {
    /// Shape keys for `lattice` (each key one displacement per control point, flat order),
    /// with the lattice's current displacements as the base.
    ///
    /// # Errors
    /// A [`DeformerError`] naming the key whose length differs from the control point count or
    /// that holds a non-finite value.
    pub fn new(
        lattice: &Lattice,
        first_weight: usize,
        keys: Vec<Vec<Vec3>>,
    ) -> Result<Self, DeformerError> {
        for (k, key) in keys.iter().enumerate() {
            if key.len() != lattice.len() || key.iter().any(|v| !v.is_finite()) {
                return Err(DeformerError {
                    stage: "lattice".into(),
                    message: format!(
                        "shape key {k}: {} displacements (finite ones needed), the lattice has {} control points",
                        key.len(),
                        lattice.len()
                    ),
                });
            }
        }
        Ok(Self {
            base: lattice
                .displacements()
                .iter()
                .map(|v| Vec3::from(*v))
                .collect(),
            first_weight,
            keys,
        })
    }

    /// Number of keys (weights read).
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// Whether there are no keys.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Sets `lattice`'s displacements from the character's morph `weights` (the rule above);
    /// what the stage does before each run, public so another backend (the GPU) can do the
    /// same before uploading the lattice.
    ///
    /// # Errors
    /// A [`DeformerError`] when the weights this reads are missing or the base's length
    /// differs from the lattice's control points.
    pub fn apply(&self, weights: &[f32], lattice: &mut Lattice) -> Result<(), DeformerError> {
        let end = self.first_weight + self.keys.len();
        let Some(w) = weights.get(self.first_weight..end) else {
            return Err(DeformerError {
                stage: "lattice".into(),
                message: format!(
                    "shape keys read morph weights {}..{end}, the character has {}",
                    self.first_weight,
                    weights.len()
                ),
            });
        };
        let d = lattice.displacements_mut();
        if self.base.len() != d.len() {
            return Err(DeformerError {
                stage: "lattice".into(),
                message: format!(
                    "shape key base has {} displacements, the lattice has {} control points",
                    self.base.len(),
                    d.len()
                ),
            });
        }
        for (i, out) in d.iter_mut().enumerate() {
            let mut v = self.base[i];
            for (key, &wk) in self.keys.iter().zip(w) {
                if wk != 0.0 {
                    v += key[i] * wk;
                }
            }
            *out = v.into();
        }
        Ok(())
    }
}

impl LatticeStage {
    /// A lattice stage.
    pub fn new(lattice: Lattice, bind: LatticeBind) -> Self {
        Self {
            lattice,
            bind,
            shape_keys: None,
            binding: None,
        }
    }

    /// The stage with `keys` driving its displacements.
    pub fn with_shape_keys(mut self, keys: LatticeShapeKeys) -> Self {
        self.shape_keys = Some(keys);
        self
    }

    pub(crate) fn run(
        &mut self,
        ctx: &DeformContext<'_>,
        input: StreamsRef<'_>,
        output: StreamsMut<'_>,
    ) -> Result<(), DeformerError> {
        if let Some(keys) = &self.shape_keys {
            keys.apply(ctx.morph_weights, &mut self.lattice)?;
        }
        let err = |e: lattice::LatticeError| DeformerError {
            stage: "lattice".into(),
            message: e.to_string(),
        };
        match &mut self.binding {
            Some(b) if self.bind == LatticeBind::EachFrame || !b.matches(&self.lattice) => {
                b.rebind(&self.lattice, input.positions).map_err(err)?;
            }
            Some(_) => {}
            None => {
                self.binding =
                    Some(LatticeBinding::bind(&self.lattice, input.positions).map_err(err)?)
            }
        }
        let Some(binding) = &self.binding else {
            return Ok(());
        };
        let mut output = output;
        lattice::deform(&self.lattice, binding, &input, &mut output).map_err(err)
    }
}
