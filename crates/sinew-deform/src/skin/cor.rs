//! Centre-of-rotation (CoR) skinning, Le & Hodgins, "Real-time Skeletal Skinning with
//! Optimized Centers of Rotation" (SIGGRAPH 2016): the bind-time precompute of one centre of
//! rotation per vertex (see `docs/cor.md` for the numbered formulas).
//!
//! - **Similarity** (eq. 1 of `docs/cor.md`): for two weight vectors `a`, `b`,
//!   `s(a, b) = Σ_{j≠k} a_j a_k b_j b_k exp(−(a_j b_k − a_k b_j)² / σ²)` with `σ = 0.1`
//!   ([`COR_SIGMA`]).
//! - **Centre** (eq. 2, the integral over the surface, discretised over triangles as in the
//!   paper, eq. 3): `p*_i = Σ_t s(w_i, w_t) a_t v_t / Σ_t s(w_i, w_t) a_t`, with per triangle
//!   `w_t` the mean of its three vertices' weights, `v_t` its centroid and `a_t` its area.
//! - A vertex whose weights are similar to no triangle (a single influence, or a denominator
//!   below [`COR_MIN_DENOMINATOR`]) keeps its own rest position as the centre: then CoR gives
//!   exactly LBS of that vertex (for one influence, the rigid transform of its joint).
//!
//! **Speed** (the paper's clustering idea, made exact): `s` is a sum over joint pairs, and a
//! pair contributes only where both the vertex and the triangle weight both joints. So the
//! triangles are indexed by the unordered joint pairs they weight (one list per pair, each
//! entry carrying its weights, area and area-weighted centroid), vertices are clustered by
//! identical weight vectors (one centre computed per cluster, the paper's §4.4 clustering with
//! a zero threshold), and each cluster visits only the lists of its own pairs, in parallel on
//! rayon. Accumulation is in `f64`; the result is deterministic (each cluster's sum runs in one
//! fixed order, whatever the thread count).

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::{SkinBinding, SkinError};

/// The similarity kernel's width `σ` (the paper's value, 0.1).
pub const COR_SIGMA: f64 = 0.1;

/// Smallest similarity integral `Σ_t s(w_i, w_t) a_t` that defines a centre (relative to the
/// mesh's total area); below it the vertex keeps its rest position.
pub const COR_MIN_DENOMINATOR: f64 = 1e-12;

/// One triangle's entry in a joint pair's list: its mean weights of the pair's two joints,
/// its area and its area-weighted centroid.
#[derive(Clone, Copy)]
struct PairEntry {
    wj: f64,
    wk: f64,
    area: f64,
    area_centroid: DVec3,
}

/// What [`compute_centres`] did, for logs and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CorStats {
    /// Distinct weight vectors (one centre computed for each).
    pub clusters: usize,
    /// Vertices that kept their rest position (no similar triangle).
    pub fallback_vertices: usize,
    /// Triangle-pair entries indexed.
    pub pair_entries: usize,
}

/// Validates a triangle list against `n` vertices.
fn check_indices(indices: &[u32], n: usize) -> Result<(), SkinError> {
    if !indices.len().is_multiple_of(3) {
        return Err(SkinError::CorIndices { len: indices.len() });
    }
    if let Some((i, &idx)) = indices.iter().enumerate().find(|(_, i)| **i as usize >= n) {
        return Err(SkinError::CorIndexOutOfRange {
            triangle: i / 3,
            index: idx,
            vertex_count: n,
        });
    }
    Ok(())
}

/// The nonzero influences of vertex `v`, sorted by joint (duplicates of one joint merged).
fn sparse_weights(binding: &SkinBinding, v: usize, out: &mut Vec<(u16, f64)>) {
    let k = binding.k;
    out.clear();
    for (&j, &w) in binding.joints[v * k..(v + 1) * k]
        .iter()
        .zip(&binding.weights[v * k..(v + 1) * k])
    {
        if w > 0.0 {
            out.push((j, f64::from(w)));
        }
    }
    merge_sorted(out);
}

/// Sorts by joint and merges equal joints by adding their weights.
fn merge_sorted(out: &mut Vec<(u16, f64)>) {
    out.sort_by_key(|e| e.0);
    let mut w = 0;
    for r in 0..out.len() {
        if w > 0 && out[w - 1].0 == out[r].0 {
            out[w - 1].1 += out[r].1;
        } else {
            out[w] = out[r];
            w += 1;
        }
    }
    out.truncate(w);
}

/// Computes the centre of rotation of every vertex of `binding` over the triangle mesh
/// `positions` + `indices` (the rest pose), as the module docs describe.
///
/// Errors: `positions` not of the binding's vertex count, an index list whose length is not a
/// multiple of 3, or an index not below the vertex count (naming the triangle).
pub fn compute_centres(
    binding: &SkinBinding,
    positions: &[Vec3],
    indices: &[u32],
) -> Result<(Vec<Vec3>, CorStats), SkinError> {
    let n = binding.vertex_count;
    if positions.len() != n {
        return Err(SkinError::LengthMismatch {
            what: "CoR rest positions",
            expected: n,
            found: positions.len(),
        });
    }
    check_indices(indices, n)?;
    let _span =
        tracing::debug_span!("cor_centres", vertices = n, triangles = indices.len() / 3).entered();

    // Triangles: mean weights (sparse), area, centroid; then one entry per weighted pair.
    let mut pairs: Vec<((u16, u16), PairEntry)> = Vec::new();
    let mut tri_w: Vec<(u16, f64)> = Vec::new();
    let mut vw: Vec<(u16, f64)> = Vec::new();
    let mut total_area = 0.0;
    for tri in indices.chunks_exact(3) {
        let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| i as usize);
        let [pa, pb, pc] = [a, b, c].map(|i| positions[i].as_dvec3());
        let area = 0.5 * (pb - pa).cross(pc - pa).length();
        if !(area > 0.0 && area.is_finite()) {
            continue;
        }
        total_area += area;
        let centroid = (pa + pb + pc) / 3.0;
        tri_w.clear();
        for v in [a, b, c] {
            sparse_weights(binding, v, &mut vw);
            tri_w.extend(vw.iter().map(|&(j, w)| (j, w / 3.0)));
        }
        merge_sorted(&mut tri_w);
        for x in 0..tri_w.len() {
            for y in x + 1..tri_w.len() {
                pairs.push((
                    (tri_w[x].0, tri_w[y].0),
                    PairEntry {
                        wj: tri_w[x].1,
                        wk: tri_w[y].1,
                        area,
                        area_centroid: centroid * area,
                    },
                ));
            }
        }
    }
    // CSR by pair (stable sort: entries keep triangle order within a pair).
    pairs.sort_by_key(|e| e.0);
    let mut keys: Vec<(u16, u16)> = Vec::new();
    let mut starts: Vec<usize> = Vec::new();
    for (i, (key, _)) in pairs.iter().enumerate() {
        if keys.last() != Some(key) {
            keys.push(*key);
            starts.push(i);
        }
    }
    starts.push(pairs.len());
    let entries: Vec<PairEntry> = pairs.iter().map(|e| e.1).collect();
    drop(pairs);

    // Clusters of identical weight vectors (the sorted sparse influences, bit for bit).
    let mut cluster_of = vec![0u32; n];
    let mut reps: Vec<usize> = Vec::new();
    {
        let mut seen: std::collections::HashMap<Vec<(u16, u64)>, u32> =
            std::collections::HashMap::new();
        let mut key = Vec::new();
        for (v, slot) in cluster_of.iter_mut().enumerate() {
            sparse_weights(binding, v, &mut vw);
            key.clear();
            key.extend(vw.iter().map(|&(j, w)| (j, w.to_bits())));
            let next = reps.len() as u32;
            let id = *seen.entry(key.clone()).or_insert_with(|| {
                reps.push(v);
                next
            });
            *slot = id;
        }
    }

    let min_den = COR_MIN_DENOMINATOR * total_area.max(f64::MIN_POSITIVE);
    let inv_s2 = 1.0 / (COR_SIGMA * COR_SIGMA);
    let centres_of_clusters: Vec<Option<DVec3>> = reps
        .par_iter()
        .map_init(Vec::new, |wv: &mut Vec<(u16, f64)>, &v| {
            sparse_weights(binding, v, wv);
            let mut num = DVec3::ZERO;
            let mut den = 0.0;
            for x in 0..wv.len() {
                for y in x + 1..wv.len() {
                    let ((j, wij), (kk, wik)) = (wv[x], wv[y]);
                    let Ok(p) = keys.binary_search(&(j, kk)) else {
                        continue;
                    };
                    for e in &entries[starts[p]..starts[p + 1]] {
                        let d = wij * e.wk - wik * e.wj;
                        // Both orders (j, k) and (k, j) of eq. 1: the term is symmetric.
                        let s = 2.0 * wij * wik * e.wj * e.wk * (-d * d * inv_s2).exp();
                        num += e.area_centroid * s;
                        den += e.area * s;
                    }
                }
            }
            (den > min_den).then(|| num / den)
        })
        .collect();

    let mut stats = CorStats {
        clusters: reps.len(),
        fallback_vertices: 0,
        pair_entries: entries.len(),
    };
    let centres = cluster_of
        .iter()
        .zip(positions)
        .map(|(&c, &p)| match centres_of_clusters[c as usize] {
            Some(q) => q.as_vec3(),
            None => {
                stats.fallback_vertices += 1;
                p
            }
        })
        .collect();
    tracing::debug!(?stats, "CoR centres computed");
    Ok((centres, stats))
}
