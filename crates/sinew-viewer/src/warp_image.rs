//! A 2D image warped by moving-least-squares handles (`sinew_deform::warp::ImageWarp`): the
//! grid is moved by MLS on the CPU and the GPU draws the image on the deformed grid
//! (`sinew_gpu::TexturedGrid`, pixel space); in CPU mode sinew-deform's rasteriser warps the
//! pixels and the GPU only shows the result on the rest grid. The handles are point sprites
//! that the viewer lets the mouse drag.

use std::path::Path;

use anyhow::Context as _;
use glam::Vec2;
use image::RgbaImage;
use sinew_deform::warp::{ImageWarp, MlsMethod};
use sinew_gpu::{GpuContext, GridVertex, LineVertex, PointSprite, Renderer, TexturedGrid};

/// Grid cells per axis of the warp.
pub const CELLS: usize = 32;

/// Space kept free at the top and bottom of the window, in pixels.
const MARGIN: f32 = 28.0;

/// An image, its MLS warp, the handle targets being edited and the GPU grid that draws it.
pub struct WarpImage {
    /// Name shown in the status line (the file name).
    pub name: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The source pixels.
    pub src: RgbaImage,
    /// The CPU-warped pixels (CPU mode).
    dst: RgbaImage,
    /// Warp the pixels on the CPU instead of drawing the deformed grid.
    cpu: bool,
    /// The grid's texture holds `dst` rather than `src`.
    texture_warped: bool,
    /// Rest handles, in image pixels.
    pub rest: Vec<Vec2>,
    /// Current handle targets, in image pixels (inside the image).
    pub targets: Vec<Vec2>,
    warp: ImageWarp,
    indices: Vec<u32>,
    vertices: Vec<GridVertex>,
    grid: TexturedGrid,
    dirty: bool,
    last_size: (u32, u32),
    /// Window pixels at the left covered by the viewer's panel (the image fits right of them).
    inset: f32,
}

/// Triangle indices of a `cells × cells` grid of `(cells + 1)²` row-major vertices.
pub fn grid_indices(cells: usize) -> Vec<u32> {
    let n = cells as u32 + 1;
    let mut out = Vec::with_capacity(cells * cells * 6);
    for j in 0..cells as u32 {
        for i in 0..cells as u32 {
            let a = j * n + i;
            out.extend([a, a + 1, a + n + 1, a, a + n + 1, a + n]);
        }
    }
    out
}

/// The default handles: a 3×3 grid at 15 %, 50 % and 85 % of the image.
pub fn default_handles(width: u32, height: u32) -> Vec<Vec2> {
    let mut h = Vec::with_capacity(9);
    for fy in [0.15, 0.5, 0.85] {
        for fx in [0.15, 0.5, 0.85] {
            h.push(Vec2::new(
                (fx * (width - 1) as f32).round(),
                (fy * (height - 1) as f32).round(),
            ));
        }
    }
    h
}

impl WarpImage {
    /// Loads a PNG and builds its warp (rigid MLS over [`default_handles`]).
    ///
    /// # Errors
    /// A file that cannot be read or decoded (naming it), or an image too small to warp.
    pub fn load(ctx: &GpuContext, renderer: &Renderer, path: &Path) -> anyhow::Result<Self> {
        let img = image::open(path)
            .with_context(|| format!("cannot open image {}", path.display()))?
            .to_rgba8();
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let (w, h) = img.dimensions();
        Self::new(ctx, renderer, name, w, h, img.into_raw())
            .with_context(|| format!("image {}", path.display()))
    }

    /// Builds the warp and the GPU grid of an RGBA8 image.
    ///
    /// # Errors
    /// An image smaller than the grid (naming it) or GPU input errors.
    pub fn new(
        ctx: &GpuContext,
        renderer: &Renderer,
        name: String,
        width: u32,
        height: u32,
        rgba: Vec<u8>,
    ) -> anyhow::Result<Self> {
        let _span = tracing::info_span!("warp_image", image = %name, width, height).entered();
        let cells = CELLS.min(width.min(height) as usize);
        let rest = default_handles(width, height);
        let warp = ImageWarp::new(width, height, MlsMethod::Rigid, 1.0, cells, &rest)
            .with_context(|| format!("image {name}: building the warp"))?;
        let indices = grid_indices(cells);
        let vertices = vec![GridVertex::default(); warp.rest_grid().len()];
        let grid = renderer
            .create_grid(ctx, &rgba, width, height, &vertices, &indices)
            .with_context(|| format!("image {name}: GPU grid"))?;
        let src = RgbaImage::from_raw(width, height, rgba)
            .with_context(|| format!("image {name}: pixel buffer"))?;
        Ok(Self {
            name,
            width,
            height,
            dst: RgbaImage::new(width, height),
            src,
            cpu: false,
            texture_warped: false,
            targets: rest.clone(),
            rest,
            warp,
            indices,
            vertices,
            grid,
            dirty: true,
            last_size: (0, 0),
            inset: 0.0,
        })
    }

    /// Keeps the `px` window pixels at the left free (the panel drawn there); the image is laid
    /// out right of them from the next [`WarpImage::update`].
    pub fn set_inset(&mut self, px: f32) {
        let px = px.max(0.0);
        if self.inset != px {
            self.inset = px;
            self.dirty = true;
        }
    }

    /// Scale and offset that fit the image into a `w × h` window (pixels, y down), right of the
    /// inset ([`WarpImage::set_inset`]), with a margin at the top and bottom.
    pub fn layout(&self, w: u32, h: u32) -> (f32, Vec2) {
        let inset = self.inset.min(w as f32 * 0.5);
        let avail = Vec2::new(
            (w as f32 - inset).max(1.0),
            (h as f32 - 2.0 * MARGIN).max(1.0),
        );
        let s = (avail.x / self.width as f32)
            .min(avail.y / self.height as f32)
            .max(1e-3)
            * 0.95;
        let size = Vec2::new(self.width as f32, self.height as f32) * s;
        (
            s,
            Vec2::new(
                inset + (avail.x - size.x) * 0.5,
                MARGIN + (avail.y - size.y) * 0.5,
            ),
        )
    }

    /// Window position of an image point.
    pub fn to_window(&self, p: Vec2, (w, h): (u32, u32)) -> Vec2 {
        let (s, o) = self.layout(w, h);
        o + (p + Vec2::splat(0.5)) * s
    }

    /// Image point of a window position (not clamped).
    pub fn to_image(&self, p: Vec2, (w, h): (u32, u32)) -> Vec2 {
        let (s, o) = self.layout(w, h);
        (p - o) / s - Vec2::splat(0.5)
    }

    /// The handle within `radius` window pixels of `cursor`, the nearest one.
    pub fn pick(&self, cursor: Vec2, size: (u32, u32), radius: f32) -> Option<usize> {
        self.targets
            .iter()
            .enumerate()
            .map(|(i, t)| (i, self.to_window(*t, size).distance(cursor)))
            .filter(|&(_, d)| d < radius)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Moves handle `i` by a window-pixel delta, clamped to the image.
    pub fn drag(&mut self, i: usize, delta: Vec2, size: (u32, u32)) {
        let (s, _) = self.layout(size.0, size.1);
        if let Some(t) = self.targets.get_mut(i) {
            let max = Vec2::new((self.width - 1) as f32, (self.height - 1) as f32);
            *t = (*t + delta / s).clamp(Vec2::ZERO, max);
            self.dirty = true;
        }
    }

    /// Chooses CPU warping (sinew-deform's rasteriser, shown on the rest grid) or GPU drawing
    /// of the deformed grid.
    pub fn set_cpu(&mut self, cpu: bool) {
        if self.cpu != cpu {
            self.cpu = cpu;
            self.dirty = true;
        }
    }

    /// True in CPU mode.
    pub fn cpu(&self) -> bool {
        self.cpu
    }

    /// Puts every handle back at rest.
    pub fn reset(&mut self) {
        self.targets.clone_from(&self.rest);
        self.dirty = true;
    }

    /// Deforms the grid for the current targets and uploads it for a `w × h` window (only
    /// when the targets, the mode or the window changed, or `force`).
    ///
    /// # Errors
    /// Warp errors (targets outside the image) or GPU input errors, naming the image.
    pub fn update(
        &mut self,
        ctx: &GpuContext,
        size: (u32, u32),
        force: bool,
    ) -> anyhow::Result<()> {
        if !self.dirty && !force && self.last_size == size {
            return Ok(());
        }
        self.last_size = size;
        let _span = tracing::trace_span!("warp_grid", image = %self.name, cpu = self.cpu).entered();
        if self.cpu {
            self.warp
                .warp(&self.targets, &self.src, &mut self.dst)
                .with_context(|| format!("image {}: warping the pixels", self.name))?;
            self.grid
                .update_image(ctx, self.dst.as_raw())
                .with_context(|| format!("image {}: texture upload", self.name))?;
            self.texture_warped = true;
        } else {
            self.warp
                .deform_grid(&self.targets)
                .with_context(|| format!("image {}: warping the grid", self.name))?;
            if self.texture_warped {
                self.grid
                    .update_image(ctx, self.src.as_raw())
                    .with_context(|| format!("image {}: texture upload", self.name))?;
                self.texture_warped = false;
            }
        }
        self.fill_vertices(size);
        self.grid
            .update(ctx, &self.vertices)
            .with_context(|| format!("image {}: grid upload", self.name))?;
        self.dirty = false;
        Ok(())
    }

    fn fill_vertices(&mut self, (w, h): (u32, u32)) {
        let (s, o) = self.layout(w, h);
        let cells = self.warp.cells();
        let n = cells + 1;
        let grid = if self.cpu {
            self.warp.rest_grid()
        } else {
            self.warp.deformed_grid()
        };
        for (k, (v, d)) in self.vertices.iter_mut().zip(grid).enumerate() {
            // Grid vertex (i, j) sits on the outer pixel edges: uv = (i, j) / cells.
            let (i, j) = (k % n, k / n);
            let p = o + (*d + Vec2::splat(0.5)) * s;
            *v = GridVertex {
                position: p.to_array(),
                uv: [i as f32 / cells as f32, j as f32 / cells as f32],
            };
        }
    }

    /// The GPU grid, as last uploaded.
    pub fn grid(&self) -> &TexturedGrid {
        &self.grid
    }

    /// A copy of the grid on another renderer (same vertices), e.g. an offscreen one.
    ///
    /// # Errors
    /// GPU input errors.
    pub fn grid_on(&self, ctx: &GpuContext, renderer: &Renderer) -> anyhow::Result<TexturedGrid> {
        renderer
            .create_grid(
                ctx,
                if self.texture_warped {
                    self.dst.as_raw()
                } else {
                    self.src.as_raw()
                },
                self.width,
                self.height,
                &self.vertices,
                &self.indices,
            )
            .with_context(|| format!("image {}: GPU grid", self.name))
    }

    /// Handle overlay: a line from every rest handle to its target, and the targets as points.
    pub fn handles(
        &self,
        size: (u32, u32),
        lines: &mut Vec<LineVertex>,
        points: &mut Vec<PointSprite>,
    ) {
        for (r, t) in self.rest.iter().zip(&self.targets) {
            let (a, b) = (self.to_window(*r, size), self.to_window(*t, size));
            let color = [1.0, 0.9, 0.3, 1.0];
            lines.push(LineVertex {
                position: [a.x, a.y, 0.0],
                color,
            });
            lines.push(LineVertex {
                position: [b.x, b.y, 0.0],
                color,
            });
            points.push(PointSprite {
                position: [b.x, b.y, 0.0],
                size: 5.0,
                color: [1.0, 0.35, 0.2, 1.0],
            });
        }
    }
}
