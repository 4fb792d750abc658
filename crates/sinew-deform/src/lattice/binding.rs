//! [`LatticeBinding`]: per-vertex box coordinates (and Bernstein rows or SIMD windows) of one
//! mesh bound to one lattice layout, by the binding rule of the module docs.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;

use super::basis::{bernstein, bernstein_deriv, bspline_cell, inside};
use super::{BLOCK, Lattice, LatticeBasis, LatticeError, PAR_CHUNK, SCALAR_BLOCK};

#[derive(Debug, Clone, PartialEq)]
pub(super) enum Stencils {
    /// B-spline, or Bernstein with 4 control points on every axis. The basis weights are
    /// recomputed from the box coordinates each frame (cheaper than streaming a 144-byte stencil
    /// per vertex). Per block of [`BLOCK`] vertices: the start (per axis) of the 4×4×4 window of
    /// control points all of the block's vertices use, or [`SCALAR_BLOCK`] when they do not
    /// share one (or one is outside the box, or the block is the short tail).
    Four { windows: Vec<[u16; 3]> },
    /// Bernstein with another resolution: per vertex `[w_x(l), w_y(m), w_z(n), dw_x, dw_y, dw_z]`.
    General { stride: usize, data: Vec<f32> },
}

/// Per-vertex binding of one mesh to one lattice layout (resolution, basis, placement).
#[derive(Debug, Clone, PartialEq)]
pub struct LatticeBinding {
    key: ([usize; 3], LatticeBasis, Affine3A),
    pub(super) local: Vec<Vec3>,
    pub(super) inside: Vec<bool>,
    pub(super) stencils: Stencils,
}

impl LatticeBinding {
    /// Binds `positions` to `lattice` (its resolution, basis and current placement).
    pub fn bind(lattice: &Lattice, positions: &[Vec3]) -> Result<Self, LatticeError> {
        let mut b = Self::empty(lattice);
        b.rebind(lattice, positions)?;
        Ok(b)
    }

    /// Parallel [`LatticeBinding::bind`] (identical result).
    pub fn bind_par(lattice: &Lattice, positions: &[Vec3]) -> Result<Self, LatticeError> {
        let mut b = Self::empty(lattice);
        b.rebind_par(lattice, positions)?;
        Ok(b)
    }

    /// A binding of no vertices, for `rebind` to fill.
    fn empty(lattice: &Lattice) -> Self {
        Self {
            key: lattice.layout_key(),
            local: Vec::new(),
            inside: Vec::new(),
            stencils: Stencils::Four {
                windows: Vec::new(),
            },
        }
    }

    /// Recomputes the binding for new positions (and/or a moved lattice box), reusing storage:
    /// no allocation when the vertex count and layout do not grow.
    pub fn rebind(&mut self, lattice: &Lattice, positions: &[Vec3]) -> Result<(), LatticeError> {
        let _span = tracing::trace_span!("lattice_bind", vertices = positions.len()).entered();
        self.prepare(lattice, positions)?;
        match &mut self.stencils {
            Stencils::Four { windows } => {
                let layout = simd_layout(lattice);
                for (p, (loc, ins)) in positions
                    .iter()
                    .zip(self.local.iter_mut().zip(self.inside.iter_mut()))
                {
                    bind_four(lattice, *p, loc, ins);
                }
                for ((w, loc), ins) in windows
                    .iter_mut()
                    .zip(self.local.chunks(BLOCK))
                    .zip(self.inside.chunks(BLOCK))
                {
                    *w = block_window(lattice, layout, loc, ins);
                }
            }
            Stencils::General { stride, data } => {
                for ((p, (loc, ins)), d) in positions
                    .iter()
                    .zip(self.local.iter_mut().zip(self.inside.iter_mut()))
                    .zip(data.chunks_exact_mut(*stride))
                {
                    bind_general(lattice, *p, loc, ins, d);
                }
            }
        }
        Ok(())
    }

    /// Parallel [`LatticeBinding::rebind`] (fixed chunks, identical result).
    pub fn rebind_par(
        &mut self,
        lattice: &Lattice,
        positions: &[Vec3],
    ) -> Result<(), LatticeError> {
        let _span = tracing::trace_span!("lattice_bind_par", vertices = positions.len()).entered();
        self.prepare(lattice, positions)?;
        match &mut self.stencils {
            Stencils::Four { windows } => {
                let layout = simd_layout(lattice);
                positions
                    .par_chunks(PAR_CHUNK)
                    .zip(self.local.par_chunks_mut(PAR_CHUNK))
                    .zip(self.inside.par_chunks_mut(PAR_CHUNK))
                    .zip(windows.par_chunks_mut(PAR_CHUNK / BLOCK))
                    .for_each(|(((p, loc), ins), windows)| {
                        for ((p, loc), ins) in p.iter().zip(loc.iter_mut()).zip(ins.iter_mut()) {
                            bind_four(lattice, *p, loc, ins);
                        }
                        for ((w, loc), ins) in windows
                            .iter_mut()
                            .zip(loc.chunks(BLOCK))
                            .zip(ins.chunks(BLOCK))
                        {
                            *w = block_window(lattice, layout, loc, ins);
                        }
                    });
            }
            Stencils::General { stride, data } => {
                let stride = *stride;
                positions
                    .par_chunks(PAR_CHUNK)
                    .zip(self.local.par_chunks_mut(PAR_CHUNK))
                    .zip(self.inside.par_chunks_mut(PAR_CHUNK))
                    .zip(data.par_chunks_mut(PAR_CHUNK * stride))
                    .for_each(|(((p, loc), ins), d)| {
                        for (((p, loc), ins), d) in
                            p.iter().zip(loc).zip(ins).zip(d.chunks_exact_mut(stride))
                        {
                            bind_general(lattice, *p, loc, ins, d);
                        }
                    });
            }
        }
        Ok(())
    }

    /// Validates positions and sizes the storage for `lattice`'s layout.
    fn prepare(&mut self, lattice: &Lattice, positions: &[Vec3]) -> Result<(), LatticeError> {
        if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
            return Err(LatticeError::NonFinitePosition { index });
        }
        let n = positions.len();
        self.key = lattice.layout_key();
        self.local.resize(n, Vec3::ZERO);
        self.inside.resize(n, false);
        let four = lattice.basis == LatticeBasis::BSpline || lattice.resolution == [4, 4, 4];
        if four {
            if !matches!(self.stencils, Stencils::Four { .. }) {
                self.stencils = Stencils::Four {
                    windows: Vec::new(),
                };
            }
            if let Stencils::Four { windows } = &mut self.stencils {
                windows.resize(n.div_ceil(BLOCK), SCALAR_BLOCK);
            }
        } else {
            let stride = 2 * lattice.resolution.iter().sum::<usize>();
            match &mut self.stencils {
                Stencils::General { stride: s, data } => {
                    *s = stride;
                    data.resize(n * stride, 0.0);
                }
                Stencils::Four { .. } => {
                    self.stencils = Stencils::General {
                        stride,
                        data: vec![0.0; n * stride],
                    }
                }
            }
        }
        Ok(())
    }

    /// Number of bound vertices.
    pub fn vertex_count(&self) -> usize {
        self.local.len()
    }

    /// Box coordinates of each bound vertex (clamped into `[0, 1]³` for inside vertices).
    pub fn local_coords(&self) -> &[Vec3] {
        &self.local
    }

    /// Number of 8-vertex blocks whose vertices share one 4×4×4 window of control points, so
    /// [`deform`](super::deform) runs them on the SIMD kernel where the CPU has AVX2+FMA.
    /// Vertices that are close in index and in space (as in most meshes) make most blocks
    /// qualify.
    pub fn simd_blocks(&self) -> usize {
        match &self.stencils {
            Stencils::Four { windows } => windows.iter().filter(|w| **w != SCALAR_BLOCK).count(),
            Stencils::General { .. } => 0,
        }
    }

    /// Whether each bound vertex lies inside the box (outside vertices are left unchanged).
    pub fn inside(&self) -> &[bool] {
        &self.inside
    }

    /// Whether this binding was made for `lattice`'s current resolution, basis and placement.
    pub fn matches(&self, lattice: &Lattice) -> bool {
        self.key == lattice.layout_key()
    }
}

fn bind_four(lattice: &Lattice, p: Vec3, loc: &mut Vec3, ins: &mut bool) {
    let s = lattice.local_coords(p);
    match inside(s) {
        Some(c) => {
            *loc = c;
            *ins = true;
        }
        None => {
            *loc = s;
            *ins = false;
        }
    }
}

/// Whether the SIMD block kernel handles this lattice: every axis's stencil is a 4-wide window
/// of control points (B-spline with ≥ 4 points per axis, or cubic Bernstein).
fn simd_layout(lattice: &Lattice) -> bool {
    match lattice.basis {
        LatticeBasis::BSpline => lattice.resolution.iter().all(|&n| n >= 4),
        LatticeBasis::Bernstein => lattice.resolution == [4, 4, 4],
    }
}

/// The shared window start of a block (see [`Stencils::Four`]), or [`SCALAR_BLOCK`].
/// `layout` is [`simd_layout`] of the lattice (computed once per bind, not per block).
fn block_window(lattice: &Lattice, layout: bool, local: &[Vec3], inside: &[bool]) -> [u16; 3] {
    if !layout || local.len() != BLOCK || inside.iter().any(|&i| !i) {
        return SCALAR_BLOCK;
    }
    let res = lattice.resolution;
    let window = |s: Vec3| -> [u16; 3] {
        [0, 1, 2].map(|a| match lattice.basis {
            LatticeBasis::BSpline => {
                let (cell, _) = bspline_cell(s[a], res[a]);
                cell.saturating_sub(1).min(res[a] - 4) as u16
            }
            LatticeBasis::Bernstein => 0,
        })
    };
    let first = window(local[0]);
    if local[1..].iter().all(|&s| window(s) == first) {
        first
    } else {
        SCALAR_BLOCK
    }
}

fn bind_general(lattice: &Lattice, p: Vec3, loc: &mut Vec3, ins: &mut bool, data: &mut [f32]) {
    let s = lattice.local_coords(p);
    data.fill(0.0);
    let Some(sc) = inside(s) else {
        *loc = s;
        *ins = false;
        return;
    };
    *loc = sc;
    *ins = true;
    let [l, m, n] = lattice.resolution;
    let half = l + m + n;
    let mut off = 0;
    for (axis, res) in [l, m, n].into_iter().enumerate() {
        let sa = sc[axis] as f64;
        for i in 0..res {
            data[off + i] = bernstein(res - 1, i, sa) as f32;
            data[half + off + i] = bernstein_deriv(res - 1, i, sa) as f32;
        }
        off += res;
    }
}
