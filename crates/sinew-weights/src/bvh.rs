//! A bounding volume hierarchy over triangles for segment (visibility) queries. Built once by
//! median splits on the longest axis; queries allocate nothing (fixed-size stack).

use glam::DVec3;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first triangle in `order`; inner: index of the left child (right = left + 1).
    start: u32,
    /// Leaf: triangle count (> 0); inner: 0.
    count: u32,
}

/// Triangle BVH answering "does this segment cross the mesh".
pub struct TriangleBvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
    tris: Vec<[DVec3; 3]>,
    ids: Vec<[u32; 3]>,
}

const LEAF: usize = 4;
const STACK: usize = 64;

impl TriangleBvh {
    /// Builds the hierarchy (triangles must be validated).
    pub fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let tris: Vec<[DVec3; 3]> = triangles
            .iter()
            .map(|t| t.map(|v| positions[v as usize]))
            .collect();
        let centroids: Vec<DVec3> = tris.iter().map(|t| (t[0] + t[1] + t[2]) / 3.0).collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let mut nodes = vec![Node {
            lo: DVec3::ZERO,
            hi: DVec3::ZERO,
            start: 0,
            count: 0,
        }];
        // Iterative build: (node index, start, end, depth).
        let mut work = vec![(0usize, 0usize, order.len(), 0usize)];
        while let Some((ni, s, e, depth)) = work.pop() {
            let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            let (mut clo, mut chi) = (lo, hi);
            for &t in &order[s..e] {
                for p in tris[t as usize] {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
                clo = clo.min(centroids[t as usize]);
                chi = chi.max(centroids[t as usize]);
            }
            nodes[ni].lo = lo;
            nodes[ni].hi = hi;
            let ext = chi - clo;
            if e - s <= LEAF || depth >= STACK - 2 || ext.max_element() <= 0.0 {
                nodes[ni].start = s as u32;
                nodes[ni].count = (e - s) as u32;
                continue;
            }
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = (s + e) / 2;
            order[s..e].select_nth_unstable_by(mid - s, |&a, &b| {
                centroids[a as usize][axis]
                    .total_cmp(&centroids[b as usize][axis])
                    .then(a.cmp(&b))
            });
            let left = nodes.len();
            let blank = nodes[ni];
            nodes.push(blank);
            nodes.push(blank);
            nodes[ni].start = left as u32;
            nodes[ni].count = 0;
            work.push((left, s, mid, depth + 1));
            work.push((left + 1, mid, e, depth + 1));
        }
        Self {
            nodes,
            order,
            tris,
            ids: triangles.to_vec(),
        }
    }

    /// True if the open segment `(a, b)` (parameters in `(t_min, 1 − t_min)`) crosses a
    /// triangle that does not contain vertex `skip_vertex`.
    pub fn segment_blocked(&self, a: DVec3, b: DVec3, skip_vertex: u32, t_min: f64) -> bool {
        let dir = b - a;
        let inv = DVec3::new(1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z);
        let mut stack = [0u32; STACK];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let node = self.nodes[stack[sp] as usize];
            if !slab(a, inv, node.lo, node.hi) {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    if self.ids[t as usize].contains(&skip_vertex) {
                        continue;
                    }
                    if let Some(s) = hit(a, dir, &self.tris[t as usize])
                        && s > t_min
                        && s < 1.0 - t_min
                    {
                        return true;
                    }
                }
            } else if sp + 2 <= STACK {
                stack[sp] = node.start;
                stack[sp + 1] = node.start + 1;
                sp += 2;
            }
        }
        false
    }
}

fn slab(a: DVec3, inv: DVec3, lo: DVec3, hi: DVec3) -> bool {
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for k in 0..3 {
        let (ta, tb) = ((lo[k] - a[k]) * inv[k], (hi[k] - a[k]) * inv[k]);
        let (ta, tb) = if ta.is_nan() || tb.is_nan() {
            // Zero direction on this axis with `a` on a slab plane: inside iff within.
            if a[k] >= lo[k] && a[k] <= hi[k] {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                return false;
            }
        } else if ta <= tb {
            (ta, tb)
        } else {
            (tb, ta)
        };
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// Möller–Trumbore; returns the segment parameter of the hit.
fn hit(o: DVec3, d: DVec3, t: &[DVec3; 3]) -> Option<f64> {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-300 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - t[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(e2.dot(q) * inv)
}
