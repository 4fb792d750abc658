//! The grid image warp: a regular grid over the image moved by an [`MlsWarp`], its triangles
//! set up for [`crate::raster`] and resampled by [`super::resample`].

use glam::Vec2;
use image::RgbaImage;
use rayon::prelude::*;

use super::mls::{check_finite, validate_handles};
use super::resample::rasterise;
use super::{MlsMethod, MlsWarp, WarpError};
use crate::raster::Triangle;

/// A regular grid over an image, warped by MLS and rasterised (see the module docs).
#[derive(Debug, Clone)]
pub struct ImageWarp {
    width: u32,
    height: u32,
    cells: usize,
    rest: Vec<Vec2>,
    deformed: Vec<Vec2>,
    mls: MlsWarp,
    tris: Vec<Triangle>,
}

/// Checks that every handle lies in the image domain.
fn check_inside(
    which: &'static str,
    pts: &[Vec2],
    width: u32,
    height: u32,
) -> Result<(), WarpError> {
    let max = Vec2::new((width - 1) as f32, (height - 1) as f32);
    for (index, p) in pts.iter().enumerate() {
        if !(p.cmpge(Vec2::ZERO).all() && p.cmple(max).all()) {
            return Err(WarpError::HandleOutsideImage {
                which,
                index,
                x: p.x,
                y: p.y,
                width,
                height,
            });
        }
    }
    Ok(())
}

impl ImageWarp {
    /// Builds the grid (`cells × cells` cells over the image) and precomputes its MLS warp.
    pub fn new(
        width: u32,
        height: u32,
        method: MlsMethod,
        alpha: f32,
        cells: usize,
        rest_handles: &[Vec2],
    ) -> Result<Self, WarpError> {
        if width < 2 || height < 2 {
            return Err(WarpError::ImageSize {
                width,
                height,
                expected_width: width.max(2),
                expected_height: height.max(2),
            });
        }
        let max = width.min(height) as usize;
        if cells == 0 || cells > max {
            return Err(WarpError::BadGrid {
                cells,
                width,
                height,
                max,
            });
        }
        validate_handles(method, alpha, rest_handles)?;
        check_inside("rest", rest_handles, width, height)?;
        let n = cells + 1;
        let mut rest = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                rest.push(Vec2::new(
                    (i as f64 / cells as f64 * width as f64 - 0.5) as f32,
                    (j as f64 / cells as f64 * height as f64 - 0.5) as f32,
                ));
            }
        }
        let mls = MlsWarp::new(method, alpha, rest_handles, &rest)?;
        Ok(Self {
            width,
            height,
            cells,
            deformed: rest.clone(),
            rest,
            mls,
            tris: vec![Triangle::default(); 2 * cells * cells],
        })
    }

    /// Image width this warp was built for.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height this warp was built for.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Cells per axis.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// The underlying point warp of the grid vertices.
    pub fn mls(&self) -> &MlsWarp {
        &self.mls
    }

    /// Rest grid vertices (row-major, `(cells + 1)²`).
    pub fn rest_grid(&self) -> &[Vec2] {
        &self.rest
    }

    /// Grid vertices after the last [`ImageWarp::deform_grid`].
    pub fn deformed_grid(&self) -> &[Vec2] {
        &self.deformed
    }

    /// Moves the grid to handle `targets` (which must lie in the image) and prepares the
    /// triangles for rasterisation.
    pub fn deform_grid(&mut self, targets: &[Vec2]) -> Result<(), WarpError> {
        check_finite("target", targets)?;
        check_inside("target", targets, self.width, self.height)?;
        self.mls.apply_par(targets, &mut self.deformed)?;
        self.setup_triangles();
        Ok(())
    }

    /// Prepares the triangles of the current deformed grid.
    fn setup_triangles(&mut self) {
        let n = self.cells + 1;
        let (rest, def) = (&self.rest, &self.deformed);
        self.tris
            .par_chunks_mut(2 * self.cells)
            .enumerate()
            .for_each(|(j, row)| {
                for i in 0..self.cells {
                    let a = j * n + i;
                    let (b, c, d) = (a + 1, a + n, a + n + 1);
                    row[2 * i] =
                        Triangle::new([def[a], def[b], def[d]], [rest[a], rest[b], rest[d]]);
                    row[2 * i + 1] =
                        Triangle::new([def[a], def[d], def[c]], [rest[a], rest[d], rest[c]]);
                }
            });
    }

    /// Source position of output point `(x, y)` through the deformed grid (the last triangle
    /// in grid order containing it, as the rasteriser does), or `None` if no triangle covers it.
    /// A brute-force query for tools and tests.
    pub fn source_of(&self, p: Vec2) -> Option<Vec2> {
        self.tris
            .iter()
            .rev()
            .find_map(|t| t.contains(p).then(|| t.rest_of(p)))
    }

    /// Warps `src` for handle `targets` into `dst` (both of this warp's size).
    pub fn warp(
        &mut self,
        targets: &[Vec2],
        src: &RgbaImage,
        dst: &mut RgbaImage,
    ) -> Result<(), WarpError> {
        for img in [src.dimensions(), dst.dimensions()] {
            if img != (self.width, self.height) {
                return Err(WarpError::ImageSize {
                    width: img.0,
                    height: img.1,
                    expected_width: self.width,
                    expected_height: self.height,
                });
            }
        }
        let _span = tracing::debug_span!("image_warp", w = self.width, h = self.height).entered();
        self.deform_grid(targets)?;
        rasterise(&self.tris, src, dst);
        Ok(())
    }
}

/// One-shot convenience: warps `src` with an MLS warp of `method` on a `cells × cells` grid.
pub fn warp_image(
    src: &RgbaImage,
    method: MlsMethod,
    alpha: f32,
    cells: usize,
    rest_handles: &[Vec2],
    targets: &[Vec2],
) -> Result<RgbaImage, WarpError> {
    let (w, h) = src.dimensions();
    let mut warp = ImageWarp::new(w, h, method, alpha, cells, rest_handles)?;
    let mut dst = RgbaImage::new(w, h);
    warp.warp(targets, src, &mut dst)?;
    Ok(dst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_edges_cover_each_pixel_once() {
        // Identity 4x4-cell grid on a 9x9 image: every pixel covered by exactly one triangle.
        let rest = [
            Vec2::new(1.0, 1.0),
            Vec2::new(7.0, 2.0),
            Vec2::new(3.0, 7.0),
        ];
        let mut iw = ImageWarp::new(9, 9, MlsMethod::Affine, 1.0, 4, &rest).unwrap();
        iw.deformed = iw.rest.clone();
        iw.setup_triangles();
        let mut count = vec![0u32; 81];
        crate::raster::for_each_span(&iw.tris, 9, 9, |y, xs, xe, _| {
            for x in xs..=xe {
                count[y * 9 + x] += 1;
            }
        });
        for y in 0..9 {
            for x in 0..9 {
                assert_eq!(count[y * 9 + x], 1, "pixel ({x}, {y})");
            }
        }
    }
}
