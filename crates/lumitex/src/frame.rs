//! Frames: images of linear, premultiplied RGBA (`Vec4`), converted to 8-bit sRGB with
//! straight alpha only when written.

use glam::Vec4;
use rayon::prelude::*;

use crate::color::linear_premul_to_rgba8;
use crate::error::{Error, Result};

/// Largest frame accepted, in pixels (a 16k × 16k image).
pub const MAX_PIXELS: u64 = 16_384 * 16_384;

/// A linear premultiplied RGBA image, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    width: u32,
    height: u32,
    pixels: Vec<Vec4>,
}

impl Frame {
    /// A transparent black frame.
    pub fn new(width: u32, height: u32) -> Result<Self> {
        let n = Self::checked_len(width, height)?;
        Ok(Frame {
            width,
            height,
            pixels: vec![Vec4::ZERO; n],
        })
    }
    /// A frame whose pixel `i` (row-major) is `f(i)`, computed on every thread (the same
    /// pixels on any thread count), written once: no zeroed frame to overwrite (a 500²
    /// frame's 4 MB, every frame).
    pub fn from_fn(
        width: u32,
        height: u32,
        f: impl Fn(usize) -> Vec4 + Sync + Send,
    ) -> Result<Self> {
        let n = Self::checked_len(width, height)?;
        let mut pixels = Vec::with_capacity(n);
        pixels.par_extend((0..n).into_par_iter().map(f));
        Ok(Frame {
            width,
            height,
            pixels,
        })
    }
    /// The pixel count of a `width` × `height` frame, refused when empty or above
    /// [`MAX_PIXELS`].
    fn checked_len(width: u32, height: u32) -> Result<usize> {
        let n = width as u64 * height as u64;
        if width == 0 || height == 0 || n > MAX_PIXELS {
            return Err(Error::param(
                "size",
                format!("{width}x{height} is empty or above {MAX_PIXELS} pixels"),
            ));
        }
        Ok(n as usize)
    }
    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
    pub fn pixels(&self) -> &[Vec4] {
        &self.pixels
    }
    pub fn pixels_mut(&mut self) -> &mut [Vec4] {
        &mut self.pixels
    }
    /// Pixel (x, y).
    pub fn get(&self, x: u32, y: u32) -> Vec4 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }
    /// 8-bit sRGB, straight alpha, row-major RGBA bytes (on every thread, a pixel at a
    /// time: the same bytes on any thread count).
    pub fn to_rgba8(&self) -> Vec<u8> {
        let mut out = vec![0u8; self.pixels.len() * 4];
        out.par_chunks_exact_mut(4)
            .zip(self.pixels.par_iter())
            .for_each(|(o, &p)| o.copy_from_slice(&linear_premul_to_rgba8(p)));
        out
    }
    /// The frame box-filtered down by `n` along each axis (n×n samples per pixel, the
    /// mean of premultiplied values): how a frame rendered at n× its size with one
    /// camera ray per stratum centre becomes an antialiased one. `n` must divide both
    /// sides; 1 returns a copy.
    pub fn downsample(&self, n: u32) -> Result<Frame> {
        if n == 0 || self.width % n != 0 || self.height % n != 0 {
            return Err(Error::param(
                "spp",
                format!(
                    "{n} does not divide the frame {}x{}",
                    self.width, self.height
                ),
            ));
        }
        let (w, h) = (self.width / n, self.height / n);
        let mut out = Frame::new(w, h)?;
        let inv = 1.0 / (n * n) as f32;
        let (n, sw) = (n as usize, self.width as usize);
        out.pixels
            .par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.iter_mut().enumerate() {
                    let mut c = Vec4::ZERO;
                    for dy in 0..n {
                        let r = (y * n + dy) * sw + x * n;
                        for p in &self.pixels[r..r + n] {
                            c += *p;
                        }
                    }
                    *px = c * inv;
                }
            });
        Ok(out)
    }
    /// Composites the frame over an opaque background colour (linear RGB).
    pub fn over(&self, background: glam::Vec3) -> Frame {
        let pixels = self
            .pixels
            .iter()
            .map(|p| *p + background.extend(1.0) * (1.0 - p.w))
            .collect();
        Frame {
            width: self.width,
            height: self.height,
            pixels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_from_a_function_hold_its_pixels_in_row_order_and_refuse_bad_sizes() {
        let f = Frame::from_fn(3, 2, |i| Vec4::new(i as f32, 0.0, 0.0, 1.0)).unwrap();
        assert_eq!((f.width(), f.height()), (3, 2));
        assert_eq!(f.get(2, 1), Vec4::new(5.0, 0.0, 0.0, 1.0));
        assert_eq!(f.get(0, 1).x, 3.0);
        for (w, h) in [(0, 4), (4, 0), (1 << 20, 1 << 20)] {
            let e = Frame::from_fn(w, h, |_| Vec4::ONE).unwrap_err().to_string();
            assert!(e.contains("size") && e.contains(&format!("{w}x{h}")), "{e}");
        }
    }

    #[test]
    fn downsampling_averages_each_block_and_refuses_uneven_sizes() {
        let mut f = Frame::new(4, 2).unwrap();
        for (i, p) in f.pixels_mut().iter_mut().enumerate() {
            *p = Vec4::splat(i as f32);
        }
        // Blocks {0, 1, 4, 5} and {2, 3, 6, 7}.
        let d = f.downsample(2).unwrap();
        assert_eq!((d.width(), d.height()), (2, 1));
        assert_eq!(d.pixels(), &[Vec4::splat(2.5), Vec4::splat(4.5)]);
        assert_eq!(f.downsample(1).unwrap(), f);
        assert!(f.downsample(3).is_err() && f.downsample(0).is_err());
    }
}
