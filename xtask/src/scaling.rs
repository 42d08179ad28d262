//! `cargo xtask scaling [--passes N] [--out FILE.svg] [--write-models DIR]`: how a frame's cost
//! grows with the model (`--write-models` also writes the synthetic models as RON files).
//!
//! Times `manus bench`'s stages (fast solver, no clarabel reference) on open-close for hand38,
//! hand42, imported MyoArm (24 DoF, 63 muscles) and synthetic models made of hand38 with each
//! muscle present k times (k = 2 .. 8: 76 to 304 muscles on the same 24 DoF; the copies have
//! the same paths, so the static problem keeps its structure and its optimum splits each
//! muscle's force over its copies). Prints a Markdown table (per stage, the median over the
//! passes, the least of three rounds; one core) and plots the synthetic series against the
//! number of muscles (docs/performance.md).

use std::path::PathBuf;
use std::sync::Arc;

use manus::anatomy::{self, compile, Model};
use manus::input::motions;
use manus::output::plot::{styled_xy_svg, Dash, Styled};
use manus::sim::simulate::SimConfig;

const MOTION: &str = "open-close";

pub fn run(args: &[String]) -> Result<(), String> {
    let mut passes = 5usize;
    let mut out = PathBuf::from("docs/img/scaling.svg");
    let mut models_dir: Option<PathBuf> = None;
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
            "--write-models" => {
                models_dir = Some(PathBuf::from(
                    it.next().ok_or("--write-models takes a folder")?,
                ))
            }
            other => {
                return Err(format!(
                    "unknown option `{other}` (--passes N, --out FILE.svg, --write-models DIR)"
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
        let spec = replicated(k);
        if let Some(dir) = &models_dir {
            // For other tools (e.g. tools/perf/stage_instructions.py -- --model FILE).
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            let file = dir.join(format!("{}.ron", spec.name));
            std::fs::write(&file, spec.to_ron()).map_err(|e| format!("{}: {e}", file.display()))?;
        }
        let model = compile(&spec).map_err(|e| e.to_string())?;
        models.push((format!("hand38 x{k}"), Arc::new(model)));
    }

    println!(
        "| model | DoF | muscles | path nodes | kinematics + R | inverse dynamics | static opt. | \
         activation/strain | whole frame | whole frame per muscle |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    // Each model's medians, the least over REPEATS rounds that visit every model in turn: on a
    // shared machine a round can be slowed for all of its passes, and the least of the rounds
    // is the one the other load disturbed least.
    const REPEATS: usize = 3;
    let mut best: Vec<Vec<f64>> = vec![vec![f64::INFINITY; 5]; models.len()];
    for _ in 0..REPEATS {
        for ((_, model), best) in models.iter().zip(best.iter_mut()) {
            let t = motions::load(MOTION, model, Default::default()).map_err(|e| e.to_string())?;
            let report =
                manus::present::bench::run(model, &t, &SimConfig::default(), passes, false)
                    .map_err(|e| e.to_string())?;
            for (b, s) in best.iter_mut().zip(&report.stages) {
                *b = b.min(s.1);
            }
        }
    }
    let mut rows = Vec::new();
    for ((name, model), medians) in models.iter().zip(best) {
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

/// hand38's spec with every muscle present `k` times (copies named `<muscle>_c<i>`).
fn replicated(k: usize) -> anatomy::AnatomySpec {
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
    spec
}
