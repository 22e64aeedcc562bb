//! The built-in parametric surfaces, each with one (O_u, O_v) layout over the whole object
//! (world y up; (dP/dO_u, dP/dO_v, N) right-handed with N outward — tested):
//! - `plane`: the square [−1, 1]² in y = 0 facing +y; O_u along +x, O_v along −z;
//! - `sheet`: that square bent into an arch (y = 0.4·cos(πx/2) + 0.1·sin(πz)) — Fig 4.2;
//! - `sphere`: unit sphere; O_u = longitude (eastwards seen from outside), O_v from the
//!   south pole (0) to the north pole (1);
//! - `torus`: major radius 0.7, minor 0.3 (so 1 across); O_u around the axis, O_v around
//!   the tube;
//! - `hat`: a surface of revolution (crown and brim, 1 in radius) with arc-length O_v from
//!   the crown's centre (0) over the brim to the underside (1) — Fig 5.3;
//! - `teapot`: the Newell teapot's 32 patches; O_u around the pot (4 patches), O_v down its
//!   profile from the knob (0) to the bottom (1) in six bands (knob, lid, rim, upper body,
//!   lower body, bottom); the handle and the spout each take the whole [0, 1]² over their
//!   2×2 patches.

use std::f32::consts::{PI, TAU};

use glam::{Vec2, Vec3};

use super::bezier::BicubicPatch;
use super::teapot::teapot_patches;
use super::Parametric;

fn identity_layout() -> (Vec2, Vec2, Vec2) {
    (Vec2::ZERO, Vec2::X, Vec2::Y)
}

pub struct Plane;

impl Parametric for Plane {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        (
            Vec3::new(2.0 * s - 1.0, 0.0, 1.0 - 2.0 * t),
            Vec3::X * 2.0,
            Vec3::Z * -2.0,
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (1, 1)
    }
}

/// A curved sheet (thesis Fig 4.2's "3×3 light texture" is tiled on one).
pub struct Sheet;

impl Parametric for Sheet {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (x, z) = (2.0 * s - 1.0, 1.0 - 2.0 * t);
        let y = 0.4 * (PI * x / 2.0).cos() + 0.1 * (PI * z).sin();
        let dydx = -0.4 * PI / 2.0 * (PI * x / 2.0).sin();
        let dydz = 0.1 * PI * (PI * z).cos();
        (
            Vec3::new(x, y, z),
            Vec3::new(2.0, 2.0 * dydx, 0.0),
            Vec3::new(0.0, -2.0 * dydz, -2.0),
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (32, 32)
    }
}

pub struct Sphere;

impl Parametric for Sphere {
    fn patch_count(&self) -> usize {
        1
    }
    /// s = O_u, t = O_v; longitude φ = π − 2π·O_u, polar angle θ = π·(1 − O_v).
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let phi = PI - TAU * s;
        let theta = PI * (1.0 - t);
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        let p = Vec3::new(st * cp, ct, st * sp);
        let dphi = Vec3::new(-st * sp, 0.0, st * cp) * -TAU;
        let dtheta = Vec3::new(ct * cp, -st, ct * sp) * -PI;
        (p, dphi, dtheta)
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (96, 48)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, false]
    }
}

pub struct Torus {
    pub major: f32,
    pub minor: f32,
}

impl Default for Torus {
    fn default() -> Self {
        Torus {
            major: 0.7,
            minor: 0.3,
        }
    }
}

impl Parametric for Torus {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (sp, cp) = (TAU * s).sin_cos();
        let (sq, cq) = (TAU * t).sin_cos();
        let ring = self.major + self.minor * cq;
        (
            Vec3::new(ring * cp, self.minor * sq, -ring * sp),
            Vec3::new(-ring * sp, 0.0, -ring * cp) * TAU,
            Vec3::new(-self.minor * sq * cp, self.minor * cq, self.minor * sq * sp) * TAU,
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (96, 48)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, true]
    }
}

/// A surface of revolution about the y axis of a smooth profile (r, y), parameterised by
/// arc length: O_u = angle / 2π, O_v = arc length / total length.
pub struct Revolution {
    /// Densely sampled profile (r, y) and cumulative arc length (normalised to [0, 1]).
    points: Vec<Vec2>,
    arc: Vec<f32>,
    length: f32,
}

impl Revolution {
    /// Samples the uniform Catmull-Rom spline through `control` (r, y) densely.
    pub fn new(control: &[Vec2]) -> Revolution {
        let n = control.len();
        let get = |i: isize| -> Vec2 {
            if i < 0 {
                // Mirror the first point about the axis so the crown starts flat.
                let p = control[1];
                Vec2::new(-p.x, p.y)
            } else if i as usize >= n {
                control[n - 1] * 2.0 - control[n - 2]
            } else {
                control[i as usize]
            }
        };
        let per = 128;
        let mut points = Vec::with_capacity((n - 1) * per + 1);
        for seg in 0..n - 1 {
            let i = seg as isize;
            let (p0, p1, p2, p3) = (get(i - 1), get(i), get(i + 1), get(i + 2));
            for k in 0..per {
                let t = k as f32 / per as f32;
                let (t2, t3) = (t * t, t * t * t);
                points.push(
                    0.5 * ((2.0 * p1)
                        + (p2 - p0) * t
                        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
                        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3),
                );
            }
        }
        points.push(control[n - 1]);
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            let last = *arc.last().unwrap_or(&0.0);
            arc.push(last + (w[1] - w[0]).length());
        }
        let length = *arc.last().unwrap_or(&1.0);
        for a in arc.iter_mut() {
            *a /= length;
        }
        Revolution {
            points,
            arc,
            length,
        }
    }

    /// The fur hat of Fig 5.3: a rounded crown 0.6 tall on a brim 1 in radius.
    pub fn hat() -> Revolution {
        let c = [
            (0.0, 0.62),
            (0.3, 0.615),
            (0.47, 0.58),
            (0.53, 0.48),
            (0.55, 0.3),
            (0.57, 0.14),
            (0.66, 0.085),
            (0.85, 0.08),
            (0.98, 0.085),
            (1.0, 0.05),
            (0.93, 0.025),
            (0.75, 0.03),
            (0.6, 0.0),
        ];
        Revolution::new(&c.map(|(r, y)| Vec2::new(r, y)))
    }

    /// Profile point and d(r, y)/dO_v at arc-length fraction `v`.
    fn profile(&self, v: f32) -> (Vec2, Vec2) {
        let v = v.clamp(0.0, 1.0);
        let i = self
            .arc
            .partition_point(|&a| a <= v)
            .clamp(1, self.arc.len() - 1);
        let (a0, a1) = (self.arc[i - 1], self.arc[i]);
        let f = if a1 > a0 { (v - a0) / (a1 - a0) } else { 0.0 };
        let (p0, p1) = (self.points[i - 1], self.points[i]);
        let tangent = (p1 - p0).normalize_or(Vec2::X) * self.length;
        (p0.lerp(p1, f), tangent)
    }
}

impl Parametric for Revolution {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (q, dq) = self.profile(t);
        let (sp, cp) = (TAU * s).sin_cos();
        (
            Vec3::new(q.x * cp, q.y, q.x * sp),
            Vec3::new(-q.x * sp, 0.0, q.x * cp) * TAU,
            Vec3::new(dq.x * cp, dq.y, dq.x * sp),
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (96, 96)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, false]
    }
}

/// The Newell teapot's patches with lumitex's layout (see the module comment).
pub struct Teapot {
    patches: Vec<BicubicPatch>,
    flip: bool,
}

impl Default for Teapot {
    fn default() -> Self {
        Teapot::new()
    }
}

impl Teapot {
    pub fn new() -> Teapot {
        let patches = teapot_patches();
        let mut t = Teapot {
            patches,
            flip: false,
        };
        // Orient (dP/dO_u, dP/dO_v, N) so N points out of the body.
        let sp = super::param_point(&t, 5, 0.5, 0.5);
        t.flip = sp.n.dot(Vec3::new(sp.p.x, 0.0, sp.p.z)) < 0.0;
        t
    }

    /// (columns around, rows down, band offset, bands) of patch `k`.
    fn bands(k: usize) -> (f32, f32, f32, f32) {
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
}

impl Parametric for Teapot {
    fn patch_count(&self) -> usize {
        self.patches.len()
    }
    fn eval(&self, k: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        self.patches[k].eval(s, t)
    }
    /// O_u = (column + t) / columns, O_v = (band + (row + s) / rows) / bands (flipped to
    /// 1 − O_v when the data's orientation needs it; the bottom's patches reversed).
    fn layout(&self, k: usize) -> (Vec2, Vec2, Vec2) {
        let (cols, rows, band, bands) = Teapot::bands(k);
        let (mut o0, mut a_s, a_t) = if (28..32).contains(&k) {
            // The bottom's patches run from the centre out (s) and clockwise (t): both
            // reversed, so O_v meets the lower body at the rim and O_u matches its angle.
            let col = (3 - (k - 28)) as f32;
            (
                Vec2::new((col + 1.0) / cols, 1.0),
                Vec2::new(0.0, -1.0 / (rows * bands)),
                Vec2::new(-1.0 / cols, 0.0),
            )
        } else {
            let (col, row) = match k {
                12..=19 => (((k - 12) % 2) as f32, (((k - 12) / 2) % 2) as f32),
                _ => ((k % 4) as f32, 0.0),
            };
            (
                Vec2::new(col / cols, (band + row / rows) / bands),
                Vec2::new(0.0, 1.0 / (rows * bands)),
                Vec2::new(1.0 / cols, 0.0),
            )
        };
        if self.flip {
            o0.y = 1.0 - o0.y;
            a_s = -a_s;
        }
        (o0, a_s, a_t)
    }
    fn resolution(&self) -> (u32, u32) {
        (10, 10)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, false]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::param_point;

    #[test]
    fn teapot_coordinates_are_continuous_across_patch_seams() {
        // Around the pot (rim, bodies, lid, bottom) and down its profile, the points where
        // two patches meet get the same (O_u, O_v) from both (mod 1 around).
        let t = Teapot::new();
        let close = |a: Vec2, b: Vec2| {
            let du = (a.x - b.x).abs();
            du.min(1.0 - du) < 1e-4 && (a.y - b.y).abs() < 1e-4
        };
        for ring in [0usize, 4, 8, 20, 24, 28] {
            for i in 0..4 {
                let (a, b) = (ring + i, ring + (i + 1) % 4);
                // Patch a's end in t meets patch b's start.
                let (pa, pb) = (param_point(&t, a, 0.6, 1.0), param_point(&t, b, 0.6, 0.0));
                assert!((pa.p - pb.p).length() < 1e-4, "patches {a}/{b} apart");
                assert!(close(pa.o, pb.o), "{a}/{b}: {:?} vs {:?}", pa.o, pb.o);
            }
        }
        // Down the profile: lid → lid → (rim) → upper body → lower body → bottom.
        for (a, b, sb) in [(20usize, 24usize, 0.0f32), (4, 8, 0.0), (8, 28, 1.0)] {
            for tt in [0.2f32, 0.7] {
                let pa = param_point(&t, a, 1.0, tt);
                // The bottom's t runs backwards: its rim point at the same place is 1 − t.
                let tb = if b == 28 { 1.0 - tt } else { tt };
                let pb = param_point(&t, if b == 28 { 31 } else { b }, sb, tb);
                assert!(
                    (pa.p - pb.p).length() < 1e-3,
                    "{a}/{b} at {tt}: {} vs {}",
                    pa.p,
                    pb.p
                );
                assert!(close(pa.o, pb.o), "{a}/{b}: {:?} vs {:?}", pa.o, pb.o);
            }
        }
    }
}
