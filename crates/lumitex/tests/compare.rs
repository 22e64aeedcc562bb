//! `lumitex::compare` against an independent implementation of SSIM (the `iqa` crate's
//! Wang et al. 2004: 11×11 Gaussian, σ = 1.5, K₁ = 0.01, K₂ = 0.03, RGB averaged).

use lumitex::compare::{compare, Rgb8};
use lumitex::rng::Rng;

/// A smooth colour pattern with texture, and a distorted copy (noise, a shift of
/// brightness and a blur), both deterministic.
fn pair(w: u32, h: u32, seed: u64, noise: f32) -> (Rgb8, Rgb8) {
    let mut r = Rng::keyed(seed, 7, 0);
    let mut a = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f32 / w as f32, y as f32 / h as f32);
            for c in 0..3 {
                let v = 0.5
                    + 0.3 * ((fx * 9.0 + c as f32) * std::f32::consts::PI).sin() * (fy * 5.0).cos()
                    + 0.15 * (r.next_f32() - 0.5);
                a.push((v.clamp(0.0, 1.0) * 255.0) as u8);
            }
        }
    }
    let at = |x: i64, y: i64, c: usize| {
        let (x, y) = (x.clamp(0, w as i64 - 1), y.clamp(0, h as i64 - 1));
        a[((y as u32 * w + x as u32) * 3) as usize + c] as f32
    };
    let mut b = Vec::new();
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            for c in 0..3 {
                let blur = (at(x - 1, y, c) + 2.0 * at(x, y, c) + at(x + 1, y, c)) / 4.0;
                let v = blur + 6.0 + noise * (r.next_f32() - 0.5);
                b.push(v.clamp(0.0, 255.0) as u8);
            }
        }
    }
    (
        Rgb8 {
            width: w,
            height: h,
            data: a,
        },
        Rgb8 {
            width: w,
            height: h,
            data: b,
        },
    )
}

fn iqa_ssim(a: &Rgb8, b: &Rgb8) -> f64 {
    let ia = iqa::Image::srgb8(a.width, a.height, a.data.clone()).unwrap();
    let ib = iqa::Image::srgb8(b.width, b.height, b.data.clone()).unwrap();
    iqa::ssim(&ia, &ib, iqa::SsimOptions::default()).unwrap()
}

#[test]
fn ssim_agrees_with_an_independent_implementation() {
    for (w, h, seed, noise) in [(64, 48, 1, 20.0), (37, 53, 2, 80.0), (120, 90, 3, 5.0)] {
        let (a, b) = pair(w, h, seed, noise);
        let ours = compare(&b, &a, None).unwrap().whole.ssim;
        let theirs = iqa_ssim(&a, &b);
        assert!(
            (ours - theirs).abs() < 1e-3,
            "{w}x{h}: ours {ours:.6}, iqa {theirs:.6}"
        );
        // The pair is neither identical nor unrelated: the check is not vacuous.
        assert!(ours > 0.2 && ours < 0.99, "{ours}");
    }
}
