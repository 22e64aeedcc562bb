//! The light field: slabs, reconstruction, new views and storage (thesis 2.2.1).

pub mod align;
pub mod container;
pub mod grid;
pub mod info;
pub mod lif;
pub mod pyramid;
pub mod sample;
pub mod slab;
pub mod view;
pub mod vq;

use std::path::Path;

use crate::error::{Error, Result};
pub use container::{load_lfz, save_lfz, Codec, LfzFile, WriteOptions};
pub use lif::{load_lif, save_lif};
pub use sample::Filter;
pub use slab::{sample_position, Counts, LightField, Plane, PlaneKind, Ray, Slab, SlabGeometry};
pub use view::{render_view, Camera, Viewer};

/// The storage formats, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    Lfz,
    Lif,
}

impl FileKind {
    /// `.lfz` or `.lif` by extension (case-insensitive).
    pub fn of(path: &Path) -> Result<FileKind> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
        {
            Some(e) if e == "lfz" => Ok(FileKind::Lfz),
            Some(e) if e == "lif" => Ok(FileKind::Lif),
            _ => Err(Error::format(
                path,
                "extension",
                "expected a .lfz or .lif file",
            )),
        }
    }
}

/// Loads a light field from `.lfz`, `.lif` or (for a folder) an image grid.
pub fn load(path: &Path) -> Result<LightField> {
    if path.is_dir() {
        return grid::import_grid(path, None, Default::default());
    }
    match FileKind::of(path)? {
        FileKind::Lfz => load_lfz(path),
        FileKind::Lif => load_lif(path),
    }
}

/// Saves a light field as `.lfz` (zstd) or `.lif` (uncompressed) by extension.
pub fn save(path: &Path, field: &LightField) -> Result<()> {
    match FileKind::of(path)? {
        FileKind::Lfz => save_lfz(path, field, &WriteOptions::default()),
        FileKind::Lif => save_lif(path, field),
    }
}
