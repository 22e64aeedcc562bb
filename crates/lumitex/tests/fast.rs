//! The real-time path (`TextureRender::render_fast`, issue 16) held to the exact one: the
//! same pixels covered and classed (thesis Table 3), the colours within a PSNR bound, and
//! what it does not do left to the exact path.

use lumitex::glam::{Vec2, Vec3, Vec4};
use lumitex::lightfield::{Camera, Slab};
use lumitex::surface::{ScaleMap, Surface};
use lumitex::texture::{FrameStats, Graft, MuMode, MvMode, TextureRender};

mod common;
use common::{teapot_views, tiny_edge, tiny_fur};

/// The views' field of view (degrees).
const FOV: f32 = 36.0;

/// The teapot's fur grafted at its silhouettes: M_u `sum:8,6`, M_v height.
fn graft<'a>(shell: &'a lumitex::surface::Shell, edge: &'a Slab) -> Graft<'a> {
    Graft {
        shell,
        front: edge,
        back: None,
        relit: None,
        mu: MuMode::Sum(8.0, 6.0),
        mv: MvMode::Height,
    }
}

/// The light texture over `surface`, lit as the demo's teapot.
fn render<'a>(slab: &'a Slab, surface: &'a Surface, tiles: Vec2) -> TextureRender<'a> {
    TextureRender {
        base: Vec3::new(0.53, 0.41, 0.29),
        lights: vec![lumitex::trace::Light::Distant {
            to_light: Vec3::new(0.4, 0.8, 0.5).normalize(),
            colour: Vec3::ONE,
        }],
        ambient: 0.35,
        ..TextureRender::new(slab, surface, tiles).unwrap()
    }
}

/// The real-time frame (it must render it) and the exact one.
fn both(r: &TextureRender, cam: &Camera) -> ((Vec<Vec4>, FrameStats), (Vec<Vec4>, FrameStats)) {
    let (f, _, s) = r
        .render_fast(cam, false)
        .unwrap()
        .expect("the real-time path renders this frame");
    let (e, se) = r.render_with_stats(cam).unwrap();
    ((f.pixels().to_vec(), s), (e.pixels().to_vec(), se))
}

/// Pixels covered in one frame and not the other (alpha: the background is transparent).
fn coverage_differs(a: &[Vec4], b: &[Vec4]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(x, y)| (x.w > 0.5) != (y.w > 0.5))
        .count()
}

/// PSNR (dB, values in [0, 1]) of `a` against `b` over the pixels both cover, and how many.
fn psnr_covered(a: &[Vec4], b: &[Vec4]) -> (f32, usize) {
    let (mut se, mut n) = (0.0f64, 0);
    for (x, y) in a.iter().zip(b) {
        if x.w > 0.5 && y.w > 0.5 {
            let d = (x.truncate() - y.truncate()).abs();
            se += (d * d).to_array().iter().map(|&v| v as f64).sum::<f64>() / 3.0;
            n += 1;
        }
    }
    ((-10.0 * (se / n.max(1) as f64).log10()) as f32, n)
}

#[test]
fn the_real_time_teapot_covers_the_exact_paths_pixels_and_keeps_its_colours() {
    // The furry teapot without silhouettes, from the demo's side and from low behind, with
    // mip-maps and without: every pixel the exact path covers the real-time path covers
    // (both see the same tessellation; only points on a pixel centre's edge may go either
    // way), and the colours differ only by where on the fur the flat triangle's point
    // falls against the refined one.
    let fur = tiny_fur(true, 24);
    let teapot = Surface::teapot();
    for lod in [lumitex::texture::Lod::On, lumitex::texture::Lod::Off] {
        for cam in teapot_views(160, 120, FOV) {
            let mut r = render(&fur, &teapot, Vec2::new(8.0, 6.0));
            r.lod = lod;
            let ((f, sf), (e, se)) = both(&r, &cam);
            assert!(se.regular > 3000, "{se:?}");
            assert!(sf.fast && !se.fast);
            assert!(
                f.iter().all(|p| p.is_finite()),
                "NaN in the real-time frame"
            );
            let off = coverage_differs(&f, &e);
            assert!(off <= 4, "{off} pixels covered by one path only ({lod:?})");
            assert!(sf.regular.abs_diff(se.regular) <= 4, "{sf:?} vs {se:?}");
            let (psnr, n) = psnr_covered(&f, &e);
            assert!(n as u64 + 4 >= se.regular);
            // Measured: 50.4 and 49.0 dB with mip-maps, 48.4 and 46.8 without (a 24×24
            // fur field, whose texels the point's error crosses less than the demo's
            // 128×128 field's: 38–40 dB there, README "Speed").
            assert!(
                psnr > 42.0,
                "{psnr} dB against the exact path ({lod:?}, {cam:?})"
            );
        }
    }
    // The seam measure (`--stats`) sees the same tiles: about the same ratio.
    let mut r = render(&fur, &teapot, Vec2::new(8.0, 6.0));
    r.measure_seams = true;
    let cam = teapot_views(160, 120, FOV)[0];
    let ((_, sf), (_, se)) = both(&r, &cam);
    let (a, b) = (sf.seam_ratio.unwrap(), se.seam_ratio.unwrap());
    assert!((a / b - 1.0).abs() < 0.1, "seam ratio {a} against {b}");
}

#[test]
fn on_a_plane_the_real_time_path_draws_what_the_exact_one_does() {
    // A plane's tessellation is the plane and its frame is constant: the flat triangle's
    // point is the exact one, so the two paths give the same colours but for rounding.
    let fur = tiny_fur(true, 24);
    let plane = Surface::named("plane").unwrap();
    let cam = Camera {
        eye: Vec3::new(0.3, 1.4, 1.2),
        look_at: Vec3::new(0.5, 0.0, 0.5),
        up: Vec3::Y,
        fov_deg: 50.0,
        width: 96,
        height: 72,
    };
    let r = render(&fur, &plane, Vec2::new(3.0, 3.0));
    let ((f, _), (e, se)) = both(&r, &cam);
    assert!(se.regular > 2000, "{se:?}");
    assert!(coverage_differs(&f, &e) <= 2);
    let worst = f
        .iter()
        .zip(&e)
        .filter(|(x, y)| x.w > 0.5 && y.w > 0.5)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 2e-3, "worst difference {worst}");
}

#[test]
fn the_real_time_teapot_in_wind_is_the_exact_ones_and_the_same_on_any_thread_count() {
    let fur = tiny_fur(true, 24);
    let teapot = Surface::teapot();
    let wind =
        lumitex::animate::config::warp_from_flags("wind", Some(0.3), Some(0.5), &[]).unwrap();
    let calm =
        lumitex::animate::config::warp_from_flags("wind", Some(0.0), Some(0.5), &[]).unwrap();
    let cam = teapot_views(128, 96, FOV)[0];
    let frame = |field: Option<&dyn lumitex::animate::DisplacementField>, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut r = render(&fur, &teapot, Vec2::new(8.0, 6.0));
            r.field = field;
            r.time = 0.7;
            let (f, _, _) = r.render_fast(&cam, false).unwrap().unwrap();
            (
                f.pixels().to_vec(),
                r.render(&cam).unwrap().pixels().to_vec(),
            )
        })
    };
    let (windy, exact) = frame(Some(&wind.field), 2);
    let (still, _) = frame(None, 2);
    let (calm_frame, _) = frame(Some(&calm.field), 2);
    // The wind moves the fur (as the exact path's does: within the bound above).
    let (psnr, _) = psnr_covered(&windy, &exact);
    // Measured: 50.7 dB.
    assert!(psnr > 42.0, "{psnr} dB against the exact path in wind");
    // Measured: 39.0 dB from the calm frame.
    let (moved, _) = psnr_covered(&windy, &still);
    assert!(
        moved < psnr - 3.0,
        "the wind moved little: {moved} dB from the calm frame"
    );
    // A wind of no amplitude displaces nothing.
    let worst = calm_frame
        .iter()
        .zip(&still)
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "a zero wind changed a pixel by {worst}");
    // Bands are independent: the same pixels on 1 and 3 threads.
    assert!(frame(Some(&wind.field), 1).0 == windy);
    assert!(frame(Some(&wind.field), 3).0 == windy);
}

#[test]
fn the_real_time_teapots_silhouettes_are_the_exact_paths() {
    // The furry teapot with grafted silhouettes, from the demo's side and from low behind,
    // still and in wind: the shell's crossings rasterised instead of binned, Table 3 and
    // the edge field's look-up as the exact path's — the same classes, about the same
    // count of each, and the silhouette band's colours close to the exact path's.
    let fur = tiny_fur(true, 24);
    let edge = tiny_edge();
    let teapot = Surface::teapot();
    let shell = teapot.shell(0.2, ScaleMap::Constant).unwrap();
    let wind =
        lumitex::animate::config::warp_from_flags("wind", Some(0.3), Some(0.5), &[]).unwrap();
    let mut fringe = 0;
    for (k, cam) in teapot_views(160, 120, FOV).into_iter().enumerate() {
        let mut r = render(&fur, &teapot, Vec2::new(8.0, 6.0));
        r.graft = Some(graft(&shell, &edge));
        if k == 1 {
            r.field = Some(&wind.field);
            r.time = 0.7;
        }
        let ((f, sf), (e, se)) = both(&r, &cam);
        assert!(se.silhouette > 300 && se.regular > 3000, "{se:?}");
        assert!(
            f.iter().all(|p| p.is_finite()),
            "NaN in the real-time frame"
        );
        let near = |a: u64, b: u64, by: u64| a.abs_diff(b) <= by;
        assert!(
            near(sf.regular, se.regular, 4)
                && near(sf.silhouette, se.silhouette, 8)
                && near(sf.fringe, se.fringe, 4),
            "{sf:?} vs {se:?}"
        );
        fringe += sf.fringe;
        // Drawn or not alike (alpha), but where a silhouette's edge pixel differs.
        let off = coverage_differs(&f, &e);
        assert!(off <= 8, "{off} pixels drawn by one path only");
        let (psnr, _) = psnr_covered(&f, &e);
        // Measured: 51.2 and 49.6 dB (the frames' counts of each class equal).
        assert!(psnr > 42.0, "{psnr} dB against the exact path (view {k})");
        // The same on any thread count.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let again = pool.install(|| r.render_fast(&cam, false).unwrap().unwrap().0);
        assert!(again.pixels() == &f[..], "3 threads differ");
    }
    // The fur in front of the body (the handle's, the spout's) is drawn over it.
    assert!(fringe > 20, "{fringe} regular pixels with fur in front");
}

#[test]
fn what_the_real_time_path_does_not_do_is_left_to_the_exact_one() {
    let fur = tiny_fur(true, 16);
    let edge = tiny_edge();
    let teapot = Surface::teapot();
    let shell = teapot.shell(0.2, ScaleMap::Constant).unwrap();
    let cam = teapot_views(64, 48, FOV)[0];
    let mut r = render(&fur, &teapot, Vec2::new(8.0, 6.0));
    assert!(r.render_fast(&cam, false).unwrap().is_some());
    r.graft = Some(graft(&shell, &edge));
    assert!(r.fast_applies() && r.render_fast(&cam, false).unwrap().is_some());
    r.graft = None;
    r.show_classes = true;
    assert!(!r.fast_applies() && r.render_fast(&cam, false).unwrap().is_none());
    r.show_classes = false;
    r.lod = lumitex::texture::Lod::Full;
    assert!(r.render_fast(&cam, false).unwrap().is_none());
    r.lod = lumitex::texture::Lod::On;
    // The eye inside the pot: vertices behind it (no clipping yet).
    let inside = Camera {
        eye: Vec3::new(0.0, 1.0, 0.0),
        look_at: Vec3::new(1.0, 1.0, 0.0),
        ..cam
    };
    assert!(r.render_fast(&inside, false).unwrap().is_none());
    // A bad size is an error, not a frame.
    let huge = Camera { width: 0, ..cam };
    assert!(r.render_fast(&huge, false).is_err());
}

#[test]
fn the_real_time_paths_depths_are_the_distances_to_its_points() {
    // Depths (for layering several objects) are each covered pixel's distance from the
    // eye: within the tessellation's error of the exact path's, ∞ elsewhere.
    let fur = tiny_fur(true, 16);
    let teapot = Surface::teapot();
    let cam = teapot_views(80, 60, FOV)[0];
    let r = render(&fur, &teapot, Vec2::new(8.0, 6.0));
    let (f, d, _) = r.render_fast(&cam, true).unwrap().unwrap();
    let (_, de, _) = r.render_layer(&cam, true).unwrap();
    assert_eq!(d.len(), 80 * 60);
    let mut off = Vec::new();
    for ((p, a), b) in f.pixels().iter().zip(&d).zip(&de) {
        if p.w > 0.5 {
            assert!(a.is_finite() && *a > 5.0 && *a < 15.0, "{a}");
            if b.is_finite() {
                off.push((a - b).abs());
            }
        } else {
            assert!(a.is_infinite());
        }
    }
    off.sort_by(f32::total_cmp);
    let at = |q: f64| off[((off.len() - 1) as f64 * q) as usize];
    // The flat triangle's point lies off the surface by its sagitta; along a grazing ray
    // at the outline that is stretched. Measured: median 0.0037, 99th percentile 0.023, at
    // most 0.079.
    assert!(off.len() > 500, "{}", off.len());
    assert!(
        at(0.5) < 0.005 && at(0.99) < 0.05 && at(1.0) < 0.5,
        "{:?}",
        (at(0.5), at(0.99), at(1.0))
    );
}

#[test]
fn a_placed_furry_sphere_is_the_exact_paths() {
    // A sphere with silhouettes scaled 2×, turned 40° about y and moved: the real-time path
    // places its tessellations, points, depth scale and chords as the exact path does.
    use lumitex::texture::Placement;
    let fur = tiny_fur(true, 24);
    let edge = tiny_edge();
    let sphere = Surface::named("sphere").unwrap();
    let shell = sphere.shell(0.25, ScaleMap::Constant).unwrap();
    let mut r = render(&fur, &sphere, Vec2::new(4.0, 2.0));
    r.graft = Some(Graft {
        mu: MuMode::Sum(4.0, 2.0),
        ..graft(&shell, &edge)
    });
    r.placement = Placement {
        translate: Vec3::new(1.0, -0.5, 0.3),
        scale: 2.0,
        rotate_y: 40f32.to_radians(),
    };
    let cam = Camera {
        eye: Vec3::new(1.5, 1.0, 9.0),
        look_at: Vec3::new(1.0, -0.5, 0.3),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 96,
        height: 96,
    };
    let ((f, sf), (e, se)) = both(&r, &cam);
    assert!(se.regular > 2000 && se.silhouette > 300, "{se:?}");
    assert!(
        sf.regular.abs_diff(se.regular) <= 4 && sf.silhouette.abs_diff(se.silhouette) <= 8,
        "{sf:?} vs {se:?}"
    );
    assert!(coverage_differs(&f, &e) <= 8);
    let (psnr, _) = psnr_covered(&f, &e);
    assert!(psnr > 42.0, "{psnr} dB against the exact path");
}
