//! Relighting (thesis ch. 6, the method's open problem: "capture the light texture under a
//! number of light directions and interpolate"). A relightable light field holds one slab
//! captured under ambient light only and K slabs captured under ambient plus one key light
//! from each direction of a [`LightSet`] in the patch's tangent frame. A world light is
//! turned into the surface's tangent frame (the tiling frame of 4.1) and the field is
//! read as the piecewise-linear blend of the captures around it ([`LightSet::weights`]);
//! several lights add their direct parts over one ambient part ([`Mix`]).
//!
//! ```
//! use lumitex::relight::LightSet;
//! use lumitex::glam::Vec3;
//! let set = LightSet::octahedral(2);
//! assert_eq!(set.len(), 18);
//! // At a captured direction the blend is that capture alone.
//! let w = set.weights(set.direction(5));
//! assert_eq!(w.len(), 1);
//! assert_eq!((w[0].0, w[0].1), (5, 1.0));
//! ```

use std::collections::HashMap;

use glam::{IVec3, Vec3, Vec4};

use crate::error::{Error, Result};
use crate::lightfield::LightField;

/// Light directions at the vertices of an octahedron whose faces are split into m² triangles
/// (the "octahedral set"): K = 4m² + 2 directions over the whole sphere, the horizon
/// (z = 0) among them, and a triangulation for interpolation that needs no search — a
/// direction's triangle follows from its octant and its position on the flattened face.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSet {
    m: u32,
    dirs: Vec<Vec3>,
    /// Integer octahedron points (|x| + |y| + |z| = m) → direction index.
    index: HashMap<IVec3, u32>,
}

impl LightSet {
    /// The set for subdivision `m` (1..=16): 6, 18, 38, 66, 102, … directions.
    pub fn octahedral(m: u32) -> LightSet {
        let m = m.clamp(1, 16);
        let mi = m as i32;
        let mut dirs = Vec::new();
        let mut index = HashMap::new();
        // Upper hemisphere first (z from m down), so the set reads top to bottom.
        for z in (-mi..=mi).rev() {
            let r = mi - z.abs();
            // The ring |x| + |y| = r, counter-clockwise from +x.
            let ring: Vec<IVec3> = if r == 0 {
                vec![IVec3::new(0, 0, z)]
            } else {
                (0..4 * r)
                    .map(|k| {
                        let (q, o) = (k / r, k % r);
                        let (x, y) = match q {
                            0 => (r - o, o),
                            1 => (-o, r - o),
                            2 => (-(r - o), -o),
                            _ => (o, -(r - o)),
                        };
                        IVec3::new(x, y, z)
                    })
                    .collect()
            };
            for p in ring {
                index.insert(p, dirs.len() as u32);
                dirs.push(p.as_vec3().normalize());
            }
        }
        LightSet { m, dirs, index }
    }

    /// The set with `k` directions, if `k` = 4m² + 2 for some m in 1..=16.
    pub fn with_count(k: u32) -> Result<LightSet> {
        (1..=16u32)
            .find(|m| 4 * m * m + 2 == k)
            .map(LightSet::octahedral)
            .ok_or_else(|| {
                Error::param(
                    "lights",
                    format!(
                        "{k} is not a light set size: the octahedral sets have 4m² + 2 directions ({})",
                        (1..=6u32).map(|m| (4 * m * m + 2).to_string()).collect::<Vec<_>>().join(", ")
                            + ", …"
                    ),
                )
            })
    }

    /// Subdivision m.
    pub fn subdivision(&self) -> u32 {
        self.m
    }
    /// Number of directions K.
    pub fn len(&self) -> usize {
        self.dirs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.dirs.is_empty()
    }
    /// Direction `i` (unit, tangent frame: z the surface normal).
    pub fn direction(&self, i: usize) -> Vec3 {
        self.dirs[i]
    }
    pub fn directions(&self) -> &[Vec3] {
        &self.dirs
    }

    /// Interpolation weights of the captures for light direction `d` (any length): linear
    /// on the flattened octahedron's triangles, so continuous as `d` moves, non-negative and
    /// summing to 1; one entry of weight exactly 1 within 1e-5 of a captured direction (so a
    /// light there reproduces that capture bit for bit). Zero weights are left out.
    pub fn weights(&self, d: Vec3) -> Weights {
        let l1 = d.x.abs() + d.y.abs() + d.z.abs();
        if !(l1.is_finite() && l1 > 0.0) {
            return Weights::one(0);
        }
        let m = self.m as f32;
        let p = d * (m / l1);
        let sign = |x: f32| if x < 0.0 { -1 } else { 1 };
        let sg = IVec3::new(sign(p.x), sign(p.y), sign(p.z));
        let (a, b) = (p.x.abs(), p.y.abs());
        let mi = self.m as i32;
        let i = (a.floor() as i32).clamp(0, mi - 1);
        let j = (b.floor() as i32).clamp(0, mi - 1 - i);
        let (fa, fb) = ((a - i as f32).max(0.0), (b - j as f32).max(0.0));
        let vertex = |i: i32, j: i32| {
            let k = (mi - i - j).max(0);
            self.index[&(IVec3::new(i, j, k) * sg)]
        };
        let tri = if fa + fb <= 1.0 || i + j + 2 > mi {
            [
                (vertex(i, j), 1.0 - fa - fb),
                (vertex(i + 1, j), fa),
                (vertex(i, j + 1), fb),
            ]
        } else {
            [
                (vertex(i + 1, j), 1.0 - fb),
                (vertex(i, j + 1), 1.0 - fa),
                (vertex(i + 1, j + 1), fa + fb - 1.0),
            ]
        };
        let mut w = Weights::default();
        let total: f32 = tri.iter().map(|t| t.1.max(0.0)).sum();
        for (k, x) in tri {
            let x = x.max(0.0) / total;
            if x >= 1.0 - 1e-5 {
                return Weights::one(k);
            }
            if x > 0.0 {
                w.push(k, x);
            }
        }
        w
    }
}

/// At most three (capture, weight) pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Weights {
    n: u8,
    entries: [(u32, f32); 3],
}

impl Weights {
    fn one(k: u32) -> Self {
        Weights {
            n: 1,
            entries: [(k, 1.0), (0, 0.0), (0, 0.0)],
        }
    }
    fn push(&mut self, k: u32, w: f32) {
        self.entries[self.n as usize] = (k, w);
        self.n += 1;
    }
    pub fn len(&self) -> usize {
        self.n as usize
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    pub fn iter(&self) -> impl Iterator<Item = (u32, f32)> + '_ {
        self.entries[..self.n as usize].iter().copied()
    }
}

impl std::ops::Index<usize> for Weights {
    type Output = (u32, f32);
    fn index(&self, i: usize) -> &(u32, f32) {
        &self.entries[..self.n as usize][i]
    }
}

/// Most lights that relight one light texture (more are an error where a scene names them).
pub const MAX_LIGHTS: usize = crate::trace::MAX_LIGHTS;

/// Most captures one pixel blends: three per light.
const MIX_ENTRIES: usize = 3 * MAX_LIGHTS;

/// How a pixel combines a relightable field's slabs: Σ coef_i ⊙ capture_i + ambient ⊙ A,
/// where each light j of relative colour k_j (1 = the capture's own key light) adds
/// k_j·w_ij to the captures around its direction and removes k_j from the ambient-only
/// capture A (each capture already holds the ambient once): one light of colour 1 reads
/// its captures alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mix {
    n: u8,
    idx: [u16; MIX_ENTRIES],
    coef: [Vec3; MIX_ENTRIES],
    /// Coefficient of the ambient-only slab.
    pub ambient: Vec3,
}

impl Default for Mix {
    fn default() -> Self {
        Mix {
            n: 0,
            idx: [0; MIX_ENTRIES],
            coef: [Vec3::ZERO; MIX_ENTRIES],
            ambient: Vec3::ONE,
        }
    }
}

impl Mix {
    /// Adds a light of relative colour `k` whose tangent-frame direction has weights `w`
    /// (at most [`MAX_LIGHTS`] lights; further ones are ignored).
    pub fn add(&mut self, w: &Weights, k: Vec3) {
        if self.n as usize + 3 > MIX_ENTRIES {
            return;
        }
        self.ambient -= k;
        for (i, x) in w.iter() {
            let c = k * x;
            match self.idx[..self.n as usize]
                .iter()
                .position(|&j| j as u32 == i)
            {
                Some(p) => self.coef[p] += c,
                None => {
                    self.idx[self.n as usize] = i as u16;
                    self.coef[self.n as usize] = c;
                    self.n += 1;
                }
            }
        }
    }
    /// The (capture index, coefficient) pairs.
    pub fn entries(&self) -> impl Iterator<Item = (usize, Vec3)> + '_ {
        (0..self.n as usize).map(|k| (self.idx[k] as usize, self.coef[k]))
    }

    /// Combines linear premultiplied samples: `sample(i)` of capture i, `ambient()` of the
    /// ambient-only slab (read only when its coefficient is not zero). Alpha is the
    /// captures' own (light does not change coverage): that of the first capture read.
    #[inline]
    pub fn combine(
        &self,
        mut sample: impl FnMut(usize) -> Vec4,
        ambient: impl FnOnce() -> Vec4,
    ) -> Vec4 {
        let mut rgb = Vec3::ZERO;
        let mut alpha = None;
        for (i, c) in self.entries() {
            let s = sample(i);
            rgb += s.truncate() * c;
            alpha.get_or_insert(s.w);
        }
        if self.ambient != Vec3::ZERO || alpha.is_none() {
            let a = ambient();
            rgb += a.truncate() * self.ambient;
            alpha.get_or_insert(a.w);
        }
        rgb.max(Vec3::ZERO).extend(alpha.unwrap_or(0.0))
    }
}

impl Mix {
    /// The captures of `rl` this mix reads, as one source for reconstruction (taps summed
    /// before filtering); the colour may need [`clamp`] after it (a negative ambient
    /// coefficient with several lights).
    pub fn slabs<'a>(&self, rl: &Relit<'a>) -> crate::lightfield::sample::MixedSlabs<'a> {
        self.slabs_of(rl.ambient, |i| &rl.lit[i])
    }

    /// [`Mix::slabs`] over any slabs standing for the captures: `ambient` and `lit(i)` for
    /// capture i (a mip level of each, say).
    pub fn slabs_of<'a>(
        &self,
        ambient: &'a crate::lightfield::Slab,
        lit: impl Fn(usize) -> &'a crate::lightfield::Slab,
    ) -> crate::lightfield::sample::MixedSlabs<'a> {
        let lit = self.entries().map(|(i, c)| (lit(i), c));
        let amb = (self.ambient != Vec3::ZERO || self.n == 0).then_some((ambient, self.ambient));
        crate::lightfield::sample::MixedSlabs::new(lit.chain(amb))
    }
}

/// A mix's result with negative colour (more ambient subtracted than a texel holds) cut
/// to zero.
#[inline]
pub fn clamp(c: Vec4) -> Vec4 {
    c.truncate().max(Vec3::ZERO).extend(c.w)
}

/// Metadata key naming a relightable field's light set.
pub const META_KEY: &str = "relight";

/// The slabs of a relightable light field: slab 0 is lit by ambient light only, slab 1 + i
/// by the ambient plus the key light from `set.direction(i)`; all share one geometry.
#[derive(Clone, Copy, Debug)]
pub struct Relit<'a> {
    pub set: &'a LightSet,
    pub ambient: &'a crate::lightfield::Slab,
    pub lit: &'a [crate::lightfield::Slab],
}

/// The metadata that marks a relightable field (`relight = "octahedral M"`), and per slab
/// `slab.N.light` (`ambient` or the direction x,y,z), which `lumitex info` lists.
pub fn metadata(set: &LightSet) -> Vec<(String, String)> {
    let mut m = vec![(
        META_KEY.to_string(),
        format!("octahedral {}", set.subdivision()),
    )];
    m.push(("slab.0.light".into(), "ambient".into()));
    for (i, d) in set.directions().iter().enumerate() {
        m.push((
            format!("slab.{}.light", i + 1),
            format!("{:.6},{:.6},{:.6}", d.x, d.y, d.z),
        ));
    }
    m
}

/// The light set of a relightable field, `None` for a field lit once; an error naming the
/// key when the metadata is not one lumitex wrote or the slabs do not match it.
pub fn light_set(lf: &LightField) -> Result<Option<LightSet>> {
    let Some(v) = lf.meta(META_KEY) else {
        return Ok(None);
    };
    let bad = |why: String| Error::param(META_KEY, why);
    let m: u32 = v
        .strip_prefix("octahedral ")
        .and_then(|m| m.trim().parse().ok())
        .filter(|m| (1..=16).contains(m))
        .ok_or_else(|| bad(format!("'{v}' is not 'octahedral M' (M in 1..=16)")))?;
    let set = LightSet::octahedral(m);
    if lf.slabs.len() != set.len() + 1 {
        return Err(bad(format!(
            "'{v}' needs {} slabs (ambient + {} directions), the field has {}",
            set.len() + 1,
            set.len(),
            lf.slabs.len()
        )));
    }
    let (g, c) = (lf.slabs[0].geometry, lf.slabs[0].counts());
    if let Some(k) = lf
        .slabs
        .iter()
        .position(|s| s.geometry != g || s.counts() != c)
    {
        return Err(bad(format!(
            "slab {k} differs from slab 0 in geometry or counts (a relightable field's slabs share both)"
        )));
    }
    Ok(Some(set))
}

/// How well a relightable field factorises across its light directions (thesis ch. 6's
/// memory question): the PSNR (8-bit sRGB values) of the best rank-r approximation of the
/// K lit captures — every texel's K values as a combination of r basis vectors over the
/// directions, shared by all texels (principal components of the texels × K matrix, no
/// centring) — for each r in `ranks`. A rank-r store needs r/K of the captures' memory
/// plus r·K weights. Rows are subsampled to at most ~2 M texel channels, evenly.
pub fn rank_psnr(rl: &Relit, ranks: &[usize]) -> Vec<(usize, f64)> {
    let k = rl.lit.len();
    let n = rl.ambient.samples().len();
    let stride = (n * 3 / 2_000_000).max(1);
    // Gram matrix G = Σ r rᵀ over rows r (one texel channel's K values).
    let mut g = vec![0.0f64; k * k];
    let mut rows = 0u64;
    let mut row = vec![0.0f64; k];
    for idx in (0..n).step_by(stride) {
        for ch in 0..3 {
            for (j, slab) in rl.lit.iter().enumerate() {
                row[j] = slab.samples()[idx][ch] as f64;
            }
            for a in 0..k {
                for b in a..k {
                    g[a * k + b] += row[a] * row[b];
                }
            }
            rows += 1;
        }
    }
    for a in 0..k {
        for b in 0..a {
            g[a * k + b] = g[b * k + a];
        }
    }
    let total: f64 = (0..k).map(|i| g[i * k + i]).sum();
    let mut eig = symmetric_eigenvalues(g, k);
    eig.sort_by(|a, b| b.total_cmp(a));
    ranks
        .iter()
        .map(|&r| {
            let kept: f64 = eig.iter().take(r).sum();
            let mse = ((total - kept).max(0.0)) / (rows as f64 * k as f64);
            let psnr = if mse <= 1e-12 {
                f64::INFINITY
            } else {
                10.0 * (255.0f64 * 255.0 / mse).log10()
            };
            (r, psnr)
        })
        .collect()
}

/// Eigenvalues of a symmetric k×k matrix (row-major) by cyclic Jacobi rotations.
fn symmetric_eigenvalues(mut a: Vec<f64>, k: usize) -> Vec<f64> {
    for _sweep in 0..64 {
        let off: f64 = (0..k)
            .flat_map(|i| (0..k).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * k + j] * a[i * k + j])
            .sum();
        let diag: f64 = (0..k).map(|i| a[i * k + i] * a[i * k + i]).sum();
        if off <= 1e-22 * diag.max(1e-300) {
            break;
        }
        for p in 0..k {
            for q in p + 1..k {
                let apq = a[p * k + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * k + q] - a[p * k + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..k {
                    let (arp, arq) = (a[r * k + p], a[r * k + q]);
                    a[r * k + p] = c * arp - s * arq;
                    a[r * k + q] = s * arp + c * arq;
                }
                for r in 0..k {
                    let (apr, aqr) = (a[p * k + r], a[q * k + r]);
                    a[p * k + r] = c * apr - s * aqr;
                    a[q * k + r] = s * apr + c * aqr;
                }
            }
        }
    }
    (0..k).map(|i| a[i * k + i]).collect()
}

/// Readies a light field's slabs for rendering: a field lit once gets the 16-bit linear
/// copy of its slab 0 ([`crate::lightfield::Slab::prepare`]); a relightable one is read
/// from its 8-bit samples, with no copies — a relit look-up reads three or more captures,
/// so it is bound by memory traffic, and the copies (twice the bytes of every slab) made
/// the furry teapot's relit look-up pass slower (44.5 against 27.5 ms at 500²,
/// `lumitex bench --relight`) as well as the field three times as large.
pub fn prepare(lf: &LightField, relightable: bool) {
    if !relightable {
        if let Some(s) = lf.slabs.first() {
            s.prepare();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_finds_known_eigenvalues_and_rank_one_fields_need_rank_one() {
        // [[2, 1], [1, 2]]: 3 and 1; diag(5, 0, 1) stays.
        let mut e = symmetric_eigenvalues(vec![2.0, 1.0, 1.0, 2.0], 2);
        e.sort_by(f64::total_cmp);
        assert!(
            (e[0] - 1.0).abs() < 1e-9 && (e[1] - 3.0).abs() < 1e-9,
            "{e:?}"
        );
        let mut e = symmetric_eigenvalues(vec![5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 3);
        e.sort_by(f64::total_cmp);
        assert_eq!(e, vec![0.0, 1.0, 5.0]);
        // Captures that are one image at several brightnesses are rank 1 exactly; two
        // unrelated images need rank 2.
        use crate::lightfield::{Counts, Slab};
        let g = crate::author::capture::texture_geometry(0.4, 0.5);
        let c = Counts::new(4, 4, 2, 2);
        let img = |f: &dyn Fn(usize) -> u8| {
            let mut s = Slab::new(g, c).unwrap();
            for (i, p) in s.samples_mut().iter_mut().enumerate() {
                *p = [f(i), f(i + 1), f(i + 2), 255];
            }
            s
        };
        let base = |i: usize| ((i * 37) % 100) as u8;
        let lit = vec![img(&base), img(&|i| base(i) * 2)];
        let set = LightSet::octahedral(1);
        let amb = img(&|_| 0);
        let r = rank_psnr(
            &Relit {
                set: &set,
                ambient: &amb,
                lit: &lit,
            },
            &[1, 2],
        );
        assert!(r[0].1.is_infinite() && r[1].1.is_infinite(), "{r:?}");
        let other = vec![img(&base), img(&|i| ((i * 91) % 200) as u8)];
        let r = rank_psnr(
            &Relit {
                set: &set,
                ambient: &amb,
                lit: &other,
            },
            &[1, 2],
        );
        assert!(
            r[0].1.is_finite() && r[0].1 < 40.0 && r[1].1.is_infinite(),
            "{r:?}"
        );
    }

    #[test]
    fn sets_have_4m2_plus_2_unit_directions_with_the_horizon() {
        for m in 1..=5 {
            let s = LightSet::octahedral(m);
            assert_eq!(s.len() as u32, 4 * m * m + 2);
            assert!(s
                .directions()
                .iter()
                .all(|d| (d.length() - 1.0).abs() < 1e-6));
            let horizon = s.directions().iter().filter(|d| d.z == 0.0).count();
            assert_eq!(horizon as u32, 4 * m, "m = {m}");
            assert_eq!(s.direction(0), Vec3::Z);
        }
        assert!(LightSet::with_count(18).is_ok());
        let e = LightSet::with_count(17).unwrap_err().to_string();
        assert!(e.contains("lights") && e.contains("6, 18, 38"), "{e}");
    }

    #[test]
    fn weights_are_exact_at_captures_and_reproduce_directions_between() {
        let s = LightSet::octahedral(3);
        for i in 0..s.len() {
            let w = s.weights(s.direction(i) * 2.5);
            assert_eq!((w.len(), w[0].0 as usize, w[0].1), (1, i, 1.0));
        }
        let mut rng = crate::rng::Rng::keyed(7, 0, 0);
        for _ in 0..2000 {
            let d = Vec3::new(
                rng.next_f32() * 2.0 - 1.0,
                rng.next_f32() * 2.0 - 1.0,
                rng.next_f32() * 2.0 - 1.0,
            );
            let w = s.weights(d);
            let sum: f32 = w.iter().map(|x| x.1).sum();
            assert!((sum - 1.0).abs() < 1e-5 && w.iter().all(|x| x.1 > 0.0));
            // The blend of the vertices (on the flattened octahedron) points along d.
            let flat = |v: Vec3| v / (v.x.abs() + v.y.abs() + v.z.abs());
            let p: Vec3 = w
                .iter()
                .map(|(k, x)| flat(s.direction(k as usize)) * x)
                .sum();
            assert!(p.normalize().dot(d.normalize()) > 1.0 - 1e-5, "{d} → {p}");
        }
    }

    #[test]
    fn weights_change_continuously_along_a_light_orbit() {
        let s = LightSet::octahedral(2);
        let dense = |w: &Weights| {
            let mut v = vec![0.0f32; s.len()];
            for (k, x) in w.iter() {
                v[k as usize] = x;
            }
            v
        };
        let n = 20000;
        let mut prev = dense(&s.weights(Vec3::new(1.0, 0.0, 0.3)));
        for i in 1..=n {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            // A tilted orbit crossing every octant and the horizon.
            let d = Vec3::new(a.cos(), a.sin() * 0.8, 0.3 + a.sin() * 0.9);
            let cur = dense(&s.weights(d));
            let jump: f32 = cur.iter().zip(&prev).map(|(a, b)| (a - b).abs()).sum();
            assert!(jump < 0.01, "step {i}: weights jump by {jump}");
            prev = cur;
        }
    }

    #[test]
    fn one_light_of_colour_one_reads_its_captures_alone() {
        let s = LightSet::octahedral(2);
        let mut mix = Mix::default();
        mix.add(&s.weights(Vec3::new(0.2, 0.3, 0.9)), Vec3::ONE);
        assert_eq!(mix.ambient, Vec3::ZERO);
        let caps = |i: usize| Vec4::new(0.1 * i as f32, 0.2, 0.3, 0.5);
        let c = mix.combine(caps, || panic!("the ambient capture is not needed"));
        let w = s.weights(Vec3::new(0.2, 0.3, 0.9));
        let want: Vec3 = w.iter().map(|(k, x)| caps(k as usize).truncate() * x).sum();
        assert!((c.truncate() - want).length() < 1e-6 && c.w == 0.5);
        // Two lights: ambient counted once (−1 on the ambient-only capture).
        let mut two = mix;
        two.add(
            &s.weights(Vec3::new(-0.5, 0.1, 0.4)),
            Vec3::new(1.0, 0.5, 0.0),
        );
        assert_eq!(two.ambient, Vec3::new(-1.0, -0.5, 0.0));
        // No light at all: the ambient-only capture.
        let none = Mix::default().combine(|_| unreachable!(), || Vec4::new(0.2, 0.2, 0.2, 0.7));
        assert_eq!(none, Vec4::new(0.2, 0.2, 0.2, 0.7));
    }
}
