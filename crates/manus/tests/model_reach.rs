//! `report::pure_torque_reach` on the default model: facts of single-muscle anatomy, and each
//! "cannot make" proven by a separating direction checked here by arithmetic.

use manus::anatomy::default_model;
use manus::kinematics::KinematicsData;
use manus::optim::{reach, StaticProblem};
use nalgebra::{DMatrix, DVector};

/// At neutral, with the extensor mechanism, every pure torque is within reach of muscles a
/// thousand times stronger; half closed (MCP 55, PIP 65, DIP 40 deg, the open-close movement's
/// second posture) many finger torques are not, pure DIP flexion of fingers 2-4 among them (FDP
/// flexes the PIP and MCP too), each proven by its direction.
#[test]
fn every_unreachable_pure_torque_has_a_separating_direction() {
    let model = default_model();
    let neutral = manus::input::posture::neutral(&model);
    assert_eq!(unreachable_at(&model, &neutral), 0);
    let closing = manus::input::posture::parse_assignments(
        &model,
        "elbow_flexion=90,mcp2_flexion=55,mcp3_flexion=55,mcp4_flexion=55,mcp5_flexion=55,\
         pm2_flexion=65,pm3_flexion=65,pm4_flexion=65,pm5_flexion=65,\
         md2_flexion=40,md3_flexion=40,md4_flexion=40,md5_flexion=40",
    )
    .unwrap();
    assert!(unreachable_at(&model, &closing) > 0);
}

/// The number of pure torques out of reach at `q`, each one's proof checked by arithmetic.
fn unreachable_at(model: &manus::anatomy::Model, q: &[f64]) -> usize {
    let mut data = KinematicsData::new(model);
    manus::kinematics::kinematics_at(model, &mut data, q).unwrap();
    let rows = manus::present::report::pure_torque_reach(model, &data).unwrap();
    assert_eq!(rows.len(), 2 * model.n_dof());
    let get = |dof: &str, sign: f64| {
        rows.iter()
            .find(|r| r.dof == dof && r.sign == sign)
            .unwrap()
            .unreachable
    };
    // PQ crosses pro_sup alone and pronates: pure pronation is within reach.
    assert!(get("pro_sup", 1.0) < 1e-3);
    // FDP, the only DIP flexor, also flexes the PIP and MCP: a pure DIP flexion is out of reach
    // wherever anything is (the half-closed posture).
    let (m, n) = (model.n_dof(), model.n_muscles());
    let r = DMatrix::from_fn(m, n, |j, i| data.moment_arm()[(j, i)]);
    let mut unreachable = 0;
    for row in &rows {
        assert!((0.0..=1.0).contains(&row.unreachable), "{row:?}");
        // (The report's threshold: the projection resolves 1e-5 of the unit torque.)
        if row.unreachable <= 1e-3 {
            continue;
        }
        unreachable += 1;
        // The unit torque the report used (1 mN m), and the separating direction: recompute
        // its margin with every muscle 1000 times stronger, by arithmetic.
        let j = model.joint_id(&row.dof).unwrap().index();
        let mut tau = DVector::zeros(m);
        tau[j] = row.sign * 1e-3;
        let p = StaticProblem::paper(
            r.clone(),
            tau.clone(),
            DVector::from_column_slice(model.muscle_f_max()),
        )
        .unwrap();
        let w = reach(&p).unwrap().direction_unbounded;
        let best: f64 = (0..n)
            .map(|i| (1e3 * model.muscle_f_max()[i] * w.dot(&r.column(i))).max(0.0))
            .sum();
        let margin = (w.dot(&tau) - best) / w.norm();
        assert!(
            (margin / 1e-3 - row.unreachable).abs() < 1e-9,
            "{row:?}: margin {margin:e}"
        );
    }
    if unreachable > 0 {
        // (The little finger's is nearly reachable there: 0.05 of it out of reach.)
        for finger in 2..=4 {
            assert!(
                get(&format!("md{finger}_flexion"), 1.0) > 0.5,
                "finger {finger}"
            );
        }
    }
    // The count is printed for the record (fixtures/models/README.md), not fixed.
    eprintln!("{unreachable} of {} pure torques out of reach", rows.len());
    unreachable
}
