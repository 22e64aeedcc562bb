//! `.lfz`, lumitex's light field container: versioned, checksummed, chunked, with zstd
//! per chunk, so a reader can seek to one ST camera image without inflating the rest.
//!
//! Layout (all integers little-endian; full reference in `docs/lfz-format.md`):
//! ```text
//! 0   magic       8 bytes  89 'L' 'F' 'Z' 0D 0A 1A 0A
//! 8   version     u16 major (1), u16 minor (1: adds the hemisphere plane kind)
//! 12  header_len  u32
//! 16  header      header_len bytes (below)
//! ..  header_crc  u32 CRC-32 of the header bytes
//! ..  chunks      at the absolute offsets the header lists
//! header: str creator; u32 n_meta, n_meta × (str key, str value); u32 n_slabs;
//!   per slab: plane uv, plane st (9 × f32 origin/edge_a/edge_b, u8 kind: 0 finite,
//!   1 at infinity, 2 hemisphere),
//!   u32 nu nv ns nt, u8 sample_format (1 = RGBA8 sRGB straight alpha), u8 codec
//!   (0 raw, 1 zstd, 2 vq, 3 avq), bytes codec_params (u32 len + data; empty but for vq
//!   and avq), u32 n_chunks (= ns·nt, chunk k = ST image k in [t][s] order; vq, avq: one
//!   per block of ST cameras),
//!   n_chunks × (u64 offset, u64 stored_len, u32 crc32 of stored bytes, u32 crc32 of raw)
//! vq codec_params: u8 block u v s t, u32 codewords, f32 psnr, bytes codebook (zstd of
//!   codewords × block samples × RGBA8); vq chunk k (ST block (k mod bs, k div bs)): zstd
//!   of its u16 block indices, [bv][bu].
//! avq (aligned VQ) codec_params: vq's, then u32 n_shifts (= ns·nt) and n_shifts × (u16 du,
//!   u16 dv), camera k's UV shift in [t][s] order; chunks as vq's.
//! str = u32 byte length + UTF-8.
//! ```

use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use glam::Vec3;
use rayon::prelude::*;

use super::slab::{Counts, LightField, Plane, PlaneKind, Slab, SlabGeometry};
use crate::error::{Error, Limits, Result};
use crate::output::write_atomic;

/// File signature.
pub const MAGIC: [u8; 8] = [0x89, b'L', b'F', b'Z', 0x0D, 0x0A, 0x1A, 0x0A];
/// Major version this build writes and reads.
pub const VERSION_MAJOR: u16 = 1;
/// Minor version this build writes (readers accept any minor of their major).
pub const VERSION_MINOR: u16 = 1;
/// Minor version of files holding a VQ slab (codec 2): older readers of major 1 refuse
/// the codec by its id.
pub const VERSION_MINOR_VQ: u16 = 2;
/// Minor version of files holding an aligned VQ slab (codec 3).
pub const VERSION_MINOR_AVQ: u16 = 3;
/// Largest header accepted.
pub const MAX_HEADER_LEN: u32 = 64 << 20;

/// Sample format id: RGBA8, sRGB colour, straight alpha.
pub const FORMAT_RGBA8: u8 = 1;

/// How a slab's chunks are coded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Codec {
    /// Chunks are the raw RGBA8 bytes.
    Raw = 0,
    /// Chunks are zstd frames of the raw bytes.
    Zstd = 1,
    /// Vector-quantised ([`super::vq`]): a codebook in the slab's parameters, chunks of
    /// zstd-compressed block indices. Lossy; read without inflating.
    Vq = 2,
    /// Aligned VQ ([`super::align`]): VQ's parameters plus each camera's UV shift, chunks
    /// as VQ's.
    Avq = 3,
}

impl Codec {
    fn from_id(id: u8, file: &Path, field: &str) -> Result<Codec> {
        match id {
            0 => Ok(Codec::Raw),
            1 => Ok(Codec::Zstd),
            2 => Ok(Codec::Vq),
            3 => Ok(Codec::Avq),
            _ => Err(Error::format(
                file,
                field,
                format!(
                    "codec id {id} is not supported by this lumitex (known: 0 raw, 1 zstd, 2 vq, 3 avq); \
                     the file may come from a newer version"
                ),
            )),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Codec::Raw => "raw",
            Codec::Zstd => "zstd",
            Codec::Vq => "vq",
            Codec::Avq => "avq",
        }
    }
    /// Whether the codec is vector quantisation (plain or aligned).
    pub fn is_vq(self) -> bool {
        matches!(self, Codec::Vq | Codec::Avq)
    }
}

/// Options for writing.
#[derive(Clone, Debug)]
pub struct WriteOptions {
    /// How plain slabs are stored (raw or zstd); vector-quantised slabs
    /// ([`Slab::vq`]) are always written as VQ.
    pub codec: Codec,
    /// zstd level (1..=22); 3 is zstd's default.
    pub level: i32,
    pub creator: String,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            codec: Codec::Zstd,
            level: 3,
            creator: format!("lumitex {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

/// Where one chunk (one ST image) lies in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChunkEntry {
    pub offset: u64,
    pub stored_len: u64,
    pub crc_stored: u32,
    pub crc_raw: u32,
}

/// A slab's header entry.
#[derive(Clone, Debug, PartialEq)]
pub struct SlabHeader {
    pub geometry: SlabGeometry,
    pub counts: Counts,
    pub codec: Codec,
    pub chunks: Vec<ChunkEntry>,
    /// A VQ slab's parameters and codebook.
    pub vq: Option<VqHeader>,
}

/// The codec parameters of a VQ slab.
#[derive(Clone, Debug, PartialEq)]
pub struct VqHeader {
    pub block: [u32; 4],
    pub codewords: u32,
    /// PSNR (dB) recorded when the slab was compressed.
    pub psnr: f32,
    pub codebook: Vec<[u8; 4]>,
    /// Bytes the codebook takes in the header.
    pub codebook_stored: u64,
    /// Aligned VQ: each camera's UV shift (`[t][s]`); empty for plain VQ.
    pub shifts: Vec<[u16; 2]>,
}

impl VqHeader {
    /// Blocks per axis of a slab of `c`.
    fn blocks(&self, c: Counts) -> [u32; 4] {
        super::vq::blocks(c, self.block)
    }
}

impl SlabHeader {
    /// Bytes stored on disk for this slab (a VQ slab's codebook included).
    pub fn stored_bytes(&self) -> u64 {
        self.chunks.iter().map(|c| c.stored_len).sum::<u64>()
            + self.vq.as_ref().map_or(0, |v| v.codebook_stored)
    }
    /// Bytes one chunk decodes to: an ST image, or a VQ slab's indices of one block of
    /// ST cameras.
    fn chunk_raw_len(&self) -> usize {
        match &self.vq {
            Some(v) => {
                let b = v.blocks(self.counts);
                b[0] as usize * b[1] as usize * 2
            }
            None => self.counts.uv_len() * 4,
        }
    }
    /// Bytes the slab takes in memory once loaded: the samples, or a VQ slab's indices
    /// and codebook.
    fn resident_bytes(&self) -> u64 {
        match &self.vq {
            Some(v) => {
                self.chunks.len() as u64 * self.chunk_raw_len() as u64 + v.codebook.len() as u64 * 4
            }
            None => self.raw_bytes(),
        }
    }
    /// Decoded bytes of this slab.
    pub fn raw_bytes(&self) -> u64 {
        self.counts.len() as u64 * 4
    }
}

/// The parsed header of an `.lfz` file.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub version: (u16, u16),
    pub creator: String,
    pub metadata: Vec<(String, String)>,
    pub slabs: Vec<SlabHeader>,
}

/// A bounds-checked little-endian reader whose errors name the file and the field.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    file: &'a Path,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8]> {
        if self.data.len() - self.pos < n {
            return Err(Error::format(
                self.file,
                field,
                format!(
                    "truncated: needs {n} bytes at header offset {}, {} left",
                    self.pos,
                    self.data.len() - self.pos
                ),
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u8(&mut self, field: &str) -> Result<u8> {
        Ok(self.take(1, field)?[0])
    }
    fn u16(&mut self, field: &str) -> Result<u16> {
        let b = self.take(2, field)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, field: &str) -> Result<u32> {
        let b = self.take(4, field)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, field: &str) -> Result<u64> {
        let b = self.take(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn f32(&mut self, field: &str) -> Result<f32> {
        Ok(f32::from_bits(self.u32(field)?))
    }
    fn bytes(&mut self, field: &str) -> Result<&'a [u8]> {
        let n = self.u32(&format!("{field} length"))? as usize;
        self.take(n, field)
    }
    fn str(&mut self, field: &str) -> Result<String> {
        let b = self.bytes(field)?;
        String::from_utf8(b.to_vec())
            .map_err(|_| Error::format(self.file, field, "is not valid UTF-8"))
    }
    fn vec3(&mut self, field: &str) -> Result<Vec3> {
        Ok(Vec3::new(
            self.f32(field)?,
            self.f32(field)?,
            self.f32(field)?,
        ))
    }
    fn plane(&mut self, field: &str) -> Result<Plane> {
        let origin = self.vec3(&format!("{field}.origin"))?;
        let edge_a = self.vec3(&format!("{field}.edge_a"))?;
        let edge_b = self.vec3(&format!("{field}.edge_b"))?;
        let code = self.u8(&format!("{field}.kind"))?;
        let kind = PlaneKind::from_code(code).ok_or_else(|| {
            Error::format(
                self.file,
                format!("{field}.kind"),
                format!("{code} is not 0 (finite), 1 (at infinity) or 2 (hemisphere)"),
            )
        })?;
        let p = Plane {
            origin,
            edge_a,
            edge_b,
            kind,
        };
        p.validate(self.file, field)?;
        Ok(p)
    }
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}
fn put_str(out: &mut Vec<u8>, s: &[u8]) {
    put_u32(out, s.len() as u32);
    out.extend_from_slice(s);
}
fn put_plane(out: &mut Vec<u8>, p: &Plane) {
    for v in [p.origin, p.edge_a, p.edge_b] {
        for c in v.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    out.push(p.kind.code());
}

/// Parses the fixed prefix and the header from the start of a file.
fn parse_header(
    file: &Path,
    data: &[u8],
    file_len: u64,
    limits: &Limits,
) -> Result<(Header, usize)> {
    if data.len() < 16 {
        return Err(Error::format(
            file,
            "magic",
            format!("file is {} bytes, too short for an .lfz header", data.len()),
        ));
    }
    if data[..8] != MAGIC {
        return Err(Error::format(
            file,
            "magic",
            "not an .lfz file (bad signature)",
        ));
    }
    let major = u16::from_le_bytes([data[8], data[9]]);
    let minor = u16::from_le_bytes([data[10], data[11]]);
    if major != VERSION_MAJOR {
        return Err(Error::format(
            file,
            "version",
            format!(
                "version {major}.{minor} is not supported (this lumitex reads {VERSION_MAJOR}.x)"
            ),
        ));
    }
    let header_len = u32::from_le_bytes([data[12], data[13], data[14], data[15]]);
    if header_len > MAX_HEADER_LEN {
        return Err(Error::limit(
            file,
            "header_len",
            header_len as u128,
            MAX_HEADER_LEN as u128,
        ));
    }
    let end = 16 + header_len as usize + 4;
    if data.len() < end {
        return Err(Error::format(
            file,
            "header",
            format!(
                "truncated: header needs {end} bytes, file has {}",
                data.len()
            ),
        ));
    }
    let hbytes = &data[16..16 + header_len as usize];
    let crc_bytes = &data[16 + header_len as usize..end];
    let crc = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    if crc32fast::hash(hbytes) != crc {
        return Err(Error::format(
            file,
            "header_crc",
            "header checksum mismatch: the file is corrupt",
        ));
    }
    let mut c = Cursor {
        data: hbytes,
        pos: 0,
        file,
    };
    let creator = c.str("creator")?;
    let n_meta = c.u32("n_meta")?;
    let mut metadata = Vec::new();
    for i in 0..n_meta {
        let k = c.str(&format!("metadata[{i}].key"))?;
        let v = c.str(&format!("metadata[{i}].value"))?;
        metadata.push((k, v));
    }
    let n_slabs = c.u32("n_slabs")?;
    if n_slabs > limits.max_slabs {
        return Err(Error::limit(
            file,
            "n_slabs",
            n_slabs as u128,
            limits.max_slabs as u128,
        ));
    }
    let mut slabs = Vec::new();
    for k in 0..n_slabs {
        let f = |name: &str| format!("slab[{k}].{name}");
        let uv = c.plane(&f("uv"))?;
        let st = c.plane(&f("st"))?;
        SlabGeometry { uv, st }.validate(file, &format!("slab[{k}]"))?;
        let counts = Counts::new(
            c.u32(&f("nu"))?,
            c.u32(&f("nv"))?,
            c.u32(&f("ns"))?,
            c.u32(&f("nt"))?,
        );
        limits.check_counts(
            file,
            &format!("slab[{k}]"),
            counts.as_array().map(u64::from),
        )?;
        let fmt = c.u8(&f("sample_format"))?;
        if fmt != FORMAT_RGBA8 {
            return Err(Error::format(
                file,
                f("sample_format"),
                format!("sample format {fmt} is not supported (known: 1 RGBA8)"),
            ));
        }
        let codec = Codec::from_id(c.u8(&f("codec"))?, file, &f("codec"))?;
        let params = c.bytes(&f("codec_params"))?;
        let vq = if codec.is_vq() {
            Some(parse_vq_params(
                file,
                &f("codec_params"),
                params,
                counts,
                codec == Codec::Avq,
            )?)
        } else {
            None
        };
        if !codec.is_vq() && !params.is_empty() {
            return Err(Error::format(
                file,
                f("codec_params"),
                format!(
                    "{} bytes of parameters for codec {} which takes none",
                    params.len(),
                    codec.name()
                ),
            ));
        }
        let n_chunks = c.u32(&f("n_chunks"))?;
        let want = match &vq {
            Some(v) => {
                let b = v.blocks(counts);
                b[2] as usize * b[3] as usize
            }
            None => counts.st_len(),
        };
        if n_chunks as usize != want {
            return Err(Error::format(
                file,
                f("n_chunks"),
                match &vq {
                    Some(_) => format!("{n_chunks} chunks, but the ST blocks are {want}"),
                    None => format!("{n_chunks} chunks, but ns·nt = {want}"),
                },
            ));
        }
        let raw_len = counts.uv_len() as u64 * 4;
        let mut chunks = Vec::with_capacity(n_chunks as usize);
        for i in 0..n_chunks {
            let cf = |name: &str| format!("slab[{k}].chunk[{i}].{name}");
            let e = ChunkEntry {
                offset: c.u64(&cf("offset"))?,
                stored_len: c.u64(&cf("stored_len"))?,
                crc_stored: c.u32(&cf("crc_stored"))?,
                crc_raw: c.u32(&cf("crc_raw"))?,
            };
            let end = e.offset.checked_add(e.stored_len);
            if e.offset < 16 || end.is_none_or(|x| x > file_len) {
                return Err(Error::format(
                    file,
                    cf("offset"),
                    format!(
                        "chunk at {}+{} lies outside the file ({} bytes)",
                        e.offset, e.stored_len, file_len
                    ),
                ));
            }
            if codec == Codec::Raw && e.stored_len != raw_len {
                return Err(Error::format(
                    file,
                    cf("stored_len"),
                    format!(
                        "{} bytes, a raw ST image of {}x{} is {raw_len}",
                        e.stored_len, counts.nu, counts.nv
                    ),
                ));
            }
            chunks.push(e);
        }
        slabs.push(SlabHeader {
            geometry: SlabGeometry { uv, st },
            counts,
            codec,
            chunks,
            vq,
        });
    }
    if c.pos != hbytes.len() {
        return Err(Error::format(
            file,
            "header",
            format!(
                "{} unexpected bytes after the last slab",
                hbytes.len() - c.pos
            ),
        ));
    }
    // Memory and inflation are what loading costs: a VQ slab stays compressed.
    let raw: Vec<u128> = slabs
        .iter()
        .map(|s| u128::from(s.resident_bytes()))
        .collect();
    limits.check_field(file, &raw)?;
    check_chunk_layout(file, &slabs, end as u64)?;
    let stored: u128 = slabs.iter().map(|s| u128::from(s.stored_bytes())).sum();
    limits.check_ratio(file, raw.iter().sum(), stored)?;
    Ok((
        Header {
            version: (major, minor),
            creator,
            metadata,
            slabs,
        },
        end,
    ))
}

/// A VQ slab's codec parameters: block size, codeword count, recorded PSNR and the
/// codebook (zstd), and `aligned`, the cameras' shifts; each checked against the slab
/// (`field` names them in errors).
fn parse_vq_params(
    file: &Path,
    field: &str,
    params: &[u8],
    counts: Counts,
    aligned: bool,
) -> Result<VqHeader> {
    let mut c = Cursor {
        data: params,
        pos: 0,
        file,
    };
    let block = [0, 1, 2, 3]
        .map(|_| c.u8(&format!("{field}.block")).map(u32::from))
        .into_iter()
        .collect::<Result<Vec<u32>>>()?;
    let block = [block[0], block[1], block[2], block[3]];
    let vq_params = super::vq::VqParams {
        block,
        ..Default::default()
    };
    if let Err(Error::Param { message, .. }) = vq_params.check() {
        return Err(Error::format(file, format!("{field}.block"), message));
    }
    let codewords = c.u32(&format!("{field}.codewords"))?;
    if !(1..=super::vq::MAX_CODEBOOK).contains(&codewords) {
        return Err(Error::format(
            file,
            format!("{field}.codewords"),
            format!(
                "{codewords} codewords: must be 1..={}",
                super::vq::MAX_CODEBOOK
            ),
        ));
    }
    let psnr = c.f32(&format!("{field}.psnr"))?;
    let stored = c.bytes(&format!("{field}.codebook"))?;
    let shifts = match aligned {
        true => parse_shifts(&mut c, &format!("{field}.shifts"), counts)?,
        false => Vec::new(),
    };
    if c.pos != params.len() {
        return Err(Error::format(
            file,
            field.to_string(),
            format!(
                "{} unexpected bytes after the {}",
                params.len() - c.pos,
                if aligned { "shifts" } else { "codebook" }
            ),
        ));
    }
    let dim = block.iter().product::<u32>() as usize;
    let want = codewords as usize * dim * 4;
    let raw = zstd::bulk::decompress(stored, want)
        .map_err(|e| Error::format(file, format!("{field}.codebook"), format!("zstd: {e}")))?;
    if raw.len() != want {
        return Err(Error::format(
            file,
            format!("{field}.codebook"),
            format!(
                "inflates to {} bytes, {codewords} codewords of {dim} samples need {want}",
                raw.len()
            ),
        ));
    }
    if counts.len() as u64 >= u32::MAX as u64 {
        return Err(Error::format(
            file,
            field.to_string(),
            format!("{counts}: a VQ slab holds fewer than 2^32 samples"),
        ));
    }
    Ok(VqHeader {
        block,
        codewords,
        psnr,
        codebook: raw
            .chunks_exact(4)
            .map(|p| [p[0], p[1], p[2], p[3]])
            .collect(),
        codebook_stored: stored.len() as u64,
        shifts,
    })
}

/// An aligned VQ slab's camera shifts: one per camera, each inside the UV image, sides
/// within [`super::align::MAX_ALIGNED_SIDE`].
fn parse_shifts(c: &mut Cursor, field: &str, counts: Counts) -> Result<Vec<[u16; 2]>> {
    let max = super::align::MAX_ALIGNED_SIDE;
    if counts.nu > max || counts.nv > max {
        return Err(Error::format(
            c.file,
            field,
            format!("{counts}: aligned VQ shifts UV images of at most {max}x{max} samples"),
        ));
    }
    let n = c.u32(&format!("{field}.len"))?;
    if n as usize != counts.st_len() {
        return Err(Error::format(
            c.file,
            format!("{field}.len"),
            format!(
                "{n} shifts, the slab has {} cameras ({}x{})",
                counts.st_len(),
                counts.ns,
                counts.nt
            ),
        ));
    }
    let mut shifts = Vec::with_capacity(n as usize);
    for k in 0..n {
        let name = format!("{field}[{k}]");
        let x = [c.u16(&name)?, c.u16(&name)?];
        if u32::from(x[0]) >= counts.nu || u32::from(x[1]) >= counts.nv {
            return Err(Error::format(
                c.file,
                name,
                format!(
                    "shift ({}, {}) is outside the {}x{} UV image",
                    x[0], x[1], counts.nu, counts.nv
                ),
            ));
        }
        shifts.push(x);
    }
    Ok(shifts)
}

/// Chunks lie after the header and never share bytes: a writer stores each ST image once,
/// so overlapping chunks can only be a file built to make a small payload decode many
/// times (a decompression bomb), and are refused naming the two chunks.
fn check_chunk_layout(file: &Path, slabs: &[SlabHeader], header_end: u64) -> Result<()> {
    let mut spans: Vec<(u64, u64, usize, usize)> = slabs
        .iter()
        .enumerate()
        .flat_map(|(k, s)| {
            s.chunks
                .iter()
                .enumerate()
                .map(move |(i, e)| (e.offset, e.offset + e.stored_len, k, i))
        })
        .collect();
    spans.sort_unstable();
    if let Some(&(start, _, k, i)) = spans.first() {
        if start < header_end {
            return Err(Error::format(
                file,
                format!("slab[{k}].chunk[{i}].offset"),
                format!("chunk at {start} overlaps the header, which ends at {header_end}"),
            ));
        }
    }
    for w in spans.windows(2) {
        let ((_, end_a, ka, ia), (start_b, _, kb, ib)) = (w[0], w[1]);
        if start_b < end_a {
            return Err(Error::format(
                file,
                format!("slab[{kb}].chunk[{ib}].offset"),
                format!(
                    "chunk at {start_b} overlaps slab[{ka}].chunk[{ia}] (which ends at {end_a}); chunks must not share bytes"
                ),
            ));
        }
    }
    Ok(())
}

/// Decodes one stored chunk into `dst` (the raw RGBA8 bytes of one ST image).
fn decode_chunk(
    file: &Path,
    field: &str,
    codec: Codec,
    e: &ChunkEntry,
    stored: &[u8],
    dst: &mut [u8],
) -> Result<()> {
    if crc32fast::hash(stored) != e.crc_stored {
        return Err(Error::format(
            file,
            field,
            "stored checksum mismatch: the chunk is corrupt",
        ));
    }
    match codec {
        Codec::Raw => dst.copy_from_slice(stored),
        Codec::Zstd | Codec::Vq | Codec::Avq => {
            let n = zstd::bulk::decompress_to_buffer(stored, dst)
                .map_err(|err| Error::format(file, field, format!("zstd: {err}")))?;
            if n != dst.len() {
                return Err(Error::format(
                    file,
                    field,
                    format!("inflates to {n} bytes, expected {}", dst.len()),
                ));
            }
        }
    }
    if crc32fast::hash(dst) != e.crc_raw {
        return Err(Error::format(
            file,
            field,
            "raw checksum mismatch after decoding",
        ));
    }
    Ok(())
}

/// An open `.lfz` file: header parsed, payload read on demand.
pub struct LfzFile {
    path: PathBuf,
    file: std::fs::File,
    pub header: Header,
    /// Total file length in bytes.
    pub file_len: u64,
}

impl LfzFile {
    /// Opens a file and parses its header (the payload is not read).
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, &Limits::default())
    }

    pub fn open_with(path: &Path, limits: &Limits) -> Result<Self> {
        let (mut file, file_len) = crate::input::open(path)?;
        let mut prefix = vec![0u8; 16.min(file_len as usize)];
        file.read_exact(&mut prefix)
            .map_err(|e| Error::io(path, "reading", e))?;
        let mut data = prefix.clone();
        if prefix.len() == 16 && prefix[..8] == MAGIC {
            let hl = u32::from_le_bytes([prefix[12], prefix[13], prefix[14], prefix[15]]) as u64;
            let want = (16 + hl + 4)
                .min(file_len)
                .min(16 + MAX_HEADER_LEN as u64 + 4);
            data.resize(want as usize, 0);
            file.read_exact(&mut data[16..])
                .map_err(|e| Error::io(path, "reading", e))?;
        }
        let (header, _) = parse_header(path, &data, file_len, limits)?;
        Ok(LfzFile {
            path: path.to_path_buf(),
            file,
            header,
            file_len,
        })
    }

    fn read_stored(&mut self, e: &ChunkEntry) -> Result<Vec<u8>> {
        let mut buf = vec![0u8; e.stored_len as usize];
        self.file
            .seek(SeekFrom::Start(e.offset))
            .map_err(|err| Error::io(&self.path, "seeking", err))?;
        self.file
            .read_exact(&mut buf)
            .map_err(|err| Error::io(&self.path, "reading", err))?;
        Ok(buf)
    }

    /// Reads and decodes only the UV image of ST camera (s, t) of slab `k`.
    pub fn read_st_image(&mut self, k: usize, s: u32, t: u32) -> Result<Vec<[u8; 4]>> {
        let sh = self
            .header
            .slabs
            .get(k)
            .ok_or_else(|| {
                Error::param("slab", format!("slab {k} of {}", self.header.slabs.len()))
            })?
            .clone();
        if s >= sh.counts.ns || t >= sh.counts.nt {
            return Err(Error::param(
                "st",
                format!(
                    "({s}, {t}) outside {}x{} cameras",
                    sh.counts.ns, sh.counts.nt
                ),
            ));
        }
        if let Some(v) = &sh.vq {
            // The chunk of the block of cameras holding (s, t), through the codebook.
            let nb = v.blocks(sh.counts);
            let i = ((t / v.block[3]) * nb[2] + s / v.block[2]) as usize;
            let name = format!("slab[{k}].chunk[{i}]");
            let e = sh.chunks[i];
            let stored = self.read_stored(&e)?;
            let mut raw = vec![0u8; sh.chunk_raw_len()];
            decode_chunk(&self.path, &name, sh.codec, &e, &stored, &mut raw)?;
            let indices = vq_indices(&self.path, &name, &raw, v.codewords)?;
            let shift = v
                .shifts
                .get((t * sh.counts.ns + s) as usize)
                .copied()
                .unwrap_or([0, 0]);
            return Ok(super::vq::camera_image(
                sh.counts,
                v.block,
                &v.codebook,
                &indices,
                (s, t),
                shift,
            ));
        }
        let i = (t * sh.counts.ns + s) as usize;
        let e = sh.chunks[i];
        let stored = self.read_stored(&e)?;
        let mut out = vec![[0u8; 4]; sh.counts.uv_len()];
        decode_chunk(
            &self.path,
            &format!("slab[{k}].chunk[{i}]"),
            sh.codec,
            &e,
            &stored,
            out.as_flattened_mut(),
        )?;
        Ok(out)
    }

    /// Reads and decodes every chunk, one at a time (memory: one ST image), checking its
    /// stored checksum, that it decodes to exactly one ST image, and its raw checksum;
    /// returns each bad chunk as `slab[k].chunk[i] (why)`.
    pub fn verify(&mut self) -> Result<Vec<String>> {
        let mut bad = Vec::new();
        for k in 0..self.header.slabs.len() {
            let sh = &self.header.slabs[k];
            let (codec, mut raw) = (sh.codec, vec![0u8; sh.chunk_raw_len()]);
            let codewords = sh.vq.as_ref().map(|v| v.codewords);
            for i in 0..sh.chunks.len() {
                let e = self.header.slabs[k].chunks[i];
                let stored = self.read_stored(&e)?;
                let name = format!("slab[{k}].chunk[{i}]");
                let checked = decode_chunk(&self.path, &name, codec, &e, &stored, &mut raw)
                    .and_then(|()| match codewords {
                        Some(n) => vq_indices(&self.path, &name, &raw, n).map(|_| ()),
                        None => Ok(()),
                    });
                if let Err(Error::Format { message, .. }) = checked {
                    bad.push(format!("{name} ({message})"));
                }
            }
        }
        Ok(bad)
    }

    /// Reads and decodes the whole light field, chunks in parallel, each read straight
    /// from the file into its worker: the peak memory is the decoded samples plus one
    /// stored chunk per thread, not the file held whole beside them.
    pub fn load(self) -> Result<LightField> {
        let len = crate::input::regular_file(&self.path)?.len();
        if len != self.file_len {
            return Err(Error::format(
                &self.path,
                "file",
                "changed size while being read",
            ));
        }
        let file = &self.file;
        let path = &self.path;
        decode_all(path, &self.header, |e| {
            let mut buf = vec![0u8; e.stored_len as usize];
            read_at(file, &mut buf, e.offset).map_err(|err| Error::io(path, "reading", err))?;
            Ok(std::borrow::Cow::Owned(buf))
        })
    }
}

/// Positioned read, safe to call from several threads on one file.
#[cfg(unix)]
fn read_at(file: &std::fs::File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
}

#[cfg(not(unix))]
fn read_at(file: &std::fs::File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    // `try_clone` shares the cursor, so positioned reads are serialised.
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _g = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut f = file;
    f.seek(SeekFrom::Start(offset))?;
    f.read_exact(buf)
}

/// Decodes slab `k`'s chunks in parallel into `dst`, chunk i at i · its decoded length
/// (ST images for plain slabs, index rows for VQ), fetching each with `read`.
fn decode_chunks<'a, R>(
    path: &Path,
    k: usize,
    sh: &SlabHeader,
    dst: &mut [u8],
    read: &R,
) -> Result<()>
where
    R: Fn(&ChunkEntry) -> Result<std::borrow::Cow<'a, [u8]>> + Sync,
{
    dst.par_chunks_mut(sh.chunk_raw_len())
        .zip(sh.chunks.par_iter())
        .enumerate()
        .try_for_each(|(i, (dst, e))| {
            let stored = read(e)?;
            let name = format!("slab[{k}].chunk[{i}]");
            decode_chunk(path, &name, sh.codec, e, &stored, dst)
        })
}

/// Decodes every slab of `header`, fetching each chunk's stored bytes with `read`.
fn decode_all<'a, R>(path: &Path, header: &Header, read: R) -> Result<LightField>
where
    R: Fn(&ChunkEntry) -> Result<std::borrow::Cow<'a, [u8]>> + Sync,
{
    let mut slabs = Vec::new();
    for (k, sh) in header.slabs.iter().enumerate() {
        if let Some(v) = &sh.vq {
            // The indices, chunk by chunk; the slab stays quantised.
            let mut raw = vec![0u8; sh.chunk_raw_len() * sh.chunks.len()];
            decode_chunks(path, k, sh, &mut raw, &read)?;
            let indices = vq_indices(path, &format!("slab[{k}]"), &raw, v.codewords)?;
            let name = format!("slab[{k}]");
            let mut vq = super::vq::VqSlab::from_parts(
                sh.counts,
                v.block,
                v.codebook.clone(),
                indices,
                v.psnr,
                &name,
            )
            .map_err(|e| Error::format(path, &name, e.to_string()))?;
            if !v.shifts.is_empty() {
                vq = vq
                    .with_shifts(v.shifts.clone(), &name)
                    .map_err(|e| Error::format(path, &name, e.to_string()))?;
            }
            slabs.push(Slab::from_vq(sh.geometry, vq)?);
            continue;
        }
        let mut samples = vec![[0u8; 4]; sh.counts.len()];
        decode_chunks(path, k, sh, samples.as_flattened_mut(), &read)?;
        slabs.push(Slab::from_samples(sh.geometry, sh.counts, samples)?);
    }
    let mut lf = LightField::new(slabs);
    lf.metadata = header.metadata.clone();
    if !header.creator.is_empty() && lf.meta("creator").is_none() {
        lf.metadata
            .insert(0, ("creator".into(), header.creator.clone()));
    }
    Ok(lf)
}

/// A VQ chunk's little-endian u16 indices, each checked against the codebook's size.
fn vq_indices(file: &Path, field: &str, raw: &[u8], codewords: u32) -> Result<Vec<u16>> {
    let indices: Vec<u16> = raw
        .chunks_exact(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .collect();
    if let Some((i, &x)) = indices
        .iter()
        .enumerate()
        .find(|(_, &x)| u32::from(x) >= codewords)
    {
        return Err(Error::format(
            file,
            field,
            format!(
                "index {x} of block {i} is out of range: the codebook has {codewords} codewords"
            ),
        ));
    }
    Ok(indices)
}

/// Loads an `.lfz` file.
pub fn load_lfz(path: &Path) -> Result<LightField> {
    LfzFile::open(path)?.load()
}

/// Parses an `.lfz` image held in memory (`name` is used in errors). Used by the fuzzer.
pub fn decode_lfz(name: &Path, data: &[u8]) -> Result<LightField> {
    let (header, _) = parse_header(name, data, data.len() as u64, &Limits::default())?;
    decode_all(name, &header, |e| {
        Ok(std::borrow::Cow::Borrowed(
            &data[e.offset as usize..(e.offset + e.stored_len) as usize],
        ))
    })
}

/// Encodes a light field as `.lfz` bytes.
pub fn encode_lfz(field: &LightField, opts: &WriteOptions) -> Result<Vec<u8>> {
    if !(1..=22).contains(&opts.level) {
        return Err(Error::param(
            "level",
            format!("zstd level {} is outside 1..=22", opts.level),
        ));
    }
    // Compress every chunk (in parallel), then lay out header and payload.
    let mut stored: Vec<Vec<StoredChunk>> = Vec::new();
    let mut params: Vec<(Codec, Vec<u8>)> = Vec::new();
    for slab in &field.slabs {
        if let Some(vq) = slab.vq() {
            let (p, chunks) = encode_vq(vq, opts.level)?;
            params.push((
                if vq.is_aligned() {
                    Codec::Avq
                } else {
                    Codec::Vq
                },
                p,
            ));
            stored.push(chunks);
            continue;
        }
        params.push((opts.codec, Vec::new()));
        let uv_bytes = slab.counts().uv_len() * 4;
        let chunks = slab
            .bytes()
            .par_chunks(uv_bytes)
            .map(|raw| {
                let crc_raw = crc32fast::hash(raw);
                let data = match opts.codec {
                    Codec::Raw => raw.to_vec(),
                    Codec::Zstd => zstd::bulk::compress(raw, opts.level)
                        .map_err(|e| Error::param("zstd", e.to_string()))?,
                    Codec::Vq | Codec::Avq => {
                        return Err(Error::param(
                            "codec",
                            "a plain slab is quantised first (lightfield::vq::compress)",
                        ))
                    }
                };
                Ok((data, crc_raw))
            })
            .collect::<Result<Vec<_>>>()?;
        stored.push(chunks);
    }
    let creator = field
        .meta("creator")
        .map(str::to_string)
        .unwrap_or_else(|| opts.creator.clone());
    let build_header = |base: u64| -> Vec<u8> {
        let mut h = Vec::new();
        put_str(&mut h, creator.as_bytes());
        let meta: Vec<_> = field
            .metadata
            .iter()
            .filter(|(k, _)| k != "creator")
            .collect();
        put_u32(&mut h, meta.len() as u32);
        for (k, v) in meta {
            put_str(&mut h, k.as_bytes());
            put_str(&mut h, v.as_bytes());
        }
        put_u32(&mut h, field.slabs.len() as u32);
        let mut off = base;
        for ((slab, chunks), (codec, p)) in field.slabs.iter().zip(&stored).zip(&params) {
            put_plane(&mut h, &slab.geometry.uv);
            put_plane(&mut h, &slab.geometry.st);
            for n in slab.counts().as_array() {
                put_u32(&mut h, n);
            }
            h.push(FORMAT_RGBA8);
            h.push(*codec as u8);
            put_str(&mut h, p);
            put_u32(&mut h, chunks.len() as u32);
            for (data, crc_raw) in chunks {
                h.extend_from_slice(&off.to_le_bytes());
                h.extend_from_slice(&(data.len() as u64).to_le_bytes());
                put_u32(&mut h, crc32fast::hash(data));
                put_u32(&mut h, *crc_raw);
                off += data.len() as u64;
            }
        }
        h
    };
    // The header's length does not depend on the offsets it holds.
    let header_len = build_header(0).len();
    let header = build_header((16 + header_len + 4) as u64);
    let payload: usize = stored.iter().flatten().map(|(d, _)| d.len()).sum();
    let mut out = Vec::with_capacity(16 + header_len + 4 + payload);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION_MAJOR.to_le_bytes());
    // Minor 2 (3) when the file needs a reader that knows the VQ (aligned VQ) codec.
    let minor = field
        .slabs
        .iter()
        .map(|s| match s.vq() {
            Some(v) if v.is_aligned() => VERSION_MINOR_AVQ,
            Some(_) => VERSION_MINOR_VQ,
            None => VERSION_MINOR,
        })
        .max()
        .unwrap_or(VERSION_MINOR);
    out.extend_from_slice(&minor.to_le_bytes());
    put_u32(&mut out, header_len as u32);
    out.extend_from_slice(&header);
    put_u32(&mut out, crc32fast::hash(&header));
    for (data, _) in stored.iter().flatten() {
        out.extend_from_slice(data);
    }
    Ok(out)
}

/// A chunk as stored, and the CRC-32 of its decoded bytes.
type StoredChunk = (Vec<u8>, u32);

/// A VQ slab's codec parameters and chunks (zstd at `level`).
fn encode_vq(vq: &super::vq::VqSlab, level: i32) -> Result<(Vec<u8>, Vec<StoredChunk>)> {
    let z = |raw: &[u8]| {
        zstd::bulk::compress(raw, level).map_err(|e| Error::param("zstd", e.to_string()))
    };
    let mut p: Vec<u8> = vq.block().iter().map(|&b| b as u8).collect();
    put_u32(&mut p, vq.codewords() as u32);
    p.extend_from_slice(&vq.psnr.to_le_bytes());
    put_str(&mut p, &z(vq.codebook().as_flattened())?);
    if vq.is_aligned() {
        put_u32(&mut p, vq.shifts().len() as u32);
        for x in vq.shifts().iter().flatten() {
            p.extend_from_slice(&x.to_le_bytes());
        }
    }
    let b = vq.blocks();
    let per = b[0] as usize * b[1] as usize;
    let chunks = vq
        .indices()
        .par_chunks(per)
        .map(|ix| {
            let raw: Vec<u8> = ix.iter().flat_map(|i| i.to_le_bytes()).collect();
            Ok((z(&raw)?, crc32fast::hash(&raw)))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((p, chunks))
}

/// Writes a light field as `.lfz`, atomically.
pub fn save_lfz(path: &Path, field: &LightField, opts: &WriteOptions) -> Result<()> {
    let bytes = encode_lfz(field, opts)?;
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field() -> LightField {
        let g = SlabGeometry {
            uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            st: Plane {
                origin: Vec3::new(-1.0, -1.0, 2.0),
                edge_a: Vec3::X * 3.0,
                edge_b: Vec3::Y * 3.0,
                kind: PlaneKind::AtInfinity,
            },
        };
        let c = Counts::new(5, 4, 3, 2);
        let samples = (0..c.len())
            .map(|i| [(i * 7) as u8, (i * 13) as u8, (i / 3) as u8, 255 - i as u8])
            .collect();
        let mut lf = LightField::new(vec![Slab::from_samples(g, c, samples).unwrap()]);
        lf.metadata.push(("scene".into(), "test ✓".into()));
        lf
    }

    #[test]
    fn round_trip_is_lossless_for_both_codecs() {
        for codec in [Codec::Raw, Codec::Zstd] {
            let lf = field();
            let bytes = encode_lfz(
                &lf,
                &WriteOptions {
                    codec,
                    ..Default::default()
                },
            )
            .unwrap();
            let back = decode_lfz(Path::new("mem.lfz"), &bytes).unwrap();
            assert_eq!(back.slabs, lf.slabs);
            assert_eq!(back.meta("scene"), Some("test ✓"));
            assert!(back.meta("creator").unwrap().starts_with("lumitex"));
        }
    }

    #[test]
    fn single_st_image_is_read_without_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.lfz");
        let lf = field();
        save_lfz(&p, &lf, &WriteOptions::default()).unwrap();
        let mut f = LfzFile::open(&p).unwrap();
        // Corrupt every chunk except (s=1, t=1): reading that one must still work.
        let mut bytes = std::fs::read(&p).unwrap();
        for (i, e) in f.header.slabs[0].chunks.iter().enumerate() {
            if i != 4 {
                bytes[e.offset as usize] ^= 0xff;
            }
        }
        std::fs::write(&p, &bytes).unwrap();
        let img = f.read_st_image(0, 1, 1).unwrap();
        assert_eq!(img, lf.slabs[0].st_image(1, 1));
        let mut f = LfzFile::open(&p).unwrap();
        assert_eq!(f.verify().unwrap().len(), 5);
        assert!(f.load().unwrap_err().to_string().contains("checksum"));
    }
}
