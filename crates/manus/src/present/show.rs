//! What `manus view` and `manus transfer --view` show: a movement simulated here or a result
//! folder read back, and a tendon-transfer study's three hands side by side, each as one page
//! of [`crate::output::view`].

use std::path::Path;
use std::sync::Arc;

use crate::anatomy::Model;
use crate::output::view::{from_results, page, Recorder};

/// `manus view`: the page of `motion` simulated on `model` with `config`, or of the result
/// folder `results` (checked against the model, and against `motion`'s frame count when both
/// are given). Returns the page and the warnings of reading the motion.
pub fn build(
    model: &Arc<Model>,
    motion: Option<&str>,
    options: crate::input::motions::TableOptions,
    results: Option<&Path>,
    config: crate::sim::simulate::SimConfig,
) -> Result<(String, Vec<String>), crate::Error> {
    let mut warnings = Vec::new();
    let mut source = match motion {
        Some(m) => {
            let s = crate::input::motions::open(m, model, options)?;
            warnings.extend(s.warnings().iter().cloned());
            Some(s)
        }
        None => None,
    };
    let (name, rec) = match (results, source.as_mut()) {
        (Some(dir), source) => {
            let name = match &source {
                Some(s) => s.name().to_string(),
                None => dir
                    .file_name()
                    .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into()),
            };
            let expect = source.map(|s| s.len());
            let rec = from_results(dir, Arc::clone(model), &name, expect)?;
            (name, rec)
        }
        (None, Some(source)) => {
            let name = source.name().to_string();
            let mut rec = Recorder::new(Arc::clone(model), &name, source.len());
            let mut sim = crate::sim::simulate::Simulator::new(Arc::clone(model), config)?;
            sim.run_source(source, None, |f| -> Result<(), crate::Error> {
                Ok(rec.push(f.into())?)
            })?;
            (name, rec)
        }
        (None, None) => {
            return Err(crate::Error::invalid_value(
                "--motion",
                "give --motion NAME|FILE (simulated here) or --results DIR (a result folder of `manus simulate`)",
            ))
        }
    };
    let title = format!("manus: {name} on {}", model.name());
    Ok((page(&title, &[rec]), warnings))
}

/// The page of a tendon-transfer study: the original, lesioned and transferred hands side by
/// side, in step.
pub fn transfer_page(
    procedure: &str,
    arms: &[crate::study::surgery::Arm],
) -> Result<String, crate::Error> {
    let mut hands = Vec::new();
    for arm in arms {
        let mut rec = Recorder::new(Arc::clone(&arm.model), arm.which, arm.trial.frames.len());
        for f in &arm.trial.frames {
            rec.push(f.into())?;
        }
        hands.push(rec);
    }
    let name = arms.first().map_or("", |a| a.trial.name.as_str());
    Ok(page(
        &format!("manus transfer: {procedure} ({name})"),
        &hands,
    ))
}
