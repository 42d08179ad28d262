//! `compile`: check a spec once and build the immutable [`Model`].
//!
//! Every check runs even after a fault is found, so one pass reports everything wrong with a
//! file. Checks that need a resolved name (a site's body, a path's sites) are skipped for
//! items whose name did not resolve, which keeps the report to root causes.

use std::collections::HashMap;

use nalgebra::{Matrix3, Quaternion, SymmetricEigen, Unit, UnitQuaternion, Vector3};

use crate::error::{Fault, ItemKind, ModelError};
use crate::function::{CouplingFn, Spline};
use crate::model::{
    BodyId, CoupledId, JointId, Model, MovingSite, MuscleId, Passive, PassiveBand, PathNode,
    PathWrap, SiteId, Stop, SurfaceId,
};
use crate::spec::{
    AnatomySpec, CoupledJointSpec, CouplingFunction, Inertial, JointSpec, MuscleSpec,
    PassiveElastic, PassiveSpec, PathElement, Shape, SiteSpec, StopEnds, StopSpec, SurfaceSpec,
};

/// How far a written quaternion's norm may be from 1 before it is an error. Four-decimal
/// quaternions typed by hand are off by ~1e-4; anything beyond 1e-3 is a mistake, not rounding.
/// Accepted quaternions are normalised.
const QUAT_NORM_TOLERANCE: f64 = 1e-3;

/// Tolerance on the sum of slip shares (1 within 1e-9).
const SHARE_SUM_TOLERANCE: f64 = 1e-9;

/// Relative slack on the inertia triangle inequality, so that a thin rod (I1 = I2 + I3 up to
/// rounding) is accepted.
const TRIANGLE_SLACK: f64 = 1e-9;

/// Checks `spec` and builds the [`Model`], or returns every fault found. One function per kind
/// of item (bodies, joints, coupled joints, sites, surfaces, muscles), called in that order so
/// that each finds the names it refers to.
pub fn compile(spec: &AnatomySpec) -> Result<Model, ModelError> {
    let mut c = Checker::default();
    let body_index = c.names(ItemKind::Body, spec.bodies.iter().map(|b| b.name.as_str()));
    let names = Names {
        joints: c.names(
            ItemKind::Joint,
            spec.joints
                .iter()
                .map(|j| j.name.as_str())
                .chain(spec.coupled_joints.iter().map(|j| j.name.as_str())),
        ),
        sites: c.names(ItemKind::Site, spec.sites.iter().map(|s| s.name.as_str())),
        surfaces: c.names(
            ItemKind::Surface,
            spec.surfaces.iter().map(|s| s.name.as_str()),
        ),
    };
    c.names(
        ItemKind::Muscle,
        spec.muscles.iter().map(|m| m.name.as_str()),
    );

    let tree = body_tree(&mut c, spec, &body_index);
    // `None`: no such body. `Some(None)`: the body exists but is not reachable from the root,
    // which is already reported (unknown parent, cycle) and must not cascade.
    let body_lookup = |name: &str| -> Option<Option<BodyId>> {
        body_index.get(name).map(|&i| {
            Some(tree.new_id[i])
                .filter(|&n| n != usize::MAX)
                .map(BodyId::from_usize)
        })
    };
    let bodies = body_numbers(&mut c, spec, &tree);
    let body_parent: Vec<Option<BodyId>> = tree
        .order
        .iter()
        .map(|&old| tree.parent_of[old].map(|p| BodyId::from_usize(tree.new_id[p])))
        .collect();
    let n_bodies = tree.order.len();

    let joints: Vec<CompiledJoint> = spec
        .joints
        .iter()
        .enumerate()
        .map(|(k, joint)| {
            let id = JointId::from_usize(k);
            compile_joint(&mut c, spec, joint, id, &names.joints, &body_lookup)
        })
        .collect();
    let joint_body: Vec<BodyId> = joints.iter().map(|j| j.body).collect();
    // Joints grouped by body, DoF order within a body.
    let (body_joint_adr, body_joint_num, list) = group_by_body(n_bodies, &joint_body);
    let body_joint_list: Vec<JointId> = list.into_iter().map(JointId::from_usize).collect();

    let n_joints = spec.joints.len();
    let coupled: Vec<CompiledCoupled> = spec
        .coupled_joints
        .iter()
        .map(|cj| {
            compile_coupled(
                &mut c,
                cj,
                &names.joints,
                n_joints,
                &joint_body,
                &body_lookup,
            )
        })
        .collect();
    let passive_bands = check_passive_bands(&mut c, spec, &names.joints);
    let coupled_body: Vec<BodyId> = coupled.iter().map(|cj| cj.body).collect();
    let (body_coupled_adr, body_coupled_num, list) = group_by_body(n_bodies, &coupled_body);
    let body_coupled_list: Vec<CoupledId> = list.into_iter().map(CoupledId::from_usize).collect();

    let sites: Vec<(BodyId, Vector3<f64>, Option<MovingSite>)> = spec
        .sites
        .iter()
        .map(|site| compile_site(&mut c, spec, site, &names.joints, n_joints, &body_lookup))
        .collect();
    let surfaces: Vec<(BodyId, Vector3<f64>, UnitQuaternion<f64>, Shape)> = spec
        .surfaces
        .iter()
        .map(|surface| compile_surface(&mut c, surface, &body_lookup))
        .collect();
    let surface_shape: Vec<Shape> = surfaces.iter().map(|s| s.3).collect();

    let mut branches = Branches::default();
    for (mi, muscle) in spec.muscles.iter().enumerate() {
        compile_muscle(
            &mut c,
            spec,
            muscle,
            mi,
            &names,
            &surface_shape,
            &mut branches,
        );
    }

    if !c.faults.is_empty() {
        return Err(ModelError {
            model: spec.name.clone(),
            faults: c.faults,
        });
    }

    let order = &tree.order;
    let stops: Vec<Stop> = joints
        .iter()
        .flat_map(|j| j.stops.iter().cloned())
        .collect();
    let Branches {
        muscle_branch_adr,
        muscle_branch_num,
        branch_muscle,
        branch_slip,
        branch_share,
        branch_node_adr,
        branch_node_num,
        path_node,
        branch_wrap_adr,
        branch_wrap_num,
        path_wrap,
    } = branches;
    let reorder = |v: &dyn Fn(usize) -> String| order.iter().map(|&i| v(i)).collect::<Vec<_>>();
    Ok(Model {
        name: spec.name.clone(),
        description: spec.description.clone(),
        body_name: reorder(&|i| spec.bodies[i].name.clone()),
        body_parent,
        body_pos: bodies.pos,
        body_quat: bodies.quat,
        body_mass: bodies.mass,
        body_com: bodies.com,
        body_inertia: bodies.inertia,
        body_joint_adr,
        body_joint_num,
        body_joint_list,
        joint_name: spec.joints.iter().map(|j| j.name.clone()).collect(),
        joint_body,
        joint_axis: joints.iter().map(|j| j.axis).collect(),
        joint_pos: joints.iter().map(|j| j.pos).collect(),
        joint_range: joints.iter().map(|j| j.range).collect(),
        joint_damping: joints.iter().map(|j| j.damping).collect(),
        joint_armature: joints.iter().map(|j| j.armature).collect(),
        joint_reference: joints.iter().map(|j| j.reference).collect(),
        joint_passive: joints.iter().map(|j| j.passive.clone()).collect(),
        passive_bands,
        joint_function: joints.iter().map(|j| j.function.clone()).collect(),
        joint_settle: joints.iter().map(|j| j.settle).collect(),
        stops,
        coupled_name: spec.coupled_joints.iter().map(|j| j.name.clone()).collect(),
        coupled_body,
        coupled_axis: coupled.iter().map(|cj| cj.axis).collect(),
        coupled_pos: coupled.iter().map(|cj| cj.pos).collect(),
        coupled_reference: coupled.iter().map(|cj| cj.reference).collect(),
        coupled_driver: coupled.iter().map(|cj| cj.driver).collect(),
        coupled_function: coupled.into_iter().map(|cj| cj.function).collect(),
        body_coupled_adr,
        body_coupled_num,
        body_coupled_list,
        site_name: spec.sites.iter().map(|s| s.name.clone()).collect(),
        site_body: sites.iter().map(|s| s.0).collect(),
        site_pos: sites.iter().map(|s| s.1).collect(),
        site_motion: sites.into_iter().map(|s| s.2).collect(),
        surface_name: spec.surfaces.iter().map(|s| s.name.clone()).collect(),
        surface_body: surfaces.iter().map(|s| s.0).collect(),
        surface_pos: surfaces.iter().map(|s| s.1).collect(),
        surface_quat: surfaces.iter().map(|s| s.2).collect(),
        surface_shape,
        muscle_name: spec.muscles.iter().map(|m| m.name.clone()).collect(),
        muscle_f_max: spec.muscles.iter().map(|m| m.f_max).collect(),
        muscle_optimal_fiber_length: spec
            .muscles
            .iter()
            .map(|m| m.optimal_fiber_length)
            .collect(),
        muscle_tendon_slack_length: spec.muscles.iter().map(|m| m.tendon_slack_length).collect(),
        muscle_pennation: spec.muscles.iter().map(|m| m.pennation).collect(),
        muscle_ia: spec.muscles.iter().map(|m| m.ia).collect(),
        muscle_source: spec.muscles.iter().map(|m| m.source.clone()).collect(),
        muscle_branch_adr,
        muscle_branch_num,
        branch_muscle,
        branch_slip,
        branch_share,
        branch_node_adr,
        branch_node_num,
        path_node,
        branch_wrap_adr,
        branch_wrap_num,
        path_wrap,
    })
}

/// The index of each name of the spec, by kind.
struct Names<'a> {
    joints: HashMap<&'a str, usize>,
    sites: HashMap<&'a str, usize>,
    surfaces: HashMap<&'a str, usize>,
}

/// What [`body_tree`] finds.
struct BodyTree {
    parent_of: Vec<Option<usize>>,
    order: Vec<usize>,
    new_id: Vec<usize>,
}

/// What [`body_numbers`] finds, in the tree's order.
struct BodyNumbers {
    pos: Vec<Vector3<f64>>,
    quat: Vec<UnitQuaternion<f64>>,
    mass: Vec<f64>,
    com: Vec<Vector3<f64>>,
    inertia: Vec<Matrix3<f64>>,
}

/// One joint as [`compile_joint`] checks it.
struct CompiledJoint {
    body: BodyId,
    axis: Unit<Vector3<f64>>,
    pos: Vector3<f64>,
    range: [f64; 2],
    damping: f64,
    armature: f64,
    reference: f64,
    passive: Option<Passive>,
    function: Option<CouplingFn>,
    settle: Option<f64>,
    stops: Vec<Stop>,
}

/// One coupled joint as [`compile_coupled`] checks it.
struct CompiledCoupled {
    body: BodyId,
    axis: Unit<Vector3<f64>>,
    pos: Vector3<f64>,
    reference: f64,
    driver: JointId,
    function: CouplingFn,
}

/// The muscles' branches (one per slip, or one for a muscle without) and their paths, as
/// [`compile_muscle`] appends them.
#[derive(Default)]
struct Branches {
    muscle_branch_adr: Vec<usize>,
    muscle_branch_num: Vec<usize>,
    branch_muscle: Vec<MuscleId>,
    branch_slip: Vec<Option<String>>,
    branch_share: Vec<f64>,
    branch_node_adr: Vec<usize>,
    branch_node_num: Vec<usize>,
    path_node: Vec<PathNode>,
    branch_wrap_adr: Vec<usize>,
    branch_wrap_num: Vec<usize>,
    path_wrap: Vec<PathWrap>,
}

/// The body tree: each body's parent, the preorder from the root (parents before children,
/// children in spec order) and each body's place in it (`usize::MAX` for a body the root does
/// not reach); a missing or second root, an unknown parent and a cycle are faults.
fn body_tree(c: &mut Checker, spec: &AnatomySpec, body_index: &HashMap<&str, usize>) -> BodyTree {
    let n_bodies = spec.bodies.len();
    let mut parent_of: Vec<Option<usize>> = vec![None; n_bodies];
    let mut roots = Vec::new();
    for (i, body) in spec.bodies.iter().enumerate() {
        match &body.parent {
            None => roots.push(i),
            Some(p) => match body_index.get(p.as_str()) {
                Some(&pi) => parent_of[i] = Some(pi),
                None => c.push(Fault::UnknownParent {
                    body: body.name.clone(),
                    parent: p.clone(),
                }),
            },
        }
    }
    match roots.len() {
        0 if n_bodies > 0 => c.push(Fault::NoRoot),
        0 | 1 => {}
        _ => c.push(Fault::MultipleRoots {
            roots: roots.iter().map(|&i| spec.bodies[i].name.clone()).collect(),
        }),
    }
    if n_bodies == 0 {
        c.push(Fault::NoRoot);
    }
    // Preorder from the root(s), children in spec order: parents get smaller ids than children.
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n_bodies];
    for (i, p) in parent_of.iter().enumerate() {
        if let Some(p) = *p {
            children[p].push(i);
        }
    }
    let mut order = Vec::with_capacity(n_bodies);
    let mut stack: Vec<usize> = roots.iter().rev().copied().collect();
    while let Some(b) = stack.pop() {
        order.push(b);
        stack.extend(children[b].iter().rev());
    }
    if order.len() < n_bodies {
        let mut reached = vec![false; n_bodies];
        for &b in &order {
            reached[b] = true;
        }
        // Unreached bodies whose parent resolved lie on or below a cycle of parents.
        let bodies: Vec<String> = (0..n_bodies)
            .filter(|&i| !reached[i] && parent_of[i].is_some())
            .map(|i| spec.bodies[i].name.clone())
            .collect();
        if !bodies.is_empty() {
            c.push(Fault::Cycle { bodies });
        }
    }
    let mut new_id = vec![usize::MAX; n_bodies];
    for (new, &old) in order.iter().enumerate() {
        new_id[old] = new;
    }
    BodyTree {
        parent_of,
        order,
        new_id,
    }
}

/// Each body's pose and mass properties, in the tree's order.
fn body_numbers(c: &mut Checker, spec: &AnatomySpec, tree: &BodyTree) -> BodyNumbers {
    let (order, new_id) = (&tree.order, &tree.new_id);
    let mut body_pos = vec![Vector3::zeros(); order.len()];
    let mut body_quat = vec![UnitQuaternion::identity(); order.len()];
    let mut body_mass = vec![0.0; order.len()];
    let mut body_com = vec![Vector3::zeros(); order.len()];
    let mut body_inertia = vec![Matrix3::zeros(); order.len()];
    for (i, body) in spec.bodies.iter().enumerate() {
        let item = &body.name;
        let pos = c.vec3(ItemKind::Body, item, "pos", body.pos);
        let quat = c.quat(ItemKind::Body, item, "quat", body.quat);
        let (mass, com, inertia) = match &body.inertial {
            None => (0.0, Vector3::zeros(), Matrix3::zeros()),
            Some(inertial) => c.inertial(item, inertial),
        };
        if new_id[i] != usize::MAX {
            let n = new_id[i];
            body_pos[n] = pos;
            body_quat[n] = quat;
            body_mass[n] = mass;
            body_com[n] = com;
            body_inertia[n] = inertia;
        }
    }
    BodyNumbers {
        pos: body_pos,
        quat: body_quat,
        mass: body_mass,
        com: body_com,
        inertia: body_inertia,
    }
}

/// One joint of `spec`, checked: its body, numbers, passive element, angle function, settling
/// and stops (`id` is its DoF index).
fn compile_joint(
    c: &mut Checker,
    spec: &AnatomySpec,
    joint: &JointSpec,
    id: JointId,
    joint_index: &HashMap<&str, usize>,
    lookup: &dyn Fn(&str) -> Option<Option<BodyId>>,
) -> CompiledJoint {
    let item = &joint.name;
    let body = c.body_ref(ItemKind::Joint, item, &joint.body, lookup);
    let axis = c.axis(item, joint.axis);
    let pos = c.vec3(ItemKind::Joint, item, "pos", joint.pos);
    let [lo, hi] = joint.range;
    let lo = c.finite(ItemKind::Joint, item, "range", lo);
    let hi = c.finite(ItemKind::Joint, item, "range", hi);
    if lo > hi {
        c.push(Fault::InvalidRange {
            joint: item.clone(),
            min: lo,
            max: hi,
        });
    }
    let damping = joint.damping.unwrap_or(0.0);
    let damping = c.non_negative(ItemKind::Joint, item, "damping", damping);
    let armature = joint.armature.unwrap_or(0.0);
    let armature = c.non_negative(ItemKind::Joint, item, "armature", armature);
    let reference = c.finite(
        ItemKind::Joint,
        item,
        "reference",
        joint.reference.unwrap_or(0.0),
    );
    let passive = joint.passive.as_ref().map(|p| check_passive(c, item, p));
    let function = joint.function.as_ref().map(|f| check_function(c, item, f));
    let settle = joint.settle.as_ref().and_then(|settle| {
        let w = settle.within;
        if joint.stop.is_none() {
            c.push(Fault::InvalidSettle {
                joint: item.clone(),
                what: "is on a joint without a `stop`: it has nothing to settle on (give the \
                       joint its stop, or remove `settle`)"
                    .into(),
            });
            None
        } else if w.is_finite() && w > 0.0 {
            Some(w)
        } else {
            c.push(Fault::InvalidSettle {
                joint: item.clone(),
                what: format!(
                    "`within` is {w} rad; it must be a finite angle above zero (how far from a stop \
                     the joint may settle on it)"
                ),
            });
            None
        }
    });
    let mut stops = Vec::new();
    if let Some(stop) = &joint.stop {
        let when = stop_condition(c, item, stop, joint_index, &spec.joints);
        let (at_lower, at_upper) = stop.at.ends();
        for (lower, angle) in [(true, lo), (false, hi)] {
            if (lower && at_lower) || (!lower && at_upper) {
                stops.push(Stop {
                    joint: id,
                    lower,
                    angle,
                    held: stop.at == StopEnds::Held,
                    when,
                    source: stop.source.clone(),
                });
            }
        }
    }
    CompiledJoint {
        body: body.unwrap_or(BodyId(0)),
        axis,
        pos,
        range: [lo, hi],
        damping,
        armature,
        reference,
        passive,
        function,
        settle,
        stops,
    }
}

/// One coupled joint of `spec`, checked: its body (which may have no DoF joint), numbers,
/// driver (a DoF) and angle function.
fn compile_coupled(
    c: &mut Checker,
    cj: &CoupledJointSpec,
    joint_index: &HashMap<&str, usize>,
    n_joints: usize,
    joint_body: &[BodyId],
    lookup: &dyn Fn(&str) -> Option<Option<BodyId>>,
) -> CompiledCoupled {
    let item = &cj.name;
    let bad = |c: &mut Checker, what: String| {
        c.push(Fault::InvalidCoupling {
            joint: item.clone(),
            what,
        })
    };
    let body = c.body_ref(ItemKind::Joint, item, &cj.body, lookup);
    if let Some(b) = body {
        if joint_body.contains(&b) {
            bad(
                c,
                format!(
                    "body `{}` also has a DoF joint; a body's hinges are either DoF or coupled",
                    cj.body
                ),
            );
        }
    }
    let axis = c.axis(item, cj.axis);
    let pos = c.vec3(ItemKind::Joint, item, "pos", cj.pos);
    let reference = c.finite(
        ItemKind::Joint,
        item,
        "reference",
        cj.reference.unwrap_or(0.0),
    );
    let driver = match joint_index.get(cj.driver.as_str()) {
        Some(&j) if j < n_joints => JointId::from_usize(j),
        Some(_) => {
            bad(
                c,
                format!(
                    "its driver `{}` is itself a coupled joint; drive it by a DoF",
                    cj.driver
                ),
            );
            JointId(0)
        }
        None => {
            bad(
                c,
                format!("its driver `{}` is not a joint of the model", cj.driver),
            );
            JointId(0)
        }
    };
    let function = check_function(c, item, &cj.function);
    CompiledCoupled {
        body: body.unwrap_or(BodyId(0)),
        axis,
        pos,
        reference,
        driver,
        function,
    }
}

/// One site of `spec`, checked: its body, place and, for a moving site, the DoF it moves with
/// and its functions.
fn compile_site(
    c: &mut Checker,
    spec: &AnatomySpec,
    site: &SiteSpec,
    joint_index: &HashMap<&str, usize>,
    n_joints: usize,
    lookup: &dyn Fn(&str) -> Option<Option<BodyId>>,
) -> (BodyId, Vector3<f64>, Option<MovingSite>) {
    let body = c.body_ref(ItemKind::Site, &site.name, &site.body, lookup);
    let pos = c.vec3(ItemKind::Site, &site.name, "pos", site.pos);
    let motion = site.moves.as_ref().map(|m| {
        let mut faults = Vec::new();
        let mut bad = |what: String| {
            faults.push(Fault::InvalidSiteMotion {
                site: site.name.clone(),
                what,
            })
        };
        let joint = match joint_index.get(m.joint.as_str()) {
            Some(&j) if j < n_joints => JointId::from_usize(j),
            _ => {
                bad(format!(
                    "moves with `{}`, which is not a DoF joint of the model",
                    m.joint
                ));
                JointId(0)
            }
        };
        let [x, y, z] = [("x", &m.x), ("y", &m.y), ("z", &m.z)]
            .map(|(axis, f)| compile_function(&mut bad, &format!("its {axis} function"), f));
        for f in faults {
            c.push(f);
        }
        MovingSite {
            joint,
            position: [x, y, z],
            range: spec.joints.get(joint.index()).map_or([0.0; 2], |j| j.range),
        }
    });
    (body.unwrap_or(BodyId(0)), pos, motion)
}

/// One wrapping surface of `spec`, checked: its body, pose and shape's dimensions.
fn compile_surface(
    c: &mut Checker,
    surface: &SurfaceSpec,
    lookup: &dyn Fn(&str) -> Option<Option<BodyId>>,
) -> (BodyId, Vector3<f64>, UnitQuaternion<f64>, Shape) {
    let item = &surface.name;
    let body = c.body_ref(ItemKind::Surface, item, &surface.body, lookup);
    let pos = c.vec3(ItemKind::Surface, item, "pos", surface.pos);
    let quat = c.quat(ItemKind::Surface, item, "quat", surface.quat);
    match surface.shape {
        Shape::Sphere { radius } => {
            c.positive(ItemKind::Surface, item, "radius", radius);
        }
        Shape::Cylinder {
            radius,
            half_length,
        } => {
            c.positive(ItemKind::Surface, item, "radius", radius);
            c.positive(ItemKind::Surface, item, "half_length", half_length);
        }
        Shape::Ellipsoid { radii } => {
            for r in radii {
                c.positive(ItemKind::Surface, item, "radii", r);
            }
        }
    }
    (body.unwrap_or(BodyId(0)), pos, quat, surface.shape)
}

/// One muscle of `spec`, checked (its numbers, its path and slips), appended to `out` as one
/// branch per slip (`mi` is its index).
fn compile_muscle(
    c: &mut Checker,
    spec: &AnatomySpec,
    muscle: &MuscleSpec,
    mi: usize,
    names: &Names<'_>,
    surface_shape: &[Shape],
    out: &mut Branches,
) {
    let item = &muscle.name;
    c.positive(ItemKind::Muscle, item, "f_max", muscle.f_max);
    c.positive(
        ItemKind::Muscle,
        item,
        "optimal_fiber_length",
        muscle.optimal_fiber_length,
    );
    c.positive(
        ItemKind::Muscle,
        item,
        "tendon_slack_length",
        muscle.tendon_slack_length,
    );
    if !(0.0 < muscle.ia && muscle.ia <= 1.0) {
        c.push(Fault::IaOutOfRange {
            muscle: item.clone(),
            ia: muscle.ia,
        });
    }
    if !(muscle.pennation >= 0.0 && muscle.pennation < std::f64::consts::FRAC_PI_2) {
        c.push(Fault::PennationOutOfRange {
            muscle: item.clone(),
            pennation: muscle.pennation,
        });
    }

    let resolve = |elements: &[PathElement], c: &mut Checker| -> Vec<Option<PathNode>> {
        elements
            .iter()
            .map(|e| match e {
                PathElement::Site(s) => c.site_ref(item, s, &names.sites).map(PathNode::Site),
                PathElement::Conditional { site, joint, range } => {
                    let s = c.site_ref(item, site, &names.sites);
                    let j = match names.joints.get(joint.as_str()) {
                        Some(&j) if j < spec.joints.len() => Some(JointId::from_usize(j)),
                        _ => {
                            c.push(Fault::InvalidConditional {
                                muscle: item.clone(),
                                slip: None,
                                site: site.clone(),
                                what: format!("depends on `{joint}`, which is not a DoF joint of the model"),
                            });
                            None
                        }
                    };
                    let [lo, hi] = *range;
                    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                        c.push(Fault::InvalidConditional {
                            muscle: item.clone(),
                            slip: None,
                            site: site.clone(),
                            what: format!("has range [{lo}, {hi}] rad; it needs two finite angles, min <= max"),
                        });
                    }
                    match (s, j) {
                        (Some(site), Some(joint)) => Some(PathNode::Conditional {
                            site,
                            joint,
                            range: *range,
                        }),
                        _ => None,
                    }
                }
                PathElement::Wrap { surface, side } => {
                    let sf = match names.surfaces.get(surface.as_str()) {
                        Some(&i) => Some(SurfaceId::from_usize(i)),
                        None => {
                            c.push(Fault::UnknownSurface {
                                muscle: item.clone(),
                                surface: surface.clone(),
                            });
                            None
                        }
                    };
                    let side = match side {
                        None => Some(None),
                        Some(s) => c.site_ref(item, s, &names.sites).map(Some),
                    };
                    if let Some(s) = sf.filter(|s| {
                        matches!(surface_shape.get(s.index()), Some(Shape::Ellipsoid { .. }))
                    }) {
                        c.push(Fault::InvalidWrap {
                            muscle: item.clone(),
                            surface: spec.surfaces[s.index()].name.clone(),
                            what: "is a MuJoCo wrap over an ellipsoid; MuJoCo wraps over spheres and cylinders only (an ellipsoid takes an OpenSim path wrap, `path_wraps`)".into(),
                        });
                    }
                    match (sf, side) {
                        (Some(surface), Some(side)) => Some(PathNode::Wrap { surface, side }),
                        _ => None,
                    }
                }
            })
            .collect()
    };
    let common = resolve(&muscle.path, c);
    let wraps = c.path_wraps(muscle, &names.surfaces);

    out.muscle_branch_adr.push(out.branch_muscle.len());
    let mut branches: Vec<(Option<String>, f64, Vec<Option<PathNode>>)> = Vec::new();
    if muscle.slips.is_empty() {
        branches.push((None, 1.0, common.clone()));
    } else {
        c.names(ItemKind::Slip, muscle.slips.iter().map(|s| s.name.as_str()));
        let mut sum = 0.0;
        for slip in &muscle.slips {
            c.positive(ItemKind::Slip, &slip.name, "share", slip.share);
            sum += slip.share;
            let mut full = common.clone();
            full.extend(resolve(&slip.path, c));
            branches.push((Some(slip.name.clone()), slip.share, full));
        }
        // Written so that a NaN sum is a fault too.
        if (sum - 1.0).abs() > SHARE_SUM_TOLERANCE || sum.is_nan() {
            c.push(Fault::SlipSharesSum {
                muscle: item.clone(),
                sum,
            });
        }
    }
    for (slip, share, nodes) in branches {
        let raw: Vec<&PathElement> = muscle
            .path
            .iter()
            .chain(
                slip.as_ref()
                    .and_then(|s| muscle.slips.iter().find(|x| &x.name == s))
                    .map(|x| x.path.as_slice())
                    .unwrap_or(&[]),
            )
            .collect();
        c.path_shape(item, slip.as_deref(), &raw);
        out.branch_muscle.push(MuscleId::from_usize(mi));
        out.branch_slip.push(slip);
        out.branch_share.push(share);
        out.branch_node_adr.push(out.path_node.len());
        out.branch_node_num.push(nodes.len());
        out.branch_wrap_adr.push(out.path_wrap.len());
        out.branch_wrap_num.push(wraps.len());
        out.path_wrap.extend_from_slice(&wraps);
        // Unresolved elements are already faults; the model is not built then.
        out.path_node.extend(nodes.into_iter().flatten());
    }
    out.muscle_branch_num
        .push(out.branch_muscle.len() - out.muscle_branch_adr[mi]);
}

/// Items (indices into `item_body`) grouped by body, in item order within a body: each body's
/// start in the list and count, and the list.
fn group_by_body(n_bodies: usize, item_body: &[BodyId]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let (mut adr, mut num) = (vec![0; n_bodies], vec![0; n_bodies]);
    let mut list = Vec::with_capacity(item_body.len());
    for b in 0..n_bodies {
        adr[b] = list.len();
        list.extend((0..item_body.len()).filter(|&i| item_body[i].index() == b));
        num[b] = list.len() - adr[b];
    }
    (adr, num, list)
}

/// A hinge's angle function, compiled; a fault naming the joint when its numbers are not
/// finite or its knots do not make a spline.
fn check_function(c: &mut Checker, joint: &str, f: &CouplingFunction) -> CouplingFn {
    let mut bad = |what: String| {
        c.push(Fault::InvalidCoupling {
            joint: joint.to_string(),
            what,
        })
    };
    compile_function(&mut bad, "the angle function", f)
}

/// A function of a DoF's angle, compiled; `bad` gets what is wrong with it (`label` names it).
fn compile_function(bad: &mut dyn FnMut(String), label: &str, f: &CouplingFunction) -> CouplingFn {
    match f {
        CouplingFunction::Linear { slope, offset } => {
            if !(slope.is_finite() && offset.is_finite()) {
                bad(format!("{label} {slope} q + {offset} is not finite"));
            }
            CouplingFn::Linear {
                slope: *slope,
                offset: *offset,
            }
        }
        CouplingFunction::Spline { x, y } => match Spline::new(x, y) {
            Ok(s) => CouplingFn::Spline(s),
            Err(e) => {
                bad(format!("{label}'s spline: {e}"));
                CouplingFn::Linear {
                    slope: 0.0,
                    offset: 0.0,
                }
            }
        },
    }
}

/// Each (name, value, must not be negative) of a passive element: a fault naming the field when
/// the value is not finite, or negative where it must not be (`why` says why).
fn numbers(bad: &mut dyn FnMut(String), fields: &[(&str, f64, bool)], why: &str) {
    for &(name, v, non_negative) in fields {
        if !v.is_finite() {
            bad(format!("`{name}` is {v}, not a finite number"));
        } else if non_negative && v < 0.0 {
            bad(format!("`{name}` is {v}; {why}"));
        }
    }
}

/// Checks a joint's passive element: every number finite, damping and the exponential and
/// linear stiffnesses non-negative, a polynomial with coefficients and an ordered valid range.
/// A joint's passive element: faults name the joint.
fn check_passive(c: &mut Checker, joint: &str, p: &PassiveSpec) -> Passive {
    let damping = c.non_negative(ItemKind::Joint, joint, "passive.damping", p.damping);
    check_passive_element(c, p, damping, &|what| Fault::InvalidPassive {
        joint: joint.to_string(),
        what,
    })
}

/// A passive element (a joint's or a band's) with its damping already checked; `fault` names
/// its owner.
fn check_passive_element(
    c: &mut Checker,
    p: &PassiveSpec,
    damping: f64,
    fault: &dyn Fn(String) -> Fault,
) -> Passive {
    let mut bad = |what: String| c.push(fault(what));
    match &p.elastic {
        PassiveElastic::Polynomial {
            coefficients,
            valid_range: [lo, hi],
        } => {
            if coefficients.is_empty() {
                bad("polynomial has no coefficients".into());
            }
            if let Some((k, v)) = coefficients
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite())
            {
                bad(format!(
                    "polynomial coefficient {k} is {v}, not a finite number"
                ));
            }
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                bad(format!(
                    "valid range [{lo}, {hi}] rad is not two finite angles with min < max"
                ));
            }
        }
        PassiveElastic::DoubleExponential {
            a1,
            k1,
            q1,
            a2,
            k2,
            q2,
        } => numbers(
            &mut bad,
            &[
                ("a1", *a1, true),
                ("k1", *k1, true),
                ("q1", *q1, false),
                ("a2", *a2, true),
                ("k2", *k2, true),
                ("q2", *q2, false),
            ],
            "amplitudes and rates must not be negative",
        ),
        PassiveElastic::Linear {
            rest,
            k_positive,
            k_negative,
        } => numbers(
            &mut bad,
            &[
                ("rest", *rest, false),
                ("k_positive", *k_positive, true),
                ("k_negative", *k_negative, true),
            ],
            "a stiffness must not be negative",
        ),
        PassiveElastic::Expression { .. } => {}
    }
    let expression = match &p.elastic {
        PassiveElastic::Expression { expression } => {
            match crate::expression::Expression::parse(expression) {
                Ok(e) => Some(e),
                Err(e) => {
                    bad(format!("expression `{expression}`: {e}"));
                    None
                }
            }
        }
        _ => None,
    };
    // The continuation's slopes beyond each end: the tangent's there, held at or below zero.
    let extension_slope = match &p.elastic {
        PassiveElastic::Polynomial {
            coefficients,
            valid_range: [lo, hi],
        } => [*lo, *hi].map(|q| {
            // d/dq sum c_k q^k, lowest power first.
            coefficients
                .iter()
                .enumerate()
                .skip(1)
                .rev()
                .fold(0.0, |acc, (k, c)| acc * q + k as f64 * c)
                .min(0.0)
        }),
        _ => [0.0, 0.0],
    };
    Passive {
        elastic: p.elastic.clone(),
        damping,
        extension_slope,
        source: p.source.clone(),
        expression,
        only: p.only,
    }
}

/// A stop's `when` resolved to (joint, angle), with a fault for a condition that names no
/// joint, names the stop's own joint, is not finite or lies outside that joint's range (never
/// or always met), and for a `Held` stop without one (a joint held everywhere is no DoF).
fn stop_condition(
    c: &mut Checker,
    joint: &str,
    stop: &StopSpec,
    joint_index: &HashMap<&str, usize>,
    joints: &[JointSpec],
) -> Option<(JointId, f64)> {
    let mut fault = |what: String| {
        c.push(Fault::InvalidStop {
            joint: joint.to_string(),
            what,
        })
    };
    let Some(w) = &stop.when else {
        if stop.at == StopEnds::Held {
            fault(
                "is `Held` without `when`: a joint held wherever it is is no degree of freedom \
                 (give `when`, or remove the joint)"
                    .into(),
            );
        }
        return None;
    };
    let Some(&k) = joint_index.get(w.joint.as_str()) else {
        fault(format!(
            "`when` names joint `{}`, which is not a joint of the model",
            w.joint
        ));
        return None;
    };
    if w.joint == joint {
        fault("`when` names the stop's own joint".into());
        return None;
    }
    if k >= joints.len() {
        fault(format!(
            "`when` names coupled joint `{}`; a condition takes a degree of freedom",
            w.joint
        ));
        return None;
    }
    let [lo, hi] = joints[k].range;
    if !w.at_least.is_finite() || w.at_least <= lo || w.at_least > hi {
        fault(format!(
            "`when`'s at_least {} rad is not inside `{}`'s range ({lo}, {hi}]: the condition would \
             always or never hold",
            w.at_least, w.joint
        ));
        return None;
    }
    Some((JointId::from_usize(k), w.at_least))
}

/// The passive bands: each crosses DoF joints of the model, each once, with finite non-zero
/// ratios.
fn check_passive_bands(
    c: &mut Checker,
    spec: &AnatomySpec,
    joint_index: &HashMap<&str, usize>,
) -> Vec<PassiveBand> {
    let n_joints = spec.joints.len();
    let mut names = std::collections::HashSet::new();
    let mut bands = Vec::with_capacity(spec.passive_bands.len());
    for b in &spec.passive_bands {
        let fault = |what: String| Fault::InvalidPassiveBand {
            band: b.name.clone(),
            what,
        };
        if !names.insert(b.name.as_str()) {
            c.push(fault("the name is used by another band".into()));
        }
        if b.joints.is_empty() {
            c.push(fault(
                "it crosses no joint; list the joints and their ratios".into(),
            ));
        }
        let mut joints: Vec<(usize, f64)> = Vec::with_capacity(b.joints.len());
        for bj in &b.joints {
            match joint_index.get(bj.joint.as_str()) {
                Some(&j) if j < n_joints => {
                    if joints.iter().any(|&(k, _)| k == j) {
                        c.push(fault(format!("joint `{}` is listed twice", bj.joint)));
                    } else if !bj.ratio.is_finite() || bj.ratio == 0.0 {
                        c.push(fault(format!(
                            "the ratio at `{}` is {}; it must be a finite, non-zero number",
                            bj.joint, bj.ratio
                        )));
                    } else {
                        joints.push((j, bj.ratio));
                    }
                }
                _ => c.push(fault(format!(
                    "`{}` is not a DoF joint of the model",
                    bj.joint
                ))),
            }
        }
        let damping = b.passive.damping;
        let damping = if damping.is_finite() && damping >= 0.0 {
            damping
        } else {
            c.push(fault(format!(
                "its damping is {damping}; it must be a finite number >= 0"
            )));
            0.0
        };
        let passive = check_passive_element(c, &b.passive, damping, &fault);
        bands.push(PassiveBand {
            name: b.name.clone(),
            joints,
            passive,
        });
    }
    bands
}

/// Collects faults; each helper returns a usable value even when it records a fault, so the
/// remaining checks can go on.
#[derive(Default)]
struct Checker {
    faults: Vec<Fault>,
}

impl Checker {
    fn push(&mut self, fault: Fault) {
        // The common path of a muscle with slips is checked once per slip; report it once.
        if !self.faults.contains(&fault) {
            self.faults.push(fault);
        }
    }

    /// Records duplicate names and returns the first index of each name.
    fn names<'a>(
        &mut self,
        kind: ItemKind,
        names: impl Iterator<Item = &'a str>,
    ) -> HashMap<&'a str, usize> {
        let mut index = HashMap::new();
        let mut count: HashMap<&'a str, usize> = HashMap::new();
        let mut dups = Vec::new();
        for (i, name) in names.enumerate() {
            index.entry(name).or_insert(i);
            let n = count.entry(name).or_insert(0);
            *n += 1;
            if *n == 2 {
                dups.push(name);
            }
        }
        for name in dups {
            self.push(Fault::DuplicateName {
                kind,
                name: name.to_string(),
                count: count[name],
            });
        }
        index
    }

    fn body_ref(
        &mut self,
        kind: ItemKind,
        item: &str,
        body: &str,
        lookup: &dyn Fn(&str) -> Option<Option<BodyId>>,
    ) -> Option<BodyId> {
        match lookup(body) {
            Some(id) => id,
            None => {
                self.push(Fault::UnknownBody {
                    kind,
                    item: item.to_string(),
                    body: body.to_string(),
                });
                None
            }
        }
    }

    fn site_ref(
        &mut self,
        muscle: &str,
        site: &str,
        index: &HashMap<&str, usize>,
    ) -> Option<SiteId> {
        match index.get(site) {
            Some(&i) => Some(SiteId::from_usize(i)),
            None => {
                self.push(Fault::UnknownSite {
                    muscle: muscle.to_string(),
                    site: site.to_string(),
                });
                None
            }
        }
    }

    /// A branch path must have two sites, and every wrap a site right before and after it.
    fn path_shape(&mut self, muscle: &str, slip: Option<&str>, path: &[&PathElement]) {
        let sites = path
            .iter()
            .filter(|e| matches!(e, PathElement::Site(_)))
            .count();
        if sites < 2 {
            self.push(Fault::TooFewSites {
                muscle: muscle.to_string(),
                slip: slip.map(str::to_string),
                count: sites,
            });
        }
        for (i, e) in path.iter().enumerate() {
            if let PathElement::Conditional { site, .. } = e {
                let ends = i == 0 || i + 1 == path.len();
                let by_wrap = [i.checked_sub(1), Some(i + 1)]
                    .into_iter()
                    .flatten()
                    .any(|k| matches!(path.get(k), Some(PathElement::Wrap { .. })));
                if ends || by_wrap {
                    self.push(Fault::InvalidConditional {
                        muscle: muscle.to_string(),
                        slip: slip.map(str::to_string),
                        site: site.clone(),
                        what: (if ends {
                            "is the first or last element of the path; origin and insertion must be plain sites"
                        } else {
                            "is next to a wrap; a wrap needs plain sites on both sides"
                        })
                        .to_string(),
                    });
                }
            }
            if let PathElement::Wrap { surface, .. } = e {
                let is_site = |k: Option<usize>| {
                    k.and_then(|k| path.get(k))
                        .is_some_and(|e| matches!(e, PathElement::Site(_)))
                };
                if !is_site(i.checked_sub(1)) || !is_site(Some(i + 1)) {
                    self.push(Fault::WrapWithoutSites {
                        muscle: muscle.to_string(),
                        slip: slip.map(str::to_string),
                        surface: surface.clone(),
                    });
                }
            }
        }
    }

    /// A muscle's OpenSim path wraps, resolved; faults for an unknown surface, a range outside
    /// the path, and for combining them with MuJoCo wraps or slips.
    fn path_wraps(
        &mut self,
        muscle: &MuscleSpec,
        surface_index: &HashMap<&str, usize>,
    ) -> Vec<PathWrap> {
        let n = muscle.path.len();
        let mut out = Vec::with_capacity(muscle.path_wraps.len());
        for w in &muscle.path_wraps {
            let fault = |what: String| Fault::InvalidWrap {
                muscle: muscle.name.clone(),
                surface: w.surface.clone(),
                what,
            };
            let mut bad = Vec::new();
            if !muscle.slips.is_empty() {
                bad.push(fault("is an OpenSim path wrap on a muscle with slips; OpenSim paths do not branch, so path wraps need a path without slips".into()));
            }
            if muscle
                .path
                .iter()
                .any(|e| matches!(e, PathElement::Wrap { .. }))
            {
                bad.push(fault("is an OpenSim path wrap on a path with MuJoCo `Wrap` elements; a path wraps by one rule or the other".into()));
            }
            let range = match w.range {
                None => Some([0, n.saturating_sub(1)]),
                Some([a, b]) if 1 <= a && a <= b && b <= n => Some([a - 1, b - 1]),
                Some([a, b]) => {
                    bad.push(fault(format!("has range [{a}, {b}]; it needs 1 <= first <= last <= {n} (the path's elements, counted from 1)")));
                    None
                }
            };
            let surface = match surface_index.get(w.surface.as_str()) {
                Some(&i) => Some(SurfaceId::from_usize(i)),
                None => {
                    self.push(Fault::UnknownSurface {
                        muscle: muscle.name.clone(),
                        surface: w.surface.clone(),
                    });
                    None
                }
            };
            let ok = bad.is_empty();
            for f in bad {
                self.push(f);
            }
            if let (Some(surface), Some(range), true) = (surface, range, ok) {
                out.push(PathWrap {
                    surface,
                    quadrant: w.quadrant,
                    method: w.method,
                    range,
                });
            }
        }
        out
    }

    fn finite(&mut self, kind: ItemKind, item: &str, field: &'static str, value: f64) -> f64 {
        if value.is_finite() {
            value
        } else {
            self.push(Fault::NonFinite {
                kind,
                item: item.to_string(),
                field,
                value,
            });
            0.0
        }
    }

    fn positive(&mut self, kind: ItemKind, item: &str, field: &'static str, value: f64) -> f64 {
        let v = self.finite(kind, item, field, value);
        if value.is_finite() && v <= 0.0 {
            self.push(Fault::NonPositive {
                kind,
                item: item.to_string(),
                field,
                value,
            });
        }
        v
    }

    fn non_negative(&mut self, kind: ItemKind, item: &str, field: &'static str, value: f64) -> f64 {
        let v = self.finite(kind, item, field, value);
        if v < 0.0 {
            self.push(Fault::Negative {
                kind,
                item: item.to_string(),
                field,
                value,
            });
        }
        v
    }

    fn vec3(
        &mut self,
        kind: ItemKind,
        item: &str,
        field: &'static str,
        v: [f64; 3],
    ) -> Vector3<f64> {
        Vector3::from(v.map(|x| self.finite(kind, item, field, x)))
    }

    /// A hinge's axis, normalised; a fault when it is not finite or has zero length.
    fn axis(&mut self, joint: &str, axis: [f64; 3]) -> Unit<Vector3<f64>> {
        let axis = self.vec3(ItemKind::Joint, joint, "axis", axis);
        Unit::try_new(axis, 1e-12).unwrap_or_else(|| {
            if axis.iter().all(|v| v.is_finite()) {
                self.push(Fault::ZeroAxis {
                    joint: joint.to_string(),
                });
            }
            Vector3::z_axis()
        })
    }

    fn quat(
        &mut self,
        kind: ItemKind,
        item: &str,
        field: &'static str,
        q: [f64; 4],
    ) -> UnitQuaternion<f64> {
        let [w, x, y, z] = q.map(|x| self.finite(kind, item, field, x));
        let q = Quaternion::new(w, x, y, z);
        let norm = q.norm();
        if q.coords.iter().all(|v| v.is_finite()) && (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
            self.push(Fault::NotUnitQuaternion {
                kind,
                item: item.to_string(),
                field,
                norm,
            });
        }
        if norm > 0.0 {
            UnitQuaternion::from_quaternion(q)
        } else {
            UnitQuaternion::identity()
        }
    }

    /// Mass, centre of mass and inertia tensor in body axes.
    fn inertial(&mut self, body: &str, inertial: &Inertial) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let k = ItemKind::Body;
        match inertial {
            Inertial::Full { mass, com, inertia } => {
                let mass = self.positive(k, body, "mass", *mass);
                let com = self.vec3(k, body, "com", *com);
                let rows = inertia.map(|r| r.map(|x| self.finite(k, body, "inertia", x)));
                let m = Matrix3::from_fn(|i, j| rows[i][j]);
                let finite = inertia.iter().flatten().all(|x| x.is_finite());
                let scale = m.abs().max().max(f64::MIN_POSITIVE);
                let symmetric = (m - m.transpose()).abs().max() <= 1e-9 * scale;
                if finite {
                    if !symmetric {
                        self.push(Fault::InertiaNotPositiveDefinite {
                            body: body.to_string(),
                        });
                    } else {
                        let eig = SymmetricEigen::new(m).eigenvalues;
                        let moments = [eig[0], eig[1], eig[2]];
                        self.moments(body, moments);
                    }
                }
                (mass, com, m)
            }
            Inertial::Principal {
                mass,
                com,
                moments,
                orientation,
            } => {
                let mass = self.positive(k, body, "mass", *mass);
                let com = self.vec3(k, body, "com", *com);
                let moments = moments.map(|x| self.finite(k, body, "moments", x));
                let rot = self.quat(k, body, "orientation", *orientation);
                self.moments(body, moments);
                let d = Matrix3::from_diagonal(&Vector3::from(moments));
                let r = rot.to_rotation_matrix();
                (mass, com, r.matrix() * d * r.matrix().transpose())
            }
        }
    }

    fn moments(&mut self, body: &str, moments: [f64; 3]) {
        if moments.iter().any(|&m| m <= 0.0) {
            self.push(Fault::InertiaNotPositiveDefinite {
                body: body.to_string(),
            });
            return;
        }
        let sum: f64 = moments.iter().sum();
        if moments.iter().any(|&m| m > sum - m + TRIANGLE_SLACK * sum) {
            self.push(Fault::InertiaTriangleInequality {
                body: body.to_string(),
                moments,
            });
        }
    }
}
