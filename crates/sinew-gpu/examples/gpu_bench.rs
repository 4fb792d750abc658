//! Real-GPU benchmark (run by `scripts/gpu-bench`): GPU skinning LBS / DQS / CoR over
//! `--vertices` (default 10,000,000) vertices batched (instances of 100,000 vertices, 4
//! influences, 64-joint palettes), the GPU lattice (B-spline 4×4×4, bound once) over the same
//! vertices, and one frame of `--foxes` (default 10,000) Fox characters through the ECS
//! `Runtime` with their meshes adopted by the `GpuBackend`.
//!
//! Reports per case the median of `--frames` frames (upload + dispatch + wait), vertices/s, the
//! bytes the stage moves per vertex and the achieved fraction of the card's peak memory
//! bandwidth, with the adapter's name. The peak comes from `SINEW_GPU_PEAK_GBPS` or a small
//! table of known cards; on a software adapter (llvmpipe) it says the figures are for
//! regressions only.

use std::sync::Arc;
use std::time::Instant;

use glam::{Affine3A, Quat, Vec3};
use sinew_deform::lattice::{Lattice, LatticeBasis};
use sinew_deform::skin::{SkinBinding, SkinMethod};
use sinew_ecs::{CharacterModel, MeshMode, Runtime, RuntimeConfig, SpawnParams};
use sinew_gpu::ecs::GpuBackend;
use sinew_gpu::{
    DeformBatch, Deformers, GpuContext, LatticeBindMode, LatticeDesc, MeshDesc, SkinDesc,
};
use sinew_math::SkinPalette;

const INSTANCE_VERTS: usize = 100_000;
const JOINTS: usize = 64;
const K: usize = 4;

/// Peak DRAM bandwidth (GB/s) of cards whose adapter names contain the key (first match).
const PEAKS: &[(&str, f64)] = &[
    ("H200", 4800.0),
    ("H100 PCIe", 2000.0),
    ("H100", 3350.0),
    ("A100-SXM4-80GB", 2039.0),
    ("A100", 1555.0),
    ("L40S", 864.0),
    ("L4", 300.0),
    ("RTX 4090", 1008.0),
    ("A10G", 600.0),
    ("T4", 320.0),
];

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn report(name: &str, vertices: usize, bytes_per_vertex: f64, secs: f64, peak: Option<f64>) {
    let vps = vertices as f64 / secs;
    let gbps = vps * bytes_per_vertex / 1e9;
    let frac = peak.map_or("n/a".to_string(), |p| format!("{:.1} %", 100.0 * gbps / p));
    println!(
        "{name:28} {:>10.3} ms {:>12.3e} vert/s {:>6.0} B/vert {:>9.1} GB/s  peak {frac}",
        secs * 1e3,
        vps,
        bytes_per_vertex,
        gbps
    );
}

fn main() -> anyhow::Result<()> {
    let vertices = arg("--vertices", 10_000_000);
    let frames = arg("--frames", 20).max(1);
    let foxes = arg("--foxes", 10_000);
    let ctx = GpuContext::new()?;
    let info = &ctx.info;
    println!("adapter: {}", ctx.describe());
    let software = info.device_type == sinew_gpu::wgpu::DeviceType::Cpu
        || info.name.to_lowercase().contains("llvmpipe");
    let peak = std::env::var("SINEW_GPU_PEAK_GBPS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .or_else(|| {
            PEAKS
                .iter()
                .find(|(k, _)| info.name.contains(k))
                .map(|p| p.1)
        });
    if software {
        println!(
            "NOTE: software adapter ({}): these figures are CPU rasteriser timings for regressions only, not GPU performance",
            info.name
        );
    }
    match peak {
        Some(p) => println!("peak memory bandwidth: {p} GB/s"),
        None => println!("peak memory bandwidth unknown: set SINEW_GPU_PEAK_GBPS for the fraction"),
    }

    // One instance's mesh: a random-ish cloud, 4 influences, CoR centres from the weights'
    // joint (the work does not depend on their values).
    let n = INSTANCE_VERTS;
    let instances = vertices.div_ceil(n).max(1);
    let mut p = Vec::with_capacity(n);
    let mut nr = Vec::with_capacity(n);
    let (mut j, mut w) = (Vec::with_capacity(n * K), Vec::with_capacity(n * K));
    for v in 0..n {
        let a = v as f32 * 0.37;
        let y = v as f32 / n as f32 * 2.0;
        p.push(Vec3::new(a.cos() * 0.2, y, a.sin() * 0.2));
        nr.push(Vec3::new(a.cos(), 0.0, a.sin()));
        let base = (v * JOINTS / n) as u16;
        for k in 0..K as u16 {
            j.push((base + k * 7) % JOINTS as u16);
        }
        w.extend([0.4, 0.3, 0.2, 0.1]);
    }
    let mut binding = SkinBinding::new(K, j, w, JOINTS)?;
    binding.set_cor_centres(p.iter().map(|q| Vec3::new(0.0, q.y, 0.0)).collect())?;
    let skin = SkinDesc {
        influences: K,
        joints: binding.joints(),
        weights: binding.weights(),
        palette_len: JOINTS,
        cor_centres: binding.cor_centres(),
    };
    let desc = MeshDesc {
        positions: &p,
        normals: &nr,
        morph: None,
        skin: Some(skin),
        lattice: None,
        tangents: None,
        warp: None,
    };
    let deformers = Deformers::new(&ctx);
    let total = instances * n;
    println!("skinning: {instances} instances × {n} vertices = {total} vertices, K = {K}");
    let palettes: Vec<SkinPalette> = (0..2)
        .map(|f| {
            let mats: Vec<Affine3A> = (0..JOINTS)
                .map(|i| {
                    let a = f as f32 * 0.3 + i as f32 * 0.1;
                    Affine3A::from_rotation_translation(
                        Quat::from_rotation_y(a),
                        Vec3::new(0.0, 0.01 * a.sin(), 0.0),
                    )
                })
                .collect();
            let mut pal = SkinPalette::with_len(JOINTS);
            pal.set_from_matrices(&mats);
            pal
        })
        .collect();
    {
        let mut batch = DeformBatch::new(&ctx, &deformers, &vec![desc; instances])?;
        // Bytes per vertex: rest vertex 32 in, K (joint, weight) pairs 8 each, the vertex's
        // instance index 4, deformed vertex 32 out; CoR also reads its 16-byte centre.
        for (name, method, bytes) in [
            ("skin LBS", SkinMethod::Lbs, 68.0 + 8.0 * K as f64),
            ("skin DQS", SkinMethod::Dqs, 68.0 + 8.0 * K as f64),
            ("skin CoR", SkinMethod::Cor, 84.0 + 8.0 * K as f64),
        ] {
            batch.set_method_all(method);
            let mut t = Vec::with_capacity(frames);
            for f in 0..frames + 2 {
                let start = Instant::now();
                for i in 0..instances {
                    batch.set_palette(i, &palettes[f % 2])?;
                }
                batch.run(&ctx);
                ctx.wait()?;
                if f >= 2 {
                    t.push(start.elapsed().as_secs_f64());
                }
            }
            report(name, total, bytes, median(t), peak);
        }
    }
    {
        let lattice = Lattice::from_bounds(
            Vec3::new(-0.3, -0.1, -0.3),
            Vec3::new(0.3, 2.1, 0.3),
            [4, 4, 4],
            LatticeBasis::BSpline,
        )?;
        let ldesc = MeshDesc {
            skin: None,
            lattice: Some(LatticeDesc {
                lattice: &lattice,
                bind: LatticeBindMode::Once,
            }),
            ..desc
        };
        let mut batch = DeformBatch::new(&ctx, &deformers, &vec![ldesc; instances])?;
        let mut moved = lattice.clone();
        let mut t = Vec::with_capacity(frames);
        for f in 0..frames + 2 {
            let d: Vec<Vec3> = (0..moved.len())
                .map(|i| Vec3::splat(0.001 * ((i + f) % 7) as f32))
                .collect();
            moved.set_displacements(&d)?;
            let start = Instant::now();
            for i in 0..instances {
                batch.set_lattice(i, &moved)?;
            }
            batch.run(&ctx);
            ctx.wait()?;
            if f >= 2 {
                t.push(start.elapsed().as_secs_f64());
            }
        }
        // Rest vertex 32 in, box coordinates 16, instance index 4, vertex 32 out.
        report("lattice B-spline 4x4x4", total, 84.0, median(t), peak);
    }
    if foxes > 0 {
        let dir = sinew_testdata::shared_dir();
        let g = sinew_gltf::load(dir.join("gltf/Fox/Fox.glb"))?;
        let model: Arc<CharacterModel> = CharacterModel::from_gltf(&g, "Fox")?;
        let walk = model.clip_index("Walk");
        let mut rt = Runtime::new(RuntimeConfig::default())?;
        let mut meshes = Vec::new();
        for i in 0..foxes {
            let e = rt.spawn(
                &model,
                &SpawnParams {
                    clip: walk,
                    time: 0.01 * i as f32,
                    meshes: MeshMode::Cpu(SkinMethod::Lbs),
                    ..SpawnParams::default()
                },
            )?;
            meshes.extend_from_slice(rt.meshes(e));
        }
        let mut backend = GpuBackend::new();
        backend.adopt(&ctx, &deformers, rt.world_mut(), &meshes)?;
        let fox_vertices = backend.batch().map_or(0, |b| b.vertex_count() as usize);
        let (mut cpu, mut gpu) = (Vec::new(), Vec::new());
        for f in 0..frames + 2 {
            let a = Instant::now();
            rt.run_frame();
            let b = Instant::now();
            backend.run(&ctx, rt.world())?;
            ctx.wait()?;
            if f >= 2 {
                cpu.push((b - a).as_secs_f64());
                gpu.push(b.elapsed().as_secs_f64());
            }
        }
        let (c, g) = (median(cpu), median(gpu));
        println!(
            "fox crowd: {foxes} Foxes, {fox_vertices} vertices on the GPU: CPU schedule {:.2} ms, GPU upload + deform + wait {:.2} ms, frame {:.2} ms",
            c * 1e3,
            g * 1e3,
            (c + g) * 1e3
        );
        report("fox crowd GPU deform", fox_vertices, 100.0, g, peak);
    }
    Ok(())
}
