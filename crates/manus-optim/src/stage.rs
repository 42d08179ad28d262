//! The static-optimisation stage of a simulation: one object that answers a frame's
//! [`StaticProblem`] with the solver a configuration names, re-solves frames the reserves' cost
//! trade-off left reserve on, and falls back to clarabel where the fast solvers do not converge
//! ([`Status::FellBack`]). A simulator calls [`StaticStage::solve`] once per frame.

use serde::{Deserialize, Serialize};

use crate::fast::POLISH_ITERATIONS;
use crate::{
    clarabel_solve_criterion, ClarabelSolver, Criterion, DualSolver, InteriorSolver, StaticProblem,
    StaticSolution, Status, RESERVE_THRESHOLD,
};

/// Which static-optimisation solver answers each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SolverKind {
    /// Semismooth Newton on the dual ([`DualSolver`]), or the interior-point method for the
    /// cubic and min/max criteria ([`InteriorSolver`]); if it does not converge, the frame is
    /// solved again by clarabel and its status says `FellBack`.
    #[default]
    Fast,
    /// clarabel, kept across frames ([`ClarabelSolver`]).
    Clarabel,
}

/// Largest reserve [N m] of a frame that the fast path, when its Newton re-solve without
/// reserves does not converge, solves again with a reserve cost [`RESOLVE_COST_FACTOR`] times
/// higher: a trade-off's leftover is r = lambda / 2c, tenths of a mN m at the default cost.
pub const EXACT_RESOLVE_BELOW: f64 = 1e-3;

/// How much dearer reserves are in that re-solve.
pub const RESOLVE_COST_FACTOR: f64 = 1e3;

/// The solvers of one simulation, kept across frames (warm starts, clarabel's factorisation).
#[derive(Debug)]
pub struct StaticStage {
    kind: SolverKind,
    criterion: Criterion,
    fast: DualSolver,
    /// The same solver without reserves: first for every frame after one the muscles balanced
    /// alone ([`DualSolver::solve_warm_without_reserves`]), then for frames the reserves' cost
    /// left reserve on ([`DualSolver::solve_without_reserves`]).
    exact: DualSolver,
    /// The same solver with dearer reserves, and its answer, for frames that need less
    /// reserve than counts ([`EXACT_RESOLVE_BELOW`]), started from the frame's solve with
    /// reserves ([`DualSolver::solve_dearer`]).
    strict: DualSolver,
    scratch: StaticSolution,
    /// The cubic and min/max criteria's solver (made by `new` when the criterion needs it).
    interior: Option<InteriorSolver>,
    /// Built on first use (the reference solver, or the fast solver's fallback).
    clarabel: Option<ClarabelSolver>,
    /// The reference solver without reserves and its answer, for `SolverKind::Clarabel`'s
    /// frames with reserves (as `exact` for the fast solver); built on first use.
    clarabel_exact: Option<(ClarabelSolver, StaticSolution)>,
}

impl StaticStage {
    /// The stage for problems of `n_dof` x `n_muscles`.
    pub fn new(n_dof: usize, n_muscles: usize, kind: SolverKind, criterion: Criterion) -> Self {
        StaticStage {
            kind,
            criterion,
            fast: DualSolver::new(n_dof, n_muscles),
            exact: DualSolver::new(n_dof, n_muscles),
            strict: DualSolver::new(n_dof, n_muscles),
            scratch: StaticSolution::zeros(n_dof, n_muscles),
            interior: (criterion != Criterion::Quadratic)
                .then(|| InteriorSolver::new(n_dof, n_muscles, criterion)),
            clarabel: None,
            clarabel_exact: None,
        }
    }

    /// Forgets the previous frames (warm starts), as for the start of a new movement.
    pub fn reset(&mut self) {
        self.fast.reset();
        self.exact.reset();
    }

    /// Solves `p` into `out`. Where reserves are allowed and the cost trade-off left some
    /// although the muscles can make the torques, the answer without reserves replaces it, so
    /// `SolvedWithReserves` means the muscles could not, and a frame the muscles can balance
    /// gets the exact optimum without reserves where the solvers find it. Allocates nothing
    /// with the fast solver (the first fallback builds clarabel).
    pub fn solve(&mut self, p: &StaticProblem, out: &mut StaticSolution) {
        match (self.kind, self.interior.as_mut()) {
            (SolverKind::Fast, Some(interior)) => {
                interior.solve(p, out);
                if matches!(out.status, Status::MaxIterations | Status::NumericalError) {
                    clarabel_solve_criterion(p, self.criterion, out);
                    if !matches!(out.status, Status::NumericalError) {
                        out.status = Status::FellBack;
                    }
                }
            }
            (SolverKind::Clarabel, Some(_)) => {
                // The reference for these criteria is built per frame (it is for checking).
                clarabel_solve_criterion(p, self.criterion, out);
            }
            (SolverKind::Fast, None) => {
                // After a frame the muscles balanced alone, this one most likely is too: solve
                // it so directly, warm from that frame (one solve instead of a solve with
                // reserves and a polish). Where that does not converge, the path below.
                if self
                    .exact
                    .solve_warm_without_reserves(p, out, POLISH_ITERATIONS)
                {
                    // The solve with reserves starts from here when a frame needs it.
                    self.fast.seed(&out.multiplier, &self.exact);
                    return zero_if_not_finite(out);
                }
                self.fast.solve(p, out);
                let torque = out.reserve.amax();
                if torque > 0.0 && out.status.is_solved() {
                    // Reserve where the muscles may make the torques: the cost trade-off's
                    // (r = lambda / 2c, below the threshold or not), or a frame that really
                    // needs them. Without reserves the first gets its exact optimum (whatever
                    // the frame before was: the answer does not depend on it); the second does
                    // not converge and keeps the reserves, which its multipliers prove (a
                    // Farkas certificate) far more cheaply than the polish's iterations failing.
                    let needed = self.exact.reserve_lower_bound(p, &out.multiplier);
                    let polished = needed == 0.0 && self.exact.solve_without_reserves(p, out);
                    // A frame that needs less reserve than counts as needing one (under
                    // RESERVE_THRESHOLD: the "reachable" frames of diagnose_reserves) keeps
                    // the cost trade-off's larger leftover r = lambda / 2c; with a cost
                    // RESOLVE_COST_FACTOR times higher the leftover shrinks towards what the
                    // frame needs. Kept when that is below the threshold.
                    // (Not where the frame is proven to need more than counts.)
                    if !polished
                        && torque.abs() < EXACT_RESOLVE_BELOW
                        && needed <= RESERVE_THRESHOLD
                    {
                        if let Some(c) = p.reserve_cost {
                            // From this solve's multipliers, the cost raised in stages.
                            let solved = self.strict.solve_dearer(
                                p,
                                &out.multiplier,
                                c * RESOLVE_COST_FACTOR,
                                RESOLVE_COST_FACTOR,
                                &mut self.scratch,
                            );
                            if solved && matches!(self.scratch.status, Status::Solved) {
                                out.assign(&self.scratch);
                            }
                        }
                    }
                }
                if matches!(out.status, Status::MaxIterations | Status::NumericalError) {
                    let c = self.clarabel.get_or_insert_with(|| {
                        ClarabelSolver::new(p.n_dof(), p.n_muscles(), p.reserve_cost.is_some())
                    });
                    c.solve(p, out);
                    if !matches!(out.status, Status::NumericalError) {
                        out.status = Status::FellBack;
                    }
                    // The fast solver's multipliers are not this frame's: start it cold next.
                    self.fast.reset();
                }
            }
            (SolverKind::Clarabel, None) => {
                let c = self.clarabel.get_or_insert_with(|| {
                    ClarabelSolver::new(p.n_dof(), p.n_muscles(), p.reserve_cost.is_some())
                });
                c.solve(p, out);
                if out.reserve.amax() > 0.0 && out.status.is_solved() {
                    // As for the fast solver: where the muscles can make the torques, the
                    // answer without reserves replaces the trade-off's.
                    // A solver made without reserves solves the problem without them.
                    let (c, exact) = self.clarabel_exact.get_or_insert_with(|| {
                        (
                            ClarabelSolver::new(p.n_dof(), p.n_muscles(), false),
                            StaticSolution::zeros(p.n_dof(), p.n_muscles()),
                        )
                    });
                    c.solve(p, exact);
                    if matches!(exact.status, Status::Solved) {
                        out.assign(exact);
                    } else if let Some(cost) = p.reserve_cost {
                        // As for the fast solver: a frame that needs less reserve than counts
                        // (proven by this solve's multipliers) is solved again with reserves
                        // RESOLVE_COST_FACTOR times dearer, so both solvers answer the same
                        // problem on it.
                        let needed = self.exact.reserve_lower_bound(p, &out.multiplier);
                        if out.reserve.amax() < EXACT_RESOLVE_BELOW && needed <= RESERVE_THRESHOLD {
                            let c = self.clarabel.as_mut().expect("built above");
                            c.solve_with_reserve_cost(p, Some(cost * RESOLVE_COST_FACTOR), exact);
                            if matches!(exact.status, Status::Solved) {
                                out.assign(exact);
                            }
                        }
                    }
                }
            }
        }
        zero_if_not_finite(out);
    }
}

/// Never lets a failed solve put NaN into results: zero forces, and a status that says so.
fn zero_if_not_finite(out: &mut StaticSolution) {
    if out
        .force
        .iter()
        .chain(out.reserve.iter())
        .any(|x| !x.is_finite())
    {
        out.force.fill(0.0);
        out.reserve.fill(0.0);
        out.status = Status::NumericalError;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// Two muscles on one DoF, arms +1 and -1 cm (a flexor and an extensor), Fmax 100 N.
    fn antagonists(tau: f64) -> StaticProblem {
        StaticProblem::paper(
            DMatrix::from_row_slice(1, 2, &[0.01, -0.01]),
            DVector::from_element(1, tau),
            DVector::from_element(2, 100.0),
        )
        .unwrap()
    }

    #[test]
    fn every_solver_gives_the_closed_form_and_a_reachable_frame_keeps_no_reserve() {
        // tau = 0.5 N m: the flexor alone, F = 50 N; the extensor stays at 0.
        for kind in [SolverKind::Fast, SolverKind::Clarabel] {
            for criterion in [Criterion::Quadratic, Criterion::Cubic] {
                let mut stage = StaticStage::new(1, 2, kind, criterion);
                let mut p = antagonists(0.5);
                p.reserve_cost = Some(1e6);
                let mut out = StaticSolution::zeros(1, 2);
                stage.solve(&p, &mut out);
                // The cost trade-off leaves r = lambda / 2c: 5e-7 N m for the quadratic
                // criterion (lambda = 2 F / (Fmax^2 r_flexor) = 1), far below the threshold
                // at which a frame counts as needing reserves; the forces move by as little.
                assert!(
                    (out.force[0] - 50.0).abs() < 1e-3 && out.force[1].abs() < 1e-4,
                    "{kind:?} {criterion:?}: {:?}",
                    out.force
                );
                assert!(
                    out.reserve[0].abs() < 1e-2 * crate::RESERVE_THRESHOLD,
                    "{kind:?} {criterion:?}: {:?}",
                    out.reserve
                );
                assert!(
                    matches!(out.status, Status::Solved | Status::FellBack),
                    "{kind:?} {criterion:?}: {:?}",
                    out.status
                );
            }
        }
    }

    #[test]
    fn a_torque_beyond_the_muscles_is_met_by_a_reserve_that_says_so() {
        // 1.5 N m against a 1 N m capacity: the flexor at Fmax, 0.5 N m of reserve.
        let mut stage = StaticStage::new(1, 2, SolverKind::Fast, Criterion::Quadratic);
        let mut p = antagonists(1.5);
        p.reserve_cost = Some(1e6);
        let mut out = StaticSolution::zeros(1, 2);
        stage.solve(&p, &mut out);
        assert!((out.force[0] - 100.0).abs() < 1e-6, "{:?}", out.force);
        assert!((out.reserve[0] - 0.5).abs() < 1e-6, "{:?}", out.reserve);
        assert!(matches!(
            out.status,
            Status::SolvedWithReserves { dof: 0, .. }
        ));
    }
}
