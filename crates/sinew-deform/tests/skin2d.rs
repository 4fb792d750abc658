//! 2D skinning (LBS and dual complex numbers) against f64 references, and the mesh image warp.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use glam::{Affine2, Mat2, Vec2};
use sinew_deform::skin2d::{
    DualComplex, Skin2dBinding, Skin2dError, Skin2dMethod, polar2, skin2d, warp_image_mesh,
};

fn rot_about(c: Vec2, theta: f32) -> Affine2 {
    Affine2::from_translation(c) * Affine2::from_angle(theta) * Affine2::from_translation(-c)
}

#[test]
fn dual_complex_round_trip() {
    let dc = DualComplex::from_angle_translation(0.7, Vec2::new(1.5, -2.0));
    let (a, t) = dc.to_angle_translation();
    assert!((a - 0.7).abs() < 1e-6 && (t - Vec2::new(1.5, -2.0)).length() < 1e-6);
    let p = Vec2::new(0.3, 0.9);
    let e = Affine2::from_angle_translation(0.7, Vec2::new(1.5, -2.0)).transform_point2(p);
    assert!((dc.transform_point(p) - e).length() < 1e-6);
    let (th, s) = polar2(Mat2::from_angle(0.4) * Mat2::from_diagonal(Vec2::new(2.0, 0.5)));
    assert!((th - 0.4).abs() < 1e-6);
    assert!(
        (s.x_axis - Vec2::new(2.0, 0.0)).length() < 1e-5
            && (s.y_axis - Vec2::new(0.0, 0.5)).length() < 1e-5
    );
}

#[test]
fn single_handle_reproduces_its_transform() {
    let rest: Vec<Vec2> = (0..10)
        .map(|i| Vec2::new(i as f32 * 0.3, (i as f32).sin()))
        .collect();
    let b = Skin2dBinding::new(2, [1, 0].repeat(10), [1.0, 0.0].repeat(10), 2).unwrap();
    let a = Affine2::from_angle_translation(1.1, Vec2::new(3.0, 1.0));
    for m in [Skin2dMethod::Lbs, Skin2dMethod::Dcs] {
        let mut out = vec![Vec2::ZERO; 10];
        skin2d(m, &b, &[Affine2::IDENTITY, a], &rest, &mut out).unwrap();
        for (o, r) in out.iter().zip(&rest) {
            assert!((*o - a.transform_point2(*r)).length() < 1e-5, "{m:?}");
        }
    }
}

#[test]
fn dcs_blends_rotations_about_a_common_centre() {
    // Two handles rotating about the same centre c by 0 and 170°: DCS rotates about c by the
    // angle of the normalised blend of half-angle complex numbers (f64 reference); LBS shrinks.
    let c = Vec2::new(1.0, 2.0);
    let (t0, t1) = (0.0f64, 170f64.to_radians());
    let xf = [rot_about(c, t0 as f32), rot_about(c, t1 as f32)];
    let rest = vec![Vec2::new(2.0, 2.0); 5];
    let ws = [0.0f64, 0.25, 0.5, 0.75, 1.0];
    let mut hw = Vec::new();
    for w in ws {
        hw.extend([(1.0 - w) as f32, w as f32]);
    }
    let b = Skin2dBinding::new(2, [0, 1].repeat(5), hw, 2).unwrap();
    let mut dcs = vec![Vec2::ZERO; 5];
    let mut lbs = vec![Vec2::ZERO; 5];
    skin2d(Skin2dMethod::Dcs, &b, &xf, &rest, &mut dcs).unwrap();
    skin2d(Skin2dMethod::Lbs, &b, &xf, &rest, &mut lbs).unwrap();
    for (k, w) in ws.iter().enumerate() {
        let re = (1.0 - w) * (t0 / 2.0).cos() + w * (t1 / 2.0).cos();
        let im = (1.0 - w) * (t0 / 2.0).sin() + w * (t1 / 2.0).sin();
        let ang = 2.0 * im.atan2(re);
        let e = (c.as_dvec2() + glam::DVec2::new(ang.cos(), ang.sin())).as_vec2();
        assert!((dcs[k] - e).length() < 1e-5, "w = {w}: {} vs {e}", dcs[k]);
        assert!(
            ((dcs[k] - c).length() - 1.0).abs() < 1e-5,
            "DCS keeps the radius"
        );
    }
    assert!(
        (lbs[2] - c).length() < 0.2,
        "LBS collapses towards the centre at 170°"
    );
}

#[test]
fn binding_validation() {
    assert_eq!(
        Skin2dBinding::new(0, vec![], vec![], 1).unwrap_err(),
        Skin2dError::ZeroInfluences
    );
    assert!(matches!(
        Skin2dBinding::new(1, vec![3], vec![1.0], 2),
        Err(Skin2dError::HandleOutOfRange {
            vertex: 0,
            handle: 3,
            ..
        })
    ));
    assert!(matches!(
        Skin2dBinding::new(1, vec![0], vec![-1.0], 2),
        Err(Skin2dError::BadWeight { .. })
    ));
    let b = Skin2dBinding::new(2, vec![0, 1], vec![2.0, 2.0], 2).unwrap();
    let mut out = [Vec2::ZERO];
    skin2d(
        Skin2dMethod::Lbs,
        &b,
        &[Affine2::IDENTITY, Affine2::from_translation(Vec2::X)],
        &[Vec2::ZERO],
        &mut out,
    )
    .unwrap();
    assert!(
        (out[0] - Vec2::new(0.5, 0.0)).length() < 1e-6,
        "renormalised"
    );
    assert!(
        skin2d(
            Skin2dMethod::Lbs,
            &b,
            &[Affine2::IDENTITY],
            &[Vec2::ZERO],
            &mut out
        )
        .is_err()
    );
}

#[test]
fn image_warp_identity_and_shift() {
    let (w, h) = (8usize, 6usize);
    let src: Vec<u8> = (0..w * h * 4).map(|i| (i * 7 % 251) as u8).collect();
    let rest = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(w as f32, 0.0),
        Vec2::new(w as f32, h as f32),
        Vec2::new(0.0, h as f32),
    ];
    let tris = [[0u32, 1, 2], [0, 2, 3]];
    let mut dst = vec![0u8; w * h * 4];
    warp_image_mesh(&src, w, h, &rest, &rest, &tris, &mut dst, w, h).unwrap();
    assert_eq!(dst, src, "identity warp reproduces the image");
    // Shift right by 2 pixels: dst(x + 2, y) = src(x, y).
    let shifted: Vec<Vec2> = rest.iter().map(|p| *p + Vec2::new(2.0, 0.0)).collect();
    let mut dst = vec![0u8; w * h * 4];
    warp_image_mesh(&src, w, h, &rest, &shifted, &tris, &mut dst, w, h).unwrap();
    for y in 0..h {
        for x in 0..w - 2 {
            assert_eq!(
                &dst[(y * w + x + 2) * 4..(y * w + x + 3) * 4],
                &src[(y * w + x) * 4..(y * w + x + 1) * 4]
            );
        }
        assert_eq!(
            &dst[(y * w) * 4..(y * w + 2) * 4],
            &[0u8; 8],
            "uncovered pixels untouched"
        );
    }
    assert!(matches!(
        warp_image_mesh(&src, w, h, &rest, &rest, &[[0, 1, 9]], &mut dst, w, h),
        Err(Skin2dError::TriangleOutOfRange {
            triangle: 0,
            vertex: 9,
            ..
        })
    ));
}

#[test]
fn image_warp_writes_shared_edge_pixels_once() {
    // An 8x8 output split along its diagonal; the upper-right triangle samples the red half of
    // a 16x8 source, the lower-left one (rest moved 8 pixels right) the blue half. Centres on
    // the diagonal lie on both triangles: the half-open rule gives them to the triangle that
    // has the edge on its left (the upper-right one), whatever the drawing order.
    let (sw, sh, w) = (16usize, 8usize, 8usize);
    let mut src = vec![0u8; sw * sh * 4];
    for (i, px) in src.chunks_exact_mut(4).enumerate() {
        px.copy_from_slice(if i % sw < 8 {
            &[255, 0, 0, 255]
        } else {
            &[0, 0, 255, 255]
        });
    }
    let s = w as f32;
    let deformed = [
        Vec2::ZERO,
        Vec2::new(s, 0.0),
        Vec2::new(s, s),
        Vec2::ZERO,
        Vec2::new(s, s),
        Vec2::new(0.0, s),
    ];
    let shift = Vec2::new(8.0, 0.0);
    let rest = [
        deformed[0],
        deformed[1],
        deformed[2],
        deformed[3] + shift,
        deformed[4] + shift,
        deformed[5] + shift,
    ];
    for tris in [[[0u32, 1, 2], [3, 4, 5]], [[3, 4, 5], [0, 1, 2]]] {
        let mut dst = vec![0u8; w * w * 4];
        warp_image_mesh(&src, sw, sh, &rest, &deformed, &tris, &mut dst, w, w).unwrap();
        for y in 0..w {
            for x in 0..w {
                let px = &dst[(y * w + x) * 4..][..4];
                let expect: &[u8] = if x >= y {
                    &[255, 0, 0, 255]
                } else {
                    &[0, 0, 255, 255]
                };
                assert_eq!(px, expect, "pixel ({x}, {y}), triangles {tris:?}");
            }
        }
    }
}

#[test]
fn binding_repairs_by_the_skin_rule() {
    // All-zero row: bound to handle 0 (not its first slot's handle 1), as 3D skin bindings.
    let b = Skin2dBinding::new(2, vec![1, 1], vec![0.0, 0.0], 2).unwrap();
    let mut out = [Vec2::ZERO];
    let xf = [
        Affine2::from_translation(Vec2::X),
        Affine2::from_translation(Vec2::Y),
    ];
    skin2d(Skin2dMethod::Lbs, &b, &xf, &[Vec2::ZERO], &mut out).unwrap();
    assert_eq!(out[0], Vec2::X);
    // Weights summing to 0.99998 are rescaled, so the translation blend sums to 1.
    let b = Skin2dBinding::new(2, vec![0, 1], vec![0.29999, 0.69999], 2).unwrap();
    skin2d(Skin2dMethod::Lbs, &b, &xf, &[Vec2::ZERO], &mut out).unwrap();
    assert!((out[0].x + out[0].y - 1.0).abs() < 1e-6, "{}", out[0]);
}
