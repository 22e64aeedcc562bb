//! The inverse of a surface's parameterisation: surface coordinates O = (O_u, O_v) → the
//! surface point there, which growing a patch over a surface needs (thesis 4.1's tiling
//! map, run forwards). A surface is a set of *charts* — the patches of a parametric
//! surface (each an affine image O = o₀ + s·a_s + t·a_t of its (s, t) ∈ [0, 1]²) or the
//! triangles of a UV mesh — and several charts may share the same O (the teapot's handle
//! and spout are laid over the whole O square, like its body). A strand therefore grows
//! from the chart its root lies in (its *home*), and a point of it that leaves the home
//! chart continues in the neighbouring chart that is nearest in space, or on the home
//! chart's tangent plane where none continues it (an open edge).

use glam::{Mat2, Vec2, Vec3};

use crate::surface::mesh::UvMesh;
use crate::surface::{param_point, GeometryRef, Parametric, Surface, SurfacePoint};

/// One chart: where it lies in O, and how to map O into it.
#[derive(Clone, Copy, Debug)]
struct Chart {
    /// Affine map O → chart coordinates c = inv·(O − o₀): (s, t) for a patch, barycentric
    /// (b₁, b₂) for a triangle.
    o0: Vec2,
    inv: Mat2,
    lo: Vec2,
    hi: Vec2,
}

enum Kind<'a> {
    Param(&'a dyn Parametric),
    Mesh(&'a UvMesh),
}

/// A surface's charts with a uniform grid over O for finding the charts at a point.
pub struct Charts<'a> {
    kind: Kind<'a>,
    charts: Vec<Chart>,
    grid_lo: Vec2,
    cell: Vec2,
    grid_n: (usize, usize),
    cells: Vec<Vec<u32>>,
}

/// Slack on chart membership, in chart coordinates.
const EPS: f32 = 1e-5;

impl<'a> Charts<'a> {
    /// The charts of `surface`.
    pub fn new(surface: &'a Surface) -> Charts<'a> {
        let mut charts = Vec::new();
        let kind = match surface.geometry() {
            GeometryRef::Param(g) => {
                for k in 0..g.patch_count() {
                    let (o0, a_s, a_t) = g.layout(k);
                    let fwd = Mat2::from_cols(a_s, a_t);
                    let corners = [o0, o0 + a_s, o0 + a_t, o0 + a_s + a_t];
                    charts.push(Chart {
                        o0,
                        inv: fwd.inverse(),
                        lo: corners.iter().fold(Vec2::MAX, |a, &c| a.min(c)),
                        hi: corners.iter().fold(Vec2::MIN, |a, &c| a.max(c)),
                    });
                }
                Kind::Param(g)
            }
            GeometryRef::Mesh(m) => {
                for t in &m.mesh.triangles {
                    let [a, b, c] = t.map(|i| m.mesh.uvs[i as usize]);
                    let fwd = Mat2::from_cols(b - a, c - a);
                    // Degenerate UV triangles own no point (their inverse is not finite).
                    let inv = if fwd.determinant().abs() > 1e-20 {
                        fwd.inverse()
                    } else {
                        Mat2::ZERO
                    };
                    charts.push(Chart {
                        o0: a,
                        inv,
                        lo: a.min(b).min(c),
                        hi: a.max(b).max(c),
                    });
                }
                Kind::Mesh(m)
            }
        };
        let (lo, hi) = charts.iter().fold((Vec2::MAX, Vec2::MIN), |(l, h), c| {
            (l.min(c.lo), h.max(c.hi))
        });
        let side = ((charts.len() as f32).sqrt().ceil() as usize).clamp(1, 512);
        let size = (hi - lo).max(Vec2::splat(1e-6));
        let cell = size / side as f32;
        let mut cells = vec![Vec::new(); side * side];
        for (k, c) in charts.iter().enumerate() {
            let (i0, j0) = cell_of(lo, cell, side, c.lo);
            let (i1, j1) = cell_of(lo, cell, side, c.hi);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    cells[j * side + i].push(k as u32);
                }
            }
        }
        Charts {
            kind,
            charts,
            grid_lo: lo,
            cell,
            grid_n: (side, side),
            cells,
        }
    }

    /// How many charts.
    pub fn len(&self) -> usize {
        self.charts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.charts.is_empty()
    }

    /// The bounds of chart `k` in O.
    pub fn bounds(&self, k: usize) -> (Vec2, Vec2) {
        (self.charts[k].lo, self.charts[k].hi)
    }

    /// Chart coordinates of `o` in chart `k`.
    fn coords(&self, k: usize, o: Vec2) -> Vec2 {
        let c = &self.charts[k];
        c.inv * (o - c.o0)
    }

    /// Whether chart `k` owns `o` (half-open, so charts that share an edge do not both
    /// own the points on it).
    pub fn owns(&self, k: usize, o: Vec2) -> bool {
        let c = self.coords(k, o);
        match self.kind {
            Kind::Param(_) => c.x >= 0.0 && c.x < 1.0 && c.y >= 0.0 && c.y < 1.0,
            Kind::Mesh(_) => {
                self.charts[k].inv != Mat2::ZERO && c.x >= 0.0 && c.y >= 0.0 && c.x + c.y < 1.0
            }
        }
    }

    fn inside(&self, k: usize, c: Vec2) -> bool {
        match self.kind {
            Kind::Param(_) => c.min_element() >= -EPS && c.max_element() <= 1.0 + EPS,
            Kind::Mesh(_) => {
                self.charts[k].inv != Mat2::ZERO
                    && c.min_element() >= -EPS
                    && c.x + c.y <= 1.0 + EPS
            }
        }
    }

    /// The point of chart `k` at `o`: exact inside the chart; outside, on the tangent
    /// plane of the chart's nearest point (P + dP/dO·ΔO), with that point's normal.
    fn eval(&self, k: usize, o: Vec2) -> (SurfacePoint, bool) {
        let c = self.coords(k, o);
        let inside = self.inside(k, c);
        match self.kind {
            Kind::Param(g) => {
                let cc = c.clamp(Vec2::ZERO, Vec2::ONE);
                let mut sp = param_point(g, k, cc.x, cc.y);
                if !inside {
                    let d = o - sp.o;
                    sp.p += sp.dpdu * d.x + sp.dpdv * d.y;
                    sp.o = o;
                }
                (sp, inside)
            }
            Kind::Mesh(m) => {
                // Barycentric interpolation is affine: outside the triangle it extends the
                // triangle's plane (normals interpolated and renormalised).
                let b = Vec3::new(1.0 - c.x - c.y, c.x, c.y);
                let mut sp = m.interpolate(k, b);
                sp.n = sp.n.normalize_or(Vec3::Y);
                sp.o = o;
                (sp, inside)
            }
        }
    }

    /// The surface point at `o` for a strand rooted in chart `home`: the home chart's own
    /// point while `o` lies in it; beyond its edge, the chart (of those holding `o`, or
    /// `o` shifted by a whole period for surfaces closed in O) whose point is nearest to
    /// the home chart's tangent-plane continuation, if it is near enough to continue the
    /// surface; otherwise that continuation itself.
    pub fn point(&self, home: usize, o: Vec2) -> SurfacePoint {
        let (sp, inside) = self.eval(home, o);
        if inside {
            return sp;
        }
        // How far the continuation reaches past the chart: a neighbour's point must lie
        // within a fraction of that (plus a little) to be the same surface.
        let (edge, _) = self.eval(home, self.clamp_into(home, o));
        let reach = (sp.p - edge.p).length();
        let tol = 0.5 * reach + 1e-4 * (1.0 + edge.p.length());
        let mut best: Option<(f32, SurfacePoint)> = None;
        for shift in [
            Vec2::ZERO,
            Vec2::X,
            -Vec2::X,
            Vec2::Y,
            -Vec2::Y,
            Vec2::ONE,
            -Vec2::ONE,
            Vec2::new(1.0, -1.0),
            Vec2::new(-1.0, 1.0),
        ] {
            let q = o + shift;
            for &k in self.candidates(q) {
                let k = k as usize;
                if k == home && shift == Vec2::ZERO {
                    continue;
                }
                let c = self.coords(k, q);
                if !self.inside(k, c) {
                    continue;
                }
                let (mut p, _) = self.eval(k, q);
                let d = (p.p - sp.p).length();
                if d <= tol && best.as_ref().is_none_or(|(bd, _)| d < *bd) {
                    p.o = o;
                    best = Some((d, p));
                }
            }
        }
        best.map_or(sp, |(_, p)| p)
    }

    /// `o` moved to the nearest point of chart `k` (in chart coordinates).
    fn clamp_into(&self, k: usize, o: Vec2) -> Vec2 {
        let ch = &self.charts[k];
        let mut c = ch.inv * (o - ch.o0);
        match self.kind {
            Kind::Param(_) => c = c.clamp(Vec2::ZERO, Vec2::ONE),
            Kind::Mesh(_) => {
                c = c.max(Vec2::ZERO);
                let s = c.x + c.y;
                if s > 1.0 {
                    c /= s;
                }
            }
        }
        if ch.inv == Mat2::ZERO {
            return ch.o0;
        }
        ch.o0 + ch.inv.inverse() * c
    }

    /// Charts whose bounds may hold `o`.
    fn candidates(&self, o: Vec2) -> &[u32] {
        let rel = (o - self.grid_lo) / self.cell;
        if rel.x < -1e-3
            || rel.y < -1e-3
            || rel.x > self.grid_n.0 as f32 + 1e-3
            || rel.y > self.grid_n.1 as f32 + 1e-3
        {
            return &[];
        }
        let (i, j) = cell_of(self.grid_lo, self.cell, self.grid_n.0, o);
        &self.cells[j * self.grid_n.0 + i]
    }
}

fn cell_of(lo: Vec2, cell: Vec2, side: usize, o: Vec2) -> (usize, usize) {
    let r = ((o - lo) / cell).floor();
    let c = |x: f32| (x.max(0.0) as usize).min(side - 1);
    (c(r.x), c(r.y))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(s: &Surface) -> &dyn Parametric {
        match s.geometry() {
            GeometryRef::Param(g) => g,
            GeometryRef::Mesh(_) => panic!("{} is a mesh", s.name),
        }
    }

    #[test]
    fn a_chart_gives_back_the_points_of_the_surface() {
        for name in ["sphere", "teapot", "hat", "plane"] {
            let s = Surface::named(name).unwrap();
            let ch = Charts::new(&s);
            let g = param(&s);
            for k in 0..g.patch_count() {
                for (a, b) in [(0.3, 0.6), (0.9, 0.1), (0.5, 0.5)] {
                    let want = param_point(g, k, a, b);
                    assert!(ch.owns(k, want.o), "{name} patch {k}");
                    let got = ch.point(k, want.o);
                    assert!(
                        (got.p - want.p).length() < 1e-4,
                        "{name} {k}: {got:?} {want:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn points_past_a_chart_edge_continue_on_the_neighbour() {
        // Sphere: O_u wraps, so O_u = 1.02 is O_u = 0.02 of the same chart.
        let s = Surface::named("sphere").unwrap();
        let ch = Charts::new(&s);
        let g = param(&s);
        let want = param_point(g, 0, 0.02, 0.4);
        let got = ch.point(0, Vec2::new(1.02, 0.4));
        assert!((got.p - want.p).length() < 1e-4, "{got:?} vs {want:?}");
        // Teapot body: a point past patch 0's edge is on its neighbour, on the surface.
        let t = Surface::named("teapot").unwrap();
        let ch = Charts::new(&t);
        let g = param(&t);
        let (o0, a_s, a_t) = g.layout(0);
        let o = o0 + a_s * 0.5 + a_t * 1.03;
        let p = ch.point(0, o);
        let on = (0..g.patch_count()).any(|k| {
            let c = Mat2::from_cols(g.layout(k).1, g.layout(k).2).inverse() * (o - g.layout(k).0);
            (0.0..=1.0).contains(&c.x)
                && (0.0..=1.0).contains(&c.y)
                && (param_point(g, k, c.x, c.y).p - p.p).length() < 1e-4
        });
        assert!(on, "{p:?} is not on a neighbouring patch");
        // The plane's open edge: the tangent plane continues it.
        let pl = Surface::named("plane").unwrap();
        let ch = Charts::new(&pl);
        let p = ch.point(0, Vec2::new(1.25, 0.5));
        assert!((p.p - Vec3::new(1.5, 0.0, 0.0)).length() < 1e-5, "{p:?}");
    }
}
