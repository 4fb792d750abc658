//! The lattice stage of a [`DeformBatch`]: what a mesh hands in ([`LatticeDesc`]), how its
//! vertices are bound ([`LatticeBindMode`]), and the per-instance parameters
//! `shaders/lattice.wgsl` reads.
//!
//! The binding rule is `sinew_deform::lattice`'s (see its module docs): points outside the
//! box are left unchanged, points inside (within `INSIDE_TOLERANCE`) are clamped into it. A
//! [`LatticeBindMode::Cpu`] binding uploads what the CPU [`LatticeBinding`] computed; the other
//! modes bind on the GPU, to the stage's actual input (e.g. skinned positions), with the same
//! rule in the shader.

use bytemuck::{Pod, Zeroable};
use glam::{Affine3A, Vec3};
use sinew_deform::lattice::{INSIDE_TOLERANCE, Lattice, LatticeBasis, LatticeBinding};

use super::{DeformBatch, check_finite, invalid, rows_of_affine};
use crate::GpuError;

/// Most control points per axis of a Bernstein lattice on the GPU (the shader evaluates the
/// basis in fixed-size per-axis arrays). B-spline lattices have no such limit.
pub const MAX_GPU_BERNSTEIN: usize = 32;

/// How a mesh's vertices are bound to its lattice.
#[derive(Clone, Copy, Debug)]
pub enum LatticeBindMode<'a> {
    /// Upload this CPU binding (`LatticeBinding::bind` of the lattice stage's input, e.g. the
    /// rest positions when the lattice is not preceded by skinning): the GPU evaluates the
    /// basis at exactly the box coordinates the CPU computed. The lattice placement must then
    /// stay the one the binding was made for.
    Cpu(&'a LatticeBinding),
    /// Bind on the GPU to the stage's input at the first dispatch, and again at the first
    /// dispatch after the placement changes (`sinew_ecs::LatticeBind::Once`).
    Once,
    /// Bind on the GPU to the stage's input at every dispatch (`LatticeBind::EachFrame`).
    EachFrame,
}

/// The lattice of a mesh in a batch.
#[derive(Clone, Copy, Debug)]
pub struct LatticeDesc<'a> {
    /// The lattice: its resolution and basis are fixed for the batch; its placement and
    /// displacements are the initial ones (change them with [`DeformBatch::set_lattice`]).
    pub lattice: &'a Lattice,
    /// How vertices are bound.
    pub bind: LatticeBindMode<'a>,
}

/// One instance's lattice as the shader reads it (see `shaders/lattice.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub(super) struct GpuLattice {
    inv: [[f32; 4]; 3],
    res: [u32; 4],
    pub(super) bind: u32,
    tolerance: f32,
    _pad: [u32; 2],
}

/// Who binds an instance's vertices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Cpu,
    Once,
    EachFrame,
}

/// Batch-side state of one instance's lattice.
#[derive(Clone, Debug)]
pub(super) struct LatticeState {
    mode: Mode,
    resolution: [usize; 3],
    basis: LatticeBasis,
    placement: Affine3A,
}

impl GpuLattice {
    fn new(lattice: &Lattice, bind: bool) -> Self {
        let [l, m, n] = lattice.resolution();
        Self {
            inv: rows_of_affine(&lattice.inverse_placement()),
            res: [
                l as u32,
                m as u32,
                n as u32,
                u32::from(lattice.basis() == LatticeBasis::BSpline),
            ],
            bind: u32::from(bind),
            tolerance: INSIDE_TOLERANCE,
            _pad: [0; 2],
        }
    }
}

/// Validates mesh `mesh`'s lattice (`n` vertices) and writes its vertices' box coordinates
/// (xyz, w = 1 inside) into `coords` (`n` long): the CPU binding's, or zeros (outside) until
/// the GPU binds.
pub(super) fn prepare(
    mesh: usize,
    n: usize,
    desc: &LatticeDesc<'_>,
    coords: &mut [[f32; 4]],
) -> Result<(LatticeState, GpuLattice), GpuError> {
    let lattice = desc.lattice;
    let res = lattice.resolution();
    if lattice.basis() == LatticeBasis::Bernstein
        && let Some(axis) = res.iter().position(|&r| r > MAX_GPU_BERNSTEIN)
    {
        return Err(invalid(
            mesh,
            format!(
                "Bernstein lattice has {} control points along axis {axis}; the GPU evaluates at most {MAX_GPU_BERNSTEIN}",
                res[axis]
            ),
        ));
    }
    check_displacements(mesh, lattice)?;
    let mode = match desc.bind {
        LatticeBindMode::Cpu(b) => {
            if b.vertex_count() != n {
                return Err(invalid(
                    mesh,
                    format!(
                        "lattice binding has {} vertices, the mesh {n}",
                        b.vertex_count()
                    ),
                ));
            }
            if !b.matches(lattice) {
                return Err(invalid(
                    mesh,
                    "lattice binding was made for another lattice layout or placement".into(),
                ));
            }
            for ((c, s), &inside) in coords.iter_mut().zip(b.local_coords()).zip(b.inside()) {
                *c = [s.x, s.y, s.z, if inside { 1.0 } else { 0.0 }];
            }
            Mode::Cpu
        }
        LatticeBindMode::Once => Mode::Once,
        LatticeBindMode::EachFrame => Mode::EachFrame,
    };
    let state = LatticeState {
        mode,
        resolution: res,
        basis: lattice.basis(),
        placement: lattice.placement(),
    };
    Ok((state, GpuLattice::new(lattice, mode != Mode::Cpu)))
}

/// Whether an instance bound once under `old` may keep those coordinates under `new` (a
/// rebuilt batch): both bind once, with the same layout, basis and placement.
pub(super) fn keeps_binding(old: &LatticeState, new: &LatticeState) -> bool {
    old.mode == Mode::Once
        && new.mode == Mode::Once
        && old.resolution == new.resolution
        && old.basis == new.basis
        && old.placement == new.placement
}

fn check_displacements(mesh: usize, lattice: &Lattice) -> Result<(), GpuError> {
    match lattice.displacements().iter().position(|d| !d.is_finite()) {
        Some(i) => Err(invalid(
            mesh,
            format!("lattice displacement of control point {i} is not finite"),
        )),
        None => Ok(()),
    }
}

impl DeformBatch {
    fn lattice_state(&self, instance: usize) -> Result<&LatticeState, GpuError> {
        self.info(instance)?;
        self.lattice_states[instance].as_ref().ok_or_else(|| {
            GpuError::Invalid(format!("instance {instance} has no lattice in this batch"))
        })
    }

    /// Stores an instance's lattice (displacements and placement) for the next dispatch. Its
    /// resolution and basis must be the ones the batch was built with. A moved placement makes
    /// a [`LatticeBindMode::Once`] instance bind again at the next dispatch (as the CPU stage
    /// rebinds a binding that no longer matches); a [`LatticeBindMode::Cpu`] binding cannot
    /// follow it (the GPU does not know the positions it was made from) and is refused.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] naming the instance for one outside the batch or without a lattice,
    /// another resolution or basis, a moved placement under a CPU binding, or a non-finite
    /// displacement.
    pub fn set_lattice(&mut self, instance: usize, lattice: &Lattice) -> Result<(), GpuError> {
        let state = self.lattice_state(instance)?.clone();
        if state.resolution != lattice.resolution() || state.basis != lattice.basis() {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: lattice is {:?} {:?}, the batch was built for {:?} {:?}",
                lattice.resolution(),
                lattice.basis(),
                state.resolution,
                state.basis
            )));
        }
        let moved = state.placement != lattice.placement();
        if moved && state.mode == Mode::Cpu {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: the lattice placement moved but its vertices were bound on the CPU; rebuild the batch with a new binding"
            )));
        }
        check_displacements(instance, lattice)?;
        let off = self.instances[instance].lattice_offset as usize;
        for (d, s) in self.displacements[off..off + lattice.len()]
            .iter_mut()
            .zip(lattice.displacements())
        {
            *d = [s.x, s.y, s.z, 0.0];
        }
        if moved {
            // Only GPU-bound instances get here (a CPU binding was refused above).
            self.lattices[instance] = GpuLattice::new(lattice, true);
            if let Some(s) = &mut self.lattice_states[instance] {
                s.placement = lattice.placement();
            }
            self.lattice_params_dirty = true;
        }
        self.lattice_dirty = true;
        Ok(())
    }

    /// Stores an instance's lattice control-point displacements (current − rest, flat order
    /// `i + l·(j + m·k)`) for the next dispatch.
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, a wrong count or non-finite values.
    pub fn set_lattice_displacements(
        &mut self,
        instance: usize,
        displacements: &[Vec3],
    ) -> Result<(), GpuError> {
        let c = self.info(instance)?.control_points;
        if displacements.len() != c {
            return Err(GpuError::Invalid(format!(
                "instance {instance}: {} displacements for {c} control points",
                displacements.len()
            )));
        }
        check_finite(instance, "lattice displacements", displacements)?;
        let off = self.instances[instance].lattice_offset as usize;
        for (d, s) in self.displacements[off..off + c]
            .iter_mut()
            .zip(displacements)
        {
            *d = [s.x, s.y, s.z, 0.0];
        }
        self.lattice_dirty = true;
        Ok(())
    }

    /// After a dispatch: instances bound once keep their coordinates from now on.
    pub(super) fn lattice_bound(&mut self) {
        for (state, gpu) in self.lattice_states.iter().zip(&mut self.lattices) {
            if let Some(s) = state
                && s.mode == Mode::Once
                && gpu.bind == 1
            {
                gpu.bind = 0;
                self.lattice_params_dirty = true;
            }
        }
    }
}
