//! Keyframes: a value given at times, interpolated linearly or smoothly (a cubic Bezier
//! between neighbouring keys whose handles follow Catmull-Rom tangents, so the curve
//! passes through every key with a continuous slope). Before the first key and after the
//! last the value holds.

use glam::Vec2;

/// How keyframes are interpolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Interp {
    #[default]
    Linear,
    /// Cubic Bezier segments through the keys (Catmull-Rom tangents).
    Smooth,
}

/// Values that keyframes can carry.
pub trait Animatable:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<f32, Output = Self>
{
}
impl Animatable for f32 {}
impl Animatable for Vec2 {}
impl Animatable for glam::Vec3 {}

/// A value over time: constant, or keys (time, value) sorted by time.
#[derive(Clone, Debug, PartialEq)]
pub struct Keyed<T> {
    keys: Vec<(f32, T)>,
    interp: Interp,
}

impl<T: Animatable> Keyed<T> {
    /// A value that does not change.
    pub fn constant(v: T) -> Self {
        Keyed {
            keys: vec![(0.0, v)],
            interp: Interp::Linear,
        }
    }

    /// Keys (any order; sorted here). Errors on no keys, non-finite or repeated times.
    pub fn new(mut keys: Vec<(f32, T)>, interp: Interp) -> crate::Result<Self> {
        if keys.is_empty() {
            return Err(crate::Error::param(
                "keys",
                "at least one keyframe is needed",
            ));
        }
        if keys.iter().any(|k| !k.0.is_finite()) {
            return Err(crate::Error::param(
                "keys.time",
                "keyframe times must be finite",
            ));
        }
        keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        if keys.windows(2).any(|w| w[0].0 == w[1].0) {
            return Err(crate::Error::param(
                "keys.time",
                "two keyframes share one time",
            ));
        }
        Ok(Keyed { keys, interp })
    }

    pub fn keys(&self) -> &[(f32, T)] {
        &self.keys
    }

    /// The value at `time`.
    pub fn at(&self, time: f32) -> T {
        let k = &self.keys;
        let n = k.len();
        if n == 1 || time <= k[0].0 {
            return k[0].1;
        }
        if time >= k[n - 1].0 {
            return k[n - 1].1;
        }
        let i = k.partition_point(|key| key.0 <= time) - 1;
        let (t0, p0) = k[i];
        let (t1, p1) = k[i + 1];
        let h = t1 - t0;
        let x = (time - t0) / h;
        match self.interp {
            Interp::Linear => p0 + (p1 - p0) * x,
            Interp::Smooth => {
                // Catmull-Rom tangents (per unit time), one-sided at the ends.
                let slope = |j: usize| -> T {
                    let (a, b) = (j.saturating_sub(1), (j + 1).min(n - 1));
                    (k[b].1 - k[a].1) * (1.0 / (k[b].0 - k[a].0))
                };
                let c1 = p0 + slope(i) * (h / 3.0);
                let c2 = p1 - slope(i + 1) * (h / 3.0);
                let u = 1.0 - x;
                p0 * (u * u * u)
                    + c1 * (3.0 * u * u * x)
                    + c2 * (3.0 * u * x * x)
                    + p1 * (x * x * x)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_interpolations_pass_through_keys_and_hold_outside() {
        for interp in [Interp::Linear, Interp::Smooth] {
            let k = Keyed::new(vec![(2.0, 5.0f32), (0.0, 1.0), (3.0, -1.0)], interp).unwrap();
            for (t, v) in [
                (0.0, 1.0),
                (2.0, 5.0),
                (3.0, -1.0),
                (-4.0, 1.0),
                (9.0, -1.0),
            ] {
                assert!((k.at(t) - v).abs() < 1e-6, "{interp:?} at {t}: {}", k.at(t));
            }
        }
        let lin = Keyed::new(vec![(0.0, 0.0f32), (2.0, 4.0)], Interp::Linear).unwrap();
        assert_eq!(lin.at(0.5), 1.0);
    }

    #[test]
    fn smooth_is_continuous_in_value_and_slope() {
        let k = Keyed::new(
            vec![(0.0, 0.0f32), (1.0, 2.0), (2.0, 0.0), (4.0, 1.0)],
            Interp::Smooth,
        )
        .unwrap();
        let e = 1e-3;
        for t in [1.0f32, 2.0] {
            let left = (k.at(t) - k.at(t - e)) / e;
            let right = (k.at(t + e) - k.at(t)) / e;
            assert!(
                (left - right).abs() < 0.05,
                "slope jumps at {t}: {left} vs {right}"
            );
        }
    }

    #[test]
    fn bad_keys_are_errors() {
        assert!(Keyed::<f32>::new(vec![], Interp::Linear).is_err());
        assert!(Keyed::new(vec![(1.0, 0.0f32), (1.0, 2.0)], Interp::Linear).is_err());
        assert!(Keyed::new(vec![(f32::NAN, 0.0f32)], Interp::Linear).is_err());
    }
}
