//! The `manus` command's arguments (clap). Declared by main.rs only: this file is part of the
//! binary, not of the library.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// A clap parser of a settings enum by its option names (`NAMES`, `FromStr`): the help lists
/// them, and a value that is not one is refused with them.
macro_rules! option_parser {
    ($ty:ty) => {{
        use clap::builder::TypedValueParser;
        clap::builder::PossibleValuesParser::new(<$ty>::NAMES).try_map(|s| s.parse::<$ty>())
    }};
}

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
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Inspect and check model files.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Figures as SVG files.
    #[command(subcommand)]
    Plot(PlotCommand),
    /// The built-in movements and motion files.
    #[command(subcommand)]
    Motion(MotionCommand),
    /// Surface EMG: from a recording to activations.
    #[command(subcommand)]
    Emg(EmgCommand),
    /// Simulate a tendon transfer: run a movement on the original, the lesioned and the
    /// transferred model and write a before/after report (markdown and SVG) with each model's
    /// results.
    Transfer {
        #[command(flatten)]
        source: ModelArgs,
        /// A built-in procedure (see --list): eip-to-epl, radial-palsy, opponensplasty.
        #[arg(long, value_name = "NAME", conflicts_with_all = ["donor", "list"])]
        preset: Option<String>,
        /// List the built-in procedures and exit.
        #[arg(long)]
        list: bool,
        #[command(flatten)]
        custom: CustomTransferArgs,
        /// The movement (default: the preset's).
        #[arg(long, value_name = "NAME|FILE")]
        motion: Option<String>,
        /// Folder to write the report and results into.
        #[arg(long, value_name = "DIR", default_value = "out")]
        out: PathBuf,
        /// Also write view.html: the three hands in 3D side by side, in step.
        #[arg(long)]
        view: bool,
    },
    /// Simulate a movement: muscle forces, activations and strains of every frame, written as
    /// OpenSim .sto files, summary.json and SVG plots.
    Simulate {
        #[command(flatten)]
        motion: MotionArgs,
        #[command(flatten)]
        source: ModelArgs,
        /// A RON simulation config (gravity, solver, bounds, reserve_cost, joint_stops,
        /// settle); flags
        /// override it.
        #[arg(long, value_name = "FILE.ron")]
        config: Option<PathBuf>,
        /// Folder to write the results into.
        #[arg(long, value_name = "DIR", default_value = "out")]
        out: PathBuf,
        #[command(flatten)]
        solve: SolveOptions,
        /// External loads added to the movement's (RON: loads with their time windows; see
        /// `manus::input::loads`).
        #[arg(long, value_name = "FILE.ron")]
        loads: Option<PathBuf>,
        /// Also write moment_arms.csv (time, dof, muscle, r_m).
        #[arg(long)]
        write_moment_arms: bool,
        /// Muscles to plot (default: the index finger's).
        #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
        muscles: Vec<String>,
        /// Also write view.html: the movement in 3D (see `manus view`).
        #[arg(long)]
        view: bool,
    },
    /// Write the movement in 3D as one self-contained HTML file (opens from disk, no network):
    /// bones, joints and every muscle path per frame, coloured by activation, force or strain;
    /// play, orbit, click a muscle or joint for its numbers and time series.
    View {
        /// A built-in motion, a .ron motion or a .mot/.sto/.csv table: simulated here, unless
        /// --results gives its results (then it is checked against them).
        #[arg(long, value_name = "NAME|FILE", required_unless_present = "results")]
        motion: Option<String>,
        /// CSV angles are in degrees.
        #[arg(long)]
        csv_degrees: bool,
        /// Clamp angles outside a DoF's range (with a warning) instead of failing.
        #[arg(long)]
        clamp: bool,
        #[command(flatten)]
        source: ModelArgs,
        /// Show this result folder of `manus simulate` (made with the same model) instead of
        /// simulating.
        #[arg(long, value_name = "DIR")]
        results: Option<PathBuf>,
        /// A RON simulation config (when simulating).
        #[arg(long, value_name = "FILE.ron", conflicts_with = "results")]
        config: Option<PathBuf>,
        /// The HTML file to write.
        #[arg(long, value_name = "FILE.html", default_value = "view.html")]
        out: PathBuf,
    },
    /// Serve the 3D view over HTTP and push each frame to the browser as it is computed, from
    /// postures on stdin in `manus stream`'s format (server-sent events at /events).
    Serve {
        #[command(flatten)]
        input: StreamArgs,
        /// TCP port (0: any free port; the address is printed on stderr).
        #[arg(long, default_value_t = 8765)]
        port: u16,
        /// Address to listen on. The default is this machine only; see the README before
        /// exposing it (no authentication, no encryption).
        #[arg(long, default_value = "127.0.0.1")]
        bind: String,
    },
    /// Read one posture per line on stdin (CSV, radians: q, or q, qd, qdd) and write one
    /// result line per frame on stdout as soon as it is computed.
    Stream {
        #[command(flatten)]
        input: StreamArgs,
    },
    /// Run a study of many jobs (a model, operations on it, a movement, a config) on all cores:
    /// one file per job in DIR (`<name>.json`: summary and arrays), a summary.csv of all, and
    /// jobs already finished in DIR skipped (a re-run resumes). See `manus::study::job` for the
    /// job file's format.
    Batch {
        /// The RON job file.
        #[arg(long, value_name = "FILE.ron")]
        jobs: PathBuf,
        /// Folder for the job files and summary.csv.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Latency of every stage on this machine, and the fast static solver against clarabel.
    Bench {
        #[command(flatten)]
        source: ModelArgs,
        /// The movement to time (a built-in name or a motion file).
        #[arg(long, value_name = "NAME|FILE", default_value = "open-close")]
        motion: String,
        /// Timed passes over the movement with the fast solver (after one warm-up pass).
        #[arg(long, default_value_t = 10)]
        passes: usize,
        /// Skip the clarabel reference (for profiling the fast path alone, e.g. under
        /// callgrind: docs/performance.md).
        #[arg(long)]
        no_clarabel: bool,
        /// Instead: batch scaling of run_many, TRIALS trials of the movement repeated to at
        /// least 1000 frames, on one thread and on --threads (default: all cores).
        #[arg(long, value_name = "TRIALS")]
        batch: Option<usize>,
        /// Threads for --batch.
        #[arg(long, value_name = "N", requires = "batch")]
        threads: Option<usize>,
    },
    /// Joint torques of a movement by inverse dynamics, written as an OpenSim .sto file.
    InverseDynamics {
        #[command(flatten)]
        motion: MotionArgs,
        #[command(flatten)]
        source: ModelArgs,
        /// Gravity [m/s^2] in the model's world frame, as X,Y,Z (e.g. 0,0,0 for none).
        #[arg(long, value_name = "X,Y,Z", value_delimiter = ',', num_args = 1..=3, allow_negative_numbers = true, default_values_t = [0.0, 0.0, -9.81])]
        gravity: Vec<f64>,
        /// The .sto file to write.
        #[arg(long, value_name = "FILE.sto")]
        out: PathBuf,
    },
    /// Musculotendon lengths and moment arms r = -dL/dq at a posture, or over a DoF's range.
    MomentArms {
        #[command(flatten)]
        source: ModelArgs,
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
pub enum MotionCommand {
    /// The built-in motions.
    List,
    /// Phases, postures and loads of a motion.
    Show {
        /// A built-in motion name or a .ron motion file.
        name: String,
    },
    /// A motion's joint angles, frame by frame, as an OpenSim .mot file (degrees).
    Export {
        #[command(flatten)]
        motion: MotionArgs,
        #[command(flatten)]
        source: ModelArgs,
        #[arg(long, value_name = "FILE.mot")]
        out: PathBuf,
    },
    /// SVG plots of a motion's joint angles and inverse-dynamics torques.
    Plot {
        #[command(flatten)]
        motion: MotionArgs,
        #[command(flatten)]
        source: ModelArgs,
        /// Folder to write angles.svg and torques.svg into.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

/// A transfer stated on the command line (`manus transfer --donor M --recipient M ...`).
#[derive(Debug, Args)]
pub struct CustomTransferArgs {
    /// Donor muscle of a transfer stated on the command line.
    #[arg(long, value_name = "MUSCLE", requires = "recipient")]
    pub donor: Option<String>,
    /// Recipient muscle: the donor follows its path to its insertion.
    #[arg(long, value_name = "MUSCLE", requires = "donor")]
    pub recipient: Option<String>,
    /// The donor's last site kept (default: its last element at the body both insertions
    /// descend from, e.g. the wrist).
    #[arg(long, value_name = "SITE", requires = "donor")]
    pub cut: Option<String>,
    /// The recipient's site where the donor joins its path (default: its first element
    /// distal of that body).
    #[arg(long, value_name = "SITE", requires = "donor")]
    pub join: Option<String>,
    /// Existing sites the rerouted tendon passes through, in order (pulleys).
    #[arg(
        long,
        value_name = "SITE,...",
        value_delimiter = ',',
        requires = "donor"
    )]
    pub via: Vec<String>,
    /// Posture at which the donor is tensioned: `neutral` or DoF angles in degrees over
    /// neutral, e.g. "flexion=-30".
    #[arg(long, value_name = "neutral|NAME=DEG,...", requires = "donor")]
    pub tension_posture: Option<String>,
    /// Fibre strain the donor is tensioned to (0: optimal fibre length).
    #[arg(long, default_value_t = 0.0, requires = "donor")]
    pub tension_strain: f64,
    /// Muscles the lesion disables (ruptured or paralysed).
    #[arg(
        long,
        value_name = "MUSCLE,...",
        value_delimiter = ',',
        requires = "donor"
    )]
    pub disable: Vec<String>,
}

impl CustomTransferArgs {
    /// The procedure these options state, if `--donor` and `--recipient` are given (`motion` is
    /// the movement it is judged on, which a custom transfer needs).
    pub fn procedure(
        &self,
        motion: Option<&str>,
    ) -> Result<Option<manus::study::surgery::CustomTransfer>, manus::Error> {
        let (Some(donor), Some(recipient)) = (&self.donor, &self.recipient) else {
            return Ok(None);
        };
        Ok(Some(manus::study::surgery::CustomTransfer {
            donor: donor.clone(),
            recipient: recipient.clone(),
            cut: self.cut.clone(),
            join: self.join.clone(),
            via: self.via.clone(),
            tension_posture: match self.tension_posture.as_deref() {
                Some(text) => manus::input::posture::parse_degrees(text)
                    .map_err(|e| manus::Error::invalid_value("--tension-posture", e.to_string()))?
                    .into_iter()
                    .collect(),
                None => Default::default(),
            },
            tension_strain: self.tension_strain,
            disable: self.disable.clone(),
            motion: motion
                .ok_or_else(|| {
                    manus::Error::invalid_value(
                        "--motion",
                        "--donor/--recipient need --motion NAME|FILE",
                    )
                })?
                .to_string(),
        }))
    }
}

/// A stream of postures: the model, the input's rate, the configuration and loads.
#[derive(Debug, Args)]
pub struct StreamArgs {
    #[command(flatten)]
    pub source: ModelArgs,
    /// Frames per second of the input (for differentiating q when only q is given).
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// A RON simulation config (gravity, solver, bounds, reserve_cost).
    #[arg(long, value_name = "FILE.ron")]
    pub config: Option<PathBuf>,
    /// External loads by stream time (frame / rate), as for `simulate --loads`.
    #[arg(long, value_name = "FILE.ron")]
    pub loads: Option<PathBuf>,
}

/// Which movement, and how to read a table of angles.
#[derive(Debug, Args)]
pub struct MotionArgs {
    /// A built-in motion (see `manus motion list`), a .ron motion, or a .mot/.sto/.csv table.
    #[arg(long, value_name = "NAME|FILE")]
    pub motion: String,
    /// CSV angles are in degrees (default radians; .mot/.sto files say so in their header).
    #[arg(long)]
    pub csv_degrees: bool,
    /// Clamp angles outside a DoF's range (with a warning) instead of failing.
    #[arg(long)]
    pub clamp: bool,
}

#[derive(Debug, Subcommand)]
pub enum PlotCommand {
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
pub enum EmgCommand {
    /// Checks a recording against a channel map, processes every mapped channel (band-pass,
    /// rectify, envelope, normalise; or normalise only for envelope inputs), applies eq. 3 and
    /// the electromechanical delay, and writes the activations at the frame rate as .sto.
    Process {
        /// The recording: .csv (a header row with a time column in seconds) or .sto.
        #[arg(long, value_name = "FILE")]
        recording: PathBuf,
        /// The channel map (RON `ChannelMap`: sample rate, channel -> muscle, normalisation).
        #[arg(long, value_name = "FILE.ron")]
        map: PathBuf,
        /// Frame rate of the output [Hz].
        #[arg(long, default_value_t = 100.0)]
        rate: f64,
        /// Output file.
        #[arg(long, value_name = "FILE.sto")]
        out: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// The models shipped inside manus (`--model NAME` takes them by name).
    List,
    /// Write the model in another format: `osim` (OpenSim 4; also FILE's stem + `.names.csv`,
    /// the map from OpenSim muscles to manus muscles and slips; docs/opensim.md) or `ron` (the
    /// model's spec, manus's own format).
    Export {
        #[command(flatten)]
        source: ModelArgs,
        #[arg(long, value_enum)]
        format: ExportFormat,
        /// The file to write.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Counts, the DoF table and the muscle table of a model.
    Info {
        #[command(flatten)]
        source: ModelArgs,
        /// `table` for people, `csv` (the muscle table with a header row) for scripts.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Isometric torque capacity per DoF and direction at a posture (neutral by default).
    Capacity {
        #[command(flatten)]
        source: ModelArgs,
        /// DoF angles in degrees over the neutral posture, e.g. "flexion=30".
        #[arg(long, value_name = "NAME=DEG,...")]
        q: Option<String>,
    },
    /// A finger's largest fingertip force in six directions and its feasible force set in the
    /// palmar-distal and palmar-radial planes (an LP over muscle forces, the fingertip
    /// Jacobian, the muscle model's bounds, gravity and the passive joint moments).
    ForceSet {
        #[command(flatten)]
        source: ModelArgs,
        /// The finger: 2 (index) to 5 (little).
        #[arg(long)]
        finger: u8,
        /// DoF angles in degrees over the neutral posture, e.g. "mcp2_flexion=30,pm2_flexion=30".
        #[arg(long, value_name = "NAME=DEG,...")]
        q: Option<String>,
        /// Also draw the two force sets as SVG.
        #[arg(long, value_name = "FILE.svg")]
        out: Option<PathBuf>,
    },
    /// The posture a relaxed hand takes (the fingers' resting cascade): where the passive joint
    /// moments, the muscles' passive forces and gravity balance with every activation at 0.
    /// Moves the DoFs with a passive element (or those named) from the start posture; prints
    /// each one's relaxed angle and what is left unbalanced there.
    Relaxed {
        #[command(flatten)]
        source: ModelArgs,
        /// The start posture: DoF angles in degrees over the neutral posture; the DoFs not
        /// relaxed stay there.
        #[arg(long, value_name = "NAME=DEG,...")]
        q: Option<String>,
        /// The DoFs to relax (default: every DoF with a passive joint element or band).
        #[arg(long, value_name = "NAME,...")]
        relax: Option<String>,
        /// Without gravity (the passive structures alone).
        #[arg(long)]
        no_gravity: bool,
    },
    /// The skeleton and every muscle path from two orthographic views, as SVG.
    Render {
        #[command(flatten)]
        source: ModelArgs,
        /// DoF angles in degrees over the neutral posture, e.g. "mcp2_flexion=45".
        #[arg(long, value_name = "NAME=DEG,...")]
        q: Option<String>,
        #[arg(long, value_name = "FILE.svg")]
        out: PathBuf,
    },
    /// Every muscle's path (or one muscle's): each site and wrap surface with its body and
    /// position, the names `manus transfer` takes for --cut, --join and --via.
    Paths {
        #[command(flatten)]
        source: ModelArgs,
        /// Only this muscle.
        #[arg(long, value_name = "NAME")]
        muscle: Option<String>,
    },
    /// Checks a model file: prints a one-line summary (exit 0) or every fault (exit 2).
    Check {
        /// Model file (RON AnatomySpec).
        file: PathBuf,
    },
}

/// Where the model comes from: a RON spec, an MJCF file, or the embedded default.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Model file (RON AnatomySpec) or a built-in model's name (`manus model list`: hand38, hand42);
    /// the default model (hand38) if neither this nor --mjcf.
    #[arg(long, value_name = "FILE", conflicts_with = "mjcf")]
    pub model: Option<PathBuf>,
    /// MuJoCo XML model to import (the MyoSuite subset).
    #[arg(long, value_name = "FILE", conflicts_with = "osim")]
    pub mjcf: Option<PathBuf>,
    /// OpenSim 4 model to import (the subset in docs/opensim.md).
    #[arg(long, value_name = "FILE", conflicts_with = "model")]
    pub osim: Option<PathBuf>,
    /// With --mjcf: import only this body's subtree, fixed at its neutral world pose.
    #[arg(long, value_name = "BODY", requires = "mjcf")]
    pub root: Option<String>,
    /// With --mjcf: keep only these joints; lock all others at 0 clipped into range.
    #[arg(
        long,
        value_name = "NAME,...",
        requires = "mjcf",
        value_delimiter = ','
    )]
    pub dofs: Option<Vec<String>>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ExportFormat {
    Osim,
    Ron,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Table,
    Csv,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PostureName {
    Neutral,
}

impl ModelArgs {
    /// The library's model source these options name.
    pub fn source(&self) -> manus::ModelSource {
        if let Some(path) = &self.osim {
            return manus::ModelSource::Osim(path.clone());
        }
        match (&self.mjcf, &self.model) {
            (Some(path), _) => manus::ModelSource::Mjcf {
                path: path.clone(),
                root: self.root.clone(),
                dofs: self.dofs.clone(),
            },
            (None, Some(path)) => manus::ModelSource::file_or_builtin(path),
            (None, None) => manus::ModelSource::Default,
        }
    }

    /// Loads the model these options name.
    pub fn load(&self) -> Result<manus::LoadedModel, manus::Error> {
        Ok(self.source().load()?)
    }
}

/// The `simulate` command's options for the static problem, each overriding the config's.
#[derive(Debug, Args)]
pub struct SolveOptions {
    /// Static-optimisation solver.
    #[arg(long, value_parser = option_parser!(manus::sim::simulate::SolverKind))]
    pub solver: Option<manus::sim::simulate::SolverKind>,
    /// Force bounds: from the muscle model at each frame's lengths (default: every force the Hill model's) or 0..Fmax (the paper's eq. 2 as written).
    #[arg(long, value_parser = option_parser!(manus::sim::simulate::BoundsMode))]
    pub bounds: Option<manus::sim::simulate::BoundsMode>,
    /// What the static optimisation minimises: sum (F/Fmax)^2 (the paper, default),
    /// sum (F/Fmax)^3, or the largest F/Fmax.
    #[arg(long, value_parser = option_parser!(manus::optim::Criterion))]
    pub criterion: Option<manus::optim::Criterion>,
    /// Activations and strains: strain from the posture (default), or free in [-0.5, 0.5]
    /// as in the paper (the pair nearest the kinematic strain).
    #[arg(long, value_parser = option_parser!(manus::optim::StrainMode))]
    pub strain_mode: Option<manus::optim::StrainMode>,
    /// No reserve torque generators: infeasible frames are reported with their residual.
    #[arg(long, conflicts_with = "reserve_cost")]
    pub no_reserves: bool,
    /// Cost c of the reserve torque generators, c r^2 in the criterion (default 1e6; see
    /// manus_optim::DEFAULT_RESERVE_COST for the trade-off).
    #[arg(long, value_name = "COST")]
    pub reserve_cost: Option<f64>,
    /// No joint stops: a joint at the end of its range gets no reaction there, so its
    /// muscles hold every torque (the paper's formulation); default: the model's stops.
    #[arg(long)]
    pub no_stops: bool,
    /// No settling: every joint is held at the movement's angle, also those the model lets
    /// come to rest on a stop within reach (`settle` in the model file: a finger's DIP, which
    /// the built-in movements do not measure); default: they do (settle_drift.sto says how far).
    #[arg(long)]
    pub no_settle: bool,
}

/// Applies the `simulate` command's solver options to `config` (a config file's, or the
/// default).
pub fn override_config(config: &mut manus::sim::simulate::SimConfig, options: &SolveOptions) {
    let SolveOptions {
        solver,
        bounds,
        criterion,
        strain_mode,
        no_reserves,
        reserve_cost,
        no_stops,
        no_settle,
    } = *options;
    if let Some(s) = solver {
        config.solver = s;
    }
    if let Some(b) = bounds {
        config.bounds = b;
    }
    if let Some(m) = strain_mode {
        config.strain_mode = m;
    }
    if let Some(c) = criterion {
        config.criterion = c;
    }
    if no_reserves {
        config.reserve_cost = None;
    }
    if let Some(c) = reserve_cost {
        config.reserve_cost = Some(c);
    }
    if no_stops {
        config.joint_stops = false;
    }
    if no_settle {
        config.settle = false;
    }
}
