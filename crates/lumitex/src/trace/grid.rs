//! A uniform grid over a scene's primitives, marched front to back along a ray
//! (Amanatides & Woo 1987): the acceleration structure for authoring light textures.
//!
//! A capture ray through translucent fur composites only the first few hairs it meets
//! before it is opaque, and a shadow ray stops as soon as the light is blocked; the BVH's
//! any-hit traversal visits every primitive along the whole ray first (at the grazing ST
//! cameras of a hemisphere slab, a ray crosses several periods of the patch sideways:
//! hundreds of hairs, of which a handful are composited). Marching cell by cell in ray
//! order lets both stop early. The grid only culls: every primitive it hands out is
//! intersected with the same [`super::Shape::intersect_t`] as through the BVH, so the hits
//! are the same numbers ([`super::Scene::with_grid`]).

use std::cell::RefCell;

use glam::Vec3;

use super::{Mesh, Primitive, Shape};

/// Cells per primitive the grid aims at (a few primitives per cell: fewer wastes steps,
/// more wastes intersection tests).
const CELLS_PER_PRIMITIVE: f32 = 16.0;
/// Most cells along one axis, and in all.
const MAX_AXIS: u32 = 1024;
const MAX_CELLS: u64 = 1 << 24;

/// An inclusive box of cells, first and last cell per axis.
type CellRange = ([u32; 3], [u32; 3]);

/// Primitive ids per cell over a box, in compressed rows: cell c holds
/// `ids[first[c]..first[c + 1]]`, in primitive order.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    lo: Vec3,
    hi: Vec3,
    cell: Vec3,
    n: [u32; 3],
    first: Vec<u32>,
    ids: Vec<u32>,
}

impl Grid {
    /// The grid over `bounds` (the scene's box) of every primitive, `None` when there is
    /// nothing to hold.
    pub(crate) fn build(
        prims: &[Primitive],
        meshes: &[Mesh],
        bounds: (Vec3, Vec3),
    ) -> Option<Grid> {
        let (lo, hi) = bounds;
        if prims.is_empty() || !(lo.cmple(hi).all() && (hi - lo).is_finite()) {
            return None;
        }
        // Step 1: the resolution — cubic cells of the volume per cell the target count
        // gives, at least one cell on a flat axis.
        let ext = (hi - lo).max(Vec3::splat(1e-6));
        let target = (prims.len() as f32 * CELLS_PER_PRIMITIVE).min(MAX_CELLS as f32);
        let h = (ext.x * ext.y * ext.z / target)
            .cbrt()
            .max(ext.max_element() / MAX_AXIS as f32);
        let n = ext
            .to_array()
            .map(|e| ((e / h).ceil() as u32).clamp(1, MAX_AXIS));
        let cell = ext / Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32);
        let grid = Grid {
            lo,
            hi: lo + ext,
            cell,
            n,
            first: Vec::new(),
            ids: Vec::new(),
        };
        // Step 2: count, then fill, each primitive into the cells it can meet.
        let ranges: Vec<Vec<CellRange>> = prims
            .iter()
            .map(|p| grid.ranges(&p.shape, meshes))
            .collect();
        let cells = (n[0] * n[1] * n[2]) as usize;
        let (first, ids) = super::compressed_rows(cells, usize::MAX, |rows| {
            grid.each_cell(&ranges, |c, id| rows.put(c, id))
        })?;
        Some(Grid { first, ids, ..grid })
    }

    /// The boxes of cells a shape can meet: its bounds, padded; a cone (a hair, a grass
    /// blade) layer by layer of cells along z — the piece of its axis within the layer,
    /// grown by its radius — so a tilted hair is not entered in every cell of its box.
    fn ranges(&self, shape: &Shape, meshes: &[Mesh]) -> Vec<CellRange> {
        let pad = self.cell * 1e-3;
        let (lo, hi) = shape.bounds(meshes);
        let whole = (self.cell_of(lo - pad), self.cell_of(hi + pad));
        let Shape::Cone(c) = shape else {
            return vec![whole];
        };
        let r = Vec3::splat(c.r0.max(c.r1)) + pad;
        let (a, b) = (c.base, c.top());
        (whole.0[2]..=whole.1[2])
            .map(|z| {
                // The axis's part with z within the layer grown by r (the surface lies
                // within r of the axis).
                let z0 = self.lo.z + z as f32 * self.cell.z - r.z;
                let z1 = z0 + self.cell.z + 2.0 * r.z;
                let (mut f0, mut f1) = (0.0f32, 1.0f32);
                let dz = b.z - a.z;
                if dz.abs() > 1e-12 {
                    let (g0, g1) = ((z0 - a.z) / dz, (z1 - a.z) / dz);
                    f0 = f0.max(g0.min(g1));
                    f1 = f1.min(g0.max(g1));
                }
                let (p, q) = (a.lerp(b, f0.min(f1)), a.lerp(b, f1.max(f0)));
                let (mut x0, mut x1) = (self.cell_of(p.min(q) - r), self.cell_of(p.max(q) + r));
                for i in 0..2 {
                    x0[i] = x0[i].max(whole.0[i]);
                    x1[i] = x1[i].min(whole.1[i]);
                }
                x0[2] = z;
                x1[2] = z;
                (x0, x1)
            })
            .collect()
    }

    /// The cell holding `p`, clamped into the grid.
    fn cell_of(&self, p: Vec3) -> [u32; 3] {
        let f = (p - self.lo) / self.cell;
        [0, 1, 2].map(|i| (f[i].max(0.0) as u32).min(self.n[i] - 1))
    }

    fn index(&self, c: [u32; 3]) -> usize {
        ((c[2] * self.n[1] + c[1]) * self.n[0] + c[0]) as usize
    }

    /// Calls `f(cell, primitive)` for every cell of every primitive's range, primitives
    /// in order.
    fn each_cell(&self, ranges: &[Vec<CellRange>], mut f: impl FnMut(usize, u32)) {
        for (id, boxes) in ranges.iter().enumerate() {
            for (a, b) in boxes {
                for z in a[2]..=b[2] {
                    for y in a[1]..=b[1] {
                        for x in a[0]..=b[0] {
                            f(self.index([x, y, z]), id as u32);
                        }
                    }
                }
            }
        }
    }

    /// The cells the ray `o + t·d`, t ∈ (tmin, tmax), passes through, nearest first:
    /// `visit(primitives, t_exit)` gets each cell's primitives and the ray parameter where
    /// it leaves the cell (the last one: where it leaves the grid or reaches `tmax`), and
    /// returns whether to go on.
    pub(crate) fn march(
        &self,
        o: Vec3,
        d: Vec3,
        tmin: f32,
        tmax: f32,
        mut visit: impl FnMut(&[u32], f32) -> bool,
    ) {
        // Step 1: clip the ray to the grid's box (an axis the ray runs parallel to
        // clips nothing, or everything when the origin is outside the slab).
        let (mut t0, mut t1) = (tmin, tmax);
        for i in 0..3 {
            if d[i] == 0.0 {
                if o[i] < self.lo[i] || o[i] > self.hi[i] {
                    return;
                }
                continue;
            }
            let inv = 1.0 / d[i];
            let (a, b) = ((self.lo[i] - o[i]) * inv, (self.hi[i] - o[i]) * inv);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        if t0.is_nan() || t1.is_nan() || t0 > t1 {
            return;
        }
        // Step 2: the first cell, and where the ray crosses each axis's next boundary.
        let mut c = self.cell_of(o + d * t0);
        let mut step = [0i32; 3];
        let mut next = [f32::INFINITY; 3];
        let mut delta = [f32::INFINITY; 3];
        for i in 0..3 {
            if d[i] > 0.0 {
                step[i] = 1;
                next[i] = (self.lo[i] + (c[i] + 1) as f32 * self.cell[i] - o[i]) / d[i];
                delta[i] = self.cell[i] / d[i];
            } else if d[i] < 0.0 {
                step[i] = -1;
                next[i] = (self.lo[i] + c[i] as f32 * self.cell[i] - o[i]) / d[i];
                delta[i] = -self.cell[i] / d[i];
            }
        }
        // Step 3: walk, one cell at a time, along the axis whose boundary comes first.
        loop {
            let axis = if next[0] <= next[1] && next[0] <= next[2] {
                0
            } else if next[1] <= next[2] {
                1
            } else {
                2
            };
            let exit = next[axis].min(t1);
            let k = self.index(c);
            let ids = &self.ids[self.first[k] as usize..self.first[k + 1] as usize];
            if !visit(ids, exit) || next[axis] >= t1 {
                return;
            }
            let ci = c[axis] as i32 + step[axis];
            if ci < 0 || ci >= self.n[axis] as i32 {
                return;
            }
            c[axis] = ci as u32;
            next[axis] += delta[axis];
        }
    }
}

/// Which primitives one ray has tested already (a primitive spans several cells): a
/// stamp per primitive, the ray's number when it was tested.
#[derive(Default)]
pub(crate) struct Mailbox {
    stamp: Vec<u32>,
    ray: u32,
}

impl Mailbox {
    /// Starts a new ray over `n` primitives.
    pub(crate) fn next_ray(&mut self, n: usize) {
        if self.stamp.len() != n || self.ray == u32::MAX {
            self.stamp.clear();
            self.stamp.resize(n, 0);
            self.ray = 0;
        }
        self.ray += 1;
    }
    /// Whether this ray meets primitive `id` for the first time (and marks it).
    #[inline]
    pub(crate) fn first_visit(&mut self, id: u32) -> bool {
        let s = &mut self.stamp[id as usize];
        let first = *s != self.ray;
        *s = self.ray;
        first
    }
}

thread_local! {
    /// Each thread's mailboxes: camera rays, and the shadow rays cast while a camera
    /// ray's march is paused at a layer.
    pub(crate) static CAMERA: RefCell<(Mailbox, Vec<(f32, u32)>)> = RefCell::default();
    pub(crate) static SHADOW: RefCell<Mailbox> = RefCell::default();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::{Cone, SceneBuilder, Shape};

    /// Random cones (hairs of every tilt) over a floor quad.
    fn hairs(n: usize) -> SceneBuilder {
        let mut b = SceneBuilder::default();
        let m = b.material(crate::trace::Material::matte(Vec3::ONE));
        let mut rng = crate::rng::Rng::keyed(3, 0, 0);
        let mut r = || rng.next_f32();
        for i in 0..n {
            let base = Vec3::new(r() * 4.0, r() * 4.0, 0.0);
            let top = base + Vec3::new(r() - 0.5, r() - 0.5, r() * 0.8);
            let cone = Cone::new(base, top, 0.02 + 0.05 * r(), 0.01 * r(), false);
            b.add(Shape::Cone(cone), m, i as u32);
        }
        b.add(
            Shape::Quad {
                origin: Vec3::new(-0.5, -0.5, 0.0),
                edge_a: Vec3::X * 5.0,
                edge_b: Vec3::Y * 5.0,
            },
            m,
            u32::MAX,
        );
        b
    }

    #[test]
    fn a_march_visits_cells_in_order_and_meets_every_primitive_the_ray_hits() {
        let scene = hairs(300).build();
        let grid = Grid::build(&scene.prims, &scene.meshes, scene.bounds).unwrap();
        let mut rng = crate::rng::Rng::keyed(4, 0, 0);
        for _ in 0..500 {
            let o = Vec3::new(rng.next_f32() * 6.0 - 1.0, rng.next_f32() * 6.0 - 1.0, 3.0);
            let d =
                Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, -rng.next_f32()).normalize();
            let mut exits = Vec::new();
            let mut seen = std::collections::BTreeSet::new();
            grid.march(o, d, 0.0, f32::INFINITY, |ids, exit| {
                exits.push(exit);
                seen.extend(ids.iter().copied());
                true
            });
            assert!(exits.windows(2).all(|w| w[0] <= w[1]), "{exits:?}");
            for (id, p) in scene.prims.iter().enumerate() {
                let t = p.shape.intersect_t(&scene.meshes, o, d, 0.0, f32::INFINITY);
                if t.is_finite() {
                    assert!(
                        seen.contains(&(id as u32)),
                        "primitive {id} hit at {t} unseen"
                    );
                    // ... and in a cell the ray is in at t (or an earlier one).
                    assert!(t <= *exits.last().unwrap() * 1.0001);
                }
            }
        }
    }

    #[test]
    fn the_mailbox_reports_each_primitive_once_per_ray() {
        let mut m = Mailbox::default();
        m.next_ray(4);
        assert!(m.first_visit(2) && !m.first_visit(2) && m.first_visit(1));
        m.next_ray(4);
        assert!(m.first_visit(2));
        m.next_ray(9);
        assert!(m.first_visit(8) && !m.first_visit(8));
    }

    #[test]
    fn the_fur_patch_marched_gives_every_hit_in_order_as_testing_every_primitive_does() {
        use crate::author::capture;
        use crate::trace::testing::{every_hit, fur_patch};
        let c = crate::lightfield::Counts::new(16, 16, 8, 8);
        let (g, patch) = fur_patch(c);
        let scene = patch.build().with_grid();
        let mut rng = crate::rng::Rng::keyed(5, 0, 0);
        let mut hits = 0;
        for _ in 0..400 {
            let (s, t) = ((rng.next_f32() * 8.0) as u32, (rng.next_f32() * 8.0) as u32);
            let (u, v) = (
                (rng.next_f32() * 16.0) as u32,
                (rng.next_f32() * 16.0) as u32,
            );
            let (ray, every) = every_hit(&scene, &capture::sample_ray(&g, c, u, v, s, t));
            let mut marched = Vec::new();
            assert!(scene.march_hits(&ray, &mut |t, id| {
                marched.push((t, id));
                true
            }));
            assert_eq!(marched, every, "{ray:?}");
            hits += every.len();
            // Stopping early hands out a prefix.
            let mut first = Vec::new();
            scene.march_hits(&ray, &mut |t, id| {
                first.push((t, id));
                first.len() < 3
            });
            assert_eq!(first[..], every[..every.len().min(3)]);
        }
        assert!(hits > 400 * 3, "rays met {hits} surfaces");
    }
}
