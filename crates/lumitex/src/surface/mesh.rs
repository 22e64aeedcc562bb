//! Triangle meshes with UVs as light-textured surfaces (thesis 4.1): for a polygon "a
//! vertex [x, y, z] is mapped to texture coordinates [u, v] by [x, y, z] = [u, v, 1]·[A; B; C]",
//! so dP/du = A and dP/dv = B are constant per triangle. lumitex averages them into the
//! vertices (weighted by the triangle's corner angle, as MikkTSpace weights its tangents;
//! not normalised, because the stretch is part of the method) and interpolates them, with
//! the vertex normals, barycentrically at each hit — the light texture's frame then turns
//! smoothly over the mesh instead of jumping at every edge.

use glam::{Vec2, Vec3};

use super::SurfacePoint;
use crate::error::{Error, Result};
use crate::trace::Mesh;

/// A mesh with per-vertex normals and UV derivatives.
#[derive(Clone, Debug)]
pub struct UvMesh {
    pub mesh: Mesh,
    pub normals: Vec<Vec3>,
    pub dpdu: Vec<Vec3>,
    pub dpdv: Vec<Vec3>,
}

impl UvMesh {
    /// Checks the mesh (UVs present and finite, indices in range) and smooths its frames.
    pub fn new(mesh: Mesh) -> Result<UvMesh> {
        let nv = mesh.positions.len();
        if mesh.triangles.is_empty() {
            return Err(Error::param("triangles", "the mesh has no triangles"));
        }
        if mesh.uvs.len() != nv {
            return Err(Error::param(
                "uv",
                format!(
                    "a light-textured mesh needs a UV per vertex ({} UVs for {nv} vertices)",
                    mesh.uvs.len()
                ),
            ));
        }
        if let Some(i) = mesh
            .positions
            .iter()
            .position(|p| !p.is_finite())
            .or_else(|| mesh.uvs.iter().position(|u| !u.is_finite()))
        {
            return Err(Error::param(
                "vertex",
                format!("vertex {i} has a non-finite position or UV"),
            ));
        }
        if let Some(t) = mesh
            .triangles
            .iter()
            .position(|t| t.iter().any(|&i| i as usize >= nv))
        {
            return Err(Error::param(
                "triangle",
                format!("triangle {t} indexes a vertex beyond the {nv} vertices"),
            ));
        }
        let mut n = vec![Vec3::ZERO; nv];
        let mut du = vec![Vec3::ZERO; nv];
        let mut dv = vec![Vec3::ZERO; nv];
        for tri in &mesh.triangles {
            let p = tri.map(|i| mesh.positions[i as usize]);
            let uv = tri.map(|i| mesh.uvs[i as usize]);
            let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
            let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
            let fnormal = e1.cross(e2);
            let det = d1.x * d2.y - d1.y * d2.x;
            // The affine map's A and B (4.1).
            let (a, b) = if det.abs() > 1e-12 {
                ((e1 * d2.y - e2 * d1.y) / det, (e2 * d1.x - e1 * d2.x) / det)
            } else {
                (Vec3::ZERO, Vec3::ZERO)
            };
            for c in 0..3 {
                let (x, y) = (p[(c + 1) % 3] - p[c], p[(c + 2) % 3] - p[c]);
                let angle = x.angle_between(y);
                if !angle.is_finite() {
                    continue;
                }
                let i = tri[c] as usize;
                n[i] += fnormal.normalize_or_zero() * angle;
                du[i] += a * angle;
                dv[i] += b * angle;
            }
        }
        let mut normals = Vec::with_capacity(nv);
        for (i, ni) in n.iter().enumerate() {
            let given = mesh.normals.get(i).copied().filter(|g| g.is_finite());
            let nn = given.unwrap_or(*ni).normalize_or(Vec3::Y);
            normals.push(nn);
        }
        // Angle-weighted sums → averages (the weights of a vertex sum to its total angle).
        let mut total = vec![0f32; nv];
        for tri in &mesh.triangles {
            let p = tri.map(|i| mesh.positions[i as usize]);
            for c in 0..3 {
                let a = (p[(c + 1) % 3] - p[c]).angle_between(p[(c + 2) % 3] - p[c]);
                if a.is_finite() {
                    total[tri[c] as usize] += a;
                }
            }
        }
        for i in 0..nv {
            if total[i] > 0.0 {
                du[i] /= total[i];
                dv[i] /= total[i];
            }
            if du[i].length_squared() < 1e-20 || dv[i].length_squared() < 1e-20 {
                // No UV area around this vertex: any frame in the tangent plane.
                let (x, y) = normals[i].any_orthonormal_pair();
                du[i] = x;
                dv[i] = y;
            }
        }
        Ok(UvMesh {
            mesh,
            normals,
            dpdu: du,
            dpdv: dv,
        })
    }

    /// The smoothed surface data at barycentric `b` of triangle `tri`.
    pub fn interpolate(&self, tri: usize, b: Vec3) -> SurfacePoint {
        let t = self.mesh.triangles[tri];
        let mix3 =
            |v: &[Vec3]| v[t[0] as usize] * b.x + v[t[1] as usize] * b.y + v[t[2] as usize] * b.z;
        let mix2 =
            |v: &[Vec2]| v[t[0] as usize] * b.x + v[t[1] as usize] * b.y + v[t[2] as usize] * b.z;
        let o = mix2(&self.mesh.uvs);
        SurfacePoint {
            p: mix3(&self.mesh.positions),
            n: mix3(&self.normals).normalize_or(Vec3::Y),
            dpdu: mix3(&self.dpdu),
            dpdv: mix3(&self.dpdv),
            o,
            f: o,
            f_axes: glam::Mat2::IDENTITY,
        }
    }

    /// The surface point at `p` on triangle `tri`.
    pub fn point(&self, tri: usize, p: Vec3) -> SurfacePoint {
        let b = super::barycentric(&self.mesh.positions, self.mesh.triangles[tri], p);
        let mut sp = self.interpolate(tri, b);
        sp.p = p;
        sp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit square in z = 0 as two triangles, UV = (x, y) scaled by `k`.
    fn square(k: f32) -> Mesh {
        Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
            uvs: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(k, 0.0),
                Vec2::new(k, k),
                Vec2::new(0.0, k),
            ],
            normals: vec![],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    #[test]
    fn affine_map_recovers_the_uv_derivatives() {
        // UV = 2·(x, y): dP/du = x̂/2, dP/dv = ŷ/2 everywhere.
        let m = UvMesh::new(square(2.0)).unwrap();
        for i in 0..4 {
            assert!((m.dpdu[i] - Vec3::X * 0.5).length() < 1e-6, "{}", m.dpdu[i]);
            assert!((m.dpdv[i] - Vec3::Y * 0.5).length() < 1e-6);
            assert!((m.normals[i] - Vec3::Z).length() < 1e-6);
        }
        let sp = m.point(0, Vec3::new(0.75, 0.25, 0.0));
        assert!((sp.o - Vec2::new(1.5, 0.5)).length() < 1e-5, "{:?}", sp.o);
    }

    #[test]
    fn bad_meshes_are_errors() {
        let mut m = square(1.0);
        m.uvs.clear();
        assert!(UvMesh::new(m).is_err());
        let mut m = square(1.0);
        m.triangles.push([0, 1, 9]);
        assert!(UvMesh::new(m).is_err());
        let mut m = square(1.0);
        m.positions[1].x = f32::NAN;
        assert!(UvMesh::new(m).is_err());
    }
}
