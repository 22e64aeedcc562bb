//! Tiling light fields (thesis 4.1, Fig 4.1):
//! 1. equate the scaled UV space of the surface with the UV space of the light field:
//!    (L_u, L_v) = fract(O_u·tiles_u, O_v·tiles_v);
//! 2. transform the viewing direction into light field space, w′ = w·M with
//!    M⁻¹ = [u′; v′; N] (u′ = dP/du, v′ = dP/dv, not normalised: UV stretch is part of the
//!    method), i.e. w = w′_x·u′ + w′_y·v′ + w′_z·N;
//! 3. intersect the ST plane (at height h above the patch) with w′ from (L_u, L_v):
//!    (L_s, L_t) = (L_u, L_v) + w′_xy·h / w′_z (back towards the eye: w′_z < 0), then
//!    into the ST plane's [0, 1].
//!
//! A light texture may instead carry every view direction of the hemisphere above the
//! patch ([`crate::lightfield::PlaneKind::Hemisphere`], the default of `lumitex author`):
//! step 3 then reads the direction −w′ itself, (L_s, L_t) = hemisphere coordinates of
//! −w′/|w′|, the same for every UV point and defined to grazing, so nothing clamps and
//! neighbouring tiles see the same views. Warps still displace the thesis's ST plane:
//! [`LightTexture::displace`] turns the displacement into the change of slope it makes
//! on that plane.
//!
//! A synthesised light texture ([`crate::synth::light`]) covers A×B patches: its UV
//! plane is [0, A]×[0, B] in the tangent units of one patch. It is tiled by blocks of
//! A×B tiles — (L_u, L_v) = fract(O_u·tiles_u/A, O_v·tiles_v/B) — so a tile keeps the
//! size of one patch and the fur its scale ([`LightTexture::cells`]).

use glam::{Mat3, Vec2, Vec3, Vec4};

use crate::error::{Error, Result};
use crate::lightfield::{Filter, Slab};

/// A light field slab prepared for tiling: it must be a light texture slab, i.e. in the
/// patch's tangent space with the UV plane axis-aligned in z = 0 and the ST plane parallel
/// at z = h > 0 (as `author` writes them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightTexture {
    /// UV plane rectangle in tangent space: origin and size (x, y).
    uv_origin: Vec2,
    uv_size: Vec2,
    /// The ST plane (for a hemisphere texture: the plane its warps displace).
    st_origin: Vec2,
    st_size: Vec2,
    height: f32,
    /// Views are directions over the hemisphere, not points on the ST plane.
    hemisphere: bool,
    pub tiles: Vec2,
    /// Patches the slab's UV plane covers per axis (1, or a synthesised texture's A×B).
    cells: Vec2,
}

/// Where a viewing ray reads the light texture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexelRay {
    pub u: f32,
    pub v: f32,
    pub s: f32,
    pub t: f32,
    /// The view direction in light field (tangent) space.
    pub w: Vec3,
}

impl TexelRay {
    /// The same ray read at ST point `st` (normalised: where a displacement moved it).
    #[inline]
    pub fn at(&self, st: Vec2) -> TexelRay {
        TexelRay {
            s: st.x,
            t: st.y,
            ..*self
        }
    }
}

impl LightTexture {
    /// Checks that `slab` has light-texture geometry and prepares it.
    pub fn new(slab: &Slab, tiles: Vec2) -> Result<Self> {
        use crate::lightfield::PlaneKind;
        let g = slab.geometry;
        let axis_aligned = |p: &crate::lightfield::Plane| {
            p.edge_a.y == 0.0
                && p.edge_a.z == 0.0
                && p.edge_b.x == 0.0
                && p.edge_b.z == 0.0
                && p.edge_a.x > 0.0
                && p.edge_b.y > 0.0
        };
        let hemisphere = g.st.kind == PlaneKind::Hemisphere;
        let st_ok = match g.st.kind {
            PlaneKind::Finite => g.st.origin.z > 0.0,
            // The pole straight up; its length is the warp plane's height.
            PlaneKind::Hemisphere => {
                g.st.origin.x == 0.0 && g.st.origin.y == 0.0 && g.st.origin.z > 0.0
            }
            PlaneKind::AtInfinity => false,
        };
        if g.uv.kind != PlaneKind::Finite
            || !axis_aligned(&g.uv)
            || !axis_aligned(&g.st)
            || g.uv.origin.z != 0.0
            || !st_ok
        {
            return Err(Error::param("light texture", "the slab is not a light texture slab (UV plane axis-aligned at z = 0, ST plane parallel above it or the hemisphere of directions above it)"));
        }
        if !(tiles.is_finite() && tiles.min_element() > 0.0) {
            return Err(Error::param("tiles", format!("{tiles} must be positive")));
        }
        let st_size = Vec2::new(g.st.edge_a.x, g.st.edge_b.y);
        let uv_size = Vec2::new(g.uv.edge_a.x, g.uv.edge_b.y);
        // A UV plane [0, A]×[0, B] (whole numbers) is a block of A×B whole patches.
        let cells = if g.uv.origin == Vec3::ZERO
            && uv_size.min_element() >= 1.0
            && (uv_size - uv_size.round()).abs().max_element() < 1e-6
        {
            uv_size.round()
        } else {
            Vec2::ONE
        };
        Ok(LightTexture {
            uv_origin: g.uv.origin.truncate(),
            uv_size,
            cells,
            st_origin: if hemisphere {
                // The warp plane centred over the patch, as `texture_geometry` places it.
                Vec2::splat(0.5) - st_size * 0.5
            } else {
                g.st.origin.truncate()
            },
            st_size,
            height: g.st.origin.z,
            hemisphere,
            tiles,
        })
    }

    /// Whether the texture's views are the hemisphere of directions
    /// ([`crate::lightfield::PlaneKind::Hemisphere`]).
    pub fn is_hemisphere(&self) -> bool {
        self.hemisphere
    }

    /// The light field coordinates seen along view direction `w` (eye → surface, world)
    /// at a surface point with derivatives `dpdu` = dP/dO_u, `dpdv` = dP/dO_v, unit normal
    /// `n` and surface coordinates `o` = (O_u, O_v). One tile spans 1/tiles of O, so the
    /// tangent frame of the light field is (dP/dO_u / tiles_u, dP/dO_v / tiles_v, N).
    /// `sigma` is the local silhouette scale (4.4, Fig 4.12; 1 elsewhere): the frame's
    /// normal becomes σ·N, so the texture's depth looks σ times as deep as the shell does.
    /// Grazing views (w′_z → 0) are clamped to the most oblique captured view: (s, t) stop
    /// at the ST plane's border (a hemisphere texture has every view: views from below
    /// the surface read the grazing ones). Degenerate frames (u′, v′, N not independent)
    /// give `None`.
    #[inline]
    pub fn map(
        &self,
        w: Vec3,
        dpdu: Vec3,
        dpdv: Vec3,
        n: Vec3,
        o: Vec2,
        sigma: f32,
    ) -> Option<TexelRay> {
        self.map_with(w, dpdu, dpdv, n, o, sigma, true)
    }

    /// [`LightTexture::map`] for a ray that a warp displaces next: the same, except that a
    /// hemisphere texture's (s, t) are left unset (NaN) for [`LightTexture::resolve`] to
    /// find from the displaced view — a displacement reads only the ray's direction, so
    /// the undisplaced (s, t) (two arc tangents) would be computed only to be replaced.
    /// `None` exactly where `map` gives `None`.
    #[inline]
    pub fn map_for_warp(
        &self,
        w: Vec3,
        dpdu: Vec3,
        dpdv: Vec3,
        n: Vec3,
        o: Vec2,
        sigma: f32,
    ) -> Option<TexelRay> {
        self.map_with(w, dpdu, dpdv, n, o, sigma, false)
    }

    /// The tiling map; `resolve`: a hemisphere texture's (s, t) too.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn map_with(
        &self,
        w: Vec3,
        dpdu: Vec3,
        dpdv: Vec3,
        n: Vec3,
        o: Vec2,
        sigma: f32,
        resolve: bool,
    ) -> Option<TexelRay> {
        // Step 1: tile the surface coordinates into the patch [0, 1)² (a block of
        // patches: the block), then into the slab's UV rectangle (a cropped patch uses
        // its inner rectangle).
        let l = (o * self.uv_scale()).fract_gl();
        let p = self.uv_origin + l * self.uv_size;
        // Step 2: w = w′_x·u′ + w′_y·v′ + w′_z·N.
        let m = Mat3::from_cols(dpdu / self.tiles.x, dpdv / self.tiles.y, n * sigma);
        if m.determinant().abs() < 1e-20 {
            return None;
        }
        let wl = m.inverse() * w;
        if self.hemisphere {
            // Step 3 (hemisphere): the direction back towards the eye.
            let c = if resolve {
                crate::lightfield::slab::hemisphere_coords(-wl)?
            } else if crate::lightfield::slab::hemisphere_has(-wl) {
                Vec2::NAN
            } else {
                return None;
            };
            return Some(TexelRay {
                u: l.x,
                v: l.y,
                s: c.x,
                t: c.y,
                w: wl,
            });
        }
        // Step 3: back along w′ from (p, 0) towards the eye to z = h: p + λ·w′ with
        // λ·w′_z = h, λ < 0 for a view into the surface (w′_z < 0).
        let wz = wl.z.min(-1e-6);
        let st = p + wl.truncate() * (self.height / wz);
        let s = ((st - self.st_origin) / self.st_size).clamp(Vec2::ZERO, Vec2::ONE);
        Some(TexelRay {
            u: l.x,
            v: l.y,
            s: s.x,
            t: s.y,
            w: wl,
        })
    }

    /// Where a looked-up ray reads the ST plane relative to its UV point's own
    /// projection onto it (normalised ST units): its view direction as the light field
    /// resolves it — after the grazing clamp, with any warp added to (s, t) — so that its
    /// change across a pixel is the pixel's footprint in ST. Continuous across tile edges
    /// (u and s jump together there).
    #[inline]
    pub fn offset_of(&self, r: &TexelRay) -> Vec2 {
        if self.hemisphere {
            // Directions do not depend on the UV point.
            return Vec2::new(r.s, r.t).clamp(Vec2::ZERO, Vec2::ONE);
        }
        let p = self.uv_origin + Vec2::new(r.u, r.v) * self.uv_size;
        Vec2::new(r.s, r.t).clamp(Vec2::ZERO, Vec2::ONE) - (p - self.st_origin) / self.st_size
    }

    /// The matrix taking world vectors into the light field's frame at a surface point
    /// (M of step 2: w′ = M·w), as [`LightTexture::map`] uses it; `None` for a degenerate
    /// frame.
    pub fn to_field(&self, dpdu: Vec3, dpdv: Vec3, n: Vec3, sigma: f32) -> Option<Mat3> {
        let m = Mat3::from_cols(dpdu / self.tiles.x, dpdv / self.tiles.y, n * sigma);
        (m.determinant().abs() >= 1e-20).then(|| m.inverse())
    }

    /// Whether the UV plane is the whole patch [0, 1]² (not cropped), or a block of
    /// whole patches (a synthesised texture): lumitex's authored patches are then
    /// periodic and reconstruction wraps at tile edges.
    pub fn is_whole_patch(&self) -> bool {
        self.uv_origin == Vec2::ZERO && (self.uv_size - self.cells).abs().max_element() < 1e-6
    }

    /// Patches the slab covers per axis: (1, 1), or a synthesised texture's (A, B). The
    /// texture repeats every `cells` tiles.
    pub fn cells(&self) -> Vec2 {
        self.cells
    }

    /// Normalised slab UV per unit of surface coordinate O: tiles ÷ cells.
    #[inline]
    pub fn uv_scale(&self) -> Vec2 {
        self.tiles / self.cells
    }

    /// Size of the ST plane (light field units).
    pub fn st_size(&self) -> Vec2 {
        self.st_size
    }

    /// UV plane size ÷ ST plane size: how far (in normalised s, t) the ST point moves when
    /// the UV point moves by one normalised unit at a fixed view (0 for a hemisphere
    /// texture: its (s, t) is the view direction itself).
    pub fn uv_per_st(&self) -> Vec2 {
        if self.hemisphere {
            Vec2::ZERO
        } else {
            self.uv_size / self.st_size
        }
    }

    /// Displaces the ray's view by a warp's `ds` (thesis 3.2: normalised units of the ST
    /// plane). On the thesis's plane that is (s, t) + ds. A hemisphere texture moves its
    /// view as the same displacement of the plane would: the view's slope (sideways per
    /// unit of height) changes by ds·size/height — exactly what shearing the fur by the
    /// warp does — written homogeneously so grazing views (slope → ∞) stay put.
    #[inline]
    pub fn displace(&self, r: &mut TexelRay, ds: Vec2) {
        if !self.hemisphere {
            r.s += ds.x;
            r.t += ds.y;
            return;
        }
        if ds == Vec2::ZERO {
            return;
        }
        if let Some(c) = crate::lightfield::slab::hemisphere_coords(self.moved_view(-r.w, ds)) {
            r.s = c.x;
            r.t = c.y;
        }
    }

    /// A hemisphere texture's view `d` (towards the eye) displaced by `ds`: its slope
    /// changed by ds·size/height, homogeneously ([`LightTexture::displace`]).
    #[inline]
    fn moved_view(&self, d: Vec3, ds: Vec2) -> Vec3 {
        crate::lightfield::slab::warp_view(d, ds, self.st_size, self.height)
    }

    /// [`LightTexture::displace`] that also sets the (s, t) [`LightTexture::map_for_warp`]
    /// left unset: a hemisphere texture's always from the ray's direction (the displaced
    /// view's, or its own where the displaced one has no (s, t)). After `map`, the same
    /// (s, t) as `displace`, to the bit.
    #[inline]
    pub fn resolve(&self, r: &mut TexelRay, ds: Vec2) {
        if !self.hemisphere {
            return self.displace(r, ds);
        }
        use crate::lightfield::slab::hemisphere_coords;
        let d = -r.w;
        if ds != Vec2::ZERO {
            if let Some(c) = hemisphere_coords(self.moved_view(d, ds)) {
                (r.s, r.t) = (c.x, c.y);
                return;
            }
        }
        if let Some(c) = hemisphere_coords(d) {
            (r.s, r.t) = (c.x, c.y);
        }
    }

    /// Looks the texel up, its view displaced by a warp's `ds` ([`LightTexture::displace`]:
    /// on a hemisphere texture the view the displaced ST plane gives, not (s, t) + ds):
    /// linear premultiplied RGBA (quadrilinear by default).
    pub fn sample(&self, slab: &Slab, r: &TexelRay, ds: Vec2, filter: Filter) -> Vec4 {
        let mut r = *r;
        self.displace(&mut r, ds);
        slab.sample(r.u, r.v, r.s, r.t, filter)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::author::capture::texture_geometry;
    use crate::lightfield::Counts;

    fn tex() -> LightTexture {
        let slab = Slab::new(texture_geometry(1.0, 0.5), Counts::new(2, 2, 2, 2)).unwrap();
        LightTexture::new(&slab, Vec2::ONE).unwrap()
    }

    #[test]
    fn orthonormal_plane_gives_the_geometric_st_intersection() {
        // A plane z = 0 with u′ = x, v′ = y, N = z: the ST hit is where the viewing line
        // through the surface point crosses z = 1, mapped into ST's [−0.5, 1.5]².
        let t = tex();
        for (o, w) in [
            (Vec2::new(0.3, 0.6), Vec3::new(0.2, -0.1, -1.0)),
            (Vec2::new(0.9, 0.1), Vec3::new(-0.2, 0.4, -0.8)),
        ] {
            let r = t.map(w, Vec3::X, Vec3::Y, Vec3::Z, o, 1.0).unwrap();
            let hit = o.extend(0.0) + w * (1.0 / w.z); // point at z = 1 on the line
            assert!((hit.z - 1.0).abs() < 1e-6);
            let want = (hit.truncate() + Vec2::splat(0.5)) / 2.0;
            assert!(
                (Vec2::new(r.s, r.t) - want).length() < 1e-6,
                "{r:?} vs {want}"
            );
            assert!((r.u - o.x).abs() < 1e-6 && (r.v - o.y).abs() < 1e-6);
        }
    }

    #[test]
    fn uv_stretch_enters_the_view_vector() {
        // Doubling dP/du halves w′_x: the same world view is "less oblique" along u.
        let t = tex();
        let w = Vec3::new(0.4, 0.0, -1.0);
        let a = t
            .map(w, Vec3::X, Vec3::Y, Vec3::Z, Vec2::splat(0.5), 1.0)
            .unwrap();
        let b = t
            .map(w, Vec3::X * 2.0, Vec3::Y, Vec3::Z, Vec2::splat(0.5), 1.0)
            .unwrap();
        assert!((b.w.x - a.w.x / 2.0).abs() < 1e-6);
        assert!((b.s - 0.5).abs() < (a.s - 0.5).abs());
    }

    #[test]
    fn tiles_wrap_and_grazing_views_clamp_without_nan() {
        let t = LightTexture {
            tiles: Vec2::new(3.0, 3.0),
            ..tex()
        };
        let r = t
            .map(
                Vec3::new(0.0, 0.0, -1.0),
                Vec3::X,
                Vec3::Y,
                Vec3::Z,
                Vec2::new(0.5, 0.9),
                1.0,
            )
            .unwrap();
        assert!(
            (r.u - 0.5).abs() < 1e-5 && (r.v - 0.7).abs() < 1e-5,
            "{r:?}"
        );
        for w in [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.3, 1e-9),
            Vec3::new(0.0, 1.0, 0.2),
        ] {
            let r = t
                .map(w, Vec3::X, Vec3::Y, Vec3::Z, Vec2::splat(0.4), 1.0)
                .unwrap();
            assert!(
                r.s.is_finite()
                    && r.t.is_finite()
                    && (0.0..=1.0).contains(&r.s)
                    && (0.0..=1.0).contains(&r.t),
                "{w}: {r:?}"
            );
        }
        assert!(t
            .map(Vec3::Z, Vec3::X, Vec3::X, Vec3::Z, Vec2::ZERO, 1.0)
            .is_none());
    }
}

#[cfg(test)]
mod hemisphere_tests {
    use super::*;
    use crate::author::capture::{capture_slab, hemisphere_texture_geometry, texture_geometry};
    use crate::lightfield::Counts;

    /// A radiance that is a smooth function of the direction towards the camera only.
    fn colour(d: Vec3) -> Vec4 {
        let d = d.normalize();
        Vec4::new(0.5 + 0.4 * d.x, 0.5 + 0.4 * d.y, d.z, 1.0)
    }

    /// A hemisphere texture (0.4 above, ST 2 wide) captured from [`colour`].
    fn direction_slab() -> Slab {
        capture_slab(
            hemisphere_texture_geometry(0.4, 0.5),
            Counts::new(4, 4, 32, 32),
            |ray| colour(-ray.dir),
        )
        .unwrap()
    }

    /// View `w` mapped onto a flat surface two units wide under two tiles (a tile is one
    /// unit, as the patch: the light field's own frame).
    fn map_flat(t: &LightTexture, w: Vec3) -> TexelRay {
        t.map(
            w,
            Vec3::X * 2.0,
            Vec3::Y * 2.0,
            Vec3::Z,
            Vec2::new(0.3, 0.8),
            1.0,
        )
        .unwrap()
    }

    #[test]
    fn hemisphere_texture_reads_the_direction_it_was_captured_from() {
        let slab = direction_slab();
        let t = LightTexture::new(&slab, Vec2::splat(2.0)).unwrap();
        assert!(t.is_hemisphere());
        for w in [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(0.3, -0.2, -1.0),
            Vec3::new(-2.0, 1.0, -1.0),
            Vec3::new(1.0, 3.0, -0.4),
        ] {
            let r = map_flat(&t, w);
            let got = slab.sample(r.u, r.v, r.s, r.t, Filter::Quadrilinear);
            let want = colour(-w);
            // 8-bit samples, bilinear between cameras ~3° apart.
            assert!(
                (got - want).abs().max_element() < 0.03,
                "{w}: {got} vs {want}"
            );
        }
    }

    /// `LightTexture::sample` with a warp's ds reads the view the displaced ST plane gives
    /// (0.4 above, 2 wide: the slope changes by ds·2/0.4), not (s, t) + ds.
    #[test]
    fn a_displaced_hemisphere_texel_is_the_light_of_the_displaced_view() {
        let slab = direction_slab();
        let t = LightTexture::new(&slab, Vec2::splat(2.0)).unwrap();
        for (w, ds) in [
            (Vec3::new(0.0, 0.0, -1.0), Vec2::new(0.05, 0.0)),
            (Vec3::new(0.3, -0.2, -1.0), Vec2::new(-0.04, 0.06)),
            (Vec3::new(-0.5, 0.4, -1.0), Vec2::new(0.08, 0.03)),
        ] {
            let r = map_flat(&t, w);
            let got = t.sample(&slab, &r, ds, Filter::Quadrilinear);
            let d = -w / w.z.abs();
            let want = colour((d.truncate() + ds * 2.0 / 0.4).extend(1.0));
            assert!(
                (got - want).abs().max_element() < 0.03,
                "{w} by {ds}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn a_synthesised_block_spans_its_cells_with_tiles_of_one_patch() {
        use crate::author::capture::hemisphere_texture_geometry;
        let one = Slab::new(
            hemisphere_texture_geometry(0.5, 0.5),
            Counts::new(2, 2, 2, 2),
        )
        .unwrap();
        let mut g = hemisphere_texture_geometry(0.5, 0.5);
        g.uv.edge_a *= 2.0;
        g.uv.edge_b *= 3.0;
        let block = Slab::new(g, Counts::new(4, 6, 2, 2)).unwrap();
        let tiles = Vec2::new(4.0, 6.0);
        let (a, b) = (
            LightTexture::new(&one, tiles).unwrap(),
            LightTexture::new(&block, tiles).unwrap(),
        );
        assert_eq!((a.cells(), b.cells()), (Vec2::ONE, Vec2::new(2.0, 3.0)));
        assert!(a.is_whole_patch() && b.is_whole_patch());
        let w = Vec3::new(0.3, -0.2, -1.0);
        // Tile (1, 2) of the surface, 0.25 and 0.5 into it: the block reads its cell
        // (1, 2) there; the next block starts again at cell 0.
        for (o, want) in [
            (
                Vec2::new(1.25 / 4.0, 2.5 / 6.0),
                Vec2::new(1.25 / 2.0, 2.5 / 3.0),
            ),
            (
                Vec2::new(2.25 / 4.0, 3.5 / 6.0),
                Vec2::new(0.25 / 2.0, 0.5 / 3.0),
            ),
        ] {
            let (ra, rb) = (
                a.map(w, Vec3::X, Vec3::Y, Vec3::Z, o, 1.0).unwrap(),
                b.map(w, Vec3::X, Vec3::Y, Vec3::Z, o, 1.0).unwrap(),
            );
            assert!(
                (Vec2::new(rb.u, rb.v) - want).length() < 1e-5,
                "{rb:?} vs {want}"
            );
            // The same view: a tile is one patch in both.
            assert!((ra.w - rb.w).length() < 1e-6 && ra.s == rb.s && ra.t == rb.t);
        }
        assert_eq!(b.uv_scale(), Vec2::new(2.0, 2.0));
    }

    #[test]
    fn mapping_for_a_warp_then_resolving_gives_map_then_displace_to_the_bit() {
        let plane = Slab::new(texture_geometry(0.4, 0.5), Counts::new(2, 2, 2, 2)).unwrap();
        let hemi = Slab::new(
            hemisphere_texture_geometry(0.4, 0.5),
            Counts::new(2, 2, 2, 2),
        )
        .unwrap();
        let mut seen = [0usize; 2];
        for slab in [&plane, &hemi] {
            let t = LightTexture::new(slab, Vec2::new(3.0, 2.0)).unwrap();
            for i in 0..2000u32 {
                let x = |k: u32| ((i * 7919 + k * 104_729) % 2003) as f32 / 1001.5 - 1.0;
                let w = Vec3::new(x(1), x(2), x(3) - 0.3);
                let (dpdu, dpdv) = (
                    Vec3::new(1.0, 0.1 * x(4), 0.0),
                    Vec3::new(0.2 * x(5), 1.0, x(6)),
                );
                let n = dpdu.cross(dpdv).normalize();
                let o = Vec2::new(x(7), x(8)) * 2.0;
                // Zero, small, large, and one that points the view straight down.
                let ds = match i % 4 {
                    0 => Vec2::ZERO,
                    1 => Vec2::new(x(9), x(10)) * 0.05,
                    2 => Vec2::new(x(9), x(10)) * 3.0,
                    _ => Vec2::new(x(11), x(12)),
                };
                let sigma = 0.5 + x(13).abs();
                let a = t.map(w, dpdu, dpdv, n, o, sigma);
                let b = t.map_for_warp(w, dpdu, dpdv, n, o, sigma);
                assert_eq!(a.is_some(), b.is_some(), "{w} {o}");
                let (Some(mut a), Some(mut b)) = (a, b) else {
                    continue;
                };
                if t.is_hemisphere() {
                    assert!(b.s.is_nan() && b.t.is_nan());
                }
                let mut c = a;
                t.displace(&mut a, ds);
                t.resolve(&mut b, ds);
                t.resolve(&mut c, ds);
                for (p, q) in [(a, b), (a, c)] {
                    assert_eq!(
                        [p.u, p.v, p.s, p.t].map(f32::to_bits),
                        [q.u, q.v, q.s, q.t].map(f32::to_bits),
                        "{w} {o} {ds}"
                    );
                    assert_eq!(p.w, q.w);
                }
                seen[usize::from(t.is_hemisphere())] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n > 1000), "{seen:?}");
    }
}
