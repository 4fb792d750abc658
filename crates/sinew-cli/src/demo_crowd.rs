//! Demo section: a crowd of built-in characters simulated for a few seconds through the
//! Sinew runtime (half skinned with LBS, half with DQS, a quarter on update-rate LOD, all
//! cross-fading walk/run), ending with a short summary written to `crowd.json`.
//!
//! Also home of the two model loaders `simulate` and the demo share: the built-in character
//! and a glTF file turned into a `CharacterModel`.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use glam::{Affine3A, Quat, Vec3};
use sinew_anim::{ClipBuilder, Interpolation, JointDef, Skeleton, Skin, Transform};
use sinew_deform::skin::{SkinBinding, SkinMethod};
use sinew_ecs::{CharacterModel, MeshAsset, MeshMode, Runtime, RuntimeConfig, UpdateRate};

use crate::simulate::{Setup, Stat, pick_clips, run_crowd, spawn_crowd};

/// The built-in procedural character as a shared model.
pub fn builtin_model() -> anyhow::Result<Arc<CharacterModel>> {
    let c = sinew_assets::character::character();
    let m = c.mesh;
    let binding = SkinBinding::new(m.influences, m.joints, m.weights, c.skin.len())
        .context("built-in character skin binding")?;
    let mesh = MeshAsset::new(
        "character",
        m.positions,
        Some(m.normals),
        None,
        m.indices,
        Some((0, binding)),
    )?;
    Ok(CharacterModel::new(
        "built-in character",
        c.skeleton,
        vec![c.skin],
        c.clips,
        vec![mesh],
    )?)
}

/// Loads a glTF file as a shared model: every node is a joint (nodes given as a matrix are
/// decomposed to T/R/S), every skin and animation is converted, and every skinned triangle
/// primitive becomes a mesh (unskinned primitives are left out: the crowd only deforms
/// skinned meshes).
pub fn model_from_gltf(path: &Path) -> anyhow::Result<Arc<CharacterModel>> {
    let g = sinew_gltf::load(path).with_context(|| format!("loading {}", path.display()))?;
    let name = path
        .file_name()
        .map_or_else(|| g.name.clone(), |n| n.to_string_lossy().into_owned());
    let joints: Vec<JointDef> = g
        .nodes
        .iter()
        .map(|n| {
            let (s, r, t) = match n.matrix {
                Some(m) => m.to_scale_rotation_translation(),
                None => (n.scale, n.rotation, n.translation),
            };
            JointDef::new(
                n.name.clone(),
                n.parent,
                Transform::new(t, r.normalize(), s),
            )
        })
        .collect();
    let (skeleton, remap) = Skeleton::new(joints).with_context(|| format!("{name}: skeleton"))?;
    let joint_of = |node: usize| -> anyhow::Result<usize> {
        remap
            .old_to_new
            .get(node)
            .map(|&j| usize::from(j))
            .with_context(|| format!("{name}: node {node} is not in the skeleton"))
    };
    let mut skins = Vec::with_capacity(g.skins.len());
    for (si, s) in g.skins.iter().enumerate() {
        let js = s
            .joints
            .iter()
            .map(|&n| joint_of(n).map(|j| j as u16))
            .collect::<anyhow::Result<Vec<u16>>>()?;
        let ib = s
            .inverse_bind
            .iter()
            .map(|m| Affine3A::from_mat4(*m))
            .collect();
        skins.push(Skin::new(&skeleton, js, ib).with_context(|| format!("{name}: skin {si}"))?);
    }
    let mut clips = Vec::with_capacity(g.animations.len());
    for (ai, a) in g.animations.iter().enumerate() {
        let mut b = ClipBuilder::new(a.name.clone()).duration(a.end.max(0.0));
        for c in &a.channels {
            let interp = match c.interpolation {
                sinew_gltf::Interpolation::Step => Interpolation::Step,
                sinew_gltf::Interpolation::Linear => Interpolation::Linear,
                sinew_gltf::Interpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let j = joint_of(c.node)?;
            b = match c.property {
                sinew_gltf::Property::Translation => b.translation(
                    j,
                    interp,
                    &c.times,
                    &c.values
                        .chunks_exact(3)
                        .map(Vec3::from_slice)
                        .collect::<Vec<_>>(),
                ),
                sinew_gltf::Property::Scale => b.scale(
                    j,
                    interp,
                    &c.times,
                    &c.values
                        .chunks_exact(3)
                        .map(Vec3::from_slice)
                        .collect::<Vec<_>>(),
                ),
                sinew_gltf::Property::Rotation => b.rotation(
                    j,
                    interp,
                    &c.times,
                    &c.values
                        .chunks_exact(4)
                        .map(Quat::from_slice)
                        .collect::<Vec<_>>(),
                ),
                sinew_gltf::Property::Weights => {
                    b.morph_weights(0, c.width, interp, &c.times, &c.values)
                }
            };
        }
        clips.push(
            b.build()
                .with_context(|| format!("{name}: animation {ai} `{}`", a.name))?,
        );
    }
    let mut meshes = Vec::new();
    for node in &g.nodes {
        let (Some(mi), Some(si)) = (node.mesh, node.skin) else {
            continue;
        };
        let mesh = g
            .meshes
            .get(mi)
            .with_context(|| format!("{name}: node `{}` mesh {mi}", node.name))?;
        let palette_len = skins
            .get(si)
            .with_context(|| format!("{name}: node `{}` skin {si}", node.name))?
            .len();
        for (pi, p) in mesh.primitives.iter().enumerate() {
            if p.influences == 0 || p.mode != sinew_gltf::PrimitiveMode::Triangles {
                continue;
            }
            let label = format!("{}/{}#{pi}", name, mesh.name);
            let binding = SkinBinding::new(
                p.influences,
                p.joints.clone(),
                p.weights.clone(),
                palette_len,
            )
            .with_context(|| format!("{label}: skin binding"))?;
            meshes.push(MeshAsset::new(
                label,
                p.positions.clone(),
                p.normals.clone(),
                p.tangents.clone(),
                p.indices.clone().unwrap_or_default(),
                Some((si, binding)),
            )?);
        }
    }
    Ok(CharacterModel::new(name, skeleton, skins, clips, meshes)?)
}

/// Runs the crowd section, writing `crowd.json` under `out`.
pub fn run(out: &Path) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_crowd").entered();
    let model = builtin_model()?;
    let (count, seconds, hz) = (64usize, 3.0f64, 60.0f64);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rt = Runtime::new(RuntimeConfig {
        hz,
        threads,
        ..RuntimeConfig::default()
    })?;
    let frames = (seconds * hz) as u64;
    let setup = Setup {
        model: &model,
        count,
        frames,
        meshes: MeshMode::Cpu(SkinMethod::Lbs),
        fade_period: 1.0,
    };
    let crowd = spawn_crowd(&mut rt, &setup)?;
    // Odd characters use DQS; every fourth is animated every other frame.
    for (i, &c) in crowd.iter().enumerate() {
        if i % 2 == 1 {
            for m in rt.meshes(c).to_vec() {
                if let Some(mut s) = rt.world_mut().get_mut::<sinew_ecs::DeformerStack>(m) {
                    s.set_skin_method(SkinMethod::Dqs);
                }
            }
        }
        if i % 4 == 3 {
            rt.world_mut().entity_mut(c).insert(UpdateRate {
                interval: 2,
                offset: i as u32,
            });
        }
    }
    let bar = indicatif::ProgressBar::new(frames);
    let mut event_count = 0usize;
    let (mut frame_ms, _, joints, vertices) = run_crowd(&mut rt, &setup, &crowd, |rt, _| {
        event_count += rt.events().len();
        bar.inc(1);
    });
    bar.finish_and_clear();
    let total_s: f64 = frame_ms.iter().sum::<f64>() / 1e3;
    let mut bounds = sinew_ecs::Aabb::EMPTY;
    for &c in &crowd {
        let place = rt
            .world()
            .get::<sinew_ecs::CharacterTransform>(c)
            .map_or(Affine3A::IDENTITY, |t| t.0);
        for &m in rt.meshes(c) {
            if let Some(b) = rt.deformed(m).and_then(|d| d.bounds) {
                for p in [b.min, b.max] {
                    let w = place.transform_point3(p);
                    bounds.min = bounds.min.min(w);
                    bounds.max = bounds.max.max(w);
                }
            }
        }
    }
    let (a, b) = pick_clips(&model);
    let clip_names: Vec<&str> = [Some(a), b]
        .into_iter()
        .flatten()
        .map(|c| model.clips[c].name())
        .collect();
    let frame = Stat::of(&mut frame_ms);
    let summary = serde_json::json!({
        "characters": count,
        "joints_per_character": model.joint_count(),
        "vertices_per_character": model.vertex_count(),
        "clips": clip_names,
        "seconds": seconds,
        "frames": frames,
        "threads": rt.threads(),
        "frame_ms": frame,
        "joints_per_s": joints as f64 / total_s.max(1e-12),
        "vertices_per_s": vertices as f64 / total_s.max(1e-12),
        "events": event_count,
        "crowd_bounds": { "min": bounds.min.to_array(), "max": bounds.max.to_array() },
        "state_hash": format!("{:016x}", rt.state_hash()),
    });
    let path = out.join("crowd.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "crowd: {count} characters × {} joints / {} vertices, {frames} frames ({seconds} s at {hz} Hz), LBS+DQS, cross-fading {}",
        model.joint_count(),
        model.vertex_count(),
        clip_names.join("/")
    );
    println!(
        "crowd: frame {:.2} ms mean ({:.2} p95), {:.2e} joints/s, {:.2e} vertices/s, {event_count} events, state {:016x} -> {}",
        frame.mean,
        frame.p95,
        joints as f64 / total_s.max(1e-12),
        vertices as f64 / total_s.max(1e-12),
        rt.state_hash(),
        path.display()
    );
    Ok(())
}
