//! Shading (thesis 3.1.1 rendered its patches with RenderMan shaders in BMRT):
//! RenderMan-like "constant" and "plastic", Kajiya-Kay hair shading for cones and
//! strands, procedural colour (flame-like turbulence indexing a colour spline) and
//! procedural opacity; distant and point lights.

use glam::{Vec2, Vec3};

use crate::author::noise::LatticeNoise;

/// A light source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Light arriving from direction `to_light` (unit, pointing towards the light).
    Distant { to_light: Vec3, colour: Vec3 },
    /// A point light with intensity falling off as 1/d² (RenderMan's pointlight).
    Point { position: Vec3, colour: Vec3 },
}

impl Light {
    /// Direction towards the light from `p`, the distance (∞ for distant) and the
    /// arriving intensity.
    pub fn towards(&self, p: Vec3) -> (Vec3, f32, Vec3) {
        match *self {
            Light::Distant { to_light, colour } => (to_light, f32::INFINITY, colour),
            Light::Point { position, colour } => {
                let d = position - p;
                let l = d.length().max(1e-6);
                (d / l, l, colour / (l * l))
            }
        }
    }
}

/// How a surface reflects light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shader {
    /// RenderMan "constant": the colour, unlit.
    Constant,
    /// RenderMan "plastic": Cs·(Ka·ambient + Kd·diffuse) + Ks·specular(roughness).
    Plastic {
        ka: f32,
        kd: f32,
        ks: f32,
        roughness: f32,
    },
    /// Kajiya-Kay (1989) hair: diffuse ∝ sin(T, L), specular ∝ sin(T, H)^exponent, with
    /// the tangent T along dP/dv (the hair's axis).
    Hair {
        ka: f32,
        kd: f32,
        ks: f32,
        exponent: f32,
    },
}

/// The colour spline of a flame texture: colours at equal spacing over [0, 1],
/// interpolated with Catmull-Rom (thesis 3.1.1: "a dark-brown (at the base) to
/// light-brown (at the tip) color array, which is itself interpolated with a spline").
#[derive(Clone, Debug, PartialEq)]
pub struct ColourSpline(pub Vec<Vec3>);

impl ColourSpline {
    pub fn at(&self, x: f32) -> Vec3 {
        let k = &self.0;
        if k.len() == 1 {
            return k[0];
        }
        let f = x.clamp(0.0, 1.0) * (k.len() - 1) as f32;
        let i = (f as usize).min(k.len() - 2);
        let t = f - i as f32;
        let g = |j: isize| k[(j.clamp(0, k.len() as isize - 1)) as usize];
        let (p0, p1, p2, p3) = (
            g(i as isize - 1),
            g(i as isize),
            g(i as isize + 1),
            g(i as isize + 2),
        );
        let t2 = t * t;
        let t3 = t2 * t;
        let c = (p1 * 2.0
            + (p2 - p0) * t
            + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * t2
            + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * t3)
            * 0.5;
        c.clamp(Vec3::ZERO, Vec3::ONE)
    }
}

/// Surface colour (linear RGB).
#[derive(Clone, Debug)]
pub enum Colour {
    Solid(Vec3),
    /// Checkerboard over the surface (u, v): `n` squares per unit.
    Checker {
        a: Vec3,
        b: Vec3,
        n: f32,
    },
    /// Flame-like turbulence (Ebert et al. pp. 279–280, thesis 3.1.1): the spline is
    /// indexed by v (base → tip) displaced by turbulence of the hit point; each object
    /// (hair) samples the noise at its own offset, so every cone has its own texture.
    Flame {
        spline: ColourSpline,
        noise: Box<LatticeNoise>,
        frequency: f32,
        strength: f32,
    },
    /// Solid turbulence indexing a colour spline: spline(2·turb(frequency·p)).
    Turbulence {
        spline: ColourSpline,
        noise: Box<LatticeNoise>,
        frequency: f32,
    },
    /// A smooth analytic texture over (u, v), for tests: 0.5 + 0.4·sin/cos patterns.
    Analytic,
    /// Per-object colour ramps over v (see [`bake_strands`]).
    Baked(std::sync::Arc<Vec<[Vec3; RAMP]>>),
}

/// Entries of a baked ramp along a strand (v from 0 to 1).
pub const RAMP: usize = 32;

#[inline]
fn ramp<T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>>(
    r: &[T; RAMP],
    v: f32,
) -> T {
    let x = v.clamp(0.0, 1.0) * (RAMP - 1) as f32;
    let i = (x as usize).min(RAMP - 2);
    let f = x - i as f32;
    r[i] * (1.0 - f) + r[i + 1] * f
}

/// Opacity of a surface.
#[derive(Clone, Debug)]
pub enum Opacity {
    Constant(f32),
    /// Procedural hair opacity: `base` at the root fading to `tip` at v = 1 as v^power,
    /// modulated by turbulence (the cones are "subject to a similar, procedural opacity
    /// function" as their colour, 3.1.1).
    Hair {
        base: f32,
        tip: f32,
        power: f32,
        noise: Box<LatticeNoise>,
        strength: f32,
    },
    /// Per-object opacity ramps over v (see [`bake_strands`]).
    Baked(std::sync::Arc<Vec<[f32; RAMP]>>),
}

/// Bakes a material's procedural colour and opacity along strands into per-object ramps:
/// `axes[k]` = (base, top) of object k's axis, sampled at RAMP points of v. Strands are
/// thin beside the noise's feature size (a hair's radius is ~1/10 of a lattice cell), so
/// the texture across a strand is constant to within a few percent and the ramp equals the
/// 3D procedural texture along the strand — at a fraction of the cost (one table look-up
/// per hit instead of four octaves of 64-tap noise).
pub fn bake_strands(m: &Material, axes: &[(Vec3, Vec3)]) -> Material {
    let mut colours = Vec::with_capacity(axes.len());
    let mut alphas = Vec::with_capacity(axes.len());
    for (k, &(a, b)) in axes.iter().enumerate() {
        let mut c = [Vec3::ZERO; RAMP];
        let mut o = [0.0; RAMP];
        for i in 0..RAMP {
            let v = i as f32 / (RAMP - 1) as f32;
            let p = a + (b - a) * v;
            c[i] = m.colour_at(p, Vec2::new(0.0, v), k as u32);
            o[i] = m.opacity_at(p, Vec2::new(0.0, v), k as u32);
        }
        colours.push(c);
        alphas.push(o);
    }
    Material {
        shader: m.shader,
        colour: Colour::Baked(std::sync::Arc::new(colours)),
        opacity: Opacity::Baked(std::sync::Arc::new(alphas)),
        specular: m.specular,
    }
}

/// A material: shader, colour and opacity.
#[derive(Clone, Debug)]
pub struct Material {
    pub shader: Shader,
    pub colour: Colour,
    pub opacity: Opacity,
    pub specular: Vec3,
}

impl Material {
    pub fn plastic(colour: Vec3) -> Self {
        Material {
            shader: Shader::Plastic {
                ka: 0.2,
                kd: 0.8,
                ks: 0.3,
                roughness: 0.1,
            },
            colour: Colour::Solid(colour),
            opacity: Opacity::Constant(1.0),
            specular: Vec3::ONE,
        }
    }
    /// Plastic without highlights.
    pub fn matte(colour: Vec3) -> Self {
        Material {
            shader: Shader::Plastic {
                ka: 0.5,
                kd: 0.8,
                ks: 0.0,
                roughness: 0.3,
            },
            colour: Colour::Solid(colour),
            opacity: Opacity::Constant(1.0),
            specular: Vec3::ONE,
        }
    }
    pub fn constant(colour: Colour) -> Self {
        Material {
            shader: Shader::Constant,
            colour,
            opacity: Opacity::Constant(1.0),
            specular: Vec3::ONE,
        }
    }

    /// Whether the colour or opacity reads the first surface coordinate (u, around a
    /// cone); the others read only v and the point.
    pub fn reads_u(&self) -> bool {
        matches!(self.colour, Colour::Checker { .. } | Colour::Analytic)
    }

    /// Colour at a hit; `object` offsets per-object procedural textures.
    pub fn colour_at(&self, p: Vec3, uv: Vec2, object: u32) -> Vec3 {
        match &self.colour {
            Colour::Solid(c) => *c,
            Colour::Checker { a, b, n } => {
                if ((uv.x * n).floor() as i64 + (uv.y * n).floor() as i64).rem_euclid(2) == 0 {
                    *a
                } else {
                    *b
                }
            }
            Colour::Flame {
                spline,
                noise,
                frequency,
                strength,
            } => {
                let off = object_offset(object);
                let turb = noise.turbulence(p * *frequency + off, 4);
                spline.at(uv.y + strength * (turb - 0.15))
            }
            Colour::Turbulence {
                spline,
                noise,
                frequency,
            } => spline.at(2.0 * noise.turbulence(p * *frequency + object_offset(object), 4)),
            Colour::Analytic => analytic_texture(uv),
            Colour::Baked(r) => r.get(object as usize).map_or(Vec3::ONE, |r| ramp(r, uv.y)),
        }
    }

    /// Opacity at a hit.
    pub fn opacity_at(&self, p: Vec3, uv: Vec2, object: u32) -> f32 {
        match &self.opacity {
            Opacity::Constant(a) => *a,
            Opacity::Hair {
                base,
                tip,
                power,
                noise,
                strength,
            } => {
                let along = base + (tip - base) * uv.y.clamp(0.0, 1.0).powf(*power);
                let n = noise.noise(p * 40.0 + object_offset(object) + Vec3::splat(3.7));
                (along * (1.0 + strength * n)).clamp(0.0, 1.0)
            }
            Opacity::Baked(r) => r.get(object as usize).map_or(1.0, |r| ramp(r, uv.y)),
        }
    }
}

/// A far-apart noise offset per object (hair), from its index.
fn object_offset(object: u32) -> Vec3 {
    let h = crate::rng::splitmix64(object as u64);
    Vec3::new(
        (h & 0xFFFF) as f32,
        ((h >> 16) & 0xFFFF) as f32,
        ((h >> 32) & 0xFFFF) as f32,
    ) * (1.0 / 256.0)
}

/// The smooth test texture of [`Colour::Analytic`] (linear RGB).
pub fn analytic_texture(uv: Vec2) -> Vec3 {
    let tau = std::f32::consts::TAU;
    Vec3::new(
        0.5 + 0.4 * (tau * 2.0 * uv.x).sin() * (tau * 1.5 * uv.y).cos(),
        0.5 + 0.4 * (tau * (uv.x + uv.y)).cos(),
        0.3 + 0.2 * uv.y,
    )
}

/// The local frame of a shading point (unit vectors): the shading normal facing the
/// viewer, the hair tangent (along dP/dv) and the direction towards the viewer.
#[derive(Clone, Copy, Debug)]
pub struct ShadingFrame {
    pub n: Vec3,
    pub tangent: Vec3,
    pub v: Vec3,
}

/// Light arriving at a shading point: its unit direction `dir`, its intensity after
/// shadowing, and the half vector between `dir` and the viewer, (dir + v) / |dir + v|
/// — constant along a ray for a distant light, so a caller can compute it once per ray
/// ([`Lit::new`] is the one way it is computed).
#[derive(Clone, Copy, Debug)]
pub struct Lit {
    pub dir: Vec3,
    pub intensity: Vec3,
    pub half: Vec3,
}

impl Lit {
    /// Light from `dir` (unit) of `intensity`, seen from `v` (unit, towards the viewer).
    #[inline]
    pub fn new(dir: Vec3, intensity: Vec3, v: Vec3) -> Lit {
        Lit {
            dir,
            intensity,
            half: (dir + v).normalize_or_zero(),
        }
    }
}

/// Reflected light of `shader` at a point: `n` the shading normal facing the viewer, `t`
/// the hair tangent, `v` towards the viewer, `lights` (direction, arriving intensity
/// after shadowing) — all unit vectors.
pub fn reflect(
    shader: &Shader,
    cs: Vec3,
    specular: Vec3,
    ambient: Vec3,
    f: &ShadingFrame,
    lights: &[(Vec3, Vec3)],
) -> Vec3 {
    let lit = lights.iter().map(|&(l, c)| Lit::new(l, c, f.v));
    reflect_lit(shader, cs, specular, ambient, f, lit)
}

/// [`reflect`] with each light's half vector given ([`Lit`]): the same arithmetic.
#[inline]
pub fn reflect_lit(
    shader: &Shader,
    cs: Vec3,
    specular: Vec3,
    ambient: Vec3,
    f: &ShadingFrame,
    lights: impl IntoIterator<Item = Lit>,
) -> Vec3 {
    let (n, tangent) = (f.n, f.tangent);
    match *shader {
        Shader::Constant => cs,
        Shader::Plastic {
            ka,
            kd,
            ks,
            roughness,
        } => {
            let mut diffuse = Vec3::ZERO;
            let mut spec = Vec3::ZERO;
            for Lit {
                dir: l,
                intensity: c,
                half: h,
            } in lights
            {
                let nl = n.dot(l);
                if nl > 0.0 {
                    diffuse += c * nl;
                    spec += c * n.dot(h).max(0.0).powf(1.0 / roughness.max(1e-3));
                }
            }
            cs * (ambient * ka + diffuse * kd) + specular * spec * ks
        }
        Shader::Hair {
            ka,
            kd,
            ks,
            exponent,
        } => {
            let mut diffuse = Vec3::ZERO;
            let mut spec = Vec3::ZERO;
            for Lit {
                dir: l,
                intensity: c,
                half: h,
            } in lights
            {
                let tl = tangent.dot(l);
                diffuse += c * (1.0 - tl * tl).max(0.0).sqrt();
                let th = tangent.dot(h);
                spec += c * power((1.0 - th * th).max(0.0).sqrt(), exponent);
            }
            cs * (ambient * ka + diffuse * kd) + specular * spec * ks
        }
    }
}

/// x^e; by squaring for a whole exponent up to 64 (Kajiya-Kay's 40: 7 multiplications
/// instead of a `powf`).
#[inline]
fn power(x: f32, e: f32) -> f32 {
    if e.fract() == 0.0 && (0.0..=64.0).contains(&e) {
        let (mut n, mut base, mut acc) = (e as u32, x, 1.0f32);
        while n > 0 {
            if n & 1 == 1 {
                acc *= base;
            }
            base *= base;
            n >>= 1;
        }
        acc
    } else {
        x.powf(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_powers_by_multiplication_agree_with_powf() {
        for x in [0.0f32, 0.3, 0.77, 0.999, 1.0] {
            for e in [1.0f32, 2.0, 40.0, 64.0, 2.5] {
                let (a, b) = (power(x, e), x.powf(e));
                assert!((a - b).abs() <= 1e-5 * b.max(1e-30), "{x}^{e}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn colour_spline_passes_through_its_colours() {
        let s = ColourSpline(vec![
            Vec3::new(0.1, 0.05, 0.0),
            Vec3::new(0.5, 0.3, 0.1),
            Vec3::new(0.9, 0.7, 0.4),
        ]);
        assert!((s.at(0.0) - s.0[0]).length() < 1e-6);
        assert!((s.at(0.5) - s.0[1]).length() < 1e-6);
        assert!((s.at(1.0) - s.0[2]).length() < 1e-6);
        assert!(s.at(0.25).x > s.at(0.1).x);
    }

    #[test]
    fn kajiya_kay_diffuse_is_sine_of_tangent_and_light() {
        let sh = Shader::Hair {
            ka: 0.0,
            kd: 1.0,
            ks: 0.0,
            exponent: 10.0,
        };
        let c = |l: Vec3| {
            reflect(
                &sh,
                Vec3::ONE,
                Vec3::ONE,
                Vec3::ZERO,
                &ShadingFrame {
                    n: Vec3::X,
                    tangent: Vec3::Z,
                    v: Vec3::X,
                },
                &[(l, Vec3::ONE)],
            )
            .x
        };
        assert!((c(Vec3::X) - 1.0).abs() < 1e-6);
        assert!(c(Vec3::Z).abs() < 1e-6);
        let d = Vec3::new(1.0, 0.0, 1.0).normalize();
        assert!((c(d) - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5);
    }

    #[test]
    fn plastic_diffuse_follows_cosine() {
        let sh = Shader::Plastic {
            ka: 0.0,
            kd: 1.0,
            ks: 0.0,
            roughness: 0.1,
        };
        let l = Vec3::new(0.0, 0.6, 0.8);
        let c = reflect(
            &sh,
            Vec3::ONE,
            Vec3::ONE,
            Vec3::ZERO,
            &ShadingFrame {
                n: Vec3::Z,
                tangent: Vec3::X,
                v: Vec3::Z,
            },
            &[(l, Vec3::ONE)],
        );
        assert!((c.x - 0.8).abs() < 1e-6);
    }
}
