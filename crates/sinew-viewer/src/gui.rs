//! egui over the viewer's wgpu surface: `egui-winit` turns window events into egui input (and
//! says which ones the panel consumed), `egui-wgpu` paints the tessellated panel in a pass that
//! loads the 3D frame, in the same encoder as the frame's last pass.

use winit::event::WindowEvent;
use winit::window::Window;

/// A tessellated egui frame, ready to paint.
pub struct GuiFrame {
    jobs: Vec<egui::ClippedPrimitive>,
    screen: egui_wgpu::ScreenDescriptor,
}

/// The viewer's egui context, input state and renderer(s).
pub struct Gui {
    /// The egui context.
    pub ctx: egui::Context,
    state: egui_winit::State,
    renderer: egui_wgpu::Renderer,
    /// A second renderer in another colour format (screenshots rendered offscreen when the
    /// surface cannot be read), fed the same texture updates.
    offscreen: Option<egui_wgpu::Renderer>,
    /// The panel's rectangle in points, as last drawn (`None`: hidden).
    pub panel_rect: Option<egui::Rect>,
    /// Textures egui freed in the last pass, dropped before the next one (after painting).
    free: Vec<egui::TextureId>,
}

fn options() -> egui_wgpu::RendererOptions {
    // No dithering: the panel's fill is exact, so tests can find it.
    egui_wgpu::RendererOptions {
        dithering: false,
        ..egui_wgpu::RendererOptions::default()
    }
}

impl Gui {
    /// egui for `window`, painting into `format` (and, with `offscreen`, also into that format).
    pub fn new(
        window: &Window,
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        offscreen: Option<wgpu::TextureFormat>,
    ) -> Self {
        let ctx = egui::Context::default();
        crate::ui::style(&ctx);
        let state = egui_winit::State::new(
            ctx.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            Some(device.limits().max_texture_dimension_2d as usize),
        );
        Self {
            ctx,
            state,
            renderer: egui_wgpu::Renderer::new(device, format, options()),
            offscreen: offscreen.map(|f| egui_wgpu::Renderer::new(device, f, options())),
            free: Vec::new(),
            panel_rect: None,
        }
    }

    /// Feeds a window event to egui; `true` when egui consumed it (by its last pass: the
    /// pointer over the panel or dragging one of its widgets, a widget with keyboard focus).
    pub fn on_event(&mut self, window: &Window, event: &WindowEvent) -> bool {
        self.state.on_window_event(window, event).consumed
    }

    /// Whether the pointer at `px` (window pixels) is over egui: inside the last drawn
    /// panel, or over one of its popups (a clip list), or egui is dragging one of its widgets.
    /// Decided from the position itself, not from egui's last pass (which has not seen a
    /// pointer that just moved), so a press right after a jump is routed correctly.
    pub fn is_over(&self, px: glam::Vec2) -> bool {
        let ppp = self.ctx.pixels_per_point();
        let pos = egui::pos2(px.x / ppp, px.y / ppp);
        self.ctx.egui_is_using_pointer()
            || self.panel_rect.is_some_and(|r| r.contains(pos))
            || self
                .ctx
                .layer_id_at(pos)
                .is_some_and(|l| l.order != egui::Order::Background)
    }

    /// Runs one egui pass building the UI with `build`, uploads texture changes, and returns
    /// the tessellated frame.
    pub fn run(
        &mut self,
        window: &Window,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        mut build: impl FnMut(&mut egui::Ui),
    ) -> GuiFrame {
        let _span = tracing::trace_span!("egui").entered();
        let input = self.state.take_egui_input(window);
        let out = self.ctx.run_ui(input, |ui| build(ui));
        self.state
            .handle_platform_output(window, out.platform_output);
        for id in self.free.drain(..) {
            self.renderer.free_texture(&id);
            if let Some(r) = &mut self.offscreen {
                r.free_texture(&id);
            }
        }
        let mut textures = out.textures_delta;
        for (id, deltas) in textures.set.drain() {
            for delta in &deltas {
                self.renderer.update_texture(device, queue, id, delta);
                if let Some(r) = &mut self.offscreen {
                    r.update_texture(device, queue, id, delta);
                }
            }
        }
        self.free.extend(textures.free.drain());
        let size = window.inner_size();
        GuiFrame {
            jobs: self.ctx.tessellate(out.shapes, out.pixels_per_point),
            screen: egui_wgpu::ScreenDescriptor {
                size_in_pixels: [size.width.max(1), size.height.max(1)],
                pixels_per_point: out.pixels_per_point,
            },
        }
    }

    /// Paints `frame` over `view` (its contents kept) and submits; `offscreen` picks the
    /// second renderer (a view in its format).
    pub fn paint(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        view: &wgpu::TextureView,
        frame: &GuiFrame,
        offscreen: bool,
    ) {
        let _span = tracing::trace_span!("egui_paint", jobs = frame.jobs.len()).entered();
        let renderer = match (&mut self.offscreen, offscreen) {
            (Some(r), true) => r,
            _ => &mut self.renderer,
        };
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("egui"),
        });
        let user = renderer.update_buffers(device, queue, &mut encoder, &frame.jobs, &frame.screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("egui"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            renderer.render(&mut pass, &frame.jobs, &frame.screen);
        }
        queue.submit(user.into_iter().chain([encoder.finish()]));
    }
}
