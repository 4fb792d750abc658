//! Cage deformation: each mesh vertex is a fixed combination of the cage's vertices,
//! `x_v = Σ_i w_vi c_i`, with coordinates `w` computed once at bind time (mean value or
//! harmonic coordinates, by `sinew-weights`) and stored sparse. Per frame the deformer is one
//! sparse matrix × cage-vertex product.
//!
//! This module does not compute coordinates (it must not depend on `sinew-weights`); it takes
//! them precomputed, as dense rows to prune ([`CageBinding::from_dense_rows`]) or as CSR
//! ([`CageBinding::from_csr`]).
//!
//! Pruning: coordinates with `|w| < threshold` are dropped and each row is renormalised to sum
//! to 1 (partition of unity is kept, so translating the cage translates the mesh exactly; linear
//! precision is perturbed by at most the dropped weight times the cage size).

use glam::Vec3;
use rayon::prelude::*;

/// Errors of the cage deformer.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CageError {
    /// The cage has no vertices.
    #[error("cage is empty (0 vertices)")]
    EmptyCage,
    /// A coordinate refers to a cage vertex that does not exist.
    #[error("vertex {vertex}: cage index {index} out of range ({cage_vertices} cage vertices)")]
    IndexOutOfRange {
        /// Mesh vertex.
        vertex: usize,
        /// Offending cage index.
        index: u32,
        /// Cage vertex count.
        cage_vertices: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex}: coordinate {slot} is not finite")]
    NonFinite {
        /// Mesh vertex.
        vertex: usize,
        /// Entry within its row.
        slot: usize,
    },
    /// A row's kept coordinates sum to (almost) zero, so it cannot be renormalised.
    #[error("vertex {vertex}: coordinates sum to {sum}, cannot normalise")]
    ZeroSum {
        /// Mesh vertex.
        vertex: usize,
        /// The sum.
        sum: f64,
    },
    /// Slice lengths disagree.
    #[error("{what}: expected {expected}, got {got}")]
    LengthMismatch {
        /// Which slice.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The CSR offsets are not monotone or do not cover the entries.
    #[error("malformed CSR offsets: {0}")]
    BadOffsets(String),
}

/// Sparse cage coordinates: row `v` holds `(cage index, weight)` pairs for mesh vertex `v`.
#[derive(Clone, Debug, PartialEq)]
pub struct CageBinding {
    cage_vertex_count: usize,
    offsets: Vec<u32>,
    indices: Vec<u32>,
    weights: Vec<f32>,
}

impl CageBinding {
    /// Builds a binding from dense rows (`vertices × cage_vertex_count`, row-major, `f64`),
    /// dropping `|w| < threshold` and renormalising each row.
    ///
    /// # Errors
    /// [`CageError::EmptyCage`], [`CageError::LengthMismatch`] (not a multiple of the cage
    /// size), [`CageError::NonFinite`], [`CageError::ZeroSum`].
    pub fn from_dense_rows(
        cage_vertex_count: usize,
        rows: &[f64],
        threshold: f64,
    ) -> Result<Self, CageError> {
        if cage_vertex_count == 0 {
            return Err(CageError::EmptyCage);
        }
        if !rows.len().is_multiple_of(cage_vertex_count) {
            return Err(CageError::LengthMismatch {
                what: "dense cage coordinates (multiple of the cage vertex count)",
                expected: rows.len() / cage_vertex_count * cage_vertex_count,
                got: rows.len(),
            });
        }
        let n = rows.len() / cage_vertex_count;
        let mut offsets = Vec::with_capacity(n + 1);
        let mut indices = Vec::new();
        let mut weights = Vec::new();
        offsets.push(0u32);
        for v in 0..n {
            let row = &rows[v * cage_vertex_count..(v + 1) * cage_vertex_count];
            if let Some(slot) = row.iter().position(|w| !w.is_finite()) {
                return Err(CageError::NonFinite { vertex: v, slot });
            }
            let start = indices.len();
            let mut sum = 0.0f64;
            for (i, &w) in row.iter().enumerate() {
                if w.abs() >= threshold {
                    indices.push(i as u32);
                    weights.push(w);
                    sum += w;
                }
            }
            if sum.abs() < 1e-9 {
                return Err(CageError::ZeroSum { vertex: v, sum });
            }
            for w in &mut weights[start..] {
                *w /= sum;
            }
            offsets.push(indices.len() as u32);
        }
        Ok(Self {
            cage_vertex_count,
            offsets,
            indices,
            weights: weights.into_iter().map(|w| w as f32).collect(),
        })
    }

    /// Builds a binding from CSR arrays (`offsets` has `vertices + 1` entries). Rows are used as
    /// given (not renormalised).
    ///
    /// # Errors
    /// Empty cage, malformed offsets, out-of-range indices, non-finite weights.
    pub fn from_csr(
        cage_vertex_count: usize,
        offsets: Vec<u32>,
        indices: Vec<u32>,
        weights: Vec<f32>,
    ) -> Result<Self, CageError> {
        if cage_vertex_count == 0 {
            return Err(CageError::EmptyCage);
        }
        if indices.len() != weights.len() {
            return Err(CageError::LengthMismatch {
                what: "cage weights (one per index)",
                expected: indices.len(),
                got: weights.len(),
            });
        }
        if offsets.first() != Some(&0) || offsets.last().map(|&o| o as usize) != Some(indices.len())
        {
            return Err(CageError::BadOffsets(format!(
                "must start at 0 and end at {} entries",
                indices.len()
            )));
        }
        for v in 0..offsets.len() - 1 {
            let (a, b) = (offsets[v] as usize, offsets[v + 1] as usize);
            if a > b {
                return Err(CageError::BadOffsets(format!("row {v} decreases")));
            }
            for s in a..b {
                if indices[s] as usize >= cage_vertex_count {
                    return Err(CageError::IndexOutOfRange {
                        vertex: v,
                        index: indices[s],
                        cage_vertices: cage_vertex_count,
                    });
                }
                if !weights[s].is_finite() {
                    return Err(CageError::NonFinite {
                        vertex: v,
                        slot: s - a,
                    });
                }
            }
        }
        Ok(Self {
            cage_vertex_count,
            offsets,
            indices,
            weights,
        })
    }

    /// Number of bound mesh vertices.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Number of cage vertices the binding expects.
    pub fn cage_vertex_count(&self) -> usize {
        self.cage_vertex_count
    }

    /// Stored coordinates (non-zeros).
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// Row `v` as `(cage indices, weights)`.
    pub fn row(&self, v: usize) -> (&[u32], &[f32]) {
        let (a, b) = (self.offsets[v] as usize, self.offsets[v + 1] as usize);
        (&self.indices[a..b], &self.weights[a..b])
    }

    fn check(&self, cage: &[Vec3], out: &[Vec3]) -> Result<(), CageError> {
        if cage.len() != self.cage_vertex_count {
            return Err(CageError::LengthMismatch {
                what: "cage positions",
                expected: self.cage_vertex_count,
                got: cage.len(),
            });
        }
        if out.len() != self.vertex_count() {
            return Err(CageError::LengthMismatch {
                what: "output positions",
                expected: self.vertex_count(),
                got: out.len(),
            });
        }
        Ok(())
    }
}

#[inline]
fn deform_row(b: &CageBinding, cage: &[Vec3], v: usize) -> Vec3 {
    let (idx, w) = b.row(v);
    let mut acc = Vec3::ZERO;
    for (&i, &wi) in idx.iter().zip(w) {
        acc += cage[i as usize] * wi;
    }
    acc
}

/// Deforms: `out[v] = Σ_i w_vi cage[i]` (single thread, allocation-free).
///
/// # Errors
/// [`CageError::LengthMismatch`] when `cage` or `out` has the wrong length.
pub fn deform(binding: &CageBinding, cage: &[Vec3], out: &mut [Vec3]) -> Result<(), CageError> {
    binding.check(cage, out)?;
    for (v, o) in out.iter_mut().enumerate() {
        *o = deform_row(binding, cage, v);
    }
    Ok(())
}

/// Same as [`deform`] on rayon in fixed chunks of 4096 vertices; bit-identical to it (each
/// vertex is computed by the same sequence of operations).
///
/// # Errors
/// As [`deform`].
pub fn deform_par(binding: &CageBinding, cage: &[Vec3], out: &mut [Vec3]) -> Result<(), CageError> {
    binding.check(cage, out)?;
    out.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
        for (k, o) in chunk.iter_mut().enumerate() {
            *o = deform_row(binding, cage, c * 4096 + k);
        }
    });
    Ok(())
}

/// A cage deformer in the deformer stack: holds the binding and the rest cage, and deforms
/// from a posed cage. Like the lattice deformer it maps rest positions to deformed ones, so it
/// can follow skinning or morphs that were applied to the cage.
#[derive(Clone, Debug)]
pub struct CageDeformer {
    /// The coordinates.
    pub binding: CageBinding,
    /// The cage in its rest pose (the pose the coordinates were computed for).
    pub rest_cage: Vec<Vec3>,
}

impl CageDeformer {
    /// Creates a deformer.
    ///
    /// # Errors
    /// [`CageError::LengthMismatch`] if the rest cage does not match the binding.
    pub fn new(binding: CageBinding, rest_cage: Vec<Vec3>) -> Result<Self, CageError> {
        if rest_cage.len() != binding.cage_vertex_count() {
            return Err(CageError::LengthMismatch {
                what: "rest cage",
                expected: binding.cage_vertex_count(),
                got: rest_cage.len(),
            });
        }
        Ok(Self { binding, rest_cage })
    }

    /// Deforms with the posed cage into `out` (allocation-free, parallel, deterministic).
    ///
    /// # Errors
    /// As [`deform`].
    pub fn apply(&self, posed_cage: &[Vec3], out: &mut [Vec3]) -> Result<(), CageError> {
        deform_par(&self.binding, posed_cage, out)
    }
}
