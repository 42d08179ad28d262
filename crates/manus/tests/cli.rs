//! The `manus` binary as a user runs it: exit codes, stdout and stderr.

mod support;

use support::{manus, text};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/models")
}

/// A temporary directory for one test, removed first if an earlier run left it.
fn fresh_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("manus-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn info_on_the_default_model_shows_hand38() {
    let out = manus(&["model", "info"]);
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("model `hand38`: 30 bodies, 24 DoF, 38 muscles (36 tendon slips)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("mcp2_flexion") && stdout.contains("Holzbaur"),
        "{stdout}"
    );
    // MyoArm's elbow range 0..2.269 rad is printed in degrees.
    assert!(stdout.contains("130.0"), "{stdout}");
}

#[test]
fn info_on_a_test_model_file() {
    let path = fixtures().join("test/two_link_finger.ron");
    let out = manus(&["model", "info", "--model", path.to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert!(stdout.contains("2 DoF, 2 muscles"), "{stdout}");
    // The MCP range -0.35..1.57 rad is printed in degrees.
    assert!(
        stdout.contains("-20.1") && stdout.contains("90.0"),
        "{stdout}"
    );
}

#[test]
fn info_csv_has_a_header_and_one_row_per_muscle() {
    let path = fixtures().join("test/two_link_finger.ron");
    let out = manus(&[
        "model",
        "info",
        "--model",
        path.to_str().unwrap(),
        "--format",
        "csv",
    ]);
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    let mut lines = stdout.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header[..4],
        [
            "muscle",
            "f_max",
            "optimal_fiber_length",
            "tendon_slack_length"
        ]
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0][0], "flexor");
    assert_eq!(rows[0][1].parse::<f64>().unwrap(), 100.0);
    assert_eq!(rows[1][3].parse::<f64>().unwrap(), 0.073);
}

#[test]
fn check_accepts_a_valid_model_with_a_one_line_summary() {
    let path = fixtures().join("test/one_hinge.ron");
    let out = manus(&["model", "check", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(text(&out.stdout).lines().count(), 1);
    assert!(text(&out.stdout).contains("1 DoF"));
}

#[test]
fn check_rejects_every_invalid_fixture_with_exit_2_naming_the_item() {
    let mut n = 0;
    for entry in std::fs::read_dir(fixtures().join("invalid")).unwrap() {
        let path = entry.unwrap().path();
        let file = std::fs::read_to_string(&path).unwrap();
        let out = manus(&["model", "check", path.to_str().unwrap()]);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {stderr}", path.display());
        assert!(out.stdout.is_empty());
        // The header `// expect: Variant name` names what the message must mention.
        let header = file
            .lines()
            .find_map(|l| l.strip_prefix("// expect: "))
            .unwrap();
        let named = if header.starts_with("parse error at line ") {
            header.trim_start_matches("parse error at ").to_string()
        } else {
            header.split_whitespace().nth(1).unwrap().to_string()
        };
        assert!(stderr.contains(&named), "{}: {stderr}", path.display());
        n += 1;
    }
    assert!(n >= 13);
}

#[test]
fn a_missing_file_is_exit_1_and_usage_errors_are_exit_2() {
    let out = manus(&["model", "check", "/nonexistent/model.ron"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("/nonexistent/model.ron"));
    let out = manus(&["model", "frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
}

/// The subcommands a `--help` output lists under "Commands:" (without `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// Every command, found by walking `--help` from the top: each has help, and the README's
/// command table has a row for it.
#[test]
fn every_command_has_help_and_a_row_in_the_readme() {
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"),
    )
    .unwrap();
    let table: Vec<&str> = readme
        .split("## Commands")
        .nth(1)
        .unwrap()
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .collect();
    let mut todo = vec![Vec::<String>::new()];
    let mut leaves = 0;
    while let Some(path) = todo.pop() {
        let mut args: Vec<&str> = path.iter().map(String::as_str).collect();
        args.push("--help");
        let out = manus(&args);
        assert!(out.status.success(), "{args:?}");
        let help = text(&out.stdout);
        assert!(help.contains("Usage"), "{args:?}");
        let children = subcommands(&help);
        if children.is_empty() {
            leaves += 1;
            let name = format!("`manus {}", path.join(" "));
            assert!(
                table
                    .iter()
                    .any(|row| row.contains(&format!("{name} "))
                        || row.contains(&format!("{name}`"))),
                "README's command table has no row for {name}`"
            );
        }
        for c in children {
            let mut p = path.clone();
            p.push(c);
            todo.push(p);
        }
    }
    assert!(leaves >= 20, "only {leaves} commands found");
}

/// A reader that goes away (`manus model info | head -1`) stops a printing command quietly, with
/// exit code 0, as Unix tools do: the pipe is closed before the command writes, so its first
/// write fails (a panic on "Broken pipe" was exit 101).
#[test]
fn a_closed_pipe_is_a_quiet_exit() {
    let out_dir = fresh_dir("closed-pipe");
    let out = out_dir.to_string_lossy().into_owned();
    for args in [
        &["model", "list"][..],
        &["model", "info"],
        &["model", "info", "--format", "csv"],
        &["model", "capacity"],
        &["model", "force-set", "--finger", "2"],
        &["model", "relaxed"],
        &["model", "paths", "--muscle", "EIP"],
        &[
            "model",
            "check",
            "../../fixtures/models/test/two_link_finger.ron",
        ],
        &["moment-arms", "--sweep", "mcp2_flexion"],
        &["moment-arms", "--format", "csv"],
        &["motion", "list"],
        &["motion", "show", "pinch"],
        &["transfer", "--list"],
        &["simulate", "--motion", "pinch", "--out", &out],
        &["stream", "--rate", "100"],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_manus"))
            .args(args)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let done = child.wait_with_output().unwrap();
        let stderr = text(&done.stderr);
        assert_eq!(done.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&out_dir);
}

#[test]
fn moment_arms_of_the_default_model_match_the_closed_form() {
    let path = fixtures().join("test/two_link_finger.ron");
    let out = manus(&[
        "moment-arms",
        "--model",
        path.to_str().unwrap(),
        "--format",
        "csv",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let flexor = stdout.lines().find(|l| l.starts_with("flexor,")).unwrap();
    let cols: Vec<f64> = flexor
        .split(',')
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    // At q = 0 the MCP-spanning segment runs from (-8, 8) mm on the metacarpal to (22.5, 8) mm
    // on the proximal phalanx: r = head . (z x via) / |via - head| = 8 mm exactly.
    assert!((cols[1] - 0.008).abs() < 1e-9, "{flexor}");
}

#[test]
fn moment_arms_reject_postures_that_do_not_fit() {
    let out = manus(&["moment-arms", "--q", "pm2_flexion=170"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("pm2_flexion"),
        "{}",
        text(&out.stderr)
    );
    let out = manus(&["moment-arms", "--q", "wrist=10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("wrist"));
    let out = manus(&["moment-arms", "--sweep", "elbow"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("elbow"));
}

#[test]
fn moment_arms_of_imported_myoarm_match_the_mujoco_reference_file() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let reference =
        std::fs::read_to_string(repo.join("fixtures/reference/myoarm_neutral.csv")).unwrap();
    let header = reference.lines().next().unwrap();
    let dofs = header.split(',').skip(2).collect::<Vec<_>>().join(",");
    let mjcf = repo.join("fixtures/mjcf/myoarm/myoarm_manus.xml");
    let out = manus(&[
        "moment-arms",
        "--mjcf",
        mjcf.to_str().unwrap(),
        "--dofs",
        &dofs,
        "--format",
        "csv",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert_eq!(stdout.lines().next().unwrap(), header);
    let ours: std::collections::HashMap<&str, &str> = stdout
        .lines()
        .skip(1)
        .map(|l| (l.split(',').next().unwrap(), l))
        .collect();
    for line in reference.lines().skip(1) {
        let name = line.split(',').next().unwrap();
        let a: Vec<f64> = line
            .split(',')
            .skip(1)
            .map(|v| v.parse().unwrap())
            .collect();
        let b: Vec<f64> = ours[name]
            .split(',')
            .skip(1)
            .map(|v| v.parse().unwrap())
            .collect();
        for (x, y) in a.iter().zip(&b) {
            // Both files print 1e-9 m; the models agree to a few 1e-9 m.
            assert!((x - y).abs() < 1e-8, "{name}: {x} vs {y}");
        }
    }
}

#[test]
fn plot_muscle_curves_writes_an_svg_and_checks_ia() {
    let dir = std::env::temp_dir().join(format!("manus-cli-plot-{}", std::process::id()));
    let out = dir.join("fig9.svg");
    let run = manus(&[
        "plot",
        "muscle-curves",
        "--out",
        out.to_str().unwrap(),
        "--ia",
        "0.6",
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.contains("<svg") && svg.contains("ia = 0.6"));
    let run = manus(&[
        "plot",
        "muscle-curves",
        "--out",
        out.to_str().unwrap(),
        "--ia",
        "0",
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run.stderr).contains("--ia"));
}

#[test]
fn model_render_draws_every_muscle_of_the_default_model() {
    let out = std::env::temp_dir().join(format!("manus-render-{}.svg", std::process::id()));
    let run = manus(&[
        "model",
        "render",
        "--q",
        "elbow_flexion=90",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.contains("palmar view") && svg.contains("lateral view"));
    for name in ["EDC", "FDP2", "APB", "DI4", "ANC"] {
        assert!(
            svg.contains(&format!(">\n{name}\n</text>")),
            "no label {name}"
        );
    }
    let run = manus(&[
        "model",
        "render",
        "--q",
        "elbow_flexion=200",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
}

#[test]
fn model_capacity_lists_both_directions_of_every_dof() {
    let out = manus(&["model", "capacity"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    // Table rows: the ones with the four numbers (two directions, two force choices).
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .filter(|t| t.parse::<f64>().is_ok())
                .count()
                >= 4
        })
        .collect();
    assert_eq!(rows.len(), 24, "{stdout}");
    for row in rows {
        let nums: Vec<f64> = row
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        assert!(
            nums.len() >= 4 && nums[..4].iter().all(|&v| v > 0.0),
            "{row}"
        );
    }
    assert!(stdout.contains("Delp"), "{stdout}");
    assert!(stdout.contains("Pure torques"), "{stdout}");
}

#[test]
fn transfer_preset_writes_the_report_and_three_result_sets() {
    let dir = fresh_dir("transfer");
    let out = manus(&[
        "transfer",
        "--preset",
        "eip-to-epl",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("ip_flexion") && stdout.contains("function restored"),
        "{stdout}"
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for section in [
        "## Moment arms at the neutral posture",
        "## Isometric torque capacity",
        "## Reserve torque over `thumb-extension`",
        "| ip_flexion |",
        "EIP transferred",
        "Reserves proven unavoidable",
        "- lesioned: frames geometry",
    ] {
        assert!(report.contains(section), "{section}");
    }
    for f in [
        "original/forces.sto",
        "lesioned/reserves.sto",
        "transferred/activations.sto",
        "transferred.ron",
        "activations.svg",
        "reserves.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    // The written model records its operations and checks as a model.
    let check = manus(&[
        "model",
        "check",
        dir.join("transferred.ron").to_str().unwrap(),
    ]);
    assert!(check.status.success(), "{}", text(&check.stderr));
    let ron = std::fs::read_to_string(dir.join("transferred.ron")).unwrap();
    assert!(
        ron.contains("operations") && ron.contains("Disable"),
        "record"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn transfer_with_an_unknown_donor_is_exit_2_and_writes_nothing() {
    let dir = fresh_dir("transfer-bad");
    let out = manus(&[
        "transfer",
        "--donor",
        "EIPX",
        "--recipient",
        "EPL",
        "--motion",
        "thumb-extension",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("EIPX"), "{}", text(&out.stderr));
    assert!(!dir.exists());
    let out = manus(&["transfer", "--preset", "no-such-surgery"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("eip-to-epl"));
}

#[test]
fn model_paths_lists_a_muscles_sites_with_their_bodies() {
    let out = manus(&["model", "paths", "--muscle", "EPL"]);
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("EPL-P1")
            && stdout.contains("distal_thumb")
            && stdout.contains("IPthumb_wrap"),
        "{stdout}"
    );
    let out = manus(&["model", "paths", "--muscle", "NOPE"]);
    assert_eq!(out.status.code(), Some(2));
}

/// A small raw-EMG CSV and its channel map, written to a fresh directory.
fn emg_files(tag: &str, nan_at: Option<usize>) -> (PathBuf, PathBuf, PathBuf) {
    let dir = fresh_dir(&format!("emg-{tag}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = String::from("time,emg_edc,label\n");
    for k in 0..4000 {
        let t = k as f64 / 2000.0;
        // A 100 Hz carrier whose amplitude ramps up: a stand-in for raw sEMG.
        let v = if nan_at == Some(k) {
            "NaN".to_string()
        } else {
            format!(
                "{}",
                (t / 2.0) * (2.0 * std::f64::consts::PI * 100.0 * t).sin()
            )
        };
        csv.push_str(&format!("{t},{v},{}\n", 1 + (k >= 2000) as i32));
    }
    let rec = dir.join("rec.csv");
    std::fs::write(&rec, csv).unwrap();
    let map = dir.join("map.ron");
    std::fs::write(
        &map,
        r#"(sample_rate: 2000.0, channels: [(column: "emg_edc", muscle: "EDC")])"#,
    )
    .unwrap();
    (dir, rec, map)
}

#[test]
fn emg_process_writes_activations_and_names_bad_channels() {
    let (dir, rec, map) = emg_files("ok", None);
    let out = dir.join("act.sto");
    let run = emg_process(&rec, &map, &out);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let sto = std::fs::read_to_string(&out).unwrap();
    assert!(sto.contains("time\tEDC"), "{sto}");
    // The ramp's activation rises: the last frame is the trial maximum, near 1.
    let last: f64 = sto
        .lines()
        .last()
        .unwrap()
        .split('\t')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(last > 0.9, "{last}");
    // A NaN sample: exit 2, naming the channel and the time.
    let (dir2, rec, map) = emg_files("nan", Some(1000));
    let run = emg_process(&rec, &map, &dir2.join("x.sto"));
    assert_eq!(run.status.code(), Some(2));
    let err = text(&run.stderr);
    assert!(err.contains("emg_edc") && err.contains("0.500"), "{err}");
    assert!(!dir2.join("x.sto").exists());
    // A channel the recording does not have.
    std::fs::write(
        &map,
        r#"(sample_rate: 2000.0, channels: [(column: "ch7", muscle: "FCR")])"#,
    )
    .unwrap();
    let run = emg_process(&rec, &map, &dir2.join("x.sto"));
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run.stderr).contains("ch7"), "{}", text(&run.stderr));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

/// `manus emg process --recording REC --map MAP --out OUT`.
fn emg_process(rec: &Path, map: &Path, out: &Path) -> Output {
    manus(&[
        "emg",
        "process",
        "--recording",
        rec.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn force_set_prints_six_directions_and_names_a_finger_that_does_not_exist() {
    let dir = fresh_dir("force-set");
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("fs.svg");
    let out = manus(&[
        "model",
        "force-set",
        "--finger",
        "2",
        "--q",
        "mcp2_flexion=30,pm2_flexion=45,md2_flexion=20",
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    for d in ["palmar", "dorsal", "radial", "ulnar", "distal", "proximal"] {
        assert!(stdout.contains(&format!("  {d} ")), "{stdout}");
    }
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let bad = manus(&["model", "force-set", "--finger", "6"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        text(&bad.stderr).contains("finger 6 does not exist"),
        "{}",
        text(&bad.stderr)
    );
}

#[test]
fn relaxed_prints_each_dofs_relaxed_angle_and_names_a_dof_that_does_not_exist() {
    let out = manus(&[
        "model",
        "relaxed",
        "--q",
        "elbow_flexion=90",
        "--relax",
        "mcp3_flexion,mcp3_abduction",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("mcp3_flexion") && stdout.contains("as --q: mcp3_flexion="),
        "{stdout}"
    );
    let hinge = fixtures().join("test/one_hinge.ron");
    for (args, says) in [
        (
            vec!["model", "relaxed", "--relax", "nope"],
            "no DoF named `nope`",
        ),
        (
            vec!["model", "relaxed", "--model", hinge.to_str().unwrap()],
            "no DoF to relax",
        ),
    ] {
        let out = manus(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(text(&out.stderr).contains(says), "{}", text(&out.stderr));
    }
}

#[test]
fn model_list_names_the_built_in_models_and_model_takes_them_by_name() {
    let out = manus(&["model", "list"]);
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("hand38") && stdout.contains("hand42"),
        "{stdout}"
    );
    let info = manus(&["model", "info", "--model", "hand42"]);
    assert!(info.status.success(), "{}", text(&info.stderr));
    assert!(text(&info.stdout).contains("model `hand42`"));
    assert!(text(&info.stdout).contains("LU1"));
}

#[test]
fn gravity_is_taken_as_x_y_z_as_the_help_spells_it() {
    let dir = fresh_dir("gravity");
    std::fs::create_dir_all(&dir).unwrap();
    // inverse-dynamics of pinch with these --gravity words; the torques file's bytes.
    let torques = |name: &str, gravity: &[&str]| {
        let file = dir.join(name);
        let mut args = vec!["inverse-dynamics", "--motion", "pinch"];
        if !gravity.is_empty() {
            args.push("--gravity");
            args.extend_from_slice(gravity);
        }
        args.extend(["--out", file.to_str().unwrap()]);
        let out = manus(&args);
        (out, std::fs::read(&file).unwrap_or_default())
    };
    let (out, none) = torques("none.sto", &["0,0,0"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // The old spelling, three separate values, is still taken, and gives the default's torques.
    let (out, spaced) = torques("spaced.sto", &["0", "0", "-9.81"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (_, default) = torques("default.sto", &[]);
    assert_eq!(spaced, default);
    assert_ne!(none, default, "gravity 0,0,0 was not applied");
    let (out, _) = torques("bad.sto", &["0,-9.81"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("--gravity"),
        "{}",
        text(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_model_file_that_is_not_utf8_is_exit_2_and_a_missing_one_exit_1() {
    let dir = fresh_dir("utf8");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("latin1.ron");
    std::fs::write(&bad, b"(name: \"caf\xe9\")").unwrap();
    let out = manus(&["model", "info", "--model", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("latin1.ron"),
        "{}",
        text(&out.stderr)
    );
    let missing = dir.join("missing.ron");
    let out = manus(&["model", "info", "--model", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    // A plain name that is no file and no built-in is a wrong name: exit 2, with the list.
    let out = manus(&["model", "info", "--model", "hand83"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("hand38, hand42"),
        "{}",
        text(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn batch_runs_every_job_reports_a_failing_one_and_resumes() {
    let dir = fresh_dir("batch");
    std::fs::create_dir_all(&dir).unwrap();
    let jobs = dir.join("jobs.ron");
    std::fs::write(
        &jobs,
        r#"(jobs: [
            (name: "base", motion: "pinch"),
            (name: "weak-fdp2", motion: "pinch", operations: [Scale(muscle: "FDP2", factor: 0.8)], seed: Some(1)),
            (name: "typo", motion: "pinch", operations: [Scale(muscle: "FDX2", factor: 0.8)]),
        ])"#,
    )
    .unwrap();
    let out_dir = dir.join("out");
    let run = || {
        manus(&[
            "batch",
            "--jobs",
            jobs.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ])
    };
    let out = run();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("job `typo`"),
        "{}",
        text(&out.stderr)
    );
    assert!(text(&out.stdout).contains("3 jobs: 2 run, 0 already finished, 1 failed"));
    assert!(out_dir.join("base.json").exists() && out_dir.join("weak-fdp2.json").exists());
    assert!(!out_dir.join("typo.json").exists());
    let csv = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(csv.contains("\"typo\",failed"), "{csv}");
    // A second run skips the finished jobs and tries the failed one again.
    let out = run();
    assert!(text(&out.stdout).contains("3 jobs: 0 run, 2 already finished, 1 failed"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A CSV recording of `n` frames at 100 Hz: the index and middle fingers flexing and extending.
fn recording(path: &Path, n: usize) {
    let mut text = String::from("time,elbow_flexion,mcp2_flexion,pm2_flexion,mcp3_flexion\n");
    for k in 0..n {
        let t = k as f64 * 0.01;
        let s = 0.5 - 0.5 * (std::f64::consts::PI * t).cos();
        text.push_str(&format!(
            "{t:.2},1.570796,{:.6},{:.6},{:.6}\n",
            1.2 * s,
            1.3 * s,
            1.2 * s
        ));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_result_folder_is_replaced_whole_and_never_a_folder_of_other_files() {
    let dir = fresh_dir("replace");
    std::fs::create_dir_all(dir.join("mine")).unwrap();
    std::fs::write(dir.join("mine/thesis.tex"), "my own file").unwrap();
    let out = manus(&[
        "simulate",
        "--motion",
        "pinch",
        "--out",
        dir.join("mine").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("not a manus result set"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(std::fs::read_dir(dir.join("mine")).unwrap().count(), 1);
    // A result folder is replaced by the new set: nothing of the old run is left in it.
    let res = dir.join("res");
    let out = manus(&[
        "simulate",
        "--motion",
        "pinch",
        "--write-moment-arms",
        "--out",
        res.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(res.join("moment_arms.csv").exists());
    let out = manus(&[
        "simulate",
        "--motion",
        "pinch",
        "--out",
        res.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        !res.join("moment_arms.csv").exists(),
        "a file of the old set is left"
    );
    let debris: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(debris.is_empty(), "{debris:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_run_leaves_the_old_set_and_the_next_run_cleans_up() {
    let dir = fresh_dir("killed");
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join("rec.csv");
    recording(&rec, 6000);
    let res = dir.join("res");
    let out = manus(&[
        "simulate",
        "--motion",
        "pinch",
        "--out",
        res.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let before = std::fs::read(res.join("forces.sto")).unwrap();
    // Kill a long run while it streams into its temporary folder.
    let mut child = Command::new(env!("CARGO_BIN_EXE_manus"))
        .args([
            "simulate",
            "--motion",
            rec.to_str().unwrap(),
            "--out",
            res.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let tmp_exists = || {
        std::fs::read_dir(&dir).unwrap().any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with(".res.manus-tmp-")
        })
    };
    let start = std::time::Instant::now();
    while !tmp_exists() && start.elapsed() < std::time::Duration::from_secs(60) {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(50));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(tmp_exists(), "the run ended before it could be killed");
    // The old set is whole and untouched.
    assert_eq!(std::fs::read(res.join("forces.sto")).unwrap(), before);
    // The next run removes the debris and says so.
    let out = manus(&[
        "simulate",
        "--motion",
        "pinch",
        "--out",
        res.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("note: removed"),
        "{}",
        text(&out.stdout)
    );
    assert!(!tmp_exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_streamed_from_a_file_gives_the_frames_of_the_table_in_memory() {
    // The streamed reader (two passes, an 11-frame window) and the in-memory table give the
    // same frames, so the same forces: the simulate run equals the library's trial.
    let dir = fresh_dir("stream-table");
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join("rec.csv");
    recording(&rec, 500);
    let res = dir.join("res");
    let out = manus(&[
        "simulate",
        "--motion",
        rec.to_str().unwrap(),
        "--out",
        res.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("DoF missing from the file"),
        "{}",
        text(&out.stderr)
    );
    let model = manus::anatomy::default_model();
    let t = manus::input::motions::load(
        rec.to_str().unwrap(),
        &model,
        manus::input::motions::TableOptions::default(),
    )
    .unwrap();
    let trial = manus::sim::simulate::Simulator::new(model.clone(), Default::default())
        .unwrap()
        .run(&t)
        .unwrap();
    let (files, _) = manus::output::sink::result_files(
        &std::sync::Arc::new(model),
        &Default::default(),
        &trial,
        &manus::output::results::ResultOptions {
            model_origin: "embedded default model (hand38, fixtures/models/hand38.ron)".into(),
            ..Default::default()
        },
    )
    .unwrap();
    for name in [
        "kinematics.sto",
        "forces.sto",
        "activations.sto",
        "reserves.sto",
    ] {
        let bytes = &files.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(&std::fs::read(res.join(name)).unwrap(), bytes, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
