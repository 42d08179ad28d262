//! OpenSim 4 model files (`.osim`): `export` writes a compiled model as one, for OpenSim 4.6 and
//! OpenSim Creator to open (`manus model export --format osim`).
//!
//! How manus's model maps onto OpenSim's (docs/opensim.md has the full table and the checks):
//! - Bodies keep their frames, so sites, centres of mass, inertias and surfaces are copied as they
//!   are. The root is welded to ground at its pose. A body without DoF is welded to its parent;
//!   one with DoF gets a `CustomJoint` whose parent frame is the body's zero-angle pose at the
//!   joints' common anchor, and whose rotations are the hinges in order (OpenSim's rotations are
//!   body-fixed, as MuJoCo composes a body's hinges), each `q - reference` (a `LinearFunction`).
//! - A muscle becomes a `DeGrooteFregly2016Muscle` with a rigid tendon (manus's tendon is
//!   rigid: the paper, section 4) and the same f_max, optimal fibre length, tendon slack length
//!   and pennation; Walter's force-length curve has no OpenSim counterpart (OpenSim's own curves
//!   are used). OpenSim has no branching tendon: each slip becomes its own muscle, named
//!   `<muscle>_<slip>`, with the whole path (common part + slip) and f_max x share; manus's
//!   moment arm of the muscle is the shares' sum of the slips'. [`OsimExport::names`] is the map.
//! - A wrap between two path points becomes a `PathWrap` of that surface limited to that segment
//!   (its `range`), the way MuJoCo wraps one segment. A side site becomes the quadrant of the
//!   surface's axis it lies furthest along. Where the two wrapping rules differ: OpenSim's
//!   cylinder has a length (MuJoCo's is infinite: the length written is the model's drawn
//!   length), OpenSim has no "inside" wrap (a side site inside the surface), and OpenSim decides
//!   whether to wrap by its own test, so near the point where a path starts to touch a surface
//!   the two can disagree; [`OsimExport::notes`] names each such case in the model.
//! - A joint's passive moment becomes an `ExpressionBasedCoordinateForce` with the same curve
//!   (a polynomial's continuation beyond its range written with min/max) and damping.
//! - A passive band (a moment of several joints) becomes a `Ligament` whose moment arms are the
//!   band's ratios (`band`).
//! - Sites that no path uses (side sites among them) become markers.
//! - Joint stops are not written (a note names them): OpenSim has no stop reaction.

mod band;

use std::fmt::Write as _;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::anatomy::function::Spline;
use crate::anatomy::{CouplingFn, Model, MomentSign, PassiveElastic, PathNode, Shape};

/// One hinge of a body as a CustomJoint writes it.
struct Hinge {
    name: String,
    axis: Vector3<f64>,
    pos: Vector3<f64>,
    reference: f64,
    /// The angle as a function of the coordinate, where it is not the coordinate itself.
    function: Option<CouplingFn>,
    range: [f64; 2],
    default: f64,
}

/// A function of one coordinate as OpenSim writes it (`attributes` inside the opening tag).
fn function_xml(f: &CouplingFn, attributes: &str) -> String {
    match f {
        CouplingFn::Linear { slope, offset } => format!(
            "<LinearFunction{attributes}><coefficients>{slope} {offset}</coefficients></LinearFunction>"
        ),
        CouplingFn::Spline(sp) => {
            let list = |v: &[f64]| {
                v.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            format!(
                "<SimmSpline{attributes}><x>{}</x><y>{}</y></SimmSpline>",
                list(sp.knots()),
                list(sp.values())
            )
        }
    }
}

/// An exported model: the `.osim` text, the muscle name map, and what did not map exactly.
#[derive(Debug, Clone)]
pub struct OsimExport {
    pub xml: String,
    /// (OpenSim muscle, manus muscle, slip or "", share of the manus muscle's force).
    pub names: Vec<(String, String, String, f64)>,
    pub notes: Vec<String>,
}

impl OsimExport {
    /// The name map as CSV (`osim_muscle,manus_muscle,slip,share`).
    pub fn names_csv(&self) -> String {
        let mut s = String::from("osim_muscle,manus_muscle,slip,share\n");
        for (o, m, slip, share) in &self.names {
            let _ = writeln!(s, "{o},{m},{slip},{share}");
        }
        s
    }
}

/// A model that cannot be written as an OpenSim model, naming the item.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OsimError {
    #[error("body `{body}`: its joints have different anchors ({first} and {other}); OpenSim's CustomJoint turns about one point (split the body, or give its joints one `pos`)")]
    SplitAnchor {
        body: String,
        first: String,
        other: String,
    },
    #[error("body `{body}` has {count} DoF; a CustomJoint has at most 3 rotations")]
    TooManyDof { body: String, count: usize },
}

/// A name OpenSim accepts: its invalid characters (`\\ * + / tab` and space) as `_`.
fn osim_name(s: &str) -> String {
    s.chars()
        .map(|c| if "\\*+/ \t".contains(c) { '_' } else { c })
        .collect()
}

/// A name as OpenSim takes it, escaped for XML.
fn nm(s: &str) -> String {
    esc(&osim_name(s))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn v3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

/// OpenSim's orientation: body-fixed X-Y-Z Euler angles [rad] of rotation `r`
/// (r = Rx(a) Ry(b) Rz(c)).
fn xyz_euler(r: &Matrix3<f64>) -> Vector3<f64> {
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    if b.cos() > 1e-12 {
        Vector3::new(
            (-r[(1, 2)]).atan2(r[(2, 2)]),
            b,
            (-r[(0, 1)]).atan2(r[(0, 0)]),
        )
    } else {
        // Gimbal lock: c folds into a.
        Vector3::new(r[(2, 1)].atan2(r[(1, 1)]), b, 0.0)
    }
}

fn euler_of(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    xyz_euler(q.to_rotation_matrix().matrix())
}

/// Two unit vectors that complete `used` (one or two independent axes) to three independent
/// rotation axes, as a CustomJoint needs.
fn complete_axes(used: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut axes: Vec<Vector3<f64>> = used.to_vec();
    while axes.len() < 3 {
        let next = match axes.len() {
            1 => {
                let a = axes[0];
                let helper = if a.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                a.cross(&helper).normalize()
            }
            _ => axes[0].cross(&axes[1]).normalize(),
        };
        axes.push(next);
    }
    axes
}

/// The Lepton expression of a passive moment in `q` and `qdot` [N m].
fn passive_expression(p: &crate::anatomy::Passive) -> String {
    let elastic = elastic_expression(p, "q").expect("`q` is the expression's own variable");
    format!("{elastic}-({})*qdot", p.damping)
}

/// The Lepton expression of a passive element's elastic moment [N m] (its one-sign clip
/// included) with the angle written as `q`, an expression. None for an `Expression` element
/// not parsed (`compile` parses every one) given anything but its own variable `q`.
fn elastic_expression(p: &crate::anatomy::Passive, q: &str) -> Option<String> {
    let elastic = match &p.elastic {
        PassiveElastic::Polynomial {
            coefficients,
            valid_range: [lo, hi],
        } => {
            // The polynomial at q clamped into its range, plus the continuation's lines.
            let c = format!("min(max({q},{lo}),{hi})");
            let mut poly = String::from("0");
            for (k, a) in coefficients.iter().enumerate() {
                let _ = write!(poly, "+({a})*({c})^{k}");
            }
            format!(
                "{poly}+({})*min({q}-({lo}),0)+({})*max({q}-({hi}),0)",
                p.extension_slope[0], p.extension_slope[1]
            )
        }
        PassiveElastic::DoubleExponential {
            a1,
            k1,
            q1,
            a2,
            k2,
            q2,
        } => format!("({a1})*(exp(-({k1})*({q}-({q1})))-1)-({a2})*(exp(({k2})*({q}-({q2})))-1)"),
        PassiveElastic::Linear {
            rest,
            k_positive,
            k_negative,
        } => format!("-({k_positive})*max({q}-({rest}),0)-({k_negative})*min({q}-({rest}),0)"),
        PassiveElastic::Expression { expression } => match &p.expression {
            _ if q == "q" => format!("({expression})"),
            Some(parsed) => parsed.text_in(q),
            None => return None,
        },
    };
    Some(match p.only {
        None => elastic,
        Some(MomentSign::Positive) => format!("max({elastic},0)"),
        Some(MomentSign::Negative) => format!("min({elastic},0)"),
    })
}

/// Writes `model` as an OpenSim 4 model (see the module docs for the mapping).
pub fn export(model: &Model) -> Result<OsimExport, OsimError> {
    let mut notes = Vec::new();
    let mut x = header(model);
    let cx = Context::new(model, &mut notes);
    let (band_cylinders, ligaments) = bands(&cx, &mut notes);
    bodies(&mut x, &cx, &band_cylinders);
    joints(&mut x, &cx)?;
    couplers(&mut x, &cx);
    let (names, used_sites) = muscles(&mut x, &cx, &mut notes);
    passive_forces(&mut x, &cx, &ligaments);
    markers(&mut x, &cx, &used_sites, &mut notes);
    let _ = writeln!(x, "</Model>\n</OpenSimDocument>");
    left_out(model, &mut notes);
    notes.sort();
    notes.dedup();
    Ok(OsimExport {
        xml: x,
        names,
        notes,
    })
}

/// What the export's parts share: the model, whether its root is OpenSim's ground, and the
/// quadrants each surface is written for.
struct Context<'m> {
    m: &'m Model,
    /// A massless root named `ground` at the identity pose (what the import makes of OpenSim's
    /// ground) is written as OpenSim's ground itself, not as a body welded to it.
    root_is_ground: bool,
    /// Per surface, the quadrants the paths over it need, the first its plain name's.
    objects: Vec<Vec<String>>,
}

impl<'m> Context<'m> {
    /// The context of `m`; what cannot be written as it is goes into `notes`.
    fn new(m: &'m Model, notes: &mut Vec<String>) -> Context<'m> {
        let root_is_ground = m.body_name()[0] == "ground"
            && m.body_mass()[0] == 0.0
            && m.body_pos()[0] == Vector3::zeros()
            && m.body_quat()[0] == UnitQuaternion::identity();
        let mut cx = Context {
            m,
            root_is_ground,
            objects: vec![Vec::new(); m.n_surfaces()],
        };
        // The quadrant each path element over a surface needs (from its side site). OpenSim
        // keeps one quadrant per wrap object, MuJoCo one side per path element: a surface that
        // paths need on different sides is written once per side (`<surface>`,
        // `<surface>_<side>`).
        for k in m.branch_ids() {
            for w in m.branch_wraps(k) {
                let q = quadrant_name(w.quadrant);
                let list = &mut cx.objects[w.surface.index()];
                if !list.contains(&q) {
                    list.push(q);
                }
            }
            for node in m.branch_path(k) {
                if let PathNode::Wrap { surface, .. } = node {
                    let q = cx.node_quadrant(node, notes);
                    let list = &mut cx.objects[surface.index()];
                    if !list.contains(&q) {
                        list.push(q);
                    }
                }
            }
        }
        cx
    }

    /// The OpenSim frame of body `b`.
    fn frame(&self, b: usize) -> String {
        if b == 0 && self.root_is_ground {
            "/ground".into()
        } else {
            format!("/bodyset/{}", nm(&self.m.body_name()[b]))
        }
    }

    /// The quadrant a path element over a surface needs (`all` for the others).
    fn node_quadrant(&self, node: &PathNode, notes: &mut Vec<String>) -> String {
        let m = self.m;
        match node {
            PathNode::Wrap {
                surface,
                side: Some(side),
            } => side_quadrant(m, surface.index(), side.index()).unwrap_or_else(|| {
                notes.push(format!(
                    "{}: side site `{}` is inside the surface (MuJoCo's inside wrap), which OpenSim does not have: quadrant all, so OpenSim may wrap it another way",
                    m.surface_name()[surface.index()],
                    m.site_name()[side.index()]
                ));
                "all".into()
            }),
            _ => "all".into(),
        }
    }

    /// The wrap object of surface `w` in quadrant `q`.
    fn object_name(&self, w: usize, q: &str) -> String {
        let base = &self.m.surface_name()[w];
        if self.objects[w].first().is_none_or(|first| first == q) {
            base.clone()
        } else {
            format!("{base}_{}", q.replace('+', "p").replace('-', "m"))
        }
    }
}

/// The document's head: the model's name, credits, units and gravity.
fn header(m: &Model) -> String {
    let mut x = String::with_capacity(1 << 20);
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>");
    let _ = writeln!(x, "<OpenSimDocument Version=\"40600\">");
    let _ = writeln!(x, "<Model name=\"{}\">", esc(m.name()));
    let _ = writeln!(
        x,
        "<credits>Written by manus (manus model export --format osim) from the model `{}`. {}</credits>",
        esc(m.name()),
        esc(m.description())
    );
    let _ = writeln!(x, "<publications>See the manus model's README for the sources of every number.</publications>");
    let _ = writeln!(
        x,
        "<length_units>meters</length_units>\n<force_units>N</force_units>"
    );
    let g = crate::kinematics::DEFAULT_GRAVITY;
    let _ = writeln!(x, "<gravity>{} {} {}</gravity>", g[0], g[1], g[2]);
    x
}

/// Passive bands as ligaments: their cylinders (per body, for the bodies' wrap sets) and the
/// ligaments' XML.
fn bands(cx: &Context<'_>, notes: &mut Vec<String>) -> (Vec<Vec<String>>, Vec<String>) {
    let m = cx.m;
    let mut band_cylinders: Vec<Vec<String>> = vec![Vec::new(); m.n_bodies()];
    let mut ligaments = Vec::new();
    for b in m.passive_bands() {
        match band::ligaments(m, b, &|b| cx.frame(b)) {
            Ok(list) => {
                if b.passive.damping != 0.0 {
                    notes.push(format!(
                        "passive band `{}`: its damping ({} N m s/rad) is not written (an OpenSim Ligament has none)",
                        b.name, b.passive.damping
                    ));
                }
                for l in list {
                    for (body, xml) in &l.cylinders {
                        band_cylinders[*body].push(xml.clone());
                    }
                    ligaments.push(l.xml);
                }
            }
            Err(why) => notes.push(format!(
                "passive band `{}` ({}) is not written: {why}; OpenSim's moments at those joints lack it",
                b.name,
                crate::facts::band_joints(m, b)
            )),
        }
    }
    (band_cylinders, ligaments)
}

/// Ground and the bodies, with their wrap surfaces.
fn bodies(x: &mut String, cx: &Context<'_>, band_cylinders: &[Vec<String>]) {
    let m = cx.m;
    let wrap_set = |b: usize| -> String {
        let surfaces: Vec<usize> = (0..m.n_surfaces())
            .filter(|&s| m.surface_body()[s].index() == b)
            .collect();
        let mut w = String::new();
        if surfaces.is_empty() && band_cylinders[b].is_empty() {
            return w;
        }
        let _ = writeln!(w, "<WrapObjectSet name=\"wrapobjectset\"><objects>");
        for s in surfaces {
            let (kind, size) = match m.surface_shape()[s] {
                Shape::Sphere { radius } => ("WrapSphere", format!("<radius>{radius}</radius>")),
                Shape::Cylinder {
                    radius,
                    half_length,
                } => (
                    "WrapCylinder",
                    format!(
                        "<radius>{radius}</radius><length>{}</length>",
                        2.0 * half_length
                    ),
                ),
                Shape::Ellipsoid { radii } => (
                    "WrapEllipsoid",
                    format!("<dimensions>{}</dimensions>", v3(&Vector3::from(radii))),
                ),
            };
            // A surface no path uses is written once, quadrant all.
            let quadrants = if cx.objects[s].is_empty() {
                vec!["all".to_string()]
            } else {
                cx.objects[s].clone()
            };
            for q in &quadrants {
                let _ = writeln!(
                    w,
                    "<{kind} name=\"{}\"><xyz_body_rotation>{}</xyz_body_rotation><translation>{}</translation><quadrant>{q}</quadrant>{size}</{kind}>",
                    nm(&cx.object_name(s, q)),
                    v3(&euler_of(&m.surface_quat()[s])),
                    v3(&m.surface_pos()[s])
                );
            }
        }
        for c in &band_cylinders[b] {
            let _ = writeln!(w, "{c}");
        }
        let _ = writeln!(w, "</objects></WrapObjectSet>");
        w
    };
    if cx.root_is_ground {
        let _ = writeln!(x, "<Ground name=\"ground\">{}</Ground>", wrap_set(0));
    } else {
        let _ = writeln!(x, "<Ground name=\"ground\" />");
    }
    let _ = writeln!(x, "<BodySet name=\"bodyset\"><objects>");
    for b in (0..m.n_bodies()).filter(|&b| !(b == 0 && cx.root_is_ground)) {
        let name = nm(&m.body_name()[b]);
        let i = m.body_inertia()[b];
        let _ = writeln!(x, "<Body name=\"{name}\">");
        let _ = writeln!(
            x,
            "<mass>{}</mass><mass_center>{}</mass_center><inertia>{} {} {} {} {} {}</inertia>",
            m.body_mass()[b],
            v3(&m.body_com()[b]),
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)]
        );
        let _ = write!(x, "{}", wrap_set(b));
        let _ = writeln!(x, "</Body>");
    }
    let _ = writeln!(x, "</objects></BodySet>");
}

/// The joints: the root welded to ground, DoF-less bodies welded, the rest CustomJoints.
fn joints(x: &mut String, cx: &Context<'_>) -> Result<(), OsimError> {
    let m = cx.m;
    let _ = writeln!(x, "<JointSet name=\"jointset\"><objects>");
    let neutral = m.neutral_posture();
    for body in m.body_ids() {
        let b = body.index();
        if b == 0 && cx.root_is_ground {
            continue;
        }
        let name = nm(&m.body_name()[b]);
        let parent = m.body_parent()[b];
        let parent_path = match parent {
            None => "/ground".to_string(),
            Some(p) => cx.frame(p.index()),
        };
        // The body's hinges: its DoF joints, or its coupled joints (each a coordinate that a
        // CoordinateCouplerConstraint ties to its driver).
        let hinges: Vec<Hinge> = if m.body_coupled(body).is_empty() {
            m.body_joints(body)
                .iter()
                .map(|j| {
                    let j = j.index();
                    Hinge {
                        name: m.joint_name()[j].clone(),
                        axis: m.joint_axis()[j].into_inner(),
                        pos: m.joint_pos()[j],
                        reference: m.joint_reference()[j],
                        function: m.joint_function()[j].clone(),
                        range: m.joint_range()[j],
                        default: neutral[j],
                    }
                })
                .collect()
        } else {
            m.body_coupled(body)
                .iter()
                .map(|c| {
                    let c = c.index();
                    let driver = m.coupled_driver()[c].index();
                    Hinge {
                        name: m.coupled_name()[c].clone(),
                        axis: m.coupled_axis()[c].into_inner(),
                        pos: m.coupled_pos()[c],
                        reference: m.coupled_reference()[c],
                        function: None,
                        // Whatever the driver's range maps to is allowed.
                        range: [-1e5, 1e5],
                        default: m.coupled_function()[c].eval(neutral[driver])[0],
                    }
                })
                .collect()
        };
        if hinges.len() > 3 {
            return Err(OsimError::TooManyDof {
                body: m.body_name()[b].clone(),
                count: hinges.len(),
            });
        }
        let anchor = hinges.first().map_or(Vector3::zeros(), |h| h.pos);
        if let Some(h) = hinges.iter().find(|h| (h.pos - anchor).norm() > 1e-12) {
            return Err(OsimError::SplitAnchor {
                body: m.body_name()[b].clone(),
                first: hinges[0].name.clone(),
                other: h.name.clone(),
            });
        }
        let q = m.body_quat()[b];
        let in_parent = m.body_pos()[b] + q * anchor;
        let kind = if hinges.is_empty() {
            "WeldJoint"
        } else {
            "CustomJoint"
        };
        let _ = writeln!(x, "<{kind} name=\"{name}_joint\">");
        let _ = writeln!(
            x,
            "<socket_parent_frame>{name}_parent_offset</socket_parent_frame><socket_child_frame>{name}_offset</socket_child_frame>"
        );
        if !hinges.is_empty() {
            let _ = writeln!(x, "<coordinates>");
            for h in &hinges {
                let [lo, hi] = h.range;
                let _ = writeln!(
                    x,
                    "<Coordinate name=\"{}\"><default_value>{}</default_value><range>{lo} {hi}</range><clamped>false</clamped><locked>false</locked></Coordinate>",
                    nm(&h.name),
                    h.default
                );
            }
            let _ = writeln!(x, "</coordinates>");
        }
        let _ = writeln!(
            x,
            "<frames><PhysicalOffsetFrame name=\"{name}_parent_offset\"><socket_parent>{parent_path}</socket_parent><translation>{}</translation><orientation>{}</orientation></PhysicalOffsetFrame>",
            v3(&in_parent),
            v3(&euler_of(&q))
        );
        let _ = writeln!(
            x,
            "<PhysicalOffsetFrame name=\"{name}_offset\"><socket_parent>/bodyset/{name}</socket_parent><translation>{}</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames>",
            v3(&anchor)
        );
        if !hinges.is_empty() {
            let used: Vec<Vector3<f64>> = hinges.iter().map(|h| h.axis).collect();
            let axes = complete_axes(&used);
            let _ = writeln!(x, "<SpatialTransform>");
            for (k, axis) in axes.iter().enumerate() {
                let _ = write!(x, "<TransformAxis name=\"rotation{}\">", k + 1);
                match hinges.get(k) {
                    Some(h) => {
                        // theta - reference, theta = q or the joint's function of q.
                        let function = match &h.function {
                            None => CouplingFn::Linear {
                                slope: 1.0,
                                offset: -h.reference,
                            },
                            Some(CouplingFn::Linear { slope, offset }) => CouplingFn::Linear {
                                slope: *slope,
                                offset: offset - h.reference,
                            },
                            Some(CouplingFn::Spline(sp)) => {
                                let y: Vec<f64> =
                                    sp.values().iter().map(|v| v - h.reference).collect();
                                // Knots that made a spline once make one again.
                                CouplingFn::Spline(
                                    Spline::new(sp.knots(), &y).expect("the same knots"),
                                )
                            }
                        };
                        let _ = write!(
                            x,
                            "<coordinates>{}</coordinates><axis>{}</axis>{}",
                            nm(&h.name),
                            v3(axis),
                            function_xml(&function, " name=\"function\"")
                        );
                    }
                    None => {
                        let _ = write!(
                            x,
                            "<coordinates></coordinates><axis>{}</axis><Constant name=\"function\"><value>0</value></Constant>",
                            v3(axis)
                        );
                    }
                }
                let _ = writeln!(x, "</TransformAxis>");
            }
            for (k, axis) in ["1 0 0", "0 1 0", "0 0 1"].iter().enumerate() {
                let _ = writeln!(
                    x,
                    "<TransformAxis name=\"translation{}\"><coordinates></coordinates><axis>{axis}</axis><Constant name=\"function\"><value>0</value></Constant></TransformAxis>",
                    k + 1
                );
            }
            let _ = writeln!(x, "</SpatialTransform>");
        }
        let _ = writeln!(x, "</{kind}>");
    }
    let _ = writeln!(x, "</objects></JointSet>");
    Ok(())
}

/// Coupled joints: each coordinate tied to its driver's by a function.
fn couplers(x: &mut String, cx: &Context<'_>) {
    let m = cx.m;
    if m.n_coupled() > 0 {
        let _ = writeln!(x, "<ConstraintSet name=\"constraintset\"><objects>");
        for c in m.coupled_ids() {
            let c = c.index();
            let function = function_xml(&m.coupled_function()[c], "");
            let _ = writeln!(
                x,
                "<CoordinateCouplerConstraint name=\"{}_coupler\"><isEnforced>true</isEnforced><coupled_coordinates_function>{function}</coupled_coordinates_function><independent_coordinate_names>{}</independent_coordinate_names><dependent_coordinate_name>{}</dependent_coordinate_name><scale_factor>1</scale_factor></CoordinateCouplerConstraint>",
                nm(&m.coupled_name()[c]),
                nm(&m.joint_name()[m.coupled_driver()[c].index()]),
                nm(&m.coupled_name()[c])
            );
        }
        let _ = writeln!(x, "</objects></ConstraintSet>");
    }
}

/// One exported muscle: its OpenSim name, the manus muscle and slip it is, and its share.
type NameRow = (String, String, String, f64);

/// The muscles, one per branch, opening the force set: the names' map and which sites a path
/// uses.
fn muscles(x: &mut String, cx: &Context<'_>, notes: &mut Vec<String>) -> (Vec<NameRow>, Vec<bool>) {
    let m = cx.m;
    let mut names = Vec::new();
    let mut used_sites = vec![false; m.n_sites()];
    let _ = writeln!(x, "<ForceSet name=\"forceset\"><objects>");
    for k in m.branch_ids() {
        let mi = m.branch_muscle()[k.index()].index();
        let muscle = &m.muscle_name()[mi];
        let slip = m.branch_slip()[k.index()].clone().unwrap_or_default();
        let share = m.branch_share()[k.index()];
        let name = osim_name(&if slip.is_empty() {
            muscle.clone()
        } else {
            format!("{muscle}_{slip}")
        });
        names.push((name.clone(), muscle.clone(), slip, share));
        let _ = writeln!(
            x,
            "<DeGrooteFregly2016Muscle name=\"{}\"><GeometryPath name=\"path\"><PathPointSet><objects>",
            nm(&name)
        );
        let path = m.branch_path(k);
        let mut point = 0usize; // path points written so far
        let mut wraps = String::new();
        for (i, node) in path.iter().enumerate() {
            match node {
                PathNode::Site(s) => {
                    let s = s.index();
                    used_sites[s] = true;
                    point += 1;
                    match &m.site_motion()[s] {
                        None => {
                            let _ = writeln!(
                                x,
                                "<PathPoint name=\"{}-P{point}\"><socket_parent_frame>{}</socket_parent_frame><location>{}</location></PathPoint>",
                                nm(&name),
                                cx.frame(m.site_body()[s].index()),
                                v3(&m.site_pos()[s])
                            );
                        }
                        Some(mv) => {
                            let j = mv.joint.index();
                            let coordinate = format!(
                                "/jointset/{}_joint/{}",
                                nm(&m.body_name()[m.joint_body()[j].index()]),
                                nm(&m.joint_name()[j])
                            );
                            let axes: String = ["x", "y", "z"]
                                .iter()
                                .zip(&mv.position)
                                .map(|(a, f)| {
                                    format!(
                                        "<{a}_location>{}</{a}_location><socket_{a}_coordinate>{coordinate}</socket_{a}_coordinate>",
                                        function_xml(f, "")
                                    )
                                })
                                .collect();
                            let _ = writeln!(
                                x,
                                "<MovingPathPoint name=\"{}-P{point}\"><socket_parent_frame>{}</socket_parent_frame>{axes}</MovingPathPoint>",
                                nm(&name),
                                cx.frame(m.site_body()[s].index())
                            );
                        }
                    }
                }
                PathNode::Conditional {
                    site,
                    joint,
                    range: [lo, hi],
                } => {
                    let s = site.index();
                    used_sites[s] = true;
                    point += 1;
                    if m.site_motion()[s].is_some() {
                        notes.push(format!(
                            "{name}: the conditional site `{}` also moves with a joint, which OpenSim's ConditionalPathPoint cannot: written where it is at the neutral posture",
                            m.site_name()[s]
                        ));
                    }
                    let j = joint.index();
                    // OpenSim takes the range 1e-5 wider than written.
                    let slack = crate::anatomy::osim::CONDITIONAL_SLACK;
                    let (lo, hi) = (lo + slack, hi - slack);
                    let _ = writeln!(
                        x,
                        "<ConditionalPathPoint name=\"{}-P{point}\"><socket_parent_frame>{}</socket_parent_frame><location>{}</location><socket_coordinate>/jointset/{}_joint/{}</socket_coordinate><range>{lo} {hi}</range></ConditionalPathPoint>",
                        nm(&name),
                        cx.frame(m.site_body()[s].index()),
                        v3(&m.site_pos()[s]),
                        nm(&m.body_name()[m.joint_body()[j].index()]),
                        nm(&m.joint_name()[j])
                    );
                }
                PathNode::Wrap { surface, .. } => {
                    let w = surface.index();
                    let q = cx.node_quadrant(node, &mut Vec::new());
                    // The segment from the point before (index `point`) to the next (point + 1).
                    let _ = writeln!(
                        wraps,
                        "<PathWrap name=\"wrap{}\"><wrap_object>{}</wrap_object><method>hybrid</method><range>{point} {}</range></PathWrap>",
                        i,
                        nm(&cx.object_name(w, &q)),
                        point + 1
                    );
                }
            }
        }
        let _ = writeln!(x, "</objects></PathPointSet>");
        // OpenSim path wraps (an imported model's): one path point per node.
        for (i, w) in m.branch_wraps(k).iter().enumerate() {
            let [a, b] = w.range;
            let range = if a == 0 && b + 1 == path.len() {
                "-1 -1".to_string()
            } else {
                format!("{} {}", a + 1, b + 1)
            };
            let _ = writeln!(
                wraps,
                "<PathWrap name=\"pathwrap{i}\"><wrap_object>{}</wrap_object><method>{}</method><range>{range}</range></PathWrap>",
                nm(&cx.object_name(w.surface.index(), &quadrant_name(w.quadrant))),
                w.method.osim_name()
            );
        }
        if !wraps.is_empty() {
            let _ = writeln!(x, "<PathWrapSet><objects>\n{wraps}</objects></PathWrapSet>");
        }
        let _ = writeln!(
            x,
            "</GeometryPath><max_isometric_force>{}</max_isometric_force><optimal_fiber_length>{}</optimal_fiber_length><tendon_slack_length>{}</tendon_slack_length><pennation_angle_at_optimal>{}</pennation_angle_at_optimal><ignore_tendon_compliance>true</ignore_tendon_compliance></DeGrooteFregly2016Muscle>",
            m.muscle_f_max()[mi] * share,
            m.muscle_optimal_fiber_length()[mi],
            m.muscle_tendon_slack_length()[mi],
            m.muscle_pennation()[mi]
        );
    }
    (names, used_sites)
}

/// The passive joint moments and the bands' ligaments, closing the force set.
fn passive_forces(x: &mut String, cx: &Context<'_>, ligaments: &[String]) {
    let m = cx.m;
    for j in 0..m.n_dof() {
        if let Some(p) = &m.joint_passive()[j] {
            let _ = writeln!(
                x,
                "<ExpressionBasedCoordinateForce name=\"{}_passive\"><coordinate>{}</coordinate><expression>{}</expression></ExpressionBasedCoordinateForce>",
                nm(&m.joint_name()[j]),
                nm(&m.joint_name()[j]),
                esc(&passive_expression(p))
            );
        }
    }
    for l in ligaments {
        let _ = writeln!(x, "{l}");
    }
    let _ = writeln!(x, "</objects></ForceSet>");
}

/// The sites no path uses, as markers.
fn markers(x: &mut String, cx: &Context<'_>, used_sites: &[bool], notes: &mut Vec<String>) {
    let m = cx.m;
    let _ = writeln!(x, "<MarkerSet name=\"markerset\"><objects>");
    for s in (0..m.n_sites()).filter(|&s| !used_sites[s]) {
        if m.site_motion()[s].is_some() {
            notes.push(format!(
                "site `{}` moves with a joint but is on no path: written as a fixed marker where it is at the neutral posture (OpenSim's markers do not move on their body)",
                m.site_name()[s]
            ));
        }
        let _ = writeln!(
            x,
            "<Marker name=\"{}\"><socket_parent_frame>{}</socket_parent_frame><location>{}</location><fixed>true</fixed></Marker>",
            nm(&m.site_name()[s]),
            cx.frame(m.site_body()[s].index()),
            v3(&m.site_pos()[s])
        );
    }
    let _ = writeln!(x, "</objects></MarkerSet>");
}

/// What the export leaves out, as notes: joint armature, joint stops, settling joints.
fn left_out(m: &Model, notes: &mut Vec<String>) {
    let with_armature: Vec<&str> = (0..m.n_dof())
        .filter(|&j| m.joint_armature()[j] != 0.0)
        .map(|j| m.joint_name()[j].as_str())
        .collect();
    if !with_armature.is_empty() {
        notes.push(format!(
            "joint armature (MuJoCo's rotor inertia) is not written, OpenSim has none: inverse dynamics differs by armature x qdd at {}",
            with_armature.join(", ")
        ));
    }
    if !m.stops().is_empty() {
        let mut ends: Vec<String> = m
            .stops()
            .iter()
            .map(|s| {
                let name = &m.joint_name()[s.joint.index()];
                let when =
                    crate::facts::stop_condition(m, s).map_or(String::new(), |w| format!(" {w}"));
                if s.held {
                    format!("{name} held{when}")
                } else {
                    format!("{name} at {:.1} deg{when}", s.angle.to_degrees() + 0.0)
                }
            })
            .collect();
        // A held joint has two stops, one each way: named once.
        ends.dedup();
        notes.push(format!(
            "joint stops are not written: OpenSim keeps each coordinate's range, but its static optimisation has no one-sided reaction at a range end (a CoordinateLimitForce would be a stiff spring of its own, not the stop's reaction), so there the muscles hold what manus's stops take: {}",
            ends.join(", ")
        ));
    }
    let settling = crate::facts::settling_joints(m);
    if !settling.is_empty() {
        notes.push(format!(
            "settling joints are not written: OpenSim's static optimisation holds every coordinate at the motion's angle, so there the muscles hold a joint that manus lets settle on a stop within its reach: {}",
            settling.join(", ")
        ));
    }
}

/// A quadrant as the exporter names it (`all`, `+x`, `-x`, ...; OpenSim reads `+x` as `x`).
fn quadrant_name(q: crate::anatomy::Quadrant) -> String {
    match q.axis() {
        None => "all".into(),
        Some((k, sign)) => format!(
            "{}{}",
            if sign > 0.0 { "+" } else { "-" },
            ["x", "y", "z"][k]
        ),
    }
}

/// The quadrant of surface `w` a side site picks: the axis of the surface's frame it lies
/// furthest along, with its sign (x or y only for a cylinder, whose z is its axis); None for a
/// side site inside the surface.
fn side_quadrant(m: &Model, w: usize, side: usize) -> Option<String> {
    let body = m.surface_body()[w];
    // Both in the body frame when they are on the same body; otherwise at the neutral pose.
    let side_in_surface = if m.site_body()[side] == body {
        m.surface_quat()[w].inverse() * (m.site_pos()[side] - m.surface_pos()[w])
    } else {
        let mut data = crate::kinematics::KinematicsData::new(m);
        if crate::kinematics::forward(m, &mut data, &m.neutral_posture()).is_err() {
            return None;
        }
        let r = data.surface_xrot()[w];
        r.transpose() * (data.site_xpos()[side] - data.surface_xpos()[w])
    };
    let (radius, axes) = match m.surface_shape()[w] {
        Shape::Sphere { radius } => (radius, 3),
        Shape::Cylinder { radius, .. } => (radius, 2),
        Shape::Ellipsoid { .. } => unreachable!("compile rejects a MuJoCo wrap over an ellipsoid"),
    };
    let reach = side_in_surface.rows(0, axes).norm();
    if reach < radius {
        return None;
    }
    let (k, v) = (0..axes)
        .map(|k| (k, side_in_surface[k]))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))?;
    let axis = ["x", "y", "z"][k];
    Some(if v >= 0.0 {
        format!("+{axis}")
    } else {
        format!("-{axis}")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_angles_rebuild_the_rotation() {
        let mut seed = 11u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
        };
        for _ in 0..200 {
            let q = UnitQuaternion::from_euler_angles(next(), next(), next());
            let e = euler_of(&q);
            // Body-fixed X-Y-Z: R = Rx(a) Ry(b) Rz(c).
            let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), e.x)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), e.y)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), e.z);
            assert!(r.angle_to(&q) < 1e-12, "{q:?} -> {e:?}");
        }
    }

    #[test]
    fn completed_axes_are_independent_and_keep_the_given_ones() {
        for used in [
            vec![Vector3::new(0.0, 0.0, 1.0)],
            vec![Vector3::new(1.0, 0.0, 0.0)],
            vec![
                Vector3::new(0.995, 0.0998, 0.0).normalize(),
                Vector3::new(-0.055, 0.0859, 0.9948).normalize(),
            ],
        ] {
            let axes = complete_axes(&used);
            assert_eq!(&axes[..used.len()], &used[..]);
            let det = Matrix3::from_columns(&[axes[0], axes[1], axes[2]]).determinant();
            assert!(det.abs() > 0.1, "{axes:?}");
        }
    }

    #[test]
    fn hand38_is_one_well_formed_document_with_a_muscle_per_branch() {
        let model = crate::anatomy::default_model();
        let e = export(&model).unwrap();
        let doc = roxmltree::Document::parse(&e.xml).expect("well-formed XML");
        let count = |tag: &str| doc.descendants().filter(|n| n.has_tag_name(tag)).count();
        assert_eq!(count("DeGrooteFregly2016Muscle"), model.n_branches());
        assert_eq!(count("Coordinate"), model.n_dof());
        assert_eq!(count("Body"), model.n_bodies());
        assert_eq!(
            count("ExpressionBasedCoordinateForce"),
            model.joint_passive().iter().flatten().count()
        );
        // OpenSim's invalid name characters are gone, and f_max is split by the shares.
        for (osim, manus_name, _, _) in &e.names {
            assert!(!osim.contains([' ', '/', '\\', '*', '+', '\t']), "{osim}");
            assert!(model.muscle_id(manus_name).is_some());
        }
        let edc: f64 = e.names.iter().filter(|n| n.1 == "EDC").map(|n| n.3).sum();
        assert!((edc - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_passive_polynomial_is_written_with_its_continuation() {
        let p = crate::anatomy::Passive {
            elastic: PassiveElastic::Polynomial {
                coefficients: vec![0.01, -0.02, 0.003],
                valid_range: [-0.2, 1.0],
            },
            damping: 0.005,
            extension_slope: [-0.03, -0.01],
            source: String::new(),
            expression: None,
            only: None,
        };
        let text = passive_expression(&p);
        // What the import reads back (manus's own Lepton subset) gives the same moments.
        let parsed = crate::anatomy::expression::Expression::parse(&text).unwrap();
        // Evaluate the expression by hand at three angles: below, inside and above the range.
        let eval = |q: f64| {
            let c = q.clamp(-0.2, 1.0);
            0.01 - 0.02 * c + 0.003 * c * c - 0.03 * (q + 0.2).min(0.0) - 0.01 * (q - 1.0).max(0.0)
        };
        let kinematics = |q: f64| crate::kinematics::passive::elastic_torque(&p, q);
        for q in [-0.5, 0.3, 1.4] {
            assert!((eval(q) - kinematics(q)).abs() < 1e-15, "{q}");
            let at = crate::kinematics::passive::passive_torque(&p, q, 0.7);
            assert!((parsed.eval(q, 0.7).0 - at).abs() < 1e-15, "{q}");
        }
        assert!(text.contains("min(max(q,-0.2),1)"), "{text}");
        assert!(text.ends_with("-(0.005)*qdot"), "{text}");
    }

    #[test]
    fn a_body_whose_hinges_turn_about_two_points_is_refused_by_name() {
        let mut spec = crate::anatomy::default_spec();
        let j = spec
            .joints
            .iter()
            .position(|j| j.name == "mcp2_abduction")
            .unwrap();
        spec.joints[j].pos = [0.001, 0.0, 0.0];
        let model = crate::anatomy::compile(&spec).unwrap();
        let err = export(&model).unwrap_err();
        assert!(err.to_string().contains("proxph2"), "{err}");
        assert!(err.to_string().contains("mcp2_abduction"), "{err}");
    }
}
