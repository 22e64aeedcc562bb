//! Typed errors of the library.
//!
//! Every error that comes from user input names *where* (the file, or `<memory>`),
//! *what* (the field of the format or the parameter) and, where one applies, the limit
//! that was broken. The CLI maps [`Error::is_input`] errors to exit status 2.

use std::path::{Path, PathBuf};

/// Result alias of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, with enough context for a user to fix it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed at the operating-system level.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A file is malformed: truncated, corrupt, lying or of an unknown version.
    #[error("{}: {field}: {message}", file.display())]
    Format {
        file: PathBuf,
        field: String,
        message: String,
    },
    /// A size or count in a file or a request exceeds what lumitex accepts.
    #[error("{}: {field}: {value} exceeds the limit of {limit}", file.display())]
    Limit {
        file: PathBuf,
        field: String,
        value: u128,
        limit: u128,
    },
    /// A parameter (flag, API argument) is out of range or not a number.
    #[error("{field}: {message}")]
    Param { field: String, message: String },
}

impl Error {
    /// Whether the error is the user's input (bad file, bad parameter) rather than the
    /// machine failing (an I/O error while writing, say).
    pub fn is_input(&self) -> bool {
        match self {
            Error::Io { source, .. } => matches!(
                source.kind(),
                std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::InvalidData
                    | std::io::ErrorKind::UnexpectedEof
            ),
            _ => true,
        }
    }

    pub(crate) fn io(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    }

    pub(crate) fn format(
        file: &Path,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Format {
            file: file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    pub(crate) fn limit(file: &Path, field: impl Into<String>, value: u128, limit: u128) -> Self {
        Error::Limit {
            file: file.to_path_buf(),
            field: field.into(),
            value,
            limit,
        }
    }

    pub(crate) fn param(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Param {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Limits on what a reader will allocate, checked before allocating.
///
/// A file may claim any dimensions; a reader multiplies them with overflow checks and
/// compares the product with these limits, so that a lying header gives an error, not an
/// out-of-memory abort.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Largest sample payload of one slab, in bytes (RGBA8, decoded).
    pub max_slab_bytes: u64,
    /// Largest sample count along any one of u, v, s, t.
    pub max_axis: u32,
    /// Most slabs in one light field.
    pub max_slabs: u32,
}

impl Default for Limits {
    /// 8 GiB per slab (the thesis's "minimum" 256×256×32×32 slab is 256 MiB at RGBA8;
    /// its "good" one, 256×256×128×128, would be 4 GiB), 65 536 samples per axis, 64 slabs.
    /// `LUMITEX_MAX_SLAB_BYTES` overrides the byte limit.
    fn default() -> Self {
        let max_slab_bytes = std::env::var("LUMITEX_MAX_SLAB_BYTES")
            .ok()
            .and_then(|v| v.trim().parse::<u64>().ok())
            .unwrap_or(8 << 30);
        Limits {
            max_slab_bytes,
            max_axis: 65_536,
            max_slabs: 64,
        }
    }
}

impl Limits {
    /// Checks sample counts against the limits; returns the decoded RGBA8 byte size.
    pub fn check_counts(&self, file: &Path, field: &str, counts: [u64; 4]) -> Result<usize> {
        for (name, &n) in ["nu", "nv", "ns", "nt"].iter().zip(counts.iter()) {
            if n == 0 {
                return Err(Error::format(
                    file,
                    format!("{field}.{name}"),
                    "sample count is 0 (must be at least 1)",
                ));
            }
            if n > self.max_axis as u64 {
                return Err(Error::limit(
                    file,
                    format!("{field}.{name}"),
                    n as u128,
                    self.max_axis as u128,
                ));
            }
        }
        let bytes = counts.iter().fold(4u128, |acc, &n| acc * n as u128);
        if bytes > self.max_slab_bytes as u128 || bytes > usize::MAX as u128 {
            return Err(Error::limit(
                file,
                format!("{field} samples (bytes, nu*nv*ns*nt*4)"),
                bytes,
                self.max_slab_bytes.min(usize::MAX as u64) as u128,
            ));
        }
        Ok(bytes as usize)
    }
}
