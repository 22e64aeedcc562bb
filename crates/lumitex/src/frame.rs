//! Frames: images of linear, premultiplied RGBA (`Vec4`), converted to 8-bit sRGB with
//! straight alpha only when written.

use glam::Vec4;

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
        let n = width as u64 * height as u64;
        if width == 0 || height == 0 || n > MAX_PIXELS {
            return Err(Error::param(
                "size",
                format!("{width}x{height} is empty or above {MAX_PIXELS} pixels"),
            ));
        }
        Ok(Frame {
            width,
            height,
            pixels: vec![Vec4::ZERO; n as usize],
        })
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
    /// 8-bit sRGB, straight alpha, row-major RGBA bytes.
    pub fn to_rgba8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|&p| linear_premul_to_rgba8(p))
            .collect()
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
