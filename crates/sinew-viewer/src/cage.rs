//! The lattice cage the viewer shows and edits: control points (rest + displacement) around a
//! model, pushed into the `LatticeStage` of every mesh's deformer stack each frame.

use glam::Vec3;
use sinew_gpu::LineVertex;

/// A lattice cage around a model: control points (rest + displacement), flat index
/// `i + rx·(j + ry·k)`, edited by the viewer and copied into the lattice stage of every mesh (see
/// [`crate::model::GpuModel`]).
pub struct Cage {
    /// Control points per axis.
    pub res: [usize; 3],
    /// Box corner (min).
    pub lo: Vec3,
    /// Box corner (max).
    pub hi: Vec3,
    /// Rest control points.
    pub rest: Vec<Vec3>,
    /// Displacements (current − rest).
    pub disp: Vec<Vec3>,
}

impl Cage {
    /// A cage padded by 5% around `lo..hi`.
    pub fn around(lo: Vec3, hi: Vec3, res: [usize; 3]) -> Self {
        let pad = (hi - lo) * 0.05 + Vec3::splat(1e-3);
        let (lo, hi) = (lo - pad, hi + pad);
        let mut rest = Vec::new();
        for k in 0..res[2] {
            for j in 0..res[1] {
                for i in 0..res[0] {
                    let f = Vec3::new(
                        i as f32 / (res[0] - 1) as f32,
                        j as f32 / (res[1] - 1) as f32,
                        k as f32 / (res[2] - 1) as f32,
                    );
                    rest.push(lo + (hi - lo) * f);
                }
            }
        }
        let n = rest.len();
        Self {
            res,
            lo,
            hi,
            rest,
            disp: vec![Vec3::ZERO; n],
        }
    }

    /// Flat index of control point `(i, j, k)`.
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.res[0] * (j + self.res[1] * k)
    }

    /// Current control point `c`.
    pub fn point(&self, c: usize) -> Vec3 {
        self.rest[c] + self.disp[c]
    }

    /// Cage edges as a line list.
    pub fn lines(&self, color: [f32; 4], out: &mut Vec<LineVertex>) {
        for k in 0..self.res[2] {
            for j in 0..self.res[1] {
                for i in 0..self.res[0] {
                    let a = self.index(i, j, k);
                    for (di, dj, dk) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                        let (ni, nj, nk) = (i + di, j + dj, k + dk);
                        if ni < self.res[0] && nj < self.res[1] && nk < self.res[2] {
                            out.push(LineVertex {
                                position: self.point(a).to_array(),
                                color,
                            });
                            out.push(LineVertex {
                                position: self.point(self.index(ni, nj, nk)).to_array(),
                                color,
                            });
                        }
                    }
                }
            }
        }
    }
}
