//! The cubic and min/max criteria: the interior-point solver against closed forms, the KKT
//! conditions, clarabel (power cones, and the LP for min/max), and the dual solver where the
//! criterion is the paper's; and statuses on hard frames.

use manus_optim::{
    clarabel_solve_criterion, criterion_value, Criterion, DualSolver, InteriorSolver,
    StaticProblem, StaticSolution, Status, MINMAX_REGULARISER,
};
use nalgebra::{DMatrix, DVector};

mod support;

/// The solvers.rs random problem (feasible by construction).
fn random_problem(seed: u64, n_dof: usize, n_muscles: usize) -> StaticProblem {
    support::random_problem(seed, n_dof, n_muscles).0
}

fn interior(p: &StaticProblem, c: Criterion) -> StaticSolution {
    let mut out = StaticSolution::zeros(p.n_dof(), p.n_muscles());
    InteriorSolver::new(p.n_dof(), p.n_muscles(), c).solve(p, &mut out);
    out
}

fn clarabel(p: &StaticProblem, c: Criterion) -> StaticSolution {
    let mut out = StaticSolution::zeros(p.n_dof(), p.n_muscles());
    clarabel_solve_criterion(p, c, &mut out);
    out
}

/// Cubic stationarity in gradient units (cost per unit of F / Fmax): for a muscle strictly
/// inside its bounds 3 w x^2 = Fmax (R^T lambda), at the lower bound Fmax (R^T lambda) <= 0
/// side of it, at the upper >= 0; the largest violation. (In force units the condition is
/// ill-conditioned near F = 0, where the cubic is flat: a gradient error d gives a force error
/// of Fmax sqrt(d Fmax / 3 w).)
fn cubic_stationarity(p: &StaticProblem, s: &StaticSolution) -> f64 {
    let g = p.moment_arm.transpose() * &s.multiplier;
    (0..p.n_muscles())
        .map(|i| {
            let x = s.force[i] / p.force_scale[i];
            let (lo, up) = (
                p.lower[i].max(0.0) / p.force_scale[i],
                p.upper[i] / p.force_scale[i],
            );
            let grad = 3.0 * p.weight[i] * x * x - p.force_scale[i] * g[i];
            if x <= lo + 1e-9 {
                grad.min(0.0).abs().min(grad.abs())
            } else if x >= up - 1e-9 {
                grad.max(0.0).min(grad.abs())
            } else {
                grad.abs()
            }
        })
        .fold(0.0, f64::max)
}

const SEEDS: u64 = 40;

/// The interior-point method on the paper's criterion equals the dual solver (1e-6 of Fmax):
/// the same problem by two unrelated methods.
#[test]
fn interior_point_on_the_quadratic_criterion_equals_the_dual_solver() {
    for seed in 0..SEEDS {
        let p = random_problem(seed, 2 + (seed as usize % 23), 30 + (seed as usize % 9));
        let a = interior(&p, Criterion::Quadratic);
        let mut b = StaticSolution::zeros(p.n_dof(), p.n_muscles());
        DualSolver::new(p.n_dof(), p.n_muscles()).solve(&p, &mut b);
        assert_eq!(a.status, Status::Solved, "seed {seed}");
        let diff = (&a.force - &b.force).amax();
        let (ka, kb) = (
            p.kkt_residual(&a.force, &a.multiplier),
            p.kkt_residual(&b.force, &b.multiplier),
        );
        assert!(
            diff <= 1e-6 * p.force_scale.amax(),
            "seed {seed}: {diff} kkt interior {ka:?} dual {kb:?} its {}",
            a.iterations
        );
    }
}

/// One joint, two muscles, no active bound: 3 w x_i^2 = Fmax_i r_i lambda, so
/// x_i = sqrt(Fmax_i r_i lambda / 3) and r . F = tau fixes lambda (closed form).
#[test]
fn cubic_matches_the_closed_form_of_one_joint() {
    let (r1, r2, f1, f2, tau) = (0.02, 0.01, 100.0, 300.0, 0.5);
    let p = StaticProblem::paper(
        DMatrix::from_row_slice(1, 2, &[r1, r2]),
        DVector::from_vec(vec![tau]),
        DVector::from_vec(vec![f1, f2]),
    )
    .unwrap();
    // tau = sum r_i F_i = sqrt(lambda / 3) (r1 f1^1.5 r1^0.5 + r2 f2^1.5 r2^0.5)
    let k = r1 * f1 * (f1 * r1).sqrt() + r2 * f2 * (f2 * r2).sqrt();
    let lambda = 3.0 * (tau / k).powi(2);
    let exact = [
        f1 * (f1 * r1 * lambda / 3.0).sqrt(),
        f2 * (f2 * r2 * lambda / 3.0).sqrt(),
    ];
    let s = interior(&p, Criterion::Cubic);
    assert_eq!(s.status, Status::Solved);
    for (f, e) in s.force.iter().zip(exact) {
        assert!((f - e).abs() < 1e-8, "{f} vs {e}");
    }
    assert!((s.multiplier[0] - lambda).abs() < 1e-8 * lambda);
}

/// Cubic on random problems: exact equalities, bounds, the cubic KKT conditions, and the same
/// objective as clarabel's power-cone formulation (1e-7 relative) and forces (1e-4 of Fmax:
/// near F = 0 the cubic is so flat that both solvers' tolerances leave a muscle's force
/// determined only to ~Fmax sqrt(1e-10), seed 112: 2.9e-3 N of 791 N).
#[test]
fn cubic_is_exact_and_agrees_with_clarabel() {
    for seed in 100..100 + SEEDS {
        let p = random_problem(seed, 2 + (seed as usize % 23), 30 + (seed as usize % 9));
        let a = interior(&p, Criterion::Cubic);
        let b = clarabel(&p, Criterion::Cubic);
        assert_eq!(a.status, Status::Solved, "seed {seed}");
        assert_eq!(b.status, Status::Solved, "seed {seed}");
        let scale = p.torque.amax().max(1.0);
        assert!(
            a.torque_residual <= 1e-8 * scale,
            "seed {seed}: {}",
            a.torque_residual
        );
        let st = cubic_stationarity(&p, &a);
        assert!(
            st <= 1e-8,
            "seed {seed}: stationarity {st}, its {}",
            a.iterations
        );
        for i in 0..p.n_muscles() {
            assert!(a.force[i] >= 0.0 && a.force[i] <= p.upper[i]);
        }
        let (ja, jb) = (
            criterion_value(&p, Criterion::Cubic, &a.force),
            criterion_value(&p, Criterion::Cubic, &b.force),
        );
        assert!(
            (ja - jb).abs() <= 1e-7 * jb.max(1e-9),
            "seed {seed}: {ja} vs {jb}"
        );
        let diff = (&a.force - &b.force).amax();
        assert!(diff <= 1e-4 * p.force_scale.amax(), "seed {seed}: {diff}");
    }
}

/// Min/max on random problems: the largest ratio equals the LP optimum t* (clarabel, no
/// regulariser) to within the regulariser's bound eps sum w_i, and the forces agree with
/// clarabel's regularised problem.
#[test]
fn minmax_reaches_the_lp_optimum_and_agrees_with_clarabel() {
    for seed in 200..200 + SEEDS {
        let p = random_problem(seed, 2 + (seed as usize % 23), 30 + (seed as usize % 9));
        let a = interior(&p, Criterion::MinMax);
        let b = clarabel(&p, Criterion::MinMax);
        assert_eq!(a.status, Status::Solved, "seed {seed}");
        let scale = p.torque.amax().max(1.0);
        assert!(
            a.torque_residual <= 1e-8 * scale,
            "seed {seed}: {}",
            a.torque_residual
        );
        let ta = criterion_value(&p, Criterion::MinMax, &a.force);
        let tb = criterion_value(&p, Criterion::MinMax, &b.force);
        // Against the LP optimum t*: the regulariser can only raise t, by at most eps sum w
        // (upper side: clarabel's t agrees); the lower side is checked by feasibility below.
        let bound = MINMAX_REGULARISER * p.weight.sum();
        assert!((ta - tb).abs() <= 1e-7 + bound, "seed {seed}: {ta} vs {tb}");
        // The regularised objectives agree; the forces need not to a tight tolerance: with
        // eps = 1e-6 the regulariser's curvature is so small that a 1e-10 objective tolerance
        // leaves the forces determined only to ~sqrt(1e-10 / 1e-6) = 1e-2 of Fmax.
        let reg = |s: &StaticSolution| {
            criterion_value(&p, Criterion::MinMax, &s.force)
                + MINMAX_REGULARISER * criterion_value(&p, Criterion::Quadratic, &s.force)
        };
        assert!(
            (reg(&a) - reg(&b)).abs() <= 1e-8,
            "seed {seed}: {} vs {}",
            reg(&a),
            reg(&b)
        );
        // Lower bound: capping every ratio at ta - 2 bound makes the torques infeasible.
        let mut capped = p.clone();
        for i in 0..p.n_muscles() {
            capped.upper[i] = ((ta - 2.0 * bound - 1e-6).max(0.0)) * p.force_scale[i];
        }
        let c = interior(&capped, Criterion::Quadratic);
        assert!(
            matches!(c.status, Status::Infeasible { .. }),
            "seed {seed}: {:?}",
            c.status
        );
    }
}

/// Hard frames: no muscle on a DoF, a zero-capacity muscle, an unreachable torque with and
/// without reserves: every criterion returns a status and finite forces.
#[test]
fn hard_frames_return_a_status_never_nan() {
    for criterion in [Criterion::Quadratic, Criterion::Cubic, Criterion::MinMax] {
        let mut p = random_problem(7, 6, 20);
        // DoF 0: no muscle crosses it, and it needs torque.
        for i in 0..20 {
            p.moment_arm[(0, i)] = 0.0;
        }
        p.torque[0] = 0.3;
        // Muscle 3: zero capacity.
        p.upper[3] = 0.0;
        let s = interior(&p, criterion);
        assert!(
            matches!(s.status, Status::Infeasible { dof: 0, .. }),
            "{criterion:?}: {:?}",
            s.status
        );
        assert!(s.force.iter().all(|f| f.is_finite()));
        let with = interior(&p.clone().with_reserves(1e6), criterion);
        assert!(
            matches!(with.status, Status::SolvedWithReserves { dof: 0, .. }),
            "{criterion:?}: {:?}",
            with.status
        );
        assert!((with.reserve[0] - 0.3).abs() < 1e-5, "{}", with.reserve[0]);
        assert_eq!(with.force[3], 0.0);
    }
}
