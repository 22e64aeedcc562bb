//! New views of a light field (thesis 2.2.1, Fig 2.6): each ray through the virtual
//! camera's centre of projection and a pixel is intersected with UV at (u, v) and ST at
//! (s, t), and Image(x, y) = L(u, v, s, t).

use glam::{Vec3, Vec4};

use super::sample::Filter;
use super::slab::{LightField, PlaneFrame, Ray};
use crate::error::{Error, Result};
use crate::frame::Frame;

/// Largest image side accepted by cameras (pixels).
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// A pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_deg: f32,
    pub width: u32,
    pub height: u32,
}

/// A camera with its frame precomputed.
#[derive(Clone, Copy, Debug)]
pub struct CameraRays {
    eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    width: u32,
    height: u32,
    /// ⌈2^[`DIV_SHIFT`] / width⌉: a pixel index divided by the width as a multiply and a
    /// shift ([`pixel_xy`]).
    per_row: u64,
}

impl Camera {
    /// Checks the parameters and precomputes the camera frame.
    pub fn rays(&self) -> Result<CameraRays> {
        for (name, v) in [
            ("eye", self.eye),
            ("look-at", self.look_at),
            ("up", self.up),
        ] {
            if !v.is_finite() {
                return Err(Error::param(name, format!("{v} is not finite")));
            }
        }
        if !(self.fov_deg > 0.0 && self.fov_deg < 180.0) {
            return Err(Error::param(
                "fov",
                format!("{} degrees is outside (0, 180)", self.fov_deg),
            ));
        }
        for (name, n) in [("width", self.width), ("height", self.height)] {
            if n == 0 || n > MAX_IMAGE_SIDE {
                return Err(Error::param(
                    format!("size.{name}"),
                    format!("{n} is outside 1..={MAX_IMAGE_SIDE}"),
                ));
            }
        }
        let forward = (self.look_at - self.eye).normalize_or_zero();
        if forward == Vec3::ZERO {
            return Err(Error::param("look-at", "equals the eye: no view direction"));
        }
        let right = forward.cross(self.up).normalize_or_zero();
        if right == Vec3::ZERO {
            return Err(Error::param("up", "is parallel to the view direction"));
        }
        let up = right.cross(forward);
        let half = (self.fov_deg.to_radians() * 0.5).tan();
        let aspect = self.width as f32 / self.height as f32;
        Ok(CameraRays {
            eye: self.eye,
            forward,
            right: right * half * aspect,
            up: up * half,
            width: self.width,
            height: self.height,
            per_row: per_row(self.width),
        })
    }
}

/// The shift of [`pixel_xy`]'s fixed-point reciprocal of the width.
const DIV_SHIFT: u32 = 39;

/// Indices below this are divided by the multiply and shift, exactly (above, by a
/// division).
const DIV_EXACT: u32 = 1 << 25;

/// ⌈2^[`DIV_SHIFT`] / width⌉ (width ≥ 1).
fn per_row(width: u32) -> u64 {
    (1u64 << DIV_SHIFT).div_ceil(u64::from(width.max(1)))
}

/// Pixel `i` of a frame `width` wide in row-major order as (x, y), `per_row` being
/// [`per_row`]`(width)`: the row is ⌊i·per_row / 2^39⌋, a multiply and a shift instead
/// of a 32-bit division (which made pass 2, a ray per traced pixel, 6–14 % slower).
/// Exact for every i < 2^25 (frames have at most that many pixels): with per_row =
/// (2^39 + e) / width, 0 ≤ e < width ≤ 2^14, the product overshoots i / width by
/// i·e / (width·2^39) < 1 / width, less than the distance from i / width to the next
/// integer; larger indices divide.
#[inline]
fn pixel_xy(i: usize, width: u32, per_row: u64) -> (u32, u32) {
    let w = width.max(1);
    match u32::try_from(i) {
        Ok(i) if i < DIV_EXACT => {
            let y = ((u64::from(i) * per_row) >> DIV_SHIFT) as u32;
            (i - y * w, y)
        }
        _ => {
            let i = i as u32;
            (i % w, i / w)
        }
    }
}

impl CameraRays {
    /// The ray through the centre of pixel (x, y); y = 0 is the top row.
    #[inline]
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        Ray::new(self.eye, self.column(x) + self.row(y))
    }
    /// The ray through pixel `i` in row-major order (x = i mod width): [`CameraRays::ray`]
    /// with no division for the row ([`pixel_xy`]'s multiply and shift).
    #[inline]
    pub fn ray_of(&self, i: usize) -> Ray {
        let (x, y) = self.pixel_of(i);
        self.ray(x, y)
    }
    /// Pixel `i`'s column and row in row-major order (x = i mod width), without a
    /// division ([`pixel_xy`]).
    #[inline]
    pub fn pixel_of(&self, i: usize) -> (u32, u32) {
        pixel_xy(i, self.width, self.per_row)
    }
    /// Column `x`'s part of its pixels' ray directions: forward and across.
    #[inline]
    fn column(&self, x: u32) -> Vec3 {
        let px = 2.0 * (x as f32 + 0.5) / self.width as f32 - 1.0;
        self.forward + self.right * px
    }
    /// Row `y`'s part of its pixels' ray directions: up.
    #[inline]
    fn row(&self, y: u32) -> Vec3 {
        let py = 1.0 - 2.0 * (y as f32 + 0.5) / self.height as f32;
        self.up * py
    }
    /// [`CameraRays::ray`] of every pixel in columns `xs` of rows `ys`, row by row, each
    /// mapped by `f`, appended to `out`: bit for bit the same rays, with the divisions
    /// and the column's part of the direction made once per column and row, not per pixel.
    pub fn rays_in(
        &self,
        xs: std::ops::RangeInclusive<u32>,
        ys: std::ops::RangeInclusive<u32>,
        f: impl Fn(Ray) -> Ray,
        out: &mut Vec<Ray>,
    ) {
        let columns: Vec<Vec3> = xs.map(|x| self.column(x)).collect();
        for y in ys {
            let up = self.row(y);
            out.extend(columns.iter().map(|&c| f(Ray::new(self.eye, c + up))));
        }
    }
    /// The ray through continuous pixel position (px, py): pixel (x, y) covers
    /// [x, x + 1) × [y, y + 1), so (x + 0.5, y + 0.5) is [`CameraRays::ray`]'s.
    #[inline]
    pub fn ray_at(&self, px: f32, py: f32) -> Ray {
        let x = 2.0 * px / self.width as f32 - 1.0;
        let y = 1.0 - 2.0 * py / self.height as f32;
        Ray::new(self.eye, self.forward + self.right * x + self.up * y)
    }
    /// How a camera ray's direction changes from one pixel to the next: along +x (one
    /// column right) and +y (one row down) — the ray differentials of pbrt's camera.
    #[inline]
    pub fn differentials(&self) -> (Vec3, Vec3) {
        (
            self.right * (2.0 / self.width as f32),
            self.up * (-2.0 / self.height as f32),
        )
    }
    /// Where point `p` appears: continuous pixel coordinates (pixel (x, y)'s centre is at
    /// (x, y)), or `None` if it is not in front of the eye.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        self.project_deep(p).map(|(x, y, _)| (x, y))
    }
    /// [`CameraRays::project`] and the point's depth along the view direction, which is
    /// also the t at which the camera rays reach it (every ray's direction is the unit
    /// view direction plus a perpendicular offset: t = depth on all of them).
    pub fn project_deep(&self, p: Vec3) -> Option<(f32, f32, f32)> {
        let d = p - self.eye;
        let z = d.dot(self.forward);
        if z <= 1e-6 {
            return None;
        }
        let px = d.dot(self.right) / (self.right.length_squared() * z);
        let py = d.dot(self.up) / (self.up.length_squared() * z);
        Some((
            (px + 1.0) * self.width as f32 / 2.0 - 0.5,
            (1.0 - py) * self.height as f32 / 2.0 - 0.5,
            z,
        ))
    }
    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
}

/// The four light field coordinates of a ray in one slab.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uvst {
    pub slab: usize,
    pub u: f32,
    pub v: f32,
    pub s: f32,
    pub t: f32,
}

/// A light field prepared for ray queries: the plane frames of every slab.
pub struct Viewer<'a> {
    field: &'a LightField,
    frames: Vec<(PlaneFrame, PlaneFrame)>,
}

impl<'a> Viewer<'a> {
    /// Prepares the planes of every slab and the slabs' linear sample copies (worth their
    /// 2× memory and build time over many frames: animations, benchmarks).
    pub fn new(field: &'a LightField) -> Self {
        for slab in &field.slabs {
            slab.prepare();
        }
        Self::exact(field)
    }

    /// Prepares the planes only: samples are decoded per tap (the exact path). For a single
    /// frame this is the faster choice — a 500² view of a 64 MiB field took 0.17 s and
    /// 77 MB this way against 0.53 s and 208 MB building the linear copy first.
    pub fn exact(field: &'a LightField) -> Self {
        let frames = field
            .slabs
            .iter()
            .map(|s| {
                (
                    PlaneFrame::new(&s.geometry.uv),
                    PlaneFrame::new(&s.geometry.st),
                )
            })
            .collect();
        Viewer { field, frames }
    }

    /// (u, v, s, t) of the slab that serves the ray: both plane hits inside [0, 1]², the
    /// ray travelling from the ST (camera) side to the UV (focal) side when both planes are
    /// finite, and among several such slabs the one whose planes the ray meets most
    /// nearly perpendicularly (the smaller of its |cos| with the two plane normals: the
    /// more oblique plane limits the sampling). `None`: the ray is background.
    #[inline]
    pub fn locate(&self, ray: &Ray) -> Option<Uvst> {
        let inside = |x: f32| (0.0..=1.0).contains(&x);
        let mut best: Option<(f32, Uvst)> = None;
        for (i, (uv, st)) in self.frames.iter().enumerate() {
            let Some(h_uv) = uv.hit(ray).filter(|h| inside(h.a) && inside(h.b)) else {
                continue;
            };
            let Some(h_st) = st.hit(ray).filter(|h| inside(h.a) && inside(h.b)) else {
                continue;
            };
            // A hemisphere of directions holds light leaving the UV plane on its pole's
            // side only: the ray must cross the UV plane travelling against the pole.
            if !st.serves(ray.dir) {
                continue;
            }
            if h_uv.t.is_finite() && h_st.t.is_finite() && h_st.t >= h_uv.t {
                continue;
            }
            let x = Uvst {
                slab: i,
                u: h_uv.a,
                v: h_uv.b,
                s: h_st.a,
                t: h_st.b,
            };
            if self.frames.len() == 1 {
                return Some(x);
            }
            // The same ray for every slab: compare |n̂·d| without normalising d.
            let cos = uv.cos_incidence(ray.dir).min(st.cos_incidence(ray.dir));
            if best.is_none_or(|(c, _)| cos > c) {
                best = Some((cos, x));
            }
        }
        best.map(|(_, x)| x)
    }

    /// The light field being viewed.
    pub fn field(&self) -> &LightField {
        self.field
    }

    /// Where a ray meets the ST plane of slab `k`, as (s, t) (any sign of the ray
    /// parameter: used to re-aim a view vector from a point of the UV plane).
    #[inline]
    pub fn st_of(&self, k: usize, ray: &Ray) -> Option<(f32, f32)> {
        self.frames[k].1.hit(ray).map(|h| (h.a, h.b))
    }

    /// L at located coordinates.
    #[inline]
    pub fn sample(&self, x: &Uvst, filter: Filter) -> Vec4 {
        self.field.slabs[x.slab].sample(x.u, x.v, x.s, x.t, filter)
    }

    /// Radiance along a ray (linear premultiplied RGBA), or `None` for background.
    #[inline]
    pub fn trace(&self, ray: &Ray, filter: Filter) -> Option<Vec4> {
        self.locate(ray)
            .map(|x| self.field.slabs[x.slab].sample(x.u, x.v, x.s, x.t, filter))
    }

    /// Renders a new view; background pixels get `background` (linear premultiplied).
    /// Rows are rendered in parallel; every pixel depends only on its own ray, so the
    /// result is bit-identical for any thread count.
    pub fn render(&self, camera: &Camera, filter: Filter, background: Vec4) -> Result<Frame> {
        let rays = camera.rays()?;
        render_rays(&rays, |ray| self.trace(ray, filter).unwrap_or(background))
    }
}

/// Renders a frame with a per-ray shading function: rows in parallel, every pixel from its
/// own ray only, so the result is bit-identical for any thread count. Light field views,
/// dynamic views and light-textured surfaces all render through this.
pub fn render_rays<F>(rays: &CameraRays, shade: F) -> Result<Frame>
where
    F: Fn(&Ray) -> Vec4 + Sync,
{
    Frame::from_fn(rays.width, rays.height, |i| shade(&rays.ray_of(i)))
}

/// Convenience: a new view of `field` (transparent background).
pub fn render_view(field: &LightField, camera: &Camera, filter: Filter) -> Result<Frame> {
    Viewer::new(field).render(camera, filter, Vec4::ZERO)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::slab::{Counts, Plane, Slab, SlabGeometry};

    /// A camera of odd width and height, looking down at the origin.
    fn odd_camera() -> Camera {
        Camera {
            eye: Vec3::new(0.3, 2.0, 5.0),
            look_at: Vec3::new(0.0, 0.5, 0.0),
            up: Vec3::Y,
            fov_deg: 37.0,
            width: 61,
            height: 47,
        }
    }

    #[test]
    fn rays_of_a_block_of_pixels_are_each_pixels_ray() {
        let cam = odd_camera();
        let rays = cam.rays().unwrap();
        let shift = Vec3::new(0.25, -1.0, 3.0);
        let mut out = vec![Ray::new(Vec3::ZERO, Vec3::ZERO)];
        rays.rays_in(7..=60, 40..=46, |r| Ray::new(shift, r.dir), &mut out);
        assert_eq!(out.len(), 1 + 54 * 7);
        for (i, r) in out[1..].iter().enumerate() {
            let (x, y) = (7 + i as u32 % 54, 40 + i as u32 / 54);
            let want = rays.ray(x, y);
            assert_eq!((r.origin, r.dir), (shift, want.dir), "({x}, {y})");
            assert_eq!(want.origin, cam.eye);
        }
    }

    #[test]
    fn a_pixels_ray_by_index_is_its_ray_by_column_and_row() {
        let cam = odd_camera();
        let rays = cam.rays().unwrap();
        let w = cam.width as usize;
        for i in 0..w * cam.height as usize {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            assert_eq!(pixel_xy(i, cam.width, per_row(cam.width)), (x, y));
            let (a, b) = (rays.ray_of(i), rays.ray(x, y));
            assert_eq!((a.origin, a.dir), (b.origin, b.dir), "pixel {i}");
        }
        // The last pixel of the largest frame.
        let max = crate::texture::render::MAX_FRAME_PIXELS as usize;
        assert_eq!(
            pixel_xy(max - 1, 1 << 13, per_row(1 << 13)),
            ((1 << 13) - 1, (1 << 12) - 1)
        );
    }

    #[test]
    fn pixel_rows_by_multiply_and_shift_are_the_division_for_every_index_a_frame_has() {
        // Every seventh width a camera takes and the usual ones, at the indices where the
        // quotient would be off first (multiples of the width and the index before each,
        // up to the last index the multiply serves), and past it (the division).
        for w in (1..=MAX_IMAGE_SIDE)
            .step_by(7)
            .chain([2, 3, 500, 1280, MAX_IMAGE_SIDE])
        {
            let m = per_row(w);
            let top = DIV_EXACT - 1;
            let check =
                |i: u32| assert_eq!(pixel_xy(i as usize, w, m), (i % w, i / w), "{i} / {w}");
            for y in (0..=top / w).step_by(1 + (top / w / 4096) as usize) {
                check(y * w);
                if y > 0 {
                    check(y * w - 1);
                }
            }
            for i in [
                top,
                top - 1,
                top.saturating_sub(w),
                DIV_EXACT,
                DIV_EXACT + w,
                u32::MAX - 1,
            ] {
                check(i);
            }
        }
    }

    fn unit_slab() -> LightField {
        let g = SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            st: Plane::new(Vec3::new(-1.0, -1.0, 1.0), Vec3::X * 3.0, Vec3::Y * 3.0),
        };
        LightField::new(vec![Slab::new(g, Counts::new(2, 2, 2, 2)).unwrap()])
    }

    #[test]
    fn locate_ray_from_st_side() {
        let lf = unit_slab();
        let v = Viewer::new(&lf);
        let x = v
            .locate(&Ray::new(
                Vec3::new(0.5, 0.5, 2.0),
                Vec3::new(0.0, 0.0, -1.0),
            ))
            .unwrap();
        assert!((x.u - 0.5).abs() < 1e-6 && (x.s - 0.5).abs() < 1e-6);
        // Same line, opposite direction: light travelling the other way is not in the slab.
        assert!(v
            .locate(&Ray::new(
                Vec3::new(0.5, 0.5, -2.0),
                Vec3::new(0.0, 0.0, 1.0)
            ))
            .is_none());
        // Misses the UV parallelogram.
        assert!(v
            .locate(&Ray::new(
                Vec3::new(1.5, 0.5, 2.0),
                Vec3::new(0.0, 0.0, -1.0)
            ))
            .is_none());
    }

    #[test]
    fn camera_rejects_bad_parameters() {
        let ok = Camera {
            eye: Vec3::Z,
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            fov_deg: 40.0,
            width: 4,
            height: 4,
        };
        assert!(ok.rays().is_ok());
        for (bad, field) in [
            (
                Camera {
                    fov_deg: f32::NAN,
                    ..ok
                },
                "fov",
            ),
            (
                Camera {
                    fov_deg: 180.0,
                    ..ok
                },
                "fov",
            ),
            (
                Camera {
                    look_at: Vec3::Z,
                    ..ok
                },
                "look-at",
            ),
            (Camera { up: Vec3::Z, ..ok }, "up"),
            (Camera { width: 0, ..ok }, "size.width"),
            (
                Camera {
                    eye: Vec3::splat(f32::INFINITY),
                    ..ok
                },
                "eye",
            ),
        ] {
            let e = bad.rays().unwrap_err().to_string();
            assert!(e.starts_with(field), "{e}");
        }
    }

    #[test]
    fn centre_pixel_looks_at_target() {
        let cam = Camera {
            eye: Vec3::new(1.0, 2.0, 3.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            fov_deg: 30.0,
            width: 3,
            height: 3,
        };
        let r = cam.rays().unwrap().ray(1, 1);
        assert!(r.dir.normalize().dot(-cam.eye.normalize()) > 0.99999);
    }
}
