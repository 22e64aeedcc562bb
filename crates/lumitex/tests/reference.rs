//! The ground truth (`lumitex render --reference`) against the light texture it stands
//! for, and the image comparison that measures them.

use std::path::Path;

use glam::{Vec2, Vec3};
use lumitex::author::patch::{one_period, Lighting, PatchPrimitives};
use lumitex::author::request::{PatchKind, ST_SPREAD};
use lumitex::compare::{compare, Comparison, Rgb8};
use lumitex::frame::Frame;
use lumitex::lightfield::Camera;
use lumitex::reference::{Binding, ObjectInput, Reference, ReferenceLight, ReferenceOptions};
use lumitex::scene::render::{prepare, prepare_reference, RenderOptions};
use lumitex::surface::{ScaleMap, Surface};
use lumitex::texture::Placement;
use lumitex::trace::Shape;

fn rgb(f: &Frame) -> Rgb8 {
    Rgb8::from_frame(f)
}

/// A fur plane: 2×2 world units tiled 2×2, so one patch unit is one world unit along u,
/// v and the normal (the tiling frame is orthonormal, and the light texture is exactly a
/// sampling of the grown geometry). Few, thick, fully opaque hairs, so that the light
/// field (96×96×24×24) resolves them.
const PLANE: &str = r#"
[output]
size = [96, 96]
frames = "0..1"
formats = ["png"]

[camera]
eye = [0.0, 2.4, 0.0]
look_at = [0, 0, 0]
up = [0, 0, -1]
fov = 34

[light]
# The patch's authoring light (0.35, 0.45, 1) in the plane's frame (x, −z, y).
direction = [0.35, 1.0, -0.45]
ambient = 0.35
background = [0.15, 0.15, 0.19]

[field.fur]
patch = "fur"
res = "96x96x24x24"
spp = 2
set = { density = "2", jitter = "0.2", radius = "0.07", length = "0.2", tip_opacity = "1", root_opacity = "1", tilt = "30", tilt_var = "0", length_var = "0" }

[[object]]
surface = "plane"
texture = "fur"
tiles = [2, 2]
base = [0.53, 0.41, 0.29]
"#;

fn at_angle(text: &str, degrees: f32) -> String {
    let a = degrees.to_radians();
    text.replace(
        "eye = [0.0, 2.4, 0.0]",
        &format!("eye = [0.0, {}, {}]", 2.4 * a.cos(), 2.4 * a.sin()),
    )
}

/// The light texture frame and the reference (4×4 samples, world light) of a scene text.
fn both(text: &str, dir: &Path) -> (Frame, Frame, Vec<f32>) {
    both_lit(text, dir, ReferenceLight::World)
}

/// [`both`] with the reference lit by `light`.
fn both_lit(text: &str, dir: &Path, light: ReferenceLight) -> (Frame, Frame, Vec<f32>) {
    let scene = lumitex::scene::parse(Path::new("test.toml"), dir, text).unwrap();
    let opts = RenderOptions {
        output: Some(dir.join("out")),
        ..Default::default()
    };
    let lt = prepare(&scene, &opts, &mut |_| {})
        .unwrap()
        .render_frame(0)
        .unwrap()
        .0;
    let options = ReferenceOptions { spp: 4, light };
    let (r, cov, _) = prepare_reference(&scene, &opts, options)
        .unwrap()
        .render_frame(0, None)
        .unwrap();
    (lt, r, cov)
}

fn plane_patch() -> (PatchKind, Lighting) {
    let mut k = PatchKind::named("fur").unwrap();
    for (key, v) in [
        ("density", "2"),
        ("jitter", "0.2"),
        ("radius", "0.07"),
        ("length", "0.2"),
        ("tip_opacity", "1"),
        ("root_opacity", "1"),
        ("tilt", "30"),
        ("tilt_var", "0"),
        ("length_var", "0"),
    ] {
        k.set(key, v).unwrap();
    }
    (k, Lighting::default())
}

/// The reference of the plane scene grown from `prims` through the low-level API.
fn plane_reference(prims: &PatchPrimitives, camera: &Camera) -> Frame {
    let surface = Surface::named("plane").unwrap();
    let input = ObjectInput {
        binding: Binding {
            surface: &surface,
            placement: Placement::IDENTITY,
            tiles: Vec2::splat(2.0),
            uv_origin: Vec2::ZERO,
            uv_size: Vec2::ONE,
            st_height: lumitex::author::request::DEFAULT_HEIGHT,
            st_size: Vec2::splat(1.0 + 2.0 * ST_SPREAD),
            scale: ScaleMap::Constant,
            field: None,
            time: 0.0,
            tangent_light: Lighting::default().to_light,
        },
        prims,
        lighting: Lighting::default(),
        base: Vec3::splat(0.3),
    };
    let mut r = Reference::build(
        vec![input],
        Vec3::new(0.35, 1.0, -0.45),
        Vec3::new(0.15, 0.15, 0.19).map(lumitex::color::srgb_to_linear),
        ReferenceLight::World,
    )
    .unwrap();
    r.render(camera, 4, None).unwrap().0
}

#[test]
fn a_light_texture_plane_agrees_with_its_grown_geometry_and_a_wrong_tiling_does_not() {
    let d = tempfile::tempdir().unwrap();
    for deg in [0.0f32, 30.0] {
        let text = at_angle(PLANE, deg);
        let (lt, reference, _) = both(&text, d.path());
        let c = compare(&rgb(&lt), &rgb(&reference), None).unwrap();
        assert!(
            c.whole.psnr >= 35.0,
            "{deg}°: light texture vs reference {:.2} dB (SSIM {:.4})",
            c.whole.psnr,
            c.whole.ssim
        );
        // The same reference through the low-level API is the scene's.
        let scene = lumitex::scene::parse(Path::new("t.toml"), d.path(), &text).unwrap();
        let camera = {
            let mut c = scene.camera_at(0.0);
            c.width = 96;
            c.height = 96;
            c
        };
        let (kind, light) = plane_patch();
        let prims = one_period(&kind, &light);
        let same = plane_reference(&prims, &camera);
        assert!(
            compare(&rgb(&same), &rgb(&reference), None)
                .unwrap()
                .whole
                .psnr
                > 50.0
        );
        // A deliberately wrong tiling: the patch's u and v swapped.
        let mut swapped = one_period(&kind, &light);
        for p in swapped.strands.prims.iter_mut() {
            if let Shape::Cone(c) = &mut p.shape {
                let top = c.base + c.axis * c.height;
                let sw = |v: Vec3| Vec3::new(v.y, v.x, v.z);
                *c = lumitex::trace::Cone::new(sw(c.base), sw(top), c.r0, c.r1, false);
            }
        }
        let wrong = plane_reference(&swapped, &camera);
        let w = compare(&rgb(&lt), &rgb(&wrong), None).unwrap();
        assert!(
            w.whole.psnr < 35.0,
            "{deg}°: the swapped tiling also reaches {:.2} dB",
            w.whole.psnr
        );
    }
}

/// The ST displacement of a light field equals a shear of the geometry by −(z/h)·d·S
/// (docs/reference.md): the warped light texture is far closer to the sheared reference
/// than to the unsheared one. What remains (≈ 33 dB against 40 dB for the still pair) is
/// what the warp cannot move: the hairs' baked shading and shadows stay those of the
/// unsheared patch (measured: 34.8 dB with shadows off).
#[test]
fn a_warp_of_the_light_texture_is_a_shear_of_the_reference() {
    let d = tempfile::tempdir().unwrap();
    let warped =
        format!("{PLANE}\n[[warp]]\nkind = \"turbulence\"\namplitude = 0.3\nfrequency = 1\n");
    let (lt_warped, ref_sheared, _) = both(&warped, d.path());
    let (lt_still, ref_still, _) = both(PLANE, d.path());
    let ok = compare(&rgb(&lt_warped), &rgb(&ref_sheared), None).unwrap();
    let unsheared = compare(&rgb(&lt_warped), &rgb(&ref_still), None).unwrap();
    let moved = compare(&rgb(&lt_warped), &rgb(&lt_still), None).unwrap();
    assert!(
        moved.whole.psnr < 31.0,
        "the warp must move the picture: {:.2} dB",
        moved.whole.psnr
    );
    assert!(
        ok.whole.psnr >= 32.0,
        "warped vs sheared {:.2} dB",
        ok.whole.psnr
    );
    assert!(
        unsheared.whole.psnr < ok.whole.psnr - 3.0,
        "warped vs unsheared {:.2} dB (sheared {:.2})",
        unsheared.whole.psnr,
        ok.whole.psnr
    );
}

/// A furry sphere at 128×128 with grafted silhouettes.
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
direction = [0.4, 0.8, 0.5]
ambient = 0.35
background = [0.15, 0.15, 0.19]

[field.fur]
patch = "fur"
res = "96x96x8x8"
spp = 1

[field.edge]
patch = "fur-edge"
res = "96x48x8x8"
spp = 1

[field.edge_back]
patch = "fur-edge"
res = "96x48x8x8"
spp = 1
set = { lit = "back" }

[[object]]
surface = "sphere"
texture = "fur"
tiles = [8, 4]
base = [0.53, 0.41, 0.29]
silhouette = { shell = 0.18, edge = "edge", edge_back = "edge_back" }
"#;

fn regions(c: &Comparison) -> (f64, f64) {
    (
        c.interior.expect("interior").psnr,
        c.silhouette.expect("silhouette").psnr,
    )
}

#[test]
fn the_furry_sphere_is_within_the_measured_fidelity_of_its_reference() {
    let d = tempfile::tempdir().unwrap();
    let (lt, reference, cov) = both(SPHERE, d.path());
    let c = compare(&rgb(&lt), &rgb(&reference), Some(&cov)).unwrap();
    let (interior, silhouette) = regions(&c);
    // Thresholds, measured on this scene with the reference at 4×4 samples: the light
    // texture before the tiling map's sign fix and the silhouette work (commit c144d01)
    // reached 19.47 dB interior and 18.98 dB in the silhouette band; now 20.02 and
    // 18.94. The interior threshold sits between (the old mapping fails it); the band's
    // PSNR barely moved, so its threshold only guards against losing the grafting
    // (18.5 dB), and the root line the old silhouettes drew is checked directly below.
    assert!(interior >= 19.75, "interior {interior:.2} dB");
    assert!(silhouette >= 18.5, "silhouette {silhouette:.2} dB");
    // No dark line where the fringe meets the body: the ring of pixels just outside the
    // inner silhouette (radius 48.3 px) is not darker than the ring just inside it (old
    // silhouettes: 0.89; the reference: 1.07; now 1.23).
    let ring = |f: &Frame, a: f32, b: f32| {
        let (mut sum, mut n) = (0.0f32, 0.0f32);
        for y in 0..f.height() {
            for x in 0..f.width() {
                let r = (x as f32 + 0.5 - 64.0).hypot(y as f32 + 0.5 - 64.0);
                if (a..b).contains(&r) {
                    let p = lumitex::color::linear_premul_to_rgba8(f.get(x, y));
                    sum += (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0;
                    n += 1.0;
                }
            }
        }
        sum / n
    };
    let root = ring(&lt, 48.5, 50.5) / ring(&lt, 45.5, 47.5);
    assert!(
        root >= 0.97,
        "a dark line at the fringe's root: ratio {root:.3}"
    );
    // Against the reference lit by the authoring light through each strand's frame (the
    // light texture's own assumption, so baked lighting is not part of the error): the old
    // build reached 21.46 dB interior, 22.85 dB and SSIM 0.582 in the silhouette band; now
    // 22.83, 23.09 and 0.608. Thresholds about midway: the old light texture fails each.
    let (_, baked, cov_b) = both_lit(SPHERE, d.path(), ReferenceLight::Baked);
    let c = compare(&rgb(&lt), &rgb(&baked), Some(&cov_b)).unwrap();
    let (interior, silhouette) = regions(&c);
    let band_ssim = c.silhouette.unwrap().ssim;
    assert!(interior >= 22.1, "interior vs baked {interior:.2} dB");
    assert!(
        silhouette >= 22.97,
        "silhouette vs baked {silhouette:.2} dB"
    );
    assert!(
        band_ssim >= 0.595,
        "silhouette SSIM vs baked {band_ssim:.4}"
    );
    // Without grafting, the silhouette band shows the background where the fur is.
    let (head, tail) = SPHERE.split_once("[field.edge]").unwrap();
    let (_, object) = tail.split_once("[[object]]").unwrap();
    let bare = format!("{head}[[object]]{object}").replace(
        "silhouette = { shell = 0.18, edge = \"edge\", edge_back = \"edge_back\" }",
        "",
    );
    let (lt_bare, _, _) = both(&bare, d.path());
    let b = compare(&rgb(&lt_bare), &rgb(&reference), Some(&cov)).unwrap();
    assert!(
        b.silhouette.unwrap().psnr < silhouette - 1.0,
        "grafting must bring the silhouette band closer: {:.2} vs {silhouette:.2} dB",
        b.silhouette.unwrap().psnr
    );
}

#[test]
fn file_backed_fields_and_vortices_have_no_reference() {
    let d = tempfile::tempdir().unwrap();
    let text = PLANE.replace(
        "patch = \"fur\"\nres = \"96x96x24x24\"",
        "file = \"fur.lfz\"\n#",
    );
    let text = text
        .lines()
        .filter(|l| !l.starts_with("spp") && !l.starts_with("set"))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.path().join("fur.lfz"), b"not read").unwrap();
    let scene = lumitex::scene::parse(Path::new("f.toml"), d.path(), &text).unwrap();
    let opts = RenderOptions {
        output: Some(d.path().join("o")),
        ..Default::default()
    };
    let e = prepare_reference(&scene, &opts, ReferenceOptions::default())
        .err()
        .expect("an error");
    let msg = e.to_string();
    assert!(
        msg.contains("object 1") && msg.contains("fur.lfz") && e.is_input(),
        "{msg}"
    );
    let vortex = format!("{PLANE}\n[[vortex]]\ncentre = [1, 1]\nstrength = 1\nradius = 0.3\n");
    let scene = lumitex::scene::parse(Path::new("v.toml"), d.path(), &vortex).unwrap();
    let e = prepare_reference(&scene, &opts, ReferenceOptions::default())
        .err()
        .expect("an error");
    assert!(e.to_string().contains("vortex"), "{e}");
    assert!(ReferenceOptions {
        spp: 0,
        light: ReferenceLight::World
    }
    .check()
    .is_err());
}

#[test]
fn reference_frames_are_the_same_on_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let text = at_angle(PLANE, 30.0);
    let scene = lumitex::scene::parse(Path::new("t.toml"), d.path(), &text).unwrap();
    let opts = RenderOptions {
        output: Some(d.path().join("o")),
        ..Default::default()
    };
    let p = prepare_reference(
        &scene,
        &opts,
        ReferenceOptions {
            spp: 2,
            light: ReferenceLight::World,
        },
    )
    .unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| p.render_frame(0, None).unwrap());
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| p.render_frame(0, None).unwrap());
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
}

/// A mesh with UVs grows the same fur as the parametric surface it tessellates: the
/// plane as an OBJ quad (two triangles, UVs = the plane's (s, t)).
#[test]
fn a_uv_mesh_grows_the_same_fur_as_its_parametric_surface() {
    let d = tempfile::tempdir().unwrap();
    let obj = "v -1 0 1\nv 1 0 1\nv 1 0 -1\nv -1 0 -1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 1 0\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n";
    std::fs::write(d.path().join("quad.obj"), obj).unwrap();
    let text = at_angle(PLANE, 30.0);
    let mesh_text = text.replace(
        "surface = \"plane\"",
        &format!("surface = \"{}\"", d.path().join("quad.obj").display()),
    );
    let render = |t: &str| {
        let scene = lumitex::scene::parse(Path::new("m.toml"), d.path(), t).unwrap();
        let opts = RenderOptions {
            output: Some(d.path().join("o")),
            ..Default::default()
        };
        let p = prepare_reference(
            &scene,
            &opts,
            ReferenceOptions {
                spp: 2,
                light: ReferenceLight::World,
            },
        )
        .unwrap();
        p.render_frame(0, None).unwrap()
    };
    let (a, ca, sa) = render(&text);
    let (b, cb, sb) = render(&mesh_text);
    assert_eq!(sa.strands, sb.strands, "the same hairs grow on both");
    let c = compare(&rgb(&a), &rgb(&b), Some(&ca)).unwrap();
    assert!(
        c.whole.psnr > 40.0,
        "mesh vs parametric: {:.2} dB",
        c.whole.psnr
    );
    let covered = |c: &[f32]| c.iter().filter(|&&v| v >= 0.5).count() as f32;
    assert!((covered(&ca) - covered(&cb)).abs() <= 0.01 * covered(&ca));
}

/// Every tile grows every hair of the patch exactly once: on the sphere (one chart, closed
/// in O_u) tiles × hairs; on the banded teapot three layers of charts share O (body,
/// handle, spout), so three times that; on the even teapot every row's own count of tiles —
/// none lost at tile, row or chart edges, none doubled.
#[test]
fn every_tile_grows_each_hair_once() {
    let kind = PatchKind::named("fur").unwrap();
    let light = Lighting::default();
    let prims = one_period(&kind, &light);
    let hairs = prims.strands.prims.len() as u64;
    assert_eq!(
        hairs, 1600,
        "the default fur patch has 40×40 hairs, each one cone"
    );
    // The even teapot's tiles: each row of the pot, handle and spout has its own count.
    let pot = Vec2::new(8.0, 6.0);
    let pot_tiles: i32 = lumitex::surface::shapes::EvenTeapot::new(pot)
        .rows()
        .iter()
        .flat_map(|r| r.around.iter())
        .sum();
    assert!(pot_tiles > 30, "{pot_tiles}");
    for (name, tiles, count) in [
        ("sphere", Vec2::new(8.0, 4.0), 32u64),
        ("teapot-bands", pot, 8 * 6 * 3),
        ("teapot", pot, pot_tiles as u64),
    ] {
        let surface = Surface::named(name).unwrap();
        let input = ObjectInput {
            binding: Binding {
                surface: &surface,
                placement: Placement::IDENTITY,
                tiles,
                uv_origin: Vec2::ZERO,
                uv_size: Vec2::ONE,
                st_height: lumitex::author::request::DEFAULT_HEIGHT,
                st_size: Vec2::splat(1.0 + 2.0 * ST_SPREAD),
                scale: ScaleMap::Constant,
                field: None,
                time: 0.0,
                tangent_light: light.to_light,
            },
            prims: &prims,
            lighting: light,
            base: Vec3::splat(0.3),
        };
        let r = Reference::build(vec![input], Vec3::Y, Vec3::ZERO, ReferenceLight::World).unwrap();
        let want = count * hairs;
        assert_eq!(r.stats.strands, want, "{name}");
        // Strands bend with the surface: at least one segment each, more where it curves.
        assert!(
            r.stats.segments >= want,
            "{name}: {} segments",
            r.stats.segments
        );
    }
}
