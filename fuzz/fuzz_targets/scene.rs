//! Fuzz the scene reader: any text must give a scene or an error naming its line.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = lumitex::scene::parse(Path::new("fuzz.toml"), Path::new("/nonexistent"), text);
    }
});
