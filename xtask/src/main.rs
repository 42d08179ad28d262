//! Project chores in plain Rust (`cargo xtask <task>`), in the spirit of rust-analyzer's xtask.
//!
//! Tasks:
//! - `ci`: what `.ci/run` runs (fmt check, clippy with warnings denied, the workspace tests,
//!   validate), stopping at the first failure.
//! - `build-model`: regenerates `fixtures/models/hand38.ron`, `hand42.ron` and their tables in
//!   `fixtures/models/README.md` from the vendored MyoArm MJCF and `../shared/data`.
//! - `edc-split`: open-close with EDC split into one muscle per finger, beside hand38's EDC.
//! - `osim-reference DIR`: hand38 as OpenSim and manus's numbers for OpenSim to be checked
//!   against (`tools/peers/check_export.py`).
//! - `scaling`: time per frame and stage against the number of muscles (docs/performance.md).
//! - `validate`: the paper's figures and expectations and the EMG comparison, in
//!   `target/validate/`, checked against `fixtures/validation/thresholds.ron`.

mod edc_split;
mod fuzz;
mod model;
mod osim_reference;
mod scaling;
mod validate;

use std::process::{Command, ExitCode};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("ci") => ci(),
        Some("build-model") => match model::build::run() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Some("edc-split") => match edc_split::run() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Some("fuzz") => match fuzz::run(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Some("osim-reference") => match osim_reference::run(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Some("scaling") => match scaling::run(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        Some("validate") => match validate::run() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Some("help") | Some("--help") | None => {
            println!(
                "usage: cargo xtask <task>\n\ntasks:\n  ci           fmt check, clippy -D warnings, cargo test --workspace, validate\n  build-model  regenerate fixtures/models/hand38.ron and hand42.ron (needs ../shared/data)\n  edc-split    open-close with EDC split per finger beside hand38's one EDC (fixtures/models/README.md)\n  validate     paper figures, expectations and the EMG comparison in target/validate/\n  fuzz T|all   [--runs N] [--seed S] [--keep-corpus]: mutation fuzzing of a parser (see xtask/src/fuzz.rs)\n  osim-reference DIR  hand38 as .osim and manus's numbers for tools/peers/check_export.py\n  scaling      [--passes N] [--out FILE.svg]: time per frame against model size (docs/performance.md)"
            );
            ExitCode::SUCCESS
        }
        Some(other) => {
            eprintln!("error: unknown task `{other}`; run `cargo xtask help`");
            ExitCode::from(2)
        }
    }
}

fn ci() -> ExitCode {
    let steps: [&[&str]; 3] = [
        &["fmt", "--all", "--", "--check"],
        &[
            "clippy",
            "--workspace",
            "--all-targets",
            "--",
            "-D",
            "warnings",
        ],
        &["test", "--workspace"],
    ];
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    for args in steps {
        println!("== cargo {}", args.join(" "));
        match Command::new(&cargo).args(args).status() {
            Ok(status) if status.success() => {}
            Ok(status) => {
                eprintln!("error: `cargo {}` failed ({status})", args.join(" "));
                return ExitCode::FAILURE;
            }
            Err(err) => {
                eprintln!("error: cannot run {cargo}: {err}");
                return ExitCode::FAILURE;
            }
        }
    }
    println!("== cargo xtask validate");
    match validate::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
