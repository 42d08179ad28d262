//! The world-frame Jacobian of a site's position, J = dp/dq (one column per DoF), at the
//! posture a [`KinematicsData`] holds: each hinge between the world and the site's body turns
//! the site about its axis, so its column is d theta/dq a x (p - anchor), a coupled joint's
//! into its driver's column (times its slope f'), and a site that moves on its body with a DoF
//! (OpenSim's `MovingPathPoint`) adds its own motion to that DoF's column. What a fingertip
//! force is turned into joint torques with (tau = J^T f), and a marker's error differentiated by.

use manus_anatomy::{Model, SiteId};
use nalgebra::Vector3;

use crate::KinematicsData;

/// Writes dp/dq of site `site`'s world position into `out` (`n_dof` columns [m/rad]; zero for
/// the DoFs the site does not move with), at the posture [`crate::forward`] last computed into
/// `data`. Allocates nothing.
///
/// # Panics
/// If `out` does not have `n_dof` entries.
pub fn site_jacobian(model: &Model, data: &KinematicsData, site: SiteId, out: &mut [Vector3<f64>]) {
    assert_eq!(out.len(), model.n_dof(), "one column per DoF");
    out.fill(Vector3::zeros());
    let s = site.index();
    let p = data.site_xpos()[s];
    let mut body = Some(model.site_body()[s]);
    while let Some(b) = body {
        for &j in model.body_joints(b) {
            let j = j.index();
            out[j] +=
                data.joint_slope()[j] * data.joint_xaxis()[j].cross(&(p - data.joint_xanchor()[j]));
        }
        for &c in model.body_coupled(b) {
            let c = c.index();
            let driver = model.coupled_driver()[c].index();
            out[driver] += data.coupled_slope()[c]
                * data.coupled_xaxis()[c].cross(&(p - data.coupled_xanchor()[c]));
        }
        body = model.body_parent()[b.index()];
    }
    if let Some(m) = &model.site_motion()[s] {
        out[m.joint.index()] += data.site_xslope()[s];
    }
}
