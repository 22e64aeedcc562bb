//! A deep opacity map of a periodic patch (Kim & Neumann 2001, the hair renderer's form of
//! Lokovic & Veach's deep shadow maps): the transmittance towards a distant light sampled
//! on a grid over one period of the patch and its height, so a shadow costs one trilinear
//! look-up instead of a ray through the fur (`lumitex author --shadows map`). Each grid
//! value is an exact shadow ray ([`super::Scene::transmittance`]) from the grid point; a
//! look-up reads the map `bias` towards the light from the shaded point, so the hair it
//! lies on does not shadow itself (the traced path skips that hair outright).

use glam::Vec3;
use rayon::prelude::*;

/// Transmittance towards one distant light over x, y ∈ [0, 1) (periodic) and
/// z ∈ [0, top].
#[derive(Clone, Debug)]
pub struct ShadowMap {
    /// Unit direction towards the light the map was made for.
    pub to_light: Vec3,
    /// (L.x, L.y) / L.z: how far a column leans per unit of height.
    shear: glam::Vec2,
    n: [usize; 3],
    top: f32,
    bias: f32,
    /// Transmittance in 1/65535ths (half the memory of f32s, and a look-up per shaded
    /// layer misses the cache half as often; the step is 1.5e-5).
    t: Vec<u16>,
}

impl ShadowMap {
    /// The map of `scene` (a periodic patch of period 1 in x and y, its strands below
    /// `top`) for the light towards `to_light`, which must be above the patch (`None`
    /// otherwise): `n` samples along x, y and z, read `bias` towards the light.
    ///
    /// The samples lie on columns that run towards the light from an nx×ny grid on
    /// z = 0 (the light's own frame, as deep opacity maps are built), nz heights from 0
    /// to `top` on each: one ray per column lists every surface on it, and each sample's
    /// transmittance is the product of 1 − α over the surfaces beyond it — what a shadow
    /// ray from the sample finds ([`super::Scene::transmittance`]), with one ray where
    /// that takes nz.
    pub fn build(
        scene: &super::Scene,
        to_light: Vec3,
        top: f32,
        n: [usize; 3],
        bias: f32,
    ) -> Option<Self> {
        let l = to_light.normalize();
        if !(l.z > 1e-3 && top > 0.0) {
            return None;
        }
        let [nx, ny, nz] = n.map(|k| k.max(2));
        // Distance along the light from a column's foot to height z: z / l.z.
        let level_t = |k: usize| top * k as f32 / (nz - 1) as f32 / l.z;
        let columns: Vec<Vec<u16>> = (0..nx * ny)
            .into_par_iter()
            .with_min_len(16)
            .map(|c| {
                let foot = Vec3::new(
                    (c % nx) as f32 / nx as f32,
                    (c / nx) as f32 / ny as f32,
                    0.0,
                );
                // Step 1: every surface on the column, where the column leaves it (a
                // shadow ray from inside a hair still meets it) and its opacity where the
                // column enters; the ray is never blocked.
                let hits = std::cell::RefCell::new(Vec::new());
                scene.transmittance_with(
                    foot,
                    l,
                    f32::INFINITY,
                    |_| false,
                    |prim, h| {
                        let m = &scene.materials[prim.material as usize];
                        let a = m.opacity_at(h.p, h.uv, prim.object).clamp(0.0, 1.0);
                        let out = prim.shape.intersect_t(
                            &scene.meshes,
                            foot,
                            l,
                            h.t + 1e-5,
                            f32::INFINITY,
                        );
                        hits.borrow_mut()
                            .push((if out.is_finite() { out } else { h.t }, a));
                        0.0
                    },
                );
                let mut hits = hits.into_inner();
                hits.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
                // Step 2: from the top down, each height's product of what lies beyond
                // it (as a shadow ray from there starts: 1e-4 out).
                let mut column = vec![0u16; nz];
                let (mut tr, mut beyond) = (1.0f32, hits.iter().peekable());
                for k in (0..nz).rev() {
                    while let Some(&&(t, a)) = beyond.peek() {
                        if t <= level_t(k) + 1e-4 {
                            break;
                        }
                        tr *= 1.0 - a;
                        beyond.next();
                    }
                    let shown = if tr < super::OPAQUE { 0.0 } else { tr };
                    column[k] = (shown.clamp(0.0, 1.0) * 65535.0).round() as u16;
                }
                column
            })
            .collect();
        let mut t = vec![0u16; nx * ny * nz];
        for (c, column) in columns.iter().enumerate() {
            for (k, &v) in column.iter().enumerate() {
                t[k * nx * ny + c] = v;
            }
        }
        Some(ShadowMap {
            to_light: l,
            shear: glam::Vec2::new(l.x, l.y) / l.z,
            n: [nx, ny, nz],
            top,
            bias,
            t,
        })
    }

    /// Transmittance towards the light from `p`: trilinear in the map at `p + bias·L`
    /// (between the four columns around it and two heights), x and y wrapped, z clamped
    /// (above the strands: 1).
    pub fn at(&self, p: Vec3) -> f32 {
        let q = p + self.to_light * self.bias;
        if q.z >= self.top {
            return 1.0;
        }
        let [nx, ny, nz] = self.n;
        // The cell's corners: x and y wrapped (a coordinate a hair below a whole period
        // rounds onto it), z clamped.
        let wrap = |c: f32, n: usize| {
            // c − ⌊c⌋ is c.rem_euclid(1.0) to the bit, without the call to fmod.
            let f = (c - super::floor(c)) * n as f32;
            let i = f as usize;
            let (i, w) = if i >= n { (0, 0.0) } else { (i, f - i as f32) };
            (i, if i + 1 == n { 0 } else { i + 1 }, w)
        };
        // The column through q: its foot on z = 0, back along the light.
        let z = q.z.max(0.0);
        let (x0, x1, wx) = wrap(q.x - self.shear.x * z, nx);
        let (y0, y1, wy) = wrap(q.y - self.shear.y * z, ny);
        let fz = (z / self.top) * (nz - 1) as f32;
        let z0 = (fz as usize).min(nz - 2);
        let wz = (fz - z0 as f32).clamp(0.0, 1.0);
        let lerp = |a: f32, b: f32, w: f32| a + (b - a) * w;
        let plane = |z: usize| {
            let (r0, r1) = ((z * ny + y0) * nx, (z * ny + y1) * nx);
            let t = |i: usize| self.t[i] as f32;
            lerp(
                lerp(t(r0 + x0), t(r0 + x1), wx),
                lerp(t(r1 + x0), t(r1 + x1), wx),
                wy,
            )
        };
        lerp(plane(z0), plane(z0 + 1), wz) * (1.0 / 65535.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::{Material, SceneBuilder, Shape};

    #[test]
    fn a_half_opaque_sheet_shadows_what_lies_under_it_by_half() {
        // A sheet of opacity ½ at z = 0.5 over the whole period (and its neighbours).
        let mut b = SceneBuilder::default();
        let mut m = Material::matte(Vec3::ONE);
        m.opacity = crate::trace::Opacity::Constant(0.5);
        let m = b.material(m);
        b.add(
            Shape::Quad {
                origin: Vec3::new(-2.0, -2.0, 0.5),
                edge_a: Vec3::X * 5.0,
                edge_b: Vec3::Y * 5.0,
            },
            m,
            0,
        );
        let scene = b.build().with_grid();
        let l = Vec3::new(0.3, 0.2, 1.0).normalize();
        let map = ShadowMap::build(&scene, l, 1.0, [8, 8, 11], 0.0).expect("a map");
        assert!(ShadowMap::build(&scene, -l, 1.0, [8, 8, 11], 0.0).is_none());
        for p in [
            Vec3::new(0.1, 0.7, 0.2),
            Vec3::new(0.95, 0.05, 0.0),
            Vec3::new(3.3, -1.2, 0.3),
        ] {
            // 0.5 to the map's step.
            assert!((map.at(p) - 0.5).abs() < 1e-5, "{p}: {}", map.at(p));
        }
        assert_eq!(map.at(Vec3::new(0.5, 0.5, 0.7)), 1.0);
        assert_eq!(map.at(Vec3::new(0.5, 0.5, 2.0)), 1.0);
        // Between the grid's z samples around the sheet (0.4 and 0.5): a blend.
        let mid = map.at(Vec3::new(0.5, 0.5, 0.45));
        assert!(mid > 0.5 && mid < 1.0, "{mid}");
    }
}
