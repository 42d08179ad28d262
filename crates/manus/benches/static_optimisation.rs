//! Static optimisation benchmark: every method on the same recorded trajectories.
//!
//! - `open-close`: the paper's movement on the default model (hand38, 201 frames): R and tau
//!   from the kinematics and inverse dynamics of each frame.
//! - `random`: 2000 frames of a hand-sized problem (24 x 38, 1-5 nonzeros per column), R and the
//!   target forces varying smoothly so that the active set changes.
//!
//! Methods: clarabel rebuilt each frame, clarabel kept across frames (data updates), the fast
//! dual solver warm-started and cold, and the activation stage (inversion of every muscle's
//! force through the Hill model); and for the cubic and min/max criteria the interior-point
//! solver (and, on open-close, clarabel's formulation of them, built per frame). Criterion times whole trajectories; the per-frame median and
//! p99 are printed from a separate timed pass. Run:
//! `cargo bench -p manus --bench static_optimisation`.

use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use manus::input::motion::{Motion, MotionSpec};
use manus::kinematics::{inverse_dynamics, kinematics_at, DynamicsData, KinematicsData};
use manus::muscle::{MuscleConstants, MuscleParams};
use manus::optim::activation::{activation_strain, MuscleActivation};
use manus::optim::{
    clarabel_solve_criterion, ClarabelSolver, Criterion as Criterion_, DualSolver, InteriorSolver,
    StaticProblem, StaticSolution,
};
use nalgebra::{DMatrix, DVector, Vector3};

struct Trajectory {
    name: &'static str,
    frames: Vec<StaticProblem>,
    /// For the activation stage: per frame the musculotendon lengths.
    lengths: Vec<Vec<f64>>,
    params: Vec<MuscleParams>,
}

fn open_close() -> Trajectory {
    let model = manus::anatomy::default_model();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/motions/open-close.ron"),
    )
    .expect("fixture");
    let motion = Motion::compile(&MotionSpec::from_ron(&text).expect("parses"), &model)
        .expect("fits hand38");
    let mut kin = KinematicsData::new(&model);
    let mut dy = DynamicsData::new(&model);
    let mut s = motion.new_sample();
    let g = Vector3::new(0.0, 0.0, -9.81);
    let f_max = DVector::from_column_slice(model.muscle_f_max());
    let (mut frames, mut lengths) = (Vec::new(), Vec::new());
    for k in 0..motion.n_frames() {
        motion.sample_frame(k, &mut s);
        kinematics_at(&model, &mut kin, &s.q).expect("in range");
        inverse_dynamics(&model, &kin, &mut dy, &s.qd, &s.qdd, &g, &s.loads).expect("fits");
        let p = StaticProblem::paper(
            kin.moment_arm().clone(),
            DVector::from_column_slice(dy.torque()),
            f_max.clone(),
        )
        .expect("valid");
        frames.push(p.with_reserves(manus::optim::DEFAULT_RESERVE_COST));
        lengths.push(kin.muscle_length().to_vec());
    }
    let params = (0..model.n_muscles())
        .map(|m| MuscleParams {
            f_max: model.muscle_f_max()[m],
            optimal_fiber_length: model.muscle_optimal_fiber_length()[m],
            tendon_slack_length: model.muscle_tendon_slack_length()[m],
            pennation: model.muscle_pennation()[m],
            ia: model.muscle_ia()[m],
        })
        .collect();
    Trajectory {
        name: "open-close (hand38, 201 frames)",
        frames,
        lengths,
        params,
    }
}

fn random() -> Trajectory {
    let (m, n) = (24, 38);
    let mut seed = 0x5eed_u64;
    let mut next = || {
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut r0 = DMatrix::zeros(m, n);
    let mut r1 = DMatrix::zeros(m, n);
    for i in 0..n {
        for _ in 0..1 + (next() * 5.0) as usize {
            let j = (next() * m as f64) as usize % m;
            let sign = if next() < 0.5 { -1.0 } else { 1.0 };
            r0[(j, i)] = sign * (0.005 + 0.015 * next());
            r1[(j, i)] = 0.003 * (next() - 0.5);
        }
    }
    let f_max = DVector::from_fn(n, |_, _| 20.0 + 980.0 * next());
    let phase: Vec<f64> = (0..n).map(|_| std::f64::consts::TAU * next()).collect();
    let frames = (0..2000)
        .map(|k| {
            let t = k as f64 * 0.01;
            let r = &r0 + &r1 * (t * 1.3).sin();
            // Target forces that come and go (active set changes).
            let f = DVector::from_fn(n, |i, _| {
                f_max[i] * (0.25 + 0.4 * (t * 2.0 + phase[i]).sin()).max(0.0)
            });
            let tau = &r * f;
            StaticProblem::paper(r, tau, f_max.clone())
                .expect("valid")
                .with_reserves(manus::optim::DEFAULT_RESERVE_COST)
        })
        .collect();
    Trajectory {
        name: "random (24 x 38, 2000 frames)",
        frames,
        lengths: Vec::new(),
        params: Vec::new(),
    }
}

type Method = fn(&Trajectory, &mut DualSolver, &mut ClarabelSolver, &mut StaticSolution, usize);

fn fast_warm(
    t: &Trajectory,
    f: &mut DualSolver,
    _: &mut ClarabelSolver,
    out: &mut StaticSolution,
    k: usize,
) {
    f.solve(&t.frames[k], out);
}
fn fast_cold(
    t: &Trajectory,
    f: &mut DualSolver,
    _: &mut ClarabelSolver,
    out: &mut StaticSolution,
    k: usize,
) {
    f.reset();
    f.solve(&t.frames[k], out);
}
fn clarabel_kept(
    t: &Trajectory,
    _: &mut DualSolver,
    c: &mut ClarabelSolver,
    out: &mut StaticSolution,
    k: usize,
) {
    c.solve(&t.frames[k], out);
}
fn clarabel_rebuilt(
    t: &Trajectory,
    _: &mut DualSolver,
    c: &mut ClarabelSolver,
    out: &mut StaticSolution,
    k: usize,
) {
    c.solve_rebuilt(&t.frames[k], out);
}

const METHODS: [(&str, Method); 4] = [
    ("clarabel rebuilt", clarabel_rebuilt),
    ("clarabel kept", clarabel_kept),
    ("fast warm", fast_warm),
    ("fast cold", fast_cold),
];

fn per_frame_table(t: &Trajectory) {
    let (m, n) = (t.frames[0].n_dof(), t.frames[0].n_muscles());
    eprintln!("\n{}: per-frame time [us]", t.name);
    let mut medians = Vec::new();
    for (name, method) in METHODS {
        let (mut fast, mut clar) = (DualSolver::new(m, n), ClarabelSolver::new(m, n, true));
        let mut out = StaticSolution::zeros(m, n);
        let mut times = Vec::with_capacity(t.frames.len());
        let (mut iterations, mut with_reserves) = (0, 0);
        for k in 0..t.frames.len() {
            let start = Instant::now();
            method(t, &mut fast, &mut clar, &mut out, k);
            times.push(start.elapsed().as_secs_f64() * 1e6);
            iterations += out.iterations;
            if matches!(out.status, manus::optim::Status::SolvedWithReserves { .. }) {
                with_reserves += 1;
            }
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let p99 = times[(times.len() * 99) / 100];
        medians.push(median);
        eprintln!(
            "  {name:<18} median {median:>9.2}  p99 {p99:>9.2}  ({:.1} iterations per frame, {with_reserves} frames with reserves)",
            iterations as f64 / t.frames.len() as f64
        );
    }
    eprintln!(
        "  clarabel kept / fast warm (medians): {:.1}x",
        medians[1] / medians[2]
    );
    for criterion in [Criterion_::Cubic, Criterion_::MinMax] {
        let mut solver = InteriorSolver::new(m, n, criterion);
        let mut out = StaticSolution::zeros(m, n);
        let mut times = Vec::with_capacity(t.frames.len());
        let mut iterations = 0;
        for frame in &t.frames {
            let start = Instant::now();
            solver.solve(frame, &mut out);
            times.push(start.elapsed().as_secs_f64() * 1e6);
            iterations += out.iterations;
        }
        times.sort_by(f64::total_cmp);
        eprintln!(
            "  {:<18} median {:>9.2}  p99 {:>9.2}  ({:.1} iterations per frame)",
            format!("interior {criterion:?}"),
            times[times.len() / 2],
            times[(times.len() * 99) / 100],
            iterations as f64 / t.frames.len() as f64
        );
        if t.name.starts_with("open-close") {
            let mut times = Vec::with_capacity(t.frames.len());
            for frame in &t.frames {
                let start = Instant::now();
                clarabel_solve_criterion(frame, criterion, &mut out);
                times.push(start.elapsed().as_secs_f64() * 1e6);
            }
            times.sort_by(f64::total_cmp);
            eprintln!(
                "  {:<18} median {:>9.2}  p99 {:>9.2}",
                format!("clarabel {criterion:?}"),
                times[times.len() / 2],
                times[(times.len() * 99) / 100]
            );
        }
    }
    if !t.params.is_empty() {
        // The activation stage on the fast solver's forces.
        let (mut fast, mut out) = (DualSolver::new(m, n), StaticSolution::zeros(m, n));
        let c = MuscleConstants::PAPER;
        let mut acts = vec![
            MuscleActivation {
                activation: 0.0,
                strain: 0.0,
                status: manus::muscle::InverseStatus::InvalidInput
            };
            n
        ];
        let mut times = Vec::new();
        for k in 0..t.frames.len() {
            fast.solve(&t.frames[k], &mut out);
            let start = Instant::now();
            activation_strain(
                &t.params,
                &t.lengths[k],
                out.force.as_slice(),
                &c,
                &mut acts,
            );
            times.push(start.elapsed().as_secs_f64() * 1e6);
        }
        times.sort_by(f64::total_cmp);
        eprintln!(
            "  {:<18} median {:>9.2}  p99 {:>9.2}",
            "activation stage",
            times[times.len() / 2],
            times[(times.len() * 99) / 100]
        );
    }
}

fn bench(c: &mut Criterion) {
    for t in [open_close(), random()] {
        per_frame_table(&t);
        let (m, n) = (t.frames[0].n_dof(), t.frames[0].n_muscles());
        let mut group = c.benchmark_group(format!("static_optimisation/{}", t.name));
        group.sample_size(10);
        for (name, method) in METHODS {
            group.bench_function(name, |b| {
                let (mut fast, mut clar) = (DualSolver::new(m, n), ClarabelSolver::new(m, n, true));
                let mut out = StaticSolution::zeros(m, n);
                b.iter(|| {
                    for k in 0..t.frames.len() {
                        method(&t, &mut fast, &mut clar, &mut out, k);
                    }
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
