//! Status codes, the thread-local last-error message and the panic boundary every export runs
//! its body inside.

use std::cell::RefCell;
use std::ffi::{c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// What a fallible call returned. 32 bits on every platform (the header declares it as
/// `uint32_t`); values are never renumbered, new ones are appended.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SinewStatus {
    /// Success: the out-parameters were written.
    SinewOk = 0,
    /// A required pointer (handle, descriptor, buffer, out-parameter) was NULL.
    SinewENull = 1,
    /// An argument is out of its domain (NaN or negative time step, bad stride, unknown enum
    /// value, an index past a count).
    SinewEInvalidArgument = 2,
    /// A descriptor's `struct_size` is smaller than the struct this library knows.
    SinewEStructSize = 3,
    /// An output buffer is too small; the needed size was written to the `needed`
    /// out-parameter, nothing else was written.
    SinewEBufferTooSmall = 4,
    /// A named thing (clip, joint) does not exist.
    SinewENotFound = 5,
    /// A file could not be read.
    SinewEIo = 6,
    /// A model file is malformed or unsupported (glTF validation, conversion to a character).
    SinewEModel = 7,
    /// A deformer stage failed (the message names mesh and stage).
    SinewEDeform = 8,
    /// The call needs state the object is not in (e.g. dual quaternions of an LBS-only
    /// evaluation).
    SinewEState = 9,
    /// A string argument is not UTF-8.
    SinewEUtf8 = 10,
    /// Sinew panicked inside the call; the panic was caught at the ABI boundary. The object
    /// the call was given should be destroyed.
    SinewEPanic = 11,
}

/// An error inside an export: the status it returns and the message `sinew_last_error` gives.
#[derive(Debug)]
pub(crate) struct Error {
    pub(crate) status: SinewStatus,
    pub(crate) message: String,
}

impl Error {
    pub(crate) fn new(status: SinewStatus, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }

    pub(crate) fn invalid(message: impl Into<String>) -> Self {
        Self::new(SinewStatus::SinewEInvalidArgument, message)
    }

    pub(crate) fn null(what: &str) -> Self {
        Self::new(SinewStatus::SinewENull, format!("{what} is NULL"))
    }
}

pub(crate) type Result<T> = std::result::Result<T, Error>;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

pub(crate) fn set_last_error(message: &str) {
    LAST_ERROR.with(|m| {
        let mut m = m.borrow_mut();
        m.clear();
        m.push_str(message);
    });
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let what = payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(non-string payload)");
    format!("panic inside {what}")
}

/// Runs an export's body: errors become their status (message kept for `sinew_last_error`),
/// a panic becomes [`SinewStatus::SinewEPanic`] instead of unwinding into C.
pub(crate) fn guard(name: &str, f: impl FnOnce() -> Result<()>) -> SinewStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => SinewStatus::SinewOk,
        Ok(Err(e)) => {
            set_last_error(&format!("{name}: {}", e.message));
            tracing::debug!(call = name, status = e.status as u32, "{}", e.message);
            e.status
        }
        Err(p) => {
            let msg = format!("{name}: {}", panic_message(p.as_ref()));
            set_last_error(&msg);
            SinewStatus::SinewEPanic
        }
    }
}

/// [`guard`] for exports that return a value instead of a status (`fallback` on a panic).
pub(crate) fn guard_value<T>(name: &str, fallback: T, f: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(p) => {
            set_last_error(&format!("{name}: {}", panic_message(p.as_ref())));
            fallback
        }
    }
}

/// A shared reference from a pointer the caller gave, or a [`SinewStatus::SinewENull`] error
/// naming it.
///
/// # Safety
/// `p` is NULL or points to a live `T` for the duration of the call.
pub(crate) unsafe fn borrow<'a, T>(p: *const T, what: &str) -> Result<&'a T> {
    // SAFETY: the caller guarantees `p` is NULL or valid; NULL is checked here.
    unsafe { p.as_ref() }.ok_or_else(|| Error::null(what))
}

/// A mutable reference from a pointer the caller gave (see [`borrow`]).
///
/// # Safety
/// `p` is NULL or points to a live `T` no one else uses during the call.
pub(crate) unsafe fn borrow_mut<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T> {
    // SAFETY: as `borrow`, plus exclusivity by the caller's thread contract.
    unsafe { p.as_mut() }.ok_or_else(|| Error::null(what))
}

/// Checks a non-NULL out-parameter before any work is done, so a NULL one fails early.
pub(crate) fn out_ptr<T>(p: *mut T, what: &str) -> Result<*mut T> {
    if p.is_null() {
        Err(Error::null(what))
    } else {
        Ok(p)
    }
}

/// Writes `v` through an out-parameter checked by [`out_ptr`].
///
/// # Safety
/// `p` is valid for a write of `T` (alignment not required).
pub(crate) unsafe fn write_out<T>(p: *mut T, v: T) {
    // SAFETY: the caller guarantees `p` is valid for writes.
    unsafe { p.write_unaligned(v) }
}

/// Checks a descriptor's leading `struct_size` field against the size this library knows.
///
/// # Safety
/// `p` points to at least 4 readable bytes (checked non-NULL by the caller).
pub(crate) unsafe fn check_struct_size<T>(p: *const T, what: &str) -> Result<()> {
    // SAFETY: every descriptor starts with a `uint32_t struct_size`; the caller checked NULL.
    let size = unsafe { p.cast::<u32>().read_unaligned() } as usize;
    let want = size_of::<T>();
    if size < want {
        return Err(Error::new(
            SinewStatus::SinewEStructSize,
            format!(
                "{what}.struct_size is {size}, but this library (ABI {}) needs at least {want}",
                crate::SINEW_ABI_VERSION
            ),
        ));
    }
    Ok(())
}

/// A string argument as UTF-8.
///
/// # Safety
/// `p` is NULL or a NUL-terminated string.
pub(crate) unsafe fn c_str<'a>(p: *const c_char, what: &str) -> Result<&'a str> {
    if p.is_null() {
        return Err(Error::null(what));
    }
    // SAFETY: non-NULL and NUL-terminated by the caller's contract.
    let s = unsafe { std::ffi::CStr::from_ptr(p) };
    s.to_str()
        .map_err(|e| Error::new(SinewStatus::SinewEUtf8, format!("{what} is not UTF-8: {e}")))
}

/// Copies `s` and a NUL into `buf` (`len` bytes). Too small (or NULL): writes the size needed
/// (with the NUL) to `needed` and fails with [`SinewStatus::SinewEBufferTooSmall`]; on success
/// `needed` gets the string's length without the NUL.
///
/// # Safety
/// `buf` is NULL or valid for `len` bytes; `needed` is valid for a write.
pub(crate) unsafe fn copy_str(
    s: &str,
    buf: *mut c_char,
    len: usize,
    needed: *mut usize,
) -> Result<()> {
    let want = s.len() + 1;
    if buf.is_null() || len < want {
        // SAFETY: `needed` checked non-NULL by the caller.
        unsafe { write_out(needed, want) };
        return Err(Error::new(
            SinewStatus::SinewEBufferTooSmall,
            format!("string buffer holds {len} bytes, {want} needed"),
        ));
    }
    // SAFETY: `buf` holds at least `want` bytes (checked above) and does not overlap `s`.
    unsafe {
        std::ptr::copy_nonoverlapping(s.as_ptr(), buf.cast::<u8>(), s.len());
        buf.add(s.len()).write(0);
        write_out(needed, s.len());
    }
    Ok(())
}

/// The last error of this thread: copies the message of the most recent failed call made on
/// this thread (empty if none failed) and a NUL into `buf`. `written` gets the message length
/// without the NUL; when `buf` is NULL or `len` too small, `written` gets the size needed with
/// the NUL and the call returns `SINEW_E_BUFFER_TOO_SMALL`. This call never changes the
/// message itself.
///
/// # Safety
/// `buf` is NULL or valid for `len` bytes; `written` is valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_last_error(
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> SinewStatus {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if written.is_null() {
            return SinewStatus::SinewENull;
        }
        LAST_ERROR.with(|m| {
            let m = m.borrow();
            // SAFETY: pointers as documented above.
            match unsafe { copy_str(&m, buf, len, written) } {
                Ok(()) => SinewStatus::SinewOk,
                Err(e) => e.status,
            }
        })
    }));
    r.unwrap_or(SinewStatus::SinewEPanic)
}

/// A static, NUL-terminated name of a status (`"SINEW_OK"`, `"SINEW_E_NULL"`, ...), never
/// NULL (`"SINEW_E_UNKNOWN"` for a value this library does not define).
#[unsafe(no_mangle)]
pub extern "C" fn sinew_status_str(status: u32) -> *const c_char {
    let s: &'static [u8] = match status {
        0 => b"SINEW_OK\0",
        1 => b"SINEW_E_NULL\0",
        2 => b"SINEW_E_INVALID_ARGUMENT\0",
        3 => b"SINEW_E_STRUCT_SIZE\0",
        4 => b"SINEW_E_BUFFER_TOO_SMALL\0",
        5 => b"SINEW_E_NOT_FOUND\0",
        6 => b"SINEW_E_IO\0",
        7 => b"SINEW_E_MODEL\0",
        8 => b"SINEW_E_DEFORM\0",
        9 => b"SINEW_E_STATE\0",
        10 => b"SINEW_E_UTF8\0",
        11 => b"SINEW_E_PANIC\0",
        _ => b"SINEW_E_UNKNOWN\0",
    };
    s.as_ptr().cast()
}

/// The caller's opaque pointer, handed back to callbacks.
#[derive(Clone, Copy)]
pub(crate) struct UserData(pub(crate) *mut c_void);

// SAFETY: the pointer is only passed back to the caller's callback; the caller promises (in
// `sinew_set_log_callback`'s contract) that it may be used from any thread.
unsafe impl Send for UserData {}
// SAFETY: as above.
unsafe impl Sync for UserData {}

#[cfg(test)]
mod tests {
    use super::*;

    fn last() -> String {
        let mut buf = [0u8; 256];
        let mut n = 0;
        // SAFETY: a 256-byte buffer and a valid `n`.
        let s = unsafe { sinew_last_error(buf.as_mut_ptr().cast(), buf.len(), &mut n) };
        assert_eq!(s, SinewStatus::SinewOk);
        String::from_utf8(buf[..n].to_vec()).unwrap()
    }

    /// A panic inside an export's body becomes `SINEW_E_PANIC` with the panic's message; it
    /// never unwinds out of the boundary.
    #[test]
    fn panics_are_caught_at_the_boundary() {
        let s = guard("sinew_test_call", || panic!("index 7 out of range"));
        assert_eq!(s, SinewStatus::SinewEPanic);
        assert_eq!(last(), "sinew_test_call: panic inside index 7 out of range");
        let v = guard_value("sinew_test_value", 42u32, || panic!("boom {}", 1));
        assert_eq!(v, 42);
        assert_eq!(last(), "sinew_test_value: panic inside boom 1");
    }

    /// Errors keep their status and name the call; the message is per thread.
    #[test]
    fn last_error_is_per_thread_and_copied_whole() {
        let s = guard("sinew_a", || Err(Error::invalid("mesh 3 of `Fox`")));
        assert_eq!(s, SinewStatus::SinewEInvalidArgument);
        assert_eq!(last(), "sinew_a: mesh 3 of `Fox`");
        let other = std::thread::spawn(last).join().unwrap();
        assert_eq!(other, "", "another thread has its own (empty) last error");
        let mut need = 0;
        let mut tiny = [b'x'; 4];
        // SAFETY: a 4-byte buffer.
        let s = unsafe { sinew_last_error(tiny.as_mut_ptr().cast(), 4, &mut need) };
        assert_eq!(
            (s, need, tiny),
            (SinewStatus::SinewEBufferTooSmall, 25, [b'x'; 4])
        );
        assert_eq!(
            last(),
            "sinew_a: mesh 3 of `Fox`",
            "querying does not change it"
        );
    }

    /// Every status has its header name.
    #[test]
    fn status_names() {
        let name = |s: u32| {
            // SAFETY: static NUL-terminated strings.
            let c = unsafe { std::ffi::CStr::from_ptr(sinew_status_str(s)) };
            c.to_str().unwrap()
        };
        assert_eq!(name(0), "SINEW_OK");
        assert_eq!(
            name(SinewStatus::SinewEBufferTooSmall as u32),
            "SINEW_E_BUFFER_TOO_SMALL"
        );
        assert_eq!(name(SinewStatus::SinewEPanic as u32), "SINEW_E_PANIC");
        assert_eq!(name(12), "SINEW_E_UNKNOWN");
    }
}
