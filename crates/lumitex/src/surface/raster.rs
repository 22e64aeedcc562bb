//! Primary visibility by binning triangles into screen strips: for camera rays, "which
//! triangles does the ray through this pixel cross, and where" is answered by projecting
//! each triangle, and ray-testing (Möller–Trumbore, exactly as a BVH would) only the pixels
//! near its projection. For a frame of camera rays this replaces one BVH traversal per
//! pixel by a few triangle tests per covered pixel: each triangle visits, row by row,
//! only the columns its edges span, and skips pixels whose kept crossings are all nearer
//! than its nearest vertex. Strips of `STRIP` whole rows are
//! processed in parallel, each writing its rows of the result in place, and each pixel
//! keeps its nearest crossings with ties broken by triangle index, so the result is
//! identical on any thread count. Pass 1 of the light texture renderer bins the inner
//! surface and its shell in one pass over the strips ([`camera_crossings`]), which also
//! lists the pixels it must trace.

use glam::Vec3;
use rayon::prelude::*;

use crate::lightfield::view::CameraRays;
use crate::lightfield::Ray;

/// Rows of pixels per strip: a strip's rays and crossings (500 wide: 96 KB and 64 KB)
/// stay in a core's cache while its triangles are tested. Was square 64-pixel tiles,
/// gathered and then scattered into rows; strips write their rows where they lie.
const STRIP: u32 = 8;

/// No crossing: what a pixel holds before (and without) any.
const NONE: (f32, u32) = (f32::INFINITY, u32::MAX);

/// The nearest `K` crossings (t, triangle) of every pixel's ray, nearest first, row by
/// row into `out` (resized to the frame; its memory is reused from frame to frame);
/// crossings closer than a relative 1e-5 to a kept one are the same crossing (a shared
/// edge) and not kept twice. `to_object` maps a camera ray into the triangles' frame
/// (with the same t). `keep` limits what a pixel keeps ([`Keep`]; `None`: every
/// crossing). `false` when some triangle is not wholly in front of the
/// eye (then use the BVH; `out` is then left empty).
pub fn nearest_crossings<const K: usize>(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    rays: &CameraRays,
    to_world: &(dyn Fn(Vec3) -> Vec3 + Sync),
    to_object: &(dyn Fn(&Ray) -> Ray + Sync),
    keep: Option<&Keep>,
    out: &mut Vec<[(f32, u32); K]>,
) -> bool {
    let Some(binning) = Binning::new(positions, triangles, rays, to_world) else {
        out.clear();
        return false;
    };
    let w = rays.width();
    // Step 3: each strip tests its triangles against the camera rays of the pixels near
    // them, writing its own rows. Each strip empties its own rows (in parallel, and into
    // its cache) before its tests; the buffer keeps its length from frame to frame.
    out.resize((w * rays.height()) as usize, [NONE; K]);
    out.par_chunks_mut((w * STRIP) as usize)
        .enumerate()
        .for_each_init(Scratch::default, |scratch, (b, best)| {
            best.fill([NONE; K]);
            let Some(span) = binning.span(b) else {
                return;
            };
            let first = b * (w * STRIP) as usize;
            scratch.far.clear();
            if let Some(c) = keep {
                let n = best.len();
                scratch
                    .far
                    .extend((first..first + n).map(|i| (c.before)(i)));
            }
            let bound = match keep {
                None => Bound::Every,
                Some(Keep { limited: None, .. }) => Bound::Before,
                Some(Keep {
                    limited: Some(l), ..
                }) => Bound::BeforeMarked(l),
            };
            scratch.object_rays(rays, span, b, best.len(), to_object);
            binning.strip(b, span, bound, scratch, best);
        });
    true
}

/// What the binning found for a frame of camera rays ([`camera_crossings`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binned {
    /// Nothing: a triangle of the inner surface is not wholly in front of the eye (use
    /// the BVH for every ray).
    Nothing,
    /// The inner surface's crossings; the shell's, if one was given, not (one of its
    /// triangles is not wholly in front of the eye).
    Inner,
    /// The inner surface's and the shell's.
    InnerAndShell,
}

/// A tessellation to bin: its vertices and triangles.
#[derive(Clone, Copy)]
pub struct Tessellation<'a> {
    pub positions: &'a [Vec3],
    pub triangles: &'a [[u32; 3]],
}

/// Pass 1's binning (`texture::render`), strip by strip: every camera ray's nearest
/// crossing of the inner surface into `inner` ([`nearest_crossings`] with K = 1), and with
/// a shell its nearest [`SHELL_CROSSINGS`] of the shell in front of that crossing into
/// `shell` — where the ray meets the inner surface, only of the shell's triangles marked
/// in `away` (`Keep::limited`) —, and the pixels whose ray crosses either, in order, into
/// `crossed`. The same crossings as [`nearest_crossings`] run on each in turn, to the
/// bit; one pass over the strips instead of three over the frame: the two share their
/// camera rays, and the shell's limits and the list of crossed pixels are read from the
/// strip's rows while they are in cache. What was binned ([`Binned`]); `crossed` is left
/// empty unless everything asked for was.
///
/// [`SHELL_CROSSINGS`]: crate::surface::SHELL_CROSSINGS
#[allow(clippy::too_many_arguments)]
pub fn camera_crossings(
    surface: Tessellation,
    shell: Option<(Tessellation, &[bool])>,
    rays: &CameraRays,
    to_world: &(dyn Fn(Vec3) -> Vec3 + Sync),
    to_object: &(dyn Fn(&Ray) -> Ray + Sync),
    inner: &mut Vec<[(f32, u32); 1]>,
    outer: &mut Vec<[(f32, u32); crate::surface::SHELL_CROSSINGS]>,
    crossed: &mut Vec<u32>,
) -> Binned {
    const S: usize = crate::surface::SHELL_CROSSINGS;
    crossed.clear();
    let Some(binning) = Binning::new(surface.positions, surface.triangles, rays, to_world) else {
        inner.clear();
        outer.clear();
        return Binned::Nothing;
    };
    let asked = shell.is_some();
    let shell = shell.and_then(|(t, away)| {
        Some((
            Binning::new(t.positions, t.triangles, rays, to_world)?,
            away,
        ))
    });
    if shell.is_none() {
        outer.clear();
    }
    let (w, h) = (rays.width(), rays.height());
    let rows = (w * STRIP) as usize;
    inner.resize((w * h) as usize, [NONE; 1]);
    if shell.is_some() {
        outer.resize((w * h) as usize, [NONE; S]);
    }
    // Without a shell the strips zip with empty rows.
    let outer_rows: Vec<&mut [[(f32, u32); S]]> = if shell.is_some() {
        outer.chunks_mut(rows).collect()
    } else {
        (0..inner.len().div_ceil(rows))
            .map(|_| Default::default())
            .collect()
    };
    let lists: Vec<Vec<u32>> = inner
        .par_chunks_mut(rows)
        .zip(outer_rows)
        .enumerate()
        .map_init(Scratch::default, |scratch, (b, (near, far_side))| {
            near.fill([NONE; 1]);
            far_side.fill([NONE; S]);
            let mut list = Vec::new();
            // The camera rays of the columns either tessellation spans in this strip
            // (the same rays, bit for bit, whichever columns are made).
            let span = match (binning.span(b), shell.as_ref().and_then(|(s, _)| s.span(b))) {
                (Some(a), Some(c)) => (a.0.min(c.0), a.1.max(c.1)),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => return list,
            };
            scratch.object_rays(rays, span, b, near.len(), to_object);
            // The inner surface: every crossing.
            binning.strip(b, span, Bound::Every, scratch, near);
            // The shell: in front of the inner surface's crossing, from the triangles
            // facing away where there is one.
            if let Some((sh, away)) = &shell {
                scratch.far.clear();
                scratch.far.extend(near.iter().map(|c| c[0].0));
                sh.strip(b, span, Bound::BeforeMarked(away), scratch, far_side);
            }
            // The pixels whose ray crosses either, read while the rows are in cache.
            let first = (b * rows) as u32;
            list.extend(
                near.iter()
                    .enumerate()
                    .filter(|(k, c)| {
                        c[0].0.is_finite() || far_side.get(*k).is_some_and(|s| s[0].0.is_finite())
                    })
                    .map(|(k, _)| first + k as u32),
            );
            list
        })
        .collect();
    if asked && shell.is_none() {
        // The BVH finds the shell's crossings, so every pixel is traced: no list.
        return Binned::Inner;
    }
    crossed.extend(lists.into_iter().flatten());
    if asked {
        Binned::InnerAndShell
    } else {
        Binned::Inner
    }
}

/// Steps 1 and 2 for one tessellation and a frame of camera rays: every triangle's
/// screen footprint, and per strip the triangles that reach it, in index order (each
/// pixel meets its triangles in that order, whatever the thread count), with the
/// columns they span.
struct Binning<'a> {
    positions: &'a [Vec3],
    triangles: &'a [[u32; 3]],
    prints: Vec<Option<Footprint>>,
    bins: Vec<Vec<u32>>,
    spans: Vec<(u32, u32)>,
    width: u32,
}

impl<'a> Binning<'a> {
    /// `None` when a vertex is not in front of the eye.
    fn new(
        positions: &'a [Vec3],
        triangles: &'a [[u32; 3]],
        rays: &CameraRays,
        to_world: &(dyn Fn(Vec3) -> Vec3 + Sync),
    ) -> Option<Binning<'a>> {
        let (w, h) = (rays.width(), rays.height());
        let strips = h.div_ceil(STRIP);
        // Step 1: every vertex projected once (a vertex is shared by about six
        // triangles), then every triangle's screen footprint: pixel bounds, inward edge
        // lines and nearest depth (`None` when it is off screen); give up if a vertex
        // is not in front of the eye.
        let projected: Vec<Option<(f32, f32, f32)>> = positions
            .par_iter()
            .map(|&p| rays.project_deep(to_world(p)))
            .collect();
        let prints = triangles
            .par_iter()
            .map(|t| {
                let mut v = [(0.0f32, 0.0f32); 3];
                let mut z = f32::INFINITY;
                for (k, &i) in t.iter().enumerate() {
                    let (x, y, d) = projected[i as usize]?;
                    v[k] = (x, y);
                    z = z.min(d);
                }
                Some(Footprint::new(v, z, w, h))
            })
            .collect::<Option<Vec<Option<Footprint>>>>()?;
        // Step 2: triangles per strip, in index order, and the columns they span.
        let mut bins: Vec<Vec<u32>> = vec![Vec::new(); strips as usize];
        let mut spans = vec![(u32::MAX, 0u32); strips as usize];
        for (k, f) in prints.iter().enumerate() {
            let Some(Footprint {
                bounds: [x0, y0, x1, y1],
                ..
            }) = *f
            else {
                continue;
            };
            for b in y0 / STRIP..=y1 / STRIP {
                bins[b as usize].push(k as u32);
                let s = &mut spans[b as usize];
                *s = (s.0.min(x0), s.1.max(x1));
            }
        }
        Some(Binning {
            positions,
            triangles,
            prints,
            bins,
            spans,
            width: w,
        })
    }

    /// The columns strip `b`'s triangles span (`None`: it has none).
    fn span(&self, b: usize) -> Option<(u32, u32)> {
        (!self.bins[b].is_empty()).then_some(self.spans[b])
    }

    /// Step 3 for strip `b`: its triangles tested against the camera rays of the pixels
    /// near them, kept into `best` (the strip's rows, emptied). The strip's object-frame
    /// rays are `scratch.rays`, for the columns of `span` (which holds this binning's);
    /// `bound` says which crossings a pixel keeps (the limits, if any, are
    /// `scratch.far`'s).
    fn strip<const K: usize>(
        &self,
        b: usize,
        (sx0, sx1): (u32, u32),
        bound: Bound,
        scratch: &mut Scratch,
        best: &mut [[(f32, u32); K]],
    ) {
        let Scratch {
            rays: object_rays,
            far,
            open,
        } = scratch;
        let w = self.width;
        let py0 = b as u32 * STRIP;
        let ph = best.len() as u32 / w;
        let sw = sx1 - sx0 + 1;
        debug_assert_eq!(object_rays.len(), (sw * ph) as usize);
        let keep = !matches!(bound, Bound::Every);
        let limited = match bound {
            Bound::BeforeMarked(l) => Some(l),
            Bound::Every | Bound::Before => None,
        };
        // Per row how many pixels up to each column have no limit (the only ones a
        // triangle not marked in `limited` is tested at): such a triangle skips the
        // rows where its span has none — the shell's sheet facing the eye, over the
        // inner surface's pixels.
        open.clear();
        if limited.is_some() {
            for row in far.chunks(w as usize) {
                open.push(0);
                let mut n = 0u32;
                open.extend(row.iter().map(|f| {
                    n += u32::from(*f == f32::INFINITY);
                    n
                }));
            }
        }
        for &k in &self.bins[b] {
            let Some(f) = &self.prints[k as usize] else {
                continue;
            };
            // Whether pixels with a finite limit test this triangle.
            let for_limited = limited.is_none_or(|l| l[k as usize]);
            let [x0, y0, x1, y1] = f.bounds;
            let [a, c0, c1] = self.triangles[k as usize].map(|i| self.positions[i as usize]);
            for y in y0.max(py0)..=y1.min(py0 + ph - 1) {
                let (xs, xe) = f.row(y as f32, x0, x1);
                let at = ((y - py0) * w) as usize;
                if !for_limited && xs <= xe {
                    let o = &open[at + (y - py0) as usize..];
                    if o[xe as usize + 1] == o[xs as usize] {
                        continue;
                    }
                }
                for x in xs..=xe {
                    // Pixels whose K kept crossings (or whose limit) are all nearer
                    // than any point of the triangle would not keep its crossing: not
                    // tested.
                    let far = if keep {
                        far[at + x as usize]
                    } else {
                        f32::INFINITY
                    };
                    if !f.near(x as f32, y as f32)
                        || best[((y - py0) * w + x) as usize][K - 1].0.min(far) < f.nearest
                        || far <= 0.0
                        || (far < f32::INFINITY && !for_limited)
                    {
                        continue;
                    }
                    let r = &object_rays[((y - py0) * sw + (x - sx0)) as usize];
                    let t = moller_trumbore(r, a, c0, c1);
                    if t < far {
                        insert(&mut best[((y - py0) * w + x) as usize], t, k);
                    }
                }
            }
        }
    }
}

/// Which crossings [`Binning::strip`] keeps at each pixel ([`Keep`] for a whole frame).
#[derive(Clone, Copy)]
enum Bound<'a> {
    /// Every crossing.
    Every,
    /// Those nearer than the pixel's limit (`Scratch::far`), from every triangle.
    Before,
    /// Those nearer than the pixel's limit; where the limit is finite, only from the
    /// triangles marked here (the shell's facing away, in front of the inner surface).
    BeforeMarked(&'a [bool]),
}

/// A strip's buffers, kept by each thread from strip to strip: the object-frame rays of
/// the columns its triangles span, its pixels' limits ([`Keep::before`]) and per row the
/// running count of its pixels without one (a leading 0, then one per column).
#[derive(Default)]
struct Scratch {
    rays: Vec<Ray>,
    far: Vec<f32>,
    open: Vec<u32>,
}

impl Scratch {
    /// The object-frame camera rays of columns `span` of strip `b`'s `pixels / width`
    /// rows, into `rays`.
    fn object_rays(
        &mut self,
        rays: &CameraRays,
        (sx0, sx1): (u32, u32),
        b: usize,
        pixels: usize,
        to_object: &(dyn Fn(&Ray) -> Ray + Sync),
    ) {
        let py0 = b as u32 * STRIP;
        let ph = pixels as u32 / rays.width();
        self.rays.clear();
        rays.rays_in(
            sx0..=sx1,
            py0..=py0 + ph - 1,
            |r| to_object(&r),
            &mut self.rays,
        );
    }
}

/// Which crossings each pixel of [`nearest_crossings`] keeps.
pub struct Keep<'a> {
    /// Only those nearer than `before(pixel)` (∞: all, 0: none): the shell's in front of
    /// the inner surface's hit. Triangles beyond a pixel's limit are not tested.
    pub before: &'a (dyn Fn(usize) -> f32 + Sync),
    /// Where a pixel's limit is finite, only the triangles marked here are tested
    /// (`None`: all): the shell's facing away from the eye, the only ones that can end a
    /// chord before the surface.
    pub limited: Option<&'a [bool]>,
}

/// A projected triangle: pixel bounds (inclusive, grown by [`MARGIN`]), its three edges
/// as lines a·x + b·y + c ≥ 0 inside, scaled to pixel distances, and a t below any of its
/// crossings.
struct Footprint {
    bounds: [u32; 4],
    /// `None` for a (nearly) degenerate projection: test the whole bounds.
    edges: Option<[[f32; 3]; 3]>,
    /// Its vertices' least depth less [`DEPTH_MARGIN`] of it: every camera ray reaches a
    /// point at t = its depth ([`CameraRays::project_deep`]), and a planar triangle's
    /// depth is least at a vertex, so no crossing of it has a smaller t.
    nearest: f32,
}

/// The relative allowance under a triangle's least vertex depth before a pixel's kept
/// crossings rule it out: far above the rounding of the depths and of Möller–Trumbore's
/// t (~1e-6), and above [`insert`]'s 1e-5 within which a crossing joins a kept one, so a
/// triangle is skipped only where testing it would change nothing.
const DEPTH_MARGIN: f32 = 1e-3;

/// How far outside a projected triangle a pixel centre may be and still be ray-tested (the
/// exact test decides): covers rounding in the projection, which is ~1e-4 pixel at the
/// frame sizes lumitex renders (f32 over a few thousand pixels). A pixel further than this
/// from every edge line cannot be crossed by its ray. Was 1 pixel (and bounds grown by 1):
/// 0.1 renders the example scenes byte for byte as before with fewer ray–triangle tests
/// (the untextured teapot's trace pass 24.1 → 20.8 ms at 500², one interleaved run).
const MARGIN: f32 = 0.1;

/// How much further than [`MARGIN`] from an edge line a row's span reaches
/// ([`Footprint::row`]), in pixels along the line's normal: above the rounding of `near`'s
/// sum and of the span's division (~1e-4 pixel at lumitex's frame sizes), so every pixel
/// `near` passes lies in its row's span. Was a whole pixel each side (a quarter more
/// pixels visited; the binning's strips 0.86–0.92× as long without it, frames the same).
const ROW_SLACK: f32 = 0.01;

impl Footprint {
    fn new(v: [(f32, f32); 3], depth: f32, w: u32, h: u32) -> Option<Footprint> {
        let x0 = v.iter().map(|p| p.0).fold(f32::MAX, f32::min);
        let x1 = v.iter().map(|p| p.0).fold(f32::MIN, f32::max);
        let y0 = v.iter().map(|p| p.1).fold(f32::MAX, f32::min);
        let y1 = v.iter().map(|p| p.1).fold(f32::MIN, f32::max);
        if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite())
            || x1 < -2.0
            || y1 < -2.0
            || x0 > w as f32 + 1.0
            || y0 > h as f32 + 1.0
        {
            return None;
        }
        let c = |v: f32, n: u32| (v.max(0.0) as u32).min(n - 1);
        let bounds = [
            c((x0 - MARGIN).floor(), w),
            c((y0 - MARGIN).floor(), h),
            c((x1 + MARGIN).ceil(), w),
            c((y1 + MARGIN).ceil(), h),
        ];
        let area = (v[1].0 - v[0].0) * (v[2].1 - v[0].1) - (v[1].1 - v[0].1) * (v[2].0 - v[0].0);
        let edges = (area.abs() > 1e-3).then(|| {
            let s = area.signum();
            [(0, 1), (1, 2), (2, 0)].map(|(i, j)| {
                let (dx, dy) = (v[j].0 - v[i].0, v[j].1 - v[i].1);
                let len = (dx * dx + dy * dy).sqrt().max(1e-12);
                // Inside when s·((x − xi)·dy' …) ≥ 0, as a signed distance in pixels.
                let a = -dy * s / len;
                let b = dx * s / len;
                [a, b, -(a * v[i].0 + b * v[i].1)]
            })
        });
        Some(Footprint {
            bounds,
            edges,
            nearest: depth * (1.0 - DEPTH_MARGIN),
        })
    }

    /// The columns x0..=x1 of row `y` that may hold pixels [`Footprint::near`] the
    /// triangle: the pixel centres (whole x) between where the three edge lines, moved out
    /// by [`MARGIN`] and [`ROW_SLACK`], cross the row (`near` still decides each pixel, so
    /// the pixels tested are the same as over the whole bounds). Most of a thin or
    /// slanted triangle's bounds are outside it. Empty when the start passes the end.
    /// (Rounding the ends outward instead would visit pixels `near` always rejects: see
    /// ARCHITECTURE.md, "Real time, where it stands".)
    #[inline]
    fn row(&self, y: f32, x0: u32, x1: u32) -> (u32, u32) {
        let Some(e) = &self.edges else {
            return (x0, x1);
        };
        let (mut lo, mut hi) = (x0 as f32, x1 as f32);
        for &[a, b, c] in e {
            // a·x ≥ −MARGIN − c − b·y, with the slack.
            let rhs = -(MARGIN + ROW_SLACK) - c - b * y;
            if a > 0.0 {
                lo = lo.max(rhs / a);
            } else if a < 0.0 {
                hi = hi.min(rhs / a);
            }
        }
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return (1, 0);
        }
        // Within the bounds (lo ≥ x0 ≥ 0 and hi ≤ x1 here); the whole x in [lo, hi].
        (lo.ceil() as u32, (hi.floor() as u32).min(x1))
    }

    /// Whether pixel centre (x, y) is within [`MARGIN`] of the triangle.
    #[inline]
    fn near(&self, x: f32, y: f32) -> bool {
        match &self.edges {
            None => true,
            Some(e) => e.iter().all(|[a, b, c]| a * x + b * y + c >= -MARGIN),
        }
    }
}

/// Keeps the K nearest (t, triangle), nearest first, ties by triangle index; a crossing
/// within a relative 1e-5 of a kept one is the same place (two triangles sharing an edge).
#[inline]
pub(crate) fn insert<const K: usize>(best: &mut [(f32, u32); K], t: f32, k: u32) {
    for j in 0..K {
        let (bt, bk) = best[j];
        if bt.is_finite() && (t - bt).abs() <= 1e-5 * bt.abs().max(1e-3) {
            if k < bk {
                best[j].1 = k;
            }
            return;
        }
        if t < bt {
            for m in (j + 1..K).rev() {
                best[m] = best[m - 1];
            }
            best[j] = (t, k);
            return;
        }
    }
}

/// Ray–triangle distance (Möller–Trumbore), ∞ on a miss; hits need t > 1e-5.
#[inline]
pub fn moller_trumbore(r: &Ray, a: Vec3, b: Vec3, c: Vec3) -> f32 {
    let e1 = b - a;
    let e2 = c - a;
    let p = r.dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-20 {
        return f32::INFINITY;
    }
    let inv = 1.0 / det;
    let s = r.origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return f32::INFINITY;
    }
    let q = s.cross(e1);
    let v = r.dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return f32::INFINITY;
    }
    let t = e2.dot(q) * inv;
    if t > 1e-5 {
        t
    } else {
        f32::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::view::Camera;
    use crate::surface::Surface;

    /// Every triangle against every pixel's ray, kept as [`nearest_crossings`] keeps them
    /// (the same `insert`, triangles in index order): what the binning must find.
    fn every_triangle<const K: usize>(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        rays: &CameraRays,
        keep: &Keep,
    ) -> Vec<[(f32, u32); K]> {
        let (w, h) = (rays.width(), rays.height());
        (0..w * h)
            .map(|i| {
                let mut best = [NONE; K];
                let far = (keep.before)(i as usize);
                if far > 0.0 {
                    let r = rays.ray(i % w, i / w);
                    for (k, t) in triangles.iter().enumerate() {
                        if far < f32::INFINITY && keep.limited.is_some_and(|l| !l[k]) {
                            continue;
                        }
                        let [a, b, c] = t.map(|j| positions[j as usize]);
                        let t = moller_trumbore(&r, a, b, c);
                        if t < far {
                            insert(&mut best, t, k as u32);
                        }
                    }
                }
                best
            })
            .collect()
    }

    /// A 35° camera of `width` × `height` pixels.
    fn looking_at(eye: Vec3, look_at: Vec3, width: u32, height: u32) -> Camera {
        Camera {
            eye,
            look_at,
            up: Vec3::Y,
            fov_deg: 35.0,
            width,
            height,
        }
    }

    #[test]
    fn binned_crossings_are_every_triangles_in_strips_of_any_height() {
        // The teapot from above and to the side, in a frame whose height is no multiple
        // of the strip (the last strip is short) and whose width is odd.
        let teapot = Surface::teapot();
        let (pos, tris) = teapot.tessellation();
        let camera = looking_at(
            Vec3::new(4.0, 3.0, 5.0),
            Vec3::new(0.0, 0.8, 0.0),
            61,
            STRIP * 5 + 3,
        );
        let rays = camera.rays().expect("a camera");
        let (id, same) = (|p: Vec3| p, |r: &Ray| *r);
        let mut inner = Vec::new();
        assert!(nearest_crossings::<1>(
            pos, tris, &rays, &id, &same, None, &mut inner
        ));
        let everything = Keep {
            before: &|_| f32::INFINITY,
            limited: None,
        };
        let expected = every_triangle::<1>(pos, tris, &rays, &everything);
        assert_eq!(inner, expected);
        let hits = inner.iter().filter(|c| c[0].0.is_finite()).count();
        assert!(
            hits > 400 && hits < inner.len() - 400,
            "{hits} of {}",
            inner.len()
        );
        // Two nearest, none on the pixels whose ray met the surface, and again into the
        // same buffer (reused from frame to frame); then the four nearest before a limit
        // halfway between each pixel's first two crossings, there from the odd triangles
        // only (as the shell's pass keeps those of the triangles facing away in front of
        // the inner surface), which must drop some.
        let missed = Keep {
            before: &|i: usize| {
                if inner[i][0].0.is_finite() {
                    0.0
                } else {
                    f32::INFINITY
                }
            },
            limited: None,
        };
        let mut two = vec![[(0.0, 7); 2]; 5];
        for _ in 0..2 {
            assert!(nearest_crossings::<2>(
                pos,
                tris,
                &rays,
                &id,
                &same,
                Some(&missed),
                &mut two
            ));
            assert_eq!(two, every_triangle::<2>(pos, tris, &rays, &missed));
        }
        let all = every_triangle::<4>(pos, tris, &rays, &everything);
        let odd: Vec<bool> = (0..tris.len()).map(|k| k % 2 == 1).collect();
        let halfway = Keep {
            before: &|i: usize| (all[i][0].0 + all[i][1].0) * 0.5,
            limited: Some(&odd),
        };
        let mut four = Vec::new();
        assert!(nearest_crossings::<4>(
            pos,
            tris,
            &rays,
            &id,
            &same,
            Some(&halfway),
            &mut four
        ));
        assert_eq!(four, every_triangle::<4>(pos, tris, &rays, &halfway));
        let kept =
            |c: &Vec<[(f32, u32); 4]>| c.iter().flatten().filter(|x| x.0.is_finite()).count();
        assert!(
            kept(&four) < kept(&all),
            "{} of {}",
            kept(&four),
            kept(&all)
        );
        // Limits on every pixel of the even rows (those rows then test only the odd
        // triangles: the other ones skip them whole), none on the odd rows.
        let rows = Keep {
            before: &|i: usize| match (i as u32 / rays.width()) % 2 {
                0 => ((all[i][0].0 + all[i][1].0) * 0.5).min(1e9),
                _ => f32::INFINITY,
            },
            limited: Some(&odd),
        };
        assert!(nearest_crossings::<4>(
            pos,
            tris,
            &rays,
            &id,
            &same,
            Some(&rows),
            &mut four
        ));
        assert_eq!(four, every_triangle::<4>(pos, tris, &rays, &rows));
        // A camera inside the teapot's box sees triangles behind it: no binning.
        let inside = Camera {
            eye: Vec3::new(0.0, 0.8, 0.0),
            look_at: Vec3::new(1.0, 0.8, 0.0),
            ..camera
        };
        let mut out = vec![[NONE; 1]; 3];
        assert!(!nearest_crossings::<1>(
            pos,
            tris,
            &inside.rays().expect("a camera"),
            &id,
            &same,
            None,
            &mut out
        ));
        assert!(out.is_empty());
    }

    #[test]
    fn one_pass_over_the_strips_bins_what_two_find_and_lists_the_crossed_pixels() {
        // The teapot and its shell, as pass 1 bins them: the strips' one pass against
        // `nearest_crossings` run on the surface and then on the shell (limited to the
        // triangles facing away in front of the surface's crossings), bit for bit, and
        // the pixels crossing either, in order; in a frame whose last strip is short.
        let teapot = Surface::teapot();
        let shell = teapot
            .shell(0.2, crate::surface::ScaleMap::Constant)
            .expect("a shell");
        let (pos, tris) = teapot.tessellation();
        let camera = looking_at(
            Vec3::new(5.0, 3.5, 6.5),
            Vec3::new(0.2, 1.0, 0.0),
            83,
            STRIP * 7 + 5,
        );
        let rays = camera.rays().expect("a camera");
        let (id, same) = (|p: Vec3| p, |r: &Ray| *r);
        let away = shell.faces_away_from(camera.eye);
        let surface = Tessellation {
            positions: pos,
            triangles: tris,
        };
        let outer = Tessellation {
            positions: shell.positions(),
            triangles: tris,
        };
        const S: usize = crate::surface::SHELL_CROSSINGS;
        let mut inner = Vec::new();
        assert!(nearest_crossings::<1>(
            pos, tris, &rays, &id, &same, None, &mut inner
        ));
        let before = |i: usize| inner[i][0].0;
        let keep = Keep {
            before: &before,
            limited: Some(&away),
        };
        let mut expected = Vec::new();
        assert!(nearest_crossings::<S>(
            shell.positions(),
            tris,
            &rays,
            &id,
            &same,
            Some(&keep),
            &mut expected
        ));
        let crossed_in = |sh: Option<&[[(f32, u32); S]]>| -> Vec<u32> {
            (0..inner.len() as u32)
                .filter(|&i| {
                    inner[i as usize][0].0.is_finite()
                        || sh.is_some_and(|s| s[i as usize][0].0.is_finite())
                })
                .collect()
        };
        // Twice into the same buffers (reused from frame to frame).
        let (mut a, mut b, mut list) = (vec![[NONE; 1]; 3], Vec::new(), vec![7]);
        for _ in 0..2 {
            let binned = camera_crossings(
                surface,
                Some((outer, &away)),
                &rays,
                &id,
                &same,
                &mut a,
                &mut b,
                &mut list,
            );
            assert_eq!(binned, Binned::InnerAndShell);
            assert_eq!(a, inner);
            assert_eq!(b, expected);
            assert_eq!(list, crossed_in(Some(&expected)));
        }
        let only_shell = list.len() - crossed_in(None).len();
        assert!(
            only_shell > 100,
            "{only_shell} pixels cross the shell alone"
        );
        // Without a shell: the surface's crossings and the pixels crossing it.
        let binned = camera_crossings(surface, None, &rays, &id, &same, &mut a, &mut b, &mut list);
        assert_eq!(binned, Binned::Inner);
        assert_eq!((a == inner, b.is_empty()), (true, true));
        assert_eq!(list, crossed_in(None));
        // A shell with a vertex behind the eye is not binned (the BVH finds its
        // crossings, so every pixel is traced): the surface's are, and no list.
        let behind: Vec<Vec3> = shell
            .positions()
            .iter()
            .enumerate()
            .map(|(k, &p)| if k == 0 { camera.eye * 2.0 - p } else { p })
            .collect();
        let broken = Tessellation {
            positions: &behind,
            triangles: tris,
        };
        let binned = camera_crossings(
            surface,
            Some((broken, &away)),
            &rays,
            &id,
            &same,
            &mut a,
            &mut b,
            &mut list,
        );
        assert_eq!(binned, Binned::Inner);
        assert_eq!(
            (a == inner, b.is_empty(), list.is_empty()),
            (true, true, true)
        );
        // Nor is anything when the surface's triangles are not all in front of the eye.
        let inside = Camera {
            eye: Vec3::new(0.0, 0.8, 0.0),
            look_at: Vec3::new(1.0, 0.8, 0.0),
            ..camera
        };
        let binned = camera_crossings(
            surface,
            Some((outer, &away)),
            &inside.rays().expect("a camera"),
            &id,
            &same,
            &mut a,
            &mut b,
            &mut list,
        );
        assert_eq!(binned, Binned::Nothing);
        assert_eq!(
            (a.is_empty(), b.is_empty(), list.is_empty()),
            (true, true, true)
        );
    }
}
