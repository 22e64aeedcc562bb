//! Vector-quantised light fields (Levoy & Hanrahan 1996, §4): round trips through `.lfz`,
//! rendering straight from the codebook, and files that lie.

use lumitex::author::request::{author, AuthorRequest, PatchKind};
use lumitex::glam::{Vec3, Vec4};
use lumitex::lightfield::container::{decode_lfz, encode_lfz, LfzFile};
use lumitex::lightfield::vq::{self, VqParams};
use lumitex::lightfield::{
    render_view, Camera, Counts, Filter, LightField, Slab, Viewer, WriteOptions,
};
use std::path::Path;

fn fur(res: Counts) -> LightField {
    let mut r = AuthorRequest::new(PatchKind::named("fur").unwrap());
    r.counts = res;
    r.spp = 1;
    author(&r, None).unwrap()
}

fn params(codebook: u32) -> VqParams {
    VqParams {
        codebook,
        ..Default::default()
    }
}

fn aligned(codebook: u32) -> VqParams {
    VqParams {
        align: true,
        ..params(codebook)
    }
}

#[test]
fn fur_through_vq_and_lfz_keeps_its_psnr_and_reads_back_as_stored() {
    let lf = fur(Counts::new(32, 32, 8, 8));
    let (q, report) = vq::compress(&lf, &params(1024)).unwrap();
    // 64k samples in 4096 blocks, 1024 codewords: measured 25.9 dB (one ray per sample:
    // noisier than the default 2×2); the floor is set a little under it. Fur is detail at the sample scale: its PSNR is far below a smooth
    // scene's.
    assert!(report.psnr > 24.5 && report.psnr < 60.0, "{}", report.psnr);
    let decoded = q.slabs[0].vq().unwrap().decode();
    assert_eq!(vq::psnr(lf.slabs[0].samples(), &decoded), report.psnr);
    let bytes = encode_lfz(&q, &WriteOptions::default()).unwrap();
    let back = decode_lfz(Path::new("mem.lfz"), &bytes).unwrap();
    let slab = &back.slabs[0];
    assert!(
        slab.vq().is_some(),
        "a VQ slab loads quantised, not inflated"
    );
    assert_eq!(slab.vq(), q.slabs[0].vq());
    assert_eq!(slab.vq().unwrap().psnr, report.psnr);
    let kept: Vec<_> = back
        .metadata
        .iter()
        .filter(|(k, _)| k != "creator")
        .cloned()
        .collect();
    assert_eq!(kept, q.metadata);
    assert!(
        slab.resident_bytes() * 3 < lf.slabs[0].resident_bytes(),
        "{} resident vs {} raw",
        slab.resident_bytes(),
        lf.slabs[0].resident_bytes()
    );
    // One ST image from the file, without the rest, equals the decoded slab's.
    let (_dir, path) = st_images_read_alone(
        &bytes,
        &decoded,
        lf.slabs[0].counts(),
        &[(0, 0), (3, 5), (7, 7)],
    );
    let info = lumitex::app::info(&path).unwrap().to_string();
    assert!(
        info.contains("codec vq (1024 codewords of 2x2x2x2"),
        "{info}"
    );
    assert!(
        info.contains(&format!("PSNR {:.2} dB at compression", report.psnr)),
        "{info}"
    );
}

/// `bytes` written to a file that verifies, whose ST images `cams`, each read alone,
/// equal those of `decoded` (a slab of counts `c`); the folder and file, for more checks.
fn st_images_read_alone(
    bytes: &[u8],
    decoded: &[[u8; 4]],
    c: Counts,
    cams: &[(u32, u32)],
) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.lfz");
    std::fs::write(&path, bytes).unwrap();
    let mut f = LfzFile::open(&path).unwrap();
    assert!(f.verify().unwrap().is_empty());
    for &(s, t) in cams {
        let start = c.index(0, 0, s, t);
        assert_eq!(
            f.read_st_image(0, s, t).unwrap(),
            decoded[start..start + c.uv_len()],
            "camera ({s}, {t})"
        );
    }
    (dir, path)
}

#[test]
fn a_constant_field_compresses_to_almost_nothing_and_decodes_exactly() {
    let c = Counts::new(64, 64, 8, 8);
    let g = lumitex::author::capture::hemisphere_texture_geometry(0.4, 0.5);
    let slab = Slab::from_samples(g, c, vec![[90, 60, 30, 255]; c.len()]).unwrap();
    let lf = LightField::new(vec![slab]);
    let (q, report) = vq::compress(&lf, &VqParams::default()).unwrap();
    assert_eq!(report.psnr, f32::INFINITY);
    let bytes = encode_lfz(&q, &WriteOptions::default()).unwrap();
    assert!(
        bytes.len() * 500 < c.len() * 4,
        "{} bytes for {} raw",
        bytes.len(),
        c.len() * 4
    );
    let back = decode_lfz(Path::new("mem.lfz"), &bytes).unwrap();
    assert_eq!(back.slabs[0].samples(), lf.slabs[0].samples());
}

/// Rendering from the codebook equals rendering the decoded copy, to the bit, through
/// the 16-bit copies (a prepared viewer) and the 8-bit path (exact), every filter, plain
/// and sheared (mip-level) reads.
#[test]
fn views_from_the_compressed_field_equal_views_from_its_decoded_copy() {
    let lf = fur(Counts::new(24, 24, 6, 6));
    for p in [params(256), aligned(256)] {
        views_equal_decoded_views(&lf, &p);
    }
}

fn views_equal_decoded_views(lf: &LightField, p: &VqParams) {
    let (q, _) = vq::compress(lf, p).unwrap();
    assert_eq!(q.slabs[0].vq().unwrap().is_aligned(), p.align);
    if p.align {
        // The cameras were moved (so the reads below go through the shifts).
        assert!(q.slabs[0]
            .vq()
            .unwrap()
            .shifts()
            .iter()
            .any(|&x| x != [0, 0]));
    }
    let raw = vq::decompress(&q).unwrap();
    assert!(raw.slabs[0].vq().is_none());
    let cam = Camera {
        eye: Vec3::new(0.5, -0.4, 0.9),
        look_at: Vec3::new(0.5, 0.5, 0.0),
        up: Vec3::Z,
        fov_deg: 50.0,
        width: 64,
        height: 48,
    };
    for filter in [
        Filter::Nearest,
        Filter::Uv,
        Filter::St,
        Filter::Quadrilinear,
    ] {
        let a = render_view(&q, &cam, filter).unwrap();
        let b = render_view(&raw, &cam, filter).unwrap();
        assert_eq!(a.pixels(), b.pixels(), "{filter:?}, prepared, {p:?}");
        let a = Viewer::exact(&q).render(&cam, filter, Vec4::ZERO).unwrap();
        let b = Viewer::exact(&raw)
            .render(&cam, filter, Vec4::ZERO)
            .unwrap();
        assert_eq!(a.pixels(), b.pixels(), "{filter:?}, exact");
    }
    let (sq, sr) = (&q.slabs[0], &raw.slabs[0]);
    let mut rng = lumitex::rng::Rng::keyed(7, 0, 0);
    for _ in 0..2000 {
        let x = [0; 4].map(|_| rng.next_f32() * 1.2 - 0.1);
        let k = lumitex::glam::Vec2::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5);
        for filter in [Filter::Nearest, Filter::Quadrilinear] {
            assert_eq!(
                sq.sample(x[0], x[1], x[2], x[3], filter),
                sr.sample(x[0], x[1], x[2], x[3], filter)
            );
            assert_eq!(
                sq.sample_sheared(x[0], x[1], x[2], x[3], k, filter),
                sr.sample_sheared(x[0], x[1], x[2], x[3], k, filter)
            );
        }
    }
    // Rendering read the codebook: nothing was inflated.
    assert_eq!(sq.resident_bytes(), sq.vq().unwrap().resident_bytes());
}

/// A VQ file with one header value changed (the header's checksum recomputed, so the
/// lie reaches the parser): `at` finds the value's offset in the header.
fn patched(bytes: &[u8], edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let hl = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let mut header = bytes[16..16 + hl].to_vec();
    edit(&mut header);
    let mut out = bytes[..12].to_vec();
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&crc32fast::hash(&header).to_le_bytes());
    // Chunk offsets are absolute: a header of another length would move them, so edits
    // keep its length.
    assert_eq!(header.len(), hl);
    out.extend_from_slice(&bytes[16 + hl + 4..]);
    out
}

/// Offset of the VQ parameters in the header: after the codec byte (2) that follows
/// the sample format (1).
fn vq_params_at(header: &[u8]) -> usize {
    header
        .windows(6)
        .position(|w| w[0] == 1 && w[1] == 2 && w[2..6] != [0, 0, 0, 0])
        .unwrap()
        + 2
        + 4
}

#[test]
fn lying_vq_files_are_refused_by_name() {
    let lf = fur(Counts::new(16, 16, 4, 4));
    let (q, _) = vq::compress(&lf, &params(64)).unwrap();
    let bytes = encode_lfz(&q, &WriteOptions::default()).unwrap();
    let refuse = |b: &[u8]| decode_lfz(Path::new("bad.lfz"), b).unwrap_err().to_string();
    // Fewer codewords than the indices name: an index out of range.
    let e = refuse(&patched(&bytes, |h| {
        let p = vq_params_at(h) + 4;
        h[p..p + 4].copy_from_slice(&2u32.to_le_bytes());
    }));
    assert!(e.contains("bad.lfz") && e.contains("codebook"), "{e}");
    // A block that is not a power of two.
    let e = refuse(&patched(&bytes, |h| {
        let p = vq_params_at(h);
        h[p] = 3
    }));
    assert!(e.contains("slab[0].codec_params.block"), "{e}");
    // A block size that lies about the chunk count.
    let e = refuse(&patched(&bytes, |h| {
        let p = vq_params_at(h);
        h[p] = 4;
        h[p + 3] = 1
    }));
    assert!(e.contains("n_chunks") && e.contains("ST blocks"), "{e}");
    // A truncated codebook (its zstd frame cut short, the length kept).
    let e = refuse(&patched(&bytes, |h| {
        let p = vq_params_at(h) + 12;
        let n = u32::from_le_bytes(h[p..p + 4].try_into().unwrap()) as usize;
        for b in &mut h[p + 4 + n / 2..p + 4 + n] {
            *b = 0;
        }
    }));
    assert!(e.contains("slab[0].codec_params.codebook"), "{e}");
    // The file cut inside the index chunks.
    let e = refuse(&bytes[..bytes.len() - 10]);
    assert!(e.contains("bad.lfz") && e.contains("chunk"), "{e}");
}

#[test]
fn indices_beyond_the_codebook_are_refused_naming_the_slab() {
    let lf = fur(Counts::new(16, 16, 4, 4));
    let (q, _) = vq::compress(&lf, &params(64)).unwrap();
    let v = q.slabs[0].vq().unwrap();
    assert!(v.indices().iter().any(|&i| i >= 8));
    let bytes = encode_lfz(&q, &WriteOptions::default()).unwrap();
    // The codebook cut to its first 8 codewords (a zstd frame padded to the old length
    // with a skippable frame), the indices left naming up to 63.
    let e = decode_lfz(
        Path::new("bad.lfz"),
        &patched(&bytes, |h| {
            let p = vq_params_at(h);
            h[p + 4..p + 8].copy_from_slice(&8u32.to_le_bytes());
            let at = p + 12;
            let n = u32::from_le_bytes(h[at..at + 4].try_into().unwrap()) as usize;
            let mut frame =
                zstd::bulk::compress(v.codebook()[..8 * v.dim()].as_flattened(), 3).unwrap();
            assert!(frame.len() + 8 <= n);
            let pad = n - frame.len() - 8;
            frame.extend_from_slice(&0x184D_2A50u32.to_le_bytes());
            frame.extend_from_slice(&(pad as u32).to_le_bytes());
            frame.resize(n, 0);
            h[at + 4..at + 4 + n].copy_from_slice(&frame);
        }),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("bad.lfz")
            && e.contains("slab[0]")
            && e.contains("out of range")
            && e.contains("8 codewords"),
        "{e}"
    );
    // The loader's own guard, for slabs built in memory.
    let e = vq::VqSlab::from_parts(
        v.counts(),
        v.block(),
        v.codebook()[..8 * v.dim()].to_vec(),
        v.indices().to_vec(),
        v.psnr,
        "slab[0]",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("out of range") && e.contains("8 codewords"),
        "{e}"
    );
}

/// A small fur field over a finite ST plane (what a `.lif` can hold).
fn plane_fur_request() -> AuthorRequest {
    let mut r = AuthorRequest::new(PatchKind::named("fur").unwrap());
    r.counts = Counts::new(16, 12, 4, 6);
    r.spp = 1;
    r.st = lumitex::author::request::ViewParam::Plane;
    r
}

#[test]
fn a_vq_lif_written_gzipped_reads_back_to_the_codebook_s_samples() {
    let mut r = plane_fur_request();
    let lf = author(&r, None).unwrap();
    let (q, _) = vq::compress(&lf, &params(64)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.lif");
    lumitex::lightfield::lif::save_lif_vq(&path, &q).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes[..2], [0x1f, 0x8b], "gzipped whole");
    let back = lumitex::lightfield::load(&path).unwrap();
    assert_eq!(back.slabs[0].samples(), q.slabs[0].vq().unwrap().decode());
    assert_eq!(back.slabs[0].geometry, q.slabs[0].geometry);
    let info = lumitex::app::info(&path).unwrap().to_string();
    assert!(
        info.contains("vq (lightpack: 64 codebook entries of 2x2x2x2)"),
        "{info}"
    );
    // Through the command's path too: convert --vq from the raw field.
    let raw = dir.path().join("raw.lfz");
    lumitex::lightfield::save(&raw, &lf).unwrap();
    let out = dir.path().join("c.lif");
    lumitex::app::convert_with(&raw, &out, Some(&params(64))).unwrap();
    assert_eq!(
        lumitex::lightfield::load(&out).unwrap().slabs[0].samples(),
        back.slabs[0].samples()
    );
    // Blocks that do not tile the counts, and hemisphere slabs, have no .lif form.
    r.counts = Counts::new(15, 12, 4, 6);
    let (odd, _) = vq::compress(&author(&r, None).unwrap(), &params(64)).unwrap();
    let e = lumitex::lightfield::lif::save_lif_vq(&path, &odd)
        .unwrap_err()
        .to_string();
    assert!(e.contains("slab[0].nu") && e.contains("15"), "{e}");
    let (hemi, _) = vq::compress(&fur(Counts::new(8, 8, 2, 2)), &params(8)).unwrap();
    let e = lumitex::lightfield::lif::save_lif_vq(&path, &hemi)
        .unwrap_err()
        .to_string();
    assert!(e.contains("hemisphere"), "{e}");
    // The failed writes left the first file as it was.
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

#[test]
fn relit_mixes_of_compressed_captures_equal_mixes_of_their_decoded_copies() {
    // A relightable capture: ambient + 6 key lights, 7 slabs.
    let mut r = AuthorRequest::new(PatchKind::named("fur").unwrap());
    r.counts = Counts::new(16, 16, 4, 4);
    r.spp = 1;
    r.lights = 6;
    let lf = author(&r, None).unwrap();
    assert_eq!(lf.slabs.len(), 7);
    for p in [params(256), aligned(256)] {
        relit_mixes_equal_decoded_mixes(&lf, &p);
    }
}

fn relit_mixes_equal_decoded_mixes(lf: &LightField, p: &VqParams) {
    use lumitex::lightfield::sample::MixedSlabs;
    let (q, _) = vq::compress(lf, p).unwrap();
    if p.align {
        // The captures share one geometry: they share the first one's shifts, so the
        // mixes read them through one block addressing.
        let first = q.slabs[0].vq().unwrap().shifts();
        assert!(first.iter().any(|&x| x != [0, 0]));
        assert!(q.slabs.iter().all(|s| s.vq().unwrap().shifts() == first));
    }
    let plain = vq::decompress(&q).unwrap();
    let coef = [
        Vec3::ONE,
        Vec3::new(0.6, 0.5, 0.4),
        Vec3::new(0.1, 0.2, 0.3),
        Vec3::splat(0.25),
    ];
    fn mix(lf: &LightField, coef: [Vec3; 4]) -> MixedSlabs<'_> {
        MixedSlabs::new(lf.slabs[..4].iter().zip(coef))
    }
    let mut rng = lumitex::rng::Rng::keyed(12, 0, 0);
    let points: Vec<[f32; 4]> = (0..2000)
        .map(|_| [0; 4].map(|_| rng.next_f32() * 1.2 - 0.1))
        .collect();
    let check = |tag: &str| {
        let (a, b) = (mix(&q, coef), mix(&plain, coef));
        for filter in [
            Filter::Nearest,
            Filter::Uv,
            Filter::St,
            Filter::Quadrilinear,
        ] {
            for &[u, v, s, t] in &points {
                let (x, y) = (a.sample(u, v, s, t, filter), b.sample(u, v, s, t, filter));
                assert_eq!(x, y, "{tag} {filter:?} at ({u}, {v}, {s}, {t})");
            }
        }
        // The mix is not the first capture alone: the coefficients are applied.
        let single = MixedSlabs::new([(&q.slabs[0], Vec3::ONE)]);
        assert_ne!(
            a.sample(0.3, 0.6, 0.4, 0.5, Filter::Quadrilinear),
            single.sample(0.3, 0.6, 0.4, 0.5, Filter::Quadrilinear)
        );
    };
    // 8-bit samples through the sRGB table, then the 16-bit copies.
    check("srgb8");
    for (x, y) in q.slabs.iter().zip(&plain.slabs) {
        x.prepare();
        y.prepare();
    }
    check("linear16");
    // Read through the codebooks: nothing inflated.
    for x in &q.slabs {
        let vq = x.vq().unwrap();
        assert_eq!(
            x.resident_bytes(),
            vq.resident_bytes(),
            "a slab was inflated"
        );
    }
}

/// Aligned VQ (`avq`): fur's cameras shifted onto their blocks' first cameras code
/// better with the same codebook and block, and the file keeps the shifts.
#[test]
fn aligned_vq_codes_fur_better_than_plain_vq_and_round_trips_through_lfz() {
    // The default 2×2 samples per ray: aliasing noise does not move with parallax, so
    // one ray per sample would hide most of the gain.
    let mut r = AuthorRequest::new(PatchKind::named("fur").unwrap());
    r.counts = Counts::new(64, 64, 8, 8);
    let lf = author(&r, None).unwrap();
    let (plain, rp) = vq::compress(&lf, &params(256)).unwrap();
    let (q, ra) = vq::compress(&lf, &aligned(256)).unwrap();
    let v = q.slabs[0].vq().unwrap();
    assert!(v.is_aligned() && v.shifts().len() == 64);
    // Same codebook size, block and index count: the file sizes differ only by the
    // shifts and the entropy of the indices.
    let (bp, ba) = (
        encode_lfz(&plain, &WriteOptions::default()).unwrap(),
        encode_lfz(&q, &WriteOptions::default()).unwrap(),
    );
    assert!(
        (ba.len() as f64) < bp.len() as f64 * 1.03,
        "{} vs {}",
        ba.len(),
        bp.len()
    );
    assert!(
        ra.psnr > rp.psnr + MIN_ALIGNED_GAIN_DB,
        "aligned {} dB vs plain {} dB",
        ra.psnr,
        rp.psnr
    );
    // The PSNR is of the decoded samples against the field, read sample by sample too.
    let decoded = v.decode();
    assert_eq!(vq::psnr(lf.slabs[0].samples(), &decoded), ra.psnr);
    for i in (0..decoded.len()).step_by(97) {
        assert_eq!(v.get(i), decoded[i]);
    }
    // Through the file: minor version 3, the same slab back, one ST image alone.
    assert_eq!(u16::from_le_bytes([ba[10], ba[11]]), 3);
    let back = decode_lfz(Path::new("mem.lfz"), &ba).unwrap();
    assert_eq!(back.slabs[0].vq(), Some(v));
    let cams = [(0, 0), (1, 0), (3, 5), (7, 7)];
    let (_dir, path) = st_images_read_alone(&ba, &decoded, lf.slabs[0].counts(), &cams);
    let info = lumitex::app::info(&path).unwrap().to_string();
    assert!(
        info.contains("codec avq (256 codewords of 2x2x2x2") && info.contains("cameras aligned"),
        "{info}"
    );
}

/// Measured on the 64×64×8×8 fur above (2×2×2×2 blocks, 256 codewords): plain 27.43 dB,
/// aligned 27.82 dB; the floor is set under that gain. (At 256×256×32×32 with 16384
/// codewords the gain is 1.3 dB: it grows with the UV resolution.)
const MIN_ALIGNED_GAIN_DB: f32 = 0.25;

#[test]
fn lying_avq_files_are_refused_by_name() {
    let lf = fur(Counts::new(16, 16, 4, 4));
    let (q, _) = vq::compress(&lf, &aligned(64)).unwrap();
    let bytes = encode_lfz(&q, &WriteOptions::default()).unwrap();
    let refuse = |b: &[u8]| decode_lfz(Path::new("bad.lfz"), b).unwrap_err().to_string();
    // The shifts follow the codebook: u32 count, then (du, dv) per camera.
    let shifts_at = |h: &[u8]| {
        let p = avq_params_at(h) + 12;
        p + 4 + u32::from_le_bytes(h[p..p + 4].try_into().unwrap()) as usize
    };
    let e = refuse(&patched(&bytes, |h| {
        let p = shifts_at(h);
        h[p..p + 4].copy_from_slice(&15u32.to_le_bytes());
    }));
    assert!(
        e.contains("bad.lfz")
            && e.contains("slab[0].codec_params.shifts.len")
            && e.contains("16 cameras"),
        "{e}"
    );
    let e = refuse(&patched(&bytes, |h| {
        let p = shifts_at(h) + 4 + 5 * 4;
        h[p..p + 2].copy_from_slice(&16u16.to_le_bytes());
    }));
    assert!(
        e.contains("slab[0].codec_params.shifts[5]") && e.contains("outside the 16x16"),
        "{e}"
    );
    // A count far past the cameras (and the parameters): refused by its count.
    let e = refuse(&patched(&bytes, |h| {
        let p = shifts_at(h);
        h[p..p + 4].copy_from_slice(&1000u32.to_le_bytes());
    }));
    assert!(e.contains("shifts"), "{e}");
    // A plain VQ codec id over aligned parameters: bytes left over, named.
    let e = refuse(&patched(&bytes, |h| {
        let p = avq_params_at(h) - 5;
        h[p] = 2;
    }));
    assert!(e.contains("unexpected bytes after the codebook"), "{e}");
    // The library's own guard, for slabs built in memory.
    let v = q.slabs[0].vq().unwrap();
    let e = v
        .clone()
        .with_shifts(vec![[0, 0]; 3], "slab[0]")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("slab[0]") && e.contains("3 shifts for 16 cameras"),
        "{e}"
    );
}

/// Offset of the aligned VQ parameters in the header (codec byte 3).
fn avq_params_at(header: &[u8]) -> usize {
    header
        .windows(6)
        .position(|w| w[0] == 1 && w[1] == 3 && w[2..6] != [0, 0, 0, 0])
        .unwrap()
        + 2
        + 4
}

#[test]
fn an_aligned_field_becomes_a_vq_lif_by_quantising_its_decoded_samples() {
    let lf = author(&plane_fur_request(), None).unwrap();
    let (q, _) = vq::compress(&lf, &aligned(64)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.lif");
    // The library refuses to write shifts a .lif cannot hold.
    let e = lumitex::lightfield::lif::save_lif_vq(&path, &q)
        .unwrap_err()
        .to_string();
    assert!(e.contains("slab[0]") && e.contains("aligned VQ"), "{e}");
    assert!(!path.exists());
    // `convert --vq` decodes it and quantises again (plain VQ, lightpack's form).
    let src = dir.path().join("a.lfz");
    lumitex::lightfield::save(&src, &q).unwrap();
    lumitex::app::convert_with(&src, &path, Some(&params(64))).unwrap();
    let back = lumitex::lightfield::load(&path).unwrap();
    let (again, _) = vq::compress(&vq::decompress(&q).unwrap(), &params(64)).unwrap();
    assert_eq!(
        back.slabs[0].samples(),
        again.slabs[0].vq().unwrap().decode()
    );
}
