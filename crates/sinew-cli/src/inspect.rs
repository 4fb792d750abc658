//! `sinew inspect MODEL [--json]`: what a glTF model holds — the node tree, meshes and
//! primitives (vertex counts, attributes, morph targets), skins (joints, max influences) and
//! clips (duration, channels, interpolations).

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde_json::{Value, json};
use sinew_gltf::Model;

/// Arguments of `sinew inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// The `.gltf` or `.glb` file.
    pub model: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `sinew inspect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let model = sinew_gltf::load(&args.model)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary(&model))?);
    } else {
        print!("{}", text(&model));
    }
    Ok(())
}

/// Largest number of non-zero influences over the primitives skinned by skin `s`.
fn skin_max_influences(model: &Model, s: usize) -> usize {
    model
        .nodes
        .iter()
        .filter(|n| n.skin == Some(s))
        .filter_map(|n| n.mesh)
        .flat_map(|m| {
            model.meshes[m]
                .primitives
                .iter()
                .map(|p| p.max_influences())
        })
        .max()
        .unwrap_or(0)
}

fn interpolations(a: &sinew_gltf::Animation) -> Vec<&'static str> {
    let set: BTreeSet<&'static str> = a
        .channels
        .iter()
        .map(|c| c.interpolation.as_str())
        .collect();
    set.into_iter().collect()
}

/// The model as JSON (the `--json` output).
pub fn summary(model: &Model) -> Value {
    // Built bottom-up (children before parents, the reverse of the parents-first order), so
    // no walk recurses. The nested "tree" stops at `MAX_TREE_DEPTH` node levels (deeper
    // children are counted in "children_elided"), which keeps the JSON readable by parsers
    // with a nesting limit (serde_json's is 128) and its serialising shallow; "parents" holds
    // the whole hierarchy flat.
    const MAX_TREE_DEPTH: usize = 32;
    let mut depth = vec![0usize; model.nodes.len()];
    for &i in &model.order {
        depth[i] = model.nodes[i].parent.map_or(0, |p| depth[p] + 1);
    }
    let mut built: Vec<Option<Value>> = vec![None; model.nodes.len()];
    for &i in model.order.iter().rev() {
        if depth[i] >= MAX_TREE_DEPTH {
            continue;
        }
        let n = &model.nodes[i];
        let mut v = json!({"index": i, "name": n.name});
        if let Some(m) = n.mesh {
            v["mesh"] = json!(m);
        }
        if let Some(s) = n.skin {
            v["skin"] = json!(s);
        }
        if !n.children.is_empty() {
            if depth[i] + 1 >= MAX_TREE_DEPTH {
                v["children_elided"] = json!(n.children.len());
            } else {
                v["children"] = Value::Array(
                    n.children
                        .iter()
                        .map(|&c| built[c].take().unwrap_or(Value::Null))
                        .collect(),
                );
            }
        }
        built[i] = Some(v);
    }
    let roots: Vec<usize> = model
        .order
        .iter()
        .copied()
        .filter(|&i| model.nodes[i].parent.is_none())
        .collect();
    let tree: Vec<Value> = roots
        .iter()
        .map(|&r| built[r].take().unwrap_or(Value::Null))
        .collect();
    json!({
        "model": model.name,
        "nodes": model.nodes.len(),
        "scene_roots": model.scene_roots,
        "tree": tree,
        "parents": model.nodes.iter().map(|n| n.parent).collect::<Vec<_>>(),
        "warnings": model.warnings,
        "meshes": model.meshes.iter().enumerate().map(|(i, m)| json!({
            "index": i,
            "name": m.name,
            "morph_targets": m.weights.len(),
            "default_weights": m.weights,
            "primitives": m.primitives.iter().map(|p| json!({
                "vertices": p.vertex_count(),
                "indices": p.indices.as_ref().map_or(0, |i| i.len()),
                "mode": p.mode.gl(),
                "attributes": p.attributes,
                "influences": p.influences,
                "max_influences": p.max_influences(),
                "morph_targets": p.targets.iter().map(|t| {
                    let mut a = Vec::new();
                    if t.positions.is_some() { a.push("POSITION"); }
                    if t.normals.is_some() { a.push("NORMAL"); }
                    if t.tangents.is_some() { a.push("TANGENT"); }
                    a
                }).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "skins": model.skins.iter().enumerate().map(|(i, s)| json!({
            "index": i,
            "name": s.name,
            "joints": s.joints,
            "joint_names": s.joints.iter().map(|&j| model.nodes[j].name.clone()).collect::<Vec<_>>(),
            "inverse_bind_matrices": s.has_inverse_bind,
            "max_influences": skin_max_influences(model, i),
        })).collect::<Vec<_>>(),
        "clips": model.animations.iter().enumerate().map(|(i, a)| json!({
            "index": i,
            "name": a.name,
            "start": a.start,
            "end": a.end,
            "duration": a.duration(),
            "channels": a.channels.len(),
            "interpolations": interpolations(a),
            "targets": a.channels.iter().map(|c| json!({
                "node": c.node, "path": c.property.as_str(), "interpolation": c.interpolation.as_str(), "keys": c.times.len(),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// The model as indented text (the default output).
pub fn text(model: &Model) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{}", model.name);
    let _ = writeln!(s, "nodes ({}):", model.nodes.len());
    // Depth-first with an explicit stack (no recursion); indentation stops growing at
    // `MAX_INDENT` levels, deeper lines say their depth instead.
    const MAX_INDENT: usize = 32;
    let mut stack: Vec<(usize, usize)> = model
        .order
        .iter()
        .rev()
        .filter(|&&i| model.nodes[i].parent.is_none())
        .map(|&i| (i, 0))
        .collect();
    while let Some((i, depth)) = stack.pop() {
        let n = &model.nodes[i];
        let mut extra = String::new();
        if let Some(m) = n.mesh {
            let _ = write!(extra, " mesh={m}");
        }
        if let Some(k) = n.skin {
            let _ = write!(extra, " skin={k}");
        }
        let deep = if depth > MAX_INDENT {
            format!("(depth {depth}) ")
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "  {}{deep}[{i}] {}{extra}",
            "  ".repeat(depth.min(MAX_INDENT)),
            n.name
        );
        stack.extend(n.children.iter().rev().map(|&c| (c, depth + 1)));
    }
    let _ = writeln!(s, "meshes ({}):", model.meshes.len());
    for (i, m) in model.meshes.iter().enumerate() {
        let _ = writeln!(
            s,
            "  [{i}] {} ({} primitives, {} morph targets, default weights {:?})",
            m.name,
            m.primitives.len(),
            m.weights.len(),
            m.weights
        );
        for (pi, p) in m.primitives.iter().enumerate() {
            let _ = writeln!(
                s,
                "    primitive {pi}: {} vertices, {} indices, mode {}, attributes {}, max influences {}",
                p.vertex_count(),
                p.indices.as_ref().map_or(0, |i| i.len()),
                p.mode.gl(),
                p.attributes.join(" "),
                p.max_influences()
            );
            for (ti, t) in p.targets.iter().enumerate() {
                let mut a = Vec::new();
                if t.positions.is_some() {
                    a.push("POSITION");
                }
                if t.normals.is_some() {
                    a.push("NORMAL");
                }
                if t.tangents.is_some() {
                    a.push("TANGENT");
                }
                let _ = writeln!(s, "      morph target {ti}: {}", a.join(" "));
            }
        }
    }
    let _ = writeln!(s, "skins ({}):", model.skins.len());
    for (i, k) in model.skins.iter().enumerate() {
        let names: Vec<&str> = k
            .joints
            .iter()
            .map(|&j| model.nodes[j].name.as_str())
            .collect();
        let _ = writeln!(
            s,
            "  [{i}] {}: {} joints, max influences {}, inverse bind matrices: {}\n      joints: {}",
            k.name,
            k.joints.len(),
            skin_max_influences(model, i),
            if k.has_inverse_bind {
                "yes"
            } else {
                "identity"
            },
            names.join(", ")
        );
    }
    let _ = writeln!(s, "clips ({}):", model.animations.len());
    for (i, a) in model.animations.iter().enumerate() {
        let _ = writeln!(
            s,
            "  [{i}] {}: {:.4}s ({:.4}..{:.4}), {} channels, {}",
            a.name,
            a.duration(),
            a.start,
            a.end,
            a.channels.len(),
            interpolations(a).join(" ")
        );
    }
    if !model.warnings.is_empty() {
        let _ = writeln!(s, "warnings ({}):", model.warnings.len());
        for w in &model.warnings {
            let _ = writeln!(s, "  {w}");
        }
    }
    s
}
