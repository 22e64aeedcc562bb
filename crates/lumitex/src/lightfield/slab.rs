//! The light slab (thesis 2.2.1, Fig 2.3; Levoy & Hanrahan 1996): two parallelograms,
//! the UV focal plane at the captured surface and the ST camera plane furthest from it,
//! with a grid of RGBA8 samples over both. A light field is a list of slabs.

use glam::{Vec2, Vec3};

use crate::error::{Error, Limits, Result};
use std::path::Path;

/// A ray: origin and direction (not necessarily unit length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Ray { origin, dir }
    }
    /// The point at parameter `t`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// What a [`Plane`]'s coordinates (a, b) ∈ [0, 1]² stand for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlaneKind {
    /// The points of the parallelogram `origin + a·edge_a + b·edge_b`.
    Finite,
    /// The same expression read as a set of *directions* (homogeneous w = 0 in `.lif`
    /// geometry): a ray meets such a plane at the point at infinity of its direction.
    /// Directions within 90° of the plane's normal only, and grazing ones never.
    AtInfinity,
    /// Every direction of the hemisphere around `origin` (the pole), to grazing: (a, b)
    /// → the square [−1, 1]² → Shirley & Chiu's concentric disk (radius r, angle φ from
    /// `edge_a` towards `edge_b`) → the polar angle θ = r·90° ([`hemisphere_direction`]).
    /// Angles are spaced evenly, so grazing views are sampled as finely as near-normal
    /// ones. The three vectors must be mutually orthogonal; their lengths do not change
    /// the directions but name the finite ST plane a light texture's warps displace:
    /// at height |origin|, |edge_a| × |edge_b| in size (thesis 4.1, 3.2).
    Hemisphere,
}

impl PlaneKind {
    /// The kind's number in `.lfz` and image-grid geometry: 0 finite, 1 at infinity,
    /// 2 hemisphere.
    pub fn code(self) -> u8 {
        match self {
            PlaneKind::Finite => 0,
            PlaneKind::AtInfinity => 1,
            PlaneKind::Hemisphere => 2,
        }
    }
    /// The kind of a [`PlaneKind::code`], `None` for an unknown number.
    pub fn from_code(c: u8) -> Option<Self> {
        [
            PlaneKind::Finite,
            PlaneKind::AtInfinity,
            PlaneKind::Hemisphere,
        ]
        .into_iter()
        .find(|k| k.code() == c)
    }
}

/// A parallelogram `origin + a·edge_a + b·edge_b`, (a, b) ∈ [0, 1]², or a set of
/// directions ([`PlaneKind`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub origin: Vec3,
    /// Direction of increasing first coordinate (u on the UV plane, s on the ST plane).
    pub edge_a: Vec3,
    /// Direction of increasing second coordinate (v or t).
    pub edge_b: Vec3,
    pub kind: PlaneKind,
}

/// What a ray meets on a plane: the plane coordinates and the ray parameter
/// (`f32::INFINITY` for a plane at infinity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneHit {
    pub a: f32,
    pub b: f32,
    pub t: f32,
}

impl Plane {
    /// A finite parallelogram.
    pub fn new(origin: Vec3, edge_a: Vec3, edge_b: Vec3) -> Self {
        Plane {
            origin,
            edge_a,
            edge_b,
            kind: PlaneKind::Finite,
        }
    }

    /// The hemisphere of directions around `pole` ([`PlaneKind::Hemisphere`]), with the
    /// tangent axes `edge_a` and `edge_b` (all three mutually orthogonal).
    pub fn hemisphere(pole: Vec3, edge_a: Vec3, edge_b: Vec3) -> Self {
        Plane {
            origin: pole,
            edge_a,
            edge_b,
            kind: PlaneKind::Hemisphere,
        }
    }

    /// Whether the plane holds directions rather than points.
    pub fn at_infinity(&self) -> bool {
        self.kind != PlaneKind::Finite
    }

    /// The point (or direction) at plane coordinates (a, b).
    pub fn point(&self, a: f32, b: f32) -> Vec3 {
        match self.kind {
            PlaneKind::Hemisphere => {
                let d = hemisphere_direction(a, b);
                self.edge_a.normalize() * d.x
                    + self.edge_b.normalize() * d.y
                    + self.origin.normalize() * d.z
            }
            _ => self.origin + self.edge_a * a + self.edge_b * b,
        }
    }

    /// ST coordinates (a, b) of this camera plane displaced by a warp's `ds` (thesis 3.2,
    /// Eq. I(x, y, t′) = L(u, v, s + dispS, t + dispT)): (a, b) + ds on a finite plane or
    /// a plane at infinity; on a hemisphere of directions, the view the same displacement
    /// of the ST plane it names would give ([`warp_view`]) — adding ds to the concentric
    /// map's coordinates instead would swing views by up to 90° and pile them at the
    /// grazing border. `ds` = 0 returns (a, b) unchanged, to the bit.
    pub fn displaced(&self, a: f32, b: f32, ds: Vec2) -> (f32, f32) {
        if self.kind != PlaneKind::Hemisphere {
            return (a + ds.x, b + ds.y);
        }
        if ds == Vec2::ZERO {
            return (a, b);
        }
        let size = Vec2::new(self.edge_a.length(), self.edge_b.length());
        let moved = warp_view(hemisphere_direction(a, b), ds, size, self.origin.length());
        hemisphere_coords(moved).map_or((a, b), |c| (c.x, c.y))
    }

    /// Unnormalised normal `edge_a × edge_b`.
    pub fn normal(&self) -> Vec3 {
        self.edge_a.cross(self.edge_b)
    }

    /// Centre of the parallelogram.
    pub fn centre(&self) -> Vec3 {
        self.point(0.5, 0.5)
    }

    /// Checks that the plane is usable: finite numbers and non-parallel edges.
    pub fn validate(&self, file: &Path, field: &str) -> Result<()> {
        let all = [self.origin, self.edge_a, self.edge_b];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(Error::format(
                file,
                field,
                "geometry is not finite (NaN or inf)",
            ));
        }
        let n = self.normal();
        let scale = self.edge_a.length() * self.edge_b.length();
        if scale.is_nan() || scale <= 0.0 || n.length() <= 1e-9 * scale {
            return Err(Error::format(
                file,
                field,
                "edges are zero or parallel: the parallelogram has no area",
            ));
        }
        if self.kind == PlaneKind::Hemisphere {
            let (a, b, o) = (
                self.edge_a.normalize(),
                self.edge_b.normalize(),
                self.origin.normalize_or_zero(),
            );
            if o == Vec3::ZERO
                || a.dot(b).abs() > 1e-4
                || a.dot(o).abs() > 1e-4
                || b.dot(o).abs() > 1e-4
            {
                return Err(Error::format(
                    file,
                    field,
                    "hemisphere of directions: its pole and axes must be non-zero and mutually orthogonal",
                ));
            }
        }
        if self.kind == PlaneKind::AtInfinity
            && self.origin.dot(n).abs() <= 1e-9 * scale * self.origin.length()
        {
            return Err(Error::format(
                file,
                field,
                "plane at infinity: its directions span a plane through the origin",
            ));
        }
        Ok(())
    }
}

/// A plane prepared for fast ray intersection: normal and dual edge vectors, so that a
/// point x on the plane has coordinates a = da·(x − o), b = db·(x − o).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlaneFrame {
    origin: Vec3,
    normal: Vec3,
    unit_normal: Vec3,
    da: Vec3,
    db: Vec3,
    kind: PlaneKind,
}

impl PlaneFrame {
    pub(crate) fn new(p: &Plane) -> Self {
        let n = p.normal();
        let bn = p.edge_b.cross(n);
        let na = n.cross(p.edge_a);
        let hemisphere = p.kind == PlaneKind::Hemisphere;
        PlaneFrame {
            origin: p.origin,
            normal: n,
            // A hemisphere's normal is its pole (whatever the handedness of its axes), and
            // its duals are its unit axes (they are orthogonal): the hemisphere's frame.
            unit_normal: if hemisphere {
                p.origin.normalize_or_zero()
            } else {
                n.normalize_or_zero()
            },
            da: if hemisphere {
                p.edge_a.normalize_or_zero()
            } else {
                bn / p.edge_a.dot(bn)
            },
            db: if hemisphere {
                p.edge_b.normalize_or_zero()
            } else {
                na / p.edge_b.dot(na)
            },
            kind: p.kind,
        }
    }

    /// Intersects a ray. A finite plane: solve n·(o_r + λd − o) = 0. A plane at infinity:
    /// find μ with μd = o + a·edge_a + b·edge_b (projective, either sign of μ). A
    /// hemisphere: the ray's direction (or its opposite, whichever lies on the pole's
    /// side) in [`hemisphere_coords`].
    #[inline]
    pub(crate) fn hit(&self, ray: &Ray) -> Option<PlaneHit> {
        if self.kind == PlaneKind::Hemisphere {
            // The direction in the hemisphere's frame (unit axes, kept in da and db).
            let d = Vec3::new(
                ray.dir.dot(self.da),
                ray.dir.dot(self.db),
                ray.dir.dot(self.unit_normal),
            );
            let d = if d.z < 0.0 { -d } else { d };
            let c = hemisphere_coords(d)?;
            return Some(PlaneHit {
                a: c.x,
                b: c.y,
                t: f32::INFINITY,
            });
        }
        let nd = self.normal.dot(ray.dir);
        if nd == 0.0 {
            return None;
        }
        let (x, t) = if self.kind == PlaneKind::AtInfinity {
            let mu = self.normal.dot(self.origin) / nd;
            (ray.dir * mu, f32::INFINITY)
        } else {
            let lambda = self.normal.dot(self.origin - ray.origin) / nd;
            (ray.origin + ray.dir * lambda, lambda)
        };
        let rel = x - self.origin;
        let h = PlaneHit {
            a: self.da.dot(rel),
            b: self.db.dot(rel),
            t,
        };
        (h.a.is_finite() && h.b.is_finite()).then_some(h)
    }

    /// Whether a ray along `dir` is light this plane's slab holds: for a hemisphere of
    /// directions, light travelling against its pole (back towards the UV plane's outer
    /// side); any ray for the other kinds (their slabs check the order of the hits).
    #[inline]
    pub(crate) fn serves(&self, dir: Vec3) -> bool {
        self.kind != PlaneKind::Hemisphere || dir.dot(self.origin) < 0.0
    }

    /// |cos| of the angle between the ray and the plane normal, times |dir|.
    #[inline]
    pub(crate) fn cos_incidence(&self, dir: Vec3) -> f32 {
        self.unit_normal.dot(dir).abs()
    }
}

/// The two planes of a slab, in the thesis's naming: `uv` is the focal plane at the
/// surface, `st` the camera plane (lightpack and the Lumigraph swap the names).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlabGeometry {
    pub uv: Plane,
    pub st: Plane,
}

impl SlabGeometry {
    /// Checks both planes ([`Plane::validate`]) and that they are two planes: a ray of a
    /// two-plane light field is the line through a point of each (thesis 2.1), which two
    /// coincident planes cannot define. `field` prefixes the planes' names in errors.
    pub fn validate(&self, file: &Path, field: &str) -> Result<()> {
        let name = |p: &str| {
            if field.is_empty() {
                p.to_string()
            } else {
                format!("{field}.{p}")
            }
        };
        self.uv.validate(file, &name("uv"))?;
        self.st.validate(file, &name("st"))?;
        if self.uv.kind == PlaneKind::Hemisphere {
            return Err(Error::format(
                file,
                name("uv"),
                "a hemisphere of directions can only be the ST plane",
            ));
        }
        if self.uv.at_infinity() || self.st.at_infinity() {
            return Ok(());
        }
        let (nu, ns) = (self.uv.normal().normalize(), self.st.normal().normalize());
        let size = [
            self.uv.edge_a,
            self.uv.edge_b,
            self.st.edge_a,
            self.st.edge_b,
        ]
        .iter()
        .map(|e| e.length())
        .fold(0.0f32, f32::max);
        let gap = nu.dot(self.st.origin - self.uv.origin).abs();
        if nu.cross(ns).length() <= 1e-6 && gap <= 1e-6 * size {
            return Err(Error::format(
                file,
                name("st"),
                "lies in the UV plane: a two-plane light field needs two distinct planes",
            ));
        }
        Ok(())
    }
}

/// The direction of hemisphere coordinates (a, b) ∈ [0, 1]² in the hemisphere's own
/// frame (x along `edge_a`, y along `edge_b`, z the pole; [`PlaneKind::Hemisphere`]):
/// Shirley & Chiu's concentric map of the square onto the unit disk (radius r, angle φ),
/// then the polar angle θ = r·π/2. Coordinates outside [0, 1]² are clamped to it.
///
/// ```
/// use lumitex::lightfield::slab::{hemisphere_coords, hemisphere_direction};
/// let d = hemisphere_direction(0.5, 0.5);
/// assert!((d - glam::Vec3::Z).length() < 1e-6); // the centre is the pole
/// let g = hemisphere_direction(1.0, 0.5); // the edge's middle: grazing along +x
/// assert!((g - glam::Vec3::X).length() < 1e-6);
/// let c = hemisphere_coords(hemisphere_direction(0.2, 0.7)).unwrap();
/// assert!((c - glam::Vec2::new(0.2, 0.7)).length() < 1e-5);
/// ```
pub fn hemisphere_direction(a: f32, b: f32) -> Vec3 {
    use std::f32::consts::FRAC_PI_4;
    let (x, y) = (2.0 * a.clamp(0.0, 1.0) - 1.0, 2.0 * b.clamp(0.0, 1.0) - 1.0);
    let (r, phi) = if x == 0.0 && y == 0.0 {
        (0.0, 0.0)
    } else if x.abs() > y.abs() {
        (x, FRAC_PI_4 * (y / x))
    } else {
        (y, 2.0 * FRAC_PI_4 - FRAC_PI_4 * (x / y))
    };
    let theta = r * 2.0 * FRAC_PI_4;
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    // r < 0 takes the opposite point of the disk, and sin(rπ/2) carries the sign.
    Vec3::new(st * cp, st * sp, ct.abs())
}

/// A view `d` towards the eye (any length, in a hemisphere's frame: z along the pole)
/// displaced by a warp's `ds` (thesis 3.2, normalised units of the ST plane) as the same
/// displacement of the finite ST plane the hemisphere names would move it: `size` × the
/// plane's extent, `height` above the UV plane ([`PlaneKind::Hemisphere`]). The view's
/// slope (sideways per unit of height) changes by ds·size/height — re-aiming from the UV
/// point at the displaced ST point, whatever the UV point — written homogeneously so
/// that grazing views (slope → ∞) stay put. Views below the horizon are taken as grazing.
///
/// ```
/// use glam::{Vec2, Vec3};
/// use lumitex::lightfield::slab::warp_view;
/// // Straight up, an ST plane 0.5 above and 2 wide: ds = 0.1 is 0.2 sideways at 0.5 up.
/// let d = warp_view(Vec3::Z, Vec2::new(0.1, 0.0), Vec2::splat(2.0), 0.5);
/// assert!((d - Vec3::new(0.4, 0.0, 1.0)).length() < 1e-6);
/// ```
#[inline]
pub fn warp_view(d: Vec3, ds: Vec2, size: Vec2, height: f32) -> Vec3 {
    let z = d.z.max(0.0);
    (d.truncate() + ds * size * (z / height)).extend(z)
}

/// The hemisphere coordinates (a, b) ∈ [0, 1]² of direction `d` (any length, z ≥ 0,
/// in the hemisphere's frame): the inverse of [`hemisphere_direction`]. Directions below
/// the horizon (z < 0) are taken as grazing; `None` for a zero or non-finite `d`.
#[inline]
pub fn hemisphere_coords(d: Vec3) -> Option<Vec2> {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let rho = (d.x * d.x + d.y * d.y).sqrt();
    if !hemisphere_holds(rho, d.z) {
        return None;
    }
    let r = atan2(rho, d.z.max(0.0)) / FRAC_PI_2;
    let mut phi = atan2(d.y, d.x);
    if phi < -FRAC_PI_4 {
        phi += 2.0 * PI;
    }
    let (x, y) = if phi < FRAC_PI_4 {
        (r, r * phi / FRAC_PI_4)
    } else if phi < 3.0 * FRAC_PI_4 {
        (-r * (phi - FRAC_PI_2) / FRAC_PI_4, r)
    } else if phi < 5.0 * FRAC_PI_4 {
        (-r, -r * (phi - PI) / FRAC_PI_4)
    } else {
        (r * (phi - 3.0 * FRAC_PI_2) / FRAC_PI_4, -r)
    };
    Some(Vec2::new(
        ((x + 1.0) * 0.5).clamp(0.0, 1.0),
        ((y + 1.0) * 0.5).clamp(0.0, 1.0),
    ))
}

/// Whether [`hemisphere_coords`] has coordinates for direction `d` (without computing
/// them).
#[inline]
pub fn hemisphere_has(d: Vec3) -> bool {
    hemisphere_holds((d.x * d.x + d.y * d.y).sqrt(), d.z)
}

/// [`hemisphere_coords`]'s domain: finite, and not straight down or zero.
#[inline(always)]
fn hemisphere_holds(rho: f32, z: f32) -> bool {
    rho.is_finite() && z.is_finite() && !(rho == 0.0 && z <= 0.0)
}

/// atan2(y, x) within 4e-7 rad (two f32 ulp at π) of the true angle, for [`hemisphere_coords`]
/// (two per look-up, where libm's was a tenth of a still camera's frame): Abramowitz and
/// Stegun's 4.4.49, x(1 + a₂x² + … + a₁₆x¹⁶) for atan on [0, 1] (|error| ≤ 2e-8), and the
/// octant's symmetries. libm's for (0, 0) and non-finite arguments.
#[inline]
pub fn atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if !(hi > 0.0 && hi.is_finite()) {
        return y.atan2(x);
    }
    let a = lo / hi;
    let s = a * a;
    let mut r = a
        * (1.0
            + s * (-0.333_331_45
                + s * (0.199_935_51
                    + s * (-0.142_089
                        + s * (0.106_562_64
                            + s * (-0.075_289_64
                                + s * (0.042_909_61
                                    + s * (-0.016_165_737 + s * 0.002_866_225))))))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x.is_sign_negative() {
        r = PI - r;
    }
    if y.is_sign_negative() {
        -r
    } else {
        r
    }
}

/// Sample counts of a slab: nu × nv samples on the UV plane (pixels of each camera image),
/// ns × nt on the ST plane (cameras).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Counts {
    pub nu: u32,
    pub nv: u32,
    pub ns: u32,
    pub nt: u32,
}

impl Counts {
    pub fn new(nu: u32, nv: u32, ns: u32, nt: u32) -> Self {
        Counts { nu, nv, ns, nt }
    }
    /// Samples in one ST camera's UV image.
    pub fn uv_len(&self) -> usize {
        self.nu as usize * self.nv as usize
    }
    /// Number of ST cameras.
    pub fn st_len(&self) -> usize {
        self.ns as usize * self.nt as usize
    }
    /// Total samples.
    pub fn len(&self) -> usize {
        self.uv_len() * self.st_len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Linear sample index in the `[t][s][v][u]` layout.
    #[inline]
    pub fn index(&self, u: u32, v: u32, s: u32, t: u32) -> usize {
        ((t as usize * self.ns as usize + s as usize) * self.nv as usize + v as usize)
            * self.nu as usize
            + u as usize
    }
    pub fn as_array(&self) -> [u32; 4] {
        [self.nu, self.nv, self.ns, self.nt]
    }
}

impl std::fmt::Display for Counts {
    /// `UxVxSxT`, the notation of the thesis's Table 2.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}x{}x{}", self.nu, self.nv, self.ns, self.nt)
    }
}

/// Sample position of sample `i` of `n` along one axis: (i + 0.5) / n.
#[inline]
pub fn sample_position(i: u32, n: u32) -> f32 {
    (i as f32 + 0.5) / n as f32
}

/// Validates geometry and counts of an in-memory slab; returns its byte size.
fn check_slab(geometry: &SlabGeometry, counts: Counts) -> Result<usize> {
    let none = Path::new("");
    geometry
        .validate(none, "geometry")
        .map_err(|e| e.into_param("slab"))?;
    Limits::default()
        .check_counts(none, "counts", counts.as_array().map(u64::from))
        .map_err(|e| e.into_param("slab"))
}

/// One light slab: geometry, counts and RGBA8 samples (sRGB colour, straight alpha),
/// laid out `[t][s][v][u]` so that each (s, t) addresses one contiguous UV image.
#[derive(Clone, Debug)]
pub struct Slab {
    pub geometry: SlabGeometry,
    counts: Counts,
    /// The RGBA8 samples; empty while the slab is vector-quantised (`vq`).
    samples: Vec<[u8; 4]>,
    /// The slab's samples as a VQ codebook and block indices ([`super::vq`]), read as they
    /// are by reconstruction; `samples` then stays empty.
    vq: Option<std::sync::Arc<super::vq::VqSlab>>,
    /// A VQ slab's samples decoded, built the first time a caller needs them as a slice
    /// ([`Slab::samples`]); not part of equality.
    inflated: std::sync::OnceLock<Vec<[u8; 4]>>,
    /// Samples decoded to linear premultiplied RGBA, 16 bits per channel (×65535), built
    /// on demand by [`Slab::prepare`] for fast reconstruction; not part of equality.
    pub(crate) linear: std::sync::OnceLock<Vec<[u16; 4]>>,
    /// Mip levels built so far ([`Slab::level`]); not part of equality.
    pub(crate) levels: super::pyramid::Levels,
}

impl PartialEq for Slab {
    fn eq(&self, other: &Self) -> bool {
        self.geometry == other.geometry
            && self.counts == other.counts
            && match (&self.vq, &other.vq) {
                (Some(a), Some(b)) => a == b,
                _ => self.samples() == other.samples(),
            }
    }
}

/// Largest slab (RGBA8 bytes) for which [`Slab::prepare`] builds the 16-bit linear copy
/// (which takes twice the slab's bytes). `LUMITEX_LINEAR_CACHE_BYTES` overrides.
pub fn linear_cache_limit() -> u64 {
    std::env::var("LUMITEX_LINEAR_CACHE_BYTES")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(2 << 30)
}

impl Slab {
    /// A slab of the given geometry and counts, every sample transparent black.
    pub fn new(geometry: SlabGeometry, counts: Counts) -> Result<Self> {
        let bytes = check_slab(&geometry, counts)?;
        Ok(Slab {
            geometry,
            counts,
            samples: vec![[0; 4]; bytes / 4],
            vq: None,
            inflated: Default::default(),
            linear: Default::default(),
            levels: Default::default(),
        })
    }

    /// A slab over existing samples; `samples.len()` must equal `counts.len()`.
    pub fn from_samples(
        geometry: SlabGeometry,
        counts: Counts,
        samples: Vec<[u8; 4]>,
    ) -> Result<Self> {
        check_slab(&geometry, counts)?;
        if samples.len() != counts.len() {
            return Err(Error::param(
                "samples",
                format!(
                    "{} samples given, counts {} need {}",
                    samples.len(),
                    counts,
                    counts.len()
                ),
            ));
        }
        Ok(Slab {
            geometry,
            counts,
            samples,
            vq: None,
            inflated: Default::default(),
            linear: Default::default(),
            levels: Default::default(),
        })
    }

    /// A slab stored vector-quantised: reconstruction reads the codebook through the
    /// block indices, nothing is inflated ([`super::vq`]).
    pub fn from_vq(geometry: SlabGeometry, vq: super::vq::VqSlab) -> Result<Self> {
        let counts = vq.counts();
        check_slab(&geometry, counts)?;
        Ok(Slab {
            geometry,
            counts,
            samples: Vec::new(),
            vq: Some(std::sync::Arc::new(vq)),
            inflated: Default::default(),
            linear: Default::default(),
            levels: Default::default(),
        })
    }

    /// The slab's VQ storage, when it is vector-quantised.
    pub fn vq(&self) -> Option<&super::vq::VqSlab> {
        self.vq.as_deref()
    }

    /// Bytes the slab holds in memory: its RGBA8 samples, or a VQ slab's codebook and
    /// indices (plus the samples once inflated); the 16-bit linear copy and mip levels
    /// not included.
    pub fn resident_bytes(&self) -> u64 {
        match &self.vq {
            Some(vq) => vq.resident_bytes() + self.inflated.get().map_or(0, |s| s.len() as u64 * 4),
            None => self.samples.len() as u64 * 4,
        }
    }

    pub fn counts(&self) -> Counts {
        self.counts
    }
    /// The RGBA8 samples, `[t][s][v][u]`. A VQ slab is decoded (inflated) the first time
    /// and the copy kept; renderers read VQ slabs without it ([`Slab::sample`]).
    pub fn samples(&self) -> &[[u8; 4]] {
        match &self.vq {
            Some(vq) => self.inflated.get_or_init(|| vq.decode()),
            None => &self.samples,
        }
    }
    /// Mutable samples (drops the decoded copy built by [`Slab::prepare`]; a VQ slab
    /// becomes a plain one).
    pub fn samples_mut(&mut self) -> &mut [[u8; 4]] {
        self.devq();
        self.linear.take();
        self.levels.clear();
        &mut self.samples
    }

    /// Turns a VQ slab into a plain one holding its decoded samples.
    fn devq(&mut self) {
        if let Some(vq) = self.vq.take() {
            self.samples = self.inflated.take().unwrap_or_else(|| vq.decode());
        }
    }

    /// Builds the 16-bit linear premultiplied copy of the samples that makes
    /// reconstruction ~2× faster (no sRGB decode per tap), if the slab is within
    /// [`linear_cache_limit`]. Idempotent and thread-safe; viewers call it.
    pub fn prepare(&self) {
        if let Some(vq) = &self.vq {
            // The codebook's copy: reconstruction reads it through the indices.
            vq.linear();
            return;
        }
        if self.counts.len() as u64 * 4 > linear_cache_limit() {
            return;
        }
        self.linear.get_or_init(|| {
            use rayon::prelude::*;
            self.samples
                .par_iter()
                .map(|&p| crate::color::rgba8_to_linear16(p))
                .collect()
        });
    }
    pub fn into_samples(mut self) -> Vec<[u8; 4]> {
        self.devq();
        self.samples
    }

    /// The sample at integer indices.
    #[inline]
    pub fn get(&self, u: u32, v: u32, s: u32, t: u32) -> [u8; 4] {
        let i = self.counts.index(u, v, s, t);
        match &self.vq {
            Some(vq) => vq.get(i),
            None => self.samples[i],
        }
    }

    /// The UV image of ST camera (s, t): nu·nv samples, rows of u.
    pub fn st_image(&self, s: u32, t: u32) -> &[[u8; 4]] {
        let start = self.counts.index(0, 0, s, t);
        &self.samples()[start..start + self.counts.uv_len()]
    }

    /// Mutable UV image of ST camera (s, t).
    pub fn st_image_mut(&mut self, s: u32, t: u32) -> &mut [[u8; 4]] {
        self.devq();
        self.linear.take();
        self.levels.clear();
        let start = self.counts.index(0, 0, s, t);
        let n = self.counts.uv_len();
        &mut self.samples[start..start + n]
    }

    /// Raw bytes of the samples (RGBA8, `[t][s][v][u]`).
    pub fn bytes(&self) -> &[u8] {
        // SAFETY-free reinterpretation: [u8; 4] has alignment 1 and no padding.
        self.samples().as_flattened()
    }
}

/// A light field: one or more slabs (1 for a light texture, 6 around an object as in
/// Levoy's cube), plus free-form metadata carried by the containers.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LightField {
    pub slabs: Vec<Slab>,
    /// Free-form key/value metadata (creator, capture parameters, ...).
    pub metadata: Vec<(String, String)>,
}

impl LightField {
    pub fn new(slabs: Vec<Slab>) -> Self {
        LightField {
            slabs,
            metadata: Vec::new(),
        }
    }

    /// Total decoded sample bytes over all slabs.
    pub fn raw_bytes(&self) -> u64 {
        self.slabs.iter().map(|s| s.counts().len() as u64 * 4).sum()
    }

    /// Value of a metadata key, if present.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

#[cfg(test)]
mod tests {

    /// Thesis 3.2 on a hemisphere of directions: a warp's ds must move the view as the
    /// ST plane the hemisphere names (0.4 above, 2 × 2) would — from a UV point, re-aim
    /// at the ST point the view crossed, moved by ds·size — not add ds to the concentric
    /// map's coordinates (which swung a view from the pole to the grazing border).
    #[test]
    fn hemisphere_warps_move_the_view_as_the_named_st_plane_would() {
        use super::{hemisphere_coords, hemisphere_direction, Plane};
        use glam::{Vec2, Vec3};
        let (h, size) = (0.4, Vec2::new(2.0, 1.5));
        let st = Plane::hemisphere(
            Vec3::new(0.0, 0.0, h),
            Vec3::new(size.x, 0.0, 0.0),
            Vec3::new(0.0, size.y, 0.0),
        );
        let p = Vec3::new(0.3, 0.7, 0.0);
        let mut worst = 0.0f32;
        for (a, b) in [
            (0.5, 0.5),
            (0.3, 0.6),
            (0.8, 0.2),
            (0.1, 0.45),
            (0.62, 0.93),
        ] {
            for ds in [
                Vec2::new(0.05, 0.0),
                Vec2::new(-0.1, 0.07),
                Vec2::new(0.3, -0.2),
            ] {
                // The plane's own construction: the view's crossing of the ST plane, moved.
                let d = hemisphere_direction(a, b);
                let q = p + d * (h / d.z) + (ds * size).extend(0.0);
                let want = hemisphere_coords(q - p).unwrap();
                let got = st.displaced(a, b, ds);
                worst = worst.max((Vec2::new(got.0, got.1) - want).abs().max_element());
            }
        }
        assert!(worst < 2e-5, "off the displaced plane's view by {worst}");
        // Half the plane's width from the pole: 1.0 sideways at 0.4 up, 68° — where
        // (s + 0.5) would be the grazing border, 90°.
        let (a, b) = st.displaced(0.5, 0.5, Vec2::new(0.5, 0.0));
        let theta = hemisphere_direction(a, b).z.acos().to_degrees();
        assert!(
            (theta - 1.0f32.atan2(0.4).to_degrees()).abs() < 0.01,
            "{theta}°"
        );
        assert!(a < 0.9, "{a}");
        // No displacement: the same coordinates, to the bit; a finite plane adds ds.
        assert_eq!(st.displaced(0.37, 0.61, Vec2::ZERO), (0.37, 0.61));
        let flat = Plane::new(Vec3::new(-0.5, -0.5, 1.0), Vec3::X * 2.0, Vec3::Y * 2.0);
        assert_eq!(
            flat.displaced(0.25, 0.5, Vec2::new(0.125, -0.25)),
            (0.375, 0.25)
        );
    }

    #[test]
    fn atan2_is_within_two_ulp_of_pi_in_every_octant() {
        // Every octant, the axes and the diagonals, tiny and huge arguments; in f64 the
        // true angle.
        let mut worst = 0.0f64;
        for k in 0..=20_000 {
            let a = -std::f64::consts::PI + std::f64::consts::TAU * k as f64 / 20_000.0;
            for r in [1e-30f64, 1e-3, 1.0, 7.5, 1e30] {
                let (y, x) = ((a.sin() * r) as f32, (a.cos() * r) as f32);
                let want = f64::from(y).atan2(f64::from(x));
                let got = f64::from(atan2(y, x));
                // ±π is one angle.
                let d = (got - want).abs();
                worst = worst.max(d.min((d - std::f64::consts::TAU).abs()));
            }
        }
        assert!(worst < 4e-7, "{worst}");
        for (y, x) in [
            (0.0f32, 1.0f32),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
        ] {
            assert!((atan2(y, x) - y.atan2(x)).abs() < 1e-7, "({y}, {x})");
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert!(atan2(f32::NAN, 1.0).is_nan());
    }

    use super::*;

    #[test]
    fn finite_plane_hit_gives_coordinates_and_distance() {
        let p = Plane::new(Vec3::ZERO, Vec3::X * 2.0, Vec3::Y * 4.0);
        let f = PlaneFrame::new(&p);
        let h = f
            .hit(&Ray::new(
                Vec3::new(1.0, 1.0, 5.0),
                Vec3::new(0.0, 0.0, -2.0),
            ))
            .unwrap();
        assert!((h.a - 0.5).abs() < 1e-6 && (h.b - 0.25).abs() < 1e-6);
        assert!((h.t - 2.5).abs() < 1e-6);
    }

    #[test]
    fn plane_at_infinity_is_hit_by_direction_only() {
        let p = Plane {
            origin: Vec3::new(-1.0, -1.0, -1.0),
            edge_a: Vec3::X * 2.0,
            edge_b: Vec3::Y * 2.0,
            kind: PlaneKind::AtInfinity,
        };
        let f = PlaneFrame::new(&p);
        for origin in [Vec3::ZERO, Vec3::new(5.0, -3.0, 2.0)] {
            let h = f.hit(&Ray::new(origin, Vec3::new(0.5, 0.0, -1.0))).unwrap();
            assert!(
                (h.a - 0.75).abs() < 1e-6 && (h.b - 0.5).abs() < 1e-6,
                "{h:?}"
            );
            assert_eq!(h.t, f32::INFINITY);
        }
    }

    #[test]
    fn a_hemisphere_is_hit_by_every_direction_to_grazing() {
        // Pole +y, axes +z and +x (right-handed about the pole's side or not: the pole
        // decides).
        let p = Plane::hemisphere(Vec3::Y * 0.4, Vec3::Z * 2.0, Vec3::X * 2.0);
        p.validate(Path::new("h"), "st").unwrap();
        let f = PlaneFrame::new(&p);
        for (a, b) in [(0.5, 0.5), (0.1, 0.8), (0.97, 0.3), (1.0, 0.5), (0.0, 0.0)] {
            let d = p.point(a, b);
            assert!((d.length() - 1.0).abs() < 1e-5 && d.y >= -1e-6, "{d}");
            // Either sign of the ray's direction, from anywhere: the same coordinates.
            for ray in [
                Ray::new(Vec3::ZERO, d * 3.0),
                Ray::new(Vec3::splat(5.0), -d),
            ] {
                let h = f.hit(&ray).unwrap();
                assert!(
                    (h.a - a).abs() < 1e-4 && (h.b - b).abs() < 1e-4,
                    "{a},{b}: {h:?}"
                );
                assert_eq!(h.t, f32::INFINITY);
            }
        }
        // A grazing ray is a direction like any other (a finite plane misses it).
        let h = f.hit(&Ray::new(Vec3::ZERO, Vec3::X)).unwrap();
        assert!(
            (h.a - 0.5).abs() < 1e-5 && (h.b - 1.0).abs() < 1e-5,
            "{h:?}"
        );
        assert!(f.serves(-Vec3::Y) && !f.serves(Vec3::Y));
        // Axes that are not orthogonal are refused by name.
        let bad = Plane::hemisphere(Vec3::Y, Vec3::Z, Vec3::new(1.0, 0.0, 1.0));
        let e = bad
            .validate(Path::new("h.lfz"), "slab[0].st")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("h.lfz") && e.contains("slab[0].st") && e.contains("orthogonal"),
            "{e}"
        );
        // And a hemisphere is no UV plane.
        let g = SlabGeometry {
            uv: p,
            st: Plane::new(Vec3::Z, Vec3::X, Vec3::Y),
        };
        assert!(g
            .validate(Path::new("h"), "")
            .unwrap_err()
            .to_string()
            .contains("ST plane"));
    }

    #[test]
    fn parallel_ray_misses() {
        let f = PlaneFrame::new(&Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y));
        assert!(f.hit(&Ray::new(Vec3::Z, Vec3::X)).is_none());
    }

    #[test]
    fn layout_is_t_s_v_u() {
        let c = Counts::new(3, 2, 4, 5);
        assert_eq!(c.index(1, 0, 0, 0), 1);
        assert_eq!(c.index(0, 1, 0, 0), 3);
        assert_eq!(c.index(0, 0, 1, 0), 6);
        assert_eq!(c.index(0, 0, 0, 1), 24);
        assert_eq!(c.index(2, 1, 3, 4), c.len() - 1);
    }

    #[test]
    fn degenerate_geometry_is_rejected() {
        let g = SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::X),
            st: Plane::new(Vec3::Z, Vec3::X, Vec3::Y),
        };
        let e = Slab::from_samples(g, Counts::new(1, 1, 1, 1), vec![[0; 4]]).unwrap_err();
        assert!(e.to_string().contains("slab.geometry.uv"), "{e}");
        // Two coincident planes (ST shifted within the UV plane) define no rays.
        let g = SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            st: Plane::new(Vec3::new(-1.0, -1.0, 0.0), Vec3::X * 3.0, Vec3::Y * 3.0),
        };
        let e = Slab::from_samples(g, Counts::new(1, 1, 1, 1), vec![[0; 4]]).unwrap_err();
        assert!(e.to_string().contains("lies in the UV plane"), "{e}");
        assert!(!e.to_string().contains('<'), "{e}");
        // Parallel but apart is a slab.
        let g = SlabGeometry {
            st: Plane::new(Vec3::new(-1.0, -1.0, 0.4), Vec3::X * 3.0, Vec3::Y * 3.0),
            ..g
        };
        assert!(Slab::from_samples(g, Counts::new(1, 1, 1, 1), vec![[0; 4]]).is_ok());
    }
}
