//! Renders the untextured Newell teapot (the surface light textures will be tiled over)
//! with the ray tracer: `cargo run --release -p lumitex --example teapot_preview -- OUT.png`.

use lumitex::glam::{Vec3, Vec4};
use lumitex::lightfield::view::render_rays;
use lumitex::lightfield::Camera;
use lumitex::surface::{teapot_patches, tessellate};
use lumitex::trace::{Light, Material, SceneBuilder};

fn main() -> lumitex::Result<()> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "teapot.png".into());
    let t = tessellate(&teapot_patches(), 12);
    let mut b = SceneBuilder::default();
    let m = b.material(Material::plastic(Vec3::new(0.6, 0.45, 0.3)));
    b.add_mesh(t.mesh, m);
    b.lights.push(Light::Distant {
        to_light: Vec3::new(0.4, 0.8, 0.5).normalize(),
        colour: Vec3::ONE,
    });
    b.ambient = Vec3::splat(0.3);
    let scene = b.build();
    let cam = Camera {
        eye: Vec3::new(5.0, 5.0, 9.0),
        look_at: Vec3::new(0.2, 1.2, 0.0),
        up: Vec3::Y,
        fov_deg: 35.0,
        width: 320,
        height: 240,
    };
    let rays = cam.rays()?;
    let frame = render_rays(&rays, |r| {
        let c = scene.radiance(r);
        if c.w > 0.0 {
            c
        } else {
            Vec4::new(0.02, 0.02, 0.03, 1.0)
        }
    })?;
    lumitex::output::save_png(std::path::Path::new(&out), &frame)?;
    println!("wrote {out}");
    Ok(())
}
