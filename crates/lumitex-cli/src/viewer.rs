//! `lumitex viewer`: the window. Everything it shows and every change an input makes is
//! `lumitex::viewer`'s; this file only opens the window (minifb), turns mouse and keys
//! into `Action`s, runs `--script` actions one per shown frame, and blits.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use lumitex::viewer::{hud, Action, Adaptive, Effect, Scale, Source, Toggle, Viewer};
use lumitex::{Error, Result};
use minifb::{Key, KeyRepeat, MouseButton, MouseMode, Window, WindowOptions};

/// What `lumitex viewer` was asked.
pub struct Request {
    pub input: Option<PathBuf>,
    pub demo: Option<String>,
    pub size: Option<(u32, u32)>,
    pub budget_ms: f64,
    pub script: Option<PathBuf>,
    /// Where to write the rendered frames' log (JSON lines) when the window closes.
    pub log: Option<PathBuf>,
    pub output: Option<PathBuf>,
    /// Start with the real-time path on (`T` toggles it).
    pub fast: bool,
}

/// How long after the last input the view counts as moving (adaptive resolution).
const MOVING: Duration = Duration::from_millis(250);
/// How often an idle window gets its frame again.
const REBLIT: Duration = Duration::from_millis(500);
/// Degrees of orbit per pixel dragged.
const DEG_PER_PX: f32 = 0.4;

/// Refuses early, before any field is authored, when there is no display to open a
/// window on (CI, SSH without forwarding): an input error (exit status 2).
fn check_display() -> Result<()> {
    if cfg!(any(target_os = "windows", target_os = "macos")) {
        return Ok(());
    }
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") {
        return Ok(());
    }
    Err(Error::Param {
        field: "display".into(),
        message: "no display to open the viewer's window on: neither DISPLAY nor WAYLAND_DISPLAY \
                  is set (over SSH use X forwarding, headless use xvfb-run; `lumitex render` \
                  writes the same frames without a window)"
            .into(),
    })
}

pub fn run(req: Request) -> Result<()> {
    check_display()?;
    // The log is written when the window closes: a folder that is not there fails now.
    if let Some(p) = &req.log {
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
        if dir.is_some_and(|d| !d.is_dir()) {
            return Err(Error::Param {
                field: "log".into(),
                message: format!("{}: its folder does not exist", p.display()),
            });
        }
    }
    // Parsed before anything is prepared: a typo fails in a second, not after authoring.
    let script = match &req.script {
        Some(s) => lumitex::viewer::script::load(s)?,
        None => Vec::new(),
    };
    let input = req.input.clone();
    match input {
        Some(p) if p.extension().is_none_or(|e| e != "toml") => {
            let field = lumitex::lightfield::load(&p)?;
            let source = Source::field(&p, &field)?;
            let size = req.size.unwrap_or((512, 512));
            let shots = req.output.clone().unwrap_or_else(|| PathBuf::from("."));
            let name = p.display().to_string();
            window_loop(Viewer::new(source, size, shots)?, &name, &req, script)
        }
        scene_file => {
            let (scene, name) = match scene_file {
                Some(p) => (lumitex::scene::load(&p)?, p.display().to_string()),
                None => {
                    let name = req.demo.as_deref().unwrap_or("teapot");
                    (
                        lumitex::demo::builtin(name)?.scene()?,
                        format!("demo {name}"),
                    )
                }
            };
            let opts = lumitex::scene::render::RenderOptions {
                output: req.output.clone(),
                ..Default::default()
            };
            let prep = lumitex::scene::render::prepare(&scene, &opts, &mut |e| {
                if let lumitex::scene::render::Event::Field { name, how, path } = e {
                    eprintln!(
                        "lumitex: {} light field '{name}' ({})",
                        how.verb(),
                        path.display()
                    );
                }
            })?;
            let (w, h, _) = prep.size();
            // Small scenes are shown larger: doubled while under 640 pixels wide.
            let mut k = 1;
            while w * k < 640 && k < 8 {
                k *= 2;
            }
            let size = req.size.unwrap_or((w * k, h * k));
            let mut viewer = Viewer::new(Source::Scene(&prep), size, prep.folder.clone())?;
            viewer.settings.fast = req.fast;
            window_loop(viewer, &name, &req, script)
        }
    }
}

/// The frame the window shows, before the HUD is drawn over it.
struct Shown {
    words: Vec<u32>,
    /// Of the window's size, along each side.
    scale: Scale,
    /// The camera it was rendered from, at the window's size: a next frame from the same
    /// one reuses its trace (after one frame, at a new scale).
    camera: lumitex::lightfield::Camera,
    stats: lumitex::texture::FrameStats,
}

/// Runs the window ([`frames`]), then writes `--log` (also after the window failed).
fn window_loop(v: Viewer, name: &str, req: &Request, script: Vec<Action>) -> Result<()> {
    let mut log = Vec::new();
    let run = frames(v, name, req, script, &mut log);
    // The log of whatever was rendered, also when the window failed.
    if let Some(path) = &req.log {
        let text: String = log.iter().map(|l| format!("{l}\n")).collect();
        let written = lumitex::output::save_text(path, &text);
        match (&run, written) {
            // The window's own error is the one to report; the log's is said beside it.
            (Err(_), Err(e)) => eprintln!("lumitex: {e}"),
            (Ok(()), Err(e)) => return Err(e),
            (_, Ok(())) => {
                eprintln!("lumitex: {} frames logged in {}", log.len(), path.display())
            }
        }
    }
    run
}

/// The window's loop: input, apply, render, blit, until it closes or a script quits; each
/// rendered frame's record into `log` ([`frame_record`]).
fn frames(
    mut v: Viewer,
    name: &str,
    req: &Request,
    script: Vec<Action>,
    log: &mut Vec<String>,
) -> Result<()> {
    let (w, h) = (v.size.0 as usize, v.size.1 as usize);
    let mut window = Window::new(
        &format!("lumitex viewer - {name}"),
        w,
        h,
        WindowOptions::default(),
    )
    .map_err(|e| Error::Param {
        field: "display".into(),
        message: format!(
            "cannot open a window (DISPLAY={:?}, WAYLAND_DISPLAY={:?}): {e}",
            std::env::var("DISPLAY").unwrap_or_default(),
            std::env::var("WAYLAND_DISPLAY").unwrap_or_default()
        ),
    })?;
    let mut script: std::collections::VecDeque<Action> = script.into();
    let scripted = !script.is_empty();
    // A script's `drag on` … `drag off`: its actions count as input (moving).
    let mut dragging = false;
    // Input polled at 60 Hz; a script's frames come as fast as they render.
    window.set_target_fps(if scripted { 0 } else { 60 });
    let mut adaptive = Adaptive::new(req.budget_ms);
    let mut shown: Option<Shown> = None;
    let mut dirty = true;
    let mut help = false;
    let mut last_input = Instant::now() - MOVING;
    let mut last_frame = Instant::now();
    let mut shown_ms = 0.0;
    let mut wait_until: Option<Instant> = None;
    let mut mouse: Option<(f32, f32)> = None;
    let mut buffer = vec![0u32; w * h];
    let mut last_blit = Instant::now();

    while window.is_open() {
        // 1. Input: the window's, then the script's next action.
        let mut actions = keys(&window, &mut help);
        let pos = window.get_mouse_pos(MouseMode::Pass);
        let (left, right) = (
            window.get_mouse_down(MouseButton::Left),
            window.get_mouse_down(MouseButton::Right),
        );
        if let (Some((x, y)), Some((px, py))) = (pos, mouse) {
            let (dx, dy) = (x - px, y - py);
            if (dx != 0.0 || dy != 0.0) && (left || right) {
                let ctrl = window.is_key_down(Key::LeftCtrl) || window.is_key_down(Key::RightCtrl);
                let shift =
                    window.is_key_down(Key::LeftShift) || window.is_key_down(Key::RightShift);
                actions.push(if left && ctrl {
                    Action::TurnLight(dx * DEG_PER_PX, -dy * DEG_PER_PX)
                } else if right || shift {
                    Action::Pan(-dx / h as f32, dy / h as f32)
                } else {
                    Action::Orbit(-dx * DEG_PER_PX, dy * DEG_PER_PX)
                });
            }
        }
        mouse = pos;
        if let Some((_, sy)) = window.get_scroll_wheel() {
            if sy != 0.0 {
                actions.push(Action::Zoom(0.9f32.powf(sy.signum())));
            }
        }
        if !actions.is_empty() {
            last_input = Instant::now();
        }
        if wait_until.is_some_and(|t| Instant::now() >= t) {
            wait_until = None;
        }
        let mut from_script = false;
        if wait_until.is_none() {
            if let Some(a) = script.pop_front() {
                actions.push(a);
                from_script = true;
            }
        }

        // 2. Apply.
        let now = Instant::now();
        let dt = (now - last_frame).as_secs_f32();
        for a in &actions {
            match v.apply(a)? {
                Effect::Redraw => dirty = true,
                Effect::None => {}
                Effect::Quit => return Ok(()),
                Effect::Wait(s) => {
                    // At most a day: a script's `wait 1e30` waits, it does not overflow.
                    let d = Duration::try_from_secs_f32(s.min(86_400.0)).unwrap_or_default();
                    wait_until = Some(Instant::now() + d)
                }
                Effect::Drag(on) => dragging = on,
                Effect::Wrote(p) => println!("wrote {}", p.display()),
                Effect::Print(text) => print!("{text}"),
                Effect::Grab(p) => {
                    // What the window shows at full resolution and up to date.
                    let s = show(&v, Scale::FULL, &mut adaptive)?;
                    grab(&p, &s.words, w, h)?;
                    println!("wrote {}", p.display());
                    shown = Some(s);
                    dirty = false;
                }
            }
        }
        // During a scripted drag (from its `drag on`) the script's actions are input.
        if from_script && dragging {
            last_input = Instant::now();
        }
        if v.advance(dt) {
            dirty = true;
        }
        last_frame = now;

        // 3. Render when the view changed, or at full resolution once it is still.
        let moving = v.playing || ((!scripted || dragging) && last_input.elapsed() < MOVING);
        let coarse = shown.as_ref().is_some_and(|s| !s.scale.is_full());
        let rendered = dirty || (coarse && !moving) || shown.is_none();
        if rendered {
            // The camera at rest (the time playing): frames reuse their trace.
            let at_rest = shown
                .as_ref()
                .is_some_and(|s| s.camera == v.camera(v.size.0, v.size.1));
            let scale = adaptive.scale(moving, v.size.0, v.size.1, at_rest);
            let t = Instant::now();
            let s = show(&v, scale, &mut adaptive)?;
            shown_ms = t.elapsed().as_secs_f64() * 1e3;
            if req.log.is_some() {
                log.push(frame_record(&s, shown_ms, moving, v.frame_number()));
            }
            shown = Some(s);
            dirty = false;
        }
        let Some(s) = &shown else { continue };
        // Idle (nothing new to show, no input): poll the window only; the last frame is
        // blitted again twice a second (windows that lost it).
        if !rendered && actions.is_empty() && last_blit.elapsed() < REBLIT {
            window.update();
            continue;
        }
        last_blit = Instant::now();
        buffer.copy_from_slice(&s.words);
        if v.hud {
            let mut lines = v.status(&s.stats, shown_ms, s.scale);
            if help {
                lines.extend(lumitex::viewer::HELP.iter().map(|l| l.to_string()));
            }
            hud::draw_text(&mut buffer, w, h, &lines);
        }
        window
            .update_with_buffer(&buffer, w, h)
            .map_err(|e| Error::Param {
                field: "display".into(),
                message: format!("the window stopped taking frames: {e}"),
            })?;
        window.set_title(&format!(
            "lumitex viewer - {name} - {:.1} ms",
            s.stats.total_ms
        ));
    }
    Ok(())
}

/// Renders at `scale` of the window and fills the window's size.
fn show(v: &Viewer, scale: Scale, adaptive: &mut Adaptive) -> Result<Shown> {
    let t = Instant::now();
    let (frame, stats) = v.render(scale)?;
    adaptive.record(
        scale,
        frame.width() as u64 * frame.height() as u64,
        t.elapsed().as_secs_f64() * 1e3,
        stats.trace_ms,
        stats.trace_reused,
    );
    let mut small = Vec::new();
    hud::pack(&frame, &mut small);
    let (w, h) = (v.size.0 as usize, v.size.1 as usize);
    let words = if (frame.width() as usize, frame.height() as usize) == (w, h) {
        small
    } else {
        let mut big = vec![0u32; w * h];
        hud::upscale(
            &small,
            frame.width() as usize,
            frame.height() as usize,
            &mut big,
            w,
            h,
        );
        big
    };
    Ok(Shown {
        words,
        scale,
        camera: v.camera(v.size.0, v.size.1),
        stats,
    })
}

/// One `--log` line: the frame's time to render and show (ms), the scale of the
/// window's size it was rendered at (`scale`, a fraction; `eighths`, 1 to 8), whether
/// the view was moving, the scene frame, and its Table 5 record
/// ([`lumitex::texture::FrameStats::to_json`]).
fn frame_record(s: &Shown, shown_ms: f64, moving: bool, frame: f32) -> String {
    format!(
        "{{\"shown_ms\":{shown_ms:.3},\"scale\":{},\"eighths\":{},\"moving\":{moving},\"scene_frame\":{frame:.3},\"stats\":{}}}",
        s.scale.factor(),
        s.scale.eighths(),
        s.stats.to_json(None)
    )
}

fn grab(path: &Path, words: &[u32], w: usize, h: usize) -> Result<()> {
    lumitex::output::check_extension(path, &["png"])?;
    lumitex::output::save_png_rgba8(path, w as u32, h as u32, &hud::unpack(words))
}

/// The keys pressed since the last frame, as actions (`?` toggles the help text): keys
/// that step (frames, zoom, wind) repeat while held, switches do not.
fn keys(window: &Window, help: &mut bool) -> Vec<Action> {
    let shift = window.is_key_down(Key::LeftShift) || window.is_key_down(Key::RightShift);
    let frames = if shift { 10 } else { 1 };
    let mut out = Vec::new();
    for k in window.get_keys_pressed(KeyRepeat::Yes) {
        out.push(match k {
            Key::Left => Action::Step(-frames),
            Key::Right => Action::Step(frames),
            Key::Equal | Key::NumPadPlus => Action::Zoom(0.9),
            Key::Minus | Key::NumPadMinus => Action::Zoom(1.0 / 0.9),
            Key::W => Action::WindAmplitude(1.25),
            Key::S => Action::WindAmplitude(0.8),
            Key::D => Action::WindSpeed(1.25),
            Key::A => Action::WindSpeed(0.8),
            _ => continue,
        });
    }
    for k in window.get_keys_pressed(KeyRepeat::No) {
        out.push(match k {
            Key::Escape | Key::Q => Action::Quit,
            Key::Space => Action::TogglePlay,
            Key::Home => Action::SetFrame(0),
            Key::Key0 => Action::SetWind(1.0, 1.0),
            Key::G => Action::Toggle(Toggle::Silhouettes),
            Key::K => Action::Toggle(Toggle::Classes),
            Key::U => Action::Toggle(Toggle::Untextured),
            Key::H => Action::Toggle(Toggle::Hud),
            Key::T => Action::Toggle(Toggle::Fast),
            Key::F => Action::CycleFilter,
            Key::M => Action::CycleLod,
            Key::R => Action::ResetCamera,
            Key::P => Action::Screenshot(None),
            Key::C => Action::PrintCamera,
            Key::Slash | Key::F1 => {
                *help = !*help;
                continue;
            }
            _ => continue,
        });
    }
    out
}
