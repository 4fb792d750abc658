//! Zero heap allocations per frame in steady state, counted by a global allocator, on one
//! thread and on two (the systems run on Sinew's own pool, which allocates nothing per job;
//! bevy's `par_iter_mut` allocated a task per batch). Its own test binary (the allocator is
//! process-wide), one test running both thread counts in turn.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    MeshMode, PlayerAction, PlayerCommand, Runtime, RuntimeConfig, SpawnParams, UpdateRate,
};

struct Counting;
static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_frames_allocate_nothing_on_one_and_two_threads() {
    for threads in [1, 2] {
        steady_state(threads);
    }
}

fn steady_state(threads: usize) {
    let model = common::chain_model();
    let mut rt = Runtime::new(RuntimeConfig {
        threads,
        ..RuntimeConfig::default()
    })
    .unwrap();
    assert_eq!(rt.threads(), threads);
    let mut chars = Vec::new();
    for i in 0..64 {
        let method = if i % 2 == 0 {
            SkinMethod::Lbs
        } else {
            SkinMethod::Dqs
        };
        let p = SpawnParams {
            clip: Some(i % 2),
            time: i as f32 * 0.01,
            meshes: MeshMode::Cpu(method),
            update_rate: UpdateRate {
                interval: 1 + (i % 3) as u32,
                offset: i as u32,
            },
            ..SpawnParams::default()
        };
        chars.push(rt.spawn(&model, &p).unwrap());
    }
    // A frame with cross-fades, events, LOD and skinning; warm up so every buffer, message
    // queue and sampling context has reached its size.
    let frame = |rt: &mut Runtime, f: usize| {
        for (i, &c) in chars.iter().enumerate() {
            if (f + i).is_multiple_of(30) {
                rt.command(PlayerCommand {
                    character: c,
                    action: PlayerAction::CrossFade {
                        clip: (f / 30 + i) % 2,
                        duration: 0.25,
                    },
                });
            }
        }
        rt.run_frame();
    };
    for f in 0..300 {
        frame(&mut rt, f);
    }
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    for f in 300..600 {
        frame(&mut rt, f);
    }
    COUNTING.store(false, Ordering::SeqCst);
    let n = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(
        n, 0,
        "{n} heap allocations in 300 steady-state frames on {threads} threads"
    );
    // The frames did work.
    assert!(rt.extracted().characters > 0 && rt.extracted().vertices > 0);
}
