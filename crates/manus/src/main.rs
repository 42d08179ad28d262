//! The `manus` command line. Exit codes (also in the README):
//! 0 success; 1 a failure not caused by the input's content (e.g. a file cannot be read);
//! 2 invalid input (usage error, malformed or invalid model file).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use manus::anatomy::{self, LoadError, Model};
use manus::report;

#[derive(Debug, Parser)]
#[command(
    name = "manus",
    version,
    about = "Real-time musculoskeletal simulation of the human hand and forearm",
    long_about = "Real-time musculoskeletal simulation of the human hand and forearm.\n\n\
                  Exit codes: 0 success; 1 a failure not caused by the input (e.g. a file \
                  cannot be read); 2 invalid input (usage, malformed or invalid model)."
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
}

#[derive(Debug, Subcommand)]
enum ModelCommand {
    /// Counts, the DoF table and the muscle table of a model.
    Info {
        /// Model file (RON AnatomySpec); the embedded default model if absent.
        #[arg(long, value_name = "FILE")]
        model: Option<PathBuf>,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Table,
    Csv,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Model(ModelCommand::Info { model, format }) => {
            let (model, origin) = match model {
                Some(path) => match load(&path) {
                    Ok(m) => (m, format!("file {}", path.display())),
                    Err(code) => return code,
                },
                None => (anatomy::default_model(), default_origin()),
            };
            match format {
                Format::Table => print!("{}", report::model_info(&model, &origin)),
                Format::Csv => print!("{}", report::muscle_csv(&model)),
            }
            ExitCode::SUCCESS
        }
        Command::Model(ModelCommand::Check { file }) => match load(&file) {
            Ok(model) => {
                println!("{}: ok: {}", file.display(), report::model_summary(&model));
                ExitCode::SUCCESS
            }
            Err(code) => code,
        },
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

/// Loads a model, printing the error to stderr and choosing the exit code on failure.
fn load(path: &std::path::Path) -> Result<Model, ExitCode> {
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
