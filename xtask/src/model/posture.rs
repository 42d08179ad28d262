//! The postures the model builder and its checks use.

use manus::anatomy::Model;

pub(crate) fn neutral(model: &Model) -> Vec<f64> {
    model.neutral_posture()
}

/// The movements' base posture (elbow 90 deg, everything else neutral): the open hand.
pub(crate) fn open_posture(model: &Model) -> Vec<f64> {
    let mut q = neutral(model);
    if let Some(e) = model.joint_id("elbow_flexion") {
        q[e.index()] = std::f64::consts::FRAC_PI_2;
    }
    q
}
