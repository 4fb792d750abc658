//! `sinew_set_log_callback` delivers Sinew's `tracing` events, filtered by level, and stops
//! when turned off.

use std::ffi::{CStr, c_char, c_void};
use std::sync::Mutex;

use sinew_capi::*;

static LINES: Mutex<Vec<(u32, String)>> = Mutex::new(Vec::new());

unsafe extern "C" fn collect(user: *mut c_void, level: u32, msg: *const c_char) {
    assert_eq!(user as usize, 0x5151);
    // SAFETY: Sinew passes a NUL-terminated string valid for the call.
    let s = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    LINES.lock().unwrap().push((level, s));
}

#[test]
fn log_callback_bridges_tracing() {
    let fox =
        std::ffi::CString::new(sinew_testdata::gltf("Fox/Fox.glb").to_str().unwrap()).unwrap();
    let mut m = std::ptr::null_mut();
    let mut idx = 0u32;
    // SAFETY: valid pointers; the callback is thread-safe (a mutex).
    unsafe {
        assert_eq!(
            sinew_set_log_callback(Some(collect), 0x5151 as *mut c_void, 9),
            SinewStatus::SinewEInvalidArgument
        );
        assert_eq!(
            sinew_set_log_callback(Some(collect), 0x5151 as *mut c_void, SINEW_LOG_DEBUG),
            SinewStatus::SinewOk
        );
        assert_eq!(sinew_model_load(fox.as_ptr(), &mut m), SinewStatus::SinewOk);
        assert_eq!(
            sinew_model_clip_index(m, c"Jump".as_ptr(), &mut idx),
            SinewStatus::SinewENotFound
        );
    }
    let lines = std::mem::take(&mut *LINES.lock().unwrap());
    let miss = lines
        .iter()
        .find(|(_, l)| l.contains("no clip named `Jump`"))
        .unwrap_or_else(|| panic!("no line about the failed call in {lines:?}"));
    assert_eq!(miss.0, SINEW_LOG_DEBUG);
    assert!(miss.1.starts_with("sinew_capi::status:"), "{}", miss.1);
    // At WARN, the debug line is filtered out; off, nothing arrives.
    // SAFETY: as above.
    unsafe {
        assert_eq!(
            sinew_set_log_callback(Some(collect), 0x5151 as *mut c_void, SINEW_LOG_WARN),
            SinewStatus::SinewOk
        );
        sinew_model_clip_index(m, c"Jump".as_ptr(), &mut idx);
        assert_eq!(
            sinew_set_log_callback(None, std::ptr::null_mut(), 0),
            SinewStatus::SinewOk
        );
        sinew_model_clip_index(m, c"Jump".as_ptr(), &mut idx);
        sinew_model_release(m);
    }
    assert!(
        LINES.lock().unwrap().is_empty(),
        "{:?}",
        LINES.lock().unwrap()
    );
}
