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
        let (nx, ny) = nodes(field, size);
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
        bilinear(self.origin, self.density, self.nx, self.ny, x, y, |k| {
            self.values[k]
        })
    }
}

/// The grid's spacing: a quarter of the field's feature size, 16..=512 nodes per axis.
fn nodes(field: &dyn DisplacementField, size: Vec2) -> (usize, usize) {
    let spacing = (field.feature_size() / 4.0).max(1e-4);
    let n = |len: f32| ((len / spacing).ceil() as usize).clamp(16, 512);
    (n(size.x), n(size.y))
}

/// Reads node values through `node(j·nx + i)` bilinearly at (x, y), clamped to the border.
#[inline]
fn bilinear(
    origin: Vec2,
    density: Vec2,
    nx: usize,
    ny: usize,
    x: f32,
    y: f32,
    node: impl Fn(usize) -> Vec2,
) -> Vec2 {
    let axis = |v: f32, o: f32, density: f32, n: usize| {
        let p = ((v - o) * density).max(0.0).min((n - 1) as f32);
        let i = p as usize;
        (i, (i + 1).min(n - 1), p - i as f32)
    };
    let (x0, x1, fx) = axis(x, origin.x, density.x, nx);
    let (y0, y1, fy) = axis(y, origin.y, density.y, ny);
    let v = |i: usize, j: usize| node(j * nx + i);
    let (a, b, c, d) = (v(x0, y0), v(x1, y0), v(x0, y1), v(x1, y1));
    let top = a + (b - a) * fx;
    let bot = c + (d - c) * fx;
    top + (bot - top) * fy
}

/// The same grid as [`FieldGrid::sample`] (same nodes, same values, bit for bit), with
/// each node evaluated the first time a read needs it: a frame that sees part of a surface
/// pays for the nodes under its pixels only. Thread-safe; reads from several threads
/// evaluate each node once.
pub struct LazyFieldGrid<'a> {
    field: &'a dyn DisplacementField,
    time: f32,
    min: Vec2,
    size: Vec2,
    density: Vec2,
    nx: usize,
    ny: usize,
    values: Vec<std::sync::OnceLock<Vec2>>,
}

impl<'a> LazyFieldGrid<'a> {
    /// The grid of `field` over [min, max] at `time`; nothing is evaluated yet.
    pub fn new(field: &'a dyn DisplacementField, min: Vec2, max: Vec2, time: f32) -> Self {
        let size = (max - min).max(Vec2::splat(1e-6));
        let (nx, ny) = nodes(field, size);
        LazyFieldGrid {
            field,
            time,
            min,
            size,
            density: Vec2::new((nx - 1) as f32, (ny - 1) as f32) / size,
            nx,
            ny,
            values: (0..nx * ny).map(|_| std::sync::OnceLock::new()).collect(),
        }
    }

    fn node(&self, k: usize) -> Vec2 {
        *self.values[k].get_or_init(|| {
            let (i, j) = (k % self.nx, k / self.nx);
            let y = self.min.y + j as f32 / (self.ny - 1) as f32 * self.size.y;
            let x = self.min.x + i as f32 / (self.nx - 1) as f32 * self.size.x;
            self.field.displace(x, y, self.time)
        })
    }

    /// Bilinear displacement at (x, y), as [`FieldGrid::at`].
    #[inline]
    pub fn at(&self, x: f32, y: f32) -> Vec2 {
        bilinear(self.min, self.density, self.nx, self.ny, x, y, |k| {
            self.node(k)
        })
    }

    /// How many nodes have been evaluated so far.
    pub fn evaluated(&self) -> usize {
        self.values.iter().filter(|v| v.get().is_some()).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::animate::fields::{TurbulentWarp, Wind};

    #[test]
    fn the_lazy_grid_reads_the_eager_grid_bit_for_bit_evaluating_only_what_is_read() {
        let turb = TurbulentWarp::new(0.3, 2.0, 0.5, 7);
        let wind = Wind::new(0.5, 0.8, 0.5, 1);
        for f in [&turb as &dyn DisplacementField, &wind] {
            let (min, max) = (Vec2::new(-0.5, 0.0), Vec2::new(8.0, 6.0));
            let eager = FieldGrid::sample(f, min, max, 0.7);
            let lazy = LazyFieldGrid::new(f, min, max, 0.7);
            assert_eq!(lazy.evaluated(), 0);
            // A corner of the domain only, then outside it (clamped).
            for k in 0..400 {
                let (x, y) = (k as f32 * 0.0031, 1.0 + (k % 20) as f32 * 0.013);
                assert_eq!(eager.at(x, y), lazy.at(x, y));
            }
            assert_eq!(eager.at(-3.0, 9.0), lazy.at(-3.0, 9.0));
            let (nx, ny) = eager.resolution();
            let n = lazy.evaluated();
            assert!(n > 4 && n < nx * ny / 10, "{n} of {} nodes", nx * ny);
        }
    }
}
