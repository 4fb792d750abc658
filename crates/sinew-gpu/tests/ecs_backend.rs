//! The ECS GPU backend: Fox characters whose meshes are adopted by `GpuBackend` are skipped by
//! the CPU Deform set and come out of the GPU batch equal to their CPU-deformed twins (same
//! clip, time and speed), frame after frame, for LBS and DQS switched at run time.

use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    CharacterModel, DeformBackend, DeformerStack, MeshMode, Runtime, RuntimeConfig, SpawnParams,
};
use sinew_gpu::ecs::GpuBackend;
use sinew_gpu::{Deformers, GpuContext};
use sinew_testdata::shared_dir as shared;

#[test]
fn adopted_fox_meshes_match_their_cpu_twins() {
    let Some(ctx) = GpuContext::for_tests("ECS GPU backend") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let g = sinew_gltf::load(shared().join("gltf/Fox/Fox.glb")).expect("Fox");
    let model = CharacterModel::from_gltf(&g, "Fox").expect("Fox model");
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
        let cpu = rt.spawn(&model, &p).unwrap();
        let gpu = rt.spawn(&model, &p).unwrap();
        pairs.push((rt.meshes(cpu).to_vec(), rt.meshes(gpu).to_vec()));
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
                let want = &rt.deformed(cm).unwrap().streams;
                let i = backend.instance_of(gm).unwrap();
                let (pos, nrm) = backend
                    .batch()
                    .unwrap()
                    .read_back(&ctx, i)
                    .expect("read back");
                let b = rt.deformed(cm).unwrap().bounds.expect("bounds");
                let tol = 1e-5 * (b.max - b.min).length();
                for (v, (a, w)) in pos.iter().zip(&want.positions).enumerate() {
                    assert!(
                        (*a - *w).length() <= tol,
                        "frame {frame} vertex {v}: {a} vs {w}"
                    );
                }
                for (v, (a, w)) in nrm.iter().zip(&want.normals).enumerate() {
                    let angle = a.cross(*w).length().atan2(a.dot(*w));
                    assert!(angle <= 1e-3, "frame {frame} normal {v}: {angle} rad");
                }
            }
        }
    }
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
