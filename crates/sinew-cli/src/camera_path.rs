//! `sinew render --camera-path FILE`: the camera follows a keyframed SE(3) path
//! ([`sinew_math::Se3Path`]) and one PNG is written per frame (`OUT_0000.png`, …), the clip
//! playing along from `--time`.
//!
//! The file is JSON:
//! ```json
//! { "interpolation": "spline", "fps": 24, "fov_deg": 45,
//!   "keys": [ { "time": 0.0, "eye": [0, 1, 4], "look_at": [0, 1, 0], "up": [0, 1, 0] },
//!             { "time": 2.0, "position": [3, 1, 0], "rotation": [0, 0.7071, 0, 0.7071] } ] }
//! ```
//! A key is either a camera pose (`position`, and `rotation` as a quaternion `x y z w`; the
//! camera looks down its local −Z with +Y up) or `eye` / `look_at` (/ `up`, default +Y).
//! `interpolation` is `"spline"` (C¹, default) or `"sclerp"`; see [`sinew_math::se3`].

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail, ensure};
use glam::{Mat4, Quat, Vec3};
use serde::Deserialize;
use sinew_math::{DualQuat, Se3Interpolation, Se3Path};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileKey {
    time: f32,
    position: Option<[f32; 3]>,
    rotation: Option<[f32; 4]>,
    eye: Option<[f32; 3]>,
    look_at: Option<[f32; 3]>,
    up: Option<[f32; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    interpolation: Option<String>,
    #[serde(default = "default_fps")]
    fps: f32,
    #[serde(default = "default_fov")]
    fov_deg: f32,
    keys: Vec<FileKey>,
}

fn default_fps() -> f32 {
    24.0
}

fn default_fov() -> f32 {
    45.0
}

/// A camera path loaded from a file.
#[derive(Debug, Clone)]
pub struct CameraPath {
    /// Camera-to-world poses over time.
    pub path: Se3Path,
    /// Frames per second of the written sequence.
    pub fps: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

/// The camera-to-world rotation of a camera at `eye` looking at `at` (local −Z forward,
/// +Y up).
fn look_rotation(eye: Vec3, at: Vec3, up: Vec3) -> Option<Quat> {
    let back = (eye - at).try_normalize()?;
    let right = up.cross(back).try_normalize()?;
    let up = back.cross(right);
    Some(Quat::from_mat3(&glam::Mat3::from_cols(right, up, back)).normalize())
}

impl CameraPath {
    /// Parses the JSON text (see the module docs); `what` names the source in errors.
    ///
    /// # Errors
    /// Malformed JSON, a key with neither or both pose forms, a degenerate look-at, bad
    /// times (via [`Se3Path::new`]), a non-positive fps or field of view.
    pub fn parse(text: &str, what: &str) -> anyhow::Result<Self> {
        let f: File =
            serde_json::from_str(text).with_context(|| format!("{what}: not a camera path"))?;
        let interpolation = match f.interpolation.as_deref() {
            None | Some("spline") => Se3Interpolation::Spline,
            Some("sclerp") => Se3Interpolation::Sclerp,
            Some(o) => bail!("{what}: interpolation {o:?} is neither \"spline\" nor \"sclerp\""),
        };
        ensure!(
            f.fps.is_finite() && f.fps > 0.0 && f.fps <= 1000.0,
            "{what}: fps {} must be in (0, 1000]",
            f.fps
        );
        ensure!(
            f.fov_deg.is_finite() && f.fov_deg > 1.0 && f.fov_deg < 179.0,
            "{what}: fov_deg {} must be in (1, 179)",
            f.fov_deg
        );
        let mut times = Vec::with_capacity(f.keys.len());
        let mut keys = Vec::with_capacity(f.keys.len());
        for (i, k) in f.keys.iter().enumerate() {
            let (r, t) = match (k.position, k.rotation, k.eye, k.look_at) {
                (Some(p), Some(r), None, None) => {
                    let q = Quat::from_array(r);
                    ensure!(
                        q.is_finite() && q.length() > 1e-6,
                        "{what}: key {i}: rotation {r:?} is not a quaternion"
                    );
                    (q.normalize(), Vec3::from(p))
                }
                (None, None, Some(e), Some(a)) => {
                    let up = Vec3::from(k.up.unwrap_or([0.0, 1.0, 0.0]));
                    let (e, a) = (Vec3::from(e), Vec3::from(a));
                    let r = look_rotation(e, a, up).with_context(|| {
                        format!("{what}: key {i}: eye equals look_at or looks along up")
                    })?;
                    (r, e)
                }
                _ => bail!(
                    "{what}: key {i}: give either position + rotation or eye + look_at (+ up)"
                ),
            };
            ensure!(t.is_finite(), "{what}: key {i}: position is not finite");
            times.push(k.time);
            keys.push(DualQuat::from_rotation_translation(r, t));
        }
        let path = Se3Path::new(&times, &keys, interpolation).with_context(|| what.to_string())?;
        Ok(Self {
            path,
            fps: f.fps,
            fov_y: f.fov_deg.to_radians(),
        })
    }

    /// Reads and parses a file.
    ///
    /// # Errors
    /// I/O and those of [`CameraPath::parse`].
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Times of the frames: `start, start + 1/fps, …` up to and including the last key.
    pub fn frame_times(&self) -> Vec<f32> {
        let (a, b) = (self.path.start(), self.path.end());
        let n = ((b - a) * self.fps + 1e-3).floor() as usize + 1;
        (0..n).map(|i| a + i as f32 / self.fps).collect()
    }

    /// The view matrix (world → camera) and eye position at time `t`.
    pub fn view(&self, t: f32) -> (Mat4, Vec3) {
        let pose = self.path.sample(t);
        let eye = pose.translation();
        (pose.to_mat4().inverse(), eye)
    }
}

/// `OUT.png` → `OUT_0007.png`.
pub fn frame_file(output: &Path, frame: usize) -> PathBuf {
    let stem = output
        .file_stem()
        .map_or_else(|| "frame".into(), |s| s.to_string_lossy().into_owned());
    let ext = output
        .extension()
        .map_or_else(|| "png".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_{frame:04}.{ext}"))
}

/// Renders the frame sequence for `sinew render --camera-path` (the hook in `render.rs`).
pub fn render_sequence(
    args: &crate::render::Args,
    path_file: &Path,
    ctx: &sinew_gpu::GpuContext,
    m: &mut sinew_viewer::model::GpuModel,
    clip: Option<usize>,
) -> anyhow::Result<()> {
    use sinew_gpu::{Camera, OffscreenTarget, Renderer, Scene};
    let cam = CameraPath::load(path_file)?;
    let _span = tracing::info_span!("render_camera_path", file = %path_file.display()).entered();
    let (w, h) = args.size;
    let target = OffscreenTarget::new(ctx, w, h)?;
    let mut renderer = Renderer::new(ctx, sinew_gpu::OFFSCREEN_FORMAT);
    let (lo, hi) = m.rest_bounds();
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let times = cam.frame_times();
    let pb = indicatif::ProgressBar::new(times.len() as u64);
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    for (i, &t) in times.iter().enumerate() {
        m.set_pose(ctx, clip, args.time + (t - cam.path.start()))?;
        let (view, eye) = cam.view(t);
        let dist = (eye - (lo + hi) * 0.5).length();
        let near = ((dist - radius) * 0.5).max(radius * 1e-3).max(1e-4);
        let far = dist + radius * 4.0 + 10.0;
        let camera = Camera {
            view,
            proj: glam::camera::rh::proj::directx::perspective(
                cam.fov_y,
                w as f32 / h as f32,
                near,
                far,
            ),
            eye,
        };
        let mut lines = Vec::new();
        if args.skeleton {
            m.skeleton_lines([1.0, 0.8, 0.2, 1.0], &mut lines);
        }
        let meshes = m.draw_meshes([0.8, 0.55, 0.35, 1.0]);
        let mut scene = Scene::new(camera);
        m.dress(&mut scene);
        scene.clear = Some(args.background.clear);
        scene.background = args.background.gradient;
        scene.meshes = &meshes;
        scene.lines = &lines;
        target.render(ctx, &mut renderer, &scene, |_| {});
        let rgba = target.read_rgba(ctx)?;
        let file = frame_file(&args.output, i);
        image::save_buffer(&file, &rgba, w, h, image::ExtendedColorType::Rgba8)
            .with_context(|| format!("writing {}", file.display()))?;
        pb.inc(1);
    }
    pb.finish_and_clear();
    eprintln!(
        "rendered {} frames along {} ({:?}, {} fps) -> {}",
        times.len(),
        path_file.display(),
        cam.path.interpolation(),
        cam.fps,
        frame_file(&args.output, 0).display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"{ "interpolation": "spline", "fps": 10,
        "keys": [ { "time": 0, "eye": [0, 1, 4], "look_at": [0, 1, 0] },
                  { "time": 1, "position": [4, 1, 0], "rotation": [0, 0.70710677, 0, 0.70710677] },
                  { "time": 2.5, "eye": [0, 2, -4], "look_at": [0, 1, 0] } ] }"#;

    #[test]
    fn keys_become_views_that_look_where_asked() {
        let c = CameraPath::parse(FILE, "test").unwrap();
        assert_eq!(c.frame_times().len(), 26);
        // Key 0: eye (0,1,4) looking at (0,1,0): the target is straight ahead (−Z in view).
        let (view, eye) = c.view(0.0);
        assert!(eye.abs_diff_eq(Vec3::new(0.0, 1.0, 4.0), 1e-5));
        let p = view.transform_point3(Vec3::new(0.0, 1.0, 0.0));
        assert!(p.abs_diff_eq(Vec3::new(0.0, 0.0, -4.0), 1e-5), "{p:?}");
        // Key 1: rotated 90° about +Y at (4,1,0): looks down −X, at the origin.
        let (view, _) = c.view(1.0);
        let p = view.transform_point3(Vec3::new(0.0, 1.0, 0.0));
        assert!(p.abs_diff_eq(Vec3::new(0.0, 0.0, -4.0), 1e-5), "{p:?}");
        // In between: a rigid view (orthonormal rotation part).
        let (view, _) = c.view(0.73);
        let r = glam::Mat3::from_mat4(view);
        assert!((r.determinant() - 1.0).abs() < 1e-4);
        assert!((r * r.transpose()).abs_diff_eq(glam::Mat3::IDENTITY, 1e-4));
    }

    #[test]
    fn bad_files_are_errors() {
        assert!(CameraPath::parse("{}", "x").is_err());
        let both = r#"{"keys":[{"time":0,"eye":[0,0,1],"look_at":[0,0,1]}]}"#;
        assert!(CameraPath::parse(both, "x").is_err());
        let unordered = r#"{"keys":[{"time":1,"eye":[0,0,1],"look_at":[0,0,0]},{"time":0,"eye":[0,0,2],"look_at":[0,0,0]}]}"#;
        let e = CameraPath::parse(unordered, "x").unwrap_err();
        assert!(format!("{e:#}").contains("key 1"), "{e:#}");
        assert!(CameraPath::parse(r#"{"interpolation":"cubic","keys":[]}"#, "x").is_err());
    }

    #[test]
    fn frame_files_are_numbered() {
        assert_eq!(
            frame_file(Path::new("out/cam.png"), 7),
            PathBuf::from("out/cam_0007.png")
        );
    }
}
