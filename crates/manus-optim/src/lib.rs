//! manus-optim: the static force problem of the paper (eq. 1-2),
//! minimise sum_i w_i (F_i / Fmax_i)^2 subject to R F = tau and lower <= F <= upper.
//!
//! This crate knows nothing about kinematics, models or files: it takes the moment-arm matrix,
//! the torques and the bounds as arguments, so it can be tested on textbook problems. What is
//! here today is the problem definition, its validation, and the optimality (KKT) measure that
//! every solver's answer is checked against; the solvers themselves are issue 6.

use nalgebra::{DMatrix, DVector};

/// A problem whose inputs are inconsistent or not finite.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    #[error("moment-arm matrix is {rows} x {cols} but there are {n_dof} torques and {n_muscles} muscles")]
    Shape {
        rows: usize,
        cols: usize,
        n_dof: usize,
        n_muscles: usize,
    },
    #[error("{what}[{index}] is {value}, which is not finite")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("muscle {index}: f_max is {value}; it must be positive")]
    NonPositiveFmax { index: usize, value: f64 },
    #[error("muscle {index}: lower bound {lower} is above upper bound {upper}")]
    Bounds {
        index: usize,
        lower: f64,
        upper: f64,
    },
}

/// One frame's static force problem with the quadratic criterion of the paper.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticProblem {
    /// Moment arms, n_dof x n_muscles [m].
    pub moment_arm: DMatrix<f64>,
    /// Joint torques to produce, n_dof [N m].
    pub torque: DVector<f64>,
    /// Normalising forces Fmax_i, n_muscles [N].
    pub f_max: DVector<f64>,
    /// Per-muscle weights w_i (1 in the paper), n_muscles.
    pub weight: DVector<f64>,
    /// Force bounds [N] (0 and Fmax in the paper), n_muscles each.
    pub lower: DVector<f64>,
    pub upper: DVector<f64>,
}

impl StaticProblem {
    /// The paper's problem: weights 1, bounds 0 <= F <= Fmax.
    pub fn paper(
        moment_arm: DMatrix<f64>,
        torque: DVector<f64>,
        f_max: DVector<f64>,
    ) -> Result<Self, ProblemError> {
        let n = f_max.len();
        let p = StaticProblem {
            moment_arm,
            torque,
            weight: DVector::from_element(n, 1.0),
            lower: DVector::zeros(n),
            upper: f_max.clone(),
            f_max,
        };
        p.validate()?;
        Ok(p)
    }

    pub fn n_dof(&self) -> usize {
        self.torque.len()
    }

    pub fn n_muscles(&self) -> usize {
        self.f_max.len()
    }

    /// Checks shapes, finiteness, Fmax > 0 and lower <= upper.
    pub fn validate(&self) -> Result<(), ProblemError> {
        let (rows, cols) = self.moment_arm.shape();
        let n = self.n_muscles();
        if rows != self.n_dof()
            || cols != n
            || self.weight.len() != n
            || self.lower.len() != n
            || self.upper.len() != n
        {
            return Err(ProblemError::Shape {
                rows,
                cols,
                n_dof: self.n_dof(),
                n_muscles: n,
            });
        }
        let vectors: [(&'static str, &[f64]); 5] = [
            ("moment_arm", self.moment_arm.as_slice()),
            ("torque", self.torque.as_slice()),
            ("f_max", self.f_max.as_slice()),
            ("weight", self.weight.as_slice()),
            ("lower", self.lower.as_slice()),
        ];
        for (what, v) in vectors {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(ProblemError::NonFinite { what, index, value });
            }
        }
        for i in 0..n {
            if self.f_max[i] <= 0.0 {
                return Err(ProblemError::NonPositiveFmax {
                    index: i,
                    value: self.f_max[i],
                });
            }
            // An infinite upper bound is allowed (no ceiling); NaN is not.
            if self.upper[i].is_nan() || self.lower[i] > self.upper[i] {
                return Err(ProblemError::Bounds {
                    index: i,
                    lower: self.lower[i],
                    upper: self.upper[i],
                });
            }
        }
        Ok(())
    }

    /// The criterion sum_i w_i (F_i / Fmax_i)^2.
    pub fn objective(&self, force: &DVector<f64>) -> f64 {
        (0..self.n_muscles())
            .map(|i| self.weight[i] * (force[i] / self.f_max[i]).powi(2))
            .sum()
    }

    /// How far `(force, multiplier)` is from satisfying the KKT conditions, as the largest of:
    /// the torque residual |R F - tau|_inf [N m]; the bound violation [N]; and the stationarity
    /// residual, in force units, of each muscle's optimality condition
    /// F_i = clip(Fmax_i^2 (R^T lambda)_i / (2 w_i), lower_i, upper_i) [N].
    pub fn kkt_residual(&self, force: &DVector<f64>, multiplier: &DVector<f64>) -> KktResidual {
        let torque = (&self.moment_arm * force - &self.torque).amax();
        let rt_lambda = self.moment_arm.transpose() * multiplier;
        let mut bounds = 0.0f64;
        let mut stationarity = 0.0f64;
        for i in 0..self.n_muscles() {
            let f = force[i];
            bounds = bounds.max(self.lower[i] - f).max(f - self.upper[i]);
            let unconstrained = self.f_max[i].powi(2) * rt_lambda[i] / (2.0 * self.weight[i]);
            let optimal = unconstrained.clamp(self.lower[i], self.upper[i]);
            stationarity = stationarity.max((f - optimal).abs());
        }
        KktResidual {
            torque,
            bounds,
            stationarity,
        }
    }
}

/// Parts of the KKT residual; see [`StaticProblem::kkt_residual`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KktResidual {
    /// |R F - tau|_inf [N m].
    pub torque: f64,
    /// Largest bound violation [N] (0 or negative when all bounds hold).
    pub bounds: f64,
    /// Largest deviation of F_i from its optimality condition [N].
    pub stationarity: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two muscles on one joint with moment arms r1, r2: without active bounds the optimum is
    /// F_i = Fmax_i^2 r_i lambda / 2 with lambda fixed by r . F = tau (closed form).
    #[test]
    fn the_closed_form_optimum_of_a_one_joint_problem_has_zero_kkt_residual() {
        let r = DMatrix::from_row_slice(1, 2, &[0.02, 0.01]);
        let f_max = DVector::from_vec(vec![100.0, 300.0]);
        let p = StaticProblem::paper(r, DVector::from_vec(vec![1.0]), f_max).unwrap();
        // lambda = 2 tau / sum(Fmax_i^2 r_i^2)
        let lambda = 2.0 * 1.0 / (100.0f64.powi(2) * 0.02f64.powi(2) + 300.0f64.powi(2) * 1e-4);
        let f = DVector::from_vec(vec![
            100.0f64.powi(2) * 0.02 * lambda / 2.0,
            300.0f64.powi(2) * 0.01 * lambda / 2.0,
        ]);
        let res = p.kkt_residual(&f, &DVector::from_vec(vec![lambda]));
        assert!(
            res.torque < 1e-12 && res.stationarity < 1e-9 && res.bounds <= 0.0,
            "{res:?}"
        );
        // Any other split of the same torque costs more.
        let other = DVector::from_vec(vec![f[0] + 3.0, f[1] - 6.0]);
        assert!(
            p.kkt_residual(&other, &DVector::from_vec(vec![lambda]))
                .stationarity
                > 1.0
        );
        assert!(p.objective(&other) > p.objective(&f));
    }

    #[test]
    fn validation_names_the_bad_input() {
        let r = DMatrix::from_row_slice(1, 2, &[0.02, 0.01]);
        let bad = StaticProblem::paper(
            r.clone(),
            DVector::from_vec(vec![f64::NAN]),
            DVector::from_vec(vec![1.0, 1.0]),
        );
        assert!(matches!(
            bad,
            Err(ProblemError::NonFinite { what: "torque", .. })
        ));
        let bad = StaticProblem::paper(
            r.clone(),
            DVector::from_vec(vec![1.0]),
            DVector::from_vec(vec![1.0, 0.0]),
        );
        assert!(matches!(
            bad,
            Err(ProblemError::NonPositiveFmax { index: 1, .. })
        ));
        let bad = StaticProblem::paper(
            r,
            DVector::from_vec(vec![1.0, 2.0]),
            DVector::from_vec(vec![1.0, 1.0]),
        );
        assert!(matches!(bad, Err(ProblemError::Shape { .. })));
    }
}
