//! Light fields of known functions: a diffuse textured plane lying in the UV plane.
//! Every ST camera must see the same texture, and any new view must reproduce the
//! texture at the ray's UV hit within the interpolation error — converging as the
//! sample count doubles, faster with quadrilinear than with nearest reconstruction.

use lumitex::author::capture::{capture_slab, sample_ray};
use lumitex::color::{linear_premul_to_rgba8, rgba8_to_linear_premul};
use lumitex::glam::{Vec3, Vec4};
use lumitex::lightfield::{Camera, Counts, Filter, LightField, Plane, Ray, SlabGeometry, Viewer};

/// Smooth texture in linear RGB over the unit square (alpha 1).
fn texture(u: f32, v: f32) -> Vec4 {
    let tau = std::f32::consts::TAU;
    Vec4::new(
        0.5 + 0.4 * (tau * 2.0 * u).sin() * (tau * 1.5 * v).cos(),
        0.5 + 0.4 * (tau * (u + v)).cos(),
        0.3 + 0.2 * v,
        1.0,
    )
}

fn geometry() -> SlabGeometry {
    SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: Plane::new(Vec3::new(-1.0, -1.0, 2.0), Vec3::X * 3.0, Vec3::Y * 3.0),
    }
}

/// Radiance of the textured plane z = 0 (the UV plane itself).
fn plane_radiance(ray: &Ray) -> Vec4 {
    if ray.dir.z >= 0.0 {
        return Vec4::ZERO;
    }
    let p = ray.at(-ray.origin.z / ray.dir.z);
    texture(p.x, p.y)
}

fn plane_field(n_uv: u32, n_st: u32) -> LightField {
    LightField::new(vec![capture_slab(
        geometry(),
        Counts::new(n_uv, n_uv, n_st, n_st),
        plane_radiance,
    )
    .unwrap()])
}

fn oblique_camera() -> Camera {
    Camera {
        eye: Vec3::new(0.9, -0.2, 1.6),
        look_at: Vec3::new(0.5, 0.5, 0.0),
        up: Vec3::Y,
        fov_deg: 35.0,
        width: 96,
        height: 96,
    }
}

#[test]
fn every_st_camera_sees_the_same_texture() {
    let lf = plane_field(16, 6);
    let slab = &lf.slabs[0];
    let first = slab.st_image(0, 0).to_vec();
    for t in 0..6 {
        for s in 0..6 {
            assert_eq!(
                slab.st_image(s, t),
                &first[..],
                "ST image ({s},{t}) differs"
            );
        }
    }
}

#[test]
fn sample_rays_reproduce_samples_exactly() {
    let lf = plane_field(8, 4);
    let slab = &lf.slabs[0];
    let c = slab.counts();
    let viewer = Viewer::new(&lf);
    for t in 0..c.nt {
        for s in 0..c.ns {
            for v in 0..c.nv {
                for u in 0..c.nu {
                    let ray = sample_ray(&slab.geometry, c, u, v, s, t);
                    let stored = slab.get(u, v, s, t);
                    let want = rgba8_to_linear_premul(stored);
                    // The viewer reads the 16-bit linear copy: within 1/65535 in linear,
                    // and exactly the stored sample once encoded as the 8-bit output.
                    let n = viewer.trace(&ray, Filter::Nearest).unwrap();
                    assert!(
                        (n - want).abs().max_element() <= 0.5 / 65535.0 + 1e-7,
                        "{n} vs {want}"
                    );
                    assert_eq!(linear_premul_to_rgba8(n), stored);
                    let q = viewer.trace(&ray, Filter::Quadrilinear).unwrap();
                    assert_eq!(linear_premul_to_rgba8(q), stored);
                    assert!(
                        (q - want).abs().max_element() < 1e-4,
                        "quadrilinear at sample ({u},{v},{s},{t}): {q} vs {want}"
                    );
                }
            }
        }
    }
}

/// Mean absolute error of a view against the analytic texture at each ray's UV hit.
fn view_error(lf: &LightField, filter: Filter) -> f32 {
    let cam = oblique_camera();
    let rays = cam.rays().unwrap();
    let frame = Viewer::new(lf).render(&cam, filter, Vec4::ZERO).unwrap();
    let (mut sum, mut n) = (0.0f64, 0usize);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let ray = rays.ray(x, y);
            let p = ray.at(-ray.origin.z / ray.dir.z);
            // Stay clear of the border, where reconstruction clamps.
            if !(0.05..=0.95).contains(&p.x) || !(0.05..=0.95).contains(&p.y) {
                continue;
            }
            let got = frame.get(x, y);
            assert!(
                got.w > 0.99,
                "pixel ({x},{y}) over the plane is not covered"
            );
            sum += (got - texture(p.x, p.y)).truncate().abs().element_sum() as f64 / 3.0;
            n += 1;
        }
    }
    assert!(n > 2000, "too few pixels over the plane: {n}");
    (sum / n as f64) as f32
}

#[test]
fn new_views_reproduce_the_texture_within_interpolation_error() {
    let err = view_error(&plane_field(64, 4), Filter::Quadrilinear);
    // 8-bit sRGB quantisation alone is ~1e-3 in linear; bilinear error at 64 samples ~1e-3.
    assert!(err < 4e-3, "mean error {err}");
}

#[test]
fn quadrilinear_converges_faster_than_nearest() {
    let ns: Vec<u32> = vec![8, 16, 32];
    let quad: Vec<f32> = ns
        .iter()
        .map(|&n| view_error(&plane_field(n, 2), Filter::Quadrilinear))
        .collect();
    let near: Vec<f32> = ns
        .iter()
        .map(|&n| view_error(&plane_field(n, 2), Filter::Nearest))
        .collect();
    eprintln!("n = {ns:?}\nquadrilinear {quad:?}\nnearest      {near:?}");
    for i in 0..ns.len() {
        assert!(
            quad[i] < near[i],
            "quadrilinear not better than nearest at n = {}",
            ns[i]
        );
    }
    for i in 1..ns.len() {
        // Second-order: error ÷ ~4 per doubling (allow 2.8); nearest is first-order (÷ ~2).
        assert!(
            quad[i] < quad[i - 1] / 2.8,
            "quadrilinear {} -> {}",
            quad[i - 1],
            quad[i]
        );
        assert!(
            near[i] > near[i - 1] / 2.8,
            "nearest fell faster than first order: {} -> {}",
            near[i - 1],
            near[i]
        );
    }
}

#[test]
fn views_are_bit_identical_on_one_and_two_threads() {
    let lf = plane_field(32, 8);
    let cam = Camera {
        width: 123,
        height: 77,
        ..oblique_camera()
    };
    let render = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                Viewer::new(&lf)
                    .render(&cam, Filter::Quadrilinear, Vec4::ZERO)
                    .unwrap()
                    .to_rgba8()
            })
    };
    let one = render(1);
    assert_eq!(one, render(2));
    assert!(one.chunks(4).any(|p| p[3] == 255), "the view is empty");
}

#[test]
fn multi_slab_field_picks_the_most_perpendicular_slab() {
    // Two slabs over the same UV plane: one with a camera plane straight above (red), one
    // with a strongly tilted camera plane (blue). A ray straight down must come from the red one.
    let red = capture_slab(geometry(), Counts::new(4, 4, 4, 4), |_| {
        Vec4::new(1.0, 0.0, 0.0, 1.0)
    })
    .unwrap();
    let tilted = SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: Plane::new(
            Vec3::new(-5.0, -5.0, 0.5),
            Vec3::new(10.0, 0.0, 2.0),
            Vec3::Y * 10.0,
        ),
    };
    let blue = capture_slab(tilted, Counts::new(4, 4, 4, 4), |_| {
        Vec4::new(0.0, 0.0, 1.0, 1.0)
    })
    .unwrap();
    let lf = LightField::new(vec![blue, red]);
    let v = Viewer::new(&lf);
    let down = Ray::new(Vec3::new(0.5, 0.5, 3.0), Vec3::new(0.0, 0.0, -1.0));
    assert_eq!(v.locate(&down).unwrap().slab, 1);
    assert_eq!(
        v.trace(&down, Filter::Nearest).unwrap(),
        Vec4::new(1.0, 0.0, 0.0, 1.0)
    );
    assert!(v
        .trace(
            &Ray::new(Vec3::new(9.0, 9.0, 3.0), Vec3::new(0.0, 0.0, -1.0)),
            Filter::Nearest
        )
        .is_none());
}
