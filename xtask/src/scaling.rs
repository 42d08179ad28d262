//! `cargo xtask scaling [--passes N] [--out FILE.svg]`: how a frame's cost grows with the model.
//!
//! Times `manus bench`'s stages (fast solver, no clarabel reference) on open-close for hand38,
//! hand42, imported MyoArm (24 DoF, 63 muscles) and synthetic models made of hand38 with each
//! muscle present k times (k = 2 .. 8: 76 to 304 muscles on the same 24 DoF; the copies have
//! the same paths, so the static problem keeps its structure and its optimum splits each
//! muscle's force over its copies). Prints a Markdown table (medians over the passes, one core)
//! and plots the synthetic series against the number of muscles (docs/performance.md).

use std::path::PathBuf;
use std::sync::Arc;

use manus::anatomy::{self, compile, Model};
use manus::motions;
use manus::plot::{styled_xy_svg, Dash, Styled};
use manus::simulate::SimConfig;

const MOTION: &str = "open-close";

pub fn run(args: &[String]) -> Result<(), String> {
    let mut passes = 5usize;
    let mut out = PathBuf::from("docs/img/scaling.svg");
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--passes" => {
                passes = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|&n| n > 0)
                    .ok_or("--passes takes a positive number")?
            }
            "--out" => out = it.next().ok_or("--out takes a file")?.into(),
            other => {
                return Err(format!(
                    "unknown option `{other}` (--passes N, --out FILE.svg)"
                ))
            }
        }
    }
    let mut models: Vec<(String, Arc<Model>)> = Vec::new();
    for name in ["hand38", "hand42"] {
        let spec = anatomy::builtin_spec(name).ok_or(format!("no built-in {name}"))?;
        models.push((
            name.into(),
            Arc::new(compile(&spec).map_err(|e| e.to_string())?),
        ));
    }
    let myoarm = manus::ModelSource::Mjcf {
        path: "fixtures/mjcf/myoarm/myoarm_manus.xml".into(),
        root: None,
        dofs: Some(vec!["hand24".into()]),
    };
    models.push((
        "MyoArm (imported)".into(),
        myoarm.load().map_err(|e| e.to_string())?.model,
    ));
    let copies = [1usize, 2, 4, 6, 8];
    for &k in &copies[1..] {
        models.push((format!("hand38 x{k}"), Arc::new(replicated(k)?)));
    }

    println!(
        "| model | DoF | muscles | path nodes | kinematics + R | inverse dynamics | static opt. | \
         activation/strain | whole frame | whole frame per muscle |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for (name, model) in &models {
        let t = motions::load(MOTION, model, Default::default()).map_err(|e| e.to_string())?;
        let report = manus::bench::run(model, &t, &SimConfig::default(), passes, false)
            .map_err(|e| e.to_string())?;
        let medians: Vec<f64> = report.stages.iter().map(|s| s.1).collect();
        let nodes: usize = model.branch_ids().map(|k| model.branch_path(k).len()).sum();
        println!(
            "| {name} | {} | {} | {nodes} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |",
            model.n_dof(),
            model.n_muscles(),
            medians[0],
            medians[1],
            medians[2],
            medians[3],
            medians[4],
            medians[4] / model.n_muscles() as f64
        );
        rows.push((name.clone(), model.n_muscles(), medians));
    }
    // The synthetic series (hand38 and its replicas), in order of muscles.
    let series: Vec<&(String, usize, Vec<f64>)> = rows
        .iter()
        .filter(|r| r.0 == "hand38" || r.0.starts_with("hand38 x"))
        .collect();
    let x: Vec<f64> = series.iter().map(|r| r.1 as f64).collect();
    let stage = |i: usize| -> Vec<f64> { series.iter().map(|r| r.2[i]).collect() };
    let lines = [
        ("kinematics + R", stage(0)),
        ("static optimisation", stage(2)),
        ("activation/strain", stage(3)),
        ("whole frame", stage(4)),
    ];
    let styled: Vec<Styled<'_>> = lines
        .iter()
        .enumerate()
        .map(|(i, (name, values))| Styled {
            name,
            values,
            colour: i,
            dash: if i == 3 { Dash::Solid } else { Dash::Dashed },
        })
        .collect();
    let svg = styled_xy_svg(
        &format!("median time per frame, {MOTION}, hand38 with each muscle k times (24 DoF)"),
        "muscles",
        "median per frame [us]",
        &x,
        &styled,
    )
    .map_err(|e| e.to_string())?;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    std::fs::write(&out, svg).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("\nwrote {}", out.display());
    Ok(())
}

/// hand38 with every muscle present `k` times (copies named `<muscle>_c<i>`).
fn replicated(k: usize) -> Result<Model, String> {
    let mut spec = anatomy::default_spec();
    let originals = spec.muscles.clone();
    for c in 1..k {
        for m in &originals {
            let mut copy = m.clone();
            copy.name = format!("{}_c{c}", m.name);
            spec.muscles.push(copy);
        }
    }
    spec.name = format!("hand38x{k}");
    compile(&spec).map_err(|e| e.to_string())
}
