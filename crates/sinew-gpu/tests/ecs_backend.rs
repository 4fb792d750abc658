//! The ECS GPU backend: Fox characters whose meshes are adopted by `GpuBackend` are skipped by
//! the CPU Deform set and come out of the GPU batch equal to their CPU-deformed twins (same
//! clip, time and speed), frame after frame, for LBS and DQS switched at run time, and with a
//! lattice stage after skinning (bound once and every frame); unskinned meshes placed rigidly
//! by their node (BoxAnimated, InterpolationTest with scaled nodes, AnimatedMorphSphere with
//! morph → rigid) match theirs too, also with a lattice whose shape keys the morph weights drive.

use std::sync::Arc;

use glam::Vec3;
use sinew_deform::lattice::{Lattice, LatticeBasis};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::bevy_ecs::prelude::Entity;
use sinew_ecs::{
    CharacterMesh, CharacterModel, CharacterPose, DeformBackend, Deformer, DeformerStack,
    LatticeBind, LatticeShapeKeys, LatticeStage, MeshMode, Runtime, RuntimeConfig, SpawnParams,
};
use sinew_gpu::ecs::GpuBackend;
use sinew_gpu::{Deformers, GpuContext};
use sinew_testdata::shared_dir as shared;

/// The shared Fox model.
fn fox() -> Arc<CharacterModel> {
    let g = sinew_gltf::load(shared().join("gltf/Fox/Fox.glb")).expect("Fox");
    CharacterModel::from_gltf(&g, "Fox").expect("Fox model")
}

/// Two characters spawned with the same parameters (the CPU twin first): their mesh entities.
fn twins(
    rt: &mut Runtime,
    model: &Arc<CharacterModel>,
    p: &SpawnParams,
) -> (Vec<Entity>, Vec<Entity>) {
    let cpu = rt.spawn(model, p).unwrap();
    let gpu = rt.spawn(model, p).unwrap();
    (rt.meshes(cpu).to_vec(), rt.meshes(gpu).to_vec())
}

/// The GPU output of mesh `gm` equals the CPU output of its twin `cm`: positions within
/// `1e-5 ×` the deformed bounds' diagonal, normals within `1e-3` rad.
fn assert_twins(
    ctx: &GpuContext,
    rt: &Runtime,
    backend: &GpuBackend,
    cm: Entity,
    gm: Entity,
    what: &str,
) {
    let want = &rt.deformed(cm).unwrap().streams;
    let i = backend.instance_of(gm).unwrap();
    let (pos, nrm) = backend
        .batch()
        .unwrap()
        .read_back(ctx, i)
        .expect("read back");
    let b = rt.deformed(cm).unwrap().bounds.expect("bounds");
    let tol = 1e-5 * (b.max - b.min).length();
    for (v, (a, w)) in pos.iter().zip(&want.positions).enumerate() {
        assert!(
            (*a - *w).length() <= tol,
            "{what} vertex {v}: GPU {a} vs CPU {w} (tolerance {tol})"
        );
    }
    for (v, (a, w)) in nrm.iter().zip(&want.normals).enumerate() {
        let angle = a.cross(*w).length().atan2(a.dot(*w));
        assert!(angle <= 1e-3, "{what} normal {v}: {angle} rad");
    }
}

#[test]
fn adopted_fox_meshes_match_their_cpu_twins() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let model = fox();
    let walk = model.clip_index("Walk").expect("Walk clip");
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let mut pairs = Vec::new();
    for i in 0..3 {
        let p = SpawnParams {
            clip: Some(walk),
            time: 0.1 * i as f32,
            speed: 1.0 + 0.2 * i as f32,
            meshes: MeshMode::Cpu(SkinMethod::Dqs),
            ..SpawnParams::default()
        };
        pairs.push(twins(&mut rt, &model, &p));
    }
    let adopted: Vec<_> = pairs.iter().flat_map(|(_, g)| g.iter().copied()).collect();
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &adopted)
        .expect("adopt");
    for &m in &adopted {
        assert_eq!(
            rt.world().get::<DeformerStack>(m).unwrap().backend,
            DeformBackend::External
        );
    }
    for frame in 0..12 {
        if frame == 6 {
            // Switch everything to LBS at run time, CPU and GPU alike.
            for (c, g) in &pairs {
                for &m in c.iter().chain(g) {
                    rt.world_mut()
                        .get_mut::<DeformerStack>(m)
                        .unwrap()
                        .set_skin_method(SkinMethod::Lbs);
                }
            }
        }
        rt.run_frame();
        assert_eq!(rt.extracted().external_meshes.len(), adopted.len());
        let updated = backend.run(&ctx, rt.world()).expect("gpu run");
        assert_eq!(updated, adopted.len());
        for (c, g) in &pairs {
            for (&cm, &gm) in c.iter().zip(g) {
                assert!(
                    !rt.deformed(gm).unwrap().updated,
                    "the CPU must skip adopted meshes"
                );
                assert_twins(&ctx, &rt, &backend, cm, gm, &format!("frame {frame}"));
            }
        }
    }
}

#[test]
fn rigid_meshes_on_the_gpu_match_the_cpu_runtime() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend rigid meshes") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    for file in [
        "BoxAnimated/BoxAnimated.glb",
        "InterpolationTest/InterpolationTest.glb",
        "AnimatedMorphSphere/AnimatedMorphSphere.gltf",
    ] {
        let g = sinew_gltf::load(shared().join("gltf").join(file)).expect(file);
        let model = CharacterModel::from_gltf(&g, file).expect("model");
        let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
        let p = SpawnParams {
            clip: Some(0),
            time: 0.3,
            meshes: MeshMode::Cpu(SkinMethod::Dqs),
            ..SpawnParams::default()
        };
        let (cpu, gpu) = twins(&mut rt, &model, &p);
        let rigid = gpu
            .iter()
            .filter(|&&m| {
                let stack = rt.world().get::<DeformerStack>(m).unwrap();
                stack.stages.iter().any(|s| matches!(s, Deformer::Rigid))
            })
            .count();
        assert!(rigid > 0, "{file} has rigid meshes");
        let mut backend = GpuBackend::new();
        backend
            .adopt(&ctx, &deformers, rt.world_mut(), &gpu)
            .expect("adopt");
        let mut moved = 0.0f32;
        for frame in 0..20 {
            rt.run_frame();
            assert_eq!(backend.run(&ctx, rt.world()).expect("gpu run"), gpu.len());
            if frame % 4 != 3 {
                continue;
            }
            for (&cm, &gm) in cpu.iter().zip(&gpu) {
                assert_twins(
                    &ctx,
                    &rt,
                    &backend,
                    cm,
                    gm,
                    &format!("{file} frame {frame}"),
                );
                let mesh = &rt.world().get::<CharacterMesh>(cm).unwrap().mesh;
                let want = &rt.deformed(cm).unwrap().streams;
                moved = want
                    .positions
                    .iter()
                    .zip(&mesh.positions)
                    .map(|(a, b)| (*a - *b).length())
                    .fold(moved, f32::max);
            }
        }
        assert!(moved > 1e-3, "{file}: the clip moved the meshes ({moved})");
    }
}

#[test]
fn lattice_shape_keys_driven_by_morph_weights_match_the_cpu_runtime() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend lattice shape keys") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let file = "AnimatedMorphSphere/AnimatedMorphSphere.gltf";
    let g = sinew_gltf::load(shared().join("gltf").join(file)).expect(file);
    let model = CharacterModel::from_gltf(&g, file).expect("model");
    assert!(model.morph_count >= 2, "{file} has two morph weights");
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let p = SpawnParams {
        clip: Some(0),
        time: 1.0,
        meshes: MeshMode::Cpu(SkinMethod::Lbs),
        ..SpawnParams::default()
    };
    let (cpu, gpu) = twins(&mut rt, &model, &p);
    rt.run_frame();
    for (&cm, &gm) in cpu.iter().zip(&gpu) {
        // A cage around the placed mesh (model space), two keys over every control point.
        let b = rt.deformed(cm).unwrap().bounds.expect("bounds");
        let pad = (b.max - b.min) * 0.1;
        let mut lattice =
            Lattice::from_bounds(b.min - pad, b.max + pad, [3, 4, 3], LatticeBasis::Bernstein)
                .unwrap();
        let size = (b.max - b.min).length();
        let key = |k: f32| -> Vec<Vec3> {
            (0..lattice.len())
                .map(|c| {
                    let a = c as f32 * 0.9 + k;
                    Vec3::new(a.sin(), (1.7 * a).cos(), (0.3 * a).sin()) * size * 0.2
                })
                .collect()
        };
        let keys = vec![key(0.0), key(2.0)];
        lattice
            .set_displacement(1, 1, 1, Vec3::splat(0.01 * size))
            .unwrap();
        let shape = LatticeShapeKeys::new(&lattice, 0, keys).unwrap();
        for m in [cm, gm] {
            let stage = LatticeStage::new(lattice.clone(), LatticeBind::EachFrame)
                .with_shape_keys(shape.clone());
            let mut stack = rt.world_mut().get_mut::<DeformerStack>(m).unwrap();
            stack.stages.push(Deformer::Lattice(Box::new(stage)));
        }
    }
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &gpu)
        .expect("adopt");
    let mut weights_seen = 0.0f32;
    for frame in 0..30 {
        rt.run_frame();
        assert_eq!(backend.run(&ctx, rt.world()).expect("gpu run"), gpu.len());
        let ch = rt.world().get::<CharacterMesh>(cpu[0]).unwrap().character;
        let w = &rt.world().get::<CharacterPose>(ch).unwrap().0.morph_weights;
        weights_seen = weights_seen.max(w[0].abs() + w[1].abs());
        if frame % 5 == 4 {
            for (&cm, &gm) in cpu.iter().zip(&gpu) {
                assert_twins(&ctx, &rt, &backend, cm, gm, &format!("frame {frame}"));
            }
        }
    }
    assert!(
        weights_seen > 0.1,
        "the clip drives the keys ({weights_seen})"
    );
}

#[test]
fn stacks_the_gpu_cannot_run_and_non_meshes_are_named_errors() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend errors") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let e = rt.world_mut().spawn_empty().id();
    let err = GpuBackend::new()
        .adopt(&ctx, &deformers, rt.world_mut(), &[e])
        .unwrap_err();
    assert!(err.to_string().contains("not a character mesh"), "{err}");
}

/// A lattice around the lower `frac` of `mesh`'s rest bounds (so part of the mesh is outside),
/// its interior control points displaced by `amount` of the box size and its border ones left
/// at rest, so the deformation is continuous across the box faces.
fn cage(rt: &Runtime, mesh: Entity, res: [usize; 3], basis: LatticeBasis, amount: f32) -> Lattice {
    let cm = rt.world().get::<CharacterMesh>(mesh).unwrap();
    let (lo, hi) = (cm.mesh.rest_bounds.min, cm.mesh.rest_bounds.max);
    let size = hi - lo;
    let lo = lo - size * Vec3::new(0.1, 0.05, 0.1);
    let hi = Vec3::new(
        hi.x + 0.1 * size.x,
        lo.y + 0.6 * size.y,
        hi.z + 0.1 * size.z,
    );
    let mut l = Lattice::from_bounds(lo, hi, res, basis).unwrap();
    // Border band of the basis's support: Bernstein needs index 0 at rest, the clamped
    // B-spline stencil indices 0 and 1.
    let band = if basis == LatticeBasis::BSpline { 2 } else { 1 };
    for k in band..res[2] - band {
        for j in band..res[1] - band {
            for i in band..res[0] - band {
                let f = (i + 3 * j + 7 * k) as f32;
                let d = (hi - lo)
                    * amount
                    * Vec3::new((0.7 * f).sin(), (1.3 * f).cos(), (0.4 * f).sin());
                l.set_displacement(i, j, k, d).unwrap();
            }
        }
    }
    l
}

#[test]
fn skin_then_lattice_on_the_gpu_matches_the_cpu_runtime() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend lattice") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let model = fox();
    let walk = model.clip_index("Walk").expect("Walk clip");
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let mut pairs = Vec::new();
    let setups = [
        (LatticeBind::Once, [4, 4, 4], LatticeBasis::Bernstein),
        (LatticeBind::EachFrame, [6, 5, 6], LatticeBasis::BSpline),
    ];
    for (i, (bind, res, basis)) in setups.into_iter().enumerate() {
        let p = SpawnParams {
            clip: Some(walk),
            time: 0.2 * i as f32,
            meshes: MeshMode::Cpu(SkinMethod::Dqs),
            ..SpawnParams::default()
        };
        let (cpu, gpu) = twins(&mut rt, &model, &p);
        for (&cm, &gm) in cpu.iter().zip(&gpu) {
            let lattice = cage(&rt, cm, res, basis, 0.15);
            for m in [cm, gm] {
                let stage = LatticeStage::new(lattice.clone(), bind);
                let mut stack = rt.world_mut().get_mut::<DeformerStack>(m).unwrap();
                stack.stages.push(Deformer::Lattice(Box::new(stage)));
            }
            pairs.push((cm, gm, bind));
        }
    }
    let adopted: Vec<_> = pairs.iter().map(|p| p.1).collect();
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &adopted)
        .expect("adopt");
    let (mut inside, mut outside) = (0, 0);
    for frame in 0..8 {
        if frame == 4 {
            // Edit every lattice between frames, CPU and GPU twins alike.
            for &(cm, gm, _) in &pairs {
                for m in [cm, gm] {
                    let mut stack = rt.world_mut().get_mut::<DeformerStack>(m).unwrap();
                    for s in &mut stack.stages {
                        if let Deformer::Lattice(l) = s {
                            for d in l.lattice.displacements_mut() {
                                *d *= -1.5;
                            }
                        }
                    }
                }
            }
        }
        rt.run_frame();
        assert_eq!(
            backend.run(&ctx, rt.world()).expect("gpu run"),
            adopted.len()
        );
        for &(cm, gm, bind) in &pairs {
            assert_twins(
                &ctx,
                &rt,
                &backend,
                cm,
                gm,
                &format!("{bind:?} frame {frame}"),
            );
            let want = &rt.deformed(cm).unwrap().streams;
            // The lattice really moved part of the mesh and left the rest.
            let stack = rt.world().get::<DeformerStack>(cm).unwrap();
            let Deformer::Lattice(l) = &stack.stages[1] else {
                panic!("stage 1 is the lattice");
            };
            for p in &want.positions {
                match l.lattice.bind_coords(*p) {
                    Some(_) => inside += 1,
                    None => outside += 1,
                }
            }
        }
    }
    assert!(
        inside > 500 && outside > 500,
        "{inside} inside, {outside} outside"
    );
}

#[test]
fn lattice_stacks_the_gpu_cannot_run_are_named() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend lattice errors") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let model = fox();
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let c = rt.spawn(&model, &SpawnParams::default()).unwrap();
    let m = rt.meshes(c)[0];
    let lattice = cage(&rt, m, [3, 3, 3], LatticeBasis::Bernstein, 0.1);
    // A lattice before skinning.
    rt.world_mut()
        .get_mut::<DeformerStack>(m)
        .unwrap()
        .stages
        .insert(
            0,
            Deformer::Lattice(Box::new(LatticeStage::new(lattice, LatticeBind::Once))),
        );
    let err = GpuBackend::new()
        .adopt(&ctx, &deformers, rt.world_mut(), &[m])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("morph → skin → lattice") && err.contains("skin"),
        "{err}"
    );
}
