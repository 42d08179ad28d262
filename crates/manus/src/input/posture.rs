//! Postures a user names on the command line: neutral, or `name=deg,...` over neutral.

use crate::anatomy::Model;

/// A posture that does not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PostureSpecError {
    #[error("`{item}` is not `name=degrees`")]
    Syntax { item: String },
    #[error("no DoF named `{name}`; the model's DoF are: {known}")]
    UnknownDof { name: String, known: String },
    #[error("{dof} = {value_deg} deg is outside its range [{min_deg:.1}, {max_deg:.1}] deg")]
    OutOfRange {
        dof: String,
        value_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
}

/// Every DoF at 0 clipped into its range (the posture MuJoCo's `qpos = 0` gives) [rad]:
/// [`Model::neutral_posture`].
pub fn neutral(model: &Model) -> Vec<f64> {
    model.neutral_posture()
}

/// The `name=deg` items of `text` (comma-separated, blanks ignored) in order, each angle
/// finite; `neutral` alone gives none. Names are not checked against a model.
pub fn parse_degrees(text: &str) -> Result<Vec<(String, f64)>, PostureSpecError> {
    if text.trim() == "neutral" {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let syntax = || PostureSpecError::Syntax { item: item.into() };
        let (name, value) = item.split_once('=').ok_or_else(syntax)?;
        let deg: f64 = value.trim().parse().map_err(|_| syntax())?;
        if !deg.is_finite() {
            return Err(syntax());
        }
        out.push((name.trim().to_string(), deg));
    }
    Ok(out)
}

/// Parses `name=deg,name=deg` over the neutral posture; each angle must be finite and in range.
pub fn parse_assignments(model: &Model, text: &str) -> Result<Vec<f64>, PostureSpecError> {
    let mut q = neutral(model);
    for (name, deg) in parse_degrees(text)? {
        let name = name.as_str();
        let id = model
            .joint_id(name)
            .ok_or_else(|| PostureSpecError::UnknownDof {
                name: name.into(),
                known: model.joint_name().join(", "),
            })?;
        let j = id.index();
        let [lo, hi] = model.joint_range()[j];
        let rad = deg.to_radians();
        if !model.joint_in_range(id, rad) {
            return Err(PostureSpecError::OutOfRange {
                dof: name.into(),
                value_deg: deg,
                min_deg: lo.to_degrees(),
                max_deg: hi.to_degrees(),
            });
        }
        q[j] = rad.clamp(lo, hi);
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignments_override_neutral_and_are_checked() {
        let model = crate::anatomy::default_model();
        let j = model.joint_id("pm2_flexion").unwrap().index();
        let q = parse_assignments(&model, "pm2_flexion=30").unwrap();
        assert_eq!(q[0], 0.0);
        assert!((q[j] - 30f64.to_radians()).abs() < 1e-15);
        assert!(matches!(
            parse_assignments(&model, "pip=30"),
            Err(PostureSpecError::UnknownDof { .. })
        ));
        assert!(matches!(
            parse_assignments(&model, "pm2_flexion=300"),
            Err(PostureSpecError::OutOfRange { .. })
        ));
        assert!(matches!(
            parse_assignments(&model, "pm2_flexion"),
            Err(PostureSpecError::Syntax { .. })
        ));
        assert!(matches!(
            parse_assignments(&model, "pm2_flexion=NaN"),
            Err(PostureSpecError::Syntax { .. })
        ));
    }
}
