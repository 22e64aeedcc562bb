//! Reconstruction of L(u, v, s, t) from the slab's samples (thesis 2.2.1: "bilinear over
//! ST or UV, or quadrilinear over both"). Interpolation runs on linear, premultiplied
//! values; coordinates outside [0, 1] clamp to the border samples.

use glam::{Vec3, Vec4};

use super::slab::{Counts, Slab};
use crate::color::decode_lut;

/// Reconstruction kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Filter {
    /// Nearest sample in all four dimensions (1 tap).
    Nearest,
    /// Bilinear over UV, nearest over ST (4 taps).
    Uv,
    /// Bilinear over ST, nearest over UV (4 taps).
    St,
    /// Quadrilinear over UV and ST (16 taps).
    #[default]
    Quadrilinear,
}

impl Filter {
    /// The name flags and scene files give it (what [`str::parse`] reads back).
    pub fn name(self) -> &'static str {
        match self {
            Filter::Nearest => "nearest",
            Filter::Uv => "uv",
            Filter::St => "st",
            Filter::Quadrilinear => "quadrilinear",
        }
    }
}

impl std::str::FromStr for Filter {
    type Err = crate::Error;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "nearest" => Ok(Filter::Nearest),
            "uv" => Ok(Filter::Uv),
            "st" => Ok(Filter::St),
            "quadrilinear" | "quad" => Ok(Filter::Quadrilinear),
            _ => Err(crate::Error::param(
                "filter",
                format!("unknown filter '{s}' (expected nearest, uv, st or quadrilinear)"),
            )),
        }
    }
}

/// Index of the nearest sample to coordinate `x` among `n` at (i + 0.5)/n.
#[inline]
fn nearest(x: f32, n: u32) -> u32 {
    // f32::max maps NaN to 0.0, so a NaN coordinate reads the first sample.
    ((x * n as f32).max(0.0) as u32).min(n - 1)
}

/// Two neighbouring sample indices and the weight of the second (clamped at the ends).
#[inline]
pub(crate) fn linear(x: f32, n: u32) -> (u32, u32, f32) {
    let p = (x * n as f32 - 0.5).max(0.0).min((n - 1) as f32);
    let i0 = p as u32;
    let i1 = (i0 + 1).min(n - 1);
    (i0, i1, p - i0 as f32)
}

/// Where reconstruction reads its taps from: the RGBA8 samples through the sRGB table,
/// or the 16-bit linear copy of [`Slab::prepare`]. `SCALE` turns the weighted sum of
/// raw taps into linear premultiplied RGBA.
pub(crate) trait Taps {
    const SCALE: f32;
    /// The tap of sample `idx` (`[t][s][v][u]`, as [`Slab::samples`] numbers them).
    fn tap(&self, idx: usize) -> Vec4;
    /// Camera (s, t)'s UV image, in the taps' own addressing: where it starts in the
    /// samples (a VQ slab: its block row and the camera's place inside a codeword).
    #[inline(always)]
    fn cam(&self, c: &Counts, s: u32, t: u32) -> usize {
        camera_start(c, s, t)
    }
    /// The tap of sample (u, v) of camera `cam` ([`Taps::cam`]).
    #[inline(always)]
    fn at(&self, c: &Counts, cam: usize, u: u32, v: u32) -> Vec4 {
        self.tap(cam + v as usize * c.nu as usize + u as usize)
    }
}

struct Srgb8<'a>(&'a [[u8; 4]], &'a [f32; 256]);

impl Taps for Srgb8<'_> {
    const SCALE: f32 = 1.0;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        let p = self.0[idx];
        let a = p[3] as f32 * (1.0 / 255.0);
        Vec4::new(
            self.1[p[0] as usize] * a,
            self.1[p[1] as usize] * a,
            self.1[p[2] as usize] * a,
            a,
        )
    }
}

pub(crate) struct Linear16<'a>(pub(crate) &'a [[u16; 4]]);

impl Taps for Linear16<'_> {
    const SCALE: f32 = 1.0 / 65535.0;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        let p = self.0[idx];
        Vec4::new(p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32)
    }
}

/// A VQ slab read through its block indices: `T` reads the codebook (RGBA8 through the
/// sRGB table, or its 16-bit copy) with the same arithmetic as a plain slab's samples;
/// `A`: the slab is aligned VQ (its taps add the camera's shift).
pub(crate) struct Vq<'a, T, const A: bool>(pub(crate) &'a super::vq::VqSlab, pub(crate) T);

/// Evaluates `$body` with `$taps` bound to a VQ slab's reader ([`Vq`]): through its
/// codebook's 16-bit copy when built, else RGBA8 through the sRGB table; aligned or
/// plain addressing — the four monomorphic readers behind one branch per call.
macro_rules! with_vq_taps {
    ($vq:expr, |$taps:ident| $body:expr) => {{
        let vq: &super::vq::VqSlab = $vq;
        match (vq.has_linear(), vq.is_aligned()) {
            (true, false) => {
                let $taps = &Vq::<_, false>(vq, Linear16(vq.linear()));
                $body
            }
            (true, true) => {
                let $taps = &Vq::<_, true>(vq, Linear16(vq.linear()));
                $body
            }
            (false, false) => {
                let $taps = &Vq::<_, false>(vq, Srgb8(vq.codebook(), decode_lut()));
                $body
            }
            (false, true) => {
                let $taps = &Vq::<_, true>(vq, Srgb8(vq.codebook(), decode_lut()));
                $body
            }
        }
    }};
}

/// The scale of a reader's taps (to linear premultiplied RGBA in 0..=1).
fn scale_of<T: Taps>(_: &T) -> f32 {
    T::SCALE
}

impl<T: Taps, const A: bool> Taps for Vq<'_, T, A> {
    const SCALE: f32 = T::SCALE;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        self.1.tap(self.0.entry(idx))
    }
    #[inline(always)]
    fn cam(&self, _: &Counts, s: u32, t: u32) -> usize {
        self.0.camera(s, t)
    }
    #[inline(always)]
    fn at(&self, _: &Counts, cam: usize, u: u32, v: u32) -> Vec4 {
        self.1.tap(self.0.entry_at::<A>(cam, u, v))
    }
}

/// Bilinear over UV within camera `cam`'s image ([`Taps::cam`]).
#[inline(always)]
fn bilinear_uv<T: Taps>(
    x: &T,
    c: &Counts,
    cam: usize,
    u: (u32, u32, f32),
    v: (u32, u32, f32),
) -> Vec4 {
    let a = x.at(c, cam, u.0, v.0);
    let b = x.at(c, cam, u.1, v.0);
    let cc = x.at(c, cam, u.0, v.1);
    let d = x.at(c, cam, u.1, v.1);
    let top = a + (b - a) * u.2;
    let bot = cc + (d - cc) * u.2;
    top + (bot - top) * v.2
}

/// Bilinear over ST of UV sample (u, v) of each camera, the (index, index, weight) pairs
/// of [`linear`].
#[inline(always)]
fn bilinear_st<T: Taps>(
    x: &T,
    c: &Counts,
    (u, v): (u32, u32),
    (s0, s1, fs): (u32, u32, f32),
    (t0, t1, ft): (u32, u32, f32),
) -> Vec4 {
    let a = x.at(c, x.cam(c, s0, t0), u, v);
    let b = x.at(c, x.cam(c, s1, t0), u, v);
    let cc = x.at(c, x.cam(c, s0, t1), u, v);
    let d = x.at(c, x.cam(c, s1, t1), u, v);
    let top = a + (b - a) * fs;
    let bot = cc + (d - cc) * fs;
    top + (bot - top) * ft
}

#[inline(always)]
fn reconstruct<T: Taps>(x: &T, c: Counts, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
    let c = &c;
    let raw = match filter {
        Filter::Nearest => {
            let cam = x.cam(c, nearest(s, c.ns), nearest(t, c.nt));
            x.at(c, cam, nearest(u, c.nu), nearest(v, c.nv))
        }
        Filter::Uv => {
            let cam = x.cam(c, nearest(s, c.ns), nearest(t, c.nt));
            bilinear_uv(x, c, cam, linear(u, c.nu), linear(v, c.nv))
        }
        Filter::St => {
            let uv = (nearest(u, c.nu), nearest(v, c.nv));
            bilinear_st(x, c, uv, linear(s, c.ns), linear(t, c.nt))
        }
        Filter::Quadrilinear => {
            let lu = linear(u, c.nu);
            let lv = linear(v, c.nv);
            let (s0, s1, fs) = linear(s, c.ns);
            let (t0, t1, ft) = linear(t, c.nt);
            let a = bilinear_uv(x, c, x.cam(c, s0, t0), lu, lv);
            let b = bilinear_uv(x, c, x.cam(c, s1, t0), lu, lv);
            let cc = bilinear_uv(x, c, x.cam(c, s0, t1), lu, lv);
            let d = bilinear_uv(x, c, x.cam(c, s1, t1), lu, lv);
            let top = a + (b - a) * fs;
            let bot = cc + (d - cc) * fs;
            top + (bot - top) * ft
        }
    };
    raw * T::SCALE
}

impl Slab {
    /// L(u, v, s, t) as linear premultiplied RGBA, with the given kernel. Reads the
    /// 16-bit linear copy when [`Slab::prepare`] has built it (within 1/65535 of the
    /// exact value), the RGBA8 samples through the sRGB table otherwise (exact).
    /// A VQ slab is read through its codebook, never inflated: the same value as its
    /// decoded copy gives, to the bit.
    #[inline]
    pub fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
        if let Some(vq) = self.vq() {
            let c = self.counts();
            return with_vq_taps!(vq, |x| reconstruct(x, c, u, v, s, t, filter));
        }
        match self.linear.get() {
            Some(lin) => reconstruct(&Linear16(lin), self.counts(), u, v, s, t, filter),
            None => reconstruct(
                &Srgb8(self.samples(), decode_lut()),
                self.counts(),
                u,
                v,
                s,
                t,
                filter,
            ),
        }
    }
}

/// Most slabs one [`MixedSlabs`] sums: three captures per light for eight lights, and the
/// ambient-only capture.
pub const MAX_MIXED: usize = 25;

/// A weighted sum of slabs of equal counts, reconstructed as one: Σ coef_i ⊙ L_i in
/// colour (linear premultiplied), the first slab's alpha (the captures of a relightable
/// field share their coverage). Reconstruction is linear, so the taps are summed before
/// filtering: the filter's coordinates and weights are computed once for all slabs. One
/// slab of coefficient 1 reconstructs exactly as [`Slab::sample`] does.
#[derive(Clone, Copy)]
pub struct MixedSlabs<'a> {
    n: usize,
    slabs: [Option<&'a Slab>; MAX_MIXED],
    coef: [Vec3; MAX_MIXED],
    /// The slabs' 16-bit linear copies, when every slab has one.
    lin: Option<[&'a [[u16; 4]]; MAX_MIXED]>,
    /// The slabs' VQ storage, when every slab is quantised with the first one's block
    /// (and shifts),
    /// and their codebooks' 16-bit copies when every one has its copy.
    vq: Option<[&'a super::vq::VqSlab; MAX_MIXED]>,
    vq_lin: Option<[&'a [[u16; 4]]; MAX_MIXED]>,
    /// Read at a fixed view direction ([`Slab::sample_sheared`]) when non-zero: mip levels.
    shear: glam::Vec2,
}

impl<'a> MixedSlabs<'a> {
    /// `entries`: (slab, colour coefficient); at most [`MAX_MIXED`] (more are ignored), all
    /// with the first one's counts.
    pub fn new(entries: impl IntoIterator<Item = (&'a Slab, Vec3)>) -> Self {
        let mut m = MixedSlabs {
            n: 0,
            slabs: [None; MAX_MIXED],
            coef: [Vec3::ZERO; MAX_MIXED],
            lin: Some([&[]; MAX_MIXED]),
            vq: None,
            vq_lin: None,
            shear: glam::Vec2::ZERO,
        };
        for (s, c) in entries.into_iter().take(MAX_MIXED) {
            debug_assert!(m.n == 0 || m.slabs[0].is_some_and(|f| f.counts() == s.counts()));
            m.slabs[m.n] = Some(s);
            m.coef[m.n] = c;
            match (&mut m.lin, s.linear.get()) {
                (Some(l), Some(x)) => l[m.n] = x.as_slice(),
                _ => m.lin = None,
            }
            match (m.n, &mut m.vq, s.vq()) {
                (0, _, Some(q)) => m.vq = Some([q; MAX_MIXED]),
                (_, Some(a), Some(q))
                    if a[0].block() == q.block() && a[0].shifts() == q.shifts() =>
                {
                    a[m.n] = q
                }
                _ => m.vq = None,
            }
            m.n += 1;
        }
        if let Some(q) = &m.vq {
            if q[..m.n].iter().all(|x| x.has_linear()) {
                let mut lin: [&[[u16; 4]]; MAX_MIXED] = [&[]; MAX_MIXED];
                for (l, x) in lin.iter_mut().zip(&q[..m.n]) {
                    *l = x.linear();
                }
                m.vq_lin = Some(lin);
            }
        }
        m
    }

    pub fn counts(&self) -> Counts {
        self.slabs[0].map_or(Counts::new(1, 1, 1, 1), |s| s.counts())
    }

    /// The same sum read at a fixed view direction (`k` as in [`Slab::sample_sheared`]):
    /// how mip levels of relightable fields are read.
    pub fn sheared(mut self, k: glam::Vec2) -> Self {
        self.shear = k;
        self
    }

    /// Whether reads are sheared ([`MixedSlabs::sheared`]).
    pub fn is_sheared(&self) -> bool {
        self.shear != glam::Vec2::ZERO
    }

    /// Σ coef_i ⊙ L_i(u, v, s, t) with the first slab's alpha; transparent black when empty.
    #[inline]
    pub fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
        let Some(first) = self.slabs[0] else {
            return Vec4::ZERO;
        };
        let slabs = &self.slabs[..self.n];
        if self.is_sheared() {
            return match &self.lin {
                Some(lin) => reconstruct_sheared(
                    &MixLinear16(&lin[..self.n], &self.coef[..self.n]),
                    first.counts(),
                    (u, v, s, t),
                    self.shear,
                    filter,
                ),
                None => {
                    let mut rgb = Vec3::ZERO;
                    let mut alpha = 0.0;
                    for (k, sl) in slabs.iter().enumerate() {
                        let x = sl.map_or(Vec4::ZERO, |sl| {
                            sl.sample_sheared(u, v, s, t, self.shear, filter)
                        });
                        rgb += x.truncate() * self.coef[k];
                        if k == 0 {
                            alpha = x.w;
                        }
                    }
                    rgb.extend(alpha)
                }
            };
        }
        match (&self.lin, &self.vq, &self.vq_lin) {
            (Some(lin), _, _) => reconstruct(
                &MixLinear16(&lin[..self.n], &self.coef[..self.n]),
                first.counts(),
                u,
                v,
                s,
                t,
                filter,
            ),
            (None, Some(q), Some(lin)) => {
                let (q, lin, coef) = (&q[..self.n], &lin[..self.n], &self.coef[..self.n]);
                let c = first.counts();
                match q[0].is_aligned() {
                    true => reconstruct(&MixVq16::<true>(q, lin, coef), c, u, v, s, t, filter),
                    false => reconstruct(&MixVq16::<false>(q, lin, coef), c, u, v, s, t, filter),
                }
            }
            _ => {
                // The 8-bit samples through the sRGB table (exact), mixed per tap, with
                // the loop over slabs unrolled for up to seven slabs (one light: three; two
                // lights and the ambient: seven).
                // Measured on the relit teapot at 500²: look-up pass 42–52 ms against
                // 56–58 ms summing per slab after reconstruction.
                // VQ slabs of one block shape are read through their codebooks, others
                // as samples (a VQ slab among plain ones is inflated).
                let c = first.counts();
                let vqs = &self.vq;
                let mut raw: [&[[u8; 4]]; MAX_MIXED] = [&[]; MAX_MIXED];
                if vqs.is_none() {
                    for (r, sl) in raw.iter_mut().zip(slabs) {
                        *r = sl.map_or(&[][..], |sl| sl.samples());
                    }
                }
                // The VQ mix of `$n` slabs, aligned (`$a`) or plain.
                macro_rules! mixed_vq {
                    ($q:expr, $n:literal, $a:literal) => {
                        reconstruct(
                            &MixVq8::<$n, $a>(
                                std::array::from_fn(|k| $q[k]),
                                std::array::from_fn(|k| self.coef[k]),
                                decode_lut(),
                            ),
                            c,
                            u,
                            v,
                            s,
                            t,
                            filter,
                        )
                    };
                }
                macro_rules! mixed {
                    ($n:literal) => {
                        match vqs {
                            Some(q) if q[0].is_aligned() => mixed_vq!(q, $n, true),
                            Some(q) => mixed_vq!(q, $n, false),
                            None => reconstruct(
                                &MixSrgb8::<$n>(
                                    std::array::from_fn(|k| raw[k]),
                                    std::array::from_fn(|k| self.coef[k]),
                                    decode_lut(),
                                ),
                                c,
                                u,
                                v,
                                s,
                                t,
                                filter,
                            ),
                        }
                    };
                }
                match self.n {
                    1 => mixed!(1),
                    2 => mixed!(2),
                    3 => mixed!(3),
                    4 => mixed!(4),
                    5 => mixed!(5),
                    6 => mixed!(6),
                    7 => mixed!(7),
                    _ => {
                        let mut rgb = Vec3::ZERO;
                        let mut alpha = 0.0;
                        for (k, sl) in slabs.iter().enumerate() {
                            let x = sl.map_or(Vec4::ZERO, |sl| sl.sample(u, v, s, t, filter));
                            rgb += x.truncate() * self.coef[k];
                            if k == 0 {
                                alpha = x.w;
                            }
                        }
                        rgb.extend(alpha)
                    }
                }
            }
        }
    }
}

struct MixSrgb8<'a, const N: usize>([&'a [[u8; 4]]; N], [Vec3; N], &'a [f32; 256]);

/// Σ coef_k ⊙ sample_k through the sRGB table, the first sample's alpha: the tap of the
/// mixed 8-bit readers, `px(k)` giving slab k's RGBA8 sample.
#[inline(always)]
fn mix8<const N: usize>(px: impl Fn(usize) -> [u8; 4], coef: &[Vec3; N], lut: &[f32; 256]) -> Vec4 {
    let alpha = px(0)[3] as f32 * (1.0 / 255.0);
    let mut rgb = Vec3::ZERO;
    for (k, c) in coef.iter().enumerate() {
        let p = px(k);
        let a = p[3] as f32 * (1.0 / 255.0);
        rgb += Vec3::new(
            lut[p[0] as usize] * a,
            lut[p[1] as usize] * a,
            lut[p[2] as usize] * a,
        ) * *c;
    }
    rgb.extend(alpha)
}

impl<const N: usize> Taps for MixSrgb8<'_, N> {
    const SCALE: f32 = 1.0;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        mix8(|k| self.0[k][idx], &self.1, self.2)
    }
}

/// [`MixSrgb8`] over VQ slabs of one block shape, each tap read through every slab's
/// indices and codebook (nothing inflated): the same samples, so the same sums.
struct MixVq8<'a, const N: usize, const A: bool>(
    [&'a super::vq::VqSlab; N],
    [Vec3; N],
    &'a [f32; 256],
);

impl<const N: usize, const A: bool> Taps for MixVq8<'_, N, A> {
    const SCALE: f32 = 1.0;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        mix8(|k| self.0[k].get(idx), &self.1, self.2)
    }
    #[inline(always)]
    fn cam(&self, _: &Counts, s: u32, t: u32) -> usize {
        // Slabs of equal counts and block share their block addressing.
        self.0[0].camera(s, t)
    }
    #[inline(always)]
    fn at(&self, _: &Counts, cam: usize, u: u32, v: u32) -> Vec4 {
        // One place for every slab (equal counts, block and shifts), each slab's own
        // codeword.
        let at = self.0[0].place::<A>(cam, u, v);
        mix8(
            |k| self.0[k].codebook()[self.0[k].entry_in(at)],
            &self.1,
            self.2,
        )
    }
}

struct MixLinear16<'a, 'b>(&'b [&'a [[u16; 4]]], &'b [Vec3]);

impl Taps for MixLinear16<'_, '_> {
    const SCALE: f32 = 1.0 / 65535.0;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        mix16(self.1, |k| self.0[k][idx])
    }
}

/// Σ coef_k · sample_k of 16-bit taps, the first sample's alpha: the tap of the mixed
/// 16-bit readers, `px(k)` giving slab k's sample.
#[inline(always)]
fn mix16(coef: &[Vec3], px: impl Fn(usize) -> [u16; 4]) -> Vec4 {
    let a = px(0)[3] as f32;
    let mut rgb = Vec3::ZERO;
    for (k, c) in coef.iter().enumerate() {
        let p = px(k);
        rgb += Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) * *c;
    }
    rgb.extend(a)
}

/// [`MixLinear16`] over VQ slabs of one block shape, through their codebooks' 16-bit
/// copies.
struct MixVq16<'a, 'b, const A: bool>(
    &'b [&'a super::vq::VqSlab],
    &'b [&'a [[u16; 4]]],
    &'b [Vec3],
);

impl<const A: bool> Taps for MixVq16<'_, '_, A> {
    const SCALE: f32 = 1.0 / 65535.0;
    #[inline(always)]
    fn tap(&self, idx: usize) -> Vec4 {
        mix16(self.2, |k| self.1[k][self.0[k].entry(idx)])
    }
    #[inline(always)]
    fn cam(&self, _: &Counts, s: u32, t: u32) -> usize {
        self.0[0].camera(s, t)
    }
    #[inline(always)]
    fn at(&self, _: &Counts, cam: usize, u: u32, v: u32) -> Vec4 {
        // One place for every slab (equal counts, block and shifts), each slab's own
        // codeword.
        let at = self.0[0].place::<A>(cam, u, v);
        mix16(self.2, |k| self.1[k][self.0[k].entry_in(at)])
    }
}

/// Reconstruction at a fixed view direction: each UV tap u_i reads the ST plane where the
/// ray's direction, moved to u_i, crosses it — (s + (u_i − u)·k.x, t + (v_j − v)·k.y) —
/// instead of at (s, t) itself. `k` is the ST shift (normalised) per unit of UV
/// (normalised) that keeps a direction ([`super::pyramid::direction_shear`]). With k = 0
/// this is the plain kernel. The mip levels of [`super::pyramid`] are read this way: a
/// coarse UV texel spans a wide fan of directions from one camera, so the plain kernel
/// would mix views far from the ray's own.
#[inline(always)]
fn reconstruct_sheared<T: Taps>(
    x: &T,
    c: Counts,
    (u, v, s, t): (f32, f32, f32, f32),
    k: glam::Vec2,
    filter: Filter,
) -> Vec4 {
    let cs = &c;
    if filter == Filter::Quadrilinear {
        // The common case, unrolled: two ST columns (one per UV column) and two ST rows.
        let (u0, u1, fu) = linear(u, c.nu);
        let (v0, v1, fv) = linear(v, c.nv);
        let pos = super::slab::sample_position;
        let su = [u0, u1].map(|iu| linear(s + (pos(iu, c.nu) - u) * k.x, c.ns));
        let tv = [v0, v1].map(|iv| linear(t + (pos(iv, c.nv) - v) * k.y, c.nt));
        let mut acc = Vec4::ZERO;
        for (r, (iv, wv)) in [(v0, 1.0 - fv), (v1, fv)].into_iter().enumerate() {
            for (q, (iu, wu)) in [(u0, 1.0 - fu), (u1, fu)].into_iter().enumerate() {
                acc += bilinear_st(x, cs, (iu, iv), su[q], tv[r]) * (wu * wv);
            }
        }
        return acc * T::SCALE;
    }
    let (uv_lin, st_lin) = match filter {
        Filter::Nearest => (false, false),
        Filter::Uv => (true, false),
        Filter::St => (false, true),
        Filter::Quadrilinear => (true, true),
    };
    let axis = |x: f32, n: u32, lin: bool| -> [(u32, f32); 2] {
        if lin {
            let (i0, i1, f) = linear(x, n);
            [(i0, 1.0 - f), (i1, f)]
        } else {
            [(nearest(x, n), 1.0), (0, 0.0)]
        }
    };
    let mut acc = Vec4::ZERO;
    for (iv, wv) in axis(v, c.nv, uv_lin) {
        if wv == 0.0 {
            continue;
        }
        let tt = t + (super::slab::sample_position(iv, c.nv) - v) * k.y;
        for (iu, wu) in axis(u, c.nu, uv_lin) {
            if wu == 0.0 {
                continue;
            }
            let ss = s + (super::slab::sample_position(iu, c.nu) - u) * k.x;
            let mut val = Vec4::ZERO;
            for (it, wt) in axis(tt, c.nt, st_lin) {
                if wt == 0.0 {
                    continue;
                }
                for (is, ws) in axis(ss, c.ns, st_lin) {
                    if ws != 0.0 {
                        val += x.at(cs, x.cam(cs, is, it), iu, iv) * (ws * wt);
                    }
                }
            }
            acc += val * (wu * wv);
        }
    }
    acc * T::SCALE
}

impl Slab {
    /// L(u, v, s, t) reconstructed at a fixed view direction (see `reconstruct_sheared`):
    /// every UV tap reads the ST point its own copy of the ray crosses; `k` from
    /// [`super::pyramid::direction_shear`]. How mip levels are read.
    #[inline]
    pub fn sample_sheared(
        &self,
        u: f32,
        v: f32,
        s: f32,
        t: f32,
        k: glam::Vec2,
        filter: Filter,
    ) -> Vec4 {
        let c = self.counts();
        if let Some(vq) = self.vq() {
            let at = (u, v, s, t);
            return with_vq_taps!(vq, |x| reconstruct_sheared(x, c, at, k, filter));
        }
        match self.linear.get() {
            Some(lin) => reconstruct_sheared(&Linear16(lin), c, (u, v, s, t), k, filter),
            None => reconstruct_sheared(
                &Srgb8(self.samples(), decode_lut()),
                c,
                (u, v, s, t),
                k,
                filter,
            ),
        }
    }

    /// A hint: asks the CPU to bring the taps of L(u, v, s, t)'s quadrilinear
    /// reconstruction into its cache, so that a look-up issued a little later finds them
    /// there (pass 3 asks a few pixels ahead). Changes no result; does nothing for a slab
    /// without its 16-bit copy ([`Slab::prepare`]) or a VQ slab.
    #[inline]
    pub fn prefetch(&self, u: f32, v: f32, s: f32, t: f32) {
        let (Some(lin), None) = (self.linear.get(), self.vq()) else {
            return;
        };
        for i in tap_rows(self.counts(), u, v, s, t) {
            prefetch_line(lin, i);
        }
    }

    /// Sample `idx` (of [`Slab::samples`]) as linear premultiplied RGBA: from the 16-bit
    /// copy when built, else decoded.
    #[inline]
    pub(crate) fn linear_sample(&self, idx: usize) -> Vec4 {
        if let Some(vq) = self.vq() {
            // The 8-bit reader's taps are already in 0..=1 (SCALE 1).
            return with_vq_taps!(vq, |x| x.tap(idx) * scale_of(x));
        }
        match self.linear.get() {
            Some(lin) => Linear16(lin).tap(idx) * Linear16::SCALE,
            None => Srgb8(self.samples(), decode_lut()).tap(idx),
        }
    }
}

/// Where the quadrilinear kernel's taps of L(u, v, s, t) lie in a plain slab's samples:
/// the first (u) tap of each of its eight UV rows (two per camera, four cameras); the
/// other tap of a row is the next sample.
#[inline]
fn tap_rows(c: Counts, u: f32, v: f32, s: f32, t: f32) -> [usize; 8] {
    let (u0, _, _) = linear(u, c.nu);
    let (v0, v1, _) = linear(v, c.nv);
    let (s0, s1, _) = linear(s, c.ns);
    let (t0, t1, _) = linear(t, c.nt);
    let row =
        |s: u32, t: u32, v: u32| camera_start(&c, s, t) + v as usize * c.nu as usize + u0 as usize;
    [
        row(s0, t0, v0),
        row(s0, t0, v1),
        row(s1, t0, v0),
        row(s1, t0, v1),
        row(s0, t1, v0),
        row(s0, t1, v1),
        row(s1, t1, v0),
        row(s1, t1, v1),
    ]
}

/// Where camera (s, t)'s UV image starts in a plain slab's samples (`[t][s][v][u]`).
#[inline(always)]
fn camera_start(c: &Counts, s: u32, t: u32) -> usize {
    (t as usize * c.ns as usize + s as usize) * c.uv_len()
}

/// A prefetch hint for `xs[i]`'s cache line (nothing where the target has none).
#[inline(always)]
fn prefetch_line<T>(xs: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: a prefetch never faults and reads nothing the program sees, whatever
        // the address; `wrapping_add` keeps the pointer arithmetic defined.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                xs.as_ptr().wrapping_add(i).cast::<i8>(),
            );
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (xs, i);
}

#[cfg(test)]
mod tests {
    #[test]
    fn filter_names_parse_back() {
        use super::Filter;
        for f in [
            Filter::Nearest,
            Filter::Uv,
            Filter::St,
            Filter::Quadrilinear,
        ] {
            assert_eq!(f.name().parse::<Filter>().unwrap(), f);
        }
    }

    use super::*;
    use crate::color::rgba8_to_linear_premul;
    use crate::lightfield::slab::{sample_position, Counts, Plane, SlabGeometry};
    use glam::Vec3;

    fn geometry() -> SlabGeometry {
        SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            st: Plane::new(Vec3::Z, Vec3::X, Vec3::Y),
        }
    }

    fn ramp_slab() -> Slab {
        let c = Counts::new(4, 3, 2, 5);
        let mut samples = Vec::new();
        for t in 0..c.nt {
            for s in 0..c.ns {
                for v in 0..c.nv {
                    for u in 0..c.nu {
                        samples.push([
                            (u * 60) as u8,
                            (v * 100) as u8,
                            (s * 200) as u8,
                            255 - (t * 40) as u8,
                        ]);
                    }
                }
            }
        }
        Slab::from_samples(geometry(), c, samples).unwrap()
    }

    #[test]
    fn every_filter_is_exact_at_sample_positions() {
        let slab = ramp_slab();
        let c = slab.counts();
        for f in [
            Filter::Nearest,
            Filter::Uv,
            Filter::St,
            Filter::Quadrilinear,
        ] {
            for t in 0..c.nt {
                for s in 0..c.ns {
                    for v in 0..c.nv {
                        for u in 0..c.nu {
                            let got = slab.sample(
                                sample_position(u, c.nu),
                                sample_position(v, c.nv),
                                sample_position(s, c.ns),
                                sample_position(t, c.nt),
                                f,
                            );
                            let want = rgba8_to_linear_premul(slab.get(u, v, s, t));
                            assert_eq!(got, want, "{f:?} at {u},{v},{s},{t}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn quadrilinear_midpoint_is_mean_of_16_neighbours() {
        let slab = ramp_slab();
        let c = slab.counts();
        let mid = |i: u32, n: u32| (sample_position(i, n) + sample_position(i + 1, n)) / 2.0;
        let got = slab.sample(
            mid(1, c.nu),
            mid(0, c.nv),
            mid(0, c.ns),
            mid(2, c.nt),
            Filter::Quadrilinear,
        );
        let mut want = Vec4::ZERO;
        for t in 2..4 {
            for s in 0..2 {
                for v in 0..2 {
                    for u in 1..3 {
                        want += rgba8_to_linear_premul(slab.get(u, v, s, t)) / 16.0;
                    }
                }
            }
        }
        assert!((got - want).abs().max_element() < 1e-5, "{got} vs {want}");
    }

    #[test]
    fn outside_coordinates_clamp_and_nan_reads_a_border_sample() {
        let slab = ramp_slab();
        let c = slab.counts();
        let inside = slab.sample(0.0, 0.0, 0.0, 0.0, Filter::Quadrilinear);
        assert_eq!(inside, rgba8_to_linear_premul(slab.get(0, 0, 0, 0)));
        let out = slab.sample(-3.0, 9.0, 2.0, -1.0, Filter::Quadrilinear);
        assert_eq!(
            out,
            rgba8_to_linear_premul(slab.get(0, c.nv - 1, c.ns - 1, 0))
        );
        let nan = slab.sample(f32::NAN, f32::NAN, f32::NAN, f32::NAN, Filter::Nearest);
        assert!(nan.is_finite());
    }

    #[test]
    fn prepared_linear_copy_agrees_with_the_srgb_path() {
        let exact = ramp_slab();
        let fast = ramp_slab();
        fast.prepare();
        assert!(fast.linear.get().is_some() && exact.linear.get().is_none());
        for i in 0..200 {
            let x = |k: u32| ((i * 37 + k * 11) % 101) as f32 / 100.0;
            for f in [
                Filter::Nearest,
                Filter::Uv,
                Filter::St,
                Filter::Quadrilinear,
            ] {
                let (a, b) = (
                    exact.sample(x(1), x(2), x(3), x(4), f),
                    fast.sample(x(1), x(2), x(3), x(4), f),
                );
                assert!(
                    (a - b).abs().max_element() < 1.0 / 65535.0,
                    "{f:?}: {a} vs {b}"
                );
            }
        }
    }

    /// A reader that records which samples the kernel reads.
    struct Recorder(std::cell::RefCell<Vec<usize>>);

    impl Taps for Recorder {
        const SCALE: f32 = 1.0;
        fn tap(&self, idx: usize) -> Vec4 {
            self.0.borrow_mut().push(idx);
            Vec4::ZERO
        }
    }

    #[test]
    fn prefetched_rows_are_the_rows_the_quadrilinear_kernel_reads() {
        // Counts unequal on every axis, so that a swapped axis would show.
        let c = Counts::new(7, 5, 4, 3);
        let coords = |i: u32| -> [f32; 4] {
            let x = |k: u32| ((i * 37 + k * 11) % 113) as f32 / 100.0 - 0.05;
            [x(1), x(2), x(3), x(4)]
        };
        let mut points: Vec<[f32; 4]> = (0..300).map(coords).collect();
        // The edges, past them and NaN (all clamp to a border sample).
        points.extend([[0.0; 4], [1.0; 4], [-3.0, 2.0, 9.0, -1.0], [f32::NAN; 4]]);
        for [u, v, s, t] in points {
            let rec = Recorder(Default::default());
            reconstruct(&rec, c, u, v, s, t, Filter::Quadrilinear);
            let mut read = rec.0.into_inner();
            read.sort_unstable();
            read.dedup();
            let rows = tap_rows(c, u, v, s, t);
            // Every sample read is a row's first tap or the one after it, and every row
            // is read.
            for i in &read {
                assert!(
                    rows.iter().any(|&r| *i == r || *i == r + 1),
                    "({u}, {v}, {s}, {t}): sample {i} is in none of the rows {rows:?}"
                );
            }
            for r in rows {
                assert!(read.contains(&r), "({u}, {v}, {s}, {t}): row {r} not read");
            }
            assert!(read.iter().all(|&i| i < c.len()));
        }
    }

    #[test]
    fn a_mix_of_slabs_is_the_weighted_sum_of_their_samples() {
        let a = ramp_slab();
        let mut b = ramp_slab();
        for (i, p) in b.samples_mut().iter_mut().enumerate() {
            *p = [(i * 7 % 256) as u8, (i * 3 % 256) as u8, 40, p[3]];
        }
        for prepared in [false, true] {
            if prepared {
                a.prepare();
                b.prepare();
            }
            let (ca, cb) = (Vec3::new(0.5, 1.0, 2.0), Vec3::new(-0.25, 0.3, 1.0));
            let mix = MixedSlabs::new([(&a, ca), (&b, cb)]);
            let one = MixedSlabs::new([(&b, Vec3::ONE)]);
            for f in [
                Filter::Nearest,
                Filter::Uv,
                Filter::St,
                Filter::Quadrilinear,
            ] {
                for (u, v, s, t) in [(0.3, 0.7, 0.2, 0.9), (0.51, 0.02, 0.66, 0.4)] {
                    let (x, y) = (a.sample(u, v, s, t, f), b.sample(u, v, s, t, f));
                    let want = (x.truncate() * ca + y.truncate() * cb).extend(x.w);
                    let got = mix.sample(u, v, s, t, f);
                    assert!(
                        (got - want).abs().max_element() < 1e-5,
                        "{f:?}: {got} vs {want}"
                    );
                    // One slab of coefficient 1 reconstructs bit for bit.
                    assert_eq!(one.sample(u, v, s, t, f), y);
                }
            }
        }
    }

    #[test]
    fn filter_names_parse() {
        assert_eq!("uv".parse::<Filter>().unwrap(), Filter::Uv);
        assert!("bicubic"
            .parse::<Filter>()
            .unwrap_err()
            .to_string()
            .contains("bicubic"));
    }
}
