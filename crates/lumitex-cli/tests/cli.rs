//! The real `lumitex` binary, run in a temporary folder.

use std::path::Path;
use std::process::{Command, Output};

use lumitex::demo::{demo_field, demo_geometry};
use lumitex::lightfield::{self, Counts};

fn lumitex(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lumitex"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run lumitex")
}

fn succeeds(dir: &Path, args: &[&str]) -> Output {
    let o = lumitex(dir, args);
    assert!(
        o.status.success(),
        "lumitex {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Standard output of a successful run.
fn ok(dir: &Path, args: &[&str]) -> String {
    String::from_utf8_lossy(&succeeds(dir, args).stdout).to_string()
}

fn fails(dir: &Path, args: &[&str], code: i32, want: &[&str]) {
    let o = lumitex(dir, args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "lumitex {args:?}: {err}");
    for w in want {
        assert!(
            err.contains(w),
            "lumitex {args:?}: stderr lacks '{w}': {err}"
        );
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn small(dir: &Path) {
    let lf = demo_field(Counts::new(32, 32, 6, 6)).unwrap();
    lightfield::save(&dir.join("small.lfz"), &lf).unwrap();
}

#[test]
fn lightfield_demo_writes_views_and_a_light_field() {
    let d = tempfile::tempdir().unwrap();
    let out = ok(d.path(), &["demo", "lightfield"]);
    assert!(out.contains("out/demo/view_0.png"), "{out}");
    let img = image::open(d.path().join("out/demo/view_2.png"))
        .unwrap()
        .to_rgba8();
    assert_eq!(img.dimensions(), (320, 320));
    // The centre of the middle view looks at the sphere: warm colours, opaque.
    let c = img.get_pixel(160, 150);
    assert!(c[0] > c[2] && c[3] == 255, "{c:?}");
    let info = ok(d.path(), &["info", "out/demo/demo.lfz"]);
    assert!(
        info.contains("128x128x16x16") && info.contains("checksums: ok"),
        "{info}"
    );
}

#[test]
fn view_renders_requested_size_and_filters_differ() {
    let d = tempfile::tempdir().unwrap();
    small(d.path());
    let cam = [
        "--eye",
        "0.3,-0.5,2.5",
        "--look-at",
        "0,0,0.2",
        "--size",
        "64x48",
    ];
    let mut a = vec!["view", "small.lfz", "-o", "q.png"];
    a.extend(cam);
    ok(d.path(), &a);
    let mut b = vec!["view", "small.lfz", "--filter", "nearest", "-o", "n.png"];
    b.extend(cam);
    ok(d.path(), &b);
    let q = image::open(d.path().join("q.png")).unwrap().to_rgba8();
    let n = image::open(d.path().join("n.png")).unwrap().to_rgba8();
    assert_eq!(q.dimensions(), (64, 48));
    assert_ne!(q.as_raw(), n.as_raw());
    assert!(q.pixels().filter(|p| p[3] == 255).count() > 64 * 48 / 2);
}

#[test]
fn bad_flags_and_files_exit_2_naming_the_problem_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    small(d.path());
    fails(
        d.path(),
        &[
            "view",
            "small.lfz",
            "--eye",
            "0,0,2",
            "--look-at",
            "0,0,0",
            "--fov",
            "200",
            "-o",
            "x.png",
        ],
        2,
        &["fov", "200"],
    );
    fails(
        d.path(),
        &[
            "view",
            "small.lfz",
            "--eye",
            "0,0",
            "--look-at",
            "0,0,0",
            "-o",
            "x.png",
        ],
        2,
        &["--eye", "X,Y,Z"],
    );
    fails(
        d.path(),
        &[
            "view",
            "nothere.lfz",
            "--eye",
            "0,0,2",
            "--look-at",
            "0,0,0",
            "-o",
            "x.png",
        ],
        2,
        &["nothere.lfz"],
    );
    let mut bytes = std::fs::read(d.path().join("small.lfz")).unwrap();
    let n = bytes.len();
    bytes[n - 100] ^= 1;
    std::fs::write(d.path().join("bad.lfz"), &bytes).unwrap();
    fails(
        d.path(),
        &[
            "view",
            "bad.lfz",
            "--eye",
            "0,0,2",
            "--look-at",
            "0,0,0",
            "-o",
            "x.png",
        ],
        2,
        &["bad.lfz", "checksum"],
    );
    fails(d.path(), &["convert", "bad.lfz", "y.lif"], 2, &["bad.lfz"]);
    fails(
        d.path(),
        &["bench", "--texture", "--variant", "windy"],
        2,
        &[
            "variant",
            "windy",
            "wind, silhouettes, texture, wind-only, still, fast-wind, fast-still, fast-wind-only, fast-texture, fast-untextured, untextured",
        ],
    );
    fails(d.path(), &["bench", "--variant", "wind"], 2, &["--texture"]);
    // info reports every chunk, then ends with status 2 for a damaged file.
    let o = lumitex(d.path(), &["info", "bad.lfz"]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("BAD chunk"), "{info}");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.lfz: checksums: 1 chunk(s)"));
    assert!(!d.path().join("x.png").exists() && !d.path().join("y.lif").exists());
    let leftovers: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".part"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn compress_writes_each_codec_and_info_names_it() {
    let d = tempfile::tempdir().unwrap();
    small(d.path());
    let mut psnr = Vec::new();
    for codec in ["vq", "avq"] {
        let out = format!("{codec}.lfz");
        let json = ok(
            d.path(),
            &[
                "compress",
                "small.lfz",
                &out,
                "--codec",
                codec,
                "--codebook",
                "64",
                "--json",
            ],
        );
        let (ratio, p) = (json_num(&json, "ratio"), json_num(&json, "psnr"));
        assert!(ratio > 10.0 && p > 15.0 && p < 60.0, "{json}");
        psnr.push(p);
        let info = ok(d.path(), &["info", &out]);
        assert!(
            info.contains(&format!("codec {codec} (64 codewords of 2x2x2x2")),
            "{info}"
        );
        // The field reads back to the PSNR the command printed.
        let q = lightfield::load(&d.path().join(&out)).unwrap();
        let raw = lightfield::load(&d.path().join("small.lfz")).unwrap();
        let dec = lumitex::lightfield::vq::decompress(&q).unwrap();
        let measured =
            lumitex::lightfield::vq::psnr(raw.slabs[0].samples(), dec.slabs[0].samples());
        assert!(
            (f64::from(measured) - p).abs() < 0.01,
            "{measured} vs {json}"
        );
    }
    fails(
        d.path(),
        &["compress", "small.lfz", "x.lfz", "--codec", "jpeg"],
        2,
        &["jpeg", "avq"],
    );
    assert!(!d.path().join("x.lfz").exists());
}

#[test]
fn convert_export_import_sheet_round_trip() {
    let d = tempfile::tempdir().unwrap();
    small(d.path());
    ok(d.path(), &["convert", "small.lfz", "small.lif"]);
    ok(d.path(), &["export", "small.lif", "grid"]);
    assert!(d.path().join("grid/slab0/st_0005_0005.png").is_file());
    assert!(d.path().join("grid/slab0/sheet.png").is_file());
    let out = ok(d.path(), &["import", "grid", "-o", "back.lfz"]);
    assert!(out.contains("36 ST images of 32x32"), "{out}");
    let a = lightfield::load(&d.path().join("small.lfz")).unwrap();
    let b = lightfield::load(&d.path().join("back.lfz")).unwrap();
    assert_eq!(a.slabs[0].samples(), b.slabs[0].samples());
    assert_eq!(b.slabs[0].geometry, demo_geometry());
    ok(
        d.path(),
        &["sheet", "back.lfz", "--max-size", "100", "-o", "sheet.png"],
    );
    let s = image::open(d.path().join("sheet.png")).unwrap();
    assert!(s.width() <= 100 && s.width() >= 6 * 5, "{}", s.width());
    // Pattern import of the exported images, geometry from flags.
    let out = ok(
        d.path(),
        &[
            "import",
            "grid/slab0",
            "--format",
            "pattern",
            "--pattern",
            "st_{t:04}_{s:04}.png",
            "--grid",
            "6x6",
            "--focus",
            "3",
            "-o",
            "p.lfz",
        ],
    );
    assert!(out.contains("32x32x6x6"), "{out}");
    fails(
        d.path(),
        &[
            "import",
            "grid/slab0",
            "--format",
            "pattern",
            "--grid",
            "6x6",
            "-o",
            "p.lfz",
        ],
        2,
        &["--pattern"],
    );
}

#[test]
fn animate_writes_frames_gif_and_apng() {
    let d = tempfile::tempdir().unwrap();
    small(d.path());
    let out = ok(
        d.path(),
        &[
            "animate",
            "small.lfz",
            "--warp",
            "wind",
            "--amplitude",
            "0.3",
            "--set",
            "frequency=3",
            "--frames",
            "2..=6",
            "--fps",
            "12",
            "--eye",
            "0,-0.6,2.6",
            "--look-at",
            "0,0,0.2",
            "--size",
            "40x30",
            "-o",
            "frames",
            "--gif",
            "a.gif",
            "--apng",
            "a.png",
        ],
    );
    assert!(out.contains("5 frames"), "{out}");
    for f in 2..=6 {
        assert!(d.path().join(format!("frames/frame_{f:04}.png")).is_file());
    }
    assert!(!d.path().join("frames/frame_0007.png").exists());
    // GIF: 5 frames of 40x30.
    use image::AnimationDecoder;
    let gif = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(d.path().join("a.gif")).unwrap(),
    ))
    .unwrap();
    let frames = gif.into_frames().collect_frames().unwrap();
    assert_eq!(frames.len(), 5);
    assert_eq!(frames[0].buffer().dimensions(), (40, 30));
    // APNG: animation control chunk says 5 frames.
    let dec = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(d.path().join("a.png")).unwrap(),
    ));
    let reader = dec.read_info().unwrap();
    assert_eq!(reader.info().animation_control.unwrap().num_frames, 5);
    // The wind moves the picture: first and last frames differ.
    let a = std::fs::read(d.path().join("frames/frame_0002.png")).unwrap();
    let b = std::fs::read(d.path().join("frames/frame_0006.png")).unwrap();
    assert_ne!(a, b);
}

#[test]
fn warp_plot_and_warp_errors() {
    let d = tempfile::tempdir().unwrap();
    ok(
        d.path(),
        &[
            "warp-plot",
            "--warp",
            "turbulence",
            "--time",
            "0.5",
            "--size",
            "64x64",
            "-o",
            "slice.png",
        ],
    );
    ok(
        d.path(),
        &[
            "warp-plot",
            "--warp",
            "repulse",
            "--grid",
            "--size",
            "64x64",
            "-o",
            "grid.png",
        ],
    );
    let s = image::open(d.path().join("slice.png")).unwrap().to_luma8();
    let (lo, hi) = s
        .pixels()
        .fold((255u8, 0u8), |(l, h), p| (l.min(p[0]), h.max(p[0])));
    assert!(hi - lo > 100, "slice has no contrast: {lo}..{hi}");
    let g = image::open(d.path().join("grid.png")).unwrap().to_luma8();
    assert!(
        g.pixels().filter(|p| p[0] < 64).count() > 200,
        "no grid lines drawn"
    );
    fails(
        d.path(),
        &[
            "warp-plot",
            "--warp",
            "wind",
            "--set",
            "gust=2",
            "-o",
            "x.png",
        ],
        2,
        &["gust"],
    );
    fails(
        d.path(),
        &["warp-plot", "--warp", "hurricane", "-o", "x.png"],
        2,
        &["hurricane"],
    );
    std::fs::write(
        d.path().join("w.toml"),
        "[[warp]]\nkind = \"spline\"\npoints = [0.0, \"big\"]\n",
    )
    .unwrap();
    fails(
        d.path(),
        &["warp-plot", "--warps", "w.toml", "-o", "x.png"],
        2,
        &["w.toml", "line 3"],
    );
    fails(
        d.path(),
        &[
            "animate",
            "x.lfz",
            "--warp",
            "wind",
            "--frames",
            "5..5",
            "--eye",
            "0,0,1",
            "--look-at",
            "0,0,0",
            "-o",
            "f",
        ],
        2,
        &["frames", "empty"],
    );
    assert!(!d.path().join("x.png").exists());
}

#[test]
fn author_capture_and_noise_commands() {
    let d = tempfile::tempdir().unwrap();
    let out = ok(
        d.path(),
        &[
            "author",
            "fur",
            "--res",
            "16x16x2x2",
            "--spp",
            "1",
            "--set",
            "density=12",
            "-o",
            "fur.lfz",
        ],
    );
    assert!(out.contains("authored fur UxVxSxT 16x16x2x2"), "{out}");
    let info = ok(d.path(), &["info", "fur.lfz"]);
    assert!(
        info.contains("patch = fur") && info.contains("checksums: ok"),
        "{info}"
    );
    // A view from above shows the patch: opaque, brownish (red > blue).
    ok(
        d.path(),
        &[
            "view",
            "fur.lfz",
            "--eye",
            "0.5,0.5,1.5",
            "--look-at",
            "0.5,0.5,0",
            "--size",
            "32x32",
            "-o",
            "top.png",
        ],
    );
    let img = image::open(d.path().join("top.png")).unwrap().to_rgba8();
    let c = img.get_pixel(16, 16);
    assert!(c[3] == 255 && c[0] > c[2], "{c:?}");
    fails(
        d.path(),
        &["author", "fur", "--set", "densty=3", "-o", "x.lfz"],
        2,
        &["densty", "density"],
    );
    fails(
        d.path(),
        &["author", "fur", "--set", "length=9", "-o", "x.lfz"],
        2,
        &["length", "outside"],
    );
    fails(d.path(), &["author", "fluff", "-o", "x.lfz"], 2, &["fluff"]);
    fails(
        d.path(),
        &["author", "fur", "-o", "x.png"],
        2,
        &["x.png", ".lfz or .lif"],
    );
    // An OBJ cube captured in 6 slabs.
    let mut obj = String::new();
    for z in [0.0, 1.0] {
        for y in [0.0, 1.0] {
            for x in [0.0, 1.0] {
                obj += &format!("v {x} {y} {z}\n");
            }
        }
    }
    obj += "f 1 2 4 3\nf 5 7 8 6\nf 1 5 6 2\nf 3 4 8 7\nf 1 3 7 5\nf 2 6 8 4\n";
    std::fs::write(d.path().join("cube.obj"), obj).unwrap();
    let out = ok(
        d.path(),
        &["capture", "cube.obj", "--res", "8x8x2x2", "-o", "cube.lfz"],
    );
    assert!(out.contains("12 triangles"), "{out}");
    let info = ok(d.path(), &["info", "cube.lfz"]);
    assert!(info.contains("slabs:     6"), "{info}");
    std::fs::write(d.path().join("bad.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    fails(
        d.path(),
        &["capture", "bad.obj", "-o", "b.lfz"],
        2,
        &["bad.obj"],
    );
    for k in ["lattice", "turbulence", "flame"] {
        ok(
            d.path(),
            &[
                "noise",
                "--kind",
                k,
                "--size",
                "32x32",
                "-o",
                &format!("{k}.png"),
            ],
        );
    }
    fails(
        d.path(),
        &["noise", "--kind", "perlin", "-o", "p.png"],
        2,
        &["perlin"],
    );
}

#[test]
fn default_demo_is_the_furry_teapot_in_wind() {
    let d = tempfile::tempdir().unwrap();
    let out = ok(d.path(), &["demo", "--frames", "0..3", "--quiet"]);
    assert!(
        out.contains("out/demo/demo.gif") && out.contains("3 frames"),
        "{out}"
    );
    let a = image::open(d.path().join("out/demo/frame_0000.png"))
        .unwrap()
        .to_rgba8();
    let b = image::open(d.path().join("out/demo/frame_0002.png"))
        .unwrap()
        .to_rgba8();
    assert_eq!(a.dimensions(), (320, 240));
    // The pot's belly at the image centre is fur: brown (red > blue) and opaque.
    let c = a.get_pixel(160, 130);
    assert!(c[0] > c[2] + 10, "{c:?}");
    // The wind moves the fur between frames; the background stays.
    assert_ne!(a.as_raw(), b.as_raw());
    assert_eq!(a.get_pixel(5, 5), b.get_pixel(5, 5));
    let cached: Vec<_> = std::fs::read_dir(d.path().join("out/demo/cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with("fur-"))
        .collect();
    assert_eq!(cached.len(), 1, "{cached:?}");
    let info = ok(d.path(), &["info", cached[0].to_str().unwrap()]);
    assert!(info.contains("patch = fur"), "{info}");
    fails(d.path(), &["demo", "duck"], 2, &["duck", "--list"]);
    let list = ok(d.path(), &["demo", "--list"]);
    for name in [
        "teapot",
        "wicker-teapot",
        "fur-hat",
        "twisted-torus",
        "grass-field",
        "lightfield",
    ] {
        assert!(list.contains(name), "{list}");
    }
}

#[test]
fn texture_tiles_a_light_field_over_surfaces() {
    let d = tempfile::tempdir().unwrap();
    ok(
        d.path(),
        &[
            "author",
            "fur",
            "--res",
            "16x16x3x3",
            "--spp",
            "1",
            "--set",
            "density=12",
            "-o",
            "fur.lfz",
        ],
    );
    for surface in ["sphere", "teapot", "plane"] {
        let eye = if surface == "teapot" {
            "5,5,9"
        } else {
            "0.3,2.5,2.5"
        };
        let look = if surface == "teapot" {
            "0.2,1.2,0"
        } else {
            "0,0,0"
        };
        ok(
            d.path(),
            &[
                "texture",
                "fur.lfz",
                "--surface",
                surface,
                "--tiles",
                "4,3",
                "--eye",
                eye,
                "--look-at",
                look,
                "--size",
                "64x48",
                "--background",
                "0,0,1",
                "-o",
                "t.png",
            ],
        );
        let img = image::open(d.path().join("t.png")).unwrap().to_rgba8();
        let c = img.get_pixel(32, 24);
        assert!(c[0] > c[2], "{surface}: centre {c:?} is not fur");
        assert_eq!(
            img.get_pixel(0, 0).0,
            [0, 0, 255, 255],
            "{surface}: corner is not the background"
        );
    }
    ok(
        d.path(),
        &[
            "texture",
            "fur.lfz",
            "--surface",
            "sphere",
            "--warp",
            "wind",
            "--amplitude",
            "0.3",
            "--time",
            "1",
            "--eye",
            "0,0,3",
            "--look-at",
            "0,0,0",
            "--size",
            "32x32",
            "-o",
            "w.png",
        ],
    );
    fails(
        d.path(),
        &[
            "texture",
            "fur.lfz",
            "--surface",
            "duck",
            "--eye",
            "0,0,3",
            "--look-at",
            "0,0,0",
            "-o",
            "x.png",
        ],
        2,
        &["duck"],
    );
    // An object slab (camera plane tilted) is not a light texture.
    use lumitex::glam::Vec3;
    let g = lumitex::lightfield::SlabGeometry {
        uv: lumitex::lightfield::Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: lumitex::lightfield::Plane::new(
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(1.0, 0.0, 0.5),
            Vec3::Y,
        ),
    };
    let lf = lumitex::lightfield::LightField::new(vec![lumitex::lightfield::Slab::new(
        g,
        Counts::new(2, 2, 2, 2),
    )
    .unwrap()]);
    lightfield::save(&d.path().join("obj.lfz"), &lf).unwrap();
    fails(
        d.path(),
        &[
            "texture",
            "obj.lfz",
            "--eye",
            "0,0,3",
            "--look-at",
            "0,0,0",
            "-o",
            "x.png",
        ],
        2,
        &["obj.lfz", "not a light texture slab"],
    );
}

/// The value of `"key":N` in a one-line JSON object.
fn json_num(json: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\":");
    let start = json
        .find(&pat)
        .unwrap_or_else(|| panic!("{key} missing in {json}"))
        + pat.len();
    json[start..]
        .split([',', '}'])
        .next()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("{key} is not a number in {json}"))
}

#[test]
fn texture_grafts_silhouettes_and_reports_table_5_stats() {
    let d = tempfile::tempdir().unwrap();
    for (patch, res, out) in [
        ("fur", "16x16x3x3", "fur.lfz"),
        ("fur-edge", "16x8x3x3", "edge.lfz"),
    ] {
        ok(
            d.path(),
            &[
                "author",
                patch,
                "--res",
                res,
                "--spp",
                "1",
                "--no-shadows",
                "-o",
                out,
            ],
        );
    }
    let cam = [
        "--eye",
        "0,0.4,3.2",
        "--look-at",
        "0,0,0",
        "--size",
        "80x64",
    ];
    let run = |extra: &[&str]| {
        let mut a = vec!["texture", "fur.lfz", "--surface", "sphere", "--stats"];
        a.extend_from_slice(&cam);
        a.extend_from_slice(extra);
        a.extend_from_slice(&["-o", "s.png"]);
        ok(d.path(), &a)
    };
    let grafted = run(&["--shell", "0.25", "--edge", "edge.lfz"]);
    let plain = run(&[]);
    let untex = run(&["--untextured"]);
    for j in [&grafted, &plain, &untex] {
        for k in ["trace_ms", "transform_ms", "lookup_ms", "total_ms"] {
            assert!(json_num(j, k) >= 0.0, "{j}");
        }
        let px = json_num(j, "regular") + json_num(j, "silhouette") + json_num(j, "background");
        assert_eq!(px, 80.0 * 64.0, "{j}");
    }
    assert!(json_num(&grafted, "silhouette") > 50.0, "{grafted}");
    assert_eq!(json_num(&plain, "silhouette"), 0.0);
    assert_eq!(json_num(&grafted, "regular"), json_num(&plain, "regular"));
    // Every built-in surface renders, with silhouettes.
    for surface in ["hat", "torus", "sheet"] {
        let out = ok(
            d.path(),
            &[
                "texture",
                "fur.lfz",
                "--surface",
                surface,
                "--shell",
                "0.1",
                "--edge",
                "edge.lfz",
                "--eye",
                "0,1.6,2.6",
                "--look-at",
                "0,0.1,0",
                "--size",
                "48x40",
                "--stats",
                "-o",
                "h.png",
            ],
        );
        assert!(json_num(&out, "regular") > 100.0, "{surface}: {out}");
    }
    // Bad silhouette options: exit 2, the problem named, nothing written.
    let bad: [(&[&str], &[&str]); 5] = [
        (&["--shell", "0.2"], &["--edge"]),
        (
            &["--shell", "0.2", "--edge", "fur.lfz"],
            &["fur.lfz", "edge light field"],
        ),
        (
            &["--shell", "0.2", "--edge", "edge.lfz", "--mu", "w:3"],
            &["mu", "w:3"],
        ),
        (
            &[
                "--shell",
                "0.2",
                "--edge",
                "edge.lfz",
                "--scale",
                "noise:9,1",
            ],
            &["amount"],
        ),
        (&["--shell", "nan", "--edge", "edge.lfz"], &["shell"]),
    ];
    for (extra, want) in bad {
        let mut a = vec!["texture", "fur.lfz", "--surface", "sphere"];
        a.extend_from_slice(&cam);
        a.extend_from_slice(extra);
        a.extend_from_slice(&["-o", "bad.png"]);
        fails(d.path(), &a, 2, want);
        assert!(!d.path().join("bad.png").exists());
    }
    // Meshes: a missing file and a mesh without UVs are errors naming the file.
    std::fs::write(
        d.path().join("nouv.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    for (mesh, want) in [("missing.obj", "missing.obj"), ("nouv.obj", "nouv.obj")] {
        let mut a = vec!["texture", "fur.lfz", "--surface", mesh];
        a.extend_from_slice(&cam);
        a.extend_from_slice(&["-o", "bad.png"]);
        fails(d.path(), &a, 2, &[want]);
    }
}

/// A small animated scene: fur on a sphere with silhouettes and wind, 6 frames.
const SCENE: &str = r#"
[output]
folder = "out"
size = [48, 40]
frames = "0..6"
fps = 12
formats = ["png", "gif"]

[camera]
eye = [0, 0.4, 3.2]
look_at = [0, 0, 0]

[field.fur]
patch = "fur"
res = "16x16x3x3"
spp = 1
shadows = false
set = { density = 14 }

[field.edge]
patch = "fur-edge"
res = "16x8x3x3"
spp = 1
shadows = false

[[object]]
surface = "sphere"
texture = "fur"
tiles = [4, 2]
silhouette = { shell = 0.2, edge = "edge" }

[[warp]]
kind = "wind"
amplitude = 0.2
"#;

/// Standard error of a successful run (its log lines).
fn stderr_of(dir: &Path, args: &[&str]) -> String {
    String::from_utf8_lossy(&succeeds(dir, args).stderr).to_string()
}

fn frames_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .filter(|n| n.starts_with("frame_"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn render_shards_resume_cache_and_determinism() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SCENE).unwrap();
    // The whole range, with per-frame stats on stdout and a GIF.
    let out = ok(d.path(), &["render", "s.toml", "--stats", "--quiet"]);
    assert_eq!(out.lines().count(), 6, "{out}");
    assert!(out.lines().all(|l| l.contains("\"trace_ms\"")
        && l.contains("\"silhouette\"")
        && l.contains("\"seam_ratio\"")));
    let full = d.path().join("out");
    assert_eq!(frames_in(&full).len(), 6);
    assert!(full.join("s.gif").is_file());
    // Second run (another output folder, the first one's cache): every field is cached.
    let log = stderr_of(
        d.path(),
        &[
            "render",
            "s.toml",
            "--quiet",
            "-o",
            "again",
            "--cache",
            "out/cache",
        ],
    );
    assert!(
        log.contains("cached light field 'fur'") && !log.contains("authoring"),
        "{log}"
    );
    // A changed patch parameter is a new cache entry.
    std::fs::write(
        d.path().join("s2.toml"),
        SCENE.replace("density = 14", "density = 15"),
    )
    .unwrap();
    let log = stderr_of(
        d.path(),
        &[
            "render",
            "s2.toml",
            "--quiet",
            "-o",
            "out2",
            "--cache",
            "out/cache",
            "--frames",
            "0..1",
        ],
    );
    assert!(
        log.contains("authoring light field 'fur'") && log.contains("cached light field 'edge'"),
        "{log}"
    );
    // Shards 1/3, 2/3, 3/3 into separate folders: a partition of the range, each frame
    // identical to the unsharded one.
    let mut union = Vec::new();
    for i in 1..=3 {
        let dir = format!("shard{i}");
        ok(
            d.path(),
            &[
                "render",
                "s.toml",
                "--quiet",
                "--shard",
                &format!("{i}/3"),
                "-o",
                &dir,
                "--cache",
                "out/cache",
            ],
        );
        let f = frames_in(&d.path().join(&dir));
        assert_eq!(f.len(), 2, "shard {i}: {f:?}");
        assert!(
            !d.path().join(&dir).join("s.gif").exists(),
            "shards write no sequence"
        );
        for name in &f {
            let same = std::fs::read(d.path().join(&dir).join(name)).unwrap()
                == std::fs::read(full.join(name)).unwrap();
            assert!(same, "{name} differs between shard {i} and the full render");
        }
        union.extend(f);
    }
    union.sort();
    assert_eq!(union, frames_in(&full));
    // 1 and 2 threads give the same bytes.
    let one = lumitex_env(
        d.path(),
        &[
            "render",
            "s.toml",
            "--quiet",
            "-o",
            "one",
            "--cache",
            "out/cache",
            "--frames",
            "2..3",
        ],
        "1",
    );
    assert!(one.status.success());
    let same = std::fs::read(d.path().join("one/frame_0002.png")).unwrap()
        == std::fs::read(full.join("frame_0002.png")).unwrap();
    assert!(same, "1 thread and 2 threads differ");
    // Resume: delete two frames, only they are rendered again.
    std::fs::remove_file(full.join("frame_0001.png")).unwrap();
    std::fs::remove_file(full.join("frame_0004.png")).unwrap();
    let before = std::fs::metadata(full.join("frame_0000.png"))
        .unwrap()
        .modified()
        .unwrap();
    let log = stderr_of(d.path(), &["render", "s.toml", "--quiet", "--resume"]);
    assert!(
        log.contains("2 frames to render (4 already written)"),
        "{log}"
    );
    assert_eq!(frames_in(&full).len(), 6);
    assert_eq!(
        std::fs::metadata(full.join("frame_0000.png"))
            .unwrap()
            .modified()
            .unwrap(),
        before
    );
    // --assemble rebuilds the GIF from the frames.
    std::fs::remove_file(full.join("s.gif")).unwrap();
    ok(d.path(), &["render", "s.toml", "--quiet", "--assemble"]);
    assert!(full.join("s.gif").is_file());
    fails(
        d.path(),
        &["render", "s.toml", "--shard", "4/3"],
        2,
        &["shard"],
    );
}

fn lumitex_env(dir: &Path, args: &[&str], threads: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lumitex"))
        .args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", threads)
        .env("CI", "true")
        .output()
        .unwrap()
}

#[test]
fn bad_scene_files_report_every_error_with_lines_and_exit_2() {
    let d = tempfile::tempdir().unwrap();
    let bad = SCENE
        .replace("size = [48, 40]", "size = [48, 0]")
        .replace("density = 14", "density = -3")
        .replace("surface = \"sphere\"", "surface = \"sphere\"\ncolour = 1")
        .replace("[[warp]]\nkind = \"wind\"", "[[warp]]\nkind = \"wnd\"");
    std::fs::write(d.path().join("bad.toml"), &bad).unwrap();
    for cmd in ["check", "render"] {
        let o = lumitex(d.path(), &[cmd, "bad.toml"]);
        assert_eq!(o.status.code(), Some(2), "{cmd}");
        let e = String::from_utf8_lossy(&o.stderr);
        for want in [
            "bad.toml",
            "4 errors",
            "line 4, column 1: output.size",
            "field.fur.set.density",
            "object[0]",
            "colour",
            "warp[0].kind",
        ] {
            assert!(e.contains(want), "{cmd}: missing {want} in\n{e}");
        }
    }
    assert!(
        !d.path().join("out").exists(),
        "a bad scene wrote something"
    );
    std::fs::write(d.path().join("good.toml"), SCENE).unwrap();
    let out = ok(d.path(), &["check", "good.toml"]);
    assert!(out.contains("ok") && out.contains("6 frames"), "{out}");
    fails(d.path(), &["check", "missing.toml"], 2, &["missing.toml"]);
    std::fs::write(d.path().join("broken.toml"), "[output\nsize = 1").unwrap();
    fails(
        d.path(),
        &["check", "broken.toml"],
        2,
        &["broken.toml", "line 1"],
    );
}

#[test]
fn an_interrupted_render_leaves_no_partial_frame() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("big.toml"),
        SCENE
            .replace("size = [48, 40]", "size = [900, 700]")
            .replace("frames = \"0..6\"", "frames = \"0..40\""),
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_lumitex"))
        .args(["render", "big.toml", "--quiet"])
        .current_dir(d.path())
        .env("CI", "true")
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a frame or two are out (mid-way through a later frame).
    let out = d.path().join("out");
    let t = std::time::Instant::now();
    while frames_in(&out).len() < 2 && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(40));
    child.kill().unwrap();
    child.wait().unwrap();
    let frames = frames_in(&out);
    assert!(!frames.is_empty() && frames.len() < 40, "{frames:?}");
    for f in &frames {
        let img =
            image::open(out.join(f)).unwrap_or_else(|e| panic!("{f} is not a whole PNG: {e}"));
        assert_eq!(img.width(), 900);
    }
    assert!(!out.join("big.gif").exists());
}

#[test]
fn every_example_scene_renders_a_preview_frame() {
    let d = tempfile::tempdir().unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let name = p.file_stem().unwrap().to_str().unwrap().to_string();
        let out = d.path().join(&name);
        ok(
            d.path(),
            &[
                "render",
                p.to_str().unwrap(),
                "--preview",
                "--frames",
                "0..1",
                "--quiet",
                "-o",
                out.to_str().unwrap(),
            ],
        );
        let img = image::open(out.join("frame_0000.png")).unwrap().to_rgba8();
        // Something other than the background: the object is in view.
        let first = *img.get_pixel(0, 0);
        assert!(
            img.pixels().filter(|p| **p != first).count() > 20,
            "{name}: empty frame"
        );
        n += 1;
    }
    assert!(n >= 10, "only {n} example scenes");
}

#[test]
fn mp4_uses_ffmpeg_when_present_and_says_so_when_not() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("m.toml"),
        SCENE
            .replace(
                "formats = [\"png\", \"gif\"]",
                "formats = [\"png\", \"mp4\", \"exr\"]",
            )
            .replace("frames = \"0..6\"", "frames = \"0..2\""),
    )
    .unwrap();
    let have_ffmpeg = Command::new("ffmpeg").arg("-version").output().is_ok();
    let log = stderr_of(d.path(), &["render", "m.toml", "--quiet"]);
    let out = d.path().join("out");
    assert_eq!(frames_in(&out).len(), 4, "PNG and EXR per frame");
    let exr = image::open(out.join("frame_0001.exr")).unwrap();
    assert_eq!((exr.width(), exr.height()), (48, 40));
    if have_ffmpeg {
        assert!(out.join("m.mp4").is_file(), "{log}");
    } else {
        assert!(
            log.contains("warning") && log.contains("ffmpeg is not on PATH"),
            "{log}"
        );
        assert!(!out.join("m.mp4").exists());
    }
}

#[test]
fn scene_inputs_that_do_not_fit_are_named() {
    let d = tempfile::tempdir().unwrap();
    // A light field file that is an edge field, used as a texture; a missing file; a size
    // beyond the renderer's memory limit.
    ok(
        d.path(),
        &[
            "author", "fur-edge", "--res", "8x4x2x2", "--spp", "1", "-o", "edge.lfz",
        ],
    );
    let with = |a: &str, b: &str| SCENE.replace(a, b);
    let cases = [
        (
            with("patch = \"fur\"\nres = \"16x16x3x3\"\nspp = 1\nshadows = false\nset = { density = 14 }", "file = \"edge.lfz\""),
            vec!["edge.lfz", "field 'fur'", "not a light texture slab"],
        ),
        (
            with("patch = \"fur\"\nres = \"16x16x3x3\"\nspp = 1\nshadows = false\nset = { density = 14 }", "file = \"nothere.lfz\""),
            vec!["nothere.lfz"],
        ),
        (with("size = [48, 40]", "size = [16000, 16000]"), vec!["output.size", "33554432"]),
        (
            with("res = \"16x16x3x3\"", "res = \"4096x4096x64x64\""),
            vec!["field.fur.res", "exceeds the limit"],
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let name = format!("c{i}.toml");
        std::fs::write(d.path().join(&name), text).unwrap();
        fails(d.path(), &["render", &name, "--quiet"], 2, want);
    }
}

/// A tiny furry plane scene (its reference is quick).
const REF_SCENE: &str = r#"
[output]
size = [40, 32]
frames = "0..1"
formats = ["png"]

[camera]
eye = [0.0, 4.0, 0.0]
look_at = [0, 0, 0]
up = [0, 0, -1]

[field.fur]
patch = "fur"
res = "16x16x4x4"
spp = 1

[[object]]
surface = "plane"
texture = "fur"
tiles = [2, 2]
"#;

#[test]
fn render_reference_writes_frames_and_masks_and_compare_measures_them() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), REF_SCENE).unwrap();
    ok(d.path(), &["render", "s.toml", "-o", "lt", "--quiet"]);
    let stats = ok(
        d.path(),
        &[
            "render",
            "s.toml",
            "--reference",
            "--spp",
            "2",
            "-o",
            "ref",
            "--quiet",
            "--stats",
        ],
    );
    assert!(
        stats.starts_with("{\"reference\":true,\"frame\":0,")
            && stats.contains("\"strands\":")
            && stats.contains("\"samples\":5120"),
        "{stats}"
    );
    // Resumed: frame and mask are there, nothing is rendered again.
    let again = stderr_of(
        d.path(),
        &[
            "render",
            "s.toml",
            "--reference",
            "-o",
            "ref",
            "--resume",
            "--quiet",
        ],
    );
    assert!(
        again.contains("0 frames to render (1 already written)"),
        "{again}"
    );
    let mask = image::open(d.path().join("ref/frame_0000.mask.png"))
        .unwrap()
        .to_luma8();
    assert_eq!(mask.dimensions(), (40, 32));
    // The plane (seen from above) covers the middle of the frame, not its corners.
    assert_eq!(mask.get_pixel(20, 16)[0], 255);
    assert_eq!(mask.get_pixel(0, 0)[0], 0);
    // An image against itself: infinite PSNR, SSIM 1, in JSON and as a table.
    let j = ok(
        d.path(),
        &[
            "compare",
            "ref/frame_0000.png",
            "ref/frame_0000.png",
            "--json",
        ],
    );
    assert!(
        j.starts_with("{\"psnr\":\"inf\",\"ssim\":1.0000,\"object\":{"),
        "{j}"
    );
    for k in ["\"interior\":", "\"silhouette\":", "\"background\":"] {
        assert!(j.contains(k), "{j}");
    }
    let t = ok(
        d.path(),
        &[
            "compare",
            "lt/frame_0000.png",
            "ref/frame_0000.png",
            "--diff",
            "diff.png",
        ],
    );
    assert!(t.contains("silhouette") && t.contains("interior"), "{t}");
    let psnr: f64 = t
        .lines()
        .find(|l| l.starts_with("image"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|x| x.parse().ok())
        .expect("a PSNR");
    assert!(psnr.is_finite() && psnr > 10.0, "{t}");
    assert_eq!(
        image::open(d.path().join("diff.png"))
            .unwrap()
            .to_rgb8()
            .dimensions(),
        (40, 32)
    );
}

#[test]
fn compare_and_reference_reject_bad_input_with_exit_2() {
    let d = tempfile::tempdir().unwrap();
    image::RgbImage::new(8, 8)
        .save(d.path().join("a.png"))
        .unwrap();
    image::RgbImage::new(9, 8)
        .save(d.path().join("b.png"))
        .unwrap();
    std::fs::write(d.path().join("junk.png"), b"not a png").unwrap();
    fails(
        d.path(),
        &["compare", "a.png", "b.png"],
        2,
        &["a.png", "size", "9x8"],
    );
    fails(
        d.path(),
        &["compare", "junk.png", "a.png"],
        2,
        &["junk.png"],
    );
    fails(
        d.path(),
        &["compare", "a.png", "missing.png"],
        2,
        &["missing.png"],
    );
    // A light texture read from a file has no primitives to grow.
    small(d.path());
    let text = REF_SCENE.replace(
        "patch = \"fur\"\nres = \"16x16x4x4\"\nspp = 1",
        "file = \"small.lfz\"",
    );
    std::fs::write(d.path().join("f.toml"), text).unwrap();
    fails(
        d.path(),
        &["render", "f.toml", "--reference", "-o", "r"],
        2,
        &["object 1", "small.lfz", "procedural patch"],
    );
    fails(
        d.path(),
        &["render", "f.toml", "--reference", "--spp", "0", "-o", "r"],
        2,
        &["spp"],
    );
    assert!(!d.path().join("r/frame_0000.png").exists());
}

#[test]
fn texture_takes_lod_and_spp_and_refuses_bad_values() {
    let d = tempfile::tempdir().unwrap();
    ok(
        d.path(),
        &[
            "author",
            "fur",
            "--res",
            "16x16x3x3",
            "--spp",
            "1",
            "-o",
            "fur.lfz",
        ],
    );
    let base = [
        "texture",
        "fur.lfz",
        "--surface",
        "sphere",
        "--tiles",
        "16,8",
        "--eye",
        "0,0,9",
        "--look-at",
        "0,0,0",
        "--size",
        "40x30",
        "--background",
        "0,0,1",
    ];
    let run = |extra: &[&str], out: &str| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        a.extend_from_slice(&["-o", out]);
        ok(d.path(), &a);
        image::open(d.path().join(out)).unwrap().to_rgba8()
    };
    let off = run(&["--lod", "off"], "off.png");
    let on = run(&[], "on.png");
    let full = run(&["--lod", "full", "--spp", "3"], "full.png");
    assert_eq!(off.dimensions(), (40, 30));
    assert_eq!(full.dimensions(), (40, 30));
    // 16×8 tiles of 16 texels on a sphere 9 away: far past one texel per pixel, so mip-maps
    // change the picture (and the default is on).
    assert_ne!(off.as_raw(), on.as_raw());
    let mut a = base.to_vec();
    a.extend_from_slice(&["--lod", "maybe", "-o", "x.png"]);
    fails(d.path(), &a, 2, &["lod", "maybe"]);
    let mut a = base.to_vec();
    a.extend_from_slice(&["--spp", "0", "-o", "x.png"]);
    fails(d.path(), &a, 2, &["spp", "0"]);
    assert!(!d.path().join("x.png").exists());
}

#[test]
fn every_vector_flag_takes_negative_numbers() {
    // Issue 11.7: `--light -1,…` was refused as an unknown flag while `--eye -3,…` worked.
    let d = tempfile::tempdir().unwrap();
    ok(
        d.path(),
        &[
            "author",
            "fur",
            "--res",
            "8x8x2x2",
            "--spp",
            "1",
            "--set",
            "density=8",
            "-o",
            "f.lfz",
        ],
    );
    let texture = |extra: &[&str]| {
        let mut a = vec![
            "texture",
            "f.lfz",
            "--surface",
            "sphere",
            "--eye",
            "-3,0.3,0",
            "--look-at",
            "0,0,0",
            "--size",
            "16x16",
            "-o",
            "t.png",
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let args = texture(&["--light", "-1,0.5,-0.2", "--up", "0,1,-0.1"]);
    ok(
        d.path(),
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    // A negative colour reaches the range check, which names the flag.
    let args = texture(&["--base", "-0.1,0,0"]);
    fails(
        d.path(),
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        2,
        &["base", "must be in [0, 1]"],
    );
    let args = texture(&["--background", "0,-1,0"]);
    fails(
        d.path(),
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        2,
        &["background", "must be in [0, 1]"],
    );
}

#[test]
fn synthesize_makes_a_light_texture_block_or_says_why_not() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let author = |st: &str, out: &str| {
        succeeds(
            dir,
            &[
                "author",
                "fur",
                "--res",
                "16x16x2x2",
                "--spp",
                "1",
                "--st",
                st,
                "-o",
                out,
            ],
        )
    };
    author("hemisphere", "fur.lfz");
    for method in ["debonet", "quilt"] {
        let out = ok(
            dir,
            &[
                "synthesize",
                "fur.lfz",
                "--tiles",
                "2x3",
                "--method",
                method,
                "-o",
                "s.lfz",
            ],
        );
        assert!(out.contains("32x48x2x2") && out.contains(method), "{out}");
        let lf = lightfield::load(&dir.join("s.lfz")).unwrap();
        assert_eq!(lf.slabs[0].counts(), Counts::new(32, 48, 2, 2));
        assert!(lf.meta("synthesis").unwrap().contains("2x3 patches"));
        // It tiles a surface like any light texture (6 × 6 tiles: three blocks by two).
        succeeds(
            dir,
            &[
                "texture",
                "s.lfz",
                "--surface",
                "plane",
                "--tiles",
                "6,6",
                "--eye",
                "0,3,0.01",
                "--look-at",
                "0,0,0",
                "--size",
                "32x32",
                "-o",
                "t.png",
            ],
        );
    }
    // On a sphere (closed round O_u) the tiles must be a multiple of the block.
    fails(
        dir,
        &[
            "texture",
            "s.lfz",
            "--surface",
            "sphere",
            "--tiles",
            "5,4",
            "--eye",
            "0,0,3",
            "--look-at",
            "0,0,0",
            "--size",
            "16x16",
            "-o",
            "t.png",
        ],
        2,
        &["multiple"],
    );
    // The thesis's ST plane cannot be synthesised: refused naming the file.
    author("plane", "plane.lfz");
    fails(
        dir,
        &["synthesize", "plane.lfz", "--tiles", "2x2", "-o", "x.lfz"],
        2,
        &["plane.lfz", "hemisphere"],
    );
    fails(
        dir,
        &["synthesize", "fur.lfz", "--size", "64x64", "-o", "x.lfz"],
        2,
        &["--tiles"],
    );
    fails(
        dir,
        &["synthesize", "fur.lfz", "--tiles", "2x2", "-o", "x.png"],
        2,
        &["x.png"],
    );
    std::fs::write(dir.join("broken.lfz"), b"LFZ not really").unwrap();
    fails(
        dir,
        &["synthesize", "broken.lfz", "--tiles", "2x2", "-o", "x.lfz"],
        2,
        &["broken.lfz"],
    );
    assert!(!dir.join("x.lfz").exists() && !dir.join("x.png").exists());
}

#[test]
fn render_fast_takes_the_real_time_path_where_it_applies_and_says_so() {
    let d = tempfile::tempdir().unwrap();
    // Without the graft (and its edge field): the real-time path renders every frame.
    let bare = SCENE
        .replace("silhouette = { shell = 0.2, edge = \"edge\" }\n", "")
        .replace(
            "[field.edge]\npatch = \"fur-edge\"\nres = \"16x8x3x3\"\nspp = 1\nshadows = false\n",
            "",
        );
    std::fs::write(d.path().join("bare.toml"), &bare).unwrap();
    std::fs::write(d.path().join("s.toml"), SCENE).unwrap();
    let fast = ok(
        d.path(),
        &[
            "render",
            "bare.toml",
            "--fast",
            "--stats",
            "--quiet",
            "-o",
            "f",
        ],
    );
    assert_eq!(fast.lines().count(), 6, "{fast}");
    assert!(fast.lines().all(|l| l.contains("\"fast\":true")), "{fast}");
    let exact = ok(
        d.path(),
        &["render", "bare.toml", "--stats", "--quiet", "-o", "e"],
    );
    assert!(
        exact.lines().all(|l| l.contains("\"fast\":false")),
        "{exact}"
    );
    // The same pixels covered, about the same colours (tests/fast.rs bounds them).
    for k in 0..6 {
        let name = format!("frame_{k:04}.png");
        let a = image::open(d.path().join("f").join(&name))
            .unwrap()
            .to_rgba8();
        let b = image::open(d.path().join("e").join(&name))
            .unwrap()
            .to_rgba8();
        assert_eq!(a.dimensions(), (48, 40));
        let near = a
            .pixels()
            .zip(b.pixels())
            .filter(|(x, y)| x.0.iter().zip(y.0).all(|(p, q)| p.abs_diff(q) <= 48))
            .count();
        assert!(near >= 48 * 40 - 8, "frame {k}: {near} pixels near");
    }
    // With silhouettes too, the same classes as the exact path.
    let grafted = ok(
        d.path(),
        &[
            "render", "s.toml", "--fast", "--stats", "--quiet", "-o", "g",
        ],
    );
    let exact = ok(
        d.path(),
        &["render", "s.toml", "--stats", "--quiet", "-o", "h"],
    );
    assert!(
        grafted.lines().all(|l| l.contains("\"fast\":true")),
        "{grafted}"
    );
    for (a, b) in grafted.lines().zip(exact.lines()) {
        let silhouette = |l: &str| json_num(l, "silhouette");
        assert!(
            silhouette(a) > 20.0 && (silhouette(a) - silhouette(b)).abs() <= 4.0,
            "{a}\n{b}"
        );
    }
    // The ground truth has no real-time path.
    fails(
        d.path(),
        &["render", "s.toml", "--fast", "--reference"],
        2,
        &["--fast", "--reference"],
    );
}
