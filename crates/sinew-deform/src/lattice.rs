//! Free-form deformation lattices (FFD).
//!
//! A [`Lattice`] is a box placed in space by an [`Affine3A`] that maps the unit cube `[0, 1]³`
//! onto it, with a resolution `(l, m, n)` of control points (at least 2 per axis). Control
//! points are stored as **displacements** from their rest position on the regular grid, so an
//! all-zero lattice is exactly the identity for both bases:
//!
//! - [`LatticeBasis::Bernstein`]: Sederberg & Parry 1986, degree `res − 1` per axis, global
//!   support: `x' = x + Σ_ijk B_i^l(s) B_j^m(t) B_k^n(u) d_ijk`.
//! - [`LatticeBasis::BSpline`]: uniform cubic B-spline as in Blender's lattice: per axis a 4-wide
//!   stencil around the point, control point indices clamped to `[0, res − 1]` at the borders.
//!
//! Displacements are in the same space as the box (the space of the vertices given to
//! [`deform`]). Points **outside the box are left unchanged** (positions, normals and tangents
//! are copied); a point counts as inside when its box coordinates lie in `[0, 1]` within
//! `1e-5` (and are then clamped into the box).
//!
//! Workflow: [`LatticeBinding::bind`] once per mesh (a lattice may deform any number of meshes,
//! each with its own binding) computes per vertex its box coordinates (and, for Bernstein
//! lattices other than 4×4×4, the full basis rows). Each frame [`deform`] (or [`deform_par`])
//! evaluates the separable basis and its derivatives from those coordinates and sums over the
//! current displacements, without allocation. Blocks of 8 consecutive vertices that share one
//! 4×4×4 window of control points (all of them on a 4×4×4 lattice; most of a mesh's on finer
//! ones) run on an AVX2+FMA kernel, one vertex per lane, when the CPU has it (chosen at run
//! time; [`deform_with`] can force the scalar path). Normals are
//! transformed by the inverse-transpose of the Jacobian (from the analytic basis derivatives),
//! tangents by the Jacobian; both are renormalised.
//!
//! Bound evaluation writes `out = input + displacement(bound point)`: when the input is the
//! bound positions (the usual case) this is exactly the FFD. When the lattice is applied to
//! positions that change every frame (after skinning), call [`LatticeBinding::rebind`] (or
//! [`LatticeBinding::rebind_par`]) first; it reuses the binding's storage.

use glam::{Affine3A, Mat3A, Vec3, Vec3A, Vec4};
use rayon::prelude::*;

use crate::Backend;

#[cfg(target_arch = "x86_64")]
mod avx2;

/// Vertices per SIMD block. Blocks start at vertex indices that are multiples of 8, whatever
/// the chunking, so the path a vertex takes never depends on the thread count.
const BLOCK: usize = 8;

/// Window marker of a block that takes the scalar path.
const SCALAR_BLOCK: [u16; 3] = [u16::MAX; 3];

/// Vertices per parallel work item in the `_par` functions. Fixed, so the split never depends
/// on the thread count (the per-vertex math is independent anyway: results are bit-identical).
pub const PAR_CHUNK: usize = 4096;

/// Tolerance (in box coordinates) under which a point slightly outside `[0, 1]` still counts as
/// inside the box.
pub const INSIDE_TOLERANCE: f32 = 1e-5;

/// Errors of the lattice deformer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LatticeError {
    /// A resolution below 2 or above 65535 control points along an axis.
    #[error(
        "lattice resolution along axis {axis} is {value}; each axis needs 2..=65535 control points"
    )]
    Resolution {
        /// Axis (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// The rejected resolution.
        value: usize,
    },
    /// The placement transform cannot be inverted (flat box) or is not finite.
    #[error("lattice placement is not invertible (determinant {det})")]
    SingularPlacement {
        /// Determinant of the placement's linear part.
        det: f32,
    },
    /// A displacement array of the wrong length.
    #[error("lattice has {expected} control points but {got} displacements were given")]
    DisplacementCount {
        /// Control points of the lattice.
        expected: usize,
        /// Displacements given.
        got: usize,
    },
    /// A control point index outside the lattice.
    #[error("control point ({i}, {j}, {k}) is outside the {l}x{m}x{n} lattice")]
    ControlPointIndex {
        /// Index along x.
        i: usize,
        /// Index along y.
        j: usize,
        /// Index along z.
        k: usize,
        /// Resolution along x.
        l: usize,
        /// Resolution along y.
        m: usize,
        /// Resolution along z.
        n: usize,
    },
    /// A displacement with NaN or infinite components.
    #[error("displacement of control point {index} is not finite")]
    NonFiniteDisplacement {
        /// Flat control point index (`i + l·(j + m·k)`).
        index: usize,
    },
    /// A vertex position with NaN or infinite components.
    #[error("vertex {index} has a non-finite position")]
    NonFinitePosition {
        /// Vertex index.
        index: usize,
    },
    /// A vertex stream whose length differs from the binding's vertex count.
    #[error("{stream} stream has {got} elements, the binding has {expected} vertices")]
    StreamLength {
        /// Which stream (`"input positions"`, `"output normals"`, ...).
        stream: &'static str,
        /// Its length.
        got: usize,
        /// The binding's vertex count.
        expected: usize,
    },
    /// An output stream was requested without the matching input stream.
    #[error("output {stream} requested but no input {stream} were given")]
    MissingInput {
        /// `"normals"` or `"tangents"`.
        stream: &'static str,
    },
    /// The binding was made for a lattice with another resolution, basis or placement.
    #[error("binding was made for a different lattice layout or placement; rebind it")]
    BindingMismatch,
}

/// The basis functions of a lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LatticeBasis {
    /// Bernstein polynomials of degree `res − 1` per axis (Sederberg & Parry; global support).
    Bernstein,
    /// Uniform cubic B-splines, 4-wide stencil per axis, indices clamped at the borders (Blender).
    BSpline,
}

/// A free-form deformation lattice: a placed box, a resolution and one displacement per control
/// point (flat index `i + l·(j + m·k)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    placement: Affine3A,
    inverse: Affine3A,
    resolution: [usize; 3],
    basis: LatticeBasis,
    displacements: Vec<Vec3A>,
}

impl Lattice {
    /// A lattice whose box is the image of the unit cube under `placement`, with all
    /// displacements zero (the identity).
    pub fn new(
        placement: Affine3A,
        resolution: [usize; 3],
        basis: LatticeBasis,
    ) -> Result<Self, LatticeError> {
        for (axis, &value) in resolution.iter().enumerate() {
            if !(2..=u16::MAX as usize).contains(&value) {
                return Err(LatticeError::Resolution { axis, value });
            }
        }
        let det = placement.matrix3.determinant();
        if !det.is_finite() || det.abs() < 1e-12 || !placement.translation.is_finite() {
            return Err(LatticeError::SingularPlacement { det });
        }
        let inverse = placement.inverse();
        let count = resolution[0] * resolution[1] * resolution[2];
        Ok(Self {
            placement,
            inverse,
            resolution,
            basis,
            displacements: vec![Vec3A::ZERO; count],
        })
    }

    /// An axis-aligned lattice spanning `min..max`.
    pub fn from_bounds(
        min: Vec3,
        max: Vec3,
        resolution: [usize; 3],
        basis: LatticeBasis,
    ) -> Result<Self, LatticeError> {
        let placement =
            Affine3A::from_scale_rotation_translation(max - min, glam::Quat::IDENTITY, min);
        Self::new(placement, resolution, basis)
    }

    /// The transform taking the unit cube to the box.
    pub fn placement(&self) -> Affine3A {
        self.placement
    }

    /// Control points per axis `(l, m, n)`.
    pub fn resolution(&self) -> [usize; 3] {
        self.resolution
    }

    /// The basis.
    pub fn basis(&self) -> LatticeBasis {
        self.basis
    }

    /// Number of control points `l·m·n`.
    pub fn len(&self) -> usize {
        self.displacements.len()
    }

    /// Always false (a lattice has at least 8 control points); for API symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.displacements.is_empty()
    }

    /// Flat index of control point `(i, j, k)`.
    pub fn index(&self, i: usize, j: usize, k: usize) -> Result<usize, LatticeError> {
        let [l, m, n] = self.resolution;
        if i >= l || j >= m || k >= n {
            return Err(LatticeError::ControlPointIndex { i, j, k, l, m, n });
        }
        Ok(i + l * (j + m * k))
    }

    /// Rest (undisplaced) position of control point `(i, j, k)`.
    pub fn rest_point(&self, i: usize, j: usize, k: usize) -> Result<Vec3, LatticeError> {
        self.index(i, j, k)?;
        let [l, m, n] = self.resolution;
        let s = Vec3::new(
            i as f32 / (l - 1) as f32,
            j as f32 / (m - 1) as f32,
            k as f32 / (n - 1) as f32,
        );
        Ok(self.placement.transform_point3(s))
    }

    /// Current position of control point `(i, j, k)` (rest + displacement).
    pub fn control_point(&self, i: usize, j: usize, k: usize) -> Result<Vec3, LatticeError> {
        let idx = self.index(i, j, k)?;
        Ok(self.rest_point(i, j, k)? + Vec3::from(self.displacements[idx]))
    }

    /// Displacement of control point `(i, j, k)`.
    pub fn displacement(&self, i: usize, j: usize, k: usize) -> Result<Vec3, LatticeError> {
        Ok(Vec3::from(self.displacements[self.index(i, j, k)?]))
    }

    /// Sets the displacement of control point `(i, j, k)`.
    pub fn set_displacement(
        &mut self,
        i: usize,
        j: usize,
        k: usize,
        d: Vec3,
    ) -> Result<(), LatticeError> {
        let idx = self.index(i, j, k)?;
        if !d.is_finite() {
            return Err(LatticeError::NonFiniteDisplacement { index: idx });
        }
        self.displacements[idx] = d.into();
        Ok(())
    }

    /// Moves control point `(i, j, k)` to the absolute position `p`.
    pub fn set_control_point(
        &mut self,
        i: usize,
        j: usize,
        k: usize,
        p: Vec3,
    ) -> Result<(), LatticeError> {
        let rest = self.rest_point(i, j, k)?;
        self.set_displacement(i, j, k, p - rest)
    }

    /// Replaces every displacement (flat order `i + l·(j + m·k)`), e.g. from an animation track.
    pub fn set_displacements(&mut self, d: &[Vec3]) -> Result<(), LatticeError> {
        if d.len() != self.displacements.len() {
            return Err(LatticeError::DisplacementCount {
                expected: self.displacements.len(),
                got: d.len(),
            });
        }
        if let Some(index) = d.iter().position(|v| !v.is_finite()) {
            return Err(LatticeError::NonFiniteDisplacement { index });
        }
        for (dst, src) in self.displacements.iter_mut().zip(d) {
            *dst = (*src).into();
        }
        Ok(())
    }

    /// All displacements (flat order).
    pub fn displacements(&self) -> &[Vec3A] {
        &self.displacements
    }

    /// Mutable access to all displacements, for animating them in place. Non-finite values are
    /// the caller's responsibility here (they propagate into the deformed vertices).
    pub fn displacements_mut(&mut self) -> &mut [Vec3A] {
        &mut self.displacements
    }

    /// Resets every displacement to zero (identity).
    pub fn reset(&mut self) {
        self.displacements.fill(Vec3A::ZERO);
    }

    /// Box coordinates of a point (`[0, 1]³` inside the box).
    pub fn local_coords(&self, p: Vec3) -> Vec3 {
        self.inverse.transform_point3(p)
    }

    /// Deforms a single point directly (no binding); points outside the box are returned
    /// unchanged. Meant for tools and tests; meshes should use a [`LatticeBinding`].
    pub fn deform_point(&self, p: Vec3) -> Vec3 {
        let s = self.local_coords(p);
        match self.basis {
            LatticeBasis::BSpline => match stencil4(self, s) {
                Some(st) => p + Vec3::from(eval4(&self.displacements, &st).0),
                None => p,
            },
            LatticeBasis::Bernstein => {
                let Some(s) = inside(s) else { return p };
                let [l, m, n] = self.resolution;
                let mut acc = Vec3A::ZERO;
                for k in 0..n {
                    let wk = bernstein(n - 1, k, s.z as f64);
                    for j in 0..m {
                        let wj = bernstein(m - 1, j, s.y as f64);
                        for i in 0..l {
                            let w = (bernstein(l - 1, i, s.x as f64) * wj * wk) as f32;
                            acc += w * self.displacements[i + l * (j + m * k)];
                        }
                    }
                }
                p + Vec3::from(acc)
            }
        }
    }

    fn layout_key(&self) -> ([usize; 3], LatticeBasis, Affine3A) {
        (self.resolution, self.basis, self.placement)
    }
}

/// Separable 4-wide stencil of one vertex: per axis the 4 (clamped) control point indices,
/// already multiplied by the axis stride, their basis weights and the weights' derivatives with
/// respect to the box coordinate along that axis.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Stencil4 {
    idx: [[u32; 4]; 3],
    w: [[f32; 4]; 3],
    dw: [[f32; 4]; 3],
}

#[derive(Debug, Clone, PartialEq)]
enum Stencils {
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
    local: Vec<Vec3>,
    inside: Vec<bool>,
    stencils: Stencils,
}

/// Input vertex streams (structure of arrays).
#[derive(Debug, Clone, Copy)]
pub struct LatticeInput<'a> {
    /// Positions, in the lattice's space.
    pub positions: &'a [Vec3],
    /// Optional unit normals.
    pub normals: Option<&'a [Vec3]>,
    /// Optional tangents (xyz + handedness w).
    pub tangents: Option<&'a [Vec4]>,
}

/// Output vertex streams; each present stream must have the binding's vertex count.
#[derive(Debug)]
pub struct LatticeOutput<'a> {
    /// Deformed positions.
    pub positions: &'a mut [Vec3],
    /// Deformed, renormalised normals (needs input normals).
    pub normals: Option<&'a mut [Vec3]>,
    /// Deformed, renormalised tangents; w is flipped where the deformation inverts orientation
    /// (needs input tangents).
    pub tangents: Option<&'a mut [Vec4]>,
}

impl LatticeBinding {
    /// Binds `positions` to `lattice` (its resolution, basis and current placement).
    pub fn bind(lattice: &Lattice, positions: &[Vec3]) -> Result<Self, LatticeError> {
        let mut b = Self {
            key: lattice.layout_key(),
            local: Vec::new(),
            inside: Vec::new(),
            stencils: Stencils::Four {
                windows: Vec::new(),
            },
        };
        b.rebind(lattice, positions)?;
        Ok(b)
    }

    /// Parallel [`LatticeBinding::bind`] (identical result).
    pub fn bind_par(lattice: &Lattice, positions: &[Vec3]) -> Result<Self, LatticeError> {
        let mut b = Self {
            key: lattice.layout_key(),
            local: Vec::new(),
            inside: Vec::new(),
            stencils: Stencils::Four {
                windows: Vec::new(),
            },
        };
        b.rebind_par(lattice, positions)?;
        Ok(b)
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
    /// [`deform`] runs them on the SIMD kernel where the CPU has AVX2+FMA. Vertices that are
    /// close in index and in space (as in most meshes) make most blocks qualify.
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

/// Box coordinates clamped into the unit cube, or `None` when outside beyond the tolerance.
#[inline]
fn inside(s: Vec3) -> Option<Vec3> {
    let t = INSIDE_TOLERANCE;
    if s.cmpge(Vec3::splat(-t)).all() && s.cmple(Vec3::splat(1.0 + t)).all() {
        Some(s.clamp(Vec3::ZERO, Vec3::ONE))
    } else {
        None
    }
}

/// Bernstein polynomial `B_i^n(s) = C(n, i) s^i (1 − s)^(n − i)` (0 when `i > n`).
fn bernstein(n: usize, i: usize, s: f64) -> f64 {
    if i > n {
        return 0.0;
    }
    let mut c = 1.0f64;
    for r in 0..i {
        c = c * (n - r) as f64 / (r + 1) as f64;
    }
    c * s.powi(i as i32) * (1.0 - s).powi((n - i) as i32)
}

/// Derivative `d/ds B_i^n(s) = n (B_{i−1}^{n−1}(s) − B_i^{n−1}(s))`.
fn bernstein_deriv(n: usize, i: usize, s: f64) -> f64 {
    let lower = if i == 0 {
        0.0
    } else {
        bernstein(n - 1, i - 1, s)
    };
    n as f64 * (lower - bernstein(n - 1, i, s))
}

/// Uniform cubic B-spline weights and their derivatives at `t ∈ [0, 1]`.
fn bspline_weights(t: f32) -> ([f32; 4], [f32; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    let it = 1.0 - t;
    let w = [
        it * it * it / 6.0,
        (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
        (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
        t3 / 6.0,
    ];
    let dw = [
        -0.5 * it * it,
        1.5 * t2 - 2.0 * t,
        -1.5 * t2 + t + 0.5,
        0.5 * t2,
    ];
    (w, dw)
}

/// Cubic Bernstein weights `(1−s)³, 3s(1−s)², 3s²(1−s), s³` and their derivatives.
fn bernstein3_weights(s: f32) -> ([f32; 4], [f32; 4]) {
    let r = 1.0 - s;
    let (r2, s2) = (r * r, s * s);
    let w = [r2 * r, 3.0 * s * r2, 3.0 * s2 * r, s2 * s];
    let (sr6, r23, s23) = (6.0 * (s * r), 3.0 * r2, 3.0 * s2);
    (w, [-r23, r23 - sr6, sr6 - s23, s23])
}

/// The 4-wide stencil of box coordinates `s`, or `None` when outside the box.
fn stencil4(lattice: &Lattice, s: Vec3) -> Option<Stencil4> {
    let s = inside(s)?;
    let res = lattice.resolution;
    let strides = [1, res[0], res[0] * res[1]];
    let mut st = Stencil4::default();
    for axis in 0..3 {
        let n = res[axis];
        let sa = s[axis];
        match lattice.basis {
            LatticeBasis::BSpline => {
                let (cell, u) = bspline_cell(sa, n);
                let t = u - cell as f32;
                let (w, dw) = bspline_weights(t);
                let scale = (n - 1) as f32;
                for c in 0..4 {
                    let raw = (cell + c).saturating_sub(1).min(n - 1);
                    st.idx[axis][c] = (raw * strides[axis]) as u32;
                    st.w[axis][c] = w[c];
                    st.dw[axis][c] = dw[c] * scale;
                }
            }
            LatticeBasis::Bernstein => {
                let (w, dw) = bernstein3_weights(sa);
                for c in 0..4 {
                    st.idx[axis][c] = (c * strides[axis]) as u32;
                    st.w[axis][c] = w[c];
                    st.dw[axis][c] = dw[c];
                }
            }
        }
    }
    Some(st)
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

/// B-spline cell along an axis with `n` control points, and the box coordinate scaled to it.
#[inline(always)]
fn bspline_cell(sa: f32, n: usize) -> (usize, f32) {
    let u = sa * (n - 1) as f32;
    let cell = (u.floor() as usize).min(n - 2);
    (cell, u)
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

/// Sparse separable sum for a 4-wide stencil: displacement and its derivatives with respect to
/// the three box coordinates.
#[inline(always)]
fn eval4(d: &[Vec3A], st: &Stencil4) -> (Vec3A, Vec3A, Vec3A, Vec3A) {
    let [ix, iy, iz] = st.idx;
    let [wx, wy, wz] = st.w;
    let [dx, dy, dz] = st.dw;
    let mut p = Vec3A::ZERO;
    let mut gx = Vec3A::ZERO;
    let mut gy = Vec3A::ZERO;
    let mut gz = Vec3A::ZERO;
    for a in 0..4 {
        let mut f = Vec3A::ZERO;
        let mut fy = Vec3A::ZERO;
        let mut fz = Vec3A::ZERO;
        for b in 0..4 {
            let base = (ix[a] + iy[b]) as usize;
            let d0 = d[base + iz[0] as usize];
            let d1 = d[base + iz[1] as usize];
            let d2 = d[base + iz[2] as usize];
            let d3 = d[base + iz[3] as usize];
            let e = d0 * wz[0] + d1 * wz[1] + d2 * wz[2] + d3 * wz[3];
            let ez = d0 * dz[0] + d1 * dz[1] + d2 * dz[2] + d3 * dz[3];
            f += e * wy[b];
            fy += e * dy[b];
            fz += ez * wy[b];
        }
        p += f * wx[a];
        gx += f * dx[a];
        gy += fy * wx[a];
        gz += fz * wx[a];
    }
    (p, gx, gy, gz)
}

/// Sparse separable sum over full Bernstein rows (any resolution).
fn eval_general(d: &[Vec3A], res: [usize; 3], data: &[f32]) -> (Vec3A, Vec3A, Vec3A, Vec3A) {
    let [l, m, n] = res;
    let half = l + m + n;
    let (wx, rest) = data[..half].split_at(l);
    let (wy, wz) = rest.split_at(m);
    let (dx, rest) = data[half..].split_at(l);
    let (dy, dz) = rest.split_at(m);
    let mut p = Vec3A::ZERO;
    let mut gx = Vec3A::ZERO;
    let mut gy = Vec3A::ZERO;
    let mut gz = Vec3A::ZERO;
    for a in 0..l {
        let mut f = Vec3A::ZERO;
        let mut fy = Vec3A::ZERO;
        let mut fz = Vec3A::ZERO;
        for b in 0..m {
            let mut e = Vec3A::ZERO;
            let mut ez = Vec3A::ZERO;
            for c in 0..n {
                let v = d[a + l * (b + m * c)];
                e += v * wz[c];
                ez += v * dz[c];
            }
            f += e * wy[b];
            fy += e * dy[b];
            fz += ez * wy[b];
        }
        p += f * wx[a];
        gx += f * dx[a];
        gy += fy * wx[a];
        gz += fz * wx[a];
    }
    (p, gx, gy, gz)
}

/// One vertex's output from the displacement and the box-coordinate gradient.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn write_vertex(
    inv_lin: &Mat3A,
    disp: (Vec3A, Vec3A, Vec3A, Vec3A),
    p: Vec3,
    n: Option<Vec3>,
    t: Option<Vec4>,
    out_p: &mut Vec3,
    out_n: Option<&mut Vec3>,
    out_t: Option<&mut Vec4>,
) {
    let (d, gx, gy, gz) = disp;
    *out_p = p + Vec3::from(d);
    if out_n.is_none() && out_t.is_none() {
        return;
    }
    // J = I + G · L⁻¹, G = [∂d/∂s ∂d/∂t ∂d/∂u], L⁻¹ the inverse placement's linear part.
    let g = Mat3A::from_cols(gx, gy, gz);
    let j = Mat3A::IDENTITY + g * *inv_lin;
    let (c0, c1, c2) = (j.x_axis, j.y_axis, j.z_axis);
    let cof = Mat3A::from_cols(c1.cross(c2), c2.cross(c0), c0.cross(c1));
    let det = c0.dot(cof.x_axis);
    let sign = if det < 0.0 { -1.0 } else { 1.0 };
    if let (Some(out_n), Some(n)) = (out_n, n) {
        // cof(J) = det(J) J⁻ᵀ: same direction as J⁻ᵀ n up to the sign of det.
        let v = cof * Vec3A::from(n) * sign;
        *out_n = Vec3::from(v.try_normalize().unwrap_or(Vec3A::from(n)));
    }
    if let (Some(out_t), Some(t)) = (out_t, t) {
        let v = j * Vec3A::from(t.truncate());
        let v = v.try_normalize().unwrap_or(Vec3A::from(t.truncate()));
        *out_t = v.extend(t.w * sign);
    }
}

fn validate(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    output: &LatticeOutput,
) -> Result<(), LatticeError> {
    if !binding.matches(lattice) {
        return Err(LatticeError::BindingMismatch);
    }
    let expected = binding.vertex_count();
    let check = |stream: &'static str, got: usize| {
        if got != expected {
            Err(LatticeError::StreamLength {
                stream,
                got,
                expected,
            })
        } else {
            Ok(())
        }
    };
    check("input positions", input.positions.len())?;
    check("output positions", output.positions.len())?;
    if let Some(n) = input.normals {
        check("input normals", n.len())?;
    }
    if let Some(t) = input.tangents {
        check("input tangents", t.len())?;
    }
    if let Some(n) = &output.normals {
        check("output normals", n.len())?;
        if input.normals.is_none() {
            return Err(LatticeError::MissingInput { stream: "normals" });
        }
    }
    if let Some(t) = &output.tangents {
        check("output tangents", t.len())?;
        if input.tangents.is_none() {
            return Err(LatticeError::MissingInput { stream: "tangents" });
        }
    }
    Ok(())
}

/// Deforms vertices `start..start + out.positions.len()` (`start` a multiple of [`BLOCK`]).
fn deform_range(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    start: usize,
    out: LatticeOutput,
    simd: bool,
) {
    debug_assert_eq!(start % BLOCK, 0);
    let inv_lin = lattice.inverse.matrix3;
    let d = &lattice.displacements;
    let LatticeOutput {
        positions,
        mut normals,
        mut tangents,
    } = out;
    let len = positions.len();
    let scalar =
        |o: usize, out_p: &mut Vec3, out_n: Option<&mut Vec3>, out_t: Option<&mut Vec4>| {
            let v = start + o;
            let p = input.positions[v];
            let n = input.normals.map(|n| n[v]);
            let t = input.tangents.map(|t| t[v]);
            if !binding.inside[v] {
                *out_p = p;
                if let (Some(on), Some(n)) = (out_n, n) {
                    *on = n;
                }
                if let (Some(ot), Some(t)) = (out_t, t) {
                    *ot = t;
                }
                return;
            }
            let disp = match &binding.stencils {
                Stencils::Four { .. } => match stencil4(lattice, binding.local[v]) {
                    Some(st) => eval4(d, &st),
                    None => (Vec3A::ZERO, Vec3A::ZERO, Vec3A::ZERO, Vec3A::ZERO),
                },
                Stencils::General { stride, data } => {
                    eval_general(d, lattice.resolution, &data[v * stride..(v + 1) * stride])
                }
            };
            write_vertex(&inv_lin, disp, p, n, t, out_p, out_n, out_t);
        };
    #[cfg(target_arch = "x86_64")]
    let setup = avx2::Setup {
        d,
        res: lattice.resolution,
        bspline: lattice.basis == LatticeBasis::BSpline,
        inv_lin,
    };
    let mut o = 0;
    while o < len {
        let end = (o + BLOCK).min(len);
        #[cfg(target_arch = "x86_64")]
        if simd
            && end - o == BLOCK
            && let Stencils::Four { windows } = &binding.stencils
            && windows[(start + o) / BLOCK] != SCALAR_BLOCK
        {
            let window = windows[(start + o) / BLOCK];
            let v = start + o;
            let blk = avx2::Block {
                local: binding.local[v..v + BLOCK].as_ptr(),
                pos_in: input.positions[v..v + BLOCK].as_ptr(),
                nrm_in: input
                    .normals
                    .map_or(std::ptr::null(), |n| n[v..v + BLOCK].as_ptr()),
                tan_in: input
                    .tangents
                    .map_or(std::ptr::null(), |t| t[v..v + BLOCK].as_ptr()),
                pos_out: positions[o..end].as_mut_ptr(),
                nrm_out: normals
                    .as_deref_mut()
                    .map_or(std::ptr::null_mut(), |n| n[o..end].as_mut_ptr()),
                tan_out: tangents
                    .as_deref_mut()
                    .map_or(std::ptr::null_mut(), |t| t[o..end].as_mut_ptr()),
            };
            // SAFETY: `simd` is only set when the CPU has AVX2+FMA; the slices above
            // are 8 long (validated stream lengths); the window was computed at bind
            // time for this layout (`validate` checked the key) and fits the lattice.
            unsafe { avx2::block(&setup, window, blk) };
            o = end;
            continue;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = simd;
        for i in o..end {
            scalar(
                i,
                &mut positions[i],
                normals.as_deref_mut().map(|s| &mut s[i]),
                tangents.as_deref_mut().map(|s| &mut s[i]),
            );
        }
        o = end;
    }
}

/// Whether to run the SIMD block kernel for `backend` on this CPU.
fn use_simd(backend: Backend) -> bool {
    matches!(backend, Backend::Auto | Backend::Avx2) && crate::simd_available()
}

/// Deforms one mesh's streams by `lattice` through its `binding` (single thread).
///
/// Positions: `out = in + Σ w·d` at the bound location; normals by the inverse-transpose of the
/// Jacobian, tangents by the Jacobian, both renormalised (a vector mapped to zero keeps its
/// input direction). Vertices outside the box are copied unchanged.
pub fn deform(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    output: &mut LatticeOutput,
) -> Result<(), LatticeError> {
    deform_with(lattice, binding, input, output, Backend::Auto)
}

/// [`deform`] on a chosen implementation: [`Backend::Auto`] runs blocks of 8 vertices that
/// share a 4×4×4 window of control points with AVX2+FMA when the CPU has them (the rest, and
/// every vertex on other CPUs, by the scalar path); [`Backend::Scalar`] forces the scalar path,
/// and so does [`Backend::Sse2`] (the lattice has no SSE2 kernel); [`Backend::Avx2`] is `Auto`.
/// The two agree to float rounding (the SIMD path fuses multiply-adds).
pub fn deform_with(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    output: &mut LatticeOutput,
    backend: Backend,
) -> Result<(), LatticeError> {
    run(lattice, binding, input, output, backend, false)
}

/// Parallel [`deform`]: fixed chunks of [`PAR_CHUNK`] vertices on the rayon pool; the result
/// is bit-identical to [`deform`] for any thread count.
pub fn deform_par(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    output: &mut LatticeOutput,
) -> Result<(), LatticeError> {
    deform_par_with(lattice, binding, input, output, Backend::Auto)
}

/// Parallel [`deform_with`] (bit-identical to it for the same backend, any thread count).
pub fn deform_par_with(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    output: &mut LatticeOutput,
    backend: Backend,
) -> Result<(), LatticeError> {
    run(lattice, binding, input, output, backend, true)
}

/// Validates, then deforms on this thread or over fixed chunks on the rayon pool.
fn run(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    output: &mut LatticeOutput,
    backend: Backend,
    parallel: bool,
) -> Result<(), LatticeError> {
    validate(lattice, binding, input, output)?;
    let _span = tracing::trace_span!(
        "lattice_deform",
        vertices = binding.vertex_count(),
        parallel
    )
    .entered();
    let out = LatticeOutput {
        positions: output.positions,
        normals: output.normals.as_deref_mut(),
        tangents: output.tangents.as_deref_mut(),
    };
    let simd = use_simd(backend);
    if parallel {
        split_par(lattice, binding, input, 0, out, simd);
    } else {
        deform_range(lattice, binding, input, 0, out, simd);
    }
    Ok(())
}

/// Recursive fork-join over chunk boundaries (no allocation).
fn split_par(
    lattice: &Lattice,
    binding: &LatticeBinding,
    input: &LatticeInput,
    start: usize,
    out: LatticeOutput,
    simd: bool,
) {
    let len = out.positions.len();
    if len <= PAR_CHUNK {
        deform_range(lattice, binding, input, start, out, simd);
        return;
    }
    let chunks = len.div_ceil(PAR_CHUNK);
    let mid = (chunks / 2) * PAR_CHUNK;
    let LatticeOutput {
        positions,
        normals,
        tangents,
    } = out;
    let (pa, pb) = positions.split_at_mut(mid);
    let (na, nb) = match normals {
        Some(n) => {
            let (a, b) = n.split_at_mut(mid);
            (Some(a), Some(b))
        }
        None => (None, None),
    };
    let (ta, tb) = match tangents {
        Some(t) => {
            let (a, b) = t.split_at_mut(mid);
            (Some(a), Some(b))
        }
        None => (None, None),
    };
    rayon::join(
        || {
            split_par(
                lattice,
                binding,
                input,
                start,
                LatticeOutput {
                    positions: pa,
                    normals: na,
                    tangents: ta,
                },
                simd,
            )
        },
        || {
            split_par(
                lattice,
                binding,
                input,
                start + mid,
                LatticeOutput {
                    positions: pb,
                    normals: nb,
                    tangents: tb,
                },
                simd,
            )
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bspline_weights_partition_of_unity_and_derivative_sum_zero() {
        for t in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let (w, dw) = bspline_weights(t);
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            assert!(dw.iter().sum::<f32>().abs() < 1e-6);
        }
        // Hand values at t = 0: 1/6, 4/6, 1/6, 0.
        let (w, _) = bspline_weights(0.0);
        assert!((w[0] - 1.0 / 6.0).abs() < 1e-7 && (w[1] - 4.0 / 6.0).abs() < 1e-7);
    }

    #[test]
    fn bernstein_hand_values() {
        assert!((bernstein(3, 1, 0.5) - 0.375).abs() < 1e-12);
        assert!((bernstein_deriv(2, 0, 0.25) - (-1.5)).abs() < 1e-12);
    }
}
