//! Ray tracing and authoring benchmarks (divan): closest-hit rays per second through the
//! fur patch and through a triangle mesh with lumitex's BVH (`obvhs` CWBVH) against the
//! `bvh` crate (0.13) on the same primitives and intersection code, authoring a small
//! fur slab with and without shadow rays, and authoring at the default quality through
//! each traversal (bins, the grid; samples/s as the counter, so the two read as a ratio
//! from one run). Run: `cargo bench -p lumitex --bench trace`.

use std::sync::OnceLock;

use bvh::aabb::{Aabb, Bounded};
use bvh::bounding_hierarchy::BHShape;
use divan::counter::ItemsCount;
use divan::Bencher;
use lumitex::author::patch::{fur_scene, FurParams, Lighting};
use lumitex::author::request::{author, AuthorRequest, PatchKind};
use lumitex::glam::Vec3;
use lumitex::lightfield::{Counts, Ray};
use lumitex::rng::Rng;
use lumitex::trace::{Material, Mesh, Scene, SceneBuilder};
use nalgebra::{Point3, Vector3};

fn main() {
    divan::main();
}

fn fur() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| fur_scene(&FurParams::default(), &Lighting::default(), 0.3).build())
}

/// A UV sphere of 128×64 quads (16 384 triangles).
fn sphere() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| {
        let (nu, nv) = (128u32, 64u32);
        let mut m = Mesh::default();
        for j in 0..=nv {
            for i in 0..=nu {
                let (th, ph) = (
                    std::f32::consts::PI * j as f32 / nv as f32,
                    std::f32::consts::TAU * i as f32 / nu as f32,
                );
                m.positions.push(
                    Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * 0.4
                        + Vec3::new(0.5, 0.5, 0.4),
                );
            }
        }
        for j in 0..nv {
            for i in 0..nu {
                let a = j * (nu + 1) + i;
                m.triangles.push([a, a + 1, a + nu + 1]);
                m.triangles.push([a + 1, a + nu + 2, a + nu + 1]);
            }
        }
        let mut b = SceneBuilder::default();
        let mat = b.material(Material::plastic(Vec3::ONE));
        b.add_mesh(m, mat);
        b.build()
    })
}

/// Rays from above the patch down through it (as a capture's cameras see it).
fn rays() -> &'static [Ray] {
    static R: OnceLock<Vec<Ray>> = OnceLock::new();
    R.get_or_init(|| {
        (0..1 << 16)
            .map(|i| {
                let mut r = Rng::keyed(3, 4, i);
                let o = Vec3::new(r.next_f32() * 2.0 - 0.5, r.next_f32() * 2.0 - 0.5, 1.0);
                let t = Vec3::new(r.next_f32(), r.next_f32(), 0.0);
                Ray::new(o, t - o)
            })
            .collect()
    })
}

#[divan::bench(args = ["fur", "sphere"])]
fn closest_obvhs(b: Bencher, scene: &str) {
    let s = if scene == "fur" { fur() } else { sphere() };
    let rs = rays();
    b.counter(ItemsCount::new(rs.len())).bench(|| {
        rs.iter()
            .filter(|r| s.closest(r, 0.0, f32::INFINITY).is_some())
            .count()
    });
}

struct Leaf {
    lo: Vec3,
    hi: Vec3,
    index: usize,
    node: usize,
}

impl Bounded<f32, 3> for Leaf {
    fn aabb(&self) -> Aabb<f32, 3> {
        Aabb::with_bounds(
            Point3::new(self.lo.x, self.lo.y, self.lo.z),
            Point3::new(self.hi.x, self.hi.y, self.hi.z),
        )
    }
}

impl BHShape<f32, 3> for Leaf {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

#[divan::bench(args = ["fur", "sphere"])]
fn closest_bvh_crate(b: Bencher, scene: &str) {
    let s = if scene == "fur" { fur() } else { sphere() };
    let mut leaves: Vec<Leaf> = s
        .primitives()
        .iter()
        .enumerate()
        .map(|(index, p)| {
            let (lo, hi) = p.shape.bounds(s.meshes());
            Leaf {
                lo,
                hi,
                index,
                node: 0,
            }
        })
        .collect();
    let tree = bvh::bvh::Bvh::build(&mut leaves);
    let rs = rays();
    b.counter(ItemsCount::new(rs.len())).bench(|| {
        rs.iter()
            .filter(|r| {
                let q = bvh::ray::Ray::new(
                    Point3::new(r.origin.x, r.origin.y, r.origin.z),
                    Vector3::new(r.dir.x, r.dir.y, r.dir.z),
                );
                let mut best = f32::INFINITY;
                for l in tree.traverse_iterator(&q, &leaves) {
                    best = best.min(s.primitives()[l.index].shape.intersect_t(
                        s.meshes(),
                        r.origin,
                        r.dir,
                        0.0,
                        best,
                    ));
                }
                best.is_finite()
            })
            .count()
    });
}

#[divan::bench(args = [true, false], sample_count = 3)]
fn author_fur_64x64x8x8(b: Bencher, shadows: bool) {
    let mut req = AuthorRequest::new(PatchKind::named("fur").expect("fur"));
    req.counts = Counts::new(64, 64, 8, 8);
    req.spp = 1;
    req.lighting.shadows = shadows;
    b.counter(ItemsCount::new(req.counts.len()))
        .bench(|| author(&req, None).expect("author"));
}

/// The default fur at 48×48×16×16, 2×2 samples, mapped shadows, through each traversal
/// (the same field either way, tested in `tests/author.rs`).
#[divan::bench(args = ["bins", "grid"], sample_count = 3)]
fn author_fur_48x48x16x16_traversal(b: Bencher, traversal: &str) {
    use lumitex::author::request::{author_with, AuthorOptions};
    let mut req = AuthorRequest::new(PatchKind::named("fur").expect("fur"));
    req.counts = Counts::new(48, 48, 16, 16);
    let opts = AuthorOptions {
        traversal: traversal.parse().expect("traversal"),
        ..Default::default()
    };
    b.counter(ItemsCount::new(req.counts.len()))
        .bench(|| author_with(&req, None, opts).expect("author"));
}
