//! The library's front door, called as a program (or the Python module) calls it: model
//! sources, the pieces that moved out of the binary, and the errors' kinds.

use std::sync::Arc;

use manus::input::motions::{self, TableOptions};
use manus::sim::simulate::{SimConfig, Simulator};
use manus::{ErrorKind, ModelSource};

fn hand38() -> Arc<manus::anatomy::Model> {
    ModelSource::Default.load().unwrap().model
}

#[test]
fn joint_torques_are_the_simulators_inverse_dynamics() {
    let model = hand38();
    let t = motions::load("pinch", &model, TableOptions::default()).unwrap();
    let g = manus::nalgebra::Vector3::new(0.0, 0.0, -9.81);
    let tau = manus::sim::simulate::joint_torques(&model, &t, &g).unwrap();
    // Without settling: a frame whose DIP settled reports the settled posture's torques.
    let config = SimConfig {
        settle: false,
        ..SimConfig::default()
    };
    let trial = Simulator::new(Arc::clone(&model), config)
        .unwrap()
        .run(&t)
        .unwrap();
    for (k, f) in trial.frames.iter().enumerate() {
        assert_eq!(tau[k], f.torque, "frame {k}");
    }
    let bad = manus::nalgebra::Vector3::new(0.0, f64::NAN, 0.0);
    let err = manus::sim::simulate::joint_torques(&model, &t, &bad).unwrap_err();
    assert_eq!(manus::Error::from(err.clone()).kind(), ErrorKind::Input);
    assert!(err.to_string().contains("gravity"), "{err}");
}

#[test]
fn trial_statistics_agree_with_the_frames() {
    let model = hand38();
    let t = motions::load("open-close", &model, TableOptions::default()).unwrap();
    // Without the joint stops (the paper's formulation), so that the closed fist needs
    // reserves: with them, no frame of open-close does.
    let config = SimConfig {
        joint_stops: false,
        settle: false,
        ..SimConfig::default()
    };
    let trial = Simulator::new(model.clone(), config)
        .unwrap()
        .run(&t)
        .unwrap();
    // A muscle's series, its peak and its mean over a window, against the frames themselves.
    let edc = model.muscle_id("EDC").unwrap().index();
    let a = trial.series(|f| f.activation[edc]);
    assert_eq!(a.len(), trial.frames.len());
    let (t_peak, peak) = trial.peak(&a).unwrap();
    let k = trial.frames.iter().position(|f| f.time == t_peak).unwrap();
    assert_eq!(trial.frames[k].activation[edc], peak);
    assert!(a.iter().all(|x| *x <= peak) && a[..k].iter().all(|x| *x < peak));
    let window: Vec<f64> = trial
        .frames
        .iter()
        .filter(|f| f.time >= 0.5 - 1e-9 && f.time < 1.0 - 1e-9)
        .map(|f| f.activation[edc])
        .collect();
    assert_eq!(window.len(), 50);
    let mean = window.iter().sum::<f64>() / 50.0;
    assert!((trial.mean_over(&a, 0.5, 1.0) - mean).abs() <= 1e-15 * mean.abs().max(1.0));
    let c: f64 = trial.frames[k]
        .force
        .iter()
        .zip(model.muscle_f_max())
        .map(|(f, fm)| (f / fm) * (f / fm))
        .sum();
    assert!((trial.frames[k].criterion(&model) - c).abs() <= 1e-12 * c);
    let counts = trial.status_counts();
    assert_eq!(counts.values().sum::<usize>(), trial.frames.len());
    assert_eq!(
        counts.get("SolvedWithReserves").copied().unwrap_or(0),
        trial.frames_with_reserves()
    );
    let largest = trial.largest_reserve();
    for (j, r) in largest.iter().enumerate() {
        let by_hand = trial
            .frames
            .iter()
            .map(|f| f.reserve[j].abs())
            .fold(0.0, f64::max);
        assert_eq!(r.abs(), by_hand, "dof {j}");
    }
    let (_, dof, torque) = trial
        .worst_reserve()
        .expect("open-close without stops needs reserves");
    assert_eq!(torque.abs(), largest[dof].abs());
}

#[test]
fn a_procedure_is_a_preset_or_a_custom_transfer_never_both() {
    use manus::study::surgery::{choose, CustomTransfer};
    assert_eq!(choose(Some("eip-to-epl"), None).unwrap().name, "eip-to-epl");
    let err = choose(Some("eip-epl"), None).unwrap_err();
    assert!(
        err.to_string()
            .contains("the built-in ones are: eip-to-epl, radial-palsy, opponensplasty"),
        "{err}"
    );
    let custom = CustomTransfer {
        donor: "EIP".into(),
        recipient: "EPL".into(),
        motion: "thumb-extension".into(),
        ..CustomTransfer::default()
    };
    let p = choose(None, Some(custom.clone())).unwrap();
    assert_eq!(p.transfers(), vec![("EIP".to_string(), "EPL".to_string())]);
    assert!(matches!(
        choose(Some("eip-to-epl"), Some(custom)),
        Err(manus::common_error::CommonError::InvalidValue { .. })
    ));
    assert!(choose(None, None).is_err());
}

#[test]
fn moment_arm_reports_name_an_unknown_dof() {
    let model = hand38();
    let q = model.neutral_posture();
    let err = manus::present::moment_arms::report(&model, &q, Some(&("pip".into(), 9)), false)
        .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Input);
    assert!(err.to_string().contains("no DoF named `pip`"), "{err}");
    let csv = manus::present::moment_arms::report(&model, &q, None, true).unwrap();
    assert_eq!(csv.lines().count(), 1 + model.n_muscles());
}

#[test]
fn emg_activations_are_resampled_at_the_rate_with_the_delay() {
    use manus::emg::process::{ChannelMap, Recording};
    // One envelope channel, a ramp over 1 s at 1 kHz, trial-max normalised, linear map (A = 0),
    // 40 ms delay: the activation at t is the ramp at t - 0.04 over its maximum.
    let time: Vec<f64> = (0..1000).map(|k| k as f64 / 1000.0).collect();
    let ramp: Vec<f64> = time.iter().map(|t| 0.1 + t).collect();
    let file = manus::input::recording::EmgFile {
        recording: Recording {
            time: time.clone(),
            channels: vec![("ch1".into(), ramp.clone())],
        },
        labels: None,
    };
    let map = ChannelMap::from_ron(
        r#"(sample_rate: 1000.0, channels: [(column: "ch1", muscle: "EDC", input: Envelope)], processing: (shape: 0.0, delay: 0.04))"#,
    )
    .unwrap();
    let out = manus::input::recording::activations(&file, &map, 100.0, "test").unwrap();
    assert_eq!(out.table.columns, vec!["EDC".to_string()]);
    let max = ramp.iter().cloned().fold(0.0, f64::max);
    for (k, t) in out.table.time.iter().enumerate() {
        assert!(*t >= 0.04 - 1e-12 && *t <= 0.999 + 0.04 + 1e-12);
        let expected = (0.1 + (t - 0.04)) / max;
        assert!((out.table.rows[k][0] - expected).abs() < 1e-9, "t {t}");
    }
    let err = manus::input::recording::activations(&file, &map, 0.0, "test").unwrap_err();
    assert!(err.to_string().contains("--rate"), "{err}");
}

#[test]
fn config_and_loads_files_are_read_with_their_path_in_errors() {
    let dir = std::env::temp_dir().join(format!("manus-library-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config.ron");
    std::fs::write(&config, "(reserve_cost: Some(-1.0))").unwrap();
    let err = SimConfig::read(&config).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Input);
    assert!(err.to_string().contains("config.ron") && err.to_string().contains("reserve_cost"));
    let loads = dir.join("loads.ron");
    std::fs::write(
        &loads,
        r#"(loads: {"x": (load: SiteForce(site: "nowhere", force: (0.0, 0.0, 1.0)))})"#,
    )
    .unwrap();
    let err = manus::input::loads::read(&loads, &hand38()).unwrap_err();
    assert!(err.to_string().contains("loads.ron"), "{err}");
    let missing = manus::input::loads::read(&dir.join("none.ron"), &hand38()).unwrap_err();
    assert_eq!(missing.kind(), ErrorKind::Io);
    std::fs::remove_dir_all(&dir).unwrap();
}
