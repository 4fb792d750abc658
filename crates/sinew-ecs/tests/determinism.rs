//! Determinism: the final state hash is equal across two runs and for 1 and 2 compute threads.
//! Each thread count runs in a child process (a fresh process each time, as a user runs it; this
//! test binary re-run on the `child` test with `SINEW_TEST_THREADS` set).

mod common;

use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    MeshMode, PlayerAction, PlayerCommand, Runtime, RuntimeConfig, SpawnParams, UpdateRate,
};

fn simulate(threads: usize, fused: bool) -> u64 {
    let model = common::chain_model();
    let mut rt = Runtime::new(RuntimeConfig {
        threads,
        fuse_pose_stages: fused,
        ..RuntimeConfig::default()
    })
    .unwrap();
    assert_eq!(rt.threads(), threads);
    let mut chars = Vec::new();
    for i in 0..600 {
        let p = SpawnParams {
            clip: Some(i % 2),
            time: (i % 13) as f32 * 0.07,
            speed: 0.7 + (i % 7) as f32 * 0.1,
            meshes: match i % 3 {
                0 => MeshMode::Cpu(SkinMethod::Lbs),
                1 => MeshMode::Cpu(SkinMethod::Dqs),
                _ => MeshMode::None,
            },
            update_rate: UpdateRate {
                interval: 1 + (i % 2) as u32,
                offset: i as u32,
            },
            ..SpawnParams::default()
        };
        chars.push(rt.spawn(&model, &p).unwrap());
    }
    for f in 0..120 {
        if f % 15 == 0 {
            for (i, &c) in chars.iter().enumerate().step_by(3) {
                rt.command(PlayerCommand {
                    character: c,
                    action: PlayerAction::CrossFade {
                        clip: (f / 15 + i) % 2,
                        duration: 0.3,
                    },
                });
            }
        }
        if f == 60 {
            for &c in chars.iter().step_by(50) {
                rt.despawn(c);
            }
        }
        rt.run_frame();
    }
    rt.state_hash()
}

fn run_child(threads: usize, fused: bool) -> u64 {
    let exe = std::env::current_exe().expect("test binary path");
    let out = std::process::Command::new(exe)
        .args([
            "--exact",
            "child",
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("SINEW_TEST_THREADS", threads.to_string())
        .env("SINEW_TEST_FUSED", if fused { "1" } else { "0" })
        .output()
        .expect("run child test process");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "child with {threads} threads failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // libtest may print "test child ... " on the same line before the child's output.
    let hex = stdout
        .split("STATE_HASH=")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or_else(|| panic!("child printed no hash:\n{stdout}"));
    u64::from_str_radix(hex, 16).expect("hex hash")
}

/// The child process of `hash_equal_for_1_and_2_threads_and_across_runs` (run by it).
#[test]
#[ignore = "run as a child process by hash_equal_for_1_and_2_threads_and_across_runs"]
fn child() {
    let threads: usize = std::env::var("SINEW_TEST_THREADS")
        .expect("SINEW_TEST_THREADS")
        .parse()
        .expect("thread count");
    let fused = std::env::var("SINEW_TEST_FUSED").is_ok_and(|v| v == "1");
    println!("STATE_HASH={:016x}", simulate(threads, fused));
}

#[test]
fn hash_equal_for_1_and_2_threads_and_across_runs() {
    let one = run_child(1, true);
    let two = run_child(2, true);
    let two_again = run_child(2, true);
    let one_again = run_child(1, true);
    // More threads than this machine's cores.
    let four = run_child(4, true);
    assert_eq!(one, two, "1 vs 2 threads");
    assert_eq!(one, four, "1 vs 4 threads");
    assert_eq!(two, two_again, "two runs with 2 threads");
    assert_eq!(one, one_again, "two runs with 1 thread");
    assert_ne!(one, 0);
}

/// Fusing Sample..Palette per character changes the order of work, not the results.
#[test]
fn fused_stages_equal_staged_stages() {
    let fused = run_child(2, true);
    let staged = run_child(2, false);
    assert_eq!(fused, staged);
}
