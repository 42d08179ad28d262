//! Passive joint moments of hand38's finger joints, from ../shared/data/finger_mechanics/
//! passive_moments.csv (each number's source below; tag S: read in a transcription).
//!
//! - MCP, PIP and DIP flexion, fingers 2-5: Kamper, Hornby & Rymer 2002 (J Biomech 35:1581),
//!   table 2: the index finger's static moment, a cubic in q valid from -10 to 60 deg, and its
//!   damping B, one source and one protocol for the three joints. Outside the valid range the
//!   cubic is continued monotonically (`PassiveElastic::Polynomial`).
//! - Kamper measured the whole passive moment in vivo, passive muscle force included, and the
//!   default model (bounds `muscle`) makes its muscles' passive force too. So each element is
//!   Kamper's curve less the model's own passive muscle moment along the same sweep, refitted
//!   (`make_joint_only`): along the sweep the two add up to Kamper's curve, nothing is counted
//!   twice.
//! - Knutson et al. 2000 separate the MCP's intrinsic (joint) part from the extrinsic (muscle)
//!   part; their intrinsic curve alone was tried first and left the open hand with about a
//!   fifth of Kamper's MCP flexion moment at 0 deg (6 against 29 mN m) where the model's own
//!   muscles add nothing (fingers 3-5); Kamper less the model's muscles keeps the in-vivo total.
//! - The DIP fit as transcribed (c0 = -0.019 N m) crosses zero near -13 deg, while the paper
//!   states a 7 deg rest angle; the source could not be read here to check the sign. hand38
//!   keeps the fit's shape (c1-c3) and sets c0 so that the moment is zero at the stated 7 deg
//!   rest angle (c0 = +0.0050 N m): an assumption, labelled in the element's source.
//! - Fingers 3-5: no passive curves for them were found. Each takes the index curves scaled by
//!   (its proximal + middle phalanx length / the index's)^3 (`size_scale`): geometric
//!   similarity, a tissue's force growing with its cross-section and its moment arm with the
//!   finger's size (Howe, Thompson & Wright 1985, Ann Rheum Dis 44:469, read in its abstract,
//!   found MCP stiffness predicted by finger circumference). An assumption, labelled in each
//!   element's source. The index curves unscaled would give the little finger (16 % shorter)
//!   the index's stiffness: at the resting posture its PIP would need 27 mN m of flexion, and
//!   the flexors that make it also turn its MCP ulnarward, which only EDC and PI3 take back
//!   (fixtures/models/README.md).
//! - The DIP's resistance to flexion is the dorsal apparatus's (terminal tendon, lateral bands,
//!   oblique retinacular ligament), which slackens as the PIP flexes: with the PIP flexed to 90
//!   deg a healthy DIP is lax (Elson 1986's test; Landsmeer 1949's account of the ORL, palmar
//!   of the PIP and dorsal of the DIP). Kamper moved the DIP with the PIP straight, so the
//!   flexion side of the DIP curve (moment <= 0) becomes a passive band across both joints
//!   (`split_dip`), of combined angle q_dip - (2/3) q_pip; the hyperextension side (>= 0, the
//!   palmar plate) stays on the joint. 2/3 is the free-motion DIP-PIP linkage hand models
//!   commonly assume (Rijpkema & Girard 1991; not read here): along it the band is neither
//!   stretched nor slack. The form and the ratio are assumptions, labelled in the band's source;
//!   fixtures/models/README.md gives the reserve frames at other ratios.
//! - MCP ab/adduction, fingers 2-5: no passive curve was found for it (nor in
//!   ../shared/data's survey). Assumed (`mcp_abduction_stiffness`, labelled in each element's
//!   source): linear about 0 deg with the stiffness of Kamper's MCP flexion curve where it
//!   crosses zero (the same capsule and collateral ligaments, at the joint's rest), the same
//!   damping, both scaled to the finger as above. At the built-in movements' 0 deg of
//!   abduction it adds nothing; it resists spreading the fingers (the UniBo "open hand"
//!   gesture). The collateral ligaments' tightening as the MCP flexes is a hold, not a
//!   stiffness (`add_stops`, below).
//! - Stops (`add_stops`): each finger's PIP and DIP rests on its palmar plate at full
//!   extension, MyoArm's range end (0 deg). The PIP does not hyperextend (active extension
//!   0 deg in the clinical tables, e.g. orthonet.on.ca's hand examination; pushing the fingers
//!   up passively adds little at the IP joints and much at the MCP: a clinical examination
//!   text's "Hand and Wrist" chapter, p. 124, read at zanotowane.pl/733/8342, author not
//!   identified there). The DIP can be pushed further (to 20 deg in some tables), which the
//!   model's range leaves out: its stop stands in for those last degrees, where the palmar
//!   plate balances what the terminal tendon pulls beyond the joint's need
//!   (tools/studies/open_hold_dip_angle.py: the same balance at 6 deg of hyperextension).
//!   The MCP's range end is not a stop: real MCPs hyperextend (30 deg in orthonet.on.ca's
//!   table, 30 deg or more in loose-jointed people and 70-80 deg passively at the index: the
//!   examination text), so a hand held with its MCPs at 0 holds them there with its muscles.
//! - MCP ab/adduction held in flexion (`add_stops`, `StopEnds::Held` with `when`): the MCP's
//!   collateral ligaments are lax in extension and taut in flexion, and by about 70 deg of
//!   flexion the flatter, almost bicondylar part of the metacarpal head meets the proximal
//!   phalanx, so a flexed
//!   MCP cannot be ab/adducted (Norkin & White, ch. 7: "limited with the MCP joints in flexion
//!   ... contact ... by about 70 degrees"; the examination text, p. 127: not possible at 90 deg,
//!   limited in proportion to the flexion between). From 70 deg of MCP flexion each finger's
//!   ab/adduction takes a reaction of either sign, as its stops do, instead of its muscles
//!   balancing every ab/adduction torque exactly. Below 70 deg the muscles hold it: the limit
//!   there is partial and the model has no angle to give (the movements prescribe 0 deg). The
//!   threshold is the contact angle; a stiffness rising with flexion was not found measured.
//! - Settling (`add_settles`, `JointSpec::settle`): each finger's DIP may come to rest on its
//!   palmar plate (its stop at full extension) from up to [`SETTLE_DEG`] away, instead of its
//!   muscles holding it exactly at the movement's angle. The built-in movements do not measure the
//!   DIP (their postures set it at about half to two-thirds of the PIP's angle; DIP angles are
//!   hard to record and commonly estimated from the PIP: Roda-Sales et al. 2022, PeerJ
//!   10:e14051), and 5 deg is the smallest change in a finger joint's angle that 3D motion
//!   capture tells apart from test to retest (Reissner et al. 2019, J Orthop Surg Res 14:173:
//!   minimal detectable difference 5-12 deg, standard error 2-4 deg): a posture within it is
//!   the same movement as far as a measurement can say. The MCP's ab/adduction, which the
//!   movements do not measure either (0 deg), has no stop to settle on, and a drift along its
//!   passive moment alone was tried and not kept (fixtures/models/README.md, "Settling DIPs").
//! - Not modelled: the thumb (Domalain et al. 2010 has the CMC only),
//!   wrist and forearm (Formica et al. 2012 give a stiffness about an unstated rest angle,
//!   dominated there by passive muscle, which hand38's muscles already carry).

use manus_anatomy::{
    AnatomySpec, BandJoint, JointSpec, MomentSign, PassiveBandSpec, PassiveElastic, PassiveSpec,
    SettleSpec, StopEnds, StopSpec, StopWhen,
};

type Result<T> = std::result::Result<T, String>;

/// Kamper et al. 2002 table 2, index: (c0, c1, c2, c3) [N m, q in rad] and B [N m s/rad].
pub const KAMPER_PIP: ([f64; 4], f64) = ([0.015, -0.132, 0.016, 0.056], 0.0105);
pub const KAMPER_DIP: ([f64; 4], f64) = ([-0.019, -0.052, 0.102, -0.103], 0.0081);
pub const KAMPER_MCP: ([f64; 4], f64) = ([0.029, -0.154, 0.145, -0.071], 0.0142);
/// Kamper's stated DIP rest angle [deg].
pub const KAMPER_DIP_REST_DEG: f64 = 7.0;
/// Kamper's valid range [deg].
pub const KAMPER_RANGE_DEG: [f64; 2] = [-10.0, 60.0];

/// Kamper's DIP cubic with c0 moved so that the moment vanishes at the stated rest angle.
pub fn dip_coefficients() -> [f64; 4] {
    let c = KAMPER_DIP.0;
    let q = KAMPER_DIP_REST_DEG.to_radians();
    let rest = c[1] * q + c[2] * q * q + c[3] * q * q * q;
    [-rest, c[1], c[2], c[3]]
}

/// Sets the passive elements of fingers 2-5's MCP, PIP and DIP flexion joints.
pub fn apply(spec: &mut AnatomySpec) -> Result<()> {
    let range = [
        KAMPER_RANGE_DEG[0].to_radians(),
        KAMPER_RANGE_DEG[1].to_radians(),
    ];
    for n in 2..=5 {
        let scale = size_scale(spec, n)?;
        let digit = if n == 2 {
            String::new()
        } else {
            format!(
                "; digit {n}: the index curve and damping scaled by {scale:.3} = (its proximal + \
                 middle phalanx length / the index's)^3, geometric similarity (no curves for \
                 digits 3-5 were found: an assumption; Howe et al. 1985: MCP stiffness goes with \
                 finger size)"
            )
        };
        let dip_note = format!(
            "; c0 set to {:+.4} N m (transcribed -0.019) so the moment vanishes at the paper's \
             stated 7 deg rest angle: an assumption",
            dip_coefficients()[0]
        );
        for (prefix, label, (coefficients, damping), note) in [
            ("mcp", "MCP", KAMPER_MCP, String::new()),
            ("pm", "PIP", KAMPER_PIP, String::new()),
            ("md", "DIP", (dip_coefficients(), KAMPER_DIP.1), dip_note),
        ] {
            let joint = format!("{prefix}{n}_flexion");
            let j = joint_mut(spec, &joint)?;
            j.passive = Some(PassiveSpec {
                elastic: PassiveElastic::Polynomial {
                    coefficients: coefficients.iter().map(|c| c * scale).collect(),
                    valid_range: range,
                },
                damping: damping * scale,
                source: format!(
                    "Kamper et al. 2002 table 2 (index {label} cubic, valid -10 to 60 deg, continued \
                     monotonically beyond){note}{digit}"
                ),
                only: None,
            });
        }
        let joint = format!("mcp{n}_abduction");
        let j = joint_mut(spec, &joint)?;
        let (rest, k) = mcp_abduction_stiffness();
        j.passive = Some(PassiveSpec {
            elastic: PassiveElastic::Linear {
                rest: 0.0,
                k_positive: k * scale,
                k_negative: k * scale,
            },
            damping: KAMPER_MCP.1 * scale,
            source: format!(
                "assumed (no passive ab/adduction curve was found): linear about 0 deg with the \
                 stiffness of Kamper et al. 2002's index MCP flexion cubic where it crosses zero \
                 ({:.1} deg, {k:.4} N m/rad) and its damping, the same capsule and collateral \
                 ligaments at the joint's rest; their tightening with MCP flexion is not a \
                 stiffness here but the joint's hold from {MCP_HELD_FROM_DEG} deg of flexion (its \
                 `stop`){digit}",
                rest.to_degrees()
            ),
            only: None,
        });
    }
    Ok(())
}

/// The joint of `spec` named `name`.
fn joint_mut<'a>(spec: &'a mut AnatomySpec, name: &str) -> Result<&'a mut JointSpec> {
    spec.joints
        .iter_mut()
        .find(|j| j.name == name)
        .ok_or(format!("no joint {name}"))
}

/// Where Kamper's index MCP cubic crosses zero [rad] and its stiffness there (minus its slope)
/// [N m/rad]: the stand-in for the MCP's passive ab/adduction stiffness (see the module docs).
pub fn mcp_abduction_stiffness() -> (f64, f64) {
    let c = KAMPER_MCP.0;
    let f = |q: f64| c[0] + c[1] * q + c[2] * q * q + c[3] * q * q * q;
    // The cubic falls through zero once inside Kamper's range (+0.029 N m at 0 deg).
    let (mut lo, mut hi) = (0.0f64, KAMPER_RANGE_DEG[1].to_radians());
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let q = 0.5 * (lo + hi);
    (q, -(c[1] + 2.0 * c[2] * q + 3.0 * c[3] * q * q))
}

/// Finger `n`'s passive moments relative to the index's (Kamper's finger): the cube of its
/// proximal plus middle phalanx length (MyoArm's MCP-to-PIP and PIP-to-DIP distances) over the
/// index's, geometric similarity (see the module docs). 1 for the index.
pub fn size_scale(spec: &AnatomySpec, n: u8) -> Result<f64> {
    let length = |n: u8| -> Result<f64> {
        let mut sum = 0.0;
        for body in [format!("midph{n}"), format!("distph{n}")] {
            let b = spec
                .bodies
                .iter()
                .find(|b| b.name == body)
                .ok_or(format!("no body {body}"))?;
            sum += b.pos.iter().map(|x| x * x).sum::<f64>().sqrt();
        }
        Ok(sum)
    };
    Ok((length(n)? / length(2)?).powi(3))
}

/// Angles [deg] at which the model's own passive muscle moment is taken along Kamper's sweep.
const SWEEP_DEG: [f64; 15] = [
    -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0,
];

/// One finger joint's passive curves along Kamper's sweep [N m]: (finger, joint, angle [deg],
/// Kamper's in-vivo moment, the model's own passive muscle moment, the joint-only element the
/// model uses).
pub type DoubleCountRow = (u8, &'static str, f64, f64, f64, f64);

/// The posture of Kamper's sweeps in the model: the movements' base posture (elbow 90 deg,
/// everything else 0) with one finger joint at `deg`.
fn sweep_posture(model: &manus_anatomy::Model, j: usize, deg: f64) -> Vec<f64> {
    let mut q = crate::model::posture::open_posture(model);
    q[j] = deg.to_radians();
    q
}

/// The model's passive muscle moment at DoF `j` [N m]: every muscle's passive force at a = 0
/// times its moment arm.
fn muscle_passive_moment(model: &manus_anatomy::Model, j: usize, q: &[f64]) -> Result<f64> {
    use manus_kinematics::{kinematics_at, KinematicsData};
    let params = manus::sim::muscle_params(model);
    let constants = manus::muscle::MuscleConstants::PAPER;
    let mut data = KinematicsData::new(model);
    kinematics_at(model, &mut data, q).map_err(|e| e.to_string())?;
    Ok(params
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let f = p
                .state(0.0, data.muscle_length()[i], &constants)
                .passive_force;
            data.moment_arm()[(j, i)] * f
        })
        .sum())
}

/// Least-squares cubic through (x, y), lowest power first.
fn fit_cubic(x: &[f64], y: &[f64]) -> Result<[f64; 4]> {
    let a = nalgebra::DMatrix::from_fn(x.len(), 4, |r, c| x[r].powi(c as i32));
    let b = nalgebra::DVector::from_column_slice(y);
    let sol = (a.transpose() * &a)
        .cholesky()
        .ok_or("the cubic fit's normal equations are singular")?
        .solve(&(a.transpose() * b));
    Ok([sol[0], sol[1], sol[2], sol[3]])
}

/// Kamper et al. 2002 measured the whole passive moment in vivo, passive muscle force included;
/// the default model (bounds `muscle`) makes its own muscles' passive force too. So that it is not
/// counted twice, each finger's MCP, PIP and DIP element becomes Kamper's curve less the model's own
/// passive muscle moment along the same sweep (the movements' base posture, one joint moved),
/// refitted as a cubic over Kamper's range; where the muscles make none (below 0.1 mN m over
/// the sweep), Kamper's curve stays as it is. Call after every muscle parameter is final.
/// Returns the curves along the sweep.
pub fn make_joint_only(spec: &mut AnatomySpec) -> Result<Vec<DoubleCountRow>> {
    let model = manus_anatomy::compile(spec).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for n in [2u8, 3, 4, 5] {
        for (joint, label) in [
            (format!("mcp{n}_flexion"), "MCP"),
            (format!("pm{n}_flexion"), "PIP"),
            (format!("md{n}_flexion"), "DIP"),
        ] {
            let j = model
                .joint_id(&joint)
                .ok_or(format!("no joint {joint}"))?
                .index();
            let Some(p) = &model.joint_passive()[j] else {
                continue;
            };
            let mut x = Vec::new();
            let mut kamper = Vec::new();
            let mut muscle = Vec::new();
            for deg in SWEEP_DEG {
                let q = sweep_posture(&model, j, deg);
                x.push(q[j]);
                kamper.push(manus_kinematics::passive::elastic_torque(p, q[j]));
                muscle.push(muscle_passive_moment(&model, j, &q)?);
            }
            let joint_only: Vec<f64> = if muscle.iter().all(|m| m.abs() < 1e-4) {
                kamper.clone()
            } else {
                let y: Vec<f64> = kamper.iter().zip(&muscle).map(|(k, m)| k - m).collect();
                let c = fit_cubic(&x, &y)?;
                let spec_joint = joint_mut(spec, &joint)?;
                let passive = spec_joint.passive.as_mut().ok_or("no passive element")?;
                if let PassiveElastic::Polynomial { coefficients, .. } = &mut passive.elastic {
                    *coefficients = c.to_vec();
                }
                passive.source.push_str(
                    "; less hand38's own passive muscle moment along the same sweep (elbow 90 deg, \
                     the other joints at 0), refitted as a cubic over -10 to 60 deg, so that passive \
                     muscle force is not counted twice (fixtures/models/README.md)",
                );
                x.iter()
                    .map(|&q| {
                        c.iter()
                            .enumerate()
                            .map(|(k, ck)| ck * q.powi(k as i32))
                            .sum()
                    })
                    .collect()
            };
            for k in 0..x.len() {
                rows.push((n, label, SWEEP_DEG[k], kamper[k], muscle[k], joint_only[k]));
            }
        }
    }
    Ok(rows)
}

/// d q_b / d q_pip of the DIP's dorsal band: the free-motion DIP-PIP linkage, DIP = 2/3 PIP
/// (Rijpkema & Girard 1991, as hand models commonly use it; an assumption, see the module docs).
pub const DORSAL_BAND_PIP_RATIO: f64 = -2.0 / 3.0;

/// Splits each finger's DIP element into the joint's own part (the moments >= 0: the palmar
/// plate resisting hyperextension) and a passive band across the DIP and PIP holding the
/// moments <= 0 (the dorsal apparatus resisting flexion, slack as the PIP flexes), of combined
/// angle q_dip + DORSAL_BAND_PIP_RATIO q_pip. With the PIP at 0, as in Kamper's DIP sweep, the
/// two add up to the curve they split. Call after `make_joint_only`.
pub fn split_dip(spec: &mut AnatomySpec) -> Result<()> {
    for n in 2..=5 {
        let (dip, pip) = (format!("md{n}_flexion"), format!("pm{n}_flexion"));
        let j = joint_mut(spec, &dip)?;
        let p = j
            .passive
            .as_mut()
            .ok_or(format!("{dip} has no passive element"))?;
        let band = PassiveSpec {
            elastic: p.elastic.clone(),
            damping: 0.0,
            source: format!(
                "the flexion side (moments <= 0) of {dip}'s element, at q_dip {DORSAL_BAND_PIP_RATIO:+.4} \
                 q_pip: the dorsal apparatus (terminal tendon, lateral bands, oblique retinacular \
                 ligament), slack as the PIP flexes (Landsmeer 1949; Elson 1986: with the PIP at 90 \
                 deg a healthy DIP is lax); ratio 2/3, the free-motion DIP-PIP linkage (Rijpkema & \
                 Girard 1991, not read here): the form and the ratio are assumptions; curve: {}",
                p.source
            ),
            only: Some(MomentSign::Negative),
        };
        p.only = Some(MomentSign::Positive);
        p.source.push_str(&format!(
            "; only its hyperextension side (moments >= 0, the palmar plate) here: the flexion side \
             is the band `dorsal_apparatus{n}` across the PIP (xtask/src/model/passive.rs, `split_dip`)"
        ));
        spec.passive_bands.push(PassiveBandSpec {
            name: format!("dorsal_apparatus{n}"),
            joints: vec![
                BandJoint {
                    joint: dip,
                    ratio: 1.0,
                },
                BandJoint {
                    joint: pip,
                    ratio: DORSAL_BAND_PIP_RATIO,
                },
            ],
            passive: band,
        });
    }
    Ok(())
}

/// Makes the lower range end (full extension, 0 deg) of each finger's PIP and DIP a stop: the
/// palmar plate; and holds each finger's MCP ab/adduction both ways once its MCP is flexed
/// [`MCP_HELD_FROM_DEG`] or more: the collateral ligaments (see the module docs).
pub fn add_stops(spec: &mut AnatomySpec) -> Result<()> {
    for n in 2..=5 {
        for (joint, source) in [
            (
                format!("pm{n}_flexion"),
                "the palmar plate at full extension (MyoArm's range end, 0 deg): the PIP does not \
                 hyperextend (active extension 0 deg, orthonet.on.ca's hand examination; passive \
                 extension adds little at the IP joints: a clinical examination text, ch. 'Hand and \
                 Wrist', p. 124, read at zanotowane.pl/733/8342)",
            ),
            (
                format!("md{n}_flexion"),
                "the palmar plate at MyoArm's range end (0 deg): the DIP can be pushed a few degrees \
                 further (to 20 deg in some tables, orthonet.on.ca), which the range leaves out; the \
                 stop stands in for them (an assumption; tools/studies/open_hold_dip_angle.py)",
            ),
        ] {
            let j = joint_mut(spec, &joint)?;
            if j.range[0] != 0.0 {
                return Err(format!(
                    "{joint}'s range starts at {} rad, not at full extension (0): the stop's \
                     source says 0 deg",
                    j.range[0]
                ));
            }
            j.stop = Some(StopSpec {
                at: StopEnds::Lower,
                source: source.into(),
                when: None,
            });
        }
        let (abduction, flexion) = (format!("mcp{n}_abduction"), format!("mcp{n}_flexion"));
        let j = joint_mut(spec, &abduction)?;
        j.stop = Some(StopSpec {
            at: StopEnds::Held,
            source: format!(
                "the collateral ligaments, taut in MCP flexion, and the metacarpal head's contact \
                 with the proximal phalanx, which limit ab/adduction of a flexed MCP; the contact \
                 occurs by about {MCP_HELD_FROM_DEG} deg of flexion (Norkin & White, Measurement of \
                 Joint Motion, ch. 7, read at fadavispt.mhmedical.com); at 90 deg ab/adduction is \
                 not possible and between 0 and 90 deg it is limited in proportion to the flexion (a \
                 clinical examination text, ch. 'Hand and Wrist', p. 127, read at \
                 zanotowane.pl/733/8345): held both ways from {MCP_HELD_FROM_DEG} deg of {flexion} \
                 (the threshold from the contact angle; an assumption)"
            ),
            when: Some(StopWhen {
                joint: flexion,
                at_least: MCP_HELD_FROM_DEG.to_radians(),
            }),
        });
    }
    Ok(())
}

/// How far [deg] from its palmar plate a finger's DIP may settle on it (`add_settles`): the lower
/// end of 3D motion capture's minimal detectable difference for finger joints (Reissner et al.
/// 2019; see the module docs).
pub const SETTLE_DEG: f64 = 5.0;

/// Lets each finger's DIP settle on its palmar plate from up to [`SETTLE_DEG`] away (see the
/// module docs).
pub fn add_settles(spec: &mut AnatomySpec) -> Result<()> {
    for n in 2..=5 {
        joint_mut(spec, &format!("md{n}_flexion"))?.settle = Some(SettleSpec {
            within: SETTLE_DEG.to_radians(),
            source: format!(
                "on its palmar plate from up to {SETTLE_DEG} deg away: the built-in movements do \
                 not measure the DIP (their postures set it at about \
                 half to two-thirds of the PIP's angle; DIP angles are hard to record and commonly \
                 estimated from the PIP: Roda-Sales et al. 2022, PeerJ 10:e14051); {SETTLE_DEG} deg \
                 is the smallest change in a finger joint's angle 3D motion capture tells apart \
                 (Reissner et al. 2019, J Orthop Surg Res 14:173: minimal detectable difference \
                 5-12 deg)"
            ),
        });
    }
    Ok(())
}

/// MCP flexion [deg] from which a finger's MCP ab/adduction is held by its collateral ligaments
/// and the bony contact (`add_stops`): Norkin & White's "by about 70 degrees".
pub const MCP_HELD_FROM_DEG: f64 = 70.0;

/// The model's passive moment at DoF `j` [N m] along a Kamper sweep (the movements' base
/// posture with joint `j` at `deg`, at rest): the joint's own element and every band across it.
pub fn sweep_moment(model: &manus_anatomy::Model, j: usize, deg: f64) -> f64 {
    let q = sweep_posture(model, j, deg);
    let zeros = vec![0.0; q.len()];
    let mut out = vec![0.0; q.len()];
    manus_kinematics::passive_torques(model, &q, &zeros, &mut out);
    out[j]
}

/// What the model applies at DoF `j` along Kamper's sweep at `deg` [N m]: its joint elements and
/// bands (`sweep_moment`) plus every muscle's passive force at a = 0 times its moment arm, the
/// whole passive moment Kamper measured in vivo.
pub fn sweep_total_moment(model: &manus_anatomy::Model, j: usize, deg: f64) -> Result<f64> {
    let q = sweep_posture(model, j, deg);
    Ok(sweep_moment(model, j, deg) + muscle_passive_moment(model, j, &q)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_abduction_stiffness_is_the_mcp_cubics_slope_where_it_crosses_zero() {
        let (q, k) = mcp_abduction_stiffness();
        let c = KAMPER_MCP.0;
        let f = |q: f64| c[0] + c[1] * q + c[2] * q * q + c[3] * q * q * q;
        assert!(f(q).abs() < 1e-12, "not a zero: {}", f(q));
        // Inside Kamper's range, and the slope by central differences (h = 1e-5 rad: the
        // cubic's truncation error is h^2 c3 ~ 1e-11).
        assert!(q > 0.0 && q < KAMPER_RANGE_DEG[1].to_radians());
        let slope = (f(q + 1e-5) - f(q - 1e-5)) / 2e-5;
        assert!((k + slope).abs() < 1e-9, "{k} vs {}", -slope);
        assert!(k > 0.0);
    }

    #[test]
    fn the_shipped_digits_3_to_5_are_the_index_curve_times_their_size_scale() {
        let spec = manus_anatomy::builtin_spec("hand38").unwrap();
        let model = manus_anatomy::compile(&spec).unwrap();
        assert_eq!(size_scale(&spec, 2).unwrap(), 1.0);
        // The little finger is the shortest and the middle the longest (MyoArm's bones).
        let s: Vec<f64> = (2..=5).map(|n| size_scale(&spec, n).unwrap()).collect();
        assert!(s[3] < s[2] && s[2] < s[0] && s[0] < s[1], "{s:?}");
        let pip = KAMPER_PIP.0;
        for n in 3u8..=5 {
            let j = model.joint_id(&format!("pm{n}_flexion")).unwrap().index();
            let p = model.joint_passive()[j].as_ref().unwrap();
            // The model's own muscles make no passive PIP moment along these fingers' sweep,
            // so the element is the scaled curve itself (make_joint_only leaves it).
            for deg in [-10.0f64, 0.0, 20.0, 45.0, 60.0] {
                let q = deg.to_radians();
                let kamper: f64 = (0..4).map(|k| pip[k] * q.powi(k as i32)).sum();
                let got = manus_kinematics::passive::elastic_torque(p, q);
                assert!(
                    (got - s[n as usize - 2] * kamper).abs() < 1e-12,
                    "digit {n} at {deg} deg: {got} vs {}",
                    s[n as usize - 2] * kamper
                );
            }
            assert!((p.damping - s[n as usize - 2] * KAMPER_PIP.1).abs() < 1e-15);
            let a = model
                .joint_id(&format!("mcp{n}_abduction"))
                .unwrap()
                .index();
            let e = model.joint_passive()[a].as_ref().unwrap();
            let k = mcp_abduction_stiffness().1 * s[n as usize - 2];
            let m = manus_kinematics::passive::elastic_torque(e, 0.1);
            assert!(
                (m + 0.1 * k).abs() < 1e-12,
                "digit {n}: {m} vs {}",
                -0.1 * k
            );
        }
    }
}
