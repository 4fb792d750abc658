//! Morph targets (blend shapes): `v' = v + Σ_i w_i · Δv_i` for positions, normals and tangents,
//! applied before skinning (glTF 2.0 §3.7.2.2). Targets are validated once into [`MorphTargets`];
//! [`morph`] then runs over slices without allocating and skips targets whose weight is zero.
//! Normals and tangent directions are renormalised after the sum, as glTF recommends.

use glam::Vec3;

/// Errors of the morph deformer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MorphError {
    /// A target's delta stream has the wrong length.
    #[error(
        "morph target {target}: {stream} has {len} deltas, expected {expected} (one per vertex)"
    )]
    TargetLength {
        /// Target index.
        target: usize,
        /// Stream name ("positions", "normals", "tangents").
        stream: &'static str,
        /// Length found.
        len: usize,
        /// Vertex count.
        expected: usize,
    },
    /// A delta is NaN or infinite.
    #[error("morph target {target}: {stream} delta {vertex} is not finite")]
    NonFiniteDelta {
        /// Target index.
        target: usize,
        /// Stream name.
        stream: &'static str,
        /// Vertex index.
        vertex: usize,
    },
    /// The weight slice length differs from the target count.
    #[error("{weights} morph weights for {targets} targets")]
    WeightCount {
        /// Weights given.
        weights: usize,
        /// Targets held.
        targets: usize,
    },
    /// A weight is NaN or infinite.
    #[error("morph weight {index} is not finite ({value})")]
    NonFiniteWeight {
        /// Weight index.
        index: usize,
        /// The value.
        value: f32,
    },
    /// An input or output stream has the wrong length, or the output asks for a stream the
    /// input lacks.
    #[error("{stream}: {message}")]
    Stream {
        /// Stream name.
        stream: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Deltas of one morph target (owned). Absent streams mean zero deltas.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MorphDeltas {
    /// Position deltas, one per vertex.
    pub positions: Option<Vec<Vec3>>,
    /// Normal deltas, one per vertex.
    pub normals: Option<Vec<Vec3>>,
    /// Tangent (xyz) deltas, one per vertex.
    pub tangents: Option<Vec<Vec3>>,
}

/// A validated set of morph targets for a mesh of `vertex_count` vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphTargets {
    vertex_count: usize,
    targets: Vec<MorphDeltas>,
}

impl MorphTargets {
    /// Validates delta lengths (one per vertex) and finiteness.
    ///
    /// # Errors
    /// [`MorphError::TargetLength`], [`MorphError::NonFiniteDelta`].
    pub fn new(vertex_count: usize, targets: Vec<MorphDeltas>) -> Result<Self, MorphError> {
        for (t, d) in targets.iter().enumerate() {
            for (stream, s) in [
                ("positions", &d.positions),
                ("normals", &d.normals),
                ("tangents", &d.tangents),
            ] {
                if let Some(s) = s {
                    if s.len() != vertex_count {
                        return Err(MorphError::TargetLength {
                            target: t,
                            stream,
                            len: s.len(),
                            expected: vertex_count,
                        });
                    }
                    if let Some(v) = s.iter().position(|x| !x.is_finite()) {
                        return Err(MorphError::NonFiniteDelta {
                            target: t,
                            stream,
                            vertex: v,
                        });
                    }
                }
            }
        }
        Ok(Self {
            vertex_count,
            targets,
        })
    }

    /// Number of targets.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Whether there are no targets.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// Vertex count the deltas are for.
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// The targets.
    pub fn targets(&self) -> &[MorphDeltas] {
        &self.targets
    }
}

/// Rest streams morphed by [`morph`] (tangent handedness w is kept).
pub type MorphInput<'a> = crate::VertexStreams<'a>;

/// Morphed streams (same lengths as the input): positions, renormalised normals (requires input
/// normals), tangents with xyz renormalised (requires input tangents).
pub type MorphOutput<'a> = crate::VertexStreamsMut<'a>;

fn check_len(stream: &'static str, len: usize, n: usize) -> Result<(), MorphError> {
    if len == n {
        Ok(())
    } else {
        Err(MorphError::Stream {
            stream,
            message: format!("{len} elements, expected {n}"),
        })
    }
}

fn add_scaled(out: &mut [Vec3], deltas: &[Vec3], w: f32) {
    for (o, d) in out.iter_mut().zip(deltas) {
        *o += *d * w;
    }
}

/// Applies `weights` (one per target) to `input`, writing `output`. Zero weights are skipped.
///
/// # Errors
/// [`MorphError::WeightCount`], [`MorphError::NonFiniteWeight`], [`MorphError::Stream`].
pub fn morph(
    targets: &MorphTargets,
    weights: &[f32],
    input: &MorphInput,
    output: &mut MorphOutput,
) -> Result<(), MorphError> {
    let n = targets.vertex_count;
    if weights.len() != targets.targets.len() {
        return Err(MorphError::WeightCount {
            weights: weights.len(),
            targets: targets.targets.len(),
        });
    }
    if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
        return Err(MorphError::NonFiniteWeight {
            index: i,
            value: weights[i],
        });
    }
    check_len("input positions", input.positions.len(), n)?;
    check_len("output positions", output.positions.len(), n)?;
    output.positions.copy_from_slice(input.positions);
    let active = || {
        targets
            .targets
            .iter()
            .zip(weights)
            .filter(|(_, w)| **w != 0.0)
    };
    for (t, &w) in active() {
        if let Some(d) = &t.positions {
            add_scaled(output.positions, d, w);
        }
    }
    if let Some(on) = output.normals.as_deref_mut() {
        let Some(inn) = input.normals else {
            return Err(MorphError::Stream {
                stream: "normals",
                message: "output asks for normals, input has none".into(),
            });
        };
        check_len("input normals", inn.len(), n)?;
        check_len("output normals", on.len(), n)?;
        on.copy_from_slice(inn);
        let mut any = false;
        for (t, &w) in active() {
            if let Some(d) = &t.normals {
                add_scaled(on, d, w);
                any = true;
            }
        }
        if any {
            for v in on.iter_mut() {
                *v = v.normalize_or(*v);
            }
        }
    }
    if let Some(ot) = output.tangents.as_deref_mut() {
        let Some(int) = input.tangents else {
            return Err(MorphError::Stream {
                stream: "tangents",
                message: "output asks for tangents, input has none".into(),
            });
        };
        check_len("input tangents", int.len(), n)?;
        check_len("output tangents", ot.len(), n)?;
        ot.copy_from_slice(int);
        let mut any = false;
        for (t, &w) in active() {
            if let Some(d) = &t.tangents {
                for (o, d) in ot.iter_mut().zip(d) {
                    *o += (*d * w).extend(0.0);
                }
                any = true;
            }
        }
        if any {
            for (o, i) in ot.iter_mut().zip(int) {
                *o = o.truncate().normalize_or(i.truncate()).extend(i.w);
            }
        }
    }
    Ok(())
}
