//! Light texture tiling (thesis 4.1) against plain 2D texture mapping.

use lumitex::author::capture::{capture_slab_aa, texture_geometry};
use lumitex::glam::{Vec2, Vec3};
use lumitex::lightfield::{Camera, Counts, Filter};
use lumitex::texture::LightTexture;
use lumitex::trace::shade::analytic_texture;
use lumitex::trace::{Colour, Material, SceneBuilder, Shape};

mod common;
use common::{teapot_views, tiny_edge, tiny_fur};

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
            let tr = tex.map(r.dir, dpdu, dpdv, n, o, 1.0).unwrap();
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
                1.0,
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

// ---- Light textures on surfaces, with grafted silhouettes (thesis 4.2, 4.4) ----

use lumitex::author::capture::edge_geometry;
use lumitex::lightfield::Slab;
use lumitex::surface::{ScaleMap, Surface};
use lumitex::texture::{FrameStats, Graft, MuMode, MvMode, TextureRender};

/// A white distant light towards `d`.
fn distant(d: Vec3) -> lumitex::trace::Light {
    lumitex::trace::Light::Distant {
        to_light: d.normalize(),
        colour: Vec3::ONE,
    }
}

/// A slab of one opaque colour (sRGB bytes) with the given geometry.
fn constant_slab(g: lumitex::lightfield::SlabGeometry, rgb: [u8; 3]) -> Slab {
    let mut s = Slab::new(g, Counts::new(4, 4, 4, 4)).unwrap();
    for px in s.samples_mut() {
        *px = [rgb[0], rgb[1], rgb[2], 255];
    }
    s.prepare();
    s
}

/// The furry teapot with grafted silhouettes (8×6 tiles, front-lit edge field alone,
/// M_u `sum:8,6`, M_v height), as several tests render it.
fn furry_teapot<'a>(
    fur: &'a Slab,
    teapot: &'a Surface,
    shell: &'a lumitex::surface::Shell,
    edge: &'a Slab,
) -> TextureRender<'a> {
    render(
        fur,
        teapot,
        Vec2::new(8.0, 6.0),
        Some(Graft {
            shell,
            front: edge,
            back: None,
            relit: None,
            mu: MuMode::Sum(8.0, 6.0),
            mv: MvMode::Height,
        }),
    )
}

fn render<'a>(
    slab: &'a Slab,
    surface: &'a Surface,
    tiles: Vec2,
    graft: Option<Graft<'a>>,
) -> TextureRender<'a> {
    TextureRender {
        slab,
        texture: LightTexture::new(slab, tiles).unwrap(),
        surface,
        filter: Filter::Quadrilinear,
        relit: None,
        base: Vec3::new(0.0, 0.0, 1.0),
        lights: vec![lumitex::trace::Light::Distant {
            to_light: Vec3::new(0.3, 0.8, 0.5).normalize(),
            colour: Vec3::ONE,
        }],
        ambient: 1.0,
        shadows: true,
        background: lumitex::glam::Vec4::ZERO,
        field: None,
        vortex: None,
        time: 0.0,
        graft,
        seam_width: 0.0,
        untextured: false,
        measure_seams: false,
        show_classes: false,
        placement: Default::default(),
        bvh_only: false,
        exact_silhouettes: false,
        refine_px: lumitex::texture::render::REFINE_PX,
        lod: lumitex::texture::Lod::On,
        reuse: None,
    }
}

#[test]
fn sphere_silhouette_band_has_the_analytic_width_and_classes_stay_in_place() {
    // Unit sphere seen from distance D: the inner disc's image radius is
    // tan(asin(1/D))/tan(fov/2)·W/2, the shell's the same with 1 + d. A green light
    // texture and a red edge field: every green pixel must lie in the inner disc, every
    // red one in the annulus, and the counts must match the analytic areas.
    let sphere = Surface::named("sphere").unwrap();
    let d = 0.25;
    let shell = sphere.shell(d, ScaleMap::Constant).unwrap();
    let green = constant_slab(texture_geometry(1.0, 0.5), [0, 255, 0]);
    let red = constant_slab(edge_geometry(0.2, 1.0, 0.25), [255, 0, 0]);
    let (w, dist, fov) = (240u32, 6.0f32, 40.0f32);
    let cam = Camera {
        eye: Vec3::new(0.0, 0.0, dist),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        fov_deg: fov,
        width: w,
        height: w,
    };
    let px_radius =
        |r: f32| (r / dist).asin().tan() / (fov.to_radians() / 2.0).tan() * w as f32 / 2.0;
    let (ri, re) = (px_radius(1.0), px_radius(1.0 + d));
    let graft = Graft {
        shell: &shell,
        front: &red,
        back: None,
        relit: None,
        mu: MuMode::Sum(4.0, 2.0),
        mv: MvMode::Height,
    };
    let (frame, stats) = render(&green, &sphere, Vec2::new(4.0, 2.0), Some(graft))
        .render_with_stats(&cam)
        .unwrap();
    let (mut bad_green, mut bad_red) = (0, 0);
    for y in 0..w {
        for x in 0..w {
            let c = frame.get(x, y);
            let r = Vec2::new(
                x as f32 + 0.5 - w as f32 / 2.0,
                y as f32 + 0.5 - w as f32 / 2.0,
            )
            .length();
            if c.y > 0.5 && r > ri + 1.0 {
                bad_green += 1;
            }
            if c.x > 0.5 && !(ri - 1.0..re + 1.0).contains(&r) {
                bad_red += 1;
            }
        }
    }
    assert_eq!(bad_green, 0, "regular pixels outside the inner disc");
    assert_eq!(bad_red, 0, "silhouette pixels outside the shell's annulus");
    let pi = std::f32::consts::PI;
    let want_regular = pi * ri * ri;
    let want_band = pi * (re * re - ri * ri);
    assert!(
        (stats.regular as f32 - want_regular).abs() < 0.02 * want_regular,
        "{} regular vs {want_regular}",
        stats.regular
    );
    assert!(
        (stats.silhouette as f32 - want_band).abs() < 0.03 * want_band,
        "{} silhouette vs {want_band}",
        stats.silhouette
    );
    // Along the middle row the band is re − ri pixels wide on each side.
    let row: Vec<bool> = (0..w).map(|x| frame.get(x, w / 2).x > 0.5).collect();
    let left = row[..(w / 2) as usize].iter().filter(|&&b| b).count() as f32;
    assert!(
        (left - (re - ri)).abs() <= 1.5,
        "band {left} px vs {}",
        re - ri
    );
    assert_eq!(
        stats.regular + stats.silhouette + stats.background,
        (w * w) as u64
    );
}

#[test]
fn furry_teapot_with_silhouettes_and_wind_is_identical_on_1_and_2_threads() {
    let fur = tiny_fur(true, 24);
    let edge = tiny_edge();
    let teapot = Surface::teapot();
    let shell = teapot.shell(0.2, ScaleMap::Constant).unwrap();
    let wind =
        lumitex::animate::config::warp_from_flags("wind", Some(0.1), Some(0.5), &[]).unwrap();
    let cam = Camera {
        eye: Vec3::new(5.0, 4.5, 8.5),
        look_at: Vec3::new(0.2, 1.3, 0.0),
        up: Vec3::Y,
        fov_deg: 36.0,
        width: 96,
        height: 72,
    };
    let go = |threads: usize| -> (Vec<lumitex::glam::Vec4>, FrameStats) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut r = furry_teapot(&fur, &teapot, &shell, &edge);
            r.field = Some(&wind.field);
            r.time = 0.7;
            let (f, s) = r.render_with_stats(&cam).unwrap();
            (f.pixels().to_vec(), s)
        })
    };
    let (a, sa) = go(1);
    let (b, sb) = go(2);
    assert!(a.iter().all(|p| p.is_finite()), "NaN in the frame");
    assert!(sa.silhouette > 100 && sa.regular > 1000, "{sa:?}");
    assert_eq!((sa.regular, sa.silhouette), (sb.regular, sb.silhouette));
    assert!(a == b, "1 and 2 threads differ");
}

#[test]
fn seams_are_invisible_with_a_periodic_patch_and_filtering_lowers_a_cropped_ones() {
    // A plane seen from above with 3×3 tiles (thesis Fig 4.2's set-up, flat): the
    // across-seam / inside-tile colour difference ratio.
    let plane = Surface::named("plane").unwrap();
    let cam = Camera {
        eye: Vec3::new(0.05, 2.6, 0.1),
        look_at: Vec3::ZERO,
        up: Vec3::NEG_Z,
        fov_deg: 40.0,
        width: 180,
        height: 180,
    };
    let ratio = |slab: &Slab, width: f32| {
        let mut r = render(slab, &plane, Vec2::new(3.0, 3.0), None);
        r.seam_width = width;
        r.measure_seams = true;
        r.render_with_stats(&cam).unwrap().1.seam_ratio.unwrap()
    };
    let periodic = tiny_fur(true, 48);
    let cut = tiny_fur(false, 48);
    let (p, c, cf) = (ratio(&periodic, 0.0), ratio(&cut, 0.0), ratio(&cut, 0.08));
    eprintln!("seam ratio: periodic {p:.3}, cropped {c:.3}, cropped + filter 0.08 {cf:.3}");
    assert!(p < 1.2, "periodic patch: seam ratio {p}");
    assert!(
        c > p + 0.1,
        "a non-periodic patch should show seams: {c} vs {p}"
    );
    assert!(
        cf < c - 0.05,
        "filtering should lower the seam ratio: {cf} vs {c}"
    );
}

#[test]
fn a_uv_mesh_renders_like_the_same_built_in_plane() {
    // The built-in plane as an OBJ (4×4 quads, UV = (O_u, O_v)): same frame.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plane.obj");
    let mut obj = String::new();
    let n = 4;
    for j in 0..=n {
        for i in 0..=n {
            let (s, t) = (i as f32 / n as f32, j as f32 / n as f32);
            obj += &format!("v {} 0 {}\nvt {s} {t}\n", 2.0 * s - 1.0, 1.0 - 2.0 * t);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let (b, c, d) = (a + 1, a + n + 2, a + n + 1);
            obj += &format!("f {a}/{a} {b}/{b} {c}/{c}\nf {a}/{a} {c}/{c} {d}/{d}\n");
        }
    }
    std::fs::write(&path, obj).unwrap();
    let mesh = Surface::named(path.to_str().unwrap()).unwrap();
    let plane = Surface::named("plane").unwrap();
    let fur = tiny_fur(true, 24);
    let cam = Camera {
        eye: Vec3::new(0.6, 1.8, 2.2),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        fov_deg: 45.0,
        width: 80,
        height: 64,
    };
    let a = render(&fur, &mesh, Vec2::new(2.0, 2.0), None)
        .render(&cam)
        .unwrap();
    let b = render(&fur, &plane, Vec2::new(2.0, 2.0), None)
        .render(&cam)
        .unwrap();
    let diff: f32 = a
        .pixels()
        .iter()
        .zip(b.pixels())
        .map(|(x, y)| (*x - *y).abs().max_element())
        .sum::<f32>()
        / a.pixels().len() as f32;
    assert!(
        diff < 2e-3,
        "mesh vs built-in plane: mean difference {diff}"
    );
    assert!(a.pixels().iter().filter(|p| p.w > 0.5).count() > 2000);
}

#[test]
fn the_back_lit_edge_field_is_used_where_the_light_is_behind_the_silhouette() {
    let sphere = Surface::named("sphere").unwrap();
    let shell = sphere.shell(0.3, ScaleMap::Constant).unwrap();
    let tex = constant_slab(texture_geometry(1.0, 0.5), [0, 255, 0]);
    let front = constant_slab(edge_geometry(0.2, 1.0, 0.25), [255, 0, 0]);
    let back = constant_slab(edge_geometry(0.2, 1.0, 0.25), [0, 0, 255]);
    let cam = Camera {
        eye: Vec3::new(0.0, 0.0, 5.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 64,
        height: 64,
    };
    let silhouette_colour = |to_light: Vec3| {
        let mut r = render(
            &tex,
            &sphere,
            Vec2::new(4.0, 2.0),
            Some(Graft {
                shell: &shell,
                front: &front,
                back: Some(&back),
                relit: None,
                mu: MuMode::U(4.0),
                mv: MvMode::Height,
            }),
        );
        r.lights = vec![distant(to_light)];
        let f = r.render(&cam).unwrap();
        // Sum of red and blue over the frame's silhouette pixels (no green there).
        f.pixels()
            .iter()
            .filter(|p| p.w > 0.5 && p.y < 0.1)
            .fold(Vec3::ZERO, |a, p| a + p.truncate())
    };
    let lit_front = silhouette_colour(Vec3::new(0.2, 0.3, 1.0));
    let lit_back = silhouette_colour(Vec3::new(0.2, 0.3, -1.0));
    assert!(lit_front.x > 50.0 && lit_front.z < 1e-3, "{lit_front}");
    assert!(lit_back.z > 50.0 && lit_back.x < 1e-3, "{lit_back}");
}

#[test]
fn a_vortex_curls_the_texture_and_a_zero_vortex_does_nothing() {
    use lumitex::animate::keyframe::Keyed;
    use lumitex::animate::vortex::{Vortex, VortexField};
    let fur = tiny_fur(true, 24);
    let sphere = Surface::named("sphere").unwrap();
    let cam = Camera {
        eye: Vec3::new(0.0, 0.3, 3.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        fov_deg: 45.0,
        width: 64,
        height: 64,
    };
    let vortex = |strength: f32| VortexField {
        vortices: vec![Vortex {
            centre: Keyed::constant(Vec2::new(2.0, 1.0)),
            strength: Keyed::constant(strength),
            radius: 1.5,
        }],
    };
    let frame = |v: Option<&VortexField>| {
        let mut r = render(&fur, &sphere, Vec2::new(4.0, 2.0), None);
        r.vortex = v.map(|v| v as &dyn lumitex::animate::vortex::ViewRotation);
        r.render(&cam).unwrap().pixels().to_vec()
    };
    let none = frame(None);
    assert!(frame(Some(&vortex(0.0))) == none);
    let curled = frame(Some(&vortex(1.2)));
    let changed = curled
        .iter()
        .zip(&none)
        .filter(|(a, b)| (**a - **b).abs().max_element() > 0.02)
        .count();
    assert!(changed > 200, "only {changed} pixels changed");
}

#[test]
fn a_placed_object_renders_like_the_camera_moved_the_other_way() {
    // Sphere scaled 2×, turned 40° about y and moved: seen from camera C it is the unit
    // sphere seen from the inversely placed camera (light turned alike).
    use lumitex::texture::Placement;
    let fur = tiny_fur(true, 24);
    let sphere = Surface::named("sphere").unwrap();
    let pl = Placement {
        translate: Vec3::new(1.0, -0.5, 0.3),
        scale: 2.0,
        rotate_y: 40f32.to_radians(),
    };
    let eye = Vec3::new(1.5, 1.0, 7.0);
    let look = Vec3::new(1.0, -0.5, 0.3);
    let light = Vec3::new(0.3, 0.8, 0.5);
    let inv = |p: Vec3| {
        let q = (p - pl.translate) / pl.scale;
        let (s, c) = (-pl.rotate_y).sin_cos();
        Vec3::new(c * q.x + s * q.z, q.y, -s * q.x + c * q.z)
    };
    let cam = |eye, look_at| Camera {
        eye,
        look_at,
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 64,
        height: 64,
    };
    let mut placed = render(&fur, &sphere, Vec2::new(4.0, 2.0), None);
    placed.placement = pl;
    placed.lights = vec![distant(light)];
    let a = placed.render(&cam(eye, look)).unwrap();
    let mut plain = render(&fur, &sphere, Vec2::new(4.0, 2.0), None);
    plain.lights = vec![distant(inv(light + pl.translate) * pl.scale)];
    let b = plain.render(&cam(inv(eye), inv(look))).unwrap();
    let diffs: Vec<f32> = a
        .pixels()
        .iter()
        .zip(b.pixels())
        .map(|(x, y)| (*x - *y).abs().max_element())
        .collect();
    let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
    // Rounding may flip a pixel or two on the outline (hit or miss of an edge triangle).
    let off = diffs.iter().filter(|&&d| d > 1e-2).count();
    assert!(mean < 1e-3 && off <= 4, "mean {mean}, {off} pixels differ");
    assert!(a.pixels().iter().filter(|p| p.w > 0.5).count() > 500);
}

#[test]
fn exr_frames_round_trip_linear_values_with_alpha() {
    let mut f = lumitex::frame::Frame::new(5, 3).unwrap();
    for (i, p) in f.pixels_mut().iter_mut().enumerate() {
        let a = (i % 3) as f32 / 2.0;
        *p = lumitex::glam::Vec4::new(0.1 * i as f32 * a, 0.5 * a, 2.5 * a, a);
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.exr");
    lumitex::output::save_exr(&p, &f).unwrap();
    let img = image::open(&p).unwrap().to_rgba32f();
    assert_eq!(img.dimensions(), (5, 3));
    for (i, px) in img.pixels().enumerate() {
        let want = f.pixels()[i];
        let got = lumitex::glam::Vec4::from(px.0);
        assert!(
            (got - want).abs().max_element() < 1e-6,
            "{i}: {got} vs {want}"
        );
    }
}

/// The furry teapot from the demo's side (above) and from low behind, at `width`×`height`.
#[test]
fn screen_space_binning_finds_what_the_bvh_finds() {
    // The furry teapot with silhouettes, from above and from low behind: binned camera rays
    // and BVH traversal classify alike, find the same fur in front of the surface and give
    // the same pixels.
    let fur = tiny_fur(true, 24);
    let edge = tiny_edge();
    let teapot = Surface::teapot();
    let shell = teapot.shell(0.2, ScaleMap::Constant).unwrap();
    let mut fringe = 0;
    for cam in teapot_views(120, 90, 40.0) {
        let go = |bvh_only: bool| {
            let mut r = furry_teapot(&fur, &teapot, &shell, &edge);
            r.bvh_only = bvh_only;
            // Both refined to convergence: the BVH's hits always are; every silhouette
            // ray traced (the BVH path interpolates none).
            r.refine_px = 0.0;
            r.exact_silhouettes = true;
            r.render_with_stats(&cam).unwrap()
        };
        let (a, sa) = go(false);
        let (b, sb) = go(true);
        assert!(sa.regular > 1000 && sa.silhouette > 100, "{sa:?}");
        assert!(
            sa.regular.abs_diff(sb.regular) <= 3
                && sa.silhouette.abs_diff(sb.silhouette) <= 3
                && sa.fringe.abs_diff(sb.fringe) <= 3,
            "{sa:?} vs {sb:?}"
        );
        fringe += sa.fringe;
        let off = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .filter(|(x, y)| (**x - **y).abs().max_element() > 1e-3)
            .count();
        assert!(off <= 6, "{off} pixels differ");
    }
    // Both find the fur crossed in front of the body (the handle's, the spout's: 121
    // pixels over the two views), drawn over it alike.
    assert!(fringe > 50, "{fringe} regular rays with fur in front");
}

#[test]
fn hits_refined_to_an_eighth_of_a_pixel_look_like_converged_ones() {
    // The furry teapot with silhouettes: Newton's method stopped once a binned hit lies
    // within REFINE_PX of its ray against run to convergence. The classes are the same
    // (only the point on the surface moves), the pixels move by a fraction of a texel.
    let fur = tiny_fur(true, 24);
    let edge = tiny_edge();
    let teapot = Surface::teapot();
    let shell = teapot.shell(0.2, ScaleMap::Constant).unwrap();
    let cam = Camera {
        eye: Vec3::new(5.0, 4.5, 8.5),
        look_at: Vec3::new(0.2, 1.3, 0.0),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 160,
        height: 120,
    };
    let go = |refine_px: f32| {
        let mut r = furry_teapot(&fur, &teapot, &shell, &edge);
        r.refine_px = refine_px;
        r.render_with_stats(&cam).unwrap()
    };
    let (exact, se) = go(0.0);
    let (near, sn) = go(lumitex::texture::render::REFINE_PX);
    assert_eq!(
        (se.regular, se.silhouette, se.background),
        (sn.regular, sn.silhouette, sn.background)
    );
    assert!(se.regular > 2000, "{se:?}");
    let d: Vec<f32> = exact
        .pixels()
        .iter()
        .zip(near.pixels())
        .map(|(a, b)| (*a - *b).abs().max_element())
        .collect();
    let moved = d.iter().filter(|&&x| x > 0.0).count();
    let mse = d.iter().map(|x| x * x).sum::<f32>() / se.regular as f32;
    let psnr = -10.0 * mse.log10();
    let worst = d.iter().cloned().fold(0.0, f32::max);
    // The early stop is taken (pixels moved), and costs little: over 50 dB on the
    // surface's pixels, no pixel off by a tenth. Most regular pixels take the curved
    // triangles' points (`surface::curved`), which lie on the ray within a quarter of the
    // tolerance: 52.6 dB and 0.040 at worst, measured; patch refinement stopped at the
    // whole tolerance, as every pixel was before them, gave 46.6 dB and 0.060.
    assert!(moved > 100, "{moved} pixels moved");
    assert!(psnr > 50.0 && worst < 0.1, "{psnr} dB, worst {worst}");
}

#[test]
fn interpolated_silhouettes_look_like_traced_ones() {
    // The furry teapot with silhouettes, from the demo's side and from low behind: half
    // the silhouette rays (a checkerboard) take their neighbours' mean where those agree,
    // against every silhouette ray traced. The classes are the same; only silhouette
    // pixels move, and by little.
    let fur = tiny_fur(true, 24);
    let edge = tiny_edge();
    let teapot = Surface::teapot();
    let shell = teapot.shell(0.2, ScaleMap::Constant).unwrap();
    for cam in teapot_views(400, 300, 40.0) {
        let go = |exact: bool| {
            let mut r = furry_teapot(&fur, &teapot, &shell, &edge);
            r.exact_silhouettes = exact;
            r.render_with_stats(&cam).unwrap()
        };
        let (exact, se) = go(true);
        let (fast, sf) = go(false);
        // The deferred rays read only rays traced before them: the same on one thread.
        let one = on_one_thread(|| go(false).0);
        assert!(
            one.pixels() == fast.pixels(),
            "1 thread and the pool differ"
        );
        assert_eq!(
            (se.regular, se.silhouette, se.background, se.fringe),
            (sf.regular, sf.silhouette, sf.background, sf.fringe)
        );
        assert!(se.silhouette > 1000, "{se:?}");
        let d: Vec<f32> = exact
            .pixels()
            .iter()
            .zip(fast.pixels())
            .map(|(a, b)| (*a - *b).abs().max_element())
            .collect();
        let moved = d.iter().filter(|&&x| x > 0.0).count();
        let mse = d.iter().map(|x| x * x).sum::<f32>() / se.silhouette as f32;
        let psnr = -10.0 * mse.log10();
        let bad = d.iter().filter(|&&x| x > 0.1).count();
        // The interpolation is taken (a fifth of the silhouette pixels or more moved; at
        // 200x150 the silhouette band is too thin for a ray to have silhouette neighbours
        // on both sides, and 6 % moved), the pixels it moves are silhouette pixels, and
        // they move little: measured 41.0 and 44.9 dB over the silhouette pixels (29 % and
        // 30 % of them moved), 9 and 7 by more than a tenth.
        assert!(
            moved * 5 > se.silhouette as usize,
            "{moved} of {} moved",
            se.silhouette
        );
        assert!(moved <= se.silhouette as usize);
        assert!(
            psnr > 35.0 && bad * 50 < se.silhouette as usize,
            "{psnr} dB, {bad} off by > 0.1"
        );
    }
}

/// `f` run on a pool of one thread (against the default pool: determinism).
fn on_one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(f)
}

/// A light texture whose UV texels alternate black and white (the same in every view):
/// its mean is 0.5 in linear light, and any point sample is far from it.
fn checker(n: u32) -> Slab {
    let c = Counts::new(n, n, 4, 4);
    let mut s = Slab::new(texture_geometry(1.0, 0.5), c).unwrap();
    for (i, px) in s.samples_mut().iter_mut().enumerate() {
        let (u, v) = (i as u32 % n, (i as u32 / n) % n);
        let on = (u + v) % 2 == 0;
        *px = if on {
            [255, 255, 255, 255]
        } else {
            [0, 0, 0, 255]
        };
    }
    s.prepare();
    s
}

/// The plane seen from above.
fn above(height: f32, size: u32) -> Camera {
    Camera {
        eye: Vec3::new(0.0, height, 0.01),
        look_at: Vec3::ZERO,
        up: Vec3::NEG_Z,
        fov_deg: 40.0,
        width: size,
        height: size,
    }
}

/// Red of the central half of a frame (inside the plane).
fn centre_red(f: &lumitex::frame::Frame) -> Vec<f32> {
    let (w, h) = (f.width(), f.height());
    let mut v = Vec::new();
    for y in h / 4..3 * h / 4 {
        for x in w / 4..3 * w / 4 {
            v.push(f.get(x, y).x);
        }
    }
    v
}

#[test]
fn far_fur_is_filtered_to_its_mean_by_mip_maps_and_point_sampled_without() {
    use lumitex::texture::Lod;
    // 64×64 tiles of a 16×16 checker seen from 3 units: ~17 texels per pixel.
    let slab = checker(16);
    let plane = Surface::named("plane").unwrap();
    let cam = above(3.0, 64);
    let with = |lod: Lod| {
        let mut r = render(&slab, &plane, Vec2::splat(64.0), None);
        r.lod = lod;
        r
    };
    let on = with(Lod::On).render(&cam).unwrap();
    let off = with(Lod::Off).render(&cam).unwrap();
    // The same frame at 8×8 samples per pixel without mip-maps: the pixel's true mean.
    let ss = with(Lod::Off)
        .render(&Camera {
            width: 512,
            height: 512,
            ..cam
        })
        .unwrap()
        .downsample(8)
        .unwrap();
    let stats = |v: &[f32]| {
        let m = v.iter().sum::<f32>() / v.len() as f32;
        let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / v.len() as f32).sqrt();
        (m, sd)
    };
    let (m_on, sd_on) = stats(&centre_red(&on));
    let (_, sd_off) = stats(&centre_red(&off));
    let (m_ss, sd_ss) = stats(&centre_red(&ss));
    assert!(
        (m_on - 0.5).abs() < 0.01 && sd_on < 0.01,
        "lod on: mean {m_on}, sd {sd_on}"
    );
    assert!(sd_off > 0.1, "lod off should alias: sd {sd_off}");
    assert!(
        (m_ss - 0.5).abs() < 0.02 && sd_ss < 0.05,
        "8×8: mean {m_ss}, sd {sd_ss}"
    );
    let mad = |a: &lumitex::frame::Frame| {
        let (x, y) = (centre_red(a), centre_red(&ss));
        x.iter().zip(&y).map(|(p, q)| (p - q).abs()).sum::<f32>() / x.len() as f32
    };
    assert!(
        mad(&on) < 0.03 && mad(&off) > 0.1,
        "on {} off {}",
        mad(&on),
        mad(&off)
    );
    // Full (UV and ST levels): a view-independent field gives the same mean.
    let (m_full, _) = stats(&centre_red(&with(Lod::Full).render(&cam).unwrap()));
    assert!((m_full - 0.5).abs() < 0.01, "lod full: mean {m_full}");
    // The levels are built once and every pixel depends on its own footprint only: the
    // same frame on one thread and on two.
    let one = on_one_thread(|| with(Lod::On).render(&cam).unwrap());
    assert_eq!(one, on, "mip-mapped frames differ between 1 and 2 threads");
}

#[test]
fn close_up_views_read_the_base_level_identically() {
    use lumitex::texture::Lod;
    // One tile of a 16×16 checker from 0.5 above: a texel spans several pixels, so every
    // footprint is within the base level's kernel and mip-mapping changes nothing.
    let slab = checker(16);
    let plane = Surface::named("plane").unwrap();
    let cam = above(0.5, 48);
    let frame = |lod: Lod| {
        let mut r = render(&slab, &plane, Vec2::ONE, None);
        r.lod = lod;
        r.render(&cam).unwrap()
    };
    assert_eq!(frame(Lod::On), frame(Lod::Off));
    assert_eq!(slab.level_bytes(), 0, "no level was needed, none was built");
    // Full builds the ST levels up front (the ST footprint is known only per pixel in
    // the look-up pass), and reads none of them here.
    assert_eq!(frame(Lod::Full), frame(Lod::Off));
}

#[test]
fn samples_per_pixel_antialias_the_surface_edge() {
    // The plane's edge x = 1 crosses the frame obliquely: one sample per pixel gives
    // coverage 0 or 1 only; 4×4 gives fractions along the edge, and the covered area
    // (the sum of alpha) stays the same within the edge's pixels.
    let slab = checker(4);
    let plane = Surface::named("plane").unwrap();
    let mut r = render(&slab, &plane, Vec2::ONE, None);
    r.untextured = true;
    let cam = Camera {
        eye: Vec3::new(1.2, 2.0, 0.4),
        look_at: Vec3::new(1.0, 0.0, 0.0),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 48,
        height: 48,
    };
    let one = r.render(&cam).unwrap();
    let aa = r
        .render(&Camera {
            width: 192,
            height: 192,
            ..cam
        })
        .unwrap()
        .downsample(4)
        .unwrap();
    let partial = |f: &lumitex::frame::Frame| {
        f.pixels()
            .iter()
            .filter(|p| p.w > 0.01 && p.w < 0.99)
            .count()
    };
    assert_eq!(partial(&one), 0);
    assert!(partial(&aa) > 20, "{} partly covered pixels", partial(&aa));
    let area = |f: &lumitex::frame::Frame| f.pixels().iter().map(|p| p.w).sum::<f32>();
    assert!(
        (area(&one) - area(&aa)).abs() < 0.02 * area(&aa),
        "{} vs {}",
        area(&one),
        area(&aa)
    );
}

/// How much the colour steps across the boundary between sphere tiles `a` and `b` (of
/// `tiles` around) more than beside it: on each row near the equator, the step between
/// the two pixels that straddle the boundary ÷ the mean step of the pairs 2–4 pixels to
/// either side (the same tiles, the same wind, the same foreshortening), over all rows.
/// About 1 where the boundary does not show. Each pixel's tile comes from the analytic
/// ray–sphere hit (O_u = (π − φ)/2π).
fn boundary_step(
    frame: &lumitex::frame::Frame,
    camera: &Camera,
    tiles: u32,
    a: i32,
    b: i32,
) -> f64 {
    let rays = camera.rays().unwrap();
    let (w, h) = (camera.width, camera.height);
    let tile_of = |x: u32, y: u32| -> Option<(i32, f32)> {
        let r = rays.ray(x, y);
        let d = r.dir.normalize();
        let bq = d.dot(r.origin);
        let disc = bq * bq - (r.origin.length_squared() - 1.0);
        if disc <= 0.0 {
            return None;
        }
        let p = r.origin + d * (-bq - disc.sqrt());
        let ou = ((std::f32::consts::PI - p.z.atan2(p.x)) / std::f32::consts::TAU).rem_euclid(1.0);
        Some(((ou * tiles as f32).floor() as i32, p.y))
    };
    let px = frame.pixels();
    let step = |x: u32, y: u32| {
        let i = (y * w + x) as usize;
        let d = (px[i] - px[i + 1]).truncate().abs();
        f64::from(d.x + d.y + d.z)
    };
    let (mut across, mut beside, mut rows) = (0f64, 0f64, 0);
    for y in 0..h {
        for x in 5..w - 6 {
            let (Some((ta, ya)), Some((tb, _))) = (tile_of(x, y), tile_of(x + 1, y)) else {
                continue;
            };
            if ya.abs() > 0.6 || !((ta, tb) == (a, b) || (ta, tb) == (b, a)) {
                continue;
            }
            across += step(x, y);
            beside += (2..=4)
                .map(|k| step(x - k, y) + step(x + k, y))
                .sum::<f64>()
                / 6.0;
            rows += 1;
        }
    }
    assert!(rows > 50, "{rows} rows cross the boundary");
    across / beside
}

/// A UV sphere as an OBJ with the built-in sphere's (O_u, O_v) (φ = π − 2π·O_u, θ =
/// π·(1 − O_v)), its O_u = 0 ≡ 1 seam column duplicated: a mesh, whose wraps lumitex
/// cannot know.
fn sphere_obj(path: &std::path::Path) {
    use std::f32::consts::{PI, TAU};
    let (nu, nv) = (96, 48);
    let mut s = String::new();
    for j in 0..=nv {
        for i in 0..=nu {
            let (u, v) = (i as f32 / nu as f32, j as f32 / nv as f32);
            let (phi, theta) = (PI - TAU * u, PI * (1.0 - v));
            let p = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            s += &format!(
                "v {} {} {}\nvt {u} {v}\nvn {} {} {}\n",
                p.x, p.y, p.z, p.x, p.y, p.z
            );
        }
    }
    let id = |i: usize, j: usize| j * (nu + 1) + i + 1;
    for j in 0..nv {
        for i in 0..nu {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            s += &format!(
                "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}\nf {a}/{a}/{a} {c}/{c}/{c} {d}/{d}/{d}\n"
            );
        }
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_warp_over_a_sphere_shows_no_seam_where_its_longitude_wraps() {
    use lumitex::animate::fields::{over_surface, Wind};
    use lumitex::animate::DisplacementField;
    use lumitex::author::capture::{capture_slab, hemisphere_texture_geometry};
    // Issue 11.2: the wind is made periodic over the sphere's wrap (O_u = 0 ≡ 1)
    // automatically. The premise: unwrapped, the wind jumps across it.
    let tiles = Vec2::new(8.0, 4.0);
    let wind = Wind::new(0.1, 0.8, 0.5, 1);
    let (t, ys) = (1.3, [0.6f32, 1.4, 2.2, 3.1]);
    let jump: f32 = ys
        .iter()
        .map(|&y| (wind.displace(0.0, y, t) - wind.displace(tiles.x, y, t)).length())
        .sum::<f32>()
        / ys.len() as f32;
    assert!(
        jump > 0.2 * wind.bound(),
        "the raw wind barely jumps: {jump}"
    );
    let sphere = Surface::named("sphere").unwrap();
    assert_eq!(sphere.wraps(), [true, false]);
    let wrapped = over_surface(&wind, sphere.wraps(), tiles);
    for &y in &ys {
        let d = wrapped.displace(0.0, y, t) - wrapped.displace(tiles.x, y, t);
        assert!(d.length() < 1e-5, "{y}: {d}");
    }
    // Rendered: a light texture whose colour is a smooth function of the view direction
    // alone, so that the warp's tilt of the views is all that varies across a tile edge.
    let slab = capture_slab(
        hemisphere_texture_geometry(0.4, 0.5),
        Counts::new(4, 4, 32, 32),
        |ray| {
            let d = -ray.dir.normalize();
            lumitex::glam::Vec4::new(0.5 + 0.45 * d.x, 0.5 + 0.45 * d.y, 0.3 + 0.6 * d.z, 1.0)
        },
    )
    .unwrap();
    slab.prepare();
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("sphere.obj");
    sphere_obj(&obj);
    let mesh = Surface::named(obj.to_str().unwrap()).unwrap();
    assert_eq!(mesh.wraps(), [false, false]);
    // The wrap (tiles 7 | 0) faces a camera on −x.
    let c = Camera {
        eye: Vec3::new(-3.0, 0.3, 0.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 200,
        height: 200,
    };
    let step = |surface: &Surface, a: i32, b: i32| {
        let mut r = render(&slab, surface, tiles, None);
        r.field = Some(&wind);
        r.time = t;
        boundary_step(&r.render(&c).unwrap(), &c, 8, a, b)
    };
    let (wrap, interior, unwrapped) = (step(&sphere, 7, 0), step(&sphere, 0, 1), step(&mesh, 7, 0));
    eprintln!("step ÷ beside: across the wrap {wrap:.3}, across tiles 0 | 1 {interior:.3}, the mesh sphere's unwrapped warp {unwrapped:.3}");
    assert!(wrap < 1.5 && interior < 1.5, "{wrap}, {interior}");
    assert!(
        unwrapped > 3.0 * wrap,
        "the control shows no seam: {unwrapped} vs {wrap}"
    );
}
