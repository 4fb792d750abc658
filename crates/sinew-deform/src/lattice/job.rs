//! The deform job: validation, the per-vertex scalar path and the AVX2 block dispatch, and the
//! fixed-chunk parallel split.

use glam::{Mat3A, Vec3, Vec3A, Vec4};

#[cfg(target_arch = "x86_64")]
use super::avx2;
use super::basis::{eval_general, eval4, stencil4};
use super::binding::Stencils;
use super::{BLOCK, Lattice, LatticeBasis, LatticeBinding, LatticeError, PAR_CHUNK, SCALAR_BLOCK};
use crate::Backend;

/// Input vertex streams, in the lattice's space; each present stream must have the binding's
/// vertex count.
pub type LatticeInput<'a> = crate::VertexStreams<'a>;

/// Output vertex streams (the binding's vertex count): deformed positions, renormalised normals
/// (needs input normals), renormalised tangents with w flipped where the deformation inverts
/// orientation (needs input tangents).
pub type LatticeOutput<'a> = crate::VertexStreamsMut<'a>;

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
