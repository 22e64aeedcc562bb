//! Primary visibility by binning triangles into screen tiles: for camera rays, "which
//! triangles does the ray through this pixel cross, and where" is answered by projecting
//! each triangle, and ray-testing (Möller–Trumbore, exactly as a BVH would) only the pixels
//! inside its screen bounds (grown by a pixel so no crossing is missed). For a frame of camera
//! rays this replaces one BVH traversal per pixel by a few triangle tests per covered pixel.
//! Tiles of pixels are processed in parallel and each pixel keeps its nearest crossings with
//! ties broken by triangle index, so the result is identical on any thread count.

use glam::Vec3;
use rayon::prelude::*;

use crate::lightfield::view::CameraRays;
use crate::lightfield::Ray;

/// Side of a screen tile in pixels.
const TILE: u32 = 64;

/// The nearest `K` crossings (t, triangle) of every pixel's ray, nearest first; crossings
/// closer than `eps`·t to a kept one are the same crossing (a shared edge) and not kept
/// twice. `to_object` maps a camera ray into the triangles' frame (with the same t).
/// Pixels for which `skip(index)` holds are left empty (their crossings are not needed).
/// `None` when some triangle is not wholly in front of the eye (then use the BVH).
pub fn nearest_crossings<const K: usize>(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    rays: &CameraRays,
    to_world: &(dyn Fn(Vec3) -> Vec3 + Sync),
    to_object: &(dyn Fn(&Ray) -> Ray + Sync),
    skip: Option<&(dyn Fn(usize) -> bool + Sync)>,
) -> Option<Vec<[(f32, u32); K]>> {
    let (w, h) = (rays.width(), rays.height());
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    // Every vertex projected once (a vertex is shared by about six triangles), then every
    // triangle's screen footprint: pixel bounds and inward edge lines (`None` when it is
    // off screen); the whole result is `None` if a vertex is not in front of the eye.
    let projected: Vec<Option<(f32, f32)>> = positions
        .par_iter()
        .map(|&p| rays.project(to_world(p)))
        .collect();
    let prints: Vec<Option<Footprint>> = triangles
        .par_iter()
        .map(|t| {
            let mut v = [(0.0f32, 0.0f32); 3];
            for (k, &i) in t.iter().enumerate() {
                v[k] = projected[i as usize]?;
            }
            Some(Footprint::new(v, w, h))
        })
        .collect::<Option<Vec<_>>>()?;
    // Triangles per tile.
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); (tx * ty) as usize];
    for (k, f) in prints.iter().enumerate() {
        let Some(Footprint {
            bounds: [x0, y0, x1, y1],
            ..
        }) = *f
        else {
            continue;
        };
        for by in y0 / TILE..=y1 / TILE {
            for bx in x0 / TILE..=x1 / TILE {
                bins[(by * tx + bx) as usize].push(k as u32);
            }
        }
    }
    let none = [(f32::INFINITY, u32::MAX); K];
    let tiles: Vec<Vec<[(f32, u32); K]>> = (0..tx * ty)
        .into_par_iter()
        .map(|tile| {
            let (bx, by) = (tile % tx, tile / tx);
            let (px0, py0) = (bx * TILE, by * TILE);
            let (pw, ph) = ((w - px0).min(TILE), (h - py0).min(TILE));
            let mut best = vec![none; (pw * ph) as usize];
            if bins[tile as usize].is_empty() {
                return best;
            }
            let object_rays: Vec<Ray> = (0..pw * ph)
                .map(|i| to_object(&rays.ray(px0 + i % pw, py0 + i / pw)))
                .collect();
            for &k in &bins[tile as usize] {
                let Some(f) = &prints[k as usize] else {
                    continue;
                };
                let [x0, y0, x1, y1] = f.bounds;
                let [a, b, c] = triangles[k as usize].map(|i| positions[i as usize]);
                for y in y0.max(py0)..=y1.min(py0 + ph - 1) {
                    for x in x0.max(px0)..=x1.min(px0 + pw - 1) {
                        if !f.near(x as f32, y as f32)
                            || skip.is_some_and(|s| s((y * w + x) as usize))
                        {
                            continue;
                        }
                        let i = ((y - py0) * pw + (x - px0)) as usize;
                        let t = moller_trumbore(&object_rays[i], a, b, c);
                        if t.is_finite() {
                            insert(&mut best[i], t, k);
                        }
                    }
                }
            }
            best
        })
        .collect();
    // Scatter tiles back into rows.
    let mut out = vec![none; (w * h) as usize];
    for (tile, best) in tiles.into_iter().enumerate() {
        let (bx, by) = (tile as u32 % tx, tile as u32 / tx);
        let (px0, py0) = (bx * TILE, by * TILE);
        let pw = (w - px0).min(TILE);
        for (i, b) in best.into_iter().enumerate() {
            let (x, y) = (px0 + i as u32 % pw, py0 + i as u32 / pw);
            out[(y * w + x) as usize] = b;
        }
    }
    Some(out)
}

/// A projected triangle: pixel bounds (inclusive, grown by [`MARGIN`]) and its three edges
/// as lines a·x + b·y + c ≥ 0 inside, scaled to pixel distances.
struct Footprint {
    bounds: [u32; 4],
    /// `None` for a (nearly) degenerate projection: test the whole bounds.
    edges: Option<[[f32; 3]; 3]>,
}

/// How far outside a projected triangle a pixel centre may be and still be ray-tested (the
/// exact test decides): covers rounding in the projection, which is ~1e-4 pixel at the
/// frame sizes lumitex renders (f32 over a few thousand pixels). A pixel further than this
/// from every edge line cannot be crossed by its ray. Was 1 pixel (and bounds grown by 1):
/// 0.1 renders the example scenes byte for byte as before with fewer ray–triangle tests
/// (the untextured teapot's trace pass 24.1 → 20.8 ms at 500², one interleaved run).
const MARGIN: f32 = 0.1;

impl Footprint {
    fn new(v: [(f32, f32); 3], w: u32, h: u32) -> Option<Footprint> {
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
        Some(Footprint { bounds, edges })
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
