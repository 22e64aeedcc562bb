//! Displacement-field benchmarks (divan): nanoseconds per evaluation of each kind, the
//! per-frame grid, and a 500×500 animated view against the static view of the same light
//! field. Run: `cargo bench -p lumitex --bench animate`; compare ratios within one run.

use std::sync::OnceLock;

use divan::counter::ItemsCount;
use divan::Bencher;
use lumitex::animate::config::{warp_from_flags, Warps};
use lumitex::animate::grid::FieldGrid;
use lumitex::animate::{render_dynamic, DisplacementField, Motion};
use lumitex::demo::demo_field;
use lumitex::glam::{Vec2, Vec3, Vec4};
use lumitex::lightfield::{Camera, Counts, Filter, LightField, Viewer};

fn main() {
    divan::main();
}

const KINDS: [&str; 5] = ["turbulence", "wind", "spline", "slider", "repulse"];

fn warp(kind: &str) -> Warps {
    warp_from_flags(kind, Some(0.2), None, &[]).expect("warp")
}

#[divan::bench(args = KINDS)]
fn field_eval(b: Bencher, kind: &str) {
    let w = warp(kind);
    let pts: Vec<(f32, f32)> = (0..4096)
        .map(|i| ((i % 64) as f32 / 63.0, (i / 64) as f32 / 63.0))
        .collect();
    b.counter(ItemsCount::new(pts.len())).bench(|| {
        pts.iter().fold(Vec2::ZERO, |acc, &(x, y)| {
            acc + w.field.displace(x, y, 0.37)
        })
    });
}

/// One Bezier evaluation against its degree: linear in the control points (it was
/// quadratic, de Casteljau's); compare ns per point across the arguments.
#[divan::bench(args = [4, 64, 1000, 4000])]
fn bezier_eval(b: Bencher, n: usize) {
    let levels: Vec<f32> = (0..n).map(|i| (i % 7) as f32 / 7.0).collect();
    let curve = lumitex::animate::Bezier::constant(&levels).expect("curve");
    b.counter(ItemsCount::new(n))
        .bench(|| (0..16).fold(0.0, |acc, i| acc + curve.at(i as f32 / 15.0, 0.0)));
}

#[divan::bench(args = KINDS)]
fn field_grid_per_frame(b: Bencher, kind: &str) {
    let w = warp(kind);
    b.bench(|| FieldGrid::sample(&w.field, Vec2::ZERO, Vec2::ONE, 0.37));
}

fn lf() -> &'static LightField {
    static F: OnceLock<LightField> = OnceLock::new();
    F.get_or_init(|| demo_field(Counts::new(256, 256, 32, 32)).expect("capture"))
}

fn camera() -> Camera {
    Camera {
        eye: Vec3::new(0.4, -0.6, 2.6),
        look_at: Vec3::new(0.0, 0.0, 0.2),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 500,
        height: 500,
    }
}

#[divan::bench]
fn view_500_static(b: Bencher) {
    let viewer = Viewer::new(lf());
    b.bench(|| {
        viewer
            .render(&camera(), Filter::Quadrilinear, Vec4::ZERO)
            .expect("render")
    });
}

#[divan::bench(args = ["turbulence", "wind", "repulse"])]
fn view_500_animated(b: Bencher, kind: &str) {
    let viewer = Viewer::new(lf());
    let w = warp(kind);
    let m = Motion {
        field: Some(&w.field),
        vortex: None,
        exact: false,
    };
    b.bench(|| {
        render_dynamic(
            &viewer,
            &camera(),
            Filter::Quadrilinear,
            Vec4::ZERO,
            &m,
            0.37,
        )
        .expect("render")
    });
}
