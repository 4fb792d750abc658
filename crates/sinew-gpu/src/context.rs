//! Adapter and device setup. A missing adapter is an ordinary situation: it is reported as
//! [`GpuError::NoAdapter`] with a message that says how to get one, never as a panic.

use crate::GpuError;

/// Environment variable that turns a missing adapter into a test failure (CI sets it to `1`).
pub const REQUIRE_GPU_ENV: &str = "SINEW_REQUIRE_GPU";

/// A wgpu instance, adapter, device and queue, plus a description of the adapter.
pub struct GpuContext {
    /// The wgpu instance (kept so surfaces can be created from it).
    pub instance: wgpu::Instance,
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// The logical device.
    pub device: wgpu::Device,
    /// The device's queue.
    pub queue: wgpu::Queue,
    /// Adapter name, backend and driver, as wgpu reports them.
    pub info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// Opens the best adapter available (any backend, software ones included) without a surface.
    ///
    /// # Errors
    /// [`GpuError::NoAdapter`] when no adapter exists, [`GpuError::Device`] when the adapter
    /// refuses to create a device.
    pub fn new() -> Result<Self, GpuError> {
        let desc = quiet_backends(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let primary_only = desc.backends == wgpu::Backends::PRIMARY;
        match Self::with_instance(wgpu::Instance::new(desc), None) {
            Err(GpuError::NoAdapter(_)) if primary_only => {
                // No Vulkan / Metal / DX12 adapter: try GL (noisier to probe, so second).
                let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
                desc.backends = wgpu::Backends::SECONDARY;
                Self::with_instance(wgpu::Instance::new(desc), None)
            }
            other => other,
        }
    }

    /// Opens an adapter on `instance` that can present to `surface` (when given).
    ///
    /// # Errors
    /// As [`GpuContext::new`].
    pub fn with_instance(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, GpuError> {
        let _span = tracing::info_span!("gpu_context").entered();
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: surface,
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        // Ask for what the adapter offers: the batches size their buffers to the data, and
        // large batches need more than the WebGPU default binding size.
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("sinew"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        tracing::info!(adapter = %info.name, backend = ?info.backend, "GPU adapter opened");
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
            info,
        })
    }

    /// One line naming the adapter, its type, backend and driver (for reports and benchmarks).
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            self.info.name,
            self.info.device_type,
            self.info.backend,
            self.info.driver,
            self.info.driver_info
        )
    }

    /// Context for tests: `Some` when an adapter exists; otherwise prints that `what` is skipped
    /// and returns `None`, or panics when [`REQUIRE_GPU_ENV`] is `1` (CI with a software GPU).
    pub fn for_tests(what: &str) -> Option<Self> {
        match Self::new() {
            Ok(ctx) => Some(ctx),
            Err(e) => {
                if require_gpu() {
                    panic!("{REQUIRE_GPU_ENV}=1 but no GPU adapter: {e}");
                }
                eprintln!("skipped {what}: {e}");
                None
            }
        }
    }

    /// Waits until all submitted work has finished.
    ///
    /// # Errors
    /// [`GpuError::Device`] when the device was lost or the wait timed out.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| GpuError::Device(e.to_string()))
    }
}

/// Makes adapter probing quiet on a normal headless or X11 start, and returns `desc` with the
/// backends to probe first.
///
/// Two things printed alarming lines before: Mesa's Vulkan device-select layer connects to
/// Wayland to find the default GPU, and libwayland prints `error: XDG_RUNTIME_DIR is invalid or
/// not set in the environment.` when there is no session at all; and probing the GL backend
/// next to Vulkan logs EGL driver errors. So: without a Wayland display or a runtime dir
/// (headless: no compositor to ask) the layer is switched off (`NODEVICE_SELECT=1`, unless
/// the user set it; wgpu enumerates and ranks adapters itself), and when `WGPU_BACKEND` does not
/// choose the backends, only the primary ones (Vulkan, Metal, DX12) are probed;
/// [`GpuContext::new`] falls back to GL when they give no adapter.
pub fn quiet_backends(mut desc: wgpu::InstanceDescriptor) -> wgpu::InstanceDescriptor {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let session = std::env::var_os("WAYLAND_DISPLAY").is_some()
            || std::env::var_os("XDG_RUNTIME_DIR").is_some();
        if !session && std::env::var_os("NODEVICE_SELECT").is_none() {
            // SAFETY: set once (`Once`), before this process creates its first wgpu instance
            // (the Vulkan loader reads it then); Sinew's own threads do not read or write the
            // environment while a GPU context is being opened.
            unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
            tracing::debug!("no Wayland session: Mesa's device-select layer disabled");
        }
    });
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = wgpu::Backends::PRIMARY;
    }
    desc
}

/// True when [`REQUIRE_GPU_ENV`] is set to `1`.
pub fn require_gpu() -> bool {
    std::env::var(REQUIRE_GPU_ENV).is_ok_and(|v| v == "1")
}
