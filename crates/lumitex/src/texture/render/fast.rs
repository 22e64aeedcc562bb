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
//! With grafted silhouettes (4.4) the shell's tessellation is rasterised too, each pixel
//! keeping its [`SHELL_CROSSINGS`] nearest shell crossings in front of the inner surface.
//! Where the inner surface is missed these are what the exact path's binning finds: the
//! pixel is classified by Table 3 from them and its chord's edge light field look-up made.
//! Where the surface is hit and one of them is a triangle facing away from the eye, the
//! fur the ray entered and left in front of the surface (a fringe) is found from them, as
//! the exact path finds it from the BVH's. The chords differ from the exact path's in two
//! ways, both to spend less on the silhouette ribbon:
//! - **The inner surface under a chord is the flat triangle's** ([`FLAT`]: its frame, O
//!   and F interpolated between the vertices, as for a covered pixel), where the exact path
//!   takes the curved triangle's or the patch's point within a pixel's tolerance.
//! - **A lattice of the silhouette rays is traced** ([`Lattice`]: every other pixel of
//!   every other row, and the band's last row). Each ray between two traced ones in its
//!   row, then each ray between two rows (straight above and below, or diagonally), takes
//!   the mean of its neighbours' hits where those agree (`interpolated_silhouette`, the
//!   exact path's test, which traces half its rays on a checkerboard) — and the mean of
//!   their edge look-ups too, where both read the same edge field ([`EdgeLook::mean`]);
//!   a ray whose neighbours disagree is traced.
//!
//! Held to the exact path by `tests/fast.rs`: the same pixels covered and classed, the
//! colours within a PSNR bound. What it does not do yet, and answers `None` for (the exact
//! path renders those frames): relightable textures and edge fields, ray classes, `lod =
//! "full"`, and a tessellation with a vertex behind the eye (no clipping).
//!
//! [`SHELL_CROSSINGS`]: crate::surface::SHELL_CROSSINGS
//! [`FLAT`]: crate::surface::FLAT
//! [`Surface::flat_point`]: crate::surface::Surface::flat_point

use std::time::{Duration, Instant};

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use super::{ms, FrameStats, Graft, Lod, Probes, TextureRender, Traced, Wind};
use crate::error::Result;
use crate::frame::Frame;
use crate::lightfield::pyramid::{coarsest, Level, Pyramid};
use crate::lightfield::view::CameraRays;
use crate::lightfield::Camera;
use crate::surface::{FLAT, SHELL_CROSSINGS};
use crate::texture::edge::{EdgeRay, EdgeTexture};
use crate::texture::tile::TexelRay;

/// A pixel's shell crossings, nearest first: (t, triangle), ∞ and `u32::MAX` for none.
type Crossings = [(f32, u32); SHELL_CROSSINGS];

/// No crossing.
const NONE: (f32, u32) = (f32::INFINITY, u32::MAX);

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
    /// The fur in front of the surface (a fringe), drawn over it.
    front: Option<EdgeLook>,
}

/// An edge light field look-up (a silhouette's, a fringe's): the edge ray at this frame's
/// time, whether it reads the back-lit field, and its UV level.
#[derive(Clone, Copy)]
struct EdgeLook {
    r: EdgeRay,
    back: bool,
    lod: f32,
}

impl EdgeLook {
    /// The mean of two neighbouring pixels' look-ups (M_u across its wrap), or `None`
    /// where they read different fields.
    fn mean(&self, o: &EdgeLook) -> Option<EdgeLook> {
        if self.back != o.back {
            return None;
        }
        let (a, b) = (&self.r, &o.r);
        let du = b.u - a.u;
        let du = du - du.round();
        Some(EdgeLook {
            r: EdgeRay {
                u: (a.u + 0.5 * du).rem_euclid(1.0),
                v: 0.5 * (a.v + b.v),
                s: 0.5 * (a.s + b.s),
                t: 0.5 * (a.t + b.t),
                thickness: 0.5 * (a.thickness + b.thickness),
                per_world: 0.5 * (a.per_world + b.per_world),
            },
            back: self.back,
            lod: 0.5 * (self.lod + o.lod),
        })
    }
}

/// The graft's part of a frame: its shell's vertices on the screen, which of its
/// triangles face away from the eye, its triangles by band, the edge textures and their
/// mip levels.
struct Shelled<'a> {
    g: &'a Graft<'a>,
    projected: Vec<Projected>,
    away: Vec<bool>,
    bands: Vec<Vec<u32>>,
    edges: (&'a EdgeTexture, Option<&'a EdgeTexture>),
    /// Towards the key light (which edge field a chord reads).
    key: Vec3,
    levels: (Option<Pyramid<'a>>, Option<Pyramid<'a>>),
}

/// What every band of a frame reads: the camera rays and eye, the frame's width, the
/// projected vertices, the warp (its grid and the textures it moves), the mip levels, the
/// footprint measure and the graft's part.
struct Setup<'a> {
    rays: &'a CameraRays,
    eye: Vec3,
    w: usize,
    h: usize,
    projected: &'a [Projected],
    wind: &'a Wind<'a>,
    levels: Option<&'a Pyramid<'a>>,
    footprint: &'a super::Footprint<'a>,
    shelled: Option<&'a Shelled<'a>>,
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

impl Shelled<'_> {
    /// Whether shell triangle `k` faces away from the eye (`false` for none).
    #[inline]
    fn faces_away(&self, k: u32) -> bool {
        self.away.get(k as usize).copied().unwrap_or(false)
    }
}

impl TextureRender<'_> {
    /// Whether the real-time path renders this object (module doc): everything it needs
    /// is what the path does.
    pub fn fast_applies(&self) -> bool {
        self.graft.as_ref().is_none_or(|g| g.relit.is_none())
            && self.relit.is_none()
            && !self.show_classes
            && self.lod != Lod::Full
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
        let periodic = self.periodic_field();
        let grid = periodic
            .as_ref()
            .map(|f| crate::animate::grid::LazyFieldGrid::new(f, Vec2::ZERO, tiles, self.time));
        // Every UV level the footprints may reach (a level is built once and kept with
        // the slab; a pixel reads the same levels as from the exact path's pyramid, which
        // holds those the frame's footprints reach).
        let all_levels = |slab| {
            let top = coarsest(crate::lightfield::Slab::counts(slab));
            Pyramid::new(slab, Level { uv: top.uv, st: 0 })
        };
        let mip = self.lod == Lod::On && !self.untextured;
        let levels = mip.then(|| all_levels(self.slab));
        // The graft (not in the untextured view): its shell on the screen, its edge
        // fields.
        let graft = self.graft.as_ref().filter(|_| !self.untextured);
        let edge_textures = super::edge_textures(graft)?;
        let edges = edge_textures.as_ref().map(|(f, b)| (f, b.as_ref()));
        let shelled = match (graft, edges) {
            (Some(g), Some(edges)) => {
                let Some(projected) = self.project_points(&rays, g.shell.positions()) else {
                    return Ok(None);
                };
                let eye = self.placement.ray_to_object(&rays.ray(0, 0)).origin;
                Some(Shelled {
                    g,
                    bands: self.bands(&projected, w, h),
                    projected,
                    away: g.shell.faces_away_from(eye),
                    edges,
                    key: self.key_light(),
                    levels: match (mip, g.back) {
                        (false, _) => (None, None),
                        (true, Some(b)) => (Some(all_levels(g.front)), Some(all_levels(b))),
                        (true, None) => (Some(all_levels(g.front)), None),
                    },
                })
            }
            _ => None,
        };
        let wind = Wind {
            grid,
            texture: &self.texture,
            edges,
        };
        let footprint =
            super::Footprint::new(&rays, w, h, self.slab.counts(), self.texture.uv_scale());
        let f = Setup {
            rays: &rays,
            eye: camera.eye,
            w,
            h,
            projected: &projected,
            wind: &wind,
            levels: levels.as_ref(),
            footprint: &footprint,
            shelled: shelled.as_ref(),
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
        let per_band: Vec<([Duration; 3], Counted)> = frame
            .pixels_mut()
            .par_chunks_mut(w * BAND)
            .zip(bands.par_iter())
            .zip(dist_bands.par_iter_mut())
            .zip(tile_bands.par_iter_mut())
            .enumerate()
            .map(|(band, (((out, list), dist), tile))| {
                let y0 = band * BAND;
                let rows = out.len() / w;
                let t0 = Instant::now();
                let tris = self.surface.tessellation().1;
                let buf = rasterise(&projected, tris, list, y0, w, rows);
                let shell = f
                    .shelled
                    .map(|sh| rasterise_shell(sh, tris, &sh.bands[band], &buf, y0, w, rows));
                let t1 = Instant::now();
                let (looks, edge_looks, counted) =
                    self.transform_band(&f, &buf, shell.as_deref(), y0, out, dist, tile);
                let t2 = Instant::now();
                self.look_up_band(&f, &looks, &edge_looks, out);
                ([t1 - t0, t2 - t1, t2.elapsed()], counted)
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
        let counted = per_band
            .iter()
            .fold(Counted::default(), |a, (_, c)| Counted {
                regular: a.regular + c.regular,
                silhouette: a.silhouette + c.silhouette,
                fringe: a.fringe + c.fringe,
            });
        let stats = FrameStats {
            width: camera.width,
            height: camera.height,
            threads: rayon::current_num_threads(),
            trace_ms: ms(setup) + share(0),
            transform_ms: share(1),
            lookup_ms: share(2),
            total_ms: ms(wall),
            regular: counted.regular,
            silhouette: counted.silhouette,
            fringe: counted.fringe,
            background: (w * h) as u64 - counted.regular - counted.silhouette,
            seam_ratio,
            wrap_seam_ratio,
            fast: true,
            ..FrameStats::default()
        };
        Ok(Some((frame, dist, stats)))
    }

    /// The tessellation's vertices on the screen, or `None` if one is behind the eye.
    fn project(&self, rays: &CameraRays) -> Option<Vec<Projected>> {
        self.project_points(rays, self.surface.tessellation().0)
    }

    /// Points of the object's frame on the screen, or `None` if one is behind the eye.
    fn project_points(&self, rays: &CameraRays, points: &[Vec3]) -> Option<Vec<Projected>> {
        let pl = self.placement;
        points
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

    /// Step 2 for a band (from row `y0`) rasterised into `buf` (and, with a graft, its
    /// pixels' shell crossings `shell`): each covered pixel's point, base colour, look-up
    /// and fringe, each silhouette pixel's edge look-up — returned, in order, with the
    /// pixels counted by class; the background and plain colours written into `out` now,
    /// and each pixel's distance and tile where `dist` and `tile` ask for them.
    #[allow(clippy::too_many_arguments)]
    fn transform_band(
        &self,
        f: &Setup,
        buf: &Depth,
        shell: Option<&[Crossings]>,
        y0: usize,
        out: &mut [Vec4],
        dist: &mut [f32],
        tile: &mut [Option<(i32, i32)>],
    ) -> (Vec<Look>, Vec<(u32, EdgeLook)>, Counted) {
        let (pos, tris) = self.surface.tessellation();
        let tiles = self.texture.tiles;
        let mut looks = Vec::new();
        let mut edge_looks = Vec::new();
        let mut counted = Counted::default();
        // The band's silhouette hits, found through their pixel (traced, or from their
        // neighbours'); the pixels that wait for their neighbours' ([`Lattice`]).
        let mut traced: Vec<BandHit> = Vec::new();
        let mut sil_at = vec![u32::MAX; if f.shelled.is_some() { out.len() } else { 0 }];
        let mut later: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
        let rows = out.len() / f.w;
        for (j, px) in out.iter_mut().enumerate() {
            let i = y0 * f.w + j;
            let k = buf.tri[j];
            // The shell crossed in front of the surface (or, missing it, at all).
            let crossed = shell.map(|c| &c[j]).filter(|c| c[0].0.is_finite());
            if k == u32::MAX {
                // Table 3 from the shell's crossings: a silhouette or the background.
                *px = self.background;
                let (Some(sh), Some(c)) = (f.shelled, crossed) else {
                    continue;
                };
                let (x, y) = (j % f.w, y0 + j / f.w);
                match Lattice::of(x, y, f.w, f.h, j / f.w, rows) {
                    Lattice::Traced => {}
                    Lattice::Row => {
                        later[0].push(j);
                        continue;
                    }
                    Lattice::Column => {
                        later[1].push(j);
                        continue;
                    }
                }
                if let Some(hit) = self.chord(&f.rays.ray_of(i), sh, c) {
                    sil_at[j] = traced.len() as u32;
                    traced.push(BandHit {
                        at: j as u32,
                        hit,
                        mean_of: None,
                    });
                }
                continue;
            }
            counted.regular += 1;
            let vs = tris[k as usize];
            let [a, b, c] = vs.map(|i| f.projected[i as usize]);
            // Perspective-correct weights from the screen-space ones.
            let s = buf.bary[j];
            let bw = Vec3::new((1.0 - s.x - s.y) * a.iz, s.x * b.iz, s.y * c.iz) / buf.iz[j];
            let p = pos[vs[0] as usize] * bw.x
                + pos[vs[1] as usize] * bw.y
                + pos[vs[2] as usize] * bw.z;
            let local = self.surface.flat_point(k as usize, bw, p);
            // σ: the shell's scale map at the point (1 without a graft), times the
            // placement's scale.
            let sigma =
                f.shelled.map_or(1.0, |sh| sh.g.shell.scale.at(local.p)) * self.placement.scale;
            let sp = self.placement.point_to_world(&local);
            if let Some(d) = dist.get_mut(j) {
                *d = (sp.p - f.eye).length();
            }
            let base = self.base * self.base_light(sp.p, sp.n, u8::MAX);
            if self.untextured {
                *px = base.extend(1.0);
                continue;
            }
            let ray = f.rays.ray_of(i);
            let dir = ray.dir;
            // Fur the ray crossed in front of the surface, where the shell was crossed
            // before it (as the exact path finds it: the BVH's chord).
            let front = match (f.shelled, crossed) {
                // Only a triangle facing away can be where the ray leaves the fur.
                (Some(sh), Some(c)) if c[1..].iter().any(|x| sh.faces_away(x.1)) => {
                    let ray = self.placement.ray_to_object(&ray);
                    self.fringe_of(&ray, sh.g, &near(c), 1.0 / buf.iz[j], FLAT)
                        .map(|h| self.edge_look(f, sh, dir, &h))
                }
                _ => None,
            };
            counted.fringe += u64::from(front.is_some());
            let Some(texel) = self.transform(f.footprint, f.wind, dir, &sp, sigma) else {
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
                front,
            });
        }
        if let Some(sh) = f.shelled {
            let lattice = LatticeHits {
                traced,
                sil_at,
                later,
            };
            edge_looks = self.band_silhouettes(f, sh, shell, y0, lattice, dist, &mut counted);
        }
        (looks, edge_looks, counted)
    }

    /// The rest of step 2 for a band's silhouette rays ([`Lattice`]): the waiting rays'
    /// hits — their neighbours' mean where those agree, else traced — first those between
    /// two traced ones in their row, then those between two rows; then every hit's edge
    /// look-up, a mean's after those of the two pixels it is the mean of: their look-ups'
    /// mean where both read the same field, else its own. Counts the silhouettes and
    /// writes their distances where `dist` asks.
    #[allow(clippy::too_many_arguments)]
    fn band_silhouettes(
        &self,
        f: &Setup,
        sh: &Shelled,
        shell: Option<&[Crossings]>,
        y0: usize,
        band: LatticeHits,
        dist: &mut [f32],
        counted: &mut Counted,
    ) -> Vec<(u32, EdgeLook)> {
        let LatticeHits {
            mut traced,
            mut sil_at,
            later,
        } = band;
        let (n, w) = (sil_at.len(), f.w);
        for (pass, list) in later.iter().enumerate() {
            for &j in list {
                let ray = f.rays.ray_of(y0 * w + j);
                let c = shell.map_or([NONE; SHELL_CROSSINGS], |c| c[j]);
                // (A waiting ray is never on the frame's border, nor, between rows, on
                // its band's first or last row: its neighbours are in the band.)
                let pairs = match pass {
                    0 => [Some((j - 1, j + 1)), None, None],
                    _ => [
                        Some((j - w, j + w)),
                        Some((j - w - 1, j + w + 1)),
                        Some((j - w + 1, j + w - 1)),
                    ],
                };
                let hit_at = |a: usize| {
                    sil_at
                        .get(a)
                        .filter(|&&x| x != u32::MAX)
                        .map(|&x| &traced[x as usize].hit)
                };
                let hits = pairs.map(|p| p.and_then(|(a, b)| Some((hit_at(a)?, hit_at(b)?))));
                let (hit, mean_of) = match super::interpolated_silhouette(ray.at(c[0].0), hits) {
                    Some((h, k)) => (Some(h), pairs[k].map(|(a, b)| (a as u32, b as u32))),
                    None => (self.chord(&ray, sh, &c), None),
                };
                if let Some(hit) = hit {
                    sil_at[j] = traced.len() as u32;
                    traced.push(BandHit {
                        at: j as u32,
                        hit,
                        mean_of,
                    });
                }
            }
        }
        let mut edge_looks: Vec<(u32, EdgeLook)> = Vec::with_capacity(traced.len());
        let mut look_at = vec![u32::MAX; n];
        for t in &traced {
            let (j, h) = (t.at as usize, &t.hit);
            counted.silhouette += 1;
            if let Some(d) = dist.get_mut(j) {
                *d = (h.p - f.eye).length();
            }
            let look = |a: u32| {
                let k = *look_at.get(a as usize)?;
                edge_looks.get(k as usize).map(|x| &x.1)
            };
            let mean = t.mean_of.and_then(|(a, b)| look(a)?.mean(look(b)?));
            let e = match mean {
                Some(e) => e,
                None => self.edge_look(f, sh, f.rays.ray_of(y0 * w + j).dir, h),
            };
            look_at[j] = edge_looks.len() as u32;
            edge_looks.push((j as u32, e));
        }
        edge_looks
    }

    /// Table 3 for a ray that misses the inner surface and crosses the shell at
    /// `crossings` (the raster's): its silhouette hit, or `None` (the background).
    fn chord(
        &self,
        ray: &crate::lightfield::Ray,
        sh: &Shelled,
        crossings: &Crossings,
    ) -> Option<crate::texture::edge::SilhouetteHit> {
        match self.trace(ray, Some(sh.g), Some((None, near(crossings))), FLAT) {
            Traced::Silhouette(h) => Some(h),
            _ => None,
        }
    }

    /// A chord's edge light field look-up (a silhouette's or a fringe's, hit `h` of the
    /// ray along `dir`): pass 2a's view, shifted by the wind at this frame's time.
    fn edge_look(
        &self,
        f: &Setup,
        sh: &Shelled,
        dir: Vec3,
        h: &crate::texture::edge::SilhouetteHit,
    ) -> EdgeLook {
        let m = self.edge_view(sh.g, sh.edges, sh.key, f.footprint, None, dir, h);
        EdgeLook {
            r: f.wind.edge(&m.view, m.back, h),
            back: m.back,
            lod: m.lod,
        }
    }

    /// Step 3 for a band: each look-up's texels (the one [`PREFETCH_AHEAD`] on asked into
    /// the cache first, as pass 3 does), cross-faded at a junction, over the base colour,
    /// a fringe over that, into `out`; each silhouette's edge sample over the background.
    ///
    /// [`PREFETCH_AHEAD`]: super::PREFETCH_AHEAD
    fn look_up_band(
        &self,
        f: &Setup,
        looks: &[Look],
        edge_looks: &[(u32, EdgeLook)],
        out: &mut [Vec4],
    ) {
        let (uv_per_st, wrap) = (self.texture.uv_per_st(), self.texture.is_whole_patch());
        let read = |r: &TexelRay, t: &Texel| {
            let lod = Vec2::new(if f.levels.is_some() { t.lod } else { 0.0 }, 0.0);
            self.texel(f.levels, lod, t.probes, r, wrap, uv_per_st)
        };
        let no_levels = (None, None);
        let edge = |e: &EdgeLook| -> Option<Vec4> {
            let sh = f.shelled?;
            let levels = if sh.levels.0.is_some() {
                &sh.levels
            } else {
                &no_levels
            };
            self.edge_sample(Some(sh.g), levels, &e.r, e.back, e.lod, None)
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
            let surface = fur + l.base.extend(1.0) * (1.0 - fur.w);
            out[l.at as usize] = match l.front.as_ref().and_then(edge) {
                Some(e) => e + surface * (1.0 - e.w),
                None => surface,
            };
        }
        for (at, e) in edge_looks {
            out[*at as usize] =
                edge(e).map_or(self.background, |e| e + self.background * (1.0 - e.w));
        }
    }

    /// Step 2 for a covered pixel past its base colour: the texel ray of the view `dir` at
    /// surface point `sp` with depth scale `sigma` (vortex turned, warp displaced), the
    /// junction's, the UV level of detail and probes — `None` where the tiling map has no
    /// texel (a grazing view).
    #[inline]
    fn transform(
        &self,
        footprint: &super::Footprint,
        wind: &Wind,
        dir: Vec3,
        sp: &crate::surface::SurfacePoint,
        sigma: f32,
    ) -> Option<Texel> {
        let grid = wind.grid.as_ref();
        let (mut r, mut junction) = self.texel_rays(dir, sp, sigma, grid.is_some())?;
        let (lod, probes) = if self.lod == Lod::On {
            footprint.uv(dir, sp)
        } else {
            (0.0, Probes::ONE)
        };
        if let Some(g) = grid {
            let f = sp.f * self.texture.tiles;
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

/// A band's pixels by class (thesis Table 5): regular, silhouette, and the regular ones
/// with a fringe.
#[derive(Clone, Copy, Default)]
struct Counted {
    regular: u64,
    silhouette: u64,
    fringe: u64,
}

/// A silhouette hit of a band: its pixel, and the two pixels whose mean it is (`None`:
/// traced).
struct BandHit {
    at: u32,
    hit: crate::texture::edge::SilhouetteHit,
    mean_of: Option<(u32, u32)>,
}

/// A pixel's shell crossings as [`TextureRender::trace`] and the fringe take them.
#[inline]
fn near(c: &Crossings) -> [Option<(f32, usize)>; SHELL_CROSSINGS] {
    c.map(|x| x.0.is_finite().then_some((x.0, x.1 as usize)))
}

/// A band's silhouette rays after its pixels' pass ([`Lattice`]): the hits traced, each
/// pixel's place among them (`u32::MAX`: none yet), and the rays waiting for their
/// neighbours' — in their row, between rows.
struct LatticeHits {
    traced: Vec<BandHit>,
    sil_at: Vec<u32>,
    later: [Vec<usize>; 2],
}

/// Which silhouette rays of a band are traced and which take their neighbours' hits
/// (`interpolated_silhouette`, where those agree; else they are traced too): a
/// lattice of every other pixel of every other row is traced, with the band's last row
/// (the next band's rows are not this one's) and the frame's border; the rest of a
/// traced row waits for its neighbours on either side, and the rows between for the
/// rows above and below (straight or diagonal).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Lattice {
    Traced,
    Row,
    Column,
}

impl Lattice {
    /// Pixel (x, y) of a `w`×`h` frame, in row `r` of a band of `rows` rows.
    fn of(x: usize, y: usize, w: usize, h: usize, r: usize, rows: usize) -> Lattice {
        let border = x == 0 || y == 0 || x + 1 >= w || y + 1 >= h;
        if border {
            Lattice::Traced
        } else if r % 2 == 1 && r + 1 < rows {
            Lattice::Column
        } else if x % 2 == 1 {
            Lattice::Row
        } else {
            Lattice::Traced
        }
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
/// triangles `list`: each pixel centre's nearest covering triangle.
fn rasterise(
    projected: &[Projected],
    tris: &[[u32; 3]],
    list: &[u32],
    y0: usize,
    w: usize,
    rows: usize,
) -> Depth {
    let mut buf = Depth {
        iz: vec![0.0; w * rows],
        tri: vec![u32::MAX; w * rows],
        bary: vec![Vec2::ZERO; w * rows],
    };
    for &k in list {
        let v = tris[k as usize].map(|i| projected[i as usize]);
        scan(v, y0, w, rows, |i, w1, w2, iz| {
            if iz > buf.iz[i] {
                buf.iz[i] = iz;
                buf.tri[i] = k;
                buf.bary[i] = Vec2::new(w1, w2);
            }
        });
    }
    buf
}

/// Step 1 for the shell: the band's pixels' [`SHELL_CROSSINGS`] nearest crossings of the
/// shell's triangles `list`, nearest first (the same place met by two triangles kept
/// once), in front of the inner surface's crossing in `inner` — where the surface is
/// missed, the exact path's binning's (`surface::raster`); where it is hit, the BVH's
/// that the exact path's fringe reads (`Shell::crossings_before`): at depths from the
/// screen instead of Möller–Trumbore.
fn rasterise_shell(
    sh: &Shelled,
    tris: &[[u32; 3]],
    list: &[u32],
    inner: &Depth,
    y0: usize,
    w: usize,
    rows: usize,
) -> Vec<Crossings> {
    let mut best = vec![[NONE; SHELL_CROSSINGS]; w * rows];
    for &k in list {
        let v = tris[k as usize].map(|i| sh.projected[i as usize]);
        scan(v, y0, w, rows, |i, _, _, iz| {
            if inner.tri[i] == u32::MAX || iz > inner.iz[i] {
                crate::surface::raster::insert(&mut best[i], 1.0 / iz, k);
            }
        });
    }
    best
}

/// Scan conversion of one triangle `v` over the band of `rows` rows from row `y0` (`w`
/// pixels each): for each pixel centre it covers (by a small tolerance, so that none on an
/// edge two triangles share falls between them), `covered` with the band's pixel index,
/// the screen-space weights of the second and third vertices and 1/z interpolated there.
/// A triangle of no area (or NaN) covers nothing. Each row is visited over the span its
/// edges bound (widened by a pixel against rounding; the test at each pixel decides), not
/// over the triangle's whole box.
#[inline]
fn scan(
    v: [Projected; 3],
    y0: usize,
    w: usize,
    rows: usize,
    mut covered: impl FnMut(usize, f32, f32, f32),
) {
    const EPS: f32 = -1e-6;
    let [a, b, c] = v;
    let area = edge(a, b, c.x, c.y);
    if area.abs().partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater) {
        return;
    }
    let inv = 1.0 / area;
    let Some((x0, x1, ty0, ty1)) = pixel_box(v, w, y0 + rows) else {
        return;
    };
    // Along a row each weight is affine in x: w = α + β·x.
    let slope = [-(c.y - b.y) * inv, -(a.y - c.y) * inv];
    let slope = [slope[0], slope[1], -(slope[0] + slope[1])];
    for y in ty0.max(y0)..=ty1 {
        let py = y as f32;
        let row = (y - y0) * w;
        let at0 = edge(b, c, 0.0, py) * inv;
        let at1 = edge(c, a, 0.0, py) * inv;
        let (mut lo, mut hi) = (x0 as f32, x1 as f32);
        for (alpha, beta) in [at0, at1, 1.0 - at0 - at1].into_iter().zip(slope) {
            let x = (EPS - alpha) / beta;
            if beta > 0.0 {
                lo = lo.max(x - 1.0);
            } else if beta < 0.0 {
                hi = hi.min(x + 1.0);
            } else if alpha < EPS - 1e-6 {
                hi = -1.0;
            }
        }
        // (Both finite: `max` and `min` pass over a NaN bound.)
        if lo > hi {
            continue;
        }
        for x in (lo.ceil() as usize).max(x0)..=(hi.floor() as usize).min(x1) {
            let i = row + x;
            let px = x as f32;
            let w0 = edge(b, c, px, py) * inv;
            let w1 = edge(c, a, px, py) * inv;
            let w2 = 1.0 - w0 - w1;
            if w0 < EPS || w1 < EPS || w2 < EPS {
                continue;
            }
            covered(i, w1, w2, w0 * a.iz + w1 * b.iz + w2 * c.iz);
        }
    }
}

/// Twice the signed area of (a, b, (x, y)): the edge function of a → b at (x, y).
#[inline]
fn edge(a: Projected, b: Projected, x: f32, y: f32) -> f32 {
    (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lattice_traces_every_other_pixel_of_every_other_row_and_the_bands_last_row() {
        let (w, h) = (12, 20);
        let at = |x: usize, y: usize| {
            let y0 = y / BAND * BAND;
            let rows = BAND.min(h - y0);
            Lattice::of(x, y, w, h, y - y0, rows)
        };
        for y in 0..h {
            for x in 0..w {
                let l = at(x, y);
                let border = x == 0 || y == 0 || x + 1 == w || y + 1 == h;
                let last = y % BAND == BAND - 1 || y + 1 == h;
                let want = if border || (x % 2 == 0 && (y % 2 == 0 || last)) {
                    Lattice::Traced
                } else if y % 2 == 0 || last {
                    Lattice::Row
                } else {
                    Lattice::Column
                };
                assert_eq!(l, want, "({x}, {y})");
                // What waits has its neighbours where it will look for them: in its row
                // traced, in the rows above and below of its band traced or in a row.
                match l {
                    Lattice::Row => {
                        assert_eq!(at(x - 1, y), Lattice::Traced);
                        assert_eq!(at(x + 1, y), Lattice::Traced);
                    }
                    Lattice::Column => {
                        assert_eq!(y / BAND, (y + 1) / BAND);
                        for yy in [y - 1, y + 1] {
                            for xx in [x - 1, x, x + 1] {
                                assert_ne!(at(xx, yy), Lattice::Column, "({xx}, {yy})");
                            }
                        }
                    }
                    Lattice::Traced => {}
                }
            }
        }
        // About a third of a band's pixels traced away from the border.
        let traced = (1..h - 1)
            .flat_map(|y| (1..w - 1).map(move |x| (x, y)))
            .filter(|&(x, y)| at(x, y) == Lattice::Traced)
            .count();
        let inner = (w - 2) * (h - 2);
        assert!(
            traced * 4 > inner && traced * 5 / 2 < inner,
            "{traced} of {inner}"
        );
    }

    fn look(u: f32, back: bool) -> EdgeLook {
        EdgeLook {
            r: EdgeRay {
                u,
                v: 0.2,
                s: 0.4,
                t: 0.6,
                thickness: 2.0,
                per_world: Vec2::new(1.0, 3.0),
            },
            back,
            lod: 1.0,
        }
    }

    #[test]
    fn two_edge_look_ups_mean_across_the_contours_wrap_and_not_across_fields() {
        let (a, mut b) = (look(0.3, false), look(0.5, false));
        b.r.v = 0.4;
        b.r.thickness = 4.0;
        b.lod = 2.0;
        let m = a.mean(&b).unwrap();
        assert!((m.r.u - 0.4).abs() < 1e-6 && (m.r.v - 0.3).abs() < 1e-6);
        assert_eq!((m.r.thickness, m.lod, m.back), (3.0, 1.5, false));
        // M_u wraps at 1: the mean of 0.96 and 0.02 is 0.99, not 0.49.
        let m = look(0.96, true).mean(&look(0.02, true)).unwrap();
        assert!((m.r.u - 0.99).abs() < 1e-5, "{}", m.r.u);
        let m = look(0.02, true).mean(&look(0.92, true)).unwrap();
        assert!((m.r.u - 0.97).abs() < 1e-5, "{}", m.r.u);
        // The front-lit and the back-lit fields are not mixed.
        assert!(look(0.3, false).mean(&look(0.3, true)).is_none());
    }
}
