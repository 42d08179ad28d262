//! The `manus` command line: the arguments (cli.rs), a call into the library per command, and
//! what is printed. Exit codes (also in the README): 0 success; 1 a failure not caused by the
//! input's content (e.g. a file cannot be read or written); 2 invalid input (usage error,
//! malformed or invalid file, a posture that does not fit). Every error is a [`manus::Error`],
//! whose kind gives the code, in `main`.

mod cli;

use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use cli::*;
use manus::anatomy;
use manus::common_error::{read_text, CommonError};
use manus::input::motion::MotionSpec;
use manus::input::motions::{self, TableOptions};
use manus::input::posture;
use manus::input::sto::StoTable;
use manus::input::trajectory::Trajectory;
use manus::kinematics::KinematicsData;
use manus::muscle::MuscleConstants;
use manus::output::atomic::write_atomic;
use manus::output::atomic::write_set;
use manus::output::plot;
use manus::output::results::ResultOptions;
use manus::output::sink::ResultSink;
use manus::present::{moment_arms, render, report};
use manus::sim::simulate::joint_torques;
use manus::sim::simulate::{SimConfig, Simulator};
use manus::Error;
use nalgebra::Vector3;

/// `print!` that hands a failed write back as an error instead of panicking (a closed pipe:
/// `manus model info | head -1`).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout(), $($arg)*).map_err(Error::Stdout)?
    }};
}

/// `println!` as [`out!`] is `print!`.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*).map_err(Error::Stdout)?
    }};
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader went away: stop quietly, as Unix tools do.
        Err(e) if e.is_closed_pipe() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.kind().exit_code())
        }
    }
}

fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Model(command) => model_command(command),
        Command::Motion(command) => motion_command(command),
        Command::Emg(EmgCommand::Process {
            recording,
            map,
            rate,
            out,
        }) => {
            let file = manus::input::recording::read(&recording)?;
            let map = manus::input::recording::read_channel_map(&map)?;
            let name = format!("EMG-derived activations ({})", recording.display());
            let result = manus::input::recording::activations(&file, &map, rate, &name)?;
            for (column, share) in &result.clipped {
                eprintln!(
                    "note: channel `{column}`: {:.1}% of samples above the MVC value were clipped to 1",
                    100.0 * share
                );
            }
            write_file(&out, result.table.to_text().as_bytes())?;
            outln!(
                "{} frames at {rate} Hz, {} channels (activations by eq. 3, A = {}, {} s delay)",
                result.table.time.len(),
                result.table.columns.len(),
                map.processing.shape,
                map.processing.delay
            );
            Ok(())
        }
        Command::Transfer {
            source,
            preset,
            list,
            custom,
            motion,
            out,
            view,
        } => {
            use manus::study::surgery;
            if list {
                out!("{}", report::transfer_presets_text());
                return Ok(());
            }
            let custom = custom.procedure(motion.as_deref())?;
            let procedure = surgery::choose(preset.as_deref(), custom)?;
            let loaded = source.load()?;
            let models = surgery::models(&loaded.spec, &procedure)?;
            let motion_name = motion.unwrap_or_else(|| procedure.motion.clone());
            let t = motions::load(&motion_name, &loaded.model, TableOptions::default())?;
            let config = SimConfig::default();
            let arms = surgery::run(&models, &t, &config)?;
            let mut files = surgery::study_files(&procedure, &arms, &config, &loaded.origin)?;
            if view {
                let page = manus::present::show::transfer_page(&procedure.name, &arms)?;
                files.push(("view.html".into(), page.into_bytes()));
            }
            let (_, notes) = write_set(&out, &files)?;
            for note in notes {
                eprintln!("note: {note}");
            }
            out!("{}", report::transfer_summary(&procedure, &arms, &out));
            Ok(())
        }
        Command::Simulate {
            motion,
            source,
            config,
            out,
            solve,
            loads,
            write_moment_arms,
            muscles,
            view,
        } => {
            let loaded = source.load()?;
            let model = &loaded.model;
            let mut config = config_of(config.as_deref())?;
            cli::override_config(&mut config, &solve);
            // Frames are read, simulated and written one at a time: memory does not grow with
            // the length of the movement (manus::output::sink).
            let options_in = TableOptions {
                csv_in_degrees: motion.csv_degrees,
                clamp: motion.clamp,
            };
            let mut source = motions::open(&motion.motion, model, options_in)?;
            for w in source.warnings() {
                eprintln!("warning: {w}");
            }
            let loads = match &loads {
                Some(path) => Some(manus::input::loads::read(path, model)?),
                None => None,
            };
            let options = ResultOptions {
                moment_arms: write_moment_arms,
                muscles,
                model_origin: loaded.origin.clone(),
            };
            let (name, n) = (source.name().to_string(), source.len());
            let mut sink = ResultSink::to_dir(&out, model, &config, &options, &name, n)?;
            if view {
                sink = sink.with_view();
            }
            let mut sim = Simulator::new(Arc::clone(model), config.clone())?;
            // A progress bar on a terminal for long inputs (more than 10 s of movement at
            // 100 Hz); silent otherwise, and when stderr is a file or a pipe.
            let bar = (n > 1000).then(|| progress_bar(n, "frames")).flatten();
            sim.run_source(&mut source, loads.as_ref(), |f| -> Result<(), Error> {
                sink.push(f)?;
                if let Some(b) = bar.as_ref().filter(|_| sink.frames() % 500 == 0) {
                    b.set_position(sink.frames() as u64);
                }
                Ok(())
            })?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            let finished = sink.finish()?;
            out!("{}", report::simulation_summary(model, &name, &finished));
            Ok(())
        }
        Command::Stream { input } => {
            let input_rate = input.rate;
            let (model, config, loads) = stream_input(input)?;
            let (stdin, stdout) = (std::io::stdin().lock(), std::io::stdout().lock());
            let report = manus::sim::stream::run(model, config, input_rate, loads, stdin, stdout)?;
            eprintln!("{}", report.summary());
            Ok(())
        }
        Command::View {
            motion,
            csv_degrees,
            clamp,
            source,
            results,
            config,
            out,
        } => {
            let model = source.load()?.model;
            let config = config_of(config.as_deref())?;
            let options = TableOptions {
                csv_in_degrees: csv_degrees,
                clamp,
            };
            let (page, warnings) = manus::present::show::build(
                &model,
                motion.as_deref(),
                options,
                results.as_deref(),
                config,
            )?;
            warnings.iter().for_each(|w| eprintln!("warning: {w}"));
            write_file(&out, page.as_bytes())?;
            outln!(
                "{} ({} kB): open it in a browser",
                out.display(),
                page.len() / 1000
            );
            Ok(())
        }
        Command::Serve { input, port, bind } => {
            let rate = input.rate;
            let (model, config, loads) = stream_input(input)?;
            let setup = manus::present::serve::Setup {
                bind,
                port,
                rate,
                config,
                loads,
            };
            manus::present::serve::run(model, setup, std::io::stdin().lock())?;
            Ok(())
        }
        Command::Batch { jobs, out } => {
            let file = manus::study::job::JobFile::read(&jobs)?;
            let total = file.jobs.len();
            let bar = progress_bar(total, "jobs");
            let outcomes = manus::study::batch::run_batch(&out, &file.jobs, &|done, _| {
                if let Some(b) = &bar {
                    b.set_position(done as u64);
                }
            });
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            write_file(
                &out.join("summary.csv"),
                manus::study::batch::summary_csv(&outcomes).as_bytes(),
            )?;
            let (counts, errors) = manus::study::batch::outcome_text(&outcomes);
            outln!("{counts}");
            eprint!("{errors}");
            let failed = outcomes.iter().filter(|o| o.result.is_err()).count();
            if failed == 0 {
                return Ok(());
            }
            Err(Error::invalid_value(
                "--jobs",
                format!(
                    "{failed} of {total} jobs failed (above); the others are in {}",
                    out.display()
                ),
            ))
        }
        Command::Bench {
            source,
            motion,
            passes,
            no_clarabel,
            batch,
            threads,
        } => {
            let model = source.load()?.model;
            let t = motions::load(&motion, &model, TableOptions::default())?;
            let config = SimConfig::default();
            if let Some(trials) = batch {
                let threads = threads
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
                let report =
                    manus::present::bench::batch_scaling(&model, &t, &config, trials, threads)?;
                out!("{}", report.to_text());
                return Ok(());
            }
            let report = manus::present::bench::run(&model, &t, &config, passes, !no_clarabel)?;
            out!("{}", report.to_text(&model, &t.name, &config));
            Ok(())
        }
        Command::InverseDynamics {
            motion,
            source,
            gravity,
            out,
        } => {
            let model = source.load()?.model;
            let t = load_motion(&motion, &model)?;
            let g = match gravity[..] {
                [x, y, z] => Vector3::new(x, y, z),
                _ => {
                    return Err(Error::invalid_value(
                        "--gravity",
                        format!(
                            "{} values given; it takes X,Y,Z, e.g. 0,0,-9.81",
                            gravity.len()
                        ),
                    ))
                }
            };
            let table = StoTable {
                name: format!("{} joint torques [N m]", t.name),
                in_degrees: false,
                columns: model.joint_name().to_vec(),
                time: t.time.clone(),
                rows: joint_torques(&model, &t, &g)?,
            };
            write_file(&out, table.to_text().as_bytes())
        }
        Command::Plot(PlotCommand::MuscleCurves { out, ia }) => {
            if !(ia > 0.0 && ia <= 1.0) {
                return Err(Error::invalid_value(
                    "--ia",
                    format!("{ia}: Walter's constant must be in (0, 1]"),
                ));
            }
            let svg = plot::muscle_curves_svg(ia, &MuscleConstants::PAPER)?;
            write_file(&out, svg.as_bytes())
        }
        Command::MomentArms {
            source,
            posture: _,
            q,
            sweep,
            points,
            format,
        } => {
            let model = source.load()?.model;
            let q = posture_of(&model, q.as_deref())?;
            let sweep = sweep.map(|dof| (dof, points));
            let text = moment_arms::report(&model, &q, sweep.as_ref(), format == Format::Csv)?;
            out!("{text}");
            Ok(())
        }
    }
}

fn model_command(command: ModelCommand) -> Result<(), Error> {
    match command {
        ModelCommand::Info { source, format } => {
            let loaded = source.load()?;
            match format {
                Format::Table => out!("{}", report::loaded_model_info(&loaded)),
                Format::Csv => out!("{}", report::muscle_csv(&loaded.model)),
            }
        }
        ModelCommand::List => out!("{}", report::builtin_models_text()),
        ModelCommand::Capacity { source, q } => {
            let model = source.load()?.model;
            let q = posture_of(&model, q.as_deref())?;
            let mut data = KinematicsData::new(&model);
            manus::kinematics::kinematics_at(&model, &mut data, &q)?;
            out!(
                "{}",
                report::capacity_table(&model, &data, &MuscleConstants::PAPER)
            );
            match report::pure_torque_reach(&model, &data) {
                Some(rows) => out!("{}", report::pure_torque_text(&rows)),
                None => eprintln!("warning: the pure-torque check failed (conic solver)"),
            }
        }
        ModelCommand::ForceSet {
            source,
            finger,
            q,
            out,
        } => {
            let model = source.load()?.model;
            let q = posture_of(&model, q.as_deref())?;
            let fs = manus::sim::force_set::force_set(
                &model,
                &q,
                finger,
                manus::kinematics::DEFAULT_GRAVITY,
                &MuscleConstants::PAPER,
            )?;
            out!("{}", manus::sim::force_set::force_set_text(&model, &fs));
            if let Some(out) = out {
                let title = format!(
                    "finger {finger} of {}: feasible fingertip forces",
                    model.name()
                );
                let svg = plot::force_set_svg(&title, &fs.planes)?;
                write_file(&out, svg.as_bytes())?;
            }
        }
        ModelCommand::Relaxed {
            source,
            q,
            relax,
            no_gravity,
        } => {
            let model = source.load()?.model;
            let start = posture_of(&model, q.as_deref())?;
            let dofs = match relax {
                Some(names) => manus::sim::relaxed::dofs_named(&model, &names)?,
                None => manus::sim::relaxed::passive_dofs(&model),
            };
            let gravity = if no_gravity {
                [0.0; 3]
            } else {
                manus::kinematics::DEFAULT_GRAVITY
            };
            let relaxed = manus::sim::relaxed::relaxed_posture(
                &model,
                &start,
                &dofs,
                gravity,
                &MuscleConstants::PAPER,
            )?;
            out!(
                "{}",
                manus::sim::relaxed::relaxed_text(&model, &start, &relaxed)
            );
        }
        ModelCommand::Export {
            source,
            format,
            out,
        } => {
            let loaded = source.load()?;
            match format {
                ExportFormat::Ron => write_file(&out, loaded.spec.to_ron().as_bytes())?,
                ExportFormat::Osim => {
                    let export = manus::present::osim::export(&loaded.model)?;
                    write_file(&out, export.xml.as_bytes())?;
                    write_file(
                        &out.with_extension("names.csv"),
                        export.names_csv().as_bytes(),
                    )?;
                    for n in &export.notes {
                        eprintln!("note: {n}");
                    }
                }
            }
        }
        ModelCommand::Render { source, q, out } => {
            let model = source.load()?.model;
            let q = posture_of(&model, q.as_deref())?;
            write_file(&out, render::render_svg(&model, &q)?.as_bytes())?;
        }
        ModelCommand::Paths { source, muscle } => {
            let loaded = source.load()?;
            out!("{}", report::muscle_paths(&loaded.spec, muscle.as_deref())?);
        }
        ModelCommand::Check { file } => {
            let (_, model) =
                anatomy::load(&file).map_err(manus::input::source::ModelLoadError::from)?;
            outln!("{}: ok: {}", file.display(), report::model_summary(&model));
        }
    }
    Ok(())
}

fn motion_command(command: MotionCommand) -> Result<(), Error> {
    match command {
        MotionCommand::List => out!("{}", report::builtin_motions_text()),
        MotionCommand::Show { name } => {
            let spec = match motions::builtin(&name) {
                Some(s) => s,
                None if !Path::new(&name).exists() => {
                    let known: Vec<&str> = motions::BUILTIN.iter().map(|m| m.0).collect();
                    return Err(Error::invalid_value(
                        "motion",
                        format!(
                            "`{name}` is neither a built-in motion ({}) nor a file",
                            known.join(", ")
                        ),
                    ));
                }
                None => {
                    let text = read_text(Path::new(&name))?;
                    MotionSpec::from_ron(&text)
                        .map_err(|e| CommonError::invalid_file(Path::new(&name), e))?
                }
            };
            out!("{}", report::motion_summary(&spec));
        }
        MotionCommand::Export {
            motion,
            source,
            out,
        } => {
            let model = source.load()?.model;
            let t = load_motion(&motion, &model)?;
            let table = StoTable {
                name: t.name.clone(),
                in_degrees: true,
                columns: model.joint_name().to_vec(),
                time: t.time.clone(),
                rows: t
                    .q
                    .iter()
                    .map(|q| q.iter().map(|v| v.to_degrees()).collect())
                    .collect(),
            };
            write_file(&out, table.to_text().as_bytes())?;
        }
        MotionCommand::Plot {
            motion,
            source,
            out,
        } => {
            let model = source.load()?.model;
            let t = load_motion(&motion, &model)?;
            let tau = joint_torques(&model, &t, &Vector3::new(0.0, 0.0, -9.81))?;
            let (angles, torques) = plot::motion_figures(&model, &t, &tau)?;
            write_file(&out.join("angles.svg"), angles.as_bytes())?;
            write_file(&out.join("torques.svg"), torques.as_bytes())?;
        }
    }
    Ok(())
}

/// The movement `--motion` names, with its warnings printed.
fn load_motion(args: &MotionArgs, model: &anatomy::Model) -> Result<Trajectory, Error> {
    let options = TableOptions {
        csv_in_degrees: args.csv_degrees,
        clamp: args.clamp,
    };
    let t = motions::load(&args.motion, model, options)?;
    for w in &t.warnings {
        eprintln!("warning: {w}");
    }
    Ok(t)
}

/// A stream's model, configuration and loads (`manus stream`, `manus serve`).
fn stream_input(
    input: StreamArgs,
) -> Result<
    (
        Arc<anatomy::Model>,
        SimConfig,
        Option<manus::input::loads::Loads>,
    ),
    Error,
> {
    let model = input.source.load()?.model;
    let config = config_of(input.config.as_deref())?;
    let loads = input
        .loads
        .map(|p| manus::input::loads::read(&p, &model))
        .transpose()?;
    Ok((model, config, loads))
}

/// The `--config FILE.ron` given, or the default configuration.
fn config_of(path: Option<&Path>) -> Result<SimConfig, Error> {
    Ok(path.map_or_else(|| Ok(SimConfig::default()), SimConfig::read)?)
}

/// `--q NAME=DEG,...` over the neutral posture, or the neutral posture.
fn posture_of(model: &anatomy::Model, q: Option<&str>) -> Result<Vec<f64>, Error> {
    Ok(match q {
        Some(text) => posture::parse_assignments(model, text)?,
        None => model.neutral_posture(),
    })
}

/// A progress bar with an ETA on a terminal's stderr (None when stderr is a file or a pipe).
fn progress_bar(total: usize, unit: &str) -> Option<indicatif::ProgressBar> {
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        return None;
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    let template = format!(
        "{{spinner}} {{pos}}/{{len}} {unit} [{{elapsed_precise}}, {{eta}} left] {{wide_bar}}"
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template).expect("a valid progress template"),
    );
    Some(bar)
}

/// Writes a file atomically and says so on stderr.
fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    write_atomic(path, bytes)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
