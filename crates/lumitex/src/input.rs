//! Opening the files a user names: regular files only, and text files of a sane size.
//!
//! Every reader goes through these, so a folder, a FIFO (which would block forever), a
//! device or a symbolic-link loop given where a file belongs is refused with an error
//! naming the path, before anything is read.

use std::fs::{File, Metadata};
use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// The largest text input (scene, warp, sidecar, camera file) lumitex reads: 64 MiB.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

/// Checks that `path` is a regular file (following symbolic links) and returns its
/// metadata.
pub fn regular_file(path: &Path) -> Result<Metadata> {
    let m = std::fs::metadata(path).map_err(|e| Error::io(path, "reading", e))?;
    if m.is_dir() {
        return Err(Error::format(
            path,
            "file",
            "is a folder; a file is expected here",
        ));
    }
    if !m.is_file() {
        return Err(Error::format(
            path,
            "file",
            "is not a regular file (a FIFO, socket or device); lumitex reads regular files only",
        ));
    }
    Ok(m)
}

/// Opens a regular file for reading; returns it with its length.
pub fn open(path: &Path) -> Result<(File, u64)> {
    let m = regular_file(path)?;
    let f = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    Ok((f, m.len()))
}

/// Reads a whole binary file, refusing one longer than `limit` bytes (`field` names the
/// limit in the error).
pub fn read(path: &Path, field: &str, limit: u64) -> Result<Vec<u8>> {
    let (f, len) = open(path)?;
    if len > limit {
        return Err(Error::limit(path, field, len.into(), limit.into()));
    }
    let mut buf = Vec::with_capacity(len as usize);
    // `take` bounds the read even if the file grows while being read.
    f.take(limit + 1)
        .read_to_end(&mut buf)
        .map_err(|e| Error::io(path, "reading", e))?;
    if buf.len() as u64 > limit {
        return Err(Error::limit(path, field, buf.len() as u128, limit.into()));
    }
    Ok(buf)
}

/// Reads a UTF-8 text file of at most [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = read(path, "file size", MAX_TEXT_BYTES)?;
    String::from_utf8(bytes).map_err(|e| {
        Error::format(
            path,
            "text",
            format!(
                "is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}
