//! Colour conventions: samples are RGBA8 with sRGB-encoded colour and straight alpha;
//! all filtering happens on linear, premultiplied values (`glam::Vec4`).

use glam::Vec4;
use std::sync::OnceLock;

/// Exact sRGB electro-optical transfer function (IEC 61966-2-1), code value in [0, 1].
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Inverse of [`srgb_to_linear`], linear value in [0, 1].
pub fn linear_to_srgb(l: f32) -> f32 {
    if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB code → linear value, for all 256 codes.
pub(crate) fn decode_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| {
        let mut t = [0.0f32; 256];
        for (i, v) in t.iter_mut().enumerate() {
            *v = srgb_to_linear(i as f32 / 255.0);
        }
        t
    })
}

const ENCODE_BITS: usize = 16;
const ENCODE_N: usize = 1 << ENCODE_BITS;

fn encode_lut() -> &'static [u8] {
    static LUT: OnceLock<Vec<u8>> = OnceLock::new();
    LUT.get_or_init(|| {
        (0..ENCODE_N)
            .map(|i| {
                let l = i as f32 / (ENCODE_N - 1) as f32;
                (linear_to_srgb(l) * 255.0 + 0.5).floor().clamp(0.0, 255.0) as u8
            })
            .collect()
    })
}

/// Linear [0, 1] → sRGB code value, through a 2^16-entry table (exact for every value
/// that decodes from an 8-bit code: `encode(decode(k)) == k`).
#[inline]
pub fn encode_srgb8(l: f32) -> u8 {
    let idx = (l.clamp(0.0, 1.0) * (ENCODE_N - 1) as f32 + 0.5) as usize;
    encode_lut()[idx.min(ENCODE_N - 1)]
}

/// sRGB code value → linear, through a 256-entry table.
#[inline]
pub fn decode_srgb8(c: u8) -> f32 {
    decode_lut()[c as usize]
}

/// Luminance of an RGB triple (Rec. 709 / sRGB weights), in the triple's own units:
/// what lumitex's measures (alignment, repetition, autocorrelation) compare.
#[inline]
pub fn luminance(r: f32, g: f32, b: f32) -> f32 {
    0.2126 * r + 0.7152 * g + 0.0722 * b
}

/// Straight-alpha sRGB RGBA8 → linear premultiplied RGBA.
#[inline]
pub fn rgba8_to_linear_premul(p: [u8; 4]) -> Vec4 {
    let lut = decode_lut();
    let a = p[3] as f32 * (1.0 / 255.0);
    Vec4::new(
        lut[p[0] as usize] * a,
        lut[p[1] as usize] * a,
        lut[p[2] as usize] * a,
        a,
    )
}

/// Straight-alpha sRGB RGBA8 → linear premultiplied RGBA in 16 bits (×65535, rounded):
/// the copy renderers keep for fast reconstruction ([`crate::lightfield::Slab::prepare`]).
#[inline]
pub fn rgba8_to_linear16(p: [u8; 4]) -> [u16; 4] {
    let c = rgba8_to_linear_premul(p);
    [c.x, c.y, c.z, c.w].map(|x| (x * 65535.0 + 0.5) as u16)
}

/// Linear premultiplied RGBA → straight-alpha sRGB RGBA8 (colour of a fully transparent
/// pixel is black).
#[inline]
pub fn linear_premul_to_rgba8(c: Vec4) -> [u8; 4] {
    let a = c.w.clamp(0.0, 1.0);
    if a <= 0.0 {
        return [0, 0, 0, 0];
    }
    let inv = 1.0 / a;
    [
        encode_srgb8(c.x * inv),
        encode_srgb8(c.y * inv),
        encode_srgb8(c.z * inv),
        (a * 255.0 + 0.5) as u8,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb8_round_trips_every_code() {
        for k in 0..=255u8 {
            assert_eq!(encode_srgb8(decode_srgb8(k)), k, "code {k}");
        }
    }

    #[test]
    fn transfer_function_is_continuous_and_monotonic() {
        let mut prev = -1.0;
        for i in 0..=1000 {
            let c = i as f32 / 1000.0;
            let l = srgb_to_linear(c);
            assert!(l > prev || i == 0);
            assert!((linear_to_srgb(l) - c).abs() < 1e-5);
            prev = l;
        }
    }

    #[test]
    fn premultiplied_round_trip_of_opaque_and_transparent() {
        for p in [[10u8, 200, 99, 255], [0, 0, 0, 0], [255, 128, 3, 255]] {
            assert_eq!(linear_premul_to_rgba8(rgba8_to_linear_premul(p)), p);
        }
        let half = rgba8_to_linear_premul([255, 255, 255, 128]);
        assert!((half.x - 128.0 / 255.0).abs() < 1e-6);
    }
}
