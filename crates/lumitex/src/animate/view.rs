//! Dynamic light fields (thesis 3.2.1, Eq. I(x, y, t') = L(u, v, s + dispS(s, t, t'),
//! t + dispT(s, t, t'))): new views of a light field whose ST grid is displaced over
//! time, optionally with the view vectors curled by a vortex field (6.2).

use glam::{Vec2, Vec4};

use super::fields::DisplacementField;
use super::grid::FieldGrid;
use super::vortex::{rotate_about, ViewRotation};
use crate::error::Result;
use crate::frame::Frame;
use crate::lightfield::{Camera, Filter, Ray, Viewer};

/// What moves the light field at one moment.
#[derive(Clone, Copy, Debug, Default)]
pub struct Motion<'a> {
    /// ST displacement, evaluated at the ray's (s, t).
    pub field: Option<&'a dyn DisplacementField>,
    /// View-vector rotation about the UV plane's normal, evaluated at the ray's (u, v).
    pub vortex: Option<&'a dyn ViewRotation>,
    /// Evaluate the field at every pixel instead of through a per-frame [`FieldGrid`].
    pub exact: bool,
}

/// Renders a new view at `time` (seconds). With no field and no vortex — or a field that
/// is zero everywhere — the result is bit-identical to [`Viewer::render`].
pub fn render_dynamic(
    viewer: &Viewer,
    camera: &Camera,
    filter: Filter,
    background: Vec4,
    motion: &Motion,
    time: f32,
) -> Result<Frame> {
    let rays = camera.rays()?;
    let grid = match (motion.field, motion.exact) {
        (Some(f), false) => Some(FieldGrid::sample(f, Vec2::ZERO, Vec2::ONE, time)),
        _ => None,
    };
    let field = viewer.field();
    crate::lightfield::view::render_rays(&rays, |ray| {
        let Some(mut x) = viewer.locate(ray) else {
            return background;
        };
        if let Some(v) = motion.vortex {
            let uv = &field.slabs[x.slab].geometry.uv;
            let angle = v.angle(x.u, x.v, time);
            if angle != 0.0 && !uv.at_infinity() {
                let p = uv.point(x.u, x.v);
                let d = rotate_about(ray.dir, uv.normal().normalize(), angle);
                if let Some((s, t)) = viewer.st_of(x.slab, &Ray::new(p, d)) {
                    x.s = s;
                    x.t = t;
                }
            }
        }
        if let Some(f) = motion.field {
            let d = match &grid {
                Some(g) => g.at(x.s, x.t),
                None => f.displace(x.s, x.t, time),
            };
            // On the ST plane (s, t) + ds; a hemisphere of directions moves the view
            // as the same displacement of the plane it names would (`Plane::displaced`).
            (x.s, x.t) = field.slabs[x.slab].geometry.st.displaced(x.s, x.t, d);
        }
        viewer.sample(&x, filter)
    })
}
