//! Fuzz the warp TOML reader ([[warp]] and [[vortex]] tables), then evaluate what it
//! builds at a few points and times: a field that parses must also evaluate.
#![no_main]
use libfuzzer_sys::fuzz_target;
use lumitex::animate::DisplacementField;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(w) = lumitex::animate::config::parse_warps(Path::new("fuzz.toml"), text) {
        for (x, y, t) in [(0.0, 0.0, 0.0), (0.5, 0.25, 1.5), (1.0, 1.0, -3.0)] {
            let _ = w.field.displace(x, y, t);
        }
    }
});
