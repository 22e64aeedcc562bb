//! Object light fields (Levoy's cube of slabs, thesis Fig 3.8) seen from every side.

use lumitex::author::patch::Lighting;
use lumitex::author::request::{capture_mesh, object_scene, ObjectCapture, ViewParam};
use lumitex::glam::{Vec2, Vec3};
use lumitex::lightfield::{Camera, Counts, Filter, Viewer};
use lumitex::trace::Mesh;

/// A unit cube (12 triangles) centred on the origin, the hard case for Levoy's slabs: its
/// faces lie in the slabs' UV planes, so oblique views meet them far off their normals.
fn cube() -> Mesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) - 0.5)
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut triangles = Vec::new();
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    Mesh {
        uvs: vec![Vec2::ZERO; 8],
        normals: Vec::new(),
        positions: p,
        triangles,
    }
}

/// Eyes spread evenly over a sphere of `radius` (a Fibonacci lattice).
fn eyes(n: usize, radius: f32) -> Vec<Vec3> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - y * y).sqrt();
            let a = golden * i as f32;
            Vec3::new(r * a.cos(), y, r * a.sin()) * radius
        })
        .collect()
}

/// Over `eyes`: the worst view's fraction of object pixels (where the direct trace is
/// opaque, off the outline) the light field covers, and the worst view's PSNR over them
/// (8-bit sRGB).
fn sweep(st: ViewParam, eyes: &[Vec3]) -> (f64, f64) {
    let lighting = Lighting::default();
    let req = ObjectCapture {
        slabs: 6,
        st,
        counts: Counts::new(48, 48, 16, 16),
        spp: 1,
        seed: 1,
    };
    let lf = capture_mesh(cube(), &req, &lighting, None).unwrap();
    let direct = object_scene(cube(), &lighting);
    let viewer = Viewer::new(&lf);
    let (mut coverage, mut psnr) = (1.0f64, f64::INFINITY);
    for &eye in eyes {
        let camera = Camera {
            eye,
            look_at: Vec3::ZERO,
            up: if eye.y.abs() > 0.9 * eye.length() {
                Vec3::X
            } else {
                Vec3::Y
            },
            fov_deg: 30.0,
            width: 48,
            height: 48,
        };
        let seen = viewer
            .render(&camera, Filter::Quadrilinear, lumitex::glam::Vec4::ZERO)
            .unwrap()
            .to_rgba8();
        let rays = camera.rays().unwrap();
        let (w, h) = (camera.width, camera.height);
        let truth: Vec<_> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| direct.radiance(&rays.ray(x, y)))
            .collect();
        let solid = |x: u32, y: u32| truth[(y * w + x) as usize].w >= 0.5;
        let (mut object, mut covered, mut se) = (0u32, 0u32, 0f64);
        // Object pixels away from the outline (all 4 neighbours are object too): whether
        // an outline pixel's centre falls inside is a matter of sub-pixel alpha.
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                if !(solid(x, y)
                    && solid(x - 1, y)
                    && solid(x + 1, y)
                    && solid(x, y - 1)
                    && solid(x, y + 1))
                {
                    continue;
                }
                object += 1;
                let i = ((y * w + x) * 4) as usize;
                if seen[i + 3] >= 128 {
                    covered += 1;
                }
                let want = lumitex::color::linear_premul_to_rgba8(truth[(y * w + x) as usize]);
                for k in 0..3 {
                    se += (f64::from(seen[i + k]) - f64::from(want[k])).powi(2);
                }
            }
        }
        assert!(object > 100, "{eye}: the cube covers {object} pixels");
        coverage = coverage.min(f64::from(covered) / f64::from(object));
        let mse = se / (3.0 * f64::from(object));
        psnr = psnr.min(10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10());
    }
    (coverage, psnr)
}

#[test]
fn an_object_light_field_serves_every_eye_around_it() {
    // Issue 11.5: 40 eyes all round the cube, outside the slabs' capture volume (the ST
    // planes of Levoy's slabs stand 3 half-sizes out; the eyes at 4 units, 7.6 of them).
    let eyes = eyes(40, 4.0);
    let (cov_h, psnr_h) = sweep(ViewParam::Hemisphere, &eyes);
    let (cov_p, psnr_p) = sweep(ViewParam::Plane, &eyes);
    eprintln!(
        "worst view: hemisphere {:.2} % covered, {psnr_h:.1} dB; plane {:.2} % covered, {psnr_p:.1} dB",
        cov_h * 100.0,
        cov_p * 100.0
    );
    assert!(cov_h >= 0.99, "hemisphere slabs leave holes: {cov_h}");
    // The colour error is the UV sampling of the cube's edges where two faces meet in the
    // view: measured, the worst view's PSNR rises with the UV resolution (19.3 dB at 24²,
    // 24.0 at 48², 26.3 at 96²) and not with the cameras' (22.8, 24.0, 23.4 dB at 8², 16²,
    // 32²). 22 dB holds 48² with a margin for the sample jitter of other seeds.
    assert!(psnr_h > 22.0, "hemisphere slabs' colour: {psnr_h} dB");
    // The control: Levoy's planes leave oblique eyes holes.
    assert!(cov_p < 0.9, "plane slabs cover {cov_p}");
}
