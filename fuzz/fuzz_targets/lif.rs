//! Fuzz the Stanford `.lif` reader (ASCII header, raw and VQ slabs).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let _ = lumitex::lightfield::lif::decode_lif(Path::new("fuzz.lif"), data);
});
