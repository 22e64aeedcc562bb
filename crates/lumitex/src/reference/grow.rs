//! Growing a patch's primitives over a surface: the geometry a light texture stands for
//! (thesis 4.1). Tile (i, j) maps the patch's UV rectangle onto the surface coordinates
//! O = ((i, j) + L)/tiles, L the tile-local patch position — exactly the tiling map the
//! renderer inverts — and a point at patch position (x, y) and height z goes to
//!
//!   P(O(x, y)) + z·σ·N(O(x, y)),
//!
//! σ the binding's texture depth scale (scale map × placement scale, the σ of the tiling
//! frame). Under an ST displacement d(s, t) (thesis 3.2) everything at height z is first
//! sheared by −(z/h)·d·S (h the ST plane's height, S its size: `docs/reference.md` derives
//! it). Strands are split into segments so that they bend with the surface (see
//! [`segments_for`]).

use glam::{Vec2, Vec3};

use super::charts::Charts;
use crate::animate::DisplacementField;
use crate::author::patch::PatchPrimitives;
use crate::surface::{ScaleMap, Surface, SurfacePoint};
use crate::texture::Placement;
use crate::trace::{Cone, Material, SceneBuilder, Shape};

/// Everything that places one object's patch on its surface.
pub struct Binding<'a> {
    pub surface: &'a Surface,
    pub placement: Placement,
    pub tiles: Vec2,
    /// The light field's UV rectangle in the patch (origin, size): (0, 0), (1, 1) unless
    /// cropped.
    pub uv_origin: Vec2,
    pub uv_size: Vec2,
    /// The ST plane's height and size (light field units), for the warp's shear.
    pub st_height: f32,
    pub st_size: Vec2,
    pub scale: ScaleMap,
    pub field: Option<&'a dyn DisplacementField>,
    pub time: f32,
    /// Direction towards the light in the patch's tangent space (the light it was
    /// authored under), for the baked-light reference.
    pub tangent_light: Vec3,
}

/// What the renderer needs to know of a grown segment (indexed by the primitive's
/// `object`).
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    /// The grown strand it belongs to (a strand does not shadow itself).
    pub strand: u32,
    /// The patch object (hair) whose per-object textures it reads.
    pub texture: u32,
    /// Index into the reference scene's materials.
    pub material: u32,
    /// Which object of the scene.
    pub group: u32,
    /// The part [v0, v1] of its patch cone's v (base → tip) the segment covers.
    pub v0: f32,
    pub v1: f32,
    /// Its ends in the patch's tangent space (for 3D procedural textures).
    pub a: Vec3,
    pub b: Vec3,
    /// The authoring light carried into the world by the tangent frame at the segment's
    /// root (the baked-light reference).
    pub baked_light: Vec3,
}

/// Most degrees the surface normal may turn along one segment.
pub const MAX_TURN_DEG: f32 = 2.0;
/// Most segments per patch cone.
pub const MAX_SEGMENTS: usize = 16;

/// Segments for a strand whose surface normal turns by `turn` radians from base to tip:
/// one per [`MAX_TURN_DEG`]. A straight chord between two points of a strand that follows
/// the surface with curvature κ deviates from it by at most L²κ/8 = L·Δθ/8 for a segment
/// of length L turning by Δθ: for Δθ = 2° and the longest default hair (0.18 world units
/// on the teapot), 0.0008 units — a sixteenth of a pixel of the 500×420 Fig 5.2 frame
/// (0.013 units per pixel at the teapot).
pub fn segments_for(turn: f32) -> usize {
    ((turn.to_degrees() / MAX_TURN_DEG).ceil() as usize).clamp(1, MAX_SEGMENTS)
}

/// A point of the patch placed in the world: its position, the world radius per patch
/// unit of radius, and the surface normal under it.
#[derive(Clone, Copy)]
struct Placed {
    p: Vec3,
    stretch: f32,
    n: Vec3,
    /// The surface point under it (object space).
    under: SurfacePoint,
}

impl Binding<'_> {
    /// Places patch point `q` of tile `tile`, for a strand rooted in chart `home`.
    fn place(&self, charts: &Charts, home: usize, tile: Vec2, q: Vec3) -> Placed {
        let mut l = (q.truncate() - self.uv_origin) / self.uv_size;
        if let Some(f) = self.field {
            // The warp as a shear (docs/reference.md): a point at height z moves by
            // −(z/h)·d, d the ST displacement at the surface's field coordinates there
            // (× tiles), carried into the tile's axes — as the light texture renderer
            // reads it, periodic over the surface's wraps.
            let f = crate::animate::fields::over_surface(f, self.surface.wraps(), self.tiles);
            let (g, axes) = if self.surface.field_is_o() {
                (tile + l, glam::Mat2::IDENTITY)
            } else {
                let under = charts.point(home, (tile + l) / self.tiles);
                (under.f * self.tiles, under.f_axes)
            };
            let d = axes * f.displace(g.x, g.y, self.time) * self.st_size;
            l -= d * (q.z / self.st_height) / self.uv_size;
        }
        let o = (tile + l) / self.tiles;
        let sp = charts.point(home, o);
        let sigma = self.scale.at(sp.p);
        let p = sp.p + sp.n * (q.z * sigma);
        let du = sp.dpdu.length() / (self.tiles.x * self.uv_size.x);
        let dv = sp.dpdv.length() / (self.tiles.y * self.uv_size.y);
        Placed {
            p: self.placement.position_to_world(p),
            stretch: (du * dv).sqrt() * self.placement.scale,
            n: self.placement.rotate(sp.n),
            under: sp,
        }
    }

    /// The authoring light through the tangent frame (dP/dO_u/tiles, dP/dO_v/tiles, σN)
    /// at object-space surface point `sp`, in the world.
    pub fn frame_light(&self, sp: &SurfacePoint) -> Vec3 {
        let (n, t, pl) = (
            self.tiles * self.uv_size,
            self.tangent_light,
            &self.placement,
        );
        let w = sp.dpdu / n.x * t.x + sp.dpdv / n.y * t.y + sp.n * (self.scale.at(sp.p) * t.z);
        pl.rotate(w).normalize_or(pl.rotate(sp.n))
    }
}

/// Counts of what [`grow`] added.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Grown {
    pub strands: u64,
    pub segments: u64,
}

/// Grows one period of a patch (`prims`, in tangent space) over every tile of a binding,
/// adding the segments to `scene` (world space) with their [`Segment`]s in `segments`;
/// `group` names the object, `strand_base` the first free strand id. Returns the counts
/// and the next free strand id.
pub fn grow(
    b: &Binding,
    prims: &PatchPrimitives,
    group: u32,
    strand_base: u32,
    scene: &mut SceneBuilder,
    segments: &mut Vec<Segment>,
) -> (Grown, u32) {
    let charts = Charts::new(b.surface);
    let material_base = scene.materials.len() as u32;
    for m in &prims.strands.materials {
        scene.materials.push(m.clone());
    }
    // Strands of the patch: one id per patch object; a grown strand is (tile, object).
    let objects = prims
        .strands
        .prims
        .iter()
        .map(|p| p.object)
        .filter(|&o| o != u32::MAX)
        .max()
        .map_or(1, |m| m + 1);
    let mut count = Grown::default();
    let mut strands_seen = std::collections::HashSet::new();
    let tiles_x = b.tiles.x.ceil() as i64 + 4;
    let tile_id = |i: i64, j: i64| ((j + 2) * tiles_x + (i + 2)) as u64;
    let mut max_strand = strand_base;
    for home in 0..charts.len() {
        let (lo, hi) = charts.bounds(home);
        // Tiles that can hold a root in this chart: a root may sit outside its tile's
        // [0, 1)² (a grass blade's upper segment, a wicker segment), so one tile more.
        let (i0, i1) = (
            (lo.x * b.tiles.x).floor() as i64 - 1,
            (hi.x * b.tiles.x).ceil() as i64 + 1,
        );
        let (j0, j1) = (
            (lo.y * b.tiles.y).floor() as i64 - 1,
            (hi.y * b.tiles.y).ceil() as i64 + 1,
        );
        for j in j0..j1 {
            for i in i0..i1 {
                let tile = Vec2::new(i as f32, j as f32);
                for prim in &prims.strands.prims {
                    let Shape::Cone(c) = prim.shape else { continue };
                    let a = c.base;
                    let top = c.base + c.axis * c.height;
                    let l = (a.truncate() - b.uv_origin) / b.uv_size;
                    if !charts.owns(home, (tile + l) / b.tiles) {
                        continue;
                    }
                    let strand_key = tile_id(i, j) * objects as u64 + prim.object as u64;
                    let strand = strand_base + (strand_key as u32);
                    max_strand = max_strand.max(strand + 1);
                    // A strand grown on this chart in this tile (the teapot's body, handle
                    // and spout share O, so the same key grows once on each).
                    if strands_seen.insert((home, strand_key)) {
                        count.strands += 1;
                    }
                    let pa = b.place(&charts, home, tile, a);
                    let pb = b.place(&charts, home, tile, top);
                    let n = segments_for(pa.n.angle_between(pb.n));
                    let light = b.frame_light(&pa.under);
                    let mut prev = (pa.p, pa.stretch * c.r0, 0.0f32);
                    for k in 1..=n {
                        let f = k as f32 / n as f32;
                        let q = a.lerp(top, f);
                        let pk = if k == n {
                            pb
                        } else {
                            b.place(&charts, home, tile, q)
                        };
                        let r = (c.r0 + (c.r1 - c.r0) * f) * pk.stretch;
                        if (pk.p - prev.0).length_squared() > 1e-16 {
                            segments.push(Segment {
                                strand,
                                texture: prim.object,
                                material: material_base + prim.material,
                                group,
                                v0: prev.2,
                                v1: f,
                                a: a.lerp(top, prev.2),
                                b: q,
                                baked_light: light,
                            });
                            scene.add(
                                Shape::Cone(Cone::new(prev.0, pk.p, prev.1, r, false)),
                                material_base + prim.material,
                                (segments.len() - 1) as u32,
                            );
                            count.segments += 1;
                        }
                        prev = (pk.p, r, f);
                    }
                }
            }
        }
    }
    (count, max_strand)
}

/// The floor material of a patch, or a matte one of `base` when it has none.
pub fn floor_material(prims: &PatchPrimitives, base: Vec3) -> Material {
    prims.floor.clone().unwrap_or_else(|| Material::matte(base))
}
