//! Light texture tiling (thesis 4.1) against plain 2D texture mapping.

use lumitex::author::capture::{capture_slab_aa, texture_geometry};
use lumitex::glam::{Vec2, Vec3};
use lumitex::lightfield::{Camera, Counts, Filter};
use lumitex::texture::LightTexture;
use lumitex::trace::shade::analytic_texture;
use lumitex::trace::{Colour, Material, SceneBuilder, Shape};

#[test]
fn a_flat_textured_plane_tiled_once_reproduces_2d_texture_mapping() {
    // Capture the analytic texture lying in the UV plane (a flat "patch").
    let mut b = SceneBuilder::default();
    let m = b.material(Material::constant(Colour::Analytic));
    b.add(
        Shape::Quad {
            origin: Vec3::ZERO,
            edge_a: Vec3::X,
            edge_b: Vec3::Y,
        },
        m,
        0,
    );
    let scene = b.build();
    let slab = capture_slab_aa(
        texture_geometry(1.0, 0.5),
        Counts::new(64, 64, 4, 4),
        2,
        1,
        None,
        |r| scene.radiance(r),
    )
    .unwrap();
    let tex = LightTexture::new(&slab, Vec2::ONE).unwrap();
    // Tile it once over a world plane y = 0, x, z ∈ [0, 2] (stretched 2×, so dP/du = 2·X).
    let cam = Camera {
        eye: Vec3::new(1.3, 1.6, 2.9),
        look_at: Vec3::new(1.0, 0.0, 1.0),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 80,
        height: 60,
    };
    let rays = cam.rays().unwrap();
    let (dpdu, dpdv, n) = (Vec3::X * 2.0, Vec3::Z * -2.0, Vec3::Y);
    let (mut err, mut count) = (0.0f32, 0);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let r = rays.ray(x, y);
            let t = -r.origin.y / r.dir.y;
            let p = r.at(t);
            // O_u along +x, O_v along −z (so (dP/du, dP/dv, N) is right-handed).
            let o = Vec2::new(p.x / 2.0, (2.0 - p.z) / 2.0);
            if !(0.05..0.95).contains(&o.x) || !(0.05..0.95).contains(&o.y) {
                continue;
            }
            let tr = tex.map(r.dir, dpdu, dpdv, n, o).unwrap();
            let got = tex.sample(&slab, &tr, Vec2::ZERO, Filter::Quadrilinear);
            err += (got.truncate() - analytic_texture(o)).abs().max_element();
            count += 1;
        }
    }
    assert!(count > 1000, "{count}");
    let mean = err / count as f32;
    assert!(mean < 0.01, "mean |light texture − 2D texture| = {mean}");
}

#[test]
fn a_constant_field_gives_its_colour_everywhere() {
    let mut b = SceneBuilder::default();
    let m = b.material(Material::constant(Colour::Solid(Vec3::new(0.2, 0.5, 0.7))));
    b.add(
        Shape::Quad {
            origin: Vec3::new(-3.0, -3.0, 0.0),
            edge_a: Vec3::X * 7.0,
            edge_b: Vec3::Y * 7.0,
        },
        m,
        0,
    );
    let scene = b.build();
    let slab = capture_slab_aa(
        texture_geometry(1.0, 0.5),
        Counts::new(8, 8, 4, 4),
        1,
        1,
        None,
        |r| scene.radiance(r),
    )
    .unwrap();
    let tex = LightTexture::new(&slab, Vec2::new(3.0, 2.0)).unwrap();
    for i in 0..500 {
        let a = i as f32 * 0.37;
        let w = Vec3::new(a.cos(), a.sin(), -0.05 - (i % 7) as f32 * 0.3);
        let tr = tex
            .map(
                w,
                Vec3::X * 1.5,
                Vec3::new(0.2, 1.0, 0.0),
                Vec3::Z,
                Vec2::new(a.fract(), (a * 0.7).fract()),
            )
            .unwrap();
        let c = tex.sample(&slab, &tr, Vec2::ZERO, Filter::Quadrilinear);
        assert!(
            (c.truncate() - Vec3::new(0.2, 0.5, 0.7))
                .abs()
                .max_element()
                < 3e-3,
            "{c}"
        );
    }
}
