//! `cargo xtask osim-reference DIR`: hand38 exported as OpenSim (`DIR/hand38.osim`, with its
//! name map) and manus's own numbers for OpenSim to be checked against
//! (`DIR/reference.json`), which `tools/peers/check_export.py DIR` compares with what OpenSim
//! 4.6 computes on the exported file:
//! - 30 seeded postures (uniform in each DoF's range): per branch (= OpenSim muscle) its length,
//!   its moment arms -dL_k/dq (central differences of the analytic length, h = 1e-6 rad: error
//!   below 1e-11 m) and whether any of its wraps is active; the passive joint moments there at
//!   0.3 rad/s on every DoF (the joints' own elements, and the passive bands' part apart);
//! - open-close (no external loads): q, qd, qdd and manus's inverse-dynamics torques per frame;
//! - each muscle's parameters, f_max split by the slips' shares.

use std::path::Path;

use manus::anatomy::PathNode;
use manus::input::motions::{self, TableOptions};
use manus::kinematics::wrap::{wrap_segment, WrapShape};
use manus::kinematics::{forward, kinematics_at, KinematicsData};

/// Whether any wrap of branch `k` is active at the posture `data` holds.
fn wrapping(
    model: &manus::anatomy::Model,
    data: &KinematicsData,
    k: manus::anatomy::BranchId,
) -> bool {
    let path = model.branch_path(k);
    let site = data.site_xpos();
    if !model.branch_wraps(k).is_empty() {
        // OpenSim's rules: wrapping where the path has more points than active sites.
        let q = data.q();
        let active = path
            .iter()
            .filter(|n| match n {
                PathNode::Conditional {
                    joint,
                    range: [lo, hi],
                    ..
                } => q[joint.index()] >= *lo && q[joint.index()] <= *hi,
                _ => true,
            })
            .count();
        return data.branch_points(k).len() > active;
    }
    path.iter().enumerate().any(|(i, node)| {
        let PathNode::Wrap { surface, side } = node else {
            return false;
        };
        let (Some(PathNode::Site(a)), Some(PathNode::Site(b))) =
            (path.get(i.wrapping_sub(1)), path.get(i + 1))
        else {
            return false;
        };
        let w = surface.index();
        let (radius, shape) = match model.surface_shape()[w] {
            manus::anatomy::Shape::Sphere { radius } => (radius, WrapShape::Sphere),
            manus::anatomy::Shape::Cylinder { radius, .. } => (radius, WrapShape::Cylinder),
            manus::anatomy::Shape::Ellipsoid { .. } => return false,
        };
        let side = side.map(|s| site[s.index()]);
        wrap_segment(
            &site[a.index()],
            &site[b.index()],
            &data.surface_xpos()[w],
            &data.surface_xrot()[w],
            radius,
            shape,
            side.as_ref(),
        )
        .is_some()
    })
}

pub fn run(args: &[String]) -> Result<(), String> {
    let dir = Path::new(
        args.first()
            .ok_or("usage: cargo xtask osim-reference DIR")?,
    );
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let model = manus::anatomy::default_model();
    let export = manus::present::osim::export(&model).map_err(|e| e.to_string())?;
    let write = |name: &str, text: &str| {
        std::fs::write(dir.join(name), text).map_err(|e| format!("{name}: {e}"))
    };
    write("hand38.osim", &export.xml)?;
    write("hand38.names.csv", &export.names_csv())?;

    let mut data = KinematicsData::new(&model);
    let lengths = |data: &mut KinematicsData, q: &[f64]| -> Result<Vec<f64>, String> {
        kinematics_at(&model, data, q).map_err(|e| e.to_string())?;
        Ok(data.branch_length().to_vec())
    };
    let mut seed = 0x5eed_u64;
    let mut postures = Vec::new();
    for _ in 0..30 {
        let q = model.seeded_posture(&mut seed);
        let length = lengths(&mut data, &q)?;
        let wraps: Vec<bool> = model
            .branch_ids()
            .map(|k| wrapping(&model, &data, k))
            .collect();
        // arm[dof][branch] = -dL/dq by central differences.
        let h = 1e-6;
        let mut arm = Vec::new();
        for j in 0..model.n_dof() {
            let (mut up, mut down) = (q.clone(), q.clone());
            up[j] += h;
            down[j] -= h;
            let (lu, ld) = (lengths(&mut data, &up)?, lengths(&mut data, &down)?);
            arm.push(
                lu.iter()
                    .zip(&ld)
                    .map(|(a, b)| -(a - b) / (2.0 * h))
                    .collect::<Vec<f64>>(),
            );
        }
        // Passive moments at q, with a joint speed of 0.3 rad/s on every DoF (damping counts).
        let qd = vec![0.3; model.n_dof()];
        let mut passive = vec![0.0; model.n_dof()];
        // What the file's ExpressionBasedCoordinateForces hold: the joints' own elements; the
        // passive bands' moments (the file's Ligaments) are the rest of the passive moment.
        manus::kinematics::passive::joint_element_torques(&model, &q, &qd, &mut passive);
        let mut all = vec![0.0; model.n_dof()];
        manus::kinematics::passive_torques(&model, &q, &qd, &mut all);
        let bands: Vec<f64> = all.iter().zip(&passive).map(|(a, j)| a - j).collect();
        postures.push(serde_json::json!({"q": q, "length": length, "arm": arm, "wrapping": wraps, "qd": qd, "passive": passive, "bands": bands}));
    }

    let t =
        motions::load("open-close", &model, TableOptions::default()).map_err(|e| e.to_string())?;
    let g = nalgebra::Vector3::from(manus::kinematics::DEFAULT_GRAVITY);
    let torque = manus::sim::simulate::joint_torques(&model, &t, &g).map_err(|e| e.to_string())?;
    let muscles: Vec<serde_json::Value> = export
        .names
        .iter()
        .map(|(osim, manus_name, slip, share)| {
            let m = model.muscle_id(manus_name).map(|m| m.index()).unwrap_or(0);
            serde_json::json!({
                "osim": osim, "manus": manus_name, "slip": slip, "share": share,
                "f_max": model.muscle_f_max()[m] * share,
                "optimal_fiber_length": model.muscle_optimal_fiber_length()[m],
                "tendon_slack_length": model.muscle_tendon_slack_length()[m],
                "pennation": model.muscle_pennation()[m],
            })
        })
        .collect();
    let reference = serde_json::json!({
        "dofs": model.joint_name(),
        "branches": export.names.iter().map(|n| n.0.clone()).collect::<Vec<_>>(),
        "postures": postures,
        "id": {"q": t.q, "qd": t.qd, "qdd": t.qdd, "torque": torque, "gravity": manus::kinematics::DEFAULT_GRAVITY},
        "muscles": muscles,
        "notes": export.notes,
    });
    write("reference.json", &reference.to_string())?;

    // OpenSim's own models imported (fixtures/opensim/): manus's numbers on them, for OpenSim
    // to compute on the original files.
    let fixture = |name: &str| {
        let file =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/opensim/{name}.osim"));
        std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))
    };
    imported_reference(dir, "arm26", &fixture("arm26")?, &mut seed)?;
    // arm26 with two MovingPathPoints (tools/fixtures/moving_points.py wrote it with OpenSim).
    imported_reference(dir, "arm26_moving", &fixture("arm26_moving")?, &mut seed)?;
    // hand38's own export read back by manus: its wraps are then OpenSim's (quadrants, the
    // rules of `manus_kinematics::osim_wrap`), so every path must be OpenSim's on the file.
    imported_reference(dir, "hand38", &export.xml, &mut seed)?;
    // The wrist model's 28 bodies are all massless (its inverse dynamics is 0 = 0): the copy
    // checked gives each an assumed mass, centre of mass and inertia, so that the coupled
    // coordinates' dynamics is tested too. Paths are the file's.
    imported_reference(
        dir,
        "wrist_with_mass",
        &with_masses(&fixture("wrist")?),
        &mut seed,
    )?;
    // OpenSim's far-side sphere arc (tools/fixtures/far_side_sphere.py wrote the file): manus's
    // length at q = 0, which check_export.py sets beside OpenSim's.
    let far = manus::anatomy::osim::import_str(
        &fixture("far_side_sphere")?,
        Path::new("far_side_sphere.osim"),
    )
    .map_err(|e| e.to_string())?;
    let far = manus::anatomy::compile(&far.spec).map_err(|e| e.to_string())?;
    let mut fd = KinematicsData::new(&far);
    kinematics_at(&far, &mut fd, &vec![0.0; far.n_dof()]).map_err(|e| e.to_string())?;
    write(
        "far_side_sphere.json",
        &serde_json::json!({"length": fd.muscle_length()[0]}).to_string(),
    )?;
    // The wrist model exported again by manus (couplers, angle functions, conditional points
    // written by `manus::present::osim::export`): check_export.py loads it in OpenSim and compares it
    // with the original file.
    let wrist = manus::anatomy::osim::import_str(&fixture("wrist")?, Path::new("wrist.osim"))
        .map_err(|e| e.to_string())?;
    let wrist = manus::anatomy::compile(&wrist.spec).map_err(|e| e.to_string())?;
    let again = manus::present::osim::export(&wrist).map_err(|e| e.to_string())?;
    write("wrist_exported.osim", &again.xml)?;
    println!(
        "wrote {}/hand38.osim, hand38.names.csv, reference.json, arm26.osim, arm26.json, arm26_moving.osim, arm26_moving.json, hand38.json, wrist_with_mass.osim, wrist_with_mass.json, wrist_exported.osim, far_side_sphere.json",
        dir.display()
    );
    Ok(())
}

/// `xml` (an OpenSim model whose bodies are all massless) with body k given mass
/// 0.05 + 0.01 k kg, a centre of mass off the origin and a full inertia tensor (assumed test
/// numbers, not anatomy).
fn with_masses(xml: &str) -> String {
    let mut out = String::with_capacity(xml.len());
    let mut k = 0;
    let mut rest = xml;
    while let Some(at) = rest.find("<mass>0</mass>") {
        out.push_str(&rest[..at]);
        out.push_str(&format!("<mass>{}</mass>", 0.05 + 0.01 * k as f64));
        rest = &rest[at + "<mass>0</mass>".len()..];
        for (empty, full) in [
            (
                "<mass_center>0 0 0</mass_center>",
                format!(
                    "<mass_center>0.004 {} 0.002</mass_center>",
                    -0.003 * (k % 4) as f64
                ),
            ),
            (
                "<inertia>0 0 0 0 0 0</inertia>",
                "<inertia>2e-05 3e-05 2.5e-05 1e-06 -1e-06 5e-07</inertia>".to_string(),
            ),
        ] {
            if let Some(i) = rest.find(empty) {
                out.push_str(&rest[..i]);
                out.push_str(&full);
                rest = &rest[i + empty.len()..];
            }
        }
        k += 1;
    }
    out.push_str(rest);
    out
}

/// An OpenSim model `xml` imported: at 20 seeded postures, every muscle's length, moment
/// arms (manus's analytic R) and whether a wrap is active; a 40-frame trajectory (each DoF on a
/// sinusoid within its range, analytic qd and qdd) with manus's inverse-dynamics torques; and
/// each coupled joint with its driver. Writes DIR/NAME.osim (the file) and DIR/NAME.json.
fn imported_reference(dir: &Path, name: &str, xml: &str, seed: &mut u64) -> Result<(), String> {
    let file = dir.join(format!("{name}.osim"));
    std::fs::write(&file, xml).map_err(|e| format!("{}: {e}", file.display()))?;
    let import = manus::anatomy::osim::import_file(&file).map_err(|e| e.to_string())?;
    let m = manus::anatomy::compile(&import.spec).map_err(|e| e.to_string())?;
    let g = nalgebra::Vector3::from(manus::kinematics::DEFAULT_GRAVITY);
    let mut data = KinematicsData::new(&m);
    let mut postures = Vec::new();
    for _ in 0..20 {
        let q = m.seeded_posture(seed);
        kinematics_at(&m, &mut data, &q).map_err(|e| e.to_string())?;
        let length = data.muscle_length().to_vec();
        let r = data.moment_arm();
        let arm_rows: Vec<Vec<f64>> = (0..m.n_dof())
            .map(|j| (0..m.n_muscles()).map(|k| r[(j, k)]).collect())
            .collect();
        let wraps: Vec<bool> = m.branch_ids().map(|k| wrapping(&m, &data, k)).collect();
        postures.push(
            serde_json::json!({"q": q, "length": length, "arm": arm_rows, "wrapping": wraps}),
        );
    }
    let (mut tq, mut tqd, mut tqdd, mut ttau) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut dy = manus::kinematics::DynamicsData::new(&m);
    for k in 0..40 {
        let t = k as f64 * 0.05;
        let (mut q, mut qd, mut qdd) = (Vec::new(), Vec::new(), Vec::new());
        for (j, [lo, hi]) in m.joint_range().iter().enumerate() {
            let (c, a, w) = (0.5 * (lo + hi), 0.3 * (hi - lo), 2.0 + 1.5 * j as f64);
            q.push(c + a * (w * t).sin());
            qd.push(a * w * (w * t).cos());
            qdd.push(-a * w * w * (w * t).sin());
        }
        forward(&m, &mut data, &q).map_err(|e| e.to_string())?;
        manus::kinematics::inverse_dynamics(&m, &data, &mut dy, &qd, &qdd, &g, &[])
            .map_err(|e| e.to_string())?;
        ttau.push(dy.torque().to_vec());
        tq.push(q);
        tqd.push(qd);
        tqdd.push(qdd);
    }
    let coupled: Vec<serde_json::Value> = m
        .coupled_ids()
        .map(|c| {
            serde_json::json!({
                "name": m.coupled_name()[c.index()],
                "driver": m.joint_name()[m.coupled_driver()[c.index()].index()],
            })
        })
        .collect();
    let reference = serde_json::json!({
        "dofs": m.joint_name(),
        "coupled": coupled,
        "branches": m.muscle_name(),
        "postures": postures,
        "id": {"q": tq, "qd": tqd, "qdd": tqdd, "torque": ttau, "gravity": manus::kinematics::DEFAULT_GRAVITY},
        "warnings": import.warnings,
    });
    std::fs::write(dir.join(format!("{name}.json")), reference.to_string())
        .map_err(|e| format!("{name}.json: {e}"))
}
