//! The ray tracer lumitex authors its light fields with (thesis 3.1.1 used BMRT): mixed
//! primitives under one BVH (`obvhs` CWBVH), front-to-back compositing through surfaces
//! with procedural opacity, RenderMan-like shaders, Kajiya-Kay hair, lights with shadow
//! rays attenuated by opacity.

mod grid;
pub mod parallel;
pub mod shade;
pub mod shadowmap;
pub mod shape;

use glam::{Vec3, Vec3A, Vec4};
use obvhs::cwbvh::CwBvh;

pub use parallel::ParallelView;
pub use shade::{Colour, ColourSpline, Light, Material, Opacity, Shader};
pub use shape::{Cone, Hit, Mesh, Shape};

use crate::lightfield::Ray;

/// Items grouped by bin in compressed rows, the layout of the grid's cells and of a
/// parallel view's bins: bin k holds `items[first[k]..first[k + 1]]`, in the order
/// `each` puts them. `each(rows)` must call [`Rows::put`] for the same (bin, item) pairs
/// in the same order every time: once to count, once to fill. `None` (nothing filled)
/// past `limit` pairs.
fn compressed_rows(
    bins: usize,
    limit: usize,
    each: impl Fn(&mut Rows),
) -> Option<(Vec<u32>, Vec<u32>)> {
    let mut rows = Rows {
        counting: true,
        next: vec![0u32; bins + 1],
        items: Vec::new(),
        total: 0,
    };
    each(&mut rows);
    if rows.total > limit {
        return None;
    }
    // Counts at k + 1 become each row's start at k.
    for i in 1..rows.next.len() {
        rows.next[i] += rows.next[i - 1];
    }
    let first = rows.next.clone();
    rows.counting = false;
    rows.items = vec![0u32; rows.total];
    each(&mut rows);
    Some((first, rows.items))
}

/// The pass [`compressed_rows`] hands its caller: counting, then filling.
struct Rows {
    counting: bool,
    /// Counting: each bin's count, at k + 1; filling: where bin k's next item goes.
    next: Vec<u32>,
    items: Vec<u32>,
    total: usize,
}

impl Rows {
    /// Puts `item` in bin `k`.
    #[inline]
    fn put(&mut self, k: usize, item: u32) {
        if self.counting {
            self.next[k + 1] += 1;
            self.total += 1;
        } else {
            self.items[self.next[k] as usize] = item;
            self.next[k] += 1;
        }
    }
}

/// A primitive: its shape, material and object (per-object procedural texture offset).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    pub shape: Shape,
    pub material: u32,
    pub object: u32,
    /// Seen by camera rays; `false` for shadow casters only ([`SceneBuilder::add_shadow_caster`]).
    pub camera: bool,
}

/// What a scene is made of, before the BVH is built.
#[derive(Clone, Debug, Default)]
pub struct SceneBuilder {
    pub prims: Vec<Primitive>,
    pub meshes: Vec<Mesh>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub ambient: Vec3,
}

impl SceneBuilder {
    pub fn material(&mut self, m: Material) -> u32 {
        self.materials.push(m);
        self.materials.len() as u32 - 1
    }
    pub fn add(&mut self, shape: Shape, material: u32, object: u32) {
        self.prims.push(Primitive {
            shape,
            material,
            object,
            camera: true,
        });
    }
    /// Adds a primitive that casts shadows but is not seen by camera rays (the fur around
    /// an edge light field's strip, which shadows it in the world).
    pub fn add_shadow_caster(&mut self, shape: Shape, material: u32, object: u32) {
        self.prims.push(Primitive {
            shape,
            material,
            object,
            camera: false,
        });
    }
    /// Adds every triangle of a mesh.
    pub fn add_mesh(&mut self, mesh: Mesh, material: u32) {
        let id = self.meshes.len() as u32;
        for i in 0..mesh.triangles.len() as u32 {
            self.add(Shape::Triangle { mesh: id, index: i }, material, id);
        }
        self.meshes.push(mesh);
    }
    /// Builds the BVH.
    pub fn build(self) -> Scene {
        struct B<'a>(&'a Primitive, &'a [Mesh]);
        impl obvhs::Boundable for B<'_> {
            fn aabb(&self) -> obvhs::aabb::Aabb {
                // Pad flat boxes (a quad in a coordinate plane) so slab tests cannot miss.
                let (lo, hi) = self.0.shape.bounds(self.1);
                let pad = Vec3::splat(1e-5 * (hi - lo).max_element().max(1e-3));
                obvhs::aabb::Aabb::new(Vec3A::from(lo - pad), Vec3A::from(hi + pad))
            }
        }
        let boxes: Vec<B> = self.prims.iter().map(|p| B(p, &self.meshes)).collect();
        let bounds = boxes
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), b| {
                let a = obvhs::Boundable::aabb(b);
                (lo.min(Vec3::from(a.min)), hi.max(Vec3::from(a.max)))
            });
        let bvh = if boxes.is_empty() {
            None
        } else {
            Some(obvhs::cwbvh::builder::build_cwbvh(
                &boxes,
                obvhs::BvhBuildParams::medium_build(),
                &mut Default::default(),
            ))
        };
        drop(boxes);
        // Reorder primitives into BVH order, so leaves index them directly.
        let prims = match &bvh {
            Some(b) => b
                .primitive_indices
                .iter()
                .map(|&i| self.prims[i as usize])
                .collect(),
            None => Vec::new(),
        };
        Scene {
            prims,
            meshes: self.meshes,
            materials: self.materials,
            lights: self.lights,
            ambient: self.ambient,
            bvh,
            bounds,
            shadows: true,
            max_layers: 64,
            grid: None,
            shadow_map: None,
        }
    }
}

/// A scene ready for ray queries.
pub struct Scene {
    prims: Vec<Primitive>,
    meshes: Vec<Mesh>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub ambient: Vec3,
    bvh: Option<CwBvh>,
    /// The box around every primitive (empty: lo > hi).
    bounds: (Vec3, Vec3),
    /// Trace shadow rays (attenuated by opacity) towards every light.
    pub shadows: bool,
    /// Most surfaces composited along one ray.
    pub max_layers: u32,
    /// The uniform grid camera and shadow rays march instead of the BVH
    /// ([`Scene::with_grid`]).
    grid: Option<grid::Grid>,
    /// Shadows of the distant light it was made for, looked up instead of traced
    /// ([`Scene::with_shadow_map`]).
    shadow_map: Option<shadowmap::ShadowMap>,
}

/// Lights that shade a point (more are ignored).
pub const MAX_LIGHTS: usize = 8;

/// Transmittance below which compositing stops.
const OPAQUE: f32 = 1e-3;

impl Scene {
    /// The scene with a uniform grid beside its BVH, which [`Scene::radiance`],
    /// [`Scene::radiance_relit`] and the transmittance queries then march front to back,
    /// stopping where the ray is opaque (`trace::grid`): the same primitives intersected
    /// by the same code, the same hits in the same order, so camera rays give the same
    /// radiance to the bit; a shadow ray multiplies the same factors in ray order instead
    /// of the BVH's (within a few ulps). The fast path for authoring light textures.
    pub fn with_grid(mut self) -> Self {
        self.grid = grid::Grid::build(&self.prims, &self.meshes, self.bounds);
        self
    }

    /// The scene with shadows of `map`'s light read from the map (`trace::shadowmap`)
    /// instead of traced; other lights' shadows are still traced.
    pub fn with_shadow_map(mut self, map: shadowmap::ShadowMap) -> Self {
        self.shadow_map = Some(map);
        self
    }

    pub fn primitives(&self) -> &[Primitive] {
        &self.prims
    }
    pub fn meshes(&self) -> &[Mesh] {
        &self.meshes
    }

    /// Nearest hit with t in (tmin, tmax), through the BVH.
    pub fn closest(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        // `+ 0.0` turns −0.0 components into +0.0: obvhs picks the traversal octant from
        // the sign bits and misses every box for a direction like (−0, −0, −1).
        let r = obvhs::ray::Ray::new(
            Vec3A::from(ray.origin),
            Vec3A::from(ray.dir + Vec3::ZERO),
            tmin,
            tmax,
        );
        let mut hit = obvhs::ray::RayHit::none();
        let (o, d) = (ray.origin, ray.dir);
        if bvh.ray_traverse(r, &mut hit, |r, id| {
            self.prims[id]
                .shape
                .intersect_t(&self.meshes, o, d, r.tmin, r.tmax)
        }) {
            let id = hit.primitive_id as usize;
            Some(
                self.prims[id]
                    .shape
                    .hit(&self.meshes, o, d, hit.t, id as u32),
            )
        } else {
            None
        }
    }

    /// Nearest hit by testing every primitive (the reference for the BVH).
    pub fn closest_brute_force(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (mut best, mut id) = (tmax, usize::MAX);
        for (i, p) in self.prims.iter().enumerate() {
            let t = p
                .shape
                .intersect_t(&self.meshes, ray.origin, ray.dir, tmin, best);
            if t < best {
                best = t;
                id = i;
            }
        }
        (id != usize::MAX).then(|| {
            self.prims[id]
                .shape
                .hit(&self.meshes, ray.origin, ray.dir, best, id as u32)
        })
    }

    /// Fraction of light that passes from `p` along `dir` for distance `dist`, through
    /// surfaces of partial opacity (front to back, until transmittance is negligible).
    pub fn transmittance(&self, p: Vec3, dir: Vec3, dist: f32) -> f32 {
        self.transmittance_skipping(p, dir, dist, None)
    }

    /// [`Scene::transmittance`], ignoring surfaces of object `skip`: a strand built of
    /// cone segments (a hair, a wicker strand, a grass blade) does not shadow itself —
    /// its own facing is in N·L — and skipping it avoids shadow acne where segments join.
    pub fn transmittance_skipping(&self, p: Vec3, dir: Vec3, dist: f32, skip: Option<u32>) -> f32 {
        self.transmittance_with(
            p,
            dir,
            dist,
            |prim| {
                skip.is_some() && skip == Some(prim.object) && matches!(prim.shape, Shape::Cone(_))
            },
            |prim, h| self.materials[prim.material as usize].opacity_at(h.p, h.uv, prim.object),
        )
    }

    /// Fraction of light that passes from `p` along `dir` for distance `dist`: primitives
    /// `ignore` names are not even intersected, and `opacity` says how opaque each other
    /// one met is at its hit (0 lets it pass too): the general form of
    /// [`Scene::transmittance`] for callers that keep their own per-primitive data (the
    /// reference renderer's grown strands).
    pub fn transmittance_with(
        &self,
        p: Vec3,
        dir: Vec3,
        dist: f32,
        ignore: impl Fn(&Primitive) -> bool,
        opacity: impl Fn(&Primitive, &Hit) -> f32,
    ) -> f32 {
        // Transmittance is a product, so the order of the hits does not matter: one
        // traversal visits every primitive on the segment once, until the light is
        // blocked. `one` takes a primitive and says whether to go on.
        let mut tr = 1.0f32;
        let mut one = |id: usize, tmin: f32, tmax: f32| {
            let prim = &self.prims[id];
            if ignore(prim) {
                return true;
            }
            let t = prim.shape.intersect_t(&self.meshes, p, dir, tmin, tmax);
            if t.is_finite() {
                let h = prim.shape.hit(&self.meshes, p, dir, t, id as u32);
                tr *= 1.0 - opacity(prim, &h).clamp(0.0, 1.0);
            }
            tr >= OPAQUE
        };
        let marched = self.grid.as_ref().is_some_and(|g| {
            grid::SHADOW.with(|m| {
                let Ok(mut mb) = m.try_borrow_mut() else {
                    return false;
                };
                mb.next_ray(self.prims.len());
                g.march(p, dir, 1e-4, dist, |ids, _| {
                    ids.iter()
                        .all(|&id| !mb.first_visit(id) || one(id as usize, 1e-4, dist))
                });
                true
            })
        });
        if !marched {
            let Some(bvh) = self.bvh.as_ref() else {
                return 1.0;
            };
            // The closure reports "no hit" (∞) so nothing is culled, until the light is
            // blocked: then it reports a hit at tmin, which shrinks the ray to nothing and
            // ends the traversal early.
            let r = obvhs::ray::Ray::new(Vec3A::from(p), Vec3A::from(dir + Vec3::ZERO), 1e-4, dist);
            let mut hit = obvhs::ray::RayHit::none();
            let mut blocked = false;
            bvh.ray_traverse(r, &mut hit, |r, id| {
                if blocked || !one(id, r.tmin, r.tmax) {
                    blocked = true;
                    return r.tmin;
                }
                f32::INFINITY
            });
        }
        if tr < OPAQUE {
            0.0
        } else {
            tr
        }
    }

    /// The ray moved forward along itself to where it enters the scene's box: a ray from
    /// far away (a camera at infinity starts 100 units out) meets thin hairs with the
    /// precision of its own origin — from 100 units, cone hits lost enough of it that
    /// hairs were missed (a fur patch seen from a plane at infinity came out 30 % too
    /// bright). The same ray otherwise: directions and hits are unchanged.
    pub(crate) fn started_at_the_bounds(&self, ray: &Ray) -> Ray {
        let (lo, hi) = self.bounds;
        let inv = ray.dir.recip();
        let (a, b) = ((lo - ray.origin) * inv, (hi - ray.origin) * inv);
        let enter = a.min(b).max_element();
        // Step back a little so a surface on the box's face is still met in front.
        let t0 = enter - 1e-3 * (hi - lo).max_element();
        if t0.is_finite() && t0 > 0.0 {
            Ray::new(ray.origin + ray.dir * t0, ray.dir)
        } else {
            *ray
        }
    }

    /// Every primitive seen by camera rays that the ray meets in (tmin, tmax), nearest
    /// first, as (t, primitive): each primitive once (its nearest crossing), so a hair's
    /// opacity counts once; shadow casters ([`SceneBuilder::add_shadow_caster`]) are left
    /// out before they are intersected.
    pub fn hits_along(&self, ray: &Ray, tmin: f32, tmax: f32, out: &mut Vec<(f32, u32)>) {
        out.clear();
        let Some(bvh) = self.bvh.as_ref() else { return };
        let r = obvhs::ray::Ray::new(
            Vec3A::from(ray.origin),
            Vec3A::from(ray.dir + Vec3::ZERO),
            tmin,
            tmax,
        );
        bvh.ray_traverse_anyhit(r, |r, id| {
            let prim = &self.prims[id];
            if !prim.camera {
                return;
            }
            let t = prim
                .shape
                .intersect_t(&self.meshes, ray.origin, ray.dir, r.tmin, r.tmax);
            if t.is_finite() {
                out.push((t, id as u32));
            }
        });
        out.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    }

    /// Front-to-back compositing along a ray: every surface met (each primitive once,
    /// nearest first, at most `max_layers`) with its opacity α > 0 is handed to `layer`
    /// with its weight T·α, then T *= 1 − α, until T is negligible. Returns the final T
    /// (alpha = 1 − T). The one loop under [`Scene::radiance`] and
    /// [`Scene::radiance_relit`].
    fn composite(
        &self,
        ray: &Ray,
        view: Option<&ParallelView>,
        mut layer: impl FnMut(&Layer, f32),
    ) -> f32 {
        let ray = &self.started_at_the_bounds(ray);
        let v = -ray.dir.normalize_or_zero();
        let mut state = Behind::default();
        let mut one = |t: f32, id: u32| self.take_layer(ray, v, t, id, &mut state, &mut layer);
        let binned = view.is_some_and(|view| {
            grid::CAMERA.with(|cell| {
                let Ok(mut guard) = cell.try_borrow_mut() else {
                    return false;
                };
                view.hits(&self.prims, &self.meshes, ray, &mut guard.1, &mut one)
            })
        });
        if !binned && !self.march_hits(ray, &mut one) {
            let mut hits = Vec::with_capacity(32);
            self.hits_along(ray, 0.0, f32::INFINITY, &mut hits);
            for &(t, id) in &hits {
                if !one(t, id) {
                    break;
                }
            }
        }
        state.transmittance()
    }

    /// One hit of a ray (started at the bounds, `v` = −its unit direction) in
    /// compositing order: handed to `layer` with its weight T·α unless the layers are
    /// used up or it is transparent there, then T *= 1 − α. False once the ray is done
    /// (no layers left, or opaque).
    #[inline]
    fn take_layer(
        &self,
        ray: &Ray,
        v: Vec3,
        t: f32,
        id: u32,
        state: &mut Behind,
        layer: &mut impl FnMut(&Layer, f32),
    ) -> bool {
        if state.taken == self.max_layers {
            return false;
        }
        state.taken += 1;
        let prim = &self.prims[id as usize];
        let m = &self.materials[prim.material as usize];
        let h = prim
            .shape
            .hit_with(&self.meshes, ray.origin, ray.dir, t, id, m.reads_u());
        let a = m.opacity_at(h.p, h.uv, prim.object);
        if a <= 0.0 {
            return true;
        }
        let n = if h.n.dot(v) < 0.0 { -h.n } else { h.n };
        let tangent = h.dpdv.normalize_or(n);
        let l = Layer {
            prim,
            m,
            p: h.p,
            cs: m.colour_at(h.p, h.uv, prim.object),
            frame: shade::ShadingFrame { n, tangent, v },
        };
        layer(&l, state.tr * a);
        state.tr *= 1.0 - a;
        state.tr >= OPAQUE
    }

    /// [`Scene::composite`] for up to [`parallel::LANES`] rays of bin `bin` of `view`,
    /// already started at the bounds: the same layers handed to `layer` (with the ray's
    /// lane) in the same order per ray, the bin walked once for all of them.
    fn composite_packet(
        &self,
        view: &ParallelView,
        bin: usize,
        rays: &[Ray],
        pending: &mut [Vec<(f32, u32)>; parallel::LANES],
        mut layer: impl FnMut(usize, &Layer, f32),
    ) -> [f32; parallel::LANES] {
        let v = -rays[0].dir.normalize_or_zero();
        let mut states = [Behind::default(); parallel::LANES];
        let mut one = |lane: usize, t: f32, id: u32| {
            let mut to_lane = |l: &Layer, w: f32| layer(lane, l, w);
            self.take_layer(&rays[lane], v, t, id, &mut states[lane], &mut to_lane)
        };
        view.hits_packet(&self.prims, &self.meshes, bin, rays, pending, &mut one);
        states.map(|s| s.transmittance())
    }

    /// The camera-visible hits of `ray` (t > 0) handed to `f` nearest first, as
    /// [`Scene::hits_along`] lists them, through the grid's march: the hits of each cell are
    /// handed out once every hit before the cell's exit is known, and the march stops when
    /// `f` says so. `false` (nothing handed out) without a grid.
    fn march_hits(&self, ray: &Ray, f: &mut impl FnMut(f32, u32) -> bool) -> bool {
        let Some(g) = self.grid.as_ref() else {
            return false;
        };
        grid::CAMERA.with(|cell| {
            let Ok(mut guard) = cell.try_borrow_mut() else {
                return false;
            };
            let (mb, pending) = &mut *guard;
            mb.next_ray(self.prims.len());
            pending.clear();
            let (o, d) = (ray.origin, ray.dir);
            let mut go = true;
            g.march(o, d, 0.0, f32::INFINITY, |ids, exit| {
                for &id in ids {
                    let prim = &self.prims[id as usize];
                    if prim.camera && mb.first_visit(id) {
                        let t = prim
                            .shape
                            .intersect_t(&self.meshes, o, d, 0.0, f32::INFINITY);
                        if t.is_finite() {
                            pending.push((t, id));
                        }
                    }
                }
                // Nearest last, so the ready ones pop off in (t, id) order.
                pending.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));
                while let Some(&(t, id)) = pending.last() {
                    if t >= exit {
                        break;
                    }
                    pending.pop();
                    if !f(t, id) {
                        go = false;
                        return false;
                    }
                }
                true
            });
            while go {
                match pending.pop() {
                    Some((t, id)) => go = f(t, id),
                    None => break,
                }
            }
            true
        })
    }

    /// What a ray's layers share about light `l`: whether the shadow map serves it,
    /// and for a distant light its half vector with the ray's `v` ([`shade::Lit`]).
    fn towards_light(&self, l: &Light, v: Vec3) -> RayLight {
        let mapped = match (&self.shadow_map, l) {
            (Some(m), Light::Distant { to_light, .. }) => {
                to_light.normalize().dot(m.to_light) > 1.0 - 1e-6
            }
            _ => false,
        };
        let half = match l {
            Light::Distant { to_light, .. } => Some(shade::Lit::new(*to_light, Vec3::ZERO, v).half),
            Light::Point { .. } => None,
        };
        RayLight { mapped, half }
    }

    /// Light arriving at a layer from `l` after shadowing, or `None` when none arrives
    /// (constant shaders take no light); `at` is [`Scene::towards_light`] for the ray.
    fn arriving(&self, layer: &Layer, l: &Light, at: &RayLight) -> Option<shade::Lit> {
        if matches!(layer.m.shader, Shader::Constant) {
            return None;
        }
        let (dir, dist, c) = l.towards(layer.p);
        let own = matches!(layer.prim.shape, Shape::Cone(_)).then_some(layer.prim.object);
        let shadow = match (self.shadows, &self.shadow_map) {
            (false, _) => 1.0,
            (true, Some(m)) if at.mapped => m.at(layer.p),
            (true, _) => {
                self.transmittance_skipping(layer.p + layer.frame.n * 1e-4, dir, dist, own)
            }
        };
        (shadow > 0.0).then(|| {
            let mut lit = match at.half {
                Some(half) => shade::Lit {
                    dir,
                    intensity: c,
                    half,
                },
                None => shade::Lit::new(dir, c, layer.frame.v),
            };
            lit.intensity = c * shadow;
            lit
        })
    }

    /// Radiance along a ray as linear premultiplied RGBA: surfaces are shaded and
    /// composited front to back, C += T·α·colour, T *= 1 − α, until T is negligible or
    /// `max_layers` surfaces (each primitive counted once); alpha = 1 − T.
    pub fn radiance(&self, ray: &Ray) -> Vec4 {
        self.radiance_in(None, ray)
    }

    /// The primitives of `self` seen by rays along `dir` that cross the finite `plane`
    /// within plane coordinates `window`, sorted nearest first and binned over the
    /// window's image across the rays, about `per_bin` of `samples[0]`×`samples[1]`
    /// points spread evenly over the window (a capture's UV samples) to a bin
    /// (`trace::parallel`): an ST camera at
    /// infinity's rays, traced through it by [`Scene::radiance_in`]. `None` where no view
    /// can be made (rays parallel to the plane, a plane at infinity, lists beyond the size
    /// limit).
    pub fn parallel_view(
        &self,
        dir: Vec3,
        plane: &crate::lightfield::Plane,
        window: (glam::Vec2, glam::Vec2),
        samples: [u32; 2],
        per_bin: f32,
    ) -> Option<ParallelView> {
        ParallelView::build(
            &self.prims,
            &self.meshes,
            dir,
            plane,
            window,
            samples,
            per_bin,
        )
    }

    /// [`Scene::radiance`], finding the ray's surfaces through `view` when the ray is one
    /// of the view's (its direction, inside its window; [`Scene::parallel_view`]): the
    /// same hits in the same order, so the same radiance to the bit. Other rays, or no
    /// view, go through the grid (or the BVH).
    pub fn radiance_in(&self, view: Option<&ParallelView>, ray: &Ray) -> Vec4 {
        let mut colour = Vec3::ZERO;
        let lights = &self.lights[..self.lights.len().min(MAX_LIGHTS)];
        let v = -ray.dir.normalize_or_zero();
        let mut at = [RayLight::default(); MAX_LIGHTS];
        for (a, l) in at.iter_mut().zip(lights) {
            *a = self.towards_light(l, v);
        }
        let tr = self.composite(ray, view, |layer, w| {
            let lit = lights
                .iter()
                .zip(&at)
                .filter_map(|(l, a)| self.arriving(layer, l, a));
            colour += layer.reflect(self.ambient, lit) * w;
        });
        colour.extend(1.0 - tr)
    }

    /// [`Scene::radiance_in`] of every ray of `rays` into `out` (one value per ray), to
    /// the bit: the rays of `view` that fall in one bin walk it together, up to
    /// `parallel::LANES` at a time (a capture's neighbouring rays mostly share their
    /// bin and its hairs).
    pub fn radiance_batch(&self, view: Option<&ParallelView>, rays: &[Ray], out: &mut [Vec4]) {
        debug_assert_eq!(rays.len(), out.len());
        let Some(view) = view else {
            for (ray, o) in rays.iter().zip(out.iter_mut()) {
                *o = self.radiance_in(None, ray);
            }
            return;
        };
        // Step 1: each ray started at the bounds, as compositing starts it, and its bin;
        // rays that are not the view's go the single ray's way.
        let started: Vec<Ray> = rays.iter().map(|r| self.started_at_the_bounds(r)).collect();
        let mut order: Vec<(u32, u32)> = Vec::with_capacity(rays.len());
        for (i, r) in started.iter().enumerate() {
            match view.bin_for(r) {
                Some(k) => order.push((k as u32, i as u32)),
                None => out[i] = self.radiance_in(Some(view), &rays[i]),
            }
        }
        // Step 2: by bin, and in packets within a bin.
        order.sort_unstable();
        let lights = &self.lights[..self.lights.len().min(MAX_LIGHTS)];
        let mut pending: [Vec<(f32, u32)>; parallel::LANES] = Default::default();
        let mut packet = Vec::with_capacity(parallel::LANES);
        for group in order.chunk_by(|a, b| a.0 == b.0) {
            for chunk in group.chunks(parallel::LANES) {
                packet.clear();
                packet.extend(chunk.iter().map(|&(_, i)| started[i as usize]));
                // The rays share their direction, so their viewer direction and lights.
                let v = -packet[0].dir.normalize_or_zero();
                let mut at = [RayLight::default(); MAX_LIGHTS];
                for (a, l) in at.iter_mut().zip(lights) {
                    *a = self.towards_light(l, v);
                }
                let mut colour = [Vec3::ZERO; parallel::LANES];
                let tr = self.composite_packet(
                    view,
                    chunk[0].0 as usize,
                    &packet,
                    &mut pending,
                    |lane, layer, w| {
                        let lit = lights
                            .iter()
                            .zip(&at)
                            .filter_map(|(l, a)| self.arriving(layer, l, a));
                        colour[lane] += layer.reflect(self.ambient, lit) * w;
                    },
                );
                for (lane, &(_, i)) in chunk.iter().enumerate() {
                    out[i as usize] = colour[lane].extend(1.0 - tr[lane]);
                }
            }
        }
    }

    /// Radiance along a ray under each of several key lights at once (relightable capture,
    /// [`crate::relight`]): `out[0]` lit by the ambient light alone, `out[1 + i]` by the
    /// ambient plus `keys[i]` — each exactly what [`Scene::radiance`] gives with that one
    /// light (the same arithmetic), from one traversal of the camera ray; shadow rays run
    /// per light. `self.lights` is not used.
    pub fn radiance_relit(&self, ray: &Ray, keys: &[Light], out: &mut [Vec4]) {
        self.radiance_relit_in(None, ray, keys, out)
    }

    /// [`Scene::radiance_relit`] through `view` ([`Scene::radiance_in`]).
    pub fn radiance_relit_in(
        &self,
        view: Option<&ParallelView>,
        ray: &Ray,
        keys: &[Light],
        out: &mut [Vec4],
    ) {
        debug_assert_eq!(out.len(), keys.len() + 1);
        out.fill(Vec4::ZERO);
        let tr = self.composite(ray, view, |layer, w| {
            let unlit = layer.reflect(self.ambient, None);
            out[0] += (unlit * w).extend(0.0);
            for (k, l) in keys.iter().enumerate() {
                let at = self.towards_light(l, layer.frame.v);
                let c = match self.arriving(layer, l, &at) {
                    Some(x) => layer.reflect(self.ambient, Some(x)),
                    None => unlit,
                };
                out[k + 1] += (c * w).extend(0.0);
            }
        });
        for o in out.iter_mut() {
            o.w = 1.0 - tr;
        }
    }
}

/// Where compositing along a ray stands: the transmittance T so far and the layers
/// taken.
#[derive(Clone, Copy, Debug)]
struct Behind {
    tr: f32,
    taken: u32,
}

impl Default for Behind {
    fn default() -> Self {
        Behind { tr: 1.0, taken: 0 }
    }
}

impl Behind {
    /// The final transmittance: 0 once negligible.
    fn transmittance(&self) -> f32 {
        if self.tr < OPAQUE {
            0.0
        } else {
            self.tr
        }
    }
}

/// What the layers along one ray share about one light ([`Scene::towards_light`]).
#[derive(Clone, Copy, Debug, Default)]
struct RayLight {
    /// The shadow map serves this light.
    mapped: bool,
    /// A distant light's half vector with the ray's viewer direction.
    half: Option<Vec3>,
}

/// A surface met by a camera ray, as [`Scene::composite`] hands it out.
struct Layer<'a> {
    prim: &'a Primitive,
    m: &'a Material,
    p: Vec3,
    /// Surface colour there.
    cs: Vec3,
    frame: shade::ShadingFrame,
}

impl Layer<'_> {
    fn reflect(&self, ambient: Vec3, lights: impl IntoIterator<Item = shade::Lit>) -> Vec3 {
        shade::reflect_lit(
            &self.m.shader,
            self.cs,
            self.m.specular,
            ambient,
            &self.frame,
            lights,
        )
    }
}

/// ⌊x⌋, exactly as [`f32::floor`] (−0.0, NaN and ∞ included), without its call into
/// libm on the x86-64 baseline (which has no rounding instruction): the bin and
/// shadow-map look-ups take one or two per ray and layer.
#[inline(always)]
pub(crate) fn floor(x: f32) -> f32 {
    // From 2^23 on every f32 is whole; NaN and ∞ fail the test and come back as they are.
    if x.abs() < 8_388_608.0 && x != 0.0 {
        let t = x as i32 as f32;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x
    }
}

/// What the traversals' tests share: the fur patch they trace, and the reference they
/// are held to.
#[cfg(test)]
pub(crate) mod testing {
    use super::{Ray, Scene, SceneBuilder};
    use crate::author::{capture, patch, request};
    use crate::lightfield::{Counts, SlabGeometry};

    /// The default fur patch as authored over the hemisphere of views at `c` (wrapped
    /// copies as far as its most grazing camera needs), with the slab's geometry.
    pub(crate) fn fur_patch(c: Counts) -> (SlabGeometry, SceneBuilder) {
        let g = capture::hemisphere_texture_geometry(0.4, request::ST_SPREAD);
        let fur = patch::FurParams::default();
        let margin = patch::wrap_margin(fur.top(), capture::hemisphere_slope(c));
        (
            g,
            patch::fur_scene(&fur, &patch::Lighting::default(), margin),
        )
    }

    /// The ray moved up to the scene's box, as compositing traces it, and every
    /// camera-visible hit of it by testing every primitive, sorted by (t, primitive).
    pub(crate) fn every_hit(scene: &Scene, ray: &Ray) -> (Ray, Vec<(f32, u32)>) {
        let ray = scene.started_at_the_bounds(ray);
        let mut every: Vec<(f32, u32)> = (0..scene.prims.len() as u32)
            .filter_map(|id| {
                let p = &scene.prims[id as usize];
                let t = p
                    .shape
                    .intersect_t(&scene.meshes, ray.origin, ray.dir, 0.0, f32::INFINITY);
                (p.camera && t.is_finite()).then_some((t, id))
            })
            .collect();
        every.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        (ray, every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_is_f32_floor_to_the_bit() {
        let mut rng = crate::rng::Rng::keyed(4, 0, 0);
        let mut xs = vec![
            0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0, 2.5, -2.5, 8388607.5, -8388607.5,
        ];
        xs.extend([
            8388608.0,
            -8388609.0,
            1e30,
            -1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ]);
        xs.extend([f32::MIN_POSITIVE, -f32::MIN_POSITIVE, 1e-40, -1e-40]);
        xs.extend((0..10_000).map(|i| (rng.next_f32() - 0.5) * [4.0, 300.0, 3e7][i % 3]));
        for x in xs {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "{x}");
        }
        assert!(floor(f32::NAN).is_nan());
    }

    #[test]
    fn layers_of_half_transparency_give_the_analytic_transmittance() {
        for n in [1usize, 2, 5, 9] {
            let mut b = SceneBuilder::default();
            let mut m = Material::constant(Colour::Solid(Vec3::ONE));
            m.opacity = Opacity::Constant(0.5);
            let id = b.material(m);
            for i in 0..n {
                b.add(
                    Shape::Quad {
                        origin: Vec3::new(-1.0, -1.0, i as f32 * 0.1),
                        edge_a: Vec3::X * 2.0,
                        edge_b: Vec3::Y * 2.0,
                    },
                    id,
                    0,
                );
            }
            let s = b.build();
            let c = s.radiance(&Ray::new(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z));
            let want = 1.0 - 0.5f32.powi(n as i32);
            assert!(
                (c.w - want).abs() < 1e-6,
                "{n} layers: alpha {} vs {want}",
                c.w
            );
            assert!(
                (c.x - want).abs() < 1e-6,
                "white layers composite to alpha: {}",
                c.x
            );
            assert!(
                (s.transmittance(Vec3::new(0.0, 0.0, -1.0), Vec3::Z, 10.0) - 0.5f32.powi(n as i32))
                    .abs()
                    < 1e-6
            );
        }
    }

    #[test]
    fn shadows_darken_and_can_be_switched_off() {
        let mut b = SceneBuilder::default();
        let mut matte = Material::plastic(Vec3::ONE);
        matte.shader = Shader::Plastic {
            ka: 0.2,
            kd: 0.8,
            ks: 0.0,
            roughness: 0.1,
        };
        let floor = b.material(matte);
        b.add(
            Shape::Quad {
                origin: Vec3::new(-5.0, -5.0, 0.0),
                edge_a: Vec3::X * 10.0,
                edge_b: Vec3::Y * 10.0,
            },
            floor,
            0,
        );
        b.add(
            Shape::Disc {
                centre: Vec3::new(0.0, 0.0, 1.0),
                normal: Vec3::Z,
                radius: 0.5,
            },
            floor,
            1,
        );
        b.lights.push(Light::Distant {
            to_light: Vec3::Z,
            colour: Vec3::ONE,
        });
        let mut s = b.build();
        let under = Ray::new(Vec3::new(3.0, 0.0, 0.5), Vec3::new(-2.9, 0.0, -0.5));
        let open = Ray::new(Vec3::new(2.0, 0.0, 3.0), Vec3::new(0.0, 0.0, -1.0));
        assert!(s.radiance(&under).x < 0.2 * s.radiance(&open).x);
        s.shadows = false;
        assert!((s.radiance(&under).x - s.radiance(&open).x).abs() < 0.05);
    }
}
