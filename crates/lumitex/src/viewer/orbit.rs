//! The viewer's camera: an orbit about a target point (yaw about the up vector, pitch
//! above the plane perpendicular to it, distance), panned in the view plane.

use glam::Vec3;

use crate::lightfield::Camera;

/// A camera orbiting `target`. Yaw 0 looks from +z (with +y up, the same angle as a
/// scene's `orbit` camera); pitch is the elevation above the plane perpendicular to `up`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub target: Vec3,
    pub distance: f32,
    /// Radians about `up`.
    pub yaw: f32,
    /// Radians, kept within ±[`MAX_PITCH`].
    pub pitch: f32,
    pub up: Vec3,
    pub fov_deg: f32,
}

/// The pitch never reaches the pole, where yaw would be undefined.
pub const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

/// The closest and farthest the eye goes from the target (scene units).
const MIN_DISTANCE: f32 = 1e-3;
const MAX_DISTANCE: f32 = 1e6;

impl Orbit {
    /// The orbit through `camera`'s eye about its look-at point.
    ///
    /// ```
    /// use lumitex::lightfield::Camera;
    /// use lumitex::viewer::Orbit;
    /// use glam::Vec3;
    /// let cam = Camera { eye: Vec3::new(0.0, 1.0, 5.0), look_at: Vec3::new(0.0, 1.0, 0.0),
    ///     up: Vec3::Y, fov_deg: 40.0, width: 64, height: 48 };
    /// let o = Orbit::from_camera(&cam);
    /// assert!((o.distance - 5.0).abs() < 1e-6 && o.yaw.abs() < 1e-6 && o.pitch.abs() < 1e-6);
    /// ```
    pub fn from_camera(camera: &Camera) -> Orbit {
        let up = camera.up.normalize_or(Vec3::Y);
        let (e1, e2) = Self::basis(up);
        let offset = camera.eye - camera.look_at;
        let distance = offset.length().max(1e-6);
        let d = offset / distance;
        Orbit {
            target: camera.look_at,
            distance,
            yaw: d.dot(e1).atan2(d.dot(e2)),
            pitch: d
                .dot(up)
                .clamp(-1.0, 1.0)
                .asin()
                .clamp(-MAX_PITCH, MAX_PITCH),
            up,
            fov_deg: camera.fov_deg,
        }
    }

    /// Two unit vectors perpendicular to `up` and to each other: +x and +z for +y up.
    fn basis(up: Vec3) -> (Vec3, Vec3) {
        let e2 = (Vec3::Z - up * Vec3::Z.dot(up))
            .try_normalize()
            .unwrap_or_else(|| (Vec3::X - up * Vec3::X.dot(up)).normalize());
        (up.cross(e2), e2)
    }

    /// The eye's position.
    pub fn eye(&self) -> Vec3 {
        let (e1, e2) = Self::basis(self.up);
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + (e1 * (sy * cp) + e2 * (cy * cp) + self.up * sp) * self.distance
    }

    /// The camera of this orbit at `width` × `height`.
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        Camera {
            eye: self.eye(),
            look_at: self.target,
            up: self.up,
            fov_deg: self.fov_deg,
            width,
            height,
        }
    }

    /// Turns the eye by `yaw` and `pitch` degrees (pitch clamped short of the poles).
    pub fn rotate(&mut self, yaw_deg: f32, pitch_deg: f32) {
        self.yaw = (self.yaw + yaw_deg.to_radians()).rem_euclid(std::f32::consts::TAU);
        self.pitch = (self.pitch + pitch_deg.to_radians()).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Moves the eye towards the target by `factor` (< 1 closer, > 1 farther), between
    /// 10⁻³ and 10⁶ from it.
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(MIN_DISTANCE, MAX_DISTANCE);
        }
    }

    /// Moves target and eye together in the view plane by `right` and `up` heights of
    /// the view at the target's distance (1 moves the scene by the frame's height); a pan
    /// that would take the target beyond 10⁶ is not taken.
    pub fn pan(&mut self, right: f32, up: f32) {
        let eye = self.eye();
        let fwd = (self.target - eye).normalize_or(-Vec3::Z);
        let r = fwd.cross(self.up).normalize_or(Vec3::X);
        let u = r.cross(fwd);
        let height = 2.0 * self.distance * (self.fov_deg.to_radians() * 0.5).tan();
        let target = self.target + (r * right + u * up) * height;
        // The view stays where numbers are exact enough to render.
        if target.is_finite() && target.abs().max_element() <= MAX_DISTANCE {
            self.target = target;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(eye: Vec3, look_at: Vec3, up: Vec3) -> Camera {
        Camera {
            eye,
            look_at,
            up,
            fov_deg: 36.0,
            width: 32,
            height: 24,
        }
    }

    #[test]
    fn a_camera_round_trips_through_its_orbit() {
        for (eye, at, up) in [
            (Vec3::new(5.0, 4.5, 8.5), Vec3::new(0.2, 1.3, 0.0), Vec3::Y),
            (Vec3::new(-3.0, -1.0, 0.5), Vec3::ZERO, Vec3::Y),
            (Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.5, 0.0), Vec3::Z),
        ] {
            let o = Orbit::from_camera(&cam(eye, at, up));
            let c = o.camera(32, 24);
            assert!((c.eye - eye).length() < 1e-4, "{eye} → {}", c.eye);
            assert_eq!(c.look_at, at);
            assert_eq!((c.width, c.height, c.fov_deg), (32, 24, 36.0));
        }
    }

    #[test]
    fn yaw_matches_the_scene_orbit_convention() {
        // A scene's orbit camera at angle a sits at centre + r·(sin a, h, cos a).
        let mut o = Orbit::from_camera(&cam(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y));
        o.rotate(90.0, 0.0);
        assert!(
            (o.eye() - Vec3::new(4.0, 0.0, 0.0)).length() < 1e-5,
            "{}",
            o.eye()
        );
    }

    #[test]
    fn rotating_keeps_the_distance_and_pitch_stops_short_of_the_pole() {
        let mut o = Orbit::from_camera(&cam(Vec3::new(1.0, 2.0, 3.0), Vec3::ZERO, Vec3::Y));
        let d = o.eye().length();
        o.rotate(33.0, 200.0);
        assert!((o.eye().length() - d).abs() < 1e-4);
        assert_eq!(o.pitch, MAX_PITCH);
        o.rotate(0.0, -400.0);
        assert_eq!(o.pitch, -MAX_PITCH);
    }

    #[test]
    fn zoom_scales_the_distance_and_refuses_nonsense() {
        let mut o = Orbit::from_camera(&cam(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y));
        o.zoom(0.5);
        assert!((o.distance - 2.0).abs() < 1e-6);
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            o.zoom(bad);
            assert!((o.distance - 2.0).abs() < 1e-6);
        }
        o.zoom(1e-9);
        assert_eq!(o.distance, MIN_DISTANCE);
        o.zoom(1e38);
        o.zoom(1e38);
        assert_eq!(o.distance, MAX_DISTANCE);
        assert!(o.eye().is_finite());
    }

    #[test]
    fn pan_moves_the_target_in_the_view_plane_by_view_heights() {
        let mut o = Orbit::from_camera(&cam(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y));
        let h = 2.0 * 4.0 * (18f32).to_radians().tan();
        o.pan(0.5, 0.25);
        assert!((o.target - Vec3::new(0.5 * h, 0.25 * h, 0.0)).length() < 1e-5);
        // The eye moved with it: same offset.
        assert!((o.eye() - o.target - Vec3::new(0.0, 0.0, 4.0)).length() < 1e-5);
        // A pan off to infinity is not taken.
        let before = o.target;
        o.pan(1e38, 0.0);
        assert_eq!(o.target, before);
    }
}
