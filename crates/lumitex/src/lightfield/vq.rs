//! Vector quantisation of a light slab (Levoy & Hanrahan 1996, §4; the thesis's slabs
//! went through the Stanford lightpack's VQ, Table 2): the samples are cut into 4D
//! blocks (2×2×2×2 by default) of RGBA8, every block is replaced by the index of the
//! nearest of N codewords (16384 by default), and the codebook is trained by k-means on
//! the blocks. Reading one sample is two look-ups (its block's index, then the codeword),
//! so views are rendered straight from the compressed slab ([`VqSlab`] behind
//! [`super::Slab`]) without inflating it.
//!
//! Training and encoding, made fast enough for thesis resolution (4.2 M blocks at
//! 256×256×32×32): the codebook is two-level — √N coarse centroids by k-means, then
//! N/√N codewords by k-means within each coarse cell — and a block is encoded by its
//! nearest coarse centroids' codewords (the two nearest cells searched), not all N. Sums
//! are integers and every step runs in a fixed order, so the codebook and indices do not
//! depend on the thread count.
//!
//! **Aligned VQ** (`avq`, [`VqParams::align`]): each camera's UV image is first shifted
//! cyclically onto the first camera of its block of cameras ([`super::align`]), so a
//! block's samples along s and t repeat one image instead of a moving one; the shifts
//! are kept per camera and added to (u, v) on every read. On fur, the same codebook and
//! block codes 1.1–1.3 dB better (see ARCHITECTURE.md).

use std::sync::OnceLock;

use rayon::prelude::*;

use super::slab::Counts;
use crate::error::{Error, Result};

/// Codebook size Levoy & Hanrahan used (14-bit indices).
pub const DEFAULT_CODEBOOK: u32 = 16384;
/// Most codewords: indices are 16-bit.
pub const MAX_CODEBOOK: u32 = 65536;
/// Block size Levoy & Hanrahan used, u × v × s × t samples.
pub const DEFAULT_BLOCK: [u32; 4] = [2, 2, 2, 2];
/// Most samples in one block (each side a power of two ≤ 8).
pub const MAX_BLOCK_SAMPLES: u32 = 256;

/// How a slab is quantised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VqParams {
    /// Codewords (1..=65536).
    pub codebook: u32,
    /// Block size u × v × s × t, each a power of two (1..=8), at most 256 samples.
    pub block: [u32; 4],
    /// Seed of the training sample and the initial centroids.
    pub seed: u64,
    /// k-means iterations per level.
    pub iterations: u32,
    /// Aligned VQ: shift each camera's UV image onto its block's first camera before
    /// quantising ([`super::align`]); useful when a block spans several cameras.
    pub align: bool,
}

impl Default for VqParams {
    fn default() -> Self {
        VqParams {
            codebook: DEFAULT_CODEBOOK,
            block: DEFAULT_BLOCK,
            seed: 1,
            iterations: 8,
            align: false,
        }
    }
}

impl VqParams {
    /// Checks the ranges; the error names the parameter.
    pub fn check(&self) -> Result<()> {
        if !(1..=MAX_CODEBOOK).contains(&self.codebook) {
            return Err(Error::param(
                "codebook",
                format!("{} codewords: must be 1..={MAX_CODEBOOK}", self.codebook),
            ));
        }
        if self
            .block
            .iter()
            .any(|&b| !(1..=8).contains(&b) || !b.is_power_of_two())
            || self.block.iter().product::<u32>() > MAX_BLOCK_SAMPLES
        {
            return Err(Error::param(
                "block",
                format!(
                    "{}x{}x{}x{}: each side must be 1, 2, 4 or 8 and the block at most {MAX_BLOCK_SAMPLES} samples",
                    self.block[0], self.block[1], self.block[2], self.block[3]
                ),
            ));
        }
        if !(1..=100).contains(&self.iterations) {
            return Err(Error::param(
                "iterations",
                format!("{}: must be 1..=100", self.iterations),
            ));
        }
        Ok(())
    }
}

/// A vector-quantised slab: codebook and one index per block.
#[derive(Clone, Debug)]
pub struct VqSlab {
    counts: Counts,
    block: [u32; 4],
    /// Blocks per axis (u, v, s, t), the last ones padded by repeating border samples.
    blocks: [u32; 4],
    /// `n × dim` samples, codeword-major; inside a codeword `[t][s][v][u]` like a slab.
    codebook: Vec<[u8; 4]>,
    /// Block indices, `[bt][bs][bv][bu]`.
    indices: Vec<u16>,
    /// Aligned VQ: per camera (`[t][s]`), the cyclic shift `[du, dv]` its UV image was
    /// quantised under ([`super::align::camera_shifts`]); empty for plain VQ.
    shifts: Vec<[u16; 2]>,
    /// PSNR (dB, RGBA8 over every sample and channel) measured when encoding; `inf` when
    /// exact.
    pub psnr: f32,
    /// The codebook as 16-bit linear premultiplied RGBA ([`super::Slab::prepare`]).
    linear: OnceLock<Vec<[u16; 4]>>,
    div: Dividers,
}

impl PartialEq for VqSlab {
    fn eq(&self, o: &Self) -> bool {
        self.counts == o.counts
            && self.block == o.block
            && self.codebook == o.codebook
            && self.indices == o.indices
            && self.shifts == o.shifts
    }
}

/// Exact division of 32-bit numbers by the slab's sizes through a multiply (Lemire, Kaser
/// & Kurz 2019): a tap's linear index split into (u, v, s, t) without hardware division.
#[derive(Clone, Copy, Debug)]
struct FastDiv {
    d: u32,
    m: u64,
}

impl FastDiv {
    fn new(d: u32) -> Self {
        FastDiv {
            d,
            m: (u64::MAX / d as u64).wrapping_add(1),
        }
    }
    /// (n / d, n % d).
    #[inline(always)]
    fn divmod(&self, n: u32) -> (u32, u32) {
        let q = if self.d == 1 {
            n
        } else {
            ((self.m as u128 * n as u128) >> 64) as u32
        };
        (q, n - q * self.d)
    }
}

#[derive(Clone, Copy, Debug)]
struct Dividers {
    uv: FastDiv,
    nu: FastDiv,
    ns: FastDiv,
    /// log2 of the block sides, and of the samples per codeword.
    shift: [u32; 4],
    dim_shift: u32,
}

impl Dividers {
    fn new(c: Counts, block: [u32; 4]) -> Self {
        Dividers {
            uv: FastDiv::new((c.nu * c.nv).max(1)),
            nu: FastDiv::new(c.nu.max(1)),
            ns: FastDiv::new(c.ns.max(1)),
            shift: block.map(|b| b.trailing_zeros()),
            dim_shift: block.iter().map(|b| b.trailing_zeros()).sum(),
        }
    }
}

impl VqSlab {
    /// Reassembles a slab read from a file; checks sizes and that every index names a
    /// codeword (`field` prefixes the error).
    pub fn from_parts(
        counts: Counts,
        block: [u32; 4],
        codebook: Vec<[u8; 4]>,
        indices: Vec<u16>,
        psnr: f32,
        field: &str,
    ) -> Result<VqSlab> {
        VqParams {
            block,
            ..Default::default()
        }
        .check()
        .map_err(|e| e.into_param(field))?;
        if counts.len() as u64 >= u32::MAX as u64 {
            return Err(Error::param(
                field,
                format!("{counts}: a VQ slab holds fewer than 2^32 samples"),
            ));
        }
        let dim = block.iter().product::<u32>() as usize;
        let blocks = blocks(counts, block);
        let n_blocks = blocks.iter().map(|&b| b as usize).product::<usize>();
        if codebook.is_empty()
            || codebook.len() % dim != 0
            || codebook.len() / dim > MAX_CODEBOOK as usize
        {
            return Err(Error::param(
                field,
                format!(
                    "codebook of {} samples is not 1..={MAX_CODEBOOK} codewords of {dim}",
                    codebook.len()
                ),
            ));
        }
        if indices.len() != n_blocks {
            return Err(Error::param(
                field,
                format!(
                    "{} indices, {counts} in blocks of {dim} needs {n_blocks}",
                    indices.len()
                ),
            ));
        }
        let n = (codebook.len() / dim) as u32;
        if let Some((i, &x)) = indices.iter().enumerate().find(|(_, &x)| x as u32 >= n) {
            return Err(Error::param(
                field,
                format!("index {x} of block {i} is out of range: the codebook has {n} codewords"),
            ));
        }
        Ok(VqSlab {
            counts,
            block,
            blocks,
            codebook,
            indices,
            shifts: Vec::new(),
            psnr,
            linear: OnceLock::new(),
            div: Dividers::new(counts, block),
        })
    }

    /// The slab as aligned VQ: camera k's UV image quantised under the cyclic shift
    /// `shifts[k]` (`[t][s]` order; [`super::align::camera_shifts`]). Checks one shift per
    /// camera, each inside the image, and sides within
    /// [`super::align::MAX_ALIGNED_SIDE`] (`field` prefixes the error).
    pub fn with_shifts(mut self, shifts: Vec<[u16; 2]>, field: &str) -> Result<VqSlab> {
        check_shifts(self.counts, &shifts, field)?;
        self.shifts = shifts;
        Ok(self)
    }

    pub fn counts(&self) -> Counts {
        self.counts
    }
    /// Aligned VQ: the cameras' UV shifts (`[t][s]`), empty for plain VQ.
    pub fn shifts(&self) -> &[[u16; 2]] {
        &self.shifts
    }
    /// Whether the slab is aligned VQ (codec `avq`).
    pub fn is_aligned(&self) -> bool {
        !self.shifts.is_empty()
    }
    /// Block size u × v × s × t.
    pub fn block(&self) -> [u32; 4] {
        self.block
    }
    /// Blocks per axis.
    pub fn blocks(&self) -> [u32; 4] {
        self.blocks
    }
    /// Samples per codeword.
    pub fn dim(&self) -> usize {
        self.block.iter().product::<u32>() as usize
    }
    /// Codewords.
    pub fn codewords(&self) -> usize {
        self.codebook.len() / self.dim()
    }
    /// The codebook's samples, codeword-major.
    pub fn codebook(&self) -> &[[u8; 4]] {
        &self.codebook
    }
    /// The block indices, `[bt][bs][bv][bu]`.
    pub fn indices(&self) -> &[u16] {
        &self.indices
    }
    /// Bytes resident in memory: indices, codebook and shifts (and the codebook's 16-bit
    /// copy once built).
    pub fn resident_bytes(&self) -> u64 {
        let lin = self.linear.get().map_or(0, |l| l.len() * 8);
        (self.indices.len() * 2 + self.codebook.len() * 4 + self.shifts.len() * 4 + lin) as u64
    }

    /// Camera (s, t) as a tap address ([`VqSlab::entry_at`]): bits 0–7 hold the
    /// camera's place inside a codeword, bits 8–39 the first block of its block row
    /// (fewer than 2^32 samples), bits 40–51 and 52–63 its UV shift (aligned VQ; sides
    /// at most 4096).
    #[inline(always)]
    pub(crate) fn camera(&self, s: u32, t: u32) -> usize {
        let [su, sv, ss, st] = self.div.shift;
        let [bu, bv, bs, _] = self.blocks;
        let row = ((t >> st) * bs + (s >> ss)) as u64 * u64::from(bu * bv);
        let m = |x: u32, sh: u32| x & ((1 << sh) - 1);
        let sub = (m(t, st) << ss | m(s, ss)) << (sv + su);
        let shift = match self.shifts.get((t * self.counts.ns + s) as usize) {
            Some(&[du, dv]) => u64::from(du) << 40 | u64::from(dv) << 52,
            None => 0,
        };
        (shift | row << 8 | u64::from(sub)) as usize
    }

    /// The codebook entry of sample (u, v) of camera `cam` ([`VqSlab::camera`]); `A`
    /// says whether the slab is aligned ([`VqSlab::is_aligned`]), so plain VQ's taps
    /// pay nothing for the shifts.
    #[inline(always)]
    pub(crate) fn entry_at<const A: bool>(&self, cam: usize, u: u32, v: u32) -> usize {
        self.entry_in(self.place::<A>(cam, u, v))
    }

    /// [`VqSlab::entry_at`] for either kind of slab (one branch per call).
    #[inline(always)]
    fn entry_at_any(&self, cam: usize, u: u32, v: u32) -> usize {
        match self.is_aligned() {
            true => self.entry_at::<true>(cam, u, v),
            false => self.entry_at::<false>(cam, u, v),
        }
    }

    /// Where sample (u, v) of camera `cam` lies: (its block, its place in a codeword) —
    /// the same for every slab of these counts, block shape and shifts. `A`: aligned,
    /// as for [`VqSlab::entry_at`].
    #[inline(always)]
    pub(crate) fn place<const A: bool>(&self, cam: usize, u: u32, v: u32) -> (usize, usize) {
        debug_assert_eq!(A, self.is_aligned());
        let [su, sv, _, _] = self.div.shift;
        let cam = cam as u64;
        let (u, v, row) = if A {
            // Aligned VQ: the sample was quantised at (u + du, v + dv), wrapped.
            let wrap = |x: u32, d: u64, n: u32| {
                let x = x + d as u32;
                x - n * u32::from(x >= n)
            };
            let u = wrap(u, cam >> 40 & 0xfff, self.counts.nu);
            let v = wrap(v, cam >> 52, self.counts.nv);
            (u, v, cam >> 8 & 0xffff_ffff)
        } else {
            (u, v, cam >> 8)
        };
        let b = row as usize + ((v >> sv) * self.blocks[0] + (u >> su)) as usize;
        let m = |x: u32, sh: u32| x & ((1 << sh) - 1);
        let o = (cam & 0xff) as usize + ((m(v, sv) << su) | m(u, su)) as usize;
        (b, o)
    }

    /// The codebook entry at a [`VqSlab::place`]: the block's codeword, the sample in it.
    #[inline(always)]
    pub(crate) fn entry_in(&self, (b, o): (usize, usize)) -> usize {
        ((self.indices[b] as usize) << self.div.dim_shift) + o
    }

    /// The codebook entry of the sample with linear index `idx` (`[t][s][v][u]`, as
    /// [`super::Slab::samples`] numbers them).
    #[inline(always)]
    pub(crate) fn entry(&self, idx: usize) -> usize {
        let (cam, rem) = self.div.uv.divmod(idx as u32);
        let (v, u) = self.div.nu.divmod(rem);
        let (t, s) = self.div.ns.divmod(cam);
        self.entry_at_any(self.camera(s, t), u, v)
    }

    /// Sample `idx` as stored (RGBA8).
    #[inline(always)]
    pub fn get(&self, idx: usize) -> [u8; 4] {
        self.codebook[self.entry(idx)]
    }

    /// The codebook in 16-bit linear premultiplied RGBA, built once.
    pub(crate) fn linear(&self) -> &[[u16; 4]] {
        self.linear.get_or_init(|| {
            self.codebook
                .iter()
                .map(|&p| crate::color::rgba8_to_linear16(p))
                .collect()
        })
    }
    /// Whether [`VqSlab::linear`] has been built.
    pub(crate) fn has_linear(&self) -> bool {
        self.linear.get().is_some()
    }

    /// Every sample decoded (`[t][s][v][u]`): the slab inflated.
    pub fn decode(&self) -> Vec<[u8; 4]> {
        let c = self.counts;
        let uv = c.uv_len();
        let mut out = vec![[0u8; 4]; c.len()];
        out.par_chunks_mut(uv).enumerate().for_each(|(cam, img)| {
            let (s, t) = ((cam % c.ns as usize) as u32, (cam / c.ns as usize) as u32);
            let at = self.camera(s, t);
            for v in 0..c.nv {
                for u in 0..c.nu {
                    img[(v * c.nu + u) as usize] = self.codebook[self.entry_at_any(at, u, v)];
                }
            }
        });
        out
    }

    /// Quantises `samples` (a slab of `counts`, `[t][s][v][u]`); with [`VqParams::align`],
    /// under the cameras' shifts onto their blocks' first cameras.
    pub fn encode(counts: Counts, samples: &[[u8; 4]], p: &VqParams) -> Result<VqSlab> {
        p.check()?;
        let shifts = match p.align {
            true => {
                check_alignable(counts)?;
                super::align::camera_shifts(counts, samples, p.block[2], p.block[3])
            }
            false => Vec::new(),
        };
        VqSlab::encode_shifted(counts, samples, p, shifts)
    }

    /// [`VqSlab::encode`] under given shifts (empty: plain VQ) — so that the captures of
    /// one relightable field share theirs.
    pub fn encode_shifted(
        counts: Counts,
        samples: &[[u8; 4]],
        p: &VqParams,
        shifts: Vec<[u16; 2]>,
    ) -> Result<VqSlab> {
        p.check()?;
        if !shifts.is_empty() {
            check_shifts(counts, &shifts, "shifts")?;
        }
        if samples.len() != counts.len() {
            return Err(Error::param(
                "samples",
                format!("{} samples for counts {counts}", samples.len()),
            ));
        }
        let dim = p.block.iter().product::<u32>() as usize;
        let nb = blocks(counts, p.block);
        // Step 1: every block as a vector of dim × 4 bytes (each camera shifted).
        let data = gather_blocks(counts, samples, p.block, nb, &shifts);
        let n_blocks = data.len() / (dim * 4);
        let vectors = Vectors {
            data: &data,
            len: dim * 4,
        };
        // Step 2: the codebook (exactly the distinct blocks when there are few enough).
        let codebook = train(&vectors, n_blocks, p);
        // Step 3: every block's codeword.
        let search = Search::new(&codebook, vectors.len);
        let indices: Vec<u16> = (0..n_blocks)
            .into_par_iter()
            .with_min_len(256)
            .map(|i| search.nearest(vectors.get(i)) as u16)
            .collect();
        let codebook: Vec<[u8; 4]> = codebook
            .flat
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let mut vq = VqSlab::from_parts(counts, p.block, codebook, indices, f32::INFINITY, "vq")?;
        if !shifts.is_empty() {
            vq = vq.with_shifts(shifts, "vq")?;
        }
        vq.psnr = psnr(samples, &vq.decode());
        Ok(vq)
    }
}

/// One shift per camera of `c`, each inside the UV image, and sides aligned VQ can
/// address (`field` prefixes the error).
fn check_shifts(c: Counts, shifts: &[[u16; 2]], field: &str) -> Result<()> {
    check_alignable(c).map_err(|e| e.into_param(field))?;
    if shifts.len() != c.st_len() {
        return Err(Error::param(
            field,
            format!(
                "{} shifts for {} cameras ({}x{})",
                shifts.len(),
                c.st_len(),
                c.ns,
                c.nt
            ),
        ));
    }
    if let Some((k, x)) = shifts
        .iter()
        .enumerate()
        .find(|(_, x)| u32::from(x[0]) >= c.nu || u32::from(x[1]) >= c.nv)
    {
        return Err(Error::param(
            field,
            format!(
                "shift ({}, {}) of camera {k} is outside its {}x{} image",
                x[0], x[1], c.nu, c.nv
            ),
        ));
    }
    Ok(())
}

/// Aligned VQ keeps shifts in 12 bits of a tap address ([`VqSlab::camera`]).
fn check_alignable(c: Counts) -> Result<()> {
    let max = super::align::MAX_ALIGNED_SIDE;
    if c.nu > max || c.nv > max {
        return Err(Error::param(
            "align",
            format!("{c}: aligned VQ shifts UV images of at most {max}x{max} samples"),
        ));
    }
    Ok(())
}

/// What [`compress`] measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// PSNR (dB) over every sample and channel of every slab; `inf` when exact.
    pub psnr: f32,
}

/// Every slab of a light field vector-quantised with `p` (slabs already quantised are
/// kept as they are); metadata kept. Aligned, slabs of one geometry and counts (the
/// captures of a relightable field) share the first one's shifts, so relit look-ups
/// mix them through one block addressing.
pub fn compress(lf: &super::LightField, p: &VqParams) -> Result<(super::LightField, Report)> {
    p.check()?;
    let mut slabs = Vec::with_capacity(lf.slabs.len());
    let (mut se, mut n) = (0.0f64, 0.0f64);
    for slab in &lf.slabs {
        let (g, c) = (slab.geometry, slab.counts());
        // An earlier aligned slab of this geometry, counts and block lends its shifts.
        let shared = || {
            slabs.iter().find_map(|s: &super::Slab| {
                s.vq().filter(|v| {
                    v.is_aligned() && v.block() == p.block && s.geometry == g && s.counts() == c
                })
            })
        };
        let vq = match (slab.vq(), p.align.then(shared).flatten()) {
            (Some(v), _) => v.clone(),
            (None, Some(v)) => VqSlab::encode_shifted(c, slab.samples(), p, v.shifts().to_vec())?,
            (None, None) => VqSlab::encode(c, slab.samples(), p)?,
        };
        // Squared error back from the PSNR: 255² / 10^(psnr / 10) per channel.
        let samples = slab.counts().len() as f64 * 4.0;
        if vq.psnr.is_finite() {
            se += samples * 255.0 * 255.0 / 10f64.powf(f64::from(vq.psnr) / 10.0);
        }
        n += samples;
        slabs.push(super::Slab::from_vq(slab.geometry, vq)?);
    }
    let mut out = super::LightField::new(slabs);
    out.metadata = lf.metadata.clone();
    let psnr = if se == 0.0 {
        f32::INFINITY
    } else {
        (10.0 * (255.0f64 * 255.0 / (se / n)).log10()) as f32
    };
    Ok((out, Report { psnr }))
}

/// Every VQ slab of a light field decoded into a plain one (others kept).
pub fn decompress(lf: &super::LightField) -> Result<super::LightField> {
    decode_where(lf, |_| true)
}

/// Every aligned VQ slab decoded (plain VQ slabs kept quantised): what a `.lif`, whose
/// VQ has no camera shifts, can then hold.
pub fn decompress_aligned(lf: &super::LightField) -> Result<super::LightField> {
    decode_where(lf, VqSlab::is_aligned)
}

fn decode_where(
    lf: &super::LightField,
    pick: impl Fn(&VqSlab) -> bool,
) -> Result<super::LightField> {
    let slabs = lf
        .slabs
        .iter()
        .map(|s| match s.vq() {
            Some(v) if pick(v) => super::Slab::from_samples(s.geometry, s.counts(), v.decode()),
            _ => Ok(s.clone()),
        })
        .collect::<Result<Vec<_>>>()?;
    let mut out = super::LightField::new(slabs);
    out.metadata = lf.metadata.clone();
    Ok(out)
}

/// The UV image of camera (s, t) from the indices of its block of cameras
/// (`[bv][bu]`, checked against the codebook) and its shift (aligned VQ; `[0, 0]` for
/// plain) — how a file's one ST image is read.
pub fn camera_image(
    c: Counts,
    block: [u32; 4],
    codebook: &[[u8; 4]],
    indices: &[u16],
    (s, t): (u32, u32),
    [du, dv]: [u16; 2],
) -> Vec<[u8; 4]> {
    let dim = block.iter().product::<u32>() as usize;
    let nbu = c.nu.div_ceil(block[0]);
    let [ku, kv, ks, kt] = block;
    let mut out = Vec::with_capacity(c.uv_len());
    for v in 0..c.nv {
        let v = (v + u32::from(dv)) % c.nv;
        for u in 0..c.nu {
            let u = (u + u32::from(du)) % c.nu;
            let b = ((v / kv) * nbu + u / ku) as usize;
            let o = (((t % kt) * ks + s % ks) * kv + v % kv) * ku + u % ku;
            out.push(codebook[indices[b] as usize * dim + o as usize]);
        }
    }
    out
}

/// Blocks per axis for `counts` in blocks of `block` (the last ones padded).
pub(crate) fn blocks(c: Counts, block: [u32; 4]) -> [u32; 4] {
    let n = c.as_array();
    [0, 1, 2, 3].map(|i| n[i].div_ceil(block[i]))
}

/// The blocks' bytes, block-major `[bt][bs][bv][bu]`, each `[t][s][v][u]` × RGBA,
/// border blocks padded with the nearest sample; with `shifts` (aligned VQ, one per
/// camera), block sample (u, v) of camera k is the slab's sample
/// (u − du, v − dv) mod the image.
fn gather_blocks(
    c: Counts,
    samples: &[[u8; 4]],
    block: [u32; 4],
    nb: [u32; 4],
    shifts: &[[u16; 2]],
) -> Vec<u8> {
    let dim = block.iter().product::<u32>() as usize;
    let n_blocks = nb.iter().map(|&b| b as usize).product::<usize>();
    let mut out = vec![0u8; n_blocks * dim * 4];
    out.par_chunks_mut(dim * 4)
        .enumerate()
        .for_each(|(i, dst)| {
            let bu = i % nb[0] as usize;
            let bv = i / nb[0] as usize % nb[1] as usize;
            let bs = i / (nb[0] * nb[1]) as usize % nb[2] as usize;
            let bt = i / (nb[0] * nb[1] * nb[2]) as usize;
            let mut k = 0;
            for dt in 0..block[3] {
                for ds in 0..block[2] {
                    for dv in 0..block[1] {
                        for du in 0..block[0] {
                            let at = |b: usize, d: u32, side: u32, n: u32| {
                                (b as u32 * side + d).min(n - 1)
                            };
                            let (s, t) = (at(bs, ds, block[2], c.ns), at(bt, dt, block[3], c.nt));
                            let (mut u, mut v) =
                                (at(bu, du, block[0], c.nu), at(bv, dv, block[1], c.nv));
                            if let Some(&[su, sv]) = shifts.get((t * c.ns + s) as usize) {
                                u = (u + c.nu - u32::from(su)) % c.nu;
                                v = (v + c.nv - u32::from(sv)) % c.nv;
                            }
                            let idx = c.index(u, v, s, t);
                            dst[k..k + 4].copy_from_slice(&samples[idx]);
                            k += 4;
                        }
                    }
                }
            }
        });
    out
}

/// PSNR in dB of `b` against `a` over every byte (`inf` when equal).
pub fn psnr(a: &[[u8; 4]], b: &[[u8; 4]]) -> f32 {
    let se: u64 = a
        .par_iter()
        .zip(b.par_iter())
        .map(|(x, y)| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (i32::from(*p) - i32::from(*q)).pow(2) as u64)
                .sum::<u64>()
        })
        .sum();
    if se == 0 {
        return f32::INFINITY;
    }
    let mse = se as f64 / (a.len() as f64 * 4.0);
    (10.0 * (255.0f64 * 255.0 / mse).log10()) as f32
}

/// Fixed-length byte vectors in one buffer.
struct Vectors<'a> {
    data: &'a [u8],
    len: usize,
}

impl Vectors<'_> {
    #[inline]
    fn get(&self, i: usize) -> &[u8] {
        &self.data[i * self.len..(i + 1) * self.len]
    }
}

/// A codebook under construction: `flat` holds codeword-major bytes.
struct Codebook {
    flat: Vec<u8>,
    /// The coarse level: centroid bytes and, per coarse cell, its range of codewords.
    coarse: Vec<u8>,
    cells: Vec<std::ops::Range<usize>>,
}

/// Training blocks drawn per codeword (a sample, as Levoy & Hanrahan trained on a subset).
const TRAIN_PER_CODEWORD: usize = 32;
/// Codebooks this small are searched exhaustively.
const FULL_SEARCH: usize = 512;

fn train(x: &Vectors, n_blocks: usize, p: &VqParams) -> Codebook {
    let len = x.len;
    // Few distinct blocks (a constant field, a flat background): they are the codebook,
    // and the slab is coded exactly.
    if let Some(distinct) = distinct_blocks(x, n_blocks, p.codebook as usize) {
        return Codebook {
            flat: distinct,
            coarse: Vec::new(),
            cells: Vec::new(),
        };
    }
    // Step 1: the training sample, drawn without replacement in a seeded order.
    let want = (p.codebook as usize * TRAIN_PER_CODEWORD).min(n_blocks);
    let sample = draw(n_blocks, want, p.seed);
    let train: Vec<u8> = sample
        .iter()
        .flat_map(|&i| x.get(i).iter().copied())
        .collect();
    let tx = Vectors { data: &train, len };
    let all: Vec<u32> = (0..sample.len() as u32).collect();
    // Step 2: the coarse level, √N centroids over the whole sample.
    let n = p.codebook as usize;
    let k1 = ((n as f64).sqrt().floor() as usize).max(1);
    let (coarse, member) = kmeans(&tx, &all, k1, p.iterations, p.seed);
    // Step 3: the fine level, N/√N codewords per coarse cell, trained on its members.
    let mut groups: Vec<Vec<u32>> = vec![Vec::new(); k1];
    for (i, &m) in member.iter().enumerate() {
        groups[m as usize].push(i as u32);
    }
    let fine: Vec<Vec<u8>> = groups
        .par_iter()
        .enumerate()
        .map(|(j, g)| {
            let k = n / k1 + usize::from(j < n % k1);
            if g.is_empty() {
                return coarse[j * len..(j + 1) * len].to_vec();
            }
            kmeans(
                &tx,
                g,
                k.min(g.len()),
                p.iterations,
                p.seed ^ (j as u64 + 1),
            )
            .0
        })
        .collect();
    let mut flat = Vec::with_capacity(n * len);
    let mut cells = Vec::with_capacity(k1);
    for f in fine {
        let start = flat.len() / len;
        flat.extend_from_slice(&f);
        cells.push(start..flat.len() / len);
    }
    Codebook {
        flat,
        coarse,
        cells,
    }
}

/// The distinct blocks when there are at most `max` of them (sorted), else `None`.
fn distinct_blocks(x: &Vectors, n_blocks: usize, max: usize) -> Option<Vec<u8>> {
    let mut set = std::collections::BTreeSet::new();
    for i in 0..n_blocks {
        set.insert(x.get(i));
        if set.len() > max {
            return None;
        }
    }
    Some(set.into_iter().flatten().copied().collect())
}

/// `k` of `0..n` drawn without replacement (a seeded partial Fisher–Yates), in order.
fn draw(n: usize, k: usize, seed: u64) -> Vec<usize> {
    if k >= n {
        return (0..n).collect();
    }
    let mut rng = crate::rng::Rng::keyed(seed, 0x5651, 0);
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k {
        let j = i + (rng.next_u64() % (n - i) as u64) as usize;
        idx.swap(i, j);
    }
    let mut out = idx[..k].to_vec();
    out.sort_unstable();
    out
}

/// Lloyd's k-means over the vectors `members` of `x`: `k` centroids (bytes, rounded),
/// started from distinct members drawn by `seed`, and each member's centroid. Sums are
/// integers, so the result does not depend on how the work is split.
fn kmeans(
    x: &Vectors,
    members: &[u32],
    k: usize,
    iterations: u32,
    seed: u64,
) -> (Vec<u8>, Vec<u32>) {
    let len = x.len;
    let k = k.min(members.len()).max(1);
    // Start from k members (distinct positions; equal bytes just split a cluster).
    let start = draw(members.len(), k, seed);
    let mut cent: Vec<u8> = start
        .iter()
        .flat_map(|&i| x.get(members[i] as usize).iter().copied())
        .collect();
    let mut assign = vec![0u32; members.len()];
    for _ in 0..iterations {
        let search = Search::flat(&cent, len);
        assign
            .par_iter_mut()
            .zip(members.par_iter())
            .with_min_len(64)
            .for_each(|(a, &m)| *a = search.nearest_exhaustive(x.get(m as usize)) as u32);
        // New centroids: integer sums in member order.
        let mut sum = vec![0u64; k * len];
        let mut count = vec![0u64; k];
        for (&a, &m) in assign.iter().zip(members) {
            let a = a as usize;
            count[a] += 1;
            for (s, &b) in sum[a * len..(a + 1) * len]
                .iter_mut()
                .zip(x.get(m as usize))
            {
                *s += u64::from(b);
            }
        }
        let mut moved = false;
        for j in 0..k {
            if count[j] == 0 {
                continue; // an empty cluster keeps its centroid
            }
            for d in 0..len {
                let c = ((sum[j * len + d] + count[j] / 2) / count[j]) as u8;
                moved |= cent[j * len + d] != c;
                cent[j * len + d] = c;
            }
        }
        if !moved {
            break;
        }
    }
    (cent, assign)
}

/// Nearest-codeword search over byte vectors, by squared distance (ties: lowest index).
struct Search {
    len: usize,
    /// The codewords as f32 and their squared norms.
    f: Vec<f32>,
    norm: Vec<f32>,
    /// Two-level codebooks: the coarse centroids (as f32, with norms) and their cells.
    coarse: Vec<f32>,
    coarse_norm: Vec<f32>,
    cells: Vec<std::ops::Range<usize>>,
}

impl Search {
    fn flat(flat: &[u8], len: usize) -> Self {
        let (f, norm) = floats(flat, len);
        Search {
            len,
            f,
            norm,
            coarse: Vec::new(),
            coarse_norm: Vec::new(),
            cells: Vec::new(),
        }
    }
    fn new(cb: &Codebook, len: usize) -> Self {
        let mut s = Search::flat(&cb.flat, len);
        if !cb.coarse.is_empty() && cb.flat.len() / len > FULL_SEARCH {
            let (c, n) = floats(&cb.coarse, len);
            s.coarse = c;
            s.coarse_norm = n;
            s.cells = cb.cells.clone();
        }
        s
    }

    /// The nearest codeword: through the two nearest coarse cells when two-level, else
    /// every codeword.
    fn nearest(&self, x: &[u8]) -> usize {
        if self.cells.is_empty() {
            return self.nearest_exhaustive(x);
        }
        let xf: Vec<f32> = x.iter().map(|&b| f32::from(b)).collect();
        let (mut c0, mut c1) = ((f32::INFINITY, 0), (f32::INFINITY, 0));
        for j in 0..self.coarse_norm.len() {
            let d = self.coarse_norm[j]
                - 2.0 * dot(&xf, &self.coarse[j * self.len..(j + 1) * self.len]);
            if d < c0.0 {
                c1 = c0;
                c0 = (d, j);
            } else if d < c1.0 {
                c1 = (d, j);
            }
        }
        let mut best = (f32::INFINITY, usize::MAX);
        let mut cells = [c0.1, c1.1];
        cells.sort_unstable();
        for j in cells.into_iter().take(self.coarse_norm.len().min(2)) {
            for i in self.cells[j].clone() {
                let d = self.norm[i] - 2.0 * dot(&xf, &self.f[i * self.len..(i + 1) * self.len]);
                if d < best.0 {
                    best = (d, i);
                }
            }
            if self.coarse_norm.len() == 1 {
                break;
            }
        }
        best.1
    }

    /// The nearest of every codeword.
    fn nearest_exhaustive(&self, x: &[u8]) -> usize {
        let xf: Vec<f32> = x.iter().map(|&b| f32::from(b)).collect();
        let mut best = (f32::INFINITY, 0);
        for (i, n) in self.norm.iter().enumerate() {
            let d = n - 2.0 * dot(&xf, &self.f[i * self.len..(i + 1) * self.len]);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }
}

fn floats(flat: &[u8], len: usize) -> (Vec<f32>, Vec<f32>) {
    let f: Vec<f32> = flat.iter().map(|&b| f32::from(b)).collect();
    let norm = f.chunks_exact(len).map(|c| dot(c, c)).collect();
    (f, norm)
}

/// Dot product in eight lanes (vectorises; the order of the sum is fixed).
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut s = acc.iter().sum::<f32>();
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise_slab(c: Counts, seed: u64) -> Vec<[u8; 4]> {
        let mut rng = crate::rng::Rng::keyed(seed, 1, 2);
        (0..c.len())
            .map(|_| {
                let x = (rng.next_f32() * 255.0) as u8;
                [x, x / 2, 255 - x, 255]
            })
            .collect()
    }

    #[test]
    fn fast_division_is_exact() {
        for d in [
            1u32,
            2,
            3,
            7,
            16,
            100,
            255,
            4096,
            65535,
            1 << 20,
            123_456_789,
        ] {
            let f = FastDiv::new(d);
            let mut rng = crate::rng::Rng::keyed(d as u64, 0, 0);
            for n in (0..2000u32)
                .chain((0..2000).map(|_| rng.next_u64() as u32))
                .chain([u32::MAX - 1])
            {
                assert_eq!(f.divmod(n), (n / d, n % d), "{n} / {d}");
            }
        }
    }

    #[test]
    fn a_constant_slab_is_one_codeword_and_decodes_exactly() {
        let c = Counts::new(9, 7, 3, 5);
        let samples = vec![[10, 200, 30, 255]; c.len()];
        let vq = VqSlab::encode(c, &samples, &VqParams::default()).unwrap();
        assert_eq!(vq.codewords(), 1);
        assert_eq!(vq.decode(), samples);
        assert_eq!(vq.psnr, f32::INFINITY);
        assert!(vq.indices().iter().all(|&i| i == 0));
    }

    #[test]
    fn few_distinct_blocks_are_coded_exactly_and_random_access_agrees_with_decode() {
        // Odd counts: the border blocks are padded.
        let c = Counts::new(11, 6, 5, 3);
        let samples: Vec<[u8; 4]> = (0..c.len())
            .map(|i| {
                if (i / 7) % 3 == 0 {
                    [255, 0, 0, 255]
                } else {
                    [0, 0, 255, 128]
                }
            })
            .collect();
        let p = VqParams {
            codebook: 4096,
            ..Default::default()
        };
        let vq = VqSlab::encode(c, &samples, &p).unwrap();
        let dec = vq.decode();
        assert_eq!(dec, samples);
        for (i, s) in samples.iter().enumerate() {
            assert_eq!(vq.get(i), *s);
        }
    }

    #[test]
    fn noise_quantises_near_the_block_mean_and_more_codewords_do_better() {
        let c = Counts::new(16, 16, 4, 4);
        let samples = noise_slab(c, 3);
        let run = |n: u32| {
            let p = VqParams {
                codebook: n,
                ..Default::default()
            };
            VqSlab::encode(c, &samples, &p).unwrap()
        };
        let (small, big) = (run(16), run(512));
        assert!(
            small.psnr.is_finite() && big.psnr > small.psnr + 1.0,
            "{} {}",
            small.psnr,
            big.psnr
        );
        assert_eq!(psnr(&samples, &big.decode()), big.psnr);
        // Uniform noise over 256 codes: PSNR of the mean ≈ 10 log10(255² / (255²/12)) ·
        // (plus what codewords explain) — at least that of coding every block by its mean.
        assert!(small.psnr > 10.0, "{}", small.psnr);
        // Deterministic on one thread and on two.
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| run(512));
        assert_eq!(one, big);
    }

    #[test]
    fn pure_parallax_is_coded_exactly_once_aligned() {
        // Every camera sees one image of 40 grey levels moved by its own parallax: a
        // block of 2×2 cameras at one (u, v) then holds 4 copies of one sample once the
        // cameras are aligned (≤ 40 distinct blocks: exact), and 4 unrelated samples
        // before (far more distinct blocks than 64 codewords).
        let c = Counts::new(20, 12, 4, 6);
        let grey = |u: u32, v: u32| ((u * 7 + v * 11 + (u * v) % 5) % 40 * 6) as u8;
        let mut samples = Vec::with_capacity(c.len());
        for t in 0..c.nt {
            for s in 0..c.ns {
                for v in 0..c.nv {
                    for u in 0..c.nu {
                        let g = grey((u + 3 * s + t) % c.nu, (v + 2 * t) % c.nv);
                        samples.push([g, g / 2, 255 - g, 255]);
                    }
                }
            }
        }
        let p = VqParams {
            codebook: 64,
            block: [1, 1, 2, 2],
            ..Default::default()
        };
        let plain = VqSlab::encode(c, &samples, &p).unwrap();
        let aligned = VqSlab::encode(c, &samples, &VqParams { align: true, ..p }).unwrap();
        assert!(aligned.is_aligned() && !plain.is_aligned());
        assert!(plain.psnr.is_finite(), "{}", plain.psnr);
        assert_eq!(aligned.psnr, f32::INFINITY);
        assert_eq!(aligned.decode(), samples);
        for (i, x) in samples.iter().enumerate() {
            assert_eq!(aligned.get(i), *x, "sample {i}");
        }
        // Deterministic on one thread and on two.
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| VqSlab::encode(c, &samples, &VqParams { align: true, ..p }).unwrap());
        assert_eq!(one, aligned);
    }

    #[test]
    fn the_two_level_search_finds_nearly_the_exhaustive_codeword() {
        let c = Counts::new(64, 64, 4, 4);
        let samples = noise_slab(c, 5);
        let p = VqParams {
            codebook: 1024,
            iterations: 4,
            ..Default::default()
        };
        let vq = VqSlab::encode(c, &samples, &p).unwrap();
        assert!(vq.codewords() > FULL_SEARCH);
        // Exhaustive encoding over the same codebook is the bound the fast search nears.
        let data = gather_blocks(c, &samples, p.block, vq.blocks(), &[]);
        let x = Vectors {
            data: &data,
            len: vq.dim() * 4,
        };
        let cb: Vec<u8> = vq.codebook().iter().flatten().copied().collect();
        let search = Search::flat(&cb, x.len);
        let n = data.len() / x.len;
        let exact: Vec<u16> = (0..n)
            .map(|i| search.nearest_exhaustive(x.get(i)) as u16)
            .collect();
        let full = VqSlab::from_parts(c, p.block, vq.codebook().to_vec(), exact, 0.0, "t").unwrap();
        let best = psnr(&samples, &full.decode());
        assert!(
            vq.psnr > best - 0.5,
            "two-level {} vs exhaustive {best}",
            vq.psnr
        );
    }

    #[test]
    fn bad_parts_are_refused_by_name() {
        let c = Counts::new(4, 4, 2, 2);
        let cb = vec![[0u8; 4]; 16 * 2];
        let e = VqSlab::from_parts(
            c,
            [2, 2, 2, 2],
            cb.clone(),
            vec![0, 1, 2, 0],
            0.0,
            "slab[0]",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("slab[0]") && e.contains("index 2") && e.contains("out of range"),
            "{e}"
        );
        let e = VqSlab::from_parts(c, [2, 2, 2, 2], cb.clone(), vec![0; 3], 0.0, "slab[0]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 indices"), "{e}");
        let e = VqSlab::from_parts(c, [3, 2, 2, 2], cb, vec![0; 4], 0.0, "slab[0]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("block"), "{e}");
        assert!(VqParams {
            codebook: 0,
            ..Default::default()
        }
        .check()
        .is_err());
        assert!(VqParams {
            codebook: 70000,
            ..Default::default()
        }
        .check()
        .is_err());
    }
}
