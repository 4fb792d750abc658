//! Cameras: view and projection of a frame, and an orbit camera around a target.

use glam::{Mat4, Vec3};

/// View and projection of a frame.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// World → view.
    pub view: Mat4,
    /// View → clip (wgpu depth range 0..1).
    pub proj: Mat4,
    /// Eye position (for two-sided lighting).
    pub eye: Vec3,
}

impl Camera {
    /// World → clip.
    pub fn view_proj(&self) -> Mat4 {
        self.proj * self.view
    }

    /// A 2D camera mapping pixel coordinates `(0, 0)..(width, height)` (y down) to the target.
    pub fn pixels(width: f32, height: f32) -> Self {
        Self {
            view: Mat4::IDENTITY,
            proj: glam::camera::rh::proj::directx::orthographic(0.0, width, height, 0.0, -1.0, 1.0),
            eye: Vec3::new(width * 0.5, height * 0.5, 10.0),
        }
    }

    /// Projects a world point to pixel coordinates of a `width × height` target (y down);
    /// `None` behind the camera.
    pub fn project(&self, p: Vec3, width: f32, height: f32) -> Option<(f32, f32)> {
        let c = self.view_proj() * p.extend(1.0);
        if c.w <= 1e-6 {
            return None;
        }
        let ndc = c.truncate() / c.w;
        Some(((ndc.x * 0.5 + 0.5) * width, (0.5 - ndc.y * 0.5) * height))
    }
}

/// Orbit camera around a target: yaw about +Y, pitch above the horizon, distance.
#[derive(Clone, Copy, Debug)]
pub struct OrbitCamera {
    /// Point looked at.
    pub target: Vec3,
    /// Distance from the target.
    pub distance: f32,
    /// Rotation about +Y, radians.
    pub yaw: f32,
    /// Elevation, radians (clamped to ±1.5).
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// A camera that frames the box `min..max` from the front (+Z), slightly above.
    pub fn framing(min: Vec3, max: Vec3) -> Self {
        let radius = ((max - min).length() * 0.5).max(1e-3);
        let fov_y = 45f32.to_radians();
        Self {
            target: (min + max) * 0.5,
            distance: radius / (fov_y * 0.5).sin() * 1.05,
            yaw: 0.0,
            pitch: 0.25,
            fov_y,
        }
    }

    /// Rotates by mouse-like deltas (radians).
    pub fn orbit(&mut self, d_yaw: f32, d_pitch: f32) {
        self.yaw += d_yaw;
        self.pitch = (self.pitch + d_pitch).clamp(-1.5, 1.5);
    }

    /// Multiplies the distance by `factor` (zoom).
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance * factor).max(1e-3);
    }

    /// Eye position.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(sy * cp, sp, cy * cp)
    }

    /// The camera for a target of the given aspect ratio (width / height).
    pub fn camera(&self, aspect: f32) -> Camera {
        let eye = self.eye();
        let near = (self.distance * 0.01).max(1e-4);
        Camera {
            view: glam::camera::rh::view::look_at_mat4(eye, self.target, Vec3::Y),
            proj: glam::camera::rh::proj::directx::perspective(
                self.fov_y,
                aspect.max(1e-3),
                near,
                self.distance * 10.0 + 10.0,
            ),
            eye,
        }
    }
}
