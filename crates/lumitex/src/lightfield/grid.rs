//! Image grids: a folder of camera images taken from a grid of positions on the ST plane
//! (thesis Fig 2.4: "a camera placed at each point on the ST plane"), imported as one
//! slab and exported as one PNG per ST camera plus a contact sheet (thesis Fig 3.4).
//!
//! Layouts read:
//! - **Stanford Light Field Archive**: `out_YY_XX_<y>_<x>.png`, grid row YY, column XX,
//!   camera position (y, x) in the name.
//! - **HCI 4D benchmark**: `input_Cam000.png`… (index = row·num_cams_x + column, row 0 at
//!   the top) with `parameters.cfg` (focal length, sensor size, baseline, focus distance).
//! - **Pattern**: any naming with `{s}`, `{t}` (optionally zero-padded, `{s:03}`) or
//!   `{i}` (= t·S + s) and a grid size.
//! - **lumitex**: what [`export_grid`] writes (`lumitex-grid.txt` sidecar), lossless.
//!
//! World frame of imported slabs: the focal (UV) plane at z = 0, the camera (ST) plane at
//! z = focus distance, cameras looking down −z; image x → +u (world +x), image rows
//! top to bottom → +v (world −y); camera columns → +s, camera rows → +t likewise.

use std::path::{Path, PathBuf};

use glam::Vec3;
use rayon::prelude::*;

use super::slab::{Counts, LightField, Plane, Slab, SlabGeometry};
use crate::error::{Error, Limits, Result};
use crate::output::{create_dir, save_png_rgba8, write_atomic};

/// Most cameras (ST images) in one imported grid.
pub const MAX_CAMERAS: u64 = 1 << 20;

/// Checks a camera grid's size before anything is allocated for it.
fn check_cameras(file: &Path, field: &str, ns: u64, nt: u64) -> Result<()> {
    if ns == 0 || nt == 0 {
        return Err(Error::format(file, field, "camera grid is empty"));
    }
    if ns * nt > MAX_CAMERAS {
        return Err(Error::limit(
            file,
            format!("{field} ({ns}x{nt} cameras)"),
            (ns * nt) as u128,
            MAX_CAMERAS as u128,
        ));
    }
    Ok(())
}

/// Name of the sidecar that [`export_grid`] writes.
pub const SIDECAR: &str = "lumitex-grid.txt";

/// Which naming a folder of images follows.
#[derive(Clone, Debug, PartialEq)]
pub enum GridFormat {
    Stanford,
    Hci,
    /// `pattern` relative to the folder, grid of `ns` × `nt` cameras.
    Pattern {
        pattern: String,
        ns: u32,
        nt: u32,
    },
    Lumitex,
}

/// Geometry the user supplies where the format carries none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GridGeometry {
    /// Distance from the camera (ST) plane to the focal (UV) plane.
    pub focus: Option<f32>,
    /// Width × height of the ST plane (the cameras' extent plus half a spacing each side).
    pub st_size: Option<(f32, f32)>,
    /// Width × height of the focal (UV) plane region the images cover.
    pub uv_size: Option<(f32, f32)>,
    /// Re-align the views so that a chosen depth lands on the focal plane ([`Align`]).
    pub align: Option<Align>,
}

/// How `lumitex import --align` places the focal plane of a camera grid whose images do
/// not say (Stanford, pattern grids). Views on a grid see a point at one depth move by the
/// same number of pixels from one camera to the next (its disparity, d px per camera);
/// the two-plane parameterisation puts zero disparity on the UV plane, so each view is
/// shifted by −d·(its offset from the grid's centre, in cameras) — bilinear, clamped at
/// the image edges — to bring that depth onto it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Align {
    /// The disparity that best aligns the views: the least variance across views after
    /// shifting, searched coarse to fine over ± a quarter of the image across the grid.
    Auto,
    /// A given disparity (px per camera).
    Shift(f32),
}

fn check_positive(field: &str, v: f32) -> Result<f32> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::param(
            field,
            format!("{v} must be a positive finite number"),
        ))
    }
}

/// Centred, axis-aligned slab geometry in the import frame (see module docs).
fn frame_geometry(
    st: (f32, f32),
    uv: (f32, f32),
    focus: f32,
    st_centre: Vec3,
) -> Result<SlabGeometry> {
    check_positive("st-size", st.0)?;
    check_positive("st-size", st.1)?;
    check_positive("uv-size", uv.0)?;
    check_positive("uv-size", uv.1)?;
    check_positive("focus", focus)?;
    let c = Vec3::new(st_centre.x, st_centre.y, 0.0);
    Ok(SlabGeometry {
        uv: Plane::new(
            c + Vec3::new(-uv.0 / 2.0, uv.1 / 2.0, 0.0),
            Vec3::X * uv.0,
            -Vec3::Y * uv.1,
        ),
        st: Plane::new(
            c + Vec3::new(-st.0 / 2.0, st.1 / 2.0, focus),
            Vec3::X * st.0,
            -Vec3::Y * st.1,
        ),
    })
}

/// Detects a folder's layout.
pub fn detect_format(dir: &Path) -> Result<GridFormat> {
    if dir.join(SIDECAR).is_file() {
        return Ok(GridFormat::Lumitex);
    }
    if dir.join("parameters.cfg").is_file() {
        return Ok(GridFormat::Hci);
    }
    let names = list_dir(dir)?;
    if names.iter().any(|n| parse_stanford_name(n).is_some()) {
        return Ok(GridFormat::Stanford);
    }
    Err(Error::format(
        dir,
        "format",
        "no lumitex-grid.txt, parameters.cfg (HCI) or out_YY_XX_y_x.png (Stanford) images: give --format pattern --pattern NAME --grid SxT",
    ))
}

fn list_dir(dir: &Path) -> Result<Vec<String>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, "listing folder", e))?;
    let mut names = Vec::new();
    for e in rd {
        let e = e.map_err(|e| Error::io(dir, "listing folder", e))?;
        if let Some(n) = e.file_name().to_str() {
            names.push(n.to_string());
        }
    }
    names.sort();
    Ok(names)
}

/// `out_YY_XX_<y>_<x>[_].png` → (row, column, y, x).
fn parse_stanford_name(name: &str) -> Option<(u32, u32, f32, f32)> {
    let stem = name
        .strip_suffix(".png")
        .or_else(|| name.strip_suffix(".PNG"))?;
    let parts: Vec<&str> = stem.split('_').collect();
    if parts.len() < 5
        || parts[0] != "out"
        || parts.len() > 6
        || (parts.len() == 6 && !parts[5].is_empty())
    {
        return None;
    }
    Some((
        parts[1].parse().ok()?,
        parts[2].parse().ok()?,
        parts[3].parse().ok()?,
        parts[4].parse().ok()?,
    ))
}

/// Loads images `paths[t][s]` (row-major over ST) into one slab's samples.
fn load_images(
    paths: &[PathBuf],
    ns: u32,
    nt: u32,
    limits: &Limits,
    dir: &Path,
) -> Result<(Counts, Vec<[u8; 4]>)> {
    let first = paths
        .first()
        .ok_or_else(|| Error::format(dir, "images", "no images"))?;
    let (w, h) = image::image_dimensions(first).map_err(|e| img_err(first, e))?;
    let counts = Counts::new(w, h, ns, nt);
    limits.check_counts(dir, "grid", counts.as_array().map(u64::from))?;
    let mut samples = vec![[0u8; 4]; counts.len()];
    samples
        .par_chunks_mut(counts.uv_len())
        .zip(paths.par_iter())
        .try_for_each(|(dst, p)| {
            let img = image::open(p).map_err(|e| img_err(p, e))?.to_rgba8();
            if img.dimensions() != (w, h) {
                return Err(Error::format(
                    p,
                    "size",
                    format!("image is {}x{}, but {} is {w}x{h}: all images of a grid must have one size", img.width(), img.height(), first.display()),
                ));
            }
            for (d, s) in dst.iter_mut().zip(img.as_raw().chunks_exact(4)) {
                *d = [s[0], s[1], s[2], s[3]];
            }
            Ok(())
        })?;
    Ok((counts, samples))
}

fn img_err(p: &Path, e: image::ImageError) -> Error {
    match e {
        image::ImageError::IoError(io) => Error::io(p, "reading image", io),
        other => Error::format(p, "image", other.to_string()),
    }
}

fn require_files(paths: &[PathBuf]) -> Result<()> {
    for p in paths {
        if !p.is_file() {
            return Err(Error::format(p, "images", "missing grid image"));
        }
    }
    Ok(())
}

/// Imports a folder of camera images as a one-slab light field.
pub fn import_grid(
    dir: &Path,
    format: Option<GridFormat>,
    geom: GridGeometry,
) -> Result<LightField> {
    import_grid_with(dir, format, geom, &Limits::default())
}

pub fn import_grid_with(
    dir: &Path,
    format: Option<GridFormat>,
    geom: GridGeometry,
    limits: &Limits,
) -> Result<LightField> {
    let format = match format {
        Some(f) => f,
        None => detect_format(dir)?,
    };
    // Formats that carry their own geometry take no overrides: refused rather than
    // silently ignored.
    if matches!(format, GridFormat::Lumitex | GridFormat::Hci) {
        let given: Vec<&str> = [
            ("focus", geom.focus.is_some()),
            ("st-size", geom.st_size.is_some()),
            ("uv-size", geom.uv_size.is_some()),
            ("align", geom.align.is_some()),
        ]
        .iter()
        .filter(|f| f.1)
        .map(|f| f.0)
        .collect();
        if let Some(first) = given.first() {
            let (what, from) = match format {
                GridFormat::Hci => ("an HCI grid", "parameters.cfg"),
                _ => ("a lumitex grid", SIDECAR),
            };
            return Err(Error::param(
                *first,
                format!(
                    "--{} cannot be given for {what}: its {from} sets the focal plane and both plane sizes",
                    given.join(", --")
                ),
            ));
        }
    }
    let mut aligned = None;
    let mut lf = match &format {
        GridFormat::Lumitex => return import_lumitex(dir, limits),
        GridFormat::Stanford => {
            let (lf, a) = import_stanford(dir, geom, limits)?;
            aligned = a;
            lf
        }
        GridFormat::Hci => import_hci(dir, limits)?,
        GridFormat::Pattern { pattern, ns, nt } => {
            check_cameras(dir, "grid", *ns as u64, *nt as u64)?;
            let mut paths = Vec::new();
            for t in 0..*nt {
                for s in 0..*ns {
                    paths.push(dir.join(expand_pattern(pattern, s, t, t * ns + s)?));
                }
            }
            require_files(&paths)?;
            let (counts, mut samples) = load_images(&paths, *ns, *nt, limits, dir)?;
            aligned = align_views(geom.align, counts, &mut samples);
            let st = geom.st_size.unwrap_or((*ns as f32, *nt as f32));
            let g = frame_geometry(
                st,
                geom.uv_size.unwrap_or(st),
                geom.focus.unwrap_or(st.0.max(st.1)),
                Vec3::ZERO,
            )?;
            LightField::new(vec![Slab::from_samples(g, counts, samples)?])
        }
    };
    // What identifies the data, not where it sat: the layout, the grid and a hash of
    // the samples (the same images imported from two folders give the same file, and no
    // local path leaks into files people share).
    let s = &lf.slabs[0];
    let source = format!(
        "{} grid of {}x{} cameras, {}x{} pixels, samples fnv1a {:016x}",
        match format {
            GridFormat::Stanford => "Stanford light field archive",
            GridFormat::Hci => "HCI 4D benchmark",
            GridFormat::Pattern { .. } => "pattern-named",
            GridFormat::Lumitex => "lumitex",
        },
        s.counts().ns,
        s.counts().nt,
        s.counts().nu,
        s.counts().nv,
        crate::scene::fnv1a(s.bytes())
    );
    lf.metadata.push(("source".into(), source));
    if let Some(d) = aligned {
        lf.metadata.push((
            "aligned".into(),
            format!(
                "views shifted to align a disparity of {d:.3} px per camera on the focal plane"
            ),
        ));
    }
    Ok(lf)
}

/// Applies `align` to a grid's samples; the disparity used, if any.
fn align_views(align: Option<Align>, counts: Counts, samples: &mut [[u8; 4]]) -> Option<f32> {
    let d = match align? {
        Align::Auto => estimate_disparity(counts, samples),
        Align::Shift(d) => d,
    };
    shift_views(counts, samples, d);
    Some(d)
}

/// A view's offset from the grid's centre, in cameras.
fn offset(counts: Counts, s: u32, t: u32) -> (f32, f32) {
    (
        s as f32 - (counts.ns as f32 - 1.0) / 2.0,
        t as f32 - (counts.nt as f32 - 1.0) / 2.0,
    )
}

/// Bilinear sample of a `w`×`h` single-channel image at (x, y), clamped to its edges.
pub(crate) fn bilinear(img: &[f32], w: usize, h: usize, x: f32, y: f32) -> f32 {
    let x = x.clamp(0.0, (w - 1) as f32);
    let y = y.clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let a = img[y0 * w + x0] * (1.0 - fx) + img[y0 * w + x1] * fx;
    let b = img[y1 * w + x0] * (1.0 - fx) + img[y1 * w + x1] * fx;
    a * (1.0 - fy) + b * fy
}

/// The disparity (px per camera) whose shift best aligns the views ([`Align::Auto`]): on
/// luminance box-filtered to at most 128 px a side, the mean over pixels (those every
/// shifted view covers) of the variance across views, minimised over a coarse sweep and
/// then a fine one around the best.
pub fn estimate_disparity(counts: Counts, samples: &[[u8; 4]]) -> f32 {
    let (nu, nv) = (counts.nu as usize, counts.nv as usize);
    let k = nu.max(nv).div_ceil(128).max(1);
    let (w, h) = ((nu / k).max(1), (nv / k).max(1));
    // Step 1: the views' luminance, reduced (all views, or the centre row and column of
    // a grid larger than 9×9).
    let mut views = Vec::new();
    for t in 0..counts.nt {
        for s in 0..counts.ns {
            let big = counts.ns * counts.nt > 81;
            if big && s != counts.ns / 2 && t != counts.nt / 2 {
                continue;
            }
            let base = ((t * counts.ns + s) as usize) * counts.uv_len();
            let mut img = vec![0f32; w * h];
            for (y, row) in img.chunks_mut(w).enumerate() {
                for (x, px) in row.iter_mut().enumerate() {
                    let mut acc = 0.0;
                    for dy in 0..k {
                        for dx in 0..k {
                            // Clamped: a side shorter than k (a 1-pixel-wide grid)
                            // still reads inside its view.
                            let (sx, sy) = ((x * k + dx).min(nu - 1), (y * k + dy).min(nv - 1));
                            let c = samples[base + sy * nu + sx];
                            acc += crate::color::luminance(c[0] as f32, c[1] as f32, c[2] as f32);
                        }
                    }
                    *px = acc / (k * k) as f32;
                }
            }
            views.push((offset(counts, s, t), img));
        }
    }
    let reach = views
        .iter()
        .map(|((a, b), _)| a.abs().max(b.abs()))
        .fold(0f32, f32::max);
    if reach == 0.0 {
        return 0.0;
    }
    // Step 2: the alignment cost of a disparity d (full-resolution px per camera).
    let cost = |d: f32| -> f32 {
        let shift = d / k as f32;
        let m = (shift.abs() * reach).ceil() as usize + 1;
        if 2 * m >= w || 2 * m >= h {
            return f32::INFINITY;
        }
        let mut total = 0f64;
        let mut n = 0u64;
        for y in m..h - m {
            for x in m..w - m {
                let (mut s1, mut s2) = (0f32, 0f32);
                for ((a, b), img) in &views {
                    let v = bilinear(img, w, h, x as f32 + shift * a, y as f32 + shift * b);
                    s1 += v;
                    s2 += v * v;
                }
                let c = views.len() as f32;
                total += f64::from((s2 / c - (s1 / c).powi(2)).max(0.0));
                n += 1;
            }
        }
        (total / n.max(1) as f64) as f32
    };
    // Step 3: coarse (half a reduced pixel at the outer camera) then fine.
    let range = 0.25 * w.min(h) as f32 * k as f32 / reach;
    let step = 0.5 * k as f32 / reach;
    let sweep = |lo: f32, hi: f32, step: f32| {
        let n = ((hi - lo) / step).round().max(1.0) as i32;
        (0..=n)
            .into_par_iter()
            .map(|i| {
                let d = lo + (hi - lo) * i as f32 / n as f32;
                (d, cost(d))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.abs().total_cmp(&b.0.abs())))
            .map_or(0.0, |x| x.0)
    };
    let coarse = sweep(-range, range, step);
    sweep(coarse - step, coarse + step, step / 16.0)
}

/// Shifts every view by d·(its offset from the grid's centre) px: view (s, t) reads
/// itself at (x + d·Δs, y + d·Δt), bilinear, clamped at the edges.
pub fn shift_views(counts: Counts, samples: &mut [[u8; 4]], d: f32) {
    if d == 0.0 {
        return;
    }
    let (nu, nv) = (counts.nu as usize, counts.nv as usize);
    samples
        .par_chunks_mut(counts.uv_len())
        .enumerate()
        .for_each(|(i, view)| {
            let (s, t) = (i as u32 % counts.ns, i as u32 / counts.ns);
            let (a, b) = offset(counts, s, t);
            let src = view.to_vec();
            let channel = |c: usize| src.iter().map(|p| f32::from(p[c])).collect::<Vec<_>>();
            let planes: Vec<Vec<f32>> = (0..4).map(channel).collect();
            for y in 0..nv {
                for x in 0..nu {
                    let (sx, sy) = (x as f32 + d * a, y as f32 + d * b);
                    let px = &mut view[y * nu + x];
                    for (c, plane) in planes.iter().enumerate() {
                        px[c] = bilinear(plane, nu, nv, sx, sy).round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
        });
}

/// Expands `{s}`, `{t}`, `{i}` and zero-padded `{s:03}` forms.
pub fn expand_pattern(pattern: &str, s: u32, t: u32, i: u32) -> Result<String> {
    let mut out = String::new();
    let mut rest = pattern;
    let mut any = false;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close = rest[open..]
            .find('}')
            .ok_or_else(|| Error::param("pattern", format!("unclosed '{{' in '{pattern}'")))?
            + open;
        let spec = &rest[open + 1..close];
        let (key, width) = match spec.split_once(':') {
            Some((k, w)) => (
                k,
                w.parse::<usize>().map_err(|_| {
                    Error::param("pattern", format!("bad width '{w}' in '{pattern}'"))
                })?,
            ),
            None => (spec, 0),
        };
        let v = match key {
            "s" => s,
            "t" => t,
            "i" => i,
            _ => {
                return Err(Error::param(
                    "pattern",
                    format!("unknown placeholder '{{{spec}}}' (use {{s}}, {{t}} or {{i}})"),
                ))
            }
        };
        out.push_str(&format!("{v:0width$}"));
        any = true;
        rest = &rest[close + 1..];
    }
    out.push_str(rest);
    if !any {
        return Err(Error::param(
            "pattern",
            format!("'{pattern}' has no {{s}}, {{t}} or {{i}} placeholder"),
        ));
    }
    Ok(out)
}

fn import_stanford(
    dir: &Path,
    geom: GridGeometry,
    limits: &Limits,
) -> Result<(LightField, Option<f32>)> {
    let mut cams = Vec::new();
    for n in list_dir(dir)? {
        if let Some(c) = parse_stanford_name(&n) {
            cams.push((c, dir.join(n)));
        }
    }
    let nt = cams.iter().map(|c| c.0 .0 as u64).max().unwrap_or(0) + 1;
    let ns = cams.iter().map(|c| c.0 .1 as u64).max().unwrap_or(0) + 1;
    check_cameras(dir, "out_YY_XX grid indices", ns, nt)?;
    let (ns, nt) = (ns as u32, nt as u32);
    let mut grid: Vec<Option<(f32, f32, PathBuf)>> = vec![None; (ns * nt) as usize];
    for ((row, col, y, x), p) in cams {
        let slot = &mut grid[(row * ns + col) as usize];
        if slot.is_some() {
            return Err(Error::format(
                &p,
                "name",
                format!("second image for grid row {row}, column {col}"),
            ));
        }
        *slot = Some((x, y, p));
    }
    let mut paths = Vec::new();
    for (i, g) in grid.iter().enumerate() {
        match g {
            Some((_, _, p)) => paths.push(p.clone()),
            None => {
                let (row, col) = (i as u32 / ns, i as u32 % ns);
                return Err(Error::format(
                    dir,
                    "images",
                    format!("missing grid image out_{row:02}_{col:02}_*.png ({ns}x{nt} grid)"),
                ));
            }
        }
    }
    let (counts, mut samples) = load_images(&paths, ns, nt, limits, dir)?;
    let aligned = align_views(geom.align, counts, &mut samples);
    // Camera extent from the positions in the names, extended half a spacing each side.
    let pos = |i: usize| {
        let g = grid[i].as_ref().map(|g| (g.0, g.1)).unwrap_or((0.0, 0.0));
        Vec3::new(g.0, g.1, 0.0)
    };
    let last = (ns * nt - 1) as usize;
    let span_x = (pos(ns as usize - 1).x - pos(0).x).abs();
    let span_y = (pos(last).y - pos(0).y).abs();
    let st = geom.st_size.unwrap_or((
        if ns > 1 {
            span_x * ns as f32 / (ns - 1) as f32
        } else {
            1.0
        },
        if nt > 1 {
            span_y * nt as f32 / (nt - 1) as f32
        } else {
            1.0
        },
    ));
    let st = (
        if st.0 > 0.0 { st.0 } else { 1.0 },
        if st.1 > 0.0 { st.1 } else { 1.0 },
    );
    let centre = (pos(0) + pos(last)) * 0.5;
    let g = frame_geometry(
        st,
        geom.uv_size.unwrap_or(st),
        geom.focus.unwrap_or(st.0.max(st.1)),
        centre,
    )?;
    Ok((
        LightField::new(vec![Slab::from_samples(g, counts, samples)?]),
        aligned,
    ))
}

fn import_hci(dir: &Path, limits: &Limits) -> Result<LightField> {
    let cfg_path = dir.join("parameters.cfg");
    let text = crate::input::read_text(&cfg_path)?;
    let get = |key: &str| -> Result<f32> {
        for line in text.lines() {
            if let Some((k, v)) = line.split_once('=') {
                if k.trim() == key {
                    return v.trim().parse::<f32>().map_err(|_| {
                        Error::format(&cfg_path, key, format!("'{}' is not a number", v.trim()))
                    });
                }
            }
        }
        Err(Error::format(&cfg_path, key, "missing"))
    };
    let count = |key: &str| -> Result<u32> {
        let n = get(key)?;
        if n.fract() == 0.0 && (1.0..=1024.0).contains(&n) {
            Ok(n as u32)
        } else {
            Err(Error::format(
                &cfg_path,
                key,
                format!("{n} is not a whole camera count in 1..=1024"),
            ))
        }
    };
    let (ns, nt) = (count("num_cams_x")?, count("num_cams_y")?);
    // Every value is named with the file it came from.
    let positive = |key: &str| -> Result<f32> {
        check_positive(key, get(key)?).map_err(|e| match e {
            Error::Param { field, message } => Error::format(&cfg_path, field, message),
            e => e,
        })
    };
    let baseline = positive("baseline_mm")? / 1000.0;
    let focus = positive("focus_distance_m")?;
    let focal = positive("focal_length_mm")?;
    let sensor = positive("sensor_size_mm")?;
    let rx = positive("image_resolution_x_px")?;
    let ry = positive("image_resolution_y_px")?;
    let paths: Vec<PathBuf> = (0..ns * nt)
        .map(|i| dir.join(format!("input_Cam{i:03}.png")))
        .collect();
    require_files(&paths)?;
    let (counts, samples) = load_images(&paths, ns, nt, limits, dir)?;
    if counts.nu as f32 != rx || counts.nv as f32 != ry {
        return Err(Error::format(
            &paths[0],
            "size",
            format!(
                "image is {}x{}, parameters.cfg says {rx}x{ry}",
                counts.nu, counts.nv
            ),
        ));
    }
    // Shifted-sensor cameras converge on the focus plane: sensor size / focal length
    // times the focus distance is its size there. HCI's generator fits the sensor to the
    // image's larger side (a portrait grid's sensor spans its height).
    let uv_long = sensor / focal * focus;
    let uv = if ry > rx {
        (uv_long * rx / ry, uv_long)
    } else {
        (uv_long, uv_long * ry / rx)
    };
    let g = frame_geometry(
        (baseline * ns as f32, baseline * nt as f32),
        uv,
        focus,
        Vec3::ZERO,
    )?;
    Ok(LightField::new(vec![Slab::from_samples(
        g, counts, samples,
    )?]))
}

fn fmt_plane(p: &Plane) -> String {
    let v = [p.origin, p.edge_a, p.edge_b].map(|v| format!("{:?} {:?} {:?}", v.x, v.y, v.z));
    format!("{} {} {} {}", v[0], v[1], v[2], p.kind.code())
}

fn parse_plane(file: &Path, field: &str, words: &[&str]) -> Result<Plane> {
    if words.len() != 10 {
        return Err(Error::format(
            file,
            field,
            format!("expected 10 numbers, found {}", words.len()),
        ));
    }
    let n: Vec<f32> = words
        .iter()
        .map(|w| w.parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| Error::format(file, field, "not a number"))?;
    let kind = [0.0, 1.0, 2.0]
        .iter()
        .position(|&c| c == n[9])
        .and_then(|c| crate::lightfield::PlaneKind::from_code(c as u8))
        .ok_or_else(|| {
            Error::format(
                file,
                field,
                format!(
                    "plane kind {} is not 0 (finite), 1 (at infinity) or 2 (hemisphere)",
                    n[9]
                ),
            )
        })?;
    let p = Plane {
        origin: Vec3::new(n[0], n[1], n[2]),
        edge_a: Vec3::new(n[3], n[4], n[5]),
        edge_b: Vec3::new(n[6], n[7], n[8]),
        kind,
    };
    p.validate(file, field)?;
    Ok(p)
}

/// A slab of the sidecar being parsed: folder, counts, UV plane, ST plane.
type PendingSlab = (String, Option<Counts>, Option<Plane>, Option<Plane>);

fn import_lumitex(dir: &Path, limits: &Limits) -> Result<LightField> {
    let side = dir.join(SIDECAR);
    let text = crate::input::read_text(&side)?;
    let mut lf = LightField::default();
    let mut cur: Option<PendingSlab> = None;
    let finish = |cur: Option<PendingSlab>, lf: &mut LightField| -> Result<()> {
        if let Some((sub, c, uv, st)) = cur {
            let c = c.ok_or_else(|| Error::format(&side, "counts", "missing"))?;
            check_cameras(&side, "counts", c.ns as u64, c.nt as u64)?;
            let geometry = SlabGeometry {
                uv: uv.ok_or_else(|| Error::format(&side, "uv", "missing"))?,
                st: st.ok_or_else(|| Error::format(&side, "st", "missing"))?,
            };
            geometry.validate(&side, &format!("slab {sub}"))?;
            let sd = dir.join(&sub);
            let paths: Vec<PathBuf> = (0..c.nt)
                .flat_map(|t| (0..c.ns).map(move |s| (s, t)))
                .map(|(s, t)| sd.join(st_image_name(s, t)))
                .collect();
            require_files(&paths)?;
            let (counts, samples) = load_images(&paths, c.ns, c.nt, limits, dir)?;
            if counts != c {
                return Err(Error::format(
                    &side,
                    "counts",
                    format!("says {c}, images give {counts}"),
                ));
            }
            lf.slabs
                .push(Slab::from_samples(geometry, counts, samples)?);
        }
        Ok(())
    };
    for (ln, line) in text.lines().enumerate() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let field = |name: &str| format!("line {}: {name}", ln + 1);
        match w.first().copied() {
            None => {}
            Some("lumitex-grid") if w.get(1) != Some(&"1") => {
                return Err(Error::format(
                    &side,
                    field("lumitex-grid"),
                    "unsupported version",
                ));
            }
            Some("lumitex-grid") => {}
            Some("slab") => {
                finish(cur.take(), &mut lf)?;
                if lf.slabs.len() >= limits.max_slabs as usize {
                    return Err(Error::limit(
                        &side,
                        "slab",
                        lf.slabs.len() as u128 + 1,
                        limits.max_slabs as u128,
                    ));
                }
                let sub = w
                    .get(1)
                    .ok_or_else(|| Error::format(&side, field("slab"), "missing folder"))?;
                if sub.contains("..") || sub.starts_with('/') {
                    return Err(Error::format(
                        &side,
                        field("slab"),
                        "folder must be inside the grid folder",
                    ));
                }
                cur = Some((sub.to_string(), None, None, None));
            }
            Some(k @ ("counts" | "uv" | "st")) => {
                let c = cur
                    .as_mut()
                    .ok_or_else(|| Error::format(&side, field(k), "before any `slab` line"))?;
                match k {
                    "counts" => {
                        let n: Vec<u32> = w[1..].iter().filter_map(|x| x.parse().ok()).collect();
                        if n.len() != 4 || w.len() != 5 {
                            return Err(Error::format(
                                &side,
                                field("counts"),
                                "expected 4 integers nu nv ns nt",
                            ));
                        }
                        c.1 = Some(Counts::new(n[0], n[1], n[2], n[3]));
                    }
                    "uv" => c.2 = Some(parse_plane(&side, &field("uv"), &w[1..])?),
                    _ => c.3 = Some(parse_plane(&side, &field("st"), &w[1..])?),
                }
            }
            Some("meta") => {
                let rest = line
                    .trim_start()
                    .strip_prefix("meta")
                    .unwrap_or("")
                    .trim_start();
                if let Some((k, v)) = rest.split_once('=') {
                    lf.metadata
                        .push((k.trim().to_string(), v.trim().to_string()));
                }
            }
            Some(other) => return Err(Error::format(&side, field(other), "unknown keyword")),
        }
    }
    finish(cur.take(), &mut lf)?;
    if lf.slabs.is_empty() {
        return Err(Error::format(&side, "slab", "no slab"));
    }
    Ok(lf)
}

/// File name of ST camera (s, t) in an exported grid.
pub fn st_image_name(s: u32, t: u32) -> String {
    format!("st_{t:04}_{s:04}.png")
}

/// Exports every slab as one PNG per ST camera (`slab<k>/st_TTTT_SSSS.png`), a contact
/// sheet per slab (`slab<k>/sheet.png`) and the `lumitex-grid.txt` sidecar with the
/// exact geometry, so that importing the folder gives back the same light field.
pub fn export_grid(field: &LightField, dir: &Path) -> Result<Vec<PathBuf>> {
    create_dir(dir)?;
    let mut side = String::from("lumitex-grid 1\n");
    for (k, v) in &field.metadata {
        if !k.contains('=') && !k.contains('\n') && !v.contains('\n') {
            side += &format!("meta {k} = {v}\n");
        }
    }
    let mut written = Vec::new();
    for (k, slab) in field.slabs.iter().enumerate() {
        let sub = format!("slab{k}");
        let sd = dir.join(&sub);
        create_dir(&sd)?;
        let c = slab.counts();
        side += &format!(
            "slab {sub}\ncounts {} {} {} {}\nuv {}\nst {}\n",
            c.nu,
            c.nv,
            c.ns,
            c.nt,
            fmt_plane(&slab.geometry.uv),
            fmt_plane(&slab.geometry.st)
        );
        let files: Vec<(u32, u32)> = (0..c.nt)
            .flat_map(|t| (0..c.ns).map(move |s| (s, t)))
            .collect();
        files.par_iter().try_for_each(|&(s, t)| {
            save_png_rgba8(
                &sd.join(st_image_name(s, t)),
                c.nu,
                c.nv,
                slab.st_image(s, t).as_flattened(),
            )
        })?;
        written.extend(files.iter().map(|&(s, t)| sd.join(st_image_name(s, t))));
        let (w, h, px) = contact_sheet(slab, 4096)?;
        let sp = sd.join("sheet.png");
        save_png_rgba8(&sp, w, h, &px)?;
        written.push(sp);
    }
    let sp = dir.join(SIDECAR);
    write_atomic(&sp, |w| {
        w.write_all(side.as_bytes())
            .map_err(|e| Error::io(&sp, "writing", e))
    })?;
    written.push(sp);
    Ok(written)
}

/// A mosaic of all ST images of a slab (thesis Fig 3.4: "each ST image is a 2D slice of
/// the 4D light field"): s across, t down, separated by a 1-pixel dark gutter, each image
/// subsampled by the smallest integer step that keeps the sheet within `max_side`.
/// Returns (width, height, RGBA8).
///
/// A sheet shows every camera at least one pixel wide, so it needs
/// 2·max(ns, nt) + 1 pixels across: a smaller `max_side` is raised to that, and a slab
/// whose cameras would need more than [`MAX_SHEET_SIDE`] is an error naming `max-size`.
pub fn contact_sheet(slab: &Slab, max_side: u32) -> Result<(u32, u32, Vec<u8>)> {
    let c = slab.counts();
    let least = 2 * u64::from(c.ns.max(c.nt)) + 1;
    if least > u64::from(MAX_SHEET_SIDE) {
        return Err(Error::param(
            "max-size",
            format!(
                "a contact sheet of {}×{} ST cameras needs {least} pixels across                  (2·max(ns, nt) + 1), more than the {MAX_SHEET_SIDE} a sheet may have;                  view single cameras with `lumitex view` instead",
                c.ns, c.nt
            ),
        ));
    }
    let max_side = max_side.max(least as u32);
    let size = |step: u32| {
        let w = c.nu.div_ceil(step);
        let h = c.nv.div_ceil(step);
        (w, h, c.ns * (w + 1) + 1, c.nt * (h + 1) + 1)
    };
    // Each side shrinks monotonically with the step and reaches `least` at the step
    // max(nu, nv), so the smallest fitting step is found by bisection.
    let fits = |step: u32| {
        let (_, _, sw, sh) = size(step);
        sw <= max_side && sh <= max_side
    };
    let (mut lo, mut hi) = (1u32, c.nu.max(c.nv).max(1));
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    let step = lo;
    let (iw, ih, sw, sh) = size(step);
    let mut px = vec![0u8; sw as usize * sh as usize * 4];
    for p in px.chunks_exact_mut(4) {
        p.copy_from_slice(&[24, 24, 24, 255]);
    }
    for t in 0..c.nt {
        for s in 0..c.ns {
            let img = slab.st_image(s, t);
            let (ox, oy) = (1 + s * (iw + 1), 1 + t * (ih + 1));
            for y in 0..ih {
                for x in 0..iw {
                    let src = img[(y * step * c.nu + x * step) as usize];
                    let i = (((oy + y) * sw + ox + x) * 4) as usize;
                    px[i..i + 4].copy_from_slice(&src);
                }
            }
        }
    }
    Ok((sw, sh, px))
}

/// The largest side of a contact sheet, in pixels (a 16384² RGBA8 sheet is 1 GiB).
pub const MAX_SHEET_SIDE: u32 = 16384;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_expand() {
        assert_eq!(
            expand_pattern("cam_{t}_{s:03}.png", 5, 2, 0).unwrap(),
            "cam_2_005.png"
        );
        assert_eq!(expand_pattern("{i:04}.png", 0, 0, 17).unwrap(), "0017.png");
        assert!(expand_pattern("x.png", 0, 0, 0)
            .unwrap_err()
            .to_string()
            .contains("placeholder"));
        assert!(expand_pattern("{q}.png", 0, 0, 0)
            .unwrap_err()
            .to_string()
            .contains("{q}"));
    }

    #[test]
    fn stanford_names_parse() {
        assert_eq!(
            parse_stanford_name("out_01_02_-859.5_1023.25.png"),
            Some((1, 2, -859.5, 1023.25))
        );
        assert_eq!(
            parse_stanford_name("out_01_02_-859.5_1023.25_.png"),
            Some((1, 2, -859.5, 1023.25))
        );
        assert_eq!(parse_stanford_name("out_01_02.png"), None);
        assert_eq!(parse_stanford_name("in_01_02_1_2.png"), None);
    }
}
