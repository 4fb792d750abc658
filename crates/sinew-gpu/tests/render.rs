//! Offscreen rendering: deformer outputs drawn straight from the batch; a twisted cylinder
//! renders differently under LBS and DQS (LBS pinches the middle), overlays and grids draw,
//! and a grid's image can be replaced.

mod common;

use common::*;
use glam::{Mat4, Vec3};
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{
    Camera, DeformBatch, Deformers, DrawMesh, GpuContext, GridVertex, LineVertex, OffscreenTarget,
    OrbitCamera, PointSprite, Renderer, Scene,
};

const BG: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn mask(rgba: &[u8]) -> Vec<bool> {
    rgba.chunks_exact(4)
        .map(|p| p[0] > 8 || p[1] > 8 || p[2] > 8)
        .collect()
}

#[test]
fn lbs_and_dqs_renders_of_a_twisted_cylinder_differ() {
    let Some(ctx) = GpuContext::for_tests("LBS vs DQS render") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let rig = cylinder(33, 24, 0.25, 2.0, 2);
    let m = rig.skinned_mesh(2);
    let mut batch = DeformBatch::new(&ctx, &deformers, &[m, m]).unwrap();
    let joints = vec![
        RefJoint::rigid([0.0, 0.0, 0.0, 1.0], [0.0; 3]),
        RefJoint::rigid(axis_angle([0.0, 1.0, 0.0], 2.8), [0.0; 3]),
    ];
    let pal = palette(&joints);
    for i in 0..2 {
        batch.set_palette(i, &pal).unwrap();
    }
    batch.set_method(0, SkinMethod::Lbs).unwrap();
    batch.set_method(1, SkinMethod::Dqs).unwrap();
    let indices = sinew_gpu::index_buffer(&ctx, &rig.indices);
    let (w, h) = (128u32, 128u32);
    let target = OffscreenTarget::new(&ctx, w, h).unwrap();
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let cam = OrbitCamera {
        target: Vec3::new(0.0, 1.0, 0.0),
        distance: 3.2,
        yaw: 0.0,
        pitch: 0.0,
        fov_y: 0.8,
    }
    .camera(1.0);
    let mut shots = Vec::new();
    batch.run(&ctx);
    for i in 0..2 {
        let mesh = DrawMesh {
            vertices: batch.output(),
            base_vertex: batch.instances()[i].vertices.start as i32,
            indices: &indices,
            index_count: rig.indices.len() as u32,
            model: Mat4::IDENTITY,
            color: [0.9, 0.9, 0.9, 1.0],
            look: None,
        };
        let meshes = [mesh];
        let mut scene = Scene::new(cam);
        scene.clear = Some(BG);
        scene.meshes = &meshes;
        target.render(&ctx, &mut renderer, &scene, |_| {});
        shots.push(mask(&target.read_rgba(&ctx).unwrap()));
    }
    let (lbs, dqs) = (&shots[0], &shots[1]);
    let lbs_n = lbs.iter().filter(|&&b| b).count();
    let dqs_n = dqs.iter().filter(|&&b| b).count();
    let differ = lbs.iter().zip(dqs).filter(|(a, b)| a != b).count();
    eprintln!("LBS covers {lbs_n} px, DQS {dqs_n} px, {differ} differ");
    assert!(lbs_n > 500 && dqs_n > 500, "both renders show the cylinder");
    assert!(
        differ > 100,
        "LBS and DQS renders must differ ({differ} pixels)"
    );
    // The middle row (y = 1 projects to the image centre): LBS is pinched, DQS keeps the width.
    let row = |m: &Vec<bool>| {
        m[(h / 2 * w) as usize..((h / 2 + 1) * w) as usize]
            .iter()
            .filter(|&&b| b)
            .count()
    };
    assert!(
        row(lbs) * 2 < row(dqs),
        "middle row: LBS {} px vs DQS {} px",
        row(lbs),
        row(dqs)
    );
}

#[test]
fn overlays_and_textured_grids_draw_where_asked() {
    let Some(ctx) = GpuContext::for_tests("overlay and grid render") else {
        return;
    };
    let (w, h) = (64u32, 64u32);
    let target = OffscreenTarget::new(&ctx, w, h).unwrap();
    let mut renderer = Renderer::new(&ctx, sinew_gpu::OFFSCREEN_FORMAT);
    // A 2×2 red/green/blue/white texture on a quad covering the left half, in pixel space.
    let tex = [
        255u8, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255,
    ];
    let verts = [
        GridVertex {
            position: [0.0, 0.0],
            uv: [0.0, 0.0],
        },
        GridVertex {
            position: [32.0, 0.0],
            uv: [1.0, 0.0],
        },
        GridVertex {
            position: [0.0, 64.0],
            uv: [0.0, 1.0],
        },
        GridVertex {
            position: [32.0, 64.0],
            uv: [1.0, 1.0],
        },
    ];
    let grid = renderer
        .create_grid(&ctx, &tex, 2, 2, &verts, &[0, 2, 1, 1, 2, 3])
        .unwrap();
    let grids = [&grid];
    let lines = [
        LineVertex {
            position: [40.0, 10.5, 0.0],
            color: [1.0, 1.0, 0.0, 1.0],
        },
        LineVertex {
            position: [60.0, 10.5, 0.0],
            color: [1.0, 1.0, 0.0, 1.0],
        },
    ];
    let points = [PointSprite {
        position: [50.0, 50.0, 0.0],
        size: 3.0,
        color: [0.0, 1.0, 1.0, 1.0],
    }];
    let mut scene = Scene::new(Camera::pixels(w as f32, h as f32));
    scene.clear = Some(BG);
    scene.grids = &grids;
    scene.lines = &lines;
    scene.points = &points;
    target.render(&ctx, &mut renderer, &scene, |_| {});
    let img = target.read_rgba(&ctx).unwrap();
    let px = |x: u32, y: u32| &img[((y * w + x) * 4) as usize..((y * w + x) * 4 + 4) as usize];
    assert!(
        px(4, 4)[0] > 200 && px(4, 4)[1] < 60,
        "top-left texel red: {:?}",
        px(4, 4)
    );
    assert!(
        px(28, 60)[0] > 200 && px(28, 60)[1] > 200 && px(28, 60)[2] > 200,
        "bottom-right texel white: {:?}",
        px(28, 60)
    );
    assert!(
        px(50, 10)[0] > 200 && px(50, 10)[1] > 200 && px(50, 10)[2] < 60,
        "line yellow: {:?}",
        px(50, 10)
    );
    assert!(
        px(50, 50)[1] > 200 && px(50, 50)[2] > 200 && px(50, 50)[0] < 60,
        "point cyan: {:?}",
        px(50, 50)
    );
    assert_eq!(&px(40, 40)[..3], &[0, 0, 0], "background stays clear");

    // Replacing the image: all four texels blue now; a wrong size is an error.
    assert_eq!(grid.image_size(), (2, 2));
    let blue = [0u8, 0, 255, 255].repeat(4);
    grid.update_image(&ctx, &blue).unwrap();
    target.render(&ctx, &mut renderer, &scene, |_| {});
    let img = target.read_rgba(&ctx).unwrap();
    let px = |x: u32, y: u32| &img[((y * w + x) * 4) as usize..((y * w + x) * 4 + 4) as usize];
    for (x, y) in [(4, 4), (28, 60)] {
        assert!(
            px(x, y)[2] > 200 && px(x, y)[0] < 60 && px(x, y)[1] < 60,
            "texel at ({x}, {y}) blue after update_image: {:?}",
            px(x, y)
        );
    }
    let err = grid.update_image(&ctx, &blue[..8]).unwrap_err().to_string();
    assert!(err.contains("2x2") && err.contains("16"), "{err}");
}
