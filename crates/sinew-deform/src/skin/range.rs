//! [`Range`]: one contiguous run of vertices, inputs and outputs aligned, as the kernels trust
//! it. Its fields are private and [`Range::new`] checks everything the SIMD kernels' unchecked
//! loads and stores rely on, so holding one is the proof; the kernels open it with
//! [`Range::into_parts`].

use glam::{Vec3, Vec4};
use sinew_math::SkinPalette;

use super::{Path, SkinBinding, SkinInput, SkinMethod};

/// A validated run of vertices; see the module docs.
pub(crate) struct Range<'a> {
    parts: Parts<'a>,
    /// Whether `parts.joints` holds joint rows (`joint × 8`, for the SIMD paths) rather than
    /// joint indices (the scalar path).
    rows: bool,
}

/// The opened [`Range`]: every stream holds `pos_in.len()` vertices (`k` influences each in
/// `joints` and `weights`), every joint is below the palette length (as an index or a row,
/// see [`Range::rows`]), and the palette holds what `method` reads.
pub(crate) struct Parts<'a> {
    pub method: SkinMethod,
    pub palette: &'a SkinPalette,
    pub k: usize,
    /// Joint indices for the scalar path, joint rows (`joint × 8`, see
    /// [`SkinBinding::joint_rows`]) for the SIMD paths.
    pub joints: &'a [u16],
    pub weights: &'a [f32],
    /// CoR centres of rotation (one per vertex) for [`SkinMethod::Cor`], empty otherwise.
    pub centres: &'a [Vec3],
    pub pos_in: &'a [Vec3],
    pub nrm_in: Option<&'a [Vec3]>,
    pub tan_in: Option<&'a [Vec4]>,
    pub pos_out: &'a mut [Vec3],
    pub nrm_out: Option<&'a mut [Vec3]>,
    pub tan_out: Option<&'a mut [Vec4]>,
}

impl<'a> Range<'a> {
    /// Vertices `first..first + pos_out.len()` of `binding` and `input`, into output streams
    /// already cut to that run, for `path` (which decides joint indices or rows).
    ///
    /// Panics when a stream is too short or of another length, when the palette is shorter
    /// than the binding needs, or when a SIMD path gets more than [`super::blocks::MAX_K`]
    /// influences or a palette too long for joint rows: all of which `skin::check` and
    /// `choose_path` rule out first, with errors.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        path: Path,
        method: SkinMethod,
        binding: &'a SkinBinding,
        palette: &'a SkinPalette,
        input: &SkinInput<'a>,
        first: usize,
        pos_out: &'a mut [Vec3],
        nrm_out: Option<&'a mut [Vec3]>,
        tan_out: Option<&'a mut [Vec4]>,
    ) -> Self {
        let k = binding.k;
        let end = first + pos_out.len();
        let rows = path != Path::Scalar;
        #[cfg(target_arch = "x86_64")]
        assert!(
            !rows || k <= super::blocks::MAX_K,
            "skin range: K above the SIMD limit"
        );
        let p = binding.palette_len;
        assert!(
            palette.matrices.len() >= p
                && (method == SkinMethod::Lbs || palette.dual_quats.len() >= p),
            "skin range: palette shorter than the binding"
        );
        let centres: &[Vec3] = if method == SkinMethod::Cor {
            &binding.cor.get().expect("skin range: CoR without centres")[first..end]
        } else {
            &[]
        };
        assert!(
            !(palette.has_stretch && method != SkinMethod::Lbs) || palette.stretch.len() >= p,
            "skin range: palette shorter than the binding"
        );
        let n = pos_out.len();
        assert!(nrm_out.as_ref().is_none_or(|s| s.len() == n));
        assert!(tan_out.as_ref().is_none_or(|s| s.len() == n));
        // Checked slicing: every input stream then has exactly n vertices (k values each),
        // and the joints are the binding's (validated below its palette length).
        let parts = Parts {
            method,
            palette,
            k,
            joints: &binding.path_joints(path)[first * k..end * k],
            weights: &binding.weights[first * k..end * k],
            centres,
            pos_in: &input.positions[first..end],
            nrm_in: input.normals.map(|s| &s[first..end]),
            tan_in: input.tangents.map(|s| &s[first..end]),
            pos_out,
            nrm_out,
            tan_out,
        };
        Range { parts, rows }
    }

    /// Whether the joints are joint rows (`joint × 8`, the SIMD paths) rather than indices.
    pub(crate) fn rows(&self) -> bool {
        self.rows
    }

    /// The streams, for a kernel to run over.
    pub(crate) fn into_parts(self) -> Parts<'a> {
        self.parts
    }
}
