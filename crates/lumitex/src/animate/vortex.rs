//! Vortex (thesis 6.2, Fig 6.1): "procedural vortex functions … approximate the curling
//! of fur by rotating view vectors around surface normals". This acts on the view
//! direction, not on (s, t): renderers call [`ViewRotation::angle`] at the surface point
//! and rotate the view vector with [`rotate_about`] before intersecting the ST plane.

use std::fmt::Debug;

use glam::{Vec2, Vec3};

use super::keyframe::Keyed;

/// An angle field (radians) over surface coordinates and time.
pub trait ViewRotation: Send + Sync + Debug {
    fn angle(&self, x: f32, y: f32, time: f32) -> f32;
}

/// One vortex: a Gaussian swirl of peak angle `strength` (radians) at `centre`, falling
/// off with `radius`; centre and strength keyframed.
#[derive(Clone, Debug)]
pub struct Vortex {
    pub centre: Keyed<Vec2>,
    pub strength: Keyed<f32>,
    pub radius: f32,
}

/// A sum of vortices: θ(x, y, t') = Σ strength·exp(−|p − centre|² / radius²).
/// |θ| ≤ Σ max|strength|.
#[derive(Clone, Debug, Default)]
pub struct VortexField {
    pub vortices: Vec<Vortex>,
}

impl ViewRotation for VortexField {
    fn angle(&self, x: f32, y: f32, time: f32) -> f32 {
        self.vortices
            .iter()
            .map(|v| {
                let d = Vec2::new(x, y) - v.centre.at(time);
                v.strength.at(time) * (-d.length_squared() / (v.radius * v.radius)).exp()
            })
            .sum()
    }
}

/// Rotates `w` by `angle` about the unit axis `n` (Rodrigues' formula).
#[inline]
pub fn rotate_about(w: Vec3, n: Vec3, angle: f32) -> Vec3 {
    let (s, c) = angle.sin_cos();
    w * c + n.cross(w) * s + n * (n.dot(w) * (1.0 - c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_keeps_length_and_normal_component() {
        let n = Vec3::new(0.0, 0.0, 1.0);
        let w = Vec3::new(0.3, -0.4, -1.0);
        let r = rotate_about(w, n, 0.7);
        assert!((r.length() - w.length()).abs() < 1e-6);
        assert!((r.z - w.z).abs() < 1e-6);
        let q = rotate_about(w, n, std::f32::consts::FRAC_PI_2);
        assert!((q - Vec3::new(0.4, 0.3, -1.0)).length() < 1e-6, "{q}");
    }

    #[test]
    fn vortex_peaks_at_centre_and_decays() {
        let f = VortexField {
            vortices: vec![Vortex {
                centre: Keyed::constant(Vec2::new(0.5, 0.5)),
                strength: Keyed::constant(2.0),
                radius: 0.2,
            }],
        };
        assert!((f.angle(0.5, 0.5, 0.0) - 2.0).abs() < 1e-6);
        assert!(f.angle(0.6, 0.5, 0.0) > f.angle(0.8, 0.5, 0.0));
        assert!(f.angle(3.0, 3.0, 0.0).abs() < 1e-6);
    }
}
