//! Bicubic Bezier patches: P(s, t) = Σᵢ Σⱼ Bᵢ³(s) Bⱼ³(t) Pᵢⱼ with exact dP/ds and dP/dt
//! (the surface derivatives u′ and v′ of thesis 4.1).

use glam::Vec3;

/// A bicubic Bezier patch; `cp[i][j]`, i along s (the first parameter), j along t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BicubicPatch {
    pub cp: [[Vec3; 4]; 4],
}

/// Cubic Bernstein basis and its derivative at x.
#[inline]
fn bernstein(x: f32) -> ([f32; 4], [f32; 4]) {
    let y = 1.0 - x;
    (
        [y * y * y, 3.0 * x * y * y, 3.0 * x * x * y, x * x * x],
        [
            -3.0 * y * y,
            3.0 * y * y - 6.0 * x * y,
            6.0 * x * y - 3.0 * x * x,
            3.0 * x * x,
        ],
    )
}

impl BicubicPatch {
    /// Position and the two partial derivatives at (s, t) ∈ [0, 1]².
    ///
    /// Each row of control points is summed along t first (its point and its t-derivative
    /// at t), then the four rows along s: 44 vector multiply-adds instead of 48 with three
    /// products each.
    pub fn eval(&self, s: f32, t: f32) -> (Vec3, Vec3, Vec3) {
        let (bs, dbs) = bernstein(s);
        let (bt, dbt) = bernstein(t);
        let (mut p, mut ds, mut dt) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
        for i in 0..4 {
            let row = &self.cp[i];
            let at = row[0] * bt[0] + row[1] * bt[1] + row[2] * bt[2] + row[3] * bt[3];
            let along = row[0] * dbt[0] + row[1] * dbt[1] + row[2] * dbt[2] + row[3] * dbt[3];
            p += at * bs[i];
            ds += at * dbs[i];
            dt += along * bs[i];
        }
        (p, ds, dt)
    }

    /// The same surface over s ∈ [s0, s1] only, reparameterised to [0, 1] (exact: de
    /// Casteljau's split of each column of control points).
    pub fn restricted_s(&self, s0: f32, s1: f32) -> BicubicPatch {
        let mut cp = self.cp;
        for j in 0..4 {
            let col = [cp[0][j], cp[1][j], cp[2][j], cp[3][j]];
            let left = split(col, s1).0;
            let piece = if s1 > 0.0 {
                split(left, s0 / s1).1
            } else {
                left
            };
            for (row, c) in cp.iter_mut().zip(piece) {
                row[j] = c;
            }
        }
        BicubicPatch { cp }
    }

    /// The same surface with s running backwards (s → 1 − s).
    pub fn reversed_s(&self) -> BicubicPatch {
        let mut cp = self.cp;
        cp.reverse();
        BicubicPatch { cp }
    }

    /// The same surface with t running backwards (t → 1 − t).
    pub fn reversed_t(&self) -> BicubicPatch {
        let mut cp = self.cp;
        for row in &mut cp {
            row.reverse();
        }
        BicubicPatch { cp }
    }

    /// Unit normal ds × dt at (s, t), nudged inwards along a degenerate edge (the
    /// teapot's lid top and bottom centre collapse a whole edge to one point).
    pub fn normal(&self, s: f32, t: f32) -> Vec3 {
        let (_, ds, dt) = self.eval(s, t);
        let n = ds.cross(dt);
        if n.length_squared() > 1e-12 {
            return n.normalize();
        }
        let e = 1e-3;
        let (_, ds, dt) = self.eval(
            (s - 0.5) * (1.0 - 2.0 * e) + 0.5,
            (t - 0.5) * (1.0 - 2.0 * e) + 0.5,
        );
        ds.cross(dt).normalize_or_zero()
    }
}

/// De Casteljau's split of a cubic at x: the control points of [0, x] and of [x, 1].
fn split(c: [Vec3; 4], x: f32) -> ([Vec3; 4], [Vec3; 4]) {
    let l = |a: Vec3, b: Vec3| a + (b - a) * x;
    let (a, b, d) = (l(c[0], c[1]), l(c[1], c[2]), l(c[2], c[3]));
    let (e, f) = (l(a, b), l(b, d));
    let m = l(e, f);
    ([c[0], a, e, m], [m, f, d, c[3]])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch() -> BicubicPatch {
        let mut cp = [[Vec3::ZERO; 4]; 4];
        for (i, row) in cp.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = Vec3::new(i as f32, j as f32, ((i * 3 + j * 5) % 4) as f32 * 0.3);
            }
        }
        BicubicPatch { cp }
    }

    #[test]
    fn corners_are_control_points_and_derivatives_match_differences() {
        let p = patch();
        assert_eq!(p.eval(0.0, 0.0).0, p.cp[0][0]);
        assert_eq!(p.eval(1.0, 1.0).0, p.cp[3][3]);
        assert!((p.eval(1.0, 0.0).0 - p.cp[3][0]).length() < 1e-6);
        let h = 1e-3;
        for (s, t) in [(0.3, 0.6), (0.9, 0.1), (0.5, 0.5)] {
            let (_, ds, dt) = p.eval(s, t);
            let fs = (p.eval(s + h, t).0 - p.eval(s - h, t).0) / (2.0 * h);
            let ft = (p.eval(s, t + h).0 - p.eval(s, t - h).0) / (2.0 * h);
            assert!(
                (ds - fs).length() < 2e-3 && (dt - ft).length() < 2e-3,
                "{ds} {fs} {dt} {ft}"
            );
        }
    }

    /// The double sum of the definition, in f64: what `eval`'s row-first order must give.
    fn eval_f64(p: &BicubicPatch, s: f64, t: f64) -> [[f64; 3]; 3] {
        let b = |x: f64| {
            let y = 1.0 - x;
            (
                [y * y * y, 3.0 * x * y * y, 3.0 * x * x * y, x * x * x],
                [
                    -3.0 * y * y,
                    3.0 * y * y - 6.0 * x * y,
                    6.0 * x * y - 3.0 * x * x,
                    3.0 * x * x,
                ],
            )
        };
        let ((bs, dbs), (bt, dbt)) = (b(s), b(t));
        let mut out = [[0.0; 3]; 3];
        for i in 0..4 {
            for j in 0..4 {
                let c = p.cp[i][j].to_array().map(f64::from);
                for k in 0..3 {
                    out[0][k] += c[k] * bs[i] * bt[j];
                    out[1][k] += c[k] * dbs[i] * bt[j];
                    out[2][k] += c[k] * bs[i] * dbt[j];
                }
            }
        }
        out
    }

    #[test]
    fn eval_is_the_definitions_double_sum() {
        let p = patch();
        let mut worst = 0.0f64;
        for a in 0..=16 {
            for b in 0..=16 {
                let (s, t) = (a as f32 / 16.0, b as f32 / 16.0);
                let (q, ds, dt) = p.eval(s, t);
                let want = eval_f64(&p, s as f64, t as f64);
                for (got, want) in [q, ds, dt].iter().zip(want) {
                    for k in 0..3 {
                        worst = worst.max((got[k] as f64 - want[k]).abs());
                    }
                }
            }
        }
        // Control points are O(1) and derivatives O(10): a few f32 ulps.
        assert!(worst < 1e-5, "largest difference {worst}");
    }

    #[test]
    fn a_restricted_or_reversed_patch_is_the_same_surface() {
        let p = patch();
        let q = p.restricted_s(0.2, 0.7);
        let r = p.reversed_s().reversed_t();
        for (s, t) in [(0.0, 0.0), (0.3, 0.6), (1.0, 0.25), (0.5, 1.0)] {
            let want = p.eval(0.2 + 0.5 * s, t).0;
            assert!((q.eval(s, t).0 - want).length() < 1e-5, "{s} {t}");
            assert!((r.eval(1.0 - s, 1.0 - t).0 - p.eval(s, t).0).length() < 1e-5);
        }
        // From 0: the split at s1 alone.
        let z = p.restricted_s(0.0, 0.4);
        assert!((z.eval(1.0, 0.3).0 - p.eval(0.4, 0.3).0).length() < 1e-5);
    }
}
