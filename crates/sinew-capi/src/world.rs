//! `SinewWorld`: the ECS runtime (`sinew_ecs::Runtime`) for many characters — spawn,
//! despawn, fixed steps, deformed streams and per-stage times.

use sinew_ecs::{Character, Entity, MeshMode, Runtime, RuntimeConfig, STAGES, SpawnParams};

use crate::instance::{SinewInstanceDesc, SinewVertexBuffer, play_params, write_streams};
use crate::model::{SinewModel, clip_of, model_ref};
use crate::status::{
    Error, Result, SinewStatus, borrow, borrow_mut, check_struct_size, guard, out_ptr, write_out,
};

/// Many characters run by Sinew's ECS schedule at a fixed rate (opaque).
///
/// Thread contract: one thread at a time (calls on one world must not overlap). During
/// `sinew_world_step` the world runs its systems on Sinew's worker pool (`threads` of the
/// first world created in the process). Different worlds may be used from different threads.
/// Step and read allocate nothing once the characters are spawned.
pub struct SinewWorld {
    runtime: Runtime,
}

/// How a world runs (see `sinew_world_create`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SinewWorldDesc {
    /// Size of this struct in bytes (`sizeof(SinewWorldDesc)`).
    pub struct_size: u32,
    /// Threads of this world's own compute pool (the calling thread included), >= 1.
    pub threads: u32,
    /// Fixed step rate, steps per second (> 0).
    pub hz: f64,
    /// At most this many fixed steps per `sinew_world_step` call (0: 8).
    pub max_steps_per_call: u32,
    /// Reserved, set to 0.
    pub reserved: u32,
}

/// Creates a world. On success `*out` holds it (destroy with `sinew_world_destroy`).
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_STRUCT_SIZE`, `SINEW_E_INVALID_ARGUMENT` (rate not
/// positive and finite, zero threads).
///
/// # Safety
/// `desc` NULL or valid for `desc->struct_size` bytes; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_create(
    desc: *const SinewWorldDesc,
    out: *mut *mut SinewWorld,
) -> SinewStatus {
    guard("sinew_world_create", || {
        // SAFETY: the caller's contract.
        let d = unsafe { borrow(desc, "desc") }?;
        // SAFETY: non-NULL; struct_size is the first field.
        unsafe { check_struct_size(desc, "SinewWorldDesc") }?;
        let out = out_ptr(out, "out")?;
        let config = RuntimeConfig {
            hz: d.hz,
            threads: d.threads as usize,
            max_steps_per_call: if d.max_steps_per_call == 0 {
                8
            } else {
                d.max_steps_per_call
            },
            ..RuntimeConfig::default()
        };
        let runtime = Runtime::new(config).map_err(|e| Error::invalid(e.to_string()))?;
        let handle = Box::into_raw(Box::new(SinewWorld { runtime }));
        // SAFETY: checked non-NULL.
        unsafe { write_out(out, handle) };
        Ok(())
    })
}

/// Destroys a world and its characters (NULL is ignored).
///
/// # Safety
/// `world` NULL or a live world not used by another thread; invalid afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_destroy(world: *mut SinewWorld) {
    crate::status::guard_value("sinew_world_destroy", (), || {
        if !world.is_null() {
            // SAFETY: made by `Box::into_raw` in `sinew_world_create`.
            drop(unsafe { Box::from_raw(world) });
        }
    });
}

unsafe fn with(
    name: &str,
    world: *mut SinewWorld,
    f: impl FnOnce(&mut Runtime) -> Result<()>,
) -> SinewStatus {
    guard(name, || {
        // SAFETY: the caller's contract.
        let w = unsafe { borrow_mut(world, "world") }?;
        f(&mut w.runtime)
    })
}

fn character(rt: &Runtime, id: u64) -> Result<Entity> {
    Entity::try_from_bits(id)
        .filter(|e| rt.world().get::<Character>(*e).is_some())
        .ok_or_else(|| Error::invalid(format!("world: no character {id:#x}")))
}

/// Spawns a character of `model` started as `desc` says (its `id` field is ignored: the world
/// numbers characters in spawn order). `*out` gets the character's handle, a 64-bit value
/// valid until it is despawned.
///
/// Errors: as `sinew_instance_create`.
///
/// # Safety
/// `world` as `sinew_world_destroy`'s; `model` NULL or live; `desc` NULL or valid for
/// `desc->struct_size` bytes; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_spawn(
    world: *mut SinewWorld,
    model: *const SinewModel,
    desc: *const SinewInstanceDesc,
    out: *mut u64,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_spawn", world, |rt| {
            let m = model_ref(model)?;
            let d = borrow(desc, "desc")?;
            check_struct_size(desc, "SinewInstanceDesc")?;
            let out = out_ptr(out, "out")?;
            let p = play_params(&m.model, d)?;
            let params = SpawnParams {
                clip: p.clip,
                time: p.time,
                speed: p.speed,
                meshes: p.meshes.map_or(MeshMode::None, MeshMode::Cpu),
                ..SpawnParams::default()
            };
            let e = rt
                .spawn(&m.model, &params)
                .map_err(|e| Error::new(SinewStatus::SinewENotFound, e.to_string()))?;
            write_out(out, e.to_bits());
            Ok(())
        })
    }
}

/// Despawns a character and its meshes.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (not a live character of this world).
///
/// # Safety
/// `world` NULL or a live world used by this thread only.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_despawn(
    world: *mut SinewWorld,
    character_id: u64,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_despawn", world, |rt| {
            let e = character(rt, character_id)?;
            rt.despawn(e);
            Ok(())
        })
    }
}

/// Number of live characters.
///
/// # Safety
/// `world` as `sinew_world_despawn`; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_character_count(
    world: *mut SinewWorld,
    out: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_character_count", world, |rt| {
            let out = out_ptr(out, "out")?;
            write_out(out, rt.character_count() as u32);
            Ok(())
        })
    }
}

/// Cross-fades a character to `clip` over `duration` seconds (0: switch at once), applied
/// immediately.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (unknown character, bad duration),
/// `SINEW_E_NOT_FOUND` (clip).
///
/// # Safety
/// As `sinew_world_despawn`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_cross_fade(
    world: *mut SinewWorld,
    character_id: u64,
    clip: u32,
    duration: f32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_cross_fade", world, |rt| {
            let e = character(rt, character_id)?;
            let model = rt
                .world()
                .get::<Character>(e)
                .map(|c| c.model.clone())
                .ok_or_else(|| Error::invalid("character without a model"))?;
            let c = clip_of(&model, clip)?;
            if !(duration.is_finite() && duration >= 0.0) {
                return Err(Error::invalid(format!(
                    "fade duration is {duration}, expected a finite number >= 0"
                )));
            }
            if let Some(mut p) = rt.player_mut(e) {
                p.cross_fade(c, duration);
            }
            Ok(())
        })
    }
}

/// Adds `dt` seconds of real time and runs as many fixed steps as fit; `steps` (may be NULL)
/// gets how many ran.
///
/// Errors: `SINEW_E_NULL`, `SINEW_E_INVALID_ARGUMENT` (NaN, infinite or negative `dt`).
///
/// # Safety
/// `world` as `sinew_world_despawn`; `steps` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_step(
    world: *mut SinewWorld,
    dt: f64,
    steps: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_step", world, |rt| {
            if !(dt.is_finite() && dt >= 0.0) {
                return Err(Error::invalid(format!(
                    "dt is {dt}, expected a finite number of seconds >= 0"
                )));
            }
            let n = rt.step(dt);
            if !steps.is_null() {
                write_out(steps, n);
            }
            Ok(())
        })
    }
}

/// Copies mesh `mesh` of a character (the model's mesh order) into `buffer`, as
/// `sinew_instance_read_mesh` does.
///
/// Errors: also `SINEW_E_STATE` before the mesh's first step or for a character spawned
/// with `SINEW_INSTANCE_NO_MESHES`.
///
/// # Safety
/// `world` as `sinew_world_despawn`; `buffer` and `needed` as in `sinew_instance_read_mesh`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_read_mesh(
    world: *mut SinewWorld,
    character_id: u64,
    mesh: u32,
    buffer: *const SinewVertexBuffer,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_read_mesh", world, |rt| {
            let e = character(rt, character_id)?;
            let meshes = rt.meshes(e);
            let Some(&me) = meshes.get(mesh as usize) else {
                return Err(Error::new(
                    SinewStatus::SinewEState,
                    format!(
                        "character {character_id:#x} has {} mesh entities, mesh {mesh} requested",
                        meshes.len()
                    ),
                ));
            };
            let d = rt
                .deformed(me)
                .filter(|d| !d.streams.positions.is_empty())
                .ok_or_else(|| {
                    Error::new(
                        SinewStatus::SinewEState,
                        format!(
                            "mesh {mesh} of character {character_id:#x} has not been deformed yet"
                        ),
                    )
                })?;
            write_streams(
                &format_args!("character {character_id:#x} mesh {mesh}"),
                &d.streams,
                buffer,
                needed,
            )
        })
    }
}

/// Copies the wall time of each stage of the last frame, in seconds, into `out` (`capacity`
/// doubles); `needed` gets the stage count (8: advance, sample, blend, pose, palette, deform,
/// bounds, extract — names from `sinew_world_stage_name`).
///
/// # Safety
/// `world` as `sinew_world_despawn`; `out` NULL or valid for `capacity` doubles; `needed` NULL
/// or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sinew_world_stage_times(
    world: *mut SinewWorld,
    out: *mut f64,
    capacity: u32,
    needed: *mut u32,
) -> SinewStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with("sinew_world_stage_times", world, |rt| {
            let needed = out_ptr(needed, "needed")?;
            let times = rt.stage_times().0;
            write_out(needed, times.len() as u32);
            if (capacity as usize) < times.len() || out.is_null() {
                return Err(crate::too_small(
                    "stage time buffer",
                    capacity as usize,
                    times.len(),
                ));
            }
            for (k, t) in times.iter().enumerate() {
                out.add(k).write_unaligned(t.as_secs_f64());
            }
            Ok(())
        })
    }
}

/// Static NUL-terminated name of stage `index` (`"advance"` .. `"extract"`), NULL past the
/// last stage.
#[unsafe(no_mangle)]
pub extern "C" fn sinew_world_stage_name(index: u32) -> *const std::ffi::c_char {
    const NAMES: [&[u8]; 8] = [
        b"advance\0",
        b"sample\0",
        b"blend\0",
        b"pose\0",
        b"palette\0",
        b"deform\0",
        b"bounds\0",
        b"extract\0",
    ];
    debug_assert_eq!(STAGES.len(), NAMES.len());
    NAMES
        .get(index as usize)
        .map_or(std::ptr::null(), |n| n.as_ptr().cast())
}
