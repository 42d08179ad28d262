//! OpenSim files: hand38 exported and imported back keeps its skeleton, inertias, paths and
//! muscles (`manus::present::osim::export`, `anatomy::osim::import_str`); arm26 and wrist (OpenSim's own
//! test models, fixtures/opensim/) import with their wraps, coupled coordinates and conditional
//! path points, and the wrist model survives its own round trip; bad files are errors naming
//! the element; random edits of valid files never panic the importer. (OpenSim itself checks
//! the imports in tools/peers/check_export.py, which .ci/run runs.)

use std::path::Path;

use manus::anatomy::{compile, osim::import_str, Model};
use manus::kinematics::{forward, inverse_dynamics, kinematics_at, DynamicsData, KinematicsData};

fn seeded_postures(model: &Model, n: usize, mut seed: u64) -> Vec<Vec<f64>> {
    (0..n).map(|_| model.seeded_posture(&mut seed)).collect()
}

/// `q` of `from` in the DoF order of `to` (by name).
fn reorder(from: &Model, to: &Model, q: &[f64]) -> Vec<f64> {
    to.joint_name()
        .iter()
        .map(|n| q[from.joint_id(n).expect("same DoF").index()])
        .collect()
}

#[test]
fn hand38_round_trips_through_an_osim_file() {
    let original = manus::anatomy::default_model();
    let export = manus::present::osim::export(&original).unwrap();
    let import = import_str(&export.xml, Path::new("hand38.osim")).unwrap();
    let back = compile(&import.spec).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.n_dof(), original.n_dof());
    assert_eq!(back.n_muscles(), original.n_branches());

    // Inverse dynamics on open-close: the same skeleton and inertias.
    let t = manus::input::motions::load("open-close", &original, Default::default()).unwrap();
    let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    let (mut ka, mut kb) = (KinematicsData::new(&original), KinematicsData::new(&back));
    let (mut da, mut db) = (DynamicsData::new(&original), DynamicsData::new(&back));
    let mut worst_id = 0.0f64;
    for f in 0..t.n_frames() {
        let q = reorder(&original, &back, &t.q[f]);
        let (qd, qdd) = (
            reorder(&original, &back, &t.qd[f]),
            reorder(&original, &back, &t.qdd[f]),
        );
        forward(&original, &mut ka, &t.q[f]).unwrap();
        forward(&back, &mut kb, &q).unwrap();
        inverse_dynamics(&original, &ka, &mut da, &t.qd[f], &t.qdd[f], &g, &[]).unwrap();
        inverse_dynamics(&back, &kb, &mut db, &qd, &qdd, &g, &[]).unwrap();
        let scale = da.torque().iter().fold(1e-9f64, |m, x| m.max(x.abs()));
        for (j, name) in original.joint_name().iter().enumerate() {
            let jb = back.joint_id(name).unwrap().index();
            worst_id = worst_id.max((da.torque()[j] - db.torque()[jb]).abs() / scale);
        }
    }
    assert!(worst_id < 1e-12, "inverse dynamics differs by {worst_id:e}");

    // Paths: each imported muscle is one branch of hand38; the same length where the branch's
    // wraps have no side sites (the quadrant -> side-site round trip changes which way some
    // wrapped paths go, so those are compared only where no wrap is active: manus's wrap
    // geometry is otherwise the same).
    let branches: Vec<manus::anatomy::BranchId> = original.branch_ids().collect();
    let branch_of: Vec<usize> = export
        .names
        .iter()
        .map(|(osim, ..)| back.muscle_id(osim).unwrap().index())
        .collect();
    let mut worst = 0.0f64;
    let mut compared = 0;
    for q in seeded_postures(&original, 30, 99) {
        kinematics_at(&original, &mut ka, &q).unwrap();
        kinematics_at(&back, &mut kb, &reorder(&original, &back, &q)).unwrap();
        for (k, &m) in branch_of.iter().enumerate() {
            let k = branches[k];
            let sided = original
                .branch_path(k)
                .iter()
                .any(|n| matches!(n, manus::anatomy::PathNode::Wrap { side: Some(_), .. }));
            if sided {
                continue;
            }
            let d = (ka.branch_length()[k.index()] - kb.muscle_length()[m]).abs();
            worst = worst.max(d);
            compared += 1;
        }
    }
    assert!(compared > 300, "{compared}");
    assert!(worst < 1e-12, "lengths differ by {worst:e} m");

    // Passive moments: each ExpressionBasedCoordinateForce read back as an expression, and
    // each Ligament read back as its passive band, give the same moments as the original's
    // elements and bands, at 30 postures and velocities (damping in it).
    let n_passive = back.joint_passive().iter().flatten().count();
    assert_eq!(n_passive, original.joint_passive().iter().flatten().count());
    assert!(n_passive > 0);
    assert_eq!(back.passive_bands().len(), original.passive_bands().len());
    assert!(!original.passive_bands().is_empty());
    let (mut worst_passive, mut largest_band) = (0.0f64, 0.0f64);
    for (k, q) in seeded_postures(&original, 30, 5).into_iter().enumerate() {
        let qd: Vec<f64> = (0..q.len())
            .map(|j| 0.1 * ((j + k) % 7) as f64 - 0.3)
            .collect();
        let mut pa = vec![0.0; original.n_dof()];
        let mut pb = vec![0.0; back.n_dof()];
        let mut joint_only = vec![0.0; original.n_dof()];
        manus::kinematics::passive_torques(&original, &q, &qd, &mut pa);
        manus::kinematics::passive::joint_element_torques(&original, &q, &qd, &mut joint_only);
        manus::kinematics::passive_torques(
            &back,
            &reorder(&original, &back, &q),
            &reorder(&original, &back, &qd),
            &mut pb,
        );
        for (j, name) in original.joint_name().iter().enumerate() {
            let jb = back.joint_id(name).unwrap().index();
            worst_passive = worst_passive.max((pa[j] - pb[jb]).abs());
            largest_band = largest_band.max((pa[j] - joint_only[j]).abs());
        }
    }
    // The bands carry moments here (so their part is compared). What is left is rounding in
    // the ligament's length (sums of lengths near 5 cm) and in its tension's expression:
    // 2.9e-16 N m measured, far inside 1e-12.
    assert!(largest_band > 1e-3, "{largest_band}");
    assert!(
        worst_passive < 1e-12,
        "passive moments differ by {worst_passive:e} N m"
    );
    // Parameters: f_max split by the shares, the rest as they were.
    for (osim, manus_name, _, share) in &export.names {
        let (a, b) = (
            original.muscle_id(manus_name).unwrap().index(),
            back.muscle_id(osim).unwrap().index(),
        );
        assert!((back.muscle_f_max()[b] - original.muscle_f_max()[a] * share).abs() < 1e-9);
        assert_eq!(
            back.muscle_tendon_slack_length()[b],
            original.muscle_tendon_slack_length()[a]
        );
    }
}

#[test]
fn arm26_imports_its_path_wraps_as_opensim_has_them_and_round_trips() {
    use manus::anatomy::{PathWrapSpec, Quadrant, Shape};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/opensim/arm26.osim");
    let import = manus::anatomy::osim::import_file(&path).unwrap();
    let model = compile(&import.spec).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(model.n_dof(), 2);
    assert_eq!(model.n_muscles(), 6);
    assert!(
        import.warnings.iter().all(|w| !w.contains("wrap")),
        "{:?}",
        import.warnings
    );
    let wraps = |name: &str| {
        let m = import.spec.muscles.iter().find(|m| m.name == name).unwrap();
        assert!(m
            .path
            .iter()
            .all(|e| !matches!(e, manus::anatomy::PathElement::Wrap { .. })));
        m.path_wraps.clone()
    };
    let wrap = PathWrapSpec::new;
    // OpenSim's order, the wrap objects' quadrants, and BIClong's range (points 2 to 3); the
    // glenoid cylinder is on ground.
    assert_eq!(
        wraps("TRIlong"),
        [
            wrap("TRI", Quadrant::All, None),
            wrap("TRIlonghh", Quadrant::PlusZ, None),
            wrap("TRIlongglen", Quadrant::PlusX, None),
        ]
    );
    assert_eq!(
        wraps("BIClong"),
        [wrap("BIClonghh", Quadrant::MinusY, Some([2, 3]))]
    );
    let surface = |name: &str| {
        import
            .spec
            .surfaces
            .iter()
            .find(|s| s.name == name)
            .unwrap()
    };
    assert_eq!(surface("TRIlongglen").body, "ground");
    assert_eq!(
        surface("TRIlonghh").shape,
        Shape::Ellipsoid {
            radii: [0.035, 0.02, 0.02]
        }
    );

    // Exported by manus and imported again: the same path wraps, so the same lengths and
    // moment arms (OpenSim's own numbers on the file: tools/peers/check_export.py).
    let again = import_str(
        &manus::present::osim::export(&model).unwrap().xml,
        Path::new("arm26_again.osim"),
    )
    .unwrap();
    for (a, b) in import.spec.muscles.iter().zip(&again.spec.muscles) {
        assert_eq!(a.path_wraps, b.path_wraps, "{}", a.name);
    }
    let back = compile(&again.spec).unwrap();
    let (mut ka, mut kb) = (KinematicsData::new(&model), KinematicsData::new(&back));
    let (mut worst, mut wrapped) = (0.0f64, 0);
    for q in seeded_postures(&model, 40, 3) {
        kinematics_at(&model, &mut ka, &q).unwrap();
        kinematics_at(&back, &mut kb, &reorder(&model, &back, &q)).unwrap();
        for m in model.muscle_ids() {
            let mb = back.muscle_id(&model.muscle_name()[m.index()]).unwrap();
            worst =
                worst.max((ka.muscle_length()[m.index()] - kb.muscle_length()[mb.index()]).abs());
            for j in 0..model.n_dof() {
                worst = worst.max(
                    (ka.moment_arm()[(j, m.index())] - kb.moment_arm()[(j, mb.index())]).abs(),
                );
            }
            let k = model.muscle_branches(m).next().unwrap();
            wrapped += usize::from(ka.branch_points(k).len() > model.branch_path(k).len());
        }
    }
    assert!(wrapped > 60, "only {wrapped} wrapped muscle-postures");
    assert!(worst < 1e-12, "differ by {worst:e} m");
}

#[test]
fn a_far_side_sphere_wrap_has_a_positive_length_where_opensim_gives_a_negative_one() {
    // OpenSim 4.6 gives this muscle -0.0160 m at q = 0 (its arc -0.0635 m: check 7 of
    // tools/peers/check_export.py); manus goes the long way round the sphere's +y half.
    let import = manus::anatomy::osim::import_file(&fixture("far_side_sphere.osim")).unwrap();
    let model = compile(&import.spec).unwrap();
    let mut data = KinematicsData::new(&model);
    kinematics_at(&model, &mut data, &[0.0]).unwrap();
    let k = model
        .muscle_branches(model.muscle_ids().next().unwrap())
        .next()
        .unwrap();
    let points = data.branch_points(k);
    assert_eq!(points.len(), 4, "the path wraps");
    let straight = (points[1] - points[0]).norm() + (points[3] - points[2]).norm();
    let arc = data.muscle_length()[0] - straight;
    // More than half the sphere's great circle (r = 0.02 m), less than all of it.
    let r = 0.02;
    assert!(
        arc > std::f64::consts::PI * r && arc < 2.0 * std::f64::consts::PI * r,
        "{arc}"
    );
    // The rest of the great circle through the contact points (the sphere is at the origin).
    let short = (points[1].dot(&points[2]) / (r * r)).acos() * r;
    assert!((arc + short - 2.0 * std::f64::consts::PI * r).abs() < 1e-12);
}

/// `good` with each (from, to) edit applied to the first occurrence of `from` (which must be
/// there).
fn edited(good: &str, edits: &[(&str, &str)]) -> String {
    let mut text = good.to_string();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    text
}

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../fixtures/opensim/{name}"))
}

#[test]
fn wrist_imports_its_coupled_coordinates_and_conditional_points_and_round_trips() {
    let import = manus::anatomy::osim::import_file(&fixture("wrist.osim")).unwrap();
    let model = compile(&import.spec).unwrap_or_else(|e| panic!("{e}"));
    // 13 coordinates: 10 DoF and the 3 the couplers drive.
    assert_eq!(model.n_dof(), 10);
    let coupled: Vec<(String, String)> = model
        .coupled_ids()
        .map(|c| {
            (
                model.coupled_name()[c.index()].clone(),
                model.joint_name()[model.coupled_driver()[c.index()].index()].clone(),
            )
        })
        .collect();
    assert_eq!(
        coupled,
        [
            ("rotaxis_auxprfem_r3".into(), "flexion".into()),
            ("auxprrud_auxdrfem_r3".into(), "flexion".into()),
            ("auxdrfem_auxdrrud_r1".into(), "deviation".into())
        ]
    );
    // `deviation` turns its carpal row by a spline of itself.
    let dev = model.joint_id("deviation").unwrap().index();
    assert!(matches!(
        model.joint_function()[dev],
        Some(manus::anatomy::CouplingFn::Spline(_))
    ));
    assert_eq!(model.n_muscles(), 26);
    let conditional = model
        .branch_ids()
        .flat_map(|k| model.branch_path(k).iter())
        .filter(|n| matches!(n, manus::anatomy::PathNode::Conditional { .. }))
        .count();
    assert_eq!(conditional, 54);

    // Exported and imported back: the same lengths and moment arms (1e-12 m) at 20 postures.
    let export = manus::present::osim::export(&model).unwrap();
    let back = compile(
        &import_str(&export.xml, Path::new("wrist2.osim"))
            .unwrap()
            .spec,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((back.n_dof(), back.n_coupled()), (10, 3));
    let (mut ka, mut kb) = (KinematicsData::new(&model), KinematicsData::new(&back));
    let mut worst = 0.0f64;
    for q in seeded_postures(&model, 20, 7) {
        kinematics_at(&model, &mut ka, &q).unwrap();
        kinematics_at(&back, &mut kb, &reorder(&model, &back, &q)).unwrap();
        for m in 0..model.n_muscles() {
            let mb = back.muscle_id(&model.muscle_name()[m]).unwrap().index();
            worst = worst.max((ka.muscle_length()[m] - kb.muscle_length()[mb]).abs());
            for (j, name) in model.joint_name().iter().enumerate() {
                let jb = back.joint_id(name).unwrap().index();
                worst = worst.max((ka.moment_arm()[(j, m)] - kb.moment_arm()[(jb, mb)]).abs());
            }
        }
    }
    assert!(worst < 1e-12, "round trip moves paths by {worst:e} m");
}

#[test]
fn couplers_and_path_points_manus_cannot_take_are_errors_naming_the_element() {
    let good = std::fs::read_to_string(fixture("wrist.osim")).unwrap();
    // (edits, each the first occurrence; what the error says)
    let cases: [(&[(&str, &str)], &str); 4] = [
        (
            &[(
                "<independent_coordinate_names>flexion</independent_coordinate_names>",
                "<independent_coordinate_names>flexion deviation</independent_coordinate_names>",
            )],
            "couples 2 independent coordinates",
        ),
        (
            &[("<x> -1.5708 1.5708</x>", "<x> 1.5708 -1.5708</x>")],
            "must increase strictly",
        ),
        (
            &[
                (
                    "<ConditionalPathPoint name=\"FCU-P2\">",
                    "<MovingPathPoint name=\"FCU-P2\">",
                ),
                ("</ConditionalPathPoint>", "</MovingPathPoint>"),
            ],
            "<MovingPathPoint name=\"FCU-P2\">: needs <x_location>",
        ),
        (
            &[(
                "<socket_coordinate>/jointset/updown/flexion</socket_coordinate>",
                "<socket_coordinate>/jointset/rotaxis-auxprfem/rotaxis_auxprfem_r3</socket_coordinate>",
            )],
            "not an independent coordinate",
        ),
    ];
    for (edits, says) in cases {
        let text = edited(&good, edits);
        let to = edits[0].1;
        let err = import_str(&text, Path::new("bad.osim"))
            .err()
            .unwrap_or_else(|| panic!("{to}: accepted"));
        assert!(err.to_string().contains(says), "{to}: {err}");
        assert!(err.to_string().contains("bad.osim:"), "{err}");
    }
}

#[test]
fn bad_files_are_errors_naming_the_element() {
    let good = manus::present::osim::export(&manus::anatomy::default_model())
        .unwrap()
        .xml;
    // (edits, what the error says; "" = still imports)
    let cases: [(&[(&str, &str)], &str); 7] = [
        (&[("<?xml", "not XML <<< <?xml")], "XML error"),
        (
            &[("<expression>", "<expression>foo(q)+")],
            "unknown function `foo`",
        ),
        (
            &[("<Model name=\"hand38\">", "<Model name=\"hand38\"><!-- -->")],
            "",
        ),
        (
            &[
                (
                    "<CustomJoint name=\"ulna_joint\">",
                    "<BallJoint name=\"ulna_joint\">",
                ),
                ("</CustomJoint>", "</BallJoint>"),
            ],
            "BallJoint is not supported",
        ),
        (
            &[("<mass>0</mass>", "<mass>NaN</mass>")],
            "not 1 finite number",
        ),
        (
            &[(
                "/bodyset/ulna</socket_parent_frame><location>",
                "/bodyset/nowhere</socket_parent_frame><location>",
            )],
            "`nowhere`",
        ),
        (
            &[(
                "OpenSimDocument Version=\"40600\"",
                "OpenSimDocument Version=\"30000\"",
            )],
            "only OpenSim 4",
        ),
    ];
    for (edits, says) in cases {
        let text = edited(&good, edits);
        let to = edits[0].1;
        let result = import_str(&text, Path::new("bad.osim"));
        if says.is_empty() {
            assert!(result.is_ok());
            continue;
        }
        let err = result.err().unwrap_or_else(|| panic!("{to}: accepted"));
        assert!(err.to_string().contains(says), "{to}: {err}");
        assert!(err.to_string().contains("bad.osim"), "{err}");
    }
}

#[test]
fn random_edits_of_valid_files_never_panic_the_importer() {
    for (file, edits) in [("arm26.osim", 400), ("wrist.osim", 200)] {
        random_edits(&std::fs::read_to_string(fixture(file)).unwrap(), edits);
    }
    // A passive band's ligament, as the export writes it.
    let xml = manus::present::osim::export(&manus::anatomy::default_model())
        .unwrap()
        .xml;
    let start = xml.find("<Ligament ").unwrap();
    let end = start + xml[start..].find("</Ligament>").unwrap();
    random_edits_within(&xml, start..end, 60);
}

fn random_edits(good: &str, n: usize) {
    random_edits_within(good, 0..good.len(), n);
}

/// Random edits of `good` at places within `within` (byte offsets).
fn random_edits_within(good: &str, within: std::ops::Range<usize>, n: usize) {
    let bytes = good.as_bytes();
    let mut seed = 0x0515_u64;
    let mut next = |n: usize| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as usize % n.max(1)
    };
    let pieces: [&[u8]; 8] = [b"nan", b"-1", b"<", b">", b"\"", b"1e400", b"</Body>", b" "];
    for _ in 0..n {
        let mut text = bytes.to_vec();
        for _ in 0..1 + next(4) {
            let at = (within.start + next(within.len())).min(text.len());
            match next(3) {
                0 => {
                    let end = (at + next(40)).min(text.len());
                    text.drain(at..end);
                }
                1 => {
                    let p = pieces[next(pieces.len())];
                    text.splice(at..at, p.iter().copied());
                }
                _ => text.truncate(at),
            }
        }
        let text = String::from_utf8_lossy(&text);
        if let Ok(import) = import_str(&text, Path::new("edited.osim")) {
            // What imports either compiles or is an invalid model with named faults.
            let _ = compile(&import.spec);
        }
    }
}

/// `manus simulate`'s pipeline on the imported wrist model (massless, as OpenSim ships it):
/// a gentle second of wrist, index and thumb flexion (the movement
/// tools/peers/opensim_static_optimization.py gives OpenSim's StaticOptimization, which
/// fails on every frame). Every frame is solved; where reserves are used, each frame carries a
/// certificate that no forces within the bounds do without them (the wrist model has no
/// intrinsic hand muscles), and the torque balance holds.
#[test]
fn simulate_solves_every_frame_of_the_wrist_model_or_proves_the_reserve() {
    use manus::sim::diagnosis::diagnose_reserves;
    use manus::sim::simulate::{SimConfig, Simulator};
    let spec = manus::anatomy::osim::import_file(&fixture("wrist.osim"))
        .unwrap()
        .spec;
    let model = compile(&spec).unwrap();
    let frames = 30;
    let mut table = manus::input::sto::StoTable {
        name: "wrist_gentle".into(),
        in_degrees: true,
        columns: [
            "elbow_flexion",
            "flexion",
            "deviation",
            "MCP2_flex",
            "PIP_flex",
            "DIP_flex",
            "thumb_flex",
        ]
        .map(String::from)
        .to_vec(),
        time: Vec::new(),
        rows: Vec::new(),
    };
    for k in 0..frames {
        let t = k as f64 / (frames - 1) as f64;
        let s = (std::f64::consts::PI * t).sin();
        table.time.push(t);
        table.rows.push(vec![
            90.0,
            30.0 * s,
            10.0 * s,
            20.0 * s,
            30.0 * s,
            20.0 * s,
            10.0 * s,
        ]);
    }
    let t = manus::input::trajectory::Trajectory::from_table(&table, &model, false).unwrap();
    let config = SimConfig::default();
    let trial = Simulator::new(model.clone(), config.clone())
        .unwrap()
        .run(&t)
        .unwrap();
    assert_eq!(trial.frames.len(), frames);
    for (k, f) in trial.frames.iter().enumerate() {
        assert!(
            matches!(
                f.status,
                manus::optim::Status::Solved | manus::optim::Status::SolvedWithReserves { .. }
            ),
            "frame {k}: {:?}",
            f.status
        );
        for j in 0..model.n_dof() {
            let rf: f64 = (0..model.n_muscles())
                .map(|i| f.moment_arm[(j, i)] * f.force[i])
                .sum();
            let err =
                (rf + f.passive_torque[j] + f.stop_torque[j] + f.reserve[j] - f.torque[j]).abs();
            assert!(err < 1e-7, "frame {k} dof {j}: {err}");
        }
        assert!(f.force.iter().chain(&f.activation).all(|x| x.is_finite()));
    }
    let diagnosed = diagnose_reserves(&model, &trial, frames);
    assert_eq!(diagnosed.len(), trial.frames_with_reserves());
    for d in &diagnosed {
        assert!(
            d.reach.certified_bound > 0.0 && d.shortfall >= d.reach.certified_bound * (1.0 - 1e-6),
            "frame {}: {:?}",
            d.frame,
            d.reach
        );
    }
}

#[test]
fn paths_wrapped_by_opensims_rules_are_finite_at_every_posture() {
    // arm26 and hand38 read back from its own export (744 of 1,260 muscle-postures wrapped in
    // the OpenSim check): 1,000 seeded postures each, lengths and moment arms all finite.
    let hand38 = manus::present::osim::export(&manus::anatomy::default_model())
        .unwrap()
        .xml;
    let arm26 = std::fs::read_to_string(fixture("arm26.osim")).unwrap();
    for (name, xml) in [("arm26", arm26), ("hand38", hand38)] {
        let model = compile(&import_str(&xml, Path::new(name)).unwrap().spec).unwrap();
        let mut data = KinematicsData::new(&model);
        for q in seeded_postures(&model, 1000, 41) {
            kinematics_at(&model, &mut data, &q).unwrap();
            assert!(
                data.muscle_length()
                    .iter()
                    .all(|l| l.is_finite() && *l > 0.0)
                    && data.moment_arm().iter().all(|r| r.is_finite()),
                "{name} at {q:?}"
            );
        }
    }
}

#[test]
fn moving_path_points_import_move_with_their_coordinate_and_round_trip() {
    // fixtures/opensim/arm26_moving.osim (written by OpenSim from arm26): TRIlat-P4 follows the
    // elbow, BIClong-P2 the shoulder. OpenSim's own numbers: tools/peers/check_export.py.
    let import = manus::anatomy::osim::import_file(&fixture("arm26_moving.osim")).unwrap();
    let site = |name: &str| import.spec.sites.iter().find(|s| s.name == name).unwrap();
    assert_eq!(
        site("TRIlat-P4").moves.as_ref().unwrap().joint,
        "r_elbow_flex"
    );
    assert_eq!(
        site("BIClong-P2").moves.as_ref().unwrap().joint,
        "r_shoulder_elev"
    );
    assert!(site("TRIlat-P3").moves.is_none());
    let model = compile(&import.spec).unwrap();
    let tri = model.site_id("TRIlat-P4").unwrap().index();
    let mut data = KinematicsData::new(&model);
    let (lo, hi) = (model.joint_range()[1][0], model.joint_range()[1][1]);
    let local = |data: &KinematicsData| {
        let b = model.site_body()[tri].index();
        data.body_xrot()[b].transpose() * (data.site_xpos()[tri] - data.body_xpos()[b])
    };
    forward(&model, &mut data, &[0.0, lo]).unwrap();
    let at_lo = local(&data);
    forward(&model, &mut data, &[0.0, hi]).unwrap();
    assert!(
        (local(&data) - at_lo).norm() > 1e-3,
        "the point moves on its body"
    );

    // Exported and imported again: the same motion, so the same lengths and moment arms.
    let again = import_str(
        &manus::present::osim::export(&model).unwrap().xml,
        Path::new("again.osim"),
    )
    .unwrap();
    assert_eq!(
        site("TRIlat-P4").moves,
        again
            .spec
            .sites
            .iter()
            .find(|s| s.name == "TRIlat-P4")
            .and_then(|s| s.moves.clone())
    );
    let back = compile(&again.spec).unwrap();
    let mut kb = KinematicsData::new(&back);
    let mut worst = 0.0f64;
    for q in seeded_postures(&model, 30, 8) {
        kinematics_at(&model, &mut data, &q).unwrap();
        kinematics_at(&back, &mut kb, &reorder(&model, &back, &q)).unwrap();
        for m in model.muscle_ids() {
            let mb = back
                .muscle_id(&model.muscle_name()[m.index()])
                .unwrap()
                .index();
            worst = worst.max((data.muscle_length()[m.index()] - kb.muscle_length()[mb]).abs());
            for j in 0..model.n_dof() {
                worst =
                    worst.max((data.moment_arm()[(j, m.index())] - kb.moment_arm()[(j, mb)]).abs());
            }
        }
    }
    assert!(worst < 1e-12, "{worst:e}");

    // Axes that follow different coordinates: OpenSim refuses them, and so does the import.
    let xml = std::fs::read_to_string(fixture("arm26_moving.osim")).unwrap();
    let from = "<socket_z_coordinate>/jointset/r_elbow/r_elbow_flex</socket_z_coordinate>";
    assert!(xml.contains(from));
    let bad = xml.replacen(
        from,
        "<socket_z_coordinate>/jointset/r_shoulder/r_shoulder_elev</socket_z_coordinate>",
        1,
    );
    let err = import_str(&bad, Path::new("bad.osim"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("OpenSim requires one coordinate for all three"),
        "{err}"
    );
}

#[test]
fn an_imported_spec_with_path_wraps_ellipsoids_and_moving_sites_round_trips_through_ron() {
    // arm26_moving has all three: OpenSim path wraps with quadrants and a range, ellipsoids,
    // and moving sites; `manus model export --format ron` writes them and `--model FILE` reads
    // them back.
    let spec = manus::anatomy::osim::import_file(&fixture("arm26_moving.osim"))
        .unwrap()
        .spec;
    assert!(spec
        .muscles
        .iter()
        .any(|m| m.path_wraps.iter().any(|w| w.range.is_some())));
    let back = manus::anatomy::AnatomySpec::from_ron(&spec.to_ron()).unwrap();
    assert_eq!(back, spec);
}

/// The exported model's Ligaments (its passive bands) with their `GeometryPath` made a muscle's,
/// so that the importer wraps it by OpenSim's rules.
fn ligaments_as_muscles(xml: &str) -> String {
    let mut out = String::new();
    let mut rest = xml;
    while let Some(start) = rest.find("<Ligament ") {
        out.push_str(&rest[..start]);
        let end = rest[start..].find("</Ligament>").unwrap() + start + "</Ligament>".len();
        let element = &rest[start..end];
        let path_end = element.find("</GeometryPath>").unwrap() + "</GeometryPath>".len();
        out.push_str(&element["<Ligament ".len() - 1..path_end].replacen(
            " name",
            "<Thelen2003Muscle name",
            1,
        ));
        out.push_str("<max_isometric_force>1</max_isometric_force><optimal_fiber_length>0.01</optimal_fiber_length><tendon_slack_length>0.01</tendon_slack_length></Thelen2003Muscle>");
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

#[test]
fn passive_bands_are_written_as_ligaments_with_the_bands_ratios_as_moment_arms() {
    // OpenSim computes the ligaments' moments in tools/peers/check_export.py (equal to
    // manus's band moments); here manus's own reading of OpenSim's wrapping (which the importer
    // applies to muscle paths) checks the construction: over a cylinder per joint, the path's
    // moment arms are the same at every posture and in the band's ratios.
    let original = manus::anatomy::default_model();
    let export = manus::present::osim::export(&original).unwrap();
    assert_eq!(
        export.xml.matches("<Ligament ").count(),
        original.passive_bands().len()
    );
    assert!(
        export.notes.iter().all(|n| !n.contains("passive band")),
        "{:?}",
        export.notes
    );
    let xml = ligaments_as_muscles(&export.xml);
    let import = import_str(&xml, Path::new("hand38.osim")).unwrap();
    let back = compile(&import.spec).unwrap_or_else(|e| panic!("{e}"));
    let mut data = KinematicsData::new(&back);
    let mut length = |q: &[f64], m: usize| {
        kinematics_at(&back, &mut data, q).unwrap();
        data.muscle_length()[m]
    };
    let h = 1e-6;
    for band in original.passive_bands() {
        let m = back.muscle_id(&band.name).unwrap().index();
        let mut first: Option<Vec<f64>> = None;
        for q in seeded_postures(&original, 40, 17) {
            let q = reorder(&original, &back, &q);
            let arms: Vec<f64> = band
                .joints
                .iter()
                .map(|&(j, _)| {
                    let jb = back.joint_id(&original.joint_name()[j]).unwrap().index();
                    let (mut up, mut down) = (q.clone(), q.clone());
                    up[jb] += h;
                    down[jb] -= h;
                    // dL/dq: the ligament lengthens as q_b grows.
                    (length(&up, m) - length(&down, m)) / (2.0 * h)
                })
                .collect();
            // In the band's ratios (differences of lengths near 4 cm: 1e-9 m of rounding).
            let scale = arms[0] / band.joints[0].1;
            assert!(scale > 1e-3, "{}: arm scale {scale}", band.name);
            for (a, &(_, ratio)) in arms.iter().zip(&band.joints) {
                assert!((a - scale * ratio).abs() < 1e-8, "{}: {arms:?}", band.name);
            }
            // And the same at every posture.
            let first = first.get_or_insert(arms.clone());
            for (a, b) in arms.iter().zip(first.iter()) {
                assert!((a - b).abs() < 1e-8, "{}: {arms:?} vs {first:?}", band.name);
            }
        }
    }

    // A band read back from a ligament (its curve now an expression of the ligament's length)
    // is written and read again as the same band: the same moments.
    let once = compile(
        &import_str(&export.xml, Path::new("hand38.osim"))
            .unwrap()
            .spec,
    )
    .unwrap();
    let again = manus::present::osim::export(&once).unwrap();
    assert!(again.notes.iter().all(|n| !n.contains("passive band")));
    let twice = compile(
        &import_str(&again.xml, Path::new("again.osim"))
            .unwrap()
            .spec,
    )
    .unwrap();
    let mut worst = 0.0f64;
    for q in seeded_postures(&once, 30, 23) {
        let zero = vec![0.0; q.len()];
        let (mut a, mut b) = (vec![0.0; q.len()], vec![0.0; q.len()]);
        manus::kinematics::passive_torques(&once, &q, &zero, &mut a);
        manus::kinematics::passive_torques(&twice, &reorder(&once, &twice, &q), &zero, &mut b);
        for (j, name) in once.joint_name().iter().enumerate() {
            worst = worst.max((a[j] - b[twice.joint_id(name).unwrap().index()]).abs());
        }
    }
    assert!(
        worst < 1e-12,
        "the twice-written bands differ by {worst:e} N m"
    );
}

#[test]
fn a_ligament_not_built_as_a_band_is_left_out_with_the_reason() {
    let xml = manus::present::osim::export(&manus::anatomy::default_model())
        .unwrap()
        .xml;
    let start = xml.find("<Ligament name=\"dorsal_apparatus2\"").unwrap();
    let end = start + xml[start..].find("</Ligament>").unwrap();
    let ligament = &xml[start..end];
    let curve = ligament.find("<ExpressionBasedFunction").unwrap();
    for (what, edit, says) in [
        (
            "a spline curve",
            format!(
                "{}<SimmSpline name=\"force_length_curve\"><x>0 1 2</x><y>0 0 1</y></SimmSpline>",
                &ligament[..curve]
            ),
            "not an ExpressionBasedFunction",
        ),
        (
            "a wrap over the whole path",
            ligament.replacen("<range>1 2</range>", "<range>-1 -1</range>", 1),
            "not over its own pair of points",
        ),
        (
            "a point moved off the joint's plane",
            {
                let at = ligament.find("<location>").unwrap() + "<location>".len();
                let to = at + ligament[at..].find("</location>").unwrap();
                format!("{}0.01 0.02 0.03{}", &ligament[..at], &ligament[to..])
            },
            "not outside it in its middle plane",
        ),
    ] {
        let edited = format!("{}{edit}{}", &xml[..start], &xml[end..]);
        let import = import_str(&edited, Path::new("edited.osim")).unwrap();
        let warning = import
            .warnings
            .iter()
            .find(|w| w.contains("Ligament `dorsal_apparatus2` left out"))
            .unwrap_or_else(|| panic!("{what}: no warning in {:?}", import.warnings));
        assert!(warning.contains(says), "{what}: {warning}");
        assert_eq!(import.spec.passive_bands.len(), 3, "{what}");
        // The other bands' cylinders are gone, this one's stay (unused) surfaces.
        compile(&import.spec).unwrap_or_else(|e| panic!("{what}: {e}"));
    }
}
