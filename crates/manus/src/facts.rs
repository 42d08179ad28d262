//! What a model's numbers mean in words: which way a DoF turns, the joints a passive band
//! crosses, when a stop holds, which joints settle. One module, so that the reports, the .osim
//! export and the transfer study say each the same way.

use crate::anatomy::{Model, PassiveBand, Stop};

/// Each joint of `model` that may settle on a stop (`JointSpec::settle`), as "name within X
/// deg" (model info and the OpenSim export's note).
pub fn settling_joints(model: &Model) -> Vec<String> {
    model
        .joint_settle()
        .iter()
        .zip(model.joint_name())
        .filter_map(|(w, name)| w.map(|w| format!("{name} within {:.1} deg", w.to_degrees())))
        .collect()
}

/// A stop's `when` in words ("while mcp2_flexion >= 70.0 deg"), if it has one.
pub fn stop_condition(model: &Model, stop: &Stop) -> Option<String> {
    stop.when.map(|(k, at_least)| {
        format!(
            "while {} >= {:.1} deg",
            model.joint_name()[k.index()],
            at_least.to_degrees()
        )
    })
}

/// What positive and negative angles of a DoF mean, from its name (docs/conventions.md; the
/// thumb's MP and IP flex with negative angles in MyoArm).
pub fn directions(dof: &str) -> (&'static str, &'static str) {
    match dof {
        "mp_flexion" | "ip_flexion" => ("extension", "flexion"),
        "deviation" => ("radial dev.", "ulnar dev."),
        "pro_sup" => ("pronation", "supination"),
        d if d.contains("flexion") => ("flexion", "extension"),
        _ => ("positive", "negative"),
    }
}

/// A passive band's joints and ratios, as `model info` and the OpenSim export's notes name them
/// ("md2_flexion x +1.0000, pm2_flexion x -0.6667").
pub fn band_joints(model: &Model, band: &PassiveBand) -> String {
    let joints: Vec<String> = band
        .joints
        .iter()
        .map(|&(j, r)| format!("{} x {r:+.4}", model.joint_name()[j]))
        .collect();
    joints.join(", ")
}
