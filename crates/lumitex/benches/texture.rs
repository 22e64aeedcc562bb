//! Light texture frame benchmarks (divan): the 500×500 furry teapot of `lumitex demo`
//! (fields at 128×128×16×16) with grafted silhouettes and wind, silhouettes only, the texture
//! only, and untextured — the thesis's cost analysis (5.2), from a camera turning about the
//! teapot (every frame traced afresh). Run:
//! `cargo bench -p lumitex --bench texture`; compare each to `untextured` within one run
//! (`lumitex bench --texture` prints the ratios and the Table 5 breakdown directly).

use std::sync::OnceLock;

use divan::Bencher;
use lumitex::bench::{teapot_variant, TEXTURE_VARIANTS};
use lumitex::scene::render::{prepare, RenderOptions};
use lumitex::scene::Scene;

fn main() {
    divan::main();
}

/// The variants' scenes and a cache folder shared by every benchmark (fields authored once).
fn scenes() -> &'static (Vec<Scene>, tempfile::TempDir) {
    static S: OnceLock<(Vec<Scene>, tempfile::TempDir)> = OnceLock::new();
    S.get_or_init(|| {
        let scenes = (0..TEXTURE_VARIANTS.len())
            .map(|k| teapot_variant(k, 500, 500).expect("the teapot scene"))
            .collect();
        (scenes, tempfile::tempdir().expect("a temporary folder"))
    })
}

#[divan::bench(args = TEXTURE_VARIANTS, sample_count = 20, sample_size = 1)]
fn teapot_500x500(b: Bencher, variant: &str) {
    let (scenes, dir) = scenes();
    let k = TEXTURE_VARIANTS
        .iter()
        .position(|v| *v == variant)
        .unwrap_or(0);
    let opts = RenderOptions {
        output: Some(dir.path().to_path_buf()),
        ..Default::default()
    };
    let p = prepare(&scenes[k], &opts, &mut |_| {}).expect("fields and surfaces");
    // A new frame each time: the camera turns (`teapot_variant`), so each traces afresh.
    let mut f = 0;
    b.bench_local(|| {
        f += 1;
        p.render_frame(f).expect("frame")
    });
}
