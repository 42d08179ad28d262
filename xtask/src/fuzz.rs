//! `cargo xtask fuzz TARGET [--runs N] [--seed S]`: a structure-aware mutation fuzzer on the
//! stable toolchain for every parser and entry point that takes a user's bytes.
//!
//! Each target feeds an input to the same code the `manus` command runs on a file of that
//! kind (parse, then check against hand38 where the input refers to a model) and fails on a
//! panic or an input that takes longer than [`HANG`]; an error result is the expected answer
//! to a bad input. Inputs are made from a corpus (`xtask/fuzz/corpus/TARGET/`, seeded from
//! the repository's fixtures) by byte mutations (flip, insert, delete, duplicate, splice) and
//! token mutations (numbers replaced by extreme ones - NaN, inf, -0, 1e308 - identifiers by
//! others of the corpus, lines duplicated or dropped). Without coverage feedback, an input
//! whose outcome (the first words of its error, or "ok") is new joins the corpus (up to
//! [`CORPUS_MAX`] files), so that later mutations start from inputs that got further. A crash
//! or hang writes its input to `xtask/fuzz/crashes/` and fails the run. Seeded (`--seed`):
//! the same run mutates the same way.

use std::collections::BTreeSet;
use std::io::Write as _;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use manus::anatomy::{self, Model};

/// An input that takes longer than this is a hang.
pub const HANG: Duration = Duration::from_secs(1);
/// Corpus files kept per target, at most.
pub const CORPUS_MAX: usize = 64;
/// Largest input made [bytes].
const MAX_LEN: usize = 64 * 1024;

/// The targets: name, what it runs.
pub const TARGETS: [(&str, &str); 13] = [
    (
        "model",
        "a RON model: parse and compile (manus model check)",
    ),
    ("mjcf", "an MJCF file: import and compile (--mjcf)"),
    (
        "osim",
        "an OpenSim 4 file: import, compile and paths at neutral (--osim)",
    ),
    (
        "motion",
        "a RON motion: parse and compile against hand38 (--motion FILE.ron)",
    ),
    (
        "sto",
        "a .mot/.sto table: parse and turn into frames of hand38 (--motion FILE.mot)",
    ),
    (
        "csv",
        "a .csv table of angles, streamed: two passes and the Savitzky-Golay window",
    ),
    (
        "loads",
        "a RON loads file: parse and resolve on hand38 (--loads)",
    ),
    ("config", "a RON simulation config (--config)"),
    (
        "emg",
        "an EMG recording (.csv) with a channel map, processed (manus emg process)",
    ),
    ("channel-map", "a RON EMG channel map"),
    (
        "transfer",
        "a RON transfer procedure: parse and operate on hand38",
    ),
    ("stream", "lines of `manus stream` input"),
    ("jobs", "a RON batch job file (manus batch --jobs)"),
];

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Numbers and tokens that break parsers and checks.
const INTERESTING: [&str; 22] = [
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-0",
    "0",
    "-1",
    "4294967296",
    "18446744073709551616",
    "9.9e999",
    "\"\"",
    "()",
    "[]",
    "{}",
    "None",
    "Some(",
    ",",
    "\u{0}",
    "\u{feff}",
];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The seed inputs of a target, from the repository's fixtures.
fn seeds(target: &str) -> Vec<Vec<u8>> {
    let r = repo();
    let read = |p: &str| std::fs::read(r.join(p)).unwrap_or_default();
    let dir = |p: &str, ext: &str| -> Vec<Vec<u8>> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(r.join(p))
            .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
            .unwrap_or_default();
        v.sort();
        v.into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == ext))
            .filter_map(|p| std::fs::read(p).ok())
            .collect()
    };
    match target {
        "model" => [dir("fixtures/models/test", "ron"), dir("fixtures/models/invalid", "ron")].concat(),
        "motion" => dir("fixtures/motions", "ron"),
        "transfer" => dir("fixtures/transfers", "ron"),
        "sto" => vec![sto_seed()],
        "csv" => vec![csv_seed()],
        "loads" => vec![br#"(loads: {"press": (load: SiteForce(site: "IFtip", force: (0.0, 0.0, -5.0)), start: 0.5, end: Some(1.5), ramp: 0.1)}, "grip": (load: Contact(a: "THtip", b: "IFtip", force: 5.0)))})"#.to_vec(), br#"(loads: {"w": (load: SiteForce(site: "IFtip", force: (1.0, 0.0, 0.0)), start: 0.0)})"#.to_vec()],
        "config" => vec![b"(gravity: (0.0, 0.0, -9.81), solver: Fast, bounds: Muscle, criterion: Quadratic, strain_mode: Kinematic, reserve_cost: Some(1000000.0))".to_vec(), b"(reserve_cost: None)".to_vec()],
        "channel-map" => vec![CHANNEL_MAP.as_bytes().to_vec()],
        "emg" => vec![emg_seed()],
        "stream" => vec![stream_seed()],
        "jobs" => vec![br#"(jobs: [(name: "a", motion: "pinch", operations: [Scale(muscle: "FDS2", factor: 1.2)], seed: Some(1)), (name: "b", model: Some("hand42"), motion: "open-close", config: (bounds: Fmax))])"#.to_vec()],
        "mjcf" => vec![MJCF_SEED.as_bytes().to_vec(), read("fixtures/mjcf/myoarm/myohand_manus.xml")],
        "osim" => vec![
            read("fixtures/opensim/arm26.osim"),
            read("fixtures/opensim/wrist.osim"),
            read("fixtures/bad-input/ball-joint.osim"),
        ],
        _ => Vec::new(),
    }
}

const CHANNEL_MAP: &str = r#"(sample_rate: 1000.0, channels: [(column: "ch1", muscle: "EDC", input: Envelope), (column: "ch2", muscle: "FDS2", input: Raw, normalise: Mvc(0.5), rail: Some(5.0))], processing: (delay: 0.04, shape: -1.0))"#;

const MJCF_SEED: &str = r#"<mujoco model="arm">
  <compiler angle="degree"/>
  <default><joint damping="0.5"/></default>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <site name="origin" pos="0 0.02 0"/>
      <body name="fore" pos="0 0 -0.3" euler="90 0 0">
        <inertial pos="0 0 -0.1" mass="1.2" diaginertia="0.01 0.01 0.002"/>
        <joint name="elbow" axis="1 0 0" range="0 90"/>
        <geom name="pulley" type="cylinder" size="0.01 0.02"/>
        <site name="insertion" pos="0 0.01 -0.05"/>
        <site name="side" pos="0 0.05 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t"><site site="origin"/><geom geom="pulley" sidesite="side"/><site site="insertion"/></spatial>
  </tendon>
  <actuator><muscle name="flexor" tendon="t" force="300" lengthrange="0.3 0.33"/></actuator>
</mujoco>"#;

fn sto_seed() -> Vec<u8> {
    let mut s = String::from("pinch\nversion=1\nnRows=12\nnColumns=3\ninDegrees=yes\nendheader\ntime\tmcp2_flexion\tpm2_flexion\n");
    for k in 0..12 {
        s.push_str(&format!("{:.2}\t{}\t{}\n", k as f64 * 0.01, 2 * k, 3 * k));
    }
    s.into_bytes()
}

fn csv_seed() -> Vec<u8> {
    let mut s = String::from("time,elbow_flexion,mcp2_flexion,pm2_flexion\n");
    for k in 0..14 {
        s.push_str(&format!(
            "{:.2},1.5707,{:.3},{:.3}\n",
            k as f64 * 0.01,
            0.05 * k as f64,
            0.04 * k as f64
        ));
    }
    s.into_bytes()
}

fn emg_seed() -> Vec<u8> {
    let mut s = String::from("time,ch1,ch2,label\n");
    for k in 0..300 {
        let t = k as f64 / 1000.0;
        s.push_str(&format!(
            "{t:.3},{:.4},{:.4},{}\n",
            0.5 + 0.2 * (7.0 * t).sin(),
            0.1 * (k % 17) as f64,
            k / 100
        ));
    }
    s.into_bytes()
}

fn stream_seed() -> Vec<u8> {
    let q: Vec<String> = (0..24)
        .map(|j| {
            if j == 0 {
                "1.5708".into()
            } else {
                "0.1".into()
            }
        })
        .collect();
    format!(
        "# comment\n{}\n{}\n\n{}\n",
        q.join(","),
        q.join(","),
        vec!["0"; 72].join(",")
    )
    .into_bytes()
}

/// Runs one input through `target`. Ok(outcome) is a short description of the answer (the
/// first words of an error, or "ok"), for the corpus.
fn run_one(target: &str, input: &[u8], model: &Model, scratch: &Path) -> String {
    let text = || String::from_utf8_lossy(input).into_owned();
    let outcome = |r: Result<(), String>| match r {
        Ok(()) => "ok".to_string(),
        Err(e) => e.split_whitespace().take(4).collect::<Vec<_>>().join(" "),
    };
    match target {
        "model" => outcome(
            anatomy::parse(&text())
                .map_err(|e| e.to_string())
                .and_then(|s| anatomy::compile(&s).map(|_| ()).map_err(|e| e.to_string())),
        ),
        "mjcf" => {
            let path = scratch.join("fuzz.xml");
            let _ = std::fs::write(&path, input);
            outcome(
                anatomy::mjcf::import_file(&path, &anatomy::mjcf::MjcfOptions::default())
                    .map_err(|e| e.to_string())
                    .and_then(|i| {
                        anatomy::compile(&i.spec)
                            .map(|_| ())
                            .map_err(|e| e.to_string())
                    }),
            )
        }
        // Imported, compiled, and its paths computed at the neutral posture (couplers, splines
        // and conditional points are evaluated there).
        "osim" => outcome(
            anatomy::osim::import_str(&text(), std::path::Path::new("fuzz.osim"))
                .map_err(|e| e.to_string())
                .and_then(|i| anatomy::compile(&i.spec).map_err(|e| e.to_string()))
                .and_then(|m| {
                    let mut data = manus::kinematics::KinematicsData::new(&m);
                    manus::kinematics::forward(&m, &mut data, &m.neutral_posture())
                        .map_err(|e| e.to_string())?;
                    manus::kinematics::muscle_paths(&m, &mut data);
                    Ok(())
                }),
        ),
        // As `manus simulate` uses a motion: compiled, then sampled frame by frame (here the
        // first, middle and last frames: a long motion is long to simulate, not a hang).
        "motion" => outcome(
            manus::input::motion::MotionSpec::from_ron(&text())
                .map_err(|e| e.to_string())
                .and_then(|s| {
                    manus::input::motion::Motion::compile(&s, model).map_err(|e| e.to_string())
                })
                .map(|m| {
                    let mut sample = m.new_sample();
                    let n = m.n_frames();
                    for k in [0, n / 2, n.saturating_sub(1)] {
                        m.sample_frame(k, &mut sample);
                        let finite = sample
                            .q
                            .iter()
                            .chain(&sample.qd)
                            .chain(&sample.qdd)
                            .all(|x| x.is_finite());
                        assert!(
                            finite,
                            "a compiled motion sampled a non-finite state at frame {k}"
                        );
                    }
                }),
        ),
        "sto" => outcome(
            manus::input::sto::StoTable::parse(&text())
                .map_err(|e| e.to_string())
                .and_then(|t| {
                    manus::input::trajectory::Trajectory::from_table(&t, model, false)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                }),
        ),
        "csv" => {
            let path = scratch.join("fuzz.csv");
            let _ = std::fs::write(&path, input);
            outcome((|| {
                let mut source = manus::input::motions::open(
                    path.to_str().unwrap_or_default(),
                    model,
                    manus::input::motions::TableOptions::default(),
                )
                .map_err(|e| e.to_string())?;
                while let Some(frame) = source.next_frame() {
                    let f = frame.map_err(|e| e.to_string())?;
                    if f.qd.iter().chain(f.qdd).any(|x| !x.is_finite()) {
                        // Finite angles at an even step give finite derivatives.
                        panic!("non-finite derivative from a table that passed the checks");
                    }
                }
                Ok(())
            })())
        }
        "loads" => outcome(
            manus::input::loads::LoadsFile::from_ron(&text())
                .map_err(|e| e.to_string())
                .and_then(|f| f.resolve(model).map(|_| ()).map_err(|e| e.to_string())),
        ),
        "config" => outcome(
            manus::sim::simulate::SimConfig::from_ron(&text())
                .map(|_| ())
                .map_err(|e| e.to_string()),
        ),
        "channel-map" => outcome(
            manus::emg::process::ChannelMap::from_ron(&text())
                .map(|_| ())
                .map_err(|e| e.to_string()),
        ),
        "emg" => {
            let path = scratch.join("fuzz.csv");
            let _ = std::fs::write(&path, input);
            outcome((|| {
                let file = manus::input::recording::read(&path).map_err(|e| e.to_string())?;
                let map = manus::emg::process::ChannelMap::from_ron(CHANNEL_MAP)
                    .map_err(|e| e.to_string())?;
                manus::input::recording::activations(&file, &map, 100.0, "fuzz")
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            })())
        }
        "transfer" => outcome(
            manus::study::surgery::Procedure::from_ron(&text())
                .map_err(|e| e.to_string())
                .and_then(|p| {
                    manus::study::surgery::models(&anatomy::default_spec(), &p)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                }),
        ),
        "stream" => {
            let config = manus::sim::simulate::SimConfig::default();
            let mut stream = match manus::sim::stream::Stream::new(model.clone(), config, 100.0) {
                Ok(s) => s,
                Err(e) => return outcome(Err(e.to_string())),
            };
            let mut last = "ok".to_string();
            for (k, line) in text().lines().take(8).enumerate() {
                if let Some(out) = stream.line(k + 1, line) {
                    if out.starts_with("error") {
                        last = out.split(',').take(3).collect::<Vec<_>>().join(",");
                    }
                }
            }
            last
        }
        "jobs" => outcome(
            manus::study::job::JobFile::from_ron(&text())
                .map(|_| ())
                .map_err(|e| e.to_string()),
        ),
        other => format!("unknown target {other}"),
    }
}

/// Splits text into tokens: runs of alphanumerics/`._-+`, or single other characters.
fn tokens(input: &[u8]) -> Vec<&[u8]> {
    let word = |b: u8| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-' | b'+');
    let mut out = Vec::new();
    let mut i = 0;
    while i < input.len() {
        let j = if word(input[i]) {
            let mut j = i;
            while j < input.len() && word(input[j]) {
                j += 1;
            }
            j
        } else {
            i + 1
        };
        out.push(&input[i..j]);
        i = j;
    }
    out
}

fn mutate(rng: &mut Rng, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(9) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 => {
                let i = rng.below(v.len() + 1);
                v.insert(i, rng.next() as u8);
            }
            2 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = 1 + rng.below(16.min(v.len() - i));
                v.drain(i..i + n);
            }
            3 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = 1 + rng.below(64.min(v.len() - i));
                let piece = v[i..i + n].to_vec();
                let at = rng.below(v.len() + 1);
                v.splice(at..at, piece);
            }
            4 | 5 => {
                // A token replaced by an interesting one, or by a token of another input.
                let toks = tokens(&v);
                if toks.is_empty() {
                    continue;
                }
                let k = rng.below(toks.len());
                let other = &corpus[rng.below(corpus.len())];
                let otoks = tokens(other);
                let replacement: Vec<u8> = if rng.below(2) == 0 || otoks.is_empty() {
                    INTERESTING[rng.below(INTERESTING.len())]
                        .as_bytes()
                        .to_vec()
                } else {
                    otoks[rng.below(otoks.len())].to_vec()
                };
                let mut out = Vec::with_capacity(v.len() + replacement.len());
                for (i, t) in toks.iter().enumerate() {
                    if i == k {
                        out.extend_from_slice(&replacement);
                    } else {
                        out.extend_from_slice(t);
                    }
                }
                v = out;
            }
            6 => {
                // A line duplicated or dropped.
                let mut lines: Vec<Vec<u8>> =
                    v.split(|b| *b == b'\n').map(|l| l.to_vec()).collect();
                let k = rng.below(lines.len());
                if rng.below(2) == 0 {
                    let l = lines[k].clone();
                    lines.insert(k, l);
                } else if lines.len() > 1 {
                    lines.remove(k);
                }
                v = lines.join(&b'\n');
            }
            7 => {
                // Splice: a prefix of this input, a suffix of another.
                let other = &corpus[rng.below(corpus.len())];
                let a = rng.below(v.len() + 1);
                let b = rng.below(other.len() + 1);
                v.truncate(a);
                v.extend_from_slice(&other[b..]);
            }
            _ => {
                // A number token replaced by an extreme value.
                let toks = tokens(&v);
                let numbers: Vec<usize> = toks
                    .iter()
                    .enumerate()
                    .filter(|(_, t)| t.first().is_some_and(|c| c.is_ascii_digit()))
                    .map(|(i, _)| i)
                    .collect();
                if numbers.is_empty() {
                    continue;
                }
                let k = numbers[rng.below(numbers.len())];
                let x = INTERESTING[rng.below(13)];
                let mut out = Vec::new();
                for (i, t) in toks.iter().enumerate() {
                    out.extend_from_slice(if i == k { x.as_bytes() } else { t });
                }
                v = out;
            }
        }
    }
    v.truncate(MAX_LEN);
    v
}

fn hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Fuzzes `target` for `runs` inputs; returns (executions, distinct outcomes, corpus size).
pub fn fuzz(
    target: &str,
    runs: u64,
    seed: u64,
    keep_corpus: bool,
) -> Result<(u64, usize, usize), String> {
    if !TARGETS.iter().any(|(t, _)| *t == target) {
        let names: Vec<&str> = TARGETS.iter().map(|t| t.0).collect();
        return Err(format!(
            "unknown fuzz target `{target}`; the targets are: {}",
            names.join(", ")
        ));
    }
    let corpus_dir = repo().join("xtask/fuzz/corpus").join(target);
    let crash_dir = repo().join("xtask/fuzz/crashes");
    let mut corpus: Vec<Vec<u8>> = seeds(target);
    if let Ok(d) = std::fs::read_dir(&corpus_dir) {
        let mut files: Vec<PathBuf> = d.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        files.sort();
        corpus.extend(files.iter().filter_map(|p| std::fs::read(p).ok()));
    }
    if corpus.is_empty() {
        return Err(format!("no seed inputs for `{target}`"));
    }
    let model = anatomy::default_model();
    let scratch = std::env::temp_dir().join(format!("manus-fuzz-{target}-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).map_err(|e| e.to_string())?;
    // Panics are the findings: keep their messages off the terminal, count them here.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut outcomes = BTreeSet::new();
    let mut result = Ok(());
    let mut n = 0u64;
    let started = Instant::now();
    while n < runs {
        let input = if (n as usize) < corpus.len() {
            corpus[n as usize].clone()
        } else {
            let base = &corpus[rng.below(corpus.len())];
            mutate(&mut rng, base, &corpus)
        };
        n += 1;
        let t0 = Instant::now();
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
            run_one(target, &input, &model, &scratch)
        }));
        let took = t0.elapsed();
        let finding = match &outcome {
            Err(_) => Some("panic"),
            Ok(_) if took > HANG => Some("hang"),
            Ok(_) => None,
        };
        if let Some(kind) = finding {
            let _ = std::fs::create_dir_all(&crash_dir);
            let path = crash_dir.join(format!("{target}-{kind}-{:016x}", hash(&input)));
            let _ = std::fs::write(&path, &input);
            result = Err(format!(
                "{target}: a {kind} ({} ms) on input {} (written there; add it to a regression test)",
                took.as_millis(),
                path.display()
            ));
            break;
        }
        if let Ok(o) = outcome {
            if outcomes.insert(o)
                && corpus.len() < CORPUS_MAX + seeds(target).len()
                && n as usize > corpus.len()
            {
                let kept = std::fs::read_dir(&corpus_dir).map_or(0, |d| d.count());
                if keep_corpus && kept < CORPUS_MAX {
                    let _ = std::fs::create_dir_all(&corpus_dir);
                    let _ =
                        std::fs::write(corpus_dir.join(format!("{:016x}", hash(&input))), &input);
                }
                corpus.push(input);
            }
        }
        if n.is_multiple_of(100_000) {
            eprint!(
                "\r{target}: {n} runs, {} outcomes, {:.0} s",
                outcomes.len(),
                started.elapsed().as_secs_f64()
            );
            let _ = std::io::stderr().flush();
        }
    }
    std::panic::set_hook(hook);
    let _ = std::fs::remove_dir_all(&scratch);
    if n >= 100_000 {
        eprintln!();
    }
    result.map(|()| (n, outcomes.len(), corpus.len()))
}

/// `cargo xtask fuzz TARGET|all [--runs N] [--seed S] [--keep-corpus]`.
pub fn run(args: &[String]) -> Result<(), String> {
    let mut target = None;
    let (mut runs, mut seed, mut keep) = (20_000u64, 1u64, false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--runs" => {
                runs = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or("--runs takes a whole number")?
            }
            "--seed" => {
                seed = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or("--seed takes a whole number")?
            }
            "--keep-corpus" => keep = true,
            t if target.is_none() => target = Some(t.to_string()),
            other => return Err(format!("unexpected argument `{other}`")),
        }
    }
    let target =
        target.ok_or("usage: cargo xtask fuzz TARGET|all [--runs N] [--seed S] [--keep-corpus]")?;
    let targets: Vec<&str> = if target == "all" {
        TARGETS.iter().map(|t| t.0).collect()
    } else {
        vec![target.as_str()]
    };
    for t in targets {
        let started = Instant::now();
        let (n, outcomes, corpus) = fuzz(t, runs, seed, keep)?;
        println!(
            "{t:12} {n} runs without a panic or hang, {outcomes} distinct outcomes, corpus {corpus}, {:.1} s",
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
