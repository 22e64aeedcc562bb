//! Round trips between `.lfz`, `.lif` and image grids; VQ `.lif` decoding from a
//! hand-made codebook; imports of the Stanford, HCI and pattern layouts.

use std::path::Path;

use lumitex::glam::{Vec3, Vec4};
use lumitex::lightfield::container::{decode_lfz, encode_lfz};
use lumitex::lightfield::grid::{export_grid, import_grid, Align, GridFormat, GridGeometry};
use lumitex::lightfield::lif::{decode_lif, encode_lif};
use lumitex::lightfield::{
    self, Camera, Codec, Counts, Filter, LightField, Plane, Slab, SlabGeometry, Viewer,
    WriteOptions,
};

fn field(n_slabs: usize) -> LightField {
    let mut slabs = Vec::new();
    for k in 0..n_slabs {
        let g = SlabGeometry {
            uv: Plane::new(Vec3::new(-0.5, -0.5, k as f32), Vec3::X, Vec3::Y),
            st: Plane::new(
                Vec3::new(-1.0, -1.0, 2.0 + k as f32),
                Vec3::X * 2.0,
                Vec3::Y * 2.0,
            ),
        };
        let c = Counts::new(6, 5, 3, 4);
        let samples = (0..c.len())
            .map(|i| {
                [
                    (i * 11 + k) as u8,
                    (i * 7) as u8,
                    (i / 2) as u8,
                    (i * 3 % 256) as u8,
                ]
            })
            .collect();
        slabs.push(Slab::from_samples(g, c, samples).unwrap());
    }
    let mut lf = LightField::new(slabs);
    lf.metadata.push(("note".into(), "round trip".into()));
    lf
}

fn view(lf: &LightField) -> Vec<u8> {
    let cam = Camera {
        eye: Vec3::new(0.2, 0.1, 4.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        fov_deg: 30.0,
        width: 48,
        height: 40,
    };
    Viewer::new(lf)
        .render(&cam, Filter::Quadrilinear, Vec4::ZERO)
        .unwrap()
        .to_rgba8()
}

#[test]
fn lfz_to_lif_to_grid_and_back_is_lossless() {
    let dir = tempfile::tempdir().unwrap();
    let lf = field(2);
    let a = dir.path().join("a.lfz");
    let b = dir.path().join("b.lif");
    let g = dir.path().join("grid");
    let c = dir.path().join("c.lfz");
    lightfield::save(&a, &lf).unwrap();
    lightfield::save(&b, &lightfield::load(&a).unwrap()).unwrap();
    export_grid(&lightfield::load(&b).unwrap(), &g).unwrap();
    lightfield::save(&c, &import_grid(&g, None, GridGeometry::default()).unwrap()).unwrap();
    let back = lightfield::load(&c).unwrap();
    assert_eq!(back.slabs.len(), 2);
    for (x, y) in back.slabs.iter().zip(&lf.slabs) {
        assert_eq!(x.samples(), y.samples());
        assert_eq!(x.counts(), y.counts());
        let close = |p: Plane, q: Plane| {
            (p.origin - q.origin).length()
                + (p.edge_a - q.edge_a).length()
                + (p.edge_b - q.edge_b).length()
                < 1e-5
        };
        assert!(close(x.geometry.uv, y.geometry.uv) && close(x.geometry.st, y.geometry.st));
    }
    assert_eq!(view(&back), view(&lf));
}

#[test]
fn lif_round_trip_renders_the_same_views() {
    // Views exercise the uv/st naming swap: if the planes were swapped on the way, the
    // geometry and the images would not match.
    let lf = field(1);
    let back = decode_lif(Path::new("x.lif"), &encode_lif(&lf)).unwrap();
    let v = view(&lf);
    assert!(
        v.chunks(4).filter(|p| p[3] > 0).count() > 100,
        "view is empty"
    );
    assert_eq!(view(&back), v);
}

#[test]
fn lfz_raw_and_zstd_agree_and_zstd_compresses() {
    let mut lf = field(1);
    // A compressible slab: constant colour.
    for p in lf.slabs[0].samples_mut() {
        *p = [9, 9, 9, 255];
    }
    let raw = encode_lfz(
        &lf,
        &WriteOptions {
            codec: Codec::Raw,
            ..Default::default()
        },
    )
    .unwrap();
    let z = encode_lfz(&lf, &WriteOptions::default()).unwrap();
    assert!(
        z.len() < raw.len() / 2,
        "zstd {} vs raw {}",
        z.len(),
        raw.len()
    );
    assert_eq!(
        decode_lfz(Path::new("r"), &raw).unwrap().slabs,
        decode_lfz(Path::new("z"), &z).unwrap().slabs
    );
}

/// Builds a VQ `.lif` by hand: lif 2×2 cameras × 4×2 pixels, 2×2×2×2 tiles, 2 codebook
/// entries. Codebook tile 0 is a ramp, tile 1 a different ramp; indices choose tile 1 for
/// the left st tile and 0 for the right.
fn vq_lif(index_override: Option<u16>) -> Vec<u8> {
    let tile = |k: u8| -> Vec<u8> {
        (0..16u8)
            .flat_map(|e| [k * 100 + e, e * 10, k, 255])
            .collect()
    };
    let mut book = tile(0);
    book.extend(tile(1));
    // One camera tile (block 0) holding two st tiles: st tile (ps=0) then (ps=1).
    let idx: Vec<u8> = [index_override.unwrap_or(1), 0]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let header = format!(
        "LIF1.0\n# hand-made VQ test file\ndatasize {}\nbgnlightfield 1\n\
bgnsegment vq 7\n format rgba\n bgnchannel rgba\n  type int8x4\n  offset {}\n  size {}\n endchannel\n tiles 2\n tilesize 2 2 2 2\nendsegment\n\
bgnsegment slab 0\n compression vq 7\n format index\n bgnchannel index\n  type int16\n  offset 0\n  size {}\n endchannel\n\
 samples_uv 2 2\n samples_st 4 2\n\
 geometry_uv -1 -1 2 1 0 0  1 -1 2 1 1 0  1 1 2 1 1 1  -1 1 2 1 0 1\n\
 geometry_st -1 -1 0 1 0 0  1 -1 0 1 1 0  1 1 0 1 1 1  -1 1 0 1 0 1\n\
endsegment\nendlightfield\nendheader\n",
        idx.len() + book.len(),
        idx.len(),
        book.len(),
        idx.len()
    );
    let mut out = header.into_bytes();
    out.push(0);
    out.extend(idx);
    out.extend(book);
    out
}

#[test]
fn vq_lif_decodes_to_the_chosen_codebook_entries() {
    let lf = decode_lif(Path::new("vq.lif"), &vq_lif(None)).unwrap();
    let slab = &lf.slabs[0];
    // lumitex counts: UV = lif st pixels (4x2), ST = lif uv cameras (2x2).
    assert_eq!(slab.counts(), Counts::new(4, 2, 2, 2));
    for (s, t, v, u) in [(0, 0, 0, 0), (1, 0, 1, 1), (0, 1, 0, 2), (1, 1, 1, 3)] {
        // Tile element order ((du·tv + dv)·tt + dt)·ts + ds with du = s, dv = t (cameras),
        // ds = u mod 2, dt = v (pixels); the st tile u/2 = 0 uses entry 1, u/2 = 1 entry 0.
        let e = ((s * 2 + t) * 2 + v) * 2 + (u % 2);
        let k = if u < 2 { 1u8 } else { 0 };
        assert_eq!(
            slab.get(u, v, s, t),
            [k * 100 + e as u8, e as u8 * 10, k, 255],
            "at u{u} v{v} s{s} t{t}"
        );
    }
}

#[test]
fn info_of_a_vq_lif_names_its_codec() {
    // Issue 11.7: `lumitex info` said `codec none` for a VQ .lif.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("vq.lif");
    std::fs::write(&p, vq_lif(None)).unwrap();
    let info = lumitex::lightfield::info::file_info(&p).unwrap();
    assert_eq!(
        info.slabs[0].codec,
        "vq (lightpack: 2 codebook entries of 2x2x2x2)"
    );
    assert!(info.to_string().contains("vq (lightpack"), "{info}");
    // An uncompressed one says none.
    let raw = dir.path().join("raw.lif");
    lumitex::lightfield::save_lif(&raw, &decode_lif(&p, &vq_lif(None)).unwrap()).unwrap();
    assert_eq!(
        lumitex::lightfield::info::file_info(&raw).unwrap().slabs[0].codec,
        "none"
    );
}

#[test]
fn vq_index_past_the_codebook_is_an_error() {
    let e = decode_lif(Path::new("vq.lif"), &vq_lif(Some(5)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("vq.lif") && e.contains("index 5") && e.contains("2 codebook entries"),
        "{e}"
    );
}

fn write_png(path: &Path, w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) {
    let mut img = image::RgbaImage::new(w, h);
    for (x, y, p) in img.enumerate_pixels_mut() {
        *p = image::Rgba(f(x, y));
    }
    img.save(path).unwrap();
}

/// A 5×5 grid of views of one textured plane whose image moves `d` px per camera (a
/// plane off the images' zero-disparity depth), written as a pattern grid.
fn moving_plane_grid(dir: &Path, d: f32) {
    // A smooth texture (a few sinusoids, periods 9–23 px) so that bilinear shifts are exact
    // to a level or two.
    let tex = |x: f32, y: f32| {
        let v = 0.5
            + 0.2 * (x / 9.1 + 0.3).sin() * (y / 13.7).cos()
            + 0.15 * ((x + y) / 17.3 + 1.1).sin()
            + 0.1 * (y / 11.9 - x / 23.0).cos();
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    };
    for t in 0..5u32 {
        for s in 0..5u32 {
            let (ds, dt) = (s as f32 - 2.0, t as f32 - 2.0);
            write_png(&dir.join(format!("v{t}{s}.png")), 96, 96, |x, y| {
                let g = tex(x as f32 - d * ds, y as f32 - d * dt);
                [g, 255 - g, g / 2, 255]
            });
        }
    }
}

#[test]
fn align_auto_finds_the_disparity_that_aligns_the_views() {
    // Issue 11.6: the focal plane estimated from the data. A plane moving 1.5 px per
    // camera: --align auto finds 1.5 and shifts the views so that they agree (within two
    // levels in their middle); without it they differ by about eight.
    let dir = tempfile::tempdir().unwrap();
    moving_plane_grid(dir.path(), 1.5);
    let fmt = GridFormat::Pattern {
        pattern: "v{t}{s}.png".into(),
        ns: 5,
        nt: 5,
    };
    let spread = |lf: &LightField| {
        let s = &lf.slabs[0];
        let mut worst = 0f64;
        for (ss, tt) in [(0u32, 0u32), (4, 0), (0, 4), (4, 4), (1, 3)] {
            let mut sum = 0f64;
            let mut n = 0;
            for v in 20..76 {
                for u in 20..76 {
                    let a = s.get(u, v, ss, tt)[0] as f64;
                    let b = s.get(u, v, 2, 2)[0] as f64;
                    sum += (a - b).abs();
                    n += 1;
                }
            }
            worst = worst.max(sum / n as f64);
        }
        worst
    };
    let plain = import_grid(dir.path(), Some(fmt.clone()), GridGeometry::default()).unwrap();
    assert!(spread(&plain) > 5.0, "{}", spread(&plain));
    assert!(plain.metadata.iter().all(|(k, _)| k != "aligned"));
    let auto = GridGeometry {
        align: Some(Align::Auto),
        ..Default::default()
    };
    let lf = import_grid(dir.path(), Some(fmt.clone()), auto).unwrap();
    let note = &lf.metadata.iter().find(|(k, _)| k == "aligned").unwrap().1;
    let d: f32 = note
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap();
    assert!((d - 1.5).abs() < 0.1, "{note}");
    assert!(spread(&lf) < 2.0, "{} ({note})", spread(&lf));
    // A given disparity is used as given; 0 changes nothing.
    let zero = GridGeometry {
        align: Some(Align::Shift(0.0)),
        ..Default::default()
    };
    let z = import_grid(dir.path(), Some(fmt), zero).unwrap();
    assert_eq!(z.slabs[0].samples(), plain.slabs[0].samples());
    // A grid of views one pixel wide and 300 tall (thinner than the reduction's box):
    // no out-of-bounds read; nothing to align along a single column, so a finite answer.
    let counts = Counts::new(1, 300, 3, 1);
    let thin = vec![[128u8, 64, 32, 255]; counts.len()];
    assert!(lumitex::lightfield::grid::estimate_disparity(counts, &thin).is_finite());
}

#[test]
fn stanford_archive_names_give_grid_and_camera_extent() {
    let dir = tempfile::tempdir().unwrap();
    for row in 0..2u32 {
        for col in 0..3u32 {
            let name = format!(
                "out_{row:02}_{col:02}_{:.6}_{:.6}.png",
                10.0 * row as f32 - 5.0,
                20.0 * col as f32
            );
            write_png(&dir.path().join(name), 4, 3, |x, y| {
                [
                    (x * 50) as u8,
                    (y * 80) as u8,
                    (row * 3 + col) as u8 * 20,
                    255,
                ]
            });
        }
    }
    let lf = import_grid(
        dir.path(),
        None,
        GridGeometry {
            focus: Some(100.0),
            ..Default::default()
        },
    )
    .unwrap();
    let s = &lf.slabs[0];
    assert_eq!(s.counts(), Counts::new(4, 3, 3, 2));
    assert_eq!(s.get(2, 1, 2, 1), [100, 80, 100, 255]);
    // Cameras 20 apart in x, 10 in y: the ST plane spans 3·20 × 2·10, at z = focus.
    assert!(
        (s.geometry.st.edge_a.length() - 60.0).abs() < 1e-3,
        "{:?}",
        s.geometry.st
    );
    assert!((s.geometry.st.edge_b.length() - 20.0).abs() < 1e-3);
    assert!((s.geometry.st.origin.z - 100.0).abs() < 1e-3);
    // Missing image.
    std::fs::remove_file(dir.path().join("out_01_01_5.000000_20.000000.png")).unwrap();
    let e = import_grid(dir.path(), None, GridGeometry::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing grid image out_01_01"), "{e}");
}

#[test]
fn hci_parameters_give_the_focal_plane() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("parameters.cfg"),
        "[intrinsics]\nimage_resolution_x_px = 8\nimage_resolution_y_px = 4\nfocal_length_mm = 100\nsensor_size_mm = 35\n\n[extrinsics]\nnum_cams_x = 3\nnum_cams_y = 3\nbaseline_mm = 90.0\nfocus_distance_m = 2.0\n",
    )
    .unwrap();
    for i in 0..9u32 {
        write_png(
            &dir.path().join(format!("input_Cam{i:03}.png")),
            8,
            4,
            |x, _| [i as u8, x as u8, 0, 255],
        );
    }
    let lf = import_grid(dir.path(), None, GridGeometry::default()).unwrap();
    let s = &lf.slabs[0];
    assert_eq!(s.counts(), Counts::new(8, 4, 3, 3));
    assert_eq!(s.get(5, 0, 1, 2)[..2], [7, 5]); // camera 7 = row 2, column 1
    assert!((s.geometry.uv.edge_a.length() - 0.7).abs() < 1e-5); // 35/100·2 m
    assert!((s.geometry.uv.edge_b.length() - 0.35).abs() < 1e-5);
    assert!((s.geometry.st.edge_a.length() - 0.27).abs() < 1e-5); // 3 × 90 mm
    assert!((s.geometry.st.origin.z - 2.0).abs() < 1e-6);
    // parameters.cfg sets the geometry: overrides are refused, not ignored (issue 11.6).
    for (geom, flag) in [
        (
            GridGeometry {
                focus: Some(3.0),
                ..Default::default()
            },
            "--focus",
        ),
        (
            GridGeometry {
                uv_size: Some((2.0, 2.0)),
                st_size: Some((1.0, 1.0)),
                ..Default::default()
            },
            "--st-size, --uv-size",
        ),
        (
            GridGeometry {
                align: Some(Align::Auto),
                ..Default::default()
            },
            "--align",
        ),
    ] {
        let e = import_grid(dir.path(), None, geom).unwrap_err().to_string();
        assert!(
            e.contains(flag) && e.contains("parameters.cfg") && e.contains("HCI"),
            "{e}"
        );
    }
    // What identifies the data, not the folder: the same images from another folder give
    // the same metadata.
    let copy = tempfile::tempdir().unwrap();
    for e in std::fs::read_dir(dir.path()).unwrap().flatten() {
        std::fs::copy(e.path(), copy.path().join(e.file_name())).unwrap();
    }
    let again = import_grid(copy.path(), None, GridGeometry::default()).unwrap();
    assert_eq!(lf.metadata, again.metadata);
    let source = lf.meta("source").unwrap();
    assert!(
        source.contains("HCI") && source.contains("fnv1a") && !source.contains('/'),
        "{source}"
    );
    // A portrait grid: the sensor spans the larger side, the height (HCI's generator).
    let tall = tempfile::tempdir().unwrap();
    std::fs::write(
        tall.path().join("parameters.cfg"),
        "image_resolution_x_px = 4\nimage_resolution_y_px = 8\nfocal_length_mm = 100\nsensor_size_mm = 35\nnum_cams_x = 2\nnum_cams_y = 2\nbaseline_mm = 90.0\nfocus_distance_m = 2.0\n",
    )
    .unwrap();
    for i in 0..4u32 {
        write_png(
            &tall.path().join(format!("input_Cam{i:03}.png")),
            4,
            8,
            |_, _| [9, 9, 9, 255],
        );
    }
    let t = import_grid(tall.path(), None, GridGeometry::default()).unwrap();
    let g = t.slabs[0].geometry;
    assert!((g.uv.edge_b.length() - 0.7).abs() < 1e-5, "{g:?}");
    assert!((g.uv.edge_a.length() - 0.35).abs() < 1e-5, "{g:?}");
    // A camera of the wrong size is named in the error.
    write_png(&dir.path().join("input_Cam004.png"), 7, 4, |_, _| [0; 4]);
    let e = import_grid(dir.path(), None, GridGeometry::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("input_Cam004.png") && e.contains("7x4"), "{e}");
}

#[test]
fn pattern_import_with_flags() {
    let dir = tempfile::tempdir().unwrap();
    for t in 0..2u32 {
        for s in 0..4u32 {
            write_png(
                &dir.path().join(format!("c{t}-{s:02}.png")),
                2,
                2,
                |x, y| [s as u8, t as u8, (x + 2 * y) as u8, 200],
            );
        }
    }
    let fmt = GridFormat::Pattern {
        pattern: "c{t}-{s:02}.png".into(),
        ns: 4,
        nt: 2,
    };
    let geom = GridGeometry {
        focus: Some(3.0),
        st_size: Some((4.0, 2.0)),
        uv_size: Some((1.0, 1.0)),
        align: None,
    };
    let lf = import_grid(dir.path(), Some(fmt.clone()), geom).unwrap();
    assert_eq!(lf.slabs[0].get(1, 1, 3, 1), [3, 1, 3, 200]);
    assert!((lf.slabs[0].geometry.st.edge_a.length() - 4.0).abs() < 1e-6);
    let bad = GridFormat::Pattern {
        pattern: "c{t}-{s:02}.png".into(),
        ns: 5,
        nt: 2,
    };
    let e = import_grid(dir.path(), Some(bad), geom)
        .unwrap_err()
        .to_string();
    assert!(e.contains("c0-04.png") && e.contains("missing"), "{e}");
}

#[test]
fn absurd_camera_grids_are_refused_before_allocation() {
    let dir = tempfile::tempdir().unwrap();
    write_png(
        &dir.path().join("out_99999_99999_0.0_0.0.png"),
        2,
        2,
        |_, _| [0; 4],
    );
    let e = import_grid(dir.path(), None, GridGeometry::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("exceeds the limit") && e.contains("cameras"),
        "{e}"
    );
    let fmt = GridFormat::Pattern {
        pattern: "c{s}_{t}.png".into(),
        ns: 100_000,
        nt: 100_000,
    };
    let e = import_grid(dir.path(), Some(fmt), GridGeometry::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("exceeds the limit"), "{e}");
}

#[test]
fn hemisphere_slabs_round_trip_through_lfz_and_grids_and_lif_refuses_them() {
    use lumitex::author::capture::hemisphere_texture_geometry;
    let c = Counts::new(4, 3, 4, 4);
    let samples = (0..c.len())
        .map(|i| [(i * 7) as u8, (i * 3) as u8, i as u8, 255])
        .collect();
    let lf = LightField::new(vec![Slab::from_samples(
        hemisphere_texture_geometry(0.4, 0.5),
        c,
        samples,
    )
    .unwrap()]);
    let z = encode_lfz(&lf, &WriteOptions::default()).unwrap();
    let back = decode_lfz(Path::new("h.lfz"), &z).unwrap();
    assert_eq!(back.slabs[0].geometry, lf.slabs[0].geometry);
    assert_eq!(back.slabs[0].samples(), lf.slabs[0].samples());
    let dir = tempfile::tempdir().unwrap();
    let g = dir.path().join("grid");
    export_grid(&lf, &g).unwrap();
    let again = import_grid(&g, None, GridGeometry::default()).unwrap();
    assert_eq!(again.slabs[0].geometry, lf.slabs[0].geometry);
    let e = lightfield::save(&dir.path().join("h.lif"), &lf)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("h.lif") && e.contains("slab[0].st") && e.contains("hemisphere"),
        "{e}"
    );
    assert!(!dir.path().join("h.lif").exists());
    // An unknown plane kind in a file is named.
    let side = g.join("lumitex-grid.txt");
    let text = std::fs::read_to_string(&side).unwrap();
    let st_line = text.lines().find(|l| l.starts_with("st ")).unwrap();
    assert!(st_line.ends_with(" 2"), "{st_line}");
    let bad = text.replace(st_line, &format!("{} 7", &st_line[..st_line.len() - 2]));
    std::fs::write(&side, bad).unwrap();
    let e = import_grid(&g, None, GridGeometry::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("plane kind 7") && e.contains("hemisphere"),
        "{e}"
    );
}
