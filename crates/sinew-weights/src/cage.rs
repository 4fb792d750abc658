//! Binding points to cages: computes mean value or harmonic coordinates and packs them, pruned
//! and renormalised, into a [`CageBinding`] for `sinew_deform::cage`.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use sinew_deform::cage::CageBinding;
use tracing::info_span;

use crate::WeightsError;
use crate::harmonic::HarmonicCoords3;
use crate::mesh::{check_triangles, to_f64_checked};
use crate::mvc::mvc3;

/// Coordinates used for a cage binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CageCoordinates {
    /// 3D mean value coordinates (closed form, any point).
    MeanValue,
    /// Harmonic coordinates on a grid with this many cells along the longest side.
    Harmonic {
        /// Grid resolution.
        resolution: usize,
    },
}

/// Binds `points` to the closed triangle cage (`cage_vertices`, `cage_triangles`), dropping
/// coordinates with `|w| < threshold` and renormalising each row. Points are processed in
/// parallel; the result does not depend on the thread count.
///
/// # Errors
/// [`WeightsError::EmptyCage`], index or finite errors, and cage binding errors.
pub fn bind_cage(
    points: &[Vec3],
    cage_vertices: &[Vec3],
    cage_triangles: &[[u32; 3]],
    coords: CageCoordinates,
    threshold: f64,
) -> Result<CageBinding, WeightsError> {
    let _span = info_span!(
        "bind_cage",
        points = points.len(),
        cage = cage_vertices.len(),
        ?coords
    )
    .entered();
    if cage_vertices.is_empty() || cage_triangles.is_empty() {
        return Err(WeightsError::EmptyCage {
            detail: "no cage vertices or no cage triangles",
        });
    }
    let cv = to_f64_checked(cage_vertices, "cage vertex")?;
    check_triangles(cage_triangles, cv.len(), "cage")?;
    let pts = to_f64_checked(points, "point")?;
    let m = cv.len();
    const CHUNK: usize = 256;
    let harmonic = match coords {
        CageCoordinates::MeanValue => None,
        CageCoordinates::Harmonic { resolution } => Some(HarmonicCoords3::new(
            cage_vertices,
            cage_triangles,
            resolution,
        )?),
    };
    // Per chunk of points: dense rows in a scratch buffer, pruned right away, so memory stays
    // O(chunk × cage) + O(non-zeros).
    let parts: Vec<CageBinding> = pts
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut dense = vec![0.0; chunk.len() * m];
            let mut d = vec![0.0; m];
            let mut u = vec![DVec3::ZERO; m];
            for (p, row) in chunk.iter().zip(dense.chunks_mut(m)) {
                match &harmonic {
                    None => mvc3(&cv, cage_triangles, *p, row, &mut d, &mut u),
                    Some(h) => h.eval(*p, row),
                }
            }
            CageBinding::from_dense_rows(m, &dense, threshold)
        })
        .collect::<Result<_, _>>()?;
    let mut offsets = vec![0u32];
    let mut indices = Vec::new();
    let mut weights = Vec::new();
    for part in &parts {
        for v in 0..part.vertex_count() {
            let (i, w) = part.row(v);
            indices.extend_from_slice(i);
            weights.extend_from_slice(w);
            offsets.push(indices.len() as u32);
        }
    }
    Ok(CageBinding::from_csr(m, offsets, indices, weights)?)
}
