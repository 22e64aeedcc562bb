//! A displacement field sampled once per frame on a regular grid and read back
//! bilinearly: the field's cost is paid per grid sample, not per pixel, which keeps an
//! animated view close to the static one. The spacing is a quarter of the field's
//! feature size (smooth fields are reproduced to well under a sample: tested against
//! per-pixel evaluation), with 16..=512 samples per axis.

use glam::Vec2;
use rayon::prelude::*;

use super::fields::DisplacementField;

/// Displacements at the grid's nodes (x0 + i·dx, y0 + j·dy), the first and last on the
/// border: a field periodic over [min, max] (a warp over a closed surface) reads back
/// equal at both ends (cell-centred samples clamped there read f(½dx) and f(max − ½dx),
/// a seam where a sphere's longitude wraps).
#[derive(Clone, Debug)]
pub struct FieldGrid {
    origin: Vec2,
    /// Grid intervals per unit along x and y.
    density: Vec2,
    nx: usize,
    ny: usize,
    values: Vec<Vec2>,
}

impl FieldGrid {
    /// Samples `field` over [min, max] at `time`.
    pub fn sample(field: &dyn DisplacementField, min: Vec2, max: Vec2, time: f32) -> FieldGrid {
        let size = (max - min).max(Vec2::splat(1e-6));
        let spacing = (field.feature_size() / 4.0).max(1e-4);
        let n = |len: f32| ((len / spacing).ceil() as usize).clamp(16, 512);
        let (nx, ny) = (n(size.x), n(size.y));
        let mut values = vec![Vec2::ZERO; nx * ny];
        values.par_chunks_mut(nx).enumerate().for_each(|(j, row)| {
            let y = min.y + j as f32 / (ny - 1) as f32 * size.y;
            for (i, v) in row.iter_mut().enumerate() {
                let x = min.x + i as f32 / (nx - 1) as f32 * size.x;
                *v = field.displace(x, y, time);
            }
        });
        FieldGrid {
            origin: min,
            density: Vec2::new((nx - 1) as f32, (ny - 1) as f32) / size,
            nx,
            ny,
            values,
        }
    }

    /// Samples per axis.
    pub fn resolution(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Bilinear displacement at (x, y) (clamped to the grid's border samples).
    #[inline]
    pub fn at(&self, x: f32, y: f32) -> Vec2 {
        let axis = |v: f32, o: f32, density: f32, n: usize| {
            let p = ((v - o) * density).max(0.0).min((n - 1) as f32);
            let i = p as usize;
            (i, (i + 1).min(n - 1), p - i as f32)
        };
        let (x0, x1, fx) = axis(x, self.origin.x, self.density.x, self.nx);
        let (y0, y1, fy) = axis(y, self.origin.y, self.density.y, self.ny);
        let v = |i: usize, j: usize| self.values[j * self.nx + i];
        let top = v(x0, y0) + (v(x1, y0) - v(x0, y0)) * fx;
        let bot = v(x0, y1) + (v(x1, y1) - v(x0, y1)) * fx;
        top + (bot - top) * fy
    }
}
