//! Butterworth design and zero-phase filtering against scipy's numbers for the same designs
//! (tests/reference/scipy_butter.json, from tools/fixtures/emg_filters.py) and against the
//! defining properties of the response.

use manus_emg::filter::{butterworth, Band, DesignError};
use serde::Deserialize;

#[derive(Deserialize)]
struct Reference {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    order: usize,
    btype: String,
    freqs: Vec<f64>,
    fs: f64,
    b: Vec<f64>,
    a: Vec<f64>,
    #[serde(default)]
    input: Vec<f64>,
    #[serde(default)]
    filtfilt: Vec<f64>,
}

fn reference() -> Reference {
    serde_json::from_str(include_str!("reference/scipy_butter.json")).expect("reference parses")
}

fn band(c: &Case) -> Band {
    match c.btype.as_str() {
        "lowpass" => Band::LowPass(c.freqs[0]),
        "highpass" => Band::HighPass(c.freqs[0]),
        "bandpass" => Band::BandPass(c.freqs[0], c.freqs[1]),
        other => panic!("btype {other}"),
    }
}

/// The transfer-function coefficients equal scipy's. The tolerance is relative to the largest
/// coefficient: the polynomial coefficients of an 8th-order band-pass or a 6 Hz low-pass at
/// 2 kHz (poles within 0.02 of z = 1) come from products of nearly cancelling terms, and both
/// implementations round differently along the way; 1e-9 is ~1e6 ulp, far below any effect on
/// the response (the response itself is compared to 1e-9 below).
#[test]
fn designs_equal_scipy_butter() {
    for c in reference().cases {
        let sos = butterworth(c.order, band(&c), c.fs).expect(&c.name);
        let (b, a) = sos.to_ba();
        assert_eq!(b.len(), c.b.len(), "{}", c.name);
        let scale_b = c.b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let scale_a = c.a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (k, (x, y)) in b.iter().zip(&c.b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-9 * scale_b,
                "{}: b[{k}] {x} vs {y}",
                c.name
            );
        }
        for (k, (x, y)) in a.iter().zip(&c.a).enumerate() {
            assert!(
                (x - y).abs() <= 1e-9 * scale_a,
                "{}: a[{k}] {x} vs {y}",
                c.name
            );
        }
    }
}

/// Forward-backward filtering equals scipy's sosfiltfilt (odd extension, steady-state initial
/// conditions) sample by sample, ends included. Tolerance 1e-9 of the signal's amplitude (~1.6).
#[test]
fn filtfilt_equals_scipy_sosfiltfilt() {
    for c in reference()
        .cases
        .into_iter()
        .filter(|c| !c.input.is_empty())
    {
        let sos = butterworth(c.order, band(&c), c.fs).unwrap();
        let y = sos.filtfilt(&c.input).expect("long enough");
        assert_eq!(y.len(), c.filtfilt.len());
        let worst = y
            .iter()
            .zip(&c.filtfilt)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-9,
            "{}: worst |manus - scipy| = {worst:e}",
            c.name
        );
    }
}

/// The -3 dB points: a Butterworth filter's gain is 1/sqrt(2) exactly at its cut-off (both
/// edges of a band-pass), 1 in the pass band's centre, and falls at 20 n dB per decade.
#[test]
fn gain_is_half_power_at_the_cut_offs() {
    let fs = 2000.0;
    let half = std::f64::consts::FRAC_1_SQRT_2;
    for order in [1, 2, 4, 5] {
        let lp = butterworth(order, Band::LowPass(6.0), fs).unwrap();
        assert!((lp.gain_at(6.0, fs) - half).abs() < 1e-9, "order {order}");
        assert!((lp.gain_at(1e-6, fs) - 1.0).abs() < 1e-9);
        // A decade above (the bilinear warp is negligible at 60 Hz of 2 kHz): ~ -20 n dB.
        let db = 20.0 * lp.gain_at(60.0, fs).log10();
        assert!(
            (db + 20.0 * order as f64).abs() < 0.1 * order as f64,
            "order {order}: {db} dB"
        );
        let hp = butterworth(order, Band::HighPass(20.0), fs).unwrap();
        assert!((hp.gain_at(20.0, fs) - half).abs() < 1e-9);
        assert!((hp.gain_at(fs / 2.0 - 1e-6, fs) - 1.0).abs() < 1e-6);
        let bp = butterworth(order, Band::BandPass(20.0, 450.0), fs).unwrap();
        for f in [20.0, 450.0] {
            assert!(
                (bp.gain_at(f, fs) - half).abs() < 1e-9,
                "order {order} at {f} Hz"
            );
        }
        // The digital centre, where the pre-warped analog centre frequency lands.
        let warp = |f: f64| 2.0 * fs * (std::f64::consts::PI * f / fs).tan();
        let w0 = (warp(20.0) * warp(450.0)).sqrt();
        let f0 = fs / std::f64::consts::PI * (w0 / (2.0 * fs)).atan();
        assert!((bp.gain_at(f0, fs) - 1.0).abs() < 1e-9);
    }
}

/// Zero phase: filtering a symmetric pulse gives a symmetric result, peaked where the pulse is.
/// (A causal 4th-order 6 Hz low-pass would delay the peak by ~40 ms, 20 samples.)
#[test]
fn filtfilt_has_no_lag() {
    let fs = 500.0;
    let lp = butterworth(4, Band::LowPass(6.0), fs).unwrap();
    let n = 1001;
    let x: Vec<f64> = (0..n)
        .map(|k| {
            let t = (k as f64 - 500.0) / fs;
            (-(t * t) / (2.0 * 0.05f64.powi(2))).exp()
        })
        .collect();
    let y = lp.filtfilt(&x).unwrap();
    let peak = y
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    assert_eq!(peak, 500);
    let worst = (0..500)
        .map(|k| (y[500 - k] - y[500 + k]).abs())
        .fold(0.0, f64::max);
    // Not exactly symmetric: the backward pass starts from the forward output at the far end,
    // where the forward response to the pulse has decayed to ~1e-7 but not to 0 (measured
    // 3.4e-7 of a peak of about 0.3); a lag of even one sample would be ~1e-3.
    assert!(worst < 1e-5 * y[500], "worst asymmetry {worst:e}");
}

#[test]
fn impossible_designs_are_errors() {
    assert_eq!(
        butterworth(0, Band::LowPass(6.0), 500.0),
        Err(DesignError::Order(0))
    );
    assert!(matches!(
        butterworth(4, Band::LowPass(300.0), 500.0),
        Err(DesignError::Frequency { .. })
    ));
    assert!(matches!(
        butterworth(4, Band::BandPass(450.0, 20.0), 2000.0),
        Err(DesignError::Band { .. })
    ));
    assert!(matches!(
        butterworth(4, Band::LowPass(6.0), f64::NAN),
        Err(DesignError::SampleRate(_))
    ));
    let lp = butterworth(4, Band::LowPass(6.0), 500.0).unwrap();
    assert!(
        lp.filtfilt(&[1.0; 10]).is_none(),
        "shorter than the padding"
    );
}
