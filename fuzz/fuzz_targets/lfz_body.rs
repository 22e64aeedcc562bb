//! Fuzz the `.lfz` decoders past the checksums: the input's header and chunk checksums
//! are recomputed before decoding, so mutations reach the chunk table, the layout checks
//! and the codecs instead of stopping at "header checksum mismatch".
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

/// Reads the header as the format describes it (docs/lfz-format.md), rewriting each
/// chunk's stored CRC and then the header CRC. Returns None where the header is too
/// broken to walk (the plain `lfz` target covers those inputs).
fn fix_checksums(data: &mut [u8]) -> Option<()> {
    let hl = u32::from_le_bytes(data.get(12..16)?.try_into().ok()?) as usize;
    let end = 16usize.checked_add(hl)?;
    if data.len() < end + 4 {
        return None;
    }
    let mut pos = 16;
    let u32_at = |d: &[u8], p: usize| -> Option<u32> { Some(u32::from_le_bytes(d.get(p..p + 4)?.try_into().ok()?)) };
    let u64_at = |d: &[u8], p: usize| -> Option<u64> { Some(u64::from_le_bytes(d.get(p..p + 8)?.try_into().ok()?)) };
    let skip_str = |d: &[u8], p: &mut usize| -> Option<()> {
        let n = u32_at(d, *p)? as usize;
        *p = p.checked_add(4)?.checked_add(n)?;
        (*p <= end).then_some(())
    };
    skip_str(data, &mut pos)?;
    let n_meta = u32_at(data, pos)?.min(1 << 16);
    pos += 4;
    for _ in 0..n_meta {
        skip_str(data, &mut pos)?;
        skip_str(data, &mut pos)?;
    }
    let n_slabs = u32_at(data, pos)?.min(64);
    pos += 4;
    for _ in 0..n_slabs {
        pos += 2 * (9 * 4 + 1) + 4 * 4 + 2;
        skip_str(data, &mut pos)?;
        let n_chunks = u32_at(data, pos)?.min(1 << 20);
        pos += 4;
        for _ in 0..n_chunks {
            let off = u64_at(data, pos)? as usize;
            let len = u64_at(data, pos + 8)? as usize;
            if pos + 24 > end {
                return None;
            }
            if let Some(stored) = off.checked_add(len).and_then(|e| data.get(off..e)) {
                let crc = crc32fast::hash(stored);
                data[pos + 16..pos + 20].copy_from_slice(&crc.to_le_bytes());
            }
            pos += 24;
        }
    }
    let crc = crc32fast::hash(&data[16..end]);
    data[end..end + 4].copy_from_slice(&crc.to_le_bytes());
    Some(())
}

fuzz_target!(|data: &[u8]| {
    let mut data = data.to_vec();
    let _ = fix_checksums(&mut data);
    let _ = lumitex::lightfield::container::decode_lfz(Path::new("fuzz.lfz"), &data);
});
