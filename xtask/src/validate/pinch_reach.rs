//! Whether hand38's thumb can meet the index pulp to pulp (`cargo xtask validate`).
//!
//! The pinch fixture's 5 N contact acts along the line between the `THtip` and `IFtip` sites
//! (MyoArm's tip sites, at the ends of the distal phalanges). A pulp-to-pulp pinch needs the
//! two sites about two pulps apart (13 mm here: the closest the position-only fit below finds)
//! with each pulp facing the other. This measures the fixture's pinch frame, then searches the
//! index's MCP, PIP and DIP flexion and the thumb's four DoF (within their ranges, from 60
//! seeded starts, damped Gauss-Newton on finite-difference Jacobians) for (a) the thumb tip as
//! near the index tip as it gets and (b) the thumb tip 13 mm palmar of the index tip with the
//! thumb's pulp facing the index's. A pulp's facing direction is where its tip moves as the
//! distal joint flexes. Then the pinch is simulated with (a) put into the motion (its closing
//! stages at 3/8, 3/4 and all of the way there, as the fixture's are), to show what a contact
//! that does meet asks of the muscles.

use std::fmt::Write as _;

use manus::anatomy::Model;
use manus::kinematics::{forward, KinematicsData};
use nalgebra::{DMatrix, DVector, Vector3};

type Result<T> = std::result::Result<T, String>;

/// Two pulps' thickness between the tip sites [m]: what the position-only fit reaches.
const PULP_GAP: f64 = 0.013;
/// The DoF the search moves.
const MOVED: [&str; 7] = [
    "mcp2_flexion",
    "pm2_flexion",
    "md2_flexion",
    "cmc_abduction",
    "cmc_flexion",
    "mp_flexion",
    "ip_flexion",
];

/// Tip sites, their pulp directions and distance at a posture.
struct Tips {
    thumb: Vector3<f64>,
    index: Vector3<f64>,
    thumb_pulp: Vector3<f64>,
    index_pulp: Vector3<f64>,
}

struct Geometry<'a> {
    model: &'a Model,
    data: KinematicsData,
    thumb: usize,
    index: usize,
    ip: usize,
    dip: usize,
}

impl Geometry<'_> {
    fn tips(&mut self, q: &[f64]) -> Result<Tips> {
        // The thumb flexes toward negative angles (MyoArm), the index toward positive.
        let mut flexed = q.to_vec();
        flexed[self.ip] -= 1e-4;
        flexed[self.dip] += 1e-4;
        forward(self.model, &mut self.data, &flexed).map_err(|e| e.to_string())?;
        let (ft, fi) = (
            self.data.site_xpos()[self.thumb],
            self.data.site_xpos()[self.index],
        );
        forward(self.model, &mut self.data, q).map_err(|e| e.to_string())?;
        let (thumb, index) = (
            self.data.site_xpos()[self.thumb],
            self.data.site_xpos()[self.index],
        );
        Ok(Tips {
            thumb,
            index,
            thumb_pulp: (ft - thumb).normalize(),
            index_pulp: (fi - index).normalize(),
        })
    }
}

impl Tips {
    fn distance(&self) -> f64 {
        (self.thumb - self.index).norm()
    }
    /// How far each pulp faces the other tip (1: straight at it).
    fn facing(&self) -> (f64, f64) {
        let to_index = (self.index - self.thumb).normalize();
        (
            self.thumb_pulp.dot(&to_index),
            self.index_pulp.dot(&-to_index),
        )
    }
}

/// The least-squares search: residuals of a posture, minimised over `moved` from 60 starts.
fn search(
    g: &mut Geometry<'_>,
    q0: &[f64],
    moved: &[usize],
    residual: &dyn Fn(&Tips) -> Vec<f64>,
) -> Result<(f64, Vec<f64>)> {
    let mut seed = 7u64;
    let mut best = (f64::INFINITY, q0.to_vec());
    for start in 0..60 {
        let mut q = q0.to_vec();
        if start > 0 {
            let drawn = g.model.seeded_posture(&mut seed);
            for &j in moved {
                q[j] = drawn[j];
            }
        }
        // Each residual in mm (positions) or per 0.1 of a unit vector, plus 0.01 per degree
        // away from the fixture's posture, so that of equal fits the nearest is taken.
        let full = |q: &[f64], g: &mut Geometry<'_>| -> Result<Vec<f64>> {
            let mut r = residual(&g.tips(q)?);
            r.extend(moved.iter().map(|&j| 0.01 * (q[j] - q0[j]).to_degrees()));
            Ok(r)
        };
        for _ in 0..150 {
            let r = full(&q, g)?;
            let mut jac = DMatrix::zeros(r.len(), moved.len());
            for (c, &j) in moved.iter().enumerate() {
                let mut qp = q.clone();
                qp[j] += 1e-6;
                let rp = full(&qp, g)?;
                for k in 0..r.len() {
                    jac[(k, c)] = (rp[k] - r[k]) / 1e-6;
                }
            }
            let h = jac.transpose() * &jac + DMatrix::identity(moved.len(), moved.len()) * 1e-3;
            let step = h
                .lu()
                .solve(&(-(jac.transpose() * DVector::from_vec(r))))
                .ok_or("singular step")?;
            for (c, &j) in moved.iter().enumerate() {
                let [lo, hi] = g.model.joint_range()[j];
                q[j] = (q[j] + 0.5 * step[c]).clamp(lo, hi);
            }
        }
        let cost: f64 = full(&q, g)?.iter().map(|x| x * x).sum();
        if cost < best.0 {
            best = (cost, q);
        }
    }
    Ok(best)
}

fn posture_text(model: &Model, q: &[f64], moved: &[usize]) -> String {
    moved
        .iter()
        .map(|&j| format!("{} {:.1}", model.joint_name()[j], q[j].to_degrees()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Writes the section; `pinch_frame` is the fixture's posture with the tips together.
pub fn report(
    model: &Model,
    pinch_frame: &[f64],
    report: &mut String,
    metrics: &mut std::collections::BTreeMap<String, f64>,
) -> Result<()> {
    let site = |n: &str| {
        model
            .site_id(n)
            .map(|s| s.index())
            .ok_or(format!("no site {n}"))
    };
    let joint = |n: &str| {
        model
            .joint_id(n)
            .map(|j| j.index())
            .ok_or(format!("no DoF {n}"))
    };
    let mut g = Geometry {
        model,
        data: KinematicsData::new(model),
        thumb: site("THtip")?,
        index: site("IFtip")?,
        ip: joint("ip_flexion")?,
        dip: joint("md2_flexion")?,
    };
    let moved: Vec<usize> = MOVED.iter().map(|n| joint(n)).collect::<Result<_>>()?;
    let at = g.tips(pinch_frame)?;
    let (thumb_facing, index_facing) = at.facing();
    let meets = if at.distance() > 2.0 * PULP_GAP {
        "so its 5 N contact acts at a distance, along the line between the tips"
    } else {
        "about two pulps apart: the tips meet"
    };
    metrics.insert("pinch_tip_distance_mm".into(), at.distance() * 1e3);

    let (_, near) = search(&mut g, pinch_frame, &moved, &|t| vec![t.distance() / 1e-3])?;
    let near_tips = g.tips(&near)?;
    let (_, facing) = search(&mut g, pinch_frame, &moved, &|t| {
        let e = (t.thumb - (t.index + t.index_pulp * PULP_GAP)) / 1e-3;
        let o = (t.thumb_pulp + t.index_pulp) * 10.0;
        vec![e.x, e.y, e.z, o.x, o.y, o.z]
    })?;
    let facing_tips = g.tips(&facing)?;
    let miss = (facing_tips.thumb - (facing_tips.index + facing_tips.index_pulp * PULP_GAP)).norm();
    metrics.insert("pinch_pulp_to_pulp_miss_mm".into(), miss * 1e3);

    // (a) put into the pinch: the three closing postures scaled toward it, as the fixture's.
    let mut spec = manus::input::motions::builtin("pinch").ok_or("no built-in pinch")?;
    for (posture, share) in [("pinch_1", 0.375), ("pinch_2", 0.75), ("pinch_3_tips", 1.0)] {
        let angles = spec
            .postures
            .get_mut(posture)
            .ok_or(format!("the pinch has no posture {posture}"))?;
        for (&j, name) in moved.iter().zip(MOVED) {
            let degrees = (share * near[j].to_degrees() * 10.0).round() / 10.0;
            angles.insert(name.to_string(), degrees);
        }
    }
    let t = manus::input::motions::compile(&spec, model).map_err(|e| e.to_string())?;
    let trial = crate::validate::common::simulate(model, &t)?;
    let with_reserves = trial
        .frames
        .iter()
        .filter(|f| f.reserve.iter().any(|r| *r != 0.0))
        .count();
    let at_pinch = trial
        .frames
        .iter()
        .find(|f| f.time >= 1.0 - 1e-9)
        .ok_or("the pinch is shorter than 1 s")?;
    let mut top: Vec<(f64, &str)> = at_pinch
        .activation
        .iter()
        .zip(model.muscle_name())
        .map(|(a, n)| (*a, n.as_str()))
        .collect();
    top.sort_by(|a, b| b.0.total_cmp(&a.0));
    let top: Vec<String> = top[..5.min(top.len())]
        .iter()
        .map(|(a, n)| format!("{n} {a:.2}"))
        .collect();
    let largest = trial
        .frames
        .iter()
        .flat_map(|f| f.activation.iter().copied())
        .fold(0.0, f64::max);

    let _ = writeln!(
        report,
        "### Can the thumb meet the index? (xtask/src/validate/pinch_reach.rs)\n\n\
         The pinch fixture at its pinch frame (t = 1.0 s): the tip sites are {:.1} mm apart; \
         the thumb's pulp faces the index tip by {thumb_facing:.2} and the index's the thumb \
         tip by {index_facing:.2} (1 = straight at it), {meets}.\n\n\
         Searching the index's three flexion DoF and the thumb's four within their ranges: the \
         nearest the tips get is {:.1} mm ({}), the pulps facing the other tip by {:.2} (thumb) \
         and {:.2} (index). Asking for the thumb tip {:.0} mm palmar of the index tip with \
         the two pulps facing, the best posture misses by {:.1} mm (pulps facing {:.2} and \
         {:.2}; {}).\n\n\
         The pinch with the nearest posture put into the motion (its closing stages 3/8, 3/4 \
         and all of the way to it): at 1.0 s the most active muscles are {}; the largest \
         activation over the movement is {largest:.2}, and {with_reserves} of {} frames need \
         reserves.\n",
        at.distance() * 1e3,
        near_tips.distance() * 1e3,
        posture_text(model, &near, &moved),
        near_tips.facing().0,
        near_tips.facing().1,
        PULP_GAP * 1e3,
        miss * 1e3,
        facing_tips.facing().0,
        facing_tips.facing().1,
        posture_text(model, &facing, &moved),
        top.join(", "),
        trial.frames.len(),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_brings_the_tips_nearer_than_the_fixture_and_reports_both_fits() {
        let model = manus::anatomy::default_model();
        let pinch = manus::input::motions::load("pinch", &model, Default::default()).unwrap();
        let frame = pinch.time.iter().position(|&t| t >= 1.0 - 1e-9).unwrap();
        let mut text = String::new();
        let mut metrics = std::collections::BTreeMap::new();
        report(&model, &pinch.q[frame], &mut text, &mut metrics).unwrap();
        let fixture = metrics["pinch_tip_distance_mm"];
        let miss = metrics["pinch_pulp_to_pulp_miss_mm"];
        // The fit starts at the fixture's posture, so it can only come nearer.
        assert!(miss < fixture, "{text}");
        assert!(text.contains("the nearest the tips get is"), "{text}");
        eprintln!("{text}");
    }
}
