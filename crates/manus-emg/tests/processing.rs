//! The processing chain against signals with known truth, the recording checks, resampling and
//! the agreement metrics.

use manus_emg::metrics::{
    class_means, lag_of_max_correlation, onset_offset, pearson, rmse, spearman, vaf,
};
use manus_emg::process::{
    check, envelope, process, resample, ChannelMap, ChannelSpec, EmgError, Input, Normalise,
    Processing, Recording,
};
use manus_emg::synthetic::Generator;
use manus_emg::EmgToActivation;

const FS: f64 = 2000.0;

/// A smooth activation pattern with rest, a ramp and hold, a dip and a burst (4 s at 2 kHz).
fn pattern() -> Vec<f64> {
    let n = (4.0 * FS) as usize;
    let step = |t: f64, t0: f64, dur: f64| {
        let s = ((t - t0) / dur).clamp(0.0, 1.0);
        0.5 - 0.5 * (std::f64::consts::PI * s).cos()
    };
    (0..n)
        .map(|k| {
            let t = k as f64 / FS;
            0.05 + 0.55 * step(t, 0.5, 0.5) - 0.4 * step(t, 1.6, 0.3) + 0.7 * step(t, 2.4, 0.2)
                - 0.85 * step(t, 3.0, 0.4)
        })
        .collect()
}

fn recording(x: Vec<f64>) -> Recording {
    Recording {
        time: (0..x.len()).map(|k| k as f64 / FS).collect(),
        channels: vec![("emg".into(), x)],
    }
}

fn map(normalise: Normalise, shape: f64) -> ChannelMap {
    ChannelMap {
        sample_rate: FS,
        channels: vec![ChannelSpec {
            column: "emg".into(),
            muscle: "EDC".into(),
            input: Input::Raw,
            normalise,
            rail: None,
        }],
        processing: Processing {
            shape,
            ..Processing::default()
        },
    }
}

/// Known truth: synthetic sEMG generated from an activation (inverting eq. 3) and processed
/// back (band-pass 20-450 Hz, rectify, 6 Hz envelope, normalised to an MVC trial made by the
/// same generator, eq. 3) recovers the activation, for shape factors across eq. 3's domain.
/// (-3 itself is outside (-3, 0]; -2.99 stands for it.) The thresholds: r >= 0.95 (the acceptance's;
/// measured 0.989-0.996) and RMSE <= 0.06 (measured 0.028 at A = -2.99 to 0.045 at A = 0: the
/// 6 Hz envelope of band-limited noise keeps a ripple of a few per cent of u, which eq. 3
/// passes on unchanged when it is linear and compresses when A is strongly negative).
#[test]
fn processing_recovers_the_generating_activation() {
    let truth = pattern();
    for shape in [-2.99, -1.0, -0.01, 0.0] {
        let eq3 = EmgToActivation::new(shape).unwrap();
        let generator = Generator::default();
        let raw = generator.generate(&truth, &eq3).unwrap();
        // The MVC trial: full activation for 2 s, its envelope's mean over the middle second.
        let mvc_raw = Generator {
            seed: generator.seed ^ 0xffff,
            ..generator
        }
        .generate(&vec![1.0; (2.0 * FS) as usize], &eq3)
        .unwrap();
        let env = envelope(&mvc_raw, FS, &Processing::default()).unwrap();
        let mvc = env[(0.5 * FS) as usize..(1.5 * FS) as usize]
            .iter()
            .sum::<f64>()
            / FS;
        let out = process(&recording(raw), &map(Normalise::Mvc(mvc), shape)).unwrap();
        let got = &out[0].activation;
        let (r, e) = (pearson(&truth, got).unwrap(), rmse(&truth, got).unwrap());
        eprintln!(
            "A = {shape}: r = {r:.4}, RMSE = {e:.4}, clipped {:.4}",
            out[0].clipped
        );
        assert!(r >= 0.95, "A = {shape}: r = {r}");
        assert!(e <= 0.06, "A = {shape}: RMSE = {e}");
    }
}

#[test]
fn eq3_inverse_is_exact() {
    for shape in [-2.99, -1.0, -1e-9, 0.0] {
        let m = EmgToActivation::new(shape).unwrap();
        for k in 0..=20 {
            let a = k as f64 / 20.0;
            assert!(
                (m.activation(m.excitation(a)) - a).abs() < 1e-12,
                "A {shape} a {a}"
            );
        }
    }
}

#[test]
fn envelope_channels_skip_the_filters() {
    let x: Vec<f64> = (0..1000).map(|k| (k % 100) as f64).collect();
    let mut m = map(Normalise::TrialMax, 0.0);
    m.channels[0].input = Input::Envelope;
    let out = process(&recording(x.clone()), &m).unwrap();
    for (u, v) in out[0].excitation.iter().zip(&x) {
        assert!((u - v / 99.0).abs() < 1e-15);
    }
}

#[test]
fn bad_recordings_are_errors_naming_channel_and_time() {
    let good: Vec<f64> = (0..4000).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
    // Missing channel.
    let mut m = map(Normalise::TrialMax, -1.0);
    m.channels[0].column = "ch9".into();
    let e = process(&recording(good.clone()), &m).unwrap_err();
    assert!(matches!(&e, EmgError::MissingChannel { column, .. } if column == "ch9"));
    assert!(e.to_string().contains("emg"), "lists the available: {e}");
    // A NaN run.
    let mut x = good.clone();
    for v in &mut x[1000..1010] {
        *v = f64::NAN;
    }
    let e = check(&recording(x), &map(Normalise::TrialMax, -1.0)).unwrap_err();
    assert_eq!(
        e,
        EmgError::NonFinite {
            column: "emg".into(),
            time: 0.5,
            count: 10
        }
    );
    // Flat at the top for 0.1 s.
    let mut x = good.clone();
    for v in &mut x[2000..2200] {
        *v = 9.0;
    }
    let e = check(&recording(x.clone()), &map(Normalise::TrialMax, -1.0)).unwrap_err();
    match e {
        EmgError::Saturated {
            column,
            level,
            time,
            duration,
        } => {
            assert_eq!((column.as_str(), level, time), ("emg", 9.0, 1.0));
            assert!((duration - 0.1).abs() < 1e-9);
        }
        other => panic!("{other}"),
    }
    // With a rail below the flat part's level, values at the rail count.
    let mut m = map(Normalise::TrialMax, -1.0);
    m.channels[0].rail = Some(8.5);
    assert!(matches!(
        check(&recording(x), &m),
        Err(EmgError::Saturated { .. })
    ));
    // Wrong sample rate.
    let mut m = map(Normalise::TrialMax, -1.0);
    m.sample_rate = 1000.0;
    assert!(matches!(
        check(&recording(good.clone()), &m),
        Err(EmgError::SampleRate { measured, .. }) if (measured - FS).abs() < 1e-6
    ));
    // Time going backwards.
    let mut r = recording(good);
    r.time[7] = r.time[6];
    assert!(matches!(
        check(&r, &map(Normalise::TrialMax, -1.0)),
        Err(EmgError::Time { index: 7, .. })
    ));
}

#[test]
fn resampling_applies_the_delay_and_refuses_frames_outside() {
    let time: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
    let signal: Vec<f64> = time.iter().map(|t| 3.0 * t + 1.0).collect();
    let frames = [0.1, 0.255, 0.9];
    let got = resample(&time, &signal, &frames, 0.04).unwrap();
    for (g, t) in got.iter().zip(frames) {
        assert!((g - (3.0 * (t - 0.04) + 1.0)).abs() < 1e-12);
    }
    assert!(matches!(
        resample(&time, &signal, &[0.02], 0.04),
        Err(EmgError::OutOfRange { .. })
    ));
}

#[test]
fn metrics_on_known_signals() {
    let x: Vec<f64> = (0..500).map(|k| (k as f64 * 0.02).sin() + 1.5).collect();
    let y: Vec<f64> = x.iter().map(|v| 2.0 * v - 0.3).collect();
    assert!((pearson(&x, &y).unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(rmse(&x, &x), Some(0.0));
    assert_eq!(vaf(&x, &x), Some(1.0));
    assert_eq!(vaf(&x, &vec![0.0; 500]), Some(0.0));
    assert_eq!(pearson(&x, &vec![1.0; 500]), None);
    // A burst delayed by 7 samples lags by 7.
    let burst = |k: f64| (-((k - 250.0) / 20.0).powi(2)).exp();
    let b: Vec<f64> = (0..500).map(|k| burst(k as f64)).collect();
    let delayed: Vec<f64> = (0..500).map(|k| burst(k as f64 - 7.0)).collect();
    assert_eq!(lag_of_max_correlation(&b, &delayed, 50), Some(7));
    assert_eq!(lag_of_max_correlation(&delayed, &b, 50), Some(-7));
    // Onset and offset of a boxcar with a one-sample glitch before it.
    let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.001).collect();
    let mut s: Vec<f64> = t
        .iter()
        .map(|&t| if (0.3..0.7).contains(&t) { 1.0 } else { 0.0 })
        .collect();
    s[100] = 1.0;
    let (on, off) = onset_offset(&t, &s, 0.5, 0.02).unwrap();
    assert!(
        (on - 0.3).abs() < 1.5e-3 && (off - 0.7).abs() < 1.5e-3,
        "{on} {off}"
    );
    assert_eq!(onset_offset(&t, &vec![0.2; 1000], 0.5, 0.02), None);
    // Ranks with ties; class means.
    assert!(
        (spearman(&[1.0, 2.0, 2.0, 3.0], &[10.0, 20.0, 20.0, 30.0]).unwrap() - 1.0).abs() < 1e-12
    );
    assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
    assert_eq!(
        class_means(&[1.0, 3.0, 10.0, 20.0], &[2, 2, 1, 1]),
        vec![(1, 15.0), (2, 2.0)]
    );
}

#[test]
fn channel_maps_read_from_ron() {
    let m = ChannelMap::from_ron(
        r#"(sample_rate: 500.0, channels: [(column: "ch2", muscle: "EDC", input: Envelope)])"#,
    )
    .unwrap();
    assert_eq!(m.channels[0].normalise, Normalise::TrialMax);
    assert_eq!(m.processing, Processing::default());
    assert!(ChannelMap::from_ron("(sample_rate: 500.0, channels: [(column: 1)])").is_err());
}
