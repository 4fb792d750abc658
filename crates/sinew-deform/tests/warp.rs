//! MLS warp tests: interpolation, identity, reproduction of global maps, an f64 reference of the
//! paper's matrix form written here, parallel == serial, errors, and image resampling
//! (including the astronaut image from the shared test data).

use glam::{DMat2, DVec2, Vec2};
use image::{Rgba, RgbaImage};
use sinew_deform::warp::{ImageWarp, MlsMethod, MlsWarp, WarpError, warp_image};
use sinew_testdata::shared_dir;

const SIZE: f64 = 512.0;
const METHODS: [MlsMethod; 3] = [MlsMethod::Affine, MlsMethod::Similarity, MlsMethod::Rigid];

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn point(&mut self) -> Vec2 {
        Vec2::new(self.range(0.0, SIZE) as f32, self.range(0.0, SIZE) as f32)
    }
}

fn handles(rng: &mut Rng, n: usize) -> Vec<Vec2> {
    (0..n).map(|_| rng.point()).collect()
}

fn run(method: MlsMethod, alpha: f32, p: &[Vec2], q: &[Vec2], v: &[Vec2]) -> Vec<Vec2> {
    let warp = MlsWarp::new(method, alpha, p, v).expect("precompute");
    let mut out = vec![Vec2::ZERO; v.len()];
    warp.apply(q, &mut out).expect("apply");
    out
}

fn tol() -> f32 {
    (1e-5 * SIZE) as f32
}

#[test]
fn interpolates_handles() {
    let mut rng = Rng(1);
    for method in METHODS {
        for alpha in [0.5, 1.0, 2.0] {
            let p = handles(&mut rng, 7);
            let q: Vec<Vec2> = p.iter().map(|x| *x + rng.point() * 0.1).collect();
            let out = run(method, alpha, &p, &q, &p);
            assert_eq!(out, q, "{method:?} α={alpha}: f(p_i) must be q_i exactly");
            // Continuity towards the handle: a point 1e-3 px away lands within ~1e-2 px.
            let near: Vec<Vec2> = p.iter().map(|x| *x + Vec2::new(1e-3, -1e-3)).collect();
            let out = run(method, alpha, &p, &q, &near);
            for i in 0..p.len() {
                assert!(
                    (out[i] - q[i]).length() < 2e-2,
                    "{method:?} near handle {i}"
                );
            }
        }
    }
}

#[test]
fn identity_when_targets_equal_rest() {
    let mut rng = Rng(2);
    for method in METHODS {
        let p = handles(&mut rng, 5);
        let v: Vec<Vec2> = (0..2000).map(|_| rng.point()).collect();
        let out = run(method, 1.0, &p, &p, &v);
        for (o, x) in out.iter().zip(&v) {
            assert!((*o - *x).length() <= tol(), "{method:?}: {x} -> {o}");
        }
    }
}

/// Random global maps: `x ↦ M x + t` with M affine / similarity / rotation.
fn global_map(rng: &mut Rng, kind: MlsMethod) -> (DMat2, DVec2) {
    let t = DVec2::new(rng.range(-50.0, 50.0), rng.range(-50.0, 50.0));
    let angle = rng.range(-3.0, 3.0);
    let rot = DMat2::from_angle(angle);
    let m = match kind {
        MlsMethod::Affine => DMat2::from_cols_array(&[
            rng.range(0.5, 1.5),
            rng.range(-0.5, 0.5),
            rng.range(-0.5, 0.5),
            rng.range(0.5, 1.5),
        ]),
        MlsMethod::Similarity => rot * rng.range(0.5, 2.0),
        MlsMethod::Rigid => rot,
    };
    (m, t)
}

#[test]
fn reproduces_global_maps_of_its_class() {
    let mut rng = Rng(3);
    // (method, map class it must reproduce)
    let cases = [
        (MlsMethod::Affine, MlsMethod::Affine),
        (MlsMethod::Affine, MlsMethod::Similarity),
        (MlsMethod::Similarity, MlsMethod::Similarity),
        (MlsMethod::Similarity, MlsMethod::Rigid),
        (MlsMethod::Rigid, MlsMethod::Rigid),
    ];
    for (method, class) in cases {
        for _ in 0..10 {
            let (m, t) = global_map(&mut rng, class);
            let map = |x: Vec2| (m * x.as_dvec2() + t).as_vec2();
            let p = handles(&mut rng, 6);
            let q: Vec<Vec2> = p.iter().map(|x| map(*x)).collect();
            let v: Vec<Vec2> = (0..500).map(|_| rng.point()).collect();
            let out = run(method, 1.0, &p, &q, &v);
            for (o, x) in out.iter().zip(&v) {
                let err = (*o - map(*x)).length();
                assert!(
                    err <= tol(),
                    "{method:?} on a {class:?} map: error {err} at {x}"
                );
            }
        }
    }
}

/// The paper's matrix form, evaluated literally in f64 (row vectors; ⊥(x, y) = (−y, x)).
fn mls_reference(method: MlsMethod, alpha: f64, p: &[Vec2], q: &[Vec2], v: Vec2) -> DVec2 {
    let v = v.as_dvec2();
    let p: Vec<DVec2> = p.iter().map(|x| x.as_dvec2()).collect();
    let q: Vec<DVec2> = q.iter().map(|x| x.as_dvec2()).collect();
    let w: Vec<f64> = p
        .iter()
        .map(|pi| 1.0 / (*pi - v).length().powf(2.0 * alpha))
        .collect();
    let sw: f64 = w.iter().sum();
    let ps = p.iter().zip(&w).map(|(x, wi)| *x * *wi).sum::<DVec2>() / sw;
    let qs = q.iter().zip(&w).map(|(x, wi)| *x * *wi).sum::<DVec2>() / sw;
    let perp = |x: DVec2| DVec2::new(-x.y, x.x);
    // Row vector r times matrix M (M given by its columns): (r·col0, r·col1).
    let row_times = |r: DVec2, m: DMat2| DVec2::new(r.dot(m.x_axis), r.dot(m.y_axis));
    match method {
        MlsMethod::Affine => {
            // Σ p̂ᵀ w p̂ and Σ w p̂ᵀ q̂ (outer products of row vectors).
            let outer = |a: DVec2, b: DVec2| DMat2::from_cols(a * b.x, a * b.y);
            let mut m1 = DMat2::ZERO;
            let mut m2 = DMat2::ZERO;
            for i in 0..p.len() {
                m1 += outer(p[i] - ps, p[i] - ps) * w[i];
                m2 += outer(p[i] - ps, q[i] - qs) * w[i];
            }
            row_times(row_times(v - ps, m1.inverse()), m2) + qs
        }
        MlsMethod::Similarity | MlsMethod::Rigid => {
            let d = v - ps;
            let mut f = DVec2::ZERO;
            let mut mu = 0.0;
            for i in 0..p.len() {
                let ph = p[i] - ps;
                // [p̂; −p̂⊥] (rows) times [d; −d⊥]ᵀ (columns d and −d⊥).
                let left_rows = [ph, -perp(ph)];
                let right_cols = [d, -perp(d)];
                let a = DMat2::from_cols(
                    DVec2::new(
                        left_rows[0].dot(right_cols[0]),
                        left_rows[1].dot(right_cols[0]),
                    ),
                    DVec2::new(
                        left_rows[0].dot(right_cols[1]),
                        left_rows[1].dot(right_cols[1]),
                    ),
                ) * w[i];
                f += row_times(q[i] - qs, a);
                mu += w[i] * ph.length_squared();
            }
            if method == MlsMethod::Similarity {
                f / mu + qs
            } else {
                d.length() * f / f.length() + qs
            }
        }
    }
}

#[test]
fn equals_f64_reference_of_the_paper() {
    let mut rng = Rng(4);
    for method in METHODS {
        for alpha in [0.5f32, 1.0, 1.5, 2.0] {
            for n in [3, 4, 8, 16] {
                let p = handles(&mut rng, n);
                let q: Vec<Vec2> = p
                    .iter()
                    .map(|x| {
                        *x + Vec2::new(rng.range(-60.0, 60.0) as f32, rng.range(-60.0, 60.0) as f32)
                    })
                    .collect();
                let v: Vec<Vec2> = (0..300).map(|_| rng.point()).collect();
                let out = run(method, alpha, &p, &q, &v);
                for (o, x) in out.iter().zip(&v) {
                    let r = mls_reference(method, alpha as f64, &p, &q, *x);
                    let err = (o.as_dvec2() - r).length();
                    assert!(
                        err <= 1e-5 * SIZE,
                        "{method:?} α={alpha} n={n} at {x}: {o} vs {r} (err {err})"
                    );
                }
            }
        }
    }
}

#[test]
fn parallel_apply_is_bit_identical() {
    let mut rng = Rng(5);
    let p = handles(&mut rng, 16);
    let q: Vec<Vec2> = p.iter().map(|x| *x + rng.point() * 0.1).collect();
    let v: Vec<Vec2> = (0..5000).map(|_| rng.point()).collect();
    for method in METHODS {
        let warp = MlsWarp::new(method, 1.0, &p, &v).unwrap();
        let (mut a, mut b) = (vec![Vec2::ZERO; v.len()], vec![Vec2::ZERO; v.len()]);
        warp.apply(&q, &mut a).unwrap();
        warp.apply_par(&q, &mut b).unwrap();
        assert_eq!(a, b);
    }
}

#[test]
fn errors_are_named() {
    let p3 = [
        Vec2::new(1.0, 1.0),
        Vec2::new(5.0, 1.0),
        Vec2::new(2.0, 6.0),
    ];
    assert_eq!(
        MlsWarp::new(MlsMethod::Affine, 1.0, &p3[..2], &[]).unwrap_err(),
        WarpError::TooFewHandles {
            method: MlsMethod::Affine,
            got: 2,
            needed: 3
        }
    );
    assert_eq!(
        MlsWarp::new(MlsMethod::Rigid, 1.0, &p3[..1], &[]).unwrap_err(),
        WarpError::TooFewHandles {
            method: MlsMethod::Rigid,
            got: 1,
            needed: 2
        }
    );
    let dup = [p3[0], p3[1], p3[0]];
    assert!(matches!(
        MlsWarp::new(MlsMethod::Similarity, 1.0, &dup, &[]),
        Err(WarpError::CoincidentHandles { a: 0, b: 2, .. })
    ));
    let line = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(3.0, 3.0),
    ];
    assert_eq!(
        MlsWarp::new(MlsMethod::Affine, 1.0, &line, &[]).unwrap_err(),
        WarpError::CollinearHandles
    );
    assert!(MlsWarp::new(MlsMethod::Rigid, 1.0, &line, &[]).is_ok());
    for alpha in [0.0, -1.0, f32::NAN] {
        assert!(matches!(
            MlsWarp::new(MlsMethod::Rigid, alpha, &p3, &[]),
            Err(WarpError::BadAlpha { .. })
        ));
    }
    assert!(matches!(
        ImageWarp::new(10, 10, MlsMethod::Rigid, 1.0, 0, &p3),
        Err(WarpError::BadGrid { cells: 0, .. })
    ));
    assert!(matches!(
        ImageWarp::new(10, 10, MlsMethod::Rigid, 1.0, 11, &p3),
        Err(WarpError::BadGrid {
            cells: 11,
            max: 10,
            ..
        })
    ));
    let outside = [Vec2::new(1.0, 1.0), Vec2::new(12.0, 3.0)];
    assert_eq!(
        ImageWarp::new(10, 10, MlsMethod::Rigid, 1.0, 4, &outside).unwrap_err(),
        WarpError::HandleOutsideImage {
            which: "rest",
            index: 1,
            x: 12.0,
            y: 3.0,
            width: 10,
            height: 10
        }
    );
    let mut iw = ImageWarp::new(10, 10, MlsMethod::Rigid, 1.0, 4, &p3).unwrap();
    let src = RgbaImage::new(10, 10);
    let mut dst = RgbaImage::new(10, 10);
    let bad_target = [p3[0], p3[1], Vec2::new(-1.0, 2.0)];
    assert!(matches!(
        iw.warp(&bad_target, &src, &mut dst),
        Err(WarpError::HandleOutsideImage {
            which: "target",
            index: 2,
            ..
        })
    ));
    assert!(matches!(
        iw.warp(&p3[..2], &src, &mut dst),
        Err(WarpError::Length {
            what: "targets",
            expected: 3,
            got: 2
        })
    ));
    let mut small = RgbaImage::new(9, 10);
    assert!(matches!(
        iw.warp(&p3, &src, &mut small),
        Err(WarpError::ImageSize { .. })
    ));
}

/// A test image made here: a gradient with a checkerboard.
fn pattern(w: u32, h: u32) -> RgbaImage {
    RgbaImage::from_fn(w, h, |x, y| {
        let check = if (x / 8 + y / 8) % 2 == 0 { 60 } else { 0 };
        Rgba([(x * 255 / w) as u8, (y * 255 / h) as u8, 120 + check, 255])
    })
}

fn max_channel_diff(a: Rgba<u8>, b: Rgba<u8>) -> i32 {
    (0..4)
        .map(|c| (a[c] as i32 - b[c] as i32).abs())
        .max()
        .unwrap_or(0)
}

#[test]
fn identity_and_translation_image_warps() {
    let src = pattern(96, 80);
    let p = [
        Vec2::new(10.0, 10.0),
        Vec2::new(80.0, 15.0),
        Vec2::new(40.0, 70.0),
        Vec2::new(70.0, 60.0),
    ];
    for method in METHODS {
        let out = warp_image(&src, method, 1.0, 16, &p, &p).unwrap();
        for (x, y, px) in out.enumerate_pixels() {
            assert!(
                max_channel_diff(*px, *src.get_pixel(x, y)) <= 1,
                "{method:?} ({x},{y})"
            );
        }
        let shift = Vec2::new(5.0, 3.0);
        let q: Vec<Vec2> = p.iter().map(|x| *x + shift).collect();
        let out = warp_image(&src, method, 1.0, 16, &p, &q).unwrap();
        for y in 0..77 {
            for x in 0..91 {
                let a = *out.get_pixel(x + 5, y + 3);
                assert!(
                    max_channel_diff(a, *src.get_pixel(x, y)) <= 1,
                    "{method:?} ({x},{y})"
                );
            }
        }
        // Uncovered pixels (left of the shifted grid) are transparent.
        assert_eq!(out.get_pixel(2, 40)[3], 0);
    }
}

/// Eight handles on the astronaut photo and their targets (pixel centres).
pub fn astronaut_handles() -> (Vec<Vec2>, Vec<Vec2>) {
    let p = [
        (120.0, 100.0),
        (380.0, 90.0),
        (250.0, 200.0),
        (100.0, 400.0),
        (420.0, 410.0),
        (256.0, 330.0),
        (180.0, 260.0),
        (330.0, 250.0),
    ];
    let q = [
        (130.0, 110.0),
        (370.0, 80.0),
        (262.0, 190.0),
        (90.0, 410.0),
        (430.0, 400.0),
        (250.0, 345.0),
        (170.0, 268.0),
        (340.0, 240.0),
    ];
    let v = |a: &[(f32, f32)]| a.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
    (v(&p), v(&q))
}

#[test]
fn astronaut_pixels_at_targets_match_source_at_handles() {
    let path = shared_dir().join("images/astronaut.png");
    let src = image::open(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .to_rgba8();
    let (w, h) = src.dimensions();
    let (p, q) = astronaut_handles();
    for method in METHODS {
        let mut iw = ImageWarp::new(w, h, method, 1.0, 64, &p).unwrap();
        let mut dst = RgbaImage::new(w, h);
        iw.warp(&q, &src, &mut dst).unwrap();
        for i in 0..p.len() {
            // The grid's piecewise-linear inverse maps the target back next to the handle.
            let back = iw
                .source_of(q[i])
                .expect("target covered by the warped grid");
            assert!(
                (back - p[i]).length() < 0.5,
                "{method:?} handle {i}: {back} vs {}",
                p[i]
            );
            // Output pixel within the range of the source's 3x3 neighbourhood (bilinear
            // interpolation within half a pixel of the handle), with 2 levels of rounding slack.
            let out = *dst.get_pixel(q[i].x as u32, q[i].y as u32);
            for c in 0..4 {
                let nb: Vec<i32> = (-1..=1)
                    .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                    .map(|(dx, dy)| {
                        src.get_pixel((p[i].x as i32 + dx) as u32, (p[i].y as i32 + dy) as u32)[c]
                            as i32
                    })
                    .collect();
                let (lo, hi) = (*nb.iter().min().unwrap(), *nb.iter().max().unwrap());
                let v = out[c] as i32;
                assert!(
                    v >= lo - 2 && v <= hi + 2,
                    "{method:?} handle {i} channel {c}: {v} not in [{lo}, {hi}]"
                );
            }
        }
    }
}

mod raster_rule {
    //! The one rasteriser's coverage rule: two triangles sharing an edge cover every pixel of
    //! their union exactly once.

    use glam::{DVec2, Vec2};
    use proptest::prelude::*;
    use sinew_deform::raster::{Triangle, for_each_span};

    const W: usize = 16;
    const H: usize = 16;

    /// A point on a quarter-pixel lattice (so pixel centres often lie exactly on edges and
    /// vertices), partly outside the image so clipping is exercised.
    fn point() -> impl Strategy<Value = Vec2> {
        (-8i32..72, -8i32..72).prop_map(|(x, y)| Vec2::new(x as f32 * 0.25, y as f32 * 0.25))
    }

    fn orient(a: DVec2, b: DVec2, p: DVec2) -> f64 {
        (b - a).perp_dot(p - a)
    }

    fn in_closed(t: [DVec2; 3], p: DVec2) -> bool {
        let e = [
            orient(t[0], t[1], p),
            orient(t[1], t[2], p),
            orient(t[2], t[0], p),
        ];
        e.iter().all(|&x| x >= 0.0) || e.iter().all(|&x| x <= 0.0)
    }

    fn dist_to_segment(a: DVec2, b: DVec2, p: DVec2) -> f64 {
        let ab = b - a;
        let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        (a + ab * t - p).length()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Random quads `a c b d` split along `a b`: no pixel is covered twice, every pixel
        /// centre inside the union (off its outer boundary) is covered once, centres on the
        /// shared diagonal included, and none outside is covered.
        #[test]
        fn shared_edge_covers_the_union_exactly_once(
            a in point(), b in point(), c in point(), d in point(), flip in any::<bool>()
        ) {
            let (ad, bd) = (a.as_dvec2(), b.as_dvec2());
            // c left of a → b, d right of it (reflected through the edge's midpoint when on the
            // same side, which stays on the lattice): the triangles do not overlap and their
            // union is the quad a c b d.
            let (c, d) = if orient(ad, bd, c.as_dvec2()) < 0.0 { (d, c) } else { (c, d) };
            let d = if orient(ad, bd, d.as_dvec2()) > 0.0 { a + b - d } else { d };
            let (cd, dd) = (c.as_dvec2(), d.as_dvec2());
            prop_assume!(orient(ad, bd, cd) > 0.5 && orient(ad, bd, dd) < -0.5);
            let t1 = Triangle::new([a, b, c], [a, b, c]);
            // The second triangle listed from another vertex and winding (order must not
            // matter).
            let t2 = if flip {
                Triangle::new([d, b, a], [d, b, a])
            } else {
                Triangle::new([b, a, d], [b, a, d])
            };
            let mut count = vec![0u8; W * H];
            for_each_span(&[t1, t2], W, H, |y, xs, xe, _| {
                for x in xs..=xe {
                    count[y * W + x] += 1;
                }
            });
            let outer = [(ad, cd), (cd, bd), (bd, dd), (dd, ad)];
            for y in 0..H {
                for x in 0..W {
                    let p = DVec2::new(x as f64, y as f64);
                    let n = count[y * W + x];
                    prop_assert!(n <= 1, "pixel ({x}, {y}) covered {n} times");
                    let near_outer = outer.iter().any(|&(u, v)| dist_to_segment(u, v, p) < 1e-3);
                    if near_outer {
                        continue;
                    }
                    let inside = in_closed([ad, bd, cd], p) || in_closed([ad, bd, dd], p);
                    prop_assert_eq!(n, inside as u8, "pixel ({}, {}) inside = {}", x, y, inside);
                }
            }
        }
    }
}
