//! Demo section `gpu`: pictures rendered on the GPU, when an adapter is present —
//! `gpu_arms.png` (twist arm at 160° and bent arm at 100°, LBS left, DQS right),
//! `gpu_lattice.png` (the lattice section's figure bent by the GPU lattice stage, with its
//! cage) and `gpu_warp.png` (the test image warped by MLS, drawn as a textured grid).
//! Without an adapter it says so and leaves the CPU outputs of the other sections as they are.

use std::path::Path;

use anyhow::Context as _;
use glam::{Mat4, Vec2, Vec3};
use sinew_assets::arms;
use sinew_deform::lattice::{Lattice, LatticeBasis, LatticeBinding, LatticeInput, LatticeOutput};
use sinew_deform::skin::SkinMethod;
use sinew_deform::warp::{ImageWarp, MlsMethod};
use sinew_gpu::{
    Camera, DeformBatch, Deformers, DrawMesh, GpuContext, GridVertex, LatticeBindMode, LatticeDesc,
    LineVertex, MeshDesc, OffscreenTarget, OrbitCamera, PointSprite, Renderer, Scene, SkinDesc,
};
use sinew_math::SkinPalette;

use crate::demo_lattice_warp;

fn save(target: &OffscreenTarget, ctx: &GpuContext, path: &Path) -> anyhow::Result<()> {
    let (w, h) = target.size();
    let rgba = target.read_rgba(ctx)?;
    image::save_buffer(path, &rgba, w, h, image::ExtendedColorType::Rgba8)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("  wrote {}", path.display());
    Ok(())
}

/// Runs this demo section, writing under `out`.
pub fn run(out: &Path) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_gpu").entered();
    let ctx = match GpuContext::new() {
        Ok(ctx) => ctx,
        Err(e) => {
            println!("gpu demo: skipped, no GPU pictures ({e}); the CPU outputs above stand");
            return Ok(());
        }
    };
    println!("gpu demo on {}:", ctx.describe());
    let deformers = Deformers::new(&ctx);
    let rig = arms::twist_arm();
    let skin = SkinDesc {
        influences: rig.influences,
        joints: &rig.joints,
        weights: &rig.weights,
        palette_len: 2,
        cor_centres: None,
    };
    let mesh = MeshDesc {
        positions: &rig.positions,
        normals: &rig.normals,
        morph: None,
        skin: Some(skin),
        lattice: None,
        tangents: None,
        warp: None,
    };
    // Instances: twist LBS, twist DQS, bend LBS, bend DQS — one batch, one dispatch.
    let mut batch = DeformBatch::new(&ctx, &deformers, &[mesh; 4])?;
    let mut pal = SkinPalette::with_len(2);
    // The rig's own palette rule (`ArmRig::skin_matrices`, as the CPU arms section uses).
    let pose_palette = |pose: [glam::Affine3A; 2], pal: &mut SkinPalette| {
        pal.set_from_matrices(&rig.skin_matrices(&pose));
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
            look: None,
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

    lattice_character(&ctx, &deformers, &mut renderer, &target, out)?;
    warped_image(&ctx, &mut renderer, out)?;
    Ok(())
}

/// `gpu_lattice.png`: the demo's procedural figure bent by the same 4×4×4 Bernstein lattice as
/// the CPU section (`lattice_bernstein.obj`), deformed by the GPU lattice stage, with its cage.
fn lattice_character(
    ctx: &GpuContext,
    deformers: &Deformers,
    renderer: &mut Renderer,
    target: &OffscreenTarget,
    out: &Path,
) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_gpu_lattice").entered();
    let mesh = demo_lattice_warp::figure();
    let (lo, hi) = (Vec3::new(-0.6, -0.05, -0.35), Vec3::new(0.6, 2.0, 0.35));
    let res = [4, 4, 4];
    let mut lattice = Lattice::from_bounds(lo, hi, res, LatticeBasis::Bernstein)?;
    demo_lattice_warp::pose_lattice(&mut lattice)?;
    // One binding, made on the CPU, for both paths.
    let binding = LatticeBinding::bind(&lattice, &mesh.positions)?;
    let desc = MeshDesc {
        positions: &mesh.positions,
        normals: &mesh.normals,
        morph: None,
        skin: None,
        lattice: Some(LatticeDesc {
            lattice: &lattice,
            bind: LatticeBindMode::Cpu(&binding),
        }),
        tangents: None,
        warp: None,
    };
    let mut batch = DeformBatch::new(ctx, deformers, &[desc])?;
    batch.run(ctx);
    // The CPU kernel on the same lattice, to report the agreement.
    let n = mesh.positions.len();
    let (mut cp, mut cn) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
    sinew_deform::lattice::deform(
        &lattice,
        &binding,
        &LatticeInput {
            positions: &mesh.positions,
            normals: Some(&mesh.normals),
            tangents: None,
        },
        &mut LatticeOutput {
            positions: &mut cp,
            normals: Some(&mut cn),
            tangents: None,
        },
    )?;
    let (gp, _) = batch.read_back(ctx, 0)?;
    let worst = gp
        .iter()
        .zip(&cp)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    let color = [0.3, 0.8, 1.0, 1.0];
    let point = |i: usize, j: usize, k: usize| -> anyhow::Result<[f32; 3]> {
        Ok(lattice.control_point(i, j, k)?.to_array())
    };
    let mut lines = Vec::new();
    let mut points = Vec::new();
    for k in 0..res[2] {
        for j in 0..res[1] {
            for i in 0..res[0] {
                for (di, dj, dk) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                    if i + di < res[0] && j + dj < res[1] && k + dk < res[2] {
                        lines.push(LineVertex {
                            position: point(i, j, k)?,
                            color,
                        });
                        lines.push(LineVertex {
                            position: point(i + di, j + dj, k + dk)?,
                            color,
                        });
                    }
                }
                points.push(PointSprite {
                    position: point(i, j, k)?,
                    size: 4.0,
                    color: [0.2, 1.0, 0.6, 1.0],
                });
            }
        }
    }
    let indices = sinew_gpu::index_buffer(ctx, &mesh.indices);
    let meshes = [DrawMesh {
        vertices: batch.output(),
        base_vertex: 0,
        indices: &indices,
        index_count: mesh.indices.len() as u32,
        model: Mat4::IDENTITY,
        color: [0.8, 0.6, 0.4, 1.0],
        look: None,
    }];
    let (w, h) = target.size();
    let orbit = OrbitCamera {
        target: Vec3::new(0.1, 1.0, 0.0),
        distance: 3.6,
        yaw: 0.5,
        pitch: 0.25,
        fov_y: 0.8,
    };
    let mut scene = Scene::new(orbit.camera(w as f32 / h as f32));
    scene.meshes = &meshes;
    scene.lines = &lines;
    scene.points = &points;
    target.render(ctx, renderer, &scene, |_| {});
    save(target, ctx, &out.join("gpu_lattice.png"))?;
    println!("  gpu lattice: {n} vertices, max |GPU - CPU| = {worst:.2e} m");
    Ok(())
}

/// `gpu_warp.png`: the CPU section's test image warped by rigid MLS with the same handles
/// (`warp_rigid.png`), the grid moved on the CPU and drawn by the GPU as a textured grid.
fn warped_image(ctx: &GpuContext, renderer: &mut Renderer, out: &Path) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_gpu_warp").entered();
    let (w, h) = (512u32, 512u32);
    let cells = 64;
    let src = demo_lattice_warp::test_image(w, h);
    let mut warp = ImageWarp::new(
        w,
        h,
        MlsMethod::Rigid,
        1.0,
        cells,
        &demo_lattice_warp::WARP_REST,
    )?;
    warp.deform_grid(&demo_lattice_warp::WARP_TARGETS)?;
    let n = cells + 1;
    let vertices: Vec<GridVertex> = warp
        .deformed_grid()
        .iter()
        .enumerate()
        .map(|(k, d)| GridVertex {
            position: (*d + Vec2::splat(0.5)).to_array(),
            uv: [(k % n) as f32 / cells as f32, (k / n) as f32 / cells as f32],
        })
        .collect();
    let mut indices = Vec::with_capacity(cells * cells * 6);
    for j in 0..cells as u32 {
        for i in 0..cells as u32 {
            let a = j * n as u32 + i;
            let n = n as u32;
            indices.extend([a, a + 1, a + n + 1, a, a + n + 1, a + n]);
        }
    }
    let grid = renderer.create_grid(ctx, src.as_raw(), w, h, &vertices, &indices)?;
    let target = OffscreenTarget::new(ctx, w, h)?;
    let grids = [&grid];
    let mut scene = Scene::new(Camera::pixels(w as f32, h as f32));
    scene.grids = &grids;
    scene.clear = Some([0.0, 0.0, 0.0, 0.0]);
    target.render(ctx, renderer, &scene, |_| {});
    save(&target, ctx, &out.join("gpu_warp.png"))?;
    // Agreement with the CPU rasteriser (bilinear both ways; edges differ by filtering).
    let mut cpu = image::RgbaImage::new(w, h);
    warp.warp(&demo_lattice_warp::WARP_TARGETS, &src, &mut cpu)?;
    let gpu = target.read_rgba(ctx)?;
    let mean = gpu
        .iter()
        .zip(cpu.as_raw())
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .sum::<f64>()
        / gpu.len() as f64;
    println!("  gpu warp: {cells}x{cells} grid, mean |GPU - CPU| = {mean:.2} / 255 per channel");
    Ok(())
}
