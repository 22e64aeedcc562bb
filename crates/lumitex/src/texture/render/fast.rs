//! The real-time path (issue 16): the light texture of [`TextureRender::render_layer`]'s
//! three passes, with primary visibility rasterised and the whole frame done in one pass
//! over bands of [`BAND`] rows — no per-pixel records between passes.
//!
//! Step by step, for each band (the bands in parallel):
//! 1. **Rasterise** every triangle of the inner surface's tessellation that overlaps the
//!    band into the band's depth buffer, at the pixel centres (1/z interpolated in screen
//!    space; the nearer triangle wins, the earlier one on a tie: the same pixels on any
//!    thread count).
//! 2. **Transform** each covered pixel: its point is the flat triangle's, with the frame,
//!    O and F interpolated linearly, perspective-correct, from the surface's exact values
//!    at the vertices ([`Surface::flat_point`]) — no refinement, so the point is off the
//!    surface by the tessellation's error, where the exact path refines it to within
//!    [`REFINE_PX`](super::REFINE_PX). Then as pass 2 does for a regular pixel: the
//!    vortex, the tiling map (thesis 4.1), the junction of rows with different tile
//!    counts, the UV footprint (mip-maps), the warp's displacement (3.2).
//! 3. **Look up** the band's texels, each a few pixels ahead asked into the cache first,
//!    seam-filtered (4.2) from the levels its footprint reaches, over the base colour (pass
//!    3).
//!
//! Held to the exact path by `tests/fast.rs`: the same pixels covered, the colours within
//! a PSNR bound. What it does not do yet, and answers `None` for (the exact path renders
//! those frames): grafted silhouettes, relightable textures, ray classes, `lod = "full"`,
//! and a tessellation with a vertex behind the eye (no clipping).
//!
//! [`Surface::flat_point`]: crate::surface::Surface::flat_point

use std::time::{Duration, Instant};

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use super::{ms, rotate_about, FrameStats, Lod, Probes, TextureRender};
use crate::error::Result;
use crate::frame::Frame;
use crate::lightfield::pyramid::{coarsest, Level, Pyramid};
use crate::lightfield::view::CameraRays;
use crate::lightfield::Camera;
use crate::texture::tile::TexelRay;

/// Rows per band: a band's depth buffer (16 bytes a pixel) stays in the core's caches at
/// 1280 pixels a row, and a frame has many more bands than threads.
pub const BAND: usize = 8;

/// A tessellation vertex on the screen: continuous pixel coordinates (pixel (x, y)'s
/// centre at (x, y)) and 1 / depth.
#[derive(Clone, Copy)]
struct Projected {
    x: f32,
    y: f32,
    iz: f32,
}

/// A covered pixel's look-up: the texel ray (and the neighbouring row's near a junction,
/// with its weight), the UV level of detail and the probes along its footprint.
struct Texel {
    r: TexelRay,
    junction: Option<(TexelRay, f32)>,
    lod: f32,
    probes: Probes,
}

/// A covered pixel's look-up within its band (step 2's result, step 3's input): where in
/// the band, the texel, and the base colour under the fur.
struct Look {
    at: u32,
    texel: Texel,
    base: Vec3,
}

/// What every band of a frame reads: the camera rays and eye, the frame's width, the
/// projected vertices, the warp's grid, the mip levels and the footprint measure.
struct Setup<'a> {
    rays: &'a CameraRays,
    eye: Vec3,
    w: usize,
    projected: &'a [Projected],
    grid: Option<&'a crate::animate::grid::LazyFieldGrid<'a>>,
    levels: Option<&'a Pyramid<'a>>,
    footprint: &'a super::Footprint<'a>,
}

/// A per-pixel buffer of a frame `w` wide split at the bands' rows (`n` empty slices for
/// an empty buffer: nothing asked for).
fn in_bands<T>(v: &mut [T], w: usize, n: usize) -> Vec<&mut [T]> {
    if v.is_empty() {
        (0..n).map(|_| &mut [][..]).collect()
    } else {
        v.chunks_mut(w * BAND).collect()
    }
}

/// One band's depth buffer: per pixel 1/z (0: nothing), the triangle, and the screen-space
/// barycentric weights of its second and third vertices.
struct Depth {
    iz: Vec<f32>,
    tri: Vec<u32>,
    bary: Vec<Vec2>,
}

impl TextureRender<'_> {
    /// Whether the real-time path renders this object (module doc): everything it needs
    /// is what the path does.
    pub fn fast_applies(&self) -> bool {
        self.graft.is_none() && self.relit.is_none() && !self.show_classes && self.lod != Lod::Full
    }

    /// The frame by the real-time path (module doc), with each pixel's distance from the
    /// eye when `depth` (∞ where nothing is hit) and the frame's stats — or `None` where
    /// the object needs what the path does not do yet ([`TextureRender::fast_applies`],
    /// or a vertex behind the eye): render it with [`TextureRender::render_layer`].
    pub fn render_fast(
        &self,
        camera: &Camera,
        depth: bool,
    ) -> Result<Option<(Frame, Vec<f32>, FrameStats)>> {
        super::check_frame_size(camera.width, camera.height)?;
        if !self.fast_applies() {
            return Ok(None);
        }
        let start = Instant::now();
        let rays = camera.rays()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let Some(projected) = self.project(&rays) else {
            return Ok(None);
        };
        let bands = self.bands(&projected, w, h);
        if !self.untextured {
            self.surface.prepare_curved();
        }
        // The warp, periodic over the surface's wraps, its nodes evaluated as pixels
        // need them (as pass 2b).
        let tiles = self.texture.tiles;
        let periodic = self
            .field
            .filter(|_| !self.untextured)
            .map(|f| crate::animate::fields::over_surface(f, self.surface.wraps(), tiles));
        let grid = periodic
            .as_ref()
            .map(|f| crate::animate::grid::LazyFieldGrid::new(f, Vec2::ZERO, tiles, self.time));
        // Every UV level the footprints may reach (a level is built once and kept with
        // the slab; a pixel reads the same levels as from the exact path's pyramid, which
        // holds those the frame's footprints reach).
        let levels = (self.lod == Lod::On && !self.untextured).then(|| {
            let top = coarsest(self.slab.counts());
            Pyramid::new(self.slab, Level { uv: top.uv, st: 0 })
        });
        let footprint =
            super::Footprint::new(&rays, w, h, self.slab.counts(), self.texture.uv_scale());
        let f = Setup {
            rays: &rays,
            eye: camera.eye,
            w,
            projected: &projected,
            grid: grid.as_ref(),
            levels: levels.as_ref(),
            footprint: &footprint,
        };
        let setup = start.elapsed();

        let mut frame = Frame::new(camera.width, camera.height)?;
        // Per pixel, when asked: the distance from the eye (layering several objects) and,
        // for the seam measure, the tile (as the exact path's).
        let mut dist = if depth {
            vec![f32::INFINITY; w * h]
        } else {
            Vec::new()
        };
        let mut tile = if self.measure_seams {
            vec![None; w * h]
        } else {
            Vec::new()
        };
        let mut dist_bands = in_bands(&mut dist, w, bands.len());
        let mut tile_bands = in_bands(&mut tile, w, bands.len());
        let per_band: Vec<([Duration; 3], u64)> = frame
            .pixels_mut()
            .par_chunks_mut(w * BAND)
            .zip(bands.par_iter())
            .zip(dist_bands.par_iter_mut())
            .zip(tile_bands.par_iter_mut())
            .enumerate()
            .map(|(band, (((out, list), dist), tile))| {
                let y0 = band * BAND;
                let t0 = Instant::now();
                let buf = rasterise(
                    &projected,
                    self.surface.tessellation().1,
                    list,
                    y0,
                    w,
                    out.len() / w,
                );
                let t1 = Instant::now();
                let (looks, covered) = self.transform_band(&f, &buf, y0, out, dist, tile);
                let t2 = Instant::now();
                self.look_up_band(&f, &looks, out);
                ([t1 - t0, t2 - t1, t2.elapsed()], covered)
            })
            .collect();
        drop((dist_bands, tile_bands));
        let (seam_ratio, wrap_seam_ratio) = if self.measure_seams {
            let seams = crate::texture::seams::seam_visibility(frame.pixels(), &tile, w);
            let wrap = crate::texture::seams::wrap_visibility(frame.pixels(), &tile, w, &|t| {
                self.surface.tiles_around(t, tiles)
            });
            (seams.map(|s| s.2), wrap)
        } else {
            (None, None)
        };
        let wall = start.elapsed();
        // The steps' CPU time over the bands, scaled to the wall time left after the
        // set-up (which counts as the trace's, as the projection is).
        let cpu: [Duration; 3] = per_band.iter().fold([Duration::ZERO; 3], |s, (t, _)| {
            [s[0] + t[0], s[1] + t[1], s[2] + t[2]]
        });
        let total: f64 = cpu.iter().map(|d| ms(*d)).sum::<f64>().max(1e-9);
        let share = |k: usize| ms(cpu[k]) / total * ms(wall - setup);
        let regular: u64 = per_band.iter().map(|x| x.1).sum();
        let stats = FrameStats {
            width: camera.width,
            height: camera.height,
            threads: rayon::current_num_threads(),
            trace_ms: ms(setup) + share(0),
            transform_ms: share(1),
            lookup_ms: share(2),
            total_ms: ms(wall),
            regular,
            background: (w * h) as u64 - regular,
            seam_ratio,
            wrap_seam_ratio,
            fast: true,
            ..FrameStats::default()
        };
        Ok(Some((frame, dist, stats)))
    }

    /// The tessellation's vertices on the screen, or `None` if one is behind the eye.
    fn project(&self, rays: &CameraRays) -> Option<Vec<Projected>> {
        let pl = self.placement;
        self.surface
            .tessellation()
            .0
            .par_iter()
            .map(|&p| {
                let (x, y, z) = rays.project_deep(pl.position_to_world(p))?;
                Some(Projected { x, y, iz: 1.0 / z })
            })
            .collect()
    }

    /// The triangles whose box overlaps each band's pixel centres, in index order.
    fn bands(&self, projected: &[Projected], w: usize, h: usize) -> Vec<Vec<u32>> {
        let mut bands: Vec<Vec<u32>> = vec![Vec::new(); h.div_ceil(BAND)];
        for (k, t) in self.surface.tessellation().1.iter().enumerate() {
            let Some((_, _, y0, y1)) = pixel_box(t.map(|i| projected[i as usize]), w, h) else {
                continue;
            };
            for band in &mut bands[y0 / BAND..=y1 / BAND] {
                band.push(k as u32);
            }
        }
        bands
    }

    /// Step 2 for a band (from row `y0`) rasterised into `buf`: each covered pixel's
    /// point, base colour and look-up — the look-ups returned, in order, with the count
    /// of covered pixels; the background and plain colours written into `out` now, and
    /// each pixel's distance and tile where `dist` and `tile` ask for them.
    fn transform_band(
        &self,
        f: &Setup,
        buf: &Depth,
        y0: usize,
        out: &mut [Vec4],
        dist: &mut [f32],
        tile: &mut [Option<(i32, i32)>],
    ) -> (Vec<Look>, u64) {
        let (pos, tris) = self.surface.tessellation();
        let tiles = self.texture.tiles;
        let mut looks = Vec::new();
        let mut covered = 0;
        for (j, px) in out.iter_mut().enumerate() {
            let k = buf.tri[j];
            if k == u32::MAX {
                *px = self.background;
                continue;
            }
            covered += 1;
            let vs = tris[k as usize];
            let [a, b, c] = vs.map(|i| f.projected[i as usize]);
            // Perspective-correct weights from the screen-space ones.
            let s = buf.bary[j];
            let bw = Vec3::new((1.0 - s.x - s.y) * a.iz, s.x * b.iz, s.y * c.iz) / buf.iz[j];
            let p = pos[vs[0] as usize] * bw.x
                + pos[vs[1] as usize] * bw.y
                + pos[vs[2] as usize] * bw.z;
            let sp = self
                .placement
                .point_to_world(&self.surface.flat_point(k as usize, bw, p));
            if let Some(d) = dist.get_mut(j) {
                *d = (sp.p - f.eye).length();
            }
            let base = self.base * self.base_light(sp.p, sp.n, u8::MAX);
            if self.untextured {
                *px = base.extend(1.0);
                continue;
            }
            let dir = f.rays.ray_of(y0 * f.w + j).dir;
            let Some(texel) = self.transform(f.footprint, f.grid, dir, &sp) else {
                *px = base.extend(1.0);
                continue;
            };
            if let Some(t) = tile.get_mut(j) {
                let g = (sp.o * tiles).floor();
                *t = Some((g.x as i32, g.y as i32));
            }
            looks.push(Look {
                at: j as u32,
                texel,
                base,
            });
        }
        (looks, covered)
    }

    /// Step 3 for a band: each look-up's texels (the one [`PREFETCH_AHEAD`] on asked into
    /// the cache first, as pass 3 does), cross-faded at a junction, over the base colour,
    /// into `out`.
    ///
    /// [`PREFETCH_AHEAD`]: super::PREFETCH_AHEAD
    fn look_up_band(&self, f: &Setup, looks: &[Look], out: &mut [Vec4]) {
        let (uv_per_st, wrap) = (self.texture.uv_per_st(), self.texture.is_whole_patch());
        let read = |r: &TexelRay, t: &Texel| {
            let lod = Vec2::new(if f.levels.is_some() { t.lod } else { 0.0 }, 0.0);
            self.texel(f.levels, lod, t.probes, r, wrap, uv_per_st)
        };
        for (n, l) in looks.iter().enumerate() {
            if let Some(a) = looks.get(n + super::PREFETCH_AHEAD) {
                let (r, junction) = (&a.texel.r, &a.texel.junction);
                self.slab.prefetch(r.u, r.v, r.s, r.t);
                if let Some((r2, _)) = junction {
                    self.slab.prefetch(r2.u, r2.v, r2.s, r2.t);
                }
            }
            let t = &l.texel;
            let fur = match &t.junction {
                Some((r2, wt)) => read(&t.r, t) * (1.0 - wt) + read(r2, t) * *wt,
                None => read(&t.r, t),
            };
            out[l.at as usize] = fur + l.base.extend(1.0) * (1.0 - fur.w);
        }
    }

    /// Step 2 for a covered pixel past its base colour: the texel ray of the view `dir` at
    /// surface point `sp` (vortex turned, warp displaced), the junction's, the UV level of
    /// detail and probes — `None` where the tiling map has no texel (a grazing view).
    #[inline]
    fn transform(
        &self,
        footprint: &super::Footprint,
        grid: Option<&crate::animate::grid::LazyFieldGrid>,
        dir: Vec3,
        sp: &crate::surface::SurfacePoint,
    ) -> Option<Texel> {
        let tiles = self.texture.tiles;
        let mut d = dir;
        if let Some(v) = self.vortex {
            let g = sp.f * tiles;
            let a = v.angle(g.x, g.y, self.time);
            if a != 0.0 {
                d = rotate_about(d, sp.n, a);
            }
        }
        // σ: the placement's scale (no shell's scale map without a graft).
        let sigma = self.placement.scale;
        let map = |dpdu: Vec3, o: Vec2| {
            if grid.is_some() {
                self.texture.map_for_warp(d, dpdu, sp.dpdv, sp.n, o, sigma)
            } else {
                self.texture.map(d, dpdu, sp.dpdv, sp.n, o, sigma)
            }
        };
        let mut r = map(sp.dpdu, sp.o)?;
        let mut junction = self
            .surface
            .junction(sp.o, tiles)
            .and_then(|j| Some((map(sp.dpdu * j.scale, j.o)?, j.weight)));
        let (lod, probes) = if self.lod == Lod::On {
            footprint.uv(dir, sp)
        } else {
            (0.0, Probes::ONE)
        };
        if let Some(g) = grid {
            let f = sp.f * tiles;
            let ds = sp.f_axes * g.at(f.x, f.y);
            self.texture.resolve(&mut r, ds);
            if let Some((r2, _)) = &mut junction {
                self.texture.resolve(r2, ds);
            }
        }
        Some(Texel {
            r,
            junction,
            lod,
            probes,
        })
    }
}

/// The pixel centres a triangle's box covers: columns x0..=x1, rows y0..=y1 (`None`:
/// none on the screen).
#[inline]
fn pixel_box(v: [Projected; 3], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let [a, b, c] = v;
    let x0 = a.x.min(b.x).min(c.x).ceil().max(0.0);
    let x1 = a.x.max(b.x).max(c.x).floor().min(w as f32 - 1.0);
    let y0 = a.y.min(b.y).min(c.y).ceil().max(0.0);
    let y1 = a.y.max(b.y).max(c.y).floor().min(h as f32 - 1.0);
    // (NaN fails both.)
    (x0 <= x1 && y0 <= y1).then_some((x0 as usize, x1 as usize, y0 as usize, y1 as usize))
}

/// Step 1: the band of `rows` rows from row `y0` (`w` pixels each) rasterised from the
/// triangles `list`: each pixel centre's nearest covering triangle (a centre on a shared
/// edge is both triangles', by a small tolerance, so none falls between them).
fn rasterise(
    projected: &[Projected],
    tris: &[[u32; 3]],
    list: &[u32],
    y0: usize,
    w: usize,
    rows: usize,
) -> Depth {
    const EPS: f32 = -1e-6;
    let mut buf = Depth {
        iz: vec![0.0; w * rows],
        tri: vec![u32::MAX; w * rows],
        bary: vec![Vec2::ZERO; w * rows],
    };
    for &k in list {
        let v = tris[k as usize].map(|i| projected[i as usize]);
        let [a, b, c] = v;
        let area = edge(a, b, c.x, c.y);
        // (NaN fails too.)
        if area.abs().partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let inv = 1.0 / area;
        let Some((x0, x1, ty0, ty1)) = pixel_box(v, w, y0 + rows) else {
            continue;
        };
        for y in ty0.max(y0)..=ty1 {
            let py = y as f32;
            let row = (y - y0) * w;
            for x in x0..=x1 {
                let px = x as f32;
                let w0 = edge(b, c, px, py) * inv;
                let w1 = edge(c, a, px, py) * inv;
                let w2 = 1.0 - w0 - w1;
                if w0 < EPS || w1 < EPS || w2 < EPS {
                    continue;
                }
                let iz = w0 * a.iz + w1 * b.iz + w2 * c.iz;
                let i = row + x;
                if iz > buf.iz[i] {
                    buf.iz[i] = iz;
                    buf.tri[i] = k;
                    buf.bary[i] = Vec2::new(w1, w2);
                }
            }
        }
    }
    buf
}

/// Twice the signed area of (a, b, (x, y)): the edge function of a → b at (x, y).
#[inline]
fn edge(a: Projected, b: Projected, x: f32, y: f32) -> f32 {
    (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)
}
