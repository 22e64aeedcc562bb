//! Rendering light-textured surfaces (thesis 4.1, 5): camera rays meet the surface, the
//! surface frame (dP/dO_u, dP/dO_v, N) carries the view vector into the light texture,
//! which is looked up (optionally displaced by a field at the global surface coordinates,
//! thesis 3.2 applied "globally over the entire surface") and composited premultiplied
//! over the surface's base colour. No silhouette grafting yet (thesis 4.4, issue 5).

use glam::{Vec2, Vec3, Vec4};

use super::tile::LightTexture;
use crate::animate::grid::FieldGrid;
use crate::animate::DisplacementField;
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::lightfield::{Camera, Filter, Ray, Slab};
use crate::surface::{teapot_patches, tessellate, BicubicPatch};
use crate::trace::{Material, Scene, SceneBuilder, Shape};

/// A point on a parameterised surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub p: Vec3,
    /// Unit outward normal.
    pub n: Vec3,
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    /// Surface coordinates (O_u, O_v) ∈ [0, 1]².
    pub o: Vec2,
}

/// The surfaces a light texture can be tiled over (so far).
pub enum Surface {
    /// The square [−1, 1]² in the plane y = 0, facing +y; O_u along +x, O_v along −z.
    Plane,
    /// The unit sphere at the origin; O_u = longitude / 2π, O_v from the south pole (0) to
    /// the north pole (1).
    Sphere,
    /// The Newell teapot, tessellated for ray queries and refined to the exact patch.
    /// O_u runs around the pot (4 patches), O_v down its profile from the knob of the lid
    /// (0) to the bottom (1) in six bands (knob, lid, rim, upper body, lower body, bottom);
    /// the handle and the spout each take the whole [0, 1]² over their 2×2 patches.
    Teapot {
        patches: Vec<BicubicPatch>,
        patch_of: Vec<u32>,
        scene: Box<Scene>,
        flip: bool,
    },
}

impl Surface {
    pub fn named(name: &str) -> Result<Surface> {
        match name {
            "plane" => Ok(Surface::Plane),
            "sphere" => Ok(Surface::Sphere),
            "teapot" => Ok(Surface::teapot()),
            _ => Err(Error::param(
                "surface",
                format!("unknown surface '{name}' (plane, sphere, teapot)"),
            )),
        }
    }

    pub fn teapot() -> Surface {
        let patches = teapot_patches();
        let t = tessellate(&patches, 10);
        let mut b = SceneBuilder::default();
        let m = b.material(Material::matte(Vec3::ONE));
        b.add_mesh(t.mesh, m);
        // Orient (dP/dO_u, dP/dO_v, N) so N points out of the body.
        let probe = Self::teapot_point(&patches, 5, 0.5, 0.5, false);
        let flip = probe.n.dot(Vec3::new(probe.p.x, 0.0, probe.p.z)) < 0.0;
        Surface::Teapot {
            patches,
            patch_of: t.patch_of,
            scene: Box::new(b.build()),
            flip,
        }
    }

    /// (columns around, rows down, band offset, bands) of teapot patch `k`.
    fn teapot_layout(k: usize) -> (f32, f32, f32, f32) {
        match k {
            0..=3 => (4.0, 1.0, 2.0, 6.0),
            4..=7 => (4.0, 1.0, 3.0, 6.0),
            8..=11 => (4.0, 1.0, 4.0, 6.0),
            12..=19 => (2.0, 2.0, 0.0, 1.0),
            20..=23 => (4.0, 1.0, 0.0, 6.0),
            24..=27 => (4.0, 1.0, 1.0, 6.0),
            _ => (4.0, 1.0, 5.0, 6.0),
        }
    }

    fn teapot_point(
        patches: &[BicubicPatch],
        k: usize,
        s: f32,
        t: f32,
        flip: bool,
    ) -> SurfacePoint {
        let (p, ds, dt) = patches[k].eval(s, t);
        let (cols, rows, band, bands) = Self::teapot_layout(k);
        let (col, row) = match k {
            12..=19 => (((k - 12) % 2) as f32, (((k - 12) / 2) % 2) as f32),
            _ => ((k % 4) as f32, 0.0),
        };
        let ou = (col + t) / cols;
        let ov = (band + (row + s) / rows) / bands;
        // dP/dO_u = dP/dt · cols; dP/dO_v = dP/ds · rows · bands.
        let mut dpdu = dt * cols;
        let mut dpdv = ds * (rows * bands);
        let mut o = Vec2::new(ou, ov);
        if flip {
            dpdv = -dpdv;
            o.y = 1.0 - o.y;
        }
        let mut n = dpdu.cross(dpdv);
        if n.length_squared() < 1e-16 {
            n = patches[k].normal(s, t) * if flip { 1.0 } else { -1.0 };
            dpdu = dpdu.normalize_or(n.any_orthonormal_vector()) * dpdv.length().max(1e-3);
        }
        SurfacePoint {
            p,
            n: n.normalize_or_zero(),
            dpdu,
            dpdv,
            o,
        }
    }

    /// The nearest surface point along a ray.
    pub fn hit(&self, ray: &Ray) -> Option<SurfacePoint> {
        match self {
            Surface::Plane => {
                if ray.dir.y == 0.0 {
                    return None;
                }
                let t = -ray.origin.y / ray.dir.y;
                let p = ray.at(t);
                (t > 0.0 && p.x.abs() <= 1.0 && p.z.abs() <= 1.0).then(|| SurfacePoint {
                    p,
                    n: Vec3::Y,
                    dpdu: Vec3::X * 2.0,
                    dpdv: Vec3::Z * -2.0,
                    o: Vec2::new((p.x + 1.0) / 2.0, (1.0 - p.z) / 2.0),
                })
            }
            Surface::Sphere => {
                let d = ray.dir.normalize();
                let b = ray.origin.dot(d);
                let c = ray.origin.length_squared() - 1.0;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let t = -b - disc.sqrt();
                if t <= 0.0 {
                    return None;
                }
                let p = ray.origin + d * t;
                let phi = p.z.atan2(p.x);
                let theta = p.y.clamp(-1.0, 1.0).acos();
                let (st, ct) = theta.sin_cos();
                let (sp, cp) = phi.sin_cos();
                let tau = std::f32::consts::TAU;
                let dpdu = Vec3::new(-st * sp, 0.0, st * cp) * tau;
                let dpdv = Vec3::new(ct * cp, -st, ct * sp) * -std::f32::consts::PI;
                let dpdu = if dpdu.length_squared() < 1e-12 {
                    Vec3::new(-sp, 0.0, cp) * 1e-3
                } else {
                    dpdu
                };
                // O_u = ½ − φ/2π runs eastwards seen from outside, so (dP/dO_u, dP/dO_v, N) is
                // right-handed with N outward.
                Some(SurfacePoint {
                    p,
                    n: p.normalize(),
                    dpdu: -dpdu,
                    dpdv,
                    o: Vec2::new(
                        (0.5 - phi / tau).rem_euclid(1.0),
                        1.0 - theta / std::f32::consts::PI,
                    ),
                })
            }
            Surface::Teapot {
                scene,
                patch_of,
                flip,
                patches,
            } => {
                let h = scene.closest(ray, 1e-5, f32::INFINITY)?;
                let Shape::Triangle { index, .. } = scene.primitives()[h.prim as usize].shape
                else {
                    return None;
                };
                let k = patch_of[index as usize] as usize;
                let mut sp = Self::teapot_point(
                    patches,
                    k,
                    h.uv.x.clamp(0.0, 1.0),
                    h.uv.y.clamp(0.0, 1.0),
                    *flip,
                );
                sp.p = h.p;
                Some(sp)
            }
        }
    }
}

/// How a light-textured surface is rendered.
pub struct TextureRender<'a> {
    pub slab: &'a Slab,
    pub texture: LightTexture,
    pub surface: &'a Surface,
    pub filter: Filter,
    /// Colour under the light texture (linear), lit by `light` with this ambient.
    pub base: Vec3,
    pub light: Vec3,
    pub ambient: f32,
    pub background: Vec4,
    pub field: Option<&'a dyn DisplacementField>,
    pub time: f32,
}

impl TextureRender<'_> {
    /// Renders a frame: rows in parallel, every pixel from its own ray (bit-identical on
    /// any thread count).
    pub fn render(&self, camera: &Camera) -> Result<Frame> {
        let rays = camera.rays()?;
        let grid = self
            .field
            .map(|f| FieldGrid::sample(f, Vec2::ZERO, self.texture.tiles, self.time));
        let light = self.light.normalize_or_zero();
        crate::lightfield::view::render_rays(&rays, |ray| {
            let Some(sp) = self.surface.hit(ray) else {
                return self.background;
            };
            let Some(tr) = self.texture.map(ray.dir, sp.dpdu, sp.dpdv, sp.n, sp.o) else {
                return self.background;
            };
            let ds = grid.as_ref().map_or(Vec2::ZERO, |g| {
                g.at(sp.o.x * self.texture.tiles.x, sp.o.y * self.texture.tiles.y)
            });
            let fur = self.texture.sample(self.slab, &tr, ds, self.filter);
            let base = (self.base
                * (self.ambient + (1.0 - self.ambient) * sp.n.dot(light).max(0.0)))
            .extend(1.0);
            fur + base * (1.0 - fur.w)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_right_handed_and_outward() {
        for s in [Surface::Plane, Surface::Sphere, Surface::teapot()] {
            for (o, d) in [
                (Vec3::new(0.3, 3.0, 0.2), Vec3::new(-0.05, -1.0, 0.02)),
                (Vec3::new(3.0, 1.5, 4.0), Vec3::new(-3.0, -1.0, -4.0)),
                (Vec3::new(-4.0, 0.8, 0.3), Vec3::new(4.0, 0.1, -0.3)),
            ] {
                let Some(p) = s.hit(&Ray::new(o, d)) else {
                    continue;
                };
                let n = p.dpdu.cross(p.dpdv).normalize();
                assert!(
                    n.dot(p.n) > 0.9,
                    "frame not right-handed with N at {}: {n} vs {}",
                    p.p,
                    p.n
                );
                assert!(
                    p.n.dot(d) < 0.0 || matches!(s, Surface::Teapot { .. }),
                    "normal faces away from the viewer at {}",
                    p.p
                );
                assert!(
                    (0.0..=1.0).contains(&p.o.x) && (0.0..=1.0).contains(&p.o.y),
                    "{:?}",
                    p.o
                );
            }
        }
    }

    #[test]
    fn sphere_derivatives_match_finite_differences() {
        let s = Surface::Sphere;
        let a = s
            .hit(&Ray::new(
                Vec3::new(3.0, 0.6, 2.0),
                Vec3::new(-3.0, -0.6, -2.0),
            ))
            .unwrap();
        // Step along O_u by re-aiming at the point rotated about y by 2π·h.
        let h = 1e-3f32;
        let ang = -std::f32::consts::TAU * h;
        let q = Vec3::new(
            a.p.x * ang.cos() - a.p.z * ang.sin(),
            a.p.y,
            a.p.x * ang.sin() + a.p.z * ang.cos(),
        );
        let b = s.hit(&Ray::new(q * 3.0, -q)).unwrap();
        let du = b.o.x - a.o.x;
        assert!(
            ((b.p - a.p) / du - a.dpdu).length() < 0.05 * a.dpdu.length(),
            "{} vs {}",
            (b.p - a.p) / du,
            a.dpdu
        );
    }
}
