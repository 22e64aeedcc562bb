//! Relightable light textures (thesis ch. 6): captures under a set of light directions,
//! blended per pixel for the world's lights in the surface's tangent frame.

use std::path::Path;

use glam::{Vec2, Vec3};
use lumitex::author::request::{author, AuthorRequest, PatchKind};
use lumitex::compare::{compare, Rgb8};
use lumitex::frame::Frame;
use lumitex::lightfield::{Camera, Filter, LightField};
use lumitex::reference::{ReferenceLight, ReferenceOptions};
use lumitex::relight::{light_set, LightSet, Relit};
use lumitex::scene::render::{prepare, prepare_reference, RenderOptions};
use lumitex::surface::Surface;
use lumitex::texture::TextureRender;
use lumitex::trace::Light;

fn fur_request(lights: u32) -> AuthorRequest {
    let mut r = AuthorRequest::new(PatchKind::named("fur").unwrap());
    r.counts = lumitex::lightfield::Counts::new(24, 24, 4, 4);
    r.spp = 1;
    r.lights = lights;
    r
}

fn distant(d: Vec3, colour: Vec3) -> Light {
    Light::Distant {
        to_light: d.normalize(),
        colour,
    }
}

#[test]
fn each_capture_is_the_baked_capture_under_its_light_and_the_file_keeps_them() {
    let relit = author(&fur_request(6), None).unwrap();
    let set = light_set(&relit).unwrap().expect("a relightable field");
    assert_eq!((set.len(), relit.slabs.len()), (6, 7));
    // Relightable captures trace their shadows (one map per key light would cost more
    // than it saves): each equals the baked capture with traced shadows.
    let traced = lumitex::author::request::AuthorOptions {
        shadows: lumitex::author::request::Shadows::Traced,
        ..Default::default()
    };
    for i in [0usize, 1, 5] {
        let mut baked = fur_request(0);
        baked.lighting.to_light = set.direction(i);
        let b = lumitex::author::request::author_with(&baked, None, traced).unwrap();
        assert!(
            b.slabs[0] == relit.slabs[1 + i],
            "capture {i} differs from the baked capture under light {}",
            set.direction(i)
        );
    }
    // Slab 0: ambient light only (a key light of intensity 0).
    let mut dark = fur_request(0);
    dark.lighting.intensity = 0.0;
    assert!(author(&dark, None).unwrap().slabs[0] == relit.slabs[0]);
    // Lights from above brighten the fur; from below it only the ambient remains.
    let mean = |k: usize| {
        let s = relit.slabs[k].samples();
        s.iter().map(|p| p[0] as f64).sum::<f64>() / s.len() as f64
    };
    assert!(mean(1) > mean(0) + 5.0, "{} vs {}", mean(1), mean(0));
    assert!(
        (mean(6) - mean(0)).abs() < 1.0,
        "{} vs {}",
        mean(6),
        mean(0)
    );
    // Round trip through .lfz: the light set and every slab survive.
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("relit.lfz");
    lumitex::lightfield::save(&p, &relit).unwrap();
    let back = lumitex::lightfield::load(&p).unwrap();
    assert_eq!(light_set(&back).unwrap(), Some(set));
    assert!(back.slabs == relit.slabs);
    // Slabs that do not match the metadata are refused, naming the key.
    let mut short = back.clone();
    short.slabs.pop();
    let e = light_set(&short).unwrap_err().to_string();
    assert!(e.contains("relight") && e.contains("7 slabs"), "{e}");
    assert!(AuthorRequest {
        lights: 7,
        ..fur_request(0)
    }
    .check()
    .unwrap_err()
    .to_string()
    .contains("6, 18, 38"));
}

/// A relit plane: 2×2 tiles seen from above at an angle.
struct Plane {
    surface: Surface,
    lf: LightField,
    set: LightSet,
    camera: Camera,
}

fn plane(lights: u32) -> Plane {
    let lf = author(&fur_request(lights), None).unwrap();
    lf.slabs.iter().for_each(|s| s.prepare());
    let set = light_set(&lf).unwrap().unwrap();
    Plane {
        surface: Surface::named("plane").unwrap(),
        lf,
        set,
        camera: Camera {
            eye: Vec3::new(0.4, 2.2, 1.1),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            fov_deg: 40.0,
            width: 64,
            height: 64,
        },
    }
}

fn render_plane(p: &Plane, slab: usize, relit: bool, lights: Vec<Light>) -> Frame {
    let s = &p.lf.slabs[slab];
    TextureRender {
        relit: relit.then(|| Relit {
            set: &p.set,
            ambient: &p.lf.slabs[0],
            lit: &p.lf.slabs[1..],
        }),
        base: Vec3::new(0.3, 0.2, 0.1),
        lights,
        ambient: 0.35,
        shadows: true,
        ..TextureRender::new(s, &p.surface, Vec2::splat(2.0)).unwrap()
    }
    .render(&p.camera)
    .unwrap()
}

/// The world direction that the plane's tiling frame turns into tangent direction `d`.
fn world_of(p: &Plane, d: Vec3) -> Vec3 {
    let sp = p
        .surface
        .hit(&lumitex::lightfield::Ray::new(
            Vec3::new(0.1, 1.0, 0.2),
            Vec3::new(0.0, -1.0, 0.0),
        ))
        .unwrap();
    let m = glam::Mat3::from_cols(sp.dpdu / 2.0, sp.dpdv / 2.0, sp.n);
    m * d
}

#[test]
fn a_light_at_a_captured_direction_renders_that_capture_bit_for_bit() {
    let p = plane(18);
    for i in [0usize, 2, 7] {
        let w = world_of(&p, p.set.direction(i));
        let relit = render_plane(&p, 0, true, vec![distant(w, Vec3::ONE)]);
        let baked = render_plane(&p, 1 + i, false, vec![distant(w, Vec3::ONE)]);
        assert!(
            relit.pixels() == baked.pixels(),
            "light at capture {i}: the relit frame differs from the capture's"
        );
        // Another capture's frame differs (the test can fail).
        let other = render_plane(&p, 1 + (i + 1) % 18, false, vec![distant(w, Vec3::ONE)]);
        assert!(other.pixels() != relit.pixels());
    }
    // Two lights add their direct parts over one ambient: white + white at one direction
    // is brighter than one, and a black light is no light.
    let w = world_of(&p, p.set.direction(2));
    let lum = |f: &Frame| f.pixels().iter().map(|c| c.x + c.y + c.z).sum::<f32>();
    let one = render_plane(&p, 0, true, vec![distant(w, Vec3::ONE)]);
    let two = render_plane(
        &p,
        0,
        true,
        vec![distant(w, Vec3::ONE), distant(w, Vec3::ONE)],
    );
    let black = render_plane(
        &p,
        0,
        true,
        vec![distant(w, Vec3::ONE), distant(-w, Vec3::ZERO)],
    );
    assert!(
        lum(&two) > 1.2 * lum(&one),
        "{} vs {}",
        lum(&two),
        lum(&one)
    );
    assert!(black.pixels() == one.pixels());
    // A red light tints the fur red.
    let red = render_plane(&p, 0, true, vec![distant(w, Vec3::new(1.0, 0.0, 0.0))]);
    let (r, g): (f32, f32) = red
        .pixels()
        .iter()
        .fold((0.0, 0.0), |a, c| (a.0 + c.x, a.1 + c.y));
    let (r1, g1): (f32, f32) = one
        .pixels()
        .iter()
        .fold((0.0, 0.0), |a, c| (a.0 + c.x, a.1 + c.y));
    assert!(
        r / g > 1.5 * r1 / g1,
        "red/green {:.3} vs white {:.3}",
        r / g,
        r1 / g1
    );
}

#[test]
fn an_orbiting_light_moves_the_picture_smoothly() {
    let p = plane(18);
    let at = |deg: f32| {
        let a = deg.to_radians();
        // A tilted orbit through every octant and below the horizon.
        let d = Vec3::new(a.cos(), a.sin() * 0.8, 0.35 + 0.9 * a.sin());
        render_plane(&p, 0, true, vec![distant(world_of(&p, d), Vec3::ONE)])
    };
    let diff = |a: &Frame, b: &Frame| {
        a.pixels()
            .iter()
            .zip(b.pixels())
            .map(|(x, y)| (*x - *y).abs().truncate().element_sum())
            .sum::<f32>()
            / a.pixels().len() as f32
    };
    // Steps of 10° over the whole orbit; where the picture changes most, the step split
    // in four: a continuous blend shares the change among the quarters, a jump (a
    // capture switched on or off) would put it all into one.
    let step = 10.0;
    let frames: Vec<Frame> = (0..=36).map(|k| at(k as f32 * step)).collect();
    let d: Vec<f32> = frames.windows(2).map(|w| diff(&w[0], &w[1])).collect();
    let (worst, k) = d
        .iter()
        .enumerate()
        .map(|(k, x)| (*x, k))
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(worst > 0.0);
    let quarters: Vec<Frame> = (0..=4)
        .map(|q| at((k as f32 + q as f32 / 4.0) * step))
        .collect();
    let sub = quarters
        .windows(2)
        .map(|w| diff(&w[0], &w[1]))
        .fold(0.0f32, f32::max);
    assert!(
        sub <= 0.5 * worst,
        "at {}°: a quarter step changes {sub:.4} of the step's {worst:.4}",
        k as f32 * step
    );
}

fn rgb(f: &Frame) -> Rgb8 {
    Rgb8::from_frame(f)
}

const SPHERE: &str = r#"
[output]
size = [128, 128]
frames = "0..1"
formats = ["png"]

[camera]
eye = [0.0, 0.0, 4.2]
look_at = [0, 0, 0]
fov = 36

[light]
direction = [1, 0.3, 0]
ambient = 0.35
background = [0.15, 0.15, 0.19]

[field.fur]
patch = "fur"
res = "48x48x8x8"
spp = 1
lights = 18

[field.edge]
patch = "fur-edge"
res = "48x24x8x8"
spp = 1
lights = 18

[[object]]
surface = "sphere"
texture = "fur"
tiles = [8, 4]
base = [0.53, 0.41, 0.29]
silhouette = { shell = 0.18, edge = "edge" }
"#;

fn render_scene(text: &str, dir: &Path) -> Frame {
    let scene = lumitex::scene::parse(Path::new("test.toml"), dir, text).unwrap();
    let opts = RenderOptions {
        output: Some(dir.join("out")),
        ..Default::default()
    };
    prepare(&scene, &opts, &mut |_| {})
        .unwrap()
        .render_frame(0)
        .unwrap()
        .0
}

fn halves(f: &Frame) -> (f32, f32) {
    let (mut l, mut r) = (0.0f32, 0.0f32);
    for y in 32..96 {
        for x in 24..104 {
            let c = f.get(x, y);
            let v = c.x + c.y + c.z;
            if x < 64 {
                l += v
            } else {
                r += v
            }
        }
    }
    (l, r)
}

#[test]
fn a_side_lit_furry_sphere_has_a_terminator_and_is_closer_to_its_reference() {
    let d = tempfile::tempdir().unwrap();
    let lit_from = |t: &str, dir: &str| t.replace("direction = [1, 0.3, 0]", dir);
    // Light from +x: the right half bright, the left half dark; from −x the reverse.
    let right = render_scene(SPHERE, d.path());
    let left = render_scene(&lit_from(SPHERE, "direction = [-1, 0.3, 0]"), d.path());
    let (l, r) = halves(&right);
    assert!(r > 1.4 * l, "lit from +x: left {l:.1}, right {r:.1}");
    let (l, r) = halves(&left);
    assert!(l > 1.4 * r, "lit from −x: left {l:.1}, right {r:.1}");
    // The surface's own shadow: a torus lit along its plane, grazing, is shadowed on the
    // inside of its far side by its near side (a sphere never shadows itself where N·L > 0).
    let torus = |shadows: &str| {
        SPHERE
            .replace("surface = \"sphere\"", "surface = \"torus\"")
            .replace("eye = [0.0, 0.0, 4.2]", "eye = [0.0, 3.0, 1.6]")
            .replace(
                "direction = [1, 0.3, 0]",
                &format!("direction = [1, 0.25, 0]\nshadows = {shadows}"),
            )
    };
    let shadowed = render_scene(&torus("true"), d.path());
    let open = render_scene(&torus("false"), d.path());
    let lum = |c: glam::Vec4| c.x + c.y + c.z;
    let darker = shadowed
        .pixels()
        .iter()
        .zip(open.pixels())
        .filter(|(a, b)| lum(**a) < 0.8 * lum(**b))
        .count();
    let brighter = shadowed
        .pixels()
        .iter()
        .zip(open.pixels())
        .filter(|(a, b)| lum(**a) > lum(**b) + 1e-6)
        .count();
    assert!(darker > 150, "{darker} pixels in the torus's own shadow");
    assert_eq!(brighter, 0, "a shadow never brightens");
    // Against the reference (the grown fur lit in the world), at three light directions:
    // the relit texture's interior is closer than the baked one's. Measured (48×48×8×8
    // fields, reference at 4×4 samples, mip-maps on for both): from the side 22.12 vs
    // 18.21 dB, from the default direction (near the authoring light) 20.60 vs 20.29,
    // from behind 28.23 vs 15.80. (Before relit fields had mip levels, the baked one's
    // 20.29 overtook the relit 20.34 near the authoring light.)
    let baked_text = SPHERE.replace("lights = 18\n", "");
    for dir in [
        "direction = [1, 0.3, 0]",
        "direction = [0.4, 0.8, 0.5]",
        "direction = [-0.5, 0.3, -0.8]",
    ] {
        let text = lit_from(SPHERE, dir);
        let relit = render_scene(&text, d.path());
        let baked = render_scene(&lit_from(&baked_text, dir), d.path());
        let scene = lumitex::scene::parse(Path::new("test.toml"), d.path(), &text).unwrap();
        let opts = RenderOptions {
            output: Some(d.path().join("out")),
            ..Default::default()
        };
        let options = ReferenceOptions {
            spp: 4,
            light: ReferenceLight::World,
        };
        let (reference, cov, _) = prepare_reference(&scene, &opts, options)
            .unwrap()
            .render_frame(0, None)
            .unwrap();
        let pr = compare(&rgb(&relit), &rgb(&reference), Some(&cov))
            .unwrap()
            .interior
            .unwrap()
            .psnr;
        let pb = compare(&rgb(&baked), &rgb(&reference), Some(&cov))
            .unwrap()
            .interior
            .unwrap()
            .psnr;
        eprintln!("{dir}: relit {pr:.2} dB, baked {pb:.2} dB");
        assert!(pr > pb + 0.1, "{dir}: relit {pr:.2} dB, baked {pb:.2} dB");
    }
}

#[test]
fn viewing_a_relightable_field_under_a_captured_light_shows_that_capture() {
    let d = tempfile::tempdir().unwrap();
    let lf = author(&fur_request(6), None).unwrap();
    let set = light_set(&lf).unwrap().unwrap();
    let relit = d.path().join("relit.lfz");
    lumitex::lightfield::save(&relit, &lf).unwrap();
    let camera = Camera {
        eye: Vec3::new(0.5, -0.2, 1.6),
        look_at: Vec3::new(0.5, 0.5, 0.0),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 48,
        height: 48,
    };
    let view = |input: &Path, light: Option<Vec3>, out: &str| {
        let output = d.path().join(out);
        lumitex::app::view(&lumitex::app::ViewRequest {
            input: input.to_path_buf(),
            camera,
            filter: Filter::Quadrilinear,
            background: None,
            light,
            output: output.clone(),
        })
        .unwrap();
        std::fs::read(output).unwrap()
    };
    for i in [0usize, 1, 4] {
        let one = d.path().join(format!("capture{i}.lfz"));
        lumitex::lightfield::save(&one, &LightField::new(vec![lf.slabs[1 + i].clone()])).unwrap();
        let a = view(&relit, Some(set.direction(i)), "a.png");
        assert_eq!(a, view(&one, None, "b.png"), "light at capture {i}");
    }
    // Light from the other side changes the view; a field lit once refuses --light.
    let left = view(&relit, Some(Vec3::new(-1.0, 0.0, 0.4)), "l.png");
    let right = view(&relit, Some(Vec3::new(1.0, 0.0, 0.4)), "r.png");
    assert_ne!(left, right);
    let once = d.path().join("once.lfz");
    lumitex::lightfield::save(&once, &LightField::new(vec![lf.slabs[1].clone()])).unwrap();
    let e = lumitex::app::view(&lumitex::app::ViewRequest {
        input: once.clone(),
        camera,
        filter: Filter::Quadrilinear,
        background: None,
        light: Some(Vec3::X),
        output: d.path().join("x.png"),
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("once.lfz") && e.contains("relightable"), "{e}");
}

#[test]
fn a_relightable_back_lit_edge_field_is_refused_by_name() {
    let text = r#"
[output]
size = [32, 32]
frames = "0..1"
formats = ["png"]
[camera]
eye = [0, 0, 4]
look_at = [0, 0, 0]
[field.fur]
patch = "fur"
res = "8x8x2x2"
spp = 1
[field.e]
patch = "fur-edge"
res = "8x4x2x2"
spp = 1
[field.eb]
patch = "fur-edge"
res = "8x4x2x2"
spp = 1
lights = 6
[[object]]
surface = "sphere"
texture = "fur"
silhouette = { shell = 0.1, edge = "e", edge_back = "eb" }
"#;
    let d = tempfile::tempdir().unwrap();
    let scene = lumitex::scene::parse(Path::new("test.toml"), d.path(), text).unwrap();
    let opts = RenderOptions {
        output: Some(d.path().join("out")),
        ..Default::default()
    };
    let e = prepare(&scene, &opts, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("'eb'") && e.contains("edge_back"), "{e}");
    // As `edge` it renders, lit by the scene's light.
    let ok = text
        .replace("edge = \"e\", edge_back = \"eb\"", "edge = \"eb\"")
        .replace(
            "[field.e]\npatch = \"fur-edge\"\nres = \"8x4x2x2\"\nspp = 1\n",
            "",
        );
    let scene = lumitex::scene::parse(Path::new("test.toml"), d.path(), &ok).unwrap();
    let f = prepare(&scene, &opts, &mut |_| {})
        .unwrap()
        .render_frame(0)
        .unwrap()
        .0;
    assert!(f.pixels().iter().any(|c| c.w > 0.0));
}
