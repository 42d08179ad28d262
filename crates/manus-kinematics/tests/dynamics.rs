//! Inverse dynamics against closed forms and identities.

mod support;

use manus_anatomy::{compile, AnatomySpec, BodySpec, Inertial, JointSpec, Model};
use manus_kinematics::{
    dynamics::energy, forward, inverse_dynamics, site_jacobian, DynamicsData, ExternalLoad,
    KinematicsData, LoadFrame,
};
use nalgebra::{DMatrix, Vector3};
use proptest::prelude::*;
use support::{point_velocity, random_model, random_posture, Rng};

/// Torques of `model` at (q, qd, qdd) under `gravity` with `loads`.
fn torques(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: Vector3<f64>,
    loads: &[ExternalLoad],
) -> Vec<f64> {
    let mut kin = KinematicsData::new(model);
    let mut dy = DynamicsData::new(model);
    forward(model, &mut kin, q).unwrap();
    inverse_dynamics(model, &kin, &mut dy, qd, qdd, &gravity, loads).unwrap();
    dy.torque().to_vec()
}

fn body(name: &str, parent: Option<&str>, pos: [f64; 3], inertial: Option<Inertial>) -> BodySpec {
    BodySpec {
        name: name.into(),
        parent: parent.map(Into::into),
        pos,
        quat: [1.0, 0.0, 0.0, 0.0],
        inertial,
    }
}

fn hinge(name: &str, body: &str, axis: [f64; 3]) -> JointSpec {
    JointSpec {
        name: name.into(),
        body: body.into(),
        axis,
        pos: [0.0; 3],
        range: [-3.0, 3.0],
        damping: None,
        armature: None,
        reference: None,
        passive: None,
        function: None,
        stop: None,
        settle: None,
    }
}

/// The planar two-link finger test model's spec.
fn two_link_spec() -> AnatomySpec {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/models/test/two_link_finger.ron");
    manus_anatomy::parse(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn spec(bodies: Vec<BodySpec>, joints: Vec<JointSpec>) -> AnatomySpec {
    AnatomySpec {
        operations: Vec::new(),
        coupled_joints: Vec::new(),
        passive_bands: Vec::new(),
        name: "dynamics_test".into(),
        description: String::new(),
        bodies,
        joints,
        sites: vec![],
        surfaces: vec![],
        muscles: vec![],
    }
}

#[test]
fn single_pendulum_matches_its_closed_form() {
    // Mass m at distance l below a hinge about x, own inertia ixx about its centre:
    // tau = (ixx + m l^2) qdd + m g l sin(q) (+ nothing from qd: one DoF has no Coriolis term).
    let (m, l, ixx, g) = (0.8, 0.3, 2e-3, 9.81);
    let model = compile(&spec(
        vec![
            body("ground", None, [0.0; 3], None),
            body(
                "bob",
                Some("ground"),
                [0.0; 3],
                Some(Inertial::Principal {
                    mass: m,
                    com: [0.0, 0.0, -l],
                    moments: [ixx, ixx, 1e-4],
                    orientation: [1.0, 0.0, 0.0, 0.0],
                }),
            ),
        ],
        vec![hinge("swing", "bob", [1.0, 0.0, 0.0])],
    ))
    .unwrap();
    for (q, qd, qdd) in [(0.0, 0.0, 0.0), (0.7, 1.3, -2.0), (-2.1, -0.4, 5.0)] {
        let tau = torques(&model, &[q], &[qd], &[qdd], Vector3::new(0.0, 0.0, -g), &[])[0];
        let expected = (ixx + m * l * l) * qdd + m * g * l * f64::sin(q);
        assert!((tau - expected).abs() < 1e-12, "q {q}: {tau} vs {expected}");
    }
}

#[test]
fn planar_two_link_finger_matches_its_closed_form() {
    // The two-link finger fixture without damping, gravity along -y in its plane.
    let mut s = two_link_spec();
    for j in &mut s.joints {
        j.damping = None;
    }
    let model = compile(&s).unwrap();
    let (m1, c1, i1) = (0.010, 0.0225, 1.85e-6);
    let (m2, c2, i2) = (0.006, 0.015, 5.2e-7);
    let (l1, g) = (0.045, 9.81);
    let mut rng = Rng::new(3);
    for _ in 0..20 {
        let [q1, q2, v1, v2, a1, a2] = [0; 6].map(|_| rng.uniform(-2.0, 2.0));
        let tau = torques(
            &model,
            &[q1, q2],
            &[v1, v2],
            &[a1, a2],
            Vector3::new(0.0, -g, 0.0),
            &[],
        );
        let c = q2.cos();
        let h = m2 * l1 * c2 * q2.sin();
        let m11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * c);
        let m12 = i2 + m2 * (c2 * c2 + l1 * c2 * c);
        let m22 = i2 + m2 * c2 * c2;
        let g1 = (m1 * c1 + m2 * l1) * g * q1.cos() + m2 * c2 * g * (q1 + q2).cos();
        let g2 = m2 * c2 * g * (q1 + q2).cos();
        let t1 = m11 * a1 + m12 * a2 - h * (2.0 * v1 * v2 + v2 * v2) + g1;
        let t2 = m12 * a1 + m22 * a2 + h * v1 * v1 + g2;
        assert!(
            (tau[0] - t1).abs() < 1e-12 && (tau[1] - t2).abs() < 1e-12,
            "{tau:?} vs [{t1}, {t2}]"
        );
    }
}

#[test]
fn damping_adds_d_times_velocity() {
    let model = compile(&two_link_spec()).unwrap();
    let q = [0.3, 0.4];
    let zero = Vector3::zeros();
    let a = torques(&model, &q, &[0.0, 0.0], &[0.0, 0.0], zero, &[]);
    let b = torques(&model, &q, &[2.0, 0.0], &[0.0, 0.0], zero, &[]);
    let mut s = two_link_spec();
    s.joints[0].damping = None;
    let undamped = compile(&s).unwrap();
    let c = torques(&undamped, &q, &[2.0, 0.0], &[0.0, 0.0], zero, &[]);
    assert_eq!(a, [0.0, 0.0]);
    // The fixture's damping is 0.001 N m s/rad.
    assert!((b[0] - c[0] - 0.002).abs() < 1e-15);
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x64796e),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// At rest the torques are the gravity torques from centre-of-mass Jacobians:
    /// tau_j = -sum_b m_b g . dc_b/dq_j (s_j x (c_b - p_j) for the bodies joint j moves, plus
    /// f' s_c x (c_b - p_c) for those a coupled joint it drives moves).
    #[test]
    fn static_torques_equal_gravity_through_com_jacobians(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut rng = Rng::new(seed);
        let q = random_posture(&model, &mut rng);
        let gravity = Vector3::new(rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0), -9.81);
        let zero = vec![0.0; model.n_dof()];
        let tau = torques(&model, &q, &zero, &zero, gravity, &[]);
        let mut kin = KinematicsData::new(&model);
        forward(&model, &mut kin, &q).unwrap();
        for j in model.joint_ids() {
            let mut expected = 0.0;
            for b in model.body_ids() {
                let c = kin.body_xpos()[b.index()] + kin.body_xrot()[b.index()] * model.body_com()[b.index()];
                expected -= model.body_mass()[b.index()] * gravity.dot(&point_velocity(&model, &kin, j, b, &c));
            }
            prop_assert!((tau[j.index()] - expected).abs() < 1e-12, "{} vs {expected}", tau[j.index()]);
        }
    }

    /// Power: tau . qd = d/dt (kinetic + potential) along a smooth trajectory
    /// q(t) = q0 + A sin(w t + phi), by central differences of the energy (step 1e-5 s: error
    /// O(h^2 E''') ~ 1e-10 of the power).
    #[test]
    fn torque_power_equals_the_rate_of_energy(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut rng = Rng::new(seed ^ 0xe);
        let n = model.n_dof();
        let q0 = random_posture(&model, &mut rng);
        let amp: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let w: Vec<f64> = (0..n).map(|_| rng.uniform(0.5, 4.0)).collect();
        let phi: Vec<f64> = (0..n).map(|_| rng.uniform(0.0, 6.0)).collect();
        let gravity = Vector3::new(0.0, 0.0, -9.81);
        let state = |t: f64| {
            let q: Vec<f64> = (0..n).map(|i| q0[i] + amp[i] * (w[i] * t + phi[i]).sin()).collect();
            let qd: Vec<f64> = (0..n).map(|i| amp[i] * w[i] * (w[i] * t + phi[i]).cos()).collect();
            let qdd: Vec<f64> = (0..n).map(|i| -amp[i] * w[i] * w[i] * (w[i] * t + phi[i]).sin()).collect();
            (q, qd, qdd)
        };
        let mut kin = KinematicsData::new(&model);
        let mut dy = DynamicsData::new(&model);
        let mut total_energy = |t: f64| {
            let (q, qd, qdd) = state(t);
            forward(&model, &mut kin, &q).unwrap();
            inverse_dynamics(&model, &kin, &mut dy, &qd, &qdd, &gravity, &[]).unwrap();
            let (k, v) = energy(&model, &kin, &dy, &gravity);
            (k + v, dy.torque().iter().zip(&qd).map(|(a, b)| a * b).sum::<f64>())
        };
        let t = rng.uniform(0.0, 2.0);
        let h = 1e-5;
        let (_, power) = total_energy(t);
        let rate = (total_energy(t + h).0 - total_energy(t - h).0) / (2.0 * h);
        prop_assert!((power - rate).abs() < 1e-7 * (1.0 + power.abs()), "{power} vs {rate}");
    }

    /// The joint-space inertia matrix from unit accelerations is symmetric positive definite.
    #[test]
    fn joint_space_inertia_is_symmetric_positive_definite(seed in any::<u64>()) {
        let model = random_model(seed);
        let n = model.n_dof();
        let q = random_posture(&model, &mut Rng::new(seed));
        let zero = vec![0.0; n];
        let g = Vector3::zeros();
        let mut mass = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut e = zero.clone();
            e[j] = 1.0;
            let col = torques(&model, &q, &zero, &e, g, &[]);
            for i in 0..n {
                mass[(i, j)] = col[i];
            }
        }
        let scale = mass.amax();
        prop_assert!((&mass - mass.transpose()).amax() <= 1e-12 * scale);
        prop_assert!(mass.clone().cholesky().is_some(), "{mass}");
    }

    /// A force f on a site at rest without gravity needs tau = -J^T f, with J the site's
    /// Jacobian ([`site_jacobian`]: columns s_j x (p - anchor_j), coupled joints into their
    /// driver's column, plus a moving site's dP/dq on its own joint); loads given in the body
    /// frame are rotated, and a load scaled by k makes k times the torques.
    #[test]
    fn external_force_maps_through_the_jacobian_transpose(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut rng = Rng::new(seed ^ 0xf);
        let q = random_posture(&model, &mut rng);
        let site = manus_anatomy::SiteId::clone(&model.site_ids().last().unwrap());
        let f = Vector3::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0));
        let zero = vec![0.0; model.n_dof()];
        let load = ExternalLoad::SiteForce { site, force: f, frame: LoadFrame::World };
        let tau = torques(&model, &q, &zero, &zero, Vector3::zeros(), &[load]);
        let mut kin = KinematicsData::new(&model);
        forward(&model, &mut kin, &q).unwrap();
        let mut jac = vec![Vector3::zeros(); model.n_dof()];
        site_jacobian(&model, &kin, site, &mut jac);
        for j in 0..model.n_dof() {
            prop_assert!((tau[j] + jac[j].dot(&f)).abs() < 1e-12);
        }
        let k = rng.uniform(-2.0, 2.0);
        let tau_k = torques(&model, &q, &zero, &zero, Vector3::zeros(), &[load.scaled(k)]);
        for (a, b) in tau.iter().zip(&tau_k) {
            prop_assert!((k * a - b).abs() < 1e-12);
        }
        let sb = model.site_body()[site.index()];
        // The same force in the body's frame.
        let rot = kin.body_xrot()[sb.index()];
        let local = ExternalLoad::SiteForce { site, force: rot.transpose() * f, frame: LoadFrame::Body };
        let tau_local = torques(&model, &q, &zero, &zero, Vector3::zeros(), &[local]);
        for (a, b) in tau.iter().zip(&tau_local) {
            prop_assert!((a - b).abs() < 1e-12);
        }
    }
}

#[test]
fn bad_velocities_are_errors_naming_the_joint() {
    let model = compile(&two_link_spec()).unwrap();
    let mut kin = KinematicsData::new(&model);
    let mut dy = DynamicsData::new(&model);
    forward(&model, &mut kin, &[0.0, 0.0]).unwrap();
    let g = Vector3::zeros();
    let err = inverse_dynamics(
        &model,
        &kin,
        &mut dy,
        &[0.0, f64::NAN],
        &[0.0, 0.0],
        &g,
        &[],
    )
    .unwrap_err();
    assert!(err.to_string().contains("pip_flexion"), "{err}");
    assert!(inverse_dynamics(&model, &kin, &mut dy, &[0.0], &[0.0, 0.0], &g, &[]).is_err());
}
