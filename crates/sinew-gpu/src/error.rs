//! The crate's error type.

/// Errors of the GPU path.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No wgpu adapter: there is no GPU driver, or no software Vulkan.
    #[error(
        "no GPU adapter found ({0}); install a GPU driver, or Mesa's software Vulkan \
         (`apt-get install mesa-vulkan-drivers` on Debian/Ubuntu), which wgpu finds without setup"
    )]
    NoAdapter(String),
    /// The adapter could not create a device, or the device was lost.
    #[error("GPU device error: {0}")]
    Device(String),
    /// Reading a buffer or texture back to the CPU failed.
    #[error("GPU readback of {what} failed: {reason}")]
    Readback {
        /// What was being read.
        what: &'static str,
        /// Why it failed.
        reason: String,
    },
    /// Input that a batch or renderer cannot take (lengths, indices, sizes).
    #[error("invalid GPU input: {0}")]
    Invalid(String),
}
