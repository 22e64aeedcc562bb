//! The ground truth a light texture is judged against (`lumitex render --reference`):
//! instead of looking the light field up, every tile's patch primitives — the hairs,
//! strands or blades the light field was captured from — are grown over the surface
//! ([`grow`]), put under one BVH with the surface (the tracer of thesis 3.1.1, `trace`),
//! and ray traced in the world with N×N stratified samples per pixel:
//! 1. **camera samples**: the nearest inner surface (exact, Newton-refined, as the light
//!    texture renderer finds it) bounds the ray; the grown strands before it are
//!    composited front to back through their procedural opacity;
//! 2. **shading**: each strand hit is shaded by its patch's own material (Kajiya-Kay hair,
//!    plastic, flame colour) and the surface by the patch's floor material (skin, soil,
//!    backing), under the scene's light at the intensity and ambient the patch was
//!    authored with ([`ReferenceLight::World`]) — or, to separate geometry from baked
//!    lighting, under the authoring light carried through each strand's own tangent frame
//!    ([`ReferenceLight::Baked`], what the light texture assumes);
//! 3. **shadows**: one shadow ray per shading point through the world — the fur shadows
//!    itself and the surface, and the surface shadows the fur on its far side;
//! 4. **pixel**: the box average of the samples over the background, and the object's
//!    coverage (mean alpha), written beside the frame as a mask for `lumitex compare`.
//!
//! It is the brute force: a 500² furry teapot frame grows ≈ 230 000 hairs into ≈ 700 000
//! segments and traces 64 samples per pixel. Every sample depends only on its pixel and
//! index, so frames are bit-identical on any thread count.

pub mod charts;
pub mod grow;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

pub use grow::{Binding, Grown, Segment};

use crate::author::patch::{Lighting, PatchPrimitives};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::lightfield::{Camera, Ray};
use crate::rng::Rng;
use crate::surface::SurfacePoint;
use crate::trace::shade::{reflect, ShadingFrame};
use crate::trace::{Mesh, SceneBuilder, Shader, Shape};

/// Which light shades the grown primitives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ReferenceLight {
    /// The scene's light in the world (the truth; the light texture's baked light
    /// differs from it wherever the surface turns).
    #[default]
    World,
    /// The light the patch was authored under, carried through the tangent frame at
    /// each strand's root (the light texture's own assumption): the difference that
    /// remains is geometry, sampling and reconstruction.
    Baked,
}

impl ReferenceLight {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "world" => Ok(ReferenceLight::World),
            "baked" => Ok(ReferenceLight::Baked),
            _ => Err(Error::param(
                "reference-light",
                format!("'{s}' is not world or baked"),
            )),
        }
    }
}

/// How the reference samples pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReferenceOptions {
    /// N for N×N stratified samples per pixel (1..=32).
    pub spp: u32,
    pub light: ReferenceLight,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        ReferenceOptions {
            spp: 8,
            light: ReferenceLight::World,
        }
    }
}

impl ReferenceOptions {
    pub fn check(&self) -> Result<()> {
        if !(1..=32).contains(&self.spp) {
            return Err(Error::param(
                "spp",
                format!(
                    "{} is outside 1..=32 (N for N×N samples per pixel)",
                    self.spp
                ),
            ));
        }
        Ok(())
    }
}

/// One object to grow: its binding, its patch and the lighting it was authored under.
pub struct ObjectInput<'a> {
    pub binding: Binding<'a>,
    pub prims: &'a PatchPrimitives,
    pub lighting: Lighting,
    /// The binding's base colour (linear): the floor of a patch that has none.
    pub base: Vec3,
}

struct Object<'a> {
    binding: Binding<'a>,
    floor: u32,
    lighting: Lighting,
    /// Shadow rays from this object's surface ignore its own tessellation this close
    /// (the exact surface lies off its chords by up to the tessellation's sagitta).
    surface_eps: f32,
}

/// Tag of surface triangles in the primitives' `object` (objects count down from it).
const SURFACE_TAG: u32 = u32::MAX;

/// What building and tracing a reference frame took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceStats {
    pub strands: u64,
    pub segments: u64,
    pub build_ms: f64,
    pub trace_ms: f64,
    pub samples: u64,
}

impl ReferenceStats {
    /// One JSON object (`--stats` of `render --reference`).
    pub fn to_json(&self, frame: Option<i64>) -> String {
        let mut s = String::from("{\"reference\":true,");
        if let Some(f) = frame {
            s += &format!("\"frame\":{f},");
        }
        s + &format!(
            "\"build_ms\":{:.3},\"trace_ms\":{:.3},\"total_ms\":{:.3},\"strands\":{},\"segments\":{},\"samples\":{}}}",
            self.build_ms,
            self.trace_ms,
            self.build_ms + self.trace_ms,
            self.strands,
            self.segments,
            self.samples
        )
    }
}

/// A grown scene ready to trace.
pub struct Reference<'a> {
    scene: crate::trace::Scene,
    segments: Vec<Segment>,
    objects: Vec<Object<'a>>,
    /// Unit direction towards the light (world).
    light: Vec3,
    background: Vec3,
    mode: ReferenceLight,
    pub stats: ReferenceStats,
}

impl<'a> Reference<'a> {
    /// Grows every object and builds the BVH over strands and surfaces.
    pub fn build(
        inputs: Vec<ObjectInput<'a>>,
        light: Vec3,
        background: Vec3,
        mode: ReferenceLight,
    ) -> Result<Reference<'a>> {
        let start = Instant::now();
        let light = light.normalize_or_zero();
        if light == Vec3::ZERO || !light.is_finite() {
            return Err(Error::param("light", "must be a finite non-zero direction"));
        }
        let mut b = SceneBuilder::default();
        let mut segments = Vec::new();
        let mut objects = Vec::new();
        let mut stats = ReferenceStats::default();
        let mut strand_base = 0u32;
        for (k, input) in inputs.into_iter().enumerate() {
            let (grown, next) = grow::grow(
                &input.binding,
                input.prims,
                k as u32,
                strand_base,
                &mut b,
                &mut segments,
            );
            strand_base = next;
            stats.strands += grown.strands;
            stats.segments += grown.segments;
            let floor = b.material(grow::floor_material(input.prims, input.base));
            // The surface as an occluder for shadow rays (camera rays use the exact one).
            let bi = &input.binding;
            let (pos, tris) = bi.surface.tessellation();
            let pl = bi.placement;
            let mesh = Mesh {
                positions: pos.iter().map(|&p| pl.position_to_world(p)).collect(),
                triangles: tris.to_vec(),
                ..Mesh::default()
            };
            let id = b.meshes.len() as u32;
            for i in 0..mesh.triangles.len() as u32 {
                b.add(
                    Shape::Triangle { mesh: id, index: i },
                    floor,
                    SURFACE_TAG - k as u32,
                );
            }
            b.meshes.push(mesh);
            let (lo, hi) = bi.surface.bounds();
            objects.push(Object {
                surface_eps: 0.01 * (hi - lo).length() * 0.5 * pl.scale,
                binding: input.binding,
                floor,
                lighting: input.lighting,
            });
        }
        let scene = b.build();
        stats.build_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(Reference {
            scene,
            segments,
            objects,
            light,
            background,
            mode,
            stats,
        })
    }

    /// Renders a frame: the colour over the background (opaque) and each pixel's object
    /// coverage in [0, 1]. `progress` is told how many rows are done.
    pub fn render(
        &mut self,
        camera: &Camera,
        spp: u32,
        progress: Option<&(dyn Fn(usize) + Sync)>,
    ) -> Result<(Frame, Vec<f32>)> {
        ReferenceOptions {
            spp,
            light: self.mode,
        }
        .check()?;
        let start = Instant::now();
        let rays = camera.rays()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut frame = Frame::new(camera.width, camera.height)?;
        let mut coverage = vec![0.0f32; w * h];
        let done = AtomicUsize::new(0);
        let n = spp as usize;
        let inv = 1.0 / (n * n) as f32;
        let bg = self.background;
        let this = &*self;
        frame
            .pixels_mut()
            .par_chunks_mut(w)
            .zip(coverage.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (row, cov))| {
                let mut hits = Vec::with_capacity(64);
                for (x, (px, c)) in row.iter_mut().zip(cov.iter_mut()).enumerate() {
                    let mut rng = Rng::keyed(0x5245_4645, y as u64, x as u64);
                    let mut sum = Vec4::ZERO;
                    for sy in 0..n {
                        for sx in 0..n {
                            let jx = rng.next_f32();
                            let jy = rng.next_f32();
                            let ray = rays.ray_at(
                                x as f32 + (sx as f32 + jx) / n as f32,
                                y as f32 + (sy as f32 + jy) / n as f32,
                            );
                            sum += this.radiance(&ray, &mut hits);
                        }
                    }
                    let s = sum * inv;
                    *px = (s.truncate() + bg * (1.0 - s.w)).extend(1.0);
                    *c = s.w;
                }
                if let Some(p) = progress {
                    p(done.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        self.stats.trace_ms = start.elapsed().as_secs_f64() * 1e3;
        self.stats.samples = (w * h * n * n) as u64;
        Ok((frame, coverage))
    }

    /// The nearest inner surface along a world ray: (t, object, world point).
    fn nearest_surface(&self, ray: &Ray) -> Option<(f32, usize, SurfacePoint, SurfacePoint)> {
        let mut best: Option<(f32, usize, SurfacePoint, SurfacePoint)> = None;
        for (k, o) in self.objects.iter().enumerate() {
            let pl = o.binding.placement;
            let r = pl.ray_to_object(ray);
            if let Some(sp) = o.binding.surface.hit(&r) {
                let t = (sp.p - r.origin).dot(r.dir) / r.dir.length_squared();
                if t > 0.0 && best.as_ref().is_none_or(|b| t < b.0) {
                    best = Some((t, k, pl.point_to_world(&sp), sp));
                }
            }
        }
        best
    }

    /// Linear premultiplied radiance of one camera sample (alpha = object coverage).
    fn radiance(&self, ray: &Ray, hits: &mut Vec<(f32, u32)>) -> Vec4 {
        let surface = self.nearest_surface(ray);
        let tmax = surface.as_ref().map_or(f32::INFINITY, |s| s.0);
        self.scene.hits_along(ray, 0.0, tmax, hits);
        let v = -ray.dir.normalize_or_zero();
        let prims = self.scene.primitives();
        let mut tr = 1.0f32;
        let mut colour = Vec3::ZERO;
        for &(t, id) in hits.iter() {
            let prim = &prims[id as usize];
            if prim.object > SURFACE_TAG - self.objects.len() as u32 {
                continue;
            }
            let seg = &self.segments[prim.object as usize];
            let h = prim
                .shape
                .hit(self.scene.meshes(), ray.origin, ray.dir, t, id);
            let m = &self.scene.materials[seg.material as usize];
            let (pp, uv) = patch_point(seg, h.uv);
            let a = m.opacity_at(pp, uv, seg.texture);
            if a <= 0.0 {
                continue;
            }
            let obj = &self.objects[seg.group as usize];
            let n = if h.n.dot(v) < 0.0 { -h.n } else { h.n };
            let tangent = h.dpdv.normalize_or(n);
            let to_light = match self.mode {
                ReferenceLight::World => self.light,
                ReferenceLight::Baked => seg.baked_light,
            };
            let lit = if matches!(m.shader, Shader::Constant) {
                Vec3::ZERO
            } else {
                Vec3::splat(obj.lighting.intensity)
                    * self.shadow(h.p + n * 1e-4, to_light, Some(seg.strand), obj)
            };
            let cs = m.colour_at(pp, uv, seg.texture);
            let c = reflect(
                &m.shader,
                cs,
                m.specular,
                Vec3::splat(obj.lighting.ambient),
                &ShadingFrame { n, tangent, v },
                &[(to_light, lit)],
            );
            colour += c * (tr * a);
            tr *= 1.0 - a;
            if tr < 1e-3 {
                return colour.extend(1.0);
            }
        }
        if let Some((_, k, sp, sp_obj)) = surface {
            let obj = &self.objects[k];
            let m = &self.scene.materials[obj.floor as usize];
            let n = if sp.n.dot(v) < 0.0 { -sp.n } else { sp.n };
            let to_light = match self.mode {
                ReferenceLight::World => self.light,
                ReferenceLight::Baked => obj.binding.frame_light(&sp_obj),
            };
            let lit = Vec3::splat(obj.lighting.intensity)
                * self.shadow(sp.p + n * 1e-4, to_light, None, obj);
            let c = reflect(
                &m.shader,
                m.colour_at(Vec3::ZERO, sp.o, 0),
                m.specular,
                Vec3::splat(obj.lighting.ambient),
                &ShadingFrame {
                    n,
                    tangent: sp.dpdv.normalize_or(n),
                    v,
                },
                &[(to_light, lit)],
            );
            colour += c * tr;
            tr = 0.0;
        }
        colour.extend(1.0 - tr)
    }

    /// Transmittance towards a distant light from `p`: through the grown strands (not the
    /// shading strand itself) and the surfaces (not the object's own tessellation within
    /// `surface_eps`, which the exact surface point may lie just under).
    fn shadow(&self, p: Vec3, dir: Vec3, own: Option<u32>, obj: &Object) -> f32 {
        if !obj.lighting.shadows {
            return 1.0;
        }
        let n_obj = self.objects.len() as u32;
        let is_surface = |prim: &crate::trace::Primitive| prim.object > SURFACE_TAG - n_obj;
        self.scene.transmittance_with(
            p,
            dir,
            f32::INFINITY,
            |prim| {
                !is_surface(prim)
                    && own.is_some_and(|s| self.segments[prim.object as usize].strand == s)
            },
            |prim, h| {
                if is_surface(prim) {
                    let k = (SURFACE_TAG - prim.object) as usize;
                    return if h.t < self.objects[k].surface_eps {
                        0.0
                    } else {
                        1.0
                    };
                }
                let seg = &self.segments[prim.object as usize];
                let (pp, uv) = patch_point(seg, h.uv);
                self.scene.materials[seg.material as usize].opacity_at(pp, uv, seg.texture)
            },
        )
    }
}

/// A segment hit's point in the patch's tangent space (on the axis) and its (u, v) with v
/// along the whole patch cone (base 0 → tip 1).
#[inline]
fn patch_point(seg: &Segment, uv: Vec2) -> (Vec3, Vec2) {
    let f = uv.y.clamp(0.0, 1.0);
    (
        seg.a.lerp(seg.b, f),
        Vec2::new(uv.x, seg.v0 + (seg.v1 - seg.v0) * f),
    )
}
