//! Writing `.glb` files: baked (deformed) meshes, one static mesh per primitive per frame, and
//! rigs (skeleton, skinned mesh, clips). Output is deterministic: the same input gives the same
//! bytes (the JSON is built with sorted keys, buffers are laid out in a fixed order).

use glam::{Mat4, Quat, Vec3};
use serde_json::{Value, json};

use crate::error::{ErrorKind, GltfError, Result};
use crate::model::{Interpolation, PrimitiveMode, Property};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

fn export_err(context: &str, message: String) -> GltfError {
    GltfError::new(ErrorKind::Export, context, message)
}

/// Accumulates the BIN chunk, buffer views and accessors of a file being written.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(
        &mut self,
        view: usize,
        component: u32,
        count: usize,
        ty: &str,
        extra: Value,
    ) -> usize {
        let mut a =
            json!({"bufferView": view, "componentType": component, "count": count, "type": ty});
        if let (Value::Object(a), Value::Object(e)) = (&mut a, extra) {
            a.extend(e);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn floats(
        &mut self,
        values: &[f32],
        ty: &str,
        width: usize,
        target: Option<u32>,
        min_max: bool,
    ) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let count = values.len() / width;
        let extra = if min_max && count > 0 {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for e in values.chunks_exact(width) {
                for c in 0..width {
                    lo[c] = lo[c].min(e[c]);
                    hi[c] = hi[c].max(e[c]);
                }
            }
            json!({"min": lo, "max": hi})
        } else {
            json!({})
        };
        self.accessor(view, FLOAT, count, ty, extra)
    }

    fn vec3s(&mut self, v: &[Vec3], min_max: bool) -> usize {
        let flat: Vec<f32> = v.iter().flat_map(|p| p.to_array()).collect();
        self.floats(&flat, "VEC3", 3, Some(ARRAY_BUFFER), min_max)
    }

    fn indices(&mut self, idx: &[u32]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        self.accessor(view, UNSIGNED_INT, idx.len(), "SCALAR", json!({}))
    }
}

/// Assembles JSON + BIN into GLB bytes.
fn glb(mut root: Value, bin: Bin) -> Result<Vec<u8>> {
    let mut data = bin.data;
    while !data.len().is_multiple_of(4) {
        data.push(0);
    }
    if !data.is_empty() {
        root["buffers"] = json!([{"byteLength": data.len()}]);
        root["bufferViews"] = Value::Array(bin.views);
        root["accessors"] = Value::Array(bin.accessors);
    }
    let mut text = serde_json::to_vec(&root).map_err(|e| export_err("json", e.to_string()))?;
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + if data.is_empty() { 0 } else { 8 + data.len() };
    let total32 = u32::try_from(total)
        .map_err(|_| export_err("glb", format!("{total} bytes is too large for GLB")))?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    if !data.is_empty() {
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&data);
    }
    Ok(out)
}

fn asset() -> Value {
    json!({"version": "2.0", "generator": "sinew-gltf"})
}

/// One deformed primitive of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BakedPrimitive {
    /// Node that instances the mesh.
    pub node: usize,
    /// Mesh index.
    pub mesh: usize,
    /// Primitive index in the mesh.
    pub primitive: usize,
    /// Topology.
    pub mode: PrimitiveMode,
    /// World-space positions.
    pub positions: Vec<Vec3>,
    /// World-space unit normals.
    pub normals: Option<Vec<Vec3>>,
    /// Indices (shared with the source primitive).
    pub indices: Option<Vec<u32>>,
}

/// All deformed primitives at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct BakedFrame {
    /// Clip time in seconds.
    pub time: f32,
    /// Primitives.
    pub primitives: Vec<BakedPrimitive>,
}

/// Writes baked frames as a GLB: one static mesh (one primitive) per baked primitive per frame,
/// each on its own node at the identity (positions are already in world space). Scene `f` holds
/// the nodes of frame `f`, so a viewer can step through frames by scene; scene 0 is the default.
///
/// # Errors
/// [`ErrorKind::Export`] when a stream length does not match the positions or the file would
/// exceed 4 GiB.
pub fn baked_glb(frames: &[BakedFrame]) -> Result<Vec<u8>> {
    let mut bin = Bin::default();
    let mut nodes = Vec::new();
    let mut meshes = Vec::new();
    let mut scenes = Vec::new();
    for (f, frame) in frames.iter().enumerate() {
        let mut scene_nodes = Vec::new();
        for p in &frame.primitives {
            let ctx = format!(
                "frame {f} node {} mesh {} primitive {}",
                p.node, p.mesh, p.primitive
            );
            if let Some(n) = &p.normals
                && n.len() != p.positions.len()
            {
                return Err(export_err(
                    &ctx,
                    format!("{} normals for {} positions", n.len(), p.positions.len()),
                ));
            }
            let mut attrs = json!({"POSITION": bin.vec3s(&p.positions, true)});
            if let Some(n) = &p.normals {
                attrs["NORMAL"] = json!(bin.vec3s(n, false));
            }
            let mut prim = json!({"attributes": attrs, "mode": p.mode.gl()});
            if let Some(i) = &p.indices {
                if let Some(bad) = i.iter().find(|&&i| i as usize >= p.positions.len()) {
                    return Err(export_err(&ctx, format!("index {bad} out of range")));
                }
                prim["indices"] = json!(bin.indices(i));
            }
            let name = format!(
                "t{:.4}_node{}_mesh{}_prim{}",
                frame.time, p.node, p.mesh, p.primitive
            );
            meshes.push(json!({"name": name, "primitives": [prim]}));
            nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
            scene_nodes.push(nodes.len() - 1);
        }
        scenes.push(json!({"name": format!("frame {f} t={}", frame.time), "nodes": scene_nodes}));
    }
    let mut root = json!({"asset": asset(), "scene": 0, "scenes": scenes});
    if !nodes.is_empty() {
        root["nodes"] = Value::Array(nodes);
        root["meshes"] = Value::Array(meshes);
    }
    glb(root, bin)
}

/// A joint of an exported rig.
#[derive(Debug, Clone, PartialEq)]
pub struct RigJoint {
    /// Name.
    pub name: String,
    /// Parent joint (index into the rig's joints; parents come first).
    pub parent: Option<usize>,
    /// Rest translation.
    pub translation: Vec3,
    /// Rest rotation.
    pub rotation: Quat,
    /// Rest scale.
    pub scale: Vec3,
}

/// One animated property of one joint.
#[derive(Debug, Clone, PartialEq)]
pub struct RigChannel {
    /// Joint index.
    pub joint: usize,
    /// Translation, rotation or scale (weights are not exported for rigs).
    pub property: Property,
    /// Interpolation.
    pub interpolation: Interpolation,
    /// Key times, strictly increasing.
    pub times: Vec<f32>,
    /// Values: 3 or 4 per key (×3 for CUBICSPLINE: in-tangent, value, out-tangent).
    pub values: Vec<f32>,
}

/// A named clip of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct RigClip {
    /// Name.
    pub name: String,
    /// Channels.
    pub channels: Vec<RigChannel>,
}

/// A skinned mesh of a rig: its joint indices index `skin_joints`, which lists rig joints.
#[derive(Debug, Clone, PartialEq)]
pub struct RigMesh {
    /// Name.
    pub name: String,
    /// Bind positions (model space).
    pub positions: Vec<Vec3>,
    /// Bind normals.
    pub normals: Vec<Vec3>,
    /// Triangle indices.
    pub indices: Vec<u32>,
    /// Influences per vertex (a multiple of 4; 4 → JOINTS_0, 8 → JOINTS_0/1).
    pub influences: usize,
    /// Skin joint indices, `influences` per vertex (indices into `skin_joints`).
    pub joints: Vec<u16>,
    /// Weights, `influences` per vertex.
    pub weights: Vec<f32>,
    /// Rig joint of each skin joint.
    pub skin_joints: Vec<usize>,
    /// Inverse bind matrix per skin joint.
    pub inverse_bind: Vec<Mat4>,
}

/// A rig to export: skeleton, skinned mesh, clips.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Joints in topological order.
    pub joints: Vec<RigJoint>,
    /// The skinned mesh.
    pub mesh: RigMesh,
    /// Clips.
    pub clips: Vec<RigClip>,
}

/// Writes a rig as a GLB: nodes `0..J` are the joints (same order), node `J` holds the skinned
/// mesh, skin 0 lists `skin_joints`, animation `k` is clip `k`.
///
/// # Errors
/// [`ErrorKind::Export`] for inconsistent input (lengths, parents after children, joint
/// indices out of range, influences not a multiple of 4, channel value counts).
pub fn rig_glb(rig: &Rig) -> Result<Vec<u8>> {
    let nj = rig.joints.len();
    let m = &rig.mesh;
    let nv = m.positions.len();
    if nj == 0 {
        return Err(export_err("rig", "no joints".into()));
    }
    for (i, j) in rig.joints.iter().enumerate() {
        if j.parent.is_some_and(|p| p >= i) {
            return Err(export_err(
                &format!("joint {i}"),
                "parent must come before the joint".into(),
            ));
        }
    }
    if m.normals.len() != nv || m.influences == 0 || !m.influences.is_multiple_of(4) {
        return Err(export_err(
            "mesh",
            format!(
                "{} normals for {nv} positions, {} influences",
                m.normals.len(),
                m.influences
            ),
        ));
    }
    if m.joints.len() != nv * m.influences || m.weights.len() != nv * m.influences {
        return Err(export_err(
            "mesh",
            "joints/weights length is not vertices × influences".into(),
        ));
    }
    if let Some(j) = m.joints.iter().find(|&&j| j as usize >= nj) {
        return Err(export_err(
            "mesh",
            format!("joint index {j} out of range ({nj} joints)"),
        ));
    }
    if m.inverse_bind.len() != nj {
        return Err(export_err(
            "skin",
            format!(
                "{} inverse bind matrices for {nj} joints",
                m.inverse_bind.len()
            ),
        ));
    }
    if let Some(i) = m.indices.iter().find(|&&i| i as usize >= nv) {
        return Err(export_err("mesh", format!("index {i} out of range")));
    }
    let mut bin = Bin::default();
    let mut nodes: Vec<Value> = rig
        .joints
        .iter()
        .map(|j| {
            json!({
                "name": j.name,
                "translation": j.translation.to_array(),
                "rotation": j.rotation.to_array(),
                "scale": j.scale.to_array(),
            })
        })
        .collect();
    for (i, j) in rig.joints.iter().enumerate() {
        if let Some(p) = j.parent {
            let children = nodes[p].get("children").cloned().unwrap_or(json!([]));
            let mut c = children.as_array().cloned().unwrap_or_default();
            c.push(json!(i));
            nodes[p]["children"] = Value::Array(c);
        }
    }
    let mut attrs = json!({
        "POSITION": bin.vec3s(&m.positions, true),
        "NORMAL": bin.vec3s(&m.normals, false),
    });
    for set in 0..m.influences / 4 {
        let mut jb = Vec::with_capacity(nv * 8);
        let mut w = Vec::with_capacity(nv * 4);
        for v in 0..nv {
            for c in 0..4 {
                jb.extend_from_slice(&m.joints[v * m.influences + set * 4 + c].to_le_bytes());
                w.push(m.weights[v * m.influences + set * 4 + c]);
            }
        }
        let view = bin.view(&jb, Some(ARRAY_BUFFER));
        attrs[format!("JOINTS_{set}")] =
            json!(bin.accessor(view, UNSIGNED_SHORT, nv, "VEC4", json!({})));
        attrs[format!("WEIGHTS_{set}")] =
            json!(bin.floats(&w, "VEC4", 4, Some(ARRAY_BUFFER), false));
    }
    let prim = json!({"attributes": attrs, "indices": bin.indices(&m.indices), "mode": 4});
    let ibm: Vec<f32> = m
        .inverse_bind
        .iter()
        .flat_map(|x| x.to_cols_array())
        .collect();
    let ibm = bin.floats(&ibm, "MAT4", 16, None, false);
    nodes.push(json!({"name": m.name, "mesh": 0, "skin": 0}));
    let mut scene_nodes: Vec<usize> = (0..nj)
        .filter(|&i| rig.joints[i].parent.is_none())
        .collect();
    scene_nodes.push(nj);
    let mut animations = Vec::new();
    for (ci, clip) in rig.clips.iter().enumerate() {
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for (k, ch) in clip.channels.iter().enumerate() {
            let ctx = format!("clip {ci} channel {k}");
            let width = match ch.property {
                Property::Translation | Property::Scale => 3,
                Property::Rotation => 4,
                Property::Weights => {
                    return Err(export_err(
                        &ctx,
                        "weights channels are not exported for rigs".into(),
                    ));
                }
            };
            let parts = if ch.interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            if ch.joint >= nj
                || ch.times.is_empty()
                || ch.values.len() != ch.times.len() * width * parts
            {
                return Err(export_err(
                    &ctx,
                    "joint out of range or value count does not match the keys".into(),
                ));
            }
            if ch.times.windows(2).any(|w| w[1] <= w[0])
                || ch.times.iter().chain(&ch.values).any(|x| !x.is_finite())
            {
                return Err(export_err(
                    &ctx,
                    "times not strictly increasing or non-finite data".into(),
                ));
            }
            let input = bin.floats(&ch.times, "SCALAR", 1, None, true);
            let ty = if width == 3 { "VEC3" } else { "VEC4" };
            let output = bin.floats(&ch.values, ty, width, None, false);
            samplers.push(json!({"input": input, "output": output, "interpolation": ch.interpolation.as_str()}));
            channels.push(
                json!({"sampler": k, "target": {"node": ch.joint, "path": ch.property.as_str()}}),
            );
        }
        animations.push(json!({"name": clip.name, "samplers": samplers, "channels": channels}));
    }
    let mut root = json!({
        "asset": asset(),
        "scene": 0,
        "scenes": [{"nodes": scene_nodes}],
        "nodes": nodes,
        "meshes": [{"name": m.name, "primitives": [prim]}],
        "skins": [{"joints": m.skin_joints, "inverseBindMatrices": ibm}],
    });
    if !animations.is_empty() {
        root["animations"] = Value::Array(animations);
    }
    glb(root, bin)
}
