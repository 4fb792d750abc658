//! Closed triangle meshes for tests, benchmarks and cages: a capped cylinder, a box and a UV
//! sphere. Plain position and triangle lists, outward-facing (counter-clockwise seen from
//! outside), no shared vertices beyond the grid's.

use glam::Vec3;

/// A closed cylinder along +Y from y = 0 to y = `length`, `rings` rings of `segments` vertices,
/// with a centre vertex capping each end. Outward-facing triangles.
pub fn closed_cylinder(
    radius: f32,
    length: f32,
    rings: usize,
    segments: usize,
    x_offset: f32,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for r in 0..rings {
        let y = length * r as f32 / (rings - 1) as f32;
        for s in 0..segments {
            let a = std::f32::consts::TAU * s as f32 / segments as f32;
            p.push(Vec3::new(x_offset + radius * a.cos(), y, radius * a.sin()));
        }
    }
    let mut t = Vec::new();
    for r in 0..rings - 1 {
        for s in 0..segments {
            let a = (r * segments + s) as u32;
            let b = (r * segments + (s + 1) % segments) as u32;
            let c = a + segments as u32;
            let d = b + segments as u32;
            t.push([a, c, b]);
            t.push([b, c, d]);
        }
    }
    let bottom = p.len() as u32;
    p.push(Vec3::new(x_offset, 0.0, 0.0));
    let top = p.len() as u32;
    p.push(Vec3::new(x_offset, length, 0.0));
    for s in 0..segments {
        let a = s as u32;
        let b = ((s + 1) % segments) as u32;
        t.push([bottom, a, b]);
        let off = ((rings - 1) * segments) as u32;
        t.push([top, off + b, off + a]);
    }
    (p, t)
}

/// Axis-aligned box cage from `lo` to `hi`, 8 vertices, 12 outward triangles.
pub fn box_cage(lo: Vec3, hi: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 1 { hi.x } else { lo.x },
                if i & 2 == 2 { hi.y } else { lo.y },
                if i & 4 == 4 { hi.z } else { lo.z },
            )
        })
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3], // z = lo
        [4, 5, 6],
        [5, 7, 6], // z = hi
        [0, 1, 4],
        [1, 5, 4], // y = lo
        [2, 6, 3],
        [3, 6, 7], // y = hi
        [0, 4, 2],
        [2, 4, 6], // x = lo
        [1, 3, 5],
        [3, 7, 5], // x = hi
    ];
    (v, t)
}

/// A closed UV sphere with `stacks × slices`, poles as single vertices.
pub fn uv_sphere(radius: f32, stacks: usize, slices: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = vec![Vec3::new(0.0, radius, 0.0)];
    for i in 1..stacks {
        let phi = std::f32::consts::PI * i as f32 / stacks as f32;
        for j in 0..slices {
            let th = std::f32::consts::TAU * j as f32 / slices as f32;
            p.push(Vec3::new(
                radius * phi.sin() * th.cos(),
                radius * phi.cos(),
                radius * phi.sin() * th.sin(),
            ));
        }
    }
    p.push(Vec3::new(0.0, -radius, 0.0));
    let south = (p.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * slices + j % slices) as u32;
    let mut t = Vec::new();
    for j in 0..slices {
        t.push([0, ring(1, j + 1), ring(1, j)]);
        t.push([south, ring(stacks - 1, j), ring(stacks - 1, j + 1)]);
    }
    for i in 1..stacks - 1 {
        for j in 0..slices {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            t.push([a, b, c]);
            t.push([b, d, c]);
        }
    }
    (p, t)
}
