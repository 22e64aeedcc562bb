//! What the viewer's window shows: frames packed as 0RGB words (the layout window
//! buffers take), upscaled from the adaptive resolution, with text drawn over them.

use font8x8::UnicodeFonts;
use rayon::prelude::*;

use crate::color::linear_premul_to_rgba8;
use crate::frame::Frame;

/// Packs a frame (8-bit sRGB as `lumitex render` writes it; transparency over black) into
/// 0RGB words, row-major, on every thread (a pixel at a time: the same words on any
/// thread count; serial, it was a third of the wind's frame in the window: ARCHITECTURE.md,
/// the `viewer` row).
pub fn pack(frame: &Frame, out: &mut Vec<u32>) {
    out.clear();
    out.par_extend(frame.pixels().par_iter().map(|&p| {
        let [r, g, b, a] = linear_premul_to_rgba8(p);
        let over_black = |c: u8| ((c as u32 * a as u32 + 127) / 255) & 0xff;
        (over_black(r) << 16) | (over_black(g) << 8) | over_black(b)
    }));
}

/// Unpacks 0RGB words into opaque RGBA bytes (for writing what the window shows).
pub fn unpack(words: &[u32]) -> Vec<u8> {
    words
        .iter()
        .flat_map(|w| [(w >> 16) as u8, (w >> 8) as u8, *w as u8, 255])
        .collect()
}

/// Nearest-neighbour upscaling of `src` (`sw` × `sh`) to fill `dst` (`dw` × `dh`).
pub fn upscale(src: &[u32], sw: usize, sh: usize, dst: &mut [u32], dw: usize, dh: usize) {
    if sw == 0 || sh == 0 {
        return;
    }
    let xs: Vec<usize> = (0..dw).map(|x| (x * sw / dw.max(1)).min(sw - 1)).collect();
    for (y, row) in dst.chunks_exact_mut(dw).take(dh).enumerate() {
        let sy = (y * sh / dh.max(1)).min(sh - 1);
        let srow = &src[sy * sw..(sy + 1) * sw];
        for (d, &x) in row.iter_mut().zip(&xs) {
            *d = srow[x];
        }
    }
}

/// Glyph cell of the built-in font, in pixels.
pub const GLYPH: usize = 8;

/// Draws `lines` of text at the top left of `buf` (`w` × `h`) in white on a darkened
/// band, clipped to the buffer. Characters the font lacks draw as `?`.
pub fn draw_text(buf: &mut [u32], w: usize, h: usize, lines: &[String]) {
    let pad = 3;
    let widest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let (bw, bh) = (
        (widest * GLYPH + 2 * pad).min(w),
        (lines.len() * (GLYPH + 2) + 2 * pad).min(h),
    );
    for row in buf.chunks_exact_mut(w).take(bh) {
        for p in &mut row[..bw] {
            // Halve each channel: the picture stays visible behind the text.
            *p = (*p >> 1) & 0x7f7f7f;
        }
    }
    for (k, line) in lines.iter().enumerate() {
        let y0 = pad + k * (GLYPH + 2);
        for (i, c) in line.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS
                .get(c)
                .or_else(|| font8x8::BASIC_FONTS.get('?'))
                .unwrap_or([0; 8]);
            let x0 = pad + i * GLYPH;
            for (gy, bits) in glyph.iter().enumerate() {
                let y = y0 + gy;
                if y >= h {
                    break;
                }
                for gx in 0..GLYPH {
                    let x = x0 + gx;
                    if x < w && bits & (1 << gx) != 0 {
                        buf[y * w + x] = 0xffffff;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    #[test]
    fn packing_matches_the_png_encoding() {
        let mut f = Frame::new(3, 1).unwrap();
        f.pixels_mut()[0] = Vec4::new(1.0, 0.5, 0.0, 1.0);
        f.pixels_mut()[1] = Vec4::new(0.2, 0.2, 0.2, 0.5);
        f.pixels_mut()[2] = Vec4::ZERO;
        let mut words = Vec::new();
        pack(&f, &mut words);
        let rgba = f.to_rgba8();
        assert_eq!(
            words[0],
            (rgba[0] as u32) << 16 | (rgba[1] as u32) << 8 | rgba[2] as u32
        );
        // Half-transparent grey over black: the straight colour times alpha.
        let g = ((rgba[4] as u32 * rgba[7] as u32 + 127) / 255) & 0xff;
        assert_eq!(words[1], g << 16 | g << 8 | g);
        assert_eq!(words[2], 0);
        assert_eq!(&unpack(&words[..1])[..3], &rgba[..3]);
    }

    #[test]
    fn upscaling_by_two_repeats_each_pixel() {
        let src = [1u32, 2, 3, 4];
        let mut dst = [0u32; 16];
        upscale(&src, 2, 2, &mut dst, 4, 4);
        assert_eq!(dst, [1, 1, 2, 2, 1, 1, 2, 2, 3, 3, 4, 4, 3, 3, 4, 4]);
        // Same size: a copy.
        let mut same = [0u32; 4];
        upscale(&src, 2, 2, &mut same, 2, 2);
        assert_eq!(same, src);
    }

    #[test]
    fn text_lights_the_glyph_pixels_and_stays_inside() {
        let (w, h) = (40, 12);
        let mut buf = vec![0x808080u32; w * h];
        draw_text(&mut buf, w, h, &["|".into()]);
        // '|' is a vertical bar: lit pixels in one column band of the first cell only.
        let lit: Vec<(usize, usize)> = (0..w * h)
            .filter(|&i| buf[i] == 0xffffff)
            .map(|i| (i % w, i / w))
            .collect();
        assert!(!lit.is_empty());
        assert!(lit
            .iter()
            .all(|&(x, y)| (3..11).contains(&x) && (3..11).contains(&y)));
        // The band behind the text is darkened; outside it untouched.
        assert_eq!(buf[(h - 1) * w + w - 1], 0x808080);
        assert_eq!(buf[w + 1], 0x404040);
        // Text longer than the buffer is clipped, not a panic.
        draw_text(&mut buf, w, h, &vec!["a long line of text".to_string(); 3]);
    }
}
