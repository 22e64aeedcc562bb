//! Writing files atomically: every output goes to a temporary file in the destination's
//! folder and is renamed over the final name only once complete, so an interrupted
//! render never leaves a half-written file under the final name.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::frame::Frame;

/// Writes `path` through `write`, atomically (temp file + rename).
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".lumitex-").suffix(".part");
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

/// Writes RGBA8 pixels as a PNG, atomically.
pub fn save_png_rgba8(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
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

/// Writes an animated GIF of RGBA8 frames (all `width`×`height`), atomically.
pub fn save_gif(path: &Path, width: u32, height: u32, frames: &[Vec<u8>], fps: f32) -> Result<()> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let delay = image::Delay::from_numer_denom_ms((1000.0 / fps.max(0.01)).round() as u32, 1);
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 10);
        enc.set_repeat(Repeat::Infinite)
            .map_err(|e| Error::param("gif", e.to_string()))?;
        for f in frames {
            let img = image::RgbaImage::from_raw(width, height, f.clone())
                .ok_or_else(|| Error::param("gif", "frame size mismatch"))?;
            enc.encode_frame(image::Frame::from_parts(img, 0, 0, delay))
                .map_err(|e| Error::param("gif", e.to_string()))?;
        }
    }
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// Writes an animated PNG (APNG) of RGBA8 frames, atomically.
pub fn save_apng(path: &Path, width: u32, height: u32, frames: &[Vec<u8>], fps: f32) -> Result<()> {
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
