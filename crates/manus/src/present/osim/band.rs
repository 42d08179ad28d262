//! A passive band (`Model::passive_bands`) as OpenSim `Ligament`s.
//!
//! OpenSim has no force of several coordinates, but a path's tension turns every joint it
//! crosses by its moment arm there, so a band of constant ratios is a ligament whose moment arms
//! are constant and in those ratios: a path over a cylinder centred on each joint's axis, of
//! radius rho |ratio|, on the side where the path lengthens as q_b = sum ratio q grows (or
//! shrinks, for the other sign). Its ends lie in the plane through the joint normal to its axis,
//! one on each body, so the path is an arc plus two tangents whose lengths never change, and the
//! length is L = L0 + s rho (q_b - sum ratio reference), exactly, while the arc lasts. The ends'
//! distance from the axis is chosen so that the arc is 90 deg at the middle of the joint's range
//! (so 45-135 deg over a 90 deg range): never gone, and never past 180 deg, where OpenSim's
//! cylinder would take the long way round; a joint whose range is wider than 160 deg is not
//! written.
//! A ligament only pulls: with s = +1 its tension T turns joint j by -rho ratio_j T, so the
//! band's moment m = -rho T <= 0 is written with s = +1 and tension -m / rho, m >= 0 with s = -1;
//! a band of both signs becomes two ligaments (`<band>_neg`, `<band>_pos`). The tension is an
//! `ExpressionBasedFunction` of x = L / resting length with the band's own curve in
//! q_b(x), so OpenSim's moments are the band's to rounding where the paths wrap as constructed.
//! The resting length is half the path's shortest length in the joints' ranges, so OpenSim's
//! slack rule (no tension below it) never acts there.

use std::f64::consts::PI;
use std::fmt::Write as _;

use nalgebra::{Matrix3, Vector3};

use super::{elastic_expression, esc, nm, v3, xyz_euler};
use crate::anatomy::{Model, MomentSign, PassiveBand};

/// The cylinder radius [m] at the band's joint of largest |ratio|.
const LARGEST_RADIUS: f64 = 0.005;
/// The widest joint range [rad] accepted (160 deg): the arc then stays within 10-170 deg.
const MAX_RANGE: f64 = 160.0 * PI / 180.0;
/// The cylinders' length [m] (the paths stay in their middle plane).
const CYLINDER_LENGTH: f64 = 0.01;

/// One joint of the band, in its body's frame.
struct Crossing {
    body: usize,
    name: String,
    ratio: f64,
    /// The joint's anchor and axis.
    anchor: Vector3<f64>,
    axis: Vector3<f64>,
    /// The distal direction, normal to the axis, and axis x distal.
    x: Vector3<f64>,
    y: Vector3<f64>,
    /// Angle range less the reference [rad].
    range: [f64; 2],
    reference: f64,
}

/// One ligament of a band: what the bodies' wrap sets and the force set get.
pub(super) struct Ligament {
    pub name: String,
    /// (body, `WrapCylinder` element).
    pub cylinders: Vec<(usize, String)>,
    /// The `Ligament` element.
    pub xml: String,
    /// Its path length [m] at q_b = `offset` (every joint at its reference), the radius scale
    /// rho [m], the sign s (L = l0 + s rho (q_b - offset)) and the resting length [m].
    pub l0: f64,
    pub offset: f64,
    pub rho: f64,
    pub sign: f64,
    pub resting_length: f64,
}

impl Ligament {
    /// The tension [N] as a Lepton expression of the normalised length `x` (a variable name):
    /// -s m(q_b) / rho with q_b = (x resting_length - l0) / (s rho) + offset, m clipped to the
    /// sign the ligament carries. None for an `Expression` curve that was never parsed.
    pub(super) fn tension(&self, band: &PassiveBand, x: &str) -> Option<String> {
        let s = self.sign;
        let qb = format!(
            "(({x})*({})-({}))/({})+({})",
            self.resting_length,
            self.l0,
            s * self.rho,
            self.offset
        );
        let elastic = elastic_expression(&band.passive, &qb)?;
        let clipped = if s > 0.0 {
            format!("min({elastic},0)")
        } else {
            format!("max({elastic},0)")
        };
        Some(format!("({})*{clipped}", -s / self.rho))
    }
}

/// `band` as one or two ligaments, or why it cannot be written (the reason names the joint).
pub(super) fn ligaments(
    m: &Model,
    band: &PassiveBand,
    frame: &dyn Fn(usize) -> String,
) -> Result<Vec<Ligament>, String> {
    if band
        .passive
        .expression
        .as_ref()
        .is_some_and(|e| e.uses_qdot())
    {
        return Err("its curve uses qdot, which a ligament's force-length curve cannot".into());
    }
    let taken = |name: &str| {
        m.muscle_name().iter().any(|n| n.as_str() == name)
            || m.surface_name().iter().any(|n| n.as_str() == name)
    };
    let mut crossings = Vec::new();
    for &(j, ratio) in &band.joints {
        let name = m.joint_name()[j].clone();
        let body = m.joint_body()[j];
        if m.joint_function()[j].is_some() {
            return Err(format!(
                "joint `{name}` turns by a function of its coordinate"
            ));
        }
        if m.body_joints(body).len() != 1 || !m.body_coupled(body).is_empty() {
            return Err(format!(
                "joint `{name}` shares its body with other joints, so no cylinder turns with it alone"
            ));
        }
        let axis = m.joint_axis()[j].into_inner();
        let anchor = m.joint_pos()[j];
        let reference = m.joint_reference()[j];
        let [lo, hi] = m.joint_range()[j];
        let range = [lo - reference, hi - reference];
        if range[1] - range[0] > MAX_RANGE {
            return Err(format!(
                "joint `{name}`'s range is wider than 160 deg, more than one arc can cover"
            ));
        }
        // Distal: toward the body's centre of mass, normal to the axis.
        let b = body.index();
        let toward = m.body_com()[b] - anchor;
        let mut x = toward - axis * axis.dot(&toward);
        if x.norm() < 1e-9 {
            x = axis.cross(&Vector3::x());
            if x.norm() < 1e-6 {
                x = axis.cross(&Vector3::y());
            }
        }
        let x = x.normalize();
        crossings.push(Crossing {
            body: b,
            name,
            ratio,
            anchor,
            axis,
            y: axis.cross(&x),
            x,
            range,
            reference,
        });
    }
    crossings.sort_by_key(|c| c.body);
    for w in crossings.windows(2) {
        if m.body_parent()[w[1].body].map(|p| p.index()) != Some(w[0].body) {
            return Err(format!(
                "joints `{}` and `{}` are not one after the other on a chain of bodies",
                w[0].name, w[1].name
            ));
        }
    }
    let largest = crossings.iter().fold(0.0f64, |a, c| a.max(c.ratio.abs()));
    let rho = LARGEST_RADIUS / largest;
    let signs: &[f64] = match band.passive.only {
        Some(MomentSign::Negative) => &[1.0],
        Some(MomentSign::Positive) => &[-1.0],
        None => &[1.0, -1.0],
    };
    let mut out = Vec::new();
    for &s in signs {
        let name = match (band.passive.only, s > 0.0) {
            (Some(_), _) => band.name.clone(),
            (None, true) => format!("{}_neg", band.name),
            (None, false) => format!("{}_pos", band.name),
        };
        if taken(&name) {
            return Err(format!("a muscle or surface is named `{name}` too"));
        }
        let mut cylinders = Vec::new();
        let mut points = String::new();
        let mut wraps = String::new();
        let mut l0 = 0.0;
        let mut shortest = 0.0;
        let mut previous_end: Option<Vector3<f64>> = None;
        for (k, c) in crossings.iter().enumerate() {
            let radius = rho * c.ratio.abs();
            // +1: the arc lengthens as the angle grows (the side opposite y).
            let side = (s * c.ratio).signum();
            let middle = 0.5 * (c.range[0] + c.range[1]);
            // The arc at zero angle, beta = pi - 2 acos(radius / d), is 90 deg less the
            // middle angle's change of it; the ends' distance d follows.
            let beta = 0.5 * PI - side * middle;
            let d = radius / (0.5 * (PI - beta)).cos();
            // The quadrant's half centred on the arc at the middle of the range.
            let phi = -side * 0.5 * PI - 0.5 * middle;
            let yc = c.x * phi.cos() + c.y * phi.sin();
            let zc = c.axis;
            let xc = yc.cross(&zc);
            let rotation = Matrix3::from_columns(&[xc, yc, zc]);
            let cylinder = format!("{name}_{}", c.name);
            if taken(&cylinder) {
                return Err(format!("a muscle or surface is named `{cylinder}` too"));
            }
            cylinders.push((
                c.body,
                format!(
                    "<WrapCylinder name=\"{}\"><xyz_body_rotation>{}</xyz_body_rotation><translation>{}</translation><quadrant>+y</quadrant><radius>{radius}</radius><length>{CYLINDER_LENGTH}</length></WrapCylinder>",
                    nm(&cylinder),
                    v3(&xyz_euler(&rotation)),
                    v3(&c.anchor)
                ),
            ));
            // The end on the parent, in the parent's frame (the body at its zero angle).
            let parent = m.body_parent()[c.body].map_or(0, |p| p.index());
            let proximal = m.body_pos()[c.body] + m.body_quat()[c.body] * (c.anchor - c.x * d);
            let distal = c.anchor + c.x * d;
            if let Some(end) = previous_end {
                l0 += (proximal - end).norm();
                shortest += (proximal - end).norm();
            }
            let first = 2 * k + 1;
            let _ = writeln!(
                points,
                "<PathPoint name=\"{0}-P{first}\"><socket_parent_frame>{1}</socket_parent_frame><location>{2}</location></PathPoint>\n<PathPoint name=\"{0}-P{3}\"><socket_parent_frame>{4}</socket_parent_frame><location>{5}</location></PathPoint>",
                nm(&name),
                frame(parent),
                v3(&proximal),
                first + 1,
                frame(c.body),
                v3(&distal)
            );
            let _ = writeln!(
                wraps,
                "<PathWrap name=\"wrap{k}\"><wrap_object>{}</wrap_object><method>hybrid</method><range>{first} {}</range></PathWrap>",
                nm(&cylinder),
                first + 1
            );
            // Two tangents and the arc at zero angle; the arc's change over the range.
            let at_zero = 2.0 * (d * d - radius * radius).sqrt() + radius * beta;
            l0 += at_zero;
            let slope = side * radius;
            shortest += at_zero + (slope * c.range[0]).min(slope * c.range[1]);
            previous_end = Some(distal);
        }
        let mut ligament = Ligament {
            name,
            cylinders,
            xml: String::new(),
            l0,
            offset: crossings.iter().map(|c| c.ratio * c.reference).sum(),
            rho,
            sign: s,
            resting_length: 0.5 * shortest,
        };
        let tension = ligament.tension(band, "x").ok_or_else(|| {
            "its curve is an expression that was never parsed (compile the model first)".to_string()
        })?;
        ligament.xml = format!(
            "<Ligament name=\"{}\"><GeometryPath name=\"path\"><PathPointSet><objects>\n{points}</objects></PathPointSet><PathWrapSet><objects>\n{wraps}</objects></PathWrapSet></GeometryPath><resting_length>{}</resting_length><pcsa_force>1</pcsa_force><ExpressionBasedFunction name=\"force_length_curve\"><expression>{}</expression><variables>x</variables></ExpressionBasedFunction></Ligament>",
            nm(&ligament.name),
            ligament.resting_length,
            esc(&tension)
        );
        out.push(ligament);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::anatomy::{compile, default_spec, BandJoint};

    #[test]
    fn a_band_of_both_signs_is_two_ligaments_whose_tensions_make_its_moment() {
        // hand38 with one DIP band unclipped and damped, and a band across a two-DoF body.
        let mut spec = default_spec();
        let band = &mut spec.passive_bands[0];
        band.passive.only = None;
        band.passive.damping = 0.002;
        let mut mcp = spec.passive_bands[1].clone();
        mcp.name = "across_the_mcp".into();
        mcp.joints = vec![
            BandJoint {
                joint: "mcp3_flexion".into(),
                ratio: 1.0,
            },
            BandJoint {
                joint: "pm3_flexion".into(),
                ratio: -0.5,
            },
        ];
        spec.passive_bands.push(mcp);
        let model = compile(&spec).unwrap();
        let export = crate::present::osim::export(&model).unwrap();
        let note = |what: &str| export.notes.iter().any(|n| n.contains(what));
        assert!(note("passive band `across_the_mcp`") && note("`mcp3_flexion` shares its body"));
        assert!(note("its damping (0.002 N m s/rad) is not written"));

        let band = &model.passive_bands()[0];
        let ligaments = ligaments(&model, band, &|b| model.body_name()[b].clone()).unwrap();
        let names: Vec<&str> = ligaments.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(
            names,
            [format!("{}_neg", band.name), format!("{}_pos", band.name)]
        );
        // Over q_b, the two tensions (as OpenSim evaluates them: the curve at x = L / resting
        // length, zero at or below it) turn the joints by -s rho ratio T each: the band's
        // elastic moment, both signs.
        let curves: Vec<_> = ligaments
            .iter()
            .map(|l| {
                crate::anatomy::expression::Expression::parse(&l.tension(band, "q").unwrap())
                    .unwrap()
            })
            .collect();
        for k in 0..=40 {
            let qb = -1.0 + 0.06 * k as f64;
            let moment: f64 = ligaments
                .iter()
                .zip(&curves)
                .map(|(l, c)| {
                    let x = (l.l0 + l.sign * l.rho * (qb - l.offset)) / l.resting_length;
                    let tension = if x > 1.0 { c.eval(x, 0.0).0 } else { 0.0 };
                    assert!(tension >= 0.0, "a ligament pushes at q_b {qb}");
                    -l.sign * l.rho * tension
                })
                .sum();
            let expected = crate::kinematics::passive::elastic_torque(&band.passive, qb);
            assert!(
                (moment - expected).abs() < 1e-12,
                "q_b {qb}: {moment} vs {expected}"
            );
        }
    }
}
