//! Scene files (TOML): one file describes a whole animated light-textured scene — light
//! fields (procedural patches or files), surfaces with placements, light texture bindings
//! with silhouettes, displacement stacks, the camera (fixed, keyed or an orbit), image size,
//! frames, fps and outputs. The reference is `docs/scene-format.md`.
//!
//! Validation in the spirit of pbrt's: unknown keys, wrong types and out-of-range values are
//! errors naming file, line, column and key, and every table of the file is checked — all
//! their errors are reported together, not only the first. Relative paths resolve against
//! the scene file's folder.

pub mod render;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use serde::Deserialize;

use crate::animate::config::{line_col, locate, typed_table, warps_from_tables, Warps};
use crate::animate::keyframe::{Interp, Keyed};
use crate::author::request::{AuthorRequest, PatchKind};
use crate::error::{Error, Result};
use crate::frames::FrameRange;
use crate::lightfield::{Camera, Counts, Filter};
use crate::surface::ScaleMap;
use crate::texture::{MuMode, MvMode, Placement};

/// A parsed, validated scene.
#[derive(Debug)]
pub struct Scene {
    /// The scene file (`<embedded>` names for built-in scenes).
    pub path: PathBuf,
    pub output: Output,
    pub camera: CameraPath,
    /// The lights (at least one): `[light]` and its `[[light.extra]]` tables.
    pub lights: Vec<SceneLight>,
    pub ambient: f32,
    /// Shadow rays of relit light textures against their own surface (`light.shadows`).
    pub shadows: bool,
    /// Linear background colour.
    pub background: Vec3,
    /// Light fields by name.
    pub fields: BTreeMap<String, FieldSource>,
    /// The fields replaced by a synthesis of themselves (`synthesize = { … }`, thesis 4.3).
    pub synthesis: BTreeMap<String, crate::synth::LightSynthesis>,
    /// The fields kept vector-quantised (`codec = "vq"`, or `"avq"` aligned): cached
    /// compressed, rendered from
    /// the codebook ([`crate::lightfield::vq`]).
    pub compression: BTreeMap<String, crate::lightfield::vq::VqParams>,
    pub objects: Vec<Object>,
    pub warps: Warps,
}

/// A light of the scene: distant (a direction towards it) or a point (a position, its
/// intensity falling off as 1/d²), keyed over time or circling an axis.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneLight {
    /// Direction (distant) or position (point) over time.
    pub at: Keyed<Vec3>,
    pub point: bool,
    /// Linear colour × intensity; 1 is the key light a light field was authored under.
    pub colour: Vec3,
    /// Circling `axis` (through the origin), one turn per `period` seconds.
    pub orbit: Option<(Vec3, f32)>,
}

impl SceneLight {
    /// The light at `time` seconds (world frame).
    pub fn light_at(&self, time: f32) -> crate::trace::Light {
        let mut v = self.at.at(time);
        if let Some((axis, period)) = self.orbit {
            let a = std::f32::consts::TAU * time / period;
            v = glam::Quat::from_axis_angle(axis, a) * v;
        }
        if self.point {
            crate::trace::Light::Point {
                position: v,
                colour: self.colour,
            }
        } else {
            crate::trace::Light::Distant {
                to_light: v.normalize_or(Vec3::Y),
                colour: self.colour,
            }
        }
    }
}

/// What to write.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    pub folder: PathBuf,
    pub width: u32,
    pub height: u32,
    pub frames: FrameRange,
    pub fps: f32,
    pub formats: Vec<Format>,
    pub mode: Mode,
    /// N for N×N camera samples per pixel (stratum centres, box-filtered): antialiased
    /// edges and silhouettes.
    pub spp: u32,
    /// Mip-mapped light field look-ups.
    pub lod: crate::texture::Lod,
}

pub use crate::texture::render::MAX_SPP;

/// Output formats: per frame (PNG, EXR) or of the sequence (GIF, APNG, MP4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Png,
    Exr,
    Gif,
    Apng,
    Mp4,
}

impl Format {
    pub fn per_frame(self) -> bool {
        matches!(self, Format::Png | Format::Exr)
    }
    /// The name a scene file gives it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Exr => "exr",
            Format::Gif => "gif",
            Format::Apng => "apng",
            Format::Mp4 => "mp4",
        }
    }
}

/// How objects are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Textured,
    Untextured,
    Classes,
}

/// A light field of the scene.
#[derive(Clone, Debug, PartialEq)]
pub enum FieldSource {
    /// Authored by lumitex (and cached by the hash of this description).
    Author(AuthorRequest),
    /// A file (`.lfz`, `.lif` or an image-grid folder).
    File(PathBuf),
}

/// A light-textured object.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// A built-in surface name or a mesh path (resolved).
    pub surface: String,
    pub placement: Placement,
    /// Name of the light texture field.
    pub texture: String,
    pub tiles: Vec2,
    /// Linear base colour.
    pub base: Vec3,
    pub seam_width: f32,
    pub filter: Filter,
    pub silhouette: Option<Silhouette>,
}

/// Silhouette grafting of an object (thesis 4.4).
#[derive(Clone, Debug, PartialEq)]
pub struct Silhouette {
    pub shell: f32,
    pub scale: ScaleMap,
    pub edge: String,
    pub edge_back: Option<String>,
    pub mu: MuMode,
    pub mv: MvMode,
}

/// The camera over time.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraPath {
    Keys {
        eye: Keyed<Vec3>,
        look_at: Keyed<Vec3>,
        up: Vec3,
        fov: Keyed<f32>,
    },
    /// Circling `centre` at `radius` and `height` above it, one turn per `period` seconds
    /// (counter-clockwise seen from above), starting at angle `start` (radians, from +z).
    Orbit {
        centre: Vec3,
        radius: f32,
        height: f32,
        period: f32,
        start: f32,
        up: Vec3,
        fov: f32,
    },
}

impl Scene {
    /// The lights at `time` seconds (world frame).
    pub fn lights_at(&self, time: f32) -> Vec<crate::trace::Light> {
        self.lights.iter().map(|l| l.light_at(time)).collect()
    }

    /// The camera at `time` seconds.
    pub fn camera_at(&self, time: f32) -> Camera {
        let (eye, look_at, up, fov) = match &self.camera {
            CameraPath::Keys {
                eye,
                look_at,
                up,
                fov,
            } => (eye.at(time), look_at.at(time), *up, fov.at(time)),
            CameraPath::Orbit {
                centre,
                radius,
                height,
                period,
                start,
                up,
                fov,
            } => {
                let a = start + std::f32::consts::TAU * time / period;
                (
                    *centre + Vec3::new(radius * a.sin(), *height, radius * a.cos()),
                    *centre,
                    *up,
                    *fov,
                )
            }
        };
        Camera {
            eye,
            look_at,
            up,
            fov_deg: fov,
            width: self.output.width,
            height: self.output.height,
        }
    }
}

/// Reads and validates a scene file.
pub fn load(path: &Path) -> Result<Scene> {
    let text = crate::input::read_text(path)?;
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    parse(path, &dir, &text)
}

// ---- The file's schema (serde), one struct per table ----

#[derive(Deserialize, Debug, Default)]
struct RawScene {
    /// Default seed of every authored field (each `[field]` may set its own).
    seed: Option<toml::Value>,
    output: Option<toml::Spanned<toml::Table>>,
    camera: Option<toml::Spanned<toml::Table>>,
    light: Option<toml::Spanned<toml::Table>>,
    #[serde(default)]
    field: BTreeMap<String, toml::Spanned<toml::Table>>,
    #[serde(default)]
    object: Vec<toml::Spanned<toml::Table>>,
    #[serde(default)]
    warp: Vec<toml::Spanned<toml::Table>>,
    #[serde(default)]
    vortex: Vec<toml::Spanned<toml::Table>>,
}

const TOP_KEYS: &[&str] = &[
    "seed", "output", "camera", "light", "field", "object", "warp", "vortex",
];

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct OutputSpec {
    folder: Option<String>,
    #[serde(default = "default_size")]
    size: [u32; 2],
    #[serde(default = "default_frames")]
    frames: String,
    #[serde(default = "default_fps")]
    fps: f32,
    #[serde(default = "default_formats")]
    formats: Vec<String>,
    #[serde(default = "default_mode")]
    mode: String,
    #[serde(default = "one_u32")]
    spp: u32,
    #[serde(default = "default_lod")]
    lod: String,
}

fn one_u32() -> u32 {
    1
}
fn default_lod() -> String {
    "on".into()
}

fn default_size() -> [u32; 2] {
    [320, 240]
}
fn default_frames() -> String {
    "0..1".into()
}
fn default_fps() -> f32 {
    24.0
}
fn default_formats() -> Vec<String> {
    vec!["png".into()]
}
fn default_mode() -> String {
    "textured".into()
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    eye: Option<[f32; 3]>,
    #[serde(default)]
    look_at: [f32; 3],
    #[serde(default = "default_up")]
    up: [f32; 3],
    #[serde(default = "default_fov")]
    fov: f32,
    orbit: Option<OrbitSpec>,
    keys: Option<Vec<CameraKey>>,
    #[serde(default)]
    interpolation: Option<String>,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_fov() -> f32 {
    40.0
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct OrbitSpec {
    #[serde(default)]
    centre: [f32; 3],
    radius: f32,
    #[serde(default)]
    height: f32,
    period: f32,
    #[serde(default)]
    start: f32,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct CameraKey {
    time: f32,
    eye: [f32; 3],
    look_at: Option<[f32; 3]>,
    fov: Option<f32>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct LightSpec {
    direction: Option<[f32; 3]>,
    position: Option<[f32; 3]>,
    colour: Option<[f32; 3]>,
    intensity: Option<f32>,
    orbit: Option<LightOrbit>,
    keys: Option<Vec<LightKey>>,
    #[serde(default = "default_ambient")]
    ambient: f32,
    #[serde(default)]
    background: [f32; 3],
    shadows: Option<bool>,
    #[serde(default)]
    extra: Vec<SourceSpec>,
}

/// One more light (`[[light.extra]]`).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SourceSpec {
    direction: Option<[f32; 3]>,
    position: Option<[f32; 3]>,
    colour: Option<[f32; 3]>,
    intensity: Option<f32>,
    orbit: Option<LightOrbit>,
    keys: Option<Vec<LightKey>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct LightOrbit {
    period: f32,
    #[serde(default = "default_axis")]
    axis: [f32; 3],
}

fn default_axis() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct LightKey {
    time: f32,
    direction: Option<[f32; 3]>,
    position: Option<[f32; 3]>,
}

impl LightSpec {
    /// The key light's own keys (the rest of `[light]` is scene-wide).
    fn source(&mut self) -> SourceSpec {
        SourceSpec {
            direction: self.direction.take(),
            position: self.position.take(),
            colour: self.colour.take(),
            intensity: self.intensity.take(),
            orbit: self.orbit.take(),
            keys: self.keys.take(),
        }
    }
}

/// A light's keys, checked; errors are reported under `what` (e.g. `light.extra[0]`).
fn light_source(
    errs: &mut Errors,
    span: std::ops::Range<usize>,
    what: &str,
    spec: SourceSpec,
) -> Option<SceneLight> {
    let SourceSpec {
        direction,
        position,
        colour: colour_in,
        intensity,
        orbit,
        keys,
    } = spec;
    let n0 = errs.list.len();
    let nonzero = |v: [f32; 3]| finite3(v) && Vec3::from(v).length() > 0.0;
    let at = match (direction, position, keys) {
        (Some(_), Some(_), _) => {
            errs.at(
                span.clone(),
                &format!("{what}.position"),
                "a light has a direction or a position, not both",
            );
            return None;
        }
        (d, p, Some(keys)) => {
            if d.is_some() || p.is_some() {
                errs.at(
                    span.clone(),
                    &format!("{what}.keys"),
                    "keys replace direction and position: give one or the other",
                );
                return None;
            }
            let point = keys.first().is_some_and(|k| k.position.is_some());
            let mut list = Vec::new();
            for (i, k) in keys.iter().enumerate() {
                let v = if point { k.position } else { k.direction };
                let other = if point { k.direction } else { k.position };
                match (v, other) {
                    (Some(v), None) if nonzero(v) || (point && finite3(v)) => {
                        list.push((k.time, Vec3::from(v)))
                    }
                    _ => errs.at(
                        span.clone(),
                        &format!("{what}.keys[{i}]"),
                        if point {
                            "every key needs a finite position (the first key has one)"
                        } else {
                            "every key needs a non-zero direction (the first key has one)"
                        },
                    ),
                }
            }
            match Keyed::new(list, Interp::Linear) {
                Ok(k) => (k, point),
                Err(e) => {
                    errs.at(span.clone(), &format!("{what}.keys"), e.to_string());
                    return None;
                }
            }
        }
        (_, Some(p), None) => {
            if !finite3(p) {
                errs.at(span.clone(), &format!("{what}.position"), "must be finite");
            }
            (Keyed::constant(Vec3::from(p)), true)
        }
        (d, None, None) => {
            let d = d.unwrap_or(default_light());
            if !nonzero(d) {
                errs.at(
                    span.clone(),
                    &format!("{what}.direction"),
                    "must be a non-zero direction",
                );
            }
            (Keyed::constant(Vec3::from(d)), false)
        }
    };
    let c = colour(
        errs,
        span.clone(),
        &format!("{what}.colour"),
        colour_in.unwrap_or([1.0; 3]),
    );
    let k = intensity.unwrap_or(1.0);
    if !(k.is_finite() && (0.0..=1e6).contains(&k)) {
        errs.at(
            span.clone(),
            &format!("{what}.intensity"),
            format!("{k} is outside [0, 1e6]"),
        );
    }
    let orbit = match orbit {
        None => None,
        Some(o) => {
            if !(o.period.is_finite() && o.period != 0.0) {
                errs.at(
                    span.clone(),
                    &format!("{what}.orbit.period"),
                    "must be non-zero seconds per turn",
                );
            }
            if !nonzero(o.axis) {
                errs.at(
                    span.clone(),
                    &format!("{what}.orbit.axis"),
                    "must be a non-zero direction",
                );
            }
            Some((Vec3::from(o.axis).normalize_or(Vec3::Y), o.period))
        }
    };
    (errs.list.len() == n0).then(|| SceneLight {
        at: at.0,
        point: at.1,
        colour: c * k,
        orbit,
    })
}

fn default_light() -> [f32; 3] {
    [0.4, 0.8, 0.5]
}
fn default_ambient() -> f32 {
    0.35
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct FieldSpec {
    patch: Option<String>,
    file: Option<String>,
    res: Option<String>,
    spp: Option<u32>,
    height: Option<f32>,
    st: Option<String>,
    shadows: Option<bool>,
    crop: Option<f32>,
    seed: Option<u64>,
    lights: Option<u32>,
    synthesize: Option<SynthesizeSpec>,
    codec: Option<String>,
    codebook: Option<u32>,
    #[serde(default)]
    set: toml::Table,
}

/// `synthesize = { tiles = [A, B], method = "debonet", threshold = T, seed = N }` on a
/// `[field.*]`.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SynthesizeSpec {
    tiles: [u32; 2],
    method: Option<String>,
    threshold: Option<f32>,
    seed: Option<u64>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct ObjectSpec {
    surface: String,
    #[serde(default)]
    translate: [f32; 3],
    #[serde(default = "one")]
    scale: f32,
    /// Degrees about +y.
    #[serde(default)]
    rotate_y: f32,
    texture: String,
    #[serde(default = "default_tiles")]
    tiles: [f32; 2],
    #[serde(default = "default_base")]
    base: [f32; 3],
    #[serde(default)]
    seam_width: f32,
    #[serde(default = "default_filter")]
    filter: String,
    silhouette: Option<SilhouetteSpec>,
}

fn one() -> f32 {
    1.0
}
fn default_tiles() -> [f32; 2] {
    [8.0, 6.0]
}
fn default_base() -> [f32; 3] {
    [0.24, 0.14, 0.07]
}
fn default_filter() -> String {
    "quadrilinear".into()
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SilhouetteSpec {
    shell: f32,
    edge: String,
    edge_back: Option<String>,
    mu: Option<String>,
    #[serde(default = "default_mv")]
    mv: String,
    scale: Option<String>,
}

fn default_mv() -> String {
    "visible".into()
}

/// Errors of one file, each located.
struct Errors<'a> {
    path: &'a Path,
    text: &'a str,
    list: Vec<String>,
}

impl Errors<'_> {
    /// Records an error at byte `span` for `key`.
    fn at(&mut self, span: std::ops::Range<usize>, key: &str, msg: impl std::fmt::Display) {
        let (line, col) = self.find(span, key);
        self.list
            .push(format!("line {line}, column {col}: {key}: {msg}"));
    }

    /// Where `key` (its last path component, else its parents') is assigned inside the
    /// table starting at `span` — inline tables included — else the table's start.
    fn find(&self, span: std::ops::Range<usize>, key: &str) -> (usize, usize) {
        let start = span.start.min(self.text.len());
        // The table runs to the next header line.
        let body = &self.text[start..];
        let end = body
            .match_indices("\n[")
            .map(|(i, _)| i)
            .find(|&i| start + i >= span.end)
            .map_or(self.text.len(), |i| start + i);
        let region = &self.text[start..end];
        for part in key.rsplit('.') {
            let name = part.split('[').next().unwrap_or(part);
            if name.is_empty() {
                continue;
            }
            let mut from = 0;
            while let Some(i) = region[from..].find(name) {
                let at = from + i;
                let before_ok = at == 0
                    || !region[..at]
                        .chars()
                        .next_back()
                        .is_some_and(|c| c.is_alphanumeric() || c == '_');
                let after = region[at + name.len()..].trim_start();
                if before_ok && after.starts_with('=') {
                    return line_col(self.text, start + at);
                }
                from = at + name.len();
            }
        }
        locate(self.text, span, key.rsplit('.').next().unwrap_or(key))
    }
    /// Records an `Error` from a typed table or a builder.
    fn err(&mut self, e: Error) {
        self.list.push(match e {
            Error::Format { field, message, .. } => format!("{field}: {message}"),
            e => e.to_string(),
        });
    }
}

/// A table as `T`: every unknown key is reported (not only the first), then the known
/// ones are deserialised (the first wrong type among them reported).
fn typed<T: serde::de::DeserializeOwned>(
    errs: &mut Errors,
    what: &str,
    t: &toml::Spanned<toml::Table>,
    keys: &[&str],
) -> Option<T> {
    let mut table = t.get_ref().clone();
    let unknown: Vec<String> = table
        .keys()
        .filter(|k| !keys.contains(&k.as_str()))
        .cloned()
        .collect();
    for k in &unknown {
        errs.at(
            t.span(),
            &format!("{what}.{k}"),
            format!("unknown key (expected one of {})", keys.join(", ")),
        );
        table.remove(k);
    }
    match typed_table(errs.path, errs.text, what, t.span(), table) {
        Ok(v) if unknown.is_empty() => Some(v),
        Ok(_) => None,
        Err(e) => {
            errs.err(e);
            None
        }
    }
}

fn finite3(v: [f32; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn colour(errs: &mut Errors, span: std::ops::Range<usize>, key: &str, c: [f32; 3]) -> Vec3 {
    if !c.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)) {
        errs.at(span, key, format!("{c:?} must be sRGB values in [0, 1]"));
        return Vec3::ZERO;
    }
    Vec3::from(c).map(crate::color::srgb_to_linear)
}

/// Parses scene text; `dir` is the folder relative paths resolve against.
pub fn parse(path: &Path, dir: &Path, text: &str) -> Result<Scene> {
    let mut errs = Errors {
        path,
        text,
        list: Vec::new(),
    };
    // The document itself, and its top-level keys (all of them checked).
    let top: toml::Table = toml::from_str(text).map_err(|e| {
        let (line, col) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
        Error::format(
            path,
            format!("line {line}, column {col}"),
            e.message().to_string(),
        )
    })?;
    for k in top.keys() {
        if !TOP_KEYS.contains(&k.as_str()) {
            let at = text
                .find(&format!("[{k}"))
                .or_else(|| text.find(k.as_str()))
                .unwrap_or(0);
            errs.at(
                at..at,
                k,
                format!("unknown table (expected one of {})", TOP_KEYS.join(", ")),
            );
        }
    }
    let raw: RawScene = toml::from_str(text).map_err(|e| {
        let (line, col) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
        Error::format(
            path,
            format!("line {line}, column {col}"),
            e.message().to_string(),
        )
    })?;

    let output = output(&mut errs, dir, &raw.output);
    let camera = camera(&mut errs, &raw.camera);
    let default_source = || SceneLight {
        at: Keyed::constant(Vec3::from(default_light())),
        point: false,
        colour: Vec3::ONE,
        orbit: None,
    };
    let (lights, ambient, background, shadows) = match &raw.light {
        None => (vec![default_source()], default_ambient(), Vec3::ZERO, true),
        Some(t) => match typed::<LightSpec>(
            &mut errs,
            "light",
            t,
            &[
                "direction",
                "position",
                "colour",
                "intensity",
                "orbit",
                "keys",
                "ambient",
                "background",
                "shadows",
                "extra",
            ],
        ) {
            None => (vec![default_source()], 0.0, Vec3::ZERO, true),
            Some(mut l) => {
                if !(0.0..=1.0).contains(&l.ambient) {
                    errs.at(
                        t.span(),
                        "light.ambient",
                        format!("{} is outside [0, 1]", l.ambient),
                    );
                }
                let bg = colour(&mut errs, t.span(), "light.background", l.background);
                let mut lights = Vec::new();
                let key = l.source();
                lights.extend(light_source(&mut errs, t.span(), "light", key));
                if l.extra.len() + 1 > crate::relight::MAX_LIGHTS {
                    errs.at(
                        t.span(),
                        "light.extra",
                        format!(
                            "{} lights: at most {} (the key light and {} extra)",
                            l.extra.len() + 1,
                            crate::relight::MAX_LIGHTS,
                            crate::relight::MAX_LIGHTS - 1
                        ),
                    );
                }
                for (i, x) in l.extra.into_iter().enumerate() {
                    let what = format!("light.extra[{i}]");
                    lights.extend(light_source(&mut errs, t.span(), &what, x));
                }
                if lights.is_empty() {
                    lights.push(default_source());
                }
                (lights, l.ambient, bg, l.shadows.unwrap_or(true))
            }
        },
    };
    let seed = match &raw.seed {
        None => 1,
        Some(toml::Value::Integer(i)) if *i >= 0 => *i as u64,
        Some(v) => {
            let at = text.find("seed").unwrap_or(0);
            errs.at(at..at, "seed", format!("{v} is not a non-negative integer"));
            1
        }
    };
    let mut fields = BTreeMap::new();
    let mut synthesis = BTreeMap::new();
    let mut compression = BTreeMap::new();
    for (name, t) in &raw.field {
        if let Some((f, synth, vq)) = field(&mut errs, dir, name, t, seed) {
            fields.insert(name.clone(), f);
            if let Some(s) = synth {
                synthesis.insert(name.clone(), s);
            }
            if let Some(p) = vq {
                compression.insert(name.clone(), p);
            }
        }
    }
    if raw.object.is_empty() {
        errs.list
            .push("object: a scene needs at least one [[object]]".into());
    }
    let mut objects = Vec::new();
    for (i, t) in raw.object.iter().enumerate() {
        if let Some(o) = object(&mut errs, dir, i, t, &fields, &raw.field) {
            objects.push(o);
        }
    }
    // pbrt-style: a declared field nothing uses is a mistake worth reporting.
    for (name, t) in &raw.field {
        let used = raw.object.iter().any(|o| {
            let o = o.get_ref();
            let is = |v: Option<&toml::Value>| v.and_then(|v| v.as_str()) == Some(name.as_str());
            is(o.get("texture"))
                || o.get("silhouette")
                    .and_then(|s| s.as_table())
                    .is_some_and(|s| is(s.get("edge")) || is(s.get("edge_back")))
        });
        if !used {
            errs.at(
                t.span(),
                &format!("field.{name}"),
                "declared but used by no object",
            );
        }
    }
    // `loop = true` loops a warp over the whole animation (frames end − start at fps).
    let length = output
        .as_ref()
        .map(|o| (o.frames.end - o.frames.start) as f32 / o.fps)
        .filter(|l| l.is_finite() && *l > 0.0);
    let warps = match warps_from_tables(path, text, &raw.warp, &raw.vortex, length) {
        Ok(w) => w,
        Err(e) => {
            errs.err(e);
            Warps {
                field: Default::default(),
                vortex: Default::default(),
            }
        }
    };
    let scene = errs.list.is_empty().then(|| Scene {
        path: path.to_path_buf(),
        output: output.unwrap_or_else(|| unreachable_output(dir)),
        camera: camera.unwrap_or(CameraPath::Orbit {
            centre: Vec3::ZERO,
            radius: 1.0,
            height: 0.0,
            period: 1.0,
            start: 0.0,
            up: Vec3::Y,
            fov: 40.0,
        }),
        lights,
        ambient,
        shadows,
        background,
        fields,
        synthesis,
        compression,
        objects,
        warps,
    });
    // The camera must be usable at every frame it will render (an orbit or keyed path can
    // pass through a bad pose: `up` along the view, the eye on the point looked at).
    if let (Some(s), Some(t)) = (&scene, &raw.camera) {
        if let Some((f, e)) = s.output.frames.iter().find_map(|f| {
            s.camera_at(f as f32 / s.output.fps)
                .rays()
                .err()
                .map(|e| (f, e))
        }) {
            let (key, msg) = match e {
                Error::Param { field, message } => (format!("camera.{field}"), message),
                e => ("camera".to_string(), e.to_string()),
            };
            let time = f as f32 / s.output.fps;
            errs.at(t.span(), &key, format!("{msg} at frame {f} (t = {time} s)"));
        }
    }
    match errs.list.len() {
        0 => Ok(scene.expect("built when there are no errors")),
        1 => Err(Error::format(path, "scene", errs.list.remove(0))),
        n => Err(Error::format(
            path,
            format!("{n} errors"),
            format!("\n  {}", errs.list.join("\n  ")),
        )),
    }
}

/// Only reached when the output table failed, which is an error: a placeholder.
fn unreachable_output(dir: &Path) -> Output {
    Output {
        folder: dir.join("out"),
        width: 1,
        height: 1,
        frames: FrameRange { start: 0, end: 1 },
        fps: 24.0,
        formats: vec![Format::Png],
        mode: Mode::Textured,
        spp: 1,
        lod: crate::texture::Lod::On,
    }
}

fn output(errs: &mut Errors, dir: &Path, t: &Option<toml::Spanned<toml::Table>>) -> Option<Output> {
    let empty = toml::Spanned::new(0..0, toml::Table::new());
    let t = t.as_ref().unwrap_or(&empty);
    let o: OutputSpec = typed(
        errs,
        "output",
        t,
        &[
            "folder", "size", "frames", "fps", "formats", "mode", "spp", "lod",
        ],
    )?;
    let sp = t.span();
    let mut ok = true;
    for (k, v) in [("width", o.size[0]), ("height", o.size[1])] {
        if !(1..=16384).contains(&v) {
            errs.at(
                sp.clone(),
                "output.size",
                format!("{k} {v} is outside 1..=16384"),
            );
            ok = false;
        }
    }
    if !(1..=MAX_SPP).contains(&o.spp) {
        errs.at(
            sp.clone(),
            "output.spp",
            format!("{} is outside 1..={MAX_SPP}", o.spp),
        );
        ok = false;
    }
    if ok {
        // The frame is rendered at spp× its size, then filtered down.
        if let Err(e) =
            crate::texture::render::check_frame_size(o.size[0] * o.spp, o.size[1] * o.spp)
        {
            errs.at(sp.clone(), "output.size", e);
            ok = false;
        }
    }
    let frames = match o.frames.parse::<FrameRange>() {
        Ok(f) => f,
        Err(e) => {
            errs.at(sp.clone(), "output.frames", e);
            ok = false;
            FrameRange { start: 0, end: 1 }
        }
    };
    if !(o.fps.is_finite() && o.fps > 0.0 && o.fps <= 1000.0) {
        errs.at(
            sp.clone(),
            "output.fps",
            format!("{} is outside (0, 1000]", o.fps),
        );
        ok = false;
    }
    let mut formats = Vec::new();
    for f in &o.formats {
        formats.push(match f.as_str() {
            "png" => Format::Png,
            "exr" => Format::Exr,
            "gif" => Format::Gif,
            "apng" => Format::Apng,
            "mp4" => Format::Mp4,
            _ => {
                errs.at(
                    sp.clone(),
                    "output.formats",
                    format!("unknown format '{f}' (png, exr, gif, apng, mp4)"),
                );
                ok = false;
                continue;
            }
        });
    }
    if o.formats.is_empty() {
        errs.at(
            sp.clone(),
            "output.formats",
            "is empty: nothing would be written (png, exr, gif, apng, mp4)",
        );
        ok = false;
    }
    let sequence: Vec<&str> = formats
        .iter()
        .filter(|f| !f.per_frame())
        .map(|f| f.name())
        .collect();
    if !sequence.is_empty() && !formats.contains(&Format::Png) {
        errs.at(
            sp.clone(),
            "output.formats",
            format!(
                "{} {} assembled from the PNG frames: add \"png\"",
                sequence.join(" and "),
                if sequence.len() == 1 { "is" } else { "are" }
            ),
        );
        ok = false;
    }
    let mode = match o.mode.as_str() {
        "textured" => Mode::Textured,
        "untextured" => Mode::Untextured,
        "classes" => Mode::Classes,
        m => {
            errs.at(
                sp.clone(),
                "output.mode",
                format!("unknown mode '{m}' (textured, untextured, classes)"),
            );
            ok = false;
            Mode::Textured
        }
    };
    let lod = match o.lod.parse::<crate::texture::Lod>() {
        Ok(l) => l,
        Err(_) => {
            errs.at(
                sp.clone(),
                "output.lod",
                format!("unknown lod '{}' (on, off, full)", o.lod),
            );
            ok = false;
            crate::texture::Lod::On
        }
    };
    let folder = match &o.folder {
        Some(f) => dir.join(f),
        None => dir.join("out"),
    };
    ok.then_some(Output {
        folder,
        width: o.size[0],
        height: o.size[1],
        frames,
        fps: o.fps,
        formats,
        mode,
        spp: o.spp,
        lod,
    })
}

fn camera(errs: &mut Errors, t: &Option<toml::Spanned<toml::Table>>) -> Option<CameraPath> {
    let Some(t) = t else {
        errs.list.push(
            "camera: the scene needs a [camera] table (eye, look_at; or orbit; or keys)".into(),
        );
        return None;
    };
    let c: CameraSpec = typed(
        errs,
        "camera",
        t,
        &[
            "eye",
            "look_at",
            "up",
            "fov",
            "orbit",
            "keys",
            "interpolation",
        ],
    )?;
    let sp = t.span();
    let up = Vec3::from(c.up);
    if !(finite3(c.up) && up.length() > 0.0) {
        errs.at(sp.clone(), "camera.up", "must be a non-zero direction");
        return None;
    }
    let fov_ok = |f: f32| f.is_finite() && f > 0.0 && f < 180.0;
    if !fov_ok(c.fov) {
        errs.at(
            sp.clone(),
            "camera.fov",
            format!("{} is outside (0, 180)", c.fov),
        );
        return None;
    }
    let interp = match c.interpolation.as_deref() {
        None | Some("linear") => Interp::Linear,
        Some("smooth") => Interp::Smooth,
        Some(x) => {
            errs.at(
                sp.clone(),
                "camera.interpolation",
                format!("'{x}' is not linear or smooth"),
            );
            return None;
        }
    };
    match (c.eye, c.orbit, c.keys) {
        (Some(eye), None, None) => {
            if !finite3(eye) || !finite3(c.look_at) || Vec3::from(eye) == Vec3::from(c.look_at) {
                errs.at(sp, "camera.eye", "eye and look_at must be finite and apart");
                return None;
            }
            Some(CameraPath::Keys {
                eye: Keyed::constant(Vec3::from(eye)),
                look_at: Keyed::constant(Vec3::from(c.look_at)),
                up,
                fov: Keyed::constant(c.fov),
            })
        }
        (None, Some(o), None) => {
            if !(o.radius.is_finite() && o.radius > 0.0) {
                errs.at(
                    sp,
                    "camera.orbit.radius",
                    format!("{} must be positive", o.radius),
                );
                return None;
            }
            if !(o.period.is_finite() && o.period != 0.0) {
                errs.at(
                    sp,
                    "camera.orbit.period",
                    "must be non-zero seconds per turn",
                );
                return None;
            }
            if !finite3(o.centre) || !o.height.is_finite() || !o.start.is_finite() {
                errs.at(
                    sp,
                    "camera.orbit",
                    "centre, height and start must be finite",
                );
                return None;
            }
            Some(CameraPath::Orbit {
                centre: Vec3::from(o.centre),
                radius: o.radius,
                height: o.height,
                period: o.period,
                start: o.start.to_radians(),
                up,
                fov: c.fov,
            })
        }
        (None, None, Some(keys)) if !keys.is_empty() => {
            let mut eye = Vec::new();
            let mut look = Vec::new();
            let mut fov = Vec::new();
            for (i, k) in keys.iter().enumerate() {
                let la = k.look_at.unwrap_or(c.look_at);
                let f = k.fov.unwrap_or(c.fov);
                if !k.time.is_finite() || !finite3(k.eye) || !finite3(la) || !fov_ok(f) {
                    errs.at(
                        sp.clone(),
                        &format!("camera.keys[{i}]"),
                        "time, eye, look_at must be finite and fov in (0, 180)",
                    );
                    return None;
                }
                eye.push((k.time, Vec3::from(k.eye)));
                look.push((k.time, Vec3::from(la)));
                fov.push((k.time, f));
            }
            let keyed = |v| Keyed::new(v, interp);
            match (keyed(eye), keyed(look), Keyed::new(fov, interp)) {
                (Ok(eye), Ok(look_at), Ok(fov)) => Some(CameraPath::Keys {
                    eye,
                    look_at,
                    up,
                    fov,
                }),
                (Err(e), ..) | (_, Err(e), _) | (.., Err(e)) => {
                    errs.at(sp, "camera.keys", e);
                    None
                }
            }
        }
        _ => {
            errs.at(
                sp,
                "camera",
                "give exactly one of eye (with look_at), orbit = { … } or keys = [ … ]",
            );
            None
        }
    }
}

/// A `set` value as the `--set` text lumitex's patch parameters take.
fn set_text(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        toml::Value::Boolean(b) => Some(b.to_string()),
        toml::Value::Array(a) => a
            .iter()
            .map(set_text)
            .collect::<Option<Vec<_>>>()
            .map(|v| v.join(",")),
        _ => None,
    }
}

/// What a `[field.NAME]` table asks for: its source, its synthesis and its compression.
type FieldParts = (
    FieldSource,
    Option<crate::synth::LightSynthesis>,
    Option<crate::lightfield::vq::VqParams>,
);

/// A `[field.NAME]` table and its synthesis, if any; `seed` is the scene's default seed.
fn field(
    errs: &mut Errors,
    dir: &Path,
    name: &str,
    t: &toml::Spanned<toml::Table>,
    seed: u64,
) -> Option<FieldParts> {
    let what = format!("field.{name}");
    let f: FieldSpec = typed(
        errs,
        &what,
        t,
        &[
            "patch",
            "file",
            "res",
            "spp",
            "height",
            "st",
            "shadows",
            "crop",
            "seed",
            "lights",
            "synthesize",
            "codec",
            "codebook",
            "set",
        ],
    )?;
    let vq = match (f.codec.as_deref(), f.codebook) {
        (None | Some("zstd"), None) => None,
        (Some(c @ ("vq" | "avq")), n) => {
            let p = crate::lightfield::vq::VqParams {
                codebook: n.unwrap_or(crate::lightfield::vq::DEFAULT_CODEBOOK),
                seed,
                align: c == "avq",
                ..Default::default()
            };
            if let Err(e) = p.check() {
                errs.at(t.span(), &format!("{what}.codebook"), e);
                return None;
            }
            Some(p)
        }
        (None | Some("zstd"), Some(_)) => {
            errs.at(
                t.span(),
                &format!("{what}.codebook"),
                "is for codec = \"vq\" or \"avq\"",
            );
            return None;
        }
        (Some(c), _) => {
            errs.at(
                t.span(),
                &format!("{what}.codec"),
                format!("'{c}' is not vq, avq or zstd"),
            );
            return None;
        }
    };
    let synth = f.synthesize.as_ref().and_then(|s| {
        let key = format!("{what}.synthesize");
        let method = match s.method.as_deref().map(str::parse::<crate::synth::Method>) {
            None => crate::synth::Method::default(),
            Some(Ok(m)) => m,
            Some(Err(e)) => {
                errs.at(t.span(), &format!("{key}.method"), e);
                return None;
            }
        };
        let req = crate::synth::LightSynthesis {
            tiles: s.tiles,
            threshold: s.threshold.unwrap_or(method.default_threshold()),
            seed: s.seed.unwrap_or(seed),
            method,
        };
        let max = crate::synth::light::MAX_TILES;
        if s.tiles.iter().any(|&t| t == 0 || t > max) {
            errs.at(
                t.span(),
                &format!("{key}.tiles"),
                format!("{:?} must be 1 … {max} on each axis", s.tiles),
            );
            return None;
        }
        if !(req.threshold.is_finite() && req.threshold >= 0.0) {
            errs.at(
                t.span(),
                &format!("{key}.threshold"),
                format!("{} must be a finite number ≥ 0", req.threshold),
            );
            return None;
        }
        Some(req)
    });
    if f.synthesize.is_some() && synth.is_none() {
        return None;
    }
    let source = field_source(errs, dir, &what, t, f, seed)?;
    Some((source, synth, vq))
}

/// The source of a `[field.NAME]` table (`what`): a file or an authoring request.
fn field_source(
    errs: &mut Errors,
    dir: &Path,
    what: &str,
    t: &toml::Spanned<toml::Table>,
    f: FieldSpec,
    seed: u64,
) -> Option<FieldSource> {
    let what = what.to_string();
    let sp = t.span();
    match (&f.patch, &f.file) {
        (Some(_), Some(_)) | (None, None) => {
            errs.at(
                sp,
                &what,
                "give exactly one of patch = \"fur|wicker|grass|fur-edge\" or file = \"…\"",
            );
            None
        }
        (None, Some(file)) => {
            if f.res.is_some()
                || f.spp.is_some()
                || f.height.is_some()
                || f.st.is_some()
                || !f.set.is_empty()
            {
                errs.at(
                    sp,
                    &what,
                    "res, spp, height, st and set are for authored patches, not files",
                );
                return None;
            }
            Some(FieldSource::File(dir.join(file)))
        }
        (Some(patch), None) => {
            let kind = match PatchKind::named(patch) {
                Ok(k) => k,
                Err(e) => {
                    errs.at(sp, &format!("{what}.patch"), e);
                    return None;
                }
            };
            let mut req = AuthorRequest::new(kind);
            req.seed = seed;
            let mut ok = true;
            if let Some(r) = &f.res {
                let v: Vec<u32> = r.split('x').filter_map(|x| x.trim().parse().ok()).collect();
                if v.len() != 4 || v.iter().any(|&x| x == 0 || x > 4096) {
                    errs.at(
                        sp.clone(),
                        &format!("{what}.res"),
                        format!("'{r}' is not UxVxSxT (each 1..=4096)"),
                    );
                    ok = false;
                } else {
                    req.counts = Counts::new(v[0], v[1], v[2], v[3]);
                }
            }
            if let Some(spp) = f.spp {
                req.spp = spp;
            }
            if let Some(h) = f.height {
                req.height = h;
            }
            if let Some(c) = f.crop {
                req.crop = c;
            }
            if let Some(st) = &f.st {
                match st.parse() {
                    Ok(v) => req.st = v,
                    Err(e) => {
                        errs.at(sp.clone(), &format!("{what}.st"), e);
                        ok = false;
                    }
                }
            }
            if let Some(k) = f.lights {
                req.lights = k;
            }
            if let Err(e) = req.check() {
                let key = match &e {
                    Error::Param { field, .. } | Error::Limit { field, .. } => field.clone(),
                    _ => "res".into(),
                };
                let msg = match e {
                    Error::Param { message, .. } => message,
                    e => e.to_string(),
                };
                errs.at(sp.clone(), &format!("{what}.{key}"), msg);
                ok = false;
            }
            if let Some(s) = f.shadows {
                req.lighting.shadows = s;
            }
            if let Some(s) = f.seed {
                req.seed = s;
            }
            for (k, v) in &f.set {
                let key = format!("{what}.set.{k}");
                match set_text(v) {
                    None => {
                        errs.at(
                            sp.clone(),
                            &key,
                            "must be a number, string, boolean or array of them",
                        );
                        ok = false;
                    }
                    Some(text) => {
                        if let Err(e) = req.patch.set(k, &text) {
                            errs.at(sp.clone(), &key, e);
                            ok = false;
                        }
                    }
                }
            }
            ok.then_some(FieldSource::Author(req))
        }
    }
}

fn object(
    errs: &mut Errors,
    dir: &Path,
    i: usize,
    t: &toml::Spanned<toml::Table>,
    fields: &BTreeMap<String, FieldSource>,
    declared: &BTreeMap<String, toml::Spanned<toml::Table>>,
) -> Option<Object> {
    let what = format!("object[{i}]");
    let o: ObjectSpec = typed(
        errs,
        &what,
        t,
        &[
            "surface",
            "translate",
            "scale",
            "rotate_y",
            "texture",
            "tiles",
            "base",
            "seam_width",
            "filter",
            "silhouette",
        ],
    )?;
    let sp = t.span();
    let mut ok = true;
    let builtin = [
        "teapot",
        "teapot-bands",
        "hat",
        "sphere",
        "torus",
        "plane",
        "sheet",
    ];
    let surface = if builtin.contains(&o.surface.as_str()) {
        o.surface.clone()
    } else if o.surface.contains('.') {
        let p = dir.join(&o.surface);
        if !p.is_file() {
            errs.at(
                sp.clone(),
                &format!("{what}.surface"),
                format!("mesh file {} does not exist", p.display()),
            );
            ok = false;
        }
        p.display().to_string()
    } else {
        errs.at(
            sp.clone(),
            &format!("{what}.surface"),
            format!(
                "unknown surface '{}' ({}, or a mesh file)",
                o.surface,
                builtin.join(", ")
            ),
        );
        ok = false;
        o.surface.clone()
    };
    if !(finite3(o.translate) && o.scale.is_finite() && o.scale > 0.0 && o.rotate_y.is_finite()) {
        errs.at(
            sp.clone(),
            &format!("{what}.scale"),
            "translate, rotate_y must be finite and scale positive",
        );
        ok = false;
    }
    let field_ref = |key: &str, name: &str, edge: bool, errs: &mut Errors| {
        match fields.get(name) {
            Some(FieldSource::Author(r))
                if edge != matches!(r.patch, PatchKind::FurEdge { .. }) =>
            {
                errs.at(
                    sp.clone(),
                    key,
                    if edge {
                        format!("field '{name}' is not an edge light field (patch = \"fur-edge\")")
                    } else {
                        format!("field '{name}' is an edge light field, not a light texture")
                    },
                );
                false
            }
            Some(_) => true,
            // Declared but invalid: its own error is reported.
            None if declared.contains_key(name) => false,
            None => {
                errs.at(
                    sp.clone(),
                    key,
                    format!("no field named '{name}' (declare it as [field.{name}])"),
                );
                false
            }
        }
    };
    ok &= field_ref(&format!("{what}.texture"), &o.texture, false, errs);
    if !o
        .tiles
        .iter()
        .all(|x| x.is_finite() && *x > 0.0 && *x <= 1e4)
    {
        errs.at(
            sp.clone(),
            &format!("{what}.tiles"),
            format!("{:?} must be positive", o.tiles),
        );
        ok = false;
    }
    if !(o.seam_width.is_finite() && (0.0..=0.5).contains(&o.seam_width)) {
        errs.at(
            sp.clone(),
            &format!("{what}.seam_width"),
            format!("{} is outside [0, 0.5]", o.seam_width),
        );
        ok = false;
    }
    let filter = match o.filter.parse::<Filter>() {
        Ok(f) => f,
        Err(e) => {
            errs.at(sp.clone(), &format!("{what}.filter"), e);
            ok = false;
            Filter::Quadrilinear
        }
    };
    let base = colour(errs, sp.clone(), &format!("{what}.base"), o.base);
    let silhouette = match &o.silhouette {
        None => None,
        Some(s) => {
            let key = |k: &str| format!("{what}.silhouette.{k}");
            if !(s.shell.is_finite() && s.shell > 0.0 && s.shell <= 1e3) {
                errs.at(
                    sp.clone(),
                    &key("shell"),
                    format!("{} is outside (0, 1000]", s.shell),
                );
                ok = false;
            }
            ok &= field_ref(&key("edge"), &s.edge, true, errs);
            if let Some(b) = &s.edge_back {
                ok &= field_ref(&key("edge_back"), b, true, errs);
            }
            let mu = match &s.mu {
                None => MuMode::Sum(o.tiles[0], o.tiles[1]),
                Some(m) => MuMode::parse(m).unwrap_or_else(|e| {
                    errs.at(sp.clone(), &key("mu"), e);
                    ok = false;
                    MuMode::U(1.0)
                }),
            };
            let mv = MvMode::parse(&s.mv).unwrap_or_else(|e| {
                errs.at(sp.clone(), &key("mv"), e);
                ok = false;
                MvMode::Visible
            });
            let scale = match &s.scale {
                None => ScaleMap::Constant,
                Some(text) => match parse_scale(text) {
                    Ok(m) => m,
                    Err(e) => {
                        errs.at(sp.clone(), &key("scale"), e);
                        ok = false;
                        ScaleMap::Constant
                    }
                },
            };
            Some(Silhouette {
                shell: s.shell,
                scale,
                edge: s.edge.clone(),
                edge_back: s.edge_back.clone(),
                mu,
                mv,
            })
        }
    };
    ok.then(|| Object {
        surface,
        placement: Placement {
            translate: Vec3::from(o.translate),
            scale: o.scale,
            rotate_y: o.rotate_y.to_radians(),
        },
        texture: o.texture.clone(),
        tiles: Vec2::new(o.tiles[0], o.tiles[1]),
        base,
        seam_width: o.seam_width,
        filter,
        silhouette,
    })
}

/// `noise:AMOUNT,FREQUENCY[,SEED]` (the `--scale` of `lumitex texture`).
pub fn parse_scale(s: &str) -> Result<ScaleMap> {
    let bad = || {
        Error::param(
            "scale",
            format!("'{s}' is not noise:AMOUNT,FREQUENCY[,SEED]"),
        )
    };
    let rest = s.strip_prefix("noise:").ok_or_else(bad)?;
    let v: Vec<&str> = rest.split(',').collect();
    if !(2..=3).contains(&v.len()) {
        return Err(bad());
    }
    let amount: f32 = v[0].trim().parse().map_err(|_| bad())?;
    let frequency: f32 = v[1].trim().parse().map_err(|_| bad())?;
    let seed: u64 = match v.get(2) {
        Some(x) => x.trim().parse().map_err(|_| bad())?,
        None => 1,
    };
    let m = ScaleMap::Noise {
        amount,
        frequency,
        seed,
    };
    m.check()?;
    Ok(m)
}

/// A stable 64-bit FNV-1a hash (cache keys: the same description gives the same name on
/// every machine and run).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The cache key of an authored field: its full description and the `.lfz` format version.
pub fn cache_key(req: &AuthorRequest) -> u64 {
    fnv1a(
        format!(
            "lumitex-author v{} patches {} lfz {}.{} {:?}",
            env!("CARGO_PKG_VERSION"),
            crate::author::patch::GENERATION,
            crate::lightfield::container::VERSION_MAJOR,
            crate::lightfield::container::VERSION_MINOR,
            req
        )
        .as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[output]
size = [64, 48]
frames = "0..4"
formats = ["png", "gif"]

[camera]
eye = [5, 4.5, 8.5]
look_at = [0.2, 1.3, 0]

[field.fur]
patch = "fur"
res = "16x16x4x4"
set = { density = 20, tip = [0.9, 0.8, 0.6] }

[field.edge]
patch = "fur-edge"
res = "16x8x4x4"

[[object]]
surface = "teapot"
texture = "fur"
silhouette = { shell = 0.18, edge = "edge" }

[[warp]]
kind = "wind"
amplitude = 0.1
"#;

    #[test]
    fn a_good_scene_parses_with_defaults_and_resolved_paths() {
        let s = parse(Path::new("s.toml"), Path::new("/scenes"), GOOD).unwrap();
        assert_eq!(s.output.folder, Path::new("/scenes/out"));
        let seeded = parse(
            Path::new("s.toml"),
            Path::new("."),
            &format!("seed = 7\n{GOOD}"),
        )
        .unwrap();
        let FieldSource::Author(r) = &seeded.fields["edge"] else {
            panic!()
        };
        assert_eq!(r.seed, 7);
        assert_eq!(
            (s.output.width, s.output.height, s.output.frames.len()),
            (64, 48, 4)
        );
        assert_eq!(s.output.formats, vec![Format::Png, Format::Gif]);
        assert_eq!(s.objects[0].tiles, Vec2::new(8.0, 6.0));
        assert_eq!(
            s.objects[0].silhouette.as_ref().unwrap().mu,
            MuMode::Sum(8.0, 6.0)
        );
        assert_eq!(s.warps.field.0.len(), 1);
        let FieldSource::Author(r) = &s.fields["fur"] else {
            panic!()
        };
        assert_eq!(r.counts, Counts::new(16, 16, 4, 4));
        assert!(format!("{:?}", r.patch).contains("density: 20"));
        assert_eq!(s.camera_at(3.0).eye, Vec3::new(5.0, 4.5, 8.5));
    }

    #[test]
    fn every_error_is_reported_with_its_line() {
        let bad = GOOD
            .replace("frames = \"0..4\"", "frames = \"4..1\"")
            .replace("set = { density = 20,", "set = { densty = 20,")
            .replace("surface = \"teapot\"", "surface = \"duck\"\ntiles = [0, 1]")
            .replace("[camera]", "[camera]\nlens = 1\nzoom = 2")
            + "\n[lights]\nx = 1\n[field.spare]\nfile = \"x.lfz\"\n";
        let e = parse(Path::new("s.toml"), Path::new("."), &bad)
            .unwrap_err()
            .to_string();
        for want in [
            "8 errors",
            "camera.lens: unknown key",
            "camera.zoom: unknown key",
            "field.spare: declared but used by no object",
            "line 4, column 1: output.frames",
            "line 16, column 9: field.fur.set.densty",
            "line 23, column 1: object[0].surface",
            "output.frames",
            "field.fur.set.densty",
            "object[0].surface",
            "object[0].tiles",
            "lights",
            "s.toml",
        ] {
            assert!(e.contains(want), "missing {want} in:\n{e}");
        }
    }

    #[test]
    fn cameras_orbit_and_keys() {
        let orbit = GOOD.replace(
            "eye = [5, 4.5, 8.5]\nlook_at = [0.2, 1.3, 0]",
            "orbit = { centre = [0, 1, 0], radius = 8, height = 3, period = 4 }",
        );
        let s = parse(Path::new("s.toml"), Path::new("."), &orbit).unwrap();
        let a = s.camera_at(0.0).eye;
        let b = s.camera_at(1.0).eye;
        assert!((a - Vec3::new(0.0, 4.0, 8.0)).length() < 1e-5, "{a}");
        assert!((b - Vec3::new(8.0, 4.0, 0.0)).length() < 1e-4, "{b}");
        let keys = GOOD.replace(
            "eye = [5, 4.5, 8.5]\nlook_at = [0.2, 1.3, 0]",
            "keys = [ { time = 0, eye = [0, 0, 5] }, { time = 2, eye = [0, 0, 9], fov = 20 } ]",
        );
        let s = parse(Path::new("s.toml"), Path::new("."), &keys).unwrap();
        let c = s.camera_at(1.0);
        assert!((c.eye.z - 7.0).abs() < 1e-5 && (c.fov_deg - 30.0).abs() < 1e-4);
        let both = GOOD.replace("[camera]", "[camera]\norbit = { radius = 1, period = 1 }");
        assert!(parse(Path::new("s.toml"), Path::new("."), &both).is_err());
    }

    #[test]
    fn lights_orbit_key_and_add_up_and_bad_ones_are_named() {
        let text = GOOD.to_string()
            + r#"
[light]
direction = [1, 0, 0]
orbit = { period = 4 }
colour = [1, 0, 0]
intensity = 2

[[light.extra]]
keys = [{ time = 0, position = [0, 3, 0] }, { time = 2, position = [4, 3, 0] }]
"#;
        let s = parse(Path::new("s.toml"), Path::new("."), &text).unwrap();
        assert_eq!(s.lights.len(), 2);
        let key = |t: f32| match s.lights_at(t)[0] {
            crate::trace::Light::Distant { to_light, colour } => (to_light, colour),
            _ => panic!("a distant key light"),
        };
        // A quarter turn about +y in a quarter period: +x → −z.
        assert!((key(1.0).0 - Vec3::NEG_Z).length() < 1e-5, "{}", key(1.0).0);
        assert!((key(4.0).0 - Vec3::X).length() < 1e-5);
        assert_eq!(key(0.0).1, Vec3::new(2.0, 0.0, 0.0));
        match s.lights_at(1.0)[1] {
            crate::trace::Light::Point { position, .. } => {
                assert!((position - Vec3::new(2.0, 3.0, 0.0)).length() < 1e-6)
            }
            _ => panic!("a point light"),
        }
        for (bad, key) in [
            (
                "direction = [1, 0, 0]\nposition = [0, 1, 0]",
                "light.position",
            ),
            ("direction = [0, 0, 0]", "light.direction"),
            ("intensity = -1", "light.intensity"),
            ("orbit = { period = 0 }", "light.orbit.period"),
            (
                "keys = [{ time = 0, direction = [1, 0, 0] }, { time = 1 }]",
                "light.keys[1]",
            ),
            (
                "[[light.extra]]\ncolour = [2, 0, 0]",
                "light.extra[0].colour",
            ),
        ] {
            let text = GOOD.to_string() + "\n[light]\n" + bad + "\n";
            let e = parse(Path::new("s.toml"), Path::new("."), &text)
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{bad}: {e}");
        }
        let nine = GOOD.to_string()
            + "\n[light]\n"
            + &"[[light.extra]]\ndirection = [0, 1, 0]\n".repeat(8);
        let e = parse(Path::new("s.toml"), Path::new("."), &nine)
            .unwrap_err()
            .to_string();
        assert!(e.contains("light.extra") && e.contains("at most 8"), "{e}");
        // A relightable field names a set size that exists.
        let e = parse(
            Path::new("s.toml"),
            Path::new("."),
            &GOOD.replace("res = \"16x8x4x4\"", "res = \"16x8x4x4\"\nlights = 7"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("field.edge.lights") && e.contains("6, 18"),
            "{e}"
        );
    }

    #[test]
    fn cache_keys_follow_the_description() {
        let s = parse(Path::new("s.toml"), Path::new("."), GOOD).unwrap();
        let FieldSource::Author(r) = &s.fields["fur"] else {
            panic!()
        };
        let mut r2 = r.clone();
        assert_eq!(cache_key(r), cache_key(&r2));
        r2.patch.set("density", "21").unwrap();
        assert_ne!(cache_key(r), cache_key(&r2));
    }
}
