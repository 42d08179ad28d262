//! The simulator end to end on the default model: identities every frame must satisfy, the two
//! solvers against each other, determinism, result files that read back, and bad input.

mod support;

use support::{manus, trial};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use manus::anatomy::{default_model, Model};
use manus::input::motions::{self, TableOptions};
use manus::input::sto::StoTable;
use manus::muscle::{InverseStatus, MuscleConstants};
use manus::optim::Status;
use manus::output::results::ResultOptions;
use manus::output::sink::result_files;
use manus::sim::simulate::{BoundsMode, SimConfig, Simulator, SolverKind, Trial};

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("manus-simulate-{}-{name}", std::process::id()))
}

/// hand38 cannot produce every finger torque of open-close with F within the muscles' bounds
/// (proven frame by frame in `reserves_are_used_only_where_provably_unavoidable_and_no_more_than_needed`;
/// fixtures/models/README.md, "Reserve torques"), so six frames of the closed fist are solved
/// with reserves. These are limits on the largest reserve torque per motion [N m], above what
/// was measured with the default configuration (2026-12-21, with the DIP's dorsal band:
/// open-close 2.0e-3 at md5_flexion in the closed fist; pinch none above the threshold), so
/// that a regression in the model or the solver fails here.
const RESERVE_LIMITS: [(&str, f64); 2] = [
    ("open-close", 0.005),
    ("pinch", manus::optim::RESERVE_THRESHOLD),
];

#[test]
fn every_frame_meets_the_torques_and_the_bounds() {
    let model = default_model();
    let f_max = model.muscle_f_max();
    let params = manus::sim::muscle_params(&model);
    let c = MuscleConstants::PAPER;
    let (mut consistent, mut checked) = (0usize, 0usize);
    for (motion, reserve_limit) in RESERVE_LIMITS {
        let trial = trial(&model, motion, SimConfig::default());
        assert_eq!(trial.frames.len(), 201, "{motion}");
        for (k, f) in trial.frames.iter().enumerate() {
            assert!(
                matches!(f.status, Status::Solved | Status::SolvedWithReserves { .. }),
                "{motion} frame {k}: {:?}",
                f.status
            );
            // R F + tau_passive + tau_stop + r = tau, recomputed from the frame's own moment
            // arms.
            // Tolerance: on frames with reserves the fast solver accepts the rounding floor
            // 64 eps |lambda| k |R_i|^2 (manus-optim fast.rs).
            let scale = f.torque.iter().fold(1.0f64, |a, t| a.max(t.abs()));
            for j in 0..model.n_dof() {
                let rf: f64 = (0..model.n_muscles())
                    .map(|i| f.moment_arm[(j, i)] * f.force[i])
                    .sum();
                let err = (rf
                    + f.passive_torque[j]
                    + f.settle_torque[j]
                    + f.stop_torque[j]
                    + f.reserve[j]
                    - f.torque[j])
                    .abs();
                // Measured up to 3.7e-8 relative (open-close frame 87, the closing fist, where
                // the multipliers reach ~1e5).
                assert!(err <= 1e-7 * scale, "{motion} frame {k} dof {j}: {err}");
                assert!(
                    f.reserve[j].abs() <= reserve_limit,
                    "{motion} frame {k} dof {j}"
                );
            }
            // The default bounds come from the muscle model: every force is between the passive
            // floor F(a = 0) and F(a = 1) at the frame's length, so it is the Hill model's force
            // at the reported activation (physical consistency; the muscle model's inverse is
            // exact to 1e-12 Fmax, the solver's bounds to 1e-12 of their value).
            for (i, p) in params.iter().enumerate() {
                let (lo, hi) = (
                    p.state(0.0, f.length[i], &c).force,
                    p.state(1.0, f.length[i], &c)
                        .force
                        .max(p.state(0.0, f.length[i], &c).force),
                );
                let fm = f_max[i];
                assert!(
                    f.force[i] >= lo - 1e-9 * fm && f.force[i] <= hi + 1e-9 * fm,
                    "{motion} frame {k} muscle {i}: {} outside [{lo}, {hi}]",
                    f.force[i]
                );
                assert!(
                    (0.0..=1.0).contains(&f.activation[i]),
                    "{motion} frame {k} muscle {i}: a = {}",
                    f.activation[i]
                );
                assert!(f.strain[i].is_finite());
                if let InverseStatus::Solved { .. } = f.activation_status[i] {
                    let back = p.state(f.activation[i], f.length[i], &c).force;
                    assert!(
                        (back - f.force[i]).abs() <= 1e-9 * fm,
                        "{motion} frame {k} muscle {i}: F(a) = {back} vs {}",
                        f.force[i]
                    );
                    consistent += 1;
                }
                checked += 1;
            }
        }
    }
    // Nearly every muscle-frame has an exact activation (a handful sit in a jump of F(a), where
    // the strain leaves its range as a changes: status NoExactSolution).
    assert!(
        consistent >= checked * 99 / 100,
        "{consistent} of {checked}"
    );
}

/// The issue asked for no reserve torque on any frame of open-close and pinch. hand38 does
/// that on pinch but not on six frames of open-close's closed fist (fixtures/models/README.md,
/// "Reserve torques"), and this test proves it frame by frame
/// instead of assuming it: every frame that used reserves has a certificate (a direction w
/// with w . tau above anything the muscles can make along w within their bounds), so every
/// solution needs reserve torque of at least the certified 2-norm, and the reserves the solver
/// used are no more than the cost trade-off allows: minimising J(F) + c |r|^2 with
/// J = sum (F_i/Fmax_i)^2 <= n_muscles gives c |r|^2 <= c d^2 + J(F at the nearest point), so
/// |r| <= sqrt(d^2 + n_muscles / c) (measured 2026-12-21: at most 0.5 % above d on
/// open-close).
#[test]
fn reserves_are_used_only_where_provably_unavoidable_and_no_more_than_needed() {
    use manus::optim::ReachCause;
    use manus::sim::diagnosis::diagnose_reserves;
    let model = default_model();
    for motion in ["open-close", "pinch"] {
        let config = SimConfig::default();
        let cost = config.reserve_cost.unwrap();
        let mut worst_excess = 0.0f64;
        let trial = trial(&model, motion, config.clone());
        let diagnoses = diagnose_reserves(&model, &trial, usize::MAX);
        let with_reserves = trial
            .frames
            .iter()
            .filter(|f| matches!(f.status, Status::SolvedWithReserves { .. }))
            .count();
        assert_eq!(
            diagnoses.len(),
            with_reserves,
            "{motion}: undiagnosed frames"
        );
        // With a limit: at most that many frames, every s-th of those with reserves (s the
        // smallest power of two that fits the limit, so more than half the limit), in order,
        // the same answers.
        let some = diagnose_reserves(&model, &trial, 10);
        let stride = (0..)
            .map(|k| 1usize << k)
            .find(|s| with_reserves.div_ceil(*s) <= 10)
            .unwrap();
        assert_eq!(some.len(), with_reserves.div_ceil(stride), "{motion}");
        assert!(
            some.len() == with_reserves || (some.len() > 5 && some.len() <= 10),
            "{motion}: {}",
            some.len()
        );
        for (k, d) in some.iter().enumerate() {
            assert_eq!(d.frame, diagnoses[k * stride].frame, "{motion}");
        }
        for d in &some {
            assert_eq!(Some(d), diagnoses.iter().find(|e| e.frame == d.frame));
        }
        let mut reachable = 0;
        for d in &diagnoses {
            let k = d.frame;
            if d.cause == ReachCause::Reachable {
                // The muscles can make the torques, and the solver still put reserve on the
                // frame: the cost trade-off on a frame whose forces are near their bounds
                // (r = lambda / 2c). Allowed up to its bound sqrt(n_muscles / c), and counted.
                let allowed = (model.n_muscles() as f64 / cost).sqrt();
                assert!(d.shortfall <= allowed, "{motion} frame {k}: {d:?}");
                reachable += 1;
                continue;
            }
            // clarabel's projection is accurate to about 1e-9 N m absolute, which near the 1e-4
            // N m threshold is more than 1e-6 of the gap.
            assert!(
                d.reach.certified_bound >= d.reach.distance * (1.0 - 1e-6) - 1e-9,
                "{motion} frame {k}: the certificate proves less than the gap: {d:?}"
            );
            // R F + r = tau + e with |e|_inf the frame's residual: w . r >= bound - |e|_2.
            let slack = trial.frames[k].torque_residual * (model.n_dof() as f64).sqrt();
            assert!(
                d.shortfall >= d.reach.certified_bound - slack,
                "{motion} frame {k}: reserves below the proven minimum: {d:?}"
            );
            let allowed = (d.reach.distance.powi(2) + model.n_muscles() as f64 / cost).sqrt();
            assert!(
                d.shortfall <= allowed,
                "{motion} frame {k}: more reserve than needed: {d:?}"
            );
            worst_excess = worst_excess.max(d.shortfall / d.reach.distance - 1.0);
        }
        // The certificate, checked here by arithmetic on one frame: w . (tau - tau_passive)
        // exceeds the most the muscles can make along w (each at its lower or upper bound from
        // the muscle model, whichever helps).
        let params = manus::sim::muscle_params(&model);
        let c = MuscleConstants::PAPER;
        if let Some(d) = diagnoses.iter().find(|d| d.cause != ReachCause::Reachable) {
            let f = &trial.frames[d.frame];
            let w = &d.reach.direction;
            let along: Vec<f64> = (0..model.n_muscles())
                .map(|i| {
                    (0..model.n_dof())
                        .map(|j| w[j] * f.moment_arm[(j, i)])
                        .sum()
                })
                .collect();
            let best: f64 = along
                .iter()
                .zip(&params)
                .enumerate()
                .map(|(i, (a, p))| {
                    let lo = p.state(0.0, f.length[i], &c).force;
                    let hi = p.state(1.0, f.length[i], &c).force.max(lo);
                    (a * hi).max(a * lo)
                })
                .sum();
            let asked: f64 = (0..model.n_dof()).map(|j| w[j] * f.demand(j)).sum();
            assert!(asked - best > 0.0, "{motion}: {asked} vs {best}");
            assert!((asked - best - d.reach.certified_bound).abs() < 1e-12);
        }
        eprintln!(
            "{motion}: {} frames with reserves ({reachable} of them reachable: the cost \
             trade-off), largest reserve excess over the gap {worst_excess:.1e}",
            diagnoses.len()
        );
    }
}

/// Without reserves the same frames are `Infeasible`, and each gets the same proof: the torque
/// its forces leave unmet is at least the certified bound, and close to the least possible
/// (the penalised solve's forces are the nearest the bounds allow, to its cost's accuracy).
#[test]
fn infeasible_frames_without_reserves_are_diagnosed_too() {
    use manus::sim::diagnosis::diagnose_reserves;
    let model = default_model();
    // Without the joint stops, so that the closed fist cannot be balanced (with them, every
    // frame of open-close can).
    let config = SimConfig {
        reserve_cost: None,
        joint_stops: false,
        settle: false,
        ..SimConfig::default()
    };
    let trial = trial(&model, "open-close", config.clone());
    let infeasible = trial
        .frames
        .iter()
        .filter(|f| matches!(f.status, Status::Infeasible { .. }))
        .count();
    assert!(infeasible > 0);
    let diagnoses = diagnose_reserves(&model, &trial, usize::MAX);
    assert_eq!(diagnoses.len(), infeasible);
    for d in &diagnoses {
        assert!(d.reach.certified_bound > 0.0, "{d:?}");
        // F within its bounds to 1e-12 Fmax: |tau - R F| >= bound up to that rounding.
        assert!(
            d.shortfall >= d.reach.certified_bound * (1.0 - 1e-9),
            "{d:?}"
        );
        // The penalised solve minimises J(F) + c |r|^2 with c = 1e6 (manus-optim fast.rs,
        // PENALTY_RESERVE_COST), so |r| <= sqrt(d^2 + n_muscles / c), as for reserves.
        let allowed = (d.reach.distance.powi(2) + model.n_muscles() as f64 / 1e6).sqrt();
        assert!(d.shortfall <= allowed, "{d:?}");
    }
}

#[test]
fn activations_reproduce_the_forces_through_the_muscle_model() {
    let model = default_model();
    let params = manus::sim::muscle_params(&model);
    let c = MuscleConstants::PAPER;
    // With bounds from the muscle model every force has an activation.
    let config = SimConfig {
        bounds: BoundsMode::Muscle,
        ..SimConfig::default()
    };
    let trial = trial(&model, "open-close", config);
    let mut solved = 0;
    for (k, f) in trial.frames.iter().enumerate() {
        for (i, p) in params.iter().enumerate() {
            match f.activation_status[i] {
                InverseStatus::Solved { .. } => {
                    let back = p.state(f.activation[i], f.length[i], &c);
                    // activation_for's tolerance is 1e-12 Fmax; the strain is the state's.
                    assert!(
                        (back.force - f.force[i]).abs() <= 1e-9 * p.f_max,
                        "frame {k} muscle {i}: F(a) = {} vs {}",
                        back.force,
                        f.force[i]
                    );
                    assert_eq!(back.strain, f.strain[i]);
                    solved += 1;
                }
                // A force inside a jump of F(a) (the strain leaves its range as a changes).
                InverseStatus::NoExactSolution { .. } => {}
                other => panic!("frame {k} muscle {i}: {other:?}"),
            }
        }
    }
    // Nearly all muscle-frames have an exact activation (a handful sit in a jump).
    assert!(solved >= 201 * 38 * 99 / 100, "{solved}");
}

#[test]
fn fast_and_clarabel_give_the_same_forces_and_runs_are_deterministic() {
    let model = default_model();
    // With the DIPs settling onto their plates (the default): the solvers also agree on which
    // frames settle, or their forces would differ.
    let fast = trial(&model, "open-close", SimConfig::default());
    let again = trial(&model, "open-close", SimConfig::default());
    let clarabel = trial(
        &model,
        "open-close",
        SimConfig {
            solver: SolverKind::Clarabel,
            ..SimConfig::default()
        },
    );
    let f_max = model.muscle_f_max();
    let objective = |f: &[f64]| {
        f.iter()
            .zip(f_max)
            .map(|(x, m)| (x / m).powi(2))
            .sum::<f64>()
    };
    let largest =
        |f: &manus::sim::simulate::Frame| f.reserve.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    // Worst difference on frames solved without reserves, and on frames with reserves; frames
    // beyond the tolerance where the fast answer is provably the better one (below).
    let (mut worst, mut worst_reserves, mut beyond) = (0.0f64, 0.0f64, Vec::new());
    let mut worst_stop = 0.0f64;
    for k in 0..fast.frames.len() {
        let (a, b) = (&fast.frames[k], &clarabel.frames[k]);
        assert_eq!(a.force, again.frames[k].force, "frame {k}");
        assert_eq!(a.activation, again.frames[k].activation);
        assert_eq!(a.stop_torque, again.frames[k].stop_torque);
        for (x, y) in a.stop_torque.iter().zip(&b.stop_torque) {
            worst_stop = worst_stop.max((x - y).abs());
        }
        let d = (0..f_max.len())
            .map(|i| (a.force[i] - b.force[i]).abs() / f_max[i])
            .fold(0.0f64, f64::max);
        // Frames with any reserve: those that need one, and those that need less than counts,
        // which both solvers solve again with dearer reserves (optimal to the same few 1e-6 as
        // the reserve frames: their multipliers are larger still).
        if a.fell_short() || b.fell_short() || largest(a) > 0.0 || largest(b) > 0.0 {
            worst_reserves = worst_reserves.max(d);
        } else if d <= 2e-6 {
            worst = worst.max(d);
        } else {
            // At the edge of what the muscles can make (multipliers ~1e5) the optimum moves
            // fast with the torques: there the fast answer must be exact (no reserve, torque
            // residual at rounding) and clarabel's either less optimal (its interior point
            // stops at its gap tolerance) or the cost trade-off's, with a leftover reserve below
            // the threshold, where its re-solve without reserves did not converge (a reserve of
            // 0.1 mN m moves the forces by 1 % of Fmax there; seen on frame 32, 1.2e-2 of Fmax,
            // before clarabel's path polished leftovers below the threshold too). 2026-12-21:
            // frame 120 only (both exact; fast's objective lower by 4.8e-11, 2.6e-6 of Fmax).
            let scale = a.torque.iter().fold(1.0f64, |m, t| m.max(t.abs()));
            assert!(
                largest(a) == 0.0 && a.torque_residual <= 1e-9 * scale,
                "frame {k}"
            );
            if largest(b) == 0.0 {
                let (fa, fb) = (objective(&a.force), objective(&b.force));
                assert!(fa <= fb * (1.0 + 1e-13), "frame {k}: {fa:e} against {fb:e}");
            } else {
                assert!(largest(b) < manus::optim::RESERVE_THRESHOLD, "frame {k}");
            }
            beyond.push((k, d));
        }
    }
    // About the solvers' tolerance, 1e-6 of Fmax, on the frames the muscles can make. On frames that
    // need reserves the optimum sits on the boundary of what the muscles can make, with
    // multipliers ~1e5 (the reserves' cost c = 1e6 times r ~ 1e-2 N m), and moves by
    // |dF| ~ |dr| |R| c / (c_muscle): both solvers stop at about 1e-10 of their scaled gaps,
    // which leaves up to a few 1e-6 of Fmax there (measured 2.4e-6, open-close, 2026-12-15).
    // (Measured 1.4e-6 on 2026-12-15, on a frame next to the boundary of what the muscles can
    // make, which the fast solver reaches by its re-solve without reserves; 8.1e-7 before FDP4's
    // DIP arm made more frames feasible.)
    assert!(worst <= 2e-6, "worst force difference {worst:e} of Fmax");
    assert!(
        worst_reserves <= 1e-5,
        "worst force difference on reserve frames {worst_reserves:e} of Fmax"
    );
    // The edge frames are the exception (one in open-close).
    assert!(beyond.len() <= 3, "{beyond:?}");
    // The stops' reactions (up to 7 mN m) agree as the forces do: a force difference of 1e-6
    // of Fmax is a moment of about 1e-6 N m at a finger joint (100 N on a 10 mm arm).
    // Measured 5.9e-9 N m (2026-12-22).
    assert!(
        worst_stop <= 1e-6,
        "worst stop reaction difference {worst_stop:e} N m"
    );
    eprintln!(
        "fast vs clarabel: {worst:e} of Fmax (no reserves), {worst_reserves:e} (reserves), \
         stop reactions {worst_stop:e} N m; frames beyond 2e-6 where the fast answer is the \
         better one: {beyond:?}"
    );
}

/// hand38 holds each finger's MCP ab/adduction once its MCP is flexed 70 deg (the collateral
/// ligaments and the bony contact: `StopEnds::Held` with `when`): the closed fist of open-close,
/// whose ring finger needed reserves without the holds, then balances on every frame; the holds
/// react only at MCP flexion >= 70 deg, and without them the same frames need reserves.
#[test]
fn the_flexed_mcps_ab_adduction_is_held_and_the_closed_fist_balances() {
    let model = default_model();
    let held: Vec<(usize, usize)> = (2..=5)
        .map(|n| {
            let id = |name: String| model.joint_id(&name).unwrap().index();
            (
                id(format!("mcp{n}_abduction")),
                id(format!("mcp{n}_flexion")),
            )
        })
        .collect();
    let with = trial(&model, "open-close", SimConfig::default());
    let without = trial(
        &model,
        "open-close",
        SimConfig {
            joint_stops: false,
            settle: false,
            ..SimConfig::default()
        },
    );
    assert_eq!(with.frames_with_reserves(), 0);
    assert!(without.frames_with_reserves() > 0);
    let mut reacted = 0;
    for f in &with.frames {
        for &(abd, flex) in &held {
            if f.q[flex] < 70f64.to_radians() {
                assert_eq!(f.stop_torque[abd], 0.0, "t = {}", f.time);
            } else if f.stop_torque[abd].abs() > 1e-5 {
                reacted += 1;
            }
        }
    }
    // The fist (MCPs at 80 deg, 0.86-1.14 s) is where they hold.
    assert!(reacted > 0);
    for (a, b) in with.frames.iter().zip(&without.frames) {
        if b.fell_short() {
            assert!(held
                .iter()
                .any(|&(abd, flex)| a.q[flex] >= 70f64.to_radians() && a.stop_torque[abd] != 0.0));
        }
    }
}

/// hand38's joint stops (each finger's PIP and DIP at full extension, `JointSpec::stop`): a
/// stop reacts only where the posture rests on it (within `STOP_BAND` of its end) and only in
/// its direction (pushing the joint back into its range); and since its column is one more way
/// of making the torques, the muscles' criterion sum (F/Fmax)^2 on each balanced frame is at
/// most what it is without stops (the answer without stops is feasible with them, at zero
/// reaction, and the stops' own cost is non-negative).
#[test]
fn joint_stops_react_one_sided_where_the_finger_rests_on_them_and_only_lower_the_cost() {
    let model = default_model();
    assert_eq!(
        model.stops().len(),
        16,
        "hand38: PIP and DIP of fingers 2-5 at full extension, and each MCP's ab/adduction held \
         both ways once it is flexed"
    );
    let f_max = model.muscle_f_max();
    let cost = |f: &manus::sim::simulate::Frame| {
        f.force
            .iter()
            .zip(f_max)
            .map(|(x, m)| (x / m).powi(2))
            .sum::<f64>()
    };
    let off = SimConfig {
        joint_stops: false,
        settle: false,
        ..SimConfig::default()
    };
    // Settling off in both, so that the stops are all that differs (tests/settle.rs has the
    // settling joints, whose reach onto a stop is wider).
    let on = SimConfig {
        settle: false,
        ..SimConfig::default()
    };
    for motion in ["open-close", "thumb-extension"] {
        let with = trial(&model, motion, on.clone());
        let without = trial(&model, motion, off.clone());
        let (mut on_stops, mut cheaper) = (0usize, 0usize);
        for (k, (a, b)) in with.frames.iter().zip(&without.frames).enumerate() {
            assert!(
                b.stop_torque.iter().all(|t| *t == 0.0),
                "{motion} frame {k}"
            );
            for (j, &s) in a.stop_torque.iter().enumerate() {
                if s != 0.0 {
                    assert!(
                        model.stops().iter().any(|stop| stop.joint.index() == j
                            && stop.engaged(&a.q)
                            && s * stop.direction() > 0.0),
                        "{motion} frame {k}: {s} N m at {} (q = {} rad) is no stop's reaction",
                        model.joint_name()[j],
                        a.q[j]
                    );
                }
            }
            if a.stop_torque.iter().any(|s| s.abs() > 1e-4) {
                on_stops += 1;
            }
            if a.status == Status::Solved && b.status == Status::Solved {
                let (ca, cb) = (cost(a), cost(b));
                // Both optima to the solvers' tolerance (1e-9 of the torques).
                assert!(
                    ca <= cb * (1.0 + 1e-7) + 1e-9,
                    "{motion} frame {k}: {ca} > {cb}"
                );
                if ca < 0.9 * cb {
                    cheaper += 1;
                }
            }
        }
        // The fingers rest on their stops in the open holds (open-close) and while the thumb
        // extends (the fingers held straight throughout), and there the muscles are spared a
        // tenth of their criterion or more (measured 2026-12-24: open-close 101 frames on stops,
        // 94 cheaper by a tenth, thumb-extension 201 and 201; the pinch, 72 and 71 on
        // 2026-12-22, starts and ends at the relaxed hand since 2026-12-24).
        assert!(
            on_stops >= 50 && cheaper >= on_stops * 9 / 10,
            "{motion}: {on_stops} frames on stops, {cheaper} cheaper"
        );
        eprintln!("{motion}: {on_stops} frames on stops, {cheaper} cheaper by a tenth or more");
    }
}

/// The one-hinge test model (a flexor, range 0..2.6 rad) with a stop at its lower end.
fn one_hinge_with_a_lower_stop() -> manus::anatomy::AnatomySpec {
    let mut spec =
        manus::anatomy::parse(include_str!("../../../fixtures/models/test/one_hinge.ron")).unwrap();
    spec.joints[0].stop = Some(manus::anatomy::StopSpec {
        at: manus::anatomy::StopEnds::Lower,
        source: "test".into(),
        when: None,
    });
    spec
}

/// A stop in closed form: the one-hinge test model (a flexor, range 0..2.6 rad) with a stop at
/// its lower end, held at q = 0 against gravity. Gravity along -y asks the joint for
/// tau = m g x_com = 1.4715 N m of flexion, which the stop (pushing towards larger q) and the
/// flexor share as the criterion (F/Fmax)^2 + (s/S)^2 with r F + s = tau and
/// S = STOP_PRICE max(r Fmax, tau) gives: s = tau S^2 / (S^2 + (r Fmax)^2), the flexor the rest
/// (bounds 0..Fmax). Gravity along +y asks for extension, which a stop at the lower end cannot
/// give: the reserve does, the stop stays at zero. Away from the end the stop does nothing.
#[test]
fn a_stop_takes_what_its_direction_allows_in_closed_form() {
    let model = manus::anatomy::compile(&one_hinge_with_a_lower_stop()).unwrap();
    assert_eq!(model.stops().len(), 1);
    let run = |g: f64, q: f64| {
        let config = SimConfig {
            gravity: [0.0, g, 0.0],
            bounds: BoundsMode::Fmax,
            ..SimConfig::default()
        };
        let mut sim = Simulator::new(model.clone(), config).unwrap();
        sim.step(0.0, &[q], &[0.0], &[0.0], &[]).unwrap().clone()
    };
    let tau = 1.0 * 9.81 * 0.15;
    let f = run(-9.81, 0.0);
    assert!((f.torque[0] - tau).abs() < 1e-12, "{}", f.torque[0]);
    let (r, f_max) = (f.moment_arm[(0, 0)], model.muscle_f_max()[0]);
    let scale = manus::sim::simulate::STOP_PRICE * (r * f_max).abs().max(tau);
    let stop = tau * scale * scale / (scale * scale + (r * f_max).powi(2));
    assert!(
        (f.stop_torque[0] - stop).abs() <= 1e-9 * tau,
        "{} against {stop}",
        f.stop_torque[0]
    );
    assert!((r * f.force[0] + f.stop_torque[0] - tau).abs() <= 1e-9 * tau);
    assert!(f.stop_torque[0] > 0.999 * tau && f.status == Status::Solved);

    let f = run(9.81, 0.0);
    assert_eq!(f.stop_torque[0], 0.0);
    assert!(
        matches!(f.status, Status::SolvedWithReserves { .. }),
        "{:?}",
        f.status
    );
    assert!((f.reserve[0] + tau).abs() < 1e-3, "{}", f.reserve[0]);

    let f = run(-9.81, 0.5);
    assert_eq!(f.stop_torque[0], 0.0);
    assert!(f.status == Status::Solved && f.force[0] > 0.0);
}

/// Settling in closed form: the one-hinge test model (a flexor, range 0..2.6 rad) with a stop
/// at its lower end and `settle` within 5 deg, held at 2 deg against gravity. Gravity along -y
/// asks for flexion, which the stop can give: the joint settles on it (drift -2 deg) and the
/// frame is the joint's held at 0 deg, whose closed form the test above checks. Gravity
/// along +y asks for extension, which the stop cannot give: the joint stays at 2 deg. At 10 deg
/// the stop is out of reach. Settling off, the joint stays everywhere.
#[test]
fn a_settling_joint_rests_on_a_stop_in_reach_in_closed_form() {
    let mut spec = one_hinge_with_a_lower_stop();
    spec.joints[0].settle = Some(manus::anatomy::SettleSpec {
        within: 5f64.to_radians(),
        source: "test".into(),
    });
    let model = manus::anatomy::compile(&spec).unwrap();
    let run = |g: f64, deg: f64, settle: bool| {
        let config = SimConfig {
            gravity: [0.0, g, 0.0],
            bounds: BoundsMode::Fmax,
            settle,
            ..SimConfig::default()
        };
        let mut sim = Simulator::new(model.clone(), config).unwrap();
        let q = deg.to_radians();
        sim.step(0.0, &[q], &[0.0], &[0.0], &[]).unwrap().clone()
    };
    let q = 2f64.to_radians();
    let f = run(-9.81, 2.0, true);
    assert_eq!(f.drift[0], -q);
    // Settled, the frame is the stop's at 0 deg (its closed form: the test above), to the
    // solvers' tolerance (the second pass starts warm from the first).
    let at_plate = run(-9.81, 0.0, false);
    let tau = at_plate.torque[0];
    assert_eq!(f.torque[0], tau);
    assert!(
        (f.stop_torque[0] - at_plate.stop_torque[0]).abs() <= 1e-9 * tau,
        "{} against {}",
        f.stop_torque[0],
        at_plate.stop_torque[0]
    );
    assert!((f.force[0] - at_plate.force[0]).abs() <= 1e-9 * model.muscle_f_max()[0]);
    assert!(f.stop_torque[0] > 0.999 * tau && f.status == Status::Solved);
    // No passive element: the drift changes no passive moment.
    assert_eq!(f.settle_torque[0], 0.0);
    // Extension asked: the stop cannot push that way, the joint stays.
    let f = run(9.81, 2.0, true);
    assert_eq!((f.drift[0], f.stop_torque[0]), (0.0, 0.0));
    // Out of reach, and settling off: the joint stays, the flexor holds it.
    for f in [run(-9.81, 10.0, true), run(-9.81, 2.0, false)] {
        assert_eq!((f.drift[0], f.stop_torque[0]), (0.0, 0.0));
        assert!(f.force[0] > 0.0 && f.status == Status::Solved);
    }
}

#[test]
fn result_files_read_back_with_the_right_columns() {
    let model = default_model();
    // open-close without the joint stops: its closed fist needs reserves then (with the stops
    // no built-in movement does), so every file is written.
    let config = SimConfig {
        joint_stops: false,
        settle: false,
        ..SimConfig::default()
    };
    let trial = trial(&model, "open-close", config.clone());
    let options = ResultOptions {
        moment_arms: true,
        ..ResultOptions::default()
    };
    let (files, _) = result_files(
        &std::sync::Arc::new(model.clone()),
        &config,
        &trial,
        &options,
    )
    .unwrap();
    let get = |name: &str| -> String {
        let (_, bytes) = files.iter().find(|(n, _)| n == name).unwrap();
        String::from_utf8(bytes.clone()).unwrap()
    };
    let muscles = model.muscle_name();
    let dofs = model.joint_name();
    for (name, columns, value) in [
        ("forces.sto", muscles, 0usize),
        ("activations.sto", muscles, 1),
        ("strains.sto", muscles, 2),
        ("kinematics.sto", dofs, 3),
        ("torques.sto", dofs, 4),
        ("reserves.sto", dofs, 5),
    ] {
        let table = StoTable::parse(&get(name)).unwrap();
        assert_eq!(table.columns, columns, "{name}");
        assert_eq!(table.rows.len(), trial.frames.len(), "{name}");
        for (k, f) in trial.frames.iter().enumerate() {
            assert!((table.time[k] - f.time).abs() < 1e-6);
            let expected = match value {
                0 => &f.force,
                1 => &f.activation,
                2 => &f.strain,
                3 => &f.q,
                4 => &f.torque,
                _ => &f.reserve,
            };
            for (c, e) in expected.iter().enumerate() {
                // Written with 9 decimals.
                assert!(
                    (table.rows[k][c] - e).abs() <= 1e-9 * (1.0 + e.abs()),
                    "{name}"
                );
            }
        }
    }
    let summary: serde_json::Value = serde_json::from_str(&get("summary.json")).unwrap();
    assert_eq!(summary["motion"]["frames"], 201);
    assert_eq!(summary["model"]["n_muscles"], 38);
    let statuses = summary["statuses"].as_object().unwrap();
    let total: u64 = statuses.values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(total, 201);
    // One line per frame with reserves, each with a cause and a positive certified bound.
    let explained = get("reserves_explained.csv");
    let mut lines = explained.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("time,cause,gap_nm,certified_lower_bound_nm"));
    let with_reserves = trial
        .frames
        .iter()
        .filter(|f| matches!(f.status, Status::SolvedWithReserves { .. }))
        .count();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), with_reserves);
    // Each row has a cause; a proven gap has a positive certified bound. A `reachable` row is
    // a frame the muscles can make, on which the cost trade-off left reserve above the
    // reporting threshold (bounded in the reserve test above).
    for row in rows {
        let cols: Vec<&str> = row.split(',').collect();
        assert!(
            ["geometry", "capacity", "reachable"].contains(&cols[1]),
            "{row}"
        );
        if cols[1] != "reachable" {
            assert!(cols[3].parse::<f64>().unwrap() > 0.0, "{row}");
        }
    }
    assert_eq!(
        summary["reserve_causes"]["undiagnosed_frames"].as_u64(),
        Some(0)
    );
    // Long-format moment arms: one row per nonzero entry per frame, values as computed.
    let csv = get("moment_arms.csv");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time,dof,muscle,r_m"));
    let nonzero: usize = trial
        .frames
        .iter()
        .map(|f| f.moment_arm.iter().filter(|r| **r != 0.0).count())
        .sum();
    assert_eq!(lines.count(), nonzero);
    for name in ["angles.svg", "forces.svg", "activation_heatmap.svg"] {
        assert!(get(name).starts_with("<svg"), "{name}");
    }
    assert!(get("activation_heatmap.svg").contains("FDP2"));
}

#[test]
fn the_cli_writes_every_result_and_rejects_bad_motions_without_output() {
    let out_dir = tmp("ok");
    // Without the joint stops the closed fist needs reserves, so the reserve files are written
    // too (with them no frame of open-close needs any).
    let out = manus(&[
        "simulate",
        "--motion",
        "open-close",
        "--no-stops",
        "--no-settle",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in [
        "kinematics.sto",
        "torques.sto",
        "forces.sto",
        "activations.sto",
        "strains.sto",
        "reserves.sto",
        "reserves_explained.csv",
        "reserves.svg",
        "summary.json",
        "angles.svg",
        "torques.svg",
        "forces.svg",
        "activations.svg",
        "activation_heatmap.svg",
    ] {
        assert!(out_dir.join(name).is_file(), "{name}");
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("201 frames"), "{stdout}");

    // A motion with an unknown DoF, and a table with a NaN: exit 2, the item named, no folder.
    let unknown = tmp("unknown.ron");
    std::fs::write(
        &unknown,
        "(name: \"bad\", dt: 0.01, postures: { \"a\": { \"mcp9_flexion\": 10.0 } }, \
         phases: [(name: \"hold\", duration: 0.1, to: \"a\")])",
    )
    .unwrap();
    let nan = tmp("nan.mot");
    let mut body = String::from("bad\ninDegrees=yes\nendheader\ntime\tmcp2_flexion\n");
    for k in 0..20 {
        let v = if k == 4 { "NaN".into() } else { k.to_string() };
        body.push_str(&format!("{:.2}\t{v}\n", k as f64 * 0.01));
    }
    std::fs::write(&nan, body).unwrap();
    for (file, needle) in [(&unknown, "mcp9_flexion"), (&nan, "frame 4")] {
        let dir = tmp("never");
        let out = manus(&[
            "simulate",
            "--motion",
            file.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{err}");
        assert!(!Path::new(&dir).exists(), "{} was created", dir.display());
    }
    // An unknown muscle to plot is an input error too, before anything is written.
    let dir = tmp("muscle");
    let out = manus(&[
        "simulate",
        "--motion",
        "pinch",
        "--muscles",
        "FDP9",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("FDP9"));
    assert!(!dir.exists());
}

#[test]
fn config_files_are_checked() {
    let c = SimConfig::from_ron("(solver: Clarabel, reserve_cost: Some(1e4))").unwrap();
    assert_eq!(c.solver, SolverKind::Clarabel);
    assert_eq!(c.bounds, BoundsMode::Muscle);
    for bad in [
        "(reserve_cost: Some(-1.0))",
        "(gravity: (0.0, 0.0, inf))",
        "(solverr: Fast)",
    ] {
        assert!(SimConfig::from_ron(bad).is_err(), "{bad}");
    }
}

#[test]
fn bench_reports_every_stage_and_the_speedup() {
    let out = manus(&["bench", "--passes", "1"]);
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "kinematics + R",
        "inverse dynamics",
        "static optimisation",
        "activation/strain",
        "whole frame",
        "real-time factor at 1 kHz",
    ] {
        assert!(stdout.contains(needle), "{needle}: {stdout}");
    }
    let speedup: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("so_speedup_vs_clarabel: "))
        .expect("a speedup line")
        .trim()
        .parse()
        .unwrap();
    assert!(speedup.is_finite() && speedup > 0.0, "{speedup}");
    // Without the reference there is no clarabel line and no speedup.
    let out = manus(&["bench", "--passes", "1", "--no-clarabel"]);
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("whole frame") && !stdout.contains("clarabel"),
        "{stdout}"
    );
}

#[test]
fn bench_batch_times_run_many_on_trials_of_a_thousand_frames() {
    let out = manus(&[
        "bench",
        "--batch",
        "2",
        "--threads",
        "2",
        "--motion",
        "pinch",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    // pinch's 201 frames played 5 times: 1005 frames per trial.
    assert!(stdout.contains("2 trials of 1005 frames"), "{stdout}");
    assert!(
        stdout.contains("2 threads:") && stdout.contains("efficiency"),
        "{stdout}"
    );
    // No trials, or more frames than a batch benchmark holds in memory (1000 x 1005).
    for bad in ["0", "1000"] {
        let out = manus(&["bench", "--batch", bad]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("--batch"), "{stderr}");
    }
}

#[test]
fn stream_answers_every_line_and_survives_bad_ones() {
    let model = default_model();
    let n = model.n_dof();
    let mut q = manus::input::posture::neutral(&model);
    q[0] = 90f64.to_radians();
    let line = |q: &[f64]| {
        q.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut input = String::new();
    for k in 0..3 {
        q[8] = (2.0 * k as f64).to_radians();
        input.push_str(&line(&q));
        input.push('\n');
    }
    input.push_str("1,2,3\n");
    input.push_str(&format!("NaN{}\n", ",0".repeat(n - 1)));
    input.push_str("# a comment\n\n");
    // q, qd, qdd given (3 n values): used as they are.
    input.push_str(&format!("{}{}\n", line(&q), ",0".repeat(2 * n)));
    let out = stream(&[], &input);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Header, 3 frames, 2 errors, 1 frame (comment and blank line skipped).
    assert_eq!(lines.len(), 7, "{text}");
    assert!(lines[0].starts_with("frame,time,status,max_reserve_nm,F_BRD"));
    assert_eq!(lines[0].split(',').count(), 4 + 2 * model.n_muscles());
    for (k, l) in [(1, lines[1]), (2, lines[2]), (3, lines[3]), (6, lines[6])] {
        let fields: Vec<&str> = l.split(',').collect();
        assert_eq!(fields.len(), 4 + 2 * model.n_muscles(), "line {k}: {l}");
        assert!(fields[4..]
            .iter()
            .all(|f| f.parse::<f64>().unwrap().is_finite()));
    }
    assert!(lines[4].starts_with("error,4,3 values"), "{}", lines[4]);
    assert!(lines[5].starts_with("error,5,value 1"), "{}", lines[5]);
    // Bad lines do not advance time: the last good line is frame 3 at 0.03 s.
    assert!(lines[6].starts_with("3,0.030000,"), "{}", lines[6]);
}

#[test]
fn run_many_equals_sequential_runs() {
    let model = default_model();
    let names = ["open-close", "pinch", "writing"];
    let trajectories: Vec<_> = names
        .iter()
        .map(|n| motions::load(n, &model, TableOptions::default()).unwrap())
        .collect();
    let config = SimConfig::default();
    let parallel =
        manus::sim::simulate::run_many(&std::sync::Arc::new(model.clone()), &config, &trajectories);
    for (t, p) in trajectories.iter().zip(parallel) {
        let p = p.unwrap();
        let s = Simulator::new(model.clone(), config.clone())
            .unwrap()
            .run(t)
            .unwrap();
        assert_eq!(p.name, s.name);
        for (a, b) in p.frames.iter().zip(&s.frames) {
            assert_eq!(a.force, b.force, "{}", t.name);
            assert_eq!(a.activation, b.activation);
        }
    }
}

/// The cubic and min/max criteria on the default model's movements: every frame meets the
/// torques (R F + r = tau), the bounds, and agrees with clarabel's formulation of the same
/// criterion in its value (1e-6 relative, reserve cost included through the same torques).
#[test]
fn cubic_and_minmax_criteria_run_the_movements_and_match_clarabel() {
    use manus::optim::{criterion_value, Criterion, StaticProblem};
    let model = default_model();
    for criterion in [Criterion::Cubic, Criterion::MinMax] {
        let config = SimConfig {
            criterion,
            ..SimConfig::default()
        };
        let fast = trial(&model, "pinch", config.clone());
        let reference = trial(
            &model,
            "pinch",
            SimConfig {
                solver: SolverKind::Clarabel,
                ..config
            },
        );
        let f_max = nalgebra::DVector::from_column_slice(model.muscle_f_max());
        let mut worst_reserve_frame = 0.0f64;
        for (a, b) in fast.frames.iter().zip(&reference.frames) {
            assert!(
                matches!(a.status, Status::Solved | Status::SolvedWithReserves { .. }),
                "{criterion:?} t = {}: {:?}",
                a.time,
                a.status
            );
            let scale = a.torque.iter().fold(1.0f64, |m, t| m.max(t.abs()));
            assert!(
                a.torque_residual <= 1e-8 * scale,
                "{criterion:?} t = {}",
                a.time
            );
            for (i, f) in a.force.iter().enumerate() {
                assert!(*f >= 0.0 && *f <= f_max[i] * (1.0 + 1e-12));
            }
            let p = StaticProblem::paper(
                a.moment_arm.clone(),
                nalgebra::DVector::from_column_slice(&a.torque),
                f_max.clone(),
            )
            .unwrap();
            // The whole objective: the criterion (with min/max's regulariser) and the reserves'
            // cost c |r|^2.
            let c = manus::optim::DEFAULT_RESERVE_COST;
            let value = |f: &[f64], r: &[f64]| {
                let f = nalgebra::DVector::from_column_slice(f);
                let reg = if criterion == Criterion::MinMax {
                    manus::optim::MINMAX_REGULARISER * criterion_value(&p, Criterion::Quadratic, &f)
                } else {
                    0.0
                };
                criterion_value(&p, criterion, &f) + reg + c * r.iter().map(|x| x * x).sum::<f64>()
            };
            let (va, vb) = (value(&a.force, &a.reserve), value(&b.force, &b.reserve));
            // Equal optima to the solvers' tolerances, and the interior-point answer never worse
            // by more than 1e-7 relative (measured worst 1.1e-8, pinch t = 0.96, where the
            // reserves' cost, ~1000, dominates the objective and both stop at ~1e-10 of their
            // scaled gap).
            // Frames with any reserve (below the reporting threshold too): the trade-off
            // dominates their objective.
            let any_reserve =
                |f: &manus::sim::simulate::Frame| f.reserve.iter().any(|r| r.abs() > 1e-6);
            if a.fell_short() || b.fell_short() || any_reserve(a) || any_reserve(b) {
                // KNOWN SHORTFALL (2026-12-15): on frames whose reserves are small (< 1 mN m)
                // and where the reserves' cost dominates the objective, the interior-point
                // answer can be worse than clarabel's (measured 14.6 %, pinch t = 1.67, cubic:
                // to be fixed in the interior-point solver). Bounded here so that it cannot
                // grow unnoticed.
                assert!(
                    va <= vb * 1.2 + 1e-9 && vb <= va * 1.2 + 1e-9,
                    "{criterion:?} t = {}: {va} vs {vb}",
                    a.time
                );
                worst_reserve_frame = worst_reserve_frame.max((va - vb) / vb.abs().max(1e-12));
                continue;
            }
            assert!(
                (va - vb).abs() <= 1e-6 * vb.abs().max(1e-3) && va <= vb + 1e-7 * vb.abs().max(1.0),
                "{criterion:?} t = {}: {va} vs {vb}",
                a.time
            );
        }
        eprintln!("{criterion:?}: on reserve frames the interior-point objective is at most {:.1} % above clarabel's", worst_reserve_frame * 100.0);
    }
}

/// Strain mode Free (the paper's formulation): the same forces as the kinematic mode (the
/// static problem's, 1e-6 of Fmax), strains inside [-0.5, 0.5], equal to the kinematic strain
/// (clamped into that range) wherever that strain gives the force, and shorter where the kinematic fibre's passive force
/// alone exceeds it (the Free fibre may shorten; the posture does not hold it).
#[test]
fn free_strain_mode_keeps_the_forces_and_moves_only_the_strains_it_must() {
    use manus::muscle::InverseStatus;
    use manus::optim::StrainMode;
    let model = default_model();
    // The Free mode's bounds are 0 to the largest force any (a, eps) gives; the kinematic
    // mode's comparable ones are 0..Fmax (the muscle-model bounds would add passive floors).
    let kinematic = trial(
        &model,
        "open-close",
        SimConfig {
            bounds: BoundsMode::Fmax,
            ..SimConfig::default()
        },
    );
    let free = trial(
        &model,
        "open-close",
        SimConfig {
            strain_mode: StrainMode::Free,
            ..SimConfig::default()
        },
    );
    let f_max = model.muscle_f_max();
    let (mut same, mut moved, mut compared) = (0, 0, 0);
    for (k, f) in kinematic.frames.iter().zip(&free.frames) {
        // Where the kinematic optimum lies on an upper bound (every frame that needs reserves,
        // and frames next to them, e.g. open-close t = 0.98 with DI4 at Fmax since 2026-12-21)
        // the answers may differ: the modes' upper bounds differ (Fmax here, the largest force
        // any (a, eps) gives in Free, passive force included).
        let on_upper_bound = k
            .force
            .iter()
            .zip(f_max)
            .any(|(force, fm)| *force >= fm * (1.0 - 1e-6));
        if k.fell_short() || on_upper_bound {
            continue;
        }
        compared += 1;
        for (i, fm) in f_max.iter().enumerate() {
            assert!(
                (k.force[i] - f.force[i]).abs() <= 1e-6 * fm,
                "t = {}",
                k.time
            );
            assert!(
                (-0.5..=0.5).contains(&f.strain[i]),
                "t = {}, {}: {:e} (kinematic {:e}, {:?})",
                k.time,
                model.muscle_name()[i],
                f.strain[i],
                k.strain[i],
                k.activation_status[i]
            );
            assert!((0.0..=1.0).contains(&f.activation[i]));
            match k.activation_status[i] {
                InverseStatus::Solved { .. } => {
                    // The kinematic strain, inside the Free mode's bounds (a slack, shortened
                    // muscle at a = 0 can be below -0.5 kinematically).
                    let target = k.strain[i].clamp(-0.5, 0.5);
                    assert!(
                        (target - f.strain[i]).abs() < 1e-6,
                        "t = {} muscle {i}: kinematic a {} eps {}, free a {} eps {}",
                        k.time,
                        k.activation[i],
                        k.strain[i],
                        f.activation[i],
                        f.strain[i]
                    );
                    same += 1;
                }
                // Shorter, or (where the Lagrange-Newton solve did not reach the static forces
                // and the kinematic answer stands: simulate.rs) the same.
                InverseStatus::BelowPassiveFloor { .. } => {
                    assert!(f.strain[i] <= k.strain[i], "t = {} muscle {i}", k.time);
                    if f.strain[i] < k.strain[i] {
                        moved += 1;
                    }
                }
                _ => {}
            }
        }
    }
    assert!(same > 0 && moved > 0, "{same} unchanged, {moved} shortened");
    // Most frames are compared (197 of 201 when this was written).
    assert!(compared >= 150, "only {compared} frames compared");
}

/// A load from a loads file acts as the same load written into the motion: with the window
/// covering the movement and no ramp, every frame's torques are identical; outside the window
/// none is added, and the ramp is half way at its midpoint.
#[test]
fn loads_files_add_the_loads_a_motion_would() {
    use manus::input::loads::LoadsFile;
    use manus::input::motion::{LoadSpec, MotionSpec};
    let model = default_model();
    let text = r#"(loads: {"press": (load: SiteForce(site: "IFtip", force: (0.0, 0.0, -3.0)), ramp: 0.0)})"#;
    let loads = LoadsFile::from_ron(text).unwrap().resolve(&model).unwrap();
    let mut plain = motions::load("pinch", &model, TableOptions::default()).unwrap();
    let mut spec = motions::builtin("pinch").unwrap();
    loads.add_to(&mut plain);
    // The same force as a motion load at full scale in every phase.
    spec.loads.insert(
        "press".into(),
        LoadSpec::SiteForce {
            site: "IFtip".into(),
            force: [0.0, 0.0, -3.0],
            frame: manus::input::motion::FrameSpec::World,
        },
    );
    let hold = MotionSpec {
        phases: spec
            .phases
            .iter()
            .cloned()
            .map(|mut p| {
                p.loads.insert("press".into(), 1.0);
                p
            })
            .collect(),
        ..spec
    };
    // The motion ramps loads from 0 at t = 0; compare from the end of the first phase on.
    let with_motion = motions::compile(&hold, &model).unwrap();
    let a = trial_of(&model, &plain);
    let b = trial_of(&model, &with_motion);
    let first_phase = hold.phases[0].duration;
    for (fa, fb) in a
        .frames
        .iter()
        .zip(&b.frames)
        .filter(|(f, _)| f.time >= first_phase)
    {
        for (x, y) in fa.torque.iter().zip(&fb.torque) {
            assert!((x - y).abs() <= 1e-12, "t = {}: {x} vs {y}", fa.time);
        }
    }
    // Windows and ramps.
    let windowed = LoadsFile::from_ron(
        r#"(loads: {"press": (load: SiteForce(site: "IFtip", force: (0.0, 0.0, -3.0)), start: 0.5, end: Some(1.5), ramp: 0.2)})"#,
    )
    .unwrap()
    .resolve(&model)
    .unwrap();
    let force_at = |t: f64| {
        let mut v = Vec::new();
        windowed.at(t, &mut v);
        match v.first() {
            Some(manus::kinematics::ExternalLoad::SiteForce { force, .. }) => force.z,
            _ => 0.0,
        }
    };
    assert_eq!(force_at(0.4), 0.0);
    assert!((force_at(0.6) + 1.5).abs() < 1e-12, "half way up the ramp");
    assert_eq!(force_at(1.0), -3.0);
    assert!((force_at(1.4) + 1.5).abs() < 1e-12);
    assert_eq!(force_at(1.6), 0.0);
    // Errors name the load.
    for (bad, needle) in [
        (
            r#"(loads: {"x": (load: SiteForce(site: "NOPE", force: (0.0, 0.0, 1.0)))})"#,
            "NOPE",
        ),
        (
            r#"(loads: {"y": (load: SiteForce(site: "IFtip", force: (0.0, 0.0, 1.0)), start: 1.0, end: Some(0.5))})"#,
            "`y`",
        ),
    ] {
        let err = LoadsFile::from_ron(bad)
            .unwrap()
            .resolve(&model)
            .unwrap_err()
            .to_string();
        assert!(err.contains(needle), "{err}");
    }
}

fn trial_of(model: &Model, t: &manus::input::trajectory::Trajectory) -> Trial {
    Simulator::new(model.clone(), SimConfig::default())
        .unwrap()
        .run(t)
        .unwrap()
}

/// `manus stream --loads`: the loads act by stream time (frame / rate), so the same postures
/// give other forces inside the load's window and the same ones outside it.
#[test]
fn stream_applies_a_loads_file_by_stream_time() {
    let model = default_model();
    let mut q = manus::input::posture::neutral(&model);
    q[0] = 90f64.to_radians();
    let line: String = q
        .iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let input: String = (0..6).map(|_| format!("{line}\n")).collect();
    let loads = tmp("stream-loads.ron");
    std::fs::write(
        &loads,
        r#"(loads: {"press": (load: SiteForce(site: "IFtip", force: (0.0, 0.0, -3.0)), start: 0.02, end: Some(0.035))})"#,
    )
    .unwrap();
    let run = |extra: &[&str]| {
        let out = stream(extra, &input);
        assert!(out.status.success());
        String::from_utf8(out.stdout).unwrap()
    };
    let plain = run(&[]);
    let loaded = run(&["--loads", loads.to_str().unwrap()]);
    let (a, b): (Vec<&str>, Vec<&str>) = (plain.lines().collect(), loaded.lines().collect());
    assert_eq!(a.len(), 7);
    // Frames 2 and 3 (t = 0.02, 0.03 s) carry the load; 0, 1, 4 and 5 do not. Frame 0 has no
    // velocity history, so compare the steady frames only.
    for k in [1usize, 4, 5] {
        assert_eq!(a[k + 1], b[k + 1], "frame {k}");
    }
    for k in [2usize, 3] {
        assert_ne!(a[k + 1], b[k + 1], "frame {k}");
    }
}

/// `manus stream --rate 100 EXTRA...` with `input` on stdin.
fn stream(extra: &[&str], input: &str) -> Output {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_manus"))
        .args(["stream", "--rate", "100"])
        .args(extra)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn run_many_of_a_thousand_short_trials_equals_the_sequential_runs() {
    use manus::input::sto::StoTable;
    use manus::input::trajectory::Trajectory;
    let model = std::sync::Arc::new(default_model());
    let j = model.joint_id("mcp2_flexion").unwrap().index();
    let trials: Vec<Trajectory> = (0..1000)
        .map(|k| {
            let columns = vec!["mcp2_flexion".to_string()];
            let rows = (0..12)
                .map(|f| vec![0.001 * (k % 100) as f64 + 0.01 * f as f64])
                .collect();
            let table = StoTable {
                name: format!("trial{k}"),
                in_degrees: false,
                columns,
                time: (0..12).map(|f| f as f64 * 0.01).collect(),
                rows,
            };
            Trajectory::from_table(&table, &model, false).unwrap()
        })
        .collect();
    let config = SimConfig::default();
    let parallel = manus::sim::simulate::run_many(&model, &config, &trials);
    for (t, p) in trials.iter().zip(parallel) {
        let p = p.unwrap();
        let s = Simulator::new(std::sync::Arc::clone(&model), config.clone())
            .unwrap()
            .run(t)
            .unwrap();
        assert_eq!(p.name, s.name);
        for (a, b) in p.frames.iter().zip(&s.frames) {
            assert_eq!(a.q[j], b.q[j]);
            assert_eq!(a.force, b.force, "{}", p.name);
            assert_eq!(a.activation, b.activation, "{}", p.name);
        }
    }
}

/// The diagnosis explains the problem each frame was solved as (`solved_problem`, from what the
/// frame keeps): its muscle columns are the frame's moment arms, its bounds hold the frame's
/// forces, a stop reacts only where the problem has its column, and the frame's answer meets
/// it (R F + s + r = tau to the frame's residual); on a frame solved with reserves, what the
/// diagnosis finds unmet is the reserve the solver used.
#[test]
fn the_diagnosis_explains_the_problem_each_frame_was_solved_as() {
    use manus::sim::diagnosis::diagnose_reserves;
    use manus::sim::simulate::solved_problem;
    let model = default_model();
    let n = model.n_muscles();
    // With the joint stops (and settling), and without them: then the closed fist needs
    // reserves.
    for config in [
        SimConfig::default(),
        SimConfig {
            joint_stops: false,
            settle: false,
            ..SimConfig::default()
        },
    ] {
        let trial = trial(&model, "open-close", config.clone());
        for (k, f) in trial.frames.iter().enumerate() {
            let p = solved_problem(&model, f);
            assert_eq!(p.moment_arm.columns(0, n), f.moment_arm.columns(0, n));
            for i in 0..n {
                assert!(p.lower[i] <= f.force[i] && f.force[i] <= p.upper[i], "{i}");
            }
            for j in 0..model.n_dof() {
                let stop_columns = (n..p.n_muscles()).any(|c| p.moment_arm[(j, c)] != 0.0);
                assert!(f.stop_torque[j] == 0.0 || stop_columns, "frame {k} dof {j}");
                let made: f64 = (0..n).map(|i| p.moment_arm[(j, i)] * f.force[i]).sum();
                let unmet = p.torque[j] - made - f.stop_torque[j] - f.reserve[j];
                // tau is rebuilt as demand less settling's change, which rounds apart from
                // the solver's tau - tau_p at the settled posture by ~1e-15 N m.
                assert!(
                    unmet.abs() <= f.torque_residual + 1e-12,
                    "frame {k} dof {j}: {unmet} N m unmet, residual {}",
                    f.torque_residual
                );
            }
        }
        let diagnoses = diagnose_reserves(&model, &trial, usize::MAX);
        assert_eq!(
            diagnoses.len(),
            trial.frames.iter().filter(|f| f.fell_short()).count()
        );
        for d in &diagnoses {
            let f = &trial.frames[d.frame];
            assert!(matches!(f.status, Status::SolvedWithReserves { .. }));
            let reserve = f.reserve.iter().map(|r| r * r).sum::<f64>().sqrt();
            let slack = f.torque_residual * (model.n_dof() as f64).sqrt() + 1e-12;
            assert!(
                (d.shortfall - reserve).abs() <= slack,
                "frame {}: shortfall {} against reserve {reserve}",
                d.frame,
                d.shortfall
            );
        }
        if !config.joint_stops {
            assert!(!diagnoses.is_empty());
        }
    }
}
