//! Building a [`Model`] from glTF JSON + buffers, validating everything the spec requires that
//! the runtime relies on.

use std::path::Path;

use glam::{Mat4, Quat, Vec2, Vec3, Vec4};
use gltf::json::Root;
use gltf::json::accessor::Type;
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;

use crate::accessor::{F32, I8N, I16N, U8, U8N, U16, U16N, U32, Want, read_f32, read_u32};
use crate::error::{ErrorKind, GltfError, Result, invalid};
use crate::model::*;
use crate::source::{LoadOptions, data_uri, read_limited, resolve_relative_uri, split_container};

/// Extensions that change how geometry is stored; a file requiring them cannot be read here.
const UNSUPPORTED_REQUIRED: &[&str] = &[
    "KHR_draco_mesh_compression",
    "KHR_mesh_quantization",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
];

/// Loads a `.gltf` or `.glb` file with default [`LoadOptions`].
///
/// # Errors
/// Any I/O, container, JSON, URI, limit or validation failure, as a [`GltfError`] naming the
/// file and the glTF object.
pub fn load(path: impl AsRef<Path>) -> Result<Model> {
    load_with(path, &LoadOptions::default())
}

/// Loads a `.gltf` or `.glb` file with explicit limits.
///
/// # Errors
/// As [`load`].
pub fn load_with(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Model> {
    let path = path.as_ref();
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let _span = tracing::info_span!("gltf_load", file = %name).entered();
    let bytes = read_limited(path, options.max_file_bytes, "file").map_err(|e| e.in_file(&name))?;
    let base = path.parent().unwrap_or(Path::new("."));
    from_slice(&bytes, Some(base), &name, options)
}

/// Loads a model from memory. `base` is the folder relative URIs resolve against (`None`: files
/// are refused, only data URIs and the GLB BIN chunk work). `name` labels errors.
///
/// # Errors
/// As [`load`].
pub fn from_slice(
    bytes: &[u8],
    base: Option<&Path>,
    name: &str,
    options: &LoadOptions,
) -> Result<Model> {
    import(bytes, base, name, options).map_err(|e| e.in_file(name))
}

fn import(bytes: &[u8], base: Option<&Path>, name: &str, options: &LoadOptions) -> Result<Model> {
    if bytes.len() as u64 > options.max_file_bytes {
        return Err(GltfError::new(
            ErrorKind::Limit,
            "file",
            format!(
                "{} bytes, over the limit of {}",
                bytes.len(),
                options.max_file_bytes
            ),
        ));
    }
    let container = split_container(bytes)?;
    let root: Root = gltf::json::deserialize::from_slice(container.json)
        .map_err(|e| GltfError::new(ErrorKind::Json, "json", e.to_string()))?;
    for ext in &root.extensions_required {
        if UNSUPPORTED_REQUIRED.contains(&ext.as_str()) {
            return Err(GltfError::new(
                ErrorKind::Unsupported,
                "extensionsRequired",
                format!("{ext} is not supported"),
            ));
        }
    }
    let root = gltf::Document::from_json(root)
        .map_err(|e| GltfError::new(ErrorKind::Json, "json", e.to_string()))?
        .into_json();
    let buffers = load_buffers(&root, container.bin, base, options)?;
    Builder {
        root: &root,
        buffers: &buffers,
        max: options.max_buffer_bytes,
    }
    .build(name)
}

fn load_buffers(
    root: &Root,
    bin: Option<&[u8]>,
    base: Option<&Path>,
    o: &LoadOptions,
) -> Result<Vec<Vec<u8>>> {
    let mut total = 0u64;
    let mut out = Vec::with_capacity(root.buffers.len());
    for (i, b) in root.buffers.iter().enumerate() {
        let ctx = format!("buffer {i}");
        let declared = b.byte_length.0;
        if declared > o.max_buffer_bytes {
            return Err(GltfError::new(
                ErrorKind::Limit,
                ctx,
                format!(
                    "byteLength {declared} over the limit of {}",
                    o.max_buffer_bytes
                ),
            ));
        }
        let data = match (&b.uri, i, bin) {
            (None, 0, Some(bin)) => bin.to_vec(),
            (None, _, _) => {
                return Err(invalid(
                    "buffer",
                    i,
                    "has no uri and is not the GLB BIN chunk",
                ));
            }
            (Some(uri), _, _) => {
                if let Some(d) = data_uri(uri, &ctx) {
                    d?
                } else {
                    let Some(base) = base else {
                        return Err(GltfError::new(
                            ErrorKind::Uri,
                            ctx,
                            format!("external URI {uri:?} but the model was loaded from memory"),
                        ));
                    };
                    let p = resolve_relative_uri(base, uri, &ctx)?;
                    read_limited(&p, o.max_buffer_bytes, &ctx)?
                }
            }
        };
        if (data.len() as u64) < declared {
            return Err(invalid(
                "buffer",
                i,
                format!(
                    "byteLength {declared} exceeds the {} bytes of data",
                    data.len()
                ),
            ));
        }
        total += data.len() as u64;
        if total > o.max_total_bytes {
            return Err(GltfError::new(
                ErrorKind::Limit,
                ctx,
                format!(
                    "buffers total over the limit of {} bytes",
                    o.max_total_bytes
                ),
            ));
        }
        let mut data = data;
        data.truncate(declared as usize);
        out.push(data);
    }
    Ok(out)
}

const POSITION: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "POSITION",
};
const NORMAL: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "NORMAL",
};
const TANGENT: Want = Want {
    types: &[Type::Vec4],
    components: &[F32],
    what: "TANGENT",
};
const TEXCOORD: Want = Want {
    types: &[Type::Vec2],
    components: &[F32, U8N, U16N],
    what: "TEXCOORD",
};
const JOINTS: Want = Want {
    types: &[Type::Vec4],
    components: &[U8, U16],
    what: "JOINTS",
};
const WEIGHTS: Want = Want {
    types: &[Type::Vec4],
    components: &[F32, U8N, U16N],
    what: "WEIGHTS",
};
const INDICES: Want = Want {
    types: &[Type::Scalar],
    components: &[U8, U16, U32],
    what: "indices",
};
const DELTA: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "morph target delta",
};
const IBM: Want = Want {
    types: &[Type::Mat4],
    components: &[F32],
    what: "inverseBindMatrices",
};
const TIMES: Want = Want {
    types: &[Type::Scalar],
    components: &[F32],
    what: "animation input",
};
const OUT_VEC3: Want = Want {
    types: &[Type::Vec3],
    components: &[F32],
    what: "translation/scale output",
};
const OUT_ROT: Want = Want {
    types: &[Type::Vec4],
    components: &[F32, I8N, U8N, I16N, U16N],
    what: "rotation output",
};
const OUT_WEIGHTS: Want = Want {
    types: &[Type::Scalar],
    components: &[F32, I8N, U8N, I16N, U16N],
    what: "weights output",
};

struct Builder<'a> {
    root: &'a Root,
    buffers: &'a [Vec<u8>],
    max: u64,
}

fn vec3s(v: &[f32]) -> Vec<Vec3> {
    v.chunks_exact(3).map(Vec3::from_slice).collect()
}

impl Builder<'_> {
    fn f32s(&self, index: usize, want: &Want) -> Result<crate::accessor::Decoded<f32>> {
        read_f32(self.root, self.buffers, index, want, self.max)
    }

    fn build(&self, name: &str) -> Result<Model> {
        let (nodes, order) = self.nodes()?;
        let meshes = (0..self.root.meshes.len())
            .map(|i| self.mesh(i))
            .collect::<Result<Vec<_>>>()?;
        let skins = (0..self.root.skins.len())
            .map(|i| self.skin(i))
            .collect::<Result<Vec<_>>>()?;
        let mut model = Model {
            name: name.to_owned(),
            nodes,
            order,
            scene_roots: Vec::new(),
            meshes,
            skins,
            animations: Vec::new(),
        };
        self.check_instances(&mut model)?;
        model.animations = (0..self.root.animations.len())
            .map(|i| self.animation(i, &model))
            .collect::<Result<Vec<_>>>()?;
        for a in &model.animations {
            for c in &a.channels {
                if c.property != Property::Weights {
                    model.nodes[c.node].animated = true;
                }
            }
        }
        model.scene_roots = self.scene_roots(&model)?;
        Ok(model)
    }

    fn nodes(&self) -> Result<(Vec<Node>, Vec<usize>)> {
        let n = self.root.nodes.len();
        let mut nodes = Vec::with_capacity(n);
        for (i, j) in self.root.nodes.iter().enumerate() {
            let (t, r, s, m) = if let Some(m) = j.matrix {
                if m.iter().any(|x| !x.is_finite()) {
                    return Err(invalid("node", i, "matrix is not finite"));
                }
                let m = Mat4::from_cols_array(&m);
                let (s, r, t) = m.to_scale_rotation_translation();
                if !r.is_finite() || !s.is_finite() {
                    return Err(invalid("node", i, "matrix cannot be decomposed"));
                }
                (t, r.normalize(), s, Some(m))
            } else {
                let t = Vec3::from(j.translation.unwrap_or([0.0; 3]));
                let r = Quat::from_array(j.rotation.map_or([0.0, 0.0, 0.0, 1.0], |q| q.0));
                let s = Vec3::from(j.scale.unwrap_or([1.0; 3]));
                if !t.is_finite() || !r.is_finite() || !s.is_finite() {
                    return Err(invalid(
                        "node",
                        i,
                        "translation, rotation or scale is not finite",
                    ));
                }
                if r.length_squared() < 1e-12 {
                    return Err(invalid("node", i, "rotation is a zero quaternion"));
                }
                (t, r.normalize(), s, None)
            };
            if let Some(w) = &j.weights
                && w.iter().any(|x| !x.is_finite())
            {
                return Err(invalid("node", i, "weights are not finite"));
            }
            nodes.push(Node {
                name: j.name.clone().unwrap_or_else(|| format!("node{i}")),
                parent: None,
                children: j.children.iter().flatten().map(|c| c.value()).collect(),
                translation: t,
                rotation: r,
                scale: s,
                matrix: m,
                animated: false,
                mesh: j.mesh.map(|m| m.value()),
                skin: j.skin.map(|s| s.value()),
                weights: j.weights.clone(),
            });
        }
        for i in 0..n {
            for k in 0..nodes[i].children.len() {
                let c = nodes[i].children[k];
                if c >= n {
                    return Err(invalid("node", i, format!("child {c} does not exist")));
                }
                if c == i {
                    return Err(invalid("node", i, "is its own child (cycle)"));
                }
                if let Some(p) = nodes[c].parent {
                    return Err(invalid(
                        "node",
                        c,
                        format!("has two parents ({p} and {i}); the hierarchy must be a forest"),
                    ));
                }
                nodes[c].parent = Some(i);
            }
        }
        // Topological order by walking from roots; nodes never reached lie on a cycle.
        let mut order = Vec::with_capacity(n);
        let mut stack: Vec<usize> = (0..n)
            .rev()
            .filter(|&i| nodes[i].parent.is_none())
            .collect();
        while let Some(i) = stack.pop() {
            order.push(i);
            stack.extend(nodes[i].children.iter().rev().copied());
        }
        if order.len() != n {
            let mut seen = vec![false; n];
            for &i in &order {
                seen[i] = true;
            }
            let bad = seen.iter().position(|s| !s).unwrap_or(0);
            return Err(invalid(
                "node",
                bad,
                "is part of a cycle in the node hierarchy",
            ));
        }
        Ok((nodes, order))
    }

    fn mesh(&self, mi: usize) -> Result<Mesh> {
        let jm = &self.root.meshes[mi];
        if jm.primitives.is_empty() {
            return Err(invalid("mesh", mi, "has no primitives"));
        }
        let mut primitives = Vec::with_capacity(jm.primitives.len());
        for pi in 0..jm.primitives.len() {
            primitives.push(self.primitive(mi, pi).map_err(|mut e| {
                e.context = format!("mesh {mi} primitive {pi}: {}", e.context);
                e
            })?);
        }
        let targets = primitives[0].targets.len();
        if let Some(p) = primitives.iter().position(|p| p.targets.len() != targets) {
            return Err(invalid(
                "mesh",
                mi,
                format!(
                    "primitive {p} has {} morph targets, primitive 0 has {targets}",
                    primitives[p].targets.len()
                ),
            ));
        }
        let weights = match &jm.weights {
            Some(w) if w.len() == targets => {
                if w.iter().any(|x| !x.is_finite()) {
                    return Err(invalid("mesh", mi, "default weights are not finite"));
                }
                w.clone()
            }
            Some(w) => {
                return Err(invalid(
                    "mesh",
                    mi,
                    format!("{} default weights for {targets} morph targets", w.len()),
                ));
            }
            None => vec![0.0; targets],
        };
        Ok(Mesh {
            name: jm.name.clone().unwrap_or_else(|| format!("mesh{mi}")),
            primitives,
            weights,
        })
    }

    fn primitive(&self, mi: usize, pi: usize) -> Result<Primitive> {
        let jp = &self.root.meshes[mi].primitives[pi];
        let mode = match jp.mode {
            Checked::Valid(Mode::Points) => PrimitiveMode::Points,
            Checked::Valid(Mode::Lines) => PrimitiveMode::Lines,
            Checked::Valid(Mode::LineLoop) => PrimitiveMode::LineLoop,
            Checked::Valid(Mode::LineStrip) => PrimitiveMode::LineStrip,
            Checked::Valid(Mode::Triangles) => PrimitiveMode::Triangles,
            Checked::Valid(Mode::TriangleStrip) => PrimitiveMode::TriangleStrip,
            Checked::Valid(Mode::TriangleFan) => PrimitiveMode::TriangleFan,
            Checked::Invalid => return Err(GltfError::new(ErrorKind::Invalid, "", "invalid mode")),
        };
        let mut attributes = Vec::new();
        let mut pos = None;
        let mut nrm = None;
        let mut tan = None;
        let mut uv = None;
        let mut joints: Vec<(u32, usize)> = Vec::new();
        let mut weights: Vec<(u32, usize)> = Vec::new();
        for (sem, acc) in &jp.attributes {
            let acc = acc.value();
            let Checked::Valid(sem) = sem else {
                continue;
            };
            attributes.push(match sem {
                Semantic::Positions => {
                    pos = Some(acc);
                    "POSITION".to_owned()
                }
                Semantic::Normals => {
                    nrm = Some(acc);
                    "NORMAL".to_owned()
                }
                Semantic::Tangents => {
                    tan = Some(acc);
                    "TANGENT".to_owned()
                }
                Semantic::TexCoords(k) => {
                    if *k == 0 {
                        uv = Some(acc);
                    }
                    format!("TEXCOORD_{k}")
                }
                Semantic::Colors(k) => format!("COLOR_{k}"),
                Semantic::Joints(k) => {
                    joints.push((*k, acc));
                    format!("JOINTS_{k}")
                }
                Semantic::Weights(k) => {
                    weights.push((*k, acc));
                    format!("WEIGHTS_{k}")
                }
                Semantic::Extras(s) => format!("_{s}"),
            });
        }
        let Some(pos) = pos else {
            return Err(GltfError::new(
                ErrorKind::Invalid,
                "",
                "no POSITION attribute",
            ));
        };
        let positions = vec3s(&self.f32s(pos, &POSITION)?.values);
        let n = positions.len();
        let same_count = |acc: usize, count: usize, what: &str| -> Result<()> {
            if count != n {
                Err(invalid(
                    "accessor",
                    acc,
                    format!("{what} count {count} differs from POSITION count {n}"),
                ))
            } else {
                Ok(())
            }
        };
        let normals = match nrm {
            Some(a) => {
                let d = self.f32s(a, &NORMAL)?;
                same_count(a, d.count, "NORMAL")?;
                Some(vec3s(&d.values))
            }
            None => None,
        };
        let tangents = match tan {
            Some(a) => {
                let d = self.f32s(a, &TANGENT)?;
                same_count(a, d.count, "TANGENT")?;
                Some(d.values.chunks_exact(4).map(Vec4::from_slice).collect())
            }
            None => None,
        };
        let texcoords = match uv {
            Some(a) => {
                let d = self.f32s(a, &TEXCOORD)?;
                same_count(a, d.count, "TEXCOORD_0")?;
                Some(d.values.chunks_exact(2).map(Vec2::from_slice).collect())
            }
            None => None,
        };
        let indices = match jp.indices {
            Some(a) => {
                let a = a.value();
                let d = read_u32(self.root, self.buffers, a, &INDICES, self.max)?;
                if let Some(k) = d.values.iter().position(|&i| i as usize >= n) {
                    return Err(invalid(
                        "accessor",
                        a,
                        format!(
                            "index {k} = {} out of range (vertex count {n})",
                            d.values[k]
                        ),
                    ));
                }
                Some(d.values)
            }
            None => None,
        };
        // Skinning streams: sets JOINTS_k / WEIGHTS_k for k = 0..sets, contiguous.
        joints.sort_unstable();
        weights.sort_unstable();
        let sets = joints.len();
        if weights.len() != sets
            || joints
                .iter()
                .zip(&weights)
                .enumerate()
                .any(|(k, (j, w))| j.0 != k as u32 || w.0 != k as u32)
        {
            return Err(GltfError::new(
                ErrorKind::Invalid,
                "",
                "JOINTS_n and WEIGHTS_n sets must pair up and be numbered 0, 1, ...",
            ));
        }
        let k = 4 * sets;
        let mut jv = vec![0u16; n * k];
        let mut wv = vec![0f32; n * k];
        for (s, (&(_, ja), &(_, wa))) in joints.iter().zip(&weights).enumerate() {
            let jd = read_u32(self.root, self.buffers, ja, &JOINTS, self.max)?;
            same_count(ja, jd.count, "JOINTS")?;
            let wd = self.f32s(wa, &WEIGHTS)?;
            same_count(wa, wd.count, "WEIGHTS")?;
            for v in 0..n {
                for c in 0..4 {
                    let j = jd.values[v * 4 + c];
                    let w = wd.values[v * 4 + c];
                    if w < 0.0 {
                        return Err(invalid(
                            "accessor",
                            wa,
                            format!("vertex {v} has negative weight {w}"),
                        ));
                    }
                    jv[v * k + s * 4 + c] = u16::try_from(j).map_err(|_| {
                        invalid(
                            "accessor",
                            ja,
                            format!("vertex {v} joint {j} does not fit in u16"),
                        )
                    })?;
                    wv[v * k + s * 4 + c] = w;
                }
            }
        }
        if k > 0 {
            renormalise(&mut jv, &mut wv, k, mi, pi);
        }
        let mut targets = Vec::new();
        for (ti, t) in jp.targets.iter().flatten().enumerate() {
            let delta =
                |a: Option<gltf::json::Index<gltf::json::Accessor>>| -> Result<Option<Vec<Vec3>>> {
                    match a {
                        Some(a) => {
                            let a = a.value();
                            let d = self.f32s(a, &DELTA).map_err(|mut e| {
                                e.context = format!("morph target {ti}: {}", e.context);
                                e
                            })?;
                            same_count(a, d.count, "morph target")?;
                            Ok(Some(vec3s(&d.values)))
                        }
                        None => Ok(None),
                    }
                };
            targets.push(MorphTarget {
                positions: delta(t.positions)?,
                normals: delta(t.normals)?,
                tangents: delta(t.tangents)?,
            });
        }
        Ok(Primitive {
            mode,
            positions,
            normals,
            tangents,
            texcoords,
            indices,
            influences: k,
            joints: jv,
            weights: wv,
            targets,
            attributes,
        })
    }

    fn skin(&self, si: usize) -> Result<Skin> {
        let js = &self.root.skins[si];
        let n = js.joints.len();
        if n == 0 {
            return Err(invalid("skin", si, "has no joints"));
        }
        if n > u16::MAX as usize {
            return Err(invalid(
                "skin",
                si,
                format!("{n} joints, at most 65535 supported"),
            ));
        }
        let joints: Vec<usize> = js.joints.iter().map(|j| j.value()).collect();
        let mut sorted = joints.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(invalid(
                "skin",
                si,
                format!("node {} is listed twice as a joint", w[0]),
            ));
        }
        if let Some(&j) = joints.iter().find(|&&j| j >= self.root.nodes.len()) {
            return Err(invalid(
                "skin",
                si,
                format!("joint node {j} does not exist"),
            ));
        }
        let (inverse_bind, has) = match js.inverse_bind_matrices {
            Some(a) => {
                let a = a.value();
                let d = self.f32s(a, &IBM)?;
                if d.count < n {
                    return Err(invalid(
                        "skin",
                        si,
                        format!(
                            "inverseBindMatrices accessor {a} has {} matrices for {n} joints",
                            d.count
                        ),
                    ));
                }
                let m: Vec<Mat4> = d
                    .values
                    .chunks_exact(16)
                    .take(n)
                    .map(Mat4::from_cols_slice)
                    .collect();
                (m, true)
            }
            None => (vec![Mat4::IDENTITY; n], false),
        };
        Ok(Skin {
            name: js.name.clone().unwrap_or_else(|| format!("skin{si}")),
            joints,
            inverse_bind,
            has_inverse_bind: has,
            skeleton: js.skeleton.map(|s| s.value()),
        })
    }

    /// Checks node → mesh/skin references and joint indices against the skin of each instance.
    fn check_instances(&self, model: &mut Model) -> Result<()> {
        for i in 0..model.nodes.len() {
            let node = &model.nodes[i];
            let Some(m) = node.mesh else {
                if node.skin.is_some() {
                    tracing::warn!(node = i, "node has a skin but no mesh; skin ignored");
                }
                continue;
            };
            let mesh = model
                .meshes
                .get(m)
                .ok_or_else(|| invalid("node", i, format!("mesh {m} does not exist")))?;
            if let Some(w) = &node.weights
                && w.len() != mesh.weights.len()
            {
                return Err(invalid(
                    "node",
                    i,
                    format!(
                        "{} morph weights for mesh {m} with {} targets",
                        w.len(),
                        mesh.weights.len()
                    ),
                ));
            }
            match node.skin {
                Some(s) => {
                    let skin = model
                        .skins
                        .get(s)
                        .ok_or_else(|| invalid("node", i, format!("skin {s} does not exist")))?;
                    let nj = skin.joints.len();
                    for (pi, p) in mesh.primitives.iter().enumerate() {
                        if p.influences == 0 {
                            tracing::warn!(
                                node = i,
                                mesh = m,
                                primitive = pi,
                                "skinned node but primitive has no JOINTS_0; drawn rigidly"
                            );
                            continue;
                        }
                        for (v, (j, w)) in p.joints.iter().zip(&p.weights).enumerate() {
                            if *j as usize >= nj && *w > 0.0 {
                                return Err(invalid(
                                    "node",
                                    i,
                                    format!(
                                        "mesh {m} primitive {pi} vertex {} uses joint {j}, skin {s} has {nj} joints",
                                        v / p.influences
                                    ),
                                ));
                            }
                        }
                    }
                }
                None => {
                    if mesh.primitives.iter().any(|p| p.influences > 0) {
                        tracing::warn!(
                            node = i,
                            mesh = m,
                            "primitive has JOINTS_0 but the node has no skin; drawn rigidly"
                        );
                    }
                }
            }
        }
        // Zero-weight influences with out-of-range joints are harmless: point them at joint 0.
        for node in model.nodes.clone() {
            if let (Some(m), Some(s)) = (node.mesh, node.skin) {
                let nj = model.skins[s].joints.len();
                for p in &mut model.meshes[m].primitives {
                    for (j, w) in p.joints.iter_mut().zip(&p.weights) {
                        if *j as usize >= nj && *w == 0.0 {
                            *j = 0;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn animation(&self, ai: usize, model: &Model) -> Result<Animation> {
        let ja = &self.root.animations[ai];
        let ctx = |e: GltfError| {
            let mut e = e;
            e.context = if e.context.is_empty() {
                format!("animation {ai}")
            } else {
                format!("animation {ai}: {}", e.context)
            };
            e
        };
        let mut channels = Vec::with_capacity(ja.channels.len());
        for (ci, ch) in ja.channels.iter().enumerate() {
            let si = ch.sampler.value();
            let sampler = ja.samplers.get(si).ok_or_else(|| {
                ctx(invalid(
                    "channel",
                    ci,
                    format!("sampler {si} does not exist"),
                ))
            })?;
            let node = ch.target.node.value();
            if node >= model.nodes.len() {
                return Err(ctx(invalid(
                    "channel",
                    ci,
                    format!("target node {node} does not exist"),
                )));
            }
            let property = match ch.target.path {
                Checked::Valid(gltf::json::animation::Property::Translation) => {
                    Property::Translation
                }
                Checked::Valid(gltf::json::animation::Property::Rotation) => Property::Rotation,
                Checked::Valid(gltf::json::animation::Property::Scale) => Property::Scale,
                Checked::Valid(gltf::json::animation::Property::MorphTargetWeights) => {
                    Property::Weights
                }
                Checked::Invalid => return Err(ctx(invalid("channel", ci, "invalid target path"))),
            };
            let interpolation = match sampler.interpolation {
                Checked::Valid(gltf::json::animation::Interpolation::Step) => Interpolation::Step,
                Checked::Valid(gltf::json::animation::Interpolation::Linear) => {
                    Interpolation::Linear
                }
                Checked::Valid(gltf::json::animation::Interpolation::CubicSpline) => {
                    Interpolation::CubicSpline
                }
                Checked::Invalid => {
                    return Err(ctx(invalid("sampler", si, "invalid interpolation")));
                }
            };
            let input = sampler.input.value();
            let times = self.f32s(input, &TIMES).map_err(&ctx)?.values;
            if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
                return Err(ctx(invalid(
                    "sampler",
                    si,
                    format!(
                        "input accessor {input}: key times not strictly increasing at key {} ({} then {})",
                        k + 1,
                        times[k],
                        times[k + 1]
                    ),
                )));
            }
            if interpolation == Interpolation::CubicSpline && times.len() < 2 {
                return Err(ctx(invalid(
                    "sampler",
                    si,
                    "CUBICSPLINE needs at least 2 keys",
                )));
            }
            let output = sampler.output.value();
            let (want, width) = match property {
                Property::Translation | Property::Scale => (&OUT_VEC3, 3),
                Property::Rotation => (&OUT_ROT, 4),
                Property::Weights => {
                    let targets = model.nodes[node]
                        .mesh
                        .and_then(|m| model.meshes.get(m))
                        .map_or(0, |m| m.weights.len());
                    if targets == 0 {
                        return Err(ctx(invalid(
                            "channel",
                            ci,
                            format!("animates weights of node {node}, which has no morph targets"),
                        )));
                    }
                    (&OUT_WEIGHTS, targets)
                }
            };
            let d = self.f32s(output, want).map_err(&ctx)?;
            let parts = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            let expect = times.len() * parts * width;
            if d.values.len() != expect {
                return Err(ctx(invalid(
                    "sampler",
                    si,
                    format!(
                        "output accessor {output} has {} values, expected {} keys x {parts} x {width} = {expect}",
                        d.values.len(),
                        times.len()
                    ),
                )));
            }
            let mut values = d.values;
            if property == Property::Rotation {
                for (k, q) in values.chunks_exact_mut(4).enumerate() {
                    let is_tangent = parts == 3 && k % 3 != 1;
                    let len2: f32 = q.iter().map(|x| x * x).sum();
                    if !is_tangent {
                        if len2 < 1e-12 {
                            return Err(ctx(invalid(
                                "sampler",
                                si,
                                format!("rotation key {} is a zero quaternion", k / parts),
                            )));
                        }
                        let inv = len2.sqrt().recip();
                        q.iter_mut().for_each(|x| *x *= inv);
                    }
                }
            }
            channels.push(Channel {
                node,
                property,
                interpolation,
                sampler: si,
                times,
                values,
                width,
            });
        }
        let start = channels
            .iter()
            .filter_map(|c| c.times.first())
            .copied()
            .fold(f32::INFINITY, f32::min);
        let end = channels
            .iter()
            .filter_map(|c| c.times.last())
            .copied()
            .fold(f32::NEG_INFINITY, f32::max);
        let (start, end) = if channels.is_empty() {
            (0.0, 0.0)
        } else {
            (start, end)
        };
        Ok(Animation {
            name: ja.name.clone().unwrap_or_else(|| format!("animation{ai}")),
            channels,
            start,
            end,
        })
    }

    fn scene_roots(&self, model: &Model) -> Result<Vec<usize>> {
        let scene = self
            .root
            .scene
            .map(|s| s.value())
            .or(if self.root.scenes.is_empty() {
                None
            } else {
                Some(0)
            });
        match scene {
            Some(s) => {
                let sc = self
                    .root
                    .scenes
                    .get(s)
                    .ok_or_else(|| invalid("scene", s, "does not exist"))?;
                let mut roots = Vec::new();
                for n in &sc.nodes {
                    let n = n.value();
                    if n >= model.nodes.len() {
                        return Err(invalid("scene", s, format!("node {n} does not exist")));
                    }
                    if model.nodes[n].parent.is_some() {
                        return Err(invalid("scene", s, format!("node {n} is not a root node")));
                    }
                    roots.push(n);
                }
                Ok(roots)
            }
            None => Ok(model
                .order
                .iter()
                .copied()
                .filter(|&i| model.nodes[i].parent.is_none())
                .collect()),
        }
    }
}

/// Renormalises each vertex's weights to sum to 1; a vertex with all-zero weights is bound to its
/// first joint. One warning per primitive says how many vertices were repaired.
fn renormalise(joints: &mut [u16], weights: &mut [f32], k: usize, mesh: usize, prim: usize) {
    let mut fixed = 0usize;
    let mut zero = 0usize;
    for (j, w) in joints.chunks_exact_mut(k).zip(weights.chunks_exact_mut(k)) {
        let sum: f32 = w.iter().sum();
        if sum <= 0.0 {
            zero += 1;
            w.fill(0.0);
            w[0] = 1.0;
            let _ = j;
            continue;
        }
        if (sum - 1.0).abs() > 1e-6 {
            if (sum - 1.0).abs() > 2e-3 {
                fixed += 1;
            }
            let inv = sum.recip();
            w.iter_mut().for_each(|x| *x *= inv);
        }
    }
    if fixed > 0 {
        tracing::warn!(
            mesh,
            primitive = prim,
            vertices = fixed,
            "skin weights did not sum to 1; renormalised"
        );
    }
    if zero > 0 {
        tracing::warn!(
            mesh,
            primitive = prim,
            vertices = zero,
            "vertices with all-zero weights bound to their first joint"
        );
    }
}
