//! manus-optim: the static force problem of the paper (eq. 1-2),
//! minimise sum_i w_i (F_i / Fmax_i)^2 subject to R F = tau and lower <= F <= upper (or the
//! cubic or min/max criterion), and the paper's activation/strain problem (section 4).
//!
//! This crate knows nothing about kinematics, models or files: it takes the moment-arm matrix,
//! the torques, the bounds and muscle parameters as arguments, so it can be tested on textbook
//! problems.
//!
//! - [`StaticProblem`]: the problem, its validation, and the KKT measure every answer is
//!   checked against.
//! - [`DualSolver`] (fast): the problem's dual is a concave piecewise-quadratic function of the
//!   n_dof multipliers, F_i(lambda) = clip(Fmax_i^2 (R^T lambda)_i / (2 w_i), lower_i, upper_i);
//!   a semismooth Newton method with a line search maximises it, with one n_dof x n_dof Cholesky
//!   per step, warm-started from the previous frames, allocation-free per frame.
//! - [`InteriorSolver`]: the cubic and min/max criteria ([`Criterion`]) by a primal-dual
//!   interior-point method on the same structure, allocation-free per frame.
//! - [`ClarabelSolver`] (reference): the same QP in clarabel, kept across frames with its
//!   data-update API; [`clarabel_solve_criterion`] for every criterion.
//! - [`LagrangeNewton`]: the activation/strain problem by Lagrange multipliers and a damped
//!   Newton method, strain mode Kinematic or Free ([`StrainMode`]).
//! - [`StaticStage`]: a simulation's static-optimisation stage: the solver a configuration
//!   names ([`SolverKind`], [`Criterion`]), the re-solve without reserves of frames the cost
//!   trade-off left reserve on, and the clarabel fallback (`Status::FellBack`).
//! - [`reach`]: why a frame needs reserves, with a proof: the distance from the torques to
//!   what the muscles can make (with and without force bounds: capacity or geometry) and a
//!   certified lower bound on any reserve torque.
//! - [`activation`]: activations and strains consistent with the forces, through the Hill model
//!   (manus-muscle), and force bounds from the muscle model.
//!
//! Reserve actuators (an ideal torque per DoF with a large quadratic cost) make every frame
//! solvable; a frame that needed them, or that is infeasible without them, says so in its
//! [`Status`] with the torques involved, never as an error.

/// The nalgebra this crate's signatures use (matrices and vectors), re-exported so that
/// callers need not pin the same version.
pub use nalgebra;

pub mod activation;
pub mod dense;
mod fast;
pub mod force_set;
mod interior;
mod lagrange;
mod options;
mod reach;
mod reference;
mod stage;

pub use fast::DualSolver;
pub use force_set::{max_along, ForceSetError, MaxAlong};
pub use interior::{criterion_value, Criterion, InteriorSolver, MINMAX_REGULARISER};
pub use lagrange::{ActivationProblem, LagrangeNewton, LagrangeReport, StrainMode};
pub use options::UnknownOption;
pub use reach::{
    certificate_bound, reach, scaled_certificate_bound, torque_capacity, Reach, ReachCause,
    STRONGER,
};
pub use reference::{solve_criterion as clarabel_solve_criterion, ClarabelSolver};
pub use stage::{SolverKind, StaticStage};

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
    #[error("muscle {index}: force_scale is {value}; it must be positive")]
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
    /// Per column, the force the criterion measures it by, n_muscles [N]: the term
    /// w_i (F_i / force_scale_i)^2. A muscle's Fmax_i (the paper's eq. 2); a column that is
    /// not a muscle (a simulator's joint stop) carries its price scale here.
    pub force_scale: DVector<f64>,
    /// Per-muscle weights w_i (1 in the paper), n_muscles.
    pub weight: DVector<f64>,
    /// Force bounds [N] (0 and Fmax in the paper), n_muscles each.
    pub lower: DVector<f64>,
    pub upper: DVector<f64>,
    /// Cost c of the reserve actuators, c * sum_j r_j^2 with r in N m; `None` for none.
    pub reserve_cost: Option<f64>,
}

/// Default reserve cost c [1/(N m)^2]: 1 N m of reserve costs as much as a million muscles at
/// full force, so the reserves a frame uses are near the least it needs (the certified minimum
/// of `reach`), and they stand at the DoF that need them. On a frame whose torques the muscles
/// can make, the trade-off would leave r = lambda / (2 c) of reserve; the simulator re-solves
/// such frames without reserves (`DualSolver::solve_without_reserves`), so `SolvedWithReserves`
/// means the muscles could not do it. The price of near-minimal reserves: on a frame that needs
/// them the optimum lies on the boundary of what the muscles can make, where single muscles
/// may saturate. A cheaper reserve (`manus simulate --reserve-cost`) spares the muscles on such
/// frames and spreads the reserve over more DoF, above its certified minimum by up to
/// sqrt(n_muscles / c).
pub const DEFAULT_RESERVE_COST: f64 = 1e6;

/// Reserve torques above this [N m] mean a frame needed them.
pub const RESERVE_THRESHOLD: f64 = 1e-4;

/// How a frame's solve ended. A hard frame is data, not an error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// R F = tau within tolerance, bounds hold, no reserve torque above the threshold.
    Solved,
    /// Solved only with reserve torques; `dof` needed the largest, `torque` of it [N m].
    SolvedWithReserves { dof: usize, torque: f64 },
    /// No forces within the bounds produce the torques (no reserves were allowed): the forces
    /// returned are the closest (a heavily penalised reserve solve); `dof` has the largest
    /// residual `residual` [N m].
    Infeasible { dof: usize, residual: f64 },
    /// The iteration cap was reached before convergence.
    MaxIterations,
    /// The fast solver failed and the reference solver produced the answer.
    FellBack,
    /// The reference solver reported a numerical failure.
    NumericalError,
}

impl Status {
    /// The status's name without its numbers ("SolvedWithReserves"), for tables and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Solved => "Solved",
            Status::SolvedWithReserves { .. } => "SolvedWithReserves",
            Status::Infeasible { .. } => "Infeasible",
            Status::MaxIterations => "MaxIterations",
            Status::FellBack => "FellBack",
            Status::NumericalError => "NumericalError",
        }
    }

    /// Solved, with or without reserves (a converged answer to the problem posed).
    pub fn is_solved(&self) -> bool {
        matches!(self, Status::Solved | Status::SolvedWithReserves { .. })
    }
}

/// The answer of a static solve.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticSolution {
    /// Muscle forces [N], n_muscles.
    pub force: DVector<f64>,
    /// Multipliers of R F + r = tau, n_dof.
    pub multiplier: DVector<f64>,
    /// Reserve torques [N m], n_dof (zero without reserves).
    pub reserve: DVector<f64>,
    pub status: Status,
    pub iterations: usize,
    /// |R F + r - tau|_inf [N m].
    pub torque_residual: f64,
}

impl StaticSolution {
    pub fn zeros(n_dof: usize, n_muscles: usize) -> Self {
        StaticSolution {
            force: DVector::zeros(n_muscles),
            multiplier: DVector::zeros(n_dof),
            reserve: DVector::zeros(n_dof),
            status: Status::Solved,
            iterations: 0,
            torque_residual: 0.0,
        }
    }

    /// Copies `other` (of the same size) into `self` without allocating.
    pub fn assign(&mut self, other: &StaticSolution) {
        self.force.copy_from(&other.force);
        self.multiplier.copy_from(&other.multiplier);
        self.reserve.copy_from(&other.reserve);
        self.status = other.status;
        self.iterations = other.iterations;
        self.torque_residual = other.torque_residual;
    }
}

/// The status of a solved frame from its reserve torques.
pub(crate) fn reserve_status(reserve: &DVector<f64>) -> Status {
    let (dof, torque) = reserve
        .iter()
        .copied()
        .enumerate()
        .fold((0, 0.0f64), |best, (j, r)| {
            if r.abs() > best.1.abs() {
                (j, r)
            } else {
                best
            }
        });
    if torque.abs() > RESERVE_THRESHOLD {
        Status::SolvedWithReserves { dof, torque }
    } else {
        Status::Solved
    }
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
            force_scale: f_max,
            reserve_cost: None,
        };
        p.validate()?;
        Ok(p)
    }

    /// The same problem with reserve actuators of cost `cost` (see [`DEFAULT_RESERVE_COST`]).
    pub fn with_reserves(mut self, cost: f64) -> Self {
        self.reserve_cost = Some(cost);
        self
    }

    pub fn n_dof(&self) -> usize {
        self.torque.len()
    }

    pub fn n_muscles(&self) -> usize {
        self.force_scale.len()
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
            ("force_scale", self.force_scale.as_slice()),
            ("weight", self.weight.as_slice()),
            ("lower", self.lower.as_slice()),
        ];
        for (what, v) in vectors {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(ProblemError::NonFinite { what, index, value });
            }
        }
        if let Some(c) = self.reserve_cost {
            if !(c.is_finite() && c > 0.0) {
                return Err(ProblemError::NonFinite {
                    what: "reserve_cost",
                    index: 0,
                    value: c,
                });
            }
        }
        for i in 0..n {
            if self.force_scale[i] <= 0.0 {
                return Err(ProblemError::NonPositiveFmax {
                    index: i,
                    value: self.force_scale[i],
                });
            }
            // Bounds must be finite (the reference solver needs them as constraint rows).
            if !self.upper[i].is_finite() || self.lower[i] > self.upper[i] {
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
            .map(|i| self.weight[i] * (force[i] / self.force_scale[i]).powi(2))
            .sum()
    }

    /// How far `(force, multiplier)` is from satisfying the KKT conditions, as the largest of:
    /// the torque residual |R F - tau|_inf [N m]; the bound violation [N]; and the stationarity
    /// residual, in force units, of each muscle's optimality condition
    /// F_i = clip(Fmax_i^2 (R^T lambda)_i / (2 w_i), lower_i, upper_i) [N].
    pub fn kkt_residual(&self, force: &DVector<f64>, multiplier: &DVector<f64>) -> KktResidual {
        self.kkt_residual_with_reserve(force, &DVector::zeros(self.n_dof()), multiplier)
    }

    /// [`StaticProblem::kkt_residual`] with reserve torques r in the equality R F + r = tau (and
    /// their own stationarity, 2 c r = lambda, in the stationarity part [N m]).
    pub fn kkt_residual_with_reserve(
        &self,
        force: &DVector<f64>,
        reserve: &DVector<f64>,
        multiplier: &DVector<f64>,
    ) -> KktResidual {
        let torque = (&self.moment_arm * force + reserve - &self.torque).amax();
        let rt_lambda = self.moment_arm.transpose() * multiplier;
        let mut bounds = 0.0f64;
        let mut stationarity = 0.0f64;
        for i in 0..self.n_muscles() {
            let f = force[i];
            bounds = bounds.max(self.lower[i] - f).max(f - self.upper[i]);
            let unconstrained = self.force_scale[i].powi(2) * rt_lambda[i] / (2.0 * self.weight[i]);
            let optimal = unconstrained.clamp(self.lower[i], self.upper[i]);
            stationarity = stationarity.max((f - optimal).abs());
        }
        if let Some(c) = self.reserve_cost {
            for j in 0..self.n_dof() {
                stationarity = stationarity.max((reserve[j] - multiplier[j] / (2.0 * c)).abs());
            }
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
