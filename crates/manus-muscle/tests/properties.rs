//! Identities of the muscle model: analytic derivatives against finite differences, inverse
//! against forward, monotonicity in activation, and the statuses outside the capacity.

use manus_muscle::{
    active_force_length, optimal_fiber_length_at, passive_force_length, InverseStatus,
    MuscleConstants, MuscleParams,
};
use proptest::prelude::*;

const C: MuscleConstants = MuscleConstants::PAPER;

fn params() -> impl Strategy<Value = MuscleParams> {
    (
        10.0f64..1000.0,
        0.01f64..0.2,
        0.01f64..0.3,
        prop_oneof![Just(0.0), 0.0f64..0.4],
        prop_oneof![Just(1.0), 0.2f64..1.0],
    )
        .prop_map(|(f_max, l0, lts, pennation, ia)| MuscleParams {
            f_max,
            optimal_fiber_length: l0,
            tendon_slack_length: lts,
            pennation,
            ia,
        })
}

/// The musculotendon length at which the fibre strain is `strain` at activation `a`.
fn length_for_strain(p: &MuscleParams, a: f64, strain: f64) -> f64 {
    let l = (1.0 + strain) * optimal_fiber_length_at(p.optimal_fiber_length, a, &C);
    let h = p.optimal_fiber_length * p.pennation.sin();
    p.tendon_slack_length + (l * l - h * h).sqrt()
}

/// Strains away from the kinks (0: passive clamp) and jumps (+-0.5: operating range), where
/// central differences of step 1e-6 see a smooth function.
fn smooth_strain() -> impl Strategy<Value = f64> {
    prop_oneof![-0.48f64..-0.01, 0.01f64..0.48]
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 512,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d75736c65),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// Tensioning inverts the forward geometry: with the tendon slack length it returns, the
    /// strain at full activation at that length is the one asked for (to rounding: lengths of
    /// ~0.5 m carry 1e-16 m relative error, divided by l0 >= 1e-2 m).
    #[test]
    fn tendon_slack_for_strain_inverts_the_strain(p in params(), strain in -0.9f64..0.9, extra in 0.01f64..0.4) {
        // A musculotendon length with room for the fibre at this strain and a tendon.
        let l = p.optimal_fiber_length * (1.0 + strain);
        let h = p.optimal_fiber_length * p.pennation.sin();
        prop_assume!(l > h * 1.001);
        let l_mt = (l * l - h * h).sqrt() + extra;
        let lts = p.tendon_slack_for_strain(l_mt, strain).expect("room for a tendon");
        prop_assert!((lts - extra).abs() < 1e-12);
        let tensioned = MuscleParams { tendon_slack_length: lts, ..p };
        let got = tensioned.state(1.0, l_mt, &C).strain;
        prop_assert!((got - strain).abs() < 1e-12, "strain {got} asked {strain}");
        // No positive tendon fits when the path is shorter than the fibre.
        prop_assert!(p.tendon_slack_for_strain(0.5 * (l * l - h * h).sqrt(), strain).is_none());
    }

    /// dF/da (at fixed L_MT), dF/dL_MT (at fixed a) and dF/deps (at fixed a) against central
    /// differences. Relative tolerance 1e-6 of F_max: the step is 1e-6 in a and eps (1e-9 m in
    /// L_MT), so truncation is O(h^2 F''') ~ 1e-11 F_max and rounding O(eps_mach F / h) ~ 1e-10.
    #[test]
    fn derivatives_equal_central_differences(p in params(), a in 0.0f64..1.0, strain in smooth_strain()) {
        let l_mt = length_for_strain(&p, a, strain);
        let s = p.state(a, l_mt, &C);
        let tol = 1e-6 * p.f_max;
        let ha = 1e-6;
        let fd_a = (p.state(a + ha, l_mt, &C).force - p.state(a - ha, l_mt, &C).force) / (2.0 * ha);
        prop_assert!((s.d_force_d_activation - fd_a).abs() < tol, "dF/da {} vs {fd_a}", s.d_force_d_activation);
        let hl = 1e-9;
        let fd_l = (p.state(a, l_mt + hl, &C).force - p.state(a, l_mt - hl, &C).force) / (2.0 * hl);
        prop_assert!((s.d_force_d_length - fd_l).abs() < 1e-6 * p.f_max / p.optimal_fiber_length * 10.0,
            "dF/dL {} vs {fd_l}", s.d_force_d_length);
        let he = 1e-6;
        let at = |e: f64| p.f_max * (a * active_force_length(e, p.ia, &C).0 + passive_force_length(e, &C).0) * s.cos_pennation;
        let fd_e = (at(s.strain + he) - at(s.strain - he)) / (2.0 * he);
        prop_assert!((s.d_force_d_strain - fd_e).abs() < tol, "dF/deps {} vs {fd_e}", s.d_force_d_strain);
        prop_assert!((s.strain - strain).abs() < 1e-12);
        prop_assert!((s.active_force + s.passive_force - s.force).abs() < 1e-9 * p.f_max);
    }

    /// forward(inverse(F)) = F within 1e-9 F_max for every force a muscle can produce, and
    /// inverse(forward(a)) = a within 1e-10 where the activation is determined (dF/da at least
    /// 1e-2 F_max: where the active curve is ~0, as at the short end of a narrow curve, F does
    /// not depend on a and no method can recover it). Lengths keep the strain in the operating
    /// range for every activation (strain at a = 1 in [-0.4, 0.3]; l0(0) = 1.15 l0 keeps it
    /// inside at a = 0 too).
    #[test]
    fn inverse_recovers_the_force_and_the_activation(p in params(), a in 0.0f64..=1.0, strain1 in -0.4f64..0.3) {
        let l_mt = length_for_strain(&p, 1.0, strain1);
        let s = p.state(a, l_mt, &C);
        match p.activation_for(s.force, l_mt, &C) {
            InverseStatus::Solved { activation, iterations } => {
                let back = p.state(activation, l_mt, &C).force;
                prop_assert!((back - s.force).abs() <= 1e-9 * p.f_max, "{back} vs {}", s.force);
                prop_assert!(iterations <= 2 + 65 + 82 + manus_muscle::INVERSE_MAX_ITER);
                if p.ia >= 0.5 && s.d_force_d_activation > 1e-2 * p.f_max {
                    prop_assert!((activation - a).abs() < 1e-10, "{activation} vs {a} ({iterations} iterations)");
                }
            }
            other => prop_assert!(false, "{other:?}"),
        }
    }

    /// A warm start changes only the path to the answer: with any guess the inverse reproduces
    /// the force to 1e-9 F_max and gives the same kind of status.
    #[test]
    fn a_warm_start_gives_the_same_answer(p in params(), a in 0.0f64..=1.0, guess in 0.0f64..=1.0, strain1 in -0.4f64..0.3) {
        let l_mt = length_for_strain(&p, 1.0, strain1);
        let force = p.state(a, l_mt, &C).force;
        let (cold, _) = p.activation_state_near(force, l_mt, &C, None);
        let (warm, state) = p.activation_state_near(force, l_mt, &C, Some(guess));
        prop_assert_eq!(std::mem::discriminant(&cold), std::mem::discriminant(&warm));
        if let InverseStatus::Solved { .. } = warm {
            prop_assert!((state.force - force).abs() <= 1e-9 * p.f_max);
        }
    }

    /// The same for any force, below the passive floor and above the ceiling too: a guess never
    /// changes the kind of answer (the warm path's plain Newton steps, for muscles monotone in
    /// activation, return only exact solutions), and a solved activation reproduces the force.
    #[test]
    fn a_warm_start_keeps_the_status_for_any_force(p in params(), guess in 0.0f64..=1.0, strain1 in -0.6f64..0.5, f in -0.2f64..1.5) {
        let l_mt = length_for_strain(&p, 1.0, strain1);
        let force = f * p.f_max;
        let (cold, _) = p.activation_state_near(force, l_mt, &C, None);
        let (warm, state) = p.activation_state_near(force, l_mt, &C, Some(guess));
        prop_assert_eq!(std::mem::discriminant(&cold), std::mem::discriminant(&warm), "{:?} vs {:?}", cold, warm);
        if let InverseStatus::Solved { activation, .. } = warm {
            prop_assert!((state.force - force).abs() <= 1e-9 * p.f_max);
            prop_assert_eq!(state, p.state(activation, l_mt, &C));
        }
    }

    /// activation_state_for gives activation_for's status and exactly the state at the
    /// activation it stands for, for forces below, inside and above what the muscle can give.
    #[test]
    fn the_inverse_state_is_the_state_at_its_activation(p in params(), strain1 in -0.6f64..0.5, f in -0.2f64..1.5) {
        let l_mt = length_for_strain(&p, 1.0, strain1);
        let force = f * p.f_max;
        let (status, state) = p.activation_state_for(force, l_mt, &C);
        prop_assert_eq!(status, p.activation_for(force, l_mt, &C));
        prop_assert_eq!(state, p.state(status.closest_activation(), l_mt, &C));
    }

    /// For ia >= 0.5, over the same lengths F does not decrease with a: the inverse is unique
    /// where dF/da > 0. (Narrower curves, ia < 0.5, are not monotone there: lowering the
    /// activation lengthens l0(a) and moves the narrow peak; see the test below.)
    #[test]
    fn force_does_not_decrease_with_activation(p in params(), ia in 0.5f64..=1.0, strain1 in -0.4f64..0.3) {
        let p = MuscleParams { ia, ..p };
        let l_mt = length_for_strain(&p, 1.0, strain1);
        let mut last = f64::NEG_INFINITY;
        for k in 0..=100 {
            let s = p.state(k as f64 / 100.0, l_mt, &C);
            prop_assert!(s.force >= last - 1e-12 * p.f_max && s.d_force_d_activation >= -1e-12 * p.f_max,
                "a = {}: {s:?}", k as f64 / 100.0);
            last = s.force;
        }
    }
}

#[test]
fn narrow_curves_are_not_monotone_in_activation_but_the_inverse_still_solves() {
    let p = MuscleParams {
        f_max: 10.0,
        optimal_fiber_length: 0.01,
        tendon_slack_length: 0.01,
        pennation: 0.0,
        ia: 0.2,
    };
    let l_mt = length_for_strain(&p, 1.0, 0.0924);
    let d: Vec<f64> = (0..=100)
        .map(|k| p.state(k as f64 / 100.0, l_mt, &C).d_force_d_activation)
        .collect();
    assert!(d.iter().any(|&x| x < 0.0), "expected a decreasing stretch");
    let (floor, ceiling) = p.capacity(l_mt, &C);
    for k in 1..10 {
        let target = floor + (ceiling - floor) * k as f64 / 10.0;
        let InverseStatus::Solved { activation, .. } = p.activation_for(target, l_mt, &C) else {
            panic!("no solution for {target}");
        };
        assert!((p.state(activation, l_mt, &C).force - target).abs() < 1e-9 * p.f_max);
    }
}

fn edc() -> MuscleParams {
    // A finger extensor of MoBL-ARMS size (Holzbaur 2005 order of magnitude), for status tests.
    MuscleParams {
        f_max: 40.0,
        optimal_fiber_length: 0.07,
        tendon_slack_length: 0.32,
        pennation: 0.05,
        ia: 0.6,
    }
}

#[test]
fn forces_outside_the_capacity_return_the_bound() {
    let p = edc();
    let l_mt = length_for_strain(&p, 1.0, 0.3);
    let (floor, ceiling) = p.capacity(l_mt, &C);
    assert!(floor > 0.0 && ceiling > floor);
    assert_eq!(
        p.activation_for(floor * 0.5, l_mt, &C),
        InverseStatus::BelowPassiveFloor { floor }
    );
    assert_eq!(
        p.activation_for(ceiling + 1.0, l_mt, &C),
        InverseStatus::AboveMaximum { ceiling }
    );
    assert!(
        matches!(p.activation_for(floor, l_mt, &C), InverseStatus::Solved { activation, .. } if activation == 0.0)
    );
    assert_eq!(
        p.activation_for(f64::NAN, l_mt, &C),
        InverseStatus::InvalidInput
    );
    assert_eq!(
        p.activation_for(1.0, f64::INFINITY, &C),
        InverseStatus::InvalidInput
    );
}

#[test]
fn a_force_inside_the_jump_at_the_range_end_has_no_exact_solution() {
    // At this length the strain is -0.45 at a = 1 but -0.52 at a = 0: as a grows, l0(a)
    // shortens and the strain enters the operating range at a = 1/3 (l0(a) = 1.1 l0), where the
    // active force starts at a f(-0.5) > 0: F(a) jumps up from 0 there.
    let p = MuscleParams {
        pennation: 0.0,
        ..edc()
    };
    let l_mt = length_for_strain(&p, 1.0, -0.45);
    assert!(p.state(0.0, l_mt, &C).strain < -0.5);
    let jump_at = 1.0 / 3.0;
    let above = p.state(jump_at + 1e-9, l_mt, &C).force;
    assert_eq!(p.state(jump_at - 1e-9, l_mt, &C).force, 0.0);
    assert!(above > 0.0);
    match p.activation_for(0.5 * above, l_mt, &C) {
        InverseStatus::NoExactSolution {
            activation,
            residual,
        } => {
            assert!((activation - jump_at).abs() < 1e-9, "{activation}");
            assert!(residual.is_finite() && residual != 0.0);
        }
        other => panic!("expected no exact solution, got {other:?}"),
    }
    // A force above the jump is solved.
    assert!(matches!(
        p.activation_for(1.5 * above, l_mt, &C),
        InverseStatus::Solved { .. }
    ));
    // Never NaN, whatever the length, slack tendon included.
    for k in 0..200 {
        let l = p.tendon_slack_length + k as f64 * 0.001 - 0.05;
        let s = p.state(0.5, l, &C);
        assert!(
            s.force.is_finite()
                && s.d_force_d_length.is_finite()
                && s.d_force_d_activation.is_finite()
        );
        assert!(!matches!(
            p.activation_for(10.0, l, &C),
            InverseStatus::InvalidInput
        ));
    }
}

#[test]
fn no_pennation_is_the_paper_model_exactly() {
    let p = MuscleParams {
        pennation: 0.0,
        ..edc()
    };
    let (a, l_mt) = (0.4, 0.40);
    let s = p.state(a, l_mt, &C);
    let l0a = 0.07 * (0.15 * (1.0 - a) + 1.0);
    let eps = (l_mt - 0.32 - l0a) / l0a;
    let expected =
        40.0 * (a * active_force_length(eps, 0.6, &C).0 + passive_force_length(eps, &C).0);
    assert_eq!(s.cos_pennation, 1.0);
    assert!((s.strain - eps).abs() < 1e-15);
    assert!((s.force - expected).abs() < 1e-12);
}
