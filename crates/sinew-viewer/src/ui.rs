//! The viewer's UI state and its egui side panel.
//!
//! [`UiState`] is a plain struct of what the user asked for (skinning method, CPU/GPU, clip,
//! cross-fade, speed, play/pause, a seek request, overlay toggles). Three things edit it: the
//! egui panel ([`panel`]), the keyboard shortcuts, and scripted [`UiAction`]s (`--ui
//! method=cor`); the application applies it to the model once per frame. Keeping the state
//! apart from egui lets a scripted run drive exactly what the panel drives.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use sinew_deform::skin::SkinMethod;

/// The egui panel's background colour (set on the dark theme's `panel_fill`), distinctive so
/// screenshots can find the panel.
pub const PANEL_FILL: egui::Color32 = egui::Color32::from_rgb(30, 34, 44);

/// Width of the side panel in points.
pub const PANEL_WIDTH: f32 = 230.0;

/// A request to move the playing clip's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Seek {
    /// Fraction of the clip's duration, `0..=1`.
    Fraction(f32),
    /// Clip time in seconds.
    Seconds(f32),
}

impl Seek {
    /// Clip time in seconds for a clip of `duration` seconds (clamped to the clip).
    pub fn seconds(self, duration: f32) -> f32 {
        let t = match self {
            Seek::Fraction(f) => f * duration,
            Seek::Seconds(s) => s,
        };
        t.clamp(0.0, duration.max(0.0))
    }
}

/// What the user asked for; the application applies it to the model every frame.
#[derive(Clone, Debug, PartialEq)]
pub struct UiState {
    /// Skinning method of every skinned mesh.
    pub method: SkinMethod,
    /// Deform on the GPU (`false`: the Runtime's CPU Deform set).
    pub gpu: bool,
    /// Clip index to play (`None`: the rest pose).
    pub clip: Option<usize>,
    /// Cross-fade length in seconds when the clip changes (0: cut).
    pub fade: f32,
    /// Playback speed.
    pub speed: f32,
    /// Playing (`false`: paused).
    pub playing: bool,
    /// A pending seek, taken when applied.
    pub seek: Option<Seek>,
    /// Draw the skeleton.
    pub skeleton: bool,
    /// Draw the lattice cage (and allow dragging its points).
    pub lattice: bool,
    /// Draw the image warp's MLS handles (and allow dragging them).
    pub handles: bool,
    /// Show the egui panel.
    pub panel: bool,
    /// A pending reset of the lattice cage and the warp handles, taken when applied.
    pub reset: bool,
    /// A pending reload of the open file, taken when applied.
    pub reload: bool,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            method: SkinMethod::Lbs,
            gpu: true,
            clip: None,
            fade: 0.0,
            speed: 1.0,
            playing: true,
            seek: None,
            skeleton: true,
            lattice: false,
            handles: true,
            panel: true,
            reset: false,
            reload: false,
        }
    }
}

/// Speed range of the slider and the `+`/`-` keys.
pub const SPEED_RANGE: std::ops::RangeInclusive<f32> = 0.05..=8.0;

/// The next skinning method in [`SkinMethod::ALL`] (the `M` key).
pub fn next_method(m: SkinMethod) -> SkinMethod {
    let all = SkinMethod::ALL;
    let i = all.iter().position(|&x| x == m).unwrap_or(0);
    all[(i + 1) % all.len()]
}

/// Upper-case label of a method for the panel (`LBS`, `DQS`, `CoR`).
pub fn method_label(m: SkinMethod) -> &'static str {
    match m {
        SkinMethod::Lbs => "LBS",
        SkinMethod::Dqs => "DQS",
        SkinMethod::Cor => "CoR",
    }
}

/// A clip named by index or by name (resolved against the model when applied).
#[derive(Clone, Debug, PartialEq)]
pub enum ClipRef {
    /// Clip index.
    Index(usize),
    /// Clip name.
    Name(String),
    /// The rest pose (no clip).
    Rest,
}

/// One scripted UI action (`--ui`): the same edits the panel makes, parsed from `NAME=VALUE`.
#[derive(Clone, Debug, PartialEq)]
pub enum UiAction {
    /// `method=lbs|dqs|cor`.
    Method(SkinMethod),
    /// `backend=gpu|cpu`.
    Gpu(bool),
    /// `clip=INDEX|NAME|rest`.
    Clip(ClipRef),
    /// `fade=SECONDS` (cross-fade length for later clip changes).
    Fade(f32),
    /// `speed=X`.
    Speed(f32),
    /// `play` / `pause` (or `play=on|off`).
    Play(bool),
    /// `seek=F` (fraction of the clip, 0..=1) or `seek=Ss` (seconds).
    Seek(Seek),
    /// `skeleton=on|off`.
    Skeleton(bool),
    /// `lattice=on|off`.
    Lattice(bool),
    /// `handles=on|off`.
    Handles(bool),
    /// `panel=on|off`.
    Panel(bool),
    /// `reset` (lattice cage and warp handles).
    Reset,
}

/// Every action name with the values it takes, for error messages and `--help`.
pub const ACTIONS: &str = "method=lbs|dqs|cor, backend=gpu|cpu, clip=INDEX|NAME|rest, fade=SECONDS, \
     speed=X, play, pause, seek=FRACTION|SECONDSs, skeleton=on|off, lattice=on|off, \
     handles=on|off, panel=on|off, reset";

/// Why a `--ui` action did not parse.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UiActionError(pub String);

impl fmt::Display for UiActionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UiActionError {}

fn on_off(name: &str, v: &str) -> Result<bool, UiActionError> {
    match v.to_ascii_lowercase().as_str() {
        "on" | "true" | "1" | "yes" => Ok(true),
        "off" | "false" | "0" | "no" => Ok(false),
        _ => Err(UiActionError(format!(
            "ui action {name}={v:?}: expected on or off"
        ))),
    }
}

/// The value of `name=value`, which must be there and not empty.
fn need<'a>(name: &str, v: Option<&'a str>) -> Result<&'a str, UiActionError> {
    v.filter(|v| !v.is_empty())
        .ok_or_else(|| UiActionError(format!("ui action {name:?} needs a value ({name}=...)")))
}

fn number(name: &str, v: &str) -> Result<f32, UiActionError> {
    v.parse::<f32>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| UiActionError(format!("ui action {name}={v:?}: expected a finite number")))
}

impl FromStr for UiAction {
    type Err = UiActionError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        let (name, value) = match s.split_once('=') {
            Some((n, v)) => (n.trim().to_ascii_lowercase(), Some(v.trim())),
            None => (s.to_ascii_lowercase(), None),
        };
        let need = |v| need(&name, v);
        Ok(match name.as_str() {
            "method" | "skin" => {
                let v = need(value)?;
                let m = SkinMethod::ALL
                    .into_iter()
                    .find(|m| m.name().eq_ignore_ascii_case(v))
                    .ok_or_else(|| {
                        let names: Vec<&str> = SkinMethod::ALL.iter().map(|m| m.name()).collect();
                        UiActionError(format!(
                            "ui action method={v:?}: methods are {}",
                            names.join(", ")
                        ))
                    })?;
                UiAction::Method(m)
            }
            "backend" => match need(value)?.to_ascii_lowercase().as_str() {
                "gpu" => UiAction::Gpu(true),
                "cpu" => UiAction::Gpu(false),
                v => {
                    return Err(UiActionError(format!(
                        "ui action backend={v:?}: expected gpu or cpu"
                    )));
                }
            },
            "clip" => {
                let v = need(value)?;
                UiAction::Clip(if v.eq_ignore_ascii_case("rest") {
                    ClipRef::Rest
                } else if let Ok(i) = v.parse::<usize>() {
                    ClipRef::Index(i)
                } else {
                    ClipRef::Name(v.to_owned())
                })
            }
            "fade" => {
                let f = number(&name, need(value)?)?;
                if f < 0.0 {
                    return Err(UiActionError(format!(
                        "ui action fade={f}: must not be negative"
                    )));
                }
                UiAction::Fade(f)
            }
            "speed" => UiAction::Speed(number(&name, need(value)?)?),
            "play" => UiAction::Play(value.map_or(Ok(true), |v| on_off(&name, v))?),
            "pause" if value.is_none() => UiAction::Play(false),
            "seek" => {
                let v = need(value)?;
                if let Some(secs) = v.strip_suffix('s') {
                    let t = number(&name, secs)?;
                    if t < 0.0 {
                        return Err(UiActionError(format!(
                            "ui action seek={v:?}: seconds must not be negative"
                        )));
                    }
                    UiAction::Seek(Seek::Seconds(t))
                } else {
                    let f = number(&name, v)?;
                    if !(0.0..=1.0).contains(&f) {
                        return Err(UiActionError(format!(
                            "ui action seek={v:?}: a fraction of the clip is within 0..=1 (seconds: seek={v}s)"
                        )));
                    }
                    UiAction::Seek(Seek::Fraction(f))
                }
            }
            "skeleton" => UiAction::Skeleton(on_off(&name, need(value)?)?),
            "lattice" => UiAction::Lattice(on_off(&name, need(value)?)?),
            "handles" => UiAction::Handles(on_off(&name, need(value)?)?),
            "panel" => UiAction::Panel(on_off(&name, need(value)?)?),
            "reset" if value.is_none() => UiAction::Reset,
            _ => {
                return Err(UiActionError(format!(
                    "unknown ui action {s:?}; actions are {ACTIONS}"
                )));
            }
        })
    }
}

/// A [`UiAction`] applied before frame `frame` is drawn (`N:ACTION`; plain `ACTION` is frame 0).
#[derive(Clone, Debug, PartialEq)]
pub struct ScheduledAction {
    /// Frame number (0: the first frame).
    pub frame: u64,
    /// The action.
    pub action: UiAction,
}

impl FromStr for ScheduledAction {
    type Err = UiActionError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.split_once(':') {
            Some((n, a)) => {
                let frame = n.trim().parse::<u64>().map_err(|_| {
                    UiActionError(format!(
                        "ui action {s:?}: {n:?} is not a frame number (FRAME:ACTION)"
                    ))
                })?;
                Ok(Self {
                    frame,
                    action: a.parse()?,
                })
            }
            None => Ok(Self {
                frame: 0,
                action: s.parse()?,
            }),
        }
    }
}

impl UiState {
    /// Applies a scripted action to the state. A clip given by name is resolved by `clip`
    /// (the model's lookup); its error is returned.
    ///
    /// # Errors
    /// An unknown clip (the message from `clip`).
    pub fn apply(
        &mut self,
        action: &UiAction,
        clip: impl FnOnce(&ClipRef) -> anyhow::Result<Option<usize>>,
    ) -> anyhow::Result<()> {
        match action {
            UiAction::Method(m) => self.method = *m,
            UiAction::Gpu(g) => self.gpu = *g,
            UiAction::Clip(c) => self.clip = clip(c)?,
            UiAction::Fade(f) => self.fade = *f,
            UiAction::Speed(s) => self.speed = *s,
            UiAction::Play(p) => self.playing = *p,
            UiAction::Seek(s) => self.seek = Some(*s),
            UiAction::Skeleton(b) => self.skeleton = *b,
            UiAction::Lattice(b) => self.lattice = *b,
            UiAction::Handles(b) => self.handles = *b,
            UiAction::Panel(b) => self.panel = *b,
            UiAction::Reset => self.reset = true,
        }
        Ok(())
    }
}

/// What the panel shows but does not edit (read from the model each frame).
#[derive(Clone, Debug, Default)]
pub struct PanelInfo {
    /// Open file's name, if any.
    pub file: Option<String>,
    /// A warped image is open (not a model).
    pub image: Option<String>,
    /// Clip names and durations (seconds).
    pub clips: Vec<(String, f32)>,
    /// Current clip time, seconds.
    pub time: f32,
    /// The clip fading out (index), during a cross-fade.
    pub fading: Option<usize>,
    /// Weight of the current clip (1 outside a cross-fade).
    pub weight: f32,
    /// Frame time, milliseconds (smoothed).
    pub frame_ms: f32,
    /// Model step (Runtime frame plus GPU dispatch recording), milliseconds.
    pub step_ms: f32,
    /// The Runtime's per-stage times of the last frame.
    pub stages: Vec<(&'static str, Duration)>,
    /// Adapter description.
    pub adapter: String,
    /// Last status message (opened, cannot open).
    pub status: String,
}

/// Keyboard shortcuts, shown in the panel's help section.
pub const SHORTCUTS: &[(&str, &str)] = &[
    ("Space", "play / pause"),
    ("C", "next clip"),
    ("+ / -", "speed"),
    ("M", "LBS / DQS / CoR"),
    ("G", "GPU / CPU"),
    ("K", "skeleton"),
    ("L", "lattice cage"),
    ("W", "warp handles"),
    ("R", "reset cage / handles"),
    ("O", "reload the file"),
    ("H", "hide / show this panel"),
    ("Esc", "quit"),
    ("drag", "orbit, or move a point"),
    ("wheel", "zoom"),
];

/// Sets up an egui context for the viewer: dark theme with [`PANEL_FILL`].
pub fn style(ctx: &egui::Context) {
    ctx.set_theme(egui::Theme::Dark);
    let visuals = egui::Visuals {
        panel_fill: PANEL_FILL,
        ..egui::Visuals::dark()
    };
    ctx.set_visuals_of(egui::Theme::Dark, visuals);
}

/// Draws the side panel, editing `state`; returns the panel's rectangle (points).
pub fn panel(root: &mut egui::Ui, state: &mut UiState, info: &PanelInfo) -> egui::Rect {
    egui::Panel::left("sinew_panel")
        .resizable(false)
        .exact_size(PANEL_WIDTH)
        .show(root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| panel_contents(ui, state, info));
        })
        .response
        .rect
}

fn panel_contents(ui: &mut egui::Ui, state: &mut UiState, info: &PanelInfo) {
    ui.spacing_mut().slider_width = 100.0;
    ui.heading("Sinew viewer");
    match (&info.file, &info.image) {
        (_, Some(img)) => ui.label(format!("image warp: {img}")),
        (Some(f), None) => ui.label(f.as_str()),
        (None, None) => ui.label("drop a glTF or PNG on the window"),
    };
    if !info.status.is_empty() {
        ui.small(info.status.as_str());
    }
    ui.separator();

    if info.image.is_none() && info.file.is_some() {
        ui.strong("Animation");
        let clip_name = |c: Option<usize>| {
            c.and_then(|c| info.clips.get(c))
                .map_or("rest pose".to_owned(), |(n, _)| n.clone())
        };
        egui::ComboBox::from_label("clip")
            .selected_text(clip_name(state.clip))
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut state.clip, None, "rest pose");
                for (i, (name, _)) in info.clips.iter().enumerate() {
                    ui.selectable_value(&mut state.clip, Some(i), format!("{i}: {name}"));
                }
            });
        // Layer weights: the player blends the current clip with the one fading out.
        ui.add(
            egui::ProgressBar::new(state.clip.map_or(0.0, |_| info.weight)).text(format!(
                "{} {:.2}",
                clip_name(state.clip),
                info.weight
            )),
        );
        if let Some(f) = info.fading {
            ui.add(egui::ProgressBar::new(1.0 - info.weight).text(format!(
                "{} {:.2}",
                clip_name(Some(f)),
                1.0 - info.weight
            )));
        }
        let duration = state
            .clip
            .and_then(|c| info.clips.get(c))
            .map_or(0.0, |c| c.1);
        ui.horizontal(|ui| {
            let label = if state.playing { "pause" } else { "play" };
            if ui.button(label).clicked() {
                state.playing = !state.playing;
            }
            let mut t = info.time.clamp(0.0, duration);
            let r = ui.add_enabled(
                duration > 0.0,
                egui::Slider::new(&mut t, 0.0..=duration.max(f32::EPSILON))
                    .suffix(" s")
                    .max_decimals(2),
            );
            // Only the user's scrubbing seeks (a value the slider merely rounded or clamped
            // must not move the clock every frame).
            if r.changed() && (r.dragged() || r.clicked() || r.has_focus()) {
                state.seek = Some(Seek::Seconds(t));
            }
        });
        ui.add(
            egui::Slider::new(&mut state.speed, SPEED_RANGE)
                .logarithmic(true)
                .text("speed"),
        );
        ui.add(
            egui::Slider::new(&mut state.fade, 0.0..=2.0)
                .suffix(" s")
                .text("fade")
                .fixed_decimals(2),
        );
        ui.separator();

        ui.strong("Skinning");
        ui.horizontal(|ui| {
            for m in SkinMethod::ALL {
                ui.radio_value(&mut state.method, m, method_label(m));
            }
        });
    }
    if info.file.is_some() || info.image.is_some() {
        ui.horizontal(|ui| {
            ui.label("deform on");
            ui.radio_value(&mut state.gpu, true, "GPU");
            ui.radio_value(&mut state.gpu, false, "CPU");
        });
        ui.separator();
        ui.strong("Overlays");
        if info.image.is_some() {
            ui.checkbox(&mut state.handles, "warp handles");
        } else {
            ui.checkbox(&mut state.skeleton, "skeleton");
            ui.checkbox(&mut state.lattice, "lattice cage");
        }
        if ui.button("reset cage / handles").clicked() {
            state.reset = true;
        }
        ui.separator();
    }

    ui.strong("Timing");
    egui::Grid::new("timing").num_columns(2).show(ui, |ui| {
        ui.label("frame");
        ui.monospace(format!("{:7.2} ms", info.frame_ms));
        ui.end_row();
        if !info.stages.is_empty() {
            ui.label("model step");
            ui.monospace(format!("{:7.2} ms", info.step_ms));
            ui.end_row();
        }
        for (name, d) in &info.stages {
            ui.label(*name);
            ui.monospace(format!("{:7.3} ms", d.as_secs_f64() * 1e3));
            ui.end_row();
        }
    });
    if !info.adapter.is_empty() {
        ui.small(info.adapter.as_str());
    }
    ui.separator();
    egui::CollapsingHeader::new("Shortcuts").show(ui, |ui| {
        egui::Grid::new("keys").num_columns(2).show(ui, |ui| {
            for (k, what) in SHORTCUTS {
                ui.monospace(*k);
                ui.label(*what);
                ui.end_row();
            }
        });
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<UiAction, UiActionError> {
        s.parse()
    }

    #[test]
    fn methods_parse_by_their_names() {
        for m in SkinMethod::ALL {
            assert_eq!(
                parse(&format!("method={}", m.name())),
                Ok(UiAction::Method(m))
            );
            let upper = format!("METHOD={}", m.name().to_uppercase());
            assert_eq!(parse(&upper), Ok(UiAction::Method(m)));
        }
        let e = parse("method=xyz").unwrap_err().0;
        assert!(e.contains("\"xyz\"") && e.contains("lbs, dqs, cor"), "{e}");
    }

    #[test]
    fn values_parse() {
        assert_eq!(parse("backend=cpu"), Ok(UiAction::Gpu(false)));
        assert_eq!(parse("backend=GPU"), Ok(UiAction::Gpu(true)));
        assert_eq!(parse("clip=1"), Ok(UiAction::Clip(ClipRef::Index(1))));
        assert_eq!(
            parse("clip=Walk"),
            Ok(UiAction::Clip(ClipRef::Name("Walk".into())))
        );
        assert_eq!(parse("clip=rest"), Ok(UiAction::Clip(ClipRef::Rest)));
        assert_eq!(parse("speed=0.5"), Ok(UiAction::Speed(0.5)));
        assert_eq!(parse("fade=0.25"), Ok(UiAction::Fade(0.25)));
        assert_eq!(parse("seek=0.7"), Ok(UiAction::Seek(Seek::Fraction(0.7))));
        assert_eq!(parse("seek=1.5s"), Ok(UiAction::Seek(Seek::Seconds(1.5))));
        assert_eq!(parse("play"), Ok(UiAction::Play(true)));
        assert_eq!(parse("pause"), Ok(UiAction::Play(false)));
        assert_eq!(parse("play=off"), Ok(UiAction::Play(false)));
        assert_eq!(parse(" skeleton = off "), Ok(UiAction::Skeleton(false)));
        assert_eq!(parse("lattice=on"), Ok(UiAction::Lattice(true)));
        assert_eq!(parse("handles=0"), Ok(UiAction::Handles(false)));
        assert_eq!(parse("panel=off"), Ok(UiAction::Panel(false)));
        assert_eq!(parse("reset"), Ok(UiAction::Reset));
    }

    #[test]
    fn bad_actions_name_the_input_and_the_choices() {
        let e = parse("wobble=3").unwrap_err().0;
        assert!(e.contains("\"wobble=3\"") && e.contains(ACTIONS), "{e}");
        for (bad, needle) in [
            ("speed=fast", "finite number"),
            ("speed=NaN", "finite number"),
            ("speed", "needs a value"),
            ("method=", "needs a value"),
            ("seek=1.5", "within 0..=1"),
            ("seek=-1s", "not be negative"),
            ("fade=-0.1", "not be negative"),
            ("backend=tpu", "gpu or cpu"),
            ("skeleton=maybe", "on or off"),
        ] {
            let e = parse(bad).unwrap_err().0;
            assert!(e.contains(needle), "{bad}: {e}");
        }
        // `pause` and `reset` take no value.
        assert!(parse("pause=1").is_err());
        assert!(parse("reset=yes").is_err());
    }

    #[test]
    fn scheduled_actions_take_a_frame_prefix() {
        assert_eq!(
            "12:method=cor".parse::<ScheduledAction>(),
            Ok(ScheduledAction {
                frame: 12,
                action: UiAction::Method(SkinMethod::Cor)
            })
        );
        assert_eq!(
            "seek=0.5".parse::<ScheduledAction>().map(|a| a.frame),
            Ok(0)
        );
        let e = "x:pause".parse::<ScheduledAction>().unwrap_err().0;
        assert!(e.contains("frame number"), "{e}");
        assert!("3:nope".parse::<ScheduledAction>().is_err());
    }

    #[test]
    fn actions_edit_the_state() {
        let mut s = UiState::default();
        let resolve = |_: &ClipRef| -> anyhow::Result<Option<usize>> { Ok(Some(2)) };
        for a in [
            "method=dqs",
            "backend=cpu",
            "clip=Run",
            "speed=0.5",
            "pause",
            "seek=0.25",
            "skeleton=off",
            "lattice=on",
            "panel=off",
            "reset",
        ] {
            s.apply(&parse(a).unwrap(), resolve).unwrap();
        }
        assert_eq!(s.method, SkinMethod::Dqs);
        assert!(!s.gpu && !s.playing && !s.skeleton && s.lattice && !s.panel && s.reset);
        assert_eq!(s.clip, Some(2));
        assert_eq!(s.speed, 0.5);
        assert_eq!(s.seek, Some(Seek::Fraction(0.25)));
        let err = s.apply(&UiAction::Clip(ClipRef::Name("Nope".into())), |_| {
            anyhow::bail!("no clip \"Nope\"")
        });
        assert!(err.is_err());
    }

    #[test]
    fn seek_and_method_helpers() {
        assert_eq!(Seek::Fraction(0.5).seconds(4.0), 2.0);
        assert_eq!(Seek::Seconds(9.0).seconds(4.0), 4.0);
        assert_eq!(next_method(SkinMethod::Lbs), SkinMethod::Dqs);
        assert_eq!(next_method(SkinMethod::Dqs), SkinMethod::Cor);
        assert_eq!(next_method(SkinMethod::Cor), SkinMethod::Lbs);
    }
}
