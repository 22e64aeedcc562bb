//! Pictures of displacement fields: a time slice of one component (thesis Fig 3.6) and
//! the displaced ST grid drawn as lines (Fig 3.9–3.11).

use glam::Vec2;
use rayon::prelude::*;

use super::fields::DisplacementField;
use super::grid::FieldGrid;
use crate::error::{Error, Result};

/// Which displacement component a slice shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Component {
    S,
    T,
}

/// How values map to grey.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SliceStyle {
    /// Fig 3.6: x ∈ [−0.5, 0.5] scaled to [−255, 255], negatives shown as 255 − |x|
    /// (so strong negatives are dark, strong positives light).
    Thesis,
    /// 128 + 255·x: mid grey at zero.
    Signed,
}

fn check_size(w: u32, h: u32) -> Result<()> {
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(Error::param(
            "size",
            format!("{w}x{h} is outside 1..=8192 per side"),
        ));
    }
    Ok(())
}

/// A w×h greyscale slice of one component over ST [0, 1]² at `time`, normalised by the
/// field's bound so that x = value / (2·bound) lies in [−0.5, 0.5]. RGBA8, row 0 = t = 1.
pub fn slice(
    field: &dyn DisplacementField,
    component: Component,
    style: SliceStyle,
    time: f32,
    w: u32,
    h: u32,
) -> Result<Vec<u8>> {
    check_size(w, h)?;
    let scale = 1.0 / (2.0 * field.bound()).max(1e-12);
    let mut px = vec![0u8; w as usize * h as usize * 4];
    px.par_chunks_mut(w as usize * 4)
        .enumerate()
        .for_each(|(row, line)| {
            let y = 1.0 - (row as f32 + 0.5) / h as f32;
            for (col, p) in line.chunks_exact_mut(4).enumerate() {
                let x = (col as f32 + 0.5) / w as f32;
                let d = field.displace(x, y, time);
                let v =
                    (if component == Component::S { d.x } else { d.y } * scale).clamp(-0.5, 0.5);
                let g = match style {
                    SliceStyle::Thesis => {
                        let m = (v.abs() * 510.0).round().min(255.0) as u8;
                        if v >= 0.0 {
                            m
                        } else {
                            255 - m
                        }
                    }
                    SliceStyle::Signed => (128.0 + 255.0 * v).round().clamp(0.0, 255.0) as u8,
                };
                p.copy_from_slice(&[g, g, g, 255]);
            }
        });
    Ok(px)
}

/// Darkens pixel (x, y) towards `ink` by coverage `a`.
fn splat(px: &mut [u8], w: u32, h: u32, x: f32, y: f32, ink: [u8; 3], a: f32) {
    let (x0, y0) = (x.floor(), y.floor());
    for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
        let (xi, yi) = (x0 + dx, y0 + dy);
        if xi < 0.0 || yi < 0.0 || xi >= w as f32 || yi >= h as f32 {
            continue;
        }
        let cov = a * (1.0 - (x - xi).abs()) * (1.0 - (y - yi).abs());
        let i = (yi as usize * w as usize + xi as usize) * 4;
        for c in 0..3 {
            let v = px[i + c] as f32;
            px[i + c] = (v + (ink[c] as f32 - v) * cov.clamp(0.0, 1.0)).round() as u8;
        }
    }
}

/// The ST grid with `lines` lines per axis, displaced by `field` at `time`, drawn in
/// black over the undisplaced grid in light grey; the view spans ST [−0.25, 1.25]².
pub fn grid_lines(
    field: &dyn DisplacementField,
    time: f32,
    lines: u32,
    w: u32,
    h: u32,
) -> Result<Vec<u8>> {
    check_size(w, h)?;
    if !(2..=256).contains(&lines) {
        return Err(Error::param("lines", format!("{lines} is outside 2..=256")));
    }
    let g = FieldGrid::sample(field, Vec2::ZERO, Vec2::ONE, time);
    let mut px = vec![255u8; w as usize * h as usize * 4];
    let to_px = |p: Vec2| {
        (
            (p.x + 0.25) / 1.5 * w as f32 - 0.5,
            (1.0 - (p.y + 0.25) / 1.5) * h as f32 - 0.5,
        )
    };
    let steps = 4 * w.max(h);
    for pass in 0..2 {
        for k in 0..lines {
            let c = k as f32 / (lines - 1) as f32;
            for along in [false, true] {
                for i in 0..=steps {
                    let a = i as f32 / steps as f32;
                    let p = if along {
                        Vec2::new(a, c)
                    } else {
                        Vec2::new(c, a)
                    };
                    let (q, ink) = if pass == 0 {
                        (p, [200, 200, 200])
                    } else {
                        (p + g.at(p.x, p.y), [0, 0, 0])
                    };
                    let (x, y) = to_px(q);
                    splat(&mut px, w, h, x, y, ink, 0.35);
                }
            }
        }
    }
    Ok(px)
}
