//! Demo section: a crowd of built-in characters simulated for a few seconds through the
//! Sinew runtime (half skinned with LBS, half with DQS, a quarter on update-rate LOD, all
//! cross-fading walk/run), ending with a short summary written to `crowd.json`.
//!
//! Also home of the two model loaders `simulate` and the demo share: the built-in character
//! and a glTF file turned into a `CharacterModel`.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use glam::Affine3A;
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

/// Loads a glTF file as a shared model ([`CharacterModel::from_gltf`]: every node a joint,
/// every skin and animation converted, every skinned triangle primitive a mesh).
pub fn model_from_gltf(path: &Path) -> anyhow::Result<Arc<CharacterModel>> {
    let g = sinew_gltf::load(path).with_context(|| format!("loading {}", path.display()))?;
    let name = path
        .file_name()
        .map_or_else(|| g.name.clone(), |n| n.to_string_lossy().into_owned());
    Ok(CharacterModel::from_gltf(&g, &name)?)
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
    let (mut times, joints, vertices) = run_crowd(&mut rt, &setup, &crowd, |rt, _| {
        event_count += rt.events().len();
        bar.inc(1);
    });
    bar.finish_and_clear();
    let total_s = times.total_ms / 1e3;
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
    let frame = Stat::of(&mut times.frame_ms);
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
