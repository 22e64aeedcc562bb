//! Light texture frame benchmarks (divan): the 500×500 furry teapot (fur 128×128×16×16 and
//! its edge light fields) with grafted silhouettes and wind, silhouettes only, the texture
//! only, and untextured — the thesis's cost analysis (5.2). Run:
//! `cargo bench -p lumitex --bench texture`; compare each to `untextured` within one run
//! (`lumitex bench --texture` prints the ratios and the Table 5 breakdown directly).

use std::sync::OnceLock;

use divan::Bencher;
use lumitex::demo::FurryTeapot;

fn main() {
    divan::main();
}

fn scene() -> &'static FurryTeapot {
    static S: OnceLock<FurryTeapot> = OnceLock::new();
    S.get_or_init(|| FurryTeapot::new(128, 16, false).expect("author the teapot's fields"))
}

const VARIANTS: [&str; 4] = [
    "silhouettes_wind",
    "silhouettes",
    "texture_only",
    "untextured",
];

#[divan::bench(args = VARIANTS, sample_count = 20, sample_size = 1)]
fn teapot_500x500(b: Bencher, variant: &str) {
    let s = scene();
    let cam = FurryTeapot::camera(500, 500);
    let k = VARIANTS.iter().position(|v| *v == variant).unwrap_or(0);
    let mut r = s.render(0.4, k <= 1, k == 0).expect("renderer");
    r.untextured = k == 3;
    b.bench(|| r.render(&cam).expect("frame"));
}
