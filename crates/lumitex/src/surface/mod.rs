//! Surfaces a light texture is tiled over (thesis 4.1: "light textures can be tiled on most
//! surfaces, only requiring: a surface normal, surface derivatives and viewing vector for
//! each rendered pixel"). Every surface answers a ray with P, N, dP/dO_u, dP/dO_v and the
//! surface coordinates (O_u, O_v):
//! - parametric surfaces ([`Parametric`]: plane, curved sheet, sphere, torus, the fur hat as
//!   a surface of revolution, the Newell teapot's 32 Bezier patches) are tessellated for
//!   the BVH and every hit is refined to the exact patch point by Newton's method, so
//!   positions and derivatives are the patch's, not the triangles'; a camera's hits only
//!   to within a fraction of a pixel, taken from the tessellation's curved triangles
//!   where those are that close (`surface::curved`);
//! - triangle meshes with UVs ([`mesh::UvMesh`]) take dP/du, dP/dv from each triangle's
//!   affine map [x, y, z] = [u, v, 1]·[A; B; C] (4.1), smoothed across vertices.
//!
//! [`Surface::shell`] builds the displaced outer surface O_E = O_I + d·N of silhouette
//! grafting (4.4) from the same tessellation.

pub mod bezier;
mod curved;
pub mod even;
pub mod layout;
pub mod mesh;
pub mod raster;
pub mod shapes;
pub mod teapot;
mod teapot_data;
mod walk;

use std::path::Path;

use glam::{Mat2, Mat3, Vec2, Vec3};

pub use bezier::BicubicPatch;
pub use teapot::teapot_patches;

use crate::error::{Error, Result};
use crate::lightfield::Ray;
use crate::trace::Mesh;

/// A point on a parameterised surface.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SurfacePoint {
    pub p: Vec3,
    /// Unit outward normal.
    pub n: Vec3,
    /// dP/dO_u and dP/dO_v (not normalised: their lengths are the UV stretch).
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    /// Surface coordinates (O_u, O_v) (in [0, 1]² on most built-in surfaces; a mesh's
    /// UVs): where the light texture's tiles lie, O·tiles.
    pub o: Vec2,
    /// Field coordinates F, where displacement fields (warps, wind, vortices) are sampled
    /// (at F·tiles): O itself on most surfaces; on the teapot, whose even tiles jump in
    /// O_u between rows, coordinates continuous over the whole pot ([`Parametric::field_point`]).
    pub f: Vec2,
    /// A field's displacement along F's axes → the displacement in this point's tile (its
    /// ST plane's axes): the identity where F and O run the same way.
    pub f_axes: Mat2,
}

/// A surface made of patches with parameters (s, t) ∈ [0, 1]², each laid out affinely in
/// the surface coordinates: O = o₀ + s·a_s + t·a_t. Implementations lay patches out so
/// that (dP/dO_u, dP/dO_v, N) is right-handed with N pointing out of the object.
pub trait Parametric: Send + Sync {
    fn patch_count(&self) -> usize;
    /// P, ∂P/∂s and ∂P/∂t of patch `k`.
    fn eval(&self, k: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3);
    /// (o₀, a_s, a_t) of patch `k`.
    fn layout(&self, k: usize) -> (Vec2, Vec2, Vec2);
    /// Tessellation of one patch (steps in s, steps in t).
    fn resolution(&self) -> (u32, u32);
    /// Whether the surface closes on itself across O_u = 0 ≡ 1 and across O_v = 0 ≡ 1
    /// (a sphere around, a torus both ways): displacement fields are then made periodic
    /// over those wraps, so an animated warp shows no seam where the coordinates wrap.
    fn wraps(&self) -> [bool; 2] {
        [false, false]
    }
    /// Tessellation of patch `k` (default: [`Parametric::resolution`]).
    fn resolution_of(&self, _k: usize) -> (u32, u32) {
        self.resolution()
    }
    /// Field coordinates F and axes ([`SurfacePoint::f`], [`SurfacePoint::f_axes`]) of
    /// the point `sp` of patch `k` at (s, t); default: O and the identity.
    fn field_point(&self, _k: usize, _s: f32, _t: f32, sp: &SurfacePoint) -> (Vec2, Mat2) {
        (sp.o, Mat2::IDENTITY)
    }
    /// Whether [`Parametric::field_point`] is the default (F = O, identity axes), so
    /// callers holding O need not evaluate the surface to know F.
    fn field_is_o(&self) -> bool {
        true
    }
    /// Where `o` lies near a junction of two rows of tiles with different counts around
    /// (the even teapot's rows): the same point in the neighbouring row's layout, to
    /// cross-fade the two look-ups ([`Junction`]); default: none.
    fn junction(&self, _o: Vec2, _tiles: Vec2) -> Option<Junction> {
        None
    }
    /// How many tiles close the ring of tile `tile` (= ⌊O·tiles⌋) around O_u, and its
    /// column around O_v, where the surface closes on itself (the wrap seam measure);
    /// default: `tiles` rounded up along each axis that [`Parametric::wraps`].
    fn tiles_around(&self, _tile: (i32, i32), tiles: Vec2) -> [Option<i32>; 2] {
        let [u, v] = self.wraps();
        [
            u.then_some(tiles.x.ceil() as i32),
            v.then_some(tiles.y.ceil() as i32),
        ]
    }
}

/// The surface point of a parametric surface at patch `k`, (s, t).
pub fn param_point(g: &dyn Parametric, k: usize, s: f32, t: f32) -> SurfacePoint {
    point_from(g, k, s, t, g.eval(k, s, t))
}

/// dP/dO_u and dP/dO_v from ∂P/∂s, ∂P/∂t and a patch's layout O = o₀ + s·a_s + t·a_t:
/// dP/dO = [∂P/∂s ∂P/∂t]·(∂(s,t)/∂O), and ∂(s,t)/∂O is the inverse of the layout.
pub(crate) fn tangents(ps: Vec3, pt: Vec3, a_s: Vec2, a_t: Vec2) -> (Vec3, Vec3) {
    let inv = Mat2::from_cols(a_s, a_t).inverse();
    (
        ps * inv.x_axis.x + pt * inv.x_axis.y,
        ps * inv.y_axis.x + pt * inv.y_axis.y,
    )
}

/// [`param_point`] from an evaluation `(P, ∂P/∂s, ∂P/∂t)` already made at (s, t).
fn point_from(
    g: &dyn Parametric,
    k: usize,
    s: f32,
    t: f32,
    (p, ps, pt): (Vec3, Vec3, Vec3),
) -> SurfacePoint {
    let (o0, a_s, a_t) = g.layout(k);
    let (mut dpdu, dpdv) = tangents(ps, pt, a_s, a_t);
    let mut n = dpdu.cross(dpdv);
    // A pole (sphere, the teapot's lid and bottom centres, the hat's crown): one of the
    // derivatives vanishes, and what f32 rounding leaves of it (1e-7 of the other: the
    // sphere's south pole) points anywhere, so the cross product's direction, even its
    // side, is noise when the angle's sine is under 1e-4.
    let (uu, vv) = (dpdu.length_squared(), dpdv.length_squared());
    if n.length_squared() < 1e-8 * uu * vv || uu.min(vv) < 1e-10 * uu.max(vv).max(1e-20) {
        // Take the normal from a point nudged into the patch and keep dP/dO_u non-zero.
        let (s2, t2) = (s + (0.5 - s) * 2e-3, t + (0.5 - t) * 2e-3);
        let (_, ps2, pt2) = g.eval(k, s2, t2);
        let (u2, v2) = tangents(ps2, pt2, a_s, a_t);
        n = u2.cross(v2);
        if dpdu.length_squared() < 1e-14 {
            dpdu = u2;
        }
    }
    let mut sp = SurfacePoint {
        p,
        n: n.normalize_or(Vec3::Y),
        dpdu,
        dpdv,
        o: o0 + a_s * s + a_t * t,
        f: Vec2::ZERO,
        f_axes: Mat2::IDENTITY,
    };
    (sp.f, sp.f_axes) = g.field_point(k, s, t, &sp);
    sp
}

/// A point near a junction of rows of tiles ([`Parametric::junction`]): `o` is its
/// surface coordinates in the neighbouring row's layout (continued past that row's edge),
/// where dP/dO_u is `scale` times this row's; the neighbour's look-up takes `weight` (½ at
/// the junction, falling to 0 a quarter row away), this row's the rest, so the two rows'
/// textures meet without a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Junction {
    pub o: Vec2,
    pub scale: f32,
    pub weight: f32,
}

/// The tile count a surface is laid out for when none is given ([`Surface::named`]).
pub const DEFAULT_TILES: Vec2 = Vec2::new(8.0, 6.0);

enum Geometry {
    Param(Box<dyn Parametric>),
    Mesh(mesh::UvMesh),
}

/// A surface's geometry, borrowed ([`Surface::geometry`]).
pub enum GeometryRef<'a> {
    Param(&'a dyn Parametric),
    Mesh(&'a mesh::UvMesh),
}

/// A traceable surface: its geometry, the tessellation the BVH holds (vertex UVs are the
/// patch (s, t) for parametric surfaces, O for meshes) and per-vertex normals and O.
pub struct Surface {
    pub name: String,
    geometry: Geometry,
    tess: Mesh,
    patch_of: Vec<u32>,
    vertex_n: Vec<Vec3>,
    vertex_o: Vec<Vec2>,
    bvh: TriBvh,
    /// A parametric surface's curved triangles, measured when a hit first asks for them
    /// ([`Surface::point_near`]).
    curved: std::sync::OnceLock<curved::Curved>,
    /// A typical radius of curvature near silhouettes (the scale of the chord M_v mode).
    pub radius: f32,
}

impl Surface {
    /// A built-in surface by name, or a mesh file (`.obj`, `.gltf`, `.glb`) with UVs,
    /// laid out for the default tile count 8 × 6 where its layout depends on it (the
    /// teapot's even tiles): [`Surface::named_for`] with the tiles it will carry.
    pub fn named(name: &str) -> Result<Surface> {
        Surface::named_for(name, DEFAULT_TILES)
    }

    /// [`Surface::named`] laid out for a light texture tiled `tiles` times over it.
    ///
    /// ```
    /// # use lumitex::surface::Surface;
    /// let pot = Surface::named_for("teapot", glam::Vec2::new(8.0, 6.0)).unwrap();
    /// assert_eq!(pot.wraps(), [true, false]);
    /// ```
    pub fn named_for(name: &str, tiles: Vec2) -> Result<Surface> {
        Surface::named_for_texture(name, tiles, Vec2::ONE)
    }

    /// [`Surface::named_for`] for a light texture that repeats every `cells` tiles (a
    /// synthesised block, [`crate::texture::LightTexture::cells`]): the even teapot makes
    /// every ring's count of tiles a multiple of cells_u; on the other surfaces, where
    /// the surface closes on itself (a sphere round O_u) the tiles there must be a
    /// multiple of the cells, or the block would break where it closes: refused, naming
    /// both.
    pub fn named_for_texture(name: &str, tiles: Vec2, cells: Vec2) -> Result<Surface> {
        let around = cells.x.round().max(1.0) as i32;
        let s = Surface::build(name, tiles, around)?;
        // The even teapot closes each ring on its own count (made a multiple of the
        // block's where the ring is wide enough).
        let own_rings = name == "teapot";
        for (axis, wraps) in s.wraps().into_iter().enumerate().filter(|_| !own_rings) {
            let (t, c) = (tiles[axis], cells[axis]);
            if wraps && c > 1.0 && ((t / c) - (t / c).round()).abs() > 1e-4 {
                return Err(Error::param(
                    "tiles",
                    format!(
                        "the surface '{name}' closes round O_{}: its {t} tiles there must be a multiple of the light texture's {c} cells (a synthesised block repeats every {c} tiles)",
                        ["u", "v"][axis]
                    ),
                ));
            }
        }
        Ok(s)
    }

    /// Surface `name`, laid out for `tiles` with rings of multiples of `around` tiles
    /// where it lays out its own rings (the even teapot).
    fn build(name: &str, tiles: Vec2, around: i32) -> Result<Surface> {
        let g: Box<dyn Parametric> = match name {
            "plane" => Box::new(shapes::Plane),
            "sheet" => Box::new(shapes::Sheet),
            "sphere" => Box::new(shapes::Sphere),
            "torus" => Box::new(shapes::Torus::default()),
            "hat" => Box::new(shapes::Revolution::hat()),
            "teapot" => Box::new(shapes::EvenTeapot::for_block(tiles, around)),
            "teapot-bands" => Box::new(shapes::Teapot::new()),
            _ if name.contains('.') => {
                return Surface::from_mesh(Path::new(name));
            }
            _ => {
                return Err(Error::param(
                    "surface",
                    format!(
                        "unknown surface '{name}' (plane, sheet, sphere, torus, hat, teapot, teapot-bands, or a mesh file .obj/.gltf/.glb)"
                    ),
                ))
            }
        };
        let radius = match name {
            "plane" | "sheet" => 1.0,
            "torus" => shapes::Torus::default().minor,
            "hat" => 0.5,
            "teapot" | "teapot-bands" => 1.5,
            _ => 1.0,
        };
        Ok(Surface::parametric(name, g, radius))
    }

    /// The Newell teapot with even tiles for the default 8 × 6.
    pub fn teapot() -> Surface {
        Surface::parametric(
            "teapot",
            Box::new(shapes::EvenTeapot::new(DEFAULT_TILES)),
            1.5,
        )
    }

    /// Tessellates a parametric surface for the BVH.
    pub fn parametric(name: &str, g: Box<dyn Parametric>, radius: f32) -> Surface {
        let mut tess = Mesh::default();
        let (mut patch_of, mut vertex_n, mut vertex_o) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..g.patch_count() {
            let (ns, nt) = g.resolution_of(k);
            let base = tess.positions.len() as u32;
            for i in 0..=ns {
                for j in 0..=nt {
                    let (s, t) = (i as f32 / ns as f32, j as f32 / nt as f32);
                    let sp = param_point(g.as_ref(), k, s, t);
                    tess.positions.push(sp.p);
                    tess.normals.push(sp.n);
                    tess.uvs.push(Vec2::new(s, t));
                    vertex_n.push(sp.n);
                    vertex_o.push(sp.o);
                }
            }
            let at = |i: u32, j: u32| base + i * (nt + 1) + j;
            for i in 0..ns {
                for j in 0..nt {
                    for tri in [
                        [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                        [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    ] {
                        let [a, b, c] = tri.map(|v| tess.positions[v as usize]);
                        if (b - a).cross(c - a).length_squared() > 1e-16 {
                            tess.triangles.push(tri);
                            patch_of.push(k as u32);
                        }
                    }
                }
            }
        }
        let bvh = TriBvh::new(&tess);
        Surface {
            name: name.to_string(),
            geometry: Geometry::Param(g),
            tess,
            patch_of,
            vertex_n,
            vertex_o,
            bvh,
            curved: Default::default(),
            radius,
        }
    }

    /// A triangle mesh with UVs (OBJ or glTF) as a light-textured surface.
    pub fn from_mesh(path: &Path) -> Result<Surface> {
        let m = crate::author::request::load_mesh(path)?;
        let uv = mesh::UvMesh::new(m).map_err(|e| match e {
            Error::Param { field, message } => Error::format(path, &field, message),
            e => e,
        })?;
        let tess = uv.mesh.clone();
        let vertex_n = uv.normals.clone();
        let vertex_o = uv.mesh.uvs.clone();
        let (lo, hi) = bounds(&tess.positions);
        let bvh = TriBvh::new(&tess);
        Ok(Surface {
            name: path.display().to_string(),
            patch_of: vec![0; tess.triangles.len()],
            geometry: Geometry::Mesh(uv),
            tess,
            vertex_n,
            vertex_o,
            bvh,
            curved: Default::default(),
            radius: ((hi - lo).max_element() * 0.25).max(1e-3),
        })
    }

    /// Axis-aligned bounds of the surface.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds(&self.tess.positions)
    }

    /// Triangles in the BVH.
    /// The tessellation's area (world units², object space).
    pub fn area(&self) -> f32 {
        let p = &self.tess.positions;
        self.tess
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| p[i as usize]);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    pub fn triangle_count(&self) -> usize {
        self.tess.triangles.len()
    }

    /// The nearest surface point along a ray, refined to the exact surface.
    pub fn hit(&self, ray: &Ray) -> Option<SurfacePoint> {
        self.hit_after(ray, 1e-5)
    }

    /// Whether the ray meets the surface (its tessellation) for t in (tmin, tmax): a shadow
    /// ray's test, stopping at the first triangle found.
    pub fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        self.bvh.traverse(ray, tmin, tmax, |_, _| tmin)
    }

    /// The nearest surface point along a ray beyond `tmin`.
    pub fn hit_after(&self, ray: &Ray, tmin: f32) -> Option<SurfacePoint> {
        let (t, tri) = self.bvh.closest(ray, tmin, f32::INFINITY)?;
        Some(self.point_at(tri, t, ray))
    }

    /// The refined surface point of a hit at `t` on triangle `tri`.
    pub fn point_at(&self, tri: usize, t: f32, ray: &Ray) -> SurfacePoint {
        self.point_near(tri, t, ray, 0.0)
    }

    /// The surface point of a hit at `t` on triangle `tri`, within `lateral`·t of the
    /// ray (0: refined to convergence, as [`Surface::point_at`]). A camera passes a
    /// fraction of its pixel's spread per unit of t (its ray differential). Where the
    /// triangle's curved form is that close to the surface and its frame interpolates
    /// within bounds, the point is the curved triangle's (no patch evaluation:
    /// `surface::curved`); else Newton's method on the patch stops once within the tolerance:
    /// where the tessellation is already that close, the tessellation's own (s, t) is
    /// the point, one evaluation.
    pub fn point_near(&self, tri: usize, t: f32, ray: &Ray, lateral: f32) -> SurfacePoint {
        let p = ray.at(t);
        match &self.geometry {
            Geometry::Param(g) => {
                let k = self.patch_of[tri] as usize;
                let b = barycentric(&self.tess.positions, self.tess.triangles[tri], p);
                if lateral > 0.0 {
                    let curved = self.curved(g.as_ref());
                    if let Some(sp) = curved.point(&self.tess, tri, b, t, ray, lateral) {
                        return sp;
                    }
                }
                let uv = self.interpolate_uv(tri, b);
                refine(g.as_ref(), k, uv, t, p, ray, lateral)
            }
            Geometry::Mesh(m) => m.point(tri, p),
        }
    }

    /// The point of triangle `tri` at barycentric weights `b` (position `p`, on the flat
    /// triangle) with its frame, O and F interpolated linearly from the surface's exact
    /// values at the vertices: no refinement, so off the surface by the tessellation's
    /// error (the real-time path's point, issue 16). A mesh's point is its own
    /// interpolation.
    #[inline]
    pub fn flat_point(&self, tri: usize, b: Vec3, p: Vec3) -> SurfacePoint {
        match &self.geometry {
            Geometry::Param(g) => self.curved(g.as_ref()).flat(self.tess.triangles[tri], b, p),
            Geometry::Mesh(m) => SurfacePoint {
                p,
                ..m.interpolate(tri, b)
            },
        }
    }

    /// Measures a parametric surface's curved triangles now, on every thread, for the
    /// camera hits that follow ([`Surface::point_near`] with a tolerance). Without this
    /// the first such hit measures them, on its own thread while the others wait: call it
    /// before a parallel pass (16 ms on 2 cores for the teapot, against 36 ms inside one).
    pub fn prepare_curved(&self) {
        if let Geometry::Param(g) = &self.geometry {
            self.curved(g.as_ref());
        }
    }

    /// The curved triangles, measured on first use.
    fn curved(&self, g: &dyn Parametric) -> &curved::Curved {
        self.curved
            .get_or_init(|| curved::Curved::new(g, &self.tess, &self.patch_of))
    }

    fn interpolate_uv(&self, tri: usize, b: Vec3) -> Vec2 {
        let [i, j, k] = self.tess.triangles[tri].map(|i| self.tess.uvs[i as usize]);
        i * b.x + j * b.y + k * b.z
    }

    /// The surface's data at a point `p` of triangle `tri` of a tessellation with this
    /// surface's topology (the surface itself or its shell), without refinement: the
    /// patch's point at the triangle's (s, t) there, or the curved triangle's where that
    /// is within `tolerance` of it (`surface::curved`; 0: the patch's) — or, for a
    /// tolerance of [`FLAT`], the flat triangle's ([`Surface::flat_point`]: the real-time
    /// path's, issue 16).
    fn point_on(
        &self,
        tri: usize,
        p_tess: Vec3,
        positions: &[Vec3],
        tolerance: f32,
    ) -> SurfacePoint {
        let vs = self.tess.triangles[tri];
        let b = barycentric(positions, vs, p_tess);
        if tolerance == FLAT {
            let b = curved::clamped(b);
            let [x, y, z] = vs.map(|i| self.tess.positions[i as usize]);
            return self.flat_point(tri, b, x * b.x + y * b.y + z * b.z);
        }
        match &self.geometry {
            Geometry::Param(g) => {
                if tolerance > 0.0 {
                    if let Some(sp) = self.curved(g.as_ref()).at(&self.tess, tri, b, tolerance) {
                        return sp;
                    }
                }
                let uv = self.interpolate_uv(tri, b);
                param_point(
                    g.as_ref(),
                    self.patch_of[tri] as usize,
                    uv.x.clamp(0.0, 1.0),
                    uv.y.clamp(0.0, 1.0),
                )
            }
            Geometry::Mesh(m) => m.interpolate(tri, b),
        }
    }

    /// The normal of [`Surface::point_on`]'s point, to the bit, without the rest of it.
    fn normal_on(&self, tri: usize, p_tess: Vec3, positions: &[Vec3], tolerance: f32) -> Vec3 {
        if let (Geometry::Param(g), true) = (&self.geometry, tolerance == FLAT) {
            let vs = self.tess.triangles[tri];
            let b = curved::clamped(barycentric(positions, vs, p_tess));
            return self.curved(g.as_ref()).flat_normal(vs, b);
        }
        if let (Geometry::Param(g), true) = (&self.geometry, tolerance > 0.0) {
            let b = barycentric(positions, self.tess.triangles[tri], p_tess);
            if let Some(n) = self
                .curved(g.as_ref())
                .normal_at(&self.tess, tri, b, tolerance)
            {
                return n;
            }
        }
        self.point_on(tri, p_tess, positions, tolerance).n
    }

    /// The outer shell O_E = O_I + d·scale(P)·N (thesis 4.4), built on this surface's
    /// tessellation (vertices moved along their normals).
    pub fn shell(&self, depth: f32, scale: ScaleMap) -> Result<Shell> {
        if !(depth.is_finite() && depth > 0.0 && depth <= 1e3) {
            return Err(Error::param(
                "shell",
                format!("depth {depth} is outside (0, 1000]"),
            ));
        }
        scale.check()?;
        let mut m = self.tess.clone();
        for (i, p) in m.positions.iter_mut().enumerate() {
            *p += self.vertex_n[i] * (depth * scale.at(*p));
        }
        // Each shell triangle's normal turned to the side its inner triangle faces out
        // of: where the shell folds over a concave region (a depth beyond the radius of
        // curvature), the folded triangles face back in, and a ray crossing them counts
        // as leaving the fur ([`Shell::chord_exit`]).
        let inner = &self.tess.positions;
        let outward = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| i as usize);
                let face = |p: &[Vec3]| (p[b] - p[a]).cross(p[c] - p[a]);
                let out = self.vertex_n[a] + self.vertex_n[b] + self.vertex_n[c];
                let g = face(&m.positions);
                if face(inner).dot(out) >= 0.0 {
                    g
                } else {
                    -g
                }
            })
            .collect();
        let corner = m
            .triangles
            .iter()
            .map(|t| m.positions[t[0] as usize])
            .collect();
        Ok(Shell {
            bvh: TriBvh::new(&m),
            walk: walk::Walk::new(&m.positions, &self.tess.positions, &m.triangles),
            positions: m.positions,
            outward,
            corner,
            depth,
            scale,
        })
    }

    /// [`Parametric::wraps`] of the surface (where its field coordinates close on
    /// themselves); a mesh's UV layout does not say (no wraps).
    pub fn wraps(&self) -> [bool; 2] {
        match &self.geometry {
            Geometry::Param(g) => g.wraps(),
            Geometry::Mesh(_) => [false, false],
        }
    }

    /// [`Parametric::field_is_o`] of the surface; a mesh: yes.
    pub fn field_is_o(&self) -> bool {
        match &self.geometry {
            Geometry::Param(g) => g.field_is_o(),
            Geometry::Mesh(_) => true,
        }
    }

    /// [`Parametric::junction`] of the surface; a mesh: none.
    pub fn junction(&self, o: Vec2, tiles: Vec2) -> Option<Junction> {
        match &self.geometry {
            Geometry::Param(g) => g.junction(o, tiles),
            Geometry::Mesh(_) => None,
        }
    }

    /// [`Parametric::tiles_around`] of the surface; a mesh: none.
    pub fn tiles_around(&self, tile: (i32, i32), tiles: Vec2) -> [Option<i32>; 2] {
        match &self.geometry {
            Geometry::Param(g) => g.tiles_around(tile, tiles),
            Geometry::Mesh(_) => [None, None],
        }
    }

    /// What the surface is made of: parameterised patches or a UV mesh.
    pub fn geometry(&self) -> GeometryRef<'_> {
        match &self.geometry {
            Geometry::Param(g) => GeometryRef::Param(g.as_ref()),
            Geometry::Mesh(m) => GeometryRef::Mesh(m),
        }
    }

    /// Surface coordinates at each tessellation vertex (for tests and plots).
    pub fn vertex_coordinates(&self) -> &[Vec2] {
        &self.vertex_o
    }

    /// A parametric surface's curved triangles and its tessellation.
    #[cfg(test)]
    pub(crate) fn curved_parts(&self) -> (&curved::Curved, &Mesh) {
        match &self.geometry {
            Geometry::Param(g) => (self.curved(g.as_ref()), &self.tess),
            Geometry::Mesh(_) => unreachable!("a mesh has no patches"),
        }
    }

    #[cfg(test)]
    pub(crate) fn closest_for_test(&self, ray: &Ray) -> Option<(f32, usize)> {
        self.bvh.closest(ray, 1e-5, f32::INFINITY)
    }

    #[cfg(test)]
    pub(crate) fn patch_for_test(&self, tri: usize) -> usize {
        self.patch_of[tri] as usize
    }

    /// The tessellation's vertices and triangles.
    pub fn tessellation(&self) -> (&[Vec3], &[[u32; 3]]) {
        (&self.tess.positions, &self.tess.triangles)
    }

    /// Unit outward normal at each tessellation vertex.
    pub fn vertex_normals(&self) -> &[Vec3] {
        &self.vertex_n
    }
}

/// Varying silhouette size (thesis 4.4, Fig 4.12): a scale factor over the surface that
/// multiplies the shell depth d and proportionally stretches the light texture
/// ("a proportionate (L_u, L_v) scaling of the light texture and object O_E thickness").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScaleMap {
    Constant,
    /// A smooth solid height texture: 1 + amount·n(P·frequency), n the Catmull-Rom lattice
    /// noise in [−½, ½] (so the scale stays in [1 − amount/2, 1 + amount/2]) evaluated at the undisplaced surface point (continuous across
    /// every patch seam).
    Noise {
        amount: f32,
        frequency: f32,
        seed: u64,
    },
}

impl ScaleMap {
    pub fn check(&self) -> Result<()> {
        if let ScaleMap::Noise {
            amount, frequency, ..
        } = *self
        {
            if !(amount.is_finite() && (0.0..=1.9).contains(&amount)) {
                return Err(Error::param(
                    "scale amount",
                    format!("{amount} is outside [0, 1.9]"),
                ));
            }
            if !(frequency.is_finite() && frequency > 0.0 && frequency <= 100.0) {
                return Err(Error::param(
                    "scale frequency",
                    format!("{frequency} is outside (0, 100]"),
                ));
            }
        }
        Ok(())
    }

    /// The scale factor at surface point `p` (always > 0).
    #[inline]
    pub fn at(&self, p: Vec3) -> f32 {
        match *self {
            ScaleMap::Constant => 1.0,
            ScaleMap::Noise {
                amount,
                frequency,
                seed,
            } => {
                // Building a noise object shuffles a permutation; they are cached per seed.
                1.0 + amount * noise_for(seed).noise(p * frequency)
            }
        }
    }
}

/// The lattice noise of a seed, built once per process and leaked (a scene has a few
/// seeds). Each thread remembers the ones it has used, so the renderer's per-pixel calls
/// ([`ScaleMap::at`]) take no lock: only a thread's first call for a seed does.
fn noise_for(seed: u64) -> &'static crate::author::noise::LatticeNoise {
    use crate::author::noise::LatticeNoise;
    use std::cell::RefCell;
    use std::sync::{Mutex, OnceLock};
    type Seeds = Vec<(u64, &'static LatticeNoise)>;
    thread_local! {
        static SEEN: RefCell<Seeds> = const { RefCell::new(Vec::new()) };
    }
    static ALL: OnceLock<Mutex<Seeds>> = OnceLock::new();
    let find = |c: &Seeds| c.iter().find(|(s, _)| *s == seed).map(|(_, n)| *n);
    if let Some(n) = SEEN.with_borrow(find) {
        return n;
    }
    let n = {
        let mut all = ALL
            .get_or_init(|| Mutex::new(Vec::new()))
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        find(&all).unwrap_or_else(|| {
            let n: &'static _ = Box::leak(Box::new(LatticeNoise::new(seed)));
            all.push((seed, n));
            n
        })
    };
    SEEN.with_borrow_mut(|c| c.push((seed, n)));
    n
}

/// The displaced outer surface O_E of silhouette grafting (thesis 4.4).
pub struct Shell {
    bvh: TriBvh,
    /// The same triangles walked from a known one ([`Shell::hit_from`]).
    walk: walk::Walk,
    positions: Vec<Vec3>,
    /// Per triangle, its normal (not unit) on the side away from the inner surface, and
    /// its first vertex.
    outward: Vec<Vec3>,
    corner: Vec<Vec3>,
    pub depth: f32,
    pub scale: ScaleMap,
}

/// The tolerance for the inner surface's points under shell crossings that asks for the
/// flat triangle's point ([`Surface::flat_point`]): the real-time path's chords through
/// the fur (issue 16), where the exact path takes the curved triangle's or the patch's
/// point within a pixel's tolerance. (Any tolerance admits the flat point; this one
/// says to take it.)
pub const FLAT: f32 = f32::INFINITY;

/// The shell crossings a camera ray keeps, nearest first: the entry, and enough after it
/// to see where a chord through a folded shell leaves the fur ([`Shell::chord_exit`]).
pub const SHELL_CROSSINGS: usize = 4;

/// Keeps crossing `c` among the nearest in `near` (sorted, nearest first), unless it is
/// within `eps` of one kept (the same crossing, found on two triangles: the nearer stays).
fn keep_crossing<const K: usize>(near: &mut [Option<(f32, usize)>; K], c: (f32, usize), eps: f32) {
    for kept in near.iter_mut().flatten() {
        if (kept.0 - c.0).abs() <= eps {
            if c.0 < kept.0 {
                *kept = c;
            }
            return;
        }
    }
    let mut carry = c;
    for slot in near.iter_mut() {
        match *slot {
            None => {
                *slot = Some(carry);
                return;
            }
            Some(kept) if carry.0 < kept.0 => {
                *slot = Some(carry);
                carry = kept;
            }
            Some(_) => {}
        }
    }
}

/// Table 3's classes with what was found.
#[derive(Clone, Copy, Debug)]
pub enum Classified {
    Background,
    Regular(SurfacePoint),
    Silhouette {
        entry: ChordEnd,
        exit: Option<ChordEnd>,
        /// Where the chord runs through two sheets of fur at once (its winding through
        /// the shell is 2 or more: a crease, where the shell folds over a concave
        /// region and two surfaces' furs overlap), as the t it begins and ends at.
        overlap: Option<(f32, f32)>,
    },
}

/// A chord's walk through the shell's crossings ([`Shell::winding`]).
struct Winding {
    exit: Option<(f32, usize)>,
    closed: bool,
    overlap: Option<(f32, f32)>,
}

/// How close in t two shell crossings of `ray` are one (a shared edge or vertex, met by
/// two triangles): 1e-4 along the ray.
fn same_crossing(ray: &Ray) -> f32 {
    1e-4 / ray.dir.length().max(1e-12)
}

/// Where a ray crosses the shell.
#[derive(Clone, Copy, Debug)]
pub struct ShellHit {
    pub t: f32,
    pub p: Vec3,
    /// The shell triangle crossed (where a walk to a nearby crossing starts:
    /// [`Shell::hit_from`]).
    pub tri: usize,
    /// The inner surface's data at the same surface coordinates.
    pub inner: SurfacePoint,
}

/// Where a silhouette's chord enters or leaves the shell: what the edge frame needs of
/// it, the inner surface's normal at the same surface coordinates — the normal of
/// [`ShellHit::inner`], to the bit, without the rest of the point (most chords never
/// need it: [`Shell::inner_at`]).
#[derive(Clone, Copy, Debug)]
pub struct ChordEnd {
    pub t: f32,
    pub p: Vec3,
    /// The shell triangle crossed.
    pub tri: usize,
    /// The inner surface's normal under the crossing.
    pub n: Vec3,
    /// The tolerance the inner surface's point is taken within ([`Surface::point_on`]).
    tolerance: f32,
}

impl Shell {
    /// The inner surface's point under chord end `e`: [`ShellHit::inner`] of the same
    /// crossing.
    pub fn inner_at(&self, surface: &Surface, e: &ChordEnd) -> SurfacePoint {
        surface.point_on(e.tri, e.p, &self.positions, e.tolerance)
    }

    /// The chord end at crossing `(t, tri)` of `ray`, its normal within `tolerance` of
    /// the patch's ([`Surface::normal_on`]).
    fn end_at(
        &self,
        surface: &Surface,
        ray: &Ray,
        (t, tri): (f32, usize),
        tolerance: f32,
    ) -> ChordEnd {
        let p = ray.at(t);
        ChordEnd {
            t,
            p,
            tri,
            n: surface.normal_on(tri, p, &self.positions, tolerance),
            tolerance,
        }
    }

    /// The first crossing of the shell along `ray` after `tmin`.
    pub fn hit(&self, surface: &Surface, ray: &Ray, tmin: f32) -> Option<ShellHit> {
        self.hit_within(surface, ray, tmin, f32::INFINITY, 0.0)
    }

    /// The first crossing of the shell along `ray` within (tmin, tmax); the inner
    /// surface's point under it within `tolerance` of the patch's (`Surface::point_on`;
    /// 0: the patch's).
    pub fn hit_within(
        &self,
        surface: &Surface,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
        tolerance: f32,
    ) -> Option<ShellHit> {
        Some(self.hit_at(surface, ray, self.bvh.closest(ray, tmin, tmax)?, tolerance))
    }

    /// [`Shell::hit_within`] for a short ray from inside the fur whose crossing lies near
    /// shell triangle `from` (a chord's entry, a parallel ray's crossing): the triangles
    /// walked from there (`surface::walk`), the BVH where the walk gives up. The same `t`
    /// as the BVH's wherever the walk ends on the BVH's triangle; it ends on the crossing
    /// nearest `from` over the shell, which is the ray's first unless another sheet of
    /// the shell lies nearer along it.
    pub fn hit_from(
        &self,
        surface: &Surface,
        ray: &Ray,
        from: usize,
        (tmin, tmax): (f32, f32),
        tolerance: f32,
    ) -> Option<ShellHit> {
        let c = self.closest_from(ray, from, tmin, tmax)?;
        Some(self.hit_at(surface, ray, c, tolerance))
    }

    /// [`Shell::hit_from`]'s crossing (`t`, triangle) and the shell's depth d·scale over
    /// it — `depth_at(inner.p)`, to the bit, without the inner surface's frame (a uniform
    /// shell's depth needs no point at all): what a silhouette's height profile reads.
    pub fn rise_from(
        &self,
        surface: &Surface,
        ray: &Ray,
        from: usize,
        (tmin, tmax): (f32, f32),
        tolerance: f32,
    ) -> Option<(f32, f32)> {
        let (t, tri) = self.closest_from(ray, from, tmin, tmax)?;
        Some((t, self.depth_on(surface, ray, (t, tri), tolerance)))
    }

    /// The nearest crossing within (tmin, tmax) by a walk from triangle `from`, else by
    /// the BVH.
    #[inline]
    fn closest_from(&self, ray: &Ray, from: usize, tmin: f32, tmax: f32) -> Option<(f32, usize)> {
        match self.walk.closest_from(ray, from, tmin, tmax) {
            walk::Walked::Hit(t, tri) => Some((t, tri)),
            walk::Walked::Lost => self.bvh.closest(ray, tmin, tmax),
        }
    }

    /// The shell's depth d·scale over its crossing `(t, tri)` of `ray`.
    #[inline]
    fn depth_on(
        &self,
        surface: &Surface,
        ray: &Ray,
        (t, tri): (f32, usize),
        tolerance: f32,
    ) -> f32 {
        match self.scale {
            ScaleMap::Constant => self.depth,
            ScaleMap::Noise { .. } => {
                let under = surface.point_on(tri, ray.at(t), &self.positions, tolerance);
                self.depth_at(under.p)
            }
        }
    }

    /// The crossing of `ray` with shell triangle `tri` at `t`, with the inner surface's
    /// point at the same surface coordinates (within `tolerance` of the patch's).
    fn hit_at(
        &self,
        surface: &Surface,
        ray: &Ray,
        (t, tri): (f32, usize),
        tolerance: f32,
    ) -> ShellHit {
        let p = ray.at(t);
        ShellHit {
            t,
            p,
            tri,
            inner: surface.point_on(tri, p, &self.positions, tolerance),
        }
    }

    /// Table 3 for one ray: the inner surface's hit (refined) makes it regular; otherwise
    /// the shell's entry and exit make it a silhouette ray. The inner surface is traced
    /// first: most rays that meet the object meet it, and need no shell test at all.
    pub fn classify(&self, surface: &Surface, ray: &Ray) -> Classified {
        if let Some(sp) = surface.hit(ray) {
            return Classified::Regular(sp);
        }
        let near = self.crossings(ray);
        self.classify_hits(surface, ray, None, &near, 0.0)
    }

    /// Table 3 from crossings found elsewhere ([`raster`] for camera rays): the inner
    /// surface's nearest (t, triangle), and the shell's nearest, nearest first (up to
    /// [`SHELL_CROSSINGS`]; the exit is [`Shell::chord_exit`]). The inner surface's
    /// points are within `lateral`·t of the patch's for a crossing at t (0: the patch's;
    /// [`Surface::point_near`]).
    pub fn classify_hits(
        &self,
        surface: &Surface,
        ray: &Ray,
        inner: Option<(f32, usize)>,
        near: &[Option<(f32, usize)>],
        lateral: f32,
    ) -> Classified {
        if let Some((t, tri)) = inner {
            return Classified::Regular(surface.point_near(tri, t, ray, lateral));
        }
        let at = |c: (f32, usize)| self.end_at(surface, ray, c, lateral * c.0);
        match near.first().copied().flatten() {
            None => Classified::Background,
            Some(e) => {
                let w = self.silhouette_winding(ray, near);
                Classified::Silhouette {
                    entry: at(e),
                    exit: w.exit.map(at),
                    overlap: w.overlap,
                }
            }
        }
    }

    /// The shell's [`SHELL_CROSSINGS`] nearest crossings of `ray`, nearest first, in one
    /// BVH traversal; crossings within 1e-4 of a kept one are the same (a shared edge).
    fn crossings(&self, ray: &Ray) -> [Option<(f32, usize)>; SHELL_CROSSINGS] {
        self.crossings_before(ray, f32::INFINITY)
    }

    /// Per triangle, whether it faces away from a point (`eye`, in the shell's frame):
    /// only those can be where a ray from there leaves the fur ([`Shell::chord_exit`]).
    pub fn faces_away_from(&self, eye: Vec3) -> Vec<bool> {
        self.outward
            .iter()
            .zip(&self.corner)
            .map(|(o, p)| (*p - eye).dot(*o) >= 0.0)
            .collect()
    }

    /// The shell's nearest crossings (`Shell::crossings`) nearer than `tmax` (the inner
    /// surface's hit: the shell in front of it, [`Shell::front_chord`]).
    pub fn crossings_before(
        &self,
        ray: &Ray,
        tmax: f32,
    ) -> [Option<(f32, usize)>; SHELL_CROSSINGS] {
        self.crossings_within(ray, 1e-5, tmax)
    }

    /// The shell's [`SHELL_CROSSINGS`] nearest crossings of `ray` in (tmin, tmax),
    /// nearest first.
    fn crossings_within(
        &self,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
    ) -> [Option<(f32, usize)>; SHELL_CROSSINGS] {
        // The ray is not shortened: every crossing is visited.
        let mut near = [None; SHELL_CROSSINGS];
        let eps = same_crossing(ray);
        self.bvh.traverse(ray, tmin, tmax, |t, tri| {
            if t < tmax {
                keep_crossing(&mut near, (t, tri), eps);
            }
            tmax
        });
        near
    }

    /// A chord through the fur that the ray enters and leaves before it meets the inner
    /// surface at `t_inner` (the fringe of a handle, a knob or a spout seen in front of
    /// the body), from the shell's crossings nearer than `t_inner`: its entry and exit
    /// when the ray's winding returns to 0 among them ([`Shell::chord_exit`]). `None` for
    /// the usual regular ray, which enters the fur above its hit and stays in it. The
    /// inner surface's points as [`Shell::classify_hits`]'s, within `lateral`·t.
    pub fn front_chord(
        &self,
        surface: &Surface,
        ray: &Ray,
        near: &[Option<(f32, usize)>],
        t_inner: f32,
        lateral: f32,
    ) -> Option<(ChordEnd, ChordEnd)> {
        let entry = near.first().copied().flatten().filter(|e| e.0 < t_inner)?;
        let w = self.winding(ray, near);
        let exit = w.exit.filter(|x| w.closed && x.0 < t_inner)?;
        let at = |c: (f32, usize)| self.end_at(surface, ray, c, lateral * c.0);
        Some((at(entry), at(exit)))
    }

    /// Where the chord that enters the shell at `near[0]` leaves the fur: the first
    /// later crossing at which the ray's winding through the shell (+1 across a triangle
    /// against its outward side, −1 along it) is back to 0. A shell folded over a concave
    /// region crosses itself, so a ray meets sheets that lie inside the fur, and the
    /// second crossing is not always the exit (the teapot's foot: in, in, out, out).
    /// When the crossings kept run out first, the walk goes on through the BVH's next
    /// ones (`Shell::silhouette_winding`); without a return to 0 among those either,
    /// the last of them; `None` for one crossing.
    pub fn chord_exit(&self, ray: &Ray, near: &[Option<(f32, usize)>]) -> Option<(f32, usize)> {
        self.silhouette_winding(ray, near).exit
    }

    /// [`Shell::winding`] of a silhouette chord (a ray that misses the inner surface):
    /// where the [`SHELL_CROSSINGS`] crossings kept run out with the ray still in the
    /// fur (more sheets cross than are kept: the knob's neck, where the lid's and the
    /// knob's shells fold over each other), the walk goes on through the next ones the
    /// BVH finds beyond the last.
    fn silhouette_winding(&self, ray: &Ray, near: &[Option<(f32, usize)>]) -> Winding {
        let w = self.winding(ray, near);
        let full = near.len() == SHELL_CROSSINGS && near.iter().all(Option::is_some);
        let Some(last) = near.last().copied().flatten().filter(|_| full && !w.closed) else {
            return w;
        };
        let eps = same_crossing(ray);
        let mut longer = [None; 2 * SHELL_CROSSINGS];
        longer[..SHELL_CROSSINGS].copy_from_slice(near);
        longer[SHELL_CROSSINGS..].copy_from_slice(&self.crossings_within(
            ray,
            last.0 + eps,
            f32::INFINITY,
        ));
        self.winding(ray, &longer)
    }

    /// The walk of [`Shell::chord_exit`]: the exit, whether the winding returned to 0
    /// there, and the span of t over which it was 2 or more before that (from the first
    /// crossing that raised it to 2 to the last that lowered it below).
    fn winding(&self, ray: &Ray, near: &[Option<(f32, usize)>]) -> Winding {
        let mut winding = 1i32;
        // Where the winding first rose to 2, and where it last fell below 2.
        let (mut last, mut rose, mut fell) = (None::<(f32, usize)>, None, None);
        let mut closed = false;
        for &(t, tri) in near.iter().skip(1).flatten() {
            let out = self.outward.get(tri).copied().unwrap_or(Vec3::ZERO);
            let before = winding;
            winding += if ray.dir.dot(out) < 0.0 { 1 } else { -1 };
            last = Some((t, tri));
            if before < 2 && winding >= 2 {
                rose.get_or_insert(t);
            } else if before >= 2 && winding < 2 {
                fell = Some(t);
            }
            if winding <= 0 {
                closed = true;
                break;
            }
        }
        // Still inside two sheets at the last crossing walked: the overlap runs to it.
        let end = if winding >= 2 {
            last.map(|l| l.0)
        } else {
            fell
        };
        Winding {
            exit: last,
            closed,
            overlap: rose.zip(end),
        }
    }

    /// The shell's tessellation (positions; the surface's triangles).
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// The local shell depth d·scale at an (undisplaced) surface point.
    #[inline]
    pub fn depth_at(&self, p: Vec3) -> f32 {
        self.depth * self.scale.at(p)
    }
}

/// A BVH over a triangle mesh (obvhs's compressed wide BVH, triangles stored in leaf
/// order for Möller–Trumbore tests without indirection).
struct TriBvh {
    bvh: Option<obvhs::cwbvh::CwBvh>,
    tris: Vec<obvhs::triangle::Triangle>,
    /// Mesh triangle of each stored triangle.
    index: Vec<u32>,
    /// Bounds of all triangles: rays that miss them skip the traversal.
    lo: Vec3,
    hi: Vec3,
}

impl TriBvh {
    fn new(m: &Mesh) -> TriBvh {
        use glam::Vec3A;
        let tris: Vec<obvhs::triangle::Triangle> = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| Vec3A::from(m.positions[i as usize]));
                obvhs::triangle::Triangle {
                    v0: a,
                    v1: b,
                    v2: c,
                }
            })
            .collect();
        if tris.is_empty() {
            return TriBvh {
                bvh: None,
                tris,
                index: Vec::new(),
                lo: Vec3::ZERO,
                hi: Vec3::ZERO,
            };
        }
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            obvhs::BvhBuildParams::medium_build(),
            &mut Default::default(),
        );
        let index = bvh.primitive_indices.clone();
        let tris = index.iter().map(|&i| tris[i as usize]).collect();
        let (lo, hi) = bounds(&m.positions);
        let pad = (hi - lo).max_element() * 1e-4 + 1e-6;
        TriBvh {
            bvh: Some(bvh),
            tris,
            index,
            lo: lo - pad,
            hi: hi + pad,
        }
    }

    /// Nearest hit: (t, mesh triangle).
    #[inline]
    fn closest(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, usize)> {
        let mut best = None;
        self.traverse(ray, tmin, tmax, |t, tri| {
            best = Some((t, tri));
            t
        });
        best
    }

    /// Visits the triangles the ray crosses (nearest-first pruning): `f(t, triangle)`
    /// returns the new far limit of the ray (t to keep only nearer hits, ∞ to go on).
    /// True when some visit shrank the ray.
    #[inline]
    fn traverse(
        &self,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
        mut f: impl FnMut(f32, usize) -> f32,
    ) -> bool {
        use glam::Vec3A;
        let Some(bvh) = self.bvh.as_ref() else {
            return false;
        };
        // Slab test against the bounds first (most camera rays of a frame miss them).
        let inv = ray.dir.recip();
        let (a, b) = ((self.lo - ray.origin) * inv, (self.hi - ray.origin) * inv);
        let (near, far) = (
            a.min(b).max_element().max(tmin),
            a.max(b).min_element().min(tmax),
        );
        if near > far || far.is_nan() {
            return false;
        }
        // `+ 0.0`: obvhs takes the traversal octant from sign bits (−0.0 would miss).
        let r = obvhs::ray::Ray::new(
            Vec3A::from(ray.origin),
            Vec3A::from(ray.dir + Vec3::ZERO),
            tmin,
            tmax,
        );
        let mut hit = obvhs::ray::RayHit::none();
        bvh.ray_traverse(r, &mut hit, |r, id| {
            let t = self.tris[id].intersect(r);
            if t.is_finite() {
                f(t, self.index[id] as usize)
            } else {
                f32::INFINITY
            }
        })
    }
}

fn bounds(ps: &[Vec3]) -> (Vec3, Vec3) {
    ps.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(l, h), p| (l.min(*p), h.max(*p)),
    )
}

/// Barycentric coordinates of `p` in triangle `tri`.
pub(crate) fn barycentric(positions: &[Vec3], tri: [u32; 3], p: Vec3) -> Vec3 {
    let [a, b, c] = tri.map(|i| positions[i as usize]);
    let (e1, e2, ep) = (b - a, c - a, p - a);
    let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (dp1, dp2) = (ep.dot(e1), ep.dot(e2));
    let det = d11 * d22 - d12 * d12;
    if det.abs() < 1e-30 {
        return Vec3::new(1.0, 0.0, 0.0);
    }
    let v = (d22 * dp1 - d12 * dp2) / det;
    let w = (d11 * dp2 - d12 * dp1) / det;
    Vec3::new(1.0 - v - w, v, w)
}

/// Newton's method on P(s, t) = origin + λ·dir from the triangle hit: the exact patch point
/// (converges in 2–3 steps from a tessellation of 10 or more steps per patch). Falls back
/// to the triangle's point when it does not converge inside the patch.
fn refine(
    g: &dyn Parametric,
    k: usize,
    uv: Vec2,
    t_hit: f32,
    p_hit: Vec3,
    ray: &Ray,
    lateral: f32,
) -> SurfacePoint {
    let (mut s, mut t, mut lam) = (uv.x, uv.y, t_hit);
    let mut ok = false;
    let mut e = g.eval(k, s, t);
    let dd = ray.dir.length_squared();
    for _ in 0..4 {
        let (p, ps, pt) = e;
        let f = p - (ray.origin + ray.dir * lam);
        if f.length_squared() < 1e-11 * (1.0 + p.length_squared()) {
            ok = true;
            break;
        }
        // Close enough across the ray (its depth error is immaterial to the pixel).
        if lateral > 0.0 && dd > 0.0 {
            let across = f - ray.dir * (f.dot(ray.dir) / dd);
            if across.length_squared() <= (lateral * lam) * (lateral * lam) {
                ok = true;
                break;
            }
        }
        let j = Mat3::from_cols(ps, pt, -ray.dir);
        let det = j.determinant();
        if !det.is_finite() || det.abs() < 1e-20 {
            break;
        }
        let d = j.inverse() * f;
        s -= d.x;
        t -= d.y;
        lam -= d.z;
        if !(s.is_finite() && t.is_finite()) {
            break;
        }
        e = g.eval(k, s, t);
    }
    let inside = (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t);
    if ok && inside && lam > 0.0 {
        // The converged evaluation is the point: no need to evaluate again.
        point_from(g, k, s, t, e)
    } else if ok
        && lam > 0.0
        && (-1e-3..=1.0 + 1e-3).contains(&s)
        && (-1e-3..=1.0 + 1e-3).contains(&t)
    {
        param_point(g, k, s.clamp(0.0, 1.0), t.clamp(0.0, 1.0))
    } else {
        let mut sp = param_point(g, k, uv.x.clamp(0.0, 1.0), uv.y.clamp(0.0, 1.0));
        sp.p = p_hit;
        sp
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn a_seeds_noise_is_built_once_and_shared_by_every_thread() {
        // The scale map's noise (`ScaleMap::at`): one per seed for the whole process, so
        // every thread samples the same field; a thread's later calls find it without a
        // lock. Seeds no other test uses.
        let here: *const _ = noise_for(0x5ca1e);
        assert!(std::ptr::eq(here, noise_for(0x5ca1e)));
        let (there, other) = std::thread::spawn(|| {
            let a: *const _ = noise_for(0x5ca1e);
            let b: *const _ = noise_for(0x5ca1f);
            (a as usize, b as usize)
        })
        .join()
        .expect("a thread");
        assert_eq!(there, here as usize);
        assert_ne!(other, there);
        assert_eq!(noise_for(0x5ca1f) as *const _ as usize, other);
        // Different seeds, different fields.
        let p = Vec3::new(0.3, 1.7, 2.2);
        assert_ne!(noise_for(0x5ca1e).noise(p), noise_for(0x5ca1f).noise(p));
    }

    /// Rays from `eye` through 40 × 40 points of the plane z = 0 across the teapot.
    pub(crate) fn ray_fan(eye: Vec3) -> impl Iterator<Item = Ray> {
        (0..40).flat_map(move |a| {
            (0..40).map(move |b| {
                let target = Vec3::new(-2.5 + a as f32 * 0.125, b as f32 * 0.08, 0.0);
                Ray::new(eye, target - eye)
            })
        })
    }

    #[test]
    fn a_block_texture_must_close_where_the_surface_does() {
        let (t, c) = (Vec2::new(6.0, 4.0), Vec2::new(4.0, 4.0));
        let e = Surface::named_for_texture("sphere", t, c)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("multiple") && e.contains("O_u"), "{e}");
        assert!(Surface::named_for_texture("sphere", Vec2::new(8.0, 4.0), c).is_ok());
        // The plane does not close: any count.
        assert!(Surface::named_for_texture("plane", t, c).is_ok());
        // The teapot lays its rings out on the block.
        assert!(Surface::named_for_texture("teapot", t, c).is_ok());
    }

    #[test]
    fn newton_refinement_lands_on_the_exact_sphere() {
        let s = Surface::named("sphere").unwrap();
        for d in [
            Vec3::new(-3.0, -0.6, -2.0),
            Vec3::new(-3.0, 0.4, -2.2),
            Vec3::new(-2.5, 1.5, -2.0),
        ] {
            let r = Ray::new(-d, d);
            let p = s.hit(&r).unwrap();
            assert!(
                (p.p.length() - 1.0).abs() < 2e-6,
                "refined point off the sphere by {}",
                p.p.length() - 1.0
            );
            assert!((p.n - p.p).length() < 1e-3);
        }
    }

    #[test]
    fn refinement_stops_within_the_lateral_tolerance_and_only_there() {
        let s = Surface::named("teapot").unwrap();
        let eye = Vec3::new(4.0, 3.0, 6.0);
        let (mut checked, mut early) = (0, 0);
        for ray in ray_fan(eye) {
            let Some((t, tri)) = s.bvh.closest(&ray, 1e-5, f32::INFINITY) else {
                continue;
            };
            let across = |p: Vec3| (p - ray.origin).cross(ray.dir).length() / ray.dir.length();
            let exact = s.point_at(tri, t, &ray);
            assert!(
                across(exact.p) < 2e-5 * t,
                "exact point {} off",
                across(exact.p)
            );
            for lateral in [1e-4f32, 1e-3, 4e-3] {
                let near = s.point_near(tri, t, &ray, lateral);
                // Within the tolerance across the ray per unit of its parameter (the
                // accepted step's parameter is within 1 % of the triangle's t).
                let limit = lateral * t * 1.01 + 1e-6;
                assert!(across(near.p) <= limit, "{} > {limit}", across(near.p));
                // The normal turns with the point (no radius of curvature under 0.1;
                // the lid's pole takes its normal from a nudged point).
                let moved = (near.p - exact.p).length();
                let turned = (near.n - exact.n).length();
                assert!(
                    turned <= 10.0 * moved + 5e-3,
                    "{lateral}: turned {turned}, moved {moved}"
                );
                if near.p != exact.p {
                    early += 1;
                }
            }
            checked += 1;
        }
        assert!(checked > 500, "{checked} rays met the teapot");
        // The coarser tolerances stop before convergence on most rays.
        assert!(early > checked, "{early} early stops over {checked} rays");
    }

    #[test]
    fn shell_of_a_sphere_is_the_offset_sphere() {
        let s = Surface::named("sphere").unwrap();
        let sh = s.shell(0.2, ScaleMap::Constant).unwrap();
        let r = Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, 0.0, -1.0));
        let h = sh.hit(&s, &r, 1e-5).unwrap();
        assert!((h.p.length() - 1.2).abs() < 2e-3, "{}", h.p.length());
        // Every vertex moved out by the depth, the poles' too (whose normal f32 rounding
        // once turned inwards at the south pole, pulling the shell into the sphere).
        for p in sh.positions() {
            assert!(
                (p.length() - 1.2).abs() < 1e-4,
                "shell vertex {p} at {}",
                p.length()
            );
        }
        assert!((h.inner.p.length() - 1.0).abs() < 1e-4);
        assert!(s.shell(f32::NAN, ScaleMap::Constant).is_err());
        assert!(s
            .shell(
                0.1,
                ScaleMap::Noise {
                    amount: 5.0,
                    frequency: 1.0,
                    seed: 1
                }
            )
            .is_err());
    }

    #[test]
    fn crossings_are_kept_nearest_first_once_each_and_only_the_nearest() {
        let mut near = [None; 3];
        for c in [
            (5.0, 0),
            (2.0, 1),
            (2.00005, 2),
            (9.0, 3),
            (1.0, 4),
            (1.99995, 5),
        ] {
            keep_crossing(&mut near, c, 1e-4);
        }
        // 2.0 and 2.00005 are one crossing (found twice on a shared edge), and so is
        // 1.99995, which is nearer and replaces it; 9.0 is beyond the three kept.
        assert_eq!(near, [Some((1.0, 4)), Some((1.99995, 5)), Some((5.0, 0))]);
    }

    type Near = [Option<(f32, usize)>; SHELL_CROSSINGS];

    /// The Fig 5.2 camera's rays (at 200×168) that cross the furry teapot's shell at
    /// least twice but miss the teapot, each with its nearest crossings; and the teapot's
    /// tessellation vertices (distances to the surface are taken to the nearest of them).
    fn teapot_silhouette_rays(depth: f32) -> (Shell, Vec<(Ray, Near)>, Vec<Vec3>) {
        let s = Surface::named("teapot").unwrap();
        let sh = s.shell(depth, ScaleMap::Constant).unwrap();
        let cam = crate::lightfield::view::Camera {
            eye: Vec3::new(5.0, 4.5, 8.5),
            look_at: Vec3::new(0.2, 1.3, 0.0),
            up: Vec3::Y,
            fov_deg: 36.0,
            width: 200,
            height: 168,
        };
        let rays = cam.rays().unwrap();
        let mut out = Vec::new();
        for y in 0..cam.height {
            for x in 0..cam.width {
                let ray = rays.ray(x, y);
                let near = sh.crossings(&ray);
                if s.hit(&ray).is_none() && near[1].is_some() {
                    out.push((ray, near));
                }
            }
        }
        (sh, out, s.tessellation().0.to_vec())
    }

    #[test]
    fn chord_ends_carry_the_normal_of_their_inner_point_to_the_bit() {
        let (s, sh) = {
            let s = Surface::named("teapot").unwrap();
            let sh = s.shell(0.18, ScaleMap::Constant).unwrap();
            (s, sh)
        };
        s.prepare_curved();
        let (_, rays, _) = teapot_silhouette_rays(0.18);
        let mut checked = 0;
        // The curved triangles' normal (a tolerance), the patch's (none) and the flat
        // triangle's (the real-time path's).
        for lateral in [2e-3, 0.0, FLAT] {
            for (ray, near) in rays.iter().step_by(7) {
                let Classified::Silhouette { entry, exit, .. } =
                    sh.classify_hits(&s, ray, None, near, lateral)
                else {
                    panic!("a silhouette ray")
                };
                for e in std::iter::once(entry).chain(exit) {
                    let full = sh.hit_at(&s, ray, (e.t, e.tri), lateral * e.t);
                    assert_eq!(
                        e.n.to_array().map(f32::to_bits),
                        full.inner.n.to_array().map(f32::to_bits)
                    );
                    assert_eq!(sh.inner_at(&s, &e), full.inner);
                    checked += 1;
                }
            }
        }
        assert!(checked > 400, "{checked}");
    }

    #[test]
    fn flat_points_under_chord_ends_are_the_flat_triangles_and_near_the_patchs() {
        // Under each chord end of the teapot's silhouette rays: with FLAT, the inner
        // triangle's point at the shell crossing's barycentric weights, its frame and O
        // interpolated between the vertices; within the tessellation's error of the
        // patch's point at the same place.
        let (sh, rays, _) = teapot_silhouette_rays(0.18);
        let s = Surface::named("teapot").unwrap();
        s.prepare_curved();
        let (mut n, mut worst, mut worst_n, mut off) = (0, 0f32, 1f32, 0);
        for (ray, near) in &rays {
            let Classified::Silhouette { entry, exit, .. } =
                sh.classify_hits(&s, ray, None, near, FLAT)
            else {
                continue;
            };
            for e in std::iter::once(entry).chain(exit) {
                let flat = sh.inner_at(&s, &e);
                let tri = s.tess.triangles[e.tri];
                let b = barycentric(&sh.positions, tri, e.p).max(Vec3::ZERO);
                let b = b / (b.x + b.y + b.z);
                let [x, y, z] = tri.map(|i| s.tess.positions[i as usize]);
                assert!((flat.p - (x * b.x + y * b.y + z * b.z)).length() < 1e-5);
                assert_eq!(flat, s.flat_point(e.tri, b, flat.p));
                assert_eq!(e.n, flat.n);
                let exact = sh.inner_at(
                    &s,
                    &ChordEnd {
                        tolerance: 0.0,
                        ..e
                    },
                );
                worst = worst.max((flat.p - exact.p).length());
                worst_n = worst_n.min(flat.n.dot(exact.n));
                off += usize::from(flat.n.dot(exact.n) < 0.9986);
                assert!(
                    (flat.o - exact.o).abs().max_element() < 2e-3,
                    "{:?}",
                    flat.o - exact.o
                );
                n += 1;
            }
        }
        // The teapot is 6.4 units across; its tessellation's sag is about a hundredth
        // of a unit at most (measured 0.011), its normals' error a few degrees but at
        // the spout's tip, the most curved triangles (measured: 52 of 4 474 beyond 3°,
        // none beyond 11°).
        assert!(n > 4000, "{n}");
        assert!(worst < 0.02, "{worst}");
        assert!(worst_n > 0.98, "{worst_n}");
        assert!(off * 50 < n, "{off} of {n} beyond 3°");
    }

    #[test]
    fn walked_height_rays_meet_the_bvh_crossing_where_no_other_sheet_is_nearer() {
        // Up from the middle of each silhouette chord of the teapot (as the edge frame's
        // height ray), walked from the entry's triangle, and then the parallel rays from
        // its quarter points walked from the middle's crossing.
        let depth = 0.18;
        let (sh, rays, _) = teapot_silhouette_rays(depth);
        let s = Surface::named("teapot").unwrap();
        let (mut same, mut nearer_sheet, mut n) = (0, 0, 0);
        for (ray, near) in &rays {
            let Classified::Silhouette {
                entry,
                exit: Some(exit),
                ..
            } = sh.classify_hits(&s, ray, None, near, 0.0)
            else {
                continue;
            };
            // The edge frame's normal: the ends' mean, across the view.
            let (p, q) = (entry.p, exit.p);
            let d = ray.dir.normalize();
            let m = (entry.n + exit.n).normalize();
            let up = (m - d * m.dot(d)).normalize();
            let mut from = entry.tri;
            for f in [0.5, 0.25, 0.75] {
                let r = Ray::new(p + (q - p) * f, up);
                let bvh = sh.bvh.closest(&r, 1e-6, 1.0);
                let walked = sh.closest_from(&r, from, 1e-6, 1.0);
                n += 1;
                match (walked, bvh) {
                    (Some(w), Some(b)) if w.0.to_bits() == b.0.to_bits() => same += 1,
                    // The walk keeps to the sheet it starts on: where it differs, the BVH
                    // met another sheet first (a crease's overlapping fur).
                    (Some(w), Some(b)) => {
                        assert!(b.0 < w.0, "the walk's {w:?} before the BVH's {b:?}");
                        nearer_sheet += 1;
                    }
                    (w, b) => assert_eq!(w, b, "the walk falls back to the BVH"),
                }
                if f == 0.5 {
                    if let Some(w) = walked {
                        from = w.1;
                    }
                }
            }
        }
        assert!(n > 4000, "{n} rays");
        // Measured: 6431 of 6711 (95.8 %) the BVH's crossing to the bit, 267 (4.0 %)
        // another sheet nearer, 13 missed by both.
        assert!(
            same as f32 > 0.95 * n as f32,
            "{same} of {n} the same ({nearer_sheet} nearer sheets)"
        );
    }

    #[test]
    fn a_chord_ends_where_the_ray_leaves_the_fur_not_where_the_shell_folds() {
        let depth = 0.18;
        let (sh, rays, vertices) = teapot_silhouette_rays(depth);
        let after = |ray: &Ray, t: f32| {
            let p = ray.at(t + 0.01 / ray.dir.length());
            vertices
                .iter()
                .map(|v| (*v - p).length())
                .fold(f32::INFINITY, f32::min)
        };
        // Still inside the fur just past a chord's end: nearer the surface than 0.8 d.
        let (mut inside_second, mut inside_exit, mut moved) = (0, 0, 0);
        for (ray, near) in &rays {
            let second = near[1].unwrap();
            let exit = sh.chord_exit(ray, near).unwrap();
            assert!(exit.0 >= second.0, "an exit before the second crossing");
            moved += usize::from(exit != second);
            inside_second += usize::from(after(ray, second.0) < 0.8 * depth);
            inside_exit += usize::from(after(ray, exit.0) < 0.8 * depth);
        }
        let n = rays.len();
        assert!(n > 1500, "{n} silhouette rays");
        // Where the shell folds (the foot, the lid's rim, the spout's and handle's roots)
        // the second crossing is often a sheet inside the fur (measured: 206 of 2237
        // rays, 9.2 %; 438 chords end later); the winding's exit leaves the fur on all
        // but 2 (0.1 %). Where more sheets cross than are kept (the knob's neck) the walk
        // goes on through the BVH's next crossings: with the kept ones alone, 34 (1.5 %)
        // ended inside the fur.
        assert!(
            moved * 20 > n,
            "{moved} of {n} chords end past the second crossing"
        );
        assert!(
            inside_second * 15 > n,
            "second crossing inside the fur: {inside_second}"
        );
        assert!(
            inside_exit * 200 < n && inside_exit * 3 < inside_second,
            "winding exit inside the fur on {inside_exit} of {n} rays (second crossing: {inside_second})"
        );
    }

    /// Where the shell folds, the chord's winding reaches 2 between two crossings: the
    /// overlap starts at a crossing after the entry and ends by the exit, and its middle
    /// lies inside the fur (nearer the surface than the depth).
    #[test]
    fn a_chord_through_a_fold_runs_through_two_sheets_between_its_inner_crossings() {
        let depth = 0.18;
        let (sh, rays, vertices) = teapot_silhouette_rays(depth);
        let nearest = |p: Vec3| {
            vertices
                .iter()
                .map(|v| (*v - p).length())
                .fold(f32::INFINITY, f32::min)
        };
        let (mut folded, mut inside) = (0, 0);
        for (ray, near) in &rays {
            let w = sh.silhouette_winding(ray, near);
            let Some((a, b)) = w.overlap else {
                continue;
            };
            folded += 1;
            let (entry, exit) = (near[0].unwrap().0, w.exit.unwrap().0);
            assert!(entry < a && a <= b && b <= exit, "{near:?} {a} {b}");
            assert!(near.iter().flatten().any(|c| c.0 == a), "{near:?} {a}");
            inside += usize::from(nearest(ray.at(0.5 * (a + b))) < depth);
        }
        // Measured: 438 of 2237 chords run through a fold (as many as end past the
        // second crossing), and 394 of their overlaps' middles (90 %) lie within the
        // depth of a vertex (the nearest vertex overstates the distance to the surface).
        let n = rays.len();
        assert!(folded * 20 > n, "{folded} of {n} chords through a fold");
        assert!(
            inside * 20 > folded * 17,
            "{inside} of {folded} overlaps inside the fur"
        );
    }

    #[test]
    fn a_shell_that_does_not_fold_ends_chords_at_the_second_crossing() {
        let s = Surface::named("sphere").unwrap();
        let sh = s.shell(0.3, ScaleMap::Constant).unwrap();
        let eye = Vec3::new(0.3, -0.2, 6.0);
        let mut grazing = 0;
        for k in 0..400 {
            // Rays fanned over the shell's rim, between radii 0.95 and 1.35 off the axis.
            let a = k as f32 * 0.157;
            let r = 0.95 + 0.001 * k as f32;
            let ray = Ray::new(eye, Vec3::new(r * a.cos(), r * a.sin(), 0.0) - eye);
            let near = sh.crossings(&ray);
            if s.hit(&ray).is_some() || near[1].is_none() {
                continue;
            }
            grazing += 1;
            assert_eq!(
                near[2], None,
                "a convex shell is crossed twice: {near:?} {:?}",
                ray.dir
            );
            assert_eq!(sh.chord_exit(&ray, &near), near[1]);
            assert_eq!(sh.silhouette_winding(&ray, &near).overlap, None);
        }
        assert!(grazing > 100, "{grazing} rays through the shell alone");
    }

    #[test]
    fn vertex_normals_agree_along_every_edge_poles_included() {
        // Neighbouring vertices are a few degrees apart, but for the teapot's spout lip,
        // which turns over within a row of vertices (92°); a flipped one is at −1.
        for (name, least) in [
            ("sphere", 0.5),
            ("torus", 0.5),
            ("hat", 0.5),
            ("teapot", -0.5),
            ("teapot-bands", -0.5),
        ] {
            let s = Surface::named(name).unwrap();
            let n = s.vertex_normals();
            let mut worst = 1.0f32;
            for t in s.tessellation().1 {
                let [a, b, c] = t.map(|i| n[i as usize]);
                worst = worst.min(a.dot(b)).min(b.dot(c)).min(c.dot(a));
            }
            assert!(worst > least, "{name}: normals {worst} apart along an edge");
        }
    }

    #[test]
    fn a_ray_through_fur_before_the_surface_it_meets_has_a_front_chord() {
        // The torus (tube of radius 0.3 on a ring of 0.7 about y) under fur 0.1 deep. A
        // ray falling along −z passes 0.05 over the near tube's top (z = 0.7), leaves its
        // fur, crosses the hole and meets the far tube's top surface, inside its fur.
        let s = Surface::named("torus").unwrap();
        let d = 0.1;
        let sh = s.shell(d, ScaleMap::Constant).unwrap();
        let (y0, k) = (0.35 + 1.3 * 0.2 / 1.4, 0.2 / 1.4);
        let ray = Ray::new(Vec3::new(0.0, y0, 2.0), Vec3::new(0.0, -k, -1.0));
        let hit = s.hit(&ray).expect("the far tube");
        assert!(hit.p.z < -0.4 && hit.p.z > -0.7, "{}", hit.p);
        let t_inner = (hit.p - ray.origin).dot(ray.dir) / ray.dir.length_squared();
        let near = sh.crossings_before(&ray, t_inner);
        assert!(near.iter().flatten().all(|c| c.0 < t_inner));
        let (entry, exit) = sh
            .front_chord(&s, &ray, &near, t_inner, 0.0)
            .expect("a chord through the near tube's fur");
        // Both on the near tube's shell: 0.3 + d from its centre circle (to the
        // tessellation's accuracy), on either side of its top.
        let off_tube = |p: Vec3| ((p.x * p.x + p.z * p.z).sqrt() - 0.7).hypot(p.y);
        for (what, p) in [("entry", entry.p), ("exit", exit.p)] {
            assert!(
                (off_tube(p) - (0.3 + d)).abs() < 4e-3,
                "{what} {p}: {}",
                off_tube(p)
            );
        }
        assert!(
            entry.p.z > 0.7 && exit.p.z < 0.7 && exit.p.z > 0.4,
            "{} {}",
            entry.p,
            exit.p
        );
        assert!(entry.t < exit.t && exit.t < t_inner);
        // Without the far tube in the way (the shell's crossings beyond it too), the
        // same chord is a silhouette's; and a ray straight down onto the near tube is in
        // its fur from the shell to the surface: no front chord.
        assert_eq!(
            sh.chord_exit(&ray, &sh.crossings(&ray)).map(|c| c.1),
            Some(exit_tri(&sh, &ray, exit.t))
        );
        let down = Ray::new(Vec3::new(0.013, 2.0, 0.71), Vec3::new(0.0, -1.0, 0.0));
        let top = s.hit(&down).expect("the near tube");
        let t_top = (top.p - down.origin).dot(down.dir);
        let above = sh.crossings_before(&down, t_top);
        assert!(above[0].is_some());
        assert!(sh.front_chord(&s, &down, &above, t_top, 0.0).is_none());
    }

    /// The triangle of `ray`'s shell crossing at `t`.
    fn exit_tri(sh: &Shell, ray: &Ray, t: f32) -> usize {
        sh.crossings(ray)
            .into_iter()
            .flatten()
            .find(|c| (c.0 - t).abs() < 1e-6)
            .expect("the exit among the crossings")
            .1
    }
}
