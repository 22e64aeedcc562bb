//! Whole-frame benchmarks behind `lumitex bench`: new views of the demo light field,
//! every filter timed in the same run and reported as a ratio to the nearest-sample
//! baseline (shared machines are noisy; ratios from one run are what to compare).

use std::fmt;
use std::path::Path;
use std::time::Instant;

use glam::{Vec3, Vec4};

use crate::demo::demo_field;
use crate::error::{Error, Result};
use crate::lightfield::{Camera, Counts, Filter, Viewer};

/// One filter's timings.
#[derive(Clone, Debug)]
pub struct FilterTiming {
    pub filter: Filter,
    pub median_ms: f64,
    pub min_ms: f64,
}

/// The report of [`view_bench`].
#[derive(Clone, Debug)]
pub struct ViewBench {
    /// Animated quadrilinear views: (label, median ms).
    pub animated: Vec<(String, f64)>,
    pub counts: Counts,
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub threads: usize,
    pub capture_ms: f64,
    pub timings: Vec<FilterTiming>,
}

/// Captures the demo scene at `counts`, then renders `frames` views (an orbit) of
/// `width`×`height` with each filter, interleaving filters frame by frame so that noise
/// from other processes falls on all of them alike.
pub fn view_bench(counts: Counts, width: u32, height: u32, frames: usize) -> Result<ViewBench> {
    if frames == 0 {
        return Err(Error::param("frames", "must be at least 1"));
    }
    let t0 = Instant::now();
    let lf = demo_field(counts)?;
    let viewer = Viewer::new(&lf);
    let capture_ms = t0.elapsed().as_secs_f64() * 1e3;
    let filters = [
        Filter::Nearest,
        Filter::Uv,
        Filter::St,
        Filter::Quadrilinear,
    ];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); filters.len()];
    let warps: Vec<(String, crate::animate::config::Warps)> = [
        ("wind", 0.2f32),
        ("wind", 0.0),
        ("turbulence", 0.2),
        ("repulse", 1.0),
    ]
    .iter()
    .map(|&(k, a)| {
        Ok((
            format!("{k} amplitude {a}"),
            crate::animate::config::warp_from_flags(k, Some(a), None, &[])?,
        ))
    })
    .collect::<Result<_>>()?;
    let mut anim_times: Vec<Vec<f64>> = vec![Vec::new(); warps.len()];
    for i in 0..frames {
        let a = i as f32 / frames as f32 * std::f32::consts::TAU;
        let cam = Camera {
            eye: Vec3::new(0.5 * a.cos(), -0.6 + 0.3 * a.sin(), 2.6),
            look_at: Vec3::new(0.0, 0.0, 0.2),
            up: Vec3::Y,
            fov_deg: 40.0,
            width,
            height,
        };
        for (k, &f) in filters.iter().enumerate() {
            let t = Instant::now();
            let frame = viewer.render(&cam, f, Vec4::ZERO)?;
            times[k].push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(frame);
        }
        for (k, (_, w)) in warps.iter().enumerate() {
            let m = crate::animate::Motion {
                field: Some(&w.field),
                vortex: None,
                exact: false,
            };
            let t = Instant::now();
            let frame = crate::animate::render_dynamic(
                &viewer,
                &cam,
                Filter::Quadrilinear,
                Vec4::ZERO,
                &m,
                i as f32 / 24.0,
            )?;
            anim_times[k].push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(frame);
        }
    }
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let animated = warps
        .iter()
        .map(|(l, _)| l.clone())
        .zip(anim_times.into_iter().map(median))
        .collect();
    let timings = filters
        .iter()
        .zip(times)
        .map(|(&filter, mut t)| {
            t.sort_by(f64::total_cmp);
            FilterTiming {
                filter,
                median_ms: t[t.len() / 2],
                min_ms: t[0],
            }
        })
        .collect();
    Ok(ViewBench {
        animated,
        counts,
        width,
        height,
        frames,
        threads: rayon::current_num_threads(),
        capture_ms,
        timings,
    })
}

impl fmt::Display for ViewBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "new views of the demo light field, UxVxSxT {}, {}x{}, {} frames, {} threads",
            self.counts, self.width, self.height, self.frames, self.threads
        )?;
        writeln!(
            f,
            "capture (analytic scene, {} rays): {:.0} ms",
            self.counts.len(),
            self.capture_ms
        )?;
        let base = self.timings[0].median_ms;
        writeln!(
            f,
            "{:<14} {:>10} {:>10} {:>14} {:>10}",
            "filter", "median ms", "min ms", "Mlookups/s", "÷ nearest"
        )?;
        for t in &self.timings {
            let px = self.width as f64 * self.height as f64;
            writeln!(
                f,
                "{:<14} {:>10.2} {:>10.2} {:>14.1} {:>10.2}",
                format!("{:?}", t.filter).to_lowercase(),
                t.median_ms,
                t.min_ms,
                px / t.median_ms / 1e3,
                t.median_ms / base
            )?;
        }
        let quad = self
            .timings
            .iter()
            .find(|t| t.filter == Filter::Quadrilinear)
            .map_or(base, |t| t.median_ms);
        writeln!(
            f,
            "animated quadrilinear views (ST displacement through the per-frame grid):"
        )?;
        writeln!(
            f,
            "{:<26} {:>10} {:>16}",
            "warp", "median ms", "÷ static quad"
        )?;
        for (label, ms) in &self.animated {
            writeln!(f, "{label:<26} {ms:>10.2} {:>16.2}", ms / quad)?;
        }
        Ok(())
    }
}

/// The report of [`texture_bench`]: the furry teapot (thesis 5.2, Table 5).
#[derive(Clone, Debug)]
pub struct TextureBench {
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub threads: usize,
    pub author_ms: f64,
    /// (label, median wall-clock ms of a whole frame, the stats of the frame with the
    /// median sum of passes) per variant.
    pub variants: Vec<(String, f64, crate::texture::FrameStats)>,
    /// Lines printed under the table.
    pub notes: Vec<String>,
}

/// The benchmark variants of the furry teapot, in [`teapot_variant`]'s order.
pub const TEXTURE_VARIANTS: [&str; 5] = [
    "silhouettes + wind",
    "silhouettes",
    "texture only",
    "untextured",
    "wind, no silhouettes",
];

/// [`texture_bench`]'s row for the demo's own still camera: silhouettes and wind, the
/// trace reused from the frame before.
pub const STILL_VARIANT: &str = "silhouettes + wind, still camera";

/// The [`TEXTURE_VARIANTS`] that [`texture_bench`] also times through the real-time path
/// ([`crate::texture::render::TextureRender::render_fast`]), labelled "real time: …" (the
/// first also from the still camera).
pub const FAST_VARIANTS: [usize; 4] = [0, 4, 2, 3];

/// The built-in furry teapot scene (`lumitex demo`) at `width`×`height` with fields at
/// 128×128×16×16 (edge fields 128×64×16×16; shadows off to keep authoring short), as
/// variant `k` of [`TEXTURE_VARIANTS`]. Its camera turns about the teapot by
/// [`TURN_PER_FRAME`] a frame from the demo's view, so that every frame traces afresh as a
/// user's flying round it does; [`still_camera`] gives the demo's own camera back.
pub fn teapot_variant(k: usize, width: u32, height: u32) -> Result<crate::scene::Scene> {
    use crate::author::request::PatchKind;
    use crate::scene::{FieldSource, Mode};
    let mut s = crate::demo::builtin("teapot")?.scene()?;
    s.output.width = width;
    s.output.height = height;
    for f in s.fields.values_mut() {
        if let FieldSource::Author(r) = f {
            let edge = matches!(r.patch, PatchKind::FurEdge { .. });
            r.counts = Counts::new(128, if edge { 64 } else { 128 }, 16, 16);
            r.lighting.shadows = false;
        }
    }
    if k >= 2 {
        for o in &mut s.objects {
            o.silhouette = None;
        }
    }
    if k != 0 && k != 4 {
        s.warps.field.0.clear();
    }
    if k == 3 {
        s.output.mode = Mode::Untextured;
    }
    let c = s.camera_at(0.0);
    let d = c.eye - c.look_at;
    let period = 360.0 / TURN_PER_FRAME / s.output.fps;
    s.camera = crate::scene::CameraPath::Orbit {
        centre: c.look_at,
        radius: d.x.hypot(d.z),
        height: d.y,
        period,
        start: d.x.atan2(d.z),
        up: c.up,
        fov: c.fov_deg,
    };
    Ok(s)
}

/// Degrees the benchmarks' camera turns a frame ([`teapot_variant`]): 6° over 24 frames.
pub const TURN_PER_FRAME: f32 = 0.25;

/// `scene` (a [`teapot_variant`]) seen from the demo's still camera: its frames after the
/// first reuse their trace and their view into the light fields
/// ([`crate::texture::render::TraceReuse`]).
pub fn still_camera(mut scene: crate::scene::Scene) -> crate::scene::Scene {
    let c = scene.camera_at(0.0);
    scene.camera = crate::scene::CameraPath::Keys {
        eye: crate::animate::keyframe::Keyed::constant(c.eye),
        look_at: crate::animate::keyframe::Keyed::constant(c.look_at),
        up: c.up,
        fov: crate::animate::keyframe::Keyed::constant(c.fov_deg),
    };
    scene
}

/// The short names of [`texture_bench`]'s rows (`lumitex bench --texture --variant`), in its
/// order: the exact path's [`TEXTURE_VARIANTS`] (the wind without silhouettes after texture
/// only) and [`STILL_VARIANT`], the real-time path's [`FAST_VARIANTS`], and the exact
/// untextured baseline last.
pub const TEXTURE_VARIANT_KEYS: [(&str, &str); 11] = [
    ("wind", TEXTURE_VARIANTS[0]),
    ("silhouettes", TEXTURE_VARIANTS[1]),
    ("texture", TEXTURE_VARIANTS[2]),
    ("wind-only", TEXTURE_VARIANTS[4]),
    ("still", STILL_VARIANT),
    ("fast-wind", "real time: silhouettes + wind"),
    ("fast-still", "real time: silhouettes + wind, still camera"),
    ("fast-wind-only", "real time: wind, no silhouettes"),
    ("fast-texture", "real time: texture only"),
    ("fast-untextured", "real time: untextured"),
    ("untextured", TEXTURE_VARIANTS[3]),
];

/// Renders `frames` frames of each [`teapot_variant`] at `width`×`height`, interleaved frame
/// by frame so that noise from other processes falls on all of them alike; the fields are
/// authored once (into `cache`, reused from there by later runs; else a temporary folder)
/// and shared. `only`: just the row of that short name ([`TEXTURE_VARIANT_KEYS`]), alone
/// (no baseline row: what `scripts/count-texture.sh` counts the instructions of).
pub fn texture_bench(
    width: u32,
    height: u32,
    frames: usize,
    cache: Option<&Path>,
    only: Option<&str>,
) -> Result<TextureBench> {
    let only = only
        .map(|key| {
            TEXTURE_VARIANT_KEYS
                .iter()
                .position(|(k, _)| *k == key)
                .ok_or_else(|| {
                    let keys: Vec<&str> = TEXTURE_VARIANT_KEYS.iter().map(|(k, _)| *k).collect();
                    Error::param(
                        "variant",
                        format!("unknown variant {key:?} (one of: {})", keys.join(", ")),
                    )
                })
        })
        .transpose()?;
    // In TEXTURE_VARIANT_KEYS' order: (scene, the real-time path).
    let exact = |k: usize| Ok((teapot_variant(k, width, height)?, false));
    let fast = |k: usize| Ok((teapot_variant(k, width, height)?, true));
    let mut rows: Vec<(crate::scene::Scene, bool)> = vec![
        exact(0)?,
        exact(1)?,
        exact(2)?,
        exact(4)?,
        // The demo itself: the first variant from a still camera.
        (still_camera(teapot_variant(0, width, height)?), false),
    ];
    for (n, k) in FAST_VARIANTS.into_iter().enumerate() {
        rows.push(fast(k)?);
        if n == 0 {
            rows.push((still_camera(teapot_variant(0, width, height)?), true));
        }
    }
    rows.push(exact(3)?);
    let mut labels: Vec<String> = TEXTURE_VARIANT_KEYS.map(|(_, l)| l.into()).to_vec();
    if let Some(k) = only {
        rows = vec![rows.swap_remove(k)];
        labels = vec![labels.swap_remove(k)];
    }
    let fast: Vec<bool> = rows.iter().map(|r| r.1).collect();
    let scenes: Vec<crate::scene::Scene> = rows.into_iter().map(|r| r.0).collect();
    interleaved(
        &scenes,
        &fast,
        labels,
        width,
        height,
        frames,
        cache,
        &mut |_| Vec::new(),
    )
}

/// Relighting's cost (thesis ch. 6): the furry teapot with silhouettes (variant 1 of
/// [`teapot_variant`]) with its fields baked, and relightable (18 light directions, the
/// edge field too) under one and under two lights (a warm key and a cool fill). The last
/// row is the baked one, so "÷" is the relit frame's cost over the baked frame's.
pub fn relight_bench(
    width: u32,
    height: u32,
    frames: usize,
    cache: Option<&Path>,
) -> Result<TextureBench> {
    use crate::author::request::PatchKind;
    use crate::scene::{FieldSource, SceneLight};
    let baked = teapot_variant(1, width, height)?;
    let mut relit = teapot_variant(1, width, height)?;
    for f in relit.fields.values_mut() {
        if let FieldSource::Author(r) = f {
            r.lights = 18;
            if matches!(r.patch, PatchKind::FurEdge { .. }) {
                r.counts.nv = 64;
            }
        }
    }
    for o in &mut relit.objects {
        if let Some(g) = &mut o.silhouette {
            g.edge_back = None;
        }
    }
    relit.fields.retain(|name, _| name != "fur_edge_back");
    let mut two = teapot_variant(1, width, height)?;
    two.fields = relit.fields.clone();
    two.objects = relit.objects.clone();
    two.lights[0].colour = glam::Vec3::new(1.0, 0.8, 0.6);
    two.lights.push(SceneLight {
        at: crate::animate::keyframe::Keyed::constant(glam::Vec3::new(-0.8, 0.3, 0.4)),
        point: false,
        colour: glam::Vec3::new(0.3, 0.45, 0.8),
        orbit: None,
    });
    let labels = vec![
        "relit, 1 light".into(),
        "relit, 2 lights".into(),
        "baked".into(),
    ];
    // Memory and the factorisation across light directions, from the relit fur field.
    let mut notes = |p: &[crate::scene::render::Prepared]| {
        let Some(rl) = p[0].relit("fur") else {
            return Vec::new();
        };
        let raw = rl.ambient.bytes().len() as f64 / 1048576.0;
        let k = rl.lit.len();
        let ranks = crate::relight::rank_psnr(&rl, &[1, 2, 3, 4, 6, 8]);
        vec![
            format!(
                "relit fur field: {k} directions + ambient = {} slabs of {raw:.1} MiB RGBA8 ({:.0} MiB; {:.0} MiB with the 16-bit linear copies)",
                k + 1,
                raw * (k + 1) as f64,
                raw * 3.0 * (k + 1) as f64
            ),
            format!(
                "rank-r factorisation across the {k} directions (PSNR of the captures, 8-bit): {}",
                ranks
                    .iter()
                    .map(|(r, p)| format!("r {r}: {p:.1} dB"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ]
    };
    interleaved(
        &[relit, two, baked],
        &[],
        labels,
        width,
        height,
        frames,
        cache,
        &mut notes,
    )
}

/// Rendering from a vector-quantised field ([`crate::lightfield::vq`]): the furry teapot
/// with silhouettes and wind (variant 0 of [`teapot_variant`]) with its fur field kept
/// compressed (`codec = "vq"`, then `"avq"`, aligned VQ with the same codebook and
/// block) against the same field raw (the last row, so "÷" is the
/// compressed frame's cost over the raw one's). The fur field is `field` when given (a
/// file, e.g. 256×256×32×32 authored once), else authored at `res`. Notes: the codec's
/// ratio against RGBA8 (the `.lfz` bytes), its PSNR, the bytes each field keeps in
/// memory, and quadrilinear look-ups per second from each (2M at random coordinates,
/// every thread).
pub fn codec_bench(
    width: u32,
    height: u32,
    frames: usize,
    field: Option<&std::path::Path>,
    res: Counts,
    params: crate::lightfield::vq::VqParams,
) -> Result<TextureBench> {
    use crate::scene::FieldSource;
    let scene = || -> Result<crate::scene::Scene> {
        let mut s = teapot_variant(0, width, height)?;
        match field {
            Some(f) => {
                s.fields
                    .insert("fur".into(), FieldSource::File(f.to_path_buf()));
            }
            None => {
                if let Some(FieldSource::Author(r)) = s.fields.get_mut("fur") {
                    r.counts = res;
                }
            }
        }
        Ok(s)
    };
    let raw = scene()?;
    let (mut vq, mut avq) = (scene()?, scene()?);
    vq.compression.insert("fur".into(), params);
    let aligned = crate::lightfield::vq::VqParams {
        align: true,
        ..params
    };
    avq.compression.insert("fur".into(), aligned);
    let labels = vec![
        "VQ fur field".into(),
        "aligned VQ fur field".into(),
        "raw fur field".into(),
    ];
    let mut notes = |p: &[crate::scene::render::Prepared]| -> Vec<String> {
        let (Some(r), mib) = (p[2].field("fur"), |b: u64| b as f64 / 1048576.0) else {
            return Vec::new();
        };
        let rs = &r.slabs[0];
        let (cr, lr) = (lookups_per_second(rs, true), lookups_per_second(rs, false));
        let mut out = Vec::new();
        for (name, q) in [("VQ", p[0].field("fur")), ("aligned VQ", p[1].field("fur"))] {
            let Some(q) = q else { continue };
            let bytes = crate::lightfield::container::encode_lfz(q, &Default::default())
                .map_or(0, |b| b.len());
            let qs = &q.slabs[0];
            let psnr = qs.vq().map_or(f32::NAN, |v| v.psnr);
            let (cq, lq) = (lookups_per_second(qs, true), lookups_per_second(qs, false));
            out.push(format!(
                "fur field {}: {name} {} bytes on disk ({:.1}:1 against RGBA8), PSNR {psnr:.2} dB; in memory {:.1} MiB {name} vs {:.1} MiB raw (+{:.1} MiB 16-bit copy)",
                qs.counts(),
                bytes,
                r.raw_bytes() as f64 / bytes.max(1) as f64,
                mib(qs.resident_bytes()),
                mib(rs.resident_bytes()),
                mib(rs.resident_bytes() * 2),
            ));
            out.push(format!(
                "quadrilinear look-ups, {} threads: view-like (a raster sweeping u, v, s and t drifting) {name} {:.1} M/s, raw {:.1} M/s ({:.2}×); uniformly random {name} {:.1} M/s, raw {:.1} M/s ({:.2}×)",
                rayon::current_num_threads(),
                cq / 1e6,
                cr / 1e6,
                cq / cr.max(1e-9),
                lq / 1e6,
                lr / 1e6,
                lq / lr.max(1e-9)
            ));
        }
        out
    };
    interleaved(
        &[vq, avq, raw],
        &[],
        labels,
        width,
        height,
        frames,
        None,
        &mut notes,
    )
}

/// Quadrilinear look-ups per second from `slab` (as prepared for rendering), 2M spread
/// over every thread, the best of three runs: `coherent`, a 2048×1024 raster sweeping
/// (u, v) over the focal plane while (s, t) drift across a few cameras (what a view
/// reads); else uniformly random (every look-up a cache miss).
pub fn lookups_per_second(slab: &crate::lightfield::Slab, coherent: bool) -> f64 {
    use rayon::prelude::*;
    let mut rng = crate::rng::Rng::keyed(11, 0, 0);
    let coords: Vec<[f32; 4]> = (0..1u32 << 21)
        .map(|i| {
            if coherent {
                let (x, y) = ((i % 2048) as f32 / 2048.0, (i / 2048) as f32 / 1024.0);
                [x, y, 0.4 + 0.1 * x, 0.5 + 0.1 * y]
            } else {
                [0; 4].map(|_| rng.next_f32())
            }
        })
        .collect();
    (0..3)
        .map(|_| {
            let t = Instant::now();
            let sum: f32 = coords
                .par_chunks(4096)
                .map(|c| {
                    c.iter()
                        .map(|x| slab.sample(x[0], x[1], x[2], x[3], Filter::Quadrilinear).w)
                        .sum::<f32>()
                })
                .sum();
            std::hint::black_box(sum);
            coords.len() as f64 / t.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max)
}

/// Renders `frames` frames of each scene, interleaved frame by frame so that noise from
/// other processes falls on all of them alike; the fields are authored once (into
/// `cache`, where a later run finds them; else a temporary folder) and shared.
#[allow(clippy::too_many_arguments)]
fn interleaved(
    scenes: &[crate::scene::Scene],
    fast: &[bool],
    labels: Vec<String>,
    width: u32,
    height: u32,
    frames: usize,
    cache: Option<&Path>,
    notes: &mut dyn FnMut(&[crate::scene::render::Prepared]) -> Vec<String>,
) -> Result<TextureBench> {
    use crate::scene::render::{prepare, RenderOptions};
    if frames == 0 {
        return Err(Error::param("frames", "must be at least 1"));
    }
    let dir = tempfile::tempdir()
        .map_err(|e| Error::io(std::env::temp_dir().as_path(), "creating a folder", e))?;
    let opts = RenderOptions {
        output: Some(dir.path().to_path_buf()),
        cache: cache.map(Path::to_path_buf),
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut prepared = Vec::new();
    for (k, s) in scenes.iter().enumerate() {
        let opts = RenderOptions {
            fast: fast.get(k).copied().unwrap_or(false),
            ..opts.clone()
        };
        prepared.push(prepare(s, &opts, &mut |_| {})?);
    }
    let author_ms = t0.elapsed().as_secs_f64() * 1e3;
    let notes = notes(&prepared);
    let mut runs: Vec<Vec<(f64, crate::texture::FrameStats)>> = vec![Vec::new(); prepared.len()];
    // One warm-up frame (thread pool, caches).
    prepared[0].render_frame(0)?;
    for f in 0..frames as u32 {
        for (p, run) in prepared.iter().zip(runs.iter_mut()) {
            let t = Instant::now();
            let (frame, stats) = p.render_frame(f)?;
            std::hint::black_box(frame);
            run.push((t.elapsed().as_secs_f64() * 1e3, stats));
        }
    }
    let variants = labels
        .into_iter()
        .zip(runs)
        .map(|(l, mut v)| {
            let mut wall: Vec<f64> = v.iter().map(|x| x.0).collect();
            wall.sort_by(f64::total_cmp);
            v.sort_by(|a, b| a.1.total_ms.total_cmp(&b.1.total_ms));
            (l, wall[wall.len() / 2], v[v.len() / 2].1.clone())
        })
        .collect();
    Ok(TextureBench {
        width,
        height,
        frames,
        threads: rayon::current_num_threads(),
        author_ms,
        variants,
        notes,
    })
}

impl fmt::Display for TextureBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "furry teapot {}x{}, {} frames per variant, {} threads (fields authored in {:.0} ms)",
            self.width, self.height, self.frames, self.threads, self.author_ms
        )?;
        let base = self.variants.last().map_or(1.0, |v| v.1.max(1e-9));
        let last = self.variants.last().map_or("", |v| v.0.as_str());
        // One row (`--variant`) has no baseline to divide by.
        let ratio = self.variants.len() > 1;
        let ratio_head = if ratio {
            format!("÷{}", last.split(' ').next().unwrap_or(""))
        } else {
            String::new()
        };
        writeln!(
            f,
            "{:<32} {:>9} {:>6} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8} {:>7}",
            "variant",
            "frame ms",
            "fps",
            "passes",
            "trace",
            "transform",
            "lookup",
            "regular",
            "silh.",
            "backgr.",
            ratio_head
        )?;
        for (l, ms, s) in &self.variants {
            let r = if ratio {
                format!("{:.2}", ms / base)
            } else {
                String::new()
            };
            writeln!(
                f,
                "{:<32} {:>9.2} {:>6.1} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>8} {:>8} {:>8} {:>7}",
                l,
                ms,
                1e3 / ms.max(1e-9),
                s.total_ms,
                s.trace_ms,
                s.transform_ms,
                s.lookup_ms,
                s.regular,
                s.silhouette,
                s.background,
                r
            )?;
        }
        for n in &self.notes {
            writeln!(f, "{n}")?;
        }
        Ok(())
    }
}

/// A scene of the fidelity benchmark: the furry sphere (no built-in scene has one).
const FURRY_SPHERE: &str = r#"
[output]
size = [500, 500]
frames = "0..1"
formats = ["png"]

[camera]
eye = [0.0, 0.6, 4.0]
look_at = [0, 0, 0]
fov = 36

[light]
direction = [0.4, 0.8, 0.5]
ambient = 0.35
background = [0.15, 0.15, 0.19]

[field.fur]
patch = "fur"
res = "128x128x16x16"
spp = 1

[field.fur_edge]
patch = "fur-edge"
res = "128x64x16x16"
spp = 1

[field.fur_edge_back]
patch = "fur-edge"
res = "128x64x16x16"
spp = 1
set = { lit = "back" }

[[object]]
surface = "sphere"
texture = "fur"
tiles = [8, 4]
base = [0.53, 0.41, 0.29]
silhouette = { shell = 0.18, edge = "fur_edge", edge_back = "fur_edge_back" }
"#;

/// The cases of [`fidelity_bench`]: (name, scene, frame).
pub fn fidelity_cases(width: u32, height: u32) -> Result<Vec<(String, crate::scene::Scene, u32)>> {
    use crate::author::request::PatchKind;
    use crate::scene::FieldSource;
    let demo = |name: &str| crate::demo::builtin(name)?.scene();
    let mut teapot = demo("teapot")?;
    teapot.warps.field.0.clear();
    let wind = demo("teapot")?;
    let sphere = crate::scene::parse(
        std::path::Path::new("<fidelity sphere>"),
        std::path::Path::new("."),
        FURRY_SPHERE,
    )?;
    let mut cases = vec![
        ("furry teapot".to_string(), teapot, 0),
        ("furry teapot, wind".to_string(), wind, 12),
        ("fur hat".to_string(), demo("fur-hat")?, 0),
        ("furry sphere".to_string(), sphere, 0),
        ("wicker teapot".to_string(), demo("wicker-teapot")?, 0),
    ];
    for (_, s, _) in cases.iter_mut() {
        s.output.width = width;
        s.output.height = height;
        // Every light texture at 128×128×16×16 (edge fields 128×64×16×16), self-shadowed
        // as authored by default: the fidelity the README's figures have.
        for f in s.fields.values_mut() {
            if let FieldSource::Author(r) = f {
                let edge = matches!(r.patch, PatchKind::FurEdge { .. });
                r.counts = Counts::new(128, if edge { 64 } else { 128 }, 16, 16);
            }
        }
    }
    Ok(cases)
}

/// What the benchmarks against the reference render with: light fields cached in
/// `out/cache`, pictures into `out` (created), the reference with `spp`×`spp` samples
/// under the world's light.
fn reference_options(
    out: &std::path::Path,
    spp: u32,
) -> Result<(
    crate::scene::render::RenderOptions,
    crate::reference::ReferenceOptions,
)> {
    use crate::reference::{ReferenceLight, ReferenceOptions};
    crate::output::create_dir(out)?;
    let ropts = ReferenceOptions {
        spp,
        light: ReferenceLight::World,
    };
    ropts.check()?;
    Ok((
        crate::scene::render::RenderOptions {
            output: Some(out.to_path_buf()),
            cache: Some(out.join("cache")),
            // The seam bench reads every frame's seam measure.
            seam_stats: true,
            ..Default::default()
        },
        ropts,
    ))
}

/// One row of [`fidelity_bench`].
#[derive(Clone, Debug)]
pub struct FidelityRow {
    pub name: String,
    /// Median light texture frame time (ms).
    pub texture_ms: f64,
    /// Reference frame time: growing, BVH and tracing (ms).
    pub reference_ms: f64,
    pub comparison: crate::compare::Comparison,
    pub strands: u64,
    pub segments: u64,
}

/// The report of [`fidelity_bench`].
#[derive(Clone, Debug)]
pub struct FidelityBench {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub threads: usize,
    pub rows: Vec<FidelityRow>,
    /// Side-by-side pictures written (light texture | reference | error heat map).
    pub pictures: Vec<std::path::PathBuf>,
}

/// Light texture against reference (N×N samples) for each of [`fidelity_cases`] at
/// `width`×`height`: the light texture frame timed as the median of 3, the reference
/// once; side-by-side pictures written into `out`. Fields are authored once into
/// `out/cache` and reused by later runs.
pub fn fidelity_bench(
    width: u32,
    height: u32,
    spp: u32,
    out: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<FidelityBench> {
    use crate::scene::render::{prepare, prepare_reference};
    let (opts, ropts) = reference_options(out, spp)?;
    let mut rows = Vec::new();
    let mut pictures = Vec::new();
    for (name, scene, frame) in fidelity_cases(width, height)? {
        progress(&format!("{name}: light texture"));
        let p = prepare(&scene, &opts, &mut |_| {})?;
        let mut times = Vec::new();
        let mut lt = None;
        for _ in 0..3 {
            // Each a whole frame, traced afresh as the reference's is.
            p.forget_traces();
            let t = Instant::now();
            lt = Some(p.render_frame(frame)?.0);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let lt = lt.ok_or_else(|| Error::param("frames", "none rendered"))?;
        progress(&format!("{name}: reference ({spp}×{spp} samples)"));
        let rp = prepare_reference(&scene, &opts, ropts)?;
        let t = Instant::now();
        let (reference, coverage, rs) = rp.render_frame(frame, None)?;
        let reference_ms = t.elapsed().as_secs_f64() * 1e3;
        let (a, b) = (
            crate::compare::Rgb8::from_frame(&lt),
            crate::compare::Rgb8::from_frame(&reference),
        );
        let comparison = crate::compare::compare(&a, &b, Some(&coverage))?;
        // Light texture | reference | heat map, side by side.
        let heat = crate::compare::heat_map(&a, &b, 64.0);
        let side = crate::compare::Rgb8::side_by_side(&[&a, &b, &heat])?;
        let file = out.join(format!(
            "fidelity_{}.png",
            name.replace([' ', ','], "_").replace("__", "_")
        ));
        crate::output::save_png_rgba8(&file, side.width, side.height, &side.to_rgba8())?;
        pictures.push(file);
        rows.push(FidelityRow {
            name,
            texture_ms: times[1],
            reference_ms,
            comparison,
            strands: rs.strands,
            segments: rs.segments,
        });
    }
    Ok(FidelityBench {
        width,
        height,
        spp,
        threads: rayon::current_num_threads(),
        rows,
        pictures,
    })
}

impl fmt::Display for FidelityBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "fidelity: {}x{}, light texture (median of 3) against the reference ({}x{} samples per pixel), {} threads",
            self.width, self.height, self.spp, self.spp, self.threads
        )?;
        writeln!(
            f,
            "| case | light texture ms | reference ms | speed-up | PSNR object | SSIM object | PSNR interior | PSNR silhouette | SSIM silhouette | strands grown |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|---|---|---|")?;
        let p = |m: &Option<crate::compare::Metrics>| {
            m.map_or(("-".to_string(), "-".to_string()), |m| {
                (format!("{:.2}", m.psnr), format!("{:.3}", m.ssim))
            })
        };
        for r in &self.rows {
            let c = &r.comparison;
            let (po, so) = p(&c.object);
            let (pi, _) = p(&c.interior);
            let (ps, ss) = p(&c.silhouette);
            writeln!(
                f,
                "| {} | {:.1} | {:.0} | {:.0}× | {po} | {so} | {pi} | {ps} | {ss} | {} |",
                r.name,
                r.texture_ms,
                r.reference_ms,
                r.reference_ms / r.texture_ms.max(1e-9),
                r.strands
            )?;
        }
        for p in &self.pictures {
            writeln!(f, "wrote {}", p.display())?;
        }
        Ok(())
    }
}

/// The report of [`lod_bench`]: mip-mapped look-ups ([`crate::texture::Lod`] on and
/// full) against one look-up per pixel (off), judged against the same frames with many
/// camera samples per pixel and no mip-maps.
#[derive(Clone, Debug)]
pub struct LodBench {
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    /// (distance factor, PSNR over the object against [`LOD_REFERENCE_SPP`]² samples per
    /// pixel: lod off, on, full).
    pub distances: Vec<(f32, [f64; 3])>,
    /// PSNR of a close-up (every footprint within the base's kernel) with lod on against off.
    pub close_on_off: f64,
    /// Mean |Δ| between consecutive frames of the far orbit (8-bit units): lod off, on,
    /// full and 4×4 samples per pixel.
    pub shimmer: [f64; 4],
    /// (distance factor, median frame's statistics and fastest frame's ms: lod off, on,
    /// full).
    pub timing: Vec<(f32, [(crate::texture::FrameStats, f64); 3])>,
    pub frames: usize,
    /// Building the fur field's UV levels (what lod on reads) and its whole pyramid (lod
    /// full): (ms, MiB of RGBA8 + 16-bit copies) each.
    pub pyramid: [(f64, f64); 2],
    pub pictures: Vec<std::path::PathBuf>,
}

/// Distance factors of [`lod_bench`]: the demo's camera, 3× and 10× as far.
pub const LOD_DISTANCES: [f32; 3] = [1.0, 3.0, 10.0];

/// Samples per pixel per axis of [`lod_bench`]'s still references.
pub const LOD_REFERENCE_SPP: u32 = 8;

/// Mip-mapping measured on the furry teapot with silhouettes (variant 1 of
/// [`teapot_variant`], static) at `width`×`height`: at [`LOD_DISTANCES`] along the demo
/// camera's line of sight (same field of view, so the teapot shrinks), PSNR over the
/// object (the pixels the reference does not leave at the background) with lod off, on
/// and full against [`LOD_REFERENCE_SPP`]² samples per pixel with lod off; a close-up
/// (0.35×) with lod on against off; the shimmer of a 24-frame orbit (1° per frame) at
/// the farthest distance, against the same orbit at 4×4 samples; `frames` frames of each
/// at the two nearer distances timed interleaved; pictures (a near/far/very far strip,
/// the orbit as a GIF) into `out`.
pub fn lod_bench(
    width: u32,
    height: u32,
    frames: usize,
    out: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<LodBench> {
    use crate::compare::Rgb8;
    use crate::scene::render::{prepare, RenderOptions};
    use crate::texture::Lod;
    if frames == 0 {
        return Err(Error::param("frames", "must be at least 1"));
    }
    crate::output::create_dir(out)?;
    let scene = teapot_variant(1, width, height)?;
    // off, on, full, the still reference, the orbit's reference.
    let variants = [
        (1, Lod::Off),
        (1, Lod::On),
        (1, Lod::Full),
        (LOD_REFERENCE_SPP, Lod::Off),
        (4, Lod::Off),
    ];
    let mut prepared = Vec::new();
    let t0 = Instant::now();
    for (spp, lod) in variants {
        let opts = RenderOptions {
            output: Some(out.to_path_buf()),
            cache: Some(out.join("cache")),
            spp: Some(spp),
            lod: Some(lod),
            ..Default::default()
        };
        prepared.push(prepare(&scene, &opts, &mut |_| {})?);
    }
    progress(&format!(
        "fields ready in {:.1} s",
        t0.elapsed().as_secs_f64()
    ));
    let base = scene.camera_at(0.0);
    let bg = scene.background;
    let at = |factor: f32, degrees: f32| {
        let d = base.eye - base.look_at;
        let (s, c) = degrees.to_radians().sin_cos();
        let d = Vec3::new(c * d.x + s * d.z, d.y, -s * d.x + c * d.z) * factor;
        Camera {
            eye: base.look_at + d,
            ..base
        }
    };
    let render = |k: usize, cam: Camera| -> Result<Rgb8> {
        Ok(Rgb8::from_frame(&prepared[k].render_view(cam, 0.0)?.0))
    };
    // The object: pixels the reference does not leave at the background.
    let bg8 = Rgb8::from_frame(&{
        let mut f = crate::frame::Frame::new(1, 1)?;
        f.pixels_mut()[0] = bg.extend(1.0);
        f
    });
    let mask = |r: &Rgb8| -> Vec<f32> {
        r.data
            .chunks(3)
            .map(|p| if p == &bg8.data[..] { 0.0 } else { 1.0 })
            .collect()
    };
    let object_psnr = |a: &Rgb8, b: &Rgb8, m: &[f32]| -> Result<f64> {
        let c = crate::compare::compare(a, b, Some(m))?;
        Ok(c.object.map_or(f64::INFINITY, |m| m.psnr))
    };
    let mut distances = Vec::new();
    let mut strip_rows = Vec::new();
    for &k in &LOD_DISTANCES {
        progress(&format!("{k}× distance"));
        let cam = at(k, 0.0);
        let imgs = [0, 1, 2, 3].map(|v| render(v, cam));
        let [off, on, full, reference] = imgs;
        let (off, on, full, reference) = (off?, on?, full?, reference?);
        let m = mask(&reference);
        distances.push((
            k,
            [
                object_psnr(&off, &reference, &m)?,
                object_psnr(&on, &reference, &m)?,
                object_psnr(&full, &reference, &m)?,
            ],
        ));
        strip_rows.push((k, [off, on, reference]));
    }
    // A close-up: sharpness kept where footprints are small.
    let close = at(0.35, 0.0);
    let (off, on) = (render(0, close)?, render(1, close)?);
    let close_on_off = object_psnr(&on, &off, &mask(&off))?;
    // Shimmer: a slow orbit at the farthest distance.
    progress("far orbit");
    let far = LOD_DISTANCES[LOD_DISTANCES.len() - 1];
    let orbit_frames = 24;
    let mut orbit: [Vec<Rgb8>; 4] = Default::default();
    for i in 0..orbit_frames {
        for (o, v) in orbit.iter_mut().zip([0, 1, 2, 4]) {
            o.push(render(v, at(far, i as f32))?);
        }
    }
    let mad = |v: &[Rgb8]| -> f64 {
        let mut sum = 0f64;
        for w in v.windows(2) {
            sum += w[0]
                .data
                .iter()
                .zip(&w[1].data)
                .map(|(a, b)| (*a as f64 - *b as f64).abs())
                .sum::<f64>()
                / w[0].data.len() as f64;
        }
        sum / (v.len() - 1) as f64
    };
    let shimmer = [0, 1, 2, 3].map(|k| mad(&orbit[k]));
    // Frame time, interleaved, at the nearer distances.
    progress("timing");
    let mut timing = Vec::new();
    for &k in &LOD_DISTANCES[..2] {
        let cam = at(k, 0.0);
        let mut t: [Vec<crate::texture::FrameStats>; 3] = Default::default();
        for (j, _) in t.iter().enumerate() {
            prepared[j].render_view(cam, 0.0)?;
        }
        for _ in 0..frames {
            for (j, tj) in t.iter_mut().enumerate() {
                // Whole frames, traced afresh (the camera is still between them).
                prepared[j].forget_traces();
                let (frame, st) = prepared[j].render_view(cam, 0.0)?;
                std::hint::black_box(frame);
                tj.push(st);
            }
        }
        timing.push((
            k,
            t.map(|mut v| {
                v.sort_by(|a, b| a.total_ms.total_cmp(&b.total_ms));
                (v[v.len() / 2].clone(), v[0].total_ms)
            }),
        ));
    }
    // The fur field's UV levels and its whole pyramid, each on a fresh copy.
    let top = crate::lightfield::pyramid::coarsest(prepared[0].field_slab("fur")?.counts());
    let mut pyramid = [(0.0, 0.0); 2];
    for (p, upto) in pyramid
        .iter_mut()
        .zip([crate::lightfield::pyramid::Level { uv: top.uv, st: 0 }, top])
    {
        let fur = prepared[0].field_slab("fur")?.clone();
        fur.prepare();
        let s = Instant::now();
        std::hint::black_box(crate::lightfield::pyramid::Pyramid::new(&fur, upto));
        *p = (
            s.elapsed().as_secs_f64() * 1e3,
            fur.level_bytes() as f64 / 1048576.0,
        );
    }
    // Pictures: rows near / far / very far, columns off / on / reference; farther rows
    // are the middle 1/k of the frame enlarged (pixels kept square and sharp).
    let tile = (width.min(height) / 2).max(16);
    let view =
        |img: &Rgb8, k: f32| resample_centre(img, (width.min(height) as f32 / k) as u32, tile);
    let mut rows = Vec::new();
    for (k, rgb) in &strip_rows {
        let tiles: Vec<Rgb8> = rgb.iter().map(|x| view(x, *k)).collect();
        rows.push(Rgb8::side_by_side(&tiles.iter().collect::<Vec<_>>())?);
    }
    let strip = stack(&rows);
    let strip_path = out.join("lod_strip.png");
    crate::output::save_png_rgba8(&strip_path, strip.width, strip.height, &strip.to_rgba8())?;
    let gif_frames: Vec<Rgb8> = (0..orbit_frames)
        .map(|i| {
            let tiles: Vec<Rgb8> = [0, 1, 3].iter().map(|&k| view(&orbit[k][i], far)).collect();
            Rgb8::side_by_side(&tiles.iter().collect::<Vec<_>>())
        })
        .collect::<Result<_>>()?;
    let gif_path = out.join("lod_orbit.gif");
    let (gw, gh) = (gif_frames[0].width, gif_frames[0].height);
    crate::output::save_gif(
        &gif_path,
        gw,
        gh,
        &gif_frames.iter().map(|f| f.to_rgba8()).collect::<Vec<_>>(),
        12.0,
    )?;
    Ok(LodBench {
        width,
        height,
        threads: rayon::current_num_threads(),
        distances,
        close_on_off,
        shimmer,
        timing,
        frames,
        pyramid,
        pictures: vec![strip_path, gif_path],
    })
}

/// The centred `side`×`side` square of `img` resampled to `tile`×`tile`: box-averaged
/// when shrinking, nearest pixel when enlarging (aliasing stays visible as it is).
fn resample_centre(img: &crate::compare::Rgb8, side: u32, tile: u32) -> crate::compare::Rgb8 {
    let side = side.clamp(1, img.width.min(img.height));
    let (x0, y0) = ((img.width - side) / 2, (img.height - side) / 2);
    let scale = side as f32 / tile as f32;
    let mut data = Vec::with_capacity((tile * tile * 3) as usize);
    for y in 0..tile {
        for x in 0..tile {
            let (a, b) = (x as f32 * scale, y as f32 * scale);
            let (xa, ya) = (a as u32, b as u32);
            let (xb, yb) = (
                (((x + 1) as f32 * scale) as u32).max(xa + 1).min(side),
                (((y + 1) as f32 * scale) as u32).max(ya + 1).min(side),
            );
            let mut c = [0u32; 3];
            let mut n = 0;
            for yy in ya..yb {
                for xx in xa..xb {
                    let i = (((y0 + yy) * img.width + x0 + xx) * 3) as usize;
                    for (k, ck) in c.iter_mut().enumerate() {
                        *ck += img.data[i + k] as u32;
                    }
                    n += 1;
                }
            }
            data.extend(c.map(|v| ((v + n / 2) / n.max(1)) as u8));
        }
    }
    crate::compare::Rgb8 {
        width: tile,
        height: tile,
        data,
    }
}

/// Images of one width stacked top to bottom.
fn stack(rows: &[crate::compare::Rgb8]) -> crate::compare::Rgb8 {
    let width = rows.first().map_or(0, |r| r.width);
    crate::compare::Rgb8 {
        width,
        height: rows.iter().map(|r| r.height).sum(),
        data: rows.iter().flat_map(|r| r.data.iter().copied()).collect(),
    }
}

impl fmt::Display for LodBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "mip-maps: furry teapot with silhouettes {}x{}, {} threads; reference = {r}×{r} samples per pixel, no mip-maps",
            self.width,
            self.height,
            self.threads,
            r = LOD_REFERENCE_SPP
        )?;
        writeln!(
            f,
            "| distance | PSNR object, lod off | lod on | lod full | gain (on) |"
        )?;
        writeln!(f, "|---|---|---|---|---|")?;
        for (k, [off, on, full]) in &self.distances {
            writeln!(
                f,
                "| {k}× | {off:.2} | {on:.2} | {full:.2} | {:+.2} dB |",
                on - off
            )?;
        }
        if self.close_on_off.is_infinite() {
            writeln!(f, "close-up (0.35×), lod on against off: identical")?;
        } else {
            writeln!(
                f,
                "close-up (0.35×), lod on against off: {:.2} dB",
                self.close_on_off
            )?;
        }
        let [off, on, full, ss] = self.shimmer;
        writeln!(
            f,
            "shimmer at {}× (mean |Δ| between orbit frames ÷ that at 4×4 samples): lod off {:.2}, on {:.2}, full {:.2} ({off:.4} / {on:.4} / {full:.4} / {ss:.4})",
            LOD_DISTANCES[LOD_DISTANCES.len() - 1],
            off / ss.max(1e-12),
            on / ss.max(1e-12),
            full / ss.max(1e-12)
        )?;
        for (k, [(a, a0), (b, b0), (c, c0)]) in &self.timing {
            let line = |s: &crate::texture::FrameStats| {
                format!(
                    "{:.2} ms (trace {:.1}, transform {:.1}, look-up {:.1})",
                    s.total_ms, s.trace_ms, s.transform_ms, s.lookup_ms
                )
            };
            writeln!(
                f,
                "frame time at {k}× (median of {}): lod off {}, on {}, full {}; on ÷ off {:.3} (fastest frames {:.3}), full ÷ off {:.3} ({:.3})",
                self.frames,
                line(a),
                line(b),
                line(c),
                b.total_ms / a.total_ms.max(1e-12),
                b0 / a0.max(1e-12),
                c.total_ms / a.total_ms.max(1e-12),
                c0 / a0.max(1e-12)
            )?;
        }
        let [(a, b), (c, d)] = self.pyramid;
        writeln!(
            f,
            "fur field's levels, built once per process: UV (lod on) {a:.0} ms, {b:.1} MiB; whole pyramid (lod full) {c:.0} ms, {d:.1} MiB"
        )?;
        for p in &self.pictures {
            writeln!(f, "wrote {}", p.display())?;
        }
        Ok(())
    }
}

/// The view angles (degrees from the normal) of [`seam_bench`].
pub const SEAM_ANGLES: [f32; 4] = [0.0, 45.0, 60.0, 75.0];

/// The scene of [`seam_bench`]: a 3×3 light texture of periodic fur on the plane, seen
/// from `angle` degrees off its normal (30° round from the tiles' axes, so both U and V
/// edges face the view), the fur authored at `res` with views parameterised by `st`.
pub fn seam_scene(
    res: Counts,
    st: crate::author::request::ViewParam,
    angle: f32,
    size: u32,
) -> Result<crate::scene::Scene> {
    let (t, p) = (angle.to_radians(), 30f32.to_radians());
    let d = 3.2;
    let eye = Vec3::new(d * t.sin() * p.sin(), d * t.cos(), d * t.sin() * p.cos());
    let up = if angle == 0.0 {
        "[0, 0, -1]"
    } else {
        "[0, 1, 0]"
    };
    fur_plane_scene(
        "<seam bench>",
        size,
        &format!(
            "eye = [{}, {}, {}]\nlook_at = [0, 0, 0]\nup = {up}\nfov = 40",
            eye.x, eye.y, eye.z
        ),
        &format!("res = \"{res}\"\nst = \"{}\"", st.name()),
        "tiles = [3, 3]",
    )
}

/// One row of [`seam_bench`]: a view parameterisation at every angle.
#[derive(Clone, Debug)]
pub struct SeamRow {
    pub st: crate::author::request::ViewParam,
    /// The seam measure (`--stats`' seam_ratio: mean step across tile edges ÷ within
    /// tiles) at each of [`SEAM_ANGLES`].
    pub ratios: Vec<f64>,
    /// PSNR over the object against the reference renderer at each angle.
    pub psnr: Vec<f64>,
}

/// The report of [`seam_bench`].
#[derive(Clone, Debug)]
pub struct SeamBench {
    pub res: Counts,
    pub size: u32,
    pub spp: u32,
    pub rows: Vec<SeamRow>,
    /// Plane row over hemisphere row over reference row, one column per angle.
    pub picture: std::path::PathBuf,
}

/// Seams at oblique and grazing views (issue 11): [`seam_scene`] at each of
/// [`SEAM_ANGLES`] with the thesis's ST plane and with the hemisphere of directions, the
/// seam measure of each frame and its PSNR against the reference renderer (`spp`×`spp`
/// samples per pixel); writes `seams.png` into `out`.
pub fn seam_bench(
    res: Counts,
    size: u32,
    spp: u32,
    out: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<SeamBench> {
    use crate::author::request::ViewParam;
    use crate::compare::Rgb8;
    use crate::scene::render::{prepare, prepare_reference};
    let (opts, ropts) = reference_options(out, spp)?;
    let mut references = Vec::new();
    for &a in &SEAM_ANGLES {
        progress(&format!("reference at {a}°"));
        let scene = seam_scene(res, ViewParam::Plane, a, size)?;
        let (frame, coverage, _) =
            prepare_reference(&scene, &opts, ropts)?.render_frame(0, None)?;
        references.push((Rgb8::from_frame(&frame), coverage));
    }
    let mut rows = Vec::new();
    let mut pictures = Vec::new();
    for st in [ViewParam::Plane, ViewParam::Hemisphere] {
        progress(&format!("light texture, st = {}", st.name()));
        let mut row = SeamRow {
            st,
            ratios: Vec::new(),
            psnr: Vec::new(),
        };
        for (k, &a) in SEAM_ANGLES.iter().enumerate() {
            let scene = seam_scene(res, st, a, size)?;
            let (frame, stats) = prepare(&scene, &opts, &mut |_| {})?.render_frame(0)?;
            let img = Rgb8::from_frame(&frame);
            let c = crate::compare::compare(&img, &references[k].0, Some(&references[k].1))?;
            row.ratios.push(stats.seam_ratio.unwrap_or(f64::NAN));
            row.psnr.push(c.object.map_or(f64::NAN, |m| m.psnr));
            pictures.push(img);
        }
        rows.push(row);
    }
    pictures.extend(references.into_iter().map(|r| r.0));
    let n = SEAM_ANGLES.len();
    let lines = pictures
        .chunks(n)
        .map(|c| Rgb8::side_by_side(&c.iter().collect::<Vec<_>>()))
        .collect::<Result<Vec<_>>>()?;
    let picture = out.join("seams.png");
    let sheet = stack(&lines);
    crate::output::save_png_rgba8(&picture, sheet.width, sheet.height, &sheet.to_rgba8())?;
    Ok(SeamBench {
        res,
        size,
        spp,
        rows,
        picture,
    })
}

impl fmt::Display for SeamBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "seams: a 3x3 fur light texture ({}) on the plane, {}x{}, against the reference ({}x{} samples per pixel)",
            self.res, self.size, self.size, self.spp, self.spp
        )?;
        let angles: Vec<String> = SEAM_ANGLES.iter().map(|a| format!("{a}°")).collect();
        writeln!(
            f,
            "| st | seam ratio {} | PSNR object {} |",
            angles.join(" / "),
            angles.join(" / ")
        )?;
        writeln!(f, "|---|---|---|")?;
        for r in &self.rows {
            let j = |v: &[f64], p: usize| {
                v.iter()
                    .map(|x| format!("{x:.p$}"))
                    .collect::<Vec<_>>()
                    .join(" / ")
            };
            writeln!(
                f,
                "| {} | {} | {} |",
                r.st.name(),
                j(&r.ratios, 3),
                j(&r.psnr, 2)
            )?;
        }
        writeln!(
            f,
            "wrote {} (rows: plane, hemisphere, reference)",
            self.picture.display()
        )
    }
}

/// Tiles across the plane of [`repetition_bench`] (a large plane: 12 × 12 patches).
pub const REPETITION_TILES: u32 = 12;

/// The scene of [`repetition_bench`]: fur (`res`) tiled 12 × 12 over the plane, seen
/// from 45° off its normal at `size`², the field synthesised first when `synthesize`
/// gives (tiles, method, threshold).
pub fn repetition_scene(
    res: Counts,
    size: u32,
    synthesize: Option<(u32, crate::synth::Method, f32)>,
) -> Result<crate::scene::Scene> {
    // A long lens (far, narrow): every point is seen from nearly the same direction, so
    // what repeats on the plane repeats in the picture.
    let t = 45f32.to_radians();
    let d = 12.0;
    let synth = synthesize.map_or(String::new(), |(n, m, th)| {
        format!(
            "synthesize = {{ tiles = [{n}, {n}], method = \"{}\", threshold = {th} }}",
            m.name()
        )
    });
    fur_plane_scene(
        "<repetition bench>",
        size,
        &format!(
            "eye = [0, {}, {}]\nlook_at = [0, 0, 0.05]\nfov = 9",
            d * t.cos(),
            d * t.sin()
        ),
        &format!("res = \"{res}\"\n{synth}"),
        &format!("tiles = [{REPETITION_TILES}, {REPETITION_TILES}]\nbase = [0.53, 0.41, 0.29]"),
    )
}

/// A benchmark scene: the fur patch (`field`: its further keys) tiled over the plane
/// (`object`: its further keys), `size`² pixels, the camera table's keys `camera`, a dark
/// background.
fn fur_plane_scene(
    name: &str,
    size: u32,
    camera: &str,
    field: &str,
    object: &str,
) -> Result<crate::scene::Scene> {
    crate::scene::parse(
        std::path::Path::new(name),
        std::path::Path::new("."),
        &format!(
            r#"
[output]
size = [{size}, {size}]
[camera]
{camera}
[light]
background = [0.05, 0.05, 0.07]
[field.fur]
patch = "fur"
{field}
[[object]]
surface = "plane"
texture = "fur"
{object}
"#
        ),
    )
}

/// Half the side of the box [`plane_correlation`] subtracts the mean of (pixels).
pub const HIGH_PASS_RADIUS: usize = 6;

/// Luminance (0–255) minus its mean over the (2r + 1)² box around each pixel (clamped at
/// the frame's edges): the texture's detail without the shading's slow gradients.
fn high_pass(img: &crate::compare::Rgb8, r: usize) -> Vec<f32> {
    let (w, h) = (img.width as usize, img.height as usize);
    let lum: Vec<f64> = img
        .data
        .chunks_exact(3)
        .map(|p| {
            f64::from(crate::color::luminance(
                p[0] as f32,
                p[1] as f32,
                p[2] as f32,
            ))
        })
        .collect();
    // Summed-area table, one row and column of zeros in front.
    let mut sat = vec![0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0f64;
        for x in 0..w {
            row += lum[y * w + x];
            sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
        }
    }
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
            let sum = sat[y1 * (w + 1) + x1] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0]
                + sat[y0 * (w + 1) + x0];
            (lum[i] - sum / ((x1 - x0) * (y1 - y0)) as f64) as f32
        })
        .collect()
}

/// The repetition measure of issue 15 on a frame of the plane y = 0 (`surface =
/// "plane"`, [−1, 1]² in x and z): the correlation coefficient of the frame's detail
/// (`high_pass`: luminance less its local mean, so that shading does not correlate)
/// with itself each of `lags` away on the plane (world units) — every pixel whose point P
/// on the plane and P + lag both lie on it (0.1 in from its border), the second read
/// bilinearly where P + lag appears. 1 where the picture repeats with that period, near 0
/// where it does not. The detail is computed once for all lags.
pub fn plane_correlation(
    img: &crate::compare::Rgb8,
    camera: &Camera,
    lags: &[Vec3],
) -> Result<Vec<f64>> {
    let rays = camera.rays()?;
    let (w, h) = (img.width as usize, img.height as usize);
    let detail = high_pass(img, HIGH_PASS_RADIUS);
    // Away from the plane's border, where the high pass would see the background.
    let on_plane = |p: Vec3| p.x.abs() <= 0.9 && p.z.abs() <= 0.9;
    lags.iter()
        .map(|&lag| {
            let mut pairs = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    let r = rays.ray(x as u32, y as u32);
                    if r.dir.y >= 0.0 {
                        continue;
                    }
                    let p = r.at(-r.origin.y / r.dir.y);
                    let q = p + lag;
                    if !(on_plane(p) && on_plane(q)) {
                        continue;
                    }
                    let Some((qx, qy)) = rays.project(q) else {
                        continue;
                    };
                    if !(qx >= 0.0 && qy >= 0.0 && qx < (w - 1) as f32 && qy < (h - 1) as f32) {
                        continue;
                    }
                    let b = crate::lightfield::grid::bilinear(&detail, w, h, qx, qy);
                    pairs.push((f64::from(detail[y * w + x]), f64::from(b)));
                }
            }
            correlation(&pairs).ok_or_else(|| {
                Error::param(
                    "lag",
                    format!(
                        "{lag}: fewer than 16 pixels of the plane have a partner that far on it"
                    ),
                )
            })
        })
        .collect()
}

/// The correlation coefficient of `pairs` (1 where either side is constant); `None` for
/// fewer than 16 pairs.
fn correlation(pairs: &[(f64, f64)]) -> Option<f64> {
    if pairs.len() < 16 {
        return None;
    }
    let n = pairs.len() as f64;
    let (ma, mb) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sab, mut saa, mut sbb) = (0f64, 0f64, 0f64);
    for &(a, b) in pairs {
        sab += (a - ma) * (b - mb);
        saa += (a - ma) * (a - ma);
        sbb += (b - mb) * (b - mb);
    }
    Some(if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        1.0
    })
}

/// One row of [`repetition_bench`].
#[derive(Clone, Debug)]
pub struct RepetitionRow {
    /// `None`: the authored patch tiled; else the synthesis method and threshold.
    pub synthesis: Option<(crate::synth::Method, f32)>,
    /// [`plane_correlation`] one tile along O_u (across the picture: points at the same
    /// distance, seen at the same angle — a lag in depth would compare different views
    /// of the fur and different mip levels), and four (the synthesis's own period).
    pub one_tile: f64,
    pub four_tiles: f64,
    /// The same at half a tile: the measure's floor where nothing repeats.
    pub half_tile: f64,
    /// The field's [`crate::synth::light::neighbour_steps`]: sharpness (UV) and
    /// view-to-view step (ST).
    pub steps: (f64, f64),
    /// Seconds to synthesise (0 for the patch; from the cache: not timed, NaN).
    pub seconds: f64,
}

/// The report of [`repetition_bench`].
#[derive(Clone, Debug)]
pub struct RepetitionBench {
    pub res: Counts,
    pub size: u32,
    pub rows: Vec<RepetitionRow>,
    /// The frames side by side, patch first.
    pub picture: std::path::PathBuf,
}

/// The syntheses [`repetition_bench`] compares: De Bonet's at thresholds 1, 2 and 3 and
/// quilting at its default tolerance.
pub const REPETITION_SYNTHESES: [(crate::synth::Method, f32); 4] = [
    (crate::synth::Method::DeBonet, 1.0),
    (crate::synth::Method::DeBonet, 2.0),
    (crate::synth::Method::DeBonet, 3.0),
    (crate::synth::Method::Quilt, 0.1),
];

/// Repetition (issue 15): [`repetition_scene`] with the authored fur patch tiled, and
/// with each of the 4 × 4 [`REPETITION_SYNTHESES`] of it; the correlation at the tile
/// period and at four tiles, the fields' sharpness and view coherence; writes
/// `repetition.png` into `out`.
pub fn repetition_bench(
    res: Counts,
    size: u32,
    out: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<RepetitionBench> {
    use crate::compare::Rgb8;
    use crate::scene::render::prepare;
    let opts = crate::scene::render::RenderOptions {
        output: Some(out.to_path_buf()),
        cache: Some(out.join("cache")),
        ..Default::default()
    };
    crate::output::create_dir(out)?;
    let tile = 2.0 / REPETITION_TILES as f32;
    let mut rows = Vec::new();
    let mut pictures = Vec::new();
    let cases = std::iter::once(None).chain(REPETITION_SYNTHESES.iter().map(|&c| Some(c)));
    for synthesis in cases {
        progress(&match synthesis {
            None => "the patch tiled".to_string(),
            Some((m, t)) => format!("a 4x4 synthesis, {} at {t}", m.name()),
        });
        let scene = repetition_scene(res, size, synthesis.map(|(m, t)| (4, m, t)))?;
        let t0 = Instant::now();
        let mut synthesised = false;
        let p = prepare(&scene, &opts, &mut |e| {
            if let crate::scene::render::Event::Field { how, .. } = e {
                synthesised |= how == crate::scene::render::FieldLoad::Synthesizing;
            }
        })?;
        let seconds = match synthesis {
            None => 0.0,
            Some(_) if synthesised => t0.elapsed().as_secs_f64(),
            Some(_) => f64::NAN,
        };
        let (frame, _) = p.render_frame(0)?;
        let img = Rgb8::from_frame(&frame);
        let camera = scene.camera_at(0.0);
        let corr = plane_correlation(&img, &camera, &[0.5, 1.0, 4.0].map(|k| Vec3::X * tile * k))?;
        rows.push(RepetitionRow {
            synthesis,
            one_tile: corr[1],
            four_tiles: corr[2],
            half_tile: corr[0],
            steps: crate::synth::light::neighbour_steps(p.field_slab("fur")?),
            seconds,
        });
        pictures.push(img);
    }
    let picture = out.join("repetition.png");
    let sheet = Rgb8::side_by_side(&pictures.iter().collect::<Vec<_>>())?;
    crate::output::save_png_rgba8(&picture, sheet.width, sheet.height, &sheet.to_rgba8())?;
    Ok(RepetitionBench {
        res,
        size,
        rows,
        picture,
    })
}

impl fmt::Display for RepetitionBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "repetition: fur ({}) tiled {t}x{t} over the plane, {s}x{s} from 45°",
            self.res,
            t = REPETITION_TILES,
            s = self.size
        )?;
        writeln!(
            f,
            "| texture | correlation at 1 tile | at 4 tiles | at ½ tile | UV step | view step | synthesis s |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|")?;
        for r in &self.rows {
            let name = match r.synthesis {
                None => "the patch".to_string(),
                Some((m, t)) => format!("4x4 {}, threshold {t}", m.name()),
            };
            writeln!(
                f,
                "| {name} | {:.3} | {:.3} | {:.3} | {:.2} | {:.2} | {} |",
                r.one_tile,
                r.four_tiles,
                r.half_tile,
                r.steps.0,
                r.steps.1,
                if r.seconds.is_nan() {
                    "cached".to_string()
                } else {
                    format!("{:.1}", r.seconds)
                }
            )?;
        }
        writeln!(
            f,
            "wrote {} (the patch, then each synthesis)",
            self.picture.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_variant_keys_name_the_rows_in_order_and_an_unknown_one_is_refused() {
        // The rows: the exact path's variants (the wind without silhouettes after texture
        // only) and the demo's still camera, the real-time path's (its first also from
        // the still camera), and the untextured baseline last.
        let mut rows: Vec<String> = [0, 1, 2, 4]
            .map(|k| TEXTURE_VARIANTS[k].to_string())
            .to_vec();
        rows.push(STILL_VARIANT.into());
        for (n, k) in FAST_VARIANTS.into_iter().enumerate() {
            rows.push(format!("real time: {}", TEXTURE_VARIANTS[k]));
            if n == 0 {
                rows.push(format!("real time: {STILL_VARIANT}"));
            }
        }
        rows.push(TEXTURE_VARIANTS[3].into());
        assert_eq!(
            TEXTURE_VARIANT_KEYS.map(|(_, l)| l.to_string()).to_vec(),
            rows
        );
        // Every key names one row.
        let mut keys: Vec<&str> = TEXTURE_VARIANT_KEYS.map(|(k, _)| k).to_vec();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), TEXTURE_VARIANT_KEYS.len());
        // Refused before anything is authored, naming the flag and every key.
        let e = texture_bench(64, 48, 1, None, Some("windy")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("variant: unknown variant \"windy\""),
            "{msg}"
        );
        for (k, _) in TEXTURE_VARIANT_KEYS {
            assert!(msg.contains(k), "{msg}");
        }
    }
}
