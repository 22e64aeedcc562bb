//! Silhouette grafting (thesis 4.4): rays that cross the outer shell O_E but miss the inner
//! surface O_I (Table 3) read an edge light field M — a slab whose UV plane stands on the
//! texture's edge (M_u along the edge, M_v from the fur's base, 0, to its top, 1) with the
//! ST plane in front of it (as `lumitex author fur-edge` writes it, Fig 4.10).
//!
//! - M_u = (c·O_u) mod 1, (c·O_v) mod 1 or ((c·O_u) mod 1 + (k·O_v) mod 1)/2 ([`MuMode`]),
//!   and lumitex's seamless (c·O_u + k·O_v) mod 1 (the default, with c, k = the tiles);
//! - M_v: the thesis's chord form from the entry point P and exit point Q of the shell,
//!   M_v = |P − Q|/r — which is longest where the ray grazes the inner surface (the fur's
//!   base) and zero where it grazes the shell (the tips), so lumitex maps it as
//!   M_v = 1 − |P − Q|/r with r the chord at the base, 2·√(2·R·d + d²) for a local radius of
//!   curvature R ([`MvMode::Chord`]); or the exact height of the ray's closest approach
//!   above O_I over the local depth d ([`MvMode::Height`], one more ray); or, the default,
//!   the height at which the ray, descending through the fur from its entry into the shell,
//!   has become half opaque ([`MvMode::Visible`]): a ray grazing the base of the fur meets
//!   the hairs' upper parts first, long before its closest approach, so reading the base
//!   row there showed the dark roots as a line along every silhouette (measured against
//!   the reference renderer; `docs/reference.md`);
//! - (M_s, M_t) "in the same fashion as in the standard light texturing": the view vector in
//!   the edge's frame (x along the silhouette contour, z the outward normal, y into the
//!   fur), scaled by the world size of one edge field unit, followed back to the ST plane.
//!
//! "The intensity value from the edge light field is directly accessed and applied as a
//! transparency channel over the silhouette region": the edge field's premultiplied RGBA is
//! composited over the background, its opacity raised where the ray's chord through the
//! shell is longer than the captured strip of hairs ([`EdgeRay::opacity`]).

use glam::{Mat2, Vec2, Vec3};

use crate::error::{Error, Result};
use crate::lightfield::{Plane, Slab};

/// How M_u follows the surface coordinates (thesis 4.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MuMode {
    /// (c·O_u) mod 1.
    U(f32),
    /// (c·O_v) mod 1.
    V(f32),
    /// ((c·O_u) mod 1 + (k·O_v) mod 1) / 2.
    Average(f32, f32),
    /// (c·O_u + k·O_v) mod 1 — lumitex's addition: unlike the average it has no jump where
    /// one term wraps, so a periodic edge field shows no seam along the silhouette.
    Sum(f32, f32),
}

impl MuMode {
    /// Parses `u:C`, `v:C`, `avg:C,K` or `sum:C,K`.
    pub fn parse(s: &str) -> Result<MuMode> {
        let bad = || {
            Error::param(
                "mu",
                format!("'{s}' is not u:C, v:C, avg:C,K or sum:C,K (C, K positive numbers)"),
            )
        };
        let (kind, rest) = s.split_once(':').ok_or_else(bad)?;
        let nums: Vec<f32> = rest
            .split(',')
            .map(|x| x.trim().parse::<f32>().map_err(|_| bad()))
            .collect::<Result<_>>()?;
        if nums
            .iter()
            .any(|x| !(x.is_finite() && *x > 0.0 && *x <= 1e4))
        {
            return Err(bad());
        }
        match (kind, nums.as_slice()) {
            ("u", [c]) => Ok(MuMode::U(*c)),
            ("v", [c]) => Ok(MuMode::V(*c)),
            ("avg", [c, k]) => Ok(MuMode::Average(*c, *k)),
            ("sum", [c, k]) => Ok(MuMode::Sum(*c, *k)),
            _ => Err(bad()),
        }
    }

    /// M_u at surface coordinates `o`.
    #[inline]
    pub fn mu(&self, o: Vec2) -> f32 {
        match *self {
            MuMode::U(c) => (c * o.x).rem_euclid(1.0),
            MuMode::V(c) => (c * o.y).rem_euclid(1.0),
            MuMode::Average(c, k) => ((c * o.x).rem_euclid(1.0) + (k * o.y).rem_euclid(1.0)) / 2.0,
            MuMode::Sum(c, k) => (c * o.x + k * o.y).rem_euclid(1.0),
        }
    }

    /// dM_u/dO (ignoring the wrap).
    #[inline]
    fn gradient(&self) -> Vec2 {
        match *self {
            MuMode::U(c) => Vec2::new(c, 0.0),
            MuMode::V(c) => Vec2::new(0.0, c),
            MuMode::Average(c, k) => Vec2::new(c, k) / 2.0,
            MuMode::Sum(c, k) => Vec2::new(c, k),
        }
    }
}

/// How M_v is computed (see the module comment).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MvMode {
    /// Height of the closest approach over the local depth.
    Height,
    /// Height where the ray's opacity through the captured fur density reaches ½, walking
    /// down a parabolic path from the shell to the closest approach.
    Visible,
    /// 1 − |P − Q|/r; `None` for r = 2·√(2·R·d + d²) of the surface's radius R.
    Chord(Option<f32>),
}

impl MvMode {
    /// Parses `visible`, `height`, `chord` or `chord:R` (R > 0).
    pub fn parse(s: &str) -> Result<MvMode> {
        let bad = || {
            Error::param(
                "mv",
                format!("'{s}' is not visible, height, chord or chord:R (R > 0)"),
            )
        };
        match s.split_once(':') {
            None if s == "height" => Ok(MvMode::Height),
            None if s == "visible" => Ok(MvMode::Visible),
            None if s == "chord" => Ok(MvMode::Chord(None)),
            Some(("chord", r)) => match r.parse::<f32>() {
                Ok(r) if r.is_finite() && r > 0.0 => Ok(MvMode::Chord(Some(r))),
                _ => Err(bad()),
            },
            _ => Err(bad()),
        }
    }
}

/// An edge light field slab prepared for grafting.
#[derive(Clone, Copy, Debug)]
pub struct EdgeTexture {
    /// Height of the UV plane (the fur's top, in the edge field's units).
    top: f32,
    st_origin: Vec2,
    st_size: Vec2,
    /// Distance of the ST plane in front of the UV plane.
    distance: f32,
    /// Optical density of the captured strip (per edge-field unit of path) at
    /// [`DENSITY_ROWS`] heights from base to top, from the views straight into the strip.
    density: [f32; DENSITY_ROWS],
    /// ∫ density from the base to each row's centre ([`EdgeTexture::density_integral`]).
    cumulative: [f32; DENSITY_ROWS],
}

/// Heights at which [`EdgeTexture`] keeps the fur's optical density.
pub const DENSITY_ROWS: usize = 32;

/// Where a silhouette ray reads the edge light field (normalised slab coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeRay {
    pub u: f32,
    pub v: f32,
    pub s: f32,
    pub t: f32,
    /// How many edge strips deep the ray's chord through the shell is (≥ 1): the edge
    /// field's opacity α becomes 1 − (1 − α)^thickness (see [`EdgeRay::opacity`]).
    pub thickness: f32,
    /// Edge field units (normalised M_u, M_v) per world unit along the silhouette contour
    /// and up the fur: with a pixel's world size, its footprint in the edge field.
    pub per_world: Vec2,
}

/// A silhouette ray's edge field look-up before the wind's shift ([`EdgeTexture::view`]):
/// its ray but for (s, t), the unshifted point under it in the field's (M_u, M_v·top),
/// the offset from there back along the view to the ST plane, and the frame a shift is
/// measured in (x along the contour, z out; world lengths of one field unit along each).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeView {
    ray: EdgeRay,
    p: Vec2,
    to_st: Vec2,
    x: Vec3,
    z: Vec3,
    l: Vec2,
}

impl EdgeView {
    /// Where the ray reads the edge field (unshifted, from [`EdgeTexture::view`]).
    pub fn ray(&self) -> EdgeRay {
        self.ray
    }

    /// Edge field units per world unit along the contour and up the fur
    /// ([`EdgeRay::per_world`]: no shift moves it).
    pub fn per_world(&self) -> Vec2 {
        self.ray.per_world
    }

    /// The same view read at ST point `st` (normalised: where a shift moved it).
    pub fn at(&self, st: Vec2) -> EdgeView {
        EdgeView {
            ray: EdgeRay {
                s: st.x,
                t: st.y,
                ..self.ray
            },
            ..*self
        }
    }
}

/// The edge field's frame at a silhouette hit seen along unit `w`: x along the silhouette
/// contour, oriented so M_u grows along it, y into the fur (away from the eye), z the
/// outward normal; and dM_u/dx.
fn edge_axes(w: Vec3, h: &SilhouetteHit, mu: MuMode) -> (Vec3, Vec3, Vec3, f32) {
    let z = h.n;
    let mut x = z.cross(w).normalize_or(z.any_orthonormal_vector());
    // dO along x: least squares in the tangent plane, then dM_u/dx.
    let g = Mat2::from_cols(
        Vec2::new(h.dpdu.dot(h.dpdu), h.dpdu.dot(h.dpdv)),
        Vec2::new(h.dpdu.dot(h.dpdv), h.dpdv.dot(h.dpdv)),
    );
    let do_dx = if g.determinant().abs() > 1e-20 {
        g.inverse() * Vec2::new(h.dpdu.dot(x), h.dpdv.dot(x))
    } else {
        Vec2::ZERO
    };
    let mut dmu = mu.gradient().dot(do_dx);
    if dmu < 0.0 {
        x = -x;
        dmu = -dmu;
    }
    let mut y = z.cross(x);
    if y.dot(w) < 0.0 {
        y = -y;
    }
    (x, y, z, dmu)
}

/// The matrix taking world vectors into the edge field's frame (`edge_axes`) for a
/// silhouette ray along `w`: where a relightable edge field reads the light.
pub fn edge_frame(w: Vec3, h: &SilhouetteHit, mu: MuMode) -> glam::Mat3 {
    let (x, y, z, _) = edge_axes(w.normalize_or_zero(), h, mu);
    glam::Mat3::from_cols(x, y, z).transpose()
}

/// Depth of the strip of hairs an edge light field shows (lumitex's `fur-edge` default,
/// in patch units): the fur a ray crosses beside the edge in the capture.
pub const EDGE_STRIP_DEPTH: f32 = 0.2;

impl EdgeRay {
    /// The edge field's premultiplied sample with its opacity corrected for the chord: a
    /// ray grazing the base of the fur crosses far more hairs than the captured strip
    /// holds, so without this the background shows through at the fur's roots.
    #[inline]
    pub fn opacity(&self, e: glam::Vec4) -> glam::Vec4 {
        if self.thickness <= 1.0 || e.w <= 0.0 || e.w >= 1.0 {
            return e;
        }
        let a = 1.0 - (1.0 - e.w).powf(self.thickness);
        e * (a / e.w)
    }
}

/// What the tracer learnt about a silhouette ray.
#[derive(Clone, Copy, Debug)]
pub struct SilhouetteHit {
    /// Entry into and exit from the shell.
    pub p: Vec3,
    pub q: Vec3,
    /// Surface coordinates and derivatives of the inner surface under P, and its field
    /// coordinates and axes ([`crate::surface::SurfacePoint::f`]).
    pub o: Vec2,
    pub f: Vec2,
    pub f_axes: glam::Mat2,
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    /// Outward normal at the ray's closest approach.
    pub n: Vec3,
    /// Local shell depth d·scale and scale.
    pub depth: f32,
    pub scale: f32,
    /// Height of the closest approach above O_I (Height mode), in [0, depth].
    pub height: f32,
    /// The ray's height above O_I at a quarter, half and three quarters of its chord
    /// (Visible mode; all `height` otherwise).
    pub profile: [f32; 3],
    /// The fractions of the chord between which it runs through two sheets of fur at
    /// once (a crease, where two surfaces' furs overlap): there its optical depth
    /// grows twice as fast. Equal (0, 0): nowhere.
    pub overlap: [f32; 2],
}

impl EdgeTexture {
    /// Checks that `slab` has edge light field geometry: UV plane from the origin along +x
    /// (length 1) and +z (the fur's height), ST plane parallel to it at y < 0.
    pub fn new(slab: &Slab) -> Result<EdgeTexture> {
        let g = slab.geometry;
        let ok = |p: &Plane| {
            !p.at_infinity()
                && p.edge_a.y == 0.0
                && p.edge_a.z == 0.0
                && p.edge_a.x > 0.0
                && p.edge_b.x == 0.0
                && p.edge_b.y == 0.0
                && p.edge_b.z > 0.0
        };
        if !ok(&g.uv)
            || !ok(&g.st)
            || g.uv.origin != Vec3::ZERO
            || (g.uv.edge_a.x - 1.0).abs() > 1e-4
            || g.st.origin.y >= 0.0
        {
            return Err(Error::param(
                "edge light field",
                "the slab is not an edge light field (UV plane along x and z from the origin, ST plane parallel in front at y < 0; see lumitex author fur-edge)",
            ));
        }
        let top = g.uv.edge_b.z;
        let st_origin = Vec2::new(g.st.origin.x, g.st.origin.z);
        let st_size = Vec2::new(g.st.edge_a.x, g.st.edge_b.z);
        let density = strip_density(slab, top, st_origin.y, st_size.y);
        Ok(EdgeTexture {
            top,
            st_origin,
            st_size,
            distance: -g.st.origin.y,
            density,
            cumulative: cumulative_density(&density),
        })
    }

    /// The edge field coordinates for a silhouette ray with direction `w`. `shift` is a
    /// world-space displacement in the tangent plane (the wind moving the fur):
    /// [`EdgeTexture::view`], then [`EdgeTexture::shifted`] by it.
    pub fn map(
        &self,
        w: Vec3,
        h: &SilhouetteHit,
        mu: MuMode,
        mv: MvMode,
        radius: f32,
        shift: Vec3,
    ) -> EdgeRay {
        self.shifted(&self.view(w, h, mu, mv, radius), shift)
    }

    /// What [`EdgeTexture::map`] finds for a silhouette ray that does not depend on the
    /// wind's shift — its ray unshifted, and the frame a shift moves the point under it
    /// in. A still camera's frames reuse it and shift it anew.
    pub fn view(
        &self,
        w: Vec3,
        h: &SilhouetteHit,
        mu: MuMode,
        mv: MvMode,
        radius: f32,
    ) -> EdgeView {
        let w = w.normalize_or_zero();
        let (x, y, z, dmu) = edge_axes(w, h, mu);
        // World length of one edge field unit along x (and into the fur), and along z.
        let lx = (1.0 / dmu.max(1e-6)).min(h.depth * 50.0) * h.scale.max(1e-3);
        let lz = h.depth / self.top;
        let we = Vec3::new(w.dot(x) / lx, w.dot(y).max(1e-6) / lx, w.dot(z) / lz);
        let m_u = mu.mu(h.o);
        // A path through the fur is measured in the patch's own units: lz, the shell's
        // depth over the fur's captured height (the scale the fur's heights are laid
        // on; the patch is isotropic). Not in lx, M_u's rate along the contour, which
        // grows without bound where the contour runs across M_u's gradient (c·O_u +
        // k·O_v is constant along (k, −c)): there a long chord came out a fraction of a
        // strip deep and let the background through (the silhouette band along the
        // teapot's sides and the lid's back rim).
        let visible = (mv == MvMode::Visible).then(|| self.visible_height(h, lz));
        let m_v = match mv {
            MvMode::Height => h.height / h.depth.max(1e-12),
            MvMode::Visible => visible.map_or(0.0, |v| v.0),
            MvMode::Chord(r) => {
                let d = h.depth;
                let r = r.unwrap_or(2.0 * (2.0 * radius * d + d * d).sqrt());
                1.0 - (h.p - h.q).length() / r.max(1e-12)
            }
        }
        .clamp(0.0, 1.0);
        let thickness = match mv {
            // The whole chord's optical depth over the read row's: the sample's opacity
            // becomes 1 − exp(−τ) of the ray's own path through the fur.
            MvMode::Visible => {
                let tau = visible.map_or(0.0, |v| v.1);
                tau / (self.density_at(m_v) * EDGE_STRIP_DEPTH).max(1e-3)
            }
            _ => {
                let two = (h.overlap[1] - h.overlap[0]).clamp(0.0, 1.0);
                (h.p - h.q).length() * (1.0 + two) / (EDGE_STRIP_DEPTH * lz)
            }
        }
        .clamp(1.0, 64.0);
        let view = EdgeView {
            ray: EdgeRay {
                u: m_u,
                v: m_v,
                s: 0.0,
                t: 0.0,
                thickness,
                per_world: Vec2::new(1.0 / lx, 1.0 / h.depth.max(1e-12)),
            },
            p: Vec2::new(m_u, m_v * self.top),
            to_st: Vec2::new(we.x, we.z) * (self.distance / we.y),
            x,
            z,
            l: Vec2::new(lx, lz),
        };
        EdgeView {
            ray: self.shifted(&view, Vec3::ZERO),
            ..view
        }
    }

    /// The edge ray of view `v` (from this field's [`EdgeTexture::view`]) with the fur
    /// moved by world-space `shift` in the tangent plane: the point under the ray moves
    /// along the contour (x) and up the fur (z), and with it where the ray crosses the
    /// ST plane.
    pub fn shifted(&self, v: &EdgeView, shift: Vec3) -> EdgeRay {
        let p = v.p + Vec2::new(shift.dot(v.x) / v.l.x, shift.dot(v.z) / v.l.y);
        let st = p - v.to_st;
        let st = ((st - self.st_origin) / self.st_size).clamp(Vec2::ZERO, Vec2::ONE);
        EdgeRay {
            s: st.x,
            t: st.y,
            ..v.ray
        }
    }
}

impl EdgeTexture {
    /// The fur's optical density at height fraction `f` (linear between the rows).
    fn density_at(&self, f: f32) -> f32 {
        let x =
            (f.clamp(0.0, 1.0) * DENSITY_ROWS as f32 - 0.5).clamp(0.0, (DENSITY_ROWS - 1) as f32);
        let i = (x as usize).min(DENSITY_ROWS - 2);
        let t = x - i as f32;
        self.density[i] * (1.0 - t) + self.density[i + 1] * t
    }

    /// ∫₀ˣ κ: the integral of [`Self::density_at`] from the base to height fraction `x`
    /// (clamped to [0, 1]), exact for its piecewise-linear κ.
    fn density_integral(&self, x: f32) -> f32 {
        const R: f32 = DENSITY_ROWS as f32;
        let x = x.clamp(0.0, 1.0);
        let first = 0.5 / R;
        if x <= first {
            return self.density[0] * x;
        }
        let last = 1.0 - first;
        let y = (x.min(last) * R - 0.5).max(0.0);
        let i = (y as usize).min(DENSITY_ROWS - 2);
        let t = y - i as f32;
        let (a, b) = (self.density[i], self.density[i + 1]);
        let within = self.cumulative[i] + (a * t + 0.5 * (b - a) * t * t) / R;
        within + self.density[DENSITY_ROWS - 1] * (x - last).max(0.0)
    }

    /// The height fraction where [`Self::density_integral`] reaches `k` (the least one,
    /// where κ is zero over a stretch); 1 beyond the top.
    fn density_integral_inverse(&self, k: f32) -> f32 {
        const R: f32 = DENSITY_ROWS as f32;
        let first = 0.5 / R;
        let c = &self.cumulative;
        if k <= c[0] {
            return if self.density[0] > 0.0 {
                (k / self.density[0]).clamp(0.0, first)
            } else {
                0.0
            };
        }
        if k >= c[DENSITY_ROWS - 1] {
            let d = self.density[DENSITY_ROWS - 1];
            let over = if d > 0.0 {
                (k - c[DENSITY_ROWS - 1]) / d
            } else {
                0.0
            };
            return (1.0 - first + over).min(1.0);
        }
        // The row whose stretch holds k, then its quadratic a·t + ½(b − a)·t² = R·Δk,
        // in the form that is stable for b ≈ a.
        let i = (c.partition_point(|&v| v < k) - 1).min(DENSITY_ROWS - 2);
        let (a, b) = (self.density[i], self.density[i + 1]);
        let dk = (k - c[i]) * R;
        let root = (a * a + 2.0 * (b - a) * dk).max(0.0).sqrt();
        let t = if a + root > 0.0 {
            (2.0 * dk / (a + root)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (i as f32 + 0.5 + t) / R
    }

    /// [`MvMode::Visible`]: the ray's height along its chord P → Q runs piecewise
    /// linearly through d (the shell) at both ends and the measured heights at a quarter,
    /// half and three quarters of it; its optical depth grows by κ(h/d)·ds/l (κ the strip's
    /// captured density, l the world length of an edge field unit), twice that where two
    /// sheets of fur overlap. M_v is h/d where the transmittance from P falls to ½, or the
    /// lowest height over d if it never does. Also returns the whole chord's optical depth.
    ///
    /// Integrated in closed form: on a stretch where h runs linearly from h_a to h_b over
    /// Δf of the chord, ∫κ(h(f)) df = Δf·(K(h_b) − K(h_a))/(h_b − h_a) with K the
    /// integral of κ over height ([`Self::density_integral`]), and the half point inverts
    /// K ([`Self::density_integral_inverse`]). Was a 24-step midpoint sum (a third of a
    /// still camera's frame in `EdgeTexture::map`); the sum converges to this.
    fn visible_height(&self, h: &SilhouetteHit, l: f32) -> (f32, f32) {
        let d = h.depth.max(1e-12);
        let len = (h.p - h.q).length();
        let knots = [
            1.0,
            h.profile[0].clamp(0.0, d) / d,
            h.profile[1].clamp(0.0, d) / d,
            h.profile[2].clamp(0.0, d) / d,
            1.0,
        ];
        let lowest = knots[1..4].iter().fold(1.0f32, |a, &b| a.min(b));
        if len <= 0.0 || l.is_nan() || l <= 0.0 {
            return (lowest, 0.0);
        }
        // Height over d at f along the chord.
        let height = |f: f32| {
            let x = (f.clamp(0.0, 1.0) * 4.0).min(3.9999);
            let i = x as usize;
            knots[i] + (knots[i + 1] - knots[i]) * (x - i as f32)
        };
        // The stretches: between the knots, and split where two sheets of fur start and
        // end overlapping (there the second's density adds to the first's, at the same
        // height: a crease is as deep on both sides).
        let [o0, o1] = h.overlap.map(|o| o.clamp(0.0, 1.0));
        let mut cuts = [0.0, 0.25, 0.5, 0.75, 1.0, o0, o1];
        cuts.sort_by(f32::total_cmp);
        let per_f = len / l;
        let half = std::f32::consts::LN_2;
        let mut tau = 0.0;
        let mut visible = None;
        let (mut ha, mut ka) = (1.0, self.density_integral(1.0));
        for w in cuts.windows(2) {
            let (fa, fb) = (w[0], w[1]);
            if fb <= fa {
                continue;
            }
            let hb = height(fb);
            let kb = self.density_integral(hb);
            let mid = 0.5 * (fa + fb);
            let sheets = if mid >= o0 && mid < o1 { 2.0 } else { 1.0 };
            // τ per unit of ∫κ dh on this stretch (∞ where h is level: then κ(h_a)·Δf).
            let dh = hb - ha;
            let level = dh.abs() < 1e-6;
            let dt = if level {
                self.density_at(ha) * (fb - fa)
            } else {
                (kb - ka) / dh * (fb - fa)
            } * per_f
                * sheets;
            if visible.is_none() && tau + dt >= half && dt > 0.0 {
                visible = Some(if level {
                    ha
                } else {
                    // K(h*) − K(h_a) = (ln 2 − τ)·(h_b − h_a)/(Δf·len/l·sheets).
                    let k = ka + (half - tau) / dt * (kb - ka);
                    self.density_integral_inverse(k)
                        .clamp(ha.min(hb), ha.max(hb))
                });
            }
            tau += dt;
            (ha, ka) = (hb, kb);
        }
        (visible.unwrap_or(lowest), tau)
    }
}

/// ∫ κ from the base to each row's centre of `density` (height fractions): κ is
/// constant below the first centre and linear between centres ([`EdgeTexture::density_at`]).
fn cumulative_density(density: &[f32; DENSITY_ROWS]) -> [f32; DENSITY_ROWS] {
    let r = DENSITY_ROWS as f32;
    let mut c = [0.0; DENSITY_ROWS];
    c[0] = density[0] * 0.5 / r;
    for i in 1..DENSITY_ROWS {
        c[i] = c[i - 1] + 0.5 * (density[i - 1] + density[i]) / r;
    }
    c
}

/// Optical density −ln(1 − ᾱ)/strip depth of an edge light field at [`DENSITY_ROWS`]
/// heights: ᾱ the mean opacity over u and s of row v seen from the camera row at v's own
/// height (the view straight into the strip).
fn strip_density(slab: &Slab, top: f32, st_z0: f32, st_zsize: f32) -> [f32; DENSITY_ROWS] {
    let c = slab.counts();
    let mut out = [0.0; DENSITY_ROWS];
    if c.nu == 0 || c.nv == 0 || c.ns == 0 || c.nt == 0 {
        return out;
    }
    for (i, o) in out.iter_mut().enumerate() {
        let f = (i as f32 + 0.5) / DENSITY_ROWS as f32;
        let v = ((f * c.nv as f32) as u32).min(c.nv - 1);
        let z = f * top;
        let t = (((z - st_z0) / st_zsize * c.nt as f32 - 0.5)
            .round()
            .max(0.0) as u32)
            .min(c.nt - 1);
        let (mut sum, mut n) = (0.0f64, 0u32);
        for s in 0..c.ns {
            // Row v of camera (s, t) over u: read in place from plain samples (a VQ
            // slab's through its codebook, without decoding the whole slab).
            let row = slab.vq().is_none().then(|| {
                let start = c.index(0, v, s, t);
                &slab.samples()[start..start + c.nu as usize]
            });
            for u in 0..c.nu {
                let a = match row {
                    Some(r) => r[u as usize][3],
                    None => slab.get(u, v, s, t)[3],
                };
                sum += f64::from(a) / 255.0;
                n += 1;
            }
        }
        let alpha = (sum / f64::from(n.max(1))) as f32;
        *o = -(1.0 - alpha).max(1e-3).ln() / EDGE_STRIP_DEPTH;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::author::capture::edge_geometry;
    use crate::lightfield::Counts;

    fn hit(height: f32) -> SilhouetteHit {
        SilhouetteHit {
            p: Vec3::new(1.0, -0.3, 0.0),
            q: Vec3::new(1.0, 0.3, 0.0),
            o: Vec2::new(0.3, 0.6),
            f: Vec2::new(0.3, 0.6),
            f_axes: glam::Mat2::IDENTITY,
            dpdu: Vec3::new(0.0, 0.0, 6.0),
            dpdv: Vec3::new(0.0, 3.0, 0.0),
            n: Vec3::X,
            depth: 0.2,
            scale: 1.0,
            height,
            profile: [height; 3],
            overlap: [0.0; 2],
        }
    }

    #[test]
    fn mu_modes_and_parsing() {
        let o = Vec2::new(0.3, 0.8);
        assert!((MuMode::U(5.0).mu(o) - 0.5).abs() < 1e-5);
        assert!((MuMode::V(2.0).mu(o) - 0.6).abs() < 1e-5);
        assert!((MuMode::Average(5.0, 2.0).mu(o) - 0.55).abs() < 1e-5);
        assert_eq!(MuMode::parse("avg:5,2").unwrap(), MuMode::Average(5.0, 2.0));
        assert_eq!(MuMode::parse("u:3").unwrap(), MuMode::U(3.0));
        assert_eq!(MuMode::parse("sum:8,6").unwrap(), MuMode::Sum(8.0, 6.0));
        assert!((MuMode::Sum(5.0, 2.0).mu(o) - 0.1).abs() < 1e-5);
        for bad in ["w:2", "u:-1", "u:nan", "avg:1", "u", "v:1,2"] {
            assert!(MuMode::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_head_on_silhouette_ray_reads_the_straight_view() {
        // Looking along +y at a contour whose normal is +x: x_e along the contour, the view
        // has no component along x or z, so (s, t) is the ST point straight in front of
        // (M_u, M_v) and M_v is the height fraction.
        let slab = Slab::new(edge_geometry(0.2, 1.0, 0.25), Counts::new(2, 2, 2, 2)).unwrap();
        let e = EdgeTexture::new(&slab).unwrap();
        let r = e.map(
            Vec3::Y,
            &hit(0.05),
            MuMode::V(1.0),
            MvMode::Height,
            1.0,
            Vec3::ZERO,
        );
        assert!((r.v - 0.25).abs() < 1e-5, "{r:?}");
        assert!((r.u - 0.6).abs() < 1e-5);
        assert!((r.s - (0.6 + 0.25) / 1.5).abs() < 1e-5, "{r:?}");
        assert!(
            (r.t - (0.25 * 0.2 + 0.25 * 0.2) / (0.2 * 1.5)).abs() < 1e-5,
            "{r:?}"
        );
        // The chord form: the chord at the base gives 0, no chord gives 1.
        let mut h = hit(0.0);
        let r0 = 2.0 * (2.0 * 1.0 * 0.2f32 + 0.04).sqrt();
        h.q = h.p + Vec3::Y * r0;
        let base = e.map(
            Vec3::Y,
            &h,
            MuMode::V(1.0),
            MvMode::Chord(None),
            1.0,
            Vec3::ZERO,
        );
        assert!(base.v.abs() < 1e-5, "{base:?}");
        h.q = h.p;
        let tip = e.map(
            Vec3::Y,
            &h,
            MuMode::V(1.0),
            MvMode::Chord(None),
            1.0,
            Vec3::ZERO,
        );
        assert!((tip.v - 1.0).abs() < 1e-5);
    }

    /// An edge light field 0.2 high of one colour, opacity `alpha` through the strip.
    fn strip(alpha: u8) -> Slab {
        let g = edge_geometry(0.2, 1.0, 0.25);
        let mut slab = Slab::new(g, Counts::new(2, 8, 2, 2)).unwrap();
        for px in slab.samples_mut() {
            *px = [100, 60, 30, alpha];
        }
        slab
    }

    /// A chord 0.6 long dipping to 0.02 above the surface (depth 0.2).
    fn grazing_chord() -> SilhouetteHit {
        let mut h = hit(0.02);
        h.profile = [0.08, 0.02, 0.08];
        h.q = h.p + Vec3::Y * 0.6;
        h
    }

    #[test]
    fn visible_height_is_where_a_grazing_ray_turns_half_opaque() {
        let empty = strip(0);
        let dense = strip(200);
        let h = grazing_chord();
        let map = |slab: &Slab| {
            EdgeTexture::new(slab).unwrap().map(
                Vec3::Y,
                &h,
                MuMode::U(6.0),
                MvMode::Visible,
                1.0,
                Vec3::ZERO,
            )
        };
        // No fur captured: nothing stops the ray, M_v is its lowest point, as in Height.
        let e = map(&empty);
        assert!((e.v - 0.1).abs() < 1e-5 && e.thickness == 1.0, "{e:?}");
        // Dense fur (α = 200/255 through a strip): the ray is half opaque soon after it
        // enters at the top, far above its lowest point; and it is far thicker than a strip.
        let d = map(&dense);
        let kappa = -(1.0f32 - 200.0 / 255.0).ln() / EDGE_STRIP_DEPTH;
        // M_u = 6·O_u and dP/dO_u = 6: one edge unit is one world unit along the contour.
        // Transmittance ½ after ln2/κ units along the chord, on its first linear piece.
        let s = std::f32::consts::LN_2 / kappa;
        let want = (0.2 + (0.08 - 0.2) * (s / 0.15)) / 0.2;
        assert!(d.v > 0.5 && (d.v - want).abs() < 1e-4, "{d:?} want {want}");
        // The whole chord (0.6 units at density κ) over one strip's optical depth.
        let thick = 0.6 * kappa / (kappa * EDGE_STRIP_DEPTH);
        assert!((d.thickness - thick).abs() < 0.1, "{d:?} want {thick}");
    }

    /// An edge texture whose strip has density `f(row)` (and its integral to match).
    fn with_density(f: impl Fn(usize) -> f32) -> EdgeTexture {
        let mut e = EdgeTexture::new(&strip(200)).unwrap();
        e.density = std::array::from_fn(f);
        e.cumulative = cumulative_density(&e.density);
        e
    }

    /// The midpoint sum of [`EdgeTexture::visible_height`]'s integral in `steps` steps:
    /// what it computed before its closed form (in 24).
    fn visible_by_steps(e: &EdgeTexture, h: &SilhouetteHit, l: f32, steps: usize) -> (f32, f32) {
        let d = h.depth;
        let knots = [d, h.profile[0], h.profile[1], h.profile[2], d].map(|k| k / d);
        let height = |f: f32| {
            let x = (f * 4.0).min(3.9999);
            let i = x as usize;
            knots[i] + (knots[i + 1] - knots[i]) * (x - i as f32)
        };
        let len = (h.p - h.q).length();
        let (df, half) = (1.0 / steps as f32, std::f32::consts::LN_2);
        let (mut tau, mut visible) = (0.0f32, None);
        for k in 0..steps {
            let f0 = k as f32 * df;
            let mid = f0 + 0.5 * df;
            let two = mid >= h.overlap[0] && mid < h.overlap[1];
            let dt = e.density_at(height(mid)) * df * len / l * if two { 2.0 } else { 1.0 };
            if visible.is_none() && tau + dt >= half {
                visible = Some(height(f0 + (half - tau) / dt * df));
            }
            tau += dt;
        }
        let lowest = knots[1..4].iter().fold(1.0f32, |a, &b| a.min(b));
        (visible.unwrap_or(lowest), tau)
    }

    /// The closed form is the limit of the midpoint sum it replaced: on fur whose density
    /// varies with height (none at all over a stretch, a step, a peak), for chords that
    /// dip and rise unevenly, through two sheets over part of their length or not, and
    /// fur thin enough that the ray never turns half opaque, 20 000 midpoint steps agree
    /// with it to 1e-3 in M_v and 1e-3 relative in optical depth; the 24 steps of before
    /// do not (the test's own check that it can tell).
    #[test]
    fn visible_height_in_closed_form_is_the_limit_of_the_midpoint_sum() {
        let e = with_density(|i| {
            let x = i as f32 / (DENSITY_ROWS - 1) as f32;
            match i {
                0..=3 => 0.0,
                4..=11 => 30.0 * x,
                12..=19 => 2.0 + 60.0 * (x - 0.35).powi(2),
                20 => 80.0,
                _ => 5.0,
            }
        });
        let mut coarse_off = 0.0f32;
        for (profile, overlap) in [
            ([0.08, 0.02, 0.08], [0.0, 0.0]),
            ([0.15, 0.01, 0.12], [0.3, 0.7]),
            ([0.19, 0.05, 0.005], [0.1, 0.45]),
            ([0.2, 0.2, 0.2], [0.0, 0.0]),
            ([0.1, 0.1, 0.18], [0.6, 1.0]),
        ] {
            let mut h = grazing_chord();
            h.profile = profile;
            h.overlap = overlap;
            for l in [0.02f32, 0.1, 0.5, 4.0, 40.0] {
                let (v, tau) = e.visible_height(&h, l);
                let (v2, tau2) = visible_by_steps(&e, &h, l, 20_000);
                let ctx = format!("{profile:?} {overlap:?} l {l}: {v} {tau} / {v2} {tau2}");
                assert!((v - v2).abs() < 1e-3, "{ctx}");
                assert!((tau - tau2).abs() <= 1e-3 * tau2.max(1e-3), "{ctx}");
                let (v24, _) = visible_by_steps(&e, &h, l, 24);
                coarse_off = coarse_off.max((v24 - v2).abs());
            }
        }
        assert!(coarse_off > 1e-3, "{coarse_off}");
    }

    #[test]
    fn the_density_integral_and_its_inverse_agree() {
        let e = with_density(|i| {
            if (8..14).contains(&i) {
                0.0
            } else {
                1.0 + i as f32
            }
        });
        // K against a fine sum of κ, and K⁻¹(K(x)) = x outside κ's empty stretch.
        let fine = |x: f32| {
            let n = 20_000;
            (0..n)
                .map(|k| e.density_at((k as f32 + 0.5) / n as f32 * x) * x / n as f32)
                .sum::<f32>()
        };
        for k in 0..=50 {
            let x = k as f32 / 50.0;
            let kx = e.density_integral(x);
            assert!((kx - fine(x)).abs() < 1e-3 * kx.max(1.0), "{x}: {kx}");
            let empty = (8.5 / 32.0..=13.5 / 32.0).contains(&x);
            if !empty {
                let back = e.density_integral_inverse(kx);
                assert!((back - x).abs() < 1e-4, "{x} -> {kx} -> {back}");
            }
        }
        // Over the empty stretch the inverse gives its start, the least height there.
        let k = e.density_integral(0.35);
        let start = e.density_integral_inverse(k);
        assert!(
            start < 0.35 && e.density_integral(start) >= k - 1e-5,
            "{start}"
        );
    }

    /// How much fur a chord crosses is the fur's and the chord's, not M_u's: the same
    /// chord read with M_u running fast along the contour, slowly, or not at all (the
    /// contour across M_u's gradient, where c·O_u + k·O_v is constant) gets the same
    /// M_v and the same thickness, in the patch's units (the shell's depth over the
    /// fur's captured height). Measured in M_u's units, the still contour's chord was a
    /// tenth of a strip deep and showed the background (the teapot lid's back rim).
    #[test]
    fn a_chord_is_as_thick_however_fast_m_u_runs_along_the_contour() {
        let e = EdgeTexture::new(&strip(200)).unwrap();
        let h = grazing_chord();
        // The contour runs along dP/dO_u (z): U(c) moves c/6 of M_u per world unit
        // along it, V(1) none.
        for mv in [MvMode::Visible, MvMode::Chord(None), MvMode::Height] {
            let read = |mu| e.map(Vec3::Y, &h, mu, mv, 1.0, Vec3::ZERO);
            let base = read(MuMode::U(6.0));
            for mu in [MuMode::U(60.0), MuMode::U(0.6), MuMode::V(1.0)] {
                let r = read(mu);
                assert_eq!(
                    (r.v, r.thickness),
                    (base.v, base.thickness),
                    "{mv:?} {mu:?}"
                );
            }
            if mv != MvMode::Visible {
                // 0.6 world units through fur 0.2 deep, captured 0.2 high: 0.6 patch
                // units, three strips.
                assert!((base.thickness - 3.0).abs() < 1e-4, "{mv:?} {base:?}");
            }
        }
        // Twice the shell's depth over the same captured fur: patch units twice as
        // long, the same chord half as many strips.
        let mut deep = h;
        deep.depth = 0.4;
        let r = e.map(
            Vec3::Y,
            &deep,
            MuMode::U(6.0),
            MvMode::Chord(None),
            1.0,
            Vec3::ZERO,
        );
        assert!((r.thickness - 1.5).abs() < 1e-4, "{r:?}");
    }

    /// A chord that runs through two sheets of fur at once crosses twice the fur there:
    /// all along it, twice the thickness; and it turns half opaque sooner, higher up.
    #[test]
    fn a_chord_through_two_sheets_of_fur_is_twice_as_thick() {
        let e = EdgeTexture::new(&strip(120)).unwrap();
        let h = grazing_chord();
        let mut two = h;
        two.overlap = [0.0, 1.0];
        let mut half = h;
        half.overlap = [0.25, 0.75];
        for mv in [MvMode::Visible, MvMode::Chord(None), MvMode::Height] {
            let read = |h: &SilhouetteHit| e.map(Vec3::Y, h, MuMode::U(6.0), mv, 1.0, Vec3::ZERO);
            let (one, both, part) = (read(&h), read(&two), read(&half));
            if mv == MvMode::Visible {
                assert!(
                    both.v > one.v && both.thickness > one.thickness,
                    "{one:?} {both:?}"
                );
                assert!(part.thickness > one.thickness && part.thickness < both.thickness);
            } else {
                assert!(
                    (both.thickness - 2.0 * one.thickness).abs() < 1e-4,
                    "{mv:?}"
                );
                assert!(
                    (part.thickness - 1.5 * one.thickness).abs() < 1e-4,
                    "{mv:?}"
                );
                assert_eq!(both.v, one.v, "{mv:?}");
            }
        }
    }

    #[test]
    fn longer_chords_are_more_opaque_and_opaque_stays_opaque() {
        let r = |thickness| EdgeRay {
            per_world: Vec2::ONE,
            u: 0.0,
            v: 0.0,
            s: 0.0,
            t: 0.0,
            thickness,
        };
        let e = glam::Vec4::new(0.2, 0.1, 0.05, 0.5);
        assert_eq!(r(1.0).opacity(e), e);
        let two = r(2.0).opacity(e);
        assert!(
            (two.w - 0.75).abs() < 1e-6 && (two.x / two.w - 0.4).abs() < 1e-6,
            "{two}"
        );
        let full = glam::Vec4::new(0.3, 0.2, 0.1, 1.0);
        assert_eq!(r(9.0).opacity(full), full);
    }

    #[test]
    fn looking_down_on_a_contour_moves_t() {
        let slab = Slab::new(edge_geometry(0.2, 1.0, 0.25), Counts::new(2, 2, 2, 2)).unwrap();
        let e = EdgeTexture::new(&slab).unwrap();
        let level = e.map(
            Vec3::Y,
            &hit(0.1),
            MuMode::V(1.0),
            MvMode::Height,
            1.0,
            Vec3::ZERO,
        );
        let down = e.map(
            Vec3::new(-0.1, 1.0, 0.0),
            &hit(0.1),
            MuMode::V(1.0),
            MvMode::Height,
            1.0,
            Vec3::ZERO,
        );
        // A view going down (−x = into the surface) came from higher up: larger t.
        assert!(down.t > level.t + 1e-3, "{level:?} {down:?}");
        assert!(EdgeTexture::new(
            &Slab::new(
                crate::author::capture::texture_geometry(1.0, 0.5),
                Counts::new(2, 2, 2, 2)
            )
            .unwrap()
        )
        .is_err());
    }
}
