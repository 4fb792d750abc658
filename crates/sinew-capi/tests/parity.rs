//! The C ABI gives the Rust instance's results: the Fox scenario driven through the `extern
//! "C"` functions (exactly what C calls) against `CharacterInstance`, vertices within 1e-6 of
//! the bounding-box diagonal, LBS and DQS; palettes in the documented layouts; the world and
//! the warp against the same Rust calls.

mod scenario;

use std::ffi::CString;
use std::ptr::null_mut;
use std::sync::Arc;

use glam::Vec3;
use sinew_capi::*;
use sinew_character::{CharacterInstance, CharacterModel};
use sinew_deform::skin::SkinMethod;

fn fox_path() -> CString {
    let p = sinew_testdata::gltf("Fox/Fox.glb");
    CString::new(p.to_str().unwrap()).unwrap()
}

fn fox_model() -> Arc<CharacterModel> {
    let g = sinew_gltf::load(sinew_testdata::gltf("Fox/Fox.glb")).unwrap();
    CharacterModel::from_gltf(&g, "Fox").unwrap()
}

#[track_caller]
fn ok(s: SinewStatus) {
    if s != SinewStatus::SinewOk {
        let mut buf = vec![0u8; 1024];
        let mut n = 0usize;
        // SAFETY: a 1024-byte buffer and a valid `n`.
        unsafe { sinew_last_error(buf.as_mut_ptr().cast(), buf.len(), &mut n) };
        panic!("{s:?}: {}", String::from_utf8_lossy(&buf[..n]));
    }
}

fn diagonal(fox: &CharacterInstance) -> f64 {
    sinew_testdata::diagonal(
        fox.meshes()
            .iter()
            .flat_map(|m| m.streams.positions.iter())
            .map(|p| p.as_dvec3().to_array()),
    )
}

fn max_diff(a: &[f32], b: &[Vec3]) -> f64 {
    assert_eq!(a.len(), 3 * b.len());
    a.chunks_exact(3)
        .zip(b)
        .map(|(x, y)| (Vec3::from_slice(x) - *y).as_dvec3().length())
        .fold(0.0, f64::max)
}

/// Handles of an ABI run of the scenario.
struct Abi {
    model: *mut SinewModel,
    inst: *mut SinewInstance,
    run: u32,
}

impl Abi {
    fn new(method: SinewSkinMethod, flags: u32) -> Self {
        let path = fox_path();
        let mut model = null_mut();
        let mut inst = null_mut();
        let (mut walk, mut run) = (0u32, 0u32);
        // SAFETY: valid pointers and NUL-terminated strings; handles freed in `drop`.
        unsafe {
            ok(sinew_model_load(path.as_ptr(), &mut model));
            ok(sinew_model_clip_index(model, c"Walk".as_ptr(), &mut walk));
            ok(sinew_model_clip_index(model, c"Run".as_ptr(), &mut run));
            let desc = SinewInstanceDesc {
                struct_size: size_of::<SinewInstanceDesc>() as u32,
                clip: walk as i32,
                time: 0.0,
                speed: 1.0,
                skin_method: method as u32,
                flags,
                id: 0,
            };
            ok(sinew_instance_create(model, &desc, &mut inst));
        }
        Self { model, inst, run }
    }

    fn frame(&mut self, f: usize) -> SinewAdvanceResult {
        let mut r = SinewAdvanceResult {
            struct_size: size_of::<SinewAdvanceResult>() as u32,
            ..Default::default()
        };
        // SAFETY: a live instance used by this thread only.
        unsafe {
            if f == scenario::FADE_AT {
                ok(sinew_instance_cross_fade(
                    self.inst,
                    self.run,
                    scenario::FADE,
                ));
            }
            ok(sinew_instance_advance(self.inst, scenario::DT, &mut r));
            ok(sinew_instance_evaluate(self.inst));
            ok(sinew_instance_deform(self.inst));
        }
        r
    }

    /// Mesh `m`'s positions and normals, read through an interleaved 8-float vertex.
    fn read(&self, m: u32, n: usize, normals: bool) -> (Vec<f32>, Vec<f32>) {
        let mut inter = vec![f32::NAN; n * 8];
        let normals_at = if normals {
            inter[3..].as_mut_ptr()
        } else {
            null_mut()
        };
        let buf = SinewVertexBuffer {
            struct_size: size_of::<SinewVertexBuffer>() as u32,
            vertex_capacity: n as u32,
            positions: inter.as_mut_ptr(),
            normals: normals_at,
            tangents: null_mut(),
            position_stride: 32,
            normal_stride: 32,
            tangent_stride: 0,
            reserved: 0,
        };
        let mut needed = 0;
        // SAFETY: `inter` holds `n` vertices of 32 bytes.
        unsafe { ok(sinew_instance_read_mesh(self.inst, m, &buf, &mut needed)) };
        assert_eq!(needed as usize, n);
        let pos = inter
            .chunks_exact(8)
            .flat_map(|v| v[..3].to_vec())
            .collect();
        let nrm = if normals {
            inter
                .chunks_exact(8)
                .flat_map(|v| v[3..6].to_vec())
                .collect()
        } else {
            assert!(
                inter
                    .chunks_exact(8)
                    .all(|v| v[3..6].iter().all(|x| x.is_nan()))
            );
            Vec::new()
        };
        assert!(
            inter
                .chunks_exact(8)
                .all(|v| v[6].is_nan() && v[7].is_nan()),
            "wrote past its attributes"
        );
        (pos, nrm)
    }
}

impl Drop for Abi {
    fn drop(&mut self) {
        // SAFETY: handles made in `new`, not used afterwards.
        unsafe {
            sinew_instance_destroy(self.inst);
            sinew_model_release(self.model);
        }
    }
}

fn compare_scenario(method: SkinMethod, code: SinewSkinMethod) {
    let model = fox_model();
    let mut abi = Abi::new(code, SINEW_INSTANCE_FULL_PALETTES);
    let mut worst = 0.0f64;
    let mut events = 0usize;
    let (fox, rust_events) = scenario::run_rust(&model, method, |f, fox| {
        let r = abi.frame(f);
        events += r.event_count as usize;
        assert_eq!(
            r.event_count as usize,
            fox.player().fired().len(),
            "frame {f} events"
        );
        let tol = 1e-6 * diagonal(fox);
        for (mi, m) in fox.meshes().iter().enumerate() {
            let has_normals = !m.streams.normals.is_empty();
            let (pos, nrm) = abi.read(mi as u32, m.streams.positions.len(), has_normals);
            let d = max_diff(&pos, &m.streams.positions);
            assert!(
                d <= tol,
                "frame {f} mesh {mi}: positions differ by {d} > {tol}"
            );
            if has_normals {
                let dn = max_diff(&nrm, &m.streams.normals);
                assert!(dn <= 1e-6, "frame {f} mesh {mi}: normals differ by {dn}");
            }
            worst = worst.max(d / diagonal(fox));
        }
    });
    assert_eq!(events, rust_events);
    assert!(worst <= 1e-6, "worst relative error {worst}");

    // Palettes: 3x4 row-major matrices and (real, dual) xyzw dual quaternions of skin 0.
    let p = &fox.palettes()[0];
    let n = p.len();
    let mut mats = vec![0.0f32; 12 * n];
    let mut dqs = vec![0.0f32; 8 * n];
    let mut needed = 0;
    // SAFETY: buffers of `n` joints.
    unsafe {
        ok(sinew_instance_palette_matrices(
            abi.inst,
            0,
            mats.as_mut_ptr(),
            n as u32,
            &mut needed,
        ));
        assert_eq!(needed as usize, n);
        ok(sinew_instance_palette_dual_quats(
            abi.inst,
            0,
            dqs.as_mut_ptr(),
            n as u32,
            &mut needed,
        ));
    }
    let q = Vec3::new(0.3, -1.2, 2.5);
    for j in 0..n {
        let r = &mats[12 * j..12 * j + 12];
        let by_rows = Vec3::new(
            r[0] * q.x + r[1] * q.y + r[2] * q.z + r[3],
            r[4] * q.x + r[5] * q.y + r[6] * q.z + r[7],
            r[8] * q.x + r[9] * q.y + r[10] * q.z + r[11],
        );
        let want = p.matrices[j].transform_point3(q);
        assert!(
            (by_rows - want).length() <= 1e-4 * want.length().max(1.0),
            "joint {j} matrix"
        );
        // The Rust LBS instance computes matrices only; then compare with a whole palette
        // made from its matrices.
        let d = match p.dual_quats.get(j) {
            Some(d) => *d,
            None => {
                let mut whole = sinew_math::SkinPalette::with_len(n);
                whole.set_from_matrices(&p.matrices);
                whole.dual_quats[j]
            }
        };
        let want_dq = [d.real.to_array(), d.dual.to_array()].concat();
        let close = dqs[8 * j..8 * j + 8]
            .iter()
            .zip(&want_dq)
            .all(|(a, b)| (a - b).abs() <= 1e-5 * b.abs().max(1.0));
        assert!(
            close,
            "joint {j} dual quaternion {:?} vs {want_dq:?}",
            &dqs[8 * j..8 * j + 8]
        );
    }
}

#[test]
fn abi_vertices_equal_the_instance_dqs() {
    compare_scenario(SkinMethod::Dqs, SinewSkinMethod::SinewSkinDqs);
}

#[test]
fn abi_vertices_equal_the_instance_lbs() {
    compare_scenario(SkinMethod::Lbs, SinewSkinMethod::SinewSkinLbs);
}

/// The C program's dumps (`scripts/test-capi` runs it first and sets `SINEW_CAPI_C_DUMPS`)
/// against the Rust instance after the scenario, within 1e-6 of the bbox diagonal.
#[test]
#[ignore = "needs the C program's output: run by scripts/test-capi"]
fn c_program_vertices_equal_the_instance() {
    let dir =
        std::env::var("SINEW_CAPI_C_DUMPS").expect("SINEW_CAPI_C_DUMPS (set by scripts/test-capi)");
    let model = fox_model();
    for (method, file) in [
        (SkinMethod::Dqs, "c_dqs.f32"),
        (SkinMethod::Lbs, "c_lbs.f32"),
    ] {
        let (fox, _) = scenario::run_rust(&model, method, |_, _| {});
        let bytes = std::fs::read(std::path::Path::new(&dir).join(file)).expect(file);
        let c: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        let rust: Vec<Vec3> = fox
            .meshes()
            .iter()
            .flat_map(|m| m.streams.positions.clone())
            .collect();
        let d = max_diff(&c, &rust);
        let tol = 1e-6 * diagonal(&fox);
        assert!(
            d <= tol,
            "{file}: C vertices differ from the instance by {d} > {tol}"
        );
    }
}

/// A world's Fox equals an instance fed the same steps (same stages), and reports 8 stage
/// times.
#[test]
fn world_streams_equal_the_instance() {
    let path = fox_path();
    let model = fox_model();
    let (mut m, mut w) = (null_mut(), null_mut());
    let mut ch = [0u64; 2];
    // SAFETY: valid pointers; handles freed at the end.
    unsafe {
        ok(sinew_model_load(path.as_ptr(), &mut m));
        let wd = SinewWorldDesc {
            struct_size: size_of::<SinewWorldDesc>() as u32,
            threads: 1,
            hz: 60.0,
            max_steps_per_call: 0,
            reserved: 0,
        };
        ok(sinew_world_create(&wd, &mut w));
        let desc = SinewInstanceDesc {
            struct_size: size_of::<SinewInstanceDesc>() as u32,
            clip: model.clip_index("Walk").unwrap() as i32,
            time: 0.0,
            speed: 1.0,
            skin_method: SinewSkinMethod::SinewSkinDqs as u32,
            flags: 0,
            id: 0,
        };
        ok(sinew_world_spawn(w, m, &desc, &mut ch[0]));
        ok(sinew_world_spawn(w, m, &desc, &mut ch[1]));
        let mut count = 0;
        ok(sinew_world_character_count(w, &mut count));
        assert_eq!(count, 2);
        ok(sinew_world_despawn(w, ch[1]));
        ok(sinew_world_character_count(w, &mut count));
        assert_eq!(count, 1);
        assert_eq!(
            sinew_world_despawn(w, ch[1]),
            SinewStatus::SinewEInvalidArgument
        );
    }
    let mut fox = CharacterInstance::new(
        &model,
        0,
        &sinew_character::PlayParams {
            clip: model.clip_index("Walk"),
            meshes: Some(SkinMethod::Dqs),
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..30 {
        let mut steps = 0;
        // SAFETY: a live world.
        unsafe { ok(sinew_world_step(w, 1.0 / 60.0, &mut steps)) };
        assert_eq!(steps, 1);
        fox.step(f64::from(1.0f32 / 60.0)).unwrap();
    }
    let tol = 1e-6 * diagonal(&fox);
    for (mi, mesh) in fox.meshes().iter().enumerate() {
        let n = mesh.streams.positions.len();
        let mut pos = vec![0.0f32; 3 * n];
        let buf = SinewVertexBuffer {
            struct_size: size_of::<SinewVertexBuffer>() as u32,
            vertex_capacity: n as u32,
            positions: pos.as_mut_ptr(),
            normals: null_mut(),
            tangents: null_mut(),
            position_stride: 0,
            normal_stride: 0,
            tangent_stride: 0,
            reserved: 0,
        };
        let mut needed = 0;
        // SAFETY: `pos` holds `n` packed positions.
        unsafe {
            ok(sinew_world_read_mesh(
                w,
                ch[0],
                mi as u32,
                &buf,
                &mut needed,
            ))
        };
        let d = max_diff(&pos, &mesh.streams.positions);
        assert!(
            d <= tol,
            "mesh {mi}: world differs from the instance by {d} > {tol}"
        );
    }
    let mut times = [0.0f64; 8];
    let mut needed = 0;
    // SAFETY: 8 doubles.
    unsafe {
        ok(sinew_world_stage_times(
            w,
            times.as_mut_ptr(),
            8,
            &mut needed,
        ));
        assert_eq!(needed, 8);
        assert!(times.iter().all(|t| t.is_finite() && *t >= 0.0));
        let name = std::ffi::CStr::from_ptr(sinew_world_stage_name(5));
        assert_eq!(name.to_str().unwrap(), "deform");
        assert!(sinew_world_stage_name(8).is_null());
        sinew_world_destroy(w);
        sinew_model_release(m);
    }
}

/// The ABI's MLS warp of a caller buffer (rows padded to a larger stride) equals
/// `sinew_deform::warp::warp_image` on the same image.
#[test]
fn warp_equals_the_rust_warp() {
    let (w, h) = (40u32, 30u32);
    let img = image::RgbaImage::from_fn(w, h, |x, y| {
        image::Rgba([(x * 6) as u8, (y * 8) as u8, ((x + y) * 3) as u8, 255])
    });
    let rest = [5.0f32, 5.0, 34.0, 6.0, 20.0, 24.0];
    let targets = [7.0f32, 5.0, 33.0, 8.0, 18.0, 22.0];
    let pts = |a: &[f32]| {
        a.chunks_exact(2)
            .map(|c| glam::Vec2::new(c[0], c[1]))
            .collect::<Vec<_>>()
    };
    let want = sinew_deform::warp::warp_image(
        &img,
        sinew_deform::warp::MlsMethod::Rigid,
        1.0,
        8,
        &pts(&rest),
        &pts(&targets),
    )
    .unwrap();
    let stride = 4 * w as usize + 12;
    let mut src = vec![0u8; stride * h as usize];
    for (y, row) in img.chunks_exact(4 * w as usize).enumerate() {
        src[y * stride..y * stride + row.len()].copy_from_slice(row);
    }
    let mut dst = vec![0xeeu8; stride * h as usize];
    let desc = SinewWarpDesc {
        struct_size: size_of::<SinewWarpDesc>() as u32,
        width: w,
        height: h,
        cells: 8,
        method: SinewMlsMethod::SinewMlsRigid as u32,
        alpha: 1.0,
        rest_handles: rest.as_ptr(),
        handle_count: 3,
        reserved: 0,
    };
    let mut warp = null_mut();
    // SAFETY: buffers of `h` rows of `stride` bytes; 3 handles.
    unsafe {
        ok(sinew_warp_create(&desc, &mut warp));
        ok(sinew_warp_apply(
            warp,
            targets.as_ptr(),
            3,
            src.as_ptr(),
            stride as u32,
            dst.as_mut_ptr(),
            stride as u32,
        ));
        let bad = [1000.0f32, 0.0, 0.0, 0.0, 0.0, 0.0];
        let before = dst.clone();
        assert_eq!(
            sinew_warp_apply(
                warp,
                bad.as_ptr(),
                3,
                src.as_ptr(),
                stride as u32,
                dst.as_mut_ptr(),
                stride as u32
            ),
            SinewStatus::SinewEInvalidArgument
        );
        assert_eq!(dst, before, "a failed warp wrote the output");
        sinew_warp_destroy(warp);
    }
    for y in 0..h as usize {
        let row = &dst[y * stride..y * stride + 4 * w as usize];
        assert_eq!(
            row,
            &want.as_raw()[y * 4 * w as usize..(y + 1) * 4 * w as usize],
            "row {y}"
        );
        assert!(
            dst[y * stride + 4 * w as usize..(y + 1) * stride]
                .iter()
                .all(|b| *b == 0xee),
            "row {y} padding written"
        );
    }
}

/// A model from bytes (no folder: the GLB's BIN chunk) equals the model from the file; an
/// instance keeps its model alive after the caller's last release.
#[test]
fn model_from_bytes_equals_model_from_file_and_outlives_release() {
    let bytes = std::fs::read(sinew_testdata::gltf("Fox/Fox.glb")).unwrap();
    let mut a = Abi::new(SinewSkinMethod::SinewSkinLbs, 0);
    let (mut m, mut inst) = (null_mut(), null_mut());
    // SAFETY: valid pointers; handles freed below.
    unsafe {
        ok(sinew_model_load_bytes(
            bytes.as_ptr(),
            bytes.len(),
            std::ptr::null(),
            c"Fox".as_ptr(),
            &mut m,
        ));
        let (mut ca, mut cb) = (0, 0);
        ok(sinew_model_clip_count(a.model, &mut ca));
        ok(sinew_model_clip_count(m, &mut cb));
        assert_eq!((ca, cb), (3, 3));
        let desc = SinewInstanceDesc {
            struct_size: size_of::<SinewInstanceDesc>() as u32,
            clip: 1,
            time: 0.0,
            speed: 1.0,
            skin_method: SinewSkinMethod::SinewSkinLbs as u32,
            flags: 0,
            id: 0,
        };
        ok(sinew_instance_create(m, &desc, &mut inst));
        // Two references (retain), both released: the instance still holds its own.
        sinew_model_retain(m);
        sinew_model_release(m);
        sinew_model_release(m);
    }
    let mut b = Abi {
        model: null_mut(),
        inst,
        run: a.run,
    };
    for f in 0..20 {
        a.frame(f);
        b.frame(f);
    }
    let (pa, _) = a.read(0, 1728, false);
    let (pb, _) = b.read(0, 1728, false);
    assert_eq!(pa, pb, "bytes-loaded model deforms differently");
}

/// Root motion through `sinew_instance_advance` equals the instance's `take_root_motion`, frame
/// by frame, across the Walk → Run cross-fade.
#[test]
fn root_motion_equals_the_instance() {
    let model = fox_model();
    let rust_instance = |root: usize| {
        let mut fox = CharacterInstance::new(
            &model,
            0,
            &sinew_character::PlayParams {
                clip: model.clip_index("Walk"),
                meshes: None,
                ..Default::default()
            },
        )
        .unwrap();
        fox.player_mut().set_root_motion(Some(root));
        fox
    };
    // The joint with the most horizontal motion (the Fox walks in place at its skeleton root).
    let motion = |root: usize| {
        let mut fox = rust_instance(root);
        (0..scenario::FRAMES)
            .map(|_| {
                let _ = fox.advance(scenario::DT).len();
                fox.take_root_motion().translation.length()
            })
            .sum::<f32>()
    };
    let root = (0..model.joint_count())
        .max_by(|a, b| motion(*a).total_cmp(&motion(*b)))
        .unwrap();
    let abi = Abi::new(SinewSkinMethod::SinewSkinLbs, SINEW_INSTANCE_NO_MESHES);
    let mut fox = rust_instance(root);
    // SAFETY: a live instance.
    unsafe { ok(sinew_instance_set_root_motion(abi.inst, root as i32)) };
    let mut moved = 0.0f32;
    for f in 0..scenario::FRAMES {
        let mut r = SinewAdvanceResult {
            struct_size: size_of::<SinewAdvanceResult>() as u32,
            ..Default::default()
        };
        // SAFETY: a live instance.
        unsafe {
            if f == scenario::FADE_AT {
                ok(sinew_instance_cross_fade(abi.inst, abi.run, scenario::FADE));
                fox.player_mut()
                    .cross_fade(abi.run as usize, scenario::FADE);
            }
            ok(sinew_instance_advance(abi.inst, scenario::DT, &mut r));
            ok(sinew_instance_evaluate(abi.inst));
        }
        let _ = fox.advance(scenario::DT).len();
        let rm = fox.take_root_motion();
        fox.evaluate();
        assert_eq!(r.root_translation, rm.translation.to_array(), "frame {f}");
        assert_eq!(r.root_yaw, rm.yaw, "frame {f}");
        moved += rm.translation.length();
    }
    assert!(moved > 0.0, "the Fox's root did not move");
    // Reading meshes of an instance without meshes is a state error.
    let mut needed = 0;
    let mut pos = vec![0.0f32; 3 * 1728];
    let buf = SinewVertexBuffer {
        struct_size: size_of::<SinewVertexBuffer>() as u32,
        vertex_capacity: 1728,
        positions: pos.as_mut_ptr(),
        normals: null_mut(),
        tangents: null_mut(),
        position_stride: 0,
        normal_stride: 0,
        tangent_stride: 0,
        reserved: 0,
    };
    // SAFETY: a live instance and a buffer of 1728 positions.
    let s = unsafe { sinew_instance_read_mesh(abi.inst, 0, &buf, &mut needed) };
    assert_eq!(s, SinewStatus::SinewEState);
}

/// Events crossed by an advance come out of `sinew_instance_events` in order, with their clip,
/// index, time and name; a too-small buffer gets the count and nothing else.
#[test]
fn events_through_the_abi() {
    use sinew_anim::{ClipBuilder, Interpolation, JointDef, Skeleton, Transform};
    let (skeleton, _) =
        Skeleton::new(vec![JointDef::new("root", None, Transform::IDENTITY)]).unwrap();
    let clip = ClipBuilder::new("steps")
        .translation(
            0,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[Vec3::ZERO, Vec3::X],
        )
        .event("left", 0.25)
        .event("right", 0.75)
        .build()
        .unwrap();
    let model = CharacterModel::new("stepper", skeleton, vec![], vec![clip], vec![]).unwrap();
    let m = model_handle(model);
    let mut inst = null_mut();
    let desc = SinewInstanceDesc {
        struct_size: size_of::<SinewInstanceDesc>() as u32,
        clip: 0,
        time: 0.0,
        speed: 1.0,
        skin_method: 0,
        flags: SINEW_INSTANCE_NO_MESHES,
        id: 0,
    };
    let mut r = SinewAdvanceResult {
        struct_size: size_of::<SinewAdvanceResult>() as u32,
        ..Default::default()
    };
    let mut ev = [SinewEvent::default(); 4];
    let mut needed = 0u32;
    // SAFETY: valid pointers; handles freed at the end.
    unsafe {
        ok(sinew_instance_create(m, &desc, &mut inst));
        ok(sinew_instance_advance(inst, 0.5, &mut r));
        assert_eq!(r.event_count, 1);
        ok(sinew_instance_advance(inst, 0.8, &mut r));
        assert_eq!(
            r.event_count, 2,
            "right at 0.75, then left at 0.25 of the next loop"
        );
        let sentinel = SinewEvent {
            clip: 9,
            event: 9,
            time: 9.0,
            fading_out: 9,
        };
        ev[0] = sentinel;
        assert_eq!(
            sinew_instance_events(inst, ev.as_mut_ptr(), 1, &mut needed),
            SinewStatus::SinewEBufferTooSmall
        );
        assert_eq!((needed, ev[0]), (2, sentinel));
        ok(sinew_instance_events(inst, ev.as_mut_ptr(), 4, &mut needed));
        let got: Vec<(u32, u32, f32, u32)> = ev[..2]
            .iter()
            .map(|e| (e.clip, e.event, e.time, e.fading_out))
            .collect();
        assert_eq!(got, vec![(0, 1, 0.75, 0), (0, 0, 0.25, 0)]);
        let mut name = [0u8; 8];
        let mut n = 0usize;
        ok(sinew_model_event_name(
            m,
            0,
            1,
            name.as_mut_ptr().cast(),
            name.len(),
            &mut n,
        ));
        assert_eq!(&name[..n + 1], b"right\0");
        assert_eq!(
            sinew_model_event_name(m, 0, 2, name.as_mut_ptr().cast(), name.len(), &mut n),
            SinewStatus::SinewENotFound
        );
        sinew_instance_destroy(inst);
        sinew_model_release(m);
    }
}
