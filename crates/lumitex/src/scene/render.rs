//! Rendering a scene's frames (`lumitex render`): authored light fields are cached by the
//! hash of their description, every frame is an independent output file written under a
//! temporary name and renamed, a frame range can be split into shards for a render farm
//! (frames I, I+N, … of the range), and `resume` skips frames already written whole.
//! Several objects are composited by distance per pixel (front to back, premultiplied).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{Vec2, Vec4};

use super::{cache_key, FieldSource, Format, Mode, Scene};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::lightfield::{self, LightField};
use crate::surface::{Shell, Surface};
use crate::texture::{FrameStats, Graft, LightTexture, TextureRender};

/// How to render.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    /// Overrides the scene's output folder.
    pub output: Option<PathBuf>,
    /// Overrides the scene's frame range.
    pub frames: Option<crate::frames::FrameRange>,
    /// (I, N): render frames I−1, I−1+N, … of the range (1-based I, as farm job arrays count).
    pub shard: Option<(u32, u32)>,
    pub resume: bool,
    /// Cache folder (default: `cache/` in the output folder); `no_cache` re-authors.
    pub cache: Option<PathBuf>,
    pub no_cache: bool,
    /// Quick look: a quarter of the size, fields at most 32×32×4×4, one ray per sample.
    pub preview: bool,
    /// Render the ground truth instead (`--reference`): the patches' primitives grown over
    /// the surfaces and ray traced ([`crate::reference`]); no light field is authored.
    pub reference: Option<crate::reference::ReferenceOptions>,
    /// Overrides the scene's camera samples per pixel (`[output] spp`).
    pub spp: Option<u32>,
    /// Overrides the scene's mip-mapping switch (`[output] lod`).
    pub lod: Option<crate::texture::Lod>,
    /// Measure the seams of every frame (`--stats`' `seam_ratio`): one more pass over
    /// each frame (≈ 8 ms at 500²), so only when asked.
    pub seam_stats: bool,
    /// Render every object the real-time path renders by it (`--fast`,
    /// [`ViewSettings::fast`]), the others the exact way.
    pub fast: bool,
}

/// What happened, for progress displays and logs.
/// Where a scene's field comes from on this run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldLoad {
    /// The scene names a light field file.
    File,
    /// An authored field found in the cache.
    Cached,
    /// An authored field not in the cache: authored now.
    Authoring,
    /// A field's synthesis (`synthesize = { … }`) found in the cache.
    CachedSynthesis,
    /// A field's synthesis not in the cache: synthesised now.
    Synthesizing,
}

impl FieldLoad {
    /// The word progress lines use.
    pub fn verb(self) -> &'static str {
        match self {
            FieldLoad::File => "reading",
            FieldLoad::Cached => "cached",
            FieldLoad::Authoring => "authoring",
            FieldLoad::CachedSynthesis => "cached synthesis",
            FieldLoad::Synthesizing => "synthesising",
        }
    }
}

#[derive(Debug)]
pub enum Event<'a> {
    /// A field is being read from its file, read from the cache, or authored.
    Field {
        name: &'a str,
        how: FieldLoad,
        path: &'a Path,
    },
    /// Frames to render in this run (after sharding and resuming).
    Plan {
        frames: usize,
        skipped: usize,
    },
    Frame {
        frame: u32,
        stats: &'a FrameStats,
        files: &'a [PathBuf],
    },
    Wrote(&'a Path),
    /// A reference frame was written (`render --reference`).
    ReferenceFrame {
        frame: u32,
        stats: &'a crate::reference::ReferenceStats,
        files: &'a [PathBuf],
    },
    /// Rows of a reference frame done (of `rows`).
    Rows {
        frame: u32,
        done: usize,
        rows: usize,
    },
    /// Something was skipped (ffmpeg missing for MP4).
    Warning(&'a str),
}

/// Changes to a scene's look for one frame ([`Prepared::render_view_with`]): what the
/// interactive viewer's toggles set. The default is the scene as written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewSettings {
    /// Textured, untextured or ray classes (Fig 4.9); `None`: the scene's `mode`.
    pub mode: Option<Mode>,
    /// Grafted silhouettes (4.4) where the scene has them; `false` draws the inner
    /// surface's regular pixels only.
    pub silhouettes: bool,
    /// Every object's reconstruction filter; `None`: each object's own.
    pub filter: Option<crate::lightfield::Filter>,
    /// Mip-mapped look-ups; `None`: the scene's (or the render options').
    pub lod: Option<crate::texture::Lod>,
    /// Factor on every displacement field's and vortex's amplitude (0: no wind).
    pub wind_amplitude: f32,
    /// Factor on the warps' clock: the wind at `time` is the scene's at `speed · time`.
    pub wind_speed: f32,
    /// Rotation applied to every light's direction (or position), about the origin.
    pub light_turn: glam::Quat,
    /// Frame size before N×N sampling; `None`: the scene's.
    pub size: Option<(u32, u32)>,
    /// N for N×N samples per pixel; `None`: the scene's.
    pub spp: Option<u32>,
    /// Measure the seams (`--stats`' seam_ratio; one more pass over the frame).
    pub measure_seams: bool,
    /// The real-time path ([`TextureRender::render_fast`]) for every object it renders;
    /// the exact path for the others.
    ///
    /// [`TextureRender::render_fast`]: crate::texture::render::TextureRender::render_fast
    pub fast: bool,
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            mode: None,
            silhouettes: true,
            filter: None,
            lod: None,
            wind_amplitude: 1.0,
            wind_speed: 1.0,
            light_turn: glam::Quat::IDENTITY,
            size: None,
            spp: None,
            measure_seams: false,
            fast: false,
        }
    }
}

impl ViewSettings {
    /// Whether the look (all but size and sampling) is the scene's own.
    pub fn is_scene_look(&self) -> bool {
        let d = ViewSettings::default();
        ViewSettings {
            size: None,
            spp: None,
            measure_seams: false,
            ..*self
        } == d
    }

    fn turn_light(&self, l: crate::trace::Light) -> crate::trace::Light {
        use crate::trace::Light;
        if self.light_turn == glam::Quat::IDENTITY {
            return l;
        }
        match l {
            Light::Distant { to_light, colour } => Light::Distant {
                to_light: self.light_turn * to_light,
                colour,
            },
            Light::Point { position, colour } => Light::Point {
                position: self.light_turn * position,
                colour,
            },
        }
    }
}

/// A warp seen through the viewer's wind controls: `amplitude` times the field at
/// `speed · time`.
#[derive(Debug)]
struct Scaled<'a, F: ?Sized> {
    field: &'a F,
    amplitude: f32,
    speed: f32,
}

impl<F: crate::animate::DisplacementField + ?Sized> crate::animate::DisplacementField
    for Scaled<'_, F>
{
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        self.field.displace(x, y, time * self.speed) * self.amplitude
    }
    fn bound(&self) -> f32 {
        self.field.bound() * self.amplitude.abs()
    }
    fn feature_size(&self) -> f32 {
        self.field.feature_size()
    }
}

impl<F: crate::animate::vortex::ViewRotation + ?Sized> crate::animate::vortex::ViewRotation
    for Scaled<'_, F>
{
    fn angle(&self, x: f32, y: f32, time: f32) -> f32 {
        self.field.angle(x, y, time * self.speed) * self.amplitude
    }
}

/// A scene with its fields, surfaces and shells ready.
pub struct Prepared<'s> {
    pub scene: &'s Scene,
    fields: BTreeMap<String, LightField>,
    /// The light set of each relightable field.
    sets: BTreeMap<String, crate::relight::LightSet>,
    surfaces: Vec<Surface>,
    shells: Vec<Option<Shell>>,
    /// Each object's last trace, reused by the next frame from the same camera.
    reuse: Vec<crate::texture::render::TraceReuse>,
    pub folder: PathBuf,
    width: u32,
    height: u32,
    /// N×N camera samples per pixel and mip-mapping, from the scene or the options.
    spp: u32,
    lod: crate::texture::Lod,
    /// Frames measure their seams ([`RenderOptions::seam_stats`]).
    seam_stats: bool,
    /// Frames take the real-time path where it applies ([`RenderOptions::fast`]).
    fast: bool,
}

/// Authors (or reads from the cache) and loads every field, builds surfaces and shells.
pub fn prepare<'s>(
    scene: &'s Scene,
    opts: &RenderOptions,
    report: &mut dyn FnMut(Event),
) -> Result<Prepared<'s>> {
    let folder = opts.output.clone().unwrap_or(scene.output.folder.clone());
    let spp = opts.spp.unwrap_or(scene.output.spp);
    let (width, height) = frame_size(scene, opts);
    crate::texture::render::check_spp(spp, width, height)?;
    crate::output::create_dir(&folder)?;
    // Even a run that writes nothing (`--resume` with every frame done) clears the
    // temporary files interrupted runs left here.
    crate::output::remove_stale_temp_files(&folder);
    let cache = opts.cache.clone().unwrap_or(folder.join("cache"));
    let mut fields = BTreeMap::new();
    let mut sets = BTreeMap::new();
    for (name, src) in &scene.fields {
        let synthesis = scene.synthesis.get(name);
        let base = |report: &mut dyn FnMut(Event)| match synthesis {
            None => load_source(name, src, &cache, opts, report),
            Some(req) => synthesized(name, src, req, &cache, opts, report)
                .map_err(|e| field_error(name, src, "", e)),
        };
        let lf = match scene.compression.get(name) {
            None => base(report)?,
            Some(p) => compressed(name, src, synthesis, p, &cache, opts, report, base)
                .map_err(|e| field_error(name, src, "", e))?,
        };
        if let Some(set) = field_set(name, src, &lf)? {
            sets.insert(name.clone(), set);
        }
        crate::relight::prepare(&lf, sets.contains_key(name));
        fields.insert(name.clone(), lf);
    }
    let mut surfaces = Vec::new();
    let mut shells = Vec::new();
    for o in &scene.objects {
        let (s, sh) = object_parts(scene, o, &fields, &sets)?;
        surfaces.push(s);
        shells.push(sh);
    }
    Ok(Prepared {
        scene,
        fields,
        sets,
        reuse: surfaces.iter().map(|_| Default::default()).collect(),
        surfaces,
        shells,
        folder,
        width,
        height,
        spp,
        lod: opts.lod.unwrap_or(scene.output.lod),
        seam_stats: opts.seam_stats,
        fast: opts.fast,
    })
}

/// An error about field `name`, naming its file if it has one (`what` after the field's
/// name, e.g. ", slab 0").
fn field_error(name: &str, src: &FieldSource, what: &str, e: Error) -> Error {
    match src {
        FieldSource::File(p) => Error::format(p, format!("field '{name}'{what}"), e.to_string()),
        FieldSource::Author(_) => Error::param(format!("field '{name}'"), e.to_string()),
    }
}

/// The authoring request of an authored field as this run makes it (`--preview` shrinks
/// it).
fn effective_request(
    req: &crate::author::request::AuthorRequest,
    opts: &RenderOptions,
) -> crate::author::request::AuthorRequest {
    let mut req = req.clone();
    if opts.preview {
        let c = req.counts;
        req.counts =
            crate::lightfield::Counts::new(c.nu.min(32), c.nv.min(32), c.ns.min(4), c.nt.min(4));
        req.spp = 1;
    }
    req
}

/// Field `name` from its source: read from its file, or authored (cached under `cache`
/// by the hash of its request).
fn load_source(
    name: &str,
    src: &FieldSource,
    cache: &Path,
    opts: &RenderOptions,
    report: &mut dyn FnMut(Event),
) -> Result<LightField> {
    match src {
        FieldSource::File(p) => {
            report(Event::Field {
                name,
                how: FieldLoad::File,
                path: p,
            });
            lightfield::load(p)
        }
        FieldSource::Author(req) => {
            let req = effective_request(req, opts);
            let path = cache.join(format!("{name}-{:016x}.lfz", cache_key(&req)));
            let cached = (name, path.as_path(), FieldLoad::Cached);
            cached_or_made(cached, cache, opts, report, |report| {
                report(Event::Field {
                    name,
                    how: FieldLoad::Authoring,
                    path: &path,
                });
                crate::author::request::author(&req, None)
            })
        }
    }
}

/// Field `name`'s cache file `path`: read (reported as `how`) when it is there and the
/// cache is on, else made by `make` (which reports what it does), saved there under
/// `cache` and returned.
fn cached_or_made(
    (name, path, how): (&str, &Path, FieldLoad),
    cache: &Path,
    opts: &RenderOptions,
    report: &mut dyn FnMut(Event),
    make: impl FnOnce(&mut dyn FnMut(Event)) -> Result<LightField>,
) -> Result<LightField> {
    if !opts.no_cache && path.is_file() {
        report(Event::Field { name, how, path });
        return lightfield::load(path);
    }
    let lf = make(report)?;
    crate::output::create_dir(cache)?;
    lightfield::save(path, &lf)?;
    Ok(lf)
}

/// What a field's cache key says of its source: an authored field's request as this run
/// makes it; a file's path, size and modification time.
fn source_description(src: &FieldSource, opts: &RenderOptions) -> Result<String> {
    Ok(match src {
        FieldSource::Author(r) => {
            format!("authored {:016x}", cache_key(&effective_request(r, opts)))
        }
        FieldSource::File(p) => {
            let m = std::fs::metadata(p).map_err(|e| Error::io(p, "reading", e))?;
            format!("{} {} {:?}", p.display(), m.len(), m.modified().ok())
        }
    })
}

/// Field `name` vector-quantised with `p` (`codec = "vq"`), cached under `cache` by its
/// source's description, its synthesis and `p`: a cached compressed field is read as it
/// is, its raw source neither authored nor read; else `base` makes the raw field.
#[allow(clippy::too_many_arguments)]
fn compressed(
    name: &str,
    src: &FieldSource,
    synthesis: Option<&crate::synth::LightSynthesis>,
    p: &crate::lightfield::vq::VqParams,
    cache: &Path,
    opts: &RenderOptions,
    report: &mut dyn FnMut(Event),
    base: impl FnOnce(&mut dyn FnMut(Event)) -> Result<LightField>,
) -> Result<LightField> {
    let key = crate::scene::fnv1a(
        format!(
            "lumitex-vq v{} {} {synthesis:?} {p:?}",
            crate::lightfield::container::VERSION_MAJOR,
            source_description(src, opts)?
        )
        .as_bytes(),
    );
    let path = cache.join(format!("{name}-vq-{key:016x}.lfz"));
    let cached = (name, path.as_path(), FieldLoad::Cached);
    cached_or_made(cached, cache, opts, report, |report| {
        let raw = base(report)?;
        Ok(crate::lightfield::vq::compress(&raw, p)?.0)
    })
}

/// Field `name`'s synthesis `req` (thesis 4.3, [`crate::synth::light`]), cached under
/// `cache` by the source's description (an authored field's request as this run makes
/// it; a file's path, size and modification time) and the request: a cached synthesis
/// neither reads nor authors its source.
fn synthesized(
    name: &str,
    src: &FieldSource,
    req: &crate::synth::LightSynthesis,
    cache: &Path,
    opts: &RenderOptions,
    report: &mut dyn FnMut(Event),
) -> Result<LightField> {
    let source = source_description(src, opts)?;
    let key = crate::scene::fnv1a(
        format!(
            "lumitex-synthesis v{} generation {} {source} {req:?}",
            env!("CARGO_PKG_VERSION"),
            crate::synth::light::GENERATION,
        )
        .as_bytes(),
    );
    let path = cache.join(format!("{name}-synth-{key:016x}.lfz"));
    let cached = (name, path.as_path(), FieldLoad::CachedSynthesis);
    cached_or_made(cached, cache, opts, report, |report| {
        let lf = load_source(name, src, cache, opts, report)?;
        report(Event::Field {
            name,
            how: FieldLoad::Synthesizing,
            path: &path,
        });
        Ok(crate::synth::synthesize_field(&lf, req)?.0)
    })
}

/// Checks a loaded field as a scene uses it: at least one slab, and well-formed light-set
/// metadata; returns its light set if it is relightable. Errors name the field's file.
fn field_set(
    name: &str,
    src: &FieldSource,
    lf: &LightField,
) -> Result<Option<crate::relight::LightSet>> {
    let named_file = |e: Error| field_error(name, src, "", e);
    if lf.slabs.is_empty() {
        return Err(named_file(Error::param(
            "slabs",
            "the light field has no slab",
        )));
    }
    crate::relight::light_set(lf).map_err(named_file)
}

/// Builds an object's surface (reading and validating its mesh) and shell, and checks
/// that each field bound to it — among those in `fields` — fits its role (texture, edge).
fn object_parts(
    scene: &Scene,
    o: &crate::scene::Object,
    fields: &BTreeMap<String, LightField>,
    sets: &BTreeMap<String, crate::relight::LightSet>,
) -> Result<(Surface, Option<Shell>)> {
    // Fail now, naming the field (and its file), if a binding does not fit its slab.
    let named = |name: &str, e: Error| field_error(name, &scene.fields[name], ", slab 0", e);
    let texture = match fields.get(&o.texture) {
        Some(lf) => {
            Some(LightTexture::new(&lf.slabs[0], o.tiles).map_err(|e| named(&o.texture, e))?)
        }
        None => None,
    };
    // A synthesised texture repeats every `cells` tiles; the layout closes on them.
    let cells = match (texture, scene.synthesis.get(&o.texture)) {
        (Some(t), _) => t.cells(),
        (None, Some(s)) => Vec2::new(s.tiles[0] as f32, s.tiles[1] as f32),
        (None, None) => Vec2::ONE,
    };
    let s = Surface::named_for_texture(&o.surface, o.tiles, cells).map_err(|e| {
        Error::param(
            format!("object with texture '{}'", o.texture),
            e.to_string(),
        )
    })?;
    let sh = match &o.silhouette {
        Some(g) => Some(s.shell(g.shell, g.scale)?),
        None => None,
    };
    if let Some(g) = &o.silhouette {
        for e in std::iter::once(&g.edge).chain(g.edge_back.as_ref()) {
            if let Some(lf) = fields.get(e) {
                crate::texture::EdgeTexture::new(&lf.slabs[0]).map_err(|err| named(e, err))?;
            }
        }
        if let Some(b) = g.edge_back.as_ref().filter(|b| sets.contains_key(*b)) {
            return Err(named(
                b,
                Error::param(
                    "edge_back",
                    "a relightable edge field is lit from every side: give it as `edge` and leave `edge_back` out",
                ),
            ));
        }
    }
    Ok((s, sh))
}

/// What [`check`] verified.
#[derive(Clone, Debug, Default)]
pub struct CheckReport {
    /// Field files read and decoded in full (every checksum verified).
    pub files: usize,
    /// Fields lumitex would author (their requests checked; authored at render time).
    pub authored: usize,
    /// Surfaces built (meshes read and validated).
    pub surfaces: usize,
}

/// `lumitex check`: everything `render` verifies before its first frame, by the same
/// code — every field file read and decoded, its light set read, every mesh read and
/// validated, every shell built, every binding of a field to an object checked — without
/// authoring a field or writing a file. A scene `check` accepts is one `render` starts.
pub fn check(scene: &Scene) -> Result<CheckReport> {
    let mut report = CheckReport::default();
    let mut fields = BTreeMap::new();
    let mut sets = BTreeMap::new();
    for (name, src) in &scene.fields {
        match src {
            FieldSource::File(p) => {
                let lf = lightfield::load(p)?;
                if let Some(set) = field_set(name, src, &lf)? {
                    sets.insert(name.clone(), set);
                }
                fields.insert(name.clone(), lf);
                report.files += 1;
            }
            FieldSource::Author(req) => {
                req.check()
                    .map_err(|e| Error::param(format!("field '{name}'"), e.to_string()))?;
                report.authored += 1;
            }
        }
    }
    for o in &scene.objects {
        object_parts(scene, o, &fields, &sets)?;
        report.surfaces += 1;
    }
    Ok(report)
}

impl Prepared<'_> {
    /// Field `name` as loaded (authored, read, or synthesised).
    pub fn field(&self, name: &str) -> Option<&LightField> {
        self.fields.get(name)
    }

    /// The relightable slabs of field `name`, if it is one.
    pub fn relit(&self, name: &str) -> Option<crate::relight::Relit<'_>> {
        let set = self.sets.get(name)?;
        let slabs = &self.fields[name].slabs;
        Some(crate::relight::Relit {
            set,
            ambient: &slabs[0],
            lit: &slabs[1..],
        })
    }

    /// Slab 0 of field `name`.
    pub fn field_slab(&self, name: &str) -> Result<&crate::lightfield::Slab> {
        self.fields
            .get(name)
            .and_then(|f| f.slabs.first())
            .ok_or_else(|| Error::param("field", format!("the scene has no field '{name}'")))
    }

    /// Forgets every object's kept trace ([`crate::texture::TraceReuse`]): the next frame
    /// traces afresh, as a moving camera's does — what a benchmark of whole frames from
    /// one camera calls before each.
    pub fn forget_traces(&self) {
        self.reuse.iter().for_each(|r| r.clear());
    }

    /// Renders frame `f` (time f / fps): every object as a layer, composited by distance.
    pub fn render_frame(&self, f: u32) -> Result<(Frame, FrameStats)> {
        let time = f as f32 / self.scene.output.fps;
        let view = ViewSettings {
            measure_seams: self.seam_stats,
            fast: self.fast,
            ..ViewSettings::default()
        };
        self.render_view_with(self.scene.camera_at(time), time, &view)
    }

    /// Renders the scene at `time` from `camera` (its size replaced by the frame's): what
    /// [`Prepared::render_frame`] does with the scene's own camera.
    pub fn render_view(
        &self,
        camera: crate::lightfield::Camera,
        time: f32,
    ) -> Result<(Frame, FrameStats)> {
        self.render_view_with(camera, time, &ViewSettings::default())
    }

    /// The frame size (before N×N sampling) and N this scene renders at.
    pub fn size(&self) -> (u32, u32, u32) {
        (self.width, self.height, self.spp)
    }

    /// [`Prepared::render_view`] with the scene's look changed by `view` (the viewer's
    /// toggles); `ViewSettings::default()` changes nothing.
    pub fn render_view_with(
        &self,
        mut camera: crate::lightfield::Camera,
        time: f32,
        view: &ViewSettings,
    ) -> Result<(Frame, FrameStats)> {
        let s = self.scene;
        // N×N samples per pixel: the frame at N× its size, filtered down at the end.
        let spp = view.spp.unwrap_or(self.spp);
        let (width, height) = view.size.unwrap_or((self.width, self.height));
        crate::texture::render::check_spp(spp, width, height)?;
        camera.width = width * spp;
        camera.height = height * spp;
        let mode = view.mode.unwrap_or(s.output.mode);
        let lod = view.lod.unwrap_or(self.lod);
        let wind = Scaled {
            field: &s.warps.field,
            amplitude: view.wind_amplitude,
            speed: view.wind_speed,
        };
        let swirl = Scaled {
            field: &s.warps.vortex,
            amplitude: view.wind_amplitude,
            speed: view.wind_speed,
        };
        let lights: Vec<crate::trace::Light> = s
            .lights_at(time)
            .into_iter()
            .map(|l| view.turn_light(l))
            .collect();
        let down = |f: Frame| if spp == 1 { Ok(f) } else { f.downsample(spp) };
        let mut layers = Vec::new();
        let mut total = FrameStats::default();
        let single = s.objects.len() == 1;
        // Reused when every object's was (and there is one).
        total.trace_reused = !s.objects.is_empty();
        total.transform_reused = total.trace_reused;
        total.fast = total.trace_reused;
        let bg = s.background.extend(1.0);
        for (k, o) in s.objects.iter().enumerate() {
            let slab = &self.fields[&o.texture].slabs[0];
            let graft = match (&o.silhouette, &self.shells[k]) {
                (Some(g), Some(shell)) if view.silhouettes => Some(Graft {
                    shell,
                    front: &self.fields[&g.edge].slabs[0],
                    back: g.edge_back.as_ref().map(|b| &self.fields[b].slabs[0]),
                    relit: self.relit(&g.edge),
                    mu: g.mu,
                    mv: g.mv,
                }),
                _ => None,
            };
            let r = TextureRender {
                slab,
                texture: LightTexture::new(slab, o.tiles)?,
                surface: &self.surfaces[k],
                filter: view.filter.unwrap_or(o.filter),
                base: o.base,
                relit: self.relit(&o.texture),
                lights: lights.clone(),
                ambient: s.ambient,
                shadows: s.shadows,
                // One object composites over the background itself (the same formula as
                // the layering below); several are layered by distance.
                background: if single { bg } else { Vec4::ZERO },
                field: (!s.warps.field.0.is_empty() && wind.amplitude != 0.0)
                    .then_some(&wind as &dyn crate::animate::DisplacementField),
                vortex: (!s.warps.vortex.vortices.is_empty() && swirl.amplitude != 0.0)
                    .then_some(&swirl as &dyn crate::animate::vortex::ViewRotation),
                time,
                graft,
                seam_width: o.seam_width,
                untextured: mode == Mode::Untextured,
                // The seam measure (`--stats`' seam_ratio) is one pass over the layer.
                measure_seams: view.measure_seams,
                show_classes: mode == Mode::Classes,
                placement: o.placement,
                bvh_only: false,
                exact_silhouettes: false,
                refine_px: crate::texture::render::REFINE_PX,
                lod,
                reuse: Some(&self.reuse[k]),
            };
            // The real-time path where it renders the object, else the exact one.
            let fast = match view.fast {
                true => r.render_fast(&camera, !single)?,
                false => None,
            };
            let (frame, depth, st) = match fast {
                Some(x) => x,
                None => r.render_layer(&camera, !single)?,
            };
            total.trace_ms += st.trace_ms;
            total.transform_ms += st.transform_ms;
            total.lookup_ms += st.lookup_ms;
            total.regular += st.regular;
            total.silhouette += st.silhouette;
            total.background += st.background;
            total.fringe += st.fringe;
            total.trace_reused &= st.trace_reused;
            total.transform_reused &= st.transform_reused;
            total.fast &= st.fast;
            // Several objects: the most visible seams of any of them.
            total.seam_ratio = match (total.seam_ratio, st.seam_ratio) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            };
            if single {
                total.total_ms = total.trace_ms + total.transform_ms + total.lookup_ms;
                return Ok((down(frame)?, finish(total, width, height)));
            }
            layers.push((frame, depth));
        }
        let t = Instant::now();
        let out = Frame::from_fn(camera.width, camera.height, |i| {
            // Front to back over the layers met at this pixel, then the background.
            let mut order: Vec<(f32, Vec4)> = layers
                .iter()
                .filter(|(_, d)| d[i].is_finite())
                .map(|(f, d)| (d[i], f.pixels()[i]))
                .collect();
            order.sort_by(|a, b| a.0.total_cmp(&b.0));
            let c = order
                .iter()
                .fold(Vec4::ZERO, |c, (_, l)| c + *l * (1.0 - c.w));
            c + bg * (1.0 - c.w)
        })?;
        let out = down(out)?;
        total.lookup_ms += t.elapsed().as_secs_f64() * 1e3;
        total.total_ms = total.trace_ms + total.transform_ms + total.lookup_ms;
        Ok((out, finish(total, width, height)))
    }

    /// The files frame `f` is written to.
    pub fn frame_files(&self, f: u32) -> Vec<PathBuf> {
        frame_files(self.scene, &self.folder, f)
    }
}

/// The size frames are rendered at: the scene's, or a quarter of it for `--preview`.
pub fn frame_size(scene: &Scene, opts: &RenderOptions) -> (u32, u32) {
    let (w, h) = (scene.output.width, scene.output.height);
    if opts.preview {
        ((w / 4).max(16), (h / 4).max(16))
    } else {
        (w, h)
    }
}

/// The per-frame files (PNG, EXR) of frame `f` of a scene in `folder`.
fn frame_files(scene: &Scene, folder: &Path, f: u32) -> Vec<PathBuf> {
    scene
        .output
        .formats
        .iter()
        .filter(|x| x.per_frame())
        .map(|x| {
            folder.join(format!(
                "frame_{f:04}.{}",
                if *x == Format::Exr { "exr" } else { "png" }
            ))
        })
        .collect()
}

/// Writes a frame to each of `files` (by extension: EXR, else PNG), atomically.
fn write_frame(files: &[PathBuf], frame: &Frame) -> Result<()> {
    for p in files {
        if p.extension().is_some_and(|e| e == "exr") {
            crate::output::save_exr(p, frame)?;
        } else {
            crate::output::save_png(p, frame)?;
        }
    }
    Ok(())
}

fn finish(mut st: FrameStats, width: u32, height: u32) -> FrameStats {
    st.width = width;
    st.height = height;
    st.threads = rayon::current_num_threads();
    st
}

/// The frames of `range` that shard (I, N) renders: I−1, I−1+N, … (1-based I).
pub fn shard_frames(
    range: crate::frames::FrameRange,
    shard: Option<(u32, u32)>,
) -> Result<Vec<u32>> {
    let (i, n) = shard.unwrap_or((1, 1));
    if n == 0 || i == 0 || i > n {
        return Err(Error::param(
            "shard",
            format!("{i}/{n}: need 1 ≤ I ≤ N (e.g. --shard 2/8, or $SLURM_ARRAY_TASK_ID/8)"),
        ));
    }
    Ok(range
        .iter()
        .enumerate()
        .filter(|(k, _)| *k as u32 % n == i - 1)
        .map(|(_, f)| f)
        .collect())
}

/// Renders the scene: returns the files written.
pub fn run(
    scene: &Scene,
    opts: &RenderOptions,
    report: &mut dyn FnMut(Event),
) -> Result<Vec<PathBuf>> {
    if let Some(r) = opts.reference {
        return run_reference(scene, opts, r, report);
    }
    let range = opts.frames.unwrap_or(scene.output.frames);
    let frames = shard_frames(range, opts.shard)?;
    let prep = prepare(scene, opts, report)?;
    let done = |f: u32| prep.frame_files(f).iter().all(|p| p.is_file());
    let todo = plan(&frames, opts.resume, done, report);
    let mut written = Vec::new();
    for &f in &todo {
        let (frame, stats) = prep.render_frame(f)?;
        let files = prep.frame_files(f);
        write_frame(&files, &frame)?;
        report(Event::Frame {
            frame: f,
            stats: &stats,
            files: &files,
        });
        written.extend(files);
    }
    written.extend(sequences(
        scene,
        opts,
        &prep.folder,
        (prep.width, prep.height),
        range,
        report,
    )?);
    Ok(written)
}

/// The frames still to render (all of them unless `resume`, then those not `done`),
/// reported as the plan.
fn plan(
    frames: &[u32],
    resume: bool,
    done: impl Fn(u32) -> bool,
    report: &mut dyn FnMut(Event),
) -> Vec<u32> {
    let todo: Vec<u32> = frames
        .iter()
        .copied()
        .filter(|&f| !(resume && done(f)))
        .collect();
    report(Event::Plan {
        frames: todo.len(),
        skipped: frames.len() - todo.len(),
    });
    todo
}

/// The sequence outputs of a run: they need every frame of the range, so only an
/// unsharded run makes them (after a farm render, `--assemble` does).
fn sequences(
    scene: &Scene,
    opts: &RenderOptions,
    folder: &Path,
    size: (u32, u32),
    range: crate::frames::FrameRange,
    report: &mut dyn FnMut(Event),
) -> Result<Vec<PathBuf>> {
    if opts.shard.is_some_and(|(_, n)| n > 1) {
        return Ok(Vec::new());
    }
    assemble(scene, folder, size, range, report)
}

/// The reference's coverage mask of frame file `frame` (`frame_0000.png` →
/// `frame_0000.mask.png`): 8-bit grey, 255 where the object covers the whole pixel.
pub fn mask_path(frame: &Path) -> PathBuf {
    let stem = frame
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("frame")
        .to_string();
    frame.with_file_name(format!("{stem}.mask.png"))
}

/// A scene's objects ready to be grown for reference frames.
pub struct ReferencePrepared<'s> {
    pub scene: &'s Scene,
    surfaces: Vec<Surface>,
    prims: Vec<crate::author::patch::PatchPrimitives>,
    requests: Vec<crate::author::request::AuthorRequest>,
    pub folder: PathBuf,
    pub width: u32,
    pub height: u32,
    pub options: crate::reference::ReferenceOptions,
}

/// Checks that every object can be grown (its light texture comes from a procedural patch;
/// no vortex, which has no geometric equivalent) and builds its surface.
pub fn prepare_reference<'s>(
    scene: &'s Scene,
    opts: &RenderOptions,
    options: crate::reference::ReferenceOptions,
) -> Result<ReferencePrepared<'s>> {
    options.check()?;
    if !scene.warps.vortex.vortices.is_empty() {
        return Err(Error::format(
            &scene.path,
            "vortex",
            "--reference cannot render a vortex: it rotates view vectors (thesis 6.2) and has no geometric equivalent to grow",
        ));
    }
    if scene.lights.len() != 1 || scene.lights[0].point {
        return Err(Error::format(
            &scene.path,
            "light",
            format!(
                "--reference lights the grown fur with one distant light; the scene has {} light(s){}",
                scene.lights.len(),
                if scene.lights[0].point { ", a point light among them" } else { "" }
            ),
        ));
    }
    let (mut surfaces, mut prims, mut requests) = (Vec::new(), Vec::new(), Vec::new());
    for (k, o) in scene.objects.iter().enumerate() {
        let req = match &scene.fields[&o.texture] {
            FieldSource::Author(r) => r.clone(),
            FieldSource::File(p) => {
                return Err(Error::format(
                    &scene.path,
                    format!("object {} (surface '{}')", k + 1, o.surface),
                    format!(
                        "its light texture '{}' is read from {}: --reference grows the primitives of a procedural patch (fur, wicker, grass) and a file has none",
                        o.texture,
                        p.display()
                    ),
                ))
            }
        };
        prims.push(crate::author::patch::one_period(&req.patch, &req.lighting));
        surfaces.push(Surface::named_for(&o.surface, o.tiles)?);
        requests.push(req);
    }
    let folder = opts.output.clone().unwrap_or(scene.output.folder.clone());
    crate::output::create_dir(&folder)?;
    let (width, height) = frame_size(scene, opts);
    Ok(ReferencePrepared {
        scene,
        surfaces,
        prims,
        requests,
        folder,
        width,
        height,
        options,
    })
}

impl ReferencePrepared<'_> {
    /// Every object grown at frame `f`'s time (the warp's shear is the only thing that
    /// changes with time), under one BVH.
    pub fn reference_at(&self, f: u32) -> Result<crate::reference::Reference<'_>> {
        use crate::reference::{Binding, ObjectInput, Reference};
        let s = self.scene;
        let time = f as f32 / s.output.fps;
        let field = self
            .animated()
            .then_some(&s.warps.field as &dyn crate::animate::DisplacementField);
        let mut inputs = Vec::new();
        for (k, o) in s.objects.iter().enumerate() {
            let req = &self.requests[k];
            let geometry = crate::author::capture::texture_geometry(
                req.height,
                crate::author::request::ST_SPREAD,
            );
            let c = req.crop;
            inputs.push(ObjectInput {
                binding: Binding {
                    surface: &self.surfaces[k],
                    placement: o.placement,
                    tiles: o.tiles,
                    uv_origin: glam::Vec2::splat(c),
                    uv_size: glam::Vec2::splat(1.0 - 2.0 * c),
                    st_height: req.height,
                    st_size: glam::Vec2::new(geometry.st.edge_a.x, geometry.st.edge_b.y),
                    // σ is the scale map only where silhouettes are grafted, as in the
                    // light texture renderer.
                    scale: o
                        .silhouette
                        .as_ref()
                        .map_or(crate::surface::ScaleMap::Constant, |g| g.scale),
                    field,
                    time,
                    tangent_light: req.lighting.to_light,
                },
                prims: &self.prims[k],
                lighting: req.lighting,
                base: o.base,
            });
        }
        let key = s.lights[0].light_at(time).towards(glam::Vec3::ZERO).0;
        Reference::build(inputs, key, s.background, self.options.light)
    }

    /// Whether the grown scene changes from frame to frame (a warp shears it, or the light
    /// moves).
    pub fn animated(&self) -> bool {
        !self.scene.warps.field.0.is_empty()
            || self
                .scene
                .lights
                .iter()
                .any(|l| l.orbit.is_some() || l.at.keys().len() > 1)
    }

    /// Traces frame `f` of a grown scene: the frame and its coverage.
    pub fn trace_frame(
        &self,
        r: &mut crate::reference::Reference<'_>,
        f: u32,
        rows: Option<&(dyn Fn(usize) + Sync)>,
    ) -> Result<(Frame, Vec<f32>)> {
        let mut camera = self.scene.camera_at(f as f32 / self.scene.output.fps);
        camera.width = self.width;
        camera.height = self.height;
        r.render(&camera, self.options.spp, rows)
    }

    /// Grows every object at frame `f`'s time and traces the frame: the frame, its
    /// coverage and what it took.
    pub fn render_frame(
        &self,
        f: u32,
        rows: Option<&(dyn Fn(usize) + Sync)>,
    ) -> Result<(Frame, Vec<f32>, crate::reference::ReferenceStats)> {
        let mut r = self.reference_at(f)?;
        let (frame, coverage) = self.trace_frame(&mut r, f, rows)?;
        Ok((frame, coverage, r.stats))
    }
}

/// `run` for reference frames: the same files (and sequences) as the light texture
/// render, plus each frame's coverage mask.
fn run_reference(
    scene: &Scene,
    opts: &RenderOptions,
    options: crate::reference::ReferenceOptions,
    report: &mut dyn FnMut(Event),
) -> Result<Vec<PathBuf>> {
    let range = opts.frames.unwrap_or(scene.output.frames);
    let frames = shard_frames(range, opts.shard)?;
    let prep = prepare_reference(scene, opts, options)?;
    let files_of = |f: u32| frame_files(scene, &prep.folder, f);
    let mask_of = |f: u32| mask_path(&prep.folder.join(format!("frame_{f:04}.png")));
    let done = |f: u32| files_of(f).iter().all(|p| p.is_file()) && mask_of(f).is_file();
    let todo = plan(&frames, opts.resume, done, report);
    let mut written = Vec::new();
    // Without a warp the grown scene is the same every frame: grow it once.
    let mut grown: Option<crate::reference::Reference> = None;
    for &f in &todo {
        let mut r = match grown.take() {
            Some(mut r) => {
                r.stats.build_ms = 0.0;
                r
            }
            None => prep.reference_at(f)?,
        };
        // Rows finish on worker threads; the report runs on this one, so the count is
        // passed through an atomic and reported while waiting for the frame.
        let rows_done = std::sync::atomic::AtomicUsize::new(0);
        let height = prep.height as usize;
        let (tx, rx) = std::sync::mpsc::channel();
        let traced = std::thread::scope(|sc| {
            let (r, rows_done, prep) = (&mut r, &rows_done, &prep);
            sc.spawn(move || {
                let out = prep.trace_frame(
                    r,
                    f,
                    Some(&|d| {
                        rows_done.fetch_max(d, std::sync::atomic::Ordering::Relaxed);
                    }),
                );
                // The receiver waits below for as long as this thread runs.
                let _ = tx.send(out);
            });
            let mut last = 0;
            loop {
                match rx.recv_timeout(std::time::Duration::from_millis(200)) {
                    Ok(out) => return out,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        let d = rows_done.load(std::sync::atomic::Ordering::Relaxed);
                        if d != last {
                            last = d;
                            report(Event::Rows {
                                frame: f,
                                done: d,
                                rows: height,
                            });
                        }
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(Error::param("reference", "a render thread panicked"))
                    }
                }
            }
        });
        let (frame, coverage) = traced?;
        let rs = r.stats;
        if !prep.animated() {
            grown = Some(r);
        }
        let mut files = files_of(f);
        write_frame(&files, &frame)?;
        let mask = mask_of(f);
        crate::output::save_mask_png(&mask, prep.width, prep.height, &coverage)?;
        files.push(mask);
        report(Event::ReferenceFrame {
            frame: f,
            stats: &rs,
            files: &files,
        });
        written.extend(files);
    }
    written.extend(sequences(
        scene,
        opts,
        &prep.folder,
        (prep.width, prep.height),
        range,
        report,
    )?);
    Ok(written)
}

/// Writes the GIF, APNG and MP4 of `range` from the PNG frames on disk (or rendered
/// frames re-read), naming them after the scene.
pub fn assemble(
    s: &Scene,
    folder: &Path,
    (width, height): (u32, u32),
    range: crate::frames::FrameRange,
    report: &mut dyn FnMut(Event),
) -> Result<Vec<PathBuf>> {
    let wants: Vec<Format> = s
        .output
        .formats
        .iter()
        .copied()
        .filter(|f| !f.per_frame())
        .collect();
    if wants.is_empty() {
        return Ok(Vec::new());
    }
    if !s.output.formats.contains(&Format::Png) {
        return Err(Error::param(
            "formats",
            "GIF, APNG and MP4 are assembled from the PNG frames: add \"png\"",
        ));
    }
    let stem = s
        .path
        .file_stem()
        .and_then(|x| x.to_str())
        .unwrap_or("scene")
        .to_string();
    let mut seq = Vec::new();
    for f in range.iter() {
        let p = folder.join(format!("frame_{f:04}.png"));
        let img = image::open(&p)
            .map_err(|e| {
                Error::format(
                    &p,
                    "frame",
                    format!("cannot read the frame for the sequence: {e}"),
                )
            })?
            .to_rgba8();
        if img.dimensions() != (width, height) {
            return Err(Error::format(
                &p,
                "size",
                "frame size differs from the scene's",
            ));
        }
        seq.push(img.into_raw());
    }
    let mut out = Vec::new();
    for f in wants {
        let p = folder.join(format!(
            "{stem}.{}",
            match f {
                Format::Gif => "gif",
                Format::Apng => "apng.png",
                _ => "mp4",
            }
        ));
        match f {
            Format::Gif => {
                if let Some(note) = crate::output::gif_rate_note(s.output.fps) {
                    report(Event::Warning(&note));
                }
                crate::output::save_gif(&p, width, height, &seq, s.output.fps)?
            }
            Format::Apng => crate::output::save_apng(&p, width, height, &seq, s.output.fps)?,
            _ => {
                if let Err(e) = crate::output::save_mp4(
                    &p,
                    &folder.join("frame_%04d.png"),
                    i64::from(range.start),
                    s.output.fps,
                ) {
                    // No ffmpeg is not a failed render: the frames are there.
                    if crate::output::ffmpeg_missing(&e) {
                        report(Event::Warning(&format!("skipped {}: {e}", p.display())));
                        continue;
                    }
                    return Err(e);
                }
            }
        }
        report(Event::Wrote(&p));
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::FrameRange;

    #[test]
    fn shards_partition_the_range() {
        let r = FrameRange { start: 3, end: 13 };
        let mut all: Vec<u32> = (1..=3)
            .flat_map(|i| shard_frames(r, Some((i, 3))).unwrap())
            .collect();
        all.sort();
        assert_eq!(all, (3..13).collect::<Vec<_>>());
        assert_eq!(shard_frames(r, Some((2, 3))).unwrap(), vec![4, 7, 10]);
        for bad in [(0, 3), (4, 3), (1, 0)] {
            assert!(shard_frames(r, Some(bad)).is_err());
        }
    }
}
