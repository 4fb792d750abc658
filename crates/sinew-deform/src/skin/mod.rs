//! Skinning kernels: linear blend skinning (LBS), dual quaternion skinning (DQS, Kavan et
//! al. 2008) and centre-of-rotation skinning (CoR, Le & Hodgins 2016) over structure-of-arrays
//! vertex streams.
//!
//! Streams: `positions: &[Vec3]`, optional `normals: &[Vec3]`, optional `tangents: &[Vec4]`
//! (xyz + handedness w, kept as is), and a [`SkinBinding`] holding joint indices (`u16`) and
//! weights (`f32`) in fixed groups of K per vertex (any K ≥ 1; zero-weight padding is fine).
//!
//! - **Validation once**: [`SkinBinding::new`] checks lengths, joint indices and weights,
//!   repairs weights by the one rule of [`repair_influences`] (which glTF import and
//!   `sinew weights` run too) and sorts each vertex's influences by
//!   decreasing weight (stable), so the DQS pivot — the heaviest influence, first on ties — is
//!   always slot 0. [`skin`] then only checks stream lengths and the palette length; the inner
//!   loop runs on validated data without bounds checks and allocates nothing.
//! - **LBS**: `v' = Σ w_j M_j v`; normals by the blended matrix's inverse-transpose (its
//!   cofactor matrix, sign-corrected for mirrors), tangents by the blended matrix; both
//!   renormalised.
//! - **DQS**: dual quaternions blended with every real part sign-aligned to the pivot's, then
//!   normalised; points by Kavan's formula, normals and tangents by the blended rotation,
//!   divided by their length before it (a rotation keeps length, so they come out unit to
//!   rounding, and the division does not wait on the blend). When the palette carries scale
//!   or shear (`has_stretch`), the two-phase method is used: the stretches `S_j` are blended
//!   linearly on the rest vertex (normals by the blended stretch's inverse-transpose), then
//!   DQS with the rigid parts `(R_j, t_j)`.
//! - **CoR**: each vertex has a centre of rotation `c` precomputed at bind time from weight
//!   similarity over the mesh's triangles ([`SkinBinding::bind_cor`], module [`cor`]); at run
//!   time the rotation `R` is the DQS one (the sign-aligned blend of the joints' rotation
//!   quaternions, normalised), the translation comes from the LBS transform of the centre:
//!   `v' = R (v − c) + Σ w_j M_j c`; normals and tangents are rotated by `R`. With stretch in
//!   the palette the blended stretch `S = Σ w_j S_j` is applied first: `v' = R S (v − c) +
//!   Σ w_j M_j c` (normals by `S`'s inverse-transpose, then `R`).
//! - **Backends**: on x86-64 with AVX2 and FMA (detected at run time) eight vertices are
//!   processed at a time with 256-bit vectors (on CPUs that also have AVX-512F/VL, the same
//!   kernels built with those features: 32 vector registers, no spills, the same bits;
//!   [`Backend::Avx2`] forces the 16-register build); on other x86-64 CPUs four at a time with SSE2
//!   (part of the x86-64 baseline, so it needs no detection and no `target-cpu` flag); on
//!   other architectures, for K above 32 and for two-phase DQS, a portable scalar path runs.
//!   [`Backend::Sse2`] and [`Backend::Scalar`] force the narrower paths (tests, benchmarks).
//!   The backend is chosen once per call, and every vertex is computed by the same lane-wise
//!   operations wherever it sits, so [`skin_par`] (fixed chunks of [`PAR_CHUNK`] vertices on
//!   rayon) is bit-identical to [`skin`] for the same backend.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod blocks;
pub mod cor;
mod range;
mod repair;
mod scalar;
#[cfg(target_arch = "x86_64")]
mod sse2;

use rayon::prelude::*;
use sinew_math::SkinPalette;

use range::Range;

pub use repair::{RepairReport, WEIGHT_SUM_EPS, repair_influences};

/// Vertices per rayon task in [`skin_par`]; a multiple of the SIMD widths (8 and 4).
pub const PAR_CHUNK: usize = 4096;

/// Errors from binding or skinning.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkinError {
    /// K must be at least 1.
    #[error("skin binding: influences per vertex must be at least 1")]
    NoInfluences,
    /// A stream or array has the wrong length.
    #[error("skin: {what} has length {found}, expected {expected}")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// A joint index is not below the palette length.
    #[error(
        "skin binding: vertex {vertex} influence {slot} uses joint {joint}, but the palette has {palette_len} joints"
    )]
    JointOutOfRange {
        /// Vertex index.
        vertex: usize,
        /// Influence slot within the vertex.
        slot: usize,
        /// The offending joint index.
        joint: u16,
        /// Palette length given at bind time.
        palette_len: usize,
    },
    /// A weight is NaN, infinite or negative.
    #[error(
        "skin binding: vertex {vertex} influence {slot} has weight {weight} (must be finite and non-negative)"
    )]
    BadWeight {
        /// Vertex index.
        vertex: usize,
        /// Influence slot within the vertex.
        slot: usize,
        /// The offending weight.
        weight: f32,
    },
    /// The palette passed to [`skin`] is shorter than the one the binding was validated for.
    #[error("skin: palette has {found} joints, the binding needs {needed}")]
    PaletteTooShort {
        /// Joints the binding was validated against.
        needed: usize,
        /// Joints in the palette.
        found: usize,
    },
    /// CoR skinning was asked of a binding whose centres of rotation were never computed.
    #[error(
        "skin: CoR needs centres of rotation; call SkinBinding::bind_cor (or set_cor_centres) first"
    )]
    CorNotBound,
    /// The CoR precompute's triangle list is not a multiple of 3 long.
    #[error("skin CoR: the index list has length {len}, not a multiple of 3")]
    CorIndices {
        /// Its length.
        len: usize,
    },
    /// A CoR triangle names a vertex that does not exist.
    #[error("skin CoR: triangle {triangle} uses vertex {index}, but the mesh has {vertex_count}")]
    CorIndexOutOfRange {
        /// Triangle index.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// Vertices in the mesh.
        vertex_count: usize,
    },
    /// A given centre of rotation is not finite.
    #[error("skin CoR: centre of vertex {vertex} is not finite ({centre})")]
    CorBadCentre {
        /// Vertex index.
        vertex: usize,
        /// The centre.
        centre: glam::Vec3,
    },
    /// One of input/output has a stream (normals or tangents) the other lacks.
    #[error("skin: {stream} present in only one of input and output")]
    StreamMismatch {
        /// `"normals"` or `"tangents"`.
        stream: &'static str,
    },
}

/// Joint indices and weights, validated once against a palette length; see [`SkinBinding::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct SkinBinding {
    k: usize,
    vertex_count: usize,
    palette_len: usize,
    joints: Vec<u16>,
    weights: Vec<f32>,
    /// `joints × 8`: the SIMD kernels' palette offsets in rows of 8 floats (a dual quaternion
    /// is one row, an `Affine3A` two), so their loads need no shift. Empty off x86-64 and when
    /// a palette of more than [`MAX_SIMD_JOINTS`] joints would overflow `u16` (such bindings
    /// run scalar).
    joint_rows: Vec<u16>,
    /// CoR centres of rotation, one per vertex, once computed ([`SkinBinding::bind_cor`]).
    cor: std::sync::OnceLock<Vec<glam::Vec3>>,
}

/// Largest palette the SIMD paths take (their joint offsets, `joint × 8`, are `u16`).
pub const MAX_SIMD_JOINTS: usize = 8192;

impl SkinBinding {
    /// Validates and prepares `K = influences_per_vertex` joints and weights per vertex.
    ///
    /// Errors: `K = 0`, lengths not equal or not a multiple of K, a joint `≥ palette_len`, a
    /// weight that is NaN, infinite or negative (each naming the vertex and slot).
    /// Repairs: [`repair_influences`] (every vertex rescaled to sum to 1 as exactly as `f32`
    /// allows; all-zero weights bound to joint 0, the skin's root, with weight 1; a `tracing`
    /// warning with the count and first vertex for sums off by more than [`WEIGHT_SUM_EPS`]
    /// and for all-zero vertices). Each vertex's influences are then sorted by decreasing
    /// weight (stable), which leaves the results unchanged and puts the DQS pivot in slot 0.
    pub fn new(
        influences_per_vertex: usize,
        mut joints: Vec<u16>,
        mut weights: Vec<f32>,
        palette_len: usize,
    ) -> Result<Self, SkinError> {
        let k = influences_per_vertex;
        if k == 0 {
            return Err(SkinError::NoInfluences);
        }
        if let Some((idx, &joint)) = joints
            .iter()
            .enumerate()
            .find(|(_, j)| usize::from(**j) >= palette_len)
        {
            return Err(SkinError::JointOutOfRange {
                vertex: idx / k,
                slot: idx % k,
                joint,
                palette_len,
            });
        }
        repair_influences(&mut joints, &mut weights, k)?;
        let n = joints.len() / k;
        let mut order: Vec<(u16, f32)> = Vec::with_capacity(k);
        for v in 0..n {
            let js = &mut joints[v * k..(v + 1) * k];
            let ws = &mut weights[v * k..(v + 1) * k];
            order.clear();
            order.extend(js.iter().copied().zip(ws.iter().copied()));
            // Stable: equal weights keep their order, so "first on ties" is preserved.
            order.sort_by(|a, b| b.1.total_cmp(&a.1));
            for (slot, (j, w)) in order.iter().enumerate() {
                js[slot] = *j;
                ws[slot] = *w;
            }
        }
        // Only the x86-64 SIMD paths read them.
        let joint_rows = if cfg!(target_arch = "x86_64") && palette_len <= MAX_SIMD_JOINTS {
            joints.iter().map(|&j| j * 8).collect()
        } else {
            Vec::new()
        };
        Ok(Self {
            k,
            vertex_count: n,
            palette_len,
            joints,
            weights,
            joint_rows,
            cor: std::sync::OnceLock::new(),
        })
    }

    /// Computes (once; later calls return the cached result) the CoR centres of rotation of
    /// every vertex from the rest mesh `positions` + triangle `indices`
    /// ([`cor::compute_centres`]), which [`SkinMethod::Cor`] needs. Errors name the bad
    /// length or triangle.
    pub fn bind_cor(
        &self,
        positions: &[glam::Vec3],
        indices: &[u32],
    ) -> Result<&[glam::Vec3], SkinError> {
        if let Some(c) = self.cor.get() {
            return Ok(c);
        }
        let (centres, _) = cor::compute_centres(self, positions, indices)?;
        Ok(self.cor.get_or_init(|| centres))
    }

    /// Sets the CoR centres directly (one per vertex, finite), replacing computed ones.
    pub fn set_cor_centres(&mut self, centres: Vec<glam::Vec3>) -> Result<(), SkinError> {
        if centres.len() != self.vertex_count {
            return Err(SkinError::LengthMismatch {
                what: "CoR centres",
                expected: self.vertex_count,
                found: centres.len(),
            });
        }
        if let Some((vertex, &centre)) = centres.iter().enumerate().find(|(_, c)| !c.is_finite()) {
            return Err(SkinError::CorBadCentre { vertex, centre });
        }
        self.cor = std::sync::OnceLock::from(centres);
        Ok(())
    }

    /// The CoR centres of rotation, when computed or set.
    pub fn cor_centres(&self) -> Option<&[glam::Vec3]> {
        self.cor.get().map(Vec::as_slice)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Influences per vertex (K).
    pub fn influences(&self) -> usize {
        self.k
    }

    /// Palette length the joints were validated against.
    pub fn palette_len(&self) -> usize {
        self.palette_len
    }

    /// Joint indices after repair and sorting (K per vertex, heaviest first).
    pub fn joints(&self) -> &[u16] {
        &self.joints
    }

    /// The joints as `path` reads them: indices (scalar) or rows (SIMD).
    fn path_joints(&self, path: Path) -> &[u16] {
        if path == Path::Scalar {
            &self.joints
        } else {
            &self.joint_rows
        }
    }

    /// Weights after repair and sorting (K per vertex, summing to 1, heaviest first).
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }
}

/// Which skinning method to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SkinMethod {
    /// Linear blend skinning.
    Lbs,
    /// Dual quaternion skinning (two-phase when the palette has stretch).
    Dqs,
    /// Centre-of-rotation skinning (Le & Hodgins 2016); the binding needs its centres
    /// ([`SkinBinding::bind_cor`]).
    Cor,
}

impl SkinMethod {
    /// Every method, in menu order.
    pub const ALL: [SkinMethod; 3] = [SkinMethod::Lbs, SkinMethod::Dqs, SkinMethod::Cor];

    /// Whether the method reads the palette's dual quaternions (and, with stretch, its
    /// stretch matrices): DQS and CoR.
    pub fn needs_dual_quats(self) -> bool {
        matches!(self, SkinMethod::Dqs | SkinMethod::Cor)
    }

    /// Short lower-case name (`lbs`, `dqs`, `cor`), as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            SkinMethod::Lbs => "lbs",
            SkinMethod::Dqs => "dqs",
            SkinMethod::Cor => "cor",
        }
    }
}

pub use crate::{Backend, simd_available};

/// Rest vertex streams skinned by [`skin`] (normals unit; tangent w, the handedness, is
/// copied through).
pub type SkinInput<'a> = crate::VertexStreams<'a>;

/// Skinned vertex streams written by [`skin`], each of the input's length: positions, unit
/// normals when the input has normals, tangents (xyz unit, w copied) when it has tangents.
pub type SkinOutput<'a> = crate::VertexStreamsMut<'a>;

/// Which path a call takes, decided once before any chunking. The AVX2 paths carry the
/// token their detection made, which is what lets them reach the kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    Scalar,
    #[cfg(target_arch = "x86_64")]
    Avx2(sinew_math::Avx2Fma),
    /// The AVX2 kernels built with AVX-512F/VL (32 registers; same bits).
    #[cfg(target_arch = "x86_64")]
    Avx2Vl(avx2::vl::Avx512Vl),
    #[cfg(target_arch = "x86_64")]
    Sse2,
}

fn check(
    method: SkinMethod,
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &SkinOutput,
) -> Result<(), SkinError> {
    let n = binding.vertex_count;
    let len = |what, found: usize| {
        if found == n {
            Ok(())
        } else {
            Err(SkinError::LengthMismatch {
                what,
                expected: n,
                found,
            })
        }
    };
    len("input positions", input.positions.len())?;
    len("output positions", output.positions.len())?;
    match (input.normals, output.normals.as_deref()) {
        (Some(a), Some(b)) => {
            len("input normals", a.len())?;
            len("output normals", b.len())?;
        }
        (None, None) => {}
        _ => return Err(SkinError::StreamMismatch { stream: "normals" }),
    }
    match (input.tangents, output.tangents.as_deref()) {
        (Some(a), Some(b)) => {
            len("input tangents", a.len())?;
            len("output tangents", b.len())?;
        }
        (None, None) => {}
        _ => return Err(SkinError::StreamMismatch { stream: "tangents" }),
    }
    if method == SkinMethod::Cor && binding.cor.get().is_none() {
        return Err(SkinError::CorNotBound);
    }
    let p = palette.matrices.len();
    if p < binding.palette_len {
        return Err(SkinError::PaletteTooShort {
            needed: binding.palette_len,
            found: p,
        });
    }
    // LBS reads the matrices alone (a palette computed for it may leave the others empty).
    for (what, found) in [
        ("palette dual quaternions", palette.dual_quats.len()),
        ("palette stretch matrices", palette.stretch.len()),
    ] {
        if method.needs_dual_quats() && found != p {
            return Err(SkinError::LengthMismatch {
                what,
                expected: p,
                found,
            });
        }
    }
    Ok(())
}

fn choose_path(
    backend: Backend,
    method: SkinMethod,
    palette: &SkinPalette,
    binding: &SkinBinding,
) -> Path {
    if backend == Backend::Scalar
        || (method.needs_dual_quats() && palette.has_stretch)
        || binding.palette_len > MAX_SIMD_JOINTS
    {
        return Path::Scalar;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let k = binding.k;
        let auto = backend == Backend::Auto;
        let want_avx2 = auto || backend == Backend::Avx2;
        if auto
            && k <= avx2::MAX_K
            && let Some(cpu) = avx2::vl::Avx512Vl::detect()
        {
            return Path::Avx2Vl(cpu);
        }
        if want_avx2
            && k <= avx2::MAX_K
            && let Some(cpu) = sinew_math::Avx2Fma::detect()
        {
            return Path::Avx2(cpu);
        }
        // CoR has no SSE2 kernel: it runs scalar there.
        if (want_avx2 || backend == Backend::Sse2) && k <= sse2::MAX_K && method != SkinMethod::Cor
        {
            return Path::Sse2;
        }
    }
    Path::Scalar
}

/// Runs the kernel of `path` (the one `r` was built for) over `r`: the kernels take the
/// path's token and the validated range, so this needs no `unsafe`.
fn run_range(path: Path, r: Range) {
    match path {
        Path::Scalar => scalar::run(r),
        #[cfg(target_arch = "x86_64")]
        Path::Avx2(cpu) => avx2::run(cpu, r),
        #[cfg(target_arch = "x86_64")]
        Path::Avx2Vl(cpu) => avx2::vl::run(cpu, r),
        #[cfg(target_arch = "x86_64")]
        Path::Sse2 => sse2::run((), r),
    }
}

/// Skins all vertices on the calling thread (backend chosen automatically).
pub fn skin(
    method: SkinMethod,
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    skin_with(Backend::Auto, method, binding, palette, input, output)
}

/// [`skin`] with an explicit backend.
pub fn skin_with(
    backend: Backend,
    method: SkinMethod,
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    check(method, binding, palette, input, output)?;
    let _span = tracing::trace_span!("skin", ?method, vertices = binding.vertex_count).entered();
    let path = choose_path(backend, method, palette, binding);
    run_range(
        path,
        Range::new(
            path,
            method,
            binding,
            palette,
            input,
            0,
            output.positions,
            output.normals.as_deref_mut(),
            output.tangents.as_deref_mut(),
        ),
    );
    Ok(())
}

/// Skins on the rayon pool in fixed chunks of [`PAR_CHUNK`] vertices; bit-identical to [`skin`].
pub fn skin_par(
    method: SkinMethod,
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    skin_par_with(Backend::Auto, method, binding, palette, input, output)
}

/// [`skin_par`] with an explicit backend.
pub fn skin_par_with(
    backend: Backend,
    method: SkinMethod,
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    check(method, binding, palette, input, output)?;
    let _span =
        tracing::trace_span!("skin_par", ?method, vertices = binding.vertex_count).entered();
    let path = choose_path(backend, method, palette, binding);
    let n = binding.vertex_count;
    let chunks = n.div_ceil(PAR_CHUNK);
    let mut nrm_out = output
        .normals
        .as_deref_mut()
        .map(|s| s.chunks_mut(PAR_CHUNK));
    let mut tan_out = output
        .tangents
        .as_deref_mut()
        .map(|s| s.chunks_mut(PAR_CHUNK));
    // One small vector of chunk views per call (not per vertex).
    let mut tasks = Vec::with_capacity(chunks);
    for (c, pos_out) in output.positions.chunks_mut(PAR_CHUNK).enumerate() {
        tasks.push(Range::new(
            path,
            method,
            binding,
            palette,
            input,
            c * PAR_CHUNK,
            pos_out,
            nrm_out.as_mut().and_then(|it| it.next()),
            tan_out.as_mut().and_then(|it| it.next()),
        ));
    }
    tasks.into_par_iter().for_each(|r| run_range(path, r));
    Ok(())
}

/// Linear blend skinning on one thread: shorthand for `skin(SkinMethod::Lbs, ..)`.
pub fn lbs(
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    skin(SkinMethod::Lbs, binding, palette, input, output)
}

/// Centre-of-rotation skinning on one thread: shorthand for `skin(SkinMethod::Cor, ..)`.
pub fn cor(
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    skin(SkinMethod::Cor, binding, palette, input, output)
}

/// Dual quaternion skinning on one thread: shorthand for `skin(SkinMethod::Dqs, ..)`.
pub fn dqs(
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    output: &mut SkinOutput,
) -> Result<(), SkinError> {
    skin(SkinMethod::Dqs, binding, palette, input, output)
}
