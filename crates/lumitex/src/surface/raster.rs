//! Primary visibility by binning triangles into screen strips: for camera rays, "which
//! triangles does the ray through this pixel cross, and where" is answered by projecting
//! each triangle, and ray-testing (Möller–Trumbore, exactly as a BVH would) only the pixels
//! near its projection. For a frame of camera rays this replaces one BVH traversal per
//! pixel by a few triangle tests per covered pixel: each triangle visits, row by row,
//! only the columns its edges span, and skips pixels whose kept crossings are all nearer
//! than its nearest vertex. Strips of `STRIP` whole rows are
//! processed in parallel, each writing its rows of the result in place, and each pixel
//! keeps its nearest crossings with ties broken by triangle index, so the result is
//! identical on any thread count.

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
    let (w, h) = (rays.width(), rays.height());
    let strips = h.div_ceil(STRIP);
    // Step 1: every vertex projected once (a vertex is shared by about six triangles),
    // then every triangle's screen footprint: pixel bounds, inward edge lines and nearest
    // depth (`None` when it is off screen); give up if a vertex is not in front of the eye.
    let projected: Vec<Option<(f32, f32, f32)>> = positions
        .par_iter()
        .map(|&p| rays.project_deep(to_world(p)))
        .collect();
    let Some(prints) = triangles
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
        .collect::<Option<Vec<Option<Footprint>>>>()
    else {
        out.clear();
        return false;
    };
    // Step 2: triangles per strip, in index order (each pixel meets its triangles in
    // that order, whatever the thread count), and the columns the strip's triangles span.
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); strips as usize];
    let mut span = vec![(u32::MAX, 0u32); strips as usize];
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
            let s = &mut span[b as usize];
            *s = (s.0.min(x0), s.1.max(x1));
        }
    }
    // Step 3: each strip tests its triangles against the camera rays of the pixels near
    // them, writing its own rows.
    // Each strip empties its own rows (in parallel, and into its cache) before its tests;
    // the buffer keeps its length from frame to frame.
    out.resize((w * h) as usize, [NONE; K]);
    out.par_chunks_mut((w * STRIP) as usize)
        .enumerate()
        .for_each_init(Scratch::default, |scratch, (b, best)| {
            best.fill([NONE; K]);
            let bin = &bins[b];
            if bin.is_empty() {
                return;
            }
            let Scratch {
                rays: object_rays,
                far,
                open,
            } = scratch;
            let py0 = b as u32 * STRIP;
            let ph = best.len() as u32 / w;
            // Each pixel's limit, and per row how many pixels up to each column have none
            // (the only ones a triangle not marked in `limited` is tested at): such a
            // triangle skips the rows where its span has none — the shell's sheet facing
            // the eye, over the inner surface's pixels.
            far.clear();
            open.clear();
            if let Some(c) = keep {
                let first = (py0 * w) as usize;
                far.extend((first..first + (w * ph) as usize).map(|i| (c.before)(i)));
                // Only a `limited` keep has triangles that read the counts.
                for row in far.chunks(w as usize).filter(|_| c.limited.is_some()) {
                    open.push(0);
                    let mut n = 0u32;
                    open.extend(row.iter().map(|f| {
                        n += u32::from(*f == f32::INFINITY);
                        n
                    }));
                }
            }
            // The object-frame rays of the columns the strip's triangles span.
            let (sx0, sx1) = span[b];
            let sw = sx1 - sx0 + 1;
            object_rays.clear();
            rays.rays_in(
                sx0..=sx1,
                py0..=py0 + ph - 1,
                |r| to_object(&r),
                object_rays,
            );
            debug_assert_eq!(object_rays.len(), (sw * ph) as usize);
            for &k in bin {
                let Some(f) = &prints[k as usize] else {
                    continue;
                };
                // Whether pixels with a finite limit test this triangle.
                let for_limited = keep.and_then(|c| c.limited).is_none_or(|l| l[k as usize]);
                let [x0, y0, x1, y1] = f.bounds;
                let [a, c0, c1] = triangles[k as usize].map(|i| positions[i as usize]);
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
                        let far = if keep.is_some() {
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
        });
    true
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
    /// triangle: where the three edge lines, moved out by [`MARGIN`] and [`ROW_SLACK`],
    /// cross the row (`near` still decides each pixel, so the pixels tested are the same
    /// as over the whole bounds). Most of a thin or slanted triangle's bounds are outside
    /// it. Empty when the start passes the end.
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
        // Within the bounds (lo ≥ x0 ≥ 0 and hi ≤ x1 here).
        (lo.floor() as u32, (hi.ceil() as u32).min(x1))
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
fn insert<const K: usize>(best: &mut [(f32, u32); K], t: f32, k: u32) {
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

    #[test]
    fn binned_crossings_are_every_triangles_in_strips_of_any_height() {
        // The teapot from above and to the side, in a frame whose height is no multiple
        // of the strip (the last strip is short) and whose width is odd.
        let teapot = Surface::teapot();
        let (pos, tris) = teapot.tessellation();
        let camera = Camera {
            eye: Vec3::new(4.0, 3.0, 5.0),
            look_at: Vec3::new(0.0, 0.8, 0.0),
            up: Vec3::Y,
            fov_deg: 35.0,
            width: 61,
            height: STRIP * 5 + 3,
        };
        let rays = camera.rays().expect("a camera");
        let id = |p: Vec3| p;
        let same = |r: &Ray| *r;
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
}
