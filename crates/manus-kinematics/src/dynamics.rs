//! Inverse dynamics of the body tree: recursive Newton-Euler (Featherstone 2008, ch. 5), with
//! spatial vectors in world coordinates.
//!
//! tau = M(q) qdd + c(q, qd) + g(q) + D qd - J^T f_ext: the joint torques that produce the
//! accelerations `qdd` at velocities `qd` against gravity, joint damping D (from the model) and
//! external loads. Spatial motion vectors are [angular; linear velocity of the body point at the
//! world origin], force vectors [moment about the world origin; force]. A hinge j with world
//! axis s through anchor p has the motion subspace S = [s; p x s]. Gravity enters as an
//! acceleration -g of the fixed root, which adds m g to every body's force exactly as its
//! weight would.
//!
//! A coupled joint (theta = f(q_driver)) moves its body with velocity f' qd and acceleration
//! f' qdd + f'' qd^2 about its axis; its torque counts on the driver times f'.
//!
//! Uses the poses of the last [`crate::forward`] call; allocates nothing.

use manus_anatomy::{BodyId, Model, SiteId};
use nalgebra::{Matrix3, Vector3, Vector6};

use crate::KinematicsData;

/// Standard gravity [m/s^2], pointing along -z of the model's world frame (MuJoCo's
/// convention, docs/conventions.md).
pub const DEFAULT_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// An external load on a body: what the environment applies to it (a contact force on a
/// fingertip, a pen's reaction, a razor's weight).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExternalLoad {
    /// Force [N] at a site, in world coordinates, or in the site body's frame.
    SiteForce {
        site: SiteId,
        force: Vector3<f64>,
        frame: LoadFrame,
    },
    /// Force [N] at a point of a body (given in the body frame [m]).
    PointForce {
        body: BodyId,
        point: Vector3<f64>,
        force: Vector3<f64>,
        frame: LoadFrame,
    },
    /// A contact between two sites (fingertips in a pinch): equal and opposite forces of
    /// magnitude `force` [N] along the line between the sites, pushing them apart.
    Contact { a: SiteId, b: SiteId, force: f64 },
    /// Moment [N m] and force [N] acting at the body's origin.
    Wrench {
        body: BodyId,
        moment: Vector3<f64>,
        force: Vector3<f64>,
        frame: LoadFrame,
    },
}

impl ExternalLoad {
    /// The load with its forces and moments multiplied by `k` (a load ramped in or out).
    pub fn scaled(&self, k: f64) -> ExternalLoad {
        match *self {
            ExternalLoad::SiteForce { site, force, frame } => ExternalLoad::SiteForce {
                site,
                force: force * k,
                frame,
            },
            ExternalLoad::PointForce {
                body,
                point,
                force,
                frame,
            } => ExternalLoad::PointForce {
                body,
                point,
                force: force * k,
                frame,
            },
            ExternalLoad::Wrench {
                body,
                moment,
                force,
                frame,
            } => ExternalLoad::Wrench {
                body,
                moment: moment * k,
                force: force * k,
                frame,
            },
            ExternalLoad::Contact { a, b, force } => ExternalLoad::Contact {
                a,
                b,
                force: force * k,
            },
        }
    }
}

/// The coordinates a load's vectors are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadFrame {
    World,
    Body,
}

/// Scratch and results of [`inverse_dynamics`], sized once for a model.
#[derive(Debug, Clone)]
pub struct DynamicsData {
    body_velocity: Vec<Vector6<f64>>,
    body_acceleration: Vec<Vector6<f64>>,
    body_force: Vec<Vector6<f64>>,
    body_external: Vec<Vector6<f64>>,
    torque: Vec<f64>,
}

impl DynamicsData {
    pub fn new(model: &Model) -> Self {
        DynamicsData {
            body_velocity: vec![Vector6::zeros(); model.n_bodies()],
            body_acceleration: vec![Vector6::zeros(); model.n_bodies()],
            body_force: vec![Vector6::zeros(); model.n_bodies()],
            body_external: vec![Vector6::zeros(); model.n_bodies()],
            torque: vec![0.0; model.n_dof()],
        }
    }

    /// Joint torques of the last [`inverse_dynamics`] call [N m], `n_dof`.
    pub fn torque(&self) -> &[f64] {
        &self.torque
    }

    /// Spatial velocity of each body [angular; linear at the world origin], `n_bodies`.
    pub fn body_velocity(&self) -> &[Vector6<f64>] {
        &self.body_velocity
    }
}

/// A velocity or acceleration input that does not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicsError {
    #[error("{what} has {got} entries but the model has {expected} DoF")]
    WrongLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{what} of joint `{joint}` is {value}, which is not a finite number")]
    NonFinite {
        what: &'static str,
        joint: String,
        value: f64,
    },
    #[error("an external load's vectors are not finite")]
    NonFiniteLoad,
}

fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (v.fixed_rows::<3>(0), v.fixed_rows::<3>(3));
    let (mw, ml) = (m.fixed_rows::<3>(0), m.fixed_rows::<3>(3));
    let a = w.cross(&mw);
    let b = w.cross(&ml) + vl.cross(&mw);
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (v.fixed_rows::<3>(0), v.fixed_rows::<3>(3));
    let (n, fl) = (f.fixed_rows::<3>(0), f.fixed_rows::<3>(3));
    let a = w.cross(&n) + vl.cross(&fl);
    let b = w.cross(&fl);
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

fn join(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Motion subspace of joint j in world coordinates.
fn subspace(kin: &KinematicsData, j: usize) -> Vector6<f64> {
    let s = kin.joint_xaxis[j];
    join(s, kin.joint_xanchor[j].cross(&s))
}

/// Motion subspace of coupled joint c (per unit of its own angle) in world coordinates.
fn coupled_subspace(kin: &KinematicsData, c: usize) -> Vector6<f64> {
    let s = kin.coupled_xaxis[c];
    join(s, kin.coupled_xanchor[c].cross(&s))
}

/// I v for body b's spatial inertia about the world origin: with mass m, world centre of mass
/// c and world inertia Ic about c, I [w; v] = [Ic w + m c x (v + w x c); m (v + w x c)].
fn inertia_times(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>, x: &Vector6<f64>) -> Vector6<f64> {
    let (w, v) = (
        x.fixed_rows::<3>(0).into_owned(),
        x.fixed_rows::<3>(3).into_owned(),
    );
    // Linear velocity of the centre of mass.
    let vc = v + w.cross(c);
    let p = vc * m;
    join(ic * w + c.cross(&p), p)
}

/// Inverse dynamics at the posture of the last [`crate::forward`] call (which `kin` holds),
/// with joint velocities `qd` [rad/s] and accelerations `qdd` [rad/s^2], gravity `gravity`
/// [m/s^2, world] and external `loads`. The torques are in [`DynamicsData::torque`].
pub fn inverse_dynamics(
    model: &Model,
    kin: &KinematicsData,
    dyn_data: &mut DynamicsData,
    qd: &[f64],
    qdd: &[f64],
    gravity: &Vector3<f64>,
    loads: &[ExternalLoad],
) -> Result<(), DynamicsError> {
    for (what, v) in [("velocity", qd), ("acceleration", qdd)] {
        if v.len() != model.n_dof() {
            return Err(DynamicsError::WrongLength {
                what,
                expected: model.n_dof(),
                got: v.len(),
            });
        }
        if let Some((j, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(DynamicsError::NonFinite {
                what,
                joint: model.joint_name()[j].clone(),
                value,
            });
        }
    }

    // External loads as spatial forces on their bodies.
    for f in dyn_data.body_external.iter_mut() {
        *f = Vector6::zeros();
    }
    for load in loads {
        let (body, point, moment, force, frame) = match *load {
            // At the site's body-frame position now (a moving site's moves with its joint).
            ExternalLoad::SiteForce { site, force, frame } => (
                model.site_body()[site.index()],
                match model.site_motion()[site.index()] {
                    None => model.site_pos()[site.index()],
                    Some(_) => {
                        let b = model.site_body()[site.index()].index();
                        kin.body_xrot[b].tr_mul(&(kin.site_xpos[site.index()] - kin.body_xpos[b]))
                    }
                },
                Vector3::zeros(),
                force,
                frame,
            ),
            ExternalLoad::PointForce {
                body,
                point,
                force,
                frame,
            } => (body, point, Vector3::zeros(), force, frame),
            ExternalLoad::Wrench {
                body,
                moment,
                force,
                frame,
            } => (body, Vector3::zeros(), moment, force, frame),
            ExternalLoad::Contact { a, b, force } => {
                if !force.is_finite() {
                    return Err(DynamicsError::NonFiniteLoad);
                }
                let (pa, pb) = (kin.site_xpos[a.index()], kin.site_xpos[b.index()]);
                // Coincident sites give no direction: no force.
                let dir = (pa - pb).try_normalize(1e-12).unwrap_or_default();
                for (site, p, f) in [(a, pa, dir * force), (b, pb, -dir * force)] {
                    let body = model.site_body()[site.index()].index();
                    dyn_data.body_external[body] += join(p.cross(&f), f);
                }
                continue;
            }
        };
        let b = body.index();
        let rot = kin.body_xrot[b];
        let (moment, force) = match frame {
            LoadFrame::World => (moment, force),
            LoadFrame::Body => (rot * moment, rot * force),
        };
        if !(moment.iter().chain(force.iter()).all(|x| x.is_finite())) {
            return Err(DynamicsError::NonFiniteLoad);
        }
        let at = kin.body_xpos[b] + rot * point;
        dyn_data.body_external[b] += join(moment + at.cross(&force), force);
    }

    // Forward pass: velocities, accelerations, and each body's net force.
    let root_acc = join(Vector3::zeros(), -gravity);
    for b in model.body_ids() {
        let i = b.index();
        let (mut v, mut a) = match model.body_parent()[i] {
            Some(p) => (
                dyn_data.body_velocity[p.index()],
                dyn_data.body_acceleration[p.index()],
            ),
            None => (Vector6::zeros(), root_acc),
        };
        for &j in model.body_joints(b) {
            // theta = q unless the joint has an angle function (slope 1, curvature 0: exact).
            let jj = j.index();
            let s = subspace(kin, jj);
            let (slope, curvature) = (kin.joint_slope[jj], kin.joint_curvature[jj]);
            let vj = s * (slope * qd[jj]);
            a += s * (slope * qdd[jj] + curvature * qd[jj] * qd[jj]) + cross_motion(&v, &vj);
            v += vj;
        }
        for &c in model.body_coupled(b) {
            // theta = f(q): theta' = f' qd, theta'' = f' qdd + f'' qd^2.
            let (ci, d) = (c.index(), model.coupled_driver()[c.index()].index());
            let s = coupled_subspace(kin, ci);
            let (slope, curvature) = (kin.coupled_slope[ci], kin.coupled_curvature[ci]);
            let vj = s * (slope * qd[d]);
            a += s * (slope * qdd[d] + curvature * qd[d] * qd[d]) + cross_motion(&v, &vj);
            v += vj;
        }
        dyn_data.body_velocity[i] = v;
        dyn_data.body_acceleration[i] = a;
        let m = model.body_mass()[i];
        let f = if m > 0.0 {
            let rot = kin.body_xrot[i];
            let c = kin.body_xpos[i] + rot * model.body_com()[i];
            let ic = rot * model.body_inertia()[i] * rot.transpose();
            inertia_times(m, &c, &ic, &a) + cross_force(&v, &inertia_times(m, &c, &ic, &v))
        } else {
            Vector6::zeros()
        };
        dyn_data.body_force[i] = f - dyn_data.body_external[i];
    }

    // Backward pass: torques from subtree forces; children before parents. A coupled hinge's
    // torque counts on its driver times f' (virtual work: its rate is f' qd).
    dyn_data.torque.fill(0.0);
    for b in model.body_ids().rev() {
        let i = b.index();
        let f = dyn_data.body_force[i];
        for &j in model.body_joints(b) {
            let jj = j.index();
            dyn_data.torque[jj] += kin.joint_slope[jj] * subspace(kin, jj).dot(&f)
                + model.joint_damping()[jj] * qd[jj]
                + model.joint_armature()[jj] * qdd[jj];
        }
        for &c in model.body_coupled(b) {
            let ci = c.index();
            dyn_data.torque[model.coupled_driver()[ci].index()] +=
                kin.coupled_slope[ci] * coupled_subspace(kin, ci).dot(&f);
        }
        if let Some(p) = model.body_parent()[i] {
            dyn_data.body_force[p.index()] += f;
        }
    }
    // A load at a moving site also works through the site's own motion with its joint:
    // -F . dP/dq on that joint (the column the body forces above do not hold).
    for load in loads {
        let on_site = |site: SiteId, force: Vector3<f64>| {
            model.site_motion()[site.index()]
                .as_ref()
                .map(|m| (m.joint.index(), force.dot(&kin.site_xslope[site.index()])))
        };
        let (a, b) = match *load {
            ExternalLoad::SiteForce { site, force, frame } => {
                let rot = kin.body_xrot[model.site_body()[site.index()].index()];
                let force = match frame {
                    LoadFrame::World => force,
                    LoadFrame::Body => rot * force,
                };
                (on_site(site, force), None)
            }
            ExternalLoad::Contact { a, b, force } => {
                let (pa, pb) = (kin.site_xpos[a.index()], kin.site_xpos[b.index()]);
                let dir = (pa - pb).try_normalize(1e-12).unwrap_or_default();
                (on_site(a, dir * force), on_site(b, -dir * force))
            }
            _ => (None, None),
        };
        for (j, work) in [a, b].into_iter().flatten() {
            dyn_data.torque[j] -= work;
        }
    }
    Ok(())
}

/// Kinetic and potential energy [J] of the bodies at the last [`inverse_dynamics`] call's
/// velocities, with potential -sum m g . c (zero at the world origin). The joints' armature
/// (rotor inertia, imported models only) adds sum armature qd^2 / 2, which is not in it.
pub fn energy(
    model: &Model,
    kin: &KinematicsData,
    dyn_data: &DynamicsData,
    gravity: &Vector3<f64>,
) -> (f64, f64) {
    let (mut kinetic, mut potential) = (0.0, 0.0);
    for b in model.body_ids() {
        let i = b.index();
        let m = model.body_mass()[i];
        if m == 0.0 {
            continue;
        }
        let rot = kin.body_xrot[i];
        let c = kin.body_xpos[i] + rot * model.body_com()[i];
        let ic = rot * model.body_inertia()[i] * rot.transpose();
        let v = dyn_data.body_velocity[i];
        kinetic += 0.5 * v.dot(&inertia_times(m, &c, &ic, &v));
        potential -= m * gravity.dot(&c);
    }
    (kinetic, potential)
}
