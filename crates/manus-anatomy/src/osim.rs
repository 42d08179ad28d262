//! Import of OpenSim 4 model files (`.osim`) into an [`AnatomySpec`]: the subset that maps onto
//! manus's model, with a warning for everything left out or adjusted and an error naming the
//! element for what cannot be imported.
//!
//! Read: `Ground`; `Body` (mass, mass_center, inertia about it: Ixx Iyy Izz Ixy Ixz Iyz) with its
//! `WrapSphere`, `WrapCylinder` and `WrapEllipsoid`s; `WeldJoint`, `PinJoint` and `CustomJoint` (rotations whose
//! function is a `LinearFunction` or `SimmSpline` of one of the joint's coordinates, or
//! `Constant` 0; constant translations) with `PhysicalOffsetFrame`s; coordinates (range, default
//! value); `CoordinateCouplerConstraint`s (their dependent coordinates become coupled joints);
//! muscles of every class with `max_isometric_force`, `optimal_fiber_length`,
//! `tendon_slack_length`, `pennation_angle_at_optimal` (Thelen2003Muscle,
//! Millard2012EquilibriumMuscle, DeGrooteFregly2016Muscle, Schutte1993Muscle_Deprecated, ...)
//! with `PathPoint`s, `ConditionalPathPoint`s and `PathWrap`s; `Marker`s as sites.
//!
//! A path's `PathWrapSet` becomes the muscle's `path_wraps` (quadrant, method and range kept),
//! which `manus_kinematics` wraps by OpenSim's own rules, so wrapped paths are OpenSim's
//! (docs/opensim.md). `WrapTorus` is left out (the paths over it go straight), with a warning
//! naming it; so is an inactive wrap object. Not imported, with an error naming the element:
//! other joint types, rotations that are functions of another joint's coordinate, couplers of
//! several coordinates or chains of them, other constraints, OpenSim 3 files. A
//! `MovingPathPoint` becomes a moving site (`SiteMotion`: its x, y, z functions of a DoF).
//! `ExpressionBasedCoordinateForce`s become their coordinate's passive moment (an expression in
//! q and qdot, `crate::expression`). A `Ligament` built the way manus's export writes a passive
//! band (a cylinder centred on each joint it crosses, `ligament_band`) becomes that band again;
//! other ligaments and other forces (coordinate actuators) are left out with a warning.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::spec::{
    AnatomySpec, BodySpec, CoupledJointSpec, CouplingFunction, Inertial, JointSpec, MuscleSpec,
    PassiveElastic, PassiveSpec, PathElement, PathWrapSpec, Quadrant, Shape, SiteMotion, SiteSpec,
    SurfaceSpec, WrapMethod,
};

/// How far beyond its written range OpenSim keeps a `ConditionalPathPoint` on the path [rad]
/// (`ConditionalPathPoint::isActive`: value >= range[0] - 1e-5 and <= range[1] + 1e-5). The
/// import widens the range by it, the export narrows it back.
pub const CONDITIONAL_SLACK: f64 = 1e-5;

/// A coupler's function times `scale`: `LinearFunction` (slope, intercept) or `SimmSpline`.
fn function_of(
    r: &Reader<'_>,
    f: Node<'_>,
    scale: f64,
) -> Result<CouplingFunction, OsimImportError> {
    let list = |tag: &str| -> Result<Vec<f64>, OsimImportError> {
        let t = text(f, tag).ok_or_else(|| r.err(f, format!("needs <{tag}>")))?;
        let v: Vec<f64> = t
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| r.err(f, format!("<{tag}> `{t}` is not a list of numbers")))?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(r.err(f, format!("<{tag}> `{t}` has a number that is not finite")));
        }
        Ok(v)
    };
    match f.tag_name().name() {
        "LinearFunction" => match list("coefficients")?.as_slice() {
            [a, b] => Ok(CouplingFunction::Linear {
                slope: scale * a,
                offset: scale * b,
            }),
            other => Err(r.err(
                f,
                format!("has {} coefficients; a line has two", other.len()),
            )),
        },
        "SimmSpline" => {
            let (x, y) = (list("x")?, list("y")?);
            // The knots are checked here so that the error names the element.
            crate::function::Spline::new(&x, &y).map_err(|e| r.err(f, e.to_string()))?;
            Ok(CouplingFunction::Spline {
                x,
                y: y.iter().map(|v| scale * v).collect(),
            })
        }
        "Constant" => Ok(CouplingFunction::Linear {
            slope: 0.0,
            offset: scale * r.number(f, "value")?.unwrap_or(0.0),
        }),
        other => Err(r.err(
            f,
            format!(
                "a {other} function is not supported (LinearFunction, SimmSpline and Constant are)"
            ),
        )),
    }
}

/// A `MovingPathPoint`'s motion: its x, y and z functions of one independent coordinate
/// (OpenSim requires the three to be the same one; an axis without a coordinate is constant).
fn moving_point(
    r: &Reader<'_>,
    p: Node<'_>,
    joints: &[JointSpec],
) -> Result<SiteMotion, OsimImportError> {
    let mut coordinate: Option<String> = None;
    let mut axis = |name: &str| -> Result<CouplingFunction, OsimImportError> {
        let holder = child(p, &format!("{name}_location"))
            .ok_or_else(|| r.err(p, format!("needs <{name}_location>")))?;
        let f = holder
            .children()
            .find(|c| c.is_element())
            .ok_or_else(|| r.err(holder, "needs a function"))?;
        let function = function_of(r, f, 1.0)?;
        if let Some(c) = text(p, &format!("socket_{name}_coordinate")).filter(|c| !c.is_empty()) {
            let c = body_of(c);
            match &coordinate {
                Some(other) if *other != c => {
                    return Err(r.err(p, format!("its axes follow `{other}` and `{c}`; OpenSim requires one coordinate for all three")));
                }
                _ => coordinate = Some(c),
            }
        } else if !matches!(function, CouplingFunction::Linear { slope, .. } if slope == 0.0) {
            return Err(r.err(holder, "varies but follows no coordinate"));
        }
        Ok(function)
    };
    let (x, y, z) = (axis("x")?, axis("y")?, axis("z")?);
    let joint = coordinate.ok_or_else(|| r.err(p, "follows no coordinate"))?;
    if !joints.iter().any(|j| j.name == joint) {
        return Err(r.err(p, format!("its coordinate `{joint}` is not an independent coordinate of the model (a moving point must follow a DoF)")));
    }
    Ok(SiteMotion { joint, x, y, z })
}

/// The value of a coupling function at `q`.
fn value_at(f: &CouplingFunction, q: f64) -> f64 {
    match f {
        CouplingFunction::Linear { slope, offset } => slope * q + offset,
        CouplingFunction::Spline { x, y } => {
            crate::function::Spline::new(x, y).map_or(f64::NAN, |s| s.eval(q)[0])
        }
    }
}

/// An imported OpenSim model and what the import left out or adjusted.
#[derive(Debug, Clone)]
pub struct OsimImport {
    pub spec: AnatomySpec,
    pub warnings: Vec<String>,
}

/// Why an .osim file could not be imported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OsimImportError {
    #[error("cannot read OpenSim file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: XML error: {message}", path.display())]
    Xml { path: PathBuf, message: String },
    #[error("{}:{line}: <{element} name=\"{name}\">: {message}", path.display())]
    Element {
        path: PathBuf,
        line: u32,
        element: String,
        name: String,
        message: String,
    },
}

type Node<'a> = roxmltree::Node<'a, 'a>;

fn child<'a>(n: Node<'a>, tag: &str) -> Option<Node<'a>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn text<'a>(n: Node<'a>, tag: &str) -> Option<&'a str> {
    child(n, tag).and_then(|c| c.text()).map(str::trim)
}

/// Every element with tag `tag` under `n`'s `<objects>` lists, in order.
fn objects<'a>(n: Node<'a>) -> impl Iterator<Item = Node<'a>> {
    child(n, "objects")
        .into_iter()
        .flat_map(|o| o.children().filter(|c| c.is_element()))
}

struct Reader<'a> {
    path: &'a Path,
    doc: &'a roxmltree::Document<'a>,
}

impl Reader<'_> {
    fn err(&self, n: Node<'_>, message: impl Into<String>) -> OsimImportError {
        OsimImportError::Element {
            path: self.path.to_path_buf(),
            line: self.doc.text_pos_at(n.range().start).row,
            element: n.tag_name().name().to_string(),
            name: n.attribute("name").unwrap_or("").to_string(),
            message: message.into(),
        }
    }

    fn numbers<const N: usize>(
        &self,
        n: Node<'_>,
        tag: &str,
    ) -> Result<Option<[f64; N]>, OsimImportError> {
        let Some(t) = text(n, tag) else {
            return Ok(None);
        };
        let v: Vec<f64> = t
            .split_whitespace()
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| self.err(n, format!("<{tag}> `{t}` is not {N} number(s)")))?;
        if v.len() != N || v.iter().any(|x| !x.is_finite()) {
            return Err(self.err(n, format!("<{tag}> `{t}` is not {N} finite number(s)")));
        }
        let mut out = [0.0; N];
        out.copy_from_slice(&v);
        Ok(Some(out))
    }

    fn number(&self, n: Node<'_>, tag: &str) -> Result<Option<f64>, OsimImportError> {
        Ok(self.numbers::<1>(n, tag)?.map(|[v]| v))
    }
}

/// Body-fixed X-Y-Z Euler angles (OpenSim's orientation) as a rotation.
fn from_euler(e: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), e[0])
        * Rotation3::from_axis_angle(&Vector3::y_axis(), e[1])
        * Rotation3::from_axis_angle(&Vector3::z_axis(), e[2])
}

fn quat_array(r: &Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    [q.w, q.i, q.j, q.k]
}

/// The body a frame path names ("/bodyset/x", "/ground", "../x"): its last component.
fn body_of(path: &str) -> String {
    path.trim_end_matches('/')
        .rsplit('/')
        .next()
        .unwrap_or("")
        .to_string()
}

/// A frame fixed on a body: the body and the frame's pose in it.
#[derive(Clone)]
struct Frame {
    body: String,
    rot: Rotation3<f64>,
    pos: Vector3<f64>,
}

/// An `ExpressionBasedCoordinateForce` as its coordinate's passive moment (two on one
/// coordinate add up); on a coupled coordinate, or switched off, it is left out with a warning.
fn passive_force(
    r: &Reader<'_>,
    f: Node<'_>,
    fname: &str,
    joints: &mut [JointSpec],
    coupled: &[CoupledJointSpec],
    warnings: &mut Vec<String>,
) -> Result<(), OsimImportError> {
    if text(f, "appliesForce") == Some("false") {
        warnings.push(format!(
            "ExpressionBasedCoordinateForce `{fname}` does not apply its force: left out"
        ));
        return Ok(());
    }
    let coordinate = body_of(text(f, "coordinate").unwrap_or(""));
    let expression = text(f, "expression")
        .ok_or_else(|| r.err(f, "needs <expression>"))?
        .to_string();
    crate::expression::Expression::parse(&expression)
        .map_err(|e| r.err(f, format!("expression `{expression}`: {e}")))?;
    let Some(joint) = joints.iter_mut().find(|j| j.name == coordinate) else {
        if coupled.iter().any(|c| c.name == coordinate) {
            warnings.push(format!(
                "ExpressionBasedCoordinateForce `{fname}` acts on the coupled coordinate `{coordinate}`: left out (manus's passive moments act on DoF)"
            ));
            return Ok(());
        }
        return Err(r.err(
            f,
            format!("its coordinate `{coordinate}` is not a coordinate of the model"),
        ));
    };
    let source = format!("OpenSim ExpressionBasedCoordinateForce `{fname}`");
    joint.passive = Some(match joint.passive.take() {
        Some(PassiveSpec {
            elastic: PassiveElastic::Expression { expression: before },
            source: first,
            ..
        }) => PassiveSpec {
            elastic: PassiveElastic::Expression {
                expression: format!("({before})+({expression})"),
            },
            damping: 0.0,
            source: format!("{first}; {source}"),
            only: None,
        },
        _ => PassiveSpec {
            elastic: PassiveElastic::Expression { expression },
            damping: 0.0,
            source,
            only: None,
        },
    });
    Ok(())
}

/// Imports the OpenSim model at `path`.
pub fn import_file(path: &Path) -> Result<OsimImport, OsimImportError> {
    let source = std::fs::read_to_string(path).map_err(|source| OsimImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    import_str(&source, path)
}

/// Imports OpenSim model text (`path` names it in messages).
pub fn import_str(source: &str, path: &Path) -> Result<OsimImport, OsimImportError> {
    let doc = roxmltree::Document::parse(source).map_err(|e| OsimImportError::Xml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let r = Reader { path, doc: &doc };
    let root = doc.root_element();
    let model = if root.has_tag_name("OpenSimDocument") {
        child(root, "Model").ok_or_else(|| r.err(root, "has no <Model>"))?
    } else {
        return Err(r.err(root, "not an OpenSim model file (no <OpenSimDocument>)"));
    };
    let version: u32 = root
        .attribute("Version")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    if version < 40000 {
        return Err(r.err(
            root,
            format!("OpenSim file version {version}: only OpenSim 4 files are read (open and save it in OpenSim 4 first)"),
        ));
    }
    let mut warnings = Vec::new();
    let name = model.attribute("name").unwrap_or("osim").to_string();

    let ground = child(model, "Ground")
        .and_then(|g| g.attribute("name"))
        .unwrap_or("ground")
        .to_string();
    let mut bodies: Vec<BodySpec> = vec![BodySpec {
        name: ground.clone(),
        parent: None,
        pos: [0.0; 3],
        quat: [1.0, 0.0, 0.0, 0.0],
        inertial: None,
    }];
    let mut sites: Vec<SiteSpec> = Vec::new();

    // Bodies (placed by their joints below); the elements that hold wrap objects.
    let BodySet {
        mut holders,
        inertials,
        known: known_bodies,
    } = read_bodies(&r, model, &ground)?;
    // Wrap objects, on the bodies and on ground.
    if let Some(g) = child(model, "Ground") {
        holders.push((g, ground.clone()));
    }
    let (mut surfaces, mut wrap_objects) = read_wrap_objects(&r, &holders, &mut warnings)?;
    // Coordinate couplers: dependent coordinate -> (independent coordinate, function).
    let coupled_by = read_couplers(&r, model, &mut warnings)?;

    // Joints: each places its child body in its parent and gives it its hinges.
    let mut joints: Vec<JointSpec> = Vec::new();
    let mut coupled_joints: Vec<CoupledJointSpec> = Vec::new();
    let mut placed: HashSet<String> = HashSet::from([ground.clone()]);
    let mut coordinate_seen: HashSet<String> = HashSet::new();
    let mut body_specs: Vec<BodySpec> = Vec::new();
    if let Some(set) = child(model, "JointSet") {
        for j in objects(set) {
            let kind = j.tag_name().name();
            if !["WeldJoint", "PinJoint", "CustomJoint"].contains(&kind) {
                return Err(r.err(
                    j,
                    format!("{kind} is not supported (WeldJoint, PinJoint and CustomJoint are)"),
                ));
            }
            // The joint's own offset frames.
            let mut frames: HashMap<String, Frame> = HashMap::new();
            if let Some(fs) = child(j, "frames") {
                for f in fs
                    .children()
                    .filter(|f| f.has_tag_name("PhysicalOffsetFrame"))
                {
                    let fname = f.attribute("name").unwrap_or("").to_string();
                    let parent = text(f, "socket_parent").unwrap_or("");
                    frames.insert(
                        fname,
                        Frame {
                            body: body_of(parent),
                            rot: from_euler(r.numbers::<3>(f, "orientation")?.unwrap_or([0.0; 3])),
                            pos: Vector3::from(
                                r.numbers::<3>(f, "translation")?.unwrap_or([0.0; 3]),
                            ),
                        },
                    );
                }
            }
            let frame = |socket: &str| -> Result<Frame, OsimImportError> {
                let target =
                    text(j, socket).ok_or_else(|| r.err(j, format!("needs <{socket}>")))?;
                let fname = body_of(target);
                Ok(match frames.get(&fname) {
                    Some(f) => f.clone(),
                    None => Frame {
                        body: fname,
                        rot: Rotation3::identity(),
                        pos: Vector3::zeros(),
                    },
                })
            };
            let (p, c) = (frame("socket_parent_frame")?, frame("socket_child_frame")?);
            for f in [&p, &c] {
                if !known_bodies.contains(&f.body) {
                    return Err(r.err(
                        j,
                        format!(
                            "its frame is on `{}`, which is not a body of the model",
                            f.body
                        ),
                    ));
                }
            }
            if placed.contains(&c.body) {
                return Err(r.err(
                    j,
                    format!(
                        "body `{}` already has a joint (closed loops are not supported)",
                        c.body
                    ),
                ));
            }
            // The hinges: (axis in the joint frame, coordinate, angle as a function of it).
            let mut hinges: Vec<(Vector3<f64>, Node<'_>, CouplingFunction)> = Vec::new();
            let mut shift = Vector3::zeros();
            let coordinates: HashMap<String, Node<'_>> = child(j, "coordinates")
                .into_iter()
                .flat_map(|cs| cs.children().filter(|c| c.has_tag_name("Coordinate")))
                .map(|c| (c.attribute("name").unwrap_or("").to_string(), c))
                .collect();
            let identity = CouplingFunction::Linear {
                slope: 1.0,
                offset: 0.0,
            };
            match kind {
                "PinJoint" => {
                    let coord = coordinates
                        .values()
                        .next()
                        .copied()
                        .ok_or_else(|| r.err(j, "a PinJoint needs its coordinate"))?;
                    hinges.push((Vector3::z(), coord, identity));
                }
                "CustomJoint" => {
                    let st = child(j, "SpatialTransform")
                        .ok_or_else(|| r.err(j, "needs <SpatialTransform>"))?;
                    for ax in st.children().filter(|a| a.has_tag_name("TransformAxis")) {
                        let aname = ax.attribute("name").unwrap_or("");
                        let axis =
                            Vector3::from(r.numbers::<3>(ax, "axis")?.unwrap_or([1.0, 0.0, 0.0]));
                        let coords: Vec<&str> = text(ax, "coordinates")
                            .unwrap_or("")
                            .split_whitespace()
                            .collect();
                        let func = ax.children().find(|f| {
                            f.is_element()
                                && !f.has_tag_name("coordinates")
                                && !f.has_tag_name("axis")
                        });
                        let func = match func {
                            Some(f) if f.has_tag_name("function") => {
                                f.children().find(|x| x.is_element())
                            }
                            other => other,
                        };
                        let translation = aname.starts_with("translation");
                        match (func, coords.as_slice()) {
                            (None, _) => {}
                            (Some(f), _) if f.has_tag_name("Constant") => {
                                let value = r.number(f, "value")?.unwrap_or(0.0);
                                if translation {
                                    shift += axis * value;
                                } else if value.abs() >= 1e-15 {
                                    return Err(r.err(j, format!("{aname}: a constant rotation of {value} rad is not supported")));
                                }
                            }
                            (Some(f), [coord]) if !translation => {
                                let c = coordinates.get(*coord).copied().ok_or_else(|| {
                                    r.err(j, format!("{aname} uses coordinate `{coord}`, which is another joint's (a coordinate turns the joint it belongs to)"))
                                })?;
                                hinges.push((axis, c, function_of(&r, f, 1.0)?));
                            }
                            (Some(f), _) => {
                                return Err(r.err(j, format!("{aname}: a {} of {:?} is not supported (translations must be constant; a rotation a function of one coordinate)", f.tag_name().name(), coords)));
                            }
                        }
                    }
                }
                _ => {}
            }
            // The body's pose in its parent at zero angles: X_AB = X_AP (shift) X_CB.
            let rot_ab = p.rot * c.rot.inverse();
            let pos_ab = p.pos + p.rot * shift - rot_ab * c.pos;
            body_specs.push(BodySpec {
                name: c.body.clone(),
                parent: Some(p.body.clone()),
                pos: pos_ab.into(),
                quat: quat_array(&rot_ab),
                inertial: inertials.get(&c.body).cloned().flatten(),
            });
            placed.insert(c.body.clone());
            let n_coupled = hinges
                .iter()
                .filter(|h| coupled_by.contains_key(h.1.attribute("name").unwrap_or("")))
                .count();
            if n_coupled > 0 && n_coupled < hinges.len() {
                return Err(r.err(
                    j,
                    "turns about coupled and independent coordinates at once; manus's bodies have one kind of hinge (split the joint)",
                ));
            }
            for (axis, coord, own) in hinges {
                let cname = coord.attribute("name").unwrap_or("").to_string();
                if !coordinate_seen.insert(cname.clone()) {
                    return Err(r.err(
                        coord,
                        "the coordinate drives two hinges (one coordinate, one hinge)",
                    ));
                }
                if let Some((driver, coupler)) = coupled_by.get(&cname) {
                    // theta = own(c) with c = coupler(driver): one function, where own is a line.
                    let CouplingFunction::Linear { slope, offset } = own else {
                        return Err(r.err(j, format!("the hinge of the coupled coordinate `{cname}` is a spline of it; a spline of a coupled coordinate is not supported (a line is)")));
                    };
                    let function = match coupler {
                        CouplingFunction::Linear {
                            slope: a,
                            offset: b,
                        } => CouplingFunction::Linear {
                            slope: slope * a,
                            offset: slope * b + offset,
                        },
                        CouplingFunction::Spline { x, y } => CouplingFunction::Spline {
                            x: x.clone(),
                            y: y.iter().map(|v| slope * v + offset).collect(),
                        },
                    };
                    coupled_joints.push(CoupledJointSpec {
                        name: cname,
                        body: c.body.clone(),
                        axis: (c.rot * axis).into(),
                        pos: c.pos.into(),
                        reference: None,
                        driver: driver.clone(),
                        function,
                    });
                    continue;
                }
                let range = r
                    .numbers::<2>(coord, "range")?
                    .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
                if text(coord, "locked") == Some("true") {
                    warnings.push(format!(
                        "coordinate `{cname}` is locked in OpenSim; imported as a free DoF"
                    ));
                }
                let (axis_b, reference, function) = match own {
                    // angle = slope q + offset = slope (q - reference), about slope x axis.
                    CouplingFunction::Linear { slope, offset }
                        if (slope.abs() - 1.0).abs() <= 1e-12 =>
                    {
                        (c.rot * (axis * slope), -offset * slope, None)
                    }
                    other => (c.rot * axis, 0.0, Some(other)),
                };
                joints.push(JointSpec {
                    name: cname,
                    body: c.body.clone(),
                    axis: axis_b.into(),
                    pos: c.pos.into(),
                    range,
                    damping: None,
                    armature: None,
                    reference: (reference != 0.0).then_some(reference),
                    passive: None,
                    function,
                    // OpenSim's range is a clamp for tools, not a force; a
                    // CoordinateLimitForce is a force and is not imported.
                    stop: None,
                    settle: None,
                });
            }
        }
    }
    for cj in &coupled_joints {
        if !joints.iter().any(|j| j.name == cj.driver) {
            let what = if coupled_by.contains_key(&cj.driver) {
                "is itself coupled (chains of couplers are not supported)"
            } else {
                "is not a coordinate of any joint"
            };
            return Err(r.err(
                model,
                format!(
                    "coordinate `{}` is coupled to `{}`, which {what}",
                    cj.name, cj.driver
                ),
            ));
        }
    }
    // Parents before children (manus's body order).
    let ordered = parents_first(&r, model, &ground, &body_specs)?;
    let mut unplaced: Vec<&String> = known_bodies
        .iter()
        .filter(|b| !placed.contains(*b))
        .collect();
    unplaced.sort();
    for b in unplaced {
        warnings.push(format!(
            "body `{b}` has no joint: left out, with its wrap objects"
        ));
    }
    surfaces.retain(|s| placed.contains(&s.body));
    sites.retain(|s| placed.contains(&s.body));
    wrap_objects.retain(|w, _| surfaces.iter().any(|s| s.name == *w));
    bodies.extend(ordered);

    // Markers.
    sites.extend(read_markers(&r, model, &placed)?);

    // Muscles (anything with a GeometryPath and a max_isometric_force).
    let mut muscles = Vec::new();
    let mut passive_bands = Vec::new();
    // The wrap objects only a band's ligament wraps over: the band stands for them.
    let mut band_cylinders: HashSet<String> = HashSet::new();
    let mut left_out: Vec<String> = Vec::new();
    if let Some(set) = child(model, "ForceSet") {
        for f in objects(set) {
            let fname = f.attribute("name").unwrap_or("").to_string();
            if f.has_tag_name("Ligament") {
                match ligament_band(f, &fname, &bodies, &joints, &surfaces, &wrap_objects) {
                    Ok((band, cylinders)) => {
                        passive_bands.push(band);
                        band_cylinders.extend(cylinders);
                    }
                    Err(why) => warnings.push(format!(
                        "Ligament `{fname}` left out: {why} (a ligament is read only as the passive band manus writes as one)"
                    )),
                }
                continue;
            }
            if f.has_tag_name("ExpressionBasedCoordinateForce") {
                passive_force(&r, f, &fname, &mut joints, &coupled_joints, &mut warnings)?;
                continue;
            }
            let (Some(gp), Some(fmax)) = (
                child(f, "GeometryPath"),
                r.number(f, "max_isometric_force")?,
            ) else {
                left_out.push(format!("{} `{fname}`", f.tag_name().name()));
                continue;
            };
            let l0 = r
                .number(f, "optimal_fiber_length")?
                .ok_or_else(|| r.err(f, "needs <optimal_fiber_length>"))?;
            let lts = r
                .number(f, "tendon_slack_length")?
                .ok_or_else(|| r.err(f, "needs <tendon_slack_length>"))?;
            let pennation = r.number(f, "pennation_angle_at_optimal")?.unwrap_or(0.0);
            let mut points: Vec<String> = Vec::new();
            let mut conditions: HashMap<String, (String, [f64; 2])> = HashMap::new();
            if let Some(pps) = child(gp, "PathPointSet") {
                for p in objects(pps) {
                    // A ConditionalPathPoint: on the path while its coordinate is in range.
                    let condition = if p.has_tag_name("ConditionalPathPoint") {
                        let coord = body_of(text(p, "socket_coordinate").unwrap_or(""));
                        if !joints.iter().any(|j| j.name == coord) {
                            return Err(r.err(p, format!("its coordinate `{coord}` is not an independent coordinate of the model (a conditional point must switch on a DoF)")));
                        }
                        let [lo, hi] = r
                            .numbers::<2>(p, "range")?
                            .ok_or_else(|| r.err(p, "needs <range>"))?;
                        if lo > hi {
                            return Err(r.err(p, format!("range {lo} {hi} has min > max")));
                        }
                        Some((coord, [lo - CONDITIONAL_SLACK, hi + CONDITIONAL_SLACK]))
                    } else if p.has_tag_name("PathPoint") || p.has_tag_name("MovingPathPoint") {
                        None
                    } else {
                        return Err(r.err(p, format!("{} is not supported (PathPoint, ConditionalPathPoint and MovingPathPoint are)", p.tag_name().name())));
                    };
                    let moves = if p.has_tag_name("MovingPathPoint") {
                        Some(moving_point(&r, p, &joints)?)
                    } else {
                        None
                    };
                    let body = body_of(text(p, "socket_parent_frame").unwrap_or(""));
                    if !placed.contains(&body) {
                        return Err(r.err(
                            p,
                            format!("is on `{body}`, which is not a body of the model"),
                        ));
                    }
                    // The point's own name, unless another path point or marker has it.
                    let point = p.attribute("name").unwrap_or("");
                    let site = if sites.iter().any(|s| s.name == point) || point.is_empty() {
                        format!("{fname}-{point}")
                    } else {
                        point.to_string()
                    };
                    // A moving point is listed where it is at its joint's neutral angle.
                    let pos = match &moves {
                        Some(m) => {
                            let range = joints
                                .iter()
                                .find(|j| j.name == m.joint)
                                .map_or([0.0; 2], |j| j.range);
                            let q = 0.0f64.clamp(range[0], range[1]);
                            [&m.x, &m.y, &m.z].map(|f| value_at(f, q))
                        }
                        None => r.numbers::<3>(p, "location")?.unwrap_or([0.0; 3]),
                    };
                    sites.push(SiteSpec {
                        name: site.clone(),
                        body,
                        pos,
                        moves,
                    });
                    if let Some(cond) = condition {
                        conditions.insert(site.clone(), cond);
                    }
                    points.push(site);
                }
            }
            // OpenSim needs two points on the path at every posture; manus keeps the origin and
            // insertion fixed.
            for k in [0, points.len().saturating_sub(1)] {
                if let Some(p) = points.get(k).filter(|p| conditions.contains_key(*p)) {
                    return Err(r.err(f, format!("its path starts or ends on the conditional point `{p}`; manus needs a fixed origin and insertion")));
                }
            }
            if points.len() < 2 {
                return Err(r.err(f, "a muscle path needs at least two path points"));
            }
            // Wrap objects, applied to the whole path by OpenSim's rules.
            let mut path_wraps = Vec::new();
            if let Some(ws) = child(gp, "PathWrapSet") {
                for w in objects(ws) {
                    let object = text(w, "wrap_object").unwrap_or("").to_string();
                    let Some(&quadrant) = wrap_objects.get(&object) else {
                        warnings.push(format!("{fname}: wrap over `{object}` left out (not an active sphere, cylinder or ellipsoid of the model)"));
                        continue;
                    };
                    let m = text(w, "method").unwrap_or("hybrid");
                    let method = WrapMethod::from_osim(m).ok_or_else(|| {
                        r.err(w, format!("method `{m}` is not hybrid, midpoint or axial"))
                    })?;
                    // OpenSim: an end below 1 is the path's first (last) point.
                    let n = points.len();
                    let [a, b] = r.numbers::<2>(w, "range")?.unwrap_or([-1.0, -1.0]);
                    let first = if a < 1.0 { 1.0 } else { a };
                    let last = if b < 1.0 { n as f64 } else { b };
                    if first.fract() != 0.0
                        || last.fract() != 0.0
                        || first > last
                        || last > n as f64
                    {
                        return Err(r.err(w, format!("range {a} {b} is not within the path's {n} points (counted from 1; -1 for the first or last)")));
                    }
                    path_wraps.push(PathWrapSpec {
                        surface: object,
                        quadrant,
                        method,
                        range: (first > 1.0 || last < n as f64)
                            .then_some([first as usize, last as usize]),
                    });
                }
            }
            let path = points
                .iter()
                .map(|p| match conditions.get(p) {
                    Some((joint, range)) => PathElement::Conditional {
                        site: p.clone(),
                        joint: joint.clone(),
                        range: *range,
                    },
                    None => PathElement::Site(p.clone()),
                })
                .collect();
            muscles.push(MuscleSpec {
                name: fname,
                f_max: fmax,
                optimal_fiber_length: l0,
                tendon_slack_length: lts,
                pennation,
                ia: 1.0,
                path,
                slips: Vec::new(),
                path_wraps,
                source: format!(
                    "OpenSim model `{name}` ({}), {}",
                    r.path.file_name().map_or_else(
                        || r.path.display().to_string(),
                        |n| n.to_string_lossy().into_owned()
                    ),
                    f.tag_name().name()
                ),
            });
        }
    }
    surfaces.retain(|s| {
        !band_cylinders.contains(&s.name)
            || muscles
                .iter()
                .any(|m: &MuscleSpec| m.path_wraps.iter().any(|w| w.surface == s.name))
    });
    if !left_out.is_empty() {
        warnings.push(format!(
            "forces left out (not muscles with a path): {}",
            left_out.join(", ")
        ));
    }
    if !muscles.is_empty() {
        warnings.push("muscles get Walter's ia = 1 (not in OpenSim files) and manus's Hill model with a rigid tendon".into());
    }
    Ok(OsimImport {
        spec: AnatomySpec {
            name,
            coupled_joints,
            passive_bands,
            description: format!("imported from the OpenSim model {}", path.display()),
            bodies,
            joints,
            sites,
            surfaces,
            muscles,
            operations: Vec::new(),
        },
        warnings,
    })
}

/// The bodies of the file's `BodySet` (placed by their joints later), as [`read_bodies`] finds
/// them.
struct BodySet<'a> {
    /// Each body element with its name: the elements that may hold wrap objects.
    holders: Vec<(Node<'a>, String)>,
    /// Each body's mass properties (none for a massless one).
    inertials: HashMap<String, Option<Inertial>>,
    /// Every known body's name, ground's too.
    known: HashSet<String>,
}

/// The bodies of `model`'s `BodySet` and their mass properties.
fn read_bodies<'a>(
    r: &Reader<'_>,
    model: Node<'a>,
    ground: &str,
) -> Result<BodySet<'a>, OsimImportError> {
    let mut holders = Vec::new();
    let mut inertials: HashMap<String, Option<Inertial>> = HashMap::new();
    let mut known_bodies: HashSet<String> = HashSet::from([ground.to_string()]);
    if let Some(set) = child(model, "BodySet") {
        for b in objects(set).filter(|b| b.has_tag_name("Body")) {
            let bname = b
                .attribute("name")
                .ok_or_else(|| r.err(b, "a Body needs a name"))?
                .to_string();
            let mass = r.number(b, "mass")?.unwrap_or(0.0);
            if mass < 0.0 {
                return Err(r.err(b, format!("mass {mass} is negative")));
            }
            let com = r.numbers::<3>(b, "mass_center")?.unwrap_or([0.0; 3]);
            let i = r.numbers::<6>(b, "inertia")?.unwrap_or([0.0; 6]);
            let inertial = (mass > 0.0).then(|| Inertial::Full {
                mass,
                com,
                inertia: [[i[0], i[3], i[4]], [i[3], i[1], i[5]], [i[4], i[5], i[2]]],
            });
            inertials.insert(bname.clone(), inertial);
            known_bodies.insert(bname.clone());
            holders.push((b, bname.clone()));
        }
    }
    Ok(BodySet {
        holders,
        inertials,
        known: known_bodies,
    })
}

/// The wrap objects of `holders` (the bodies and ground) as surfaces, and each active one's
/// quadrant, for the paths' PathWraps; what manus cannot wrap over is left out with a warning.
fn read_wrap_objects(
    r: &Reader<'_>,
    holders: &[(Node<'_>, String)],
    warnings: &mut Vec<String>,
) -> Result<(Vec<SurfaceSpec>, HashMap<String, Quadrant>), OsimImportError> {
    let mut surfaces: Vec<SurfaceSpec> = Vec::new();
    // Active wrap object -> its quadrant, for PathWraps.
    let mut wrap_objects: HashMap<String, Quadrant> = HashMap::new();
    for (b, bname) in holders {
        if let Some(ws) = child(*b, "WrapObjectSet") {
            for w in objects(ws) {
                let wname = w.attribute("name").unwrap_or("").to_string();
                let rot = from_euler(r.numbers::<3>(w, "xyz_body_rotation")?.unwrap_or([0.0; 3]));
                let pos = r.numbers::<3>(w, "translation")?.unwrap_or([0.0; 3]);
                let radius = || -> Result<f64, OsimImportError> {
                    r.number(w, "radius")?
                        .ok_or_else(|| r.err(w, "needs <radius>"))
                };
                let shape = match w.tag_name().name() {
                    "WrapSphere" => Shape::Sphere { radius: radius()? },
                    // OpenSim's default length is 1 (WrapCylinder::constructProperties).
                    "WrapCylinder" => Shape::Cylinder {
                        radius: radius()?,
                        half_length: 0.5 * r.number(w, "length")?.unwrap_or(1.0),
                    },
                    "WrapEllipsoid" => Shape::Ellipsoid {
                        radii: r
                            .numbers::<3>(w, "dimensions")?
                            .ok_or_else(|| r.err(w, "needs <dimensions>"))?,
                    },
                    other => {
                        warnings.push(format!(
                            "{other} `{wname}` on body `{bname}` is left out: manus wraps over spheres, cylinders and ellipsoids; the paths over it go straight"
                        ));
                        continue;
                    }
                };
                let q = text(w, "quadrant").unwrap_or("all");
                let quadrant = Quadrant::from_osim(q).ok_or_else(|| {
                    r.err(
                        w,
                        format!("quadrant `{q}` is not all, x, -x, y, -y, z or -z"),
                    )
                })?;
                let active = text(w, "active").is_none_or(|a| a.trim() != "false");
                if !active {
                    warnings.push(format!("wrap object `{wname}` on body `{bname}` is not active: the paths over it go straight (OpenSim still counts it among a path's wraps, which changes how it iterates over the others)"));
                } else {
                    wrap_objects.insert(wname.clone(), quadrant);
                }
                surfaces.push(SurfaceSpec {
                    name: wname,
                    body: bname.clone(),
                    pos,
                    quat: quat_array(&rot),
                    shape,
                });
            }
        }
    }
    Ok((surfaces, wrap_objects))
}

/// The enforced coordinate couplers: dependent coordinate -> (independent coordinate, function).
fn read_couplers(
    r: &Reader<'_>,
    model: Node<'_>,
    warnings: &mut Vec<String>,
) -> Result<HashMap<String, (String, CouplingFunction)>, OsimImportError> {
    let mut coupled_by: HashMap<String, (String, CouplingFunction)> = HashMap::new();
    if let Some(cs) = child(model, "ConstraintSet") {
        for c in objects(cs) {
            if !c.has_tag_name("CoordinateCouplerConstraint") {
                return Err(r.err(
                    c,
                    format!(
                        "{} is not supported (CoordinateCouplerConstraint is)",
                        c.tag_name().name()
                    ),
                ));
            }
            let cname = c.attribute("name").unwrap_or("");
            let enforced = text(c, "isEnforced").is_none_or(|v| v != "false");
            if !enforced {
                warnings.push(format!(
                    "coordinate coupler `{cname}` is not enforced in the file: left out, its coordinate is a free DoF"
                ));
                continue;
            }
            let independent: Vec<&str> = text(c, "independent_coordinate_names")
                .unwrap_or("")
                .split_whitespace()
                .collect();
            let [independent] = independent.as_slice() else {
                return Err(r.err(
                    c,
                    format!(
                        "couples {} independent coordinates; manus couples a hinge to one DoF",
                        independent.len()
                    ),
                ));
            };
            let dependent = text(c, "dependent_coordinate_name")
                .ok_or_else(|| r.err(c, "needs <dependent_coordinate_name>"))?;
            let scale = r.number(c, "scale_factor")?.unwrap_or(1.0);
            let f = child(c, "coupled_coordinates_function")
                .and_then(|f| f.children().find(|x| x.is_element()))
                .ok_or_else(|| r.err(c, "needs <coupled_coordinates_function>"))?;
            let function = function_of(r, f, scale)?;
            coupled_by.insert(dependent.to_string(), (independent.to_string(), function));
        }
    }
    Ok(coupled_by)
}

/// The placed bodies, parents before children (manus's body order); bodies no chain of joints
/// connects to ground are an error naming them.
fn parents_first(
    r: &Reader<'_>,
    model: Node<'_>,
    ground: &str,
    body_specs: &[BodySpec],
) -> Result<Vec<BodySpec>, OsimImportError> {
    let mut ordered: Vec<BodySpec> = Vec::new();
    let mut done: HashSet<String> = HashSet::from([ground.to_string()]);
    while ordered.len() < body_specs.len() {
        let before = ordered.len();
        for b in body_specs {
            if !done.contains(&b.name) && b.parent.as_ref().is_some_and(|p| done.contains(p)) {
                done.insert(b.name.clone());
                ordered.push(b.clone());
            }
        }
        if ordered.len() == before {
            let lost: Vec<&str> = body_specs
                .iter()
                .filter(|b| !done.contains(&b.name))
                .map(|b| b.name.as_str())
                .collect();
            return Err(r.err(
                model,
                format!(
                    "bodies {} are not connected to ground by joints",
                    lost.join(", ")
                ),
            ));
        }
    }
    Ok(ordered)
}

/// The file's markers, as sites on the placed bodies.
fn read_markers(
    r: &Reader<'_>,
    model: Node<'_>,
    placed: &HashSet<String>,
) -> Result<Vec<SiteSpec>, OsimImportError> {
    let mut sites = Vec::new();
    if let Some(set) = child(model, "MarkerSet") {
        for m in objects(set).filter(|m| m.has_tag_name("Marker")) {
            let body = body_of(text(m, "socket_parent_frame").unwrap_or(""));
            if !placed.contains(&body) {
                return Err(r.err(m, format!("is on `{body}`, which is not a placed body")));
            }
            sites.push(SiteSpec {
                name: m.attribute("name").unwrap_or("").to_string(),
                body,
                pos: r.numbers::<3>(m, "location")?.unwrap_or([0.0; 3]),
                moves: None,
            });
        }
    }
    Ok(sites)
}

/// A `Ligament` as a passive band, where it is one. manus's export writes a band (a moment of
/// sum ratio q, `crate::PassiveBandSpec`) as a ligament crossing each of the band's joints over
/// a cylinder centred on that joint's axis (`manus::present::osim`, its `band` module): path points in
/// pairs, one on the joint's parent and one on its body, both in the plane through the joint
/// normal to its axis, the pair's segment wrapped over the cylinder, so that the path is
/// tangents and arcs and its moment arms are the cylinders' radii whatever the posture. This
/// reads that construction back: the ratios from the radii and the sides the quadrants put the
/// arcs on, the band's moment -(largest arm) x tension, the tension the ligament's
/// `ExpressionBasedFunction` of length / resting length (zero at or below the resting length,
/// as OpenSim has it). Any other ligament is not a band: the reason is returned and the
/// ligament left out with the other forces.
fn ligament_band(
    f: Node<'_>,
    fname: &str,
    bodies: &[BodySpec],
    joints: &[JointSpec],
    surfaces: &[SurfaceSpec],
    wrap_objects: &HashMap<String, Quadrant>,
) -> Result<(crate::spec::PassiveBandSpec, Vec<String>), String> {
    use std::f64::consts::PI;
    let number = |n: Node<'_>, tag: &str| -> Result<f64, String> {
        text(n, tag)
            .and_then(|t| t.parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("no finite <{tag}>"))
    };
    let vec3 = |n: Node<'_>, tag: &str| -> Result<Vector3<f64>, String> {
        let v: Vec<f64> = text(n, tag)
            .unwrap_or("")
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        match v[..] {
            [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(x, y, z)),
            _ => Err(format!("<{tag}> is not three finite numbers")),
        }
    };
    let resting = number(f, "resting_length")?;
    let pcsa = number(f, "pcsa_force")?;
    if resting <= 0.0 {
        return Err("its resting length is not positive".into());
    }
    let curve = f
        .children()
        .find(|c| c.attribute("name") == Some("force_length_curve"))
        .filter(|c| c.has_tag_name("ExpressionBasedFunction"))
        .ok_or("its force-length curve is not an ExpressionBasedFunction")?;
    let variables: Vec<&str> = text(curve, "variables")
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let [variable] = variables[..] else {
        return Err("its force-length curve is not a function of one variable".into());
    };
    let curve = crate::expression::Expression::parse_function_of(
        text(curve, "expression").unwrap_or(""),
        variable,
    )
    .map_err(|e| format!("its force-length curve is not in the Lepton subset read: {e}"))?;
    let gp = child(f, "GeometryPath").ok_or("it has no GeometryPath")?;
    let mut points = Vec::new();
    for p in child(gp, "PathPointSet").into_iter().flat_map(objects) {
        if !p.has_tag_name("PathPoint") {
            return Err(format!("its path has a {}", p.tag_name().name()));
        }
        let body = body_of(text(p, "socket_parent_frame").unwrap_or(""));
        points.push((body, vec3(p, "location")?));
    }
    let wraps: Vec<Node<'_>> = child(gp, "PathWrapSet")
        .into_iter()
        .flat_map(objects)
        .collect();
    if wraps.is_empty() || points.len() != 2 * wraps.len() {
        return Err("its path is not a pair of points per wrap".into());
    }
    let body = |name: &str| bodies.iter().find(|b| b.name == name);
    let quat = |q: [f64; 4]| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
    };
    let mut crossings: Vec<(String, f64)> = Vec::new(); // (joint, dL/dq)
    let mut cylinders = Vec::new();
    let (mut l0, mut offset_length) = (0.0, 0.0);
    for (k, w) in wraps.iter().enumerate() {
        let range = text(*w, "range").unwrap_or("");
        if range.split_whitespace().collect::<Vec<_>>()
            != [format!("{}", 2 * k + 1), format!("{}", 2 * k + 2)]
        {
            return Err(format!(
                "its wrap {} is not over its own pair of points",
                k + 1
            ));
        }
        let object = text(*w, "wrap_object").unwrap_or("");
        let surface = surfaces
            .iter()
            .find(|s| s.name == object)
            .ok_or_else(|| format!("its wrap object `{object}` is not an active wrap object"))?;
        let (Shape::Cylinder { radius, .. }, Some(quadrant)) =
            (surface.shape, wrap_objects.get(object))
        else {
            return Err(format!("`{object}` is not an active cylinder"));
        };
        let Some((axis_index, sign)) = quadrant.axis() else {
            return Err(format!("`{object}` has no quadrant"));
        };
        if radius <= 0.0 {
            return Err(format!("`{object}` has no positive radius"));
        }
        let (parent_point, child_point) = (&points[2 * k], &points[2 * k + 1]);
        let b = body(&child_point.0).ok_or("a path point is not on a body")?;
        if surface.body != b.name || b.parent.as_deref() != Some(parent_point.0.as_str()) {
            return Err(format!(
                "the points around `{object}` are not on its body and that body's parent"
            ));
        }
        let mut on_body = joints.iter().filter(|j| j.body == b.name);
        let (Some(joint), None) = (on_body.next(), on_body.next()) else {
            return Err(format!("body `{}` does not turn by one joint", b.name));
        };
        if joint.function.is_some() {
            return Err(format!("joint `{}` turns by a function", joint.name));
        }
        let axis = Vector3::from(joint.axis).normalize();
        let anchor = Vector3::from(joint.pos);
        let rot = quat(surface.quat);
        if (Vector3::from(surface.pos) - anchor).norm() > 1e-9
            || (rot * Vector3::z()).cross(&axis).norm() > 1e-9
        {
            return Err(format!(
                "`{object}` is not centred on joint `{}`'s axis",
                joint.name
            ));
        }
        // Both ends in the body's frame at the joint's reference angle, from the anchor.
        let distal = child_point.1 - anchor;
        let proximal = quat(b.quat).inverse() * (parent_point.1 - Vector3::from(b.pos)) - anchor;
        let scale = distal.norm().max(proximal.norm());
        if distal.dot(&axis).abs() > 1e-9 * scale.max(1e-3)
            || proximal.dot(&axis).abs() > 1e-9 * scale.max(1e-3)
            || distal.norm() <= radius
            || proximal.norm() <= radius
        {
            return Err(format!(
                "the points around `{object}` are not outside it in its middle plane"
            ));
        }
        let x = distal.normalize();
        let y = axis.cross(&x);
        let mut u = Vector3::zeros();
        u[axis_index] = sign;
        let u = rot * u;
        // The arc lengthens with the angle on the side opposite y.
        if u.dot(&y).abs() < 0.1 {
            return Err(format!(
                "`{object}`'s quadrant does not pick a side of the joint"
            ));
        }
        let side = -u.dot(&y).signum();
        let psi = proximal
            .dot(&y)
            .atan2(proximal.dot(&x))
            .rem_euclid(2.0 * PI);
        let span = if side > 0.0 { 2.0 * PI - psi } else { psi };
        let (ad, ap) = (
            (radius / distal.norm()).acos(),
            (radius / proximal.norm()).acos(),
        );
        let beta = span - ad - ap;
        let reference = joint.reference.unwrap_or(0.0);
        for end in joint.range {
            let arc = beta + side * (end - reference);
            if !(arc > 0.0 && arc < PI) {
                return Err(format!(
                    "over `{object}` the arc would be {:.1} deg at joint `{}`'s range end, where OpenSim's path is no longer an arc of constant moment arm",
                    arc.to_degrees(),
                    joint.name
                ));
            }
        }
        l0 += (distal.norm_squared() - radius * radius).sqrt()
            + (proximal.norm_squared() - radius * radius).sqrt()
            + radius * beta;
        offset_length += side * radius * reference;
        // The straight part to the next pair's first point, on this body.
        if let Some(next) = points.get(2 * k + 2) {
            if next.0 != b.name {
                return Err("its pairs of points are not on one chain of bodies".into());
            }
            l0 += (next.1 - child_point.1).norm();
        }
        crossings.push((joint.name.clone(), side * radius));
        cylinders.push(object.to_string());
    }
    // L = l0 + sum arm_k (q_k - reference_k) = l0 - offset_length + rho q_b, q_b = sum ratio q.
    let rho = crossings.iter().fold(0.0f64, |a, c| a.max(c.1.abs()));
    let x_of_q = format!("((({l0})-({offset_length}))+({rho})*q)/({resting})");
    let tension = curve.text_in(&x_of_q);
    let expression = format!("(-({}))*({tension})*step(({x_of_q})-1)", rho * pcsa);
    crate::expression::Expression::parse(&expression)
        .map_err(|e| format!("its tension is not an expression manus reads: {e}"))?;
    let band = crate::spec::PassiveBandSpec {
        name: fname.to_string(),
        joints: crossings
            .iter()
            .map(|(joint, arm)| crate::spec::BandJoint {
                joint: joint.clone(),
                ratio: arm / rho,
            })
            .collect(),
        passive: PassiveSpec {
            elastic: PassiveElastic::Expression { expression },
            damping: 0.0,
            source: format!(
                "OpenSim Ligament `{fname}` over a cylinder per joint (read back as the band manus writes it as): -{rho} m x its tension; a tension below zero is read as zero"
            ),
            only: Some(crate::MomentSign::Negative),
        },
    };
    Ok((band, cylinders))
}
