//! The extensor mechanism of fingers 2-5 (the "hood"), built into hand38 by `build-model`.
//!
//! Anatomy (Garcia-Elias et al. 1991; Leijnse & Spoor 2012; An et al. 1983): over the proximal
//! phalanx the long extensor tendon and the intrinsic tendons merge into the extensor hood; it
//! leaves as the central slip (across the PIP, inserting on the base of the middle phalanx) and
//! the radial and ulnar lateral bands (across the PIP, joining as the terminal tendon across the
//! DIP onto the base of the distal phalanx).
//!
//! Model: each branch is a tendon slip (manus's slips-with-shares: a muscle's moment arm is the
//! share-weighted sum of its branches', by virtual work), so the hood needs no new mechanism.
//! Every branch crosses a joint over a wrap cylinder centred on the joint axis, on the dorsal
//! side (a side site), whose radius is the branch's published moment arm at that joint:
//! - central slip at the PIP, lateral bands at the PIP, terminal tendon at the DIP, radii from
//!   Lee et al. 2015 (PLoS ONE 10:e0121712, tables 3-5; EDC central slip PIP, EDC terminal
//!   tendon DIP, LU radial band PIP; digits 2-4). The lateral bands of both sides use the
//!   radial band's arm: Lee 2015's index ulnar band lies palmar of the PIP axis on average
//!   (+0.6 mm), which would make the ulnar interosseous a PIP flexor, against An et al. 1983's
//!   UI PIP arm of -2.6 (SD 0.8) mm. The little finger (digit 5; Lee 2015's little-finger table
//!   was not read) takes the ring finger's arms: an assumption.
//! - A wrapped cylinder gives a moment arm equal to its radius at every angle where the tendon
//!   touches it, so each branch's arm at neutral and its mean over the range are the published
//!   mean. The palmar migration of the lateral bands with PIP flexion (Garcia-Elias 1991) is not
//!   modelled: the band's arm is its mean over the range at every angle.
//!
//! Force sharing (`LONG_EXTENSOR`, `intrinsic_fractions`): one constant-coefficient model, the
//! fit to An 1983's index moment arms ("option a" of the public MyoHand data, transcribed in
//! ../shared/data/finger_mechanics/extensor_distribution.csv, tag S). It is the one model in that
//! file whose fractions reproduce An 1983's effective EDC and EIP moment arms with branch arms
//! of the published hood geometry (the table `fraction_models` in the model README shows the
//! others: Chao & An 1978 and Lee et al. 2008a send half or more of the force to bone and leave
//! the DIP arm at half An's; Synek & Pahr 2016's 60:40 also falls short at the DIP).

use std::collections::HashMap;

use manus_anatomy::{AnatomySpec, PathElement, Shape, SiteSpec, SlipSpec, SurfaceSpec};
use nalgebra::{UnitQuaternion, Vector3};

type Result<T> = std::result::Result<T, String>;

/// Branch moment arms of the extensor mechanism [m]: (finger, central slip at the PIP, lateral
/// band at the PIP, terminal tendon at the DIP, source).
pub const HOOD_ARMS: [(u8, f64, f64, f64, &str); 4] = [
    (
        2,
        3.6e-3,
        2.6e-3,
        3.1e-3,
        "Lee et al. 2015 tables 3-5, digit 2",
    ),
    (
        3,
        4.2e-3,
        1.1e-3,
        2.8e-3,
        "Lee et al. 2015 tables 3-5, digit 3",
    ),
    (
        4,
        2.9e-3,
        0.4e-3,
        1.7e-3,
        "Lee et al. 2015 tables 3-5, digit 4",
    ),
    (
        5,
        2.9e-3,
        0.4e-3,
        1.7e-3,
        "assumed: digit 4's arms (Lee et al. 2015 digit 5 not read)",
    ),
];

/// How the force of a tendon entering the hood is shared: (central slip, radial band, ulnar
/// band, bone). The part to bone ends where the muscle's own path ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fractions {
    pub central: f64,
    pub radial: f64,
    pub ulnar: f64,
    pub bone: f64,
}

/// Long extensors (EDC slips, EIP, EDM): the fit to An 1983, c = 1.0, r = 0.63: central slip
/// c (1 - r) = 0.37, each band c r / 2 = 0.315, nothing to bone.
pub const LONG_EXTENSOR: Fractions = Fractions {
    central: 0.37,
    radial: 0.315,
    ulnar: 0.315,
    bone: 0.0,
};

/// The share of each interosseous tendon that joins the extensor expansion (the rest inserts
/// on bone): Salsbury 1937 (J Anat 71:395), table II, transcribed (tag S).
pub const SALSBURY_EXPANSION: [(&str, f64); 7] = [
    ("PI1", 0.988),
    ("PI2", 1.0),
    ("PI3", 0.891),
    ("DI1", 0.0),
    ("DI2", 0.484),
    ("DI3", 0.930),
    ("DI4", 0.663),
];

/// Which finger each interosseous acts on, and on which side of it it lies (its band).
pub const INTEROSSEI: [(&str, u8, Side); 7] = [
    ("DI1", 2, Side::Radial),
    ("DI2", 3, Side::Radial),
    ("DI3", 3, Side::Ulnar),
    ("DI4", 4, Side::Ulnar),
    ("PI1", 2, Side::Ulnar),
    ("PI2", 4, Side::Radial),
    ("PI3", 5, Side::Radial),
];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Radial,
    Ulnar,
}

/// An interosseous's fractions: the Salsbury share `e` to the expansion, split 1 : 1 over the
/// central slip and the band on the muscle's side (the fit to An 1983 sends the palmar and ulnar
/// interossei 1/3 to the band, 1/3 to the central slip, 1/3 to bone; its 1 : 1 hood split is
/// kept, Salsbury's measured share replaces its 1/3 to bone).
pub fn intrinsic_fractions(e: f64, side: Side) -> Fractions {
    match side {
        Side::Radial => Fractions {
            central: e,
            radial: 0.0,
            ulnar: 0.0,
            bone: 1.0 - e,
        },
        Side::Ulnar => Fractions {
            central: e / 2.0,
            radial: 0.0,
            ulnar: e / 2.0,
            bone: 1.0 - e,
        },
    }
}

/// The lumbricals (hand42): the fit to An 1983, which reproduces its LU DIP 0.7 mm and PIP
/// 1.8 mm: central 0.3678, radial band 0.2277, bone 0.4045 (fractions sum to 1 within the
/// transcription's rounding; the bone share is what remains).
pub const LUMBRICAL: Fractions = Fractions {
    central: 0.3678,
    radial: 0.2277,
    ulnar: 0.0,
    bone: 1.0 - 0.3678 - 0.2277,
};

/// Names of a finger's hood path elements, to append after a muscle's last site on the
/// proximal phalanx.
#[derive(Debug, Clone)]
pub struct FingerHood {
    pub central: Vec<PathElement>,
    pub radial: Vec<PathElement>,
    pub ulnar: Vec<PathElement>,
}

/// How far before and after a joint centre the hood sites sit along the bone [m], and how far
/// down the radius they sit (a fraction of the cylinder radius: below the dorsal tangent, so the
/// straight line between them crosses the cylinder and the tendon wraps at every angle).
const SITE_BEFORE: f64 = 7e-3;
const SITE_AFTER: f64 = 6e-3;
const SITE_HEIGHT: f64 = 0.8;
/// Side offset of the lateral bands from the finger's midline at the PIP [m] (drawing only:
/// the flexion arm does not depend on it).
const BAND_OFFSET: f64 = 3e-3;

/// Where a hinge sits, seen from its parent body at zero angle.
struct Hinge {
    /// Joint centre in the parent frame.
    centre: Vector3<f64>,
    /// Axis in the parent frame (unit).
    axis: Vector3<f64>,
    /// Child frame orientation in the parent frame.
    rot: UnitQuaternion<f64>,
    /// Child frame origin in the parent frame.
    origin: Vector3<f64>,
}

fn hinge(spec: &AnatomySpec, joint: &str) -> Result<(Hinge, String, String)> {
    let j = spec
        .joints
        .iter()
        .find(|j| j.name == joint)
        .ok_or(format!("no joint {joint}"))?;
    let child = spec
        .bodies
        .iter()
        .find(|b| b.name == j.body)
        .ok_or(format!("no body {}", j.body))?;
    let parent = child
        .parent
        .clone()
        .ok_or(format!("{} has no parent", j.body))?;
    let q = child.quat;
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let origin = Vector3::from(child.pos);
    let centre = origin + rot * Vector3::from(j.pos);
    let axis = (rot * Vector3::from(j.axis)).normalize();
    Ok((
        Hinge {
            centre,
            axis,
            rot,
            origin,
        },
        parent,
        j.body.clone(),
    ))
}

impl Hinge {
    /// A point given in the parent frame, in the child frame.
    fn to_child(&self, p: Vector3<f64>) -> Vector3<f64> {
        self.rot.inverse() * (p - self.origin)
    }

    /// The dorsal unit vector at this joint for a bone running along `along` (parent frame):
    /// perpendicular to the axis and the bone, on the side flexion moves away from.
    /// A positive rotation about the axis flexes (MyoArm's convention, checked by the moment
    /// arms' signs in the tests), so the distal bone moves along axis x along: dorsal is the
    /// opposite.
    fn dorsal(&self, along: Vector3<f64>) -> Vector3<f64> {
        -(self.axis.cross(&along)).normalize()
    }
}

fn quat_z_to(axis: Vector3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &axis)
        .unwrap_or_else(UnitQuaternion::identity);
    [q.w, q.i, q.j, q.k]
}

fn site(spec: &mut AnatomySpec, name: String, body: &str, p: Vector3<f64>) -> PathElement {
    spec.sites.push(SiteSpec {
        name: name.clone(),
        body: body.to_string(),
        pos: p.into(),
        moves: None,
    });
    PathElement::Site(name)
}

/// A wrap cylinder on `body` centred at `centre` with axis `axis` (both in `body`'s frame) and
/// its dorsal side site; returns the wrap element.
fn cylinder(
    spec: &mut AnatomySpec,
    name: &str,
    body: &str,
    centre: Vector3<f64>,
    axis: Vector3<f64>,
    dorsal: Vector3<f64>,
    radius: f64,
) -> PathElement {
    spec.surfaces.push(SurfaceSpec {
        name: name.to_string(),
        body: body.to_string(),
        pos: centre.into(),
        quat: quat_z_to(axis),
        shape: Shape::Cylinder {
            radius,
            half_length: 5e-3,
        },
    });
    let side = format!("{name}_side");
    spec.sites.push(SiteSpec {
        name: side.clone(),
        body: body.to_string(),
        pos: (centre + dorsal * (radius + 4e-3)).into(),
        moves: None,
    });
    PathElement::Wrap {
        surface: name.to_string(),
        side: Some(side),
    }
}

/// Adds finger `n`'s hood sites and cylinders to `spec` and returns the branch paths.
pub fn add_finger_hood(spec: &mut AnatomySpec, n: u8) -> Result<FingerHood> {
    let &(_, r_cs, r_lb, r_te, _) = HOOD_ARMS
        .iter()
        .find(|h| h.0 == n)
        .ok_or(format!("no hood arms for finger {n}"))?;
    let (pip, prox, mid) = hinge(spec, &format!("pm{n}_flexion"))?;
    let (dip, mid2, dist) = hinge(spec, &format!("md{n}_flexion"))?;
    if mid2 != mid {
        return Err(format!("finger {n}: the DIP's parent {mid2} is not {mid}"));
    }
    // Bone directions at zero angle: the proximal phalanx from the MCP (its frame's joint at the
    // origin) to the PIP; the middle phalanx from the PIP to the DIP (middle-phalanx frame).
    let mcp_pos = spec
        .joints
        .iter()
        .find(|j| j.name == format!("mcp{n}_flexion"))
        .map(|j| Vector3::from(j.pos))
        .ok_or(format!("no mcp{n}_flexion"))?;
    let along_prox = (pip.centre - mcp_pos).normalize();
    let pip_in_mid = pip.to_child(pip.centre);
    let along_mid = (dip.centre - pip_in_mid).normalize();
    let axis_pip_mid = pip.rot.inverse() * pip.axis;

    let d_prox = pip.dorsal(along_prox);
    let d_mid = -(axis_pip_mid.cross(&along_mid)).normalize();
    let d_dip = dip.dorsal(along_mid);
    let along_dist = dip.rot.inverse() * along_mid;
    let d_dist = dip.rot.inverse() * d_dip;

    let tag = |s: &str| format!("hood{n}_{s}");
    let c = pip.centre;
    let a = pip.axis;
    // Central slip: proximal phalanx -> cylinder at the PIP -> base of the middle phalanx.
    let cs_wrap = cylinder(spec, &tag("central_pip"), &prox, c, a, d_prox, r_cs);
    let central = vec![
        site(
            spec,
            tag("central_prox"),
            &prox,
            c - along_prox * SITE_BEFORE + d_prox * (SITE_HEIGHT * r_cs),
        ),
        cs_wrap,
        site(
            spec,
            tag("central_insertion"),
            &mid,
            pip_in_mid + along_mid * SITE_AFTER + d_mid * (SITE_HEIGHT * r_cs),
        ),
    ];
    // Lateral bands: proximal phalanx -> cylinder at the PIP -> middle phalanx -> terminal
    // tendon over a cylinder at the DIP -> base of the distal phalanx.
    let lb_wrap = cylinder(spec, &tag("band_pip"), &prox, c, a, d_prox, r_lb);
    let te_wrap = cylinder(
        spec,
        &tag("terminal_dip"),
        &mid,
        dip.centre,
        dip.axis,
        d_dip,
        r_te,
    );
    let te_prox = dip.centre - along_mid * SITE_BEFORE + d_dip * (SITE_HEIGHT * r_te);
    let te_ins = along_dist * 5e-3 + d_dist * (SITE_HEIGHT * r_te);
    let te_prox_el = site(spec, tag("terminal_prox"), &mid, te_prox);
    let te_ins_el = site(spec, tag("terminal_insertion"), &dist, te_ins);
    let band = |side: &str, sign: f64, spec: &mut AnatomySpec| {
        let off = a * (sign * BAND_OFFSET);
        let axis_mid = axis_pip_mid * (sign * BAND_OFFSET);
        vec![
            site(
                spec,
                tag(&format!("{side}_band_prox")),
                &prox,
                c - along_prox * SITE_BEFORE + d_prox * (SITE_HEIGHT * r_lb) + off,
            ),
            lb_wrap.clone(),
            site(
                spec,
                tag(&format!("{side}_band_mid")),
                &mid,
                pip_in_mid + along_mid * SITE_AFTER + d_mid * (SITE_HEIGHT * r_lb) + axis_mid,
            ),
            te_prox_el.clone(),
            te_wrap.clone(),
            te_ins_el.clone(),
        ]
    };
    // The axes point radially for the right hand's fingers in MyoArm (x is radial): + is radial.
    let radial = band("radial", 1.0, spec);
    let ulnar = band("ulnar", -1.0, spec);
    Ok(FingerHood {
        central,
        radial,
        ulnar,
    })
}

/// The part of `path` up to and including its first site on `body` (the end of the segment
/// that crosses the MCP): the hood branches continue from there.
pub fn up_to_first_site_on(
    path: &[PathElement],
    body: &str,
    site_body: &HashMap<String, String>,
) -> Result<Vec<PathElement>> {
    let k = path
        .iter()
        .position(|e| matches!(e, PathElement::Site(s) if site_body.get(s).map(String::as_str) == Some(body)))
        .ok_or(format!("the path has no site on {body}"))?;
    Ok(path[..=k].to_vec())
}

/// The slips of a tendon entering finger `n`'s hood with `share` of its muscle's force, shared
/// by `f`; `prefix` names them, `bone` is the path of the part that inserts on bone (after the
/// common part), `None` when nothing goes to bone.
pub fn hood_slips(
    prefix: &str,
    share: f64,
    f: Fractions,
    hood: &FingerHood,
    bone: Option<Vec<PathElement>>,
) -> Vec<SlipSpec> {
    let mut out = Vec::new();
    let mut push = |name: &str, frac: f64, path: Vec<PathElement>| {
        if frac > 0.0 {
            out.push(SlipSpec {
                name: format!("{prefix}{name}"),
                share: share * frac,
                path,
            });
        }
    };
    if let Some(path) = bone {
        push("bone", f.bone, path);
    }
    push("central slip", f.central, hood.central.clone());
    push("radial band", f.radial, hood.radial.clone());
    push("ulnar band", f.ulnar, hood.ulnar.clone());
    out
}

/// Builds the extensor mechanism of fingers 2-5 into `spec`: the hood's sites and cylinders,
/// and new distal paths for EDC's four slips, EIP, EDM and the interossei (their paths up to
/// the first site on the proximal phalanx are kept, so every arm at the wrist and the MCP stays
/// MyoArm's or MS-Human-700's). Unused sites are left for the caller to prune.
pub fn apply(spec: &mut AnatomySpec) -> Result<()> {
    let mut hoods = HashMap::new();
    for n in 2..=5u8 {
        hoods.insert(n, add_finger_hood(spec, n)?);
    }
    let site_body: HashMap<String, String> = spec
        .sites
        .iter()
        .map(|s| (s.name.clone(), s.body.clone()))
        .collect();
    for m in spec.muscles.iter_mut() {
        match m.name.as_str() {
            "EDC" => {
                let mut slips = Vec::new();
                for slip in &m.slips {
                    let n: u8 = slip
                        .name
                        .strip_prefix("to finger ")
                        .and_then(|s| s.parse().ok())
                        .ok_or(format!("EDC slip `{}` names no finger", slip.name))?;
                    let base = up_to_first_site_on(&slip.path, &format!("proxph{n}"), &site_body)?;
                    for mut s in hood_slips(
                        &format!("finger {n} "),
                        slip.share,
                        LONG_EXTENSOR,
                        &hoods[&n],
                        None,
                    ) {
                        s.path = base.iter().cloned().chain(s.path).collect();
                        slips.push(s);
                    }
                }
                m.slips = slips;
            }
            "EIP" | "EDM" => {
                let n = if m.name == "EIP" { 2 } else { 5 };
                m.path = up_to_first_site_on(&m.path, &format!("proxph{n}"), &site_body)?;
                m.slips = hood_slips("", 1.0, LONG_EXTENSOR, &hoods[&n], None);
            }
            "LU1" | "LU2" | "LU3" | "LU4" => {
                let n = m.name.as_bytes()[2] - b'0' + 1;
                m.slips = hood_slips("", 1.0, LUMBRICAL, &hoods[&n], Some(Vec::new()));
            }
            name => {
                let Some(&(_, n, side)) = INTEROSSEI.iter().find(|x| x.0 == name) else {
                    continue;
                };
                let e = SALSBURY_EXPANSION
                    .iter()
                    .find(|x| x.0 == name)
                    .map(|x| x.1)
                    .ok_or(format!("no Salsbury share for {name}"))?;
                if e == 0.0 || !m.slips.is_empty() {
                    // DI1 inserts on bone only (Salsbury: 0 to the expansion).
                    if e != 0.0 {
                        return Err(format!("{name} has heads as slips and a hood share"));
                    }
                    continue;
                }
                m.slips = hood_slips(
                    "",
                    1.0,
                    intrinsic_fractions(e, side),
                    &hoods[&n],
                    Some(Vec::new()),
                );
            }
        }
    }
    Ok(())
}

/// FDP3's DIP moment arm: MyoArm's is 2.66 mm at neutral and 3.8 mm over the range, about half
/// and three quarters of Lee et al. 2015's 5.2 mm (tables 3-5, digit 3; FDP2's and FDP4's agree
/// with theirs within about 1 mm), and with it no combination of muscle forces balances the
/// open middle finger against its passive moments (fixtures/models/README.md). The segment
/// that crosses the DIP is replaced by a palmar wrap cylinder on the DIP axis of that radius
/// (the A5 pulley's role), from a site on the middle phalanx to the insertion on the base of
/// the distal phalanx. Every other arm of FDP3 (wrist, MCP, PIP) is MyoArm's.
pub const FDP3_DIP_ARM: (f64, &str) = (5.2e-3, "Lee et al. 2015 tables 3-5, digit 3, FDP DIP");

/// Rebuilds FDP3's DIP-crossing segment as [`FDP3_DIP_ARM`] says.
pub fn fdp3_dip_pulley(spec: &mut AnatomySpec) -> Result<()> {
    fdp_dip_pulley(spec, 3, FDP3_DIP_ARM)
}

/// Rebuilds FDP`n`'s DIP-crossing segment over a palmar cylinder of radius `arm.0` on the DIP
/// axis (`arm.1` its source).
pub fn fdp_dip_pulley(spec: &mut AnatomySpec, n: u8, arm: (f64, &str)) -> Result<()> {
    let (r, source) = arm;
    let muscle = format!("FDP{n}");
    let (dip, mid, dist) = hinge(spec, &format!("md{n}_flexion"))?;
    let (pip, _, _) = hinge(spec, &format!("pm{n}_flexion"))?;
    let along = (dip.centre - pip.to_child(pip.centre)).normalize();
    let palmar = -dip.dorsal(along);
    let along_dist = dip.rot.inverse() * along;
    let palmar_dist = dip.rot.inverse() * palmar;
    let site_body: HashMap<String, String> = spec
        .sites
        .iter()
        .map(|s| (s.name.clone(), s.body.clone()))
        .collect();
    let m = spec
        .muscles
        .iter()
        .position(|m| m.name == muscle)
        .ok_or(format!("no {muscle}"))?;
    // Keep the path up to its last site on the middle phalanx.
    let path = &spec.muscles[m].path;
    let last_mid = path
        .iter()
        .rposition(|e| matches!(e, PathElement::Site(s) if site_body.get(s) == Some(&mid)))
        .ok_or(format!("{muscle} has no site on the middle phalanx"))?;
    let mut path = path[..=last_mid].to_vec();
    let before = site(
        spec,
        format!("{muscle}_dip_prox"),
        &mid,
        dip.centre - along * SITE_BEFORE + palmar * (SITE_HEIGHT * r),
    );
    let wrap = cylinder(
        spec,
        &format!("{muscle}_dip_pulley"),
        &mid,
        dip.centre,
        dip.axis,
        palmar,
        r,
    );
    let insertion = site(
        spec,
        format!("{muscle}_insertion"),
        &dist,
        along_dist * 5e-3 + palmar_dist * (SITE_HEIGHT * r),
    );
    path.extend([before, wrap, insertion]);
    let fdp = &mut spec.muscles[m];
    fdp.path = path;
    fdp.source.push_str(&format!(
        "; DIP segment rebuilt over a palmar cylinder of radius {:.1} mm ({source}; fixtures/models/README.md)",
        r * 1e3
    ));
    Ok(())
}
