//! Procedural noise (thesis 3.1.1, Fig 3.1–3.2): a 3D lattice of seeded random values,
//! interpolated with Catmull-Rom splines, and turbulence built from it.

use glam::Vec3;

use crate::rng::Rng;

/// Lattice value noise: "fixed grids of random numbers of N dimensions, interpolated …
/// with Catmull-Rom splines" (3.1.1). Lattice values are uniform in [−0.5, 0.5], indexed
/// through a seeded permutation of 256 entries (so the noise repeats every 256 lattice
/// units on each axis). The Catmull-Rom reconstruction is the low-pass filter: its
/// spectrum is concentrated below half a cycle per lattice unit, so noise sampled at
/// ≥ 2 samples per unit does not alias. Values are clamped to [−0.5, 0.5] (the spline
/// overshoots the lattice range slightly near extreme lattice values).
#[derive(Clone, Debug)]
pub struct LatticeNoise {
    perm: [u8; 256],
    values: [f32; 256],
}

/// Catmull-Rom weights of the four lattice values around fraction `t` ∈ [0, 1).
#[inline]
fn catmull_rom(t: f32) -> [f32; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

impl LatticeNoise {
    pub fn new(seed: u64) -> Self {
        let mut rng = Rng::keyed(seed, 0x4C41_5454, 0);
        let mut perm = [0u8; 256];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i as u8;
        }
        for i in (1..256).rev() {
            let j = rng.below(i as u64 + 1) as usize;
            perm.swap(i, j);
        }
        let mut values = [0f32; 256];
        for v in values.iter_mut() {
            *v = rng.next_f32() - 0.5;
        }
        LatticeNoise { perm, values }
    }

    /// The random value at integer lattice point (x, y, z).
    #[inline]
    pub fn lattice(&self, x: i32, y: i32, z: i32) -> f32 {
        let p = |i: i32| self.perm[(i & 255) as usize] as i32;
        self.values[p(x + p(y + p(z))) as usize]
    }

    /// Catmull-Rom interpolated noise at `p`, in [−0.5, 0.5]; equals the lattice value at
    /// integer points.
    pub fn noise(&self, p: Vec3) -> f32 {
        let f = p.floor();
        let (ix, iy, iz) = (f.x as i32, f.y as i32, f.z as i32);
        let (wx, wy, wz) = (
            catmull_rom(p.x - f.x),
            catmull_rom(p.y - f.y),
            catmull_rom(p.z - f.z),
        );
        let mut sum = 0.0;
        for (k, wzk) in wz.iter().enumerate() {
            let mut plane = 0.0;
            for (j, wyj) in wy.iter().enumerate() {
                let mut row = 0.0;
                for (i, wxi) in wx.iter().enumerate() {
                    row +=
                        wxi * self.lattice(ix + i as i32 - 1, iy + j as i32 - 1, iz + k as i32 - 1);
                }
                plane += wyj * row;
            }
            sum += wzk * plane;
        }
        sum.clamp(-0.5, 0.5)
    }

    /// Turbulence (3.1.1): turb(x) = Σ_{f=1..k} |noise(2^f x)| / 2^f, in [0, 0.5).
    pub fn turbulence(&self, p: Vec3, octaves: u32) -> f32 {
        let mut sum = 0.0;
        let mut scale = 2.0;
        for _ in 0..octaves.clamp(1, 16) {
            sum += self.noise(p * scale).abs() / scale;
            scale *= 2.0;
        }
        sum
    }
}

/// Octaves of [`LatticeNoise::turbulence`] for a sample footprint of `width` (in noise
/// units): the largest k with 1/2^(k+1) > width, so no octave is finer than a sample
/// (thesis 3.1.1), at least 1 and at most 16.
pub fn octaves_for_width(width: f32) -> u32 {
    let mut k = 1;
    while k < 16 && 1.0 / (1u64 << (k + 2)) as f32 > width {
        k += 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_through_lattice_values() {
        let n = LatticeNoise::new(7);
        for (x, y, z) in [(0, 0, 0), (3, -2, 5), (100, 7, -40)] {
            let want = n.lattice(x, y, z);
            assert_eq!(n.noise(Vec3::new(x as f32, y as f32, z as f32)), want);
        }
    }

    #[test]
    fn stays_in_range_continuous_and_deterministic() {
        let a = LatticeNoise::new(1);
        let b = LatticeNoise::new(1);
        let c = LatticeNoise::new(2);
        let mut differs = false;
        let mut max: f32 = 0.0;
        for i in 0..5000 {
            let p = Vec3::new(
                i as f32 * 0.137,
                (i % 97) as f32 * 0.31,
                (i % 13) as f32 * 0.7,
            );
            let v = a.noise(p);
            assert!((-0.5..=0.5).contains(&v));
            assert_eq!(v, b.noise(p));
            differs |= v != c.noise(p);
            // Lipschitz: the Catmull-Rom spline of values in [-0.5, 0.5] has slope < 3 per unit.
            let d = (a.noise(p + Vec3::splat(1e-3)) - v).abs();
            assert!(d < 3.0 * 1.8e-3, "jump {d} at {p}");
            max = max.max(v.abs());
        }
        assert!(differs, "seed does not change the noise");
        assert!(max > 0.3, "noise too flat: {max}");
    }

    #[test]
    fn turbulence_is_non_negative_and_octaves_follow_footprint() {
        let n = LatticeNoise::new(3);
        for i in 0..500 {
            let t = n.turbulence(Vec3::new(i as f32 * 0.05, 0.3, 0.9), 5);
            assert!((0.0..0.5).contains(&t));
        }
        assert_eq!(octaves_for_width(1.0), 1);
        assert_eq!(octaves_for_width(0.01), 5); // 1/2^6 = 0.0156 > 0.01 ≥ 1/2^7
        assert!(octaves_for_width(0.0) == 16);
    }
}
