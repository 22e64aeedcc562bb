//! The ray tracer and procedural authoring (thesis 3.1).

use lumitex::author::capture::{capture_slab_aa, texture_geometry};
use lumitex::author::patch::{fur_scene, FurParams, Lighting};
use lumitex::author::request::{author, AuthorRequest, PatchKind};
use lumitex::color::linear_premul_to_rgba8;
use lumitex::glam::{Vec2, Vec3};
use lumitex::lightfield::{sample_position, Counts, LightField, Plane, Ray, SlabGeometry};
use lumitex::rng::Rng;
use lumitex::trace::shade::analytic_texture;
use lumitex::trace::{Colour, Material, Mesh, SceneBuilder, Shape};

#[test]
fn bvh_hits_equal_brute_force_on_random_rays() {
    // A fur patch (cones, a skin quad) plus a random triangle mesh and some discs.
    let mut b = fur_scene(
        &FurParams {
            density: 20.0,
            ..Default::default()
        },
        &Lighting::default(),
        0.3,
    );
    let mut rng = Rng::keyed(7, 1, 0);
    let mut mesh = Mesh::default();
    for i in 0..300u32 {
        let c = Vec3::new(
            rng.next_f32() * 1.6 - 0.3,
            rng.next_f32() * 1.6 - 0.3,
            rng.next_f32() * 0.5,
        );
        for _ in 0..3 {
            mesh.positions.push(
                c + Vec3::new(
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                ) * 0.15,
            );
        }
        mesh.triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let m = b.material(Material::plastic(Vec3::ONE));
    b.add_mesh(mesh, m);
    b.add(
        Shape::Disc {
            centre: Vec3::new(0.5, 0.5, 0.3),
            normal: Vec3::new(0.3, 0.1, 1.0).normalize(),
            radius: 0.1,
        },
        m,
        9,
    );
    let s = b.build();
    let (mut hits, mut n) = (0, 0);
    for i in 0..4000 {
        let mut r = Rng::keyed(11, 2, i);
        let o = Vec3::new(
            r.next_f32() * 2.0 - 0.5,
            r.next_f32() * 2.0 - 0.5,
            0.1 + r.next_f32() * 1.5,
        );
        let target = Vec3::new(
            r.next_f32() * 1.4 - 0.2,
            r.next_f32() * 1.4 - 0.2,
            r.next_f32() * 0.2,
        );
        let ray = Ray::new(o, target - o);
        let a = s.closest(&ray, 0.0, f32::INFINITY);
        let b = s.closest_brute_force(&ray, 0.0, f32::INFINITY);
        match (a, b) {
            (Some(a), Some(b)) => {
                assert!(
                    (a.t - b.t).abs() <= 1e-5 * a.t.max(1.0),
                    "ray {i}: bvh t {} vs brute {}",
                    a.t,
                    b.t
                );
                hits += 1;
            }
            (None, None) => {}
            (a, b) => panic!("ray {i}: bvh {a:?} vs brute force {b:?}"),
        }
        n += 1;
    }
    assert!(hits > n / 2, "too few hits to mean anything: {hits} of {n}");
    assert!(s.primitives().len() > 1000);
}

#[test]
fn capturing_a_flat_textured_plane_gives_the_texture_from_every_camera() {
    let mut b = SceneBuilder::default();
    let m = b.material(Material::constant(Colour::Analytic));
    b.add(
        Shape::Quad {
            origin: Vec3::new(-2.0, -2.0, 0.0),
            edge_a: Vec3::X * 5.0,
            edge_b: Vec3::Y * 5.0,
        },
        m,
        0,
    );
    let s = b.build();
    let g = texture_geometry(1.0, 0.5);
    let c = Counts::new(24, 24, 4, 4);
    let slab = capture_slab_aa(g, c, 1, 3, None, |r| s.radiance(r)).unwrap();
    for t in 0..c.nt {
        for st in 0..c.ns {
            for v in 0..c.nv {
                for u in 0..c.nu {
                    // The quad's (a, b) coordinates: (x + 2) / 5; UV sample (u, v) sits at x = (u + 0.5) / nu
                    // only with jitter 0; with 1x1 stratified jitter the texture is sampled inside the footprint,
                    // so compare with tolerance of the texture's change across one sample.
                    let (x, y) = (sample_position(u, c.nu), sample_position(v, c.nv));
                    let want = linear_premul_to_rgba8(
                        analytic_texture(Vec2::new((x + 2.0) / 5.0, (y + 2.0) / 5.0)).extend(1.0),
                    );
                    let got = slab.get(u, v, st, t);
                    for k in 0..3 {
                        assert!(
                            (got[k] as i32 - want[k] as i32).abs() <= 4,
                            "({u},{v},{st},{t}) channel {k}: {got:?} vs {want:?}"
                        );
                    }
                    assert_eq!(got[3], 255);
                }
            }
        }
    }
}

fn vertical_view(p: FurParams, n: u32) -> Vec<[u8; 4]> {
    // An orthographic camera straight down (ST plane at infinity): a periodic patch must
    // then join itself seamlessly when tiled.
    let g = SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: Plane {
            origin: Vec3::new(-0.5, -0.5, 10.0),
            edge_a: Vec3::X,
            edge_b: Vec3::Y,
            kind: lumitex::lightfield::PlaneKind::AtInfinity,
        },
    };
    let s = fur_scene(&p, &Lighting::default(), 0.3).build();
    capture_slab_aa(g, Counts::new(n, n, 1, 1), 2, 1, None, |r| s.radiance(r))
        .unwrap()
        .samples()
        .to_vec()
}

/// Mean absolute colour step across the tile seam (last column → first column, last row →
/// first row) divided by the mean step between neighbouring columns/rows inside.
fn seam_ratio(img: &[[u8; 4]], n: usize) -> f64 {
    let d = |a: [u8; 4], b: [u8; 4]| {
        (0..3)
            .map(|k| (a[k] as f64 - b[k] as f64).abs())
            .sum::<f64>()
    };
    let (mut seam, mut inside, mut ni) = (0.0, 0.0, 0.0);
    for i in 0..n {
        seam += d(img[i * n + n - 1], img[i * n]) + d(img[(n - 1) * n + i], img[i]);
        for j in 0..n - 1 {
            inside +=
                d(img[i * n + j], img[i * n + j + 1]) + d(img[j * n + i], img[(j + 1) * n + i]);
            ni += 2.0;
        }
    }
    (seam / (2.0 * n as f64)) / (inside / ni)
}

#[test]
fn the_fur_patch_is_periodic_and_tiles_without_seams() {
    let n = 96;
    let fur = |seed| FurParams {
        density: 24.0,
        seed,
        ..Default::default()
    };
    let a = vertical_view(fur(1), n);
    let periodic = seam_ratio(&a, n as usize);
    // The control: the same picture with its first row and column from an unrelated
    // patch (another seed) — a seam the measure must see. (A patch made with
    // `periodic=false` was the control once; seen from above with exact hair hits, its
    // cut edges differ from the periodic patch's only where a hair leans across them.)
    let b = vertical_view(fur(2), n);
    let n = n as usize;
    let mut joined = a.clone();
    for i in 0..n {
        joined[i] = b[i];
        joined[i * n] = b[i * n];
    }
    let cut = seam_ratio(&joined, n);
    eprintln!("seam / inside: periodic {periodic:.3}, unrelated edge {cut:.3}");
    assert!(periodic < 1.1, "periodic patch shows a seam: {periodic}");
    assert!(
        cut > periodic * 1.2,
        "an unrelated edge should show ({cut} vs {periodic})"
    );
}

fn small_request() -> AuthorRequest {
    let mut k = PatchKind::named("fur").unwrap();
    k.set("density", "16").unwrap();
    let mut r = AuthorRequest::new(k);
    r.counts = Counts::new(16, 16, 3, 3);
    r
}

#[test]
fn authoring_is_deterministic_on_one_and_two_threads() {
    let req = small_request();
    let run = |threads: usize| -> LightField {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| author(&req, None).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.slabs[0].samples(), b.slabs[0].samples());
    let mut other = req.clone();
    other.seed = 9;
    assert_ne!(
        author(&other, None).unwrap().slabs[0].samples(),
        a.slabs[0].samples(),
        "the seed changes nothing"
    );
}

#[test]
fn every_patch_kind_authors_something_plausible() {
    for name in ["fur", "wicker", "grass", "fur-edge"] {
        let mut r = AuthorRequest::new(PatchKind::named(name).unwrap());
        r.counts = Counts::new(24, 24, 2, 2);
        r.spp = 1;
        let lf = author(&r, None).unwrap();
        let px = lf.slabs[0].samples();
        let opaque = px.iter().filter(|p| p[3] == 255).count() as f32 / px.len() as f32;
        let mean: f32 = px
            .iter()
            .map(|p| p[0] as f32 + p[1] as f32 + p[2] as f32)
            .sum::<f32>()
            / px.len() as f32;
        if name == "fur-edge" {
            // Coverage: partly transparent (fur tips against the background).
            assert!(
                opaque < 0.9 && opaque > 0.05,
                "{name}: opaque fraction {opaque}"
            );
        } else {
            assert!(
                opaque > 0.99,
                "{name}: the patch should cover the UV plane ({opaque})"
            );
        }
        assert!(mean > 30.0, "{name}: too dark ({mean})");
        assert_eq!(lf.meta("patch"), Some(name));
    }
}

#[test]
fn shadows_darken_the_fur() {
    use lumitex::author::request::ViewParam;
    // Views near the normal, where the fur's depth (and its shadow) shows most: the thesis's
    // plane high above the patch, and the hemisphere's pole.
    for (st, counts) in [
        (ViewParam::Plane, Counts::new(24, 24, 3, 3)),
        (ViewParam::Hemisphere, Counts::new(24, 24, 1, 1)),
    ] {
        let mut r = AuthorRequest::new(PatchKind::named("fur").unwrap());
        r.counts = counts;
        r.st = st;
        r.height = 1.0;
        let lit = author(&r, None).unwrap();
        r.lighting.shadows = false;
        let unshadowed = author(&r, None).unwrap();
        let sum = |lf: &LightField| {
            lf.slabs[0]
                .samples()
                .iter()
                .map(|p| p[0] as u64 + p[1] as u64 + p[2] as u64)
                .sum::<u64>()
        };
        assert!(
            sum(&lit) < sum(&unshadowed) * 95 / 100,
            "{st:?}: self-shadowing should darken the fur: {} vs {}",
            sum(&lit),
            sum(&unshadowed)
        );
    }
}

#[test]
fn crop_captures_only_the_inner_patch() {
    let mut r = small_request();
    r.crop = 0.1;
    let lf = author(&r, None).unwrap();
    let uv = lf.slabs[0].geometry.uv;
    assert!(
        (uv.origin - Vec3::new(0.1, 0.1, 0.0)).length() < 1e-6 && (uv.edge_a.x - 0.8).abs() < 1e-6
    );
    r.crop = 0.5;
    assert!(author(&r, None).unwrap_err().to_string().contains("crop"));
}

#[test]
fn the_edge_fields_base_row_is_opaque() {
    // Issue 11.7: cameras above the roots see below them, where the surface is; without
    // the skin the base row was partly transparent (the white line under Fig 4.10).
    let mut r = AuthorRequest::new(PatchKind::named("fur-edge").unwrap());
    r.counts = Counts::new(32, 16, 4, 4);
    r.spp = 1;
    let lf = author(&r, None).unwrap();
    let s = &lf.slabs[0];
    let c = s.counts();
    for t in 0..c.nt {
        for st in 0..c.ns {
            let mean = (0..c.nu).map(|u| s.get(u, 0, st, t)[3] as u32).sum::<u32>() / c.nu;
            assert!(mean >= 250, "camera ({st}, {t}): base row alpha {mean}");
        }
    }
    // The tips still thin out against the background.
    let top = (0..c.nu)
        .map(|u| s.get(u, c.nv - 1, 1, 1)[3] as u32)
        .sum::<u32>()
        / c.nu;
    assert!(top < 128, "tips {top}");
}

/// The grid's march (the default) against the BVH's any-hit traversal (the reference):
/// camera rays composite the same hits in the same order, so the fields agree to the byte
/// except where the BVH's box culling loses a grazing hit (measured: 2 samples in 10⁶ at
/// 64×64×16×16; the grid then agrees with testing every primitive, see `trace::grid`),
/// and shadow rays multiply the same factors in another order (a few ulps).
#[test]
fn the_grid_traversal_authors_the_bvh_s_field() {
    use lumitex::author::request::{author_with, AuthorOptions, Traversal};
    let with = |traversal| AuthorOptions {
        traversal,
        ..Default::default()
    };
    for shadows in [false, true] {
        let mut req = AuthorRequest::new(PatchKind::named("fur").unwrap());
        req.counts = Counts::new(32, 32, 6, 6);
        req.lighting.shadows = shadows;
        let grid = author_with(&req, None, with(Traversal::Grid)).unwrap();
        let bvh = author_with(&req, None, with(Traversal::Bvh)).unwrap();
        let (a, b) = (grid.slabs[0].samples(), bvh.slabs[0].samples());
        let differ = a.iter().zip(b).filter(|(x, y)| x != y).count();
        let far = a
            .iter()
            .zip(b)
            .filter(|(x, y)| x.iter().zip(y.iter()).any(|(p, q)| p.abs_diff(*q) > 1))
            .count();
        let n = a.len() as f64;
        assert!(
            (differ as f64) < n * 2e-3 && (far as f64) < n * 2e-4,
            "shadows {shadows}: {differ} of {n} samples differ, {far} by more than one code"
        );
        assert_eq!(grid.metadata, bvh.metadata);
    }
}

/// Each ST camera's binned view (the default traversal) against the grid's march: the
/// same hits in the same order for every ray, so the same field to the byte — for fur
/// (shadows mapped, traced and off), a relightable capture, wicker, grass, the plane ST
/// parameterisation and a cropped patch; the edge field's cameras sit at points and march
/// the grid either way.
#[test]
fn the_binned_cameras_author_the_grid_s_field_to_the_byte() {
    use lumitex::author::request::{author_with, AuthorOptions, Shadows, Traversal, ViewParam};
    let run = |req: &AuthorRequest, traversal, shadows| {
        let opts = AuthorOptions { traversal, shadows };
        author_with(req, None, opts).unwrap()
    };
    let fur = || AuthorRequest::new(PatchKind::named("fur").unwrap());
    let mut cases = Vec::new();
    for shadows in [Shadows::Map, Shadows::Traced] {
        let mut r = fur();
        r.counts = Counts::new(24, 24, 6, 6);
        cases.push((r, shadows));
    }
    let mut r = fur();
    r.counts = Counts::new(16, 16, 6, 6);
    r.lighting.shadows = false;
    cases.push((r, Shadows::Map));
    let mut r = fur();
    r.counts = Counts::new(12, 12, 4, 4);
    r.lights = 6;
    cases.push((r, Shadows::Map));
    for name in ["wicker", "grass", "fur-edge"] {
        let mut r = AuthorRequest::new(PatchKind::named(name).unwrap());
        r.counts = Counts::new(16, 16, 5, 5);
        cases.push((r, Shadows::Map));
    }
    let mut r = fur();
    r.counts = Counts::new(16, 16, 5, 5);
    r.st = ViewParam::Plane;
    cases.push((r, Shadows::Map));
    let mut r = fur();
    r.counts = Counts::new(16, 16, 5, 5);
    r.crop = 0.2;
    if let PatchKind::Fur(p) = &mut r.patch {
        p.periodic = false;
    }
    cases.push((r, Shadows::Map));
    for (req, shadows) in &cases {
        let bins = run(req, Traversal::Bins, *shadows);
        let grid = run(req, Traversal::Grid, *shadows);
        assert!(
            bins == grid,
            "{} {:?} {shadows:?}: the binned field differs from the grid's",
            req.patch.name(),
            req.counts
        );
    }
    assert_eq!(
        author(&cases[0].0, None).unwrap(),
        run(&cases[0].0, Traversal::Bins, Shadows::Map),
        "bins are the default"
    );
}

/// The deep opacity map (the default for periodic fur) against traced shadows: close to
/// them, unbiased, and much closer than no shadows at all.
#[test]
fn fur_shadows_from_the_map_stay_close_to_traced_shadows() {
    use lumitex::author::request::{author_with, AuthorOptions, Shadows};
    let mut req = AuthorRequest::new(PatchKind::named("fur").unwrap());
    req.counts = Counts::new(48, 48, 6, 6);
    let with = |shadows| AuthorOptions {
        shadows,
        ..Default::default()
    };
    let traced = author_with(&req, None, with(Shadows::Traced)).unwrap();
    let map = author_with(&req, None, with(Shadows::Map)).unwrap();
    assert_eq!(author(&req, None).unwrap(), map, "the map is the default");
    req.lighting.shadows = false;
    let none = author(&req, None).unwrap();
    let (t, m, n) = (
        traced.slabs[0].samples(),
        map.slabs[0].samples(),
        none.slabs[0].samples(),
    );
    let psnr = lumitex::lightfield::vq::psnr;
    let bias: f64 = t
        .iter()
        .zip(m)
        .map(|(a, b)| {
            (0..3)
                .map(|c| f64::from(b[c]) - f64::from(a[c]))
                .sum::<f64>()
        })
        .sum::<f64>()
        / (t.len() * 3) as f64;
    // Measured: map 41.7 dB from traced, +0.31 codes (the map of vertical columns: 41.9 dB,
    // +0.09); no shadows 35.4 dB.
    assert!(psnr(t, m) > 39.0, "map {} dB", psnr(t, m));
    assert!(
        psnr(t, m) > psnr(t, n) + 4.0,
        "map {} vs none {}",
        psnr(t, m),
        psnr(t, n)
    );
    assert!(bias.abs() < 1.0, "map brighter by {bias} codes");
    assert_ne!(t, m);
}
