//! Warp files (TOML): displacement stacks and vortices with keyframes. The scene-file
//! format reuses this schema. Every `[[warp]]` table is one field (they are summed); every
//! `[[vortex]]` one vortex. Unknown keys, wrong types and out-of-range values are errors
//! that name the file, line, column and key. Reference: `docs/warps.md`.

use std::path::Path;

use glam::Vec2;
use serde::Deserialize;

use super::fields::{
    Axis, Bezier, DisplacementField, Periodic, Repulse, RepulsePoint, Slider, SplineDistortion,
    Stack, TimeLoop, TurbulentWarp, Wind,
};
use super::keyframe::{Interp, Keyed};
use super::vortex::{Vortex, VortexField};
use crate::error::{Error, Result};

#[derive(Deserialize, Debug, Clone, Copy, Default, PartialEq)]
#[serde(rename_all = "lowercase")]
pub enum InterpSpec {
    #[default]
    Linear,
    Smooth,
}

impl From<InterpSpec> for Interp {
    fn from(i: InterpSpec) -> Interp {
        match i {
            InterpSpec::Linear => Interp::Linear,
            InterpSpec::Smooth => Interp::Smooth,
        }
    }
}

/// One field of the stack, chosen by its `kind` key.
#[derive(Debug)]
pub enum WarpSpec {
    Turbulence(NoiseSpec),
    Wind(WindSpec),
    Spline(SplineSpec),
    Slider(SliderSpec),
    Repulse(RepulseSpec),
}

fn d_amp() -> f32 {
    0.1
}
fn d_one() -> f32 {
    1.0
}
fn d_freq() -> f32 {
    4.0
}
fn d_seed() -> u64 {
    1
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    #[serde(default = "d_amp")]
    pub amplitude: f32,
    #[serde(default = "d_freq")]
    pub frequency: f32,
    #[serde(default = "d_one")]
    pub speed: f32,
    #[serde(default = "d_seed")]
    pub seed: u64,
    pub period: Option<[f32; 2]>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    #[serde(default = "d_amp")]
    pub amplitude: f32,
    #[serde(default = "d_freq")]
    pub frequency: f32,
    #[serde(default = "d_one")]
    pub speed: f32,
    pub rise: Option<f32>,
    pub swirl: Option<f32>,
    #[serde(default = "d_seed")]
    pub seed: u64,
    pub period: Option<[f32; 2]>,
}

/// A curve's control levels: constant `points`, or keyframed `keys`.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct CurveKey {
    pub time: f32,
    pub points: Vec<f32>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct SplineSpec {
    #[serde(default = "d_one")]
    pub amplitude: f32,
    pub centre: Option<[f32; 2]>,
    #[serde(default)]
    pub interpolation: InterpSpec,
    pub points: Option<Vec<f32>>,
    pub keys: Option<Vec<CurveKey>>,
    pub points_t: Option<Vec<f32>>,
    pub keys_t: Option<Vec<CurveKey>>,
    pub period: Option<[f32; 2]>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct SliderSpec {
    #[serde(default = "d_one")]
    pub amplitude: f32,
    #[serde(default)]
    pub interpolation: InterpSpec,
    pub points_s: Option<Vec<f32>>,
    pub keys_s: Option<Vec<CurveKey>>,
    pub points_t: Option<Vec<f32>>,
    pub keys_t: Option<Vec<CurveKey>>,
    pub period: Option<[f32; 2]>,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
pub enum AxisSpec {
    S,
    T,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct PointKey {
    pub time: f32,
    pub position: Option<[f32; 2]>,
    pub strength: Option<f32>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub position: [f32; 2],
    pub strength: f32,
    pub axis: AxisSpec,
    #[serde(default)]
    pub keys: Vec<PointKey>,
}

fn d_core() -> f32 {
    0.02
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RepulseSpec {
    #[serde(default = "d_one")]
    pub amplitude: f32,
    #[serde(default = "d_core")]
    pub core: f32,
    #[serde(default)]
    pub interpolation: InterpSpec,
    #[serde(default)]
    pub point: Vec<PointSpec>,
    pub period: Option<[f32; 2]>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct VortexKey {
    pub time: f32,
    pub centre: Option<[f32; 2]>,
    pub strength: Option<f32>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct VortexSpec {
    pub centre: [f32; 2],
    /// Peak rotation in radians.
    pub strength: f32,
    pub radius: f32,
    #[serde(default)]
    pub interpolation: InterpSpec,
    #[serde(default)]
    pub keys: Vec<VortexKey>,
}

fn finite(field: &str, v: f32) -> Result<f32> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::param(field, format!("{v} is not a finite number")))
    }
}

fn positive(field: &str, v: f32) -> Result<f32> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::param(field, format!("{v} must be positive")))
    }
}

fn curve(
    field: &str,
    points: &Option<Vec<f32>>,
    keys: &Option<Vec<CurveKey>>,
    interp: InterpSpec,
    default: &[f32],
) -> Result<Bezier> {
    match (points, keys) {
        (Some(_), Some(_)) => Err(Error::param(field, "give either points or keys, not both")),
        (None, Some(keys)) => {
            let n = keys.first().map_or(0, |k| k.points.len());
            if keys.iter().any(|k| k.points.len() != n) {
                return Err(Error::param(
                    format!("{field}.keys"),
                    "every key must list the same number of points",
                ));
            }
            let mut per_point = Vec::new();
            for i in 0..n {
                let ks = keys
                    .iter()
                    .map(|k| {
                        Ok((
                            finite(&format!("{field}.keys.time"), k.time)?,
                            finite(&format!("{field}.keys.points"), k.points[i])?,
                        ))
                    })
                    .collect::<Result<Vec<_>>>()?;
                per_point.push(Keyed::new(ks, interp.into())?);
            }
            Bezier::new(per_point).map_err(|e| Error::param(field, e.to_string()))
        }
        (p, None) => {
            let levels = p.as_deref().unwrap_or(default);
            for &l in levels {
                finite(&format!("{field}.points"), l)?;
            }
            Bezier::constant(levels).map_err(|e| Error::param(field, e.to_string()))
        }
    }
}

fn periodic(
    inner: Box<dyn DisplacementField>,
    period: Option<[f32; 2]>,
) -> Result<Box<dyn DisplacementField>> {
    Ok(match period {
        None => inner,
        Some([px, py]) => Box::new(Periodic {
            inner,
            period_x: Some(positive("period", px)?),
            period_y: Some(positive("period", py)?),
        }),
    })
}

impl WarpSpec {
    /// Builds the field, checking every value.
    pub fn build(&self) -> Result<Box<dyn DisplacementField>> {
        match self {
            WarpSpec::Turbulence(s) => {
                let f = TurbulentWarp::new(
                    finite("amplitude", s.amplitude)?,
                    positive("frequency", s.frequency)?,
                    finite("speed", s.speed)?,
                    s.seed,
                );
                periodic(Box::new(f), s.period)
            }
            WarpSpec::Wind(s) => {
                let mut f = Wind::new(
                    finite("amplitude", s.amplitude)?,
                    positive("frequency", s.frequency)?,
                    finite("speed", s.speed)?,
                    s.seed,
                );
                if let Some(r) = s.rise {
                    f.rise = finite("rise", r)?;
                }
                if let Some(r) = s.swirl {
                    f.swirl = finite("swirl", r)?;
                }
                periodic(Box::new(f), s.period)
            }
            WarpSpec::Spline(s) => {
                let c = s.centre.unwrap_or([0.5, 0.5]);
                let f = SplineDistortion {
                    amplitude: finite("amplitude", s.amplitude)?,
                    curve_s: curve(
                        "spline",
                        &s.points,
                        &s.keys,
                        s.interpolation,
                        &[0.0, 0.5, 0.0],
                    )?,
                    curve_t: if s.points_t.is_some() || s.keys_t.is_some() {
                        Some(curve(
                            "spline_t",
                            &s.points_t,
                            &s.keys_t,
                            s.interpolation,
                            &[],
                        )?)
                    } else {
                        None
                    },
                    centre: Vec2::new(finite("centre", c[0])?, finite("centre", c[1])?),
                };
                periodic(Box::new(f), s.period)
            }
            WarpSpec::Slider(s) => {
                let f = Slider {
                    amplitude: finite("amplitude", s.amplitude)?,
                    curve_s: curve(
                        "slider_s",
                        &s.points_s,
                        &s.keys_s,
                        s.interpolation,
                        &[0.0, 0.05, 0.0],
                    )?,
                    curve_t: curve(
                        "slider_t",
                        &s.points_t,
                        &s.keys_t,
                        s.interpolation,
                        &[0.0, 0.0],
                    )?,
                };
                periodic(Box::new(f), s.period)
            }
            WarpSpec::Repulse(s) => {
                let mut points = Vec::new();
                for (i, p) in s.point.iter().enumerate() {
                    let f = |n: &str| format!("point[{i}].{n}");
                    let pos0 = Vec2::new(
                        finite(&f("position"), p.position[0])?,
                        finite(&f("position"), p.position[1])?,
                    );
                    let k0 = finite(&f("strength"), p.strength)?;
                    let (position, strength) = if p.keys.is_empty() {
                        (Keyed::constant(pos0), Keyed::constant(k0))
                    } else {
                        let mut pk = vec![];
                        let mut sk = vec![];
                        for k in &p.keys {
                            let t = finite(&f("keys.time"), k.time)?;
                            let pos = k.position.map(|q| Vec2::new(q[0], q[1])).unwrap_or(pos0);
                            finite(&f("keys.position"), pos.x)?;
                            finite(&f("keys.position"), pos.y)?;
                            pk.push((t, pos));
                            sk.push((t, finite(&f("keys.strength"), k.strength.unwrap_or(k0))?));
                        }
                        (
                            Keyed::new(pk, s.interpolation.into())?,
                            Keyed::new(sk, s.interpolation.into())?,
                        )
                    };
                    points.push(RepulsePoint {
                        position,
                        strength,
                        axis: if p.axis == AxisSpec::S {
                            Axis::S
                        } else {
                            Axis::T
                        },
                    });
                }
                if points.is_empty() {
                    points.push(RepulsePoint {
                        position: Keyed::constant(Vec2::splat(0.5)),
                        strength: Keyed::constant(0.005),
                        axis: Axis::S,
                    });
                }
                let f = Repulse {
                    amplitude: finite("amplitude", s.amplitude)?,
                    points,
                    core: positive("core", s.core)?,
                };
                periodic(Box::new(f), s.period)
            }
        }
    }
}

impl VortexSpec {
    pub fn build(&self) -> Result<Vortex> {
        let c0 = Vec2::new(
            finite("vortex.centre", self.centre[0])?,
            finite("vortex.centre", self.centre[1])?,
        );
        let s0 = finite("vortex.strength", self.strength)?;
        let (centre, strength) = if self.keys.is_empty() {
            (Keyed::constant(c0), Keyed::constant(s0))
        } else {
            let ck = self
                .keys
                .iter()
                .map(|k| {
                    (
                        k.time,
                        k.centre.map(|c| Vec2::new(c[0], c[1])).unwrap_or(c0),
                    )
                })
                .collect();
            let sk = self
                .keys
                .iter()
                .map(|k| (k.time, k.strength.unwrap_or(s0)))
                .collect();
            (
                Keyed::new(ck, self.interpolation.into())?,
                Keyed::new(sk, self.interpolation.into())?,
            )
        };
        Ok(Vortex {
            centre,
            strength,
            radius: positive("vortex.radius", self.radius)?,
        })
    }
}

/// A parsed warp file: the summed field (empty when there is no `[[warp]]`) and the
/// vortices.
#[derive(Debug)]
pub struct Warps {
    pub field: Stack,
    pub vortex: VortexField,
}

impl Warps {
    pub fn is_empty(&self) -> bool {
        self.field.0.is_empty() && self.vortex.vortices.is_empty()
    }
}

/// The file's top level, each table kept with its byte span for error locations.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    warp: Vec<toml::Spanned<toml::Table>>,
    #[serde(default)]
    vortex: Vec<toml::Spanned<toml::Table>>,
}

/// Locates a deserialisation error inside a table: the line of the first key of the
/// error's path within the table's span (the table's first line when not found).
pub(crate) fn locate(text: &str, span: std::ops::Range<usize>, path: &str) -> (usize, usize) {
    let key = path
        .split(['.', '['])
        .find(|k| !k.is_empty() && *k != "?")
        .unwrap_or("");
    // The span may cover only the table's header: search on to the next header.
    let start = span.start.min(text.len());
    let body = &text[start..];
    let mut offset = start;
    for (n, line) in body.split_inclusive('\n').enumerate() {
        let trimmed = line.trim_start();
        if n > 0 && trimmed.starts_with('[') && offset >= span.end {
            break;
        }
        if !key.is_empty()
            && trimmed.starts_with(key)
            && trimmed[key.len()..].trim_start().starts_with('=')
        {
            return line_col(text, offset + (line.len() - trimmed.len()));
        }
        offset += line.len();
    }
    line_col(text, span.start)
}

fn typed<T: serde::de::DeserializeOwned>(
    name: &Path,
    text: &str,
    what: &str,
    table: &toml::Spanned<toml::Table>,
) -> Result<T> {
    typed_table(name, text, what, table.span(), table.get_ref().clone())
}

pub(crate) fn typed_table<T: serde::de::DeserializeOwned>(
    name: &Path,
    text: &str,
    what: &str,
    span: std::ops::Range<usize>,
    table: toml::Table,
) -> Result<T> {
    let value = toml::Value::Table(table);
    serde_path_to_error::deserialize(value).map_err(|e| {
        let mut path = e.path().to_string();
        let msg = e.inner().to_string();
        // An unknown key is reported at the table: take its name from the message.
        if let Some(rest) = msg.strip_prefix("unknown field `") {
            if let Some(k) = rest.split('`').next() {
                // serde_path_to_error's path may already end at the unknown key.
                let ends_at_key = path == k || path.ends_with(&format!(".{k}"));
                path = if path == "." || path.is_empty() {
                    k.to_string()
                } else if ends_at_key {
                    path
                } else {
                    format!("{path}.{k}")
                };
            }
        }
        let (line, col) = locate(text, span.clone(), &path);
        let key = if path == "." || path.is_empty() {
            what.to_string()
        } else {
            format!("{what}.{path}")
        };
        Error::format(name, format!("line {line}, column {col}: {key}"), msg)
    })
}

/// Parses warp TOML text (`name` is used in errors); `loop = true` is refused (no
/// animation length is known: [`parse_warps_looped`]).
pub fn parse_warps(name: &Path, text: &str) -> Result<Warps> {
    parse_warps_looped(name, text, None)
}

/// [`parse_warps`] for an animation `length` seconds long: what `loop = true` loops over.
pub fn parse_warps_looped(name: &Path, text: &str, length: Option<f32>) -> Result<Warps> {
    let raw: RawFile = toml::from_str(text).map_err(|e| {
        let (line, col) = e
            .span()
            .map(|sp| line_col(text, sp.start))
            .unwrap_or((0, 0));
        Error::format(
            name,
            format!("line {line}, column {col}"),
            e.message().to_string(),
        )
    })?;
    warps_from_tables(name, text, &raw.warp, &raw.vortex, length)
}

/// Builds warps from `[[warp]]` and `[[vortex]]` tables of a larger TOML document (scene
/// files), with errors located in `text`. Every kind takes `loop = SECONDS` (periodic in
/// time with that period, exactly: [`TimeLoop`]) or `loop = true` (over the animation's
/// `length`).
pub fn warps_from_tables(
    name: &Path,
    text: &str,
    warps: &[toml::Spanned<toml::Table>],
    vortices: &[toml::Spanned<toml::Table>],
    length: Option<f32>,
) -> Result<Warps> {
    let mut field = Stack::default();
    for (i, t) in warps.iter().enumerate() {
        let what = format!("warp[{i}]");
        // Dispatch on `kind` first, so that errors inside the table keep their key path.
        let mut table = t.get_ref().clone();
        let (line, col) = line_col(text, t.span().start);
        let kind = match table.remove("kind") {
            Some(toml::Value::String(k)) => k,
            Some(_) => {
                return Err(Error::format(
                    name,
                    format!("line {line}, column {col}: {what}.kind"),
                    "must be a string",
                ))
            }
            None => {
                return Err(Error::format(
                    name,
                    format!("line {line}, column {col}: {what}.kind"),
                    "missing (turbulence, wind, spline, slider or repulse)",
                ))
            }
        };
        let looping = match table.remove("loop") {
            None | Some(toml::Value::Boolean(false)) => None,
            Some(toml::Value::Boolean(true)) => Some(length.ok_or_else(|| {
                Error::format(
                    name,
                    format!("line {line}, column {col}: {what}.loop"),
                    "loop = true loops over the animation, and this one has no length (one time is rendered): give loop = SECONDS",
                )
            })?),
            Some(v) => {
                let p = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
                match p {
                    Some(p) if p.is_finite() && p > 0.0 => Some(p as f32),
                    _ => {
                        return Err(Error::format(
                            name,
                            format!("line {line}, column {col}: {what}.loop"),
                            format!("{v} is not true, false or a positive period in seconds"),
                        ))
                    }
                }
            }
        };
        let sp = t.span();
        let spec = match kind.as_str() {
            "turbulence" => WarpSpec::Turbulence(typed_table(name, text, &what, sp, table)?),
            "wind" => WarpSpec::Wind(typed_table(name, text, &what, sp, table)?),
            "spline" => WarpSpec::Spline(typed_table(name, text, &what, sp, table)?),
            "slider" => WarpSpec::Slider(typed_table(name, text, &what, sp, table)?),
            "repulse" => WarpSpec::Repulse(typed_table(name, text, &what, sp, table)?),
            other => {
                return Err(Error::format(name, format!("line {line}, column {col}: {what}.kind"), format!("unknown kind '{other}' (expected turbulence, wind, spline, slider or repulse)")));
            }
        };
        let (line, _) = line_col(text, t.span().start);
        let built = spec
            .build()
            .map_err(|e| Error::format(name, format!("line {line}: {what}"), e.to_string()))?;
        field.0.push(match looping {
            Some(period) => Box::new(TimeLoop {
                inner: built,
                period,
            }),
            None => built,
        });
    }
    let mut vortex = VortexField::default();
    for (i, t) in vortices.iter().enumerate() {
        let what = format!("vortex[{i}]");
        let spec: VortexSpec = typed(name, text, &what, t)?;
        let (line, _) = line_col(text, t.span().start);
        vortex.vortices.push(
            spec.build()
                .map_err(|e| Error::format(name, format!("line {line}: {what}"), e.to_string()))?,
        );
    }
    Ok(Warps { field, vortex })
}

/// Reads a warp file.
pub fn load_warps(path: &Path) -> Result<Warps> {
    load_warps_looped(path, None)
}

/// Reads a warp file for an animation `length` seconds long ([`parse_warps_looped`]).
pub fn load_warps_looped(path: &Path, length: Option<f32>) -> Result<Warps> {
    let text = crate::input::read_text(path)?;
    parse_warps_looped(path, &text, length)
}

/// 1-based line and column of byte offset `at`.
pub fn line_col(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

/// One warp from the command line: `kind`, optional amplitude/speed, and `key=value`
/// settings (values in TOML syntax; bare words are taken as strings).
pub fn warp_from_flags(
    kind: &str,
    amplitude: Option<f32>,
    speed: Option<f32>,
    set: &[String],
) -> Result<Warps> {
    warp_from_flags_looped(kind, amplitude, speed, set, None)
}

/// [`warp_from_flags`] for an animation `length` seconds long (`--set loop=true`).
pub fn warp_from_flags_looped(
    kind: &str,
    amplitude: Option<f32>,
    speed: Option<f32>,
    set: &[String],
    length: Option<f32>,
) -> Result<Warps> {
    let mut text = format!("[[warp]]\nkind = {}\n", toml_value(kind));
    if let Some(a) = amplitude {
        text += &format!("amplitude = {}\n", toml_float(a));
    }
    if let Some(s) = speed {
        text += &format!("speed = {}\n", toml_float(s));
    }
    for kv in set {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| Error::param("set", format!("'{kv}' is not key=value")))?;
        let k = k.trim();
        if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(Error::param(
                "set",
                format!("'{k}' is not a parameter name"),
            ));
        }
        text += &format!("{k} = {}\n", toml_value(v.trim()));
    }
    parse_warps_looped(Path::new("--set"), &text, length)
}

fn toml_float(v: f32) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        "nan".into()
    }
}

fn toml_value(v: &str) -> String {
    // A valid TOML value stays as it is; anything else becomes a string.
    match toml::from_str::<toml::Table>(&format!("x = {v}")) {
        Ok(_) => v.to_string(),
        Err(_) => format!("{v:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_kind_with_keyframes() {
        let w = parse_warps(
            Path::new("w.toml"),
            r#"
[[warp]]
kind = "turbulence"
amplitude = 0.05
period = [1.0, 1.0]

[[warp]]
kind = "spline"
interpolation = "smooth"
keys = [ { time = 0.0, points = [0.0, 0.0, 0.0] }, { time = 2.0, points = [0.0, 1.0, 0.0] } ]

[[warp]]
kind = "slider"
points_s = [0.0, 0.1]

[[warp]]
kind = "wind"

[[warp]]
kind = "repulse"
[[warp.point]]
position = [0.5, 0.5]
strength = 0.01
axis = "t"
keys = [ { time = 0.0, strength = 0.0 }, { time = 1.0, strength = 0.02 } ]

[[vortex]]
centre = [0.5, 0.5]
strength = 1.0
radius = 0.2
"#,
        )
        .unwrap();
        assert_eq!(w.field.0.len(), 5);
        assert_eq!(w.vortex.vortices.len(), 1);
    }

    #[test]
    fn errors_name_line_column_and_key() {
        let e = parse_warps(
            Path::new("w.toml"),
            "[[warp]]\nkind = \"wind\"\nfrequncy = 3\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("w.toml") && e.contains("line 3") && e.contains("frequncy"),
            "{e}"
        );
        let e = parse_warps(
            Path::new("w.toml"),
            "# c\n[[warp]]\nkind = \"turbulence\"\nfrequency = \"high\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("line 4, column 1: warp[0].frequency") && e.contains("invalid type"),
            "{e}"
        );
        let e = parse_warps(
            Path::new("w.toml"),
            "[[warp]]\nkind = \"wind\"\n[[warp]]\nkind = \"spline\"\npoints = [0.0, true]\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 5") && e.contains("warp[1].points"), "{e}");
        let e = parse_warps(
            Path::new("w.toml"),
            "[[warp]]\nkind = \"turbulence\"\nfrequency = -1.0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("warp[0]") && e.contains("frequency") && e.contains("positive"),
            "{e}"
        );
        let e = parse_warps(Path::new("w.toml"), "[[warp]]\nkind = \"vortex\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("vortex") && e.contains("line"), "{e}");
    }

    #[test]
    fn flags_reuse_the_schema() {
        let w = warp_from_flags(
            "turbulence",
            Some(0.2),
            Some(2.0),
            &["frequency=8".into(), "seed=3".into()],
        )
        .unwrap();
        assert_eq!(w.field.0.len(), 1);
        assert!((w.field.bound() - 0.1).abs() < 1e-6);
        let e = warp_from_flags("wind", None, None, &["gust=3".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("gust"), "{e}");
        let e = warp_from_flags("turbulence", Some(f32::NAN), None, &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("amplitude"), "{e}");
    }
}
