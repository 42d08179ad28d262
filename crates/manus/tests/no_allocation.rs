//! `Simulator::step` with the fast solvers (dual for the quadratic criterion, interior-point for
//! the cubic and min/max) allocates nothing: counted by stats_alloc's instrumented
//! system allocator (this test binary only). The binary has no test harness
//! (`harness = false` in Cargo.toml): the harness's threads allocate at times of their own, and
//! the counter counts every thread, so the steps run on the main thread with no other.

use std::alloc::System;

use manus::anatomy::default_model;
use manus::input::motions::{self, TableOptions};
use manus::optim::{Criterion, Status};
use manus::sim::simulate::{SimConfig, Simulator};
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

fn main() {
    for criterion in [Criterion::Quadratic, Criterion::Cubic, Criterion::MinMax] {
        steps_allocate_nothing(SimConfig {
            criterion,
            ..SimConfig::default()
        });
    }
    println!("a_step_allocates_nothing ... ok (quadratic, cubic, min/max on open-close)");
    motion_samples_allocate_nothing();
    println!("a_motion_sample_allocates_nothing ... ok (every built-in motion, strokes included)");
}

/// Sampling a compiled motion (the analytic path `manus simulate` streams frames from),
/// strokes through via-points included, allocates nothing per frame.
fn motion_samples_allocate_nothing() {
    let model = default_model();
    for (name, _) in motions::BUILTIN {
        let spec = motions::builtin(name).unwrap();
        let motion = manus::input::motion::Motion::compile(&spec, &model).unwrap();
        let mut sample = motion.new_sample();
        let region = Region::new(GLOBAL);
        for k in 0..motion.n_frames() {
            motion.sample_frame(k, &mut sample);
        }
        let change = region.change();
        assert_eq!(change.allocations + change.reallocations, 0, "{name}");
    }
}

fn steps_allocate_nothing(config: SimConfig) {
    let model = default_model();
    let t = motions::load("open-close", &model, TableOptions::default()).unwrap();
    let mut sim = Simulator::new(model.clone(), config.clone()).unwrap();
    let mut per_step = Vec::with_capacity(t.n_frames());
    for k in 0..t.n_frames() {
        let region = Region::new(GLOBAL);
        let frame = sim
            .step(t.time[k], &t.q[k], &t.qd[k], &t.qdd[k], &t.loads[k])
            .unwrap();
        let status = frame.status;
        let change = region.change();
        per_step.push(change.allocations + change.reallocations);
        // A fallback to clarabel would allocate; it must not be needed here.
        assert!(
            !matches!(status, Status::FellBack),
            "{:?} frame {k}",
            config.criterion
        );
    }
    assert!(
        per_step.iter().all(|&n| n == 0),
        "{:?}: {per_step:?}",
        config.criterion
    );
}
