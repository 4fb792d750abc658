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

/// Frame times of a crowd run: the sum over every frame, and a uniform sample of at most
/// [`FrameTimes::CAPACITY`] frames (all of them in shorter runs) for the percentiles, so a run
/// of any length holds bounded memory (a soak run's RSS stays flat).
#[derive(Clone, Debug, Default)]
pub struct FrameTimes {
    /// Frames run.
    pub frames: u64,
    /// Sum of every frame's time, ms.
    pub total_ms: f64,
    /// Sampled whole-frame times, ms.
    pub frame_ms: Vec<f64>,
    /// Per-stage times of the same sampled frames, ms ([`STAGES`] order).
    pub stage_ms: Vec<[f64; 8]>,
    rng: u64,
}

impl FrameTimes {
    /// Frames kept for the percentiles (reservoir sampling beyond it).
    pub const CAPACITY: usize = 4096;

    /// Room for `frames` frames (at most [`FrameTimes::CAPACITY`]).
    pub fn with_frames(frames: u64) -> Self {
        let cap = (frames as usize).min(Self::CAPACITY);
        Self {
            frame_ms: Vec::with_capacity(cap),
            stage_ms: Vec::with_capacity(cap),
            rng: 0x9E37_79B9_7F4A_7C15,
            ..Self::default()
        }
    }

    /// Records one frame: kept while there is room, then in place of a random kept frame
    /// with probability `CAPACITY / frames` (Vitter's algorithm R, a fixed-seed xorshift, so
    /// the sample is the same for the same times).
    pub fn push(&mut self, frame_ms: f64, stages: [f64; 8]) {
        self.frames += 1;
        self.total_ms += frame_ms;
        if self.frame_ms.len() < Self::CAPACITY {
            self.frame_ms.push(frame_ms);
            self.stage_ms.push(stages);
            return;
        }
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        let j = self.rng % self.frames;
        if let Some(k) = usize::try_from(j).ok().filter(|&k| k < Self::CAPACITY) {
            self.frame_ms[k] = frame_ms;
            self.stage_ms[k] = stages;
        }
    }
}

/// Runs the crowd for `frames` fixed steps, cross-fading each character between its two clips
/// on a staggered schedule, calling `on_frame` after each. Returns the frame times and the
/// joint/vertex totals.
pub fn run_crowd(
    rt: &mut Runtime,
    s: &Setup,
    characters: &[Entity],
    mut on_frame: impl FnMut(&mut Runtime, u64),
) -> (FrameTimes, u64, u64) {
    let (a, b) = pick_clips(s.model);
    let step = rt.step_seconds();
    let period_frames = ((f64::from(s.fade_period) / step).round() as u64).max(1);
    let mut times = FrameTimes::with_frames(s.frames);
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
        times.push(ms(dt), rt.stage_times().0.map(ms));
        let x = rt.extracted();
        joints += x.joints as u64;
        vertices += x.vertices as u64;
        on_frame(rt, f);
    }
    (times, joints, vertices)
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
    let (mut times, joints, vertices) = run_crowd(&mut rt, &setup, &characters, |_, f| on_frame(f));
    let total_s = times.total_ms / 1e3;
    let stages = std::array::from_fn(|k| {
        let mut v: Vec<f64> = times.stage_ms.iter().map(|s| s[k]).collect();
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
        frame_ms: Stat::of(&mut times.frame_ms),
        stages,
        joints_per_s: per_s(joints),
        vertices_per_s: per_s(vertices),
        peak_rss_bytes: peak_rss_bytes(),
        state_hash: rt.state_hash(),
    })
}

#[cfg(test)]
mod tests {
    use super::FrameTimes;

    #[test]
    fn frame_times_keep_every_frame_of_a_short_run() {
        let mut t = FrameTimes::with_frames(10);
        for i in 0..10 {
            t.push(f64::from(i), [f64::from(i); 8]);
        }
        assert_eq!(t.frames, 10);
        assert_eq!(t.total_ms, 45.0);
        assert_eq!(t.frame_ms, (0..10).map(f64::from).collect::<Vec<_>>());
        assert_eq!(t.stage_ms[3], [3.0; 8]);
    }

    #[test]
    fn frame_times_of_a_long_run_stay_bounded_and_uniform() {
        let n = 100 * FrameTimes::CAPACITY as u64;
        let mut t = FrameTimes::with_frames(n);
        for i in 0..n {
            t.push(i as f64, [i as f64; 8]);
        }
        assert_eq!(t.frames, n);
        assert_eq!(t.frame_ms.len(), FrameTimes::CAPACITY);
        assert_eq!(t.frame_ms.capacity(), FrameTimes::CAPACITY);
        // Sum of every frame, not of the sample.
        assert_eq!(t.total_ms, (n * (n - 1) / 2) as f64);
        // Frame and stage times stay paired.
        assert!(t.frame_ms.iter().zip(&t.stage_ms).all(|(f, s)| s[0] == *f));
        // A uniform sample of 0..n: its mean within 3 % of n / 2, and each decile holds
        // about a tenth of it.
        let mean = t.frame_ms.iter().sum::<f64>() / t.frame_ms.len() as f64;
        assert!((mean / (n as f64 / 2.0) - 1.0).abs() < 0.03, "mean {mean}");
        for d in 0..10 {
            let lo = d as f64 * n as f64 / 10.0;
            let hi = lo + n as f64 / 10.0;
            let k = t.frame_ms.iter().filter(|&&x| x >= lo && x < hi).count();
            let share = k as f64 / FrameTimes::CAPACITY as f64;
            assert!((share - 0.1).abs() < 0.025, "decile {d}: {share}");
        }
    }
}
