//! A mesh whose character was despawned gets a warning (once) and is skipped; nothing panics
//! and the other characters carry on. Its own test binary: it installs a global tracing
//! subscriber to count the warnings (worker threads included).

mod common;

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use sinew_ecs::{Runtime, RuntimeConfig, SpawnParams};
use tracing::field::{Field, Visit};
use tracing::span::{Attributes, Id, Record};
use tracing::{Event, Level, Metadata, Subscriber};

static WARNINGS: Mutex<Vec<String>> = Mutex::new(Vec::new());
static NEXT_SPAN: AtomicUsize = AtomicUsize::new(1);

/// Records the message of every WARN event.
struct WarnRecorder;

struct Message(String);
impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write;
        let _ = write!(self.0, "{}={:?} ", field.name(), value);
    }
}

impl Subscriber for WarnRecorder {
    fn enabled(&self, m: &Metadata<'_>) -> bool {
        *m.level() <= Level::WARN || m.is_span()
    }
    fn new_span(&self, _: &Attributes<'_>) -> Id {
        Id::from_u64(NEXT_SPAN.fetch_add(1, Ordering::Relaxed) as u64)
    }
    fn record(&self, _: &Id, _: &Record<'_>) {}
    fn record_follows_from(&self, _: &Id, _: &Id) {}
    fn event(&self, e: &Event<'_>) {
        if *e.metadata().level() == Level::WARN {
            let mut m = Message(String::new());
            e.record(&mut m);
            WARNINGS.lock().unwrap().push(m.0);
        }
    }
    fn enter(&self, _: &Id) {}
    fn exit(&self, _: &Id) {}
}

#[test]
fn mesh_of_a_despawned_character_is_skipped_with_a_warning() {
    tracing::subscriber::set_global_default(WarnRecorder).expect("subscriber");
    let model = common::chain_model();
    let mut rt = Runtime::new(RuntimeConfig {
        threads: 2,
        ..RuntimeConfig::default()
    })
    .unwrap();
    let gone = rt.spawn(&model, &SpawnParams::default()).unwrap();
    let stays = rt.spawn(&model, &SpawnParams::default()).unwrap();
    let orphan = rt.meshes(gone)[0];
    let kept = rt.meshes(stays)[0];
    rt.run_frame();
    let before = rt.deformed(orphan).unwrap().streams.positions.clone();
    // Despawn only the character entity, leaving its mesh pointing at nothing.
    assert!(rt.world_mut().despawn(gone));
    for _ in 0..5 {
        rt.run_frame();
        assert!(!rt.deformed(orphan).unwrap().updated);
        assert!(rt.deformed(kept).unwrap().updated);
        assert_eq!(rt.extracted().cpu_meshes, [kept]);
    }
    assert_eq!(
        rt.deformed(orphan).unwrap().streams.positions,
        before,
        "orphan keeps its last output"
    );
    let warnings = WARNINGS.lock().unwrap();
    let orphan_warnings: Vec<_> = warnings
        .iter()
        .filter(|w| w.contains("does not exist"))
        .collect();
    assert_eq!(
        orphan_warnings.len(),
        1,
        "one warning per orphan mesh, got {warnings:?}"
    );
    assert!(
        orphan_warnings[0].contains("column"),
        "warning names the mesh: {}",
        orphan_warnings[0]
    );
}
