//! Plain-text and CSV descriptions of a model, as `manus model info` prints them.

use std::fmt::Write;

use crate::anatomy::Model;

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
        "  {:>3}  {:<name_w$}  {:<body_w$}  {:>9}  {:>9}  {:>12}",
        "#", "dof", "body", "min [deg]", "max [deg]", "damping"
    );
    for j in model.joint_ids() {
        let i = j.index();
        let [lo, hi] = model.joint_range()[i];
        let _ = writeln!(
            out,
            "  {:>3}  {:<name_w$}  {:<body_w$}  {:>9.1}  {:>9.1}  {:>12.4e}",
            i,
            model.joint_name()[i],
            model.body_name()[model.joint_body()[i].index()],
            lo.to_degrees(),
            hi.to_degrees(),
            model.joint_damping()[i],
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
pub fn motion_summary(spec: &crate::kinematics::motion::MotionSpec) -> String {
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
    let _ = writeln!(out, "\nphases:");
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
            "  {:>5.2}-{:>5.2} s  {:<18} -> {}{loads}",
            t,
            t + p.duration,
            p.name,
            p.to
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
