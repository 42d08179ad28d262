//! What the parts of `cargo xtask validate` (and `cargo xtask edc-split`) share: a movement
//! simulated with the default configuration, a muscle's series by name.

use manus::anatomy::Model;
use manus::sim::simulate::{SimConfig, Simulator, Trial};

type Result<T> = std::result::Result<T, String>;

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
    Ok(trial.series(|f| get(f, i)))
}
