//! The frames of the `bevy_vs_sinew` bench, once, for instruction counting: builds one of its
//! apps (N Foxes blending Walk and Run; the same builders, `benches/common/`) outside the
//! measured part, then runs M `app.update()`s inside `run_frames`, the one function to count:
//!
//! ```text
//! cargo build --release -p sinew-bevy --features compare --example frame_cost
//! valgrind --tool=callgrind --toggle-collect='*frame_cost::run_frames*' \
//!     target/release/examples/frame_cost joints 1000 5
//! callgrind_annotate --inclusive=yes callgrind.out.<pid>
//! ```
//! Arguments: `bevy|joints|global|mesh|pose` (bevy_animation; Sinew's joints mode; joints
//! mode with `JointSource::SpawnGlobal`; deformed mesh with
//! CPU LBS; pose and palettes only), foxes (1000), frames (5); compute threads from
//! `SINEW_BENCH_THREADS` (1), as in the bench. Instruction counts do not depend on the host's
//! load, unlike wall time.

use std::hint::black_box;
use std::time::Instant;

use bevy_app::App;
use sinew_bevy::{JointSource, SinewOutput, SkinMethod};
use sinew_ecs::CharacterModel;

#[path = "../benches/common/mod.rs"]
mod common;

/// The measured part: `frames` updates of `app`.
#[inline(never)]
fn run_frames(app: &mut App, frames: usize) {
    for _ in 0..frames {
        app.update();
    }
    black_box(&*app);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = args.first().map_or("joints", String::as_str).to_owned();
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1000);
    let frames: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5);
    let g = sinew_gltf::load(sinew_testdata::gltf("Fox/Fox.glb")).expect("Fox.glb");
    let model = CharacterModel::from_gltf(&g, "Fox").expect("Fox model");
    let mut app = match mode.as_str() {
        "bevy" => common::bevy_app(&g, n),
        "joints" => common::sinew_app(&model, n, SinewOutput::Joints(JointSource::Spawn)),
        "global" => common::sinew_app(&model, n, SinewOutput::Joints(JointSource::SpawnGlobal)),
        "mesh" => common::sinew_app(&model, n, SinewOutput::DeformedMesh(SkinMethod::Lbs)),
        "pose" => common::sinew_app(&model, n, SinewOutput::PoseOnly),
        other => {
            eprintln!("unknown mode {other:?}: bevy, joints, global, mesh or pose");
            std::process::exit(2);
        }
    };
    let t0 = Instant::now();
    run_frames(&mut app, frames);
    let dt = t0.elapsed();
    println!(
        "{mode} {n} foxes, {frames} frames, {} thread(s): {:.3} ms per frame (wall, indicative)",
        common::threads(),
        dt.as_secs_f64() * 1e3 / frames as f64
    );
}
