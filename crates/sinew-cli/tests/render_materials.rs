//! Materials in the renderer `sinew render` uses (the viewer's `GpuModel` on `sinew_gpu`'s
//! renderer), on the textured shared models Fox, CesiumMan and AnimatedCube.
//!
//! Colour check: one render in [`Shading::TexCoords`] gives the base colour texture
//! coordinates each silhouette pixel used; the test samples the texture there on the CPU
//! (bilinear, level 0, in linear light, times the base colour factor) and compares with an
//! [`Shading::Unlit`] render of the same frame (lighting is left out so the comparison is of
//! the texture alone). Tolerances (linear RGB): the means agree within 0.03 per channel, and at
//! least 80 % of the pixels agree within 0.1 per channel (the GPU samples coarser mip levels
//! where the texture is minified, and texel seams move by a fraction of a pixel). A flat tan
//! render — the look before materials — is far outside both.

use std::path::Path;

use glam::{Vec2, Vec4};
use sinew_gltf::material::{Image, Wrap};
use sinew_gpu::{Deformers, GpuContext, OffscreenTarget, OrbitCamera, Renderer, Scene, Shading};
use sinew_testdata::shared_dir as shared;
use sinew_viewer::model::GpuModel;

const SIZE: u32 = 256;

fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Bilinear sample of level 0 in linear light (RGB from sRGB bytes, alpha linear), with the
/// texture's wrap modes, at texture coordinate `uv` (texel centres at (i + 0.5) / size).
fn sample(img: &Image, uv: Vec2, wrap: (Wrap, Wrap)) -> Vec4 {
    let u = wrap.0.apply(uv.x) * img.width as f32 - 0.5;
    let v = wrap.1.apply(uv.y) * img.height as f32 - 0.5;
    let (x0, y0) = (u.floor(), v.floor());
    let (fx, fy) = (u - x0, v - y0);
    let texel = |x: f32, y: f32| {
        let wrap_i = |i: i64, n: u32, w: Wrap| match w {
            Wrap::Repeat => i.rem_euclid(n as i64),
            _ => i.clamp(0, n as i64 - 1),
        };
        let t = img.texel(
            wrap_i(x as i64, img.width, wrap.0),
            wrap_i(y as i64, img.height, wrap.1),
        );
        Vec4::new(
            srgb_to_linear(t[0]),
            srgb_to_linear(t[1]),
            srgb_to_linear(t[2]),
            t[3] as f32 / 255.0,
        )
    };
    let top = texel(x0, y0).lerp(texel(x0 + 1.0, y0), fx);
    let bottom = texel(x0, y0 + 1.0).lerp(texel(x0 + 1.0, y0 + 1.0), fx);
    top.lerp(bottom, fy)
}

/// Renders the model's current pose with `shading` into RGBA8 (clear: transparent black).
fn render(ctx: &GpuContext, m: &GpuModel, shading: Shading, textured: bool) -> Vec<u8> {
    let (lo, hi) = m.deformed_bounds(ctx).unwrap();
    let mut orbit = OrbitCamera::framing(lo, hi);
    orbit.yaw = 0.6;
    let target = OffscreenTarget::new(ctx, SIZE, SIZE).unwrap();
    let mut renderer = Renderer::new(ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let mut m_meshes = m.draw_meshes([0.8, 0.55, 0.35, 1.0]);
    if !textured {
        for d in &mut m_meshes {
            d.look = None;
            d.color = [0.8, 0.55, 0.35, 1.0];
        }
    }
    let mut scene = Scene::new(orbit.camera(1.0));
    scene.clear = Some([0.0; 4]);
    scene.shading = shading;
    scene.meshes = &m_meshes;
    target.render(ctx, &mut renderer, &scene, |_| {});
    target.read_rgba(ctx).unwrap()
}

struct Check {
    pixels: usize,
    rendered: Vec4,
    expected: Vec4,
    agree: f32,
}

/// Compares a render with the texture sampled at the pixels' texture coordinates.
fn check(uv_px: &[u8], colour_px: &[u8], img: &Image, wrap: (Wrap, Wrap), factor: Vec4) -> Check {
    let (mut sum_r, mut sum_e, mut n, mut agree) = (Vec4::ZERO, Vec4::ZERO, 0usize, 0usize);
    for (t, c) in uv_px.chunks_exact(4).zip(colour_px.chunks_exact(4)) {
        if t[3] != 255 || c[3] != 255 {
            continue;
        }
        let u = ((t[0] as u32) << 4 | (t[2] as u32) >> 4) as f32 / 4096.0;
        let v = ((t[1] as u32) << 4 | (t[2] as u32) & 15) as f32 / 4096.0;
        // The centre of the 1/4096 bin the shader quantised to.
        let uv = Vec2::new(u, v) + Vec2::splat(0.5 / 4096.0);
        let e = sample(img, uv, wrap) * factor;
        let r = Vec4::new(
            srgb_to_linear(c[0]),
            srgb_to_linear(c[1]),
            srgb_to_linear(c[2]),
            1.0,
        );
        if (r - e).truncate().abs().max_element() <= 0.1 {
            agree += 1;
        }
        sum_r += r;
        sum_e += e;
        n += 1;
    }
    let k = 1.0 / n.max(1) as f32;
    Check {
        pixels: n,
        rendered: sum_r * k,
        expected: sum_e * k,
        agree: agree as f32 * k,
    }
}

fn colours_match_texture(rel: &str, clip: Option<&str>, t: f32) {
    let path = shared().join(rel);
    let Some(ctx) = GpuContext::for_tests(rel) else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let mut m = GpuModel::load(&ctx, &deformers, &path).unwrap();
    let clip = m.clip_index(clip).unwrap();
    m.set_pose(&ctx, clip, t).unwrap();
    let g = sinew_gltf::load(&path).unwrap();
    // Every drawn part of these models uses one textured material.
    let part = &m.model.meshes[m.parts[0].mesh];
    let src = part.source.expect("glTF provenance");
    let mat = g.materials.material_of(src.mesh, src.primitive);
    let tex = mat
        .base_color_texture
        .expect("the model has a base colour texture");
    assert_eq!(tex.texcoord, 0, "{rel}: base colour reads TEXCOORD_0");
    let (img, sampler) = g
        .materials
        .resolve(&tex)
        .expect("the texture's image decoded");
    let uv = render(&ctx, &m, Shading::TexCoords, true);
    let unlit = render(&ctx, &m, Shading::Unlit, true);
    let flat = render(&ctx, &m, Shading::Unlit, false);
    let factor = Vec4::from_array(mat.base_color_factor);
    let wrap = (sampler.wrap_u, sampler.wrap_v);
    let ok = check(&uv, &unlit, img, wrap, factor);
    let before = check(&uv, &flat, img, wrap, factor);
    eprintln!(
        "{rel}: {} px ({}x{} texture): rendered mean {:.3?}, texture mean at the pixels' UVs {:.3?}, {:.1} % of pixels within 0.1; flat tan: mean {:.3?}, {:.1} % within 0.1",
        ok.pixels,
        img.width,
        img.height,
        ok.rendered.truncate().to_array(),
        ok.expected.truncate().to_array(),
        ok.agree * 100.0,
        before.rendered.truncate().to_array(),
        before.agree * 100.0
    );
    assert!(ok.pixels > 2000, "{rel}: the model covers {} px", ok.pixels);
    let d = (ok.rendered - ok.expected).truncate().abs().max_element();
    assert!(d <= 0.03, "{rel}: mean colour off by {d} (linear)");
    assert!(ok.agree >= 0.8, "{rel}: only {} of pixels agree", ok.agree);
    let d_flat = (before.rendered - before.expected)
        .truncate()
        .abs()
        .max_element();
    assert!(
        d_flat > 0.03 || before.agree < 0.8,
        "{rel}: the flat render must not pass the check (off by {d_flat})"
    );
}

#[test]
fn fox_colours_match_its_texture() {
    colours_match_texture("gltf/Fox/Fox.glb", Some("Walk"), 0.3);
}

#[test]
fn cesium_man_colours_match_its_jpeg_texture() {
    colours_match_texture("gltf/CesiumMan/CesiumMan.glb", None, 0.5);
}

#[test]
fn animated_cube_colours_match_its_external_png_texture() {
    colours_match_texture("gltf/AnimatedCube/AnimatedCube.gltf", None, 0.4);
}

/// Textures are decoded once per file and uploaded once per model, shared by its parts.
#[test]
fn textures_are_loaded_once_and_shared() {
    let path = shared().join("gltf/Fox/Fox.glb");
    let g = sinew_gltf::load(&path).unwrap();
    assert_eq!(g.materials.images.len(), 1);
    let img = g.materials.images[0].as_ref().expect("Fox's image decodes");
    assert!(img.width >= 64 && img.height >= 64);
    let copy = g.clone();
    let a = g.materials.images[0].as_ref().unwrap();
    let b = copy.materials.images[0].as_ref().unwrap();
    assert!(
        std::sync::Arc::ptr_eq(a, b),
        "clones share the decoded image"
    );
    let Some(ctx) = GpuContext::for_tests("texture sharing") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let m = GpuModel::load(&ctx, &deformers, Path::new(&path)).unwrap();
    let gm = m.materials.as_ref().expect("materials uploaded");
    assert_eq!(gm.texture_count(), 1, "one GPU texture for the Fox");
}

/// The committed material scenes are what `sinew gen-assets` writes.
#[test]
fn material_scenes_are_generated_by_gen_assets() {
    let dir = std::env::temp_dir().join(format!("sinew-gen-mat-{}", std::process::id()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["gen-assets", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in SCENES {
        let made = std::fs::read(dir.join(f)).unwrap();
        let committed = std::fs::read(assets().join(f))
            .unwrap_or_else(|e| panic!("assets/{f}: {e} (run `sinew gen-assets`)"));
        assert_eq!(
            made, committed,
            "assets/{f} is stale: run `sinew gen-assets`"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const SCENES: [&str; 3] = ["alpha_mask.gltf", "alpha_blend.gltf", "normal_map.gltf"];

fn assets() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// A front (+Z) camera at `distance`, `yaw` radians about +Y.
fn front(yaw: f32, distance: f32) -> sinew_gpu::Camera {
    OrbitCamera {
        target: glam::Vec3::ZERO,
        distance,
        yaw,
        pitch: 0.0,
        fov_y: 0.8,
    }
    .camera(1.0)
}

fn draw(
    ctx: &GpuContext,
    m: &GpuModel,
    cam: sinew_gpu::Camera,
    shading: Shading,
    textured: bool,
) -> Vec<u8> {
    let target = OffscreenTarget::new(ctx, SIZE, SIZE).unwrap();
    let mut renderer = Renderer::new(ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let mut meshes = m.draw_meshes([1.0; 4]);
    if !textured {
        for d in &mut meshes {
            d.look = None;
        }
    }
    let mut scene = Scene::new(cam);
    scene.clear = Some([0.0; 4]);
    scene.shading = shading;
    scene.meshes = &meshes;
    target.render(ctx, &mut renderer, &scene, |_| {});
    target.read_rgba(ctx).unwrap()
}

/// MASK: the 2×2 texture's cells with alpha below the cutoff (top-left 100/255, bottom-right
/// 0) are holes, the others (160/255, 255) are drawn.
#[test]
fn alpha_mask_cuts_holes_below_the_cutoff() {
    let Some(ctx) = GpuContext::for_tests("alpha mask") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let m = GpuModel::load(&ctx, &deformers, &assets().join("alpha_mask.gltf")).unwrap();
    let cam = front(0.0, 4.0);
    let masked = draw(&ctx, &m, cam, Shading::Unlit, true);
    let quad = draw(&ctx, &m, cam, Shading::Unlit, false);
    let covered = |px: &[u8], x: u32, y: u32| px[((y * SIZE + x) * 4 + 3) as usize] == 255;
    // The quad's screen rectangle, from the render without the material.
    let (mut x0, mut y0, mut x1, mut y1) = (SIZE, SIZE, 0, 0);
    for y in 0..SIZE {
        for x in 0..SIZE {
            if covered(&quad, x, y) {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
    }
    assert!(
        x1 > x0 + 40 && y1 > y0 + 40,
        "quad on screen: {x0}..{x1} x {y0}..{y1}"
    );
    let (mx, my) = ((x0 + x1) / 2, (y0 + y1) / 2);
    // Coverage of each cell, 2 px away from the cell borders.
    let cell = |xs: std::ops::Range<u32>, ys: std::ops::Range<u32>| {
        let (mut n, mut c) = (0, 0);
        for y in ys.start + 2..ys.end.saturating_sub(2) {
            for x in xs.start + 2..xs.end.saturating_sub(2) {
                n += 1;
                c += usize::from(covered(&masked, x, y));
            }
        }
        c as f32 / n.max(1) as f32
    };
    let tl = cell(x0..mx, y0..my);
    let tr = cell(mx..x1 + 1, y0..my);
    let bl = cell(x0..mx, my..y1 + 1);
    let br = cell(mx..x1 + 1, my..y1 + 1);
    eprintln!(
        "mask coverage: top-left {tl:.3}, top-right {tr:.3}, bottom-left {bl:.3}, bottom-right {br:.3}"
    );
    assert_eq!((tl, br), (0.0, 0.0), "cells below the cutoff are holes");
    assert_eq!((tr, bl), (1.0, 1.0), "cells above the cutoff are drawn");
}

fn linear(px: &[u8], x: u32, y: u32) -> glam::Vec3 {
    let at = ((y * SIZE + x) * 4) as usize;
    glam::Vec3::new(
        srgb_to_linear(px[at]),
        srgb_to_linear(px[at + 1]),
        srgb_to_linear(px[at + 2]),
    )
}

/// BLEND: two half-transparent quads composite back to front whichever side they are seen
/// from (the file lists the red one first; from the back the blue one is in front).
#[test]
fn blended_meshes_are_drawn_back_to_front() {
    let Some(ctx) = GpuContext::for_tests("alpha blend") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let m = GpuModel::load(&ctx, &deformers, &assets().join("alpha_blend.gltf")).unwrap();
    let red = glam::Vec3::X;
    let blue = glam::Vec3::Z;
    // Over a black background: front·a + (back·a + 0·(1 − a))·(1 − a), a = 0.5.
    for (yaw, near, far, what) in [
        (0.0, red, blue, "front"),
        (std::f32::consts::PI, blue, red, "back"),
    ] {
        let px = draw(&ctx, &m, front(yaw, 4.0), Shading::Unlit, true);
        let got = linear(&px, SIZE / 2, SIZE / 2);
        let want = near * 0.5 + far * 0.25;
        eprintln!("blend from the {what}: {got:.3} (expected {want:.3})");
        assert!(
            (got - want).abs().max_element() < 0.02,
            "from the {what}: {got} != {want} (the wrong order gives {})",
            far * 0.5 + near * 0.25
        );
    }
}

/// Normal maps change the shading as a Lambert reference says: a normal tilted towards +x
/// (away from the light, which comes from -x) darkens the quad, one tilted towards -x (its
/// tangents generated by MikkTSpace at load) brightens it.
#[test]
fn normal_maps_turn_the_shading() {
    let Some(ctx) = GpuContext::for_tests("normal map") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let m = GpuModel::load(&ctx, &deformers, &assets().join("normal_map.gltf")).unwrap();
    assert!(
        m.model.meshes[2].tangents.is_some(),
        "MikkTSpace gave the quad without TANGENT tangents"
    );
    assert!(
        m.model.meshes[1].tangents.is_none(),
        "no normal map, no tangents"
    );
    let cam = front(0.0, 9.0);
    let px = draw(&ctx, &m, cam, Shading::Lit, true);
    let scene = Scene::new(cam);
    let l = scene.light_dir.normalize().as_dvec3();
    let ambient = scene.ambient as f64;
    // Lambert with the shader's sky/ground ambient (normal.y = 0 here: factor 0.775); the
    // rough dielectric's highlight adds under 0.01.
    let lambert = |n: glam::DVec3| {
        let n = n.normalize();
        ambient * (0.55 + 0.45 * (n.y * 0.5 + 0.5)) + (1.0 - ambient) * n.dot(l).max(0.0)
    };
    let decode = |b: u8| b as f64 / 255.0 * 2.0 - 1.0;
    let tilt = |x: u8| glam::DVec3::new(decode(x), decode(128), decode(230));
    let cases = [
        (-2.2, lambert(tilt(204)), "tilted +x"),
        (0.0, lambert(glam::DVec3::Z), "flat"),
        (2.2, lambert(tilt(51)), "tilted -x"),
    ];
    let mut got = Vec::new();
    for (x, want, what) in cases {
        let (sx, sy) = cam
            .project(glam::Vec3::new(x, 0.0, 0.0), SIZE as f32, SIZE as f32)
            .unwrap();
        let c = linear(&px, sx as u32, sy as u32);
        let v = c.x as f64;
        eprintln!("{what}: {v:.3} (Lambert reference {want:.3})");
        assert!(
            (c.x - c.y).abs() < 0.01 && (c.x - c.z).abs() < 0.01,
            "white stays grey: {c}"
        );
        assert!((v - want).abs() < 0.03, "{what}: {v} vs {want}");
        got.push(v);
    }
    assert!(got[0] < got[1] - 0.15 && got[2] > got[1] + 0.04, "{got:?}");
}
