//! Fuzz the `.lfz` reader: any bytes must give a light field or an error, never a panic
//! or an allocation beyond the limits.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let _ = lumitex::lightfield::container::decode_lfz(Path::new("fuzz.lfz"), data);
});
