//! Parallax alignment of a slab's ST cameras, for aligned vector quantisation
//! ([`super::vq`], codec `avq`).
//!
//! Neighbouring ST cameras see the patch from nearly the same direction: their UV images
//! differ mostly by parallax, a translation that grows with the fur's height (thesis 2.2.1:
//! "how can we exploit coherence in 4D?"). A 4D block of Levoy & Hanrahan's VQ spans
//! `ks × kt` cameras, so its samples along s and t are a moving image and codewords
//! spend their bits on that motion. Aligned VQ first shifts each camera's UV image
//! cyclically by the integer offset that best matches the first camera of its block,
//! then quantises the shifted slab; a reader adds the camera's shift to (u, v) before
//! finding the block — one addition per tap, random access kept.
//!
//! The shift maximises the circular cross-correlation of the two images' channel sums
//! (equivalently, minimises their squared difference, as a cyclic shift keeps an image's
//! energy), found by FFT. Cyclic shifts are exact for the periodic patches lumitex
//! authors under parallel views (a hemisphere of directions), and a permutation of the
//! samples otherwise, so they never lose anything: only the codebook's fit changes.
//!
//! The FFTs are scalar (`FftPlannerScalar`, no CPU-dependent SIMD paths) in f64, one
//! block of cameras per task: the shifts, and so the files, do not depend on the thread
//! count or the machine.

use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlannerScalar};
use std::sync::Arc;

use super::slab::Counts;

/// Largest UV side aligned VQ addresses (shifts are kept in 12 bits of a tap address).
pub const MAX_ALIGNED_SIDE: u32 = 4096;

/// Per ST camera (`[t][s]` order), the cyclic UV shift `[du, dv]` (each in `0..nu`,
/// `0..nv`) under which its image best matches the first camera of its block of
/// `ks × kt` cameras: sample (u, v) of camera (s, t) moves to
/// `((u + du) mod nu, (v + dv) mod nv)`. The first camera of every block has shift
/// zero; so does every camera when `ks = kt = 1`.
///
/// ```
/// use lumitex::lightfield::{align::camera_shifts, Counts};
/// // Two cameras: the second sees the first's image moved 3 samples along u.
/// let c = Counts::new(16, 8, 2, 1);
/// let img = |u: u32, v: u32| ((u * 7 + v * 13) % 17 * 15) as u8;
/// let mut samples = Vec::new();
/// for s in 0..2 {
///     for v in 0..8 {
///         for u in 0..16 {
///             let x = img((u + 16 + 3 * s) % 16, v);
///             samples.push([x, x, x, 255]);
///         }
///     }
/// }
/// let shifts = camera_shifts(c, &samples, 2, 1);
/// assert_eq!(shifts, vec![[0, 0], [3, 0]]);
/// ```
pub fn camera_shifts(c: Counts, samples: &[[u8; 4]], ks: u32, kt: u32) -> Vec<[u16; 2]> {
    let mut shifts = vec![[0u16; 2]; c.st_len()];
    if ks * kt <= 1 || c.is_empty() || samples.len() != c.len() {
        return shifts;
    }
    let fft = Fft2::new(c.nu as usize, c.nv as usize);
    let (nbs, nbt) = (c.ns.div_ceil(ks), c.nt.div_ceil(kt));
    let found: Vec<Vec<(usize, [u16; 2])>> = (0..nbs * nbt)
        .into_par_iter()
        .map(|b| {
            let (s0, t0) = ((b % nbs) * ks, (b / nbs) * kt);
            let image = |s: u32, t: u32| {
                let k = (t * c.ns + s) as usize;
                &samples[k * c.uv_len()..(k + 1) * c.uv_len()]
            };
            let reference = fft.forward(image(s0, t0));
            let mut out = Vec::new();
            for t in t0..(t0 + kt).min(c.nt) {
                for s in s0..(s0 + ks).min(c.ns) {
                    if (s, t) != (s0, t0) {
                        let shift = fft.best_shift(&reference, image(s, t));
                        out.push(((t * c.ns + s) as usize, shift));
                    }
                }
            }
            out
        })
        .collect();
    for (k, shift) in found.into_iter().flatten() {
        shifts[k] = shift;
    }
    shifts
}

/// A 2D FFT over `nv` rows of `nu` (rows, then columns in a transposed buffer).
struct Fft2 {
    nu: usize,
    nv: usize,
    rows: Arc<dyn Fft<f64>>,
    cols: Arc<dyn Fft<f64>>,
    rows_inv: Arc<dyn Fft<f64>>,
    cols_inv: Arc<dyn Fft<f64>>,
}

impl Fft2 {
    fn new(nu: usize, nv: usize) -> Self {
        let mut p = FftPlannerScalar::new();
        Fft2 {
            nu,
            nv,
            rows: p.plan_fft_forward(nu),
            cols: p.plan_fft_forward(nv),
            rows_inv: p.plan_fft_inverse(nu),
            cols_inv: p.plan_fft_inverse(nv),
        }
    }

    /// The spectrum of an image's channel sums less their mean, column-major (`[u][v]`).
    fn forward(&self, img: &[[u8; 4]]) -> Vec<Complex<f64>> {
        let sum = |p: &[u8; 4]| p.iter().map(|&x| f64::from(x)).sum::<f64>();
        let mean = img.iter().map(sum).sum::<f64>() / img.len() as f64;
        let mut a: Vec<Complex<f64>> = img
            .iter()
            .map(|p| Complex::new(sum(p) - mean, 0.0))
            .collect();
        self.rows.process(&mut a);
        let mut b = transpose(&a, self.nu, self.nv);
        self.cols.process(&mut b);
        b
    }

    /// The shift `[du, dv]` maximising the circular cross-correlation of `img` moved by it
    /// with the reference (ties: the lowest v, then u).
    fn best_shift(&self, reference: &[Complex<f64>], img: &[[u8; 4]]) -> [u16; 2] {
        let f = self.forward(img);
        // Correlation theorem: corr[k] = Σ_n ref[n]·img[n − k] = IFFT(REF · conj(IMG)).
        let mut x: Vec<Complex<f64>> = reference
            .iter()
            .zip(&f)
            .map(|(r, i)| r * i.conj())
            .collect();
        self.cols_inv.process(&mut x);
        let mut y = transpose(&x, self.nv, self.nu);
        self.rows_inv.process(&mut y);
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (k, z) in y.iter().enumerate() {
            if z.re > best.0 {
                best = (z.re, k);
            }
        }
        [(best.1 % self.nu) as u16, (best.1 / self.nu) as u16]
    }
}

/// `a` as `rows × cols` (row-major) transposed into `cols × rows`.
fn transpose(a: &[Complex<f64>], cols: usize, rows: usize) -> Vec<Complex<f64>> {
    let mut out = vec![Complex::new(0.0, 0.0); a.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = a[r * cols + c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A slab whose cameras are cyclic shifts of one noise image by `shift(s, t)`.
    fn shifted(c: Counts, shift: impl Fn(u32, u32) -> (u32, u32)) -> Vec<[u8; 4]> {
        let mut rng = crate::rng::Rng::keyed(7, 0, 0);
        let base: Vec<[u8; 4]> = (0..c.uv_len())
            .map(|_| {
                let x = (rng.next_f32() * 255.0) as u8;
                [x, 255 - x, x / 3, 200]
            })
            .collect();
        let mut out = Vec::with_capacity(c.len());
        for t in 0..c.nt {
            for s in 0..c.ns {
                let (du, dv) = shift(s, t);
                for v in 0..c.nv {
                    for u in 0..c.nu {
                        // Camera (s, t) at (u, v) sees the base at (u − du, v − dv).
                        let bu = (u + c.nu - du % c.nu) % c.nu;
                        let bv = (v + c.nv - dv % c.nv) % c.nv;
                        out.push(base[(bv * c.nu + bu) as usize]);
                    }
                }
            }
        }
        out
    }

    #[test]
    fn known_parallax_is_recovered_relative_to_each_blocks_first_camera() {
        // Odd sizes (not powers of two), a ragged last block along s.
        let c = Counts::new(24, 18, 5, 4);
        let motion = |s: u32, t: u32| (3 * s + 1, 2 * t + 5 * (s % 2));
        let samples = shifted(c, motion);
        let shifts = camera_shifts(c, &samples, 2, 2);
        for t in 0..c.nt {
            for s in 0..c.ns {
                let (s0, t0) = (s / 2 * 2, t / 2 * 2);
                let (a, b) = (motion(s, t), motion(s0, t0));
                // Moving camera (s, t) by the shift lands it on the block's first camera.
                let want = [
                    ((b.0 + c.nu - a.0 % c.nu) % c.nu) as u16,
                    ((b.1 + c.nv - a.1 % c.nv) % c.nv) as u16,
                ];
                assert_eq!(shifts[(t * c.ns + s) as usize], want, "camera ({s}, {t})");
            }
        }
        // Cameras alone in their block are never moved.
        assert!(camera_shifts(c, &samples, 1, 1)
            .iter()
            .all(|&x| x == [0, 0]));
    }

    #[test]
    fn shifts_do_not_depend_on_the_thread_count() {
        let c = Counts::new(32, 16, 4, 4);
        let samples = shifted(c, |s, t| (s * s, t));
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| camera_shifts(c, &samples, 2, 2));
        assert_eq!(one, camera_shifts(c, &samples, 2, 2));
    }
}
