//! The `manus` command line. Exit codes (also in the README):
//! 0 success; 1 a failure not caused by the input's content (e.g. a file cannot be read);
//! 2 invalid input (usage error, malformed or invalid model file, a posture that does not fit).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use manus::anatomy::mjcf::{import_file, MjcfError, MjcfOptions};
use manus::anatomy::{self, LoadError, Model};
use manus::kinematics::KinematicsData;
use manus::muscle::MuscleConstants;
use manus::output::write_atomic;
use manus::{moment_arms, plot, posture, report};

#[derive(Debug, Parser)]
#[command(
    name = "manus",
    version,
    about = "Real-time musculoskeletal simulation of the human hand and forearm",
    long_about = "Real-time musculoskeletal simulation of the human hand and forearm.\n\n\
                  Exit codes: 0 success; 1 a failure not caused by the input (e.g. a file \
                  cannot be read); 2 invalid input (usage, malformed or invalid model, a \
                  posture that does not fit the model)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect and check model files.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Figures as SVG files.
    #[command(subcommand)]
    Plot(PlotCommand),
    /// Musculotendon lengths and moment arms r = -dL/dq at a posture, or over a DoF's range.
    MomentArms {
        #[command(flatten)]
        source: ModelSource,
        /// `neutral`: every DoF at 0 clipped into its range.
        #[arg(
            long,
            value_name = "neutral",
            conflicts_with = "q",
            default_value = "neutral"
        )]
        posture: PostureName,
        /// DoF angles in degrees over the neutral posture, e.g. "mcp2_flexion=45,flexion=-20".
        #[arg(long, value_name = "NAME=DEG,...")]
        q: Option<String>,
        /// Sweep this DoF over its range (the other DoF stay at the posture).
        #[arg(long, value_name = "DOF")]
        sweep: Option<String>,
        /// Number of evenly spaced sweep angles, range ends included.
        #[arg(long, default_value_t = 9, requires = "sweep")]
        points: usize,
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
}

#[derive(Debug, Subcommand)]
enum PlotCommand {
    /// The paper's Fig. 9: F/F_max against fibre strain for a = 0, 0.25, 0.5, 0.75, 1.
    MuscleCurves {
        /// SVG file to write.
        #[arg(long, value_name = "FILE.svg")]
        out: PathBuf,
        /// Walter's force-length constant of the curve shown, in (0, 1].
        #[arg(long, default_value_t = 1.0)]
        ia: f64,
    },
}

#[derive(Debug, Subcommand)]
enum ModelCommand {
    /// Counts, the DoF table and the muscle table of a model.
    Info {
        #[command(flatten)]
        source: ModelSource,
        /// `table` for people, `csv` (the muscle table with a header row) for scripts.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Checks a model file: prints a one-line summary (exit 0) or every fault (exit 2).
    Check {
        /// Model file (RON AnatomySpec).
        file: PathBuf,
    },
}

/// Where the model comes from: a RON spec, an MJCF file, or the embedded default.
#[derive(Debug, Args)]
struct ModelSource {
    /// Model file (RON AnatomySpec); the embedded default model if neither this nor --mjcf.
    #[arg(long, value_name = "FILE", conflicts_with = "mjcf")]
    model: Option<PathBuf>,
    /// MuJoCo XML model to import (the MyoSuite subset).
    #[arg(long, value_name = "FILE")]
    mjcf: Option<PathBuf>,
    /// With --mjcf: import only this body's subtree, fixed at its neutral world pose.
    #[arg(long, value_name = "BODY", requires = "mjcf")]
    root: Option<String>,
    /// With --mjcf: keep only these joints; lock all others at 0 clipped into range.
    #[arg(
        long,
        value_name = "NAME,...",
        requires = "mjcf",
        value_delimiter = ','
    )]
    dofs: Option<Vec<String>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Table,
    Csv,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PostureName {
    Neutral,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    }
}

fn run(cli: Cli) -> Result<(), ExitCode> {
    match cli.command {
        Command::Model(ModelCommand::Info { source, format }) => {
            let loaded = source.load()?;
            match format {
                Format::Table => {
                    print!("{}", report::model_info(&loaded.model, &loaded.origin));
                    if !loaded.warnings.is_empty() {
                        println!("\nImport notes (what the MJCF import left out or adjusted):");
                        for w in &loaded.warnings {
                            println!("  - {w}");
                        }
                    }
                }
                Format::Csv => print!("{}", report::muscle_csv(&loaded.model)),
            }
        }
        Command::Model(ModelCommand::Check { file }) => {
            let model = load_ron(&file)?;
            println!("{}: ok: {}", file.display(), report::model_summary(&model));
        }
        Command::Plot(PlotCommand::MuscleCurves { out, ia }) => {
            if !(ia > 0.0 && ia <= 1.0) {
                return Err(invalid(format!(
                    "--ia {ia}: Walter's constant must be in (0, 1]"
                )));
            }
            let svg = plot::muscle_curves_svg(ia, &MuscleConstants::PAPER).map_err(|e| {
                eprintln!("error: {e}");
                ExitCode::from(1)
            })?;
            write_atomic(&out, svg.as_bytes()).map_err(|e| {
                eprintln!("error: {e}");
                ExitCode::from(1)
            })?;
            eprintln!("wrote {}", out.display());
        }
        Command::MomentArms {
            source,
            posture: _,
            q,
            sweep,
            points,
            format,
        } => {
            let loaded = source.load()?;
            let model = &loaded.model;
            let q = match q {
                Some(text) => posture::parse_assignments(model, &text).map_err(invalid)?,
                None => posture::neutral(model),
            };
            let mut data = KinematicsData::new(model);
            let text = match sweep {
                Some(dof) => {
                    let j = model
                        .joint_id(&dof)
                        .ok_or_else(|| {
                            invalid(format!(
                                "no DoF named `{dof}`; the model's DoF are: {}",
                                model.joint_name().join(", ")
                            ))
                        })?
                        .index();
                    if points == 0 {
                        return Err(invalid("--points must be at least 1"));
                    }
                    match format {
                        Format::Table => moment_arms::sweep_table(model, &mut data, &q, j, points),
                        Format::Csv => moment_arms::sweep_csv(model, &mut data, &q, j, points),
                    }
                }
                None => {
                    moment_arms::at_posture(model, &mut data, &q);
                    match format {
                        Format::Table => moment_arms::posture_table(model, &data, &q),
                        Format::Csv => moment_arms::posture_csv(model, &data),
                    }
                }
            };
            print!("{text}");
        }
    }
    Ok(())
}

/// Prints an input error and gives exit code 2.
fn invalid(err: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {err}");
    ExitCode::from(2)
}

struct Loaded {
    model: Model,
    origin: String,
    warnings: Vec<String>,
}

impl ModelSource {
    fn load(&self) -> Result<Loaded, ExitCode> {
        if let Some(path) = &self.mjcf {
            let options = MjcfOptions {
                root: self.root.clone(),
                keep_joints: self.dofs.clone(),
                ..MjcfOptions::default()
            };
            let import = import_file(path, &options).map_err(|err| {
                eprintln!("error: {err}");
                match err {
                    MjcfError::Io { .. } => ExitCode::from(1),
                    _ => ExitCode::from(2),
                }
            })?;
            let model = anatomy::compile(&import.spec).map_err(|err| {
                invalid(format!(
                    "{}: the imported model is invalid: {err}",
                    path.display()
                ))
            })?;
            return Ok(Loaded {
                model,
                origin: format!("MJCF file {}", path.display()),
                warnings: import.warnings,
            });
        }
        match &self.model {
            Some(path) => Ok(Loaded {
                model: load_ron(path)?,
                origin: format!("file {}", path.display()),
                warnings: Vec::new(),
            }),
            None => Ok(Loaded {
                model: anatomy::default_model(),
                origin: default_origin(),
                warnings: Vec::new(),
            }),
        }
    }
}

fn default_origin() -> String {
    if anatomy::DEFAULT_MODEL_IS_TEST_MODEL {
        "embedded default model; NOTE: this is a small test model standing in for the \
         hand38 model, which has not landed yet"
            .to_string()
    } else {
        "embedded default model".to_string()
    }
}

/// Loads a RON model, printing the error to stderr and choosing the exit code on failure.
fn load_ron(path: &Path) -> Result<Model, ExitCode> {
    match anatomy::load(path) {
        Ok((_, model)) => Ok(model),
        Err(err) => {
            eprintln!("error: {err}");
            Err(match err {
                LoadError::Io { .. } => ExitCode::from(1),
                _ => ExitCode::from(2),
            })
        }
    }
}
