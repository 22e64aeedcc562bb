//! Curved triangles: a camera ray's crossing of a parametric surface's tessellation turned
//! into the surface's point without evaluating the patch (issue 16's "rasterised
//! attributes, Newton only where the tessellation error would show").
//!
//! Each triangle is taken as the quadratic triangle through its three vertices and the
//! patch's points at its edges' middles, whose distance from the patch falls as the cube
//! of the triangle's size (the flat triangle's as the square). Step by step, for a ray
//! that crossed flat triangle `tri` at `t`:
//! 1. the triangle's measured error (below) must be within the pixel's tolerance;
//! 2. Newton's method on the quadratic from the flat crossing finds where the ray meets
//!    the curved triangle (a few multiply-adds a step, against the bicubic patch's
//!    evaluation and the frame built from it);
//! 3. the frame (N, dP/dO_u, dP/dO_v), the surface coordinates O and the field
//!    coordinates F are interpolated there from the patch's exact values at the vertices
//!    (O exactly: it is affine in the patch's (s, t)).
//!
//! Each triangle's errors against the patch are measured once, when a surface first
//! needs them, at interior and edge sample points: the position's, and the frame's and
//! F's against fixed bounds ([`NORMAL_TOLERANCE`], [`TANGENT_TOLERANCE`],
//! [`FIELD_TOLERANCE`]). A triangle over those bounds (a pole, the lid's knob around the
//! axis where F_u turns fast) always refines on the patch ([`Surface::point_near`]'s
//! exact path), as does any pixel whose tolerance its position error exceeds.
//!
//! [`Surface::point_near`]: super::Surface::point_near

use glam::{Mat2, Vec2, Vec3};
use rayon::prelude::*;

use super::{param_point, Parametric, SurfacePoint};
use crate::lightfield::Ray;
use crate::trace::Mesh;

/// The largest distance between an interpolated unit normal and the patch's (about the
/// angle, in radians: 0.1°) where a triangle's points are interpolated.
pub const NORMAL_TOLERANCE: f32 = 2e-3;
/// The largest error of an interpolated dP/dO_u or dP/dO_v, relative to the patch's.
pub const TANGENT_TOLERANCE: f32 = 4e-3;
/// The largest error of interpolated field coordinates F (a field's tile is 1/tiles of
/// them: 1/8 around the teapot), and of its axes' entries.
pub const FIELD_TOLERANCE: f32 = 5e-4;

/// Where each triangle's errors are measured, as barycentric weights: the centre, the
/// points halfway from it to each vertex and to each edge's middle, and each edge's
/// quarter points (where an edge's cubic error, zero at its ends and middle, peaks).
const SAMPLES: [[f32; 3]; 13] = [
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
    [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
    [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
    [5.0 / 12.0, 5.0 / 12.0, 1.0 / 6.0],
    [1.0 / 6.0, 5.0 / 12.0, 5.0 / 12.0],
    [5.0 / 12.0, 1.0 / 6.0, 5.0 / 12.0],
    [0.75, 0.25, 0.0],
    [0.25, 0.75, 0.0],
    [0.0, 0.75, 0.25],
    [0.0, 0.25, 0.75],
    [0.25, 0.0, 0.75],
    [0.75, 0.0, 0.25],
];

/// How much larger than the largest sampled position error a triangle's is taken to be
/// (its maximum may lie between the samples).
const SAFETY: f32 = 1.5;

/// The curved triangles of one parametric surface's tessellation.
pub(crate) struct Curved {
    /// The patch's exact point at each vertex.
    vertex: Vec<SurfacePoint>,
    tri: Vec<CurvedTri>,
    /// Which of F's axes wrap around (F in [0, 1) there): interpolated across the wrap.
    wraps: [bool; 2],
}

#[derive(Clone, Copy, Debug)]
struct CurvedTri {
    /// The patch's exact points at the middles of edges 0–1, 1–2 and 2–0: with the
    /// vertices', the nodes of the quadratic that interpolates the triangle.
    mid: [SurfacePoint; 3],
    /// The largest distance between the quadratic's point and the patch's at the same
    /// (s, t) (times [`SAFETY`]); ∞ where the frame or F interpolate worse than the
    /// tolerances.
    error: f32,
}

impl CurvedTri {
    /// Whether the triangle's error is within `tolerance` (never for a NaN one).
    fn within(&self, tolerance: f32) -> bool {
        self.error <= tolerance
    }

    /// The quadratic's control points of edges 0–1, 1–2 and 2–0 (Bezier form): 2·M −
    /// (A + B)/2 for the edge's middle M and ends A, B.
    fn controls(&self, p: &[Vec3; 3]) -> [Vec3; 3] {
        [
            self.mid[0].p * 2.0 - (p[0] + p[1]) * 0.5,
            self.mid[1].p * 2.0 - (p[1] + p[2]) * 0.5,
            self.mid[2].p * 2.0 - (p[2] + p[0]) * 0.5,
        ]
    }
}

/// The weights of the quadratic (6-node) interpolation at barycentric weights `w`: the
/// three vertices', then the middles of edges 0–1, 1–2, 2–0.
#[inline]
fn nodes(w: Vec3) -> [f32; 6] {
    [
        w.x * (2.0 * w.x - 1.0),
        w.y * (2.0 * w.y - 1.0),
        w.z * (2.0 * w.z - 1.0),
        4.0 * w.x * w.y,
        4.0 * w.y * w.z,
        4.0 * w.z * w.x,
    ]
}

impl Curved {
    /// Measures every triangle of `tess` (whose vertex UVs are the patch (s, t) and whose
    /// triangle `i` lies on patch `patch_of[i]`) against `g`.
    pub(crate) fn new(g: &dyn Parametric, tess: &Mesh, patch_of: &[u32]) -> Curved {
        let mut patch = vec![u32::MAX; tess.positions.len()];
        for (t, &k) in tess.triangles.iter().zip(patch_of) {
            for &v in t {
                patch[v as usize] = k;
            }
        }
        let vertex: Vec<SurfacePoint> = (0..tess.positions.len())
            .into_par_iter()
            .map(|v| match patch[v] {
                u32::MAX => SurfacePoint::default(),
                k => {
                    let uv = tess.uvs[v];
                    param_point(g, k as usize, uv.x, uv.y)
                }
            })
            .collect();
        let mut curved = Curved {
            vertex,
            tri: Vec::new(),
            wraps: g.wraps(),
        };
        let tri = tess
            .triangles
            .par_iter()
            .zip(patch_of)
            .map(|(t, &k)| curved.measure(g, tess, *t, k as usize))
            .collect();
        curved.tri = tri;
        curved
    }

    /// One triangle's edge middles and error.
    fn measure(&self, g: &dyn Parametric, tess: &Mesh, t: [u32; 3], k: usize) -> CurvedTri {
        let exact = |w: [f32; 3]| {
            let [a, b, c] = t.map(|i| tess.uvs[i as usize]);
            let q = (a * w[0] + b * w[1] + c * w[2]).clamp(Vec2::ZERO, Vec2::ONE);
            param_point(g, k, q.x, q.y)
        };
        let mut ct = CurvedTri {
            mid: [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]].map(exact),
            error: 0.0,
        };
        let p = t.map(|i| self.vertex[i as usize].p);
        let c = ct.controls(&p);
        let mut error = 0.0f32;
        for w in SAMPLES {
            let exact = exact(w);
            let wv = Vec3::from(w);
            let (pos, _, _) = quadratic(&p, &c, wv);
            let got = self.attributes(t, &ct, wv, pos);
            let rel = |a: Vec3, b: Vec3| (a - b).length() <= TANGENT_TOLERANCE * b.length();
            let axes = got.f_axes - exact.f_axes;
            let smooth = (got.n - exact.n).length() <= NORMAL_TOLERANCE
                && rel(got.dpdu, exact.dpdu)
                && rel(got.dpdv, exact.dpdv)
                && self.field_error(got.f, exact.f) <= FIELD_TOLERANCE
                && axes.x_axis.abs().max(axes.y_axis.abs()).max_element() <= FIELD_TOLERANCE;
            if !smooth {
                error = f32::INFINITY;
                break;
            }
            error = error.max((pos - exact.p).length());
        }
        ct.error = error * SAFETY;
        ct
    }

    /// The largest difference of two field coordinates along an axis, across the wrap
    /// where the axis wraps.
    fn field_error(&self, a: Vec2, b: Vec2) -> f32 {
        let d = a - b;
        let along = |k: usize| {
            let x = d[k];
            if self.wraps[k] {
                (x - x.round()).abs()
            } else {
                x.abs()
            }
        };
        along(0).max(along(1))
    }

    /// Where `ray` meets curved triangle `tri` near its crossing of the flat triangle at
    /// `t` (barycentric weights `b` there), as the surface's point: `None` when the
    /// triangle's error exceeds half the tolerance `lateral`·t across the ray (the other
    /// half is left to Newton's residual) or Newton's method does not settle within the
    /// triangle.
    #[inline]
    pub(crate) fn point(
        &self,
        tess: &Mesh,
        tri: usize,
        b: Vec3,
        t: f32,
        ray: &Ray,
        lateral: f32,
    ) -> Option<SurfacePoint> {
        let ct = self.tri.get(tri)?;
        let tolerance = lateral * t;
        if !ct.within(0.5 * tolerance) {
            return None;
        }
        let vs = tess.triangles[tri];
        let p = vs.map(|i| self.vertex[i as usize].p);
        let c = ct.controls(&p);
        let residual = (0.25 * tolerance) * (0.25 * tolerance);
        // Newton's method on Q(β, γ) = origin + λ·dir, from the flat crossing: up to three
        // steps, each checked.
        let (mut beta, mut gamma, mut lam) = (b.y, b.z, t);
        let mut step = 0;
        let w = loop {
            let w = Vec3::new(1.0 - beta - gamma, beta, gamma);
            let (q, qb, qg) = quadratic(&p, &c, w);
            let f = q - ray.at(lam);
            if f.length_squared() <= residual {
                break w;
            }
            if step == 3 {
                return None;
            }
            step += 1;
            // [Q_β Q_γ −dir]·δ = f by Cramer's rule.
            let nd = -ray.dir;
            let bg = qb.cross(qg);
            let det = bg.dot(nd);
            if !det.is_finite() || det.abs() < 1e-20 {
                return None;
            }
            let inv = 1.0 / det;
            beta -= f.cross(qg).dot(nd) * inv;
            gamma -= qb.cross(f).dot(nd) * inv;
            lam -= bg.dot(f) * inv;
        };
        // A crossing that moved more than a little past an edge belongs to the neighbour.
        if !(w.min_element() >= -1e-3 && lam > 0.0) {
            return None;
        }
        Some(self.attributes(vs, ct, clamped(w), ray.at(lam)))
    }

    /// The curved triangle `tri`'s point at barycentric weights `w` (clamped to it), when
    /// its error is within `tolerance`: the inner surface's point under a shell crossing.
    pub(crate) fn at(
        &self,
        tess: &Mesh,
        tri: usize,
        w: Vec3,
        tolerance: f32,
    ) -> Option<SurfacePoint> {
        let ct = self.tri.get(tri)?;
        if !ct.within(tolerance) {
            return None;
        }
        let vs = tess.triangles[tri];
        let p = vs.map(|i| self.vertex[i as usize].p);
        let w = clamped(w);
        let (q, _, _) = quadratic(&p, &ct.controls(&p), w);
        Some(self.attributes(vs, ct, w, q))
    }

    /// The flat triangle `vs`'s point at barycentric weights `w` with position `p`: the
    /// frame and F interpolated linearly between the patch's exact values at the
    /// vertices (no edge middles), O exactly (affine in (s, t)). The real-time path's
    /// surface point ([`crate::texture::render`]'s `fast`), whose error is the
    /// tessellation's.
    #[inline]
    pub(crate) fn flat(&self, vs: [u32; 3], w: Vec3, p: Vec3) -> SurfacePoint {
        let [a, b, c] = vs.map(|i| &self.vertex[i as usize]);
        let mix3 = |x: Vec3, y: Vec3, z: Vec3| x * w.x + y * w.y + z * w.z;
        SurfacePoint {
            p,
            n: self.flat_normal(vs, w),
            dpdu: mix3(a.dpdu, b.dpdu, c.dpdu),
            dpdv: mix3(a.dpdv, b.dpdv, c.dpdv),
            o: a.o * w.x + b.o * w.y + c.o * w.z,
            f: self.mix_field3([a.f, b.f, c.f], w),
            f_axes: Mat2::from_cols(
                a.f_axes.x_axis * w.x + b.f_axes.x_axis * w.y + c.f_axes.x_axis * w.z,
                a.f_axes.y_axis * w.x + b.f_axes.y_axis * w.y + c.f_axes.y_axis * w.z,
            ),
        }
    }

    /// [`Curved::flat`]'s normal alone (the same arithmetic, so the same bits).
    #[inline]
    pub(crate) fn flat_normal(&self, vs: [u32; 3], w: Vec3) -> Vec3 {
        let [a, b, c] = vs.map(|i| self.vertex[i as usize].n);
        (a * w.x + b * w.y + c * w.z).normalize_or(a)
    }

    /// [`Curved::at`]'s normal alone (the same arithmetic, so the same bits).
    pub(crate) fn normal_at(
        &self,
        tess: &Mesh,
        tri: usize,
        w: Vec3,
        tolerance: f32,
    ) -> Option<Vec3> {
        let ct = self.tri.get(tri)?;
        if !ct.within(tolerance) {
            return None;
        }
        Some(self.normal(tess.triangles[tri], ct, nodes(clamped(w))))
    }

    /// The normal interpolated with node weights `k` through the vertices' and the edge
    /// middles' exact normals.
    #[inline]
    fn normal(&self, vs: [u32; 3], ct: &CurvedTri, k: [f32; 6]) -> Vec3 {
        let [a, b, c] = vs.map(|i| &self.vertex[i as usize]);
        let [m0, m1, m2] = &ct.mid;
        mix6([a.n, b.n, c.n, m0.n, m1.n, m2.n], k).normalize_or(a.n)
    }

    /// The surface point at barycentric weights `w` (within triangle `vs`: [`clamped`])
    /// with position `p`: the frame and F interpolated through the vertices' and the
    /// edge middles' exact values, O (affine in (s, t)) through the vertices'.
    #[inline]
    fn attributes(&self, vs: [u32; 3], ct: &CurvedTri, w: Vec3, p: Vec3) -> SurfacePoint {
        let [a, b, c] = vs.map(|i| &self.vertex[i as usize]);
        let [m0, m1, m2] = &ct.mid;
        let k = nodes(w);
        let mix3 = |x: [Vec3; 6]| mix6(x, k);
        let mix2 = |x: [Vec2; 6]| {
            x[0] * k[0] + x[1] * k[1] + x[2] * k[2] + x[3] * k[3] + x[4] * k[4] + x[5] * k[5]
        };
        SurfacePoint {
            p,
            n: self.normal(vs, ct, k),
            dpdu: mix3([a.dpdu, b.dpdu, c.dpdu, m0.dpdu, m1.dpdu, m2.dpdu]),
            dpdv: mix3([a.dpdv, b.dpdv, c.dpdv, m0.dpdv, m1.dpdv, m2.dpdv]),
            o: a.o * w.x + b.o * w.y + c.o * w.z,
            f: self.mix_field([a.f, b.f, c.f, m0.f, m1.f, m2.f], k),
            f_axes: Mat2::from_cols(
                mix2([a, b, c, m0, m1, m2].map(|q| q.f_axes.x_axis)),
                mix2([a, b, c, m0, m1, m2].map(|q| q.f_axes.y_axis)),
            ),
        }
    }

    /// F interpolated linearly between a triangle's vertices, across the wrap where an
    /// axis wraps ([`Curved::mix_field`] for three nodes).
    #[inline]
    fn mix_field3(&self, f: [Vec2; 3], w: Vec3) -> Vec2 {
        let mut r = f[0] * w.x + f[1] * w.y + f[2] * w.z;
        for a in 0..2 {
            if !self.wraps[a] || f.iter().all(|q| (q[a] - f[0][a]).abs() < 0.5) {
                continue;
            }
            let f0 = f[0][a];
            let unwrapped = f.iter().zip([w.x, w.y, w.z]).fold(0.0, |s, (q, k)| {
                let d = q[a] - f0;
                s + (f0 + d - d.round()) * k
            });
            r[a] = unwrapped.rem_euclid(1.0);
        }
        r
    }

    /// F interpolated with weights `k` of the six nodes, across the wrap where an axis
    /// wraps (a triangle on the seam of F_u has 0.99 and 0.01 at its corners).
    fn mix_field(&self, f: [Vec2; 6], k: [f32; 6]) -> Vec2 {
        let mut r = f.iter().zip(k).fold(Vec2::ZERO, |s, (f, k)| s + *f * k);
        for a in 0..2 {
            if !self.wraps[a] || f.iter().all(|q| (q[a] - f[0][a]).abs() < 0.5) {
                continue;
            }
            let f0 = f[0][a];
            let unwrapped = f.iter().zip(k).fold(0.0, |s, (q, k)| {
                let d = q[a] - f0;
                s + (f0 + d - d.round()) * k
            });
            r[a] = unwrapped.rem_euclid(1.0);
        }
        r
    }
}

/// Σ x_i·k_i over the six nodes of a quadratic triangle, in node order.
#[inline]
fn mix6(x: [Vec3; 6], k: [f32; 6]) -> Vec3 {
    x[0] * k[0] + x[1] * k[1] + x[2] * k[2] + x[3] * k[3] + x[4] * k[4] + x[5] * k[5]
}

/// Barycentric weights `w` moved onto their triangle (none negative, summing to 1).
#[inline]
pub(super) fn clamped(w: Vec3) -> Vec3 {
    let w = w.max(Vec3::ZERO);
    w / (w.x + w.y + w.z).max(1e-12)
}

/// The quadratic triangle through vertices `p` with edge control points `c` at
/// barycentric weights `w` = (1 − β − γ, β, γ): the point and its derivatives along β
/// and γ.
#[inline]
fn quadratic(p: &[Vec3; 3], c: &[Vec3; 3], w: Vec3) -> (Vec3, Vec3, Vec3) {
    let (w0, w1, w2) = (w.x, w.y, w.z);
    let q = p[0] * (w0 * w0)
        + p[1] * (w1 * w1)
        + p[2] * (w2 * w2)
        + c[0] * (2.0 * w0 * w1)
        + c[1] * (2.0 * w1 * w2)
        + c[2] * (2.0 * w2 * w0);
    // ∂w0/∂β = ∂w0/∂γ = −1, ∂w1/∂β = 1, ∂w2/∂γ = 1.
    let qb = (p[1] * w1 - p[0] * w0 + c[0] * (w0 - w1) + c[1] * w2 - c[2] * w2) * 2.0;
    let qg = (p[2] * w2 - p[0] * w0 - c[0] * w1 + c[1] * w1 + c[2] * (w0 - w2)) * 2.0;
    (q, qb, qg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::Surface;

    #[test]
    fn the_quadratic_passes_through_its_vertices_and_edge_middles() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let mids = [
            Vec3::new(0.5, 0.0, 0.1),
            Vec3::new(0.5, 0.5, 0.2),
            Vec3::new(0.0, 0.5, -0.1),
        ];
        let c = [
            mids[0] * 2.0 - (p[0] + p[1]) * 0.5,
            mids[1] * 2.0 - (p[1] + p[2]) * 0.5,
            mids[2] * 2.0 - (p[2] + p[0]) * 0.5,
        ];
        let at = |w: [f32; 3]| quadratic(&p, &c, Vec3::from(w));
        for (k, w) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            .into_iter()
            .enumerate()
        {
            assert!((at(w).0 - p[k]).length() < 1e-6);
        }
        for (k, w) in [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]]
            .into_iter()
            .enumerate()
        {
            assert!((at(w).0 - mids[k]).length() < 1e-6, "{k}");
        }
        // The derivatives are the quadratic's: central differences agree.
        let (b, g, h) = (0.3f32, 0.2f32, 1e-3f32);
        let (_, qb, qg) = at([1.0 - b - g, b, g]);
        let f = |b: f32, g: f32| at([1.0 - b - g, b, g]).0;
        let db = (f(b + h, g) - f(b - h, g)) / (2.0 * h);
        let dg = (f(b, g + h) - f(b, g - h)) / (2.0 * h);
        assert!((qb - db).length() < 1e-3, "{qb} {db}");
        assert!((qg - dg).length() < 1e-3, "{qg} {dg}");
    }

    #[test]
    fn curved_points_are_the_patchs_within_the_tolerance_on_most_rays() {
        let s = Surface::named("teapot").unwrap();
        let (curved, tess) = s.curved_parts();
        let crate::surface::GeometryRef::Param(g) = s.geometry() else {
            unreachable!("the teapot has patches")
        };
        // Most of the teapot's triangles interpolate: all but the poles and the knob.
        let smooth = curved.tri.iter().filter(|t| t.error.is_finite()).count();
        assert!(
            smooth * 10 > curved.tri.len() * 7,
            "{smooth} of {}",
            curved.tri.len()
        );
        let eye = Vec3::new(4.0, 3.0, 6.0);
        let (mut checked, mut taken) = (0, 0);
        for ray in crate::surface::tests::ray_fan(eye) {
            let Some((t, tri)) = s.closest_for_test(&ray) else {
                continue;
            };
            checked += 1;
            let w = crate::surface::barycentric(&tess.positions, tess.triangles[tri], ray.at(t));
            let k = s.patch_for_test(tri);
            for lateral in [1e-3f32, 4e-3] {
                let Some(c) = curved.point(tess, tri, w, t, &ray, lateral) else {
                    continue;
                };
                taken += 1;
                // The patch's point at the same surface coordinates (O is affine in
                // the patch's (s, t)): within the tolerance across the ray (half of
                // it the triangle's error, a quarter Newton's residual), with the
                // frame and F the curved triangle gave.
                let (o0, a_s, a_t) = g.layout(k);
                let st = Mat2::from_cols(a_s, a_t).inverse() * (c.o - o0);
                let exact = param_point(g, k, st.x.clamp(0.0, 1.0), st.y.clamp(0.0, 1.0));
                let across = |p: Vec3| (p - ray.origin).cross(ray.dir).length() / ray.dir.length();
                assert!(across(c.p) <= 0.25 * lateral * t * 1.01 + 1e-6);
                assert!(
                    across(exact.p) <= 0.75 * lateral * t * 1.01 + 1e-6,
                    "{lateral}: {} off the ray",
                    across(exact.p)
                );
                // Twice the bounds the triangle was measured to (at its samples).
                assert!(
                    (c.n - exact.n).length() <= 2.0 * NORMAL_TOLERANCE,
                    "normal {} {}",
                    c.n,
                    exact.n
                );
                for (got, want) in [(c.dpdu, exact.dpdu), (c.dpdv, exact.dpdv)] {
                    assert!(
                        (got - want).length() <= 2.0 * TANGENT_TOLERANCE * want.length(),
                        "tangent {got} {want}"
                    );
                }
                assert!(
                    curved.field_error(c.f, exact.f) <= 2.0 * FIELD_TOLERANCE,
                    "F {} {}",
                    c.f,
                    exact.f
                );
            }
        }
        assert!(checked > 500, "{checked} rays met the teapot");
        assert!(
            taken * 10 > checked * 2 * 7,
            "{taken} curved of {}",
            2 * checked
        );
    }

    #[test]
    fn field_coordinates_interpolate_across_their_wrap() {
        // The teapot's F_u wraps (0.99 and 0.01 are neighbours): a triangle on the seam
        // must interpolate across it, not through the whole ring of F.
        let s = Surface::named("teapot").unwrap();
        let (curved, tess) = s.curved_parts();
        let mut seam = 0;
        for (i, t) in tess.triangles.iter().enumerate() {
            let f = t.map(|v| curved.vertex[v as usize].f.x);
            if (f[0] - f[1]).abs().max((f[0] - f[2]).abs()) < 0.5 {
                continue;
            }
            seam += 1;
            let centre = Vec3::splat(1.0 / 3.0);
            let got = curved.attributes(*t, &curved.tri[i], centre, Vec3::ZERO);
            assert!((0.0..1.0).contains(&got.f.x), "{}", got.f.x);
            if curved.tri[i].error.is_finite() {
                let uv = t.map(|v| tess.uvs[v as usize]);
                let q = (uv[0] + uv[1] + uv[2]) / 3.0;
                let crate::surface::GeometryRef::Param(g) = s.geometry() else {
                    unreachable!("the teapot has patches")
                };
                let k = s.patch_for_test(i);
                let exact = param_point(g, k, q.x, q.y);
                assert!(curved.field_error(got.f, exact.f) <= FIELD_TOLERANCE);
                assert!(
                    (got.f.x - exact.f.x).abs() < 0.5,
                    "{} {}",
                    got.f.x,
                    exact.f.x
                );
            }
        }
        assert!(seam > 10, "{seam} triangles on F_u's seam");
    }
}
