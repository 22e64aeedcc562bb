//! Primitives of the ray tracer and their intersection: triangles (of meshes), cones and
//! truncated cones (fur hairs, grass blades; a cylinder is a cone with equal radii — the
//! wicker strands), discs and parallelograms. Every hit reports P, the geometric normal,
//! dP/du, dP/dv and the surface (u, v) the thesis's light texturing needs (4.1).

use glam::{Vec2, Vec3, Vec4};

/// A triangle mesh: positions, optional UVs and normals, triangles as vertex indices.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub uvs: Vec<Vec2>,
    pub normals: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// A (truncated) cone from `base` along the unit `axis` for `height`, radius `r0` at the
/// base and `r1` at the top; `capped` closes both ends with discs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    pub base: Vec3,
    pub axis: Vec3,
    pub height: f32,
    pub r0: f32,
    pub r1: f32,
    pub capped: bool,
    x: Vec3,
    y: Vec3,
}

impl Cone {
    pub fn new(base: Vec3, top: Vec3, r0: f32, r1: f32, capped: bool) -> Self {
        let d = top - base;
        let height = d.length();
        let axis = if height > 0.0 { d / height } else { Vec3::Z };
        let (x, y) = axis.any_orthonormal_pair();
        Cone {
            base,
            axis,
            height,
            r0,
            r1,
            capped,
            x,
            y,
        }
    }
    /// A cylinder (equal radii).
    pub fn cylinder(a: Vec3, b: Vec3, r: f32, capped: bool) -> Self {
        Cone::new(a, b, r, r, capped)
    }
    pub fn top(&self) -> Vec3 {
        self.base + self.axis * self.height
    }
}

/// What a primitive is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Triangle `index` of mesh `mesh`.
    Triangle {
        mesh: u32,
        index: u32,
    },
    Cone(Cone),
    /// A disc of `radius` around `centre` facing `normal` (unit).
    Disc {
        centre: Vec3,
        normal: Vec3,
        radius: f32,
    },
    /// A parallelogram `origin + a·edge_a + b·edge_b`, (a, b) ∈ [0, 1]².
    Quad {
        origin: Vec3,
        edge_a: Vec3,
        edge_b: Vec3,
    },
}

/// A surface hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub p: Vec3,
    /// Geometric normal (unit, outward for closed shapes).
    pub ng: Vec3,
    /// Shading normal (unit; interpolated on meshes with normals).
    pub n: Vec3,
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    pub uv: Vec2,
    /// Index of the primitive in the scene.
    pub prim: u32,
}

/// Axis-aligned bounds of a disc (centre, unit normal, radius).
fn disc_bounds(c: Vec3, n: Vec3, r: f32) -> (Vec3, Vec3) {
    let e = Vec3::new(
        (1.0 - n.x * n.x).max(0.0).sqrt(),
        (1.0 - n.y * n.y).max(0.0).sqrt(),
        (1.0 - n.z * n.z).max(0.0).sqrt(),
    ) * r;
    (c - e, c + e)
}

impl Shape {
    /// Axis-aligned bounding box (min, max).
    pub fn bounds(&self, meshes: &[Mesh]) -> (Vec3, Vec3) {
        match *self {
            Shape::Triangle { mesh, index } => {
                let m = &meshes[mesh as usize];
                let [a, b, c] = m.triangles[index as usize].map(|i| m.positions[i as usize]);
                (a.min(b).min(c), a.max(b).max(c))
            }
            Shape::Cone(c) => {
                let (a0, a1) = disc_bounds(c.base, c.axis, c.r0);
                let (b0, b1) = disc_bounds(c.top(), c.axis, c.r1);
                (a0.min(b0), a1.max(b1))
            }
            Shape::Disc {
                centre,
                normal,
                radius,
            } => disc_bounds(centre, normal, radius),
            Shape::Quad {
                origin,
                edge_a,
                edge_b,
            } => {
                let ps = [
                    origin,
                    origin + edge_a,
                    origin + edge_b,
                    origin + edge_a + edge_b,
                ];
                ps.iter().fold(
                    (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
                    |(lo, hi), p| (lo.min(*p), hi.max(*p)),
                )
            }
        }
    }

    /// Ray parameter of the nearest hit in (tmin, tmax), or `f32::INFINITY`.
    #[inline]
    pub fn intersect_t(&self, meshes: &[Mesh], o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        match *self {
            Shape::Triangle { mesh, index } => {
                let m = &meshes[mesh as usize];
                let [a, b, c] = m.triangles[index as usize].map(|i| m.positions[i as usize]);
                match triangle(o, d, a, b, c) {
                    Some((t, _, _)) if t > tmin && t < tmax => t,
                    _ => f32::INFINITY,
                }
            }
            Shape::Cone(c) => cone_t(&c, o, d, tmin, tmax),
            Shape::Disc {
                centre,
                normal,
                radius,
            } => {
                let nd = normal.dot(d);
                if nd == 0.0 {
                    return f32::INFINITY;
                }
                let t = normal.dot(centre - o) / nd;
                if t > tmin && t < tmax && (o + d * t - centre).length_squared() <= radius * radius
                {
                    t
                } else {
                    f32::INFINITY
                }
            }
            Shape::Quad {
                origin,
                edge_a,
                edge_b,
            } => match quad(o, d, origin, edge_a, edge_b) {
                Some((t, _)) if t > tmin && t < tmax => t,
                _ => f32::INFINITY,
            },
        }
    }

    /// The full hit record at ray parameter `t` (found by [`Shape::intersect_t`]).
    pub fn hit(&self, meshes: &[Mesh], o: Vec3, d: Vec3, t: f32, prim: u32) -> Hit {
        self.hit_with(meshes, o, d, t, prim, true)
    }

    /// [`Shape::hit`]; without `around`, a cone's hit leaves out the coordinate around its
    /// axis (`uv.x` = 0, an arc tangent per hit), which shading that reads only v (a
    /// strand's baked ramps, [`crate::trace::Material::reads_u`]) does not need.
    pub fn hit_with(
        &self,
        meshes: &[Mesh],
        o: Vec3,
        d: Vec3,
        t: f32,
        prim: u32,
        around: bool,
    ) -> Hit {
        let p = o + d * t;
        match *self {
            Shape::Triangle { mesh, index } => {
                let m = &meshes[mesh as usize];
                let ids = m.triangles[index as usize];
                let [a, b, c] = ids.map(|i| m.positions[i as usize]);
                let (_, b1, b2) = triangle(o, d, a, b, c).unwrap_or((t, 0.0, 0.0));
                let b0 = 1.0 - b1 - b2;
                let ng = (b - a).cross(c - a).normalize_or_zero();
                let n = if m.normals.len() == m.positions.len() {
                    let [na, nb, nc] = ids.map(|i| m.normals[i as usize]);
                    (na * b0 + nb * b1 + nc * b2).normalize_or(ng)
                } else {
                    ng
                };
                let (uv, dpdu, dpdv) = if m.uvs.len() == m.positions.len() {
                    let [ta, tb, tc] = ids.map(|i| m.uvs[i as usize]);
                    // Affine map (thesis 4.1): [p1 − p0; p2 − p0] = [Δuv1; Δuv2]·[dP/du; dP/dv].
                    let (d1, d2) = (tb - ta, tc - ta);
                    let det = d1.x * d2.y - d1.y * d2.x;
                    let (e1, e2) = (b - a, c - a);
                    let (du, dv) = if det.abs() > 1e-20 {
                        ((e1 * d2.y - e2 * d1.y) / det, (e2 * d1.x - e1 * d2.x) / det)
                    } else {
                        let (x, y) = ng.any_orthonormal_pair();
                        (x, y)
                    };
                    (ta * b0 + tb * b1 + tc * b2, du, dv)
                } else {
                    (Vec2::new(b1, b2), b - a, c - a)
                };
                Hit {
                    t,
                    p,
                    ng,
                    n,
                    dpdu,
                    dpdv,
                    uv,
                    prim,
                }
            }
            Shape::Cone(c) => cone_hit(&c, p, t, prim, around),
            Shape::Disc {
                centre,
                normal,
                radius,
            } => {
                let (x, y) = normal.any_orthonormal_pair();
                let r = p - centre;
                let uv = Vec2::new(r.dot(x), r.dot(y)) / (2.0 * radius) + 0.5;
                Hit {
                    t,
                    p,
                    ng: normal,
                    n: normal,
                    dpdu: x * 2.0 * radius,
                    dpdv: y * 2.0 * radius,
                    uv,
                    prim,
                }
            }
            Shape::Quad {
                origin,
                edge_a,
                edge_b,
            } => {
                let uv = quad(o, d, origin, edge_a, edge_b).map_or(Vec2::ZERO, |h| h.1);
                let ng = edge_a.cross(edge_b).normalize_or_zero();
                Hit {
                    t,
                    p,
                    ng,
                    n: ng,
                    dpdu: edge_a,
                    dpdv: edge_b,
                    uv,
                    prim,
                }
            }
        }
    }
}

/// Möller–Trumbore, two-sided: (t, b1, b2).
#[inline]
fn triangle(o: Vec3, d: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Option<(f32, f32, f32)> {
    let e1 = b - a;
    let e2 = c - a;
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = tv.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some((e2.dot(q) * inv, u, v))
}

/// Ray–parallelogram: (t, (a, b)).
#[inline]
fn quad(o: Vec3, d: Vec3, origin: Vec3, ea: Vec3, eb: Vec3) -> Option<(f32, Vec2)> {
    let n = ea.cross(eb);
    let nd = n.dot(d);
    if nd == 0.0 {
        return None;
    }
    let t = n.dot(origin - o) / nd;
    let rel = o + d * t - origin;
    // Dual basis of (ea, eb) within the plane.
    let bn = eb.cross(n);
    let na = n.cross(ea);
    let a = rel.dot(bn) / ea.dot(bn);
    let b = rel.dot(na) / eb.dot(na);
    ((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)).then_some((t, Vec2::new(a, b)))
}

/// Nearest hit of a (truncated, optionally capped) cone in (tmin, tmax).
#[inline]
fn cone_t(c: &Cone, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
    c.t_along(&c.along(d), o, d, tmin, tmax)
}

/// The terms of a cone's ray intersection that depend only on the ray's direction
/// ([`Cone::along`]): the same for every ray of a parallel camera.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConeAlong {
    /// 1 / |d|² (0 for d = 0) and 1 / a.
    inv_dd: f32,
    inv_a: f32,
    dx: f32,
    dy: f32,
    dz: f32,
    k: f32,
    a: f32,
}

impl Cone {
    /// The direction-only terms of [`Shape::intersect_t`] for rays along `d`.
    #[inline]
    pub(crate) fn along(&self, d: Vec3) -> ConeAlong {
        let (dx, dy, dz) = (d.dot(self.x), d.dot(self.y), d.dot(self.axis));
        let k = (self.r1 - self.r0) / self.height;
        let dd = d.length_squared();
        // x² + y² = (r0 + k·z)²: the quadratic's t² term.
        let a = dx * dx + dy * dy - k * k * dz * dz;
        ConeAlong {
            inv_dd: if dd > 0.0 { 1.0 / dd } else { 0.0 },
            inv_a: 1.0 / a,
            dx,
            dy,
            dz,
            k,
            a,
        }
    }

    /// The nearest t in (tmin, tmax) where the ray o + t·d meets the cone, ∞ if none,
    /// with `along` = [`Cone::along`]`(d)`: [`Shape::intersect_t`] of a cone, to the bit.
    #[inline]
    pub(crate) fn t_along(&self, along: &ConeAlong, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let c = self;
        let ConeAlong {
            inv_dd,
            inv_a,
            dx,
            dy,
            dz,
            k,
            a,
        } = *along;
        // Solve about the ray's point nearest the cone's middle: from a far origin the
        // quadratic's terms are |o − base|² while the radius enters as r², so a hair's
        // thin tip drowned in rounding (from 3 units away, rays met tips twice as wide as
        // they are); here both are of the cone's size. t = t0 + the local root.
        let t0 = (c.base + c.axis * (0.5 * c.height) - o).dot(d) * inv_dd;
        let rel = o + d * t0 - c.base;
        let (ox, oy, oz) = (rel.dot(c.x), rel.dot(c.y), rel.dot(c.axis));
        let r_o = c.r0 + k * oz;
        let b = 2.0 * (ox * dx + oy * dy - k * r_o * dz);
        let cc = ox * ox + oy * oy - r_o * r_o;
        let mut best = f32::INFINITY;
        if a.abs() > 1e-20 {
            let disc = b * b - 4.0 * a * cc;
            if disc >= 0.0 {
                let s = disc.sqrt();
                let q = if b < 0.0 {
                    -0.5 * (b - s)
                } else {
                    -0.5 * (b + s)
                };
                for tl in [q * inv_a, cc / q] {
                    let t = t0 + tl;
                    if t > tmin && t < best && t < tmax {
                        let z = oz + tl * dz;
                        if (0.0..=c.height).contains(&z) && c.r0 + k * z >= 0.0 {
                            best = t;
                        }
                    }
                }
            }
        } else if b.abs() > 1e-20 {
            let tl = -cc / b;
            let (t, z) = (t0 + tl, oz + tl * dz);
            if t > tmin && t < tmax && (0.0..=c.height).contains(&z) {
                best = t;
            }
        }
        if c.capped && dz != 0.0 {
            for (z, r) in [(0.0, c.r0), (c.height, c.r1)] {
                let tl = (z - oz) / dz;
                let t = t0 + tl;
                if t > tmin && t < best && t < tmax {
                    let (x, y) = (ox + tl * dx, oy + tl * dy);
                    if x * x + y * y <= r * r {
                        best = t;
                    }
                }
            }
        }
        best
    }
}

impl Cone {
    /// [`Cone::t_along`] in (0, ∞) for four rays along one direction `d` at once, from
    /// origins (ox[l], oy[l], oz[l]): lane l is [`Cone::t_along`]`(along, o_l, d, 0, ∞)`
    /// to the bit (the same operations in the same order, lane by lane). `None` where
    /// the cone takes the rare paths (a cap, or rays at the cone's own slope) that only
    /// the one-ray form handles.
    #[inline]
    pub(crate) fn t_along_lanes(
        &self,
        along: &ConeAlong,
        (ox, oy, oz): (Vec4, Vec4, Vec4),
        d: Vec3,
    ) -> Option<Vec4> {
        let c = self;
        let ConeAlong {
            inv_dd,
            inv_a,
            dx,
            dy,
            dz,
            k,
            a,
        } = *along;
        // The one-ray form's quadratic branch is taken where |a| > 1e-20 (not for NaN).
        let quadratic = a.abs() > 1e-20;
        if c.capped || !quadratic {
            return None;
        }
        let s = Vec4::splat;
        let dot = |x: Vec4, y: Vec4, z: Vec4, v: Vec3| x * v.x + y * v.y + z * v.z;
        let mid = c.base + c.axis * (0.5 * c.height);
        let t0 = dot(s(mid.x) - ox, s(mid.y) - oy, s(mid.z) - oz, d) * inv_dd;
        let (rx, ry, rz) = (
            ox + t0 * d.x - s(c.base.x),
            oy + t0 * d.y - s(c.base.y),
            oz + t0 * d.z - s(c.base.z),
        );
        let (px, py, pz) = (
            dot(rx, ry, rz, c.x),
            dot(rx, ry, rz, c.y),
            dot(rx, ry, rz, c.axis),
        );
        let r_o = s(c.r0) + pz * k;
        let b = (px * dx + py * dy - r_o * k * dz) * 2.0;
        let cc = px * px + py * py - r_o * r_o;
        let disc = b * b - cc * (4.0 * a);
        let real = disc.cmpge(Vec4::ZERO);
        // Negative lanes' NaNs are never taken.
        let sq = disc.sqrt();
        let q = Vec4::select(b.cmplt(Vec4::ZERO), (b - sq) * -0.5, (b + sq) * -0.5);
        let mut best = s(f32::INFINITY);
        for tl in [q * inv_a, cc / q] {
            let t = t0 + tl;
            let z = pz + tl * dz;
            let take = real
                & t.cmpgt(Vec4::ZERO)
                & t.cmplt(best)
                & z.cmpge(Vec4::ZERO)
                & z.cmple(s(c.height))
                & (s(c.r0) + z * k).cmpge(Vec4::ZERO);
            best = Vec4::select(take, t, best);
        }
        Some(best)
    }
}

fn cone_hit(c: &Cone, p: Vec3, t: f32, prim: u32, around: bool) -> Hit {
    let rel = p - c.base;
    let (x, y, z) = (rel.dot(c.x), rel.dot(c.y), rel.dot(c.axis));
    let k = (c.r1 - c.r0) / c.height;
    let r = (c.r0 + k * z).max(1e-12);
    let eps = 1e-4 * c.height.max(c.r0);
    let v = (z / c.height).clamp(0.0, 1.0);
    // The direction around the axis, (cos φ, sin φ), from the hit's own offset.
    let rho = (x * x + y * y).sqrt();
    let (cp, sp) = if rho > 0.0 {
        (x / rho, y / rho)
    } else {
        (1.0, 0.0)
    };
    let u = if around {
        (y.atan2(x) / std::f32::consts::TAU).rem_euclid(1.0)
    } else {
        0.0
    };
    let dpdu = (c.y * cp - c.x * sp) * (std::f32::consts::TAU * r);
    let dpdv = (c.x * (k * cp) + c.y * (k * sp) + c.axis) * c.height;
    let on_cap = c.capped && (z <= eps || z >= c.height - eps) && (x * x + y * y) < (r * r) * 0.999;
    let ng = if on_cap {
        if z <= eps {
            -c.axis
        } else {
            c.axis
        }
    } else {
        (c.x * x + c.y * y - c.axis * (k * r)).normalize_or(c.x)
    };
    Hit {
        t,
        p,
        ng,
        n: ng,
        dpdu,
        dpdv,
        uv: Vec2::new(u, v),
        prim,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four rays at once meet a cone exactly where each alone does, to the bit: random
    /// cones (tips, widening, cylinders), rays from near and far, most of them hitting.
    #[test]
    fn four_lanes_meet_a_cone_where_one_ray_does() {
        let mut rng = crate::rng::Rng::keyed(12, 0, 0);
        let mut r = || rng.next_f32();
        let (mut hits, mut lanes) = (0, 0);
        for i in 0..20_000 {
            let base = Vec3::new(r(), r(), 0.0);
            let top = base + Vec3::new(r() - 0.5, r() - 0.5, r() * 0.3 + 0.01);
            let (r0, r1) = [(0.02, 0.0), (0.005, 0.03), (0.01, 0.01)][i % 3];
            let cone = Cone::new(base, top, r0, r1, false);
            let d = Vec3::new(r() - 0.5, r() - 0.5, -r()).normalize() * (0.5 + r());
            let far = [2.0, 40.0][i % 2];
            let aim = base + (top - base) * r();
            let o: [Vec3; 4] = std::array::from_fn(|_| {
                aim + Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5) * 0.05 - d * far
            });
            let along = cone.along(d);
            let axis = |k: usize| Vec4::from_array(o.map(|p| p[k]));
            let Some(ts) = cone.t_along_lanes(&along, (axis(0), axis(1), axis(2)), d) else {
                continue;
            };
            lanes += 1;
            for (l, p) in o.iter().enumerate() {
                let one = cone.t_along(&along, *p, d, 0.0, f32::INFINITY);
                assert_eq!(ts[l].to_bits(), one.to_bits(), "cone {i}, lane {l}");
                hits += usize::from(one.is_finite());
            }
        }
        assert!(
            lanes > 19_000 && hits > 20_000,
            "{lanes} packets, {hits} hits"
        );
        let capped = Cone::new(Vec3::ZERO, Vec3::Z, 0.1, 0.1, true);
        let o = (Vec4::ZERO, Vec4::ZERO, Vec4::splat(2.0));
        assert!(capped
            .t_along_lanes(&capped.along(-Vec3::Z), o, -Vec3::Z)
            .is_none());
    }

    #[test]
    fn cylinder_hit_from_the_side() {
        let c = Shape::Cone(Cone::cylinder(Vec3::ZERO, Vec3::Z * 2.0, 0.5, false));
        let t = c.intersect_t(&[], Vec3::new(-3.0, 0.0, 1.0), Vec3::X, 0.0, f32::INFINITY);
        assert!((t - 2.5).abs() < 1e-5);
        let h = c.hit(&[], Vec3::new(-3.0, 0.0, 1.0), Vec3::X, t, 0);
        assert!((h.ng - -Vec3::X).length() < 1e-5 && (h.uv.y - 0.5).abs() < 1e-5);
        assert!(h.dpdv.normalize().dot(Vec3::Z) > 0.9999);
        // Above the top: miss; capped: the cap is hit from above.
        assert_eq!(
            c.intersect_t(&[], Vec3::new(0.0, 0.0, 5.0), -Vec3::Z, 0.0, f32::INFINITY),
            f32::INFINITY
        );
        let capped = Shape::Cone(Cone::cylinder(Vec3::ZERO, Vec3::Z * 2.0, 0.5, true));
        assert!(
            (capped.intersect_t(&[], Vec3::new(0.1, 0.0, 5.0), -Vec3::Z, 0.0, f32::INFINITY) - 3.0)
                .abs()
                < 1e-5
        );
    }

    /// From 100 units away a ray meets a hair's thin tip where it is, not where rounding
    /// puts it: at 90 % of its height the cone is 0.002 wide; a ray passing 1.5 radii from
    /// the axis misses, one at half a radius hits at the analytic t. (Solved about the far
    /// origin, the quadratic's |o|² = 10⁴ swallowed the tip's r² = 4·10⁻⁶.)
    #[test]
    fn a_thin_tip_is_met_exactly_from_far_away() {
        let c = Shape::Cone(Cone::new(Vec3::ZERO, Vec3::Z, 0.02, 0.0, false));
        let r = 0.002f32;
        for far in [3.0f32, 100.0] {
            let miss = c.intersect_t(
                &[],
                Vec3::new(-far, 1.5 * r, 0.9),
                Vec3::X,
                0.0,
                f32::INFINITY,
            );
            assert_eq!(miss, f32::INFINITY, "from {far}");
            let t = c.intersect_t(
                &[],
                Vec3::new(-far, 0.5 * r, 0.9),
                Vec3::X,
                0.0,
                f32::INFINITY,
            );
            let want = far - (r * r - 0.25 * r * r).sqrt();
            assert!((t - want).abs() < 2e-5 * far, "from {far}: {t} vs {want}");
        }
    }

    #[test]
    fn cone_narrows_to_its_tip() {
        let c = Shape::Cone(Cone::new(Vec3::ZERO, Vec3::Z, 0.5, 0.0, false));
        // At height 0.5 the radius is 0.25.
        let t = c.intersect_t(&[], Vec3::new(-1.0, 0.0, 0.5), Vec3::X, 0.0, f32::INFINITY);
        assert!((t - 0.75).abs() < 1e-5, "{t}");
        let h = c.hit(&[], Vec3::new(-1.0, 0.0, 0.5), Vec3::X, t, 0);
        // Outward normal tilts up by atan(0.5).
        assert!(h.ng.z > 0.4 && h.ng.x < -0.8, "{}", h.ng);
    }

    #[test]
    fn mesh_triangle_dpdu_from_uvs() {
        let m = Mesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 4.0, 0.0),
            ],
            uvs: vec![Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)],
            normals: vec![],
            triangles: vec![[0, 1, 2]],
        };
        let s = Shape::Triangle { mesh: 0, index: 0 };
        let ms = [m];
        let t = s.intersect_t(&ms, Vec3::new(0.5, 0.5, 1.0), -Vec3::Z, 0.0, 9.0);
        let h = s.hit(&ms, Vec3::new(0.5, 0.5, 1.0), -Vec3::Z, t, 0);
        assert!(
            (h.dpdu - Vec3::new(2.0, 0.0, 0.0)).length() < 1e-5
                && (h.dpdv - Vec3::new(0.0, 4.0, 0.0)).length() < 1e-5
        );
        assert!((h.uv - Vec2::new(0.25, 0.125)).length() < 1e-6);
    }
}
