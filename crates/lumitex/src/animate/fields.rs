//! ST displacement fields (thesis 3.2): each maps (x, y, time) → (ds, dt), where x, y are
//! ST coordinates of a standalone light field or global surface coordinates of a light
//! texture. All fields are pure functions of their arguments (thread-safe, deterministic).

use std::fmt::Debug;

use glam::{Vec2, Vec3};

use super::keyframe::Keyed;
use crate::author::noise::LatticeNoise;

/// A displacement of the ST grid over time.
pub trait DisplacementField: Send + Sync + Debug {
    /// (dispS, dispT) at (x, y) at `time` (seconds).
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2;
    /// Bound on |dispS| and |dispT| for x, y in [0, 1] (documented per field; tested).
    fn bound(&self) -> f32;
    /// Smallest feature length in x, y units (sets the resolution of
    /// [`super::grid::FieldGrid`]).
    fn feature_size(&self) -> f32;
}

/// Turbulent warp (3.2.1): 3D lattice noise with time as the third dimension, values in
/// [−0.5, 0.5], "separate samplings of the function for each of the S and T directions",
/// scaled by `amplitude`. |disp| ≤ 0.5·|amplitude|.
#[derive(Clone, Debug)]
pub struct TurbulentWarp {
    pub amplitude: f32,
    /// Lattice cells per unit of x and y.
    pub frequency: f32,
    /// Lattice cells per second along the time axis.
    pub speed: f32,
    noise: LatticeNoise,
}

impl TurbulentWarp {
    pub fn new(amplitude: f32, frequency: f32, speed: f32, seed: u64) -> Self {
        TurbulentWarp {
            amplitude,
            frequency,
            speed,
            noise: LatticeNoise::new(seed),
        }
    }
}

/// Offset between the S and T samplings of one noise (far apart in the lattice).
const T_OFFSET: Vec3 = Vec3::new(71.31, 113.17, 37.73);

impl DisplacementField for TurbulentWarp {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        let p = Vec3::new(x * self.frequency, y * self.frequency, time * self.speed);
        Vec2::new(self.noise.noise(p), self.noise.noise(p + T_OFFSET)) * self.amplitude
    }
    fn bound(&self) -> f32 {
        0.5 * self.amplitude.abs()
    }
    fn feature_size(&self) -> f32 {
        1.0 / self.frequency.abs().max(1e-3)
    }
}

/// Wind (3.2.1): the solid-space gas of Ebert et al. — gas rises (along +y) while its
/// sample point travels a horizontal helical path of radius `swirl` (in lattice units),
/// one turn per `1/speed` seconds, the phase advancing with height so the swirl winds
/// upward. Two octaves of lattice noise, scaled to [−0.5, 0.5], times `amplitude`;
/// |disp| ≤ 0.5·|amplitude|.
#[derive(Clone, Debug)]
pub struct Wind {
    pub amplitude: f32,
    pub frequency: f32,
    /// Turns of the helix per second.
    pub speed: f32,
    /// Rise of the gas in lattice units per second.
    pub rise: f32,
    /// Radius of the helical path in lattice units.
    pub swirl: f32,
    noise: LatticeNoise,
}

impl Wind {
    pub fn new(amplitude: f32, frequency: f32, speed: f32, seed: u64) -> Self {
        Wind {
            amplitude,
            frequency,
            speed,
            rise: 0.8,
            swirl: 0.6,
            noise: LatticeNoise::new(seed),
        }
    }
    fn gas(&self, p: Vec3) -> f32 {
        (self.noise.noise(p) + 0.5 * self.noise.noise(p * 2.0 + Vec3::splat(17.0))) * (2.0 / 3.0)
    }
}

impl DisplacementField for Wind {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        let (fx, fy) = (x * self.frequency, y * self.frequency);
        let theta = std::f32::consts::TAU * (self.speed * time + 0.25 * fy);
        let p = Vec3::new(
            fx + self.swirl * theta.cos(),
            fy - self.rise * time,
            self.swirl * theta.sin(),
        );
        Vec2::new(self.gas(p), self.gas(p + T_OFFSET)) * self.amplitude
    }
    fn bound(&self) -> f32 {
        0.5 * self.amplitude.abs()
    }
    fn feature_size(&self) -> f32 {
        0.5 / self.frequency.abs().max(1e-3)
    }
}

/// A Bezier curve of any degree n over d ∈ [0, 1] whose control point levels are
/// keyframed: M(d, t') = Σ Bᵢⁿ(d)·Pᵢ(t') (3.2.2). The control points sit at d = i/n, so
/// the curve's X(d) = d and its level Y(d) is this sum.
#[derive(Clone, Debug)]
pub struct Bezier {
    pub points: Vec<Keyed<f32>>,
}

impl Bezier {
    pub fn new(points: Vec<Keyed<f32>>) -> crate::Result<Self> {
        if points.len() < 2 {
            return Err(crate::Error::param(
                "points",
                "a Bezier curve needs at least 2 control points",
            ));
        }
        Ok(Bezier { points })
    }
    /// A curve with constant control levels.
    pub fn constant(levels: &[f32]) -> crate::Result<Self> {
        Self::new(levels.iter().map(|&l| Keyed::constant(l)).collect())
    }
    /// M(d, t') = Σ Bᵢⁿ(d)·Pᵢ(t') (d clamped to [0, 1]) in O(n): the Bernstein weights
    /// are built outwards from the largest one, i* = round(n·d), by their ratio
    /// Bᵢ₊₁/Bᵢ = (n − i)/(i + 1) · d/(1 − d), and normalised by their sum (Σ Bᵢⁿ = 1), so
    /// no binomial overflows and no power of d underflows at any degree; weights below
    /// 1e-17 of the largest are dropped. The ends are exact: M(0) = P₀, M(1) = Pₙ.
    pub fn at(&self, d: f32, time: f32) -> f32 {
        let d = f64::from(d.clamp(0.0, 1.0));
        let n = self.degree();
        let level = |i: usize| f64::from(self.points[i].at(time));
        let mode = ((n as f64 * d).round() as usize).min(n);
        let (mut sum_w, mut sum) = (1.0f64, level(mode));
        let mut w = 1.0f64;
        for i in mode..n {
            w *= (n - i) as f64 / (i + 1) as f64 * (d / (1.0 - d));
            if w < 1e-17 {
                break;
            }
            sum_w += w;
            sum += w * level(i + 1);
        }
        w = 1.0;
        for i in (1..=mode).rev() {
            w *= i as f64 / (n - i + 1) as f64 * ((1.0 - d) / d);
            if w < 1e-17 {
                break;
            }
            sum_w += w;
            sum += w * level(i - 1);
        }
        (sum / sum_w) as f32
    }
    /// Largest |level| of any control point at any key (bounds the curve: convex hull).
    pub fn max_level(&self) -> f32 {
        self.points
            .iter()
            .flat_map(|k| k.keys().iter().map(|x| x.1.abs()))
            .fold(0.0, f32::max)
    }
    fn degree(&self) -> usize {
        self.points.len() - 1
    }
}

/// Spline distortion (3.2.2, Fig 3.9): dispS = M(s, t')·(s − C_s),
/// dispT = M(t, t')·(t − C_t) (a separate curve for T when given), times `amplitude`;
/// |disp| ≤ |amplitude|·max|Pᵢ|·max(C, 1 − C) for x, y in [0, 1].
#[derive(Clone, Debug)]
pub struct SplineDistortion {
    pub amplitude: f32,
    pub curve_s: Bezier,
    pub curve_t: Option<Bezier>,
    pub centre: Vec2,
}

impl DisplacementField for SplineDistortion {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        let mt = self.curve_t.as_ref().unwrap_or(&self.curve_s);
        Vec2::new(
            self.curve_s.at(x, time) * (x - self.centre.x),
            mt.at(y, time) * (y - self.centre.y),
        ) * self.amplitude
    }
    fn bound(&self) -> f32 {
        let m = self
            .curve_s
            .max_level()
            .max(self.curve_t.as_ref().map_or(0.0, Bezier::max_level));
        let c = self
            .centre
            .abs()
            .max(Vec2::ONE - self.centre)
            .abs()
            .max_element();
        self.amplitude.abs() * m * c
    }
    fn feature_size(&self) -> f32 {
        1.0 / (self
            .curve_s
            .degree()
            .max(self.curve_t.as_ref().map_or(1, Bezier::degree)) as f32
            + 1.0)
    }
}

/// Slider displacement (Fig 3.10): dispS = M_s(s, t'), dispT = M_t(t, t'), times
/// `amplitude`; |disp| ≤ |amplitude|·max|Pᵢ|.
#[derive(Clone, Debug)]
pub struct Slider {
    pub amplitude: f32,
    pub curve_s: Bezier,
    pub curve_t: Bezier,
}

impl DisplacementField for Slider {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        Vec2::new(self.curve_s.at(x, time), self.curve_t.at(y, time)) * self.amplitude
    }
    fn bound(&self) -> f32 {
        self.amplitude.abs() * self.curve_s.max_level().max(self.curve_t.max_level())
    }
    fn feature_size(&self) -> f32 {
        1.0 / (self.curve_s.degree().max(self.curve_t.degree()) as f32 + 1.0)
    }
}

/// Which coordinate a repulse point pushes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    S,
    T,
}

/// One repulse point: position (r_s, r_t) and strength k, both keyframed; k > 0 pushes
/// away from the point along its axis, k < 0 pulls towards it.
#[derive(Clone, Debug)]
pub struct RepulsePoint {
    pub position: Keyed<Vec2>,
    pub strength: Keyed<f32>,
    pub axis: Axis,
}

/// Repulse points (3.2.2, Fig 3.11): dispS = Σ_{r∈R_s} k / dist · sign(s − r_s) (and
/// likewise T), times `amplitude`.
///
/// The thesis's formula is singular at the point (dist → 0) and undefined on its axis
/// (s = r_s). lumitex gives it a **core radius** ρ: k / max(dist, ρ) · (s − r_s) /
/// max(|s − r_s|, ρ). Outside the core and away from the axis (dist ≥ ρ and |s − r_s| ≥ ρ)
/// this is exactly the thesis's formula; inside, the magnitude is capped at |k|/ρ and the
/// sign fades linearly through zero on the axis, so the field is finite and continuous
/// everywhere: |disp| ≤ |amplitude|·Σ|k|/ρ.
#[derive(Clone, Debug)]
pub struct Repulse {
    pub amplitude: f32,
    pub points: Vec<RepulsePoint>,
    pub core: f32,
}

impl Repulse {
    /// The push of one point on coordinate offset `along` at distance `dist`.
    #[inline]
    fn push(k: f32, along: f32, dist: f32, core: f32) -> f32 {
        k / dist.max(core) * (along / along.abs().max(core))
    }
}

impl DisplacementField for Repulse {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        let mut d = Vec2::ZERO;
        for p in &self.points {
            let r = p.position.at(time);
            let k = p.strength.at(time);
            let dist = Vec2::new(x - r.x, y - r.y).length();
            match p.axis {
                Axis::S => d.x += Self::push(k, x - r.x, dist, self.core),
                Axis::T => d.y += Self::push(k, y - r.y, dist, self.core),
            }
        }
        d * self.amplitude
    }
    fn bound(&self) -> f32 {
        let ks: f32 = self
            .points
            .iter()
            .map(|p| {
                p.strength
                    .keys()
                    .iter()
                    .map(|k| k.1.abs())
                    .fold(0.0, f32::max)
            })
            .sum();
        self.amplitude.abs() * ks / self.core
    }
    fn feature_size(&self) -> f32 {
        self.core
    }
}

/// A field made periodic in x and/or y with the given periods: the field is cross-faded
/// with its copies one period away, f_p(x) = (1 − a)·f(X) + a·f(X − P) with X = x mod P
/// and a = X / P (bilinearly in 2D), so f_p(0) = f_p(P) and f_p is continuous across
/// every period boundary (a warp then tiles seamlessly across light-texture tiles).
/// Bound: that of the inner field (a convex combination).
#[derive(Debug)]
pub struct Periodic<F> {
    pub inner: F,
    pub period_x: Option<f32>,
    pub period_y: Option<f32>,
}

impl<F: DisplacementField> DisplacementField for Periodic<F> {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        let (mx, ax, px) = cross_fade(x, self.period_x);
        let (my, ay, py) = cross_fade(y, self.period_y);
        let mut sum = self.inner.displace(mx, my, time) * ((1.0 - ax) * (1.0 - ay));
        if ax > 0.0 {
            sum += self.inner.displace(mx - px, my, time) * (ax * (1.0 - ay));
        }
        if ay > 0.0 {
            sum += self.inner.displace(mx, my - py, time) * ((1.0 - ax) * ay);
            if ax > 0.0 {
                sum += self.inner.displace(mx - px, my - py, time) * (ax * ay);
            }
        }
        sum
    }
    fn bound(&self) -> f32 {
        self.inner.bound()
    }
    fn feature_size(&self) -> f32 {
        self.inner.feature_size()
    }
}

/// Where `v` falls in its period `p` for [`Periodic`] and [`TimeLoop`]'s cross-fade:
/// (V = v mod p, the weight a = V / p of the copy one period back, p); without a
/// (positive) period, (v, 0, 0): the field itself.
fn cross_fade(v: f32, p: Option<f32>) -> (f32, f32, f32) {
    match p {
        Some(p) if p > 0.0 => {
            let m = v.rem_euclid(p);
            (m, m / p, p)
        }
        _ => (v, 0.0, 0.0),
    }
}

/// A field made periodic in time with period `period` seconds, exactly: cross-faded
/// with itself one period earlier, f_p(t) = (1 − a)·f(T) + a·f(T − P) with T = t mod P
/// and a = T / P, so f_p(t + P) = f_p(t) and f_p is continuous across every loop point
/// (an animation of one period then loops seamlessly). Mid-loop the two copies are mixed
/// half and half, which calms a noise field there by up to 1/√2. Bound: the inner one's.
#[derive(Debug)]
pub struct TimeLoop<F> {
    pub inner: F,
    pub period: f32,
}

impl<F: DisplacementField> DisplacementField for TimeLoop<F> {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        let (t, a, p) = cross_fade(time, Some(self.period));
        let now = self.inner.displace(x, y, t) * (1.0 - a);
        if a > 0.0 {
            now + self.inner.displace(x, y, t - p) * a
        } else {
            now
        }
    }
    fn bound(&self) -> f32 {
        self.inner.bound()
    }
    fn feature_size(&self) -> f32 {
        self.inner.feature_size()
    }
}

impl<T: DisplacementField + ?Sized> DisplacementField for &T {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        (**self).displace(x, y, time)
    }
    fn bound(&self) -> f32 {
        (**self).bound()
    }
    fn feature_size(&self) -> f32 {
        (**self).feature_size()
    }
}

/// `field` made periodic over a surface's wraps ([`crate::surface::Parametric::wraps`]):
/// a light texture tiled `tiles` times samples the field at O·tiles, so a surface that
/// closes across O_u = 0 ≡ 1 needs the period tiles_u in x (and likewise in y). A field
/// that already repeats with that period is unchanged.
pub fn over_surface(
    field: &dyn DisplacementField,
    wraps: [bool; 2],
    tiles: Vec2,
) -> Periodic<&dyn DisplacementField> {
    Periodic {
        inner: field,
        period_x: wraps[0].then_some(tiles.x),
        period_y: wraps[1].then_some(tiles.y),
    }
}

impl DisplacementField for Box<dyn DisplacementField> {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        (**self).displace(x, y, time)
    }
    fn bound(&self) -> f32 {
        (**self).bound()
    }
    fn feature_size(&self) -> f32 {
        (**self).feature_size()
    }
}

/// The sum of any fields; bound: the sum of their bounds.
#[derive(Debug, Default)]
pub struct Stack(pub Vec<Box<dyn DisplacementField>>);

impl DisplacementField for Stack {
    fn displace(&self, x: f32, y: f32, time: f32) -> Vec2 {
        self.0
            .iter()
            .fold(Vec2::ZERO, |acc, f| acc + f.displace(x, y, time))
    }
    fn bound(&self) -> f32 {
        self.0.iter().map(|f| f.bound()).sum()
    }
    fn feature_size(&self) -> f32 {
        self.0
            .iter()
            .map(|f| f.feature_size())
            .fold(f32::INFINITY, f32::min)
            .min(1.0)
    }
}
