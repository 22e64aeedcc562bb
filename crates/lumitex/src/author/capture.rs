//! Capture (thesis 2.2.1, Fig 2.4): "a camera placed at each point on the ST plane, with
//! the produced image as a captured image of the UV plane". For ST sample (s, t) the
//! camera's rays run from the ST point through every UV sample position — a sheared
//! frustum, as lightpack's lifauth renders each camera image.

use glam::Vec4;
use rayon::prelude::*;

use crate::color::linear_premul_to_rgba8;
use crate::error::Result;
use crate::lightfield::slab::{sample_position, Counts, Ray, Slab, SlabGeometry};

/// The ray of sample (u, v, s, t): from the ST point towards the UV point (a plane at
/// infinity contributes a direction instead of a point).
pub fn sample_ray(g: &SlabGeometry, c: Counts, u: u32, v: u32, s: u32, t: u32) -> Ray {
    let (fu, fv) = (sample_position(u, c.nu), sample_position(v, c.nv));
    let (fs, ft) = (sample_position(s, c.ns), sample_position(t, c.nt));
    let p_uv = g.uv.point(fu, fv);
    let p_st = g.st.point(fs, ft);
    match (g.st.at_infinity, g.uv.at_infinity) {
        (false, false) => Ray::new(p_st, p_uv - p_st),
        // Orthographic camera: the ST "point" is the direction the light travels towards.
        (true, false) => Ray::new(p_uv + p_st, -p_st),
        (false, true) => Ray::new(p_st, p_uv),
        (true, true) => Ray::new(glam::Vec3::ZERO, p_uv),
    }
}

/// Renders a slab by calling `radiance` (linear premultiplied RGBA) for every sample ray;
/// ST images in parallel, each sample depending only on its own ray, so the bytes are
/// the same for any thread count.
pub fn capture_slab<F>(geometry: SlabGeometry, counts: Counts, radiance: F) -> Result<Slab>
where
    F: Fn(&Ray) -> Vec4 + Sync,
{
    let mut slab = Slab::new(geometry, counts)?;
    let uv_len = counts.uv_len();
    slab.samples_mut()
        .par_chunks_mut(uv_len)
        .enumerate()
        .for_each(|(k, img)| {
            let (s, t) = (
                (k % counts.ns as usize) as u32,
                (k / counts.ns as usize) as u32,
            );
            for v in 0..counts.nv {
                for u in 0..counts.nu {
                    let ray = sample_ray(&geometry, counts, u, v, s, t);
                    img[(v * counts.nu + u) as usize] = linear_premul_to_rgba8(radiance(&ray));
                }
            }
        });
    Ok(slab)
}
