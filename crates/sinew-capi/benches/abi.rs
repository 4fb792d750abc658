//! Evaluate + skin the Fox through the C ABI against the same Rust calls on
//! `CharacterInstance`, in the same run (target: ABI ≤ 1.05× Rust).
//!
//! `flock /work/bench.lock cargo bench -p sinew-capi --bench abi`
//!
//! Besides criterion's per-function numbers, `interleaved` runs the Rust and the ABI frame
//! turn by turn (blocks of 20 frames, 300 rounds) and prints both medians and the median of
//! the per-round ratios, so a host whose speed drifts does not bias the comparison.

use std::ffi::CString;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sinew_capi::*;
use sinew_character::{CharacterInstance, CharacterModel, PlayParams};
use sinew_deform::skin::SkinMethod;

fn abi(c: &mut Criterion) {
    let path = sinew_testdata::gltf("Fox/Fox.glb");
    let g = sinew_gltf::load(&path).expect("Fox");
    let model = CharacterModel::from_gltf(&g, "Fox").expect("model");
    let walk = model.clip_index("Walk").expect("Walk");
    let cpath = CString::new(path.to_str().expect("UTF-8 path")).expect("path");

    let mut group = c.benchmark_group("abi_fox");
    for (method, code, label) in [
        (SkinMethod::Dqs, SinewSkinMethod::SinewSkinDqs, "dqs"),
        (SkinMethod::Lbs, SinewSkinMethod::SinewSkinLbs, "lbs"),
    ] {
        let mut fox = CharacterInstance::new(
            &model,
            0,
            &PlayParams {
                clip: Some(walk),
                meshes: Some(method),
                ..PlayParams::default()
            },
        )
        .expect("instance");
        group.bench_function(format!("rust_{label}"), |b| {
            b.iter(|| {
                black_box(fox.advance(1.0 / 60.0).len());
                fox.evaluate();
                fox.deform().expect("deform");
                black_box(&fox.meshes()[0].streams.positions[0]);
            })
        });

        let mut m: *mut SinewModel = std::ptr::null_mut();
        let mut inst: *mut SinewInstance = std::ptr::null_mut();
        let desc = SinewInstanceDesc {
            struct_size: size_of::<SinewInstanceDesc>() as u32,
            clip: walk as i32,
            time: 0.0,
            speed: 1.0,
            skin_method: code as u32,
            flags: 0,
            id: 0,
        };
        // SAFETY: valid pointers; the handles are used on this thread only and freed below.
        unsafe {
            assert_eq!(
                sinew_model_load(cpath.as_ptr(), &mut m),
                SinewStatus::SinewOk
            );
            assert_eq!(
                sinew_instance_create(m, &desc, &mut inst),
                SinewStatus::SinewOk
            );
        }
        let mut adv = SinewAdvanceResult {
            struct_size: size_of::<SinewAdvanceResult>() as u32,
            ..Default::default()
        };
        let mut frame_abi = || {
            // SAFETY: a live instance used by this thread only.
            unsafe {
                assert_eq!(
                    sinew_instance_advance(inst, 1.0 / 60.0, &mut adv),
                    SinewStatus::SinewOk
                );
                assert_eq!(sinew_instance_evaluate(inst), SinewStatus::SinewOk);
                assert_eq!(sinew_instance_deform(inst), SinewStatus::SinewOk);
            }
            black_box(adv.event_count);
        };
        interleaved(label, &mut fox, &mut frame_abi);
        group.bench_function(format!("abi_{label}"), |b| {
            b.iter(|| {
                // SAFETY: a live instance used by this thread only.
                unsafe {
                    assert_eq!(
                        sinew_instance_advance(inst, 1.0 / 60.0, &mut adv),
                        SinewStatus::SinewOk
                    );
                    assert_eq!(sinew_instance_evaluate(inst), SinewStatus::SinewOk);
                    assert_eq!(sinew_instance_deform(inst), SinewStatus::SinewOk);
                }
                black_box(adv.event_count);
            })
        });
        // SAFETY: handles made above, not used afterwards.
        unsafe {
            sinew_instance_destroy(inst);
            sinew_model_release(m);
        }
    }
    group.finish();
}

/// Rust and ABI frames turn by turn; prints medians (µs per frame) and the median ratio.
fn interleaved(label: &str, fox: &mut CharacterInstance, abi: &mut dyn FnMut()) {
    const BLOCK: usize = 20;
    const ROUNDS: usize = 300;
    let mut rust_t = Vec::with_capacity(ROUNDS);
    let mut abi_t = Vec::with_capacity(ROUNDS);
    let mut ratio = Vec::with_capacity(ROUNDS);
    for round in 0..ROUNDS {
        let time = |f: &mut dyn FnMut()| {
            let t = std::time::Instant::now();
            for _ in 0..BLOCK {
                f();
            }
            t.elapsed().as_secs_f64() / BLOCK as f64
        };
        let mut rust = || {
            black_box(fox.advance(1.0 / 60.0).len());
            fox.evaluate();
            fox.deform().expect("deform");
            black_box(&fox.meshes()[0].streams.positions[0]);
        };
        // Alternate which goes first so neither always follows the other.
        let (r, a) = if round % 2 == 0 {
            (time(&mut rust), time(abi))
        } else {
            let a = time(abi);
            (time(&mut rust), a)
        };
        rust_t.push(r);
        abi_t.push(a);
        ratio.push(a / r);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "interleaved {label}: rust {:.2} µs, abi {:.2} µs per frame (medians of {ROUNDS} rounds); \
         median abi/rust ratio {:.3}",
        median(&mut rust_t) * 1e6,
        median(&mut abi_t) * 1e6,
        median(&mut ratio)
    );
}

criterion_group!(benches, abi);
criterion_main!(benches);
