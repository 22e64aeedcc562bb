//! Bad input gets a clear error naming the file and the field, never a panic: truncated,
//! bit-flipped and lying `.lfz` and `.lif` files, plus the committed corpus under
//! `tests/corpus` (the fuzz targets' seeds), each with the error it must give.

use std::path::{Path, PathBuf};

use lumitex::glam::Vec3;
use lumitex::lightfield::container::{decode_lfz, encode_lfz, LfzFile};
use lumitex::lightfield::lif::{decode_lif, encode_lif};
use lumitex::lightfield::{Counts, LightField, Plane, Slab, SlabGeometry, WriteOptions};

fn small_field() -> LightField {
    let g = SlabGeometry {
        uv: Plane::new(Vec3::ZERO, Vec3::X, Vec3::Y),
        st: Plane::new(Vec3::new(-1.0, -1.0, 2.0), Vec3::X * 3.0, Vec3::Y * 3.0),
    };
    let c = Counts::new(4, 3, 2, 2);
    let samples = (0..c.len())
        .map(|i| [i as u8, (i * 5) as u8, 7, 255])
        .collect();
    LightField::new(vec![Slab::from_samples(g, c, samples).unwrap()])
}

fn small_lfz() -> Vec<u8> {
    encode_lfz(
        &small_field(),
        &WriteOptions {
            creator: "t".into(),
            ..Default::default()
        },
    )
    .unwrap()
}

// Header offsets (from the start of the header) in a file written with creator "t".
const H_NU: usize = 87;
const H_NS: usize = 95;
const H_CODEC: usize = 104;
const H_CHUNK0_OFFSET: usize = 113;

/// Overwrites header bytes and recomputes the header checksum, making a "lying" file.
fn patch_header(mut bytes: Vec<u8>, at: usize, new: &[u8]) -> Vec<u8> {
    let hl = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    bytes[16 + at..16 + at + new.len()].copy_from_slice(new);
    let crc = crc32fast::hash(&bytes[16..16 + hl]);
    bytes[16 + hl..20 + hl].copy_from_slice(&crc.to_le_bytes());
    bytes
}

fn lfz_err(bytes: &[u8]) -> String {
    decode_lfz(Path::new("bad.lfz"), bytes)
        .unwrap_err()
        .to_string()
}

#[test]
fn header_offsets_used_by_these_tests_are_right() {
    let b = small_lfz();
    let at = |o: usize| u32::from_le_bytes(b[16 + o..20 + o].try_into().unwrap());
    assert_eq!(
        (at(H_NU), at(H_NU + 4), at(H_NS), at(H_NS + 4)),
        (4, 3, 2, 2)
    );
    assert_eq!(b[16 + H_CODEC], 1);
}

#[test]
fn every_truncation_of_an_lfz_is_an_error_naming_the_file() {
    let b = small_lfz();
    for n in 0..b.len() {
        let e = lfz_err(&b[..n]);
        assert!(e.starts_with("bad.lfz: "), "truncated to {n}: {e}");
    }
}

#[test]
fn every_single_bit_flip_of_an_lfz_is_detected() {
    let b = small_lfz();
    let orig = decode_lfz(Path::new("ok.lfz"), &b).unwrap();
    for i in 0..b.len() {
        for bit in [0u8, 3, 7] {
            let mut c = b.clone();
            c[i] ^= 1 << bit;
            match decode_lfz(Path::new("bad.lfz"), &c) {
                Err(e) => assert!(e.to_string().starts_with("bad.lfz: "), "{e}"),
                // Only the minor version may change without harm.
                Ok(lf) => {
                    assert!(
                        (10..12).contains(&i),
                        "flip at byte {i} bit {bit} went unnoticed"
                    );
                    assert_eq!(lf.slabs, orig.slabs);
                }
            }
        }
    }
}

#[test]
fn lying_lfz_headers_name_the_field_and_limit() {
    let b = small_lfz();
    let huge = patch_header(b.clone(), H_NU, &60_000u32.to_le_bytes());
    let huge = patch_header(huge, H_NU + 4, &60_000u32.to_le_bytes());
    let e = lfz_err(&huge);
    assert!(
        e.contains("slab[0] samples") && e.contains("exceeds the limit"),
        "{e}"
    );
    let e = lfz_err(&patch_header(b.clone(), H_NU, &u32::MAX.to_le_bytes()));
    assert!(e.contains("slab[0].nu") && e.contains("65536"), "{e}");
    let e = lfz_err(&patch_header(b.clone(), H_NU, &0u32.to_le_bytes()));
    assert!(e.contains("slab[0].nu") && e.contains("0"), "{e}");
    let e = lfz_err(&patch_header(b.clone(), H_CODEC, &[9]));
    assert!(
        e.contains("slab[0].codec") && e.contains("codec id 9"),
        "{e}"
    );
    let e = lfz_err(&patch_header(
        b.clone(),
        H_CHUNK0_OFFSET,
        &(1u64 << 40).to_le_bytes(),
    ));
    assert!(
        e.contains("slab[0].chunk[0].offset") && e.contains("outside the file"),
        "{e}"
    );
    let e = lfz_err(&patch_header(
        b.clone(),
        H_CHUNK0_OFFSET,
        &u64::MAX.to_le_bytes(),
    ));
    assert!(e.contains("chunk[0].offset"), "{e}");
    let mut v = b.clone();
    v[8] = 2;
    assert!(lfz_err(&v).contains("version 2.1 is not supported"));
    let e = lfz_err(&patch_header(b.clone(), H_NS, &3u32.to_le_bytes()));
    assert!(e.contains("n_chunks"), "{e}");
    // Same checks through the file-based reader, which reads only the header.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.lfz");
    std::fs::write(&p, &huge).unwrap();
    let e = LfzFile::open(&p).err().unwrap().to_string();
    assert!(
        e.contains("huge.lfz") && e.contains("exceeds the limit"),
        "{e}"
    );
}

fn lif_err(bytes: &[u8]) -> String {
    match decode_lif(Path::new("bad.lif"), bytes) {
        Ok(_) => panic!(
            "accepted: {}",
            String::from_utf8_lossy(&bytes[..bytes.len().min(900)])
        ),
        Err(e) => e.to_string(),
    }
}

fn replace(bytes: &[u8], from: &str, to: &str) -> Vec<u8> {
    let nul = bytes.iter().position(|&b| b == 0).unwrap();
    let text = std::str::from_utf8(&bytes[..nul]).unwrap();
    assert!(text.contains(from), "{from} not in header");
    let mut out = text.replacen(from, to, 1).into_bytes();
    out.extend_from_slice(&bytes[nul..]);
    out
}

#[test]
fn every_truncation_of_a_lif_is_an_error() {
    let b = encode_lif(&small_field());
    for n in 0..b.len() {
        let e = lif_err(&b[..n]);
        assert!(e.starts_with("bad.lif: "), "truncated to {n}: {e}");
    }
}

#[test]
fn lying_lif_headers_name_the_field() {
    let b = encode_lif(&small_field());
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "samples_st 4 3",
            "samples_st 60000 60000",
            &["exceeds the limit"],
        ),
        (
            "samples_st 4 3",
            "samples_st 4 x",
            &["samples_st", "'x' is not a valid number"],
        ),
        ("samples_uv 2 2", "samples_uv 0 2", &["ns", "0"]),
        (
            "offset 0",
            "offset 99999999999",
            &["offset", "past the end"],
        ),
        (
            "    size 192",
            "    size 191",
            &["channel.size", "191", "192"],
        ),
        ("type int8x4", "type float32", &["float32"]),
        ("compression none", "compression vq 3", &["codebook 3"]),
        ("bgnsegment slab 0", "bgnsegment blob 0", &["blob"]),
        ("LIF1.0", "LIF9.9", &["not a .lif"]),
        ("endheader", "", &["endheader"]),
    ];
    for (from, to, want) in cases {
        let e = lif_err(&replace(&b, from, to));
        for w in *want {
            assert!(
                e.contains(w) && e.starts_with("bad.lif: "),
                "{from} -> {to}: {e}"
            );
        }
    }
    // A geometry that is not a parallelogram.
    let text = String::from_utf8_lossy(&b[..b.iter().position(|&x| x == 0).unwrap()]).to_string();
    let line = text
        .lines()
        .skip_while(|l| !l.contains("geometry_st"))
        .nth(3)
        .unwrap()
        .to_string();
    let bent = line.replacen("0e0", "5e-1", 1);
    assert_ne!(line, bent);
    let e = lif_err(&replace(&b, &line, &bent));
    assert!(
        e.contains("geometry_st") && e.contains("parallelogram"),
        "{e}"
    );
    // No NUL after the header.
    let e = lif_err(b"LIF1.0 datasize 0 endheader");
    assert!(e.contains("NUL"), "{e}");
}

/// `tests/corpus/<kind>/<name>` with `expected.txt` lines `name: substring`.
fn corpus(kind: &str) -> Vec<(PathBuf, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(kind);
    let manifest = std::fs::read_to_string(dir.join("expected.txt")).unwrap();
    manifest
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (name, want) = l.split_once(": ").unwrap();
            (dir.join(name), want.to_string())
        })
        .collect()
}

#[test]
fn corpus_files_give_their_expected_errors() {
    let mut n = 0;
    for kind in ["lfz", "lif"] {
        for (path, want) in corpus(kind) {
            let e = lumitex::lightfield::load(&path)
                .err()
                .unwrap_or_else(|| panic!("{} loaded", path.display()));
            let msg = e.to_string();
            assert!(
                msg.contains(path.file_name().unwrap().to_str().unwrap()) && msg.contains(&want),
                "{}: {msg}",
                path.display()
            );
            assert!(e.is_input());
            n += 1;
        }
    }
    assert!(n >= 10, "corpus too small: {n}");
}

/// Regenerates the corpus: `cargo test --test bad_input -- --ignored regenerate`.
#[test]
#[ignore]
fn regenerate_corpus() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let b = small_lfz();
    let hl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let lfz: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.lfz", vec![], "too short"),
        (
            "not-lfz.lfz",
            b"PK\x03\x04 a zip file, not a light field".to_vec(),
            "bad signature",
        ),
        ("truncated-header.lfz", b[..40].to_vec(), "truncated"),
        (
            "truncated-payload.lfz",
            b[..b.len() - 5].to_vec(),
            "outside the file",
        ),
        (
            "header-crc.lfz",
            {
                let mut c = b.clone();
                c[16 + 2] ^= 1;
                c
            },
            "header checksum",
        ),
        (
            "chunk-crc.lfz",
            {
                let mut c = b.clone();
                let n = c.len();
                c[n - 3] ^= 0x40;
                c
            },
            "checksum mismatch",
        ),
        (
            "version-9.lfz",
            {
                let mut c = b.clone();
                c[8] = 9;
                c
            },
            "version 9.",
        ),
        (
            "huge-counts.lfz",
            patch_header(
                patch_header(b.clone(), H_NU, &60_000u32.to_le_bytes()),
                H_NU + 4,
                &60_000u32.to_le_bytes(),
            ),
            "exceeds the limit",
        ),
        (
            // A VQ slab without its parameters (block, codewords, codebook).
            "codec-vq.lfz",
            patch_header(b.clone(), H_CODEC, &[2]),
            "slab[0].codec_params.block: truncated",
        ),
        (
            "codec-unknown.lfz",
            patch_header(b.clone(), H_CODEC, &[9]),
            "codec id 9",
        ),
        (
            "offset-past-end.lfz",
            patch_header(b.clone(), H_CHUNK0_OFFSET, &u64::MAX.to_le_bytes()),
            "outside the file",
        ),
        (
            "header-len-huge.lfz",
            {
                let mut c = b.clone();
                c[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
                c
            },
            "header_len",
        ),
        (
            "zero-area-plane.lfz",
            patch_header(b.clone(), 13 + 12, &[0; 12]),
            "no area",
        ),
        (
            "nan-geometry.lfz",
            patch_header(b.clone(), 13, &f32::NAN.to_le_bytes()),
            "not finite",
        ),
    ];
    let _ = hl;
    let l = encode_lif(&small_field());
    let lif: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.lif", vec![], "NUL"),
        (
            "no-magic.lif",
            replace(&l, "LIF1.0", "LIF0.1"),
            "not a .lif",
        ),
        (
            "truncated-data.lif",
            l[..l.len() - 10].to_vec(),
            "header says 192 bytes of data, file has 182",
        ),
        (
            "truncated-no-datasize.lif",
            replace(&l[..l.len() - 10], "datasize 192", ""),
            "past the end",
        ),
        (
            "huge-samples.lif",
            replace(&l, "samples_st 4 3", "samples_st 65536 65536"),
            "exceeds the limit",
        ),
        (
            "offset-past-end.lif",
            replace(&l, "offset 0", "offset 18446744073709551615"),
            "past the end",
        ),
        (
            "missing-geometry.lif",
            replace(&l, "geometry_uv", "# geometry_uv"),
            "'-1e0'",
        ),
        (
            "unknown-vq.lif",
            replace(&l, "compression none", "compression vq 4"),
            "codebook 4",
        ),
        (
            "mixed-w.lif",
            {
                let t = String::from_utf8_lossy(&l).to_string();
                let line = t
                    .lines()
                    .skip_while(|x| !x.contains("geometry_uv"))
                    .nth(1)
                    .unwrap()
                    .to_string();
                let bent: String = line.replacen(" 1 0 0", " 0 0 0", 1);
                replace(&l, &line, &bent)
            },
            "mix w = 0",
        ),
        (
            "datasize-lies.lif",
            replace(&l, "datasize 192", "datasize 99999"),
            "datasize",
        ),
    ];
    for (kind, files) in [("lfz", lfz), ("lif", lif)] {
        let dir = root.join(kind);
        std::fs::create_dir_all(&dir).unwrap();
        let mut manifest = String::new();
        for (name, bytes, want) in files {
            std::fs::write(dir.join(name), bytes).unwrap();
            manifest += &format!("{name}: {want}\n");
        }
        std::fs::write(dir.join("expected.txt"), manifest).unwrap();
    }
}

#[test]
fn synthesize_names_a_bad_image_and_writes_whole_pngs() {
    use lumitex::synth::Synthesis;
    let dir = tempfile::tempdir().unwrap();
    let req = Synthesis {
        width: 64,
        height: 64,
        threshold: 2.0,
        seed: 1,
    };
    // Not an image: the error names the file; nothing is written.
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"not a png").unwrap();
    let out = dir.path().join("out.png");
    let e = lumitex::app::synthesize_image(&bad, &req, &out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.png"), "{e}");
    assert!(!out.exists());
    // A 32×32 input (5 levels): 64×64 works and is a whole PNG of that size; 48×64 is
    // refused naming the size and the multiple.
    let input = dir.path().join("in.png");
    let img = image::RgbImage::from_fn(32, 32, |x, y| {
        image::Rgb([(x * 8) as u8, (y * 8) as u8, ((x * y) % 256) as u8])
    });
    img.save(&input).unwrap();
    lumitex::app::synthesize_image(&input, &req, &out).unwrap();
    assert_eq!(image::image_dimensions(&out).unwrap(), (64, 64));
    let e = lumitex::app::synthesize_image(&input, &Synthesis { width: 48, ..req }, &out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("size") && e.contains("multiple of 32"), "{e}");
}
