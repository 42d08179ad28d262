//! The reserve diagnosis on random hand-sized problems: reachable torques have no gap, and for
//! torques pushed out of reach the certificate is a true lower bound that the solvers' reserve
//! torques respect (the fast solver's are the smallest possible, to the reserve cost's
//! accuracy).

use manus_optim::{
    certificate_bound, reach, DualSolver, ReachCause, StaticSolution, DEFAULT_RESERVE_COST,
    RESERVE_THRESHOLD,
};
use nalgebra::DVector;
use proptest::prelude::*;

mod support;
use support::{random_problem, Rng};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x7265_6163),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// tau = R F* with F* inside the bounds: the gap is below 1e-9 N m (clarabel's tolerance on
    /// torques of about 1 N m), so the cause is `Reachable` and no certificate is positive.
    #[test]
    fn reachable_torques_have_no_gap(seed in any::<u64>(), n_dof in 2usize..25, extra in 2usize..16) {
        let (p, _) = random_problem(seed, n_dof, n_dof + extra);
        let r = reach(&p).unwrap();
        prop_assert!(r.distance <= 1e-9 * (1.0 + p.torque.norm()), "{r:?}");
        prop_assert_eq!(r.cause(RESERVE_THRESHOLD), ReachCause::Reachable);
        prop_assert!(r.certified_bound <= 1e-9);
    }

    /// tau pushed along a random direction by up to 1.5 times the muscles' summed capacity
    /// (some frames stay reachable, most do not): a positive certificate exactly when there is
    /// a gap, never above the distance; the fast solver's reserve torque is at least the
    /// certified bound and within 1e-6 of the distance (reserve cost 1e6: the muscles not at a
    /// bound move the reserve off the projection by O(n / c) in the margin; measured 1e-11).
    #[test]
    fn unreachable_torques_get_a_true_lower_bound(seed in any::<u64>(), n_dof in 2usize..25) {
        let (mut p, _) = random_problem(seed, n_dof, n_dof + 6);
        let mut rng = Rng(seed ^ 0x5eed);
        let capacity: f64 = (0..p.n_muscles())
            .map(|i| p.moment_arm.column(i).norm() * p.force_scale[i])
            .sum();
        let dir = DVector::from_fn(n_dof, |_, _| rng.range(-1.0, 1.0)).normalize();
        p.torque += dir * capacity * rng.range(0.0, 1.5);
        let r = reach(&p).unwrap();
        let gap = r.distance > 1e-6;
        prop_assert_eq!(r.certified_bound > 0.0, gap, "{:?}", r);
        prop_assert!(r.certified_bound <= r.distance * (1.0 + 1e-9) + 1e-12, "{r:?}");
        prop_assert!(r.distance_unbounded <= r.distance);
        if gap {
            prop_assert!((r.direction.norm() - 1.0).abs() < 1e-12);
        }
        // The certified bound is the margin of the direction, recomputed here.
        prop_assert_eq!(certificate_bound(&p, &r.direction), r.certified_bound);

        let with = p.clone().with_reserves(DEFAULT_RESERVE_COST);
        let mut s = StaticSolution::zeros(p.n_dof(), p.n_muscles());
        DualSolver::new(p.n_dof(), p.n_muscles()).solve(&with, &mut s);
        let used = s.reserve.norm();
        // R F + r = tau holds to the solver's residual, which can only lower the bound it meets.
        prop_assert!(used >= r.certified_bound - s.torque_residual * (n_dof as f64).sqrt() - 1e-12,
            "used {used:e} < bound {:e}", r.certified_bound);
        if gap {
            prop_assert!(used <= r.distance * (1.0 + 1e-6) + 1e-6, "used {used:e} vs gap {:e}", r.distance);
        } else {
            // Reachable: only the reserves' leak r = lambda / (2 c), below the threshold.
            prop_assert_eq!(s.status, manus_optim::Status::Solved);
        }
    }
}

/// Only the direction matters for the geometry cause: a flexor-only joint asked to extend is
/// a geometry gap whatever the muscles' strength; asked to flex beyond capacity, a capacity gap.
#[test]
fn geometry_and_capacity_are_told_apart_on_a_random_problem() {
    let (mut p, _) = random_problem(11, 6, 12);
    // Make DoF 0 flexor-only.
    for i in 0..p.n_muscles() {
        p.moment_arm[(0, i)] = p.moment_arm[(0, i)].abs();
    }
    let capacity: f64 = (0..p.n_muscles())
        .map(|i| p.moment_arm[(0, i)] * p.force_scale[i])
        .sum();
    let mut flex = p.clone();
    flex.torque[0] = capacity + 1.0;
    let r = reach(&flex).unwrap();
    assert_eq!(r.cause(RESERVE_THRESHOLD), ReachCause::Capacity, "{r:?}");
    assert!(r.certified_bound > 0.5, "{r:?}");
    let mut extend = p.clone();
    extend.torque[0] = -0.5;
    let r = reach(&extend).unwrap();
    assert_eq!(r.cause(RESERVE_THRESHOLD), ReachCause::Geometry, "{r:?}");
    assert!(r.distance_unbounded > 0.4, "{r:?}");
}
