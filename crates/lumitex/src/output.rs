//! Writing files atomically: every output goes to a temporary file in the destination's
//! folder and is renamed over the final name only once complete, so an interrupted
//! render never leaves a half-written file under the final name.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::frame::Frame;

/// The prefix of lumitex's temporary files: `.lumitex-HOST-PID-XXXXXX.part`.
const TEMP_PREFIX: &str = ".lumitex-";
const TEMP_SUFFIX: &str = ".part";

/// This machine's name, reduced to characters safe in a file name.
fn host() -> &'static str {
    static HOST: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    HOST.get_or_init(|| {
        let h = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let h: String = h
            .trim()
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .take(32)
            .collect();
        if h.is_empty() {
            "host".into()
        } else {
            h
        }
    })
}

/// The start of the name of a temporary file process `pid` writes on this machine:
/// `.lumitex-HOST-PID-` (then six random characters and `.part`).
pub fn temp_file_prefix(pid: u32) -> String {
    format!("{TEMP_PREFIX}{}-{pid}-", host())
}

/// Whether process `pid` is running on this machine (Linux `/proc`; elsewhere every
/// process counts as running, so nothing is removed).
fn alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes the temporary files that interrupted lumitex runs left in `dir`: those named
/// `.lumitex-HOST-PID-*.part` with this machine's HOST and a PID that is no longer
/// running (so a concurrent writer's, or another machine's on a shared folder, are kept),
/// and those of the older pattern `.lumitex-XXXXXX.part` untouched for an hour. Each
/// folder is swept once per process, the first time lumitex writes into it. Returns the
/// files removed.
pub fn remove_stale_temp_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut removed = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return removed;
    };
    let ours = format!("{TEMP_PREFIX}{}-", host());
    for e in rd.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(stem) = name
            .strip_prefix(TEMP_PREFIX)
            .and_then(|n| n.strip_suffix(TEMP_SUFFIX))
        else {
            continue;
        };
        let stale = if let Some(rest) = name.strip_prefix(&ours) {
            rest.split('-')
                .next()
                .and_then(|p| p.parse::<u32>().ok())
                .is_some_and(|pid| pid != std::process::id() && !alive(pid))
        } else {
            let legacy = stem.len() == 6 && stem.chars().all(|c| c.is_ascii_alphanumeric());
            legacy
                && e.metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .is_some_and(|age| age.as_secs() > 3600)
        };
        if stale
            && e.file_type().is_ok_and(|t| t.is_file())
            && std::fs::remove_file(e.path()).is_ok()
        {
            removed.push(e.path());
        }
    }
    removed
}

/// Sweeps `dir` for stale temporary files the first time this process writes there.
fn sweep_once(dir: &Path) {
    static SWEPT: std::sync::Mutex<Vec<std::path::PathBuf>> = std::sync::Mutex::new(Vec::new());
    let mut swept = SWEPT.lock().unwrap_or_else(|e| e.into_inner());
    if !swept.iter().any(|d| d == dir) {
        swept.push(dir.to_path_buf());
        remove_stale_temp_files(dir);
    }
}

/// Writes `path` through `write`, atomically (temp file + rename). The temporary file is
/// `.lumitex-HOST-PID-XXXXXX.part` beside `path`; one left by an interrupted run is
/// removed the next time lumitex writes into that folder ([`remove_stale_temp_files`]).
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    sweep_once(dir);
    let prefix = temp_file_prefix(std::process::id());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(TEMP_SUFFIX);
    // Temporary files are private (0600) by default; outputs are ordinary files.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(|e| Error::io(path, "creating a temporary file beside it", e))?;
    {
        let mut buf = std::io::BufWriter::new(tmp.as_file_mut());
        write(&mut buf)?;
        buf.flush().map_err(|e| Error::io(path, "writing", e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| Error::io(path, "syncing", e))?;
    tmp.persist(path)
        .map_err(|e| Error::io(path, "renaming the finished file into place", e.error))?;
    Ok(())
}

/// Encodes RGBA8 pixels as PNG bytes.
pub fn encode_png(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgba, width, height, image::ExtendedColorType::Rgba8)
        .map_err(|e| Error::param("png", e.to_string()))?;
    Ok(out)
}

use image::ImageEncoder;

/// Checks that an output path ends in one of `exts` (lowercase, without the dot), so
/// that no file is ever written in one format under another's name.
pub fn check_extension(path: &Path, exts: &[&str]) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref().is_some_and(|e| exts.contains(&e)) {
        return Ok(());
    }
    let list: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
    Err(Error::format(
        path,
        "extension",
        format!(
            "this output is written as {}: name it {}",
            exts[0].to_ascii_uppercase(),
            list.join(" or ")
        ),
    ))
}

/// Writes `text` to `path`, atomically (logs, tables).
pub fn save_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// Writes RGBA8 pixels as a PNG, atomically.
pub fn save_png_rgba8(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    check_extension(path, &["png"])?;
    let bytes = encode_png(width, height, rgba)?;
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// Writes values in [0, 1] (one per pixel, rows top to bottom) as an 8-bit grey PNG,
/// atomically: the coverage masks of reference frames.
pub fn save_mask_png(path: &Path, width: u32, height: u32, values: &[f32]) -> Result<()> {
    let grey: Vec<u8> = values
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(&grey, width, height, image::ExtendedColorType::L8)
        .map_err(|e| Error::param("png", e.to_string()))?;
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// Writes a frame as an 8-bit sRGB PNG with straight alpha, atomically.
pub fn save_png(path: &Path, frame: &Frame) -> Result<()> {
    save_png_rgba8(path, frame.width(), frame.height(), &frame.to_rgba8())
}

/// Creates a folder (and parents), naming it in the error.
pub fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, "creating folder", e))
}

/// The rate a GIF of `fps` frames per second plays at: GIF frame delays are whole
/// hundredths of a second, so 24 fps becomes a 4/100 s delay, 25 fps.
pub fn gif_fps(fps: f32) -> f32 {
    100.0 / gif_delay_cs(fps) as f32
}

fn gif_delay_cs(fps: f32) -> u32 {
    ((100.0 / fps.max(0.01)).round() as u32).max(1)
}

/// The note a writer prints when a GIF cannot keep the requested rate ([`gif_fps`]).
pub fn gif_rate_note(fps: f32) -> Option<String> {
    let g = gif_fps(fps);
    ((g - fps).abs() > 1e-3 * fps).then(|| {
        format!(
            "GIF frame delays are whole hundredths of a second: {fps} fps plays at {g} fps in the GIF (the PNG/APNG frames keep {fps})"
        )
    })
}

/// Writes an animated GIF of RGBA8 frames (all `width`×`height`), atomically; each frame
/// lasts the nearest whole hundredth of a second to 1/fps ([`gif_fps`]). The sequence
/// shares one palette (`gif_palette`): no colour flicker from frame to frame, and the
/// palette is learnt once rather than per frame (which was a third of an animation's
/// time); frames are indexed and compressed in parallel, then written in order.
pub fn save_gif(path: &Path, width: u32, height: u32, frames: &[Vec<u8>], fps: f32) -> Result<()> {
    use rayon::prelude::*;
    check_extension(path, &["gif"])?;
    let too_big = || {
        Error::param(
            "gif",
            format!("{width}x{height} frames exceed the GIF limit of 65535 pixels a side"),
        )
    };
    let (w, h) = (
        u16::try_from(width).map_err(|_| too_big())?,
        u16::try_from(height).map_err(|_| too_big())?,
    );
    let len = width as usize * height as usize * 4;
    if let Some(k) = frames.iter().position(|f| f.len() != len) {
        return Err(Error::param(
            "gif",
            format!(
                "frame {k} has {} bytes, not the {len} of {width}x{height} RGBA8",
                frames[k].len()
            ),
        ));
    }
    let delay = u16::try_from(gif_delay_cs(fps)).unwrap_or(u16::MAX);
    let palette = gif_palette(frames);
    // Each frame's indices and LZW stream.
    let encoded: Vec<gif::Frame> = frames
        .par_iter()
        .map(|f| {
            let indices: Vec<u8> = f.chunks_exact(4).map(|p| palette.index_of(p)).collect();
            let mut frame = gif::Frame::from_indexed_pixels(w, h, indices, palette.transparent);
            frame.delay = delay;
            frame.dispose = gif::DisposalMethod::Background;
            frame.make_lzw_pre_encoded();
            frame
        })
        .collect();
    // The file, frames in order.
    let err = |e: gif::EncodingError| Error::param("gif", e.to_string());
    let mut enc = gif::Encoder::new(Vec::new(), w, h, &palette.rgb).map_err(err)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(err)?;
    for f in &encoded {
        enc.write_lzw_pre_encoded_frame(f).map_err(err)?;
    }
    let bytes = enc.into_inner().map_err(err)?;
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// A GIF sequence's one palette (`gif_palette`).
struct GifPalette {
    /// RGB triples (≤ 256).
    rgb: Vec<u8>,
    colours: GifColours,
    /// The index fully transparent pixels (alpha 0) take, when any pixel is.
    transparent: Option<u8>,
}

impl GifPalette {
    /// The index of RGBA8 pixel `p` (GIF has one bit of alpha: 0 is transparent).
    #[inline]
    fn index_of(&self, p: &[u8]) -> u8 {
        if p[3] == 0 {
            if let Some(t) = self.transparent {
                return t;
            }
        }
        match &self.colours {
            GifColours::Exact(c) => c.binary_search(&[p[0], p[1], p[2]]).unwrap_or(0) as u8,
            GifColours::Learnt(nq) => nq.index_of(&[p[0], p[1], p[2], 255]) as u8,
        }
    }
}

/// How a [`GifPalette`] indexes opaque pixels.
enum GifColours {
    /// The sequence's own colours (≤ 256), sorted.
    Exact(Vec<[u8; 3]>),
    /// NeuQuant's network.
    Learnt(color_quant::NeuQuant),
}

/// Frames at most this many frames' worth of pixels train a sequence's palette.
const GIF_PALETTE_FRAMES: usize = 4;

/// One palette for a whole GIF sequence: its colours exactly when there are at most 256
/// (a transparent slot beside them when any pixel's alpha is 0), else NeuQuant's 256
/// learnt from up to [`GIF_PALETTE_FRAMES`] frames spread through the sequence — 255 and a transparent
/// slot when any pixel's alpha is 0, so no opaque colour reads as transparent.
fn gif_palette(frames: &[Vec<u8>]) -> GifPalette {
    let pixels = || frames.iter().flat_map(|f| f.chunks_exact(4));
    let any_clear = pixels().any(|p| p[3] == 0);
    // Exact, when the sequence has few colours.
    let mut colours = std::collections::BTreeSet::new();
    let few = pixels().filter(|p| p[3] != 0).all(|p| {
        colours.insert([p[0], p[1], p[2]]);
        colours.len() <= 256
    }) && colours.len() + usize::from(any_clear) <= 256;
    if few {
        let exact: Vec<[u8; 3]> = colours.into_iter().collect();
        let mut rgb: Vec<u8> = exact.iter().flatten().copied().collect();
        let transparent = any_clear.then(|| {
            rgb.extend([0, 0, 0]);
            exact.len() as u8
        });
        if rgb.is_empty() {
            rgb.extend([0, 0, 0]);
        }
        return GifPalette {
            rgb,
            colours: GifColours::Exact(exact),
            transparent,
        };
    }
    // Learnt, from frames spread through the sequence (opaque: GIF keeps no alpha).
    let step = frames.len().div_ceil(GIF_PALETTE_FRAMES).max(1);
    let sample: Vec<u8> = frames
        .iter()
        .step_by(step)
        .flat_map(|f| f.chunks_exact(4))
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    // NeuQuant learns from every `fac`-th pixel: 10 (as `gif`'s own default) from a
    // million pixels up, every pixel of a small sequence (which 10 under-trains).
    let fac = (sample.len() / 4 / 100_000).clamp(1, 10) as i32;
    let nq = color_quant::NeuQuant::new(fac, 256 - usize::from(any_clear), &sample);
    let mut rgb = nq.color_map_rgb();
    let transparent = any_clear.then(|| {
        rgb.extend([0, 0, 0]);
        255
    });
    GifPalette {
        rgb,
        transparent,
        colours: GifColours::Learnt(nq),
    }
}

/// Writes an animated PNG (APNG) of RGBA8 frames, atomically.
pub fn save_apng(path: &Path, width: u32, height: u32, frames: &[Vec<u8>], fps: f32) -> Result<()> {
    check_extension(path, &["png", "apng"])?;
    let err = |e: png::EncodingError| Error::param("apng", e.to_string());
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_animated(frames.len().max(1) as u32, 0)
            .map_err(err)?;
        let (num, den) = if fps.fract() == 0.0 && fps >= 1.0 {
            (1u16, fps as u16)
        } else {
            ((1000.0 / fps.max(0.01)).round() as u16, 1000u16)
        };
        enc.set_frame_delay(num, den).map_err(err)?;
        let mut w = enc.write_header().map_err(err)?;
        for f in frames {
            w.write_image_data(f).map_err(err)?;
        }
        w.finish().map_err(err)?;
    }
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// Writes a frame as OpenEXR: linear float RGBA, premultiplied alpha (the EXR convention),
/// atomically.
pub fn save_exr(path: &Path, frame: &Frame) -> Result<()> {
    check_extension(path, &["exr"])?;
    let data: Vec<f32> = frame
        .pixels()
        .iter()
        .flat_map(|p| [p.x, p.y, p.z, p.w])
        .collect();
    let img = image::Rgba32FImage::from_raw(frame.width(), frame.height(), data)
        .ok_or_else(|| Error::param("exr", "frame size mismatch"))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    image::DynamicImage::ImageRgba32F(img)
        .write_to(&mut bytes, image::ImageFormat::OpenExr)
        .map_err(|e| Error::param("exr", e.to_string()))?;
    let bytes = bytes.into_inner();
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// Whether `e` is [`save_mp4`]'s "ffmpeg is not on PATH".
pub fn ffmpeg_missing(e: &Error) -> bool {
    matches!(e, Error::Param { field, message } if field == "mp4" && message.starts_with("ffmpeg is not on PATH"))
}

/// Encodes PNG frames `pattern` (an ffmpeg `%04d` pattern) into an H.264 MP4 with ffmpeg,
/// when ffmpeg is on PATH; written under a temporary name and renamed.
pub fn save_mp4(path: &Path, pattern: &Path, first: i64, fps: f32) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = dir.join(format!(
        ".lumitex-{}.part.mp4",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("out")
    ));
    let out = std::process::Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-framerate"])
        .arg(format!("{fps}"))
        .args(["-start_number", &first.to_string(), "-i"])
        .arg(pattern)
        .args([
            "-pix_fmt",
            "yuv420p",
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        ])
        .arg(&tmp)
        .output();
    match out {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(Error::param(
            "mp4",
            "ffmpeg is not on PATH: install it (e.g. apt install ffmpeg) or drop \"mp4\" from the outputs; the PNG frames are written",
        )),
        Err(e) => Err(Error::io(path, "running ffmpeg", e)),
        Ok(o) if !o.status.success() => {
            let _ = std::fs::remove_file(&tmp);
            Err(Error::param(
                "mp4",
                format!("ffmpeg failed: {}", String::from_utf8_lossy(&o.stderr).trim()),
            ))
        }
        Ok(_) => std::fs::rename(&tmp, path).map_err(|e| Error::io(path, "renaming", e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gif_rates_are_whole_hundredths_and_said_so() {
        assert_eq!(gif_fps(24.0), 25.0);
        assert_eq!(gif_fps(25.0), 25.0);
        assert_eq!(gif_fps(12.0), 12.5);
        assert_eq!(gif_fps(1000.0), 100.0);
        assert!(gif_rate_note(24.0).is_some_and(|n| n.contains("25 fps")));
        assert!(gif_rate_note(25.0).is_none() && gif_rate_note(50.0).is_none());
        // The delay written is the one gif_fps reports.
        let d = tempfile::tempdir().unwrap();
        let two = [vec![0, 0, 0, 255], vec![255; 4]];
        let frames = gif_round_trip(&d.path().join("a.gif"), 1, 1, &two, 24.0);
        assert_eq!(frames[0].delay().numer_denom_ms(), (40, 1));
    }

    /// `frames` written to a GIF at `path` and decoded back.
    fn gif_round_trip(
        path: &Path,
        w: u32,
        h: u32,
        frames: &[Vec<u8>],
        fps: f32,
    ) -> Vec<image::Frame> {
        use image::AnimationDecoder;
        save_gif(path, w, h, frames, fps).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let dec = image::codecs::gif::GifDecoder::new(file).unwrap();
        dec.into_frames().collect_frames().unwrap()
    }

    #[test]
    fn gif_frames_made_in_parallel_come_back_in_order_and_close() {
        // Four 24×16 frames of 16 flat blocks each, in different colours (64 in all: an
        // exact palette): decoded, each is within the palette's error of its own input
        // (and far from the others), in order.
        let (w, h) = (24u32, 16u32);
        let frame = |k: u32| -> Vec<u8> {
            (0..w * h)
                .flat_map(|i| {
                    let (x, y) = (i % w / 6, i / w / 4);
                    [(x * 80) as u8, (y * 80) as u8, (k * 60) as u8, 255]
                })
                .collect()
        };
        let frames: Vec<Vec<u8>> = (0..4).map(frame).collect();
        let d = tempfile::tempdir().unwrap();
        let back = gif_round_trip(&d.path().join("seq.gif"), w, h, &frames, 12.5);
        assert_eq!(back.len(), 4);
        let err = |a: &[u8], b: &[u8]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (*x as f64 - *y as f64).abs())
                .sum::<f64>()
                / a.len() as f64
        };
        for (k, f) in back.iter().enumerate() {
            assert_eq!(f.delay().numer_denom_ms(), (80, 1));
            let got = f.buffer().as_raw();
            let own = err(got, &frames[k]);
            assert!(own < 3.0, "frame {k}: mean error {own}");
            for (j, other) in frames.iter().enumerate().filter(|(j, _)| *j != k) {
                assert!(err(got, other) > 10.0, "frame {k} reads like frame {j}");
            }
        }
        // A frame of the wrong size, or frames too big for GIF: an error, no file.
        let q = d.path().join("bad.gif");
        let e = save_gif(&q, w, h, &[frames[0].clone(), vec![0; 8]], 25.0).unwrap_err();
        assert!(e.to_string().contains("frame 1"), "{e}");
        let e = save_gif(&q, 70_000, 1, &[vec![0; 280_000]], 25.0).unwrap_err();
        assert!(e.to_string().contains("65535"), "{e}");
        assert!(!q.exists());
    }

    #[test]
    fn a_gif_sequence_of_many_colours_shares_one_palette_and_keeps_transparency() {
        // Three 64×48 gradients (3 072 colours each, > 256: the learnt palette), the last
        // with a transparent corner: each decodes within the palette's error of its own
        // frame and far from the others, the corner transparent and nothing else.
        let (w, h) = (64u32, 48u32);
        let frame = |k: u32| -> Vec<u8> {
            (0..w * h)
                .flat_map(|i| {
                    let (x, y) = (i % w, i / w);
                    let clear = k == 2 && x < 8 && y < 8;
                    [
                        (x * 4) as u8,
                        (y * 5) as u8,
                        (40 + k * 70) as u8,
                        if clear { 0 } else { 255 },
                    ]
                })
                .collect()
        };
        let frames: Vec<Vec<u8>> = (0..3).map(frame).collect();
        let palette = gif_palette(&frames);
        assert!(matches!(palette.colours, GifColours::Learnt(_)));
        assert_eq!(palette.transparent, Some(255));
        assert_eq!(palette.rgb.len(), 256 * 3);
        let d = tempfile::tempdir().unwrap();
        let back = gif_round_trip(&d.path().join("many.gif"), w, h, &frames, 10.0);
        assert_eq!(back.len(), 3);
        let rgb_err = |a: &[u8], b: &[u8]| {
            let (mut e, mut n) = (0.0, 0.0);
            for (p, q) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
                if q[3] != 0 {
                    e += (0..3)
                        .map(|c| (p[c] as f64 - q[c] as f64).abs())
                        .sum::<f64>();
                    n += 3.0;
                }
            }
            e / n
        };
        for (k, f) in back.iter().enumerate() {
            let got = f.buffer().as_raw();
            let own = rgb_err(got, &frames[k]);
            // 9 216 colours in 255: a few levels of error, a tenth of the frames' distance.
            assert!(own < 8.0, "frame {k}: mean error {own}");
            for (j, other) in frames.iter().enumerate().filter(|(j, _)| *j != k) {
                assert!(rgb_err(got, other) > 20.0, "frame {k} reads like frame {j}");
            }
            let clear = got
                .chunks_exact(4)
                .enumerate()
                .filter(|(_, px)| px[3] == 0)
                .map(|(i, _)| i as u32)
                .collect::<Vec<_>>();
            if k == 2 {
                assert_eq!(clear.len(), 64);
                assert!(clear.iter().all(|i| i % w < 8 && i / w < 8));
            } else {
                assert!(clear.is_empty(), "frame {k} has transparent pixels");
            }
        }
    }

    #[test]
    fn outputs_are_written_only_under_their_own_extension() {
        let d = tempfile::tempdir().unwrap();
        for bad in ["x.bmp", "x", "x.png.tmp"] {
            let p = d.path().join(bad);
            let e = save_png_rgba8(&p, 1, 1, &[0, 0, 0, 255]).unwrap_err();
            assert!(e.to_string().contains("extension"), "{e}");
            assert!(!p.exists());
        }
        save_png_rgba8(&d.path().join("x.PNG"), 1, 1, &[0, 0, 0, 255]).unwrap();
    }

    #[test]
    fn failed_write_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.png");
        let r = write_atomic(&p, |w| {
            w.write_all(b"half").unwrap();
            Err(Error::param("test", "interrupted"))
        });
        assert!(r.is_err());
        assert!(!p.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "temp file left behind"
        );
    }

    #[cfg(unix)]
    #[test]
    fn outputs_are_world_readable() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.bin");
        write_atomic(&p, |w| w.write_all(b"x").map_err(|e| Error::io(&p, "w", e))).unwrap();
        assert_eq!(
            std::fs::metadata(&p).unwrap().permissions().mode() & 0o777,
            0o644
        );
    }

    #[test]
    fn png_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        let px: Vec<u8> = (0..2 * 3 * 4).map(|i| (i * 10) as u8).collect();
        save_png_rgba8(&p, 2, 3, &px).unwrap();
        let img = image::open(&p).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (2, 3));
        assert_eq!(img.into_raw(), px);
    }
}
