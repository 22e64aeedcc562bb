//! One function per `lumitex` subcommand: the CLI parses flags and calls exactly one of
//! these, so everything a command does is available (and tested) as library code.

use std::path::{Path, PathBuf};

use glam::{Vec3, Vec4};

use crate::error::{Error, Result};
use crate::lightfield::{self, grid, info, Camera, Filter};
use crate::output::{save_png, save_png_rgba8};

/// `lumitex info FILE`.
pub fn info(path: &Path) -> Result<info::FileInfo> {
    info::file_info(path)
}

/// What `lumitex view` renders.
#[derive(Clone, Debug)]
pub struct ViewRequest {
    pub input: PathBuf,
    pub camera: Camera,
    pub filter: Filter,
    /// Opaque background colour (sRGB 0..1), or transparent when `None`.
    pub background: Option<Vec3>,
    /// Direction towards the light in the field's own frame, for relightable fields
    /// (default: the authoring light, [`crate::author::patch::Lighting`]).
    pub light: Option<Vec3>,
    pub output: PathBuf,
}

/// `lumitex view FILE ... -o OUT.png`. A relightable field is viewed under `light`: its
/// captures blended as a light texture's are ([`crate::relight`]).
pub fn view(req: &ViewRequest) -> Result<()> {
    crate::output::check_extension(&req.output, &["png"])?;
    req.camera.rays()?;
    let lf = lightfield::load(&req.input)?;
    let set = crate::relight::light_set(&lf)
        .map_err(|e| Error::format(&req.input, "relight", e.to_string()))?;
    if let Some(l) = req.light {
        if !(l.is_finite() && l.length() > 0.0) {
            return Err(Error::param(
                "light",
                format!("{l} must be a non-zero direction"),
            ));
        }
        if set.is_none() {
            return Err(Error::format(
                &req.input,
                "light",
                "--light needs a relightable field (lumitex author --lights K); this one was lit once",
            ));
        }
    }
    // One frame: the linear copy would cost more than it saves (Viewer::exact).
    let viewer = lightfield::Viewer::exact(&lf);
    let frame = field_view(&viewer, set.as_ref(), &req.camera, req.filter, req.light)?;
    let frame = match check_background(req.background)? {
        Some(c) => frame.over(c),
        None => frame,
    };
    save_png(&req.output, &frame)
}

/// A new view of a light field (transparent where no slab is met): slab 0 for a field lit
/// once, the captures blended for `light` (default: the authoring light) for a
/// relightable one, whose every slab has slab 0's geometry. What `lumitex view` and the
/// viewer's bare light fields draw.
pub fn field_view(
    viewer: &lightfield::Viewer,
    set: Option<&crate::relight::LightSet>,
    camera: &Camera,
    filter: Filter,
    light: Option<Vec3>,
) -> Result<crate::frame::Frame> {
    let Some(set) = set else {
        return viewer.render(camera, filter, Vec4::ZERO);
    };
    let lf = viewer.field();
    let light = light.unwrap_or(crate::author::patch::Lighting::default().to_light);
    let mut mix = crate::relight::Mix::default();
    mix.add(&set.weights(light), Vec3::ONE);
    let rays = camera.rays()?;
    crate::lightfield::view::render_rays(&rays, |ray| {
        viewer.locate(ray).map_or(Vec4::ZERO, |x| {
            let at = |k: usize| lf.slabs[k].sample(x.u, x.v, x.s, x.t, filter);
            mix.combine(|i| at(1 + i), || at(0))
        })
    })
}

/// `lumitex import DIR -o OUT`.
pub fn import(
    dir: &Path,
    format: Option<grid::GridFormat>,
    geometry: grid::GridGeometry,
    output: &Path,
) -> Result<lightfield::LightField> {
    lightfield::FileKind::of(output)?;
    let lf = grid::import_grid(dir, format, geometry)?;
    lightfield::save(output, &lf)?;
    Ok(lf)
}

/// `lumitex export FILE DIR`.
pub fn export(input: &Path, dir: &Path) -> Result<Vec<PathBuf>> {
    let lf = lightfield::load(input)?;
    grid::export_grid(&lf, dir)
}

/// What `lumitex synthesize` made.
pub enum Synthesized {
    Image(crate::synth::Image),
    Field(lightfield::LightField, crate::synth::Memory),
}

/// `lumitex synthesize IN -o OUT`: an image (`.png`, by `--size`) or a light texture (by
/// `--tiles`), by `method` at `threshold` (the method's default when `None`).
pub fn synthesize(
    input: &Path,
    size: Option<(u32, u32)>,
    tiles: Option<(u32, u32)>,
    method: crate::synth::Method,
    threshold: Option<f32>,
    seed: u64,
    output: &Path,
) -> Result<Synthesized> {
    let threshold = threshold.unwrap_or(method.default_threshold());
    let image = input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !image {
        let tiles = tiles.ok_or_else(|| {
            Error::param(
                "tiles",
                "a light field synthesis needs --tiles AxB (--size is for images)",
            )
        })?;
        let req = crate::synth::LightSynthesis {
            tiles: [tiles.0, tiles.1],
            threshold,
            seed,
            method,
        };
        let (lf, memory) = synthesize_field(input, &req, output)?;
        return Ok(Synthesized::Field(lf, memory));
    }
    if method != crate::synth::Method::DeBonet {
        return Err(Error::param(
            "method",
            "images are synthesised by De Bonet's method only (quilt is for light fields)",
        ));
    }
    let size = size.ok_or_else(|| {
        Error::param(
            "size",
            "an image synthesis needs --size WxH (--tiles is for light fields)",
        )
    })?;
    let req = crate::synth::Synthesis {
        width: size.0 as usize,
        height: size.1 as usize,
        threshold,
        seed,
    };
    Ok(Synthesized::Image(synthesize_image(input, &req, output)?))
}

/// `lumitex synthesize IN.png --size WxH -o OUT.png`: a new tileable texture from an
/// image ([`crate::synth`]), on its stored (sRGB) values; alpha is dropped.
pub fn synthesize_image(
    input: &Path,
    req: &crate::synth::Synthesis,
    output: &Path,
) -> Result<crate::synth::Image> {
    crate::output::check_extension(output, &["png"])?;
    let rgb = crate::compare::Rgb8::open(input)?;
    let img = crate::synth::Image {
        width: rgb.width as usize,
        height: rgb.height as usize,
        pixels: rgb
            .data
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) / 255.0)
            .collect(),
    };
    let out = crate::synth::synthesize(&img, req).map_err(|e| match e {
        Error::Param { field, message } if field == "input" => {
            Error::format(input, "image", message)
        }
        e => e,
    })?;
    let rgba: Vec<u8> = out
        .pixels
        .iter()
        .flat_map(|p| {
            let c = (*p * 255.0).round();
            [c.x as u8, c.y as u8, c.z as u8, 255]
        })
        .collect();
    crate::output::save_png_rgba8(output, out.width as u32, out.height as u32, &rgba)?;
    Ok(out)
}

/// `lumitex synthesize IN.lfz --tiles AxB -o OUT.lfz`: a new periodic light texture A×B
/// times the input's UV extent ([`crate::synth::light`]); returns it and the memory held.
pub fn synthesize_field(
    input: &Path,
    req: &crate::synth::LightSynthesis,
    output: &Path,
) -> Result<(lightfield::LightField, crate::synth::Memory)> {
    crate::output::check_extension(output, &["lfz", "lif"])?;
    let lf = lightfield::load(input)?;
    let (out, memory) = crate::synth::synthesize_field(&lf, req).map_err(|e| match e {
        Error::Param { field, message } if field == "input" => {
            Error::format(input, "light field", message)
        }
        e => e,
    })?;
    lightfield::save(output, &out)?;
    Ok((out, memory))
}

/// `lumitex sheet FILE -o OUT.png`.
pub fn sheet(input: &Path, slab: usize, max_side: u32, output: &Path) -> Result<(u32, u32)> {
    crate::output::check_extension(output, &["png"])?;
    let lf = lightfield::load(input)?;
    let s = lf.slabs.get(slab).ok_or_else(|| {
        Error::param(
            "slab",
            format!(
                "{slab} is past the {} slab(s) of {}",
                lf.slabs.len(),
                input.display()
            ),
        )
    })?;
    let (w, h, px) = grid::contact_sheet(s, max_side)?;
    save_png_rgba8(output, w, h, &px)?;
    Ok((w, h))
}

/// `lumitex convert IN OUT` (format by extension, or a folder for an image grid).
pub fn convert(input: &Path, output: &Path) -> Result<()> {
    convert_with(input, output, None)
}

/// [`convert`]; with `vq`, the field vector-quantised (slabs already VQ kept) and written
/// as a VQ `.lif` (gzipped, as lightpack stored them) or a VQ `.lfz`.
pub fn convert_with(
    input: &Path,
    output: &Path,
    vq: Option<&lightfield::vq::VqParams>,
) -> Result<()> {
    let lf = lightfield::load(input)?;
    if output.extension().is_none() {
        if vq.is_some() {
            return Err(Error::param(
                "vq",
                "an image grid is a folder of PNGs: --vq writes .lif or .lfz",
            ));
        }
        grid::export_grid(&lf, output)?;
        return Ok(());
    }
    let Some(p) = vq else {
        return lightfield::save(output, &lf);
    };
    let kind = lightfield::FileKind::of(output)?;
    // Lightpack's VQ has no camera shifts: aligned slabs are decoded and quantised again.
    let lf = match kind {
        lightfield::FileKind::Lif => lightfield::vq::decompress_aligned(&lf)?,
        lightfield::FileKind::Lfz => lf,
    };
    let (q, _) = lightfield::vq::compress(&lf, p)?;
    match kind {
        lightfield::FileKind::Lif => lightfield::lif::save_lif_vq(output, &q),
        lightfield::FileKind::Lfz => lightfield::save(output, &q),
    }
}

/// How `lumitex compress` stores a light field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CompressCodec {
    /// Vector quantisation ([`lightfield::vq`]): lossy, rendered without inflating.
    Vq,
    /// Aligned vector quantisation ([`lightfield::align`]): each camera shifted onto its
    /// block's first camera, then VQ; better on fur at the same ratio.
    Avq,
    /// Lossless zstd per ST image.
    Zstd,
    /// Uncompressed RGBA8.
    Raw,
}

impl std::str::FromStr for CompressCodec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "vq" => Ok(CompressCodec::Vq),
            "avq" => Ok(CompressCodec::Avq),
            "zstd" => Ok(CompressCodec::Zstd),
            "raw" => Ok(CompressCodec::Raw),
            _ => Err(Error::param(
                "codec",
                format!("'{s}' is not vq, avq, zstd or raw"),
            )),
        }
    }
}

/// What `lumitex compress` does.
#[derive(Clone, Debug)]
pub struct CompressRequest {
    pub input: PathBuf,
    /// An `.lfz` file.
    pub output: PathBuf,
    pub codec: CompressCodec,
    /// VQ parameters for `vq` and `avq` (the codec sets `align`).
    pub vq: lightfield::vq::VqParams,
    /// zstd level of the chunks (1..=22).
    pub level: i32,
}

/// What `lumitex compress` measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompressReport {
    /// Raw RGBA8 bytes of every slab.
    pub raw_bytes: u64,
    /// Bytes of the written file.
    pub file_bytes: u64,
    /// `raw_bytes / file_bytes`.
    pub ratio: f64,
    /// PSNR (dB) of the written field against the input over every sample; `inf` when
    /// exact.
    pub psnr: f32,
    /// Seconds spent compressing (quantising, coding and writing; not reading the input).
    pub seconds: f64,
}

/// Compresses a light field into an `.lfz` with the chosen codec. A VQ input written as
/// zstd or raw is decoded (its PSNR against the input is then exact).
pub fn compress(req: &CompressRequest) -> Result<CompressReport> {
    if lightfield::FileKind::of(&req.output)? != lightfield::FileKind::Lfz {
        return Err(Error::param(
            "output",
            format!(
                "{}: compress writes .lfz (a VQ .lif: lumitex convert --vq)",
                req.output.display()
            ),
        ));
    }
    req.vq.check()?;
    let lf = lightfield::load(&req.input)?;
    let t0 = std::time::Instant::now();
    let (out, psnr) = match req.codec {
        CompressCodec::Vq | CompressCodec::Avq => {
            // The codec says whether to align (`req.vq.align` is not consulted).
            let p = lightfield::vq::VqParams {
                align: req.codec == CompressCodec::Avq,
                ..req.vq
            };
            let (out, report) = lightfield::vq::compress(&lf, &p)?;
            (out, report.psnr)
        }
        CompressCodec::Zstd | CompressCodec::Raw => {
            (lightfield::vq::decompress(&lf)?, f32::INFINITY)
        }
    };
    let opts = lightfield::WriteOptions {
        codec: if req.codec == CompressCodec::Raw {
            lightfield::Codec::Raw
        } else {
            lightfield::Codec::Zstd
        },
        level: req.level,
        ..Default::default()
    };
    lightfield::save_lfz(&req.output, &out, &opts)?;
    let seconds = t0.elapsed().as_secs_f64();
    let file_bytes = crate::input::regular_file(&req.output)?.len();
    let raw_bytes = lf.raw_bytes();
    Ok(CompressReport {
        raw_bytes,
        file_bytes,
        ratio: raw_bytes as f64 / file_bytes.max(1) as f64,
        psnr,
        seconds,
    })
}

/// What `lumitex animate` renders.
#[derive(Debug)]
pub struct AnimateRequest {
    pub input: PathBuf,
    pub warps: crate::animate::config::Warps,
    pub camera: Camera,
    pub filter: Filter,
    pub background: Option<Vec3>,
    pub frames: crate::frames::FrameRange,
    pub fps: f32,
    pub output_dir: PathBuf,
    pub gif: Option<PathBuf>,
    pub apng: Option<PathBuf>,
    /// Evaluate the field per pixel rather than through the per-frame grid.
    pub exact: bool,
}

fn check_background(c: Option<Vec3>) -> Result<Option<Vec3>> {
    check_colour("background", c)
}

/// An sRGB colour flag (`field` names it in the error) checked and made linear.
fn check_colour(field: &str, c: Option<Vec3>) -> Result<Option<Vec3>> {
    match c {
        Some(c) if !c.is_finite() || c.min_element() < 0.0 || c.max_element() > 1.0 => {
            Err(Error::param(field, format!("{c} must be in [0, 1]")))
        }
        Some(c) => Ok(Some(c.map(crate::color::srgb_to_linear))),
        None => Ok(None),
    }
}

/// `lumitex animate FILE ...`: a numbered PNG per frame (`frame_NNNN.png`, time =
/// frame / fps seconds), and optionally an animated GIF and APNG of the sequence.
pub fn animate(req: &AnimateRequest) -> Result<Vec<PathBuf>> {
    req.camera.rays()?;
    if let Some(g) = &req.gif {
        crate::output::check_extension(g, &["gif"])?;
    }
    if let Some(a) = &req.apng {
        crate::output::check_extension(a, &["png", "apng"])?;
    }
    if !(req.fps.is_finite() && req.fps > 0.0 && req.fps <= 1000.0) {
        return Err(Error::param(
            "fps",
            format!("{} is outside (0, 1000]", req.fps),
        ));
    }
    let background = check_background(req.background)?;
    let lf = lightfield::load(&req.input)?;
    crate::output::create_dir(&req.output_dir)?;
    let viewer = lightfield::Viewer::new(&lf);
    let motion = crate::animate::Motion {
        field: (!req.warps.field.0.is_empty())
            .then_some(&req.warps.field as &dyn crate::animate::DisplacementField),
        vortex: (!req.warps.vortex.vortices.is_empty())
            .then_some(&req.warps.vortex as &dyn crate::animate::ViewRotation),
        exact: req.exact,
    };
    let mut written = Vec::new();
    let mut seq = Vec::new();
    for f in req.frames.iter() {
        let frame = crate::animate::render_dynamic(
            &viewer,
            &req.camera,
            req.filter,
            Vec4::ZERO,
            &motion,
            f as f32 / req.fps,
        )?;
        let frame = match background {
            Some(c) => frame.over(c),
            None => frame,
        };
        let p = req.output_dir.join(format!("frame_{f:04}.png"));
        save_png(&p, &frame)?;
        written.push(p);
        if req.gif.is_some() || req.apng.is_some() {
            seq.push(frame.to_rgba8());
        }
    }
    let (w, h) = (req.camera.width, req.camera.height);
    if let Some(g) = &req.gif {
        if let Some(note) = crate::output::gif_rate_note(req.fps) {
            eprintln!("lumitex: note: {note}");
        }
        crate::output::save_gif(g, w, h, &seq, req.fps)?;
        written.push(g.clone());
    }
    if let Some(a) = &req.apng {
        crate::output::save_apng(a, w, h, &seq, req.fps)?;
        written.push(a.clone());
    }
    Ok(written)
}

/// What `lumitex warp-plot` draws.
#[derive(Debug)]
pub struct PlotRequest {
    pub warps: crate::animate::config::Warps,
    pub time: f32,
    pub width: u32,
    pub height: u32,
    pub component: crate::animate::plot::Component,
    pub style: crate::animate::plot::SliceStyle,
    /// Draw the displaced ST grid with this many lines per axis instead of a slice.
    pub grid: Option<u32>,
    pub output: PathBuf,
}

/// `lumitex warp-plot ...`: a time slice of the displacement (Fig 3.6) or the displaced
/// ST grid (Fig 3.9–3.11).
pub fn warp_plot(req: &PlotRequest) -> Result<()> {
    use crate::animate::plot;
    crate::output::check_extension(&req.output, &["png"])?;
    if !req.time.is_finite() {
        return Err(Error::param("time", "must be a finite number of seconds"));
    }
    if req.warps.field.0.is_empty() {
        return Err(Error::param("warp", "no displacement field to plot"));
    }
    let px = match req.grid {
        Some(lines) => plot::grid_lines(&req.warps.field, req.time, lines, req.width, req.height)?,
        None => plot::slice(
            &req.warps.field,
            req.component,
            req.style,
            req.time,
            req.width,
            req.height,
        )?,
    };
    save_png_rgba8(&req.output, req.width, req.height, &px)
}

/// Silhouette options of `lumitex texture` (thesis 4.4).
#[derive(Debug, Clone)]
pub struct SilhouetteRequest {
    /// Shell depth d (world units).
    pub shell: f32,
    pub scale: crate::surface::ScaleMap,
    /// Front-lit (and optionally back-lit) edge light fields.
    pub edge: PathBuf,
    pub edge_back: Option<PathBuf>,
    pub mu: crate::texture::MuMode,
    pub mv: crate::texture::MvMode,
}

/// What `lumitex texture` renders.
#[derive(Debug)]
pub struct TextureRequest {
    pub input: PathBuf,
    pub surface: String,
    pub tiles: glam::Vec2,
    pub warps: Option<crate::animate::config::Warps>,
    pub time: f32,
    pub camera: Camera,
    pub filter: Filter,
    /// Colour under the light texture (sRGB 0..1).
    pub base: Vec3,
    pub background: Option<Vec3>,
    /// Direction towards the light.
    pub light: Vec3,
    pub silhouette: Option<SilhouetteRequest>,
    pub seam_width: f32,
    pub untextured: bool,
    pub show_classes: bool,
    /// N for N×N camera samples per pixel (antialiasing).
    pub spp: u32,
    /// Mip-mapped look-ups.
    pub lod: crate::texture::Lod,
    pub output: PathBuf,
}

/// `lumitex texture FIELD --surface ...`: a light texture tiled over a surface (thesis
/// 4.1), displaced by a warp at `time`, with grafted silhouettes (4.4); returns the
/// frame's statistics (Table 5).
pub fn texture(req: &TextureRequest) -> Result<crate::texture::FrameStats> {
    use crate::texture::{Graft, LightTexture, Surface, TextureRender};
    crate::output::check_extension(&req.output, &["png"])?;
    req.camera.rays()?;
    if !req.time.is_finite() {
        return Err(Error::param("time", "must be finite"));
    }
    if !(req.seam_width.is_finite() && (0.0..=0.5).contains(&req.seam_width)) {
        return Err(Error::param(
            "seam-width",
            format!("{} is outside [0, 0.5]", req.seam_width),
        ));
    }
    if !(req.light.is_finite() && req.light.length() > 0.0) {
        return Err(Error::param("light", "must be a non-zero direction"));
    }
    crate::texture::render::check_spp(req.spp, req.camera.width, req.camera.height)?;
    let base = check_colour("base", Some(req.base))?.unwrap_or(Vec3::ONE);
    let background = check_background(req.background)?.map_or(Vec4::ZERO, |c| c.extend(1.0));
    let lf = lightfield::load(&req.input)?;
    let slab = &lf.slabs[0];
    let set = crate::relight::light_set(&lf)
        .map_err(|e| Error::format(&req.input, "relight", e.to_string()))?;
    crate::relight::prepare(&lf, set.is_some());
    let texture = LightTexture::new(slab, req.tiles)
        .map_err(|e| Error::format(&req.input, "slab 0", e.to_string()))?;
    let surface = Surface::named_for_texture(&req.surface, req.tiles, texture.cells())?;
    let mut edges = Vec::new();
    let shell = match &req.silhouette {
        Some(s) => {
            for path in std::iter::once(&s.edge).chain(s.edge_back.as_ref()) {
                let e = lightfield::load(path)?;
                crate::texture::EdgeTexture::new(&e.slabs[0])
                    .map_err(|err| Error::format(path, "slab 0", err.to_string()))?;
                let set = crate::relight::light_set(&e)
                    .map_err(|err| Error::format(path, "relight", err.to_string()))?;
                crate::relight::prepare(&e, set.is_some());
                edges.push((e, set));
            }
            Some(surface.shell(s.shell, s.scale)?)
        }
        None => None,
    };
    let graft = match (&req.silhouette, &shell) {
        (Some(s), Some(shell)) => Some(Graft {
            shell,
            front: &edges[0].0.slabs[0],
            back: edges.get(1).map(|e| &e.0.slabs[0]),
            relit: edges[0].1.as_ref().map(|set| crate::relight::Relit {
                set,
                ambient: &edges[0].0.slabs[0],
                lit: &edges[0].0.slabs[1..],
            }),
            mu: s.mu,
            mv: s.mv,
        }),
        _ => None,
    };
    let r = TextureRender {
        slab,
        texture,
        surface: &surface,
        filter: req.filter,
        relit: set.as_ref().map(|set| crate::relight::Relit {
            set,
            ambient: &lf.slabs[0],
            lit: &lf.slabs[1..],
        }),
        base,
        lights: vec![crate::trace::Light::Distant {
            to_light: req.light.normalize(),
            colour: Vec3::ONE,
        }],
        ambient: 0.35,
        shadows: true,
        background,
        field: req
            .warps
            .as_ref()
            .map(|w| &w.field as &dyn crate::animate::DisplacementField),
        vortex: req
            .warps
            .as_ref()
            .filter(|w| !w.vortex.vortices.is_empty())
            .map(|w| &w.vortex as &dyn crate::animate::vortex::ViewRotation),
        time: req.time,
        graft,
        seam_width: req.seam_width,
        untextured: req.untextured,
        measure_seams: true,
        show_classes: req.show_classes,
        placement: Default::default(),
        bvh_only: false,
        exact_silhouettes: false,
        refine_px: crate::texture::render::REFINE_PX,
        lod: req.lod,
        reuse: None,
    };
    // N×N samples per pixel: rendered at N× the size, filtered down.
    let camera = Camera {
        width: req.camera.width * req.spp,
        height: req.camera.height * req.spp,
        ..req.camera
    };
    let (frame, mut stats) = r.render_with_stats(&camera)?;
    let frame = if req.spp > 1 {
        stats.width = req.camera.width;
        stats.height = req.camera.height;
        frame.downsample(req.spp)?
    } else {
        frame
    };
    save_png(&req.output, &frame)?;
    Ok(stats)
}
