//! Why a frame needed reserve torques: the static problem the frame was solved as
//! ([`solved_problem`]: the frame's moment arms, demand, force bounds and the stops it rested
//! on, as the frame keeps them) put to [`manus_optim::reach`], which projects its torques onto
//! what the muscles can make and proves a lower bound on any reserve that closes the gap. The
//! diagnosis explains the frame that was solved (its bounds, its stops, its settled posture):
//! nothing is recomputed beside the simulator.

use manus_optim::{Reach, ReachCause, StaticProblem};

use crate::anatomy::Model;
use crate::sim::simulate::{solved_problem, Frame, Trial};

/// Why one frame needed reserve torques, or was infeasible without them ([`diagnose_reserves`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReserveDiagnosis {
    /// Index of the frame in its trial.
    pub frame: usize,
    /// The distances, the direction and the certified lower bound (see [`manus_optim::reach`]).
    pub reach: Reach,
    /// What keeps the muscles from the torques, at [`manus_optim::RESERVE_THRESHOLD`].
    pub cause: ReachCause,
    /// |tau - tau_p - tau_s - R F|_2 for the frame's forces and stop reactions [N m]: the
    /// reserve torque used, or (without reserves) the torque the forces leave unmet. At least
    /// `reach.certified_bound`, by the certificate.
    pub shortfall: f64,
}

/// Most frames [`diagnose_reserves`] diagnoses by default (`manus simulate`): about a second of
/// conic solves on two cores. Longer movements get evenly spaced frames.
pub const MAX_DIAGNOSED_FRAMES: usize = 500;

/// Diagnoses the frames of `trial` whose static solve used reserve torques
/// (`SolvedWithReserves`) or, without reserves, found no forces that make the torques
/// (`Infeasible`): how far its torques are from what the muscles can make within the frame's
/// force bounds, whether the gap is one of geometry (outside the moment arms' cone) or of
/// capacity, and a certified lower bound on any reserve torque that closes it. Two small
/// conic problems per frame (clarabel, a few milliseconds; frames in parallel with rayon), so
/// at most `limit` frames, evenly spaced over those with reserves: every s-th, s the smallest
/// power of two that leaves at most `limit` (all when there are fewer; the frames a
/// `ResultSink` of `crate::output::sink` keeps); frames it cannot solve are left out. In frame order.
pub fn diagnose_reserves(model: &Model, trial: &Trial, limit: usize) -> Vec<ReserveDiagnosis> {
    let short: Vec<(usize, &Frame)> = trial
        .frames
        .iter()
        .enumerate()
        .filter(|(_, f)| f.fell_short())
        .collect();
    let mut stride = 1usize;
    while short.len().div_ceil(stride) > limit.max(1) {
        stride *= 2;
    }
    let chosen: Vec<(usize, &Frame)> = short.into_iter().step_by(stride).collect();
    diagnose_frames(model, &chosen)
}

/// [`diagnose_reserves`] of the given frames (index in the run, frame), in that order.
pub fn diagnose_frames(model: &Model, frames: &[(usize, &Frame)]) -> Vec<ReserveDiagnosis> {
    use rayon::prelude::*;
    frames
        .par_iter()
        .filter_map(|&(k, f)| {
            // The frame's problem without reserves: how far the muscles alone fall short.
            let p = solved_problem(model, f);
            let reach = manus_optim::reach(&p)?;
            Some(ReserveDiagnosis {
                frame: k,
                cause: reach.cause(manus_optim::RESERVE_THRESHOLD),
                shortfall: shortfall(&p, f),
                reach,
            })
        })
        .collect()
}

/// |tau - R F - tau_s|_2 of frame `f`'s problem `p` [N m]: its torques less what its muscles'
/// forces and its stops' reactions make.
fn shortfall(p: &StaticProblem, f: &Frame) -> f64 {
    (0..p.n_dof())
        .map(|j| {
            let made: f64 = (0..f.force.len())
                .map(|i| p.moment_arm[(j, i)] * f.force[i])
                .sum();
            (p.torque[j] - made - f.stop_torque[j]).powi(2)
        })
        .sum::<f64>()
        .sqrt()
}
