//! Functions of one joint angle that drive a coupled joint ([`crate::CoupledJointSpec`]): a
//! line, or OpenSim's `SimmSpline`.
//!
//! `SimmSpline` is the cubic interpolating spline of Forsythe, Malcolm & Moler (1977, "Computer
//! Methods for Mathematical Computations", `spline`/`seval`): a cubic between knots with
//! continuous first and second derivatives, whose end conditions match the third derivative at
//! each end to that of the cubic through the four end knots (so a cubic is reproduced exactly;
//! with three knots the ends have zero third derivative, with two the spline is the line).
//! Outside the knots it continues along the end tangent, as OpenSim's `SimmSpline::calcValue`
//! does (OpenSim/Common/SimmSpline.cpp, read to learn the semantics; this is an own
//! implementation of the published algorithm).

/// A compiled coupling function: value, slope and curvature at any angle.
#[derive(Debug, Clone, PartialEq)]
pub enum CouplingFn {
    /// y = slope x + offset.
    Linear { slope: f64, offset: f64 },
    /// A `SimmSpline` through the knots, with its polynomial coefficients.
    Spline(Spline),
}

impl CouplingFn {
    /// (y, dy/dx, d2y/dx2) at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> [f64; 3] {
        match self {
            CouplingFn::Linear { slope, offset } => [slope * x + offset, *slope, 0.0],
            CouplingFn::Spline(s) => s.eval(x),
        }
    }
}

/// A cubic spline through knots `x[i]` (strictly increasing) and values `y[i]`: on
/// [x[i], x[i+1]], y(x) = y[i] + b[i] t + c[i] t^2 + d[i] t^3 with t = x - x[i].
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// Why knots do not make a spline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplineError {
    #[error("a spline needs at least two knots, got {0}")]
    TooFewKnots(usize),
    #[error("{x} knot abscissae but {y} values")]
    Lengths { x: usize, y: usize },
    #[error("knot {index} is {value}, which is not a finite number")]
    NonFinite { index: usize, value: f64 },
    #[error("knot abscissae must increase strictly: x[{index}] = {value} does not")]
    NotIncreasing { index: usize, value: f64 },
}

impl Spline {
    /// The `SimmSpline` through `(x[i], y[i])`.
    pub fn new(x: &[f64], y: &[f64]) -> Result<Spline, SplineError> {
        let n = x.len();
        if n != y.len() {
            return Err(SplineError::Lengths { x: n, y: y.len() });
        }
        if n < 2 {
            return Err(SplineError::TooFewKnots(n));
        }
        for (index, &value) in x.iter().chain(y).enumerate() {
            if !value.is_finite() {
                return Err(SplineError::NonFinite {
                    index: index % n,
                    value,
                });
            }
        }
        if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1]) {
            return Err(SplineError::NotIncreasing {
                index: i,
                value: x[i],
            });
        }
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        if n == 2 {
            let slope = (y[1] - y[0]) / (x[1] - x[0]);
            b = vec![slope; 2];
            return Ok(Spline {
                x: x.to_vec(),
                y: y.to_vec(),
                b,
                c,
                d,
            });
        }
        // h[i] = x[i+1] - x[i] (kept in d), divided differences in c; the tridiagonal system
        // for sigma_i = y''(x_i) / 6 has diagonal b, off-diagonal h and right-hand side c.
        let last = n - 1;
        d[0] = x[1] - x[0];
        c[1] = (y[1] - y[0]) / d[0];
        for i in 1..last {
            d[i] = x[i + 1] - x[i];
            b[i] = 2.0 * (d[i - 1] + d[i]);
            c[i + 1] = (y[i + 1] - y[i]) / d[i];
            c[i] = c[i + 1] - c[i];
        }
        // End conditions: the third derivative at each end equals that of the cubic through
        // the four end knots (third divided differences); with three knots it is zero.
        b[0] = -d[0];
        b[last] = -d[last - 1];
        c[0] = 0.0;
        c[last] = 0.0;
        if n > 3 {
            let start = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
            let end = c[last - 1] / (x[last] - x[n - 3]) - c[n - 3] / (x[last - 1] - x[n - 4]);
            c[0] = start * d[0] * d[0] / (x[3] - x[0]);
            c[last] = -end * d[last - 1] * d[last - 1] / (x[last] - x[n - 4]);
        }
        // Forward elimination and back substitution.
        for i in 1..n {
            let t = d[i - 1] / b[i - 1];
            b[i] -= t * d[i - 1];
            c[i] -= t * c[i - 1];
        }
        c[last] /= b[last];
        for i in (0..last).rev() {
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
        }
        // Polynomial coefficients.
        b[last] =
            (y[last] - y[last - 1]) / d[last - 1] + d[last - 1] * (c[last - 1] + 2.0 * c[last]);
        for i in 0..last {
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
            d[i] = (c[i + 1] - c[i]) / d[i];
            c[i] *= 3.0;
        }
        c[last] *= 3.0;
        d[last] = d[last - 1];
        Ok(Spline {
            x: x.to_vec(),
            y: y.to_vec(),
            b,
            c,
            d,
        })
    }

    /// The knot abscissae.
    pub fn knots(&self) -> &[f64] {
        &self.x
    }

    /// The knot values.
    pub fn values(&self) -> &[f64] {
        &self.y
    }

    /// (y, dy/dx, d2y/dx2) at `x`; beyond the knots the end tangent (curvature 0).
    pub fn eval(&self, x: f64) -> [f64; 3] {
        let n = self.x.len();
        if x < self.x[0] {
            return [self.y[0] + (x - self.x[0]) * self.b[0], self.b[0], 0.0];
        }
        if x > self.x[n - 1] {
            let k = n - 1;
            return [self.y[k] + (x - self.x[k]) * self.b[k], self.b[k], 0.0];
        }
        // The interval [x[k], x[k+1]] holding x (the last one for x = x[n-1]).
        let k = self.x[1..n - 1].partition_point(|&knot| knot <= x);
        let t = x - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        [
            self.y[k] + t * (b + t * (c + t * d)),
            b + t * (2.0 * c + 3.0 * t * d),
            2.0 * c + 6.0 * t * d,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded LCG in [0, 1).
    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn two_knots_are_the_line_and_continue_it() {
        // The wrist model's flexion couplers: knots (-1.5708, -0.785398), (1.5708, 0.785398),
        // pi/2 and pi/4 rounded as written in the file.
        #[allow(clippy::approx_constant)]
        let (a, b) = (1.5708, 0.785398);
        let s = Spline::new(&[-a, a], &[-b, b]).unwrap();
        for x in [-3.0, -a, 0.0, 0.7, a, 2.5] {
            let [y, dy, ddy] = s.eval(x);
            assert!((y - x * b / a).abs() < 1e-15, "{x}: {y}");
            assert!((dy - b / a).abs() < 1e-15);
            assert_eq!(ddy, 0.0);
        }
    }

    #[test]
    fn it_interpolates_the_knots_and_reproduces_a_cubic_exactly() {
        // The end conditions match the third derivative of the cubic through the end knots, so
        // a cubic's samples give the cubic back (value, slope, curvature), for any spacing.
        let cubic = |x: f64| {
            [
                0.3 - 1.2 * x + 0.7 * x * x - 0.25 * x * x * x,
                -1.2 + 1.4 * x - 0.75 * x * x,
                1.4 - 1.5 * x,
            ]
        };
        let mut seed = 7;
        let mut x = vec![-1.0];
        for _ in 0..7 {
            let last = *x.last().unwrap();
            x.push(last + 0.1 + 0.5 * uniform(&mut seed));
        }
        let y: Vec<f64> = x.iter().map(|&v| cubic(v)[0]).collect();
        let s = Spline::new(&x, &y).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.eval(*xi)[0] - yi).abs() < 1e-14);
        }
        for _ in 0..200 {
            let v = x[0] + (x[7] - x[0]) * uniform(&mut seed);
            let (got, want) = (s.eval(v), cubic(v));
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 1e-11,
                    "x {v} derivative {k}: {got:?} {want:?}"
                );
            }
        }
    }

    #[test]
    fn slope_and_curvature_are_the_derivatives_of_the_value() {
        // Three knots (the wrist model's deviation coupling) and a wiggly eight-knot spline:
        // central differences of the value and slope (h = 1e-6: truncation ~1e-12, rounding
        // ~1e-10) against the analytic slope and curvature, away from the knots where the
        // curvature's slope jumps.
        let cases = [
            (
                vec![-0.436332, 0.0, 0.610865],
                vec![-0.272708, 0.0, 0.305433],
            ),
            (
                vec![0.0, 0.2, 0.5, 0.6, 1.0, 1.3, 1.7, 2.0],
                vec![0.0, 0.4, -0.1, 0.3, 0.9, 0.2, 0.5, -0.4],
            ),
        ];
        let mut seed = 11;
        for (x, y) in cases {
            let s = Spline::new(&x, &y).unwrap();
            let (lo, hi) = (x[0] - 0.3, x[x.len() - 1] + 0.3);
            for _ in 0..300 {
                let v = lo + (hi - lo) * uniform(&mut seed);
                if x.iter().any(|k| (v - k).abs() < 1e-4) {
                    continue;
                }
                let h = 1e-6;
                let [_, dy, ddy] = s.eval(v);
                let fd = (s.eval(v + h)[0] - s.eval(v - h)[0]) / (2.0 * h);
                let fdd = (s.eval(v + h)[1] - s.eval(v - h)[1]) / (2.0 * h);
                assert!((dy - fd).abs() < 1e-8, "slope at {v}: {dy} vs {fd}");
                assert!((ddy - fdd).abs() < 1e-6, "curvature at {v}: {ddy} vs {fdd}");
            }
            // Continuous slope and curvature at the inner knots (2e-9 apart: the slope moves by
            // up to 53 x 2e-9 = 1.1e-7 there).
            for &k in &x[1..x.len() - 1] {
                let (a, b) = (s.eval(k - 1e-9), s.eval(k + 1e-9));
                assert!(
                    (a[1] - b[1]).abs() < 1e-6 && (a[2] - b[2]).abs() < 1e-5,
                    "knot {k}: {a:?} {b:?}"
                );
            }
        }
    }

    #[test]
    fn bad_knots_are_named() {
        assert_eq!(
            Spline::new(&[0.0], &[1.0]),
            Err(SplineError::TooFewKnots(1))
        );
        assert_eq!(
            Spline::new(&[0.0, 1.0], &[1.0]),
            Err(SplineError::Lengths { x: 2, y: 1 })
        );
        assert!(matches!(
            Spline::new(&[0.0, f64::NAN], &[1.0, 2.0]),
            Err(SplineError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            Spline::new(&[0.0, 1.0, 1.0], &[1.0, 2.0, 3.0]),
            Err(SplineError::NotIncreasing { index: 2, .. })
        ));
    }
}
