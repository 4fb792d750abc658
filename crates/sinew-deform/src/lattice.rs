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
//! [`deform`]).
//!
//! **Binding rule** (the one rule of Sinew, CPU and GPU alike): a point's box coordinates are
//! `s = placement⁻¹ · p` ([`Lattice::inverse_placement`]); the point is **inside** when every
//! coordinate lies in `[−ε, 1 + ε]` with `ε =` [`INSIDE_TOLERANCE`] (so points on the box
//! faces, up to rounding, are inside), and its coordinates are then clamped into `[0, 1]³`.
//! Points **outside the box are left unchanged** (positions, normals and tangents are copied):
//! an FFD only moves what is inside its cage. [`Lattice::bind_coords`] is that rule for one
//! point; [`LatticeBinding`] applies it to every vertex. `sinew-gpu`'s lattice stage either
//! uploads a [`LatticeBinding`]'s coordinates and inside flags or, when it binds on the GPU
//! (to a skinned input), runs the same rule in `shaders/lattice.wgsl`; its tests check the
//! two agree inside, on and outside the box.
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

use glam::{Affine3A, Vec3, Vec3A};

#[cfg(target_arch = "x86_64")]
mod avx2;
mod basis;
mod binding;
mod job;

pub use binding::LatticeBinding;
pub use job::{LatticeInput, LatticeOutput, deform, deform_par, deform_par_with, deform_with};

use basis::{bernstein, eval4, inside, stencil4};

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

    /// The inverse of [`Lattice::placement`]: maps a point to its box coordinates.
    pub fn inverse_placement(&self) -> Affine3A {
        self.inverse
    }

    /// Box coordinates of a point (`[0, 1]³` inside the box).
    pub fn local_coords(&self, p: Vec3) -> Vec3 {
        self.inverse.transform_point3(p)
    }

    /// The binding rule (see the module docs) for one point: its box coordinates clamped into
    /// `[0, 1]³` when it is inside the box (within [`INSIDE_TOLERANCE`]), `None` when it is
    /// outside (the lattice leaves it unchanged).
    pub fn bind_coords(&self, p: Vec3) -> Option<Vec3> {
        inside(self.local_coords(p))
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
