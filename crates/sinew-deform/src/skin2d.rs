//! 2D skinned warps: handles carry 2D rigid or affine transforms, blended per vertex by weights
//! (e.g. bounded biharmonic weights over a triangulated image) — the mesh-based alternative to
//! moving least squares.
//!
//! - [`Skin2dMethod::Lbs`]: `v' = Σ_j w_j A_j v` (2D linear blend skinning).
//! - [`Skin2dMethod::Dcs`]: dual complex numbers, the planar sub-algebra of dual quaternions:
//!   a rigid motion (rotation θ, translation t) is `real = (cos θ/2, sin θ/2)`,
//!   `dual = ½ (w t_x + s t_y, w t_y − s t_x)` with `(w, s) = real`. Blending aligns each
//!   `real` to the hemisphere of the heaviest-weighted handle's (ties: the first), sums and
//!   divides by `|real|` (the dual part is always orthogonal to the real part in the plane, so
//!   no further projection is needed). As in 3D DQS, handles with scale/shear are two-phase:
//!   the polar stretch `S_j` (`A_j = R_j S_j`) is blended linearly on the rest vertex, then the
//!   rigid parts by DCS.
//! - [`warp_image_mesh`]: resamples an image through a deformed triangle mesh (each deformed
//!   triangle is rasterised by [`crate::raster`] and sampled bilinearly at the matching rest
//!   position).
//!
//! Kernels are plain functions over slices: validated once, allocation-free, deterministic.

use glam::{Affine2, Mat2, Vec2};

use crate::raster::{Triangle, for_each_span};
use crate::skin::SkinError;

/// Errors of the 2D skinning kernels.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Skin2dError {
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
    /// A handle index is out of range.
    #[error("vertex {vertex}: handle {handle} out of range ({count} handles)")]
    HandleOutOfRange {
        /// Vertex.
        vertex: usize,
        /// Handle index.
        handle: u16,
        /// Handle count.
        count: usize,
    },
    /// A weight is NaN, infinite or negative.
    #[error("vertex {vertex}: weight {slot} is {value} (must be finite and ≥ 0)")]
    BadWeight {
        /// Vertex.
        vertex: usize,
        /// Slot within the group.
        slot: usize,
        /// Value.
        value: f32,
    },
    /// Influences per vertex is 0.
    #[error("influences per vertex must be ≥ 1")]
    ZeroInfluences,
    /// A triangle references a missing vertex.
    #[error("triangle {triangle} references vertex {vertex} ({count} vertices)")]
    TriangleOutOfRange {
        /// Triangle.
        triangle: usize,
        /// Vertex index.
        vertex: u32,
        /// Vertex count.
        count: usize,
    },
}

/// Validated per-vertex influences: `influences` handle indices and weights per vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct Skin2dBinding {
    k: usize,
    handles: Vec<u16>,
    weights: Vec<f32>,
    handle_count: usize,
}

impl Skin2dBinding {
    /// Validates and stores influences, repaired by the one rule of
    /// [`crate::skin::repair_influences`]: every row is rescaled to sum to 1 (a `tracing`
    /// warning with the count when some were off by more than
    /// [`crate::skin::WEIGHT_SUM_EPS`]); an all-zero row is bound to handle 0 with weight 1
    /// (warning).
    ///
    /// # Errors
    /// Zero K, length mismatch, out-of-range handle, negative or non-finite weight.
    pub fn new(
        influences: usize,
        mut handles: Vec<u16>,
        mut weights: Vec<f32>,
        handle_count: usize,
    ) -> Result<Self, Skin2dError> {
        if influences == 0 {
            return Err(Skin2dError::ZeroInfluences);
        }
        if handles.len() != weights.len() || !handles.len().is_multiple_of(influences) {
            return Err(Skin2dError::LengthMismatch {
                what: "handle indices vs weights (K per vertex)",
                expected: weights.len(),
                got: handles.len(),
            });
        }
        if let Some(i) = handles.iter().position(|&h| h as usize >= handle_count) {
            return Err(Skin2dError::HandleOutOfRange {
                vertex: i / influences,
                handle: handles[i],
                count: handle_count,
            });
        }
        crate::skin::repair_influences(&mut handles, &mut weights, influences).map_err(
            |e| match e {
                SkinError::BadWeight {
                    vertex,
                    slot,
                    weight,
                } => Skin2dError::BadWeight {
                    vertex,
                    slot,
                    value: weight,
                },
                SkinError::LengthMismatch {
                    what,
                    expected,
                    found,
                } => Skin2dError::LengthMismatch {
                    what,
                    expected,
                    got: found,
                },
                // NoInfluences (checked above; repair_influences returns no other error).
                _ => Skin2dError::ZeroInfluences,
            },
        )?;
        Ok(Self {
            k: influences,
            handles,
            weights,
            handle_count,
        })
    }

    /// Vertex count.
    pub fn vertex_count(&self) -> usize {
        self.handles.len() / self.k
    }

    /// Influences per vertex.
    pub fn influences(&self) -> usize {
        self.k
    }

    /// Handle count the binding was validated against.
    pub fn handle_count(&self) -> usize {
        self.handle_count
    }
}

/// Blending method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Skin2dMethod {
    /// Linear blend of the affine transforms.
    Lbs,
    /// Dual complex number blending of the rigid parts (two-phase for stretch).
    Dcs,
}

/// A planar rigid motion as a unit dual complex number (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DualComplex {
    /// `(cos θ/2, sin θ/2)`.
    pub real: Vec2,
    /// Translation part.
    pub dual: Vec2,
}

impl DualComplex {
    /// Identity.
    pub const IDENTITY: Self = Self {
        real: Vec2::X,
        dual: Vec2::ZERO,
    };

    /// From a rotation angle and translation.
    pub fn from_angle_translation(theta: f32, t: Vec2) -> Self {
        let (s, w) = (0.5 * theta).sin_cos();
        Self {
            real: Vec2::new(w, s),
            dual: 0.5 * Vec2::new(w * t.x + s * t.y, w * t.y - s * t.x),
        }
    }

    /// Rotation angle and translation.
    pub fn to_angle_translation(&self) -> (f32, Vec2) {
        let (w, s) = (self.real.x, self.real.y);
        let t = 2.0
            * Vec2::new(
                w * self.dual.x - s * self.dual.y,
                w * self.dual.y + s * self.dual.x,
            );
        (2.0 * s.atan2(w), t)
    }

    /// Applies the motion to a point (assumes unit `real`).
    pub fn transform_point(&self, p: Vec2) -> Vec2 {
        let (w, s) = (self.real.x, self.real.y);
        let (c, sn) = (w * w - s * s, 2.0 * w * s);
        let t = 2.0
            * Vec2::new(
                w * self.dual.x - s * self.dual.y,
                w * self.dual.y + s * self.dual.x,
            );
        Vec2::new(c * p.x - sn * p.y, sn * p.x + c * p.y) + t
    }
}

/// Polar decomposition of a 2D linear map `m = R(θ) S` (`S` symmetric when `det m > 0`).
/// Returns `(θ, S)`.
pub fn polar2(m: Mat2) -> (f32, Mat2) {
    let (a, c) = (m.x_axis.x, m.x_axis.y);
    let (b, d) = (m.y_axis.x, m.y_axis.y);
    let theta = (c - b).atan2(a + d);
    let r_t = Mat2::from_angle(-theta);
    (theta, r_t * m)
}

/// Skins `rest` into `out` with per-handle transforms (handle space → deformed space).
///
/// # Errors
/// Length mismatches between `rest`, `out`, the binding and `transforms`.
pub fn skin2d(
    method: Skin2dMethod,
    binding: &Skin2dBinding,
    transforms: &[Affine2],
    rest: &[Vec2],
    out: &mut [Vec2],
) -> Result<(), Skin2dError> {
    let n = binding.vertex_count();
    if rest.len() != n || out.len() != n {
        return Err(Skin2dError::LengthMismatch {
            what: "rest/out positions vs binding vertices",
            expected: n,
            got: if rest.len() != n {
                rest.len()
            } else {
                out.len()
            },
        });
    }
    if transforms.len() != binding.handle_count {
        return Err(Skin2dError::LengthMismatch {
            what: "transforms vs handle count",
            expected: binding.handle_count,
            got: transforms.len(),
        });
    }
    let k = binding.k;
    match method {
        Skin2dMethod::Lbs => {
            for v in 0..n {
                let mut m = Mat2::ZERO;
                let mut t = Vec2::ZERO;
                for s in 0..k {
                    let (h, w) = (
                        binding.handles[v * k + s] as usize,
                        binding.weights[v * k + s],
                    );
                    m += transforms[h].matrix2 * w;
                    t += transforms[h].translation * w;
                }
                out[v] = m * rest[v] + t;
            }
        }
        Skin2dMethod::Dcs => {
            for v in 0..n {
                let g = v * k..(v + 1) * k;
                let ws = &binding.weights[g.clone()];
                let hs = &binding.handles[g];
                let mut pivot = 0;
                for s in 1..k {
                    if ws[s] > ws[pivot] {
                        pivot = s;
                    }
                }
                let (tp, _) = polar2(transforms[hs[pivot] as usize].matrix2);
                let rp = Vec2::new((0.5 * tp).cos(), (0.5 * tp).sin());
                let mut real = Vec2::ZERO;
                let mut dual = Vec2::ZERO;
                let mut stretch = Mat2::ZERO;
                for s in 0..k {
                    let a = transforms[hs[s] as usize];
                    let (theta, sm) = polar2(a.matrix2);
                    let dc = DualComplex::from_angle_translation(theta, a.translation);
                    let sign = if dc.real.dot(rp) < 0.0 { -1.0 } else { 1.0 };
                    real += dc.real * (ws[s] * sign);
                    dual += dc.dual * (ws[s] * sign);
                    stretch += sm * ws[s];
                }
                let len = real.length();
                let dc = if len > 1e-12 {
                    DualComplex {
                        real: real / len,
                        dual: dual / len,
                    }
                } else {
                    DualComplex::IDENTITY
                };
                out[v] = dc.transform_point(stretch * rest[v]);
            }
        }
    }
    Ok(())
}

/// Resamples `src` (RGBA8, `src_w × src_h`) into `dst` (`dst_w × dst_h`) through a deformed
/// triangle mesh. Positions are in pixels with pixel `(x, y)` centred at `(x + ½, y + ½)`.
/// Every pixel centre a deformed triangle covers by [`crate::raster`]'s half-open rule (so a
/// centre on an edge two triangles share is written once, by one of them) takes the bilinear
/// sample of `src` at the same barycentric point of the rest triangle; uncovered pixels are
/// left untouched (callers clear `dst` first). Triangles are drawn in order (later ones win
/// where a fold overlaps).
///
/// # Errors
/// Length mismatches, out-of-range triangle indices.
#[allow(clippy::too_many_arguments)]
pub fn warp_image_mesh(
    src: &[u8],
    src_w: usize,
    src_h: usize,
    rest: &[Vec2],
    deformed: &[Vec2],
    triangles: &[[u32; 3]],
    dst: &mut [u8],
    dst_w: usize,
    dst_h: usize,
) -> Result<(), Skin2dError> {
    if src.len() != src_w * src_h * 4 {
        return Err(Skin2dError::LengthMismatch {
            what: "source RGBA bytes",
            expected: src_w * src_h * 4,
            got: src.len(),
        });
    }
    if dst.len() != dst_w * dst_h * 4 {
        return Err(Skin2dError::LengthMismatch {
            what: "destination RGBA bytes",
            expected: dst_w * dst_h * 4,
            got: dst.len(),
        });
    }
    if rest.len() != deformed.len() {
        return Err(Skin2dError::LengthMismatch {
            what: "deformed vs rest positions",
            expected: rest.len(),
            got: deformed.len(),
        });
    }
    for (t, tri) in triangles.iter().enumerate() {
        for &v in tri {
            if v as usize >= rest.len() {
                return Err(Skin2dError::TriangleOutOfRange {
                    triangle: t,
                    vertex: v,
                    count: rest.len(),
                });
            }
        }
    }
    if src_w == 0 || src_h == 0 {
        return Ok(());
    }
    let sample = |p: Vec2, out: &mut [u8]| {
        let x = p.x.clamp(0.0, (src_w - 1) as f32);
        let y = p.y.clamp(0.0, (src_h - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(src_w - 1), (y0 + 1).min(src_h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        for c in 0..4 {
            let g = |xx: usize, yy: usize| src[(yy * src_w + xx) * 4 + c] as f32;
            let v = g(x0, y0) * (1.0 - fx) * (1.0 - fy)
                + g(x1, y0) * fx * (1.0 - fy)
                + g(x0, y1) * (1.0 - fx) * fy
                + g(x1, y1) * fx * fy;
            out[c] = v.round().clamp(0.0, 255.0) as u8;
        }
    };
    // This function's pixel centres are at +½; the rasteriser's at integers.
    let half = Vec2::splat(0.5);
    for tri in triangles {
        let t = Triangle::new(
            tri.map(|v| deformed[v as usize] - half),
            tri.map(|v| rest[v as usize] - half),
        );
        for_each_span(std::slice::from_ref(&t), dst_w, dst_h, |y, xs, xe, t| {
            for x in xs..=xe {
                let q = t.rest_of(Vec2::new(x as f32, y as f32));
                let o = (y * dst_w + x) * 4;
                sample(q, &mut dst[o..o + 4]);
            }
        });
    }
    Ok(())
}
