//! The Newell teapot as 32 bicubic Bezier patches, evaluated exactly, in lumitex's world
//! frame (y up): the classic data's (x, y, z) with z up becomes (x, z, −y), so the pot keeps
//! its data size (about 6.4 units wide with the spout, 3.15 tall) and stands on y = 0.

use glam::{Vec2, Vec3};

use super::bezier::BicubicPatch;
use super::teapot_data::{PATCHES, VERTICES};
use crate::trace::Mesh;

/// Patches 20..28 are the lid; `three` widens them by 7.7 % in x and y so the lid closes
/// the gap to the rim. lumitex does the same.
const LID: std::ops::Range<usize> = 20..28;
const LID_FIT: f32 = 1.077;

/// The 32 patches, in world coordinates (y up). Within a patch, s runs down the profile
/// (from the top of the rim towards the bottom) and t around the pot.
pub fn teapot_patches() -> Vec<BicubicPatch> {
    PATCHES
        .iter()
        .enumerate()
        .map(|(k, idx)| {
            let mut cp = [[Vec3::ZERO; 4]; 4];
            for r in 0..4 {
                for c in 0..4 {
                    let [x, y, z] = VERTICES[idx[r * 4 + c] as usize];
                    let f = if LID.contains(&k) { LID_FIT } else { 1.0 };
                    cp[r][c] = Vec3::new(x * f, z, -y * f);
                }
            }
            BicubicPatch { cp }
        })
        .collect()
}

/// A tessellated teapot: the triangle mesh for the BVH, and for every vertex the patch
/// and its (s, t), so a hit can be refined to the exact patch point (light textures).
pub struct Tessellation {
    pub mesh: Mesh,
    /// Patch of each triangle.
    pub patch_of: Vec<u32>,
}

/// Tessellates every patch into an n×n grid of quads (two triangles each; triangles that
/// collapse at the lid's and bottom's centre points are dropped). UVs are each patch's (s, t).
pub fn tessellate(patches: &[BicubicPatch], n: u32) -> Tessellation {
    let n = n.max(1);
    let mut mesh = Mesh::default();
    let mut patch_of = Vec::new();
    for (k, p) in patches.iter().enumerate() {
        let base = mesh.positions.len() as u32;
        for i in 0..=n {
            for j in 0..=n {
                let (s, t) = (i as f32 / n as f32, j as f32 / n as f32);
                mesh.positions.push(p.eval(s, t).0);
                mesh.normals.push(p.normal(s, t));
                mesh.uvs.push(Vec2::new(s, t));
            }
        }
        let at = |i: u32, j: u32| base + i * (n + 1) + j;
        for i in 0..n {
            for j in 0..n {
                for tri in [
                    [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                ] {
                    let [a, b, c] = tri.map(|v| mesh.positions[v as usize]);
                    if (b - a).cross(c - a).length_squared() > 1e-14 {
                        mesh.triangles.push(tri);
                        patch_of.push(k as u32);
                    }
                }
            }
        }
    }
    Tessellation { mesh, patch_of }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_size_standing_on_y_zero() {
        let t = tessellate(&teapot_patches(), 8);
        let (lo, hi) = t.mesh.positions.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(l, h), p| (l.min(*p), h.max(*p)),
        );
        assert!(lo.y.abs() < 1e-4, "bottom at y = {}", lo.y);
        assert!((hi.y - 3.15).abs() < 0.01, "top at y = {}", hi.y);
        // Handle at x ≈ −3, spout tip at x ≈ 3.4; body radius 2 in z.
        assert!(
            (-3.1..-2.9).contains(&lo.x) && (3.3..3.5).contains(&hi.x),
            "{lo} {hi}"
        );
        assert!(
            (hi.z - 2.0).abs() < 0.05 && (lo.z + 2.0).abs() < 0.05,
            "{lo} {hi}"
        );
    }

    #[test]
    fn neighbouring_patches_share_their_edges() {
        let p = teapot_patches();
        // Rim patches 0 → 1 → 2 → 3 → 0 around the pot, and rim → body (0 → 4) down it.
        for (a, b) in [(0usize, 1usize), (1, 2), (2, 3), (3, 0)] {
            for k in 0..=10 {
                let s = k as f32 / 10.0;
                assert!(
                    (p[a].eval(s, 1.0).0 - p[b].eval(s, 0.0).0).length() < 1e-5,
                    "patches {a}/{b} at s {s}"
                );
            }
        }
        for k in 0..=10 {
            let t = k as f32 / 10.0;
            assert!((p[0].eval(1.0, t).0 - p[4].eval(0.0, t).0).length() < 1e-5);
        }
        // Body patches are consistently oriented: ds × dt points the same way (relative to
        // the axis) on all eight of them.
        let signs: Vec<bool> = (4..12)
            .flat_map(|k| [(0.3, 0.2), (0.6, 0.7)].map(|(s, t)| (k, s, t)))
            .map(|(k, s, t)| {
                let (q, _, _) = p[k].eval(s, t);
                p[k].normal(s, t).dot(Vec3::new(q.x, 0.0, q.z)) > 0.0
            })
            .collect();
        assert!(signs.iter().all(|&x| x == signs[0]), "{signs:?}");
    }

    #[test]
    fn tessellation_counts_and_derivatives_are_finite() {
        let t = tessellate(&teapot_patches(), 6);
        assert!(
            t.mesh.triangles.len() > 32 * 2 * 36 - 8 * 6 * 2
                && t.mesh.triangles.len() <= 32 * 2 * 36
        );
        assert_eq!(t.patch_of.len(), t.mesh.triangles.len());
        assert!(t
            .mesh
            .normals
            .iter()
            .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3));
    }
}
