//! The paper's claim (section 4): the activation/strain problem, solved with Lagrange
//! multipliers and a damped Newton method on the muscle variables, gives the static
//! optimisation's forces when the bounds are the same. Checked on hand38's open-close frames
//! in both strain modes, from a cold start, on the torque the muscles make in the default run
//! (inverse dynamics less the passive moments and the stops' reactions).

use manus::anatomy::default_model;
use manus::input::motions::{self, TableOptions};
use manus::muscle::MuscleConstants;
use manus::optim::{
    ActivationProblem, DualSolver, LagrangeNewton, StaticProblem, StaticSolution, StrainMode,
    DEFAULT_RESERVE_COST,
};
use manus::sim::simulate::{BoundsMode, SimConfig, Simulator};
use nalgebra::DVector;

#[test]
fn lagrange_newton_reproduces_the_static_forces_in_both_strain_modes() {
    let model = default_model();
    let c = MuscleConstants::PAPER;
    let params = manus::sim::muscle_params(&model);
    let t = motions::load("open-close", &model, TableOptions::default()).unwrap();
    let mut sim = Simulator::new(
        model.clone(),
        SimConfig {
            bounds: BoundsMode::Muscle,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let trial = sim.run(&t).unwrap();
    let (m, n) = (model.n_dof(), model.n_muscles());
    let f_max = DVector::from_column_slice(model.muscle_f_max());
    let (mut checked, mut skipped) = (0, 0);
    for frame in trial.frames.iter().step_by(10) {
        // The claim needs F(a) continuous on [0, 1] for every muscle: the active curve is cut
        // off outside eps in [-0.5, 0.5] (paper eq. 5), and a muscle whose strain crosses
        // that edge as a varies (l0 depends on a, eq. 6) has a jump and a flat part in F(a),
        // where a Newton method on a stalls (seen at t = 1.0: FDP3, eps = -0.505 at a = 0). The
        // simulator's path (static forces, then each activation by a bracketed inverse) has no
        // such trap; those frames are skipped here and counted.
        let continuous = params.iter().enumerate().all(|(i, par)| {
            let e0 = par.state(0.0, frame.length[i], &c).strain;
            let e1 = par.state(1.0, frame.length[i], &c).strain;
            e0 >= c.strain_min && e1 <= c.strain_max
        });
        if !continuous {
            skipped += 1;
            continue;
        }
        checked += 1;
        // What the muscles (and reserves) must make: the torque less the passive moments and
        // the stops' reactions of the simulator's solve.
        let tau = DVector::from_iterator(
            m,
            (0..m).map(|j| frame.torque[j] - frame.passive_torque[j] - frame.stop_torque[j]),
        );
        for mode in [StrainMode::Kinematic, StrainMode::Free] {
            // The static problem with the bounds the mode's variables imply.
            let mut p = StaticProblem::paper(frame.moment_arm.clone(), tau.clone(), f_max.clone())
                .unwrap()
                .with_reserves(DEFAULT_RESERVE_COST);
            for (i, par) in params.iter().enumerate() {
                let (lo, hi) = match mode {
                    StrainMode::Kinematic => {
                        let (lo, hi) = par.capacity(frame.length[i], &c);
                        (lo, hi.max(lo))
                    }
                    StrainMode::Free => (
                        0.0,
                        LagrangeNewton::free_force_ceiling(par, frame.length[i], &c),
                    ),
                };
                p.lower[i] = lo;
                p.upper[i] = hi;
            }
            let mut so = StaticSolution::zeros(m, n);
            DualSolver::new(m, n).solve(&p, &mut so);
            let mut ln = LagrangeNewton::new(m, n, mode);
            match mode {
                // Cold: every activation 0.5, multipliers 0.
                StrainMode::Kinematic => ln.start(&vec![0.5; n], &vec![0.0; n], &DVector::zeros(m)),
                // From the static solution, as the paper does: each force's activation at the
                // kinematic strain where the muscle can produce it there (a = 0 or 1 and the
                // kinematic strain where it cannot), and the static multipliers.
                StrainMode::Free => {
                    let mut a = vec![0.0; n];
                    let mut e = vec![0.0; n];
                    for (i, par) in params.iter().enumerate() {
                        let (status, state) =
                            par.activation_state_for(so.force[i], frame.length[i], &c);
                        a[i] = status.closest_activation();
                        e[i] = state.strain.clamp(c.strain_min, c.strain_max);
                    }
                    ln.start(&a, &e, &so.multiplier);
                }
            }
            let report = ln.solve(&ActivationProblem {
                params: &params,
                lengths: &frame.length,
                moment_arm: &frame.moment_arm,
                torque: &tau,
                reserve_cost: Some(DEFAULT_RESERVE_COST),
                constants: &c,
            });
            let worst = (0..n)
                .map(|i| (ln.force[i] - so.force[i]).abs() / f_max[i])
                .fold(0.0, f64::max);
            eprintln!(
                "{mode:?} t = {:.2}: {report:?}, worst |F - F_so| / Fmax = {worst:e}",
                frame.time
            );
            assert!(report.converged, "{mode:?} t = {}: {report:?}", frame.time);
            assert!(worst <= 1e-6, "{mode:?} t = {}: {worst:e}", frame.time);
        }
    }
    eprintln!("{checked} frames checked, {skipped} skipped (a strain crossing +-0.5 with a)");
    assert!(checked >= 8, "{checked} checked, {skipped} skipped");
}
