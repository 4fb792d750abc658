//! `sinew_set_log_callback`: Sinew's `tracing` events delivered to the host's logger.

use std::ffi::{CString, c_char, c_void};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Once, RwLock};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Metadata, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};

use crate::status::{Error, SinewStatus, UserData, guard};

/// A log message callback: `user` as given to `sinew_set_log_callback`, `level` a
/// `SINEW_LOG_*` value, `message` a NUL-terminated UTF-8 line ("target: message k=v ...")
/// valid only during the call. It may be called from any thread Sinew runs on (world worker
/// threads included), concurrently, so it must be thread-safe.
pub type SinewLogCallback =
    Option<unsafe extern "C" fn(user: *mut c_void, level: u32, message: *const c_char)>;

/// Log level: errors.
pub const SINEW_LOG_ERROR: u32 = 1;
/// Log level: warnings (repaired input, ignored values).
pub const SINEW_LOG_WARN: u32 = 2;
/// Log level: information (loads, spawns).
pub const SINEW_LOG_INFO: u32 = 3;
/// Log level: debugging (every failed call's message, too).
pub const SINEW_LOG_DEBUG: u32 = 4;
/// Log level: everything.
pub const SINEW_LOG_TRACE: u32 = 5;

struct Sink {
    callback: unsafe extern "C" fn(*mut c_void, u32, *const c_char),
    user: UserData,
}

static SINK: RwLock<Option<Sink>> = RwLock::new(None);
static MAX_LEVEL: AtomicU32 = AtomicU32::new(0);
static INSTALL: Once = Once::new();
static INSTALLED: AtomicU32 = AtomicU32::new(0);

fn level_number(l: &Level) -> u32 {
    match *l {
        Level::ERROR => SINEW_LOG_ERROR,
        Level::WARN => SINEW_LOG_WARN,
        Level::INFO => SINEW_LOG_INFO,
        Level::DEBUG => SINEW_LOG_DEBUG,
        Level::TRACE => SINEW_LOG_TRACE,
    }
}

struct Line(String);

impl Visit for Line {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, " {value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            let _ = write!(self.0, " {value}");
        } else {
            let _ = write!(self.0, " {}={value}", field.name());
        }
    }
}

/// The layer that forwards events at or below the chosen level to the callback.
struct CallbackLayer;

impl<S: Subscriber> Layer<S> for CallbackLayer {
    fn register_callsite(&self, _: &'static Metadata<'static>) -> tracing::subscriber::Interest {
        // The level changes at run time: ask every time (`enabled` is one atomic load).
        tracing::subscriber::Interest::sometimes()
    }

    fn enabled(&self, metadata: &Metadata<'_>, _: Context<'_, S>) -> bool {
        level_number(metadata.level()) <= MAX_LEVEL.load(Ordering::Relaxed)
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let Ok(sink) = SINK.read() else { return };
        let Some(sink) = sink.as_ref() else { return };
        let mut line = Line(format!("{}:", event.metadata().target()));
        event.record(&mut line);
        let Ok(msg) = CString::new(line.0.replace('\0', "\\0")) else {
            return;
        };
        // SAFETY: the host's callback, called with its own user pointer and a NUL-terminated
        // string that lives for the call (the contract of `SinewLogCallback`).
        unsafe {
            (sink.callback)(
                sink.user.0,
                level_number(event.metadata().level()),
                msg.as_ptr(),
            )
        };
    }
}

/// Sends Sinew's log events up to `max_level` (a `SINEW_LOG_*` value; 0 = none) to `callback`
/// with `user`; a NULL callback turns logging off. The first call installs Sinew's logger as
/// the process's `tracing` subscriber; when the process already has one (a Rust host), the
/// call fails with `SINEW_E_STATE` and the host's subscriber keeps receiving the events.
///
/// Errors: `SINEW_E_INVALID_ARGUMENT` (level above `SINEW_LOG_TRACE`), `SINEW_E_STATE`.
///
/// # Safety
/// `callback` is NULL or a function safe to call from any thread, concurrently, with `user`,
/// until logging is turned off or replaced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_set_log_callback(
    callback: SinewLogCallback,
    user: *mut c_void,
    max_level: u32,
) -> SinewStatus {
    let user = UserData(user);
    guard("sinew_set_log_callback", move || {
        if max_level > SINEW_LOG_TRACE {
            return Err(Error::invalid(format!(
                "log level {max_level} is above SINEW_LOG_TRACE (5)"
            )));
        }
        INSTALL.call_once(|| {
            let sub = tracing_subscriber::registry().with(CallbackLayer);
            if tracing::subscriber::set_global_default(sub).is_ok() {
                INSTALLED.store(1, Ordering::Relaxed);
            }
        });
        if INSTALLED.load(Ordering::Relaxed) == 0 {
            return Err(Error::new(
                SinewStatus::SinewEState,
                "the process already has a tracing subscriber; Sinew's events go to it",
            ));
        }
        let mut sink = SINK
            .write()
            .map_err(|_| Error::new(SinewStatus::SinewEState, "log sink lock poisoned"))?;
        match callback {
            Some(cb) => {
                *sink = Some(Sink { callback: cb, user });
                MAX_LEVEL.store(max_level, Ordering::Relaxed);
            }
            None => {
                *sink = None;
                MAX_LEVEL.store(0, Ordering::Relaxed);
            }
        }
        Ok(())
    })
}
