//! Reconstruction of L(u, v, s, t) from the slab's samples (thesis 2.2.1: "bilinear over
//! ST or UV, or quadrilinear over both"). Interpolation runs on linear, premultiplied
//! values; coordinates outside [0, 1] clamp to the border samples.

use glam::Vec4;

use super::slab::Slab;
use crate::color::rgba8_to_linear_premul;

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

/// Two neighbouring sample indices and the weight of the second.
#[inline]
fn linear(x: f32, n: u32) -> (u32, u32, f32) {
    let p = (x * n as f32 - 0.5).max(0.0).min((n - 1) as f32);
    let i0 = p as u32;
    let i1 = (i0 + 1).min(n - 1);
    (i0, i1, p - i0 as f32)
}

impl Slab {
    #[inline]
    fn tap(&self, idx: usize) -> Vec4 {
        rgba8_to_linear_premul(self.samples()[idx])
    }

    /// Bilinear over UV within the UV image starting at `base`.
    #[inline]
    fn bilinear_uv(&self, base: usize, u: (u32, u32, f32), v: (u32, u32, f32)) -> Vec4 {
        let nu = self.counts().nu as usize;
        let r0 = base + v.0 as usize * nu;
        let r1 = base + v.1 as usize * nu;
        let a = self.tap(r0 + u.0 as usize);
        let b = self.tap(r0 + u.1 as usize);
        let c = self.tap(r1 + u.0 as usize);
        let d = self.tap(r1 + u.1 as usize);
        let top = a + (b - a) * u.2;
        let bot = c + (d - c) * u.2;
        top + (bot - top) * v.2
    }

    /// L(u, v, s, t) as linear premultiplied RGBA, with the given kernel.
    #[inline]
    pub fn sample(&self, u: f32, v: f32, s: f32, t: f32, filter: Filter) -> Vec4 {
        let c = self.counts();
        let uv_len = c.uv_len();
        let st_base = |si: u32, ti: u32| (ti as usize * c.ns as usize + si as usize) * uv_len;
        match filter {
            Filter::Nearest => {
                let idx = st_base(nearest(s, c.ns), nearest(t, c.nt))
                    + nearest(v, c.nv) as usize * c.nu as usize
                    + nearest(u, c.nu) as usize;
                self.tap(idx)
            }
            Filter::Uv => {
                let base = st_base(nearest(s, c.ns), nearest(t, c.nt));
                self.bilinear_uv(base, linear(u, c.nu), linear(v, c.nv))
            }
            Filter::St => {
                let (s0, s1, fs) = linear(s, c.ns);
                let (t0, t1, ft) = linear(t, c.nt);
                let off = nearest(v, c.nv) as usize * c.nu as usize + nearest(u, c.nu) as usize;
                let a = self.tap(st_base(s0, t0) + off);
                let b = self.tap(st_base(s1, t0) + off);
                let cc = self.tap(st_base(s0, t1) + off);
                let d = self.tap(st_base(s1, t1) + off);
                let top = a + (b - a) * fs;
                let bot = cc + (d - cc) * fs;
                top + (bot - top) * ft
            }
            Filter::Quadrilinear => {
                let lu = linear(u, c.nu);
                let lv = linear(v, c.nv);
                let (s0, s1, fs) = linear(s, c.ns);
                let (t0, t1, ft) = linear(t, c.nt);
                let a = self.bilinear_uv(st_base(s0, t0), lu, lv);
                let b = self.bilinear_uv(st_base(s1, t0), lu, lv);
                let cc = self.bilinear_uv(st_base(s0, t1), lu, lv);
                let d = self.bilinear_uv(st_base(s1, t1), lu, lv);
                let top = a + (b - a) * fs;
                let bot = cc + (d - cc) * fs;
                top + (bot - top) * ft
            }
        }
    }
}

#[cfg(test)]
mod tests {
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
    fn filter_names_parse() {
        assert_eq!("uv".parse::<Filter>().unwrap(), Filter::Uv);
        assert!("bicubic"
            .parse::<Filter>()
            .unwrap_err()
            .to_string()
            .contains("bicubic"));
    }
}
