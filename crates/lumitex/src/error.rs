//! Typed errors of the library.
//!
//! Every error that comes from user input names *where* (the file, or the flag or
//! parameter when no file is involved),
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
    /// A size or count in a file or a request exceeds what lumitex accepts; `hint` says
    /// how to raise the limit where one can be raised (empty, or starting with "; ").
    #[error("{}: {field}: {value} exceeds the limit of {limit}{hint}", file.display())]
    Limit {
        file: PathBuf,
        field: String,
        value: u128,
        limit: u128,
        hint: String,
    },
    /// A parameter (flag, API argument) is out of range or not a number.
    #[error("{field}: {message}")]
    Param { field: String, message: String },
}

impl Error {
    /// Whether the error is the user's input (a bad file, flag or parameter: exit status
    /// 2) rather than a failure to produce the output (writing, creating a folder,
    /// renaming into place: exit status 1). I/O errors are classified by what failed —
    /// reading an input or writing an output — not by the operating system's error kind.
    pub fn is_input(&self) -> bool {
        match self {
            Error::Io { action, .. } => ["reading", "opening", "listing", "seeking"]
                .iter()
                .any(|p| action.starts_with(p)),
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
            hint: String::new(),
        }
    }

    /// A broken limit the user can raise: `how` says how (an environment variable, a flag).
    pub(crate) fn limit_hint(
        file: &Path,
        field: impl Into<String>,
        value: u128,
        limit: u128,
        how: impl std::fmt::Display,
    ) -> Self {
        Error::Limit {
            file: file.to_path_buf(),
            field: field.into(),
            value,
            limit,
            hint: format!("; {how}"),
        }
    }

    /// Re-states an error about a value that came from no file (an API argument, a
    /// flag) as a parameter error under `field`, so that no user ever reads a made-up
    /// path such as `<memory>`. Errors about real files, and I/O errors, are unchanged.
    pub(crate) fn into_param(self, field: &str) -> Self {
        match self {
            Error::Format {
                field: f, message, ..
            } => Error::param(format!("{field}.{f}"), message),
            Error::Limit {
                field: f,
                value,
                limit,
                hint,
                ..
            } => Error::param(
                field,
                format!("{f}: {value} exceeds the limit of {limit}{hint}"),
            ),
            e => e,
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
    /// The memory budget of one light field once loaded, in bytes: every slab's RGBA8
    /// samples plus the 16-bit linear copies renderers keep — see [`Limits::field_cost`].
    pub max_field_bytes: u64,
    /// Largest sample count along any one of u, v, s, t.
    pub max_axis: u32,
    /// Most slabs in one light field.
    pub max_slabs: u32,
    /// Largest ratio of decoded to stored bytes accepted from a compressed file whose
    /// samples exceed [`RATIO_FLOOR_BYTES`] (fur compresses about 1.5:1; only a
    /// decompression bomb or an empty field reaches 1000:1).
    pub max_ratio: u64,
}

/// Fields smaller than this (64 MiB decoded) are never refused for their compression
/// ratio: a nearly empty small field may legitimately compress a thousandfold.
pub const RATIO_FLOOR_BYTES: u64 = 64 << 20;

/// The environment variable that sets [`Limits::max_field_bytes`] (bytes, or with a
/// suffix K, M, G, T: powers of 1024).
pub const ENV_MAX_FIELD_BYTES: &str = "LUMITEX_MAX_FIELD_BYTES";
/// The environment variable that sets [`Limits::max_ratio`].
pub const ENV_MAX_RATIO: &str = "LUMITEX_MAX_RATIO";

/// Parses a byte size: digits with an optional K, M, G or T suffix (powers of 1024, an
/// optional trailing "iB" or "B").
pub fn parse_bytes(text: &str) -> Option<u64> {
    let t = text.trim();
    let t = t
        .strip_suffix("iB")
        .or_else(|| t.strip_suffix('B'))
        .unwrap_or(t);
    let (digits, shift) = match t.chars().last()?.to_ascii_uppercase() {
        'K' => (&t[..t.len() - 1], 10),
        'M' => (&t[..t.len() - 1], 20),
        'G' => (&t[..t.len() - 1], 30),
        'T' => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    digits
        .trim()
        .parse::<u64>()
        .ok()?
        .checked_mul(1u64 << shift)
}

/// Half the machine's physical memory (Linux `/proc/meminfo`), or 8 GiB where that
/// cannot be read.
fn default_field_budget() -> u64 {
    static BUDGET: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *BUDGET.get_or_init(machine_budget)
}

fn machine_budget() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            let line = m.lines().find(|l| l.starts_with("MemTotal:"))?;
            let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kib * 1024 / 2)
        })
        .unwrap_or(8 << 30)
}

impl Default for Limits {
    /// The budget of one field is half the machine's memory (`LUMITEX_MAX_FIELD_BYTES`
    /// overrides it; `LUMITEX_MAX_SLAB_BYTES` is its older name), 65 536 samples per axis,
    /// 64 slabs, a compression ratio of at most 1000:1 (`LUMITEX_MAX_RATIO`). Values of
    /// these variables that do not parse are refused by [`Limits::from_env`].
    fn default() -> Self {
        Self::from_env().unwrap_or(Limits {
            max_field_bytes: default_field_budget(),
            max_axis: 65_536,
            max_slabs: 64,
            max_ratio: 1000,
        })
    }
}

impl Limits {
    /// The limits with the environment's overrides; an override that does not parse is an
    /// error naming the variable (the CLI checks this once at start-up).
    pub fn from_env() -> Result<Limits> {
        let var = |name: &str| std::env::var(name).ok().filter(|v| !v.trim().is_empty());
        let bad = |name: &str, v: &str| {
            Error::param(
                name,
                format!("{v:?} is not a size (bytes, or a number with K, M, G or T)"),
            )
        };
        let mut max_field_bytes = default_field_budget();
        for name in ["LUMITEX_MAX_SLAB_BYTES", ENV_MAX_FIELD_BYTES] {
            if let Some(v) = var(name) {
                max_field_bytes = parse_bytes(&v).ok_or_else(|| bad(name, &v))?;
            }
        }
        let max_ratio = match var(ENV_MAX_RATIO) {
            Some(v) => v
                .trim()
                .parse::<u64>()
                .ok()
                .filter(|&r| r >= 1)
                .ok_or_else(|| Error::param(ENV_MAX_RATIO, format!("{v:?} is not a ratio ≥ 1")))?,
            None => 1000,
        };
        Ok(Limits {
            max_field_bytes,
            max_axis: 65_536,
            max_slabs: 64,
            max_ratio,
        })
    }

    /// Memory a loaded field of these slab sizes (decoded RGBA8 bytes each) may take: the
    /// samples, plus the 16-bit linear copy (2× the samples) a viewer builds of every slab
    /// within [`crate::lightfield::slab::linear_cache_limit`] ([`crate::lightfield::Slab::prepare`]).
    pub fn field_cost(slab_bytes: &[u128]) -> u128 {
        let cache = u128::from(crate::lightfield::slab::linear_cache_limit());
        slab_bytes
            .iter()
            .map(|&b| if b <= cache { 3 * b } else { b })
            .sum()
    }

    /// Checks a whole field's memory ([`Limits::field_cost`]) against the budget.
    pub fn check_field(&self, file: &Path, slab_bytes: &[u128]) -> Result<()> {
        let cost = Self::field_cost(slab_bytes);
        if cost > u128::from(self.max_field_bytes) {
            return Err(Error::limit_hint(
                file,
                format!(
                    "memory (bytes: {} slab(s) of RGBA8 samples and their 16-bit linear copies)",
                    slab_bytes.len()
                ),
                cost,
                self.max_field_bytes.into(),
                format!(
                    "the budget is half this machine's memory; raise it with {ENV_MAX_FIELD_BYTES}=SIZE (e.g. 16G)"
                ),
            ));
        }
        Ok(())
    }

    /// Refuses a compressed file that inflates more than [`Limits::max_ratio`] times (for
    /// fields above [`RATIO_FLOOR_BYTES`]).
    pub fn check_ratio(&self, file: &Path, raw: u128, stored: u128) -> Result<()> {
        if raw > u128::from(RATIO_FLOOR_BYTES)
            && raw > stored.max(1).saturating_mul(u128::from(self.max_ratio))
        {
            return Err(Error::limit_hint(
                file,
                format!("compression ratio (decoded {raw} bytes from {stored} stored)"),
                raw / stored.max(1),
                self.max_ratio.into(),
                format!(
                    "no real light field compresses this much; if this one does, set {ENV_MAX_RATIO}=N"
                ),
            ));
        }
        Ok(())
    }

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
        let limit = self.max_field_bytes.min(usize::MAX as u64) as u128;
        if bytes > limit {
            return Err(Error::limit_hint(
                file,
                format!("{field} samples (bytes, nu*nv*ns*nt*4)"),
                bytes,
                limit,
                format!(
                    "the budget of one field is half this machine's memory; raise it with {ENV_MAX_FIELD_BYTES}=SIZE (e.g. 16G)"
                ),
            ));
        }
        Ok(bytes as usize)
    }
}
