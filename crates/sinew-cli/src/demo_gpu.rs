//! Demo section `gpu`: pictures rendered on the GPU, when an adapter is present —
//! `gpu_arms.png` (twist arm at 160° and bent arm at 100°, LBS left, DQS right) and
//! `gpu_lattice.png` (the bent arm deformed by a 3×3×3 lattice after DQS, with its cage).
//! Without an adapter it says so and leaves the CPU outputs of the other sections as they are.

use std::path::Path;

use anyhow::Context as _;
use glam::{Mat4, Vec3};
use sinew_assets::arms;
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{
    DeformBatch, Deformers, DrawMesh, GpuContext, LatticeDesc, LineVertex, MeshDesc,
    OffscreenTarget, OrbitCamera, PointSprite, Renderer, Scene, SkinDesc, bernstein_binding,
};
use sinew_math::SkinPalette;

fn save(target: &OffscreenTarget, ctx: &GpuContext, path: &Path) -> anyhow::Result<()> {
    let (w, h) = target.size();
    let rgba = target.read_rgba(ctx)?;
    image::save_buffer(path, &rgba, w, h, image::ExtendedColorType::Rgba8)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!("demo gpu: wrote {}", path.display());
    Ok(())
}

/// Runs this demo section, writing under `out`.
pub fn run(out: &Path) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_gpu").entered();
    let ctx = match GpuContext::new() {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("demo gpu: skipped, {e}");
            return Ok(());
        }
    };
    eprintln!("demo gpu: adapter {}", ctx.describe());
    let deformers = Deformers::new(&ctx);
    let rig = arms::twist_arm();
    let skin = SkinDesc {
        influences: rig.influences,
        joints: &rig.joints,
        weights: &rig.weights,
        palette_len: 2,
    };
    let mesh = MeshDesc {
        positions: &rig.positions,
        normals: &rig.normals,
        morph: None,
        skin: Some(skin),
        lattice: None,
    };
    // Instances: twist LBS, twist DQS, bend LBS, bend DQS — one batch, one dispatch.
    let mut batch = DeformBatch::new(&ctx, &deformers, &[mesh; 4])?;
    let mut pal = SkinPalette::with_len(2);
    let pose_palette = |pose: [glam::Affine3A; 2], pal: &mut SkinPalette| {
        let m: Vec<glam::Affine3A> = pose
            .iter()
            .zip(&rig.inverse_bind)
            .map(|(g, ib)| *g * *ib)
            .collect();
        pal.set_from_matrices(&m);
    };
    pose_palette(arms::twist_pose(160f32.to_radians()), &mut pal);
    batch.set_palette(0, &pal)?;
    batch.set_palette(1, &pal)?;
    pose_palette(arms::bend_pose(100f32.to_radians()), &mut pal);
    batch.set_palette(2, &pal)?;
    batch.set_palette(3, &pal)?;
    for (i, m) in [
        SkinMethod::Lbs,
        SkinMethod::Dqs,
        SkinMethod::Lbs,
        SkinMethod::Dqs,
    ]
    .into_iter()
    .enumerate()
    {
        batch.set_method(i, m)?;
    }
    batch.run(&ctx);
    let indices = sinew_gpu::index_buffer(&ctx, &rig.indices);
    let offsets = [
        Vec3::new(-0.4, 0.25, 0.0),
        Vec3::new(0.4, 0.25, 0.0),
        Vec3::new(-0.4, -0.35, 0.0),
        Vec3::new(0.4, -0.35, 0.0),
    ];
    let meshes: Vec<DrawMesh<'_>> = (0..4)
        .map(|i| DrawMesh {
            vertices: batch.output(),
            base_vertex: batch.instances()[i].vertices.start as i32,
            indices: &indices,
            index_count: rig.indices.len() as u32,
            model: Mat4::from_translation(offsets[i] - Vec3::new(arms::ARM_LENGTH / 2.0, 0.0, 0.0)),
            color: if i % 2 == 0 {
                [0.85, 0.45, 0.35, 1.0]
            } else {
                [0.35, 0.6, 0.85, 1.0]
            },
        })
        .collect();
    let target = OffscreenTarget::new(&ctx, 640, 480)?;
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let orbit = OrbitCamera {
        target: Vec3::new(0.0, -0.05, 0.0),
        distance: 1.6,
        yaw: 0.35,
        pitch: 0.3,
        fov_y: 0.8,
    };
    let mut scene = Scene::new(orbit.camera(640.0 / 480.0));
    scene.meshes = &meshes;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    save(&target, &ctx, &out.join("gpu_arms.png"))?;

    // Lattice: the bent arm under DQS, then a 3×3×3 Bernstein lattice with the middle layer pushed.
    let rig = arms::bent_arm();
    let lo = Vec3::new(-0.05, -0.12, -0.12);
    let hi = Vec3::new(arms::ARM_LENGTH + 0.05, 0.12, 0.12);
    let res = [3, 3, 3];
    let (ranges, entries) = bernstein_binding(lo, hi, res, &rig.positions)?;
    let lattice = LatticeDesc {
        control_points: 27,
        ranges: &ranges,
        entries: &entries,
    };
    let skin = SkinDesc {
        influences: rig.influences,
        joints: &rig.joints,
        weights: &rig.weights,
        palette_len: 2,
    };
    let mesh = MeshDesc {
        positions: &rig.positions,
        normals: &rig.normals,
        morph: None,
        skin: Some(skin),
        lattice: Some(lattice),
    };
    let mut batch = DeformBatch::new(&ctx, &deformers, &[mesh])?;
    pose_palette(arms::bend_pose(45f32.to_radians()), &mut pal);
    batch.set_palette(0, &pal)?;
    batch.set_method(0, SkinMethod::Dqs)?;
    let mut rest = Vec::new();
    let mut disp = Vec::new();
    for k in 0..3 {
        for j in 0..3 {
            for i in 0..3 {
                let f = Vec3::new(i as f32, j as f32, k as f32) / 2.0;
                rest.push(lo + (hi - lo) * f);
                // Inflate the middle slab (i = 1) outwards, squash the far end.
                let c = Vec3::new(0.0, j as f32 - 1.0, k as f32 - 1.0);
                disp.push(if i == 1 {
                    c * 0.08
                } else if i == 2 {
                    -c * 0.04
                } else {
                    Vec3::ZERO
                });
            }
        }
    }
    batch.set_lattice_displacements(0, &disp)?;
    batch.run(&ctx);
    let mut lines = Vec::new();
    let color = [0.3, 0.8, 1.0, 1.0];
    let p = |i: usize, j: usize, k: usize| {
        (rest[i + 3 * (j + 3 * k)] + disp[i + 3 * (j + 3 * k)]).to_array()
    };
    for k in 0..3 {
        for j in 0..3 {
            for i in 0..3 {
                for (di, dj, dk) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                    if i + di < 3 && j + dj < 3 && k + dk < 3 {
                        lines.push(LineVertex {
                            position: p(i, j, k),
                            color,
                        });
                        lines.push(LineVertex {
                            position: p(i + di, j + dj, k + dk),
                            color,
                        });
                    }
                }
            }
        }
    }
    let points: Vec<PointSprite> = rest
        .iter()
        .zip(&disp)
        .map(|(r, d)| PointSprite {
            position: (*r + *d).to_array(),
            size: 4.0,
            color: [0.2, 1.0, 0.6, 1.0],
        })
        .collect();
    let meshes = [DrawMesh {
        vertices: batch.output(),
        base_vertex: 0,
        indices: &indices,
        index_count: rig.indices.len() as u32,
        model: Mat4::IDENTITY,
        color: [0.8, 0.6, 0.4, 1.0],
    }];
    let orbit = OrbitCamera {
        target: Vec3::new(0.3, 0.05, 0.0),
        distance: 0.9,
        yaw: 0.5,
        pitch: 0.35,
        fov_y: 0.8,
    };
    let mut scene = Scene::new(orbit.camera(640.0 / 480.0));
    scene.meshes = &meshes;
    scene.lines = &lines;
    scene.points = &points;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    save(&target, &ctx, &out.join("gpu_lattice.png"))?;
    Ok(())
}
