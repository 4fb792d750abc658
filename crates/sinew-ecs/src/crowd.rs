//! A headless crowd run: characters of one model spawned in a grid with varied clips, phases
//! and speeds, cross-fading between two clips on a staggered schedule, stepped at a fixed rate
//! through the [`Runtime`]. This is what `sinew simulate`, `sinew demo` and Python's
//! `sinew.simulate` run, so the same settings give the same statistics and state hash.

use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::{Affine3A, Vec3};

use crate::{
    CharacterModel, EcsError, Entity, MeshMode, PlayerAction, PlayerCommand, Runtime,
    RuntimeConfig, STAGES, SpawnParams,
};

/// Mean, median and 95th percentile of a series, milliseconds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
}

impl Stat {
    /// Statistics of `samples` (sorted in place).
    pub fn of(samples: &mut [f64]) -> Self {
        if samples.is_empty() {
            return Self {
                mean: 0.0,
                p50: 0.0,
                p95: 0.0,
            };
        }
        samples.sort_by(f64::total_cmp);
        let rank = |q: f64| {
            samples[((q * samples.len() as f64).ceil() as usize).clamp(1, samples.len()) - 1]
        };
        Self {
            mean: samples.iter().sum::<f64>() / samples.len() as f64,
            p50: rank(0.5),
            p95: rank(0.95),
        }
    }
}

/// Picks the two clips to cross-fade between: "Walk" and "Run" when the model has them, else
/// the first two; a model with one clip plays it alone (and one without clips holds its rest
/// pose).
pub fn pick_clips(model: &CharacterModel) -> (usize, Option<usize>) {
    let find = |name: &str| {
        model
            .clips
            .iter()
            .position(|c| c.name().eq_ignore_ascii_case(name))
    };
    match (find("walk"), find("run")) {
        (Some(w), Some(r)) => (w, Some(r)),
        _ => (0, (model.clips.len() > 1).then_some(1)),
    }
}

/// A deterministic number in [0, 1) from an index (splitmix64).
pub fn unit_hash(i: u64) -> f32 {
    let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// Crowd settings.
pub struct Setup<'a> {
    /// Model.
    pub model: &'a Arc<CharacterModel>,
    /// Characters.
    pub count: usize,
    /// Frames to run.
    pub frames: u64,
    /// Meshes.
    pub meshes: MeshMode,
    /// Cross-fade period, seconds: each character fades to the other clip over this long,
    /// then immediately back, so it is always blending two clips.
    pub fade_period: f32,
}

/// Spawns `count` characters in a grid with varied clips, phases and speeds.
///
/// # Errors
/// The first failing spawn, naming the character's index.
pub fn spawn_crowd(rt: &mut Runtime, s: &Setup) -> Result<Vec<Entity>, EcsError> {
    let (a, b) = pick_clips(s.model);
    let side = (s.count as f64).sqrt().ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(s.count);
    for i in 0..s.count {
        let clip = if s.model.clips.is_empty() {
            None
        } else if b.is_some() && i % 2 == 1 {
            b
        } else {
            Some(a)
        };
        let dur = clip.map_or(1.0, |c| s.model.clips[c].duration()).max(1e-3);
        let p = SpawnParams {
            clip,
            time: unit_hash(i as u64 * 3) * dur,
            speed: 0.8 + 0.4 * unit_hash(i as u64 * 3 + 1),
            transform: Affine3A::from_translation(Vec3::new(
                (i % side) as f32 * 2.0,
                0.0,
                (i / side) as f32 * 2.0,
            )),
            meshes: s.meshes,
            ..SpawnParams::default()
        };
        out.push(
            rt.spawn(s.model, &p)
                .map_err(|e| EcsError::Config(format!("spawning character {i}: {e}")))?,
        );
    }
    Ok(out)
}

/// Runs the crowd for `frames` fixed steps, cross-fading each character between its two clips
/// on a staggered schedule, calling `on_frame` after each. Returns per-frame (total, stages)
/// times and the joint/vertex totals.
pub fn run_crowd(
    rt: &mut Runtime,
    s: &Setup,
    characters: &[Entity],
    mut on_frame: impl FnMut(&mut Runtime, u64),
) -> (Vec<f64>, Vec<[f64; 8]>, u64, u64) {
    let (a, b) = pick_clips(s.model);
    let step = rt.step_seconds();
    let period_frames = ((f64::from(s.fade_period) / step).round() as u64).max(1);
    let mut frame_ms = Vec::with_capacity(s.frames as usize);
    let mut stage_ms = Vec::with_capacity(s.frames as usize);
    let (mut joints, mut vertices) = (0u64, 0u64);
    let mut playing_b: Vec<bool> = (0..characters.len())
        .map(|i| b.is_some() && i % 2 == 1)
        .collect();
    for f in 0..s.frames {
        if let Some(b) = b {
            for (i, &e) in characters.iter().enumerate() {
                // Stagger: character i switches on frames where (f + i) % period == 0.
                if (f + i as u64).is_multiple_of(period_frames) {
                    playing_b[i] = !playing_b[i];
                    let clip = if playing_b[i] { b } else { a };
                    rt.command(PlayerCommand {
                        character: e,
                        action: PlayerAction::CrossFade {
                            clip,
                            duration: s.fade_period,
                        },
                    });
                }
            }
        }
        let t0 = Instant::now();
        rt.run_frame();
        let dt = t0.elapsed();
        frame_ms.push(ms(dt));
        let st = rt.stage_times();
        stage_ms.push(st.0.map(ms));
        let x = rt.extracted();
        joints += x.joints as u64;
        vertices += x.vertices as u64;
        on_frame(rt, f);
    }
    (frame_ms, stage_ms, joints, vertices)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Peak resident set size from `/proc/self/status` (VmHWM), bytes; 0 where unavailable.
pub fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// What a [`simulate`] call runs.
#[derive(Clone, Copy, Debug)]
pub struct SimulateConfig {
    /// Characters (at least 1).
    pub count: usize,
    /// Simulated seconds (positive).
    pub seconds: f64,
    /// Fixed step rate (positive).
    pub hz: f64,
    /// Meshes.
    pub meshes: MeshMode,
    /// Compute threads (at least 1).
    pub threads: usize,
}

/// The statistics of a [`simulate`] run.
#[derive(Clone, Debug)]
pub struct SimulateReport {
    /// Frames run.
    pub frames: u64,
    /// Compute threads actually used.
    pub threads: usize,
    /// Whole-frame time.
    pub frame_ms: Stat,
    /// Per-stage time, in [`STAGES`] order.
    pub stages: [(&'static str, Stat); 8],
    /// Joints evaluated per second of frame time.
    pub joints_per_s: f64,
    /// Vertices deformed per second of frame time.
    pub vertices_per_s: f64,
    /// Peak resident memory of the process (VmHWM).
    pub peak_rss_bytes: u64,
    /// [`Runtime::state_hash`] after the last frame.
    pub state_hash: u64,
}

/// Runs a crowd of `config.count` characters of `model` for `seconds × hz` frames (rounded,
/// at least one), fading every second, calling `on_frame(frame)` after each, and reports
/// timings and the final state hash.
///
/// # Errors
/// [`EcsError::Config`] for a zero count or threads, a non-positive or non-finite duration or
/// rate; the errors of spawning.
pub fn simulate(
    model: &Arc<CharacterModel>,
    config: &SimulateConfig,
    mut on_frame: impl FnMut(u64),
) -> Result<SimulateReport, EcsError> {
    let _span =
        tracing::info_span!("simulate", count = config.count, seconds = config.seconds).entered();
    let bad = |m: String| Err(EcsError::Config(m));
    if config.count == 0 {
        return bad("count must be at least 1".into());
    }
    if !(config.seconds.is_finite() && config.seconds > 0.0) {
        return bad(format!("seconds must be positive, got {}", config.seconds));
    }
    if !(config.hz.is_finite() && config.hz > 0.0) {
        return bad(format!("hz must be positive, got {}", config.hz));
    }
    if config.threads == 0 {
        return bad("threads must be at least 1".into());
    }
    let frames = (config.seconds * config.hz).round().max(1.0) as u64;
    let mut rt = Runtime::new(RuntimeConfig {
        hz: config.hz,
        threads: config.threads,
        ..RuntimeConfig::default()
    })?;
    let setup = Setup {
        model,
        count: config.count,
        frames,
        meshes: config.meshes,
        fade_period: 1.0,
    };
    let characters = spawn_crowd(&mut rt, &setup)?;
    let (mut frame_ms, stage_ms, joints, vertices) =
        run_crowd(&mut rt, &setup, &characters, |_, f| on_frame(f));
    let total_s: f64 = frame_ms.iter().sum::<f64>() / 1e3;
    let stages = std::array::from_fn(|k| {
        let mut v: Vec<f64> = stage_ms.iter().map(|s| s[k]).collect();
        (STAGES[k], Stat::of(&mut v))
    });
    let per_s = |n: u64| {
        if total_s > 0.0 {
            n as f64 / total_s
        } else {
            0.0
        }
    };
    Ok(SimulateReport {
        frames,
        threads: rt.threads(),
        frame_ms: Stat::of(&mut frame_ms),
        stages,
        joints_per_s: per_s(joints),
        vertices_per_s: per_s(vertices),
        peak_rss_bytes: peak_rss_bytes(),
        state_hash: rt.state_hash(),
    })
}
