//! The viewer application: a winit 0.30 [`ApplicationHandler`] over a wgpu surface. A glTF
//! model is one character of a `sinew_ecs::Runtime` ([`GpuModel`]), one Runtime frame per
//! drawn frame. An egui side panel ([`crate::ui::panel`], painted over the 3D view in the same
//! frame) edits a plain [`UiState`] (clip, cross-fade, speed, play/pause, timeline seek, LBS /
//! DQS / CoR, GPU / CPU, overlays) that the app applies to the model each frame; it also shows
//! the frame time and the Runtime's per-stage times. Keys and scripted `--ui` actions edit the
//! same state.
//!
//! Keys: Space play/pause · C next clip · +/- speed · M LBS → DQS → CoR · G GPU/CPU ·
//! K skeleton · L lattice cage · W warp handles · R reset lattice (or warp handles) · O open the
//! file again · H hide/show the panel · Esc quit. Mouse (outside the panel: events egui
//! consumes never reach the 3D view): left-drag orbits, or drags a lattice point when one is
//! under the cursor; wheel zooms. Drop a .gltf/.glb on the window to open it, or a .png to warp
//! it: then left-drag moves the MLS handles (the grid is warped on the CPU and drawn as a
//! textured grid on the GPU).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context as _;
use glam::{Mat4, Vec2, Vec3};
use sinew_deform::skin::SkinMethod;
use sinew_gpu::{
    Camera, Deformers, GpuContext, OffscreenTarget, OrbitCamera, PointSprite, Renderer, Scene,
};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use crate::gui::Gui;
use crate::model::GpuModel;
use crate::ui::{ClipRef, PanelInfo, SPEED_RANGE, ScheduledAction, UiState, next_method};
use crate::warp_image::WarpImage;

/// What the viewer was asked to do.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Model to open at start.
    pub model: Option<PathBuf>,
    /// Clip name or index.
    pub clip: Option<String>,
    /// Stop after this many frames (scripted runs).
    pub frames: Option<u64>,
    /// Write the last frame here (with `frames`).
    pub screenshot: Option<PathBuf>,
    /// Window size.
    pub size: (u32, u32),
    /// Start with DQS instead of LBS.
    pub dqs: bool,
    /// Start with CPU deformation.
    pub cpu: bool,
    /// Fixed time step per frame in seconds (scripted runs are then deterministic); wall clock when `None`.
    pub fixed_dt: Option<f32>,
    /// Key presses applied in order once the file is open (scripted runs): single characters
    /// as on the keyboard, or `space`.
    pub keys: Vec<String>,
    /// UI actions applied through the [`UiState`] before their frame (scripted runs).
    pub ui: Vec<ScheduledAction>,
    /// Start with the egui panel hidden.
    pub no_ui: bool,
    /// Print the applied state after every frame on stdout (one `state ...` line).
    pub print_state: bool,
}

/// True when `path` names an image the viewer warps (PNG) rather than a glTF model.
pub fn is_image(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: GpuContext,
    renderer: Renderer,
    deformers: Deformers,
    depth: wgpu::TextureView,
    /// The surface can be copied from (screenshots read the presented frame itself).
    copy_src: bool,
    gui: Gui,
    adapter: String,
}

/// The viewer's state.
pub struct App {
    opts: Options,
    gpu: Option<Gpu>,
    model: Option<GpuModel>,
    image: Option<WarpImage>,
    path: Option<PathBuf>,
    orbit: OrbitCamera,
    /// What the panel, the keys and the scripted actions asked for.
    ui: UiState,
    dt: f32,
    cursor: Vec2,
    dragging: Option<Drag>,
    frame: u64,
    last: Option<Instant>,
    frame_ms: f32,
    step_ms: f32,
    status: String,
    /// First error that ended the run (reported by [`run`]).
    pub error: Option<anyhow::Error>,
}

#[derive(Clone, Copy)]
enum Drag {
    Orbit,
    Point(usize),
    Handle(usize),
}

impl App {
    /// A viewer with the given options (nothing opened until the event loop resumes).
    pub fn new(opts: Options) -> Self {
        let ui = UiState {
            method: if opts.dqs {
                SkinMethod::Dqs
            } else {
                SkinMethod::Lbs
            },
            gpu: !opts.cpu,
            panel: !opts.no_ui,
            ..UiState::default()
        };
        Self {
            ui,
            opts,
            gpu: None,
            model: None,
            image: None,
            path: None,
            orbit: OrbitCamera::framing(Vec3::splat(-1.0), Vec3::splat(1.0)),
            dt: 0.0,
            cursor: Vec2::ZERO,
            dragging: None,
            frame: 0,
            last: None,
            frame_ms: 0.0,
            step_ms: 0.0,
            status: String::new(),
            error: None,
        }
    }

    fn fail(&mut self, el: &ActiveEventLoop, e: anyhow::Error) {
        self.error.get_or_insert(e);
        el.exit();
    }

    /// Opens a glTF model or a PNG image. With `strict` (the command-line file) an unknown
    /// `--clip` is an error; otherwise (dropped files) the first clip is used.
    fn open(&mut self, path: PathBuf, strict: bool) -> anyhow::Result<()> {
        let _span = tracing::info_span!("open", file = %path.display()).entered();
        let gpu = self.gpu.as_ref().context("no GPU yet")?;
        if is_image(&path) {
            let img = WarpImage::load(&gpu.ctx, &gpu.renderer, &path)?;
            self.status = format!("opened {}", img.name);
            self.image = Some(img);
            self.model = None;
        } else {
            let mut m = GpuModel::load(&gpu.ctx, &gpu.deformers, &path)?;
            self.ui.clip = match m.clip_index(self.opts.clip.as_deref()) {
                Ok(c) => c,
                Err(e) if !strict => {
                    tracing::warn!("{e:#}; playing the first clip");
                    m.clip_index(None)?
                }
                Err(e) => return Err(e),
            };
            // The rest of the state (method, backend, speed, pause) is applied every frame;
            // the clip starts here, without a cross-fade from the previous model's.
            m.play(self.ui.clip);
            let (lo, hi) = m.rest_bounds();
            self.orbit = OrbitCamera::framing(lo, hi);
            // A three-quarter view shows more of a model than its front.
            self.orbit.yaw = 0.6;
            self.status = format!("opened {}", m.model.name);
            self.model = Some(m);
            self.image = None;
        }
        self.dragging = None;
        tracing::info!(file = %path.display(), "opened");
        self.path = Some(path);
        Ok(())
    }

    /// Window pixels the panel covers at the left (0 while hidden).
    fn panel_inset(&self) -> f32 {
        match &self.gpu {
            Some(g) if self.ui.panel => crate::ui::PANEL_WIDTH * g.gui.ctx.pixels_per_point(),
            _ => 0.0,
        }
    }

    /// The orbit camera, framed on the part of the window right of the panel (an off-axis
    /// projection: the panel is drawn over the 3D view, which keeps the whole window).
    fn camera(&self) -> Camera {
        let (w, h) = self.size();
        let (w, h) = (w.max(1) as f32, h.max(1) as f32);
        let inset = self.panel_inset().min(w * 0.5);
        let visible = w - inset;
        let mut cam = self.orbit.camera(visible / h);
        if inset > 0.0 {
            // Visible NDC x in -1..1 → -1 + 2·inset/w..1.
            cam.proj = Mat4::from_translation(Vec3::new(inset / w, 0.0, 0.0))
                * Mat4::from_scale(Vec3::new(visible / w, 1.0, 1.0))
                * cam.proj;
        }
        cam
    }

    fn size(&self) -> (u32, u32) {
        self.gpu
            .as_ref()
            .map_or(self.opts.size, |g| (g.config.width, g.config.height))
    }

    /// A keyboard shortcut: edits the [`UiState`] like the panel does.
    fn key(&mut self, key: &Key) {
        let ui = &mut self.ui;
        match key {
            Key::Named(NamedKey::Space) => ui.playing = !ui.playing,
            Key::Character(c) => match c.as_str() {
                "c" | "C" => {
                    let n = self.model.as_ref().map_or(0, |m| m.model.clips.len());
                    if n > 0 {
                        ui.clip = Some(ui.clip.map_or(0, |c| (c + 1) % n));
                    }
                }
                "+" | "=" => ui.speed = (ui.speed * 1.25).min(*SPEED_RANGE.end()),
                "-" | "_" => ui.speed = (ui.speed / 1.25).max(*SPEED_RANGE.start()),
                "m" | "M" => ui.method = next_method(ui.method),
                "g" | "G" => ui.gpu = !ui.gpu,
                "k" | "K" => ui.skeleton = !ui.skeleton,
                "l" | "L" => ui.lattice = !ui.lattice,
                "w" | "W" => ui.handles = !ui.handles,
                "h" | "H" => ui.panel = !ui.panel,
                "r" | "R" => ui.reset = true,
                "o" | "O" => ui.reload = true,
                _ => {}
            },
            _ => {}
        }
    }

    /// Resolves a clip named by a scripted action against the open model.
    fn resolve_clip(model: Option<&GpuModel>, c: &ClipRef) -> anyhow::Result<Option<usize>> {
        let m = model.context("ui action clip=...: no model is open")?;
        match c {
            ClipRef::Rest => Ok(None),
            ClipRef::Index(i) => m.clip_index(Some(&i.to_string())),
            ClipRef::Name(n) => m.clip_index(Some(n)),
        }
    }

    /// Applies the scripted actions due before this frame to the [`UiState`].
    fn apply_scheduled(&mut self) -> anyhow::Result<()> {
        let frame = self.frame;
        for a in self.opts.ui.iter().filter(|a| a.frame == frame) {
            let model = self.model.as_ref();
            self.ui
                .apply(&a.action, |c| Self::resolve_clip(model, c))
                .with_context(|| format!("--ui {:?} at frame {frame}", a.action))?;
        }
        Ok(())
    }

    /// Applies the [`UiState`] to the open model or image (only what differs, so nothing is
    /// redone every frame), taking the one-shot requests (seek, reset, reload).
    fn apply_ui(&mut self) {
        if std::mem::take(&mut self.ui.reload)
            && let Some(p) = self.path.clone()
            && let Err(e) = self.open(p.clone(), false)
        {
            self.status = format!("cannot open {}", p.display());
            eprintln!("sinew-viewer: {e:#}");
        }
        let reset = std::mem::take(&mut self.ui.reset);
        let seek = self.ui.seek.take();
        let ui = &self.ui;
        if let Some(img) = &mut self.image {
            img.set_cpu(!ui.gpu);
            if reset {
                img.reset();
            }
        }
        let Some(m) = &mut self.model else {
            return;
        };
        if reset {
            m.cage.disp.iter_mut().for_each(|d| *d = Vec3::ZERO);
        }
        if m.method() != ui.method {
            m.set_method(ui.method);
        }
        if m.gpu() != ui.gpu {
            m.set_gpu(ui.gpu);
        }
        let clip = ui.clip.filter(|&c| c < m.model.clips.len());
        if m.player().clip() != clip {
            match clip {
                Some(c) if ui.fade > 0.0 && m.player().clip().is_some() => {
                    m.player_mut().cross_fade(c, ui.fade);
                }
                c => m.play(c),
            }
        }
        if m.player().speed() != ui.speed {
            m.player_mut().set_speed(ui.speed);
        }
        if m.player().is_paused() == ui.playing {
            let mut p = m.player_mut();
            if ui.playing {
                p.resume();
            } else {
                p.pause();
            }
        }
        if let (Some(s), Some(c)) = (seek, m.player().clip()) {
            let t = s.seconds(m.model.clips[c].duration());
            m.player_mut().seek(t);
        }
    }

    /// What the panel shows this frame.
    fn panel_info(&self) -> PanelInfo {
        let mut info = PanelInfo {
            file: self
                .path
                .as_ref()
                .and_then(|p| p.file_name())
                .map(|n| n.to_string_lossy().into_owned()),
            frame_ms: self.frame_ms,
            step_ms: self.step_ms,
            adapter: self
                .gpu
                .as_ref()
                .map(|g| g.adapter.clone())
                .unwrap_or_default(),
            status: self.status.clone(),
            weight: 1.0,
            ..PanelInfo::default()
        };
        if let Some(img) = &self.image {
            info.image = Some(format!(
                "{} {}x{}, {} handles",
                img.name,
                img.width,
                img.height,
                img.targets.len()
            ));
        }
        if let Some(m) = &self.model {
            info.clips = m
                .model
                .clips
                .iter()
                .map(|c| (c.name().to_owned(), c.duration()))
                .collect();
            let p = m.player();
            info.time = p.time();
            info.fading = p.fading().map(|f| f.0);
            info.weight = p.current_weight();
            let times = m.runtime.stage_times();
            info.stages = sinew_ecs::STAGES.iter().copied().zip(times.0).collect();
        }
        info
    }

    /// What a left press at the cursor drags: a warp handle, a lattice point, or the camera.
    fn press(&self) -> Drag {
        if let Some(img) = &self.image {
            return img
                .pick(self.cursor, self.size(), 12.0)
                .filter(|_| self.ui.handles)
                .map_or(Drag::Orbit, Drag::Handle);
        }
        self.pick().map_or(Drag::Orbit, Drag::Point)
    }

    /// The lattice point under the cursor (within 10 pixels), when the cage is shown.
    fn pick(&self) -> Option<usize> {
        let cage = &self.model.as_ref().filter(|_| self.ui.lattice)?.cage;
        let cam = self.camera();
        let (w, h) = self.size();
        let mut best = None;
        for i in 0..cage.rest.len() {
            if let Some((x, y)) = cam.project(cage.point(i), w as f32, h as f32) {
                let dist = Vec2::new(x, y).distance(self.cursor);
                if dist < 10.0 && best.is_none_or(|(_, b)| dist < b) {
                    best = Some((i, dist));
                }
            }
        }
        best.map(|b| b.0)
    }

    fn mouse_moved(&mut self, to: Vec2) {
        let delta = to - self.cursor;
        self.cursor = to;
        match self.dragging {
            Some(Drag::Orbit) if self.image.is_none() => {
                self.orbit.orbit(-delta.x * 0.01, delta.y * 0.01);
            }
            Some(Drag::Handle(i)) => {
                let size = self.size();
                if let Some(img) = &mut self.image {
                    img.drag(i, delta, size);
                }
            }
            Some(Drag::Point(i)) => {
                // Move the point in the camera plane, scaled to its distance.
                let cam = self.camera();
                let (_, h) = self.size();
                if let Some(c) = self.model.as_mut().map(|m| &mut m.cage) {
                    let p = c.rest[i] + c.disp[i];
                    let dist = (p - cam.eye).length();
                    let per_px = 2.0 * dist * (self.orbit.fov_y * 0.5).tan() / h.max(1) as f32;
                    let inv = cam.view.inverse();
                    let right = inv.x_axis.truncate();
                    let up = inv.y_axis.truncate();
                    c.disp[i] += (right * delta.x - up * delta.y) * per_px;
                }
            }
            Some(Drag::Orbit) | None => {}
        }
    }

    fn advance(&mut self) {
        let now = Instant::now();
        let wall = self.last.map_or(0.0, |l| (now - l).as_secs_f32());
        self.last = Some(now);
        self.frame_ms = 0.9 * self.frame_ms + 0.1 * wall * 1000.0;
        self.dt = self.opts.fixed_dt.unwrap_or(wall.min(0.1));
    }

    fn redraw(&mut self) -> anyhow::Result<()> {
        let _span = tracing::trace_span!("frame", n = self.frame).entered();
        self.advance();
        self.apply_scheduled()?;
        // The panel edits the state first, so its changes show in this very frame.
        let info = self.ui.panel.then(|| self.panel_info());
        let gui_frame = match (&mut self.gpu, info) {
            (Some(gpu), Some(info)) => {
                let state = &mut self.ui;
                let mut rect = None;
                let frame = gpu
                    .gui
                    .run(&gpu.window, &gpu.ctx.device, &gpu.ctx.queue, |ui| {
                        rect = Some(crate::ui::panel(ui, state, &info));
                    });
                gpu.gui.panel_rect = rect;
                Some(frame)
            }
            (Some(gpu), None) => {
                gpu.gui.panel_rect = None;
                None
            }
            _ => None,
        };
        self.apply_ui();
        let camera = self.camera();
        let size = self.size();
        let inset = self.panel_inset();
        let Some(gpu) = self.gpu.as_mut() else {
            return Ok(());
        };
        let (w, h) = (gpu.config.width, gpu.config.height);
        let mut lines = Vec::new();
        let mut points = Vec::new();
        let mut overlay_lines = Vec::new();
        let mut overlay_points = Vec::new();
        if let Some(m) = &mut self.model {
            let t0 = Instant::now();
            m.step(&gpu.ctx, self.dt)?;
            self.step_ms = t0.elapsed().as_secs_f32() * 1e3;
            if self.opts.print_state {
                let p = m.player();
                println!(
                    "state frame={} method={} runtime_method={} backend={} clip={} time={:.4} speed={:.3} playing={} yaw={:.4} pitch={:.4} checksum={:.6}",
                    self.frame,
                    self.ui.method.name(),
                    m.runtime_method().map_or("none", |m| m.name()),
                    if m.gpu() { "gpu" } else { "cpu" },
                    p.clip()
                        .map_or_else(|| "rest".to_owned(), |c| c.to_string()),
                    p.time(),
                    p.speed(),
                    !p.is_paused(),
                    self.orbit.yaw,
                    self.orbit.pitch,
                    m.position_checksum(&gpu.ctx)?,
                );
            }
            if self.ui.skeleton {
                m.skeleton_lines([1.0, 0.85, 0.2, 1.0], &mut lines);
            }
            if self.ui.lattice {
                m.cage.lines([0.3, 0.8, 1.0, 1.0], &mut lines);
                for c in 0..m.cage.rest.len() {
                    points.push(PointSprite {
                        position: m.cage.point(c).to_array(),
                        size: 4.0,
                        color: [0.2, 1.0, 0.6, 1.0],
                    });
                }
            }
        }
        if let Some(img) = &mut self.image {
            img.set_inset(inset);
            img.update(&gpu.ctx, size, false)?;
            if self.ui.handles {
                img.handles(size, &mut overlay_lines, &mut overlay_points);
            }
        }
        let texture = match gpu.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            other => {
                tracing::warn!(?other, "surface texture unavailable; reconfiguring");
                gpu.surface.configure(&gpu.ctx.device, &gpu.config);
                return Ok(());
            }
        };
        let view = texture.texture.create_view(&Default::default());
        let meshes = match &self.model {
            Some(m) => m.draw_meshes([0.8, 0.55, 0.35, 1.0]),
            None => Vec::new(),
        };
        let grid_list: Vec<&sinew_gpu::TexturedGrid> =
            self.image.iter().map(|i| i.grid()).collect();
        let mut scene = Scene::new(if self.image.is_some() {
            Camera::pixels(w as f32, h as f32)
        } else {
            camera
        });
        scene.meshes = &meshes;
        scene.grids = &grid_list;
        scene.lines = &lines;
        scene.points = &points;
        if let (Some(m), None) = (&self.model, &self.image) {
            m.dress(&mut scene);
        }
        let mut encoder = gpu.ctx.device.create_command_encoder(&Default::default());
        gpu.renderer
            .render(&gpu.ctx, &mut encoder, &view, &gpu.depth, (w, h), &scene);
        gpu.ctx.queue.submit([encoder.finish()]);

        // Warp handles in pixel space: a second pass that keeps the frame.
        let mut overlay = Scene::new(Camera::pixels(w as f32, h as f32));
        overlay.points = &overlay_points;
        overlay.lines = &overlay_lines;
        overlay.clear = None;
        let has_overlay = !overlay_lines.is_empty() || !overlay_points.is_empty();
        if has_overlay {
            let mut encoder = gpu.ctx.device.create_command_encoder(&Default::default());
            gpu.renderer
                .render(&gpu.ctx, &mut encoder, &view, &gpu.depth, (w, h), &overlay);
            gpu.ctx.queue.submit([encoder.finish()]);
        }
        // The egui panel over the frame.
        if let Some(f) = &gui_frame {
            gpu.gui
                .paint(&gpu.ctx.device, &gpu.ctx.queue, &view, f, false);
        }

        self.frame += 1;
        let last = self.opts.frames.is_some_and(|n| self.frame >= n);
        if last && let Some(path) = self.opts.screenshot.clone() {
            let _span = tracing::info_span!("screenshot", file = %path.display()).entered();
            let rgba = if gpu.copy_src {
                sinew_gpu::read_texture_rgba(&gpu.ctx, &texture.texture, w, h)?
            } else {
                // The surface cannot be read: render the same frame offscreen.
                tracing::debug!("screenshot rendered offscreen (the surface cannot be read)");
                let target = OffscreenTarget::new(&gpu.ctx, w, h)?;
                let mut r = Renderer::new(&gpu.ctx, sinew_gpu::OFFSCREEN_FORMAT);
                let grids = match &self.image {
                    Some(img) => vec![img.grid_on(&gpu.ctx, &r)?],
                    None => Vec::new(),
                };
                let grid_refs: Vec<&sinew_gpu::TexturedGrid> = grids.iter().collect();
                scene.grids = &grid_refs;
                target.render(&gpu.ctx, &mut r, &scene, |_| {});
                if has_overlay {
                    target.render(&gpu.ctx, &mut r, &overlay, |_| {});
                }
                if let Some(f) = &gui_frame {
                    gpu.gui
                        .paint(&gpu.ctx.device, &gpu.ctx.queue, target.view(), f, true);
                }
                target.read_rgba(&gpu.ctx)?
            };
            image::save_buffer(&path, &rgba, w, h, image::ExtendedColorType::Rgba8)
                .with_context(|| format!("writing screenshot {}", path.display()))?;
            eprintln!(
                "screenshot {} ({w}x{h}, frame {})",
                path.display(),
                self.frame
            );
        }
        gpu.ctx.queue.present(texture);
        Ok(())
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gpu.is_some() {
            return;
        }
        let attrs = Window::default_attributes()
            .with_title("Sinew viewer")
            .with_inner_size(PhysicalSize::new(self.opts.size.0, self.opts.size.1));
        let result = (|| -> anyhow::Result<Gpu> {
            let window = Arc::new(el.create_window(attrs).context("creating the window")?);
            let instance = wgpu::Instance::new(sinew_gpu::quiet_backends(
                wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
                    el.owned_display_handle(),
                )),
            ));
            let surface = instance
                .create_surface(window.clone())
                .context("creating the window surface")?;
            let ctx = GpuContext::with_instance(instance, Some(&surface))?;
            let size = window.inner_size();
            let caps = surface.get_capabilities(&ctx.adapter);
            let format = caps
                .formats
                .iter()
                .copied()
                .find(|f| f.is_srgb())
                .or(caps.formats.first().copied())
                .context("surface has no formats")?;
            // Screenshots copy the frame itself when the surface allows it (8-bit RGBA/BGRA);
            // SINEW_VIEWER_OFFSCREEN_SHOT=1 takes the offscreen path anyway (tests).
            let copy_src = caps.usages.contains(wgpu::TextureUsages::COPY_SRC)
                && std::env::var_os("SINEW_VIEWER_OFFSCREEN_SHOT").is_none_or(|v| v != "1")
                && matches!(
                    format,
                    wgpu::TextureFormat::Rgba8Unorm
                        | wgpu::TextureFormat::Rgba8UnormSrgb
                        | wgpu::TextureFormat::Bgra8Unorm
                        | wgpu::TextureFormat::Bgra8UnormSrgb
                );
            let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
            if copy_src {
                usage |= wgpu::TextureUsages::COPY_SRC;
            }
            let config = wgpu::SurfaceConfiguration {
                usage,
                format,
                color_space: wgpu::SurfaceColorSpace::Auto,
                width: size.width.max(1),
                height: size.height.max(1),
                present_mode: wgpu::PresentMode::AutoVsync,
                desired_maximum_frame_latency: 2,
                alpha_mode: caps
                    .alpha_modes
                    .first()
                    .copied()
                    .unwrap_or(wgpu::CompositeAlphaMode::Auto),
                view_formats: vec![],
            };
            surface.configure(&ctx.device, &config);
            let adapter = ctx.describe();
            eprintln!("sinew-viewer on {adapter}");
            // A second egui renderer for offscreen screenshots when the surface cannot be read.
            let offscreen = (self.opts.screenshot.is_some() && !copy_src)
                .then_some(sinew_gpu::OFFSCREEN_FORMAT);
            let gui = Gui::new(&window, &ctx.device, format, offscreen);
            Ok(Gpu {
                gui,
                adapter,
                renderer: Renderer::new(&ctx, format),
                deformers: Deformers::new(&ctx),
                depth: sinew_gpu::depth_view(&ctx, config.width, config.height),
                window,
                surface,
                config,
                ctx,
                copy_src,
            })
        })();
        match result {
            Ok(g) => {
                self.gpu = Some(g);
                if let Some(p) = self.opts.model.clone()
                    && let Err(e) = self.open(p, true)
                {
                    self.fail(el, e);
                    return;
                }
                for k in self.opts.keys.clone() {
                    let key = if k.eq_ignore_ascii_case("space") {
                        Key::Named(NamedKey::Space)
                    } else if k.chars().count() == 1 {
                        Key::Character(k.as_str().into())
                    } else {
                        self.fail(
                            el,
                            anyhow::anyhow!("--keys: {k:?} is not one character or \"space\""),
                        );
                        return;
                    };
                    self.key(&key);
                }
                el.set_control_flow(ControlFlow::Poll);
                if let Some(g) = &self.gpu {
                    g.window.request_redraw();
                }
            }
            Err(e) => self.fail(el, e),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        // egui sees the events while the panel is shown. Pointer presses and the wheel over the
        // panel (or its popups) are egui's and never orbit or drag. Keys are the viewer's
        // shortcuts (egui gets them only while a text field has focus, so Space on a focused
        // button does not toggle twice).
        let panel = self.ui.panel;
        let cursor = match &event {
            WindowEvent::CursorMoved { position, .. } => {
                Vec2::new(position.x as f32, position.y as f32)
            }
            _ => self.cursor,
        };
        let (consumed, over_egui) = match &mut self.gpu {
            Some(g) if panel => {
                let keys = matches!(event, WindowEvent::KeyboardInput { .. });
                let consumed =
                    (!keys || g.gui.ctx.text_edit_focused()) && g.gui.on_event(&g.window, &event);
                (consumed && keys, g.gui.is_over(cursor))
            }
            _ => (false, false),
        };
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(g) = &mut self.gpu {
                    g.config.width = size.width.max(1);
                    g.config.height = size.height.max(1);
                    g.surface.configure(&g.ctx.device, &g.config);
                    g.depth = sinew_gpu::depth_view(&g.ctx, g.config.width, g.config.height);
                }
            }
            WindowEvent::DroppedFile(path) => {
                if let Err(e) = self.open(path.clone(), false) {
                    self.status = format!("cannot open {}: {e}", path.display());
                    eprintln!("sinew-viewer: {e:#}");
                }
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                if event.logical_key == Key::Named(NamedKey::Escape) {
                    el.exit();
                } else if !consumed {
                    self.key(&event.logical_key);
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.mouse_moved(Vec2::new(position.x as f32, position.y as f32))
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => {
                self.dragging = match state {
                    ElementState::Pressed if !over_egui => Some(self.press()),
                    _ => None,
                };
            }
            WindowEvent::MouseWheel { delta, .. } if !over_egui => {
                let d = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.orbit.zoom(0.9f32.powf(d));
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.redraw() {
                    self.fail(el, e);
                    return;
                }
                if self.opts.frames.is_some_and(|n| self.frame >= n) {
                    el.exit();
                } else if let Some(g) = &self.gpu {
                    g.window.request_redraw();
                }
            }
            _ => {}
        }
    }
}

/// Runs the viewer until the window closes (or `frames` frames were drawn).
///
/// # Errors
/// No display, no GPU adapter, a model that cannot be opened, or a screenshot that cannot be written.
pub fn run(opts: Options) -> anyhow::Result<()> {
    let event_loop =
        EventLoop::new().context("cannot open a window (is DISPLAY or WAYLAND_DISPLAY set?)")?;
    let mut app = App::new(opts);
    event_loop.run_app(&mut app).context("event loop")?;
    match app.error.take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
