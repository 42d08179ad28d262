//! `manus moment-arms`: lengths and moment arms at a posture or over a single-DoF sweep, as a
//! table for people or CSV in the layout of `fixtures/reference/` for scripts.

use std::fmt::Write;

use crate::anatomy::Model;
use crate::kinematics::{kinematics_at, KinematicsData, PostureError};
use crate::present::report::width;

/// `manus moment-arms`: at posture `q`, or over `sweep` (a DoF's name and the number of
/// evenly spaced angles over its range, ends included), as a table or (`csv`) CSV.
pub fn report(
    model: &Model,
    q: &[f64],
    sweep: Option<&(String, usize)>,
    csv: bool,
) -> Result<String, crate::Error> {
    let mut data = KinematicsData::new(model);
    let Some((dof, points)) = sweep else {
        kinematics_at(model, &mut data, q)?;
        return Ok(if csv {
            posture_csv(model, &data)
        } else {
            posture_table(model, &data, q)
        });
    };
    let j = model
        .joint_id(dof)
        .ok_or_else(|| crate::common_error::CommonError::UnknownName {
            what: "DoF",
            name: dof.clone(),
            known_as: "the model's DoF are",
            known: model.joint_name().join(", "),
        })?
        .index();
    if *points == 0 {
        return Err(crate::Error::invalid_value(
            "--points",
            "must be at least 1",
        ));
    }
    Ok(if csv {
        sweep_csv(model, &mut data, q, j, *points)?
    } else {
        sweep_table(model, &mut data, q, j, *points)?
    })
}

/// CSV `muscle,length_m,<dof>...` at one posture.
pub fn posture_csv(model: &Model, data: &KinematicsData) -> String {
    let mut out = format!("muscle,length_m,{}\n", model.joint_name().join(","));
    for m in model.muscle_ids() {
        let i = m.index();
        let _ = write!(
            out,
            "{},{:.9}",
            model.muscle_name()[i],
            data.muscle_length()[i]
        );
        for j in 0..model.n_dof() {
            let _ = write!(out, ",{:.9}", data.moment_arm()[(j, i)]);
        }
        out.push('\n');
    }
    out
}

/// A table at one posture: length and the moment arms on the DoF any muscle spans, in mm.
pub fn posture_table(model: &Model, data: &KinematicsData, q: &[f64]) -> String {
    let spanned: Vec<usize> = (0..model.n_dof())
        .filter(|&j| (0..model.n_muscles()).any(|m| data.moment_arm()[(j, m)] != 0.0))
        .collect();
    let mut out = String::from("posture [deg]:");
    for j in model.joint_ids() {
        let _ = write!(
            out,
            " {}={:.1}",
            model.joint_name()[j.index()],
            q[j.index()].to_degrees()
        );
    }
    out.push_str("\nmoment arms r = -dL/dq [mm] (positive: the muscle turns the DoF positively)\n");
    let name_w = width(model.muscle_name(), "muscle");
    let col_w = spanned
        .iter()
        .map(|&j| model.joint_name()[j].len())
        .max()
        .unwrap_or(6)
        .max(7);
    let _ = write!(out, "{:<name_w$}  {:>9}", "muscle", "L [mm]");
    for &j in &spanned {
        let _ = write!(out, "  {:>col_w$}", model.joint_name()[j]);
    }
    out.push('\n');
    for m in model.muscle_ids() {
        let i = m.index();
        let _ = write!(
            out,
            "{:<name_w$}  {:>9.2}",
            model.muscle_name()[i],
            1e3 * data.muscle_length()[i]
        );
        for &j in &spanned {
            let r = data.moment_arm()[(j, i)];
            if r == 0.0 {
                let _ = write!(out, "  {:>col_w$}", ".");
            } else {
                let _ = write!(out, "  {:>col_w$.2}", 1e3 * r);
            }
        }
        out.push('\n');
    }
    out
}

/// Angles of a sweep of DoF `j` over its range, `points` evenly spaced ends included [rad].
pub fn sweep_angles(model: &Model, j: usize, points: usize) -> Vec<f64> {
    let [lo, hi] = model.joint_range()[j];
    if points <= 1 {
        return vec![0.5 * (lo + hi)];
    }
    (0..points)
        .map(|k| lo + (hi - lo) * k as f64 / (points - 1) as f64)
        .collect()
}

/// CSV `dof,angle_rad,muscle,length_m,moment_arm_m` of a sweep of DoF `j` from `base`.
pub fn sweep_csv(
    model: &Model,
    data: &mut KinematicsData,
    base: &[f64],
    j: usize,
    points: usize,
) -> Result<String, PostureError> {
    let mut out = String::from("dof,angle_rad,muscle,length_m,moment_arm_m\n");
    let mut q = base.to_vec();
    for angle in sweep_angles(model, j, points) {
        q[j] = angle;
        kinematics_at(model, data, &q)?;
        for m in model.muscle_ids() {
            let i = m.index();
            let _ = writeln!(
                out,
                "{},{:.9},{},{:.9},{:.9}",
                model.joint_name()[j],
                angle,
                model.muscle_name()[i],
                data.muscle_length()[i],
                data.moment_arm()[(j, i)]
            );
        }
    }
    Ok(out)
}

/// A table of a sweep: one row per muscle that spans DoF `j`, one column per angle [mm].
pub fn sweep_table(
    model: &Model,
    data: &mut KinematicsData,
    base: &[f64],
    j: usize,
    points: usize,
) -> Result<String, PostureError> {
    let angles = sweep_angles(model, j, points);
    let mut arms = vec![vec![0.0; angles.len()]; model.n_muscles()];
    let mut q = base.to_vec();
    for (k, &angle) in angles.iter().enumerate() {
        q[j] = angle;
        kinematics_at(model, data, &q)?;
        for (m, row) in arms.iter_mut().enumerate() {
            row[k] = data.moment_arm()[(j, m)];
        }
    }
    let mut out = format!(
        "moment arms r = -dL/dq [mm] about {} over its range (other DoF as given)\n",
        model.joint_name()[j]
    );
    let name_w = width(model.muscle_name(), "muscle \\ deg");
    let _ = write!(out, "{:<name_w$}", "muscle \\ deg");
    for a in &angles {
        let _ = write!(out, "  {:>7.1}", a.to_degrees());
    }
    out.push('\n');
    for (m, row) in arms.iter().enumerate() {
        if row.iter().all(|&r| r == 0.0) {
            continue;
        }
        let _ = write!(out, "{:<name_w$}", model.muscle_name()[m]);
        for r in row {
            let _ = write!(out, "  {:>7.2}", 1e3 * r);
        }
        out.push('\n');
    }
    Ok(out)
}
