//! Dynamic light fields (thesis 3.2): displacement fields and animated views.

use lumitex::animate::config::{parse_warps, warp_from_flags};
use lumitex::animate::{
    render_dynamic, Axis, Bezier, DisplacementField, Keyed, Motion, Periodic, Repulse,
    RepulsePoint, TurbulentWarp, Vortex, VortexField,
};
use lumitex::demo::demo_field;
use lumitex::glam::{Vec2, Vec3, Vec4};
use lumitex::lightfield::{Camera, Counts, Filter, LightField, Viewer};
use std::path::Path;

fn all_kinds(amplitude: f32) -> Vec<(String, Box<dyn DisplacementField>)> {
    let mut v: Vec<(String, Box<dyn DisplacementField>)> =
        ["turbulence", "wind", "spline", "slider", "repulse"]
            .iter()
            .map(|k| {
                (
                    k.to_string(),
                    warp_from_flags(k, Some(amplitude), None, &[])
                        .unwrap()
                        .field
                        .0
                        .remove(0),
                )
            })
            .collect();
    let keyed = parse_warps(
        Path::new("k.toml"),
        &format!(
            r#"
[[warp]]
kind = "spline"
amplitude = {amplitude}
interpolation = "smooth"
keys = [ {{ time = 0.0, points = [0.0, 0.3, -0.2, 0.0] }}, {{ time = 1.0, points = [0.1, -0.4, 0.5, 0.0] }} ]
[[warp]]
kind = "repulse"
amplitude = {amplitude}
[[warp.point]]
position = [0.3, 0.6]
strength = 0.01
axis = "t"
keys = [ {{ time = 0.0, position = [0.3, 0.6] }}, {{ time = 2.0, position = [0.7, 0.4], strength = -0.02 }} ]
"#
        ),
    )
    .unwrap();
    v.push(("keyed spline + repulse".into(), Box::new(keyed.field)));
    v
}

fn field() -> LightField {
    demo_field(Counts::new(48, 48, 8, 8)).unwrap()
}

fn camera() -> Camera {
    Camera {
        eye: Vec3::new(0.3, -0.6, 2.6),
        look_at: Vec3::new(0.0, 0.0, 0.2),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 96,
        height: 80,
    }
}

#[test]
fn zero_amplitude_gives_frames_bit_identical_to_the_static_view() {
    let lf = field();
    let viewer = Viewer::new(&lf);
    let stat = viewer
        .render(&camera(), Filter::Quadrilinear, Vec4::ZERO)
        .unwrap();
    for (name, f) in all_kinds(0.0) {
        for exact in [false, true] {
            let m = Motion {
                field: Some(f.as_ref()),
                vortex: None,
                exact,
            };
            let dynm = render_dynamic(
                &viewer,
                &camera(),
                Filter::Quadrilinear,
                Vec4::ZERO,
                &m,
                1.3,
            )
            .unwrap();
            assert!(
                stat.pixels() == dynm.pixels(),
                "{name} (exact {exact}) at zero amplitude changed the view"
            );
        }
    }
    let still = VortexField {
        vortices: vec![Vortex {
            centre: Keyed::constant(Vec2::ZERO),
            strength: Keyed::constant(0.0),
            radius: 0.3,
        }],
    };
    let m = Motion {
        field: None,
        vortex: Some(&still),
        exact: false,
    };
    assert!(
        render_dynamic(
            &viewer,
            &camera(),
            Filter::Quadrilinear,
            Vec4::ZERO,
            &m,
            0.0
        )
        .unwrap()
        .pixels()
            == stat.pixels()
    );
}

#[test]
fn nonzero_fields_move_the_view() {
    let lf = field();
    let viewer = Viewer::new(&lf);
    let stat = viewer
        .render(&camera(), Filter::Quadrilinear, Vec4::ZERO)
        .unwrap();
    for (name, f) in all_kinds(1.0) {
        let m = Motion {
            field: Some(f.as_ref()),
            vortex: None,
            exact: false,
        };
        let d = render_dynamic(
            &viewer,
            &camera(),
            Filter::Quadrilinear,
            Vec4::ZERO,
            &m,
            0.7,
        )
        .unwrap();
        let changed = stat
            .pixels()
            .iter()
            .zip(d.pixels())
            .filter(|(a, b)| (**a - **b).abs().max_element() > 1e-3)
            .count();
        assert!(changed > 50, "{name}: only {changed} pixels changed");
    }
}

#[test]
fn every_field_stays_within_its_bound() {
    for (name, f) in all_kinds(0.8) {
        let b = f.bound();
        assert!(b > 0.0 && b.is_finite(), "{name}: bound {b}");
        let mut max: f32 = 0.0;
        for i in 0..4000 {
            let (x, y, t) = (
                (i % 63) as f32 / 62.0,
                (i % 59) as f32 / 58.0,
                i as f32 * 0.0031,
            );
            let d = f.displace(x, y, t);
            assert!(d.is_finite(), "{name}: {d} at {x},{y},{t}");
            max = max.max(d.abs().max_element());
        }
        assert!(max <= b * (1.0 + 1e-5), "{name}: {max} > bound {b}");
        assert!(
            max > 0.05 * b,
            "{name}: field nearly zero ({max} of bound {b})"
        );
    }
}

#[test]
fn warps_are_continuous_in_time_and_deterministic() {
    let a = all_kinds(0.5);
    let b = all_kinds(0.5);
    for ((name, f), (_, g)) in a.iter().zip(&b) {
        for i in 0..500 {
            let (x, y, t) = (
                (i % 23) as f32 / 22.0,
                (i % 19) as f32 / 18.0,
                i as f32 * 0.013,
            );
            let d0 = f.displace(x, y, t);
            assert_eq!(d0, g.displace(x, y, t), "{name} not deterministic");
            let step = (f.displace(x, y, t + 1e-3) - d0).abs().max_element();
            assert!(
                step < 0.01 * f.bound().max(1e-3) + 1e-5,
                "{name}: jump {step} over 1 ms at {x},{y},{t}"
            );
        }
    }
    let other = warp_from_flags("turbulence", Some(0.5), None, &["seed=2".into()]).unwrap();
    assert_ne!(
        other.field.displace(0.3, 0.3, 0.0),
        a[0].1.displace(0.3, 0.3, 0.0),
        "seed has no effect"
    );
}

#[test]
fn bezier_hits_end_points_and_stays_in_the_convex_hull() {
    for levels in [
        vec![0.2, -0.7],
        vec![0.0, 1.0, -1.0, 0.5],
        vec![0.3, 0.9, -0.4, 0.2, -0.8, 0.1],
    ] {
        let b = Bezier::constant(&levels).unwrap();
        assert!((b.at(0.0, 0.0) - levels[0]).abs() < 1e-6);
        assert!((b.at(1.0, 0.0) - levels[levels.len() - 1]).abs() < 1e-6);
        let (lo, hi) = levels
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        for i in 0..=200 {
            let v = b.at(i as f32 / 200.0, 0.0);
            assert!(v >= lo - 1e-6 && v <= hi + 1e-6, "{v} outside [{lo}, {hi}]");
        }
    }
    // Keyframed control points: the curve at a key time is that key's curve.
    let b = Bezier::new(vec![
        Keyed::constant(0.0),
        Keyed::new(vec![(0.0, 0.0), (2.0, 1.0)], Default::default()).unwrap(),
        Keyed::constant(0.0),
    ])
    .unwrap();
    assert_eq!(b.at(0.5, 0.0), 0.0);
    assert!((b.at(0.5, 2.0) - 0.5).abs() < 1e-6);
    assert!((b.at(0.5, 1.0) - 0.25).abs() < 1e-6);
}

/// De Casteljau's O(n²) evaluation, the reference the O(n) Bernstein sum is held to.
fn de_casteljau(levels: &[f32], d: f32) -> f64 {
    let mut p: Vec<f64> = levels.iter().map(|&x| f64::from(x)).collect();
    for r in (1..p.len()).rev() {
        for i in 0..r {
            p[i] += (p[i + 1] - p[i]) * f64::from(d);
        }
    }
    p[0]
}

#[test]
fn bezier_of_any_degree_matches_de_casteljau_and_keeps_linear_precision() {
    let mut rng = 12345u64;
    let mut next = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((rng >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    };
    for n in [1usize, 2, 3, 7, 20, 60, 200] {
        let levels: Vec<f32> = (0..=n).map(|_| next()).collect();
        let b = Bezier::constant(&levels).unwrap();
        for i in 0..=64 {
            let d = i as f32 / 64.0;
            let want = de_casteljau(&levels, d);
            assert!(
                (f64::from(b.at(d, 0.0)) - want).abs() < 2e-5,
                "degree {n} at {d}: {} vs {want}",
                b.at(d, 0.0)
            );
        }
        assert_eq!(b.at(0.0, 0.0), levels[0]);
        assert_eq!(b.at(1.0, 0.0), levels[n]);
    }
    // Levels i/n on a curve of degree 4000 (where binomials overflow and dⁿ underflows):
    // Bernstein polynomials reproduce linear functions, so M(d) = d.
    let n = 4000;
    let b = Bezier::constant(&(0..=n).map(|i| i as f32 / n as f32).collect::<Vec<_>>()).unwrap();
    for i in 0..=100 {
        let d = i as f32 / 100.0;
        assert!((b.at(d, 0.0) - d).abs() < 1e-4, "{} at {d}", b.at(d, 0.0));
    }
}

fn one_point(axis: Axis, k: f32) -> Repulse {
    Repulse {
        amplitude: 1.0,
        points: vec![RepulsePoint {
            position: Keyed::constant(Vec2::new(0.5, 0.5)),
            strength: Keyed::constant(k),
            axis,
        }],
        core: 0.02,
    }
}

#[test]
fn repulse_pushes_away_falls_with_distance_and_is_finite_at_the_core() {
    let f = one_point(Axis::S, 0.01);
    // Away from the point along s, on both sides; exactly the thesis formula outside the core.
    for (x, y) in [(0.7, 0.5), (0.3, 0.6), (0.9, 0.1), (0.1, 0.9)] {
        let d = f.displace(x, y, 0.0);
        let along = x - 0.5f32;
        assert!(
            d.x.signum() == along.signum() && d.y == 0.0,
            "{d} at {x},{y}"
        );
        let dist = ((x - 0.5f32).powi(2) + (y - 0.5f32).powi(2)).sqrt();
        assert!((d.x.abs() - 0.01 / dist).abs() < 1e-6);
    }
    // Falls with distance.
    let near = f.displace(0.55, 0.5, 0.0).x;
    let far = f.displace(0.8, 0.5, 0.0).x;
    assert!(near > far && far > 0.0);
    // Finite (and bounded by k/core) at the point and on its axis, continuous across it.
    for (x, y) in [(0.5, 0.5), (0.5, 0.9), (0.5 + 1e-7, 0.5)] {
        let d = f.displace(x, y, 0.0);
        assert!(
            d.is_finite() && d.x.abs() <= 0.01 / 0.02 + 1e-6,
            "{d} at {x},{y}"
        );
    }
    assert_eq!(f.displace(0.5, 0.8, 0.0).x, 0.0);
    assert!((f.displace(0.5 + 1e-4, 0.8, 0.0).x - f.displace(0.5 - 1e-4, 0.8, 0.0).x).abs() < 1e-3);
    // Negative strength pulls; the t axis pushes t.
    assert!(one_point(Axis::S, -0.01).displace(0.7, 0.5, 0.0).x < 0.0);
    let t = one_point(Axis::T, 0.01).displace(0.5, 0.2, 0.0);
    assert!(t.y < 0.0 && t.x == 0.0);
}

#[test]
fn a_periodic_field_matches_across_x_0_and_x_1() {
    let f = Periodic {
        inner: TurbulentWarp::new(0.4, 5.0, 1.0, 9),
        period_x: Some(1.0),
        period_y: Some(1.0),
    };
    let plain = TurbulentWarp::new(0.4, 5.0, 1.0, 9);
    let mut seam_differs = false;
    for i in 0..100 {
        let y = i as f32 / 99.0;
        let t = i as f32 * 0.1;
        assert!((f.displace(0.0, y, t) - f.displace(1.0, y, t)).length() < 1e-5);
        assert!((f.displace(y, 0.0, t) - f.displace(y, 1.0, t)).length() < 1e-5);
        assert!((f.displace(1.0 - 1e-4, y, t) - f.displace(1e-4, y, t)).length() < 1e-3);
        assert!((f.displace(2.3, y, t) - f.displace(0.3, y, t)).length() < 1e-5);
        seam_differs |= (plain.displace(0.0, y, t) - plain.displace(1.0, y, t)).length() > 1e-2;
    }
    assert!(
        seam_differs,
        "the inner field was already periodic: the test proves nothing"
    );
}

#[test]
fn grid_evaluation_matches_exact_evaluation_closely() {
    let lf = field();
    let viewer = Viewer::new(&lf);
    let w = warp_from_flags("wind", Some(0.3), None, &[]).unwrap();
    let render = |exact| {
        render_dynamic(
            &viewer,
            &camera(),
            Filter::Quadrilinear,
            Vec4::ZERO,
            &Motion {
                field: Some(&w.field),
                vortex: None,
                exact,
            },
            0.8,
        )
        .unwrap()
    };
    let (g, e) = (render(false), render(true));
    let diff: f32 = g
        .pixels()
        .iter()
        .zip(e.pixels())
        .map(|(a, b)| (*a - *b).abs().max_element())
        .sum::<f32>()
        / g.pixels().len() as f32;
    assert!(diff < 2e-3, "mean |grid - exact| = {diff}");
}

#[test]
fn animated_views_are_bit_identical_on_one_and_two_threads() {
    let lf = field();
    let w = parse_warps(Path::new("w.toml"), "[[warp]]\nkind = \"wind\"\namplitude = 0.2\n[[vortex]]\ncentre = [0.5, 0.5]\nstrength = 1.0\nradius = 0.3\n").unwrap();
    let render = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let viewer = Viewer::new(&lf);
                let m = Motion {
                    field: Some(&w.field),
                    vortex: Some(&w.vortex),
                    exact: false,
                };
                render_dynamic(
                    &viewer,
                    &camera(),
                    Filter::Quadrilinear,
                    Vec4::ZERO,
                    &m,
                    2.0,
                )
                .unwrap()
                .to_rgba8()
            })
    };
    assert_eq!(render(1), render(2));
}

#[test]
fn vortex_rotates_view_vectors_about_the_normal() {
    let lf = field();
    let viewer = Viewer::new(&lf);
    let stat = viewer
        .render(&camera(), Filter::Quadrilinear, Vec4::ZERO)
        .unwrap();
    let v = VortexField {
        vortices: vec![Vortex {
            centre: Keyed::constant(Vec2::new(0.5, 0.5)),
            strength: Keyed::constant(1.2),
            radius: 0.2,
        }],
    };
    let m = Motion {
        field: None,
        vortex: Some(&v),
        exact: false,
    };
    let d = render_dynamic(
        &viewer,
        &camera(),
        Filter::Quadrilinear,
        Vec4::ZERO,
        &m,
        0.0,
    )
    .unwrap();
    // Changes near the vortex centre (the image centre looks at UV (0.5, 0.5)), not far away.
    let diff = |x: u32, y: u32| (stat.get(x, y) - d.get(x, y)).abs().max_element();
    let centre: f32 = (30..60)
        .flat_map(|x| (30..50).map(move |y| (x, y)))
        .map(|(x, y)| diff(x, y))
        .sum();
    assert!(centre > 0.5, "vortex did not change the centre: {centre}");
}

#[test]
fn example_warp_files_parse_and_move() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/warps");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let w = lumitex::animate::config::load_warps(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!w.is_empty(), "{}", p.display());
            let moves = (0..40)
                .any(|i| w.field.displace(i as f32 / 39.0, 0.4, 2.0).length() > 1e-4)
                || !w.vortex.vortices.is_empty();
            assert!(moves, "{} does not move anything", p.display());
            n += 1;
        }
    }
    assert!(n >= 6, "only {n} example warp files");
}

#[test]
fn every_kind_loops_exactly_when_asked() {
    use lumitex::animate::config::{parse_warps_looped, warp_from_flags_looped};
    // Issue 11.4: `loop = SECONDS` (or `loop = true`: the animation's length) makes any
    // warp periodic in time, exactly, so an animation of one period loops seamlessly.
    for kind in ["turbulence", "wind", "spline", "slider", "repulse"] {
        let set = ["loop=1.5".to_string(), "speed=0.7".to_string()];
        let set: &[String] = if matches!(kind, "turbulence" | "wind") {
            &set
        } else {
            &set[..1]
        };
        let looped = warp_from_flags_looped(kind, Some(0.2), None, set, None).unwrap();
        let plain = warp_from_flags(kind, Some(0.2), None, &set[1..]).unwrap();
        for &(x, y) in &[(0.3f32, 0.7f32), (2.5, 1.25), (-0.4, 3.0)] {
            for &t in &[0.0f32, 0.4, 1.1, 1.49] {
                let a = looped.field.displace(x, y, t);
                let b = looped.field.displace(x, y, t + 1.5);
                let c = looped.field.displace(x, y, t + 3.0);
                assert!(
                    (a - b).length() < 1e-5 && (a - c).length() < 1e-5,
                    "{kind} at {t}"
                );
            }
            // At the loop's start it is the field itself.
            let d = looped.field.displace(x, y, 0.0) - plain.field.displace(x, y, 0.0);
            assert!(d.length() < 1e-6, "{kind}: {d}");
        }
    }
    // The wind as asked for in time, looped over a 2 s animation: its loop point is as
    // smooth as a step of one frame (1/24 s), and the unlooped wind's is not.
    let text = "[[warp]]\nkind = \"wind\"\namplitude = 0.5\nspeed = 0.5\nfrequency = 0.8\nrise = 1.2\nloop = true\n";
    let looped = parse_warps_looped(Path::new("w.toml"), text, Some(2.0)).unwrap();
    let plain = parse_warps(Path::new("w.toml"), &text.replace("loop = true\n", "")).unwrap();
    let step = |f: &dyn DisplacementField, t0: f32, t1: f32| {
        (0..64)
            .map(|i| {
                let (x, y) = ((i % 8) as f32 * 0.9, (i / 8) as f32 * 0.7);
                (f.displace(x, y, t0) - f.displace(x, y, t1)).length()
            })
            .sum::<f32>()
    };
    let dt = 1.0 / 24.0;
    let frame = step(&looped.field, 1.0, 1.0 + dt);
    assert!(step(&looped.field, 2.0 - dt, 0.0) < 2.0 * frame);
    assert!(step(&plain.field, 2.0 - dt, 0.0) > 5.0 * step(&plain.field, 1.0, 1.0 + dt));
    // loop = true needs a length; a bad value is named.
    let e = parse_warps(Path::new("w.toml"), text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("warp[0].loop") && e.contains("loop = SECONDS"),
        "{e}"
    );
    for bad in ["loop = -1", "loop = 0", "loop = \"yes\""] {
        let e = parse_warps(
            Path::new("w.toml"),
            &format!("[[warp]]\nkind = \"wind\"\n{bad}\n"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("warp[0].loop") && e.contains("positive period"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn the_demo_wind_loops_over_its_48_frames() {
    // `lumitex demo`'s scene asks for loop = true: its wind at frame 48 (= 0 of the next
    // loop) is the wind at frame 0, so demo.gif loops without a jump.
    let s = lumitex::demo::builtin("teapot").unwrap().scene().unwrap();
    let length = (s.output.frames.end - s.output.frames.start) as f32 / s.output.fps;
    assert!((length - 2.0).abs() < 1e-6);
    let f = &s.warps.field;
    assert!(!f.0.is_empty());
    let mut moved = 0.0;
    for i in 0..32 {
        let (x, y) = ((i % 8) as f32, (i / 8) as f32 * 1.5);
        assert!((f.displace(x, y, 0.0) - f.displace(x, y, length)).length() < 1e-5);
        moved += (f.displace(x, y, 0.0) - f.displace(x, y, 0.5 * length)).length();
    }
    // And it moves: half a loop apart the tilt differs by a good part of its bound.
    assert!(moved / 32.0 > 0.2 * f.bound(), "{}", moved / 32.0);
}

/// A constant (ds, dt): the same displacement everywhere and always.
#[derive(Debug)]
struct Constant(Vec2);

impl DisplacementField for Constant {
    fn displace(&self, _: f32, _: f32, _: f32) -> Vec2 {
        self.0
    }
    fn bound(&self) -> f32 {
        self.0.abs().max_element()
    }
    fn feature_size(&self) -> f32 {
        1.0
    }
}

/// Thesis 3.2 on a hemisphere-of-directions field, end to end: a view warped by a
/// constant ds reads, at every pixel, the light of the view the named ST plane's
/// displacement gives (`Plane::displaced`) — the field here is each camera's own
/// (s, t) as red and green, so a pixel shows the coordinates it read.
#[test]
fn a_warped_hemisphere_field_reads_the_views_its_st_plane_moves_to() {
    use lumitex::author::capture::hemisphere_texture_geometry;
    use lumitex::lightfield::Slab;
    let g = hemisphere_texture_geometry(0.4, 0.5);
    let c = Counts::new(4, 4, 64, 64);
    let mut samples = vec![[0u8; 4]; c.len()];
    for (i, px) in samples.iter_mut().enumerate() {
        let cam = i / (4 * 4);
        let (s, t) = (cam % 64, cam / 64);
        *px = [(s * 4) as u8, (t * 4) as u8, 0, 255];
    }
    let lf = LightField::new(vec![Slab::from_samples(g, c, samples).unwrap()]);
    let viewer = Viewer::new(&lf);
    let cam = Camera {
        eye: Vec3::new(0.7, 0.2, 1.2),
        look_at: Vec3::new(0.5, 0.5, 0.0),
        up: Vec3::Y,
        fov_deg: 30.0,
        width: 24,
        height: 24,
    };
    let ds = Vec2::new(0.06, -0.04);
    let field = Constant(ds);
    let m = Motion {
        field: Some(&field),
        vortex: None,
        exact: true,
    };
    let frame = render_dynamic(&viewer, &cam, Filter::Nearest, Vec4::ZERO, &m, 0.0).unwrap();
    let rays = cam.rays().unwrap();
    let (mut checked, mut moved) = (0, 0);
    for y in 0..24 {
        for x in 0..24 {
            let Some(at) = viewer.locate(&rays.ray(x, y)) else {
                continue;
            };
            let (s, t) = g.st.displaced(at.s, at.t, ds);
            let want = lf.slabs[0].sample(at.u, at.v, s, t, Filter::Nearest);
            let got = frame.pixels()[(y * 24 + x) as usize];
            assert!(
                (got - want).abs().max_element() < 1e-6,
                "pixel ({x}, {y}): {got} against {want}"
            );
            let plain = lf.slabs[0].sample(at.u, at.v, at.s + ds.x, at.t + ds.y, Filter::Nearest);
            moved += usize::from((plain - want).abs().max_element() > 1e-3);
            checked += 1;
        }
    }
    assert!(checked > 400, "{checked} pixels on the field");
    // The plane's displacement is not ds added to the concentric map's coordinates.
    assert!(
        moved > checked / 4,
        "{moved} of {checked} differ from (s, t) + ds"
    );
}
