//! The rest of the GPU deformer chain inside the ECS: MLS warp stages (affine, similarity,
//! rigid) on sprites and after skinning, and tangents through skinning (LBS, DQS, CoR) and a
//! lattice, each against the CPU Runtime (a twin entity deformed by the CPU chain) frame after
//! frame; tangents through morph targets and through skinning with stretched palettes against
//! the CPU kernels; the batch's upload and dispatch counts; and warp errors.

mod common;

use std::sync::Arc;

use glam::{Mat2, Vec2, Vec3, Vec4};
use sinew_deform::lattice::{Lattice, LatticeBasis};
use sinew_deform::skin::SkinMethod;
use sinew_deform::warp::MlsMethod;
use sinew_ecs::bevy_ecs::prelude::Entity;
use sinew_ecs::{
    CharacterModel, DeformBackend, Deformer, DeformerStack, HandleTargets, LatticeBind,
    LatticeStage, MeshAsset, MeshMode, Runtime, RuntimeConfig, SpawnParams, WarpStage,
    spawn_sprite,
};
use sinew_gpu::ecs::GpuBackend;
use sinew_gpu::{Deformers, GpuContext};
use sinew_testdata::shared_dir as shared;

/// A flat `n × n` grid over `[0, size]²` at z = 0.5, normals +z, tangents +x with alternating
/// handedness.
fn grid(n: usize, size: f32) -> Arc<MeshAsset> {
    let s = size / (n - 1) as f32;
    let p: Vec<Vec3> = (0..n * n)
        .map(|k| Vec3::new((k % n) as f32 * s, (k / n) as f32 * s, 0.5))
        .collect();
    let t = (0..p.len())
        .map(|k| Vec4::new(1.0, 0.0, 0.0, if k % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let normals = vec![Vec3::Z; p.len()];
    Arc::new(MeshAsset::new("grid", p, Some(normals), Some(t), Vec::new(), None).unwrap())
}

/// Five handles; (8, 8) and (48, 40) lie exactly on vertices of `grid(17, 64.0)` (spacing 4).
fn handles() -> Vec<Vec2> {
    vec![
        Vec2::new(8.0, 8.0),
        Vec2::new(57.0, 6.5),
        Vec2::new(48.0, 40.0),
        Vec2::new(9.5, 55.0),
        Vec2::new(30.2, 29.1),
    ]
}

/// Handle targets at `frame`: a rotation about the sprite's centre plus a per-handle wobble.
fn targets_at(frame: usize) -> Vec<Vec2> {
    let f = frame as f32;
    let rot = Mat2::from_angle(0.15 * f);
    let c = Vec2::splat(32.0);
    handles()
        .iter()
        .enumerate()
        .map(|(i, &h)| {
            let wobble = Vec2::new((0.9 * f + i as f32).sin(), (1.7 * f - i as f32).cos());
            rot * (h - c) + c + Vec2::new(2.0 * f, -f) + 3.0 * wobble
        })
        .collect()
}

fn diag(p: &[Vec3]) -> f32 {
    let (lo, hi) = p.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), v| (lo.min(*v), hi.max(*v)),
    );
    (hi - lo).length()
}

/// The GPU output of `gpu` equals the CPU output of `cpu`: positions within `1e-5 ×` the
/// deformed bounding box's diagonal, normals and tangents within `1e-5`, handedness equal.
/// Returns the largest position error relative to the diagonal.
fn assert_twin(
    ctx: &GpuContext,
    rt: &Runtime,
    backend: &GpuBackend,
    cpu: Entity,
    gpu: Entity,
    what: &str,
) -> f32 {
    let want = &rt.deformed(cpu).unwrap().streams;
    let batch = backend.batch().unwrap();
    let i = backend.instance_of(gpu).unwrap();
    let (pos, nrm) = batch.read_back(ctx, i).expect("read back");
    let d = diag(&want.positions);
    let tol = 1e-5 * d;
    let mut worst = 0.0f32;
    assert_eq!(pos.len(), want.positions.len());
    for (v, (a, w)) in pos.iter().zip(&want.positions).enumerate() {
        let e = (*a - *w).length();
        worst = worst.max(e / d);
        assert!(
            e <= tol,
            "{what} vertex {v}: GPU {a} vs CPU {w} (error {e}, tolerance {tol})"
        );
    }
    for (v, (a, w)) in nrm.iter().zip(&want.normals).enumerate() {
        assert!(
            (*a - *w).length() <= 1e-5,
            "{what} normal {v}: GPU {a} vs CPU {w}"
        );
    }
    if !want.tangents.is_empty() {
        let tan = batch
            .read_back_tangents(ctx, i)
            .expect("read back tangents");
        assert_eq!(tan.len(), want.tangents.len());
        for (v, (a, w)) in tan.iter().zip(&want.tangents).enumerate() {
            assert!(
                (a.truncate() - w.truncate()).length() <= 1e-5 && a.w == w.w,
                "{what} tangent {v}: GPU {a} vs CPU {w}"
            );
        }
    }
    worst
}

#[test]
fn sprite_warps_on_the_gpu_match_the_cpu_runtime_for_each_method() {
    let Some(ctx) = GpuContext::for_tests("GPU MLS warp") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mesh = grid(17, 64.0);
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let setups = [
        (MlsMethod::Affine, 1.0),
        (MlsMethod::Similarity, 1.0),
        (MlsMethod::Rigid, 1.0),
        (MlsMethod::Rigid, 1.5),
        (MlsMethod::Similarity, 0.7),
    ];
    let mut pairs = Vec::new();
    for (method, alpha) in setups {
        let mut twin = || {
            let stage = WarpStage::new(method, alpha, handles()).unwrap();
            spawn_sprite(
                rt.world_mut(),
                mesh.clone(),
                vec![Deformer::warp(stage)],
                handles(),
            )
        };
        let (cpu, gpu) = (twin(), twin());
        pairs.push((cpu, gpu, format!("{method:?} α {alpha}")));
    }
    let adopted: Vec<_> = pairs.iter().map(|p| p.1).collect();
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &adopted)
        .expect("adopt sprites");
    for &e in &adopted {
        assert_eq!(
            rt.world().get::<DeformerStack>(e).unwrap().backend,
            DeformBackend::External
        );
    }
    let mut worst = 0.0f32;
    for frame in 0..8 {
        for &(cpu, gpu, _) in &pairs {
            for e in [cpu, gpu] {
                rt.world_mut().get_mut::<HandleTargets>(e).unwrap().0 = targets_at(frame);
            }
        }
        rt.run_frame();
        assert_eq!(backend.run(&ctx, rt.world()).expect("gpu run"), pairs.len());
        let stats = backend.batch().unwrap().frame_stats();
        assert_eq!(stats.dispatches, 1, "one warp dispatch for every sprite");
        for (cpu, gpu, what) in &pairs {
            let w = assert_twin(
                &ctx,
                &rt,
                &backend,
                *cpu,
                *gpu,
                &format!("{what} frame {frame}"),
            );
            worst = worst.max(w);
        }
        if frame > 0 {
            // The warp really moved the sprite.
            let d = &rt.deformed(pairs[0].0).unwrap().streams.positions;
            assert!((d[0] - mesh.positions[0]).length() > 1.0);
        }
    }
    eprintln!("worst GPU/CPU warp error: {worst:.2e} of the diagonal");
}

#[test]
fn a_vertex_exactly_on_a_handle_maps_exactly_to_its_target_on_the_gpu() {
    let Some(ctx) = GpuContext::for_tests("GPU MLS warp on a handle") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mesh = grid(17, 64.0);
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let mut pairs = Vec::new();
    for method in [MlsMethod::Affine, MlsMethod::Similarity, MlsMethod::Rigid] {
        let mut twin = || {
            let stage = WarpStage::new(method, 1.0, handles()).unwrap();
            spawn_sprite(
                rt.world_mut(),
                mesh.clone(),
                vec![Deformer::warp(stage)],
                handles(),
            )
        };
        let (cpu, gpu) = (twin(), twin());
        pairs.push((cpu, gpu, method));
    }
    let adopted: Vec<_> = pairs.iter().map(|p| p.1).collect();
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &adopted)
        .expect("adopt");
    // Vertices on handles 0 (8, 8) and 2 (48, 40): index x/4 + 17·y/4.
    let on = [(2 + 17 * 2, 0), (12 + 17 * 10, 2)];
    for frame in 1..4 {
        // The last frame collapses every target onto one point: affine and similarity maps
        // collapse the sprite onto it (rigid keeps its size, with a rotation that rounding
        // decides on the CPU and the GPU alike, so only its handle vertices are checked).
        let t = if frame == 3 {
            vec![Vec2::new(20.0, 21.0); 5]
        } else {
            targets_at(frame)
        };
        for &(cpu, gpu, _) in &pairs {
            for e in [cpu, gpu] {
                rt.world_mut().get_mut::<HandleTargets>(e).unwrap().0 = t.clone();
            }
        }
        rt.run_frame();
        backend.run(&ctx, rt.world()).expect("gpu run");
        for &(cpu, gpu, method) in &pairs {
            let what = format!("{method:?} frame {frame}");
            let i = backend.instance_of(gpu).unwrap();
            let (pos, _) = backend.batch().unwrap().read_back(&ctx, i).unwrap();
            for (v, h) in on {
                assert_eq!(mesh.positions[v].truncate(), handles()[h]);
                assert_eq!(
                    pos[v],
                    t[h].extend(0.5),
                    "{what}: vertex {v} on handle {h} maps to its target exactly"
                );
            }
            if frame == 3 && method == MlsMethod::Rigid {
                continue;
            }
            if frame == 3 {
                for p in &pos {
                    assert!((p.truncate() - t[0]).length() < 1e-3, "{what}: {p}");
                }
            } else {
                assert_twin(&ctx, &rt, &backend, cpu, gpu, &what);
            }
        }
    }
}

/// The shared Fox model (it has no normals or tangents) with made-up unit tangents of varied
/// directions and handedness, so skinning and the lattice have tangents to carry.
fn fox_with_tangents() -> Arc<CharacterModel> {
    let g = sinew_gltf::load(shared().join("gltf/Fox/Fox.glb")).expect("Fox");
    let fox = CharacterModel::from_gltf(&g, "Fox").expect("Fox model");
    let meshes = fox
        .meshes
        .iter()
        .map(|m| {
            let tangents = (0..m.positions.len())
                .map(|k| {
                    let f = k as f32;
                    let t = Vec3::new((0.7 * f).sin(), (1.3 * f).cos(), 0.5).normalize();
                    t.extend(if k % 3 == 0 { -1.0 } else { 1.0 })
                })
                .collect();
            let mut asset = MeshAsset::new(
                m.name.clone(),
                m.positions.clone(),
                m.normals.clone(),
                Some(tangents),
                m.indices.clone(),
                m.skin.clone(),
            )
            .expect("mesh");
            asset.joint = m.joint;
            asset.topology = m.topology;
            asset.source = m.source;
            Arc::new(asset)
        })
        .collect();
    Arc::new(CharacterModel {
        name: fox.name.clone(),
        skeleton: fox.skeleton.clone(),
        skins: fox.skins.clone(),
        clips: fox.clips.clone(),
        meshes,
        morph_count: fox.morph_count,
        rest_morph_weights: fox.rest_morph_weights.clone(),
    })
}

/// A lattice around the lower 60 % (in y) of `positions`' box, interior points displaced.
fn cage(positions: &[Vec3], res: [usize; 3], basis: LatticeBasis) -> Lattice {
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), v| (lo.min(*v), hi.max(*v)),
    );
    // Flat meshes (sprites) get a box of 10 % of their size across.
    let size = (hi - lo).max(Vec3::splat(0.1 * (hi - lo).max_element()));
    let lo = lo - size * 0.1;
    let hi = Vec3::new(
        hi.x + 0.1 * size.x,
        lo.y + 0.6 * size.y,
        hi.z + 0.1 * size.z,
    );
    let mut l = Lattice::from_bounds(lo, hi, res, basis).unwrap();
    let band = if basis == LatticeBasis::BSpline { 2 } else { 1 };
    for k in band..res[2] - band {
        for j in band..res[1] - band {
            for i in band..res[0] - band {
                let f = (i + 3 * j + 7 * k) as f32;
                let d =
                    (hi - lo) * 0.15 * Vec3::new((0.7 * f).sin(), (1.3 * f).cos(), (0.4 * f).sin());
                l.set_displacement(i, j, k, d).unwrap();
            }
        }
    }
    l
}

#[test]
fn gpu_tangents_match_the_cpu_chain_through_skinning_and_a_lattice() {
    let Some(ctx) = GpuContext::for_tests("GPU tangents") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let model = fox_with_tangents();
    let walk = model.clip_index("Walk").expect("Walk clip");
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    // Per method: a skinned pair, and a pair with a lattice after skinning.
    let mut pairs = Vec::new();
    let methods = [SkinMethod::Lbs, SkinMethod::Dqs, SkinMethod::Cor];
    for (i, method) in methods.into_iter().enumerate() {
        for lattice in [
            None,
            Some((LatticeBind::EachFrame, [5, 4, 5], LatticeBasis::BSpline)),
        ] {
            let p = SpawnParams {
                clip: Some(walk),
                time: 0.3 * i as f32,
                speed: 1.0 + 0.1 * i as f32,
                meshes: MeshMode::Cpu(method),
                ..SpawnParams::default()
            };
            let cpu = rt.spawn(&model, &p).unwrap();
            let gpu = rt.spawn(&model, &p).unwrap();
            for (&cm, &gm) in rt.meshes(cpu).to_vec().iter().zip(&rt.meshes(gpu).to_vec()) {
                if let Some((bind, res, basis)) = lattice {
                    let l = cage(&model.meshes[0].positions, res, basis);
                    for m in [cm, gm] {
                        let stage = LatticeStage::new(l.clone(), bind);
                        let mut stack = rt.world_mut().get_mut::<DeformerStack>(m).unwrap();
                        stack.stages.push(Deformer::Lattice(Box::new(stage)));
                    }
                }
                pairs.push((cm, gm, format!("{method:?} lattice {}", lattice.is_some())));
            }
        }
    }
    let adopted: Vec<_> = pairs.iter().map(|p| p.1).collect();
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &adopted)
        .expect("adopt");
    for frame in 0..6 {
        if frame == 3 {
            // Switch the methods around at run time, CPU and GPU twins alike.
            for (k, &(cm, gm, _)) in pairs.iter().enumerate() {
                for m in [cm, gm] {
                    rt.world_mut()
                        .get_mut::<DeformerStack>(m)
                        .unwrap()
                        .set_skin_method(methods[(k / 2 + 1) % 3]);
                }
            }
        }
        rt.run_frame();
        assert_eq!(backend.run(&ctx, rt.world()).unwrap(), adopted.len());
        // Every character's palette in one write; one dispatch per stage (skin, lattice).
        let stats = backend.batch().unwrap().frame_stats();
        assert_eq!(stats.palette_writes, 1, "{stats:?}");
        assert_eq!(stats.dispatches, 2, "{stats:?}");
        assert!(stats.writes <= 4, "{stats:?}");
        for (cm, gm, what) in &pairs {
            assert_twin(
                &ctx,
                &rt,
                &backend,
                *cm,
                *gm,
                &format!("{what} frame {frame}"),
            );
            assert!(!rt.deformed(*cm).unwrap().streams.tangents.is_empty());
        }
    }
    // Tangents really turned: the walk rotates the legs.
    let (cm, _, _) = &pairs[0];
    let t = &rt.deformed(*cm).unwrap().streams.tangents;
    let rest = model.meshes[0].tangents.as_ref().unwrap();
    let moved = t
        .iter()
        .zip(rest)
        .filter(|(a, b)| (a.truncate() - b.truncate()).length() > 0.1)
        .count();
    assert!(moved > 100, "{moved} tangents moved");
}

#[test]
fn a_warp_after_skinning_binds_to_the_first_skinned_frame_like_the_cpu_even_after_readoption() {
    let Some(ctx) = GpuContext::for_tests("GPU warp after skinning") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let model = fox_with_tangents();
    let walk = model.clip_index("Walk").expect("Walk clip");
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let p = SpawnParams {
        clip: Some(walk),
        time: 0.25,
        meshes: MeshMode::Cpu(SkinMethod::Lbs),
        ..SpawnParams::default()
    };
    let b = &model.meshes[0].rest_bounds;
    let (lo, hi) = (b.min.truncate(), b.max.truncate());
    let at = |u: f32, v: f32| lo + (hi - lo) * Vec2::new(u, v);
    let rest = vec![at(0.1, 0.1), at(0.9, 0.2), at(0.8, 0.9), at(0.2, 0.8)];
    let (c, g) = (rt.spawn(&model, &p).unwrap(), rt.spawn(&model, &p).unwrap());
    let (cpu, gpu) = (rt.meshes(c)[0], rt.meshes(g)[0]);
    let lattice = cage(
        &model.meshes[0].positions,
        [4, 4, 4],
        LatticeBasis::Bernstein,
    );
    for m in [cpu, gpu] {
        let stage = WarpStage::new(MlsMethod::Similarity, 1.0, rest.clone()).unwrap();
        let mut stack = rt.world_mut().get_mut::<DeformerStack>(m).unwrap();
        let once = LatticeStage::new(lattice.clone(), LatticeBind::Once);
        stack.stages.push(Deformer::Lattice(Box::new(once)));
        stack.stages.push(Deformer::warp(stage));
    }
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &[gpu])
        .expect("adopt");
    for frame in 0..6 {
        if frame == 3 {
            // Adopting another mesh rebuilds the batch: the warp and the lattice keep the
            // points they bound at frame 0 (a rebinding to this frame's pose would differ).
            let other = rt.spawn(&model, &p).unwrap();
            let om = rt.meshes(other)[0];
            backend
                .adopt(&ctx, &deformers, rt.world_mut(), &[om])
                .expect("adopt another");
            assert_eq!(backend.meshes(), &[gpu, om]);
        }
        let f = frame as f32;
        let t: Vec<Vec2> = rest
            .iter()
            .enumerate()
            .map(|(i, h)| *h + (hi - lo) * 0.05 * Vec2::new((f + i as f32).sin(), f.cos()))
            .collect();
        for m in [cpu, gpu] {
            let mut stack = rt.world_mut().get_mut::<DeformerStack>(m).unwrap();
            let Some(Deformer::Warp(w)) = stack.stages.last_mut() else {
                panic!("the warp is last");
            };
            w.targets.clone_from(&t);
        }
        rt.run_frame();
        backend.run(&ctx, rt.world()).unwrap();
        assert_eq!(backend.batch().unwrap().frame_stats().dispatches, 3);
        assert_twin(
            &ctx,
            &rt,
            &backend,
            cpu,
            gpu,
            &format!("skin → lattice → warp frame {frame}"),
        );
    }
}

#[test]
fn sprite_stacks_the_gpu_cannot_run_are_named() {
    let Some(ctx) = GpuContext::for_tests("GPU sprite errors") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let stage = || Deformer::warp(WarpStage::new(MlsMethod::Rigid, 1.0, handles()).unwrap());
    let two = spawn_sprite(
        rt.world_mut(),
        grid(5, 64.0),
        vec![stage(), stage()],
        handles(),
    );
    let err = GpuBackend::new()
        .adopt(&ctx, &deformers, rt.world_mut(), &[two])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lattice → warp") && err.contains("warp"),
        "{err}"
    );
    let skinned = spawn_sprite(
        rt.world_mut(),
        grid(5, 64.0),
        vec![Deformer::Skin(SkinMethod::Lbs), stage()],
        handles(),
    );
    let err = GpuBackend::new()
        .adopt(&ctx, &deformers, rt.world_mut(), &[skinned])
        .unwrap_err()
        .to_string();
    assert!(err.contains("needs a character"), "{err}");
}

#[test]
fn morph_tangent_deltas_on_the_gpu_match_sinew_deform_morph() {
    use sinew_deform::morph::{self, MorphDeltas, MorphTargets};
    use sinew_gpu::{DeformBatch, MeshDesc, MorphDesc};
    let Some(ctx) = GpuContext::for_tests("GPU morph tangents") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let n = 300;
    let wave = |k: usize, a: f32, b: f32| {
        let f = k as f32;
        Vec3::new((a * f).sin(), (b * f).cos(), (0.3 * f + a).sin())
    };
    let positions: Vec<Vec3> = (0..n).map(|k| wave(k, 0.11, 0.07) * 2.0).collect();
    let normals: Vec<Vec3> = (0..n).map(|k| wave(k, 0.5, 0.9).normalize()).collect();
    let tangents: Vec<Vec4> = (0..n)
        .map(|k| {
            wave(k, 1.1, 0.4)
                .normalize()
                .extend(if k % 2 == 0 { 1.0 } else { -1.0 })
        })
        .collect();
    let deltas = |a: f32| -> [Vec<Vec3>; 3] {
        [
            (0..n).map(|k| wave(k, a, 0.2) * 0.3).collect(),
            (0..n).map(|k| wave(k, 0.3, a) * 0.2).collect(),
            (0..n).map(|k| wave(k, a + 0.5, 0.6) * 0.4).collect(),
        ]
    };
    let [p0, n0, t0] = deltas(0.8);
    let [p1, n1, t1] = deltas(1.7);
    let targets = MorphTargets::new(
        n,
        vec![
            MorphDeltas {
                positions: Some(p0.clone()),
                normals: Some(n0.clone()),
                tangents: Some(t0.clone()),
            },
            MorphDeltas {
                positions: Some(p1.clone()),
                normals: Some(n1.clone()),
                tangents: Some(t1.clone()),
            },
        ],
    )
    .unwrap();
    let (pd, nd, td) = (vec![p0, p1], vec![n0, n1], vec![t0, t1]);
    let mut batch = DeformBatch::new(
        &ctx,
        &deformers,
        &[MeshDesc {
            positions: &positions,
            normals: &normals,
            tangents: Some(&tangents),
            morph: Some(MorphDesc {
                position_deltas: &pd,
                normal_deltas: Some(&nd),
                tangent_deltas: Some(&td),
            }),
            skin: None,
            lattice: None,
            warp: None,
        }],
    )
    .unwrap();
    for weights in [[0.35f32, -0.6], [1.0, 0.25], [0.0, 0.0]] {
        batch.set_morph_weights(0, &weights).unwrap();
        batch.run(&ctx);
        let (mut p, mut nn, mut t) = (
            vec![Vec3::ZERO; n],
            vec![Vec3::ZERO; n],
            vec![Vec4::ZERO; n],
        );
        morph::morph(
            &targets,
            &weights,
            &morph::MorphInput {
                positions: &positions,
                normals: Some(&normals),
                tangents: Some(&tangents),
            },
            &mut morph::MorphOutput {
                positions: &mut p,
                normals: Some(&mut nn),
                tangents: Some(&mut t),
            },
        )
        .unwrap();
        let gp = batch.read_back(&ctx, 0).unwrap().0;
        let gt = batch.read_back_tangents(&ctx, 0).unwrap();
        for v in 0..n {
            assert!(
                (gp[v] - p[v]).length() <= 1e-5 * 4.0,
                "{weights:?} vertex {v}"
            );
            assert!(
                (gt[v].truncate() - t[v].truncate()).length() <= 1e-5 && gt[v].w == t[v].w,
                "{weights:?} tangent {v}: GPU {} vs CPU {}",
                gt[v],
                t[v]
            );
        }
        if weights[0] != 0.0 {
            let turned = (0..n)
                .filter(|&v| (t[v].truncate() - tangents[v].truncate()).length() > 0.05)
                .count();
            assert!(turned > n / 2, "{turned} tangents turned");
        }
    }
    assert!(batch.read_back_tangents(&ctx, 1).is_err());
}

#[test]
fn bad_warps_are_named_errors() {
    use sinew_gpu::{DeformBatch, MeshDesc, WarpDesc};
    let Some(ctx) = GpuContext::for_tests("GPU warp errors") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
    let normals = vec![Vec3::Z; 3];
    let collinear = [Vec2::ZERO, Vec2::X, Vec2::new(2.0, 0.0)];
    let good = [Vec2::ZERO, Vec2::X, Vec2::Y];
    let mesh = |method, alpha, rest_handles| MeshDesc {
        positions: &positions,
        normals: &normals,
        tangents: None,
        morph: None,
        skin: None,
        lattice: None,
        warp: Some(WarpDesc {
            method,
            alpha,
            rest_handles,
        }),
    };
    let err = |m: MeshDesc<'_>| {
        DeformBatch::new(&ctx, &deformers, &[mesh(MlsMethod::Rigid, 1.0, &good), m])
            .err()
            .expect("refused")
            .to_string()
    };
    let e = err(mesh(MlsMethod::Affine, 1.0, &collinear));
    assert!(e.contains("mesh 1") && e.contains("line"), "{e}");
    let e = err(mesh(MlsMethod::Similarity, 1.0, &good[..1]));
    assert!(e.contains("mesh 1") && e.contains("at least 2"), "{e}");
    let e = err(mesh(MlsMethod::Rigid, 0.0, &good));
    assert!(e.contains("mesh 1") && e.contains("alpha"), "{e}");
    let mut batch = DeformBatch::new(
        &ctx,
        &deformers,
        &[
            mesh(MlsMethod::Rigid, 1.0, &good),
            MeshDesc {
                warp: None,
                ..mesh(MlsMethod::Rigid, 1.0, &good)
            },
        ],
    )
    .unwrap();
    let e = batch
        .set_warp_targets(0, &good[..2])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("instance 0") && e.contains("2 warp targets for 3"),
        "{e}"
    );
    let nan = [Vec2::ZERO, Vec2::NAN, Vec2::Y];
    let e = batch.set_warp_targets(0, &nan).unwrap_err().to_string();
    assert!(e.contains("warp target 1 is not finite"), "{e}");
    let e = batch.set_warp_targets(1, &good).unwrap_err().to_string();
    assert!(e.contains("instance 1 has no warp"), "{e}");
    assert!(batch.set_warp_targets(2, &good).is_err());
    // Targets at rest: the identity; the vertices on handles map to them exactly.
    batch.set_warp_targets(0, &good).unwrap();
    batch.run(&ctx);
    assert_eq!(batch.read_back(&ctx, 0).unwrap().0, positions);
}

#[test]
fn gpu_tangents_match_the_cpu_kernels_with_stretched_palettes() {
    use common::{RefJoint, axis_angle, cylinder, palette};
    use sinew_deform::skin::{SkinBinding, SkinInput, SkinOutput, skin};
    use sinew_gpu::{DeformBatch, MeshDesc, SkinDesc};
    let Some(ctx) = GpuContext::for_tests("GPU tangents with stretch") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let rig = cylinder(12, 16, 0.2, 1.5, 3);
    let n = rig.positions.len();
    let tangents: Vec<Vec4> = (0..n)
        .map(|k| {
            let nrm = rig.normals[k];
            nrm.cross(Vec3::Y)
                .normalize()
                .lerp(Vec3::Y, 0.3)
                .normalize()
                .extend(if k % 2 == 0 { 1.0 } else { -1.0 })
        })
        .collect();
    let mut joints = vec![
        RefJoint::rigid([0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
        RefJoint::rigid(axis_angle([0.2, 1.0, 0.1], 1.0), [0.04, 0.1, -0.02]),
        RefJoint::rigid(axis_angle([0.0, 1.0, 0.3], 2.1), [0.1, 0.16, 0.05]),
    ];
    joints[1].s = [[1.3, 0.1, 0.0], [0.1, 0.9, 0.05], [0.0, 0.05, 1.1]];
    joints[2].s = [[0.7, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, 0.8]];
    let pal = palette(&joints);
    assert!(pal.has_stretch);
    let binding = SkinBinding::new(rig.k, rig.joints.clone(), rig.weights.clone(), 3).unwrap();
    let centres = binding.bind_cor(&rig.positions, &rig.indices).unwrap();
    let desc = MeshDesc {
        tangents: Some(&tangents),
        skin: Some(SkinDesc {
            influences: binding.influences(),
            joints: binding.joints(),
            weights: binding.weights(),
            palette_len: 3,
            cor_centres: Some(centres),
        }),
        ..rig.skinned_mesh(3)
    };
    let methods = [SkinMethod::Lbs, SkinMethod::Dqs, SkinMethod::Cor];
    let mut batch = DeformBatch::new(&ctx, &deformers, &[desc; 3]).unwrap();
    for (i, m) in methods.into_iter().enumerate() {
        batch.set_method(i, m).unwrap();
        batch.set_palette(i, &pal).unwrap();
    }
    batch.run(&ctx);
    for (i, method) in methods.into_iter().enumerate() {
        let (mut p, mut nn, mut t) = (
            vec![Vec3::ZERO; n],
            vec![Vec3::ZERO; n],
            vec![Vec4::ZERO; n],
        );
        skin(
            method,
            &binding,
            &pal,
            &SkinInput {
                positions: &rig.positions,
                normals: Some(&rig.normals),
                tangents: Some(&tangents),
            },
            &mut SkinOutput {
                positions: &mut p,
                normals: Some(&mut nn),
                tangents: Some(&mut t),
            },
        )
        .unwrap();
        let gp = batch.read_back(&ctx, i).unwrap().0;
        let gt = batch.read_back_tangents(&ctx, i).unwrap();
        let tol = 1e-5 * diag(&p);
        let mut turned = 0;
        for v in 0..n {
            assert!((gp[v] - p[v]).length() <= tol, "{method:?} vertex {v}");
            assert!(
                (gt[v].truncate() - t[v].truncate()).length() <= 1e-5 && gt[v].w == t[v].w,
                "{method:?} tangent {v}: GPU {} vs CPU {}",
                gt[v],
                t[v]
            );
            turned += usize::from((t[v].truncate() - tangents[v].truncate()).length() > 0.1);
        }
        assert!(turned > n / 4, "{method:?}: {turned} tangents turned");
    }
}

#[test]
fn a_sprite_with_a_lattice_then_a_warp_matches_the_cpu_runtime() {
    let Some(ctx) = GpuContext::for_tests("GPU sprite lattice → warp") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mesh = grid(17, 64.0);
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let lattice = cage(&mesh.positions, [4, 4, 3], LatticeBasis::Bernstein);
    let mut twin = |bind| {
        let stages = vec![
            Deformer::Lattice(Box::new(LatticeStage::new(lattice.clone(), bind))),
            Deformer::warp(WarpStage::new(MlsMethod::Rigid, 1.0, handles()).unwrap()),
        ];
        spawn_sprite(rt.world_mut(), mesh.clone(), stages, handles())
    };
    let pairs = [
        (twin(LatticeBind::Once), twin(LatticeBind::Once)),
        (twin(LatticeBind::EachFrame), twin(LatticeBind::EachFrame)),
    ];
    let mut backend = GpuBackend::new();
    backend
        .adopt(&ctx, &deformers, rt.world_mut(), &[pairs[0].1, pairs[1].1])
        .expect("adopt");
    for frame in 0..4 {
        for &(cpu, gpu) in &pairs {
            for e in [cpu, gpu] {
                rt.world_mut().get_mut::<HandleTargets>(e).unwrap().0 = targets_at(frame);
            }
        }
        rt.run_frame();
        assert_eq!(backend.run(&ctx, rt.world()).unwrap(), 2);
        assert_eq!(backend.batch().unwrap().frame_stats().dispatches, 2);
        for &(cpu, gpu) in &pairs {
            assert_twin(&ctx, &rt, &backend, cpu, gpu, &format!("frame {frame}"));
        }
    }
}
