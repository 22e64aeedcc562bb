//! Image comparison (`lumitex compare`): PSNR and SSIM of a test image against a
//! reference, for the whole image and per region of the reference's object coverage.
//!
//! - **PSNR** over the 8-bit sRGB values of R, G and B: 10·log₁₀(255² / MSE); identical
//!   images give +∞.
//! - **SSIM** as Wang et al. (2004) define it: an 11×11 Gaussian window (σ = 1.5),
//!   K₁ = 0.01, K₂ = 0.03, L = 255, on the sRGB values of each channel separately,
//!   averaged over R, G and B; the SSIM map is defined where the window lies inside the
//!   image (the published implementation's "valid" positions), and an image's or
//!   region's SSIM is the mean of the map over its pixels there.
//! - **Regions**, from the reference's coverage mask (the reference renderer's
//!   `frame_NNNN.mask.png`, 255 = the pixel is wholly covered by the object): `object` =
//!   coverage ≥ ½; the *outline* is where `object` changes between 4-neighbours;
//!   `silhouette` = pixels within [`BAND`] px of the outline (inside or outside),
//!   `interior` = object pixels farther than that, `background` = the rest. Interior,
//!   silhouette and background partition the image.

use std::path::Path;

use crate::error::{Error, Result};

/// Half-width of the silhouette band, in pixels.
pub const BAND: i32 = 6;

/// An 8-bit RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct Rgb8 {
    pub width: u32,
    pub height: u32,
    /// Row-major RGB bytes.
    pub data: Vec<u8>,
}

impl Rgb8 {
    /// A frame's 8-bit sRGB colour (alpha dropped).
    pub fn from_frame(f: &crate::frame::Frame) -> Rgb8 {
        Rgb8 {
            width: f.width(),
            height: f.height(),
            data: f
                .to_rgba8()
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect(),
        }
    }

    /// RGBA bytes (opaque), for the PNG writers.
    pub fn to_rgba8(&self) -> Vec<u8> {
        self.data
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect()
    }

    /// Images of one height placed left to right.
    pub fn side_by_side(images: &[&Rgb8]) -> Result<Rgb8> {
        let height = images.first().map_or(0, |i| i.height);
        if images.iter().any(|i| i.height != height) {
            return Err(Error::param("size", "side by side images differ in height"));
        }
        let width = images.iter().map(|i| i.width).sum();
        let mut data = Vec::with_capacity((width * height * 3) as usize);
        for y in 0..height as usize {
            for i in images {
                let row = i.width as usize * 3;
                data.extend_from_slice(&i.data[y * row..(y + 1) * row]);
            }
        }
        Ok(Rgb8 {
            width,
            height,
            data,
        })
    }

    /// Reads an image file (PNG or anything the `image` crate decodes; alpha is dropped).
    pub fn open(path: &Path) -> Result<Rgb8> {
        let img = image::open(path)
            .map_err(|e| Error::format(path, "image", format!("cannot read it: {e}")))?
            .to_rgb8();
        let (width, height) = img.dimensions();
        Ok(Rgb8 {
            width,
            height,
            data: img.into_raw(),
        })
    }
}

/// PSNR (dB) and SSIM of one region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    pub psnr: f64,
    pub ssim: f64,
    /// Pixels in the region.
    pub pixels: u64,
}

/// A whole comparison: the image and, with a mask, each region.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    pub whole: Metrics,
    pub object: Option<Metrics>,
    pub interior: Option<Metrics>,
    pub silhouette: Option<Metrics>,
    pub background: Option<Metrics>,
}

/// The region of each pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    Interior,
    Silhouette,
    Background,
}

/// Regions from a coverage mask (values in [0, 1], row-major).
pub fn regions(mask: &[f32], width: u32, height: u32) -> Vec<Region> {
    let (w, h) = (width as i32, height as i32);
    let obj = |x: i32, y: i32| mask[(y * w + x) as usize] >= 0.5;
    // Outline pixels: those with a 4-neighbour on the other side.
    let mut outline = vec![false; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let o = obj(x, y);
            outline[(y * w + x) as usize] =
                [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|&(dx, dy)| {
                    let (nx, ny) = (x + dx, y + dy);
                    nx >= 0 && ny >= 0 && nx < w && ny < h && obj(nx, ny) != o
                });
        }
    }
    let offsets: Vec<(i32, i32)> = (-BAND..=BAND)
        .flat_map(|dy| (-BAND..=BAND).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| dx * dx + dy * dy <= BAND * BAND)
        .collect();
    let mut out = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let near = offsets.iter().any(|&(dx, dy)| {
                let (nx, ny) = (x + dx, y + dy);
                nx >= 0 && ny >= 0 && nx < w && ny < h && outline[(ny * w + nx) as usize]
            });
            out.push(if near {
                Region::Silhouette
            } else if obj(x, y) {
                Region::Interior
            } else {
                Region::Background
            });
        }
    }
    out
}

/// The normalised 11-tap Gaussian (σ = 1.5) of Wang et al.
fn gaussian_taps() -> [f64; 11] {
    let mut g = [0.0; 11];
    for (i, v) in g.iter_mut().enumerate() {
        let d = i as f64 - 5.0;
        *v = (-d * d / (2.0 * 1.5 * 1.5)).exp();
    }
    let s: f64 = g.iter().sum();
    g.map(|v| v / s)
}

/// The SSIM map of one channel at every pixel whose 11×11 window lies in the image
/// (`None` elsewhere). Separable Gaussian filtering of x, y, x², y², xy.
fn ssim_map(a: &[f64], b: &[f64], w: usize, h: usize) -> Vec<Option<f64>> {
    let g = gaussian_taps();
    let (c1, c2) = ((0.01 * 255.0f64).powi(2), (0.03 * 255.0f64).powi(2));
    let mut out = vec![None; w * h];
    if w < 11 || h < 11 {
        return out;
    }
    // Horizontal pass over the five products, at columns 5..w-5.
    let mut hor = vec![[0.0f64; 5]; w * h];
    for y in 0..h {
        for x in 5..w - 5 {
            let mut s = [0.0; 5];
            for (k, gk) in g.iter().enumerate() {
                let i = y * w + x + k - 5;
                let (p, q) = (a[i], b[i]);
                s[0] += gk * p;
                s[1] += gk * q;
                s[2] += gk * p * p;
                s[3] += gk * q * q;
                s[4] += gk * p * q;
            }
            hor[y * w + x] = s;
        }
    }
    for y in 5..h - 5 {
        for x in 5..w - 5 {
            let mut s = [0.0; 5];
            for (k, gk) in g.iter().enumerate() {
                let v = hor[(y + k - 5) * w + x];
                for j in 0..5 {
                    s[j] += gk * v[j];
                }
            }
            let (mx, my) = (s[0], s[1]);
            let (vx, vy, cxy) = (s[2] - mx * mx, s[3] - my * my, s[4] - mx * my);
            let v = ((2.0 * mx * my + c1) * (2.0 * cxy + c2))
                / ((mx * mx + my * my + c1) * (vx + vy + c2));
            out[y * w + x] = Some(v);
        }
    }
    out
}

/// Compares `test` with `reference`; with the reference's coverage `mask`, per region.
pub fn compare(test: &Rgb8, reference: &Rgb8, mask: Option<&[f32]>) -> Result<Comparison> {
    if (test.width, test.height) != (reference.width, reference.height) {
        return Err(Error::param(
            "size",
            format!(
                "the test image is {}x{} but the reference is {}x{}",
                test.width, test.height, reference.width, reference.height
            ),
        ));
    }
    let (w, h) = (test.width as usize, test.height as usize);
    if let Some(m) = mask {
        if m.len() != w * h {
            return Err(Error::param(
                "mask",
                format!("{} values for a {w}x{h} image", m.len()),
            ));
        }
    }
    let n = w * h;
    // Per pixel: squared error summed over channels, SSIM averaged over channels.
    let sq: Vec<f64> = test
        .data
        .chunks_exact(3)
        .zip(reference.data.chunks_exact(3))
        .map(|(a, b)| {
            (0..3)
                .map(|c| (a[c] as f64 - b[c] as f64).powi(2))
                .sum::<f64>()
        })
        .collect();
    let mut ssim = vec![Some(0.0f64); n];
    for c in 0..3 {
        let a: Vec<f64> = (0..n).map(|i| test.data[i * 3 + c] as f64).collect();
        let b: Vec<f64> = (0..n).map(|i| reference.data[i * 3 + c] as f64).collect();
        for (acc, v) in ssim.iter_mut().zip(ssim_map(&a, &b, w, h)) {
            *acc = match (*acc, v) {
                (Some(x), Some(y)) => Some(x + y / 3.0),
                _ => None,
            };
        }
    }
    let metrics = |keep: &dyn Fn(usize) -> bool| -> Option<Metrics> {
        let (mut se, mut px, mut ss, mut sn) = (0.0, 0u64, 0.0, 0u64);
        for i in 0..n {
            if keep(i) {
                se += sq[i];
                px += 1;
                if let Some(v) = ssim[i] {
                    ss += v;
                    sn += 1;
                }
            }
        }
        (px > 0).then(|| {
            let mse = se / (px as f64 * 3.0);
            Metrics {
                psnr: if mse == 0.0 {
                    f64::INFINITY
                } else {
                    10.0 * (255.0f64 * 255.0 / mse).log10()
                },
                ssim: if sn > 0 { ss / sn as f64 } else { f64::NAN },
                pixels: px,
            }
        })
    };
    let whole = metrics(&|_| true).ok_or_else(|| Error::param("size", "the image is empty"))?;
    let (object, interior, silhouette, background) = match mask {
        None => (None, None, None, None),
        Some(m) => {
            let r = regions(m, test.width, test.height);
            (
                metrics(&|i| m[i] >= 0.5),
                metrics(&|i| r[i] == Region::Interior),
                metrics(&|i| r[i] == Region::Silhouette),
                metrics(&|i| r[i] == Region::Background),
            )
        }
    };
    Ok(Comparison {
        whole,
        object,
        interior,
        silhouette,
        background,
    })
}

/// Reads a coverage mask PNG (grey; 255 = covered) as values in [0, 1].
pub fn read_mask(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    let img = image::open(path)
        .map_err(|e| Error::format(path, "mask", format!("cannot read it: {e}")))?
        .to_luma8();
    let (w, h) = img.dimensions();
    Ok((
        w,
        h,
        img.into_raw().iter().map(|&v| v as f32 / 255.0).collect(),
    ))
}

/// Reads a test image, its reference and the reference's coverage mask (`mask`, else
/// the reference's `frame_NNNN.mask.png` beside it when there is one), checking that their
/// sizes agree; the errors name the file.
pub fn open_pair(
    test: &Path,
    reference: &Path,
    mask: Option<&Path>,
) -> Result<(Rgb8, Rgb8, Option<Vec<f32>>)> {
    let a = Rgb8::open(test)?;
    let b = Rgb8::open(reference)?;
    if (a.width, a.height) != (b.width, b.height) {
        return Err(Error::format(
            test,
            "size",
            format!(
                "{}x{} differs from the reference {} ({}x{})",
                a.width,
                a.height,
                reference.display(),
                b.width,
                b.height
            ),
        ));
    }
    let beside = crate::scene::render::mask_path(reference);
    let mask_file = match mask {
        Some(m) => Some(m.to_path_buf()),
        None => beside.is_file().then_some(beside),
    };
    let m = match &mask_file {
        Some(p) => {
            let (w, h, m) = read_mask(p)?;
            if (w, h) != (a.width, a.height) {
                return Err(Error::format(
                    p,
                    "size",
                    format!("mask is {w}x{h}, the images {}x{}", a.width, a.height),
                ));
            }
            Some(m)
        }
        None => None,
    };
    Ok((a, b, m))
}

/// Compares two image files ([`open_pair`], then [`compare`]).
pub fn compare_files(test: &Path, reference: &Path, mask: Option<&Path>) -> Result<Comparison> {
    let (a, b, m) = open_pair(test, reference, mask)?;
    compare(&a, &b, m.as_deref())
}

/// A heat map of the per-pixel error (mean absolute difference of R, G, B): black at 0,
/// through red and yellow to white at `full` (in 8-bit units).
pub fn heat_map(test: &Rgb8, reference: &Rgb8, full: f32) -> Rgb8 {
    let data = test
        .data
        .chunks_exact(3)
        .zip(reference.data.chunks_exact(3))
        .flat_map(|(a, b)| {
            let e = (0..3)
                .map(|c| (a[c] as f32 - b[c] as f32).abs())
                .sum::<f32>()
                / 3.0;
            let x = (e / full.max(1e-6)).clamp(0.0, 1.0) * 3.0;
            [
                x.min(1.0),
                (x - 1.0).clamp(0.0, 1.0),
                (x - 2.0).clamp(0.0, 1.0),
            ]
            .map(|v| (v * 255.0).round() as u8)
        })
        .collect();
    Rgb8 {
        width: test.width,
        height: test.height,
        data,
    }
}

fn json_num(x: f64) -> String {
    if x.is_infinite() && x > 0.0 {
        "\"inf\"".into()
    } else if x.is_finite() {
        format!("{x:.4}")
    } else {
        "null".into()
    }
}

impl Metrics {
    fn json(&self) -> String {
        format!(
            "{{\"psnr\":{},\"ssim\":{},\"pixels\":{}}}",
            json_num(self.psnr),
            json_num(self.ssim),
            self.pixels
        )
    }
}

impl Comparison {
    /// One JSON object: `{"psnr", "ssim", "object", "interior", "silhouette",
    /// "background"}`, each region `{"psnr", "ssim", "pixels"}` or `null` without a mask;
    /// an infinite PSNR (identical pixels) is the string `"inf"`.
    pub fn to_json(&self) -> String {
        let r = |m: &Option<Metrics>| m.map_or("null".to_string(), |m| m.json());
        format!(
            "{{\"psnr\":{},\"ssim\":{},\"object\":{},\"interior\":{},\"silhouette\":{},\"background\":{}}}",
            json_num(self.whole.psnr),
            json_num(self.whole.ssim),
            r(&self.object),
            r(&self.interior),
            r(&self.silhouette),
            r(&self.background)
        )
    }

    /// A small table, one row per region.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<11} {:>9} {:>7} {:>9}\n",
            "region", "PSNR dB", "SSIM", "pixels"
        );
        let row = |name: &str, m: &Option<Metrics>| match m {
            Some(m) => format!(
                "{:<11} {:>9} {:>7.4} {:>9}\n",
                name,
                if m.psnr.is_infinite() {
                    "inf".to_string()
                } else {
                    format!("{:.2}", m.psnr)
                },
                m.ssim,
                m.pixels
            ),
            None => format!("{name:<11} {:>9} {:>7} {:>9}\n", "-", "-", "-"),
        };
        s += &row("image", &Some(self.whole));
        s += &row("object", &self.object);
        s += &row("interior", &self.interior);
        s += &row("silhouette", &self.silhouette);
        s += &row("background", &self.background);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise_image(w: u32, h: u32, seed: u64) -> Rgb8 {
        let mut r = crate::rng::Rng::keyed(seed, 1, 2);
        Rgb8 {
            width: w,
            height: h,
            data: (0..w * h * 3)
                .map(|_| (r.next_f32() * 255.0) as u8)
                .collect(),
        }
    }

    #[test]
    fn an_image_against_itself_is_infinite_psnr_and_ssim_one() {
        let a = noise_image(40, 30, 1);
        let c = compare(&a, &a, None).unwrap();
        assert!(c.whole.psnr.is_infinite());
        assert!((c.whole.ssim - 1.0).abs() < 1e-12, "{}", c.whole.ssim);
        assert!(c.to_json().starts_with("{\"psnr\":\"inf\",\"ssim\":1.0000"));
    }

    #[test]
    fn psnr_of_a_constant_offset_is_analytic() {
        let a = noise_image(32, 32, 3);
        // Every value moves by exactly 4: MSE = 16.
        let b = Rgb8 {
            data: a
                .data
                .iter()
                .map(|&v| if v < 128 { v + 4 } else { v - 4 })
                .collect(),
            ..a.clone()
        };
        let c = compare(&b, &a, None).unwrap();
        let want = 10.0 * (255.0f64 * 255.0 / 16.0).log10();
        assert!(
            (c.whole.psnr - want).abs() < 1e-9,
            "{} vs {want}",
            c.whole.psnr
        );
    }

    #[test]
    fn regions_of_a_disc_follow_its_outline() {
        let (w, h) = (80u32, 60u32);
        let (cx, cy, r) = (40.0f32, 30.0f32, 20.0f32);
        let mask: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
                if (x - cx).hypot(y - cy) <= r {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let reg = regions(&mask, w, h);
        for (i, g) in reg.iter().enumerate() {
            let (x, y) = ((i as u32 % w) as f32 + 0.5, (i as u32 / w) as f32 + 0.5);
            let d = (x - cx).hypot(y - cy) - r;
            // Well inside / outside the band the region is certain; within a pixel of its
            // edge the discrete outline decides.
            if d < -(BAND as f32) - 1.5 {
                assert_eq!(*g, Region::Interior, "({x}, {y}) d {d}");
            } else if d > BAND as f32 + 1.5 {
                assert_eq!(*g, Region::Background, "({x}, {y}) d {d}");
            } else if d.abs() < BAND as f32 - 1.5 {
                assert_eq!(*g, Region::Silhouette, "({x}, {y}) d {d}");
            }
        }
        // The band's area is close to the annulus of half-width BAND + ½ around the circle
        // (the outline is the pixels on both sides of the edge).
        let band = reg.iter().filter(|g| **g == Region::Silhouette).count() as f32;
        let hw = BAND as f32 + 0.5;
        let want = std::f32::consts::PI * ((r + hw).powi(2) - (r - hw).powi(2));
        assert!((band / want - 1.0).abs() < 0.06, "{band} vs {want}");
    }

    #[test]
    fn side_by_side_places_rows_left_to_right_and_heat_is_zero_for_equal_images() {
        let a = noise_image(2, 3, 1);
        let b = noise_image(4, 3, 2);
        let s = Rgb8::side_by_side(&[&a, &b]).unwrap();
        assert_eq!((s.width, s.height), (6, 3));
        assert_eq!(&s.data[6 * 3..6 * 3 + 6], &a.data[6..12]);
        assert_eq!(&s.data[6 * 3 + 6..6 * 3 * 2], &b.data[12..24]);
        assert!(Rgb8::side_by_side(&[&a, &noise_image(2, 2, 1)]).is_err());
        assert!(heat_map(&a, &a, 64.0).data.iter().all(|&v| v == 0));
    }

    #[test]
    fn different_sizes_are_an_error() {
        let e = compare(&noise_image(10, 12, 1), &noise_image(12, 10, 1), None).unwrap_err();
        assert!(
            e.to_string().contains("10x12") && e.to_string().contains("12x10"),
            "{e}"
        );
    }
}
