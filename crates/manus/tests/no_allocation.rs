//! `Simulator::step` with the fast solver allocates nothing: counted by stats_alloc's instrumented
//! system allocator (this test binary only).

use std::alloc::System;

use manus::anatomy::default_model;
use manus::motions::{self, TableOptions};
use manus::optim::Status;
use manus::simulate::{SimConfig, Simulator};
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

#[test]
fn a_step_allocates_nothing() {
    let model = default_model();
    let t = motions::load("open-close", &model, TableOptions::default()).unwrap();
    let mut sim = Simulator::new(&model, SimConfig::default()).unwrap();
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
        assert!(!matches!(status, Status::FellBack), "frame {k}");
    }
    assert!(per_step.iter().all(|&n| n == 0), "{per_step:?}");
}
