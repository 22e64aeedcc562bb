//! Fuzz mesh loading through lumitex's validation: the input is written as an OBJ, a
//! glTF (JSON) or a GLB by its first byte, then read with `load_mesh`; a mesh that loads
//! must also build a surface (UV frames and BVH) without panicking.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, body)) = data.split_first() else { return };
    let ext = ["obj", "gltf", "glb"][kind as usize % 3];
    let dir = std::env::temp_dir().join(format!("lumitex-fuzz-mesh-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(format!("m.{ext}"));
    if std::fs::write(&path, body).is_err() {
        return;
    }
    if lumitex::author::request::load_mesh(&path).is_ok() {
        // Builds the UV mesh, its normals and its BVH (where huge coordinates panicked).
        let _ = lumitex::surface::Surface::from_mesh(&path);
    }
});
