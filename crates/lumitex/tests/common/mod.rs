//! Fixtures shared by the whole-frame test files (`mod common;` in each).

use lumitex::author::request::{author, AuthorRequest, PatchKind};
use lumitex::glam::Vec3;
use lumitex::lightfield::{Camera, Counts, Slab};

/// Tiny authored fur for whole-frame tests: periodic, or a patch with real edges cropped
/// within them (thesis 4.2); UV `res`², 4×4 cameras.
pub fn tiny_fur(periodic: bool, res: u32) -> Slab {
    let mut req = AuthorRequest::new(PatchKind::named("fur").unwrap());
    req.counts = Counts::new(res, res, 4, 4);
    req.spp = 1;
    req.lighting.shadows = false;
    if !periodic {
        req.patch.set("periodic", "false").unwrap();
        req.crop = 0.1;
    }
    let s = author(&req, None).unwrap().slabs.remove(0);
    s.prepare();
    s
}

/// A tiny front-lit fur edge field (thesis 4.4).
pub fn tiny_edge() -> Slab {
    let mut req = AuthorRequest::new(PatchKind::named("fur-edge").unwrap());
    req.counts = Counts::new(32, 16, 4, 4);
    req.spp = 1;
    req.lighting.shadows = false;
    let s = author(&req, None).unwrap().slabs.remove(0);
    s.prepare();
    s
}

/// The demo's view of the teapot and one from low behind, `fov` degrees wide.
pub fn teapot_views(width: u32, height: u32, fov: f32) -> [Camera; 2] {
    [
        (Vec3::new(5.0, 4.5, 8.5), Vec3::new(0.2, 1.3, 0.0)),
        (Vec3::new(3.0, 0.5, -6.5), Vec3::new(0.0, 1.2, 0.0)),
    ]
    .map(|(eye, look_at)| Camera {
        eye,
        look_at,
        up: Vec3::Y,
        fov_deg: fov,
        width,
        height,
    })
}
