//! What `lumitex info` reports about a light field file.

use std::fmt;
use std::path::Path;

use super::container::LfzFile;
use super::slab::{Counts, SlabGeometry};
use super::FileKind;
use crate::error::Result;

/// One slab's summary.
#[derive(Clone, Debug)]
pub struct SlabInfo {
    pub counts: Counts,
    pub geometry: SlabGeometry,
    pub codec: String,
    pub raw_bytes: u64,
    pub stored_bytes: u64,
}

/// A file's summary, with the result of checking every chunk's checksum.
#[derive(Clone, Debug)]
pub struct FileInfo {
    pub format: String,
    pub creator: String,
    pub metadata: Vec<(String, String)>,
    pub file_bytes: u64,
    pub slabs: Vec<SlabInfo>,
    /// Chunks whose checksums fail (empty: all good). `None`: the format has none.
    pub bad_chunks: Option<Vec<String>>,
}

/// Inspects an `.lfz` (header, then every chunk decoded one at a time and both its
/// checksums verified), a `.lif` or an image-grid folder (read in full).
pub fn file_info(path: &Path) -> Result<FileInfo> {
    if path.is_dir() {
        let lf = super::load(path)?;
        return Ok(summarise("image grid", lf, folder_bytes(path, 3), None));
    }
    let file_bytes = crate::input::regular_file(path)?.len();
    match FileKind::of(path)? {
        FileKind::Lfz => {
            let mut f = LfzFile::open(path)?;
            let bad = f.verify()?;
            let h = &f.header;
            Ok(FileInfo {
                format: format!("lfz {}.{}", h.version.0, h.version.1),
                creator: h.creator.clone(),
                metadata: h.metadata.clone(),
                file_bytes,
                slabs: h
                    .slabs
                    .iter()
                    .map(|s| SlabInfo {
                        counts: s.counts,
                        geometry: s.geometry,
                        codec: match &s.vq {
                            Some(v) => format!(
                                "{} ({} codewords of {}x{}x{}x{}, {:.1}:1 against RGBA8, PSNR {} at compression{})",
                                s.codec.name(),
                                v.codewords,
                                v.block[0],
                                v.block[1],
                                v.block[2],
                                v.block[3],
                                s.raw_bytes() as f64 / s.stored_bytes().max(1) as f64,
                                if v.psnr.is_finite() {
                                    format!("{:.2} dB", v.psnr)
                                } else {
                                    "inf (exact)".into()
                                },
                                mean_shift(&v.shifts, s.counts)
                            ),
                            None => s.codec.name().to_string(),
                        },
                        raw_bytes: s.raw_bytes(),
                        stored_bytes: s.stored_bytes(),
                    })
                    .collect(),
                bad_chunks: Some(bad),
            })
        }
        FileKind::Lif => {
            let (lf, codecs) = super::lif::load_lif_codecs(path)?;
            Ok(summarise(
                "lif (Stanford lightpack)",
                lf,
                file_bytes,
                Some(codecs),
            ))
        }
    }
}

/// Bytes of the regular files in `dir` and its sub-folders (down to `depth` levels): an
/// image grid's size on disk.
fn folder_bytes(dir: &Path, depth: u32) -> u64 {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    rd.flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_file() => e.metadata().map_or(0, |m| m.len()),
            Ok(t) if t.is_dir() && depth > 0 => folder_bytes(&e.path(), depth - 1),
            _ => 0,
        })
        .sum()
}

/// A field read in full: `codecs` names each slab's compression (else `none`); the bytes
/// on disk are shared out among the slabs evenly.
fn summarise(
    format: &str,
    lf: super::LightField,
    file_bytes: u64,
    codecs: Option<Vec<String>>,
) -> FileInfo {
    let n = lf.slabs.len().max(1) as u64;
    FileInfo {
        format: format.to_string(),
        creator: lf.meta("creator").unwrap_or("").to_string(),
        metadata: lf.metadata.clone(),
        file_bytes,
        slabs: lf
            .slabs
            .iter()
            .enumerate()
            .map(|(k, s)| SlabInfo {
                counts: s.counts(),
                geometry: s.geometry,
                codec: codecs
                    .as_ref()
                    .and_then(|c| c.get(k).cloned())
                    .unwrap_or_else(|| "none".into()),
                raw_bytes: s.bytes().len() as u64,
                stored_bytes: file_bytes / n,
            })
            .collect(),
        bad_chunks: None,
    }
}

impl fmt::Display for FileInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let raw: u64 = self.slabs.iter().map(|s| s.raw_bytes).sum();
        writeln!(f, "format:    {}", self.format)?;
        if !self.creator.is_empty() {
            writeln!(f, "creator:   {}", self.creator)?;
        }
        let light_of = |k: usize| {
            let key = format!("slab.{k}.light");
            self.metadata
                .iter()
                .find(|(m, _)| *m == key)
                .map(|(_, v)| v.as_str())
        };
        for (k, v) in &self.metadata {
            if k != "creator" && !(k.starts_with("slab.") && k.ends_with(".light")) {
                writeln!(f, "meta:      {k} = {v}")?;
            }
        }
        if let Some(r) = self
            .metadata
            .iter()
            .find(|(k, _)| k == crate::relight::META_KEY)
        {
            writeln!(
                f,
                "relight:   {} ({} key light directions in the tangent frame + ambient-only slab 0)",
                r.1,
                self.slabs.len().saturating_sub(1)
            )?;
        }
        writeln!(
            f,
            "bytes:     {raw} raw, {} on disk ({:.2}:1)",
            self.file_bytes,
            raw as f64 / self.file_bytes.max(1) as f64
        )?;
        writeln!(f, "slabs:     {}", self.slabs.len())?;
        for (k, s) in self.slabs.iter().enumerate() {
            let g = &s.geometry;
            let plane = |p: &super::Plane| {
                if p.kind == super::PlaneKind::Hemisphere {
                    format!(
                        "hemisphere of directions around {}, axes {} and {} (warps: an ST plane {} above, {}×{})",
                        p.origin.normalize(),
                        p.edge_a.normalize(),
                        p.edge_b.normalize(),
                        p.origin.length(),
                        p.edge_a.length(),
                        p.edge_b.length()
                    )
                } else if p.at_infinity() {
                    format!(
                        "at infinity, directions {} + a·{} + b·{}",
                        p.origin, p.edge_a, p.edge_b
                    )
                } else {
                    format!("{} + a·{} + b·{}", p.origin, p.edge_a, p.edge_b)
                }
            };
            writeln!(
                f,
                "  slab {k}: UxVxSxT {} ({} ST images of {}x{}), codec {}, {} raw, {} stored",
                s.counts,
                s.counts.st_len(),
                s.counts.nu,
                s.counts.nv,
                s.codec,
                s.raw_bytes,
                s.stored_bytes
            )?;
            if let Some(l) = light_of(k) {
                writeln!(f, "    light:       {l}")?;
            }
            writeln!(f, "    uv (focal):  {}", plane(&g.uv))?;
            writeln!(f, "    st (camera): {}", plane(&g.st))?;
        }
        match &self.bad_chunks {
            Some(b) if b.is_empty() => writeln!(
                f,
                "checksums: ok (every chunk read and decoded; stored and decoded CRC-32s match)"
            ),
            Some(b) => writeln!(f, "checksums: {} BAD chunk(s): {}", b.len(), b.join(", ")),
            None => writeln!(f, "checksums: none in this format (samples decoded fine)"),
        }
    }
}

/// Aligned VQ: ", cameras aligned by shifts of M samples on average" (a cyclic shift's
/// length the shorter way round); empty for plain VQ.
fn mean_shift(shifts: &[[u16; 2]], c: super::Counts) -> String {
    if shifts.is_empty() {
        return String::new();
    }
    let len = |d: u16, n: u32| f64::from(u32::from(d).min(n - u32::from(d)));
    let sum: f64 = shifts
        .iter()
        .map(|&[du, dv]| len(du, c.nu).hypot(len(dv, c.nv)))
        .sum();
    format!(
        ", cameras aligned by shifts of {:.1} samples on average",
        sum / shifts.len() as f64
    )
}
