//! Lengths and moment arms of the test models against their closed forms
//! (fixtures/models/README.md).

use std::path::Path;

use manus_anatomy::{load, Model};
use manus_kinematics::{forward, muscle_paths, KinematicsData, PostureError};
use nalgebra::{Rotation3, Vector3};

fn model(name: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/models/test")
        .join(format!("{name}.ron"));
    load(&path).unwrap().1
}

fn rz(q: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), q)
}

/// Length of a segment from `o` (fixed) to `p` turned by q about z through the origin, and its
/// moment arm -dL/dq = o . (z x Rz(q) p) / L.
fn one_joint_segment(o: Vector3<f64>, p: Vector3<f64>, q: f64) -> (f64, f64) {
    let rp = rz(q) * p;
    let l = (o - rp).norm();
    (l, o.dot(&Vector3::z().cross(&rp)) / l)
}

#[test]
fn one_hinge_matches_the_closed_form_over_its_range() {
    let model = model("one_hinge");
    let mut data = KinematicsData::new(&model);
    let o = Vector3::new(-0.2, 0.02, 0.0);
    let i = Vector3::new(0.04, 0.0, 0.0);
    for k in 0..=26 {
        let q = 0.1 * k as f64;
        forward(&model, &mut data, &[q]).unwrap();
        muscle_paths(&model, &mut data);
        let (l, r) = one_joint_segment(o, i, q);
        // The README's form: r = |I| (O_y cos q - O_x sin q) / L.
        let readme = 0.04 * (0.02 * q.cos() + 0.2 * q.sin()) / l;
        assert!((r - readme).abs() < 1e-15);
        assert!((data.muscle_length()[0] - l).abs() < 1e-15, "q {q}");
        assert!((data.moment_arm()[(0, 0)] - r).abs() < 1e-15, "q {q}");
        assert!(r > 0.0, "the flexor flexes at q = {q}");
    }
}

#[test]
fn two_link_finger_matches_the_closed_form() {
    let model = model("two_link_finger");
    let mut data = KinematicsData::new(&model);
    // Proximal phalanx 45 mm long; each segment spans one joint.
    let pip = Vector3::new(0.045, 0.0, 0.0);
    // (origin, metacarpal-head site, proximal via point, insertion), as in the fixture.
    let flexor = (
        Vector3::new(-0.08, 0.008, 0.0),
        Vector3::new(-0.008, 0.008, 0.0),
        Vector3::new(0.0225, 0.008, 0.0),
        Vector3::new(0.012, 0.006, 0.0),
    );
    let extensor = (
        Vector3::new(-0.08, -0.006, 0.0),
        Vector3::new(-0.008, -0.007, 0.0),
        Vector3::new(0.038, -0.006, 0.0),
        Vector3::new(0.004, -0.005, 0.0),
    );
    for (q1, q2) in [(0.0, 0.0), (0.5, 0.3), (-0.3, 1.2), (1.5, 1.7)] {
        forward(&model, &mut data, &[q1, q2]).unwrap();
        muscle_paths(&model, &mut data);
        for (m, (origin, head, via, insertion)) in [flexor, extensor].into_iter().enumerate() {
            let l0 = (head - origin).norm();
            let (l1, r1) = one_joint_segment(head, via, q1);
            // Third segment, in the proximal frame, relative to the PIP axis.
            let (l2, r2) = one_joint_segment(via - pip, insertion, q2);
            assert!((data.muscle_length()[m] - (l0 + l1 + l2)).abs() < 1e-15);
            assert!((data.moment_arm()[(0, m)] - r1).abs() < 1e-15);
            assert!((data.moment_arm()[(1, m)] - r2).abs() < 1e-15);
        }
        // tau = R F: the flexor flexes both joints, and the extensor extends both, except in
        // the deep flexion of the last posture, where its straight segments cross to the
        // palmar side of both axes (fixtures/models/README.md).
        let deep = q1 > 1.0;
        assert!(data.moment_arm()[(0, 0)] > 0.0 && data.moment_arm()[(1, 0)] > 0.0);
        assert_eq!(data.moment_arm()[(0, 1)] < 0.0, !deep, "q = ({q1}, {q2})");
        assert_eq!(data.moment_arm()[(1, 1)] < 0.0, !deep, "q = ({q1}, {q2})");
    }
}

#[test]
fn forward_places_bodies_as_the_hinges_turn_them() {
    let model = model("two_link_finger");
    let mut data = KinematicsData::new(&model);
    forward(&model, &mut data, &[0.4, 0.7]).unwrap();
    let middle = model.body_id("middle").unwrap().index();
    let expected = rz(0.4) * Vector3::new(0.045, 0.0, 0.0);
    assert!((data.body_xpos()[middle] - expected).norm() < 1e-15);
    let expected_rot = rz(1.1).into_inner();
    assert!((data.body_xrot()[middle] - expected_rot).norm() < 1e-15);
    let site = model.site_id("flexor_insertion").unwrap().index();
    let expected = expected + rz(1.1) * Vector3::new(0.012, 0.006, 0.0);
    assert!((data.site_xpos()[site] - expected).norm() < 1e-15);
}

#[test]
fn bad_postures_are_errors_naming_the_joint() {
    let model = model("two_link_finger");
    let mut data = KinematicsData::new(&model);
    assert_eq!(
        forward(&model, &mut data, &[0.0]),
        Err(PostureError::WrongLength {
            expected: 2,
            got: 1
        })
    );
    let err = forward(&model, &mut data, &[0.0, f64::NAN]).unwrap_err();
    assert!(err.to_string().contains("pip_flexion"), "{err}");
}
