//! Mip-maps of light fields — the thesis's future work "mip-maps for light textures"
//! (ch. 7), built for the 4D case: a pyramid of slabs indexed by a [`Level`] (UV halved
//! `uv` times, ST halved `st` times), each level the box-filtered average of the one
//! below, premultiplied and linear.
//!
//! Two choices are specific to light fields:
//! - **UV levels keep the direction.** A coarse UV texel covers a patch of the surface
//!   seen by a distant pixel along *one* direction. Averaging the finer texels at one ST
//!   camera would instead mix the fan of directions in which that camera sees them (from
//!   an ST plane 0.4 patches above, a whole-patch texel spans ±50°). So each finer texel
//!   u_i is read where the coarse texel's direction, moved to u_i, crosses the ST plane:
//!   s + (u_i − u)·k ([`direction_shear`]), bilinear between cameras; levels are read the
//!   same way ([`Slab::sample_sheared`]).
//! - **ST levels average directions** at a fixed UV point: for a pixel whose footprint
//!   spans many views (a curved surface far away, grazing views, a warp's shear).
//!
//! Odd counts halve to ⌈n/2⌉ samples over the same [0, 1], each a box of 2·n′/n finer
//! samples with fractional end weights, so every level covers exactly the slab.
//! Levels are built on first use and kept with the slab ([`Slab::level`]).
//!
//! ```
//! use lumitex::lightfield::{pyramid::Level, Counts, Plane, Slab, SlabGeometry};
//! use glam::Vec3;
//! let g = SlabGeometry {
//!     uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
//!     st: Plane::new(Vec3::new(-0.5, -0.5, 0.4), Vec3::X * 2.0, Vec3::Y * 2.0),
//! };
//! let slab = Slab::new(g, Counts::new(16, 16, 4, 4)).unwrap();
//! let coarse = slab.level(Level { uv: 2, st: 1 });
//! assert_eq!(coarse.counts(), Counts::new(4, 4, 2, 2));
//! ```

use std::sync::{Arc, Mutex};

use glam::{Vec2, Vec4};
use rayon::prelude::*;

use super::sample::linear as lin;
use super::sample::{Linear16, Taps, Vq};
use super::slab::{sample_position, Counts, Slab, SlabGeometry};

/// A mip level: UV halved `uv` times, ST halved `st` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Level {
    pub uv: u8,
    pub st: u8,
}

impl Level {
    pub const BASE: Level = Level { uv: 0, st: 0 };
}

/// ⌈n / 2^k⌉ (at least 1).
#[inline]
fn halved(n: u32, k: u8) -> u32 {
    let mut n = n;
    for _ in 0..k {
        n = n.div_ceil(2);
    }
    n.max(1)
}

/// The counts of level `l` of a slab of counts `c`.
pub fn level_counts(c: Counts, l: Level) -> Counts {
    Counts::new(
        halved(c.nu, l.uv),
        halved(c.nv, l.uv),
        halved(c.ns, l.st),
        halved(c.nt, l.st),
    )
}

/// The coarsest level: UV down to 1×1, ST down to 1×1.
pub fn coarsest(c: Counts) -> Level {
    let steps = |n: u32| (32 - (n.max(1) - 1).leading_zeros()) as u8; // ⌈log2 n⌉
    Level {
        uv: steps(c.nu.max(c.nv)),
        st: steps(c.ns.max(c.nt)),
    }
}

/// How far (normalised ST units) the ST point of a fixed direction moves per normalised
/// UV unit: |uv edge| / |st edge| per axis for parallel planes with parallel edges (light
/// textures, edge fields, Levoy's cube); 0 for an ST plane at infinity (ST is the
/// direction) and for planes that are not parallel (the plain kernel is used there).
pub fn direction_shear(g: &SlabGeometry) -> Vec2 {
    if g.st.at_infinity() || g.uv.at_infinity() {
        return Vec2::ZERO;
    }
    let axis = |a: glam::Vec3, b: glam::Vec3| {
        let (la, lb) = (a.length(), b.length());
        if la <= 0.0 || lb <= 0.0 {
            return None;
        }
        let c = a.dot(b) / (la * lb);
        (c.abs() > 1.0 - 1e-5).then(|| c.signum() * la / lb)
    };
    let n_uv = g.uv.normal().normalize_or_zero();
    let n_st = g.st.normal().normalize_or_zero();
    if n_uv.cross(n_st).length() > 1e-4 {
        return Vec2::ZERO;
    }
    match (
        axis(g.uv.edge_a, g.st.edge_a),
        axis(g.uv.edge_b, g.st.edge_b),
    ) {
        (Some(a), Some(b)) => Vec2::new(a, b),
        _ => Vec2::ZERO,
    }
}

/// Box weights from `n` samples down to `m` (≤ n) over [0, 1]: for each coarse sample,
/// (first fine index, weights), the weights summing to 1.
fn box_weights(n: u32, m: u32) -> Vec<(u32, Vec<f32>)> {
    (0..m)
        .map(|j| {
            let (a, b) = (
                j as f64 * n as f64 / m as f64,
                (j + 1) as f64 * n as f64 / m as f64,
            );
            let first = a.floor() as u32;
            let last = (b.ceil() as u32).min(n).max(first + 1);
            let w = (first..last)
                .map(|i| {
                    let lo = (i as f64).max(a);
                    let hi = ((i + 1) as f64).min(b);
                    ((hi - lo).max(0.0) / (b - a)) as f32
                })
                .collect();
            (first, w)
        })
        .collect()
}

/// The mip levels built so far, kept with their slab (not part of its equality; a clone
/// starts empty).
#[derive(Default)]
pub struct Levels(Mutex<Vec<(Level, Arc<Slab>)>>);

impl Clone for Levels {
    fn clone(&self) -> Self {
        Levels::default()
    }
}

impl std::fmt::Debug for Levels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |l| l.len());
        write!(f, "Levels({n} built)")
    }
}

impl Levels {
    fn get(&self, l: Level) -> Option<Arc<Slab>> {
        let g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        g.iter().find(|(k, _)| *k == l).map(|(_, s)| s.clone())
    }

    fn insert(&self, l: Level, s: Arc<Slab>) -> Arc<Slab> {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, x)) = g.iter().find(|(k, _)| *k == l) {
            return x.clone();
        }
        g.push((l, s.clone()));
        s
    }

    /// Forgets every level (the samples changed).
    pub(crate) fn clear(&mut self) {
        self.0.get_mut().unwrap_or_else(|e| e.into_inner()).clear();
    }

    /// Bytes held by the built levels (RGBA8 and 16-bit copies).
    pub fn bytes(&self) -> u64 {
        let g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        g.iter().map(|(_, s)| s.counts().len() as u64 * 12).sum()
    }
}

impl Slab {
    /// Mip level `l` of this slab (clamped to [`coarsest`]), built on first use from the
    /// level below it and kept. Renderers read [`Level::BASE`] from the slab itself (asked
    /// for here, it is a prepared clone). No lock is held
    /// while a level is built, so calling this from inside a parallel loop cannot deadlock;
    /// two threads may then build the same level once each (the first kept).
    pub fn level(&self, l: Level) -> Arc<Slab> {
        let top = coarsest(self.counts());
        let l = Level {
            uv: l.uv.min(top.uv),
            st: l.st.min(top.st),
        };
        if let Some(s) = self.levels.get(l) {
            return s;
        }
        let built = if l.uv > 0 {
            let below = Level { uv: l.uv - 1, ..l };
            if below == Level::BASE {
                halve_uv(self)
            } else {
                halve_uv(&self.level(below))
            }
        } else if l.st > 0 {
            let below = Level { st: l.st - 1, ..l };
            if below == Level::BASE {
                halve_st(self)
            } else {
                halve_st(&self.level(below))
            }
        } else {
            // Level 0 asked for explicitly: a prepared copy (callers normally use the
            // slab itself).
            let s = self.clone();
            s.prepare();
            s
        };
        self.levels.insert(l, Arc::new(built))
    }

    /// Bytes held by this slab's built mip levels.
    pub fn level_bytes(&self) -> u64 {
        self.levels.bytes()
    }
}

/// The levels of one slab a frame reads, all built before the frame's look-ups (so the
/// parallel look-up pass only reads), with the trilinear blend between them.
pub struct Pyramid<'a> {
    base: &'a Slab,
    upto: Level,
    /// Level (uv, st) at `uv·(upto.st + 1) + st`; the base's entry is unused.
    levels: Vec<Option<Arc<Slab>>>,
    /// [`direction_shear`] of the slab: how levels are read.
    pub shear: Vec2,
}

impl<'a> Pyramid<'a> {
    /// The levels of `base` up to `upto` (clamped to [`coarsest`]), built if need be.
    pub fn new(base: &'a Slab, upto: Level) -> Self {
        let top = coarsest(base.counts());
        let upto = Level {
            uv: upto.uv.min(top.uv),
            st: upto.st.min(top.st),
        };
        let mut levels = Vec::new();
        for uv in 0..=upto.uv {
            for st in 0..=upto.st {
                let l = Level { uv, st };
                levels.push((l != Level::BASE).then(|| base.level(l)));
            }
        }
        Pyramid {
            base,
            upto,
            levels,
            shear: direction_shear(&base.geometry),
        }
    }

    /// The highest level built.
    pub fn upto(&self) -> Level {
        self.upto
    }

    /// Level `l` (clamped to [`Pyramid::upto`]); the base slab itself at level 0.
    #[inline]
    pub fn level(&self, l: Level) -> &Slab {
        let (uv, st) = (l.uv.min(self.upto.uv), l.st.min(self.upto.st));
        if uv == 0 && st == 0 {
            return self.base;
        }
        match &self.levels[uv as usize * (self.upto.st as usize + 1) + st as usize] {
            Some(s) => s,
            None => self.base,
        }
    }

    /// The blend of `read` over the levels a footprint reaches ([`Pyramid::blend`]):
    /// `read(level, shear)` reads one level — `None` at the base (the plain kernel, so a
    /// footprint within the base reads exactly what it would without mip-maps), the
    /// slab's [`direction_shear`] above it (a fixed-direction read).
    #[inline]
    pub fn read(&self, lod: Vec2, mut read: impl FnMut(Level, Option<Vec2>) -> Vec4) -> Vec4 {
        let (ls, n) = self.blend(lod);
        if n == 1 && ls[0].0 == Level::BASE {
            return read(Level::BASE, None);
        }
        ls[..n].iter().fold(Vec4::ZERO, |c, &(l, w)| {
            c + w * read(l, (l != Level::BASE).then_some(self.shear))
        })
    }

    /// The levels a footprint of 2^lod.x UV texels and 2^lod.y ST texels reads and their
    /// weights: linear in log2 of the footprint between the two UV levels around lod.x
    /// and, independently, the two ST levels around lod.y (trilinear mip-mapping, in two
    /// level dimensions); the base alone for footprints up to one texel. At most four.
    #[inline]
    pub fn blend(&self, lod: Vec2) -> ([(Level, f32); 4], usize) {
        let axis = |x: f32, top: u8| -> [(u8, f32); 2] {
            let x = if x.is_finite() {
                x.clamp(0.0, top as f32)
            } else {
                0.0
            };
            let i = x.floor();
            let f = x - i;
            let i = i as u8;
            [(i, 1.0 - f), ((i + 1).min(top), f)]
        };
        let mut out = [(Level::BASE, 0.0); 4];
        let mut n = 0;
        for (uv, wa) in axis(lod.x, self.upto.uv) {
            for (st, wb) in axis(lod.y, self.upto.st) {
                let w = wa * wb;
                if w > 0.0 {
                    out[n] = (Level { uv, st }, w);
                    n += 1;
                }
            }
        }
        (out, n)
    }
}

/// A level built camera by camera: `camera(index, image)` fills one coarse camera's UV
/// image with linear premultiplied values, which are stored at once as RGBA8 samples and
/// the 16-bit copy, both from the exact averages (so levels do not lose precision level
/// after level) — one camera's values held at a time, not the whole level's (a level of a
/// 256×256×32×32 slab was a 268 MB transient of f32s).
fn level_from_cameras(
    g: SlabGeometry,
    c: Counts,
    camera: impl Fn(usize, &mut [Vec4]) + Sync,
) -> Slab {
    let uv_len = c.uv_len();
    let mut rgba = vec![[0u8; 4]; c.len()];
    let mut u16s = vec![[0u16; 4]; c.len()];
    rgba.par_chunks_mut(uv_len)
        .zip(u16s.par_chunks_mut(uv_len))
        .enumerate()
        .for_each_init(
            || vec![Vec4::ZERO; uv_len],
            |img, (cam, (r8, r16))| {
                img.fill(Vec4::ZERO);
                camera(cam, img);
                for ((x, a), b) in img.iter().zip(r8.iter_mut()).zip(r16.iter_mut()) {
                    *a = crate::color::linear_premul_to_rgba8(*x);
                    let x = x.clamp(Vec4::ZERO, Vec4::ONE);
                    *b = [x.x, x.y, x.z, x.w].map(|y| (y * 65535.0 + 0.5) as u16);
                }
            },
        );
    let s = Slab::from_samples(g, c, rgba).expect("a level is smaller than its parent");
    let _ = s.linear.set(u16s);
    s
}

/// One level up in UV: each coarse texel is the box average of the finer texels under it,
/// each read at the coarse texel's direction (bilinear between the finer level's cameras).
fn halve_uv(p: &Slab) -> Slab {
    let c = p.counts();
    let m = Counts::new(c.nu.div_ceil(2), c.nv.div_ceil(2), c.ns, c.nt);
    let k = direction_shear(&p.geometry);
    let (wu, wv) = (box_weights(c.nu, m.nu), box_weights(c.nv, m.nv));
    let uv_len = c.uv_len();
    let st_base = |si: u32, ti: u32| (ti as usize * c.ns as usize + si as usize) * uv_len;
    p.prepare();
    let tap = Tap::of(p);
    if c.nu % 2 == 0 && c.nv % 2 == 0 {
        // The even case reads 16-bit taps by camera and place: the slab's copy, or a VQ
        // slab's codebook copy through its indices (no division per tap).
        fn even<T: Taps + Sync>(x: &T, g: SlabGeometry, c: Counts, m: Counts, k: Vec2) -> Slab {
            level_from_cameras(g, m, |cam, img| halve_uv_even(x, c, m, k, cam, img))
        }
        if let Tap::Linear(lin) = &tap {
            return even(&Linear16(lin), p.geometry, c, m, k);
        }
        if let Some(vq) = p.vq() {
            let lin = Linear16(vq.linear());
            return match vq.is_aligned() {
                true => even(&Vq::<_, true>(vq, lin), p.geometry, c, m, k),
                false => even(&Vq::<_, false>(vq, lin), p.geometry, c, m, k),
            };
        }
    }
    level_from_cameras(p.geometry, m, |cam, img| {
        let (ks, kt) = (cam as u32 % m.ns, cam as u32 / m.ns);
        let (s, t) = (sample_position(ks, c.ns), sample_position(kt, c.nt));
        for (jv, (v0, wvs)) in wv.iter().enumerate() {
            let vc = sample_position(jv as u32, m.nv);
            for (ju, (u0, wus)) in wu.iter().enumerate() {
                let uc = sample_position(ju as u32, m.nu);
                let mut acc = Vec4::ZERO;
                for (dv, &w_v) in wvs.iter().enumerate() {
                    let iv = v0 + dv as u32;
                    let tt = t + (sample_position(iv, c.nv) - vc) * k.y;
                    let (t0, t1, ft) = lin(tt, c.nt);
                    for (du, &w_u) in wus.iter().enumerate() {
                        let iu = u0 + du as u32;
                        let ss = s + (sample_position(iu, c.nu) - uc) * k.x;
                        let (s0, s1, fs) = lin(ss, c.ns);
                        let off = iv as usize * c.nu as usize + iu as usize;
                        let a = tap.at(st_base(s0, t0) + off);
                        let b = tap.at(st_base(s1, t0) + off);
                        let cc = tap.at(st_base(s0, t1) + off);
                        let d = tap.at(st_base(s1, t1) + off);
                        let x = (a + (b - a) * fs) * (1.0 - ft) + (cc + (d - cc) * fs) * ft;
                        acc += x * (w_u * w_v);
                    }
                }
                img[jv * m.nu as usize + ju] = acc;
            }
        }
    })
}

/// [`halve_uv`] for even UV counts from 16-bit taps (a slab's copy, or a VQ codebook's
/// read through the indices): each coarse texel is the mean of exactly 2×2 finer ones, at
/// ∓½ a fine texel from its centre, so the four ST reads (one per finer texel's parity)
/// and their bilinear weights are the same for every coarse texel of a camera and are
/// found once per camera. Fills coarse camera `cam`'s image.
fn halve_uv_even<T: Taps>(x: &T, c: Counts, m: Counts, k: Vec2, cam: usize, img: &mut [Vec4]) {
    let (du, dv) = (0.5 / c.nu as f32 * k.x, 0.5 / c.nv as f32 * k.y);
    let (ks, kt) = (cam as u32 % m.ns, cam as u32 / m.ns);
    let (s, t) = (sample_position(ks, c.ns), sample_position(kt, c.nt));
    // (finer camera, the finer texel's place in its 2×2 block, weight).
    let mut taps = [(0usize, 0u32, 0u32, 0.0f32); 16];
    let mut n = 0;
    for py in 0..2 {
        let (t0, t1, ft) = lin(t + if py == 0 { -dv } else { dv }, c.nt);
        for px in 0..2 {
            let (s0, s1, fs) = lin(s + if px == 0 { -du } else { du }, c.ns);
            for (cam, w) in [
                (x.cam(&c, s0, t0), (1.0 - fs) * (1.0 - ft)),
                (x.cam(&c, s1, t0), fs * (1.0 - ft)),
                (x.cam(&c, s0, t1), (1.0 - fs) * ft),
                (x.cam(&c, s1, t1), fs * ft),
            ] {
                taps[n] = (cam, px, py, 0.25 * w / 65535.0);
                n += 1;
            }
        }
    }
    for jv in 0..m.nv {
        for ju in 0..m.nu {
            let mut acc = Vec4::ZERO;
            for &(cam, px, py, w) in &taps {
                acc += x.at(&c, cam, 2 * ju + px, 2 * jv + py) * w;
            }
            img[(jv * m.nu + ju) as usize] = acc;
        }
    }
}

/// One level up in ST: each coarse camera's UV image is the box average of the finer
/// cameras' at the same UV texel (an average over directions).
fn halve_st(p: &Slab) -> Slab {
    let c = p.counts();
    let m = Counts::new(c.nu, c.nv, c.ns.div_ceil(2), c.nt.div_ceil(2));
    let (ws, wt) = (box_weights(c.ns, m.ns), box_weights(c.nt, m.nt));
    let uv_len = c.uv_len();
    p.prepare();
    let tap = Tap::of(p);
    level_from_cameras(p.geometry, m, |cam, img| {
        let (ks, kt) = (cam % m.ns as usize, cam / m.ns as usize);
        let (s0, wss) = &ws[ks];
        let (t0, wts) = &wt[kt];
        for (dt, &w_t) in wts.iter().enumerate() {
            for (ds, &w_s) in wss.iter().enumerate() {
                let base = ((*t0 as usize + dt) * c.ns as usize + *s0 as usize + ds) * uv_len;
                let w = w_s * w_t;
                for (i, o) in img.iter_mut().enumerate() {
                    *o += tap.at(base + i) * w;
                }
            }
        }
    })
}

/// A slab's samples as linear premultiplied values: the 16-bit copy when it has one
/// (levels always do; a base within the linear cache limit once prepared), else decoded.
enum Tap<'a> {
    Linear(&'a [[u16; 4]]),
    Decode(&'a Slab),
}

impl<'a> Tap<'a> {
    fn of(s: &'a Slab) -> Self {
        match s.linear.get() {
            Some(l) => Tap::Linear(l),
            None => Tap::Decode(s),
        }
    }
    #[inline(always)]
    fn at(&self, i: usize) -> Vec4 {
        match self {
            Tap::Linear(l) => {
                let p = l[i];
                Vec4::new(p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32) * (1.0 / 65535.0)
            }
            Tap::Decode(s) => s.linear_sample(i),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::{Filter, Plane};
    use glam::Vec3;

    /// A light-texture-like geometry: UV [0, 1]², ST [−0.5, 1.5]² at height 0.4.
    fn geometry() -> SlabGeometry {
        SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            st: Plane::new(Vec3::new(-0.5, -0.5, 0.4), Vec3::X * 2.0, Vec3::Y * 2.0),
        }
    }

    fn slab(c: Counts, f: impl Fn(Vec2, Vec2) -> Vec4) -> Slab {
        let mut s = Slab::new(geometry(), c).unwrap();
        for t in 0..c.nt {
            for si in 0..c.ns {
                let img = s.st_image_mut(si, t);
                for v in 0..c.nv {
                    for u in 0..c.nu {
                        let uv = Vec2::new(sample_position(u, c.nu), sample_position(v, c.nv));
                        let st = Vec2::new(sample_position(si, c.ns), sample_position(t, c.nt));
                        img[(v * c.nu + u) as usize] =
                            crate::color::linear_premul_to_rgba8(f(uv, st));
                    }
                }
            }
        }
        s
    }

    #[test]
    fn counts_halve_up_to_one_sample() {
        let c = Counts::new(128, 100, 16, 5);
        assert_eq!(coarsest(c), Level { uv: 7, st: 4 });
        assert_eq!(
            level_counts(c, Level { uv: 1, st: 1 }),
            Counts::new(64, 50, 8, 3)
        );
        assert_eq!(
            level_counts(c, Level { uv: 7, st: 4 }),
            Counts::new(1, 1, 1, 1)
        );
        assert_eq!(
            level_counts(Counts::new(1, 1, 1, 1), Level { uv: 3, st: 3 }),
            Counts::new(1, 1, 1, 1)
        );
        for (n, m) in [(7, 4), (128, 64), (5, 3), (3, 1), (1, 1)] {
            for (_, w) in box_weights(n, m) {
                assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{n}→{m}: {w:?}");
            }
        }
        // 7 → 4: the second coarse sample covers fine [1.75, 3.5].
        let w = box_weights(7, 4);
        assert_eq!(w[1].0, 1);
        assert!((w[1].1[0] - 0.25 / 1.75).abs() < 1e-6 && (w[1].1[2] - 0.5 / 1.75).abs() < 1e-6);
    }

    #[test]
    fn geometry_shear_keeps_a_direction() {
        // UV 1 wide, ST 2 wide, parallel: moving the UV point by 0.1 (normalised) moves a
        // fixed ray's ST point by 0.1 world = 0.05 normalised.
        assert_eq!(direction_shear(&geometry()), Vec2::splat(0.5));
        let mut g = geometry();
        g.st.kind = crate::lightfield::PlaneKind::AtInfinity;
        assert_eq!(direction_shear(&g), Vec2::ZERO);
        let mut g = geometry();
        g.st.edge_b = Vec3::new(0.0, 2.0, 1.0);
        assert_eq!(direction_shear(&g), Vec2::ZERO);
    }

    #[test]
    fn a_constant_field_stays_constant_at_every_level() {
        let c = Counts::new(12, 10, 5, 4);
        let col = Vec4::new(0.3, 0.2, 0.1, 0.6);
        let s = slab(c, |_, _| col);
        let want = s.linear_sample(0);
        let top = coarsest(c);
        for uv in 0..=top.uv {
            for st in 0..=top.st {
                if uv + st == 0 {
                    continue;
                }
                let l = s.level(Level { uv, st });
                assert_eq!(l.counts(), level_counts(c, Level { uv, st }));
                for i in 0..l.counts().len() {
                    assert!(
                        (l.linear_sample(i) - want).abs().max_element() < 2e-5,
                        "{uv},{st}"
                    );
                }
            }
        }
    }

    #[test]
    fn uv_levels_average_the_surface_seen_along_one_direction() {
        // A field that depends on the direction only (a plane seen at infinity): the
        // value is a linear ramp in the ST point minus the UV point's shear. A UV level
        // read at any ray must give the base's value for that direction; averaging at
        // fixed cameras (no shear) would be off by the fan of directions.
        let c = Counts::new(32, 32, 16, 16);
        let k = 0.5;
        let f = |uv: Vec2, st: Vec2| {
            let d = st - uv * k; // constant along a ray
            Vec4::new(0.2 + 0.3 * d.x, 0.2 + 0.3 * d.y, 0.3, 1.0)
        };
        let s = slab(c, f);
        for uv in [1u8, 3, 5] {
            let l = s.level(Level { uv, st: 0 });
            for (u, v, ss, t) in [
                (0.5, 0.5, 0.5, 0.5),
                (0.3, 0.7, 0.4, 0.6),
                (0.45, 0.55, 0.62, 0.37),
            ] {
                let want = s.sample(u, v, ss, t, Filter::Quadrilinear);
                let got = l.sample_sheared(u, v, ss, t, Vec2::splat(k), Filter::Quadrilinear);
                let plain = l.sample(u, v, ss, t, Filter::Quadrilinear);
                assert!(
                    (got - want).abs().max_element() < 4e-3,
                    "level {uv} at {u},{v}: {got} vs {want}"
                );
                if uv == 5 {
                    // One UV texel: the unsheared read sees the view from the patch's
                    // centre, not from (u, v): off by 0.3·k·|u − ½| in red.
                    let off = 0.3 * k * (u - 0.5f32).abs();
                    assert!(
                        ((plain - want).x.abs() - off).abs() < 4e-3,
                        "{plain} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_coarsest_uv_level_is_the_mean_of_each_view() {
        // The same checkerboard in every camera (no parallax): the 1×1 UV level holds its
        // mean, 0.5 of each colour, and the sample's alpha.
        let c = Counts::new(8, 8, 2, 2);
        let s = slab(c, |uv, _| {
            let on = ((uv.x * 8.0) as u32 + (uv.y * 8.0) as u32) % 2 == 0;
            if on {
                Vec4::new(0.8, 0.8, 0.8, 1.0)
            } else {
                Vec4::new(0.0, 0.0, 0.0, 1.0)
            }
        });
        let l = s.level(Level { uv: 3, st: 0 });
        assert_eq!(l.counts(), Counts::new(1, 1, 2, 2));
        let mean = (s.linear_sample(0) + s.linear_sample(1)) * 0.5;
        for i in 0..4 {
            assert!(
                (l.linear_sample(i) - mean).abs().max_element() < 1e-4,
                "{} vs {mean}",
                l.linear_sample(i)
            );
        }
    }

    #[test]
    fn st_levels_average_views_and_levels_are_kept() {
        let c = Counts::new(4, 4, 4, 4);
        let s = slab(c, |_, st| Vec4::new(st.x, st.y, 0.0, 1.0));
        let l = s.level(Level { uv: 0, st: 2 });
        assert_eq!(l.counts(), Counts::new(4, 4, 1, 1));
        // The mean over the 16 cameras of the base samples.
        let mut mean = Vec4::ZERO;
        for cam in 0..16 {
            mean += s.linear_sample(cam * 16);
        }
        mean /= 16.0;
        assert!((l.linear_sample(0) - mean).abs().max_element() < 1e-4);
        // Built once, then the same level comes back; a clone starts without levels.
        assert!(Arc::ptr_eq(&l, &s.level(Level { uv: 0, st: 2 })));
        assert!(s.level_bytes() > 0);
        assert_eq!(s.clone().level_bytes(), 0);
        // Changing the samples forgets the levels.
        let mut s = s;
        s.samples_mut()[0] = [0; 4];
        assert_eq!(s.level_bytes(), 0);
    }

    #[test]
    fn blends_are_trilinear_in_log2_of_the_footprint() {
        let c = Counts::new(16, 16, 4, 4);
        let s = slab(c, |_, _| Vec4::ONE);
        let p = Pyramid::new(&s, Level { uv: 9, st: 9 });
        assert_eq!(p.upto(), Level { uv: 4, st: 2 });
        let at = |lod: Vec2| {
            let (b, n) = p.blend(lod);
            b[..n].to_vec()
        };
        // Up to one texel: the base alone (today's look-up).
        assert_eq!(at(Vec2::new(-3.0, 0.0)), vec![(Level::BASE, 1.0)]);
        assert_eq!(at(Vec2::new(f32::NAN, -1.0)), vec![(Level::BASE, 1.0)]);
        // 2^1.25 texels in UV: levels 1 and 2, ¾ and ¼.
        let b = at(Vec2::new(1.25, 0.0));
        assert_eq!(
            b,
            vec![
                (Level { uv: 1, st: 0 }, 0.75),
                (Level { uv: 2, st: 0 }, 0.25)
            ]
        );
        // Both: four levels whose weights sum to 1; beyond the top, the top alone.
        let b = at(Vec2::new(0.5, 1.5));
        assert_eq!(b.len(), 4);
        assert!((b.iter().map(|x| x.1).sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(
            at(Vec2::new(40.0, 40.0)),
            vec![(Level { uv: 4, st: 2 }, 1.0)]
        );
        assert!(std::ptr::eq(p.level(Level::BASE), &s));
        assert_eq!(
            p.level(Level { uv: 2, st: 1 }).counts(),
            Counts::new(4, 4, 2, 2)
        );
    }

    #[test]
    fn sheared_with_no_shear_is_the_plain_kernel() {
        let c = Counts::new(8, 6, 4, 5);
        let s = slab(c, |uv, st| {
            Vec4::new(uv.x, uv.y * st.x, st.y, 0.5 + 0.5 * uv.x)
        });
        for f in [
            Filter::Nearest,
            Filter::Uv,
            Filter::St,
            Filter::Quadrilinear,
        ] {
            for (u, v, ss, t) in [
                (0.1, 0.9, 0.3, 0.7),
                (0.55, 0.2, 0.95, 0.05),
                (0.0, 1.0, 0.5, 0.5),
            ] {
                let a = s.sample(u, v, ss, t, f);
                let b = s.sample_sheared(u, v, ss, t, Vec2::ZERO, f);
                assert!((a - b).abs().max_element() < 1e-5, "{f:?}: {a} vs {b}");
            }
        }
    }
}
