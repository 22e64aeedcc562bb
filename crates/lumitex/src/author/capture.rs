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
    ray_between(g, g.st.point(fs, ft), g.uv.point(fu, fv))
}

/// The ray from ST point (or direction) `p_st` through UV point (or direction) `p_uv`:
/// an ST plane at infinity is an orthographic camera looking along −p_st (its rays start
/// 100 UV plane sizes out, beyond any patch or object geometry; the tracer moves them up
/// to the scene before intersecting).
fn ray_between(g: &SlabGeometry, p_st: glam::Vec3, p_uv: glam::Vec3) -> Ray {
    match (g.st.at_infinity(), g.uv.at_infinity()) {
        (false, false) => Ray::new(p_st, p_uv - p_st),
        (true, false) => {
            let size = g.uv.edge_a.length().max(g.uv.edge_b.length()).max(1.0);
            Ray::new(p_uv + p_st.normalize_or_zero() * (100.0 * size), -p_st)
        }
        (false, true) => Ray::new(p_st, p_uv),
        (true, true) => Ray::new(glam::Vec3::ZERO, p_uv),
    }
}

/// Renders a slab by calling `radiance` (linear premultiplied RGBA) for every sample ray,
/// one ray per sample through its exact position; ST images in parallel, each sample
/// depending only on its own ray, so the bytes are the same for any thread count.
pub fn capture_slab<F>(geometry: SlabGeometry, counts: Counts, radiance: F) -> Result<Slab>
where
    F: Fn(&Ray) -> Vec4 + Sync,
{
    capture(geometry, counts, 1, None, None, radiance)
}

/// Renders a slab with `n`×`n` stratified samples per light field sample: the UV
/// position is jittered within the sample's footprint (cell (a, b) of the n×n strata,
/// uniformly inside it), the ST position is the camera's. The jitter is drawn from a
/// generator keyed by `seed` and the sample's index, so the bytes do not depend on the
/// thread count. `progress` is called with the number of ST images finished.
pub fn capture_slab_aa<F>(
    geometry: SlabGeometry,
    counts: Counts,
    n: u32,
    seed: u64,
    progress: Option<&(dyn Fn(usize) + Sync)>,
    radiance: F,
) -> Result<Slab>
where
    F: Fn(&Ray) -> Vec4 + Sync,
{
    capture(geometry, counts, n, Some(seed), progress, radiance)
}

/// The capture loop: n×n strata per sample, jittered when `seed` is given, else through
/// the strata's centres (n = 1: the sample position itself).
fn capture<F>(
    geometry: SlabGeometry,
    counts: Counts,
    n: u32,
    seed: Option<u64>,
    progress: Option<&(dyn Fn(usize) + Sync)>,
    radiance: F,
) -> Result<Slab>
where
    F: Fn(&Ray) -> Vec4 + Sync,
{
    let mut slabs = capture_cameras(
        geometry,
        counts,
        n,
        seed,
        progress,
        1,
        |_| (),
        |_, rays, out| {
            for (ray, o) in rays.iter().zip(out) {
                *o = radiance(ray);
            }
        },
    )?;
    Ok(slabs.remove(0))
}

/// UV samples of a row whose rays [`capture_cameras`] hands to `radiance` at once: enough
/// that rays sharing a camera's bin come together (a bin is a few samples wide), few
/// enough that the buffers stay small (at most 64 × 16² strata × 147 values, 37 MiB).
const SAMPLES_AT_ONCE: u32 = 64;

/// [`capture_slab_aa`] of `k` slabs at once over one geometry (a relightable capture,
/// [`crate::relight`]), with work shared by each ST camera's rays. `radiance` is handed
/// the rays of a run of UV samples along a row at a time (`SAMPLES_AT_ONCE`; each
/// sample's n×n strata in turn) and
/// fills the k values of each ray, ray by ray (`out[i * k..(i + 1) * k]` for ray i) —
/// the same rays, jitter and sample order as a single capture, so slab i equals the
/// single capture of value i. `camera` is called once per ST camera with the direction all its rays run along when its ST point is at infinity
/// (`None` for a camera at a point), and what it makes is handed to `radiance` with each
/// of that camera's rays (the patch's primitives binned for the camera,
/// [`crate::trace::Scene::parallel_view`]).
#[allow(clippy::too_many_arguments)]
pub fn capture_cameras<C, P, F>(
    geometry: SlabGeometry,
    counts: Counts,
    n: u32,
    seed: Option<u64>,
    progress: Option<&(dyn Fn(usize) + Sync)>,
    k: usize,
    camera: P,
    radiance: F,
) -> Result<Vec<Slab>>
where
    P: Fn(Option<glam::Vec3>) -> C + Sync,
    F: Fn(&C, &[Ray], &mut [Vec4]) + Sync,
{
    if !(1..=16).contains(&n) {
        return Err(crate::Error::param(
            "spp",
            format!("{n}x{n} samples per sample: n must be 1..=16"),
        ));
    }
    let mut slabs = (0..k)
        .map(|_| Slab::new(geometry, counts))
        .collect::<Result<Vec<_>>>()?;
    let uv_len = counts.uv_len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    // Per ST image, its UV image in every slab.
    let mut images: Vec<Vec<&mut [[u8; 4]]>> = (0..counts.st_len())
        .map(|_| Vec::with_capacity(k))
        .collect();
    for s in slabs.iter_mut() {
        for (img, chunk) in images.iter_mut().zip(s.samples_mut().chunks_mut(uv_len)) {
            img.push(chunk);
        }
    }
    images
        .into_par_iter()
        .enumerate()
        .for_each(|(idx, mut imgs)| {
            let (s, t) = (
                (idx % counts.ns as usize) as u32,
                (idx / counts.ns as usize) as u32,
            );
            let p_st = geometry
                .st
                .point(sample_position(s, counts.ns), sample_position(t, counts.nt));
            let parallel =
                (geometry.st.at_infinity() && !geometry.uv.at_infinity()).then_some(-p_st);
            let cam = camera(parallel);
            let per_sample = (n * n) as usize;
            let run = counts.nu.clamp(1, SAMPLES_AT_ONCE);
            let mut rays = Vec::with_capacity(run as usize * per_sample);
            let mut out = vec![Vec4::ZERO; run as usize * per_sample * k];
            let mut acc = vec![Vec4::ZERO; k];
            for v in 0..counts.nv {
                for u0 in (0..counts.nu).step_by(run as usize) {
                    let u1 = (u0 + run).min(counts.nu);
                    // Step 1: the run's rays, sample by sample, stratum by stratum.
                    rays.clear();
                    for u in u0..u1 {
                        let index = counts.index(u, v, s, t) as u64;
                        let mut rng = crate::rng::Rng::keyed(seed.unwrap_or(0), 0x4141, index);
                        let mut jitter = || if seed.is_some() { rng.next_f32() } else { 0.5 };
                        for b in 0..n {
                            for a in 0..n {
                                let fu = (u as f32 + (a as f32 + jitter()) / n as f32)
                                    / counts.nu as f32;
                                let fv = (v as f32 + (b as f32 + jitter()) / n as f32)
                                    / counts.nv as f32;
                                rays.push(ray_between(&geometry, p_st, geometry.uv.point(fu, fv)));
                            }
                        }
                    }
                    // Step 2: their radiance, all at once.
                    let out = &mut out[..rays.len() * k];
                    radiance(&cam, &rays, out);
                    // Step 3: each sample the mean of its strata, summed in stratum order.
                    for (i, strata) in out.chunks_exact(per_sample * k).enumerate() {
                        acc.fill(Vec4::ZERO);
                        for one in strata.chunks_exact(k) {
                            for (a, o) in acc.iter_mut().zip(one) {
                                *a += *o;
                            }
                        }
                        let at = (v * counts.nu + u0) as usize + i;
                        for (img, a) in imgs.iter_mut().zip(&acc) {
                            img[at] = linear_premul_to_rgba8(*a / (n * n) as f32);
                        }
                    }
                }
            }
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Some(p) = progress {
                p(d);
            }
        });
    Ok(slabs)
}

/// The light texture slab of a patch (thesis 4.1): UV = the patch, [0, 1]² at z = 0;
/// ST parallel at z = `height`, spanning [−spread, 1 + spread]² so oblique views fall
/// inside it (the steepest captured slope is (1 + spread) / height).
pub fn texture_geometry(height: f32, spread: f32) -> SlabGeometry {
    use crate::lightfield::Plane;
    use glam::Vec3;
    SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: Plane::new(
            Vec3::new(-spread, -spread, height),
            Vec3::X * (1.0 + 2.0 * spread),
            Vec3::Y * (1.0 + 2.0 * spread),
        ),
    }
}

/// The light texture slab of a patch with every view direction (thesis 4.1, with the ST
/// plane replaced by the hemisphere of directions above the patch,
/// [`crate::lightfield::PlaneKind::Hemisphere`]): UV = the patch, [0, 1]² at z = 0; the
/// hemisphere's vectors name the ST plane [`texture_geometry`] would place (at `height`,
/// 1 + 2·`spread` wide) as the plane warps displace.
pub fn hemisphere_texture_geometry(height: f32, spread: f32) -> SlabGeometry {
    use crate::lightfield::Plane;
    use glam::Vec3;
    SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: Plane::hemisphere(
            Vec3::Z * height,
            Vec3::X * (1.0 + 2.0 * spread),
            Vec3::Y * (1.0 + 2.0 * spread),
        ),
    }
}

/// The steepest slope (tan θ) among a hemisphere slab's ST sample directions: its outer
/// ring of cameras sits at θ = (1 − 1/n)·90° for n = min(ns, nt).
pub fn hemisphere_slope(counts: Counts) -> f32 {
    let n = counts.ns.min(counts.nt).max(1) as f32;
    ((1.0 - 1.0 / n) * std::f32::consts::FRAC_PI_2).tan()
}

/// The edge light field's slab (thesis 4.4, Fig 4.10): the UV plane stands on the patch
/// along its edge y = 0 — u along the edge, v from the fur's base (0) to its top (1) at
/// z = `top` — and the ST plane is parallel at distance `distance` on the viewer's side
/// (y < 0), wider by `spread` of its size on each side.
pub fn edge_geometry(top: f32, distance: f32, spread: f32) -> SlabGeometry {
    use crate::lightfield::Plane;
    use glam::Vec3;
    SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Z * top),
        st: Plane::new(
            Vec3::new(-spread, -distance, -spread * top),
            Vec3::X * (1.0 + 2.0 * spread),
            Vec3::Z * (top * (1.0 + 2.0 * spread)),
        ),
    }
}
