//! Procedural patches (thesis 3.1.1, Fig 3.3; 5.1): fur as "a randomized array of cones
//! … arranged according a regular grid which has been subjected to a bivariate Gaussian
//! jitter displacement", woven wicker, grass — each periodic in u and v (hairs near one
//! edge wrap to the other, so tiles join without seams), built in the patch's tangent
//! space: x along u, y along v, z along the normal, the skin at z = 0 over [0, 1]².

use glam::{Vec2, Vec3};

use crate::author::noise::LatticeNoise;
use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::trace::shade::bake_strands;
use crate::trace::{
    Colour, ColourSpline, Cone, Light, Material, Opacity, SceneBuilder, Shader, Shape,
};

/// Bumped whenever what a patch captures changes for the same parameters (it enters the
/// scene cache's keys, so cached light fields of an older generation are re-authored).
/// 2: the fur edge strip is shadowed by the fur around it, and its front-lit variant is
/// lit by the texture's own light turned to the viewer's side. 3: the strip stands on
/// its skin. 4: cone hits are exact at thin tips from far ray origins (`trace::shape`;
/// tips had been met up to twice as wide as they are). 5: the fur's shadow map is built
/// on columns along the light (`trace::shadowmap`).
pub const GENERATION: u32 = 5;

/// Parses a number for `key` and checks it lies in [lo, hi].
fn num(key: &str, v: &str, lo: f32, hi: f32) -> Result<f32> {
    let x: f32 = v
        .trim()
        .parse()
        .map_err(|_| Error::param(key, format!("'{v}' is not a number")))?;
    if !x.is_finite() || x < lo || x > hi {
        return Err(Error::param(key, format!("{x} is outside {lo}..={hi}")));
    }
    Ok(x)
}

fn colour(key: &str, v: &str) -> Result<Vec3> {
    let c: Vec<f32> = v
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| Error::param(key, format!("'{v}' is not R,G,B")))?;
    match c[..] {
        [r, g, b] if c.iter().all(|x| (0.0..=1.0).contains(x)) => {
            Ok(Vec3::new(r, g, b).map(crate::color::srgb_to_linear))
        }
        _ => Err(Error::param(
            key,
            format!("'{v}' is not three numbers R,G,B in 0..1 (sRGB)"),
        )),
    }
}

/// Lighting of a patch capture (the thesis's light fields are lit once, when captured).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction towards the key light (tangent space).
    pub to_light: Vec3,
    pub intensity: f32,
    pub ambient: f32,
    pub shadows: bool,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            to_light: Vec3::new(0.35, 0.45, 1.0).normalize(),
            intensity: 1.3,
            ambient: 0.4,
            shadows: true,
        }
    }
}

impl Lighting {
    fn apply(&self, b: &mut SceneBuilder) {
        b.lights.push(Light::Distant {
            to_light: self.to_light,
            colour: Vec3::splat(self.intensity),
        });
        b.ambient = Vec3::splat(self.ambient);
    }
}

/// Parameters of the procedural fur patch (defaults give the thesis's look, Fig 3.3).
#[derive(Clone, Debug, PartialEq)]
pub struct FurParams {
    /// Hairs per unit along u and v (the grid before jitter).
    pub density: f32,
    /// Standard deviation of the Gaussian jitter, in grid cells.
    pub jitter: f32,
    /// Mean hair length (patch units) and its relative variation.
    pub length: f32,
    pub length_var: f32,
    /// Base radius of a cone and its relative variation.
    pub radius: f32,
    pub radius_var: f32,
    /// Mean tilt from the normal (degrees), its variation, and the combing direction
    /// (degrees from +u) with its spread.
    pub tilt: f32,
    pub tilt_var: f32,
    pub comb: f32,
    pub comb_var: f32,
    /// Colours at the root, middle and tip (sRGB), indexed by flame turbulence.
    pub root: Vec3,
    pub mid: Vec3,
    pub tip: Vec3,
    pub skin: Vec3,
    /// Opacity at the root and at the tip.
    pub root_opacity: f32,
    pub tip_opacity: f32,
    pub seed: u64,
    /// Wrap hairs across the patch edges (tiles join without seams).
    pub periodic: bool,
}

impl Default for FurParams {
    fn default() -> Self {
        let c = |r: f32, g: f32, b: f32| Vec3::new(r, g, b).map(crate::color::srgb_to_linear);
        FurParams {
            density: 40.0,
            jitter: 0.35,
            length: 0.14,
            length_var: 0.25,
            radius: 0.011,
            radius_var: 0.2,
            tilt: 22.0,
            tilt_var: 10.0,
            comb: 0.0,
            comb_var: 35.0,
            root: c(0.20, 0.11, 0.05),
            mid: c(0.50, 0.32, 0.16),
            tip: c(0.85, 0.70, 0.48),
            skin: c(0.24, 0.14, 0.07),
            root_opacity: 1.0,
            tip_opacity: 0.35,
            seed: 1,
            periodic: true,
        }
    }
}

impl FurParams {
    /// The names `set` accepts.
    pub const KEYS: &'static [&'static str] = &[
        "density",
        "jitter",
        "length",
        "length_var",
        "radius",
        "radius_var",
        "tilt",
        "tilt_var",
        "comb",
        "comb_var",
        "root",
        "mid",
        "tip",
        "skin",
        "root_opacity",
        "tip_opacity",
        "seed",
        "periodic",
    ];

    /// Sets one parameter from text (`--set key=value`), checking its range.
    pub fn set(&mut self, key: &str, v: &str) -> Result<()> {
        match key {
            "density" => self.density = num(key, v, 1.0, 400.0)?,
            "jitter" => self.jitter = num(key, v, 0.0, 2.0)?,
            "length" => self.length = num(key, v, 0.001, 1.0)?,
            "length_var" => self.length_var = num(key, v, 0.0, 0.9)?,
            "radius" => self.radius = num(key, v, 1e-4, 0.2)?,
            "radius_var" => self.radius_var = num(key, v, 0.0, 0.9)?,
            "tilt" => self.tilt = num(key, v, 0.0, 80.0)?,
            "tilt_var" => self.tilt_var = num(key, v, 0.0, 45.0)?,
            "comb" => self.comb = num(key, v, -360.0, 360.0)?,
            "comb_var" => self.comb_var = num(key, v, 0.0, 180.0)?,
            "root" => self.root = colour(key, v)?,
            "mid" => self.mid = colour(key, v)?,
            "tip" => self.tip = colour(key, v)?,
            "skin" => self.skin = colour(key, v)?,
            "root_opacity" => self.root_opacity = num(key, v, 0.0, 1.0)?,
            "tip_opacity" => self.tip_opacity = num(key, v, 0.0, 1.0)?,
            "seed" => self.seed = num(key, v, 0.0, 1e9)? as u64,
            "periodic" => {
                self.periodic = match v {
                    "true" | "1" => true,
                    "false" | "0" => false,
                    _ => return Err(Error::param(key, format!("'{v}' is not true or false"))),
                }
            }
            _ => {
                return Err(Error::param(
                    key,
                    format!("unknown fur parameter (known: {})", Self::KEYS.join(", ")),
                ))
            }
        }
        Ok(())
    }

    /// Highest point of any hair (its z extent).
    pub fn top(&self) -> f32 {
        self.length * (1.0 + self.length_var)
    }

    /// Every parameter as `key=value` in [`FurParams::KEYS`] order, the syntax `set` (and
    /// `--set`) reads back.
    pub fn describe(&self) -> String {
        [
            format!("density={}", self.density),
            format!("jitter={}", self.jitter),
            format!("length={}", self.length),
            format!("length_var={}", self.length_var),
            format!("radius={}", self.radius),
            format!("radius_var={}", self.radius_var),
            format!("tilt={}", self.tilt),
            format!("tilt_var={}", self.tilt_var),
            format!("comb={}", self.comb),
            format!("comb_var={}", self.comb_var),
            format!("root={}", srgb_text(self.root)),
            format!("mid={}", srgb_text(self.mid)),
            format!("tip={}", srgb_text(self.tip)),
            format!("skin={}", srgb_text(self.skin)),
            format!("root_opacity={}", self.root_opacity),
            format!("tip_opacity={}", self.tip_opacity),
            format!("seed={}", self.seed),
            format!("periodic={}", self.periodic),
        ]
        .join(" ")
    }
}

/// A linear colour as the sRGB `R,G,B` text `colour` parses (4 decimals).
fn srgb_text(c: Vec3) -> String {
    let s = c.map(crate::color::linear_to_srgb);
    format!("{:.4},{:.4},{:.4}", s.x, s.y, s.z)
}

/// Standard normal pair (Box–Muller).
fn gaussian(rng: &mut Rng) -> Vec2 {
    let u1 = rng.next_f32().max(1e-7);
    let u2 = rng.next_f32();
    let r = (-2.0 * u1.ln()).sqrt();
    let a = std::f32::consts::TAU * u2;
    Vec2::new(r * a.cos(), r * a.sin())
}

/// One hair: base point, top point, base radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hair {
    pub base: Vec3,
    pub top: Vec3,
    pub radius: f32,
}

/// The hairs of a fur patch over [0, 1)², before wrapping: one per grid cell, jittered,
/// each with its own length, radius and tilt drawn from a generator keyed by the seed and
/// the cell, so the patch is the same on any thread count.
pub fn fur_hairs(p: &FurParams) -> Vec<Hair> {
    let n = p.density.round().max(1.0) as u32;
    let cell = 1.0 / n as f32;
    let mut hairs = Vec::with_capacity((n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let mut rng = Rng::keyed(p.seed, 0x4841_4952, (j * n + i) as u64);
            let g = gaussian(&mut rng) * (p.jitter * cell);
            let base = Vec2::new((i as f32 + 0.5) * cell + g.x, (j as f32 + 0.5) * cell + g.y)
                .map(|c| c.rem_euclid(1.0));
            let len = p.length * (1.0 + p.length_var * (2.0 * rng.next_f32() - 1.0));
            let radius = p.radius * (1.0 + p.radius_var * (2.0 * rng.next_f32() - 1.0));
            let tilt = (p.tilt + p.tilt_var * gaussian(&mut rng).x)
                .clamp(0.0, 85.0)
                .to_radians();
            let comb = (p.comb + p.comb_var * gaussian(&mut rng).y).to_radians();
            let dir = Vec3::new(tilt.sin() * comb.cos(), tilt.sin() * comb.sin(), tilt.cos());
            let b3 = base.extend(0.0);
            hairs.push(Hair {
                base: b3,
                top: b3 + dir * len,
                radius,
            });
        }
    }
    hairs
}

/// Copies of items shifted by whole periods so that everything within `margin` of the
/// unit square is present (periodic wrap): `at` gives an item's reach (min, max) in x, y.
fn wrap_offsets(lo: Vec2, hi: Vec2, margin: f32) -> Vec<Vec2> {
    let mut out = Vec::new();
    // An item reaches at most one period out of its cell by itself.
    let k = margin.ceil() as i32 + 1;
    for dy in -k..=k {
        for dx in -k..=k {
            let o = Vec2::new(dx as f32, dy as f32);
            let (a, b) = (lo + o, hi + o);
            if b.x >= -margin && a.x <= 1.0 + margin && b.y >= -margin && a.y <= 1.0 + margin {
                out.push(o);
            }
        }
    }
    out
}

/// How far outside the unit square geometry must exist for captures: oblique rays
/// travel `slope` sideways per unit of height through fur of height `top`.
pub fn wrap_margin(top: f32, slope: f32) -> f32 {
    top * slope + 0.05
}

fn hair_material(p: &FurParams) -> Material {
    let noise = Box::new(LatticeNoise::new(p.seed ^ 0xF1A3E));
    Material {
        shader: Shader::Hair {
            ka: 0.3,
            kd: 0.75,
            ks: 0.22,
            exponent: 40.0,
        },
        colour: Colour::Flame {
            spline: ColourSpline(vec![p.root, p.mid, p.tip]),
            noise: noise.clone(),
            frequency: 7.0,
            strength: 0.8,
        },
        opacity: Opacity::Hair {
            base: p.root_opacity,
            tip: p.tip_opacity,
            power: 1.5,
            noise,
            strength: 0.25,
        },
        specular: Vec3::new(0.9, 0.85, 0.75),
    }
}

/// Adds the hairs (wrapped when periodic) to a scene; `keep` filters hair bases. The
/// hairs' flame colour and opacity are baked along each hair ([`bake_strands`]).
fn add_hairs(b: &mut SceneBuilder, p: &FurParams, margin: f32, keep: impl Fn(Vec3) -> bool) {
    add_hairs_split(b, p, margin, keep, false)
}

/// [`add_hairs`]; with `casters`, the hairs `keep` rejects are added as shadow casters.
fn add_hairs_split(
    b: &mut SceneBuilder,
    p: &FurParams,
    margin: f32,
    keep: impl Fn(Vec3) -> bool,
    casters: bool,
) {
    let hairs = fur_hairs(p);
    let axes: Vec<(Vec3, Vec3)> = hairs.iter().map(|h| (h.base, h.top)).collect();
    let m = b.material(bake_strands(&hair_material(p), &axes));
    for (k, h) in hairs.iter().enumerate() {
        let lo = h.base.min(h.top).truncate() - Vec2::splat(h.radius);
        let hi = h.base.max(h.top).truncate() + Vec2::splat(h.radius);
        let offsets = if p.periodic {
            wrap_offsets(lo, hi, margin)
        } else {
            vec![Vec2::ZERO]
        };
        for o in offsets {
            let d = o.extend(0.0);
            let cone = Shape::Cone(Cone::new(h.base + d, h.top + d, h.radius, 0.0, false));
            if keep(h.base + d) {
                b.add(cone, m, k as u32);
            } else if casters {
                b.add_shadow_caster(cone, m, k as u32);
            }
        }
    }
}

/// How many copies of a periodic patch's strands a scene holds.
#[derive(Clone, Copy, Debug)]
enum Copies {
    /// Everything within `margin` of the unit square, shifted by whole periods (authoring:
    /// oblique capture rays must see the neighbouring tiles' strands).
    Wrapped(f32),
    /// Every strand once, rooted in [0, 1)² (the reference renderer grows each tile's
    /// strands over the surface, so neighbours supply what leans across a tile edge).
    OnePeriod,
}

impl Copies {
    fn margin(self) -> f32 {
        match self {
            Copies::Wrapped(m) => m,
            Copies::OnePeriod => 0.0,
        }
    }
}

/// One period of a patch's geometry, in its tangent space, for growing over a surface
/// (the reference renderer): its strands (cones), each once, and the material of its
/// floor (the skin, soil or backing quad), which the surface itself stands in for.
pub struct PatchPrimitives {
    pub strands: SceneBuilder,
    pub floor: Option<Material>,
}

/// [`PatchPrimitives`] of a fur, wicker or grass patch lit by `light`.
pub fn one_period(kind: &crate::author::request::PatchKind, light: &Lighting) -> PatchPrimitives {
    use crate::author::request::PatchKind;
    let mut b = match kind {
        PatchKind::Fur(p) | PatchKind::FurEdge { fur: p, .. } => {
            let mut q = p.clone();
            q.periodic = false;
            fur_scene(&q, light, 0.0)
        }
        PatchKind::Wicker(p) => wicker_copies(p, light, Copies::OnePeriod),
        PatchKind::Grass(p) => grass_copies(p, light, Copies::OnePeriod),
    };
    let floor = b
        .prims
        .iter()
        .find(|q| matches!(q.shape, Shape::Quad { .. }))
        .map(|q| b.materials[q.material as usize].clone());
    b.prims.retain(|q| matches!(q.shape, Shape::Cone(_)));
    PatchPrimitives { strands: b, floor }
}

/// The fur patch as a scene (thesis Fig 3.3): cones over a skin plane, lit.
pub fn fur_scene(p: &FurParams, light: &Lighting, margin: f32) -> SceneBuilder {
    let mut b = SceneBuilder::default();
    light.apply(&mut b);
    let skin = b.material(Material::matte(p.skin));
    let (lo, size) = if p.periodic {
        (-margin, 1.0 + 2.0 * margin)
    } else {
        (0.0, 1.0)
    };
    b.add(
        Shape::Quad {
            origin: Vec3::new(lo, lo, 0.0),
            edge_a: Vec3::X * size,
            edge_b: Vec3::Y * size,
        },
        skin,
        u32::MAX,
    );
    add_hairs(&mut b, p, margin, |_| true);
    b
}

/// The hairs of a strip of the patch seen edge-on, for the edge light field (4.4):
/// only hairs rooted within `depth` of the edge y = 0 are seen, over the skin under them;
/// the rest of the periodic patch around it casts shadows only, as the fur around a silhouette does in
/// the world (without them the strip was lit as if alone: measured against the reference
/// renderer, its fringe was brighter than the fur it continues).
pub fn fur_edge_scene(p: &FurParams, light: &Lighting, depth: f32, margin: f32) -> SceneBuilder {
    let mut b = SceneBuilder::default();
    light.apply(&mut b);
    {
        // The skin under the strip: rays to the roots from cameras above them pass below
        // the roots, where the surface is in the world (without it the base row was
        // partly transparent, 64–82 % opaque: the white line under Fig 4.10's strip).
        let skin = b.material(Material::matte(p.skin));
        b.add(
            Shape::Quad {
                origin: Vec3::new(-margin, 0.0, 0.0),
                edge_a: Vec3::X * (1.0 + 2.0 * margin),
                edge_b: Vec3::Y * depth,
            },
            skin,
            u32::MAX,
        );
    }
    add_hairs_split(
        &mut b,
        p,
        margin,
        |base| base.y >= 0.0 && base.y <= depth && base.x >= -margin && base.x <= 1.0 + margin,
        true,
    );
    b
}

/// Parameters of the woven wicker patch (thesis Fig 5.1).
#[derive(Clone, Debug, PartialEq)]
pub struct WickerParams {
    /// Strands per unit in each direction (even, so the weave repeats over the patch).
    pub strands: u32,
    pub radius: f32,
    /// Height of the over-under wave.
    pub wave: f32,
    pub colour: Vec3,
    pub seed: u64,
}

impl Default for WickerParams {
    fn default() -> Self {
        WickerParams {
            strands: 6,
            radius: 0.045,
            wave: 0.035,
            colour: Vec3::new(0.78, 0.6, 0.33).map(crate::color::srgb_to_linear),
            seed: 1,
        }
    }
}

impl WickerParams {
    pub const KEYS: &'static [&'static str] = &["strands", "radius", "wave", "colour", "seed"];
    /// Every parameter as `key=value` (the syntax `set` reads back).
    pub fn describe(&self) -> String {
        format!(
            "strands={} radius={} wave={} colour={} seed={}",
            self.strands,
            self.radius,
            self.wave,
            srgb_text(self.colour),
            self.seed
        )
    }
    pub fn set(&mut self, key: &str, v: &str) -> Result<()> {
        match key {
            "strands" => {
                let n = num(key, v, 2.0, 64.0)? as u32;
                if n % 2 != 0 {
                    return Err(Error::param(
                        key,
                        format!("{n} must be even (the over-under weave repeats every 2 strands)"),
                    ));
                }
                self.strands = n
            }
            "radius" => self.radius = num(key, v, 1e-3, 0.25)?,
            "wave" => self.wave = num(key, v, 0.0, 0.25)?,
            "colour" => self.colour = colour(key, v)?,
            "seed" => self.seed = num(key, v, 0.0, 1e9)? as u64,
            _ => {
                return Err(Error::param(
                    key,
                    format!(
                        "unknown wicker parameter (known: {})",
                        Self::KEYS.join(", ")
                    ),
                ))
            }
        }
        Ok(())
    }
    pub fn top(&self) -> f32 {
        self.wave + self.radius + 0.02
    }
}

/// Woven wicker: strands along u and along v, each a chain of overlapping cylinders following an
/// over-under wave z = ±wave·cos(π·n·x) with alternate strands in opposite phase, over a
/// dark backing; periodic over the unit square.
pub fn wicker_scene(p: &WickerParams, light: &Lighting, margin: f32) -> SceneBuilder {
    wicker_copies(p, light, Copies::Wrapped(margin))
}

fn wicker_copies(p: &WickerParams, light: &Lighting, copies: Copies) -> SceneBuilder {
    let margin = copies.margin();
    let mut b = SceneBuilder::default();
    light.apply(&mut b);
    let noise = Box::new(LatticeNoise::new(p.seed));
    let straw = |k: f32| p.colour * k;
    let m = b.material(Material {
        shader: Shader::Plastic {
            ka: 0.3,
            kd: 0.75,
            ks: 0.35,
            roughness: 0.08,
        },
        colour: Colour::Turbulence {
            spline: ColourSpline(vec![straw(0.6), straw(1.0), straw(0.85), straw(1.1)]),
            noise,
            frequency: 6.0,
        },
        opacity: Opacity::Constant(1.0),
        specular: Vec3::splat(0.8),
    });
    let back = b.material(Material::matte(p.colour * 0.12));
    let lo = -margin - 0.5;
    b.add(
        Shape::Quad {
            origin: Vec3::new(lo, lo, -p.wave - p.radius),
            edge_a: Vec3::X * (2.0 - 2.0 * lo),
            edge_b: Vec3::Y * (2.0 - 2.0 * lo),
        },
        back,
        u32::MAX,
    );
    let n = p.strands as f32;
    let z0 = p.radius + p.wave;
    let segs = (16.0 * n) as i32;
    let ((start, end), (j0, j1)) = match copies {
        Copies::Wrapped(_) => (
            (
                (-(margin + 0.2) * segs as f32) as i32,
                ((1.0 + margin + 0.2) * segs as f32) as i32,
            ),
            (
                (-(margin * n).ceil()) as i32,
                ((1.0 + margin) * n).ceil() as i32,
            ),
        ),
        Copies::OnePeriod => ((0, segs), (0, p.strands as i32)),
    };
    let mut object = 0u32;
    for j in j0..j1 {
        let c = (j as f32 + 0.5) / n;
        let phase = if j.rem_euclid(2) == 0 {
            0.0
        } else {
            std::f32::consts::PI
        };
        let wave = |x: f32| z0 + p.wave * (std::f32::consts::PI * n * x + phase).cos();
        for along_v in [false, true] {
            // Strands along v take the opposite phase, so where one is over the other is under.
            let w = |x: f32| if along_v { 2.0 * z0 - wave(x) } else { wave(x) };
            for s in start..end {
                let (x0, x1) = (s as f32 / segs as f32, (s + 1) as f32 / segs as f32);
                let (a, bb) = if along_v {
                    (Vec3::new(c, x0, w(x0)), Vec3::new(c, x1, w(x1)))
                } else {
                    (Vec3::new(x0, c, w(x0)), Vec3::new(x1, c, w(x1)))
                };
                // Open segments overlapping their neighbours by 0.6·radius: the union has no
                // gaps on the outer side of a bend (caps or bare joints show as dark lines).
                let ext = (bb - a).normalize_or_zero() * (0.6 * p.radius);
                b.add(
                    Shape::Cone(Cone::cylinder(a - ext, bb + ext, p.radius, false)),
                    m,
                    object,
                );
            }
            object += 1;
        }
    }
    b
}

/// Parameters of the grass patch.
#[derive(Clone, Debug, PartialEq)]
pub struct GrassParams {
    pub density: f32,
    pub height: f32,
    pub height_var: f32,
    pub width: f32,
    /// Sideways bend of a blade at its tip, as a fraction of its height.
    pub bend: f32,
    pub seed: u64,
}

impl Default for GrassParams {
    fn default() -> Self {
        GrassParams {
            density: 28.0,
            height: 0.22,
            height_var: 0.3,
            width: 0.012,
            bend: 0.35,
            seed: 1,
        }
    }
}

impl GrassParams {
    pub const KEYS: &'static [&'static str] =
        &["density", "height", "height_var", "width", "bend", "seed"];
    /// Every parameter as `key=value` (the syntax `set` reads back).
    pub fn describe(&self) -> String {
        format!(
            "density={} height={} height_var={} width={} bend={} seed={}",
            self.density, self.height, self.height_var, self.width, self.bend, self.seed
        )
    }
    pub fn set(&mut self, key: &str, v: &str) -> Result<()> {
        match key {
            "density" => self.density = num(key, v, 1.0, 200.0)?,
            "height" => self.height = num(key, v, 0.01, 1.0)?,
            "height_var" => self.height_var = num(key, v, 0.0, 0.9)?,
            "width" => self.width = num(key, v, 1e-4, 0.1)?,
            "bend" => self.bend = num(key, v, 0.0, 1.0)?,
            "seed" => self.seed = num(key, v, 0.0, 1e9)? as u64,
            _ => {
                return Err(Error::param(
                    key,
                    format!("unknown grass parameter (known: {})", Self::KEYS.join(", ")),
                ))
            }
        }
        Ok(())
    }
    pub fn top(&self) -> f32 {
        self.height * (1.0 + self.height_var)
    }
}

/// Grass: tapered blades (chains of truncated cones thinning to a point) on a jittered
/// grid, each bending sideways along a quadratic curve; periodic over the unit square.
pub fn grass_scene(p: &GrassParams, light: &Lighting, margin: f32) -> SceneBuilder {
    grass_copies(p, light, Copies::Wrapped(margin))
}

fn grass_copies(p: &GrassParams, light: &Lighting, copies: Copies) -> SceneBuilder {
    let margin = copies.margin();
    let mut b = SceneBuilder::default();
    light.apply(&mut b);
    let g = |r: f32, gg: f32, bl: f32| Vec3::new(r, gg, bl).map(crate::color::srgb_to_linear);
    let noise = Box::new(LatticeNoise::new(p.seed ^ 0x6A55));
    let blade = b.material(Material {
        shader: Shader::Hair {
            ka: 0.3,
            kd: 0.8,
            ks: 0.15,
            exponent: 20.0,
        },
        colour: Colour::Flame {
            spline: ColourSpline(vec![
                g(0.10, 0.22, 0.05),
                g(0.25, 0.50, 0.12),
                g(0.55, 0.72, 0.25),
            ]),
            noise,
            frequency: 5.0,
            strength: 0.6,
        },
        opacity: Opacity::Constant(1.0),
        specular: Vec3::splat(0.5),
    });
    let soil = b.material(Material::matte(g(0.18, 0.12, 0.06)));
    b.add(
        Shape::Quad {
            origin: Vec3::new(-margin, -margin, 0.0),
            edge_a: Vec3::X * (1.0 + 2.0 * margin),
            edge_b: Vec3::Y * (1.0 + 2.0 * margin),
        },
        soil,
        u32::MAX,
    );
    let n = p.density.round().max(1.0) as u32;
    let cell = 1.0 / n as f32;
    const SEGMENTS: usize = 4;
    for j in 0..n {
        for i in 0..n {
            let k = j * n + i;
            let mut rng = Rng::keyed(p.seed, 0x4752_4153, k as u64);
            let jit = gaussian(&mut rng) * (0.35 * cell);
            let base = Vec2::new(
                (i as f32 + 0.5) * cell + jit.x,
                (j as f32 + 0.5) * cell + jit.y,
            )
            .map(|c| c.rem_euclid(1.0));
            let h = p.height * (1.0 + p.height_var * (2.0 * rng.next_f32() - 1.0));
            let a = std::f32::consts::TAU * rng.next_f32();
            let lean = Vec2::new(a.cos(), a.sin()) * (p.bend * h * (0.5 + rng.next_f32()));
            let point = |s: f32| base.extend(0.0) + (lean * (s * s)).extend(h * s);
            let reach = (
                base.min(base + lean) - Vec2::splat(p.width),
                base.max(base + lean) + Vec2::splat(p.width),
            );
            let offsets = match copies {
                Copies::Wrapped(m) => wrap_offsets(reach.0, reach.1, m),
                Copies::OnePeriod => vec![Vec2::ZERO],
            };
            for o in offsets {
                let d = o.extend(0.0);
                for s in 0..SEGMENTS {
                    let (s0, s1) = (s as f32 / SEGMENTS as f32, (s + 1) as f32 / SEGMENTS as f32);
                    let (r0, r1) = (p.width * (1.0 - s0), p.width * (1.0 - s1));
                    b.add(
                        Shape::Cone(Cone::new(point(s0) + d, point(s1) + d, r0, r1, false)),
                        blade,
                        k,
                    );
                }
            }
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hairs_are_deterministic_jittered_and_within_the_patch() {
        let p = FurParams::default();
        let a = fur_hairs(&p);
        assert_eq!(a, fur_hairs(&p));
        assert_eq!(a.len(), 1600);
        assert!(a.iter().all(|h| (0.0..1.0).contains(&h.base.x)
            && (0.0..1.0).contains(&h.base.y)
            && h.top.z > 0.0));
        // Jittered: not all on the grid centres.
        let off = a
            .iter()
            .filter(|h| ((h.base.x * 40.0).fract() - 0.5).abs() > 0.05)
            .count();
        assert!(off > 800, "{off}");
        let mut q = p.clone();
        q.seed = 2;
        assert_ne!(a, fur_hairs(&q));
    }

    #[test]
    fn unknown_and_out_of_range_parameters_are_named() {
        let mut p = FurParams::default();
        assert!(p.set("density", "60").is_ok() && p.density == 60.0);
        let e = p.set("densty", "60").unwrap_err().to_string();
        assert!(e.contains("densty") && e.contains("density"), "{e}");
        let e = p.set("length", "5").unwrap_err().to_string();
        assert!(e.contains("length") && e.contains("outside"), "{e}");
        assert!(p.set("tip", "1,2").is_err());
        assert!(WickerParams::default()
            .set("strands", "5")
            .unwrap_err()
            .to_string()
            .contains("even"));
        assert!(GrassParams::default().set("bend", "nan").is_err());
    }
}
