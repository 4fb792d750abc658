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
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        Self::with_instance(instance, None)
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

/// True when [`REQUIRE_GPU_ENV`] is set to `1`.
pub fn require_gpu() -> bool {
    std::env::var(REQUIRE_GPU_ENV).is_ok_and(|v| v == "1")
}
