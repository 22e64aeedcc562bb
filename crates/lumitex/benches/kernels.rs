//! Kernel benchmarks (divan): light field look-ups per filter and thread count, a 500×500
//! new view of a 32×32 × 256×256 slab (the thesis's "minimum" size, Table 2), and the
//! `.lfz` load of that slab. Run: `cargo bench -p lumitex --bench kernels`.
//! Compare figures as ratios within one run (nearest is the baseline look-up).

use std::sync::OnceLock;

use divan::counter::ItemsCount;
use divan::Bencher;
use lumitex::demo::demo_field;
use lumitex::glam::{Vec3, Vec4};
use lumitex::lightfield::{self, Camera, Counts, Filter, LightField, Viewer};
use rayon::prelude::*;

fn main() {
    divan::main();
}

/// The demo scene captured at UxVxSxT 256x256x32x32 (256 MiB of samples), built once,
/// with its 16-bit linear copy prepared (what viewers read).
fn big() -> &'static LightField {
    static F: OnceLock<LightField> = OnceLock::new();
    F.get_or_init(|| {
        let lf = demo_field(Counts::new(256, 256, 32, 32)).expect("capture");
        lf.slabs[0].prepare();
        lf
    })
}

/// The same slab without the linear copy: taps decode sRGB through a table.
fn big_srgb8() -> &'static lumitex::lightfield::Slab {
    static S: OnceLock<lumitex::lightfield::Slab> = OnceLock::new();
    S.get_or_init(|| {
        let s = &big().slabs[0];
        lumitex::lightfield::Slab::from_samples(s.geometry, s.counts(), s.samples().to_vec())
            .expect("slab")
    })
}

/// Coherent coordinates, as a view produces them: a 1024×1024 raster sweeping u, v
/// across the focal plane while s, t drift slowly across a few cameras.
fn coherent() -> &'static [[f32; 4]] {
    static C: OnceLock<Vec<[f32; 4]>> = OnceLock::new();
    C.get_or_init(|| {
        let n = 1024;
        (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32 / n as f32, (i / n) as f32 / n as f32);
                [x, y, 0.4 + 0.1 * x, 0.5 + 0.1 * y]
            })
            .collect()
    })
}

/// A fixed pseudo-random set of (u, v, s, t) coordinates.
fn coords() -> &'static [[f32; 4]] {
    static C: OnceLock<Vec<[f32; 4]>> = OnceLock::new();
    C.get_or_init(|| {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..1 << 20)
            .map(|_| [next(), next(), next(), next()])
            .collect()
    })
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}

fn lookups_on(
    b: Bencher,
    slab: &lumitex::lightfield::Slab,
    cs: &[[f32; 4]],
    filter: Filter,
    threads: usize,
) {
    let pool = pool(threads);
    b.counter(ItemsCount::new(cs.len())).bench(|| {
        pool.install(|| {
            cs.par_chunks(4096)
                .map(|chunk| {
                    chunk.iter().fold(Vec4::ZERO, |acc, c| {
                        acc + slab.sample(c[0], c[1], c[2], c[3], filter)
                    })
                })
                .reduce(|| Vec4::ZERO, |a, b| a + b)
        })
    });
}

/// Coherent (view-like) look-ups on the prepared slab.
#[divan::bench(args = [1, 2])]
fn coherent_nearest(b: Bencher, threads: usize) {
    lookups_on(b, &big().slabs[0], coherent(), Filter::Nearest, threads);
}

#[divan::bench(args = [1, 2])]
fn coherent_quadrilinear(b: Bencher, threads: usize) {
    lookups_on(
        b,
        &big().slabs[0],
        coherent(),
        Filter::Quadrilinear,
        threads,
    );
}

/// The same look-ups decoding sRGB per tap (slab not prepared).
#[divan::bench(args = [1, 2])]
fn coherent_quadrilinear_srgb8(b: Bencher, threads: usize) {
    lookups_on(b, big_srgb8(), coherent(), Filter::Quadrilinear, threads);
}

/// The demo slab vector-quantised (16384 codewords of 2×2×2×2, as Levoy & Hanrahan),
/// its codebook's 16-bit copy prepared: look-ups read the codebook through the indices.
fn big_vq() -> &'static lumitex::lightfield::Slab {
    static S: OnceLock<lumitex::lightfield::Slab> = OnceLock::new();
    S.get_or_init(|| {
        let s = &big().slabs[0];
        let vq =
            lumitex::lightfield::vq::VqSlab::encode(s.counts(), s.samples(), &Default::default())
                .expect("vq");
        let q = lumitex::lightfield::Slab::from_vq(s.geometry, vq).expect("slab");
        q.prepare();
        q
    })
}

/// Coherent look-ups straight from the compressed slab (against `coherent_quadrilinear`).
#[divan::bench(args = [1, 2])]
fn coherent_quadrilinear_vq(b: Bencher, threads: usize) {
    lookups_on(b, big_vq(), coherent(), Filter::Quadrilinear, threads);
}

/// The demo slab as aligned VQ (the same codebook size and block; each camera shifted
/// onto its block's first camera), prepared.
fn big_avq() -> &'static lumitex::lightfield::Slab {
    static S: OnceLock<lumitex::lightfield::Slab> = OnceLock::new();
    S.get_or_init(|| {
        let s = &big().slabs[0];
        let p = lumitex::lightfield::vq::VqParams {
            align: true,
            ..Default::default()
        };
        let vq = lumitex::lightfield::vq::VqSlab::encode(s.counts(), s.samples(), &p).expect("avq");
        let q = lumitex::lightfield::Slab::from_vq(s.geometry, vq).expect("slab");
        q.prepare();
        q
    })
}

/// Coherent look-ups from the aligned VQ slab (against `coherent_quadrilinear_vq`): one
/// shift added per tap.
#[divan::bench(args = [1, 2])]
fn coherent_quadrilinear_avq(b: Bencher, threads: usize) {
    lookups_on(b, big_avq(), coherent(), Filter::Quadrilinear, threads);
}

/// Random look-ups from the compressed slab (against `random_quadrilinear`): the indices
/// (8 MiB) and codebook (2 MiB 16-bit) stay nearer the caches than 512 MiB of samples.
#[divan::bench(args = [1, 2])]
fn random_quadrilinear_vq(b: Bencher, threads: usize) {
    lookups_on(b, big_vq(), coords(), Filter::Quadrilinear, threads);
}

/// Uniformly random coordinates over the 256 MiB slab: every look-up misses the caches.
#[divan::bench(args = [1, 2])]
fn random_nearest(b: Bencher, threads: usize) {
    lookups_on(b, &big().slabs[0], coords(), Filter::Nearest, threads);
}

#[divan::bench(args = [1, 2])]
fn random_quadrilinear(b: Bencher, threads: usize) {
    lookups_on(b, &big().slabs[0], coords(), Filter::Quadrilinear, threads);
}

fn camera() -> Camera {
    Camera {
        eye: Vec3::new(0.4, -0.6, 2.6),
        look_at: Vec3::new(0.0, 0.0, 0.2),
        up: Vec3::Y,
        fov_deg: 40.0,
        width: 500,
        height: 500,
    }
}

#[divan::bench(args = [Filter::Nearest, Filter::Quadrilinear])]
fn view_500x500(b: Bencher, filter: Filter) {
    let lf = big();
    let cam = camera();
    let viewer = Viewer::new(lf);
    b.counter(ItemsCount::new(500usize * 500))
        .bench(|| viewer.render(&cam, filter, Vec4::ZERO).expect("render"));
}

#[divan::bench(sample_count = 5)]
fn lfz_load_256x256x32x32(b: Bencher) {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("big.lfz");
    lightfield::save(&path, big()).expect("save");
    b.bench(|| lightfield::load(&path).expect("load"));
}

/// The coherent look-ups read at a fixed view direction, as mip levels are
/// (`Slab::sample_sheared`, k = ½ as on a light texture): against `coherent_quadrilinear`.
#[divan::bench(args = [1, 2])]
fn coherent_quadrilinear_sheared(b: Bencher, threads: usize) {
    let slab = &big().slabs[0];
    let pool = pool(threads);
    let k = lumitex::glam::Vec2::splat(0.5);
    let cs = coherent();
    b.counter(ItemsCount::new(cs.len())).bench(|| {
        pool.install(|| {
            cs.par_chunks(4096)
                .map(|chunk| {
                    chunk.iter().fold(Vec4::ZERO, |acc, c| {
                        acc + slab.sample_sheared(c[0], c[1], c[2], c[3], k, Filter::Quadrilinear)
                    })
                })
                .reduce(|| Vec4::ZERO, |a, b| a + b)
        })
    });
}

/// A light texture's size (the benchmarks' fur, 128×128×16×16, 16 MiB), prepared.
fn medium() -> &'static LightField {
    static F: OnceLock<LightField> = OnceLock::new();
    F.get_or_init(|| {
        let lf = demo_field(Counts::new(128, 128, 16, 16)).expect("capture");
        lf.slabs[0].prepare();
        lf
    })
}

/// Building a 128×128×16×16 slab's UV mip levels (down to 1×1, what `--lod on` reads),
/// and its whole pyramid (`--lod full`), from a fresh copy each time: against
/// `lfz_load_128x128x16x16`, the cost of storing the levels instead (they are built in
/// memory; see ARCHITECTURE.md).
#[divan::bench(args = ["uv", "full"], sample_count = 10)]
fn pyramid_128x128x16x16(b: Bencher, which: &str) {
    use lumitex::lightfield::pyramid::{coarsest, Level, Pyramid};
    let s = &medium().slabs[0];
    let top = coarsest(s.counts());
    let upto = if which == "uv" {
        Level { uv: top.uv, st: 0 }
    } else {
        top
    };
    b.with_inputs(|| {
        let c = s.clone();
        c.prepare();
        c
    })
    .bench_refs(|c| Pyramid::new(c, upto).upto());
}

/// The same UV levels built from the slab vector-quantised (16384 codewords of 2×2×2×2):
/// taps read the codebook's 16-bit copy through the indices (against the plain slab's
/// `pyramid_128x128x16x16` "uv").
#[divan::bench(sample_count = 10)]
fn pyramid_128x128x16x16_vq(b: Bencher) {
    use lumitex::lightfield::pyramid::{coarsest, Level, Pyramid};
    static Q: OnceLock<lumitex::lightfield::Slab> = OnceLock::new();
    let q = Q.get_or_init(|| {
        let s = &medium().slabs[0];
        let vq =
            lumitex::lightfield::vq::VqSlab::encode(s.counts(), s.samples(), &Default::default())
                .expect("vq");
        lumitex::lightfield::Slab::from_vq(s.geometry, vq).expect("slab")
    });
    let upto = Level {
        uv: coarsest(q.counts()).uv,
        st: 0,
    };
    b.with_inputs(|| {
        let c = q.clone();
        c.prepare();
        c
    })
    .bench_refs(|c| Pyramid::new(c, upto).upto());
}

#[divan::bench(sample_count = 10)]
fn lfz_load_128x128x16x16(b: Bencher) {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("medium.lfz");
    lightfield::save(&path, medium()).expect("save");
    b.bench(|| lightfield::load(&path).expect("load"));
}
