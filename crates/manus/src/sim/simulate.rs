//! The simulator: one frame of a movement in, every muscle's force, activation and strain out.
//!
//! Per frame: forward kinematics -> muscle paths and moment arms R -> inverse dynamics tau ->
//! passive joint moments tau_p -> static forces (min sum (F_i/Fmax_i)^2 s.t.
//! R F + tau_p + tau_s (+ reserves) = tau, the paper's eq. 1-2, or the cubic or min/max
//! criterion: [`SimConfig::criterion`]; tau_s the reactions of the joint stops the posture
//! rests on, [`SimConfig::joint_stops`]) ->
//! activations and strains (the paper's section 4, strain mode `Kinematic`, see
//! [`manus_optim::activation`]). [`Simulator`] owns every buffer, so [`Simulator::step`]
//! allocates nothing; the fast solver is warm-started from the previous step.
//!
//! The quadratic criterion's fast path is the dual solver; the cubic and min/max criteria use
//! the interior-point solver (allocation-free as well), with clarabel as their reference.

use std::sync::Arc;
use std::time::{Duration, Instant};

use manus_muscle::{InverseStatus, MuscleConstants, MuscleParams};
use manus_optim::activation::{activation_strain, muscle_bounds, MuscleActivation};
use manus_optim::{
    Criterion, LagrangeNewton, StaticProblem, StaticSolution, StaticStage, Status, StrainMode,
};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::anatomy::Model;
use crate::common_error::{read_text, CommonError};
use crate::input::loads::Loads;
use crate::input::motions::{FrameSource, MotionLoadError};
use crate::input::trajectory::Trajectory;
use crate::kinematics::dynamics::DynamicsError;
use crate::kinematics::{
    forward, inverse_dynamics, muscle_paths, passive_torques, DynamicsData, ExternalLoad,
    KinematicsData, PostureError,
};

pub use manus_optim::SolverKind;

/// Force bounds of the static problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum BoundsMode {
    /// 0 <= F <= Fmax, the paper's eq. 2 as written. A force below a stretched muscle's
    /// passive floor then gets a = 0 and activation status `BelowPassiveFloor`: the reported
    /// force is not one the Hill model can make at that length.
    Fmax,
    /// From the muscle model at the frame's lengths: the passive floor F(a = 0) to the largest
    /// force at a = 1, so that every force has an activation (posture-dependent bounds). The
    /// default: the paper's section 4 formulation (forces come from the muscle model), and
    /// physically consistent (every force is the Hill model's at the reported activation and
    /// strain). The shipped models' passive joint moments leave out what their own muscles'
    /// passive force makes, so it is not counted twice (fixtures/models/README.md).
    #[default]
    Muscle,
}

manus_optim::option_names!(BoundsMode, "bounds mode", { Muscle => "muscle", Fmax => "fmax" });

/// Everything that configures a simulation; RON-loadable (`manus simulate --config FILE`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Gravity in the model's world frame [m/s^2].
    pub gravity: [f64; 3],
    pub solver: SolverKind,
    /// What the static optimisation minimises (the paper's quadratic by default).
    pub criterion: Criterion,
    /// How activations and strains are found: `Kinematic` (strain from the posture, the
    /// default) or `Free` (the paper's formulation: strain free in [-0.5, 0.5], the forces'
    /// bounds then 0 to the largest force any (a, eps) gives, the pair nearest the kinematic
    /// strain, by [`LagrangeNewton`]; not allocation-free).
    pub strain_mode: StrainMode,
    pub bounds: BoundsMode,
    /// Cost of the per-DoF reserve torque generators (`None`: no reserves; infeasible frames are
    /// then reported with their residual). Default [`manus_optim::DEFAULT_RESERVE_COST`].
    pub reserve_cost: Option<f64>,
    /// Whether a joint resting on a stop of its range (the model's `JointSpec::stop`, within
    /// `manus_anatomy::STOP_BAND` of it) may take the stop's one-sided reaction (default), as a
    /// real joint at the end of its range does; `false` makes the muscles hold every torque
    /// there, as the paper's formulation does (it has no stops).
    pub joint_stops: bool,
    /// Whether a joint the model lets settle (`JointSpec::settle`) may come to rest on a stop
    /// of its range within its reach (default): the frame is then solved with the joint at
    /// the stop; `false` holds every joint at the movement's angle.
    pub settle: bool,
    /// The muscle model's shared constants (gamma, b1, b2, operating range); the paper's by
    /// default ([`MuscleConstants::PAPER`], each cited). Written into a result's summary only
    /// where they are not the paper's.
    #[serde(skip_serializing_if = "is_paper")]
    pub muscle_constants: MuscleConstants,
}

fn is_paper(c: &MuscleConstants) -> bool {
    *c == MuscleConstants::PAPER
}

/// How much cheaper a moment is for a stop than for the strongest muscle at its joint. A stop's
/// reaction s counts in the static problem's criterion as (s / S)^2 beside the muscles'
/// (F_i / Fmax_i)^2, with S = STOP_PRICE x the larger of the frame's demand at the joint and the
/// largest moment a muscle can make there (max_i Fmax_i |R_ji|): a moment then costs the stop
/// 1/10,000 of what it costs that muscle alone, so the muscles leave to the stop whatever it
/// can take (they keep about 1e-4 of it): the reaction of a rigid stop, which no muscle pays
/// for, while the problem stays strictly convex (as the solvers need) and well scaled on any
/// model (a finger's muscles make at most about 2 N m at a finger joint, an elbow's tens).
/// S is also the reaction's bound, which it does not reach: the reaction is at most the demand
/// plus what every muscle crossing the joint can make against it, below S unless a hundred or
/// more muscles cross the joint.
pub const STOP_PRICE: f64 = 100.0;

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            gravity: [0.0, 0.0, -9.81],
            solver: SolverKind::Fast,
            criterion: Criterion::Quadratic,
            strain_mode: StrainMode::Kinematic,
            bounds: BoundsMode::Muscle,
            reserve_cost: Some(manus_optim::DEFAULT_RESERVE_COST),
            joint_stops: true,
            settle: true,
            muscle_constants: MuscleConstants::PAPER,
        }
    }
}

impl SimConfig {
    /// Reads a RON config file ([`SimConfig::from_ron`]).
    pub fn read(path: &std::path::Path) -> Result<SimConfig, CommonError> {
        SimConfig::from_ron(&read_text(path)?).map_err(|e| CommonError::invalid_file(path, e))
    }

    /// Parses a RON configuration; missing fields take their defaults.
    pub fn from_ron(text: &str) -> Result<SimConfig, ConfigError> {
        let c: SimConfig = ron::from_str(text).map_err(ConfigError::Syntax)?;
        c.check()?;
        Ok(c)
    }

    /// Checks the numbers (finite gravity, a positive finite reserve cost).
    pub fn check(&self) -> Result<(), ConfigError> {
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(ConfigError::Invalid {
                setting: "gravity",
                reason: format!("{:?} must be three finite numbers", self.gravity),
            });
        }
        if let Some(c) = self.reserve_cost {
            if !(c.is_finite() && c > 0.0) {
                return Err(ConfigError::Invalid {
                    setting: "reserve_cost",
                    reason: format!("{c} must be a positive number (or None for no reserves)"),
                });
            }
        }
        Ok(())
    }
}

/// A configuration that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The RON text does not parse as a `SimConfig`.
    #[error("simulation config: {0}")]
    Syntax(ron::error::SpannedError),
    /// A setting's value cannot be used.
    #[error("simulation config: {setting} {reason}")]
    Invalid {
        setting: &'static str,
        reason: String,
    },
}

/// A frame that cannot be simulated, naming the frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("frame {frame} (t = {time} s): {source}")]
    Posture {
        frame: usize,
        time: f64,
        source: PostureError,
    },
    #[error("frame {frame} (t = {time} s): {source}")]
    Dynamics {
        frame: usize,
        time: f64,
        source: DynamicsError,
    },
    #[error("frame {frame} (t = {time} s): the static problem is invalid: {source}")]
    Problem {
        frame: usize,
        time: f64,
        source: manus_optim::ProblemError,
    },
}

impl SimError {
    /// A frame's posture error, as this error of frame `frame` at `time` [s].
    fn posture(frame: usize, time: f64) -> impl FnOnce(PostureError) -> SimError {
        move |source| SimError::Posture {
            frame,
            time,
            source,
        }
    }

    /// A frame's inverse-dynamics error, as this error of frame `frame` at `time` [s].
    fn dynamics(frame: usize, time: f64) -> impl FnOnce(DynamicsError) -> SimError {
        move |source| SimError::Dynamics {
            frame,
            time,
            source,
        }
    }
}

/// Wall time of each stage of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Forward kinematics, muscle paths and moment arms.
    pub kinematics: Duration,
    pub inverse_dynamics: Duration,
    pub static_optimisation: Duration,
    pub activation: Duration,
}

impl StageTimes {
    pub fn total(&self) -> Duration {
        self.kinematics + self.inverse_dynamics + self.static_optimisation + self.activation
    }
}

/// The result of one frame. Vectors are per DoF (q, tau, reserve) or per muscle. Where a
/// settling joint drifted (`drift` not all zero), the inverse-dynamics torques, lengths and
/// moment arms are those of the settled posture `q + drift`, where the frame balances.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// [s]
    pub time: f64,
    /// [rad]
    pub q: Vec<f64>,
    /// Inverse-dynamics torques [N m].
    pub torque: Vec<f64>,
    /// Passive joint moments tau_p(q, qd) [N m] (ligaments, capsule: `JointSpec::passive`);
    /// zero at joints without one. The muscles, stops and reserves make
    /// `torque - passive_torque`.
    pub passive_torque: Vec<f64>,
    /// The reactions of the joint stops the posture rests on [N m] (`JointSpec::stop`; + in the
    /// DoF's direction: positive at a lower end, negative at an upper), zero elsewhere.
    pub stop_torque: Vec<f64>,
    /// How far each DoF settled from the movement's angle [rad] (`JointSpec::settle`: onto a
    /// stop within its reach), zero at the others: the hand's posture is `q + drift`.
    pub drift: Vec<f64>,
    /// What the drift changes the passive moments by [N m]: tau_p(q + drift) - tau_p(q), at
    /// every joint its passive elements and bands reach (zero where nothing drifted). The
    /// muscles, stops and reserves make `torque - passive_torque - settle_torque`.
    pub settle_torque: Vec<f64>,
    /// Musculotendon lengths [m].
    pub length: Vec<f64>,
    /// Moment arms r = -dL/dq [m], n_dof x n_muscles.
    pub moment_arm: DMatrix<f64>,
    /// Muscle forces [N].
    pub force: Vec<f64>,
    /// Activations in [0, 1].
    pub activation: Vec<f64>,
    /// Fibre strains.
    pub strain: Vec<f64>,
    /// How each activation was found.
    pub activation_status: Vec<InverseStatus>,
    /// Reserve torques [N m].
    pub reserve: Vec<f64>,
    /// The force bounds the static problem was solved with [N], per muscle: the muscle model's
    /// passive floor and largest force at the frame's lengths (`BoundsMode::Muscle`), 0 and
    /// Fmax (`BoundsMode::Fmax`), or 0 and the `Free` strain mode's ceiling.
    pub force_lower: Vec<f64>,
    pub force_upper: Vec<f64>,
    /// Per stop of the model (`Model::stops`, with `SimConfig::joint_stops`), the price scale
    /// [N m] of its column in the static problem where the posture rested on it ([`STOP_PRICE`]),
    /// 0 where it did not. With the moment arms and [`Frame::demand`], the problem the frame
    /// was solved as (at the settled posture where a joint settled), which
    /// [`crate::sim::diagnosis`] explains.
    pub stop_scale: Vec<f64>,
    /// The static solve's status, iterations and |R F + r - tau|_inf [N m].
    pub status: Status,
    pub iterations: usize,
    pub torque_residual: f64,
    pub times: StageTimes,
}

impl Frame {
    /// Whether the muscles fell short of the torques: the static solve used reserve torques, or
    /// (without reserves) found no forces that make them. The frames
    /// [`crate::sim::diagnosis::diagnose_reserves`] explains.
    pub fn fell_short(&self) -> bool {
        matches!(
            self.status,
            Status::SolvedWithReserves { .. } | Status::Infeasible { .. }
        )
    }

    /// The torque the muscles, stops, settling joints' drift and any reserve must make at DoF
    /// `j`: the inverse-dynamics torque less the passive moment, so that
    /// R F + stop + settle + r = demand.
    pub fn demand(&self, j: usize) -> f64 {
        self.torque[j] - self.passive_torque[j]
    }

    /// The paper's criterion (eq. 2) at the frame's muscle forces: sum_i (F_i / Fmax_i)^2 over
    /// the muscles of `model` (the joint stops' reactions, which no muscle pays for, left out).
    pub fn criterion(&self, model: &Model) -> f64 {
        self.force
            .iter()
            .zip(model.muscle_f_max())
            .map(|(f, f_max)| (f / f_max).powi(2))
            .sum()
    }

    pub(crate) fn new(n_dof: usize, n_muscles: usize, n_stops: usize) -> Frame {
        Frame {
            time: 0.0,
            q: vec![0.0; n_dof],
            torque: vec![0.0; n_dof],
            passive_torque: vec![0.0; n_dof],
            stop_torque: vec![0.0; n_dof],
            drift: vec![0.0; n_dof],
            settle_torque: vec![0.0; n_dof],
            length: vec![0.0; n_muscles],
            moment_arm: DMatrix::zeros(n_dof, n_muscles),
            force: vec![0.0; n_muscles],
            activation: vec![0.0; n_muscles],
            strain: vec![0.0; n_muscles],
            activation_status: vec![InverseStatus::InvalidInput; n_muscles],
            reserve: vec![0.0; n_dof],
            force_lower: vec![0.0; n_muscles],
            force_upper: vec![0.0; n_muscles],
            stop_scale: vec![0.0; n_stops],
            status: Status::Solved,
            iterations: 0,
            torque_residual: 0.0,
            times: StageTimes::default(),
        }
    }
}

/// A simulated movement: its frames in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub name: String,
    pub frames: Vec<Frame>,
}

impl Trial {
    /// How many frames ended with each static status (by `Status::name`).
    pub fn status_counts(&self) -> std::collections::BTreeMap<&'static str, usize> {
        let mut counts = std::collections::BTreeMap::new();
        for f in &self.frames {
            *counts.entry(f.status.name()).or_default() += 1;
        }
        counts
    }

    /// The frames whose static solve used reserve torques.
    pub fn frames_with_reserves(&self) -> usize {
        self.frames
            .iter()
            .filter(|f| matches!(f.status, Status::SolvedWithReserves { .. }))
            .count()
    }

    /// Per DoF, the reserve torque largest in magnitude over the trial, with its sign [N m].
    pub fn largest_reserve(&self) -> Vec<f64> {
        self.largest_per_dof(|f, j| f.reserve[j])
    }

    /// Per DoF, the passive joint moment largest in magnitude over the trial, with its sign
    /// [N m] (0 where the joint has no passive element).
    pub fn largest_passive_torque(&self) -> Vec<f64> {
        self.largest_per_dof(|f, j| f.passive_torque[j])
    }

    /// Per DoF, the stop reaction largest in magnitude over the trial, with its sign [N m].
    pub fn largest_stop_torque(&self) -> Vec<f64> {
        self.largest_per_dof(|f, j| f.stop_torque[j])
    }

    /// Per DoF, the drift from the movement's angle largest in magnitude over the trial, with
    /// its sign [rad] (0 at joints that do not settle).
    pub fn largest_drift(&self) -> Vec<f64> {
        self.largest_per_dof(|f, j| f.drift[j])
    }

    /// One value per frame, in frame order: `get` of each (a muscle's activation,
    /// `|f| f.activation[i]`; a DoF's reserve).
    pub fn series(&self, get: impl Fn(&Frame) -> f64) -> Vec<f64> {
        self.frames.iter().map(get).collect()
    }

    /// The mean of `values` (one per frame, as [`Trial::series`] gives) over the frames whose
    /// time is in [t0, t1) [s] (to 1 ns, so that a window of phase boundaries takes the frames
    /// a movement's timing puts in it); 0 where no frame is.
    pub fn mean_over(&self, values: &[f64], t0: f64, t1: f64) -> f64 {
        let (s, n) = self
            .frames
            .iter()
            .zip(values)
            .filter(|(f, _)| f.time >= t0 - 1e-9 && f.time < t1 - 1e-9)
            .fold((0.0, 0usize), |(s, n), (_, x)| (s + x, n + 1));
        s / n.max(1) as f64
    }

    /// The largest of `values` (one per frame) and its frame's time: (time [s], value); the
    /// first such frame where several are equal, None for a trial without frames.
    pub fn peak(&self, values: &[f64]) -> Option<(f64, f64)> {
        self.frames
            .iter()
            .zip(values)
            .map(|(f, v)| (f.time, *v))
            .reduce(|m, b| if b.1 > m.1 { b } else { m })
    }

    /// The mean over the frames of [`Frame::criterion`] on `model` (0 for a trial without
    /// frames).
    pub fn mean_criterion(&self, model: &Model) -> f64 {
        self.frames.iter().map(|f| f.criterion(model)).sum::<f64>()
            / self.frames.len().max(1) as f64
    }

    /// The frame with the largest reserve torque: (time [s], DoF index, torque [N m]).
    pub fn worst_reserve(&self) -> Option<(f64, usize, f64)> {
        self.frames
            .iter()
            .filter_map(|f| match f.status {
                Status::SolvedWithReserves { dof, torque } => Some((f.time, dof, torque)),
                _ => None,
            })
            .max_by(|a, b| a.2.abs().total_cmp(&b.2.abs()))
    }

    fn largest_per_dof(&self, get: impl Fn(&Frame, usize) -> f64) -> Vec<f64> {
        let n = self.frames.first().map_or(0, |f| f.reserve.len());
        (0..n)
            .map(|j| {
                self.frames.iter().map(|f| get(f, j)).fold(0.0f64, |a, r| {
                    if r.abs() > a.abs() {
                        r
                    } else {
                        a
                    }
                })
            })
            .collect()
    }
}

/// Runs the pipeline frame by frame for one model; see the module docs. It shares its model
/// (`Arc`), so a simulator can be stored, moved to another thread or kept by a Python object.
#[derive(Debug)]
pub struct Simulator {
    model: Arc<Model>,
    config: SimConfig,
    gravity: Vector3<f64>,
    params: Vec<MuscleParams>,
    kin: KinematicsData,
    dynamics: DynamicsData,
    problem: StaticProblem,
    solution: StaticSolution,
    /// The static-optimisation stage: the configured solver, its re-solves and fallback.
    stage: StaticStage,
    /// The Free strain mode's solver (made by `new` in that mode) and its starting pairs.
    lagrange: Option<LagrangeNewton>,
    free_start: (Vec<f64>, Vec<f64>),
    activations: Vec<MuscleActivation>,
    /// The torques the muscles make in strain mode `Free`: the static problem's less its stops'.
    muscle_torque: DVector<f64>,
    /// The settled posture of a frame whose joints drifted (`n_dof`).
    settled: Vec<f64>,
    frame: Frame,
    index: usize,
}

impl Simulator {
    /// A simulator of `model` (a `Model`, moved in, or an `Arc<Model>` shared with others).
    pub fn new(model: impl Into<Arc<Model>>, config: SimConfig) -> Result<Self, ConfigError> {
        config.check()?;
        let model: Arc<Model> = model.into();
        let (m, n) = (model.n_dof(), model.n_muscles());
        let problem = problem_template(&model, &config);
        let columns = problem.n_muscles();
        let g = config.gravity;
        let lagrange = (config.strain_mode == StrainMode::Free)
            .then(|| LagrangeNewton::new(m, n, StrainMode::Free));
        Ok(Simulator {
            stage: StaticStage::new(m, columns, config.solver, config.criterion),
            params: crate::sim::muscle_params(&model),
            kin: KinematicsData::new(&model),
            dynamics: DynamicsData::new(&model),
            model,
            gravity: Vector3::new(g[0], g[1], g[2]),
            config,
            frame: Frame::new(m, n, columns - n),
            problem,
            solution: StaticSolution::zeros(m, columns),
            lagrange,
            free_start: (vec![0.0; n], vec![0.0; n]),
            activations: vec![
                MuscleActivation {
                    activation: 0.0,
                    strain: 0.0,
                    status: InverseStatus::InvalidInput,
                };
                n
            ],
            muscle_torque: DVector::zeros(m),
            settled: vec![0.0; m],
            index: 0,
        })
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The model this simulator runs.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Forgets the previous frame (warm starts), as for the start of a new movement.
    pub fn reset(&mut self) {
        self.stage.reset();
        self.index = 0;
    }

    /// Simulates one frame: posture `q` [rad], `qd` [rad/s], `qdd` [rad/s^2] and external loads
    /// at `time` [s]. Allocates nothing (the first call with the clarabel solver builds it).
    pub fn step(
        &mut self,
        time: f64,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        loads: &[ExternalLoad],
    ) -> Result<&Frame, SimError> {
        let frame = self.index;
        let t0 = Instant::now();
        let kinematics = self.kinematics_and_dynamics(frame, time, q, qd, qdd, loads)?;
        let t1 = Instant::now();
        self.static_forces(frame, time, q, qd, self.config.settle)?;
        self.settle(frame, time, q, qd, qdd, loads)?;
        let t2 = Instant::now();
        self.activations_and_strains();
        let t3 = Instant::now();
        self.record_frame(time, q);
        // A settled frame's second pass counts as static optimisation.
        self.frame.times = StageTimes {
            kinematics,
            inverse_dynamics: (t1 - t0).saturating_sub(kinematics),
            static_optimisation: t2 - t1,
            activation: t3 - t2,
        };
        self.index += 1;
        Ok(&self.frame)
    }

    /// Forward kinematics, muscle paths and inverse dynamics at posture `q`; returns how long
    /// the kinematics and muscle paths took.
    fn kinematics_and_dynamics(
        &mut self,
        frame: usize,
        time: f64,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        loads: &[ExternalLoad],
    ) -> Result<Duration, SimError> {
        let t0 = Instant::now();
        forward(&self.model, &mut self.kin, q).map_err(SimError::posture(frame, time))?;
        muscle_paths(&self.model, &mut self.kin);
        let kinematics = t0.elapsed();
        inverse_dynamics(
            &self.model,
            &self.kin,
            &mut self.dynamics,
            qd,
            qdd,
            &self.gravity,
            loads,
        )
        .map_err(SimError::dynamics(frame, time))?;
        Ok(kinematics)
    }

    /// The static stage: the frame's problem at posture `q` ([`Simulator::build_problem`]),
    /// solved by the configured solver into `self.solution`.
    fn static_forces(
        &mut self,
        frame: usize,
        time: f64,
        q: &[f64],
        qd: &[f64],
        settle: bool,
    ) -> Result<(), SimError> {
        self.build_problem(q, qd, settle)
            .map_err(|source| SimError::Problem {
                frame,
                time,
                source,
            })?;
        self.stage.solve(&self.problem, &mut self.solution);
        Ok(())
    }

    /// The settle stage: settling joints that came to rest on a stop within their reach
    /// ([`settle_drift`]) move there, and the frame is computed again at the settled posture,
    /// every joint held, so that it balances exactly where the hand is (the static stage
    /// solved it at the movement's posture). Leaves the frame's passive moments the
    /// movement's and puts what the drift changed them by into `settle_torque`.
    fn settle(
        &mut self,
        frame: usize,
        time: f64,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        loads: &[ExternalLoad],
    ) -> Result<(), SimError> {
        settle_drift(
            &self.model,
            q,
            &self.problem,
            &self.solution,
            &mut self.frame.drift,
        );
        self.frame.settle_torque.fill(0.0);
        if self.frame.drift.iter().all(|d| *d == 0.0) {
            return Ok(());
        }
        let mut settled = std::mem::take(&mut self.settled);
        for ((s, q), d) in settled.iter_mut().zip(q).zip(&self.frame.drift) {
            *s = q + d;
        }
        let resolved = self
            .kinematics_and_dynamics(frame, time, &settled, qd, qdd, loads)
            .and_then(|_| self.static_forces(frame, time, &settled, qd, false));
        self.settled = settled;
        resolved?;
        // The static stage put the settled posture's passive moments into the frame: less the
        // movement's, which the frame keeps as its passive moment.
        self.frame
            .settle_torque
            .copy_from_slice(&self.frame.passive_torque);
        passive_torques(&self.model, q, qd, &mut self.frame.passive_torque);
        for (st, p) in self
            .frame
            .settle_torque
            .iter_mut()
            .zip(&self.frame.passive_torque)
        {
            *st -= p;
        }
        Ok(())
    }

    /// The frame's static problem from the kinematics and dynamics just computed: R (and the
    /// columns of the stops `q` rests on, or, with `settle`, a settling joint reaches),
    /// the torques the muscles and stops must make (inverse dynamics less the passive joint
    /// moments, which go into the frame) and the force bounds.
    fn build_problem(
        &mut self,
        q: &[f64],
        qd: &[f64],
        settle: bool,
    ) -> Result<(), manus_optim::ProblemError> {
        passive_torques(&self.model, q, qd, &mut self.frame.passive_torque);
        let p = &mut self.problem;
        let n = self.model.n_muscles();
        p.moment_arm
            .columns_mut(0, n)
            .copy_from(self.kin.moment_arm());
        for ((t, tau), tp) in p
            .torque
            .iter_mut()
            .zip(self.dynamics.torque())
            .zip(&self.frame.passive_torque)
        {
            *t = tau - tp;
        }
        set_stop_columns(&self.model, settle, q, p);
        let lengths = self.kin.muscle_length();
        fill_bounds(&self.config, &self.params, lengths, p);
        p.validate()
    }

    /// Activations and strains of the static forces (the Hill model's inverse); in strain
    /// mode `Free`, the paper's Lagrange-Newton answer where it converges to the same forces.
    fn activations_and_strains(&mut self) {
        let (s, lengths) = (&self.solution, self.kin.muscle_length());
        let n = self.params.len();
        activation_strain(
            &self.params,
            lengths,
            &s.force.as_slice()[..n],
            &self.config.muscle_constants,
            &mut self.activations,
        );
        let Some(ln) = self.lagrange.as_mut() else {
            return;
        };
        // The paper's Free formulation from the static solution: (a, eps) nearest the
        // kinematic strain. Kept only if it converged to the static forces; otherwise the
        // kinematic answer stands.
        for (i, x) in self.activations.iter().enumerate() {
            self.free_start.0[i] = x.activation;
            self.free_start.1[i] = x.strain;
        }
        ln.start(&self.free_start.0, &self.free_start.1, &s.multiplier);
        // The muscles' share: the static problem's torques less its stops' reactions (held).
        let p = &self.problem;
        for j in 0..p.n_dof() {
            self.muscle_torque[j] = p.torque[j]
                - (n..p.n_muscles())
                    .map(|c| p.moment_arm[(j, c)] * s.force[c])
                    .sum::<f64>();
        }
        let report = ln.solve(&manus_optim::ActivationProblem {
            params: &self.params,
            lengths,
            moment_arm: self.kin.moment_arm(),
            torque: &self.muscle_torque,
            // A frame re-solved without reserves (all exactly zero) is solved so here too.
            reserve_cost: if s.reserve.iter().all(|r| *r == 0.0) {
                None
            } else {
                self.problem.reserve_cost
            },
            constants: &self.config.muscle_constants,
        });
        let same = (0..self.params.len())
            .all(|i| (ln.force[i] - s.force[i]).abs() <= 1e-6 * self.params[i].f_max);
        if report.converged && same {
            for (i, x) in self.activations.iter_mut().enumerate() {
                x.activation = ln.activation[i];
                x.strain = ln.strain[i];
            }
        } else {
            // The kinematic pairs stand, their strains put inside the Free mode's bounds, the
            // only strains that formulation has (a fibre at 0.5 l0 to rounding, or shorter, is
            // at its lower bound; each muscle's activation status says how its pair stood).
            let c = &self.config.muscle_constants;
            let (lo, hi) = (c.strain_min, c.strain_max);
            for x in self.activations.iter_mut() {
                x.strain = x.strain.clamp(lo, hi);
            }
        }
    }

    /// Copies the frame's inputs and answers into `self.frame` (no allocation).
    fn record_frame(&mut self, time: f64, q: &[f64]) {
        let (s, out) = (&self.solution, &mut self.frame);
        out.time = time;
        out.q.copy_from_slice(q);
        out.torque.copy_from_slice(self.dynamics.torque());
        out.length.copy_from_slice(self.kin.muscle_length());
        out.moment_arm.copy_from(self.kin.moment_arm());
        let n = out.force.len();
        out.force.copy_from_slice(&s.force.as_slice()[..n]);
        stop_torques(&self.model, &self.problem, s, &mut out.stop_torque);
        out.reserve.copy_from_slice(s.reserve.as_slice());
        for (i, a) in self.activations.iter().enumerate() {
            out.activation[i] = a.activation;
            out.strain[i] = a.strain;
            out.activation_status[i] = a.status;
        }
        let p = &self.problem;
        out.force_lower.copy_from_slice(&p.lower.as_slice()[..n]);
        out.force_upper.copy_from_slice(&p.upper.as_slice()[..n]);
        for (k, (scale, stop)) in out
            .stop_scale
            .iter_mut()
            .zip(self.model.stops())
            .enumerate()
        {
            // A stop's column is its direction at its joint where the posture rests on it, and
            // zero where it does not (`set_stop_columns`; its scale is then last frame's).
            let c = n + k;
            *scale = if p.moment_arm[(stop.joint.index(), c)] != 0.0 {
                p.force_scale[c]
            } else {
                0.0
            };
        }
        out.status = s.status;
        out.iterations = s.iterations;
        out.torque_residual = s.torque_residual;
    }

    /// Simulates every remaining frame of `source` (each frame's own loads, plus `loads` by the
    /// frame's time), handing each computed frame to `each` in order; returns how many. `E`
    /// is the caller's error, which the source's and the simulator's go into.
    pub fn run_source<E>(
        &mut self,
        source: &mut FrameSource<'_>,
        loads: Option<&Loads>,
        mut each: impl FnMut(&Frame) -> Result<(), E>,
    ) -> Result<usize, E>
    where
        E: From<MotionLoadError> + From<SimError>,
    {
        let mut frame_loads = Vec::new();
        let mut done = 0;
        while let Some(frame) = source.next_frame() {
            let frame = frame?;
            frame_loads.clear();
            frame_loads.extend_from_slice(frame.loads);
            if let Some(l) = loads {
                l.at(frame.time, &mut frame_loads);
            }
            each(self.step(frame.time, frame.q, frame.qd, frame.qdd, &frame_loads)?)?;
            done += 1;
        }
        Ok(done)
    }

    /// Simulates every frame of `t` from a cold start.
    pub fn run(&mut self, t: &Trajectory) -> Result<Trial, SimError> {
        self.run_with_progress(t, &mut |_, _| {})
    }

    /// [`Simulator::run`], calling `progress(frames done, frames in all)` after each frame
    /// (the CLI's progress bar).
    pub fn run_with_progress(
        &mut self,
        t: &Trajectory,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Trial, SimError> {
        self.reset();
        let n = t.n_frames();
        let mut frames = Vec::with_capacity(n);
        for k in 0..n {
            let f = self.step(t.time[k], &t.q[k], &t.qd[k], &t.qdd[k], &t.loads[k])?;
            frames.push(f.clone());
            progress(k + 1, n);
        }
        Ok(Trial {
            name: t.name.clone(),
            frames,
        })
    }
}

/// Whether some joint of `model` may settle under `config` (`JointSpec::settle`).
pub fn settles(model: &Model, config: &SimConfig) -> bool {
    config.settle && model.joint_settle().iter().any(Option::is_some)
}

/// The static problem's shape for `model` under `config`, before a frame fills it in: one
/// column per muscle (weight 1, normalised by Fmax, bounds 0..Fmax until [`fill_bounds`]) and,
/// with `config.joint_stops`, one per stop of the model after them (zero until
/// [`set_stop_columns`] finds the posture on it, and scales it).
fn problem_template(model: &Model, config: &SimConfig) -> StaticProblem {
    let (m, n) = (model.n_dof(), model.n_muscles());
    let n_stops = if config.joint_stops {
        model.stops().len()
    } else {
        0
    };
    let columns = n + n_stops;
    let scale = DVector::from_iterator(
        columns,
        model
            .muscle_f_max()
            .iter()
            .copied()
            .chain(std::iter::repeat_n(1.0, n_stops)),
    );
    StaticProblem {
        moment_arm: DMatrix::zeros(m, columns),
        torque: DVector::zeros(m),
        weight: DVector::from_element(columns, 1.0),
        lower: DVector::zeros(columns),
        upper: scale.clone(),
        force_scale: scale,
        reserve_cost: config.reserve_cost,
    }
}

/// The static problem frame `f` of `model` was solved as, without reserves: its moment arms,
/// its demand less what settling changed ([`Frame::settle_torque`]; both at the settled
/// posture where a joint settled), its force bounds and a column for each stop it rested on
/// ([`Frame::stop_scale`]), as [`problem_template`] and [`set_stop_columns`] made it. What the
/// reserve diagnosis explains.
pub fn solved_problem(model: &Model, f: &Frame) -> StaticProblem {
    let (m, n, n_stops) = (model.n_dof(), model.n_muscles(), f.stop_scale.len());
    let columns = n + n_stops;
    let with_stops = |muscles: &[f64], stops: f64| {
        DVector::from_iterator(
            columns,
            muscles
                .iter()
                .copied()
                .chain(std::iter::repeat_n(stops, n_stops)),
        )
    };
    let mut p = StaticProblem {
        moment_arm: DMatrix::zeros(m, columns),
        torque: DVector::from_fn(m, |j, _| f.demand(j) - f.settle_torque[j]),
        force_scale: with_stops(model.muscle_f_max(), 1.0),
        weight: DVector::from_element(columns, 1.0),
        lower: with_stops(&f.force_lower, 0.0),
        upper: with_stops(&f.force_upper, 1.0),
        reserve_cost: None,
    };
    p.moment_arm.columns_mut(0, n).copy_from(&f.moment_arm);
    for (k, (stop, &scale)) in model.stops().iter().zip(&f.stop_scale).enumerate() {
        if scale > 0.0 {
            let c = n + k;
            p.moment_arm[(stop.joint.index(), c)] = stop.direction();
            p.force_scale[c] = scale;
            p.upper[c] = scale;
        }
    }
    p
}

/// How near [rad] joint `j` must be to a stop to rest on it: STOP_BAND, or, with `settle`, how
/// far the joint may settle where that is further.
fn stop_reach(model: &Model, settle: bool, j: usize) -> f64 {
    match model.joint_settle()[j] {
        Some(w) if settle => w.max(manus_anatomy::STOP_BAND),
        _ => manus_anatomy::STOP_BAND,
    }
}

/// Puts each stop's column into `p` (after the muscles'; call once the muscles' columns and
/// the torques are in): its reaction's direction at its joint where posture `q` rests on it
/// (or, with `settle`, for a settling joint, lies within its reach, [`stop_reach`]), with its
/// scale and bound ([`STOP_PRICE`]); zero where it does not (so it carries nothing). Does
/// nothing where `p` has no stop columns (`SimConfig::joint_stops` off).
fn set_stop_columns(model: &Model, settle: bool, q: &[f64], p: &mut StaticProblem) {
    let n = model.n_muscles();
    for (k, stop) in model.stops()[..p.n_muscles() - n].iter().enumerate() {
        let (j, c) = (stop.joint.index(), n + k);
        if stop.engaged_within(q, stop_reach(model, settle, j)) {
            let strongest = (0..n)
                .map(|i| (p.moment_arm[(j, i)] * p.force_scale[i]).abs())
                .fold(p.torque[j].abs(), f64::max);
            // A joint no muscle crosses, at zero demand, still gets a positive scale.
            let scale = STOP_PRICE * strongest.max(1e-6);
            p.moment_arm[(j, c)] = stop.direction();
            p.force_scale[c] = scale;
            p.upper[c] = scale;
        } else {
            p.moment_arm[(j, c)] = 0.0;
        }
    }
}

/// Per DoF, the stops' reactions in solution `s` of `p` [N m] into `out`.
fn stop_torques(model: &Model, p: &StaticProblem, s: &StaticSolution, out: &mut [f64]) {
    out.fill(0.0);
    let n = model.n_muscles();
    for (k, stop) in model.stops()[..p.n_muscles() - n].iter().enumerate() {
        let j = stop.joint.index();
        out[j] += p.moment_arm[(j, n + k)] * s.force[n + k];
    }
}

/// Per DoF, how far solution `s` of `p` lets the joint settle from the movement's angle `q`
/// [rad] into `out`: where a stop beyond [`manus_anatomy::STOP_BAND`] (one a settling joint
/// reaches) reacts, the way to it; zero elsewhere.
fn settle_drift(model: &Model, q: &[f64], p: &StaticProblem, s: &StaticSolution, out: &mut [f64]) {
    out.fill(0.0);
    let n = model.n_muscles();
    for (k, stop) in model.stops()[..p.n_muscles() - n].iter().enumerate() {
        let j = stop.joint.index();
        let on = p.moment_arm[(j, n + k)] != 0.0 && s.force[n + k] > SETTLED_REACTION;
        if on && !stop.held && (q[j] - stop.angle).abs() > manus_anatomy::STOP_BAND {
            out[j] = stop.angle - q[j];
        }
    }
}

/// A stop reaction [N m] above which a settling joint within its reach is taken to rest on it
/// (1 uN m: far below any moment a finger's tissue or muscle makes, above the solvers'
/// rounding).
const SETTLED_REACTION: f64 = 1e-6;

/// Sets `p`'s force bounds as `config` asks, at musculotendon `lengths` [m] (the muscles'
/// columns; the stops' keep theirs).
fn fill_bounds(
    config: &SimConfig,
    params: &[MuscleParams],
    lengths: &[f64],
    p: &mut StaticProblem,
) {
    let constants = &config.muscle_constants;
    match (config.strain_mode, config.bounds) {
        (StrainMode::Free, _) => {
            for (i, par) in params.iter().enumerate() {
                p.lower[i] = 0.0;
                p.upper[i] = LagrangeNewton::free_force_ceiling(par, lengths[i], constants);
            }
        }
        (StrainMode::Kinematic, BoundsMode::Muscle) => {
            let n = params.len();
            muscle_bounds(
                params,
                lengths,
                constants,
                &mut p.lower.as_mut_slice()[..n],
                &mut p.upper.as_mut_slice()[..n],
            )
        }
        (StrainMode::Kinematic, BoundsMode::Fmax) => {
            for i in 0..params.len() {
                p.lower[i] = 0.0;
                p.upper[i] = p.force_scale[i];
            }
        }
    }
}

/// Joint torques of every frame of `t` by inverse dynamics alone (no muscles) under `gravity`
/// [m/s^2], with the movement's external loads [frame][dof] (N m): the simulator's first
/// stage, for `manus torques`.
pub fn joint_torques(
    model: &Model,
    t: &Trajectory,
    gravity: &Vector3<f64>,
) -> Result<Vec<Vec<f64>>, SimError> {
    if !gravity.iter().all(|x| x.is_finite()) {
        return Err(ConfigError::Invalid {
            setting: "gravity",
            reason: format!(
                "{:?} must be three finite numbers [m/s^2]",
                gravity.as_slice()
            ),
        }
        .into());
    }
    let mut kin = KinematicsData::new(model);
    let mut dy = DynamicsData::new(model);
    let mut out = Vec::with_capacity(t.n_frames());
    for f in 0..t.n_frames() {
        let (frame, time) = (f, t.time[f]);
        forward(model, &mut kin, &t.q[f]).map_err(SimError::posture(frame, time))?;
        inverse_dynamics(
            model,
            &kin,
            &mut dy,
            &t.qd[f],
            &t.qdd[f],
            gravity,
            &t.loads[f],
        )
        .map_err(SimError::dynamics(frame, time))?;
        out.push(dy.torque().to_vec());
    }
    Ok(out)
}

/// Simulates several movements in parallel (rayon), each with its own [`Simulator`]; the
/// results are in the order of `trajectories` and equal those of sequential runs.
pub fn run_many(
    model: &Arc<Model>,
    config: &SimConfig,
    trajectories: &[Trajectory],
) -> Vec<Result<Trial, SimError>> {
    use rayon::prelude::*;
    trajectories
        .par_iter()
        .map(|t| Simulator::new(Arc::clone(model), config.clone())?.run(t))
        .collect()
}
