//! The built-in demos: the furry teapot with grafted silhouettes in procedural wind
//! (thesis Fig 5.5, [`builtin`]`("teapot")`), and the light field demo ([`run`]), which
//! captures an analytic scene — a shaded, textured sphere floating over a checkered floor
//! — from a 16×16 grid of cameras into one slab, stores it as `.lfz`, and renders new
//! views from an arc of viewpoints with the quadrilinear filter.

use std::path::{Path, PathBuf};

use glam::{Vec3, Vec4};

use crate::author::capture::capture_slab;
use crate::error::Result;
use crate::lightfield::{self, grid, Camera, Counts, Filter, LightField, Plane, Ray, SlabGeometry};
use crate::output::{create_dir, save_png, save_png_rgba8};

/// Centre and radius of the demo sphere.
const SPHERE: (Vec3, f32) = (Vec3::new(0.0, 0.0, 0.45), 0.35);

/// Slab geometry of the demo: UV = the floor [-1, 1]² at z = 0, ST = [-1.5, 1.5]² at z = 3.
pub fn demo_geometry() -> SlabGeometry {
    SlabGeometry {
        uv: Plane::new(Vec3::new(-1.0, -1.0, 0.0), Vec3::X * 2.0, Vec3::Y * 2.0),
        st: Plane::new(Vec3::new(-1.5, -1.5, 3.0), Vec3::X * 3.0, Vec3::Y * 3.0),
    }
}

/// Radiance (linear premultiplied RGBA) of the analytic demo scene along a ray.
pub fn demo_radiance(ray: &Ray) -> Vec4 {
    let d = ray.dir.normalize();
    let light = Vec3::new(-0.4, -0.5, 1.0).normalize();
    // Sphere: |o + λd − c|² = r².
    let (c, r) = SPHERE;
    let oc = ray.origin - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    if disc >= 0.0 {
        let lambda = -b - disc.sqrt();
        if lambda > 0.0 {
            let p = ray.origin + d * lambda;
            let n = (p - c) / r;
            let lon = n.y.atan2(n.x);
            let stripe = ((lon * 4.0 / std::f32::consts::PI).floor() as i32).rem_euclid(2) == 0;
            let base = if stripe {
                Vec3::new(0.8, 0.25, 0.1)
            } else {
                Vec3::new(0.95, 0.8, 0.3)
            };
            let lit = 0.15 + 0.85 * n.dot(light).max(0.0);
            return (base * lit).extend(1.0);
        }
    }
    // Floor z = 0: checkerboard, shadowed by the sphere.
    if d.z < 0.0 {
        let lambda = -ray.origin.z / d.z;
        let p = ray.origin + d * lambda;
        let check = ((p.x * 4.0).floor() as i32 + (p.y * 4.0).floor() as i32).rem_euclid(2) == 0;
        let base = if check {
            Vec3::splat(0.7)
        } else {
            Vec3::new(0.1, 0.2, 0.35)
        };
        let to_c = c - p;
        let t = to_c.dot(light);
        let shadow = t > 0.0 && (to_c - light * t).length() < r;
        return (base * if shadow { 0.35 } else { 1.0 }).extend(1.0);
    }
    Vec4::ZERO
}

/// Captures the demo light field at `counts`.
pub fn demo_field(counts: Counts) -> Result<LightField> {
    let slab = capture_slab(demo_geometry(), counts, demo_radiance)?;
    let mut lf = LightField::new(vec![slab]);
    lf.metadata.push((
        "scene".into(),
        "lumitex demo: sphere over checkered floor".into(),
    ));
    Ok(lf)
}

/// Runs the demo, writing into `out`; returns the files written.
pub fn run(out: &Path) -> Result<Vec<PathBuf>> {
    create_dir(out)?;
    let mut written = Vec::new();
    let lf = demo_field(Counts::new(128, 128, 16, 16))?;
    let lfz = out.join("demo.lfz");
    lightfield::save(&lfz, &lf)?;
    written.push(lfz.clone());
    let lf = lightfield::load(&lfz)?;
    let (w, h, px) = grid::contact_sheet(&lf.slabs[0], 1024)?;
    let sheet = out.join("sheet.png");
    save_png_rgba8(&sheet, w, h, &px)?;
    written.push(sheet);
    let viewer = lightfield::Viewer::new(&lf);
    for i in 0..5 {
        let a = (i as f32 / 4.0 - 0.5) * 0.9;
        let cam = Camera {
            eye: Vec3::new(2.6 * a.sin(), -0.6, 2.6 * a.cos() + 0.4),
            look_at: Vec3::new(0.0, 0.0, 0.2),
            up: Vec3::Y,
            fov_deg: 40.0,
            width: 320,
            height: 320,
        };
        let frame = viewer.render(&cam, Filter::Quadrilinear, Vec4::ZERO)?;
        let p = out.join(format!("view_{i}.png"));
        save_png(&p, &frame.over(Vec3::splat(0.02)))?;
        written.push(p);
    }
    Ok(written)
}

/// A built-in scene of `lumitex demo`.
pub struct Builtin {
    pub name: &'static str,
    pub about: &'static str,
    pub file: &'static str,
    pub text: &'static str,
}

/// The built-in scenes (the same files as in `examples/scenes/`, compiled in).
pub const BUILTIN: &[Builtin] = &[
    Builtin {
        name: "teapot",
        about: "the furry teapot with grafted silhouettes in procedural wind (Fig 5.5; default)",
        file: "fig5_5_furry_teapot_wind.toml",
        text: include_str!("../../../examples/scenes/fig5_5_furry_teapot_wind.toml"),
    },
    Builtin {
        name: "wicker-teapot",
        about: "the wicker teapot (Fig 5.1)",
        file: "fig5_1_wicker_teapot.toml",
        text: include_str!("../../../examples/scenes/fig5_1_wicker_teapot.toml"),
    },
    Builtin {
        name: "fur-hat",
        about: "a fur hat with grafted silhouettes (Fig 5.3)",
        file: "fig5_3_fur_hat.toml",
        text: include_str!("../../../examples/scenes/fig5_3_fur_hat.toml"),
    },
    Builtin {
        name: "twisted-torus",
        about: "a furry torus twisted by moving repulse points (stands in for the thesis's dragon)",
        file: "twisted_torus.toml",
        text: include_str!("../../../examples/scenes/twisted_torus.toml"),
    },
    Builtin {
        name: "grass-field",
        about: "a field of grass in the wind",
        file: "grass_field.toml",
        text: include_str!("../../../examples/scenes/grass_field.toml"),
    },
];

/// A built-in scene by name.
pub fn builtin(name: &str) -> Result<&'static Builtin> {
    BUILTIN.iter().find(|b| b.name == name).ok_or_else(|| {
        crate::Error::param(
            "demo",
            format!(
                "unknown demo '{name}' ({}, lightfield; see lumitex demo --list)",
                BUILTIN
                    .iter()
                    .map(|b| b.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })
}

impl Builtin {
    /// The parsed scene (relative paths resolve against the current folder). Its sequence
    /// outputs are named `demo.gif` etc.
    pub fn scene(&self) -> Result<crate::scene::Scene> {
        crate::scene::parse(Path::new("demo.toml"), Path::new("."), self.text)
    }
}
