//! Short rays through the shell found by walking its triangles instead of traversing its
//! BVH (thesis 4.4's silhouette heights). A silhouette ray's chord through the fur is
//! measured by rays cast up from points inside the fur to the shell just above them
//! ([`super::Shell::hit_within`]); the shell triangle such a ray meets lies a few
//! triangles from one already known — the chord's entry, or the hit of a parallel ray
//! beside it. The walk starts there, crosses the ray with the current triangle's plane,
//! and steps across the edge the crossing lies beyond (point location by walking, as in
//! a Delaunay mesh), until the crossing lies inside the triangle.
//!
//! The triangle test is obvhs's own (the BVH's), operation for operation, so a walk that
//! ends on the triangle the BVH would report gives its `t` to the bit. A walk that leaves
//! the mesh (a border, an edge of more than two triangles), goes back on itself, runs
//! out of steps, or ends with its `t` outside the ray's span gives up, and the caller
//! asks the BVH.

use glam::{Vec3, Vec3A};

use crate::lightfield::Ray;

/// No triangle across this edge.
const NONE: u32 = u32::MAX;

/// Most triangles one walk visits before it gives up.
pub const MAX_STEPS: usize = 24;

/// A triangle mesh's triangles (in its own order) and, per triangle, the triangle across
/// each edge — across the edge opposite corner k (`NONE` at a border).
pub(crate) struct Walk {
    tris: Vec<obvhs::triangle::Triangle>,
    across: Vec<[u32; 3]>,
}

/// Where a walk ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Walked {
    /// The ray crosses triangle `tri` at `t`, within its span.
    Hit(f32, usize),
    /// No answer: the BVH decides.
    Lost,
}

impl Walk {
    /// The walk over triangles `triangles` of the shell at `positions`, their adjacency
    /// from `weld` (the inner surface's positions: vertices of different patches at the
    /// same point are one vertex; the shell's may be apart where the normals differ).
    pub(crate) fn new(positions: &[Vec3], weld: &[Vec3], triangles: &[[u32; 3]]) -> Walk {
        let across = across_edges(triangles, &welded(weld));
        let tris = triangles
            .iter()
            .map(|t| {
                let [v0, v1, v2] = t.map(|i| Vec3A::from(positions[i as usize]));
                obvhs::triangle::Triangle { v0, v1, v2 }
            })
            .collect();
        Walk { tris, across }
    }

    /// The triangle across edge `k` (opposite corner k) of triangle `tri`, if any.
    #[cfg(test)]
    pub(crate) fn across(&self, tri: usize, k: usize) -> Option<usize> {
        let n = self.across.get(tri)?[k];
        (n != NONE).then_some(n as usize)
    }

    /// Where `ray` crosses the mesh within (tmin, tmax), walking from triangle `start`.
    pub(crate) fn closest_from(&self, ray: &Ray, start: usize, tmin: f32, tmax: f32) -> Walked {
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir + Vec3::ZERO));
        let (mut tri, mut prev) = (start, NONE as usize);
        for _ in 0..MAX_STEPS {
            let Some(tr) = self.tris.get(tri) else {
                return Walked::Lost;
            };
            // obvhs's `Triangle::intersect`, its operations in its order: u weighs v1,
            // v weighs v2 and w = 1 − u − v weighs v0.
            let e1 = tr.v0 - tr.v1;
            let e2 = tr.v2 - tr.v0;
            let n = e1.cross(e2);
            let c = tr.v0 - o;
            let r = d.cross(c);
            let inv_det = 1.0 / n.dot(d);
            let u = r.dot(e2) * inv_det;
            let v = r.dot(e1) * inv_det;
            let w = 1.0 - u - v;
            if !(inv_det != 0.0 && inv_det.is_finite() && u.is_finite() && v.is_finite()) {
                return Walked::Lost;
            }
            let inside = (u.to_bits() | v.to_bits() | w.to_bits()) & 0x8000_0000 == 0;
            if inside {
                let t = n.dot(c) * inv_det;
                return if t >= tmin && t <= tmax {
                    Walked::Hit(t, tri)
                } else {
                    Walked::Lost
                };
            }
            // Across the edge opposite the most negative weight's corner; where that leads
            // back, across the other negative one's.
            let weights = [w, u, v];
            let mut order = [0usize, 1, 2];
            order.sort_by(|&a, &b| weights[a].total_cmp(&weights[b]));
            let mut next = self.across[tri][order[0]];
            if next as usize == prev && weights[order[1]] < 0.0 {
                next = self.across[tri][order[1]];
            }
            if next == NONE || next as usize == prev {
                return Walked::Lost;
            }
            (prev, tri) = (tri, next as usize);
        }
        Walked::Lost
    }
}

/// One id per welded position of `weld`: a vertex takes the id of an earlier one within
/// `eps` (1e-5 of the bounds: patches evaluate their shared edges with different
/// rounding), else its own index. Found in cells of side 64·eps (each a list in index
/// order, through `next`), a vertex looking into the neighbouring cells only along the
/// axes where it lies within eps of their side.
fn welded(weld: &[Vec3]) -> Vec<u32> {
    use std::collections::HashMap;
    const SIDE: f32 = 64.0;
    let (lo, hi) = super::bounds(weld);
    let eps = 1e-5 * (hi - lo).max_element().max(1e-12);
    let side = SIDE * eps;
    // Per cell its first and last vertex; per vertex the next one in its cell.
    let mut cells: HashMap<glam::IVec3, (u32, u32)> = HashMap::with_capacity(weld.len());
    let mut next = vec![NONE; weld.len()];
    let mut vertex: Vec<u32> = Vec::with_capacity(weld.len());
    // The neighbouring cells a point at fraction `f` of its cell's side may reach (with
    // a margin for the rounding of f).
    let near = 1.01 / SIDE;
    let reach = |f: f32| -> std::ops::RangeInclusive<i32> {
        match (f < near, f > 1.0 - near) {
            (true, _) => -1..=0,
            (_, true) => 0..=1,
            _ => 0..=0,
        }
    };
    for (i, p) in weld.iter().enumerate() {
        let f = *p / side;
        let c = f.floor();
        let (fr, c) = (f - c, c.as_ivec3());
        let mut id = None;
        'find: for dz in reach(fr.z) {
            for dy in reach(fr.y) {
                for dx in reach(fr.x) {
                    let Some(&(mut j, _)) = cells.get(&(c + glam::IVec3::new(dx, dy, dz))) else {
                        continue;
                    };
                    while j != NONE {
                        if (weld[j as usize] - *p).length() <= eps {
                            id = Some(vertex[j as usize]);
                            break 'find;
                        }
                        j = next[j as usize];
                    }
                }
            }
        }
        vertex.push(id.unwrap_or(i as u32));
        match cells.get_mut(&c) {
            Some(cell) => {
                next[cell.1 as usize] = i as u32;
                cell.1 = i as u32;
            }
            None => {
                cells.insert(c, (i as u32, i as u32));
            }
        }
    }
    vertex
}

/// Per triangle, the triangle across the edge opposite each corner: the other triangle
/// of an edge (its ends' welded ids `vertex`) that exactly two triangles have, else
/// `NONE`. The half-edges are sorted by their ends, so each edge's lie together.
fn across_edges(triangles: &[[u32; 3]], vertex: &[u32]) -> Vec<[u32; 3]> {
    let mut half: Vec<(u64, u32)> = Vec::with_capacity(3 * triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        let w = tri.map(|i| vertex[i as usize]);
        for k in 0..3 {
            let (a, b) = (w[(k + 1) % 3], w[(k + 2) % 3]);
            if a != b {
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                half.push((key, (3 * t + k) as u32));
            }
        }
    }
    half.sort_unstable();
    let mut across = vec![[NONE; 3]; triangles.len()];
    for edge in half.chunk_by(|x, y| x.0 == y.0) {
        if let [(_, x), (_, y)] = edge {
            let (tx, kx, ty, ky) = (x / 3, x % 3, y / 3, y % 3);
            across[tx as usize][kx as usize] = ty;
            across[ty as usize][ky as usize] = tx;
        }
    }
    across
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A grid of `n`×`n` squares (two triangles each) on z = height(x, y), x, y ∈ [0, 1],
    /// every patch row of squares with its own vertices (as the tessellation's patches).
    fn sheet(n: usize, height: impl Fn(f32, f32) -> f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        let mut tris = Vec::new();
        for row in 0..n {
            // Own vertices per row: rows y = row/n and (row + 1)/n.
            let base = p.len() as u32;
            for j in 0..2 {
                for i in 0..=n {
                    let (x, y) = (i as f32 / n as f32, (row + j) as f32 / n as f32);
                    p.push(Vec3::new(x, y, height(x, y)));
                }
            }
            let at = |i: usize, j: usize| base + (j * (n + 1) + i) as u32;
            for i in 0..n {
                tris.push([at(i, 0), at(i + 1, 0), at(i + 1, 1)]);
                tris.push([at(i, 0), at(i + 1, 1), at(i, 1)]);
            }
        }
        (p, tris)
    }

    fn bvh_closest(
        tris: &[obvhs::triangle::Triangle],
        ray: &Ray,
        tmin: f32,
        tmax: f32,
    ) -> Option<(f32, usize)> {
        let r = obvhs::ray::Ray::new(
            Vec3A::from(ray.origin),
            Vec3A::from(ray.dir + Vec3::ZERO),
            tmin,
            tmax,
        );
        tris.iter()
            .enumerate()
            .map(|(k, t)| (t.intersect(&r), k))
            .filter(|x| x.0.is_finite())
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The adjacency as first written (cells of side eps, all 27 around each vertex, one
    /// map entry per edge): what [`welded`] and [`across_edges`] must give.
    fn reference_across(weld: &[Vec3], triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
        use std::collections::HashMap;
        let (lo, hi) = super::super::bounds(weld);
        let eps = 1e-5 * (hi - lo).max_element().max(1e-12);
        let cell = |p: Vec3| (p / eps).floor().as_ivec3();
        let mut cells: HashMap<glam::IVec3, Vec<u32>> = HashMap::new();
        let mut vertex: Vec<u32> = Vec::new();
        for (i, p) in weld.iter().enumerate() {
            let c = cell(*p);
            let mut id = None;
            'find: for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(list) = cells.get(&(c + glam::IVec3::new(dx, dy, dz))) else {
                            continue;
                        };
                        if let Some(&j) = list
                            .iter()
                            .find(|&&j| (weld[j as usize] - *p).length() <= eps)
                        {
                            id = Some(vertex[j as usize]);
                            break 'find;
                        }
                    }
                }
            }
            vertex.push(id.unwrap_or(i as u32));
            cells.entry(c).or_default().push(i as u32);
        }
        let mut edges: HashMap<(u32, u32), ([u32; 2], u8)> = HashMap::new();
        for (t, tri) in triangles.iter().enumerate() {
            let w = tri.map(|i| vertex[i as usize]);
            for k in 0..3 {
                let (a, b) = (w[(k + 1) % 3], w[(k + 2) % 3]);
                if a == b {
                    continue;
                }
                let e = edges.entry((a.min(b), a.max(b))).or_insert(([NONE; 2], 0));
                if (e.1 as usize) < 2 {
                    e.0[e.1 as usize] = t as u32;
                }
                e.1 = e.1.saturating_add(1);
            }
        }
        triangles
            .iter()
            .enumerate()
            .map(|(t, tri)| {
                let w = tri.map(|i| vertex[i as usize]);
                std::array::from_fn(|k| {
                    let (a, b) = (w[(k + 1) % 3], w[(k + 2) % 3]);
                    match edges.get(&(a.min(b), a.max(b))) {
                        Some(&([x, y], 2)) if x == t as u32 => y,
                        Some(&([x, y], 2)) if y == t as u32 => x,
                        _ => NONE,
                    }
                })
            })
            .collect()
    }

    #[test]
    fn adjacency_is_the_exhaustive_welds_on_every_built_in_surface() {
        let mut borders = Vec::new();
        for name in ["teapot", "sphere", "hat", "torus", "sheet", "plane"] {
            let s = crate::surface::Surface::named(name).unwrap();
            let (pos, tris) = s.tessellation();
            let across = across_edges(tris, &welded(pos));
            assert_eq!(across, reference_across(pos, tris), "{name}");
            borders.push(across.iter().flatten().filter(|&&n| n == NONE).count());
        }
        // The closed surfaces (sphere, torus) have no border left between their patches,
        // poles and seams included; the open ones keep their rims (measured: teapot 240
        // edges, hat 96, sheet 128, plane 4).
        assert_eq!((borders[1], borders[3]), (0, 0), "{borders:?}");
        assert!(borders
            .iter()
            .enumerate()
            .all(|(k, &b)| (b > 0) != [1, 3].contains(&k)));
    }

    #[test]
    fn adjacency_crosses_rows_of_separate_vertices_and_stops_at_the_border() {
        let (p, tris) = sheet(4, |_, _| 0.0);
        let w = Walk::new(&p, &p, &tris);
        // Triangle 1 of row 0 ([at(0,0), at(1,1), at(0,1)]): its edge opposite corner 0
        // (at(1,1)–at(0,1), the row's top) leads into row 1 though row 1 has its own
        // vertices there; its edge opposite corner 1 (x = 0) is the border.
        let up = w.across(1, 0).expect("the row above");
        assert!(
            tris[up].iter().all(|&i| p[i as usize].y >= 0.25 - 1e-6),
            "{up}"
        );
        assert_eq!(w.across(1, 1), None);
        // Every interior edge is shared both ways.
        for t in 0..tris.len() {
            for k in 0..3 {
                if let Some(n) = w.across(t, k) {
                    assert!((0..3).any(|j| w.across(n, j) == Some(t)), "{t} {k} {n}");
                }
            }
        }
    }

    #[test]
    fn walk_gives_the_bvh_triangle_test_hit_to_the_bit() {
        // A wavy sheet; rays from below, slightly tilted, each walked from the triangle
        // above a point up to two squares away.
        let (p, tris) = sheet(12, |x, y| 0.05 * (6.0 * x).sin() * (5.0 * y).cos());
        let w = Walk::new(&p, &p, &tris);
        let mut rng = Rng::keyed(7, 0, 0);
        let (mut hits, mut lost) = (0, 0);
        for _ in 0..2000 {
            let (x, y) = (0.05 + 0.9 * rng.next_f32(), 0.05 + 0.9 * rng.next_f32());
            let dir = Vec3::new(
                0.3 * (rng.next_f32() - 0.5),
                0.3 * (rng.next_f32() - 0.5),
                1.0,
            );
            let ray = Ray::new(Vec3::new(x, y, -0.2), dir);
            let (sx, sy) = (
                x + 0.3 * (rng.next_f32() - 0.5),
                y + 0.3 * (rng.next_f32() - 0.5),
            );
            let below = Ray::new(
                Vec3::new(sx.clamp(0.01, 0.99), sy.clamp(0.02, 0.98), -1.0),
                Vec3::Z,
            );
            let start = bvh_closest(&w.tris, &below, 0.0, 10.0).expect("a start").1;
            let exact = bvh_closest(&w.tris, &ray, 1e-6, 10.0).expect("the sheet");
            match w.closest_from(&ray, start, 1e-6, 10.0) {
                Walked::Hit(t, tri) => {
                    hits += 1;
                    assert_eq!(t.to_bits(), exact.0.to_bits(), "{ray:?} from {start}");
                    // The same triangle, or one of equal t (the ray through an edge).
                    assert!(tri == exact.1 || t == exact.0);
                }
                Walked::Lost => lost += 1,
            }
        }
        // Walks from nearby arrive (they give up only through a vertex, on a tie).
        assert!(hits >= 1990, "{hits} hits, {lost} lost");
    }

    #[test]
    fn walk_gives_up_off_the_mesh_and_outside_the_span() {
        let (p, tris) = sheet(6, |_, _| 0.0);
        let w = Walk::new(&p, &p, &tris);
        // Beside the sheet: the walk reaches the border and stops.
        let off = Ray::new(Vec3::new(1.5, 0.5, -1.0), Vec3::Z);
        assert_eq!(w.closest_from(&off, 0, 1e-6, 10.0), Walked::Lost);
        // Crossing at t = 1, beyond the span asked.
        let up = Ray::new(Vec3::new(0.51, 0.52, -1.0), Vec3::Z);
        assert_eq!(w.closest_from(&up, 0, 1e-6, 0.5), Walked::Lost);
        assert!(matches!(w.closest_from(&up, 0, 1e-6, 2.0), Walked::Hit(t, _) if t == 1.0));
        // A ray along the sheet's plane: no crossing to walk to.
        let flat = Ray::new(Vec3::new(0.5, 0.5, 0.0), Vec3::X);
        assert_eq!(w.closest_from(&flat, 0, 1e-6, 10.0), Walked::Lost);
    }
}
