//! The fast dual solver and the clarabel reference on random hand-sized problems: exact
//! equalities, bounds, KKT conditions, agreement, and statuses on hard frames.

use manus_optim::{
    ClarabelSolver, DualSolver, StaticProblem, StaticSolution, Status, DEFAULT_RESERVE_COST,
};
use nalgebra::DVector;
use proptest::prelude::*;

mod support;
use support::random_problem;

fn solve_both(p: &StaticProblem) -> (StaticSolution, StaticSolution) {
    let (m, n) = (p.n_dof(), p.n_muscles());
    let (mut a, mut b) = (StaticSolution::zeros(m, n), StaticSolution::zeros(m, n));
    DualSolver::new(m, n).solve(p, &mut a);
    ClarabelSolver::new(m, n, p.reserve_cost.is_some()).solve(p, &mut b);
    (a, b)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 96,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6f7074),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// Feasible problems: both solve; R F = tau to 1e-8 relative; bounds to 1e-12; the fast
    /// solution satisfies the KKT conditions; the two agree to 1e-6 of Fmax.
    #[test]
    fn feasible_problems_are_solved_exactly_and_alike(seed in any::<u64>(), n_dof in 2usize..25, extra in 2usize..16) {
        let (p, _) = random_problem(seed, n_dof, n_dof + extra);
        let (fast, reference) = solve_both(&p);
        prop_assert_eq!(fast.status, Status::Solved);
        prop_assert_eq!(reference.status, Status::Solved);
        let scale = p.torque.amax().max(1.0);
        prop_assert!(fast.torque_residual <= 1e-8 * scale, "{}", fast.torque_residual);
        let kkt = p.kkt_residual(&fast.force, &fast.multiplier);
        prop_assert!(kkt.bounds <= 1e-12 * p.force_scale.amax());
        prop_assert!(kkt.stationarity <= 1e-6 * p.force_scale.amax(), "{kkt:?}");
        // clarabel is an interior-point method: where its own KKT stationarity residual
        // exceeds 1e-6 of Fmax (seed 1020241999563419888: 2.1e-4 N, while the fast solution's is
        // 0 and its objective lower), the forces may differ by that much.
        let reference_kkt = p.kkt_residual(&reference.force, &reference.multiplier);
        // (Objectives agree to the equality tolerances: R F = tau holds to 1e-8 relative.)
        let (of, oc) = (p.objective(&fast.force), p.objective(&reference.force));
        prop_assert!(of <= oc * (1.0 + 1e-8) + 1e-12, "objective fast {of:e} vs clarabel {oc:e}");
        for i in 0..p.n_muscles() {
            let allowed = 1e-6 * p.force_scale[i] + reference_kkt.stationarity;
            prop_assert!((fast.force[i] - reference.force[i]).abs() <= allowed,
                "muscle {i}: fast {} vs clarabel {}", fast.force[i], reference.force[i]);
        }
        // The optimum is no worse than the forces the torques came from.
        prop_assert!(p.objective(&fast.force) <= p.objective(&random_problem(seed, n_dof, n_dof + extra).1) + 1e-9);
    }

    /// Torques beyond what the muscles can make: with reserves both solve and say which DoF
    /// needed them; without reserves the frame is reported infeasible with the residual.
    #[test]
    fn infeasible_torques_use_reserves_and_say_so(seed in any::<u64>(), n_dof in 2usize..25) {
        let (mut p, _) = random_problem(seed, n_dof, n_dof + 6);
        let j = (seed % n_dof as u64) as usize;
        // More than every muscle at full force could give about DoF j.
        let capacity: f64 = (0..p.n_muscles()).map(|i| p.moment_arm[(j, i)].abs() * p.force_scale[i]).sum();
        p.torque[j] += 2.0 * capacity + 1.0;
        let with = p.clone().with_reserves(DEFAULT_RESERVE_COST);
        let (fast, reference) = solve_both(&with);
        prop_assert!(matches!(fast.status, Status::SolvedWithReserves { dof, .. } if dof == j), "{:?}", fast.status);
        let kkt = with.kkt_residual_with_reserve(&fast.force, &fast.reserve, &fast.multiplier);
        // With the reserve cost carrying a large torque, lambda = 2 c r is large and R F + r = tau
        // resolves only to its rounding floor, 64 eps |lambda| max_i k_i |R_i|^2 (fast.rs): forces
        // k_i R_i^T lambda carry an error eps |R_i| |lambda| k_i each. Usually about 1e-5 of the
        // torque; up to 4.6e-4 (seed 16894920667558954893).
        let stiffest = (0..with.n_muscles())
            .map(|i| with.force_scale[i].powi(2) / (2.0 * with.weight[i]) * with.moment_arm.column(i).norm_squared())
            .fold(0.0, f64::max);
        let floor = 64.0 * f64::EPSILON * fast.multiplier.amax() * stiffest;
        prop_assert!(kkt.bounds <= 1e-12 * with.force_scale.amax(), "{kkt:?}");
        prop_assert!(kkt.torque <= (1e-5 * (1.0 + with.torque.amax())).max(floor), "{kkt:?} floor {floor:e}");
        // clarabel may stop short on these badly scaled frames (an expensive reserve
        // carrying a large torque); where it solves, it agrees.
        match reference.status {
            Status::SolvedWithReserves { dof, .. } => {
                prop_assert_eq!(dof, j);
                prop_assert!((fast.reserve[j] - reference.reserve[j]).abs() <= 1e-4 * (1.0 + fast.reserve[j].abs()));
            }
            other => prop_assert!(matches!(other, Status::NumericalError | Status::MaxIterations), "{other:?}"),
        }
        prop_assert!(reference.force.iter().all(|f| f.is_finite()));
        let (fast, reference) = solve_both(&p);
        for s in [&fast, &reference] {
            // clarabel detects the infeasibility but, as above, may fail to measure it.
            if matches!(s.status, Status::NumericalError | Status::MaxIterations) && std::ptr::eq(s, &reference) {
                continue;
            }
            prop_assert!(matches!(s.status, Status::Infeasible { dof, .. } if dof == j), "{:?}", s.status);
            // The torque asked exceeds what the muscles can give about DoF j by at least 1 N m.
            prop_assert!(s.torque_residual > 0.999 && s.torque_residual.is_finite(), "{} {:?}", s.torque_residual, s.status);
        }
    }
}

#[test]
fn hard_frames_return_a_status_never_nan() {
    let (m, n) = (6, 10);
    let (base, _) = random_problem(7, m, n);
    let mut cases: Vec<(&str, StaticProblem)> = Vec::new();
    // Rank-deficient R: two equal rows (and equal torques, so still feasible).
    let mut p = base.clone();
    for i in 0..n {
        p.moment_arm[(1, i)] = p.moment_arm[(0, i)];
    }
    p.torque = &p.moment_arm * DVector::from_fn(n, |i, _| 0.3 * p.force_scale[i]);
    cases.push(("rank-deficient R", p));
    // A DoF no muscle crosses, with zero torque (feasible) and with torque (infeasible).
    let mut p = base.clone();
    for i in 0..n {
        p.moment_arm[(2, i)] = 0.0;
    }
    p.torque = &p.moment_arm * DVector::from_fn(n, |i, _| 0.2 * p.force_scale[i]);
    cases.push(("uncrossed DoF, no torque", p.clone()));
    p.torque[2] = 1.0;
    cases.push(("uncrossed DoF, torque", p));
    // A muscle with zero capacity (the torques made without it, so still feasible).
    let mut p = base.clone();
    p.upper[3] = 0.0;
    p.torque = &p.moment_arm
        * DVector::from_fn(n, |i, _| if i == 3 { 0.0 } else { 0.3 * p.force_scale[i] });
    cases.push(("zero-capacity muscle", p));
    for (what, p) in &cases {
        for reserves in [false, true] {
            let p = if reserves {
                p.clone().with_reserves(DEFAULT_RESERVE_COST)
            } else {
                p.clone()
            };
            let (fast, reference) = solve_both(&p);
            for (who, s) in [("fast", &fast), ("clarabel", &reference)] {
                assert!(
                    s.force
                        .iter()
                        .chain(s.multiplier.iter())
                        .chain(s.reserve.iter())
                        .all(|v| v.is_finite()),
                    "{what} {who}: {s:?}"
                );
                assert!(s.torque_residual.is_finite(), "{what} {who}");
                if *what == "uncrossed DoF, torque" {
                    let expected = if reserves {
                        matches!(s.status, Status::SolvedWithReserves { dof: 2, .. })
                    } else {
                        matches!(s.status, Status::Infeasible { dof: 2, .. })
                    };
                    assert!(expected, "{what} {who} reserves {reserves}: {:?}", s.status);
                } else {
                    assert!(
                        matches!(s.status, Status::Solved),
                        "{what} {who} reserves {reserves}: {:?}",
                        s.status
                    );
                }
            }
        }
    }
}

/// Warm starts across frames whose torques jump (the worst case for a warm start) give the
/// same answers as cold solves.
#[test]
fn warm_starts_survive_torque_jumps() {
    let (m, n) = (24, 38);
    let mut warm = DualSolver::new(m, n);
    let mut cold = DualSolver::new(m, n);
    let (mut a, mut b) = (StaticSolution::zeros(m, n), StaticSolution::zeros(m, n));
    for k in 0..40 {
        let (p, _) = random_problem(
            1000 + (k % 3) as u64 * 77 + if k % 2 == 0 { 0 } else { 5 },
            m,
            n,
        );
        warm.solve(&p, &mut a);
        cold.reset();
        cold.solve(&p, &mut b);
        assert_eq!(a.status, Status::Solved, "frame {k}");
        assert!(
            (&a.force - &b.force).amax() <= 1e-6 * p.force_scale.amax(),
            "frame {k}"
        );
    }
}
