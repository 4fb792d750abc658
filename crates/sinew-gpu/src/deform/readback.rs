//! Reading deformed vertices back from the GPU (tests, baking, screenshots).

use bytemuck::Pod;
use glam::{Vec3, Vec4};

use super::{DeformBatch, GpuVertex};
use crate::{GpuContext, GpuError};

impl DeformBatch {
    /// Reads an instance's deformed positions and normals back (for tests and baking only:
    /// this waits for the GPU).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch, [`GpuError::Readback`] when mapping fails.
    pub fn read_back(
        &self,
        ctx: &GpuContext,
        instance: usize,
    ) -> Result<(Vec<Vec3>, Vec<Vec3>), GpuError> {
        let r = self.info(instance)?.vertices.clone();
        let verts: Vec<GpuVertex> = read_buffer(
            ctx,
            &self.output,
            r.start as u64 * 32,
            (r.end - r.start) as u64 * 32,
            "deformed vertices",
        )?;
        Ok((
            verts
                .iter()
                .map(|v| Vec3::new(v.position[0], v.position[1], v.position[2]))
                .collect(),
            verts
                .iter()
                .map(|v| Vec3::new(v.normal[0], v.normal[1], v.normal[2]))
                .collect(),
        ))
    }
}

impl DeformBatch {
    /// Reads an instance's deformed tangents back (xyz, handedness w; tests and baking only:
    /// this waits for the GPU).
    ///
    /// # Errors
    /// [`GpuError::Invalid`] for an instance outside the batch or one without tangents,
    /// [`GpuError::Readback`] when mapping fails.
    pub fn read_back_tangents(
        &self,
        ctx: &GpuContext,
        instance: usize,
    ) -> Result<Vec<Vec4>, GpuError> {
        let info = self.info(instance)?;
        let (Some(offset), true) = (self.tangent_offset(), info.tangents) else {
            return Err(GpuError::Invalid(format!(
                "instance {instance} has no tangents in this batch"
            )));
        };
        let r = info.vertices.clone();
        let t: Vec<[f32; 4]> = read_buffer(
            ctx,
            &self.output,
            offset + r.start as u64 * 16,
            (r.end - r.start) as u64 * 16,
            "deformed tangents",
        )?;
        Ok(t.into_iter().map(Vec4::from).collect())
    }
}

/// Copies `size` bytes of `buffer` from `offset` into a mappable buffer, waits, and returns them
/// as `T`s (for tests, baking and screenshots).
///
/// # Errors
/// [`GpuError::Readback`] when mapping fails.
pub fn read_buffer<T: Pod>(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    offset: u64,
    size: u64,
    what: &'static str,
) -> Result<Vec<T>, GpuError> {
    if size == 0 {
        return Ok(Vec::new());
    }
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(buffer, offset, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    map_and_read(ctx, &staging, what)
}

/// Maps a `MAP_READ` buffer, waits and copies its contents out.
pub(crate) fn map_and_read<T: Pod>(
    ctx: &GpuContext,
    staging: &wgpu::Buffer,
    what: &'static str,
) -> Result<Vec<T>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    staging.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Readback {
            what,
            reason: e.to_string(),
        })?;
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            return Err(GpuError::Readback {
                what,
                reason: e.to_string(),
            });
        }
        Err(e) => {
            return Err(GpuError::Readback {
                what,
                reason: e.to_string(),
            });
        }
    }
    let out = {
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback {
                what,
                reason: e.to_string(),
            })?;
        bytemuck::cast_slice::<u8, T>(&view).to_vec()
    };
    staging.unmap();
    Ok(out)
}

/// The bytes of a vertex slice (for uploading CPU-deformed vertices into a vertex buffer).
pub fn vertex_bytes(v: &[GpuVertex]) -> &[u8] {
    bytemuck::cast_slice(v)
}
