//! Filtering light textures (thesis 4.2): "using the cropped light texture the near-edge
//! samples are filtered with complementary samples on \[the\] other side". Within `width`
//! (a fraction of a tile) of a tile edge, a sample at L_u is blended with the sample at
//! 1 − L_u — the one the same distance across the seam in the neighbouring tile — with
//! weight ½·(1 − distance/width): both sides agree (½ + ½) on the seam, the blend fades
//! to the plain sample at `width`. The ST coordinates move with the UV point so the view
//! direction is kept. Filtering applies in U and in V (4 samples in a corner).
//!
//! A periodic patch (all of `lumitex author`'s, uncropped) needs no blending, but its
//! reconstruction must wrap: between the last UV sample and the tile's edge the filter
//! interpolates towards the first sample of the next tile, seen from the camera one patch
//! further along ([`wrapped`]) — clamping there instead leaves a visible seam.
//!
//! [`seam_visibility`] measures what is left: the mean absolute colour difference between
//! neighbouring pixels in different tiles ÷ that between neighbours in the same tile.

use glam::{Vec2, Vec4};

use super::tile::TexelRay;
use crate::lightfield::sample::MixedSlabs;
use crate::lightfield::{Counts, Filter, Slab};

/// What a light texture is read from: one slab, or a relit blend of a relightable field's
/// slabs ([`MixedSlabs`]).
pub trait Source {
    fn counts(&self) -> Counts;
    fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4;
    /// Whether [`wrapped`] passes the neighbouring tile's reads at the ray's own position
    /// in that tile (u ± 1, clamped to its border samples by the kernel) rather than at
    /// the border sample itself — the two are the same for the plain kernel; a sheared
    /// one ([`Sheared`]) needs the true position to keep the ray's direction.
    fn reads_beyond_the_border(&self) -> bool {
        false
    }
}

/// A mip level ([`crate::lightfield::pyramid`]) read at a fixed view direction
/// ([`Slab::sample_sheared`]).
#[derive(Clone, Copy)]
pub struct Sheared<'a> {
    pub slab: &'a Slab,
    pub shear: Vec2,
}

impl Source for Sheared<'_> {
    #[inline]
    fn counts(&self) -> Counts {
        self.slab.counts()
    }
    #[inline]
    fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
        self.slab.sample_sheared(u, v, s, t, self.shear, filter)
    }
    fn reads_beyond_the_border(&self) -> bool {
        true
    }
}

impl Source for Slab {
    #[inline]
    fn counts(&self) -> Counts {
        Slab::counts(self)
    }
    #[inline]
    fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
        Slab::sample(self, u, v, s, t, filter)
    }
}

impl Source for MixedSlabs<'_> {
    #[inline]
    fn counts(&self) -> Counts {
        MixedSlabs::counts(self)
    }
    #[inline]
    fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
        MixedSlabs::sample(self, u, v, s, t, filter)
    }
    fn reads_beyond_the_border(&self) -> bool {
        self.is_sheared()
    }
}

/// Within half a sample of a tile edge: (the other side's UV coordinate, the ST shift in
/// patches, its weight).
#[inline]
fn border(x: f32, n: u32) -> Option<(f32, f32, f32)> {
    let x0 = 0.5 / n as f32;
    if x < x0 {
        Some((1.0 - x0, 1.0, 1.0 - (x * n as f32 + 0.5)))
    } else if x > 1.0 - x0 {
        Some((x0, -1.0, (x - (1.0 - x0)) * n as f32))
    } else {
        None
    }
}

/// L(u, v, s, t) of a periodic light texture: near a tile edge the UV interpolation wraps to
/// the neighbouring tile's first (or last) samples, whose ST coordinates are one patch
/// (`uv_per_st` in normalised ST units) further along the same view.
#[inline]
pub fn wrapped<S: Source + ?Sized>(
    slab: &S,
    u: f32,
    v: f32,
    s: f32,
    t: f32,
    uv_per_st: Vec2,
    filter: Filter,
) -> Vec4 {
    let c = slab.counts();
    let (bu, bv) = if filter == Filter::Quadrilinear || filter == Filter::Uv {
        (border(u, c.nu), border(v, c.nv))
    } else {
        (None, None)
    };
    if bu.is_none() && bv.is_none() {
        return slab.sample(u, v, s, t, filter);
    }
    let (mut uo, su, wu) = bu.unwrap_or((u, 0.0, 0.0));
    let (mut vo, sv, wv) = bv.unwrap_or((v, 0.0, 0.0));
    if slab.reads_beyond_the_border() {
        (uo, vo) = (u + su, v + sv);
    }
    let (so, to) = (s + su * uv_per_st.x, t + sv * uv_per_st.y);
    let mut acc = slab.sample(u, v, s, t, filter) * ((1.0 - wu) * (1.0 - wv));
    if wu > 0.0 {
        acc += slab.sample(uo, v, so, t, filter) * (wu * (1.0 - wv));
    }
    if wv > 0.0 {
        acc += slab.sample(u, vo, s, to, filter) * ((1.0 - wu) * wv);
    }
    if wu > 0.0 && wv > 0.0 {
        acc += slab.sample(uo, vo, so, to, filter) * (wu * wv);
    }
    acc
}

/// One texel of a light texture: wrapped at tile edges when `wrap` (periodic patches),
/// and blended with its complement across the seam within `width` of a tile edge.
pub fn filtered<S: Source + ?Sized>(
    slab: &S,
    r: &TexelRay,
    width: f32,
    wrap: bool,
    uv_per_st: Vec2,
    filter: Filter,
) -> Vec4 {
    let sample = |u: f32, v: f32, s: f32, t: f32| {
        if wrap {
            wrapped(slab, u, v, s, t, uv_per_st, filter)
        } else {
            slab.sample(u, v, s, t, filter)
        }
    };
    let plain = sample(r.u, r.v, r.s, r.t);
    if width <= 0.0 {
        return plain;
    }
    let weight = |x: f32| {
        let d = x.min(1.0 - x);
        if d < width {
            0.5 * (1.0 - d / width)
        } else {
            0.0
        }
    };
    let (wu, wv) = (weight(r.u), weight(r.v));
    if wu == 0.0 && wv == 0.0 {
        return plain;
    }
    // The complementary UV point and the ST point the same view reaches from it.
    let cu = 1.0 - r.u;
    let cv = 1.0 - r.v;
    let cs = (r.s + (cu - r.u) * uv_per_st.x).clamp(0.0, 1.0);
    let ct = (r.t + (cv - r.v) * uv_per_st.y).clamp(0.0, 1.0);
    let mut c = plain * ((1.0 - wu) * (1.0 - wv));
    if wu > 0.0 {
        c += sample(cu, r.v, cs, r.t) * (wu * (1.0 - wv));
    }
    if wv > 0.0 {
        c += sample(r.u, cv, r.s, ct) * ((1.0 - wu) * wv);
    }
    if wu > 0.0 && wv > 0.0 {
        c += sample(cu, cv, cs, ct) * (wu * wv);
    }
    c
}

/// Mean absolute colour step between 4-neighbouring pixels that are both textured
/// (`tile` = the tile a pixel reads, `None` elsewhere), by kind of pair: [same tile,
/// different tiles, tiles across the surface's wrap], each as (sum, count). `wrap` gives
/// the tiles around per axis where the surface closes: a wrap pair is the last tile next
/// to the first along that axis (index n − 1 beside 0, the other index equal) — other
/// jumps, such as a handle seen in front of the body, are ordinary tile edges.
fn steps(
    pixels: &[Vec4],
    tile: &[Option<(i32, i32)>],
    width: usize,
    wrap: &dyn Fn((i32, i32)) -> [Option<i32>; 2],
) -> [(f64, u64); 3] {
    let across = |n: Option<i32>, d: i32, other: i32| {
        n.is_some_and(|n| n > 2 && d.abs() == n - 1 && other == 0)
    };
    let mut acc = [(0f64, 0u64); 3];
    let h = pixels.len() / width.max(1);
    for y in 0..h {
        for x in 0..width {
            let i = y * width + x;
            let Some(a) = tile[i] else { continue };
            for j in [
                (x + 1 < width).then_some(i + 1),
                (y + 1 < h).then_some(i + width),
            ]
            .into_iter()
            .flatten()
            {
                let Some(b) = tile[j] else { continue };
                let d = (pixels[i] - pixels[j]).truncate().abs();
                let d = f64::from(d.x + d.y + d.z) / 3.0;
                let (dx, dy) = (a.0 - b.0, a.1 - b.1);
                // Only pairs across a tile edge ask the surface about its wraps.
                let k = if a == b {
                    0
                } else {
                    let w = wrap(a);
                    if across(w[0], dx, dy) || across(w[1], dy, dx) {
                        2
                    } else {
                        1
                    }
                };
                acc[k].0 += d;
                acc[k].1 += 1;
            }
        }
    }
    acc
}

/// The seam measure: (mean step across tile edges, mean step within tiles, their ratio);
/// `None` without both kinds of pairs. 1 means the tile edges are invisible.
pub fn seam_visibility(
    pixels: &[Vec4],
    tile: &[Option<(i32, i32)>],
    width: usize,
) -> Option<(f64, f64, f64)> {
    let [(inside, ni), (seam, ns), _] = steps(pixels, tile, width, &|_| [None, None]);
    if ns == 0 || ni == 0 {
        return None;
    }
    let (s, i) = (seam / ns as f64, inside / ni as f64);
    Some((s, i, if i > 0.0 { s / i } else { f64::INFINITY }))
}

/// The seam measure across the surface's wrap alone (the last tile around against the
/// first; `wrap(tile)` says how many tiles close the ring of that tile around O_u and its
/// column around O_v, where they close, three or more): mean step there ÷ mean
/// step within tiles; `None` where no pixel pair crosses it. Equal to the interior edges'
/// ratio when the wrap shows no more than any tile edge.
pub fn wrap_visibility(
    pixels: &[Vec4],
    tile: &[Option<(i32, i32)>],
    width: usize,
    wrap: &dyn Fn((i32, i32)) -> [Option<i32>; 2],
) -> Option<f64> {
    let [(inside, ni), _, (wrap, nw)] = steps(pixels, tile, width, wrap);
    (nw > 0 && ni > 0 && inside > 0.0).then(|| (wrap / nw as f64) / (inside / ni as f64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::{Counts, Plane, SlabGeometry};
    use glam::Vec3;

    /// A slab whose colour is its u coordinate (red) — a ramp with a jump at the seam.
    fn ramp() -> Slab {
        let g = SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            st: Plane::new(Vec3::new(0.0, 0.0, 1.0), Vec3::X, Vec3::Y),
        };
        let mut s = Slab::new(g, Counts::new(64, 2, 2, 2)).unwrap();
        for (i, px) in s.samples_mut().iter_mut().enumerate() {
            *px = [((i % 64) * 4) as u8, 0, 0, 255];
        }
        s
    }

    #[test]
    fn filtering_closes_the_seam_and_leaves_the_middle_alone() {
        let s = ramp();
        let at = |u: f32, w: f32| {
            let r = TexelRay {
                u,
                v: 0.5,
                s: 0.5,
                t: 0.5,
                w: Vec3::NEG_Z,
            };
            filtered(&s, &r, w, false, Vec2::ONE, Filter::Quadrilinear).x
        };
        // Unfiltered: the ramp jumps by ~1 across the seam (u → 1 then 0).
        assert!(at(0.999, 0.0) - at(0.001, 0.0) > 0.9);
        // Filtered: both sides meet.
        assert!((at(0.999, 0.1) - at(0.001, 0.1)).abs() < 0.02);
        // Away from the seam nothing changes.
        assert!((at(0.5, 0.1) - at(0.5, 0.0)).abs() < 1e-6);
    }

    #[test]
    fn visibility_ratio_sees_a_jump() {
        // 8×1 pixels in two tiles: smooth inside, a jump of 1 at the seam.
        let px: Vec<Vec4> = [0.0, 0.1, 0.2, 0.3, 1.3, 1.4, 1.5, 1.6]
            .iter()
            .map(|&x| Vec4::new(x, x, x, 1.0))
            .collect();
        let tile: Vec<_> = (0..8).map(|i| Some((i / 4, 0))).collect();
        let (s, i, r) = seam_visibility(&px, &tile, 8).unwrap();
        assert!((s - 1.0).abs() < 1e-6 && (i - 0.1).abs() < 1e-6 && (r - 10.0).abs() < 1e-4);
    }
    #[test]
    fn only_the_last_tile_beside_the_first_is_the_wrap() {
        // One row of pixels: tiles 6 6 7 7 | 0 0 1 1 (the wrap of 8 around, a step of 1),
        // then | 5 5 (a jump such as a handle in front of the body, a step of 3). Within
        // tiles the colour steps by 0.1.
        let tile: Vec<_> = [6, 6, 7, 7, 0, 0, 1, 1, 5, 5]
            .iter()
            .map(|&t| Some((t, 0)))
            .collect();
        let mut v = 0.0;
        let px: Vec<Vec4> = (0..tile.len())
            .map(|x| {
                v += match x {
                    4 => 1.0,
                    8 => 3.0,
                    _ => 0.1,
                };
                Vec4::new(v, v, v, 1.0)
            })
            .collect();
        let w = tile.len();
        let r = wrap_visibility(&px, &tile, w, &|_| [Some(8), None]).unwrap();
        assert!((r - 10.0).abs() < 1e-4, "{r}");
        // Without a wrap along u there is none to measure.
        assert!(wrap_visibility(&px, &tile, w, &|_| [None, Some(8)]).is_none());
    }
}
