//! Scenes through the library: several objects composited by distance, placements.

use std::path::Path;

use lumitex::scene::render::{prepare, RenderOptions};

const TWO: &str = r#"
[output]
size = [64, 48]

[camera]
eye = [0, 1.5, 4]
look_at = [0, 0, 0]

[light]
background = [0, 0, 1]

[field.fur]
patch = "fur"
res = "16x16x3x3"
spp = 1
shadows = false

[[object]]
surface = "plane"
scale = 2
texture = "fur"
base = [0, 1, 0]

[[object]]
surface = "sphere"
scale = 0.5
translate = [0, 0.6, 0.8]
texture = "fur"
base = [1, 0, 0]
"#;

fn render(text: &str, dir: &Path) -> lumitex::frame::Frame {
    let scene = lumitex::scene::parse(Path::new("two.toml"), dir, text).unwrap();
    let opts = RenderOptions {
        output: Some(dir.join("out")),
        ..Default::default()
    };
    let prep = prepare(&scene, &opts, &mut |_| {}).unwrap();
    prep.render_frame(0).unwrap().0
}

#[test]
fn objects_composite_by_distance_whatever_their_order_in_the_file() {
    let d = tempfile::tempdir().unwrap();
    let a = render(TWO, d.path());
    // The same objects listed the other way round.
    let i = TWO.find("[[object]]").unwrap();
    let j = TWO.rfind("[[object]]").unwrap();
    let swapped = format!("{}{}\n{}", &TWO[..i], &TWO[j..], &TWO[i..j]);
    let b = render(&swapped, d.path());
    assert!(a.pixels() == b.pixels(), "object order changed the picture");
    // The sphere stands in front of the plane at the image centre-ish; the plane fills the
    // lower corners; the sky is the background.
    let px = |x, y| a.get(x, y);
    assert!(px(32, 4).z > 0.9, "top should be background: {}", px(32, 4));
    let sphere = px(32, 17);
    let plane = px(4, 44);
    assert!(sphere.w > 0.99 && plane.w > 0.99);
    assert!(sphere != plane);
    // Rendering the plane alone changes the sphere's pixels, not the far corners.
    let plane_only = TWO[..j].to_string();
    let c = render(&plane_only, d.path());
    assert_eq!(c.get(4, 44), plane);
    assert!(
        c.get(32, 17) != sphere,
        "the sphere should cover the plane there"
    );
}

#[test]
fn output_spp_renders_the_frame_larger_and_filters_it_down() {
    use lumitex::texture::Lod;
    let d = tempfile::tempdir().unwrap();
    let text = TWO.replace("size = [64, 48]", "size = [64, 48]\nspp = 3\nlod = \"off\"");
    let scene = lumitex::scene::parse(Path::new("two.toml"), d.path(), &text).unwrap();
    assert_eq!((scene.output.spp, scene.output.lod), (3, Lod::Off));
    let aa = render(&text, d.path());
    assert_eq!((aa.width(), aa.height()), (64, 48));
    // The same scene at three times the size, one sample per pixel, box-filtered by 3.
    let big = render(
        &TWO.replace("size = [64, 48]", "size = [192, 144]\nlod = \"off\""),
        d.path(),
    );
    assert_eq!(aa, big.downsample(3).unwrap());
    // and the default (lod on, one sample) is a different picture of the same size.
    let plain = render(TWO, d.path());
    assert_eq!((plain.width(), plain.height()), (64, 48));
    assert_ne!(plain, aa);
}

#[test]
fn bad_spp_and_lod_are_named() {
    let d = tempfile::tempdir().unwrap();
    for (set, want) in [
        ("spp = 0", "output.spp"),
        ("spp = 17", "output.spp"),
        ("lod = \"maybe\"", "output.lod"),
        ("size = [16384, 16384]\nspp = 4", "output.size"),
    ] {
        let text = TWO.replace("size = [64, 48]", &format!("size = [64, 48]\n{set}"));
        let text = if set.starts_with("size") {
            TWO.replace("size = [64, 48]", set)
        } else {
            text
        };
        let e = lumitex::scene::parse(Path::new("two.toml"), d.path(), &text)
            .err()
            .unwrap_or_else(|| panic!("{set} accepted"));
        assert!(e.to_string().contains(want), "{set}: {e}");
    }
}

/// Prepares `scene`, noting how each field was loaded.
fn prepare_noting<'s>(
    scene: &'s lumitex::scene::Scene,
    opts: &RenderOptions,
) -> (
    lumitex::scene::render::Prepared<'s>,
    Vec<lumitex::scene::render::FieldLoad>,
) {
    let mut how = Vec::new();
    let prep = prepare(scene, opts, &mut |e| {
        if let lumitex::scene::render::Event::Field { how: h, .. } = e {
            how.push(h)
        }
    })
    .unwrap();
    (prep, how)
}

#[test]
fn a_field_can_be_replaced_by_its_synthesis_and_the_synthesis_is_cached() {
    use lumitex::scene::render::FieldLoad;
    let d = tempfile::tempdir().unwrap();
    let plane = &TWO[..TWO.rfind("[[object]]").unwrap()];
    let text = plane.replace(
        "shadows = false",
        "shadows = false\nsynthesize = { tiles = [2, 2], threshold = 1.5 }",
    );
    let scene = lumitex::scene::parse(Path::new("s.toml"), d.path(), &text).unwrap();
    assert_eq!(scene.synthesis["fur"].tiles, [2, 2]);
    assert_eq!(
        scene.synthesis["fur"].seed, 1,
        "the scene's seed by default"
    );
    let opts = RenderOptions {
        output: Some(d.path().join("out")),
        ..Default::default()
    };
    let (prep, how) = prepare_noting(&scene, &opts);
    assert_eq!(how, [FieldLoad::Authoring, FieldLoad::Synthesizing]);
    let f = prep.field("fur").unwrap();
    assert_eq!(
        f.slabs[0].counts(),
        lumitex::lightfield::Counts::new(32, 32, 3, 3)
    );
    assert!(f
        .meta("synthesis")
        .unwrap()
        .contains("2x2 patches of 16x16x3x3"));
    let a = prep.render_frame(0).unwrap().0;
    // Again: the synthesis from the cache, its source not even read; the same picture.
    let (prep, how) = prepare_noting(&scene, &opts);
    assert_eq!(how, [FieldLoad::CachedSynthesis]);
    assert_eq!(prep.render_frame(0).unwrap().0, a);
    // The synthesis changes the picture; without it the patch repeats.
    let b = render(plane, d.path());
    assert_ne!(a, b);
}

#[test]
fn bad_syntheses_are_named_with_their_line() {
    let d = tempfile::tempdir().unwrap();
    for (set, want) in [
        (
            "synthesize = { tiles = [0, 2] }",
            "field.fur.synthesize.tiles",
        ),
        (
            "synthesize = { tiles = [2, 2], threshold = -1 }",
            "field.fur.synthesize.threshold",
        ),
        ("synthesize = { tile = [2, 2] }", "tile"),
    ] {
        let text = TWO.replace("shadows = false", &format!("shadows = false\n{set}"));
        let e = lumitex::scene::parse(Path::new("s.toml"), d.path(), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains(want) && e.contains("line"), "{set}: {e}");
    }
}

#[test]
fn seam_statistics_are_measured_only_when_asked_and_change_no_pixel() {
    let d = tempfile::tempdir().unwrap();
    let scene = lumitex::scene::parse(Path::new("two.toml"), d.path(), TWO).unwrap();
    let frame = |seam_stats: bool| {
        let opts = RenderOptions {
            output: Some(d.path().join("out")),
            seam_stats,
            ..Default::default()
        };
        prepare(&scene, &opts, &mut |_| {})
            .unwrap()
            .render_frame(0)
            .unwrap()
    };
    let (plain, s0) = frame(false);
    let (measured, s1) = frame(true);
    assert_eq!(s0.seam_ratio, None);
    assert!(s1.seam_ratio.is_some_and(f64::is_finite), "{s1:?}");
    assert!(plain.pixels() == measured.pixels());
}

#[test]
fn a_field_kept_vector_quantised_is_cached_compressed_and_renders_as_its_decoded_copy() {
    for codec in ["vq", "avq"] {
        kept_quantised_renders_as_decoded(codec);
    }
}

fn kept_quantised_renders_as_decoded(codec: &str) {
    use lumitex::scene::render::FieldLoad;
    let d = tempfile::tempdir().unwrap();
    let text = TWO.replace(
        "shadows = false",
        &format!("shadows = false\ncodec = \"{codec}\"\ncodebook = 64"),
    );
    let scene = lumitex::scene::parse(Path::new("s.toml"), d.path(), &text).unwrap();
    assert_eq!(scene.compression["fur"].codebook, 64);
    assert_eq!(scene.compression["fur"].align, codec == "avq");
    let opts = RenderOptions {
        output: Some(d.path().join("out")),
        ..Default::default()
    };
    let (prep, how) = prepare_noting(&scene, &opts);
    assert_eq!(how, [FieldLoad::Authoring]);
    let f = prep.field("fur").unwrap();
    let vq = f.slabs[0].vq().expect("kept quantised");
    assert_eq!(vq.codewords(), 64);
    assert_eq!(vq.is_aligned(), codec == "avq");
    let a = prep.render_frame(0).unwrap().0;
    // Again: the compressed field from the cache, its raw source not authored.
    let (prep, how) = prepare_noting(&scene, &opts);
    assert_eq!(how, [FieldLoad::Cached]);
    assert_eq!(prep.render_frame(0).unwrap().0, a);
    // The same scene over the decoded copy as a file: the same picture, to the byte.
    let raw = lumitex::lightfield::vq::decompress(prep.field("fur").unwrap()).unwrap();
    lumitex::lightfield::save(&d.path().join("dec.lfz"), &raw).unwrap();
    let file = TWO.replace(
        "patch = \"fur\"\nres = \"16x16x3x3\"\nspp = 1\nshadows = false",
        "file = \"dec.lfz\"",
    );
    assert_eq!(render(&file, d.path()), a);
    // Unknown codecs are named.
    let e = lumitex::scene::parse(
        Path::new("s.toml"),
        d.path(),
        &TWO.replace("shadows = false", "shadows = false\ncodec = \"jpeg\""),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("field.fur.codec") && e.contains("jpeg"), "{e}");
}

/// `lumitex demo` in miniature: the furry teapot with silhouettes in wind, at 120×90 with
/// small fields (fur 24×24×4×4, edges 24×12×4×4, no shadows).
fn windy_teapot() -> lumitex::scene::Scene {
    use lumitex::author::request::PatchKind;
    use lumitex::scene::FieldSource;
    let mut s = lumitex::demo::builtin("teapot").unwrap().scene().unwrap();
    (s.output.width, s.output.height) = (120, 90);
    for f in s.fields.values_mut() {
        if let FieldSource::Author(r) = f {
            let edge = matches!(r.patch, PatchKind::FurEdge { .. });
            r.counts = lumitex::lightfield::Counts::new(24, if edge { 12 } else { 24 }, 4, 4);
            r.lighting.shadows = false;
        }
    }
    s
}

#[test]
fn a_still_cameras_frames_reuse_the_trace_and_match_frames_traced_afresh() {
    use lumitex::scene::render::ViewSettings;
    let dir = tempfile::tempdir().unwrap();
    let scene = windy_teapot();
    let opts = RenderOptions {
        output: Some(dir.path().join("out")),
        ..Default::default()
    };
    // A fresh preparation for each frame traces every frame afresh: the reference.
    let fresh = |f: u32| {
        let (frame, st) = prepare(&scene, &opts, &mut |_| {})
            .unwrap()
            .render_frame(f)
            .unwrap();
        assert!(!st.trace_reused);
        frame
    };
    let p = prepare(&scene, &opts, &mut |_| {}).unwrap();
    let mut kept = Vec::new();
    for f in [0u32, 3, 6] {
        let (frame, st) = p.render_frame(f).unwrap();
        // The first frame traces; the next ones, from the same camera, reuse it and
        // its view into the light fields, and only displace that.
        assert_eq!(st.trace_reused, f != 0, "frame {f}");
        assert_eq!(st.transform_reused, f != 0, "frame {f}");
        assert!(st.silhouette > 0 && st.fringe > 0, "{st:?}");
        assert!(
            frame.pixels() == fresh(f).pixels(),
            "frame {f} differs from the frame traced afresh"
        );
        kept.push(frame);
    }
    // The wind moved the fur between the frames: the frames themselves are not one.
    assert!(kept[0].pixels() != kept[2].pixels());
    // Another camera, or silhouettes off, traces afresh — and draws what a fresh
    // preparation draws.
    let mut other = scene.camera_at(0.0);
    other.eye.x += 0.5;
    let (a, st) = p.render_view(other, 0.0).unwrap();
    assert!(!st.trace_reused);
    let b = prepare(&scene, &opts, &mut |_| {})
        .unwrap()
        .render_view(other, 0.0)
        .unwrap()
        .0;
    assert!(a.pixels() == b.pixels());
    let bare = ViewSettings {
        silhouettes: false,
        ..ViewSettings::default()
    };
    let (_, st) = p.render_view_with(other, 0.0, &bare).unwrap();
    assert!(!st.trace_reused && st.silhouette == 0);
    let (c, st) = p.render_view(other, 0.0).unwrap();
    assert!(!st.trace_reused && c.pixels() == a.pixels());
}

#[test]
fn a_still_camera_maps_afresh_when_what_the_map_reads_changes() {
    // Pass 2a (the view into the light fields) is kept with the trace. A frame that
    // changes what it reads but not what the trace reads — the level of detail, the
    // lights (the viewer's light drag), a vortex (whose rotation of the view moves with
    // time) — reuses the trace, maps afresh, and draws what a fresh preparation draws.
    use lumitex::animate::keyframe::{Interp, Keyed};
    use lumitex::animate::vortex::Vortex;
    use lumitex::scene::render::ViewSettings;
    use lumitex::texture::Lod;
    let dir = tempfile::tempdir().unwrap();
    let opts = RenderOptions {
        output: Some(dir.path().join("out")),
        ..Default::default()
    };
    let scene = windy_teapot();
    let camera = scene.camera_at(0.0);
    let fresh = |scene: &lumitex::scene::Scene, time: f32, view: &ViewSettings| {
        prepare(scene, &opts, &mut |_| {})
            .unwrap()
            .render_view_with(camera, time, view)
            .unwrap()
            .0
    };
    let p = prepare(&scene, &opts, &mut |_| {}).unwrap();
    let plain = ViewSettings::default();
    let (_, st) = p.render_view_with(camera, 0.0, &plain).unwrap();
    assert!(!st.trace_reused && !st.transform_reused);
    let changes = [
        ViewSettings {
            lod: Some(Lod::Off),
            ..ViewSettings::default()
        },
        ViewSettings {
            light_turn: glam::Quat::from_rotation_y(1.0),
            ..ViewSettings::default()
        },
    ];
    for (k, view) in changes.iter().enumerate() {
        // Back to the scene's own settings (after a change: mapped afresh), then the
        // change alone.
        let (c, st) = p.render_view_with(camera, 0.0, &plain).unwrap();
        assert!(st.trace_reused && st.transform_reused == (k == 0));
        assert!(c.pixels() == fresh(&scene, 0.0, &plain).pixels());
        let (a, st) = p.render_view_with(camera, 0.25, view).unwrap();
        assert!(st.trace_reused && !st.transform_reused, "{view:?}");
        assert!(a.pixels() == fresh(&scene, 0.25, view).pixels(), "{view:?}");
        // Unchanged, the next frame reuses both.
        let (b, st) = p.render_view_with(camera, 0.5, view).unwrap();
        assert!(st.trace_reused && st.transform_reused, "{view:?}");
        assert!(b.pixels() == fresh(&scene, 0.5, view).pixels(), "{view:?}");
    }
    // A vortex whose strength grows: every frame maps afresh.
    let mut swirl = windy_teapot();
    swirl.warps.vortex.vortices.push(Vortex {
        centre: Keyed::constant(glam::Vec2::new(2.0, 1.0)),
        strength: Keyed::new(vec![(0.0, 0.0), (1.0, 2.0)], Interp::Linear).unwrap(),
        radius: 1.0,
    });
    let q = prepare(&swirl, &opts, &mut |_| {}).unwrap();
    let mut frames = Vec::new();
    for (k, time) in [0.25f32, 0.75].into_iter().enumerate() {
        let (f, st) = q.render_view_with(camera, time, &plain).unwrap();
        assert_eq!(st.trace_reused, k > 0);
        assert!(!st.transform_reused);
        assert!(
            f.pixels() == fresh(&swirl, time, &plain).pixels(),
            "time {time}"
        );
        frames.push(f);
    }
    assert!(frames[0].pixels() != frames[1].pixels());
}

#[test]
fn several_objects_each_reuse_their_own_trace() {
    // Two objects in wind, two samples per pixel: each keeps its own trace, so the second
    // frame reuses both and draws what a fresh preparation draws.
    let d = tempfile::tempdir().unwrap();
    let text = TWO.replace("size = [64, 48]", "size = [64, 48]\nspp = 2")
        + "\n[[warp]]\nkind = \"wind\"\namplitude = 0.5\n";
    let scene = lumitex::scene::parse(Path::new("two.toml"), d.path(), &text).unwrap();
    let opts = RenderOptions {
        output: Some(d.path().join("out")),
        ..Default::default()
    };
    let p = prepare(&scene, &opts, &mut |_| {}).unwrap();
    let (a, st) = p.render_frame(0).unwrap();
    assert!(!st.trace_reused);
    let (b, st) = p.render_frame(5).unwrap();
    assert!(st.trace_reused);
    let fresh = prepare(&scene, &opts, &mut |_| {})
        .unwrap()
        .render_frame(5)
        .unwrap()
        .0;
    assert!(b.pixels() == fresh.pixels());
    assert!(a.pixels() != b.pixels(), "the wind should move the fur");
    // Forgotten, the next frame traces afresh, to the same pixels.
    p.forget_traces();
    let (c, st) = p.render_frame(5).unwrap();
    assert!(!st.trace_reused && c.pixels() == fresh.pixels());
}
