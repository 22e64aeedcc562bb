//! Even tiles over tubes of bicubic patches (issue 11.3), the layout of the teapot.
//!
//! A *tube* is a sequence of rings of patches, each patch with s along the tube and t
//! around it: the teapot's profile from the knob's pole to the bottom's centre, its
//! handle, its spout. Its light texture tiles are laid out by arc length:
//!
//! 1. `rows` rows of equal arc length down the tube (the arc length along a ring is the
//!    mean over its columns);
//! 2. in row r as many tiles around, n_r ≥ 1, as bring their width (the row's
//!    area-weighted mean circumference ÷ n_r) closest, in ratio, to the target width;
//! 3. patches are split exactly (de Casteljau) at the rows' boundaries and into pieces
//!    of at most a quarter row, so that an affine layout per piece follows the arc length:
//!    O_v·tiles_v = arc length ÷ row length, O_u·tiles_u = offset + n_r·(column + t) ÷
//!    columns.
//!
//! Rows with different n_r meet along a ring where O_u jumps (tile corners do not line
//! up there, like bricks). At a pole (the knob's top, the bottom's centre) the first row is
//! a fan of n_r tiles meeting at the pole: the texture pinches to the pole over that
//! one row — an area of a few tiles, seen only from straight above or below.

use glam::{Vec2, Vec3};

use super::bezier::BicubicPatch;

/// Rings of patches, s along the tube and t around it, consecutive rings meeting at
/// s = 1 → s = 0 and the columns of a ring at t = 1 → t = 0 (in order around).
pub struct Tube {
    pub rings: Vec<Vec<BicubicPatch>>,
    /// Each ring's arc length along at s = i/ALONG (measured once, [`Tube::new`]).
    arcs: Vec<Vec<f32>>,
}

/// A piece of a patch laid out affinely: O = o0 + s·a_s + t·a_t.
#[derive(Clone, Copy, Debug)]
pub struct Piece {
    pub patch: BicubicPatch,
    pub o0: Vec2,
    pub a_s: Vec2,
    pub a_t: Vec2,
    /// Tessellation steps (s, t).
    pub res: (u32, u32),
    /// Which tube, and the arc length along it at the piece's s = 0 and s = 1 as a
    /// fraction of the tube's length, counted in the direction O_v grows.
    pub tube: usize,
    pub along: (f32, f32),
}

/// What a tube was laid out as.
#[derive(Clone, Debug)]
pub struct TubeRows {
    /// Tiles around each row, first row first (in O_v order).
    pub around: Vec<i32>,
    /// Length along the tube and the O_u offset of its tiles (in tiles).
    pub length: f32,
    pub offset: i32,
    /// The worst row's [`tile_cost`].
    pub cost: f32,
}

/// Samples per ring along s for its arc length, and per column around for circumference.
const ALONG: usize = 64;
const AROUND: usize = 16;

/// Arc length along a ring at s = i/ALONG (mean over columns and four lines per column).
fn ring_arc(ring: &[BicubicPatch]) -> Vec<f32> {
    let mut a = vec![0.0f32; ALONG + 1];
    let lines = [0.125f32, 0.375, 0.625, 0.875];
    for i in 1..=ALONG {
        let (s0, s1) = ((i - 1) as f32 / ALONG as f32, i as f32 / ALONG as f32);
        let mut d = 0.0;
        for p in ring {
            for &t in &lines {
                d += (p.eval(s1, t).0 - p.eval(s0, t).0).length();
            }
        }
        a[i] = a[i - 1] + d / (ring.len() * lines.len()) as f32;
    }
    a
}

/// The ring's circumference at s.
pub fn circumference(ring: &[BicubicPatch], s: f32) -> f32 {
    ring.iter()
        .map(|p| {
            (0..AROUND)
                .map(|j| {
                    let (t0, t1) = (j as f32 / AROUND as f32, (j + 1) as f32 / AROUND as f32);
                    (p.eval(s, t1).0 - p.eval(s, t0).0).length()
                })
                .sum::<f32>()
        })
        .sum()
}

/// s where the tabulated arc length `arc` reaches `a` (linear between samples).
fn s_at(arc: &[f32], a: f32) -> f32 {
    let i = arc.partition_point(|&x| x < a).clamp(1, ALONG);
    let (a0, a1) = (arc[i - 1], arc[i]);
    let f = if a1 > a0 { (a - a0) / (a1 - a0) } else { 0.0 };
    ((i - 1) as f32 + f.clamp(0.0, 1.0)) / ALONG as f32
}

/// The arc length at s from the table.
fn arc_at(arc: &[f32], s: f32) -> f32 {
    let x = (s * ALONG as f32).clamp(0.0, ALONG as f32);
    let i = (x.floor() as usize).min(ALONG - 1);
    arc[i] + (arc[i + 1] - arc[i]) * (x - i as f32)
}

/// The count n ≥ 1 of tiles around a row `h` long, of area-weighted mean circumference
/// `circ` and area `area`, that keeps its tiles closest to a square `width` on a side (the
/// smallest [`tile_cost`]), among the multiples of `multiple` (≥ 1: a texture that
/// repeats every `multiple` tiles then closes round the row without a seam) — unless the
/// row's own best count is below `multiple`, which it keeps.
pub fn count_around(circ: f32, h: f32, area: f32, width: f32, multiple: i32) -> i32 {
    let cost = |n: i32| tile_cost(circ / n as f32, h, area / n as f32, width);
    let lo = ((circ / width).max(0.0).floor() as i32).max(1);
    if multiple > 1 {
        // A ring too small for one block keeps its own count (and one seam where it
        // closes) rather than tiles `multiple` times too thin.
        let own = count_around(circ, h, area, width, 1);
        if own < multiple {
            return own;
        }
    }
    let m = multiple.max(1);
    // Multiples k·m from below lo − 1 to above lo + 2 (m = 1: lo − 1 … lo + 2).
    let first = ((lo - 1).max(1) / m).max(1);
    let last = ((lo + 2 + m - 1) / m).max(first);
    (first..=last)
        .map(|k| k * m)
        .min_by(|&a, &b| cost(a).total_cmp(&cost(b)))
        .unwrap_or(m)
}

/// How far a tile of mean width `w` (area-weighted), height `h` and area `area` is from
/// a square `width` on a side: the worst of |ln(w ÷ h)| and |ln(area ÷ width²)|.
pub fn tile_cost(w: f32, h: f32, area: f32, width: f32) -> f32 {
    (w / h).ln().abs().max((area / (width * width)).ln().abs())
}

impl Tube {
    /// A tube of `rings` (see [`Tube`]).
    pub fn new(rings: Vec<Vec<BicubicPatch>>) -> Tube {
        let arcs = rings.iter().map(|r| ring_arc(r)).collect();
        Tube { rings, arcs }
    }

    /// Its length along (the rings' mean arc lengths summed).
    pub fn length(&self) -> f32 {
        self.arcs.iter().map(|a| a[ALONG]).sum()
    }

    /// Lays the tube out in `rows` rows of tiles about `width` wide, with the layout's
    /// tile counts `tiles` (O·tiles = tile coordinates), its tiles around starting at
    /// `offset` (tiles) in O_u, each row's count a multiple of `around` ([`count_around`]);
    /// `flip_v` runs O_v from the tube's end to its start.
    #[allow(clippy::too_many_arguments)]
    pub fn lay_out(
        &self,
        tube: usize,
        rows: usize,
        width: f32,
        tiles: Vec2,
        offset: i32,
        around: i32,
        flip_v: bool,
    ) -> (Vec<Piece>, TubeRows) {
        let arcs = &self.arcs;
        let length = self.length();
        let rows = rows.max(1);
        let h = length / rows as f32;
        // Step 1: every ring's pieces as (ring, s0, s1, arc at s0, arc at s1), cut at row
        // boundaries and at most h/4 long.
        let mut cuts = Vec::new();
        let mut start = 0.0f32;
        for (k, arc) in arcs.iter().enumerate() {
            let end = start + arc[ALONG];
            let mut marks = vec![start];
            for r in 1..rows {
                let b = r as f32 * h;
                if b > start + 1e-6 && b < end - 1e-6 {
                    marks.push(b);
                }
            }
            marks.push(end);
            for w in marks.windows(2) {
                let m = ((w[1] - w[0]) / (0.25 * h)).ceil().max(1.0) as usize;
                for i in 0..m {
                    let a0 = w[0] + (w[1] - w[0]) * i as f32 / m as f32;
                    let a1 = w[0] + (w[1] - w[0]) * (i + 1) as f32 / m as f32;
                    let (s0, s1) = (s_at(arc, a0 - start), s_at(arc, a1 - start));
                    if s1 > s0 {
                        cuts.push((k, s0, s1, a0, a1));
                    }
                }
            }
            start = end;
        }
        // Step 2: each row's circumference, area-weighted (∫C² ÷ ∫C along the row: the
        // mean width of its tiles over their area, times n_r), and its tiles around.
        let (mut c1, mut c2) = (vec![0.0f32; rows], vec![0.0f32; rows]);
        for &(k, s0, s1, a0, a1) in &cuts {
            let r = ((0.5 * (a0 + a1) / h) as usize).min(rows - 1);
            for i in 0..4 {
                let f = (i as f32 + 0.5) / 4.0;
                let c = circumference(&self.rings[k], s0 + (s1 - s0) * f);
                c1[r] += c * (a1 - a0) / 4.0;
                c2[r] += c * c * (a1 - a0) / 4.0;
            }
        }
        let circ = |r: usize| c2[r] / c1[r].max(1e-12);
        let mut around: Vec<i32> = (0..rows)
            .map(|r| count_around(circ(r), h, c1[r], width, around))
            .collect();
        let cost = (0..rows)
            .map(|r| {
                let n = around[r] as f32;
                tile_cost(circ(r) / n, h, c1[r] / n, width)
            })
            .fold(0f32, f32::max);
        // Step 3: the pieces' affine layouts.
        let mut pieces = Vec::new();
        for &(k, s0, s1, a0, a1) in &cuts {
            let r = ((0.5 * (a0 + a1) / h) as usize).min(rows - 1);
            let n = around[r] as f32;
            let cols = self.rings[k].len() as f32;
            // O_v·tiles_v = position in rows, from the start (or the end when flipped).
            let (v0, v1) = if flip_v {
                ((length - a0) / h, (length - a1) / h)
            } else {
                (a0 / h, a1 / h)
            };
            for (c, p) in self.rings[k].iter().enumerate() {
                let steps_s = ((12.0 * (s1 - s0)).ceil() as u32).max(2);
                pieces.push(Piece {
                    patch: p.restricted_s(s0, s1),
                    o0: Vec2::new(
                        (offset as f32 + n * c as f32 / cols) / tiles.x,
                        v0 / tiles.y,
                    ),
                    a_s: Vec2::new(0.0, (v1 - v0) / tiles.y),
                    a_t: Vec2::new(n / cols / tiles.x, 0.0),
                    res: (steps_s, 10),
                    tube,
                    along: (v0 / rows as f32, v1 / rows as f32),
                });
            }
        }
        if flip_v {
            around.reverse();
        }
        (
            pieces,
            TubeRows {
                around,
                length,
                offset,
                cost,
            },
        )
    }

    /// A point of ring `k` at s on its first column's t = 0 line, and the arc length
    /// there from the tube's start (for profiles sampled along the tube).
    pub fn profile(&self, k: usize, s: f32) -> (Vec3, f32) {
        let before: f32 = self.arcs[..k].iter().map(|a| a[ALONG]).sum();
        (
            self.rings[k][0].eval(s, 0.0).0,
            before + arc_at(&self.arcs[k], s),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cylinder of radius `r` and height `len` as one ring of four patches (a Bezier
    /// quarter circle each), s along +y.
    fn cylinder(r: f32, len: f32, rings: usize) -> Tube {
        let k = 0.552_284_8 * r;
        let quarter = |q: usize| {
            let rot = move |v: Vec3| {
                let a = q as f32 * std::f32::consts::FRAC_PI_2;
                let (s, c) = a.sin_cos();
                Vec3::new(v.x * c - v.z * s, v.y, v.x * s + v.z * c)
            };
            let arc = [
                Vec3::new(r, 0.0, 0.0),
                Vec3::new(r, 0.0, k),
                Vec3::new(k, 0.0, r),
                Vec3::new(0.0, 0.0, r),
            ];
            move |y0: f32, y1: f32| {
                let mut cp = [[Vec3::ZERO; 4]; 4];
                for (i, row) in cp.iter_mut().enumerate() {
                    let y = y0 + (y1 - y0) * i as f32 / 3.0;
                    for (j, c) in row.iter_mut().enumerate() {
                        *c = rot(arc[j] + Vec3::Y * y);
                    }
                }
                BicubicPatch { cp }
            }
        };
        Tube::new(
            (0..rings)
                .map(|i| {
                    let (y0, y1) = (
                        len * i as f32 / rings as f32,
                        len * (i + 1) as f32 / rings as f32,
                    );
                    (0..4).map(|q| quarter(q)(y0, y1)).collect()
                })
                .collect(),
        )
    }

    #[test]
    fn a_cylinder_gets_square_tiles_in_rows_of_equal_length() {
        // Circumference 2π·1, length 6: 6 rows of height 1 and 6 tiles of ~1.05 around.
        let tube = cylinder(1.0, 6.0, 2);
        assert!((tube.length() - 6.0).abs() < 1e-3);
        let tiles = Vec2::new(6.0, 6.0);
        let (pieces, rows) = tube.lay_out(0, 6, 1.0, tiles, 0, 1, false);
        assert_eq!(rows.around, vec![6; 6]);
        // Every piece lies in one row, the rows' O_v ranges tile [0, 1] without gaps,
        // and the pieces' ends are exactly the arc length (y on a cylinder).
        for p in &pieces {
            let (v0, v1) = (p.o0.y * 6.0, (p.o0.y + p.a_s.y) * 6.0);
            assert!(v0.floor() == (v1 - 1e-4).floor(), "{v0} {v1}");
            for s in [0.0, 1.0] {
                let y = p.patch.eval(s, 0.3).0.y;
                let v = (p.o0.y + p.a_s.y * s) * 6.0;
                assert!((y - v).abs() < 2e-3, "{y} {v}");
            }
        }
        // Flipped: O_v runs from the top.
        let (pieces, _) = tube.lay_out(0, 6, 1.0, tiles, 0, 1, true);
        let p = &pieces[0];
        assert!((p.o0.y * 6.0 - 6.0).abs() < 1e-4 && p.a_s.y < 0.0);
    }

    #[test]
    fn tile_counts_follow_the_circumference_in_ratio() {
        // A cylinder's rows as tall as the target: the ratio decides (√2 between 1 and
        // 2 tiles).
        let ring = |c: f32| count_around(c, 1.0, c, 1.0, 1);
        assert_eq!(ring(0.1), 1);
        assert_eq!(ring(1.4), 1);
        assert_eq!(ring(1.42), 2);
        assert_eq!(ring(6.2), 6);
        assert_eq!(ring(6.6), 7);
        // A row twice as tall as the target: the area counts as much as the shape.
        assert_eq!(count_around(4.0, 2.0, 8.0, 1.0, 1), 4);
        // Multiples only: 9 around becomes 8 (or 12), never 9; 2 around stays 2.
        for m in [2, 3, 4] {
            let n = count_around(9.0, 1.0, 9.0, 1.0, m);
            assert!(n % m == 0 && (n - 9).abs() <= m, "{m}: {n}");
        }
        assert_eq!(count_around(2.0, 1.0, 2.0, 1.0, 4), 2);
    }
}
