//! Fuzz the image-grid readers' text files: the input becomes a `lumitex-grid.txt`
//! sidecar or an HCI `parameters.cfg` (by its first byte) in an otherwise empty folder.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, body)) = data.split_first() else { return };
    let dir = std::env::temp_dir().join(format!("lumitex-fuzz-grid-{}-{}", std::process::id(), kind % 2));
    let _ = std::fs::create_dir_all(&dir);
    let name = ["lumitex-grid.txt", "parameters.cfg"][kind as usize % 2];
    if std::fs::write(dir.join(name), body).is_err() {
        return;
    }
    let _ = lumitex::lightfield::grid::import_grid(&dir, None, Default::default());
});
