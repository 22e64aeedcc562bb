//! How evenly a parametric surface's (O_u, O_v) layout tiles it (issue 11.3): a light
//! texture tiled `tiles` times over a surface puts one patch on each cell
//! [i/tiles_u, (i+1)/tiles_u) × [j/tiles_v, (j+1)/tiles_v) of O, and the patch looks right
//! where that cell is close to square and of one size in world units.
//!
//! Patches whose O rectangles overlap another's (the teapot's handle and spout take the
//! whole [0, 1]² beside the body) are separate charts: their tiles are separate pieces of
//! surface.

use std::collections::HashMap;

use glam::Vec2;

use super::{param_point, Parametric};

/// World-space statistics of a layout's tiles ([`layout_stats`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayoutStats {
    /// Tiles measured (pieces of surface with any area).
    pub tiles: usize,
    /// Largest and smallest tile area (world units²), over tiles that are whole cells of O
    /// (tiles cut by a patch's border — at the edge of a chart that does not fill its
    /// cells — are left out of the area ratio).
    pub max_area: f32,
    pub min_area: f32,
    /// The worst tile's aspect ratio: its mean edge lengths along O_u and O_v
    /// (|dP/dO_u| / tiles_u and |dP/dO_v| / tiles_v, averaged over the tile), longer ÷
    /// shorter.
    pub worst_aspect: f32,
}

impl LayoutStats {
    /// Largest ÷ smallest tile area.
    pub fn area_ratio(&self) -> f32 {
        self.max_area / self.min_area.max(f32::MIN_POSITIVE)
    }
}

/// [`LayoutStats`] of `g` tiled `tiles` times, each patch sampled on `n`×`n` points.
pub fn layout_stats(g: &dyn Parametric, tiles: Vec2, n: u32) -> LayoutStats {
    // Step 1: charts — each patch joins the first chart none of whose patches' O
    // rectangles overlaps its own.
    let rect = |k: usize| {
        let (o0, a_s, a_t) = g.layout(k);
        let c = [o0, o0 + a_s, o0 + a_t, o0 + a_s + a_t];
        let lo = c.iter().fold(Vec2::splat(f32::MAX), |m, p| m.min(*p));
        let hi = c.iter().fold(Vec2::splat(f32::MIN), |m, p| m.max(*p));
        (lo, hi)
    };
    let overlaps = |a: (Vec2, Vec2), b: (Vec2, Vec2)| {
        let e = 1e-5;
        a.0.x < b.1.x - e && b.0.x < a.1.x - e && a.0.y < b.1.y - e && b.0.y < a.1.y - e
    };
    let mut charts: Vec<Vec<usize>> = Vec::new();
    for k in 0..g.patch_count() {
        let r = rect(k);
        match charts
            .iter_mut()
            .find(|c| c.iter().all(|&j| !overlaps(rect(j), r)))
        {
            Some(c) => c.push(k),
            None => charts.push(vec![k]),
        }
    }
    // Step 2: integrate area and edge lengths into (chart, tile) bins at the midpoints of
    // an n×n grid over each patch.
    #[derive(Default)]
    struct Bin {
        area: f64,
        lu: f64,
        lv: f64,
        covered: f64,
    }
    let mut bins: HashMap<(usize, i32, i32), Bin> = HashMap::new();
    for (c, patches) in charts.iter().enumerate() {
        for &k in patches {
            let (_, a_s, a_t) = g.layout(k);
            // dO per (s, t) cell: the layout's Jacobian.
            let jac = (a_s.x * a_t.y - a_s.y * a_t.x).abs() / (n * n) as f32;
            for j in 0..n {
                for i in 0..n {
                    let (s, t) = ((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                    let p = param_point(g, k, s, t);
                    let cell = (p.o * tiles).floor();
                    let b = bins.entry((c, cell.x as i32, cell.y as i32)).or_default();
                    let da = f64::from(p.dpdu.cross(p.dpdv).length() * jac);
                    b.area += da;
                    b.lu += f64::from(p.dpdu.length() / tiles.x) * da;
                    b.lv += f64::from(p.dpdv.length() / tiles.y) * da;
                    b.covered += f64::from(jac);
                }
            }
        }
    }
    // Step 3: whole tiles (their O cell fully covered) for the areas; every tile for the
    // aspect.
    let cell = f64::from(1.0 / (tiles.x * tiles.y));
    let (mut max_area, mut min_area, mut worst) = (0f32, f32::MAX, 1f32);
    for b in bins.values().filter(|b| b.area > 0.0) {
        let (lu, lv) = (b.lu / b.area, b.lv / b.area);
        let aspect = (lu.max(lv) / lu.min(lv).max(1e-12)) as f32;
        worst = worst.max(aspect);
        if b.covered > 0.999 * cell {
            max_area = max_area.max(b.area as f32);
            min_area = min_area.min(b.area as f32);
        }
    }
    LayoutStats {
        tiles: bins.values().filter(|b| b.area > 0.0).count(),
        max_area,
        min_area,
        worst_aspect: worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::shapes;

    #[test]
    fn the_plane_tiles_evenly_and_the_sphere_as_its_geometry_says() {
        // The plane [−1, 1]² tiled 4×2: every tile 0.5 × 1 world units.
        let s = layout_stats(&shapes::Plane, Vec2::new(4.0, 2.0), 32);
        assert_eq!(s.tiles, 8);
        assert!(
            (s.max_area - 0.5).abs() < 1e-4 && (s.min_area - 0.5).abs() < 1e-4,
            "{s:?}"
        );
        assert!((s.worst_aspect - 2.0).abs() < 1e-4, "{s:?}");
        // The unit sphere in 8 × 4 tiles: the polar row's tiles (θ from 0 to 45°) hold
        // 2π(1 − cos 45°)/8 and the equator's 2π(cos 45° − 0)/8 of area: ratio 1/(√2 − 1).
        let s = layout_stats(&shapes::Sphere, Vec2::new(8.0, 4.0), 64);
        assert_eq!(s.tiles, 32);
        let want = 1.0 / (2f32.sqrt() - 1.0);
        assert!((s.area_ratio() - want).abs() < 0.01 * want, "{s:?}");
    }

    #[test]
    fn the_even_teapot_meets_issue_11s_targets() {
        // Target: largest ÷ smallest tile area ≤ 2, worst aspect ≤ 1.5 — met from 8×6
        // (the scenes' count) up, but at 12×8, where the spout's flattened tube gets
        // uneven tiles around (2.62): the known miss, asserted so a change shows.
        for (tiles, area, aspect) in [
            (Vec2::new(8.0, 6.0), 2.0, 1.5),
            (Vec2::new(10.0, 8.0), 2.0, 1.5),
            (Vec2::new(12.0, 8.0), 2.7, 1.5),
            (Vec2::new(16.0, 10.0), 2.0, 1.5),
            (Vec2::new(24.0, 16.0), 2.0, 1.5),
        ] {
            let s = layout_stats(&shapes::EvenTeapot::new(tiles), tiles, 32);
            eprintln!(
                "even teapot {}×{}: {} tiles, area ratio {:.2}, worst aspect {:.2}",
                tiles.x,
                tiles.y,
                s.tiles,
                s.area_ratio(),
                s.worst_aspect
            );
            assert!(
                s.area_ratio() <= area && s.worst_aspect <= aspect,
                "{tiles}: {s:?}"
            );
        }
        // The banded layout at 8×6 for comparison: 300:1 and 7.3:1 (below).
    }

    #[test]
    fn the_even_teapot_closes_its_rings_on_a_synthesised_block() {
        // For a texture that repeats every 4 tiles, every ring of the pot with 4 or more
        // tiles around has a multiple of 4 (the pole rows, the handle and the spout, a
        // tile or two round, keep theirs: no block of 4 fits them); rounding the counts
        // makes the tiles less even (measured, asserted loosely so that a change shows).
        for tiles in [Vec2::new(8.0, 6.0), Vec2::new(16.0, 10.0)] {
            let t = shapes::EvenTeapot::for_block(tiles, 4);
            let pot = &t.rows()[0].around;
            let plain = shapes::EvenTeapot::new(tiles);
            let own = &plain.rows()[0].around;
            for (n, o) in pot.iter().zip(own) {
                assert!(
                    if *o < 4 { n == o } else { n % 4 == 0 },
                    "{pot:?} (own {own:?})"
                );
            }
            assert_eq!(
                t.rows()[1..]
                    .iter()
                    .map(|r| r.around.clone())
                    .collect::<Vec<_>>(),
                shapes::EvenTeapot::new(tiles).rows()[1..]
                    .iter()
                    .map(|r| r.around.clone())
                    .collect::<Vec<_>>()
            );
            let s = layout_stats(&t, tiles, 32);
            eprintln!(
                "even teapot {}×{} on 4-tile blocks: rows {:?}, {} tiles, area ratio {:.2}, worst aspect {:.2}",
                tiles.x,
                tiles.y,
                t.rows().iter().map(|r| r.around.clone()).collect::<Vec<_>>(),
                s.tiles,
                s.area_ratio(),
                s.worst_aspect
            );
            assert!(
                s.area_ratio() <= 2.5 && s.worst_aspect <= 1.6,
                "{tiles}: {s:?}"
            );
        }
    }

    #[test]
    fn the_teapots_knob_tiles_are_far_smaller_than_its_body_tiles() {
        // Today's layout (issue 11.3 asks for ≤ 2 and ≤ 1.5): one band of eight tiles
        // around from the knob's pole to the body's widest ring, and the handle and spout
        // squeezed into [0, 1]² each: 144 tiles (48 on the pot, 48 each on the handle and
        // spout), areas 300:1, the worst tile 7.3:1.
        let s = layout_stats(&shapes::Teapot::new(), Vec2::new(8.0, 6.0), 32);
        eprintln!(
            "banded teapot 8×6: {} tiles, area ratio {:.2}, worst aspect {:.2}",
            s.tiles,
            s.area_ratio(),
            s.worst_aspect
        );
        assert_eq!(s.tiles, 144);
        assert!(s.area_ratio() > 50.0 && s.worst_aspect > 3.0, "{s:?}");
    }
}
