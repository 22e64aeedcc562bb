//! The viewer's model against the offline renderer: a screenshot is `lumitex render`'s
//! frame, the printed camera table reproduces it, and each toggle is what the scene
//! file's own setting renders.

use std::path::Path;

use lumitex::scene::render::{prepare, RenderOptions, ViewSettings};
use lumitex::scene::Scene;
use lumitex::viewer::{Action, Effect, Scale, Source, Toggle, Viewer};

/// The demo's furry teapot in wind, small: silhouettes, two edge fields, a wind warp.
const TEAPOT: &str = include_str!("data/viewer_teapot.toml");

fn scene(text: &str, dir: &Path) -> Scene {
    lumitex::scene::parse(Path::new("teapot.toml"), dir, text).unwrap()
}

fn opts(dir: &Path) -> RenderOptions {
    RenderOptions {
        output: Some(dir.join("out")),
        ..Default::default()
    }
}

fn rgba(path: &Path) -> Vec<u8> {
    image::open(path).unwrap().to_rgba8().into_raw()
}

/// A viewer of `prep` at the scene's 96×72, screenshots into `dir/shots`.
fn viewer<'a>(prep: &'a lumitex::scene::render::Prepared<'a>, dir: &Path) -> Viewer<'a> {
    Viewer::new(Source::Scene(prep), (96, 72), dir.join("shots")).unwrap()
}

#[test]
fn screenshots_are_the_offline_frames_and_the_camera_table_reproduces_them() {
    let d = tempfile::tempdir().unwrap();
    let sc = scene(TEAPOT, d.path());
    let prep = prepare(&sc, &opts(d.path()), &mut |_| {}).unwrap();
    let mut v = viewer(&prep, d.path());

    // Untouched, at frame 5: the scene's own camera and time, `render_frame(5)`.
    v.apply(&Action::SetFrame(5)).unwrap();
    let Effect::Wrote(p) = v.apply(&Action::Screenshot(None)).unwrap() else {
        panic!("no screenshot")
    };
    assert_eq!(p, d.path().join("shots/screenshot_0001.png"));
    let offline = prep.render_frame(5).unwrap().0;
    assert_eq!(rgba(&p), offline.to_rgba8());
    // The live frame at full resolution is that frame too (one sample per pixel here).
    assert_eq!(v.render(Scale::FULL).unwrap().0.pixels(), offline.pixels());

    // Moved: the printed [camera] pasted into the scene renders the screenshot.
    for a in [
        Action::Orbit(40.0, -12.0),
        Action::Zoom(0.8),
        Action::Pan(0.05, 0.02),
    ] {
        assert_eq!(v.apply(&a).unwrap(), Effect::Redraw);
    }
    let shot = d.path().join("moved.png");
    v.apply(&Action::Screenshot(Some(shot.clone()))).unwrap();
    let Effect::Print(table) = v.apply(&Action::PrintCamera).unwrap() else {
        panic!("no table")
    };
    assert!(table.contains("# time 0.20833333 s (frame 5)"), "{table}");
    let i = TEAPOT.find("[camera]").unwrap();
    let j = TEAPOT.find("[light]").unwrap();
    let pasted = format!("{}{table}\n{}", &TEAPOT[..i], &TEAPOT[j..]);
    let moved = scene(&pasted, d.path());
    let prep2 = prepare(&moved, &opts(d.path()), &mut |_| {}).unwrap();
    let again = prep2.render_frame(5).unwrap().0;
    assert_eq!(rgba(&shot), again.to_rgba8());
    assert!(
        again.pixels() != offline.pixels(),
        "the camera did not move"
    );

    // Back to the scene's camera.
    v.apply(&Action::ResetCamera).unwrap();
    assert_eq!(v.render(Scale::FULL).unwrap().0.pixels(), offline.pixels());
}

#[test]
fn toggles_render_what_the_scene_file_would() {
    let d = tempfile::tempdir().unwrap();
    let sc = scene(TEAPOT, d.path());
    let prep = prepare(&sc, &opts(d.path()), &mut |_| {}).unwrap();
    let mut v = viewer(&prep, d.path());
    v.apply(&Action::SetFrame(3)).unwrap();
    let frame_of = |text: &str| {
        let s = scene(text, d.path());
        let p = prepare(&s, &opts(d.path()), &mut |_| {}).unwrap();
        p.render_frame(3).unwrap()
    };

    // Ray classes (Fig 4.9) and untextured: the scene's `mode`.
    for (t, mode) in [
        (Toggle::Classes, "classes"),
        (Toggle::Untextured, "untextured"),
    ] {
        v.apply(&Action::Toggle(t)).unwrap();
        let want = frame_of(&TEAPOT.replace("fps = 24", &format!("fps = 24\nmode = \"{mode}\"")));
        assert_eq!(
            v.render(Scale::FULL).unwrap().0.pixels(),
            want.0.pixels(),
            "{mode}"
        );
        v.apply(&Action::Toggle(t)).unwrap();
    }
    // No wind: the scene without its warp.
    v.apply(&Action::SetWind(0.0, 1.0)).unwrap();
    let still = frame_of(&TEAPOT[..TEAPOT.find("[[warp]]").unwrap()]);
    let calm = v.render(Scale::FULL).unwrap();
    assert_eq!(calm.0.pixels(), still.0.pixels());
    // Twice the amplitude: the scene's warp with amplitude 1.
    v.apply(&Action::SetWind(2.0, 1.0)).unwrap();
    let strong = frame_of(&TEAPOT.replace("amplitude = 0.5", "amplitude = 1.0"));
    assert_eq!(v.render(Scale::FULL).unwrap().0.pixels(), strong.0.pixels());
    // Twice the speed at frame 3 is the scene's wind at frame 6 (camera and light still).
    v.apply(&Action::SetWind(1.0, 2.0)).unwrap();
    let fast = v.render(Scale::FULL).unwrap().0;
    assert_eq!(fast.pixels(), prep.render_frame(6).unwrap().0.pixels());
    assert!(fast.pixels() != prep.render_frame(3).unwrap().0.pixels());
    v.apply(&Action::SetWind(1.0, 1.0)).unwrap();

    // Silhouettes off: no silhouette pixels, and the regular ones are unchanged.
    let with = v.render(Scale::FULL).unwrap().1;
    assert!(with.silhouette > 0);
    v.apply(&Action::Toggle(Toggle::Silhouettes)).unwrap();
    let without = v.render(Scale::FULL).unwrap().1;
    assert_eq!(without.silhouette, 0);
    assert_eq!(without.regular, with.regular);
    v.apply(&Action::Toggle(Toggle::Silhouettes)).unwrap();

    // The real-time path while the camera moves: a frame from a new camera is `render
    // --fast`'s (silhouettes and wind too), the same camera again the exact path's, whose
    // frames then reuse their trace.
    v.apply(&Action::Toggle(Toggle::Fast)).unwrap();
    assert!(v.look().contains("real time"), "{}", v.look());
    v.apply(&Action::Orbit(10.0, 0.0)).unwrap();
    let (_, moved) = v.render(Scale::FULL).unwrap();
    assert!(moved.fast && moved.silhouette > 50, "{moved:?}");
    v.apply(&Action::ResetCamera).unwrap();
    let (fast_frame, st) = v.render(Scale::FULL).unwrap();
    assert!(st.fast);
    let fast_opts = RenderOptions {
        fast: true,
        ..opts(d.path())
    };
    let p = prepare(&sc, &fast_opts, &mut |_| {}).unwrap();
    let (want, sw) = p.render_frame(3).unwrap();
    assert!(sw.fast);
    assert_eq!(fast_frame.pixels(), want.pixels());
    let (rest, sr) = v.render(Scale::FULL).unwrap();
    assert!(!sr.fast);
    assert_eq!(rest.pixels(), prep.render_frame(3).unwrap().0.pixels());
    assert!(sr.regular.abs_diff(st.regular) <= 3 && sr.silhouette.abs_diff(st.silhouette) <= 6);
    v.apply(&Action::Toggle(Toggle::Fast)).unwrap();

    // The filter: every object's, as if the file said so.
    v.apply(&Action::SetFilter(lumitex::lightfield::Filter::Nearest))
        .unwrap();
    let nearest = frame_of(&TEAPOT.replace(
        "base = [0.53, 0.41, 0.29]",
        "base = [0.53, 0.41, 0.29]\nfilter = \"nearest\"",
    ));
    assert_eq!(
        v.render(Scale::FULL).unwrap().0.pixels(),
        nearest.0.pixels()
    );
    assert!(v.look().contains("filter nearest"), "{}", v.look());
    assert!(!v.settings.is_scene_look());
}

#[test]
fn adaptive_frames_are_smaller_and_light_turns_change_only_the_shading() {
    let d = tempfile::tempdir().unwrap();
    let sc = scene(TEAPOT, d.path());
    let prep = prepare(&sc, &opts(d.path()), &mut |_| {}).unwrap();
    let mut v = viewer(&prep, d.path());
    let (half, _) = v.render(Scale::new(4)).unwrap();
    assert_eq!((half.width(), half.height()), (48, 36));
    let (most, _) = v.render(Scale::new(7)).unwrap();
    assert_eq!((most.width(), most.height()), (84, 63));
    let (some, _) = v.render(Scale::new(3)).unwrap();
    assert_eq!((some.width(), some.height()), (36, 27));
    // The same view, coarser: the half frame is the scene at half size.
    let small = prep
        .render_view_with(
            sc.camera_at(0.0),
            0.0,
            &ViewSettings {
                size: Some((48, 36)),
                spp: Some(1),
                ..ViewSettings::default()
            },
        )
        .unwrap()
        .0;
    assert_eq!(half.pixels(), small.pixels());

    // A light turned by a full circle is the scene's light again (within rounding);
    // by a quarter it changes the shading but not which pixels the teapot covers.
    let base = v.render(Scale::FULL).unwrap();
    v.apply(&Action::TurnLight(90.0, 0.0)).unwrap();
    let turned = v.render(Scale::FULL).unwrap();
    assert_eq!(turned.1.regular, base.1.regular);
    assert!(turned.0.pixels() != base.0.pixels());
    for _ in 0..3 {
        v.apply(&Action::TurnLight(90.0, 0.0)).unwrap();
    }
    let round = v.render(Scale::FULL).unwrap().0;
    let worst = round
        .pixels()
        .iter()
        .zip(base.0.pixels())
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(
        worst < 2e-3,
        "a full turn of the light moved a pixel by {worst}"
    );
}

#[test]
fn playing_loops_over_the_scene_frames_and_steps_stay_inside() {
    let d = tempfile::tempdir().unwrap();
    let sc = scene(TEAPOT, d.path());
    let prep = prepare(&sc, &opts(d.path()), &mut |_| {}).unwrap();
    let mut v = viewer(&prep, d.path());
    assert!(!v.advance(0.1), "paused: time stands still");
    v.apply(&Action::Play(true)).unwrap();
    assert!(v.advance(0.25));
    assert!((v.time - 0.25).abs() < 1e-6);
    // 8 frames at 24 fps loop every 1/3 s.
    v.advance(0.25);
    assert!((v.time - (0.5 - 8.0 / 24.0)).abs() < 1e-5, "{}", v.time);
    v.apply(&Action::Step(100)).unwrap();
    assert_eq!(v.time, 7.0 / 24.0);
    assert!(!v.playing, "stepping pauses");
    v.apply(&Action::Step(-100)).unwrap();
    assert_eq!(v.time, 0.0);
}

#[test]
fn a_bare_light_field_is_viewed_as_lumitex_view_draws_it() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("f.lfz");
    let sc = scene(TEAPOT, d.path());
    let prep = prepare(&sc, &opts(d.path()), &mut |_| {}).unwrap();
    let field = prep.field("fur").unwrap();
    let mut v = Viewer::new(
        Source::field(&path, field).unwrap(),
        (64, 48),
        d.path().to_path_buf(),
    )
    .unwrap();
    v.apply(&Action::Orbit(20.0, 10.0)).unwrap();
    let cam = v.camera(64, 48);
    let exact = lumitex::lightfield::Viewer::exact(field);
    let want = lumitex::app::field_view(&exact, None, &cam, Default::default(), None).unwrap();
    let got = v.render(Scale::FULL).unwrap().0;
    let worst = got
        .pixels()
        .iter()
        .zip(want.pixels())
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0f32, f32::max);
    assert_eq!(worst, 0.0, "the viewer's field view differs by {worst}");
    // The field fills part of the view, not none and not all.
    let covered = got.pixels().iter().filter(|p| p.w > 0.5).count();
    assert!(covered > 64 * 48 / 10 && covered < 64 * 48, "{covered}");
    let Effect::Print(t) = v.apply(&Action::PrintCamera).unwrap() else {
        panic!()
    };
    assert!(t.starts_with("# lumitex view FILE --eye "), "{t}");
}

#[test]
fn turning_the_light_relights_a_relightable_texture_as_the_scene_light_would() {
    // The fur relightable (6 directions), lit from +x; the viewer turns the light 90°
    // about the camera's up (+y): the scene lit from −z renders the same frame.
    let relit = TEAPOT
        .replace(
            "spp = 1\n\n[field.fur_edge]",
            "spp = 1\nlights = 6\n\n[field.fur_edge]",
        )
        .replace("direction = [0.4, 0.8, 0.5]", "direction = [1, 0.5, 0]");
    assert!(relit.contains("lights = 6"));
    let d = tempfile::tempdir().unwrap();
    let sc = scene(&relit, d.path());
    let prep = prepare(&sc, &opts(d.path()), &mut |_| {}).unwrap();
    assert!(prep.relit("fur").is_some());
    let mut v = viewer(&prep, d.path());
    let before = v.render(Scale::FULL).unwrap().0;
    v.apply(&Action::TurnLight(90.0, 0.0)).unwrap();
    let turned = v.render(Scale::FULL).unwrap().0;
    let lit_from_back = scene(
        &relit.replace("direction = [1, 0.5, 0]", "direction = [0, 0.5, -1]"),
        d.path(),
    );
    let p2 = prepare(&lit_from_back, &opts(d.path()), &mut |_| {}).unwrap();
    let want = p2.render_frame(0).unwrap().0;
    let diff = |a: &lumitex::frame::Frame, b: &lumitex::frame::Frame| {
        a.pixels()
            .iter()
            .zip(b.pixels())
            .map(|(x, y)| (*x - *y).abs().max_element())
            .fold(0.0f32, f32::max)
    };
    assert!(diff(&turned, &want) < 2e-3, "{}", diff(&turned, &want));
    // And the turn changed the picture a lot: the lit side moved.
    assert!(diff(&turned, &before) > 0.1, "{}", diff(&turned, &before));
}
