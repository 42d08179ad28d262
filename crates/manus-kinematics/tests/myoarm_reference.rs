//! MyoArm imported from MJCF reproduces MuJoCo's musculotendon lengths and moment arms
//! (fixtures/reference/, made by tools/fixtures/myoarm_reference.py with MuJoCo 4.0.1) within
//! 0.1 mm, for every muscle x DoF at the neutral posture, in the 24 single-DoF sweeps, and at
//! 50 seeded random postures.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use manus_anatomy::mjcf::{import_file, MjcfOptions};
use manus_anatomy::{compile, Model};
use manus_kinematics::{forward, muscle_paths, KinematicsData};

/// The tolerance asked of the import; the reference CSVs carry 1e-9 m, so this is all model
/// error.
const TOLERANCE_M: f64 = 1e-4;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn csv(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(repo().join("fixtures/reference").join(name)).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s}"))
}

struct Harness {
    model: Model,
    data: KinematicsData,
    dofs: Vec<String>,
    worst: f64,
    worst_at: String,
    checked: usize,
}

impl Harness {
    fn new() -> Self {
        let (header, _) = csv("myoarm_neutral.csv");
        let dofs: Vec<String> = header[2..].to_vec();
        let options = MjcfOptions {
            keep_joints: Some(dofs.clone()),
            ..MjcfOptions::default()
        };
        let import = import_file(
            &repo().join("fixtures/mjcf/myoarm/myoarm_manus.xml"),
            &options,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let model = compile(&import.spec).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(model.n_dof(), 24);
        let data = KinematicsData::new(&model);
        Harness {
            model,
            data,
            dofs,
            worst: 0.0,
            worst_at: String::new(),
            checked: 0,
        }
    }

    /// Sets the 24 DoF by name (others are not in the model: locked at neutral on import).
    fn set(&mut self, q: &HashMap<&str, f64>) {
        let mut posture = vec![0.0; self.model.n_dof()];
        for j in self.model.joint_ids() {
            let name = self.model.joint_name()[j.index()].as_str();
            let [lo, hi] = self.model.joint_range()[j.index()];
            posture[j.index()] = q.get(name).copied().unwrap_or(0.0f64.clamp(lo, hi));
        }
        forward(&self.model, &mut self.data, &posture).unwrap();
        muscle_paths(&self.model, &mut self.data);
    }

    fn check(&mut self, what: &str, muscle: &str, dof: Option<&str>, expected: f64) {
        let m = self
            .model
            .muscle_id(muscle)
            .unwrap_or_else(|| panic!("muscle {muscle} not imported"))
            .index();
        let got = match dof {
            None => self.data.muscle_length()[m],
            Some(d) => {
                let j = self.model.joint_id(d).unwrap().index();
                self.data.moment_arm()[(j, m)]
            }
        };
        let err = (got - expected).abs();
        if err > self.worst {
            self.worst = err;
            self.worst_at = format!("{what}: {muscle} {dof:?}: manus {got} vs MuJoCo {expected}");
        }
        self.checked += 1;
    }

    fn finish(&self, what: &str) {
        eprintln!(
            "{what}: {} values, worst |manus - MuJoCo| = {:.3e} m ({})",
            self.checked, self.worst, self.worst_at
        );
        assert!(self.worst < TOLERANCE_M, "{what}: {}", self.worst_at);
    }
}

#[test]
fn neutral_posture_matches_mujoco() {
    let mut h = Harness::new();
    h.set(&HashMap::new());
    let (header, rows) = csv("myoarm_neutral.csv");
    for row in &rows {
        h.check("neutral", &row[0], None, num(&row[1]));
        for (k, dof) in header[2..].iter().enumerate() {
            h.check("neutral", &row[0], Some(dof), num(&row[2 + k]));
        }
    }
    assert_eq!(h.checked, rows.len() * 25);
    h.finish("neutral");
}

#[test]
fn single_dof_sweeps_match_mujoco() {
    let mut h = Harness::new();
    let (_, rows) = csv("myoarm_sweeps.csv");
    let mut last: Option<(String, String)> = None;
    for row in &rows {
        let key = (row[0].clone(), row[1].clone());
        if last.as_ref() != Some(&key) {
            h.set(&HashMap::from([(row[0].as_str(), num(&row[1]))]));
            last = Some(key);
        }
        h.check("sweep", &row[2], None, num(&row[3]));
        h.check("sweep", &row[2], Some(&row[0]), num(&row[4]));
    }
    assert_eq!(h.checked, rows.len() * 2);
    assert_eq!(rows.len(), 24 * 9 * 48);
    h.finish("sweeps");
}

#[test]
fn random_postures_match_mujoco() {
    let mut h = Harness::new();
    let (pheader, postures) = csv("myoarm_random_postures.csv");
    let (header, rows) = csv("myoarm_random.csv");
    assert_eq!(postures.len(), 50);
    let dofs = h.dofs.clone();
    for row in &rows {
        let p: usize = row[0].parse().unwrap();
        if row[1] == rows[0][1] {
            let q: HashMap<&str, f64> = pheader[1..]
                .iter()
                .zip(&postures[p][1..])
                .map(|(d, v)| (d.as_str(), num(v)))
                .collect();
            h.set(&q);
        }
        h.check("random", &row[1], None, num(&row[2]));
        for (k, dof) in header[3..].iter().enumerate() {
            assert_eq!(dof, &dofs[k]);
            h.check("random", &row[1], Some(dof), num(&row[3 + k]));
        }
    }
    h.finish("random postures");
}

/// Analytic moment arms of imported MyoArm equal central differences of its lengths within
/// 1e-7 m at seeded random postures, except across a wrap switch (one-sided differences that
/// disagree, counted and required to be rare).
#[test]
fn myoarm_moment_arms_equal_central_differences() {
    let mut h = Harness::new();
    let (model, data) = (&h.model, &mut h.data);
    let mut seed = 0x6d796f61u64;
    let mut uniform = |lo: f64, hi: f64| {
        // splitmix64
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let lengths = |data: &mut KinematicsData, q: &[f64]| {
        forward(model, data, q).unwrap();
        muscle_paths(model, data);
        data.muscle_length().to_vec()
    };
    let h_step = 1e-6;
    let (mut compared, mut skipped, mut worst) = (0, 0, 0.0f64);
    for _ in 0..10 {
        let q: Vec<f64> = model
            .joint_range()
            .iter()
            .map(|[lo, hi]| uniform(*lo, *hi))
            .collect();
        let l0 = lengths(data, &q);
        let r = data.moment_arm().clone();
        for j in 0..model.n_dof() {
            let mut qp = q.clone();
            qp[j] += h_step;
            let lp = lengths(data, &qp);
            qp[j] = q[j] - h_step;
            let lm = lengths(data, &qp);
            for m in 0..model.n_muscles() {
                let (fwd, bwd) = ((lp[m] - l0[m]) / h_step, (l0[m] - lm[m]) / h_step);
                if (fwd - bwd).abs() > 1e-5 {
                    skipped += 1;
                    continue;
                }
                let err = (r[(j, m)] + 0.5 * (fwd + bwd)).abs();
                worst = worst.max(err);
                assert!(
                    err < 1e-7,
                    "dof {j} muscle {}: {err}",
                    model.muscle_name()[m]
                );
                compared += 1;
            }
        }
    }
    eprintln!(
        "MyoArm FD: {compared} compared, {skipped} skipped at wrap switches, worst {worst:.2e} m"
    );
    assert!(skipped * 100 <= compared, "{skipped} skipped of {compared}");
}

/// Locking a joint at a value on import is the same as setting it there; importing a subtree
/// (root = humerus) keeps the lengths and moment arms of the muscles inside it.
#[test]
fn locking_and_subtree_import_preserve_geometry() {
    let path = repo().join("fixtures/mjcf/myoarm/myoarm_manus.xml");
    let full = compile(&import_file(&path, &MjcfOptions::default()).unwrap().spec).unwrap();
    let locks = vec![
        ("shoulder_elv".to_string(), 0.7),
        ("elv_angle".to_string(), -0.4),
        ("elbow_flexion".to_string(), 1.1),
    ];
    let locked_spec = import_file(
        &path,
        &MjcfOptions {
            lock: locks.clone(),
            ..MjcfOptions::default()
        },
    )
    .unwrap()
    .spec;
    let locked = compile(&locked_spec).unwrap();
    let sub = compile(
        &import_file(
            &path,
            &MjcfOptions {
                root: Some("humerus".into()),
                lock: vec![("elbow_flexion".into(), 1.1)],
                ..MjcfOptions::default()
            },
        )
        .unwrap()
        .spec,
    )
    .unwrap();
    assert_eq!(locked.n_dof(), full.n_dof() - 3);

    let posture = |model: &Model, values: &HashMap<&str, f64>| -> Vec<f64> {
        model
            .joint_ids()
            .map(|j| {
                let name = model.joint_name()[j.index()].as_str();
                let [lo, hi] = model.joint_range()[j.index()];
                values.get(name).copied().unwrap_or(0.0f64.clamp(lo, hi))
            })
            .collect()
    };
    let mut values: HashMap<&str, f64> = locks.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    values.insert("flexion", 0.3);
    values.insert("mcp2_flexion", 0.9);
    let eval = |model: &Model| {
        let mut data = KinematicsData::new(model);
        forward(model, &mut data, &posture(model, &values)).unwrap();
        muscle_paths(model, &mut data);
        data
    };
    let (a, b, c) = (eval(&full), eval(&locked), eval(&sub));
    let mut compared = 0;
    for m in full.muscle_ids() {
        let name = &full.muscle_name()[m.index()];
        let lb = b.muscle_length()[locked.muscle_id(name).unwrap().index()];
        assert!((a.muscle_length()[m.index()] - lb).abs() < 1e-12, "{name}");
        for j in locked.joint_ids() {
            let jf = full.joint_id(&locked.joint_name()[j.index()]).unwrap();
            let mb = locked.muscle_id(name).unwrap();
            assert!(
                (a.moment_arm()[(jf.index(), m.index())] - b.moment_arm()[(j.index(), mb.index())])
                    .abs()
                    < 1e-12
            );
        }
        if let Some(ms) = sub.muscle_id(name) {
            assert!(
                (a.muscle_length()[m.index()] - c.muscle_length()[ms.index()]).abs() < 1e-12,
                "{name}"
            );
            compared += 1;
        }
    }
    // The subtree keeps the 45 muscles whose paths lie from the humerus down (of MyoArm's 63;
    // those starting on the thorax, clavicle or scapula are dropped with a warning).
    eprintln!("subtree import: {compared} muscles compared");
    assert_eq!(compared, 45);
}

/// Imported MyoArm's inverse dynamics equals MuJoCo's `mj_inverse` on a dynamic trajectory
/// (fixtures/reference/myoarm_inverse.csv, tools/fixtures/myoarm_inverse.py: all 24 DoF
/// moving, joint damping, springs and constraints off there) within 1e-6 of each frame's largest
/// torque, on every DoF: bodies without <inertial> get MuJoCo's geom-derived mass and inertia,
/// and the joints' armature is in the torque.
#[test]
fn myoarm_inverse_dynamics_matches_mj_inverse() {
    use manus_kinematics::{inverse_dynamics, DynamicsData};
    let mut h = Harness::new();
    let (header, rows) = csv("myoarm_inverse.csv");
    let col = |prefix: &str, dof: &str| {
        header
            .iter()
            .position(|c| *c == format!("{prefix}_{dof}"))
            .unwrap_or_else(|| panic!("no column {prefix}_{dof}"))
    };
    let names: Vec<String> = h.model.joint_name().to_vec();
    let mut dy = DynamicsData::new(&h.model);
    let gravity = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    let mut worst = (0.0f64, String::new());
    for row in &rows {
        let get = |p: &str| -> Vec<f64> { names.iter().map(|n| num(&row[col(p, n)])).collect() };
        let (q, qd, qdd, tau) = (get("q"), get("qd"), get("qdd"), get("tau"));
        forward(&h.model, &mut h.data, &q).unwrap();
        inverse_dynamics(&h.model, &h.data, &mut dy, &qd, &qdd, &gravity, &[]).unwrap();
        let scale = tau.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (j, n) in names.iter().enumerate() {
            let err = (dy.torque()[j] - tau[j]).abs() / scale;
            if err > worst.0 {
                worst = (
                    err,
                    format!(
                        "frame {}, {n}: manus {} vs MuJoCo {}",
                        row[0],
                        dy.torque()[j],
                        tau[j]
                    ),
                );
            }
        }
    }
    eprintln!(
        "MyoArm inverse dynamics vs mj_inverse: worst {:.2e} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-6, "{}", worst.1);
}
