//! The viewer application: a winit 0.30 [`ApplicationHandler`] over a wgpu surface. A glTF
//! model is one character of a `sinew_ecs::Runtime` ([`GpuModel`]): the keys drive its player
//! and its meshes' deformer stacks, one Runtime frame per drawn frame.
//!
//! Keys: Space play/pause · C next clip · +/- speed · M LBS/DQS · G GPU/CPU · K skeleton ·
//! L lattice cage · R reset lattice (or warp handles) · O open the file again · Esc quit.
//! Mouse: left-drag orbits, or drags a lattice point when one is under the cursor; wheel zooms.
//! Drop a .gltf/.glb on the window to open it, or a .png to warp it: then left-drag moves
//! the MLS handles (the grid is warped on the CPU and drawn as a textured grid on the GPU).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context as _;
use glam::{Vec2, Vec3};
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

use crate::font::text_sprites;
use crate::model::GpuModel;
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
}

/// The on-screen help line.
pub const HELP: &str = "SPACE PLAY  C CLIP  +/- SPEED  M LBS/DQS  G GPU/CPU  K SKELETON  L LATTICE  R RESET  O RELOAD  DRAG ORBIT/POINT  WHEEL ZOOM  DROP GLTF/PNG";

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
}

/// The viewer's state.
pub struct App {
    opts: Options,
    gpu: Option<Gpu>,
    model: Option<GpuModel>,
    image: Option<WarpImage>,
    path: Option<PathBuf>,
    orbit: OrbitCamera,
    clip: Option<usize>,
    dt: f32,
    speed: f32,
    playing: bool,
    cpu: bool,
    show_skeleton: bool,
    show_lattice: bool,
    cursor: Vec2,
    dragging: Option<Drag>,
    frame: u64,
    last: Option<Instant>,
    frame_ms: f32,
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
        Self {
            cpu: opts.cpu,
            opts,
            gpu: None,
            model: None,
            image: None,
            path: None,
            orbit: OrbitCamera::framing(Vec3::splat(-1.0), Vec3::splat(1.0)),
            clip: None,
            dt: 0.0,
            speed: 1.0,
            playing: true,
            show_skeleton: true,
            show_lattice: false,
            cursor: Vec2::ZERO,
            dragging: None,
            frame: 0,
            last: None,
            frame_ms: 0.0,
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
            self.clip = match m.clip_index(self.opts.clip.as_deref()) {
                Ok(c) => c,
                Err(e) if !strict => {
                    tracing::warn!("{e:#}; playing the first clip");
                    m.clip_index(None)?
                }
                Err(e) => return Err(e),
            };
            m.set_method(if self.opts.dqs {
                SkinMethod::Dqs
            } else {
                SkinMethod::Lbs
            });
            m.set_gpu(!self.cpu);
            m.play(self.clip);
            let mut p = m.player_mut();
            p.set_speed(self.speed);
            if self.playing {
                p.resume();
            } else {
                p.pause();
            }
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

    fn camera(&self) -> Camera {
        let (w, h) = self.size();
        self.orbit.camera(w as f32 / h.max(1) as f32)
    }

    fn size(&self) -> (u32, u32) {
        self.gpu
            .as_ref()
            .map_or(self.opts.size, |g| (g.config.width, g.config.height))
    }

    fn key(&mut self, key: &Key) {
        match key {
            Key::Named(NamedKey::Space) => {
                self.playing = !self.playing;
                if let Some(m) = &mut self.model {
                    let mut p = m.player_mut();
                    if self.playing {
                        p.resume();
                    } else {
                        p.pause();
                    }
                }
            }
            Key::Character(c) => match c.as_str() {
                "c" | "C" => {
                    if let Some(m) = &mut self.model {
                        let n = m.model.clips.len();
                        if n > 0 {
                            self.clip = Some(self.clip.map_or(0, |c| (c + 1) % n));
                            m.play(self.clip);
                        }
                    }
                }
                "+" | "=" | "-" | "_" => {
                    self.speed = if matches!(c.as_str(), "+" | "=") {
                        (self.speed * 1.25).min(8.0)
                    } else {
                        (self.speed / 1.25).max(0.05)
                    };
                    if let Some(m) = &mut self.model {
                        m.player_mut().set_speed(self.speed);
                    }
                }
                "m" | "M" => {
                    if let Some(m) = &mut self.model {
                        let next = match m.method() {
                            SkinMethod::Lbs => SkinMethod::Dqs,
                            SkinMethod::Dqs => SkinMethod::Cor,
                            SkinMethod::Cor => SkinMethod::Lbs,
                        };
                        m.set_method(next);
                    }
                }
                "g" | "G" => {
                    self.cpu = !self.cpu;
                    if let Some(m) = &mut self.model {
                        m.set_gpu(!self.cpu);
                    }
                }
                "k" | "K" => self.show_skeleton = !self.show_skeleton,
                "l" | "L" => self.show_lattice = !self.show_lattice,
                "r" | "R" => {
                    if let Some(m) = &mut self.model {
                        m.cage.disp.iter_mut().for_each(|d| *d = Vec3::ZERO);
                    }
                    if let Some(img) = &mut self.image {
                        img.reset();
                    }
                }
                "o" | "O" => {
                    if let Some(p) = self.path.clone()
                        && let Err(e) = self.open(p.clone(), false)
                    {
                        self.status = format!("cannot open {}", p.display());
                        eprintln!("sinew-viewer: {e:#}");
                    }
                }
                _ => {}
            },
            _ => {}
        }
    }

    /// What a left press at the cursor drags: a warp handle, a lattice point, or the camera.
    fn press(&self) -> Drag {
        if let Some(img) = &self.image {
            return img
                .pick(self.cursor, self.size(), 12.0)
                .map_or(Drag::Orbit, Drag::Handle);
        }
        self.pick().map_or(Drag::Orbit, Drag::Point)
    }

    /// The lattice point under the cursor (within 10 pixels), when the cage is shown.
    fn pick(&self) -> Option<usize> {
        let cage = &self.model.as_ref().filter(|_| self.show_lattice)?.cage;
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
        let camera = self.camera();
        let size = self.size();
        let Some(gpu) = self.gpu.as_mut() else {
            return Ok(());
        };
        let (w, h) = (gpu.config.width, gpu.config.height);
        let mut lines = Vec::new();
        let mut points = Vec::new();
        let mut overlay_lines = Vec::new();
        if let Some(m) = &mut self.model {
            m.step(&gpu.ctx, self.dt)?;
            if self.show_skeleton {
                m.skeleton_lines([1.0, 0.85, 0.2, 1.0], &mut lines);
            }
            if self.show_lattice {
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
        let mut text = Vec::new();
        if let Some(img) = &mut self.image {
            img.set_cpu(self.cpu);
            img.update(&gpu.ctx, size, false)?;
            img.handles(size, &mut overlay_lines, &mut text);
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

        // Text (and warp handles) in pixel space: a second pass that keeps the frame.
        let method = self.model.as_ref().map_or("-", |m| match m.method() {
            SkinMethod::Lbs => "LBS",
            SkinMethod::Dqs => "DQS",
            SkinMethod::Cor => "COR",
        });
        let clip = self
            .model
            .as_ref()
            .and_then(|m| self.clip.map(|c| m.model.clips[c].name().to_owned()))
            .unwrap_or_else(|| "-".into());
        let status = match (&self.model, &self.image) {
            (_, Some(img)) => format!(
                "{:.2} MS  {} WARP {}  {}X{}  {} HANDLES  {}",
                self.frame_ms,
                if self.cpu { "CPU" } else { "GPU" },
                img.name,
                img.width,
                img.height,
                img.targets.len(),
                self.status
            ),
            (Some(_), None) => format!(
                "{:.2} MS  {}  {}  CLIP {}  T {:.2}  SPEED {:.2}  {}  {}",
                self.frame_ms,
                method,
                if self.cpu { "CPU" } else { "GPU" },
                clip,
                self.model.as_ref().map_or(0.0, |m| m.player().time()),
                self.speed,
                if self.playing { "PLAYING" } else { "PAUSED" },
                self.status
            ),
            (None, None) => format!(
                "{:.2} MS  DROP A GLTF OR PNG ON THE WINDOW  {}",
                self.frame_ms, self.status
            ),
        };
        text_sprites(&status, 8.0, 8.0, 2.0, [1.0, 1.0, 1.0, 1.0], &mut text);
        text_sprites(
            HELP,
            8.0,
            h as f32 - 20.0,
            2.0,
            [0.8, 0.85, 0.9, 1.0],
            &mut text,
        );
        let mut overlay = Scene::new(Camera::pixels(w as f32, h as f32));
        overlay.points = &text;
        overlay.lines = &overlay_lines;
        overlay.clear = None;
        let mut encoder = gpu.ctx.device.create_command_encoder(&Default::default());
        gpu.renderer
            .render(&gpu.ctx, &mut encoder, &view, &gpu.depth, (w, h), &overlay);
        gpu.ctx.queue.submit([encoder.finish()]);

        self.frame += 1;
        let last = self.opts.frames.is_some_and(|n| self.frame >= n);
        if last && let Some(path) = self.opts.screenshot.clone() {
            let _span = tracing::info_span!("screenshot", file = %path.display()).entered();
            let rgba = if gpu.copy_src {
                sinew_gpu::read_texture_rgba(&gpu.ctx, &texture.texture, w, h)?
            } else {
                // The surface cannot be read: render the same frame offscreen.
                let target = OffscreenTarget::new(&gpu.ctx, w, h)?;
                let mut r = Renderer::new(&gpu.ctx, sinew_gpu::OFFSCREEN_FORMAT);
                let grids = match &self.image {
                    Some(img) => vec![img.grid_on(&gpu.ctx, &r)?],
                    None => Vec::new(),
                };
                let grid_refs: Vec<&sinew_gpu::TexturedGrid> = grids.iter().collect();
                scene.grids = &grid_refs;
                target.render(&gpu.ctx, &mut r, &scene, |_| {});
                target.render(&gpu.ctx, &mut r, &overlay, |_| {});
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
            // Screenshots copy the frame itself when the surface allows it (8-bit RGBA/BGRA).
            let copy_src = caps.usages.contains(wgpu::TextureUsages::COPY_SRC)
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
            eprintln!("sinew-viewer on {}", ctx.describe());
            Ok(Gpu {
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
                } else {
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
                    ElementState::Pressed => Some(self.press()),
                    ElementState::Released => None,
                };
            }
            WindowEvent::MouseWheel { delta, .. } => {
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
