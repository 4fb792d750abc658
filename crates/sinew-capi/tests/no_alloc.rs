//! The per-frame ABI calls (advance, events, evaluate, deform, read, palettes, step, the
//! world's step and read) allocate nothing once the objects are created: a counting global
//! allocator sees zero allocations over 120 frames, cross-fades included.

use std::alloc::{GlobalAlloc, Layout, System};
use std::ptr::null_mut;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use sinew_capi::*;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout, forwarded.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: memory from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const CALLS: [&str; 12] = [
    "sinew_instance_cross_fade",
    "sinew_world_cross_fade",
    "sinew_instance_advance",
    "sinew_instance_events",
    "sinew_instance_evaluate",
    "sinew_instance_deform",
    "sinew_instance_read_mesh",
    "sinew_instance_palette_matrices",
    "sinew_instance_palette_dual_quats",
    "sinew_instance_step",
    "sinew_world_step",
    "sinew_world_read_mesh",
];
static PER_CALL: [AtomicUsize; 12] = [const { AtomicUsize::new(0) }; 12];

/// Runs one call, adding its allocations to its counter.
fn counted(k: usize, f: impl FnOnce()) {
    let before = ALLOCS.load(Ordering::Relaxed);
    f();
    PER_CALL[k].fetch_add(ALLOCS.load(Ordering::Relaxed) - before, Ordering::Relaxed);
}

#[test]
fn per_frame_calls_do_not_allocate() {
    let path =
        std::ffi::CString::new(sinew_testdata::gltf("Fox/Fox.glb").to_str().unwrap()).unwrap();
    let (mut m, mut inst, mut world) = (null_mut(), null_mut(), null_mut());
    let (mut walk, mut run, mut joints, mut ch) = (0u32, 0u32, 0u32, 0u64);
    let mut info = SinewMeshInfo {
        struct_size: size_of::<SinewMeshInfo>() as u32,
        ..Default::default()
    };
    // SAFETY: valid pointers; handles freed at the end; one thread.
    unsafe {
        assert_eq!(
            sinew_model_load(path.as_ptr(), &mut m),
            SinewStatus::SinewOk
        );
        sinew_model_clip_index(m, c"Walk".as_ptr(), &mut walk);
        sinew_model_clip_index(m, c"Run".as_ptr(), &mut run);
        sinew_model_skin_joint_count(m, 0, &mut joints);
        sinew_model_mesh_info(m, 0, &mut info);
        let desc = SinewInstanceDesc {
            struct_size: size_of::<SinewInstanceDesc>() as u32,
            clip: walk as i32,
            time: 0.0,
            speed: 1.0,
            skin_method: SinewSkinMethod::SinewSkinDqs as u32,
            flags: 0,
            id: 0,
        };
        assert_eq!(
            sinew_instance_create(m, &desc, &mut inst),
            SinewStatus::SinewOk
        );
        let wd = SinewWorldDesc {
            struct_size: size_of::<SinewWorldDesc>() as u32,
            threads: 1,
            hz: 60.0,
            max_steps_per_call: 0,
            reserved: 0,
        };
        assert_eq!(sinew_world_create(&wd, &mut world), SinewStatus::SinewOk);
        assert_eq!(
            sinew_world_spawn(world, m, &desc, &mut ch),
            SinewStatus::SinewOk
        );
    }
    let n = info.vertex_count as usize;
    let mut verts = vec![0.0f32; 3 * n];
    let mut pal = vec![0.0f32; 12 * joints as usize];
    let mut dq = vec![0.0f32; 8 * joints as usize];
    let mut events = [SinewEvent::default(); 16];
    let mut adv = SinewAdvanceResult {
        struct_size: size_of::<SinewAdvanceResult>() as u32,
        ..Default::default()
    };
    let buf = SinewVertexBuffer {
        struct_size: size_of::<SinewVertexBuffer>() as u32,
        vertex_capacity: n as u32,
        positions: verts.as_mut_ptr(),
        normals: null_mut(),
        tangents: null_mut(),
        position_stride: 0,
        normal_stride: 0,
        tangent_stride: 0,
        reserved: 0,
    };
    let mut needed = 0u32;
    let mut frame = |f: usize| {
        // SAFETY: live handles, buffers of the queried sizes.
        unsafe {
            if f == 40 {
                counted(0, || {
                    assert_eq!(
                        sinew_instance_cross_fade(inst, run, 0.3),
                        SinewStatus::SinewOk
                    )
                });
                counted(1, || {
                    assert_eq!(
                        sinew_world_cross_fade(world, ch, run, 0.3),
                        SinewStatus::SinewOk
                    )
                });
            }
            counted(2, || {
                assert_eq!(
                    sinew_instance_advance(inst, 1.0 / 60.0, &mut adv),
                    SinewStatus::SinewOk
                )
            });
            counted(3, || {
                assert_eq!(
                    sinew_instance_events(inst, events.as_mut_ptr(), 16, &mut needed),
                    SinewStatus::SinewOk
                )
            });
            counted(4, || {
                assert_eq!(sinew_instance_evaluate(inst), SinewStatus::SinewOk)
            });
            counted(5, || {
                assert_eq!(sinew_instance_deform(inst), SinewStatus::SinewOk)
            });
            counted(6, || {
                assert_eq!(
                    sinew_instance_read_mesh(inst, 0, &buf, &mut needed),
                    SinewStatus::SinewOk
                )
            });
            counted(7, || {
                assert_eq!(
                    sinew_instance_palette_matrices(inst, 0, pal.as_mut_ptr(), joints, &mut needed),
                    SinewStatus::SinewOk
                )
            });
            counted(8, || {
                assert_eq!(
                    sinew_instance_palette_dual_quats(
                        inst,
                        0,
                        dq.as_mut_ptr(),
                        joints,
                        &mut needed
                    ),
                    SinewStatus::SinewOk
                )
            });
            counted(9, || {
                assert_eq!(sinew_instance_step(inst, 0.0), SinewStatus::SinewOk)
            });
            counted(10, || {
                assert_eq!(
                    sinew_world_step(world, 1.0 / 60.0, null_mut()),
                    SinewStatus::SinewOk
                )
            });
            counted(11, || {
                assert_eq!(
                    sinew_world_read_mesh(world, ch, 0, &buf, &mut needed),
                    SinewStatus::SinewOk
                )
            });
        }
    };
    // Warm-up: buffers that grow on first use (event lists, the world's first frames).
    for f in 0..60 {
        frame(f);
    }
    COUNTING.store(true, Ordering::Relaxed);
    for f in 0..120 {
        frame(if f == 0 { 40 } else { 60 + f });
    }
    COUNTING.store(false, Ordering::Relaxed);
    let allocs = ALLOCS.load(Ordering::Relaxed);
    // SAFETY: handles made above, not used afterwards.
    unsafe {
        sinew_world_destroy(world);
        sinew_instance_destroy(inst);
        sinew_model_release(m);
    }
    let per_call: Vec<(&str, usize)> = CALLS
        .iter()
        .zip(&PER_CALL)
        .map(|(n, c)| (*n, c.load(Ordering::Relaxed)))
        .filter(|(_, c)| *c > 0)
        .collect();
    assert_eq!(
        allocs, 0,
        "{allocs} allocations in 120 frames of per-frame calls: {per_call:?}"
    );
}
