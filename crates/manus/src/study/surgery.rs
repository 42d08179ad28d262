//! Tendon-transfer surgery: operating on a model with kinematic tensioning, the classic
//! procedures as presets (fixtures/transfers/), and the before/after study `manus transfer`
//! writes.
//!
//! A study runs one movement through the same pipeline as `manus simulate` on three models:
//! the original, the lesioned one (the preset's lesion alone: what the patient has before
//! surgery) and the transferred one (lesion, then transfer and tensioning). Everything in its
//! report is computed from those three runs and the three models.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::anatomy::surgery::{self, Operation, SurgeryError, Tension};
use crate::anatomy::{compile, AnatomySpec, Model};
use crate::common_error::CommonError;
use crate::input::trajectory::Trajectory;
use crate::kinematics::{kinematics_at, KinematicsData};
use crate::muscle::MuscleConstants;
use crate::output::plot::{styled_time_series_svg, Dash, PlotError, Styled};
use crate::output::results::{cause_counts_text, ResultError, ResultOptions};
use crate::output::sink::result_files;
use crate::sim::diagnosis::ReserveDiagnosis;
use crate::sim::simulate::{SimConfig, SimError, Simulator, Trial};

/// (name, RON text) of the built-in procedures.
pub const PRESETS: [(&str, &str); 3] = [
    (
        "eip-to-epl",
        include_str!("../../../../fixtures/transfers/eip-to-epl.ron"),
    ),
    (
        "radial-palsy",
        include_str!("../../../../fixtures/transfers/radial-palsy.ron"),
    ),
    (
        "opponensplasty",
        include_str!("../../../../fixtures/transfers/opponensplasty.ron"),
    ),
];

/// A named procedure: the lesion it treats and the operations that treat it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Procedure {
    pub name: String,
    pub description: String,
    /// The clinical source of the procedure.
    pub source: String,
    /// What the patient has lost (disable or scale operations).
    #[serde(default)]
    pub lesion: Vec<Operation>,
    /// The surgery: transfers, tensioning.
    pub operations: Vec<Operation>,
    /// The movement the procedure is meant to restore (a built-in motion name).
    pub motion: String,
}

/// A transfer stated piece by piece (the command line's `--donor`, `--recipient` and options).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CustomTransfer {
    pub donor: String,
    pub recipient: String,
    /// The donor's site where its tendon is cut (default: the donor's last site).
    pub cut: Option<String>,
    /// The recipient's site the donor is joined to (default: the recipient's first site past
    /// its own cut).
    pub join: Option<String>,
    /// Pulleys the transferred tendon is rerouted through, by site name.
    pub via: Vec<String>,
    /// Joint angles [deg] of the posture where the donor is tensioned (the rest neutral).
    pub tension_posture: BTreeMap<String, f64>,
    /// The donor's fibre strain in that posture.
    pub tension_strain: f64,
    /// Muscles the lesion disables.
    pub disable: Vec<String>,
    /// The movement to run.
    pub motion: String,
}

impl Procedure {
    /// The procedure of a [`CustomTransfer`]: the lesion (its disabled muscles), the transfer
    /// and the tensioning of the donor.
    pub fn custom(c: CustomTransfer) -> Procedure {
        let CustomTransfer {
            donor,
            recipient,
            cut,
            join,
            via,
            tension_posture,
            tension_strain,
            disable,
            motion,
        } = c;
        use crate::anatomy::surgery::{Anchor, Transfer, Via};
        Procedure {
            name: format!("{donor}-to-{recipient}"),
            description: format!(
                "{donor} transferred to {recipient} (stated on the command line)."
            ),
            source: "command line".into(),
            lesion: disable
                .into_iter()
                .map(|muscle| Operation::Disable { muscle })
                .collect(),
            operations: vec![
                Operation::Transfer(Transfer {
                    cut: cut.map(Anchor::Site),
                    join: join.map(Anchor::Site),
                    via: via
                        .into_iter()
                        .map(|name| Via {
                            name,
                            body: None,
                            pos: None,
                        })
                        .collect(),
                    ..Transfer::new(&donor, &recipient)
                }),
                Operation::Tension(Tension {
                    muscle: donor,
                    strain: tension_strain,
                    posture: tension_posture,
                }),
            ],
            motion,
        }
    }

    pub fn from_ron(text: &str) -> Result<Procedure, ron::error::SpannedError> {
        ron::from_str(text)
    }

    /// (donor, recipient) of each transfer, in order.
    pub fn transfers(&self) -> Vec<(String, String)> {
        self.operations
            .iter()
            .filter_map(|op| match op {
                Operation::Transfer(t) => Some((t.donor.clone(), t.recipient.clone())),
                _ => None,
            })
            .collect()
    }
}

/// The procedure a user names: a built-in `preset`, or a `custom` transfer (exactly one).
pub fn choose(
    preset: Option<&str>,
    custom: Option<CustomTransfer>,
) -> Result<Procedure, CommonError> {
    match (preset, custom) {
        (Some(name), None) => preset_named(name),
        (None, Some(c)) => Ok(Procedure::custom(c)),
        _ => Err(CommonError::invalid_value(
            "transfer",
            "say which transfer: a preset (see `manus transfer --list`), or a donor and a recipient",
        )),
    }
}

/// A built-in procedure by name, or an error listing the built-in ones.
pub fn preset_named(name: &str) -> Result<Procedure, CommonError> {
    preset(name).ok_or_else(|| CommonError::UnknownName {
        what: "procedure",
        name: name.to_string(),
        known_as: "the built-in ones are",
        known: PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", "),
    })
}

/// A built-in procedure by name.
pub fn preset(name: &str) -> Option<Procedure> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        // The embedded files are part of the build and parsed by this crate's tests.
        .map(|(_, text)| Procedure::from_ron(text).expect("built-in procedure parses"))
}

/// [`surgery::operate`] with tensioning done by the kinematics: the muscle's path length at
/// the tension posture (every other DoF at 0 clipped into range), inverted for the tendon slack
/// length that puts the fibre at the requested strain at full activation.
pub fn operate(spec: &AnatomySpec, ops: &[Operation]) -> Result<AnatomySpec, SurgeryError> {
    surgery::operate(spec, ops, &mut tension_slack_length)
}

/// The tendon slack length [m] that [`Tension`] asks for, in `spec` as it stands (the
/// tensioning [`surgery::operate`] calls back; its error becomes `SurgeryErrorKind::Tension`).
fn tension_slack_length(spec: &AnatomySpec, t: &Tension) -> Result<f64, String> {
    let model = compile(spec).map_err(|e| e.to_string())?;
    let m = model
        .muscle_id(&t.muscle)
        .ok_or_else(|| format!("no muscle `{}`", t.muscle))?;
    let q = posture(&model, &t.posture).map_err(|e| e.to_string())?;
    let mut data = KinematicsData::new(&model);
    kinematics_at(&model, &mut data, &q).map_err(|e| e.to_string())?;
    let l_mt = data.muscle_length()[m.index()];
    let p = crate::sim::muscle_params(&model)[m.index()];
    p.tendon_slack_for_strain(l_mt, t.strain).ok_or_else(|| {
        format!(
            "`{}` cannot reach strain {} at that posture: its path is {:.1} mm, shorter than the fibre",
            t.muscle,
            t.strain,
            l_mt * 1e3
        )
    })
}

/// DoF angles in degrees over the neutral posture, each checked against the model.
pub fn posture(
    model: &Model,
    degrees: &BTreeMap<String, f64>,
) -> Result<Vec<f64>, crate::input::posture::PostureSpecError> {
    let text: Vec<String> = degrees.iter().map(|(k, v)| format!("{k}={v}")).collect();
    crate::input::posture::parse_assignments(model, &text.join(","))
}

/// The three models of a study.
#[derive(Debug, Clone)]
pub struct Models {
    pub original: AnatomySpec,
    /// The lesion alone.
    pub lesioned: AnatomySpec,
    /// The lesion, then the procedure's operations.
    pub transferred: AnatomySpec,
}

/// Builds the lesioned and transferred models of `procedure` from `original`. The surgery is
/// applied before the lesion: a ruptured or paralysed muscle's distal tendon is still there to
/// receive a donor, so the recipient's path must exist when the donor is rerouted into it.
pub fn models(original: &AnatomySpec, procedure: &Procedure) -> Result<Models, SurgeryError> {
    let lesioned = operate(original, &procedure.lesion)?;
    let all: Vec<Operation> = procedure
        .operations
        .iter()
        .chain(&procedure.lesion)
        .cloned()
        .collect();
    let transferred = operate(original, &all)?;
    Ok(Models {
        original: original.clone(),
        lesioned,
        transferred,
    })
}

/// Why a study could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    #[error(transparent)]
    Surgery(#[from] SurgeryError),
    #[error("the {which} model: {source}")]
    Model {
        which: &'static str,
        source: crate::anatomy::ModelError,
    },
    #[error("the {which} model: {source}")]
    Config {
        which: &'static str,
        source: crate::sim::simulate::ConfigError,
    },
    /// The neutral posture does not fit a model of the study (its report's moment arms).
    #[error("the report's moment arms at the neutral posture: {source}")]
    Posture {
        source: crate::kinematics::PostureError,
    },
    #[error("simulating the {which} model: {source}")]
    Simulate {
        which: &'static str,
        source: SimError,
    },
    #[error(transparent)]
    Results(#[from] ResultError),
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// One model's run of the movement.
#[derive(Debug, Clone)]
pub struct Arm {
    pub which: &'static str,
    pub spec: AnatomySpec,
    pub model: Arc<Model>,
    pub trial: Trial,
}

/// How much more reserve torque than the intact model a DoF must need for the report to say it
/// has lost function [N m]. The intact hand38 already needs a few mN m at finger joints
/// (fixtures/models/README.md, "Reserve torques"), so the comparison is with the original, not
/// with zero; 0.5 mN m is about half the gravity torque of the thumb's distal phalanx about its
/// IP joint (8.7 g at ~1 cm), the smallest loss a lesion of hand38 produces.
pub const RESERVE_MARGIN: f64 = 5e-4;

/// Runs `motion` (a trajectory compiled for the original model; the three models share their
/// DoF) on the three models with `config`.
pub fn run(
    models: &Models,
    motion: &Trajectory,
    config: &SimConfig,
) -> Result<Vec<Arm>, StudyError> {
    let mut arms = Vec::new();
    for (which, spec) in [
        ("original", &models.original),
        ("lesioned", &models.lesioned),
        ("transferred", &models.transferred),
    ] {
        let model = Arc::new(compile(spec).map_err(|source| StudyError::Model { which, source })?);
        let mut sim = Simulator::new(Arc::clone(&model), config.clone())
            .map_err(|source| StudyError::Config { which, source })?;
        let trial = sim
            .run(motion)
            .map_err(|source| StudyError::Simulate { which, source })?;
        arms.push(Arm {
            which,
            spec: spec.clone(),
            model,
            trial,
        });
    }
    Ok(arms)
}

/// Largest |reserve| per DoF over the trial [N m] (`n_dof` values, also for an empty trial).
pub fn max_reserve(trial: &Trial, n_dof: usize) -> Vec<f64> {
    let mut out: Vec<f64> = trial.largest_reserve().iter().map(|r| r.abs()).collect();
    out.resize(n_dof, 0.0);
    out
}

/// What the lesion and the transfer did to one DoF, judged by the reserve torque it needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The lesion does not change what the DoF needs.
    Unaffected,
    /// The lesion makes the DoF need reserve torque, and the transfer takes it away.
    Restored,
    /// The lesion makes the DoF need reserve torque, and the transfer does not help enough.
    StillLost,
    /// The transfer makes the DoF need reserve torque that the lesion alone did not.
    Worsened,
}

/// Per DoF: (max reserve original, lesioned, transferred), and the verdict.
pub fn verdicts(arms: &[Arm]) -> Vec<(String, [f64; 3], Verdict)> {
    let model = &arms[0].model;
    let n = model.n_dof();
    let [o, l, t] = [0, 1, 2].map(|k| max_reserve(&arms[k].trial, n));
    model
        .joint_name()
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let lost = l[j] > o[j] + RESERVE_MARGIN;
            let fixed = t[j] <= o[j] + RESERVE_MARGIN;
            let verdict = match (lost, fixed) {
                (false, true) => Verdict::Unaffected,
                (false, false) => Verdict::Worsened,
                (true, true) => Verdict::Restored,
                (true, false) => Verdict::StillLost,
            };
            (name.clone(), [o[j], l[j], t[j]], verdict)
        })
        .collect()
}

/// Moment arms [m] of every muscle at posture `q`, n_dof x n_muscles.
fn moment_arms(
    model: &Model,
    q: &[f64],
) -> Result<nalgebra::DMatrix<f64>, crate::kinematics::PostureError> {
    let mut data = KinematicsData::new(model);
    kinematics_at(model, &mut data, q)?;
    Ok(data.moment_arm().clone())
}

/// The study's files: `report.md`, the comparison plots, each model's `simulate` results in
/// `original/`, `lesioned/`, `transferred/`, and the operated models as RON.
pub fn study_files(
    procedure: &Procedure,
    arms: &[Arm],
    config: &SimConfig,
    model_origin: &str,
) -> Result<Vec<(String, Vec<u8>)>, StudyError> {
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let transfers = procedure.transfers();
    let mut focus: Vec<String> = Vec::new();
    for (d, r) in &transfers {
        for m in [d, r] {
            if !focus.contains(m) && arms[0].model.muscle_id(m).is_some() {
                focus.push(m.clone());
            }
        }
    }
    let mut diagnoses = Vec::with_capacity(arms.len());
    for arm in arms {
        let plotted: Vec<String> = focus
            .iter()
            .filter(|m| arm.model.muscle_id(m).is_some())
            .cloned()
            .collect();
        let options = ResultOptions {
            moment_arms: false,
            muscles: plotted,
            model_origin: format!("{model_origin} ({} by manus transfer)", arm.which),
        };
        let (made, diagnosed) = result_files(&arm.model, config, &arm.trial, &options)?;
        for (name, bytes) in made {
            files.push((format!("{}/{name}", arm.which), bytes));
        }
        diagnoses.push(diagnosed);
    }
    for arm in &arms[1..] {
        files.push((
            format!("{}.ron", arm.which),
            format!(
                "// {} model of `manus transfer --preset {}`: its `operations` record says how it \
                 was made from {model_origin}.\n{}\n",
                arm.which,
                procedure.name,
                arm.spec.to_ron()
            )
            .into(),
        ));
    }

    // Donor and recipient activations and forces over the movement, all three models: a
    // colour per muscle, a dash per model (original solid, lesioned dotted, transferred dashed).
    let time: Vec<f64> = arms[0].trial.frames.iter().map(|f| f.time).collect();
    let dash = |k: usize| [Dash::Solid, Dash::Dotted, Dash::Dashed][k.min(2)];
    let lines = |get: &dyn Fn(&crate::sim::simulate::Frame, usize) -> f64| {
        let mut out: Vec<(String, Vec<f64>, usize, Dash)> = Vec::new();
        for (colour, m) in focus.iter().enumerate() {
            for (k, arm) in arms.iter().enumerate() {
                if let Some(id) = arm.model.muscle_id(m) {
                    let v = arm
                        .trial
                        .frames
                        .iter()
                        .map(|f| get(f, id.index()))
                        .collect();
                    out.push((format!("{m} ({})", arm.which), v, colour, dash(k)));
                }
            }
        }
        out
    };
    let draw = |title: String, unit: &str, l: &[(String, Vec<f64>, usize, Dash)]| {
        let series: Vec<Styled<'_>> = l
            .iter()
            .map(|(name, values, colour, dash)| Styled {
                name,
                values,
                colour: *colour,
                dash: *dash,
            })
            .collect();
        styled_time_series_svg(&title, unit, &time, &series)
    };
    let title = format!("{}: donor and recipient", procedure.name);
    let act = lines(&|f, i| f.activation[i]);
    let frc = lines(&|f, i| f.force[i]);
    files.push((
        "activations.svg".into(),
        draw(format!("{title} activations"), "activation", &act)?.into(),
    ));
    files.push((
        "forces.svg".into(),
        draw(format!("{title} forces"), "force [N]", &frc)?.into(),
    ));
    // Reserve torque at the DoF the lesion affects.
    let verdicts = verdicts(arms);
    let affected: Vec<usize> = verdicts
        .iter()
        .enumerate()
        .filter(|(_, v)| v.2 != Verdict::Unaffected)
        .map(|(j, _)| j)
        .collect();
    if !affected.is_empty() {
        let mut l = Vec::new();
        for (colour, &j) in affected.iter().enumerate() {
            for (k, arm) in arms.iter().enumerate() {
                let v = arm.trial.frames.iter().map(|f| f.reserve[j]).collect();
                l.push((
                    format!("{} ({})", arm.model.joint_name()[j], arm.which),
                    v,
                    colour,
                    dash(k),
                ));
            }
        }
        files.push((
            "reserves.svg".into(),
            draw(
                format!("{}: reserve torque where the lesion acts", procedure.name),
                "reserve torque [N m]",
                &l,
            )?
            .into(),
        ));
    }
    files.push((
        "report.md".into(),
        report(
            procedure,
            arms,
            &focus,
            &verdicts,
            !affected.is_empty(),
            &diagnoses,
            config,
        )
        .map_err(|source| StudyError::Posture { source })?
        .into(),
    ));
    Ok(files)
}

/// Below this [deg] two relaxed angles are the same in the report (a twentieth of a degree,
/// below what a goniometer reads).
const CASCADE_SAME_DEG: f64 = 0.05;

/// The report's section on the resting cascade: each model's relaxed posture
/// ([`crate::sim::relaxed`]) of the DoFs with a passive element, in the movement's first posture
/// (its arm posture), and where the lesion or the transfer moves it.
fn resting_cascade(s: &mut String, arms: &[Arm], gravity: [f64; 3], constants: &MuscleConstants) {
    let original = &arms[0].model;
    let dofs = crate::sim::relaxed::passive_dofs(original);
    let Some(start) = arms[0].trial.frames.first().map(|f| f.q.clone()) else {
        return;
    };
    if dofs.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## The resting cascade [deg]\n\nWhere the fingers come to rest with every muscle \
         relaxed, in the movement's first posture: the passive joint moments, the muscles' \
         passive forces and gravity balanced (`manus model relaxed`). A lesion that removes a \
         muscle removes its passive pull; a transfer moves the donor's, and its tensioning sets \
         how much. Rows: the DoF where a model differs from the original by more than \
         {CASCADE_SAME_DEG} deg.\n"
    );
    let relaxed: Vec<Result<Vec<f64>, String>> = arms
        .iter()
        .map(|a| {
            crate::sim::relaxed::relaxed_posture(&a.model, &start, &dofs, gravity, constants)
                .map(|r| r.q)
                .map_err(|e| e.to_string())
        })
        .collect();
    for (arm, r) in arms.iter().zip(&relaxed) {
        if let Err(e) = r {
            let _ = writeln!(s, "- {}: no relaxed posture: {e}", arm.which);
        }
    }
    let Ok(base) = &relaxed[0] else {
        return;
    };
    // Every DoF where a model has no relaxed posture to compare (its cells say so).
    let failed = relaxed[1..].iter().any(|r| r.is_err());
    let rows: Vec<usize> = dofs
        .iter()
        .copied()
        .filter(|&j| {
            failed
                || relaxed[1..]
                    .iter()
                    .flatten()
                    .any(|q| (q[j] - base[j]).to_degrees().abs() > CASCADE_SAME_DEG)
        })
        .collect();
    if rows.is_empty() {
        let _ = writeln!(
            s,
            "The lesion and the transfer leave the cascade within {CASCADE_SAME_DEG} deg of \
             the original's."
        );
        return;
    }
    let _ = writeln!(
        s,
        "| DoF | original | lesioned | transferred |\n|---|---|---|---|"
    );
    for j in rows {
        let cells: Vec<String> = relaxed
            .iter()
            .map(|r| match r {
                Ok(q) => format!("{:.1}", q[j].to_degrees()),
                Err(_) => "-".into(),
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} |",
            original.joint_name()[j],
            cells.join(" | ")
        );
    }
}

#[allow(clippy::too_many_arguments)]
fn report(
    procedure: &Procedure,
    arms: &[Arm],
    focus: &[String],
    verdicts: &[(String, [f64; 3], Verdict)],
    reserve_plot: bool,
    diagnoses: &[Vec<ReserveDiagnosis>],
    config: &SimConfig,
) -> Result<String, crate::kinematics::PostureError> {
    let mut s = String::new();
    let original = &arms[0].model;
    let motion = &arms[0].trial.name;
    let _ = writeln!(s, "# Tendon transfer: {}\n", procedure.name);
    let _ = writeln!(s, "{}\n", procedure.description);
    let _ = writeln!(s, "Source: {}\n", procedure.source);
    let _ = writeln!(
        s,
        "Movement: `{motion}` ({} frames), simulated by the `manus simulate` pipeline on three models: \
         **original** ({}), **lesioned** (the lesion alone) and **transferred** (the lesion, then the \
         surgery). Each model's full results are in `original/`, `lesioned/`, `transferred/`; the \
         operated models are `lesioned.ron` and `transferred.ron`.\n",
        arms[0].trial.frames.len(),
        arms[0].spec.name
    );
    let _ = writeln!(s, "## Operations\n");
    for op in &procedure.lesion {
        let _ = writeln!(s, "- lesion: {}", op.summary());
    }
    for op in &procedure.operations {
        let _ = writeln!(s, "- surgery: {}", op.summary());
    }

    // Moment arms at neutral.
    let q0 = crate::input::posture::neutral(original);
    let r = arms
        .iter()
        .map(|a| moment_arms(&a.model, &q0))
        .collect::<Result<Vec<_>, _>>()?;
    let _ = writeln!(
        s,
        "\n## Moment arms at the neutral posture [mm]\n\nPositive: the muscle turns the DoF positively \
         (docs/conventions.md). Rows are the DoF where any of the columns exceeds 0.05 mm.\n"
    );
    for (donor, recipient) in procedure.transfers() {
        let col = |k: usize, m: &str| {
            arms[k].model.muscle_id(m).map(|id| {
                (0..original.n_dof())
                    .map(|j| r[k][(j, id.index())])
                    .collect::<Vec<_>>()
            })
        };
        let columns = [
            (format!("{recipient} original"), col(0, &recipient)),
            (format!("{donor} original"), col(0, &donor)),
            (format!("{donor} transferred"), col(2, &donor)),
        ];
        let _ = writeln!(s, "### {donor} to {recipient}\n");
        let _ = writeln!(
            s,
            "| DoF | {} |\n|---|{}",
            columns
                .iter()
                .map(|c| c.0.as_str())
                .collect::<Vec<_>>()
                .join(" | "),
            "---|".repeat(columns.len())
        );
        for j in 0..original.n_dof() {
            let vals: Vec<Option<f64>> =
                columns.iter().map(|c| c.1.as_ref().map(|v| v[j])).collect();
            if vals.iter().flatten().all(|v| v.abs() <= 5e-5) {
                continue;
            }
            let cells: Vec<String> = vals
                .iter()
                .map(|v| v.map_or("(absent)".into(), |v| format!("{:.2}", v * 1e3)))
                .collect();
            let _ = writeln!(
                s,
                "| {} | {} |",
                original.joint_name()[j],
                cells.join(" | ")
            );
        }
        let _ = writeln!(s);
    }

    // Capacity at neutral.
    let cap: Vec<Vec<(f64, f64)>> = arms
        .iter()
        .zip(&r)
        .map(|(a, r)| manus_optim::torque_capacity(r, a.model.muscle_f_max()))
        .collect();
    let _ = writeln!(
        s,
        "## Isometric torque capacity at the neutral posture [N m]\n\nSum over muscles of max(0, +-r) \
         f_max, per DoF and direction; `lost` marks a direction the lesion leaves below half its \
         original capacity, `restored` one the transfer brings back above half.\n"
    );
    let _ = writeln!(
        s,
        "| DoF | direction | original | lesioned | transferred | |\n|---|---|---|---|---|---|"
    );
    for j in 0..original.n_dof() {
        let name = &original.joint_name()[j];
        let (pos, neg) = crate::facts::directions(name);
        for (dir, pick) in [(pos, 0usize), (neg, 1usize)] {
            let v: Vec<f64> = cap
                .iter()
                .map(|c| if pick == 0 { c[j].0 } else { c[j].1 })
                .collect();
            if (v[0] - v[1]).abs() < 1e-9 && (v[0] - v[2]).abs() < 1e-9 {
                continue;
            }
            let mark = match (v[1] < 0.5 * v[0], v[2] >= 0.5 * v[0]) {
                (true, true) => "restored",
                (true, false) => "lost",
                _ => "",
            };
            let _ = writeln!(
                s,
                "| {name} | {dir} | {:.3} | {:.3} | {:.3} | {mark} |",
                v[0], v[1], v[2]
            );
        }
    }

    resting_cascade(&mut s, arms, config.gravity, &config.muscle_constants);

    // Reserves over the movement.
    let _ = writeln!(
        s,
        "\n## Reserve torque over `{motion}`\n\nLargest |reserve torque| per DoF [mN m]. A DoF has lost \
         function when the lesioned model needs more than {:.1} mN m above the original there \
         (the intact model already needs a few mN m at finger joints: fixtures/models/README.md, \
         \"Reserve torques\"); the transfer restores it when the transferred model is back within \
         that margin. Rows: every DoF where the three differ by more than 0.1 mN m.\n",
        RESERVE_MARGIN * 1e3
    );
    let _ = writeln!(
        s,
        "| DoF | original | lesioned | transferred | verdict |\n|---|---|---|---|---|"
    );
    for (name, v, verdict) in verdicts {
        let spread = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().cloned().fold(f64::INFINITY, f64::min);
        if spread <= 1e-4 && *verdict == Verdict::Unaffected {
            continue;
        }
        let word = match verdict {
            Verdict::Unaffected => "",
            Verdict::Restored => "function restored",
            Verdict::StillLost => "still needs reserve",
            Verdict::Worsened => "worse after the transfer",
        };
        let _ = writeln!(
            s,
            "| {name} | {:.2} | {:.2} | {:.2} | {word} |",
            v[0] * 1e3,
            v[1] * 1e3,
            v[2] * 1e3
        );
    }
    let frames_with = |a: &Arm| {
        a.trial
            .frames
            .iter()
            .filter(|f| f.reserve.iter().any(|r| r.abs() > RESERVE_MARGIN))
            .count()
    };
    let _ = writeln!(
        s,
        "\nFrames with any reserve above {:.1} mN m: original {}, lesioned {}, transferred {}.",
        RESERVE_MARGIN * 1e3,
        frames_with(&arms[0]),
        frames_with(&arms[1]),
        frames_with(&arms[2])
    );
    let _ = writeln!(
        s,
        "\nReserves proven unavoidable (a certificate per frame, in each model's \
         `reserves_explained.csv`; geometry: at least half the gap stays with muscles a thousand \
         times stronger):\n"
    );
    for (arm, d) in arms.iter().zip(diagnoses) {
        let _ = writeln!(
            s,
            "- {}: frames {}; largest gap to what the muscles can make {:.2} mN m",
            arm.which,
            cause_counts_text(d),
            d.iter().map(|d| d.reach.distance).fold(0.0f64, f64::max) * 1e3
        );
    }

    // Donor and recipient over the movement.
    let _ = writeln!(
        s,
        "\n## Donor and recipient over `{motion}`\n\nPeak activation and force; `(absent)` where the \
         model has no such muscle (disabled).\n"
    );
    let _ = writeln!(
        s,
        "| muscle | original | lesioned | transferred |\n|---|---|---|---|"
    );
    for m in focus {
        let cells: Vec<String> = arms
            .iter()
            .map(|a| match a.model.muscle_id(m) {
                Some(id) => {
                    let i = id.index();
                    let peak_a = a
                        .trial
                        .frames
                        .iter()
                        .map(|f| f.activation[i])
                        .fold(0.0, f64::max);
                    let peak_f = a
                        .trial
                        .frames
                        .iter()
                        .map(|f| f.force[i])
                        .fold(0.0, f64::max);
                    format!("a {peak_a:.3}, F {peak_f:.1} N")
                }
                None => "(absent)".into(),
            })
            .collect();
        let _ = writeln!(s, "| {m} | {} |", cells.join(" | "));
    }
    let _ = writeln!(
        s,
        "\n![activations](activations.svg)\n\n![forces](forces.svg)"
    );
    if reserve_plot {
        let _ = writeln!(s, "\n![reserves](reserves.svg)");
    }
    Ok(s)
}
