//! Rendering light-textured surfaces (thesis 4.1, 4.4, 5.2). A frame is three passes over
//! its pixels — the three stages of the thesis's cost analysis (5.2, Table 5):
//! 1. **trace**: camera rays against the inner surface O_I and the shell O_E, classified
//!    by Table 3 (regular, silhouette, background);
//! 2. **transform**: (a) view vectors into light field space (4.1 tiling map, vortex
//!    rotation; the edge field's frame for silhouettes) and each pixel's footprint in UV
//!    ([`Lod`]), then (b) the displacement at the global surface coordinates (3.2); the
//!    mip levels the frame reaches are built after it;
//! 3. **look-up**: quadrilinear light field reconstruction (seam-filtered, 4.2) — from the
//!    mip levels of the pixel's footprint, in probes along a stretched one — composited
//!    premultiplied over the surface's base colour, or over the background for grafted
//!    silhouettes.
//!
//! Every pixel depends on its own ray (and, for `Lod::Full`, its neighbours' transformed
//! rays) only, so frames are bit-identical on any number of threads. [`FrameStats`]
//! times each pass.

use std::time::Instant;

use glam::{Mat3, Vec2, Vec3, Vec4};
use rayon::prelude::*;

use super::edge::{EdgeRay, EdgeTexture, EdgeView, MuMode, MvMode, SilhouetteHit};
use super::seams;
use super::tile::{LightTexture, TexelRay};
use crate::animate::grid::LazyFieldGrid;
use crate::animate::vortex::{rotate_about, ViewRotation};
use crate::animate::DisplacementField;
use crate::error::Result;
use crate::frame::Frame;
use crate::lightfield::pyramid::{Level, Pyramid};
use crate::lightfield::sample::MixedSlabs;
use crate::lightfield::view::CameraRays;
use crate::lightfield::{Camera, Counts, Filter, Ray, Slab};
use crate::relight::{Mix, Relit};
use crate::surface::{raster, ChordEnd, Classified, Shell, Surface, SurfacePoint};
use crate::trace::Light;

mod fast;

/// Silhouette grafting set-up (thesis 4.4).
pub struct Graft<'a> {
    pub shell: &'a Shell,
    /// The front-lit edge light field and, optionally, a back-lit one used where the light
    /// is behind the silhouette.
    pub front: &'a Slab,
    pub back: Option<&'a Slab>,
    /// A relightable edge field (its captures replace `front` and `back`).
    pub relit: Option<Relit<'a>>,
    pub mu: MuMode,
    pub mv: MvMode,
}

/// How a light-textured surface is rendered.
pub struct TextureRender<'a> {
    pub slab: &'a Slab,
    pub texture: LightTexture,
    pub surface: &'a Surface,
    pub filter: Filter,
    /// A relightable light texture ([`crate::relight`]): its captures, blended per pixel
    /// for the world's `lights` in the surface's tangent frame, replace `slab`.
    pub relit: Option<Relit<'a>>,
    /// Colour under the light texture (linear), lit by `lights` with this ambient.
    pub base: Vec3,
    /// The world's lights (world frame). A baked light texture ignores them but for the
    /// base colour and the choice of the back-lit edge field (by the first light); a
    /// relit one follows them all: colour 1 = the capture's own key light.
    pub lights: Vec<Light>,
    pub ambient: f32,
    /// Shadow rays from relit pixels towards each light against the inner surface (the
    /// surface's own shadow: the far side of the teapot from the light is dark).
    pub shadows: bool,
    pub background: Vec4,
    pub field: Option<&'a dyn DisplacementField>,
    pub vortex: Option<&'a dyn ViewRotation>,
    pub time: f32,
    pub graft: Option<Graft<'a>>,
    /// Seam filter width as a fraction of a tile (4.2); 0 = off.
    pub seam_width: f32,
    /// Plain shading of the same surfaces (no light texture, no silhouettes): the
    /// baseline of the texture's cost.
    pub untextured: bool,
    /// Measure seam visibility (stats `seam_ratio`).
    pub measure_seams: bool,
    /// Paint Table 3's classes instead of the texture (thesis Fig 4.9, 4.12): regular pixels
    /// shaded grey, silhouette pixels white — both tinted from blue to red by the local
    /// silhouette scale when a scale map varies.
    pub show_classes: bool,
    /// Where the object stands in the world.
    pub placement: Placement,
    /// Find camera rays' crossings by BVH traversal only (the reference for the
    /// screen-space binning that is used otherwise).
    pub bvh_only: bool,
    /// Trace every silhouette ray (the reference); otherwise half of them, on a
    /// checkerboard, take their neighbours' mean where those agree (`interpolated_silhouette`).
    pub exact_silhouettes: bool,
    /// How close to its camera ray a binned inner-surface hit is refined, in pixels
    /// ([`Surface::point_near`]; [`REFINE_PX`] by default): 0 refines to convergence (the
    /// reference), as hits the BVH finds always are.
    pub refine_px: f32,
    /// Mip-mapped look-ups ([`Lod`]).
    pub lod: Lod,
    /// Where pass 1 (trace) is kept from one frame to the next ([`TraceReuse`]; `None`:
    /// every frame traces afresh).
    pub reuse: Option<&'a TraceReuse>,
}

impl<'a> TextureRender<'a> {
    /// Light texture `slab` tiled `tiles` times over `surface` (thesis 4.1), with nothing
    /// else: quadrilinear look-ups with mip-maps, a white base lit by ambient light alone,
    /// a transparent background, no warp, graft, seam filter or placement, hits refined to
    /// [`REFINE_PX`], no trace kept between frames. Set the rest by struct update:
    ///
    /// ```
    /// # use lumitex::{glam::Vec2, lightfield::{Camera, Counts, Slab}};
    /// # use lumitex::{author::capture::texture_geometry, surface::Surface, texture::TextureRender};
    /// let slab = Slab::new(texture_geometry(0.4, 0.5), Counts::new(4, 4, 2, 2)).unwrap();
    /// let plane = Surface::named("plane").unwrap();
    /// let r = TextureRender {
    ///     untextured: true,
    ///     ..TextureRender::new(&slab, &plane, Vec2::ONE).unwrap()
    /// };
    /// let camera = Camera {
    ///     eye: [0.5, 1.0, 1.5].into(),
    ///     look_at: [0.5, 0.0, 0.5].into(),
    ///     up: [0.0, 1.0, 0.0].into(),
    ///     fov_deg: 40.0,
    ///     width: 32,
    ///     height: 24,
    /// };
    /// assert_eq!(r.render(&camera).unwrap().width(), 32);
    /// ```
    pub fn new(slab: &'a Slab, surface: &'a Surface, tiles: Vec2) -> Result<Self> {
        Ok(TextureRender {
            slab,
            texture: LightTexture::new(slab, tiles)?,
            surface,
            filter: Filter::Quadrilinear,
            relit: None,
            base: Vec3::ONE,
            lights: Vec::new(),
            ambient: 1.0,
            shadows: false,
            background: Vec4::ZERO,
            field: None,
            vortex: None,
            time: 0.0,
            graft: None,
            seam_width: 0.0,
            untextured: false,
            measure_seams: false,
            show_classes: false,
            placement: Placement::IDENTITY,
            bvh_only: false,
            exact_silhouettes: false,
            refine_px: REFINE_PX,
            lod: Lod::On,
            reuse: None,
        })
    }
}

/// Mip-mapped light field look-ups ([`crate::lightfield::pyramid`]): each pixel reads
/// the levels of the light texture (and edge field) that match its footprint, so distant
/// fur is filtered instead of aliased. Pixels whose footprint is within the base level's
/// kernel ([`LOD_BIAS`]) read the base, identically to `Off`. A relightable texture has
/// levels per capture, read through the same mix; a relightable edge field is read at
/// its base.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Lod {
    /// One base look-up per pixel, as in the thesis.
    Off,
    /// UV levels from the pixel's ray differentials on the surface (the default).
    #[default]
    On,
    /// UV levels and ST levels, the latter from the view directions the neighbouring
    /// pixels see. Measured on the furry teapot against 8×8 samples per pixel, ST
    /// filtering costs about 0.1 dB at every distance (`lumitex bench --lod`), so it is
    /// not the default.
    Full,
}

impl Lod {
    /// The name flags and scene files give it (what [`str::parse`] reads back).
    pub fn name(self) -> &'static str {
        match self {
            Lod::Off => "off",
            Lod::On => "on",
            Lod::Full => "full",
        }
    }
}

impl std::str::FromStr for Lod {
    type Err = crate::Error;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "off" => Ok(Lod::Off),
            "on" => Ok(Lod::On),
            "full" => Ok(Lod::Full),
            _ => Err(crate::Error::param(
                "lod",
                format!("'{s}' is not on, off or full"),
            )),
        }
    }
}

/// A similarity transform placing an object in the world: uniform `scale`, then a rotation
/// of `rotate_y` radians about +y, then `translate`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub translate: Vec3,
    pub scale: f32,
    pub rotate_y: f32,
}

impl Default for Placement {
    fn default() -> Self {
        Placement::IDENTITY
    }
}

impl Placement {
    pub const IDENTITY: Placement = Placement {
        translate: Vec3::ZERO,
        scale: 1.0,
        rotate_y: 0.0,
    };

    pub fn is_identity(&self) -> bool {
        *self == Placement::IDENTITY
    }

    #[inline]
    pub fn rotate(&self, v: Vec3) -> Vec3 {
        let (s, c) = self.rotate_y.sin_cos();
        Vec3::new(c * v.x + s * v.z, v.y, -s * v.x + c * v.z)
    }

    #[inline]
    fn unrotate(&self, v: Vec3) -> Vec3 {
        let (s, c) = self.rotate_y.sin_cos();
        Vec3::new(c * v.x - s * v.z, v.y, s * v.x + c * v.z)
    }

    #[inline]
    pub fn position_to_world(&self, p: Vec3) -> Vec3 {
        self.rotate(p * self.scale) + self.translate
    }

    #[inline]
    pub fn vector_to_world(&self, v: Vec3) -> Vec3 {
        self.rotate(v * self.scale)
    }

    /// The ray in object coordinates, with the same parameter t (the ray itself when the
    /// placement is the identity: bit for bit what the general case gives).
    #[inline]
    pub fn ray_to_object(&self, r: &Ray) -> Ray {
        if self.is_identity() {
            return *r;
        }
        Ray::new(
            self.unrotate(r.origin - self.translate) / self.scale,
            self.unrotate(r.dir) / self.scale,
        )
    }

    #[inline]
    pub fn point_to_world(&self, sp: &SurfacePoint) -> SurfacePoint {
        SurfacePoint {
            p: self.position_to_world(sp.p),
            n: self.rotate(sp.n),
            dpdu: self.vector_to_world(sp.dpdu),
            dpdv: self.vector_to_world(sp.dpdv),
            ..*sp
        }
    }
}

/// Most pixels a light-textured frame may have: the three passes keep ~150 bytes of state
/// per pixel (5 GB at this limit, an 8K × 4K frame).
pub const MAX_FRAME_PIXELS: u64 = 1 << 25;

/// Most camera samples per pixel per axis (`spp`): 16×16 = 256 per pixel.
pub const MAX_SPP: u32 = 16;

/// Checks N×N samples per pixel (`spp`) for a `width`×`height` frame: 1..=[`MAX_SPP`],
/// and the frame rendered at N× its size within [`MAX_FRAME_PIXELS`].
pub fn check_spp(spp: u32, width: u32, height: u32) -> Result<()> {
    if !(1..=MAX_SPP).contains(&spp) {
        return Err(crate::Error::param(
            "spp",
            format!("{spp} is outside 1..={MAX_SPP}"),
        ));
    }
    check_frame_size(width.saturating_mul(spp), height.saturating_mul(spp))
}

/// Checks a frame size against [`MAX_FRAME_PIXELS`].
pub fn check_frame_size(width: u32, height: u32) -> Result<()> {
    let n = u64::from(width) * u64::from(height);
    if n > MAX_FRAME_PIXELS {
        return Err(crate::Error::Limit {
            file: std::path::PathBuf::from("<frame>"),
            field: format!("size {width}x{height} (pixels)"),
            value: u128::from(n),
            limit: u128::from(MAX_FRAME_PIXELS),
            hint: String::new(),
        });
    }
    Ok(())
}

/// Per-frame statistics (thesis Table 5).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameStats {
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    pub trace_ms: f64,
    pub transform_ms: f64,
    pub lookup_ms: f64,
    pub total_ms: f64,
    pub regular: u64,
    pub silhouette: u64,
    pub background: u64,
    /// Regular rays that crossed fur in front of their surface (a fringe drawn over it:
    /// [`Shell::front_chord`]); counted in `regular` too.
    pub fringe: u64,
    /// Across-seam ÷ inside-tile mean colour difference (with `measure_seams`).
    pub seam_ratio: Option<f64>,
    /// The same across the surface's wrap alone (the last tile around next to the first;
    /// [`seams::wrap_visibility`]), where the frame shows it.
    pub wrap_seam_ratio: Option<f64>,
    /// Pass 1 came from the last frame ([`TraceReuse`]); `trace_ms` is then only the
    /// check (several objects: every object's did).
    pub trace_reused: bool,
    /// Pass 2a (the view into the light fields, before the displacement) came from the
    /// last frame too, and pass 2 only displaced it (several objects: every object's).
    pub transform_reused: bool,
    /// The frame came from the real-time path ([`TextureRender::render_fast`]; several
    /// objects: every object's did). Its three times are then the shares of one fused
    /// pass: rasterising, transforming and looking up, each band's CPU time scaled to
    /// the frame's.
    pub fast: bool,
}

impl FrameStats {
    /// One JSON object (no dependency on a JSON crate: every field is a number).
    pub fn to_json(&self, frame: Option<i64>) -> String {
        let mut s = String::from("{");
        if let Some(f) = frame {
            s += &format!("\"frame\":{f},");
        }
        s += &format!(
            "\"width\":{},\"height\":{},\"threads\":{},\"trace_ms\":{:.3},\"transform_ms\":{:.3},\"lookup_ms\":{:.3},\"total_ms\":{:.3},\"regular\":{},\"silhouette\":{},\"background\":{},\"fringe\":{}",
            self.width,
            self.height,
            self.threads,
            self.trace_ms,
            self.transform_ms,
            self.lookup_ms,
            self.total_ms,
            self.regular,
            self.silhouette,
            self.background,
            self.fringe
        );
        if let Some(r) = self.seam_ratio.filter(|r| r.is_finite()) {
            s += &format!(",\"seam_ratio\":{r:.4}");
        }
        if let Some(r) = self.wrap_seam_ratio.filter(|r| r.is_finite()) {
            s += &format!(",\"wrap_seam_ratio\":{r:.4}");
        }
        s += &format!(",\"trace_reused\":{}", self.trace_reused);
        s += &format!(",\"transform_reused\":{}", self.transform_reused);
        s += &format!(",\"fast\":{}", self.fast);
        s + "}"
    }
}

/// A frame's working buffers that no later frame reads: the camera rays' crossings (pass
/// 1's binning) and the look-ups (pass 2). Kept per thread, so their memory is reused.
#[derive(Default)]
struct Scratch {
    inner: Vec<[(f32, u32); 1]>,
    shell: Vec<[(f32, u32); crate::surface::SHELL_CROSSINGS]>,
    /// Pass 2b's displaced (s, t) of each traced pixel's look-up ([`Moved`]).
    moved: Vec<Moved>,
    /// The edge rays of [`TraceState::fringes`] at this frame's time, in the same order
    /// (the rest of each look-up is pass 2a's, in [`MapState::fringes`]).
    fringe_rays: Vec<Option<EdgeRay>>,
    /// Pass 1's deferred silhouette rays (their places among the traced pixels) and their
    /// hits, interpolated or traced.
    later: Vec<u32>,
    done: Vec<Traced>,
}

/// What pass 1 found, for the pixels whose ray may meet the object (dense, in pixel
/// order: most of a frame is background): what a still camera's next frame reuses
/// ([`TraceReuse`]).
#[derive(Default)]
struct TraceState {
    /// The pixel of each traced ray.
    pixel: Vec<u32>,
    /// Each pixel's place in `traced` and the look-ups ([`UNTRACED`]: background).
    index: Vec<u32>,
    traced: Vec<Traced>,
    /// The fur regular rays crossed in front of their surface (their place in `traced`,
    /// the chord).
    fringes: Vec<(u32, SilhouetteHit)>,
    /// What it was traced for (`None`: nothing, or an unfinished pass).
    key: Option<TraceKey>,
    /// Pass 2a made from this trace.
    map: MapState,
}

/// Pass 1 of an object's last frame, kept for the next: a frame whose camera, placement,
/// surfaces and trace flags are the last one's — an animation's frames from a still
/// camera (the wind, a slider and the vortex animate the light field's parameter space,
/// not the surface: thesis 3.2.1), the viewer playing time while the camera rests — reuses the
/// last frame's trace and runs only passes 2 and 3; and, when nothing else pass 2a reads
/// has changed either (no vortex, the same lights, level of detail and fields:
/// `MapKey`), its pass 2a too, and only displaces it. The pixels are the same as
/// tracing afresh, bit for bit. One per object (a [`crate::scene::render::Prepared`] holds one
/// for each, and the viewer's renders go through it); a frame that finds it in use by
/// another thread traces afresh. Give a [`TextureRender`] one in `reuse`, and render
/// its frames in turn: [`FrameStats::trace_reused`] and [`FrameStats::transform_reused`]
/// say which reused what.
#[derive(Default)]
pub struct TraceReuse(std::sync::Mutex<TraceState>);

impl TraceReuse {
    /// Forgets the kept trace: the next frame traces afresh. Needed only when a surface
    /// it was traced against changes in place (the key knows surfaces by address).
    pub fn clear(&self) {
        if let Ok(mut s) = self.0.lock() {
            s.key = None;
        }
    }
}

/// Everything pass 1 reads besides the surfaces' geometry, which is fixed for the
/// surface and shell it points at.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TraceKey {
    camera: Camera,
    placement: Placement,
    /// The surface's and shell's addresses (which surfaces, not their contents).
    surface: usize,
    shell: Option<(usize, MvMode)>,
    show_classes: bool,
    bvh_only: bool,
    exact_silhouettes: bool,
    refine_px: f32,
}

impl TraceKey {
    fn of(r: &TextureRender, camera: &Camera, graft: Option<&Graft>) -> TraceKey {
        TraceKey {
            camera: *camera,
            placement: r.placement,
            surface: std::ptr::from_ref(r.surface) as usize,
            shell: graft.map(|g| (std::ptr::from_ref(g.shell) as usize, g.mv)),
            show_classes: r.show_classes,
            bvh_only: r.bvh_only,
            exact_silhouettes: r.exact_silhouettes,
            refine_px: r.refine_px,
        }
    }
}

/// Pass 2a of an object's last frame ([`TextureRender::map_pass`]): each traced pixel's
/// look-up before the displacement, kept in [`TraceState`] beside the trace it was made
/// from, for a still camera's next frame.
#[derive(Default)]
struct MapState {
    /// By traced pixel (as [`TraceState::traced`]): texel rays at the undisplaced ST,
    /// edge rays before the wind's shift (pass 2b moves their (s, t): [`Moved`]).
    lookups: Vec<Lookup>,
    /// By fringe (as [`TraceState::fringes`]).
    fringes: Vec<Option<MappedEdge>>,
    /// By traced pixel, for relit renders only (else empty).
    relight: Vec<Option<LightPx>>,
    /// The UV levels of detail the look-ups reach.
    reach: LodReach,
    /// What it was made for (`None`: nothing, an unfinished pass, or a vortex, whose
    /// rotation of the view changes with time).
    key: Option<MapKey>,
}

/// Where pass 2b moved a look-up's rays in ST: a texel ray's (s, t) and its junction
/// twin's, or an edge ray's (s, t) and nothing.
type Moved = [Vec2; 2];

/// Pixel look-up `l` with the (s, t) pass 2b moved it to (`None`: where pass 2a left it).
#[inline]
fn moved(l: &Lookup, m: Option<&Moved>) -> Lookup {
    let Some(m) = m else {
        return *l;
    };
    let mut l = *l;
    match &mut l {
        Lookup::Texel { r, junction, .. } => {
            *r = r.at(m[0]);
            if let Some((r2, _)) = junction {
                *r2 = r2.at(m[1]);
            }
        }
        Lookup::Edge { view, .. } => *view = view.at(m[0]),
        Lookup::Background | Lookup::Plain(_) => {}
    }
    l
}

/// An edge light field look-up before the wind's shift ([`EdgeView`]): whether it reads the
/// back-lit field, its level, and (relit) the light in the edge frame.
#[derive(Clone, Copy, Debug)]
struct MappedEdge {
    view: EdgeView,
    back: bool,
    lod: f32,
    light: Option<LightPx>,
}

/// Everything pass 2a reads besides the trace and the time: the trace's key, which
/// light fields (by address), the tiling, the base colour and the lights, the level
/// of detail, and whether a field displaces.
#[derive(Clone, Debug, PartialEq)]
struct MapKey {
    trace: TraceKey,
    slab: usize,
    texture: LightTexture,
    relit: Option<[usize; 2]>,
    base: Vec3,
    lights: Vec<Light>,
    ambient: f32,
    shadows: bool,
    untextured: bool,
    lod: Lod,
    field: bool,
    edges: Option<([usize; 2], Option<[usize; 2]>, MuMode)>,
}

impl MapKey {
    /// `None` with a vortex: its rotation of the view changes with time.
    fn of(r: &TextureRender, trace: TraceKey, graft: Option<&Graft>) -> Option<MapKey> {
        let at = |x: &Slab| std::ptr::from_ref(x) as usize;
        let relit = |rl: &Relit| [std::ptr::from_ref(rl.set) as usize, at(rl.ambient)];
        r.vortex.is_none().then(|| MapKey {
            trace,
            slab: at(r.slab),
            texture: r.texture,
            relit: r.relit.as_ref().map(relit),
            base: r.base,
            lights: r.lights.clone(),
            ambient: r.ambient,
            shadows: r.shadows,
            untextured: r.untextured,
            lod: r.lod,
            field: r.field.is_some(),
            edges: graft.map(|g| {
                (
                    [at(g.front), g.back.map_or(0, at)],
                    g.relit.as_ref().map(relit),
                    g.mu,
                )
            }),
        })
    }
}

/// A pixel that no triangle's projection reaches: background, never traced.
const UNTRACED: u32 = u32::MAX;

/// A regular ray with no fur crossed in front of its surface.
const NO_FRINGE: u32 = u32::MAX;

thread_local! {
    /// Per-pixel buffers of the last frame rendered on this thread, reused (27 MB for the
    /// 500×500 furry teapot, which would otherwise be faulted in afresh every frame), and
    /// its trace when it had no [`TraceReuse`] (or found it in use).
    static SCRATCH: std::cell::RefCell<(Scratch, TraceState)> = Default::default();
}

/// Pass 1's and 2's results by pixel: traced pixels only, found through their place.
struct PixelState<'a> {
    index: &'a [u32],
    traced: &'a [Traced],
    lookups: &'a [Lookup],
    /// Pass 2b's (s, t) by traced pixel (empty: none moved).
    moved: &'a [Moved],
}

impl PixelState<'_> {
    /// Pixel `i`'s trace and look-up, displaced (`None`: background, never traced).
    #[inline]
    fn at(&self, i: usize) -> Option<(&Traced, Lookup)> {
        let j = *self.index.get(i)? as usize;
        (j != UNTRACED as usize)
            .then(|| (&self.traced[j], moved(&self.lookups[j], self.moved.get(j))))
    }
}

/// A camera ray's crossings found by screen-space binning: the inner surface's nearest and
/// the shell's [`SHELL_CROSSINGS`](crate::surface::SHELL_CROSSINGS) nearest (t, triangle).
type Hits = (
    Option<(f32, usize)>,
    [Option<(f32, usize)>; crate::surface::SHELL_CROSSINGS],
);

/// Table 3's ray classes, with what the tracer found.
#[derive(Clone, Copy, Debug)]
enum Traced {
    Background,
    /// The surface point and the depth scale of the texture there: the local silhouette
    /// scale σ times the object's placement scale; and where the ray crossed fur in front
    /// of it and left it before it met the surface ([`Shell::front_chord`]), that chord's
    /// place among the frame's fringes ([`NO_FRINGE`]: none).
    Regular(SurfacePoint, f32, u32),
    Silhouette(SilhouetteHit),
}

/// What pass 3 looks up; `lod`: log2 of the pixel's footprint in texels (the texture's UV; the
/// edge field's UV), ≤ 0 when it reads the base level alone.
#[derive(Clone, Copy, Debug)]
enum Lookup {
    Background,
    Plain(Vec3),
    Texel {
        r: TexelRay,
        base: Vec3,
        /// The UV level (the ST level, for [`Lod::Full`], is the neighbours' in pass 3).
        lod: f32,
        probes: Probes,
        /// The neighbouring row's look-up and its weight, near a row junction.
        junction: Option<(TexelRay, f32)>,
        /// Fur in front of the surface that the ray entered and left before it
        /// (composited over the texel): its place among the frame's fringe look-ups.
        fringe: u32,
    },
    Edge {
        view: EdgeView,
        back: bool,
        lod: f32,
    },
}

/// What pass 3 needs to relight a pixel (kept beside the look-ups, only for relit
/// renders, so a baked frame's per-pixel state stays small): world → field frame, the point (for point
/// lights' direction and fall-off) and which lights reach it (bit j: light j unshadowed).
#[derive(Clone, Copy, Debug)]
struct LightPx {
    to_field: Mat3,
    p: Vec3,
    lit: u8,
}

impl TextureRender<'_> {
    /// Renders a frame.
    pub fn render(&self, camera: &Camera) -> Result<Frame> {
        Ok(self.render_with_stats(camera)?.0)
    }

    /// Renders a frame and times its passes.
    pub fn render_with_stats(&self, camera: &Camera) -> Result<(Frame, FrameStats)> {
        let (frame, _, stats) = self.render_layer(camera, false)?;
        Ok((frame, stats))
    }

    /// Renders a frame, its per-pixel distance from the eye to the nearest surface met
    /// (inner hit or shell entry; ∞ for background) for compositing several objects when
    /// `depth` (else empty), and its statistics.
    pub fn render_layer(
        &self,
        camera: &Camera,
        depth: bool,
    ) -> Result<(Frame, Vec<f32>, FrameStats)> {
        check_frame_size(camera.width, camera.height)?;
        let start = Instant::now();
        let rays = camera.rays()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let graft = if self.untextured {
            None
        } else {
            self.graft.as_ref()
        };

        // Pass 1: trace ([`Self::trace_pass`]), or the last frame's, kept in `reuse`,
        // when nothing it depends on has changed since.
        let key = TraceKey::of(self, camera, graft);
        let (mut scratch, mut own) = SCRATCH.with(|c| std::mem::take(&mut *c.borrow_mut()));
        let mut held = self.reuse.and_then(|c| c.0.try_lock().ok());
        let mut state = std::mem::take(held.as_deref_mut().unwrap_or(&mut own));
        let reused = held.is_some() && state.key == Some(key);
        if !reused {
            state.key = None;
            state.map.key = None;
            self.trace_pass(&rays, graft, &mut scratch, &mut state);
            state.key = Some(key);
        }
        let t1 = Instant::now();

        // Pass 2: transform. 2a, what depends on the view ([`Self::map_pass`]), or the
        // last frame's when it reused the trace and nothing else 2a reads has changed
        // (the wind, sliders and splines move ST, not the view: thesis 3.2.1); 2b, the
        // displacement at this frame's time ([`Wind`]: as 2a goes, or after the last
        // frame's 2a by [`Wind::displace`]).
        let edges = edge_textures(graft)?;
        let edges = edges.as_ref().map(|(f, b)| (f, b.as_ref()));
        let tiles = self.texture.tiles;
        let periodic = self.periodic_field();
        let wind = Wind {
            // Nodes evaluated as pixels need them: the part of the surface in view.
            grid: periodic
                .as_ref()
                .map(|f| LazyFieldGrid::new(f, Vec2::ZERO, tiles, self.time)),
            texture: &self.texture,
            edges,
        };
        let footprint = Footprint::new(&rays, w, h, self.slab.counts(), self.texture.uv_scale());
        let map_key = MapKey::of(self, key, graft);
        let map_reused = reused && map_key.is_some() && state.map.key == map_key;
        let Scratch {
            moved: moves,
            fringe_rays,
            ..
        } = &mut scratch;
        if map_reused {
            wind.displace(&state.traced, &state.map, moves);
        } else {
            let TraceState {
                pixel,
                traced,
                fringes,
                map,
                ..
            } = &mut state;
            map.key = None;
            self.map_pass(
                &rays,
                graft,
                &wind,
                &footprint,
                (pixel, traced, fringes),
                (map, moves),
            );
            map.key = map_key;
        }
        let TraceState {
            index,
            traced,
            fringes,
            map,
            ..
        } = &state;
        // The fringes' edge rays at this frame's time.
        fringe_rays.clear();
        fringe_rays.par_extend(
            map.fringes
                .par_iter()
                .zip(fringes.par_iter())
                .map(|(e, (_, h))| e.as_ref().map(|e| wind.edge(&e.view, e.back, h))),
        );
        let (moves, fringe_rays) = (&*moves, &*fringe_rays);
        let (lookups, relight_px) = (&map.lookups, &map.relight);
        // The mip levels this frame reads, built (once per slab) before the parallel
        // look-ups.
        let ((tex_levels, relit_levels), edge_levels) = self.pyramids(&map.reach, graft);
        let t2 = Instant::now();

        // Pass 3: look-up and composite.
        let uv_per_st = self.texture.uv_per_st();
        let wrap = self.texture.is_whole_patch();
        let pixels = PixelState {
            index,
            traced,
            lookups,
            moved: moves,
        };
        // An edge light field's sample, its opacity raised for the ray's own chord
        // through the fur (premultiplied; `None` without an edge field).
        let edge_sample = |r: &EdgeRay, back: bool, lod: f32, light: Option<&LightPx>| {
            self.edge_sample(graft, &edge_levels, r, back, lod, light)
        };
        let reads_fields = !self.untextured && !self.show_classes;
        let frame = Frame::from_fn(camera.width, camera.height, |i| {
            // The taps of a pixel a little ahead, on their way while this one reads
            // (untextured and class views read none).
            if reads_fields {
                if let Some(&k) = index.get(i + PREFETCH_AHEAD).filter(|&&k| k != UNTRACED) {
                    self.prefetch(graft, &lookups[k as usize], moves.get(k as usize));
                }
            }
            let j = index[i];
            if j == UNTRACED {
                return self.background;
            }
            let l = &lookups[j as usize];
            // Where pass 2b moved its rays in ST (none without a field).
            let m = moves.get(j as usize);
            let light = relight_px.get(j as usize).and_then(|x| x.as_ref());
            match l {
                Lookup::Background => self.background,
                Lookup::Plain(c) => c.extend(1.0),
                Lookup::Texel {
                    r,
                    base,
                    lod,
                    probes,
                    junction,
                    fringe,
                } => {
                    let shade = |r: &TexelRay| match (light, &self.relit) {
                        (Some(lp), Some(rl)) => {
                            let lod_st = if self.lod == Lod::Full {
                                self.st_lod(&footprint, i, &pixels)
                            } else {
                                0.0
                            };
                            self.relit_texel(
                                rl,
                                lp,
                                relit_levels.as_ref(),
                                Vec2::new(*lod, lod_st),
                                *probes,
                                r,
                                wrap,
                                uv_per_st,
                            )
                        }
                        _ => {
                            let levels = tex_levels.as_ref();
                            let lod = match levels {
                                Some(_) if self.lod == Lod::Full => {
                                    Vec2::new(*lod, self.st_lod(&footprint, i, &pixels))
                                }
                                Some(_) => Vec2::new(*lod, 0.0),
                                None => Vec2::ZERO,
                            };
                            self.texel(levels, lod, *probes, r, wrap, uv_per_st)
                        }
                    };
                    let at = |r: &TexelRay, k: usize| match m {
                        Some(m) => r.at(m[k]),
                        None => *r,
                    };
                    let fur = match junction {
                        Some((r2, w)) => shade(&at(r, 0)) * (1.0 - w) + shade(&at(r2, 1)) * *w,
                        None => shade(&at(r, 0)),
                    };
                    let surface = fur + base.extend(1.0) * (1.0 - fur.w);
                    // Fur the ray crossed in front of the surface, over it.
                    let k = *fringe as usize;
                    let front = match (map.fringes.get(k), fringe_rays.get(k)) {
                        (Some(Some(f)), Some(Some(r))) => {
                            edge_sample(r, f.back, f.lod, f.light.as_ref())
                        }
                        _ => None,
                    };
                    match front {
                        Some(e) => e + surface * (1.0 - e.w),
                        None => surface,
                    }
                }
                Lookup::Edge { view, back, lod } => {
                    let r = match m {
                        Some(m) => view.at(m[0]).ray(),
                        None => view.ray(),
                    };
                    edge_sample(&r, *back, *lod, light)
                        .map_or(self.background, |e| e + self.background * (1.0 - e.w))
                }
            }
        })?;
        let t3 = Instant::now();

        let mut stats = FrameStats {
            width: camera.width,
            height: camera.height,
            threads: rayon::current_num_threads(),
            trace_ms: ms(t1 - start),
            transform_ms: ms(t2 - t1),
            lookup_ms: ms(t3 - t2),
            total_ms: ms(t3 - start),
            trace_reused: reused,
            transform_reused: map_reused,
            ..FrameStats::default()
        };
        stats.background = (w * h - traced.len()) as u64;
        stats.fringe = fringe_rays.iter().flatten().count() as u64;
        for t in traced.iter() {
            match t {
                Traced::Background => stats.background += 1,
                Traced::Regular(..) => stats.regular += 1,
                Traced::Silhouette(_) => stats.silhouette += 1,
            }
        }
        if self.measure_seams {
            let tiles = self.texture.tiles;
            let tile: Vec<Option<(i32, i32)>> = (0..w * h)
                .map(|i| match pixels.at(i) {
                    Some((Traced::Regular(sp, ..), Lookup::Texel { .. })) => {
                        let g = (sp.o * tiles).floor();
                        Some((g.x as i32, g.y as i32))
                    }
                    _ => None,
                })
                .collect();
            stats.seam_ratio = seams::seam_visibility(frame.pixels(), &tile, w).map(|s| s.2);
            stats.wrap_seam_ratio = seams::wrap_visibility(frame.pixels(), &tile, w, &|t| {
                self.surface.tiles_around(t, tiles)
            });
        }
        let depth = if depth {
            (0..w * h)
                .into_par_iter()
                .map(|i| match pixels.at(i) {
                    None | Some((Traced::Background, _)) => f32::INFINITY,
                    Some((Traced::Regular(sp, ..), _)) => (sp.p - camera.eye).length(),
                    Some((Traced::Silhouette(h), _)) => (h.p - camera.eye).length(),
                })
                .collect()
        } else {
            Vec::new()
        };
        // Keep the per-pixel buffers for the next frame: no fresh pages to fault in.
        *held.as_deref_mut().unwrap_or(&mut own) = state;
        SCRATCH.with(|c| *c.borrow_mut() = (scratch, own));
        Ok((frame, depth, stats))
    }

    /// Pass 3's edge light field sample of edge ray `r` (from the back-lit field when
    /// `back` and there is one; blending the UV levels `lod` reaches in `levels`, the
    /// front and back fields' pyramids; relit through the captures' mix for `light`), its
    /// opacity raised for the ray's own chord through the fur: premultiplied, `None`
    /// without an edge field.
    fn edge_sample(
        &self,
        graft: Option<&Graft>,
        levels: &(Option<Pyramid>, Option<Pyramid>),
        r: &EdgeRay,
        back: bool,
        lod: f32,
        light: Option<&LightPx>,
    ) -> Option<Vec4> {
        let levels = match (back, levels) {
            (true, (_, Some(b))) => Some(b),
            (_, (Some(f), _)) => Some(f),
            _ => None,
        };
        // The pyramid (when there is one) is the read slab's own.
        let read = |slab: &Slab| match levels {
            Some(p) if lod > 0.0 => p.read(Vec2::new(lod, 0.0), |l, shear| {
                let x = p.level(l);
                match shear {
                    None => x.sample(r.u, r.v, r.s, r.t, self.filter),
                    Some(k) => x.sample_sheared(r.u, r.v, r.s, r.t, k, self.filter),
                }
            }),
            _ => slab.sample(r.u, r.v, r.s, r.t, self.filter),
        };
        let e =
            match (light, graft.and_then(|g| g.relit.as_ref())) {
                (Some(lp), Some(rl)) => Some(crate::relight::clamp(
                    self.mix(rl, lp)
                        .slabs(rl)
                        .sample(r.u, r.v, r.s, r.t, self.filter),
                )),
                _ => match (back, graft) {
                    (true, Some(Graft { back: Some(b), .. })) => Some(read(b)),
                    (_, Some(g)) => Some(read(g.front)),
                    _ => None,
                },
            };
        // Opacity raised for the ray's own chord through the fur.
        e.map(|e| r.opacity(e))
    }

    /// Pass 3's hint for a pixel it reads soon ([`PREFETCH_AHEAD`]): the base level's taps
    /// of its look-up `l` (moved by `m`) — the texel ray's and its junction twin's in the
    /// light texture, a silhouette's in its edge field — asked into the cache
    /// ([`Slab::prefetch`]); nothing for a relightable field's (read through the
    /// captures' mix). Changes no result.
    #[inline]
    fn prefetch(&self, graft: Option<&Graft>, l: &Lookup, m: Option<&Moved>) {
        match l {
            Lookup::Texel { .. } if self.relit.is_some() => {}
            Lookup::Texel { r, junction, .. } => {
                let r = m.map_or(*r, |m| r.at(m[0]));
                self.slab.prefetch(r.u, r.v, r.s, r.t);
                if let Some((r2, _)) = junction {
                    let r2 = m.map_or(*r2, |m| r2.at(m[1]));
                    self.slab.prefetch(r2.u, r2.v, r2.s, r2.t);
                }
            }
            Lookup::Edge { view, back, .. } => {
                let Some(g) = graft.filter(|g| g.relit.is_none()) else {
                    return;
                };
                let r = m.map_or(*view, |m| view.at(m[0])).ray();
                let slab = match (back, g.back) {
                    (true, Some(b)) => b,
                    _ => g.front,
                };
                slab.prefetch(r.u, r.v, r.s, r.t);
            }
            Lookup::Background | Lookup::Plain(_) => {}
        }
    }

    /// Direction towards the first light (at the origin for a point light), for what a
    /// baked texture's render takes from the light: the base's class shading and which
    /// edge field (front- or back-lit) a silhouette reads.
    fn key_light(&self) -> Vec3 {
        self.lights
            .first()
            .map_or(Vec3::ZERO, |l| l.towards(Vec3::ZERO).0.normalize_or_zero())
    }

    /// The base colour's light at `p` with normal `n`: ambient + (1 − ambient)·Σ colour·N·L
    /// over the lights whose bit is set in `lit`.
    fn base_light(&self, p: Vec3, n: Vec3, lit: u8) -> Vec3 {
        let mut c = Vec3::splat(self.ambient);
        for (j, l) in self
            .lights
            .iter()
            .take(crate::relight::MAX_LIGHTS)
            .enumerate()
        {
            if lit & (1 << j) != 0 {
                let (d, _, colour) = l.towards(p);
                c += colour * ((1.0 - self.ambient) * n.dot(d).max(0.0));
            }
        }
        c
    }

    /// Which lights reach world point `p` (normal `n`) past the inner surface (bit j for
    /// light j): one shadow ray per light above the horizon (below it, the captures
    /// themselves are dark) when `shadows`, in the object's frame.
    fn unshadowed(&self, p: Vec3, n: Vec3) -> u8 {
        let mut lit = 0u8;
        let eps = 2e-3 * self.surface.radius.max(1e-3) * self.placement.scale;
        for (j, l) in self
            .lights
            .iter()
            .take(crate::relight::MAX_LIGHTS)
            .enumerate()
        {
            let (d, dist, _) = l.towards(p);
            let blocked = self.shadows && n.dot(d) > 0.0 && {
                let r = self.placement.ray_to_object(&Ray::new(p + n * eps, d));
                self.surface
                    .occluded(&r, 0.5 * eps / self.placement.scale, dist)
            };
            if !blocked {
                lit |= 1 << j;
            }
        }
        lit
    }

    /// The blend of a relightable field's captures for pixel light data `lp`.
    #[inline]
    fn mix(&self, rl: &Relit, lp: &LightPx) -> Mix {
        let mut mix = Mix::default();
        for (j, l) in self
            .lights
            .iter()
            .take(crate::relight::MAX_LIGHTS)
            .enumerate()
        {
            if lp.lit & (1 << j) != 0 {
                let (d, _, colour) = l.towards(lp.p);
                mix.add(&rl.set.weights(lp.to_field * d), colour);
            }
        }
        mix
    }

    /// Pass 1, trace (Table 3): every camera ray's class and what it met — the inner
    /// surface's and shell's crossings into `scratch`; the pixels traced (`pixel`,
    /// `index`), each one's [`Traced`] and the fringes of fur regular rays crossed in
    /// front of their surface into `state`. It depends on the camera, the placement, the
    /// surfaces and the flags in `TraceKey`, never on time: a still camera's frames
    /// reuse it ([`TraceReuse`]).
    fn trace_pass(
        &self,
        rays: &CameraRays,
        graft: Option<&Graft>,
        scratch: &mut Scratch,
        state: &mut TraceState,
    ) {
        // Step 1: camera rays find their crossings by screen-space binning of the
        // tessellations (`surface::raster`) when every triangle is in front of the eye, by
        // BVH traversal otherwise.
        let (w, h) = (rays.width() as usize, rays.height() as usize);
        let pl = self.placement;
        let to_world = |p: Vec3| pl.position_to_world(p);
        let to_object = |r: &Ray| pl.ray_to_object(r);
        let (pos, tris) = self.surface.tessellation();
        if self.refine_px > 0.0 {
            self.surface.prepare_curved();
        }
        let Scratch {
            inner,
            shell,
            later,
            done,
            ..
        } = scratch;
        let TraceState {
            pixel,
            index,
            traced,
            fringes,
            ..
        } = state;
        // The shell's triangles facing away from the eye: rays that meet the inner
        // surface need only know whether the shell faces away in front of their hit —
        // fur they left before the surface (`Shell::front_chord`, whose crossings the
        // BVH then finds). Only the pixels whose ray crosses a triangle are traced.
        let away = graft
            .filter(|_| !self.bvh_only)
            .map(|g| g.shell.faces_away_from(to_object(&rays.ray(0, 0)).origin));
        let binned = if self.bvh_only {
            raster::Binned::Nothing
        } else {
            raster::camera_crossings(
                raster::Tessellation {
                    positions: pos,
                    triangles: tris,
                },
                graft.zip(away.as_deref()).map(|(g, away)| {
                    let shell = raster::Tessellation {
                        positions: g.shell.positions(),
                        triangles: tris,
                    };
                    (shell, away)
                }),
                rays,
                &to_world,
                &to_object,
                inner,
                shell,
                pixel,
            )
        };
        let (inner, shell) = match binned {
            raster::Binned::Nothing => (None, None),
            raster::Binned::Inner => (Some(&*inner), None),
            raster::Binned::InnerAndShell => (Some(&*inner), Some(&*shell)),
        };
        // Whether the binning found every crossing a ray's class needs (the shell's too
        // with a graft); else the BVH finds them, and every pixel is traced (it may cross).
        let all_binned = matches!(
            (binned, graft),
            (raster::Binned::InnerAndShell, _) | (raster::Binned::Inner, None)
        );
        // A ray's crossings when the binning found them (`None`: the BVH finds them).
        let hits_at = |i: usize| -> Option<Hits> {
            let found = |c: (f32, u32)| c.0.is_finite().then_some((c.0, c.1 as usize));
            let inn = inner.filter(|_| all_binned)?;
            Some((
                found(inn[i][0]),
                shell.map_or_else(Default::default, |sh| sh[i].map(found)),
            ))
        };
        if !all_binned {
            pixel.clear();
            pixel.par_extend(0..(w * h) as u32);
        }
        index.clear();
        index.resize(w * h, UNTRACED);
        for (j, &i) in pixel.iter().enumerate() {
            index[i as usize] = j as u32;
        }
        let pixel = &*pixel;
        // A binned hit is refined until it lies within `refine_px` of its ray: the
        // distance between neighbouring rays per unit t, in the object's frame.
        let lateral = {
            let (dx, dy) = rays.differentials();
            self.refine_px.max(0.0) * dx.length().min(dy.length()) / pl.scale
        };
        // Silhouette rays on the odd squares of a checkerboard (x + y odd: the binning saw
        // them cross the shell and miss the surface) wait for their four neighbours,
        // which are traced first ([`interpolated_silhouette`]).
        let (w32, h32) = (w as u32, h as u32);
        let deferred = |i: u32| -> bool {
            let (Some(inn), Some(sh)) = (inner, shell) else {
                return false;
            };
            // The binned crossings first: they rule out the regular pixels (most of
            // those traced) before the pixel's column and row are found.
            if self.exact_silhouettes
                || inn[i as usize][0].0.is_finite()
                || !sh[i as usize][0].0.is_finite()
            {
                return false;
            }
            let (x, y) = rays.pixel_of(i as usize);
            (x + y) % 2 == 1 && x > 0 && y > 0 && x + 1 < w32 && y + 1 < h32
        };
        traced.clear();
        traced.par_extend(pixel.par_iter().map(|&i| {
            if deferred(i) {
                return Traced::Background;
            }
            let i = i as usize;
            let ray = rays.ray_of(i);
            let hits = hits_at(i);
            self.trace(&ray, graft, hits, lateral)
        }));
        // (Only a graft's shell is binned, so only then are rays deferred.)
        if shell.is_some() && !self.exact_silhouettes {
            later.clear();
            later.par_extend(
                (0..pixel.len() as u32)
                    .into_par_iter()
                    .filter(|&j| deferred(pixel[j as usize])),
            );
            let silhouette = |i: usize| match index[i] {
                UNTRACED => None,
                j => match &traced[j as usize] {
                    Traced::Silhouette(h) => Some(h),
                    _ => None,
                },
            };
            done.clear();
            done.par_extend(later.par_iter().map(|&j| {
                let i = pixel[j as usize] as usize;
                let ray = rays.ray_of(i);
                let hits = hits_at(i);
                let entry = hits.and_then(|h| h.1[0]).map_or(f32::NAN, |c| c.0);
                let pairs =
                    [(i - 1, i + 1), (i - w, i + w)].map(|(a, b)| silhouette(a).zip(silhouette(b)));
                match interpolated_silhouette(ray.at(entry), pairs) {
                    Some((h, _)) => Traced::Silhouette(h),
                    None => self.trace(&ray, graft, hits, lateral),
                }
            }));
            for (&j, t) in later.iter().zip(done.iter()) {
                traced[j as usize] = *t;
            }
        }
        // The fur regular rays crossed in front of their surface: where the binning kept
        // a shell crossing facing away before the hit (every regular ray when the BVH
        // found the crossings), the chord the BVH finds ([`TextureRender::fringe`]). The
        // class view draws no fur.
        fringes.clear();
        if let Some(g) = graft.filter(|_| !self.show_classes) {
            fringes.par_extend(
                traced
                    .par_iter()
                    .zip(pixel.par_iter())
                    .enumerate()
                    .filter_map(|(j, (tr, &i))| {
                        let i = i as usize;
                        // The binned crossings first: they rule out nearly every pixel
                        // without reading its (much larger) trace; a pixel with one
                        // before its hit reads the binned hit's t below.
                        if let (Some(_), Some(sh)) = (inner, shell) {
                            if !sh[i][0].0.is_finite() {
                                return None;
                            }
                        }
                        let Traced::Regular(sp, ..) = tr else {
                            return None;
                        };
                        let ray = rays.ray_of(i);
                        // The binned hit's t, when a crossing facing away lay before it;
                        // else the BVH's hit's (the same t in the object's frame).
                        let t = match (inner, shell) {
                            (Some(inn), Some(_)) => inn[i][0].0,
                            _ => (sp.p - ray.origin).dot(ray.dir) / ray.dir.length_squared(),
                        };
                        Some((j as u32, self.fringe(&ray, g, t, lateral)?))
                    }),
            );
            for (k, (j, _)) in fringes.iter().enumerate() {
                if let Traced::Regular(_, _, f) = &mut traced[*j as usize] {
                    *f = k as u32;
                }
            }
        }
    }

    /// Pass 2a, transform (thesis 4.1, 4.4): each traced pixel's look-up but for the
    /// displacement — the view vector in the light texture's frame (the tiling map, a
    /// vortex's rotation), the neighbouring row's near a junction, the UV footprint, the
    /// base colour and its light; a silhouette's and a fringe's edge look-up before the
    /// wind's shift — into `map`; and, with a field, pass 2b as it goes (each pixel's
    /// displaced (s, t) into `moved`: [`Wind::moved`]). Without a vortex 2a depends on
    /// the view only: a still camera's frames reuse it ([`MapKey`]).
    fn map_pass(
        &self,
        rays: &CameraRays,
        graft: Option<&Graft>,
        wind: &Wind,
        footprint: &Footprint,
        (pixel, traced, fringes): (&[u32], &[Traced], &[(u32, SilhouetteHit)]),
        (map, moved): (&mut MapState, &mut Vec<Moved>),
    ) {
        let edges = wind.edges;
        let displaced = wind.grid.is_some();
        let key = self.key_light();
        map.reach = LodReach::default();
        let reach = &map.reach;
        let relit_any = !self.untextured
            && !self.show_classes
            && (self.relit.is_some() || graft.is_some_and(|g| g.relit.is_some()));
        // The edge light field's look-up for a chord through the fur (thesis 4.4): a
        // silhouette ray's, or the chord a regular ray crossed in front of its surface.
        let edge_view = |dir: Vec3, sh: &SilhouetteHit| -> Option<MappedEdge> {
            let (Some(gr), Some(e)) = (graft, edges) else {
                return None;
            };
            Some(self.edge_view(gr, e, key, footprint, Some(reach), dir, sh))
        };
        let transform = |(i, tr): (usize, &Traced)| -> (Lookup, Option<LightPx>) {
            let dir = rays.ray_of(i).dir;
            let plain = |l: Lookup| (l, None);
            match tr {
                Traced::Background => plain(Lookup::Background),
                Traced::Regular(sp, sigma, front) => {
                    let sigma = *sigma;
                    if self.show_classes {
                        let tint = graft.map_or(Vec3::ONE, |g| scale_tint(g.shell.scale, sigma));
                        return plain(Lookup::Plain(
                            Vec3::splat(0.1 + 0.45 * sp.n.dot(key).max(0.0)) * tint,
                        ));
                    }
                    let relit = self.relit.is_some() && !self.untextured;
                    let lit = if relit {
                        self.unshadowed(sp.p, sp.n)
                    } else {
                        u8::MAX
                    };
                    let base = self.base * self.base_light(sp.p, sp.n, lit);
                    if self.untextured {
                        return plain(Lookup::Plain(base));
                    }
                    let Some((r, junction)) = self.texel_rays(dir, sp, sigma, displaced) else {
                        return plain(Lookup::Plain(base));
                    };
                    // The UV footprint now; the ST one (Full) from the neighbours' views in
                    // pass 3.
                    let mut probes = Probes::ONE;
                    let lod = if self.lod != Lod::Off {
                        let (x, p) = footprint.uv(dir, sp);
                        reach.see(0, x);
                        probes = p;
                        x
                    } else {
                        0.0
                    };
                    // The light goes into the same frame as the view (thesis 4.1).
                    let light = relit
                        .then(|| self.texture.to_field(sp.dpdu, sp.dpdv, sp.n, sigma))
                        .flatten()
                        .map(|to_field| LightPx {
                            to_field,
                            p: sp.p,
                            lit,
                        });
                    let look = Lookup::Texel {
                        r,
                        base,
                        lod,
                        probes,
                        junction,
                        fringe: *front,
                    };
                    (look, light)
                }
                Traced::Silhouette(sh) => {
                    let Some(gr) = graft.filter(|_| edges.is_some()) else {
                        return plain(Lookup::Background);
                    };
                    if self.show_classes {
                        return plain(Lookup::Plain(
                            Vec3::splat(0.9) * scale_tint(gr.shell.scale, sh.scale),
                        ));
                    }
                    match edge_view(dir, sh) {
                        Some(e) => (
                            Lookup::Edge {
                                view: e.view,
                                back: e.back,
                                lod: e.lod,
                            },
                            e.light,
                        ),
                        None => plain(Lookup::Background),
                    }
                }
            }
        };
        // With a field, each pixel's 2b as it goes (one pass over the pixels, not two).
        let run = |tr: &Traced, i: u32, m: Option<&mut Moved>| {
            let (l, light) = transform((i as usize, tr));
            if let Some(m) = m {
                *m = wind.moved(&l, tr);
            }
            (l, light)
        };
        fn collect(
            it: impl IndexedParallelIterator<Item = (Lookup, Option<LightPx>)>,
            relit: bool,
            (lookups, relight): (&mut Vec<Lookup>, &mut Vec<Option<LightPx>>),
        ) {
            lookups.clear();
            relight.clear();
            if relit {
                it.unzip_into_vecs(lookups, relight);
            } else {
                lookups.par_extend(it.map(|x| x.0));
            }
        }
        let out = (&mut map.lookups, &mut map.relight);
        let each = traced.par_iter().zip(pixel.par_iter());
        moved.clear();
        if wind.grid.is_some() {
            moved.resize(traced.len(), [Vec2::ZERO; 2]);
            let it = each
                .zip(moved.par_iter_mut())
                .map(|((tr, &i), m)| run(tr, i, Some(m)));
            collect(it, relit_any, out);
        } else {
            collect(each.map(|(tr, &i)| run(tr, i, None)), relit_any, out);
        }
        // The fringes' edge-field look-ups, as a silhouette's.
        map.fringes.clear();
        map.fringes.par_extend(fringes.par_iter().map(|(j, h)| {
            let i = pixel[*j as usize] as usize;
            edge_view(rays.ray_of(i).dir, h)
        }));
    }

    /// The warp as this render reads it (`None`: none, or the untextured view): periodic
    /// over the surface's wraps, so there is no seam where O_u (or O_v) wraps.
    fn periodic_field(&self) -> Option<crate::animate::fields::Periodic<&dyn DisplacementField>> {
        self.field.filter(|_| !self.untextured).map(|f| {
            crate::animate::fields::over_surface(f, self.surface.wraps(), self.texture.tiles)
        })
    }

    /// Pass 2a's tiling map for a regular pixel (thesis 4.1): the view `dir` at surface
    /// point `sp` (depth scale `sigma`), turned by the vortex there, as the texel ray at
    /// its O and, near a junction of rows with different tile counts, the neighbouring
    /// row's with its weight, to cross-fade in pass 3 — `None` where the map has no
    /// texel. With a warp to displace them next (`displaced`), a hemisphere texture's (s,
    /// t) are the displaced view's, found in 2b ([`LightTexture::map_for_warp`],
    /// [`Wind::moved`]).
    #[inline]
    fn texel_rays(
        &self,
        dir: Vec3,
        sp: &SurfacePoint,
        sigma: f32,
        displaced: bool,
    ) -> Option<(TexelRay, Option<(TexelRay, f32)>)> {
        let tiles = self.texture.tiles;
        let mut d = dir;
        if let Some(v) = self.vortex {
            // Fields are sampled in the surface's field coordinates (O on most).
            let g = sp.f * tiles;
            let a = v.angle(g.x, g.y, self.time);
            if a != 0.0 {
                d = rotate_about(d, sp.n, a);
            }
        }
        let map = |dpdu: Vec3, o: Vec2| {
            if displaced {
                self.texture.map_for_warp(d, dpdu, sp.dpdv, sp.n, o, sigma)
            } else {
                self.texture.map(d, dpdu, sp.dpdv, sp.n, o, sigma)
            }
        };
        let r = map(sp.dpdu, sp.o)?;
        let junction = self.surface.junction(sp.o, tiles).and_then(|j| {
            let r2 = map(sp.dpdu * j.scale, j.o)?;
            Some((r2, j.weight))
        });
        Some((r, junction))
    }

    /// Pass 2a's edge light field look-up for a chord through the fur along `dir` (thesis
    /// 4.4: a silhouette ray's, or the chord a regular ray crossed in front of its surface,
    /// hit `sh`): the view before the wind's shift, from the back-lit field where the key
    /// light (towards `key`, [`TextureRender::key_light`]) is behind the chord and there is one, its UV level (seen by `reach`, which
    /// decides the levels built) and, relit, the light in the edge frame.
    #[allow(clippy::too_many_arguments)]
    fn edge_view(
        &self,
        gr: &Graft,
        (front, back_edge): (&EdgeTexture, Option<&EdgeTexture>),
        key: Vec3,
        footprint: &Footprint,
        reach: Option<&LodReach>,
        dir: Vec3,
        sh: &SilhouetteHit,
    ) -> MappedEdge {
        let back = back_edge.is_some() && key.dot(dir.normalize()) > 0.0;
        let e = if back {
            back_edge.unwrap_or(front)
        } else {
            front
        };
        let view = e.view(dir, sh, gr.mu, gr.mv, self.surface.radius);
        let lod = if self.lod != Lod::Off && gr.relit.is_none() {
            let slab = match (back, gr.back) {
                (true, Some(b)) => b,
                _ => gr.front,
            };
            let x = footprint.edge_lod(dir, sh.p, view.per_world(), slab.counts());
            if let Some(reach) = reach {
                reach.see(if back && gr.back.is_some() { 2 } else { 1 }, x);
            }
            x
        } else {
            0.0
        };
        // Relit: the edge frame (x along the contour, y into the fur, z out),
        // shadowed from the chord's middle.
        let light = gr.relit.is_some().then(|| {
            let mid = (sh.p + sh.q) * 0.5;
            LightPx {
                to_field: super::edge::edge_frame(dir, sh, gr.mu),
                p: mid,
                lit: self.unshadowed(mid, sh.n),
            }
        });
        MappedEdge {
            view,
            back,
            lod,
            light,
        }
    }

    /// Pass 1 for one ray: Table 3, in the object's frame, results back in the world's.
    fn trace(&self, ray: &Ray, graft: Option<&Graft>, hits: Option<Hits>, lateral: f32) -> Traced {
        let pl = self.placement;
        if pl.is_identity() {
            return self.trace_object(ray, graft, hits, lateral);
        }
        match self.trace_object(&pl.ray_to_object(ray), graft, hits, lateral) {
            Traced::Background => Traced::Background,
            // The tiling frame's normal is unit (4.1): the texture's depth scales with the
            // object only through σ.
            Traced::Regular(sp, sigma, f) => {
                Traced::Regular(pl.point_to_world(&sp), sigma * pl.scale, f)
            }
            Traced::Silhouette(h) => Traced::Silhouette(self.hit_to_world(h)),
        }
    }

    /// A silhouette hit in the object's frame moved into the world's.
    fn hit_to_world(&self, h: SilhouetteHit) -> SilhouetteHit {
        let pl = self.placement;
        SilhouetteHit {
            p: pl.position_to_world(h.p),
            q: pl.position_to_world(h.q),
            dpdu: pl.vector_to_world(h.dpdu),
            dpdv: pl.vector_to_world(h.dpdv),
            n: pl.rotate(h.n),
            depth: h.depth * pl.scale,
            height: h.height * pl.scale,
            profile: h.profile.map(|x| x * pl.scale),
            ..h
        }
    }

    /// Table 3 in the object's frame; `hits` are the ray's crossings when already found
    /// (inner surface's nearest, shell's nearest: for a ray that meets the inner surface,
    /// those facing away in front of its hit), else the BVH finds them. A binned inner
    /// hit is refined to within `lateral`·t of the ray ([`Surface::point_near`]). Regular
    /// rays come out without fringes ([`TextureRender::fringe`] finds them).
    fn trace_object(
        &self,
        ray: &Ray,
        graft: Option<&Graft>,
        hits: Option<Hits>,
        lateral: f32,
    ) -> Traced {
        let sigma = |sp: &SurfacePoint| graft.map_or(1.0, |g| g.shell.scale.at(sp.p));
        if let Some((Some((t, tri)), _)) = hits {
            let sp = self.surface.point_near(tri, t, ray, lateral);
            return Traced::Regular(sp, sigma(&sp), NO_FRINGE);
        }
        let Some(g) = graft else {
            // Binned and no inner hit: background; else the BVH's hit, refined exactly.
            return match hits.map_or_else(|| self.surface.hit(ray), |_| None) {
                Some(sp) => Traced::Regular(sp, 1.0, NO_FRINGE),
                None => Traced::Background,
            };
        };
        let classified = match hits {
            Some((inner, shell)) => {
                g.shell
                    .classify_hits(self.surface, ray, inner, &shell, lateral)
            }
            None => g.shell.classify(self.surface, ray),
        };
        match classified {
            Classified::Background => Traced::Background,
            Classified::Regular(sp) => Traced::Regular(sp, g.shell.scale.at(sp.p), NO_FRINGE),
            Classified::Silhouette {
                entry,
                exit,
                overlap,
            } => Traced::Silhouette(self.silhouette_hit(
                g,
                ray,
                &entry,
                exit.as_ref(),
                overlap,
                lateral,
            )),
        }
    }

    /// The fur a regular ray (`ray`, in the world's frame) crossed in front of its surface
    /// and left before it ([`Shell::front_chord`], from the BVH's shell crossings before
    /// its hit at `t`), as a silhouette hit in the world's frame; surface points within
    /// `lateral`·t of the patch's ([`Surface::point_near`]).
    fn fringe(&self, ray: &Ray, g: &Graft, t: f32, lateral: f32) -> Option<SilhouetteHit> {
        let r = self.placement.ray_to_object(ray);
        let near = g.shell.crossings_before(&r, t);
        self.fringe_of(&r, g, &near, t, lateral)
    }

    /// [`TextureRender::fringe`] from the shell's crossings before the hit at `t` found
    /// already (`near`, nearest first, of `r`: the ray in the object's frame).
    pub(super) fn fringe_of(
        &self,
        r: &Ray,
        g: &Graft,
        near: &[Option<(f32, usize)>],
        t: f32,
        lateral: f32,
    ) -> Option<SilhouetteHit> {
        let (entry, exit) = g.shell.front_chord(self.surface, r, near, t, lateral)?;
        let h = self.silhouette_hit(g, r, &entry, Some(&exit), None, lateral);
        Some(if self.placement.is_identity() {
            h
        } else {
            self.hit_to_world(h)
        })
    }

    /// What the edge light field needs of a chord through the shell from `entry` to
    /// `exit` (thesis 4.4): the closest approach's normal, the surface point under the
    /// chord's middle (M_u, the edge frame), the local depth, the ray's heights, and
    /// the part of the chord that runs through two sheets of fur (`overlap`, in t).
    /// Surface points are within `lateral`·t of the patch's ([`Surface::point_near`]).
    fn silhouette_hit(
        &self,
        g: &Graft,
        ray: &Ray,
        entry: &ChordEnd,
        exit: Option<&ChordEnd>,
        overlap: Option<(f32, f32)>,
        lateral: f32,
    ) -> SilhouetteHit {
        let len = ray.dir.length();
        let (q, nq) = match exit {
            Some(x) => (x.p, x.n),
            None => (entry.p, entry.n),
        };
        let mut n = (entry.n + nq).normalize_or(entry.n);
        // The normal at the closest approach is perpendicular to the view.
        let d = ray.dir / len.max(1e-12);
        n = (n - d * n.dot(d)).normalize_or(n);
        // Up from the middle of the chord (the ray's closest approach) to the shell: the
        // surface point under the closest approach gives M_u and the edge's frame, and
        // height = depth − distance (Height mode).
        let mid = (entry.p + q) * 0.5;
        let reach = 3.0 * g.shell.depth * max_scale(g.shell.scale);
        // The pixel's tolerance at the chord's middle.
        let tolerance = lateral * 0.5 * (entry.t + exit.map_or(entry.t, |x| x.t));
        // Walked from the chord's entry ([`Shell::hit_from`]).
        let (under, up, up_tri) = match g.shell.hit_from(
            self.surface,
            &Ray::new(mid, n),
            entry.tri,
            (1e-6, reach),
            tolerance,
        ) {
            Some(x) => (x.inner, x.t, x.tri),
            // No shell above the chord's middle: the ray left one sheet of the shell and
            // entered another (over the teapot's rim, through the handle's loop), so its
            // middle is outside the fur. It still crossed the shell near the entry, at the
            // fur's base height there as far as we know: read the base (opaque) rather
            // than the tips (transparent), which showed the background as cracks.
            None => (
                g.shell.inner_at(self.surface, entry),
                f32::INFINITY,
                entry.tri,
            ),
        };
        let depth = g.shell.depth_at(under.p);
        let height = match g.mv {
            MvMode::Height | MvMode::Visible => (depth - up).clamp(0.0, depth),
            MvMode::Chord(_) => 0.0,
        };
        // Visible mode follows the ray's height along the whole chord: at its quarter
        // points too, since over a crease (the teapot lid's edge) the ray's lowest point
        // is far from the chord's middle.
        let mut profile = [height; 3];
        if g.mv == MvMode::Visible {
            for (k, f) in [(0usize, 0.25f32), (2, 0.75)] {
                let at = entry.p + (q - entry.p) * f;
                // Walked from the middle's crossing: the rays are parallel.
                profile[k] = match g.shell.rise_from(
                    self.surface,
                    &Ray::new(at, n),
                    up_tri,
                    (1e-6, reach),
                    tolerance,
                ) {
                    Some((up, d)) => (d - up).clamp(0.0, depth),
                    None => 0.0,
                };
            }
        }
        SilhouetteHit {
            p: entry.p,
            q,
            o: under.o,
            f: under.f,
            f_axes: under.f_axes,
            dpdu: under.dpdu,
            dpdv: under.dpdv,
            n,
            depth,
            scale: g.shell.scale.at(under.p),
            height,
            profile,
            overlap: match (overlap, exit) {
                (Some((a, b)), Some(x)) if x.t > entry.t => {
                    let f = |t: f32| ((t - entry.t) / (x.t - entry.t)).clamp(0.0, 1.0);
                    [f(a), f(b)]
                }
                _ => [0.0; 2],
            },
        }
    }
}

/// A silhouette ray's hit from its neighbours' on either side (left and right, above and
/// below, or diagonally): their mean, entering the shell at `entry` (the ray's own crossing), where
/// the two agree — the same part of the surface under them (O and F within
/// [`SILHOUETTE_O`], normals within ~10°, depths and scales within 10 %, heights along the
/// chord within a quarter of the depth), neither through two sheets of fur; of several
/// such pairs, the one whose heights agree best (the first on a tie), and which of
/// `pairs` it is. `None` where no pair agrees: the ray is traced.
fn interpolated_silhouette<const N: usize>(
    entry: Vec3,
    pairs: [Option<(&SilhouetteHit, &SilhouetteHit)>; N],
) -> Option<(SilhouetteHit, usize)> {
    if !entry.is_finite() {
        return None;
    }
    let disagreement = |a: &SilhouetteHit, b: &SilhouetteHit| -> Option<f32> {
        let depth = a.depth.max(b.depth);
        let close = |x: Vec2, y: Vec2| (x - y).abs().max_element() < SILHOUETTE_O;
        let heights = (0..3)
            .map(|k| (a.profile[k] - b.profile[k]).abs())
            .fold((a.height - b.height).abs(), f32::max);
        let ok = a.overlap == [0.0; 2]
            && b.overlap == [0.0; 2]
            && close(a.o, b.o)
            && close(a.f, b.f)
            && a.n.dot(b.n) > 0.985
            && (a.depth - b.depth).abs() <= 0.1 * depth
            && (a.scale - b.scale).abs() <= 0.1 * a.scale.max(b.scale)
            && heights <= 0.25 * depth;
        ok.then_some(heights)
    };
    let (k, a, b) = pairs
        .into_iter()
        .enumerate()
        .filter_map(|(k, p)| p.map(|(a, b)| (k, a, b)))
        .filter_map(|(k, a, b)| Some((disagreement(a, b)?, k, a, b)))
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, k, a, b)| (k, a, b))?;
    let mid = |x: Vec3, y: Vec3| (x + y) * 0.5;
    let h = SilhouetteHit {
        p: entry,
        q: entry + mid(a.q - a.p, b.q - b.p),
        o: (a.o + b.o) * 0.5,
        f: (a.f + b.f) * 0.5,
        f_axes: (a.f_axes + b.f_axes) * 0.5,
        dpdu: mid(a.dpdu, b.dpdu),
        dpdv: mid(a.dpdv, b.dpdv),
        n: mid(a.n, b.n).normalize_or(a.n),
        depth: 0.5 * (a.depth + b.depth),
        scale: 0.5 * (a.scale + b.scale),
        height: 0.5 * (a.height + b.height),
        profile: [0, 1, 2].map(|k| 0.5 * (a.profile[k] + b.profile[k])),
        overlap: [0.0; 2],
    };
    Some((h, k))
}

/// The edge textures of `graft`'s front-lit and (when it has one) back-lit edge light
/// fields (thesis 4.4), made once a frame.
fn edge_textures(graft: Option<&Graft>) -> Result<Option<(EdgeTexture, Option<EdgeTexture>)>> {
    graft
        .map(|g| {
            Ok((
                EdgeTexture::new(g.front)?,
                g.back.map(EdgeTexture::new).transpose()?,
            ))
        })
        .transpose()
}

/// How far apart (in O and in F, either axis) two silhouette hits may lie on the surface
/// for the ray between them to take their mean ([`interpolated_silhouette`]): about ten
/// texels of a 128-texel patch tiled 8 times around; a row junction's jump in O, or a wrap,
/// is far more.
const SILHOUETTE_O: f32 = 0.01;

/// The displacement at one frame's time (pass 2b, thesis 3.2): the field's grid over the
/// surface's field coordinates (`None`: no field), the texture it displaces and the edge
/// fields whose silhouettes it shifts.
struct Wind<'a> {
    grid: Option<LazyFieldGrid<'a>>,
    texture: &'a LightTexture,
    edges: Option<(&'a EdgeTexture, Option<&'a EdgeTexture>)>,
}

impl Wind<'_> {
    /// Pass 2b, displace (thesis 3.2), for a frame whose pass 2a was the last frame's
    /// (a fresh 2a displaces as it goes): each traced pixel's (s, t) at this frame's time
    /// into `moved` (left empty without a field: nothing moves).
    fn displace(&self, traced: &[Traced], map: &MapState, moved: &mut Vec<Moved>) {
        moved.clear();
        if self.grid.is_some() {
            moved.par_extend(
                map.lookups
                    .par_iter()
                    .zip(traced.par_iter())
                    .map(|(l, tr)| self.moved(l, tr)),
            );
        }
    }

    /// Where traced pixel `tr`'s look-up `l` (from pass 2a) is moved to in ST.
    #[inline]
    fn moved(&self, l: &Lookup, tr: &Traced) -> Moved {
        let Some(grid) = &self.grid else {
            return [Vec2::ZERO; 2];
        };
        match (l, tr) {
            (Lookup::Edge { view, back, .. }, Traced::Silhouette(sh)) => {
                let v = self.edge(view, *back, sh);
                [Vec2::new(v.s, v.t), Vec2::ZERO]
            }
            (Lookup::Texel { r, junction, .. }, Traced::Regular(sp, ..)) => {
                // Fields are sampled in the surface's field coordinates (O on most).
                let g = sp.f * self.texture.tiles;
                let ds = sp.f_axes * grid.at(g.x, g.y);
                // (2a left a hemisphere texture's (s, t) to this: `map_for_warp`.)
                let mut r = *r;
                self.texture.resolve(&mut r, ds);
                let r2 = junction.map_or(Vec2::ZERO, |(mut r2, _)| {
                    self.texture.resolve(&mut r2, ds);
                    Vec2::new(r2.s, r2.t)
                });
                [Vec2::new(r.s, r.t), r2]
            }
            _ => [Vec2::ZERO; 2],
        }
    }

    /// Edge view `view` (read from the back-lit field when `back`) of silhouette hit `sh`,
    /// shifted with the surface's fur: the wind moves the silhouette's fur with the
    /// surface's, sampled at the same field coordinates and carried into the same tile
    /// axes.
    #[inline]
    fn edge(&self, view: &EdgeView, back: bool, sh: &SilhouetteHit) -> EdgeRay {
        let (Some(g), Some((front, back_edge))) = (&self.grid, self.edges) else {
            return view.ray();
        };
        let tex = if back {
            back_edge.unwrap_or(front)
        } else {
            front
        };
        let tiles = self.texture.tiles;
        let ds = sh.f_axes * g.at(sh.f.x * tiles.x, sh.f.y * tiles.y) * self.texture.st_size();
        tex.shifted(view, sh.dpdu / tiles.x * ds.x + sh.dpdv / tiles.y * ds.y)
    }
}

/// What the footprint of a pixel is measured with (pass 2): the camera's ray
/// differentials and the light texture's sample counts.
struct Footprint<'a> {
    rays: &'a crate::lightfield::view::CameraRays,
    w: usize,
    h: usize,
    eye: Vec3,
    dx: Vec3,
    dy: Vec3,
    counts: Counts,
    /// Per frame, not per pixel: the texture's UV samples per axis, its normalised slab
    /// UV per unit of O ([`LightTexture::uv_scale`], a division), and the footprint the
    /// base level's kernel spans (2^[`LOD_BIAS`] texels).
    texels: Vec2,
    uv_scale: Vec2,
    kernel: f32,
}

impl<'a> Footprint<'a> {
    fn new(
        rays: &'a crate::lightfield::view::CameraRays,
        w: usize,
        h: usize,
        counts: Counts,
        uv_scale: Vec2,
    ) -> Self {
        let (dx, dy) = rays.differentials();
        Footprint {
            rays,
            w,
            h,
            eye: rays.ray(0, 0).origin,
            dx,
            dy,
            counts,
            texels: Vec2::new(counts.nu as f32, counts.nv as f32),
            uv_scale,
            kernel: LOD_BIAS.exp2(),
        }
    }

    /// The tangent-plane steps dP at surface point `sp` of the pixel whose camera ray
    /// points along `dir` (from the eye, where every camera ray starts) to the rays of the
    /// next column and the next row (infinite for a ray parallel to the plane).
    #[inline]
    fn steps_along(&self, dir: Vec3, sp: &SurfacePoint) -> [Vec3; 2] {
        let eye = self.eye;
        // The plane's distance from the eye along N, shared by both neighbours' rays.
        let height = sp.n.dot(sp.p - eye);
        let step = |dd: Vec3| {
            let d1 = dir + dd;
            let dn = sp.n.dot(d1);
            if dn.abs() > 1e-12 {
                eye + d1 * (height / dn) - sp.p
            } else {
                Vec3::splat(f32::INFINITY)
            }
        };
        [step(self.dx), step(self.dy)]
    }

    /// The footprint in UV of the regular pixel whose camera ray points along `dir` (point
    /// `sp`): the neighbouring pixels' rays (ray differentials) met on the tangent plane at
    /// P, into dO by least squares, in normalised slab UV — two vectors, one per screen
    /// axis. The longer one spans `major` texels, the shorter `minor`: a footprint within
    /// the base level's kernel (major ≤ 2^[`LOD_BIAS`]) reads the base once, as without
    /// mip-maps; otherwise n = ⌈major / max(minor, 2)⌉ probes (at most [`MAX_PROBES`])
    /// spaced along the major axis each read level log2(major / n) − bias (anisotropic
    /// filtering as GPUs do it: a stretched footprint — a grazing view, the teapot's
    /// handle — is not blurred across its short side). Returns (level of detail, probes).
    #[inline]
    fn uv(&self, dir: Vec3, sp: &SurfacePoint) -> (f32, Probes) {
        // In normalised slab UV (a synthesised block of patches spans several tiles).
        let (texels, scale) = (self.texels, self.uv_scale);
        let [a, b] = surface_deltas(sp, self.steps_along(dir, sp));
        let (a, b) = (a * scale, b * scale);
        let (la, lb) = ((a * texels).length(), (b * texels).length());
        let (major, minor, axis) = if la >= lb { (la, lb, a) } else { (lb, la, b) };
        if !major.is_finite() {
            // A ray parallel to the tangent plane: the coarsest level.
            return (64.0, Probes::ONE);
        }
        if major <= self.kernel {
            return (log2_of_squared(major * major) - LOD_BIAS, Probes::ONE);
        }
        let n = (major / minor.max(self.kernel))
            .ceil()
            .clamp(1.0, MAX_PROBES as f32);
        let lod = (major / n).log2() - LOD_BIAS;
        (
            lod,
            Probes {
                step: axis / n,
                n: n as u8,
            },
        )
    }

    /// log2 of a silhouette pixel's footprint in the edge field's UV texels (of `counts`):
    /// the pixel's world size at the shell entry `p` times the edge field units per world
    /// unit along the contour and up the fur, the larger of the two (isotropic: measured
    /// against 8×8 samples, the contour's footprint alone scored 0.7–1.7 dB lower).
    fn edge_lod(&self, dir: Vec3, p: Vec3, per_world: Vec2, counts: Counts) -> f32 {
        let dist = (p - self.eye).length() / dir.length().max(1e-12);
        let px = self.dx.length().max(self.dy.length()) * dist;
        let texels = (px * per_world.x * counts.nu as f32).max(px * per_world.y * counts.nv as f32);
        if texels > 0.0 && texels.is_finite() {
            texels.log2() - LOD_BIAS
        } else {
            0.0
        }
    }
}

/// How many pixels ahead (in frame order) pass 3 asks for the taps it will read
/// ([`TextureRender::prefetch`]): the look-up pass 0.93–0.94× as long at 2, 4 or 8 (the
/// demo's still camera at 500², alternating frames in one process), the taps of the
/// quadrilinear kernel being loads from four cameras' images that miss the core's
/// caches.
const PREFETCH_AHEAD: usize = 4;

/// Most look-ups along a stretched footprint (`Probes`).
pub const MAX_PROBES: u8 = 4;

/// Anisotropic filtering: `n` look-ups spaced `step` (in normalised slab UV) apart along
/// a pixel's longest footprint axis, centred on its ray, each at a fixed view direction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Probes {
    step: Vec2,
    n: u8,
}

impl Probes {
    const ONE: Probes = Probes {
        step: Vec2::ZERO,
        n: 1,
    };

    /// The mean of `read` over the probes' rays (`r` itself for one probe). A probe moved
    /// by d in UV keeps the view direction (its ST point moves by d·uv_per_st), and one
    /// that leaves the tile reads the neighbouring tile (u wraps; its ST plane is one
    /// patch along).
    #[inline]
    fn mean(&self, r: &TexelRay, uv_per_st: Vec2, mut read: impl FnMut(&TexelRay) -> Vec4) -> Vec4 {
        if self.n <= 1 {
            return read(r);
        }
        let mut c = Vec4::ZERO;
        for p in 0..self.n {
            let d = self.step * (p as f32 - 0.5 * (self.n - 1) as f32);
            let (u, v) = (r.u + d.x, r.v + d.y);
            let (fu, fv) = (u.floor(), v.floor());
            let q = TexelRay {
                u: u - fu,
                v: v - fv,
                s: r.s + (d.x - fu) * uv_per_st.x,
                t: r.t + (d.y - fv) * uv_per_st.y,
                w: r.w,
            };
            c += read(&q);
        }
        c / self.n as f32
    }
}

/// How many levels finer than its footprint a pixel reads: the quadrilinear kernel spans
/// two texels of the level it reads (a tent of half-width one texel), so a footprint of
/// F texels is filtered by level log2(F) − 1, and footprints up to two texels read the
/// base. Chosen by measurement against 8×8 samples per pixel (`lumitex bench --lod`; 0,
/// ½, 1 and 1½ tried in UV: 1 has the best PSNR near and far).
pub const LOD_BIAS: f32 = 1.0;

/// The default [`TextureRender::refine_px`]: a binned hit is the surface's point once it
/// lies within an eighth of a pixel of its ray. The teapot's tessellation is 0.05–0.75 px
/// from its surface at 500² (the pixel's light texture moves by that much, not more);
/// its curved triangles (quadratic, through the patch's edge middles) are within 0.05 px,
/// so ~89 % of its regular pixels take the curved triangle's point and interpolated frame
/// (no patch evaluation, [`Surface::point_near`]); the rest, on the poles and the knob,
/// refine on the patch, where Newton's first step brings nearly every pixel within this
/// (two evaluations instead of three, or one where the tessellation is close).
pub const REFINE_PX: f32 = 0.125;

/// ½·log2 of a squared footprint: 0 for none, at most 64 (∞ and NaN — a ray parallel
/// to the tangent plane — read the coarsest level).
#[inline]
fn log2_of_squared(x2: f32) -> f32 {
    if x2 > 0.0 {
        (0.5 * x2.log2()).min(64.0)
    } else if x2.is_nan() {
        64.0
    } else {
        0.0
    }
}

/// dO for the two surface displacements `dp` in the tangent plane (a pixel's steps to
/// the next column and row): least squares on dP/dO_u, dP/dO_v (pbrt's ray
/// differentials), their normal equations formed once for both.
#[inline]
fn surface_deltas(sp: &SurfacePoint, dp: [Vec3; 2]) -> [Vec2; 2] {
    let (a, b) = (sp.dpdu, sp.dpdv);
    let (aa, ab, bb) = (a.dot(a), a.dot(b), b.dot(b));
    let det = aa * bb - ab * ab;
    if det.abs() < 1e-30 {
        return [Vec2::splat(f32::INFINITY); 2];
    }
    let delta = |dp: Vec3| {
        let (ra, rb) = (a.dot(dp), b.dot(dp));
        Vec2::new(bb * ra - ab * rb, aa * rb - ab * ra) / det
    };
    [delta(dp[0]), delta(dp[1])]
}

impl TextureRender<'_> {
    /// Pass 3 for a baked light texture: the texel of ray `r`, seam-filtered (4.2), in
    /// `probes` along a stretched footprint, from the base alone (no pyramid, or a
    /// footprint within the base: the look-up without mip-maps) or blending the levels
    /// its footprint `lod` reaches ([`Pyramid::read`]; above the base at the ray's
    /// direction, [`seams::Sheared`]).
    #[inline]
    fn texel(
        &self,
        levels: Option<&Pyramid>,
        lod: Vec2,
        probes: Probes,
        r: &TexelRay,
        wrap: bool,
        uv_per_st: Vec2,
    ) -> Vec4 {
        let read = |slab: &Slab, shear: Option<Vec2>| {
            probes.mean(r, uv_per_st, |q| match shear {
                None => seams::filtered(slab, q, self.seam_width, wrap, uv_per_st, self.filter),
                Some(shear) => seams::filtered(
                    &seams::Sheared { slab, shear },
                    q,
                    self.seam_width,
                    wrap,
                    uv_per_st,
                    self.filter,
                ),
            })
        };
        match levels {
            Some(p) => p.read(lod, |l, shear| read(p.level(l), shear)),
            None => read(self.slab, None),
        }
    }

    /// Pass 3 for a relightable light texture: the captures mixed for pixel light `lp`
    /// ([`Mix`]), read like [`Self::texel`] — from the base, or blending the levels of
    /// every capture its footprint `lod` reaches, in `probes` along a stretched one.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn relit_texel(
        &self,
        rl: &Relit,
        lp: &LightPx,
        levels: Option<&RelitPyramids>,
        lod: Vec2,
        probes: Probes,
        r: &TexelRay,
        wrap: bool,
        uv_per_st: Vec2,
    ) -> Vec4 {
        let mix = self.mix(rl, lp);
        let read = |m: MixedSlabs| {
            probes.mean(r, uv_per_st, |q| {
                seams::filtered(&m, q, self.seam_width, wrap, uv_per_st, self.filter)
            })
        };
        let c = match levels {
            Some((amb, lit)) => amb.read(lod, |l, shear| {
                let m = mix.slabs_of(amb.level(l), |k| lit[k].level(l));
                read(match shear {
                    Some(k) => m.sheared(k),
                    None => m,
                })
            }),
            None => read(mix.slabs(rl)),
        };
        crate::relight::clamp(c)
    }

    /// log2 of regular pixel `i`'s footprint in ST texels: how far its view's ST offset
    /// ([`LightTexture::offset_of`]: the direction as the field resolves it, grazing
    /// clamp, warp and vortex included) moves to a neighbouring pixel that continues the
    /// same surface (the next pixel, else the previous; only the camera's own change at
    /// this point when neither does), the larger of the two screen axes. It reads the
    /// neighbours' transformed rays, so pass 3 computes it.
    fn st_lod(&self, f: &Footprint, i: usize, pixels: &PixelState) -> f32 {
        let c = f.counts;
        let st_texels = Vec2::new(c.ns as f32, c.nt as f32);
        let at = |j: usize| -> Option<(TexelRay, &SurfacePoint, f32)> {
            match pixels.at(j)? {
                (Traced::Regular(q, qs, _), Lookup::Texel { r, .. }) => Some((r, q, *qs)),
                _ => None,
            }
        };
        let Some((r, sp, sigma)) = at(i) else {
            return 0.0;
        };
        let own = self.texture.offset_of(&r);
        let (px, py) = f.rays.pixel_of(i);
        // The pixel's camera ray, once: its footprint and (below) the camera's own change.
        let dir = f.rays.ray(px, py).dir;
        let (x, y) = (px as usize, py as usize);
        let mut st2 = 0.0f32;
        for (axis, dp) in f.steps_along(dir, sp).into_iter().enumerate() {
            let (ahead, behind) = if axis == 0 {
                ((x + 1 < f.w).then(|| i + 1), (x > 0).then(|| i - 1))
            } else {
                ((y + 1 < f.h).then(|| i + f.w), (y > 0).then(|| i - f.w))
            };
            let reach = 0.5 * dp.length() + 1e-6;
            let mut d2 = None;
            for (j, sign) in [(ahead, 1.0f32), (behind, -1.0)] {
                let Some((rj, q, _)) = j.and_then(at) else {
                    continue;
                };
                if (q.p - (sp.p + dp * sign)).length() <= reach {
                    d2 = Some(((self.texture.offset_of(&rj) - own) * st_texels).length_squared());
                    break;
                }
            }
            let d2 = d2.unwrap_or_else(|| {
                // The camera's own change: the next pixel's ray at this point.
                let dd = if axis == 0 { f.dx } else { f.dy };
                let map = |d: Vec3| self.texture.map(d, sp.dpdu, sp.dpdv, sp.n, sp.o, sigma);
                match (map(dir), map(dir + dd)) {
                    (Some(a), Some(b)) => {
                        ((self.texture.offset_of(&b) - self.texture.offset_of(&a)) * st_texels)
                            .length_squared()
                    }
                    _ => 0.0,
                }
            });
            st2 = st2.max(d2);
        }
        log2_of_squared(st2) - LOD_BIAS
    }

    /// The pyramids of the light texture and of the front and back edge fields that this
    /// frame's look-ups reach into (`None` where no pixel's UV footprint exceeds a texel),
    /// built before pass 3 so its parallel loop only reads: UV levels up to the largest
    /// footprint pass 2 saw (`reach`: texture, front, back edge) and, for [`Lod::Full`],
    /// every ST level (the ST footprint is known only in pass 3).
    fn pyramids<'s>(&'s self, reach: &LodReach, graft: Option<&'s Graft<'s>>) -> Pyramids<'s> {
        if self.lod == Lod::Off || self.untextured || self.show_classes {
            return ((None, None), (None, None));
        }
        let [uv, front, back] = reach.get();
        let up = |x: f32| x.ceil().clamp(0.0, 255.0) as u8;
        let upto = Level {
            uv: up(uv),
            st: if self.lod == Lod::Full { u8::MAX } else { 0 },
        };
        let needed = reach.any_texel() && (uv > 0.0 || self.lod == Lod::Full);
        let tex = (needed && self.relit.is_none()).then(|| Pyramid::new(self.slab, upto));
        // A relightable texture: every capture's levels (each read through the mix).
        let relit = self.relit.as_ref().filter(|_| needed).map(|rl| {
            (
                Pyramid::new(rl.ambient, upto),
                rl.lit
                    .iter()
                    .map(|s| Pyramid::new(s, upto))
                    .collect::<Vec<_>>(),
            )
        });
        let edge = |slab: &'s Slab, uv: f32| {
            (uv > 0.0).then(|| Pyramid::new(slab, Level { uv: up(uv), st: 0 }))
        };
        let edges = match graft {
            Some(g) if g.relit.is_none() => match g.back {
                Some(b) => (edge(g.front, front), edge(b, back)),
                // A back-lit pixel without a back-lit field reads the front one.
                None => (edge(g.front, front.max(back)), None),
            },
            _ => (None, None),
        };
        ((tex, relit), edges)
    }
}

/// The pyramids of a frame: the light texture's (baked, or every capture of a relightable
/// one: ambient and lit), and the front and back edge fields'.
type Pyramids<'s> = (
    (Option<Pyramid<'s>>, Option<RelitPyramids<'s>>),
    (Option<Pyramid<'s>>, Option<Pyramid<'s>>),
);

/// The levels of a relightable texture's ambient capture and of each lit capture.
type RelitPyramids<'s> = (Pyramid<'s>, Vec<Pyramid<'s>>);

/// The largest UV level of detail pass 2 met for the light texture and the front and back
/// edge fields (f32 bits in atomics: non-negative floats order as their bits), and
/// whether any pixel reads the light texture.
#[derive(Default)]
struct LodReach {
    max: [std::sync::atomic::AtomicU32; 3],
    texel: std::sync::atomic::AtomicBool,
}

impl LodReach {
    #[inline]
    fn see(&self, k: usize, lod: f32) {
        use std::sync::atomic::Ordering::Relaxed;
        // Loads first: a store per pixel would bounce the cache line between cores.
        if k == 0 && !self.texel.load(Relaxed) {
            self.texel.store(true, Relaxed);
        }
        if lod > 0.0 {
            let bits = lod.min(255.0).to_bits();
            if bits > self.max[k].load(Relaxed) {
                self.max[k].fetch_max(bits, Relaxed);
            }
        }
    }
    fn get(&self) -> [f32; 3] {
        self.max
            .each_ref()
            .map(|m| f32::from_bits(m.load(std::sync::atomic::Ordering::Relaxed)))
    }
    fn any_texel(&self) -> bool {
        self.texel.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// The largest value a scale map takes.
fn max_scale(m: crate::surface::ScaleMap) -> f32 {
    match m {
        crate::surface::ScaleMap::Constant => 1.0,
        crate::surface::ScaleMap::Noise { amount, .. } => 1.0 + amount * 0.5,
    }
}

/// Blue (small) → white (1) → red (large) for a varying scale map; white when constant.
fn scale_tint(m: crate::surface::ScaleMap, sigma: f32) -> Vec3 {
    match m {
        crate::surface::ScaleMap::Constant => Vec3::ONE,
        crate::surface::ScaleMap::Noise { amount, .. } => {
            let x = ((sigma - 1.0) / (amount * 0.5).max(1e-6)).clamp(-1.0, 1.0);
            if x < 0.0 {
                Vec3::ONE.lerp(Vec3::new(0.15, 0.3, 1.0), -x)
            } else {
                Vec3::ONE.lerp(Vec3::new(1.0, 0.2, 0.1), x)
            }
        }
    }
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    #[test]
    fn lod_names_parse_back() {
        for l in [super::Lod::Off, super::Lod::On, super::Lod::Full] {
            assert_eq!(l.name().parse::<super::Lod>().unwrap(), l);
        }
    }

    use super::*;

    #[test]
    fn frames_are_right_handed_and_outward() {
        for name in ["plane", "sheet", "sphere", "torus", "hat", "teapot"] {
            let s = Surface::named(name).unwrap();
            let mut seen = 0;
            for (o, d) in [
                (Vec3::new(0.3, 5.0, 0.2), Vec3::new(-0.05, -1.0, 0.02)),
                (Vec3::new(3.0, 1.5, 4.0), Vec3::new(-3.0, -1.0, -4.0)),
                (Vec3::new(-4.0, 0.4, 1.5), Vec3::new(4.0, 0.1, -1.5)),
                (Vec3::new(0.2, 0.2, 4.0), Vec3::new(-0.05, 0.0, -1.0)),
                (Vec3::new(1.1, 5.0, 0.8), Vec3::new(-0.2, -1.0, -0.1)),
                (Vec3::new(3.0, 0.5, 0.0), Vec3::new(-1.0, -0.15, 0.1)),
                (Vec3::new(0.7, 3.0, 0.1), Vec3::new(0.0, -1.0, 0.0)),
            ] {
                let Some(p) = s.hit(&Ray::new(o, d)) else {
                    continue;
                };
                seen += 1;
                let n = p.dpdu.cross(p.dpdv).normalize();
                assert!(
                    n.dot(p.n) > 0.9,
                    "{name}: frame not right-handed with N at {}: {n} vs {}",
                    p.p,
                    p.n
                );
                // Closed surfaces are seen from outside (plane and sheet have two sides).
                assert!(
                    p.n.dot(d) < 0.0 || matches!(name, "plane" | "sheet"),
                    "{name}: normal faces away from the viewer at {}",
                    p.p
                );
                assert!(
                    (0.0..=1.0).contains(&p.o.x) && (0.0..=1.0).contains(&p.o.y),
                    "{name}: {:?}",
                    p.o
                );
            }
            assert!(seen >= 2, "{name}: only {seen} rays hit");
        }
    }

    #[test]
    fn sphere_derivatives_match_finite_differences() {
        let s = Surface::named("sphere").unwrap();
        let a = s
            .hit(&Ray::new(
                Vec3::new(3.0, 0.6, 2.0),
                Vec3::new(-3.0, -0.6, -2.0),
            ))
            .unwrap();
        // Step along O_u by re-aiming at the point rotated about y by 2π·h.
        let h = 1e-3f32;
        let ang = -std::f32::consts::TAU * h;
        let q = Vec3::new(
            a.p.x * ang.cos() - a.p.z * ang.sin(),
            a.p.y,
            a.p.x * ang.sin() + a.p.z * ang.cos(),
        );
        let b = s.hit(&Ray::new(q * 3.0, -q)).unwrap();
        let du = b.o.x - a.o.x;
        assert!(
            ((b.p - a.p) / du - a.dpdu).length() < 0.05 * a.dpdu.length(),
            "{} vs {}",
            (b.p - a.p) / du,
            a.dpdu
        );
    }

    #[test]
    fn probes_keep_the_direction_and_wrap_into_the_next_tile() {
        let r = TexelRay {
            u: 0.9,
            v: 0.5,
            s: 0.6,
            t: 0.4,
            w: Vec3::NEG_Z,
        };
        let k = Vec2::splat(0.5);
        let p = Probes {
            step: Vec2::new(0.5, 0.1),
            n: 2,
        };
        let mut seen = Vec::new();
        let mean = p.mean(&r, k, |q| {
            seen.push(*q);
            Vec4::splat(q.u)
        });
        // Offsets ∓½ step: u 0.65 (s moves back by 0.25·k), and 1.15 → 0.15 in the next
        // tile, whose ST plane is one patch along: s + (0.25 − 1)·k.
        assert_eq!(seen.len(), 2);
        assert!((seen[0].u - 0.65).abs() < 1e-6 && (seen[0].s - (0.6 - 0.125)).abs() < 1e-6);
        assert!((seen[0].v - 0.45).abs() < 1e-6 && (seen[0].t - (0.4 - 0.025)).abs() < 1e-6);
        assert!((seen[1].u - 0.15).abs() < 1e-6 && (seen[1].s - (0.6 - 0.375)).abs() < 1e-6);
        assert!((mean.x - 0.4).abs() < 1e-6);
        // One probe reads the ray itself.
        let mut one = Vec::new();
        Probes::ONE.mean(&r, k, |q| {
            one.push(*q);
            Vec4::ZERO
        });
        assert_eq!(one, vec![r]);
    }

    #[test]
    fn stats_json_has_the_table_5_fields() {
        let s = FrameStats {
            regular: 3,
            fringe: 2,
            seam_ratio: Some(1.5),
            wrap_seam_ratio: Some(1.25),
            ..FrameStats::default()
        };
        let j = s.to_json(Some(7));
        for k in [
            "\"frame\":7",
            "\"trace_ms\":",
            "\"transform_ms\":",
            "\"lookup_ms\":",
            "\"total_ms\":",
            "\"regular\":3",
            "\"silhouette\":0",
            "\"background\":0",
            "\"fringe\":2",
            "\"seam_ratio\":1.5",
            "\"wrap_seam_ratio\":1.25",
        ] {
            assert!(j.contains(k), "{j} lacks {k}");
        }
    }
}
