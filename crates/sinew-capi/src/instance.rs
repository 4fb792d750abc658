//! `SinewInstance`: one character (`sinew_character::CharacterInstance`) driven from C — play,
//! cross-fade, speed, seek, advance (events, root motion), evaluate (palettes as 3×4 matrices
//! and dual quaternions) and CPU deformation into caller-owned strided vertex buffers.

use sinew_anim::LoopMode;
use sinew_character::{CharacterInstance, PlayParams, Streams};

use crate::model::{SinewModel, clip_of, mesh_of, model_ref, skin_of};
use crate::status::{
    Error, Result, SinewStatus, borrow, borrow_mut, check_struct_size, guard, out_ptr, write_out,
};
use crate::{skin_method, too_small};

/// One character (opaque): its player, pose, palettes and deformed meshes.
///
/// Thread contract: one thread at a time. Calls on one instance must not overlap (the caller
/// serialises them, e.g. one instance per worker); different instances — of the same model or
/// not — may be used from different threads at the same time. No per-frame call allocates.
pub struct SinewInstance {
    inst: CharacterInstance,
    full_palettes: bool,
    /// Whether the last evaluate computed dual quaternions (DQS meshes or full palettes).
    evaluated_full: bool,
}

/// How an instance starts (see `sinew_instance_create`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SinewInstanceDesc {
    /// Size of this struct in bytes (`sizeof(SinewInstanceDesc)`).
    pub struct_size: u32,
    /// Clip to play (index into the model's clips), or -1 to hold the rest pose.
    pub clip: i32,
    /// Start time in the clip, seconds.
    pub time: f32,
    /// Playback speed (1 = normal, negative plays backwards).
    pub speed: f32,
    /// Skinning method of the meshes (a `SinewSkinMethod`).
    pub skin_method: u32,
    /// `SINEW_INSTANCE_*` flags.
    pub flags: u32,
    /// Id naming the character in messages and ordering it in a world's results.
    pub id: u64,
}

/// `SinewInstanceDesc::flags`: evaluate the animation only (no meshes are deformed).
pub const SINEW_INSTANCE_NO_MESHES: u32 = 1;
/// `SinewInstanceDesc::flags`: always compute dual quaternions in the palettes (for a host that
/// reads them with `sinew_instance_palette_dual_quats` while skinning with LBS).
pub const SINEW_INSTANCE_FULL_PALETTES: u32 = 2;

/// What `sinew_instance_advance` reports.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct SinewAdvanceResult {
    /// Size of this struct in bytes (`sizeof(SinewAdvanceResult)`), set by the caller.
    pub struct_size: u32,
    /// Events crossed by this advance (read them with `sinew_instance_events`).
    pub event_count: u32,
    /// Root-motion translation since the last advance, in the root's parent space (y = 0).
    pub root_translation: [f32; 3],
    /// Root-motion yaw since the last advance, radians about +Y.
    pub root_yaw: f32,
}

/// An animation event crossed by an advance.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SinewEvent {
    /// Clip index of the event.
    pub clip: u32,
    /// Event index in the clip (its name: `sinew_model_event_name`).
    pub event: u32,
    /// The event's clip time, seconds.
    pub time: f32,
    /// 1 when it came from the clip fading out of a cross-fade.
    pub fading_out: u32,
}

/// A caller-owned, strided vertex buffer to receive deformed streams. Each stream pointer may
/// be NULL (that stream is not written); a stride of 0 means tightly packed (12 bytes for
/// positions and normals, 16 for tangents). Floats are written unaligned, so any byte address
/// works, e.g. the position attribute inside an interleaved vertex.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SinewVertexBuffer {
    /// Size of this struct in bytes (`sizeof(SinewVertexBuffer)`).
    pub struct_size: u32,
    /// Vertices the buffer holds (every non-NULL stream has room for this many).
    pub vertex_capacity: u32,
    /// Positions: 3 floats per vertex.
    pub positions: *mut f32,
    /// Normals: 3 floats per vertex (NULL when not wanted or the mesh has none).
    pub normals: *mut f32,
    /// Tangents: 4 floats per vertex, xyz + handedness w (NULL when not wanted or none).
    pub tangents: *mut f32,
    /// Bytes from one position to the next (0: 12).
    pub position_stride: u32,
    /// Bytes from one normal to the next (0: 12).
    pub normal_stride: u32,
    /// Bytes from one tangent to the next (0: 16).
    pub tangent_stride: u32,
    /// Reserved, set to 0.
    pub reserved: u32,
}

/// Loop modes of `sinew_instance_set_loop_mode`.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SinewLoopMode {
    /// Wrap around.
    SinewLoop = 0,
    /// Stop at the end (the start when playing backwards).
    SinewClamp = 1,
    /// Reverse direction at each end.
    SinewPingPong = 2,
}

fn finite(v: f64, what: &str) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "{what} is {v}, not a finite number"
        )))
    }
}

/// Copies owned streams into a caller's strided buffer, after checking it whole (nothing is
/// written on an error). `needed` gets the vertex count first; `what` (formatted only on an
/// error, so the success path allocates nothing) names the mesh.
///
/// # Safety
/// `buf` describes writable memory as its docs say; `needed` is writable.
pub(crate) unsafe fn write_streams(
    what: &dyn std::fmt::Display,
    streams: &Streams,
    buf: *const SinewVertexBuffer,
    needed: *mut u32,
) -> Result<()> {
    // SAFETY: the caller's contract.
    let b = unsafe { borrow(buf, "buffer") }?;
    let needed = out_ptr(needed, "needed")?;
    // SAFETY: non-NULL; struct_size is its first field.
    unsafe { check_struct_size(buf, "SinewVertexBuffer") }?;
    let n = streams.positions.len();
    // SAFETY: checked non-NULL.
    unsafe { write_out(needed, n as u32) };
    if (b.vertex_capacity as usize) < n {
        return Err(too_small(
            &format!("{what}: vertex buffer"),
            b.vertex_capacity as usize,
            n,
        ));
    }
    let stride = |s: u32, elem: usize, name: &str| -> Result<usize> {
        match s as usize {
            0 => Ok(elem),
            s if s >= elem => Ok(s),
            s => Err(Error::invalid(format!(
                "{what}: {name} stride is {s} bytes, less than one element ({elem})"
            ))),
        }
    };
    let ps = stride(b.position_stride, 12, "position")?;
    let ns = stride(b.normal_stride, 12, "normal")?;
    let ts = stride(b.tangent_stride, 16, "tangent")?;
    if !b.normals.is_null() && streams.normals.len() != n {
        return Err(Error::invalid(format!(
            "{what}: normals requested, but the mesh has none (pass NULL)"
        )));
    }
    if !b.tangents.is_null() && streams.tangents.len() != n {
        return Err(Error::invalid(format!(
            "{what}: tangents requested, but the mesh has none (pass NULL)"
        )));
    }
    // SAFETY: each non-NULL stream holds `vertex_capacity >= n` elements `stride` bytes apart
    // (the buffer's contract); writes are unaligned.
    unsafe {
        if !b.positions.is_null() {
            scatter(
                b.positions.cast(),
                ps,
                streams.positions.iter().map(|v| v.to_array()),
            );
        }
        if !b.normals.is_null() {
            scatter(
                b.normals.cast(),
                ns,
                streams.normals.iter().map(|v| v.to_array()),
            );
        }
        if !b.tangents.is_null() {
            scatter(
                b.tangents.cast(),
                ts,
                streams.tangents.iter().map(|v| v.to_array()),
            );
        }
    }
    Ok(())
}

/// Writes each `[f32; K]` at `base + i * stride`.
///
/// # Safety
/// `base + i * stride .. + 4K` is writable for every element.
unsafe fn scatter<const K: usize>(
    base: *mut u8,
    stride: usize,
    items: impl Iterator<Item = [f32; K]>,
) {
    for (i, v) in items.enumerate() {
        // SAFETY: within the buffer by the caller's contract.
        unsafe { base.add(i * stride).cast::<[f32; K]>().write_unaligned(v) };
    }
}

/// Creates an instance of `model` started as `desc` says. On success `*out` holds it (destroy
/// with `sinew_instance_destroy`); it keeps its own reference to the model. All buffers are
/// sized here.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_STRUCT_SIZE`, `SINEW_E_NOT_FOUND` (clip past the clips),
/// `SINEW_E_INVALID_ARGUMENT` (non-finite time or speed, unknown skin method or flags).
///
/// # Safety
/// `model` NULL or live; `desc` NULL or valid for `desc->struct_size` bytes; `out` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_create(
    model: *const SinewModel,
    desc: *const SinewInstanceDesc,
    out: *mut *mut SinewInstance,
) -> SinewStatus {
    guard("sinew_instance_create", || {
        // SAFETY: the caller's contract.
        let m = unsafe { model_ref(model) }?;
        // SAFETY: the caller's contract.
        let d = unsafe { borrow(desc, "desc") }?;
        // SAFETY: non-NULL; struct_size is its first field.
        unsafe { check_struct_size(desc, "SinewInstanceDesc") }?;
        let out = out_ptr(out, "out")?;
        let params = play_params(&m.model, d)?;
        let mut inst = CharacterInstance::new(&m.model, d.id, &params)
            .map_err(|e| Error::new(SinewStatus::SinewENotFound, e.to_string()))?;
        let full = d.flags & SINEW_INSTANCE_FULL_PALETTES != 0;
        inst.set_full_palettes(full);
        let handle = Box::into_raw(Box::new(SinewInstance {
            inst,
            full_palettes: full,
            evaluated_full: false,
        }));
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, handle) };
        Ok(())
    })
}

/// The `PlayParams` of a descriptor, validated.
pub(crate) fn play_params(
    model: &sinew_character::CharacterModel,
    d: &SinewInstanceDesc,
) -> Result<PlayParams> {
    let clip = match d.clip {
        c if c < 0 => None,
        c => Some(clip_of(model, c as u32)?),
    };
    finite(d.time.into(), "desc.time")?;
    finite(d.speed.into(), "desc.speed")?;
    let known = SINEW_INSTANCE_NO_MESHES | SINEW_INSTANCE_FULL_PALETTES;
    if d.flags & !known != 0 {
        return Err(Error::invalid(format!(
            "desc.flags has unknown bits {:#x}",
            d.flags & !known
        )));
    }
    let method = skin_method(d.skin_method)?;
    Ok(PlayParams {
        clip,
        time: d.time,
        speed: d.speed,
        meshes: (d.flags & SINEW_INSTANCE_NO_MESHES == 0).then_some(method),
    })
}

/// Destroys an instance (NULL is ignored).
///
/// # Safety
/// `inst` is NULL or a live instance not used by another thread; it is invalid afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_destroy(inst: *mut SinewInstance) {
    crate::status::guard_value("sinew_instance_destroy", (), || {
        if !inst.is_null() {
            // SAFETY: made by `Box::into_raw` in `sinew_instance_create`.
            drop(unsafe { Box::from_raw(inst) });
        }
    });
}

/// Runs `f` on a live instance.
///
/// # Safety
/// `inst` NULL or a live instance used by this thread only.
unsafe fn with(
    name: &str,
    inst: *mut SinewInstance,
    f: impl FnOnce(&mut SinewInstance) -> Result<()>,
) -> SinewStatus {
    guard(name, || {
        // SAFETY: the caller's contract.
        let i = unsafe { borrow_mut(inst, "instance") }?;
        f(i)
    })
}

/// Switches to clip `clip` at time 0 immediately (cancels a fade).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_NOT_FOUND` (clip past the model's clips; nothing changes).
///
/// # Safety
/// `inst` NULL or a live instance used by this thread only.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_play(inst: *mut SinewInstance, clip: u32) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_play", inst, |i| {
            let c = clip_of(i.inst.model(), clip)?;
            i.inst.player_mut().play(c);
            Ok(())
        })
    }
}

/// Cross-fades from the current clip to `clip` (from its time 0) over `duration` seconds
/// (0 = `sinew_instance_play`).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_NOT_FOUND`, `SINEW_E_INVALID_ARGUMENT` (negative or
/// non-finite duration).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_cross_fade(
    inst: *mut SinewInstance,
    clip: u32,
    duration: f32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_cross_fade", inst, |i| {
            let c = clip_of(i.inst.model(), clip)?;
            if !(duration.is_finite() && duration >= 0.0) {
                return Err(Error::invalid(format!(
                    "fade duration is {duration}, expected a finite number >= 0"
                )));
            }
            i.inst.player_mut().cross_fade(c, duration);
            Ok(())
        })
    }
}

/// Sets the playback speed (negative plays backwards).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (non-finite).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_set_speed(
    inst: *mut SinewInstance,
    speed: f32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_set_speed", inst, |i| {
            finite(speed.into(), "speed")?;
            i.inst.player_mut().set_speed(speed);
            Ok(())
        })
    }
}

/// Moves the current clip's clock to `time` seconds (wrapped when looping, clamped
/// otherwise) without reporting the events in between.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (non-finite).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_seek(inst: *mut SinewInstance, time: f32) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_seek", inst, |i| {
            finite(time.into(), "time")?;
            i.inst.player_mut().seek(time);
            Ok(())
        })
    }
}

/// Stops (`paused` = 1) or restarts (0) the clocks.
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_set_paused(
    inst: *mut SinewInstance,
    paused: u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_set_paused", inst, |i| {
            if paused != 0 {
                i.inst.player_mut().pause();
            } else {
                i.inst.player_mut().resume();
            }
            Ok(())
        })
    }
}

/// Sets the end-of-clip behaviour (a `SinewLoopMode`).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (unknown mode).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_set_loop_mode(
    inst: *mut SinewInstance,
    mode: u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_set_loop_mode", inst, |i| {
            let m = match mode {
                0 => LoopMode::Loop,
                1 => LoopMode::Clamp,
                2 => LoopMode::PingPong,
                _ => return Err(Error::invalid(format!("unknown loop mode {mode}"))),
            };
            i.inst.player_mut().set_loop_mode(m);
            Ok(())
        })
    }
}

/// Extracts root motion from skeleton joint `joint` (reported by `sinew_instance_advance` and
/// taken out of the pose), or stops with -1.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (joint past the skeleton).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_set_root_motion(
    inst: *mut SinewInstance,
    joint: i32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_set_root_motion", inst, |i| {
            let joints = i.inst.model().joint_count();
            let j = match joint {
                j if j < 0 => None,
                j if (j as usize) < joints => Some(j as usize),
                j => {
                    return Err(Error::invalid(format!(
                        "model `{}`: root joint {j} requested, but the skeleton has {joints} joints",
                        i.inst.model().name
                    )));
                }
            };
            i.inst.player_mut().set_root_motion(j);
            Ok(())
        })
    }
}

/// Switches every mesh's skinning to `method` (a `SinewSkinMethod`).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (unknown method).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_set_skin_method(
    inst: *mut SinewInstance,
    method: u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_set_skin_method", inst, |i| {
            let m = skin_method(method)?;
            i.inst.set_skin_method(m);
            Ok(())
        })
    }
}

/// Always (1) or only when a mesh needs them (0) computes dual quaternions in the palettes.
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_set_full_palettes(
    inst: *mut SinewInstance,
    on: u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_set_full_palettes", inst, |i| {
            i.full_palettes = on != 0;
            i.inst.set_full_palettes(on != 0);
            Ok(())
        })
    }
}

/// Advances the clocks by `dt` seconds (scaled by the speed). `out` (may be NULL) gets the
/// number of events crossed (read them with `sinew_instance_events` until the next advance)
/// and the root motion since the last advance.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (NaN, infinite or negative `dt`: the
/// clocks do not move), `SINEW_E_STRUCT_SIZE`.
///
/// # Safety
/// `inst` as `sinew_instance_play`; `out` NULL or valid for `out->struct_size` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_advance(
    inst: *mut SinewInstance,
    dt: f64,
    out: *mut SinewAdvanceResult,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_advance", inst, |i| {
            if !(dt.is_finite() && dt >= 0.0) {
                return Err(Error::invalid(format!(
                    "dt is {dt}, expected a finite number of seconds >= 0"
                )));
            }
            if !out.is_null() {
                // SAFETY: non-NULL; struct_size is its first field.
                check_struct_size(out, "SinewAdvanceResult")?;
            }
            let events = i.inst.advance(dt).len();
            let rm = i.inst.take_root_motion();
            if !out.is_null() {
                let r = SinewAdvanceResult {
                    struct_size: size_of::<SinewAdvanceResult>() as u32,
                    event_count: events as u32,
                    root_translation: rm.translation.to_array(),
                    root_yaw: rm.yaw,
                };
                // SAFETY: non-NULL and large enough (checked above).
                write_out(out, r);
            }
            Ok(())
        })
    }
}

/// Copies the events the last advance crossed, in order, into `out` (`capacity` events).
/// `needed` gets their count; with `capacity` below it the call returns
/// `SINEW_E_BUFFER_TOO_SMALL` and writes no event.
///
/// # Safety
/// `inst` as `sinew_instance_play`; `out` NULL or valid for `capacity` events; `needed`
/// NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_events(
    inst: *mut SinewInstance,
    out: *mut SinewEvent,
    capacity: u32,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_events", inst, |i| {
            let needed = out_ptr(needed, "needed")?;
            let fired = i.inst.player().fired();
            let n = fired.len();
            write_out(needed, n as u32);
            if (capacity as usize) < n || (out.is_null() && n > 0) {
                return Err(too_small("event buffer", capacity as usize, n));
            }
            for (k, (clip, e)) in fired.enumerate() {
                let ev = SinewEvent {
                    clip: clip as u32,
                    event: e.index as u32,
                    time: e.time,
                    fading_out: e.fading_out.into(),
                };
                // SAFETY: `out` holds `capacity >= n` events.
                out.add(k).write_unaligned(ev);
            }
            Ok(())
        })
    }
}

/// Samples, blends and computes the model pose and palettes at the clocks' current times.
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_evaluate(inst: *mut SinewInstance) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_evaluate", inst, |i| {
            i.evaluate();
            Ok(())
        })
    }
}

impl SinewInstance {
    fn evaluate(&mut self) {
        self.inst.evaluate();
        self.evaluated_full = self.full_palettes
            || self
                .inst
                .meshes()
                .iter()
                .any(|m| m.stack.needs_full_palette());
    }

    /// The wrapped instance (for Rust callers and the benchmark).
    pub fn instance(&self) -> &CharacterInstance {
        &self.inst
    }
}

/// Runs every mesh's deformer chain (morph → skin or rigid placement) over the current pose
/// and palettes; read the results with `sinew_instance_read_mesh`.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_DEFORM` (the message names the mesh and stage; the other
/// meshes are still deformed).
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_deform(inst: *mut SinewInstance) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_deform", inst, |i| {
            i.inst
                .deform()
                .map_err(|e| Error::new(SinewStatus::SinewEDeform, e.to_string()))
        })
    }
}

/// `sinew_instance_advance(inst, dt, NULL)`, `sinew_instance_evaluate` and
/// `sinew_instance_deform` in one call.
///
/// # Safety
/// As `sinew_instance_play`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_step(inst: *mut SinewInstance, dt: f64) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_step", inst, |i| {
            if !(dt.is_finite() && dt >= 0.0) {
                return Err(Error::invalid(format!(
                    "dt is {dt}, expected a finite number of seconds >= 0"
                )));
            }
            let _events = i.inst.advance(dt).len();
            i.evaluate();
            i.inst
                .deform()
                .map_err(|e| Error::new(SinewStatus::SinewEDeform, e.to_string()))
        })
    }
}

/// Copies mesh `mesh`'s deformed streams (model space of the character) into `buffer`.
/// `needed` gets the vertex count; with `buffer->vertex_capacity` below it the call returns
/// `SINEW_E_BUFFER_TOO_SMALL` and writes nothing else.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_STRUCT_SIZE`, `SINEW_E_BUFFER_TOO_SMALL`,
/// `SINEW_E_INVALID_ARGUMENT` (mesh index, stride below one element, a stream the mesh lacks),
/// `SINEW_E_STATE` (the instance was created with `SINEW_INSTANCE_NO_MESHES`).
///
/// # Safety
/// `inst` as `sinew_instance_play`; `buffer` NULL or describing writable memory; `needed`
/// NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_read_mesh(
    inst: *mut SinewInstance,
    mesh: u32,
    buffer: *const SinewVertexBuffer,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_read_mesh", inst, |i| {
            mesh_of(i.inst.model(), mesh)?;
            let Some(m) = i.inst.meshes().get(mesh as usize) else {
                return Err(Error::new(
                    SinewStatus::SinewEState,
                    "the instance was created without meshes (SINEW_INSTANCE_NO_MESHES)",
                ));
            };
            if m.streams.positions.len() != m.mesh.vertex_count() {
                return Err(Error::new(
                    SinewStatus::SinewEState,
                    format!(
                        "mesh `{}` has not been deformed yet (call sinew_instance_deform)",
                        m.mesh.name
                    ),
                ));
            }
            write_streams(
                &format_args!("mesh `{}`", m.mesh.name),
                &m.streams,
                buffer,
                needed,
            )
        })
    }
}

/// Writes one 3×4 row-major matrix (rows of the linear part, translation in column 3).
fn write_3x4(out: &mut [f32], a: &glam::Affine3A) {
    let m = a.matrix3;
    let t = a.translation;
    out.copy_from_slice(&[
        m.x_axis.x, m.y_axis.x, m.z_axis.x, t.x, //
        m.x_axis.y, m.y_axis.y, m.z_axis.y, t.y, //
        m.x_axis.z, m.y_axis.z, m.z_axis.z, t.z,
    ]);
}

/// Palette out-copy: checks `skin`, `needed` and the capacity, then fills `out`.
///
/// # Safety
/// `out` NULL or valid for `capacity * K` floats; `needed` NULL or writable.
unsafe fn palette_out<const K: usize>(
    i: &SinewInstance,
    skin: u32,
    out: *mut f32,
    capacity: u32,
    needed: *mut u32,
    fill: impl Fn(&sinew_math::SkinPalette, usize, &mut [f32]),
) -> Result<()> {
    let needed = out_ptr(needed, "needed")?;
    let n = skin_of(i.inst.model(), skin)?;
    // SAFETY: checked non-NULL.
    unsafe { write_out(needed, n as u32) };
    if (capacity as usize) < n || (out.is_null() && n > 0) {
        return Err(too_small("palette buffer (joints)", capacity as usize, n));
    }
    let p = &i.inst.palettes()[skin as usize];
    if n == 0 {
        return Ok(());
    }
    // SAFETY: `out` holds `capacity >= n` joints of K floats; f32 alignment is the caller's
    // (a float array).
    let dst = unsafe { std::slice::from_raw_parts_mut(out, n * K) };
    for (j, chunk) in dst.chunks_exact_mut(K).enumerate() {
        fill(p, j, chunk);
    }
    Ok(())
}

/// Copies skin `skin`'s palette matrices (`model[joint] · inverse_bind`, what LBS reads) into
/// `out` as 3×4 row-major float matrices, 12 floats per joint: `[r00 r01 r02 tx r10 r11 r12 ty
/// r20 r21 r22 tz]`. `needed` gets the joint count; with `capacity` (joints) below it the call
/// returns `SINEW_E_BUFFER_TOO_SMALL` and writes nothing else.
///
/// # Safety
/// `inst` as `sinew_instance_play`; `out` NULL or a float array of `12 * capacity`; `needed`
/// NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_palette_matrices(
    inst: *mut SinewInstance,
    skin: u32,
    out: *mut f32,
    capacity: u32,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_palette_matrices", inst, |i| {
            palette_out::<12>(i, skin, out, capacity, needed, |p, j, o| {
                write_3x4(o, &p.matrices[j]);
            })
        })
    }
}

/// Copies skin `skin`'s palette as unit dual quaternions (the rigid part of each matrix, what
/// DQS reads), 8 floats per joint: real x y z w, then dual x y z w. Sizes as
/// `sinew_instance_palette_matrices`.
///
/// Errors: also `SINEW_E_STATE` when the last evaluate did not compute dual quaternions (all
/// meshes LBS and full palettes off: see `sinew_instance_set_full_palettes`).
///
/// # Safety
/// As `sinew_instance_palette_matrices` (`8 * capacity` floats).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_palette_dual_quats(
    inst: *mut SinewInstance,
    skin: u32,
    out: *mut f32,
    capacity: u32,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_palette_dual_quats", inst, |i| {
            let n = skin_of(i.inst.model(), skin)?;
            let p = &i.inst.palettes()[skin as usize];
            if !i.evaluated_full || p.dual_quats.len() != n {
                return Err(Error::new(
                    SinewStatus::SinewEState,
                    "the last evaluate computed matrices only (LBS meshes); enable \
                     sinew_instance_set_full_palettes or skin with DQS",
                ));
            }
            palette_out::<8>(i, skin, out, capacity, needed, |p, j, o| {
                let d = &p.dual_quats[j];
                o[..4].copy_from_slice(&d.real.to_array());
                o[4..].copy_from_slice(&d.dual.to_array());
            })
        })
    }
}

/// Copies the model-space matrix of every skeleton joint (for attachments), 3×4 row-major
/// as `sinew_instance_palette_matrices`; `needed` gets the joint count.
///
/// # Safety
/// As `sinew_instance_palette_matrices`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_joint_matrices(
    inst: *mut SinewInstance,
    out: *mut f32,
    capacity: u32,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_joint_matrices", inst, |i| {
            let needed = out_ptr(needed, "needed")?;
            let mp = i.inst.model_pose();
            let n = mp.len();
            write_out(needed, n as u32);
            if (capacity as usize) < n || (out.is_null() && n > 0) {
                return Err(too_small(
                    "joint matrix buffer (joints)",
                    capacity as usize,
                    n,
                ));
            }
            if n > 0 {
                // SAFETY: `out` holds `capacity >= n` joints of 12 floats.
                let dst = std::slice::from_raw_parts_mut(out, n * 12);
                for (o, a) in dst.chunks_exact_mut(12).zip(mp) {
                    write_3x4(o, a);
                }
            }
            Ok(())
        })
    }
}

/// The current clip (or -1 at the rest pose) and its time, seconds. Either out-pointer may be
/// NULL.
///
/// # Safety
/// `inst` as `sinew_instance_play`; `clip` and `time` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_instance_clip_time(
    inst: *mut SinewInstance,
    clip: *mut i32,
    time: *mut f32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_instance_clip_time", inst, |i| {
            let p = i.inst.player();
            if !clip.is_null() {
                write_out(clip, p.clip().map_or(-1, |c| c as i32));
            }
            if !time.is_null() {
                write_out(time, p.time());
            }
            Ok(())
        })
    }
}
