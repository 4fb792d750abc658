//! Demo section: a lattice-bent figure (OBJ) and an MLS-warped test image (PNG).
//!
//! The figure is a procedural capsule-bodied "totem" (body, head, arms) built here so the
//! section never depends on other assets; a 4×4×4 B-spline lattice bends and squashes it, a
//! 4×4×4 Bernstein lattice gives the same pose with global support for comparison. The image is
//! a generated checkerboard with a gradient and circles, warped by rigid, similarity and affine
//! MLS with the same handles.

use anyhow::Context;
use glam::{Vec2, Vec3};
use image::{Rgba, RgbaImage};
use sinew_deform::lattice::{
    Lattice, LatticeBasis, LatticeBinding, LatticeInput, LatticeOutput, deform_par,
};
use sinew_deform::warp::{ImageWarp, MlsMethod};
use std::fmt::Write as _;
use std::path::Path;

/// Triangle mesh streams.
pub(crate) struct Mesh {
    /// Vertex positions.
    pub(crate) positions: Vec<Vec3>,
    /// Vertex normals.
    pub(crate) normals: Vec<Vec3>,
    /// Triangle list.
    pub(crate) indices: Vec<u32>,
}

impl Mesh {
    /// Appends a capsule along Y (centre, radius, half length of the cylinder part).
    fn add_capsule(&mut self, centre: Vec3, radius: f32, half: f32, rings: usize, segs: usize) {
        let base = self.positions.len() as u32;
        // Latitude rows: hemisphere, cylinder, hemisphere.
        let mut rows = Vec::new();
        for r in 0..=rings {
            let a = std::f32::consts::FRAC_PI_2 * r as f32 / rings as f32;
            rows.push((-half - radius * a.cos(), radius * a.sin(), -a.cos()));
        }
        for r in 0..=rings {
            let a = std::f32::consts::FRAC_PI_2 * r as f32 / rings as f32;
            rows.push((half + radius * a.sin(), radius * a.cos(), a.sin()));
        }
        for &(y, ring_r, ny) in &rows {
            let nr = (1.0 - ny * ny).max(0.0).sqrt();
            for s in 0..=segs {
                let t = std::f32::consts::TAU * s as f32 / segs as f32;
                let (sn, cs) = t.sin_cos();
                self.positions
                    .push(centre + Vec3::new(ring_r * cs, y, ring_r * sn));
                self.normals
                    .push(Vec3::new(nr * cs, ny, nr * sn).normalize());
            }
        }
        let stride = segs as u32 + 1;
        for r in 0..rows.len() as u32 - 1 {
            for s in 0..segs as u32 {
                let a = base + r * stride + s;
                let (b, c, d) = (a + 1, a + stride, a + stride + 1);
                self.indices.extend([a, c, b, b, c, d]);
            }
        }
    }
}

/// The procedural figure: body, head and two arms, about 2 m tall.
pub(crate) fn figure() -> Mesh {
    let mut m = Mesh {
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::new(),
    };
    m.add_capsule(Vec3::new(0.0, 0.9, 0.0), 0.28, 0.5, 12, 32);
    m.add_capsule(Vec3::new(0.0, 1.75, 0.0), 0.2, 0.02, 12, 32);
    m.add_capsule(Vec3::new(-0.42, 1.05, 0.0), 0.08, 0.3, 8, 16);
    m.add_capsule(Vec3::new(0.42, 1.05, 0.0), 0.08, 0.3, 8, 16);
    m
}

fn write_obj(
    path: &Path,
    positions: &[Vec3],
    normals: &[Vec3],
    indices: &[u32],
) -> anyhow::Result<()> {
    let mut s = String::with_capacity(positions.len() * 64);
    s.push_str("# sinew demo: lattice-deformed figure\n");
    for p in positions {
        let _ = writeln!(s, "v {:.6} {:.6} {:.6}", p.x, p.y, p.z);
    }
    for n in normals {
        let _ = writeln!(s, "vn {:.6} {:.6} {:.6}", n.x, n.y, n.z);
    }
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (t[0] + 1, t[1] + 1, t[2] + 1);
        let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

/// Bends the lattice's columns sideways with height (an S-curve) and squashes the top.
pub(crate) fn pose_lattice(lattice: &mut Lattice) -> anyhow::Result<()> {
    let [l, m, n] = lattice.resolution();
    for k in 0..n {
        for j in 0..m {
            for i in 0..l {
                let h = j as f32 / (m - 1) as f32;
                let bend = 0.35 * (std::f32::consts::PI * h).sin() * h;
                let squash = -0.15 * h * h;
                let bulge = 1.0 + 0.25 * h;
                let rest = lattice.rest_point(i, j, k)?;
                let d = Vec3::new(
                    bend + rest.x * (bulge - 1.0),
                    squash,
                    rest.z * (bulge - 1.0),
                );
                lattice.set_displacement(i, j, k, d)?;
            }
        }
    }
    Ok(())
}

/// Rest handles of the demo's image warp (512×512 image).
pub(crate) const WARP_REST: [Vec2; 7] = [
    Vec2::new(150.0, 150.0),
    Vec2::new(360.0, 180.0),
    Vec2::new(256.0, 360.0),
    Vec2::new(60.0, 60.0),
    Vec2::new(450.0, 60.0),
    Vec2::new(60.0, 450.0),
    Vec2::new(450.0, 450.0),
];

/// Targets of [`WARP_REST`]: three inner handles move, the corners stay.
pub(crate) const WARP_TARGETS: [Vec2; 7] = [
    Vec2::new(190.0, 130.0),
    Vec2::new(330.0, 220.0),
    Vec2::new(230.0, 400.0),
    Vec2::new(60.0, 60.0),
    Vec2::new(450.0, 60.0),
    Vec2::new(60.0, 450.0),
    Vec2::new(450.0, 450.0),
];

/// The generated test image: gradient, checkerboard and circles.
pub fn test_image(w: u32, h: u32) -> RgbaImage {
    let circles = [(0.3, 0.3, 0.12), (0.7, 0.35, 0.09), (0.5, 0.7, 0.16)];
    RgbaImage::from_fn(w, h, |x, y| {
        let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
        let check = ((x / 32 + y / 32) % 2) as f32;
        let mut c = [
            60.0 + 150.0 * u + 30.0 * check,
            40.0 + 150.0 * v + 30.0 * check,
            200.0 - 120.0 * u + 30.0 * check,
        ];
        for (i, &(cx, cy, r)) in circles.iter().enumerate() {
            let d = ((u - cx).powi(2) + (v - cy).powi(2)).sqrt();
            if (d - r).abs() < 0.01 {
                c = [20.0, 20.0, 20.0];
            } else if d < r {
                c[i] = 255.0;
            }
        }
        Rgba([c[0] as u8, c[1] as u8, c[2] as u8, 255])
    })
}

/// Runs this demo section, writing under `out`.
pub fn run(out: &Path) -> anyhow::Result<()> {
    let _span = tracing::info_span!("demo_lattice_warp").entered();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;

    // Lattice-bent figure.
    let mesh = figure();
    write_obj(
        &out.join("lattice_rest.obj"),
        &mesh.positions,
        &mesh.normals,
        &mesh.indices,
    )?;
    let n = mesh.positions.len();
    let mut summary = Vec::new();
    for (basis, name) in [
        (LatticeBasis::BSpline, "bspline"),
        (LatticeBasis::Bernstein, "bernstein"),
    ] {
        let mut lattice = Lattice::from_bounds(
            Vec3::new(-0.6, -0.05, -0.35),
            Vec3::new(0.6, 2.0, 0.35),
            [4, 4, 4],
            basis,
        )?;
        pose_lattice(&mut lattice)?;
        let binding = LatticeBinding::bind_par(&lattice, &mesh.positions)?;
        let (mut p, mut nrm) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        deform_par(
            &lattice,
            &binding,
            &LatticeInput {
                positions: &mesh.positions,
                normals: Some(&mesh.normals),
                tangents: None,
            },
            &mut LatticeOutput {
                positions: &mut p,
                normals: Some(&mut nrm),
                tangents: None,
            },
        )?;
        let path = out.join(format!("lattice_{name}.obj"));
        write_obj(&path, &p, &nrm, &mesh.indices)?;
        let max_move = p
            .iter()
            .zip(&mesh.positions)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        summary.push(format!(
            "  {name}: {n} vertices, max displacement {max_move:.3} m -> {}",
            path.display()
        ));
    }

    // MLS-warped image.
    let (w, h) = (512, 512);
    let src = test_image(w, h);
    let src_path = out.join("warp_source.png");
    src.save(&src_path)
        .with_context(|| format!("cannot write {}", src_path.display()))?;
    let (rest, targets) = (WARP_REST, WARP_TARGETS);
    for (method, name) in [
        (MlsMethod::Rigid, "rigid"),
        (MlsMethod::Similarity, "similarity"),
        (MlsMethod::Affine, "affine"),
    ] {
        let mut warp = ImageWarp::new(w, h, method, 1.0, 64, &rest)?;
        let mut dst = RgbaImage::new(w, h);
        warp.warp(&targets, &src, &mut dst)?;
        let path = out.join(format!("warp_{name}.png"));
        dst.save(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        summary.push(format!(
            "  MLS {name}: 7 handles, 64x64 grid -> {}",
            path.display()
        ));
    }
    println!("lattice + warp demo:");
    for line in summary {
        println!("{line}");
    }
    Ok(())
}
