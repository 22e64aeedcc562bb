//! The Newell teapot as 32 bicubic Bezier patches, evaluated exactly, in lumitex's world
//! frame (y up): the classic data's (x, y, z) with z up becomes (x, z, −y), so the pot keeps
//! its data size (about 6.4 units wide with the spout, 3.15 tall) and stands on y = 0.

use glam::Vec3;

use super::bezier::BicubicPatch;
use super::teapot_data::{PATCHES, VERTICES};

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_size_standing_on_y_zero() {
        let (lo, hi) = crate::surface::Surface::teapot().bounds();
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
    fn tessellation_counts_and_normals_are_sound() {
        // The banded layout: 32 patches × 10 × 10 quads × 2 triangles, less those
        // collapsed at the lid's and the bottom's centres; every vertex normal unit length.
        let s = crate::surface::Surface::named("teapot-bands").unwrap();
        let n = s.triangle_count();
        assert!(n > 32 * 200 - 8 * 10 * 2 && n <= 32 * 200, "{n}");
        assert!(s
            .vertex_normals()
            .iter()
            .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3));
        // The even layout: the same surface in pieces, the same area within 0.5 %.
        let e = crate::surface::Surface::teapot();
        let area = |s: &crate::surface::Surface| s.area();
        assert!(
            (area(&e) / area(&s) - 1.0).abs() < 5e-3,
            "{} vs {}",
            area(&e),
            area(&s)
        );
        assert!(e
            .vertex_normals()
            .iter()
            .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3));
    }
}
