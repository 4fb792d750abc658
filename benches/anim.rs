//! Animation core throughput (issue 3): a 64-joint skeleton, 2 s clips keyed at 30 keys/s on
//! translation, rotation and scale of every joint (LINEAR). Each benchmark processes the 64
//! joints once per iteration; criterion's throughput is in joints, so ns/joint = 1 / rate.
//!
//! Run: `cargo bench --bench anim -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Affine3A, EulerRot, Quat, Vec3};
use sinew_anim::*;

const JOINTS: usize = 64;
const DURATION: f32 = 2.0;
const KEYS_PER_SECOND: f32 = 30.0;

fn skeleton() -> Skeleton {
    // A branching tree: each joint's parent is one of the previous few joints.
    let joints = (0..JOINTS)
        .map(|i| {
            let parent = if i == 0 {
                None
            } else {
                Some((i - 1) - (i * 7 % 3).min(i - 1))
            };
            JointDef::new(
                format!("j{i}"),
                parent,
                Transform::from_translation(Vec3::new(0.0, 0.1, 0.02 * (i % 5) as f32)),
            )
        })
        .collect();
    Skeleton::new(joints).expect("bench skeleton").0
}

fn clip(seed: f32) -> Clip {
    let n = (DURATION * KEYS_PER_SECOND) as usize + 1;
    let times: Vec<f32> = (0..n)
        .map(|k| DURATION * k as f32 / (n - 1) as f32)
        .collect();
    let mut b = ClipBuilder::new(format!("bench{seed}"));
    for j in 0..JOINTS {
        let f = seed + j as f32 * 0.37;
        let t: Vec<Vec3> = times
            .iter()
            .map(|&t| {
                Vec3::new(
                    (t * 3.0 + f).sin(),
                    0.1 + 0.05 * (t * 5.0 + f).cos(),
                    0.02 * t,
                )
            })
            .collect();
        let r: Vec<Quat> = times
            .iter()
            .map(|&t| {
                Quat::from_euler(
                    EulerRot::YXZ,
                    (t * 2.0 + f).sin(),
                    0.5 * (t * 3.0 + f).cos(),
                    0.3 * t,
                )
            })
            .collect();
        // Scale is keyed (and sampled) like T and R, with unit values as in typical clips, so
        // the palette is rigid; the stretch paths are measured separately below.
        let s: Vec<Vec3> = times.iter().map(|&t| Vec3::ONE + Vec3::ZERO * t).collect();
        b = b
            .translation(j, Interpolation::Linear, &times, &t)
            .rotation(j, Interpolation::Linear, &times, &r)
            .scale(j, Interpolation::Linear, &times, &s);
    }
    b.build().expect("bench clip")
}

/// Deterministic pseudo-random times in [0, DURATION).
fn random_times(n: usize) -> Vec<f32> {
    let mut x = 0x2545_f491_u32;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x >> 8) as f32 / (1u32 << 24) as f32 * DURATION
        })
        .collect()
}

fn report_state_bytes(sk: &Skeleton, a: &Clip, skin: &Skin) {
    let ctx = SamplingContext::for_clip(a).heap_bytes();
    let pose = LocalPose::rest(sk, 0).heap_bytes();
    let model = JOINTS * size_of::<Affine3A>();
    let pal = SkinPalette::with_len(skin.len());
    let palette = pal.matrices.len() * size_of::<Affine3A>()
        + pal.dual_quats.len() * size_of::<DualQuat>()
        + pal.stretch.len() * size_of::<glam::Mat3>();
    let player = size_of::<Player>();
    let buffers = PlayerBuffers::new(sk, 0).heap_bytes() + size_of::<PlayerBuffers>();
    eprintln!(
        "runtime state per 64-joint instance: sampling context {ctx} B (x2 for a cross-fade), local pose {pose} B, \
         model matrices {model} B, palette {palette} B; Player {player} B + PlayerBuffers {buffers} B (2 contexts + 2 fade poses); \
         one-clip instance (ctx + pose + model + palette) = {} B; clip key data (shared, Arc) = {} B",
        ctx + pose + model + palette,
        a.data_bytes()
    );
}

fn bench(c: &mut Criterion) {
    let sk = skeleton();
    let a = Arc::new(clip(0.0));
    let b = Arc::new(clip(1.7));
    let skin = Skin::from_rest(&sk, (0..JOINTS as u16).collect()).expect("bench skin");
    report_state_bytes(&sk, &a, &skin);
    let randoms = random_times(4096);

    let mut g = c.benchmark_group("anim");
    g.throughput(Throughput::Elements(JOINTS as u64));

    for (name, mode) in [
        ("sample_forward_slerp", RotationMode::Slerp),
        ("sample_forward_nlerp", RotationMode::Nlerp),
    ] {
        let mut ctx = SamplingContext::for_clip(&a);
        let mut pose = LocalPose::rest(&sk, 0);
        let mut t = 0.0f32;
        g.bench_function(name, |bch| {
            bch.iter(|| {
                t += 1.0 / 60.0;
                if t >= DURATION {
                    t -= DURATION;
                }
                sample(&a, &sk, &mut ctx, black_box(t), mode, &mut pose).expect("sample");
                black_box(&pose);
            })
        });
    }
    for (name, mode) in [
        ("sample_random_slerp", RotationMode::Slerp),
        ("sample_random_nlerp", RotationMode::Nlerp),
    ] {
        let mut ctx = SamplingContext::for_clip(&a);
        let mut pose = LocalPose::rest(&sk, 0);
        let mut i = 0usize;
        g.bench_function(name, |bch| {
            bch.iter(|| {
                i = (i + 1) & 4095;
                sample(&a, &sk, &mut ctx, black_box(randoms[i]), mode, &mut pose).expect("sample");
                black_box(&pose);
            })
        });
    }

    let mut pa = LocalPose::rest(&sk, 0);
    let mut pb = LocalPose::rest(&sk, 0);
    sample_uncached(&a, &sk, 0.3, RotationMode::Slerp, &mut pa).expect("sample");
    sample_uncached(&b, &sk, 0.3, RotationMode::Slerp, &mut pb).expect("sample");
    let mut out = LocalPose::rest(&sk, 0);
    g.bench_function("blend_2_layers", |bch| {
        bch.iter(|| {
            blend(
                &sk,
                &[Layer::new(&pa, 0.3), Layer::new(&pb, 0.7)],
                DEFAULT_BLEND_THRESHOLD,
                &mut out,
            )
            .expect("blend");
            black_box(&out);
        })
    });

    let mut model = vec![Affine3A::IDENTITY; JOINTS];
    g.bench_function("local_to_model", |bch| {
        bch.iter(|| {
            local_to_model(&sk, black_box(&out), None, &mut model).expect("l2m");
            black_box(&model);
        })
    });

    let mut pal = SkinPalette::with_len(JOINTS);
    g.bench_function("palette_matrices_and_dq", |bch| {
        bch.iter(|| {
            compute_palette(&skin, black_box(&model), &mut pal).expect("palette");
            black_box(&pal);
        })
    });
    // What the ECS computes for characters no DQS mesh reads: matrices and `has_stretch`.
    let mut mats = SkinPalette::matrices_only(JOINTS);
    g.bench_function("palette_matrices_only", |bch| {
        bch.iter(|| {
            compute_palette_parts(&skin, black_box(&model), PaletteParts::Matrices, &mut mats)
                .expect("palette");
            black_box(&mats);
        })
    });

    for (name, scale) in [
        ("palette_uniform_scale", Vec3::splat(1.1)),
        ("palette_nonuniform_scale", Vec3::new(1.1, 0.9, 1.0)),
    ] {
        let mut scaled = out.clone();
        scaled.scales[1] = scale;
        let mut m2 = vec![Affine3A::IDENTITY; JOINTS];
        local_to_model(&sk, &scaled, None, &mut m2).expect("l2m");
        g.bench_function(name, |bch| {
            bch.iter(|| {
                compute_palette(&skin, black_box(&m2), &mut pal).expect("palette");
                black_box(&pal);
            })
        });
    }

    for (name, mode) in [
        ("chain_slerp", RotationMode::Slerp),
        ("chain_nlerp", RotationMode::Nlerp),
    ] {
        let (mut ca, mut cb) = (SamplingContext::for_clip(&a), SamplingContext::for_clip(&b));
        let mut t = 0.0f32;
        g.bench_function(name, |bch| {
            bch.iter(|| {
                t += 1.0 / 60.0;
                if t >= DURATION {
                    t -= DURATION;
                }
                sample(&a, &sk, &mut ca, black_box(t), mode, &mut pa).expect("sample");
                sample(&b, &sk, &mut cb, black_box(t), mode, &mut pb).expect("sample");
                blend(
                    &sk,
                    &[Layer::new(&pa, 0.4), Layer::new(&pb, 0.6)],
                    DEFAULT_BLEND_THRESHOLD,
                    &mut out,
                )
                .expect("blend");
                local_to_model(&sk, &out, None, &mut model).expect("l2m");
                compute_palette(&skin, &model, &mut pal).expect("palette");
                black_box(&pal);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
