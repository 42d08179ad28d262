//! Movements through the facade and the CLI: built-ins, files (.mot/.sto/.csv), export, inverse
//! dynamics, plots, and the errors of bad tables.

mod support;

use support::{manus, repo, text};

use std::path::{Path, PathBuf};

use manus::anatomy::mjcf::{import_file, MjcfOptions};
use manus::anatomy::{compile, Model};
use manus::input::motions::{self, TableOptions};
use manus::input::sto::StoTable;

fn myoarm_path() -> String {
    repo()
        .join("fixtures/mjcf/myoarm/myoarm_manus.xml")
        .to_str()
        .unwrap()
        .to_string()
}

fn hand24() -> Model {
    let dofs = manus::anatomy::HAND24_DOFS;
    let options = MjcfOptions {
        keep_joints: Some(dofs.iter().map(|s| s.to_string()).collect()),
        ..MjcfOptions::default()
    };
    compile(
        &import_file(Path::new(&myoarm_path()), &options)
            .unwrap()
            .spec,
    )
    .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("manus-motion-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn exported_mot_files_read_back_to_the_same_angles_with_derived_velocities() {
    let out = tmp("open-close.mot");
    let run = manus(&[
        "motion",
        "export",
        "--motion",
        "open-close",
        "--mjcf",
        &myoarm_path(),
        "--dofs",
        "hand24",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let table = StoTable::parse(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(table.in_degrees);
    assert_eq!(table.time.len(), 201);
    let model = hand24();
    let analytic = motions::load("open-close", &model, TableOptions::default()).unwrap();
    let read = motions::load(out.to_str().unwrap(), &model, TableOptions::default()).unwrap();
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    for f in 0..201 {
        for j in 0..model.n_dof() {
            // The file holds 1e-9 deg.
            assert!((read.q[f][j] - analytic.q[f][j]).abs() < 1e-10);
            // Savitzky-Golay over 0.1 s against the exact minimum-jerk velocity: the phases
            // last 0.23 s, so the cubic fit is off by a few percent of the peak speed.
            assert!(
                (read.qd[f][j] - analytic.qd[f][j]).abs() < 0.1,
                "frame {f} dof {j}: {} vs {}",
                read.qd[f][j],
                analytic.qd[f][j]
            );
        }
    }
}

#[test]
fn inverse_dynamics_writes_a_torque_file_per_frame() {
    let out = tmp("torques.sto");
    let run = manus(&[
        "inverse-dynamics",
        "--motion",
        "pinch",
        "--mjcf",
        &myoarm_path(),
        "--dofs",
        "hand24",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let table = StoTable::parse(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(table.time.len(), 201);
    assert_eq!(table.columns.len(), 24);
    assert!(table.rows.iter().flatten().all(|v| v.is_finite()));
    // The forearm is horizontal: the elbow holds the forearm and hand against gravity.
    let elbow = table
        .columns
        .iter()
        .position(|c| c == "elbow_flexion")
        .unwrap();
    assert!(table.rows[0][elbow] > 1.0, "{}", table.rows[0][elbow]);
    // The default model is hand38, which the built-in motions are written for.
    let run = manus(&[
        "inverse-dynamics",
        "--motion",
        "open-close",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    // A model without those DoF: exit 2 and a hint.
    let two_link = repo().join("fixtures/models/test/two_link_finger.ron");
    let run = manus(&[
        "inverse-dynamics",
        "--motion",
        "open-close",
        "--model",
        two_link.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(
        text(&run.stderr).contains("24-DoF"),
        "{}",
        text(&run.stderr)
    );
}

#[test]
fn bad_tables_name_the_frame_and_column() {
    let model = hand24();
    let header = "name\ninDegrees=yes\nendheader\ntime\tmcp2_flexion\tbogus\n";
    let rows = |f: &dyn Fn(usize) -> String| (0..20).map(f).collect::<String>();
    let write = |name: &str, body: String| {
        let p = tmp(name);
        std::fs::write(&p, body).unwrap();
        p.to_str().unwrap().to_string()
    };
    let ok = write(
        "ok.mot",
        format!(
            "{header}{}",
            rows(&|k| format!("{:.2}\t{}\t0\n", k as f64 * 0.01, k))
        ),
    );
    let t = motions::load(&ok, &model, TableOptions::default()).unwrap();
    assert!(
        t.warnings.iter().any(|w| w.contains("bogus")),
        "{:?}",
        t.warnings
    );
    assert!(
        t.warnings.iter().any(|w| w.contains("elbow_flexion")),
        "{:?}",
        t.warnings
    );
    // mcp2 at 1 deg per frame: 1 deg / 0.01 s.
    let j = model.joint_id("mcp2_flexion").unwrap().index();
    assert!((t.qd[10][j] - 100f64.to_radians()).abs() < 1e-9);

    let out_of_range = write(
        "range.mot",
        format!(
            "{header}{}",
            rows(&|k| format!(
                "{:.2}\t{}\t0\n",
                k as f64 * 0.01,
                if k == 7 { 120 } else { 1 }
            ))
        ),
    );
    let err = motions::load(&out_of_range, &model, TableOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("frame 7") && err.contains("mcp2_flexion") && err.contains("--clamp"),
        "{err}"
    );
    let clamped = motions::load(
        &out_of_range,
        &model,
        TableOptions {
            clamp: true,
            ..TableOptions::default()
        },
    )
    .unwrap();
    assert!(clamped.warnings.iter().any(|w| w.contains("clamped")));

    let nan = write(
        "nan.mot",
        format!(
            "{header}{}",
            rows(&|k| format!(
                "{:.2}\t{}\t0\n",
                k as f64 * 0.01,
                if k == 3 {
                    "NaN".to_string()
                } else {
                    "1".into()
                }
            ))
        ),
    );
    let err = motions::load(&nan, &model, TableOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("frame 3") && err.contains("mcp2_flexion"),
        "{err}"
    );

    let uneven = write(
        "uneven.mot",
        format!(
            "{header}{}",
            rows(&|k| format!(
                "{:.3}\t1\t0\n",
                k as f64 * 0.01 + if k > 12 { 0.005 } else { 0.0 }
            ))
        ),
    );
    let err = motions::load(&uneven, &model, TableOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("frame 13") && err.contains("step"), "{err}");

    let backwards = write(
        "back.mot",
        format!(
            "{header}{}",
            rows(&|k| format!("{:.2}\t1\t0\n", if k == 5 { 0.0 } else { k as f64 * 0.01 }))
        ),
    );
    let err = motions::load(&backwards, &model, TableOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("frame 5") && err.contains("increase"), "{err}");

    let csv = write(
        "deg.csv",
        format!(
            "time,mcp2_flexion\n{}",
            rows(&|k| format!("{},{}\n", k as f64 * 0.01, k))
        ),
    );
    let t = motions::load(
        &csv,
        &model,
        TableOptions {
            csv_in_degrees: true,
            ..TableOptions::default()
        },
    )
    .unwrap();
    assert!((t.q[19][j] - 19f64.to_radians()).abs() < 1e-12);
    let short = write("short.csv", "time,mcp2_flexion\n0,0\n0.01,0\n".to_string());
    assert!(motions::load(&short, &model, TableOptions::default())
        .unwrap_err()
        .to_string()
        .contains("at least 11"));
}

#[test]
fn motion_list_show_and_plot() {
    let run = manus(&["motion", "list"]);
    let list = text(&run.stdout);
    for name in ["open-close", "pinch", "writing", "shaving"] {
        assert!(list.contains(name), "{list}");
    }
    let run = manus(&["motion", "show", "open-close"]);
    let show = text(&run.stdout);
    assert!(
        show.contains("close 3") && show.contains("2.00 s"),
        "{show}"
    );
    // The phases the hand passes through are marked, the ones it stops at are not.
    let line = |phase: &str| {
        show.lines()
            .find(|l| l.contains(phase))
            .unwrap_or("")
            .to_string()
    };
    assert!(line("close 2").contains("(through)"), "{show}");
    assert!(!line("close 3").contains("(through)"), "{show}");
    let dir = tmp("plots");
    let run = manus(&[
        "motion",
        "plot",
        "--motion",
        "writing",
        "--mjcf",
        &myoarm_path(),
        "--dofs",
        "hand24",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    for f in ["angles.svg", "torques.svg"] {
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(svg.contains("<svg") && svg.contains("time [s]"));
    }
}

/// A necessary condition for the static optimisation to need no reserve torque on the
/// paper's movements: at every frame each DoF's inverse-dynamics torque is within the muscles'
/// capacity in that direction at that posture (sum of max(0, +-r) F(a = 1, L)). (Whether all
/// DoF can be served at once is the static optimisation's question.)
#[test]
fn hand38_torques_of_open_close_and_pinch_are_within_capacity_dof_by_dof() {
    use manus::kinematics::{inverse_dynamics, kinematics_at, DynamicsData, KinematicsData};
    use manus::muscle::MuscleConstants;
    let model = manus::anatomy::default_model();
    let params = manus::sim::muscle_params(&model);
    let c = MuscleConstants::PAPER;
    let mut kin = KinematicsData::new(&model);
    let mut dy = DynamicsData::new(&model);
    let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    for name in ["open-close", "pinch"] {
        let t = motions::load(name, &model, TableOptions::default()).unwrap();
        let mut worst = 0.0f64;
        let mut worst_at = String::new();
        for f in 0..t.n_frames() {
            kinematics_at(&model, &mut kin, &t.q[f]).unwrap();
            inverse_dynamics(&model, &kin, &mut dy, &t.qd[f], &t.qdd[f], &g, &t.loads[f]).unwrap();
            let at_length: Vec<f64> = params
                .iter()
                .enumerate()
                .map(|(m, p)| p.state(1.0, kin.muscle_length()[m], &c).force)
                .collect();
            let capacity = manus::optim::torque_capacity(kin.moment_arm(), &at_length);
            for (j, (up, down)) in capacity.iter().enumerate() {
                let tau = dy.torque()[j];
                let cap = if tau >= 0.0 { *up } else { *down };
                if tau.abs() / cap > worst {
                    worst = tau.abs() / cap;
                    worst_at = format!("{} at frame {f}", model.joint_name()[j]);
                }
                assert!(
                    tau.abs() < cap,
                    "{name} frame {f}: {} needs {tau} N m, capacity {cap}",
                    model.joint_name()[j]
                );
            }
        }
        eprintln!(
            "{name}: largest torque / capacity over frames and DoF = {worst:.3} ({worst_at})"
        );
    }
}
