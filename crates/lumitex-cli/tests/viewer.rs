//! `lumitex viewer` in a real window on a virtual X display (Xvfb, which `.ci/run`
//! installs): a scripted camera path, the frame the window shows and the screenshot,
//! both compared with `lumitex render` / `lumitex view` of the printed camera. Without a
//! display it refuses with exit status 2.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

const TEAPOT: &str = include_str!("../../lumitex/tests/data/viewer_teapot.toml");

fn lumitex(dir: &Path, args: &[&str], display: Option<&str>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lumitex"));
    c.args(args)
        .current_dir(dir)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY");
    if let Some(d) = display {
        c.env("DISPLAY", d);
    }
    c.output().expect("run lumitex")
}

fn ok(o: &Output, what: &str) -> String {
    assert!(
        o.status.success(),
        "{what} failed ({:?}): {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn rgba(path: &Path) -> Vec<u8> {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgba8()
        .into_raw()
}

/// A virtual X server on a display number it picks itself, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn xvfb() -> Option<Xvfb> {
    let mut child = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "800x600x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let mut line = String::new();
    BufReader::new(child.stdout.take()?)
        .read_line(&mut line)
        .ok()?;
    let n: u32 = line.trim().parse().ok()?;
    Some(Xvfb {
        child,
        display: format!(":{n}"),
    })
}

/// The virtual display, or `None` (with a note) where Xvfb is not installed — never in
/// CI, whose `.ci/run` installs it.
fn display() -> Option<Xvfb> {
    match xvfb() {
        Some(x) => Some(x),
        None if std::env::var_os("CI").is_some() => {
            panic!("Xvfb did not start; .ci/run installs it (apt-get install xvfb)")
        }
        None => {
            eprintln!("note: Xvfb not installed; the windowed viewer test did not run");
            None
        }
    }
}

/// Runs the viewer expecting exit status 2 (an input error, never a panic) with each of
/// `want` in its standard error.
fn refused(dir: &Path, args: &[&str], display: Option<&str>, want: &[&str]) {
    let o = lumitex(dir, args, display);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for w in want {
        assert!(err.contains(w), "{args:?}: stderr lacks '{w}': {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

/// Runs `lumitex viewer INPUT --size SIZE` on the virtual display with `script`; its
/// standard output.
fn scripted(dir: &Path, x: &Xvfb, input: &str, size: &str, script: &str) -> String {
    std::fs::write(dir.join("path.txt"), script).unwrap();
    let args = ["viewer", input, "--size", size, "--script", "path.txt"];
    ok(&lumitex(dir, &args, Some(&x.display)), "viewer")
}

/// A temporary folder holding the small furry teapot scene as `teapot.toml`.
fn teapot_folder() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("teapot.toml"), TEAPOT).unwrap();
    d
}

#[test]
fn without_a_display_the_viewer_exits_2_naming_the_variables() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    std::fs::write(dir.join("s.toml"), TEAPOT).unwrap();
    refused(
        dir,
        &["viewer", "s.toml"],
        None,
        &["DISPLAY", "WAYLAND_DISPLAY"],
    );
    // Refused before anything was authored.
    assert!(!dir.join("out").exists());

    // A display that is not there: the window cannot open, still exit 2.
    std::fs::write(dir.join("quit.txt"), "quit\n").unwrap();
    let args = ["viewer", "s.toml", "--script", "quit.txt"];
    refused(
        dir,
        &args,
        Some(":9876"),
        &["cannot open a window (DISPLAY=\":9876\""],
    );
    refused(
        dir,
        &["viewer", "--demo", "nope"],
        Some(":9876"),
        &["unknown demo 'nope'"],
    );
    std::fs::remove_dir_all(dir.join("out")).unwrap();
    // A bad script is refused with its line before any field is authored.
    std::fs::write(dir.join("bad.txt"), "orbit 10 10\nzoom -2\n").unwrap();
    let args = ["viewer", "s.toml", "--script", "bad.txt"];
    refused(
        dir,
        &args,
        Some(":9876"),
        &["bad.txt: line 2: zoom must be positive"],
    );
    assert!(!dir.join("out").exists());
}

#[test]
fn scripted_viewer_shows_and_screenshots_the_offline_render_of_its_camera() {
    let Some(x) = display() else { return };
    let d = teapot_folder();
    let dir = d.path();
    let script = "frame 5\norbit 40 -12\nzoom 0.8\nwait 0.1\ngrab grab.png\nscreenshot shot.png\ncamera\nquit\n";
    let out = scripted(dir, &x, "teapot.toml", "96x72", script);
    assert!(
        out.contains("wrote grab.png") && out.contains("wrote shot.png"),
        "{out}"
    );
    let table = &out[out.find("[camera]").expect("a [camera] table")..];

    // The printed camera pasted into the scene, rendered offline at the same frame.
    let i = TEAPOT.find("[camera]").unwrap();
    let j = TEAPOT.find("[light]").unwrap();
    let pasted = format!("{}{table}\n{}", &TEAPOT[..i], &TEAPOT[j..]);
    std::fs::write(dir.join("pasted.toml"), pasted).unwrap();
    ok(
        &lumitex(
            dir,
            &["render", "pasted.toml", "--frames", "5..6", "--quiet"],
            None,
        ),
        "render",
    );
    let offline = rgba(&dir.join("out/frame_0005.png"));
    assert_eq!(rgba(&dir.join("shot.png")), offline, "screenshot ≠ render");
    // The window showed the same pixels (at the scene's size here, the HUD left out).
    assert_eq!(rgba(&dir.join("grab.png")), offline, "window ≠ render");
}

#[test]
fn scripted_viewer_of_a_bare_light_field_matches_lumitex_view() {
    let Some(x) = display() else { return };
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let lf = lumitex::demo::demo_field(lumitex::lightfield::Counts::new(32, 32, 6, 6)).unwrap();
    lumitex::lightfield::save(&dir.join("small.lfz"), &lf).unwrap();
    let script = "orbit 25 10\nfilter nearest\nscreenshot shot.png\ncamera\nquit\n";
    let out = scripted(dir, &x, "small.lfz", "80x60", script);
    let line = out
        .lines()
        .find(|l| l.starts_with("# lumitex view FILE "))
        .unwrap_or_else(|| panic!("no view command in {out}"));
    let mut args: Vec<&str> = line["# lumitex ".len()..].split_whitespace().collect();
    args[1] = "small.lfz";
    args.extend(["--filter", "nearest", "-o", "view.png"]);
    ok(&lumitex(dir, &args, None), "view");
    let shot = rgba(&dir.join("shot.png"));
    assert_eq!(shot, rgba(&dir.join("view.png")));
    // The field is in view: some pixels opaque, some not.
    let opaque = shot.chunks(4).filter(|p| p[3] == 255).count();
    assert!(opaque > 80 * 60 / 10 && opaque < 80 * 60, "{opaque}");
}

/// The value of `"key":` in a JSON line of `--log` (numbers and booleans).
fn field<'a>(line: &'a str, key: &str) -> &'a str {
    let at = line
        .find(&format!("\"{key}\":"))
        .unwrap_or_else(|| panic!("no {key} in {line}"))
        + key.len()
        + 3;
    let end = line[at..].find([',', '}']).map_or(line.len(), |e| at + e);
    &line[at..end]
}

#[test]
fn the_log_records_each_rendered_frame_smaller_while_moving_and_whole_when_still() {
    let Some(x) = display() else { return };
    let d = teapot_folder();
    let dir = d.path();
    std::fs::write(
        dir.join("path.txt"),
        "frame 2\nplay\nwait 0.5\npause\nwait 0.2\n\
         drag on\norbit 10 0\norbit 10 0\norbit 10 0\ndrag off\nwait 0.2\nquit\n",
    )
    .unwrap();
    // A budget no frame meets: moving frames are rendered at the coarsest size.
    let args = [
        "viewer",
        "teapot.toml",
        "--size",
        "96x72",
        "--budget",
        "0.001",
        "--script",
        "path.txt",
        "--log",
        "frames.jsonl",
    ];
    let o = lumitex(dir, &args, Some(&x.display));
    ok(&o, "viewer");
    let text = std::fs::read_to_string(dir.join("frames.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 3, "{text}");
    let mut frames = Vec::new();
    for l in &lines {
        let k: u32 = field(l, "eighths").parse().unwrap();
        assert!((1..=8).contains(&k), "{l}");
        let scale: f64 = field(l, "scale").parse().unwrap();
        assert_eq!(scale, f64::from(k) / 8.0, "{l}");
        // Rendered at k/8 of the window (rounded up), as the stats say.
        assert_eq!(field(l, "width"), (96 * k).div_ceil(8).to_string(), "{l}");
        assert_eq!(field(l, "height"), (72 * k).div_ceil(8).to_string(), "{l}");
        let shown: f64 = field(l, "shown_ms").parse().unwrap();
        let total: f64 = field(l, "total_ms").parse().unwrap();
        assert!(shown > 0.0 && total > 0.0 && total <= shown + 1e-3, "{l}");
        let moving = field(l, "moving") == "true";
        assert_eq!(
            moving,
            k == 1,
            "moving frames coarsest, still ones whole: {l}"
        );
        frames.push((moving, field(l, "scene_frame").parse::<f32>().unwrap()));
    }
    assert!(!frames[0].0, "the first frame is still: {text}");
    assert!(frames.iter().any(|f| f.0), "none while playing: {text}");
    assert!(
        !frames.last().unwrap().0,
        "the last (paused, after the drag) frame is whole: {text}"
    );
    // The scripted drag's frames move (smaller) with the time paused: after the last
    // frame that moved while playing, moving frames at the paused frame's time.
    let paused = frames.last().unwrap().1;
    let still = frames.iter().position(|f| !f.0 && f.1 == paused).unwrap();
    assert!(
        frames[still..].iter().any(|f| f.0 && f.1 == paused),
        "no moving frame during the drag: {text}"
    );
    // Playing moves the scene's time on (looping over the scene's frames).
    let mut times: Vec<f32> = frames.iter().filter(|f| f.0).map(|f| f.1).collect();
    times.dedup();
    assert!(
        times.len() >= 2,
        "the time stood still while playing: {text}"
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("{} frames logged", lines.len())),
        "{err}"
    );

    // A log into a folder that is not there is refused before anything is prepared.
    let args = ["viewer", "teapot.toml", "--log", "nowhere/frames.jsonl"];
    refused(
        dir,
        &args,
        Some(&x.display),
        &["log", "nowhere/frames.jsonl"],
    );
}
