//! The primitives one parallel camera can see, binned over its image (the coherent
//! traversal of an ST camera's rays, issue 14): a light texture's camera at infinity
//! (a hemisphere or infinite ST plane, thesis 4.1) casts all its rays along one
//! direction, each through one point of the UV plane. Projected along that direction, a
//! hair is a short strip of the UV plane, so the camera's primitives can be sorted by
//! depth once and dropped into 2D bins over the patch; a ray then walks its bin's list,
//! nearest first, and stops where it is opaque — no cell-by-cell march, no mailbox, no
//! per-ray sort of everything behind.
//!
//! Two tests keep the walk short: each bin lists a hair only where its strip, tapered as
//! the cone is, can reach the bin, and a ray checks its distance to the hair's projected
//! axis against the radius there before the cone's own intersection.
//!
//! Like the grid, the bins only cull: every primitive a ray gets is intersected exactly
//! as [`super::Shape::intersect_t`] does on the same ray (a cone's direction-only terms
//! computed once per camera, the same arithmetic), and hits are handed out in the same
//! (t, primitive) order as [`super::Scene::hits_along`] sorts them, so radiance is the
//! same to the bit ([`super::Scene::radiance_in`]).

use glam::{Vec2, Vec3};

use super::shape::ConeAlong;
use super::{Cone, Mesh, Primitive, Shape};
use crate::lightfield::{Plane, Ray};

/// Rays walked together through one bin ([`ParallelView::hits_packet`]): one SSE
/// register of silhouette tests.
pub(crate) const LANES: usize = 4;

/// Slack, in scene units, by which footprints are grown and depth bounds lowered so the
/// rounding of projected coordinates and of t never culls a hit or hands one out early
/// (the fur's hairs are 1e-2 wide; the rounding is ~1e-6).
const SLACK: f32 = 1e-4;

/// Most entries (primitive per bin) one view holds, 128 MiB of them: a camera whose
/// lists would not fit is traced through the grid instead (the grazing cameras of the
/// 256×256×32×32 fur hold a few million).
const MAX_ENTRIES: usize = 1 << 25;

/// The camera-visible primitives of a scene seen along one direction through a window of
/// a plane, sorted nearest first and binned over the window ([`super::Scene::parallel_view`]).
#[derive(Clone, Debug)]
pub struct ParallelView {
    /// The direction the rays run, exactly as the rays carry it.
    dir: Vec3,
    /// Unit `dir`.
    unit: Vec3,
    /// The image plane across the rays: a point x is at (e1·x, e2·x), the same all
    /// along a ray.
    e1: Vec3,
    e2: Vec3,
    /// The bins: square, of side `cell`, `n` of them from `lo`.
    lo: Vec2,
    cell: f32,
    n: [u32; 2],
    /// The primitives, nearest first (by their least depth along `unit`), and beside
    /// each its shape when it is a cone, with the terms of its intersection that only
    /// depend on `dir` (so a ray reads the cones it tests in order, not from the scene).
    cands: Vec<Candidate>,
    shapes: Vec<Local>,
    /// Bin k holds `entries[first[k]..first[k + 1]]`, indices into `cands`, ascending.
    first: Vec<u32>,
    entries: Vec<u32>,
}

impl ParallelView {
    /// Builds the view of `prims` (camera-visible ones only) for rays along `dir` that
    /// cross `plane` (finite) at coordinates within `window`, binned so that a bin holds
    /// about `per_bin` of `samples[0]`×`samples[1]` points spread evenly over the window
    /// (a capture's UV samples).
    /// `None` when the rays run parallel to the plane, the window is empty or the lists
    /// would exceed [`MAX_ENTRIES`].
    pub(crate) fn build(
        prims: &[Primitive],
        meshes: &[Mesh],
        dir: Vec3,
        plane: &Plane,
        window: (Vec2, Vec2),
        samples: [u32; 2],
        per_bin: f32,
    ) -> Option<ParallelView> {
        let normal = plane.normal();
        let unit = dir.normalize_or_zero();
        let facing = normal.normalize_or_zero().dot(unit).abs();
        if plane.at_infinity()
            || facing.is_nan()
            || facing <= 1e-6
            || !(window.0.cmple(window.1).all() && (window.1 - window.0).is_finite())
        {
            return None;
        }
        // Step 1: the image plane across the rays (orthonormal e1, e2 ⟂ dir), and the
        // window's corners seen in it: the box the bins cover, and a bin's side, such
        // that the window's parallelogram holds about `per_bin` rays per bin.
        let (e1, e2) = unit.any_orthonormal_pair();
        let mut view = ParallelView {
            dir,
            unit,
            e1,
            e2,
            lo: Vec2::ZERO,
            cell: 1.0,
            n: [1, 1],
            cands: Vec::new(),
            shapes: Vec::new(),
            first: Vec::new(),
            entries: Vec::new(),
        };
        let corner = |a: f32, b: f32| view.coords(plane.point(a, b));
        let (w0, w1) = window;
        let c = [
            corner(w0.x, w0.y),
            corner(w1.x, w0.y),
            corner(w0.x, w1.y),
            corner(w1.x, w1.y),
        ];
        let lo = c[0].min(c[1]).min(c[2]).min(c[3]);
        let hi = c[0].max(c[1]).max(c[2]).max(c[3]);
        let area = (c[1] - c[0]).perp_dot(c[2] - c[0]).abs();
        let rays = (samples[0].max(1) as f32) * (samples[1].max(1) as f32);
        let mut cell = (area * per_bin.max(1e-3) / rays).sqrt();
        let ext = (hi - lo).max(Vec2::splat(1e-12));
        // At most 4 bins per ray over the box, and 4096 along an axis.
        let most = (4.0 * rays).min((1u32 << 24) as f32);
        cell = cell
            .max((ext.x * ext.y / most).sqrt())
            .max(ext.max_element() / 4096.0);
        if !(cell.is_finite() && cell > 0.0) {
            return None;
        }
        view.lo = lo;
        view.cell = cell;
        view.n = [
            ((ext.x / cell).ceil() as u32).clamp(1, 4096),
            ((ext.y / cell).ceil() as u32).clamp(1, 4096),
        ];
        let hi = lo + Vec2::new(view.n[0] as f32, view.n[1] as f32) * cell;
        // Step 2: each camera-visible primitive's footprint and its least depth; those
        // whose footprint misses the bins' box are dropped.
        let mut seen: Vec<(f32, u32, Footprint)> = prims
            .iter()
            .enumerate()
            .filter(|(_, p)| p.camera)
            .filter_map(|(id, p)| {
                let f = view.footprint(&p.shape, meshes);
                let r = f.r0.max(f.r1);
                let (a, b) = (f.p.min(f.q) - r, f.p.max(f.q) + r);
                let inside =
                    a.is_finite() && b.is_finite() && a.cmple(hi).all() && b.cmpge(lo).all();
                inside.then(|| (view.least_depth(&p.shape, meshes) - SLACK, id as u32, f))
            })
            .collect();
        // Step 3: nearest first (ties by primitive), then count and fill the bins.
        seen.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let bins = (view.n[0] as usize) * (view.n[1] as usize);
        let (first, entries) = super::compressed_rows(bins, MAX_ENTRIES, |rows| {
            for (i, (_, _, f)) in seen.iter().enumerate() {
                view.each_bin(f, |k| rows.put(k, i as u32));
            }
        })?;
        view.cands = seen
            .iter()
            .map(|&(key, id, f)| Candidate::new(key, id, &f))
            .collect();
        view.shapes = seen
            .iter()
            .map(|&(_, id, _)| match prims[id as usize].shape {
                Shape::Cone(c) => Local::Cone(c, c.along(dir)),
                _ => Local::Scene,
            })
            .collect();
        view.first = first;
        view.entries = entries;
        Some(view)
    }

    fn coords(&self, x: Vec3) -> Vec2 {
        Vec2::new(self.e1.dot(x), self.e2.dot(x))
    }

    /// The bin a ray (of this view's direction) falls in, `None` outside the window.
    fn bin_of(&self, ray: &Ray) -> Option<usize> {
        let f = (self.coords(ray.origin) - self.lo) / self.cell;
        let (x, y) = (super::floor(f.x), super::floor(f.y));
        if !(x >= 0.0 && y >= 0.0 && x < self.n[0] as f32 && y < self.n[1] as f32) {
            return None;
        }
        Some((y as u32 * self.n[0] + x as u32) as usize)
    }

    /// Where a shape lies in the image plane, as a segment grown by a radius (a cone: its
    /// axis, grown by its radius; any other shape: the box of its bounding box's
    /// corners), grown by [`SLACK`].
    fn footprint(&self, shape: &Shape, meshes: &[Mesh]) -> Footprint {
        match shape {
            Shape::Cone(c) => {
                Footprint::cone(self.coords(c.base), self.coords(c.top()), c.r0, c.r1)
            }
            _ => {
                let (lo, hi) = shape.bounds(meshes);
                let (mut a, mut b) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
                for i in 0..8 {
                    let x = Vec3::new(
                        if i & 1 == 0 { lo.x } else { hi.x },
                        if i & 2 == 0 { lo.y } else { hi.y },
                        if i & 4 == 0 { lo.z } else { hi.z },
                    );
                    let c = self.coords(x);
                    a = a.min(c);
                    b = b.max(c);
                }
                let half = (b - a) * 0.5 + Vec2::splat(SLACK);
                Footprint {
                    p: (a + b) * 0.5,
                    q: (a + b) * 0.5,
                    r0: half,
                    r1: half,
                    round: false,
                }
            }
        }
    }

    /// The least depth (along the unit direction) of any point of a shape.
    fn least_depth(&self, shape: &Shape, meshes: &[Mesh]) -> f32 {
        match shape {
            Shape::Cone(c) => self.unit.dot(c.base).min(self.unit.dot(c.top())) - c.r0.max(c.r1),
            _ => {
                let (lo, hi) = shape.bounds(meshes);
                let u = self.unit;
                // The box's corner nearest along u, per axis.
                let x = Vec3::select(u.cmpge(Vec3::ZERO), lo, hi);
                u.dot(x)
            }
        }
    }

    /// Calls `f(bin)` for every bin the footprint's strip can meet, row by row: within a
    /// row, only the part of the segment whose second coordinate is within the row grown
    /// by the radius, grown across by the radius there (a tilted hair is not entered in
    /// every bin of its box, nor its thin tip as wide as its root).
    fn each_bin(&self, f: &Footprint, mut visit: impl FnMut(usize)) {
        let cell = self.cell;
        let to_bin = |x: f32, axis: usize| -> u32 {
            let g = super::floor((x - self.lo[axis]) / cell);
            g.clamp(0.0, (self.n[axis] - 1) as f32) as u32
        };
        let (p, q, r) = (f.p, f.q, f.r0.max(f.r1));
        // The radius at fraction s of the segment (a boxed shape: its box's half-size).
        let radius = |s: f32| f.r0.lerp(f.r1, s);
        let (y0, y1) = (to_bin(p.y.min(q.y) - r.y, 1), to_bin(p.y.max(q.y) + r.y, 1));
        for y in y0..=y1 {
            let (b0, b1) = (
                self.lo.y + y as f32 * cell - r.y,
                self.lo.y + (y + 1) as f32 * cell + r.y,
            );
            let (mut s0, mut s1) = (0.0f32, 1.0f32);
            let dy = q.y - p.y;
            if dy.abs() > 1e-12 {
                let (g0, g1) = ((b0 - p.y) / dy, (b1 - p.y) / dy);
                s0 = s0.max(g0.min(g1));
                s1 = s1.min(g0.max(g1));
                if s0 > s1 {
                    continue;
                }
            }
            let (xa, xb) = (p.x + (q.x - p.x) * s0, p.x + (q.x - p.x) * s1);
            let (ra, rb) = (radius(s0).x, radius(s1).x);
            let (x0, x1) = (
                to_bin((xa - ra).min(xb - rb), 0),
                to_bin((xa + ra).max(xb + rb), 0),
            );
            for x in x0..=x1 {
                visit((y * self.n[0] + x) as usize);
            }
        }
    }

    /// The camera-visible hits of `ray` handed to `f` nearest first, as
    /// [`super::Scene::hits_along`] lists them, until `f` says stop; `false` (nothing
    /// handed out) when the ray is not one of this view's (another direction, outside
    /// the window).
    pub(crate) fn hits(
        &self,
        prims: &[Primitive],
        meshes: &[Mesh],
        ray: &Ray,
        pending: &mut Vec<(f32, u32)>,
        f: &mut impl FnMut(f32, u32) -> bool,
    ) -> bool {
        let Some(k) = self.bin_for(ray) else {
            return false;
        };
        // A packet of one: the walk is [`ParallelView::hits_packet`]'s.
        let mut lanes: [Vec<(f32, u32)>; LANES] = Default::default();
        lanes[0] = std::mem::take(pending);
        self.hits_packet(
            prims,
            meshes,
            k,
            std::slice::from_ref(ray),
            &mut lanes,
            &mut |_, t, id| f(t, id),
        );
        *pending = std::mem::take(&mut lanes[0]);
        true
    }
}

impl ParallelView {
    /// The bin `ray` walks when it is one of this view's rays (its direction, inside
    /// the window), as [`ParallelView::hits`] finds it.
    pub(crate) fn bin_for(&self, ray: &Ray) -> Option<usize> {
        if ray.dir != self.dir {
            return None;
        }
        self.bin_of(ray)
    }

    /// [`ParallelView::hits`] for up to [`LANES`] rays of this view that all fall in
    /// bin `k` ([`ParallelView::bin_for`]): each ray's camera-visible hits handed to
    /// `f(lane, t, id)` nearest first, as [`super::Scene::hits_along`] lists them, until
    /// `f` says that lane is done. The bin is walked once for all of them, nearest
    /// first: a pending hit is handed out once no later primitive's least depth can come
    /// before it, each entry's silhouette test runs on every lane at once
    /// ([`Candidate::may_meet_lanes`]), and a cone that two lanes or more may meet is
    /// intersected for all of them at once ([`Cone::t_along_lanes`]); lane by lane the
    /// arithmetic of the one-ray forms.
    pub(crate) fn hits_packet(
        &self,
        prims: &[Primitive],
        meshes: &[Mesh],
        k: usize,
        rays: &[Ray],
        pending: &mut [Vec<(f32, u32)>; LANES],
        f: &mut impl FnMut(usize, f32, u32) -> bool,
    ) {
        let n = rays.len().min(LANES);
        if n == 0 {
            return;
        }
        debug_assert!(rays.iter().all(|r| self.bin_for(r) == Some(k)));
        // Per lane, as `hits` computes them for its ray; lanes past `n` repeat lane 0's
        // image point and are never live.
        let inv_len = 1.0 / rays[0].dir.length();
        let (mut od, mut xs, mut ys) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        let mut live = 0u32;
        for l in 0..LANES {
            let r = &rays[l.min(n - 1)];
            let at = self.coords(r.origin);
            (od[l], xs[l], ys[l]) = (r.origin.dot(self.unit), at.x, at.y);
            if l < n {
                live |= 1 << l;
                pending[l].clear();
            }
        }
        let (xs, ys) = (glam::Vec4::from_array(xs), glam::Vec4::from_array(ys));
        let origin = |axis: usize| {
            glam::Vec4::from_array(std::array::from_fn(|l| rays[l.min(n - 1)].origin[axis]))
        };
        let origins = (origin(0), origin(1), origin(2));
        let (od, d) = (glam::Vec4::from_array(od), rays[0].dir);
        // Each lane's nearest pending t (∞ for none), so one compare finds the lanes
        // with hits to hand out.
        let mut next = [f32::INFINITY; LANES];
        let nearest = |p: &Vec<(f32, u32)>| p.last().map_or(f32::INFINITY, |h| h.0);
        for &i in &self.entries[self.first[k] as usize..self.first[k + 1] as usize] {
            let c = &self.cands[i as usize];
            // Hand out each lane's pending hits nearer than anything still to come.
            let reach = (glam::Vec4::splat(c.key) - od) * inv_len - glam::Vec4::splat(SLACK);
            let mut lanes = glam::Vec4::from_array(next).cmplt(reach).bitmask() & live;
            while lanes != 0 {
                let l = lanes.trailing_zeros() as usize;
                lanes &= lanes - 1;
                while let Some(&(t, id)) = pending[l].last() {
                    if t >= reach[l] {
                        break;
                    }
                    pending[l].pop();
                    if !f(l, t, id) {
                        live &= !(1 << l);
                        break;
                    }
                }
                next[l] = nearest(&pending[l]);
            }
            if live == 0 {
                return;
            }
            let mut lanes = c.may_meet_lanes(xs, ys) & live;
            // A cone that several lanes may meet: all four intersected at once.
            if lanes.count_ones() > 1 {
                if let Local::Cone(cone, along) = &self.shapes[i as usize] {
                    if let Some(ts) = cone.t_along_lanes(along, origins, d) {
                        while lanes != 0 {
                            let l = lanes.trailing_zeros() as usize;
                            lanes &= lanes - 1;
                            if ts[l].is_finite() {
                                insert_far_to_near(&mut pending[l], ts[l], c.id);
                                next[l] = nearest(&pending[l]);
                            }
                        }
                    }
                }
            }
            while lanes != 0 {
                let l = lanes.trailing_zeros() as usize;
                lanes &= lanes - 1;
                let o = rays[l].origin;
                let t = match &self.shapes[i as usize] {
                    Local::Cone(cone, along) => cone.t_along(along, o, d, 0.0, f32::INFINITY),
                    Local::Scene => {
                        prims[c.id as usize]
                            .shape
                            .intersect_t(meshes, o, d, 0.0, f32::INFINITY)
                    }
                };
                if t.is_finite() {
                    insert_far_to_near(&mut pending[l], t, c.id);
                    next[l] = nearest(&pending[l]);
                }
            }
        }
        while live != 0 {
            let l = live.trailing_zeros() as usize;
            live &= live - 1;
            while let Some((t, id)) = pending[l].pop() {
                if !f(l, t, id) {
                    break;
                }
            }
        }
    }
}

/// Inserts hit (t, id) into `pending`, kept sorted far to near by (t, id).
#[inline]
fn insert_far_to_near(pending: &mut Vec<(f32, u32)>, t: f32, id: u32) {
    let at = pending.partition_point(|&(pt, pid)| {
        pt.total_cmp(&t).then(pid.cmp(&id)) == std::cmp::Ordering::Greater
    });
    pending.insert(at, (t, id));
}

/// A view's copy of a primitive's shape.
#[derive(Clone, Copy, Debug)]
enum Local {
    Cone(Cone, ConeAlong),
    /// Read from the scene.
    Scene,
}

/// A primitive of a view: its least depth, and the tapered segment its silhouette lies
/// within, in the image plane, for a test that culls most misses before the shape's own.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    key: f32,
    /// The segment p + s·e, s ∈ [0, 1], of radius r0 + dr·s there; `inv` = 1 / |e|²
    /// (0 for a point); `slope` = max(0, 1 − |dr| / |e|) (see [`Candidate::may_meet_lanes`]).
    /// A shape that is only boxed has r0 = ∞ (always tested).
    p: Vec2,
    e: Vec2,
    inv: f32,
    r0: f32,
    dr: f32,
    slope: f32,
    id: u32,
}

impl Candidate {
    fn new(key: f32, id: u32, f: &Footprint) -> Candidate {
        let e = f.q - f.p;
        let len2 = e.length_squared();
        let dr = if f.round { f.r1.x - f.r0.x } else { 0.0 };
        let len = len2.sqrt();
        Candidate {
            key,
            p: f.p,
            e,
            inv: if len2 > 0.0 { 1.0 / len2 } else { 0.0 },
            r0: if f.round { f.r0.x } else { f32::INFINITY },
            dr,
            slope: if len > 0.0 {
                (1.0 - dr.abs() / len).max(0.0)
            } else {
                0.0
            },
            id,
        }
    }

    /// Whether rays at the image points (xs[l], ys[l]) can meet the primitive, for
    /// [`LANES`] rays at once: bit l set where lane l can. A point of a cone at axial
    /// fraction s lies within r(s) = r0 + dr·s of the axis point there, so its image
    /// within r(s) of p + s·e. With d the distance from x to the segment's nearest
    /// point, at s*, any s gives |x − P(s)| − r(s) ≥ max(d, |s − s*|·|e|) − r(s*) −
    /// |dr|·|s − s*| ≥ d·(1 − |dr|/|e|) − r(s*): x can be met only where that is ≤ 0.
    /// Conservative throughout (the radii hold [`SLACK`]).
    #[inline]
    fn may_meet_lanes(&self, xs: glam::Vec4, ys: glam::Vec4) -> u32 {
        use glam::Vec4;
        let (wx, wy) = (xs - Vec4::splat(self.p.x), ys - Vec4::splat(self.p.y));
        let (ex, ey) = (Vec4::splat(self.e.x), Vec4::splat(self.e.y));
        let s = ((wx * ex + wy * ey) * self.inv).clamp(Vec4::ZERO, Vec4::ONE);
        let r = Vec4::splat(self.r0) + s * self.dr;
        let (dx, dy) = (wx - ex * s, wy - ey * s);
        let d2 = (dx * dx + dy * dy) * (self.slope * self.slope);
        d2.cmple(r * r).bitmask()
    }
}

/// A primitive's place in the image plane: within r0 + (r1 − r0)·s, per axis, of the
/// segment's point p + (q − p)·s — and, where `round` (a cone), within that distance of
/// it (r0 and r1 then have equal components).
#[derive(Clone, Copy, Debug)]
struct Footprint {
    p: Vec2,
    q: Vec2,
    r0: Vec2,
    r1: Vec2,
    round: bool,
}

impl Footprint {
    /// A cone's: its axis from p to q, radii r0 to r1, grown by [`SLACK`].
    fn cone(p: Vec2, q: Vec2, r0: f32, r1: f32) -> Footprint {
        Footprint {
            p,
            q,
            r0: Vec2::splat(r0 + SLACK),
            r1: Vec2::splat(r1 + SLACK),
            round: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::Cone;

    /// The tapered-segment test never culls a cone a ray meets: random cones of every
    /// tilt and taper (to a point, widening, cylinders), rays from near and far.
    #[test]
    fn the_silhouette_test_never_culls_a_hit() {
        let mut rng = crate::rng::Rng::keyed(9, 0, 0);
        let mut r = || rng.next_f32();
        let (mut hits, mut culled) = (0, 0);
        for i in 0..200_000 {
            let base = Vec3::new(r(), r(), 0.0);
            let top = base + Vec3::new(r() - 0.5, r() - 0.5, r() * 0.3);
            let (r0, r1) = match i % 3 {
                0 => (0.02, 0.0),
                1 => (0.005, 0.03),
                _ => (0.01, 0.01),
            };
            let cone = Cone::new(base, top, r0, r1, false);
            let d = Vec3::new(r() - 0.5, r() - 0.5, -r()).normalize();
            let (e1, e2) = d.any_orthonormal_pair();
            let at = |x: Vec3| Vec2::new(e1.dot(x), e2.dot(x));
            let f = Footprint::cone(at(cone.base), at(cone.top()), r0, r1);
            let c = Candidate::new(0.0, 0, &f);
            let far = if i % 2 == 0 { 3.0 } else { 60.0 };
            let o = base + Vec3::new(r() - 0.5, r() - 0.5, r()) * 0.4 - d * far;
            let t = Shape::Cone(cone).intersect_t(&[], o, d, 0.0, f32::INFINITY);
            if t.is_finite() {
                hits += 1;
                let x = at(o);
                let met = c.may_meet_lanes(glam::Vec4::splat(x.x), glam::Vec4::splat(x.y));
                culled += usize::from(met != 0b1111);
            }
        }
        assert_eq!(culled, 0, "{culled} of {hits} hits culled");
        assert!(hits > 5_000, "{hits}");
    }

    /// Through a view, a ray of the camera gets every hit of testing every primitive, in
    /// (t, primitive) order, and a prefix when it stops early; a ray of another direction
    /// or outside the window is refused (and goes the grid's way).
    #[test]
    fn a_view_hands_out_every_hit_in_order_as_testing_every_primitive_does() {
        use crate::author::capture;
        use crate::trace::testing::{every_hit, fur_patch};
        let c = crate::lightfield::Counts::new(24, 24, 8, 8);
        let (g, patch) = fur_patch(c);
        let scene = patch.build();
        let (prims, meshes) = (scene.primitives(), scene.meshes());
        let window = (Vec2::splat(-1e-3), Vec2::splat(1.0 + 1e-3));
        let mut rng = crate::rng::Rng::keyed(5, 0, 0);
        let (mut hits, mut pending) = (0, Vec::new());
        // Cameras from the pole to the most grazing, and a diagonal one.
        for (s, t) in [(3, 4), (0, 3), (7, 7), (0, 0), (2, 6)] {
            let ray0 = capture::sample_ray(&g, c, 0, 0, s, t);
            let view = ParallelView::build(prims, meshes, ray0.dir, &g.uv, window, [24, 24], 8.0)
                .expect("a view");
            for _ in 0..150 {
                let (u, v) = (
                    (rng.next_f32() * 24.0) as u32,
                    (rng.next_f32() * 24.0) as u32,
                );
                let (ray, every) = every_hit(&scene, &capture::sample_ray(&g, c, u, v, s, t));
                let mut got = Vec::new();
                assert!(view.hits(prims, meshes, &ray, &mut pending, &mut |t, id| {
                    got.push((t, id));
                    true
                }));
                assert_eq!(got, every, "camera ({s}, {t}), sample ({u}, {v})");
                hits += every.len();
                let mut first = Vec::new();
                view.hits(prims, meshes, &ray, &mut pending, &mut |t, id| {
                    first.push((t, id));
                    first.len() < 2
                });
                assert_eq!(first[..], every[..every.len().min(2)]);
            }
            let other = crate::lightfield::Ray::new(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z);
            if ray0.dir != other.dir {
                assert!(!view.hits(prims, meshes, &other, &mut pending, &mut |_, _| true));
            }
            let outside =
                crate::lightfield::Ray::new(Vec3::new(9.0, 9.0, 1.0) - ray0.dir, ray0.dir);
            assert!(!view.hits(prims, meshes, &outside, &mut pending, &mut |_, _| true));
        }
        assert!(hits > 750 * 3, "rays met {hits} surfaces");
    }

    /// Rays of one bin walked together get, lane by lane, what each gets alone: every
    /// hit in the same order with the same t, and when each lane stops at its own
    /// count, the prefix it asked for (the other lanes walk on).
    #[test]
    fn a_packet_of_rays_gets_what_each_ray_gets_alone() {
        use crate::author::capture;
        use crate::trace::testing::fur_patch;
        let c = crate::lightfield::Counts::new(32, 32, 8, 8);
        let (g, patch) = fur_patch(c);
        let scene = patch.build();
        let (prims, meshes) = (scene.primitives(), scene.meshes());
        let window = (Vec2::splat(-1e-3), Vec2::splat(1.0 + 1e-3));
        let mut rng = crate::rng::Rng::keyed(8, 0, 0);
        let mut pending = Vec::new();
        let mut lanes: [Vec<(f32, u32)>; LANES] = Default::default();
        let (mut packets, mut full, mut hits) = (0, 0, 0);
        for (s, t) in [(3, 4), (0, 3), (7, 7), (2, 6)] {
            let ray0 = capture::sample_ray(&g, c, 0, 0, s, t);
            let view = ParallelView::build(prims, meshes, ray0.dir, &g.uv, window, [32, 32], 8.0)
                .expect("a view");
            // Jittered rays over the patch, grouped by bin as a capture groups them.
            let mut by_bin = std::collections::BTreeMap::<usize, Vec<Ray>>::new();
            for _ in 0..600 {
                let uv = g.uv.point(rng.next_f32(), rng.next_f32());
                let ray = scene.started_at_the_bounds(&Ray::new(uv - ray0.dir, ray0.dir));
                if let Some(k) = view.bin_for(&ray) {
                    by_bin.entry(k).or_default().push(ray);
                }
            }
            for (k, rays) in by_bin {
                for chunk in rays.chunks(LANES) {
                    packets += 1;
                    full += usize::from(chunk.len() == LANES);
                    // Alone: every hit, then the first `stop[l]` of them.
                    let stop: Vec<usize> = (0..chunk.len()).map(|l| 1 + l % 3).collect();
                    let alone: Vec<Vec<(f32, u32)>> = chunk
                        .iter()
                        .map(|r| {
                            let mut got = Vec::new();
                            assert!(view.hits(prims, meshes, r, &mut pending, &mut |t, id| {
                                got.push((t, id));
                                true
                            }));
                            got
                        })
                        .collect();
                    hits += alone.iter().map(Vec::len).sum::<usize>();
                    for early in [false, true] {
                        let mut got: Vec<Vec<(f32, u32)>> = vec![Vec::new(); chunk.len()];
                        view.hits_packet(prims, meshes, k, chunk, &mut lanes, &mut |l, t, id| {
                            got[l].push((t, id));
                            !early || got[l].len() < stop[l]
                        });
                        for l in 0..chunk.len() {
                            let want = match early {
                                false => &alone[l][..],
                                true => &alone[l][..alone[l].len().min(stop[l])],
                            };
                            assert_eq!(got[l], want, "camera ({s}, {t}), bin {k}, lane {l}");
                        }
                    }
                }
            }
        }
        assert!(
            full > 100 && packets > full,
            "{full} full packets of {packets}"
        );
        assert!(hits > 2000, "rays met {hits} surfaces");
    }
}
