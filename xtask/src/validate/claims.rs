//! What the paper's failing claims would take (`cargo xtask validate`): each claim
//! that wants a muscle silent is tried on the model by removing that muscle (the lesion
//! `manus transfer` models, `Operation::Disable`) and running the movement again. Where the
//! muscles left balance every frame, the claim is a force distribution the model's mechanics
//! allow and the criterion does not choose; where they cannot, the frames that need reserves
//! say what the silent muscle is needed for.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use manus::anatomy::surgery::Operation;
use manus::anatomy::{compile, default_spec, Model};
use manus::input::motions::{self, TableOptions};
use manus::sim::simulate::{Frame, Trial};

use crate::validate::common::{column, simulate};

type Result<T> = std::result::Result<T, String>;

/// The default model without `muscle`, and `motion` run on it.
fn without(muscle: &str, motion: &str) -> Result<(Model, Trial)> {
    let spec = manus::study::surgery::operate(
        &default_spec(),
        &[Operation::Disable {
            muscle: muscle.to_string(),
        }],
    )
    .map_err(|e| e.to_string())?;
    let model = compile(&spec).map_err(|e| e.to_string())?;
    let t = motions::load(motion, &model, TableOptions::default()).map_err(|e| e.to_string())?;
    let trial = simulate(&model, &t)?;
    Ok((model, trial))
}

fn needs_reserves(f: &Frame) -> bool {
    f.reserve
        .iter()
        .any(|r| r.abs() > manus::optim::RESERVE_THRESHOLD)
}

/// The DoF names that need reserves on any of `frames`, with the largest |reserve| [mN m].
fn reserve_dofs(model: &Model, frames: &[&Frame]) -> String {
    let mut largest = vec![0.0f64; model.n_dof()];
    for f in frames {
        for (l, r) in largest.iter_mut().zip(&f.reserve) {
            *l = l.max(r.abs());
        }
    }
    let mut named: Vec<(f64, &str)> = largest
        .iter()
        .zip(model.joint_name())
        .filter(|(l, _)| **l > manus::optim::RESERVE_THRESHOLD)
        .map(|(l, n)| (*l, n.as_str()))
        .collect();
    named.sort_by(|a, b| b.0.total_cmp(&a.0));
    named
        .iter()
        .map(|(l, n)| format!("{n} {:.1}", l * 1e3))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Mean activation of `muscle` over the frames with time in [t0, t1).
fn mean_activation(model: &Model, trial: &Trial, muscle: &str, t0: f64, t1: f64) -> Result<f64> {
    let a = column(model, trial, muscle, |f, i| f.activation[i])?;
    Ok(trial.mean_over(&a, t0, t1))
}

/// One claim's lesion run: the movement without `muscle`, and what it says (markdown).
fn lesion(
    model: &Model,
    intact: &Trial,
    muscle: &str,
    motion: &str,
    metric: &str,
    metrics: &mut BTreeMap<String, f64>,
) -> Result<(Model, Trial, String)> {
    let (lesioned, trial) = without(muscle, motion)?;
    let short: Vec<&Frame> = trial.frames.iter().filter(|f| needs_reserves(f)).collect();
    metrics.insert(
        format!(
            "{metric}_without_{}_frames_with_reserves",
            muscle.to_lowercase()
        ),
        short.len() as f64,
    );
    let text = if short.is_empty() {
        let (c0, c1) = (
            intact.mean_criterion(model),
            trial.mean_criterion(&lesioned),
        );
        metrics.insert(
            format!("{metric}_without_{}_criterion_ratio", muscle.to_lowercase()),
            c1 / c0,
        );
        format!(
            "Without {muscle}, no frame of the {} needs reserves: the other muscles make the \
             movement alone, so a silent {muscle} is a force distribution the model allows. The \
             criterion does not choose it: its mean per frame rises from {c0:.3} to {c1:.3} \
             ({:+.0} %).",
            trial.frames.len(),
            100.0 * (c1 / c0 - 1.0)
        )
    } else {
        format!(
            "Without {muscle}, {} of {} frames need reserves (the largest, in mN m: {}): the \
             model cannot make the movement without it.",
            short.len(),
            trial.frames.len(),
            reserve_dofs(&lesioned, &short)
        )
    };
    Ok((lesioned, trial, text))
}

/// Time [s] and value of the largest activation of `muscle` in `trial`.
fn peak(model: &Model, trial: &Trial, muscle: &str) -> Result<(f64, f64)> {
    let a = column(model, trial, muscle, |f, i| f.activation[i])?;
    trial.peak(&a).ok_or("an empty trial".into())
}

/// The activation of `muscle` in `trial` at the frame nearest time `at` [s].
fn activation_at(model: &Model, trial: &Trial, muscle: &str, at: f64) -> Result<f64> {
    let a = column(model, trial, muscle, |f, i| f.activation[i])?;
    trial
        .frames
        .iter()
        .zip(a)
        .min_by(|x, y| (x.0.time - at).abs().total_cmp(&(y.0.time - at).abs()))
        .map(|(_, a)| a)
        .ok_or("an empty trial".into())
}

/// The section. `oc` and `pinch` are the default model's runs; `opening` and `closing` the
/// open-close windows [s]; `pinch_holds` the end of the pinch's first phase and the start of
/// its last [s] (the holds before and after it).
pub fn section(
    model: &Model,
    report: &mut String,
    metrics: &mut BTreeMap<String, f64>,
    (oc, pinch): (&Trial, &Trial),
    (opening, closing): ((f64, f64), (f64, f64)),
    pinch_holds: (f64, f64),
) -> Result<()> {
    let _ = writeln!(
        report,
        "### What the failing claims would take\n\n\
         Each claim that wants a muscle silent, tried on hand38 by removing that muscle (a \
         lesion, as `manus transfer` models one) and running the movement again with the \
         default configuration.\n"
    );

    // EI silent in open-close.
    let (m_eip, oc_eip, text) = lesion(model, oc, "EIP", "open-close", "open_close", metrics)?;
    let edc = |m: &Model, t: &Trial, (a, b): (f64, f64)| mean_activation(m, t, "EDC", a, b);
    let (edc_open, eip_open) = (
        edc(model, oc, opening)?,
        mean_activation(model, oc, "EIP", opening.0, opening.1)?,
    );
    let _ = writeln!(
        report,
        "- **EI silent in open-close.** {text} EDC, which then extends the index alone, goes \
         from {edc_open:.3} to {:.3} while the hand opens and from {:.3} to {:.3} while it \
         closes (its one force also pulls fingers 3-5 and the wrist, which their flexors then \
         hold). A sum of squares shares a task between two muscles that can do it; which of the \
         index's two extensors a hand uses is the nervous system's choice, and subjects differ \
         (surface EMG of index tapping: sometimes one, sometimes the other almost silent; \
         Leijnse et al. 2008, fixtures/models/README.md).\n  In surface EMG of the index's MCP \
         extension, EIP is the more active of the two when the index extends alone, the \
         index's EDC when all four fingers extend (J Hand Surg Eur, \
         doi:10.1177/17531934261416296, 2026, its abstract read here). With EIP in the roster, \
         EDC's mean while the hand opens is {edc_open:.3} and EIP's {eip_open:.3}: {}.",
        edc(&m_eip, &oc_eip, opening)?,
        edc(model, oc, closing)?,
        edc(&m_eip, &oc_eip, closing)?,
        if edc_open > eip_open {
            "EDC is the busier, as in those recordings"
        } else {
            "EIP is the busier, the reverse of those recordings"
        }
    );

    // EDC barely active in the pinch.
    let (_, _, text) = lesion(model, pinch, "EDC", "pinch", "pinch", metrics)?;
    let pinch_edc = |a: f64, b: f64| mean_activation(model, pinch, "EDC", a, b);
    let held = (pinch_edc(0.0, pinch_holds.0)? + pinch_edc(pinch_holds.1, f64::INFINITY)?) / 2.0;
    let between = pinch_edc(pinch_holds.0, pinch_holds.1)?;
    let (edc_t, edc_max) = peak(model, pinch, "EDC")?;
    let (eip_t, eip_max) = peak(model, pinch, "EIP")?;
    let _ = writeln!(
        report,
        "- **EDC barely active in the pinch.** {text} EDC's mean over the holds before and \
         after the pinch is {held:.3}, between them {between:.3}; its peak, {edc_max:.3}, is at \
         t = {edc_t:.2} s, and where EIP peaks under the tip force ({eip_max:.3}, t = \
         {eip_t:.2} s) EDC is at {:.3}.\n",
        activation_at(model, pinch, "EDC", eip_t)?,
    );
    Ok(())
}
