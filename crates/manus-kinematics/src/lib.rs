//! manus-kinematics: where the bones are, and how long the muscles are.
//!
//! Free functions over a read-only [`Model`] and a preallocated [`KinematicsData`] (MuJoCo's
//! Model/Data split, Pinocchio's `algorithm(&model, &mut data, inputs)`):
//! - [`forward`]: world poses of bodies, joint axes, sites and wrapping surfaces for a posture.
//! - [`muscle_paths`]: musculotendon lengths L and the moment-arm matrix R = -dL/dq
//!   (`n_dof x n_muscles`), analytic from the path geometry.
//! - [`inverse_dynamics`]: joint torques by recursive Newton-Euler, with gravity, damping and
//!   external loads.
//! - [`passive_torques`]: the joints' passive moments (ligaments, capsule) at a posture.
//! - [`site_jacobian`]: dp/dq of a site's world position (coupled joints and moving sites
//!   included).
//! - [`kinematics_at`]: [`forward`] and [`muscle_paths`] at a posture, the pair most callers
//!   want.
//!
//! Neither allocates: all storage is made once by [`KinematicsData::new`].
//! This crate knows nothing about muscle mechanics, solvers or files.

/// The nalgebra this crate's signatures use (matrices and vectors), re-exported so that
/// callers need not pin the same version.
pub use nalgebra;

pub mod dynamics;
mod jacobian;
pub mod osim_wrap;
pub mod passive;
mod path;
pub mod wrap;

use manus_anatomy::Model;
use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, Vector3};

pub use dynamics::{inverse_dynamics, DynamicsData, ExternalLoad, LoadFrame, DEFAULT_GRAVITY};
pub use jacobian::site_jacobian;
pub use passive::{has_passive, passive_torques};
pub use path::muscle_paths;

/// A posture that cannot be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PostureError {
    #[error("posture has {got} joint angles but the model has {expected} DoF")]
    WrongLength { expected: usize, got: usize },
    #[error("joint `{joint}`: angle is {value}, which is not a finite number")]
    NonFinite { joint: String, value: f64 },
}

/// Per-posture results and scratch, sized for one model. Fields are grouped by the algorithm
/// that writes them; shapes are in the getters' docs.
#[derive(Debug, Clone)]
pub struct KinematicsData {
    // forward
    pub(crate) q: Vec<f64>,
    pub(crate) body_xpos: Vec<Vector3<f64>>,
    pub(crate) body_xrot: Vec<Matrix3<f64>>,
    pub(crate) joint_xaxis: Vec<Vector3<f64>>,
    pub(crate) joint_xanchor: Vec<Vector3<f64>>,
    /// d theta / dq and d2 theta / dq^2 of each DoF's hinge (1 and 0 unless it has a function).
    pub(crate) joint_slope: Vec<f64>,
    pub(crate) joint_curvature: Vec<f64>,
    pub(crate) coupled_xaxis: Vec<Vector3<f64>>,
    pub(crate) coupled_xanchor: Vec<Vector3<f64>>,
    /// d theta / d q_driver and d2 theta / d q_driver^2 of each coupled joint.
    pub(crate) coupled_slope: Vec<f64>,
    pub(crate) coupled_curvature: Vec<f64>,
    pub(crate) site_xpos: Vec<Vector3<f64>>,
    /// d site_xpos / dq of each moving site's own joint (zero for fixed sites).
    pub(crate) site_xslope: Vec<Vector3<f64>>,
    /// Whether any site moves (`muscle_paths` skips the per-segment check otherwise).
    pub(crate) any_moving_site: bool,
    pub(crate) surface_xpos: Vec<Vector3<f64>>,
    pub(crate) surface_xrot: Vec<Matrix3<f64>>,
    // muscle_paths
    pub(crate) branch_length: Vec<f64>,
    pub(crate) muscle_length: Vec<f64>,
    pub(crate) moment_arm: DMatrix<f64>,
    pub(crate) path_point: Vec<Vector3<f64>>,
    pub(crate) branch_point_adr: Vec<usize>,
    pub(crate) branch_point_num: Vec<usize>,
    // per path point of a branch that wraps by OpenSim's rules: its surface (contact points)
    // and the length on it to the next point
    pub(crate) path_point_surface: Vec<Option<manus_anatomy::SurfaceId>>,
    pub(crate) path_point_arc: Vec<f64>,
    // muscle_paths' reuse of a path prefix that consecutive branches of one muscle share
    pub(crate) branch_prefix: Vec<usize>,
    pub(crate) prefix_arm: Vec<f64>,
    // muscle_paths' working space for paths that wrap by OpenSim's rules
    pub(crate) osim_wrap: osim_wrap::WrapScratch,
}

impl KinematicsData {
    /// Allocates everything [`forward`] and [`muscle_paths`] write, for `model`.
    pub fn new(model: &Model) -> Self {
        // Room for every site and two contact points per wrap, per branch.
        let mut branch_point_adr = Vec::with_capacity(model.n_branches());
        let mut total = 0;
        let (mut most_nodes, mut most_wraps) = (0, 0);
        for k in model.branch_ids() {
            branch_point_adr.push(total);
            let wraps = model.branch_wraps(k).len();
            total += 2 * wraps
                + model
                    .branch_path(k)
                    .iter()
                    .map(|n| match n {
                        manus_anatomy::PathNode::Site(_)
                        | manus_anatomy::PathNode::Conditional { .. } => 1,
                        manus_anatomy::PathNode::Wrap { .. } => 2,
                    })
                    .sum::<usize>();
            if wraps > 0 {
                most_nodes = most_nodes.max(model.branch_path(k).len());
                most_wraps = most_wraps.max(wraps);
            }
        }
        // How many leading path nodes each branch shares with the branch before it (of the same
        // muscle), cut back to end on a site: `muscle_paths` computes that part once.
        let ids: Vec<manus_anatomy::BranchId> = model.branch_ids().collect();
        let branch_prefix = (0..ids.len())
            .map(|ki| {
                if ki == 0 || model.branch_muscle()[ki - 1] != model.branch_muscle()[ki] {
                    return 0;
                }
                let (a, b) = (model.branch_path(ids[ki - 1]), model.branch_path(ids[ki]));
                let mut n = a.iter().zip(b).take_while(|(x, y)| x == y).count();
                // Whole branches are never shared: a slip adds at least its insertion.
                n = n.min(a.len() - 1).min(b.len() - 1);
                while n > 0 && !matches!(b[n - 1], manus_anatomy::PathNode::Site(_)) {
                    n -= 1;
                }
                // A prefix of one site has no segment to reuse.
                if n < 2 {
                    0
                } else {
                    n
                }
            })
            .collect();
        KinematicsData {
            q: vec![0.0; model.n_dof()],
            body_xpos: vec![Vector3::zeros(); model.n_bodies()],
            body_xrot: vec![Matrix3::identity(); model.n_bodies()],
            joint_xaxis: vec![Vector3::zeros(); model.n_dof()],
            joint_xanchor: vec![Vector3::zeros(); model.n_dof()],
            joint_slope: vec![1.0; model.n_dof()],
            joint_curvature: vec![0.0; model.n_dof()],
            coupled_xaxis: vec![Vector3::zeros(); model.n_coupled()],
            coupled_xanchor: vec![Vector3::zeros(); model.n_coupled()],
            coupled_slope: vec![0.0; model.n_coupled()],
            coupled_curvature: vec![0.0; model.n_coupled()],
            site_xpos: vec![Vector3::zeros(); model.n_sites()],
            site_xslope: vec![Vector3::zeros(); model.n_sites()],
            any_moving_site: model.site_motion().iter().any(Option::is_some),
            surface_xpos: vec![Vector3::zeros(); model.n_surfaces()],
            surface_xrot: vec![Matrix3::identity(); model.n_surfaces()],
            branch_length: vec![0.0; model.n_branches()],
            muscle_length: vec![0.0; model.n_muscles()],
            moment_arm: DMatrix::zeros(model.n_dof(), model.n_muscles()),
            path_point: vec![Vector3::zeros(); total],
            path_point_surface: vec![None; total],
            path_point_arc: vec![0.0; total],
            branch_point_adr,
            branch_point_num: vec![0; model.n_branches()],
            branch_prefix,
            prefix_arm: vec![0.0; model.n_dof()],
            osim_wrap: osim_wrap::WrapScratch::with_capacity(most_nodes, most_wraps),
        }
    }

    /// The posture of the last [`forward`] call [rad], `n_dof`.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// World position of each body frame's origin [m], `n_bodies`.
    pub fn body_xpos(&self) -> &[Vector3<f64>] {
        &self.body_xpos
    }

    /// World orientation of each body frame (columns are its axes), `n_bodies`.
    pub fn body_xrot(&self) -> &[Matrix3<f64>] {
        &self.body_xrot
    }

    /// World direction of each joint axis (unit), `n_dof`.
    pub fn joint_xaxis(&self) -> &[Vector3<f64>] {
        &self.joint_xaxis
    }

    /// World position of each joint's anchor [m], `n_dof`.
    pub fn joint_xanchor(&self) -> &[Vector3<f64>] {
        &self.joint_xanchor
    }

    /// d theta / dq of each DoF's hinge at the last posture: 1 unless the joint has an angle
    /// function, `n_dof`.
    pub fn joint_slope(&self) -> &[f64] {
        &self.joint_slope
    }

    /// World direction of each coupled joint's axis (unit), `n_coupled`.
    pub fn coupled_xaxis(&self) -> &[Vector3<f64>] {
        &self.coupled_xaxis
    }

    /// World position of each coupled joint's anchor [m], `n_coupled`.
    pub fn coupled_xanchor(&self) -> &[Vector3<f64>] {
        &self.coupled_xanchor
    }

    /// d theta / d q of each coupled joint at the last posture (its driver's q), `n_coupled`.
    pub fn coupled_slope(&self) -> &[f64] {
        &self.coupled_slope
    }

    /// World position of each site [m], `n_sites`.
    pub fn site_xpos(&self) -> &[Vector3<f64>] {
        &self.site_xpos
    }

    /// For each moving site, how its world position changes with its own joint's angle
    /// [m/rad] (on top of its body's motion); zero for fixed sites, `n_sites`.
    pub fn site_xslope(&self) -> &[Vector3<f64>] {
        &self.site_xslope
    }

    /// World centre of each wrapping surface [m], `n_surfaces`.
    pub fn surface_xpos(&self) -> &[Vector3<f64>] {
        &self.surface_xpos
    }

    /// World orientation of each wrapping surface, `n_surfaces`.
    pub fn surface_xrot(&self) -> &[Matrix3<f64>] {
        &self.surface_xrot
    }

    /// Musculotendon length L = sum_k share_k L_k [m], `n_muscles`.
    pub fn muscle_length(&self) -> &[f64] {
        &self.muscle_length
    }

    /// Length of each branch (a muscle's whole path, or common path + one slip) [m],
    /// `n_branches`.
    pub fn branch_length(&self) -> &[f64] {
        &self.branch_length
    }

    /// Moment arms R[j][i] = -dL_i/dq_j [m], `n_dof x n_muscles`, so that tau = R F.
    pub fn moment_arm(&self) -> &DMatrix<f64> {
        &self.moment_arm
    }

    /// The points of branch `k`'s path as last computed: sites and wrap contact points, origin
    /// first (for drawing and inspection).
    pub fn branch_points(&self, k: manus_anatomy::BranchId) -> &[Vector3<f64>] {
        let adr = self.branch_point_adr[k.index()];
        &self.path_point[adr..adr + self.branch_point_num[k.index()]]
    }

    /// For a branch that wraps by OpenSim's rules (`Model::branch_wraps`), per point of
    /// [`KinematicsData::branch_points`]: the surface it is a contact point on (`None` for a
    /// site), and the length along that surface to the next point (0 where the path goes
    /// straight to it). `None` and 0 throughout for other branches.
    pub fn branch_point_wraps(
        &self,
        k: manus_anatomy::BranchId,
    ) -> (&[Option<manus_anatomy::SurfaceId>], &[f64]) {
        let adr = self.branch_point_adr[k.index()];
        let range = adr..adr + self.branch_point_num[k.index()];
        (
            &self.path_point_surface[range.clone()],
            &self.path_point_arc[range],
        )
    }
}

/// Forward kinematics and the muscle paths at posture `q` [rad]: body, site and surface poses,
/// then every musculotendon length and the moment-arm matrix (what [`forward`] and
/// [`muscle_paths`] compute in turn). Allocates nothing.
pub fn kinematics_at(
    model: &Model,
    data: &mut KinematicsData,
    q: &[f64],
) -> Result<(), PostureError> {
    forward(model, data, q)?;
    muscle_paths(model, data);
    Ok(())
}

/// Forward kinematics: world poses of bodies, joint axes and anchors, sites and surfaces at
/// posture `q` [rad] (`n_dof`, DoF order). Hinge semantics as MuJoCo's (docs/conventions.md):
/// each joint turns its body about its axis through its anchor by `q - reference` (by
/// `function(q) - reference` when it has an angle function); a coupled joint by
/// `f(q_driver) - reference`.
pub fn forward(model: &Model, data: &mut KinematicsData, q: &[f64]) -> Result<(), PostureError> {
    if q.len() != model.n_dof() {
        return Err(PostureError::WrongLength {
            expected: model.n_dof(),
            got: q.len(),
        });
    }
    if let Some((j, &value)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PostureError::NonFinite {
            joint: model.joint_name()[j].clone(),
            value,
        });
    }
    data.q.copy_from_slice(q);

    for b in model.body_ids() {
        let i = b.index();
        let local_rot = model.body_quat()[i].to_rotation_matrix().into_inner();
        let (mut pos, mut rot) = match model.body_parent()[i] {
            Some(p) => {
                let (ppos, prot) = (data.body_xpos[p.index()], data.body_xrot[p.index()]);
                (ppos + prot * model.body_pos()[i], prot * local_rot)
            }
            None => (model.body_pos()[i], local_rot),
        };
        for &j in model.body_joints(b) {
            let jj = j.index();
            let anchor = pos + rot * model.joint_pos()[jj];
            let axis_local = model.joint_axis()[jj];
            data.joint_xanchor[jj] = anchor;
            data.joint_xaxis[jj] = rot * axis_local.into_inner();
            let theta = match &model.joint_function()[jj] {
                None => q[jj],
                Some(f) => {
                    let [theta, slope, curvature] = f.eval(q[jj]);
                    data.joint_slope[jj] = slope;
                    data.joint_curvature[jj] = curvature;
                    theta
                }
            };
            let angle = theta - model.joint_reference()[jj];
            let turn = Rotation3::from_axis_angle(&axis_local, angle).into_inner();
            rot *= turn;
            // The anchor stays where it is.
            pos = anchor - rot * model.joint_pos()[jj];
        }
        for &c in model.body_coupled(b) {
            let ci = c.index();
            let anchor = pos + rot * model.coupled_pos()[ci];
            let axis_local = model.coupled_axis()[ci];
            data.coupled_xanchor[ci] = anchor;
            data.coupled_xaxis[ci] = rot * axis_local.into_inner();
            let [theta, slope, curvature] =
                model.coupled_function()[ci].eval(q[model.coupled_driver()[ci].index()]);
            data.coupled_slope[ci] = slope;
            data.coupled_curvature[ci] = curvature;
            let turn =
                Rotation3::from_axis_angle(&axis_local, theta - model.coupled_reference()[ci])
                    .into_inner();
            rot *= turn;
            pos = anchor - rot * model.coupled_pos()[ci];
        }
        data.body_xpos[i] = pos;
        data.body_xrot[i] = rot;
    }
    for s in model.site_ids() {
        let (i, b) = (s.index(), model.site_body()[s.index()].index());
        let local = match &model.site_motion()[i] {
            None => model.site_pos()[i],
            Some(m) => {
                let (p, slope) = m.at(q[m.joint.index()]);
                data.site_xslope[i] = data.body_xrot[b] * slope;
                p
            }
        };
        data.site_xpos[i] = data.body_xpos[b] + data.body_xrot[b] * local;
    }
    for w in model.surface_ids() {
        let (i, b) = (w.index(), model.surface_body()[w.index()].index());
        data.surface_xpos[i] = data.body_xpos[b] + data.body_xrot[b] * model.surface_pos()[i];
        data.surface_xrot[i] =
            data.body_xrot[b] * model.surface_quat()[i].to_rotation_matrix().into_inner();
    }
    Ok(())
}

/// Unit vector helper that returns `None` for a near-zero vector.
#[inline]
pub(crate) fn unit(v: &Vector3<f64>) -> Option<Unit<Vector3<f64>>> {
    Unit::try_new(*v, 1e-14)
}
