//! `cargo xtask edc-split`: hand38 with EDC split into four muscles, one per finger, each with
//! that finger's hood slips (shares renormalised) and f_max x the finger's share, against
//! hand38's one EDC, on open-close: which finger's equations buy EDC while the hand closes, and
//! whether the index's open-hold co-contraction depends on EDC's one force (fixtures/models/
//! README.md, "The index at the open hold" and "Why EDC is busier closing than opening").

use manus::anatomy::{compile, default_spec, AnatomySpec, Model, MuscleSpec};
use manus::input::motions::{self, TableOptions};

type Result<T> = std::result::Result<T, String>;

/// hand38's spec with EDC as EDC2 ... EDC5.
fn split(mut spec: AnatomySpec) -> Result<AnatomySpec> {
    let i = spec
        .muscles
        .iter()
        .position(|m| m.name == "EDC")
        .ok_or("no EDC")?;
    let edc = spec.muscles.remove(i);
    for finger in (2..=5).rev() {
        let prefix = format!("finger {finger} ");
        let mut slips: Vec<_> = edc
            .slips
            .iter()
            .filter(|s| s.name.starts_with(&prefix))
            .cloned()
            .collect();
        let total: f64 = slips.iter().map(|s| s.share).sum();
        if slips.is_empty() || total <= 0.0 {
            return Err(format!("EDC has no slips for finger {finger}"));
        }
        for s in &mut slips {
            s.share /= total;
        }
        spec.muscles.insert(
            i,
            MuscleSpec {
                name: format!("EDC{finger}"),
                f_max: edc.f_max * total,
                slips,
                ..edc.clone()
            },
        );
    }
    Ok(spec)
}

fn activations(model: &Model) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    let t =
        motions::load("open-close", model, TableOptions::default()).map_err(|e| e.to_string())?;
    let trial = crate::validate::common::simulate(model, &t)?;
    Ok((
        trial.frames.iter().map(|f| f.time).collect(),
        trial.frames.iter().map(|f| f.activation.clone()).collect(),
    ))
}

pub fn run() -> Result<()> {
    let one = compile(&default_spec()).map_err(|e| e.to_string())?;
    let four = compile(&split(default_spec())?).map_err(|e| e.to_string())?;
    println!("open-close; closing 0.3-1.0 s, opening 1.0-1.7 s (activation means), hold t = 0");
    println!("model      muscle  closing  opening  at hold  max");
    for (label, model, names) in [
        ("hand38", &one, vec!["EDC", "EIP"]),
        (
            "EDC split",
            &four,
            vec!["EDC2", "EDC3", "EDC4", "EDC5", "EIP"],
        ),
    ] {
        let (time, a) = activations(model)?;
        for name in names {
            let m = model.muscle_id(name).ok_or(format!("no {name}"))?.index();
            let mean = |lo: f64, hi: f64| {
                let v: Vec<f64> = time
                    .iter()
                    .zip(&a)
                    .filter(|(t, _)| **t >= lo && **t <= hi)
                    .map(|(_, row)| row[m])
                    .collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            };
            let max = a.iter().map(|row| row[m]).fold(0.0, f64::max);
            println!(
                "{label:10} {name:6}  {:7.3}  {:7.3}  {:7.2}  {max:4.2}",
                mean(0.3, 1.0),
                mean(1.0, 1.7),
                a[0][m]
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use manus::kinematics::{kinematics_at, KinematicsData};

    #[test]
    fn the_four_edcs_at_full_force_turn_every_joint_as_the_one_edc_does() {
        // sum over fingers of f_max x moment arm = EDC's f_max x its moment arm, at 10 seeded
        // postures and every DoF (the split only regroups the slips).
        let one = default_model_of(default_spec());
        let four = default_model_of(split(default_spec()).unwrap());
        let (mut a, mut b) = (KinematicsData::new(&one), KinematicsData::new(&four));
        let mut seed = 3u64;
        for _ in 0..10 {
            let q = one.seeded_posture(&mut seed);
            for (m, d) in [(&one, &mut a), (&four, &mut b)] {
                kinematics_at(m, d, &q).unwrap();
            }
            let (ra, rb) = (a.moment_arm(), b.moment_arm());
            let e = one.muscle_id("EDC").unwrap().index();
            for j in 0..one.n_dof() {
                let whole = one.muscle_f_max()[e] * ra[(j, e)];
                let parts: f64 = (2..=5)
                    .map(|f| {
                        let k = four.muscle_id(&format!("EDC{f}")).unwrap().index();
                        four.muscle_f_max()[k] * rb[(j, k)]
                    })
                    .sum();
                assert!(
                    (whole - parts).abs() < 1e-9 * whole.abs().max(1.0),
                    "DoF {j}"
                );
            }
        }
    }

    fn default_model_of(spec: AnatomySpec) -> Model {
        compile(&spec).unwrap()
    }
}
