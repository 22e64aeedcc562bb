//! 4D image quilting (after Efros and Freeman 2001) over whole view sets: the patch-based
//! alternative to De Bonet's sampling for light textures whose structure is longer than
//! a pixel's neighbourhood — fur's strands, which De Bonet's per-pixel draws cut into
//! grain (issue 15, `lumitex bench --repetition`).
//!
//! 1. The output's UV plane is covered by blocks on a grid of stride S (half the patch
//!    along each axis), each block reaching O = S/4 back over its left and upper
//!    neighbours; all
//!    toroidal, so the last block of a row or column also overlaps the first.
//! 2. Blocks are placed in raster order. A block's source is an offset into the input
//!    patch (every [`OFFSET_STEP`] texels, toroidal): the one whose samples best agree
//!    with what is already placed under it — the summed squared difference over every
//!    view (the views reduced to at most 4 × 4 in ST for the comparison) — drawn
//!    uniformly, by seed, among those within (1 + tolerance) of the best, leaving out
//!    the offsets that would continue a placed neighbour's source (the input is periodic:
//!    they match exactly and would rebuild it).
//! 3. Each overlap band is cut along its minimum-error path (dynamic programming on the
//!    error summed over views), the old samples kept on the far side of the cut. The cut
//!    is one for all views: every output UV position is one input UV position with its
//!    whole set of views, copied exactly.

use rayon::prelude::*;

use super::light::Volume;
use super::Sources;
use crate::lightfield::Counts;
use crate::rng::Rng;

/// Candidate block offsets are every this many texels of the input patch.
pub const OFFSET_STEP: usize = 4;
/// Purpose key of the block draws.
const QUILT: u64 = 0x57A_0003;

/// The block grid of a quilt: stride and overlap along u and v (texels).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Blocks {
    pub stride: (usize, usize),
    pub overlap: (usize, usize),
}

impl Blocks {
    /// Half the patch along each axis (its counts are even), a quarter of that
    /// overlapping (at least 1 texel); the output, whole patches, holds whole strides.
    pub fn for_patch(c: Counts) -> Blocks {
        let half = |n: u32| (n as usize / 2).max(1);
        let (su, sv) = (half(c.nu), half(c.nv));
        Blocks {
            stride: (su, sv),
            overlap: ((su / 4).max(1), (sv / 4).max(1)),
        }
    }
}

/// The source map of a quilt of `out` UV texels from a slab's
/// [`super::light::match_volume`] `m` (see
/// the module comment): for each output UV texel, its input UV texel.
pub(crate) fn quilt(
    m: &Volume,
    out: (usize, usize),
    blocks: Blocks,
    tolerance: f32,
    seed: u64,
) -> Sources {
    let [nu, nv, ..] = m.dims;
    let (w, h) = out;
    let Blocks {
        stride: (su, sv),
        overlap: (ou, ov),
    } = blocks;
    let (side_u, side_v) = (su + ou, sv + ov);
    let (nx, ny) = (w / su, h / sv);
    let mut src: Vec<Option<(u32, u32)>> = vec![None; w * h];
    // Each block's offset into the input, once placed.
    let mut chosen: Vec<Option<(usize, usize)>> = vec![None; nx * ny];
    let offsets: Vec<(usize, usize)> = (0..nv)
        .step_by(OFFSET_STEP)
        .flat_map(|y| (0..nu).step_by(OFFSET_STEP).map(move |x| (x, y)))
        .collect();
    for j in 0..ny {
        for i in 0..nx {
            // The block's region: side_u × side_v texels from (x0, y0), toroidal.
            let (x0, y0) = ((i * su + w - ou) % w, (j * sv + h - ov) % h);
            let at = |dx: usize, dy: usize| ((y0 + dy) % h) * w + (x0 + dx) % w;
            // Step 2: the offset whose samples agree best with what is placed.
            let placed: Vec<(usize, usize, (u32, u32))> = (0..side_v)
                .flat_map(|dy| (0..side_u).map(move |dx| (dx, dy)))
                .filter_map(|(dx, dy)| src[at(dx, dy)].map(|p| (dx, dy, p)))
                .collect();
            let errors: Vec<f64> = offsets
                .par_iter()
                .map(|&(ox, oy)| {
                    placed
                        .iter()
                        .map(|&(dx, dy, p)| {
                            m.distance2(p, (((ox + dx) % nu) as u32, ((oy + dy) % nv) as u32))
                        })
                        .sum()
                })
                .collect();
            // The input is periodic, so the block that continues a placed neighbour's
            // source matches it exactly and would rebuild the input: offsets within
            // S/4 of a neighbour's continuation are left out (all of them, if nothing
            // else remains).
            let mut continuations = Vec::new();
            let mut cont = |b: Option<(usize, usize)>, d: (isize, isize)| {
                if let Some((bx, by)) = b {
                    continuations.push((
                        (bx as isize + d.0).rem_euclid(nu as isize) as usize,
                        (by as isize + d.1).rem_euclid(nv as isize) as usize,
                    ));
                }
            };
            let (du, dv) = (su as isize, sv as isize);
            cont((i > 0).then(|| chosen[j * nx + i - 1]).flatten(), (du, 0));
            cont((j > 0).then(|| chosen[(j - 1) * nx + i]).flatten(), (0, dv));
            cont((i == nx - 1).then(|| chosen[j * nx]).flatten(), (-du, 0));
            cont((j == ny - 1).then(|| chosen[i]).flatten(), (0, -dv));
            let near = |a: usize, b: usize, n: usize, stride: usize| {
                let d = a.abs_diff(b);
                d.min(n - d) < (stride / 4).max(1)
            };
            let fresh = |k: usize| {
                let (ox, oy) = offsets[k];
                !continuations
                    .iter()
                    .any(|&(cx, cy)| near(ox, cx, nu, su) && near(oy, cy, nv, sv))
            };
            let mut pool: Vec<usize> = (0..offsets.len()).filter(|&k| fresh(k)).collect();
            if pool.is_empty() {
                pool = (0..offsets.len()).collect();
            }
            let best = pool
                .iter()
                .map(|&k| errors[k])
                .fold(f64::INFINITY, f64::min);
            let limit = best * (1.0 + f64::from(tolerance)) + 1e-9;
            let eligible: Vec<usize> = pool.into_iter().filter(|&k| errors[k] <= limit).collect();
            let mut rng = Rng::keyed(seed, QUILT, (j * nx + i) as u64);
            let (ox, oy) = offsets[eligible[rng.below(eligible.len() as u64) as usize]];
            chosen[j * nx + i] = Some((ox, oy));
            let new = |dx: usize, dy: usize| (((ox + dx) % nu) as u32, ((oy + dy) % nv) as u32);
            // Step 3: the cuts through the overlap bands that are placed: left and top,
            // and where the grid wraps, right (the last column) and bottom (the last row).
            let err =
                |dx: usize, dy: usize| src[at(dx, dy)].map_or(0.0, |p| m.distance2(p, new(dx, dy)));
            let mut keep = vec![false; side_u * side_v];
            // (The grid has at least two blocks each way: the output is at least a patch.)
            let bands = [
                (Band::Left, i > 0),
                (Band::Top, j > 0),
                (Band::Right, i == nx - 1),
                (Band::Bottom, j == ny - 1),
            ];
            for (band, on) in bands {
                if on {
                    band.cut((side_u, side_v), (ou, ov), &err, &mut keep);
                }
            }
            for dy in 0..side_v {
                for dx in 0..side_u {
                    let k = at(dx, dy);
                    if src[k].is_none() || !keep[dy * side_u + dx] {
                        src[k] = Some(new(dx, dy));
                    }
                }
            }
        }
    }
    src.into_iter()
        .map(|p| p.expect("the blocks cover the output"))
        .collect()
}

/// An overlap band of a block.
#[derive(Clone, Copy, Debug)]
enum Band {
    Left,
    Right,
    Top,
    Bottom,
}

impl Band {
    /// Marks in `keep` (side_u × side_v, row-major) the texels on the old side of the
    /// minimum-error path through this band (overlap_u or overlap_v texels wide) of
    /// errors `err(dx, dy)`.
    fn cut(
        self,
        (side_u, side_v): (usize, usize),
        (ou, ov): (usize, usize),
        err: &dyn Fn(usize, usize) -> f64,
        keep: &mut [bool],
    ) {
        // In band coordinates: `a` across the band (0 … o, 0 at the old side's edge),
        // `b` along it (0 … side).
        let (o, side) = match self {
            Band::Left | Band::Right => (ou, side_v),
            Band::Top | Band::Bottom => (ov, side_u),
        };
        let texel = |a: usize, b: usize| match self {
            Band::Left => (a, b),
            Band::Right => (side_u - 1 - a, b),
            Band::Top => (b, a),
            Band::Bottom => (b, side_v - 1 - a),
        };
        // Dynamic programming: cost[b][a] = err + the least of the three above.
        let mut cost = vec![0f64; side * o];
        for b in 0..side {
            for a in 0..o {
                let (x, y) = texel(a, b);
                let prev = if b == 0 {
                    0.0
                } else {
                    (a.saturating_sub(1)..=(a + 1).min(o - 1))
                        .map(|p| cost[(b - 1) * o + p])
                        .fold(f64::INFINITY, f64::min)
                };
                cost[b * o + a] = err(x, y) + prev;
            }
        }
        // Back along the path: texels before the path's a keep the old sample.
        let mut a = (0..o)
            .min_by(|&p, &q| cost[(side - 1) * o + p].total_cmp(&cost[(side - 1) * o + q]))
            .unwrap_or(0);
        for b in (0..side).rev() {
            for k in 0..a {
                let (x, y) = texel(k, b);
                keep[y * side_u + x] = true;
            }
            if b > 0 {
                a = (a.saturating_sub(1)..=(a + 1).min(o - 1))
                    .min_by(|&p, &q| cost[(b - 1) * o + p].total_cmp(&cost[(b - 1) * o + q]))
                    .unwrap_or(a);
            }
        }
    }
}

impl Volume {
    /// The squared difference of UV texels `p` and `q` over every view and channel.
    #[inline]
    pub(crate) fn distance2(&self, p: (u32, u32), q: (u32, u32)) -> f64 {
        let [nu, nv, ns, nt] = self.dims;
        let plane = nu * nv;
        let (ip, iq) = (
            p.1 as usize * nu + p.0 as usize,
            q.1 as usize * nu + q.0 as usize,
        );
        let mut sum = 0f32;
        for v in 0..ns * nt {
            let d = self.data[v * plane + ip] - self.data[v * plane + iq];
            sum += d.length_squared();
        }
        f64::from(sum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::{LightField, Slab};
    use crate::synth::light::tests::plane_field;
    use crate::synth::{synthesize_field, LightSynthesis, Method};

    fn quilt_of(lf: &LightField, tiles: [u32; 2], seed: u64) -> LightField {
        let r = LightSynthesis {
            tiles,
            threshold: 0.1,
            seed,
            method: Method::Quilt,
        };
        synthesize_field(lf, &r).unwrap().0
    }

    #[test]
    fn every_quilted_texel_is_an_input_texel_with_all_its_views() {
        let lf = plane_field(32, 4, 0.1, 3);
        let out = quilt_of(&lf, [2, 3], 1);
        let (a, b) = (&lf.slabs[0], &out.slabs[0]);
        assert_eq!(b.counts(), Counts::new(64, 96, 4, 4));
        let views = |s: &Slab, u: u32, v: u32| -> Vec<[u8; 4]> {
            (0..16).map(|q| s.get(u, v, q % 4, q / 4)).collect()
        };
        let input: std::collections::HashSet<Vec<[u8; 4]>> =
            (0..32 * 32).map(|i| views(a, i % 32, i / 32)).collect();
        for v in 0..96 {
            for u in 0..64 {
                assert!(input.contains(&views(b, u, v)), "texel ({u}, {v})");
            }
        }
    }

    #[test]
    fn a_quilt_is_deterministic_rearranged_and_joins_across_its_wrap() {
        let lf = plane_field(32, 4, 0.05, 4);
        let out = quilt_of(&lf, [3, 3], 5);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert!(
            one.install(|| quilt_of(&lf, [3, 3], 5)) == out,
            "one thread and many differ"
        );
        assert!(quilt_of(&lf, [3, 3], 6) != out, "another seed rearranges");
        let (a, s) = (&lf.slabs[0], &out.slabs[0]);
        let repeated = (0..32 * 32).any(|i| {
            let (du, dv) = (i % 32, i / 32);
            (0..96).all(|v| {
                (0..96).all(|u| s.get(u, v, 0, 0) == a.get((u + du) % 32, (v + dv) % 32, 0, 0))
            })
        });
        assert!(!repeated, "the quilt is the input repeated");
        // The cuts lie in the overlap bands (O = 4 texels before every 16th column): the
        // mean step across the wrap's band is like the interior bands', within 35 %.
        let col_step = |u0: u32| -> f64 {
            let mut sum = 0f64;
            for q in 0..16 {
                for v in 0..96 {
                    let (x, y) = (
                        s.get(u0, v, q % 4, q / 4),
                        s.get((u0 + 1) % 96, v, q % 4, q / 4),
                    );
                    sum += (0..3)
                        .map(|k| (x[k] as f64 - y[k] as f64).abs())
                        .sum::<f64>();
                }
            }
            sum
        };
        let band = |end: u32| (end - 5..end).map(col_step).sum::<f64>();
        let interior = (1..6).map(|k| band(16 * k)).sum::<f64>() / 5.0;
        let wrap = band(96);
        assert!(
            wrap < interior * 1.35,
            "wrap band {wrap} vs interior {interior}"
        );
    }

    #[test]
    fn a_patch_that_is_not_square_quilts_too() {
        // 24 × 16 texels: strides 12 and 8, every output texel covered by some block.
        let g = crate::author::capture::hemisphere_texture_geometry(0.5, 0.5);
        let c = Counts::new(24, 16, 2, 2);
        let mut r = Rng::keyed(1, 2, 3);
        let samples = (0..c.len())
            .map(|_| {
                [
                    r.below(256) as u8,
                    r.below(256) as u8,
                    r.below(256) as u8,
                    255,
                ]
            })
            .collect();
        let lf = LightField::new(vec![Slab::from_samples(g, c, samples).unwrap()]);
        assert_eq!(
            Blocks::for_patch(c),
            Blocks {
                stride: (12, 8),
                overlap: (3, 2)
            }
        );
        let out = quilt_of(&lf, [3, 2], 1);
        assert_eq!(out.slabs[0].counts(), Counts::new(72, 32, 2, 2));
    }
}
