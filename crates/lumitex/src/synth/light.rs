//! Multi-resolution synthesis in 4D (thesis 4.3, the extension it postponed): a new,
//! periodic light texture A×B times the input's UV extent, with the input's views.
//!
//! The procedure is the 2D one ([`super`]) with a 4D analysis:
//! 1. *Analysis*: a 4D Gaussian pyramid of the light texture (the 5-tap binomial filter
//!    along u, v — toroidal, the patch is periodic — and along s, t — clamped at the
//!    hemisphere's rim), each level halving UV and ST (ST down to one view); at every
//!    level k ≥ 1 the 15 filters of n = 4 (p = n² + n + 1 − C(n, 2): G, its four first
//!    and ten distinct second derivatives) per colour channel and per view, the views
//!    first reduced (in ST only) to at most [`FEATURE_SIDE`]² so that a UV pixel's
//!    feature vector stays a few hundred numbers.
//! 2. *Synthesis* over UV: each synthesised UV pixel draws its source UV pixel among
//!    those whose 4D parent neighbourhoods — the feature vectors of their ancestors
//!    over every view — lie within the threshold (root-mean-square distance in feature
//!    deviations, `Distance::Rms`: the thesis's "sum distance"). A UV position
//!    is drawn with its whole set of views, so every synthesised position carries a
//!    consistent set of views, never views of two places.
//! 3. *Collapse*, per view and per slab: the view's UV Laplacian pyramid sampled at the
//!    shared sources and collapsed (ST is the input's: the views are directions, the same
//!    at every UV position, so they need no synthesis). A relightable field's slabs (one
//!    per light) all take slab 0's sources.
//!
//! Only hemisphere light textures (`--st hemisphere`, the default) of whole patches can
//! be synthesised: on the thesis's ST plane a view's (s, t) depends on the UV point it
//! leaves, so a UV position moved elsewhere would carry the wrong views.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use super::{
    check_threshold, check_work, collapse, draw_sources, gaussian_pyramid, laplacians, levels_for,
    Distance, Features, Image,
};
use crate::error::{Error, Result};
use crate::lightfield::{Counts, LightField, PlaneKind, Slab};

/// How a light texture is synthesised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// De Bonet's multi-resolution sampling in 4D (thesis 4.3; this module).
    #[default]
    DeBonet,
    /// Image quilting over whole view sets ([`super::quilt`]).
    Quilt,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::DeBonet => "debonet",
            Method::Quilt => "quilt",
        }
    }

    /// The default threshold: De Bonet's swap threshold 2; quilting's tolerance 0.1
    /// (Efros and Freeman's).
    pub fn default_threshold(self) -> f32 {
        match self {
            Method::DeBonet => 2.0,
            Method::Quilt => 0.1,
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "debonet" => Ok(Method::DeBonet),
            "quilt" => Ok(Method::Quilt),
            _ => Err(format!("unknown synthesis method '{s}' (debonet or quilt)")),
        }
    }
}

/// What [`synthesize_field`] is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSynthesis {
    /// The output's UV extent in input patches (A, B), each 1 … [`MAX_TILES`].
    pub tiles: [u32; 2],
    /// De Bonet: the swap threshold, root-mean-square feature distance in deviations
    /// (0: the input, shifted toroidally in UV and repeated). Quilting: the tolerance,
    /// blocks within (1 + threshold) × the best overlap error are drawn.
    pub threshold: f32,
    pub seed: u64,
    pub method: Method,
}

/// The synthesis code's generation: part of the scene cache's keys, raised whenever a
/// change would synthesise a different field from the same request.
pub const GENERATION: u32 = 1;

/// Most tiles per axis.
pub const MAX_TILES: u32 = 64;
/// Views per ST axis in the feature vectors (16 views of 45 numbers: 720 per UV pixel at
/// the finest parent level).
pub const FEATURE_SIDE: usize = 4;
/// Filters of a 4D analysis: p = n² + n + 1 − C(n, 2) for n = 4.
pub const FILTERS_4D: usize = 15;

/// The memory a 4D synthesis holds (bytes), beside the thesis's Table 2 estimate for the
/// input's pyramids.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Memory {
    /// The input's RGBA8 samples.
    pub input: u64,
    /// The 4D Gaussian pyramid (linear RGB floats) while features are computed.
    pub gaussian: u64,
    /// Every level's feature vectors.
    pub features: u64,
    /// The output's RGBA8 samples.
    pub output: u64,
    /// Table 2's formula for the input's counts: Σ_k (1/16)^k · 4 · q²·r²·p bytes, k to
    /// log2(min(q, r)), with p = 15 pyramids (one colour channel).
    pub table2: u64,
}

impl Memory {
    /// The most held at once: input, pyramid and features during analysis, then input,
    /// features and output during the collapse.
    pub fn peak(&self) -> u64 {
        (self.input + self.gaussian + self.features).max(self.input + self.features + self.output)
    }
}

/// Table 2's memory estimate (thesis 4.3) for a light field of `c` samples, q = √(nu·nv),
/// r = √(ns·nt): Σ_{k=0}^{h} (1/16)^k · 4·q²·r²·p bytes, h = log2(min(q, r)), p = 15.
///
/// ```
/// use lumitex::lightfield::Counts;
/// use lumitex::synth::light::table2_bytes;
/// // The thesis's "current" and "minimum" rows: ≈ 268.435 MB and ≈ 4.295 GB.
/// assert_eq!(table2_bytes(Counts::new(128, 128, 16, 16)) / 1_000_000, 268);
/// assert_eq!(table2_bytes(Counts::new(256, 256, 32, 32)) / 1_000_000, 4294);
/// ```
pub fn table2_bytes(c: Counts) -> u64 {
    let q2 = c.uv_len() as f64;
    let r2 = c.st_len() as f64;
    let h = (q2.min(r2).sqrt().log2().floor()) as i32;
    let base = 4.0 * q2 * r2 * FILTERS_4D as f64;
    (0..=h).map(|k| base / 16f64.powi(k)).sum::<f64>() as u64
}

/// Synthesises a light texture `req.tiles` times the input's UV extent from `lf` (see
/// the module comment); returns it and the memory the synthesis held.
pub fn synthesize_field(lf: &LightField, req: &LightSynthesis) -> Result<(LightField, Memory)> {
    let (counts, levels) = check(lf, req)?;
    let [a, b] = req.tiles.map(|t| t as usize);
    let out_uv = (a * counts.nu as usize, b * counts.nv as usize);
    let mut memory = Memory {
        input: lf.raw_bytes(),
        table2: table2_bytes(counts),
        ..Memory::default()
    };
    let sources = match req.method {
        Method::DeBonet => {
            // Step 1: the 4D analysis of slab 0.
            let features = analyse(&lf.slabs[0], levels, &mut memory);
            // Step 2: the sources over UV, coarse to fine.
            draw_sources(&features, out_uv, req.threshold, req.seed, Distance::Rms)
        }
        Method::Quilt => {
            let blocks = super::quilt::Blocks::for_patch(counts);
            let m = match_volume(&lf.slabs[0]);
            memory.features = m.bytes();
            // The finest level's sources only: an exact copy of the input's samples.
            vec![super::quilt::quilt(
                &m,
                out_uv,
                blocks,
                req.threshold,
                req.seed,
            )]
        }
    };
    // Step 3: every slab's views collapsed from the shared sources.
    let out_counts = Counts::new(out_uv.0 as u32, out_uv.1 as u32, counts.ns, counts.nt);
    let slabs = lf
        .slabs
        .iter()
        .map(|slab| {
            let mut g = slab.geometry;
            g.uv.edge_a *= a as f32;
            g.uv.edge_b *= b as f32;
            let mut out = Slab::new(g, out_counts)?;
            let uv_in = counts.uv_len();
            let chunks = out
                .samples_mut()
                .par_chunks_mut(out_counts.uv_len())
                .zip(slab.samples().par_chunks(uv_in));
            if req.method == Method::Quilt {
                // Every output texel is an input texel with its whole set of views.
                let nu = counts.nu as usize;
                chunks.for_each(|(dst, src)| {
                    for (d, &(x, y)) in dst.iter_mut().zip(&sources[0]) {
                        *d = src[y as usize * nu + x as usize];
                    }
                });
            } else {
                chunks.for_each(|(dst, src)| {
                    let view = Image {
                        width: counts.nu as usize,
                        height: counts.nv as usize,
                        pixels: src
                            .iter()
                            .map(|&p| crate::color::rgba8_to_linear_premul(p))
                            .collect::<Vec<Vec4>>(),
                    };
                    let lap = laplacians(&gaussian_pyramid(&view, levels));
                    let img = collapse(&lap, &sources, out_uv);
                    for (d, c) in dst.iter_mut().zip(&img.pixels) {
                        let a = c.w.clamp(0.0, 1.0);
                        let rgb = c.truncate().clamp(Vec3::ZERO, Vec3::splat(a));
                        *d = crate::color::linear_premul_to_rgba8(rgb.extend(a));
                    }
                });
            }
            memory.output += out.bytes().len() as u64;
            Ok(out)
        })
        .collect::<Result<Vec<Slab>>>()?;
    let mut field = LightField::new(slabs);
    field.metadata = lf.metadata.clone();
    field.metadata.retain(|(k, _)| k != "synthesis");
    field.metadata.push((
        "synthesis".into(),
        format!(
            "{} (thesis 4.3): {a}x{b} patches of {counts}, threshold {}, seed {}",
            match req.method {
                Method::DeBonet => "De Bonet 4D",
                Method::Quilt => "quilting over view sets",
            },
            req.threshold,
            req.seed
        ),
    ));
    Ok((field, memory))
}

/// Checks a request against its field; the input's counts and its UV pyramid's levels.
fn check(lf: &LightField, req: &LightSynthesis) -> Result<(Counts, usize)> {
    check_threshold(req.threshold)?;
    let Some(first) = lf.slabs.first() else {
        return Err(Error::param("input", "the light field has no slab"));
    };
    let counts = first.counts();
    if let Some(i) = lf.slabs.iter().position(|s| s.counts() != counts) {
        return Err(Error::param(
            "input",
            format!(
                "slab {i} has counts {} but slab 0 has {counts}: a synthesis draws every slab from the same UV positions",
                lf.slabs[i].counts()
            ),
        ));
    }
    let g = first.geometry;
    if g.st.kind != PlaneKind::Hemisphere {
        return Err(Error::param(
            "input",
            "its views lie on the thesis's ST plane, where a view's (s, t) depends on the UV point it leaves, so a UV position cannot be moved: synthesise a hemisphere light texture (`lumitex author … --st hemisphere`, the default)",
        ));
    }
    let whole = g.uv.kind == PlaneKind::Finite
        && g.uv.origin == Vec3::ZERO
        && g.uv.edge_a == Vec3::X
        && g.uv.edge_b == Vec3::Y;
    if !whole {
        return Err(Error::param(
            "input",
            "its UV plane is not one whole patch ([0, 1]² at z = 0, as `lumitex author` writes without --crop): only a periodic patch can be synthesised toroidally",
        ));
    }
    if req.tiles.iter().any(|&t| t == 0 || t > MAX_TILES) {
        return Err(Error::param(
            "tiles",
            format!(
                "{}x{} must be 1 … {MAX_TILES} on each axis",
                req.tiles[0], req.tiles[1]
            ),
        ));
    }
    let levels = levels_for(counts.nu as usize, counts.nv as usize);
    if levels == 0 {
        return Err(Error::param(
            "input",
            format!(
                "its UV counts {}x{} must be even to build a pyramid",
                counts.nu, counts.nv
            ),
        ));
    }
    let out = (
        req.tiles[0] as usize * counts.nu as usize,
        req.tiles[1] as usize * counts.nv as usize,
    );
    // The output must fit this machine's budget of one field (every slab of it), before
    // any work.
    let slabs = lf.slabs.len() as u64;
    crate::error::Limits::default()
        .check_counts(
            std::path::Path::new("<synthesis>"),
            "output",
            [
                out.0 as u64 * slabs,
                out.1 as u64,
                counts.ns as u64,
                counts.nt as u64,
            ],
        )
        .map_err(|e| Error::param("tiles", e.to_string()))?;
    check_work(
        out,
        (counts.nu as usize, counts.nv as usize),
        &format!("{}x{} patches of {counts}", req.tiles[0], req.tiles[1]),
    )?;
    Ok((counts, levels))
}

/// A 4D array of linear RGB, `[t][s][v][u]` as a slab.
#[derive(Clone)]
pub(crate) struct Volume {
    pub dims: [usize; 4],
    pub data: Vec<Vec3>,
}

/// The slab at full UV resolution with its views reduced (in ST) to at most
/// [`FEATURE_SIDE`]² — what quilting compares.
pub(crate) fn match_volume(slab: &Slab) -> Volume {
    Volume::of(slab).with_few_views()
}

impl Volume {
    fn of(slab: &Slab) -> Volume {
        let c = slab.counts();
        Volume {
            dims: [c.nu, c.nv, c.ns, c.nt].map(|n| n as usize),
            data: slab
                .samples()
                .par_iter()
                .map(|&p| crate::color::rgba8_to_linear_premul(p).truncate())
                .collect(),
        }
    }

    fn strides(&self) -> [usize; 4] {
        let [nu, nv, ns, _] = self.dims;
        [1, nu, nu * nv, nu * nv * ns]
    }

    /// The sample at integer coordinates `x` moved by `d`: u, v wrap around, s, t clamp.
    #[inline]
    fn at(&self, x: [usize; 4], d: [isize; 4]) -> Vec3 {
        let st = self.strides();
        let mut i = 0;
        for a in 0..4 {
            let n = self.dims[a] as isize;
            let c = x[a] as isize + d[a];
            let c = if a < 2 {
                c.rem_euclid(n)
            } else {
                c.clamp(0, n - 1)
            };
            i += c as usize * st[a];
        }
        self.data[i]
    }

    fn coords(&self, i: usize) -> [usize; 4] {
        let [nu, nv, ns, _] = self.dims;
        [
            i % nu,
            (i / nu) % nv,
            (i / (nu * nv)) % ns,
            i / (nu * nv * ns),
        ]
    }

    /// The binomial filter along each axis in `axes`, then every other sample kept along
    /// them (an axis of one sample is left as it is).
    fn reduce(&self, axes: [bool; 4]) -> Volume {
        const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
        let axes: [bool; 4] = std::array::from_fn(|a| axes[a] && self.dims[a] > 1);
        let mut v = Volume {
            dims: self.dims,
            data: self.data.clone(),
        };
        for (a, _) in axes.iter().enumerate().filter(|(_, &on)| on) {
            let data = (0..v.data.len())
                .into_par_iter()
                .map(|i| {
                    let x = v.coords(i);
                    (-2..=2isize)
                        .map(|k| {
                            let mut d = [0isize; 4];
                            d[a] = k;
                            v.at(x, d) * K[(k + 2) as usize]
                        })
                        .sum()
                })
                .collect();
            v.data = data;
        }
        let dims: [usize; 4] = std::array::from_fn(|a| {
            if axes[a] {
                v.dims[a].div_ceil(2)
            } else {
                v.dims[a]
            }
        });
        let step: [usize; 4] = std::array::from_fn(|a| if axes[a] { 2 } else { 1 });
        let n = dims.iter().product();
        let data = (0..n)
            .into_par_iter()
            .map(|i| {
                let [nu, nv, ns, _] = dims;
                let x = [
                    i % nu,
                    (i / nu) % nv,
                    (i / (nu * nv)) % ns,
                    i / (nu * nv * ns),
                ];
                v.at(std::array::from_fn(|a| x[a] * step[a]), [0; 4])
            })
            .collect();
        Volume { dims, data }
    }

    /// The volume with its views reduced (in ST only) to at most [`FEATURE_SIDE`] per
    /// axis.
    fn with_few_views(mut self) -> Volume {
        while self.dims[2] > FEATURE_SIDE || self.dims[3] > FEATURE_SIDE {
            let [.., ns, nt] = self.dims;
            self = self.reduce([false, false, ns > FEATURE_SIDE, nt > FEATURE_SIDE]);
        }
        self
    }

    pub(crate) fn bytes(&self) -> u64 {
        (self.data.len() * std::mem::size_of::<Vec3>()) as u64
    }

    /// The 15 filters of n = 4 per view and channel, UV pixel by UV pixel (see the
    /// module comment): `15 · 3 · ns · nt` numbers per UV pixel, views in `[t][s]` order.
    fn features(&self) -> Vec<f32> {
        let [nu, nv, ns, nt] = self.dims;
        (0..nu * nv)
            .into_par_iter()
            .flat_map_iter(|p| {
                let (u, v) = (p % nu, p / nu);
                (0..ns * nt).flat_map(move |q| {
                    let x = [u, v, q % ns, q / ns];
                    let c = self.at(x, [0; 4]);
                    let unit = |a: usize, k: isize| {
                        let mut d = [0isize; 4];
                        d[a] = k;
                        d
                    };
                    let mut f = [Vec3::ZERO; FILTERS_4D];
                    f[0] = c;
                    let mut n = 1;
                    for a in 0..4 {
                        let (p, m) = (self.at(x, unit(a, 1)), self.at(x, unit(a, -1)));
                        f[1 + a] = (p - m) * 0.5;
                        f[5 + a] = p - c * 2.0 + m;
                    }
                    n += 8;
                    for a in 0..4 {
                        for b in a + 1..4 {
                            let at = |i: isize, j: isize| {
                                let mut d = unit(a, i);
                                d[b] = j;
                                self.at(x, d)
                            };
                            f[n] = (at(1, 1) - at(1, -1) - at(-1, 1) + at(-1, -1)) * 0.25;
                            n += 1;
                        }
                    }
                    f.into_iter().flat_map(|v| v.to_array())
                })
            })
            .collect()
    }
}

/// Step 1: the 4D analysis: features of every level (index 0, the finest, empty).
fn analyse(slab: &Slab, levels: usize, memory: &mut Memory) -> Vec<Features> {
    let c = slab.counts();
    let mut g = Volume::of(slab);
    let mut held = g.bytes();
    let mut out = vec![Features::empty(c.nu as usize, c.nv as usize)];
    for _ in 1..=levels {
        // Each level halves UV and ST.
        g = g.reduce([true; 4]);
        let f = g.clone().with_few_views();
        let stride = FILTERS_4D * 3 * f.dims[2] * f.dims[3];
        let features = Features::new(f.dims[0], f.dims[1], stride, f.features());
        held = held.max(g.bytes() * 2 + f.bytes());
        memory.features += features.bytes();
        out.push(features);
    }
    memory.gaussian = held;
    out
}

/// How much a light field's samples change between neighbours: the mean absolute step
/// (0–255 units, over R, G, B) between UV neighbours (along u and v, toroidal) and between
/// neighbouring views (along s and t) — sharpness and view-to-view coherence. A blurred
/// synthesis lowers the first; views of different places mixed (ghosting) raise the
/// second.
pub fn neighbour_steps(slab: &Slab) -> (f64, f64) {
    let c = slab.counts();
    let [nu, nv, ns, nt] = c.as_array();
    let step = |a: [u8; 4], b: [u8; 4]| -> f64 {
        (0..3)
            .map(|k| (a[k] as f64 - b[k] as f64).abs())
            .sum::<f64>()
            / 3.0
    };
    let (uv, st): (Vec<f64>, Vec<f64>) = (0..nt * ns)
        .into_par_iter()
        .map(|q| {
            let (s, t) = (q % ns, q / ns);
            let (mut a, mut b) = (0f64, 0f64);
            for v in 0..nv {
                for u in 0..nu {
                    let x = slab.get(u, v, s, t);
                    a += step(x, slab.get((u + 1) % nu, v, s, t));
                    a += step(x, slab.get(u, (v + 1) % nv, s, t));
                    if s + 1 < ns {
                        b += step(x, slab.get(u, v, s + 1, t));
                    }
                    if t + 1 < nt {
                        b += step(x, slab.get(u, v, s, t + 1));
                    }
                }
            }
            (a, b)
        })
        .unzip();
    let n_uv = 2.0 * c.len() as f64;
    let n_st = (((ns - 1) * nt + ns * (nt - 1)) as f64 * c.uv_len() as f64).max(1.0);
    (uv.iter().sum::<f64>() / n_uv, st.iter().sum::<f64>() / n_st)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::author::capture::{hemisphere_texture_geometry, texture_geometry};
    use crate::rng::Rng;

    /// A light texture of a periodic coloured texture on a plane at height `depth` above
    /// the UV plane, seen from every direction: view (s, t) is the texture shifted by
    /// depth · (its direction's slope), so views are consistent by construction.
    pub(crate) fn plane_field(n: u32, views: u32, depth: f32, seed: u64) -> LightField {
        let g = hemisphere_texture_geometry(0.5, 0.5);
        let counts = Counts::new(n, n, views, views);
        let mut slab = Slab::new(g, counts).unwrap();
        // A periodic texture with structure at several scales (as the 2D tests' input):
        // white noise blurred once, toroidally; read bilinearly, wrapping.
        let mut r = Rng::keyed(seed, 3, 4);
        let mut noise = Image::<Vec3>::new(n as usize, n as usize);
        for p in &mut noise.pixels {
            *p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
        }
        let noise = super::super::blur(&noise);
        let tex = |x: f32, y: f32| {
            let (fx, fy) = (x * n as f32 - 0.5, y * n as f32 - 0.5);
            let (x0, y0) = (fx.floor(), fy.floor());
            let (ax, ay) = (fx - x0, fy - y0);
            let (x0, y0) = (x0 as isize, y0 as isize);
            noise.at(x0, y0) * (1.0 - ax) * (1.0 - ay)
                + noise.at(x0 + 1, y0) * ax * (1.0 - ay)
                + noise.at(x0, y0 + 1) * (1.0 - ax) * ay
                + noise.at(x0 + 1, y0 + 1) * ax * ay
        };
        for t in 0..views {
            for s in 0..views {
                let d = crate::lightfield::slab::hemisphere_direction(
                    crate::lightfield::slab::sample_position(s, views),
                    crate::lightfield::slab::sample_position(t, views),
                );
                let shift = d.truncate() / d.z.max(0.3) * depth;
                let img = slab.st_image_mut(s, t);
                for v in 0..n {
                    for u in 0..n {
                        let x = (u as f32 + 0.5) / n as f32 + shift.x;
                        let y = (v as f32 + 0.5) / n as f32 + shift.y;
                        let c = tex(x, y);
                        img[(v * n + u) as usize] =
                            crate::color::linear_premul_to_rgba8(c.extend(1.0));
                    }
                }
            }
        }
        LightField::new(vec![slab])
    }

    fn req(tiles: [u32; 2], threshold: f32, seed: u64) -> LightSynthesis {
        LightSynthesis {
            tiles,
            threshold,
            seed,
            method: Method::DeBonet,
        }
    }

    #[test]
    fn table2_matches_the_thesis() {
        // "Good": 256x256x128x128 ≈ 68.719 GB.
        assert_eq!(
            table2_bytes(Counts::new(256, 256, 128, 128)) / 1_000_000,
            68_719
        );
    }

    #[test]
    fn threshold_zero_is_the_input_shifted_in_uv_with_every_view() {
        let lf = plane_field(32, 4, 0.1, 1);
        let (out, memory) = synthesize_field(&lf, &req([1, 1], 0.0, 7)).unwrap();
        let (a, b) = (&lf.slabs[0], &out.slabs[0]);
        assert_eq!(a.counts(), b.counts());
        // One toroidal UV shift, the same for every view, up to 8-bit rounding of the
        // Laplacian round trip.
        let c = a.counts();
        let close = |du: u32, dv: u32, s: u32, t: u32| {
            (0..c.nv).all(|v| {
                (0..c.nu).all(|u| {
                    let x = b.get(u, v, s, t);
                    let y = a.get((u + du) % c.nu, (v + dv) % c.nv, s, t);
                    (0..4).all(|k| (x[k] as i32 - y[k] as i32).abs() <= 1)
                })
            })
        };
        let shift = (0..c.uv_len() as u32)
            .map(|i| (i % c.nu, i / c.nu))
            .find(|&(du, dv)| close(du, dv, 0, 0))
            .expect("view (0, 0) is the input's, shifted");
        for t in 0..c.nt {
            for s in 0..c.ns {
                assert!(
                    close(shift.0, shift.1, s, t),
                    "view ({s}, {t}) with shift {shift:?}"
                );
            }
        }
        assert!(memory.features > 0 && memory.output == out.raw_bytes());
        // The synthesis records itself; the output's UV plane is the input's.
        assert!(out.meta("synthesis").unwrap().contains("1x1"));
        assert_eq!(out.slabs[0].geometry, a.geometry);
    }

    #[test]
    fn a_synthesis_is_periodic_deterministic_and_as_coherent_as_its_input() {
        let lf = plane_field(32, 4, 0.05, 2);
        let r = req([2, 2], 1.5, 3);
        let (out, _) = synthesize_field(&lf, &r).unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (again, _) = one.install(|| synthesize_field(&lf, &r).unwrap());
        assert!(out == again, "one thread and many differ");
        let (other, _) = synthesize_field(&lf, &req([2, 2], 1.5, 4)).unwrap();
        assert!(out != other, "another seed rearranges");
        let s = &out.slabs[0];
        assert_eq!(s.counts(), Counts::new(64, 64, 4, 4));
        assert_eq!(s.geometry.uv.edge_a, Vec3::X * 2.0);
        // It rearranges: the output is not the input repeated.
        let c = lf.slabs[0].counts();
        let repeated = (0..c.uv_len() as u32).any(|i| {
            let (du, dv) = (i % c.nu, i / c.nu);
            (0..64).all(|v| {
                (0..64).all(|u| {
                    s.get(u, v, 0, 0) == lf.slabs[0].get((u + du) % 32, (v + dv) % 32, 0, 0)
                })
            })
        });
        assert!(!repeated);
        // Sharp and coherent as the input: the UV step (sharpness) within 25 %, the
        // step between neighbouring views (which mixing views of different places
        // would raise) no more than 25 % above the input's.
        let (uv_in, st_in) = neighbour_steps(&lf.slabs[0]);
        let (uv_out, st_out) = neighbour_steps(s);
        eprintln!("uv {uv_in:.3} → {uv_out:.3}, st {st_in:.3} → {st_out:.3}");
        assert!((uv_out / uv_in - 1.0).abs() < 0.25, "uv {uv_in} → {uv_out}");
        assert!(st_out < st_in * 1.25, "st {st_in} → {st_out}");
        // Periodic: the step across the output's wrap (last column → first) is like
        // those across the interior columns where draws of the same level meet (every
        // 2^(levels − 1) = 16 columns: 15, 31, 47), within 30 %.
        let col_step = |u0: u32| -> f64 {
            let mut sum = 0f64;
            for t in 0..4 {
                for s_ in 0..4 {
                    for v in 0..64 {
                        let (x, y) = (s.get(u0, v, s_, t), s.get((u0 + 1) % 64, v, s_, t));
                        sum += (0..3)
                            .map(|k| (x[k] as f64 - y[k] as f64).abs())
                            .sum::<f64>();
                    }
                }
            }
            sum
        };
        let interior = [15, 31, 47].map(col_step).iter().sum::<f64>() / 3.0;
        let wrap = col_step(63);
        assert!(wrap < interior * 1.3, "wrap {wrap} vs interior {interior}");
    }

    #[test]
    fn relit_slabs_share_the_sources() {
        // Two slabs (as a relightable field's), the second the first darkened: the
        // synthesis of both keeps the second the first darkened.
        let mut lf = plane_field(16, 2, 0.05, 5);
        let mut dark = lf.slabs[0].clone();
        for p in dark.samples_mut() {
            for c in &mut p[..3] {
                *c /= 2;
            }
        }
        lf.slabs.push(dark);
        let (out, _) = synthesize_field(&lf, &req([2, 1], 2.0, 1)).unwrap();
        let (a, b) = (&out.slabs[0], &out.slabs[1]);
        let mean = |s: &Slab| {
            s.samples().iter().map(|p| p[1] as f64).sum::<f64>() / s.samples().len() as f64
        };
        let ratio = mean(b) / mean(a);
        assert!((ratio - 0.5).abs() < 0.05, "{ratio}");
        // Sample by sample: where slab 0 is bright, slab 1 is too.
        let corr = a
            .samples()
            .iter()
            .zip(b.samples())
            .filter(|(x, y)| (x[1] > 140) == (y[1] > 70))
            .count();
        assert!(corr as f64 > 0.9 * a.samples().len() as f64);
    }

    #[test]
    fn unsuitable_fields_and_requests_are_refused_by_name() {
        let refused =
            |lf: &LightField, r: LightSynthesis| synthesize_field(lf, &r).unwrap_err().to_string();
        let slab = |g, c| LightField::new(vec![Slab::new(g, c).unwrap()]);
        let lf = plane_field(16, 2, 0.0, 1);
        let e = refused(&lf, req([0, 2], 1.0, 1));
        assert!(e.contains("tiles"), "{e}");
        let e = refused(&lf, req([2, 2], f32::NAN, 1));
        assert!(e.contains("threshold"), "{e}");
        let plane = slab(texture_geometry(0.5, 0.5), Counts::new(16, 16, 2, 2));
        let e = refused(&plane, req([2, 2], 1.0, 1));
        assert!(e.contains("hemisphere"), "{e}");
        let mut cropped = lf.clone();
        cropped.slabs[0].geometry.uv.origin = Vec3::new(0.1, 0.1, 0.0);
        let e = refused(&cropped, req([2, 2], 1.0, 1));
        assert!(e.contains("whole patch"), "{e}");
        let hemi = hemisphere_texture_geometry(0.5, 0.5);
        let odd = slab(hemi, Counts::new(15, 15, 2, 2));
        let e = refused(&odd, req([2, 2], 1.0, 1));
        assert!(e.contains("even"), "{e}");
        // An output beyond the field budget is refused before any work (64 × 64 patches
        // of 512 × 512 × 8 × 8: 275 GB).
        let big = slab(hemi, Counts::new(512, 512, 8, 8));
        let e = refused(&big, req([64, 64], 1.0, 1));
        assert!(e.contains("tiles") && e.contains("bytes"), "{e}");
        let e = refused(&LightField::default(), req([2, 2], 1.0, 1));
        assert!(e.contains("no slab"), "{e}");
    }

    /// Per UV level of each view's Laplacian pyramid: the mean and the variance of its
    /// coefficients (R, G, B), averaged over the views.
    fn subband_stats(slab: &Slab, levels: usize) -> Vec<(Vec3, Vec3)> {
        let c = slab.counts();
        let mut acc = vec![(Vec3::ZERO, Vec3::ZERO); levels + 1];
        for t in 0..c.nt {
            for s in 0..c.ns {
                let view = Image {
                    width: c.nu as usize,
                    height: c.nv as usize,
                    pixels: slab
                        .st_image(s, t)
                        .iter()
                        .map(|&p| crate::color::rgba8_to_linear_premul(p).truncate())
                        .collect::<Vec<Vec3>>(),
                };
                let n = c.st_len() as f32;
                for (a, (mean, var)) in acc
                    .iter_mut()
                    .zip(super::super::tests::laplacian_stats(&view, levels))
                {
                    a.0 += mean / n;
                    a.1 += var / n;
                }
            }
        }
        acc
    }

    #[test]
    fn a_synthesis_keeps_the_inputs_subband_statistics() {
        // Its coefficients are the input's, redrawn (De Bonet) or copied (quilting): per
        // band-pass level the variance within 35 % and the mean within 0.01 (the same
        // tolerances as the 2D test, whose argument holds per view); quilting, a copy of
        // whole texels with cuts, within 20 %.
        let lf = plane_field(64, 4, 0.05, 9);
        for (method, threshold, tol) in [(Method::DeBonet, 1.5, 0.35), (Method::Quilt, 0.1, 0.2)] {
            let r = LightSynthesis {
                method,
                ..req([2, 2], threshold, 2)
            };
            let (out, _) = synthesize_field(&lf, &r).unwrap();
            let (a, b) = (
                subband_stats(&lf.slabs[0], 3),
                subband_stats(&out.slabs[0], 3),
            );
            for (k, ((ma, va), (mb, vb))) in a.into_iter().zip(b).enumerate().take(3) {
                assert!(
                    (ma - mb).abs().max_element() < 0.01,
                    "{method:?} level {k}: {ma} vs {mb}"
                );
                let ratio = vb / va.max(Vec3::splat(1e-9));
                assert!(
                    ratio.min_element() > 1.0 - tol && ratio.max_element() < 1.0 + tol,
                    "{method:?} level {k}: variance ratio {ratio}"
                );
            }
        }
    }
}
