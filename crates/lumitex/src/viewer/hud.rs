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

/// Bilinear upscaling of `src` (`sw` × `sh` 0RGB words) to fill `dst` (`dw` × `dh`):
/// pixel centres mapped onto pixel centres, edges clamped, weights in 256ths. A frame of
/// a fraction of the window that is not a whole divisor (7/8, 3/4: [`super::Scale`])
/// would show nearest-neighbour's doubled columns and rows as a beat over fine fur; a
/// frame of the window's own size is copied unchanged. Rows on every thread (the same
/// words on any thread count).
pub fn upscale(src: &[u32], sw: usize, sh: usize, dst: &mut [u32], dw: usize, dh: usize) {
    if sw == 0 || sh == 0 || dw == 0 || src.len() < sw * sh {
        return;
    }
    if (sw, sh) == (dw, dh) {
        let n = dst.len().min(src.len());
        dst[..n].copy_from_slice(&src[..n]);
        return;
    }
    // Where destination column (row) i reads the source: its two neighbours and the
    // second's weight in 256ths.
    let taps = |n: usize, from: usize| -> Vec<(usize, usize, u32)> {
        let k = from as f64 / n as f64;
        (0..n)
            .map(|i| {
                let x = ((i as f64 + 0.5) * k - 0.5).clamp(0.0, (from - 1) as f64);
                let x0 = x.floor() as usize;
                let w = ((x - x0 as f64) * 256.0).round() as u32;
                (x0, (x0 + 1).min(from - 1), w)
            })
            .collect()
    };
    let (xs, ys) = (taps(dw, sw), taps(dh, sh));
    dst.par_chunks_exact_mut(dw)
        .take(dh)
        .zip(ys.par_iter())
        .for_each(|(row, &(y0, y1, wy))| {
            let (r0, r1) = (&src[y0 * sw..(y0 + 1) * sw], &src[y1 * sw..(y1 + 1) * sw]);
            for (d, &(x0, x1, wx)) in row.iter_mut().zip(&xs) {
                let top = blend(r0[x0], r0[x1], wx);
                let bottom = blend(r1[x0], r1[x1], wx);
                *d = blend(top, bottom, wy);
            }
        });
}

/// (256 − w)/256 of 0RGB word `a` and w/256 of `b` (w ≤ 256), each channel rounded down:
/// red and blue in one multiply, green in another.
#[inline]
fn blend(a: u32, b: u32, w: u32) -> u32 {
    let v = 256 - w;
    let rb = (((a & 0xff00ff) * v + (b & 0xff00ff) * w) >> 8) & 0xff00ff;
    let g = (((a & 0xff00) * v + (b & 0xff00) * w) >> 8) & 0xff00;
    rb | g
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
    fn upscaling_blends_neighbours_between_pixel_centres_and_keeps_the_edges() {
        // Red 0 and 255 side by side, twice as wide: centres at ¼ and ¾ of the way.
        let src = [0x000000u32, 0xff0000, 0x000000, 0xff0000];
        let mut dst = [0u32; 16];
        upscale(&src, 2, 2, &mut dst, 4, 4);
        let row = [0x000000, 0x3f0000, 0xbf0000, 0xff0000];
        for r in dst.chunks(4) {
            assert_eq!(r, row);
        }
        // Same size: a copy.
        let mut same = [0u32; 4];
        upscale(&src, 2, 2, &mut same, 2, 2);
        assert_eq!(same, src);
        // A flat frame stays flat at any scale (7/8 of 64×48 up to the window).
        let flat = vec![0x123456u32; 56 * 42];
        let mut big = vec![0u32; 64 * 48];
        upscale(&flat, 56, 42, &mut big, 64, 48);
        assert!(big.iter().all(|&w| w == 0x123456));
        // A ramp stays a ramp: monotone, from the first column's value to the last's.
        let ramp: Vec<u32> = (0..7).map(|x| (x * 40) << 8).collect();
        let mut wide = vec![0u32; 8];
        upscale(&ramp, 7, 1, &mut wide, 8, 1);
        let g: Vec<u32> = wide.iter().map(|w| (w >> 8) & 0xff).collect();
        assert!(g.windows(2).all(|p| p[0] <= p[1]), "{g:?}");
        assert_eq!((g[0], g[7]), (0, 240), "{g:?}");
    }

    #[test]
    fn blending_keeps_the_channels_apart() {
        assert_eq!(blend(0xff00ff, 0x00ff00, 128), 0x7f7f7f);
        assert_eq!(blend(0xffffff, 0x000000, 0), 0xffffff);
        assert_eq!(blend(0xffffff, 0x000000, 256), 0x000000);
        assert_eq!(blend(0x010203, 0x010203, 77), 0x010203);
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
