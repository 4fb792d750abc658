//! The Fox scenario every ABI program runs (C `examples/c/fox.c`, C# `bindings/csharp/Fox.cs`,
//! the Rust example `fox_checksum`): Walk from time 0, a 0.3 s cross-fade to Run at frame 40,
//! 90 frames of 1/60 s, then the checksum of every mesh's deformed positions.

#![allow(dead_code)]

use std::sync::Arc;

use sinew_character::{CharacterInstance, CharacterModel, PlayParams};
use sinew_deform::skin::SkinMethod;

/// Frames run.
pub const FRAMES: usize = 90;
/// Frame whose advance starts the cross-fade.
pub const FADE_AT: usize = 40;
/// Cross-fade length, seconds.
pub const FADE: f32 = 0.3;
/// Time step, seconds.
pub const DT: f64 = 1.0 / 60.0;

/// FNV-1a 64 over the little-endian bytes of the floats (continuing `h`), and the weighted
/// sum `Σ x + 2y + 3z` in f64, in the C program's order.
pub fn checksum(p: &[f32], h: &mut u64, sum: &mut f64) {
    for f in p {
        for b in f.to_le_bytes() {
            *h ^= u64::from(b);
            *h = h.wrapping_mul(0x100000001b3);
        }
    }
    for c in p.chunks_exact(3) {
        *sum += f64::from(c[0]) + 2.0 * f64::from(c[1]) + 3.0 * f64::from(c[2]);
    }
}

/// The line the programs print.
pub fn line(label: &str, vertices: usize, events: usize, h: u64, sum: f64) -> String {
    format!("fox {label}: vertices {vertices} events {events} fnv1a64 {h:016x} sum {sum:.6}")
}

/// The scenario through `CharacterInstance` directly; calls `frame` after each frame's
/// deform with the frame number and the instance.
pub fn run_rust(
    model: &Arc<CharacterModel>,
    method: SkinMethod,
    mut frame: impl FnMut(usize, &CharacterInstance),
) -> (CharacterInstance, usize) {
    let walk = model.clip_index("Walk").expect("Walk");
    let run = model.clip_index("Run").expect("Run");
    let mut fox = CharacterInstance::new(
        model,
        0,
        &PlayParams {
            clip: Some(walk),
            time: 0.0,
            speed: 1.0,
            meshes: Some(method),
        },
    )
    .expect("instance");
    let mut events = 0;
    for f in 0..FRAMES {
        if f == FADE_AT {
            fox.player_mut().cross_fade(run, FADE);
        }
        events += fox.advance(DT).len();
        let _ = fox.take_root_motion();
        fox.evaluate();
        fox.deform().expect("deform");
        frame(f, &fox);
    }
    (fox, events)
}

/// The printed line of a finished Rust run.
pub fn rust_line(label: &str, fox: &CharacterInstance, events: usize) -> String {
    let mut h = 0xcbf29ce484222325u64;
    let mut sum = 0.0;
    let mut n = 0;
    for m in fox.meshes() {
        let flat: Vec<f32> = m
            .streams
            .positions
            .iter()
            .flat_map(|p| p.to_array())
            .collect();
        checksum(&flat, &mut h, &mut sum);
        n += m.streams.positions.len();
    }
    line(label, n, events, h, sum)
}
