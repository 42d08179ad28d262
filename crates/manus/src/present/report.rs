//! Plain-text and CSV descriptions of a model, as `manus model info` prints them.

use std::fmt::Write;

use crate::anatomy::Model;
use crate::facts::{band_joints, directions, settling_joints, stop_condition};

/// One line: the model's name and its counts.
pub fn model_summary(model: &Model) -> String {
    format!(
        "model `{}`: {} bodies, {} DoF, {} muscles ({} tendon slips), {} sites, {} wrap surfaces",
        model.name(),
        model.n_bodies(),
        model.n_dof(),
        model.n_muscles(),
        model.n_slips(),
        model.n_sites(),
        model.n_surfaces()
    )
}

/// Counts, the DoF table (ranges in degrees) and the muscle table.
pub fn model_info(model: &Model, origin: &str) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "{}", model_summary(model));
    let _ = writeln!(out, "source: {origin}");
    if !model.description().is_empty() {
        let _ = writeln!(out, "description: {}", model.description());
    }

    let _ = writeln!(out, "\nDegrees of freedom ({}):", model.n_dof());
    let name_w = width(model.joint_name(), "dof");
    let body_w = width(
        &model
            .joint_body()
            .iter()
            .map(|b| model.body_name()[b.index()].clone())
            .collect::<Vec<_>>(),
        "body",
    );
    let _ = writeln!(
        out,
        "  {:>3}  {:<name_w$}  {:<body_w$}  {:>9}  {:>9}  {:>12}  passive moment",
        "#", "dof", "body", "min [deg]", "max [deg]", "damping"
    );
    for j in model.joint_ids() {
        let i = j.index();
        let [lo, hi] = model.joint_range()[i];
        let passive = match &model.joint_passive()[i] {
            None => "-".to_string(),
            Some(p) => {
                let form = match p.elastic {
                    crate::anatomy::PassiveElastic::Polynomial { .. } => "polynomial",
                    crate::anatomy::PassiveElastic::DoubleExponential { .. } => {
                        "double exponential"
                    }
                    crate::anatomy::PassiveElastic::Linear { .. } => "linear",
                    crate::anatomy::PassiveElastic::Expression { .. } => "expression",
                };
                let only = match p.only {
                    None => "",
                    Some(crate::anatomy::MomentSign::Positive) => " (its moments >= 0 only)",
                    Some(crate::anatomy::MomentSign::Negative) => " (its moments <= 0 only)",
                };
                format!(
                    "{form}{only}, B {:.4} N m s/rad, at 0 deg {:+.4} N m",
                    p.damping,
                    // + 0.0 turns a linear element's -0.0 at its rest angle into 0.
                    crate::kinematics::passive::passive_torque(p, 0.0, 0.0) + 0.0
                )
            }
        };
        let _ = writeln!(
            out,
            "  {:>3}  {:<name_w$}  {:<body_w$}  {:>9.1}  {:>9.1}  {:>12.4e}  {passive}",
            i,
            model.joint_name()[i],
            model.body_name()[model.joint_body()[i].index()],
            lo.to_degrees(),
            hi.to_degrees(),
            model.joint_damping()[i],
        );
    }

    // Hinges that are not DoF, and DoF whose hinge turns by a function of them.
    let angle_function = |f: &crate::anatomy::CouplingFn| match f {
        crate::anatomy::CouplingFn::Linear { slope, offset } => {
            format!("{slope} q {offset:+} rad")
        }
        crate::anatomy::CouplingFn::Spline(sp) => format!("spline of {} knots", sp.knots().len()),
    };
    let functions: Vec<String> = model
        .joint_ids()
        .filter_map(|j| {
            model.joint_function()[j.index()].as_ref().map(|f| {
                format!(
                    "  {}: the hinge turns by a {}",
                    model.joint_name()[j.index()],
                    angle_function(f)
                )
            })
        })
        .collect();
    if !functions.is_empty() {
        let _ = writeln!(out, "\nDoF whose hinge angle is a function of the DoF:");
        for line in functions {
            let _ = writeln!(out, "{line}");
        }
    }
    if model.n_coupled() > 0 {
        let _ = writeln!(
            out,
            "\nCoupled joints ({}; not DoF: their angle follows a DoF's, their torques and moment arms count on it):",
            model.n_coupled()
        );
        for c in model.coupled_ids() {
            let i = c.index();
            let _ = writeln!(
                out,
                "  {} on {}: {} of {}",
                model.coupled_name()[i],
                model.body_name()[model.coupled_body()[i].index()],
                angle_function(&model.coupled_function()[i]),
                model.joint_name()[model.coupled_driver()[i].index()]
            );
        }
    }

    if !model.passive_bands().is_empty() {
        let _ = writeln!(
            out,
            "\nPassive bands ({}; each acts at q_b = sum ratio q, and each joint takes ratio x its moment):",
            model.passive_bands().len()
        );
        for b in model.passive_bands() {
            let _ = writeln!(out, "  {}: {}", b.name, band_joints(model, b));
        }
    }

    if !model.stops().is_empty() {
        let _ = writeln!(
            out,
            "\nJoint stops ({}; a joint within {:.1} deg of one rests on it and may take its one-sided reaction; a held joint takes one either way wherever it is):",
            model.stops().len(),
            crate::anatomy::STOP_BAND.to_degrees()
        );
        for stop in model.stops() {
            let name = &model.joint_name()[stop.joint.index()];
            let when = stop_condition(model, stop).map_or(String::new(), |w| format!(", {w}"));
            let _ = if stop.held {
                writeln!(
                    out,
                    "  {name} held (reaction {}){when}: {}",
                    if stop.lower { "+" } else { "-" },
                    stop.source
                )
            } else {
                writeln!(
                    out,
                    "  {name} at {:.1} deg ({}{when}): {}",
                    stop.angle.to_degrees() + 0.0,
                    if stop.lower { "lower end" } else { "upper end" },
                    stop.source
                )
            };
        }
    }

    let settling: Vec<String> = settling_joints(model)
        .iter()
        .map(|j| format!("  {j}"))
        .collect();
    if !settling.is_empty() {
        let _ = writeln!(
            out,
            "\nSettling joints ({}; a movement's angle is nominal: a joint this near a stop of its range may come to rest on it, and the frame is then solved at the settled posture; the model file's `settle` says why):\n{}",
            settling.len(),
            settling.join("\n")
        );
    }

    let _ = writeln!(out, "\nMuscles ({}):", model.n_muscles());
    let name_w = width(model.muscle_name(), "muscle");
    let _ = writeln!(
        out,
        "  {:<name_w$}  {:>9}  {:>8}  {:>8}  {:>5}  {:>5}  source",
        "muscle", "f_max [N]", "l0 [m]", "lts [m]", "ia", "slips"
    );
    for m in model.muscle_ids() {
        let i = m.index();
        let _ = writeln!(
            out,
            "  {:<name_w$}  {:>9.1}  {:>8.4}  {:>8.4}  {:>5.2}  {:>5}  {}",
            model.muscle_name()[i],
            model.muscle_f_max()[i],
            model.muscle_optimal_fiber_length()[i],
            model.muscle_tendon_slack_length()[i],
            model.muscle_ia()[i],
            slips(model, m),
            model.muscle_source()[i],
        );
    }
    out
}

/// The muscle table as CSV with a header row (RFC 4180 quoting), for scripts.
pub fn muscle_csv(model: &Model) -> String {
    let mut out = String::from(
        "muscle,f_max,optimal_fiber_length,tendon_slack_length,pennation,ia,n_slips,source\n",
    );
    for m in model.muscle_ids() {
        let i = m.index();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{}",
            csv_field(&model.muscle_name()[i]),
            model.muscle_f_max()[i],
            model.muscle_optimal_fiber_length()[i],
            model.muscle_tendon_slack_length()[i],
            model.muscle_pennation()[i],
            model.muscle_ia()[i],
            slips(model, m),
            csv_field(&model.muscle_source()[i]),
        );
    }
    out
}

fn slips(model: &Model, m: crate::anatomy::MuscleId) -> usize {
    model
        .muscle_branches(m)
        .filter(|k| model.branch_slip()[k.index()].is_some())
        .count()
}

/// Width of a text column: its longest entry or its header.
pub(crate) fn width(names: &[String], header: &str) -> usize {
    names
        .iter()
        .map(|n| n.chars().count())
        .chain([header.len()])
        .max()
        .unwrap_or(0)
}

/// Quotes a CSV field when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Phases, postures and loads of a motion spec, for `manus motion show`.
pub fn motion_summary(spec: &crate::input::motion::MotionSpec) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "motion `{}`: {:.2} s, {} phases, dt = {} s",
        spec.name,
        spec.duration(),
        spec.phases.len(),
        spec.dt
    );
    if !spec.description.is_empty() {
        let _ = writeln!(out, "{}", spec.description);
    }
    let _ = writeln!(out, "\nbase posture [deg]: {}", angles(&spec.base));
    let _ = writeln!(
        out,
        "\nphases (each stops at its posture, unless passed `through`):"
    );
    let mut t = 0.0;
    for p in &spec.phases {
        let loads = if p.loads.is_empty() {
            String::new()
        } else {
            format!(
                "  loads: {}",
                p.loads
                    .iter()
                    .map(|(k, v)| format!("{k} x{v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let _ = writeln!(
            out,
            "  {:>5.2}-{:>5.2} s  {:<18} -> {}{}{loads}",
            t,
            t + p.duration,
            p.name,
            p.to,
            if p.through { " (through)" } else { "" }
        );
        t += p.duration;
    }
    let _ = writeln!(out, "\npostures [deg, over the base]:");
    for (name, a) in &spec.postures {
        let _ = writeln!(
            out,
            "  {name}: {}",
            if a.is_empty() {
                "(the base posture)".to_string()
            } else {
                angles(a)
            }
        );
    }
    if !spec.loads.is_empty() {
        let _ = writeln!(out, "\nloads (at scale 1):");
        for (name, l) in &spec.loads {
            let _ = writeln!(out, "  {name}: {l:?}");
        }
    }
    out
}

fn angles(a: &std::collections::BTreeMap<String, f64>) -> String {
    a.iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Published maximal voluntary isometric moments [N m] to set beside a model's capacity:
/// (DoF, direction sign, value), all from [`PUBLISHED_SOURCE`].
const PUBLISHED: [(&str, f64, f64); 4] = [
    ("flexion", 1.0, 12.2),
    ("flexion", -1.0, 7.1),
    ("deviation", 1.0, 11.0),
    ("deviation", -1.0, 9.5),
];

/// Peak wrist moments of 10 healthy men, means (elbow at 90 deg).
const PUBLISHED_SOURCE: &str = "Delp SL, Grierson AE, Buchanan TS (1996), Maximum isometric moments generated by the \
     wrist muscles in flexion-extension and radial-ulnar deviation, J Biomech 29:1371-1375: means of 10 men";

/// `manus model paths`: each muscle's path elements in order (branch by branch for a muscle
/// with slips), with the body each sits on and its position in the body frame [mm].
pub fn muscle_paths(
    spec: &crate::anatomy::AnatomySpec,
    muscle: Option<&str>,
) -> Result<String, crate::Error> {
    use crate::anatomy::PathElement;
    let muscles: Vec<&crate::anatomy::MuscleSpec> = match muscle {
        Some(name) => vec![spec
            .muscles
            .iter()
            .find(|m| m.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = spec.muscles.iter().map(|m| m.name.as_str()).collect();
                crate::common_error::CommonError::UnknownName {
                    what: "muscle",
                    name: name.to_string(),
                    known_as: "the model's muscles are",
                    known: known.join(", "),
                }
            })?],
        None => spec.muscles.iter().collect(),
    };
    let site_line = |name: &str| match spec.sites.iter().find(|s| s.name == name) {
        Some(s) => format!(
            "  site  {name:<28} {:<16} ({:.1}, {:.1}, {:.1})",
            s.body,
            s.pos[0] * 1e3,
            s.pos[1] * 1e3,
            s.pos[2] * 1e3
        ),
        None => format!("  site  {name:<28} (not defined)"),
    };
    let line = |e: &PathElement| match e {
        PathElement::Site(name) => site_line(name),
        PathElement::Conditional { site, joint, range } => format!(
            "{} while {joint} in [{:.1}, {:.1}] deg",
            site_line(site),
            range[0].to_degrees(),
            range[1].to_degrees()
        ),
        PathElement::Wrap { surface, side } => {
            let body = spec
                .surfaces
                .iter()
                .find(|s| &s.name == surface)
                .map_or("(not defined)", |s| s.body.as_str());
            let side = side
                .as_deref()
                .map_or(String::new(), |s| format!(" side {s}"));
            format!("  wrap  {surface:<28} {body:<16}{side}")
        }
    };
    let mut out = String::new();
    for m in muscles {
        let _ = writeln!(
            out,
            "{} (origin first; positions in the body frame [mm])",
            m.name
        );
        for e in &m.path {
            let _ = writeln!(out, "{}", line(e));
        }
        for slip in &m.slips {
            let _ = writeln!(out, " slip `{}` (share {:.3})", slip.name, slip.share);
            for e in &slip.path {
                let _ = writeln!(out, "{}", line(e));
            }
        }
    }
    Ok(out)
}

/// `manus model capacity`: per DoF and direction, the isometric torque capacity at posture `q`:
/// sum over muscles of max(0, +-r) f_max, and the same with each muscle's force at full
/// activation at its current length (paper eq. 4, strain from the path length), beside published
/// maximal voluntary values where known.
pub fn capacity_table(
    model: &crate::anatomy::Model,
    data: &crate::kinematics::KinematicsData,
    c: &crate::muscle::MuscleConstants,
) -> String {
    let at_length: Vec<f64> = crate::sim::muscle_params(model)
        .iter()
        .enumerate()
        .map(|(m, p)| p.state(1.0, data.muscle_length()[m], c).force)
        .collect();
    let mut out = String::from(
        "Isometric torque capacity [N m]: sum of max(0, +-r) F over the muscles, with F = f_max, and\n\
         with F = the force at full activation at the current length (eq. 4).\n\n",
    );
    let w = width(model.joint_name(), "dof");
    let _ = writeln!(
        out,
        "{:<w$}  {:<12} {:>8} {:>10}   {:<12} {:>8} {:>10}   published",
        "dof", "+ direction", "f_max", "at length", "- direction", "f_max", "at length"
    );
    let mut cited = false;
    let at_f_max = crate::optim::torque_capacity(data.moment_arm(), model.muscle_f_max());
    let at_len = crate::optim::torque_capacity(data.moment_arm(), &at_length);
    for j in model.joint_ids() {
        let jj = j.index();
        let name = &model.joint_name()[jj];
        let (pos_name, neg_name) = directions(name);
        let ((pos, neg), (pos_l, neg_l)) = (at_f_max[jj], at_len[jj]);
        let published: Vec<String> = PUBLISHED
            .iter()
            .filter(|(d, _, _)| d == name)
            .map(|(_, sign, v)| {
                cited = true;
                format!("{} {v}", if *sign > 0.0 { pos_name } else { neg_name })
            })
            .collect();
        let _ = writeln!(
            out,
            "{name:<w$}  {pos_name:<12} {pos:>8.2} {pos_l:>10.2}   {neg_name:<12} {neg:>8.2} {neg_l:>10.2}   {}",
            published.join(", ")
        );
    }
    if cited {
        let _ = writeln!(out, "\npublished: {PUBLISHED_SOURCE}");
    }
    let _ = writeln!(
        out,
        "The model's capacities are upper bounds: every muscle at full activation at once, which a\n\
         voluntary effort does not reach (co-contraction, finger flexors counted at the wrist). Elbow\n\
         values are not comparable with measured elbow strength: the model has no upper-arm muscles\n\
         (biceps, brachialis, triceps), as the paper's hand-forearm roster has none."
    );
    out
}

/// A pure torque about one DoF (every other DoF at zero torque) and how much of it no
/// combination of muscle forces F >= 0 makes ([`pure_torque_reach`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PureTorque {
    pub dof: String,
    /// +1 or -1 (the DoF's positive or negative direction).
    pub sign: f64,
    /// Its name ("flexion", "extension", ...).
    pub direction: &'static str,
    /// The part of the unit torque no forces make even with every muscle
    /// [`crate::optim::STRONGER`] times stronger, in [0, 1]: the certified lower bound on the
    /// reserve it needs, over its size (0: within reach, or not proven out of it; 1: every
    /// muscle opposes it or none crosses the DoF).
    pub unreachable: f64,
}

/// Whether the muscles can make a pure torque about each DoF in each direction at the posture
/// of `data` (its moment arms), with muscles a thousand times stronger than their f_max: the
/// geometry's question, which muscle strength does not change. A direction they cannot make
/// needs a reserve torque, or another muscle (or an extensor mechanism, a ligament) the model
/// does not have, whenever a movement asks for it. `None` if the conic solver fails.
pub fn pure_torque_reach(
    model: &crate::anatomy::Model,
    data: &crate::kinematics::KinematicsData,
) -> Option<Vec<PureTorque>> {
    use nalgebra::{DMatrix, DVector};
    let (m, n) = (model.n_dof(), model.n_muscles());
    // 1 mN m, small beside every muscle's strength: what is out of reach is a matter of
    // direction (the certificate is taken with muscles STRONGER times stronger).
    const UNIT: f64 = 1e-3;
    let mut p = crate::optim::StaticProblem::paper(
        DMatrix::from_fn(m, n, |j, i| data.moment_arm()[(j, i)]),
        DVector::zeros(m),
        DVector::from_column_slice(model.muscle_f_max()),
    )
    .ok()?;
    let mut out = Vec::with_capacity(2 * m);
    for (j, name) in model.joint_name().iter().enumerate() {
        let (pos, neg) = directions(name);
        for (sign, direction) in [(1.0, pos), (-1.0, neg)] {
            p.torque.fill(0.0);
            p.torque[j] = sign * UNIT;
            let reach = crate::optim::reach(&p)?;
            out.push(PureTorque {
                dof: name.clone(),
                sign,
                direction,
                unreachable: (reach.certified_bound_unbounded / UNIT).clamp(0.0, 1.0),
            });
        }
    }
    Some(out)
}

/// The text `manus model capacity` prints under the capacity table: the pure torques the
/// muscles cannot make (more than 0.1% of it).
pub fn pure_torque_text(rows: &[PureTorque]) -> String {
    let mut out = String::from(
        "\nPure torques (one DoF, zero torque on every other) the muscles cannot make even a thousand\n\
         times stronger: the fraction of a unit torque that needs reserve torque, proven by a\n\
         separating direction. A movement that asks for these needs reserves.\n",
    );
    let missing: Vec<&PureTorque> = rows.iter().filter(|r| r.unreachable > 1e-3).collect();
    if missing.is_empty() {
        out.push_str("  none: every pure torque is within reach\n");
    }
    for r in missing {
        let _ = writeln!(
            out,
            "  {:<16} {:<12} {:.3}",
            r.dof, r.direction, r.unreachable
        );
    }
    out
}

/// What a transfer study found, for the terminal.
pub fn transfer_summary(
    procedure: &crate::study::surgery::Procedure,
    arms: &[crate::study::surgery::Arm],
    out: &std::path::Path,
) -> String {
    use crate::study::surgery::{verdicts, Verdict};
    let mut s = String::new();
    let _ = writeln!(
        s,
        "transfer `{}` on `{}` ({} frames)",
        procedure.name,
        arms[0].trial.name,
        arms[0].trial.frames.len()
    );
    let mut any = false;
    for (dof, v, verdict) in verdicts(arms) {
        let word = match verdict {
            Verdict::Unaffected => continue,
            Verdict::Restored => "function restored",
            Verdict::StillLost => "still needs reserve",
            Verdict::Worsened => "worse after the transfer",
        };
        any = true;
        let _ = writeln!(
            s,
            "  {dof:<16} largest reserve: original {:.2}, lesioned {:.2}, transferred {:.2} mN m: {word}",
            v[0] * 1e3,
            v[1] * 1e3,
            v[2] * 1e3
        );
    }
    if !any {
        let _ = writeln!(
            s,
            "  the lesion changes no DoF's reserve torque by more than {:.1} mN m on this movement",
            crate::study::surgery::RESERVE_MARGIN * 1e3
        );
    }
    let _ = writeln!(s, "wrote {}", out.join("report.md").display());
    s
}

/// What a simulation produced, for the terminal.
pub fn simulation_summary(
    model: &Model,
    name: &str,
    done: &crate::output::sink::Finished,
) -> String {
    let stats = &done.stats;
    let mut s = String::new();
    for note in &done.notes {
        let _ = writeln!(s, "note: {note}");
    }
    let _ = writeln!(
        s,
        "simulated `{name}`: {} frames on `{}` ({} DoF, {} muscles)",
        stats.frames,
        model.name(),
        model.n_dof(),
        model.n_muscles()
    );
    let list: Vec<String> = stats
        .statuses
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    let _ = writeln!(s, "static solve: {}", list.join(", "));
    if let Some((time, dof, torque)) = stats.worst_reserve {
        let _ = writeln!(
            s,
            "largest reserve torque: {torque:.3e} N m at {} (t = {time:.2} s); see reserves.sto",
            model.joint_name()[dof]
        );
    }
    if stats.frames_on_stops > 0 {
        let (dof, torque) = stats
            .largest_stop
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map_or((0, 0.0), |(j, t)| (j, *t));
        let _ = writeln!(
            s,
            "joint stops carry torque on {} frames, at most {torque:.3e} N m at {}; see stop_torques.sto",
            stats.frames_on_stops,
            model.joint_name()[dof]
        );
    }
    if let Some((dof, drift)) = stats
        .largest_drift
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .filter(|(_, d)| **d != 0.0)
    {
        let _ = writeln!(
            s,
            "joints settled from the movement's angles by at most {:.2} deg ({}); see settle_drift.sto",
            drift.to_degrees(),
            model.joint_name()[dof]
        );
    }
    if !done.diagnoses.is_empty() {
        let _ = writeln!(
            s,
            "why the muscles fall short (frames): {}; proofs in reserves_explained.csv",
            crate::output::results::cause_counts_text(&done.diagnoses)
        );
    }
    let (median, p99) = stats.latency(4);
    let _ = writeln!(
        s,
        "per frame: median {median:.1} us, p99 {p99:.1} us ({:.0}x real time at 100 Hz)",
        if median > 0.0 { 1e4 / median } else { 0.0 }
    );
    for p in &done.written {
        let _ = writeln!(s, "wrote {}", p.display());
    }
    s
}

/// `manus model list`: each built-in model with its counts and description.
pub fn builtin_models_text() -> String {
    let mut s = String::new();
    for (k, (name, text, what)) in crate::anatomy::BUILTIN_MODELS.iter().enumerate() {
        let model = crate::anatomy::parse(text)
            .ok()
            .and_then(|spec| crate::anatomy::compile(&spec).ok());
        let counts = model.map_or(String::new(), |m| {
            format!("{} DoF, {} muscles", m.n_dof(), m.n_muscles())
        });
        let default = if k == 0 { " (default)" } else { "" };
        let _ = writeln!(s, "{name:8} {counts:20} {what}{default}");
    }
    s
}

/// `manus model info`: [`model_info`] and what an import left out or adjusted.
pub fn loaded_model_info(loaded: &crate::LoadedModel) -> String {
    let mut s = model_info(&loaded.model, &loaded.origin);
    if !loaded.warnings.is_empty() {
        let _ = writeln!(s, "\nImport notes (what the import left out or adjusted):");
        for w in &loaded.warnings {
            let _ = writeln!(s, "  - {w}");
        }
    }
    s
}

/// `manus motion list`: each built-in movement with its duration and description.
pub fn builtin_motions_text() -> String {
    let mut s = String::new();
    for (name, _) in crate::input::motions::BUILTIN {
        if let Some(spec) = crate::input::motions::builtin(name) {
            let _ = writeln!(
                s,
                "{name:<12} {:>5.2} s  {}",
                spec.duration(),
                spec.description
            );
        }
    }
    s
}

/// `manus transfer --list`: each built-in procedure with its description.
pub fn transfer_presets_text() -> String {
    let mut s = String::new();
    for (name, _) in crate::study::surgery::PRESETS {
        if let Some(p) = crate::study::surgery::preset(name) {
            let _ = writeln!(s, "{name:<16} {}", p.description);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field("Holzbaur 2005"), "Holzbaur 2005");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
