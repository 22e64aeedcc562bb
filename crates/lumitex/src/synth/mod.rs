//! Multi-resolution texture synthesis (thesis 4.3, after De Bonet 1997): a new, tileable
//! texture sampled from an input, coarse to fine — an image in 2D (this module), a light
//! texture in 4D ([`light`]). Both share the sampling step (`draw_sources`).
//!
//! 1. *Analysis*: a Gaussian pyramid of the input (5-tap binomial filter, halving each
//!    level, toroidal borders) and its Laplacian pyramid (each level minus the next one
//!    expanded); at every level the *features* of Fig 4.3 — the Gaussian level and its
//!    first and second derivatives (x, y, xx, yy, xy: p = n² + n + 1 − C(n, 2) = 6 filters
//!    for n = 2) — per colour channel, 18 numbers per pixel.
//! 2. *Synthesis*: the coarsest level (a pixel or a few: halving while both sides stay
//!    even) draws each pixel from anywhere in the input's coarsest level (at threshold 0:
//!    the input's, shifted toroidally by a seeded offset and repeated). Then level by
//!    level to the finest, each synthesised pixel draws its *source* uniformly at random
//!    from the analysis pixels whose *parent feature vector* — the features of their
//!    ancestors at every coarser level — lies within the threshold of the synthesised
//!    pixel's own (the thesis's "swappable" set): in 2D each feature within t_k × its
//!    standard deviation over the input at that level, t_k = threshold·(k + 1)/levels at
//!    level k (0 the finest), since each finer level offers four times the candidates.
//!    A candidate keeps its offset among its parent's four children, so at threshold 0
//!    the only candidate is the pixel of the consistent shift and the output is the
//!    input, shifted. The output is the synthesised Laplacian pyramid (each pixel's
//!    source coefficient) collapsed.
//! 3. Everything wraps around (toroidal), so the output tiles; every draw is keyed by
//!    (seed, level, pixel), so the output is the same on any thread count.

pub mod light;
pub mod quilt;

use glam::Vec3;
use rayon::prelude::*;
use std::ops::{Add, Mul, Sub};

use crate::error::{Error, Result};
use crate::rng::Rng;

pub use light::{synthesize_field, LightSynthesis, Memory, Method};

/// What an [`Image`] holds per pixel: RGB (`Vec3`) in 2D, premultiplied RGBA (`Vec4`) in
/// the views of a light texture.
pub trait Pixel:
    Copy
    + Default
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f32, Output = Self>
    + std::iter::Sum
{
}
impl<P> Pixel for P where
    P: Copy
        + Default
        + Send
        + Sync
        + Add<Output = P>
        + Sub<Output = P>
        + Mul<f32, Output = P>
        + std::iter::Sum
{
}

/// An image in linear [0, 1] floats, row-major (RGB unless said).
#[derive(Clone, Debug, PartialEq)]
pub struct Image<P = Vec3> {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<P>,
}

impl<P: Pixel> Image<P> {
    pub fn new(width: usize, height: usize) -> Image<P> {
        Image {
            width,
            height,
            pixels: vec![P::default(); width * height],
        }
    }

    /// The pixel at (x, y), wrapping around both axes.
    #[inline]
    pub fn at(&self, x: isize, y: isize) -> P {
        let (w, h) = (self.width as isize, self.height as isize);
        self.pixels[(y.rem_euclid(h) * w + x.rem_euclid(w)) as usize]
    }
}

/// What [`synthesize`] is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Synthesis {
    /// Output width and height (each a multiple of 2^levels).
    pub width: usize,
    pub height: usize,
    /// The swap threshold, in standard deviations of each feature (0: the input, shifted).
    pub threshold: f32,
    pub seed: u64,
}

/// Features per pixel and level in 2D: 6 filters × 3 channels.
const FEATURES: usize = 18;
/// The coarsest level keeps at least this many pixels on its shorter side (1: down to a
/// single row or column, as De Bonet's pyramids; with 4 the coarsest level's independent
/// draws showed as block seams on turbulence).
const TOP_SIDE: usize = 1;
/// Purpose keys of the random draws.
const TOP: u64 = 0x57A_0001;
const DRAW: u64 = 0x57A_0002;

/// Levels of a pyramid over a `w`×`h` image: halvings while both sides stay even and the
/// shorter side keeps at least `TOP_SIDE` pixels.
pub fn levels_for(w: usize, h: usize) -> usize {
    let mut n = 0;
    let (mut w, mut h) = (w, h);
    while w % 2 == 0 && h % 2 == 0 && w.min(h) / 2 >= TOP_SIDE {
        w /= 2;
        h /= 2;
        n += 1;
    }
    n
}

/// Synthesises a new texture from `input` (see the module comment).
///
/// ```
/// use lumitex::synth::{synthesize, Image, Synthesis};
/// let mut img = Image::new(32, 32);
/// for (i, p) in img.pixels.iter_mut().enumerate() {
///     *p = glam::Vec3::splat(((i * 7919) % 256) as f32 / 255.0);
/// }
/// let req = Synthesis { width: 64, height: 64, threshold: 0.5, seed: 1 };
/// let out = synthesize(&img, &req).unwrap();
/// assert_eq!((out.width, out.height), (64, 64));
/// ```
pub fn synthesize(input: &Image, req: &Synthesis) -> Result<Image> {
    let levels = check(input, req)?;
    // Step 1: analysis.
    let gauss = gaussian_pyramid(input, levels);
    let laplace = laplacians(&gauss);
    let features: Vec<Features> = gauss
        .iter()
        .enumerate()
        .map(|(k, g)| {
            if k == 0 {
                // The finest level is never a parent: no features.
                Features::empty(g.width, g.height)
            } else {
                Features::new(g.width, g.height, FEATURES, features_of(g))
            }
        })
        .collect();
    // Step 2: the sources, coarse to fine; step 3: the collapse.
    let sources = draw_sources(
        &features,
        (req.width, req.height),
        req.threshold,
        req.seed,
        Distance::EachFeature,
    );
    let mut out = collapse(&laplace, &sources, (req.width, req.height));
    for p in &mut out.pixels {
        *p = p.clamp(Vec3::ZERO, Vec3::ONE);
    }
    Ok(out)
}

/// Fig 4.3's filters on a Gaussian level: G, ∂x, ∂y, ∂xx, ∂yy, ∂xy per channel (central
/// differences of the blurred level: the derivatives of the Gaussian it was filtered by).
fn features_of(g: &Image) -> Vec<f32> {
    (0..g.width * g.height)
        .into_par_iter()
        .flat_map_iter(|i| {
            let (x, y) = ((i % g.width) as isize, (i / g.width) as isize);
            let c = g.at(x, y);
            let (l, r, u, d) = (
                g.at(x - 1, y),
                g.at(x + 1, y),
                g.at(x, y - 1),
                g.at(x, y + 1),
            );
            let gx = (r - l) * 0.5;
            let gy = (d - u) * 0.5;
            let gxx = r - c * 2.0 + l;
            let gyy = d - c * 2.0 + u;
            let gxy = (g.at(x + 1, y + 1) - g.at(x + 1, y - 1) - g.at(x - 1, y + 1)
                + g.at(x - 1, y - 1))
                * 0.25;
            [c, gx, gy, gxx, gyy, gxy]
                .into_iter()
                .flat_map(|v| v.to_array())
        })
        .collect()
}

/// Checks a request against its input; the pyramid's level count.
fn check(input: &Image, req: &Synthesis) -> Result<usize> {
    if input.width == 0 || input.height == 0 {
        return Err(Error::param("input", "the image is empty"));
    }
    check_threshold(req.threshold)?;
    let levels = levels_for(input.width, input.height);
    let m = 1usize << levels;
    if req.width == 0 || req.height == 0 || req.width % m != 0 || req.height % m != 0 {
        return Err(Error::param(
            "size",
            format!(
                "{}x{} must be a positive multiple of {m} on both sides (the input {}x{} has {levels} pyramid levels)",
                req.width, req.height, input.width, input.height
            ),
        ));
    }
    check_work(
        (req.width, req.height),
        (input.width, input.height),
        &format!(
            "{}x{} from a {}x{} input",
            req.width, req.height, input.width, input.height
        ),
    )?;
    const MAX_PIXELS: usize = 1 << 26;
    if req.width.saturating_mul(req.height) > MAX_PIXELS {
        return Err(Error::param(
            "size",
            format!(
                "{}x{} is more than {MAX_PIXELS} pixels",
                req.width, req.height
            ),
        ));
    }
    Ok(levels)
}

fn check_threshold(t: f32) -> Result<()> {
    if t.is_finite() && t >= 0.0 {
        Ok(())
    } else {
        Err(Error::param(
            "threshold",
            format!("{t} must be a finite number ≥ 0"),
        ))
    }
}

/// Most candidate comparisons allowed at the finest level (every synthesised parent with
/// every analysis parent, in the worst case that every candidate matches).
const MAX_COMPARISONS: u64 = 1 << 37;

/// Refuses a synthesis whose finest level could compare more than [`MAX_COMPARISONS`]
/// pairs of parents.
fn check_work(out: (usize, usize), input: (usize, usize), what: &str) -> Result<()> {
    let work =
        (out.0 as u64 * out.1 as u64 / 4).saturating_mul(input.0 as u64 * input.1 as u64 / 4);
    if work > MAX_COMPARISONS {
        return Err(Error::param(
            "size",
            format!(
                "{what} needs {work} candidate comparisons at the finest level, more than {MAX_COMPARISONS} (hours on 2 cores): use a smaller input or output"
            ),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The sampling step, shared by 2D and 4D.

/// One analysis level as the sampling sees it: a feature vector of `stride` numbers per
/// pixel of a `width`×`height` grid, and each feature's standard deviation over the level.
pub(crate) struct Features {
    pub width: usize,
    pub height: usize,
    stride: usize,
    values: Vec<f32>,
    /// 1 / each feature's standard deviation (the deviation floored at 10⁻⁴).
    inv_sigma: Vec<f32>,
    sigma: Vec<f32>,
}

impl Features {
    /// Features `values` (`stride` per pixel, row-major), their deviations measured here.
    pub fn new(width: usize, height: usize, stride: usize, values: Vec<f32>) -> Features {
        debug_assert_eq!(values.len(), width * height * stride);
        let n = (width * height) as f64;
        let sigma: Vec<f32> = (0..stride)
            .into_par_iter()
            .map(|j| {
                let column = || values.iter().skip(j).step_by(stride.max(1));
                let mean = column().map(|&f| f64::from(f)).sum::<f64>() / n;
                let var = column()
                    .map(|&f| (f64::from(f) - mean).powi(2))
                    .sum::<f64>()
                    / n;
                (var.sqrt() as f32).max(1e-4)
            })
            .collect();
        Features {
            width,
            height,
            stride,
            values,
            inv_sigma: sigma.iter().map(|s| 1.0 / s).collect(),
            sigma,
        }
    }

    /// A level that is never compared (the finest): only its size.
    pub fn empty(width: usize, height: usize) -> Features {
        Features {
            width,
            height,
            stride: 0,
            values: Vec::new(),
            inv_sigma: Vec::new(),
            sigma: Vec::new(),
        }
    }

    #[inline]
    fn at(&self, x: usize, y: usize) -> &[f32] {
        let i = (y * self.width + x) * self.stride;
        &self.values[i..i + self.stride]
    }

    /// Bytes held.
    pub fn bytes(&self) -> u64 {
        ((self.values.len() + 2 * self.sigma.len()) * 4) as u64
    }
}

/// When an analysis parent's features are close enough to a synthesised parent's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Distance {
    /// Every feature within t × its deviation (De Bonet's per-feature test; 2D).
    EachFeature,
    /// The root mean square of the differences, each over its deviation, within t (the
    /// thesis's "sum distance"; 4D, whose vectors hold hundreds of features per level:
    /// with the per-feature test only the pixel itself would ever match).
    Rms,
}

impl Distance {
    /// Whether `a` and `b` (features of `lv`) are within `t`.
    #[inline]
    fn within(self, lv: &Features, a: &[f32], b: &[f32], t: f32) -> bool {
        match self {
            Distance::EachFeature => a
                .iter()
                .zip(b)
                .zip(&lv.sigma)
                .all(|((x, y), s)| (x - y).abs() <= t * s),
            Distance::Rms => {
                let limit = t * t * lv.stride as f32;
                let mut sum = 0f32;
                for ((x, y), r) in a.iter().zip(b).zip(&lv.inv_sigma) {
                    let d = (x - y) * r;
                    sum += d * d;
                    if sum > limit {
                        return false;
                    }
                }
                true
            }
        }
    }
}

/// A source map: for each synthesised pixel, its analysis pixel (x, y) at the same level.
pub(crate) type Sources = Vec<(u32, u32)>;

/// Step 2 of the module comment: the sources of every level of a synthesis of size
/// `out` (the finest level's), given the analysis levels' features (index 0 the finest,
/// whose features are never compared), by level (index 0 the finest).
pub(crate) fn draw_sources(
    features: &[Features],
    out: (usize, usize),
    threshold: f32,
    seed: u64,
    distance: Distance,
) -> Vec<Sources> {
    let levels = features.len() - 1;
    // The coarsest level: at threshold 0 the input's, shifted by a seeded offset
    // (repeated); above it, each pixel drawn from anywhere in the input's coarsest level.
    let top = &features[levels];
    let (tw, th) = (out.0 >> levels, out.1 >> levels);
    let mut rng = Rng::keyed(seed, TOP, 0);
    let (ox, oy) = (
        rng.below(top.width as u64) as u32,
        rng.below(top.height as u64) as u32,
    );
    let first: Sources = (0..tw * th)
        .map(|i| {
            let (x, y) = ((i % tw) as u32, (i / tw) as u32);
            if threshold > 0.0 {
                let mut r = Rng::keyed(seed, TOP, 1 + i as u64);
                (
                    r.below(top.width as u64) as u32,
                    r.below(top.height as u64) as u32,
                )
            } else {
                ((x + ox) % top.width as u32, (y + oy) % top.height as u32)
            }
        })
        .collect();
    let mut by_level = vec![Sources::new(); levels + 1];
    by_level[levels] = first;
    for k in (0..levels).rev() {
        by_level[k] = draw_level(features, k, &by_level, out, threshold, seed, distance);
    }
    by_level
}

/// The sources of level `k`, given those of every coarser level in `by_level`.
fn draw_level(
    a: &[Features],
    k: usize,
    by_level: &[Sources],
    out: (usize, usize),
    threshold: f32,
    seed: u64,
    distance: Distance,
) -> Sources {
    let levels = a.len() - 1;
    let (w, h) = (out.0 >> k, out.1 >> k);
    let (pw, ph) = (w / 2, h / 2);
    // Finer levels offer ever more candidates (4× per level), so their threshold
    // tightens: T·(k + 1)/levels, the full T just below the coarsest level.
    let t = threshold * (k + 1) as f32 / levels as f32;
    // Depth d of a parent's vector is level k + 1 + d; the deepest is the coarsest level.
    let deepest = levels - (k + 1);
    // The parent feature vector of synthesised parent (px, py) at level k + 1 … levels —
    // the features of its own and its ancestors' sources, gathered once per parent.
    let parent_vector = |px: usize, py: usize| -> Vec<&[f32]> {
        (0..=deepest)
            .map(|d| {
                let j = k + 1 + d;
                let sw = out.0 >> j;
                let (ax, ay) = by_level[j][(py >> d) * sw + (px >> d)];
                a[j].at(ax as usize, ay as usize)
            })
            .collect()
    };
    // Each synthesised parent's four children draw, uniformly among the analysis
    // parents that match it (reservoir sampling over them in raster order, one draw
    // stream per child), that parent's child at their own offset; where none matches
    // (possible above threshold 0: the parent's own source need not match its
    // ancestors' sources), the parent's own source continues.
    let picked: Vec<[(u32, u32); 4]> = (0..pw * ph)
        .into_par_iter()
        .map(|i| {
            let (px, py) = (i % pw, i / pw);
            let mut rng: [Rng; 4] = std::array::from_fn(|c| {
                let child = (2 * py + c / 2) * w + 2 * px + c % 2;
                Rng::keyed(seed, DRAW, ((k as u64) << 40) | child as u64)
            });
            let mut chosen = [by_level[k + 1][i]; 4];
            let own = parent_vector(px, py);
            let matches = matching_parents(a, k, &own, t, distance);
            for (n, &cand) in (1u64..).zip(&matches) {
                for c in 0..4 {
                    if rng[c].below(n) == 0 {
                        chosen[c] = cand;
                    }
                }
            }
            chosen
        })
        .collect();
    let mut sources = vec![(0u32, 0u32); w * h];
    for (i, ch) in picked.iter().enumerate() {
        let (px, py) = (i % pw, i / pw);
        for (c, &(cx, cy)) in ch.iter().enumerate() {
            let (dx, dy) = (c % 2, c / 2);
            sources[(2 * py + dy) * w + 2 * px + dx] = (2 * cx + dx as u32, 2 * cy + dy as u32);
        }
    }
    sources
}

/// The analysis pixels at level k + 1 whose own and ancestors' features lie within `t` of
/// `own` (depth d: level k + 1 + d), in raster order. Found top down — the coarsest
/// level's matches, then their children that match at the next level, and so on — which
/// visits only the descendants of matching ancestors, the same set as testing every pixel.
fn matching_parents(
    a: &[Features],
    k: usize,
    own: &[&[f32]],
    t: f32,
    distance: Distance,
) -> Vec<(u32, u32)> {
    let deepest = own.len() - 1;
    let top = &a[k + 1 + deepest];
    let mut cands: Vec<(u32, u32)> = (0..top.height)
        .flat_map(|y| (0..top.width).map(move |x| (x as u32, y as u32)))
        .filter(|&(x, y)| distance.within(top, own[deepest], top.at(x as usize, y as usize), t))
        .collect();
    for d in (0..deepest).rev() {
        let lv = &a[k + 1 + d];
        cands = cands
            .iter()
            .flat_map(|&(x, y)| (0..4u32).map(move |c| (2 * x + c % 2, 2 * y + c / 2)))
            .filter(|&(x, y)| distance.within(lv, own[d], lv.at(x as usize, y as usize), t))
            .collect();
    }
    cands.sort_unstable_by_key(|&(x, y)| (y, x));
    cands
}

/// Step 3: the synthesised pyramid collapsed: level by level from the coarsest, the
/// coarser result expanded plus each pixel's source coefficient (`laplace` by level,
/// index 0 the finest; the last level is the low-pass residual); `out` is the finest
/// level's size.
pub(crate) fn collapse<P: Pixel>(
    laplace: &[Image<P>],
    sources: &[Sources],
    out: (usize, usize),
) -> Image<P> {
    let levels = laplace.len() - 1;
    let coefficient = |k: usize, &(x, y): &(u32, u32)| {
        let l = &laplace[k];
        l.pixels[y as usize * l.width + x as usize]
    };
    let mut img = Image {
        width: out.0 >> levels,
        height: out.1 >> levels,
        pixels: sources[levels]
            .iter()
            .map(|s| coefficient(levels, s))
            .collect(),
    };
    for k in (0..levels).rev() {
        let e = expand(&img);
        img = Image {
            width: e.width,
            height: e.height,
            pixels: e
                .pixels
                .iter()
                .zip(&sources[k])
                .map(|(c, s)| *c + coefficient(k, s))
                .collect(),
        };
    }
    img
}

// ---------------------------------------------------------------------------------------
// Pyramids (Burt and Adelson), toroidal.

/// The Gaussian pyramid: the image and `levels` reductions of it, finest first.
pub(crate) fn gaussian_pyramid<P: Pixel>(img: &Image<P>, levels: usize) -> Vec<Image<P>> {
    let mut gauss = vec![img.clone()];
    for _ in 0..levels {
        let next = reduce(gauss.last().expect("a level"));
        gauss.push(next);
    }
    gauss
}

/// The Laplacian pyramid of a Gaussian one: each level minus the next expanded; the
/// last level is the Gaussian's own (the low-pass residual).
pub(crate) fn laplacians<P: Pixel>(gauss: &[Image<P>]) -> Vec<Image<P>> {
    let levels = gauss.len() - 1;
    (0..=levels)
        .map(|k| {
            let g = &gauss[k];
            if k < levels {
                let e = expand(&gauss[k + 1]);
                Image {
                    pixels: g
                        .pixels
                        .iter()
                        .zip(&e.pixels)
                        .map(|(a, b)| *a - *b)
                        .collect(),
                    ..g.clone()
                }
            } else {
                g.clone()
            }
        })
        .collect()
}

/// The 5-tap binomial filter [1 4 6 4 1]/16 along x then y, toroidal.
fn blur<P: Pixel>(img: &Image<P>) -> Image<P> {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let pass = |src: &Image<P>, dx: isize, dy: isize| {
        let mut out = Image::new(src.width, src.height);
        out.pixels
            .par_chunks_mut(src.width)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.iter_mut().enumerate() {
                    *px = (-2..=2isize)
                        .map(|k| {
                            src.at(x as isize + k * dx, y as isize + k * dy) * K[(k + 2) as usize]
                        })
                        .sum();
                }
            });
        out
    };
    pass(&pass(img, 1, 0), 0, 1)
}

/// REDUCE: blur, then keep every other pixel.
fn reduce<P: Pixel>(img: &Image<P>) -> Image<P> {
    let b = blur(img);
    let (w, h) = (img.width / 2, img.height / 2);
    let mut out = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            out.pixels[y * w + x] = b.pixels[2 * y * img.width + 2 * x];
        }
    }
    out
}

/// EXPAND: twice the size, zeros between samples, blurred with 4× the filter (Burt and
/// Adelson), toroidal.
fn expand<P: Pixel>(img: &Image<P>) -> Image<P> {
    let (w, h) = (img.width * 2, img.height * 2);
    let mut up = Image::new(w, h);
    for y in 0..img.height {
        for x in 0..img.width {
            up.pixels[2 * y * w + 2 * x] = img.pixels[y * img.width + x] * 4.0;
        }
    }
    blur(&up)
}

/// The normalised autocorrelation of an image's luminance at a toroidal lag: 1 where the
/// image repeats with that period, near 0 where it does not (the repetition measure of
/// issue 15: a tiled texture's peak at the tile period).
pub fn autocorrelation(img: &Image, lag: (isize, isize)) -> f32 {
    let lum: Vec<f32> = img
        .pixels
        .iter()
        .map(|p| crate::color::luminance(p.x, p.y, p.z))
        .collect();
    let n = lum.len() as f64;
    let mean = lum.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let (w, h) = (img.width as isize, img.height as isize);
    let (mut num, mut den) = (0f64, 0f64);
    for y in 0..h {
        for x in 0..w {
            let a = f64::from(lum[(y * w + x) as usize]) - mean;
            let (bx, by) = ((x + lag.0).rem_euclid(w), (y + lag.1).rem_euclid(h));
            let b = f64::from(lum[(by * w + bx) as usize]) - mean;
            num += a * b;
            den += a * a;
        }
    }
    if den > 0.0 {
        (num / den) as f32
    } else {
        1.0
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn noise(w: usize, h: usize, seed: u64) -> Image {
        let mut img = Image::new(w, h);
        let mut r = Rng::keyed(seed, 1, 2);
        for p in &mut img.pixels {
            *p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
        }
        // Smooth a little so that it has structure at several scales.
        blur(&img)
    }

    #[test]
    fn reduce_then_expand_keeps_a_constant_and_levels_halve() {
        let mut img = Image::new(16, 8);
        img.pixels.iter_mut().for_each(|p| *p = Vec3::splat(0.3));
        let r = reduce(&img);
        assert_eq!((r.width, r.height), (8, 4));
        assert!(r
            .pixels
            .iter()
            .all(|p| (*p - Vec3::splat(0.3)).abs().max_element() < 1e-6));
        let e = expand(&r);
        assert!(e
            .pixels
            .iter()
            .all(|p| (*p - Vec3::splat(0.3)).abs().max_element() < 1e-6));
        assert_eq!(levels_for(64, 32), 5);
        assert_eq!(levels_for(100, 100), 2);
        assert_eq!(levels_for(7, 9), 0);
    }

    #[test]
    fn threshold_zero_at_the_inputs_size_is_the_input_shifted() {
        let img = noise(32, 32, 5);
        let req = Synthesis {
            width: 32,
            height: 32,
            threshold: 0.0,
            seed: 9,
        };
        let out = synthesize(&img, &req).unwrap();
        // Find the shift from one pixel, then check every pixel.
        let shift = (0..32 * 32)
            .find(|&i| {
                let (dx, dy) = ((i % 32) as isize, (i / 32) as isize);
                (0..32 * 32).all(|j| {
                    let (x, y) = ((j % 32) as isize, (j / 32) as isize);
                    (out.at(x, y) - img.at(x + dx, y + dy)).abs().max_element() < 1e-4
                })
            })
            .expect("the output is a toroidal shift of the input");
        eprintln!("shift {shift}");
    }

    fn req(w: usize, h: usize, threshold: f32, seed: u64) -> Synthesis {
        Synthesis {
            width: w,
            height: h,
            threshold,
            seed,
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_texture_on_any_thread_count() {
        let img = noise(32, 32, 7);
        let r = req(64, 64, 3.0, 3);
        let a = synthesize(&img, &r).unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = one.install(|| synthesize(&img, &r).unwrap());
        assert!(a == b, "one thread and many differ");
        let c = synthesize(&img, &req(64, 64, 3.0, 4)).unwrap();
        assert!(a != c, "another seed rearranges");
    }

    /// Mean and variance of each channel of a level's Laplacian coefficients.
    fn subband_stats(img: &Image) -> Vec<(Vec3, Vec3)> {
        laplacian_stats(img, levels_for(img.width, img.height).min(3))
    }

    /// Mean and variance of each channel of the coefficients of each level of `img`'s
    /// Laplacian pyramid of `levels` levels (the last: the low-pass residual).
    pub(crate) fn laplacian_stats(img: &Image, levels: usize) -> Vec<(Vec3, Vec3)> {
        laplacians(&gaussian_pyramid(img, levels))
            .iter()
            .map(|l| {
                let n = l.pixels.len() as f32;
                let mean = l.pixels.iter().copied().sum::<Vec3>() / n;
                let var = l
                    .pixels
                    .iter()
                    .map(|p| (*p - mean) * (*p - mean))
                    .sum::<Vec3>()
                    / n;
                (mean, var)
            })
            .collect()
    }

    #[test]
    fn a_synthesised_texture_keeps_the_inputs_subband_statistics_and_tiles() {
        // Its coefficients are the input's, redrawn: per band-pass level and channel the variance
        // stays within 35 % (the draw is uniform among matches, not among all pixels, so
        // not exactly equal) and the mean within 0.02; the histogram of the finest level
        // (16 bins over the input's range) within 0.25 in L1.
        // The low-pass residual (the last level, 8×8 pixels of the input) is a draw of a
        // few dozen pixels: its mean within 0.05, its variance not compared.
        let img = noise(64, 64, 11);
        let out = synthesize(&img, &req(128, 128, 0.8, 5)).unwrap();
        let (sa, sb) = (subband_stats(&img), subband_stats(&out));
        let last = sa.len() - 1;
        assert!((sa[last].0 - sb[last].0).abs().max_element() < 0.05);
        for (k, ((ma, va), (mb, vb))) in sa.into_iter().zip(sb).enumerate().take(last) {
            assert!(
                (ma - mb).abs().max_element() < 0.02,
                "level {k}: {ma} vs {mb}"
            );
            let ratio = vb / va.max(Vec3::splat(1e-9));
            assert!(
                ratio.min_element() > 0.65 && ratio.max_element() < 1.35,
                "level {k}: variance ratio {ratio}"
            );
        }
        let hist = |img: &Image, lo: f32, hi: f32| {
            let mut h = [0f32; 16];
            for p in &img.pixels {
                for c in p.to_array() {
                    let b = (((c - lo) / (hi - lo)) * 16.0).clamp(0.0, 15.0) as usize;
                    h[b] += 1.0;
                }
            }
            let n = (img.pixels.len() * 3) as f32;
            h.map(|x| x / n)
        };
        let lo = img
            .pixels
            .iter()
            .map(|p| p.min_element())
            .fold(1.0, f32::min);
        let hi = img
            .pixels
            .iter()
            .map(|p| p.max_element())
            .fold(0.0, f32::max);
        let (ha, hb) = (hist(&img, lo, hi), hist(&out, lo, hi));
        let l1: f32 = ha.iter().zip(&hb).map(|(a, b)| (a - b).abs()).sum();
        assert!(l1 < 0.25, "histogram L1 {l1}");
        // It tiles: steps across its wrap (last column → first, last row → first) are no
        // larger than steps across the interior lines that meet the same way — those on
        // the coarsest level's pixel boundaries (every 2^levels pixels), where pixels of
        // different draws meet — within 20 %.
        let step = |a: Vec3, b: Vec3| (a - b).abs().element_sum() / 3.0;
        let (w, h) = (out.width as isize, out.height as isize);
        let m = 1isize << levels_for(64, 64);
        let (mut inside, mut ni, mut wrap, mut nw) = (0f32, 0, 0f32, 0);
        for y in 0..h {
            for x in 0..w {
                for (dx, dy) in [(1, 0), (0, 1)] {
                    let (ex, ey) = (x + dx, y + dy);
                    let on_line = (dx == 1 && ex % m == 0) || (dy == 1 && ey % m == 0);
                    if !on_line {
                        continue;
                    }
                    let d = step(out.at(x, y), out.at(ex, ey));
                    if ex == w || ey == h {
                        wrap += d;
                        nw += 1;
                    } else {
                        inside += d;
                        ni += 1;
                    }
                }
            }
        }
        let ratio = (wrap / nw as f32) / (inside / ni as f32);
        assert!(ratio < 1.2, "wrap step ÷ interior step {ratio}");
    }

    #[test]
    fn bad_requests_are_refused_by_name() {
        let img = noise(32, 32, 1);
        let e = synthesize(&img, &req(64, 64, f32::NAN, 1)).unwrap_err();
        assert!(e.to_string().contains("threshold"), "{e}");
        let e = synthesize(&img, &req(60, 64, 0.5, 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("size") && e.contains("multiple of 32"), "{e}");
        let e = synthesize(&Image::new(0, 0), &req(8, 8, 0.5, 1)).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        // Refused before any work: 2048² from 1024² is 2.7·10¹¹ comparisons.
        let e = synthesize(&Image::new(1024, 1024), &req(2048, 2048, 0.5, 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("size") && e.contains("comparisons"), "{e}");
    }

    #[test]
    fn synthesis_lowers_the_repeat_of_a_tiled_input() {
        // The input repeated twice each way (threshold 0) correlates perfectly with itself
        // at the input's period; a synthesis at threshold 3 much less.
        let img = noise(64, 64, 21);
        let tiled = synthesize(&img, &req(128, 128, 0.0, 1)).unwrap();
        let r0 = autocorrelation(&tiled, (64, 0));
        assert!(r0 > 0.999, "{r0}");
        let out = synthesize(&img, &req(128, 128, 3.0, 1)).unwrap();
        let r = autocorrelation(&out, (64, 0)).max(autocorrelation(&out, (0, 64)));
        assert!(r < 0.5, "{r}");
        // And an unrelated lag of the input itself is near zero (the measure's floor).
        assert!(autocorrelation(&img, (17, 9)).abs() < 0.2);
    }
}
