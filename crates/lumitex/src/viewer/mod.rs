//! The interactive viewer (`lumitex viewer`): a scene, or a bare light field, rendered
//! live by the same renderer as `lumitex render`, flown around with an [`Orbit`] camera.
//! This module is the viewer's model — what is shown and how each [`Action`] changes it,
//! the adaptive resolution, the HUD and the scripts — with no window in it: the binary
//! owns the window, turns mouse and keys into actions and blits [`hud::pack`]ed frames.
//!
//! A screenshot is the offline render at the viewer's camera and time, at the scene's
//! own size and sampling: with the scene's look (no toggles changed) it is the frame
//! `lumitex render` writes once the printed [`Viewer::camera_table`] replaces the
//! scene's `[camera]`, byte for byte (tested under a virtual display).

pub mod hud;
pub mod orbit;
pub mod script;

use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::lightfield::{Camera, Filter, LightField};
use crate::scene::render::{Prepared, ViewSettings};
use crate::scene::Mode;
use crate::texture::{FrameStats, Lod};

pub use orbit::Orbit;

/// Something the user (or a script) does.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Orbit by (yaw, pitch) degrees.
    Orbit(f32, f32),
    /// Pan by (right, up) view heights.
    Pan(f32, f32),
    /// Distance × factor.
    Zoom(f32),
    /// Turn the lights by (yaw, pitch) degrees about the up axis and the view's right.
    TurnLight(f32, f32),
    /// Back to the scene's own camera (which follows its path over time).
    ResetCamera,
    Play(bool),
    TogglePlay,
    /// Seconds.
    SetTime(f32),
    /// Time = frame / fps: the time `lumitex render` gives that frame.
    SetFrame(u32),
    /// By whole frames from the nearest frame.
    Step(i32),
    /// Wind amplitude and speed factors (1, 1: the scene's).
    SetWind(f32, f32),
    /// Multiply the wind's amplitude by the factor.
    WindAmplitude(f32),
    /// Multiply the wind's speed by the factor.
    WindSpeed(f32),
    Toggle(Toggle),
    SetFilter(Filter),
    CycleFilter,
    SetLod(Lod),
    CycleLod,
    /// Write a screenshot (to the given file, or the next free `screenshot_NNNN.png`).
    Screenshot(Option<PathBuf>),
    /// Write the frame the window shows (handled by the window's owner).
    Grab(PathBuf),
    PrintCamera,
    /// Keep showing frames for this many seconds (scripts).
    Wait(f32),
    /// From here the script's actions count as a user's drag (on) or no longer (off): the
    /// view is moving, rendered smaller ([`Adaptive`]), until a quarter of a second after
    /// the last of them, as after a mouse's; off ends it at once (scripts).
    Drag(bool),
    Quit,
}

/// On/off switches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Toggle {
    /// Grafted silhouettes (4.4).
    Silhouettes,
    /// Ray classes (Fig 4.9) instead of the texture.
    Classes,
    /// The surface without its light texture.
    Untextured,
    /// The text over the picture.
    Hud,
    /// The real-time path ([`ViewSettings::fast`]) for every object it renders.
    Fast,
}

/// What an action asks of the window's owner.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// The view changed: render a new frame.
    Redraw,
    /// Nothing to show differently.
    None,
    Quit,
    Wait(f32),
    /// Scripted actions count as a drag (true) or not (false).
    Drag(bool),
    /// A screenshot was written there.
    Wrote(PathBuf),
    /// Write the shown frame there.
    Grab(PathBuf),
    /// Print this (the camera as a scene-file table).
    Print(String),
}

/// What the viewer shows.
pub enum Source<'a> {
    /// A prepared scene (fields loaded, surfaces built).
    Scene(&'a Prepared<'a>),
    /// A bare light field, viewed as `lumitex view` does (transparent where no slab is
    /// met; the window shows that as black).
    Field {
        field: &'a LightField,
        viewer: crate::lightfield::Viewer<'a>,
        set: Option<crate::relight::LightSet>,
        /// The camera the view starts from.
        home: Camera,
    },
}

impl<'a> Source<'a> {
    /// A bare light field, looked at from above its focal (UV) plane's centre, on the side
    /// of its camera (ST) plane, far enough to see the whole plane in a 40° view.
    pub fn field(path: &Path, field: &'a LightField) -> Result<Source<'a>> {
        let set = crate::relight::light_set(field)
            .map_err(|e| Error::format(path, "relight", e.to_string()))?;
        let slab = field
            .slabs
            .first()
            .ok_or_else(|| Error::format(path, "slabs", "the light field has no slab"))?;
        let uv = &slab.geometry.uv;
        let centre = uv.centre();
        let mut n = uv.normal().normalize_or(Vec3::Z);
        let st = slab.geometry.st.centre();
        if !slab.geometry.st.at_infinity() && n.dot(st - centre) < 0.0 {
            n = -n;
        }
        let size = uv.edge_a.length().max(uv.edge_b.length()).max(1e-6);
        let up = uv.edge_b.normalize_or(Vec3::Y);
        let home = Camera {
            eye: centre + n * (size * 1.6),
            look_at: centre,
            up: if up.cross(n).length() > 1e-3 {
                up
            } else {
                Vec3::Y
            },
            fov_deg: 40.0,
            width: 512,
            height: 512,
        };
        Ok(Source::Field {
            field,
            // Many frames: the linear sample copies pay for themselves.
            viewer: crate::lightfield::Viewer::new(field),
            set,
            home,
        })
    }
}

/// A frame's size as a fraction of the window's along each side, in eighths: from
/// [`Scale::FULL`] (8/8) down to [`Scale::COARSEST`] (1/8), the steps
/// [`Adaptive`] chooses among. Steps of an eighth near full size (7/8 has 77 % of the
/// pixels, 3/4 56 %) let a moving view keep most of its detail when the full frame only
/// just misses the budget, where halving the sides would keep a quarter.
///
/// ```
/// use lumitex::viewer::Scale;
/// assert_eq!(Scale::FULL.of(640, 480), (640, 480));
/// assert_eq!(Scale::new(6).of(640, 480), (480, 360));
/// assert_eq!(Scale::new(6).to_string(), "3/4");
/// assert_eq!(Scale::COARSEST.of(100, 60), (13, 8)); // rounded up
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Scale(u32);

impl Scale {
    /// The window's own size.
    pub const FULL: Scale = Scale(8);
    /// An eighth of the window along each side.
    pub const COARSEST: Scale = Scale(1);

    /// `eighths`/8 of the window along each side, clamped to 1..=8.
    pub fn new(eighths: u32) -> Scale {
        Scale(eighths.clamp(1, 8))
    }

    /// Eighths of the window along each side.
    pub fn eighths(self) -> u32 {
        self.0
    }

    /// The fraction of the window along each side.
    pub fn factor(self) -> f64 {
        f64::from(self.0) / 8.0
    }

    pub fn is_full(self) -> bool {
        self == Scale::FULL
    }

    /// The frame size for a `width` × `height` window (each side rounded up).
    pub fn of(self, width: u32, height: u32) -> (u32, u32) {
        let side = |n: u32| ((u64::from(n) * u64::from(self.0)).div_ceil(8) as u32).max(1);
        (side(width), side(height))
    }
}

impl std::fmt::Display for Scale {
    /// The fraction in lowest terms: `1`, `7/8`, `3/4`, … `1/8`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let g = [8, 4, 2, 1]
            .into_iter()
            .find(|g| self.0 % g == 0)
            .unwrap_or(1);
        match (self.0 / g, 8 / g) {
            (n, 1) => write!(f, "{n}"),
            (n, d) => write!(f, "{n}/{d}"),
        }
    }
}

/// Chooses the resolution of frames while the view moves: the largest [`Scale`] of the
/// window whose predicted render time fits the budget; the full resolution once still.
/// A frame's cost per pixel is kept for each scale it was measured at (small frames cost
/// more a pixel: the per-frame work is shared by fewer), an unmeasured scale predicted
/// from the nearest measured one, and every scale's drifting towards the latest
/// measurement (so one measured before the scene got cheaper or dearer is not trusted
/// for ever). A frame of the last one's camera and size reuses its trace (thesis Table
/// 5's pass 1: [`crate::texture::render::TraceReuse`]) — the wind playing with the view
/// at rest —, so while the camera rests every size is predicted from what such frames
/// cost (a new size traces once, then reuses): the demo keeps its full size while it
/// plays instead of halving it for a trace it does not make.
#[derive(Clone, Copy, Debug)]
pub struct Adaptive {
    /// Frame time to stay within while moving, ms.
    pub budget_ms: f64,
    /// Running estimates of the cost of one pixel, ms, by scale (eighths − 1), of frames
    /// that trace afresh …
    traced: [Option<f64>; 8],
    /// … and of frames that reuse the last frame's trace (measured, or a traced frame's
    /// time less its trace).
    reused: [Option<f64>; 8],
}

/// How far an [`Adaptive`] estimate of another scale moves towards each new measurement.
const DRIFT: f64 = 0.25;

impl Adaptive {
    pub fn new(budget_ms: f64) -> Adaptive {
        Adaptive {
            budget_ms,
            traced: [None; 8],
            reused: [None; 8],
        }
    }

    /// The scale of the next frame of a `width` × `height` view; `at_rest`: the camera
    /// has not moved since the last frame (only the time or nothing changed), so frames
    /// reuse their trace.
    pub fn scale(&self, moving: bool, width: u32, height: u32, at_rest: bool) -> Scale {
        if !moving || self.traced.iter().all(Option::is_none) {
            return Scale::FULL;
        }
        let table = if at_rest && self.reused.iter().any(Option::is_some) {
            &self.reused
        } else {
            &self.traced
        };
        (1..=8)
            .rev()
            .map(Scale)
            .find(|&s| {
                let (w, h) = s.of(width, height);
                f64::from(w) * f64::from(h) * per_pixel(table, s) <= self.budget_ms
            })
            .unwrap_or(Scale::COARSEST)
    }

    /// Records that a frame at `scale` of `pixels` took `ms`, of which `trace_ms`
    /// tracing, or reusing the last frame's trace (`reused`): running means that follow
    /// changes quickly.
    pub fn record(&mut self, scale: Scale, pixels: u64, ms: f64, trace_ms: f64, reused: bool) {
        if pixels == 0 || !ms.is_finite() {
            return;
        }
        let px = pixels as f64;
        if reused {
            see(&mut self.reused, scale, ms / px);
            return;
        }
        see(&mut self.traced, scale, ms / px);
        if trace_ms.is_finite() && (0.0..=ms).contains(&trace_ms) {
            see(&mut self.reused, scale, (ms - trace_ms) / px);
        }
    }
}

/// [`Adaptive`]'s estimate at `s`: its own, else the nearest measured scale's (0 when
/// none is).
fn per_pixel(table: &[Option<f64>; 8], s: Scale) -> f64 {
    (1..=8u32)
        .filter_map(|k| table[k as usize - 1].map(|c| (k.abs_diff(s.0), c)))
        .min_by_key(|&(d, _)| d)
        .map_or(0.0, |(_, c)| c)
}

/// A measurement `c` at scale `s`: that scale's running mean moves half way to it, every
/// other measured scale's by [`DRIFT`].
fn see(table: &mut [Option<f64>; 8], s: Scale, c: f64) {
    for (k, e) in table.iter_mut().enumerate() {
        let w = if k + 1 == s.0 as usize { 0.5 } else { DRIFT };
        *e = match *e {
            Some(old) => Some(old + w * (c - old)),
            None if k + 1 == s.0 as usize => Some(c),
            None => None,
        };
    }
}

/// The viewer's state over a [`Source`].
pub struct Viewer<'a> {
    source: Source<'a>,
    /// The full-resolution frame size the window shows.
    pub size: (u32, u32),
    pub time: f32,
    pub playing: bool,
    pub settings: ViewSettings,
    pub hud: bool,
    /// `None`: the scene's own camera at the current time.
    orbit: Option<Orbit>,
    /// Where screenshots without a name go.
    screenshots: PathBuf,
    /// Frame rate and range of the scene (24 and 0..1 for a bare field).
    fps: f32,
    frames: crate::frames::FrameRange,
    /// The camera of the last frame rendered: with the real-time path on, a frame from
    /// the same camera again goes the exact way, which reuses its trace from then on.
    last_camera: std::cell::Cell<Option<crate::lightfield::Camera>>,
}

const FILTERS: [Filter; 4] = [
    Filter::Quadrilinear,
    Filter::Nearest,
    Filter::Uv,
    Filter::St,
];

impl<'a> Viewer<'a> {
    /// A viewer of `source` showing `size` frames, writing unnamed screenshots into
    /// `screenshots`.
    pub fn new(source: Source<'a>, size: (u32, u32), screenshots: PathBuf) -> Result<Self> {
        crate::texture::render::check_frame_size(size.0, size.1)?;
        let (fps, frames) = match &source {
            Source::Scene(p) => (p.scene.output.fps, p.scene.output.frames),
            Source::Field { .. } => (24.0, crate::frames::FrameRange { start: 0, end: 1 }),
        };
        let time = frames.start as f32 / fps;
        Ok(Viewer {
            source,
            size,
            time,
            playing: false,
            settings: ViewSettings::default(),
            hud: true,
            orbit: None,
            screenshots,
            fps,
            frames,
            last_camera: Default::default(),
        })
    }

    /// The camera at `width` × `height`: the orbit's once the user moved it, else the
    /// scene's at the current time (the bare field's starting view).
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        if let Some(o) = &self.orbit {
            return o.camera(width, height);
        }
        let mut c = match &self.source {
            Source::Scene(p) => p.scene.camera_at(self.time),
            Source::Field { home, .. } => *home,
        };
        c.width = width;
        c.height = height;
        c
    }

    /// The size a screenshot is rendered at (before N×N sampling): the scene's, or the
    /// window's for a bare field.
    pub fn screenshot_size(&self) -> (u32, u32) {
        match &self.source {
            Source::Scene(p) => {
                let (w, h, _) = p.size();
                (w, h)
            }
            Source::Field { .. } => self.size,
        }
    }

    fn orbit_mut(&mut self) -> &mut Orbit {
        let start = Orbit::from_camera(&self.camera(self.size.0, self.size.1));
        self.orbit.get_or_insert(start)
    }

    /// The nearest whole frame to the current time.
    pub fn frame_number(&self) -> f32 {
        self.time * self.fps
    }

    /// Advances time by `dt` seconds while playing, looping over the scene's frames.
    /// Returns whether the view changed.
    pub fn advance(&mut self, dt: f32) -> bool {
        if !self.playing || !dt.is_finite() || dt <= 0.0 {
            return false;
        }
        let (a, b) = (
            self.frames.start as f32 / self.fps,
            self.frames.end as f32 / self.fps,
        );
        self.time += dt;
        if self.time >= b || self.time < a {
            self.time = a + (self.time - a).rem_euclid((b - a).max(1e-6));
        }
        true
    }

    /// Applies an action.
    pub fn apply(&mut self, action: &Action) -> Result<Effect> {
        let scene_lod = self.scene_lod();
        let s = &mut self.settings;
        match action {
            Action::Orbit(y, p) => self.orbit_mut().rotate(*y, *p),
            Action::Pan(r, u) => self.orbit_mut().pan(*r, *u),
            Action::Zoom(f) => self.orbit_mut().zoom(*f),
            Action::TurnLight(y, p) => {
                let cam = self.camera(self.size.0, self.size.1);
                let fwd = (cam.look_at - cam.eye).normalize_or(-Vec3::Z);
                let right = fwd.cross(cam.up).normalize_or(Vec3::X);
                let up = cam.up.normalize_or(Vec3::Y);
                let turn = Quat::from_axis_angle(up, y.to_radians())
                    * Quat::from_axis_angle(right, -p.to_radians());
                self.settings.light_turn = (turn * self.settings.light_turn).normalize();
            }
            Action::ResetCamera => self.orbit = None,
            Action::Play(on) => self.playing = *on,
            Action::TogglePlay => self.playing = !self.playing,
            Action::SetTime(t) => {
                self.time = *t;
                self.playing = false;
            }
            Action::SetFrame(f) => {
                // The formula of `Prepared::render_frame`, for identical times.
                self.time = *f as f32 / self.fps;
                self.playing = false;
            }
            Action::Step(k) => {
                let first = self.frames.start as i64;
                let last = (self.frames.end as i64 - 1).max(first);
                let f = (self.frame_number().round() as i64 + *k as i64).clamp(first, last);
                self.time = f as f32 / self.fps;
                self.playing = false;
            }
            Action::SetWind(a, v) => {
                s.wind_amplitude = *a;
                s.wind_speed = *v;
            }
            Action::WindAmplitude(f) => s.wind_amplitude = (s.wind_amplitude * f).clamp(0.0, 64.0),
            Action::WindSpeed(f) => s.wind_speed = (s.wind_speed * f).clamp(1.0 / 64.0, 64.0),
            Action::Toggle(t) => match t {
                Toggle::Silhouettes => s.silhouettes = !s.silhouettes,
                Toggle::Classes => s.mode = toggled(s.mode, Mode::Classes),
                Toggle::Untextured => s.mode = toggled(s.mode, Mode::Untextured),
                Toggle::Hud => self.hud = !self.hud,
                Toggle::Fast => s.fast = !s.fast,
            },
            Action::SetFilter(f) => s.filter = Some(*f),
            Action::CycleFilter => {
                let now = s.filter.unwrap_or(Filter::Quadrilinear);
                let i = FILTERS.iter().position(|&f| f == now).unwrap_or(0);
                s.filter = Some(FILTERS[(i + 1) % FILTERS.len()]);
            }
            Action::SetLod(l) => s.lod = Some(*l),
            Action::CycleLod => {
                s.lod = Some(match s.lod.unwrap_or(scene_lod) {
                    Lod::Off => Lod::On,
                    Lod::On => Lod::Full,
                    Lod::Full => Lod::Off,
                })
            }
            Action::Screenshot(path) => return self.screenshot(path.clone()).map(Effect::Wrote),
            Action::Grab(p) => return Ok(Effect::Grab(p.clone())),
            Action::PrintCamera => return Ok(Effect::Print(self.camera_table())),
            Action::Wait(t) => return Ok(Effect::Wait(*t)),
            Action::Drag(on) => return Ok(Effect::Drag(*on)),
            Action::Quit => return Ok(Effect::Quit),
        }
        Ok(Effect::Redraw)
    }

    fn scene_lod(&self) -> Lod {
        match &self.source {
            Source::Scene(p) => p.scene.output.lod,
            Source::Field { .. } => Lod::Off,
        }
    }

    /// Renders the view at `scale` of the window's size (one sample per pixel).
    pub fn render(&self, scale: Scale) -> Result<(Frame, FrameStats)> {
        let (w, h) = scale.of(self.size.0, self.size.1);
        self.render_at(w, h, Some(1))
    }

    fn render_at(&self, w: u32, h: u32, spp: Option<u32>) -> Result<(Frame, FrameStats)> {
        let camera = self.camera(w, h);
        // The real-time path while the camera moves; once it rests (the same camera
        // twice) the exact path, whose frames then reuse their trace — the wind playing
        // at rest costs less that way than rasterising afresh.
        let still = self.last_camera.replace(Some(camera)) == Some(camera);
        match &self.source {
            Source::Scene(p) => p.render_view_with(
                camera,
                self.time,
                &ViewSettings {
                    size: Some((w, h)),
                    spp,
                    fast: self.settings.fast && !still,
                    ..self.settings
                },
            ),
            Source::Field { viewer, set, .. } => {
                let t = std::time::Instant::now();
                let light = (self.settings.light_turn != Quat::IDENTITY).then(|| {
                    self.settings.light_turn * crate::author::patch::Lighting::default().to_light
                });
                let filter = self.settings.filter.unwrap_or_default();
                let frame = crate::app::field_view(viewer, set.as_ref(), &camera, filter, light)?;
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let stats = FrameStats {
                    width: w,
                    height: h,
                    threads: rayon::current_num_threads(),
                    lookup_ms: ms,
                    total_ms: ms,
                    ..FrameStats::default()
                };
                Ok((frame, stats))
            }
        }
    }

    /// Writes the offline render at this camera and time (the scene's size and
    /// sampling; the current toggles) to `path`, or to the next free
    /// `screenshot_NNNN.png` in the screenshot folder. Returns the file written.
    pub fn screenshot(&self, path: Option<PathBuf>) -> Result<PathBuf> {
        let path = match path {
            Some(p) => p,
            None => next_free(&self.screenshots)?,
        };
        crate::output::check_extension(&path, &["png"])?;
        let (w, h) = self.screenshot_size();
        let frame = match &self.source {
            Source::Scene(p) => {
                p.render_view_with(self.camera(w, h), self.time, &self.settings)?
                    .0
            }
            Source::Field { .. } => self.render_at(w, h, None)?.0,
        };
        crate::output::save_png(&path, &frame)?;
        Ok(path)
    }

    /// The camera as a scene file's `[camera]` table (a bare field's as `lumitex view`
    /// flags), with the time and any changed look as comments.
    pub fn camera_table(&self) -> String {
        let (w, h) = self.screenshot_size();
        let c = self.camera(w, h);
        let v = |x: Vec3| format!("[{}, {}, {}]", x.x, x.y, x.z);
        let mut out = match &self.source {
            Source::Scene(_) => format!(
                "[camera]\neye = {}\nlook_at = {}\nup = {}\nfov = {}\n",
                v(c.eye),
                v(c.look_at),
                v(c.up),
                c.fov_deg
            ),
            Source::Field { .. } => format!(
                "# lumitex view FILE --eye {},{},{} --look-at {},{},{} --up {},{},{} --fov {} --size {w}x{h}\n",
                c.eye.x, c.eye.y, c.eye.z, c.look_at.x, c.look_at.y, c.look_at.z, c.up.x,
                c.up.y, c.up.z, c.fov_deg
            ),
        };
        out += &format!(
            "# time {} s (frame {})\n",
            self.time,
            fmt_frame(self.frame_number())
        );
        if !self.settings.is_scene_look() {
            out += &format!("# look changed from the scene's: {}\n", self.look());
        }
        out
    }

    /// The toggles in a few words.
    pub fn look(&self) -> String {
        let s = &self.settings;
        let mode = match s.mode {
            Some(Mode::Classes) => "classes",
            Some(Mode::Untextured) => "untextured",
            _ => "textured",
        };
        let filter = s.filter.unwrap_or(match &self.source {
            Source::Scene(p) => p
                .scene
                .objects
                .first()
                .map_or(Filter::default(), |o| o.filter),
            Source::Field { .. } => Filter::default(),
        });
        format!(
            "{mode}, silhouettes {}, filter {}, mip {}, wind x{:.2} speed x{:.2}{}{}",
            if s.silhouettes { "on" } else { "off" },
            filter.name(),
            s.lod.unwrap_or(self.scene_lod()).name(),
            s.wind_amplitude,
            s.wind_speed,
            if s.light_turn == Quat::IDENTITY {
                ""
            } else {
                ", light turned"
            },
            if s.fast { ", real time" } else { "" }
        )
    }

    /// The HUD's lines for a shown frame that took `shown_ms` to render and show.
    pub fn status(&self, stats: &FrameStats, shown_ms: f64, scale: Scale) -> Vec<String> {
        let fps = if shown_ms > 0.0 { 1e3 / shown_ms } else { 0.0 };
        let (w, h) = scale.of(self.size.0, self.size.1);
        vec![
            format!(
                "{:.1} ms  {:.0} fps  {}x{}{}  t {:.2} s (frame {}){}",
                shown_ms,
                fps,
                w,
                h,
                if scale.is_full() {
                    String::new()
                } else {
                    format!(" ({scale})")
                },
                self.time,
                fmt_frame(self.frame_number()),
                if self.playing { "  playing" } else { "" }
            ),
            if stats.fast {
                format!(
                    "real-time path: raster {:.1}  transform {:.1}  look-up {:.1} ms",
                    stats.trace_ms, stats.transform_ms, stats.lookup_ms
                )
            } else {
                format!(
                    "passes: trace {:.1}  transform {:.1}  look-up {:.1} ms",
                    stats.trace_ms, stats.transform_ms, stats.lookup_ms
                )
            },
            self.look(),
            "? help".into(),
        ]
    }
}

fn toggled(mode: Option<Mode>, m: Mode) -> Option<Mode> {
    if mode == Some(m) {
        None
    } else {
        Some(m)
    }
}

fn fmt_frame(f: f32) -> String {
    if (f - f.round()).abs() < 1e-3 {
        format!("{}", f.round())
    } else {
        format!("{f:.2}")
    }
}

/// The first `screenshot_NNNN.png` in `dir` that does not exist yet.
fn next_free(dir: &Path) -> Result<PathBuf> {
    crate::output::create_dir(dir)?;
    (1..10_000)
        .map(|i| dir.join(format!("screenshot_{i:04}.png")))
        .find(|p| !p.exists())
        .ok_or_else(|| {
            Error::param(
                "screenshot",
                format!("{} holds 9999 screenshots already", dir.display()),
            )
        })
}

/// The keys and mouse of the window (the binary maps them; `?` shows this).
pub const HELP: &[&str] = &[
    "left drag: orbit   right drag / shift+drag: pan   wheel or +/-: zoom",
    "ctrl+drag: turn the light   R: scene camera",
    "space: play/pause   left/right: frame -/+1 (shift: 10)   home: first frame",
    "W/S: wind amplitude x/÷1.25   D/A: wind speed x/÷1.25   0: scene wind",
    "G: silhouettes  K: ray classes  U: untextured  F: filter  M: mip-maps",
    "T: the real-time path for each new camera",
    "P: screenshot   C: print [camera]   H: HUD   Q/esc: quit",
];

#[cfg(test)]
mod tests {
    use super::*;

    /// Records a frame of `a` at `k`/8 of a 640×480 window that took `ms`, `trace` of
    /// them tracing (or reusing the trace).
    fn rec(a: &mut Adaptive, k: u32, ms: f64, trace: f64, reused: bool) {
        let (w, h) = Scale::new(k).of(640, 480);
        a.record(Scale::new(k), u64::from(w * h), ms, trace, reused);
    }

    #[test]
    fn adaptive_resolution_fits_the_budget_while_moving_and_is_full_when_still() {
        let mut a = Adaptive::new(20.0);
        // Nothing measured yet: full resolution.
        assert_eq!(a.scale(true, 640, 480, false), Scale::FULL);
        // 80 ms for a full 640×480 frame: a quarter of the pixels (half the sides) takes
        // 20 ms.
        rec(&mut a, 8, 80.0, 0.0, false);
        assert_eq!(a.scale(true, 640, 480, false), Scale::new(4));
        assert_eq!(a.scale(false, 640, 480, false), Scale::FULL);
        // 25 ms for a full frame: 7/8 (560×420, 19.1 ms) fits, the whole does not — where
        // halving the sides would have kept a quarter of the pixels.
        let mut b = Adaptive::new(20.0);
        rec(&mut b, 8, 25.0, 0.0, false);
        assert_eq!(b.scale(true, 640, 480, false), Scale::new(7));
        // The half frame measured at 30 ms (its pixels dearer than the full frame's: the
        // per-frame work shared by fewer): 3/8 is predicted from the half's cost, the
        // nearest measured (240×180: 16.9 ms), not the full frame's.
        rec(&mut a, 4, 30.0, 0.0, false);
        assert_eq!(a.scale(true, 640, 480, false), Scale::new(3));
        // Hopelessly slow: the coarsest.
        rec(&mut a, 3, 1e6, 0.0, false);
        assert_eq!(a.scale(true, 640, 480, false), Scale::COARSEST);
        // Nonsense is ignored.
        let before = (a.traced, a.reused);
        a.record(Scale::new(5), 0, 5.0, 0.0, false);
        rec(&mut a, 5, f64::NAN, 0.0, false);
        assert_eq!((a.traced, a.reused), before);
    }

    #[test]
    fn each_scale_keeps_its_own_cost_and_a_stale_one_drifts_to_the_latest() {
        // A 16 ms budget, 40 ms for the full frame: 5/8 predicted at 15.6 ms.
        let mut a = Adaptive::new(16.0);
        rec(&mut a, 8, 40.0, 0.0, false);
        assert_eq!(a.scale(true, 640, 480, false), Scale::new(5));
        // 5/8 measured at 20 ms: the half, predicted from it (12.8 ms), next.
        rec(&mut a, 5, 20.0, 0.0, false);
        assert_eq!(a.scale(true, 640, 480, false), Scale::new(4));
        // The half measured at 14 ms fits: it stays, frame after frame (5/8 predicted
        // from its own measurement, drifting towards the half's per-pixel cost: over).
        for _ in 0..20 {
            rec(&mut a, 4, 14.0, 0.0, false);
            assert_eq!(a.scale(true, 640, 480, false), Scale::new(4));
        }
        // The scene gets cheap (5 ms at the half): the full frame's 40 ms is not
        // trusted for ever, and full size comes back within a few frames.
        let mut b = Adaptive::new(33.0);
        rec(&mut b, 8, 80.0, 0.0, false);
        let mut frames = 0;
        while b.scale(true, 640, 480, false) != Scale::FULL {
            rec(&mut b, 4, 5.0, 0.0, false);
            frames += 1;
            assert!(
                frames < 12,
                "still not full size after {frames} cheap frames"
            );
        }
        assert!(frames >= 2, "{frames}");
    }

    #[test]
    fn frames_of_a_camera_at_rest_are_predicted_from_what_reusing_the_trace_costs() {
        // 80 ms for a full 640×480 frame, 60 of them tracing: over a 33 ms budget, but the
        // camera at rest (the wind playing), frames reuse their trace (~20 ms).
        let mut a = Adaptive::new(33.0);
        rec(&mut a, 8, 80.0, 60.0, false);
        assert_eq!(a.scale(true, 640, 480, true), Scale::FULL);
        // The camera moves: every frame traces; 5/8 fits (400×300, 31 ms).
        let moved = a.scale(true, 640, 480, false);
        assert_eq!(moved, Scale::new(5));
        // Reused frames measured slower than thought (36 ms at full size): the full
        // frame no longer fits at rest either, 7/8 does (27.6 ms).
        for _ in 0..8 {
            rec(&mut a, 8, 36.0, 0.0, true);
        }
        assert_eq!(a.scale(true, 640, 480, true), Scale::new(7));
        // Still: full size whatever it costs.
        assert_eq!(a.scale(false, 640, 480, false), Scale::FULL);
        // A trace time outside the frame's is no estimate of reusing it.
        let mut b = Adaptive::new(33.0);
        rec(&mut b, 8, 40.0, 90.0, false);
        assert!(b.scale(true, 640, 480, true) < Scale::FULL);
    }

    #[test]
    fn scales_are_eighths_of_the_window_rounded_up_and_named_in_lowest_terms() {
        let names: Vec<String> = (1..=8).map(|k| Scale::new(k).to_string()).collect();
        assert_eq!(
            names,
            ["1/8", "1/4", "3/8", "1/2", "5/8", "3/4", "7/8", "1"]
        );
        assert_eq!(Scale::new(0), Scale::COARSEST);
        assert_eq!(Scale::new(9), Scale::FULL);
        assert_eq!(Scale::new(5).of(101, 7), (64, 5));
        // Never an empty frame.
        assert_eq!(Scale::COARSEST.of(1, 1), (1, 1));
        assert!(Scale::new(7).factor() == 0.875 && Scale::FULL.is_full());
    }

    #[test]
    fn screenshot_names_count_up_past_existing_files() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            next_free(dir.path()).unwrap(),
            dir.path().join("screenshot_0001.png")
        );
        std::fs::write(dir.path().join("screenshot_0001.png"), b"x").unwrap();
        assert_eq!(
            next_free(dir.path()).unwrap(),
            dir.path().join("screenshot_0002.png")
        );
    }
}
