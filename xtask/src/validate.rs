//! `cargo xtask validate`: the paper's result figures, its physiological expectations, and the
//! comparison with a real forearm EMG recording, written to `target/validate/` and checked
//! against `fixtures/validation/thresholds.ron`.
//!
//! 1. Open-close and pinch on the default model (the `manus simulate` pipeline, default
//!    configuration): the index finger's forces, activations and fibre strains (the paper's
//!    Fig. 6, 7, 10-13) as SVG.
//! 2. The paper's expectations (section 6), each made measurable here and reported as pass or
//!    fail with its numbers; they are the paper's claims, not gates. Each claim that wants a
//!    muscle silent is also run with that muscle removed (`crate::validate_claims`).
//! 3. UniBo-INAIL (../shared/data/emg/unibo_inail/, skipped with a message when absent): each
//!    gesture simulated as an isometric hold with the load it implies
//!    (fixtures/validation/unibo_gestures.ron), the predicted per-class activations of ECU,
//!    EDC, FCR and FCU against the recording's per-class channel means, by rank agreement per
//!    channel under the listed channel order and under the best of the 24 channel orders; and
//!    each gesture's most active wrist, hand or finger muscle (the resting hand's is a metric).
//! 4. The metrics against the regression thresholds; any failure makes the task exit non-zero.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use manus::anatomy::{default_model, Model, DEFAULT_MODEL_RON};
use manus::emg::metrics::{class_means, spearman};
use manus::input::motion::{LoadSpec, MotionSpec, PhaseSpec};
use manus::input::motions::{self, TableOptions};
use manus::output::plot::time_series_svg;
use manus::output::results::INDEX_FINGER_MUSCLES;
use manus::sim::simulate::{SimConfig, Simulator, Trial};
use serde::Deserialize;

type Result<T> = std::result::Result<T, String>;

/// The paper's word "active" / "near zero" made a number: 5% activation. Resting surface EMG of
/// forearm muscles is a few per cent of MVC, so below 5% a muscle is indistinguishable from rest
/// in the paper's Fig. 14-16 style comparisons.
const ACTIVE: f64 = 0.05;

const RECORDING: &str = "emg/unibo_inail/user_1_day_1_posture_1.csv";
/// The dataset's listed muscles, in the listed channel order (ch1..ch4); the order is not
/// verified (the data README says so).
const LISTED: [&str; 4] = ["ECU", "EDC", "FCR", "FCU"];
const CHANNELS: [&str; 4] = ["ch1", "ch2", "ch3", "ch4"];

#[derive(Debug, Deserialize)]
struct Gesture {
    label: i64,
    name: String,
    posture: BTreeMap<String, f64>,
    loads: BTreeMap<String, LoadSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Threshold {
    metric: String,
    #[serde(default)]
    min: Option<f64>,
    #[serde(default)]
    max: Option<f64>,
    why: String,
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the workspace")
        .to_path_buf()
}

/// FNV-1a 64 of a file's bytes: identifies the exact input in the report (not a security hash).
fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A movement on a model with the default configuration (also for `edc_split`, `pinch_reach`).
pub(crate) fn simulate(
    model: &Model,
    motion: &manus::input::trajectory::Trajectory,
) -> Result<Trial> {
    let mut sim = Simulator::new(model.clone(), SimConfig::default()).map_err(|e| e.to_string())?;
    sim.run(motion).map_err(|e| e.to_string())
}

pub(crate) fn column(
    model: &Model,
    trial: &Trial,
    muscle: &str,
    get: fn(&manus::sim::simulate::Frame, usize) -> f64,
) -> Result<Vec<f64>> {
    let i = model
        .muscle_id(muscle)
        .ok_or(format!("the default model has no {muscle}"))?
        .index();
    Ok(trial.frames.iter().map(|f| get(f, i)).collect())
}

/// Mean of `v` over frames whose time is in [t0, t1).
pub(crate) fn mean_in(trial: &Trial, v: &[f64], t0: f64, t1: f64) -> f64 {
    let (s, n) = trial
        .frames
        .iter()
        .zip(v)
        .filter(|(f, _)| f.time >= t0 - 1e-9 && f.time < t1 - 1e-9)
        .fold((0.0, 0usize), |(s, n), (_, x)| (s + x, n + 1));
    s / n.max(1) as f64
}

/// [start, end) of the phases whose names start with `prefix`.
fn phase_window(spec: &MotionSpec, prefix: &str) -> (f64, f64) {
    let mut t = 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &spec.phases {
        if p.name.starts_with(prefix) {
            lo = lo.min(t);
            hi = hi.max(t + p.duration);
        }
        t += p.duration;
    }
    (lo, hi)
}

pub fn run() -> Result<()> {
    let repo = repo();
    let out = repo.join("target/validate");
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let model = default_model();
    let mut metrics: BTreeMap<String, f64> = BTreeMap::new();
    let mut report = String::new();
    let _ = writeln!(report, "# manus validation report\n");
    let _ = writeln!(
        report,
        "Generated by `cargo xtask validate` (xtask/src/validate.rs). Default model and \
         configuration (static optimisation p = 2, bounds from the muscle model, reserves at cost {:e}).\n",
        manus::optim::DEFAULT_RESERVE_COST
    );
    let mut inputs = vec![(
        "fixtures/models/hand38.ron".to_string(),
        fnv1a(DEFAULT_MODEL_RON.as_bytes()),
    )];

    // 1-2. The paper's movements.
    let _ = writeln!(
        report,
        "## The paper's movements (index finger, Fig. 6, 7, 10-13)\n"
    );
    let mut figures = Vec::new();
    let mut trials = BTreeMap::new();
    for name in ["open-close", "pinch"] {
        let spec = motions::builtin(name).ok_or(format!("no built-in {name}"))?;
        let t = motions::load(name, &model, TableOptions::default()).map_err(|e| e.to_string())?;
        let trial = simulate(&model, &t)?;
        let time: Vec<f64> = trial.frames.iter().map(|f| f.time).collect();
        let (fig_f, fig_a, fig_s) = match name {
            "open-close" => ("fig6", "fig10", "fig11"),
            _ => ("fig7", "fig12", "fig13"),
        };
        for (fig, what, unit, get) in [
            (
                fig_f,
                "forces",
                "force [N]",
                (|f, i| f.force[i]) as fn(&manus::sim::simulate::Frame, usize) -> f64,
            ),
            (fig_a, "activations", "activation", |f, i| f.activation[i]),
            (fig_s, "fibre strains", "fibre strain", |f, i| f.strain[i]),
        ] {
            let mut series = Vec::new();
            for m in INDEX_FINGER_MUSCLES {
                series.push((m.to_string(), column(&model, &trial, m, get)?));
            }
            let svg = time_series_svg(
                &format!(
                    "{name}: index finger muscle {what} (paper {})",
                    fig.replace("fig", "Fig. ")
                ),
                unit,
                &time,
                &series,
            )
            .map_err(|e| e.to_string())?;
            let file = format!(
                "{fig}_{}_{}.svg",
                name.replace('-', "_"),
                what.replace(' ', "_")
            );
            std::fs::write(out.join(&file), svg).map_err(|e| e.to_string())?;
            figures.push(file);
        }
        trials.insert(name, (spec, trial));
    }
    for f in &figures {
        let _ = writeln!(report, "- [{f}]({f})");
    }
    let _ = writeln!(
        report,
        "\nFig. 14-16 (predicted against EMG-derived activation of EDC, FDS and EI during \
         open-close and pinch) are not drawn: no EMG recording of those movements is available \
         here (the UniBo-INAIL recording below has isometric gestures, and no FDS or EI channel).\n"
    );

    let (oc_spec, oc) = &trials["open-close"];
    let (_, pinch) = &trials["pinch"];
    let act = |trial: &Trial, m: &str| column(&model, trial, m, |f, i| f.activation[i]);
    let (close0, close1) = phase_window(oc_spec, "close");
    let (open0, open1) = phase_window(oc_spec, "open");
    let oc_edc = act(oc, "EDC")?;
    let oc_eip = act(oc, "EIP")?;
    let pinch_eip = act(pinch, "EIP")?;
    let pinch_edc = act(pinch, "EDC")?;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    metrics.insert(
        "open_close_edc_mean_opening".into(),
        mean_in(oc, &oc_edc, open0, open1),
    );
    metrics.insert(
        "open_close_edc_mean_closing".into(),
        mean_in(oc, &oc_edc, close0, close1),
    );
    metrics.insert("open_close_eip_max".into(), max(&oc_eip));
    // The open holds: the movement's first and last phases (0-0.3 s and 1.7-2.0 s).
    let total: f64 = oc_spec.phases.iter().map(|p| p.duration).sum();
    let (first, last) = (
        oc_spec.phases.first().map_or(0.0, |p| p.duration),
        oc_spec.phases.last().map_or(0.0, |p| p.duration),
    );
    let open_hold = |trial: &Trial, v: &[f64]| {
        (mean_in(trial, v, 0.0, first) + mean_in(trial, v, total - last, total + 1.0)) / 2.0
    };
    metrics.insert("open_close_eip_open_hold".into(), open_hold(oc, &oc_eip));
    // The same without the joint stops (the paper's formulation), for the report's text.
    let unstopped = {
        let t = motions::load("open-close", &model, TableOptions::default())
            .map_err(|e| e.to_string())?;
        let config = SimConfig {
            joint_stops: false,
            settle: false,
            ..SimConfig::default()
        };
        let mut sim = Simulator::new(model.clone(), config).map_err(|e| e.to_string())?;
        sim.run(&t).map_err(|e| e.to_string())?
    };
    metrics.insert(
        "open_close_eip_open_hold_without_stops".into(),
        open_hold(&unstopped, &act(&unstopped, "EIP")?),
    );
    metrics.insert(
        "open_close_eip_mean".into(),
        oc_eip.iter().sum::<f64>() / oc_eip.len().max(1) as f64,
    );
    metrics.insert("pinch_eip_max".into(), max(&pinch_eip));
    metrics.insert("pinch_edc_max".into(), max(&pinch_edc));
    metrics.insert(
        "pinch_largest_activation".into(),
        pinch
            .frames
            .iter()
            .flat_map(|f| f.activation.iter().copied())
            .fold(0.0, f64::max),
    );
    let with_reserves = |t: &Trial| {
        t.frames
            .iter()
            .filter(|f| {
                f.reserve
                    .iter()
                    .any(|r| r.abs() > manus::optim::RESERVE_THRESHOLD)
            })
            .count() as f64
    };
    metrics.insert("open_close_frames_with_reserves".into(), with_reserves(oc));
    metrics.insert("pinch_frames_with_reserves".into(), with_reserves(pinch));

    // Each reserve frame's certificate (manus_optim::reach): the reserves are proven needed.
    let diagnoses = manus::sim::diagnosis::diagnose_reserves(oc, usize::MAX);
    metrics.insert(
        "open_close_frames_proven_to_need_reserves".into(),
        diagnoses
            .iter()
            .filter(|d| d.reach.certified_bound > manus::optim::RESERVE_THRESHOLD)
            .count() as f64,
    );
    metrics.insert(
        "open_close_frames_geometry_limited".into(),
        diagnoses
            .iter()
            .filter(|d| d.cause == manus::optim::ReachCause::Geometry)
            .count() as f64,
    );

    let _ = writeln!(report, "## The paper's expectations (section 6)\n");
    let _ = writeln!(
        report,
        "The paper's words made measurable: \"active\" means an activation of at least {ACTIVE} and \
         \"near zero\" / \"barely active\" below it (resting forearm sEMG is a few per cent of MVC). \
         These are the paper's claims about the hand, checked on our model; a failure is reported, \
         not hidden, and does not fail the task.\n"
    );
    let _ = writeln!(report, "| claim | measured | result |\n|---|---|---|");
    let m = |k: &str| metrics[k];
    let claims = [
        (
            "open-close: EDC is active while the fingers extend (mean over the opening phases >= 0.05)",
            format!(
                "mean EDC activation opening {:.3}",
                m("open_close_edc_mean_opening"),
            ),
            m("open_close_edc_mean_opening") >= ACTIVE,
        ),
        (
            "open-close: EI stays near zero (max < 0.05)",
            format!("max EIP activation {:.3}", m("open_close_eip_max")),
            m("open_close_eip_max") < ACTIVE,
        ),
        (
            "pinch: EI is active (max >= 0.05)",
            format!("max EIP activation {:.3}", m("pinch_eip_max")),
            m("pinch_eip_max") >= ACTIVE,
        ),
        (
            "pinch: EDC is barely active (max < 0.05)",
            format!("max EDC activation {:.3}", m("pinch_edc_max")),
            m("pinch_edc_max") < ACTIVE,
        ),
    ];
    let mut claim_lines = Vec::new();
    for (claim, measured, ok) in &claims {
        let verdict = if *ok { "pass" } else { "**fail**" };
        let _ = writeln!(report, "| {claim} | {measured} | {verdict} |");
        claim_lines.push(format!(
            "{}: {claim} ({measured})",
            if *ok { "pass" } else { "FAIL" }
        ));
    }
    // A stricter reading of the first claim, which this report checked as the claim until
    // 2026-12-24: the paper says EDC is activated during the opening and the closing "in order
    // to extend the long four fingers", not that it is busier opening than closing.
    let (opening, closing) = (
        m("open_close_edc_mean_opening"),
        m("open_close_edc_mean_closing"),
    );
    let _ = writeln!(
        report,
        "\nA stricter reading of the first claim, checked as the claim until 2026-12-24 (the \
         paper says EDC is activated during the opening and the closing \"in order to extend \
         the long four fingers\", not that it is busier opening than closing): EDC's mean \
         opening {opening:.3}, closing {closing:.3}, {}. The movement opens through the \
         postures it closed through, and the static problem has no force-velocity relation \
         (nor the paper's), so the two phases differ only by the joints' damping, whose sign \
         turns with the motion (fixtures/models/README.md, \"Why EDC is busier closing than \
         opening\").",
        if opening > closing {
            "busier opening"
        } else {
            "busier closing: this reading fails"
        }
    );
    // Where EIP peaks: in the closing (the first half of the movement) or at the release
    // into the open hold, each with its account.
    let peak = &oc.frames[(0..oc_eip.len())
        .max_by(|&a, &b| oc_eip[a].total_cmp(&oc_eip[b]))
        .unwrap_or(0)];
    let pip2 = model
        .joint_id("pm2_flexion")
        .map_or(0.0, |j| peak.q[j.index()]);
    let peak_account = if peak.time < total / 2.0 {
        format!(
            "EIP's peak ({:.3} at t = {:.2} s, index PIP at {:.0} deg) is in the closing, a frame \
             the muscles balance without reserves: with the DIP's dorsal band slack there, \
             nothing passive resists the DIP flexion FDP2 brings with the PIP's, and EIP and PI1 \
             take it back (fixtures/validation/thresholds.ron, open_close_eip_mean). The release \
             into the open hold, the peak until the DIPs could settle on their palmar plates, \
             no longer is (fixtures/models/README.md, \"Settling DIPs\").",
            m("open_close_eip_max"),
            peak.time,
            pip2.to_degrees()
        )
    } else {
        format!(
            "EIP's peak ({:.3} at t = {:.2} s) is at the release into the open hold, a frame the \
             muscles balance without reserves, where the fingers still extend and their passive \
             damping asks the index for DIP extension at about half its PIP extension, less than \
             any of its hood muscles gives per newton: the optimum co-contracts EIP and PI1 \
             against FDP2, the one DIP flexor (fixtures/models/README.md, \"The release into the \
             open hold\").",
            m("open_close_eip_max"),
            peak.time
        )
    };
    let _ = writeln!(
        report,
        "\nWhy the model can disagree: hand38 still needs reserve torque at finger joints on {} of \
         {} open-close frames (fixtures/models/README.md, \"Reserve torques\"). On {} of them a \
         certificate proves that no forces within the bounds make the torques (at least 0.1 mN m \
         of reserve is needed whatever the solver), and on {} the gap is one of geometry: at \
         least half of it stays with muscles a thousand times stronger. The claims that fail do \
         not fail there. {peak_account} In the open hold itself, where the fingers rest \
         on their PIP and DIP stops, EIP is at {:.3} ({:.3} without the stops and settling: \
         fixtures/models/README.md, \"The index at the open hold\" and \"Joint stops\").\n",
        m("open_close_frames_with_reserves"),
        oc.frames.len(),
        m("open_close_frames_proven_to_need_reserves"),
        m("open_close_frames_geometry_limited"),
        m("open_close_eip_open_hold"),
        m("open_close_eip_open_hold_without_stops"),
    );

    let (pinch_spec, _) = &trials["pinch"];
    let pinch_total: f64 = pinch_spec.phases.iter().map(|p| p.duration).sum();
    crate::validate_claims::section(
        &model,
        &mut report,
        &mut metrics,
        (oc, pinch),
        ((open0, open1), (close0, close1)),
        (
            pinch_spec.phases.first().map_or(0.0, |p| p.duration),
            pinch_total - pinch_spec.phases.last().map_or(0.0, |p| p.duration),
        ),
    )?;

    // The finger mechanics: moment arms, passive curves, force capacity, hand42.
    let claims_on = |m: &Model| -> Result<[f64; 5]> {
        let oc_t =
            motions::load("open-close", m, TableOptions::default()).map_err(|e| e.to_string())?;
        let pi_t = motions::load("pinch", m, TableOptions::default()).map_err(|e| e.to_string())?;
        let (oc, pi) = (simulate(m, &oc_t)?, simulate(m, &pi_t)?);
        let a = |t: &Trial, name: &str| column(m, t, name, |f, i| f.activation[i]);
        let (edc, eip) = (a(&oc, "EDC")?, a(&oc, "EIP")?);
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        Ok([
            mean_in(&oc, &edc, open0, open1),
            mean_in(&oc, &edc, close0, close1),
            max(&eip),
            max(&a(&pi, "EIP")?),
            max(&a(&pi, "EDC")?),
        ])
    };
    crate::validate_fingers::section(&out, &mut report, &mut metrics, &claims_on)?;

    // 3. UniBo-INAIL.
    let shared = repo.join("../shared/data");
    let recording = shared.join(RECORDING);
    let _ = writeln!(
        report,
        "## UniBo-INAIL forearm EMG: per-gesture activation patterns\n"
    );
    if recording.is_file() {
        unibo(
            &model,
            &repo,
            &recording,
            &mut report,
            &mut metrics,
            &mut inputs,
        )?;
    } else {
        let msg = format!(
            "skipped: {} is not there (the recording is read from ../shared beside the checkout and never copied into the repository)",
            recording.display()
        );
        eprintln!("{msg}");
        let _ = writeln!(report, "{msg}\n");
    }

    // 4. Thresholds.
    let thresholds_path = repo.join("fixtures/validation/thresholds.ron");
    let text = std::fs::read_to_string(&thresholds_path)
        .map_err(|e| format!("{}: {e}", thresholds_path.display()))?;
    inputs.push((
        "fixtures/validation/thresholds.ron".into(),
        fnv1a(text.as_bytes()),
    ));
    let thresholds: Vec<Threshold> =
        ron::from_str(&text).map_err(|e| format!("{}: {e}", thresholds_path.display()))?;
    let _ = writeln!(
        report,
        "## Regression thresholds (fixtures/validation/thresholds.ron)\n"
    );
    let _ = writeln!(
        report,
        "| metric | value | bound | result | why |\n|---|---|---|---|---|"
    );
    let mut failures = Vec::new();
    for t in &thresholds {
        let Some(&v) = metrics.get(&t.metric) else {
            if t.metric.starts_with("unibo_") && !recording.is_file() {
                let _ = writeln!(report, "| {} | (skipped) | | | {} |", t.metric, t.why);
                continue;
            }
            return Err(format!(
                "thresholds.ron names `{}`, which validate does not compute",
                t.metric
            ));
        };
        let ok = t.min.is_none_or(|lo| v >= lo) && t.max.is_none_or(|hi| v <= hi);
        let bound = match (t.min, t.max) {
            (Some(lo), Some(hi)) => format!("[{lo}, {hi}]"),
            (Some(lo), None) => format!(">= {lo}"),
            (None, Some(hi)) => format!("<= {hi}"),
            (None, None) => "(none)".into(),
        };
        let _ = writeln!(
            report,
            "| {} | {v:.4} | {bound} | {} | {} |",
            t.metric,
            if ok { "ok" } else { "**regressed**" },
            t.why
        );
        if !ok {
            failures.push(format!("{} = {v:.4}, bound {bound}", t.metric));
        }
    }
    let _ = writeln!(report, "\n## Inputs (FNV-1a 64 of each file)\n");
    for (name, hash) in &inputs {
        let _ = writeln!(report, "- `{name}`: {hash}");
    }
    let _ = writeln!(report, "\n## All metrics\n");
    for (k, v) in &metrics {
        let _ = writeln!(report, "- {k}: {v:.6}");
    }
    std::fs::write(out.join("report.md"), &report).map_err(|e| e.to_string())?;
    for line in &claim_lines {
        println!("{line}");
    }
    println!("wrote {}", out.join("report.md").display());
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("metrics regressed: {}", failures.join("; ")))
    }
}

fn unibo(
    model: &Model,
    repo: &Path,
    recording: &Path,
    report: &mut String,
    metrics: &mut BTreeMap<String, f64>,
    inputs: &mut Vec<(String, String)>,
) -> Result<()> {
    let bytes = std::fs::read(recording).map_err(|e| format!("{}: {e}", recording.display()))?;
    inputs.push((format!("../shared/data/{RECORDING}"), fnv1a(&bytes)));
    let file = manus::input::recording::read(recording).map_err(|e| e.to_string())?;
    let labels = file
        .labels
        .as_ref()
        .ok_or("the recording has no label column")?;
    // The measured per-class means of each channel (the envelopes as recorded: ranks across
    // classes do not depend on a channel's scale).
    let mut measured: Vec<Vec<(i64, f64)>> = Vec::new();
    for ch in CHANNELS {
        let (_, x) = file
            .recording
            .channels
            .iter()
            .find(|(n, _)| n == ch)
            .ok_or(format!("the recording has no channel {ch}"))?;
        measured.push(class_means(x, labels));
    }
    let gestures_path = repo.join("fixtures/validation/unibo_gestures.ron");
    let text = std::fs::read_to_string(&gestures_path).map_err(|e| e.to_string())?;
    inputs.push((
        "fixtures/validation/unibo_gestures.ron".into(),
        fnv1a(text.as_bytes()),
    ));
    let gestures: Vec<Gesture> =
        ron::from_str(&text).map_err(|e| format!("{}: {e}", gestures_path.display()))?;
    // Predicted: mean activation over each hold, per listed muscle; and the most active muscle
    // of the wrist, hand and fingers (any muscle crossing a DoF beyond the elbow and forearm:
    // a resting hand should have none much above the few per cent of resting EMG; the elbow's
    // are left out, since the roster has no biceps or brachialis and BRD holds the forearm).
    let mut predicted: Vec<[f64; 4]> = Vec::new();
    let mut most_active: Vec<(f64, String)> = Vec::new();
    for g in &gestures {
        let spec = MotionSpec {
            name: format!("unibo {}", g.name),
            description: String::new(),
            dt: 0.01,
            base: BTreeMap::from([
                ("elbow_flexion".to_string(), 90.0),
                ("pro_sup".to_string(), 0.0),
                ("deviation".to_string(), 0.0),
                ("flexion".to_string(), 0.0),
            ]),
            postures: BTreeMap::from([("gesture".to_string(), g.posture.clone())]),
            loads: g.loads.clone(),
            phases: ["reach", "hold"]
                .iter()
                .map(|n| PhaseSpec {
                    name: n.to_string(),
                    duration: 0.5,
                    to: "gesture".into(),
                    loads: g.loads.keys().map(|k| (k.clone(), 1.0)).collect(),
                    through: false,
                })
                .collect(),
        };
        let t = motions::compile(&spec, model).map_err(|e| format!("{}: {e}", g.name))?;
        let trial = simulate(model, &t)?;
        let mut row = [0.0; 4];
        for (k, m) in LISTED.iter().enumerate() {
            let v = column(model, &trial, m, |f, i| f.activation[i])?;
            row[k] = mean_in(&trial, &v, 0.5, 1.01);
        }
        predicted.push(row);
        let mut top = (f64::NEG_INFINITY, String::new());
        let last = trial.frames.last().ok_or("an empty hold")?;
        let arm_only = ["elbow_flexion", "pro_sup"];
        for (i, m) in model.muscle_name().iter().enumerate() {
            let beyond = (0..model.n_dof()).any(|j| {
                !arm_only.contains(&model.joint_name()[j].as_str())
                    && last.moment_arm[(j, i)].abs() > 1e-6
            });
            if !beyond {
                continue;
            }
            let v = column(model, &trial, m, |f, i| f.activation[i])?;
            let a = mean_in(&trial, &v, 0.5, 1.01);
            if a > top.0 {
                top = (a, m.clone());
            }
        }
        most_active.push(top);
    }
    let classes: Vec<i64> = gestures.iter().map(|g| g.label).collect();
    let measured_at = |ch: usize| -> Result<Vec<f64>> {
        classes
            .iter()
            .map(|c| {
                measured[ch]
                    .iter()
                    .find(|(l, _)| l == c)
                    .map(|(_, v)| *v)
                    .ok_or(format!("the recording has no class {c}"))
            })
            .collect()
    };
    let _ = writeln!(
        report,
        "Each gesture simulated as a 0.5 s isometric hold with the load it implies \
         (fixtures/validation/unibo_gestures.ron); predicted = mean activation over the hold, \
         measured = the class mean of each channel's envelope (subject 1, day 1, posture 1). The \
         dataset's class order (rest, power grip, 2- and 3-finger pinch, pointing, open hand) is \
         presumed to be labels 1-6, and its channel order is not verified.\n"
    );
    let _ = writeln!(
        report,
        "| class | gesture | ECU | EDC | FCR | FCU | ch1 | ch2 | ch3 | ch4 | most active (wrist, hand, fingers) |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let meas: Vec<Vec<f64>> = (0..4).map(measured_at).collect::<Result<_>>()?;
    for (k, g) in gestures.iter().enumerate() {
        let _ = writeln!(
            report,
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} | {:.0} | {:.0} | {:.0} | {} {:.3} |",
            g.label,
            g.name,
            predicted[k][0],
            predicted[k][1],
            predicted[k][2],
            predicted[k][3],
            meas[0][k],
            meas[1][k],
            meas[2][k],
            meas[3][k],
            most_active[k].1,
            most_active[k].0
        );
    }
    if let Some(k) = gestures.iter().position(|g| g.name == "rest") {
        metrics.insert(
            "unibo_rest_largest_hand_activation".into(),
            most_active[k].0,
        );
    }
    // The figure: per listed muscle, the model's activation and its channel's envelope over the
    // six gestures, each scaled to its largest class mean (ranks are what is compared).
    {
        use manus::output::plot::{styled_xy_svg, Dash};
        let scaled = |v: Vec<f64>| {
            let top = v.iter().copied().fold(0.0f64, f64::max);
            v.into_iter()
                .map(|x| if top > 0.0 { x / top } else { 0.0 })
                .collect::<Vec<f64>>()
        };
        let lines: Vec<(String, Vec<f64>, usize, Dash)> = (0..4)
            .flat_map(|k| {
                [
                    (
                        format!("{} model", LISTED[k]),
                        scaled(predicted.iter().map(|r| r[k]).collect()),
                        k,
                        Dash::Solid,
                    ),
                    (
                        format!("{} ({}) EMG", CHANNELS[k], LISTED[k]),
                        scaled(meas[k].clone()),
                        k,
                        Dash::Dashed,
                    ),
                ]
            })
            .collect();
        let styled = manus::output::plot::styled(&lines);
        let x: Vec<f64> = classes.iter().map(|&c| c as f64).collect();
        let svg = styled_xy_svg(
            "UniBo-INAIL: model activation and EMG envelope per gesture (each scaled to its largest)",
            "gesture: 1 rest, 2 power grip, 3 2-finger pinch, 4 3-finger pinch, 5 pointing, 6 open hand",
            "relative to the largest gesture",
            &x,
            &styled,
        )
        .map_err(|e| e.to_string())?;
        std::fs::write(repo.join("target/validate/unibo_gestures.svg"), svg)
            .map_err(|e| e.to_string())?;
        let _ = writeln!(
            report,
            "\n`unibo_gestures.svg`: each listed muscle's predicted activation (solid) and its channel's \
             envelope (dashed) over the six gestures, each scaled to its largest class mean.\n"
        );
    }
    let pred_col = |m: usize| -> Vec<f64> { predicted.iter().map(|r| r[m]).collect() };
    let rho = |m: usize, ch: usize| spearman(&pred_col(m), &meas[ch]).unwrap_or(0.0);
    // Listed order: ch k is LISTED[k].
    let listed: Vec<f64> = (0..4).map(|k| rho(k, k)).collect();
    let listed_mean = listed.iter().sum::<f64>() / 4.0;
    // Best of the 24 assignments of the four muscles to the four channels.
    let mut best = (f64::NEG_INFINITY, [0usize; 4]);
    for a in 0..4 {
        for b in 0..4 {
            for c in 0..4 {
                for d in 0..4 {
                    let p = [a, b, c, d];
                    if (0..4).any(|i| (i + 1..4).any(|j| p[i] == p[j])) {
                        continue;
                    }
                    let s = (0..4).map(|ch| rho(p[ch], ch)).sum::<f64>() / 4.0;
                    if s > best.0 {
                        best = (s, p);
                    }
                }
            }
        }
    }
    let _ = writeln!(
        report,
        "\nRank agreement (Spearman's rho over the six classes) per channel:\n\n| channel | listed muscle | rho (listed order) | best order's muscle | rho (best order) |\n|---|---|---|---|---|"
    );
    for ch in 0..4 {
        let _ = writeln!(
            report,
            "| {} | {} | {:.3} | {} | {:.3} |",
            CHANNELS[ch],
            LISTED[ch],
            listed[ch],
            LISTED[best.1[ch]],
            rho(best.1[ch], ch)
        );
    }
    let _ = writeln!(
        report,
        "\nMean rho: listed order {listed_mean:.3}; best of the 24 channel orders {:.3}. The best order is \
         chosen on these same data, so its value is optimistic (the maximum of 24 correlated \
         scores); it says which assignment the model's patterns favour, not that it is right.\n",
        best.0
    );
    metrics.insert("unibo_mean_spearman_listed_order".into(), listed_mean);
    metrics.insert("unibo_mean_spearman_best_order".into(), best.0);
    for ch in 0..4 {
        metrics.insert(
            format!("unibo_spearman_listed_{}", LISTED[ch].to_lowercase()),
            listed[ch],
        );
    }
    Ok(())
}
