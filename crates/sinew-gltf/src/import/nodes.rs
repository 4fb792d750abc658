//! Nodes and scenes: node transforms, the hierarchy (one parent each, no cycles, the one
//! parents-first order), instances' mesh/skin references, and the default scene's roots.

use glam::{Mat4, Quat, Vec3};

use super::Builder;
use crate::error::{ErrorKind, GltfError, Result, invalid};
use crate::model::*;

impl Builder<'_> {
    pub(super) fn nodes(&self) -> Result<(Vec<Node>, Vec<usize>)> {
        let n = self.root.nodes.len();
        let mut nodes = Vec::with_capacity(n);
        for (i, j) in self.root.nodes.iter().enumerate() {
            let (t, r, s, m) = if let Some(m) = j.matrix {
                if m.iter().any(|x| !x.is_finite()) {
                    return Err(invalid("node", i, "matrix is not finite"));
                }
                let m = Mat4::from_cols_array(&m);
                if j.translation.is_some() || j.rotation.is_some() || j.scale.is_some() {
                    self.warn(format!(
                        "node {i}: has both matrix and translation/rotation/scale (NODE_MATRIX_TRS); the matrix is used"
                    ));
                }
                let (s, r, t) = m.to_scale_rotation_translation();
                if !r.is_finite() || !s.is_finite() {
                    return Err(invalid("node", i, "matrix cannot be decomposed"));
                }
                // NODE_MATRIX_NON_TRS: a projection row or a shear cannot be a joint's TRS.
                let back = Mat4::from_scale_rotation_translation(s, r.normalize(), t);
                let tol = 1e-4
                    * m.abs()
                        .to_cols_array()
                        .iter()
                        .fold(1.0f32, |a, &b| a.max(b));
                if !back.abs_diff_eq(m, tol) {
                    return Err(invalid(
                        "node",
                        i,
                        "matrix is not a translation-rotation-scale (it has shear or a projection row; NODE_MATRIX_NON_TRS)",
                    ));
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
                if !(r.length_squared() >= 1e-12) {
                    return Err(invalid("node", i, "rotation is a zero quaternion"));
                }
                if !((r.length() - 1.0).abs() <= 1e-3) {
                    self.warn(format!(
                        "node {i}: rotation has length {} (ROTATION_NON_UNIT); normalised",
                        r.length()
                    ));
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
        // The one parents-first order (sinew_anim::topological_order); nodes never placed
        // lie on or below a cycle.
        let parents: Vec<Option<usize>> = nodes.iter().map(|n| n.parent).collect();
        let order = sinew_anim::topological_order(&parents).map_err(|e| match e {
            sinew_anim::AnimError::Cycle { joint, .. } => {
                invalid("node", joint, "is part of a cycle in the node hierarchy")
            }
            e => GltfError::new(ErrorKind::Invalid, "nodes", e.to_string()),
        })?;
        // Depth cap, in the parents-first order (iterative: a parent's depth is known first).
        let mut depth = vec![0usize; n];
        for &i in &order {
            depth[i] = nodes[i].parent.map_or(1, |p| depth[p] + 1);
            if depth[i] > self.options.max_depth {
                return Err(GltfError::new(
                    ErrorKind::Limit,
                    format!("node {i}"),
                    format!(
                        "lies {} levels deep; the hierarchy limit is {} (LoadOptions::max_depth)",
                        depth[i], self.options.max_depth
                    ),
                ));
            }
        }
        Ok((nodes, order))
    }

    /// Checks node → mesh/skin references and joint indices against the skin of each instance.
    pub(super) fn check_instances(&self, model: &mut Model) -> Result<()> {
        for i in 0..model.nodes.len() {
            let node = &model.nodes[i];
            let Some(m) = node.mesh else {
                if node.skin.is_some() {
                    self.warn(format!("node {i}: has a skin but no mesh; skin ignored"));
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
                            self.warn(format!(
                                "node {i}: skinned, but mesh {m} primitive {pi} has no JOINTS_0; drawn rigidly"
                            ));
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
                        self.warn(format!(
                            "node {i}: mesh {m} has JOINTS_0 but the node has no skin; drawn rigidly"
                        ));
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

    pub(super) fn scene_roots(&self, model: &Model) -> Result<Vec<usize>> {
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
