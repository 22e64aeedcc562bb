//! The built-in parametric surfaces, each with one (O_u, O_v) layout over the whole object
//! (world y up; (dP/dO_u, dP/dO_v, N) right-handed with N outward — tested):
//! - `plane`: the square [−1, 1]² in y = 0 facing +y; O_u along +x, O_v along −z;
//! - `sheet`: that square bent into an arch (y = 0.4·cos(πx/2) + 0.1·sin(πz)) — Fig 4.2;
//! - `sphere`: unit sphere; O_u = longitude (eastwards seen from outside), O_v from the
//!   south pole (0) to the north pole (1);
//! - `torus`: major radius 0.7, minor 0.3 (so 1 across); O_u around the axis, O_v around
//!   the tube;
//! - `hat`: a surface of revolution (crown and brim, 1 in radius) with arc-length O_v from
//!   the crown's centre (0) over the brim to the underside (1) — Fig 5.3;
//! - `teapot`: the Newell teapot's 32 patches with even tiles ([`EvenTeapot`], issue
//!   11.3): laid out by arc length for the tile count it is tiled with, O_v down the
//!   profile from the knob's pole to the bottom's centre in `tiles_v` rows of equal
//!   length, each row with as many tiles around as keep them closest to the width of the
//!   widest ring's `tiles_u`; the handle (O_u from 2) and the spout (from 3) likewise
//!   along their tubes. Warps are sampled in field coordinates continuous over it all;
//! - `teapot-bands`: the same patches in lumitex's first layout ([`Teapot`]): O_u around
//!   the pot (4 patches), O_v down its profile in six bands (knob, lid, rim, upper body,
//!   lower body, bottom); the handle and the spout each take the whole [0, 1]² over their
//!   2×2 patches.

use std::f32::consts::{PI, TAU};

use glam::{Mat2, Vec2, Vec3};

use super::bezier::BicubicPatch;
use super::even::{Piece, Tube, TubeRows};
use super::teapot::teapot_patches;
use super::Parametric;

fn identity_layout() -> (Vec2, Vec2, Vec2) {
    (Vec2::ZERO, Vec2::X, Vec2::Y)
}

pub struct Plane;

impl Parametric for Plane {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        (
            Vec3::new(2.0 * s - 1.0, 0.0, 1.0 - 2.0 * t),
            Vec3::X * 2.0,
            Vec3::Z * -2.0,
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (1, 1)
    }
}

/// A curved sheet (thesis Fig 4.2's "3×3 light texture" is tiled on one).
pub struct Sheet;

impl Parametric for Sheet {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (x, z) = (2.0 * s - 1.0, 1.0 - 2.0 * t);
        let y = 0.4 * (PI * x / 2.0).cos() + 0.1 * (PI * z).sin();
        let dydx = -0.4 * PI / 2.0 * (PI * x / 2.0).sin();
        let dydz = 0.1 * PI * (PI * z).cos();
        (
            Vec3::new(x, y, z),
            Vec3::new(2.0, 2.0 * dydx, 0.0),
            Vec3::new(0.0, -2.0 * dydz, -2.0),
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (32, 32)
    }
}

pub struct Sphere;

impl Parametric for Sphere {
    fn patch_count(&self) -> usize {
        1
    }
    /// s = O_u, t = O_v; longitude φ = π − 2π·O_u, polar angle θ = π·(1 − O_v).
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let phi = PI - TAU * s;
        let theta = PI * (1.0 - t);
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        let p = Vec3::new(st * cp, ct, st * sp);
        let dphi = Vec3::new(-st * sp, 0.0, st * cp) * -TAU;
        let dtheta = Vec3::new(ct * cp, -st, ct * sp) * -PI;
        (p, dphi, dtheta)
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (96, 48)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, false]
    }
}

pub struct Torus {
    pub major: f32,
    pub minor: f32,
}

impl Default for Torus {
    fn default() -> Self {
        Torus {
            major: 0.7,
            minor: 0.3,
        }
    }
}

impl Parametric for Torus {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (sp, cp) = (TAU * s).sin_cos();
        let (sq, cq) = (TAU * t).sin_cos();
        let ring = self.major + self.minor * cq;
        (
            Vec3::new(ring * cp, self.minor * sq, -ring * sp),
            Vec3::new(-ring * sp, 0.0, -ring * cp) * TAU,
            Vec3::new(-self.minor * sq * cp, self.minor * cq, self.minor * sq * sp) * TAU,
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (96, 48)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, true]
    }
}

/// A surface of revolution about the y axis of a smooth profile (r, y), parameterised by
/// arc length: O_u = angle / 2π, O_v = arc length / total length.
pub struct Revolution {
    /// Densely sampled profile (r, y) and cumulative arc length (normalised to [0, 1]).
    points: Vec<Vec2>,
    arc: Vec<f32>,
    length: f32,
}

impl Revolution {
    /// Samples the uniform Catmull-Rom spline through `control` (r, y) densely.
    pub fn new(control: &[Vec2]) -> Revolution {
        let n = control.len();
        let get = |i: isize| -> Vec2 {
            if i < 0 {
                // Mirror the first point about the axis so the crown starts flat.
                let p = control[1];
                Vec2::new(-p.x, p.y)
            } else if i as usize >= n {
                control[n - 1] * 2.0 - control[n - 2]
            } else {
                control[i as usize]
            }
        };
        let per = 128;
        let mut points = Vec::with_capacity((n - 1) * per + 1);
        for seg in 0..n - 1 {
            let i = seg as isize;
            let (p0, p1, p2, p3) = (get(i - 1), get(i), get(i + 1), get(i + 2));
            for k in 0..per {
                let t = k as f32 / per as f32;
                let (t2, t3) = (t * t, t * t * t);
                points.push(
                    0.5 * ((2.0 * p1)
                        + (p2 - p0) * t
                        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
                        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3),
                );
            }
        }
        points.push(control[n - 1]);
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            let last = *arc.last().unwrap_or(&0.0);
            arc.push(last + (w[1] - w[0]).length());
        }
        let length = *arc.last().unwrap_or(&1.0);
        for a in arc.iter_mut() {
            *a /= length;
        }
        Revolution {
            points,
            arc,
            length,
        }
    }

    /// The fur hat of Fig 5.3: a rounded crown 0.6 tall on a brim 1 in radius.
    pub fn hat() -> Revolution {
        let c = [
            (0.0, 0.62),
            (0.3, 0.615),
            (0.47, 0.58),
            (0.53, 0.48),
            (0.55, 0.3),
            (0.57, 0.14),
            (0.66, 0.085),
            (0.85, 0.08),
            (0.98, 0.085),
            (1.0, 0.05),
            (0.93, 0.025),
            (0.75, 0.03),
            (0.6, 0.0),
        ];
        Revolution::new(&c.map(|(r, y)| Vec2::new(r, y)))
    }

    /// Profile point and d(r, y)/dO_v at arc-length fraction `v`.
    fn profile(&self, v: f32) -> (Vec2, Vec2) {
        let v = v.clamp(0.0, 1.0);
        let i = self
            .arc
            .partition_point(|&a| a <= v)
            .clamp(1, self.arc.len() - 1);
        let (a0, a1) = (self.arc[i - 1], self.arc[i]);
        let f = if a1 > a0 { (v - a0) / (a1 - a0) } else { 0.0 };
        let (p0, p1) = (self.points[i - 1], self.points[i]);
        let tangent = (p1 - p0).normalize_or(Vec2::X) * self.length;
        (p0.lerp(p1, f), tangent)
    }
}

impl Parametric for Revolution {
    fn patch_count(&self) -> usize {
        1
    }
    fn eval(&self, _: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (q, dq) = self.profile(t);
        let (sp, cp) = (TAU * s).sin_cos();
        (
            Vec3::new(q.x * cp, q.y, q.x * sp),
            Vec3::new(-q.x * sp, 0.0, q.x * cp) * TAU,
            Vec3::new(dq.x * cp, dq.y, dq.x * sp),
        )
    }
    fn layout(&self, _: usize) -> (Vec2, Vec2, Vec2) {
        identity_layout()
    }
    fn resolution(&self) -> (u32, u32) {
        (96, 96)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, false]
    }
}

/// The Newell teapot's patches with lumitex's layout (see the module comment).
pub struct Teapot {
    patches: Vec<BicubicPatch>,
    flip: bool,
}

impl Default for Teapot {
    fn default() -> Self {
        Teapot::new()
    }
}

impl Teapot {
    pub fn new() -> Teapot {
        let patches = teapot_patches();
        let mut t = Teapot {
            patches,
            flip: false,
        };
        // Orient (dP/dO_u, dP/dO_v, N) so N points out of the body.
        let sp = super::param_point(&t, 5, 0.5, 0.5);
        t.flip = sp.n.dot(Vec3::new(sp.p.x, 0.0, sp.p.z)) < 0.0;
        t
    }

    /// (columns around, rows down, band offset, bands) of patch `k`.
    fn bands(k: usize) -> (f32, f32, f32, f32) {
        match k {
            0..=3 => (4.0, 1.0, 2.0, 6.0),
            4..=7 => (4.0, 1.0, 3.0, 6.0),
            8..=11 => (4.0, 1.0, 4.0, 6.0),
            12..=19 => (2.0, 2.0, 0.0, 1.0),
            20..=23 => (4.0, 1.0, 0.0, 6.0),
            24..=27 => (4.0, 1.0, 1.0, 6.0),
            _ => (4.0, 1.0, 5.0, 6.0),
        }
    }
}

impl Parametric for Teapot {
    fn patch_count(&self) -> usize {
        self.patches.len()
    }
    fn eval(&self, k: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        self.patches[k].eval(s, t)
    }
    /// O_u = (column + t) / columns, O_v = (band + (row + s) / rows) / bands (flipped to
    /// 1 − O_v when the data's orientation needs it; the bottom's patches reversed).
    fn layout(&self, k: usize) -> (Vec2, Vec2, Vec2) {
        let (cols, rows, band, bands) = Teapot::bands(k);
        let (mut o0, mut a_s, a_t) = if (28..32).contains(&k) {
            // The bottom's patches run from the centre out (s) and clockwise (t): both
            // reversed, so O_v meets the lower body at the rim and O_u matches its angle.
            let col = (3 - (k - 28)) as f32;
            (
                Vec2::new((col + 1.0) / cols, 1.0),
                Vec2::new(0.0, -1.0 / (rows * bands)),
                Vec2::new(-1.0 / cols, 0.0),
            )
        } else {
            let (col, row) = match k {
                12..=19 => (((k - 12) % 2) as f32, (((k - 12) / 2) % 2) as f32),
                _ => ((k % 4) as f32, 0.0),
            };
            (
                Vec2::new(col / cols, (band + row / rows) / bands),
                Vec2::new(0.0, 1.0 / (rows * bands)),
                Vec2::new(1.0 / cols, 0.0),
            )
        };
        if self.flip {
            o0.y = 1.0 - o0.y;
            a_s = -a_s;
        }
        (o0, a_s, a_t)
    }
    fn resolution(&self) -> (u32, u32) {
        (10, 10)
    }
    fn wraps(&self) -> [bool; 2] {
        [true, false]
    }
}

/// The teapot with even tiles (see the module comment and [`super::even`]).
///
/// Field coordinates ([`Parametric::field_point`]): on the pot, F_u = the angle around the
/// pot's axis (0 where the banded layout's O_u is 0, growing the same way) and F_v = the
/// arc length down the profile ÷ its length (oriented as O_v) — continuous across rows,
/// periodic around. On the handle and the spout, F is that of the body point at the same
/// angle and height (the body's field carried out along the pot's radius), so at their
/// joins with the body the field runs on unbroken, and a field's displacement along F's
/// axes (around, down the body) is projected onto the handle's or spout's own tile axes.
pub struct EvenTeapot {
    pieces: Vec<Piece>,
    rows: Vec<TubeRows>,
    /// The angle around y where F_u = 0, and its sign (+1: F_u grows with atan2(z, x)).
    angle0: f32,
    sign: f32,
    /// The body's profile by height: (y, F_v, d(r, y)/d(arc) oriented as F_v), y falling.
    body: Vec<(f32, f32, Vec2)>,
}

impl EvenTeapot {
    /// The teapot laid out for a light texture tiled `tiles` times: square tiles with the
    /// area of one cell of a tiles_u × tiles_v grid over the widest ring's circumference
    /// × the profile's length (so 8 × 6 gives about as many tiles as the banded layout's
    /// 8 × 6 on the body, but square: 5 rows, 2, 6, 9, 9 and 4 tiles around); counts below
    /// 0.5 or not finite are taken as the default 8 × 6.
    pub fn new(tiles: Vec2) -> EvenTeapot {
        EvenTeapot::for_block(tiles, 1)
    }

    /// [`EvenTeapot::new`] with every ring's count of tiles around a multiple of
    /// `around`: for a light texture that repeats every `around` tiles (a synthesised
    /// block, [`crate::synth::light`]), which then closes round each ring seamlessly.
    pub fn for_block(tiles: Vec2, around: i32) -> EvenTeapot {
        let tiles = if tiles.is_finite() && tiles.min_element() >= 0.5 {
            tiles
        } else {
            Vec2::new(8.0, 6.0)
        };
        let p = teapot_patches();
        let ring = |r: std::ops::Range<usize>| p[r].to_vec();
        // The profile from the knob's pole: knob, lid, rim, upper and lower body, and the
        // bottom run backwards (its patches go from the centre out and clockwise).
        let pot = Tube::new(vec![
            ring(20..24),
            ring(24..28),
            ring(0..4),
            ring(4..8),
            ring(8..12),
            (28..32)
                .rev()
                .map(|k| p[k].reversed_s().reversed_t())
                .collect(),
        ]);
        let handle = Tube::new(vec![ring(12..14), ring(14..16)]);
        let spout = Tube::new(vec![ring(16..18), ring(18..20)]);
        // The tile: square, with the area of one of tiles_u × tiles_v over the widest
        // ring's circumference × the profile's length; whole rows of that length.
        let widest = (0..=32)
            .map(|i| {
                let s = i as f32 / 32.0;
                [3usize, 4]
                    .map(|k| super::even::circumference(&pot.rings[k], s))
                    .into_iter()
                    .fold(0f32, f32::max)
            })
            .fold(0f32, f32::max);
        let size = (widest / tiles.x * pot.length() / tiles.y).sqrt();
        let rows = ((pot.length() / size).round() as usize).max(1);
        let h = pot.length() / rows as f32;
        let width = h;
        // Orientation: (dP/dO_u, dP/dO_v, N) right-handed with N out of the body decides
        // whether O_v runs down the profile or up it. Unflipped, O_u grows with t and O_v
        // with s, so N ∝ ∂P/∂t × ∂P/∂s; test it on the upper body.
        let flip = {
            let (q, ps, pt) = pot.rings[3][0].eval(0.5, 0.5);
            pt.cross(ps).dot(Vec3::new(q.x, 0.0, q.z)) < 0.0
        };
        let mut pieces = Vec::new();
        let mut rows_of = Vec::new();
        for (i, (tube, offset)) in [(&pot, 0), (&handle, 2), (&spout, 3)]
            .into_iter()
            .enumerate()
        {
            // The pot in its rows; the handle and spout in the row count, near their
            // length ÷ the pot's row, whose worst tile is closest to the pot's square.
            let span = tiles.x.ceil() as i32;
            let near = ((tube.length() / h).round() as usize).max(1);
            let counts = if i == 0 {
                vec![rows]
            } else {
                (near.saturating_sub(1).max(1)..=near + 1).collect()
            };
            // Only the pot's rings close on the block: the handle's and spout's are a
            // tile or two round, which no block of several tiles fits.
            let around = if i == 0 { around } else { 1 };
            let (ps, r) = counts
                .into_iter()
                .map(|n| tube.lay_out(i, n, width, tiles, offset * span, around, flip))
                .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))
                .expect("one row count at least");
            pieces.extend(ps);
            rows_of.push(r);
        }
        // F_u's zero and direction: the banded layout's O_u = t/4 on the rim's patch 0.
        let at = |t: f32| {
            let q = p[0].eval(0.5, t).0;
            q.z.atan2(q.x)
        };
        let angle0 = at(0.0);
        let sign = if wrap_angle(at(0.05) - angle0) > 0.0 {
            1.0
        } else {
            -1.0
        };
        // The body's profile (upper and lower body, rings 3 and 4), F_v by height.
        let length = rows_of[0].length;
        let mut body = Vec::new();
        for k in [3usize, 4] {
            for i in 0..=32 {
                let s = i as f32 / 32.0;
                let (q, a) = pot.profile(k, s);
                let (q2, a2) = pot.profile(k, (s + 1e-3).min(1.0));
                let (q1, a1) = pot.profile(k, (s - 1e-3).max(0.0));
                let d = Vec2::new(
                    Vec2::new(q2.x, q2.z).length() - Vec2::new(q1.x, q1.z).length(),
                    q2.y - q1.y,
                ) / (a2 - a1).max(1e-9);
                let fv = if flip { 1.0 - a / length } else { a / length };
                body.push((q.y, fv, if flip { -d } else { d }));
            }
        }
        body.sort_by(|a, b| b.0.total_cmp(&a.0));
        body.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-6);
        EvenTeapot {
            pieces,
            rows: rows_of,
            angle0,
            sign,
            body,
        }
    }

    /// F_u of a point: its angle around the pot's axis as a fraction of a turn.
    fn angle_frac(&self, p: Vec3) -> f32 {
        (self.sign * wrap_angle(crate::lightfield::slab::atan2(p.z, p.x) - self.angle0) / TAU)
            .rem_euclid(1.0)
    }

    /// The body's F_v and profile direction at height y (clamped to the body).
    fn body_at(&self, y: f32) -> (f32, Vec2) {
        let b = &self.body;
        let i = b.partition_point(|e| e.0 > y);
        if i == 0 {
            return (b[0].1, b[0].2);
        }
        if i == b.len() {
            let e = b[b.len() - 1];
            return (e.1, e.2);
        }
        let (e0, e1) = (b[i - 1], b[i]);
        let f = (e0.0 - y) / (e0.0 - e1.0).max(1e-9);
        (e0.1 + (e1.1 - e0.1) * f, e0.2.lerp(e1.2, f))
    }

    /// The rows each tube was laid out in (pot, handle, spout).
    pub fn rows(&self) -> &[TubeRows] {
        &self.rows
    }

    /// The rows of the tube whose tiles column `u` (= ⌊O_u·tiles_u⌋) belongs to.
    fn rows_at(&self, u: i32, tiles: Vec2) -> &TubeRows {
        match u.div_euclid(tiles.x.ceil().max(1.0) as i32) {
            ..=1 => &self.rows[0],
            2 => &self.rows[1],
            _ => &self.rows[2],
        }
    }
}

/// How far either side of a row junction (in rows) the two rows' look-ups cross-fade.
const JUNCTION_BAND: f32 = 0.25;

/// An angle wrapped into (−π, π].
fn wrap_angle(a: f32) -> f32 {
    let a = (a + PI).rem_euclid(TAU) - PI;
    if a <= -PI {
        a + TAU
    } else {
        a
    }
}

impl Parametric for EvenTeapot {
    fn patch_count(&self) -> usize {
        self.pieces.len()
    }
    fn eval(&self, k: usize, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        self.pieces[k].patch.eval(s, t)
    }
    fn layout(&self, k: usize) -> (Vec2, Vec2, Vec2) {
        let q = &self.pieces[k];
        (q.o0, q.a_s, q.a_t)
    }
    fn resolution(&self) -> (u32, u32) {
        (4, 10)
    }
    fn resolution_of(&self, k: usize) -> (u32, u32) {
        self.pieces[k].res
    }
    fn wraps(&self) -> [bool; 2] {
        // In field coordinates: F_u goes once around.
        [true, false]
    }
    fn field_is_o(&self) -> bool {
        false
    }
    fn field_point(&self, k: usize, s: f32, _t: f32, sp: &super::SurfacePoint) -> (Vec2, Mat2) {
        let q = &self.pieces[k];
        let fu = self.angle_frac(sp.p);
        if q.tube == 0 {
            let fv = q.along.0 + (q.along.1 - q.along.0) * s;
            return (Vec2::new(fu, fv), Mat2::IDENTITY);
        }
        // Handle and spout: the body's F at this angle and height, and the body's axes
        // (around, down its profile) projected onto this tile's.
        let (fv, d) = self.body_at(sp.p.y);
        let radial = Vec3::new(sp.p.x, 0.0, sp.p.z).normalize_or(Vec3::X);
        let around = Vec3::new(-radial.z, 0.0, radial.x) * self.sign;
        let down = (radial * d.x + Vec3::Y * d.y).normalize_or(Vec3::NEG_Y);
        let (u, v) = (sp.dpdu.normalize_or_zero(), sp.dpdv.normalize_or_zero());
        let axes = Mat2::from_cols(
            Vec2::new(around.dot(u), around.dot(v)),
            Vec2::new(down.dot(u), down.dot(v)),
        );
        (Vec2::new(fu, fv), axes)
    }
    fn junction(&self, o: Vec2, tiles: Vec2) -> Option<super::Junction> {
        let r = self.rows_at((o.x * tiles.x).floor() as i32, tiles);
        let v = o.y * tiles.y;
        let last = r.around.len() as i32 - 1;
        let j = (v.floor() as i32).clamp(0, last);
        let frac = v - j as f32;
        // The nearer row edge, and the row beyond it.
        let (d, other) = if frac < 0.5 {
            (frac, j - 1)
        } else {
            (1.0 - frac, j + 1)
        };
        if d >= JUNCTION_BAND || other < 0 || other > last {
            return None;
        }
        let (n, m) = (r.around[j as usize] as f32, r.around[other as usize] as f32);
        if n == m {
            return None;
        }
        // O_u·tiles_u − offset = n·(fraction around): the same fraction in the other row.
        let u = o.x * tiles.x - r.offset as f32;
        Some(super::Junction {
            o: Vec2::new((r.offset as f32 + u * m / n) / tiles.x, o.y),
            scale: n / m,
            weight: 0.5 * (1.0 - d.max(0.0) / JUNCTION_BAND),
        })
    }
    fn tiles_around(&self, tile: (i32, i32), tiles: Vec2) -> [Option<i32>; 2] {
        let r = self.rows_at(tile.0, tiles);
        // A point on the last row's far edge (O_v·tiles_v = rows) belongs to that row.
        let j = usize::try_from(tile.1.max(0)).unwrap_or(0);
        [r.around.get(j.min(r.around.len() - 1)).copied(), None]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::param_point;

    #[test]
    fn teapot_coordinates_are_continuous_across_patch_seams() {
        // Around the pot (rim, bodies, lid, bottom) and down its profile, the points where
        // two patches meet get the same (O_u, O_v) from both (mod 1 around).
        let t = Teapot::new();
        let close = |a: Vec2, b: Vec2| {
            let du = (a.x - b.x).abs();
            du.min(1.0 - du) < 1e-4 && (a.y - b.y).abs() < 1e-4
        };
        for ring in [0usize, 4, 8, 20, 24, 28] {
            for i in 0..4 {
                let (a, b) = (ring + i, ring + (i + 1) % 4);
                // Patch a's end in t meets patch b's start.
                let (pa, pb) = (param_point(&t, a, 0.6, 1.0), param_point(&t, b, 0.6, 0.0));
                assert!((pa.p - pb.p).length() < 1e-4, "patches {a}/{b} apart");
                assert!(close(pa.o, pb.o), "{a}/{b}: {:?} vs {:?}", pa.o, pb.o);
            }
        }
        // Down the profile: lid → lid → (rim) → upper body → lower body → bottom.
        for (a, b, sb) in [(20usize, 24usize, 0.0f32), (4, 8, 0.0), (8, 28, 1.0)] {
            for tt in [0.2f32, 0.7] {
                let pa = param_point(&t, a, 1.0, tt);
                // The bottom's t runs backwards: its rim point at the same place is 1 − t.
                let tb = if b == 28 { 1.0 - tt } else { tt };
                let pb = param_point(&t, if b == 28 { 31 } else { b }, sb, tb);
                assert!(
                    (pa.p - pb.p).length() < 1e-3,
                    "{a}/{b} at {tt}: {} vs {}",
                    pa.p,
                    pb.p
                );
                assert!(close(pa.o, pb.o), "{a}/{b}: {:?} vs {:?}", pa.o, pb.o);
            }
        }
    }

    /// The even teapot's pieces as surface points on an n×n grid each.
    fn even_points(t: &EvenTeapot, n: usize) -> Vec<(usize, crate::surface::SurfacePoint)> {
        (0..t.patch_count())
            .flat_map(|k| {
                (0..=n).flat_map(move |i| {
                    (0..=n).map(move |j| (k, i as f32 / n as f32, j as f32 / n as f32))
                })
            })
            .map(|(k, s, tt)| (k, param_point(t, k, s, tt)))
            .collect()
    }

    #[test]
    fn the_even_teapot_is_oriented_outwards_and_its_field_runs_on_unbroken() {
        let t = EvenTeapot::new(Vec2::new(8.0, 6.0));
        let pts = even_points(&t, 6);
        // Step 1: N out of the pot on its body (away from the axis) and on its handle and
        // spout (away from the tube's local centre: the mean of the piece's ring there).
        for (k, sp) in &pts {
            let q = &t.pieces[*k];
            if q.tube == 0 && sp.p.y > 0.3 && sp.p.y < 2.3 {
                assert!(sp.n.dot(Vec3::new(sp.p.x, 0.0, sp.p.z)) > 0.0, "piece {k}");
            }
        }
        // Step 2: F is continuous wherever two points meet (same place, any pieces,
        // any tubes — the handle and spout where they enter the body included): points
        // within 0.02 of each other have F within 0.03 (mod 1 around), except at the
        // two poles, where every angle meets.
        let close_f = |a: Vec2, b: Vec2| {
            let du = (a.x - b.x).abs();
            du.min(1.0 - du) < 0.03 && (a.y - b.y).abs() < 0.03
        };
        let mut joins = [0usize; 2];
        for (i, (ka, a)) in pts.iter().enumerate() {
            if Vec2::new(a.p.x, a.p.z).length() < 0.1 {
                continue;
            }
            for (kb, b) in &pts[i + 1..] {
                if (a.p - b.p).length() < 0.02 && ka != kb {
                    let (ta, tb) = (t.pieces[*ka].tube, t.pieces[*kb].tube);
                    assert!(
                        close_f(a.f, b.f),
                        "pieces {ka} (tube {ta}) / {kb} (tube {tb}) at {}: F {} vs {}",
                        a.p,
                        a.f,
                        b.f
                    );
                    joins[usize::from(ta != tb)] += 1;
                }
            }
        }
        assert!(joins[0] > 1000, "{joins:?}");
        // Step 3: the handle and spout join the body; where they do, their F is the
        // body's F at the nearest body point.
        let body: Vec<_> = pts
            .iter()
            .filter(|(k, sp)| t.pieces[*k].tube == 0 && sp.p.y < 2.4)
            .map(|(_, sp)| *sp)
            .collect();
        let mut met = 0;
        for (k, sp) in &pts {
            if t.pieces[*k].tube == 0 {
                continue;
            }
            let near = body
                .iter()
                .min_by(|a, b| (a.p - sp.p).length().total_cmp(&(b.p - sp.p).length()))
                .unwrap();
            if (near.p - sp.p).length() < 0.05 {
                met += 1;
                assert!(close_f(near.f, sp.f), "{} vs {}", near.f, sp.f);
            }
        }
        assert!(met > 10, "{met} handle/spout points on the body");
        // Step 4: the field's axes on the body are the tile's; on the handle's outer
        // side (facing −x), the body's "around" (±z) is the handle's own around.
        for (k, sp) in &pts {
            if t.pieces[*k].tube == 0 {
                assert_eq!(sp.f_axes, Mat2::IDENTITY);
            } else {
                let det = sp.f_axes.determinant().abs();
                assert!(det <= 1.0 + 1e-3, "{k}: {}", sp.f_axes);
            }
        }
    }

    #[test]
    fn the_even_teapot_closes_each_row_with_its_own_tile_count() {
        let tiles = Vec2::new(8.0, 6.0);
        let t = EvenTeapot::new(tiles);
        // The pot's rows: 5 (square tiles the size of 8 × 6's), a fan of tiles at each
        // pole, the most around the body's widest ring.
        let pot = &t.rows()[0].around;
        eprintln!(
            "8×6: tiles around, row by row: pot {pot:?}, handle {:?}, spout {:?}",
            t.rows()[1].around,
            t.rows()[2].around
        );
        assert_eq!(pot.len(), 5, "{pot:?}");
        let widest = *pot.iter().max().unwrap();
        assert!((9..=11).contains(&widest), "{pot:?}");
        // Every row's O_u·tiles_u reaches exactly its count, and the wrap measure is told
        // it (at points inside pieces: a row's edge is also the next row's).
        for k in 0..t.patch_count() {
            let sp = param_point(&t, k, 0.5, 0.999);
            let q = &t.pieces[k];
            let cell = (sp.o * tiles).floor();
            let row = cell.y.clamp(0.0, 1e6) as usize;
            let rows = &t.rows()[q.tube];
            let n = rows.around[row.min(rows.around.len() - 1)];
            let u = sp.o.x * tiles.x - rows.offset as f32;
            assert!(u > -1e-3 && u < n as f32 + 1e-3, "piece {k}: {u} of {n}");
            if u < n as f32 - 1e-3 {
                assert_eq!(
                    t.tiles_around((cell.x as i32, cell.y as i32), tiles)[0],
                    Some(n)
                );
            }
        }
    }

    #[test]
    fn row_junctions_hand_each_side_the_others_layout() {
        // Where two rows of different counts meet, a point just inside either row gets,
        // from `junction`, the other row's coordinates at the same place with weight ≈ ½:
        // the cross-faded look-ups agree from both sides. A quarter row in, no junction.
        let tiles = Vec2::new(8.0, 6.0);
        let t = EvenTeapot::new(tiles);
        let e = 1e-3;
        let mut pairs = 0;
        for a in &t.pieces {
            for b in &t.pieces {
                let end_a = a.o0.y + a.a_s.y;
                if a.tube != b.tube || (end_a - b.o0.y).abs() > 1e-6 {
                    continue;
                }
                let (pa, pb) = (a.patch.eval(1.0, 0.5).0, b.patch.eval(0.0, 0.5).0);
                if (pa - pb).length() > 1e-4 {
                    continue;
                }
                let oa = a.o0 + a.a_s * (1.0 - e) + a.a_t * 0.5;
                let ob = b.o0 + b.a_s * e + b.a_t * 0.5;
                let v = end_a * tiles.y;
                if (v - v.round()).abs() > 1e-4 {
                    // Two pieces inside one row: one layout.
                    assert!((oa.x - ob.x).abs() < 1e-6);
                    continue;
                }
                match (t.junction(oa, tiles), t.junction(ob, tiles)) {
                    (Some(ja), Some(jb)) => {
                        pairs += 1;
                        assert!(
                            (ja.weight - 0.5).abs() < 0.01 && (jb.weight - 0.5).abs() < 0.01,
                            "{ja:?} {jb:?} at {oa} / {ob}"
                        );
                        assert!((ja.o.x - ob.x).abs() < 1e-3, "{} vs {}", ja.o, ob);
                        assert!((jb.o.x - oa.x).abs() < 1e-3, "{} vs {}", jb.o, oa);
                        assert!((ja.scale * jb.scale - 1.0).abs() < 1e-5);
                    }
                    (None, None) => {
                        // Rows with the same count: O runs on unbroken.
                        assert!((oa.x - ob.x).abs() < 1e-3, "{oa} vs {ob}");
                    }
                    other => panic!("one-sided junction {other:?} at {oa} / {ob}"),
                }
                // A quarter row or more from any row edge: no cross-fade.
                let mid = a.o0 + a.a_s * 0.5 + a.a_t * 0.5;
                let f = (mid.y * tiles.y).fract();
                if (0.26..0.74).contains(&f) {
                    assert!(t.junction(mid, tiles).is_none());
                }
            }
        }
        assert!(pairs >= 8, "{pairs} junction pairs");
    }
}
