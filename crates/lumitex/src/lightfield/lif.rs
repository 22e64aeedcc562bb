//! Stanford lightpack `.lif` files (Levoy & Hanrahan 1996), read and write, with VQ
//! decoding. Reference: `docs/lif-format.md` in this repository.
//!
//! **Naming.** lightpack calls *uv* the camera plane and *st* the image (focal) plane,
//! the opposite of the thesis and of lumitex. This module maps them explicitly:
//! lif `geometry_uv`/`samples_uv` ↔ lumitex ST (cameras), lif `geometry_st`/`samples_st`
//! ↔ lumitex UV (pixels).
//!
//! **Sample order** (the sources are silent; lumitex's choice, used by reader and writer):
//! camera images in lif-u-outer, lif-v-inner order (as the known VQ writer orders its
//! index blocks), each image row-major: rows of lif t, lif s fastest. VQ index blocks:
//! block = (u/tu)·(nv/tv) + v/tv; inside a block the st tiles row-major,
//! (t/tt)·(ns/ts) + s/ts; inside a codebook tile ((du·tv + dv)·tt + dt)·ts + ds.

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;

use super::slab::{Counts, LightField, Plane, Slab, SlabGeometry};
use crate::error::{Error, Limits, Result};
use crate::output::write_atomic;

/// Largest ASCII header accepted.
pub const MAX_HEADER: usize = 16 << 20;

/// A header token as an error quotes it: whole up to 64 characters, else its start and
/// its length (a hostile file's megabyte-long token is not echoed to the terminal).
fn shown(token: &str) -> String {
    const KEEP: usize = 64;
    match token.char_indices().nth(KEEP) {
        None => token.to_string(),
        Some((cut, _)) => format!("{}… ({} bytes)", &token[..cut], token.len()),
    }
}

#[derive(Clone, Debug, Default)]
struct Channel {
    kind: String,
    offset: Option<u64>,
    size: Option<u64>,
}

#[derive(Clone, Debug, Default)]
struct SlabSeg {
    id: String,
    vq: Option<String>,
    format: Option<String>,
    channel: Option<Channel>,
    samples_uv: Option<[u64; 2]>,
    samples_st: Option<[u64; 2]>,
    geometry_uv: Option<[f64; 24]>,
    geometry_st: Option<[f64; 24]>,
}

#[derive(Clone, Debug, Default)]
struct VqSeg {
    format: Option<String>,
    channel: Option<Channel>,
    tiles: Option<u64>,
    tilesize: Option<[u64; 4]>,
}

struct Tokens<'a> {
    toks: Vec<(&'a str, usize)>,
    pos: usize,
    file: &'a Path,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, file: &'a Path) -> Self {
        let mut toks = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("");
            for t in line.split_whitespace() {
                toks.push((t, ln + 1));
            }
        }
        Tokens { toks, pos: 0, file }
    }
    fn line(&self) -> usize {
        self.toks
            .get(self.pos.min(self.toks.len().saturating_sub(1)))
            .map_or(0, |t| t.1)
    }
    fn err(&self, field: &str, msg: impl Into<String>) -> Error {
        Error::format(
            self.file,
            format!("header line {}: {field}", self.line()),
            msg,
        )
    }
    fn next(&mut self, field: &str) -> Result<&'a str> {
        let t = self
            .toks
            .get(self.pos)
            .ok_or_else(|| self.err(field, "header ends before `endheader`"))?;
        self.pos += 1;
        Ok(t.0)
    }
    fn num<T: std::str::FromStr>(&mut self, field: &str) -> Result<T> {
        let t = self.next(field)?;
        t.parse().map_err(|_| {
            self.pos -= 1;
            self.err(field, format!("'{}' is not a valid number", shown(t)))
        })
    }
    fn channel(&mut self, kind: &str) -> Result<Channel> {
        let mut ch = Channel {
            kind: kind.to_string(),
            ..Default::default()
        };
        loop {
            match self.next("bgnchannel")? {
                "endchannel" => return Ok(ch),
                "type" => ch.kind = self.next("type")?.to_string(),
                "offset" => ch.offset = Some(self.num("offset")?),
                "size" => ch.size = Some(self.num("size")?),
                other => {
                    return Err(
                        self.err("bgnchannel", format!("unknown keyword '{}'", shown(other)))
                    )
                }
            }
        }
    }
    fn geometry(&mut self, field: &str) -> Result<[f64; 24]> {
        let mut g = [0.0; 24];
        for x in g.iter_mut() {
            let v: f64 = self.num(field)?;
            *x = v;
            if !v.is_finite() {
                return Err(self.err(field, "is not finite"));
            }
        }
        Ok(g)
    }
}

/// Turns 4 lif vertices `x y z w s t` into a parallelogram.
fn plane_from_vertices(file: &Path, field: &str, g: &[f64; 24]) -> Result<Plane> {
    let verts: Vec<([f64; 4], [f64; 2])> = g
        .chunks(6)
        .map(|v| ([v[0], v[1], v[2], v[3]], [v[4], v[5]]))
        .collect();
    let at_inf = verts[0].0[3] == 0.0;
    if verts.iter().any(|v| (v.0[3] == 0.0) != at_inf) {
        return Err(Error::format(
            file,
            field,
            "vertices mix w = 0 (at infinity) and w ≠ 0",
        ));
    }
    let pos = |v: &[f64; 4]| -> Vec3 {
        let w = if at_inf { 1.0 } else { v[3] };
        Vec3::new((v[0] / w) as f32, (v[1] / w) as f32, (v[2] / w) as f32)
    };
    let find = |s: f64, t: f64| -> Result<Vec3> {
        verts
            .iter()
            .find(|v| (v.1[0] - s).abs() < 1e-6 && (v.1[1] - t).abs() < 1e-6)
            .map(|v| pos(&v.0))
            .ok_or_else(|| {
                Error::format(
                    file,
                    field,
                    format!("no vertex maps to plane coordinates ({s}, {t})"),
                )
            })
    };
    let (o, a, b, ab) = (
        find(0.0, 0.0)?,
        find(1.0, 0.0)?,
        find(0.0, 1.0)?,
        find(1.0, 1.0)?,
    );
    let plane = Plane {
        origin: o,
        edge_a: a - o,
        edge_b: b - o,
        kind: if at_inf {
            crate::lightfield::PlaneKind::AtInfinity
        } else {
            crate::lightfield::PlaneKind::Finite
        },
    };
    let scale = (a - o).length().max((b - o).length()).max(1e-30);
    if (plane.point(1.0, 1.0) - ab).length() > 1e-4 * scale {
        return Err(Error::format(
            file,
            field,
            "the 4 vertices are not a parallelogram (lumitex supports parallelogram planes only)",
        ));
    }
    plane.validate(file, field)?;
    Ok(plane)
}

fn channel_bytes(kind: &str) -> Option<usize> {
    match kind {
        "int8x3" => Some(3),
        "int8x4" => Some(4),
        "int16" => Some(2),
        _ => None,
    }
}

/// Parses a `.lif` image held in memory.
pub fn decode_lif(file: &Path, data: &[u8]) -> Result<LightField> {
    decode_lif_with(file, data, &Limits::default())
}

pub fn decode_lif_with(file: &Path, data: &[u8], limits: &Limits) -> Result<LightField> {
    decode_lif_codecs(file, data, limits).map(|(lf, _)| lf)
}

/// [`decode_lif_with`], also naming each slab's compression as stored: `none`, or
/// `vq (lightpack: N codebook entries of UxVxSxT)` (what `lumitex info` reports).
pub fn decode_lif_codecs(
    file: &Path,
    data: &[u8],
    limits: &Limits,
) -> Result<(LightField, Vec<String>)> {
    let nul = data
        .iter()
        .take(MAX_HEADER + 1)
        .position(|&b| b == 0)
        .ok_or_else(|| {
            Error::format(
                file,
                "header",
                format!("no NUL byte ending the ASCII header within {MAX_HEADER} bytes"),
            )
        })?;
    let text = std::str::from_utf8(&data[..nul])
        .map_err(|_| Error::format(file, "header", "is not ASCII text"))?;
    let body = &data[nul + 1..];
    let mut tk = Tokens::new(text, file);
    if tk.next("magic")? != "LIF1.0" {
        return Err(Error::format(
            file,
            "magic",
            "not a .lif file (first token is not LIF1.0)",
        ));
    }
    let mut slabs: Vec<SlabSeg> = Vec::new();
    let mut vqs: HashMap<String, VqSeg> = HashMap::new();
    let mut datasize: Option<u64> = None;
    loop {
        match tk.next("header")? {
            "endheader" => break,
            "datasize" => datasize = Some(tk.num("datasize")?),
            "bgnlightfield" => {
                tk.next("bgnlightfield")?;
            }
            "endlightfield" => {}
            "slabs" => {
                let n: u64 = tk.num("slabs")?;
                if n > limits.max_slabs as u64 {
                    return Err(Error::limit(
                        file,
                        "slabs",
                        n as u128,
                        limits.max_slabs as u128,
                    ));
                }
            }
            "bgnsegment" => {
                let kind = tk.next("bgnsegment")?;
                let id = tk.next("bgnsegment id")?.to_string();
                match kind {
                    "slab" => {
                        let mut s = SlabSeg {
                            id,
                            ..Default::default()
                        };
                        loop {
                            match tk.next("slab segment")? {
                                "endsegment" => break,
                                "compression" => match tk.next("compression")? {
                                    "none" => s.vq = None,
                                    "vq" => s.vq = Some(tk.next("compression vq id")?.to_string()),
                                    o => {
                                        return Err(tk.err(
                                            "compression",
                                            format!("'{}' is not none or vq", shown(o)),
                                        ))
                                    }
                                },
                                "format" => s.format = Some(tk.next("format")?.to_string()),
                                "bgnchannel" => {
                                    let k = tk.next("bgnchannel")?;
                                    s.channel = Some(tk.channel(k)?)
                                }
                                "samples_uv" => {
                                    s.samples_uv =
                                        Some([tk.num("samples_uv")?, tk.num("samples_uv")?])
                                }
                                "samples_st" => {
                                    s.samples_st =
                                        Some([tk.num("samples_st")?, tk.num("samples_st")?])
                                }
                                "geometry_uv" => s.geometry_uv = Some(tk.geometry("geometry_uv")?),
                                "geometry_st" => s.geometry_st = Some(tk.geometry("geometry_st")?),
                                o => {
                                    return Err(tk.err(
                                        "slab segment",
                                        format!("unknown keyword '{}'", shown(o)),
                                    ))
                                }
                            }
                        }
                        if slabs.len() >= limits.max_slabs as usize {
                            return Err(Error::limit(
                                file,
                                "slab segments",
                                slabs.len() as u128 + 1,
                                limits.max_slabs as u128,
                            ));
                        }
                        slabs.push(s);
                    }
                    "vq" => {
                        let mut v = VqSeg::default();
                        loop {
                            match tk.next("vq segment")? {
                                "endsegment" => break,
                                "format" => v.format = Some(tk.next("format")?.to_string()),
                                "bgnchannel" => {
                                    let k = tk.next("bgnchannel")?;
                                    v.channel = Some(tk.channel(k)?)
                                }
                                "tiles" => v.tiles = Some(tk.num("tiles")?),
                                "tilesize" => {
                                    v.tilesize = Some([
                                        tk.num("tilesize")?,
                                        tk.num("tilesize")?,
                                        tk.num("tilesize")?,
                                        tk.num("tilesize")?,
                                    ])
                                }
                                o => {
                                    return Err(tk.err(
                                        "vq segment",
                                        format!("unknown keyword '{}'", shown(o)),
                                    ))
                                }
                            }
                        }
                        vqs.insert(id, v);
                    }
                    o => {
                        return Err(tk.err(
                            "bgnsegment",
                            format!("unknown segment kind '{}' (expected slab or vq)", shown(o)),
                        ))
                    }
                }
            }
            o => return Err(tk.err("header", format!("unknown keyword '{}'", shown(o)))),
        }
    }
    if let Some(ds) = datasize {
        if ds > body.len() as u64 {
            return Err(Error::format(
                file,
                "datasize",
                format!("header says {ds} bytes of data, file has {}", body.len()),
            ));
        }
    }
    if slabs.is_empty() {
        return Err(Error::format(
            file,
            "bgnsegment slab",
            "the file has no slab segment",
        ));
    }
    let mut out = Vec::new();
    let mut codecs = Vec::new();
    for seg in &slabs {
        out.push(decode_slab(file, seg, &vqs, body, limits)?);
        codecs.push(match seg.vq.as_ref().and_then(|id| vqs.get(id)) {
            None => "none".to_string(),
            Some(v) => {
                let [a, b, c, d] = v.tilesize.unwrap_or([0; 4]);
                format!(
                    "vq (lightpack: {} codebook entries of {a}x{b}x{c}x{d})",
                    v.tiles.unwrap_or(0)
                )
            }
        });
    }
    Ok((LightField::new(out), codecs))
}

fn region<'a>(
    file: &Path,
    field: &str,
    body: &'a [u8],
    ch: &Channel,
    want: u64,
) -> Result<&'a [u8]> {
    let off = ch
        .offset
        .ok_or_else(|| Error::format(file, format!("{field}.offset"), "missing"))?;
    let size = ch.size.unwrap_or(want);
    if size != want {
        return Err(Error::format(
            file,
            format!("{field}.size"),
            format!("{size} bytes, but the counts need {want}"),
        ));
    }
    let end = off
        .checked_add(size)
        .filter(|&e| e <= body.len() as u64)
        .ok_or_else(|| {
            Error::format(
                file,
                format!("{field}.offset"),
                format!(
                    "{off}+{size} lies past the end of the data ({} bytes)",
                    body.len()
                ),
            )
        })?;
    Ok(&body[off as usize..end as usize])
}

fn decode_slab(
    file: &Path,
    seg: &SlabSeg,
    vqs: &HashMap<String, VqSeg>,
    body: &[u8],
    limits: &Limits,
) -> Result<Slab> {
    let f = |name: &str| format!("slab {}.{name}", seg.id);
    let cams = seg
        .samples_uv
        .ok_or_else(|| Error::format(file, f("samples_uv"), "missing"))?;
    let pix = seg
        .samples_st
        .ok_or_else(|| Error::format(file, f("samples_st"), "missing"))?;
    // lif uv = cameras = lumitex ST; lif st = pixels = lumitex UV.
    let raw = [pix[0], pix[1], cams[0], cams[1]];
    limits.check_counts(file, &format!("slab {}", seg.id), raw)?;
    let counts = Counts::new(raw[0] as u32, raw[1] as u32, raw[2] as u32, raw[3] as u32);
    let g_cam = seg
        .geometry_uv
        .ok_or_else(|| Error::format(file, f("geometry_uv"), "missing"))?;
    let g_pix = seg
        .geometry_st
        .ok_or_else(|| Error::format(file, f("geometry_st"), "missing"))?;
    let geometry = SlabGeometry {
        uv: plane_from_vertices(file, &f("geometry_st"), &g_pix)?,
        st: plane_from_vertices(file, &f("geometry_uv"), &g_cam)?,
    };
    geometry.validate(file, &format!("slab {}", seg.id))?;
    let ch = seg
        .channel
        .as_ref()
        .ok_or_else(|| Error::format(file, f("bgnchannel"), "missing"))?;
    let (ns, nt, nu, nv) = (
        counts.ns as usize,
        counts.nt as usize,
        counts.nu as usize,
        counts.nv as usize,
    );
    let mut samples = vec![[0u8; 4]; counts.len()];
    match &seg.vq {
        None => {
            let bpp = match (seg.format.as_deref(), ch.kind.as_str()) {
                (Some("rgb") | None, "int8x3") => 3,
                (Some("rgba") | None, "int8x4") => 4,
                (fmt, kind) => {
                    return Err(Error::format(file, f("format"), format!("format {fmt:?} with channel type '{}' is not a supported uncompressed layout (rgb/int8x3, rgba/int8x4)", shown(kind))))
                }
            };
            let want = counts.len() as u64 * bpp as u64;
            let data = region(file, &f("channel"), body, ch, want)?;
            // Camera images in lif (u outer, v inner) order = lumitex (s outer, t inner).
            for s in 0..ns {
                for t in 0..nt {
                    let src = &data[(s * nt + t) * nu * nv * bpp..][..nu * nv * bpp];
                    let dst = &mut samples[(t * ns + s) * nu * nv..][..nu * nv];
                    for (d, p) in dst.iter_mut().zip(src.chunks_exact(bpp)) {
                        *d = [p[0], p[1], p[2], if bpp == 4 { p[3] } else { 255 }];
                    }
                }
            }
        }
        Some(id) => {
            let vq = vqs.get(id).ok_or_else(|| {
                Error::format(
                    file,
                    f("compression"),
                    format!("names vq codebook {id}, which the file does not define"),
                )
            })?;
            let vf = |name: &str| format!("vq {id}.{name}");
            let [tu, tv, ts, tt] = vq
                .tilesize
                .ok_or_else(|| Error::format(file, vf("tilesize"), "missing"))?;
            // lif tile (tu, tv) over cameras = lumitex (ts, tt); (ts, tt) over pixels = lumitex (tu, tv).
            let (cs, ct, pu, pv) = (tu as usize, tv as usize, ts as usize, tt as usize);
            for (name, tsz, n) in [
                ("tilesize[0]", cs, ns),
                ("tilesize[1]", ct, nt),
                ("tilesize[2]", pu, nu),
                ("tilesize[3]", pv, nv),
            ] {
                if tsz == 0 || tsz > 64 || n % tsz != 0 {
                    return Err(Error::format(
                        file,
                        vf(name),
                        format!(
                            "tile size {tsz} must be in 1..=64 and divide the sample count {n}"
                        ),
                    ));
                }
            }
            let tiles = vq
                .tiles
                .ok_or_else(|| Error::format(file, vf("tiles"), "missing"))?;
            if tiles == 0 || tiles > 65_536 {
                return Err(Error::format(
                    file,
                    vf("tiles"),
                    format!("{tiles} codebook entries, must be 1..=65536"),
                ));
            }
            let vch = vq
                .channel
                .as_ref()
                .ok_or_else(|| Error::format(file, vf("bgnchannel"), "missing"))?;
            let bpp = channel_bytes(&vch.kind)
                .filter(|&b| b != 2)
                .ok_or_else(|| {
                    Error::format(
                        file,
                        vf("type"),
                        format!("'{}' is not int8x3 or int8x4", shown(&vch.kind)),
                    )
                })?;
            let tile_len = cs * ct * pu * pv;
            let book = region(
                file,
                &vf("channel"),
                body,
                vch,
                tiles * (tile_len * bpp) as u64,
            )?;
            if ch.kind != "int16" {
                return Err(Error::format(
                    file,
                    f("type"),
                    format!("VQ index channel is '{}', expected int16", shown(&ch.kind)),
                ));
            }
            let n_tiles = counts.len() / tile_len;
            let idx = region(file, &f("channel"), body, ch, n_tiles as u64 * 2)?;
            let (bs, bt, bu, bv) = (ns / cs, nt / ct, nu / pu, nv / pv);
            for cam_s in 0..bs {
                for cam_t in 0..bt {
                    let block = cam_s * bt + cam_t;
                    for pt in 0..bv {
                        for ps in 0..bu {
                            let k = block * bu * bv + pt * bu + ps;
                            let code = u16::from_le_bytes([idx[2 * k], idx[2 * k + 1]]) as u64;
                            if code >= tiles {
                                return Err(Error::format(file, f("index"), format!("index {code} at tile {k} is past the {tiles} codebook entries")));
                            }
                            let tile = &book[code as usize * tile_len * bpp..][..tile_len * bpp];
                            for du in 0..cs {
                                for dv in 0..ct {
                                    for dt in 0..pv {
                                        for ds in 0..pu {
                                            let e = ((du * ct + dv) * pv + dt) * pu + ds;
                                            let p = &tile[e * bpp..][..bpp];
                                            let (s, t) = (cam_s * cs + du, cam_t * ct + dv);
                                            let (u, v) = (ps * pu + ds, pt * pv + dt);
                                            samples[((t * ns + s) * nv + v) * nu + u] = [
                                                p[0],
                                                p[1],
                                                p[2],
                                                if bpp == 4 { p[3] } else { 255 },
                                            ];
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    Slab::from_samples(geometry, counts, samples)
}

fn vertices(p: &Plane) -> String {
    let w = if p.at_infinity() { 0 } else { 1 };
    [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
        .iter()
        .map(|&(a, b)| {
            let x = p.point(a, b);
            format!("    {:e} {:e} {:e} {w} {a} {b}\n", x.x, x.y, x.z)
        })
        .collect()
}

/// Encodes a light field as an uncompressed RGBA `.lif` (one slab segment per slab).
pub fn encode_lif(field: &LightField) -> Vec<u8> {
    let total: usize = field.slabs.iter().map(|s| s.counts().len() * 4).sum();
    let mut h = String::from("LIF1.0\n# written by lumitex: lif uv = camera plane (lumitex ST), lif st = image plane (lumitex UV)\n");
    h += &format!(
        "datasize {total}\nbgnlightfield 1\nslabs {}\n",
        field.slabs.len()
    );
    let mut off = 0usize;
    for (k, slab) in field.slabs.iter().enumerate() {
        let c = slab.counts();
        let size = c.len() * 4;
        h += &format!(
            "bgnsegment slab {k}\n  compression none\n  format rgba\n  bgnchannel rgba\n    type int8x4\n    offset {off}\n    size {size}\n  endchannel\n  samples_uv {} {}\n  samples_st {} {}\n  geometry_uv\n{}  geometry_st\n{}endsegment\n",
            c.ns, c.nt, c.nu, c.nv,
            vertices(&slab.geometry.st),
            vertices(&slab.geometry.uv)
        );
        off += size;
    }
    h += "endlightfield\nendheader\n";
    let mut out = h.into_bytes();
    out.push(0);
    for slab in &field.slabs {
        let c = slab.counts();
        for s in 0..c.ns {
            for t in 0..c.nt {
                out.extend_from_slice(slab.st_image(s, t).as_flattened());
            }
        }
    }
    out
}

/// Encodes a light field of VQ slabs ([`Slab::vq`]) as a VQ-compressed `.lif`: per slab a
/// `vq` segment (the codebook, `int8x4` tiles) and a slab segment with an `int16` index
/// channel, in the sample order `docs/lif-format.md` gives (the reader's). Each block side
/// must divide its sample count (lightpack has no padded border tiles).
pub fn encode_lif_vq(field: &LightField) -> Result<Vec<u8>> {
    let mut h = String::from("LIF1.0\n# written by lumitex: lif uv = camera plane (lumitex ST), lif st = image plane (lumitex UV)\n");
    let mut body: Vec<u8> = Vec::new();
    let mut segs = String::new();
    for (k, slab) in field.slabs.iter().enumerate() {
        let vq = slab.vq().ok_or_else(|| {
            Error::param(
                format!("slab[{k}]"),
                "is not vector-quantised (compress it first)",
            )
        })?;
        if vq.is_aligned() {
            return Err(Error::param(
                format!("slab[{k}]"),
                "is aligned VQ (avq), which a .lif cannot hold: lightpack's VQ has no camera shifts",
            ));
        }
        let c = slab.counts();
        let [ku, kv, ks, kt] = vq.block();
        if let Some((name, n, b)) = [
            ("nu", c.nu, ku),
            ("nv", c.nv, kv),
            ("ns", c.ns, ks),
            ("nt", c.nt, kt),
        ]
        .into_iter()
        .find(|&(_, n, b)| n % b != 0)
        {
            return Err(Error::param(
                format!("slab[{k}].{name}"),
                format!("{n} samples are not whole blocks of {b}: a .lif has no padded tiles"),
            ));
        }
        // The codebook: each lumitex codeword ([t][s][v][u]) as a lif tile ([s][t][v][u]).
        let dim = vq.dim();
        let book_off = body.len();
        for w in vq.codebook().chunks_exact(dim) {
            for s in 0..ks {
                for t in 0..kt {
                    for v in 0..kv {
                        for u in 0..ku {
                            let o = ((t * ks + s) * kv + v) * ku + u;
                            body.extend_from_slice(&w[o as usize]);
                        }
                    }
                }
            }
        }
        let book_size = body.len() - book_off;
        // The indices: camera blocks s-outer, t-inner; pixel blocks rows of u.
        let [bu, bv, bs, bt] = vq.blocks();
        let idx_off = body.len();
        for js in 0..bs {
            for jt in 0..bt {
                for iv in 0..bv {
                    for iu in 0..bu {
                        let b = ((jt * bs + js) * bv + iv) * bu + iu;
                        body.extend_from_slice(&vq.indices()[b as usize].to_le_bytes());
                    }
                }
            }
        }
        let idx_size = body.len() - idx_off;
        segs += &format!(
            "bgnsegment vq {k}\n  format rgba\n  bgnchannel rgba\n    type int8x4\n    offset {book_off}\n    size {book_size}\n  endchannel\n  tiles {}\n  tilesize {ks} {kt} {ku} {kv}\nendsegment\n",
            vq.codewords()
        );
        segs += &format!(
            "bgnsegment slab {k}\n  compression vq {k}\n  format rgba\n  bgnchannel index\n    type int16\n    offset {idx_off}\n    size {idx_size}\n  endchannel\n  samples_uv {} {}\n  samples_st {} {}\n  geometry_uv\n{}  geometry_st\n{}endsegment\n",
            c.ns, c.nt, c.nu, c.nv,
            vertices(&slab.geometry.st),
            vertices(&slab.geometry.uv)
        );
    }
    h += &format!(
        "datasize {}\nbgnlightfield 1\nslabs {}\n{segs}endlightfield\nendheader\n",
        body.len(),
        field.slabs.len()
    );
    let mut out = h.into_bytes();
    out.push(0);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Writes a VQ-compressed `.lif` ([`encode_lif_vq`]), gzipped whole as lightpack stored
/// its files, atomically.
pub fn save_lif_vq(path: &Path, field: &LightField) -> Result<()> {
    refuse_hemisphere(path, field)?;
    let bytes = encode_lif_vq(field)?;
    write_atomic(path, |w| {
        let mut z = flate2::write::GzEncoder::new(w, flate2::Compression::best());
        std::io::Write::write_all(&mut z, &bytes)
            .and_then(|()| z.finish().map(|_| ()))
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// `data` gunzipped when it is a gzip stream (a lightpack-style `.lif`), at most `limit`
/// bytes; else as it is.
fn gunzipped<'a>(path: &Path, data: &'a [u8], limit: u64) -> Result<std::borrow::Cow<'a, [u8]>> {
    use std::io::Read;
    if !data.starts_with(&[0x1f, 0x8b]) {
        return Ok(std::borrow::Cow::Borrowed(data));
    }
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(data)
        .take(limit + 1)
        .read_to_end(&mut out)
        .map_err(|e| Error::format(path, "gzip", e.to_string()))?;
    if out.len() as u64 > limit {
        return Err(Error::limit(
            path,
            "gzip (inflated bytes)",
            u128::from(limit) + 1,
            limit.into(),
        ));
    }
    Ok(std::borrow::Cow::Owned(out))
}

/// Reads a `.lif` file.
pub fn load_lif(path: &Path) -> Result<LightField> {
    load_lif_codecs(path).map(|(lf, _)| lf)
}

/// [`load_lif`] with each slab's compression ([`decode_lif_codecs`]).
pub fn load_lif_codecs(path: &Path) -> Result<(LightField, Vec<String>)> {
    // A .lif holds its samples (raw or vector-quantised) in one read: no file larger
    // than a field's whole memory budget can be a field lumitex would load.
    let limit = Limits::default().max_field_bytes;
    let data = crate::input::read(path, "file size", limit)?;
    let data = gunzipped(path, &data, limit)?;
    decode_lif_codecs(path, &data, &Limits::default())
}

/// Writes a `.lif` file, atomically.
pub fn save_lif(path: &Path, field: &LightField) -> Result<()> {
    refuse_hemisphere(path, field)?;
    let bytes = encode_lif(field);
    write_atomic(path, |w| {
        w.write_all(&bytes)
            .map_err(|e| Error::io(path, "writing", e))
    })
}

/// A slab whose ST is a hemisphere has no `.lif` form: refused naming it.
fn refuse_hemisphere(path: &Path, field: &LightField) -> Result<()> {
    if let Some(k) = field
        .slabs
        .iter()
        .position(|s| s.geometry.st.kind == crate::lightfield::PlaneKind::Hemisphere)
    {
        return Err(Error::format(
            path,
            format!("slab[{k}].st"),
            "a hemisphere of directions (a light texture's default ST) has no .lif form: \
             lightpack's planes are parallelograms or planes at infinity; write .lfz, or \
             author with --st plane",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field() -> LightField {
        let g = SlabGeometry {
            uv: Plane::new(Vec3::new(-0.5, -0.5, 0.0), Vec3::X, Vec3::Y),
            st: Plane::new(Vec3::new(-1.0, -1.0, 2.0), Vec3::X * 2.0, Vec3::Y * 2.0),
        };
        let c = Counts::new(4, 2, 2, 4);
        let samples = (0..c.len())
            .map(|i| [i as u8, (i * 3) as u8, (i * 5) as u8, 200])
            .collect();
        LightField::new(vec![Slab::from_samples(g, c, samples).unwrap()])
    }

    #[test]
    fn round_trip_keeps_samples_and_geometry() {
        let lf = field();
        let back = decode_lif(Path::new("m.lif"), &encode_lif(&lf)).unwrap();
        assert_eq!(back.slabs[0].samples(), lf.slabs[0].samples());
        assert_eq!(back.slabs[0].counts(), lf.slabs[0].counts());
        let (a, b) = (back.slabs[0].geometry, lf.slabs[0].geometry);
        for (p, q) in [(a.uv, b.uv), (a.st, b.st)] {
            assert!((p.origin - q.origin).length() < 1e-6);
            assert!((p.edge_a - q.edge_a).length() < 1e-6);
            assert!((p.edge_b - q.edge_b).length() < 1e-6);
        }
    }

    #[test]
    fn header_names_swapped_planes() {
        let text = String::from_utf8_lossy(&encode_lif(&field())).to_string();
        // 2x4 cameras (lumitex ST) appear as lif samples_uv; 4x2 pixels as samples_st.
        assert!(text.contains("samples_uv 2 4"), "{text}");
        assert!(text.contains("samples_st 4 2"));
        // lif geometry_uv is the camera plane at z = 2.
        let cam = text
            .split("geometry_uv")
            .nth(1)
            .unwrap()
            .lines()
            .nth(1)
            .unwrap();
        assert!(
            cam.split_whitespace().nth(2).unwrap().starts_with("2e0"),
            "{cam}"
        );
    }

    #[test]
    fn comments_and_unknown_keywords() {
        let mut bytes = encode_lif(&field());
        let text = String::from_utf8_lossy(&bytes).replace("datasize", "# a comment\ndatasize");
        let nul = bytes.iter().position(|&b| b == 0).unwrap();
        let mut b2 = text.as_bytes()[..text.find('\0').unwrap()].to_vec();
        b2.extend_from_slice(&bytes[nul..]);
        assert!(decode_lif(Path::new("c.lif"), &b2).is_ok());
        let bad = String::from_utf8_lossy(&bytes).replace("format rgba", "format rgba frobnicate");
        bytes = bad.into_bytes();
        let e = decode_lif(Path::new("bad.lif"), &bytes)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.lif") && e.contains("frobnicate") && e.contains("line"),
            "{e}"
        );
    }
}
