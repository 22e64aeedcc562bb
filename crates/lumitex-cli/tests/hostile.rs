//! Hostile input: the real binary on every file of `tests/hostile/` (built by its
//! `make_corpus.py`) and on hostile situations made here (FIFOs, link loops, folders
//! where files belong, stale temporary files), each under a wall-clock timeout and a
//! 4 GiB address-space limit. Every case must end with its exit status (2: bad input,
//! 1: a failure to write), a message naming the file and the field, no panic and no
//! signal — and, for the memory bombs, without allocating what the file claims.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use lumitex::demo::demo_field;
use lumitex::lightfield::{self, Counts};

fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/hostile")
        .join(name)
}

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    seconds: f64,
}

/// Runs lumitex in `dir` with `env`, killed after `limit`, its address space capped.
fn run(dir: &Path, args: &[&str], env: &[(&str, &str)], limit: Duration) -> Outcome {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_lumitex"));
    cmd.args(args)
        .current_dir(dir)
        .env("CI", "true")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let cap = libc::rlimit {
                rlim_cur: 4 << 30,
                rlim_max: 4 << 30,
            };
            libc::setrlimit(libc::RLIMIT_AS, &cap);
            Ok(())
        });
    }
    let t0 = Instant::now();
    let mut child = cmd.spawn().expect("run lumitex");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let read = |r: &mut dyn std::io::Read| {
        let mut s = Vec::new();
        let _ = r.read_to_end(&mut s);
        String::from_utf8_lossy(&s).to_string()
    };
    let (tx, rx) = std::sync::mpsc::channel();
    let tx2 = tx.clone();
    std::thread::spawn(move || tx.send((0, read(&mut out))).ok());
    std::thread::spawn(move || tx2.send((1, read(&mut err))).ok());
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("lumitex {args:?} still running after {limit:?}: a hang");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut texts = [String::new(), String::new()];
    for _ in 0..2 {
        let (i, s) = rx.recv().unwrap();
        texts[i] = s;
    }
    use std::os::unix::process::ExitStatusExt;
    assert!(
        status.signal().is_none(),
        "lumitex {args:?} killed by signal {:?}: {}",
        status.signal(),
        texts[1]
    );
    let [stdout, stderr] = texts;
    Outcome {
        code: status.code(),
        stdout,
        stderr,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// Asserts a refusal: exit `code`, every `want` in the message, no panic, one error line.
fn refused(dir: &Path, args: &[&str], env: &[(&str, &str)], code: i32, want: &[&str]) -> Outcome {
    let o = run(dir, args, env, Duration::from_secs(60));
    assert_eq!(o.code, Some(code), "lumitex {args:?}: {}", o.stderr);
    for w in want {
        assert!(
            o.stderr.contains(w),
            "lumitex {args:?}: the message lacks '{w}': {}",
            o.stderr
        );
    }
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert!(!o.stderr.contains("RUST_BACKTRACE"), "{}", o.stderr);
    assert!(
        o.stderr.len() < 4096,
        "an error of {} bytes: {}",
        o.stderr.len(),
        &o.stderr[..400]
    );
    o
}

/// `lumitex view FILE` from a fixed camera into `out`.
fn view<'a>(file: &'a str, out: &'a str) -> [&'a str; 6] {
    [
        "view",
        file,
        "--eye=0.5,0.5,3",
        "--look-at=0.5,0.5,0",
        "-o",
        out,
    ]
}

fn small_field(dir: &Path) -> PathBuf {
    let p = dir.join("small.lfz");
    lightfield::save(&p, &demo_field(Counts::new(16, 16, 4, 4)).unwrap()).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn memory_bombs_are_refused_before_allocating() {
    let d = tempfile::tempdir().unwrap();
    // Every chunk entry of a 4 GiB field points at one 43-byte zstd frame.
    // (Under a budget that lets its claimed 4 GiB through, so the layout check is met.)
    let bomb = |f: &str| s(&corpus(f)).to_string();
    let f = bomb("alias-bomb.lfz");
    let v = view(&f, "v.png");
    refused(
        d.path(),
        &v,
        &[("LUMITEX_MAX_FIELD_BYTES", "64G")],
        2,
        &["alias-bomb.lfz", "slab[0].chunk[1].offset", "overlaps"],
    );
    // Six 4 GiB slabs (24 GiB, 32 GiB with the linear copy) in 148 KB; 512 GiB in 197 KB.
    for f in ["claims-24g.lfz", "claims-512g.lfz"] {
        let path = bomb(f);
        let v = view(&path, "v.png");
        let o = refused(
            d.path(),
            &v,
            &[],
            2,
            &[f, "exceeds the limit", "LUMITEX_MAX_FIELD_BYTES"],
        );
        assert!(o.seconds < 10.0, "{f} took {} s", o.seconds);
    }
    // 1 GiB of zeros in 35 KB of distinct chunks: refused for its ratio, unless asked.
    refused(
        d.path(),
        &["info", s(&corpus("ratio-bomb.lfz"))],
        &[],
        2,
        &["ratio-bomb.lfz", "compression ratio", "LUMITEX_MAX_RATIO"],
    );
    let o = run(
        d.path(),
        &["info", s(&corpus("ratio-bomb.lfz"))],
        &[("LUMITEX_MAX_RATIO", "100000")],
        Duration::from_secs(60),
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(o.stdout.contains("checksums: ok"), "{}", o.stdout);
    // The budget is the user's to set, and an unreadable setting is an error.
    let small = small_field(d.path());
    let v = view(s(&small), "v.png");
    refused(
        d.path(),
        &v,
        &[("LUMITEX_MAX_FIELD_BYTES", "16K")],
        2,
        &["small.lfz", "memory", "16384"],
    );
    refused(
        d.path(),
        &v,
        &[("LUMITEX_MAX_FIELD_BYTES", "lots")],
        2,
        &["LUMITEX_MAX_FIELD_BYTES", "lots"],
    );
    let o = run(
        d.path(),
        &v,
        &[("LUMITEX_MAX_FIELD_BYTES", "1G")],
        Duration::from_secs(60),
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
}

#[test]
fn malformed_light_fields_are_refused_naming_the_field() {
    let d = tempfile::tempdir().unwrap();
    let p = corpus("coincident-planes.lfz");
    refused(
        d.path(),
        &view(s(&p), "v.png"),
        &[],
        2,
        &[
            "coincident-planes.lfz",
            "slab[0].st",
            "lies in the UV plane",
        ],
    );
    // Stored checksums that match bytes which do not decode: info says so, per chunk.
    let o = run(
        d.path(),
        &["info", s(&corpus("undecodable.lfz"))],
        &[],
        Duration::from_secs(20),
    );
    assert!(
        o.stdout.contains("BAD chunk(s): slab[0].chunk[0] (zstd"),
        "{}",
        o.stdout
    );
    assert_eq!(o.code, Some(2), "{}", o.stderr);
    assert!(
        o.stderr.contains("undecodable.lfz: checksums"),
        "{}",
        o.stderr
    );
    assert!(!o.stdout.contains("checksums: ok"), "{}", o.stdout);
    // A 2 MiB header token is quoted by its start and its length, not echoed whole.
    let o = refused(
        d.path(),
        &["info", s(&corpus("long-token.lif"))],
        &[],
        2,
        &["long-token.lif", "bytes)"],
    );
    assert!(o.stderr.len() < 1000, "{}", o.stderr.len());
}

#[test]
fn hostile_meshes_are_refused_by_capture_and_texture() {
    let d = tempfile::tempdir().unwrap();
    let f = small_field(d.path());
    let cases: [(&str, &[&str]); 10] = [
        ("huge-vertex.obj", &["positions", "vertex 2", "1e15"]),
        ("nan-vertex.obj", &["positions", "vertex 2", "not finite"]),
        ("node-cycle.gltf", &["nodes[1]", "reached twice"]),
        ("accessor-lies.gltf", &["indices", "claims 1000000"]),
        ("uri-absolute.gltf", &["buffers[0].uri", "absolute"]),
        (
            "uri-parent.gltf",
            &["buffers[0].uri", "leaves the model's folder"],
        ),
        // Found by the mesh fuzz target: a Vec4 POSITION tripped gltf's reader.
        ("fuzz-stride.glb", &["POSITION", "requires Vec3"]),
        // And a GLB header length below 12 underflowed its length arithmetic.
        (
            "fuzz-glb-length.glb",
            &["glb header.length", "shorter than the 12-byte header"],
        ),
        // And a face index tobj multiplied unchecked (overflow).
        ("fuzz-face-index.obj", &["line 14", "face index"]),
        // And a POSITION naming a missing accessor made gltf's validator index past the end.
        (
            "fuzz-position-index.gltf",
            &["attributes.POSITION", "names accessor 0 of the 0"],
        ),
    ];
    for (mesh, want) in cases {
        let m = corpus(mesh);
        let mut w = want.to_vec();
        w.push(mesh);
        refused(
            d.path(),
            &["capture", s(&m), "--res", "4x4x2x2", "-o", "c.lfz"],
            &[],
            2,
            &w,
        );
        refused(
            d.path(),
            &[
                "texture",
                s(&f),
                "--surface",
                s(&m),
                "--eye=0,1,3",
                "--look-at=0,0,0",
                "--size",
                "32x32",
                "-o",
                "t.png",
            ],
            &[],
            2,
            &w,
        );
    }
    refused(
        d.path(),
        &[
            "texture",
            s(&f),
            "--surface",
            s(&corpus("no-uvs.obj")),
            "--eye=0,1,3",
            "--look-at=0,0,0",
            "-o",
            "t.png",
        ],
        &[],
        2,
        &["no-uvs.obj", "UV"],
    );
}

#[test]
fn image_grid_parameters_are_whole_and_named_with_their_file() {
    let d = tempfile::tempdir().unwrap();
    refused(
        d.path(),
        &["import", s(&corpus("hci-fractional")), "-o", "x.lfz"],
        &[],
        2,
        &[
            "parameters.cfg",
            "num_cams_x",
            "1.5 is not a whole camera count",
        ],
    );
    refused(
        d.path(),
        &["import", s(&corpus("hci-nan")), "-o", "x.lfz"],
        &[],
        2,
        &["hci-nan/parameters.cfg", "baseline_mm", "NaN"],
    );
}

#[test]
fn warps_evaluate_in_linear_time_and_name_their_keys_once() {
    let d = tempfile::tempdir().unwrap();
    // 4000 control points: 455 s for one 32x32 frame when evaluation was O(n^2).
    let o = run(
        d.path(),
        &[
            "warp-plot",
            "--warps",
            s(&corpus("spline-4000.toml")),
            "--size",
            "32x32",
            "-o",
            "w.png",
        ],
        &[],
        Duration::from_secs(60),
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    let o = refused(
        d.path(),
        &[
            "warp-plot",
            "--warps",
            s(&corpus("unknown-key.toml")),
            "-o",
            "w.png",
        ],
        &[],
        2,
        &[
            "unknown-key.toml",
            "warp[0].points:",
            "unknown field `points`",
        ],
    );
    assert!(!o.stderr.contains("points.points"), "{}", o.stderr);
}

#[test]
fn non_files_where_files_belong_are_input_errors() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let fifo = dir.join("fifo.lfz");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    refused(
        dir,
        &["info", "fifo.lfz"],
        &[],
        2,
        &["fifo.lfz", "not a regular file"],
    );
    std::os::unix::fs::symlink("loop-b.lfz", dir.join("loop-a.lfz")).unwrap();
    std::os::unix::fs::symlink("loop-a.lfz", dir.join("loop-b.lfz")).unwrap();
    refused(dir, &["info", "loop-a.lfz"], &[], 2, &["loop-a.lfz"]);
    std::fs::create_dir(dir.join("scene.toml")).unwrap();
    refused(
        dir,
        &["check", "scene.toml"],
        &[],
        2,
        &["scene.toml", "is a folder"],
    );
    refused(
        dir,
        &["render", "scene.toml"],
        &[],
        2,
        &["scene.toml", "is a folder"],
    );
    std::fs::create_dir(dir.join("warps.toml")).unwrap();
    refused(
        dir,
        &["warp-plot", "--warps", "warps.toml", "-o", "w.png"],
        &[],
        2,
        &["warps.toml"],
    );
    let f = small_field(dir);
    refused(
        dir,
        &["import", s(&f), "-o", "x.lfz"],
        &[],
        2,
        &["small.lfz"],
    );
    // A write that fails is status 1, however the operating system words it.
    refused(
        dir,
        &view(s(&f), "/nonexistent/dir/x.png"),
        &[],
        1,
        &["/nonexistent/dir/x.png"],
    );
    // A PNG is never written under another format's name.
    refused(
        dir,
        &view(s(&f), "x.bmp"),
        &[],
        2,
        &["x.bmp", "extension", ".png"],
    );
    assert!(!dir.join("x.bmp").exists());
}

#[test]
fn check_refuses_what_render_refuses() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let f = small_field(dir);
    std::fs::write(dir.join("corrupt.lfz"), b"\x89LFZ\r\n\x1a\nnonsense").unwrap();
    std::fs::create_dir(dir.join("folder.lfz")).unwrap();
    let scene = |field: &str, surface: &str, extra: &str| {
        format!(
            "{extra}\n[camera]\neye = [0, 1, 3]\nlook_at = [0, 0, 0]\n\n[field.fur]\nfile = \"{field}\"\n\n[[object]]\nsurface = \"{surface}\"\ntexture = \"fur\"\n"
        )
    };
    let out = "[output]\nsize = [32, 32]\nfolder = \"out\"";
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "missing-field",
            scene("nowhere.lfz", "sphere", out),
            vec!["nowhere.lfz"],
        ),
        (
            "folder-field",
            scene("folder.lfz", "sphere", out),
            vec!["folder.lfz"],
        ),
        (
            "corrupt-field",
            scene("corrupt.lfz", "sphere", out),
            vec!["corrupt.lfz", "version"],
        ),
        (
            "unreadable-mesh",
            scene(s(&f), "nowhere.obj", out),
            vec!["nowhere.obj"],
        ),
        (
            "nan-mesh",
            scene(s(&f), s(&corpus("nan-vertex.obj")), out),
            vec!["nan-vertex.obj", "positions"],
        ),
        (
            "no-uv-mesh",
            scene(s(&f), s(&corpus("no-uvs.obj")), out),
            vec!["no-uvs.obj", "UV"],
        ),
        (
            "up-parallel",
            scene(s(&f), "sphere", out)
                .replace("look_at = [0, 0, 0]", "look_at = [0, 0, 0]\nup = [0, 1, 3]"),
            vec!["up-parallel.toml", "line 7", "camera.up", "parallel"],
        ),
        (
            "gif-without-png",
            scene(s(&f), "sphere", &format!("{out}\nformats = [\"gif\"]")),
            vec![
                "gif-without-png.toml",
                "line 4",
                "output.formats",
                "gif is assembled from the PNG frames",
            ],
        ),
        (
            "no-formats",
            scene(s(&f), "sphere", &format!("{out}\nformats = []")),
            vec!["no-formats.toml", "output.formats", "is empty"],
        ),
    ];
    for (name, text, want) in cases {
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let a = refused(dir, &["check", s(&p)], &[], 2, &want);
        let b = refused(dir, &["render", s(&p)], &[], 2, &want);
        fn error(t: &str) -> Vec<&str> {
            t.lines()
                .filter(|l| l.starts_with("lumitex: error:"))
                .collect()
        }
        assert_eq!(
            error(&a.stderr),
            error(&b.stderr),
            "check and render disagree on {name}"
        );
    }
    // And a scene check accepts, render renders.
    let p = dir.join("good.toml");
    std::fs::write(&p, scene(s(&f), "sphere", out)).unwrap();
    let o = run(dir, &["check", s(&p)], &[], Duration::from_secs(60));
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(
        o.stdout.contains("1 files read and verified"),
        "{}",
        o.stdout
    );
    let o = run(dir, &["render", s(&p)], &[], Duration::from_secs(60));
    assert_eq!(o.code, Some(0), "{}", o.stderr);
}

#[test]
fn stale_temporary_files_of_dead_runs_are_removed_and_live_ones_kept() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let f = small_field(dir);
    let prefix = lumitex::output::temp_file_prefix;
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    // A PID above Linux's largest (2^22) never runs; this test's own PID does.
    let dead = out.join(format!("{}abcdef.part", prefix(4_999_999)));
    let live = out.join(format!("{}abcdef.part", prefix(std::process::id())));
    let other_host = out.join(".lumitex-elsewhere-4999999-abcdef.part");
    let not_ours = out.join(".notes-4999999.part");
    for p in [&dead, &live, &other_host, &not_ours] {
        std::fs::write(p, b"half a frame").unwrap();
    }
    let o = run(dir, &view(s(&f), "out/v.png"), &[], Duration::from_secs(60));
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(!dead.exists(), "a dead run's temporary file survived");
    assert!(live.exists() && other_host.exists() && not_ours.exists());
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(names.len(), 4, "{names:?}");
}

#[test]
fn a_panic_is_reported_as_an_internal_error_with_status_1() {
    let d = tempfile::tempdir().unwrap();
    let o = run(
        d.path(),
        &["info", "x.lfz"],
        &[("LUMITEX_TEST_INTERNAL_PANIC", "1")],
        Duration::from_secs(20),
    );
    assert_eq!(o.code, Some(1), "{}", o.stderr);
    assert!(
        o.stderr.contains("lumitex: internal error:"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("please report"), "{}", o.stderr);
    assert!(!o.stderr.contains("panicked at"), "{}", o.stderr);
    assert!(!o.stderr.contains("RUST_BACKTRACE"), "{}", o.stderr);
}

#[test]
fn contact_sheets_of_many_cameras_neither_hang_nor_divide_by_zero() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let p = dir.join("wide.lfz");
    lightfield::save(&p, &demo_field(Counts::new(1, 1, 1024, 1)).unwrap()).unwrap();
    // The default --max-size 2048 is below the 2049 pixels 1024 cameras need: raised.
    for extra in [&[][..], &["--max-size", "3"][..]] {
        let mut a = vec!["sheet", s(&p), "-o", "sheet.png"];
        a.extend_from_slice(extra);
        let o = run(dir, &a, &[], Duration::from_secs(30));
        assert_eq!(o.code, Some(0), "{a:?}: {}", o.stderr);
        let img = image::open(dir.join("sheet.png")).unwrap();
        assert_eq!((img.width(), img.height()), (2049, 3));
    }
}
